//! One run of the trajectory optimizer: sequential convex programming on the exact mission
//! robustness, and the candidates it scores.
//!
//! The seed maximizes a smooth robustness minus an energy term with a general NLP solver. We
//! keep the exact max-min and make it convex by fixing its branches at the current iterate
//! (`docs/planner.md` has the derivation):
//!
//! - **which sequence and which start samples**: the tour's order, with the start of every
//!   task where the exact DP puts it on the iterate;
//! - **which sample of an approach window** and which approach box: the one with the largest
//!   robustness on the iterate;
//! - **which face of every keep-out box** at every sample: the face the iterate is farthest
//!   outside of (`-r_O(p) = max_i -f_i(p)`, so one face is an inner approximation).
//!
//! With the branches fixed every robustness term is affine in the positions, and
//! `max r - W E` (or `min E` with `r >= R`) subject to the vehicle model is a sparse QP
//! ([`super::problem`]). Its solution meets every fixed branch by at least `r`, hence has exact
//! mission robustness at least `r` — inner approximations never overstate it. The branches are
//! re-read from the new iterate and the QP solved again until the faces stop changing. Every
//! candidate is scored with the exact robustness; the best by the objective's merit is
//! returned, the initial guess included, so the optimizer never returns a worse plan than it
//! started from.
//!
//! `Robustness::Agm` and `Robustness::Lse` instead linearize the smooth robustness of the
//! tour's sequence (its analytic gradient) and solve trust-region QPs, accepting a step when
//! the exact merit improves and halving the region when it does not — the seed's objective,
//! kept for comparison.

use super::branches::{branches, margins, Branches, Rows};
use super::problem::{Goal, Margin, Qp};
use super::settings::{Robustness, TrajSettings};
use crate::coord::Enu;
use crate::mission::Mission;
use crate::spec::{self, Score, SmoothMission, Task, Trajectory};
use crate::stl::Smooth;

/// A scored candidate.
#[derive(Clone)]
pub(super) struct Candidate {
    pub(super) traj: Trajectory,
    pub(super) score: Score,
    pub(super) energy: f64,
    pub(super) optimized: bool,
}

/// Higher is better: `rho - W E`, or for `min_rho` the least energy among those meeting it
/// (then the most robust among those that do not).
fn merit(s: &TrajSettings, c: &Candidate) -> (bool, f64) {
    match s.min_rho {
        Some(r) if c.score.rho >= r - 1e-9 => (true, -c.energy),
        Some(_) => (false, c.score.rho),
        None => (true, c.score.rho - s.energy_weight * c.energy),
    }
}

/// Whether `a` beats `b`. A satisfied candidate beats an unsatisfied one. Between satisfied
/// ones the merit decides; between unsatisfied ones (best effort) safety comes first, up to
/// the safety margin (`min(S, margin)`), then the tasks (`tasks - W E`): the tasks never buy
/// their robustness with clearance. Values within 1e-6 (a micrometre of robustness) tie, and
/// the tie goes to less energy.
pub(super) fn better(s: &TrajSettings, a: &Candidate, b: &Candidate) -> bool {
    let (sa, sb) = (a.score.rho > 0.0, b.score.rho > 0.0);
    if sa != sb {
        return sa;
    }
    let (ma, mb) = if sa {
        (merit(s, a), merit(s, b))
    } else {
        let floor = |c: &Candidate| c.score.safety.min(s.safety_margin);
        if (floor(a) - floor(b)).abs() > 1e-6 {
            return floor(a) > floor(b);
        }
        let w = if s.min_rho.is_some() {
            0.0
        } else {
            s.energy_weight
        };
        let tasks = |c: &Candidate| c.score.tasks - w * c.energy;
        ((true, tasks(a)), (true, tasks(b)))
    };
    if ma.0 != mb.0 {
        return ma.0;
    }
    if (ma.1 - mb.1).abs() > 1e-6 {
        return ma.1 > mb.1;
    }
    a.energy < b.energy
}

/// The SCP iterations from the guess when the schedule search runs anyway (the tour does
/// not fit the horizon): a fallback, not the plan.
pub(super) const FALLBACK_ITERATIONS: usize = 2;

/// The rounds of [`serve_the_rest`] a best-effort plan gets.
pub(super) const SERVE_ROUNDS: usize = 3;

