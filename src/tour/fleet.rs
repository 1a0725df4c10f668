//! The fleet's tour: who serves whom, and each vehicle's order with its refills, minimizing the
//! makespan, the latest vehicle's legs plus dwells (`docs/fleet.md`, "The joint tour").
//!
//! Each vehicle `v` has its own tour problem over the same operators and stations, its start,
//! limits and capacity in its costs. With the dwells folded into them (every arrival at an
//! operator costs `T_han` more, every arrival at a station `T_rs` more, and the end takes one
//! `T_rs` back), vehicle `v`'s least time serving exactly the set `U` and ending at station `r`
//! is the single-vehicle DP's `end(U, r)` ([`super::dp::Table`]), `T_v(U, r)`. The fleet then
//! solves
//!
//! ```text
//! H_0(∅, ∅)               = (0, 0)
//! H_{v+1}(S ∪ U, E ∪ {r}) = min over U ∩ S = ∅, r ∉ E of
//!                           ( max(H_v(S, E).0, T_v(U, r)),  H_v(S, E).1 + T_v(U, r) )
//! makespan                = min_E H_V(all, E)
//! ```
//!
//! over the sets `S` of operators served so far and `E` of the stations the vehicles so far end
//! in, ordered by the makespan first and the summed time second (so that a vehicle off the
//! critical path still flies its quickest tour). The vehicles end in distinct stations when
//! there are at least as many stations as vehicles (two vehicles kept apart cannot rest in one
//! station box); with fewer, `E` is dropped. That is `V · 3^n · m · 2^m` steps: exact up to
//! [`FLEET_WORK`] and `TourSettings::max_exact_operators`; beyond, a heuristic (greedy
//! insertion, then moves and swaps between the vehicles, each order refilled optimally) with a
//! lower bound:
//!
//! ```text
//! makespan >= max( max_q min_v T_v({q}),  L / V )
//! ```
//!
//! (whoever serves `q` flies at least its tour of `q` alone; `L` bounds the vehicles' summed
//! time from below, every handover's arrival and dwell, every vehicle's last move, the refills
//! that cannot be avoided ([`load`]), and the busiest vehicle carries at least the average).

use super::dp::{self, Table};
use super::heuristic::split;
use super::{Problem, Stop, TourError, TourSettings};

/// The most steps (`V · 3^n · m · 2^m`) of the exact assignment.
pub const FLEET_WORK: f64 = 5e7;

/// A fleet's tour problem: one tour problem per vehicle, on the same operators and stations
/// (node numbering as [`Problem`]'s, each vehicle's depot its own start), and the dwells.
#[derive(Clone, Debug, PartialEq)]
pub struct FleetProblem {
    /// Each vehicle's problem, costs in seconds.
    pub vehicles: Vec<Problem>,
    /// `T_han`, seconds.
    pub handover_dwell: f64,
    /// `T_rs`, seconds.
    pub refill_dwell: f64,
}

/// A solved fleet tour.
#[derive(Clone, Debug, PartialEq)]
pub struct FleetTour {
    /// Each vehicle's stops (operators and stations numbered as in the problem), each ending
    /// with [`Stop::End`]; a vehicle serving nobody flies to a station.
    pub tours: Vec<Vec<Stop>>,
    /// Each vehicle's time: legs plus dwells, seconds.
    pub times: Vec<f64>,
    /// The largest of `times`.
    pub makespan: f64,
    /// Whether the makespan is proven least.
    pub optimal: bool,
    /// A lower bound on the least makespan (equal to it when optimal).
    pub lower_bound: f64,
}

impl FleetTour {
    /// `(makespan - lower_bound) / makespan`, 0 when optimal.
    pub fn gap(&self) -> f64 {
        super::relative_gap(self.makespan, self.lower_bound)
    }

    /// Which vehicle serves each operator.
    pub fn served_by(&self, operators: usize) -> Vec<Option<usize>> {
        let mut by = vec![None; operators];
        for (v, t) in self.tours.iter().enumerate() {
            for s in t {
                if let Stop::Handover(q) = *s {
                    by[q] = Some(v);
                }
            }
        }
        by
    }
}

