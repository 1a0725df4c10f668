//! Stepping the autopilot in sim time: the scenario's faults, the firmware's failsafes and
//! timers (setpoint loss, no takeoff, landing), the geofence, the setpoint each mode flies,
//! the vehicle's physics and yaw, and the telemetry that is due.

use super::{Autopilot, Mode};
use crate::coord::Ned;
use crate::link::dialect::{self as d, MavMessage as Msg};
use crate::sim::vehicle::Setpoint;

/// How fast the sim turns towards a yaw target, rad/s.
const MAX_YAW_RATE: f64 = 1.5;

impl Autopilot {
    /// The setpoint the current mode flies.
    fn mode_setpoint(&mut self) -> Setpoint {
        let here = self.vehicle.p;
        let hold = Setpoint {
            position: Some(self.hold_at),
            ..Setpoint::default()
        };
        match self.mode {
            Mode::External => {
                if let Some(timeout) = self.rules.velocity_timeout_param {
                    if self.target.velocity_only && self.last_setpoint_age() > self.param(timeout) {
                        // A velocity target stops after the timeout (ArduPilot GUID_TIMEOUT).
                        return Setpoint {
                            velocity: Some(Ned::default()),
                            position: None,
                            acceleration: None,
                        };
                    }
                }
                if self.target.sp.position.is_none() && self.target.sp.velocity.is_none() {
                    return hold;
                }
                self.target.sp
            }
            Mode::Hold | Mode::Manual => hold,
            // A pilot with sticks centred holds.
            Mode::Position if self.rc_present => hold,
            Mode::Position => {
                // No RC: nothing holds the altitude and the vehicle sinks (PX4 with
                // COM_OBL_RC_ACT = 0 and no RC).
                Setpoint {
                    velocity: Some(Ned {
                        north: 0.0,
                        east: 0.0,
                        down: 0.5,
                    }),
                    ..Setpoint::default()
                }
            }
            Mode::Takeoff => {
                // The target is AMSL (true height above the ground); the controller flies
                // the local estimate, which is off by the ground drift: the target in the
                // local frame moves with it. Done, PX4 holds where its estimate then is.
                let top = self.config.ground_z - self.takeoff_alt;
                let local_top = top + self.ground_drift;
                if here.down <= top + 0.1 {
                    self.set_mode(Mode::Hold);
                }
                Setpoint {
                    position: Some(Ned {
                        down: local_top,
                        ..self.hold_at
                    }),
                    ..Setpoint::default()
                }
            }
            Mode::Land => Setpoint {
                position: Some(Ned {
                    down: here.down,
                    ..self.hold_at
                }),
                velocity: Some(Ned {
                    north: 0.0,
                    east: 0.0,
                    down: 0.7,
                }),
                acceleration: None,
            },
            Mode::Rtl => {
                let home = Ned {
                    north: 0.0,
                    east: 0.0,
                    down: self.config.ground_z,
                };
                let d = (here.north - home.north).hypot(here.east - home.east);
                if d > 0.3 {
                    let alt = self.config.ground_z - self.param("RTL_RETURN_ALT").max(2.0);
                    Setpoint {
                        position: Some(Ned {
                            down: here.down.min(alt),
                            ..home
                        }),
                        ..Setpoint::default()
                    }
                } else {
                    self.hold_at = Ned {
                        down: here.down,
                        ..home
                    };
                    self.set_mode(Mode::Land);
                    hold
                }
            }
        }
    }

