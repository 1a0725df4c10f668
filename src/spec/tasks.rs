//! Tasks and the valid sequences, as a graph of partial-sequence states.
//!
//! A state is what a partial sequence has done: which operators it served (`mask`), how many
//! tools are left, and its last task. From a state the valid next tasks are:
//! - a handover of an unserved operator, when a tool is left;
//! - a refill at any station, when the tools are not full and the last task was not a refill;
//! - the end at any station, once every operator is served.
//!
//! This omits two kinds of valid sequences on purpose — a refill with full tools and two
//! refills in a row — because each is dominated: dropping such a refill from a sequence
//! leaves a valid sequence whose robustness is at least as high (one term fewer in the min,
//! and more time). So the maximum over the graph's sequences equals the maximum over every
//! valid sequence of docs/semantics.md.

use crate::mission::{Mission, MAX_OPERATORS};
use std::collections::HashMap;

/// A task of a mission sequence.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Task {
    /// Hand a tool to operator `q` (index into `mission.operators`).
    Handover(usize),
    /// Refill at station `m`.
    Refill(usize),
    /// End the mission in station `m`.
    End(usize),
}

impl Task {
    /// `"handover"`, `"refill"` or `"end"`.
    pub fn kind(self) -> &'static str {
        match self {
            Task::Handover(_) => "handover",
            Task::Refill(_) => "refill",
            Task::End(_) => "end",
        }
    }

    /// Whether the task's operator or station is one of `m`'s (a plan made for another site,
    /// while it is being replanned, may name one the site no longer has).
    pub fn is_of(self, m: &Mission) -> bool {
        match self {
            Task::Handover(q) => q < m.operators.len(),
            Task::Refill(s) | Task::End(s) => s < m.stations.len(),
        }
    }

    /// The operator's or station's name.
    pub fn name(self, m: &Mission) -> &str {
        match self {
            Task::Handover(q) => &m.operators[q].name,
            Task::Refill(s) | Task::End(s) => &m.stations[s].name,
        }
    }

    /// The box the task is flown in: the operator's handover box or the station.
    pub fn region(self, m: &Mission) -> crate::mission::Box3 {
        match self {
            Task::Handover(q) => m.operators[q].handover,
            Task::Refill(s) | Task::End(s) => m.stations[s].region,
        }
    }

    /// The dwell, in samples (0 for the end, which lasts to `T_N`).
    pub fn dwell(self, m: &Mission) -> usize {
        match self {
            Task::Handover(_) => m.timing.n_han,
            Task::Refill(_) => m.timing.n_rs,
            Task::End(_) => 0,
        }
    }
}

/// A partial sequence's state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct State {
    /// Served operators, bit `q` for operator `q`.
    pub mask: u64,
    /// Tools left.
    pub tools: usize,
    /// The last task, `None` at the start.
    pub last: Option<Task>,
}

/// Every reachable state (the start first, then in an order where predecessors come first),
/// with the predecessors of each.
#[derive(Clone, Debug)]
pub struct Graph {
    /// The states; `states[0]` is the start.
    pub states: Vec<State>,
    /// `preds[i]`: the states from which state `i`'s last task can follow.
    pub preds: Vec<Vec<usize>>,
    /// Operators in the mission.
    pub operators: usize,
    /// Stations in the mission.
    pub stations: usize,
    /// Tool capacity.
    pub capacity: usize,
    /// Tools on board at the start.
    pub tools_at_start: usize,
    /// For a graph of given handover orders ([`Graph::along`]): the operators that may be
    /// served next after each set served. `None`: every order (the whole graph).
    orders: Option<HashMap<u64, Vec<usize>>>,
}

/// The size of a mission's whole graph, counted in closed form without building it: every
/// `(mask, last, tools)` a sequence can reach, at most
///
/// ```text
/// states <= 1 + sum_{k=1..n} C(n,k) k C  +  sum_{k=0..n-1} C(n,k) m        (handovers, refills)
/// edges  <= sum_{k=1..n} C(n,k) k C ((k-1) + m + 1)  +  sum_{k=0..n-1} C(n,k) m k C
/// ```
///
/// (`n` operators, `m` stations, capacity `C`): what [`super::score`] weighs before it
/// allocates `states × samples` values.
pub fn graph_size(operators: usize, stations: usize, capacity: usize) -> (f64, f64) {
    let (n, m, c) = (operators as f64, stations as f64, capacity.max(1) as f64);
    let (mut states, mut edges) = (1.0, 0.0);
    let mut choose = 1.0; // C(n, k)
    for k in 0..=operators {
        let kf = k as f64;
        if k >= 1 {
            states += choose * kf * c;
            edges += choose * kf * c * ((kf - 1.0) + m + 1.0);
        }
        if k < operators {
            states += choose * m;
            edges += choose * m * kf.max(1.0) * c;
        }
        choose = choose * (n - kf) / (kf + 1.0);
    }
    (states, edges)
}

