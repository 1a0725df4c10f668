//! Replanning in flight: the monitor's triggers, site updates, and how a new plan joins.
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

use super::exec::{Flight, Pending, Stop};
use super::stream::{Join, Reference};
use crate::flightlog::records::{MonitorMsg, SiteUpdate, TaskStatus};
use crate::flightlog::Record;
use crate::mission::Update;
use crate::monitor::{TaskState, Trigger};
use crate::traj::{Plan, PlanError, ReplanFrom};
use std::sync::Arc;
use std::time::Instant;

/// One replan, for the summary.
#[derive(Clone, Debug)]
pub struct ReplanRecord {
    /// Mission time of the trigger, s.
    pub t: f64,
    /// Why.
    pub trigger: String,
    /// When the trigger fired (wall).
    pub at: Instant,
    /// The plan version it produced, when taken.
    pub version: Option<u64>,
    /// What came of it.
    pub outcome: String,
}

impl Flight {
    /// After a position sample at mission time `t` (tracking error `error`, when within the
    /// mission): the live monitor, and maybe a replan.
    pub(super) fn watch(&mut self, t: f64, error: Option<f64>) {
        let (Some((p, v)), Some(error)) = (self.here(), error) else {
            return;
        };
        let Some(live) = self.live.as_mut() else {
            return;
        };
        if live.push(t, p, v) == 0 {
            return;
        }
        let Some(track) = self.track.as_ref() else {
            return;
        };
        let s = self.sess.s.monitor.clone();
        let predicted = live.predict(&track.trajectory, self.version, s.recovery);
        self.predicted = predicted;
        if self.sess.s.log.is_on() {
            let (lo, hi) = live.interval();
            let st = live.status();
            self.sess.s.log.record(Record::Monitor(MonitorMsg {
                t,
                rho_lo: Some(lo).filter(|x| x.is_finite()),
                rho_hi: Some(hi).filter(|x| x.is_finite()),
                rho_predicted: predicted.filter(|x| x.is_finite()),
                error,
                tools_left: st.tools_left,
                tasks: self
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
                self.sess
                    .console
                    .warn(&format!("at {t:.2} s: {trigger} (replanning is off)"));
                self.triggers.push(format!("at {t:.2} s: {trigger}"));
            }
            return;
        }
        if self.pending.is_some() || t - self.last_replan < s.min_interval {
            return;
        }
        self.start_replan(trigger, t);
    }

    /// Starts a replan in the background for `trigger` at mission time `t`.
    pub(super) fn start_replan(&mut self, trigger: Trigger, t: f64) {
        let (Some(live), Some(track)) = (self.live.as_ref(), self.track.as_ref()) else {
            return;
        };
        let s = &self.sess.s.monitor;
        let dt = self.m.timing.sample_time;
        // The new plan must be ready before it takes over: the look-ahead covers the
        // slowest replan so far (half as much again), in autopilot time (a sped-up sim
        // runs the clock faster than the planner).
        let rate = self.sess.clock.lock().map(|c| c.rate()).unwrap_or(1.0);
        let lookahead = s
            .lookahead
            .max(1.5 * self.replan_wall.as_secs_f64() * rate + 2.0 / self.sess.s.rate);
        let mut k0 = live.samples() + (lookahead / dt).ceil() as usize;
        let (mut served, mut tools) = self.progress(k0);
        // A dwell in progress is continued, not begun again: while the vehicle has been inside
        // the box since the plan's dwell began, the current plan flies the dwell to its end,
        // the new plan takes over after it, and the rest counts it done.
        let now = live.samples().saturating_sub(1);
        let mut continued = None;
        if let Some(x) = track.schedule.iter().find(|x| {
            !matches!(x.task, crate::traj::Task::End(_))
                && x.start <= now
                && now < x.start + x.task.dwell(&self.m)
        }) {
            let b = x.task.region(&self.m);
            if live.inside_for(&b) > now - x.start {
                k0 = k0.max(x.start + x.task.dwell(&self.m) + 1);
                match x.task {
                    crate::traj::Task::Handover(q) if !served[q] => {
                        served[q] = true;
                        tools = tools.saturating_sub(1);
                    }
                    crate::traj::Task::Refill(_) => tools = self.m.vehicle.capacity,
                    _ => {}
                }
                continued = Some(b);
            }
        }
        // Too close to the end for a plan to change anything.
        if k0 as f64 * dt + 1.0 > self.m.timing.horizon {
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
        let (m, ts, prev) = (self.m.clone(), self.sess.s.traj.clone(), self.plan.clone());
        let replan = self.replanner;
        let handle = tokio::task::spawn_blocking(move || replan(&m, &from, prev.as_ref(), &ts));
        self.sess.console.event(&format!(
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
            mission: self.m.clone(),
            continued,
        });
        self.last_replan = t;
    }

    /// A replan finished: take it, keep the current plan, or end the flight (returned).
    pub(super) fn replan_done(
        &mut self,
        p: Pending,
        done: Result<Result<Plan, PlanError>, tokio::task::JoinError>,
    ) -> Option<Stop> {
        let dt = self.m.timing.sample_time;
        let takeover = p.k0 as f64 * dt;
        let now = self.sess.now() - self.t0;
        let ms = p.at.elapsed().as_secs_f64() * 1000.0;
        self.replan_wall = self.replan_wall.max(p.at.elapsed());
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
                return Some(Stop::Abort(
                    self.sess.s.on_abort,
                    format!("the replan at {:.2} s failed: {e}", p.t),
                ));
            }
            Ok(r) => r,
        };
        let plan = match result {
            Ok(plan) => plan,
            Err(e) => {
                self.sess.console.warn(&format!(
                    "the replan at {:.2} s failed: {e}; flying on",
                    p.t
                ));
                record.outcome = format!("failed: {e}; kept the current plan");
                self.replans.push(record);
                return None;
            }
        };
        if p.mission != self.m {
            record.outcome = "discarded: the site changed meanwhile".into();
            self.sess
                .console
                .note(&format!("replan {}", record.outcome));
            self.replans.push(record);
            return None;
        }
        if now > takeover - 1.0 / self.sess.s.rate {
            // The join needs one setpoint period before the takeover.
            record.outcome = if now > takeover {
                format!(
                    "discarded: ready {:.0} ms after its takeover at {takeover:.2} s",
                    (now - takeover) * 1000.0
                )
            } else {
                format!(
                    "discarded: ready only {:.0} ms before its takeover at {takeover:.2} s, \
                     less than one setpoint period",
                    (takeover - now) * 1000.0
                )
            };
            self.sess
                .console
                .warn(&format!("replan {}", record.outcome));
            self.replans.push(record);
            return None;
        }
        if let (Some(b), Some(live)) = (p.continued, self.live.as_ref()) {
            if live.inside_for(&b) == 0 {
                record.outcome =
                    "discarded: the dwell it counted on finishing was broken meanwhile".into();
                self.sess
                    .console
                    .note(&format!("replan {}", record.outcome));
                self.replans.push(record);
                return None;
            }
        }
        let old = self.track.clone()?;
        let mut track = old.clone();
        track.splice(&self.m, p.k0, &p.served, &plan);
        // Both judged by the same prediction: the flight so far, then each plan with the
        // error now decaying (the recovery model).
        let tau = self.sess.s.monitor.recovery;
        let (ours, theirs) = match self.live.as_ref() {
            Some(l) => (
                l.predict_parts(&old.trajectory, tau),
                l.predict_parts(&track.trajectory, tau),
            ),
            None => (None, None),
        };
        let current = ours.unwrap_or((f64::NEG_INFINITY, f64::NEG_INFINITY));
        let new = theirs.unwrap_or((plan.score.rho, plan.score.safety));
        let keep_serving = self.sess.s.if_unsatisfiable.is_none();
        // When the rest cannot be met: the predicted shortfall of each failing task, for the
        // summary's replan line (the task lines give the final ones).
        let mut best_effort = String::new();
        if plan.score.rho <= 0.0 && current.0 <= 0.0 {
            // Every task the best plan of the rest still fails, by name.
            let open: Vec<usize> = (0..self.m.operators.len())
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
                        task.name(&self.m),
                        takeover + x.start as f64 * dt,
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
            self.keep_serving(&why);
        }
        if !prefer(new, current, self.sess.s.traj.safety_margin) {
            self.kept_at = current.0;
            record.outcome = format!(
                "{best_effort}kept the current plan (predicted rho {:.3} >= the replan's {:.3})",
                current.0, new.0
            );
            self.sess
                .console
                .note(&format!("replan {}", record.outcome));
            self.replans.push(record);
            return None;
        }
        let (current, theirs_rho) = (current.0, new.0);
        let mut track = old.clone();
        track.splice(&self.m, p.k0, &p.served, &plan);
        let (new, was) = (track.sample(takeover), old.sample(takeover));
        let gap = (new.p - was.p).norm();
        let duration = join_time(
            gap,
            (new.v - was.v).norm(),
            min3(&self.m.vehicle.max_velocity),
            min3(&self.m.vehicle.max_acceleration),
        );
        self.version += 1;
        self.reference.send_replace(Reference::Plan {
            track: Arc::new(track.clone()),
            t0: self.t0,
            join: Some(Join::between(&was, &new, takeover, duration)),
            version: self.version,
        });
        let order: Vec<String> = track
            .schedule
            .iter()
            .filter(|x| x.start >= p.k0)
            .map(|x| x.task.name(&self.m).to_string())
            .collect();
        record.version = Some(self.version);
        record.outcome = format!(
            "{best_effort}took over at {takeover:.2} s (rest: {}), rest rho {:.3}, predicted rho {:.3} against {current:.3} flying on, planned in {ms:.0} ms, joined over {duration:.2} s from a {gap:.2} m gap",
            order.join(", "),
            plan.score.rho,
            theirs_rho
        );
        self.sess
            .console
            .event(&format!("replan {}", record.outcome));
        self.replans.push(record);
        self.track = Some(track);
        self.plan = Some(plan);
        self.log_plan(
            &self
                .replans
                .last()
                .map_or(String::new(), |r| r.trigger.clone()),
        );
        self.kept_at = f64::INFINITY;
        self.promised = None;
        None
    }

    /// The rest can no longer be satisfied, but the vehicle keeps clear: it flies on with the
    /// best effort (`--if-unsatisfiable continue`), and says so once.
    pub(super) fn keep_serving(&mut self, why: &str) {
        if !self.best_effort {
            self.best_effort = true;
            self.sess.console.warn(&format!(
                "the mission can no longer be satisfied ({why}); serving every worker as well as time allows (--if-unsatisfiable continue)"
            ));
        }
    }

    /// Site updates due at mission time `t` (timed, and from the updates port).
    pub(super) fn poll_updates(&mut self, t: f64) {
        while self.updates.front().is_some_and(|(at, _)| *at <= t) {
            let (_, u) = self.updates.pop_front().expect("checked non-empty");
            self.apply_update(u, t);
        }
        let mut lines = Vec::new();
        if let Some(rx) = self.updates_rx.as_mut() {
            while let Ok(l) = rx.try_recv() {
                lines.push(l);
            }
        }
        for line in lines {
            match Update::parse(&line) {
                Ok((_, u)) => self.apply_update(u, t),
                Err(e) => self
                    .sess
                    .console
                    .warn(&format!("update rejected: {e}: {}", line.trim())),
            }
        }
    }

    fn apply_update(&mut self, u: Update, t: f64) {
        let what = u.describe();
        let m2 = match self.m.apply(&u) {
            Ok(m2) => m2,
            Err(e) => {
                self.sess
                    .console
                    .warn(&format!("update rejected ({what}): {e}"));
                return;
            }
        };
        if let (Update::Operator { name, .. }, Some(live)) = (&u, self.live.as_ref()) {
            let q = self.m.operators.iter().position(|o| o.name == *name);
            let st = live.status();
            if q.is_some_and(|q| st.operators[q] == TaskState::Served) {
                self.sess
                    .console
                    .event(&format!("at {t:.2} s: {what}: served already; noted"));
                return;
            }
        }
        self.sess.console.event(&format!("at {t:.2} s: {what}"));
        self.sess.s.log.record(Record::Update(
            SiteUpdate {
                t,
                what: what.clone(),
                line: u.to_line(),
            },
            Box::new(m2.clone()),
        ));
        self.m = m2;
        if let Some(track) = self.track.as_mut() {
            track.retarget(&self.m);
        }
        // The prediction now is that of the current plan on the changed site.
        if let (Some(live), Some(track)) = (self.live.as_mut(), self.track.as_ref()) {
            let _ = live.rebuild(&self.m);
            self.predicted = live.predict(
                &track.trajectory,
                self.version,
                self.sess.s.monitor.recovery,
            );
        }
        let trigger = Trigger::Update(what);
        if self.pending.is_some() {
            self.retrigger = Some(trigger);
        } else {
            self.start_replan(trigger, t);
        }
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
pub(super) fn join_time(gap: f64, dv: f64, vmax: f64, amax: f64) -> f64 {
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