impl FleetProblem {
    /// Operators `n`.
    pub fn operators(&self) -> usize {
        self.vehicles.first().map_or(0, |p| p.operators)
    }

    /// Stations `m`.
    pub fn stations(&self) -> usize {
        self.vehicles.first().map_or(0, |p| p.stations)
    }

    /// Whether the vehicles end in distinct stations: there are at least as many stations as
    /// vehicles.
    pub fn distinct_ends(&self) -> bool {
        self.stations() >= self.vehicles.len()
    }

    /// Vehicle `v`'s time for `stops`: its legs plus the dwells.
    pub fn time_of(&self, v: usize, stops: &[Stop]) -> f64 {
        let dwells: f64 = stops
            .iter()
            .map(|s| match s {
                Stop::Handover(_) => self.handover_dwell,
                Stop::Refill(_) => self.refill_dwell,
                Stop::End(_) => 0.0,
            })
            .sum();
        self.vehicles[v].cost_of(stops) + dwells
    }

    /// Whether `tours` is a valid fleet tour: one per vehicle, every operator served once by
    /// one of them, each within its capacity and ending at a station, the ends distinct where
    /// [`FleetProblem::distinct_ends`].
    pub fn is_valid(&self, tours: &[Vec<Stop>]) -> bool {
        if tours.len() != self.vehicles.len() {
            return false;
        }
        let mut seen = vec![false; self.operators()];
        let mut ends = Vec::new();
        for (p, stops) in self.vehicles.iter().zip(tours) {
            let mut tools = p.tools_at_start;
            for (i, s) in stops.iter().enumerate() {
                match *s {
                    Stop::Handover(q) => {
                        if q >= seen.len() || seen[q] || tools == 0 {
                            return false;
                        }
                        seen[q] = true;
                        tools -= 1;
                    }
                    Stop::Refill(r) if r < p.stations => tools = p.capacity,
                    Stop::End(r) if r < p.stations && i + 1 == stops.len() => ends.push(r),
                    _ => return false,
                }
            }
            if !matches!(stops.last(), Some(Stop::End(_))) {
                return false;
            }
        }
        let mut distinct = ends.clone();
        distinct.sort_unstable();
        distinct.dedup();
        seen.iter().all(|s| *s) && (!self.distinct_ends() || distinct.len() == ends.len())
    }

    fn check(&self) -> Result<(), TourError> {
        let first = self.vehicles.first().ok_or(TourError::NoVehicle)?;
        for p in &self.vehicles {
            if p.operators != first.operators || p.stations != first.stations {
                return Err(TourError::Fleet);
            }
            p.check()?;
        }
        Ok(())
    }

    /// Vehicle `v`'s problem with the dwells folded into its costs: `+T_han` on every arrival
    /// at an operator, `+T_rs` on every arrival at a station.
    fn folded(&self, v: usize) -> Problem {
        let p = &self.vehicles[v];
        let k = p.nodes();
        let mut q = p.clone();
        for (i, c) in q.cost.iter_mut().enumerate() {
            let to = i % k;
            if (1..=p.operators).contains(&to) {
                *c += self.handover_dwell;
            } else if to > p.operators {
                *c += self.refill_dwell;
            }
        }
        q
    }
}

/// Solves the fleet's tour: exactly where the assignment's steps stay within [`FLEET_WORK`]
/// and the operators within `settings.max_exact_operators`, by the heuristic beyond.
/// Deterministic.
///
/// # Errors
/// A malformed problem (no vehicle, vehicles on different sites, a malformed vehicle problem).
pub fn solve_fleet(p: &FleetProblem, settings: &TourSettings) -> Result<FleetTour, TourError> {
    p.check()?;
    let folded: Vec<Problem> = (0..p.vehicles.len()).map(|v| p.folded(v)).collect();
    let n = p.operators();
    if n <= settings.max_exact_operators.min(dp::MAX_OPERATORS) && exact_work(p) <= FLEET_WORK {
        Ok(exact(p, &folded))
    } else {
        Ok(heuristic(p, &folded, settings.heuristic_rounds))
    }
}

/// The exact assignment's steps, `V · 3^n · m · 2^m` (`2^m` only with distinct ends).
pub fn exact_work(p: &FleetProblem) -> f64 {
    let (n, m) = (p.operators() as f64, p.stations() as f64);
    let ends = if p.distinct_ends() { 2f64.powf(m) } else { 1.0 };
    p.vehicles.len() as f64 * 3f64.powf(n) * m * ends
}

