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

use super::guess::{initial, GuessError, GuessSettings, Slack};
use super::problem::{Goal, Margin, Qp};
use super::tasks_of;
use crate::mission::{Box3, Enu, Mission};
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
struct Candidate {
    traj: Trajectory,
    score: Score,
    energy: f64,
    optimized: bool,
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

/// Whether `a` beats `b`; merits within 1e-6 (a micrometre of robustness) tie, and the
/// tie goes to less energy.
fn better(s: &TrajSettings, a: &Candidate, b: &Candidate) -> bool {
    let (ma, mb) = (merit(s, a), merit(s, b));
    if ma.0 != mb.0 {
        return ma.0;
    }
    if (ma.1 - mb.1).abs() > 1e-6 {
        return ma.1 > mb.1;
    }
    a.energy < b.energy
}

fn candidate(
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

/// The fixed branches of the exact robustness on an iterate.
struct Branches {
    schedule: Vec<Scheduled>,
    /// Per handover of the schedule: `(sample, approach box)`.
    approach: Vec<Option<(usize, usize)>>,
}

fn branches(m: &Mission, traj: &Trajectory, seq: &[Task]) -> Branches {
    // The DP on the iterate, restricted to the tour's sequence: the schedule of the formula
    // of that sequence. The mission DP maximizes over sequences; the tour's is the one the
    // iterate was built for.
    let score = spec::score(m, &traj.p).ok();
    let schedule = match score {
        Some(sc) if sc.schedule.iter().map(|t| t.task).eq(seq.iter().copied()) => sc.schedule,
        _ => schedule_along(m, traj, seq),
    };
    let approach = schedule
        .iter()
        .map(|t| match t.task {
            Task::Handover(q) if !m.operators[q].approach.is_empty() => {
                let lo = t.start.saturating_sub(m.timing.n_app);
                let mut best = (f64::NEG_INFINITY, 0, 0);
                for k in lo..=t.start {
                    for (d, a) in m.operators[q].approach.iter().enumerate() {
                        let r = a.region.robustness(traj.p[k]);
                        if r > best.0 {
                            best = (r, k, d);
                        }
                    }
                }
                Some((best.1, best.2))
            }
            _ => None,
        })
        .collect();
    Branches { schedule, approach }
}

/// Start samples for a fixed sequence, greedily: each task at the first start after the
/// previous one's dwell that maximizes its own value.
fn schedule_along(m: &Mission, traj: &Trajectory, seq: &[Task]) -> Vec<Scheduled> {
    let n = m.timing.n;
    let mut at = 0;
    let mut out = Vec::new();
    for (i, t) in seq.iter().enumerate() {
        let rest: usize = seq[i + 1..].iter().map(|t| t.dwell(m)).sum();
        let dwell = t.dwell(m);
        let last = n.saturating_sub(rest + dwell).max(at);
        let boxed = task_box(m, *t);
        let value = |s: usize| {
            (s..=(s + dwell).min(n))
                .map(|k| boxed.robustness(traj.p[k]))
                .fold(f64::INFINITY, f64::min)
        };
        let (mut best, mut start) = (f64::NEG_INFINITY, at);
        for s in at..=last.min(n) {
            let v = value(s);
            if v > best {
                best = v;
                start = s;
            }
        }
        if let Task::End(_) = t {
            start = n;
        }
        out.push(Scheduled {
            task: *t,
            start,
            value: best,
        });
        at = start + dwell;
    }
    out
}

fn task_box(m: &Mission, t: Task) -> Box3 {
    match t {
        Task::Handover(q) => m.operators[q].handover,
        Task::Refill(s) | Task::End(s) => m.stations[s].region,
    }
}

/// Every margin row of the fixed branches on `traj`; also returns the face choices (to see
/// when they stop changing).
fn margins(m: &Mission, traj: &Trajectory, br: &Branches) -> (Vec<Margin>, Vec<u8>) {
    let n = m.timing.n;
    let mut rows = Vec::new();
    let push = |k: usize, b: &Box3, rows: &mut Vec<Margin>| {
        for (c, d) in b.faces() {
            rows.push(Margin { k, c, d });
        }
    };
    for k in 0..=n {
        push(k, &m.workspace, &mut rows);
    }
    let keep_out: Vec<Box3> = m.keep_out().into_iter().map(|(_, b)| b).collect();
    let mut faces = Vec::with_capacity((n + 1) * keep_out.len());
    for (k, p) in traj.p.iter().enumerate() {
        for b in &keep_out {
            let f = b.faces();
            let (i, _) = f
                .iter()
                .enumerate()
                .map(|(i, (c, d))| (i, -(c.x * p.x + c.y * p.y + c.z * p.z + d)))
                .fold((0, f64::NEG_INFINITY), |a, x| if x.1 > a.1 { x } else { a });
            faces.push(i as u8);
            rows.push(Margin {
                k,
                c: f[i].0 * -1.0,
                d: -f[i].1,
            });
        }
    }
    for (t, app) in br.schedule.iter().zip(&br.approach) {
        let b = task_box(m, t.task);
        let until = match t.task {
            Task::End(_) => n,
            _ => (t.start + t.task.dwell(m)).min(n),
        };
        let from = if let Task::End(_) = t.task {
            n
        } else {
            t.start
        };
        for k in from..=until {
            push(k, &b, &mut rows);
        }
        if let (Some((k, d)), Task::Handover(q)) = (app, t.task) {
            push(*k, &m.operators[q].approach[*d].region, &mut rows);
        }
    }
    (rows, faces)
}

fn qp_for(m: &Mission, goal: Goal, rows: Vec<Margin>, trust: Option<(Vec<Enu>, f64)>) -> Qp {
    Qp {
        dt: m.timing.sample_time,
        steps: m.timing.n,
        p0: m.vehicle.start,
        v0: m.vehicle.start_velocity,
        vmax: m.vehicle.max_velocity,
        amax: m.vehicle.max_acceleration,
        margins: rows,
        goal,
        trust,
    }
}

fn integrate(m: &Mission, accel: &[Enu]) -> Trajectory {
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

/// Exact SCP from `start`; returns the candidates and the QP count.
fn exact_scp(
    m: &Mission,
    s: &TrajSettings,
    seq: &[Task],
    start: &Trajectory,
) -> (Vec<Candidate>, usize) {
    let goal = match s.min_rho {
        // A hair above R, so that the solver's tolerance cannot leave rho just below it.
        Some(r) => Goal::MinEnergy {
            margin: r + MIN_RHO_HEADROOM,
        },
        None => Goal::MaxMargin {
            energy_weight: s.energy_weight,
        },
    };
    let mut out = Vec::new();
    let mut iterate = start.clone();
    let br = branches(m, start, seq);
    let mut last_faces: Option<Vec<u8>> = None;
    let mut solves = 0;
    for _ in 0..s.max_iterations {
        let (rows, faces) = margins(m, &iterate, &br);
        if last_faces.as_ref() == Some(&faces) {
            break;
        }
        last_faces = Some(faces);
        // Rows far from binding at the iterate are left out; any the solution then violates
        // are added back and the QP solved again (constraint generation).
        let value = |mg: &Margin, p: &[Enu]| {
            let x = p[mg.k];
            mg.c.x * x.x + mg.c.y * x.y + mg.c.z * x.z + mg.d
        };
        let mut active: Vec<bool> = rows
            .iter()
            .map(|mg| value(mg, &iterate.p) < PRUNE_DISTANCE)
            .collect();
        let mut next = None;
        for _ in 0..4 {
            solves += 1;
            let kept: Vec<Margin> = rows
                .iter()
                .zip(&active)
                .filter(|(_, a)| **a)
                .map(|(r, _)| *r)
                .collect();
            let Ok(sol) = qp_for(m, goal.clone(), kept, None).solve() else {
                break;
            };
            let traj = integrate(m, &sol.accel);
            let floor = sol.margin - 1e-6;
            let mut added = false;
            for (mg, a) in rows.iter().zip(active.iter_mut()) {
                if !*a && value(mg, &traj.p) < floor {
                    *a = true;
                    added = true;
                }
            }
            next = Some(traj);
            if !added {
                break;
            }
        }
        let Some(traj) = next else { break };
        iterate = traj;
        match candidate(m, iterate.clone(), true) {
            Ok(c) => out.push(c),
            Err(_) => break,
        }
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
        let trial = qp_for(m, goal, Vec::new(), Some((current.traj.p.clone(), radius)))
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
    let note = initial(m, &tour, &GuessSettings::default())
        .err()
        .map(|e| e.to_string());
    let effort = |slack| GuessSettings {
        slack,
        best_effort: true,
    };
    let guess = initial(m, &tour, &effort(Slack::Dwells))?;
    let moves = initial(m, &tour, &effort(Slack::Moves))?;
    let t2 = Instant::now();
    let seq = tasks_of(&tour.tour.stops);
    let plan = optimize(m, s, &seq, vec![guess, moves], tour)?;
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
    let c = candidate(m, initial(m, &tour, &GuessSettings::default())?, false)?;
    let t2 = Instant::now();
    let times = StageTimes {
        tour: t1 - t0,
        guess: t2 - t1,
        optimize: std::time::Duration::ZERO,
    };
    Ok(unoptimized(m, c, tour, "initial guess", times))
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
    let note = initial(&rest, &tour, &GuessSettings::default())
        .err()
        .map(|e| e.to_string());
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
    let plan = optimize(&rest, &quick, &seq, starts, tour)?;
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

/// Optimizes from every starting trajectory; the first one is the "guess" reported.
fn optimize(
    m: &Mission,
    s: &TrajSettings,
    seq: &[Task],
    starts: Vec<Trajectory>,
    tour: SiteTour,
) -> Result<Plan, PlanError> {
    let mut cands: Vec<Candidate> = Vec::new();
    for t in &starts {
        cands.push(candidate(m, t.clone(), false)?);
    }
    let guess = (cands[0].score.rho, cands[0].energy);
    // The optimizer starts from the last trajectory (slack in the moves, or the warm start);
    // the others stay as fallbacks.
    let from = starts.last().expect("at least one start").clone();
    let (more, solves) = match s.robustness {
        Robustness::Exact => exact_scp(m, s, seq, &from),
        _ => smooth_scp(m, s, seq, candidate(m, from, false)?),
    };
    cands.extend(more);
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
    let best = best.ok_or_else(|| PlanError::Settings {
        field: "trajectory",
        why: "no candidate satisfies the vehicle model".into(),
    })?;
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