    /// Advances the sim by `dt` seconds (physics, timers, failsafes) and returns the messages
    /// due (telemetry, acks, status texts).
    pub fn step(&mut self, dt: f64) -> Vec<Msg> {
        self.now += dt;
        self.wander_step(dt);
        self.ground_drift_step(dt);
        if !self.config.scenario.deferred.is_empty() {
            if let Some(t0) = self.config.mission_start.0.get().copied() {
                self.config.scenario.resolve(t0);
            }
        }
        self.faults();
        let wind = self.config.scenario.wind_at(self.now);
        // Setpoint loss in the companion's mode (PX4: no setpoint for COM_OF_LOSS_T while
        // flying offboard): the failsafe the action parameter picks.
        if let Some(loss) = self.rules.setpoint_loss {
            if self.vehicle.armed
                && self.mode == Mode::External
                && self.last_setpoint_age() > self.param(loss.timeout_param)
            {
                let act = self.param(loss.action_param) as i64;
                self.failsafe = true;
                self.restore = Some(Mode::External);
                self.set_mode(if act == loss.hold_value {
                    Mode::Hold
                } else {
                    Mode::Position
                });
                self.text(
                    d::MavSeverity::MAV_SEVERITY_WARNING,
                    "Failsafe: offboard control lost",
                );
            }
        }
        // PX4 shows the companion's mode again after landing when it flew in it.
        if self.mode == Mode::External && self.rules.restore_mode_after_disarm {
            self.restore = Some(Mode::External);
        }
        self.check_fence();
        let mut sp = self.mode_setpoint();
        if self.now < self.spool_until && self.vehicle.on_the_ground() {
            // Spooling up: no thrust to climb yet.
            sp = Setpoint {
                position: Some(self.vehicle.p),
                ..Setpoint::default()
            };
        }
        // The controller flies the estimate: a drifting estimate moves the true vehicle.
        let e = self.estimate_error();
        if let Some(p) = sp.position.as_mut() {
            p.north -= e.north;
            p.east -= e.east;
            p.down -= e.down;
        }
        self.vehicle.step(&sp, wind, dt);
        // Yaw: towards the target yaw at most MAX_YAW_RATE, or at the target rate, in the
        // companion's mode only; airborne only.
        if self.mode == Mode::External && self.vehicle.armed && !self.vehicle.on_the_ground() {
            let rate = match (self.target.yaw, self.target.yaw_rate) {
                (Some(y), _) => {
                    let e = crate::coord::wrap_angle(y - self.yaw);
                    (e / dt).clamp(-MAX_YAW_RATE, MAX_YAW_RATE)
                }
                (None, Some(r)) => r.clamp(-MAX_YAW_RATE, MAX_YAW_RATE),
                (None, None) => 0.0,
            };
            self.yaw = crate::coord::wrap_angle(self.yaw + rate * dt);
        }
        if self.vehicle.armed && !self.vehicle.on_the_ground() {
            self.was_airborne = true;
            self.flew = true;
        }
        // Landed after a landing: disarm.
        if self.vehicle.armed
            && self.was_airborne
            && self.vehicle.landed()
            && matches!(self.mode, Mode::Land | Mode::Position | Mode::Rtl)
        {
            self.disarm();
        }
        // An armed vehicle that does not take off in time disarms (PX4 COM_DISARM_PRFLT).
        if let Some(limit) = self.rules.disarm_without_takeoff_param {
            if self.vehicle.armed
                && !self.was_airborne
                && self.now - self.armed_at > self.param(limit)
            {
                self.text(d::MavSeverity::MAV_SEVERITY_INFO, "Disarmed: no takeoff");
                self.disarm();
            }
        }
        self.battery = (self.battery
            - dt * if self.vehicle.armed {
                1.0 / 1200.0
            } else {
                0.0
            })
        .max(0.0);
        let mut out = std::mem::take(&mut self.outbox);
        out.extend(self.timesync_due());
        let due: Vec<u32> = self
            .intervals
            .iter()
            .filter(|(id, iv)| {
                self.last_sent
                    .get(id)
                    .is_none_or(|t| self.now - t + 1e-9 >= **iv)
            })
            .map(|(id, _)| *id)
            .collect();
        for id in due {
            if let Some(m) = self.message(id) {
                out.push(m);
            }
            self.last_sent.insert(id, self.now);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::super::testkit::*;
    use super::super::{Autopilot, AutopilotConfig};
    use crate::link::dialect::{self as d, MavMessage as Msg};
    use crate::link::ids;
    use crate::sim::{Mode, Personality};

    #[test]
    fn px4_fails_safe_when_the_stream_stops_and_resumes_by_itself() {
        let mut ap = px4();
        go_offboard(&mut ap);
        fly(&mut ap, 5.0, Some((0.0, 0.0, -2.0)));
        let stop = ap.now;
        let mut when = None;
        for _ in 0..500 {
            ap.step(0.004);
            if ap.mode != Mode::External && when.is_none() {
                when = Some(ap.now - stop);
            }
        }
        let when = when.expect("fails safe");
        assert!((0.9..=1.5).contains(&when), "after {when} s");
        assert_eq!(ap.mode, Mode::Hold, "COM_OBL_RC_ACT = 5 holds");
        assert!(
            (ap.vehicle.p.down + 2.0).abs() < 0.2,
            "holding, not sinking"
        );
        fly(&mut ap, 1.0, Some((0.0, 0.0, -2.0)));
        assert_eq!(
            ap.mode,
            Mode::External,
            "a resumed stream takes it back to OFFBOARD"
        );
        // Land: it lands, disarms, and shows OFFBOARD again.
        ap.handle(&cmd(d::MavCmd::MAV_CMD_NAV_LAND, [0.0; 7]));
        fly(&mut ap, 8.0, None);
        assert!(!ap.vehicle.armed && ap.vehicle.on_the_ground());
        assert_eq!(ap.mode, Mode::External);
    }

    /// Seconds from an accepted NAV_TAKEOFF to the first 5 cm of climb.
    fn first_climb(personality: Personality) -> f64 {
        let mut ap = Autopilot::new(AutopilotConfig::new(personality));
        fly(&mut ap, 25.0, None);
        let (mode, alt) = match personality {
            Personality::Px4 => (0.0, f32::NAN),
            Personality::ArduPilot => (4.0, 1.0),
        };
        if personality == Personality::ArduPilot {
            ap.handle(&cmd(
                d::MavCmd::MAV_CMD_DO_SET_MODE,
                [1.0, mode, 0.0, 0.0, 0.0, 0.0, 0.0],
            ));
        }
        ap.handle(&cmd(
            d::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ));
        ap.handle(&cmd(
            d::MavCmd::MAV_CMD_NAV_TAKEOFF,
            [0.0, 0.0, 0.0, f32::NAN, 0.0, 0.0, alt],
        ));
        let (z0, t0) = (ap.vehicle.p.down, ap.now);
        let out = ap.step(0.004);
        assert!(
            out.iter().any(|m| matches!(m, Msg::COMMAND_ACK(a)
                if a.result == d::MavResult::MAV_RESULT_ACCEPTED)),
            "{out:?}"
        );
        while ap.vehicle.p.down > z0 - 0.05 {
            assert!(ap.now - t0 < 10.0, "no climb");
            ap.step(0.004);
        }
        ap.now - t0
    }

    #[test]
    fn takeoff_timing_matches_the_real_stacks() {
        // ArduCopter 4.7 SITL: the first 5 cm of climb 2.8–3.4 s after the takeoff is
        // accepted (the motors spool up first; 3.27 s mean over six flights of this
        // companion); PX4 SIH climbs at once.
        let ap = first_climb(Personality::ArduPilot);
        assert!((ap - 3.1).abs() <= 0.2, "ArduPilot: {ap:.2} s");
        let px4 = first_climb(Personality::Px4);
        assert!(px4 < 0.6, "PX4: {px4:.2} s");
        eprintln!("first 5 cm of climb after the takeoff: ArduPilot {ap:.2} s, PX4 {px4:.2} s");
    }

    #[test]
    fn yaw_targets_turn_the_vehicle_and_attitude_reports_it() {
        let mut ap = px4();
        go_offboard(&mut ap);
        fly(&mut ap, 4.0, Some((0.0, 0.0, -2.0)));
        let face = |yaw: f32| {
            Msg::SET_POSITION_TARGET_LOCAL_NED(d::SET_POSITION_TARGET_LOCAL_NED_DATA {
                z: -2.0,
                yaw,
                type_mask: d::PositionTargetTypemask::from_bits_truncate(0b1001_1111_1000),
                coordinate_frame: d::MavFrame::MAV_FRAME_LOCAL_NED,
                ..Default::default()
            })
        };
        for _ in 0..(3.0 / 0.05) as usize {
            ap.handle(&face(1.2));
            for _ in 0..12 {
                ap.step(0.004);
            }
        }
        assert!((ap.yaw - 1.2).abs() < 0.01, "{}", ap.yaw);
        let Some(Msg::ATTITUDE(a)) = ap.message(ids::ATTITUDE) else {
            panic!("attitude")
        };
        assert!((f64::from(a.yaw) - 1.2).abs() < 0.01);
    }
}
