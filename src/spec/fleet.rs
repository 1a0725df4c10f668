//! The robustness of a fleet's trajectories (docs/semantics.md, "Fleets"):
//!
//! ```text
//! Sep = min_{k, i<j} |p_i(k) - p_j(k)|_2 - D
//! rho = min( Sep, min_v S_v, max_{A} min_v R_v(A_v) )
//! ```
//!
//! over the assignments `A` of every operator to one vehicle, with `R_v(U)` the best valid
//! sequence of vehicle `v` serving exactly the operators `U` ([`served_values`]: one DP per
//! vehicle gives every `U`), and `S_v` each vehicle's safety on its own mission (every
//! operator's body and behind region are keep-out for every vehicle).
//!
//! The max over assignments is a DP over sets, vehicle after vehicle:
//!
//! ```text
//! F_1(W) = R_1(W),    F_v(W) = max_{U ⊆ W} min( R_v(U), F_{v-1}(W \ U) ),    value F_V(all)
//! ```
//!
//! `V 3^n` steps. Where a vehicle's DP or these steps are beyond their limits, the score is
//! that of one assignment, the one the trajectories fly (each operator to the vehicle that
//! serves it best): a lower bound, said as such.

use super::evaluate::{evaluate, EvalSettings, Evaluation};
use super::score::{score, served_values, Score, ScoreError};
use super::trajectory::Trajectory;
use crate::coord::Enu;
use crate::mission::Fleet;
use serde_json::json;
use std::fmt;

/// The most `V 3^n` steps of the exact max over assignments.
pub const ASSIGNMENT_WORK: f64 = 2.0e8;

/// The fleet's score of its vehicles' trajectories.
#[derive(Clone, Debug, PartialEq)]
pub struct FleetScore {
    /// `rho`: exact when [`FleetScore::exact`], else a lower bound on it.
    pub rho: f64,
    /// Whether `rho` is the fleet's own (the max over every assignment), not one
    /// assignment's.
    pub exact: bool,
    /// `Sep`, the sample and the pair `(i, j)` where it is attained; `None` for one vehicle.
    pub separation: Option<(f64, usize, (usize, usize))>,
    /// `max_A min_v R_v(A_v)` (the tasks' part), or the one assignment's value.
    pub tasks: f64,
    /// The operators each vehicle serves in the assignment attaining `tasks`.
    pub assignment: Vec<Vec<usize>>,
    /// Each vehicle's score on the mission of its operators (the others keep-out): its
    /// `safety` is `S_v`, its `tasks` `R_v(A_v)`, its schedule what it serves when.
    pub vehicles: Vec<Score>,
}

/// `Sep` of trajectories `ps` (one per vehicle, the same length) against separation `d`, with
/// the sample and pair attaining it; `None` for fewer than two.
pub fn separation(ps: &[&[Enu]], d: f64) -> Option<(f64, usize, (usize, usize))> {
    let mut worst: Option<(f64, usize, (usize, usize))> = None;
    for i in 0..ps.len() {
        for j in 0..i {
            for (k, (a, b)) in ps[j].iter().zip(ps[i]).enumerate() {
                let s = (*a - *b).norm() - d;
                if worst.is_none_or(|w| s < w.0) {
                    worst = Some((s, k, (j, i)));
                }
            }
        }
    }
    worst
}

