//! From a mission to a tour problem and back: the cost of every move on the site, and the
//! legs (paths) of the chosen tour.

use super::paths::{Path, Planner, DEFAULT_CLEARANCE};
use super::{solve, Problem, Stop, Tour, TourError, TourSettings};
use crate::coord::Enu;
use crate::mission::Mission;
use serde_json::json;
use std::fmt;

/// What a tour minimizes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Cost {
    /// Flight time: rest-to-rest legs along obstacle-free paths, entering every handover
    /// through an approach box.
    #[default]
    Time,
    /// The seed's Eq. 4: straight-line distance between box centres (the start point for the
    /// depot).
    Distance,
}

impl Cost {
    /// `"time"` or `"distance"`.
    pub fn name(self) -> &'static str {
        match self {
            Cost::Time => "time",
            Cost::Distance => "distance",
        }
    }
}

/// One move of a tour: to a stop, along a path (through an approach box before a handover).
#[derive(Clone, Debug, PartialEq)]
pub struct Leg {
    /// Where it goes.
    pub to: Stop,
    /// The points flown through, from the previous stop's point to this stop's.
    pub points: Vec<Enu>,
    /// The approach box passed (index into the operator's approach boxes).
    pub approach: Option<usize>,
    /// Index in `points` of the approach point, when there is one.
    pub approach_at: Option<usize>,
    /// Length, metres.
    pub length: f64,
    /// Rest-to-rest time along the path, seconds.
    pub time: f64,
}

/// A tour on a site, with its legs and the time check.
#[derive(Clone, Debug, PartialEq)]
pub struct SiteTour {
    /// The mission's name.
    pub mission: String,
    /// The solved tour (its cost is in the chosen model).
    pub tour: Tour,
    /// The cost model.
    pub cost: Cost,
    /// The legs, one per stop.
    pub legs: Vec<Leg>,
    /// Each stop's dwell, seconds (the end's is 0).
    pub dwells: Vec<f64>,
    /// Legs plus dwells, seconds.
    pub total_time: f64,
    /// The mission horizon, seconds.
    pub horizon: f64,
    /// Names of the stops.
    names: Vec<(String, String)>,
    /// The boxes no path from the start enters, each a sentence: the tour flies to the
    /// nearest point that one reaches instead.
    pub unreachable: Vec<String>,
}

/// Why a site has no tour.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SiteError {
    /// Two points with no obstacle-free path between them.
    #[error("no obstacle-free path from {from} to {to} keeps {clearance} m of clearance")]
    Unreachable {
        /// From.
        from: String,
        /// To.
        to: String,
        /// The clearance used.
        clearance: f64,
    },
    /// The tour problem failed.
    #[error(transparent)]
    Tour(#[from] TourError),
}

impl SiteTour {
    /// Whether legs and dwells fit in the horizon.
    pub fn fits(&self) -> bool {
        self.total_time <= self.horizon + 1e-9
    }

    /// The stops as `(kind, name)`.
    pub fn names(&self) -> &[(String, String)] {
        &self.names
    }

    /// One JSON object: `sequence`, `cost`, `cost_model`, `optimal`, `lower_bound`, `gap`,
    /// `total_time`, `horizon`, `fits`, `legs`.
    pub fn to_json(&self) -> serde_json::Value {
        let seq: Vec<_> = self
            .names
            .iter()
            .map(|(k, n)| json!({"kind": k, "name": n}))
            .collect();
        let legs: Vec<_> = self
            .legs
            .iter()
            .zip(&self.names)
            .zip(&self.dwells)
            .map(|((l, (k, n)), d)| json!({"kind": k, "name": n, "length": l.length, "time": l.time, "dwell": d, "waypoints": l.points.len().saturating_sub(2)}))
            .collect();
        json!({
            "mission": self.mission,
            "sequence": seq,
            "cost": self.tour.cost,
            "cost_model": self.cost.name(),
            "optimal": self.tour.optimal,
            "lower_bound": self.tour.lower_bound,
            "gap": self.tour.gap(),
            "total_time": self.total_time,
            "horizon": self.horizon,
            "fits": self.fits(),
            "legs": legs,
        })
    }
}

