//! The vehicle as the companion knows it: the latest of each telemetry message.
//!
//! Only the autopilot (the vehicle's system, component 1) updates it; status texts are taken
//! from any component of the vehicle's system. Nothing here trusts a single message: the
//! executor decides "in control" from armed + mode + its own stream, and "ready" from the
//! home position and the estimator flags, never from the first position alone.

use super::anchor::Home;
use super::clock::Clock;
use crate::autopilot::link::dialect as d;
use crate::autopilot::link::{Header, Message, Mode};
use crate::autopilot::{Autopilot, EstimatorReport};
use crate::coord::{Geodetic, Ned};
use std::collections::VecDeque;
use std::time::Instant;

/// A local position sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Position {
    /// Autopilot time, s.
    pub boot: f64,
    /// Local NED position, m.
    pub p: Ned,
    /// Local NED velocity, m/s.
    pub v: Ned,
}

/// What happened, for whoever waits on it.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// A command was answered.
    Ack(d::COMMAND_ACK_DATA),
    /// A status text (severity, text).
    Text(d::MavSeverity, String),
    /// A PX4 event (its id; PX4 gives some reasons only this way).
    PxEvent(u32),
    /// The mission protocol asks for an item.
    MissionRequest(u16),
    /// The mission protocol ended.
    MissionAck(d::MavMissionResult),
    /// A new position sample.
    Position(Position),
    /// A heartbeat.
    Heartbeat,
}

/// The latest state.
#[derive(Clone, Debug)]
pub struct VehicleState {
    /// The vehicle's system id.
    pub system: u8,
    /// Armed (from the heartbeat).
    pub armed: bool,
    /// The mode (from the heartbeat), `None` when unknown to the adapter.
    pub mode: Option<Mode>,
    /// Raw custom mode.
    pub custom_mode: u32,
    /// When the last heartbeat arrived.
    pub heartbeat_at: Option<Instant>,
    /// Heartbeats received.
    pub heartbeats: u64,
    /// The latest local position.
    pub position: Option<Position>,
    /// Home, geodetic and local.
    pub home: Option<Home>,
    /// Whether the estimator reports a good position (`None`: no report yet).
    pub estimator_ok: Option<bool>,
    /// Landed state.
    pub landed: Option<d::MavLandedState>,
    /// Battery remaining, percent (`None`: unknown).
    pub battery: Option<u8>,
    /// Heading, NED yaw, rad.
    pub yaw: Option<f64>,
    /// Roll and pitch, rad.
    pub roll_pitch: Option<(f64, f64)>,
    /// Firmware version, e.g. "1.16.0".
    pub version: Option<String>,
    /// Recent status texts with their arrival.
    pub texts: VecDeque<(Instant, String)>,
    /// Messages received from the vehicle.
    pub received: u64,
    /// The first impossible thing the vehicle reported (a non-finite or absurd estimate, a
    /// clock that went back: a reboot). Such a report never enters the state above.
    pub fault: Option<String>,
    /// The latest `time_boot_ms` heard.
    last_boot_ms: Option<u32>,
}

/// Beyond these the local estimate is not a vehicle's: metres from the local origin, m/s.
const MAX_LOCAL_DISTANCE: f64 = 1e5;
const MAX_SPEED: f64 = 100.0;

/// Why a local position sample cannot be the vehicle's, if it cannot: not finite, too far,
/// too fast, or a jump from the previous sample no vehicle makes.
fn impossible(p: &Position, prev: Option<&Position>) -> Option<String> {
    let a = [p.p.north, p.p.east, p.p.down, p.v.north, p.v.east, p.v.down];
    if a.iter().any(|x| !x.is_finite()) {
        return Some(format!(
            "a non-finite position estimate ({:?}, velocity {:?})",
            [p.p.north, p.p.east, p.p.down],
            [p.v.north, p.v.east, p.v.down]
        ));
    }
    if a[..3].iter().any(|x| x.abs() > MAX_LOCAL_DISTANCE) {
        return Some(format!(
            "a position estimate {:.0} km from the local origin",
            a[..3].iter().fold(0.0f64, |m, x| m.max(x.abs())) / 1000.0
        ));
    }
    if a[3..].iter().any(|x| x.abs() > MAX_SPEED) {
        return Some(format!(
            "a velocity estimate over {MAX_SPEED} m/s ({:?})",
            [p.v.north, p.v.east, p.v.down]
        ));
    }
    if let Some(q) = prev {
        let dt = p.boot - q.boot;
        let d = ((p.p.north - q.p.north).powi(2)
            + (p.p.east - q.p.east).powi(2)
            + (p.p.down - q.p.down).powi(2))
        .sqrt();
        // A jump: further than the top speed allows in the time between (plus a metre of
        // estimator reset).
        if dt >= 0.0 && d > 1.0 + MAX_SPEED * dt {
            return Some(format!(
                "the position estimate jumped {d:.1} m in {:.0} ms",
                dt * 1000.0
            ));
        }
    }
    None
}

