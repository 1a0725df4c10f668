//! Every difference between the two firmwares the sim plays, as data: one [`Rules`] value
//! for PX4 ([`PX4`]) and one for ArduPilot ([`ARDUPILOT`]). The protocol code reads
//! `self.rules.…` and never asks which firmware it is.
//!
//! Each field says what the real stack was measured to do (PX4 main branch with SIH,
//! ArduCopter 4.7 SITL; `sitl/README.md`).

use crate::link::dialect as d;
use crate::link::ids;
use crate::link::{Mode, Personality};

/// The offboard-loss failsafe: what the autopilot does when the companion's setpoints stop
/// while it flies in the companion's mode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SetpointLoss {
    /// The parameter holding how long setpoints may stop before the failsafe, s. PX4:
    /// `COM_OF_LOSS_T` (1.0 s).
    pub timeout_param: &'static str,
    /// The parameter choosing the action. PX4: `COM_OBL_RC_ACT`.
    pub action_param: &'static str,
    /// The action's value that holds in [`Mode::Hold`] (PX4: 5, AUTO.LOITER); any other
    /// value goes to [`Mode::Position`] (PX4's 0: POSCTL, which with no RC sinks).
    pub hold_value: i64,
    /// A resumed stream takes the vehicle back to the companion's mode by itself, with
    /// "Offboard control regained" (PX4 does).
    pub resume_on_stream: bool,
}

/// How NAV_TAKEOFF flies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Takeoff {
    /// PX4: the takeoff is a mode of its own ([`Mode::Takeoff`], AUTO.TAKEOFF) that climbs
    /// at once and then holds in [`Mode::Hold`]. Accepted in any mode once armed.
    OwnMode,
    /// ArduPilot: accepted only in the companion's mode (GUIDED), else TEMPORARILY_REJECTED;
    /// the motors spool up for `takeoff_delay` first, then the vehicle climbs to the
    /// altitude and holds there, still in GUIDED.
    InCompanionMode,
}

/// What NAV_TAKEOFF's altitude (param7) is measured from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TakeoffAltitude {
    /// PX4: metres AMSL (NaN: `MIS_TAKEOFF_ALT` above home).
    Amsl,
    /// ArduPilot: metres above home.
    AboveHome,
}

/// One firmware's rules for offboard/guided flight.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rules {
    /// Whose `custom_mode` numbers the heartbeat shows and DO_SET_MODE takes: PX4's
    /// `main << 16 | sub << 24` (OFFBOARD main 6, AUTO.LOITER 4/3, ...), ArduPilot's mode
    /// number (GUIDED 4, LAND 9, ...). The tables are [`Personality::encode`] and
    /// [`Personality::decode`].
    pub modes: Personality,
    /// The heartbeat's `autopilot` field.
    pub mav_autopilot: d::MavAutopilot,
    /// AUTOPILOT_VERSION's `flight_sw_version` (PX4 1.16, ArduCopter 4.6).
    pub flight_sw_version: u32,
    /// The mode after boot: PX4 boots in AUTO.LOITER ([`Mode::Hold`]), ArduPilot in
    /// STABILIZE ([`Mode::Manual`]).
    pub boot_mode: Mode,
    /// The mode a pilot who takes over (`pilot_at`) switches to: PX4 POSCTL
    /// ([`Mode::Position`]), ArduPilot LOITER ([`Mode::Hold`]).
    pub pilot_mode: Mode,
    /// Sim seconds after boot before the position estimate is valid: PX4 SIH about 2 s,
    /// ArduPilot about 20 s for its EKF origin. The default of `--ready-after`.
    pub ready_after: f64,
    /// Sim seconds from an accepted NAV_TAKEOFF until the climb begins: PX4 SIH climbs at
    /// once (0); ArduCopter 4.7 SITL shows its first 5 cm of climb 2.8–3.4 s after the
    /// takeoff is accepted, so 2.85 s (plus the first 5 cm themselves: 3.1 s in all). The
    /// default of `--takeoff-delay`.
    pub takeoff_delay: f64,
    /// The parameters the sim knows (PARAM_* protocol), with the stack's defaults.
    pub params: &'static [(&'static str, f32)],
    /// Messages streamed without being asked, with their rates, Hz, besides the 1 Hz
    /// heartbeat both send. PX4 streams its telemetry by itself; ArduPilot sends nothing but
    /// the heartbeat until asked with SET_MESSAGE_INTERVAL.
    pub streams: &'static [(u32, f64)],
    /// SET_MESSAGE_INTERVAL on HEARTBEAT answers FAILED: PX4 keeps its heartbeat at 1 Hz.
    pub heartbeat_rate_fixed: bool,
    /// LOCAL_POSITION_NED is sent only once the estimate is valid (ArduPilot, which has no
    /// local frame before its EKF origin); PX4 sends it from boot.
    pub local_position_needs_estimate: bool,
    /// SYS_STATUS shows the pre-arm checks as the PREARM_CHECK sensor's health, healthy once
    /// the estimate is valid and always when armed (ArduPilot); PX4 never reports it healthy.
    pub prearm_health: bool,
    /// Arming in the companion's mode is TEMPORARILY_REJECTED ("Arming denied: offboard
    /// signal lost") without a live setpoint stream (PX4; disarmed, OFFBOARD itself is
    /// accepted with no stream).
    pub arm_needs_stream: bool,
    /// Armed, switching to the companion's mode is TEMPORARILY_REJECTED ("Switching to
    /// Offboard is currently not available") without a live setpoint stream (PX4).
    pub companion_mode_needs_stream: bool,
    /// How NAV_TAKEOFF flies.
    pub takeoff: Takeoff,
    /// What NAV_TAKEOFF's altitude is measured from.
    pub takeoff_altitude: TakeoffAltitude,
    /// The failsafe when setpoints stop in the companion's mode (PX4's offboard loss);
    /// `None`: a stopped position stream just holds the last target (ArduPilot GUIDED).
    pub setpoint_loss: Option<SetpointLoss>,
    /// The parameter after which a velocity-only target stops (ArduPilot `GUID_TIMEOUT`,
    /// 3 s); `None`: a velocity target flies until replaced (PX4, whose offboard-loss
    /// failsafe acts instead).
    pub velocity_timeout_param: Option<&'static str>,
    /// The parameter after which an armed vehicle that never took off disarms itself, with
    /// "Disarmed: no takeoff" (PX4 `COM_DISARM_PRFLT`, 10 s); `None`: it stays armed.
    pub disarm_without_takeoff_param: Option<&'static str>,
    /// After landing and disarming, the heartbeat shows the companion's mode again when the
    /// vehicle flew in it (PX4 restores the last mode); ArduPilot stays in LAND.
    pub restore_mode_after_disarm: bool,
    /// How often the autopilot sends a TIMESYNC request of its own, s: PX4 streams them at
    /// 10 Hz on an onboard link (`configure_stream_local("TIMESYNC", 10.0f)`), ArduPilot every
    /// 10 s (`GCS_MAVLINK::send_timesync`). Both answer a request at once.
    pub timesync_interval: Option<f64>,
    /// The request's `ts1` carries the system id in its last digits (ArduPilot's
    /// `timesync_timestamp_ns`, to know the answers to its own requests).
    pub timesync_tags_system_id: bool,
    /// The answer to a request names the requester as its target (PX4); ArduPilot's
    /// `handle_timesync` leaves the target 0.
    pub timesync_reply_addressed: bool,
}

