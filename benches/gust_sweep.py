#!/usr/bin/env python3
"""Gust sweep: does replanning ever do worse than flying on?

Usage:
    python3 benches/gust_sweep.py [--bin PATH] [--mission FILE] [--speed K]
        [--autopilot px4 ardupilot] [--times T ...] [--no-dwells] [--gust N,E,D ...]
        [--duration S] [--fly-args "ARGS"] [--latency MEDIAN_MS MAX_MS] [--json]

Every case is one gust, aimed in mission time (`--gust m+T,DURATION,N,E,D`: T seconds after
the plan starts, so it hits the same part of the plan on either autopilot), flown twice in
the built-in sim (`handover demo`): with replanning and with `--no-replan`. Both fly the same
plan file (planned once, so that planning time cannot shift anything). Each flown trajectory
is scored from its own flight log (`handover inspect LOG`, the exact mission robustness of the
telemetry), and the replans' planning times are read from the flight's summary.

Defaults: 6 mission times (3, 6, 9, 12, 15, 18 s), and one second into each dwell of the
plan (read from the plan file: the gust breaks that dwell), x 2 directions (6 m/s north or
east, for 2 s), on the mock-up, at 2x real time: 18 cases per autopilot. `--fly-args` adds
flags to the replanning runs (e.g. `--replan-search 0` for the inherited schedule).

Targets (docs/performance.md, "Gust sweep"):
- in every case, rho with replanning >= rho without, minus 0.005;
- strictly more cases satisfied with replanning;
- no replan discarded for lateness;
- no case ends with an operator unserved while the vehicle was safe to continue;
- replan planning time: median and max under `--latency` (150 ms, 400 ms by default: a
  re-timed replan searches for up to 0.08 s).
The script prints every case and the verdict on each target; it exits 1 if one is missed.
"""

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile


def run(cmd):
    return subprocess.run(cmd, capture_output=True, text=True)


def rho_of(text):
    for line in reversed(text.strip().splitlines()):
        m = re.match(r"rho (?:= |in \[)(-?[0-9.inf]+)", line.strip())
        if m:
            try:
                return float(m.group(1))
            except ValueError:
                return float("-inf")
    return None


