//! The exact tour by dynamic programming over subsets (Held–Karp with tools and stations).
//!
//! `f(S, t, q)`: the least cost of a walk from the depot that has served the set `S`, has `t`
//! tools left and stands at operator `q ∈ S` (just served); `g(S, r)`: the same standing at
//! station `r` just after a refill (`t = C`). With `c` the cost matrix:
//!
//! ```text
//! f(S, t, q) = min( c(depot, q)                 if S = {q}, t = t_0 - 1,
//!                   min_{p ∈ S∖q} f(S∖q, t+1, p) + c(p, q),
//!                   min_r g(S∖q, r) + c(r, q)   if t = C - 1 )
//! g(S, r)    = min_{t < C, q ∈ S} f(S, t, q) + c(q, r)
//! end(S, r)  = min_{t, q ∈ S} f(S, t, q) + c(q, r)      (end(∅, r) = c(depot, r))
//! tour       = min_r end(all, r)
//! ```
//!
//! with `t_0` the tools at the depot and, when `t_0 < C`, `g(∅, r) = c(depot, r)`. The table
//! holds every subset, so the best tour that serves exactly `S` and ends at `r` is read off it
//! for every `S` at once ([`Table::end`], [`Table::walk`]): what a fleet's assignment needs.
//! O(2^n · C · n · (n + m)) time and O(2^n · (C n + m)) memory.

use super::{Problem, Stop, Tour};

/// The most operators the DP accepts (memory: 2^20 states times the rest).
pub const MAX_OPERATORS: usize = 20;

#[derive(Clone, Copy)]
enum From {
    Depot,
    Operator(u8, u8),
    Station(u8),
    None,
}

/// The DP's tables over every subset of operators, with the choices that attain them.
pub struct Table<'a> {
    p: &'a Problem,
    cap: usize,
    f: Vec<f64>,
    f_from: Vec<From>,
    g: Vec<f64>,
    g_from: Vec<(u8, u8)>,
}

impl<'a> Table<'a> {
    fn fi(&self, mask: usize, t: usize, q: usize) -> usize {
        (mask * self.cap + t) * self.p.operators + q
    }

    fn gi(&self, mask: usize, r: usize) -> usize {
        mask * self.p.stations + r
    }

    /// Fills the tables of problem `p` (checked by the caller, `p.operators <= MAX_OPERATORS`).
    pub fn new(p: &'a Problem) -> Self {
        let n = p.operators;
        let m = p.stations;
        let cap = p.capacity.min(n.max(1));
        let full = (1usize << n) - 1;
        let mut tb = Table {
            p,
            cap,
            f: vec![f64::INFINITY; (full + 1) * cap * n.max(1)],
            f_from: vec![From::None; (full + 1) * cap * n.max(1)],
            g: vec![f64::INFINITY; (full + 1) * m],
            g_from: vec![(0u8, 0u8); (full + 1) * m],
        };
        let station = |r: usize| p.station_node(r);
        let op = |q: usize| p.operator_node(q);
        // Tools on board at the depot (a full load counts as `cap`).
        let start_tools = p.tools_at_start.min(cap);
        // A first stop at a station, when the vehicle does not start full.
        if p.tools_at_start < p.capacity {
            for r in 0..m {
                let i = tb.gi(0, r);
                tb.g[i] = p.c(0, station(r));
                tb.g_from[i] = (u8::MAX, 0);
            }
        }
        for mask in 1..=full {
            for q in 0..n {
                if mask & (1 << q) == 0 {
                    continue;
                }
                let prev = mask & !(1 << q);
                for t in 0..cap {
                    let mut best = f64::INFINITY;
                    let mut from = From::None;
                    if prev == 0 && start_tools >= 1 && t == start_tools - 1 {
                        best = p.c(0, op(q));
                        from = From::Depot;
                    }
                    if t == cap - 1 {
                        for r in 0..m {
                            let v = tb.g[tb.gi(prev, r)] + p.c(station(r), op(q));
                            if v < best {
                                best = v;
                                from = From::Station(r as u8);
                            }
                        }
                    }
                    if t + 1 < cap && prev != 0 {
                        for pq in 0..n {
                            if prev & (1 << pq) == 0 {
                                continue;
                            }
                            let v = tb.f[tb.fi(prev, t + 1, pq)] + p.c(op(pq), op(q));
                            if v < best {
                                best = v;
                                from = From::Operator(pq as u8, (t + 1) as u8);
                            }
                        }
                    }
                    let i = tb.fi(mask, t, q);
                    tb.f[i] = best;
                    tb.f_from[i] = from;
                }
            }
            if mask != full {
                for r in 0..m {
                    let (best, arg) = tb.last_before(mask, r);
                    let i = tb.gi(mask, r);
                    tb.g[i] = best;
                    tb.g_from[i] = arg;
                }
            }
        }
        tb
    }

