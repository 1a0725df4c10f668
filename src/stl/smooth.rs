//! Smooth robustness and its exact gradient with respect to every signal sample.
//!
//! Two smooth replacements for min/max (`docs/stl.md` has the formulas):
//! - **LSE** with temperature `k`: `max_k(x) = (1/k) ln sum_i e^{k x_i}`,
//!   `min_k(x) = -max_k(-x)`; it over-approximates max by at most `ln(m)/k`;
//! - **AGM**, the arithmetic-geometric mean robustness of Mehdipour, Vasile and Belta
//!   (ACC 2019, Eq. 7-8), the one the seed uses:
//!   `and(x) = (1/m) sum_i min(x_i, 0)` if some `x_i <= 0`, else `(prod_i (1 + x_i))^{1/m} - 1`;
//!   `or(x) = -and(-x)`.
//!
//! Temporal operators apply the same n-ary functions over their windows (`always` = and,
//! `eventually` = or, `until` = or over `j` of and(`g_j`, `f_k..f_j`)), with the
//! [`super::Convention::Strict`] end-of-trace rule. The gradient is computed in reverse mode
//! from the analytic partial derivatives of each n-ary function (no finite differences);
//! a node whose value is not finite passes no gradient.

use super::compile::{Compiled, Op, Window};
use super::signal::Signal;

/// Which smooth semantics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Smooth {
    /// Arithmetic-geometric mean robustness (Mehdipour et al. 2019).
    Agm,
    /// Log-sum-exp with temperature `k` (larger is closer to min/max).
    Lse {
        /// Temperature, 1/robustness units.
        k: f64,
    },
}

/// Per sample of a sliding AGM window: its branch and size (see [`agm_windows`]).
type WindowInfo = Vec<(Option<bool>, usize)>;

/// Buffers kept between calls of [`Compiled::smooth_in`].
#[derive(Clone, Debug, Default)]
pub struct Workspace {
    weights: Vec<f64>,
    vals: Vec<Vec<f64>>,
    adj: Vec<Vec<f64>>,
}

/// A smooth robustness value with its gradient.
#[derive(Clone, Debug, PartialEq)]
pub struct SmoothValue {
    /// The smooth robustness at sample 0.
    pub value: f64,
    /// `gradient[channel][k]` = d value / d signal sample.
    pub gradient: Vec<Vec<f64>>,
}

/// LSE max with temperature `k`; `w` receives `d/dx_i` (the softmax weights).
pub fn lse_max(x: &[f64], k: f64, w: &mut Vec<f64>) -> f64 {
    lse(x, k, w)
}

/// LSE min with temperature `k`: `-max_k(-x)`; `w` receives `d/dx_i`.
pub fn lse_min(x: &[f64], k: f64, w: &mut Vec<f64>) -> f64 {
    lse(x, -k, w)
}

/// `(1/k) ln sum_i e^{k x_i}` for either sign of `k` (negative `k` is the smooth min),
/// shifted by the extreme for stability; `w` receives the softmax weights.
fn lse(x: &[f64], k: f64, w: &mut Vec<f64>) -> f64 {
    w.clear();
    w.resize(x.len(), 0.0);
    let m = if k > 0.0 {
        x.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    } else {
        x.iter().copied().fold(f64::INFINITY, f64::min)
    };
    if !m.is_finite() {
        return m;
    }
    let mut s = 0.0;
    for (wi, xi) in w.iter_mut().zip(x) {
        *wi = (k * (xi - m)).exp();
        s += *wi;
    }
    for wi in w.iter_mut() {
        *wi /= s;
    }
    m + s.ln() / k
}

/// AGM conjunction; `w` receives `d/dx_i`.
pub fn agm_and(x: &[f64], w: &mut Vec<f64>) -> f64 {
    let m = x.len() as f64;
    w.clear();
    w.resize(x.len(), 0.0);
    if x.iter().any(|&v| v <= 0.0) {
        let mut s = 0.0;
        for (wi, &xi) in w.iter_mut().zip(x) {
            if xi < 0.0 {
                s += xi;
                *wi = 1.0 / m;
            }
        }
        s / m
    } else {
        let g = (x.iter().map(|v| v.ln_1p()).sum::<f64>() / m).exp();
        for (wi, &xi) in w.iter_mut().zip(x) {
            *wi = g / (m * (1.0 + xi));
        }
        g - 1.0
    }
}