/// The fleet's score of `ps`, vehicle `v` flying `ps[v]` (module docs).
///
/// # Errors
/// A trajectory of the wrong length, or a vehicle's mission too large even for its bound.
pub fn fleet_score(f: &Fleet, ps: &[&[Enu]]) -> Result<FleetScore, ScoreError> {
    let want = f.site().timing.n + 1;
    if let Some(p) = ps.iter().find(|p| p.len() != want) {
        return Err(ScoreError::Length { got: p.len(), want });
    }
    let ops = f.site().operators.len();
    let nv = f.vehicles.len();
    let sep = separation(ps, f.separation);
    let mut per_set = Vec::with_capacity(nv);
    for (v, p) in f.vehicles.iter().zip(ps) {
        per_set.push(served_values(&v.mission, p)?);
    }
    let affordable = nv as f64 * 3f64.powi(ops as i32) <= ASSIGNMENT_WORK;
    let exact: Option<Vec<Vec<f64>>> = per_set
        .into_iter()
        .collect::<Option<Vec<_>>>()
        .filter(|_| affordable);
    let (assignment, is_exact) = match &exact {
        Some(r) => (best_assignment(r, ops), true),
        None => (flown_assignment(f, ps), false),
    };
    let mut vehicles = Vec::with_capacity(nv);
    for ((v, p), mine) in f.vehicles.iter().zip(ps).zip(&assignment) {
        let u: Vec<bool> = (0..ops).map(|q| mine.contains(&q)).collect();
        vehicles.push(score(&v.mission.serving(&u), p)?);
    }
    let tasks = vehicles
        .iter()
        .map(|s| s.tasks)
        .fold(f64::INFINITY, f64::min);
    let safety = vehicles
        .iter()
        .map(|s| s.safety)
        .fold(f64::INFINITY, f64::min);
    let rho = sep.map_or(f64::INFINITY, |s| s.0).min(safety).min(tasks);
    let exact = is_exact && vehicles.iter().all(|s| s.method.is_exact());
    Ok(FleetScore {
        rho,
        exact,
        separation: sep,
        tasks,
        assignment,
        vehicles,
    })
}

/// The assignment attaining `max_A min_v R_v(A_v)` over every assignment of `ops` operators
/// (module docs), as each vehicle's operators; `r[v][U]` is `R_v(U)` by mask.
fn best_assignment(r: &[Vec<f64>], ops: usize) -> Vec<Vec<usize>> {
    let full = (1usize << ops) - 1;
    // f[W] = F_v(W), with the choice of vehicle v's set at each W kept per vehicle.
    let mut f: Vec<f64> = r[0].clone();
    let mut choice: Vec<Vec<usize>> = vec![(0..=full).collect()];
    for rv in &r[1..] {
        let mut next = vec![f64::NEG_INFINITY; full + 1];
        let mut pick = vec![0usize; full + 1];
        for w in 0..=full {
            // Every U ⊆ W, the empty set included.
            let mut u = w;
            loop {
                let v = rv[u].min(f[w & !u]);
                if v > next[w] {
                    next[w] = v;
                    pick[w] = u;
                }
                if u == 0 {
                    break;
                }
                u = (u - 1) & w;
            }
        }
        f = next;
        choice.push(pick);
    }
    // Walk back from the last vehicle.
    let mut sets = vec![0usize; r.len()];
    let mut w = full;
    for v in (0..r.len()).rev() {
        let u = if v == 0 { w } else { choice[v][w] };
        sets[v] = u;
        w &= !u;
    }
    sets.iter()
        .map(|&u| (0..ops).filter(|q| (u >> q) & 1 == 1).collect())
        .collect()
}

/// The assignment the trajectories fly: each operator to the vehicle whose trajectory serves
/// it best (the highest handover value alone, ties to the first vehicle).
fn flown_assignment(f: &Fleet, ps: &[&[Enu]]) -> Vec<Vec<usize>> {
    let ops = f.site().operators.len();
    let mut sets = vec![Vec::new(); f.vehicles.len()];
    for q in 0..ops {
        let alone: Vec<bool> = (0..ops).map(|i| i == q).collect();
        let best = f
            .vehicles
            .iter()
            .zip(ps)
            .map(|(v, p)| {
                score(&v.mission.serving(&alone), p).map_or(f64::NEG_INFINITY, |s| s.tasks)
            })
            .enumerate()
            .fold(
                (0, f64::NEG_INFINITY),
                |b, (v, x)| if x > b.1 { (v, x) } else { b },
            );
        sets[best.0].push(q);
    }
    sets
}

