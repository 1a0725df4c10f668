//! Telemetry: the vehicle as the companion knows it, decoded from the autopilot's messages.
//!
//! Only the autopilot (the vehicle's system, component 1) updates it; status texts are taken
//! from any component of the vehicle's system. Nothing here trusts a single message: the
//! executor decides "in control" from armed + mode + its own stream, and "ready" from the
//! home position and the estimator flags, never from the first position alone. A report no
//! vehicle can make (a non-finite or absurd estimate, a clock that went back) never enters
//! the state; the first one is kept as its `fault`.
//!
//! What the state and its events hold are this module's own types: a reader needs no MAVLink
//! dialect type to read them.

use super::{Autopilot, Command, EstimatorReport};
use crate::coord::{Geodetic, Ned};
use crate::link::dialect as d;
use crate::link::{Header, Message, Mode};
use std::collections::VecDeque;
use std::fmt;
use std::time::Instant;

/// The home position as the autopilot reports it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Home {
    /// Geodetic.
    pub geo: Geodetic,
    /// Local NED.
    pub local: Ned,
}

/// How severe a status text is, ordered from the most severe (`Emergency`) to the least
/// (`Debug`), as MAVLink's `MAV_SEVERITY` (RFC 5424) orders them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Severity {
    /// The system is unusable.
    Emergency,
    /// Action must be taken at once.
    Alert,
    /// A critical condition.
    Critical,
    /// An error.
    Error,
    /// A warning.
    Warning,
    /// Normal but significant.
    Notice,
    /// Informational.
    Info,
    /// Debugging detail.
    Debug,
}

impl From<d::MavSeverity> for Severity {
    fn from(s: d::MavSeverity) -> Self {
        use d::MavSeverity as S;
        match s {
            S::MAV_SEVERITY_EMERGENCY => Severity::Emergency,
            S::MAV_SEVERITY_ALERT => Severity::Alert,
            S::MAV_SEVERITY_CRITICAL => Severity::Critical,
            S::MAV_SEVERITY_ERROR => Severity::Error,
            S::MAV_SEVERITY_WARNING => Severity::Warning,
            S::MAV_SEVERITY_NOTICE => Severity::Notice,
            S::MAV_SEVERITY_INFO => Severity::Info,
            S::MAV_SEVERITY_DEBUG => Severity::Debug,
        }
    }
}

/// Whether the vehicle is on the ground or flying, as `EXTENDED_SYS_STATE` reports it.
/// Its `Debug` form is the MAVLink name (`MAV_LANDED_STATE_IN_AIR`), as the stacks' logs
/// and documentation spell it.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub enum Landed {
    /// The autopilot does not know.
    Undefined,
    /// On the ground.
    OnGround,
    /// In the air.
    InAir,
    /// Taking off.
    Takeoff,
    /// Landing.
    Landing,
}

impl From<d::MavLandedState> for Landed {
    fn from(l: d::MavLandedState) -> Self {
        use d::MavLandedState as L;
        match l {
            L::MAV_LANDED_STATE_UNDEFINED => Landed::Undefined,
            L::MAV_LANDED_STATE_ON_GROUND => Landed::OnGround,
            L::MAV_LANDED_STATE_IN_AIR => Landed::InAir,
            L::MAV_LANDED_STATE_TAKEOFF => Landed::Takeoff,
            L::MAV_LANDED_STATE_LANDING => Landed::Landing,
        }
    }
}

impl fmt::Debug for Landed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Landed::Undefined => "MAV_LANDED_STATE_UNDEFINED",
            Landed::OnGround => "MAV_LANDED_STATE_ON_GROUND",
            Landed::InAir => "MAV_LANDED_STATE_IN_AIR",
            Landed::Takeoff => "MAV_LANDED_STATE_TAKEOFF",
            Landed::Landing => "MAV_LANDED_STATE_LANDING",
        })
    }
}

/// How the mission protocol ended (`MISSION_ACK`). Its `Debug` form is the MAVLink name
/// (`MAV_MISSION_ACCEPTED`, `MAV_MISSION_UNSUPPORTED`, ...).
#[derive(Clone, Copy, PartialEq)]
pub struct MissionResult(d::MavMissionResult);

impl MissionResult {
    /// Whether the autopilot took the upload.
    pub fn is_accepted(self) -> bool {
        self.0 == d::MavMissionResult::MAV_MISSION_ACCEPTED
    }
}

impl fmt::Debug for MissionResult {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:?}", self.0)
    }
}

/// A command's refusal: every `MAV_RESULT` but accepted and in progress. Its `Debug` form is
/// the MAVLink name (`MAV_RESULT_DENIED`, ...).
#[derive(Clone, Copy, PartialEq)]
pub struct Refusal(d::MavResult);

impl fmt::Debug for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:?}", self.0)
    }
}

impl From<Refusal> for d::MavResult {
    fn from(r: Refusal) -> Self {
        r.0
    }
}

