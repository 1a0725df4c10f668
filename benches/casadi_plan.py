#!/usr/bin/env python3
"""The seed's planner (CasADi + IPOPT, its Eq. 2) beside ours on the mock-up mission.

Usage:
    python3 benches/casadi_plan.py [--mission FILE] [--bin PATH] [--k K]
        [--energy-weight W ...] [--ours-flags "FLAGS" ...] [--guess CSV]
        [--windows direct|suffix] [--max-iter N] [--keep DIR] [--json] [--no-check]

The seed's problem, rebuilt with CasADi (SX) and solved by IPOPT with a limited-memory
(L-BFGS) Hessian, as the seed does:

    maximize  rho_LSE(p) - W * E,    E = sum_k ||a_k||^2 T_s
    over      p, v (N+1 x 3), a (N x 3)
    s.t.      p_{k+1} = p_k + T_s v_k + T_s^2/2 a_k,  v_{k+1} = v_k + T_s a_k,
              p_0 = start, v_0 = v_N = 0, |v_k^j| <= vmax^j, |a_k^j| <= amax^j.

rho_LSE is the LSE smooth robustness (temperature k, default 200) of the mission formula
of docs/stl.md restricted to ONE sequence, the tour's (`handover tour --json`):

    safety and eventually[0,T_N](t_1 and eventually[d_1,T_N](t_2 and ... (end)))

written symbolically node by node: every and/or/always/eventually/once is an LSE min or max
over its operands or window samples, in_box is the LSE min of its 6 faces, `not in_box` its
negation. The strict end-of-trace convention makes a start whose later dwells do not fit
-inf, which adds nothing to an LSE max, so each eventually window is restricted to the starts
where the rest of the sequence fits: the same function, without infinities.

The initial guess is ours (`handover plan MISSION --guess-only --csv`), in the role of the
seed's motion primitives. The smooth robustness of the guess is checked against
`handover eval --json` (key "lse"), which evaluates the same formula (a warning if they
differ by more than 1e-6).

--windows suffix computes the windows that run to a fixed last sample (every eventually
window, the end task's always) by suffix recursion, smax(x_j..x_M) = smax2(x_j,
smax(x_{j+1}..x_M)): LSE is associative, so it is the same function with a graph of O(N)
instead of O(N^2) nodes. The default, direct, writes every window over its samples.

Each solution is written as a trajectory CSV (docs/trajectory-csv.md) and scored with our
exact scorer (`handover eval MISSION CSV --json`: rho, energy, feasible). Times: "build" is
the symbolic construction plus nlpsol; "solve" is the IPOPT call (wall clock, including
CasADi's derivative generation on first use); "total" is their sum. Reading the mission,
running our tour and guess and scoring are not counted. IPOPT's return status and iteration
count are reported, not judged: whatever its status, its last iterate is what is scored.

Ours: `handover plan MISSION --json FLAGS` for each setting; its JSON gives rho, energy,
feasible and times.total (when times.total is missing, the process's wall time is used).
Settings pair CasADi's weight W with our flags, in order. Defaults: W = 0 with
`--energy-weight 0`, and W = 0.01 with `--min-rho 0.172`; given weights without
--ours-flags pair each with `--energy-weight W`. In our flags, `{casadi_rho}` and
`{casadi_energy}` stand for CasADi's exact rho and E at the same setting, e.g.
`--ours-flags "--min-rho {casadi_rho}"`.

"ours dominates" means rho_ours >= rho_CasADi - 1e-6, E_ours <= E_CasADi + 1e-6 and ours
feasible. The speed ratio is CasADi total / ours total.

Exits 0 when every setting passes (or ours is not available yet: `plan` rejects --json or
the flags; prints "ours: not available"), 1 when ours is available and at some setting does
not dominate or is less than 20 times faster (--no-check: report only), 2 on any other
failure (CasADi raises, `handover` prints no JSON, the mission is not what this reads).
"""

