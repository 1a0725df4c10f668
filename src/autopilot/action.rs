//! Actions: the commands the companion sends (`COMMAND_LONG`), built from what they mean.
//!
//! A builder gives the command with its seven parameters as MAVLink defines them; a
//! [`Command`] turns it into the message for one vehicle and one attempt (the target and the
//! `confirmation` count, 0 on the first try, are filled in when sent), and a
//! [`super::telemetry::CommandAck`] says whether it answers it. The commands whose
//! parameters differ between the stacks (takeoff, mode switch, the safe actions) are the
//! adapters' ([`super::Autopilot`]), built from these.

use crate::link::dialect as d;
use crate::link::Message;

/// A command for the autopilot, ready to be addressed and sent.
#[derive(Clone, Debug, PartialEq)]
pub struct Command(d::COMMAND_LONG_DATA);

impl Command {
    /// The message for `target` (system, component), try `attempt` (0 first; counted in
    /// `confirmation`, at most 255).
    pub fn message(&self, target: (u8, u8), attempt: u32) -> Message {
        let mut c = self.0.clone();
        c.target_system = target.0;
        c.target_component = target.1;
        c.confirmation = attempt.min(255) as u8;
        Message::COMMAND_LONG(c)
    }

    /// Whether an answer to command `cmd` answers this one.
    pub(super) fn is(&self, cmd: d::MavCmd) -> bool {
        self.0.command == cmd
    }
}

impl From<d::COMMAND_LONG_DATA> for Command {
    fn from(c: d::COMMAND_LONG_DATA) -> Self {
        Command(c)
    }
}

/// A `COMMAND_LONG` with its seven parameters; the target is filled in when sent.
pub fn command(cmd: d::MavCmd, p: [f32; 7]) -> d::COMMAND_LONG_DATA {
    d::COMMAND_LONG_DATA {
        command: cmd,
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        ..Default::default()
    }
}

/// `MAV_CMD_SET_MESSAGE_INTERVAL` for a message at `hz`.
pub fn message_interval(id: u32, hz: f64) -> d::COMMAND_LONG_DATA {
    command(
        d::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        [id as f32, (1e6 / hz) as f32, 0.0, 0.0, 0.0, 0.0, 0.0],
    )
}

/// `MAV_CMD_REQUEST_MESSAGE` for one message.
pub fn request_message(id: u32) -> d::COMMAND_LONG_DATA {
    command(
        d::MavCmd::MAV_CMD_REQUEST_MESSAGE,
        [id as f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    )
}

/// Arm (`true`) or disarm.
pub fn arm(on: bool) -> d::COMMAND_LONG_DATA {
    command(
        d::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [f32::from(u8::from(on)), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    )
}

/// `MAV_CMD_NAV_LAND` where the vehicle is.
pub fn land() -> d::COMMAND_LONG_DATA {
    command(d::MavCmd::MAV_CMD_NAV_LAND, [0.0; 7])
}

/// `MAV_CMD_NAV_RETURN_TO_LAUNCH`.
pub fn return_to_launch() -> d::COMMAND_LONG_DATA {
    command(d::MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH, [0.0; 7])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_command_is_addressed_and_counted_when_sent() {
        let c = Command::from(arm(true));
        let Message::COMMAND_LONG(m) = c.message((7, 1), 2) else {
            unreachable!()
        };
        assert_eq!(m.command, d::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM);
        assert_eq!((m.target_system, m.target_component), (7, 1));
        assert_eq!((m.confirmation, m.param1), (2, 1.0));
        let Message::COMMAND_LONG(m) = c.message((7, 1), 1000) else {
            unreachable!()
        };
        assert_eq!(m.confirmation, 255);
        assert!(c.is(d::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM));
        assert!(!c.is(d::MavCmd::MAV_CMD_NAV_LAND));
    }

    #[test]
    fn builders_put_their_parameters_where_mavlink_wants_them() {
        assert_eq!(arm(false).param1, 0.0);
        let r = request_message(242);
        assert_eq!(
            (r.command, r.param1),
            (d::MavCmd::MAV_CMD_REQUEST_MESSAGE, 242.0)
        );
        // 50 Hz is an interval of 20 000 us.
        let i = message_interval(32, 50.0);
        assert_eq!(
            (i.command, i.param1, i.param2),
            (d::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, 32.0, 20_000.0)
        );
        assert_eq!(land().command, d::MavCmd::MAV_CMD_NAV_LAND);
        assert_eq!(
            return_to_launch().command,
            d::MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH
        );
    }
}
