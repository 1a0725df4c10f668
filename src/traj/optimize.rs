//! The trajectory optimizer: sequential convex programming on the exact mission robustness.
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

use super::branches::{branches, branches_at, default_leads, margins, Branches, Rows};
use super::guess::{initial, GuessError, GuessSettings, Slack};
use super::problem::{Goal, Margin, Qp};
use super::tasks_of;
use super::timing;
use crate::coord::Enu;
use crate::mission::{Box3, Mission};
use crate::spec::{self, Scheduled, Score, SmoothMission, Task, Trajectory};
use crate::stl::Smooth;
use crate::tour::{self, Cost, SiteError, SiteTour, TourSettings};
use std::time::{Duration, Instant};

/// Which robustness the optimizer climbs. The reported score is always the exact one.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Robustness {
    /// The exact max-min, branches fixed per iteration (default; see `docs/planner.md`).
    #[default]
    Exact,
    /// The seed's arithmetic-geometric mean robustness, linearized.
    Agm,
    /// Log-sum-exp with temperature `k`, linearized.
    Lse {
        /// Temperature.
        k: f64,
    },
}

/// The optimizer's settings.
#[derive(Clone, Debug, PartialEq)]
pub struct TrajSettings {
    /// `W` in `rho - W E`. Default 0 (most robust; energy only breaks ties).
    pub energy_weight: f64,
    /// Least energy subject to `rho >= R`, instead of `rho - W E`. Default none.
    pub min_rho: Option<f64>,
    /// Which robustness to climb. Default exact.
    pub robustness: Robustness,
    /// The most QP solves. Default 6 (exact), 30 (smooth).
    pub max_iterations: usize,
    /// The tour's cost model. Default time.
    pub cost: Cost,
    /// Initial trust-region half-width for the smooth methods, metres. Default 0.3.
    pub trust_radius: f64,
    /// The most branch updates of a replan, which starts from the previous plan's branches
    /// and must be quick. Default 1.
    pub replan_iterations: usize,
    /// The clearance a best-effort plan keeps, metres: when the tasks cannot all be met, safety
    /// stays at least `min(safety_margin, the best safety achievable)` while the tasks come as
    /// close as they can. Default 0.1.
    pub safety_margin: f64,
    /// The most QP solves of the schedule search (`docs/planner.md`, "Timing"); 0 keeps the
    /// guess's schedule. Default 120 for a plan (and 16 more on the mission's own grid); a replan uses `replan_retime`.
    pub retime_budget: usize,
    /// The schedule search's budget in a replan, which must be quick (the search costs about
    /// a second on a tight mock-up). Default 0: a replan keeps the schedule it inherits from
    /// the previous plan and the guess.
    pub replan_retime: usize,
    /// The threads the schedule search solves its candidate moves on; 0 means one per core.
    /// The plan does not depend on it. Default 0.
    pub threads: usize,
}

impl Default for TrajSettings {
    fn default() -> Self {
        TrajSettings {
            energy_weight: 0.0,
            min_rho: None,
            robustness: Robustness::Exact,
            max_iterations: 6,
            cost: Cost::Time,
            trust_radius: 0.3,
            replan_iterations: 1,
            safety_margin: 0.1,
            retime_budget: 120,
            replan_retime: 0,
            threads: 0,
        }
    }
}

