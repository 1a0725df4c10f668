//! ArduPilot (ArduCopter): guided control.
//!
//! GUIDED first, on the ground; then arm and take off with `MAV_CMD_NAV_TAKEOFF` (altitude
//! above home); setpoints follow once airborne. ArduCopter sends its telemetry only when
//! asked, and keeps flying the last position target when the companion goes quiet: it has no
//! offboard-loss failsafe of its own for a companion, so the companion commands the safe
//! action itself.

use super::{command, Autopilot, EstimatorReport, Step, TakeoffDone};
use crate::link::dialect as d;
use crate::link::{ids, Mode, Personality};

/// The ArduPilot adapter.
#[derive(Clone, Copy, Debug, Default)]
pub struct ArduPilot;

impl Autopilot for ArduPilot {
    fn personality(&self) -> Personality {
        Personality::ArduPilot
    }

    fn name(&self) -> &'static str {
        "ArduPilot"
    }

    fn mode_name(&self, mode: Mode) -> &'static str {
        match mode {
            Mode::External => "GUIDED",
            Mode::Hold => "LOITER",
            Mode::Position => "POSHOLD",
            Mode::Land => "LAND",
            Mode::Rtl => "RTL",
            Mode::Manual => "MANUAL/STABILIZE",
            Mode::Takeoff => "TAKEOFF",
        }
    }

    fn telemetry(&self) -> &'static [(u32, f64)] {
        &[
            (ids::LOCAL_POSITION_NED, 50.0),
            (ids::ATTITUDE, 50.0),
            (ids::EXTENDED_SYS_STATE, 5.0),
            (ids::SYS_STATUS, 2.0),
            (ids::EKF_STATUS_REPORT, 2.0),
            (ids::HOME_POSITION, 1.0),
        ]
    }

    fn estimator(&self) -> EstimatorReport {
        EstimatorReport::EkfStatusReport
    }

    fn takeoff_steps(&self) -> &'static [Step] {
        &[
            Step::Mode(Mode::External),
            Step::Arm,
            Step::Takeoff,
            Step::Climb,
            Step::Prestream,
        ]
    }

    fn takeoff(&self, climb: f64, _home_amsl: f64) -> d::COMMAND_LONG_DATA {
        command(
            d::MavCmd::MAV_CMD_NAV_TAKEOFF,
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, climb as f32],
        )
    }

    fn takeoff_done(&self) -> TakeoffDone {
        TakeoffDone::Climbed
    }

    fn fails_safe_on_stream_loss(&self) -> bool {
        false
    }

    fn mode_sticks_after_landing(&self) -> bool {
        false
    }
}
