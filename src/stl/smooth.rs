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
    w.clear();
    w.resize(x.len(), 0.0);
    let m = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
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

/// LSE min with temperature `k`: `-max_k(-x)`; `w` receives `d/dx_i`.
pub fn lse_min(x: &[f64], k: f64, w: &mut Vec<f64>) -> f64 {
    w.clear();
    w.resize(x.len(), 0.0);
    let m = x.iter().copied().fold(f64::INFINITY, f64::min);
    if !m.is_finite() {
        return m;
    }
    let mut s = 0.0;
    for (wi, xi) in w.iter_mut().zip(x) {
        *wi = (-k * (xi - m)).exp();
        s += *wi;
    }
    for wi in w.iter_mut() {
        *wi /= s;
    }
    m - s.ln() / k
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
        let g = (x.iter().map(|v| (1.0 + v).ln()).sum::<f64>() / m).exp();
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
        let p = (x.iter().map(|v| (1.0 - v).ln()).sum::<f64>() / m).exp();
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

impl Compiled {
    /// Smooth robustness at sample 0 and its gradient with respect to every sample of every
    /// channel of `signal`.
    pub fn smooth(&self, signal: &Signal, sm: Smooth) -> SmoothValue {
        let n = signal.len();
        let mut buf = Vec::new();
        let mut w = Vec::new();
        // Forward pass.
        let mut vals: Vec<Vec<f64>> = Vec::with_capacity(self.nodes.len());
        for op in &self.nodes {
            let v: Vec<f64> = match op {
                Op::True => vec![f64::INFINITY; n],
                Op::False => vec![f64::NEG_INFINITY; n],
                Op::Affine(a) => (0..n).map(|k| a.eval(signal, k)).collect(),
                Op::Not(c) => vals[*c].iter().map(|x| -x).collect(),
                Op::And(cs) | Op::Or(cs) => (0..n)
                    .map(|k| {
                        buf.clear();
                        buf.extend(cs.iter().map(|c| vals[*c][k]));
                        if matches!(op, Op::And(_)) {
                            sm.and(&buf, &mut w)
                        } else {
                            sm.or(&buf, &mut w)
                        }
                    })
                    .collect(),
                Op::Implies(a, b) => (0..n)
                    .map(|k| sm.or(&[-vals[*a][k], vals[*b][k]], &mut w))
                    .collect(),
                Op::Always(win, c) => (0..n)
                    .map(|k| match span(*win, k, n, true) {
                        None => f64::NEG_INFINITY,
                        Some(r) if r.is_empty() => f64::INFINITY,
                        Some(r) => sm.and(&vals[*c][r], &mut w),
                    })
                    .collect(),
                Op::Eventually(win, c) => (0..n)
                    .map(|k| match span(*win, k, n, false) {
                        Some(r) if !r.is_empty() => sm.or(&vals[*c][r], &mut w),
                        _ => f64::NEG_INFINITY,
                    })
                    .collect(),
                Op::Until(win, a, b) => (0..n)
                    .map(|k| until_value(&vals[*a], &vals[*b], *win, k, sm, &mut buf, &mut w, None))
                    .collect(),
                Op::Next(c) => (0..n)
                    .map(|k| vals[*c].get(k + 1).copied().unwrap_or(f64::NEG_INFINITY))
                    .collect(),
                Op::Once(win, c) => (0..n)
                    .map(|k| match past_span(*win, k, false) {
                        Some(r) if !r.is_empty() => sm.or(&vals[*c][r], &mut w),
                        _ => f64::NEG_INFINITY,
                    })
                    .collect(),
                Op::Historically(win, c) => (0..n)
                    .map(|k| match past_span(*win, k, true) {
                        None => f64::NEG_INFINITY,
                        Some(r) => sm.and(&vals[*c][r], &mut w),
                    })
                    .collect(),
            };
            vals.push(v);
        }
        let root = self.root();
        let value = vals[root].first().copied().unwrap_or(f64::NEG_INFINITY);

        // Reverse pass.
        let mut adj: Vec<Vec<f64>> = self.nodes.iter().map(|_| vec![0.0; n]).collect();
        let mut gradient = vec![vec![0.0; n]; signal.names().len()];
        if n > 0 {
            adj[root][0] = 1.0;
        }
        for (i, op) in self.nodes.iter().enumerate().rev() {
            for k in 0..n {
                let a = adj[i][k];
                if a == 0.0 || !vals[i][k].is_finite() {
                    continue;
                }
                match op {
                    Op::True | Op::False => {}
                    Op::Affine(af) => {
                        for &(ch, c) in &af.terms {
                            gradient[ch][k] += a * c;
                        }
                    }
                    Op::Not(c) => adj[*c][k] -= a,
                    Op::And(cs) | Op::Or(cs) => {
                        buf.clear();
                        buf.extend(cs.iter().map(|c| vals[*c][k]));
                        if matches!(op, Op::And(_)) {
                            sm.and(&buf, &mut w)
                        } else {
                            sm.or(&buf, &mut w)
                        };
                        for (c, wi) in cs.iter().zip(&w) {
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
