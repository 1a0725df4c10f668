//! The mission file exactly as written: serde structs that mirror the TOML, nothing checked.
//!
//! [`super::validate`] turns a [`RawMission`] into a checked [`super::Mission`]; nothing
//! downstream sees these types. The key tree of the format lives in [`KEYS`] beside the structs
//! so that unknown keys can all be reported at once (serde stops at the first) with a
//! "did you mean".

use serde::Deserialize;

/// The whole file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMission {
    pub name: String,
    pub timing: RawTiming,
    /// One vehicle, or a fleet in `vehicles` (one of the two).
    pub vehicle: Option<RawVehicle>,
    #[serde(default)]
    pub vehicles: Vec<RawFleetVehicle>,
    pub fleet: Option<RawFleet>,
    pub workspace: RawBox,
    #[serde(default)]
    pub obstacles: Vec<RawNamedBox>,
    #[serde(default)]
    pub stations: Vec<RawNamedBox>,
    #[serde(default)]
    pub operators: Vec<RawOperator>,
    #[serde(default)]
    pub shorthand: RawShorthand,
    pub frame: Option<RawFrame>,
}

/// `[frame]`: where the mission's origin is on Earth.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFrame {
    pub lat: f64,
    pub lon: f64,
    pub alt: f64,
}

/// `[timing]`, seconds.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTiming {
    pub horizon: f64,
    pub sample_time: f64,
    pub handover_time: f64,
    pub refill_time: f64,
    pub approach_window: Option<f64>,
}

/// `[vehicle]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawVehicle {
    pub start: [f64; 3],
    pub max_velocity: RawLimit,
    pub max_acceleration: RawLimit,
    pub capacity: i64,
}

/// `[[vehicles]]`: one vehicle of a fleet, `[vehicle]` with a name and a system id.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFleetVehicle {
    pub name: String,
    pub start: [f64; 3],
    pub max_velocity: RawLimit,
    pub max_acceleration: RawLimit,
    pub capacity: i64,
    pub system_id: Option<i64>,
}

impl RawFleetVehicle {
    /// Its `[vehicle]` part.
    pub fn vehicle(&self) -> RawVehicle {
        RawVehicle {
            start: self.start,
            max_velocity: self.max_velocity,
            max_acceleration: self.max_acceleration,
            capacity: self.capacity,
        }
    }
}

/// `[fleet]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFleet {
    pub separation: Option<f64>,
}

/// A limit given once for every axis or per axis.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(untagged)]
pub enum RawLimit {
    Same(f64),
    PerAxis([f64; 3]),
}

impl RawLimit {
    pub fn per_axis(self) -> [f64; 3] {
        match self {
            RawLimit::Same(v) => [v; 3],
            RawLimit::PerAxis(a) => a,
        }
    }
}

/// `{ min, max, yaw }`.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawBox {
    pub min: [f64; 3],
    pub max: [f64; 3],
    #[serde(default)]
    pub yaw: f64,
}

/// An obstacle or a station: a named box.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawNamedBox {
    pub name: String,
    pub min: [f64; 3],
    pub max: [f64; 3],
    #[serde(default)]
    pub yaw: f64,
}

impl RawNamedBox {
    pub fn bounds(&self) -> RawBox {
        RawBox {
            min: self.min,
            max: self.max,
            yaw: self.yaw,
        }
    }
}

/// `[[operators]]`: explicit boxes, or the shorthand (position, heading, approach sides).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawOperator {
    pub name: String,
    pub position: Option<[f64; 3]>,
    /// Radians; `heading_deg` is the same in degrees (at most one of the two).
    pub heading: Option<f64>,
    pub heading_deg: Option<f64>,
    pub body: Option<RawBox>,
    pub handover: Option<RawBox>,
    pub behind: Option<RawBox>,
    pub approach: Option<Vec<RawApproach>>,
}

/// One approach entry: a side name (`"front"`, `"left"`, `"right"`, `"top"`) or a box.
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum RawApproach {
    Side(String),
    Box(RawBox),
}