/// PX4 main branch, as its SIH simulation behaves.
pub const PX4: Rules = Rules {
    modes: Personality::Px4,
    mav_autopilot: d::MavAutopilot::MAV_AUTOPILOT_PX4,
    flight_sw_version: (1 << 24) | (16 << 16),
    boot_mode: Mode::Hold,
    pilot_mode: Mode::Position,
    ready_after: 2.0,
    takeoff_delay: 0.0,
    params: &[
        ("COM_OF_LOSS_T", 1.0),
        ("COM_OBL_RC_ACT", 5.0),
        ("COM_DISARM_PRFLT", 10.0),
        ("MIS_TAKEOFF_ALT", 2.5),
        ("RTL_RETURN_ALT", 3.0),
    ],
    streams: &[
        (ids::LOCAL_POSITION_NED, 50.0),
        (ids::ATTITUDE, 50.0),
        (ids::EXTENDED_SYS_STATE, 5.0),
        (ids::SYS_STATUS, 2.0),
        (ids::BATTERY_STATUS, 2.0),
        (ids::HOME_POSITION, 1.0),
        (ids::ESTIMATOR_STATUS, 2.0),
        (ids::GLOBAL_POSITION_INT, 10.0),
    ],
    heartbeat_rate_fixed: true,
    local_position_needs_estimate: false,
    prearm_health: false,
    arm_needs_stream: true,
    companion_mode_needs_stream: true,
    takeoff: Takeoff::OwnMode,
    takeoff_altitude: TakeoffAltitude::Amsl,
    setpoint_loss: Some(SetpointLoss {
        timeout_param: "COM_OF_LOSS_T",
        action_param: "COM_OBL_RC_ACT",
        hold_value: 5,
        resume_on_stream: true,
    }),
    velocity_timeout_param: None,
    disarm_without_takeoff_param: Some("COM_DISARM_PRFLT"),
    restore_mode_after_disarm: true,
    timesync_interval: Some(0.1),
    timesync_tags_system_id: false,
    timesync_reply_addressed: true,
};