/// The points of the site: the depot, each operator's handover point and approach points,
/// each station's point (box centres). A box that no path from the depot enters is stood in for
/// by the reachable point nearest to it ([`Planner::nearest_reachable`]), and said so.
struct Points {
    depot: Enu,
    handover: Vec<Enu>,
    approach: Vec<Vec<Enu>>,
    station: Vec<Enu>,
    /// One line per box stood in for.
    unreachable: Vec<String>,
}

impl Points {
    fn of(m: &Mission, planner: &Planner, clearance: f64) -> Self {
        let depot = m.vehicle.start;
        let mut unreachable = Vec::new();
        let mut point = |b: &crate::mission::Box3, what: String| {
            let c = b.center();
            match planner.nearest_reachable(depot, b) {
                Some(p) if p != c => {
                    unreachable.push(format!(
                        "no path from the start enters {what} with {clearance} m of clearance \
                         from every keep-out region: the tour flies to the nearest point one \
                         reaches, {:.2} m from it, and the plan comes as close as its safety \
                         margin allows",
                        -b.robustness(p)
                    ));
                    p
                }
                _ => c,
            }
        };
        let handover = m
            .operators
            .iter()
            .map(|o| point(&o.handover, format!("the handover box of \"{}\"", o.name)))
            .collect();
        let approach = m
            .operators
            .iter()
            .map(|o| {
                o.approach
                    .iter()
                    .enumerate()
                    .map(|(d, a)| {
                        point(
                            &a.region,
                            format!("approach box {} of \"{}\"", d + 1, o.name),
                        )
                    })
                    .collect()
            })
            .collect();
        let station = m
            .stations
            .iter()
            .map(|st| point(&st.region, format!("station \"{}\"", st.name)))
            .collect();
        Points {
            depot,
            handover,
            approach,
            station,
            unreachable,
        }
    }
}

/// Every move of the site, as paths: `arrive[i][j]` from departure node `i` to arrival node
/// `j` (an operator through its best approach box).
struct Moves {
    legs: Vec<Option<Leg>>,
    nodes: usize,
}

fn node_point(p: &Points, n: usize, i: usize) -> Enu {
    if i == 0 {
        p.depot
    } else if i <= n {
        p.handover[i - 1]
    } else {
        p.station[i - 1 - n]
    }
}

fn node_name(m: &Mission, i: usize) -> String {
    let n = m.operators.len();
    if i == 0 {
        "the start".to_string()
    } else if i <= n {
        format!("the handover box of \"{}\"", m.operators[i - 1].name)
    } else {
        format!("station \"{}\"", m.stations[i - 1 - n].name)
    }
}

fn moves(m: &Mission, planner: &Planner, pts: &Points) -> Moves {
    let n = m.operators.len();
    let nodes = 1 + n + m.stations.len();
    let mut legs = vec![None; nodes * nodes];
    // Approach point -> handover point, once per approach box.
    let final_legs: Vec<Vec<Option<Path>>> = (0..n)
        .map(|q| {
            pts.approach[q]
                .iter()
                .map(|&a| planner.path(a, pts.handover[q]))
                .collect()
        })
        .collect();
    for i in 0..nodes {
        let from = node_point(pts, n, i);
        for j in 1..nodes {
            if i == j {
                continue;
            }
            let to_stop = if j <= n {
                Stop::Handover(j - 1)
            } else {
                Stop::Refill(j - 1 - n)
            };
            let leg = if j <= n && !pts.approach[j - 1].is_empty() {
                let q = j - 1;
                let mut best: Option<Leg> = None;
                for (d, &a) in pts.approach[q].iter().enumerate() {
                    let (Some(first), Some(last)) =
                        (planner.path(from, a), final_legs[q][d].clone())
                    else {
                        continue;
                    };
                    let time = first.time + last.time;
                    if best.as_ref().is_none_or(|b| time < b.time) {
                        let at = first.points.len() - 1;
                        let mut points = first.points;
                        points.extend_from_slice(&last.points[1..]);
                        best = Some(Leg {
                            to: to_stop,
                            points,
                            approach: Some(d),
                            approach_at: Some(at),
                            length: first.length + last.length,
                            time,
                        });
                    }
                }
                best
            } else {
                planner.path(from, node_point(pts, n, j)).map(|p| Leg {
                    to: to_stop,
                    points: p.points,
                    approach: None,
                    approach_at: None,
                    length: p.length,
                    time: p.time,
                })
            };
            legs[i * nodes + j] = leg;
        }
    }
    Moves { legs, nodes }
}

