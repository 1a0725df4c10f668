//! The simulated autopilot: PX4's and ArduPilot's rules for offboard/guided flight, as a pure
//! state machine over sim time (no sockets, no clock: the caller feeds messages and time).
//!
//! The rules are those the issue lists as seen on the real stacks (PX4 main branch SIH,
//! ArduCopter SITL): see `sitl/README.md`. Positions are the autopilot's local NED frame,
//! whose origin is the estimator's: on the ground the local `z` is `ground_z` (not 0).

use super::vehicle::{Setpoint, Vehicle, VehicleParams};
use crate::coord::Ned;
use crate::link::dialect::{self as d, MavMessage as Msg};
use crate::link::ids;
pub use crate::link::{Mode, Personality};
use std::collections::{BTreeMap, VecDeque};

/// The parameters the sim knows (PARAM_* protocol), with the stacks' defaults.
pub fn default_params(p: Personality) -> BTreeMap<String, f32> {
    let mut m = BTreeMap::new();
    match p {
        Personality::Px4 => {
            m.insert("COM_OF_LOSS_T".into(), 1.0);
            m.insert("COM_OBL_RC_ACT".into(), 5.0);
            m.insert("COM_DISARM_PRFLT".into(), 10.0);
            m.insert("MIS_TAKEOFF_ALT".into(), 2.5);
            m.insert("RTL_RETURN_ALT".into(), 3.0);
        }
        Personality::ArduPilot => {
            m.insert("GUID_TIMEOUT".into(), 3.0);
            m.insert("RTL_ALT".into(), 300.0);
            m.insert("LAND_SPEED".into(), 50.0);
        }
    }
    m
}

/// The sim's configuration for one vehicle.
#[derive(Clone, Debug, PartialEq)]
pub struct AutopilotConfig {
    /// PX4 or ArduPilot.
    pub personality: Personality,
    /// MAVLink system id. Default 1.
    pub system_id: u8,
    /// Sim seconds after boot before the position estimate is valid (PX4 ~2 s, ArduPilot
    /// ~20 s for its EKF origin).
    pub ready_after: f64,
    /// Sim seconds from an accepted NAV_TAKEOFF until the motors have spooled up and the
    /// climb begins. ArduCopter 4.7 SITL shows its first 5 cm of climb 2.8–3.4 s after the
    /// takeoff is accepted, so the ArduPilot default is 2.85 s (plus the first 5 cm of the
    /// climb itself: 3.1 s in all); PX4 SIH climbs at once (0).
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
        AutopilotConfig {
            personality,
            system_id: 1,
            ready_after: match personality {
                Personality::Px4 => 2.0,
                Personality::ArduPilot => 20.0,
            },
            takeoff_delay: match personality {
                Personality::Px4 => 0.0,
                Personality::ArduPilot => 2.85,
            },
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

/// How fast the sim turns towards a yaw target, rad/s.
const MAX_YAW_RATE: f64 = 1.5;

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
    fence: Fence,
    /// Heading, NED yaw, radians.
    pub yaw: f64,
    outbox: Vec<Msg>,
    /// Every entry into OFFBOARD / GUIDED.
    pub entries: Vec<Entry>,
    stream_since: f64,
    /// Whether the vehicle has flown since boot.
    pub flew: bool,
}

/// The geofence uploaded with the mission protocol (`MAV_MISSION_TYPE_FENCE`): inclusion
/// polygons and circles in the local frame. Outside any of them, the vehicle holds.
#[derive(Clone, Debug, Default)]
struct Fence {
    /// Items expected and received so far of an upload in progress.
    expected: u16,
    items: Vec<d::MISSION_ITEM_INT_DATA>,
    polygons: Vec<Vec<(f64, f64)>>,
    circles: Vec<((f64, f64), f64)>,
    breached: bool,
}

impl Fence {
    fn active(&self) -> bool {
        !self.polygons.is_empty() || !self.circles.is_empty()
    }

    /// Inside every inclusion zone (north, east).
    fn contains(&self, n: f64, e: f64) -> bool {
        let in_poly = |poly: &Vec<(f64, f64)>| {
            let mut inside = false;
            let mut j = poly.len() - 1;
            for i in 0..poly.len() {
                let (ni, ei) = poly[i];
                let (nj, ej) = poly[j];
                if (ei > e) != (ej > e) && n < (nj - ni) * (e - ei) / (ej - ei) + ni {
                    inside = !inside;
                }
                j = i;
            }
            inside
        };
        self.polygons.iter().all(in_poly)
            && self
                .circles
                .iter()
                .all(|((cn, ce), r)| (n - cn).hypot(e - ce) <= *r)
    }
}

impl Autopilot {
    /// A vehicle on the ground at the local origin, just booted.
    pub fn new(config: AutopilotConfig) -> Self {
        let ground = Ned {
            north: 0.0,
            east: 0.0,
            down: config.ground_z,
        };
        let vehicle = Vehicle::on_ground(ground, config.vehicle.clone());
        let mut intervals = BTreeMap::new();
        intervals.insert(ids::HEARTBEAT, 1.0);
        if config.personality == Personality::Px4 {
            for (id, hz) in [
                (ids::LOCAL_POSITION_NED, 50.0),
                (ids::ATTITUDE, 50.0),
                (ids::EXTENDED_SYS_STATE, 5.0),
                (ids::SYS_STATUS, 2.0),
                (ids::BATTERY_STATUS, 2.0),
                (ids::HOME_POSITION, 1.0),
                (ids::ESTIMATOR_STATUS, 2.0),
                (ids::GLOBAL_POSITION_INT, 10.0),
            ] {
                intervals.insert(id, 1.0 / hz);
            }
        }
        let mut params = default_params(config.personality);
        for (k, v) in &config.params {
            params.insert(k.clone(), *v);
        }
        let mode = match config.personality {
            Personality::Px4 => Mode::Hold,
            Personality::ArduPilot => Mode::Manual,
        };
        let rng = rand::SeedableRng::seed_from_u64(config.scenario.seed);
        Autopilot {
            config,
            vehicle,
            params,
            mode,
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
            fence: Fence::default(),
            yaw: 0.0,
            outbox: Vec::new(),
            entries: Vec::new(),
            stream_since: 0.0,
            flew: false,
        }
    }

