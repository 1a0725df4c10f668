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
use crate::mission::{Geodetic, Ned};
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
        }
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
                clock.observe(p.time_boot_ms, now);
                let pos = Position {
                    boot: f64::from(p.time_boot_ms) / 1000.0,
                    p: ned(p.x, p.y, p.z),
                    v: ned(p.vx, p.vy, p.vz),
                };
                self.position = Some(pos);
                Some(Event::Position(pos))
            }
            Message::ATTITUDE(a) => {
                clock.observe(a.time_boot_ms, now);
                self.yaw = Some(f64::from(a.yaw));
                self.roll_pitch = Some((f64::from(a.roll), f64::from(a.pitch)));
                None
            }
            Message::HOME_POSITION(hp) => {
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