/// `(makespan, summed time)`, compared with a tolerance on the makespan.
type Key = (f64, f64);

fn less(a: Key, b: Key) -> bool {
    if (a.0 - b.0).abs() > 1e-9 {
        a.0 < b.0
    } else {
        a.1 < b.1 - 1e-9
    }
}

fn exact(p: &FleetProblem, folded: &[Problem]) -> FleetTour {
    let (n, m, nv) = (p.operators(), p.stations(), p.vehicles.len());
    let sets = 1usize << n;
    let full = sets - 1;
    let tables: Vec<Table> = folded.iter().map(Table::new).collect();
    // T_v(U, r), indexed [v][U * m + r].
    let t: Vec<Vec<f64>> = tables
        .iter()
        .map(|tb| {
            (0..sets * m)
                .map(|i| tb.end(i / m, i % m) - p.refill_dwell)
                .collect()
        })
        .collect();
    let distinct = p.distinct_ends();
    let ends = if distinct { 1usize << m } else { 1 };
    let at = |s: usize, e: usize| s * ends + e;
    let mut h = vec![(f64::INFINITY, f64::INFINITY); sets * ends];
    h[at(0, 0)] = (0.0, 0.0);
    // back[v][state after v]: (U, r) of vehicle v.
    let mut back: Vec<Vec<(u32, u8)>> = Vec::with_capacity(nv);
    for (v, tv) in t.iter().enumerate() {
        let last = v + 1 == nv;
        let mut next = vec![(f64::INFINITY, f64::INFINITY); sets * ends];
        let mut from = vec![(0u32, 0u8); sets * ends];
        for s in 0..sets {
            let comp = full ^ s;
            for e in 0..ends {
                let here = h[at(s, e)];
                if !here.0.is_finite() {
                    continue;
                }
                // Every subset U of the operators left (the last vehicle takes them all).
                let mut u = comp;
                loop {
                    for r in 0..m {
                        if distinct && e & (1 << r) != 0 {
                            continue;
                        }
                        let c = tv[u * m + r];
                        if !c.is_finite() {
                            continue;
                        }
                        let key = (here.0.max(c), here.1 + c);
                        let e2 = if distinct { e | (1 << r) } else { 0 };
                        let i = at(s | u, e2);
                        if less(key, next[i]) {
                            next[i] = key;
                            from[i] = (u as u32, r as u8);
                        }
                    }
                    if last || u == 0 {
                        break;
                    }
                    u = (u - 1) & comp;
                }
            }
        }
        h = next;
        back.push(from);
    }
    let e_best = (0..ends)
        .fold(None, |best: Option<usize>, e| match best {
            Some(b) if !less(h[at(full, e)], h[at(full, b)]) => Some(b),
            _ => Some(e),
        })
        .unwrap_or(0);
    let makespan = h[at(full, e_best)].0;
    let mut tours = vec![Vec::new(); nv];
    let (mut s, mut e) = (full, e_best);
    for v in (0..nv).rev() {
        let (u, r) = back[v][at(s, e)];
        tours[v] = tables[v].walk(u as usize, r as usize);
        s &= !(u as usize);
        if distinct {
            e &= !(1 << r);
        }
    }
    let times: Vec<f64> = (0..nv).map(|v| p.time_of(v, &tours[v])).collect();
    FleetTour {
        tours,
        times,
        makespan,
        optimal: true,
        lower_bound: makespan,
    }
}

/// Vehicle `v`'s time for `order`, at each end station, and the stops.
fn ends_of(p: &FleetProblem, folded: &Problem, order: &[usize]) -> Vec<(f64, Vec<Stop>)> {
    (0..p.stations())
        .map(|r| {
            let (c, stops) = split(folded, order, Some(r));
            (c - p.refill_dwell, stops)
        })
        .collect()
}

