//! The setpoint stream: a task of its own that sends `SET_POSITION_TARGET_LOCAL_NED` at a
//! fixed rate of autopilot time, whatever the executor is doing, from the reference it is
//! given.
//!
//! Every setpoint carries position, velocity and acceleration feed-forward (local NED) and a
//! yaw (never unset). A setpoint outside the mission workspace is never sent: the stream
//! holds at the nearest point inside instead and reports it, and the executor aborts.

use super::anchor::Anchor;
use super::clock::Clock;
use super::track::{heading_of, Line, Sample, Track};
use crate::autopilot::offboard::{self, SetpointMask};
use crate::coord::yaw_enu_to_ned;
use crate::coord::Enu;
use crate::flightlog::records::Setpoint;
use crate::flightlog::{Record, Recorder};
use crate::link::Message;
use crate::mission::Box3;
use std::sync::{Arc, Mutex};
use tokio::sync::{mpsc, watch};
use tokio::time::Instant;

/// What the stream flies (mission frame; times are autopilot seconds).
#[derive(Clone, Debug)]
pub enum Reference {
    /// No setpoints.
    Off,
    /// Hold a point with a heading (ENU yaw).
    Hold {
        /// Where.
        p: Enu,
        /// ENU yaw, rad.
        yaw: f64,
    },
    /// A straight transit started at autopilot time `start`.
    Transit {
        /// The line.
        line: Line,
        /// Autopilot time at its start, s.
        start: f64,
    },
    /// The plan, with mission time 0 at autopilot time `t0`.
    Plan {
        /// The plan.
        track: Arc<Track>,
        /// Autopilot time of mission time 0, s.
        t0: f64,
        /// A replan joining the previous plan.
        join: Option<Join>,
        /// Which plan this is (0 the first; each replan one more).
        version: u64,
    },
}

/// How a replan takes over at mission time `start`: the new plan plus an offset that starts
/// at the difference between the old and the new setpoint (position `e0`, velocity `ev0`)
/// and fades out over `duration` along a cubic Hermite curve,
/// `o(u) = h00(u) e0 + h10(u) T ev0`, `h00 = 2u^3 - 3u^2 + 1`, `h10 = u^3 - 2u^2 + u`,
/// `u = (t - start) / T`. Position and velocity setpoints are continuous at both ends; the
/// offset adds at most `1.5 |e0| / T + |ev0|` to the speed and `6 |e0| / T^2 + 4 |ev0| / T`
/// to the acceleration, whatever the two plans do.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Join {
    /// Mission time the new plan takes over, s.
    pub start: f64,
    /// How long the offset lasts, s.
    pub duration: f64,
    /// Old minus new position setpoint at `start`.
    pub e0: Enu,
    /// Old minus new velocity setpoint at `start`.
    pub ev0: Enu,
}

impl Join {
    /// The join from `old` to `new` at mission time `start`, over `duration`.
    pub fn between(old: &Sample, new: &Sample, start: f64, duration: f64) -> Self {
        Join {
            start,
            duration,
            e0: old.p - new.p,
            ev0: old.v - new.v,
        }
    }

    /// The new plan's sample `new` at mission time `t` with the offset added, or `None`
    /// outside the join.
    pub fn blend(&self, new: &Sample, t: f64) -> Option<Sample> {
        let tt = self.duration;
        let u = (t - self.start) / tt;
        if !(0.0..1.0).contains(&u) {
            return None;
        }
        let (h00, d00, dd00) = (
            2.0 * u * u * u - 3.0 * u * u + 1.0,
            6.0 * u * u - 6.0 * u,
            12.0 * u - 6.0,
        );
        let (h10, d10, dd10) = (
            u * u * u - 2.0 * u * u + u,
            3.0 * u * u - 4.0 * u + 1.0,
            6.0 * u - 4.0,
        );
        let (e, ev) = (self.e0, self.ev0 * tt);
        Some(Sample {
            p: new.p + e * h00 + ev * h10,
            v: new.v + (e * d00 + ev * d10) * (1.0 / tt),
            a: new.a + (e * dd00 + ev * dd10) * (1.0 / (tt * tt)),
        })
    }
}

/// A gap between two setpoints, autopilot seconds, after which the stream counts as begun
/// anew: the autopilot may have seen it stop (the built-in sim after 0.5 s, PX4 after
/// `COM_OF_LOSS_T`), so a pre-stream counts again from after it. A stream stalls so when its
/// task is kept off the CPU, on a busy machine.
pub const RESTART_GAP: f64 = 0.25;

