//! Trajectories for a mission: the initial guess from the tour's legs ([`guess`]).
//!
//! Everything here satisfies the vehicle model of the semantics page exactly (see
//! [`crate::spec::Trajectory`]); the exact mission robustness is the score.

pub mod guess;
pub mod optimize;
pub mod problem;

pub use guess::{initial, GuessError, GuessSettings, Slack};
pub use optimize::{
    plan, replan, Plan, PlanError, ReplanFrom, Robustness, StageTimes, TrajSettings,
};

use crate::spec::Task;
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
