//! Autopilot adapters: everything that differs between PX4 and ArduPilot, behind one trait.
//!
//! The flight executor never asks which autopilot it talks to. It asks the adapter for the
//! telemetry to request, the steps that take the vehicle from the ground to hovering under
//! the companion's control, the commands of each mode and safe action, and the type mask of
//! a full setpoint. The adapters hold no state and do no I/O: they turn intentions into
//! MAVLink messages, so each quirk of a stack is written down exactly once.
//!
//! Behaviour relied on (PX4 v1.14–1.16, ArduCopter 4.4–4.6):
//! - PX4 streams its telemetry by itself; ArduPilot sends nothing but HEARTBEAT until asked.
//! - PX4's `MAV_CMD_NAV_TAKEOFF` takes the altitude AMSL (param 7); ArduPilot's takes it above
//!   home, and only in GUIDED, armed.
//! - PX4 accepts OFFBOARD only while setpoints already flow (> 2 Hz); the companion streams
//!   for at least a second first. ArduPilot enters GUIDED on the ground and flies setpoints
//!   once airborne.
//! - PX4 fails safe by itself when setpoints stop (`COM_OF_LOSS_T`, then `COM_OBL_RC_ACT`);
//!   ArduPilot keeps flying its last position target, so the companion commands the safe
//!   action itself.

use crate::link::dialect as d;
use crate::link::{Message, Mode, Personality};

pub mod action;
mod ardupilot;
pub mod fence;
pub mod offboard;
mod px4;
pub mod telemetry;
pub mod timesync;

pub use action::{arm, command, message_interval, request_message, Command};
pub use ardupilot::ArduPilot;
pub use px4::Px4;

/// What to do when the companion ends a flight early (`--on-abort`) or at its end (`--end`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SafeAction {
    /// Hover where the vehicle is, in the autopilot's own hold mode.
    Hold,
    /// Land where the vehicle is.
    Land,
    /// Return to the launch point and land.
    Rtl,
}

impl SafeAction {
    /// The mode that shows the action was taken.
    pub fn mode(self) -> Mode {
        match self {
            SafeAction::Hold => Mode::Hold,
            SafeAction::Land => Mode::Land,
            SafeAction::Rtl => Mode::Rtl,
        }
    }

    /// The next, more drastic, action when this one is not acknowledged.
    pub fn escalate(self) -> Option<SafeAction> {
        match self {
            SafeAction::Hold => Some(SafeAction::Land),
            SafeAction::Rtl => Some(SafeAction::Land),
            SafeAction::Land => None,
        }
    }
}

impl std::fmt::Display for SafeAction {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            SafeAction::Hold => "hold",
            SafeAction::Land => "land",
            SafeAction::Rtl => "rtl",
        })
    }
}

/// One step of getting airborne under companion control, in order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    /// Stream hold setpoints for at least the pre-stream time before the next step.
    Prestream,
    /// Switch to a mode and wait until the heartbeat shows it.
    Mode(Mode),
    /// Arm and wait until the heartbeat shows it.
    Arm,
    /// Command the takeoff climb.
    Takeoff,
    /// Wait until the vehicle has reached the takeoff altitude.
    Climb,
}

/// How the take-off climb shows it is done: in the frame the take-off was asked in, or by
/// the autopilot's own word, never by a height measured in another frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TakeoffDone {
    /// The autopilot's own take-off mode hands over to its hold mode with the vehicle in the
    /// air (PX4: AUTO.TAKEOFF, then AUTO.LOITER with `landed_state` IN_AIR). PX4 climbs to
    /// an altitude AMSL and accepts it within its own tolerance, so a height in the local
    /// frame, whose estimate may have moved on the ground, cannot tell it.
    OwnMode,
    /// The climb asked for, gained in the local frame (ArduCopter: its take-off altitude is
    /// above home, which it sets where it arms, in the same estimate the local position
    /// reports).
    Climbed,
}

