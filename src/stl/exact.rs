//! Exact quantitative robustness (min/max), every node at every sample, in O(n) per node.
//!
//! Windows are evaluated with monotone deques (Lemire's streaming min/max), so a temporal
//! node costs O(n) whatever its width; `until` costs O(n w) for a window of `w` samples.
//! The end-of-trace convention is a [`Convention`]; see `docs/stl.md`.

use super::compile::{Compiled, Op, Window};
use super::signal::Signal;
use std::collections::VecDeque;

/// What a bounded operator means near the end (or, for past operators, the start) of a
/// finite trace.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Convention {
    /// A universal operator (`always`, `historically`) whose window does not fit inside the
    /// trace is not established: `-inf`. Existential ones (`eventually`, `once`, `until`,
    /// `next`) need their witness inside the trace (`-inf` if the window holds no sample).
    /// This is what the mission semantics need: a whole dwell must fit before `T_N`.
    #[default]
    Strict,
    /// A window is cut at the ends of the trace and min/max taken over the samples that exist
    /// (empty: `+inf` for `always`/`historically`, `-inf` for the others). rtamt's
    /// discrete-time offline convention.
    Truncate,
}

/// Robustness of every node at every sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    /// `values[node][k]`.
    pub values: Vec<Vec<f64>>,
}

impl Compiled {
    /// The robustness of the formula at sample 0.
    pub fn robustness(&self, signal: &Signal, conv: Convention) -> f64 {
        self.robustness_at(signal, conv, 0)
    }

    /// The robustness of the formula at sample `k` (`-inf` past the end of the trace).
    pub fn robustness_at(&self, signal: &Signal, conv: Convention, k: usize) -> f64 {
        let t = self.trace(signal, conv);
        t.values[self.root()]
            .get(k)
            .copied()
            .unwrap_or(f64::NEG_INFINITY)
    }

    /// The robustness of every node at every sample.
    pub fn trace(&self, signal: &Signal, conv: Convention) -> Trace {
        let n = signal.len();
        let mut values: Vec<Vec<f64>> = Vec::with_capacity(self.nodes.len());
        for op in &self.nodes {
            let v = match op {
                Op::True => vec![f64::INFINITY; n],
                Op::False => vec![f64::NEG_INFINITY; n],
                Op::Affine(a) => (0..n).map(|k| a.eval(signal, k)).collect(),
                Op::Polytope(faces) => (0..n)
                    .map(|k| {
                        faces
                            .iter()
                            .fold(f64::INFINITY, |m, a| m.min(a.eval(signal, k)))
                    })
                    .collect(),
                Op::Not(c) => values[*c].iter().map(|x| -x).collect(),
                Op::And(cs) => fold(&values, cs, n, f64::INFINITY, f64::min),
                Op::Or(cs) => fold(&values, cs, n, f64::NEG_INFINITY, f64::max),
                Op::Implies(a, b) => values[*a]
                    .iter()
                    .zip(&values[*b])
                    .map(|(x, y)| (-x).max(*y))
                    .collect(),
                Op::Always(w, c) => future(&values[*c], *w, Extreme::Min, conv),
                Op::Eventually(w, c) => future(&values[*c], *w, Extreme::Max, Convention::Truncate),
                Op::Until(w, a, b) => until(&values[*a], &values[*b], *w),
                Op::Next(c) => (0..n)
                    .map(|k| values[*c].get(k + 1).copied().unwrap_or(f64::NEG_INFINITY))
                    .collect(),
                Op::Once(w, c) => past(&values[*c], *w, Extreme::Max, Convention::Truncate),
                Op::Historically(w, c) => past(&values[*c], *w, Extreme::Min, conv),
            };
            values.push(v);
        }
        Trace { values }
    }
}

fn fold(
    values: &[Vec<f64>],
    cs: &[usize],
    n: usize,
    init: f64,
    f: fn(f64, f64) -> f64,
) -> Vec<f64> {
    let mut out = vec![init; n];
    for c in cs {
        for (o, x) in out.iter_mut().zip(&values[*c]) {
            *o = f(*o, *x);
        }
    }
    out
}

/// Which extreme a window takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Extreme {
    /// The minimum.
    Min,
    /// The maximum.
    Max,
}

impl Extreme {
    /// `a` is at least as extreme as `b` (so `b` can leave the deque).
    #[inline]
    fn dominates(self, a: f64, b: f64) -> bool {
        match self {
            Extreme::Min => a <= b,
            Extreme::Max => a >= b,
        }
    }

    /// The extreme of an empty window.
    pub fn empty(self) -> f64 {
        match self {
            Extreme::Min => f64::INFINITY,
            Extreme::Max => f64::NEG_INFINITY,
        }
    }
}