/// Whether best-effort candidate `a` serves the workers better than `b` at no cost to what
/// [`better`] weighs first: safety up to the margin and the tasks' shortfall both at least
/// `b`'s (to 1e-5, the QPs' tolerance), and the tasks' values, sorted from the worst up,
/// higher by more than that at the first that differs.
pub(super) fn serves_more(s: &TrajSettings, a: &Candidate, b: &Candidate) -> bool {
    let floor = |c: &Candidate| c.score.safety.min(s.safety_margin);
    if a.score.rho > 0.0 || floor(a) < floor(b) - 1e-5 || a.score.tasks < b.score.tasks - 1e-5 {
        return false;
    }
    let sorted = |c: &Candidate| {
        let mut v: Vec<f64> = c.score.schedule.iter().map(|t| t.value).collect();
        v.sort_by(f64::total_cmp);
        v
    };
    let (va, vb) = (sorted(a), sorted(b));
    va.iter()
        .zip(&vb)
        .find(|(x, y)| (*x - *y).abs() > 1e-5)
        .is_some_and(|(x, y)| x > y)
}

pub(super) fn candidate(
    m: &Mission,
    traj: Trajectory,
    optimized: bool,
) -> Result<Candidate, spec::ScoreError> {
    let score = spec::score(m, &traj.p)?;
    let energy = traj.energy();
    Ok(Candidate {
        traj,
        score,
        energy,
        optimized,
    })
}

pub(super) fn qp_for(
    m: &Mission,
    goal: Goal,
    rows: Vec<Margin>,
    floors: Vec<Margin>,
    trust: Option<(Vec<Enu>, f64)>,
) -> Qp {
    Qp {
        dt: m.timing.sample_time,
        steps: m.timing.n,
        p0: m.vehicle.start,
        v0: m.vehicle.start_velocity,
        vmax: m.vehicle.max_velocity,
        amax: m.vehicle.max_acceleration,
        margins: rows,
        floors,
        goal,
        trust,
        block: super::problem::steps_per_block(m.timing.n),
    }
}

pub(super) fn integrate(m: &Mission, accel: &[Enu]) -> Trajectory {
    Trajectory::integrate_from(
        m.vehicle.start,
        m.vehicle.start_velocity,
        m.timing.sample_time,
        accel,
    )
}

/// Margin rows whose value at the iterate is at least this far above zero are left out of the
/// QP at first, metres (they are added back when the solution comes near them).
const PRUNE_DISTANCE: f64 = 0.8;

/// What `--min-rho R` asks the QP for above `R`, metres.
const MIN_RHO_HEADROOM: f64 = 1e-5;

/// The QP's goal for the settings.
pub(super) fn goal_of(s: &TrajSettings) -> Goal {
    match s.min_rho {
        // A hair above R, so that the solver's tolerance cannot leave rho just below it.
        Some(r) => Goal::MinEnergy {
            margin: r + MIN_RHO_HEADROOM,
        },
        None => Goal::MaxMargin {
            energy_weight: s.energy_weight,
        },
    }
}

/// Solves the QP of the rows `rows` (at `r`) and `floors` (at 0) near the iterate `p`: rows
/// farther than [`PRUNE_DISTANCE`] from binding at the iterate are left out, and any the
/// solution then violates are added back and the QP solved again (constraint generation).
/// Returns the trajectory and the margin reached; counts the solves.
pub(super) fn solve_rows(
    m: &Mission,
    goal: &Goal,
    rows: &[Margin],
    floors: &[Margin],
    p: &[Enu],
    solves: &mut usize,
) -> Option<(Trajectory, f64)> {
    let mut active: Vec<bool> = rows
        .iter()
        .chain(floors)
        .map(|mg| mg.at(p) < PRUNE_DISTANCE)
        .collect();
    let mut next = None;
    for _ in 0..4 {
        *solves += 1;
        let pick = |from: &[Margin], skip: usize, active: &[bool]| -> Vec<Margin> {
            from.iter()
                .zip(&active[skip..])
                .filter(|(_, a)| **a)
                .map(|(r, _)| *r)
                .collect()
        };
        let kept = pick(rows, 0, &active);
        let held = pick(floors, rows.len(), &active);
        let sol = qp_for(m, goal.clone(), kept, held, None).solve().ok()?;
        let traj = integrate(m, &sol.accel);
        let floor = sol.margin - 1e-6;
        let mut added = false;
        for (i, (mg, a)) in rows.iter().chain(floors).zip(active.iter_mut()).enumerate() {
            let need = if i < rows.len() { floor } else { -1e-6 };
            if !*a && mg.at(&traj.p) < need {
                *a = true;
                added = true;
            }
        }
        next = Some((traj, sol.margin));
        if !added {
            break;
        }
    }
    next
}

