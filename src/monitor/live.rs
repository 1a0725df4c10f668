//! Live robustness and the triggers that ask for a replan.
//!
//! Every position sample goes to the online monitor on the mission's grid (a telemetry
//! sample that passes `k T_s` pushes `p(k T_s)`, interpolated). From it: the robust
//! satisfaction interval of the mission so far, each operator's status, tools left, and the
//! **predicted** `rho` of "flown prefix + rest of the current plan", with the vehicle
//! returning to the plan from its error now: `p(t) = p_plan(t) + e_0 exp(-(t - t_0) / tau)`,
//! `tau` the recovery time constant (a vehicle 1 m off its setpoint does not jump back).
//!
//! Triggers, each with a documented default ([`MonitorSettings`]):
//! - the predicted `rho` is below a margin;
//! - the tracking error is above a tolerance for longer than a short time;
//! - the next task's box can no longer be reached by its planned start at full speed;
//! - the site changed (an operator or obstacle update; raised by the executor).

use crate::coord::Enu;
use crate::mission::{Box3, Mission};
use crate::spec::{Monitor, ScoreError, Status, Task, Trajectory};
use std::fmt;

/// How the flight is watched. Times are mission seconds.
#[derive(Clone, Debug, PartialEq)]
pub struct MonitorSettings {
    /// Replan when the predicted `rho` falls below this, m. Default 0.05.
    pub margin: f64,
    /// Replan when the tracking error stays above this, m... Default 0.35.
    pub tracking_tolerance: f64,
    /// ...for longer than this, s. Default 0.5.
    pub tracking_time: f64,
    /// Time constant of the vehicle's return to its setpoints, in predictions, s. Default 0.8.
    pub recovery: f64,
    /// At most one replan this often, s. Default 1.0.
    pub min_interval: f64,
    /// The new plan takes over this long after its trigger (replan time and latency), s.
    /// Default 0.3.
    pub lookahead: f64,
    /// The most wall time a replan spends searching the rest's schedule (re-timing it), s;
    /// the take-over lead covers it. 0 keeps the schedule the rest inherits. Default 0.08 (see
    /// docs/monitoring.md, "Re-timed").
    pub search_time: f64,
    /// Replan at all. Default true.
    pub replan: bool,
}

impl Default for MonitorSettings {
    fn default() -> Self {
        MonitorSettings {
            margin: 0.05,
            tracking_tolerance: 0.35,
            tracking_time: 0.5,
            recovery: 0.8,
            min_interval: 1.0,
            lookahead: 0.3,
            search_time: 0.08,
            replan: true,
        }
    }
}

/// A monitor setting out of range, named as its flag.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SettingsError {
    /// Not a number in 0..10000.
    #[error("--{flag} must be a number in 0..10000, not {value}")]
    OutOfRange {
        /// The flag, without its dashes.
        flag: &'static str,
        /// Its value.
        value: f64,
    },
    /// A look-ahead too short to replan in.
    #[error("--lookahead {0} s leaves no time to replan; use at least 0.05")]
    LookaheadTooShort(f64),
}

/// The flight's settings check reports in words; a monitor setting's message is its text.
impl MonitorSettings {
    /// Checks the numbers.
    ///
    /// # Errors
    /// The first setting out of range, named as its flag.
    pub fn validate(&self) -> Result<(), SettingsError> {
        for (flag, value) in [
            ("replan-margin", self.margin),
            ("tracking-tolerance", self.tracking_tolerance),
            ("tracking-time", self.tracking_time),
            ("recovery", self.recovery),
            ("replan-interval", self.min_interval),
            ("lookahead", self.lookahead),
            ("replan-search", self.search_time),
        ] {
            if !value.is_finite() || !(0.0..=1e4).contains(&value) {
                return Err(SettingsError::OutOfRange { flag, value });
            }
        }
        if self.lookahead < 0.05 {
            return Err(SettingsError::LookaheadTooShort(self.lookahead));
        }
        Ok(())
    }
}