/// The best end stations for vehicles whose times at each end are `ends[v][r]`: the least
/// `(makespan, sum)`, distinct when asked. Exhaustive up to 20,000 choices, else greedy
/// (the slowest vehicle first, each taking its best free station).
fn assign_ends(ends: &[Vec<f64>], distinct: bool) -> (Key, Vec<usize>) {
    let nv = ends.len();
    let m = ends.first().map_or(0, Vec::len);
    let best_of = |row: &[f64], taken: &[bool]| {
        (0..m)
            .filter(|&r| !taken[r])
            .min_by(|&a, &b| row[a].total_cmp(&row[b]))
    };
    if !distinct {
        let pick: Vec<usize> = ends
            .iter()
            .map(|row| best_of(row, &vec![false; m]).unwrap_or(0))
            .collect();
        let key = pick.iter().zip(ends).fold((0.0f64, 0.0), |k, (&r, row)| {
            (k.0.max(row[r]), k.1 + row[r])
        });
        return (key, pick);
    }
    if (m as f64).powi(nv as i32) <= 20_000.0 {
        fn go(
            ends: &[Vec<f64>],
            v: usize,
            taken: &mut Vec<bool>,
            key: Key,
            pick: &mut Vec<usize>,
            best: &mut (Key, Vec<usize>),
        ) {
            if v == ends.len() {
                if less(key, best.0) {
                    *best = (key, pick.clone());
                }
                return;
            }
            for r in 0..taken.len() {
                if taken[r] || !ends[v][r].is_finite() {
                    continue;
                }
                taken[r] = true;
                pick.push(r);
                let k = (key.0.max(ends[v][r]), key.1 + ends[v][r]);
                go(ends, v + 1, taken, k, pick, best);
                pick.pop();
                taken[r] = false;
            }
        }
        let mut best = ((f64::INFINITY, f64::INFINITY), vec![0; nv]);
        go(
            ends,
            0,
            &mut vec![false; m],
            (0.0, 0.0),
            &mut Vec::new(),
            &mut best,
        );
        return best;
    }
    let mut order: Vec<usize> = (0..nv).collect();
    let quickest = |v: usize| ends[v].iter().copied().fold(f64::INFINITY, f64::min);
    order.sort_by(|&a, &b| quickest(b).total_cmp(&quickest(a)));
    let mut taken = vec![false; m];
    let mut pick = vec![0; nv];
    let mut key = (0.0f64, 0.0);
    for v in order {
        let r = best_of(&ends[v], &taken).unwrap_or(0);
        taken[r] = true;
        pick[v] = r;
        key = (key.0.max(ends[v][r]), key.1 + ends[v][r]);
    }
    (key, pick)
}

/// Orders per vehicle, with each vehicle's times at every end cached.
struct Orders<'a> {
    p: &'a FleetProblem,
    folded: &'a [Problem],
    orders: Vec<Vec<usize>>,
    ends: Vec<Vec<f64>>,
}

