//! The autopilots' flight modes as MAVLink carries them: which firmware a heartbeat comes
//! from, and how each encodes its modes in `custom_mode` and `DO_SET_MODE`. Protocol
//! conventions, kept in one place for the simulator and the companion alike.

use super::dialect as d;

/// Which autopilot firmware: PX4 or ArduPilot (copter).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Personality {
    /// PX4 (OFFBOARD).
    Px4,
    /// ArduPilot copter (GUIDED).
    ArduPilot,
}

/// Flight modes, named by what they do; each personality encodes them its own way.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// PX4 MANUAL / ArduPilot STABILIZE.
    Manual,
    /// PX4 POSCTL / ArduPilot POSHOLD: the pilot's sticks; with no RC it sinks.
    Position,
    /// PX4 AUTO.LOITER / ArduPilot LOITER: hold where it is.
    Hold,
    /// PX4 OFFBOARD / ArduPilot GUIDED: the companion's setpoints.
    External,
    /// PX4 AUTO.TAKEOFF.
    Takeoff,
    /// PX4 AUTO.LAND / ArduPilot LAND.
    Land,
    /// PX4 AUTO.RTL / ArduPilot RTL.
    Rtl,
}

impl Personality {
    /// `custom_mode` of the heartbeat.
    pub fn encode(self, m: Mode) -> u32 {
        match self {
            Personality::Px4 => {
                let (main, sub) = match m {
                    Mode::Manual => (1, 0),
                    Mode::Position => (3, 0),
                    Mode::Hold => (4, 3),
                    Mode::External => (6, 0),
                    Mode::Takeoff => (4, 2),
                    Mode::Land => (4, 6),
                    Mode::Rtl => (4, 5),
                };
                (main << 16) | (sub << 24)
            }
            Personality::ArduPilot => match m {
                Mode::Manual => 0,
                Mode::Position => 16,
                Mode::Hold => 5,
                Mode::External | Mode::Takeoff => 4,
                Mode::Land => 9,
                Mode::Rtl => 6,
            },
        }
    }

    /// The mode DO_SET_MODE asks for (`param2`, `param3`).
    pub fn decode(self, p2: f32, p3: f32) -> Option<Mode> {
        match self {
            Personality::Px4 => match (p2 as u32, p3 as u32) {
                (1, _) => Some(Mode::Manual),
                (2, _) | (3, _) => Some(Mode::Position),
                (6, _) => Some(Mode::External),
                (4, 2) => Some(Mode::Takeoff),
                (4, 3) => Some(Mode::Hold),
                (4, 5) => Some(Mode::Rtl),
                (4, 6) => Some(Mode::Land),
                _ => None,
            },
            Personality::ArduPilot => match p2 as u32 {
                0 => Some(Mode::Manual),
                16 => Some(Mode::Position),
                5 => Some(Mode::Hold),
                4 => Some(Mode::External),
                6 => Some(Mode::Rtl),
                9 => Some(Mode::Land),
                _ => None,
            },
        }
    }
}

impl Personality {
    /// The firmware a heartbeat's `autopilot` field names, if one of the two.
    pub fn of(autopilot: d::MavAutopilot) -> Option<Personality> {
        match autopilot {
            d::MavAutopilot::MAV_AUTOPILOT_PX4 => Some(Personality::Px4),
            d::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA => Some(Personality::ArduPilot),
            _ => None,
        }
    }

    /// The mode a heartbeat's `custom_mode` shows.
    pub fn mode_of(self, custom_mode: u32) -> Option<Mode> {
        match self {
            Personality::Px4 => self.decode(
                ((custom_mode >> 16) & 0xff) as f32,
                (custom_mode >> 24) as f32,
            ),
            Personality::ArduPilot => self.decode(custom_mode as f32, 0.0),
        }
    }

    /// `(param2, param3)` of the DO_SET_MODE that asks for `m`.
    pub fn set_mode_params(self, m: Mode) -> (f32, f32) {
        let c = self.encode(m);
        match self {
            Personality::Px4 => (((c >> 16) & 0xff) as f32, (c >> 24) as f32),
            Personality::ArduPilot => (c as f32, 0.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn modes_round_trip_through_heartbeats_and_set_mode() {
        let all = [
            Mode::Manual,
            Mode::Position,
            Mode::Hold,
            Mode::External,
            Mode::Takeoff,
            Mode::Land,
            Mode::Rtl,
        ];
        for p in [Personality::Px4, Personality::ArduPilot] {
            for m in all {
                // ArduPilot's guided takeoff is GUIDED.
                let want = if p == Personality::ArduPilot && m == Mode::Takeoff {
                    Mode::External
                } else {
                    m
                };
                assert_eq!(p.mode_of(p.encode(m)), Some(want), "{p:?} {m:?}");
                let (p2, p3) = p.set_mode_params(m);
                assert_eq!(p.decode(p2, p3), Some(want));
            }
        }
        assert_eq!(Personality::Px4.encode(Mode::External), 6 << 16);
        assert_eq!(Personality::Px4.encode(Mode::Hold), (4 << 16) | (3 << 24));
        assert_eq!(Personality::ArduPilot.encode(Mode::Land), 9);
        assert_eq!(
            Personality::of(d::MavAutopilot::MAV_AUTOPILOT_PX4),
            Some(Personality::Px4)
        );
        assert_eq!(
            Personality::of(d::MavAutopilot::MAV_AUTOPILOT_GENERIC),
            None
        );
    }
}
