#!/usr/bin/env python3
"""Exact refill tours solved as a MILP with HiGHS (highspy), the peer of our tour planner.

Usage:
    python3 tests/peer/highs_tour.py --instances FILE [--out FILE] [--time-limit S]
    python3 tests/peer/highs_tour.py --generate N [--seed S] [--solve] [--out FILE]
    python3 tests/peer/highs_tour.py --bench-set [--seed S] [--solve] [--out FILE]
    python3 tests/peer/highs_tour.py --check-brute N [--seed S]

The problem: a walk that starts at the depot `start`, visits every operator exactly once,
visits stations any number of times (each visit refills the vehicle to `capacity` tools),
serves at most `capacity` operators before the first station visit and between two
consecutive station visits, and ends at a station. Cost: the sum of Euclidean distances
between consecutive nodes. HiGHS solves a directed single-walk MILP with two flows (see
README.md, "Peer check against HiGHS"):

  x_a  arc a in the walk (binary; general integer on station-to-station arcs with
       --station-arcs),
  f_a  operators still to be served before the next refill, on arcs into operators
       (capacity: at most C leaving the depot or a station, -1 at each operator),
  g_a  operators still to be served in the whole walk, on arcs not into the end node
       (n leaving the depot, -1 at each operator, conserved at stations: every operator is
       reached from the depot); with --station-arcs, h_a, arcs still to be traversed,
       replaces g_a (every used arc, station-only cycles included, is reached).

Every instance gets `highs_cost` (the cost of `highs_order`, summed along the walk),
`highs_status` (HiGHS's model status; only "Optimal" counts), `highs_seconds` (wall time of
Highs.run) and `highs_order` (the walk after the depot, as labels "o1".."on" for operators
and "r1".."rm" for stations, 1-based in input order). The walk read from HiGHS's solution
is checked (every operator once, capacity, ends at a station, its cost equals HiGHS's
objective to 1e-6) before anything is written. Exits 1 if any status is not "Optimal" (the
output is still written) and 2 on bad input or a failed check.

--check-brute N compares the MILP (both arc sets) with a brute-force enumerator of all
operator orders and refill placements, and with a subset DP, on N random instances with at
most 6 operators (every fifth on a coarse grid so that points coincide); any difference
above 1e-6 prints the instance and exits 2. --check-dp does the same against the subset DP
for the instances being solved (any size the DP can hold in memory).
"""

import argparse
import importlib.metadata
import itertools
import json
import math
import os
import random
import re
import sys
import time

import highspy

TOL = 1e-6
BOX = ((0.0, 14.0), (0.0, 11.0), (0.5, 4.0))  # x, y, z in metres
BENCH_SEED = 20251212
# name, operators, stations, capacity
BENCH_SET = (("bench-4", 4, 2, 2), ("bench-8", 8, 2, 2), ("bench-12", 12, 2, 2),
             ("bench-10-cap3", 10, 1, 3))
HIGHS_FIELDS = ("highs_cost", "highs_status", "highs_seconds", "highs_order")


class CheckError(Exception):
    pass


# ---------------------------------------------------------------------------
# Instances
# ---------------------------------------------------------------------------

class Instance:
    def __init__(self, name, start, operators, stations, capacity):
        self.name = name
        self.start = tuple(start)
        self.operators = [tuple(p) for p in operators]
        self.stations = [tuple(p) for p in stations]
        self.capacity = capacity

    @property
    def n(self):
        return len(self.operators)

    @property
    def m(self):
        return len(self.stations)

    def to_json(self):
        return {"name": self.name, "start": list(self.start),
                "operators": [list(p) for p in self.operators],
                "stations": [list(p) for p in self.stations], "capacity": self.capacity}


def parse_point(v, what):
    if (not isinstance(v, list) or len(v) != 3
            or not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in v)
            or not all(math.isfinite(c) for c in v)):
        raise CheckError("%s: expected [x, y, z] of finite numbers, found %r" % (what, v))
    return tuple(float(c) for c in v)