/// How many sequences the whole graph holds (saturating), counted over `(served, tools,
/// last was a refill)`: the count depends on how many operators are left, not which.
pub fn count_sequences(operators: usize, stations: usize, capacity: usize, tools: usize) -> u128 {
    let cap = capacity;
    // ways[k][t][r]: partial sequences with k served, t tools, last task a refill (r = 1).
    let mut ways = vec![vec![[0u128; 2]; cap + 1]; operators + 1];
    ways[0][tools.min(cap)][0] = 1;
    for k in 0..=operators {
        // Refills first (same k), then handovers (k + 1).
        for t in 0..cap {
            let w = ways[k][t][0];
            if w > 0 && k < operators {
                let add = w.saturating_mul(stations as u128);
                ways[k][cap][1] = ways[k][cap][1].saturating_add(add);
            }
        }
        if k == operators {
            break;
        }
        for t in 1..=cap {
            for r in 0..2 {
                let w = ways[k][t][r];
                if w > 0 {
                    let add = w.saturating_mul((operators - k) as u128);
                    ways[k + 1][t - 1][0] = ways[k + 1][t - 1][0].saturating_add(add);
                }
            }
        }
    }
    let done: u128 = ways[operators]
        .iter()
        .flat_map(|w| w.iter())
        .fold(0u128, |a, &w| a.saturating_add(w));
    done.saturating_mul(stations as u128)
}

impl Graph {
    /// The graph of a mission with `operators`, starting full.
    pub fn new(operators: usize, stations: usize, capacity: usize) -> Self {
        Graph::starting_with(operators, stations, capacity, capacity)
    }

    /// The graph starting with `tools` on board (the rest of a mission in flight).
    pub fn starting_with(operators: usize, stations: usize, capacity: usize, tools: usize) -> Self {
        Graph::build(operators, stations, capacity, tools, None)
    }

    /// The graph of the sequences that serve the operators in one of `orders` (each a
    /// permutation of `0..operators`), with every refill choice: a subgraph of the whole one,
    /// so its best sequence is a valid one and its value a lower bound on the mission's.
    /// Orders that are not permutations are skipped.
    pub fn along(
        operators: usize,
        stations: usize,
        capacity: usize,
        tools: usize,
        orders: &[Vec<usize>],
    ) -> Self {
        let mut next: HashMap<u64, Vec<usize>> = HashMap::new();
        for o in orders.iter().filter(|o| is_permutation(o, operators)) {
            let mut mask = 0u64;
            for &q in o {
                let e = next.entry(mask).or_default();
                if !e.contains(&q) {
                    e.push(q);
                }
                mask |= 1 << q;
            }
        }
        for v in next.values_mut() {
            v.sort_unstable();
        }
        Graph::build(operators, stations, capacity, tools, Some(next))
    }

    fn build(
        operators: usize,
        stations: usize,
        capacity: usize,
        tools: usize,
        orders: Option<HashMap<u64, Vec<usize>>>,
    ) -> Self {
        assert!(operators <= MAX_OPERATORS, "checked by validation");
        let start = State {
            mask: 0,
            tools: tools.min(capacity),
            last: None,
        };
        let mut g = Graph {
            states: Vec::new(),
            preds: Vec::new(),
            operators,
            stations,
            capacity,
            tools_at_start: start.tools,
            orders,
        };
        let mut index: HashMap<State, usize> = HashMap::from([(start, 0)]);
        let mut states = vec![start];
        let mut edges: Vec<(usize, usize)> = Vec::new();
        let mut i = 0;
        while i < states.len() {
            let s = states[i];
            for t in g.next_tasks(s) {
                if let Task::End(_) = t {
                    continue;
                }
                let n = apply(s, t, capacity);
                let j = *index.entry(n).or_insert_with(|| {
                    states.push(n);
                    states.len() - 1
                });
                edges.push((i, j));
            }
            i += 1;
        }
        // Order: by operators served, handover states before refill states of the same mask
        // (a refill state's predecessors are handover states of its mask).
        let mut order: Vec<usize> = (0..states.len()).collect();
        order.sort_by_key(|&k| {
            let s = &states[k];
            let kind = match s.last {
                None => 0,
                Some(Task::Handover(q)) => 1 + q,
                Some(Task::Refill(m)) => 1 + operators + m,
                Some(Task::End(_)) => unreachable!("end states are not stored"),
            };
            (
                s.mask.count_ones(),
                matches!(s.last, Some(Task::Refill(_))),
                s.mask,
                s.tools,
                kind,
            )
        });
        let mut rank = vec![0; states.len()];
        for (r, &k) in order.iter().enumerate() {
            rank[k] = r;
        }
        g.states = order.iter().map(|&k| states[k]).collect();
        let mut preds = vec![Vec::new(); states.len()];
        for (a, b) in edges {
            preds[rank[b]].push(rank[a]);
        }
        for p in &mut preds {
            p.sort_unstable();
            p.dedup();
        }
        g.preds = preds;
        g
    }

