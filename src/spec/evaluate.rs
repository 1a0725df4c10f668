//! Scoring a trajectory file against a mission: what `handover eval` reports.

use super::formula;
use super::score::{score, Score, ScoreError};
use super::tasks::{Graph, Task};
use super::trajectory::Trajectory;
use crate::mission::Mission;
use crate::stl::Smooth;
use serde_json::json;
use std::fmt;

/// How to evaluate.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalSettings {
    /// The trajectory is a measured flight: score it, do not check the vehicle model.
    pub trace: bool,
    /// LSE temperature for the reported smooth value. Default 200.
    pub lse_k: f64,
}

impl Default for EvalSettings {
    fn default() -> Self {
        EvalSettings {
            trace: false,
            lse_k: 200.0,
        }
    }
}

/// Everything `eval` reports.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    /// The mission's name.
    pub mission: String,
    /// Sample time.
    pub dt: f64,
    /// The exact score.
    pub score: Score,
    /// Energy `E`.
    pub energy: f64,
    /// AGM robustness of `safety and` the attaining sequence.
    pub agm: f64,
    /// LSE robustness of the same formula; `None` when its cost, which grows as the square
    /// of the samples (its windows reach to `T_N`), is over [`LSE_WORK`].
    pub lse: Option<f64>,
    /// The LSE temperature used.
    pub lse_k: f64,
    /// Vehicle-model violations (not checked for a measured trace).
    pub violations: Vec<String>,
    /// Whether the vehicle model was checked.
    pub checked_model: bool,
    names: Vec<(String, String, f64)>,
}

impl Evaluation {
    /// Satisfied: `rho > 0` and, unless a trace, feasible.
    pub fn satisfied(&self) -> bool {
        self.score.rho > 0.0 && self.violations.is_empty()
    }

    /// One JSON object: `rho`, `safety`, `energy`, `agm`, `lse`, `feasible`, `violations`,
    /// `sequence` (`kind`, `name`, `start` seconds), and more.
    pub fn to_json(&self) -> serde_json::Value {
        let seq: Vec<_> = self
            .names
            .iter()
            .zip(&self.score.schedule)
            .map(|((kind, name, start), s)| json!({"kind": kind, "name": name, "start": start, "robustness": finite(s.value)}))
            .collect();
        json!({
            "mission": self.mission,
            "rho": finite(self.score.rho),
            "rho_exact": self.score.method.is_exact(),
            "satisfied": self.satisfied(),
            "safety": finite(self.score.safety),
            "safety_time": self.score.safety_at as f64 * self.dt,
            "energy": self.energy,
            "agm": finite(self.agm),
            "lse": self.lse.map(finite),
            "lse_k": self.lse_k,
            "feasible": self.violations.is_empty(),
            "model_checked": self.checked_model,
            "violations": self.violations,
            "sequence": seq,
        })
    }
}

/// JSON has no infinities: write them as strings.
fn finite(x: f64) -> serde_json::Value {
    if x.is_finite() {
        json!(x)
    } else {
        json!(if x > 0.0 { "inf" } else { "-inf" })
    }
}

/// The most `samples² × tasks` the reported LSE value may cost (about half a second); longer
/// missions report AGM alone.
pub const LSE_WORK: f64 = 5.0e7;

