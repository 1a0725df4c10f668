//! Planning a fleet (`docs/fleet.md`, "Planning"): the joint tour, then each vehicle's
//! trajectory on its own mission, keeping apart from the others' paths as they stand.
//!
//! Each vehicle plans as one vehicle does, on the mission of the operators the joint tour gives
//! it ([`crate::mission::Mission::serving`]), with the other vehicles' current paths as
//! [`Traffic`]: its safety at sample `k` gains `|p(k) - q(k)| - D` for every other path `q`,
//! which the optimizer holds as one more safety row per sample and path, linearized about its
//! iterate as the keep-out faces are (`n · (p_k - q_k) - D` with `n` the unit vector from `q_k`
//! to the iterate; below the distance everywhere, so a row met is separation met).
//!
//! Round one plans every vehicle side by side, against the others' initial guesses; every
//! later round plans each vehicle again, the longest tour first, warm from its own last plan,
//! against the others' latest paths, while the fleet's robustness improves, at most
//! [`FLEET_ROUNDS`] rounds. A round that leaves the fleet satisfied and as robust as its
//! vehicles' own plans claim ends the planning. The best fleet plan seen is returned, scored
//! with the fleet's exact robustness on the site ([`crate::spec::fleet_score`]).

use super::guess::{initial, GuessSettings, Slack};
use super::optimize::{plan_tour_from, Plan, PlanError, TrajSettings};
use super::timing::in_parallel;
use crate::mission::{Fleet, Traffic};
use crate::spec::{fleet_score, FleetScore, Trajectory};
use crate::tour::{self, FleetSiteTour, TourSettings};
use std::time::{Duration, Instant};

/// The most rounds of planning every vehicle.
pub const FLEET_ROUNDS: usize = 3;

/// A fleet's plan.
#[derive(Clone, Debug)]
pub struct FleetPlan {
    /// The joint tour.
    pub tour: FleetSiteTour,
    /// Each vehicle's plan, in the fleet's order, on its own mission (its operators, the
    /// others' paths of its last round as traffic).
    pub plans: Vec<Plan>,
    /// The fleet's exact score of the trajectories, on the site.
    pub score: FleetScore,
    /// `E`, the sum over the vehicles.
    pub energy: f64,
    /// The rounds planned.
    pub rounds: usize,
    /// Time in the joint tour.
    pub tour_time: Duration,
    /// Time planning trajectories, every round.
    pub trajectory_time: Duration,
}

impl FleetPlan {
    /// The vehicles' trajectories, in the fleet's order.
    pub fn trajectories(&self) -> Vec<&Trajectory> {
        self.plans.iter().map(|p| &p.trajectory).collect()
    }
}

/// Plans fleet `f` (module docs).
///
/// # Errors
/// Bad settings, an unreachable site, a vehicle's tour the guess cannot fly, a mission that
/// cannot be scored.
pub fn plan_fleet(f: &Fleet, s: &TrajSettings) -> Result<FleetPlan, PlanError> {
    s.validate()?;
    let t0 = Instant::now();
    let tour = tour::plan_fleet(f, &TourSettings::default())?;
    let tour_time = t0.elapsed();
    let nv = f.vehicles.len();
    // The others' paths before they are planned: their initial guesses.
    let effort = GuessSettings {
        slack: Slack::Dwells,
        best_effort: true,
    };
    let mut paths: Vec<Trajectory> = tour
        .vehicles
        .iter()
        .map(|v| initial(&v.mission, &v.tour, &effort))
        .collect::<Result<_, _>>()?;
    let mut order: Vec<usize> = (0..nv).collect();
    order.sort_by(|&a, &b| tour.tour.times[b].total_cmp(&tour.tour.times[a]));
    let mut plans: Vec<Option<Plan>> = vec![None; nv];
    let mut best: Option<(Vec<Plan>, FleetScore)> = None;
    let mut rounds = 0;
    let traffic = |v: usize, paths: &[Trajectory]| -> Vec<Traffic> {
        (0..nv)
            .filter(|&o| o != v)
            .map(|o| Traffic {
                name: f.vehicles[o].name.clone(),
                p: paths[o].p.clone(),
                separation: f.separation,
            })
            .collect()
    };
    let plan_one = |v: usize, paths: &[Trajectory], from: Option<Trajectory>| {
        let mut m = tour.vehicles[v].mission.clone();
        m.traffic = traffic(v, paths);
        plan_tour_from(&m, s, tour.vehicles[v].tour.clone(), from)
    };
    for round in 0..FLEET_ROUNDS {
        rounds += 1;
        if round == 0 {
            // Every vehicle against the others' guesses, side by side.
            let planned: Vec<Result<Plan, PlanError>> =
                in_parallel(&(0..nv).collect::<Vec<_>>(), s.threads, |&v| {
                    plan_one(v, &paths, None)
                });
            for (v, p) in planned.into_iter().enumerate() {
                let p = p?;
                plans[v] = Some(p);
            }
            for v in 0..nv {
                paths[v] = plans[v].as_ref().expect("planned").trajectory.clone();
            }
        } else {
            // Each vehicle again from its last plan, against the others' latest paths.
            for &v in &order {
                let p = plan_one(v, &paths, Some(paths[v].clone()))?;
                paths[v] = p.trajectory.clone();
                plans[v] = Some(p);
            }
        }
        let ps: Vec<&[crate::coord::Enu]> = paths.iter().map(|t| t.p.as_slice()).collect();
        let score = fleet_score(f, &ps)?;
        let improved = best.as_ref().is_none_or(|b| score.rho > b.1.rho + 1e-6);
        // Done when the fleet is as good as its vehicles' own plans claim: what is left is
        // each vehicle's own, not the others' paths.
        let own = plans
            .iter()
            .map(|p| p.as_ref().expect("planned").score.rho)
            .fold(f64::INFINITY, f64::min);
        let settled = score.rho > 0.0 && score.rho >= own - 1e-6;
        if improved {
            let all: Vec<Plan> = plans.iter().map(|p| p.clone().expect("planned")).collect();
            best = Some((all, score));
        }
        if nv == 1 || !improved || settled {
            break;
        }
    }
    let (plans, score) = best.expect("at least one round");
    let energy = plans.iter().map(|p| p.energy).sum();
    Ok(FleetPlan {
        tour,
        plans,
        score,
        energy,
        rounds,
        tour_time,
        trajectory_time: t0.elapsed() - tour_time,
    })
}