/// Which estimator report tells that the position estimate is good.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EstimatorReport {
    /// `ESTIMATOR_STATUS` (PX4).
    EstimatorStatus,
    /// `EKF_STATUS_REPORT` (ArduPilot).
    EkfStatusReport,
}

/// A firmware's rules.
pub trait Autopilot: Send + Sync {
    /// Which stack.
    fn personality(&self) -> Personality;

    /// Its name for messages.
    fn name(&self) -> &'static str;

    /// A mode's name as the stack's ground stations show it (OFFBOARD on PX4 is GUIDED on
    /// ArduPilot).
    fn mode_name(&self, mode: Mode) -> &'static str;

    /// The telemetry to request as (message id, rate in Hz of autopilot time).
    fn telemetry(&self) -> &'static [(u32, f64)];

    /// Messages to request once (`MAV_CMD_REQUEST_MESSAGE`) until they arrive.
    fn requested_once(&self) -> &'static [u32] {
        &[ids::HOME_POSITION, ids::AUTOPILOT_VERSION]
    }

    /// Which estimator report to read readiness from.
    fn estimator(&self) -> EstimatorReport;

    /// The steps from on the ground, disarmed, to hovering at the takeoff altitude with
    /// the companion's setpoints in control.
    fn takeoff_steps(&self) -> &'static [Step];

    /// The takeoff command, climbing `climb` metres above home (`home_amsl`, m AMSL).
    fn takeoff(&self, climb: f64, home_amsl: f64) -> d::COMMAND_LONG_DATA;

    /// How the climb shows it is done.
    fn takeoff_done(&self) -> TakeoffDone;

    /// Whether the autopilot acts by itself when the companion's setpoints stop.
    fn fails_safe_on_stream_loss(&self) -> bool;

    /// Whether a mode the autopilot shows after landing and disarming is stale (PX4 shows
    /// OFFBOARD again after landing).
    fn mode_sticks_after_landing(&self) -> bool;

    /// The command that switches to `mode`.
    fn set_mode(&self, mode: Mode) -> d::COMMAND_LONG_DATA {
        let (p2, p3) = self.personality().set_mode_params(mode);
        command(
            d::MavCmd::MAV_CMD_DO_SET_MODE,
            [
                d::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits() as f32,
                p2,
                p3,
                0.0,
                0.0,
                0.0,
                0.0,
            ],
        )
    }

    /// The command of a safe action.
    fn safe_action(&self, a: SafeAction) -> d::COMMAND_LONG_DATA {
        match a {
            SafeAction::Hold => self.set_mode(Mode::Hold),
            SafeAction::Land => action::land(),
            SafeAction::Rtl => action::return_to_launch(),
        }
    }

    /// The mode shown by a heartbeat's `custom_mode`.
    fn mode_of(&self, custom_mode: u32) -> Option<Mode> {
        self.personality().mode_of(custom_mode)
    }

    /// The type mask of a setpoint with position, velocity, acceleration and yaw (no yaw
    /// rate), the setpoint the executor always sends.
    fn full_setpoint_mask(&self) -> offboard::SetpointMask {
        offboard::SetpointMask::FULL
    }
}

use crate::link::ids;

/// What a message says of its sender, while the companion waits for an autopilot: `None`
/// for anything but a heartbeat; for a heartbeat, the autopilot's adapter, or what else sent
/// it ([`describe`]).
pub fn identify(m: &Message) -> Option<Result<Box<dyn Autopilot>, String>> {
    let Message::HEARTBEAT(hb) = m else {
        return None;
    };
    Some(detect(hb).ok_or_else(|| describe(hb)))
}

