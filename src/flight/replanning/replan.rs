//! Replanning in flight: the monitor's triggers, and how a new plan joins.
//!
//! A trigger starts a replan in the background (the old plan keeps streaming). The replan
//! starts at sample `k0 = now + lookahead` from the state the vehicle is predicted to have
//! then (the plan plus its error now, decaying: the monitor's recovery model), over what
//! remains: operators the monitor saw served stay served, the tools on board, the rest of the
//! horizon. It may re-order the remaining tour. When it is ready before `k0` and better than
//! flying on (its `rho` above the current prediction), it is spliced in and joins the old
//! plan with a smooth blend; a replan that comes too late is discarded. At most one replan
//! runs at a time, and triggers wait `min_interval` after a replan (updates do not wait).
//! When neither the new plan nor the current one satisfies the mission any more, the flight
//! ends with the reason and the safe action.

use super::verdict::{judge, Abort, Cause, Discard, Facts, Keep, Verdict};
use super::{Pending, ReplanRecord, Replanning};
use crate::flight::course::Course;
use crate::flight::session::Session;
use crate::flight::setpoints::Setpoints;
use crate::flight::state::Event;
use crate::flight::stop::Stop;
use crate::flight::stream::{Join, Reference};
use crate::flight::track::site_numbering;
use crate::flight::FlightError;
use crate::flightlog::records::{MonitorMsg, TaskStatus};
use crate::flightlog::Record;
use crate::mission::Mission;
use crate::monitor::TaskState;
use crate::traj::{Plan, PlanError, ReplanFrom, Task};
use std::sync::Arc;
use std::time::Instant;

/// What a replan returns: the plan of the rest, and when it does not satisfy the rest, the
/// lower bound on the time the rest needs from where it starts (`tour::time_lower_bound`).
pub(super) struct Replanned {
    plan: Result<Plan, PlanError>,
    needs: Option<f64>,
}

/// What came first in the mission loop: the vehicle, or the end of the replan running.
pub(in crate::flight) enum Step {
    /// What [`Session::step`] took in (a replan that ended and was taken or kept is
    /// `Ok(None)`).
    Vehicle(Result<Option<Event>, FlightError>),
    /// A replan ended the flight.
    Ended(Stop),
}

impl Replanning {
    /// The next message from the vehicle, or the end of the replan running when it comes
    /// first: taken, kept, or the end of the flight; a trigger that came meanwhile starts the
    /// next replan.
    pub(in crate::flight) async fn step(
        &mut self,
        sess: &mut Session,
        course: &mut Course,
        setpoints: &Setpoints,
    ) -> Step {
        let Some(mut p) = self.pending.take() else {
            return Step::Vehicle(sess.step().await);
        };
        tokio::select! {
            r = sess.step() => {
                self.pending = Some(p);
                Step::Vehicle(r)
            }
            done = &mut p.handle => {
                if let Some(stop) = self.replan_done(p, done, sess, course, setpoints) {
                    return Step::Ended(stop);
                }
                if let Some(tr) = self.retrigger.take() {
                    let now = sess.now() - course.t0();
                    self.start_replan(tr, now, sess, course);
                }
                Step::Vehicle(Ok(None))
            }
        }
    }

