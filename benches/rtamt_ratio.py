#!/usr/bin/env python3
"""Speed of our STL robustness against rtamt 0.4.10 on the mock-up mission.

Usage:
    python3 benches/rtamt_ratio.py [--bin PATH] [--run-bench] [--json]

The mission formula (`handover spec missions/mockup.toml`) is translated into rtamt's
syntax and evaluated on tests/data/mockup-flight.csv with rtamt's discrete-time API:

  * offline: `evaluate` on the whole trace, reported in samples/s. Before timing,
    rtamt's robustness at time 0 must equal ours (`handover eval ... --json`, key "rho")
    to 1e-9.
  * online: `update`, one call per sample, reported in microseconds per sample. rtamt's
    online monitor accepts past-time operators only, so the formula is first made bounded
    (unbounded `always F` becomes `always[0,T] F` with T the trace duration, which rtamt's
    offline evaluation shows to be identical on this trace) and then rewritten by rtamt's
    own `pastify()`. The pastified formula is printed. Its value at sample k is the
    original's at k - H (H = 115 s, the formula's horizon), longer than this 23 s trace,
    so its outputs are only checked to repeat identically across passes.

Our numbers are criterion medians read from target/criterion (mockup/exact_rho: one
461-sample evaluation; online/monitor_100k_samples: one pass over 100,001 samples).
`--run-bench` runs `cargo bench --bench stl` first; without it nothing is built.

Exits 1 if either ratio is below the project's target of 100, 2 if rtamt disagrees with
our robustness or the inputs are not what this script expects.
"""

import argparse
import csv
import importlib.metadata
import json
import math
import re
import statistics
import subprocess
import sys
import time
from decimal import Decimal
from pathlib import Path

import rtamt

ROOT = Path(__file__).resolve().parent.parent
MISSION = ROOT / "missions" / "mockup.toml"
TRACE = ROOT / "tests" / "data" / "mockup-flight.csv"
CRITERION = ROOT / "target" / "criterion"
OFFLINE_BENCH = "mockup/exact_rho"
# The general STL engine on the written-out formula (the same formula rtamt evaluates).
ENGINE_BENCH = "mockup/stl_engine_formula"
ONLINE_BENCH = "online/monitor_100k_samples"
TARGET_RATIO = 100.0
TOL = 1e-9
MIN_RUNS, MIN_SECONDS = 5, 3.0
AXES = ("x", "y", "z")  # the components of the position vector `p`


class Failure(Exception):
    pass


# ---------------------------------------------------------------------------
# Our syntax -> rtamt syntax (recursive descent over the subset `handover spec` prints)
# ---------------------------------------------------------------------------

TOKEN = re.compile(r"\s*(?:(#[^\n]*)|(-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)|([A-Za-z_]\w*)|(.))")


def tokenize(text):
    toks = []
    for m in TOKEN.finditer(text):
        comment, num, ident, punct = m.groups()
        if comment:
            continue
        if num is not None:
            toks.append(("num", num))
        elif ident is not None:
            toks.append(("id", ident))
        elif punct is not None and not punct.isspace():
            toks.append(("p", punct))
    toks.append(("end", ""))
    return toks


class Translator:
    """`unbounded` is the rtamt text for an unbounded `always`: "always" keeps rtamt's
    own unbounded operator, "always[0,T]" bounds it at the trace duration."""

    def __init__(self, text, unbounded):
        self.toks = tokenize(text)
        self.i = 0
        self.unbounded = unbounded

    def peek(self):
        return self.toks[self.i]

    def take(self, kind=None, value=None):
        tok = self.toks[self.i]
        if (kind and tok[0] != kind) or (value and tok[1] != value):
            raise Failure("formula: expected %s, found %r at token %d"
                          % (value or kind, tok[1], self.i))
        self.i += 1
        return tok[1]

    def formula(self):
        out = self.disjunction()
        self.take("end")
        return out

    def chain(self, word, sub):
        parts = [sub()]
        while self.peek() == ("id", word):
            self.take()
            parts.append(sub())
        return parts[0] if len(parts) == 1 else "(" + (" %s " % word).join(parts) + ")"

    def disjunction(self):
        return self.chain("or", self.conjunction)

    def conjunction(self):
        return self.chain("and", self.unary)

    def interval(self):
        self.take("p", "[")
        lo = self.take("num")
        self.take("p", ",")
        hi = self.take("num")
        self.take("p", "]")
        return "[%s,%s]" % (lo, hi)  # decimal text in seconds, as rtamt parses it exactly

    def unary(self):
        kind, word = self.peek()
        if kind != "id" or word == "in_box":
            return self.primary()
        self.take()
        if word == "not":
            return "(not %s)" % self.unary()
        if word in ("always", "eventually", "once", "historically"):
            bounded = self.peek() == ("p", "[")
            if not bounded and word != "always":
                raise Failure("formula: unbounded %s is not supported" % word)
            op = word + self.interval() if bounded else self.unbounded
            return "(%s %s)" % (op, self.unary())
        raise Failure("formula: unsupported keyword %r" % word)

    def primary(self):
        if self.peek() == ("p", "("):
            self.take()
            out = self.disjunction()
            self.take("p", ")")
            return out
        self.take("id", "in_box")
        self.take("p", "(")
        if self.take("id") != "p":
            raise Failure("formula: in_box on a vector other than p")
        self.take("p", ",")
        lo = self.vector()
        self.take("p", ",")
        hi = self.vector()
        if self.peek() != ("p", ")"):
            raise Failure("formula: in_box with a yaw is not supported")
        self.take("p", ")")
        if len(lo) != len(AXES) or len(hi) != len(AXES):
            raise Failure("formula: in_box corners must have 3 components")
        # min_j min(p_j - lo_j, hi_j - p_j) is rtamt's robustness of this conjunction.
        cmps = []
        for axis, a, b in zip(AXES, lo, hi):
            cmps += ["(%s >= %s)" % (axis, a), "(%s <= %s)" % (axis, b)]
        return "(" + " and ".join(cmps) + ")"

    def vector(self):
        self.take("p", "[")
        out = [self.take("num")]
        while self.peek() == ("p", ","):
            self.take()
            out.append(self.take("num"))
        self.take("p", "]")
        return out


