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
//! valid sequence of the semantics page.

use crate::mission::Mission;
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

/// The most operators the exact mission DP handles (its state count grows as `2^n`).
pub const MAX_OPERATORS: usize = 16;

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
}

impl Graph {
    /// The graph of a mission with `operators <= MAX_OPERATORS`, starting full.
    pub fn new(operators: usize, stations: usize, capacity: usize) -> Self {
        Graph::starting_with(operators, stations, capacity, capacity)
    }

    /// The graph starting with `tools` on board (the rest of a mission in flight).
    pub fn starting_with(operators: usize, stations: usize, capacity: usize, tools: usize) -> Self {
        assert!(operators <= MAX_OPERATORS, "checked by the caller");
        let start = State {
            mask: 0,
            tools: tools.min(capacity),
            last: None,
        };
        let mut index: HashMap<State, usize> = HashMap::from([(start, 0)]);
        let mut states = vec![start];
        let mut edges: Vec<(usize, usize)> = Vec::new();
        let mut i = 0;
        while i < states.len() {
            let s = states[i];
            for t in next_tasks(s, operators, stations, capacity) {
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
        let sorted: Vec<State> = order.iter().map(|&k| states[k]).collect();
        let mut preds = vec![Vec::new(); states.len()];
        for (a, b) in edges {
            preds[rank[b]].push(rank[a]);
        }
        for p in &mut preds {
            p.sort_unstable();
            p.dedup();
        }
        Graph {
            states: sorted,
            preds,
            operators,
            stations,
            capacity,
            tools_at_start: start.tools,
        }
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
    for t in next_tasks(s, g.operators, g.stations, g.capacity) {
        path.push(t);
        match t {
            Task::End(_) => out.push(path.clone()),
            _ => walk(apply(s, t, g.capacity), g, path, out),
        }
        path.pop();
    }
}

/// The tasks that may follow state `s` (see the module docs).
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
    fn rest_dwell_counts_the_fewest_refills() {
        let g = Graph::new(3, 1, 2);
        // At the start: 3 handovers and one refill.
        assert_eq!(g.rest_dwell(0, 10, 7), 37);
    }
}