impl Orders<'_> {
    fn times_at_ends(&self, v: usize, order: &[usize]) -> Vec<f64> {
        ends_of(self.p, &self.folded[v], order)
            .into_iter()
            .map(|(c, _)| c)
            .collect()
    }

    fn key(&self) -> Key {
        assign_ends(&self.ends, self.p.distinct_ends()).0
    }

    /// The fleet's key with vehicles `a` and `b` flying `oa` and `ob` instead.
    fn key_with(
        &self,
        a: usize,
        oa: &[usize],
        b: usize,
        ob: &[usize],
    ) -> (Key, Vec<f64>, Vec<f64>) {
        let mut ends = self.ends.clone();
        let (ea, eb) = (self.times_at_ends(a, oa), self.times_at_ends(b, ob));
        ends[a] = ea.clone();
        ends[b] = eb.clone();
        (assign_ends(&ends, self.p.distinct_ends()).0, ea, eb)
    }

    fn set(
        &mut self,
        a: usize,
        oa: Vec<usize>,
        ea: Vec<f64>,
        b: usize,
        ob: Vec<usize>,
        eb: Vec<f64>,
    ) {
        self.orders[a] = oa;
        self.ends[a] = ea;
        self.orders[b] = ob;
        self.ends[b] = eb;
    }

    /// One pass of first-improvement moves: every operator to every position of every
    /// vehicle, every swap of two operators, every reversal within a vehicle. Whether one
    /// improved.
    fn improve(&mut self) -> bool {
        let nv = self.orders.len();
        let mut improved = false;
        let mut best = self.key();
        for a in 0..nv {
            let mut i = 0;
            while i < self.orders[a].len() {
                let mut moved = false;
                for b in 0..nv {
                    let len = self.orders[b].len() + usize::from(a != b);
                    for j in 0..len {
                        let mut oa = self.orders[a].clone();
                        let q = oa.remove(i);
                        let (key, ea, eb, oa, ob) = if a == b {
                            if j == i {
                                continue;
                            }
                            oa.insert(j.min(oa.len()), q);
                            let ea = self.times_at_ends(a, &oa);
                            let mut ends = self.ends.clone();
                            ends[a] = ea.clone();
                            let key = assign_ends(&ends, self.p.distinct_ends()).0;
                            (key, ea.clone(), ea, oa.clone(), oa)
                        } else {
                            let mut ob = self.orders[b].clone();
                            ob.insert(j, q);
                            let (key, ea, eb) = self.key_with(a, &oa, b, &ob);
                            (key, ea, eb, oa, ob)
                        };
                        if less(key, best) {
                            best = key;
                            self.set(a, oa, ea, b, ob, eb);
                            moved = true;
                            improved = true;
                            break;
                        }
                    }
                    if moved {
                        break;
                    }
                }
                if !moved {
                    i += 1;
                }
            }
        }
        for a in 0..nv {
            for b in a + 1..nv {
                for i in 0..self.orders[a].len() {
                    for j in 0..self.orders[b].len() {
                        let (mut oa, mut ob) = (self.orders[a].clone(), self.orders[b].clone());
                        std::mem::swap(&mut oa[i], &mut ob[j]);
                        let (key, ea, eb) = self.key_with(a, &oa, b, &ob);
                        if less(key, best) {
                            best = key;
                            self.set(a, oa, ea, b, ob, eb);
                            improved = true;
                        }
                    }
                }
            }
        }
        for a in 0..nv {
            let len = self.orders[a].len();
            for i in 0..len {
                for j in i + 2..=len {
                    let mut oa = self.orders[a].clone();
                    oa[i..j].reverse();
                    let ea = self.times_at_ends(a, &oa);
                    let mut ends = self.ends.clone();
                    ends[a] = ea.clone();
                    let key = assign_ends(&ends, self.p.distinct_ends()).0;
                    if less(key, best) {
                        best = key;
                        self.orders[a] = oa;
                        self.ends[a] = ea;
                        improved = true;
                    }
                }
            }
        }
        improved
    }
}

fn heuristic(p: &FleetProblem, folded: &[Problem], rounds: usize) -> FleetTour {
    let (n, nv) = (p.operators(), p.vehicles.len());
    let mut o = Orders {
        p,
        folded,
        orders: vec![Vec::new(); nv],
        ends: Vec::new(),
    };
    o.ends = (0..nv).map(|v| o.times_at_ends(v, &[])).collect();
    // Greedy insertion: the operator, vehicle and position that raise the fleet's
    // (makespan, sum) least, until every operator is served.
    let mut left: Vec<usize> = (0..n).collect();
    while !left.is_empty() {
        let mut best: Option<(Key, usize, usize, usize, Vec<f64>)> = None;
        for (li, &q) in left.iter().enumerate() {
            for v in 0..nv {
                for j in 0..=o.orders[v].len() {
                    let mut ov = o.orders[v].clone();
                    ov.insert(j, q);
                    let ev = o.times_at_ends(v, &ov);
                    let mut ends = o.ends.clone();
                    ends[v] = ev.clone();
                    let key = assign_ends(&ends, p.distinct_ends()).0;
                    if best.as_ref().is_none_or(|b| less(key, b.0)) {
                        best = Some((key, li, v, j, ev));
                    }
                }
            }
        }
        let (_, li, v, j, ev) = best.expect("an operator and a vehicle are left");
        let q = left.remove(li);
        o.orders[v].insert(j, q);
        o.ends[v] = ev;
    }
    for _ in 0..rounds {
        if !o.improve() {
            break;
        }
    }
    let (key, pick) = assign_ends(&o.ends, p.distinct_ends());
    let tours: Vec<Vec<Stop>> = (0..nv)
        .map(|v| split(&folded[v], &o.orders[v], Some(pick[v])).1)
        .collect();
    let times: Vec<f64> = (0..nv).map(|v| p.time_of(v, &tours[v])).collect();
    let makespan = times.iter().copied().fold(0.0, f64::max);
    debug_assert!((makespan - key.0).abs() < 1e-6);
    FleetTour {
        tours,
        times,
        makespan,
        optimal: false,
        lower_bound: lower_bound(p, folded).min(makespan),
    }
}

