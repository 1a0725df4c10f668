//! The JSON messages of a flight log, one type per channel. Each derives its JSON Schema
//! (`schemars`), which the log declares with the channel, so any reader can check a message
//! against it; `inspect` and `plot` read them back with serde.
//!
//! Positions and velocities are in the mission frame (ENU, metres, m/s) unless the field
//! says `ned` (the autopilot's local frame). Times: `boot` is autopilot time (s since boot),
//! `t` is mission time (s since mission time 0).

use crate::traj::TaskRecord;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Topic names, one place.
pub mod topics {
    /// Frames received from the vehicle.
    pub const MAVLINK_IN: &str = "/mavlink/in";
    /// Frames sent to the vehicle.
    pub const MAVLINK_OUT: &str = "/mavlink/out";
    /// The vehicle's pose in the site frame (`foxglove.PoseInFrame`).
    pub const POSE: &str = "/vehicle/pose";
    /// Decoded telemetry.
    pub const TELEMETRY: &str = "/vehicle/telemetry";
    /// The samples of the flown trajectory (what the flight scored).
    pub const FLOWN: &str = "/flown";
    /// Every setpoint sent.
    pub const SETPOINTS: &str = "/setpoints";
    /// Every plan and replan.
    pub const PLANS: &str = "/plans";
    /// The live monitor.
    pub const MONITOR: &str = "/monitor";
    /// Site updates applied in flight.
    pub const UPDATES: &str = "/site/updates";
    /// Events (`foxglove.Log`).
    pub const EVENTS: &str = "/events";
    /// The site in 3D (`foxglove.SceneUpdate`).
    pub const SCENE_SITE: &str = "/scene/site";
    /// The planned and flown paths in 3D (`foxglove.SceneUpdate`).
    pub const SCENE_PATHS: &str = "/scene/paths";
    /// How the flight ended: its outcome and the vehicle's last state (one message, at the end).
    pub const OUTCOME: &str = "/outcome";
    /// Where the vehicle is on Earth (`foxglove.LocationFix`), for the Map panel: from the
    /// autopilot's home and local position, or from the mission's geodetic `[frame]`.
    pub const LOCATION: &str = "/vehicle/location";
    /// The transform tree (`foxglove.FrameTransforms`): the vehicle's body frame in the site
    /// frame, so that a 3D panel can follow the vehicle.
    pub const TF: &str = "/tf";
    /// The frame every 3D message is in: the site (the mission frame).
    pub const FRAME_ID: &str = "site";
    /// The vehicle's body frame (x forward, y left, z up), a child of the site frame.
    pub const BODY_FRAME_ID: &str = "base_link";
}

/// What the flight writes in words that a reader of the log looks for, one place: the flight
/// writes these, [`crate::review`] reads them back.
pub mod said {
    /// The warning at a lost link: this, the mission time the clock stopped at (seconds, two
    /// decimals), ` s`, and the rest.
    pub const LINK_LOST: &str = "link lost at mission time ";
    /// The event when a lost link is back: the companion commands hold before anything else.
    pub const LINK_BACK: &str = "link back: commanding hold before anything else";
}

/// One MAVLink 2 frame, as it went over the wire.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Frame {
    /// Message name, e.g. `HEARTBEAT`.
    pub name: String,
    /// Message id.
    pub msgid: u32,
    /// Sender's system id.
    pub sysid: u8,
    /// Sender's component id.
    pub compid: u8,
    /// Sequence number.
    pub seq: u8,
    /// The whole frame (header to signature), base64.
    #[schemars(extend("contentEncoding" = "base64"))]
    pub frame: String,
}

/// Decoded telemetry, at each local position message.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Telemetry {
    /// Autopilot time, s.
    pub boot: f64,
    /// Local position, NED, m.
    pub ned: [f64; 3],
    /// Local velocity, NED, m/s.
    pub ned_velocity: [f64; 3],
    /// Position in the mission frame, once the mission is placed.
    pub position: Option<[f64; 3]>,
    /// Where the vehicle is on Earth: latitude, longitude (degrees), altitude (m AMSL), from
    /// the autopilot's home and its local position, once the home is known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub geodetic: Option<[f64; 3]>,
    /// Roll, pitch and yaw (NED), rad, when known.
    pub attitude: Option<[f64; 3]>,
    /// Battery remaining, percent, when known.
    pub battery: Option<u8>,
    /// The flight mode, as the autopilot names it.
    pub mode: String,
    /// Armed.
    pub armed: bool,
    /// The link's latest round trip (MAVLink TIMESYNC), ms, once one was measured.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link_rtt_ms: Option<f64>,
}

