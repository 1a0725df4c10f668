//! Offboard control: the companion's setpoint as the autopilot takes it,
//! `SET_POSITION_TARGET_LOCAL_NED` in the local NED frame.
//!
//! A setpoint is a position with velocity and acceleration feed-forward, and a heading: a yaw
//! angle or a yaw rate, never both. Which fields the autopilot follows is the message's type
//! mask, a bit per ignored field; [`SetpointMask`] is the mask of a full setpoint as the
//! adapter gives it ([`super::Autopilot::full_setpoint_mask`], yaw angle, yaw rate ignored),
//! and a yaw-rate setpoint swaps the two yaw bits.

use crate::coord::Ned;
use crate::link::dialect as d;
use crate::link::Message;

/// Where the vehicle points: NED yaw (rad, from north, clockwise seen from above) or its rate
/// (rad/s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Heading {
    /// Hold this yaw, rad.
    Yaw(f64),
    /// Turn at this rate, rad/s.
    YawRate(f64),
}

/// A setpoint in the local NED frame (origin at the autopilot's local origin).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setpoint {
    /// Position, m.
    pub position: Ned,
    /// Velocity feed-forward, m/s.
    pub velocity: Ned,
    /// Acceleration feed-forward, m/s².
    pub acceleration: Ned,
    /// Heading.
    pub heading: Heading,
}

/// Which fields of a setpoint the autopilot follows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SetpointMask(d::PositionTargetTypemask);

impl SetpointMask {
    /// Position, velocity, acceleration and yaw; no yaw rate.
    pub const FULL: SetpointMask =
        SetpointMask(d::PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE);

    /// The type mask of a setpoint with `heading`: a yaw rate ignores the yaw instead of the
    /// yaw rate.
    fn for_heading(self, heading: Heading) -> d::PositionTargetTypemask {
        use d::PositionTargetTypemask as T;
        match heading {
            Heading::Yaw(_) => self.0,
            Heading::YawRate(_) => {
                (self.0 - T::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)
                    | T::POSITION_TARGET_TYPEMASK_YAW_IGNORE
            }
        }
    }
}

/// The message of setpoint `sp` for `target` (system, component), stamped with autopilot
/// time `boot` (s; `time_boot_ms` is its milliseconds).
pub fn setpoint_message(sp: &Setpoint, mask: SetpointMask, target: (u8, u8), boot: f64) -> Message {
    let (p, v, a) = (sp.position, sp.velocity, sp.acceleration);
    let (yaw, yaw_rate) = match sp.heading {
        Heading::Yaw(y) => (y, 0.0),
        Heading::YawRate(r) => (0.0, r),
    };
    Message::SET_POSITION_TARGET_LOCAL_NED(d::SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms: (boot * 1000.0) as u32,
        x: p.north as f32,
        y: p.east as f32,
        z: p.down as f32,
        vx: v.north as f32,
        vy: v.east as f32,
        vz: v.down as f32,
        afx: a.north as f32,
        afy: a.east as f32,
        afz: a.down as f32,
        yaw: yaw as f32,
        yaw_rate: yaw_rate as f32,
        type_mask: mask.for_heading(sp.heading),
        target_system: target.0,
        target_component: target.1,
        coordinate_frame: d::MavFrame::MAV_FRAME_LOCAL_NED,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use d::PositionTargetTypemask as T;

    fn ned(north: f64, east: f64, down: f64) -> Ned {
        Ned { north, east, down }
    }

    #[test]
    fn a_setpoint_is_local_ned_with_its_heading_and_mask() {
        let sp = Setpoint {
            position: ned(2.0, 1.0, -3.0),
            velocity: ned(0.2, 0.1, -0.3),
            acceleration: ned(0.0, 0.0, 0.5),
            heading: Heading::Yaw(1.5),
        };
        let Message::SET_POSITION_TARGET_LOCAL_NED(m) =
            setpoint_message(&sp, SetpointMask::FULL, (1, 1), 12.5)
        else {
            unreachable!()
        };
        assert_eq!((m.x, m.y, m.z), (2.0, 1.0, -3.0));
        assert_eq!((m.vx, m.vy, m.vz), (0.2, 0.1, -0.3));
        assert_eq!((m.afx, m.afy, m.afz), (0.0, 0.0, 0.5));
        assert_eq!((m.yaw, m.yaw_rate), (1.5, 0.0));
        assert_eq!(m.time_boot_ms, 12_500);
        assert_eq!((m.target_system, m.target_component), (1, 1));
        assert_eq!(m.coordinate_frame, d::MavFrame::MAV_FRAME_LOCAL_NED);
        assert!(m
            .type_mask
            .contains(T::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE));
        assert!(!m.type_mask.contains(T::POSITION_TARGET_TYPEMASK_YAW_IGNORE));
    }

    #[test]
    fn a_yaw_rate_setpoint_ignores_the_yaw_instead() {
        let sp = Setpoint {
            position: Ned::default(),
            velocity: Ned::default(),
            acceleration: Ned::default(),
            heading: Heading::YawRate(0.25),
        };
        let Message::SET_POSITION_TARGET_LOCAL_NED(m) =
            setpoint_message(&sp, SetpointMask::FULL, (1, 1), 0.0)
        else {
            unreachable!()
        };
        assert_eq!((m.yaw, m.yaw_rate), (0.0, 0.25));
        assert!(m.type_mask.contains(T::POSITION_TARGET_TYPEMASK_YAW_IGNORE));
        assert!(!m
            .type_mask
            .contains(T::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE));
    }
}