/// The tour problem of a mission under a cost model, and the moves behind it.
///
/// # Errors
/// Two task points that no obstacle-free path joins.
pub fn problem_for(m: &Mission, cost: Cost) -> Result<Problem, SiteError> {
    Ok(build(m, cost, DEFAULT_CLEARANCE)?.0)
}

/// The task boxes of mission `m` that no path from the start enters with the tour's clearance,
/// each a sentence (what `plan` notes, and `check` warns of): the tour flies to the nearest
/// reachable point instead, and the plan cannot meet that task.
pub fn unreachable(m: &Mission) -> Vec<String> {
    let planner = Planner::new(m, DEFAULT_CLEARANCE);
    Points::of(m, &planner, DEFAULT_CLEARANCE).unreachable
}

fn build(m: &Mission, cost: Cost, clearance: f64) -> Result<(Problem, Moves, Points), SiteError> {
    let planner = Planner::new(m, clearance);
    let pts = Points::of(m, &planner, clearance);
    let mv = moves(m, &planner, &pts);
    let n = m.operators.len();
    let nodes = mv.nodes;
    let p = match cost {
        Cost::Distance => Problem {
            tools_at_start: m.vehicle.tools_at_start,
            ..Problem::euclidean(pts.depot, &pts.handover, &pts.station, m.vehicle.capacity)
        },
        Cost::Time => {
            let mut c = vec![0.0; nodes * nodes];
            for i in 0..nodes {
                for j in 1..nodes {
                    if i == j {
                        continue;
                    }
                    c[i * nodes + j] = match &mv.legs[i * nodes + j] {
                        Some(l) => l.time,
                        None => {
                            return Err(SiteError::Unreachable {
                                from: node_name(m, i),
                                to: node_name(m, j),
                                clearance,
                            });
                        }
                    };
                }
            }
            Problem {
                operators: n,
                stations: m.stations.len(),
                capacity: m.vehicle.capacity,
                tools_at_start: m.vehicle.tools_at_start,
                cost: c,
            }
        }
    };
    Ok((p, mv, pts))
}

/// Plans the tour of mission `m`.
///
/// # Errors
/// Unreachable task points, or a malformed problem.
pub fn plan(m: &Mission, cost: Cost, settings: &TourSettings) -> Result<SiteTour, SiteError> {
    let (p, mv, pts) = build(m, cost, DEFAULT_CLEARANCE)?;
    let tour = solve(&p, settings)?;
    site_tour(m, cost, &p, &mv, pts, tour)
}

/// The tour of mission `m` through `stops` (valid for it), with its legs: a vehicle's part of
/// a fleet's tour, on its own mission. `optimal` and `lower_bound` say what the stops' solver
/// proved.
///
/// # Errors
/// Unreachable task points.
pub fn along(
    m: &Mission,
    cost: Cost,
    stops: Vec<Stop>,
    optimal: bool,
    lower_bound: f64,
) -> Result<SiteTour, SiteError> {
    let (p, mv, pts) = build(m, cost, DEFAULT_CLEARANCE)?;
    let cost_of = p.cost_of(&stops);
    let tour = Tour {
        cost: cost_of,
        stops,
        optimal,
        lower_bound: if optimal { cost_of } else { lower_bound },
    };
    site_tour(m, cost, &p, &mv, pts, tour)
}

