//! Timing as a decision variable: the start samples of the tour's tasks, searched around the
//! exact SCP.
//!
//! With the sequence fixed, the exact robustness is a max over start samples of a min of
//! affine terms. The schedule is written as leg lengths `L_1..L_{K+1}` (the samples flown
//! before each task; the last leg ends at `N`), with the dwells `n_i` kept whole:
//!
//! ```text
//! s_i = sum_{j <= i} L_j + sum_{j < i} n_j,        sum_j L_j + sum_i n_i = N
//! ```
//!
//! 1. **A guess that fits.** Each leg's time is estimated as the per-axis rest-to-rest time
//!    of its path, axes apart (`max_j t_j(sum |Δ_j|)`, the vehicle passing the approach
//!    point without stopping), and the legs share `N - sum n_i` in proportion to it — a
//!    uniform time scaling, which squeezes or stretches every leg alike.
//! 2. **The value of a schedule.** The branches at that schedule (approach sample and box,
//!    keep-out faces) are read from an iterate flown on the same schedule: the legs' paths
//!    at first, then the best solution so far with its legs re-timed. The QP of those
//!    branches (with constraint generation) gives a trajectory, scored exactly.
//! 3. **Pattern search.** Move `δ` samples from one leg to another, or an approach's lead
//!    (how long before the handover the approach box is passed) by `δ`; keep the best move
//!    that improves the exact merit, repeat it while it pays, and halve `δ` when none does,
//!    within a budget of QP solves, from two starts (the approaches at their default leads,
//!    and all passed as late as possible). The search runs on a grid up to 4 times coarser
//!    (the dwells permitting): a schedule there is one on the mission's grid too.
//!
//! The winner goes back to the SCP on the mission's grid, its schedule and leads fixed and its
//! faces re-read. Every candidate is scored exactly and the
//! optimizer keeps the best of all, so the search can never return a worse plan.

use super::branches::{branches_at, default_leads, margins};
use super::scp::{better, candidate, goal_of, scp_at, solve_rows, Candidate};
use super::TrajSettings;
use crate::coord::Enu;
use crate::mission::{rest_to_rest_time, Mission};
use crate::spec::{Scheduled, Task};
use crate::tour::SiteTour;
use std::time::Instant;

/// What the schedule search may spend: QP solves, and a wall-clock deadline when the vehicle
/// flies on meanwhile (a replan in flight). The search is anytime: when either runs out it
/// returns the best schedule found so far, and a move begun after the deadline is not solved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Budget {
    /// The most QP solves.
    pub(super) solves: usize,
    /// No new QP after this instant.
    pub(super) by: Option<Instant>,
}

impl Budget {
    /// `solves` solves, no deadline.
    pub(super) fn solves(solves: usize) -> Self {
        Budget { solves, by: None }
    }

    /// Whether a search that has used `used` solves must stop.
    fn spent(&self, used: usize) -> bool {
        used >= self.solves || self.late()
    }

    /// Whether the deadline has passed.
    pub(super) fn late(&self) -> bool {
        self.by.is_some_and(|by| Instant::now() >= by)
    }

    /// The same deadline, with `solves` solves.
    fn with_solves(&self, solves: usize) -> Self {
        Budget {
            solves,
            by: self.by,
        }
    }
}

/// A schedule: the leg lengths, and per task the lead of its approach (the approach sample
/// at least this many samples before the start; 0 for tasks without one).
#[derive(Clone, Debug, PartialEq)]
struct Timing {
    legs: Vec<usize>,
    leads: Vec<usize>,
}