import argparse
import csv
import importlib.metadata
import json
import math
import shlex
import subprocess
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
MISSION = ROOT / "missions" / "mockup.toml"
BINARY = ROOT / "target" / "release" / "handover"
TARGET_RATIO = 20.0
DOMINANCE_TOL = 1e-6
LSE_CHECK_TOL = 1e-6
DEFAULT_SETTINGS = [(0.0, "--energy-weight 0"), (0.01, "--energy-weight 0.025")]
# What the seed's CasADi planner is reported to reach elsewhere: weight -> (rho, E).
SEED_REPORTED = {0.0: (0.191, 13.1), 0.01: (0.172, 4.69)}
# The binary is rebuilt from time to time: retry a run that cannot start.
RETRIES, RETRY_SLEEP = 20, 3.0


class Failure(Exception):
    pass


# ---------------------------------------------------------------------------------------
# Our binary


def handover(binary, *args):
    """Run `handover ARGS`; returns (CompletedProcess, wall seconds)."""
    cmd = [str(binary), *map(str, args)]
    last = None
    for _ in range(RETRIES):
        try:
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
            return proc, time.perf_counter() - t0
        except OSError as e:  # missing, busy or half-written while cargo rebuilds it
            last = e
            time.sleep(RETRY_SLEEP)
    raise Failure("cannot run %s (%s)" % (binary, last))


def handover_json(binary, *args):
    proc, _ = handover(binary, *args)
    try:
        return json.loads(proc.stdout)
    except ValueError:
        raise Failure("`handover %s` (exit %d) printed no JSON: %s"
                      % (" ".join(map(str, args)), proc.returncode, proc.stderr.strip()))


# ---------------------------------------------------------------------------------------
# The mission


@dataclass
class Box:
    lo: tuple
    hi: tuple
    yaw: float = 0.0


@dataclass
class Mission:
    name: str
    ts: float
    n: int          # N: samples 0..N
    n_han: int
    n_rs: int
    n_app: int
    start: tuple
    vmax: tuple
    amax: tuple
    workspace: Box
    avoid: list     # obstacles, then every operator's body and behind region
    stations: dict  # name -> Box
    operators: dict  # name -> (handover Box, [approach Box])


def samples(seconds, ts, what):
    r = seconds / ts
    if abs(r - round(r)) > 1e-9:
        raise Failure("%s = %g s is not a whole number of samples of %g s" % (what, seconds, ts))
    return int(round(r))


def per_axis(value):
    return tuple(float(v) for v in value) if isinstance(value, list) else (float(value),) * 3


def read_box(d, what):
    if not isinstance(d, dict) or "min" not in d or "max" not in d:
        raise Failure("%s: this script reads explicit boxes only (min, max, yaw); "
                      "write the mission's boxes out (`handover check --explain`)" % what)
    return Box(tuple(map(float, d["min"])), tuple(map(float, d["max"])), float(d.get("yaw", 0.0)))


def load_mission(path):
    doc = tomllib.loads(Path(path).read_text())
    tm, veh = doc["timing"], doc["vehicle"]
    ts = float(tm["sample_time"])
    avoid = [read_box(o, "obstacle %s" % o.get("name")) for o in doc.get("obstacles", [])]
    operators = {}
    for op in doc["operators"]:
        name = op["name"]
        if "handover" not in op:
            raise Failure("operator %s: no written handover box" % name)
        for key in ("body", "behind"):
            if key in op:
                avoid.append(read_box(op[key], "operator %s %s" % (name, key)))
        approach = [read_box(a, "operator %s approach" % name) for a in op.get("approach", [])]
        operators[name] = (read_box(op["handover"], "operator %s handover" % name), approach)
    return Mission(
        name=doc["name"], ts=ts,
        n=samples(float(tm["horizon"]), ts, "horizon"),
        n_han=samples(float(tm["handover_time"]), ts, "handover_time"),
        n_rs=samples(float(tm["refill_time"]), ts, "refill_time"),
        n_app=samples(float(tm.get("approach_window", 2.0)), ts, "approach_window"),
        start=per_axis(veh["start"]), vmax=per_axis(veh["max_velocity"]),
        amax=per_axis(veh["max_acceleration"]),
        workspace=read_box(doc["workspace"], "workspace"), avoid=avoid,
        stations={s["name"]: read_box(s, "station %s" % s["name"]) for s in doc["stations"]},
        operators=operators)