/// How the flight ended, recorded once when its summary is made.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct OutcomeMsg {
    /// `completed`, `aborted` or `did not fly`.
    pub outcome: String,
    /// Why it was aborted or did not fly.
    pub reason: Option<String>,
    /// Whether the vehicle was left safe: `untouched` (never armed by the companion),
    /// `confirmed` or `not confirmed`.
    pub safety: String,
    /// The vehicle's end, in words (the summary's `vehicle:` line).
    pub vehicle: String,
    /// An internal error of the companion's, caught by its supervisor.
    pub panic: Option<String>,
    /// The safe action commanded first at the end: `hold`, `land`, `rtl`; `null` when a
    /// pilot, the autopilot's failsafe or a lost link had the vehicle, or nothing flew.
    pub action: Option<String>,
    /// The vehicle's state at the end: its last position sample, with the mode and armed
    /// state shown then (`null` when no position was ever received).
    pub last: Option<Telemetry>,
}

/// One sample of the flown trajectory: exactly what the flight scored.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FlownSample {
    /// Mission time, s.
    pub t: f64,
    /// Position, mission frame, m.
    pub p: [f64; 3],
    /// Velocity, mission frame, m/s.
    pub v: [f64; 3],
    /// Distance to the plan at `t`, m.
    pub error: f64,
}

/// One setpoint sent.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Setpoint {
    /// Autopilot time it was sent at, s.
    pub boot: f64,
    /// Whether it starts a stream (after a pause): no period ends at it.
    pub first: bool,
    /// What it follows: `hold`, `transit` or `plan`.
    pub reference: String,
    /// The plan version, when following a plan.
    pub version: Option<u64>,
    /// Position, mission frame, m.
    pub p: [f64; 3],
    /// Velocity feed-forward, m/s.
    pub v: [f64; 3],
    /// Acceleration feed-forward, m/s².
    pub a: [f64; 3],
    /// Heading, ENU yaw, rad.
    pub yaw: f64,
    /// Sent while a replan joined the previous plan (the summary's join figures come from
    /// exactly these setpoints).
    #[serde(default)]
    pub joining: bool,
}

fn exact() -> bool {
    true
}

/// A plan the flight took (version 1 is the first; each replan adds one).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PlanMsg {
    /// Plan version.
    pub version: u64,
    /// Why it was made: `initial`, or the replan's trigger.
    pub reason: String,
    /// Mission time it starts at, s.
    pub t0: f64,
    /// Its exact mission robustness, m (a lower bound when `rho_exact` is false; `null`:
    /// `-inf`, no sequence can be met).
    #[serde(deserialize_with = "crate::traj::planfile::robustness::read")]
    #[schemars(with = "Option<f64>")]
    pub rho: f64,
    /// Whether `rho` is exact or a sequence bound (`docs/planner.md`, "Scale").
    #[serde(default = "exact")]
    pub rho_exact: bool,
    /// Its energy `E`.
    pub energy: f64,
    /// The attachment holding it as a plan file.
    pub attachment: String,
    /// Its schedule.
    pub tasks: Vec<TaskRecord>,
}

/// A task's state, as the live monitor sees it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TaskStatus {
    /// The operator.
    pub operator: String,
    /// `pending`, `now` or `served`.
    pub state: String,
}

/// The live monitor after a sample.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MonitorMsg {
    /// Mission time, s.
    pub t: f64,
    /// Lower end of the robust satisfaction interval, m (`null`: not bounded yet).
    pub rho_lo: Option<f64>,
    /// Upper end, m (`null`: not bounded yet).
    pub rho_hi: Option<f64>,
    /// Predicted `rho` of the whole mission, m.
    pub rho_predicted: Option<f64>,
    /// Tracking error, m.
    pub error: f64,
    /// Tools on board.
    pub tools_left: usize,
    /// Each operator's task.
    pub tasks: Vec<TaskStatus>,
}

/// A site update the flight applied.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SiteUpdate {
    /// Mission time, s.
    pub t: f64,
    /// What changed, in words.
    pub what: String,
    /// The update, as a JSON line (the format of `--updates`).
    pub line: String,
}
