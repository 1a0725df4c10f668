//! The fixed branches of the exact robustness on an iterate (`docs/planner.md`, "The method"):
//! which start sample every task of the sequence has, which sample and box of its approach
//! window a handover is held to, and which face of every keep-out box each sample stays
//! outside of. With them fixed, every robustness term is an affine margin row ([`margins`]).

use super::problem::Margin;
use crate::coord::Enu;
use crate::mission::{Box3, Mission};
use crate::spec::{self, Scheduled, Task, Trajectory};

/// The fixed branches of the exact robustness on an iterate.
pub(super) struct Branches {
    pub(super) schedule: Vec<Scheduled>,
    /// Per handover of the schedule: `(sample, approach box)`.
    pub(super) approach: Vec<Option<(usize, usize)>>,
}

pub(super) fn branches(m: &Mission, traj: &Trajectory, seq: &[Task]) -> Branches {
    // The DP on the iterate, restricted to the tour's sequence: the schedule of the formula
    // of that sequence. The mission DP maximizes over sequences; the tour's is the one the
    // iterate was built for.
    let score = spec::score_earliest(m, &traj.p, &[spec::handover_order(seq.iter().copied())]).ok();
    let schedule = match score {
        Some(sc) if sc.schedule.iter().map(|t| t.task).eq(seq.iter().copied()) => sc.schedule,
        _ => schedule_along(m, traj, seq),
    };
    let leads = default_leads(m, &schedule);
    branches_at(m, &traj.p, schedule, &leads)
}

/// The default lead of every task's approach ([`crossing`]; 0 for tasks without one).
pub(super) fn default_leads(m: &Mission, schedule: &[Scheduled]) -> Vec<usize> {
    schedule
        .iter()
        .map(|t| match t.task {
            Task::Handover(q) if !m.operators[q].approach.is_empty() => crossing(m, q),
            _ => 0,
        })
        .collect()
}

/// The branches of a given schedule: the approach sample and box of every handover with the
/// largest robustness on the iterate `p`, at least `leads[i]` samples before its start.
pub(super) fn branches_at(
    m: &Mission,
    p: &[Enu],
    schedule: Vec<Scheduled>,
    leads: &[usize],
) -> Branches {
    let approach = schedule
        .iter()
        .zip(leads)
        .map(|(t, lead)| match t.task {
            Task::Handover(q) if !m.operators[q].approach.is_empty() => {
                let last = p.len().saturating_sub(1);
                let lo = t.start.saturating_sub(m.timing.n_app).min(last);
                let hi = t.start.saturating_sub(*lead).max(lo).min(last);
                let mut best = (f64::NEG_INFINITY, hi, 0);
                for (k, x) in p.iter().enumerate().take(hi + 1).skip(lo) {
                    for (d, a) in m.operators[q].approach.iter().enumerate() {
                        let r = a.region.robustness(*x);
                        if r > best.0 {
                            best = (r, k, d);
                        }
                    }
                }
                Some((best.1, best.2))
            }
            _ => None,
        })
        .collect();
    Branches { schedule, approach }
}

/// Samples an approach sample is kept ahead of its handover's start by default (the schedule
/// search moves it): half the rest-to-rest
/// time from the nearest approach box's centre to the handover box's, at most the window.
/// An approach box touches its handover box, so an approach at the start sample itself pins
/// both boxes to their shared face (robustness 0 at best).
fn crossing(m: &Mission, q: usize) -> usize {
    let o = &m.operators[q];
    let h = o.handover.center();
    let d = o
        .approach
        .iter()
        .map(|a| a.region.center() - h)
        .min_by(|a, b| a.norm().total_cmp(&b.norm()))
        .map(|d| d.to_array())
        .unwrap_or_default();
    let (vmax, amax) = (m.vehicle.max_velocity, m.vehicle.max_acceleration);
    let t = (0..3)
        .map(|j| crate::mission::rest_to_rest_time(d[j], vmax[j], amax[j]))
        .fold(0.0, f64::max);
    // Rounded down: the window on a grid `c` times finer then contains this one's (the
    // schedule search's coarse grid hands its approach samples on).
    let k = (0.5 * t / m.timing.sample_time + 1e-9).floor() as usize;
    k.clamp(1, m.timing.n_app.max(1))
}

/// Start samples for a fixed sequence, greedily: each task at the first start after the
/// previous one's dwell that maximizes its own value.
fn schedule_along(m: &Mission, traj: &Trajectory, seq: &[Task]) -> Vec<Scheduled> {
    let n = m.timing.n;
    let mut at = 0;
    let mut out = Vec::new();
    for (i, t) in seq.iter().enumerate() {
        let rest: usize = seq[i + 1..].iter().map(|t| t.dwell(m)).sum();
        let dwell = t.dwell(m);
        let last = n.saturating_sub(rest + dwell).max(at);
        let boxed = t.region(m);
        let value = |s: usize| {
            (s..=(s + dwell).min(n))
                .map(|k| boxed.robustness(traj.p[k]))
                .fold(f64::INFINITY, f64::min)
        };
        let (mut best, mut start) = (f64::NEG_INFINITY, at);
        for s in at..=last.min(n) {
            let v = value(s);
            if v > best {
                best = v;
                start = s;
            }
        }
        if let Task::End(_) = t {
            start = n;
        }
        // A sequence longer than the samples left (a best effort) ends its starts at `T_N`.
        let start = start.min(n);
        out.push(Scheduled {
            task: *t,
            start,
            value: best,
        });
        at = (start + dwell).min(n);
    }
    out
}