/// Why a replan was asked for.
#[derive(Clone, Debug, PartialEq)]
pub enum Trigger {
    /// The predicted `rho` fell below the margin.
    Predicted {
        /// The prediction, m.
        rho: f64,
        /// The margin, m.
        margin: f64,
    },
    /// The tracking error stayed above the tolerance.
    Tracking {
        /// The error now, m.
        error: f64,
        /// For how long, s.
        seconds: f64,
    },
    /// The next task's box cannot be reached by its planned start.
    Window {
        /// The task, e.g. "handover ho2".
        task: String,
        /// Seconds needed at full speed.
        needs: f64,
        /// Seconds left.
        left: f64,
    },
}

impl Trigger {
    /// Whether `other` is the same kind of trigger: both of the prediction, both of the
    /// tracking error, or both of the same task's window.
    pub fn same_kind(&self, other: &Trigger) -> bool {
        match (self, other) {
            (Trigger::Window { task: a, .. }, Trigger::Window { task: b, .. }) => a == b,
            _ => std::mem::discriminant(self) == std::mem::discriminant(other),
        }
    }
}

impl fmt::Display for Trigger {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Trigger::Predicted { rho, margin } => {
                write!(f, "predicted rho {rho:.3} below the margin {margin:.3}")
            }
            Trigger::Tracking { error, seconds } => {
                write!(f, "tracking error {error:.2} m for {seconds:.1} s")
            }
            Trigger::Window { task, needs, left } => write!(
                f,
                "{task} cannot be reached in time ({needs:.1} s needed, {left:.1} s left)"
            ),
        }
    }
}

/// The live monitor of one flight.
#[derive(Clone, Debug)]
pub struct Live {
    m: Mission,
    monitor: Monitor,
    /// The plan's handover order, what the monitor scores on a site too large for the whole
    /// graph.
    orders: Vec<Vec<usize>>,
    /// The last prediction: the plan version it was of, samples since, and its value.
    last_prediction: Option<(u64, usize, Option<f64>)>,
    /// Grid samples pushed so far.
    grid: Vec<Enu>,
    last: Option<(f64, Enu, Enu)>,
    over_since: Option<f64>,
    /// The lowest prediction so far.
    pub min_predicted: f64,
    /// The tracking noise: `(time of the last update, mean square error)`.
    noise: (Option<f64>, f64),
}

/// Time constant of the learned tracking noise, s: long beside a gust or a trigger's
/// `tracking_time`, so that a vehicle pushed off its path for good stands out of it.
pub const NOISE_TIME: f64 = 10.0;

/// A tracking error counts as the vehicle off its path for good, not noise, when it is more
/// than this many times the learned noise.
pub const OFF_PATH: f64 = 3.0;

impl Live {
    /// A monitor for mission `m` before its first sample, flying a plan of handover order
    /// `order` (what it scores on a site too large for the whole graph, [`Monitor::new`]).
    ///
    /// # Errors
    /// A site too large even for the plan's order.
    pub fn new(m: &Mission, order: Vec<usize>) -> Result<Self, ScoreError> {
        let orders = vec![order];
        Ok(Live {
            m: m.clone(),
            monitor: Monitor::new(m, &orders)?,
            orders,
            last_prediction: None,
            grid: Vec::new(),
            last: None,
            over_since: None,
            min_predicted: f64::INFINITY,
            noise: (None, 0.0),
        })
    }

    /// The same flight watched against an updated mission (an operator moved, an obstacle
    /// changed, an operator handed over): the samples so far are fed again.
    ///
    /// # Errors
    /// Too many operators.
    pub fn rebuild(&mut self, m: &Mission) -> Result<(), ScoreError> {
        self.last_prediction = None;
        // An operator handed over from another vehicle: the plan's order no longer names
        // every operator, and the orders are the file's until the next plan says.
        if m.operators.len() != self.m.operators.len() {
            self.orders = vec![(0..m.operators.len()).collect()];
        }
        let mut monitor = Monitor::new(m, &self.orders)?;
        for p in &self.grid {
            monitor.push(*p);
        }
        self.monitor = monitor;
        self.m = m.clone();
        Ok(())
    }

    /// Telemetry at mission time `t`: pushes every grid sample up to `t`. Returns how many.
    pub fn push(&mut self, t: f64, p: Enu, v: Enu) -> usize {
        let dt = self.m.timing.sample_time;
        let mut pushed = 0;
        while self.grid.len() <= self.m.timing.n {
            let tk = self.grid.len() as f64 * dt;
            if tk > t {
                break;
            }
            let pk = match self.last {
                Some((t0, p0, _)) if t > t0 && tk >= t0 => p0 + (p - p0) * ((tk - t0) / (t - t0)),
                _ => p,
            };
            self.grid.push(pk);
            self.monitor.push(pk);
            pushed += 1;
        }
        self.last = Some((t, p, v));
        pushed
    }

