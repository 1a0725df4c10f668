#!/usr/bin/env python3
"""Generate random STL formula/trace cases evaluated by rtamt, for the Rust peer check.

Usage:
    python3 tests/peer/rtamt_cases.py --out FILE [--count N] [--seed S]

For every case the formula is written twice: in our text syntax (`formula`) and as
the rtamt formula (`rtamt_formula`) whose discrete-time offline robustness equals our
semantics in the "truncate" end-of-trace convention. rtamt's value at time 0 is checked
against an independent pure-Python evaluator of our semantics (to 1e-9) before anything
is written; any mismatch aborts with the offending case and a non-zero exit status.

Convention differences between rtamt 0.4.10 and our semantics (see README.md):
  * until: rtamt takes min of F over [k, k'-1] (exclusive); ours over [k, k'] (inclusive).
    Mapped as  (F until[a,b] G)  ->  (F' until[a,b] (F' and G'))  in the rtamt text.
  * rtamt's discrete offline evaluation ignores the `time` column: interval bounds are
    converted to samples with the period given to set_sampling_period (default 1 s).
    We call set_sampling_period(dt in integer ms, 'ms').
  * windows past the end: rtamt truncates (min/max over existing samples; empty window
    gives +inf for always, -inf for eventually and until) = our "truncate" convention.
  * `<` / `>` give the same robustness as `<=` / `>=` in rtamt, as in ours.
"""

import argparse
import importlib.metadata
import json
import math
import random
import sys
import time
from decimal import Decimal

import rtamt

PINNED_RTAMT = "0.4.10"
TOL = 1e-9
INF = math.inf

# dt in seconds -> (JSON value, exact decimal text, integer milliseconds for rtamt)
DTS = [
    (1.0, Decimal("1.0"), 1000),
    (0.5, Decimal("0.5"), 500),
    (0.1, Decimal("0.1"), 100),
    (0.05, Decimal("0.05"), 50),
]
MIN_N, MAX_N = 15, 60


class CaseError(Exception):
    pass


# ---------------------------------------------------------------------------
# Formula AST (windows are kept in samples; they are printed in seconds)
#   ("pred", [(coef Decimal, var)], op, num Decimal)
#   ("not", F) / ("and", F, G) / ("or", F, G)
#   ("always", a, b, F) / ("eventually", a, b, F) / ("until", a, b, F, G)
# ---------------------------------------------------------------------------

def fmt_dec(d):
    """Plain decimal text with at least one fractional digit, never exponent notation."""
    d = Decimal(d)
    if d == 0:
        return "0.0"
    s = format(d.normalize(), "f")
    if "." not in s:
        s += ".0"
    return s


def fmt_lin(terms):
    out = []
    for i, (c, v) in enumerate(terms):
        if i == 0:
            if c == 1:
                out.append(v)
            elif c == -1:
                out.append("-1.0*" + v)
            else:
                out.append(fmt_dec(c) + "*" + v)
        else:
            sign = " + " if c > 0 else " - "
            mag = abs(c)
            out.append(sign + (v if mag == 1 else fmt_dec(mag) + "*" + v))
    return "".join(out)


def secs(samples, dt_dec):
    return fmt_dec(Decimal(samples) * dt_dec)


def to_text(node, dt_dec, rtamt_mode):
    kind = node[0]
    rec = lambda n: to_text(n, dt_dec, rtamt_mode)
    if kind == "pred":
        _, terms, op, num = node
        return "(%s %s %s)" % (fmt_lin(terms), op, fmt_dec(num))
    if kind == "not":
        return "(not %s)" % rec(node[1])
    if kind in ("and", "or"):
        return "(%s %s %s)" % (rec(node[1]), kind, rec(node[2]))
    if kind in ("always", "eventually"):
        _, a, b, f = node
        return "(%s[%s,%s] %s)" % (kind, secs(a, dt_dec), secs(b, dt_dec), rec(f))
    if kind == "until":
        _, a, b, f, g = node
        ft, gt = rec(f), rec(g)
        if rtamt_mode:
            # rtamt's until is exclusive of k' for the left operand: feed (F and G) on the right.
            gt = "(%s and %s)" % (ft, gt)
        return "(%s until[%s,%s] %s)" % (ft, secs(a, dt_dec), secs(b, dt_dec), gt)
    raise ValueError(kind)


