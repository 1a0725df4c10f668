//! The mission: the site and the job, read from a TOML file and checked once.
//!
//! `TOML text -> raw::RawMission (serde) -> Mission (validated, typed)`. Everything downstream
//! takes a [`Mission`] and trusts it: every box is well formed, every duration is a whole
//! number of samples, the start is free, every operator has a handover box. The file format
//! is documented in `docs/mission-format.md`.
//!
//! This module owns the file model, validation, geometry ([`Box3`]) and frames ([`Enu`],
//! [`Ned`]); it knows nothing of STL, tours or flight.

pub mod fleet;
pub mod geometry;
mod raw;
pub mod shorthand;
pub mod source;
mod summary;
pub mod update;
mod validate;

pub use fleet::{Fleet, FleetVehicle, Traffic};
pub use geometry::Box3;
pub use raw::key_paths;
pub use shorthand::{Shorthand, Side};
pub use source::{Diagnostic, FieldPath};
pub use summary::{explain, feasibility, fleet_summary, rest_to_rest_time, summary, Summary};
pub use update::{Update, UpdateError};

/// The most operators a mission may have: a partial sequence's set of served operators is a
/// 64-bit mask.
pub const MAX_OPERATORS: usize = 64;

use crate::coord::{Enu, Geodetic};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// A checked mission.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Mission {
    /// The mission's name.
    pub name: String,
    /// Timing, in seconds and in samples.
    pub timing: Timing,
    /// Where the mission's origin is on Earth (`[frame]`), when given: the companion then
    /// places the mission through the autopilot's home position.
    pub origin: Option<Geodetic>,
    /// The vehicle: start, limits, tool capacity.
    pub vehicle: Vehicle,
    /// The region the vehicle must stay inside.
    pub workspace: Box3,
    /// Regions the vehicle must never enter.
    pub obstacles: Vec<Region>,
    /// Refill stations (the mission also ends in one).
    pub stations: Vec<Region>,
    /// The people to serve, each once.
    pub operators: Vec<Operator>,
    /// The shorthand dimensions in force (defaults unless `[shorthand]` changed them).
    pub shorthand: Shorthand,
    /// Other vehicles' planned paths that this vehicle keeps apart from at every sample: a
    /// fleet's vehicles plan around each other with them (`docs/fleet.md`). Never in a file:
    /// empty for every mission read, and then nothing here changes.
    #[serde(skip)]
    pub traffic: Vec<Traffic>,
    /// The operators of the site that other vehicles of a fleet serve, as they stand: their
    /// bodies and behind regions are among the obstacles, and a site update
    /// ([`Update::Serve`]) hands one of them to this vehicle. Never in a file: empty for every
    /// mission read.
    #[serde(skip)]
    pub others: Vec<Operator>,
}

/// `[timing]`, checked: every duration is a whole number of samples.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Timing {
    /// Mission horizon `T_N`, seconds.
    pub horizon: f64,
    /// Sample time `T_s`, seconds.
    pub sample_time: f64,
    /// Handover dwell `T_han`, seconds.
    pub handover_time: f64,
    /// Refill dwell `T_rs`, seconds.
    pub refill_time: f64,
    /// Approach window `T_app`, seconds (default 2).
    pub approach_window: f64,
    /// `N = T_N / T_s`.
    pub n: usize,
    /// `n_han = T_han / T_s`.
    pub n_han: usize,
    /// `n_rs = T_rs / T_s`.
    pub n_rs: usize,
    /// `n_app = T_app / T_s`.
    pub n_app: usize,
}

/// `[vehicle]`, checked.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Vehicle {
    /// The depot: hovering here at rest at `t = 0`.
    pub start: Enu,
    /// Per-axis velocity limit `vmax^j`, m/s.
    pub max_velocity: [f64; 3],
    /// Per-axis acceleration limit `amax^j`, m/s².
    pub max_acceleration: [f64; 3],
    /// Tools carried at once (at least 1).
    pub capacity: usize,
    /// Tools on board at the start: `capacity` for a mission file; fewer for the rest of a
    /// mission that has already served some operators ([`Mission::remaining`]).
    pub tools_at_start: usize,
    /// Velocity at the start: at rest for a mission file; the vehicle's velocity for the rest
    /// of a mission in flight.
    pub start_velocity: Enu,
}

/// A named box: an obstacle or a station.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Region {
    /// Unique name.
    pub name: String,
    /// Where it is.
    pub region: Box3,
}

