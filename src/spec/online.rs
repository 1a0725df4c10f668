//! The online monitor: the mission DP of [`super::score`], fed one sample at a time as
//! telemetry arrives.
//!
//! For a state `σ` of the sequence graph ([`super::tasks::Graph`]) whose last task `τ` has
//! dwell `n`, let `B_σ(s)` be the best value of a partial sequence in state `σ` whose last task
//! starts at `s`, and `P_σ(u) = max_{s <= u - n} B_σ(s)` the best one finished by `u`:
//!
//! ```text
//! B_σ(s)    = min( v_τ(s), Pred_σ(s) ),      Pred_σ(s) = max_{σ' -> σ} P_{σ'}(s),   P_start = +inf
//! v_τ(s)    = min( min_{k=s..s+n} r_τ(p_k), app_τ(s) )
//! rho       = min( S, max_{σ complete, m} min( r_{R_m}(p_N), P_σ(N) ) )
//! ```
//!
//! `P_σ(u)` needs `v_τ(u - n)`, which is known at sample `u`: a monotone deque per box gives
//! the window minimum, another the approach window's maximum, so each sample costs O(1)
//! amortized per state. This is the nested formula `eventually(τ_1 and eventually(τ_2 and
//! ...))` of docs/semantics.md, maximized over sequences, without writing out the
//! disjunction.
//!
//! **Robust satisfaction interval.** Before the last sample, the unseen samples may hold any
//! value. The lowest `rho` still possible is `-inf` (an unseen sample may leave the
//! workspace). The highest is `min(S_seen, U)`, where `U` is the best partial sequence that
//! can be completed in the unseen future (every unseen task value `+inf`): a closed `P_σ(u)`
//! with room for the rest (`u + 1 + rest(σ) <= N`), or a task still dwelling, whose value so
//! far `min(Pred_σ(s), app_τ(s), min_{k=s..u} r_τ(p_k))` a second monotone structure keeps
//! (older candidates that a newer one matches are dropped; a new sample caps them all).
//!
//! **At scale.** The monitor runs the whole graph when it is small enough to be cheap per
//! sample ([`MONITOR_EDGES`], [`MONITOR_BYTES`]); otherwise the graph of the plan's handover
//! orders ([`Graph::along`]), as [`super::score`] does beyond its limits. Its `rho` is then
//! a lower bound, and the interval stays correct by being wider: its top is `S_seen` until the
//! end, and at the end `[bound, min(S, min_q max_s v_q(s), max_m r_{R_m}(p_N))]` (every
//! sequence serves every operator and ends in a station).

use super::regions::{Regions, Values};
use super::score::{check_size, method_for, orders_graph, Method, Scheduled, Score, ScoreError};
use super::tasks::{Graph, Task};
use crate::coord::Enu;
use crate::mission::Mission;
use crate::stl::{window_ahead, window_behind, Convention, Extreme, MonoDeque};
use std::collections::VecDeque;

/// What the monitor knows of each operator.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TaskState {
    /// The handover is done (a satisfying partial sequence includes it).
    Served,
    /// The vehicle is in the operator's handover box now.
    InProgress,
    /// Not yet.
    Pending,
}

/// The monitor's view of the mission's progress.
#[derive(Clone, Debug, PartialEq)]
pub struct Status {
    /// Per operator.
    pub operators: Vec<TaskState>,
    /// Tools on board.
    pub tools_left: usize,
    /// The next task of the plan (when a plan was given) not yet done.
    pub next: Option<Task>,
}

#[derive(Clone, Debug)]
struct StateData {
    task: Option<Task>,
    dwell: usize,
    rest: usize,
    /// `P_σ(u)` for `u = 0..` and the start attaining it.
    p: Vec<f64>,
    p_arg: Vec<u32>,
    /// `Pred_σ(s)` for `s = 0..` and the predecessor attaining it.
    pred: Vec<f64>,
    pred_arg: Vec<u32>,
    /// Open candidates `(start, value so far)`, oldest first, values decreasing.
    open: VecDeque<(usize, f64)>,
}