/// The candidates the schedule search found (the fine SCP of the best schedule), with the QP
/// solves it used.
pub(super) fn search(
    m: &Mission,
    s: &TrajSettings,
    seq: &[Task],
    tour: &SiteTour,
    budget: Budget,
    warm: Option<&Candidate>,
) -> (Vec<Candidate>, usize) {
    let n = m.timing.n;
    let dwells: Vec<usize> = seq.iter().map(|t| t.dwell(m)).collect();
    let free = n.saturating_sub(dwells.iter().sum());
    if budget.spent(0) || seq.len() != tour.legs.len() || free < seq.len() {
        return (Vec::new(), 0);
    }
    let paths: Vec<Vec<Enu>> = tour.legs.iter().map(|l| l.points.clone()).collect();
    let est = estimates(m, &paths);
    let mut solves = 0;
    // The search runs on a coarser grid when the dwells allow it: its QPs are `c` times
    // smaller, and a schedule found there is one on the mission's own grid too.
    let c = [4usize, 3, 2]
        .into_iter()
        .find(|c| dwells.iter().all(|d| d % c == 0) && n / c >= 8 * seq.len())
        .unwrap_or(1);
    let mc = coarse(m, c);
    let cdwells: Vec<usize> = dwells.iter().map(|d| d / c).collect();
    let cfree = mc.timing.n.saturating_sub(cdwells.iter().sum());
    let found = if cfree >= seq.len() {
        // From the guess's shares, or from the schedule of the best plan so far (a replan's
        // warm start) when that is better.
        let mut starts = vec![first_timing(&mc, seq, &paths, &est, &cdwells)];
        starts.extend(bound_timings(&mc, seq, tour, &paths, &cdwells));
        starts.extend(warm.and_then(|w| warm_timing(&mc, seq, &cdwells, w, c)));
        let delta = (cfree / 8).max(1);
        pattern_search(&mc, s, seq, &cdwells, starts, delta, budget, &mut solves)
    } else {
        None
    };
    // Back on the mission's grid: the coarse legs and leads times `c`, what is left spread
    // over the legs, the branches read on the coarse answer (interpolated).
    let (at, first) = match found {
        Some((t, found)) => {
            let cp = found.traj.p;
            let mut legs: Vec<usize> = t.legs.iter().map(|x| x * c).collect();
            let used: usize = legs.iter().sum();
            spread(&mut legs, free.saturating_sub(used));
            let p: Vec<Enu> = (0..=n)
                .map(|k| sample_at(&cp, k as f64 / c as f64))
                .collect();
            let leads = t.leads.iter().map(|l| l * c).collect();
            (Timing { legs, leads }, p)
        }
        None => first_timing(m, seq, &paths, &est, &dwells),
    };
    // A last search on the mission's own grid, in steps below the coarse one.
    let (at, first) = if c > 1 && !budget.late() {
        let fine = budget.with_solves(solves + FINE_BUDGET.min(budget.solves / 4));
        match pattern_search(
            m,
            s,
            seq,
            &dwells,
            vec![(at.clone(), first.clone())],
            c / 2,
            fine,
            &mut solves,
        ) {
            Some((t, b)) => (t, b.traj.p),
            None => (at, first),
        }
    } else {
        (at, first)
    };
    let br = branches_at(m, &first, schedule(m, seq, &at.legs, &dwells), &at.leads);
    let (cands, used) = scp_at(m, s, &br, &first, s.max_iterations.min(3));
    (cands, solves + used)
}