    /// After a position sample at mission time `t` (tracking error `error`, when within the
    /// mission): the live monitor, and maybe a replan.
    pub(in crate::flight) fn watch(
        &mut self,
        t: f64,
        error: Option<f64>,
        sess: &mut Session,
        course: &mut Course,
    ) {
        let (Some((p, v)), Some(error)) = (course.here(&sess.state), error) else {
            return;
        };
        if course.live_mut().map_or(0, |live| live.push(t, p, v)) == 0 {
            return;
        }
        let s = sess.settings.monitor.clone();
        let predicted = course.predict(self.version, s.recovery);
        let (Some(live), Some(track)) = (course.live(), course.track()) else {
            return;
        };
        if sess.settings.log.is_on() {
            let (lo, hi) = live.interval();
            let st = live.status();
            sess.settings.log.record(Record::Monitor(MonitorMsg {
                t,
                rho_lo: Some(lo).filter(|x| x.is_finite()),
                rho_hi: Some(hi).filter(|x| x.is_finite()),
                rho_predicted: predicted.filter(|x| x.is_finite()),
                error,
                tools_left: st.tools_left,
                tasks: course
                    .mission()
                    .operators
                    .iter()
                    .zip(&st.operators)
                    .map(|(o, s)| TaskStatus {
                        operator: o.name.clone(),
                        state: match s {
                            TaskState::Served => "served",
                            TaskState::InProgress => "now",
                            TaskState::Pending => "pending",
                        }
                        .into(),
                    })
                    .collect(),
            }));
        }
        let k = live.samples();
        let next = track
            .schedule
            .iter()
            .find(|x| x.start > k)
            .map(|x| (x.task, x.start));
        // The past is fixed: a prediction held down by what was flown already (the
        // interval's upper end) is no reason to replan; nor is one no lower than the last
        // prediction a replan could not improve on.
        let (_, hi) = live.interval();
        let gated = predicted.filter(|p| *p < hi - 0.01 && *p < self.kept_at - 0.01);
        let promised = *self
            .promised
            .get_or_insert(predicted.unwrap_or(f64::INFINITY));
        let threatened = gated.is_some_and(|p| p < promised - 0.01);
        let Some(trigger) = course
            .live_mut()
            .and_then(|live| live.check(&s, gated, threatened, error, next))
        else {
            return;
        };
        if !s.replan {
            if !self.triggers.iter().any(|(_, x)| x.same_kind(&trigger)) {
                sess.console
                    .warn(&format!("at {t:.2} s: {trigger} (replanning is off)"));
                self.triggers.push((t, trigger));
            }
            return;
        }
        if self.pending.is_some() || t - self.last_replan < s.min_interval {
            return;
        }
        self.start_replan(Cause::Monitor(trigger), t, sess, course);
    }

    /// A fleet's separation predicted lost at mission time `t` ([`crate::flight::Seat::threat`]):
    /// a replan around the others' current plans, as the monitor's triggers start one (one at
    /// a time, `min_interval` apart); with replanning off, said once.
    pub(in crate::flight) fn separation(
        &mut self,
        t: f64,
        cause: Cause,
        sess: &mut Session,
        course: &mut Course,
    ) {
        if !sess.settings.monitor.replan {
            if !self.separation_said {
                sess.console
                    .warn(&format!("at {t:.2} s: {cause} (replanning is off)"));
                self.separation_said = true;
            }
            return;
        }
        if self.pending.is_some() || t - self.last_replan < sess.settings.monitor.min_interval {
            return;
        }
        self.start_replan(cause, t, sess, course);
    }

    /// Starts a replan in the background for `cause` at mission time `t`.
    pub(super) fn start_replan(
        &mut self,
        cause: Cause,
        t: f64,
        sess: &mut Session,
        course: &Course,
    ) {
        let (Some(live), Some(track)) = (course.live(), course.track()) else {
            return;
        };
        let s = &sess.settings.monitor;
        let dt = course.mission().timing.sample_time;
        // The new plan must be ready before it takes over: the lead covers the replan's
        // estimated cost (its search's time limit and what the rest's samples cost so far in
        // this flight), in autopilot time. Against a sim that waits for the planner the
        // search needs no time limit: the vehicle does not fly on meanwhile.
        let rate = sess.rate();
        let limit =
            (sess.settings.planning.is_none() && s.search_time > 0.0).then_some(s.search_time);
        let search = limit.unwrap_or(0.0) * rate;
        let samples = course.mission().timing.n.saturating_sub(live.samples());
        let lookahead = self
            .cost
            .lead(samples, search, rate, s.lookahead, sess.settings.rate);
        let mut k0 = live.samples() + (lookahead / dt).ceil() as usize;
        let (mut served, mut tools) = course.progress(k0);
        // A dwell in progress is continued, not begun again: while the vehicle has been inside
        // the box since the plan's dwell began, the current plan flies the dwell to its end,
        // the new plan takes over after it, and the rest counts it done.
        let now = live.samples().saturating_sub(1);
        let mut continued = None;
        if let Some(x) = track.schedule.iter().find(|x| {
            !matches!(x.task, crate::traj::Task::End(_))
                && x.start <= now
                && now < x.start + x.task.dwell(course.mission())
        }) {
            let b = x.task.region(course.mission());
            if live.inside_for(&b) > now - x.start {
                k0 = k0.max(x.start + x.task.dwell(course.mission()) + 1);
                match x.task {
                    crate::traj::Task::Handover(q) if !served[q] => {
                        served[q] = true;
                        tools = tools.saturating_sub(1);
                    }
                    crate::traj::Task::Refill(_) => tools = course.mission().vehicle.capacity,
                    _ => {}
                }
                continued = Some(b);
            }
        }
        // Too close to the end for a plan to change anything.
        if k0 as f64 * dt + 1.0 > course.mission().timing.horizon {
            return;
        }
        let Some((position, velocity)) =
            live.predicted_state(&track.trajectory, k0 as f64 * dt, s.recovery)
        else {
            return;
        };
        let from = ReplanFrom {
            sample: k0,
            position,
            velocity,
            served: served.clone(),
            tools,
        };
        let (mut m, prev) = (course.mission().clone(), course.plan().cloned());
        // In a fleet: apart from the others' plans as they stand now.
        if let Some(seat) = &sess.settings.crew {
            m.traffic = seat.traffic();
        }
        let mut ts = sess.settings.traj.clone();
        ts.time_limit = limit;
        if s.search_time > 0.0 {
            ts.replan_retime = crate::traj::REPLAN_RETIME;
        }
        let replan = self.replanner;
        let thinking = sess
            .settings
            .planning
            .clone()
            .map(|flag| super::Thinking::start(flag, sess.clock.clone()));
        let handle = tokio::task::spawn_blocking(move || {
            let _thinking = thinking;
            super::in_background(move || {
                let plan = replan(&m, &from, prev.as_ref(), &ts);
                // When the rest cannot be met: how long it needs at least, from where it
                // starts.
                let needs = match &plan {
                    Ok(p) if p.score.rho <= 0.0 => Some(from.needs(&m)),
                    _ => None,
                };
                Replanned { plan, needs }
            })
        });
        sess.console.event(&format!(
            "at {t:.2} s: {cause}; replanning, the new plan takes over at {:.2} s{}",
            k0 as f64 * dt,
            if continued.is_some() {
                " (after the dwell in progress)"
            } else {
                ""
            }
        ));
        self.pending = Some(Pending {
            handle,
            cause,
            at: Instant::now(),
            t,
            k0,
            served,
            mission: course.mission().clone(),
            continued,
            samples,
            search,
        });
        self.last_replan = t;
    }