/// The most edges of the whole graph the monitor runs per sample; beyond, the plan's orders.
pub const MONITOR_EDGES: f64 = 10_000.0;

/// The most bytes the monitor's history of the whole graph may take (24 bytes per state and
/// sample); beyond, the plan's orders.
pub const MONITOR_BYTES: f64 = 64.0 * 1024.0 * 1024.0;

/// A prediction pushes `states × samples left` updates (about 20 ns each, with the box
/// values of the samples left); up to this many, every sample is predicted.
pub const PREDICTION_WORK: f64 = 2.0e5;

/// Above [`PREDICTION_WORK`], predictions are spaced out so that they cost about this many
/// updates per sample on average ([`Monitor::prediction_stride`]).
pub const PREDICTION_SHARE: f64 = 2.0e4;

/// The mission DP, fed one position per sample. At the end its score equals
/// [`super::score`]'s (a test checks it).
#[derive(Clone, Debug)]
pub struct Monitor {
    graph: Graph,
    method: Method,
    regions: Regions,
    states: Vec<StateData>,
    n: usize,
    n_app: usize,
    /// Dwells of a handover and a refill, samples.
    n_han: usize,
    n_rs: usize,
    han: Vec<Vec<f64>>,
    app: Vec<Vec<f64>>,
    app_win: Vec<Vec<f64>>,
    rs: Vec<Vec<f64>>,
    han_min: Vec<MonoDeque>,
    app_max: Vec<MonoDeque>,
    rs_min: Vec<MonoDeque>,
    safety: f64,
    safety_at: usize,
    len: usize,
    scratch: Values,
}

impl Monitor {
    /// A monitor for mission `m`, before its first sample. `orders` (handover orders, the
    /// plan's) are what it scores when the whole graph is too large; none given, the
    /// operators' order in the file.
    ///
    /// # Errors
    /// Even the orders' graph would not fit [`super::score::BOUND_BYTES`].
    pub fn new(m: &Mission, orders: &[Vec<usize>]) -> Result<Self, ScoreError> {
        let t = &m.timing;
        let cap = t.n + 1;
        let (states, edges) =
            super::tasks::graph_size(m.operators.len(), m.stations.len(), m.vehicle.capacity);
        let whole = method_for(m).is_exact()
            && edges <= MONITOR_EDGES
            && states * cap as f64 * 24.0 <= MONITOR_BYTES;
        let (graph, method) = if whole {
            (Graph::of(m), Method::Exact)
        } else if orders.is_empty() {
            orders_graph(m, &[(0..m.operators.len()).collect()])
        } else {
            orders_graph(m, orders)
        };
        check_size(&graph, cap, 24.0)?;
        let states = (0..graph.states.len())
            .map(|i| {
                let task = graph.states[i].last;
                StateData {
                    task,
                    dwell: task.map_or(0, |t| t.dwell(m)),
                    rest: graph.rest_dwell(i, t.n_han, t.n_rs),
                    p: Vec::with_capacity(cap),
                    p_arg: Vec::with_capacity(cap),
                    pred: Vec::with_capacity(cap),
                    pred_arg: Vec::with_capacity(cap),
                    open: VecDeque::new(),
                }
            })
            .collect();
        let ops = m.operators.len();
        let sts = m.stations.len();
        Ok(Monitor {
            graph,
            method,
            regions: Regions::new(m),
            states,
            n: t.n,
            n_app: t.n_app,
            n_han: t.n_han,
            n_rs: t.n_rs,
            han: vec![Vec::with_capacity(cap); ops],
            app: vec![Vec::with_capacity(cap); ops],
            app_win: vec![Vec::with_capacity(cap); ops],
            rs: vec![Vec::with_capacity(cap); sts],
            han_min: vec![MonoDeque::new(Extreme::Min); ops],
            app_max: vec![MonoDeque::new(Extreme::Max); ops],
            rs_min: vec![MonoDeque::new(Extreme::Min); sts],
            safety: f64::INFINITY,
            safety_at: 0,
            len: 0,
            scratch: Values::default(),
        })
    }