def read_csv(path, mission):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if rows[0] != ["t", "x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az"]:
        raise Failure("%s: unexpected header %s" % (path, rows[0]))
    data = np.array([[float(v) for v in r] for r in rows[1:]])
    if data.shape != (mission.n + 1, 10):
        raise Failure("%s: %d samples, the mission has %d" % (path, len(data), mission.n + 1))
    return data[:, 1:4], data[:, 4:7], data[:-1, 7:10]


def write_csv(path, mission, p, v, a):
    a = np.vstack([a, np.zeros((1, 3))])  # the last row's acceleration is 0
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["t", "x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az"])
        for k in range(mission.n + 1):
            w.writerow([repr(k * mission.ts)] + [repr(float(x)) for x in (*p[k], *v[k], *a[k])])


# ---------------------------------------------------------------------------------------
# LSE smooth robustness, symbolically


def smax(x, k):
    """LSE max of the entries of the SX column x, shifted by their max for stability
    (the shift cancels in value and gradient)."""
    if x.numel() == 1:
        return x
    m = ca.mmax(x)
    return m + ca.log(ca.sum1(ca.exp(k * (x - m)))) / k


def smin(x, k):
    return -smax(-x, k)


def smax_each(cols, k):
    """Sample-wise LSE max of equally long SX columns (an n-ary `or` at every sample)."""
    if len(cols) == 1:
        return cols[0]
    m = cols[0]
    for c in cols[1:]:
        m = ca.fmax(m, c)
    return m + ca.log(sum(ca.exp(k * (c - m)) for c in cols)) / k


def smin_each(cols, k):
    return -smax_each([-c for c in cols], k)


def suffix_smax(x, k):
    """out[j] = smax(x[j:]) for every j in one pass: LSE is associative, so
    smax(x[j:]) = smax2(x[j], smax(x[j+1:])) is the same function with an O(len) graph."""
    out = [x[x.numel() - 1]]
    for j in reversed(range(x.numel() - 1)):
        a, b = x[j], out[-1]
        out.append(ca.fmax(a, b) + ca.log1p(ca.exp(-k * ca.fabs(a - b))) / k)
    return ca.vertcat(*reversed(out))


def in_box(p, box, k):
    """Sample-wise smooth in_box: the LSE min of the 6 faces (docs/stl.md, yaw included)."""
    q = [p[:, j] for j in range(3)]
    if box.yaw != 0.0:
        c0, c1 = (box.lo[0] + box.hi[0]) / 2, (box.lo[1] + box.hi[1]) / 2
        cs, sn = math.cos(box.yaw), math.sin(box.yaw)
        d0, d1 = q[0] - c0, q[1] - c1
        q[0], q[1] = c0 + cs * d0 + sn * d1, c1 - sn * d0 + cs * d1
    faces = []
    for j in range(3):
        faces += [q[j] - box.lo[j], box.hi[j] - q[j]]
    return smin_each(faces, k)