/// The pattern search over schedules on mission `m` from the best of `starts` (each with the
/// iterate its branches are read on), with steps from `delta`: move `δ` samples from one leg to another, or an approach's lead by
/// `δ`; keep the best move that improves the exact merit and repeat it while it pays; halve
/// `δ` when none does; until `budget` is spent. Returns the best schedule and its candidate.
#[allow(clippy::too_many_arguments)]
fn pattern_search(
    m: &Mission,
    s: &TrajSettings,
    seq: &[Task],
    dwells: &[usize],
    starts: Vec<(Timing, Vec<Enu>)>,
    delta: usize,
    budget: Budget,
    solves: &mut usize,
) -> Option<(Timing, Candidate)> {
    let mut first: Option<(Timing, Candidate)> = None;
    for (t, p) in starts {
        if let Some(c) = value(m, s, seq, &t, dwells, &p, solves) {
            if first.as_ref().is_none_or(|(_, b)| better(s, &c, b)) {
                first = Some((t, c));
            }
        }
    }
    let (mut at, mut best) = first?;
    let mut delta = delta.max(1);
    let n_app = m.timing.n_app.max(1);
    let try_move = |from: &Timing, to: &Timing, best: &Candidate, solves: &mut usize| {
        let p = retimed(&best.traj.p, &from.legs, &to.legs, dwells);
        value(m, s, seq, to, dwells, &p, solves)
    };
    while !budget.spent(*solves) {
        let mut moves: Vec<Timing> = Vec::new();
        for from in 0..at.legs.len() {
            for to in 0..at.legs.len() {
                if from != to && at.legs[from] > delta {
                    let mut t = at.clone();
                    t.legs[from] -= delta;
                    t.legs[to] += delta;
                    moves.push(t);
                }
            }
        }
        for (i, lead) in at.leads.iter().enumerate() {
            if *lead == 0 {
                continue;
            }
            for l in [lead.saturating_sub(delta).max(1), (lead + delta).min(n_app)] {
                if l != *lead {
                    let mut t = at.clone();
                    t.leads[i] = l;
                    moves.push(t);
                }
            }
        }
        // Every move is its own QP: they are solved side by side, then compared in order, so
        // the winner does not depend on the threads.
        // Past the deadline a move is left unsolved (it cannot win).
        moves.truncate(budget.solves.saturating_sub(*solves));
        let tried = in_parallel(&moves, s.threads, |t| {
            let mut used = 0;
            if budget.late() {
                return (None, 0);
            }
            (try_move(&at, t, &best, &mut used), used)
        });
        let mut found: Option<(Timing, Candidate)> = None;
        for (t, (c, used)) in moves.into_iter().zip(tried) {
            *solves += used;
            if let Some(c) = c {
                let bar = found.as_ref().map_or(&best, |f| &f.1);
                if better(s, &c, bar) {
                    found = Some((t, c));
                }
            }
        }
        match found {
            Some((t, c)) => {
                // The same move again while it pays (one QP each).
                let step = |a: &[usize], b: &[usize]| -> Vec<isize> {
                    a.iter()
                        .zip(b)
                        .map(|(x, y)| *x as isize - *y as isize)
                        .collect()
                };
                let (dl, dd) = (step(&t.legs, &at.legs), step(&t.leads, &at.leads));
                at = t;
                best = c;
                while !budget.spent(*solves) {
                    let add = |a: &[usize], d: &[isize]| -> Option<Vec<usize>> {
                        a.iter()
                            .zip(d)
                            .map(|(x, d)| usize::try_from(*x as isize + d).ok())
                            .collect()
                    };
                    let (Some(legs), Some(leads)) = (add(&at.legs, &dl), add(&at.leads, &dd))
                    else {
                        break;
                    };
                    let t = Timing { legs, leads };
                    let ok = t.legs.iter().all(|l| *l >= 1)
                        && t.leads
                            .iter()
                            .zip(&at.leads)
                            .all(|(l, o)| *o == 0 || (1..=n_app).contains(l));
                    if !ok {
                        break;
                    }
                    match try_move(&at, &t, &best, solves) {
                        Some(c) if better(s, &c, &best) => {
                            at = t;
                            best = c;
                        }
                        _ => break,
                    }
                }
            }
            None if delta > 1 => delta /= 2,
            None => break,
        }
    }
    Some((at, best))
}