impl TrajSettings {
    /// Checks the settings, naming the field at fault.
    ///
    /// # Errors
    /// A negative or non-finite weight, a non-finite `min_rho`, a bad temperature.
    pub fn validate(&self) -> Result<(), PlanError> {
        let bad = |field: &'static str, why: String| Err(PlanError::Settings { field, why });
        if !(self.energy_weight.is_finite() && self.energy_weight >= 0.0) {
            return bad(
                "energy_weight",
                format!("must be a finite number >= 0, not {}", self.energy_weight),
            );
        }
        if let Some(r) = self.min_rho {
            if !r.is_finite() {
                return bad(
                    "min_rho",
                    format!("must be a finite number of metres, not {r}"),
                );
            }
            if self.robustness != Robustness::Exact {
                return bad(
                    "min_rho",
                    "least energy subject to rho >= R needs the exact robustness".to_string(),
                );
            }
        }
        if let Robustness::Lse { k } = self.robustness {
            if !(k.is_finite() && k > 0.0) {
                return bad(
                    "robustness",
                    format!("the LSE temperature must be positive, not {k}"),
                );
            }
        }
        if self.max_iterations == 0 {
            return bad("max_iterations", "must be at least 1".to_string());
        }
        if !(self.safety_margin.is_finite() && (0.0..=10.0).contains(&self.safety_margin)) {
            return bad(
                "safety_margin",
                format!("must be between 0 and 10 m, not {}", self.safety_margin),
            );
        }
        Ok(())
    }
}

/// Why there is no plan.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// Bad settings.
    #[error("{field}: {why}")]
    Settings {
        /// The field.
        field: &'static str,
        /// What is wrong.
        why: String,
    },
    /// No tour (unreachable task points).
    #[error(transparent)]
    Site(#[from] SiteError),
    /// The tour does not fit the horizon.
    #[error(transparent)]
    Guess(#[from] GuessError),
    /// The mission cannot be scored.
    #[error(transparent)]
    Score(#[from] spec::ScoreError),
}

impl PlanError {
    /// The message for a user who set the settings on the command line: a bad setting is
    /// named as its flag (`energy_weight` is `--energy-weight`; the LSE temperature of
    /// `robustness` is `--lse-k`), any other error as it is.
    pub fn as_flags(&self) -> String {
        match self {
            PlanError::Settings { field, why } => {
                let flag = match *field {
                    "robustness" => "lse-k".to_string(),
                    f => f.replace('_', "-"),
                };
                format!("--{flag}: {why}")
            }
            other => other.to_string(),
        }
    }
}

/// Time spent in each stage.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StageTimes {
    /// Tour (costs, paths, DP).
    pub tour: Duration,
    /// Initial trajectory.
    pub guess: Duration,
    /// Optimization (QPs and exact scoring).
    pub optimize: Duration,
}

impl StageTimes {
    /// The sum.
    pub fn total(&self) -> Duration {
        self.tour + self.guess + self.optimize
    }
}

/// A planned trajectory with its exact score.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The trajectory (from the plan's first sample to `T_N`).
    pub trajectory: Trajectory,
    /// Its exact score.
    pub score: Score,
    /// Its energy `E`.
    pub energy: f64,
    /// The tour it follows.
    pub tour: SiteTour,
    /// The initial guess's exact robustness and energy.
    pub guess: (f64, f64),
    /// QP solves.
    pub iterations: usize,
    /// Which candidate won: `"optimizer"` or `"initial guess"`.
    pub source: &'static str,
    /// Stage times.
    pub times: StageTimes,
    /// Vehicle-model violations (empty for every plan the optimizer returns).
    pub violations: Vec<String>,
    /// What limits the plan when it is not satisfied: the weakest task or the safety margin.
    pub weakest: Option<String>,
    /// Why the tour could not be flown as planned (it does not fit the horizon), when so.
    pub note: Option<String>,
}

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
const FALLBACK_ITERATIONS: usize = 2;

/// The rounds of [`serve_the_rest`] a best-effort plan gets.
const SERVE_ROUNDS: usize = 3;

