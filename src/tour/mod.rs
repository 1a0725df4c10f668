//! The tour: the order of handovers and refills, chosen before any trajectory exists.
//!
//! The seed solves an integer program for it (its Eq. 4); we solve the same problem exactly by
//! dynamic programming over subsets of operators ([`solve`]), on either of two cost models
//! ([`Cost`]): the seed's straight-line distance between box centres, or — the default — the
//! time of rest-to-rest moves along obstacle-free paths ([`paths`]). The problem is explicit
//! data ([`Problem`]: a directed cost matrix), so the solver knows nothing of geometry.
//!
//! Nodes: `0` is the depot (the start point), `1..=n` the operators (arriving means reaching
//! the handover point through an approach box; leaving starts from the handover point),
//! `n+1..=n+m` the stations.

mod bound;
mod dp;
pub mod fleet;
mod fleet_site;
mod heuristic;
pub mod paths;
mod site;

pub use bound::{dwell_speed, fastest, leg_bounds, time_lower_bound};
pub use fleet::{solve_fleet, FleetProblem, FleetTour};
pub use fleet_site::{fleet_problem, plan_fleet, FleetSiteTour, VehicleTour};
pub use site::{along, plan, problem_for, unreachable, Cost, Leg, SiteError, SiteTour};

use crate::coord::Enu;
use serde::Serialize;

/// One stop of a tour.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Stop {
    /// Serve operator `q` (0-based).
    Handover(usize),
    /// Refill at station `m` (0-based).
    Refill(usize),
    /// End at station `m`.
    End(usize),
}

/// The tour problem: a walk from the depot that serves every operator once, with at most
/// `capacity` handovers between station visits (starting full), ending at a station;
/// minimize the summed directed costs `cost[i][j]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    /// Operators `n`.
    pub operators: usize,
    /// Stations `m >= 1`.
    pub stations: usize,
    /// Tools carried at once, `>= 1`.
    pub capacity: usize,
    /// Tools on board at the depot, `<= capacity` (fewer when replanning in flight).
    pub tools_at_start: usize,
    /// `(1 + n + m)²` directed costs, row-major: `cost[i * (1 + n + m) + j]` from node `i`
    /// to node `j`.
    pub cost: Vec<f64>,
}

impl Problem {
    /// The seed's problem (Eq. 4): straight-line distances between points, the depot first,
    /// then the operators, then the stations.
    pub fn euclidean(depot: Enu, operators: &[Enu], stations: &[Enu], capacity: usize) -> Problem {
        let pts: Vec<Enu> = std::iter::once(depot)
            .chain(operators.iter().copied())
            .chain(stations.iter().copied())
            .collect();
        let k = pts.len();
        let cost = (0..k * k)
            .map(|i| (pts[i % k] - pts[i / k]).norm())
            .collect();
        Problem {
            operators: operators.len(),
            stations: stations.len(),
            capacity,
            tools_at_start: capacity,
            cost,
        }
    }

    /// A problem from an instance file entry (`tests/peer/README.md`): `{"start": [x, y, z],
    /// "operators": [[x, y, z], ...], "stations": [...], "capacity": C}`, straight-line costs.
    /// `None` when a field is missing or malformed.
    pub fn from_instance(v: &serde_json::Value) -> Option<Problem> {
        let point = |p: &serde_json::Value| -> Option<Enu> {
            let a = p.as_array()?;
            Some(Enu::new(
                a.first()?.as_f64()?,
                a.get(1)?.as_f64()?,
                a.get(2)?.as_f64()?,
            ))
        };
        let points =
            |key: &str| -> Option<Vec<Enu>> { v.get(key)?.as_array()?.iter().map(point).collect() };
        let capacity = usize::try_from(v.get("capacity")?.as_u64()?).ok()?;
        Some(Problem::euclidean(
            point(v.get("start")?)?,
            &points("operators")?,
            &points("stations")?,
            capacity,
        ))
    }

