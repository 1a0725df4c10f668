//! Exact mission robustness of a whole trajectory, by dynamic programming over the sequence
//! graph (the batch form of [`super::online`]'s recursion, for planning and scoring).
//!
//! With `v_τ(s)` the value of task `τ` started at `s` (docs/semantics.md, "Tasks"):
//!
//! ```text
//! Pred_σ(s) = max_{σ' -> σ} P_{σ'}(s)          P_start(s) = +inf
//! B_σ(s)    = min( v_τ(s), Pred_σ(s) )          τ = σ's last task, dwell n
//! P_σ(u)    = max_{s <= u - n} B_σ(s)            best partial sequence finished by u
//! rho       = min( S, max_{σ complete, m} min( r_{R_m}(p_N), P_σ(N) ) )
//! ```
//!
//! O(edges · N) after the box values; `v_τ` uses O(N) sliding-window extremes. Only the
//! values `P_σ` are kept (8 bytes per state and sample); the schedule is recovered from them,
//! walking back.
//!
//! **Exact where it is affordable, a bound where it is not.** The graph has about
//! `2^n · n · C` states ([`graph_size`]). Before anything is allocated, [`method_for`] weighs
//! the DP against [`EXACT_BYTES`] and [`EXACT_WORK`]. Beyond them the same DP runs on the
//! sequences of a few handover orders ([`Graph::along`]: the orders the trajectory flies,
//! by when each operator is served best, and any the caller knows, such as the plan's),
//! with every refill choice. That is the exact robustness of those sequences and a lower
//! bound on the mission's `rho` ([`Method::Bound`]), said wherever it is shown.

use super::regions::Regions;
use super::tasks::{graph_size, is_permutation, Graph, Task};
use crate::coord::Enu;
use crate::mission::Mission;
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

/// How a score was computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// The DP over every valid sequence: the mission's `rho`.
    Exact,
    /// The DP over the sequences of `orders` handover orders, every refill choice included:
    /// exact for those sequences, a lower bound on the mission's `rho`. The exact DP of this
    /// site would hold about `states` states.
    Bound {
        /// Handover orders scored.
        orders: usize,
        /// States of the whole graph ([`graph_size`]).
        states: u64,
    },
}

impl Method {
    /// Whether `rho` is the mission's own.
    pub fn is_exact(self) -> bool {
        self == Method::Exact
    }
}

/// The most bytes the exact DP's values may take (`states × samples × 8`), beyond which the
/// score is a sequence bound.
pub const EXACT_BYTES: f64 = 256.0 * 1024.0 * 1024.0;

/// The most `edges × samples` the exact DP may cost (a few tenths of a second on one core),
/// beyond which the score is a sequence bound.
pub const EXACT_WORK: f64 = 1.0e8;

/// The most bytes even the sequence bound may take; beyond it the score is refused.
pub const BOUND_BYTES: f64 = 1024.0 * 1024.0 * 1024.0;

/// Whether the exact DP of mission `m` fits [`EXACT_BYTES`] and [`EXACT_WORK`] (decided in
/// closed form, before anything is allocated), or the score is a sequence bound.
pub fn method_for(m: &Mission) -> Method {
    let (states, edges) = graph_size(m.operators.len(), m.stations.len(), m.vehicle.capacity);
    let len = (m.timing.n + 1) as f64;
    if states * len * 8.0 <= EXACT_BYTES && edges * len <= EXACT_WORK {
        Method::Exact
    } else {
        Method::Bound {
            orders: 0,
            states: states.min(u64::MAX as f64) as u64,
        }
    }
}

/// The graph of handover `orders` for mission `m` and its method: a bound over the orders
/// that are permutations, beside the whole graph's size.
pub(crate) fn orders_graph(m: &Mission, orders: &[Vec<usize>]) -> (Graph, Method) {
    let n = m.operators.len();
    let (states, _) = graph_size(n, m.stations.len(), m.vehicle.capacity);
    let method = Method::Bound {
        orders: orders.iter().filter(|o| is_permutation(o, n)).count(),
        states: states.min(u64::MAX as f64) as u64,
    };
    (Graph::along_of(m, orders), method)
}