/// ArduCopter, as its SITL behaves.
pub const ARDUPILOT: Rules = Rules {
    modes: Personality::ArduPilot,
    mav_autopilot: d::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
    flight_sw_version: (4 << 24) | (6 << 16),
    boot_mode: Mode::Manual,
    pilot_mode: Mode::Hold,
    ready_after: 20.0,
    takeoff_delay: 2.85,
    params: &[
        ("GUID_TIMEOUT", 3.0),
        ("RTL_ALT", 300.0),
        ("LAND_SPEED", 50.0),
    ],
    streams: &[],
    heartbeat_rate_fixed: false,
    local_position_needs_estimate: true,
    prearm_health: true,
    arm_needs_stream: false,
    companion_mode_needs_stream: false,
    takeoff: Takeoff::InCompanionMode,
    takeoff_altitude: TakeoffAltitude::AboveHome,
    setpoint_loss: None,
    velocity_timeout_param: Some("GUID_TIMEOUT"),
    disarm_without_takeoff_param: None,
    restore_mode_after_disarm: false,
    timesync_interval: Some(10.0),
    timesync_tags_system_id: true,
    timesync_reply_addressed: false,
};

impl Rules {
    /// The rules of a personality.
    pub fn of(p: Personality) -> &'static Rules {
        match p {
            Personality::Px4 => &PX4,
            Personality::ArduPilot => &ARDUPILOT,
        }
    }

    /// NAV_TAKEOFF's altitude above home, m, from its param7 and the home's altitude AMSL;
    /// not finite or not above 0 when param7 gives none.
    pub fn takeoff_above_home(&self, param7: f32, home_amsl: f64) -> f64 {
        match self.takeoff_altitude {
            TakeoffAltitude::Amsl => f64::from(param7) - home_amsl,
            TakeoffAltitude::AboveHome => f64::from(param7),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_personality_has_its_rules() {
        assert_eq!(Rules::of(Personality::Px4).modes, Personality::Px4);
        assert_eq!(
            Rules::of(Personality::ArduPilot).modes,
            Personality::ArduPilot
        );
    }

    #[test]
    fn px4_refuses_offboard_without_a_stream_and_fails_safe() {
        let r = Rules::of(Personality::Px4);
        assert!(r.arm_needs_stream && r.companion_mode_needs_stream);
        let loss = r.setpoint_loss.expect("PX4 fails safe on offboard loss");
        assert_eq!(
            (loss.timeout_param, loss.action_param, loss.hold_value),
            ("COM_OF_LOSS_T", "COM_OBL_RC_ACT", 5)
        );
        assert!(loss.resume_on_stream && r.restore_mode_after_disarm);
        assert_eq!(r.disarm_without_takeoff_param, Some("COM_DISARM_PRFLT"));
        assert_eq!(r.velocity_timeout_param, None);
        // Every parameter a rule names is one the vehicle has.
        for p in [
            loss.timeout_param,
            loss.action_param,
            "COM_DISARM_PRFLT",
            "MIS_TAKEOFF_ALT",
        ] {
            assert!(r.params.iter().any(|(k, _)| *k == p), "{p}");
        }
    }

    #[test]
    fn ardupilot_holds_a_stopped_stream_and_times_out_velocity() {
        let r = Rules::of(Personality::ArduPilot);
        assert!(!r.arm_needs_stream && !r.companion_mode_needs_stream);
        assert_eq!(r.setpoint_loss, None);
        assert_eq!(r.velocity_timeout_param, Some("GUID_TIMEOUT"));
        assert!(r
            .params
            .iter()
            .any(|(k, v)| *k == "GUID_TIMEOUT" && *v == 3.0));
        assert!(!r.restore_mode_after_disarm && r.disarm_without_takeoff_param.is_none());
        assert!(r.streams.is_empty(), "only the heartbeat until asked");
        assert!(r.local_position_needs_estimate && r.prearm_health);
    }

    #[test]
    fn takeoff_altitudes_and_modes_as_the_stacks_take_them() {
        let (px4, ap) = (
            Rules::of(Personality::Px4),
            Rules::of(Personality::ArduPilot),
        );
        // PX4: AMSL, so 490 m over a 488 m home is 2 m up; NaN gives none.
        assert_eq!(px4.takeoff_above_home(490.0, 488.0), 2.0);
        assert!(px4.takeoff_above_home(f32::NAN, 488.0).is_nan());
        assert_eq!(px4.takeoff, Takeoff::OwnMode);
        // ArduPilot: above home.
        assert_eq!(ap.takeoff_above_home(2.0, 488.0), 2.0);
        assert_eq!(ap.takeoff, Takeoff::InCompanionMode);
        assert_eq!((px4.takeoff_delay, ap.takeoff_delay), (0.0, 2.85));
        assert_eq!((px4.ready_after, ap.ready_after), (2.0, 20.0));
    }

    #[test]
    fn boot_and_pilot_modes_and_identity() {
        let (px4, ap) = (
            Rules::of(Personality::Px4),
            Rules::of(Personality::ArduPilot),
        );
        assert_eq!(
            (px4.boot_mode, px4.pilot_mode),
            (Mode::Hold, Mode::Position)
        );
        assert_eq!((ap.boot_mode, ap.pilot_mode), (Mode::Manual, Mode::Hold));
        assert!(px4.heartbeat_rate_fixed && !ap.heartbeat_rate_fixed);
        assert_eq!(px4.mav_autopilot, d::MavAutopilot::MAV_AUTOPILOT_PX4);
        assert_eq!(
            ap.mav_autopilot,
            d::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA
        );
    }
}