def smooth_robustness(mission, sequence, p, k, windows="direct"):
    """`safety and eventually[0,T_N](t_1 and eventually[d_1,T_N](t_2 and ...))` at sample 0.

    windows="direct" writes every window's LSE over its samples; "suffix" computes the
    windows that run to a fixed last sample (the eventually windows, the end task's always)
    by suffix recursion: the same function, a graph of O(N) instead of O(N^2) nodes."""
    n = mission.n
    suffix = windows == "suffix"
    # safety = always[0,T_N](in_box(WS) and not in_box(O_1) and ...)
    ws = [in_box(p, mission.workspace, k)] + [-in_box(p, b, k) for b in mission.avoid]
    safety = smin(smin_each(ws, k), k)

    # Each task: its dwell (samples) and its value v(s) as a function of the start s.
    tasks = []
    for kind, name in sequence:
        if kind == "handover":
            hbox, approach = mission.operators[name]
            r_h = in_box(p, hbox, k)
            r_a = smax_each([in_box(p, b, k) for b in approach], k) if approach else None

            def value(s, r_h=r_h, r_a=r_a):
                dwell = smin(r_h[s:s + mission.n_han + 1], k)        # always[0,T_han]
                if r_a is None:
                    return dwell
                once = smax(r_a[max(0, s - mission.n_app):s + 1], k)  # once[0,T_app]
                return smin(ca.vertcat(dwell, once), k)
            tasks.append((mission.n_han, value))
        elif kind == "refill":
            r_r = in_box(p, mission.stations[name], k)
            tasks.append((mission.n_rs, lambda s, r=r_r: smin(r[s:s + mission.n_rs + 1], k)))
        elif kind == "end":
            r_r = in_box(p, mission.stations[name], k)
            if suffix:
                r_sfx = -suffix_smax(-r_r, k)
                tasks.append((0, lambda s, r=r_sfx: r[s]))
            else:
                tasks.append((0, lambda s, r=r_r: smin(r[s:n + 1], k)))  # always (to the end)
        else:
            raise Failure("unknown task kind %r in the tour" % kind)
    if sequence[-1][0] != "end" or any(kind == "end" for kind, _ in sequence[:-1]):
        raise Failure("the tour's sequence must end with exactly one end task")

    # Starts where the task and every later dwell fit: earliest[i] .. latest[i].
    dwells = [d for d, _ in tasks]
    earliest = [sum(dwells[:i]) for i in range(len(tasks))]
    latest = [n - sum(dwells[i:]) for i in range(len(tasks))]
    if latest[0] < 0:
        raise Failure("the sequence's dwells do not fit the horizon")

    # w[s - earliest[i]] = smooth robustness of (t_i and eventually[d_i,T_N](...)) at s.
    w = None
    for i in reversed(range(len(tasks))):
        dwell, value = tasks[i]
        w_sfx = suffix_smax(w, k) if suffix and w is not None else None
        col = []
        for s in range(earliest[i], latest[i] + 1):
            if w is None:
                col.append(value(s))
            else:
                # eventually[d_i,T_N]: the starts of task i+1 from s + d_i to its latest
                lo = s + dwell - earliest[i + 1]
                later = w_sfx[lo] if suffix else smax(w[lo:], k)
                col.append(smin(ca.vertcat(value(s), later), k))
        w = ca.vertcat(*col)
    sequence_value = smax(w, k)  # eventually[0,T_N] at sample 0, earliest[0] = 0
    return smin(ca.vertcat(safety, sequence_value), k)


# ---------------------------------------------------------------------------------------
# The seed's NLP