def horizon(node):
    """Largest sample offset the value at k depends on (in samples)."""
    kind = node[0]
    if kind == "pred":
        return 0
    if kind == "not":
        return horizon(node[1])
    if kind in ("and", "or"):
        return max(horizon(node[1]), horizon(node[2]))
    if kind in ("always", "eventually"):
        return node[2] + horizon(node[3])
    if kind == "until":
        return node[2] + max(horizon(node[3]), horizon(node[4]))
    raise ValueError(kind)


# ---------------------------------------------------------------------------
# Independent reference evaluator of OUR semantics, truncate convention.
# Point-wise and memoised (rtamt works on whole arrays); it also records whether
# any window needed for the value at time 0 ran past the last sample.
# ---------------------------------------------------------------------------

class Reference:
    def __init__(self, signals, n):
        self.sig = signals
        self.n = n
        self.memo = {}
        self.truncated = False

    def window(self, k, a, b):
        lo, hi = k + a, k + b
        if hi > self.n - 1:
            self.truncated = True
            hi = self.n - 1
        return range(lo, hi + 1)  # empty when lo > hi

    def at(self, node, k):
        key = (id(node), k)
        if key not in self.memo:
            self.memo[key] = self._at(node, k)
        return self.memo[key]

    def _at(self, node, k):
        kind = node[0]
        if kind == "pred":
            _, terms, op, num = node
            lin = sum(float(c) * self.sig[v][k] for c, v in terms)
            if op in ("<=", "<"):
                return float(num) - lin
            return lin - float(num)
        if kind == "not":
            return -self.at(node[1], k)
        if kind == "and":
            return min(self.at(node[1], k), self.at(node[2], k))
        if kind == "or":
            return max(self.at(node[1], k), self.at(node[2], k))
        if kind == "always":
            _, a, b, f = node
            return min((self.at(f, j) for j in self.window(k, a, b)), default=INF)
        if kind == "eventually":
            _, a, b, f = node
            return max((self.at(f, j) for j in self.window(k, a, b)), default=-INF)
        if kind == "until":
            _, a, b, f, g = node
            best = -INF
            for kp in self.window(k, a, b):
                left = min(self.at(f, j) for j in range(k, kp + 1))  # inclusive of k'
                best = max(best, min(self.at(g, kp), left))
            return best
        raise ValueError(kind)


# ---------------------------------------------------------------------------
# rtamt
# ---------------------------------------------------------------------------

def rtamt_eval(formula, signals, dt_ms):
    """rtamt discrete-time offline robustness of `formula`, whole output list."""
    spec = rtamt.StlDiscreteTimeSpecification()
    for v in sorted(signals):
        spec.declare_var(v, "float")
    spec.spec = formula
    spec.set_sampling_period(dt_ms, "ms", 0.1)
    spec.parse()
    n = len(next(iter(signals.values())))
    data = {"time": [k * dt_ms / 1000.0 for k in range(n)]}
    for v, xs in signals.items():
        data[v] = list(xs)  # rtamt may pad operand lists in place: never hand it ours
    out = spec.evaluate(data)
    if len(out) != n:
        raise CaseError("rtamt returned %d samples for a %d-sample trace" % (len(out), n))
    return out


def rtamt_at0(formula, signals, dt_ms):
    out = rtamt_eval(formula, signals, dt_ms)
    t0, v0 = out[0]
    if t0 != 0:
        raise CaseError("rtamt's first output is at time %r, not 0" % (t0,))
    return float(v0)


def same(a, b):
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= TOL


