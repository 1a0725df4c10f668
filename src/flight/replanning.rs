//! What replanning in flight keeps between samples: the replan running in the background,
//! a trigger that came meanwhile, the time of the last one, the slowest replan so far, what
//! the current plan promised, the plan version, the site updates still to apply, and the
//! record of every replan for the summary.
//!
//! Owns that state and nothing else: the plan being flown is the [`Course`]'s, the vehicle
//! is the [`Session`]'s. How a replan is started and taken is in `replan.rs`, site updates in
//! `updates.rs`; each takes the parts it changes as arguments.
//!
//! [`Course`]: super::course::Course
//! [`Session`]: super::session::Session

use super::console::Console;
use crate::mission::{Box3, Mission, Update};
use crate::monitor::Trigger;
use crate::traj::{self, Plan, ReplanFrom};
use std::collections::VecDeque;
use std::time::{Duration, Instant};
use tokio::sync::mpsc;

/// The planner of replans in flight (`traj::replan`; tests put in one that fails).
pub(crate) type Replanner =
    fn(&Mission, &ReplanFrom, Option<&Plan>, &traj::TrajSettings) -> Result<Plan, traj::PlanError>;

/// One replan, for the summary.
#[derive(Clone, Debug)]
pub struct ReplanRecord {
    /// Mission time of the trigger, s.
    pub t: f64,
    /// Why.
    pub trigger: String,
    /// When the trigger fired (wall).
    pub at: Instant,
    /// The plan version it produced, when taken.
    pub version: Option<u64>,
    /// What came of it.
    pub outcome: String,
}

/// A replan running in the background.
pub(super) struct Pending {
    pub(super) handle: tokio::task::JoinHandle<Result<Plan, traj::PlanError>>,
    pub(super) trigger: Trigger,
    pub(super) at: Instant,
    pub(super) t: f64,
    pub(super) k0: usize,
    pub(super) served: Vec<bool>,
    pub(super) mission: Mission,
    /// A dwell the replan counts on finishing under the current plan: its box.
    pub(super) continued: Option<Box3>,
}

/// The replanning state of one flight.
pub(super) struct Replanning {
    /// The planner.
    pub(super) replanner: Replanner,
    /// The replan in progress.
    pub(super) pending: Option<Pending>,
    /// A trigger that came while a replan ran.
    pub(super) retrigger: Option<Trigger>,
    /// Mission time of the last replan's trigger.
    pub(super) last_replan: f64,
    /// The plan version being flown (0 for the first plan).
    pub(super) version: u64,
    /// Replans so far.
    pub(super) replans: Vec<ReplanRecord>,
    /// Triggers seen with replanning off.
    pub(super) triggers: Vec<String>,
    /// Timed site updates not yet applied, by mission time.
    pub(super) updates: VecDeque<(f64, Update)>,
    /// Site updates from the updates port.
    pub(super) updates_rx: Option<mpsc::Receiver<String>>,
    /// The slowest replan so far (wall time).
    pub(super) replan_wall: Duration,
    /// The prediction a replan could not improve on (no new trigger until it drops).
    pub(super) kept_at: f64,
    /// The first prediction after the current plan took over: what it promised.
    pub(super) promised: Option<f64>,
    /// Whether the flight already said it flies a best effort (the rest cannot be met).
    best_effort: bool,
}

impl Replanning {
    /// Nothing replanned yet, with planner `replanner`.
    pub(super) fn new(replanner: Replanner) -> Self {
        Replanning {
            replanner,
            pending: None,
            retrigger: None,
            last_replan: f64::NEG_INFINITY,
            version: 0,
            replans: Vec::new(),
            triggers: Vec::new(),
            updates: VecDeque::new(),
            updates_rx: None,
            replan_wall: Duration::from_millis(60),
            kept_at: f64::INFINITY,
            promised: None,
            best_effort: false,
        }
    }

    /// The timed site updates to apply, sorted by their mission time.
    pub(super) fn schedule_updates(&mut self, updates: &[(f64, Update)]) {
        let mut updates = updates.to_vec();
        updates.sort_by(|a, b| a.0.total_cmp(&b.0));
        self.updates = updates.into();
    }

    /// The rest can no longer be satisfied, but the vehicle keeps clear: it flies on with the
    /// best effort (`--if-unsatisfiable continue`), and says so once.
    pub(super) fn keep_serving(&mut self, console: &mut Console, why: &str) {
        if !self.best_effort {
            self.best_effort = true;
            console.warn(&format!(
                "the mission can no longer be satisfied ({why}); serving every worker as well as time allows (--if-unsatisfiable continue)"
            ));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timed_updates_are_applied_in_mission_time_order() {
        let mut r = Replanning::new(traj::replan);
        let u = |name: &str| Update::Operator {
            name: name.into(),
            position: crate::coord::Enu::new(0.0, 0.0, 0.0),
            heading: None,
        };
        r.schedule_updates(&[(5.0, u("b")), (1.0, u("a"))]);
        let at: Vec<f64> = r.updates.iter().map(|(t, _)| *t).collect();
        assert_eq!(at, vec![1.0, 5.0]);
        assert_eq!(r.version, 0);
        assert!(r.pending.is_none() && r.last_replan == f64::NEG_INFINITY);
    }
}