/// A monotone deque of indices whose front holds the extreme of the current window.
///
/// Fed values one at a time (by index), it answers the extreme of a sliding window in O(1)
/// amortized: an index that a later, at least as extreme, value dominates can never be the
/// extreme again and leaves at once.
#[derive(Clone, Debug)]
pub struct MonoDeque {
    dq: VecDeque<usize>,
    ext: Extreme,
}

impl MonoDeque {
    /// An empty window.
    pub fn new(ext: Extreme) -> Self {
        MonoDeque {
            dq: VecDeque::new(),
            ext,
        }
    }

    /// Adds index `i` (of the value slice `v`); indices it dominates can never be the extreme again.
    #[inline]
    pub fn push(&mut self, v: &[f64], i: usize) {
        while let Some(&b) = self.dq.back() {
            if self.ext.dominates(v[i], v[b]) {
                self.dq.pop_back();
            } else {
                break;
            }
        }
        self.dq.push_back(i);
    }

    /// Drops the oldest indices for which `gone` holds.
    #[inline]
    pub fn expire(&mut self, gone: impl Fn(usize) -> bool) {
        while let Some(&f) = self.dq.front() {
            if gone(f) {
                self.dq.pop_front();
            } else {
                break;
            }
        }
    }

    /// The extreme of the window (`+inf` for an empty min window, `-inf` for max).
    #[inline]
    pub fn extreme(&self, v: &[f64]) -> f64 {
        self.dq.front().map_or(self.ext.empty(), |&i| v[i])
    }
}

/// `out[k] = ext_{j in [k + lo, k + hi]} v[j]` for every sample `k`, windows in samples, in
/// O(n): the sliding-window extreme of a finite trace under a convention (`Strict` makes a
/// window that runs past the end `-inf`, for universal operators).
pub fn window_ahead(v: &[f64], lo: usize, hi: usize, ext: Extreme, conv: Convention) -> Vec<f64> {
    future(v, Some(Window { lo, hi }), ext, conv)
}

/// `out[k] = ext_{j in [k - hi, k - lo]} v[j]` for every sample `k`, in O(n) (`Strict` makes a
/// window that reaches before sample 0 `-inf`, for universal operators).
pub fn window_behind(v: &[f64], lo: usize, hi: usize, ext: Extreme, conv: Convention) -> Vec<f64> {
    past(v, Window { lo, hi }, ext, conv)
}

/// `out[k] = ext_{j in [k + lo, k + hi]} v[j]` over the samples that exist; with `Strict`
/// (used for universal operators only) a window reaching past the end gives `-inf`.
/// `None` is the window `[k, n - 1]`.
fn future(v: &[f64], w: Option<Window>, ext: Extreme, conv: Convention) -> Vec<f64> {
    let n = v.len();
    let (lo, hi) = w.map_or((0, usize::MAX), |w| (w.lo, w.hi));
    let mut out = vec![ext.empty(); n];
    let mut dq = MonoDeque::new(ext);
    // Sweep k downwards: the window gains index k + lo and loses indices above k + hi.
    for k in (0..n).rev() {
        let start = k.saturating_add(lo);
        let end = k.saturating_add(hi);
        if start < n {
            dq.push(v, start);
        }
        dq.expire(|f| f > end);
        out[k] = if conv == Convention::Strict && w.is_some() && end >= n {
            f64::NEG_INFINITY
        } else {
            dq.extreme(v)
        };
    }
    out
}

/// `out[k] = ext_{j in [k - hi, k - lo]} v[j]` over the samples that exist; with `Strict`
/// (universal operators only) a window reaching before sample 0 gives `-inf`.
fn past(v: &[f64], w: Window, ext: Extreme, conv: Convention) -> Vec<f64> {
    let n = v.len();
    let mut out = vec![ext.empty(); n];
    let mut dq = MonoDeque::new(ext);
    for (k, o) in out.iter_mut().enumerate() {
        if k >= w.lo {
            dq.push(v, k - w.lo);
        }
        dq.expire(|f| f + w.hi < k);
        *o = if conv == Convention::Strict && k < w.hi {
            f64::NEG_INFINITY
        } else {
            dq.extreme(v)
        };
    }
    out
}

/// `out[k] = max_{j in [k+lo, k+hi], j < n} min(g[j], min_{i in [k, j]} f[i])`.
fn until(f: &[f64], g: &[f64], w: Window) -> Vec<f64> {
    let n = f.len();
    (0..n)
        .map(|k| {
            let mut run = f64::INFINITY;
            let mut best = f64::NEG_INFINITY;
            let end = k.saturating_add(w.hi).min(n - 1);
            for j in k..=end {
                run = run.min(f[j]);
                if j >= k + w.lo {
                    best = best.max(run.min(g[j]));
                }
            }
            best
        })
        .collect()
}