/// What the autopilot answered to a command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AckResult {
    /// Done.
    Accepted,
    /// Under way: a final answer follows.
    InProgress,
    /// Refused, for this reason.
    Refused(Refusal),
}

/// A `COMMAND_ACK`: which command, the answer, and whom it answers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CommandAck {
    command: d::MavCmd,
    /// The answer.
    pub result: AckResult,
    /// The system it answers (0: the autopilot did not fill it in).
    pub target_system: u8,
    /// The component it answers (0: the autopilot did not fill it in).
    pub target_component: u8,
}

impl CommandAck {
    fn of(a: &d::COMMAND_ACK_DATA) -> Self {
        CommandAck {
            command: a.command,
            result: match a.result {
                d::MavResult::MAV_RESULT_ACCEPTED => AckResult::Accepted,
                d::MavResult::MAV_RESULT_IN_PROGRESS => AckResult::InProgress,
                other => AckResult::Refused(Refusal(other)),
            },
            target_system: a.target_system,
            target_component: a.target_component,
        }
    }

    /// Whether it answers command `c` (by its command id).
    pub fn answers(&self, c: &Command) -> bool {
        c.is(self.command)
    }
}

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
    Ack(CommandAck),
    /// A status text (severity, text).
    Text(Severity, String),
    /// A PX4 event (its id; PX4 gives some reasons only this way).
    PxEvent(u32),
    /// The mission protocol asks for an item.
    MissionRequest(u16),
    /// The mission protocol ended.
    MissionAck(MissionResult),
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
    pub landed: Option<Landed>,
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

