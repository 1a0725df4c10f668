//! What `handover plan` prints: the tour, the plan's exact score, its schedule, and where the
//! time went.

use super::optimize::{Plan, Robustness, TrajSettings};
use super::planfile::SettingsRecord;
use crate::mission::Mission;
use crate::spec::{self, EvalSettings, Evaluation, ScoreError};
use serde_json::json;
use std::fmt;

/// A plan with its evaluation.
pub struct PlanReport<'a> {
    plan: &'a Plan,
    eval: Evaluation,
    settings: TrajSettings,
}

impl<'a> PlanReport<'a> {
    /// Evaluates `plan` of `m` (exact score, smooth values, vehicle model).
    ///
    /// # Errors
    /// A plan whose trajectory does not fit the mission.
    pub fn new(m: &Mission, plan: &'a Plan, settings: &TrajSettings) -> Result<Self, ScoreError> {
        let eval = spec::evaluate(m, &plan.trajectory, &EvalSettings::default())?;
        Ok(PlanReport {
            plan,
            eval,
            settings: settings.clone(),
        })
    }

    /// Satisfied: exact `rho > 0` and the vehicle model holds.
    pub fn satisfied(&self) -> bool {
        self.eval.satisfied()
    }

    /// The settings as the plan file records them.
    pub fn settings_record(&self) -> SettingsRecord {
        SettingsRecord::of(&self.settings)
    }

    /// One JSON object: the keys of `eval --json` plus `iterations`, `source`, `guess`,
    /// `times` (seconds: `tour`, `guess`, `optimize`, `total`) and `tour`.
    pub fn to_json(&self) -> serde_json::Value {
        let mut j = self.eval.to_json();
        let t = &self.plan.times;
        let obj = j.as_object_mut().expect("evaluations are JSON objects");
        obj.insert("iterations".into(), json!(self.plan.iterations));
        obj.insert("source".into(), json!(self.plan.source));
        obj.insert(
            "guess".into(),
            json!({"rho": self.plan.guess.0, "energy": self.plan.guess.1}),
        );
        obj.insert(
            "times".into(),
            json!({"tour": t.tour.as_secs_f64(), "guess": t.guess.as_secs_f64(), "optimize": t.optimize.as_secs_f64(), "total": t.total().as_secs_f64()}),
        );
        obj.insert("tour".into(), self.plan.tour.to_json());
        obj.insert(
            "settings".into(),
            serde_json::to_value(self.settings_record()).expect("settings serialize"),
        );
        obj.insert("weakest".into(), json!(self.plan.weakest));
        obj.insert("note".into(), json!(self.plan.note));
        j
    }
}

impl fmt::Display for PlanReport<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = self.plan;
        writeln!(f, "{}", p.tour)?;
        writeln!(f)?;
        let t = &p.times;
        let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3;
        writeln!(
            f,
            "plan: {} after {} QP solve(s); tour {:.1} ms, guess {:.1} ms, optimizer {:.1} ms, total {:.1} ms",
            p.source,
            p.iterations,
            ms(t.tour),
            ms(t.guess),
            ms(t.optimize),
            ms(t.total())
        )?;
        writeln!(
            f,
            "  initial guess: rho {:.4}, E {:.3}",
            p.guess.0, p.guess.1
        )?;
        if let Some(n) = &p.note {
            writeln!(f, "  note: {n}")?;
        }
        if let Some(w) = &p.weakest {
            writeln!(f, "  NOT satisfied: {w}")?;
        }
        write!(f, "{}", self.eval)
    }
}

impl SettingsRecord {
    /// The record of settings `s`.
    pub fn of(s: &TrajSettings) -> Self {
        SettingsRecord {
            energy_weight: s.energy_weight,
            min_rho: s.min_rho,
            robustness: match s.robustness {
                Robustness::Exact => "exact".into(),
                Robustness::Agm => "agm".into(),
                Robustness::Lse { .. } => "lse".into(),
            },
            cost: s.cost.name().into(),
        }
    }
}