def parse_instance(d, k):
    if not isinstance(d, dict):
        raise CheckError("instance %d: expected an object" % k)
    try:
        name = d["name"]
        start, operators, stations, cap = (d["start"], d["operators"], d["stations"],
                                           d["capacity"])
    except KeyError as e:
        raise CheckError("instance %d: missing field %s" % (k, e))
    if not isinstance(name, str):
        raise CheckError("instance %d: name must be a string" % k)
    if not isinstance(operators, list) or not isinstance(stations, list):
        raise CheckError("%s: operators and stations must be lists" % name)
    if not stations:
        raise CheckError("%s: at least one station is needed (the walk ends at one)" % name)
    if not isinstance(cap, int) or isinstance(cap, bool) or cap < 1:
        raise CheckError("%s: capacity must be an integer >= 1, found %r" % (name, cap))
    return Instance(name, parse_point(start, name + ".start"),
                    [parse_point(p, "%s.operators[%d]" % (name, i))
                     for i, p in enumerate(operators)],
                    [parse_point(p, "%s.stations[%d]" % (name, i))
                     for i, p in enumerate(stations)], cap)


def random_point(rng, grid=False):
    if grid:  # a 3 x 3 x 1 grid of whole metres: coincident points are common
        return [float(rng.randint(0, 2)), float(rng.randint(0, 2)), 1.0]
    return [round(rng.uniform(lo, hi), 3) for lo, hi in BOX]


def random_instance(rng, name, n, m, cap, grid=False):
    start = random_point(rng, grid)
    ops = [random_point(rng, grid) for _ in range(n)]
    stations = [random_point(rng, grid) for _ in range(m)]
    return Instance(name, start, ops, stations, cap)


def generate(count, seed):
    rng = random.Random(seed)
    out = []
    for k in range(1, count + 1):
        n, m, cap = rng.randint(3, 12), rng.randint(1, 3), rng.randint(1, 4)
        out.append(random_instance(rng, "rand-%d" % k, n, m, cap))
    return out


def bench_set(seed):
    rng = random.Random(seed)
    return [random_instance(rng, name, n, m, cap) for name, n, m, cap in BENCH_SET]


# ---------------------------------------------------------------------------
# Walks
# ---------------------------------------------------------------------------

def label_point(inst, label):
    idx = int(label[1:]) - 1
    return inst.operators[idx] if label[0] == "o" else inst.stations[idx]


def walk_cost(inst, order):
    at, total = inst.start, 0.0
    for lab in order:
        p = label_point(inst, lab)
        total += math.dist(at, p)
        at = p
    return total


def check_walk(inst, order):
    """Raises CheckError unless `order` (labels after the depot) is a valid walk."""
    seen, load = set(), inst.capacity
    for lab in order:
        kind, idx = lab[0], int(lab[1:])
        if kind == "o":
            if not 1 <= idx <= inst.n or idx in seen:
                raise CheckError("%s: operator %s repeated or unknown in %s"
                                 % (inst.name, lab, order))
            if load == 0:
                raise CheckError("%s: %s served with no tools left in %s"
                                 % (inst.name, lab, order))
            seen.add(idx)
            load -= 1
        elif kind == "r" and 1 <= idx <= inst.m:
            load = inst.capacity
        else:
            raise CheckError("%s: bad label %r" % (inst.name, lab))
    if len(seen) != inst.n:
        raise CheckError("%s: walk %s misses operators" % (inst.name, order))
    if not order or order[-1][0] != "r":
        raise CheckError("%s: walk %s does not end at a station" % (inst.name, order))


# ---------------------------------------------------------------------------
# The MILP
# ---------------------------------------------------------------------------