/// Whether best-effort candidate `a` serves the workers better than `b` at no cost to what
/// [`better`] weighs first: safety up to the margin and the tasks' shortfall both at least
/// `b`'s (to 1e-5, the QPs' tolerance), and the tasks' values, sorted from the worst up,
/// higher by more than that at the first that differs.
fn serves_more(s: &TrajSettings, a: &Candidate, b: &Candidate) -> bool {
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
fn serve_the_rest(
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
fn exact_scp(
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
fn smooth_scp(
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

/// What a plan of `tour` should say beside its numbers: the boxes the tour cannot reach, and
/// why its guess could not fly it as planned (it does not fit the horizon); `None` when
/// nothing is amiss.
fn note_of(m: &Mission, tour: &SiteTour) -> Option<String> {
    let fits = initial(m, tour, &GuessSettings::default())
        .err()
        .map(|e| e.to_string());
    let all: Vec<String> = tour.unreachable.iter().cloned().chain(fits).collect();
    (!all.is_empty()).then(|| all.join("; "))
}

/// Plans mission `m`: the tour, the initial trajectory, then the optimizer.
///
/// # Errors
/// Bad settings, an unreachable site, a tour that does not fit the horizon.
pub fn plan(m: &Mission, s: &TrajSettings) -> Result<Plan, PlanError> {
    s.validate()?;
    let t0 = Instant::now();
    let tour = tour::plan(m, s.cost, &TourSettings::default())?;
    let t1 = Instant::now();
    // A tour that does not fit still gets a plan, the best the optimizer finds, with the
    // reason beside it.
    let note = note_of(m, &tour);
    let effort = |slack| GuessSettings {
        slack,
        best_effort: true,
    };
    let guess = initial(m, &tour, &effort(Slack::Dwells))?;
    let moves = initial(m, &tour, &effort(Slack::Moves))?;
    let t2 = Instant::now();
    let seq = tasks_of(&tour.tour.stops);
    let plan = optimize(m, s, &seq, vec![guess, moves], tour, s.retime_budget)?;
    let t3 = Instant::now();
    Ok(Plan {
        times: StageTimes {
            tour: t1 - t0,
            guess: t2 - t1,
            optimize: t3 - t2,
        },
        note,
        ..plan
    })
}

/// A plan made before (read from a plan file), scored again on mission `m`: the trajectory
/// as given, its exact score and schedule, and the mission's tour for replans.
///
/// # Errors
/// The tour or the score fails (as [`plan`]).
pub fn plan_from_trajectory(m: &Mission, traj: Trajectory) -> Result<Plan, PlanError> {
    let t0 = Instant::now();
    let tour = tour::plan(m, Cost::Time, &TourSettings::default())?;
    let times = StageTimes {
        tour: t0.elapsed(),
        ..StageTimes::default()
    };
    Ok(unoptimized(
        m,
        candidate(m, traj, false)?,
        tour,
        "plan file",
        times,
    ))
}

/// The tour and the initial trajectory alone, as a plan (`plan --guess-only`).
///
/// # Errors
/// As [`plan`].
pub fn plan_guess(m: &Mission, s: &TrajSettings) -> Result<Plan, PlanError> {
    s.validate()?;
    let t0 = Instant::now();
    let tour = tour::plan(m, s.cost, &TourSettings::default())?;
    let t1 = Instant::now();
    // A tour that does not fit still gets its guess, squeezed (as the optimizer's start is),
    // with the reason beside it.
    let note = note_of(m, &tour);
    let squeezed = GuessSettings {
        best_effort: true,
        ..GuessSettings::default()
    };
    let c = candidate(m, initial(m, &tour, &squeezed)?, false)?;
    let t2 = Instant::now();
    let times = StageTimes {
        tour: t1 - t0,
        guess: t2 - t1,
        optimize: std::time::Duration::ZERO,
    };
    Ok(Plan {
        note,
        ..unoptimized(m, c, tour, "initial guess", times)
    })
}

/// A candidate as a plan with no optimizer run: it is its own guess.
fn unoptimized(
    m: &Mission,
    c: Candidate,
    tour: SiteTour,
    source: &'static str,
    times: StageTimes,
) -> Plan {
    Plan {
        weakest: weakest(m, &c.score),
        violations: c.traj.violations(m),
        energy: c.energy,
        guess: (c.score.rho, c.energy),
        trajectory: c.traj,
        score: c.score,
        tour,
        iterations: 0,
        source,
        times,
        note: None,
    }
}

/// Where a replan starts: the sample, the vehicle's state, what is done.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplanFrom {
    /// Mission sample `k0` at which the new plan starts.
    pub sample: usize,
    /// Position, mission frame.
    pub position: Enu,
    /// Velocity.
    pub velocity: Enu,
    /// `served[q]` for every operator of the mission.
    pub served: Vec<bool>,
    /// Tools on board.
    pub tools: usize,
}

impl ReplanFrom {
    /// The state of `plan` (a plan of `m` from its first sample) at mission sample `k0`, with
    /// what its schedule has done by then: the operators served and the tools left.
    pub fn along(m: &Mission, plan: &Plan, k0: usize) -> Option<Self> {
        let offset = m.timing.n + 1 - plan.trajectory.len();
        let k = k0
            .checked_sub(offset)
            .filter(|k| *k < plan.trajectory.len())?;
        let done = |t: &Scheduled| offset + t.start + t.task.dwell(m) <= k0;
        let served: Vec<bool> = (0..m.operators.len())
            .map(|q| {
                plan.score
                    .schedule
                    .iter()
                    .any(|t| t.task == Task::Handover(q) && done(t))
            })
            .collect();
        // Tools: what was on board, less the handovers since the last refill done.
        let mut tools = m.vehicle.tools_at_start;
        for t in plan.score.schedule.iter().filter(|t| done(t)) {
            match t.task {
                Task::Handover(_) => tools = tools.saturating_sub(1),
                Task::Refill(_) => tools = m.vehicle.capacity,
                Task::End(_) => {}
            }
        }
        Some(ReplanFrom {
            sample: k0,
            position: plan.trajectory.p[k],
            velocity: plan.trajectory.v[k],
            served,
            tools,
        })
    }
}

/// Replans the rest of mission `m` from a state in flight, warm-started from `previous` (a
/// plan of the same mission whose trajectory covers sample `from.sample`). The remaining
/// tour may be re-ordered; the new trajectory starts exactly at the given state and covers
/// samples `from.sample..=N` (its score is that of the remaining mission).
///
/// # Errors
/// As [`plan`].
pub fn replan(
    m: &Mission,
    from: &ReplanFrom,
    previous: Option<&Plan>,
    s: &TrajSettings,
) -> Result<Plan, PlanError> {
    s.validate()?;
    let rest = m.remaining(
        from.sample,
        from.position,
        from.velocity,
        &from.served,
        from.tools,
    );
    let t0 = Instant::now();
    let tour = tour::plan(&rest, s.cost, &TourSettings::default())?;
    let t1 = Instant::now();
    let seq = tasks_of(&tour.tour.stops);
    // Warm start: the previous plan from this sample on, shifted to start where the vehicle
    // is; the optimizer starts from the last of the starts, so it goes last.
    let mut starts = Vec::new();
    let note = note_of(&rest, &tour);
    starts.push(initial(
        &rest,
        &tour,
        &GuessSettings {
            slack: Slack::Moves,
            best_effort: true,
        },
    )?);
    if let Some(prev) = previous {
        let offset = m.timing.n + 1 - prev.trajectory.len();
        if let Some(k) = from
            .sample
            .checked_sub(offset)
            .filter(|k| *k < prev.trajectory.len())
        {
            let shift = from.position - prev.trajectory.p[k];
            let p: Vec<Enu> = prev.trajectory.p[k..].iter().map(|x| *x + shift).collect();
            let n = p.len();
            starts.push(Trajectory {
                dt: prev.trajectory.dt,
                p,
                v: prev.trajectory.v[k..].to_vec(),
                a: prev.trajectory.a[k..k + n].to_vec(),
            });
        }
    }
    let t2 = Instant::now();
    // Warm-started, one update of the branches is enough (and quick); cold, iterate.
    let quick = match previous {
        Some(_) => TrajSettings {
            max_iterations: s.replan_iterations.max(1),
            ..s.clone()
        },
        None => s.clone(),
    };
    let budget = match previous {
        Some(_) => s.replan_retime,
        None => s.retime_budget,
    };
    let plan = optimize(&rest, &quick, &seq, starts, tour, budget)?;
    let t3 = Instant::now();
    Ok(Plan {
        times: StageTimes {
            tour: t1 - t0,
            guess: t2 - t1,
            optimize: t3 - t2,
        },
        note,
        ..plan
    })
}

/// The longest mission (in samples) whose schedule is searched: the search costs about 150
/// QPs, each growing with the samples, and a long site's plan must stay a matter of seconds.
const RETIME_MAX_SAMPLES: usize = 2400;

/// The most robustness the sequence's boxes allow: every task's value is at most its box's
/// inradius (a handover's also its best approach box's).
fn task_bound(m: &Mission, seq: &[Task]) -> f64 {
    let inradius = |b: &Box3| {
        let h = b.half_extent();
        h.x.min(h.y).min(h.z)
    };
    seq.iter()
        .map(|t| match *t {
            Task::Handover(q) => {
                let o = &m.operators[q];
                let app = o
                    .approach
                    .iter()
                    .map(|a| inradius(&a.region))
                    .fold(f64::NEG_INFINITY, f64::max);
                let h = inradius(&t.region(m));
                if o.approach.is_empty() {
                    h
                } else {
                    h.min(app)
                }
            }
            _ => inradius(&t.region(m)),
        })
        .fold(f64::INFINITY, f64::min)
}

/// Optimizes from every starting trajectory; the first one is the "guess" reported. With a
/// `retime` budget of QP solves, the schedule is searched too when it limits the plan.
fn optimize(
    m: &Mission,
    s: &TrajSettings,
    seq: &[Task],
    starts: Vec<Trajectory>,
    tour: SiteTour,
    retime: usize,
) -> Result<Plan, PlanError> {
    let mut cands: Vec<Candidate> = Vec::new();
    for t in &starts {
        cands.push(candidate(m, t.clone(), false)?);
    }
    let guess = (cands[0].score.rho, cands[0].energy);
    // The optimizer starts from the last trajectory (slack in the moves, or the warm start);
    // the others stay as fallbacks.
    let from = starts.last().expect("at least one start").clone();
    let searchable =
        s.robustness == Robustness::Exact && retime > 0 && m.timing.n <= RETIME_MAX_SAMPLES;
    // A tour that does not fit the horizon leaves the guess's schedule no chance, so the
    // schedule is searched whatever the first SCP finds, and (with threads to spare) beside it;
    // that SCP is then only a fallback, and gets `FALLBACK_ITERATIONS`.
    let early = searchable && !tour.fits();
    let first = || -> Result<(Vec<Candidate>, usize), PlanError> {
        match s.robustness {
            Robustness::Exact if early => Ok(exact_scp(
                m,
                s,
                seq,
                &from,
                FALLBACK_ITERATIONS.min(s.max_iterations),
            )),
            Robustness::Exact => Ok(exact_scp(m, s, seq, &from, s.max_iterations)),
            _ => Ok(smooth_scp(m, s, seq, candidate(m, from.clone(), false)?)),
        }
    };
    let search = || timing::search(m, s, seq, &tour, retime);
    let ((more, mut solves), early) = if early && s.threads != 1 {
        std::thread::scope(|scope| {
            let beside = scope.spawn(search);
            let more = first();
            let found = beside
                .join()
                .unwrap_or_else(|e| std::panic::resume_unwind(e));
            more.map(|more| (more, Some(found)))
        })?
    } else {
        (first()?, early.then(search))
    };
    cands.extend(more);
    // When the best so far is short of what the boxes allow, the schedule is what limits it:
    // search the timing, then let the SCP polish the winner.
    let top = cands
        .iter()
        .filter(|c| c.traj.violations(m).is_empty())
        .map(|c| c.score.rho)
        .fold(f64::NEG_INFINITY, f64::max);
    let searched = match early {
        Some(found) => Some(found),
        None if searchable && top < task_bound(m, seq) - 1e-4 => Some(search()),
        None => None,
    };
    if let Some((found, used)) = searched {
        solves += used;
        // And one QP from the search's best with the schedule the DP reads on it (the
        // search's own polish already iterated the faces).
        let top = found
            .iter()
            .reduce(|a, b| if better(s, b, a) { b } else { a });
        if let Some(t) = top.map(|c| c.traj.clone()) {
            let (more, used) = exact_scp(m, s, seq, &t, 1);
            solves += used;
            cands.extend(more);
        }
        cands.extend(found);
    }
    // The best feasible candidate; every candidate is built by integrating accelerations
    // within the limits, so only the end at rest and velocity limits can fail by tolerance.
    let mut best: Option<Candidate> = None;
    for c in cands {
        if !c.traj.violations(m).is_empty() {
            continue;
        }
        if best.as_ref().is_none_or(|b| better(s, &c, b)) {
            best = Some(c);
        }
    }
    let mut best = best.ok_or_else(|| PlanError::Settings {
        field: "trajectory",
        why: "no candidate satisfies the vehicle model".into(),
    })?;
    // A plan that cannot meet every task still serves every worker as well as it can: rounds
    // of raising the tasks that do not bind, each on the schedule that serves them best on
    // the round before (`spec::score`'s report of a mission not met).
    if best.score.rho <= 0.0 && s.robustness == Robustness::Exact && s.min_rho.is_none() {
        let mut from = best.clone();
        for _ in 0..SERVE_ROUNDS {
            if from
                .score
                .schedule
                .iter()
                .map(|t| t.task)
                .ne(seq.iter().copied())
            {
                break;
            }
            let leads = default_leads(m, &from.score.schedule);
            let br = branches_at(m, &from.traj.p, from.score.schedule.clone(), &leads);
            let rows = margins(m, &from.traj.p, &br);
            let Some(c) = serve_the_rest(m, s, &rows, &from.traj.p, &mut solves)
                .pop()
                .and_then(|t| candidate(m, t, true).ok())
                .filter(|c| c.traj.violations(m).is_empty())
            else {
                break;
            };
            if !serves_more(s, &c, &from) {
                break;
            }
            from = c;
        }
        if serves_more(s, &from, &best) {
            best = from;
        }
    }
    let violations = best.traj.violations(m);
    let weakest = weakest(m, &best.score);
    Ok(Plan {
        energy: best.energy,
        source: if best.optimized {
            "optimizer"
        } else {
            "initial guess"
        },
        trajectory: best.traj,
        score: best.score,
        tour,
        guess,
        iterations: solves,
        times: StageTimes::default(),
        violations,
        weakest,
        note: None,
    })
}

/// For a plan that is not satisfied: which part fails and by how much.
fn weakest(m: &Mission, sc: &Score) -> Option<String> {
    if sc.rho > 0.0 {
        return None;
    }
    if sc.safety <= sc.tasks {
        return Some(format!(
            "safety: the trajectory comes {:.3} m {} at t = {:.2} s",
            sc.safety.abs(),
            if sc.safety < 0.0 {
                "inside a keep-out region or outside the workspace"
            } else {
                "from a keep-out region"
            },
            sc.safety_at as f64 * m.timing.sample_time
        ));
    }
    let worst = sc
        .schedule
        .iter()
        .min_by(|a, b| a.value.total_cmp(&b.value))?;
    Some(format!(
        "{} {} at t = {:.2} s: robustness {:.3} m",
        worst.task.kind(),
        worst.task.name(m),
        worst.start as f64 * m.timing.sample_time,
        worst.value
    ))
}