    /// Samples seen so far.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no sample has been seen.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether all `N + 1` samples have been seen.
    pub fn complete(&self) -> bool {
        self.len == self.n + 1
    }

    /// Feeds the position at the next sample. Samples past `N` are ignored.
    pub fn push(&mut self, p: Enu) {
        if self.complete() {
            return;
        }
        let k = self.len;
        self.regions.eval(p, &mut self.scratch);
        let v = &self.scratch;
        if v.safety < self.safety {
            self.safety = v.safety;
            self.safety_at = k;
        }
        let (n_han, n_rs) = (self.n_han, self.n_rs);
        for q in 0..self.han.len() {
            self.han[q].push(v.handover[q]);
            self.han_min[q].push(&self.han[q], k);
            self.han_min[q].expire(|i| i + n_han < k);
            self.app[q].push(v.approach[q]);
            self.app_max[q].push(&self.app[q], k);
            let n_app = self.n_app;
            self.app_max[q].expire(|i| i + n_app < k);
            let a = self.app_max[q].extreme(&self.app[q]);
            self.app_win[q].push(a);
        }
        for m in 0..self.rs.len() {
            self.rs[m].push(v.station[m]);
            self.rs_min[m].push(&self.rs[m], k);
            self.rs_min[m].expire(|i| i + n_rs < k);
        }
        self.len += 1;

        // Closed tasks: P_σ(k).
        for i in 0..self.states.len() {
            let (p, arg) = match self.states[i].task {
                None => (f64::INFINITY, 0),
                Some(task) => {
                    let st = &self.states[i];
                    let (prev, prev_arg) = match k {
                        0 => (f64::NEG_INFINITY, 0),
                        _ => (st.p[k - 1], st.p_arg[k - 1]),
                    };
                    if k >= st.dwell {
                        let s = k - st.dwell;
                        let b = self.task_value_closed(task, s).min(st.pred[s]);
                        if b > prev {
                            (b, s as u32)
                        } else {
                            (prev, prev_arg)
                        }
                    } else {
                        (prev, prev_arg)
                    }
                }
            };
            self.states[i].p.push(p);
            self.states[i].p_arg.push(arg);
        }
        // Pred_σ(k), then the open candidates.
        for i in 1..self.states.len() {
            let (mut best, mut arg) = (f64::NEG_INFINITY, 0u32);
            for &j in &self.graph.preds[i] {
                let pj = self.states[j].p[k];
                if pj > best {
                    best = pj;
                    arg = j as u32;
                }
            }
            self.states[i].pred.push(best);
            self.states[i].pred_arg.push(arg);
            let task = self.states[i]
                .task
                .expect("non-start states have a last task");
            let (r, w) = match task {
                Task::Handover(q) => (self.han[q][k], self.app_win[q][k]),
                Task::Refill(m) | Task::End(m) => (self.rs[m][k], f64::INFINITY),
            };
            let st = &mut self.states[i];
            let dwell = st.dwell;
            while st.open.front().is_some_and(|&(s, _)| s + dwell <= k) {
                st.open.pop_front();
            }
            let mut capped = None;
            while st.open.front().is_some_and(|&(_, val)| val >= r) {
                capped = st.open.pop_front();
            }
            if let Some((s, _)) = capped {
                st.open.push_front((s, r));
            }
            if k + dwell + st.rest <= self.n {
                let val = best.min(w).min(r);
                while st.open.back().is_some_and(|&(_, b)| b <= val) {
                    st.open.pop_back();
                }
                st.open.push_back((k, val));
            }
        }
    }

