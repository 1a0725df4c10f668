//! The flown trajectory, resampled on the mission's grid, and its exact score; or, for a
//! flight that stopped before the horizon, the flown part alone and what the online monitor
//! ([`spec::Monitor`]) says of the whole mission from it.

use crate::coord::Enu;
use crate::mission::Mission;
use crate::spec::{self, TaskState, Trajectory};

/// Telemetry samples in mission time, in arrival order.
#[derive(Clone, Debug, Default)]
pub struct Flown {
    t: Vec<f64>,
    p: Vec<Enu>,
    v: Vec<Enu>,
}

/// The flown trajectory's exact score.
#[derive(Clone, Debug)]
pub struct FlownScore {
    /// The resampled trajectory.
    pub trajectory: Trajectory,
    /// The exact mission robustness and its schedule.
    pub score: spec::Score,
    /// Energy `E` of the resampled trajectory.
    pub energy: f64,
    /// Mission time of the last telemetry sample, s (the rows after it hold that sample).
    pub covered: f64,
}

impl FlownScore {
    /// The schedule, one line per task: kind, name, mission time, robustness.
    pub fn task_lines(&self, m: &Mission) -> Vec<String> {
        self.score
            .schedule
            .iter()
            .map(|s| {
                format!(
                    "  {:<8} {:<10} at {:6.2} s  robustness {:+.3}",
                    s.task.kind(),
                    s.task.name(m),
                    s.start as f64 * m.timing.sample_time,
                    s.value
                )
            })
            .collect()
    }
}

/// The part of a mission that was flown, when the flight stopped before the horizon: only the
/// grid samples that lie within the telemetry, nothing made up after the last one.
#[derive(Clone, Debug)]
pub struct FlownPrefix {
    /// The grid samples `k T_s`, `k = 0..=K`, up to the last telemetry sample (`K < N`): the
    /// first `K + 1` rows of [`Flown::resample`], except that the last row's acceleration is 0
    /// (the velocity after it is not known).
    pub trajectory: Trajectory,
    /// The robust satisfaction interval `[lo, hi]` of the mission over these samples
    /// ([`spec::Monitor::interval`]): whatever follows them, the mission's `rho` lies in it.
    /// `lo` is `-inf` (an unflown sample may still leave the workspace).
    pub interval: (f64, f64),
    /// Energy of the flown part, `sum_{k<K} ||a_k||^2 T_s`.
    pub energy: f64,
    /// Mission time of the last telemetry sample, s.
    pub covered: f64,
    /// Each operator's task at the last flown sample, with the mission time since when it has
    /// been served (`None` unless served).
    pub operators: Vec<(TaskState, Option<f64>)>,
    /// Tools on board at the last flown sample.
    pub tools_left: usize,
}

impl FlownPrefix {
    /// Mission time of the last flown grid sample, s.
    pub fn end(&self) -> f64 {
        self.trajectory.len().saturating_sub(1) as f64 * self.trajectory.dt
    }

    /// What a summary says of a flight that stopped before the horizon: each operator as the
    /// online monitor saw them at the end, the tools on board, the energy of the flown part
    /// and the robust satisfaction interval; the last line is `rho in [lo, hi] (flown ...)`.
    /// Nothing is said of what was not flown.
    pub fn lines(&self, m: &Mission) -> Vec<String> {
        let end = self.end();
        let mut out = vec![format!(
            "tasks at {end:.2} s, as the online monitor sees them:"
        )];
        for (q, (state, since)) in self.operators.iter().enumerate() {
            let task = spec::Task::Handover(q);
            let what = match (state, since) {
                (TaskState::Served, Some(t)) => format!("served by {t:.2} s"),
                (TaskState::Served, None) => "served".to_string(),
                (TaskState::InProgress, _) => "in its handover box".to_string(),
                (TaskState::Pending, _) => "pending".to_string(),
            };
            out.push(format!("  {:<8} {:<10} {what}", task.kind(), task.name(m)));
        }
        out.push(format!("  tools on board: {}", self.tools_left));
        out.push(format!(
            "flown energy E = {:.2} over 0–{end:.2} s",
            self.energy
        ));
        let (lo, hi) = self.interval;
        out.push(format!(
            "robust satisfaction interval of the mission over the flown part: whatever follows, rho lies in it{}",
            if lo == f64::NEG_INFINITY {
                " (no lower end: what was not flown could still fail)"
            } else {
                ""
            }
        ));
        out.push(format!(
            "rho in [{lo:.4}, {hi:.4}] (flown 0–{end:.2} s of {:.2} s)",
            m.timing.horizon
        ));
        out
    }
}