/// Refuses graph `g` when `bytes` per state and sample over `samples` would pass
/// [`BOUND_BYTES`], before anything is allocated.
pub(crate) fn check_size(g: &Graph, samples: usize, bytes: f64) -> Result<(), ScoreError> {
    let needed = g.states.len() as f64 * samples as f64 * bytes;
    if needed > BOUND_BYTES {
        return Err(ScoreError::TooLarge {
            states: g.states.len(),
            samples,
            needed: needed / (1024.0 * 1024.0),
            budget: BOUND_BYTES / (1024.0 * 1024.0),
        });
    }
    Ok(())
}

/// The exact mission robustness and what attains it.
#[derive(Clone, Debug, PartialEq)]
pub struct Score {
    /// `rho = min(S, max_sigma rho_sigma)`; with [`Method::Bound`], a lower bound on it.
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
    /// Exact, or a sequence bound.
    pub method: Method,
}

impl Score {
    /// `rho = 0.2000`, or `rho >= 0.1840 (sequence bound: ...)` when the score is a bound, to
    /// `digits` decimals.
    pub fn rho_line(&self, digits: usize) -> String {
        rho_line(self.rho, self.method, digits)
    }
}

/// [`Score::rho_line`] of a value and its method.
pub fn rho_line(rho: f64, method: Method, digits: usize) -> String {
    match method {
        Method::Exact => format!("rho = {rho:.digits$}"),
        Method::Bound { orders, states } => format!(
            "rho >= {rho:.digits$} (sequence bound: the best of {orders} handover order(s) with every refill; \
             the exact score over all sequences, about {states:.1e} DP states, is not computed)",
            states = states as f64
        ),
    }
}