class Builder:
    """Columns and rows collected in Python, passed to HiGHS as one column-wise HighsLp."""

    def __init__(self):
        self.cost, self.lo, self.up, self.integer = [], [], [], []
        self.rows = []  # (lower, upper, [(col, coef)])

    def var(self, cost, lo, up, integer):
        self.cost.append(cost)
        self.lo.append(lo)
        self.up.append(up)
        self.integer.append(integer)
        return len(self.cost) - 1

    def row(self, lo, up, terms):
        self.rows.append((lo, up, terms))

    def lp(self):
        cols = [[] for _ in self.cost]
        for r, (_, _, terms) in enumerate(self.rows):
            for c, v in terms:
                cols[c].append((r, v))
        lp = highspy.HighsLp()
        lp.num_col_ = len(self.cost)
        lp.num_row_ = len(self.rows)
        lp.col_cost_ = self.cost
        lp.col_lower_ = self.lo
        lp.col_upper_ = self.up
        lp.row_lower_ = [r[0] for r in self.rows]
        lp.row_upper_ = [r[1] for r in self.rows]
        starts, index, value = [], [], []
        for col in cols:
            starts.append(len(index))
            for r, v in sorted(col):
                index.append(r)
                value.append(v)
        starts.append(len(index))
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.start_ = starts
        lp.a_matrix_.index_ = index
        lp.a_matrix_.value_ = value
        lp.integrality_ = [highspy.HighsVarType.kInteger if i else
                           highspy.HighsVarType.kContinuous for i in self.integer]
        return lp