/// The firmware version of `AUTOPILOT_VERSION.flight_sw_version` (major, minor, patch in its
/// top three bytes), or "unknown" when all three are zero (PX4 SIH built from a source tree
/// without release tags reports 0.0.0).
pub fn firmware_version(x: u32) -> String {
    let (major, minor, patch) = (x >> 24, (x >> 16) & 0xff, (x >> 8) & 0xff);
    if (major, minor, patch) == (0, 0, 0) {
        "unknown".into()
    } else {
        format!("{major}.{minor}.{patch}")
    }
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

    /// Takes in one message; returns what waiters may want. Each autopilot timestamp taken
    /// in (`time_boot_ms` of a position or an attitude) goes to `observe` with its arrival.
    pub fn update(
        &mut self,
        ap: &dyn Autopilot,
        h: &Header,
        msg: &Message,
        now: Instant,
        observe: &mut dyn FnMut(u32, Instant),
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
            return Some(Event::Text(t.severity.into(), text));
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
                observe(p.time_boot_ms, now);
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
                observe(a.time_boot_ms, now);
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
                self.landed = Some(x.landed_state.into());
                None
            }
            Message::SYS_STATUS(s) => {
                self.battery = u8::try_from(s.battery_remaining).ok();
                None
            }
            Message::AUTOPILOT_VERSION(v) => {
                self.version = Some(firmware_version(v.flight_sw_version));
                None
            }
            Message::COMMAND_ACK(a) => Some(Event::Ack(CommandAck::of(a))),
            Message::EVENT(e) => Some(Event::PxEvent(e.id)),
            Message::MISSION_REQUEST_INT(r) => Some(Event::MissionRequest(r.seq)),
            #[allow(deprecated)]
            Message::MISSION_REQUEST(r) => Some(Event::MissionRequest(r.seq)),
            Message::MISSION_ACK(a) => Some(Event::MissionAck(MissionResult(a.mavtype))),
            _ => None,
        }
    }

    /// Whether the vehicle is on the ground (landed state when reported, else disarmed).
    pub fn on_ground(&self) -> bool {
        match self.landed {
            Some(l) => l == Landed::OnGround,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autopilot::{ArduPilot, Px4};
    use crate::link::Personality;

    fn from(system: u8, component: u8) -> Header {
        Header {
            system_id: u32::from(system),
            component_id: component,
            ..Default::default()
        }
    }

    #[test]
    fn a_firmware_version_of_zeros_is_unknown() {
        assert_eq!(
            firmware_version((1 << 24) | (16 << 16) | (2 << 8) | 255),
            "1.16.2"
        );
        assert_eq!(firmware_version(0), "unknown");
        // The type byte alone (FIRMWARE_VERSION_TYPE_DEV is 0) says nothing of the version.
        assert_eq!(firmware_version(0xff), "unknown");
        assert_eq!(firmware_version(4 << 24), "4.0.0");
    }

    fn take(s: &mut VehicleState, ap: &dyn Autopilot, h: &Header, m: &Message) -> Option<Event> {
        s.update(ap, h, m, Instant::now(), &mut |_, _| {})
    }

    fn position(ms: u32, north: f32) -> Message {
        Message::LOCAL_POSITION_NED(d::LOCAL_POSITION_NED_DATA {
            time_boot_ms: ms,
            x: north,
            ..Default::default()
        })
    }

    #[test]
    fn a_heartbeat_of_the_autopilot_gives_armed_and_the_mode() {
        let mut s = VehicleState::new(1);
        let hb = Message::HEARTBEAT(d::HEARTBEAT_DATA {
            custom_mode: Personality::ArduPilot.encode(Mode::External),
            base_mode: d::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
            ..Default::default()
        });
        // Another system's, or another component's, says nothing of this vehicle.
        assert_eq!(take(&mut s, &ArduPilot, &from(2, 1), &hb), None);
        assert_eq!(take(&mut s, &ArduPilot, &from(1, 2), &hb), None);
        assert!(!s.armed);
        assert_eq!(
            take(&mut s, &ArduPilot, &from(1, 1), &hb),
            Some(Event::Heartbeat)
        );
        assert!(s.armed);
        assert_eq!(s.mode, Some(Mode::External));
        assert_eq!(ArduPilot.mode_name(Mode::External), "GUIDED");
        assert_eq!(Px4.mode_name(Mode::External), "OFFBOARD");
    }

    #[test]
    fn an_impossible_position_is_a_fault_and_never_enters_the_state() {
        let mut s = VehicleState::new(1);
        let mut seen = Vec::new();
        let h = from(1, 1);
        let ev = s.update(
            &Px4,
            &h,
            &position(1000, 1.0),
            Instant::now(),
            &mut |ms, _| seen.push(ms),
        );
        assert!(matches!(ev, Some(Event::Position(p)) if p.p.north == 1.0));
        assert_eq!(seen, [1000]);
        // 50 m in 20 ms: no vehicle.
        assert_eq!(take(&mut s, &Px4, &h, &position(1020, 51.0)), None);
        assert_eq!(s.position.map(|p| p.p.north), Some(1.0));
        assert!(s.fault.as_deref().unwrap().contains("jumped"));
        // A clock that went back: a reboot.
        let mut s = VehicleState::new(1);
        take(&mut s, &Px4, &h, &position(9000, 0.0));
        assert_eq!(take(&mut s, &Px4, &h, &position(2000, 0.0)), None);
        assert!(s.fault.as_deref().unwrap().contains("(a reboot)"));
    }

    #[test]
    fn texts_acks_and_landed_states_are_typed() {
        let mut s = VehicleState::new(1);
        let text = Message::STATUSTEXT(d::STATUSTEXT_DATA {
            severity: d::MavSeverity::MAV_SEVERITY_CRITICAL,
            text: "Preflight Fail".into(),
            ..Default::default()
        });
        // Any component of the vehicle's system may speak.
        assert_eq!(
            take(&mut s, &Px4, &from(1, 190), &text),
            Some(Event::Text(Severity::Critical, "Preflight Fail".into()))
        );
        assert!(Severity::Critical < Severity::Warning && Severity::Warning < Severity::Info);
        let ack = |result| {
            Message::COMMAND_ACK(d::COMMAND_ACK_DATA {
                command: d::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                result,
                ..Default::default()
            })
        };
        let Some(Event::Ack(a)) = take(
            &mut s,
            &Px4,
            &from(1, 1),
            &ack(d::MavResult::MAV_RESULT_DENIED),
        ) else {
            unreachable!()
        };
        assert!(a.answers(&crate::autopilot::arm(true).into()));
        assert!(!a.answers(&crate::autopilot::request_message(1).into()));
        let AckResult::Refused(r) = a.result else {
            unreachable!()
        };
        assert_eq!(format!("{r:?}"), "MAV_RESULT_DENIED");
        assert!(matches!(
            take(
                &mut s,
                &Px4,
                &from(1, 1),
                &ack(d::MavResult::MAV_RESULT_IN_PROGRESS)
            ),
            Some(Event::Ack(CommandAck {
                result: AckResult::InProgress,
                ..
            }))
        ));
        // Disarmed with no landed state is on the ground; a landed state decides once heard.
        assert!(s.on_ground());
        let landed = |l| {
            Message::EXTENDED_SYS_STATE(d::EXTENDED_SYS_STATE_DATA {
                landed_state: l,
                ..Default::default()
            })
        };
        take(
            &mut s,
            &Px4,
            &from(1, 1),
            &landed(d::MavLandedState::MAV_LANDED_STATE_IN_AIR),
        );
        assert_eq!(s.landed, Some(Landed::InAir));
        assert!(!s.on_ground());
        assert_eq!(format!("{:?}", s.landed), "Some(MAV_LANDED_STATE_IN_AIR)");
        let ack = Message::MISSION_ACK(d::MISSION_ACK_DATA {
            mavtype: d::MavMissionResult::MAV_MISSION_UNSUPPORTED,
            ..Default::default()
        });
        let Some(Event::MissionAck(r)) = take(&mut s, &Px4, &from(1, 1), &ack) else {
            unreachable!()
        };
        assert!(!r.is_accepted());
        assert_eq!(format!("{r:?}"), "MAV_MISSION_UNSUPPORTED");
    }
}
