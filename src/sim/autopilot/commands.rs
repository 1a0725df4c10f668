//! COMMAND_LONG, each answered with a COMMAND_ACK: arming and disarming (force with param2 =
//! 21196), DO_SET_MODE, NAV_TAKEOFF, NAV_LAND, NAV_RETURN_TO_LAUNCH, SET_MESSAGE_INTERVAL and
//! REQUEST_MESSAGE; any other command is UNSUPPORTED. Which are refused in which state, and
//! how a takeoff flies, are the firmware's [`Rules`](super::Rules).

use super::rules::Takeoff;
use super::{Autopilot, Mode, Target};
use crate::coord::Ned;
use crate::link::dialect::{self as d, MavMessage as Msg};
use crate::link::ids;
use crate::sim::vehicle::Setpoint;

impl Autopilot {
    /// The answer to a command from system `to.0`, component `to.1`, addressed to it as
    /// both stacks address theirs (another sender's answer is not the companion's).
    fn ack(&mut self, to: (u8, u8), command: d::MavCmd, result: d::MavResult) {
        self.outbox.push(Msg::COMMAND_ACK(d::COMMAND_ACK_DATA {
            command,
            result,
            target_system: to.0,
            target_component: to.1,
            ..Default::default()
        }));
    }

    /// One command from system `from.0`, component `from.1` (the companion, or a ground
    /// station).
    pub(super) fn command(&mut self, from: (u8, u8), c: &d::COMMAND_LONG_DATA) {
        use d::MavCmd as C;
        use d::MavResult as R;
        match c.command {
            C::MAV_CMD_COMPONENT_ARM_DISARM => {
                if c.param1 >= 0.5 {
                    self.arm(from, c.command)
                } else {
                    let force = (c.param2 - 21196.0).abs() < 0.5;
                    if self.vehicle.armed && !self.vehicle.on_the_ground() && !force {
                        self.text(
                            d::MavSeverity::MAV_SEVERITY_CRITICAL,
                            "Disarming denied: not landed",
                        );
                        return self.ack(from, c.command, R::MAV_RESULT_DENIED);
                    }
                    self.disarm();
                    self.ack(from, c.command, R::MAV_RESULT_ACCEPTED)
                }
            }
            C::MAV_CMD_DO_SET_MODE => {
                let Some(m) = self.rules.modes.decode(c.param2, c.param3) else {
                    return self.ack(from, c.command, R::MAV_RESULT_UNSUPPORTED);
                };
                if self.rules.companion_mode_needs_stream
                    && m == Mode::External
                    && self.vehicle.armed
                    && !self.stream_live()
                {
                    self.text(
                        d::MavSeverity::MAV_SEVERITY_CRITICAL,
                        "Switching to Offboard is currently not available",
                    );
                    return self.ack(from, c.command, R::MAV_RESULT_TEMPORARILY_REJECTED);
                }
                self.failsafe = false;
                self.set_mode(m);
                self.ack(from, c.command, R::MAV_RESULT_ACCEPTED)
            }
            C::MAV_CMD_NAV_TAKEOFF => {
                let result = self.takeoff(c.param7);
                self.ack(from, c.command, result)
            }
            C::MAV_CMD_NAV_LAND => {
                self.set_mode(Mode::Land);
                self.ack(from, c.command, R::MAV_RESULT_ACCEPTED)
            }
            C::MAV_CMD_NAV_RETURN_TO_LAUNCH => {
                self.set_mode(Mode::Rtl);
                self.ack(from, c.command, R::MAV_RESULT_ACCEPTED)
            }
            C::MAV_CMD_SET_MESSAGE_INTERVAL => {
                let id = c.param1 as u32;
                if self.rules.heartbeat_rate_fixed && id == ids::HEARTBEAT {
                    return self.ack(from, c.command, R::MAV_RESULT_FAILED);
                }
                let us = c.param2;
                if us < 0.0 {
                    self.intervals.remove(&id);
                } else if us == 0.0 {
                    self.intervals.insert(id, 0.5);
                } else {
                    self.intervals.insert(id, f64::from(us) * 1e-6);
                }
                self.ack(from, c.command, R::MAV_RESULT_ACCEPTED)
            }
            C::MAV_CMD_REQUEST_MESSAGE => {
                let id = c.param1 as u32;
                match self.message(id) {
                    Some(m) => {
                        self.ack(from, c.command, R::MAV_RESULT_ACCEPTED);
                        self.outbox.push(m);
                    }
                    None => self.ack(from, c.command, R::MAV_RESULT_DENIED),
                }
            }
            other => self.ack(from, other, R::MAV_RESULT_UNSUPPORTED),
        }
    }