    /// `v_τ(s)` for a window that closed at the current sample (`s + dwell = len - 1`).
    fn task_value_closed(&self, task: Task, s: usize) -> f64 {
        match task {
            Task::Handover(q) => self.han_min[q]
                .extreme(&self.han[q])
                .min(self.app_win[q][s]),
            Task::Refill(m) | Task::End(m) => self.rs_min[m].extreme(&self.rs[m]),
        }
    }

    /// `v_τ(s)` from the stored samples (for reports; O(dwell)).
    fn task_value(&self, task: Task, s: usize, dwell: usize) -> f64 {
        match task {
            Task::Handover(q) => self.han[q][s..=s + dwell]
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min)
                .min(self.app_win[q][s]),
            Task::Refill(m) => self.rs[m][s..=s + dwell]
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min),
            Task::End(m) => self.rs[m][s..]
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min),
        }
    }

    /// The robust satisfaction interval `[lo, hi]`: the lowest and highest `rho` still
    /// possible for any continuation of the samples seen. Collapses to `rho` at the end.
    pub fn interval(&self) -> (f64, f64) {
        if self.complete() {
            let r = self.best().0;
            if self.method.is_exact() {
                return (r, r);
            }
            return (r, self.safety.min(self.upper()));
        }
        if self.len == 0 {
            return (f64::NEG_INFINITY, f64::INFINITY);
        }
        if !self.method.is_exact() {
            return (f64::NEG_INFINITY, self.safety);
        }
        let k = self.len - 1;
        let mut u = f64::NEG_INFINITY;
        for st in &self.states {
            if k + 1 + st.rest <= self.n {
                u = u.max(st.p[k]);
            }
            if let Some(&(_, v)) = st.open.front() {
                u = u.max(v);
            }
        }
        (f64::NEG_INFINITY, self.safety.min(u))
    }

    /// How the monitor scores: the whole graph, or the plan's orders (a lower bound).
    pub fn method(&self) -> Method {
        self.method
    }

    /// An upper bound on the tasks' part of `rho` over every sequence, once complete: each
    /// operator at its best start, and the best end station.
    fn upper(&self) -> f64 {
        let n = self.n;
        let mut u = self
            .rs
            .iter()
            .map(|r| r[n])
            .fold(f64::NEG_INFINITY, f64::max);
        for (q, h) in self.han.iter().enumerate() {
            let dwell = window_ahead(h, 0, self.n_han, Extreme::Min, Convention::Strict);
            let best = dwell
                .iter()
                .zip(&self.app_win[q])
                .map(|(d, a)| d.min(*a))
                .fold(f64::NEG_INFINITY, f64::max);
            u = u.min(best);
        }
        u
    }

    /// How many samples apart predictions should be for this monitor's size: 1 while a
    /// prediction (`states × samples left` updates) costs at most [`PREDICTION_WORK`]; on
    /// larger sites, `work / PREDICTION_SHARE`, so that watching them stays cheap per sample.
    pub fn prediction_stride(&self) -> usize {
        let work = self.states.len() as f64 * (self.n + 1 - self.len.min(self.n)) as f64;
        if work <= PREDICTION_WORK {
            1
        } else {
            (work / PREDICTION_SHARE).ceil() as usize
        }
    }

    /// `(rho, best complete state, end station)` once complete.
    fn best(&self) -> (f64, usize, usize) {
        let n = self.n;
        let (mut best, mut at) = (f64::NEG_INFINITY, (0, 0));
        for (i, st) in self.states.iter().enumerate() {
            if !self.graph.complete(i) {
                continue;
            }
            for (m, r) in self.rs.iter().enumerate() {
                let v = r[n].min(st.p[n]);
                if v > best {
                    best = v;
                    at = (i, m);
                }
            }
        }
        (self.safety.min(best), at.0, at.1)
    }

    /// The exact score of the samples seen.
    ///
    /// # Errors
    /// [`ScoreError::Length`] unless all `N + 1` samples were fed.
    pub fn score(&self) -> Result<Score, ScoreError> {
        if !self.complete() {
            return Err(ScoreError::Length {
                got: self.len,
                want: self.n + 1,
            });
        }
        let (rho, mut i, m) = self.best();
        let n = self.n;
        let tasks = self.rs[m][n].min(self.states[i].p[n]);
        // Walk back through the argmax pointers.
        let mut schedule = Vec::new();
        let mut u = n;
        while let Some(task) = self.states[i].task {
            let st = &self.states[i];
            let last = u.saturating_sub(st.dwell);
            let s = super::score::served_start(
                st.p_arg[u] as usize,
                last,
                tasks,
                |c| self.task_value(task, c, st.dwell),
                |c| st.pred[c],
            );
            schedule.push(Scheduled {
                task,
                start: s,
                value: self.task_value(task, s, st.dwell),
            });
            i = st.pred_arg[s] as usize;
            u = s;
        }
        schedule.reverse();
        let finish = schedule
            .last()
            .map_or(0, |t| t.start + self.states_dwell(t.task));
        let r = &self.rs[m];
        let s = super::score::end_start(r, finish);
        schedule.push(Scheduled {
            task: Task::End(m),
            start: s,
            value: r[n],
        });
        Ok(Score {
            rho,
            safety: self.safety,
            safety_at: self.safety_at,
            tasks,
            schedule,
            method: self.method,
        })
    }

    fn states_dwell(&self, t: Task) -> usize {
        self.states
            .iter()
            .find(|s| s.task == Some(t))
            .map_or(0, |s| s.dwell)
    }

    /// The predicted `rho` of the samples seen followed by `rest` (the remaining plan),
    /// which must bring the trace to exactly `N + 1` samples.
    ///
    /// # Errors
    /// [`ScoreError::Length`] when the samples do not add up to `N + 1`.
    pub fn predict(&self, rest: &[Enu]) -> Result<f64, ScoreError> {
        Ok(self.predict_parts(rest)?.0)
    }

    /// As [`Monitor::predict`], with the safety margin `S` of the completed trajectory:
    /// `(rho, S)`.
    ///
    /// # Errors
    /// As [`Monitor::predict`].
    pub fn predict_parts(&self, rest: &[Enu]) -> Result<(f64, f64), ScoreError> {
        if self.len + rest.len() != self.n + 1 {
            return Err(ScoreError::Length {
                got: self.len + rest.len(),
                want: self.n + 1,
            });
        }
        if rest.is_empty() {
            return Ok((self.best().0, self.safety));
        }
        Ok(self.tail(rest))
    }

    /// The DP of the samples seen followed by `rest`, forward only: what a prediction needs
    /// (`P_σ(N)` and `S`) without copying the history. Box values are kept from the oldest
    /// sample a window still open at the current one reaches, `Pred_σ` in a ring of its dwell.
    fn tail(&self, rest: &[Enu]) -> (f64, f64) {
        let k0 = self.len;
        let n = self.n;
        let reach = self.n_han.max(self.n_rs) + self.n_app + 1;
        let lo = k0.saturating_sub(reach);
        let mut han: Vec<Vec<f64>> = self.han.iter().map(|h| h[lo..].to_vec()).collect();
        let mut app: Vec<Vec<f64>> = self.app.iter().map(|a| a[lo..].to_vec()).collect();
        let mut rs: Vec<Vec<f64>> = self.rs.iter().map(|r| r[lo..].to_vec()).collect();
        let mut safety = self.safety;
        let mut v = Values::default();
        for p in rest {
            self.regions.eval(*p, &mut v);
            safety = safety.min(v.safety);
            for q in 0..han.len() {
                han[q].push(v.handover[q]);
                app[q].push(v.approach[q]);
            }
            for (r, x) in rs.iter_mut().zip(&v.station) {
                r.push(*x);
            }
        }
        // v_τ(s) for s >= lo, local index s - lo (complete windows from k0 - dwell on).
        let vh: Vec<Vec<f64>> = han
            .iter()
            .zip(&app)
            .map(|(h, a)| {
                let dwell = window_ahead(h, 0, self.n_han, Extreme::Min, Convention::Strict);
                let passed = window_behind(a, 0, self.n_app, Extreme::Max, Convention::Truncate);
                dwell.iter().zip(passed).map(|(d, a)| d.min(a)).collect()
            })
            .collect();
        let vr: Vec<Vec<f64>> = rs
            .iter()
            .map(|r| window_ahead(r, 0, self.n_rs, Extreme::Min, Convention::Strict))
            .collect();
        let value = |task: Task, s: usize| match task {
            Task::Handover(q) => vh[q][s - lo],
            Task::Refill(m) | Task::End(m) => vr[m][s - lo],
        };
        // P_σ now, and Pred_σ(s) for the last dwell + 1 starts, in a ring indexed s mod (dwell + 1).
        let mut p_now: Vec<f64> = self
            .states
            .iter()
            .map(|st| match st.task {
                None => f64::INFINITY,
                Some(_) => k0.checked_sub(1).map_or(f64::NEG_INFINITY, |k| st.p[k]),
            })
            .collect();
        let mut ring: Vec<Vec<f64>> = self
            .states
            .iter()
            .map(|st| {
                let d = st.dwell + 1;
                let mut r = vec![f64::NEG_INFINITY; d];
                for s in k0.saturating_sub(st.dwell)..k0 {
                    if let Some(x) = st.pred.get(s) {
                        r[s % d] = *x;
                    }
                }
                r
            })
            .collect();
        for k in k0..=n {
            for (i, st) in self.states.iter().enumerate() {
                let Some(task) = st.task else { continue };
                if k >= st.dwell {
                    let s = k - st.dwell;
                    let b = value(task, s).min(ring[i][s % (st.dwell + 1)]);
                    p_now[i] = p_now[i].max(b);
                }
            }
            for (i, (r, st)) in ring.iter_mut().zip(&self.states).enumerate().skip(1) {
                let best = self.graph.preds[i]
                    .iter()
                    .map(|&j| p_now[j])
                    .fold(f64::NEG_INFINITY, f64::max);
                r[k % (st.dwell + 1)] = best;
            }
        }
        let mut best = f64::NEG_INFINITY;
        for (i, p) in p_now.iter().enumerate() {
            if self.graph.complete(i) {
                for r in &rs {
                    best = best.max(r[n - lo].min(*p));
                }
            }
        }
        (safety.min(best), safety)
    }

    /// The progress seen so far; `plan` (a sequence) lets it name the next task.
    pub fn status(&self, plan: Option<&[Task]>) -> Status {
        let ops = self.han.len();
        let mut lead = 0usize;
        if let Some(k) = self.len.checked_sub(1) {
            // The most advanced satisfying partial sequence: most operators served, then a
            // refill after them, then the best value.
            let mut key = (0u32, false, f64::NEG_INFINITY);
            for (i, st) in self.states.iter().enumerate().skip(1) {
                let g = &self.graph.states[i];
                let here = (
                    g.mask.count_ones(),
                    matches!(g.last, Some(Task::Refill(_))),
                    st.p[k],
                );
                if here.2 > 0.0
                    && (here.0, here.1) >= (key.0, key.1)
                    && ((here.0, here.1) > (key.0, key.1) || here.2 > key.2)
                {
                    key = here;
                    lead = i;
                }
            }
        }
        let s = self.graph.states[lead];
        let operators = (0..ops)
            .map(|q| {
                if s.mask & (1 << q) != 0 {
                    TaskState::Served
                } else if self.len > 0 && self.han[q][self.len - 1] > 0.0 {
                    TaskState::InProgress
                } else {
                    TaskState::Pending
                }
            })
            .collect::<Vec<_>>();
        let next = plan.and_then(|p| {
            p.iter().copied().find(|t| match t {
                Task::Handover(q) => operators[*q] != TaskState::Served,
                _ => false,
            })
        });
        Status {
            operators,
            tools_left: s.tools,
            next,
        }
    }
}