/// One QP of fixed branches, safety first: the common margin of every row; and when that
/// leaves the tasks failing (`r <= 0`, maximizing), a second QP that holds the safety rows at
/// `min(safety_margin, the best safety achievable)` and maximizes the tasks' margin alone, so
/// that a best-effort plan never lets its clearance sink to the tasks' shortfall. Returns the
/// trajectories, best effort last.
pub(super) fn solve_branches(
    m: &Mission,
    s: &TrajSettings,
    rows: &Rows,
    p: &[Enu],
    solves: &mut usize,
) -> Vec<Trajectory> {
    let goal = goal_of(s);
    let Some((traj, r)) = solve_rows(m, &goal, &rows.rows, &[], p, solves) else {
        return Vec::new();
    };
    let mut out = vec![traj];
    if r > 0.0 || !matches!(goal, Goal::MaxMargin { .. }) || rows.safety == rows.rows.len() {
        return out;
    }
    let f = match held_safety(m, s, rows, p, solves) {
        Some(f) if f > r + 1e-6 => f,
        _ => return out,
    };
    let (safe, tasks) = rows.rows.split_at(rows.safety);
    if let Some((t, _)) = solve_rows(m, &goal, tasks, &at_least(safe, f), &out[0].p, solves) {
        out.push(t);
    }
    out
}

/// The safety a best-effort plan holds on fixed branches: `min(safety_margin, the best
/// safety achievable)`, the latter from a QP of the safety rows alone.
fn held_safety(
    m: &Mission,
    s: &TrajSettings,
    rows: &Rows,
    p: &[Enu],
    solves: &mut usize,
) -> Option<f64> {
    let (_, best) = solve_rows(m, &goal_of(s), &rows.rows[..rows.safety], &[], p, solves)?;
    Some(s.safety_margin.min(best))
}

/// Rows held at `r` or more: `c·p + d >= r` as the floor `c·p + (d - r) >= 0`.
fn at_least(rows: &[Margin], r: f64) -> Vec<Margin> {
    rows.iter()
        .map(|mg| Margin { d: mg.d - r, ..*mg })
        .collect()
}

/// Every worker served as well as the time allows, from the best-effort trajectory `from` on
/// its branches: the tasks that bind at the tasks' margin are held there (and safety at its
/// floor) while the others' margin is raised, pass after pass (a lexicographic max-min), so
/// that one task that cannot be met does not drag the rest down to its shortfall. Returns
/// the trajectories of the passes that raised something.
pub(super) fn serve_the_rest(
    m: &Mission,
    s: &TrajSettings,
    rows: &Rows,
    from: &[Enu],
    solves: &mut usize,
) -> Vec<Trajectory> {
    let goal = goal_of(s);
    let mut out = Vec::new();
    let all = &rows.rows;
    let task_value = |i: usize, p: &[Enu]| {
        all[rows.tasks[i].clone()]
            .iter()
            .map(|mg| mg.at(p))
            .fold(f64::INFINITY, f64::min)
    };
    let mut held: Option<Vec<Margin>> = None;
    let mut open: Vec<usize> = (0..rows.tasks.len()).collect();
    let mut last = from.to_vec();
    for _ in 0..rows.tasks.len() {
        let values: Vec<f64> = open.iter().map(|&i| task_value(i, &last)).collect();
        let r = values.iter().copied().fold(f64::INFINITY, f64::min);
        let binding: Vec<usize> = open
            .iter()
            .zip(&values)
            .filter(|(_, v)| **v <= r + 1e-4)
            .map(|(i, _)| *i)
            .collect();
        if binding.len() == open.len() {
            break;
        }
        // Safety at its floor, once some task can be raised at all.
        if held.is_none() {
            let f = match held_safety(m, s, rows, from, solves) {
                Some(f) => f,
                None => break,
            };
            held = Some(at_least(&all[..rows.safety], f));
        }
        let held = held.as_mut().expect("set above");
        for &i in &binding {
            held.extend(at_least(&all[rows.tasks[i].clone()], r - 1e-6));
        }
        open.retain(|i| !binding.contains(i));
        let raised: Vec<Margin> = open
            .iter()
            .flat_map(|&i| all[rows.tasks[i].clone()].iter().copied())
            .collect();
        match solve_rows(m, &goal, &raised, held, &last, solves) {
            Some((t, rn)) if rn > r + 1e-6 => {
                last.clone_from(&t.p);
                out.push(t);
            }
            _ => break,
        }
    }
    out
}