    /// Operators handed over on trial, judged with the replan that serves them: taken with
    /// it when it meets every task, this vehicle's own and the handed, by the replan margin;
    /// else declined: the site goes back to what it was, the board hears, and the current
    /// plan flies on. Covering never costs a vehicle's own workers. Returns the operators
    /// declined, in words.
    fn try_handed(
        &mut self,
        verdict: &Verdict,
        p: &Pending,
        plan: &Plan,
        sess: &mut Session,
        course: &mut Course,
    ) -> Option<String> {
        let (names, before) = self.on_trial.take()?;
        let declined = match verdict {
            // Planned for an older site: judged again with the replan that follows.
            Verdict::Discarded(_) => None,
            _ if p.mission != *course.mission() => None,
            Verdict::Taken { .. } => Some(!all_met(plan, sess.settings.monitor.margin)),
            _ => Some(true),
        };
        match declined {
            None => {
                self.on_trial = Some((names, before));
                return None;
            }
            Some(false) => {
                self.taken.extend(names);
                return None;
            }
            Some(true) => {}
        }
        let who = names.join(", ");
        sess.console.warn(&format!(
            "declined operator {who}, handed over: no plan meets every task with them, this vehicle's own and theirs, and keeps clear; flying on with the plan without them"
        ));
        Some(self.give_back(&names, before, sess, course))
    }

    /// Gives handed operators `names` back: the site becomes `site` (without them), the
    /// prediction follows, and the board hears that this vehicle does not serve them.
    /// Returns them in words.
    fn give_back(
        &mut self,
        names: &[String],
        site: Mission,
        sess: &mut Session,
        course: &mut Course,
    ) -> String {
        course.change_site(site);
        course.predict(self.version, sess.settings.monitor.recovery);
        self.taken.retain(|o| !names.contains(o));
        if let Some(seat) = &sess.settings.crew {
            for n in names {
                seat.decline(n);
            }
        }
        format!("operator {}", names.join(", "))
    }