/// The heuristic's lower bound (module docs).
fn lower_bound(p: &FleetProblem, folded: &[Problem]) -> f64 {
    let (n, nv) = (p.operators(), p.vehicles.len());
    let alone = (0..n)
        .map(|q| {
            (0..nv)
                .flat_map(|v| ends_of(p, &folded[v], &[q]).into_iter().map(|(c, _)| c))
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max);
    alone.max(load(p) / nv as f64)
}

/// A lower bound on the vehicles' summed time: every operator's arrival and dwell, every
/// vehicle's last move to a station, and the refills the tools on board leave unavoidable,
///
/// ```text
/// sum_q (T_han + min_{v, i} c_v(i, q)) + sum_v min_{x, r} c_v(x, r)
///   + R (T_rs + min_{v, x, r} c_v(x, r)),   R = ceil((n - sum_v t_v) / max_v C_v)^+
/// ```
///
/// (`x` the start or an operator, `t_v` the tools vehicle `v` starts with; a refill is an
/// arrival at a station, the move on from it an operator's arrival).
fn load(p: &FleetProblem) -> f64 {
    let n = p.operators();
    let min = |it: &mut dyn Iterator<Item = f64>| it.fold(f64::INFINITY, f64::min);
    let arrivals: f64 = (0..n)
        .map(|q| {
            min(&mut p.vehicles.iter().flat_map(|pv| {
                let to = pv.operator_node(q);
                (0..pv.nodes())
                    .filter(move |&i| i != to)
                    .map(move |i| pv.c(i, to))
            })) + p.handover_dwell
        })
        .sum();
    let ends: f64 = p
        .vehicles
        .iter()
        .map(|pv| {
            min(&mut (0..=n)
                .flat_map(|x| (0..pv.stations).map(move |r| pv.c(x, pv.station_node(r)))))
        })
        .sum();
    let tools: usize = p.vehicles.iter().map(|pv| pv.tools_at_start).sum();
    let most = p
        .vehicles
        .iter()
        .map(|pv| pv.capacity)
        .max()
        .unwrap_or(1)
        .max(1);
    let refills = n.saturating_sub(tools).div_ceil(most);
    let to_station = if n == 0 {
        0.0
    } else {
        min(&mut p.vehicles.iter().flat_map(|pv| {
            (0..=n).flat_map(move |q| (0..pv.stations).map(move |r| pv.c(q, pv.station_node(r))))
        }))
    };
    arrivals + ends + refills as f64 * (p.refill_dwell + to_station)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Random points in a 10 m square: a depot per vehicle, operators, stations.
    fn random_fleet(nv: usize, n: usize, m: usize, cap: usize, seed: u64) -> FleetProblem {
        let mut s = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let mut rnd = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 10.0
        };
        let shared: Vec<(f64, f64)> = (0..n + m).map(|_| (rnd(), rnd())).collect();
        let vehicles = (0..nv)
            .map(|_| {
                let mut pts = vec![(rnd(), rnd())];
                pts.extend_from_slice(&shared);
                let k = pts.len();
                let speed = 0.5 + rnd() / 10.0;
                let cost = (0..k * k)
                    .map(|i| {
                        let (a, b) = (pts[i / k], pts[i % k]);
                        ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt() / speed
                    })
                    .collect();
                Problem {
                    operators: n,
                    stations: m,
                    capacity: cap,
                    tools_at_start: cap,
                    cost,
                }
            })
            .collect();
        FleetProblem {
            vehicles,
            handover_dwell: 3.0,
            refill_dwell: 2.0,
        }
    }

    /// The least makespan by brute force: every assignment of operators to vehicles, each
    /// vehicle's best tour of its set at each end by the single-vehicle DP, every choice of
    /// ends.
    fn brute_force(p: &FleetProblem) -> f64 {
        let (n, nv, m) = (p.operators(), p.vehicles.len(), p.stations());
        let mut best = f64::INFINITY;
        for code in 0..nv.pow(n as u32) {
            let mut sets = vec![Vec::new(); nv];
            let mut c = code;
            for q in 0..n {
                sets[c % nv].push(q);
                c /= nv;
            }
            // Each vehicle's best time per end, over every order of its set.
            let ends: Vec<Vec<f64>> = (0..nv)
                .map(|v| {
                    (0..m)
                        .map(|r| {
                            let mut set = sets[v].clone();
                            let mut t = f64::INFINITY;
                            permute(&mut set, 0, &mut |order| {
                                let (cost, stops) = split(&p.folded(v), order, Some(r));
                                assert!(matches!(stops.last(), Some(Stop::End(e)) if *e == r));
                                t = t.min(cost - p.refill_dwell);
                            });
                            t
                        })
                        .collect()
                })
                .collect();
            best = best.min(assign_ends(&ends, p.distinct_ends()).0 .0);
        }
        best
    }

    fn permute(v: &mut Vec<usize>, i: usize, f: &mut dyn FnMut(&[usize])) {
        if i == v.len() {
            f(v);
            return;
        }
        for j in i..v.len() {
            v.swap(i, j);
            permute(v, i + 1, f);
            v.swap(i, j);
        }
    }

    #[test]
    fn the_exact_fleet_tour_is_the_brute_force_optimum() {
        for seed in 0..24u64 {
            let nv = 2 + seed as usize % 2;
            let n = 2 + seed as usize % 4;
            let m = 1 + seed as usize % 3;
            let cap = 1 + seed as usize % 2;
            let p = random_fleet(nv, n, m, cap, seed);
            let t = solve_fleet(&p, &TourSettings::default()).unwrap();
            assert!(t.optimal && p.is_valid(&t.tours), "seed {seed}: {t:?}");
            for (v, stops) in t.tours.iter().enumerate() {
                assert!((p.time_of(v, stops) - t.times[v]).abs() < 1e-9);
            }
            let want = brute_force(&p);
            let folded: Vec<Problem> = (0..nv).map(|v| p.folded(v)).collect();
            let lb = lower_bound(&p, &folded);
            assert!(
                lb <= want + 1e-9,
                "seed {seed}: bound {lb} above the optimum {want}"
            );
            assert!(
                (t.makespan - want).abs() < 1e-9,
                "seed {seed}: {} vs brute force {want}",
                t.makespan
            );
        }
    }

    #[test]
    fn the_heuristic_is_valid_and_between_its_bound_and_the_optimum() {
        let exact_only = TourSettings::default();
        let heuristic_only = TourSettings {
            max_exact_operators: 0,
            ..TourSettings::default()
        };
        for seed in 0..32u64 {
            let cap = 1 + seed as usize % 3;
            let p = random_fleet(
                2 + seed as usize % 2,
                4 + seed as usize % 4,
                2,
                cap,
                100 + seed,
            );
            let e = solve_fleet(&p, &exact_only).unwrap();
            let h = solve_fleet(&p, &heuristic_only).unwrap();
            assert!(!h.optimal && p.is_valid(&h.tours), "seed {seed}: {h:?}");
            assert!(h.makespan >= e.makespan - 1e-9, "seed {seed}");
            assert!(h.lower_bound <= e.makespan + 1e-9, "seed {seed}");
            assert!(h.gap() >= 0.0 && h.gap() < 1.0);
        }
    }

    #[test]
    fn a_fleet_of_one_is_the_single_tour() {
        for seed in 0..8u64 {
            let p = random_fleet(1, 3 + seed as usize % 5, 2, 2, 7 + seed);
            let fleet = solve_fleet(&p, &TourSettings::default()).unwrap();
            let single = super::super::solve(&p.vehicles[0], &TourSettings::default()).unwrap();
            // Folding the dwells in only lets the fleet's tour weigh refills by their time.
            assert!(fleet.makespan <= p.time_of(0, &single.stops) + 1e-9);
            assert!(p.is_valid(&fleet.tours));
        }
    }
}