def self_check():
    """Pin the rtamt behaviours the mapping relies on; fail loudly if any changed."""
    x = [1.0, 1.0, -1.0, 1.0, 1.0]
    y = [-5.0, -5.0, 2.0, -5.0, -5.0]
    sig = {"x": x, "y": y}
    checks = [
        # (formula, dt_ms, expected rtamt value at 0, what it shows)
        ("((x >= 0.0) until[2.0,2.0] (y >= 0.0))", 1000, 1.0,
         "until is exclusive of k' for F (inclusive would give -1)"),
        ("((x >= 0.0) until[2.0,2.0] ((x >= 0.0) and (y >= 0.0)))", 1000, -1.0,
         "mapped until equals the inclusive definition"),
        ("((x >= 2.0) until[0.0,0.0] (y >= -6.0))", 1000, 1.0,
         "until[0,0] is G(k) alone in rtamt (F(k) ignored)"),
        ("(always[6.0,8.0] (x >= 0.0))", 1000, INF, "empty always window -> +inf"),
        ("(eventually[6.0,8.0] (x >= 0.0))", 1000, -INF, "empty eventually window -> -inf"),
        ("((x >= 0.0) until[6.0,8.0] (y >= 0.0))", 1000, -INF, "empty until window -> -inf"),
        ("(always[1.0,9.0] (x >= 0.0))", 1000, -1.0, "always truncates at the end"),
        ("(eventually[3.0,9.0] (y >= 0.0))", 1000, -5.0, "eventually truncates at the end"),
        ("(eventually[0.2,0.2] (y >= 0.0))", 100, 2.0, "bounds are seconds / sampling period"),
        ("(eventually[2.0,2.0] (y >= 0.0))", 100, -INF, "2 s at a 100 ms period is sample 20, past the end"),
        ("(x < 1.0)", 1000, 0.0, "strict < has the robustness of <="),
        ("(x > 1.0)", 1000, 0.0, "strict > has the robustness of >="),
        ("(-1.25*y + 2.0*x > 0.3)", 1000, -1.25 * -5.0 + 2.0 - 0.3, "linear term parsing"),
        ("(x - 0.5*y <= 1.0)", 1000, 1.0 - (1.0 - 0.5 * -5.0), "linear term parsing"),
    ]
    for formula, dt_ms, want, why in checks:
        got = rtamt_at0(formula, sig, dt_ms)
        if not same(got, want):
            raise CaseError("rtamt self-check failed (%s): %s gave %r, expected %r"
                            % (why, formula, got, want))
    # A bound that is not a multiple of the sampling period is rejected.
    try:
        rtamt_at0("(always[0.15,0.3] (x >= 0.0))", sig, 100)
    except rtamt.RTAMTException:
        pass
    else:
        raise CaseError("rtamt accepted a bound that is not a multiple of the period")


# ---------------------------------------------------------------------------
# Random generation
# ---------------------------------------------------------------------------

def rand_coef(rng):
    c = Decimal(rng.randint(5, 300)) / 100  # 0.05 .. 3.00
    if rng.random() < 0.25:
        c = Decimal(1)
    return c if rng.random() < 0.6 else -c


def rand_pred(rng):
    shape = rng.random()
    v1, v2 = rng.sample(["x", "y"], 2)
    if shape < 0.3:
        terms = [(Decimal(1), v1)]
    elif shape < 0.6:
        terms = [(rand_coef(rng), v1)]
    else:
        terms = [(rand_coef(rng), v1), (rand_coef(rng), v2)]
    op = rng.choice(["<=", ">=", "<", ">"])
    num = Decimal(rng.randint(-200, 200)) / 100
    return ("pred", terms, op, num)


def rand_window(rng, long_windows):
    if long_windows:
        a = rng.randint(0, 20)
        w = rng.randint(0, 20)
    else:
        a = rng.randint(0, 8)
        w = rng.randint(0, 10)
    return a, a + w