/// A person to hand a tool to.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Operator {
    /// Unique name.
    pub name: String,
    /// Where the operator stands (feet), when given.
    pub position: Option<Enu>,
    /// ENU heading, radians, when given.
    pub heading: Option<f64>,
    /// The operator's body: never entered.
    pub body: Option<Box3>,
    /// Where the handover happens: the vehicle dwells inside for `T_han`.
    pub handover: Box3,
    /// The region behind the operator: never entered.
    pub behind: Option<Box3>,
    /// Approach boxes: one of them is passed at most `T_app` before the handover starts.
    pub approach: Vec<Approach>,
    /// Which boxes were derived by the shorthand rather than written.
    pub derived: Vec<&'static str>,
}

impl Operator {
    /// The regions of this operator the vehicle must never enter (body, behind).
    pub fn keep_out(&self) -> impl Iterator<Item = (&'static str, &Box3)> {
        self.body
            .iter()
            .map(|b| ("body", b))
            .chain(self.behind.iter().map(|b| ("behind", b)))
    }
}

/// One approach box, with the side it was derived from when it came from the shorthand.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Approach {
    /// The side name, for derived boxes.
    pub side: Option<Side>,
    /// The box.
    pub region: Box3,
}

impl Mission {
    /// What is left of this mission at sample `k0`, at `p` moving at `v` with `tools` on board,
    /// the operators with `served[q]` already served: a mission over the remaining
    /// `N - k0` samples whose start is `p`. Used to replan in flight.
    ///
    /// A served operator has no task left but still stands there: their body and behind
    /// regions stay keep-out, as obstacles named `NAME body` and `NAME behind`, so that no
    /// replan trades their clearance away.
    pub fn remaining(&self, k0: usize, p: Enu, v: Enu, served: &[bool], tools: usize) -> Mission {
        let mut m = self.clone();
        let t = &mut m.timing;
        t.n = t.n.saturating_sub(k0);
        t.horizon = t.n as f64 * t.sample_time;
        m.vehicle.start = p;
        m.vehicle.start_velocity = v;
        m.vehicle.tools_at_start = tools.min(m.vehicle.capacity);
        for t in &mut m.traffic {
            *t = t.from(k0);
        }
        let (done, left): (Vec<_>, Vec<_>) = self
            .operators
            .iter()
            .zip(served.iter().chain(std::iter::repeat(&false)))
            .partition(|(_, s)| **s);
        m.operators = left.into_iter().map(|(o, _)| o.clone()).collect();
        for (o, _) in done {
            m.obstacles.extend(o.keep_out().map(|(what, b)| Region {
                name: format!("{} {what}", o.name),
                region: *b,
            }));
        }
        m
    }

    /// Every region the vehicle must stay out of: obstacles, bodies and behind regions,
    /// with a label such as `obstacle tower` or `ho1 behind`.
    pub fn keep_out(&self) -> Vec<(String, Box3)> {
        let mut v: Vec<(String, Box3)> = self
            .obstacles
            .iter()
            .map(|o| (format!("obstacle {}", o.name), o.region))
            .collect();
        for op in &self.operators {
            for (what, b) in op.keep_out() {
                v.push((format!("{} {what}", op.name), *b));
            }
        }
        v
    }
}

/// Why a mission could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The file could not be read.
    #[error("cannot read mission file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file was read but is not UTF-8 text.
    #[error("cannot read mission file {}: it is not UTF-8 text (byte {at} is not)", .path.display())]
    NotUtf8 {
        /// The file.
        path: PathBuf,
        /// The offset of the first byte that is not.
        at: usize,
    },
    /// The file was read but is not a valid mission.
    #[error("{}", render_all(.file, .problems))]
    Invalid {
        /// The file name as given.
        file: String,
        /// Every problem found, in file order.
        problems: Vec<Diagnostic>,
    },
}

fn render_each(file: &str, problems: &[Diagnostic]) -> String {
    let s: Vec<String> = problems.iter().map(|d| d.render(file)).collect();
    s.join("\n")
}

fn render_all(file: &str, problems: &[Diagnostic]) -> String {
    let mut s: Vec<String> = problems.iter().map(|d| d.render(file)).collect();
    s.push(format!(
        "{file}: {} problem{} found",
        problems.len(),
        if problems.len() == 1 { "" } else { "s" }
    ));
    s.join("\n")
}

/// A valid mission that no trajectory can satisfy, and why ([`feasibility`]), each reason at
/// its line (`handover check`, exit 3).
#[derive(Debug, thiserror::Error)]
#[error("{}", render_each(.file, .problems))]
pub struct Unsatisfiable {
    /// The file name as given.
    pub file: String,
    /// Every reason found, in file order.
    pub problems: Vec<Diagnostic>,
}

/// Reads and checks a mission file.
///
/// # Errors
/// [`LoadError::Io`] when the file cannot be read, [`LoadError::Invalid`] with every problem
/// found when it is not a valid mission.
pub fn load(path: &Path) -> Result<Mission, LoadError> {
    parse(&read(path)?, &path.display().to_string())
}