/// What the stream has done.
#[derive(Clone, Debug, Default)]
pub struct StreamStats {
    /// Setpoints sent.
    pub sent: u64,
    /// Setpoints the link could not take (its queue was full).
    pub dropped: u64,
    /// Intervals between consecutive setpoints of one stream, autopilot seconds.
    pub periods: Vec<f64>,
    /// Autopilot time at which the current stream started, or began anew after a gap over
    /// [`RESTART_GAP`] (`None` while off).
    pub since: Option<f64>,
    /// Autopilot time of the last setpoint.
    pub last_at: Option<f64>,
    /// The last setpoint, mission frame, with its ENU yaw.
    pub last: Option<(Sample, f64)>,
    /// The first setpoint that fell outside the workspace, described.
    pub violation: Option<String>,
    /// For each plan version, when its first setpoint went out.
    pub first_sent: Vec<(u64, std::time::Instant)>,
    /// The largest velocity and acceleration feed-forward on any axis of the setpoints sent
    /// while a replan joined, m/s and m/s².
    pub join_max: (f64, f64),
}

impl StreamStats {
    /// A setpoint sent at autopilot time `now`: the period since the last one, and when the
    /// stream started (now, after nothing or after a gap over [`RESTART_GAP`]).
    fn count(&mut self, now: f64) {
        match (self.since, self.last_at) {
            (Some(_), Some(l)) => {
                self.periods.push(now - l);
                if now - l > RESTART_GAP {
                    self.since = Some(now);
                }
            }
            _ => self.since = Some(now),
        }
        self.last_at = Some(now);
    }
}

/// The stream's fixed inputs.
#[derive(Clone, Debug)]
pub struct StreamConfig {
    /// Setpoints per second of autopilot time.
    pub rate: f64,
    /// Mission to local frame.
    pub anchor: Anchor,
    /// The workspace no setpoint may leave.
    pub workspace: Box3,
    /// Type mask of a full setpoint.
    pub mask: SetpointMask,
    /// Target system and component.
    pub target: (u8, u8),
    /// Where every setpoint sent is recorded.
    pub log: Recorder,
    /// Panic at this mission time of a plan (tests of the supervisor only).
    pub inject_panic: Option<f64>,
}

/// The setpoint a reference gives at autopilot time `now`, with its ENU yaw.
pub fn setpoint(r: &Reference, now: f64, last_yaw: f64) -> Option<(Sample, f64)> {
    match r {
        Reference::Off => None,
        Reference::Hold { p, yaw } => Some((
            Sample {
                p: *p,
                ..Sample::default()
            },
            *yaw,
        )),
        Reference::Transit { line, start } => {
            let s = line.at(now - start);
            Some((s, heading_of(s.v, last_yaw)))
        }
        Reference::Plan {
            track, t0, join, ..
        } => {
            let t = now - t0;
            let mut s = track.sample(t);
            if let Some(b) = join.as_ref().and_then(|j| j.blend(&s, t)) {
                s = b;
            }
            Some((s, track.yaw(t, &s, last_yaw)))
        }
    }
}

/// Keeps `s` inside `ws` (with 1 mm of tolerance): returns it unchanged, or the nearest
/// point inside at rest and a description of the violation. A setpoint with a non-finite
/// number is no setpoint at all: `None`, and it is never sent.
pub fn contain(ws: &Box3, s: Sample) -> Option<(Sample, Option<String>)> {
    let all = [s.p, s.v, s.a];
    if !all
        .iter()
        .all(|x| x.x.is_finite() && x.y.is_finite() && x.z.is_finite())
    {
        return None;
    }
    if ws.robustness(s.p) >= -1e-3 {
        return Some((s, None));
    }
    let inside = ws.nearest_point(s.p);
    Some((
        Sample {
            p: inside,
            ..Sample::default()
        },
        Some(format!(
            "a setpoint at ({:.2}, {:.2}, {:.2}) is outside the workspace; held at ({:.2}, {:.2}, {:.2}) instead",
            s.p.x, s.p.y, s.p.z, inside.x, inside.y, inside.z
        )),
    ))
}

/// The message of setpoint `s` with ENU yaw `yaw`, at autopilot time `now`.
pub fn message(c: &StreamConfig, s: &Sample, yaw: f64, now: f64) -> Message {
    let sp = offboard::Setpoint {
        position: c.anchor.to_local(s.p),
        velocity: s.v.to_ned(),
        acceleration: s.a.to_ned(),
        heading: offboard::Heading::Yaw(yaw_enu_to_ned(yaw)),
    };
    offboard::setpoint_message(&sp, c.mask, c.target, now)
}