    fn param(&self, name: &str) -> f64 {
        f64::from(self.params.get(name).copied().unwrap_or(0.0))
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

    /// The estimate's error now (drift since boot, plus the wander), NED.
    fn estimate_error(&self) -> Ned {
        let d = self.config.scenario.position_drift;
        let w = self.wander;
        Ned {
            north: d[0] * self.now + w[0],
            east: d[1] * self.now + w[1],
            down: d[2] * self.now + w[2],
        }
    }

    /// A standard normal draw (Box–Muller).
    fn gauss(&mut self) -> f64 {
        use rand::RngExt;
        let (u1, u2): (f64, f64) = (
            self.rng.random::<f64>().max(1e-12),
            self.rng.random::<f64>(),
        );
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// Advances the wander by `dt`: `w += -w dt / tau + sigma sqrt(2 dt / tau) N(0, 1)`, whose
    /// stationary standard deviation is `sigma`.
    fn wander_step(&mut self, dt: f64) {
        let sigma = self.config.scenario.position_wander;
        if sigma <= 0.0 {
            return;
        }
        let tau = super::scenario::WANDER_TIME;
        for j in 0..3 {
            let g = self.gauss();
            self.wander[j] += -self.wander[j] * dt / tau + sigma * (2.0 * dt / tau).sqrt() * g;
        }
    }

    /// The position the estimator reports: true + drift (+ noise, drawn per report).
    fn estimate(&mut self) -> Ned {
        let e = self.estimate_error();
        let s = self.config.scenario.position_noise;
        let mut n = [0.0; 3];
        if s > 0.0 {
            for x in &mut n {
                *x = s * self.gauss();
            }
        }
        let p = self.vehicle.p;
        Ned {
            north: p.north + e.north + n[0],
            east: p.east + e.east + n[1],
            down: p.down + e.down + n[2],
        }
    }

    fn faults(&mut self) {
        let s = self.config.scenario.clone();
        if let Some(t) = s.estimator_failure_at {
            if self.now >= t && !self.faults_done[0] {
                self.faults_done[0] = true;
                self.text(
                    d::MavSeverity::MAV_SEVERITY_CRITICAL,
                    "Position estimate lost",
                );
                if self.vehicle.armed && !self.vehicle.on_the_ground() {
                    self.text(
                        d::MavSeverity::MAV_SEVERITY_CRITICAL,
                        "Failsafe: no position, landing",
                    );
                    self.set_mode(Mode::Land);
                }
            }
        }
        if let Some(t) = s.low_battery_at {
            if self.now >= t && !self.faults_done[1] {
                self.faults_done[1] = true;
                self.battery = self.battery.min(0.15);
                self.text(
                    d::MavSeverity::MAV_SEVERITY_WARNING,
                    "Low battery: 15% remaining",
                );
            }
        }
        if let Some(t) = s.pilot_at {
            if self.now >= t && !self.faults_done[2] {
                self.faults_done[2] = true;
                self.rc_present = true;
                self.failsafe = false;
                self.restore = None;
                let m = match self.config.personality {
                    Personality::Px4 => Mode::Position,
                    Personality::ArduPilot => Mode::Hold,
                };
                self.set_mode(m);
                self.text(d::MavSeverity::MAV_SEVERITY_WARNING, "Pilot took control");
            }
        }
    }

    /// Setpoints arrived at more than 2 Hz over the last second (PX4's offboard condition).
    fn stream_live(&self) -> bool {
        self.setpoint_times
            .iter()
            .filter(|t| self.now - **t <= 1.0)
            .count()
            > 2
    }

    fn last_setpoint_age(&self) -> f64 {
        self.setpoint_times
            .back()
            .map_or(f64::INFINITY, |t| self.now - t)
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
            // Every mode that holds starts from where the vehicle is.
            self.hold_at = self.vehicle.p;
            self.mode = m;
        }
    }

    fn ack(&mut self, command: d::MavCmd, result: d::MavResult) {
        self.outbox.push(Msg::COMMAND_ACK(d::COMMAND_ACK_DATA {
            command,
            result,
            ..Default::default()
        }));
    }

    /// Handles one message from the companion.
    pub fn handle(&mut self, msg: &Msg) {
        match msg {
            Msg::COMMAND_LONG(c) => self.command(c),
            Msg::SET_POSITION_TARGET_LOCAL_NED(s) => self.setpoint(s),
            Msg::MISSION_COUNT(c) => {
                let fence = c.mission_type == d::MavMissionType::MAV_MISSION_TYPE_FENCE;
                if !fence {
                    return self
                        .mission_ack(c.mission_type, d::MavMissionResult::MAV_MISSION_UNSUPPORTED);
                }
                self.fence.expected = c.count;
                self.fence.items.clear();
                if c.count == 0 {
                    self.fence.polygons.clear();
                    self.fence.circles.clear();
                    return self
                        .mission_ack(c.mission_type, d::MavMissionResult::MAV_MISSION_ACCEPTED);
                }
                self.request_item(0);
            }
            Msg::MISSION_ITEM_INT(it)
                if it.mission_type == d::MavMissionType::MAV_MISSION_TYPE_FENCE =>
            {
                if usize::from(it.seq) != self.fence.items.len() {
                    return self.request_item(self.fence.items.len() as u16);
                }
                self.fence.items.push(it.clone());
                if self.fence.items.len() < usize::from(self.fence.expected) {
                    return self.request_item(self.fence.items.len() as u16);
                }
                let result = self.build_fence();
                self.mission_ack(d::MavMissionType::MAV_MISSION_TYPE_FENCE, result);
            }
            Msg::MISSION_CLEAR_ALL(c)
                if c.mission_type == d::MavMissionType::MAV_MISSION_TYPE_FENCE =>
            {
                self.fence = Fence::default();
                self.mission_ack(c.mission_type, d::MavMissionResult::MAV_MISSION_ACCEPTED);
            }
            Msg::PARAM_REQUEST_LIST(_) => {
                let n = self.params.len() as u16;
                let all: Vec<(String, f32)> =
                    self.params.iter().map(|(k, v)| (k.clone(), *v)).collect();
                for (i, (k, v)) in all.into_iter().enumerate() {
                    self.param_value(&k, v, i as u16, n);
                }
            }
            Msg::PARAM_REQUEST_READ(r) => {
                let name = r
                    .param_id
                    .to_str()
                    .unwrap_or("")
                    .trim_end_matches('\0')
                    .to_string();
                let found = if r.param_index >= 0 {
                    self.params
                        .iter()
                        .nth(r.param_index as usize)
                        .map(|(k, v)| (k.clone(), *v))
                } else {
                    self.params.get(&name).map(|v| (name.clone(), *v))
                };
                if let Some((k, v)) = found {
                    let i = self.params.keys().position(|x| *x == k).unwrap_or(0) as u16;
                    self.param_value(&k, v, i, self.params.len() as u16);
                }
            }
            Msg::PARAM_SET(s) => {
                let name = s
                    .param_id
                    .to_str()
                    .unwrap_or("")
                    .trim_end_matches('\0')
                    .to_string();
                if self.params.contains_key(&name) {
                    self.params.insert(name.clone(), s.param_value);
                    let i = self.params.keys().position(|x| *x == name).unwrap_or(0) as u16;
                    self.param_value(&name, s.param_value, i, self.params.len() as u16);
                }
            }
            _ => {}
        }
    }

    fn mission_ack(&mut self, mission_type: d::MavMissionType, mavtype: d::MavMissionResult) {
        self.outbox.push(Msg::MISSION_ACK(d::MISSION_ACK_DATA {
            mavtype,
            mission_type,
            ..Default::default()
        }));
    }

    fn request_item(&mut self, seq: u16) {
        self.outbox
            .push(Msg::MISSION_REQUEST_INT(d::MISSION_REQUEST_INT_DATA {
                seq,
                mission_type: d::MavMissionType::MAV_MISSION_TYPE_FENCE,
                ..Default::default()
            }));
    }

    /// Local (north, east) of a fence item's lat/lon (degE7), flat earth about the origin.
    fn local(&self, lat: i32, lon: i32) -> (f64, f64) {
        let (lat0, lon0, _) = self.config.origin;
        let r = 6_371_000.0;
        let n = (f64::from(lat) * 1e-7 - lat0).to_radians() * r;
        let e = (f64::from(lon) * 1e-7 - lon0).to_radians() * r * lat0.to_radians().cos();
        (n, e)
    }

    fn build_fence(&mut self) -> d::MavMissionResult {
        use d::MavCmd as C;
        let items = std::mem::take(&mut self.fence.items);
        let (mut polygons, mut circles) = (Vec::new(), Vec::new());
        let mut i = 0;
        while i < items.len() {
            let it = &items[i];
            match it.command {
                C::MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION => {
                    let n = it.param1 as usize;
                    if n < 3 || i + n > items.len() {
                        return d::MavMissionResult::MAV_MISSION_INVALID_PARAM1;
                    }
                    polygons.push(
                        items[i..i + n]
                            .iter()
                            .map(|v| self.local(v.x, v.y))
                            .collect(),
                    );
                    i += n;
                }
                C::MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION => {
                    circles.push((self.local(it.x, it.y), f64::from(it.param1)));
                    i += 1;
                }
                _ => return d::MavMissionResult::MAV_MISSION_UNSUPPORTED,
            }
        }
        self.fence.polygons = polygons;
        self.fence.circles = circles;
        self.fence.breached = false;
        self.text(d::MavSeverity::MAV_SEVERITY_INFO, "Geofence uploaded");
        d::MavMissionResult::MAV_MISSION_ACCEPTED
    }

    /// Notes a frame the link rejected (unsigned or badly signed with signing on).
    pub fn reject(&mut self, why: &str) {
        self.rejected += 1;
        if self.rejected == 1 || self.rejected.is_multiple_of(100) {
            let t = format!("Rejected {} frame(s): {why}", self.rejected);
            self.text(d::MavSeverity::MAV_SEVERITY_WARNING, &t[..t.len().min(50)]);
        }
    }

    fn param_value(&mut self, name: &str, v: f32, index: u16, count: u16) {
        self.outbox.push(Msg::PARAM_VALUE(d::PARAM_VALUE_DATA {
            param_value: v,
            param_count: count,
            param_index: index,
            param_id: name.into(),
            param_type: d::MavParamType::MAV_PARAM_TYPE_REAL32,
        }));
    }

    fn setpoint(&mut self, s: &d::SET_POSITION_TARGET_LOCAL_NED_DATA) {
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
        // PX4 takes a resumed stream back to OFFBOARD by itself after an offboard-loss
        // failsafe.
        if self.config.personality == Personality::Px4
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

    fn command(&mut self, c: &d::COMMAND_LONG_DATA) {
        use d::MavCmd as C;
        use d::MavResult as R;
        let px4 = self.config.personality == Personality::Px4;
        match c.command {
            C::MAV_CMD_COMPONENT_ARM_DISARM => {
                let force = (c.param2 - 21196.0).abs() < 0.5;
                if c.param1 >= 0.5 {
                    if self.vehicle.armed {
                        return self.ack(c.command, R::MAV_RESULT_ACCEPTED);
                    }
                    if !self.ready() {
                        self.text(
                            d::MavSeverity::MAV_SEVERITY_CRITICAL,
                            "Arming denied: no valid position estimate",
                        );
                        return self.ack(c.command, R::MAV_RESULT_DENIED);
                    }
                    if let Some(why) = self.config.scenario.deny_arming.clone() {
                        let t = format!("Arming denied: {why}");
                        self.text(d::MavSeverity::MAV_SEVERITY_CRITICAL, &t[..t.len().min(50)]);
                        return self.ack(c.command, R::MAV_RESULT_DENIED);
                    }
                    if px4 && self.mode == Mode::External && !self.stream_live() {
                        self.text(
                            d::MavSeverity::MAV_SEVERITY_CRITICAL,
                            "Arming denied: offboard signal lost",
                        );
                        return self.ack(c.command, R::MAV_RESULT_TEMPORARILY_REJECTED);
                    }
                    self.vehicle.armed = true;
                    self.armed_at = self.now;
                    self.was_airborne = false;
                    self.hold_at = self.vehicle.p;
                    self.text(d::MavSeverity::MAV_SEVERITY_INFO, "Armed");
                    self.ack(c.command, R::MAV_RESULT_ACCEPTED)
                } else {
                    if self.vehicle.armed && !self.vehicle.on_the_ground() && !force {
                        self.text(
                            d::MavSeverity::MAV_SEVERITY_CRITICAL,
                            "Disarming denied: not landed",
                        );
                        return self.ack(c.command, R::MAV_RESULT_DENIED);
                    }
                    self.disarm();
                    self.ack(c.command, R::MAV_RESULT_ACCEPTED)
                }
            }
            C::MAV_CMD_DO_SET_MODE => {
                let Some(m) = self.config.personality.decode(c.param2, c.param3) else {
                    return self.ack(c.command, R::MAV_RESULT_UNSUPPORTED);
                };
                if px4 && m == Mode::External && self.vehicle.armed && !self.stream_live() {
                    self.text(
                        d::MavSeverity::MAV_SEVERITY_CRITICAL,
                        "Switching to Offboard is currently not available",
                    );
                    return self.ack(c.command, R::MAV_RESULT_TEMPORARILY_REJECTED);
                }
                self.failsafe = false;
                self.set_mode(m);
                self.ack(c.command, R::MAV_RESULT_ACCEPTED)
            }
            C::MAV_CMD_NAV_TAKEOFF => {
                if !self.vehicle.armed {
                    return self.ack(c.command, R::MAV_RESULT_TEMPORARILY_REJECTED);
                }
                // PX4 takes the altitude AMSL (NaN: MIS_TAKEOFF_ALT above home); ArduPilot
                // takes it above home.
                let above = if px4 {
                    f64::from(c.param7) - self.config.origin.2
                } else {
                    f64::from(c.param7)
                };
                let alt = if above.is_finite() && above > 0.0 {
                    above
                } else {
                    self.param("MIS_TAKEOFF_ALT").max(2.5)
                };
                self.takeoff_alt = alt;
                if px4 {
                    self.set_mode(Mode::Takeoff);
                } else {
                    if self.mode != Mode::External {
                        return self.ack(c.command, R::MAV_RESULT_TEMPORARILY_REJECTED);
                    }
                    // ArduPilot GUIDED takeoff: spool up, climb, then hold (still GUIDED).
                    self.spool_until = self.now + self.config.takeoff_delay;
                    self.target = Target {
                        sp: Setpoint {
                            position: Some(Ned {
                                down: self.config.ground_z - alt,
                                ..self.vehicle.p
                            }),
                            ..Setpoint::default()
                        },
                        velocity_only: false,
                        ..Target::default()
                    };
                }
                self.ack(c.command, R::MAV_RESULT_ACCEPTED)
            }
            C::MAV_CMD_NAV_LAND => {
                self.set_mode(Mode::Land);
                self.ack(c.command, R::MAV_RESULT_ACCEPTED)
            }
            C::MAV_CMD_NAV_RETURN_TO_LAUNCH => {
                self.set_mode(Mode::Rtl);
                self.ack(c.command, R::MAV_RESULT_ACCEPTED)
            }
            C::MAV_CMD_SET_MESSAGE_INTERVAL => {
                let id = c.param1 as u32;
                if px4 && id == ids::HEARTBEAT {
                    // PX4 keeps its heartbeat at 1 Hz.
                    return self.ack(c.command, R::MAV_RESULT_FAILED);
                }
                let us = c.param2;
                if us < 0.0 {
                    self.intervals.remove(&id);
                } else if us == 0.0 {
                    self.intervals.insert(id, 0.5);
                } else {
                    self.intervals.insert(id, f64::from(us) * 1e-6);
                }
                self.ack(c.command, R::MAV_RESULT_ACCEPTED)
            }
            C::MAV_CMD_REQUEST_MESSAGE => {
                let id = c.param1 as u32;
                match self.message(id) {
                    Some(m) => {
                        self.ack(c.command, R::MAV_RESULT_ACCEPTED);
                        self.outbox.push(m);
                    }
                    None => self.ack(c.command, R::MAV_RESULT_DENIED),
                }
            }
            other => self.ack(other, R::MAV_RESULT_UNSUPPORTED),
        }
    }

    fn disarm(&mut self) {
        if self.vehicle.armed {
            self.vehicle.armed = false;
            self.text(d::MavSeverity::MAV_SEVERITY_INFO, "Disarmed");
            if self.config.personality == Personality::Px4 {
                // PX4 shows the last mode again after landing and disarming.
                if let Some(m) = self.restore.take() {
                    self.mode = m;
                }
            }
        }
    }

    /// The setpoint the current mode flies.
    fn mode_setpoint(&mut self) -> Setpoint {
        let here = self.vehicle.p;
        let hold = Setpoint {
            position: Some(self.hold_at),
            ..Setpoint::default()
        };
        match self.mode {
            Mode::External => {
                let px4 = self.config.personality == Personality::Px4;
                if !px4
                    && self.target.velocity_only
                    && self.last_setpoint_age() > self.param("GUID_TIMEOUT")
                {
                    // ArduPilot stops a velocity target after GUID_TIMEOUT.
                    return Setpoint {
                        velocity: Some(Ned::default()),
                        position: None,
                        acceleration: None,
                    };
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
                let top = self.config.ground_z - self.takeoff_alt;
                if here.down <= top + 0.1 {
                    self.hold_at = Ned { down: top, ..here };
                    self.set_mode(Mode::Hold);
                }
                Setpoint {
                    position: Some(Ned {
                        down: top,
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
        if !self.config.scenario.deferred.is_empty() {
            if let Some(t0) = self.config.mission_start.0.get().copied() {
                self.config.scenario.resolve(t0);
            }
        }
        self.faults();
        let wind = self.config.scenario.wind_at(self.now);
        let px4 = self.config.personality == Personality::Px4;
        // Offboard loss (PX4): no setpoint for COM_OF_LOSS_T while flying offboard.
        if px4
            && self.vehicle.armed
            && self.mode == Mode::External
            && self.last_setpoint_age() > self.param("COM_OF_LOSS_T")
        {
            let act = self.param("COM_OBL_RC_ACT") as i64;
            self.failsafe = true;
            self.restore = Some(Mode::External);
            self.set_mode(if act == 5 { Mode::Hold } else { Mode::Position });
            self.text(
                d::MavSeverity::MAV_SEVERITY_WARNING,
                "Failsafe: offboard control lost",
            );
        }
        if self.mode == Mode::External && px4 {
            self.restore = Some(Mode::External);
        }
        // Outside the geofence: hold (once per breach).
        if self.fence.active() && self.vehicle.armed && !self.vehicle.on_the_ground() {
            let inside = self
                .fence
                .contains(self.vehicle.p.north, self.vehicle.p.east);
            if !inside && !self.fence.breached {
                self.fence.breached = true;
                self.text(
                    d::MavSeverity::MAV_SEVERITY_CRITICAL,
                    "Geofence breached: holding",
                );
                self.set_mode(Mode::Hold);
            } else if inside {
                self.fence.breached = false;
            }
        }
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
        // PX4 disarms a vehicle that does not take off within COM_DISARM_PRFLT.
        if px4
            && self.vehicle.armed
            && !self.was_airborne
            && self.now - self.armed_at > self.param("COM_DISARM_PRFLT")
        {
            self.text(d::MavSeverity::MAV_SEVERITY_INFO, "Disarmed: no takeoff");
            self.disarm();
        }
        self.battery = (self.battery
            - dt * if self.vehicle.armed {
                1.0 / 1200.0
            } else {
                0.0
            })
        .max(0.0);
        let mut out = std::mem::take(&mut self.outbox);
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

    fn time_ms(&self) -> u32 {
        (self.now * 1000.0) as u32
    }

    /// The message `id` now, when the sim has it.
    pub fn message(&mut self, id: u32) -> Option<Msg> {
        let est = self.estimate();
        let v = &self.vehicle;
        let landed = if v.on_the_ground() {
            d::MavLandedState::MAV_LANDED_STATE_ON_GROUND
        } else if self.mode == Mode::Land {
            d::MavLandedState::MAV_LANDED_STATE_LANDING
        } else {
            d::MavLandedState::MAV_LANDED_STATE_IN_AIR
        };
        let (lat0, lon0, alt0) = self.config.origin;
        let lat = lat0 + v.p.north / 6_371_000.0 * 180.0 / std::f64::consts::PI;
        let lon = lon0
            + v.p.east / (6_371_000.0 * lat0.to_radians().cos()) * 180.0 / std::f64::consts::PI;
        Some(match id {
            ids::HEARTBEAT => {
                let mut base = d::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
                if v.armed {
                    base |= d::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
                }
                Msg::HEARTBEAT(d::HEARTBEAT_DATA {
                    custom_mode: self.config.personality.encode(self.mode),
                    mavtype: d::MavType::MAV_TYPE_QUADROTOR,
                    autopilot: match self.config.personality {
                        Personality::Px4 => d::MavAutopilot::MAV_AUTOPILOT_PX4,
                        Personality::ArduPilot => d::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
                    },
                    base_mode: base,
                    system_status: if v.armed { d::MavState::MAV_STATE_ACTIVE } else { d::MavState::MAV_STATE_STANDBY },
                    mavlink_version: 3,
                })
            }
            ids::LOCAL_POSITION_NED => {
                if self.config.personality == Personality::ArduPilot && !self.ready() {
                    return None;
                }
                Msg::LOCAL_POSITION_NED(d::LOCAL_POSITION_NED_DATA {
                    time_boot_ms: self.time_ms(),
                    x: est.north as f32,
                    y: est.east as f32,
                    z: est.down as f32,
                    vx: v.v.north as f32,
                    vy: v.v.east as f32,
                    vz: v.v.down as f32,
                })
            }
            ids::ATTITUDE => {
                let f = v.force;
                let up = (-f[2]).max(1e-6);
                // Tilt from the thrust vector, in the body frame turned by the yaw.
                let (s, c) = self.yaw.sin_cos();
                let (fwd, right) = (c * f[0] + s * f[1], -s * f[0] + c * f[1]);
                Msg::ATTITUDE(d::ATTITUDE_DATA {
                    time_boot_ms: self.time_ms(),
                    roll: (right / up).atan() as f32,
                    pitch: (-fwd / up).atan() as f32,
                    yaw: self.yaw as f32,
                    ..Default::default()
                })
            }
            ids::EXTENDED_SYS_STATE => Msg::EXTENDED_SYS_STATE(d::EXTENDED_SYS_STATE_DATA { vtol_state: d::MavVtolState::MAV_VTOL_STATE_MC, landed_state: landed }),
            ids::SYS_STATUS => {
                // ArduPilot reports its pre-arm checks passing as the PREARM_CHECK sensor's
                // health ("always healthy when armed"), once its EKF has an origin.
                use d::MavSysStatusSensor as S;
                let prearm = self.config.personality == Personality::ArduPilot
                    && (self.ready() || v.armed);
                let health = if prearm { S::MAV_SYS_STATUS_PREARM_CHECK } else { S::empty() };
                Msg::SYS_STATUS(d::SYS_STATUS_DATA {
                    onboard_control_sensors_present: S::MAV_SYS_STATUS_PREARM_CHECK,
                    onboard_control_sensors_enabled: S::MAV_SYS_STATUS_PREARM_CHECK,
                    onboard_control_sensors_health: health,
                    voltage_battery: (14_000.0 + 2_800.0 * self.battery) as u16,
                    current_battery: if v.armed { 1200 } else { 50 },
                    battery_remaining: (100.0 * self.battery) as i8,
                    ..Default::default()
                })
            }
            ids::GPS_GLOBAL_ORIGIN => {
                // The EKF origin: the local frame's geodetic origin, once the estimate is valid.
                if !self.ready() {
                    return None;
                }
                Msg::GPS_GLOBAL_ORIGIN(d::GPS_GLOBAL_ORIGIN_DATA {
                    latitude: (lat0 * 1e7) as i32,
                    longitude: (lon0 * 1e7) as i32,
                    altitude: ((alt0 + self.config.ground_z) * 1000.0) as i32,
                    time_usec: (self.now * 1e6) as u64,
                })
            }
            ids::SIM_STATE => {
                // ArduPilot SITL's ground truth: the true position, not the estimate. Its
                // `lat`/`lon` floats carry degE7, as `lat_int`/`lon_int` do.
                let (la, lo) = ((lat * 1e7).round(), (lon * 1e7).round());
                Msg::SIM_STATE(d::SIM_STATE_DATA {
                    q1: 1.0,
                    yaw: self.yaw as f32,
                    lat: la as f32,
                    lon: lo as f32,
                    lat_int: la as i32,
                    lon_int: lo as i32,
                    alt: (alt0 - (v.p.down - self.config.ground_z)) as f32,
                    vn: v.v.north as f32,
                    ve: v.v.east as f32,
                    vd: v.v.down as f32,
                    ..Default::default()
                })
            }
            ids::BATTERY_STATUS => Msg::BATTERY_STATUS(d::BATTERY_STATUS_DATA {
                battery_remaining: (100.0 * self.battery) as i8,
                current_battery: if v.armed { 1200 } else { 50 },
                ..Default::default()
            }),
            ids::HOME_POSITION => {
                if !self.ready() {
                    return None;
                }
                Msg::HOME_POSITION(d::HOME_POSITION_DATA {
                    latitude: (lat0 * 1e7) as i32,
                    longitude: (lon0 * 1e7) as i32,
                    altitude: (alt0 * 1000.0) as i32,
                    z: self.config.ground_z as f32,
                    q: [1.0, 0.0, 0.0, 0.0],
                    ..Default::default()
                })
            }
            ids::ESTIMATOR_STATUS => {
                use d::EstimatorStatusFlags as E;
                let flags = if self.ready() {
                    E::ESTIMATOR_ATTITUDE | E::ESTIMATOR_VELOCITY_HORIZ | E::ESTIMATOR_VELOCITY_VERT | E::ESTIMATOR_POS_HORIZ_REL | E::ESTIMATOR_POS_HORIZ_ABS | E::ESTIMATOR_POS_VERT_ABS
                } else {
                    E::ESTIMATOR_ATTITUDE
                };
                Msg::ESTIMATOR_STATUS(d::ESTIMATOR_STATUS_DATA { time_usec: (self.now * 1e6) as u64, flags, ..Default::default() })
            }
            ids::EKF_STATUS_REPORT => {
                use d::EkfStatusFlags as E;
                let flags = if self.ready() {
                    E::EKF_ATTITUDE | E::EKF_VELOCITY_HORIZ | E::EKF_VELOCITY_VERT | E::EKF_POS_HORIZ_REL | E::EKF_POS_HORIZ_ABS | E::EKF_POS_VERT_ABS
                } else {
                    E::EKF_ATTITUDE | E::EKF_CONST_POS_MODE
                };
                Msg::EKF_STATUS_REPORT(d::EKF_STATUS_REPORT_DATA { flags, ..Default::default() })
            }
            ids::GLOBAL_POSITION_INT => Msg::GLOBAL_POSITION_INT(d::GLOBAL_POSITION_INT_DATA {
                time_boot_ms: self.time_ms(),
                lat: (lat * 1e7) as i32,
                lon: (lon * 1e7) as i32,
                alt: ((alt0 - (v.p.down - self.config.ground_z)) * 1000.0) as i32,
                relative_alt: (-(v.p.down - self.config.ground_z) * 1000.0) as i32,
                vx: (v.v.north * 100.0) as i16,
                vy: (v.v.east * 100.0) as i16,
                vz: (v.v.down * 100.0) as i16,
                hdg: 0,
            }),
            ids::AUTOPILOT_VERSION => Msg::AUTOPILOT_VERSION(d::AUTOPILOT_VERSION_DATA {
                capabilities: d::MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
                    | d::MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
                flight_sw_version: match self.config.personality {
                    Personality::Px4 => (1 << 24) | (16 << 16),
                    Personality::ArduPilot => (4 << 24) | (6 << 16),
                },
                uid: 0x48414e444f564552,
                ..Default::default()
            }),
            _ => return None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(command: d::MavCmd, p: [f32; 7]) -> Msg {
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

    fn target(x: f32, y: f32, z: f32) -> Msg {
        Msg::SET_POSITION_TARGET_LOCAL_NED(d::SET_POSITION_TARGET_LOCAL_NED_DATA {
            x,
            y,
            z,
            type_mask: d::PositionTargetTypemask::from_bits_truncate(0b1101_1111_1000),
            coordinate_frame: d::MavFrame::MAV_FRAME_LOCAL_NED,
            ..Default::default()
        })
    }

    fn acks(out: &[Msg]) -> Vec<(d::MavCmd, d::MavResult)> {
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
    fn fly(ap: &mut Autopilot, secs: f64, sp: Option<(f32, f32, f32)>) -> Vec<Msg> {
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
    fn go_offboard(ap: &mut Autopilot) {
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

    fn px4() -> Autopilot {
        let mut ap = Autopilot::new(AutopilotConfig::new(Personality::Px4));
        fly(&mut ap, 3.0, None);
        assert!(ap.ready());
        ap
    }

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

    #[test]
    fn ardupilot_streams_only_when_asked_and_takes_off_in_guided() {
        let mut ap = Autopilot::new(AutopilotConfig::new(Personality::ArduPilot));
        let out = fly(&mut ap, 2.0, None);
        assert!(
            out.iter().all(|m| matches!(m, Msg::HEARTBEAT(_))),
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

    fn offboard_hover(scenario: crate::sim::Scenario) -> Autopilot {
        let mut c = AutopilotConfig::new(Personality::Px4);
        c.scenario = scenario;
        let mut ap = Autopilot::new(c);
        fly(&mut ap, 3.0, None);
        go_offboard(&mut ap);
        fly(&mut ap, 5.0, Some((0.0, 0.0, -2.0)));
        ap
    }

    #[test]
    fn every_fault_acts_at_its_time() {
        use crate::sim::{Gust, Scenario};
        // A sideways gust pushes the vehicle off its setpoint while it blows.
        let mut ap = offboard_hover(Scenario {
            gusts: vec![Gust {
                start: 10.0,
                duration: 1.5,
                velocity: [0.0, 4.0, 0.0],
            }],
            ..Scenario::default()
        });
        let mut worst: f64 = 0.0;
        for _ in 0..(3.0 / 0.004) as usize {
            if (ap.now * 250.0).round() as i64 % 12 == 0 {
                ap.handle(&target(0.0, 0.0, -2.0));
            }
            ap.step(0.004);
            worst = worst.max(ap.vehicle.p.east.abs());
        }
        assert!(worst > 0.1, "the gust moved it {worst} m");
        // The estimator fails: the vehicle lands.
        let mut ap = offboard_hover(Scenario {
            estimator_failure_at: Some(10.0),
            ..Scenario::default()
        });
        let out = fly(&mut ap, 1.0, Some((0.0, 0.0, -2.0)));
        assert_eq!(ap.mode, Mode::Land);
        assert!(out.iter().any(|m| matches!(m, Msg::STATUSTEXT(t) if t.text.to_str().unwrap_or("").starts_with("Position estimate lost"))));
        assert!(!ap.ready());
        // A low battery is reported.
        let mut ap = offboard_hover(Scenario {
            low_battery_at: Some(10.0),
            ..Scenario::default()
        });
        fly(&mut ap, 1.0, Some((0.0, 0.0, -2.0)));
        assert!(ap.battery <= 0.15);
        // A pilot takes over: out of OFFBOARD, holding with the sticks.
        let mut ap = offboard_hover(Scenario {
            pilot_at: Some(10.0),
            ..Scenario::default()
        });
        fly(&mut ap, 3.0, Some((0.0, 0.0, -2.0)));
        assert_eq!(ap.mode, Mode::Position);
        assert!(
            (ap.vehicle.p.down + 2.0).abs() < 0.2,
            "holds, does not sink: {}",
            ap.vehicle.p.down
        );
        // A drifting estimate moves the true vehicle while the reported position stays put.
        let mut ap = offboard_hover(Scenario {
            position_drift: [0.05, 0.0, 0.0],
            ..Scenario::default()
        });
        fly(&mut ap, 4.0, Some((0.0, 0.0, -2.0)));
        let Some(Msg::LOCAL_POSITION_NED(l)) = ap.message(ids::LOCAL_POSITION_NED) else {
            panic!("a local position")
        };
        assert!(l.x.abs() < 0.1, "reported {}", l.x);
        assert!(ap.vehicle.p.north < -0.4, "true {}", ap.vehicle.p.north);
    }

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

    #[test]
    fn params_read_and_write() {
        let mut ap = px4();
        ap.handle(&Msg::PARAM_SET(d::PARAM_SET_DATA {
            param_value: 0.0,
            param_id: "COM_OBL_RC_ACT".into(),
            ..Default::default()
        }));
        let out = fly(&mut ap, 0.01, None);
        let v: Vec<(String, f32)> = out
            .iter()
            .filter_map(|m| {
                if let Msg::PARAM_VALUE(p) = m {
                    Some((
                        p.param_id
                            .to_str()
                            .unwrap_or("")
                            .trim_end_matches('\0')
                            .to_string(),
                        p.param_value,
                    ))
                } else {
                    None
                }
            })
            .collect();
        assert_eq!(v, vec![("COM_OBL_RC_ACT".to_string(), 0.0)]);
        // With COM_OBL_RC_ACT = 0 a lost stream leaves the vehicle sinking in POSCTL.
        go_offboard(&mut ap);
        fly(&mut ap, 5.0, Some((0.0, 0.0, -2.0)));
        fly(&mut ap, 4.0, None);
        assert_eq!(ap.mode, Mode::Position);
        assert!(ap.vehicle.p.down > -1.0, "sinking: {}", ap.vehicle.p.down);
    }

    #[test]
    fn an_uploaded_fence_holds_the_vehicle_at_its_edge() {
        let mut ap = offboard_hover(crate::sim::Scenario::default());
        // A 4 m square around the origin, uploaded with the mission protocol.
        let (lat0, lon0, _) = ap.config.origin;
        let deg = |m: f64| m / 6_371_000.0_f64 * 180.0 / std::f64::consts::PI;
        let corner = |n: f64, e: f64| {
            (
                (1e7 * (lat0 + deg(n))) as i32,
                (1e7 * (lon0 + deg(e) / lat0.to_radians().cos())) as i32,
            )
        };
        let corners = [
            corner(-2.0, -2.0),
            corner(-2.0, 2.0),
            corner(2.0, 2.0),
            corner(2.0, -2.0),
        ];
        ap.handle(&Msg::MISSION_COUNT(d::MISSION_COUNT_DATA {
            count: 4,
            mission_type: d::MavMissionType::MAV_MISSION_TYPE_FENCE,
            ..Default::default()
        }));
        for (seq, (x, y)) in corners.iter().enumerate() {
            let out = fly(&mut ap, 0.01, Some((0.0, 0.0, -2.0)));
            assert!(
                out.iter()
                    .any(|m| matches!(m, Msg::MISSION_REQUEST_INT(r) if usize::from(r.seq) == seq)),
                "asks for item {seq}"
            );
            ap.handle(&Msg::MISSION_ITEM_INT(d::MISSION_ITEM_INT_DATA {
                seq: seq as u16,
                x: *x,
                y: *y,
                param1: 4.0,
                command: d::MavCmd::MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                mission_type: d::MavMissionType::MAV_MISSION_TYPE_FENCE,
                ..Default::default()
            }));
        }
        let out = fly(&mut ap, 0.01, Some((0.0, 0.0, -2.0)));
        assert!(out.iter().any(|m| matches!(m, Msg::MISSION_ACK(a) if a.mavtype == d::MavMissionResult::MAV_MISSION_ACCEPTED)));
        // Sent towards 5 m north, it stops at the fence and holds.
        fly(&mut ap, 8.0, Some((5.0, 0.0, -2.0)));
        assert_eq!(ap.mode, Mode::Hold);
        assert!(
            ap.vehicle.p.north < 3.0 && ap.vehicle.p.north > 1.5,
            "{}",
            ap.vehicle.p.north
        );
    }

    #[test]
    fn the_reported_position_is_noisy_as_asked() {
        let mut c = AutopilotConfig::new(Personality::Px4);
        c.scenario.position_noise = 0.05;
        c.scenario.seed = 3;
        let mut ap = Autopilot::new(c);
        let xs: Vec<f64> = (0..2000)
            .map(|_| match ap.message(ids::LOCAL_POSITION_NED) {
                Some(Msg::LOCAL_POSITION_NED(l)) => f64::from(l.x),
                _ => unreachable!("PX4 always reports"),
            })
            .collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64).sqrt();
        assert!(
            mean.abs() < 0.01 && (sd - 0.05).abs() < 0.005,
            "mean {mean}, sd {sd}"
        );
        // Seeded: the same noise again.
        let mut c = AutopilotConfig::new(Personality::Px4);
        c.scenario.position_noise = 0.05;
        c.scenario.seed = 3;
        let mut again = Autopilot::new(c);
        let Some(Msg::LOCAL_POSITION_NED(l)) = again.message(ids::LOCAL_POSITION_NED) else {
            unreachable!()
        };
        assert_eq!(f64::from(l.x), xs[0]);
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