class SeedPlanner:
    """The NLP of the seed's Eq. 2 for one sequence, built once per (k, weight)."""

    def __init__(self, mission, sequence, k, weight, max_iter, windows="direct"):
        t0 = time.perf_counter()
        n, ts = mission.n, mission.ts
        self.mission = mission
        self.P = ca.SX.sym("p", n + 1, 3)
        self.V = ca.SX.sym("v", n + 1, 3)
        self.A = ca.SX.sym("a", n, 3)
        x = ca.vertcat(ca.vec(self.P), ca.vec(self.V), ca.vec(self.A))
        rho = smooth_robustness(mission, sequence, self.P, k, windows)
        energy = ts * ca.sumsqr(self.A)
        dyn_p = self.P[1:, :] - self.P[:-1, :] - ts * self.V[:-1, :] - 0.5 * ts ** 2 * self.A
        dyn_v = self.V[1:, :] - self.V[:-1, :] - ts * self.A
        g = ca.vertcat(ca.vec(dyn_p), ca.vec(dyn_v))
        self.rho_fn = ca.Function("rho_lse", [x], [rho])
        opts = {"ipopt.hessian_approximation": "limited-memory", "ipopt.max_iter": max_iter,
                "ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False}
        self.solver = ca.nlpsol("seed", "ipopt",
                                {"x": x, "f": -(rho - weight * energy), "g": g}, opts)
        self.ng = g.numel()

        # Bounds: p_0 = start; |v| <= vmax with v_0 = v_N = 0; |a| <= amax.
        inf = np.inf
        plo, phi = np.full((n + 1, 3), -inf), np.full((n + 1, 3), inf)
        plo[0] = phi[0] = mission.start
        vhi = np.tile(mission.vmax, (n + 1, 1))
        vhi[0] = vhi[n] = 0.0
        ahi = np.tile(mission.amax, (n, 1))
        self.lbx = np.concatenate([self.vec(plo), self.vec(-vhi), self.vec(-ahi)])
        self.ubx = np.concatenate([self.vec(phi), self.vec(vhi), self.vec(ahi)])
        self.build_s = time.perf_counter() - t0

    @staticmethod
    def vec(m):
        return np.asarray(m, dtype=float).flatten(order="F")  # CasADi's vec is column-major

    def x_of(self, p, v, a):
        return np.concatenate([self.vec(p), self.vec(v), self.vec(a)])

    def split(self, x):
        n = self.mission.n
        x = np.asarray(x).flatten()
        c = 3 * (n + 1)
        return (x[:c].reshape((n + 1, 3), order="F"), x[c:2 * c].reshape((n + 1, 3), order="F"),
                x[2 * c:].reshape((n, 3), order="F"))

    def smooth_value(self, p, v, a):
        return float(self.rho_fn(self.x_of(p, v, a)))

    def solve(self, p, v, a):
        t0 = time.perf_counter()
        sol = self.solver(x0=self.x_of(p, v, a), lbx=self.lbx, ubx=self.ubx,
                          lbg=np.zeros(self.ng), ubg=np.zeros(self.ng))
        solve_s = time.perf_counter() - t0
        stats = self.solver.stats()
        return self.split(sol["x"]), solve_s, stats


# ---------------------------------------------------------------------------------------
# The two sides


def run_casadi(args, mission, sequence, guess, weight, workdir):
    planner = SeedPlanner(mission, sequence, args.k, weight, args.max_iter, args.windows)
    (p, v, a), solve_s, stats = planner.solve(*guess)
    out = Path(workdir) / ("casadi-w%s.csv" % weight)
    write_csv(out, mission, p, v, a)
    score = handover_json(args.bin, "eval", args.mission, out, "--json")
    return {
        "energy_weight": weight,
        "build_s": planner.build_s, "solve_s": solve_s, "total_s": planner.build_s + solve_s,
        "ipopt_status": stats.get("return_status"), "ipopt_iterations": stats.get("iter_count"),
        "lse": planner.smooth_value(p, v, a),
        "rho": score["rho"], "energy": score["energy"], "feasible": score["feasible"],
        "csv": str(out),
    }, planner


def run_ours(args, flags, cas):
    """Our planner's result, or (None, reason) when `plan --json FLAGS` does not exist yet.
    `{casadi_rho}` and `{casadi_energy}` in FLAGS become CasADi's exact figures."""
    flags = (flags.replace("{casadi_rho}", repr(cas["rho"]))
             .replace("{casadi_energy}", repr(cas["energy"])))
    cmd = ["plan", args.mission, "--json", *shlex.split(flags)]
    proc, wall = handover(args.bin, *cmd)
    try:
        doc = json.loads(proc.stdout)
    except ValueError:
        doc = None
    if not isinstance(doc, dict) or "rho" not in doc:
        if proc.returncode == 2 and ("unexpected argument" in proc.stderr
                                     or "unrecognized" in proc.stderr):
            return None, proc.stderr.strip().splitlines()[0]
        raise Failure("`handover %s` (exit %d) printed no plan JSON: %s"
                      % (" ".join(map(str, cmd)), proc.returncode, proc.stderr.strip()[:500]))
    times = doc.get("times")
    total = times.get("total") if isinstance(times, dict) else None
    try:
        return {
            "flags": flags,
            "total_s": float(total) if isinstance(total, (int, float)) else wall,
            "time_source": "times.total" if isinstance(total, (int, float)) else "wall",
            "wall_s": wall,
            "rho": float(doc["rho"]), "energy": float(doc["energy"]),
            "feasible": bool(doc["feasible"]), "times": times,
        }, None
    except (KeyError, TypeError, ValueError) as e:
        raise Failure("`handover %s`: missing or bad key in its JSON (%s)" % (" ".join(cmd), e))


def compare(cas, ours):
    if ours is None:
        return None
    dominates = (ours["feasible"] and ours["rho"] >= cas["rho"] - DOMINANCE_TOL
                 and ours["energy"] <= cas["energy"] + DOMINANCE_TOL)
    ratio = cas["total_s"] / ours["total_s"] if ours["total_s"] > 0 else math.inf
    return {"ratio": ratio, "dominates": dominates}


# ---------------------------------------------------------------------------------------
# Output


def table(header, rows):
    lines = [header, "",
             "%-44s | %-50s | %-28s | %-7s |" % ("", "CasADi + IPOPT (L-BFGS)", "ours",
                                                "CasADi/"),
             "%-44s | %7s %7s %7s %5s %7s %7s %4s | %7s %7s %7s %4s | %7s | %s"
             % ("setting", "build s", "solve s", "total s", "iters", "rho", "E", "feas",
                "total s", "rho", "E", "feas", "ours", "ours dominates")]
    for r in rows:
        c, o, cmp = r["casadi"], r["ours"], r["comparison"]
        name = "W=%g vs %s" % (c["energy_weight"], o["flags"] if o else r["ours_flags"])
        cas = "%7.2f %7.2f %7.2f %5s %7.4f %7.3f %4s" % (
            c["build_s"], c["solve_s"], c["total_s"], c["ipopt_iterations"], c["rho"],
            c["energy"], "yes" if c["feasible"] else "NO")
        if o is None:
            mine, ratio, dom = "%-28s" % "not available", "%7s" % "-", "-"
        else:
            mine = "%7.3f %7.4f %7.3f %4s" % (o["total_s"], o["rho"], o["energy"],
                                             "yes" if o["feasible"] else "NO")
            ratio = "%7.1f" % cmp["ratio"]
            dom = "yes" if cmp["dominates"] else "NO"
        lines.append("%-44s | %s | %s | %s | %s" % (name[:44], cas, mine, ratio, dom))
    for r in rows:
        c = r["casadi"]
        seed = r["seed_reported"]
        note = (" (seed reported rho %g at E %g)" % tuple(seed)) if seed else ""
        lines.append("W=%g: IPOPT %s after %s iterations, LSE %.4f at the solution%s"
                     % (c["energy_weight"], c["ipopt_status"], c["ipopt_iterations"], c["lse"],
                        note))
    return "\n".join(lines)


def settings_from(args):
    weights = args.energy_weight
    flags = args.ours_flags
    if weights is None:
        weights = [w for w, _ in DEFAULT_SETTINGS]
        flags = flags or [f for _, f in DEFAULT_SETTINGS]
    elif flags is None:
        flags = ["--energy-weight %r" % w for w in weights]
    if len(flags) != len(weights):
        raise Failure("%d --energy-weight setting(s) but %d --ours-flags"
                      % (len(weights), len(flags)))
    return list(zip(weights, flags))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--mission", default=str(MISSION), help="mission file (default: the mock-up)")
    ap.add_argument("--bin", default=str(BINARY), help="our binary (default: target/release)")
    ap.add_argument("--k", type=float, default=200.0, help="LSE temperature (default 200)")
    ap.add_argument("--energy-weight", type=float, action="append",
                    help="CasADi's energy weight W, one per setting (repeatable; "
                         "default: 0 and 0.01)")
    ap.add_argument("--ours-flags", action="append",
                    help="flags for `handover plan --json`, one per setting (repeatable; "
                         "default: '--energy-weight 0' and '--energy-weight 0.025'; {casadi_rho}, "
                         "{casadi_energy} are replaced; write --ours-flags=--FLAG for a "
                         "single word)")
    ap.add_argument("--guess", help="initial guess CSV (default: `handover plan --guess-only`)")
    ap.add_argument("--windows", choices=("direct", "suffix"), default="suffix",
                    help="direct: every window's LSE written over its samples; "
                         "suffix: the same function, the windows that run to a fixed end "
                         "computed by suffix recursion (a smaller graph, the faster baseline; default)")
    ap.add_argument("--max-iter", type=int, default=3000,
                    help="IPOPT max_iter (default 3000, IPOPT's own)")
    ap.add_argument("--keep", help="write the CasADi trajectories into this directory")
    ap.add_argument("--json", action="store_true", help="print the numbers as one JSON object")
    ap.add_argument("--no-check", action="store_true",
                    help="report only: do not fail when ours misses the target")
    args = ap.parse_args(argv)

    try:
        settings = settings_from(args)
        mission = load_mission(args.mission)
        tour = handover_json(args.bin, "tour", args.mission, "--json")
        sequence = [(t["kind"], t["name"]) for t in tour["sequence"]]
        with tempfile.TemporaryDirectory() as tmp:
            workdir = args.keep or tmp
            Path(workdir).mkdir(parents=True, exist_ok=True)
            guess_csv = args.guess
            if guess_csv is None:
                guess_csv = Path(tmp) / "guess.csv"
                proc, _ = handover(args.bin, "plan", args.mission, "--guess-only",
                                   "--csv", guess_csv)
                if not guess_csv.exists():
                    raise Failure("`handover plan --guess-only` wrote no CSV (exit %d): %s"
                                  % (proc.returncode, proc.stderr.strip()))
            guess = read_csv(guess_csv, mission)
            guess_score = handover_json(args.bin, "eval", args.mission, guess_csv, "--json")

            rows, planner = [], None
            for weight, flags in settings:
                cas, planner = run_casadi(args, mission, sequence, guess, weight, workdir)
                rows.append({"ours_flags": flags, "casadi": cas,
                             "seed_reported": SEED_REPORTED.get(weight)})
            guess_lse = planner.smooth_value(*guess)

        # Our eval reports the LSE of `safety and` its best sequence: the same formula when
        # that sequence is the tour's.
        same_seq = [(t["kind"], t["name"]) for t in guess_score["sequence"]] == sequence
        lse_check = None
        if same_seq and guess_score.get("lse_k") == args.k and "lse" in guess_score:
            lse_check = abs(guess_lse - guess_score["lse"])
            if lse_check > LSE_CHECK_TOL:
                print("WARNING: smooth robustness of the guess: %.12g here, %.12g from "
                      "`handover eval`; the formulas differ" % (guess_lse, guess_score["lse"]),
                      file=sys.stderr)

        ours_missing = None
        for r in rows:
            ours, why = ((None, None) if ours_missing
                         else run_ours(args, r["ours_flags"], r["casadi"]))
            if ours is None and ours_missing is None:
                ours_missing = why
            r["ours"] = ours
            r["comparison"] = compare(r["casadi"], ours)
    except (Failure, OSError, KeyError, ValueError, RuntimeError) as e:
        print("FAIL: %s" % e, file=sys.stderr)
        return 2

    failures = []
    for r in rows:
        c, o, cmp = r["casadi"], r["ours"], r["comparison"]
        if cmp is None:
            continue
        tag = "W=%g vs `%s`" % (c["energy_weight"], o["flags"])
        if not cmp["dominates"]:
            failures.append("%s: ours (rho %.6f, E %.4f%s) does not dominate CasADi "
                            "(rho %.6f, E %.4f)" % (tag, o["rho"], o["energy"],
                                                    "" if o["feasible"] else ", infeasible",
                                                    c["rho"], c["energy"]))
        if cmp["ratio"] < TARGET_RATIO:
            failures.append("%s: ours is %.1fx faster than CasADi, the target is %gx"
                            % (tag, cmp["ratio"], TARGET_RATIO))

    casadi_version = importlib.metadata.version("casadi")
    if args.json:
        print(json.dumps({
            "mission": mission.name, "casadi_version": casadi_version, "k": args.k,
            "sequence": [{"kind": kd, "name": nm} for kd, nm in sequence],
            "guess": {"rho": guess_score["rho"], "energy": guess_score["energy"],
                      "lse": guess_lse, "lse_ours": guess_score.get("lse"),
                      "lse_difference": lse_check},
            "target_ratio": TARGET_RATIO, "ours_available": ours_missing is None,
            "settings": rows, "failures": failures,
        }))
    else:
        header = ("mission %s, sequence %s; CasADi %s (IPOPT, L-BFGS), LSE k = %g\n"
                  "guess (ours): exact rho %.4f, E %.3f, LSE %.6f (handover eval: %s)"
                  % (mission.name, " ".join(nm if kd != "end" else "end " + nm
                                             for kd, nm in sequence),
                     casadi_version, args.k, guess_score["rho"], guess_score["energy"],
                     guess_lse, "%.6f" % guess_score["lse"] if "lse" in guess_score else "-"))
        print(table(header, rows))

    if ours_missing is not None:
        print("ours: not available (%s)" % ours_missing, file=sys.stderr if args.json else sys.stdout)
        return 0
    if failures and not args.no_check:
        for f in failures:
            print("FAIL: %s" % f, file=sys.stderr)
        return 1
    for f in failures:
        print("note (--no-check): %s" % f, file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