impl FleetScore {
    /// The line that gives this score of a fleet's flown paths, after its flight and in its
    /// log's summary: `fleet flown: rho = R (Sep S m, A and B at T s; tasks Q): satisfied`,
    /// with `names` the vehicles and `dt` the sample time.
    pub fn flown_line(&self, names: &[String], dt: f64) -> String {
        let sep = self.separation.map_or("Sep -".into(), |(s, k, (i, j))| {
            format!(
                "Sep {s:.4} m, {} and {} at {:.2} s",
                names[i],
                names[j],
                k as f64 * dt
            )
        });
        format!(
            "fleet flown: rho {} {:.4} ({sep}; tasks {:.4}): {}",
            if self.exact { "=" } else { ">=" },
            self.rho,
            self.tasks,
            if self.rho > 0.0 {
                "satisfied"
            } else {
                "NOT satisfied"
            }
        )
    }
}

/// Everything `eval` reports of a fleet: the fleet's score, and each vehicle's evaluation on
/// the mission of the operators it serves.
#[derive(Clone, Debug, PartialEq)]
pub struct FleetEvaluation {
    /// The fleet's score.
    pub score: FleetScore,
    /// Per vehicle, in `[[vehicles]]` order: its name, the names of its operators, its
    /// evaluation.
    pub vehicles: Vec<(String, Vec<String>, Evaluation)>,
    /// Sample time.
    pub dt: f64,
    /// `[fleet] separation`, m.
    pub separation: f64,
}

impl FleetEvaluation {
    /// Satisfied: `rho > 0` and every trajectory of its vehicle's model (unless traces).
    pub fn satisfied(&self) -> bool {
        self.score.rho > 0.0
            && self
                .vehicles
                .iter()
                .all(|(_, _, e)| e.violations.is_empty())
    }

    /// `E`, the sum over the vehicles.
    pub fn energy(&self) -> f64 {
        self.vehicles.iter().map(|(_, _, e)| e.energy).sum()
    }

    /// One JSON object: the fleet's `rho`, `rho_exact`, `satisfied`, `separation` (`sep`,
    /// `time`, `pair`), `energy`, and `vehicles`, each its name, `operators` and its own
    /// evaluation's object.
    pub fn to_json(&self) -> serde_json::Value {
        let sep = self.score.separation.map(|(s, k, (i, j))| {
            json!({"sep": s, "time": k as f64 * self.dt, "pair": [self.vehicles[i].0, self.vehicles[j].0]})
        });
        let vehicles: Vec<_> = self
            .vehicles
            .iter()
            .map(
                |(name, ops, e)| json!({"name": name, "operators": ops, "evaluation": e.to_json()}),
            )
            .collect();
        json!({
            "fleet": true,
            "rho": self.score.rho,
            "rho_exact": self.score.exact,
            "satisfied": self.satisfied(),
            "separation": sep,
            "separation_min": self.separation,
            "tasks": self.score.tasks,
            "energy": self.energy(),
            "vehicles": vehicles,
        })
    }
}

/// Scores a fleet's trajectories, `trajs[v]` flown by vehicle `v`: the fleet's score, then
/// each vehicle's evaluation on the mission of the operators the best assignment gives it.
///
/// # Errors
/// A trajectory of the wrong length or sample time, or a mission too large to score.
pub fn evaluate_fleet(
    f: &Fleet,
    trajs: &[Trajectory],
    s: &EvalSettings,
) -> Result<FleetEvaluation, ScoreError> {
    let ps: Vec<&[Enu]> = trajs.iter().map(|t| t.p.as_slice()).collect();
    // The sample time first, as one vehicle's `eval` checks it (the score checks lengths).
    let dt = f.site().timing.sample_time;
    if let Some(t) = trajs.iter().find(|t| (t.dt - dt).abs() > 1e-6 * dt) {
        return Err(ScoreError::SampleTime {
            got: t.dt,
            want: dt,
        });
    }
    let score = fleet_score(f, &ps)?;
    let ops = f.site().operators.len();
    let mut vehicles = Vec::with_capacity(trajs.len());
    for ((v, t), mine) in f.vehicles.iter().zip(trajs).zip(&score.assignment) {
        let u: Vec<bool> = (0..ops).map(|q| mine.contains(&q)).collect();
        let names = mine
            .iter()
            .map(|q| f.site().operators[*q].name.clone())
            .collect();
        vehicles.push((
            v.name.clone(),
            names,
            evaluate(&v.mission.serving(&u), t, s)?,
        ));
    }
    Ok(FleetEvaluation {
        score,
        vehicles,
        dt: f.site().timing.sample_time,
        separation: f.separation,
    })
}

