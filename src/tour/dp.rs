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
//! tour       = min_{t, q, r} f(all, t, q) + c(q, r)
//! ```
//!
//! with `t_0` the tools at the depot and, when `t_0 < C`, `g(∅, r) = c(depot, r)`.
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

pub fn solve(p: &Problem) -> Tour {
    let n = p.operators;
    let m = p.stations;
    let cap = p.capacity.min(n.max(1));
    let full = (1usize << n) - 1;
    // Index f by (mask, t, q) with t in 0..cap (tools left after serving), q in 0..n.
    let fi = |mask: usize, t: usize, q: usize| (mask * cap + t) * n + q;
    let gi = |mask: usize, r: usize| mask * m + r;
    let mut f = vec![f64::INFINITY; (full + 1) * cap * n.max(1)];
    let mut f_from = vec![From::None; f.len()];
    let mut g = vec![f64::INFINITY; (full + 1) * m];
    let mut g_from = vec![(0u8, 0u8); g.len()];
    let station = |r: usize| p.station_node(r);
    let op = |q: usize| p.operator_node(q);
    // Tools on board at the depot (a full load counts as `cap`).
    let start_tools = p.tools_at_start.min(cap);
    // A first stop at a station, when the vehicle does not start full.
    if p.tools_at_start < p.capacity {
        for r in 0..m {
            g[gi(0, r)] = p.c(0, station(r));
            g_from[gi(0, r)] = (u8::MAX, 0);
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
                        let v = g[gi(prev, r)] + p.c(station(r), op(q));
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
                        let v = f[fi(prev, t + 1, pq)] + p.c(op(pq), op(q));
                        if v < best {
                            best = v;
                            from = From::Operator(pq as u8, (t + 1) as u8);
                        }
                    }
                }
                f[fi(mask, t, q)] = best;
                f_from[fi(mask, t, q)] = from;
            }
        }
        if mask != full {
            for r in 0..m {
                let mut best = f64::INFINITY;
                let mut arg = (0u8, 0u8);
                for q in 0..n {
                    if mask & (1 << q) == 0 {
                        continue;
                    }
                    for t in 0..cap {
                        let v = f[fi(mask, t, q)] + p.c(op(q), station(r));
                        if v < best {
                            best = v;
                            arg = (q as u8, t as u8);
                        }
                    }
                }
                g[gi(mask, r)] = best;
                g_from[gi(mask, r)] = arg;
            }
        }
    }
    // The end.
    let (mut cost, mut end) = (f64::INFINITY, (0usize, 0usize, 0usize));
    if n == 0 {
        for r in 0..m {
            if p.c(0, station(r)) < cost {
                cost = p.c(0, station(r));
                end = (0, 0, r);
            }
        }
        return Tour {
            stops: vec![Stop::End(end.2)],
            cost,
            optimal: true,
            lower_bound: cost,
        };
    }
    for q in 0..n {
        for t in 0..cap {
            for r in 0..m {
                let v = f[fi(full, t, q)] + p.c(op(q), station(r));
                if v < cost {
                    cost = v;
                    end = (q, t, r);
                }
            }
        }
    }
    // Walk back.
    let mut stops = vec![Stop::End(end.2)];
    let (mut mask, mut t, mut q) = (full, end.1, end.0);
    loop {
        stops.push(Stop::Handover(q));
        match f_from[fi(mask, t, q)] {
            From::Depot | From::None => break,
            From::Operator(pq, pt) => {
                mask &= !(1 << q);
                q = pq as usize;
                t = pt as usize;
            }
            From::Station(r) => {
                mask &= !(1 << q);
                stops.push(Stop::Refill(r as usize));
                let (pq, pt) = g_from[gi(mask, r as usize)];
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
    Tour {
        stops,
        cost,
        optimal: true,
        lower_bound: cost,
    }
}
