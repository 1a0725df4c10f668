#!/usr/bin/env python3
"""What a fleet buys: the shortest horizon `handover plan` satisfies with the first 1, 2, ...
vehicles of a fleet mission, and each against one vehicle's.

For each count k the script writes the mission with its first k `[[vehicles]]` entries,
starts from the joint tour's makespan (`handover tour --json`, rest-to-rest legs: a plan
comes close to it) and moves the horizon in STEP-second steps, down while `handover plan`
exits 0 (satisfied), else up until it does. It prints one line per count and the ratios.

    cargo build --release
    python3 benches/fleet_horizons.py missions/fleet/substation-crew.toml [--step 0.5]
"""
import argparse
import json
import math
import pathlib
import re
import subprocess
import sys
import tempfile
import time

BIN = pathlib.Path(__file__).resolve().parent.parent / "target" / "release" / "handover"


def with_vehicles(text, k, horizon):
    """The mission text with its first k [[vehicles]] entries and the given horizon."""
    parts = re.split(r"(?m)^(?=\[)", text)
    out, seen = [], 0
    for p in parts:
        if p.startswith("[[vehicles]]"):
            seen += 1
            if seen > k:
                continue
        out.append(p)
    text = "".join(out)
    return re.sub(r"(?m)^horizon\s*=\s*[0-9.]+", "horizon = %.2f" % horizon, text, count=1)


def run(args):
    r = subprocess.run([str(BIN)] + args, capture_output=True, text=True)
    return r.returncode, r.stdout, r.stderr


def start_of(path):
    code, out, err = run(["tour", str(path), "--json"])
    if code not in (0, 3):
        sys.exit("tour failed: %s" % err)
    j = json.loads(out)
    return j.get("makespan", j.get("total_time"))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("mission")
    ap.add_argument("--step", type=float, default=0.5)
    ap.add_argument("--counts", default=None, help="vehicle counts to try, e.g. 1,3 (default: all)")
    ap.add_argument("--max-tries", type=int, default=40)
    a = ap.parse_args()
    text = pathlib.Path(a.mission).read_text()
    count = len(re.findall(r"(?m)^\[\[vehicles\]\]", text))
    if count == 0:
        sys.exit("%s has no [[vehicles]]" % a.mission)
    found = {}
    with tempfile.TemporaryDirectory() as d:
        counts = [int(c) for c in a.counts.split(",")] if a.counts else range(1, count + 1)
        for k in counts:
            path = pathlib.Path(d) / ("k%d.toml" % k)
            path.write_text(with_vehicles(text, k, 600.0))
            h = math.floor(start_of(path) / a.step) * a.step

            def met(h):
                path.write_text(with_vehicles(text, k, h))
                t0 = time.perf_counter()
                code, out, err = run(["plan", str(path)])
                rho = re.findall(r"rho >?= (-?[0-9.]+)", out)
                print("  %d vehicle(s), horizon %6.2f s: rho %s (%.1f s)"
                      % (k, h, rho[-1] if rho else err.strip()[:60], time.perf_counter() - t0),
                      file=sys.stderr)
                return code == 0

            # Down while met, else up until met: the shortest horizon met on the step grid.
            if met(h):
                for _ in range(a.max_tries):
                    if h - a.step <= 0 or not met(h - a.step):
                        break
                    h -= a.step
                found[k] = h
            else:
                for _ in range(a.max_tries):
                    h += a.step
                    if met(h):
                        found[k] = h
                        break
            print("%d vehicle(s): shortest horizon met %.2f s" % (k, found.get(k, float("nan"))))
    if 1 in found:
        for k in sorted(found):
            print("  %d vehicle(s): %.1f %% of one vehicle's" % (k, 100 * found[k] / found[1]))


if __name__ == "__main__":
    main()