    /// Grid samples seen (the next sample's index).
    pub fn samples(&self) -> usize {
        self.grid.len()
    }

    /// The robust satisfaction interval so far.
    pub fn interval(&self) -> (f64, f64) {
        if self.grid.is_empty() {
            return (f64::NEG_INFINITY, f64::INFINITY);
        }
        self.monitor.interval()
    }

    /// Operators served, in progress, pending; tools left.
    pub fn status(&self) -> Status {
        self.monitor.status(None)
    }

    /// The state at mission time `t1 >= now` predicted by the recovery model: the plan plus
    /// the error now, decaying with time constant `tau`.
    pub fn predicted_state(&self, plan: &Trajectory, t1: f64, tau: f64) -> Option<(Enu, Enu)> {
        let (t, p, v) = self.last?;
        let (pp, pv) = at(plan, t);
        let (qp, qv) = at(plan, t1);
        let w = (-(t1 - t).max(0.0) / tau.max(1e-3)).exp();
        Some((qp + (p - pp) * w, qv + (v - pv) * w))
    }

    /// The predicted `rho` of the flown prefix and the rest of `plan` (the whole mission's
    /// trajectory from sample 0), the vehicle returning to the plan with time constant `tau`.
    ///
    /// On a large site a prediction is made every [`Monitor::prediction_stride`] samples of
    /// the same plan `version`, and the last one is returned in between; a new version is
    /// always predicted.
    pub fn predict(&mut self, plan: &Trajectory, version: u64, tau: f64) -> Option<f64> {
        let stride = self.monitor.prediction_stride();
        if let Some((v, age, last)) = &mut self.last_prediction {
            if *v == version && *age + 1 < stride {
                *age += 1;
                return *last;
            }
        }
        let r = self.predict_parts(plan, tau).map(|x| x.0);
        self.last_prediction = Some((version, 0, r));
        if let Some(r) = r {
            self.min_predicted = self.min_predicted.min(r);
        }
        r
    }

    /// How the monitor scores: exact, or a bound over the plan's handover order.
    pub fn method(&self) -> crate::spec::Method {
        self.monitor.method()
    }

    /// As [`Live::predict`], with the predicted safety margin: `(rho, S)`.
    pub fn predict_parts(&self, plan: &Trajectory, tau: f64) -> Option<(f64, f64)> {
        let (t, p, _) = self.last?;
        let k0 = self.grid.len();
        let n = self.m.timing.n;
        if k0 > n || plan.len() != n + 1 {
            return None;
        }
        let e0 = p - at(plan, t).0;
        let dt = self.m.timing.sample_time;
        let rest: Vec<Enu> = (k0..=n)
            .map(|k| plan.p[k] + e0 * (-((k as f64 * dt - t).max(0.0)) / tau.max(1e-3)).exp())
            .collect();
        self.monitor.predict_parts(&rest).ok()
    }

    /// How many samples, up to now, the flown trajectory has been inside `b` without a break.
    pub fn inside_for(&self, b: &Box3) -> usize {
        self.grid
            .iter()
            .rev()
            .take_while(|p| b.robustness(**p) > 0.0)
            .count()
    }

    /// The tracking error's learned noise: the root mean square of the error over the last
    /// [`NOISE_TIME`] seconds or so (an exponential average), m.
    pub fn noise(&self) -> f64 {
        self.noise.1.sqrt()
    }

