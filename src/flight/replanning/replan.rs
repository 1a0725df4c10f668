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

use super::{Pending, ReplanRecord, Replanning};
use crate::flight::course::Course;
use crate::flight::session::Session;
use crate::flight::setpoints::Setpoints;
use crate::flight::state::Event;
use crate::flight::stop::Stop;
use crate::flight::stream::{Join, Reference};
use crate::flight::FlightError;
use crate::flightlog::records::{MonitorMsg, TaskStatus};
use crate::flightlog::Record;
use crate::monitor::{TaskState, Trigger};
use crate::traj::{Plan, PlanError, ReplanFrom};
use std::sync::Arc;
use std::time::Instant;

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
                    let now = sess.now() - course.t0;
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
        let Some(live) = course.live.as_mut() else {
            return;
        };
        if live.push(t, p, v) == 0 {
            return;
        }
        let Some(track) = course.track.as_ref() else {
            return;
        };
        let s = sess.s.monitor.clone();
        let predicted = live.predict(&track.trajectory, self.version, s.recovery);
        course.predicted = predicted;
        if sess.s.log.is_on() {
            let (lo, hi) = live.interval();
            let st = live.status();
            sess.s.log.record(Record::Monitor(MonitorMsg {
                t,
                rho_lo: Some(lo).filter(|x| x.is_finite()),
                rho_hi: Some(hi).filter(|x| x.is_finite()),
                rho_predicted: predicted.filter(|x| x.is_finite()),
                error,
                tools_left: st.tools_left,
                tasks: course
                    .m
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
        let Some(trigger) = live.check(&s, gated, threatened, error, next) else {
            return;
        };
        if !s.replan {
            let kind = trigger.to_string();
            let kind = kind.split(' ').take(2).collect::<Vec<_>>().join(" ");
            if !self.triggers.iter().any(|x| x.contains(&kind)) {
                sess.console
                    .warn(&format!("at {t:.2} s: {trigger} (replanning is off)"));
                self.triggers.push(format!("at {t:.2} s: {trigger}"));
            }
            return;
        }
        if self.pending.is_some() || t - self.last_replan < s.min_interval {
            return;
        }
        self.start_replan(trigger, t, sess, course);
    }

    /// Starts a replan in the background for `trigger` at mission time `t`.
    pub(super) fn start_replan(
        &mut self,
        trigger: Trigger,
        t: f64,
        sess: &mut Session,
        course: &Course,
    ) {
        let (Some(live), Some(track)) = (course.live.as_ref(), course.track.as_ref()) else {
            return;
        };
        let s = &sess.s.monitor;
        let dt = course.m.timing.sample_time;
        // The new plan must be ready before it takes over: the look-ahead covers the
        // slowest replan so far (half as much again), in autopilot time (a sped-up sim
        // runs the clock faster than the planner; one that waits for it, not at all). Before
        // any, 60 ms of wall time.
        let cost = self.replan_cost.unwrap_or(0.06 * sess.rate());
        let lookahead = s.lookahead.max(1.5 * cost + 2.0 / sess.s.rate);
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
                && now < x.start + x.task.dwell(&course.m)
        }) {
            let b = x.task.region(&course.m);
            if live.inside_for(&b) > now - x.start {
                k0 = k0.max(x.start + x.task.dwell(&course.m) + 1);
                match x.task {
                    crate::traj::Task::Handover(q) if !served[q] => {
                        served[q] = true;
                        tools = tools.saturating_sub(1);
                    }
                    crate::traj::Task::Refill(_) => tools = course.m.vehicle.capacity,
                    _ => {}
                }
                continued = Some(b);
            }
        }
        // Too close to the end for a plan to change anything.
        if k0 as f64 * dt + 1.0 > course.m.timing.horizon {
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
        let (m, ts, prev) = (course.m.clone(), sess.s.traj.clone(), course.plan.clone());
        let replan = self.replanner;
        let thinking = sess
            .s
            .planning
            .clone()
            .map(|flag| super::Thinking::start(flag, sess.clock.clone()));
        let handle = tokio::task::spawn_blocking(move || {
            let _thinking = thinking;
            replan(&m, &from, prev.as_ref(), &ts)
        });
        sess.console.event(&format!(
            "at {t:.2} s: {trigger}; replanning, the new plan takes over at {:.2} s{}",
            k0 as f64 * dt,
            if continued.is_some() {
                " (after the dwell in progress)"
            } else {
                ""
            }
        ));
        self.pending = Some(Pending {
            handle,
            trigger,
            at: Instant::now(),
            t,
            k0,
            served,
            mission: course.m.clone(),
            continued,
        });
        self.last_replan = t;
    }

    /// A replan finished: take it, keep the current plan, or end the flight (returned).
    fn replan_done(
        &mut self,
        p: Pending,
        done: Result<Result<Plan, PlanError>, tokio::task::JoinError>,
        sess: &mut Session,
        course: &mut Course,
        setpoints: &Setpoints,
    ) -> Option<Stop> {
        let dt = course.m.timing.sample_time;
        // Where the plan of the rest begins (its samples and tasks count from there), and
        // when it takes over from the current plan: then, or later if it came in late.
        let planned_from = p.k0 as f64 * dt;
        let mut takeover = planned_from;
        let now = sess.now() - course.t0;
        let ms = p.at.elapsed().as_secs_f64() * 1000.0;
        self.replan_cost = Some(self.replan_cost.unwrap_or(0.0).max(now - p.t));
        let mut record = ReplanRecord {
            t: p.t,
            trigger: p.trigger.to_string(),
            at: p.at,
            version: None,
            outcome: String::new(),
        };
        let result = match done {
            Err(e) => {
                record.outcome = format!("failed: {e}");
                self.replans.push(record);
                return Some(Stop::aborted(
                    sess.s.on_abort,
                    format!("the replan at {:.2} s failed: {e}", p.t),
                ));
            }
            Ok(r) => r,
        };
        let plan = match result {
            Ok(plan) => plan,
            Err(e) => {
                sess.console.warn(&format!(
                    "the replan at {:.2} s failed: {e}; flying on",
                    p.t
                ));
                record.outcome = format!("failed: {e}; kept the current plan");
                self.replans.push(record);
                return None;
            }
        };
        if p.mission != course.m {
            record.outcome = "discarded: the site changed meanwhile".into();
            sess.console.note(&format!("replan {}", record.outcome));
            self.replans.push(record);
            return None;
        }
        // The join needs one setpoint period before the takeover. A plan ready later than
        // that is not thrown away: it takes over at the first sample it still can, joined
        // from where the current plan then is, and the prediction below judges it so.
        let mut late = None;
        if now > takeover - 1.0 / sess.s.rate {
            let k1 = ((now + 2.0 / sess.s.rate) / dt).ceil() as usize;
            let end = course.m.timing.n;
            if k1 + 1 >= end {
                record.outcome = format!(
                    "discarded: ready at {now:.2} s, {:.0} ms after its takeover at {takeover:.2} s, too near the end to join",
                    (now - takeover) * 1000.0
                );
                sess.console.warn(&format!("replan {}", record.outcome));
                self.replans.push(record);
                return None;
            }
            late = Some((now - takeover, k1));
            takeover = k1 as f64 * dt;
        }
        if let (Some(b), Some(live)) = (p.continued, course.live.as_ref()) {
            if live.inside_for(&b) == 0 {
                record.outcome =
                    "discarded: the dwell it counted on finishing was broken meanwhile".into();
                sess.console.note(&format!("replan {}", record.outcome));
                self.replans.push(record);
                return None;
            }
        }
        let old = course.track.clone()?;
        let mut track = old.clone();
        track.splice(&course.m, p.k0, &p.served, &plan);
        // Both judged by the same prediction: the flight so far, then each plan with the
        // error now decaying (the recovery model).
        let tau = sess.s.monitor.recovery;
        let (ours, theirs) = match course.live.as_ref() {
            Some(l) => (
                l.predict_parts(&old.trajectory, tau),
                l.predict_parts(&track.trajectory, tau),
            ),
            None => (None, None),
        };
        let current = ours.unwrap_or((f64::NEG_INFINITY, f64::NEG_INFINITY));
        let new = theirs.unwrap_or((plan.score.rho, plan.score.safety));
        let keep_serving = sess.s.if_unsatisfiable.is_none();
        // When the rest cannot be met: the predicted shortfall of each failing task, for the
        // summary's replan line (the task lines give the final ones).
        let mut best_effort = String::new();
        if plan.score.rho <= 0.0 && current.0 <= 0.0 {
            // Every task the best plan of the rest still fails, by name.
            let open: Vec<usize> = (0..course.m.operators.len())
                .filter(|q| !p.served.get(*q).copied().unwrap_or(false))
                .collect();
            let failing: Vec<String> = plan
                .score
                .schedule
                .iter()
                .filter(|x| x.value <= 0.0)
                .map(|x| {
                    let task = match x.task {
                        crate::traj::Task::Handover(i) => crate::traj::Task::Handover(open[i]),
                        other => other,
                    };
                    format!(
                        "{} {} at {:.2} s by {:.3} m",
                        task.kind(),
                        task.name(&course.m),
                        planned_from + x.start as f64 * dt,
                        -x.value
                    )
                })
                .collect();
            let why = if failing.is_empty() {
                plan.weakest
                    .clone()
                    .unwrap_or_else(|| format!("rho = {:.3}", plan.score.rho))
            } else {
                format!(
                    "the best plan of the rest still fails {}",
                    failing.join(", ")
                )
            };
            let safe = plan.score.safety > 0.0;
            if !(keep_serving && safe) {
                record.outcome = format!("the rest cannot be satisfied: {why}");
                self.replans.push(record);
                return Some(Stop::Unsatisfiable(format!(
                    "the mission can no longer be satisfied ({}): {why}{}",
                    p.trigger,
                    if safe {
                        ""
                    } else {
                        "; and no plan of the rest keeps clear of people and obstacles"
                    }
                )));
            }
            best_effort = format!("best effort, {why}: ");
            self.keep_serving(&mut sess.console, &why);
        }
        if !prefer(new, current, sess.s.traj.safety_margin) {
            self.kept_at = current.0;
            record.outcome = format!(
                "{best_effort}kept the current plan (predicted rho {:.3} >= the replan's {:.3})",
                current.0, new.0
            );
            sess.console.note(&format!("replan {}", record.outcome));
            self.replans.push(record);
            return None;
        }
        let (current, theirs_rho) = (current.0, new.0);
        let mut track = old.clone();
        track.splice(&course.m, p.k0, &p.served, &plan);
        if let Some((_, k1)) = late {
            // Until a late takeover the current plan is still what is flown.
            track.keep_until(p.k0, k1, &old);
        }
        let (new, was) = (track.sample(takeover), old.sample(takeover));
        let gap = (new.p - was.p).norm();
        let duration = join_time(
            gap,
            (new.v - was.v).norm(),
            min3(&course.m.vehicle.max_velocity),
            min3(&course.m.vehicle.max_acceleration),
        );
        self.version += 1;
        setpoints.fly(Reference::Plan {
            track: Arc::new(track.clone()),
            t0: course.t0,
            join: Some(Join::between(&was, &new, takeover, duration)),
            version: self.version,
        });
        let order: Vec<String> = track
            .schedule
            .iter()
            .filter(|x| x.start >= p.k0)
            .map(|x| x.task.name(&course.m).to_string())
            .collect();
        record.version = Some(self.version);
        let late = late.map_or(String::new(), |(l, _)| {
            format!(
                " (ready {:.0} ms {} its takeover at {planned_from:.2} s: joined at the next sample it could)",
                l.abs() * 1000.0,
                if l > 0.0 { "after" } else { "too close before" }
            )
        });
        record.outcome = format!(
            "{best_effort}took over at {takeover:.2} s{late} (rest: {}), rest rho {:.3}, predicted rho {:.3} against {current:.3} flying on, planned in {ms:.0} ms, joined over {duration:.2} s from a {gap:.2} m gap",
            order.join(", "),
            plan.score.rho,
            theirs_rho
        );
        sess.console.event(&format!("replan {}", record.outcome));
        self.replans.push(record);
        course.track = Some(track);
        course.plan = Some(plan);
        let reason = self
            .replans
            .last()
            .map_or(String::new(), |r| r.trigger.clone());
        course.log_plan(&sess.s.log, &sess.s.traj, self.version, &reason);
        self.kept_at = f64::INFINITY;
        self.promised = None;
        None
    }
}

/// Whether prediction `a` beats `b`, each `(rho, S)`, by the planner's rule: a satisfied
/// one beats an unsatisfied one; between satisfied ones the higher `rho`; between unsatisfied
/// ones safety first, up to the margin (`min(S, margin)`), then `rho`. A replan must win by
/// more than a millimetre to be worth a join.
fn prefer(a: (f64, f64), b: (f64, f64), margin: f64) -> bool {
    const BY: f64 = 1e-3;
    let (sa, sb) = (a.0 > 0.0, b.0 > 0.0);
    if sa != sb {
        return sa;
    }
    if !sa {
        let (fa, fb) = (a.1.min(margin), b.1.min(margin));
        if (fa - fb).abs() > BY {
            return fa > fb;
        }
    }
    a.0 > b.0 + BY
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
    fn a_replan_wins_only_by_the_planners_rule() {
        // Satisfied beats unsatisfied; more robust beats less, by more than a millimetre.
        assert!(prefer((0.01, 0.3), (-0.01, 0.5), 0.1));
        assert!(prefer((0.12, 0.3), (0.11, 0.3), 0.1));
        assert!(!prefer((0.1105, 0.3), (0.11, 0.3), 0.1));
        // Unsatisfied: clearance up to the margin first, whatever the tasks.
        assert!(prefer((-0.3, 0.2), (-0.05, -0.05), 0.1));
        assert!(!prefer((-0.3, 0.2), (-0.05, 0.15), 0.1));
        assert!(prefer((-0.05, 0.15), (-0.3, 0.2), 0.1));
    }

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