/// AGM disjunction `-and(-x)`; `w` receives `d/dx_i`.
pub fn agm_or(x: &[f64], w: &mut Vec<f64>) -> f64 {
    let m = x.len() as f64;
    w.clear();
    w.resize(x.len(), 0.0);
    if x.iter().any(|&v| v >= 0.0) {
        let mut s = 0.0;
        for (wi, &xi) in w.iter_mut().zip(x) {
            if xi > 0.0 {
                s += xi;
                *wi = 1.0 / m;
            }
        }
        s / m
    } else {
        let p = (x.iter().map(|v| (-v).ln_1p()).sum::<f64>() / m).exp();
        for (wi, &xi) in w.iter_mut().zip(x) {
            *wi = p / (m * (1.0 - xi));
        }
        1.0 - p
    }
}

impl Smooth {
    /// Smooth min of `x`, with partial derivatives in `w`.
    pub fn and(self, x: &[f64], w: &mut Vec<f64>) -> f64 {
        match self {
            Smooth::Agm => agm_and(x, w),
            Smooth::Lse { k } => lse_min(x, k, w),
        }
    }

    /// Smooth max of `x`, with partial derivatives in `w`.
    pub fn or(self, x: &[f64], w: &mut Vec<f64>) -> f64 {
        match self {
            Smooth::Agm => agm_or(x, w),
            Smooth::Lse { k } => lse_max(x, k, w),
        }
    }
}

/// The samples a temporal node reads at sample `k`, or `None` when a universal window does not
/// fit (strict convention: `-inf`).
fn span(w: Option<Window>, k: usize, n: usize, universal: bool) -> Option<std::ops::Range<usize>> {
    match w {
        None => Some(k..n),
        Some(w) => {
            let lo = k + w.lo;
            let hi = k + w.hi;
            if universal && hi >= n {
                None
            } else {
                Some(lo.min(n)..(hi + 1).min(n))
            }
        }
    }
}

fn past_span(w: Window, k: usize, universal: bool) -> Option<std::ops::Range<usize>> {
    if k < w.lo || (universal && k < w.hi) {
        return if universal { None } else { Some(0..0) };
    }
    Some(k.saturating_sub(w.hi)..k - w.lo + 1)
}

/// Running AGM-conjunction aggregates of a window that slides forward (both ends
/// non-decreasing), so every window costs O(1) amortized:
/// `m` values, how many are `<= 0`, the sum of the negative ones, `sum ln(1 + x)` of the
/// positive ones, and the infinite ones counted apart (they cannot be taken out of a sum).
#[derive(Default)]
struct AgmWindow {
    m: usize,
    nonpos: usize,
    neg_sum: f64,
    log_sum: f64,
    neg_inf: usize,
    pos_inf: usize,
}

impl AgmWindow {
    /// Adds (`d = 1`) or removes (`d = -1`) one value.
    fn update(&mut self, x: f64, d: i64) {
        let step = |c: &mut usize| *c = (*c as i64 + d) as usize;
        step(&mut self.m);
        let df = d as f64;
        if x == f64::NEG_INFINITY {
            step(&mut self.neg_inf);
            step(&mut self.nonpos);
        } else if x == f64::INFINITY {
            step(&mut self.pos_inf);
        } else if x <= 0.0 {
            step(&mut self.nonpos);
            self.neg_sum += df * x;
        } else {
            self.log_sum += df * x.ln_1p();
        }
    }

