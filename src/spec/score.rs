//! Exact mission robustness of a whole trajectory, by dynamic programming over the sequence
//! graph (the batch form of [`super::online`]'s recursion, for planning and scoring).
//!
//! With `v_τ(s)` the value of task `τ` started at `s` (semantics page, "Tasks"):
//!
//! ```text
//! Pred_σ(s) = max_{σ' -> σ} P_{σ'}(s)          P_start(s) = +inf
//! B_σ(s)    = min( v_τ(s), Pred_σ(s) )          τ = σ's last task, dwell n
//! P_σ(u)    = max_{s <= u - n} B_σ(s)            best partial sequence finished by u
//! rho       = min( S, max_{σ complete, m} min( r_{R_m}(p_N), P_σ(N) ) )
//! ```
//!
//! O(states · N) after the box values; `v_τ` uses O(N) sliding-window extremes.

use super::regions::Regions;
use super::tasks::{Graph, Task, MAX_OPERATORS};
use crate::mission::{Enu, Mission};
use crate::stl::{window_ahead, window_behind, Convention, Extreme};

/// A task of the best sequence and when it starts.
#[derive(Clone, Debug, PartialEq)]
pub struct Scheduled {
    /// The task.
    pub task: Task,
    /// Start sample `s`.
    pub start: usize,
    /// The task's own value `v(s)` at that start (its robustness).
    pub value: f64,
}

/// The exact mission robustness and what attains it.
#[derive(Clone, Debug, PartialEq)]
pub struct Score {
    /// `rho = min(S, max_sigma rho_sigma)`.
    pub rho: f64,
    /// The safety margin `S`.
    pub safety: f64,
    /// The sample where `S` is attained.
    pub safety_at: usize,
    /// `max_sigma rho_sigma`, the tasks' part.
    pub tasks: f64,
    /// The sequence attaining `max_sigma rho_sigma`, with its start samples: the earliest
    /// that attain it when the tasks are met; when they are not (`tasks <= 0`), each task,
    /// from the last back, at the start that serves it best while keeping the value, so that
    /// the tasks that could be met show by how much.
    pub schedule: Vec<Scheduled>,
}

/// Why a mission cannot be scored.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ScoreError {
    /// Too many operators for the exact DP.
    #[error("the mission has {0} operators; exact scoring handles at most {MAX_OPERATORS}")]
    TooManyOperators(usize),
    /// A trajectory of the wrong length.
    #[error("the trajectory has {got} samples; the mission has N + 1 = {want}")]
    Length {
        /// Samples given.
        got: usize,
        /// Samples expected.
        want: usize,
    },
}

/// Per-sample box values of a whole trajectory and each task's value `v_τ(s)`.
pub(crate) struct TaskValues {
    /// `S` and where.
    pub safety: (f64, usize),
    /// `v` of handover `q` at every start (`-inf` where the dwell does not fit).
    pub handover: Vec<Vec<f64>>,
    /// `v` of a refill at station `m`.
    pub refill: Vec<Vec<f64>>,
    /// `r_{R_m}(p_k)`.
    pub station: Vec<Vec<f64>>,
}

impl TaskValues {
    pub fn new(m: &Mission, regions: &Regions, p: &[Enu]) -> Self {
        let t = &m.timing;
        let mut safety = (f64::INFINITY, 0);
        for (k, x) in p.iter().enumerate() {
            let s = regions.safety(*x);
            if s < safety.0 {
                safety = (s, k);
            }
        }
        let along =
            |b: &crate::mission::Box3| p.iter().map(|x| b.robustness(*x)).collect::<Vec<f64>>();
        let handover = m
            .operators
            .iter()
            .map(|op| {
                let dwell = window_ahead(
                    &along(&op.handover),
                    0,
                    t.n_han,
                    Extreme::Min,
                    Convention::Strict,
                );
                if op.approach.is_empty() {
                    return dwell;
                }
                let mut app = vec![f64::NEG_INFINITY; p.len()];
                for a in &op.approach {
                    for (o, r) in app.iter_mut().zip(along(&a.region)) {
                        *o = o.max(r);
                    }
                }
                let passed = window_behind(&app, 0, t.n_app, Extreme::Max, Convention::Truncate);
                dwell.iter().zip(passed).map(|(d, a)| d.min(a)).collect()
            })
            .collect();
        let station: Vec<Vec<f64>> = m.stations.iter().map(|s| along(&s.region)).collect();
        let refill = station
            .iter()
            .map(|r| window_ahead(r, 0, t.n_rs, Extreme::Min, Convention::Strict))
            .collect();
        TaskValues {
            safety,
            handover,
            refill,
            station,
        }
    }

    fn value(&self, t: Task) -> &[f64] {
        match t {
            Task::Handover(q) => &self.handover[q],
            Task::Refill(m) => &self.refill[m],
            Task::End(m) => &self.station[m],
        }
    }
}

/// The exact mission score of a whole trajectory (positions `p_0..p_N`).
///
/// # Errors
/// A trajectory of the wrong length, or too many operators.
pub fn score(m: &Mission, p: &[Enu]) -> Result<Score, ScoreError> {
    score_as(m, p, true)
}