/// Reads and checks a mission file of one vehicle or a fleet ([`load_fleet`]), then looks
/// for what makes the valid mission impossible to satisfy ([`feasibility`] against the lower
/// bound on the mission time, [`Fleet::time_lower_bound`] of the one-vehicle bound
/// `time_bound`, `tour::time_lower_bound`), located in the file.
///
/// # Errors
/// As [`load_fleet`].
pub fn check(
    path: &Path,
    time_bound: impl Fn(&Mission) -> f64,
) -> Result<(Fleet, f64, Option<Unsatisfiable>), LoadError> {
    let text = read(path)?;
    let file = path.display().to_string();
    let f = parse_fleet(&text, &file)?;
    let bound = f.time_lower_bound(time_bound);
    let mut problems = feasibility(f.site(), bound);
    problems.extend(f.ending_problem());
    if problems.is_empty() {
        return Ok((f, bound, None));
    }
    // The text parsed as a mission, so it parses as TOML: the lines are found.
    if let Ok(source) = source::Source::parse(&text) {
        for d in &mut problems {
            d.at = Some(source.locate(&d.path));
        }
    }
    problems.sort_by_key(|d| d.at);
    Ok((f, bound, Some(Unsatisfiable { file, problems })))
}

/// Reads and checks a mission file flown by one vehicle or by a fleet: `[vehicle]` (a fleet
/// of one, named [`fleet::SINGLE_VEHICLE_NAME`]) or `[[vehicles]]` with `[fleet]`.
///
/// # Errors
/// As [`load`], but a fleet of several vehicles is a fleet, not an error.
pub fn load_fleet(path: &Path) -> Result<Fleet, LoadError> {
    parse_fleet(&read(path)?, &path.display().to_string())
}

/// Checks the text of a mission of one vehicle or a fleet ([`load_fleet`]); `file` names it
/// in messages.
///
/// # Errors
/// [`LoadError::Invalid`] with every problem found.
pub fn parse_fleet(text: &str, file: &str) -> Result<Fleet, LoadError> {
    let p = validate::parse(text).map_err(|problems| LoadError::Invalid {
        file: file.to_string(),
        problems,
    })?;
    if p.fleet.is_empty() {
        return Ok(Fleet {
            vehicles: vec![FleetVehicle {
                name: fleet::SINGLE_VEHICLE_NAME.to_string(),
                system_id: None,
                mission: p.mission,
            }],
            separation: 0.0,
        });
    }
    let vehicles = p
        .fleet
        .into_iter()
        .map(|v| FleetVehicle {
            name: v.name,
            system_id: v.system_id,
            mission: Mission {
                vehicle: v.vehicle,
                ..p.mission.clone()
            },
        })
        .collect();
    Ok(Fleet {
        vehicles,
        separation: p.separation,
    })
}

/// Reads and checks a mission file like [`load`], and returns its bytes too (a plan file
/// names the mission it was planned for by their hash).
///
/// # Errors
/// As [`load`], and [`LoadError::NotUtf8`].
pub fn load_with_bytes(path: &Path) -> Result<(Mission, Vec<u8>), LoadError> {
    let text = read(path)?;
    let m = parse(&text, &path.display().to_string())?;
    Ok((m, text.into_bytes()))
}

/// [`load_fleet`], with the file's bytes (what a plan file hashes).
///
/// # Errors
/// As [`load_fleet`].
pub fn load_fleet_with_bytes(path: &Path) -> Result<(Fleet, Vec<u8>), LoadError> {
    let text = read(path)?;
    let f = parse_fleet(&text, &path.display().to_string())?;
    Ok((f, text.into_bytes()))
}

/// The text of a mission file: its bytes, which must be UTF-8 (else where they stop being).
fn read(path: &Path) -> Result<String, LoadError> {
    let bytes = std::fs::read(path).map_err(|source| LoadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    String::from_utf8(bytes).map_err(|e| LoadError::NotUtf8 {
        path: path.to_path_buf(),
        at: e.utf8_error().valid_up_to(),
    })
}

/// Checks the text of a mission one vehicle flies (`[vehicle]`, or `[[vehicles]]` with one
/// entry: the same mission); `file` names it in messages.
///
/// # Errors
/// [`LoadError::Invalid`] with every problem found; a fleet of several vehicles is one
/// ([`load_fleet`] reads those).
pub fn parse(text: &str, file: &str) -> Result<Mission, LoadError> {
    validate::parse_one(text).map_err(|problems| LoadError::Invalid {
        file: file.to_string(),
        problems,
    })
}