    /// `(value, branch)`: the conjunction, and `Some(true)` for the negative branch (weights
    /// `1/m` on negative entries), `Some(false)` for the positive one (weights
    /// `G / (m (1 + x_j))`, `G` returned as the value + 1), `None` when not finite or empty.
    fn value(&self) -> (f64, Option<bool>) {
        let m = self.m as f64;
        if self.m == 0 {
            (f64::INFINITY, None)
        } else if self.neg_inf > 0 {
            (f64::NEG_INFINITY, None)
        } else if self.nonpos > 0 {
            (self.neg_sum / m, Some(true))
        } else if self.pos_inf > 0 {
            (f64::INFINITY, None)
        } else {
            ((self.log_sum / m).exp() - 1.0, Some(false))
        }
    }
}

/// A temporal window node's child and whether it is universal (`always`, `historically`).
fn window_child(op: &Op) -> Option<(usize, bool)> {
    match op {
        Op::Always(_, c) | Op::Historically(_, c) => Some((*c, true)),
        Op::Eventually(_, c) | Op::Once(_, c) => Some((*c, false)),
        _ => None,
    }
}

/// The window each sample reads, for temporal nodes (`None`: a universal window that does
/// not fit, `-inf`). Both ends are non-decreasing in `k`.
fn window_of(op: &Op, k: usize, n: usize) -> Option<std::ops::Range<usize>> {
    match op {
        Op::Always(w, _) => span(*w, k, n, true),
        Op::Eventually(w, _) => span(*w, k, n, false),
        Op::Once(w, _) => past_span(*w, k, false),
        Op::Historically(w, _) => past_span(*w, k, true),
        _ => unreachable!("only temporal window nodes"),
    }
}

/// AGM over sliding windows of `x`: `and` for universal nodes, `or = -and(-x)` for
/// existential ones. Returns the values and, per sample, the branch and window size, for the
/// reverse pass.
fn agm_windows(op: &Op, x: &[f64], universal: bool) -> (Vec<f64>, Vec<(Option<bool>, usize)>) {
    let n = x.len();
    let sign = if universal { 1.0 } else { -1.0 };
    let mut agg = AgmWindow::default();
    let (mut lo, mut hi) = (0usize, 0usize);
    let mut out = Vec::with_capacity(n);
    let mut info = Vec::with_capacity(n);
    for k in 0..n {
        let Some(r) = window_of(op, k, n) else {
            out.push(f64::NEG_INFINITY);
            info.push((None, 0));
            continue;
        };
        let (a, b) = (r.start, r.end.max(r.start));
        if a >= hi {
            // Disjoint from the last window: start afresh (also keeps rounding from piling up).
            agg = AgmWindow::default();
            lo = a;
            hi = a;
        }
        while lo < a {
            agg.update(sign * x[lo], -1);
            lo += 1;
        }
        while hi < b {
            agg.update(sign * x[hi], 1);
            hi += 1;
        }
        let (v, branch) = agg.value();
        if r.is_empty() {
            out.push(if universal {
                f64::INFINITY
            } else {
                f64::NEG_INFINITY
            });
            info.push((None, 0));
        } else {
            out.push(sign * v);
            info.push((branch, agg.m));
        }
    }
    (out, info)
}

/// The reverse pass of [`agm_windows`]: adds `d out / d x` times the adjoints `adj_out` into
/// `adj_x`, with difference arrays over each window (O(n)).
fn agm_windows_back(
    op: &Op,
    x: &[f64],
    out: &[f64],
    info: &[(Option<bool>, usize)],
    adj_out: &[f64],
    adj_x: &mut [f64],
    universal: bool,
) {
    let n = x.len();
    let sign = if universal { 1.0 } else { -1.0 };
    // d(sign * and(sign * x)) / dx_j = and'(sign * x)_j: the sign cancels.
    let mut neg = vec![0.0; n + 1];
    let mut pos = vec![0.0; n + 1];
    for k in 0..n {
        let a = adj_out[k];
        let (branch, m) = info[k];
        if a == 0.0 || !out[k].is_finite() || m == 0 {
            continue;
        }
        let Some(r) = window_of(op, k, n) else {
            continue;
        };
        match branch {
            Some(true) => {
                neg[r.start] += a / m as f64;
                neg[r.end] -= a / m as f64;
            }
            Some(false) => {
                let g = sign * out[k] + 1.0;
                pos[r.start] += a * g / m as f64;
                pos[r.end] -= a * g / m as f64;
            }
            None => {}
        }
    }
    let (mut cn, mut cp) = (0.0, 0.0);
    for j in 0..n {
        cn += neg[j];
        cp += pos[j];
        let y = sign * x[j];
        if y < 0.0 && y.is_finite() {
            adj_x[j] += cn;
        } else if y > 0.0 && y.is_finite() {
            adj_x[j] += cp / (1.0 + y);
        }
    }
}

