//! A fleet's tour on its site: each vehicle's costs from its own start and limits, the joint
//! tour ([`super::fleet`]), and each vehicle's part as a tour on its own mission.

use super::fleet::{solve_fleet, FleetProblem, FleetTour};
use super::site::{along, problem_for, Cost, SiteError, SiteTour};
use super::{Stop, TourSettings};
use crate::mission::{Fleet, Mission};
use serde_json::json;
use std::fmt;

/// A fleet's tour on its site.
#[derive(Clone, Debug, PartialEq)]
pub struct FleetSiteTour {
    /// The mission's name.
    pub mission: String,
    /// The joint tour, operators and stations numbered as the site's.
    pub tour: FleetTour,
    /// Each vehicle's part, in the fleet's order.
    pub vehicles: Vec<VehicleTour>,
    /// The mission horizon, seconds.
    pub horizon: f64,
}

/// One vehicle's part of a fleet's tour.
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleTour {
    /// The vehicle's name.
    pub name: String,
    /// Which of the site's operators it serves.
    pub serves: Vec<bool>,
    /// Its mission: the site with this vehicle, serving those operators alone, the others'
    /// bodies and behind regions keep-out ([`Mission::serving`]).
    pub mission: Mission,
    /// Its tour on that mission (operators numbered as that mission's).
    pub tour: SiteTour,
}

impl FleetSiteTour {
    /// Whether the makespan fits the horizon.
    pub fn fits(&self) -> bool {
        self.tour.makespan <= self.horizon + 1e-9
    }

    /// One JSON object: `mission`, `makespan`, `optimal`, `lower_bound`, `gap`, `horizon`,
    /// `fits`, and `vehicles`, each with `name`, `serves` (operator names), `time` and `tour`
    /// (as `handover tour --json` gives one vehicle's).
    pub fn to_json(&self) -> serde_json::Value {
        let vehicles: Vec<_> = self
            .vehicles
            .iter()
            .zip(&self.tour.times)
            .map(|(v, t)| {
                json!({
                    "name": v.name,
                    "serves": v.mission.operators.iter().map(|o| o.name.clone()).collect::<Vec<_>>(),
                    "time": t,
                    "tour": v.tour.to_json(),
                })
            })
            .collect();
        json!({
            "mission": self.mission,
            "makespan": self.tour.makespan,
            "optimal": self.tour.optimal,
            "lower_bound": self.tour.lower_bound,
            "gap": self.tour.gap(),
            "horizon": self.horizon,
            "fits": self.fits(),
            "vehicles": vehicles,
        })
    }
}

/// Each vehicle's tour problem: its costs from its own start and limits (flight time along
/// obstacle-free paths).
///
/// # Errors
/// Two task points that no obstacle-free path joins.
pub fn fleet_problem(f: &Fleet) -> Result<FleetProblem, SiteError> {
    let vehicles = f
        .vehicles
        .iter()
        .map(|v| problem_for(&v.mission, Cost::Time))
        .collect::<Result<_, _>>()?;
    let t = &f.site().timing;
    Ok(FleetProblem {
        vehicles,
        handover_dwell: t.handover_time,
        refill_dwell: t.refill_time,
    })
}

/// Plans a fleet's tour: who serves whom, each vehicle's order and refills, minimizing the
/// makespan in flight time.
///
/// # Errors
/// Unreachable task points, or a malformed problem.
pub fn plan_fleet(f: &Fleet, settings: &TourSettings) -> Result<FleetSiteTour, SiteError> {
    let p = fleet_problem(f)?;
    let tour = solve_fleet(&p, settings)?;
    let ops = f.site().operators.len();
    let by = tour.served_by(ops);
    let vehicles = f
        .vehicles
        .iter()
        .enumerate()
        .map(|(v, fv)| {
            let serves: Vec<bool> = by.iter().map(|b| *b == Some(v)).collect();
            let mission = fv.mission.serving(&serves);
            // The site's operator q is the mission's number of served operators before it.
            let index = |q: usize| serves[..q].iter().filter(|s| **s).count();
            let stops = tour.tours[v]
                .iter()
                .map(|s| match *s {
                    Stop::Handover(q) => Stop::Handover(index(q)),
                    other => other,
                })
                .collect();
            let mut t = along(&mission, Cost::Time, stops, tour.optimal, 0.0)?;
            t.mission = fv.name.clone();
            Ok(VehicleTour {
                name: fv.name.clone(),
                serves,
                mission,
                tour: t,
            })
        })
        .collect::<Result<_, SiteError>>()?;
    Ok(FleetSiteTour {
        mission: f.site().name.clone(),
        tour,
        vehicles,
        horizon: f.site().timing.horizon,
    })
}

impl fmt::Display for FleetSiteTour {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let how = if self.tour.optimal {
            "optimal".to_string()
        } else {
            format!(
                "heuristic, lower bound {:.2} s, gap <= {:.1}%",
                self.tour.lower_bound,
                100.0 * self.tour.gap()
            )
        };
        writeln!(
            f,
            "fleet tour of \"{}\" ({} vehicles, minimizing the makespan, {how})",
            self.mission,
            self.vehicles.len()
        )?;
        for (v, t) in self.vehicles.iter().zip(&self.tour.times) {
            let whom: Vec<&str> = v
                .mission
                .operators
                .iter()
                .map(|o| o.name.as_str())
                .collect();
            let whom = if whom.is_empty() {
                "nobody".to_string()
            } else {
                whom.join(", ")
            };
            writeln!(f, "{} serves {whom}: {t:.2} s", v.name)?;
            // Its table, without the header of a tour of its own.
            for line in v.tour.to_string().lines().skip(1) {
                writeln!(f, "{line}")?;
            }
        }
        if self.fits() {
            write!(
                f,
                "makespan {:.2} s; horizon {} s, slack {:.2} s",
                self.tour.makespan,
                self.horizon,
                self.horizon - self.tour.makespan
            )
        } else {
            write!(
                f,
                "does not fit: the makespan is {:.1} s, the horizon {} s",
                self.tour.makespan, self.horizon
            )
        }
    }
}
