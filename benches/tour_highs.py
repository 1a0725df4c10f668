#!/usr/bin/env python3
"""Speed of our exact tour planner against HiGHS on the tour benchmark instances.

Usage:
    python3 benches/tour_highs.py [--run-bench] [--json] [--runs N] [--time-limit S]

Every instance in tests/data/tour-bench.json is solved again by HiGHS with the MILP of
tests/peer/highs_tour.py, N times (default 3); each run must be "Optimal" and cost what the
file records (`highs_cost`, to 1e-6). The HiGHS time is the median of the runs' wall times
of Highs.run (building the model in Python is not counted).

Our numbers are criterion medians read from
target/criterion/tour/<instance name>/new/estimates.json (bench group "tour", one function
per instance). `--run-bench` runs `cargo bench --bench tour` first; without it nothing is
built, and missing results are reported as missing.

Exits 1 if a ratio (HiGHS median / ours) is below the target of 10 or our 12-operator
instance takes 50 ms or more, 2 if criterion results are missing, HiGHS does not prove an
optimum or its cost differs from the recorded one.
"""

import argparse
import importlib.metadata
import importlib.util
import json
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data" / "tour-bench.json"
PEER = ROOT / "tests" / "peer" / "highs_tour.py"
CRITERION = ROOT / "target" / "criterion" / "tour"
TARGET_RATIO = 10.0
MAX_OURS_12_MS = 50.0
TOL = 1e-6


class Failure(Exception):
    pass


def load_peer():
    spec = importlib.util.spec_from_file_location("highs_tour", PEER)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def criterion_ms(name):
    """Our criterion median in milliseconds, or None if the file is missing."""
    path = CRITERION / name / "new" / "estimates.json"
    if not path.exists():
        return None, path
    try:
        ns = json.loads(path.read_text())["median"]["point_estimate"]
        return float(ns) * 1e-6, path
    except (OSError, KeyError, TypeError, ValueError) as e:
        raise Failure("cannot read %s (%s)" % (path.relative_to(ROOT), e))


def measure(peer, runs, time_limit):
    doc = json.loads(DATA.read_text())
    rows = []
    for d in doc["instances"]:
        inst = peer.parse_instance(d, len(rows))
        times = []
        for _ in range(runs):
            r = peer.solve(inst, time_limit)
            if r["highs_status"] != "Optimal":
                raise Failure("%s: HiGHS status %s" % (inst.name, r["highs_status"]))
            if abs(r["highs_cost"] - d["highs_cost"]) > TOL:
                raise Failure("%s: HiGHS cost %.12g, %s records %.12g"
                              % (inst.name, r["highs_cost"], DATA.relative_to(ROOT),
                                 d["highs_cost"]))
            times.append(r["highs_seconds"])
        ours, path = criterion_ms(inst.name)
        highs_s = statistics.median(times)
        rows.append({
            "name": inst.name,
            "operators": inst.n,
            "stations": inst.m,
            "capacity": inst.capacity,
            "cost": d["highs_cost"],
            "highs_median_s": highs_s,
            "highs_runs_s": times,
            "ours_median_ms": ours,
            "ratio": None if ours is None else highs_s / (ours * 1e-3),
            "criterion_file": str(path.relative_to(ROOT)),
        })
    return rows


def table(rows, header):
    lines = [header, "",
             "%-16s %3s %3s %3s %16s %16s %10s" % ("name", "n", "m", "C", "HiGHS median s",
                                                   "ours median ms", "ratio")]
    for r in rows:
        ours = "missing" if r["ours_median_ms"] is None else "%.4f" % r["ours_median_ms"]
        ratio = "-" if r["ratio"] is None else "%.1f" % r["ratio"]
        lines.append("%-16s %3d %3d %3d %16.4f %16s %10s"
                     % (r["name"], r["operators"], r["stations"], r["capacity"],
                        r["highs_median_s"], ours, ratio))
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run-bench", action="store_true",
                    help="run `cargo bench --bench tour` first (otherwise read existing results)")
    ap.add_argument("--json", action="store_true", help="print the numbers as one JSON object")
    ap.add_argument("--runs", type=int, default=3, help="HiGHS runs per instance (default 3)")
    ap.add_argument("--time-limit", type=float, default=60.0,
                    help="HiGHS time limit per run in seconds (default 60)")
    args = ap.parse_args(argv)
    if args.runs < 1:
        ap.error("--runs must be at least 1")

    try:
        if args.run_bench:
            # cargo's own output goes to stderr so that --json output stays parseable.
            subprocess.run(["cargo", "bench", "--bench", "tour"], cwd=ROOT, check=True,
                           stdout=sys.stderr)
        peer = load_peer()
        rows = measure(peer, args.runs, args.time_limit)
    except (Failure, OSError, ValueError, KeyError, subprocess.CalledProcessError) as e:
        print("FAIL: %s" % e, file=sys.stderr)
        return 2

    header = "HiGHS %s (highspy), python %s; %s, median of %d HiGHS runs" % (
        importlib.metadata.version("highspy"), sys.version.split()[0],
        DATA.relative_to(ROOT), args.runs)
    missing = [r["criterion_file"] for r in rows if r["ours_median_ms"] is None]
    low = ["%s %.1f" % (r["name"], r["ratio"]) for r in rows
           if r["ratio"] is not None and r["ratio"] < TARGET_RATIO]
    slow = ["%s %.3f ms" % (r["name"], r["ours_median_ms"]) for r in rows
            if r["operators"] == 12 and r["ours_median_ms"] is not None
            and r["ours_median_ms"] >= MAX_OURS_12_MS]
    if not any(r["operators"] == 12 for r in rows):
        print("FAIL: %s has no 12-operator instance" % DATA.relative_to(ROOT), file=sys.stderr)
        return 2

    if args.json:
        print(json.dumps({"highs_version": importlib.metadata.version("highspy"),
                          "runs": args.runs, "target_ratio": TARGET_RATIO,
                          "max_ours_12_ms": MAX_OURS_12_MS, "instances": rows}))
    else:
        print(table(rows, header))

    if missing:
        print("FAIL: our criterion results are missing: %s. Run `cargo bench --bench tour` "
              "first, or pass --run-bench." % ", ".join(missing), file=sys.stderr)
        return 2
    if low or slow:
        if low:
            print("FAIL: ratio below the target of %g: %s" % (TARGET_RATIO, ", ".join(low)),
                  file=sys.stderr)
        if slow:
            print("FAIL: our 12-operator tour takes %s (limit: under %g ms)"
                  % (", ".join(slow), MAX_OURS_12_MS), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
