//! What a picture of a plan or of a flight shows besides what was recorded: the plan's exact
//! score, the schedule the time plots shade, and the plan its energy profile is compared with
//! (the same mission planned with the other energy weight, or a plan file given). Computed
//! here so that [`crate::plot`] only draws.
//!
//! The comparison weight is [`other_weight`]: none when the plan has the energy term, else
//! 0.01 (the planner guide's example: as robust, 15% less energy on the mock-up).

use super::{Halt, LogSummary};
use crate::mission::Mission;
use crate::spec::{self, Method, Score, ScoreError, Trajectory};
use crate::traj::{self, PlanError, PlanFile, PlanFileError, TrajSettings};
use std::path::{Path, PathBuf};

/// Why a plan or a log cannot be reviewed for its picture.
#[derive(Debug, thiserror::Error)]
pub enum ReviewError {
    /// A plan file (the comparison, or one the log attaches) does not read or is for another
    /// mission.
    #[error(transparent)]
    PlanFile(#[from] PlanFileError),
    /// A plan attachment the log names is not in it.
    #[error("the plan attachment {name} is missing")]
    PlanMissing {
        /// The attachment's name.
        name: String,
    },
    /// A plan attachment is not text.
    #[error(transparent)]
    PlanText(#[from] std::str::Utf8Error),
    /// A plan does not score.
    #[error(transparent)]
    Score(#[from] ScoreError),
    /// The comparison plan could not be planned.
    #[error("planning with W = {weight}: {source}")]
    Planning {
        /// Its energy weight.
        weight: f64,
        /// Why.
        #[source]
        source: PlanError,
    },
    /// The log has neither a plan nor a flown trajectory.
    #[error("the log holds no plan and no flight to draw")]
    NothingToDraw,
}

/// The weight the comparison plan uses: none when `w` has the energy term, else 0.01.
pub fn other_weight(w: f64) -> f64 {
    if w > 0.0 {
        0.0
    } else {
        0.01
    }
}

/// The plan an energy profile is compared with.
#[derive(Clone, Debug)]
pub struct Comparison {
    /// Its trajectory.
    pub trajectory: Trajectory,
    /// Its energy weight `W`.
    pub energy_weight: f64,
}

impl Comparison {
    /// The comparison for a plan of weight `w` for mission `m` (read from `mission_bytes`):
    /// the plan file `compare` when given, else `m` planned now with [`other_weight`].
    ///
    /// # Errors
    /// The comparison plan is for another mission or does not read, or planning fails.
    pub fn of(
        m: &Mission,
        mission_bytes: &[u8],
        w: f64,
        compare: Option<&Path>,
    ) -> Result<Self, ReviewError> {
        match compare {
            Some(p) => {
                let f = PlanFile::read(p)?;
                f.check_mission(m, mission_bytes, p)?;
                Ok(Comparison {
                    trajectory: f.trajectory(),
                    energy_weight: f.settings.energy_weight,
                })
            }
            None => {
                let weight = other_weight(w);
                let s = TrajSettings {
                    energy_weight: weight,
                    ..TrajSettings::default()
                };
                let plan =
                    traj::plan(m, &s).map_err(|source| ReviewError::Planning { weight, source })?;
                Ok(Comparison {
                    trajectory: plan.trajectory,
                    energy_weight: weight,
                })
            }
        }
    }
}

/// A plan file as its picture shows it.
#[derive(Clone, Debug)]
pub struct PlanReview {
    /// Its trajectory.
    pub trajectory: Trajectory,
    /// Its energy `E`, as the file gives it.
    pub energy: f64,
    /// Its energy weight `W`.
    pub energy_weight: f64,
    /// Its exact score.
    pub score: Score,
    /// The plan its energy is compared with.
    pub comparison: Comparison,
}

impl PlanReview {
    /// Reviews plan file `f` for mission `m` (read from `mission_bytes`), compared with
    /// `compare` (see [`Comparison::of`]).
    ///
    /// # Errors
    /// The plan does not score, or the comparison cannot be had.
    pub fn of(
        m: &Mission,
        mission_bytes: &[u8],
        f: &PlanFile,
        compare: Option<&Path>,
    ) -> Result<Self, ReviewError> {
        let trajectory = f.trajectory();
        let score = spec::score(m, &trajectory.p)?;
        let w = f.settings.energy_weight;
        let comparison = Comparison::of(m, mission_bytes, w, compare)?;
        Ok(PlanReview {
            trajectory,
            energy: f.energy,
            energy_weight: w,
            score,
            comparison,
        })
    }
}

/// A plan a flight took, read from the log's attachment.
#[derive(Clone, Debug)]
pub struct LoggedPlan {
    /// Its version: 1 for the first plan.
    pub version: u64,
    /// Mission time it was taken at, as the log's plan message gives it, s.
    pub taken: f64,
    /// Its trajectory, from mission time `trajectory_t0`.
    pub trajectory: Trajectory,
    /// Mission time of the trajectory's first sample, s.
    pub trajectory_t0: f64,
    /// Its energy weight `W`.
    pub energy_weight: f64,
}

/// A flight log as its picture shows it, besides what the summary has.
#[derive(Clone, Debug)]
pub struct LogReview {
    /// The plans it took, the first one first.
    pub plans: Vec<LoggedPlan>,
    /// The schedule the time plots shade: the flown score when the flight covers the
    /// mission, else the first plan's; with neither (a flight cut short whose plans are in a
    /// damaged part of the log) no task windows (`rho` NaN, no schedule).
    pub score: Score,
    /// The plan the first plan's energy is compared with (none without a first plan).
    pub comparison: Option<Comparison>,
    /// Where and when the flight was aborted or held.
    pub halts: Vec<Halt>,
}

impl LogReview {
    /// Reviews the log of summary `s`, its first plan compared with `compare` (see
    /// [`Comparison::of`]).
    ///
    /// # Errors
    /// A plan attachment does not read, the log holds neither a plan nor a flight, or the
    /// comparison cannot be had.
    pub fn of(s: &LogSummary, compare: Option<&Path>) -> Result<Self, ReviewError> {
        let m = &s.mission;
        let l = &s.log;
        let mut plans = Vec::new();
        for p in &l.plans {
            let bytes = l
                .attachment(&p.attachment)
                .ok_or_else(|| ReviewError::PlanMissing {
                    name: p.attachment.clone(),
                })?;
            let text = std::str::from_utf8(bytes)?;
            let label = PathBuf::from(format!("{}:{}", l.path.display(), p.attachment));
            let f = PlanFile::parse(text, &label)?;
            plans.push(LoggedPlan {
                version: p.version,
                taken: p.t0,
                trajectory: f.trajectory(),
                trajectory_t0: f.trajectory.t0,
                energy_weight: f.settings.energy_weight,
            });
        }
        let score = match (s.flown.as_ref().and_then(|f| f.score()), plans.first()) {
            (Some(sc), _) => sc.clone(),
            (None, Some(p)) => spec::score(m, &p.trajectory.p)?,
            (None, None) if s.flown.is_some() => Score {
                rho: f64::NAN,
                safety: f64::NAN,
                safety_at: 0,
                tasks: f64::NAN,
                schedule: Vec::new(),
                method: Method::Exact,
            },
            (None, None) => return Err(ReviewError::NothingToDraw),
        };
        let comparison = match plans.first() {
            Some(first) => {
                let bytes = l
                    .meta("handover", "mission_file")
                    .and_then(|n| l.attachment(n))
                    .unwrap_or_default();
                Some(Comparison::of(m, bytes, first.energy_weight, compare)?)
            }
            None => None,
        };
        Ok(LogReview {
            plans,
            score,
            comparison,
            halts: super::halts(l),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_comparison_weight_is_the_other_side_of_the_energy_term() {
        assert_eq!(other_weight(0.0), 0.01);
        assert_eq!(other_weight(0.01), 0.0);
        assert_eq!(other_weight(2.0), 0.0);
    }

    #[test]
    fn a_log_with_no_plan_and_no_flight_has_nothing_to_draw() {
        let text = std::fs::read_to_string("missions/mockup.toml").unwrap();
        let s = LogSummary {
            log: crate::flightlog::LogContents::default(),
            mission: crate::mission::parse(&text, "mockup.toml").unwrap(),
            flown: None,
            flown_samples: 0,
            unscored: None,
            max_error: None,
            jitter: None,
            min_predicted: None,
        };
        let e = LogReview::of(&s, None).unwrap_err();
        assert!(matches!(e, ReviewError::NothingToDraw));
        assert_eq!(e.to_string(), "the log holds no plan and no flight to draw");
    }
}