# ---------------------------------------------------------------------------
# Inputs
# ---------------------------------------------------------------------------

def run(cmd):
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True)
    if proc.returncode != 0:
        raise Failure("%s exited with %d:\n%s" % (" ".join(map(str, cmd)), proc.returncode,
                                                  proc.stderr.strip()))
    return proc.stdout


def load_trace(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    cols = {k: [float(r[k]) for r in rows] for k in ("t",) + AXES}
    t = cols["t"]
    dt = Decimal(rows[1]["t"]) - Decimal(rows[0]["t"])
    for k in range(len(t)):
        if abs(t[k] - k * float(dt)) > 1e-9:
            raise Failure("%s: sample %d is at t=%r, not %d*%s" % (path, k, t[k], k, dt))
    dt_ms = dt * 1000
    if dt_ms != int(dt_ms):
        raise Failure("%s: dt %s s is not a whole number of milliseconds" % (path, dt))
    cols["t"] = [k * int(dt_ms) for k in range(len(t))]  # timestamps for rtamt: integer ms
    return cols, int(dt_ms)


def criterion(bench):
    """(median ns per iteration, elements per iteration) of a criterion benchmark."""
    d = CRITERION / bench / "new"
    try:
        median = json.loads((d / "estimates.json").read_text())["median"]["point_estimate"]
        elements = json.loads((d / "benchmark.json").read_text())["throughput"]["Elements"]
    except (OSError, KeyError, TypeError, ValueError) as e:
        raise Failure("cannot read criterion results in %s (%s); run with --run-bench" % (d, e))
    return float(median), int(elements)


# ---------------------------------------------------------------------------
# rtamt
# ---------------------------------------------------------------------------

def rtamt_spec(text, dt_ms):
    spec = rtamt.StlDiscreteTimeSpecification()
    for v in AXES:
        spec.declare_var(v, "float")
    spec.spec = text
    spec.set_sampling_period(dt_ms, "ms", 0.1)
    spec.parse()
    return spec


def offline(spec, cols):
    data = {k: list(v) for k, v in cols.items() if k != "t"}  # rtamt may pad lists in place
    data["time"] = list(cols["t"])  # in ms, the unit of the sampling period
    return spec.evaluate(data)


def median_time(fn):
    """Median of fn()'s timings (seconds) over at least MIN_RUNS runs and MIN_SECONDS."""
    times = []
    started = time.perf_counter()
    while len(times) < MIN_RUNS or time.perf_counter() - started < MIN_SECONDS:
        times.append(fn())
    return statistics.median(times), len(times)


def timed(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def online_pass(spec, samples, outputs):
    """One pass of `update` over the trace (after reset()); returns its wall time."""
    spec.reset()
    out = []
    t0 = time.perf_counter()
    for t, x, y, z in samples:
        out.append(spec.update(t, [("x", x), ("y", y), ("z", z)]))
    elapsed = time.perf_counter() - t0
    outputs.append(out)
    return elapsed


def measure(bin_path):
    header = "rtamt %s, python %s" % (importlib.metadata.version("rtamt"), sys.version.split()[0])
    text = run([bin_path, "spec", MISSION])
    ours = json.loads(run([bin_path, "eval", MISSION, TRACE, "--trace", "--json"]))["rho"]
    cols, dt_ms = load_trace(TRACE)
    n = len(cols["t"])
    duration = str(Decimal(n - 1) * Decimal(dt_ms) / 1000)

    # Offline: the formula as it is (rtamt's unbounded always is min over [k, end]).
    off_text = Translator(text, "always").formula()
    off_spec = rtamt_spec(off_text, dt_ms)
    out = offline(off_spec, cols)
    if len(out) != n or out[0][0] != 0:
        raise Failure("rtamt returned %d samples starting at t=%r" % (len(out), out[0][0]))
    got = float(out[0][1])
    if not (math.isfinite(got) and abs(got - ours) <= TOL):
        raise Failure("rtamt robustness at t=0 is %r, ours is %r (difference %r > %g)"
                      % (got, ours, abs(got - ours), TOL))

    # The bounded form for online monitoring must mean the same on this trace.
    bounded = Translator(text, "always[0,%s]" % duration).formula()
    if offline(rtamt_spec(bounded, dt_ms), cols) != out:
        raise Failure("always[0,%s] and unbounded always differ in rtamt on this trace" % duration)

    off_s, off_runs = median_time(lambda: timed(lambda: offline(off_spec, cols)))

    on_spec = rtamt_spec(bounded, dt_ms)
    on_spec.pastify()
    pastified = on_spec.ast.specs[0].name
    samples = list(zip(cols["t"], *(cols[a] for a in AXES)))
    # The first update builds rtamt's operators (and reset() needs them): a warm-up pass.
    first = [on_spec.update(t, [("x", x), ("y", y), ("z", z)]) for t, x, y, z in samples]
    passes = []
    on_s, on_runs = median_time(lambda: online_pass(on_spec, samples, passes))
    if any(p != first for p in passes):
        raise Failure("rtamt's online monitor gave different outputs after reset()")
    if on_spec.online_interpreter.sampling_violation_counter:
        raise Failure("rtamt counted sampling-period violations in the online timestamps")

    off_ns, off_elems = criterion(OFFLINE_BENCH)
    eng_ns, eng_elems = criterion(ENGINE_BENCH)
    on_ns, on_elems = criterion(ONLINE_BENCH)
    if off_elems != n:
        raise Failure("%s evaluates %d samples, the trace has %d" % (OFFLINE_BENCH, off_elems, n))

    r = {
        "versions": header,
        "samples": n,
        "dt_ms": dt_ms,
        "rho": ours,
        "rtamt_rho": got,
        "rtamt_offline_samples_per_s": n / off_s,
        "rtamt_offline_runs": off_runs,
        "ours_offline_samples_per_s": off_elems / (off_ns * 1e-9),
        "ours_engine_samples_per_s": eng_elems / (eng_ns * 1e-9),
        "rtamt_online_us_per_sample": on_s / n * 1e6,
        "rtamt_online_passes": on_runs,
        "ours_online_ns_per_sample": on_ns / on_elems,
        "ours_online_samples": on_elems,
        "rtamt_offline_formula": off_text,
        "rtamt_online_formula": bounded,
        "rtamt_online_pastified": pastified,
    }
    r["offline_ratio"] = r["ours_offline_samples_per_s"] / r["rtamt_offline_samples_per_s"]
    r["engine_ratio"] = r["ours_engine_samples_per_s"] / r["rtamt_offline_samples_per_s"]
    r["online_ratio"] = r["rtamt_online_us_per_sample"] * 1e3 / r["ours_online_ns_per_sample"]
    return r


def table(r):
    rows = [
        ("offline", "samples/s", r["rtamt_offline_samples_per_s"],
         r["ours_offline_samples_per_s"], r["offline_ratio"]),
        ("engine", "samples/s", r["rtamt_offline_samples_per_s"],
         r["ours_engine_samples_per_s"], r["engine_ratio"]),
        ("online", "us/sample | ns/sample", r["rtamt_online_us_per_sample"],
         r["ours_online_ns_per_sample"], r["online_ratio"]),
    ]
    lines = [
        "%s; %d samples, dt %d ms; rho %.12g (rtamt %.12g)"
        % (r["versions"], r["samples"], r["dt_ms"], r["rho"], r["rtamt_rho"]),
        "rtamt online formula (pastified by rtamt, unbounded always -> always[0,T]):",
        "  " + r["rtamt_online_pastified"],
        "",
        "%-8s %-22s %14s %14s %10s" % ("", "unit (rtamt | ours)", "rtamt", "ours", "ratio"),
    ]
    for name, unit, theirs, ours, ratio in rows:
        lines.append("%-8s %-22s %14.6g %14.6g %10.1f" % (name, unit, theirs, ours, ratio))
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bin", default=str(ROOT / "target" / "release" / "handover"),
                    help="handover binary (default target/release/handover)")
    ap.add_argument("--run-bench", action="store_true",
                    help="run `cargo bench --bench stl` first (otherwise read existing results)")
    ap.add_argument("--json", action="store_true", help="print the numbers as one JSON object")
    args = ap.parse_args(argv)

    try:
        if args.run_bench:
            # cargo's own output goes to stderr so that --json output stays parseable.
            subprocess.run(["cargo", "bench", "--bench", "stl"], cwd=ROOT, check=True,
                           stdout=sys.stderr)
        r = measure(args.bin)
    except (Failure, OSError, subprocess.CalledProcessError) as e:
        print("FAIL: %s" % e, file=sys.stderr)
        return 2

    print(json.dumps(r) if args.json else table(r))
    low = [k for k in ("offline_ratio", "online_ratio") if r[k] < TARGET_RATIO]
    if low:
        print("FAIL: %s below the target of %g" % (
            ", ".join("%s %.1f" % (k, r[k]) for k in low), TARGET_RATIO), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