/// Every margin row of the fixed branches on the iterate `p`: the safety rows first (their
/// count is returned), then the tasks'; also the face choices (to see when they stop
/// changing).
pub(super) fn margins(m: &Mission, p: &[Enu], br: &Branches) -> Rows {
    let n = m.timing.n;
    let mut rows = Vec::new();
    let push = |k: usize, b: &Box3, rows: &mut Vec<Margin>| {
        for (c, d) in b.faces() {
            rows.push(Margin { k, c, d });
        }
    };
    for k in 0..=n {
        push(k, &m.workspace, &mut rows);
    }
    let keep_out: Vec<Box3> = m.keep_out().into_iter().map(|(_, b)| b).collect();
    let mut faces = Vec::with_capacity((n + 1) * keep_out.len());
    for (k, p) in p.iter().enumerate() {
        for b in &keep_out {
            let f = b.faces();
            let (i, _) = f
                .iter()
                .enumerate()
                .map(|(i, (c, d))| (i, -(c.x * p.x + c.y * p.y + c.z * p.z + d)))
                .fold((0, f64::NEG_INFINITY), |a, x| if x.1 > a.1 { x } else { a });
            faces.push(i as u8);
            rows.push(Margin {
                k,
                c: f[i].0 * -1.0,
                d: -f[i].1,
            });
        }
    }
    // Another vehicle's path, linearized about the iterate: `n · (p_k - q_k) - D` with `n` the
    // unit vector from `q_k` to the iterate's `p_k`, below `|p_k - q_k| - D` everywhere (an
    // inner approximation, as a face is).
    for o in &m.traffic {
        for (k, x) in p.iter().enumerate() {
            let q = o.at(k);
            let d = *x - q;
            let c = if d.norm() > 1e-9 {
                d * (1.0 / d.norm())
            } else {
                Enu::new(0.0, 0.0, 1.0)
            };
            rows.push(Margin {
                k,
                c,
                d: -(c.x * q.x + c.y * q.y + c.z * q.z) - o.separation,
            });
        }
    }
    let safety = rows.len();
    let mut tasks = Vec::with_capacity(br.schedule.len());
    for (t, app) in br.schedule.iter().zip(&br.approach) {
        let first = rows.len();
        let b = t.task.region(m);
        let until = match t.task {
            Task::End(_) => n,
            _ => (t.start + t.task.dwell(m)).min(n),
        };
        let from = if let Task::End(_) = t.task {
            n
        } else {
            t.start
        };
        for k in from..=until {
            push(k, &b, &mut rows);
        }
        if let (Some((k, d)), Task::Handover(q)) = (app, t.task) {
            push(*k, &m.operators[q].approach[*d].region, &mut rows);
        }
        tasks.push(first..rows.len());
    }
    Rows {
        rows,
        safety,
        tasks,
        faces,
    }
}

/// The rows of one QP of fixed branches ([`margins`]).
pub(super) struct Rows {
    /// Every margin row: safety first, then the tasks'.
    pub rows: Vec<Margin>,
    /// The safety rows are `rows[..safety]`.
    pub safety: usize,
    /// Each task's rows, in the sequence's order.
    pub tasks: Vec<std::ops::Range<usize>>,
    /// The keep-out face chosen at every sample, per keep-out box (the branches' signature).
    pub faces: Vec<u8>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn branches_of_a_sequence_longer_than_the_samples_left_stay_in_the_horizon() {
        // The mock-up's last 3 s with nothing served (a best-effort replan's rest): two 3 s
        // handovers and a refill cannot fit. The schedule read along the sequence ends at
        // T_N, and every margin row is on a sample of the trajectory.
        let full = crate::mission::parse(include_str!("../../missions/mockup.toml"), "mockup.toml")
            .unwrap();
        let k0 = full.timing.n - 60;
        let m = full.remaining(k0, full.vehicle.start, Enu::default(), &[false, false], 1);
        let n = m.timing.n;
        let p: Vec<Enu> = vec![m.vehicle.start; n + 1];
        let traj = Trajectory {
            dt: m.timing.sample_time,
            p: p.clone(),
            v: vec![Enu::default(); n + 1],
            a: vec![Enu::default(); n],
        };
        let seq = [
            Task::Handover(0),
            Task::Refill(0),
            Task::Handover(1),
            Task::End(0),
        ];
        let schedule = schedule_along(&m, &traj, &seq);
        assert!(schedule.iter().all(|t| t.start <= n), "{schedule:?}");
        let leads = default_leads(&m, &schedule);
        let br = branches_at(&m, &p, schedule, &leads);
        let rows = margins(&m, &p, &br);
        assert!(rows.rows.iter().all(|r| r.k <= n));
        for r in &rows.rows {
            assert!(r.at(&p).is_finite());
        }
    }
}
