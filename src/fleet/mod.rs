//! Flying a fleet (`docs/fleet.md`, "Flying" and "Covering"): one companion, one flight per
//! vehicle, and what is the fleet's own.
//!
//! ```text
//! fleet plan ─► one flight per vehicle (its link, executor, stream, safe state) ─┐
//!                  │  board: mission time 0, plans, positions, served, inboxes   │
//!                  └──────────────► owner: a vehicle left? hand its operators ◄──┘
//!                                   end: every flight's report, the fleet's flown score
//! ```
//!
//! Each vehicle flies its own mission (the operators the joint tour gave it) with the flight
//! executor as one vehicle does, seated on a shared [`Board`] ([`crate::flight::Seat`]): the
//! vehicles start the mission at one instant, each replan keeps `D` from the others' current
//! plans, and a predicted separation loss replans. The owner here watches the board: when a
//! vehicle leaves the mission (dropped, its link gone, a pilot, a refusal; it is in its safe
//! state or on its way there) its operators not yet served are handed to the others, each to
//! the one that can reach it soonest ([`hand_over`]), as site updates; where it stopped is
//! keep-out by `D` for every later plan. A flight that ends, fails or panics never stops the
//! others: each runs in a task of its own, under its own supervisor.
//!
//! Owns: the flights' tasks, the covering, the fleet's outcome. Refuses to own: flying
//! ([`crate::flight`]), planning ([`crate::traj`]), scoring ([`crate::spec`]).

use crate::coord::Enu;
use crate::flight::{self, Board, FlightReport, FlySettings, Phase, PlanSource, Seat};
use crate::mission::Fleet;
use crate::spec::{fleet_score, FleetScore};
use crate::traj::FleetPlan;
use std::fmt;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio_util::sync::CancellationToken;

/// How often the owner looks at the board, wall time.
const WATCH: Duration = Duration::from_millis(50);

/// How to fly a fleet.
#[derive(Clone, Debug)]
pub struct FleetSettings {
    /// Each vehicle's flight settings, in the fleet's order (its connection, its log's
    /// recorder, its faults in a demo).
    pub vehicles: Vec<FlySettings>,
    /// Hand a leaving vehicle's unserved operators to the others. Default true; false flies
    /// on with what each has (for comparisons).
    pub cover: bool,
}

/// An operator handed from a vehicle that left to another.
#[derive(Clone, Debug, PartialEq)]
pub struct Handed {
    /// The operator.
    pub operator: String,
    /// The vehicle that left.
    pub from: String,
    /// The vehicle that took them over (`None`: no vehicle was left to).
    pub to: Option<String>,
    /// Mission time of the hand-over, s.
    pub at: f64,
    /// Whether they were served in the end.
    pub served: bool,
    /// The vehicles it was handed to first that declined it (no plan of theirs serving it
    /// did better and kept clear).
    pub declined_by: Vec<String>,
}

/// How the fleet's flight went.
#[derive(Debug)]
pub struct FleetReport {
    /// The vehicles' names, in the fleet's order.
    pub names: Vec<String>,
    /// Each vehicle's flight, as one vehicle's `fly` reports it.
    pub flights: Vec<FlightReport>,
    /// The fleet's score of the flown paths (docs/semantics.md, "Fleets"), once every vehicle
    /// flew from mission time 0.
    pub flown: Option<FleetScore>,
    /// The least `|p_i - p_j| - D` flown, at the mission time, between the pair, over every
    /// position heard (not only the samples).
    pub closest: Option<(f64, f64, (usize, usize))>,
    /// The operators handed over.
    pub handed: Vec<Handed>,
    /// Operators no vehicle served, with who was to serve them last.
    pub unserved: Vec<(String, String)>,
    /// Each vehicle's phase at the end (done, left and why).
    pub phases: Vec<Phase>,
    /// The mission's sample time, s (the samples of `flown`).
    pub sample_time: f64,
}

impl FleetReport {
    /// Satisfied: the fleet's flown `rho > 0`.
    pub fn satisfied(&self) -> bool {
        self.flown.as_ref().is_some_and(|s| s.rho > 0.0)
    }
}

