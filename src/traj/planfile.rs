//! The plan file: what `handover plan --out` writes and `handover fly --plan` reads.
//!
//! JSON, one object (`docs/planner.md` documents every key):
//!
//! ```json
//! { "format": "handover-plan", "version": 1,
//!   "mission": { "name": "mockup", "hash": "fnv1a64:..." },
//!   "settings": { "energy_weight": 0.0, "min_rho": null, "robustness": "exact", "cost": "time" },
//!   "rho": 0.2, "rho_exact": true, "safety": 0.28, "energy": 6.76, "feasible": true,
//!   "sequence": [ { "kind": "handover", "name": "ho1", "start": 4.15, "robustness": 0.2 }, ... ],
//!   "trajectory": { "t0": 0.0, "dt": 0.05, "columns": ["t","x","y","z","vx","vy","vz","ax","ay","az"],
//!                   "samples": [[0.0, 0.5, 2.0, 1.0, 0, 0, 0, 0.1, 0, 0], ...] } }
//! ```
//!
//! The mission hash (64-bit FNV-1a of the mission file's bytes) lets a reader refuse a plan
//! made for another version of the mission.

use crate::coord::Enu;
use crate::mission::Mission;
use crate::spec::{Task, Trajectory, CSV_HEADER};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The `format` value.
pub const FORMAT: &str = "handover-plan";
/// The `version` this build writes and reads.
pub const VERSION: u32 = 1;

fn exact() -> bool {
    true
}

/// A plan file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanFile {
    /// Always `"handover-plan"`.
    pub format: String,
    /// Format version.
    pub version: u32,
    /// Which mission.
    pub mission: MissionRef,
    /// How it was planned.
    pub settings: SettingsRecord,
    /// Exact mission robustness; a lower bound on it when `rho_exact` is false (`null`:
    /// no sequence of tasks can be met, `-inf`).
    #[serde(deserialize_with = "robustness::read")]
    pub rho: f64,
    /// Whether `rho` is the exact score (false: a sequence bound, on a site too large for the
    /// exact DP). Absent in older files, which were always exact.
    #[serde(default = "exact")]
    pub rho_exact: bool,
    /// Safety margin `S`.
    pub safety: f64,
    /// Energy `E`.
    pub energy: f64,
    /// Whether the trajectory satisfies the vehicle model.
    pub feasible: bool,
    /// The schedule attaining `rho`.
    pub sequence: Vec<TaskRecord>,
    /// The trajectory.
    pub trajectory: Samples,
}

/// The mission a plan was made for.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MissionRef {
    /// The mission's name.
    pub name: String,
    /// `fnv1a64:` and 16 hex digits of the mission file's bytes.
    pub hash: String,
}

/// The settings, as recorded.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SettingsRecord {
    /// `W`.
    pub energy_weight: f64,
    /// `R`, when least energy was asked for.
    pub min_rho: Option<f64>,
    /// `"exact"`, `"agm"` or `"lse"`.
    pub robustness: String,
    /// `"time"` or `"distance"`.
    pub cost: String,
}

/// One task of the schedule.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TaskRecord {
    /// `"handover"`, `"refill"` or `"end"`.
    pub kind: String,
    /// Operator or station name.
    pub name: String,
    /// Start, seconds of mission time.
    pub start: f64,
    /// The task's robustness at that start (`null`: `-inf`).
    #[serde(deserialize_with = "robustness::read")]
    #[schemars(with = "Option<f64>")]
    pub robustness: f64,
}

/// A robustness as JSON holds it. JSON has no infinity: serde writes `-inf` (a task or a
/// mission that no trajectory can meet) as `null`, and this reads `null` back as `-inf`, so
/// that a plan file or a flight log with such a value stays readable.
pub mod robustness {
    use serde::{Deserialize, Deserializer};

