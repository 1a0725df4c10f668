//! The flown trajectory, resampled on the mission's grid, and its exact score.

use crate::mission::{Enu, Mission};
use crate::spec::{self, Trajectory};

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
        let mut p = Vec::with_capacity(n + 1);
        let mut v = Vec::with_capacity(n + 1);
        let mut j = 0;
        for k in 0..=n {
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
        a.push(Enu::default());
        Trajectory { dt, p, v, a }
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
}