/// `[shorthand]`: the dimensions used to derive operator boxes; every key optional.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawShorthand {
    pub reach: Option<f64>,
    pub handover_height: Option<f64>,
    pub handover_size: Option<f64>,
    pub body_size: Option<[f64; 3]>,
    pub behind_depth: Option<f64>,
    pub behind_width: Option<f64>,
    pub behind_height: Option<f64>,
    pub approach_depth: Option<f64>,
    pub approach_margin: Option<f64>,
}

/// What a table may hold.
pub enum Keys {
    /// A table with these keys; each maps to what its value may hold.
    Table(&'static [(&'static str, Keys)]),
    /// An array whose table elements hold these keys.
    Array(&'static Keys),
    /// A plain value (or an array of values), not checked for keys.
    Leaf,
}

const BOX: Keys = Keys::Table(&[
    ("min", Keys::Leaf),
    ("max", Keys::Leaf),
    ("yaw", Keys::Leaf),
]);
const NAMED_BOX: Keys = Keys::Table(&[
    ("name", Keys::Leaf),
    ("min", Keys::Leaf),
    ("max", Keys::Leaf),
    ("yaw", Keys::Leaf),
]);

/// The key tree of the mission format.
pub const KEYS: Keys = Keys::Table(&[
    ("name", Keys::Leaf),
    (
        "timing",
        Keys::Table(&[
            ("horizon", Keys::Leaf),
            ("sample_time", Keys::Leaf),
            ("handover_time", Keys::Leaf),
            ("refill_time", Keys::Leaf),
            ("approach_window", Keys::Leaf),
        ]),
    ),
    (
        "vehicle",
        Keys::Table(&[
            ("start", Keys::Leaf),
            ("max_velocity", Keys::Leaf),
            ("max_acceleration", Keys::Leaf),
            ("capacity", Keys::Leaf),
        ]),
    ),
    (
        "vehicles",
        Keys::Array(&Keys::Table(&[
            ("name", Keys::Leaf),
            ("start", Keys::Leaf),
            ("max_velocity", Keys::Leaf),
            ("max_acceleration", Keys::Leaf),
            ("capacity", Keys::Leaf),
            ("system_id", Keys::Leaf),
        ])),
    ),
    ("fleet", Keys::Table(&[("separation", Keys::Leaf)])),
    ("workspace", BOX),
    (
        "frame",
        Keys::Table(&[
            ("lat", Keys::Leaf),
            ("lon", Keys::Leaf),
            ("alt", Keys::Leaf),
        ]),
    ),
    ("obstacles", Keys::Array(&NAMED_BOX)),
    ("stations", Keys::Array(&NAMED_BOX)),
    (
        "operators",
        Keys::Array(&Keys::Table(&[
            ("name", Keys::Leaf),
            ("position", Keys::Leaf),
            ("heading", Keys::Leaf),
            ("heading_deg", Keys::Leaf),
            ("body", BOX),
            ("handover", BOX),
            ("behind", BOX),
            ("approach", Keys::Array(&BOX)),
        ])),
    ),
    (
        "shorthand",
        Keys::Table(&[
            ("reach", Keys::Leaf),
            ("handover_height", Keys::Leaf),
            ("handover_size", Keys::Leaf),
            ("body_size", Keys::Leaf),
            ("behind_depth", Keys::Leaf),
            ("behind_width", Keys::Leaf),
            ("behind_height", Keys::Leaf),
            ("approach_depth", Keys::Leaf),
            ("approach_margin", Keys::Leaf),
        ]),
    ),
]);

/// Every key of the format as a dotted path (`timing.horizon`, `operators.approach.min`).
pub fn key_paths() -> Vec<String> {
    fn walk(k: &Keys, prefix: &str, out: &mut Vec<String>) {
        match k {
            Keys::Table(entries) => {
                for (name, sub) in entries.iter() {
                    let p = if prefix.is_empty() {
                        name.to_string()
                    } else {
                        format!("{prefix}.{name}")
                    };
                    out.push(p.clone());
                    walk(sub, &p, out);
                }
            }
            Keys::Array(elem) => walk(elem, prefix, out),
            Keys::Leaf => {}
        }
    }
    let mut out = Vec::new();
    walk(&KEYS, "", &mut out);
    out
}