    /// Reads a number, or `null` as `-inf`.
    ///
    /// # Errors
    /// Neither a number nor `null`.
    pub fn read<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NEG_INFINITY))
    }

    #[cfg(test)]
    mod tests {
        use crate::traj::planfile::TaskRecord;

        #[test]
        fn a_task_no_trajectory_can_meet_reads_back_as_minus_infinity() {
            let t = TaskRecord {
                kind: "handover".into(),
                name: "ho1".into(),
                start: 1.5,
                robustness: f64::NEG_INFINITY,
            };
            let json = serde_json::to_string(&t).unwrap();
            assert!(json.contains("\"robustness\":null"), "{json}");
            let back: TaskRecord = serde_json::from_str(&json).unwrap();
            assert_eq!(back.robustness, f64::NEG_INFINITY);
            let finite = TaskRecord {
                robustness: 0.25,
                ..back
            };
            let again: TaskRecord =
                serde_json::from_str(&serde_json::to_string(&finite).unwrap()).unwrap();
            assert_eq!(again, finite);
            assert!(serde_json::from_str::<TaskRecord>(
                r#"{"kind":"end","name":"rs1","start":0,"robustness":"x"}"#
            )
            .is_err());
        }
    }
}

/// The trajectory samples.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Samples {
    /// Mission time of the first sample, seconds.
    pub t0: f64,
    /// Sample time, seconds.
    pub dt: f64,
    /// Always the CSV columns `t,x,y,z,vx,vy,vz,ax,ay,az`.
    pub columns: Vec<String>,
    /// One row per sample.
    pub samples: Vec<[f64; 10]>,
}