impl Compiled {
    /// Smooth robustness at sample 0 and its gradient with respect to every sample of every
    /// channel of `signal`.
    pub fn smooth(&self, signal: &Signal, sm: Smooth) -> SmoothValue {
        self.smooth_in(signal, sm, &mut Workspace::default())
    }

    /// [`Compiled::smooth`] reusing the buffers of `ws` from an earlier call (an optimizer
    /// evaluates the same formula many times).
    pub fn smooth_in(&self, signal: &Signal, sm: Smooth, ws: &mut Workspace) -> SmoothValue {
        let n = signal.len();
        let mut buf = Vec::new();
        let mut w = Vec::new();
        // Forward pass.
        let mut pool: Vec<Vec<f64>> = std::mem::take(&mut ws.vals);
        let mut vals: Vec<Vec<f64>> = Vec::with_capacity(self.nodes.len());
        let mut windows: Vec<Option<WindowInfo>> = Vec::with_capacity(self.nodes.len());
        // d node / d child of every n-ary node at every sample, flattened; node i's start.
        let mut weights: Vec<f64> = std::mem::take(&mut ws.weights);
        weights.clear();
        let arity: usize = self
            .nodes
            .iter()
            .map(|op| match op {
                Op::And(cs) | Op::Or(cs) => cs.len(),
                Op::Polytope(f) => f.len(),
                _ => 0,
            })
            .sum();
        weights.reserve(arity * n);
        let mut nary_at: Vec<usize> = Vec::with_capacity(self.nodes.len());
        for op in &self.nodes {
            nary_at.push(weights.len());
            if let (Smooth::Agm, Some((c, universal))) = (sm, window_child(op)) {
                let (v, info) = agm_windows(op, &vals[c], universal);
                vals.push(v);
                windows.push(Some(info));
                continue;
            }
            windows.push(None);
            let mut v = pool.pop().unwrap_or_default();
            v.clear();
            match op {
                Op::True => v.resize(n, f64::INFINITY),
                Op::False => v.resize(n, f64::NEG_INFINITY),
                Op::Affine(a) => v.extend((0..n).map(|k| a.eval(signal, k))),
                Op::Polytope(faces) => v.extend((0..n).map(|k| {
                    buf.clear();
                    buf.extend(faces.iter().map(|a| a.eval(signal, k)));
                    let v = sm.and(&buf, &mut w);
                    weights.extend_from_slice(&w);
                    v
                })),
                Op::Not(c) => v.extend(vals[*c].iter().map(|x| -x)),
                Op::And(cs) | Op::Or(cs) => v.extend((0..n).map(|k| {
                    buf.clear();
                    buf.extend(cs.iter().map(|c| vals[*c][k]));
                    let v = if matches!(op, Op::And(_)) {
                        sm.and(&buf, &mut w)
                    } else {
                        sm.or(&buf, &mut w)
                    };
                    // Keep the partial derivatives for the reverse pass.
                    weights.extend_from_slice(&w);
                    v
                })),
                Op::Implies(a, b) => {
                    v.extend((0..n).map(|k| sm.or(&[-vals[*a][k], vals[*b][k]], &mut w)))
                }
                Op::Always(win, c) => v.extend((0..n).map(|k| match span(*win, k, n, true) {
                    None => f64::NEG_INFINITY,
                    Some(r) if r.is_empty() => f64::INFINITY,
                    Some(r) => sm.and(&vals[*c][r], &mut w),
                })),
                Op::Eventually(win, c) => v.extend((0..n).map(|k| match span(*win, k, n, false) {
                    Some(r) if !r.is_empty() => sm.or(&vals[*c][r], &mut w),
                    _ => f64::NEG_INFINITY,
                })),
                Op::Until(win, a, b) => v.extend((0..n).map(|k| {
                    until_value(&vals[*a], &vals[*b], *win, k, sm, &mut buf, &mut w, None)
                })),
                Op::Next(c) => v.extend(
                    (0..n).map(|k| vals[*c].get(k + 1).copied().unwrap_or(f64::NEG_INFINITY)),
                ),
                Op::Once(win, c) => v.extend((0..n).map(|k| match past_span(*win, k, false) {
                    Some(r) if !r.is_empty() => sm.or(&vals[*c][r], &mut w),
                    _ => f64::NEG_INFINITY,
                })),
                Op::Historically(win, c) => {
                    v.extend((0..n).map(|k| match past_span(*win, k, true) {
                        None => f64::NEG_INFINITY,
                        Some(r) => sm.and(&vals[*c][r], &mut w),
                    }))
                }
            };
            vals.push(v);
        }
        let root = self.root();
        let value = vals[root].first().copied().unwrap_or(f64::NEG_INFINITY);

        // Reverse pass.
        let mut adj: Vec<Vec<f64>> = std::mem::take(&mut ws.adj);
        adj.resize_with(self.nodes.len(), Vec::new);
        for a in &mut adj {
            a.clear();
            a.resize(n, 0.0);
        }
        let mut gradient = vec![vec![0.0; n]; signal.names().len()];
        if n > 0 {
            adj[root][0] = 1.0;
        }
        for (i, op) in self.nodes.iter().enumerate().rev() {
            if let (Some(info), Some((c, universal))) = (&windows[i], window_child(op)) {
                let (head, tail) = adj.split_at_mut(i);
                agm_windows_back(
                    op,
                    &vals[c],
                    &vals[i],
                    info,
                    &tail[0],
                    &mut head[c],
                    universal,
                );
                continue;
            }
            for k in 0..n {
                let a = adj[i][k];
                if a == 0.0 || !vals[i][k].is_finite() {
                    continue;
                }
                match op {
                    Op::True | Op::False => {}
                    Op::Polytope(faces) => {
                        let off = nary_at[i] + k * faces.len();
                        for (af, wi) in faces.iter().zip(&weights[off..off + faces.len()]) {
                            for &(ch, c) in &af.terms {
                                gradient[ch][k] += a * wi * c;
                            }
                        }
                    }
                    Op::Affine(af) => {
                        for &(ch, c) in &af.terms {
                            gradient[ch][k] += a * c;
                        }
                    }
                    Op::Not(c) => adj[*c][k] -= a,
                    Op::And(cs) | Op::Or(cs) => {
                        let off = nary_at[i] + k * cs.len();
                        for (c, wi) in cs.iter().zip(&weights[off..off + cs.len()]) {
                            adj[*c][k] += a * wi;
                        }
                    }
                    Op::Implies(x, y) => {
                        sm.or(&[-vals[*x][k], vals[*y][k]], &mut w);
                        adj[*x][k] -= a * w[0];
                        adj[*y][k] += a * w[1];
                    }
                    Op::Always(win, c) | Op::Eventually(win, c) => {
                        let universal = matches!(op, Op::Always(..));
                        if let Some(r) = span(*win, k, n, universal) {
                            if universal {
                                sm.and(&vals[*c][r.clone()], &mut w)
                            } else {
                                sm.or(&vals[*c][r.clone()], &mut w)
                            };
                            for (j, wi) in r.zip(&w) {
                                adj[*c][j] += a * wi;
                            }
                        }
                    }
                    Op::Once(win, c) | Op::Historically(win, c) => {
                        let universal = matches!(op, Op::Historically(..));
                        if let Some(r) = past_span(*win, k, universal) {
                            if universal {
                                sm.and(&vals[*c][r.clone()], &mut w)
                            } else {
                                sm.or(&vals[*c][r.clone()], &mut w)
                            };
                            for (j, wi) in r.zip(&w) {
                                adj[*c][j] += a * wi;
                            }
                        }
                    }
                    Op::Next(c) => {
                        if k + 1 < n {
                            adj[*c][k + 1] += a;
                        }
                    }
                    Op::Until(win, x, y) => {
                        let mut contrib = Vec::new();
                        until_value(
                            &vals[*x],
                            &vals[*y],
                            *win,
                            k,
                            sm,
                            &mut buf,
                            &mut w,
                            Some(&mut contrib),
                        );
                        for (node_is_g, j, d) in contrib {
                            let target = if node_is_g { *y } else { *x };
                            adj[target][j] += a * d;
                        }
                    }
                }
            }
        }
        ws.weights = weights;
        ws.vals = vals;
        ws.adj = adj;
        SmoothValue { value, gradient }
    }
}