impl fmt::Display for FleetEvaluation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (name, ops, e) in &self.vehicles {
            let serves = if ops.is_empty() {
                "nobody".to_string()
            } else {
                ops.join(", ")
            };
            writeln!(f, "vehicle \"{name}\" serves {serves}")?;
            for line in e.to_string().lines().filter(|l| !l.starts_with("rho")) {
                writeln!(f, "  {line}")?;
            }
        }
        let sc = &self.score;
        writeln!(f, "fleet of {} vehicles", self.vehicles.len())?;
        if let Some((s, k, (i, j))) = sc.separation {
            writeln!(
                f,
                "  separation Sep {s:.4} m (closest: {} and {} at t = {:.2} s, at least {} m apart)",
                self.vehicles[i].0,
                self.vehicles[j].0,
                k as f64 * self.dt,
                self.separation
            )?;
        }
        let safety = sc
            .vehicles
            .iter()
            .map(|s| s.safety)
            .fold(f64::INFINITY, f64::min);
        writeln!(f, "  safety S   {safety:.4} m (the least of the vehicles')")?;
        writeln!(
            f,
            "  tasks      {:.4} m ({})",
            sc.tasks,
            if sc.exact {
                "the best assignment of the operators to the vehicles"
            } else {
                "the assignment flown: each operator to the vehicle that serves it best"
            }
        )?;
        writeln!(
            f,
            "  energy E   {:.4} (the sum over the vehicles)",
            self.energy()
        )?;
        let verdict = if self.satisfied() {
            "satisfied"
        } else if sc.rho > 0.0 {
            "robust, but a trajectory breaks its vehicle's model"
        } else {
            "NOT satisfied"
        };
        writeln!(f, "  verdict    {verdict}")?;
        if sc.exact {
            write!(f, "rho = {:.6}", sc.rho)
        } else {
            write!(
                f,
                "rho >= {:.6} (assignment bound: the assignment the trajectories fly; the max over every assignment is not computed)",
                sc.rho
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_best_assignment_is_the_best_of_every_assignment() {
        // Three vehicles, four operators, values from a fixed pseudo-random sequence.
        let ops = 4;
        let mut x = 7u64;
        let mut next = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((x >> 33) % 1000) as f64 / 1000.0 - 0.5
        };
        let r: Vec<Vec<f64>> = (0..3).map(|_| (0..16).map(|_| next()).collect()).collect();
        let got = best_assignment(&r, ops);
        let value = |sets: &[Vec<usize>]| {
            sets.iter()
                .enumerate()
                .map(|(v, s)| r[v][s.iter().map(|q| 1usize << q).sum::<usize>()])
                .fold(f64::INFINITY, f64::min)
        };
        // Every one of the 3^4 assignments.
        let mut best = f64::NEG_INFINITY;
        for code in 0..81usize {
            let mut sets = vec![Vec::new(); 3];
            let mut c = code;
            for q in 0..ops {
                sets[c % 3].push(q);
                c /= 3;
            }
            best = best.max(value(&sets));
        }
        assert_eq!(value(&got), best);
        let mut all: Vec<usize> = got.concat();
        all.sort();
        assert_eq!(all, [0, 1, 2, 3], "every operator once: {got:?}");
    }

    #[test]
    fn separation_is_the_closest_pair_at_one_sample_less_the_distance() {
        let a = [Enu::new(0.0, 0.0, 1.0), Enu::new(1.0, 0.0, 1.0)];
        let b = [Enu::new(0.0, 3.0, 1.0), Enu::new(1.0, 1.5, 1.0)];
        let c = [Enu::new(5.0, 0.0, 1.0), Enu::new(5.0, 0.0, 1.0)];
        let (s, k, pair) = separation(&[&a, &b, &c], 1.0).unwrap();
        assert!((s - 0.5).abs() < 1e-12);
        assert_eq!((k, pair), (1, (0, 1)));
        assert_eq!(separation(&[&a], 1.0), None);
    }
}