def build_model(inst, station_arcs=False):
    """Node ids: 0 the depot, 1..n operators, n+1..n+m stations, n+m+1 the end node T.

    Returns (HighsLp, arcs, x columns); arcs[k] = (tail, head) is the arc of column x[k].
    """
    n, m, cap = inst.n, inst.m, inst.capacity
    depot, end = 0, n + m + 1
    ops = range(1, n + 1)
    sts = range(n + 1, n + m + 1)
    pts = [inst.start] + inst.operators + inst.stations

    arcs = [(depot, j) for j in ops] + [(depot, r) for r in sts]
    arcs += [(i, j) for i in ops for j in ops if i != j]
    arcs += [(i, r) for i in ops for r in sts]
    arcs += [(r, j) for r in sts for j in ops]
    if station_arcs:
        arcs += [(r, q) for r in sts for q in sts if r != q]
    arcs += [(r, end) for r in sts]

    def is_op(v):
        return 1 <= v <= n

    def is_st(v):
        return n < v <= n + m

    b = Builder()
    x = []
    for i, j in arcs:
        d = 0.0 if j == end else math.dist(pts[i], pts[j])
        many = is_st(i) and is_st(j)  # only station-to-station arcs may repeat
        # Repeating such an arc is dominated (triangle inequality), n + 1 is ample.
        x.append(b.var(d, 0.0, float(n + 1) if many else 1.0, True))

    out_of = {v: [] for v in range(n + m + 2)}
    into = {v: [] for v in range(n + m + 2)}
    for k, (i, j) in enumerate(arcs):
        out_of[i].append(k)
        into[j].append(k)

    # Degrees: depot out 1, operator in 1 and out 1, station in = out, end in 1.
    b.row(1.0, 1.0, [(x[k], 1.0) for k in out_of[depot]])
    for v in ops:
        b.row(1.0, 1.0, [(x[k], 1.0) for k in into[v]])
        b.row(1.0, 1.0, [(x[k], 1.0) for k in out_of[v]])
    for v in sts:
        b.row(0.0, 0.0, [(x[k], 1.0) for k in into[v]] + [(x[k], -1.0) for k in out_of[v]])
    b.row(1.0, 1.0, [(x[k], 1.0) for k in into[end]])
    # Valid cut: at least ceil(n / C) legs end at a station after an operator.
    if n:
        legs = [(x[k], 1.0) for k, (i, j) in enumerate(arcs) if is_op(i) and is_st(j)]
        b.row(float(-(-n // cap)), highspy.kHighsInf, legs)

    # f: operators still to serve before the next refill, on arcs into operators.
    f = {}
    for k, (i, j) in enumerate(arcs):
        if is_op(j):
            top = cap - 1 if is_op(i) else cap  # an operator tail has used one tool already
            f[k] = b.var(0.0, 0.0, float(top), False)
            b.row(-highspy.kHighsInf, 0.0, [(f[k], 1.0), (x[k], -float(top))])
            b.row(0.0, highspy.kHighsInf, [(f[k], 1.0), (x[k], -1.0)])
    for v in ops:
        b.row(1.0, 1.0, [(f[k], 1.0) for k in into[v]]
              + [(f[k], -1.0) for k in out_of[v] if k in f])

    if not station_arcs:
        # g: operators still to serve in the whole walk, on arcs not into the end node.
        g = {}
        for k, (i, j) in enumerate(arcs):
            if j != end:
                top = n - 1 if is_op(i) else n
                g[k] = b.var(0.0, 0.0, float(top), False)
                b.row(-highspy.kHighsInf, 0.0, [(g[k], 1.0), (x[k], -float(top))])
                if is_op(j):
                    b.row(0.0, highspy.kHighsInf, [(g[k], 1.0), (f[k], -1.0)])  # g >= f >= x
        b.row(float(n), float(n), [(g[k], 1.0) for k in out_of[depot]])
        for v in ops:
            b.row(1.0, 1.0, [(g[k], 1.0) for k in into[v]]
                  + [(g[k], -1.0) for k in out_of[v]])
        for v in sts:
            b.row(0.0, 0.0, [(g[k], 1.0) for k in into[v]]
                  + [(g[k], -1.0) for k in out_of[v] if k in g])
    else:
        # h: arcs still to traverse, counting the current one. The depot sends the walk's
        # length; every node keeps one unit per arc that enters it.
        big = float(3 * n + 3)  # 1 + n + (n + 1) + (n + 1) arcs at most
        rr = [(x[k], 1.0) for k, (i, j) in enumerate(arcs) if is_st(i) and is_st(j)]
        if rr:
            b.row(-highspy.kHighsInf, float(n + 1), rr)
        h = {}
        for k in range(len(arcs)):
            h[k] = b.var(0.0, 0.0, big, False)
            b.row(-highspy.kHighsInf, 0.0, [(h[k], 1.0), (x[k], -big)])
            b.row(0.0, highspy.kHighsInf, [(h[k], 1.0), (x[k], -1.0)])
        b.row(0.0, 0.0, [(h[k], 1.0) for k in out_of[depot]]
              + [(x[k], -1.0) for k in range(len(arcs))])
        for v in list(ops) + list(sts) + [end]:
            b.row(0.0, 0.0, [(h[k], 1.0) for k in into[v]]
                  + [(h[k], -1.0) for k in out_of[v]]
                  + [(x[k], -1.0) for k in into[v]])
    return b.lp(), arcs, x


_BANNER_SHOWN = False


def new_highs():
    """A silent Highs. The first construction prints a banner on the C-level stdout, which
    would corrupt JSON written there: send it to stderr instead."""
    global _BANNER_SHOWN
    if not _BANNER_SHOWN:
        sys.stdout.flush()
        saved = os.dup(1)
        os.dup2(2, 1)
        try:
            h = highspy.Highs()
        finally:
            os.dup2(saved, 1)
            os.close(saved)
        _BANNER_SHOWN = True
    else:
        h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    return h


def euler_walk(inst, arcs, counts):
    """The walk from the depot through every used arc (with multiplicity), as labels.
    Hierholzer's algorithm; at a station the lowest-numbered unused arc is taken first."""
    n, end = inst.n, inst.n + inst.m + 1
    adj = {}
    for (i, j), c in zip(arcs, counts):
        adj.setdefault(i, []).extend([j] * c)
    for v in adj:
        adj[v].sort(reverse=True)  # pop() takes the smallest head
    stack, trail = [0], []
    while stack:
        v = stack[-1]
        if adj.get(v):
            stack.append(adj[v].pop())
        else:
            trail.append(stack.pop())
    trail.reverse()
    if len(trail) != sum(counts) + 1 or trail[0] != 0 or trail[-1] != end:
        raise CheckError("%s: HiGHS's arcs do not form one walk from the depot to the end"
                         % inst.name)
    labels = []
    for v in trail[1:-1]:
        labels.append("o%d" % v if v <= n else "r%d" % (v - n))
    return labels


def solve(inst, time_limit=60.0, station_arcs=False):
    """HiGHS on one instance: {"highs_cost", "highs_status", "highs_seconds", "highs_order"}.
    A walk is checked against HiGHS's objective; CheckError if it does not agree."""
    lp, arcs, x = build_model(inst, station_arcs)
    h = new_highs()
    h.setOptionValue("time_limit", float(time_limit))
    h.setOptionValue("mip_rel_gap", 0.0)
    h.setOptionValue("mip_abs_gap", 1e-9)
    h.setOptionValue("random_seed", 0)
    h.passModel(lp)
    t0 = time.perf_counter()
    h.run()
    seconds = time.perf_counter() - t0
    status = h.modelStatusToString(h.getModelStatus())
    out = {"highs_cost": None, "highs_status": status, "highs_seconds": seconds,
           "highs_order": None}
    if h.getInfo().primal_solution_status != highspy.SolutionStatus.kSolutionStatusFeasible:
        return out
    vals = list(h.getSolution().col_value)
    counts = []
    for k in x:
        c = round(vals[k])
        if abs(vals[k] - c) > 1e-5:
            raise CheckError("%s: arc value %r is not integral" % (inst.name, vals[k]))
        counts.append(int(c))
    order = euler_walk(inst, arcs, counts)
    check_walk(inst, order)
    cost = walk_cost(inst, order)
    objective = h.getInfo().objective_function_value
    if abs(cost - objective) > TOL:
        raise CheckError("%s: walk %s costs %.12g, HiGHS's objective is %.12g"
                         % (inst.name, order, cost, objective))
    out["highs_cost"] = cost
    out["highs_order"] = order
    return out


# ---------------------------------------------------------------------------
# References: brute force and a subset DP
# ---------------------------------------------------------------------------

def legs(inst):
    """refill[a][b] = (min_r d(a,r) + d(r,b), r) for operators a, b; last[a] likewise for
    the final leg a -> nearest station."""
    n, m = inst.n, inst.m
    d_or = [[math.dist(inst.operators[a], inst.stations[r]) for r in range(m)]
            for a in range(n)]
    refill = [[min((d_or[a][r] + d_or[b][r], r) for r in range(m)) for b in range(n)]
              for a in range(n)]
    last = [min((d_or[a][r], r) for r in range(m)) for a in range(n)]
    return refill, last


def brute_force(inst):
    """Every operator order and every choice of refills between consecutive operators
    (best station for each refill, nearest station at the end). Returns (cost, order)."""
    n, cap = inst.n, inst.capacity
    if n == 0:
        c, r = min((math.dist(inst.start, p), r) for r, p in enumerate(inst.stations))
        return c, ["r%d" % (r + 1)]
    d = [[math.dist(p, q) for q in inst.operators] for p in inst.operators]
    d0 = [math.dist(inst.start, p) for p in inst.operators]
    refill, last = legs(inst)
    masks = []  # bit i set: refill between the i-th and (i+1)-th operator of the order
    for mask in range(1 << (n - 1)):
        run, ok = 1, True
        for i in range(n - 1):
            run = 1 if mask >> i & 1 else run + 1
            if run > cap:
                ok = False
                break
        if ok:
            masks.append(mask)
    best = (math.inf, None, None)
    for perm in itertools.permutations(range(n)):
        for mask in masks:
            c = d0[perm[0]]
            for i in range(n - 1):
                a, b2 = perm[i], perm[i + 1]
                c += refill[a][b2][0] if mask >> i & 1 else d[a][b2]
            c += last[perm[-1]][0]
            if c < best[0]:
                best = (c, perm, mask)
    c, perm, mask = best
    order = []
    for i, a in enumerate(perm):
        order.append("o%d" % (a + 1))
        if i < n - 1 and mask >> i & 1:
            order.append("r%d" % (refill[a][perm[i + 1]][1] + 1))
    order.append("r%d" % (last[perm[-1]][1] + 1))
    return c, order


def subset_dp(inst):
    """Minimum cost by DP over (served set, last operator, operators served since the last
    refill). Returns the cost only."""
    n, cap = inst.n, inst.capacity
    if n == 0:
        return min(math.dist(inst.start, p) for p in inst.stations)
    d = [[math.dist(p, q) for q in inst.operators] for p in inst.operators]
    refill, last = legs(inst)
    rf = [[refill[a][b][0] for b in range(n)] for a in range(n)]
    inf = math.inf
    # dp[mask][i * cap + (k - 1)]
    dp = [None] * (1 << n)
    for j in range(n):
        row = [inf] * (n * cap)
        row[j * cap] = math.dist(inst.start, inst.operators[j])
        dp[1 << j] = row
    for mask in range(1, 1 << n):
        row = dp[mask]
        if row is None:
            continue
        free = [j for j in range(n) if not mask >> j & 1]
        for i in range(n):
            base = i * cap
            for k in range(1, cap + 1):
                c = row[base + k - 1]
                if c == inf:
                    continue
                for j in free:
                    nm = mask | 1 << j
                    nrow = dp[nm]
                    if nrow is None:
                        nrow = dp[nm] = [inf] * (n * cap)
                    if k < cap:
                        v = c + d[i][j]
                        if v < nrow[j * cap + k]:
                            nrow[j * cap + k] = v
                    v = c + rf[i][j]
                    if v < nrow[j * cap]:
                        nrow[j * cap] = v
        if mask != (1 << n) - 1:
            dp[mask] = None  # done with it
    full = dp[(1 << n) - 1]
    return min(full[i * cap + k] + last[i][0] for i in range(n) for k in range(cap))


def check_brute(count, seed, time_limit):
    rng = random.Random(seed)
    worst = 0.0
    t_model = {False: 0.0, True: 0.0}
    sizes = {}
    for k in range(1, count + 1):
        grid = k % 5 == 0
        n, m, cap = rng.randint(1, 6), rng.randint(1, 3), rng.randint(1, 4)
        inst = random_instance(rng, "small-%d" % k, n, m, cap, grid)
        ref, ref_order = brute_force(inst)
        check_walk(inst, ref_order)
        if abs(walk_cost(inst, ref_order) - ref) > 1e-9:
            raise CheckError("%s: brute force's order %s does not cost %r"
                             % (inst.name, ref_order, ref))
        dp = subset_dp(inst)
        results = {"brute_force": ref, "subset_dp": dp}
        for station_arcs in (False, True):
            r = solve(inst, time_limit, station_arcs)
            t_model[station_arcs] += r["highs_seconds"]
            key = "highs_station_arcs" if station_arcs else "highs"
            if r["highs_status"] != "Optimal":
                raise CheckError("%s: HiGHS status %s (%s)" % (inst.name, r["highs_status"],
                                                               key))
            results[key] = r["highs_cost"]
            results[key + "_order"] = r["highs_order"]
        for key in ("subset_dp", "highs", "highs_station_arcs"):
            diff = abs(results[key] - ref)
            worst = max(worst, diff)
            if diff > TOL:
                print(json.dumps(inst.to_json()), file=sys.stderr)
                print(json.dumps(results), file=sys.stderr)
                raise CheckError("MISMATCH on %s: %s = %.12g, brute force = %.12g (order %s)"
                                 % (inst.name, key, results[key], ref, ref_order))
        sizes[n] = sizes.get(n, 0) + 1
    print("check-brute: %d instances (seed %d; operators: %s; every 5th on a grid), HiGHS "
          "(both arc sets) = subset DP = brute force, largest difference %.3g; HiGHS time "
          "%.2f s (station arcs %.2f s)"
          % (count, seed, ", ".join("%d x%d" % (n, c) for n, c in sorted(sizes.items())),
             worst, t_model[False], t_model[True]), file=sys.stderr)


# ---------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------

def solve_all(doc, insts, args):
    bad = []
    for d, inst in zip(doc["instances"], insts):
        r = solve(inst, args.time_limit, args.station_arcs)
        for key in HIGHS_FIELDS:
            d.pop(key, None)
        r["highs_seconds"] = round(r["highs_seconds"], 6)
        d.update(r)
        if r["highs_status"] != "Optimal":
            bad.append("%s: %s" % (inst.name, r["highs_status"]))
        elif args.check_dp:
            ref = subset_dp(inst)
            if abs(ref - r["highs_cost"]) > TOL:
                raise CheckError("MISMATCH on %s: HiGHS %.12g, subset DP %.12g"
                                 % (inst.name, r["highs_cost"], ref))
        print("%-16s n=%-2d m=%d C=%d  %-8s cost %-14s %.3f s  %s"
              % (inst.name, inst.n, inst.m, inst.capacity, r["highs_status"],
                 "%.6f" % r["highs_cost"] if r["highs_cost"] is not None else "-",
                 r["highs_seconds"], " ".join(r["highs_order"] or [])), file=sys.stderr)
    doc["highs_version"] = importlib.metadata.version("highspy")
    return bad


def dumps(doc):
    """JSON with two-space indentation and every innermost list (points, walks) on one line."""
    text = json.dumps(doc, indent=2)
    flat = re.compile(r"\[\s*((?:(?:-?[\d.eE+-]+|\"[or]\d+\")\s*,\s*)*"
                      r"(?:-?[\d.eE+-]+|\"[or]\d+\"))\s*\]")
    return flat.sub(lambda m: "[" + re.sub(r",\s*", ", ", m.group(1)) + "]", text) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--instances", metavar="FILE", help="solve the instances in FILE")
    src.add_argument("--generate", type=int, metavar="N", help="write N random instances")
    src.add_argument("--bench-set", action="store_true",
                     help="write the tour benchmark instances (%s)"
                     % ", ".join(b[0] for b in BENCH_SET))
    src.add_argument("--check-brute", type=int, metavar="N",
                     help="compare with brute force on N small random instances")
    ap.add_argument("--seed", type=int, default=None,
                    help="random seed (default 0; %d for --bench-set)" % BENCH_SEED)
    ap.add_argument("--solve", action="store_true",
                    help="with --generate/--bench-set: also solve the instances")
    ap.add_argument("--out", metavar="FILE", help="output JSON (default stdout)")
    ap.add_argument("--time-limit", type=float, default=60.0, metavar="S",
                    help="HiGHS time limit per instance in seconds (default 60)")
    ap.add_argument("--station-arcs", action="store_true",
                    help="also give HiGHS station-to-station arcs (general integer)")
    ap.add_argument("--check-dp", action="store_true",
                    help="check every optimal cost against the subset DP")
    args = ap.parse_args(argv)

    try:
        if args.check_brute is not None:
            check_brute(args.check_brute, 0 if args.seed is None else args.seed,
                        args.time_limit)
            return 0
        if args.instances:
            with open(args.instances) as fh:
                doc = json.load(fh)
            if not isinstance(doc, dict) or not isinstance(doc.get("instances"), list):
                raise CheckError("%s: expected {\"instances\": [...]}" % args.instances)
            insts = [parse_instance(d, k) for k, d in enumerate(doc["instances"])]
            solving = True
        else:
            if args.bench_set:
                seed = BENCH_SEED if args.seed is None else args.seed
                insts = bench_set(seed)
                how = "--bench-set --seed %d" % seed
            else:
                seed = 0 if args.seed is None else args.seed
                insts = generate(args.generate, seed)
                how = "--generate %d --seed %d" % (args.generate, seed)
            doc = {"generator": "tests/peer/highs_tour.py " + how, "seed": seed,
                   "box": [list(b) for b in BOX],
                   "instances": [i.to_json() for i in insts]}
            solving = args.solve
        bad = solve_all(doc, insts, args) if solving else []
    except (CheckError, OSError, ValueError) as e:
        print("FAIL: %s" % e, file=sys.stderr)
        return 2

    text = dumps(doc)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text)
    else:
        sys.stdout.write(text)
    if bad:
        print("FAIL: not optimal: %s" % "; ".join(bad), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