def fly(bin_, mission, plan, ap, speed, gust, log, replan, extra):
    cmd = [bin_, "demo", mission, "--autopilot", ap, "--speed", str(speed),
           "--plan", plan, "--gust", gust, "--log", log, "--quiet"]
    if replan:
        cmd += extra
    else:
        cmd.append("--no-replan")
    r = run(cmd)
    i = run([bin_, "inspect", log])
    out = r.stdout
    taken = sum(1 for l in out.splitlines() if l.startswith("replan: at ") and "took over" in l)
    ms = [float(x) for x in re.findall(r"planned in ([0-9.]+) ms", out)]
    outcome = next((l[len("outcome: "):] for l in out.splitlines() if l.startswith("outcome: ")), "?")
    served = [l.split()[1] for l in out.splitlines()
              if l.startswith("  handover ")]
    late = sum(1 for l in out.splitlines()
               if l.startswith("replan: at ") and "too near the end to join" in l)
    return {
        "code": r.returncode,
        "rho": rho_of(i.stdout) if i.returncode == 0 else None,
        "taken": taken,
        "planned_ms": ms,
        "outcome": outcome,
        "served": served,
        "discarded_late": late,
        "stderr": r.stderr[-400:] if r.returncode not in (0, 3) else "",
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bin", default=os.path.join("target", "release", "handover"))
    ap.add_argument("--mission", default="missions/mockup.toml")
    ap.add_argument("--speed", type=float, default=2.0)
    ap.add_argument("--autopilot", nargs="+", default=["px4", "ardupilot"])
    ap.add_argument("--times", nargs="+", type=float, default=[3, 6, 9, 12, 15, 18])
    ap.add_argument("--no-dwells", action="store_true",
                    help="leave out the gusts one second into each dwell of the plan")
    ap.add_argument("--fly-args", default="", help="flags added to the replanning runs")
    ap.add_argument("--latency", nargs=2, type=float, default=[150.0, 400.0],
                    metavar=("MEDIAN_MS", "MAX_MS"))
    ap.add_argument("--gust", nargs="+", default=["6,0,0", "0,6,0"],
                    help="gust velocities N,E,D (m/s)")
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()

    tmp = tempfile.mkdtemp(prefix="gust-sweep-")
    plan = os.path.join(tmp, "plan.json")
    p = run([a.bin, "plan", a.mission, "--out", plan])
    if p.returncode != 0:
        sys.exit(f"FAIL: `handover plan {a.mission}` exit {p.returncode}: {p.stderr}")
    operators = len(re.findall(r"^\[\[operators\]\]", open(a.mission).read(), re.M))
    times = list(a.times)
    if not a.no_dwells:
        # One second into each dwell: handovers and refills (the end is no dwell).
        seq = json.load(open(plan))["sequence"]
        times += [round(x["start"] + 1.0, 2) for x in seq if x["kind"] != "end"]
    extra = a.fly_args.split()

    cases = []
    for autopilot in a.autopilot:
        for t in times:
            for g in a.gust:
                gust = f"m+{t},{a.duration},{g}"
                row = {"autopilot": autopilot, "gust": gust}
                for replan in (True, False):
                    log = os.path.join(tmp, f"{autopilot}-{t}-{g.replace(',', '_')}-{replan}.mcap")
                    row["replan" if replan else "watch"] = fly(
                        a.bin, a.mission, plan, autopilot, a.speed, gust, log, replan, extra)
                cases.append(row)
                if not a.json:
                    r, w = row["replan"], row["watch"]
                    print(f"{autopilot:9} {gust:22} replan rho {r['rho']:+.3f} ({r['taken']} taken, "
                          f"{len(r['served'])}/{operators} served)  watch rho {w['rho']:+.3f} "
                          f"({len(w['served'])}/{operators} served)  {r['outcome'][:60]}", flush=True)

    def val(x):
        return x if x is not None else float("-inf")

    worse = [c for c in cases if val(c["replan"]["rho"]) < val(c["watch"]["rho"]) - 0.005]
    late = sum(c["replan"]["discarded_late"] for c in cases)
    sat_r = sum(1 for c in cases if val(c["replan"]["rho"]) > 0)
    sat_w = sum(1 for c in cases if val(c["watch"]["rho"]) > 0)
    unserved = [c for c in cases
                if len(c["replan"]["served"]) < operators
                and "SAFE STATE NOT CONFIRMED" not in c["replan"]["outcome"]]
    ms = [x for c in cases for x in c["replan"]["planned_ms"]]
    med = statistics.median(ms) if ms else 0.0
    mx = max(ms) if ms else 0.0
    verdict = {
        "never_worse": not worse,
        "more_satisfied": sat_r > sat_w,
        "none_discarded_late": late == 0,
        "nobody_left_unserved": not unserved,
        "latency": med < a.latency[0] and mx < a.latency[1],
    }
    summary = {
        "cases": len(cases), "satisfied_with_replanning": sat_r, "satisfied_watching": sat_w,
        "worse_by_more_than_0.005": [c["gust"] + " " + c["autopilot"] for c in worse],
        "discarded_late": late,
        "unserved": [c["gust"] + " " + c["autopilot"] for c in unserved],
        "replans": len(ms), "planned_ms_median": med, "planned_ms_max": mx,
        "verdict": verdict,
    }
    if a.json:
        print(json.dumps({"cases": cases, "summary": summary}, indent=1))
    else:
        print(f"\n{len(cases)} cases: satisfied {sat_r} with replanning, {sat_w} watching only")
        print(f"worse with replanning by more than 0.005: {len(worse)} {summary['worse_by_more_than_0.005']}")
        print(f"replans discarded for lateness: {late}")
        print(f"an operator unserved while safe: {len(unserved)} {summary['unserved']}")
        print(f"replans planned: {len(ms)}, median {med:.0f} ms, max {mx:.0f} ms")
        for k, v in verdict.items():
            print(f"  {k}: {'met' if v else 'NOT met'}")
    sys.exit(0 if all(verdict.values()) else 1)


if __name__ == "__main__":
    main()
