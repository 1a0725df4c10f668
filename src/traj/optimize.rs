//! Planning a mission: the tour, the initial trajectories, the optimizer of [`super::scp`]
//! from each (and a search of the schedule when it limits the plan), the plan with its
//! exact score and stage times, and replanning from a flown state.

use super::branches::{branches_at, default_leads, margins};
use super::guess::{initial, GuessError, GuessSettings, Slack};
use super::scp::{
    better, candidate, exact_scp, serve_the_rest, serves_more, smooth_scp, Candidate,
    FALLBACK_ITERATIONS, SERVE_ROUNDS,
};
use super::tasks_of;
use super::timing::{self, Budget};
use crate::coord::Enu;
use crate::mission::{Box3, Mission};
use crate::spec::{self, Scheduled, Score, Task, Trajectory};
use crate::tour::{self, Cost, SiteError, SiteTour, TourSettings};
use std::time::{Duration, Instant};

pub use super::settings::{Robustness, TrajSettings};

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
    let plan = plan_tour(m, s, tour)?;
    Ok(Plan {
        times: StageTimes {
            tour: t1 - t0,
            ..plan.times.clone()
        },
        ..plan
    })
}

/// Plans mission `m` along a given tour (a vehicle's part of a fleet's): the initial
/// trajectory, then the optimizer, as [`plan`] does after its tour.
///
/// # Errors
/// Bad settings, or a tour that the guess cannot fly.
pub fn plan_tour(m: &Mission, s: &TrajSettings, tour: SiteTour) -> Result<Plan, PlanError> {
    plan_tour_from(m, s, tour, None)
}

/// [`plan_tour`], the optimizer starting from trajectory `from` when given (a plan of the same
/// tour made before, on a mission that has changed since: the others' paths of a fleet), with
/// the tour's initial guess as its fallback.
///
/// # Errors
/// As [`plan_tour`].
pub fn plan_tour_from(
    m: &Mission,
    s: &TrajSettings,
    tour: SiteTour,
    from: Option<Trajectory>,
) -> Result<Plan, PlanError> {
    s.validate()?;
    let t1 = Instant::now();
    // A tour that does not fit still gets a plan, the best the optimizer finds, with the
    // reason beside it.
    let note = note_of(m, &tour);
    let effort = |slack| GuessSettings {
        slack,
        best_effort: true,
    };
    let guess = initial(m, &tour, &effort(Slack::Dwells))?;
    let warm = from.is_some();
    let last = match from {
        Some(t) => t,
        None => initial(m, &tour, &effort(Slack::Moves))?,
    };
    let t2 = Instant::now();
    let seq = tasks_of(&tour.tour.stops);
    let plan = optimize(
        m,
        s,
        &seq,
        vec![guess, last],
        tour,
        Budget::solves(s.retime_budget),
        warm,
    )?;
    let t3 = Instant::now();
    Ok(Plan {
        times: StageTimes {
            tour: Duration::ZERO,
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

    /// What remains of mission `m` from this state ([`Mission::remaining`]).
    pub fn rest(&self, m: &Mission) -> Mission {
        m.remaining(
            self.sample,
            self.position,
            self.velocity,
            &self.served,
            self.tools,
        )
    }

    /// A lower bound on the time the rest of `m` needs from this state, s
    /// ([`tour::time_lower_bound`](crate::tour::time_lower_bound)): what a replan that cannot
    /// meet the rest says of why.
    pub fn needs(&self, m: &Mission) -> f64 {
        crate::tour::time_lower_bound(&self.rest(m))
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
    let rest = from.rest(m);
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
    // In flight the vehicle flies on while the schedule is searched: the search stops at
    // the time limit (counted from the replan's start) with the best found.
    let budget = match previous {
        Some(_) => Budget {
            solves: s.replan_retime,
            by: s.time_limit.map(|l| t0 + Duration::from_secs_f64(l)),
        },
        None => Budget::solves(s.retime_budget),
    };
    let plan = optimize(
        &rest,
        &quick,
        &seq,
        starts,
        tour,
        budget,
        previous.is_some(),
    )?;
    let t3 = Instant::now();
    Ok(Plan {
        times: StageTimes {
            tour: Duration::ZERO,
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
/// `retime` budget, the schedule is searched too when it limits the plan; with `warm`, also
/// from the schedule of the best candidate so far (a replan's, which inherits a good one).
#[allow(clippy::too_many_arguments)]
fn optimize(
    m: &Mission,
    s: &TrajSettings,
    seq: &[Task],
    starts: Vec<Trajectory>,
    tour: SiteTour,
    retime: Budget,
    warm: bool,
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
        s.robustness == Robustness::Exact && retime.solves > 0 && m.timing.n <= RETIME_MAX_SAMPLES;
    // A tour that does not fit the horizon leaves the guess's schedule no chance, so the
    // schedule is searched whatever the first SCP finds, and (with threads to spare) beside it;
    // that SCP is then only a fallback, and gets `FALLBACK_ITERATIONS`.
    let early = searchable && !tour.fits();
    // In flight, under a time limit, the vehicle flies on while this runs: past the search's
    // deadline only the search's own polish runs, and the fallback SCP beside an early search
    // is left out (the search starts from the same schedule, and keeps the cores free).
    let timed = searchable && retime.by.is_some();
    let past_deadline = || timed && retime.late();
    let first = || -> Result<(Vec<Candidate>, usize), PlanError> {
        match s.robustness {
            Robustness::Exact if early && timed => Ok((Vec::new(), 0)),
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
    let search = |cands: &[Candidate]| {
        let from = cands
            .iter()
            .filter(|c| warm && c.traj.violations(m).is_empty())
            .reduce(|a, b| if better(s, b, a) { b } else { a });
        timing::search(m, s, seq, &tour, retime, from)
    };
    let ((more, mut solves), early) = if early && s.threads != 1 {
        std::thread::scope(|scope| {
            let starts = &cands;
            let beside = scope.spawn(move || search(starts));
            let more = first();
            let found = beside
                .join()
                .unwrap_or_else(|e| std::panic::resume_unwind(e));
            more.map(|more| (more, Some(found)))
        })?
    } else {
        (first()?, early.then(|| search(&cands)))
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
        None if searchable && top < task_bound(m, seq) - 1e-4 => Some(search(&cands)),
        None => None,
    };
    if let Some((found, used)) = searched {
        solves += used;
        // And one QP from the search's best with the schedule the DP reads on it (the
        // search's own polish already iterated the faces).
        let top = found
            .iter()
            .reduce(|a, b| if better(s, b, a) { b } else { a });
        if let Some(t) = top.map(|c| c.traj.clone()).filter(|_| !past_deadline()) {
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
    if best.score.rho <= 0.0
        && s.robustness == Robustness::Exact
        && s.min_rho.is_none()
        && !past_deadline()
    {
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