/// [`score`], every task reported at the earliest start that attains the value, met or not:
/// the schedule an optimizer reads its branches from, which moves only when the value does.
///
/// # Errors
/// As [`score`].
pub fn score_earliest(m: &Mission, p: &[Enu]) -> Result<Score, ScoreError> {
    score_as(m, p, false)
}

fn score_as(m: &Mission, p: &[Enu], served: bool) -> Result<Score, ScoreError> {
    if m.operators.len() > MAX_OPERATORS {
        return Err(ScoreError::TooManyOperators(m.operators.len()));
    }
    let n = m.timing.n;
    if p.len() != n + 1 {
        return Err(ScoreError::Length {
            got: p.len(),
            want: n + 1,
        });
    }
    let g = Graph::of(m);
    let tv = TaskValues::new(m, &Regions::new(m), p);
    let len = n + 1;
    // P_σ(u) with the start attaining it, Pred_σ(s) with the predecessor attaining it.
    let mut best: Vec<Vec<f64>> = Vec::with_capacity(g.states.len());
    let mut best_at: Vec<Vec<u32>> = Vec::with_capacity(g.states.len());
    let mut pred_at: Vec<Vec<u32>> = Vec::with_capacity(g.states.len());
    best.push(vec![f64::INFINITY; len]);
    best_at.push(vec![0; len]);
    pred_at.push(Vec::new());
    let mut pred = vec![0.0; len];
    for i in 1..g.states.len() {
        let task = g.states[i].last.expect("non-start states have a last task");
        let dwell = task.dwell(m);
        let mut arg = vec![0u32; len];
        pred.fill(f64::NEG_INFINITY);
        for &j in &g.preds[i] {
            for ((pr, a), pj) in pred.iter_mut().zip(arg.iter_mut()).zip(&best[j]) {
                if *pj > *pr {
                    *pr = *pj;
                    *a = j as u32;
                }
            }
        }
        let v = tv.value(task);
        let mut pbest = vec![f64::NEG_INFINITY; len];
        let mut pat = vec![0u32; len];
        let (mut run, mut run_at) = (f64::NEG_INFINITY, 0u32);
        for u in dwell..len {
            let s = u - dwell;
            let b = v[s].min(pred[s]);
            if b > run {
                run = b;
                run_at = s as u32;
            }
            pbest[u] = run;
            pat[u] = run_at;
        }
        best.push(pbest);
        best_at.push(pat);
        pred_at.push(arg);
    }
    // The end: stay in a station to T_N.
    let (mut tasks, mut at) = (f64::NEG_INFINITY, (0, 0));
    for i in (0..g.states.len()).filter(|&i| g.complete(i)) {
        for (s, r) in tv.station.iter().enumerate() {
            let v = r[n].min(best[i][n]);
            if v > tasks {
                tasks = v;
                at = (i, s);
            }
        }
    }
    let (mut i, station) = at;
    let mut schedule = Vec::new();
    let mut u = n;
    while let Some(task) = g.states[i].last {
        let mut s = best_at[i][u] as usize;
        if served {
            let v = tv.value(task);
            let preds = &g.preds[i];
            let chain = |c: usize| {
                preds
                    .iter()
                    .map(|&j| best[j][c])
                    .fold(f64::NEG_INFINITY, f64::max)
            };
            s = served_start(s, u.saturating_sub(task.dwell(m)), tasks, |c| v[c], chain);
        }
        schedule.push(Scheduled {
            task,
            start: s,
            value: tv.value(task)[s],
        });
        i = pred_at[i][s] as usize;
        u = s;
    }
    schedule.reverse();
    let finish = schedule.last().map_or(0, |t| t.start + t.task.dwell(m));
    let r = &tv.station[station];
    let s = end_start(r, finish);
    schedule.push(Scheduled {
        task: Task::End(station),
        start: s,
        value: r[n],
    });
    Ok(Score {
        rho: tv.safety.0.min(tasks),
        safety: tv.safety.0,
        safety_at: tv.safety.1,
        tasks,
        schedule,
    })
}

/// The start reported for a task whose latest start is `last`, walking a schedule back:
/// `earliest` (the first that attains the value) when the mission's tasks are met; when they
/// are not (`tasks <= 0`), of the starts `c` that keep the value (`min(value(c), chain(c)) >=
/// tasks`, `chain` the best of the tasks before), the one that serves this task best.
pub(crate) fn served_start(
    earliest: usize,
    last: usize,
    tasks: f64,
    value: impl Fn(usize) -> f64,
    chain: impl Fn(usize) -> f64,
) -> usize {
    if tasks > 0.0 {
        return earliest;
    }
    let mut s = earliest;
    let mut best = value(s);
    for c in 0..=last {
        let v = value(c);
        if v > best && v.min(chain(c)) >= tasks {
            s = c;
            best = v;
        }
    }
    s
}

/// The start reported for the end task: the earliest `s >= finish` whose stay
/// `min_{k=s..N} r(p_k)` attains the end's value `r(p_N)` (semantics page, "Tasks").
pub(crate) fn end_start(r: &[f64], finish: usize) -> usize {
    let n = r.len() - 1;
    let mut s = n;
    while s > finish && r[s - 1] >= r[n] {
        s -= 1;
    }
    s
}
