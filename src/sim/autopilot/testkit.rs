//! Helpers for the autopilot's unit tests: commands and setpoints as the companion sends
//! them, and sim time flown with or without a setpoint stream.

use super::{Autopilot, AutopilotConfig, Personality};
use crate::link::dialect::{self as d, MavMessage as Msg};

pub(super) fn cmd(command: d::MavCmd, p: [f32; 7]) -> Msg {
    Msg::COMMAND_LONG(d::COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        command,
        target_system: 1,
        target_component: 1,
        confirmation: 0,
    })
}

pub(super) fn target(x: f32, y: f32, z: f32) -> Msg {
    Msg::SET_POSITION_TARGET_LOCAL_NED(d::SET_POSITION_TARGET_LOCAL_NED_DATA {
        x,
        y,
        z,
        type_mask: d::PositionTargetTypemask::from_bits_truncate(0b1101_1111_1000),
        coordinate_frame: d::MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    })
}

pub(super) fn acks(out: &[Msg]) -> Vec<(d::MavCmd, d::MavResult)> {
    out.iter()
        .filter_map(|m| {
            if let Msg::COMMAND_ACK(a) = m {
                Some((a.command, a.result))
            } else {
                None
            }
        })
        .collect()
}

/// Runs for `secs` of sim time, streaming `sp` every 50 ms when given.
pub(super) fn fly(ap: &mut Autopilot, secs: f64, sp: Option<(f32, f32, f32)>) -> Vec<Msg> {
    let mut out = Vec::new();
    let steps = (secs / 0.004).round() as usize;
    for i in 0..steps {
        if let Some((x, y, z)) = sp {
            if i % 12 == 0 {
                ap.handle(&target(x, y, z));
            }
        }
        out.extend(ap.step(0.004));
    }
    out
}

/// Pre-streams a hover setpoint for 1.2 s, then asks for OFFBOARD and arms.
pub(super) fn go_offboard(ap: &mut Autopilot) {
    fly(ap, 1.2, Some((0.0, 0.0, -2.0)));
    ap.handle(&cmd(
        d::MavCmd::MAV_CMD_DO_SET_MODE,
        [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ));
    ap.handle(&cmd(
        d::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ));
}

pub(super) fn px4() -> Autopilot {
    let mut ap = Autopilot::new(AutopilotConfig::new(Personality::Px4));
    fly(&mut ap, 3.0, None);
    assert!(ap.ready());
    ap
}

pub(super) fn offboard_hover(scenario: crate::sim::Scenario) -> Autopilot {
    let mut c = AutopilotConfig::new(Personality::Px4);
    c.scenario = scenario;
    let mut ap = Autopilot::new(c);
    fly(&mut ap, 3.0, None);
    go_offboard(&mut ap);
    fly(&mut ap, 5.0, Some((0.0, 0.0, -2.0)));
    ap
}
