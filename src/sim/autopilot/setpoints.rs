//! SET_POSITION_TARGET_LOCAL_NED: the companion's setpoints as PX4 reads them (local NED or
//! body frame, `type_mask` honoured per group), the stream's liveness (more than 2 Hz over
//! the last second) and, where the rules say so, the return to the companion's mode when a
//! stream resumes after an offboard-loss failsafe.

use super::{Autopilot, Mode, Target};
use crate::coord::Ned;
use crate::link::dialect as d;
use crate::sim::vehicle::Setpoint;

impl Autopilot {
    /// Setpoints arrived at more than 2 Hz over the last second (PX4's offboard condition).
    pub(super) fn stream_live(&self) -> bool {
        self.setpoint_times
            .iter()
            .filter(|t| self.now - **t <= 1.0)
            .count()
            > 2
    }

    /// Seconds since the last setpoint (infinite before the first).
    pub(super) fn last_setpoint_age(&self) -> f64 {
        self.setpoint_times
            .back()
            .map_or(f64::INFINITY, |t| self.now - t)
    }

    /// One setpoint from the companion: the new target, unless its frame is not one the
    /// stacks use or it ignores every group.
    pub(super) fn setpoint(&mut self, s: &d::SET_POSITION_TARGET_LOCAL_NED_DATA) {
        use d::PositionTargetTypemask as T;
        let frame = s.coordinate_frame;
        // PX4 honours MAV_FRAME_BODY_NED (8) still, though MAVLink deprecates it.
        #[allow(deprecated)]
        let body = d::MavFrame::MAV_FRAME_BODY_NED;
        if frame != d::MavFrame::MAV_FRAME_LOCAL_NED && frame != body {
            // Other frames are dropped without an ack, as PX4 does.
            return;
        }
        let m = s.type_mask;
        // An ignore bit inside a group drops the whole group (PX4).
        let group = |bits: [T; 3]| !bits.iter().any(|b| m.contains(*b));
        let pos = group([
            T::POSITION_TARGET_TYPEMASK_X_IGNORE,
            T::POSITION_TARGET_TYPEMASK_Y_IGNORE,
            T::POSITION_TARGET_TYPEMASK_Z_IGNORE,
        ]);
        let vel = group([
            T::POSITION_TARGET_TYPEMASK_VX_IGNORE,
            T::POSITION_TARGET_TYPEMASK_VY_IGNORE,
            T::POSITION_TARGET_TYPEMASK_VZ_IGNORE,
        ]);
        let acc = group([
            T::POSITION_TARGET_TYPEMASK_AX_IGNORE,
            T::POSITION_TARGET_TYPEMASK_AY_IGNORE,
            T::POSITION_TARGET_TYPEMASK_AZ_IGNORE,
        ]) && !m.contains(T::POSITION_TARGET_TYPEMASK_FORCE_SET);
        let v3 = |x: f32, y: f32, z: f32| Ned {
            north: f64::from(x),
            east: f64::from(y),
            down: f64::from(z),
        };
        let mut sp = Setpoint {
            position: pos.then(|| v3(s.x, s.y, s.z)),
            velocity: vel.then(|| v3(s.vx, s.vy, s.vz)),
            acceleration: acc.then(|| v3(s.afx, s.afy, s.afz)),
        };
        if frame == body {
            // Body frame: offsets turned by the vehicle's yaw, from the vehicle.
            let (s, c) = self.yaw.sin_cos();
            if let Some(p) = sp.position.as_mut() {
                let (f, r) = (p.north, p.east);
                p.north = self.vehicle.p.north + c * f - s * r;
                p.east = self.vehicle.p.east + s * f + c * r;
                p.down += self.vehicle.p.down;
            }
            if let Some(v) = sp.velocity.as_mut() {
                let (f, r) = (v.north, v.east);
                v.north = c * f - s * r;
                v.east = s * f + c * r;
            }
        }
        let yaw = (!m.contains(T::POSITION_TARGET_TYPEMASK_YAW_IGNORE))
            .then_some(f64::from(s.yaw))
            .filter(|y| y.is_finite());
        let yaw_rate = (!m.contains(T::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE))
            .then_some(f64::from(s.yaw_rate))
            .filter(|y| y.is_finite());
        if sp.position.is_none() && sp.velocity.is_none() && sp.acceleration.is_none() {
            return;
        }
        self.target = Target {
            velocity_only: sp.position.is_none(),
            sp,
            yaw,
            yaw_rate,
        };
        if self.last_setpoint_age() > 0.5 {
            self.stream_since = self.now;
        }
        self.setpoint_times.push_back(self.now);
        while self
            .setpoint_times
            .front()
            .is_some_and(|t| self.now - *t > 2.0)
        {
            self.setpoint_times.pop_front();
        }
        // A resumed stream takes the vehicle back to the companion's mode by itself after an
        // offboard-loss failsafe (PX4).
        if self.rules.setpoint_loss.is_some_and(|l| l.resume_on_stream)
            && self.failsafe
            && self.vehicle.armed
            && self.stream_live()
        {
            self.failsafe = false;
            self.set_mode(Mode::External);
            self.text(
                d::MavSeverity::MAV_SEVERITY_INFO,
                "Offboard control regained",
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::testkit::*;
    use crate::link::dialect::{self as d, MavMessage as Msg};

    #[test]
    fn type_mask_groups_and_frames_follow_px4() {
        let mut ap = px4();
        let with_mask = |bits: u16, frame: d::MavFrame| {
            Msg::SET_POSITION_TARGET_LOCAL_NED(d::SET_POSITION_TARGET_LOCAL_NED_DATA {
                x: 1.0,
                y: 2.0,
                z: -3.0,
                vx: 0.5,
                type_mask: d::PositionTargetTypemask::from_bits_truncate(bits),
                coordinate_frame: frame,
                ..Default::default()
            })
        };
        // Position and velocity, yaw ignored.
        ap.handle(&with_mask(
            0b1100_0000_0000 | 0b1_1100_0000,
            d::MavFrame::MAV_FRAME_LOCAL_NED,
        ));
        assert!(
            ap.target.sp.position.is_some()
                && ap.target.sp.velocity.is_some()
                && ap.target.sp.acceleration.is_none()
        );
        // One ignore bit inside the position group drops the whole group.
        ap.handle(&with_mask(
            0b0000_0001 | 0b1_1100_0000,
            d::MavFrame::MAV_FRAME_LOCAL_NED,
        ));
        assert!(ap.target.sp.position.is_none() && ap.target.sp.velocity.is_some());
        // Other frames are dropped without an ack.
        let before = ap.target;
        ap.handle(&with_mask(0, d::MavFrame::MAV_FRAME_GLOBAL));
        assert_eq!(ap.target, before);
        assert!(acks(&fly(&mut ap, 0.01, None)).is_empty());
    }
}
