//! How the trajectory is planned: which robustness the optimizer climbs, the objective and
//! its weights, the iteration and time budgets ([`TrajSettings`], each field with its unit and
//! default), and their check.

use super::optimize::PlanError;
use crate::tour::Cost;

/// Which robustness the optimizer climbs. The reported score is always the exact one.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Robustness {
    /// The exact max-min, branches fixed per iteration (default; see `docs/planner.md`).
    #[default]
    Exact,
    /// The seed's arithmetic-geometric mean robustness, linearized.
    Agm,
    /// Log-sum-exp with temperature `k`, linearized.
    Lse {
        /// Temperature.
        k: f64,
    },
}

/// The optimizer's settings.
#[derive(Clone, Debug, PartialEq)]
pub struct TrajSettings {
    /// `W` in `rho - W E`. Default 0 (most robust; energy only breaks ties).
    pub energy_weight: f64,
    /// Least energy subject to `rho >= R`, instead of `rho - W E`. Default none.
    pub min_rho: Option<f64>,
    /// Which robustness to climb. Default exact.
    pub robustness: Robustness,
    /// The most QP solves. Default 6 (exact), 30 (smooth).
    pub max_iterations: usize,
    /// The tour's cost model. Default time.
    pub cost: Cost,
    /// Initial trust-region half-width for the smooth methods, metres. Default 0.3.
    pub trust_radius: f64,
    /// The most branch updates of a replan, which starts from the previous plan's branches
    /// and must be quick. Default 1.
    pub replan_iterations: usize,
    /// The clearance a best-effort plan keeps, metres: when the tasks cannot all be met, safety
    /// stays at least `min(safety_margin, the best safety achievable)` while the tasks come as
    /// close as they can. Default 0.1.
    pub safety_margin: f64,
    /// The most QP solves of the schedule search (`docs/planner.md`, "Timing"); 0 keeps the
    /// guess's schedule. Default 120 for a plan (and 16 more on the mission's own grid); a replan uses `replan_retime`.
    pub retime_budget: usize,
    /// The schedule search's budget of QP solves in a replan, which re-times the rest (a
    /// broken dwell flown again needs the time of the tasks after it). 0 keeps the schedule
    /// it inherits from the previous plan and the guess. Default 0; the flight sets
    /// [`REPLAN_RETIME`] with `--replan-search`.
    pub replan_retime: usize,
    /// The most wall time a replan's schedule search takes, seconds, counted from the
    /// replan's start: the vehicle flies on meanwhile, so the search stops then with the best
    /// schedule it has. `None`: only the solves bound it. Default `None`; the flight sets it
    /// (`--replan-search`).
    pub time_limit: Option<f64>,
    /// The threads the schedule search solves its candidate moves on; 0 means one per core.
    /// The plan does not depend on it. Default 0.
    pub threads: usize,
}

/// The schedule search's budget of a replan that re-times the rest: 60 QP solves (on the
/// mock-up about 0.2 s on two cores, or the best found by the time limit).
pub const REPLAN_RETIME: usize = 60;

impl Default for TrajSettings {
    fn default() -> Self {
        TrajSettings {
            energy_weight: 0.0,
            min_rho: None,
            robustness: Robustness::Exact,
            max_iterations: 6,
            cost: Cost::Time,
            trust_radius: 0.3,
            replan_iterations: 1,
            safety_margin: 0.1,
            retime_budget: 120,
            replan_retime: 0,
            time_limit: None,
            threads: 0,
        }
    }
}

impl TrajSettings {
    /// Checks the settings, naming the field at fault.
    ///
    /// # Errors
    /// A negative or non-finite weight, a non-finite `min_rho`, a bad temperature.
    pub fn validate(&self) -> Result<(), PlanError> {
        let bad = |field: &'static str, why: String| Err(PlanError::Settings { field, why });
        if !(self.energy_weight.is_finite() && self.energy_weight >= 0.0) {
            return bad(
                "energy_weight",
                format!("must be a finite number >= 0, not {}", self.energy_weight),
            );
        }
        if let Some(r) = self.min_rho {
            if !r.is_finite() {
                return bad(
                    "min_rho",
                    format!("must be a finite number of metres, not {r}"),
                );
            }
            if self.robustness != Robustness::Exact {
                return bad(
                    "min_rho",
                    "least energy subject to rho >= R needs the exact robustness".to_string(),
                );
            }
        }
        if let Robustness::Lse { k } = self.robustness {
            if !(k.is_finite() && k > 0.0) {
                return bad(
                    "robustness",
                    format!("the LSE temperature must be positive, not {k}"),
                );
            }
        }
        if let Some(l) = self.time_limit {
            if !(l.is_finite() && l >= 0.0) {
                return bad(
                    "time_limit",
                    format!("must be a finite number of seconds >= 0, not {l}"),
                );
            }
        }
        if self.max_iterations == 0 {
            return bad("max_iterations", "must be at least 1".to_string());
        }
        if !(self.safety_margin.is_finite() && (0.0..=10.0).contains(&self.safety_margin)) {
            return bad(
                "safety_margin",
                format!("must be between 0 and 10 m, not {}", self.safety_margin),
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refused(s: TrajSettings) -> String {
        s.validate().unwrap_err().to_string()
    }

    #[test]
    fn the_defaults_check_and_a_bad_setting_is_named_by_its_field() {
        assert!(TrajSettings::default().validate().is_ok());
        let d = TrajSettings::default;
        assert_eq!(
            refused(TrajSettings {
                energy_weight: -1.0,
                ..d()
            }),
            "energy_weight: must be a finite number >= 0, not -1"
        );
        assert_eq!(
            refused(TrajSettings {
                min_rho: Some(0.1),
                robustness: Robustness::Agm,
                ..d()
            }),
            "min_rho: least energy subject to rho >= R needs the exact robustness"
        );
        assert_eq!(
            refused(TrajSettings {
                robustness: Robustness::Lse { k: 0.0 },
                ..d()
            }),
            "robustness: the LSE temperature must be positive, not 0"
        );
        assert_eq!(
            refused(TrajSettings {
                max_iterations: 0,
                ..d()
            }),
            "max_iterations: must be at least 1"
        );
    }
}
