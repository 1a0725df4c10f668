//! The mission specification: the STL formula of a mission and its exact robustness.
//!
//! This is the only place a mission becomes a formula (`docs/semantics.md`
//! is the contract). [`score`] computes the exact mission robustness `rho`, the safety margin
//! `S` and the sequence and start times attaining it by dynamic programming ([`score`]); the
//! same recursion, fed sample by sample, is the online [`Monitor`]. [`formula`] writes the mission in
//! the STL text syntax; [`smooth`] evaluates the seed's smooth robustness on it.
//! [`Trajectory`] is the vehicle model, the energy figure and the CSV file.

mod evaluate;
pub mod fleet;
pub mod formula;
pub mod online;
mod regions;
pub mod score;
pub mod tasks;
pub mod trajectory;

pub use evaluate::{evaluate, spec_text, EvalSettings, Evaluation};
pub use fleet::{evaluate_fleet, fleet_score, FleetEvaluation, FleetScore};
pub use online::{Monitor, Status, TaskState};
pub use score::{
    method_for, orders_flown, rho_line, score, score_earliest, score_over, score_with, Method,
    Scheduled, Score, ScoreError,
};
pub use tasks::{handover_order, Graph, Task};
pub use trajectory::{CsvError, Trajectory, CSV_HEADER};

use crate::coord::Enu;
use crate::mission::Mission;
use crate::stl::{Compiled, Signal, Smooth, SmoothValue, Workspace};

/// The positions as an STL signal: channels `x`, `y`, `z` and the vector `p = [x, y, z]`.
pub fn signal(dt: f64, positions: &[Enu]) -> Signal {
    let col = |f: fn(&Enu) -> f64| positions.iter().map(f).collect::<Vec<f64>>();
    Signal::new(
        dt,
        vec![
            ("x".into(), col(|p| p.x)),
            ("y".into(), col(|p| p.y)),
            ("z".into(), col(|p| p.z)),
        ],
    )
    .and_then(|s| s.with_vector("p", &["x", "y", "z"]))
    .expect("three finite channels of one length")
}

/// The seed's smooth robustness of `safety and sequence(seq)` with its gradient with respect
/// to every position sample (`gradient[axis][k]`).
pub fn smooth(m: &Mission, seq: &[Task], positions: &[Enu], sm: Smooth) -> SmoothValue {
    SmoothMission::new(m, seq).eval(positions, sm)
}

/// The smooth robustness of one sequence's formula, compiled once and evaluated many times
/// (what an optimizer calls).
#[derive(Clone, Debug)]
pub struct SmoothMission {
    compiled: Compiled,
    dt: f64,
    ws: Workspace,
}

impl SmoothMission {
    /// Compiles `safety and sequence(seq)` for mission `m`.
    pub fn new(m: &Mission, seq: &[Task]) -> Self {
        let f = formula::mission_for(m, seq);
        let dt = m.timing.sample_time;
        let schema = signal(dt, &[Enu::default()]);
        let compiled =
            Compiled::new(&f, &schema).expect("mission formulas compile against p = [x, y, z]");
        SmoothMission {
            compiled,
            dt,
            ws: Workspace::default(),
        }
    }

    /// The smooth value at sample 0 and its gradient (`gradient[axis][k]`).
    pub fn eval(&mut self, positions: &[Enu], sm: Smooth) -> SmoothValue {
        self.compiled
            .smooth_in(&signal(self.dt, positions), sm, &mut self.ws)
    }
}