    /// Operators handed over and taken, not yet served, given up when a replan to be taken
    /// (for any cause: a gust, the separation) would fail a task of this vehicle's own: the
    /// site goes back to what it was without them, the board hears (the fleet's owner hands
    /// them on), and the rest is replanned for the own tasks. Returns who was released.
    fn release_handed(
        &mut self,
        verdict: &Verdict,
        p: &Pending,
        plan: &Plan,
        sess: &mut Session,
        course: &mut Course,
    ) -> Option<String> {
        if self.taken.is_empty()
            || !matches!(verdict, Verdict::Taken { .. })
            || p.mission != *course.mission()
        {
            return None;
        }
        let m = course.mission();
        let served = course.live().map(|l| l.status().operators)?;
        let on_site = site_numbering(m, &p.served);
        let handed = |q: usize| self.taken.contains(&m.operators[q].name);
        let own_fails = plan.score.schedule.iter().any(|x| match on_site(x.task) {
            Task::Handover(q) => x.value < 0.0 && !handed(q),
            _ => x.value < 0.0,
        });
        if !own_fails {
            return None;
        }
        // Those not served yet, the last of the site's operators (a handed one is added at
        // the end): the own keep their places in the plan flown meanwhile.
        let release: Vec<usize> = (0..m.operators.len())
            .filter(|q| handed(*q) && served.get(*q) != Some(&TaskState::Served))
            .collect();
        let n = m.operators.len();
        if release.is_empty()
            || release
                .iter()
                .enumerate()
                .any(|(i, q)| *q != n - release.len() + i)
        {
            return None;
        }
        let keep: Vec<bool> = (0..n).map(|q| !release.contains(&q)).collect();
        let names: Vec<String> = release
            .iter()
            .map(|q| m.operators[*q].name.clone())
            .collect();
        let site = m.serving(&keep);
        let who = names.join(", ");
        sess.console.warn(&format!(
            "released operator {who}, handed over: the plan with them fails a task of this vehicle's own; replanning without them"
        ));
        Some(self.give_back(&names, site, sess, course))
    }