    /// The number of nodes `1 + n + m`.
    pub fn nodes(&self) -> usize {
        1 + self.operators + self.stations
    }

    /// The node of operator `q`.
    pub fn operator_node(&self, q: usize) -> usize {
        1 + q
    }

    /// The node of station `m`.
    pub fn station_node(&self, m: usize) -> usize {
        1 + self.operators + m
    }

    /// The cost from node `i` to node `j`.
    #[inline]
    pub fn c(&self, i: usize, j: usize) -> f64 {
        self.cost[i * self.nodes() + j]
    }

    /// The cost of a tour's stops, walked from the depot.
    pub fn cost_of(&self, stops: &[Stop]) -> f64 {
        let mut at = 0;
        let mut total = 0.0;
        for s in stops {
            let to = match *s {
                Stop::Handover(q) => self.operator_node(q),
                Stop::Refill(m) | Stop::End(m) => self.station_node(m),
            };
            if to != at {
                total += self.c(at, to);
            }
            at = to;
        }
        total
    }

    /// Whether `stops` is a valid tour: every operator once, capacity respected, one end at a
    /// station, last.
    pub fn is_valid(&self, stops: &[Stop]) -> bool {
        let mut seen = vec![false; self.operators];
        let mut tools = self.tools_at_start;
        for (i, s) in stops.iter().enumerate() {
            match *s {
                Stop::Handover(q) => {
                    if q >= self.operators || seen[q] || tools == 0 {
                        return false;
                    }
                    seen[q] = true;
                    tools -= 1;
                }
                Stop::Refill(m) => {
                    if m >= self.stations {
                        return false;
                    }
                    tools = self.capacity;
                }
                Stop::End(m) => {
                    return m < self.stations && i + 1 == stops.len() && seen.iter().all(|s| *s)
                }
            }
        }
        false
    }

    fn check(&self) -> Result<(), TourError> {
        let n = self.nodes();
        if self.stations == 0 {
            return Err(TourError::NoStation);
        }
        if self.capacity == 0 {
            return Err(TourError::NoCapacity);
        }
        if self.tools_at_start > self.capacity {
            return Err(TourError::Tools {
                tools: self.tools_at_start,
                capacity: self.capacity,
            });
        }
        if self.cost.len() != n * n {
            return Err(TourError::Dimension {
                want: n * n,
                got: self.cost.len(),
            });
        }
        if let Some(i) = self.cost.iter().position(|c| !c.is_finite() || *c < 0.0) {
            return Err(TourError::BadCost {
                from: i / n,
                to: i % n,
                value: self.cost[i],
            });
        }
        Ok(())
    }
}

/// How to solve.
#[derive(Clone, Debug, PartialEq)]
pub struct TourSettings {
    /// Up to this many operators the exact DP runs (its memory grows as `2^n`). Default 12.
    pub max_exact_operators: usize,
    /// Local-search rounds of the heuristic above that. Default 50.
    pub heuristic_rounds: usize,
}

impl Default for TourSettings {
    fn default() -> Self {
        TourSettings {
            max_exact_operators: 12,
            heuristic_rounds: 50,
        }
    }
}

/// A solved tour.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Tour {
    /// The stops, ending with [`Stop::End`].
    pub stops: Vec<Stop>,
    /// Its cost.
    pub cost: f64,
    /// Whether it is proven optimal.
    pub optimal: bool,
    /// A lower bound on the optimal cost (equal to `cost` when optimal).
    pub lower_bound: f64,
}

impl Tour {
    /// `(cost - lower_bound) / cost`, 0 when optimal.
    pub fn gap(&self) -> f64 {
        relative_gap(self.cost, self.lower_bound)
    }
}

/// `(value - bound) / value`, at least 0; 0 for a value of 0: how far a solution can be from
/// the optimum, as a share of its value.
fn relative_gap(value: f64, bound: f64) -> f64 {
    if value > 0.0 {
        (value - bound).max(0.0) / value
    } else {
        0.0
    }
}