fn site_tour(
    m: &Mission,
    cost: Cost,
    p: &Problem,
    mv: &Moves,
    pts: Points,
    tour: Tour,
) -> Result<SiteTour, SiteError> {
    let mut legs = Vec::new();
    let mut dwells = Vec::new();
    let mut names = Vec::new();
    let mut at = 0;
    for s in &tour.stops {
        let (to, dwell, kind, name) = match *s {
            Stop::Handover(q) => (
                p.operator_node(q),
                m.timing.handover_time,
                "handover",
                m.operators[q].name.clone(),
            ),
            Stop::Refill(r) => (
                p.station_node(r),
                m.timing.refill_time,
                "refill",
                m.stations[r].name.clone(),
            ),
            Stop::End(r) => (p.station_node(r), 0.0, "end", m.stations[r].name.clone()),
        };
        let leg = if to == at {
            Leg {
                to: *s,
                points: vec![node_point(&pts, m.operators.len(), at)],
                approach: None,
                approach_at: None,
                length: 0.0,
                time: 0.0,
            }
        } else {
            let mut l =
                mv.legs[at * mv.nodes + to]
                    .clone()
                    .ok_or_else(|| SiteError::Unreachable {
                        from: node_name(m, at),
                        to: node_name(m, to),
                        clearance: DEFAULT_CLEARANCE,
                    })?;
            l.to = *s;
            l
        };
        legs.push(leg);
        dwells.push(dwell);
        names.push((kind.to_string(), name));
        at = to;
    }
    let total_time = legs.iter().map(|l| l.time).sum::<f64>() + dwells.iter().sum::<f64>();
    Ok(SiteTour {
        mission: m.name.clone(),
        tour,
        cost,
        legs,
        dwells,
        total_time,
        horizon: m.timing.horizon,
        names,
        unreachable: pts.unreachable,
    })
}

impl fmt::Display for SiteTour {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let how = if self.tour.optimal {
            "optimal".to_string()
        } else {
            format!(
                "heuristic, lower bound {:.3}, gap <= {:.1}%",
                self.tour.lower_bound,
                100.0 * self.tour.gap()
            )
        };
        writeln!(
            f,
            "tour of \"{}\" (minimizing {}, {how})",
            self.mission,
            self.cost.name()
        )?;
        writeln!(
            f,
            "  {:>2}  {:<9} {:<16} {:>9} {:>9} {:>8}",
            "#", "stop", "", "length", "flight", "dwell"
        )?;
        for (i, ((l, (k, n)), d)) in self
            .legs
            .iter()
            .zip(&self.names)
            .zip(&self.dwells)
            .enumerate()
        {
            let via = if l.points.len() > 2 {
                format!("  ({} waypoints)", l.points.len() - 2)
            } else {
                String::new()
            };
            writeln!(
                f,
                "  {:>2}  {k:<9} {n:<16} {:>7.2} m {:>7.2} s {:>6.1} s{via}",
                i + 1,
                l.length,
                l.time,
                d
            )?;
        }
        let legs: f64 = self.legs.iter().map(|l| l.time).sum();
        let dwell: f64 = self.dwells.iter().sum();
        if self.cost == Cost::Distance {
            writeln!(
                f,
                "  straight-line distance between box centres: {:.3} m",
                self.tour.cost
            )?;
        }
        if self.fits() {
            write!(
                f,
                "  total {:.2} s = flight {legs:.2} s + dwells {dwell:.2} s; horizon {} s, slack {:.2} s",
                self.total_time, self.horizon, self.horizon - self.total_time
            )
        } else {
            write!(
                f,
                "  does not fit: needs {:.1} s (flight {legs:.1} s + dwells {dwell:.1} s), horizon {} s",
                self.total_time, self.horizon
            )
        }
    }
}
