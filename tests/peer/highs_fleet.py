#!/usr/bin/env python3
"""A fleet's tour (who serves whom, each vehicle's order and refills) solved as a MILP with
HiGHS (highspy): the peer of our joint tour, minimizing the makespan.

Usage:
    python3 tests/peer/highs_fleet.py --instances FILE --out FILE [--time-limit S]

Each instance: {"name", "operators": n, "stations": m, "handover_dwell", "refill_dwell",
"vehicles": [{"capacity": C, "cost": [[...], ...]}, ...]}. A vehicle's `cost` is its
(1 + n + m)-square matrix of directed costs in seconds: node 0 its start, 1..n the operators,
n+1..n+m the stations. Every operator is served once, by one vehicle; each vehicle starts
with C tools, serves at most C operators between station visits (each visit refills), and
ends at a station; a vehicle that serves nobody flies from its start to a station. The
vehicles end at distinct stations when there are at least as many stations as vehicles. A
vehicle's time is its legs plus T_han per handover plus T_rs per refill (every station visit
but the last). Minimize the largest time.

The model, per vehicle v:

  x_va   arc a of v's walk (binary): start->operator, operator->operator,
         operator->station, station->operator, station->end
  e_vr   v serves nobody and flies start->r (binary)
  f_va   tools left on arriving at an operator (capacity flow, as tests/peer/highs_tour.py)
  g_va   operators v has still to serve, on arcs not into the end (connectivity flow: it
         leaves the start equal to the operators v serves, drops one at each)
  z      the makespan, >= every vehicle's time

Every instance gets `highs_makespan`, `highs_status` (only "Optimal" counts),
`highs_seconds`, `highs_times` (each vehicle's time, read from the solution) and
`highs_served` (each vehicle's operators, 0-based). The times are checked against the
objective (their largest equals it to 1e-6) before anything is written. Exits 1 if a status
is not "Optimal" (the output is still written) and 2 on bad input or a failed check.
"""

import argparse
import importlib.metadata
import json
import os
import sys
import time

import highspy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from highs_tour import Builder, CheckError, new_highs  # noqa: E402

TOL = 1e-6


def parse(d, k):
    try:
        n, m = int(d["operators"]), int(d["stations"])
        th, tr = float(d["handover_dwell"]), float(d["refill_dwell"])
        vehicles = d["vehicles"]
        name = d["name"]
    except (KeyError, TypeError, ValueError) as e:
        raise CheckError("instance %d: missing or bad field (%s)" % (k, e))
    if m < 1 or not vehicles:
        raise CheckError("%s: needs a station and a vehicle" % name)
    for i, v in enumerate(vehicles):
        c = v.get("cost")
        if (not isinstance(c, list) or len(c) != 1 + n + m
                or any(not isinstance(r, list) or len(r) != 1 + n + m for r in c)):
            raise CheckError("%s: vehicle %d: cost must be a %d-square matrix" % (name, i, 1 + n + m))
        if not isinstance(v.get("capacity"), int) or v["capacity"] < 1:
            raise CheckError("%s: vehicle %d: capacity must be an integer >= 1" % (name, i))
    return name, n, m, th, tr, vehicles