/// Why a tour problem cannot be solved.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TourError {
    /// A fleet with no vehicle.
    #[error("the fleet has no vehicle")]
    NoVehicle,
    /// A fleet whose vehicles' problems are not on the same operators and stations.
    #[error("the fleet's vehicles have different numbers of operators or stations")]
    Fleet,
    /// No station to refill or end at.
    #[error("the tour needs at least one station")]
    NoStation,
    /// Capacity 0.
    #[error("the capacity must be at least 1")]
    NoCapacity,
    /// More tools on board than the capacity.
    #[error("{tools} tools on board exceed the capacity {capacity}")]
    Tools {
        /// On board.
        tools: usize,
        /// Capacity.
        capacity: usize,
    },
    /// A cost matrix of the wrong size.
    #[error("the cost matrix has {got} entries; {want} expected")]
    Dimension {
        /// Expected.
        want: usize,
        /// Given.
        got: usize,
    },
    /// A negative or non-finite cost.
    #[error(
        "the cost from node {from} to node {to} is {value}; costs must be finite and not negative"
    )]
    BadCost {
        /// From node.
        from: usize,
        /// To node.
        to: usize,
        /// The value.
        value: f64,
    },
}

/// Solves the tour: exactly by DP up to `settings.max_exact_operators` operators, by a
/// heuristic with a lower bound above that. Deterministic.
///
/// # Errors
/// A malformed problem.
pub fn solve(p: &Problem, settings: &TourSettings) -> Result<Tour, TourError> {
    p.check()?;
    if p.operators <= settings.max_exact_operators.min(dp::MAX_OPERATORS) {
        Ok(dp::solve(p))
    } else {
        Ok(heuristic::solve(p, settings.heuristic_rounds))
    }
}

/// Straight-line rest-to-rest time of a move `d` with per-axis limits, the vehicle moving along
/// the segment (all axes share one profile, scaled): a bang-coast-bang profile of the path
/// parameter with `V = min_j vmax_j / |d_j|` and `A = min_j amax_j / |d_j|`:
/// `t = 2 sqrt(1/A)` if `V² >= A`, else `1/V + V/A`.
pub fn leg_time(d: [f64; 3], vmax: [f64; 3], amax: [f64; 3]) -> f64 {
    let (v, a) = path_limits(d, vmax, amax);
    if !v.is_finite() {
        return 0.0;
    }
    if v * v >= a {
        2.0 * (1.0 / a).sqrt()
    } else {
        1.0 / v + v / a
    }
}

/// The path-parameter limits `(V, A)` of a straight move `d` (infinite for no move).
pub fn path_limits(d: [f64; 3], vmax: [f64; 3], amax: [f64; 3]) -> (f64, f64) {
    let mut v = f64::INFINITY;
    let mut a = f64::INFINITY;
    for j in 0..3 {
        let dj = d[j].abs();
        if dj > 0.0 {
            v = v.min(vmax[j] / dj);
            a = a.min(amax[j] / dj);
        }
    }
    (v, a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leg_time_matches_the_single_axis_profile() {
        // Along one axis it is the usual rest-to-rest time.
        for d in [0.1, 0.5, 1.0, 3.0, 10.0] {
            let t = leg_time([d, 0.0, 0.0], [1.1; 3], [1.1; 3]);
            let want = crate::mission::rest_to_rest_time(d, 1.1, 1.1);
            assert!((t - want).abs() < 1e-12, "{d}: {t} vs {want}");
        }
        // A diagonal is limited by its slowest axis, and no faster than either alone.
        let t = leg_time([2.0, 1.0, 0.0], [1.0, 1.0, 1.0], [1.0, 1.0, 1.0]);
        assert!((t - crate::mission::rest_to_rest_time(2.0, 1.0, 1.0)).abs() < 1e-12);
        assert_eq!(leg_time([0.0; 3], [1.0; 3], [1.0; 3]), 0.0);
    }
}