    /// The triggers that fire now (tracking error `error` against the plan, `next`: the next
    /// task not started, with its planned start sample).
    ///
    /// A tracking error is a reason only when it matters: above the tolerance for
    /// `tracking_time`, and either the prediction is threatened (`threatened`: it fell below
    /// what the plan promised) or the error is more than [`OFF_PATH`] times the noise learned
    /// in this flight (off the path for good, not a wandering estimate).
    pub fn check(
        &mut self,
        s: &MonitorSettings,
        predicted: Option<f64>,
        threatened: bool,
        error: f64,
        next: Option<(Task, usize)>,
    ) -> Option<Trigger> {
        let (t, p, _) = self.last?;
        // The noise learns from every sample, the error above the tolerance included (it
        // weighs little against the seconds behind it).
        let w = match self.noise.0 {
            Some(t0) => 1.0 - (-(t - t0).max(0.0) / NOISE_TIME).exp(),
            None => 1.0,
        };
        let (learned, noise) = (self.noise.0.is_some(), self.noise());
        self.noise = (Some(t), self.noise.1 + w * (error * error - self.noise.1));
        let off_for_good = learned && error > OFF_PATH * noise;
        if error > s.tracking_tolerance && (threatened || off_for_good) {
            let since = *self.over_since.get_or_insert(t);
            if t - since >= s.tracking_time {
                return Some(Trigger::Tracking {
                    error,
                    seconds: t - since,
                });
            }
        } else {
            self.over_since = None;
        }
        if let Some(rho) = predicted {
            if rho < s.margin {
                return Some(Trigger::Predicted {
                    rho,
                    margin: s.margin,
                });
            }
        }
        // A task of another site (a plan not yet retargeted after an update) has no window.
        if let Some((task, start)) = next.filter(|(t, _)| t.is_of(&self.m)) {
            let left = start as f64 * self.m.timing.sample_time - t;
            let target = task.region(&self.m);
            let d = target.nearest_point(p) - p;
            let v = &self.m.vehicle.max_velocity;
            let needs = (d.x.abs() / v[0])
                .max(d.y.abs() / v[1])
                .max(d.z.abs() / v[2]);
            if left > 0.0 && needs > left {
                return Some(Trigger::Window {
                    task: format!("{} {}", task.kind(), task.name(&self.m)),
                    needs,
                    left,
                });
            }
        }
        None
    }
}