def solve(inst, time_limit):
    name, n, m, th, tr, vehicles = inst
    nv = len(vehicles)
    ops = range(1, n + 1)
    sts = range(n + 1, n + m + 1)
    end = n + m + 1
    b = Builder()
    z = b.var(1.0, 0.0, highspy.kHighsInf, False)
    into_op = {q: [] for q in ops}  # every vehicle's x columns into operator q
    ends_at = {r: [] for r in sts}  # every vehicle's columns ending at station r
    per_vehicle = []
    for v, veh in enumerate(vehicles):
        c, cap = veh["cost"], veh["capacity"]
        arcs = [(0, q) for q in ops]
        arcs += [(i, j) for i in ops for j in ops if i != j]
        arcs += [(i, r) for i in ops for r in sts]
        arcs += [(r, q) for r in sts for q in ops]
        arcs += [(r, end) for r in sts]
        x = [b.var(0.0, 0.0, 1.0, True) for _ in arcs]
        e = {r: b.var(0.0, 0.0, 1.0, True) for r in sts}
        out_of = {u: [] for u in range(end + 1)}
        into = {u: [] for u in range(end + 1)}
        for k, (i, j) in enumerate(arcs):
            out_of[i].append(k)
            into[j].append(k)
        for q in ops:
            into_op[q] += [x[k] for k in into[q]]
            b.row(0.0, 0.0, [(x[k], 1.0) for k in into[q]] + [(x[k], -1.0) for k in out_of[q]])
        for r in sts:
            b.row(0.0, 0.0, [(x[k], 1.0) for k in into[r]] + [(x[k], -1.0) for k in out_of[r]])
            ends_at[r] += [e[r]] + [x[k] for k in out_of[r] if arcs[k][1] == end]
        walk = [(x[k], 1.0) for k in out_of[0]]
        # The start: one walk or one idle flight.
        b.row(1.0, 1.0, walk + [(e[r], 1.0) for r in sts])
        # A walk ends once.
        b.row(0.0, 0.0, [(x[k], 1.0) for k in into[end]] + [(col, -1.0) for col, _ in walk])
        # f: tools left on arriving at an operator.
        f = {}
        for k, (i, j) in enumerate(arcs):
            if 1 <= j <= n:
                top = cap - 1 if 1 <= i <= n else cap
                f[k] = b.var(0.0, 0.0, float(top), False)
                b.row(-highspy.kHighsInf, 0.0, [(f[k], 1.0), (x[k], -float(top))])
                b.row(0.0, highspy.kHighsInf, [(f[k], 1.0), (x[k], -1.0)])
        for q in ops:
            b.row(0.0, 0.0, [(f[k], 1.0) for k in into[q]]
                  + [(f[k], -1.0) for k in out_of[q] if k in f]
                  + [(x[k], -1.0) for k in into[q]])
        # g: operators still to serve, leaving the start equal to those v serves.
        g = {}
        for k, (i, j) in enumerate(arcs):
            if j != end:
                g[k] = b.var(0.0, 0.0, float(n), False)
                b.row(-highspy.kHighsInf, 0.0, [(g[k], 1.0), (x[k], -float(n))])
        served = [(x[k], 1.0) for q in ops for k in into[q]]
        b.row(0.0, 0.0, [(g[k], 1.0) for k in out_of[0]] + [(col, -1.0) for col, _ in served])
        for q in ops:
            b.row(0.0, 0.0, [(g[k], 1.0) for k in into[q]]
                  + [(g[k], -1.0) for k in out_of[q]]
                  + [(x[k], -1.0) for k in into[q]])
        for r in sts:
            b.row(0.0, 0.0, [(g[k], 1.0) for k in into[r]]
                  + [(g[k], -1.0) for k in out_of[r] if k in g])
        # The time: legs, a dwell per handover, a refill per station visit but the last.
        terms = []
        for k, (i, j) in enumerate(arcs):
            w = 0.0 if j == end else c[i][j]
            if 1 <= j <= n:
                w += th
            elif j in sts:
                w += tr
            terms.append((x[k], w))
        terms += [(col, -tr) for col, _ in walk]
        terms += [(e[r], c[0][r]) for r in sts]
        merged = {}
        for col, w in terms:
            merged[col] = merged.get(col, 0.0) + w
        terms = sorted(merged.items())
        b.row(-highspy.kHighsInf, 0.0, terms + [(z, -1.0)])
        per_vehicle.append((arcs, x, e, terms))
    for q in ops:
        b.row(1.0, 1.0, [(col, 1.0) for col in into_op[q]])
    if m >= nv:
        for r in sts:
            b.row(-highspy.kHighsInf, 1.0, [(col, 1.0) for col in ends_at[r]])
    h = new_highs()
    h.passModel(b.lp())
    h.setOptionValue("time_limit", float(time_limit))
    h.setOptionValue("mip_rel_gap", 0.0)
    h.setOptionValue("mip_abs_gap", 1e-9)
    t0 = time.perf_counter()
    h.run()
    seconds = time.perf_counter() - t0
    status = h.modelStatusToString(h.getModelStatus())
    out = {"highs_makespan": None, "highs_status": status, "highs_seconds": seconds,
           "highs_times": None, "highs_served": None}
    if h.getInfo().primal_solution_status != highspy.SolutionStatus.kSolutionStatusFeasible:
        return out
    vals = list(h.getSolution().col_value)
    times, served = [], []
    for arcs, x, e, terms in per_vehicle:
        times.append(sum(w * round(vals[col]) for col, w in terms))
        served.append(sorted(j - 1 for k, (i, j) in enumerate(arcs)
                             if 1 <= j <= n and round(vals[x[k]]) == 1))
    if sorted(q for s in served for q in s) != list(range(n)):
        raise CheckError("%s: the vehicles serve %s, not every operator once" % (name, served))
    makespan = max(times)
    objective = h.getInfo().objective_function_value
    if abs(makespan - objective) > TOL:
        raise CheckError("%s: the largest time %.12g is not HiGHS's objective %.12g"
                         % (name, makespan, objective))
    out.update(highs_makespan=makespan, highs_times=times, highs_served=served)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--instances", metavar="FILE", required=True, help="the instances")
    ap.add_argument("--out", metavar="FILE", required=True, help="output JSON")
    ap.add_argument("--time-limit", type=float, default=120.0, metavar="S",
                    help="HiGHS time limit per instance in seconds (default 120)")
    args = ap.parse_args(argv)
    try:
        with open(args.instances) as fh:
            doc = json.load(fh)
        if not isinstance(doc, dict) or not isinstance(doc.get("instances"), list):
            raise CheckError("%s: expected {\"instances\": [...]}" % args.instances)
        bad = []
        for k, d in enumerate(doc["instances"]):
            inst = parse(d, k)
            r = solve(inst, args.time_limit)
            r["highs_seconds"] = round(r["highs_seconds"], 6)
            d.update(r)
            if r["highs_status"] != "Optimal":
                bad.append("%s: %s" % (inst[0], r["highs_status"]))
            print("%-14s V=%d n=%d m=%d  %-8s makespan %s  %.2f s" % (
                inst[0], len(inst[5]), inst[1], inst[2], r["highs_status"],
                "%.6f" % r["highs_makespan"] if r["highs_makespan"] is not None else "-",
                r["highs_seconds"]), file=sys.stderr)
        doc["highs_version"] = importlib.metadata.version("highspy")
    except (CheckError, OSError, ValueError) as e:
        print("FAIL: %s" % e, file=sys.stderr)
        return 2
    with open(args.out, "w") as fh:
        json.dump(doc, fh)
    if bad:
        print("FAIL: not optimal: %s" % "; ".join(bad), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