    /// Arming: refused without a valid estimate, by the scenario's failing pre-arm check,
    /// and (where the rules say so) in the companion's mode without a live stream.
    fn arm(&mut self, from: (u8, u8), command: d::MavCmd) {
        use d::MavResult as R;
        if self.vehicle.armed {
            return self.ack(from, command, R::MAV_RESULT_ACCEPTED);
        }
        if !self.ready() {
            self.text(
                d::MavSeverity::MAV_SEVERITY_CRITICAL,
                "Arming denied: no valid position estimate",
            );
            return self.ack(from, command, R::MAV_RESULT_DENIED);
        }
        if let Some(why) = self.config.scenario.deny_arming.clone() {
            let t = format!("Arming denied: {why}");
            self.text(d::MavSeverity::MAV_SEVERITY_CRITICAL, &t[..t.len().min(50)]);
            return self.ack(from, command, R::MAV_RESULT_DENIED);
        }
        if self.rules.arm_needs_stream && self.mode == Mode::External && !self.stream_live() {
            self.text(
                d::MavSeverity::MAV_SEVERITY_CRITICAL,
                "Arming denied: offboard signal lost",
            );
            return self.ack(from, command, R::MAV_RESULT_TEMPORARILY_REJECTED);
        }
        self.vehicle.armed = true;
        self.armed_at = self.now;
        self.was_airborne = false;
        self.hold_at = self.vehicle.p;
        self.text(d::MavSeverity::MAV_SEVERITY_INFO, "Armed");
        self.ack(from, command, R::MAV_RESULT_ACCEPTED)
    }

    /// NAV_TAKEOFF to `param7` (AMSL or above home, as the rules say; none given:
    /// `MIS_TAKEOFF_ALT`, at least 2.5 m). Refused disarmed.
    fn takeoff(&mut self, param7: f32) -> d::MavResult {
        use d::MavResult as R;
        if !self.vehicle.armed {
            return R::MAV_RESULT_TEMPORARILY_REJECTED;
        }
        let above = self.rules.takeoff_above_home(param7, self.config.origin.2);
        let alt = if above.is_finite() && above > 0.0 {
            above
        } else {
            self.param("MIS_TAKEOFF_ALT").max(2.5)
        };
        self.takeoff_alt = alt;
        match self.rules.takeoff {
            Takeoff::OwnMode => self.set_mode(Mode::Takeoff),
            Takeoff::InCompanionMode => {
                if self.mode != Mode::External {
                    return R::MAV_RESULT_TEMPORARILY_REJECTED;
                }
                // Spool up, climb, then hold (still in the companion's mode). Above home,
                // which ArduCopter sets where it armed, in its own estimate: a target in the
                // local frame the controller flies.
                self.spool_until = self.now + self.config.takeoff_delay;
                let ground = self.vehicle.p.down + self.estimate_error().down;
                self.target = Target {
                    sp: Setpoint {
                        position: Some(Ned {
                            down: ground - alt,
                            ..self.vehicle.p
                        }),
                        ..Setpoint::default()
                    },
                    velocity_only: false,
                    ..Target::default()
                };
            }
        }
        R::MAV_RESULT_ACCEPTED
    }