/// Flies fleet `f` with its plan `plan` (module docs), until every vehicle's flight ends or
/// `cancel` is cancelled (each flight then ends in its safe state).
pub async fn fly(
    f: &Fleet,
    plan: &FleetPlan,
    s: FleetSettings,
    cancel: CancellationToken,
) -> FleetReport {
    let site = f.site();
    let names: Vec<(String, Vec<String>)> = plan
        .tour
        .vehicles
        .iter()
        .map(|v| {
            let ops = v.mission.operators.iter().map(|o| o.name.clone()).collect();
            (v.name.clone(), ops)
        })
        .collect();
    let board = Arc::new(Mutex::new(Board::new(
        &names,
        f.separation,
        site.timing.sample_time,
    )));
    let mut tasks = Vec::new();
    for (v, mut fs) in s.vehicles.into_iter().enumerate() {
        fs.crew = Some(Seat::new(board.clone(), v));
        // A vehicle whose link comes back late has lost the fleet's clock: it leaves.
        fs.resume = false;
        let mut m = plan.tour.vehicles[v].mission.clone();
        m.traffic.clear();
        let source = PlanSource::Given(Box::new(plan.plans[v].clone()));
        let cancel = cancel.clone();
        tasks.push(tokio::spawn(async move {
            flight::fly(&m, source, fs, cancel).await
        }));
    }
    let mut handed: Vec<Handed> = Vec::new();
    let mut covered = vec![false; tasks.len()];
    // Each operator handed over: the vehicles that had it (left with it, or declined it).
    let mut tried: std::collections::HashMap<String, Vec<usize>> = Default::default();
    loop {
        let running = tasks.iter().filter(|t| !t.is_finished()).count();
        {
            let mut b = board.lock().unwrap_or_else(|e| e.into_inner());
            // A flight that ended without saying so (it failed before its seat knew).
            for (i, t) in tasks.iter().enumerate() {
                if t.is_finished() && b.active(i) {
                    b.leave(i, None, "its flight ended");
                }
            }
            for (i, done) in covered.iter_mut().enumerate() {
                if *done || !matches!(b.members[i].phase, Phase::Left { .. }) {
                    continue;
                }
                *done = true;
                if s.cover {
                    for h in hand_over(&mut b, i, f) {
                        tried.entry(h.operator.clone()).or_default().push(i);
                        handed.push(h);
                    }
                }
            }
            // An operator declined goes to the next vehicle that has not had it.
            for v in 0..b.members.len() {
                for op in std::mem::take(&mut b.members[v].declined) {
                    let Some(h) = handed.iter().rposition(|h| h.operator == op) else {
                        continue;
                    };
                    let had = tried.entry(op.clone()).or_default();
                    had.push(v);
                    let had = had.clone();
                    let at = b.members[v].at.map_or(handed[h].at, |a| a.0);
                    let from = handed[h].from.clone();
                    let mut again = hand_to_soonest(&mut b, op, &from, at, &had, f);
                    again.declined_by = handed[h].declined_by.clone();
                    again.declined_by.push(b.members[v].name.clone());
                    handed[h] = again;
                }
            }
        }
        if running == 0 {
            break;
        }
        tokio::time::sleep(WATCH).await;
    }
    let mut flights = Vec::new();
    for t in tasks {
        flights.push(match t.await {
            Ok(r) => r,
            Err(e) => panic_report(f, &e.to_string()),
        });
    }
    let b = board.lock().unwrap_or_else(|e| e.into_inner());
    let served: Vec<&String> = b.members.iter().flat_map(|m| &m.served).collect();
    for h in &mut handed {
        h.served = served.contains(&&h.operator);
    }
    let unserved = b
        .members
        .iter()
        .flat_map(|m| {
            m.operators
                .iter()
                .filter(|o| !served.contains(o))
                .map(|o| (o.clone(), m.name.clone()))
        })
        .collect();
    let n = site.timing.n;
    let dt = site.timing.sample_time;
    let flew = b.members.iter().all(|m| !m.trace.is_empty());
    let paths: Vec<Vec<Enu>> = b.members.iter().map(|m| on_grid(&m.trace, n, dt)).collect();
    let ps: Vec<&[Enu]> = paths.iter().map(|p| p.as_slice()).collect();
    let flown = flew.then(|| fleet_score(f, &ps).ok()).flatten();
    FleetReport {
        names: b.members.iter().map(|m| m.name.clone()).collect(),
        flights,
        flown,
        closest: closest(&b.members, f.separation),
        handed,
        unserved,
        phases: b.members.iter().map(|m| m.phase.clone()).collect(),
        sample_time: dt,
    }
}

/// A flight whose task ended abnormally (its supervisor catches the flight's own panics;
/// this is the backstop).
fn panic_report(f: &Fleet, why: &str) -> FlightReport {
    let mut r = FlightReport::refused(f.site().clone(), String::new(), why);
    r.panic = Some(why.to_string());
    r
}