    /// A replan finished: judge it ([`judge`]), then take it, keep the current plan, or end
    /// the flight (returned).
    fn replan_done(
        &mut self,
        p: Pending,
        done: Result<Replanned, tokio::task::JoinError>,
        sess: &mut Session,
        course: &mut Course,
        setpoints: &Setpoints,
    ) -> Option<Stop> {
        let dt = course.mission().timing.sample_time;
        // Where the plan of the rest begins (its samples and tasks count from there).
        let planned_from = p.k0 as f64 * dt;
        let now = sess.now() - course.t0();
        let ms = p.at.elapsed().as_secs_f64() * 1000.0;
        self.cost.measured(p.samples, p.search, now - p.t);
        let record = |verdict: Verdict, outcome: String| ReplanRecord {
            t: p.t,
            cause: p.cause.clone(),
            at: p.at,
            version: None,
            verdict,
            outcome,
        };
        let result = match done {
            Err(e) => {
                let why = e.to_string();
                self.replans.push(record(
                    Verdict::Abort(Abort::Failed(why.clone())),
                    format!("failed: {why}"),
                ));
                return Some(Stop::aborted(
                    sess.settings.on_abort,
                    format!("the replan at {:.2} s failed: {why}", p.t),
                ));
            }
            Ok(r) => r,
        };
        let plan = match result.plan {
            Ok(plan) => plan,
            Err(e) => {
                sess.console.warn(&format!(
                    "the replan at {:.2} s failed: {e}; flying on",
                    p.t
                ));
                self.replans.push(record(
                    Verdict::Kept(Keep::Failed(e.to_string())),
                    format!("failed: {e}; kept the current plan"),
                ));
                return None;
            }
        };
        let old = course.track().cloned()?;
        let mut track = old.clone();
        // On the site it was planned for (a site update meanwhile discards it below).
        track.splice(&p.mission, p.k0, &p.served, &plan);
        // Both judged by the same prediction: the flight so far, then each plan with the
        // error now decaying (the recovery model).
        let tau = sess.settings.monitor.recovery;
        let (ours, theirs) = match course.live() {
            Some(l) => (
                l.predict_parts(&old.trajectory, tau),
                l.predict_parts(&track.trajectory, tau),
            ),
            None => (None, None),
        };
        // In a fleet the live prediction does not see the others: each plan's separation
        // from their plans, from the takeover on, counts as its safety.
        let (ours, theirs) = match &sess.settings.crew {
            Some(seat) => {
                let sep = |tr: &[crate::coord::Enu]| {
                    seat.clearance(tr, p.k0, false)
                        .map_or(f64::INFINITY, |c| c.0)
                };
                let fold = |x: Option<(f64, f64)>, s: f64| x.map(|(r, q)| (r.min(s), q.min(s)));
                (
                    fold(ours, sep(&old.trajectory.p)),
                    fold(theirs, sep(&track.trajectory.p)),
                )
            }
            None => (ours, theirs),
        };
        let facts = Facts {
            now,
            k0: p.k0,
            dt,
            n: course.mission().timing.n,
            period: 1.0 / sess.settings.rate,
            site_changed: p.mission != *course.mission(),
            dwell_broken: p
                .continued
                .zip(course.live())
                .is_some_and(|(b, live)| live.inside_for(&b) == 0),
            rest: (plan.score.rho, plan.score.safety),
            current: ours.unwrap_or((f64::NEG_INFINITY, f64::NEG_INFINITY)),
            new: theirs.unwrap_or((plan.score.rho, plan.score.safety)),
            keep_serving: sess.settings.if_unsatisfiable.is_none(),
            margin: sess.settings.traj.safety_margin,
        };
        let verdict = judge(&facts);
        if let Some(stop) = self.try_handed(&verdict, &p, &plan, sess, course) {
            let outcome = format!("declined {stop}: kept the current plan");
            self.replans.push(record(verdict, outcome));
            return None;
        }
        if let Some(who) = self.release_handed(&verdict, &p, &plan, sess, course) {
            let outcome = format!("released {who}: replanning without them");
            self.replans.push(record(verdict, outcome));
            let cause = Cause::SiteUpdate(format!("released {who}, handed over"));
            let t = sess.now() - course.t0();
            self.start_replan(cause, t, sess, course);
            return None;
        }
        // When the rest cannot be met: why, with the predicted shortfall of each failing
        // task (the task lines of the summary give the final ones).
        let best_effort = match &verdict {
            Verdict::Taken { best_effort, .. }
            | Verdict::Kept(Keep::NotBetter { best_effort, .. }) => *best_effort,
            _ => false,
        };
        let why = (best_effort || matches!(verdict, Verdict::Abort(_))).then(|| {
            unmet(
                course.mission(),
                &p.served,
                &plan,
                planned_from,
                result.needs,
            )
        });
        match verdict {
            Verdict::Discarded(ref d) => {
                let outcome = format!("discarded: {d}");
                let say = format!("replan {outcome}");
                if matches!(d, Discard::TooLate { .. }) {
                    sess.console.warn(&say);
                } else {
                    sess.console.note(&say);
                }
                self.replans.push(record(verdict, outcome));
                None
            }
            Verdict::Abort(Abort::Unsatisfiable { safe }) => {
                let why = why.unwrap_or_default();
                self.replans.push(record(
                    verdict,
                    format!("the rest cannot be satisfied: {why}"),
                ));
                Some(Stop::Unsatisfiable(format!(
                    "the mission can no longer be satisfied ({}): {why}{}",
                    p.cause,
                    if safe {
                        ""
                    } else {
                        "; and no plan of the rest keeps clear of people and obstacles"
                    }
                )))
            }
            Verdict::Abort(Abort::Failed(_)) | Verdict::Kept(Keep::Failed(_)) => None,
            Verdict::Kept(Keep::NotBetter { current, new, .. }) => {
                let prefix = match &why {
                    Some(why) => {
                        self.keep_serving(&mut sess.console, why);
                        format!("best effort, {why}: ")
                    }
                    None => String::new(),
                };
                self.kept_at = current;
                let outcome = format!(
                    "{prefix}kept the current plan (predicted rho {current:.3} >= the replan's {new:.3})"
                );
                sess.console.note(&format!("replan {outcome}"));
                self.replans.push(record(verdict, outcome));
                None
            }
            Verdict::Taken { at, late, .. } => {
                let prefix = match &why {
                    Some(why) => {
                        self.keep_serving(&mut sess.console, why);
                        format!("best effort, {why}: ")
                    }
                    None => String::new(),
                };
                let takeover = at as f64 * dt;
                if late.is_some() {
                    // Until a late takeover the current plan is still what is flown.
                    track.keep_until(p.k0, at, &old);
                }
                let (new, was) = (track.sample(takeover), old.sample(takeover));
                let gap = (new.p - was.p).norm();
                let duration = join_time(
                    gap,
                    (new.v - was.v).norm(),
                    min3(&course.mission().vehicle.max_velocity),
                    min3(&course.mission().vehicle.max_acceleration),
                );
                self.version += 1;
                setpoints.fly(Reference::Plan {
                    track: Arc::new(track.clone()),
                    t0: course.t0(),
                    join: Some(Join::between(&was, &new, takeover, duration)),
                    version: self.version,
                });
                let order: Vec<String> = track
                    .schedule
                    .iter()
                    .filter(|x| x.start >= p.k0)
                    .map(|x| x.task.name(course.mission()).to_string())
                    .collect();
                let late = late.map_or(String::new(), |l| {
                    format!(
                        " (ready {:.0} ms {} its takeover at {planned_from:.2} s: joined at the next sample it could)",
                        l.abs() * 1000.0,
                        if l > 0.0 { "after" } else { "too close before" }
                    )
                });
                let outcome = format!(
                    "{prefix}took over at {takeover:.2} s{late} (rest: {}), rest rho {:.3}, predicted rho {:.3} against {:.3} flying on, planned in {ms:.0} ms, joined over {duration:.2} s from a {gap:.2} m gap",
                    order.join(", "),
                    plan.score.rho,
                    facts.new.0,
                    facts.current.0,
                );
                sess.console.event(&format!("replan {outcome}"));
                let mut r = record(verdict, outcome);
                r.version = Some(self.version);
                self.replans.push(r);
                course.adopt(
                    track,
                    plan,
                    self.version,
                    &p.cause.to_string(),
                    &sess.settings.log,
                    &sess.settings.traj,
                );
                self.kept_at = f64::INFINITY;
                self.promised = None;
                None
            }
        }
    }
}