/// Why a plan file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum PlanFileError {
    /// Cannot read or write.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// Not valid JSON of this format.
    #[error("{path}:{line}:{column}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// Line.
        line: usize,
        /// Column.
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// Valid JSON, wrong content.
    #[error("{path}: {message}")]
    Content {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// 64-bit FNV-1a of `bytes`, as `fnv1a64:` and 16 hex digits.
pub fn mission_hash(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("fnv1a64:{h:016x}")
}

impl PlanFile {
    /// The record of a plan of mission `m` (read from `mission_bytes`).
    pub fn new(
        m: &Mission,
        mission_bytes: &[u8],
        plan: &super::Plan,
        settings: SettingsRecord,
    ) -> Self {
        let dt = m.timing.sample_time;
        let t0 = (m.timing.n + 1 - plan.trajectory.len()) as f64 * dt;
        let samples = plan.trajectory.rows(t0);
        let sequence = plan
            .score
            .schedule
            .iter()
            .map(|s| TaskRecord {
                kind: s.task.kind().to_string(),
                name: name_of(m, s.task),
                start: t0 + s.start as f64 * dt,
                robustness: s.value,
            })
            .collect();
        PlanFile {
            format: FORMAT.to_string(),
            version: VERSION,
            mission: MissionRef {
                name: m.name.clone(),
                hash: mission_hash(mission_bytes),
            },
            settings,
            rho: plan.score.rho,
            rho_exact: plan.score.method.is_exact(),
            safety: plan.score.safety,
            energy: plan.energy,
            feasible: plan.violations.is_empty(),
            sequence,
            trajectory: Samples {
                t0,
                dt,
                columns: CSV_HEADER.split(',').map(String::from).collect(),
                samples,
            },
        }
    }

    /// Writes the file (pretty JSON), through a temporary file so that a crash never leaves a
    /// half-written plan.
    ///
    /// # Errors
    /// I/O errors.
    pub fn write(&self, path: &Path) -> Result<(), PlanFileError> {
        let io = |source| PlanFileError::Io {
            path: path.to_path_buf(),
            source,
        };
        let text = serde_json::to_string_pretty(self).expect("plan records serialize");
        let tmp = path.with_extension("json.partial");
        std::fs::write(&tmp, text).map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)
    }

    /// Reads and checks a plan file.
    ///
    /// # Errors
    /// I/O, malformed JSON (with line and column), another format or version, a trajectory
    /// whose columns or sample times are wrong.
    pub fn read(path: &Path) -> Result<Self, PlanFileError> {
        let text = std::fs::read_to_string(path).map_err(|source| PlanFileError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses and checks a plan file's text; `path` names it in errors (a file, or a log's
    /// attachment).
    ///
    /// # Errors
    /// As [`PlanFile::read`], but for I/O.
    pub fn parse(text: &str, path: &Path) -> Result<Self, PlanFileError> {
        let f: PlanFile = serde_json::from_str(text).map_err(|e| PlanFileError::Format {
            path: path.to_path_buf(),
            line: e.line(),
            column: e.column(),
            message: e.to_string(),
        })?;
        let bad = |message: String| {
            Err(PlanFileError::Content {
                path: path.to_path_buf(),
                message,
            })
        };
        if f.format != FORMAT {
            return bad(format!("format is \"{}\", not \"{FORMAT}\"", f.format));
        }
        if f.version != VERSION {
            return bad(format!(
                "plan format version {} is not supported (this build reads version {VERSION})",
                f.version
            ));
        }
        if f.trajectory.columns.join(",") != CSV_HEADER {
            return bad(format!("trajectory.columns must be {CSV_HEADER}"));
        }
        let tr = &f.trajectory;
        if tr.samples.len() < 2 || tr.dt.is_nan() || tr.dt <= 0.0 {
            return bad("the trajectory needs at least 2 samples and a positive dt".to_string());
        }
        for (k, row) in tr.samples.iter().enumerate() {
            if row.iter().any(|x| !x.is_finite()) {
                return bad(format!("trajectory sample {k} has a non-finite value"));
            }
            if (row[0] - (tr.t0 + k as f64 * tr.dt)).abs() > 1e-6 {
                return bad(format!(
                    "trajectory sample {k} is at t = {} s, not {}",
                    row[0],
                    tr.t0 + k as f64 * tr.dt
                ));
            }
        }
        Ok(f)
    }

    /// Checks that this plan is for mission `m` as read from `mission_bytes`.
    ///
    /// # Errors
    /// Another mission, another version of it, another sample time or horizon.
    pub fn check_mission(
        &self,
        m: &Mission,
        mission_bytes: &[u8],
        path: &Path,
    ) -> Result<(), PlanFileError> {
        let bad = |message: String| {
            Err(PlanFileError::Content {
                path: path.to_path_buf(),
                message,
            })
        };
        if self.mission.name != m.name {
            return bad(format!(
                "the plan is for mission \"{}\", not \"{}\"",
                self.mission.name, m.name
            ));
        }
        let h = mission_hash(mission_bytes);
        if self.mission.hash != h {
            return bad(format!("the plan was made for another version of mission \"{}\" ({} != {h}); plan it again", m.name, self.mission.hash));
        }
        let tr = &self.trajectory;
        let end = tr.t0 + (tr.samples.len() - 1) as f64 * tr.dt;
        if (tr.dt - m.timing.sample_time).abs() > 1e-9 || (end - m.timing.horizon).abs() > 1e-6 {
            return bad(format!(
                "the trajectory ends at {end} s with dt {} s; the mission has {} s and {} s",
                tr.dt, m.timing.horizon, m.timing.sample_time
            ));
        }
        Ok(())
    }

    /// The trajectory.
    pub fn trajectory(&self) -> Trajectory {
        let s = &self.trajectory.samples;
        let e = |r: &[f64; 10], o: usize| Enu::new(r[o], r[o + 1], r[o + 2]);
        Trajectory {
            dt: self.trajectory.dt,
            p: s.iter().map(|r| e(r, 1)).collect(),
            v: s.iter().map(|r| e(r, 4)).collect(),
            a: s.iter().map(|r| e(r, 7)).collect(),
        }
    }
}

fn name_of(m: &Mission, t: Task) -> String {
    t.name(m).to_string()
}