/// Scores `traj` against `m`.
///
/// # Errors
/// A trajectory of the wrong length or sample time, or too many operators.
pub fn evaluate(
    m: &Mission,
    traj: &Trajectory,
    s: &EvalSettings,
) -> Result<Evaluation, ScoreError> {
    if traj.len() != m.timing.n + 1 {
        return Err(ScoreError::Length {
            got: traj.len(),
            want: m.timing.n + 1,
        });
    }
    // A measured flight (`trace`) skips the vehicle model, never the clock: the formula's
    // windows count samples of the mission's period.
    if (traj.dt - m.timing.sample_time).abs() > 1e-6 * m.timing.sample_time {
        return Err(ScoreError::SampleTime {
            got: traj.dt,
            want: m.timing.sample_time,
        });
    }
    let sc = score(m, &traj.p)?;
    let seq: Vec<Task> = sc.schedule.iter().map(|t| t.task).collect();
    let agm = super::smooth(m, &seq, &traj.p, Smooth::Agm).value;
    let work = (traj.len() as f64).powi(2) * seq.len() as f64;
    let lse = (work <= LSE_WORK)
        .then(|| super::smooth(m, &seq, &traj.p, Smooth::Lse { k: s.lse_k }).value);
    let violations = if s.trace {
        Vec::new()
    } else {
        traj.violations(m)
    };
    let names = sc
        .schedule
        .iter()
        .map(|t| {
            (
                t.task.kind().to_string(),
                t.task.name(m).to_string(),
                t.start as f64 * m.timing.sample_time,
            )
        })
        .collect();
    Ok(Evaluation {
        mission: m.name.clone(),
        dt: m.timing.sample_time,
        score: sc,
        energy: traj.energy(),
        agm,
        lse,
        lse_k: s.lse_k,
        violations,
        checked_model: !s.trace,
        names,
    })
}

impl fmt::Display for Evaluation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let sc = &self.score;
        writeln!(f, "mission \"{}\"", self.mission)?;
        let verdict = if self.satisfied() {
            "satisfied"
        } else if sc.rho > 0.0 {
            "robust, but the trajectory breaks the vehicle model"
        } else {
            "NOT satisfied"
        };
        writeln!(
            f,
            "  safety S   {:.4} m (closest at t = {:.2} s)",
            sc.safety,
            sc.safety_at as f64 * self.dt
        )?;
        writeln!(f, "  tasks      {:.4} m (best sequence, below)", sc.tasks)?;
        for ((kind, name, start), s) in self.names.iter().zip(&sc.schedule) {
            writeln!(
                f,
                "    {kind:<9} {name:<16} at {start:>7.2} s   robustness {:.4}",
                s.value
            )?;
        }
        writeln!(f, "  energy E   {:.4}", self.energy)?;
        match self.lse {
            Some(lse) => writeln!(
                f,
                "  smooth     AGM {:.4}, LSE (k = {}) {lse:.4}",
                self.agm, self.lse_k
            )?,
            None => writeln!(
                f,
                "  smooth     AGM {:.4}, LSE not computed (its cost grows as the samples squared)",
                self.agm
            )?,
        }
        if !self.checked_model {
            writeln!(f, "  vehicle    not checked (a measured trace)")?;
        } else if self.violations.is_empty() {
            writeln!(
                f,
                "  vehicle    feasible (dynamics, limits, start and end at rest)"
            )?;
        } else {
            writeln!(f, "  vehicle    {} violation(s):", self.violations.len())?;
            for v in &self.violations {
                writeln!(f, "    - the trajectory {v}")?;
            }
        }
        writeln!(f, "  verdict    {verdict}")?;
        write!(f, "{}", sc.rho_line(6))
    }
}

/// The mission formula as text: written out for every sequence when there are at most
/// `max_ops` operators, otherwise the formula of `one` sequence (the tour's) with a note.
pub fn spec_text(m: &Mission, max_ops: usize, width: usize, one: &[Task]) -> String {
    let count = Graph::sequences_of(m);
    if m.operators.len() <= max_ops {
        let f = formula::mission(m, usize::MAX).expect("no limit");
        format!(
            "# mission \"{}\": {} valid sequence(s); rho = min(safety, max over sequences)\n{}\n",
            m.name,
            count,
            crate::stl::pretty(&f, width)
        )
    } else {
        let seq = one;
        let names: Vec<String> = seq
            .iter()
            .map(|t| format!("{} {}", t.kind(), t.name(m)))
            .collect();
        let scored = if super::score::method_for(m).is_exact() {
            "The exact score maximizes over all of them by dynamic programming."
        } else {
            "The score maximizes over a few handover orders with every refill: a sequence bound on rho (too many for the exact dynamic program)."
        };
        format!(
            "# mission \"{}\": {} operators give {} valid sequences, too many to write out.\n# Shown: the formula of the tour's sequence ({}).\n# {scored}\n{}\n",
            m.name,
            m.operators.len(),
            count,
            names.join(", "),
            crate::stl::pretty(&formula::mission_for(m, seq), width)
        )
    }
}
