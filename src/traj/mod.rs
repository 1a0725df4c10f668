//! Trajectories for a mission: the initial guess from the tour's legs ([`guess`]).
//!
//! Everything here satisfies the vehicle model of docs/semantics.md exactly (see
//! [`crate::spec::Trajectory`]); the exact mission robustness is the score.

mod branches;
pub mod fleet;
pub mod guess;
pub mod optimize;
pub mod planfile;
pub mod problem;
mod report;
mod scp;
mod settings;
mod timing;

pub use fleet::{plan_fleet, FleetPlan};
pub use guess::{initial, GuessError, GuessSettings, Slack};
pub use optimize::{
    plan, plan_from_trajectory, plan_guess, plan_tour, replan, Plan, PlanError, ReplanFrom,
    Robustness, StageTimes, TrajSettings,
};
pub use planfile::{mission_hash, PlanFile, PlanFileError, SettingsRecord, TaskRecord};
pub use report::PlanReport;
pub use settings::REPLAN_RETIME;

pub use crate::spec::{Scheduled, Score, Task, Trajectory};
use crate::tour::Stop;

/// A tour's stops as the specification's tasks.
pub fn tasks_of(stops: &[Stop]) -> Vec<Task> {
    stops
        .iter()
        .map(|s| match *s {
            Stop::Handover(q) => Task::Handover(q),
            Stop::Refill(r) => Task::Refill(r),
            Stop::End(r) => Task::End(r),
        })
        .collect()
}

impl TrajSettings {
    /// These settings climbing `robustness`, with the iteration budget it needs: the exact
    /// robustness's sequential QPs take at most 6 solves (the default), the smooth AGM and
    /// LSE climbs up to 30.
    pub fn with_robustness(self, robustness: Robustness) -> Self {
        let max_iterations = match robustness {
            Robustness::Exact => 6,
            Robustness::Agm | Robustness::Lse { .. } => 30,
        };
        TrajSettings {
            robustness,
            max_iterations,
            ..self
        }
    }
}