impl Flown {
    /// Adds a sample at mission time `t`; samples older than the last are ignored.
    pub fn push(&mut self, t: f64, p: Enu, v: Enu) {
        if self.t.last().is_some_and(|l| t <= *l) || !t.is_finite() {
            return;
        }
        self.t.push(t);
        self.p.push(p);
        self.v.push(v);
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The last sample (mission time, position, velocity).
    pub fn last(&self) -> Option<(f64, Enu, Enu)> {
        let i = self.t.len().checked_sub(1)?;
        Some((self.t[i], self.p[i], self.v[i]))
    }

    /// The trajectory on the grid `k T_s`, `k = 0..=n`: linear interpolation between
    /// samples, the first sample before the first, the last after the last (at rest).
    pub fn resample(&self, dt: f64, n: usize) -> Trajectory {
        self.rows(dt, n + 1)
    }

    /// How many grid samples `k T_s` lie within the telemetry (at or before its last sample),
    /// at most `n + 1`.
    pub fn flown_rows(&self, dt: f64, n: usize) -> usize {
        match self.t.last() {
            Some(&t) if t >= 0.0 => (((t / dt) + 1e-9).floor() as usize + 1).min(n + 1),
            _ => 0,
        }
    }

    /// Whether the telemetry reaches the horizon of mission `m`: every grid sample lies within
    /// it, and nothing of [`Flown::resample`] is held after the last sample.
    pub fn covers(&self, m: &Mission) -> bool {
        self.flown_rows(m.timing.sample_time, m.timing.n) == m.timing.n + 1
    }

    /// The flown part on the grid: the rows of [`Flown::resample`] up to the last telemetry
    /// sample, none after it.
    pub fn prefix(&self, dt: f64, n: usize) -> Trajectory {
        self.rows(dt, self.flown_rows(dt, n))
    }

    /// The first `count` grid rows; rows after the last sample hold it, at rest.
    fn rows(&self, dt: f64, count: usize) -> Trajectory {
        let mut p = Vec::with_capacity(count);
        let mut v = Vec::with_capacity(count);
        let mut j = 0;
        for k in 0..count {
            let t = k as f64 * dt;
            if self.t.is_empty() {
                p.push(Enu::default());
                v.push(Enu::default());
                continue;
            }
            while j + 1 < self.t.len() && self.t[j + 1] <= t {
                j += 1;
            }
            let last = self.t.len() - 1;
            if t <= self.t[0] {
                p.push(self.p[0]);
                v.push(self.v[0]);
            } else if j == last {
                p.push(self.p[last]);
                v.push(if t - self.t[last] <= dt {
                    self.v[last]
                } else {
                    Enu::default()
                });
            } else {
                let w = (t - self.t[j]) / (self.t[j + 1] - self.t[j]);
                p.push(self.p[j] + (self.p[j + 1] - self.p[j]) * w);
                v.push(self.v[j] + (self.v[j + 1] - self.v[j]) * w);
            }
        }
        let mut a: Vec<Enu> = v.windows(2).map(|w| (w[1] - w[0]) * (1.0 / dt)).collect();
        if count > 0 {
            a.push(Enu::default());
        }
        Trajectory { dt, p, v, a }
    }

    /// The flown part of mission `m` ([`Flown::prefix`]) fed to the online monitor: the robust
    /// satisfaction interval of the mission over it and each operator's task at its end.
    ///
    /// # Errors
    /// The mission cannot be monitored (too many operators).
    pub fn score_prefix(&self, m: &Mission) -> Result<FlownPrefix, spec::ScoreError> {
        let dt = m.timing.sample_time;
        let trajectory = self.prefix(dt, m.timing.n);
        let mut monitor = spec::Monitor::new(m, &spec::orders_flown(m, &trajectory.p))?;
        let mut since: Vec<Option<f64>> = vec![None; m.operators.len()];
        let mut status = monitor.status(None);
        for (k, p) in trajectory.p.iter().enumerate() {
            monitor.push(*p);
            status = monitor.status(None);
            for (s, st) in since.iter_mut().zip(&status.operators) {
                *s = match st {
                    TaskState::Served => s.or(Some(k as f64 * dt)),
                    _ => None,
                };
            }
        }
        let interval = if monitor.is_empty() {
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            monitor.interval()
        };
        Ok(FlownPrefix {
            energy: trajectory.energy(),
            interval,
            covered: self.t.last().copied().unwrap_or(0.0),
            operators: status.operators.iter().copied().zip(since).collect(),
            tools_left: status.tools_left,
            trajectory,
        })
    }

    /// The flown trajectory of mission `m` and its exact score.
    ///
    /// # Errors
    /// The mission cannot be scored (too many operators).
    pub fn score(&self, m: &Mission) -> Result<FlownScore, spec::ScoreError> {
        let trajectory = self.resample(m.timing.sample_time, m.timing.n);
        let score = spec::score(m, &trajectory.p)?;
        Ok(FlownScore {
            energy: trajectory.energy(),
            score,
            trajectory,
            covered: self.t.last().copied().unwrap_or(0.0),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resamples_telemetry_onto_the_mission_grid() {
        let mut f = Flown::default();
        // 0.02 s telemetry of x = t, vx = 1, starting a little after mission time 0.
        for i in 1..=60 {
            let t = i as f64 * 0.02 - 0.01;
            f.push(t, Enu::new(t, 0.0, 1.0), Enu::new(1.0, 0.0, 0.0));
        }
        f.push(0.5, Enu::default(), Enu::default()); // out of order: ignored
        let tr = f.resample(0.05, 30);
        assert_eq!(tr.len(), 31);
        assert_eq!(tr.p[0].x, 0.01, "before the first sample: the first sample");
        assert!((tr.p[10].x - 0.5).abs() < 1e-12);
        assert!((tr.v[10].x - 1.0).abs() < 1e-12);
        assert!(
            tr.a[10].x.abs() < 1e-9,
            "constant velocity: no acceleration"
        );
        // After the last sample (t = 1.19): its position, at rest.
        assert!((tr.p[30].x - 1.19).abs() < 1e-12);
        assert_eq!(tr.v[30], Enu::default());
        assert_eq!(tr.a[30], Enu::default());
    }

    #[test]
    fn the_plan_flown_exactly_scores_as_the_plan() {
        let m = crate::mission::load(std::path::Path::new("missions/mockup.toml")).unwrap();
        let plan = crate::traj::plan_guess(&m, &crate::traj::TrajSettings::default()).unwrap();
        let mut f = Flown::default();
        let tr = &plan.trajectory;
        for k in 0..tr.len() {
            f.push(k as f64 * tr.dt, tr.p[k], tr.v[k]);
        }
        let s = f.score(&m).unwrap();
        assert!((s.score.rho - plan.score.rho).abs() < 1e-12);
        assert_eq!(s.trajectory.p, tr.p);
    }

    #[test]
    fn a_flight_cut_short_is_scored_only_as_far_as_it_went() {
        let m = crate::mission::load(std::path::Path::new("missions/mockup.toml")).unwrap();
        let plan = crate::traj::plan_guess(&m, &crate::traj::TrajSettings::default()).unwrap();
        let tr = &plan.trajectory;
        let (dt, n) = (m.timing.sample_time, m.timing.n);
        // The plan flown exactly up to 9.20 s (sample 184), then nothing.
        let cut = 184;
        let mut f = Flown::default();
        for k in 0..=cut {
            f.push(k as f64 * dt, tr.p[k], tr.v[k]);
        }
        assert!(!f.covers(&m));
        let pre = f.score_prefix(&m).unwrap();
        assert_eq!(
            pre.trajectory.len(),
            cut + 1,
            "no row after the last sample"
        );
        assert!((pre.end() - 9.2).abs() < 1e-9);
        assert_eq!(pre.trajectory.p[..], tr.p[..=cut]);
        let padded = f.resample(dt, n);
        assert_eq!(pre.trajectory.a[..cut], padded.a[..cut]);
        assert_eq!(pre.trajectory.a[cut], Enu::default());
        let e: f64 = tr.a[..cut].iter().map(|a| a.norm().powi(2)).sum::<f64>() * dt;
        assert!((pre.energy - e).abs() < 1e-9, "{} vs {e}", pre.energy);
        // The plan is one continuation of the flown part: its rho lies in the interval.
        let (lo, hi) = pre.interval;
        assert_eq!(lo, f64::NEG_INFINITY);
        assert!(plan.score.rho <= hi, "{} > {hi}", plan.score.rho);
        // Served tasks were served by the cut; the plan's first handover ends before it.
        for (state, since) in &pre.operators {
            assert_eq!(since.is_some(), *state == TaskState::Served);
            assert!(since.is_none_or(|t| t <= pre.end()));
        }
        let first = &plan.score.schedule[0];
        assert!(first.start + first.task.dwell(&m) <= cut, "{first:?}");
        let spec::Task::Handover(q) = first.task else {
            panic!("{first:?}")
        };
        assert_eq!(pre.operators[q].0, TaskState::Served);
        // Flown on to the horizon: complete, and the exact score.
        for k in cut + 1..=n {
            f.push(k as f64 * dt, tr.p[k], tr.v[k]);
        }
        assert!(f.covers(&m));
        assert_eq!(f.prefix(dt, n), f.resample(dt, n));
        assert!((f.score(&m).unwrap().score.rho - plan.score.rho).abs() < 1e-12);
    }

    #[test]
    fn nothing_before_mission_time_0_is_no_flown_row() {
        let mut f = Flown::default();
        f.push(-0.03, Enu::default(), Enu::default());
        assert_eq!(f.flown_rows(0.05, 460), 0);
        assert!(f.prefix(0.05, 460).is_empty());
        f.push(0.0, Enu::default(), Enu::default());
        assert_eq!(f.flown_rows(0.05, 460), 1);
        f.push(0.049, Enu::default(), Enu::default());
        assert_eq!(f.flown_rows(0.05, 460), 1);
    }
}
