//! What the vehicle is asked to fly, as pure functions of mission time: the plan's
//! trajectory (and the heading rule), a straight transit, a hold.
//!
//! Between samples the plan is the vehicle model of docs/semantics.md with zero-order-hold
//! acceleration: for `t = k T_s + tau`, `p(t) = p_k + tau v_k + tau^2/2 a_k`,
//! `v(t) = v_k + tau a_k`, `a(t) = a_k`, so position, velocity and acceleration setpoints
//! agree with each other and with the optimizer's model.

use crate::coord::Enu;
use crate::mission::Mission;
use crate::traj::{Plan, Task, Trajectory};

/// Position, velocity and acceleration, mission frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    /// Position, m.
    pub p: Enu,
    /// Velocity, m/s.
    pub v: Enu,
    /// Acceleration, m/s².
    pub a: Enu,
}

/// The sample of `traj` at time `t` (the vehicle model between samples:
/// [`Trajectory::at`]).
pub fn along(traj: &Trajectory, t: f64) -> Sample {
    let (p, v, a) = traj.at(t);
    Sample { p, v, a }
}

/// A task of the flight's schedule, in the whole mission's indices.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Planned {
    /// The task.
    pub task: Task,
    /// First sample of its dwell.
    pub start: usize,
    /// Its dwell, samples.
    pub dwell: usize,
}

/// The plan being flown: the trajectory over the whole mission (samples `0..=N`, replans
/// spliced in) and its schedule.
#[derive(Clone, Debug)]
pub struct Track {
    /// The trajectory, mission frame, from mission time 0.
    pub trajectory: Trajectory,
    /// The tasks in order.
    pub schedule: Vec<Planned>,
    /// Where each operator is, to face them during a handover (`None`: no position known).
    faces: Vec<Option<Enu>>,
}

/// Speed above which the vehicle faces where it goes, m/s.
const MOVING: f64 = 0.3;

impl Track {
    /// The track of a plan of the whole mission.
    pub fn new(m: &Mission, plan: &Plan) -> Self {
        let schedule = plan
            .score
            .schedule
            .iter()
            .map(|s| Planned {
                task: s.task,
                start: s.start,
                dwell: s.task.dwell(m),
            })
            .collect();
        let mut t = Track {
            trajectory: plan.trajectory.clone(),
            schedule,
            faces: Vec::new(),
        };
        t.retarget(m);
        t
    }

    /// Faces the operators of `m` (after a site update).
    pub fn retarget(&mut self, m: &Mission) {
        self.faces = m
            .operators
            .iter()
            .map(|o| o.position.or(o.body.map(|b| b.center())))
            .collect();
    }

    /// The sample at mission time `t`.
    pub fn sample(&self, t: f64) -> Sample {
        along(&self.trajectory, t)
    }

    /// The heading (ENU yaw) at mission time `t`: facing the operator during a handover,
    /// facing the direction of travel while moving (the seed's heading rule), and otherwise
    /// the heading held so far (`last`).
    pub fn yaw(&self, t: f64, s: &Sample, last: f64) -> f64 {
        let k = (t / self.trajectory.dt).floor().max(0.0) as usize;
        for p in &self.schedule {
            if let Task::Handover(q) = p.task {
                if (p.start..p.start + p.dwell).contains(&k) {
                    if let Some(o) = self.faces.get(q).copied().flatten() {
                        let d = o - s.p;
                        if d.x.hypot(d.y) > 0.05 {
                            return d.y.atan2(d.x);
                        }
                    }
                }
            }
        }
        heading_of(s.v, last)
    }

    /// What the schedule has done by sample `k0`: operators served, tools on board.
    pub fn progress(&self, m: &Mission, k0: usize) -> (Vec<bool>, usize) {
        let mut served = vec![false; m.operators.len()];
        let mut tools = m.vehicle.tools_at_start;
        for p in self.schedule.iter().filter(|p| p.start + p.dwell <= k0) {
            match p.task {
                Task::Handover(q) => {
                    served[q] = true;
                    tools = tools.saturating_sub(1);
                }
                Task::Refill(_) => tools = m.vehicle.capacity,
                Task::End(_) => {}
            }
        }
        (served, tools)
    }