    /// Disarms, showing the mode to restore when the rules say so (PX4 shows the last mode
    /// again after landing and disarming).
    pub(super) fn disarm(&mut self) {
        if self.vehicle.armed {
            self.vehicle.armed = false;
            self.text(d::MavSeverity::MAV_SEVERITY_INFO, "Disarmed");
            if self.rules.restore_mode_after_disarm {
                if let Some(m) = self.restore.take() {
                    self.mode = m;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::testkit::*;
    use super::super::{Autopilot, AutopilotConfig};
    use crate::link::dialect::{self as d, MavMessage as Msg};
    use crate::sim::{Mode, Personality};

    #[test]
    fn px4_flies_offboard_after_prestreaming() {
        let mut ap = px4();
        go_offboard(&mut ap);
        let out = fly(&mut ap, 6.0, Some((1.0, 0.0, -2.0)));
        assert_eq!(
            acks(&out),
            vec![
                (
                    d::MavCmd::MAV_CMD_DO_SET_MODE,
                    d::MavResult::MAV_RESULT_ACCEPTED
                ),
                (
                    d::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                    d::MavResult::MAV_RESULT_ACCEPTED
                )
            ]
        );
        assert_eq!(ap.mode, Mode::External);
        assert!(
            (ap.vehicle.p.north - 1.0).abs() < 0.1 && (ap.vehicle.p.down + 2.0).abs() < 0.1,
            "{:?}",
            ap.vehicle.p
        );
    }

    #[test]
    fn px4_offboard_refusals() {
        let mut ap = px4();
        // Disarmed: OFFBOARD is accepted with no stream at all.
        ap.handle(&cmd(
            d::MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ));
        // ... but arming in it without a stream is refused.
        ap.handle(&cmd(
            d::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ));
        let out = fly(&mut ap, 0.1, None);
        assert_eq!(
            acks(&out),
            vec![
                (
                    d::MavCmd::MAV_CMD_DO_SET_MODE,
                    d::MavResult::MAV_RESULT_ACCEPTED
                ),
                (
                    d::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                    d::MavResult::MAV_RESULT_TEMPORARILY_REJECTED
                )
            ]
        );
        assert_eq!(ap.mode, Mode::External);
        // Armed in hold, OFFBOARD without a stream is refused.
        ap.handle(&cmd(
            d::MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, 4.0, 3.0, 0.0, 0.0, 0.0, 0.0],
        ));
        ap.handle(&cmd(
            d::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ));
        ap.handle(&cmd(
            d::MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ));
        let out = fly(&mut ap, 0.1, None);
        assert_eq!(
            acks(&out)[2],
            (
                d::MavCmd::MAV_CMD_DO_SET_MODE,
                d::MavResult::MAV_RESULT_TEMPORARILY_REJECTED
            )
        );
        // An armed vehicle that never takes off disarms after COM_DISARM_PRFLT.
        fly(&mut ap, 10.5, None);
        assert!(!ap.vehicle.armed);
        // Heartbeat interval requests fail.
        ap.handle(&cmd(
            d::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [0.0, 100000.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ));
        assert_eq!(
            acks(&fly(&mut ap, 0.01, None)),
            vec![(
                d::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                d::MavResult::MAV_RESULT_FAILED
            )]
        );
    }

    #[test]
    fn ardupilot_streams_only_when_asked_and_takes_off_in_guided() {
        let mut ap = Autopilot::new(AutopilotConfig::new(Personality::ArduPilot));
        let out = fly(&mut ap, 2.0, None);
        // Its own TIMESYNC requests (every 10 s) are not telemetry.
        assert!(
            out.iter()
                .all(|m| matches!(m, Msg::HEARTBEAT(_) | Msg::TIMESYNC(_))),
            "only heartbeats until asked"
        );
        ap.handle(&cmd(
            d::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [32.0, 20000.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ));
        fly(&mut ap, 20.0, None);
        let out = fly(&mut ap, 1.0, None);
        assert!(
            out.iter()
                .filter(|m| matches!(m, Msg::LOCAL_POSITION_NED(_)))
                .count()
                >= 45
        );
        ap.handle(&cmd(
            d::MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ));
        ap.handle(&cmd(
            d::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ));
        ap.handle(&cmd(
            d::MavCmd::MAV_CMD_NAV_TAKEOFF,
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0],
        ));
        fly(&mut ap, 5.0, None);
        assert!(
            (ap.vehicle.p.down - (0.15 - 2.0)).abs() < 0.1,
            "{:?}",
            ap.vehicle.p
        );
        // A stopped position stream just holds the last target.
        fly(&mut ap, 3.0, Some((1.0, 1.0, -1.85)));
        fly(&mut ap, 5.0, None);
        assert_eq!(ap.mode, Mode::External);
        assert!((ap.vehicle.p.north - 1.0).abs() < 0.1);
        ap.handle(&cmd(
            d::MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, 9.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ));
        fly(&mut ap, 6.0, None);
        assert!(!ap.vehicle.armed, "LAND disarms on the ground");
    }
}