    /// [`Graph::along`] for mission `m`, starting with its tools.
    pub fn along_of(m: &Mission, orders: &[Vec<usize>]) -> Self {
        Graph::along(
            m.operators.len(),
            m.stations.len(),
            m.vehicle.capacity,
            m.vehicle.tools_at_start,
            orders,
        )
    }

    /// Whether this is the whole graph (every valid sequence), not [`Graph::along`] orders.
    pub fn is_whole(&self) -> bool {
        self.orders.is_none()
    }

    /// The tasks that may follow state `s` in this graph (see the module docs).
    pub fn next_tasks(&self, s: State) -> Vec<Task> {
        let mut v = next_tasks(s, self.operators, self.stations, self.capacity);
        if let Some(next) = &self.orders {
            let allowed = next.get(&s.mask);
            v.retain(|t| match t {
                Task::Handover(q) => allowed.is_some_and(|a| a.contains(q)),
                _ => true,
            });
        }
        v
    }

    /// The graph of a mission.
    pub fn of(m: &Mission) -> Self {
        Graph::starting_with(
            m.operators.len(),
            m.stations.len(),
            m.vehicle.capacity,
            m.vehicle.tools_at_start,
        )
    }

    /// Whether state `i` has served every operator.
    pub fn complete(&self, i: usize) -> bool {
        self.states[i].mask.count_ones() as usize == self.operators
    }

    /// The least dwell (samples) still needed after state `i`: the remaining handovers, the
    /// fewest refills that serve them, and the end (0).
    pub fn rest_dwell(&self, i: usize, n_han: usize, n_rs: usize) -> usize {
        let s = self.states[i];
        let left = self.operators - s.mask.count_ones() as usize;
        let refills = left.saturating_sub(s.tools).div_ceil(self.capacity);
        left * n_han + refills * n_rs
    }

    /// The number of valid sequences of mission `m` ([`count_sequences`], in closed form:
    /// nothing is built, whatever the site's size).
    pub fn sequences_of(m: &Mission) -> u128 {
        count_sequences(
            m.operators.len(),
            m.stations.len(),
            m.vehicle.capacity,
            m.vehicle.tools_at_start,
        )
    }

    /// How many sequences the graph holds (saturating), counted by DP over the states.
    pub fn count_sequences(&self) -> u128 {
        let mut paths = vec![0u128; self.states.len()];
        paths[0] = 1;
        for i in 1..self.states.len() {
            paths[i] = self.preds[i]
                .iter()
                .fold(0u128, |a, &j| a.saturating_add(paths[j]));
        }
        (0..self.states.len())
            .filter(|&i| self.complete(i))
            .fold(0u128, |a, i| {
                a.saturating_add(paths[i].saturating_mul(self.stations as u128))
            })
    }

    /// Every sequence of tasks from the start to the end, in a deterministic order.
    pub fn sequences(&self) -> Vec<Vec<Task>> {
        let mut out = Vec::new();
        let mut path = Vec::new();
        walk(self.states[0], self, &mut path, &mut out);
        out
    }
}

fn walk(s: State, g: &Graph, path: &mut Vec<Task>, out: &mut Vec<Vec<Task>>) {
    for t in g.next_tasks(s) {
        path.push(t);
        match t {
            Task::End(_) => out.push(path.clone()),
            _ => walk(apply(s, t, g.capacity), g, path, out),
        }
        path.pop();
    }
}

/// The operators a sequence serves, in its order: its handover order, as [`Graph::along`]
/// takes it.
pub fn handover_order(seq: impl IntoIterator<Item = Task>) -> Vec<usize> {
    seq.into_iter()
        .filter_map(|t| match t {
            Task::Handover(q) => Some(q),
            _ => None,
        })
        .collect()
}

/// Whether `o` is a permutation of `0..n`.
pub(crate) fn is_permutation(o: &[usize], n: usize) -> bool {
    let mut seen = vec![false; n];
    o.len() == n
        && o.iter()
            .all(|&q| q < n && !std::mem::replace(&mut seen[q], true))
}

