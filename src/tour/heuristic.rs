//! Tours for sites with more operators than the exact DP takes: nearest neighbour, improved by
//! moving and reversing operators, each order refilled optimally; with a lower bound.
//!
//! **Refills for a fixed order** (`split`): `h(i, t)` is the least cost of serving the first
//! `i` operators of the order with `t` tools left; the next operator is reached directly
//! (`t >= 1`) or through the best station (`min_r c(a, r) + c(r, b)`, leaving `C - 1`).
//!
//! **Lower bound**: every operator has one incoming and one outgoing move in any tour, all
//! distinct, so the cost is at least `max(sum_q min_i c(i, q), sum_q min_j c(q, j))`.

use super::{Problem, Stop, Tour};

/// The best refills for serving operators in `order`, and the cost: ending at the best
/// station, or at station `end` when given.
pub(super) fn split(p: &Problem, order: &[usize], end: Option<usize>) -> (f64, Vec<Stop>) {
    let cap = p.capacity;
    let n = order.len();
    let inf = f64::INFINITY;
    let best_station = |a: usize, b: Option<usize>| {
        (0..p.stations)
            .map(|r| {
                let s = p.station_node(r);
                (p.c(a, s) + b.map_or(0.0, |b| p.c(s, b)), r)
            })
            .fold((inf, 0), |x, y| if y.0 < x.0 { y } else { x })
    };
    // h[i][t], with the choice that led there: refill station or none.
    let mut h = vec![vec![inf; cap + 1]; n + 1];
    let mut how: Vec<Vec<(usize, Option<usize>)>> = vec![vec![(0, None); cap + 1]; n + 1];
    h[0][p.tools_at_start] = 0.0;
    for i in 0..n {
        let at = if i == 0 {
            0
        } else {
            p.operator_node(order[i - 1])
        };
        let to = p.operator_node(order[i]);
        for t in 0..=cap {
            let base = h[i][t];
            if !base.is_finite() {
                continue;
            }
            if t >= 1 && base + p.c(at, to) < h[i + 1][t - 1] {
                h[i + 1][t - 1] = base + p.c(at, to);
                how[i + 1][t - 1] = (t, None);
            }
            if t < cap && (i > 0 || p.tools_at_start < cap) {
                let (c, r) = best_station(at, Some(to));
                if base + c < h[i + 1][cap - 1] {
                    h[i + 1][cap - 1] = base + c;
                    how[i + 1][cap - 1] = (t, Some(r));
                }
            }
        }
    }
    let last = if n == 0 {
        0
    } else {
        p.operator_node(order[n - 1])
    };
    let (end_c, end_r) = match end {
        Some(r) => (p.c(last, p.station_node(r)), r),
        None => best_station(last, None),
    };
    let (mut cost, mut t) = (inf, 0);
    for (tt, v) in h[n].iter().enumerate() {
        if v + end_c < cost {
            cost = v + end_c;
            t = tt;
        }
    }
    let mut stops = vec![Stop::End(end_r)];
    for i in (1..=n).rev() {
        let (pt, refill) = how[i][t];
        stops.push(Stop::Handover(order[i - 1]));
        if let Some(r) = refill {
            stops.push(Stop::Refill(r));
        }
        t = pt;
    }
    stops.reverse();
    (cost, stops)
}

fn lower_bound(p: &Problem) -> f64 {
    let nodes = p.nodes();
    let (mut inb, mut out) = (0.0, 0.0);
    for q in 0..p.operators {
        let v = p.operator_node(q);
        inb += (0..nodes)
            .filter(|&i| i != v)
            .map(|i| p.c(i, v))
            .fold(f64::INFINITY, f64::min);
        out += (1..nodes)
            .filter(|&j| j != v)
            .map(|j| p.c(v, j))
            .fold(f64::INFINITY, f64::min);
    }
    inb.max(out)
}