impl VehicleState {
    /// Nothing known yet about system `system`.
    pub fn new(system: u8) -> Self {
        VehicleState {
            system,
            armed: false,
            mode: None,
            custom_mode: 0,
            heartbeat_at: None,
            heartbeats: 0,
            position: None,
            home: None,
            estimator_ok: None,
            landed: None,
            battery: None,
            yaw: None,
            roll_pitch: None,
            version: None,
            texts: VecDeque::new(),
            received: 0,
            fault: None,
            last_boot_ms: None,
        }
    }

    /// Takes in a `time_boot_ms`: false (and a fault) when it went back by more than a
    /// second, which is a reboot; a little back is a reordered datagram.
    fn boot_time(&mut self, ms: u32) -> bool {
        if let Some(last) = self.last_boot_ms {
            if u64::from(ms) + 1000 < u64::from(last) {
                self.fault.get_or_insert(format!(
                    "the autopilot's clock went back from {:.1} s to {:.1} s (a reboot)",
                    f64::from(last) / 1000.0,
                    f64::from(ms) / 1000.0
                ));
                return false;
            }
        }
        self.last_boot_ms = Some(self.last_boot_ms.map_or(ms, |l| l.max(ms)));
        true
    }

    /// Takes in one message; returns what waiters may want.
    pub fn update(
        &mut self,
        ap: &dyn Autopilot,
        h: &Header,
        msg: &Message,
        now: Instant,
        clock: &mut Clock,
    ) -> Option<Event> {
        if h.system_id != u32::from(self.system) {
            return None;
        }
        self.received += 1;
        if let Message::STATUSTEXT(t) = msg {
            let text = t
                .text
                .to_str()
                .unwrap_or("")
                .trim_end_matches('\0')
                .to_string();
            self.texts.push_back((now, text.clone()));
            while self.texts.len() > 32 {
                self.texts.pop_front();
            }
            return Some(Event::Text(t.severity, text));
        }
        if h.component_id != 1 {
            return None;
        }
        match msg {
            Message::HEARTBEAT(hb) => {
                self.heartbeat_at = Some(now);
                self.heartbeats += 1;
                self.armed = hb
                    .base_mode
                    .contains(d::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
                self.custom_mode = hb.custom_mode;
                self.mode = ap.mode_of(hb.custom_mode);
                Some(Event::Heartbeat)
            }
            Message::LOCAL_POSITION_NED(p) => {
                if !self.boot_time(p.time_boot_ms) {
                    return None;
                }
                let pos = Position {
                    boot: f64::from(p.time_boot_ms) / 1000.0,
                    p: ned(p.x, p.y, p.z),
                    v: ned(p.vx, p.vy, p.vz),
                };
                if let Some(why) = impossible(&pos, self.position.as_ref()) {
                    self.fault.get_or_insert(why);
                    return None;
                }
                clock.observe(p.time_boot_ms, now);
                self.position = Some(pos);
                Some(Event::Position(pos))
            }
            Message::ATTITUDE(a) => {
                if !self.boot_time(a.time_boot_ms) {
                    return None;
                }
                let (r, p, y) = (f64::from(a.roll), f64::from(a.pitch), f64::from(a.yaw));
                let angle = |x: f64| x.is_finite() && x.abs() <= 2.0 * std::f64::consts::PI;
                if !(angle(r) && angle(p) && angle(y)) {
                    self.fault.get_or_insert(format!(
                        "an impossible attitude (roll {r}, pitch {p}, yaw {y} rad)"
                    ));
                    return None;
                }
                clock.observe(a.time_boot_ms, now);
                self.yaw = Some(y);
                self.roll_pitch = Some((r, p));
                None
            }
            Message::HOME_POSITION(hp) => {
                let lat_lon_ok = hp.latitude.unsigned_abs() <= 900_000_000
                    && hp.longitude.unsigned_abs() <= 1_800_000_000;
                let local_ok = [hp.x, hp.y, hp.z]
                    .iter()
                    .all(|x| x.is_finite() && f64::from(x.abs()) <= MAX_LOCAL_DISTANCE);
                if !(lat_lon_ok && local_ok) {
                    self.fault.get_or_insert(format!(
                        "an impossible home position (lat {}, lon {}, local {:?})",
                        f64::from(hp.latitude) * 1e-7,
                        f64::from(hp.longitude) * 1e-7,
                        [hp.x, hp.y, hp.z]
                    ));
                    return None;
                }
                self.home = Some(Home {
                    geo: Geodetic {
                        lat: f64::from(hp.latitude) * 1e-7,
                        lon: f64::from(hp.longitude) * 1e-7,
                        alt: f64::from(hp.altitude) * 1e-3,
                    },
                    local: ned(hp.x, hp.y, hp.z),
                });
                None
            }
            Message::ESTIMATOR_STATUS(e) if ap.estimator() == EstimatorReport::EstimatorStatus => {
                use d::EstimatorStatusFlags as F;
                let need = F::ESTIMATOR_VELOCITY_HORIZ | F::ESTIMATOR_POS_HORIZ_REL;
                self.estimator_ok = Some(e.flags.contains(need));
                None
            }
            Message::EKF_STATUS_REPORT(e) if ap.estimator() == EstimatorReport::EkfStatusReport => {
                use d::EkfStatusFlags as F;
                let need = F::EKF_VELOCITY_HORIZ | F::EKF_POS_HORIZ_REL;
                self.estimator_ok =
                    Some(e.flags.contains(need) && !e.flags.contains(F::EKF_CONST_POS_MODE));
                None
            }
            Message::EXTENDED_SYS_STATE(x) => {
                self.landed = Some(x.landed_state);
                None
            }
            Message::SYS_STATUS(s) => {
                self.battery = u8::try_from(s.battery_remaining).ok();
                None
            }
            Message::AUTOPILOT_VERSION(v) => {
                let x = v.flight_sw_version;
                self.version = Some(format!(
                    "{}.{}.{}",
                    x >> 24,
                    (x >> 16) & 0xff,
                    (x >> 8) & 0xff
                ));
                None
            }
            Message::COMMAND_ACK(a) => Some(Event::Ack(a.clone())),
            Message::EVENT(e) => Some(Event::PxEvent(e.id)),
            Message::MISSION_REQUEST_INT(r) => Some(Event::MissionRequest(r.seq)),
            #[allow(deprecated)]
            Message::MISSION_REQUEST(r) => Some(Event::MissionRequest(r.seq)),
            Message::MISSION_ACK(a) => Some(Event::MissionAck(a.mavtype)),
            _ => None,
        }
    }

    /// Whether the vehicle is on the ground (landed state when reported, else disarmed).
    pub fn on_ground(&self) -> bool {
        match self.landed {
            Some(l) => l == d::MavLandedState::MAV_LANDED_STATE_ON_GROUND,
            None => !self.armed,
        }
    }

    /// Status texts since `since`, joined, for a refusal's reason.
    pub fn texts_since(&self, since: Instant) -> Vec<String> {
        self.texts
            .iter()
            .filter(|(t, _)| *t >= since)
            .map(|(_, s)| s.clone())
            .collect()
    }
}

fn ned(x: f32, y: f32, z: f32) -> Ned {
    Ned {
        north: f64::from(x),
        east: f64::from(y),
        down: f64::from(z),
    }
}

/// A mode's name as the stacks' ground stations show it.
pub fn mode_name(ap: &dyn Autopilot, m: Option<Mode>) -> &'static str {
    use crate::autopilot::link::Personality as P;
    match (ap.personality(), m) {
        (_, None) => "an unknown mode",
        (P::Px4, Some(Mode::External)) => "OFFBOARD",
        (P::ArduPilot, Some(Mode::External)) => "GUIDED",
        (P::Px4, Some(Mode::Hold)) => "HOLD",
        (P::ArduPilot, Some(Mode::Hold)) => "LOITER",
        (_, Some(Mode::Land)) => "LAND",
        (_, Some(Mode::Rtl)) => "RTL",
        (P::Px4, Some(Mode::Position)) => "POSITION",
        (P::ArduPilot, Some(Mode::Position)) => "POSHOLD",
        (_, Some(Mode::Manual)) => "MANUAL/STABILIZE",
        (_, Some(Mode::Takeoff)) => "TAKEOFF",
    }
}
