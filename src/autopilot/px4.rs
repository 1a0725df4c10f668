//! PX4: offboard control.
//!
//! Takeoff in PX4's own takeoff mode (it climbs vertically and holds), then setpoints flow
//! for at least a second and only then the switch to OFFBOARD — PX4 refuses it otherwise,
//! and accepts it silently while disarmed with no stream. On offboard loss PX4 acts after
//! `COM_OF_LOSS_T` with `COM_OBL_RC_ACT` (5 = hold is the setting to use without RC).

use super::{command, Autopilot, EstimatorReport, Step, TakeoffDone};
use crate::link::dialect as d;
use crate::link::{ids, Mode, Personality};

/// The PX4 adapter.
#[derive(Clone, Copy, Debug, Default)]
pub struct Px4;

impl Autopilot for Px4 {
    fn personality(&self) -> Personality {
        Personality::Px4
    }

    fn name(&self) -> &'static str {
        "PX4"
    }

    fn mode_name(&self, mode: Mode) -> &'static str {
        match mode {
            Mode::External => "OFFBOARD",
            Mode::Hold => "HOLD",
            Mode::Position => "POSITION",
            Mode::Land => "LAND",
            Mode::Rtl => "RTL",
            Mode::Manual => "MANUAL/STABILIZE",
            Mode::Takeoff => "TAKEOFF",
        }
    }

    fn telemetry(&self) -> &'static [(u32, f64)] {
        // PX4 streams these on its onboard link already; asking makes the rates ours.
        &[
            (ids::LOCAL_POSITION_NED, 50.0),
            (ids::ATTITUDE, 50.0),
            (ids::EXTENDED_SYS_STATE, 5.0),
            (ids::SYS_STATUS, 2.0),
            (ids::ESTIMATOR_STATUS, 2.0),
            (ids::HOME_POSITION, 1.0),
        ]
    }

    fn estimator(&self) -> EstimatorReport {
        EstimatorReport::EstimatorStatus
    }

    fn takeoff_steps(&self) -> &'static [Step] {
        &[
            Step::Arm,
            Step::Takeoff,
            Step::Climb,
            Step::Prestream,
            Step::Mode(Mode::External),
        ]
    }

    fn takeoff(&self, climb: f64, home_amsl: f64) -> d::COMMAND_LONG_DATA {
        // param4 yaw NaN: keep the heading; param7: altitude AMSL.
        command(
            d::MavCmd::MAV_CMD_NAV_TAKEOFF,
            [
                0.0,
                0.0,
                0.0,
                f32::NAN,
                f32::NAN,
                f32::NAN,
                (home_amsl + climb) as f32,
            ],
        )
    }

    fn takeoff_done(&self) -> TakeoffDone {
        TakeoffDone::OwnMode
    }

    fn fails_safe_on_stream_loss(&self) -> bool {
        true
    }

    fn mode_sticks_after_landing(&self) -> bool {
        true
    }
}