    /// The next task not finished by sample `k`.
    pub fn next_task(&self, k: usize) -> Option<Planned> {
        self.schedule
            .iter()
            .copied()
            .find(|p| p.start + p.dwell > k)
    }

    /// Samples `from..until` as `other` has them (a replan spliced in at `from` that takes
    /// over only at `until`: the current plan flies on until then).
    pub fn keep_until(&mut self, from: usize, until: usize, other: &Track) {
        let (t, o) = (&mut self.trajectory, &other.trajectory);
        let end = until.min(t.p.len()).min(o.p.len());
        for k in from..end {
            t.p[k] = o.p[k];
            t.v[k] = o.v[k];
            t.a[k] = o.a[k];
        }
    }

    /// Splices in a replan of the remaining mission that starts at sample `k0`. `served` is
    /// what was done by `k0`: the replan's operator `i` is the `i`-th operator not served.
    pub fn splice(&mut self, m: &Mission, k0: usize, served: &[bool], replan: &Plan) {
        let keep = k0.min(self.trajectory.len());
        let t = &mut self.trajectory;
        t.p.truncate(keep);
        t.v.truncate(keep);
        t.a.truncate(keep);
        t.p.extend_from_slice(&replan.trajectory.p);
        t.v.extend_from_slice(&replan.trajectory.v);
        t.a.extend_from_slice(&replan.trajectory.a);
        let on_site = site_numbering(m, served);
        self.schedule.retain(|p| p.start + p.dwell <= k0);
        for s in &replan.score.schedule {
            let task = on_site(s.task);
            self.schedule.push(Planned {
                task,
                start: k0 + s.start,
                dwell: task.dwell(m),
            });
        }
    }
}

/// A plan of the rest's tasks in the numbering of site `m`: the rest's operator `i` is the
/// `i`-th of `m`'s operators not `served`.
pub fn site_numbering(m: &Mission, served: &[bool]) -> impl Fn(Task) -> Task {
    let open: Vec<usize> = (0..m.operators.len())
        .filter(|q| !served.get(*q).copied().unwrap_or(false))
        .collect();
    move |task| match task {
        Task::Handover(i) => Task::Handover(open[i]),
        other => other,
    }
}

/// Facing the velocity when moving faster than 0.3 m/s horizontally, else `last`.
pub fn heading_of(v: Enu, last: f64) -> f64 {
    if v.x.hypot(v.y) > MOVING {
        v.y.atan2(v.x)
    } else {
        last
    }
}

/// A straight transit from `from` to `to`, rest to rest, with a trapezoidal speed profile
/// (`vmax`, `amax` along the line).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Line {
    /// Start, mission frame.
    pub from: Enu,
    /// End.
    pub to: Enu,
    /// Cruise speed, m/s.
    pub vmax: f64,
    /// Acceleration, m/s².
    pub amax: f64,
}

impl Line {
    fn profile(&self) -> (f64, f64, f64) {
        let d = (self.to - self.from).norm();
        // Accelerate for ta, cruise for tc.
        let ta = (self.vmax / self.amax).min((d / self.amax).sqrt());
        let peak = self.amax * ta;
        let tc = if peak > 0.0 {
            (d - peak * ta) / peak
        } else {
            0.0
        };
        (d, ta, tc.max(0.0))
    }

    /// How long the transit takes, s.
    pub fn duration(&self) -> f64 {
        let (_, ta, tc) = self.profile();
        2.0 * ta + tc
    }