/// Whether `plan` of the rest meets every task of its sequence with at least `margin`: the
/// handed operators and this vehicle's own alike (taking on a worker that cannot be served
/// in full, or at the cost of an own one's margin, serves nobody better).
fn all_met(plan: &Plan, margin: f64) -> bool {
    plan.score.schedule.iter().all(|x| x.value >= margin)
}

/// Why the best plan `plan` of the rest (of mission `m` from sample time `from`, operators
/// `served` done) does not meet it: each task it still fails, by name, with its shortfall,
/// and the lower bound `needs` on the time the rest takes against the time left.
fn unmet(m: &Mission, served: &[bool], plan: &Plan, from: f64, needs: Option<f64>) -> String {
    let dt = m.timing.sample_time;
    let on_site = site_numbering(m, served);
    let failing: Vec<String> = plan
        .score
        .schedule
        .iter()
        .filter(|x| x.value <= 0.0)
        .map(|x| {
            let task = on_site(x.task);
            format!(
                "{} {} at {:.2} s by {:.3} m",
                task.kind(),
                task.name(m),
                from + x.start as f64 * dt,
                -x.value
            )
        })
        .collect();
    let mut why = if failing.is_empty() {
        plan.weakest
            .clone()
            .unwrap_or_else(|| format!("rho = {:.3}", plan.score.rho))
    } else {
        format!(
            "the best plan of the rest still fails {}",
            failing.join(", ")
        )
    };
    if let Some(b) = needs {
        let left = m.timing.horizon - from;
        why.push_str(&format!(
            "; from {from:.2} s the rest needs at least {b:.2} s, {left:.2} s are left{}",
            if b > left {
                " (time does not allow it)"
            } else {
                ""
            }
        ));
    }
    why
}

fn min3(v: &[f64; 3]) -> f64 {
    v[0].min(v[1]).min(v[2])
}

/// How long a join takes: the shortest (from 0.3 s, at most 4 s) whose offset
/// ([`Join`]) adds no more than the vehicle's limits to the new plan: `1.5 gap / T <= vmax`
/// and `6 gap / T^2 + 4 dv / T <= amax` (`gap`, `dv`: the position and velocity differences
/// at the takeover).
fn join_time(gap: f64, dv: f64, vmax: f64, amax: f64) -> f64 {
    let ok = |t: f64| 1.5 * gap / t <= vmax && 4.0 * dv / t + 6.0 * gap / (t * t) <= amax;
    let mut t = 0.3;
    while t < 4.0 && !ok(t) {
        t += 0.05;
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_join_adds_no_more_than_the_limits() {
        assert_eq!(join_time(0.0, 0.0, 1.1, 1.1), 0.3);
        for (gap, dv) in [(0.17, 0.3), (0.5, 0.0), (0.05, 0.8)] {
            let t = join_time(gap, dv, 1.1, 1.1);
            assert!(1.5 * gap / t <= 1.1 && 4.0 * dv / t + 6.0 * gap / (t * t) <= 1.1 + 1e-12);
            // And no longer than needed (one step less would break a limit).
            let s = t - 0.05;
            assert!(s < 0.3 || 1.5 * gap / s > 1.1 || 4.0 * dv / s + 6.0 * gap / (s * s) > 1.1);
        }
    }
}