/// The adapter for the autopilot a heartbeat comes from, or `None` for anything else (a
/// ground station, another companion, an unknown stack).
pub fn detect(hb: &d::HEARTBEAT_DATA) -> Option<Box<dyn Autopilot>> {
    if matches!(
        hb.mavtype,
        d::MavType::MAV_TYPE_GCS | d::MavType::MAV_TYPE_ONBOARD_CONTROLLER
    ) {
        return None;
    }
    match Personality::of(hb.autopilot)? {
        Personality::Px4 => Some(Box::new(Px4)),
        Personality::ArduPilot => Some(Box::new(ArduPilot)),
    }
}

/// What a heartbeat is, for the "what was heard" of a connection that found no autopilot.
pub fn describe(hb: &d::HEARTBEAT_DATA) -> String {
    format!("{:?} running {:?}", hb.mavtype, hb.autopilot)
        .replace("MAV_TYPE_", "")
        .replace("MAV_AUTOPILOT_", "")
}

/// The companion's own heartbeat.
pub fn companion_heartbeat() -> Message {
    Message::HEARTBEAT(d::HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: d::MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: d::MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: d::MavModeFlag::empty(),
        system_status: d::MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hb(autopilot: d::MavAutopilot, mavtype: d::MavType) -> d::HEARTBEAT_DATA {
        d::HEARTBEAT_DATA {
            autopilot,
            mavtype,
            ..Default::default()
        }
    }

    #[test]
    fn detects_the_stack_from_the_heartbeat_and_ignores_ground_stations() {
        let q = d::MavType::MAV_TYPE_QUADROTOR;
        let px4 = detect(&hb(d::MavAutopilot::MAV_AUTOPILOT_PX4, q)).unwrap();
        assert_eq!(px4.personality(), Personality::Px4);
        let ap = detect(&hb(d::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, q)).unwrap();
        assert_eq!(ap.personality(), Personality::ArduPilot);
        assert!(detect(&hb(
            d::MavAutopilot::MAV_AUTOPILOT_INVALID,
            d::MavType::MAV_TYPE_GCS
        ))
        .is_none());
        assert!(detect(&hb(d::MavAutopilot::MAV_AUTOPILOT_GENERIC, q)).is_none());
        assert_eq!(
            describe(&hb(
                d::MavAutopilot::MAV_AUTOPILOT_INVALID,
                d::MavType::MAV_TYPE_GCS
            )),
            "GCS running INVALID"
        );
    }

    #[test]
    fn takeoff_altitudes_follow_each_stack() {
        // PX4: AMSL; ArduPilot: above home.
        assert_eq!(Px4.takeoff(1.5, 488.0).param7, 489.5);
        assert_eq!(ArduPilot.takeoff(1.5, 488.0).param7, 1.5);
        // PX4 needs setpoints flowing before OFFBOARD; ArduPilot GUIDED before arming.
        let p = Px4.takeoff_steps();
        let pre = p.iter().position(|s| *s == Step::Prestream).unwrap();
        let ext = p
            .iter()
            .position(|s| *s == Step::Mode(Mode::External))
            .unwrap();
        assert!(pre < ext);
        let a = ArduPilot.takeoff_steps();
        assert!(
            a.iter().position(|s| *s == Step::Mode(Mode::External))
                < a.iter().position(|s| *s == Step::Arm)
        );
        assert!(Px4.fails_safe_on_stream_loss());
        assert!(!ArduPilot.fails_safe_on_stream_loss());
    }

    #[test]
    fn safe_actions_escalate_to_landing() {
        assert_eq!(SafeAction::Hold.escalate(), Some(SafeAction::Land));
        assert_eq!(SafeAction::Rtl.escalate(), Some(SafeAction::Land));
        assert_eq!(SafeAction::Land.escalate(), None);
        assert_eq!(
            Px4.safe_action(SafeAction::Land).command,
            d::MavCmd::MAV_CMD_NAV_LAND
        );
        let hold = Px4.safe_action(SafeAction::Hold);
        assert_eq!(
            Personality::Px4.decode(hold.param2, hold.param3),
            Some(Mode::Hold)
        );
    }
}
