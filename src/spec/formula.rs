//! The mission as an STL formula, in the text syntax a person can read.
//!
//! ```text
//! safety   = always[0,T_N](in_box(p, WS) and not in_box(p, O_1) and ...)
//! handover = always[0,T_han](in_box(p, H_q)) and once[0,T_app](in_box(p, A_q1) or ...)
//! refill   = always[0,T_rs](in_box(p, R_m))
//! end      = always(in_box(p, R_m))                          to the end of the trace
//! sequence = eventually[0,T_N](t_1 and eventually[d_1,T_N](t_2 and ... eventually[d_L,T_N](end)))
//! mission  = safety and (sequence_1 or sequence_2 or ...)
//! ```
//!
//! `d_i` is task `i`'s dwell. Evaluated with the strict end-of-trace convention
//! ([`crate::stl::Convention::Strict`]) a dwell that does not fit before `T_N` is `-inf`, so
//! the `eventually` windows need no tighter bounds; the value equals the DP of
//! [`super::online`] (a test checks it).

use super::tasks::{Graph, Task};
use crate::mission::{Box3, Mission};
use crate::stl::Formula;

fn in_box(b: &Box3) -> Formula {
    Formula::in_box("p", b.min.to_array(), b.max.to_array(), b.yaw)
}

/// `always[0,T_N](ws and not obstacles and not bodies and not behind)`.
pub fn safety(m: &Mission) -> Formula {
    let mut parts = vec![in_box(&m.workspace)];
    parts.extend(m.keep_out().iter().map(|(_, b)| !in_box(b)));
    Formula::And(parts).always(0.0, m.timing.horizon)
}

/// The formula of one task, holding at its start.
pub fn task(m: &Mission, t: Task) -> Formula {
    let tm = &m.timing;
    match t {
        Task::Handover(q) => {
            let op = &m.operators[q];
            let dwell = in_box(&op.handover).always(0.0, tm.handover_time);
            if op.approach.is_empty() {
                return dwell;
            }
            let mut boxes: Vec<Formula> = op.approach.iter().map(|a| in_box(&a.region)).collect();
            let any = if boxes.len() == 1 {
                boxes.pop().expect("one box")
            } else {
                Formula::Or(boxes)
            };
            Formula::And(vec![
                dwell,
                Formula::Once(
                    crate::stl::Interval::new(0.0, tm.approach_window),
                    Box::new(any),
                ),
            ])
        }
        Task::Refill(s) => in_box(&m.stations[s].region).always(0.0, tm.refill_time),
        Task::End(s) => Formula::Always(None, Box::new(in_box(&m.stations[s].region))),
    }
}

/// `eventually[0,T_N](t_1 and eventually[d_1,T_N](t_2 and ...))` for one sequence.
pub fn sequence(m: &Mission, seq: &[Task]) -> Formula {
    let horizon = m.timing.horizon;
    let ts = m.timing.sample_time;
    let mut inner: Option<Formula> = None;
    for (i, t) in seq.iter().enumerate().rev() {
        let here = task(m, *t);
        let body = match inner.take() {
            None => here,
            Some(rest) => Formula::And(vec![here, rest]),
        };
        let lo = if i == 0 {
            0.0
        } else {
            seq[i - 1].dwell(m) as f64 * ts
        };
        inner = Some(body.eventually(lo, horizon));
    }
    inner.expect("a sequence has at least its end")
}

/// The whole mission formula, written out for every valid sequence. Returns `None` when there
/// are more than `max_sequences` of them.
pub fn mission(m: &Mission, max_sequences: usize) -> Option<Formula> {
    if Graph::sequences_of(m) > max_sequences as u128 {
        return None;
    }
    let seqs = Graph::of(m).sequences();
    let mut alts: Vec<Formula> = seqs.iter().map(|s| sequence(m, s)).collect();
    let tasks = if alts.len() == 1 {
        alts.pop().expect("one sequence")
    } else {
        Formula::Or(alts)
    };
    Some(Formula::And(vec![safety(m), tasks]))
}

/// `safety and sequence(seq)`: the mission formula restricted to one sequence.
pub fn mission_for(m: &Mission, seq: &[Task]) -> Formula {
    Formula::And(vec![safety(m), sequence(m, seq)])
}