/// Position and velocity of `traj` at time `t` (the vehicle model between samples).
fn at(traj: &Trajectory, t: f64) -> (Enu, Enu) {
    let (p, v, _) = traj.at(t);
    (p, v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triggers_of_one_kind_are_told_apart_only_by_their_task() {
        let w = |task: &str| Trigger::Window {
            task: task.into(),
            needs: 2.0,
            left: 1.0,
        };
        let p = |rho| Trigger::Predicted { rho, margin: 0.05 };
        assert!(p(0.01).same_kind(&p(-0.2)));
        assert!(w("handover ho1").same_kind(&w("handover ho1")));
        assert!(!w("handover ho1").same_kind(&w("handover ho2")));
        assert!(!p(0.01).same_kind(&w("handover ho1")));
        let tr = Trigger::Tracking {
            error: 0.4,
            seconds: 1.0,
        };
        assert!(!tr.same_kind(&p(0.0)));
    }

    #[test]
    fn a_setting_out_of_range_is_named_as_its_flag() {
        assert_eq!(MonitorSettings::default().validate(), Ok(()));
        let s = MonitorSettings {
            recovery: f64::NAN,
            ..MonitorSettings::default()
        };
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "--recovery must be a number in 0..10000, not NaN"
        );
        let s = MonitorSettings {
            lookahead: 0.01,
            ..MonitorSettings::default()
        };
        let e = s.validate().unwrap_err();
        assert_eq!(e, SettingsError::LookaheadTooShort(0.01));
        assert_eq!(
            e.to_string(),
            "--lookahead 0.01 s leaves no time to replan; use at least 0.05"
        );
    }

    fn setup() -> (Mission, Trajectory) {
        let m = crate::mission::load(std::path::Path::new("missions/mockup.toml")).unwrap();
        let plan = crate::traj::plan_guess(&m, &crate::traj::TrajSettings::default()).unwrap();
        (m, plan.trajectory)
    }

    #[test]
    fn on_plan_the_prediction_is_the_plans_rho_and_nothing_triggers() {
        let (m, plan) = setup();
        let rho = crate::spec::score(&m, &plan.p).unwrap().rho;
        let mut live = Live::new(&m, vec![0, 1]).unwrap();
        let s = MonitorSettings::default();
        // Telemetry at 50 Hz along the plan for 10 s.
        for i in 0..=500 {
            let t = i as f64 * 0.02;
            let (p, v) = at(&plan, t);
            live.push(t, p, v);
            if i % 10 == 0 {
                let pred = live.predict(&plan, 0, s.recovery).unwrap();
                assert!((pred - rho).abs() < 1e-6, "at {t}: {pred} vs {rho}");
                assert_eq!(live.check(&s, Some(pred), false, 0.0, None), None);
            }
        }
        assert_eq!(live.samples(), 201);
        let (lo, hi) = live.interval();
        assert!(lo <= rho && rho <= hi);
    }

    #[test]
    fn an_offset_lowers_the_prediction_and_a_lasting_error_triggers() {
        let (m, plan) = setup();
        let mut live = Live::new(&m, vec![0, 1]).unwrap();
        let s = MonitorSettings::default();
        let rho = crate::spec::score(&m, &plan.p).unwrap().rho;
        let mut fired = None;
        let mut lowest = f64::INFINITY;
        for i in 0..=150 {
            let t = i as f64 * 0.02;
            let (p, v) = at(&plan, t);
            // Pushed 0.6 m sideways (+y) from 2 s on.
            let off = if t >= 2.0 {
                Enu::new(0.0, 0.6, 0.0)
            } else {
                Enu::default()
            };
            live.push(t, p + off, v);
            let pred = live.predict(&plan, 0, s.recovery).unwrap();
            assert!(pred <= rho + 1e-9);
            lowest = lowest.min(pred);
            if let Some(tr) = live.check(&s, None, false, off.norm(), None) {
                fired.get_or_insert((t, tr));
            }
        }
        assert!(
            lowest < rho - 0.01,
            "the offset costs robustness: {lowest} vs {rho}"
        );
        let (t, tr) = fired.expect("a trigger");
        assert!((2.5..2.55).contains(&t), "{t}");
        assert!(matches!(tr, Trigger::Tracking { .. }), "{tr}");
        // The state predicted 0.8 s ahead has a third of the error left (e^-1).
        let (p1, _) = live.predicted_state(&plan, 3.8, 0.8).unwrap();
        let (q1, _) = at(&plan, 3.8);
        assert!(((p1 - q1).y - 0.6 / std::f64::consts::E).abs() < 1e-9);
    }

    #[test]
    fn a_wandering_estimate_is_noise_unless_it_threatens_the_mission() {
        let (m, plan) = setup();
        let s = MonitorSettings::default();
        let run = |threatened: bool| {
            let mut live = Live::new(&m, vec![0, 1]).unwrap();
            let mut fired = None;
            for i in 0..=500 {
                let t = i as f64 * 0.02;
                let (p, v) = at(&plan, t);
                live.push(t, p, v);
                // 0.4-0.6 m of error from the start, slowly wandering (PX4 SIH's estimate).
                let error = 0.5 + 0.1 * (t * 0.7).sin();
                if let Some(tr) = live.check(&s, None, threatened, error, None) {
                    fired.get_or_insert((t, tr));
                }
            }
            (fired, live.noise())
        };
        let (quiet, noise) = run(false);
        assert_eq!(quiet, None, "noise alone is no reason to replan");
        assert!((0.4..0.6).contains(&noise), "learned noise {noise}");
        let (fired, _) = run(true);
        assert!(
            matches!(fired, Some((_, Trigger::Tracking { .. }))),
            "{fired:?}"
        );
    }

    #[test]
    fn a_box_out_of_reach_by_its_start_triggers() {
        let (m, plan) = setup();
        let mut live = Live::new(&m, vec![0, 1]).unwrap();
        let (p, v) = at(&plan, 0.0);
        live.push(0.0, p, v);
        // ho2's handover box is ~2 m from the start; due in 1 s at 1.1 m/s: out of reach.
        let tr = live
            .check(
                &MonitorSettings::default(),
                None,
                false,
                0.0,
                Some((Task::Handover(1), 20)),
            )
            .unwrap();
        assert!(
            tr.to_string()
                .starts_with("handover ho2 cannot be reached in time"),
            "{tr}"
        );
        // Due in 10 s: fine.
        assert_eq!(
            live.check(
                &MonitorSettings::default(),
                None,
                false,
                0.0,
                Some((Task::Handover(1), 200))
            ),
            None
        );
    }
}
