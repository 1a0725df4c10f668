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
use crate::link::dialect as d;
use crate::link::Message;
use crate::mission::frame::yaw_enu_to_ned;
use crate::mission::{Box3, Enu};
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
    },
}

/// What the stream has done.
#[derive(Clone, Debug, Default)]
pub struct StreamStats {
    /// Setpoints sent.
    pub sent: u64,
    /// Setpoints the link could not take (its queue was full).
    pub dropped: u64,
    /// Intervals between consecutive setpoints of one stream, autopilot seconds.
    pub periods: Vec<f64>,
    /// Autopilot time at which the current stream started (`None` while off).
    pub since: Option<f64>,
    /// Autopilot time of the last setpoint.
    pub last_at: Option<f64>,
    /// The last setpoint, mission frame, with its ENU yaw.
    pub last: Option<(Sample, f64)>,
    /// The first setpoint that fell outside the workspace, described.
    pub violation: Option<String>,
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
    pub mask: d::PositionTargetTypemask,
    /// Target system and component.
    pub target: (u8, u8),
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
        Reference::Plan { track, t0 } => {
            let t = now - t0;
            let s = track.sample(t);
            Some((s, track.yaw(t, &s, last_yaw)))
        }
    }
}

/// Keeps `s` inside `ws` (with 1 mm of tolerance): returns it unchanged, or the nearest
/// point inside at rest and a description of the violation.
pub fn contain(ws: &Box3, s: Sample) -> (Sample, Option<String>) {
    if ws.robustness(s.p) >= -1e-3 {
        return (s, None);
    }
    let inside = ws.nearest_point(s.p);
    (
        Sample {
            p: inside,
            ..Sample::default()
        },
        Some(format!(
            "a setpoint at ({:.2}, {:.2}, {:.2}) is outside the workspace; held at ({:.2}, {:.2}, {:.2}) instead",
            s.p.x, s.p.y, s.p.z, inside.x, inside.y, inside.z
        )),
    )
}

/// The message of setpoint `s` with ENU yaw `yaw`, at autopilot time `now`.
pub fn message(c: &StreamConfig, s: &Sample, yaw: f64, now: f64) -> Message {
    let p = c.anchor.to_local(s.p);
    let (v, a) = (s.v.to_ned(), s.a.to_ned());
    Message::SET_POSITION_TARGET_LOCAL_NED(d::SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms: (now * 1000.0) as u32,
        x: p.north as f32,
        y: p.east as f32,
        z: p.down as f32,
        vx: v.north as f32,
        vy: v.east as f32,
        vz: v.down as f32,
        afx: a.north as f32,
        afy: a.east as f32,
        afz: a.down as f32,
        yaw: yaw_enu_to_ned(yaw) as f32,
        yaw_rate: 0.0,
        type_mask: c.mask,
        target_system: c.target.0,
        target_component: c.target.1,
        coordinate_frame: d::MavFrame::MAV_FRAME_LOCAL_NED,
    })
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
        let (s, violation) = contain(&c.workspace, s);
        last_yaw = yaw;
        let msg = message(&c, &s, yaw, now);
        let sent = out.try_send(msg).is_ok();
        if let Ok(mut st) = stats.lock() {
            if !sent {
                st.dropped += 1;
                continue;
            }
            st.sent += 1;
            match (st.since, st.last_at) {
                (Some(_), Some(l)) => st.periods.push(now - l),
                _ => st.since = Some(now),
            }
            st.last_at = Some(now);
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
    fn a_setpoint_outside_the_workspace_is_never_sent() {
        let ws = Box3::aligned(Enu::new(-1.0, -1.0, 0.3), Enu::new(1.0, 1.0, 3.0));
        let ok = Sample {
            p: Enu::new(0.5, 0.0, 1.0),
            v: Enu::new(1.0, 0.0, 0.0),
            a: Enu::default(),
        };
        assert_eq!(contain(&ws, ok), (ok, None));
        let (s, why) = contain(
            &ws,
            Sample {
                p: Enu::new(1.5, 0.0, 1.0),
                ..ok
            },
        );
        assert_eq!(s.p, Enu::new(1.0, 0.0, 1.0));
        assert_eq!(s.v, Enu::default());
        assert!(why.unwrap().contains("outside the workspace"));
    }

    #[test]
    fn setpoints_are_local_ned_with_a_yaw() {
        let m = crate::mission::load(std::path::Path::new("missions/mockup.toml")).unwrap();
        let anchor = Anchor::new(
            super::super::anchor::Placement::Local,
            &m,
            crate::mission::Ned::default(),
            None,
        )
        .unwrap();
        let c = StreamConfig {
            rate: 50.0,
            anchor,
            workspace: m.workspace,
            mask: d::PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE,
            target: (1, 1),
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
        assert!(!sp
            .type_mask
            .contains(d::PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_IGNORE));
    }
}
