//! The simulated autopilot: PX4's and ArduPilot's rules for offboard/guided flight, as a pure
//! state machine over sim time (no sockets, no clock: the caller feeds messages and time).
//!
//! The rules are those seen on the real stacks (PX4 main branch SIH, ArduCopter SITL): see
//! `sitl/README.md`. Every difference between the two is one field of [`Rules`]; the
//! protocol code reads those and never asks which firmware it plays. Positions are the
//! autopilot's local NED frame, whose origin is the estimator's: on the ground the local `z`
//! is `ground_z` (not 0).
//!
//! The protocol, one file each: `commands` (COMMAND_LONG), `setpoints`
//! (SET_POSITION_TARGET_LOCAL_NED), `flight` (stepping: failsafes, timers, what each mode
//! flies), `telemetry` (the messages sent), `mission` (the geofence over the mission
//! protocol), `params` (PARAM_*), `timesync` (TIMESYNC), `faults` (the scenario's faults and
//! the estimate).

mod commands;
mod faults;
mod flight;
mod mission;
mod params;
pub mod rules;
mod setpoints;
mod telemetry;
#[cfg(test)]
mod testkit;
mod timesync;

use super::vehicle::{Setpoint, Vehicle, VehicleParams};
use crate::coord::Ned;
use crate::link::dialect::{self as d, MavMessage as Msg};
use crate::link::ids;
pub use crate::link::{Mode, Personality};
pub use params::default_params;
pub use rules::Rules;
use std::collections::{BTreeMap, VecDeque};

/// The sim's configuration for one vehicle.
#[derive(Clone, Debug, PartialEq)]
pub struct AutopilotConfig {
    /// PX4 or ArduPilot.
    pub personality: Personality,
    /// MAVLink system id. Default 1.
    pub system_id: u8,
    /// Sim seconds after boot before the position estimate is valid (PX4 ~2 s, ArduPilot
    /// ~20 s for its EKF origin: [`Rules::ready_after`]).
    pub ready_after: f64,
    /// Sim seconds from an accepted NAV_TAKEOFF until the motors have spooled up and the
    /// climb begins ([`Rules::takeoff_delay`]: ArduPilot 2.85 s, PX4 0).
    pub takeoff_delay: f64,
    /// Local `z` (NED, m) of the estimator's frame on the ground. Default 0.15.
    pub ground_z: f64,
    /// Geodetic origin (lat, lon degrees, alt m AMSL) of the local frame.
    pub origin: (f64, f64, f64),
    /// Vehicle physics and controller.
    pub vehicle: VehicleParams,
    /// Parameters set at start (`--param NAME=VALUE`), over the personality's defaults.
    pub params: Vec<(String, f32)>,
    /// Disturbances and faults.
    pub scenario: super::scenario::Scenario,
    /// When the mission started (for the faults given in mission time).
    pub mission_start: super::scenario::MissionStart,
}

impl AutopilotConfig {
    /// The defaults of a personality.
    pub fn new(personality: Personality) -> Self {
        let rules = Rules::of(personality);
        AutopilotConfig {
            personality,
            system_id: 1,
            ready_after: rules.ready_after,
            takeoff_delay: rules.takeoff_delay,
            ground_z: 0.15,
            origin: (47.397742, 8.545594, 488.0),
            vehicle: VehicleParams::default(),
            params: Vec::new(),
            scenario: super::scenario::Scenario::default(),
            mission_start: super::scenario::MissionStart::default(),
        }
    }
}

/// The target the companion's setpoints give.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Target {
    sp: Setpoint,
    /// Whether the target holds only a velocity (ArduPilot times those out).
    velocity_only: bool,
    /// Yaw (NED, radians) or yaw rate (rad/s) asked for, when not ignored.
    yaw: Option<f64>,
    yaw_rate: Option<f64>,
}

/// One entry into the companion's mode (OFFBOARD / GUIDED), as the sim saw it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Entry {
    /// Sim time, s.
    pub at: f64,
    /// For how long setpoints had been streaming without a gap over 0.5 s, s.
    pub streamed: f64,
    /// Whether the vehicle was armed.
    pub armed: bool,
}

/// The autopilot.
pub struct Autopilot {
    /// Configuration.
    pub config: AutopilotConfig,
    /// The firmware's rules (from `config.personality`).
    pub rules: &'static Rules,
    /// The vehicle (true position; its `ground` is the local ground `z`).
    pub vehicle: Vehicle,
    /// Parameters.
    pub params: BTreeMap<String, f32>,
    /// The current mode.
    pub mode: Mode,
    /// The mode to go back to after an offboard-loss failsafe (PX4) or after landing.
    restore: Option<Mode>,
    /// Sim time, seconds since boot.
    pub now: f64,
    target: Target,
    setpoint_times: VecDeque<f64>,
    hold_at: Ned,
    takeoff_alt: f64,
    /// Until this sim time the motors spool up: the vehicle stays on the ground.
    spool_until: f64,
    armed_at: f64,
    was_airborne: bool,
    /// Stream intervals (seconds) by message id; `None`: not streamed.
    intervals: BTreeMap<u32, f64>,
    last_sent: BTreeMap<u32, f64>,
    battery: f64,
    failsafe: bool,
    rejected: u64,
    /// A pilot with sticks (the `pilot_at` fault): POSCTL then holds rather than sinks.
    rc_present: bool,
    faults_done: [bool; 3],
    rng: rand::rngs::StdRng,
    /// The estimate's wander now, NED m (`position_wander`).
    wander: [f64; 3],
    /// The estimate's ground drift now, NED down, m (`ground_drift`).
    ground_drift: f64,
    fence: mission::Fence,
    /// Heading, NED yaw, radians.
    pub yaw: f64,
    outbox: Vec<Msg>,
    /// Every entry into OFFBOARD / GUIDED.
    pub entries: Vec<Entry>,
    stream_since: f64,
    /// Whether the vehicle has flown since boot.
    pub flew: bool,
    /// TIMESYNC: the requests answered, and the answers to the autopilot's own.
    pub timesync: timesync::Timesync,
}