/// `f` of every job, on up to `threads` threads (0: one per core), the results in the jobs'
/// order.
pub(super) fn in_parallel<T: Sync, R: Send>(
    jobs: &[T],
    threads: usize,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = if threads == 0 { cores } else { threads }.clamp(1, jobs.len().max(1));
    if threads == 1 {
        return jobs.iter().map(&f).collect();
    }
    let f = &f;
    let mut out: Vec<Option<R>> = std::iter::repeat_with(|| None).take(jobs.len()).collect();
    std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads)
            .map(|w| {
                scope.spawn(move || {
                    jobs.iter()
                        .enumerate()
                        .skip(w)
                        .step_by(threads)
                        .map(|(i, j)| (i, f(j)))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        for w in workers {
            // A panic in a worker is the planner's own, as it would be on one thread.
            let done = w.join().unwrap_or_else(|e| std::panic::resume_unwind(e));
            for (i, r) in done {
                out[i] = Some(r);
            }
        }
    });
    out.into_iter().map(|r| r.expect("every job ran")).collect()
}

/// The QP solves of the last search, on the mission's own grid (each costs about `c` times
/// a coarse one).
const FINE_BUDGET: usize = 16;

/// The first schedule on mission `m`: the free samples shared in proportion to the legs'
/// estimated times, the approaches at their default leads; with the legs' paths flown on it.
fn first_timing(
    m: &Mission,
    seq: &[Task],
    paths: &[Vec<Enu>],
    est: &[f64],
    dwells: &[usize],
) -> (Timing, Vec<Enu>) {
    let free = m.timing.n.saturating_sub(dwells.iter().sum());
    timing_of(m, seq, paths, fit(est, free), dwells)
}

/// The schedule of leg lengths `legs` on mission `m`, the approaches at their default leads,
/// with the legs' paths flown on it.
fn timing_of(
    m: &Mission,
    seq: &[Task],
    paths: &[Vec<Enu>],
    legs: Vec<usize>,
    dwells: &[usize],
) -> (Timing, Vec<Enu>) {
    let leads = default_leads(m, &schedule(m, seq, &legs, dwells));
    let p = flown(m, paths, &legs, dwells);
    (Timing { legs, leads }, p)
}

/// Schedules seeded from the legs' lower bounds ([`crate::tour::leg_bounds`]) on mission `m`:
/// every leg at least its bound (in whole samples), the free samples left over shared in
/// proportion to the bounds, or all given to the last leg (the rest flown at the bounds, the
/// wait at the end); with the legs' paths flown on each. None when the bounds do not fit.
fn bound_timings(
    m: &Mission,
    seq: &[Task],
    tour: &SiteTour,
    paths: &[Vec<Enu>],
    dwells: &[usize],
) -> Vec<(Timing, Vec<Enu>)> {
    let bounds = crate::tour::leg_bounds(m, &tour.tour.stops);
    if bounds.len() != seq.len() {
        return Vec::new();
    }
    let free = m.timing.n.saturating_sub(dwells.iter().sum());
    let least: Vec<usize> = bounds
        .iter()
        .map(|b| ((b / m.timing.sample_time - 1e-9).ceil() as usize).max(1))
        .collect();
    let Some(spare) = free.checked_sub(least.iter().sum()) else {
        return Vec::new();
    };
    let mut shared = least.clone();
    spread(&mut shared, spare);
    let mut last = least;
    if let Some(l) = last.last_mut() {
        *l += spare;
    }
    [shared, last]
        .into_iter()
        .map(|legs| timing_of(m, seq, paths, legs, dwells))
        .collect()
}

/// The schedule of candidate `w` (a plan of mission `m` on its own grid, its tasks `seq`) on
/// the grid `c` times coarser of `mc`, with its trajectory there: each start rounded to the
/// coarse grid, the approaches at their default leads. `None` when its tasks are not `seq` or
/// a leg would vanish.
fn warm_timing(
    mc: &Mission,
    seq: &[Task],
    cdwells: &[usize],
    w: &Candidate,
    c: usize,
) -> Option<(Timing, Vec<Enu>)> {
    let sched = &w.score.schedule;
    if sched.len() != seq.len() || sched.iter().zip(seq).any(|(x, t)| x.task != *t) {
        return None;
    }
    let n = mc.timing.n;
    let mut legs = Vec::with_capacity(seq.len());
    let mut free_from = 0usize;
    for (i, x) in sched.iter().enumerate() {
        let start = if i + 1 == sched.len() {
            n
        } else {
            (x.start as f64 / c as f64).round() as usize
        };
        legs.push(start.checked_sub(free_from).filter(|l| *l >= 1)?);
        free_from = start + cdwells[i];
    }
    if free_from > n {
        return None;
    }
    let leads = default_leads(mc, &schedule(mc, seq, &legs, cdwells));
    let p = (0..=n)
        .map(|k| w.traj.p[(k * c).min(w.traj.p.len() - 1)])
        .collect();
    Some((Timing { legs, leads }, p))
}

/// Mission `m` on a grid `c` times coarser: every sample count divided by `c` (the horizon
/// rounded down), the sample time multiplied by it.
fn coarse(m: &Mission, c: usize) -> Mission {
    let mut mc = m.clone();
    let t = &mut mc.timing;
    t.sample_time *= c as f64;
    t.n /= c;
    t.horizon = t.n as f64 * t.sample_time;
    t.n_han /= c;
    t.n_rs /= c;
    t.n_app /= c;
    t.handover_time = t.n_han as f64 * t.sample_time;
    t.refill_time = t.n_rs as f64 * t.sample_time;
    t.approach_window = t.n_app as f64 * t.sample_time;
    for o in &mut mc.traffic {
        *o = o.every(c);
    }
    mc
}

/// The schedule of leg lengths `legs`: every task's start (the end task at `N`).
fn schedule(m: &Mission, seq: &[Task], legs: &[usize], dwells: &[usize]) -> Vec<Scheduled> {
    seq.iter()
        .zip(starts(legs, dwells))
        .map(|(t, st)| Scheduled {
            task: *t,
            start: if let Task::End(_) = t { m.timing.n } else { st },
            value: 0.0,
        })
        .collect()
}

/// The time of each leg, axes apart: `max_j t_j(sum_pieces |Δ_j|)`, seconds.
fn estimates(m: &Mission, paths: &[Vec<Enu>]) -> Vec<f64> {
    let (vmax, amax) = (m.vehicle.max_velocity, m.vehicle.max_acceleration);
    paths
        .iter()
        .map(|pts| {
            let mut var = [0.0f64; 3];
            for w in pts.windows(2) {
                let d = (w[1] - w[0]).to_array();
                for j in 0..3 {
                    var[j] += d[j].abs();
                }
            }
            (0..3)
                .map(|j| rest_to_rest_time(var[j], vmax[j], amax[j]))
                .fold(0.0, f64::max)
        })
        .collect()
}

/// `free` samples shared in proportion to the estimates, every leg at least one sample.
fn fit(est: &[f64], free: usize) -> Vec<usize> {
    let total: f64 = est.iter().map(|e| e.max(1e-3)).sum();
    let spare = free - est.len();
    let mut legs: Vec<usize> = est
        .iter()
        .map(|e| 1 + (spare as f64 * e.max(1e-3) / total).floor() as usize)
        .collect();
    let used: usize = legs.iter().sum();
    if let Some(last) = legs.last_mut() {
        *last += free - used;
    }
    legs
}

/// `extra` samples added to the legs in proportion to their lengths (largest remainders
/// first, the earlier leg on a tie).
fn spread(legs: &mut [usize], extra: usize) {
    let total: usize = legs.iter().sum();
    if legs.is_empty() || extra == 0 {
        return;
    }
    if total == 0 {
        legs[legs.len() - 1] += extra;
        return;
    }
    let share: Vec<f64> = legs
        .iter()
        .map(|l| extra as f64 * *l as f64 / total as f64)
        .collect();
    let mut given = 0;
    for (l, s) in legs.iter_mut().zip(&share) {
        *l += s.floor() as usize;
        given += s.floor() as usize;
    }
    let mut order: Vec<usize> = (0..legs.len()).collect();
    order.sort_by(|a, b| {
        (share[*b] - share[*b].floor()).total_cmp(&(share[*a] - share[*a].floor()))
    });
    for i in order.into_iter().cycle().take(extra - given) {
        legs[i] += 1;
    }
}

/// The start samples of a schedule of leg lengths (the end task at `N`).
fn starts(legs: &[usize], dwells: &[usize]) -> Vec<usize> {
    let mut at = 0;
    legs.iter()
        .zip(dwells)
        .map(|(l, d)| {
            at += l;
            let s = at;
            at += d;
            s
        })
        .collect()
}

/// The legs' paths flown on a schedule: each leg from its first point to its last in `L_i`
/// samples (smoothstep in arc length), then the dwell at its last point. Only a source of
/// branches, not a trajectory of the vehicle model.
fn flown(m: &Mission, paths: &[Vec<Enu>], legs: &[usize], dwells: &[usize]) -> Vec<Enu> {
    let mut p = Vec::with_capacity(m.timing.n + 1);
    p.push(
        paths
            .first()
            .and_then(|l| l.first())
            .copied()
            .unwrap_or(m.vehicle.start),
    );
    for ((pts, &l), &d) in paths.iter().zip(legs).zip(dwells) {
        let lengths: Vec<f64> = pts.windows(2).map(|w| (w[1] - w[0]).norm()).collect();
        let total: f64 = lengths.iter().sum();
        for k in 1..=l {
            let u = k as f64 / l as f64;
            let mut along = total * u * u * (3.0 - 2.0 * u);
            let mut x = *pts.last().unwrap_or(&m.vehicle.start);
            for (w, len) in pts.windows(2).zip(&lengths) {
                if along <= *len && *len > 0.0 {
                    x = w[0] + (w[1] - w[0]) * (along / len);
                    break;
                }
                along -= len;
            }
            p.push(x);
        }
        let end = *p.last().expect("at least the start");
        p.extend(std::iter::repeat_n(end, d));
    }
    p.resize(m.timing.n + 1, *p.last().expect("at least the start"));
    p
}

/// A trajectory flown on schedule `from` moved onto schedule `to`: each leg and dwell
/// stretched linearly in time (positions interpolated between samples).
fn retimed(p: &[Enu], from: &[usize], to: &[usize], dwells: &[usize]) -> Vec<Enu> {
    // Piece boundaries (leg, dwell, leg, ...) on both schedules.
    let bounds = |legs: &[usize]| {
        let mut b = vec![0usize];
        for (l, d) in legs.iter().zip(dwells) {
            let last = *b.last().expect("non-empty");
            b.push(last + l);
            b.push(last + l + d);
        }
        b
    };
    let (bf, bt) = (bounds(from), bounds(to));
    let at = |t: f64| sample_at(p, t);
    (0..p.len())
        .map(|k| {
            let piece = bt.windows(2).position(|w| k >= w[0] && k <= w[1]);
            match piece {
                Some(i) if bt[i + 1] > bt[i] => {
                    let u = (k - bt[i]) as f64 / (bt[i + 1] - bt[i]) as f64;
                    at(bf[i] as f64 + u * (bf[i + 1] - bf[i]) as f64)
                }
                Some(i) => at(bf[i] as f64),
                None => p[k.min(p.len() - 1)],
            }
        })
        .collect()
}

/// The positions `p` at fractional sample `t` (linear between samples, held past the end).
fn sample_at(p: &[Enu], t: f64) -> Enu {
    let i = (t.max(0.0).floor() as usize).min(p.len() - 1);
    let j = (i + 1).min(p.len() - 1);
    p[i] + (p[j] - p[i]) * (t - i as f64).clamp(0.0, 1.0)
}

/// The QP of the branches of schedule `t` read on the iterate `p` (rows far from binding
/// there left out until the solution comes near them), scored exactly.
fn value(
    m: &Mission,
    s: &TrajSettings,
    seq: &[Task],
    t: &Timing,
    dwells: &[usize],
    p: &[Enu],
    solves: &mut usize,
) -> Option<Candidate> {
    let br = branches_at(m, p, schedule(m, seq, &t.legs, dwells), &t.leads);
    let rows = margins(m, p, &br).rows;
    let (traj, _) = solve_rows(m, &goal_of(s), &rows, &[], p, solves)?;
    candidate(m, traj, true).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_schedule_shares_the_free_time_and_keeps_the_dwells() {
        let legs = fit(&[2.0, 1.0, 1.0], 40);
        assert_eq!(legs.iter().sum::<usize>(), 40);
        assert!(legs[0] > legs[1], "{legs:?}");
        let s = starts(&legs, &[10, 5, 0]);
        assert_eq!(s[0], legs[0]);
        assert_eq!(s[1], legs[0] + 10 + legs[1]);
        assert_eq!(s[2], 40 + 15, "the last leg ends at N");
    }

    #[test]
    fn retiming_onto_the_same_schedule_changes_nothing() {
        let p: Vec<Enu> = (0..=20).map(|k| Enu::new(k as f64, 0.0, 0.0)).collect();
        let legs = [5, 7, 3];
        let d = [2, 3, 0];
        assert_eq!(retimed(&p, &legs, &legs, &d), p);
        // A longer first leg reaches the first dwell later.
        let q = retimed(&p, &legs, &[7, 5, 3], &d);
        assert_eq!(q[7], p[5]);
        assert_eq!(q[20], p[20]);
    }

    fn mockup() -> Mission {
        crate::mission::parse(include_str!("../../missions/mockup.toml"), "mockup.toml").unwrap()
    }

    #[test]
    fn a_search_past_its_deadline_solves_nothing() {
        let m = mockup();
        let tour = crate::tour::plan(&m, crate::tour::Cost::Time, &Default::default()).unwrap();
        let seq = crate::traj::tasks_of(&tour.tour.stops);
        let late = Budget {
            solves: 60,
            by: Some(Instant::now()),
        };
        let (cands, used) = search(&m, &TrajSettings::default(), &seq, &tour, late, None);
        assert!(cands.is_empty() && used == 0);
        // Without a deadline the same search solves QPs and returns candidates.
        let (cands, used) = search(
            &m,
            &TrajSettings::default(),
            &seq,
            &tour,
            Budget::solves(4),
            None,
        );
        assert!(!cands.is_empty() && used >= 4, "{used}");
    }

    #[test]
    fn the_bound_seeds_give_every_leg_its_bound_and_fill_the_horizon() {
        let m = mockup();
        let tour = crate::tour::plan(&m, crate::tour::Cost::Time, &Default::default()).unwrap();
        let seq = crate::traj::tasks_of(&tour.tour.stops);
        let paths: Vec<Vec<Enu>> = tour.legs.iter().map(|l| l.points.clone()).collect();
        let dwells: Vec<usize> = seq.iter().map(|t| t.dwell(&m)).collect();
        let bounds = crate::tour::leg_bounds(&m, &tour.tour.stops);
        let seeds = bound_timings(&m, &seq, &tour, &paths, &dwells);
        assert_eq!(seeds.len(), 2);
        for (t, p) in &seeds {
            assert_eq!(
                t.legs.iter().sum::<usize>() + dwells.iter().sum::<usize>(),
                m.timing.n
            );
            for (l, b) in t.legs.iter().zip(&bounds) {
                assert!(*l as f64 * m.timing.sample_time >= b - 1e-9, "{l} {b}");
            }
            assert_eq!(p.len(), m.timing.n + 1);
        }
        // The second waits at the end: only its last leg is longer than the bound needs.
        let (shared, last) = (&seeds[0].0.legs, &seeds[1].0.legs);
        let k = last.len() - 1;
        assert!(last[k] > shared[k] && last[..k].iter().zip(&shared[..k]).all(|(a, b)| a <= b));
        // A horizon below the legs' bounds has no such seeds.
        let mut tight = m.clone();
        tight.timing.n = dwells.iter().sum::<usize>() + 4;
        assert!(bound_timings(&tight, &seq, &tour, &paths, &dwells).is_empty());
    }

    #[test]
    fn a_plans_schedule_is_a_warm_start_on_the_coarse_grid() {
        let m = mockup();
        let plan = crate::traj::plan(&m, &TrajSettings::default()).unwrap();
        let seq: Vec<Task> = plan.score.schedule.iter().map(|x| x.task).collect();
        let w = candidate(&m, plan.trajectory.clone(), true).unwrap();
        let mc = coarse(&m, 4);
        let cdwells: Vec<usize> = seq.iter().map(|t| t.dwell(&m) / 4).collect();
        let (t, p) = warm_timing(&mc, &seq, &cdwells, &w, 4).unwrap();
        // The same starts, a quarter as many samples (rounded), the end at the coarse N.
        let at = starts(&t.legs, &cdwells);
        for (x, s) in plan.score.schedule.iter().zip(&at).take(seq.len() - 1) {
            assert!(
                (x.start as f64 / 4.0 - *s as f64).abs() <= 0.5,
                "{} {s}",
                x.start
            );
        }
        assert_eq!(
            t.legs.iter().sum::<usize>() + cdwells.iter().sum::<usize>(),
            mc.timing.n
        );
        assert_eq!(p.len(), mc.timing.n + 1);
        assert_eq!(p[1], plan.trajectory.p[4]);
        // Another sequence is no warm start.
        let mut other = seq.clone();
        other.swap(0, 2);
        assert!(warm_timing(&mc, &other, &cdwells, &w, 4).is_none());
    }
}