    /// `min_{t, q ∈ S} f(S, t, q) + c(q, r)` and its `(q, t)`.
    fn last_before(&self, mask: usize, r: usize) -> (f64, (u8, u8)) {
        let p = self.p;
        let mut best = (f64::INFINITY, (0u8, 0u8));
        for q in (0..p.operators).filter(|q| mask & (1 << q) != 0) {
            for t in 0..self.cap {
                let v = self.f[self.fi(mask, t, q)] + p.c(p.operator_node(q), p.station_node(r));
                if v < best.0 {
                    best = (v, (q as u8, t as u8));
                }
            }
        }
        best
    }

    /// `end(S, r)`: the least cost of a tour that serves exactly the operators of `mask` and
    /// ends at station `r` (infinite when none does).
    pub fn end(&self, mask: usize, r: usize) -> f64 {
        if mask == 0 {
            return self.p.c(0, self.p.station_node(r));
        }
        self.last_before(mask, r).0
    }

    /// The stops of the tour [`Table::end`] costs.
    pub fn walk(&self, mask: usize, r: usize) -> Vec<Stop> {
        if mask == 0 {
            return vec![Stop::End(r)];
        }
        let (_, (q, t)) = self.last_before(mask, r);
        self.walk_from(mask, r, q as usize, t as usize)
    }

    /// The stops of the tour that ends at station `r` from operator `q` with `t` tools left,
    /// having served `mask`.
    fn walk_from(&self, mask: usize, r: usize, q: usize, t: usize) -> Vec<Stop> {
        let mut stops = vec![Stop::End(r)];
        let (mut mask, mut t, mut q) = (mask, t, q);
        loop {
            stops.push(Stop::Handover(q));
            match self.f_from[self.fi(mask, t, q)] {
                From::Depot | From::None => break,
                From::Operator(pq, pt) => {
                    mask &= !(1 << q);
                    q = pq as usize;
                    t = pt as usize;
                }
                From::Station(r) => {
                    mask &= !(1 << q);
                    stops.push(Stop::Refill(r as usize));
                    let (pq, pt) = self.g_from[self.gi(mask, r as usize)];
                    if pq == u8::MAX {
                        // The refill was the first stop, straight from the depot.
                        break;
                    }
                    q = pq as usize;
                    t = pt as usize;
                }
            }
        }
        stops.reverse();
        stops
    }
}

pub fn solve(p: &Problem) -> Tour {
    let tb = Table::new(p);
    let n = p.operators;
    let full = (1usize << n) - 1;
    if n == 0 {
        let (mut cost, mut end) = (f64::INFINITY, 0);
        for r in 0..p.stations {
            if tb.end(0, r) < cost {
                (cost, end) = (tb.end(0, r), r);
            }
        }
        return Tour {
            stops: tb.walk(0, end),
            cost,
            optimal: true,
            lower_bound: cost,
        };
    }
    // The first least (q, t, r), in that order: ties resolve as they always have.
    let (mut cost, mut end) = (f64::INFINITY, (0, 0, 0));
    for q in 0..n {
        for t in 0..tb.cap {
            for r in 0..p.stations {
                let v = tb.f[tb.fi(full, t, q)] + p.c(p.operator_node(q), p.station_node(r));
                if v < cost {
                    (cost, end) = (v, (q, t, r));
                }
            }
        }
    }
    Tour {
        stops: tb.walk_from(full, end.2, end.0, end.1),
        cost,
        optimal: true,
        lower_bound: cost,
    }
}