    /// The sample at `t` s after the start.
    pub fn at(&self, t: f64) -> Sample {
        let (d, ta, tc) = self.profile();
        if d < 1e-9 {
            return Sample {
                p: self.to,
                ..Sample::default()
            };
        }
        let u = (self.to - self.from) * (1.0 / d);
        let a = self.amax;
        let t = t.clamp(0.0, 2.0 * ta + tc);
        let (s, v, acc) = if t < ta {
            (0.5 * a * t * t, a * t, a)
        } else if t < ta + tc {
            (0.5 * a * ta * ta + a * ta * (t - ta), a * ta, 0.0)
        } else {
            let r = 2.0 * ta + tc - t;
            (d - 0.5 * a * r * r, a * r, if r > 0.0 { -a } else { 0.0 })
        };
        Sample {
            p: self.from + u * s,
            v: u * v,
            a: u * acc,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn between_samples_the_setpoint_follows_the_vehicle_model() {
        let traj = Trajectory::integrate(
            Enu::new(0.0, 0.0, 1.0),
            0.1,
            &[Enu::new(1.0, 0.0, 0.0), Enu::new(-1.0, 0.0, 0.0)],
        );
        let s = along(&traj, 0.05);
        assert!((s.p.x - 0.5 * 0.05 * 0.05).abs() < 1e-12);
        assert!((s.v.x - 0.05).abs() < 1e-12);
        // At a sample: exactly the sample.
        let s = along(&traj, 0.1);
        assert!((s.p.x - traj.p[1].x).abs() < 1e-12 && (s.v.x - traj.v[1].x).abs() < 1e-12);
        // After the end: the last point, at rest.
        let s = along(&traj, 5.0);
        assert_eq!((s.p, s.v, s.a), (traj.p[2], Enu::default(), Enu::default()));
    }

    #[test]
    fn a_transit_is_rest_to_rest_within_its_limits() {
        let l = Line {
            from: Enu::new(0.0, 0.0, 1.0),
            to: Enu::new(3.0, 4.0, 1.0),
            vmax: 0.5,
            amax: 0.5,
        };
        // 5 m: 1 s up to 0.5 m/s (0.25 m), 9 s cruise, 1 s down.
        assert!((l.duration() - 11.0).abs() < 1e-9);
        let mut last = l.at(0.0);
        assert_eq!(last.p, l.from);
        for i in 1..=1200 {
            let s = l.at(i as f64 * 0.01);
            assert!(s.v.norm() <= 0.5 + 1e-9 && s.a.norm() <= 0.5 + 1e-9);
            assert!((s.p - last.p).norm() <= 0.5 * 0.01 + 1e-9);
            last = s;
        }
        assert!((last.p - l.to).norm() < 1e-9 && last.v.norm() < 1e-9);
        // Short: a triangle profile.
        let short = Line {
            to: Enu::new(0.1, 0.0, 1.0),
            ..l
        };
        assert!((short.duration() - 2.0 * (0.1f64 / 0.5).sqrt()).abs() < 1e-9);
    }

    #[test]
    fn faces_the_operator_during_a_handover() {
        let m = crate::mission::load(std::path::Path::new("missions/mockup.toml")).unwrap();
        let plan = crate::traj::plan_guess(&m, &crate::traj::TrajSettings::default()).unwrap();
        let track = Track::new(&m, &plan);
        let ho1 = track
            .schedule
            .iter()
            .find(|p| p.task == Task::Handover(0))
            .unwrap();
        // Mid-handover: ho1 stands at (2, 0), in +x of the handover box: yaw 0 (facing +x).
        let t = (ho1.start + ho1.dwell / 2) as f64 * m.timing.sample_time;
        let s = track.sample(t);
        let yaw = track.yaw(t, &s, 1.0);
        let to = m.operators[0].position.unwrap() - s.p;
        assert!(
            (yaw - to.y.atan2(to.x)).abs() < 1e-9 && yaw.abs() < 0.3,
            "{yaw}"
        );
        // Moving between tasks: along the velocity.
        let k = (0..track.trajectory.len())
            .find(|k| {
                let v = track.trajectory.v[*k];
                v.x.hypot(v.y) > 0.5 && track.next_task(*k).is_some_and(|n| n.start > *k)
            })
            .unwrap();
        let t = k as f64 * m.timing.sample_time;
        let s = track.sample(t);
        assert!((track.yaw(t, &s, 9.0) - s.v.y.atan2(s.v.x)).abs() < 1e-9);
    }

    #[test]
    fn faces_the_travel_and_keeps_the_heading_when_still() {
        assert!(
            (heading_of(Enu::new(0.0, 1.0, 0.0), 0.0) - std::f64::consts::FRAC_PI_2).abs() < 1e-12
        );
        assert_eq!(heading_of(Enu::new(0.1, 0.1, 0.0), 1.25), 1.25);
    }
}