/// Smooth `until` at sample `k`: `or_j and(g_j, f_k, ..., f_j)` over the window. With `grad`,
/// pushes `(is_g, sample, d value / d input)` for every input.
#[allow(clippy::too_many_arguments)]
fn until_value(
    f: &[f64],
    g: &[f64],
    win: Window,
    k: usize,
    sm: Smooth,
    buf: &mut Vec<f64>,
    w: &mut Vec<f64>,
    grad: Option<&mut Vec<(bool, usize, f64)>>,
) -> f64 {
    let n = f.len();
    let lo = k + win.lo;
    let hi = (k + win.hi).min(n.saturating_sub(1));
    if lo > hi || lo >= n {
        return f64::NEG_INFINITY;
    }
    let mut inner = Vec::with_capacity(hi - lo + 1);
    let mut inner_w: Vec<Vec<f64>> = Vec::new();
    for j in lo..=hi {
        buf.clear();
        buf.push(g[j]);
        buf.extend_from_slice(&f[k..=j]);
        inner.push(sm.and(buf, w));
        if grad.is_some() {
            inner_w.push(w.clone());
        }
    }
    let mut outer_w = Vec::new();
    let v = sm.or(&inner, &mut outer_w);
    if let Some(out) = grad {
        for (idx, j) in (lo..=hi).enumerate() {
            let ow = outer_w[idx];
            if ow == 0.0 || !inner[idx].is_finite() {
                continue;
            }
            let iw = &inner_w[idx];
            out.push((true, j, ow * iw[0]));
            for (t, i) in (k..=j).enumerate() {
                out.push((false, i, ow * iw[t + 1]));
            }
        }
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sliding_agm_equals_the_direct_mean() {
        let x: Vec<f64> = (0..60)
            .map(|k| ((k * 37 % 23) as f64 / 11.0 - 1.0) * 0.7)
            .collect();
        let n = x.len();
        let mut w = Vec::new();
        let ops = [
            Op::Always(Some(Window { lo: 2, hi: 9 }), 0),
            Op::Always(None, 0),
            Op::Eventually(Some(Window { lo: 0, hi: 70 }), 0),
            Op::Eventually(Some(Window { lo: 3, hi: 5 }), 0),
            Op::Once(Window { lo: 1, hi: 6 }, 0),
            Op::Historically(Window { lo: 0, hi: 4 }, 0),
        ];
        for op in &ops {
            let universal = matches!(op, Op::Always(..) | Op::Historically(..));
            let (fast, _) = agm_windows(op, &x, universal);
            for (k, got) in fast.iter().enumerate() {
                let want = match window_of(op, k, n) {
                    None => f64::NEG_INFINITY,
                    Some(r) if r.is_empty() && universal => f64::INFINITY,
                    Some(r) if r.is_empty() => f64::NEG_INFINITY,
                    Some(r) if universal => agm_and(&x[r], &mut w),
                    Some(r) => agm_or(&x[r], &mut w),
                };
                assert!(
                    *got == want || (got - want).abs() < 1e-12,
                    "{op:?} at {k}: {got} vs {want}"
                );
            }
        }
    }
}