/// Hands the operators vehicle `gone` has not served to the vehicles still flying, each to
/// the one that reaches it soonest ([`soonest`]); every operator handed counts as one more
/// task left to its vehicle. Returns what was handed (to nobody when no vehicle flies on).
pub fn hand_over(b: &mut Board, gone: usize, f: &Fleet) -> Vec<Handed> {
    let m = &b.members[gone];
    let from = m.name.clone();
    let at = m.at.map_or(0.0, |a| a.0);
    let left: Vec<String> = m
        .operators
        .iter()
        .filter(|o| !m.served.contains(o))
        .cloned()
        .collect();
    left.into_iter()
        .map(|op| hand_to_soonest(b, op, &from, at, &[gone], f))
        .collect()
}

/// Hands `op` (of vehicle `from`, at mission time `at`) to the vehicle still flying, not in
/// `tried`, that reaches it soonest; to nobody when there is none.
fn hand_to_soonest(
    b: &mut Board,
    op: String,
    from: &str,
    at: f64,
    tried: &[usize],
    f: &Fleet,
) -> Handed {
    let to = soonest(b, &op, tried, f).map(|v| {
        b.hand(&op, v);
        b.members[v].name.clone()
    });
    Handed {
        operator: op,
        from: from.to_string(),
        to,
        at,
        served: false,
        declined_by: Vec::new(),
    }
}

/// The vehicle flying the mission, not in `tried`, that reaches operator `op` soonest: the
/// least
///
/// ```text
/// |p_v - h_q| / vmax_v + (tasks left to v) · dwell
/// ```
///
/// with `p_v` where `v` is, `h_q` the middle of the operator's handover box and `dwell` the
/// handover dwell.
pub fn soonest(b: &Board, op: &str, tried: &[usize], f: &Fleet) -> Option<usize> {
    let site = f.site();
    let dwell = site.timing.handover_time;
    let h = site.operators.iter().find(|o| o.name == op)?;
    let target = h.handover.center();
    (0..b.members.len())
        .filter(|v| !tried.contains(v) && b.members[*v].phase == Phase::Flying)
        .filter_map(|v| {
            let mv = &b.members[v];
            let p = mv.at?.1;
            let vmax = f.vehicles[v].mission.vehicle.max_velocity[0].max(0.1);
            let tasks = mv.operators.len().saturating_sub(mv.served.len());
            Some((v, (p - target).norm() / vmax + tasks as f64 * dwell))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(v, _)| v)
}

/// Positions `(t, p)` at mission samples `0..=n` (every `dt`), each [`position_at`] its time;
/// empty for an empty trace.
pub fn on_grid(trace: &[(f64, Enu)], n: usize, dt: f64) -> Vec<Enu> {
    (0..=n)
        .map_while(|k| position_at(trace, k as f64 * dt))
        .collect()
}

/// The position on `trace` (positions heard, `(t, p)` in time order) at time `t`: linear
/// between the two heard around it, the first before it, the last after it (a vehicle that
/// left holds); `None` for an empty trace.
fn position_at(trace: &[(f64, Enu)], t: f64) -> Option<Enu> {
    let j = trace.partition_point(|x| x.0 <= t);
    match (j.checked_sub(1).map(|i| trace[i]), trace.get(j)) {
        (Some((t0, p0)), Some(&(t1, p1))) if t1 > t0 => {
            Some(p0 + (p1 - p0) * ((t - t0) / (t1 - t0)))
        }
        (Some((_, p0)), _) => Some(p0),
        (None, Some(&(_, p1))) => Some(p1),
        (None, None) => None,
    }
}

/// The least `|p_i(t) - p_j(t)| - D` over every position heard, each vehicle's position at
/// another's time taken on its own trace ([`position_at`]), with its time and pair.
fn closest(ms: &[flight::Member], d: f64) -> Option<(f64, f64, (usize, usize))> {
    let mut worst: Option<(f64, f64, (usize, usize))> = None;
    for i in 0..ms.len() {
        for j in i + 1..ms.len() {
            for &(t, _) in ms[i].trace.iter().chain(&ms[j].trace) {
                let (Some(a), Some(b)) =
                    (position_at(&ms[i].trace, t), position_at(&ms[j].trace, t))
                else {
                    continue;
                };
                let s = (a - b).norm() - d;
                if worst.is_none_or(|w| s < w.0) {
                    worst = Some((s, t, (i, j)));
                }
            }
        }
    }
    worst
}

impl fmt::Display for FleetReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (name, r) in self.names.iter().zip(&self.flights) {
            writeln!(f, "── {name} ──")?;
            writeln!(f, "{r}")?;
        }
        writeln!(f, "── the fleet ──")?;
        for (name, p) in self.names.iter().zip(&self.phases) {
            let what = match p {
                Phase::Done => "flew the mission to its end".to_string(),
                Phase::Left { at, why } => format!(
                    "left the mission{}: {why}",
                    at.map(|p| format!(" at ({:.2}, {:.2}, {:.2})", p.x, p.y, p.z))
                        .unwrap_or_default()
                ),
                other => format!("ended {other:?}"),
            };
            writeln!(f, "{name}: {what}")?;
        }
        for h in &self.handed {
            match &h.to {
                Some(to) => writeln!(
                    f,
                    "handed over at {:.2} s: {} from {} to {to}{}; {}",
                    h.at,
                    h.operator,
                    h.from,
                    declined(&h.declined_by),
                    if h.served { "served" } else { "not served" }
                )?,
                None => writeln!(
                    f,
                    "not handed over: {} of {}: no vehicle flying on could take them{}",
                    h.operator,
                    h.from,
                    declined(&h.declined_by)
                )?,
            }
        }
        if !self.unserved.is_empty() {
            let each: Vec<String> = self
                .unserved
                .iter()
                .map(|(o, v)| format!("{o} ({v})"))
                .collect();
            writeln!(f, "not served: {}", each.join(", "))?;
        }
        if let Some((s, t, (i, j))) = self.closest {
            writeln!(
                f,
                "separation: closest {:.3} m beyond D, {} and {} at {t:.2} s{}",
                s,
                self.names[i],
                self.names[j],
                if s < 0.0 { " (LOST)" } else { "" }
            )?;
        }
        match &self.flown {
            Some(sc) => write!(f, "{}", sc.flown_line(&self.names, self.sample_time)),
            None => write!(f, "fleet flown: not every vehicle flew the mission"),
        }
    }
}