pub fn solve(p: &Problem, rounds: usize) -> Tour {
    let n = p.operators;
    // Nearest neighbour from the depot.
    let mut order = Vec::with_capacity(n);
    let mut left: Vec<usize> = (0..n).collect();
    let mut at = 0;
    while !left.is_empty() {
        let (i, _) = left
            .iter()
            .enumerate()
            .map(|(i, &q)| (i, p.c(at, p.operator_node(q))))
            .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
        let q = left.remove(i);
        order.push(q);
        at = p.operator_node(q);
    }
    let (mut best, mut stops) = split(p, &order, None);
    // First-improvement local search: move one operator, or reverse a run.
    for _ in 0..rounds {
        let mut improved = false;
        for i in 0..n {
            for j in 0..n {
                if i == j {
                    continue;
                }
                let mut cand = order.clone();
                let q = cand.remove(i);
                cand.insert(j, q);
                let (c, s) = split(p, &cand, None);
                if c < best - 1e-12 {
                    (best, stops, order, improved) = (c, s, cand, true);
                }
            }
        }
        for i in 0..n {
            for j in i + 2..=n {
                let mut cand = order.clone();
                cand[i..j].reverse();
                let (c, s) = split(p, &cand, None);
                if c < best - 1e-12 {
                    (best, stops, order, improved) = (c, s, cand, true);
                }
            }
        }
        if !improved {
            break;
        }
    }
    let lb = lower_bound(p).min(best);
    Tour {
        stops,
        cost: best,
        optimal: false,
        lower_bound: lb,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random_problem(n: usize, m: usize, cap: usize, seed: u64) -> Problem {
        let mut s = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut rnd = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 10.0
        };
        let pts: Vec<(f64, f64)> = (0..1 + n + m).map(|_| (rnd(), rnd())).collect();
        let k = pts.len();
        let cost = (0..k * k)
            .map(|i| {
                let (a, b) = (pts[i / k], pts[i % k]);
                ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt()
            })
            .collect();
        Problem {
            operators: n,
            stations: m,
            capacity: cap,
            tools_at_start: cap,
            cost,
        }
    }

    #[test]
    fn heuristic_is_valid_and_never_below_the_optimum_or_above_its_bound() {
        for seed in 0..40 {
            let p = random_problem(
                3 + (seed as usize % 6),
                1 + seed as usize % 3,
                1 + seed as usize % 3,
                seed,
            );
            let exact = super::super::dp::solve(&p);
            let h = solve(&p, 50);
            assert!(p.is_valid(&h.stops) && p.is_valid(&exact.stops), "{h:?}");
            assert!((p.cost_of(&h.stops) - h.cost).abs() < 1e-9);
            assert!((p.cost_of(&exact.stops) - exact.cost).abs() < 1e-9);
            assert!(
                h.cost >= exact.cost - 1e-9,
                "seed {seed}: heuristic {} below optimum {}",
                h.cost,
                exact.cost
            );
            assert!(
                h.lower_bound <= exact.cost + 1e-9,
                "seed {seed}: bound {} above optimum {}",
                h.lower_bound,
                exact.cost
            );
        }
    }

    #[test]
    fn split_refills_optimally_for_a_fixed_order() {
        let p = random_problem(5, 2, 2, 7);
        let order: Vec<usize> = (0..5).collect();
        let (c, stops) = split(&p, &order, None);
        assert!(p.is_valid(&stops));
        // Brute force: refill or not (best station) after each of the first 4 handovers.
        let mut best = f64::INFINITY;
        for pattern in 0..(3u32.pow(4)) {
            let mut s = Vec::new();
            let mut x = pattern;
            for (i, q) in order.iter().enumerate() {
                s.push(Stop::Handover(*q));
                if i < 4 {
                    match x % 3 {
                        1 => s.push(Stop::Refill(0)),
                        2 => s.push(Stop::Refill(1)),
                        _ => {}
                    }
                    x /= 3;
                }
            }
            for r in 0..2 {
                let mut t = s.clone();
                t.push(Stop::End(r));
                if p.is_valid(&t) {
                    best = best.min(p.cost_of(&t));
                }
            }
        }
        assert!((c - best).abs() < 1e-9, "{c} vs brute force {best}");
    }
}