/// Streams until `stop` turns true (or its sender goes away).
pub async fn run(
    c: StreamConfig,
    mut reference: watch::Receiver<Reference>,
    clock: Arc<Mutex<Clock>>,
    out: mpsc::Sender<Message>,
    stats: Arc<Mutex<StreamStats>>,
    mut stop: watch::Receiver<bool>,
    initial_yaw: f64,
) {
    let mut next = Instant::now();
    let mut last_yaw = initial_yaw;
    loop {
        let period = clock
            .lock()
            .map(|k| k.wall(1.0 / c.rate))
            .unwrap_or_default();
        next += period;
        let now_wall = Instant::now();
        if next + period < now_wall {
            // Far behind (the machine stalled): start again from now rather than burst.
            next = now_wall + period;
        }
        tokio::select! {
            _ = tokio::time::sleep_until(next) => {}
            changed = stop.changed() => {
                if changed.is_err() || *stop.borrow() {
                    return;
                }
                continue;
            }
        }
        let now = clock.lock().map(|k| k.now()).unwrap_or(0.0);
        let r = reference.borrow_and_update().clone();
        let Some((s, yaw)) = setpoint(&r, now, last_yaw) else {
            if let Ok(mut st) = stats.lock() {
                st.since = None;
            }
            continue;
        };
        if let (Some(at), Reference::Plan { t0, .. }) = (c.inject_panic, &r) {
            if now - t0 >= at {
                panic!(
                    "injected panic in the Stream at mission time {:.2} s",
                    now - t0
                );
            }
        }
        let Some((s, violation)) = contain(&c.workspace, s) else {
            // Not sent: the autopilot holds the last target (ArduPilot) or fails safe
            // (PX4), and the executor aborts on the violation.
            if let Ok(mut st) = stats.lock() {
                st.violation.get_or_insert_with(|| {
                    "a setpoint with a non-finite number was not sent".into()
                });
            }
            continue;
        };
        last_yaw = yaw;
        let (version, joining) = match &r {
            Reference::Plan {
                version, join, t0, ..
            } => (
                Some(*version),
                join.as_ref().is_some_and(|j| {
                    let t = now - t0;
                    t >= j.start - 0.1 && t <= j.start + j.duration + 0.1
                }),
            ),
            _ => (None, false),
        };
        let msg = message(&c, &s, yaw, now);
        let sent = out.try_send(msg).is_ok();
        if let Ok(mut st) = stats.lock() {
            if !sent {
                st.dropped += 1;
                continue;
            }
            st.sent += 1;
            c.log.record(Record::Setpoint(Setpoint {
                boot: now,
                first: st.since.is_none() || st.last_at.is_none(),
                reference: match &r {
                    Reference::Off => "off",
                    Reference::Hold { .. } => "hold",
                    Reference::Transit { .. } => "transit",
                    Reference::Plan { .. } => "plan",
                }
                .into(),
                version: version.map(|v| v + 1),
                p: s.p.to_array(),
                v: s.v.to_array(),
                a: s.a.to_array(),
                yaw,
                joining,
            }));
            st.count(now);
            if joining {
                // What was sent: the setpoint's own velocity and acceleration feed-forward
                // (a difference of positions over a period would read a clock correction
                // or a restarted stream as a huge speed).
                let axis = |d: Enu| d.x.abs().max(d.y.abs()).max(d.z.abs());
                st.join_max.0 = st.join_max.0.max(axis(s.v));
                st.join_max.1 = st.join_max.1.max(axis(s.a));
            }
            if let Some(v) = version {
                if !st.first_sent.iter().any(|(x, _)| *x == v) {
                    st.first_sent.push((v, std::time::Instant::now()));
                }
            }
            st.last = Some((s, yaw));
            if st.violation.is_none() {
                st.violation = violation;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_join_blends_continuously_from_the_old_plan_to_the_new() {
        use crate::spec::Trajectory;
        let m = crate::mission::load(std::path::Path::new("missions/mockup.toml")).unwrap();
        let plan = crate::traj::plan_guess(&m, &crate::traj::TrajSettings::default()).unwrap();
        let old = Track::new(&m, &plan);
        // The new plan: the old one shifted 0.3 m sideways.
        let mut shifted = plan.clone();
        let t = &plan.trajectory;
        shifted.trajectory = Trajectory {
            p: t.p.iter().map(|p| *p + Enu::new(0.0, 0.3, 0.0)).collect(),
            ..t.clone()
        };
        let new = Track::new(&m, &shifted);
        let j = Join::between(&old.sample(5.0), &new.sample(5.0), 5.0, 0.8);
        assert!(j.blend(&new.sample(4.99), 4.99).is_none());
        assert!(j.blend(&new.sample(5.81), 5.81).is_none());
        let at = |t: f64| j.blend(&new.sample(t), t).unwrap_or_else(|| new.sample(t));
        // Continuous at both ends, and the feed-forward is the blend's derivative.
        assert!((at(5.0).p - old.sample(5.0).p).norm() < 1e-9);
        assert!((at(5.0).v - old.sample(5.0).v).norm() < 1e-9);
        assert!((at(5.8 - 1e-9).p - new.sample(5.8).p).norm() < 1e-6);
        assert!((at(5.8 - 1e-9).v - new.sample(5.8).v).norm() < 1e-6);
        let h = 1e-5;
        for t in [5.1, 5.4, 5.7] {
            let d = (at(t + h).p - at(t - h).p) * (0.5 / h);
            assert!((d - at(t).v).norm() < 1e-4, "{t}: {d:?} vs {:?}", at(t).v);
            let dd = (at(t + h).v - at(t - h).v) * (0.5 / h);
            assert!((dd - at(t).a).norm() < 1e-3, "{t}: {dd:?} vs {:?}", at(t).a);
        }
    }

    #[test]
    fn a_stream_that_stalled_starts_its_count_again() {
        let mut st = StreamStats::default();
        for k in 0..=50 {
            st.count(10.0 + f64::from(k) * 0.02);
        }
        assert_eq!(st.since, Some(10.0));
        // Kept off the CPU for 0.3 s: the autopilot may have seen the stream stop.
        st.count(11.3);
        assert_eq!(st.since, Some(11.3));
        st.count(11.32);
        assert_eq!(st.since, Some(11.3));
        assert_eq!(st.periods.len(), 52);
    }

    #[test]
    fn a_setpoint_outside_the_workspace_is_never_sent() {
        let ws = Box3::aligned(Enu::new(-1.0, -1.0, 0.3), Enu::new(1.0, 1.0, 3.0));
        let ok = Sample {
            p: Enu::new(0.5, 0.0, 1.0),
            v: Enu::new(1.0, 0.0, 0.0),
            a: Enu::default(),
        };
        assert_eq!(contain(&ws, ok), Some((ok, None)));
        let (s, why) = contain(
            &ws,
            Sample {
                p: Enu::new(1.5, 0.0, 1.0),
                ..ok
            },
        )
        .unwrap();
        assert_eq!(s.p, Enu::new(1.0, 0.0, 1.0));
        assert_eq!(s.v, Enu::default());
        assert!(why.unwrap().contains("outside the workspace"));
        let nan = Sample {
            v: Enu::new(f64::NAN, 0.0, 0.0),
            ..ok
        };
        assert_eq!(contain(&ws, nan), None);
    }

    #[test]
    fn setpoints_are_local_ned_with_a_yaw() {
        let m = crate::mission::load(std::path::Path::new("missions/mockup.toml")).unwrap();
        let anchor = Anchor::new(
            super::super::anchor::Placement::Local,
            &m,
            crate::coord::Ned::default(),
            None,
        )
        .unwrap();
        let c = StreamConfig {
            rate: 50.0,
            anchor,
            workspace: m.workspace,
            mask: SetpointMask::FULL,
            target: (1, 1),
            log: Recorder::off(),
            inject_panic: None,
        };
        let s = Sample {
            p: Enu::new(1.0, 2.0, 3.0),
            v: Enu::new(0.1, 0.2, 0.3),
            a: Enu::new(0.0, 0.0, -0.5),
        };
        let Message::SET_POSITION_TARGET_LOCAL_NED(sp) = message(&c, &s, 0.0, 12.5) else {
            unreachable!()
        };
        assert_eq!((sp.x, sp.y, sp.z), (2.0, 1.0, -3.0));
        assert_eq!((sp.vx, sp.vy, sp.vz), (0.2, 0.1, -0.3));
        assert_eq!(sp.afz, 0.5);
        // ENU yaw 0 (east) is NED yaw pi/2.
        assert!((sp.yaw - std::f32::consts::FRAC_PI_2).abs() < 1e-6);
        assert_eq!(sp.time_boot_ms, 12_500);
        assert!(!sp.type_mask.contains(
            crate::link::dialect::PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_IGNORE
        ));
    }
}