impl Autopilot {
    /// A vehicle on the ground at the local origin, just booted.
    pub fn new(config: AutopilotConfig) -> Self {
        let rules = Rules::of(config.personality);
        let ground = Ned {
            north: 0.0,
            east: 0.0,
            down: config.ground_z,
        };
        let vehicle = Vehicle::on_ground(ground, config.vehicle.clone());
        let mut intervals = BTreeMap::new();
        intervals.insert(ids::HEARTBEAT, 1.0);
        for (id, hz) in rules.streams {
            intervals.insert(*id, 1.0 / hz);
        }
        let mut params = default_params(config.personality);
        for (k, v) in &config.params {
            params.insert(k.clone(), *v);
        }
        let rng = rand::SeedableRng::seed_from_u64(config.scenario.seed);
        Autopilot {
            config,
            rules,
            vehicle,
            params,
            mode: rules.boot_mode,
            restore: None,
            now: 0.0,
            target: Target::default(),
            setpoint_times: VecDeque::new(),
            hold_at: ground,
            takeoff_alt: 2.5,
            spool_until: 0.0,
            armed_at: 0.0,
            was_airborne: false,
            intervals,
            last_sent: BTreeMap::new(),
            battery: 1.0,
            failsafe: false,
            rejected: 0,
            rc_present: false,
            faults_done: [false; 3],
            rng,
            wander: [0.0; 3],
            ground_drift: 0.0,
            fence: mission::Fence::default(),
            yaw: 0.0,
            outbox: Vec::new(),
            entries: Vec::new(),
            stream_since: 0.0,
            flew: false,
            timesync: timesync::Timesync::default(),
        }
    }

    /// Whether the position estimate is valid.
    pub fn ready(&self) -> bool {
        self.now >= self.config.ready_after
            && self
                .config
                .scenario
                .estimator_failure_at
                .is_none_or(|t| self.now < t)
    }

    /// Handles one message from the companion, whose sender is not known (an answer to it
    /// is addressed to nobody in particular).
    pub fn handle(&mut self, msg: &Msg) {
        self.handle_from((0, 0), msg);
    }

    /// Handles one message from system `from.0`, component `from.1`.
    pub fn handle_from(&mut self, from: (u8, u8), msg: &Msg) {
        match msg {
            Msg::TIMESYNC(t) => self.timesync(from, t),
            Msg::COMMAND_LONG(c) => self.command(from, c),
            Msg::SET_POSITION_TARGET_LOCAL_NED(s) => self.setpoint(s),
            Msg::MISSION_COUNT(c) => self.mission_count(c),
            Msg::MISSION_ITEM_INT(it)
                if it.mission_type == d::MavMissionType::MAV_MISSION_TYPE_FENCE =>
            {
                self.fence_item(it)
            }
            Msg::MISSION_CLEAR_ALL(c)
                if c.mission_type == d::MavMissionType::MAV_MISSION_TYPE_FENCE =>
            {
                self.fence = mission::Fence::default();
                self.mission_ack(c.mission_type, d::MavMissionResult::MAV_MISSION_ACCEPTED);
            }
            Msg::PARAM_REQUEST_LIST(_) => self.param_list(),
            Msg::PARAM_REQUEST_READ(r) => self.param_read(r),
            Msg::PARAM_SET(s) => self.param_set(s),
            _ => {}
        }
    }

    /// Notes a frame the link rejected (unsigned or badly signed with signing on).
    pub fn reject(&mut self, why: &str) {
        self.rejected += 1;
        if self.rejected == 1 || self.rejected.is_multiple_of(100) {
            let t = format!("Rejected {} frame(s): {why}", self.rejected);
            self.text(d::MavSeverity::MAV_SEVERITY_WARNING, &t[..t.len().min(50)]);
        }
    }

    fn text(&mut self, severity: d::MavSeverity, s: &str) {
        self.outbox.push(Msg::STATUSTEXT(d::STATUSTEXT_DATA {
            severity,
            text: s.into(),
            ..Default::default()
        }));
    }

    fn set_mode(&mut self, m: Mode) {
        if m == Mode::External && self.mode != Mode::External {
            let streamed = if self.last_setpoint_age() <= 0.5 {
                self.now - self.stream_since
            } else {
                0.0
            };
            self.entries.push(Entry {
                at: self.now,
                streamed,
                armed: self.vehicle.armed,
            });
        }
        if m != self.mode {
            // Every mode that holds starts from where the vehicle is, as its estimate (which
            // the controller flies) has it.
            let e = self.estimate_error();
            let p = self.vehicle.p;
            self.hold_at = Ned {
                north: p.north + e.north,
                east: p.east + e.east,
                down: p.down + e.down,
            };
            self.mode = m;
        }
    }
}