/// Exact SCP from `start`, its branches read by the DP on it, at most `iterations` QP rounds;
/// returns the candidates and the QP count.
pub(super) fn exact_scp(
    m: &Mission,
    s: &TrajSettings,
    seq: &[Task],
    start: &Trajectory,
    iterations: usize,
) -> (Vec<Candidate>, usize) {
    scp_at(m, s, &branches(m, start, seq), &start.p, iterations)
}

/// SCP with the schedule and approach branches fixed, from the positions `start` (only a
/// source of faces, not necessarily a trajectory of the vehicle model): the faces re-read from
/// every solution until they stop changing, at most `iterations` times; the candidates and
/// the QP count.
pub(super) fn scp_at(
    m: &Mission,
    s: &TrajSettings,
    br: &Branches,
    start: &[Enu],
    iterations: usize,
) -> (Vec<Candidate>, usize) {
    let mut out = Vec::new();
    let mut iterate = start.to_vec();
    let mut last_faces: Option<Vec<u8>> = None;
    let mut solves = 0;
    for _ in 0..iterations {
        let mut rows = margins(m, &iterate, br);
        if last_faces.as_ref() == Some(&rows.faces) {
            break;
        }
        last_faces = Some(std::mem::take(&mut rows.faces));
        let trajs = solve_branches(m, s, &rows, &iterate, &mut solves);
        let mut next: Option<Candidate> = None;
        for t in trajs {
            let Ok(c) = candidate(m, t, true) else {
                continue;
            };
            if next.as_ref().is_none_or(|n| better(s, &c, n)) {
                next = Some(c);
            }
        }
        let Some(c) = next else { break };
        iterate.clone_from(&c.traj.p);
        out.push(c);
    }
    (out, solves)
}

/// Smooth SCP (AGM or LSE) from `start`.
pub(super) fn smooth_scp(
    m: &Mission,
    s: &TrajSettings,
    seq: &[Task],
    start: Candidate,
) -> (Vec<Candidate>, usize) {
    let sm = match s.robustness {
        Robustness::Agm => Smooth::Agm,
        Robustness::Lse { k } => Smooth::Lse { k },
        Robustness::Exact => unreachable!("the exact method has its own loop"),
    };
    let mut model = SmoothMission::new(m, seq);
    let mut current = start;
    let mut radius = s.trust_radius;
    let mut out = Vec::new();
    let mut solves = 0;
    while solves < s.max_iterations && radius > 1e-3 {
        let g = model.eval(&current.traj.p, sm);
        let gradient: Vec<Enu> = (0..current.traj.len())
            .map(|k| Enu::new(g.gradient[0][k], g.gradient[1][k], g.gradient[2][k]))
            .collect();
        let goal = Goal::Linear {
            gradient,
            energy_weight: s.energy_weight,
        };
        solves += 1;
        let trial = qp_for(
            m,
            goal,
            Vec::new(),
            Vec::new(),
            Some((current.traj.p.clone(), radius)),
        )
        .solve()
        .ok()
        .and_then(|sol| candidate(m, integrate(m, &sol.accel), true).ok());
        match trial {
            Some(c) if better(s, &c, &current) => {
                out.push(Candidate {
                    traj: c.traj.clone(),
                    score: c.score.clone(),
                    energy: c.energy,
                    optimized: true,
                });
                current = c;
            }
            _ => radius /= 2.0,
        }
    }
    (out, solves)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mockup() -> Mission {
        let text = std::fs::read_to_string("missions/mockup.toml").unwrap();
        crate::mission::parse(&text, "mockup.toml").unwrap()
    }

    #[test]
    fn no_acceleration_holds_the_start_and_the_exact_score_is_the_candidates() {
        let m = mockup();
        let still = integrate(&m, &vec![Enu::default(); m.timing.n]);
        assert_eq!(still.len(), m.timing.n + 1);
        assert!(still.p.iter().all(|p| *p == m.vehicle.start));
        let c = candidate(&m, still.clone(), false).unwrap();
        assert_eq!(c.score.rho, spec::score(&m, &still.p).unwrap().rho);
        assert_eq!(c.energy, still.energy());
        // Standing still serves nobody: no better than itself.
        assert!(!better(&TrajSettings::default(), &c, &c.clone()));
    }
}