def rand_formula(rng, depth, long_windows):
    """A formula whose operator nesting depth is exactly `depth` (predicates are depth 0)."""
    if depth == 0:
        return rand_pred(rng)
    kind = rng.choices(["not", "and", "or", "always", "eventually", "until"],
                       weights=[1, 1.5, 1.5, 2, 2, 2.5])[0]
    if kind == "not":
        return ("not", rand_formula(rng, depth - 1, long_windows))
    if kind in ("always", "eventually"):
        a, b = rand_window(rng, long_windows)
        return (kind, a, b, rand_formula(rng, depth - 1, long_windows))
    deep = rand_formula(rng, depth - 1, long_windows)
    other = rand_formula(rng, rng.randint(0, depth - 1), long_windows)
    left, right = (deep, other) if rng.random() < 0.5 else (other, deep)
    if kind == "until":
        a, b = rand_window(rng, long_windows)
        return ("until", a, b, left, right)
    return (kind, left, right)


def make_case(rng, want_fit):
    dt, dt_dec, dt_ms = rng.choice(DTS)
    for _ in range(100000):
        depth = rng.randint(1, 4)
        node = rand_formula(rng, depth, long_windows=not want_fit)
        h = horizon(node)
        if want_fit and h <= MAX_N - 1:
            n = rng.randint(max(MIN_N, h + 1), MAX_N)
            break
        if not want_fit and h >= MIN_N:
            n = rng.randint(MIN_N, min(MAX_N, h))
            break
    else:
        raise CaseError("could not draw a formula (want_fit=%s)" % want_fit)
    signals = {v: [round(rng.uniform(-2.0, 2.0), 4) for _ in range(n)] for v in ("x", "y")}
    return node, dt, dt_dec, dt_ms, signals, n, h


def json_float(v):
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if math.isnan(v):
        raise CaseError("NaN robustness")
    return v


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, help="JSON file to write")
    ap.add_argument("--count", type=int, default=300, help="number of cases (default 300)")
    ap.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    args = ap.parse_args(argv)

    version = importlib.metadata.version("rtamt")
    if version != PINNED_RTAMT:
        print("warning: rtamt %s installed, the mapping was established on %s"
              % (version, PINNED_RTAMT), file=sys.stderr)

    started = time.monotonic()
    try:
        self_check()
    except CaseError as e:
        print("FAIL: %s" % e, file=sys.stderr)
        return 1

    rng = random.Random(args.seed)
    cases = []
    for i in range(args.count):
        want_fit = i % 3 != 2  # two thirds fit, one third runs past the end
        node, dt, dt_dec, dt_ms, signals, n, h = make_case(rng, want_fit)
        case = {
            "formula": to_text(node, dt_dec, rtamt_mode=False),
            "rtamt_formula": to_text(node, dt_dec, rtamt_mode=True),
            "dt": dt,
            "signals": signals,
            "robustness": None,
            "fits": h <= n - 1,
        }
        try:
            ref = Reference(signals, n)
            want = ref.at(node, 0)
            if ref.truncated == case["fits"]:
                raise CaseError("reference truncation (%s) disagrees with fits (%s)"
                                % (ref.truncated, case["fits"]))
            got = rtamt_at0(case["rtamt_formula"], signals, dt_ms)
            if not same(got, want):
                raise CaseError("rtamt %r != reference %r (diff %r)"
                                % (got, want, abs(got - want) if not math.isinf(got - want) else INF))
            case["robustness"] = json_float(got)
        except Exception as e:  # show the case whatever went wrong
            print("FAIL case %d: %s: %s" % (i, type(e).__name__, e), file=sys.stderr)
            print(json.dumps(case, indent=1), file=sys.stderr)
            return 1
        cases.append(case)

    doc = {
        "generator": "tests/peer/rtamt_cases.py",
        "rtamt_version": version,
        "seed": args.seed,
        "count": len(cases),
        "cases": cases,
    }
    with open(args.out, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    fits = sum(c["fits"] for c in cases)
    infs = sum(isinstance(c["robustness"], str) for c in cases)
    print("wrote %d cases (%d fit, %d past the end, %d infinite) to %s in %.1f s"
          % (len(cases), fits, len(cases) - fits, infs, args.out, time.monotonic() - started))
    return 0


if __name__ == "__main__":
    sys.exit(main())