/// `", declined by A, B"`, or nothing.
fn declined(by: &[String]) -> String {
    if by.is_empty() {
        String::new()
    } else {
        format!(", declined by {}", by.join(", "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_leaving_vehicles_workers_go_to_the_one_that_reaches_them_soonest_and_not_back() {
        let f =
            crate::mission::load_fleet(std::path::Path::new("missions/fleet/substation-crew.toml"))
                .unwrap();
        let names: Vec<(String, Vec<String>)> = vec![
            ("uav1".into(), vec![]),
            ("uav2".into(), vec!["west-base".into()]),
            ("uav3".into(), vec![]),
        ];
        let mut b = Board::new(&names, f.separation, 0.05);
        let west = f
            .site()
            .operators
            .iter()
            .find(|o| o.name == "west-base")
            .unwrap()
            .handover
            .center();
        // uav1 is 1 m from west-base's box, uav3 8 m: uav1 reaches it first.
        for (v, d) in [(0, 1.0), (2, 8.0)] {
            b.members[v].phase = Phase::Flying;
            b.members[v].at = Some((5.0, west + Enu::new(d, 0.0, 0.0), Enu::default()));
        }
        b.members[1].phase = Phase::Left {
            at: None,
            why: "dropped".into(),
        };
        let h = hand_over(&mut b, 1, &f);
        assert_eq!(h.len(), 1);
        assert_eq!(h[0].to.as_deref(), Some("uav1"));
        assert_eq!(b.members[0].inbox.len(), 1);
        // uav1 declines: the next is uav3, and none after it.
        assert_eq!(soonest(&b, "west-base", &[1, 0], &f), Some(2));
        assert_eq!(soonest(&b, "west-base", &[1, 0, 2], &f), None);
        // Tasks left count: uav1 with three workers still to serve is no longer first.
        b.members[0].operators = vec!["a".into(), "b".into(), "c".into()];
        assert_eq!(soonest(&b, "west-base", &[1], &f), Some(2));
    }

    #[test]
    fn positions_on_the_grid_interpolate_and_hold_at_both_ends() {
        let tr = vec![
            (0.05, Enu::new(0.0, 0.0, 1.0)),
            (0.15, Enu::new(1.0, 0.0, 1.0)),
            (0.25, Enu::new(1.0, 1.0, 1.0)),
        ];
        let g = on_grid(&tr, 4, 0.1);
        assert_eq!(g.len(), 5);
        assert_eq!(g[0], Enu::new(0.0, 0.0, 1.0), "before the first: the first");
        assert!((g[1] - Enu::new(0.5, 0.0, 1.0)).norm() < 1e-9);
        assert!((g[2] - Enu::new(1.0, 0.5, 1.0)).norm() < 1e-9);
        assert_eq!(g[4], Enu::new(1.0, 1.0, 1.0), "after the last: held");
    }
}