/// The tasks that may follow state `s` in the whole graph (see the module docs).
pub fn next_tasks(s: State, operators: usize, stations: usize, capacity: usize) -> Vec<Task> {
    let mut v = Vec::new();
    if s.mask.count_ones() as usize == operators {
        v.extend((0..stations).map(Task::End));
        return v;
    }
    if s.tools > 0 {
        v.extend(
            (0..operators)
                .filter(|q| s.mask & (1 << q) == 0)
                .map(Task::Handover),
        );
    }
    if s.tools < capacity && !matches!(s.last, Some(Task::Refill(_))) {
        v.extend((0..stations).map(Task::Refill));
    }
    v
}

fn apply(s: State, t: Task, capacity: usize) -> State {
    match t {
        Task::Handover(q) => State {
            mask: s.mask | (1 << q),
            tools: s.tools - 1,
            last: Some(t),
        },
        Task::Refill(_) => State {
            mask: s.mask,
            tools: capacity,
            last: Some(t),
        },
        Task::End(_) => s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mockup_sequences_refill_between_the_handovers() {
        // Two operators, one station, capacity 1.
        let g = Graph::new(2, 1, 1);
        let seqs = g.sequences();
        assert_eq!(g.count_sequences(), 2);
        assert_eq!(
            seqs,
            vec![
                vec![
                    Task::Handover(0),
                    Task::Refill(0),
                    Task::Handover(1),
                    Task::End(0)
                ],
                vec![
                    Task::Handover(1),
                    Task::Refill(0),
                    Task::Handover(0),
                    Task::End(0)
                ],
            ]
        );
    }

    #[test]
    fn predecessors_come_first() {
        let g = Graph::new(4, 2, 2);
        for (i, p) in g.preds.iter().enumerate() {
            assert!(
                p.iter().all(|&j| j < i),
                "state {i} has a later predecessor"
            );
            assert!(i == 0 || !p.is_empty(), "state {i} is unreachable");
        }
        // Capacity 2 with 4 operators needs at least one refill in every sequence.
        assert_eq!(g.count_sequences(), g.sequences().len() as u128);
        for s in g.sequences() {
            let mut tools = 2;
            for t in &s {
                match t {
                    Task::Handover(_) => {
                        assert!(tools > 0);
                        tools -= 1;
                    }
                    Task::Refill(_) => tools = 2,
                    Task::End(_) => {}
                }
            }
            assert_eq!(
                s.iter().filter(|t| matches!(t, Task::Handover(_))).count(),
                4
            );
        }
    }

    #[test]
    fn the_closed_forms_match_the_built_graph() {
        for (n, st, cap) in [
            (1, 1, 1),
            (2, 1, 1),
            (3, 2, 2),
            (4, 2, 3),
            (5, 1, 2),
            (6, 2, 3),
        ] {
            for tools in 0..=cap {
                let g = Graph::starting_with(n, st, cap, tools);
                assert_eq!(count_sequences(n, st, cap, tools), g.count_sequences());
            }
            let g = Graph::new(n, st, cap);
            let (states, edges) = graph_size(n, st, cap);
            let built_edges: usize = g.preds.iter().map(Vec::len).sum();
            assert!(
                g.states.len() as f64 <= states,
                "{n} {st} {cap}: {} states",
                g.states.len()
            );
            assert!(
                built_edges as f64 <= edges,
                "{n} {st} {cap}: {built_edges} edges"
            );
            // An estimate, not a wild one.
            assert!(states <= 2.0 * g.states.len() as f64 + 4.0);
        }
    }

    #[test]
    fn a_graph_along_orders_holds_exactly_their_sequences() {
        let whole = Graph::new(4, 2, 2);
        let orders = vec![vec![2, 0, 3, 1], vec![0, 1, 2, 3], vec![9, 9, 9, 9]];
        let g = Graph::along(4, 2, 2, 2, &orders);
        assert!(!g.is_whole() && whole.is_whole());
        let all = whole.sequences();
        let some = g.sequences();
        assert_eq!(g.count_sequences(), some.len() as u128);
        assert!(some.iter().all(|s| all.contains(s)));
        for s in &all {
            let served: Vec<usize> = s
                .iter()
                .filter_map(|t| match t {
                    Task::Handover(q) => Some(*q),
                    _ => None,
                })
                .collect();
            assert_eq!(some.contains(s), orders[..2].contains(&served), "{s:?}");
        }
    }

    #[test]
    fn rest_dwell_counts_the_fewest_refills() {
        let g = Graph::new(3, 1, 2);
        // At the start: 3 handovers and one refill.
        assert_eq!(g.rest_dwell(0, 10, 7), 37);
    }
}