/// Why a mission cannot be scored.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ScoreError {
    /// Even the sequence bound would not fit its memory budget.
    #[error(
        "scoring this mission would take {needed:.0} MiB even as a sequence bound ({states} states × {samples} samples), over the {budget:.0} MiB budget; shorten the horizon, coarsen sample_time or split the site"
    )]
    TooLarge {
        /// States of the bound's graph.
        states: usize,
        /// Samples.
        samples: usize,
        /// MiB needed.
        needed: f64,
        /// MiB allowed.
        budget: f64,
    },
    /// A trajectory of the wrong length.
    #[error("the trajectory has {got} samples; the mission has N + 1 = {want}")]
    Length {
        /// Samples given.
        got: usize,
        /// Samples expected.
        want: usize,
    },
    /// A trajectory sampled at another period than the mission's.
    #[error("the trajectory is sampled every {got} s; the mission's sample_time is {want} s")]
    SampleTime {
        /// The trajectory's period, s.
        got: f64,
        /// The mission's, s.
        want: f64,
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
            let s = m
                .traffic
                .iter()
                .fold(regions.safety(*x), |s, o| s.min(o.clearance(k, *x)));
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

    /// The handover orders the trajectory flies: the operators sorted by the start where
    /// each is served best, and by the first start where each is served at all (its best
    /// where it never is); earlier first, ties by index.
    pub fn orders_flown(&self) -> Vec<Vec<usize>> {
        let first_max = |v: &[f64]| {
            let best = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            v.iter().position(|&x| x >= best).unwrap_or(0)
        };
        let first_met = |v: &[f64]| {
            v.iter()
                .position(|&x| x > 0.0)
                .unwrap_or_else(|| first_max(v))
        };
        let by = |key: &dyn Fn(&[f64]) -> usize| {
            let mut o: Vec<usize> = (0..self.handover.len()).collect();
            o.sort_by_key(|&q| (key(&self.handover[q]), q));
            o
        };
        let a = by(&first_max);
        let b = by(&first_met);
        if a == b {
            vec![a]
        } else {
            vec![a, b]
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

/// The mission score of a whole trajectory (positions `p_0..p_N`): exact where
/// [`method_for`] allows, else the sequence bound over the orders the trajectory flies.
///
/// # Errors
/// A trajectory of the wrong length, or a site too large even for the bound.
pub fn score(m: &Mission, p: &[Enu]) -> Result<Score, ScoreError> {
    score_with(m, p, &[])
}

/// [`score`], with handover orders the caller knows (the plan's, say) added to the bound's
/// candidates; they do not change an exact score.
///
/// # Errors
/// As [`score`].
pub fn score_with(m: &Mission, p: &[Enu], orders: &[Vec<usize>]) -> Result<Score, ScoreError> {
    score_as(m, p, orders, Graphs::Afforded, true)
}

/// The DP over the sequences of `orders` alone (every refill choice included), whatever the
/// site's size: their exact robustness, a lower bound on the mission's `rho`
/// ([`Method::Bound`]). What [`score`] does beyond its limits, with the trajectory's orders.
///
/// # Errors
/// As [`score`].
pub fn score_over(m: &Mission, p: &[Enu], orders: &[Vec<usize>]) -> Result<Score, ScoreError> {
    score_as(m, p, orders, Graphs::Orders, true)
}

/// Which graph a score runs on.
#[derive(Clone, Copy, PartialEq)]
enum Graphs {
    /// The whole graph where [`method_for`] allows, else the orders given and flown.
    Afforded,
    /// The whole graph where [`method_for`] allows, else the orders given.
    Given,
    /// The orders given, alone.
    Orders,
}

/// [`score_with`], every task reported at the earliest start that attains the value, met or
/// not: the schedule an optimizer reads its branches from, which moves only when the value
/// does. Beyond the exact DP's limits it scores `orders` alone (the sequence the optimizer
/// follows), not the orders the trajectory flies.
///
/// # Errors
/// As [`score`].
pub fn score_earliest(m: &Mission, p: &[Enu], orders: &[Vec<usize>]) -> Result<Score, ScoreError> {
    score_as(m, p, orders, Graphs::Given, false)
}

/// The handover orders trajectory `p` flies ([`TaskValues::orders_flown`]): the candidates
/// of a sequence bound.
pub fn orders_flown(m: &Mission, p: &[Enu]) -> Vec<Vec<usize>> {
    TaskValues::new(m, &Regions::new(m), p).orders_flown()
}

/// The graph a score runs on: the whole one when [`method_for`] allows, else the graph of
/// `orders` plus the orders `tv` shows (each operator where it is served best, and where it is
/// first served); with its method.
fn graph_for(
    m: &Mission,
    tv: &TaskValues,
    orders: &[Vec<usize>],
    which: Graphs,
) -> (Graph, Method) {
    if which != Graphs::Orders && method_for(m).is_exact() {
        return (Graph::of(m), Method::Exact);
    }
    let mut all: Vec<Vec<usize>> = orders.to_vec();
    if which == Graphs::Afforded {
        for o in tv.orders_flown() {
            if !all.contains(&o) {
                all.push(o);
            }
        }
    }
    orders_graph(m, &all)
}

/// `P_σ(u)` of every state `σ` of graph `g` at every sample (module docs): the best value of a
/// partial sequence that ends in `σ` and has finished by `u`. Only the values, 8 bytes per
/// state and sample: the start and predecessor attaining each are found again when a
/// schedule is walked back.
fn partial_values(m: &Mission, tv: &TaskValues, g: &Graph) -> Vec<Vec<f64>> {
    let len = m.timing.n + 1;
    let mut best: Vec<Vec<f64>> = Vec::with_capacity(g.states.len());
    best.push(vec![f64::INFINITY; len]);
    let mut pred = vec![0.0; len];
    for i in 1..g.states.len() {
        let task = g.states[i].last.expect("non-start states have a last task");
        let dwell = task.dwell(m);
        pred.fill(f64::NEG_INFINITY);
        for &j in &g.preds[i] {
            for (pr, pj) in pred.iter_mut().zip(&best[j]) {
                *pr = pr.max(*pj);
            }
        }
        let v = tv.value(task);
        let mut pbest = vec![f64::NEG_INFINITY; len];
        let mut run = f64::NEG_INFINITY;
        // P_σ(u) for u = s + dwell.
        for (s, out) in pbest.iter_mut().skip(dwell).enumerate() {
            run = run.max(v[s].min(pred[s]));
            *out = run;
        }
        best.push(pbest);
    }
    best
}

/// The tasks' value of trajectory `p` for every set of operators it could serve: `R(U)`, the
/// best valid sequence that serves exactly the operators of mask `U` and then stays in a
/// station to `T_N`,
///
/// ```text
/// R(U) = max_{σ: mask(σ) = U, m} min( r_{R_m}(p_N), P_σ(N) )
/// ```
///
/// indexed by mask (`R(∅)` is the end alone). One DP over the whole graph
/// ([`partial_values`]) gives every `R(U)`; `None` when [`method_for`] does not allow the
/// whole graph.
///
/// # Errors
/// A trajectory of the wrong length.
pub(crate) fn served_values(m: &Mission, p: &[Enu]) -> Result<Option<Vec<f64>>, ScoreError> {
    let n = m.timing.n;
    if p.len() != n + 1 {
        return Err(ScoreError::Length {
            got: p.len(),
            want: n + 1,
        });
    }
    if !method_for(m).is_exact() || m.operators.len() >= 32 {
        return Ok(None);
    }
    let tv = TaskValues::new(m, &Regions::new(m), p);
    let g = Graph::of(m);
    let best = partial_values(m, &tv, &g);
    let mut by_set = vec![f64::NEG_INFINITY; 1usize << m.operators.len()];
    for (i, st) in g.states.iter().enumerate() {
        for r in &tv.station {
            let v = r[n].min(best[i][n]);
            let u = &mut by_set[st.mask as usize];
            *u = u.max(v);
        }
    }
    Ok(Some(by_set))
}

fn score_as(
    m: &Mission,
    p: &[Enu],
    orders: &[Vec<usize>],
    which: Graphs,
    served: bool,
) -> Result<Score, ScoreError> {
    let n = m.timing.n;
    if p.len() != n + 1 {
        return Err(ScoreError::Length {
            got: p.len(),
            want: n + 1,
        });
    }
    let tv = TaskValues::new(m, &Regions::new(m), p);
    let (g, method) = graph_for(m, &tv, orders, which);
    let len = n + 1;
    check_size(&g, len, 8.0)?;
    let best = partial_values(m, &tv, &g);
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
    // Pred_σ(c) and the first predecessor attaining it.
    let chain = |i: usize, c: usize| {
        g.preds[i]
            .iter()
            .fold((f64::NEG_INFINITY, 0), |(b, a), &j| {
                if best[j][c] > b {
                    (best[j][c], j)
                } else {
                    (b, a)
                }
            })
    };
    while let Some(task) = g.states[i].last {
        let v = tv.value(task);
        let last = u.saturating_sub(task.dwell(m));
        // The earliest start attaining P_σ(u) (`0` when nothing does, as the DP's argmax).
        let target = best[i][u];
        let earliest = if u < task.dwell(m) {
            0
        } else {
            (0..=last)
                .find(|&c| v[c].min(chain(i, c).0) >= target)
                .unwrap_or(0)
        };
        let s = if served {
            served_start(earliest, last, tasks, |c| v[c], |c| chain(i, c).0)
        } else {
            earliest
        };
        schedule.push(Scheduled {
            task,
            start: s,
            value: v[s],
        });
        i = chain(i, s).1;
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
        method,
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
/// `min_{k=s..N} r(p_k)` attains the end's value `r(p_N)` (docs/semantics.md, "Tasks").
pub(crate) fn end_start(r: &[f64], finish: usize) -> usize {
    let n = r.len() - 1;
    let mut s = n;
    while s > finish && r[s - 1] >= r[n] {
        s -= 1;
    }
    s
}
