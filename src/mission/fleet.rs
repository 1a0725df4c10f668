//! A mission flown by several vehicles: `[[vehicles]]` and `[fleet]` (`docs/fleet.md`).
//!
//! A [`Fleet`] holds one [`Mission`] per vehicle: the same site and job, each with its own
//! vehicle (start, limits, capacity). Every single-vehicle part of the program (the score,
//! the tour, the planner) then works on a vehicle's mission as it is; what is the fleet's own
//! (who serves whom, the separation) is decided over them.

use super::source::{Diagnostic, FieldPath};
use super::Mission;
use crate::coord::Enu;

/// A checked fleet: every vehicle's mission and the separation they keep.
#[derive(Clone, Debug, PartialEq)]
pub struct Fleet {
    /// The vehicles, in file order.
    pub vehicles: Vec<FleetVehicle>,
    /// `[fleet] separation` `D`, metres: the least distance between any two vehicles at every
    /// sample. 0 for a fleet of one.
    pub separation: f64,
}

/// One vehicle of a fleet.
#[derive(Clone, Debug, PartialEq)]
pub struct FleetVehicle {
    /// Its name (`[[vehicles]] name`; `vehicle` for a `[vehicle]` file).
    pub name: String,
    /// The autopilot's MAVLink system id, when the file gives it.
    pub system_id: Option<u8>,
    /// The mission with this vehicle: the site and the job are every vehicle's.
    pub mission: Mission,
}

/// The name of the one vehicle of a `[vehicle]` file.
pub const SINGLE_VEHICLE_NAME: &str = "vehicle";

impl Fleet {
    /// The site and the job (the first vehicle's mission).
    pub fn site(&self) -> &Mission {
        &self.vehicles[0].mission
    }

    /// The vehicles' names, in file order.
    pub fn names(&self) -> Vec<&str> {
        self.vehicles.iter().map(|v| v.name.as_str()).collect()
    }

    /// A lower bound on the fleet's mission time: every operator is served by some vehicle,
    /// which then needs at least the time of serving that operator alone,
    ///
    /// ```text
    /// T >= max_q min_v bound(mission of v serving {q} alone)
    /// ```
    ///
    /// with `bound` a lower bound on one vehicle's mission time (`tour::time_lower_bound`).
    /// For one vehicle, `bound` of its whole mission.
    pub fn time_lower_bound(&self, bound: impl Fn(&Mission) -> f64) -> f64 {
        if self.vehicles.len() == 1 {
            return bound(self.site());
        }
        let ops = self.site().operators.len();
        (0..ops)
            .map(|q| {
                let alone: Vec<bool> = (0..ops).map(|i| i == q).collect();
                self.vehicles
                    .iter()
                    .map(|v| bound(&v.mission.serving(&alone)))
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(0.0, f64::max)
    }
}

impl Fleet {
    /// Why the fleet cannot end, when it cannot: every vehicle ends at rest in a station, at
    /// least `D` from the others, and a station whose box diagonal is below `D` holds one of
    /// them at most. With more vehicles than such stations can hold (and no station larger),
    /// no trajectory satisfies the fleet.
    pub fn ending_problem(&self) -> Option<Diagnostic> {
        let nv = self.vehicles.len();
        let stations = &self.site().stations;
        let diagonal = |s: &super::Region| (s.region.max - s.region.min).norm();
        if nv < 2 || stations.iter().any(|s| diagonal(s) >= self.separation) {
            return None;
        }
        if stations.len() >= nv {
            return None;
        }
        let widest = stations.iter().map(diagonal).fold(0.0, f64::max);
        Some(
            Diagnostic::new(
                FieldPath::root("fleet").key("separation"),
                format!(
                    "the {nv} vehicles must each end at rest in a station, {} m apart, but the {} \
                     station(s) hold one vehicle each (no station box is {} m across; the widest \
                     is {widest:.2} m): the mission cannot be satisfied",
                    self.separation,
                    stations.len(),
                    self.separation
                ),
            )
            .fix(format!(
                "add {} station(s), fly {} vehicle(s), or make a station box at least {} m across",
                nv - stations.len(),
                stations.len(),
                self.separation
            )),
        )
    }
}

impl Mission {
    /// This mission with only the operators `u[q]` to serve: the others still stand where
    /// they are, so their body and behind regions stay keep-out, as obstacles (as
    /// [`Mission::remaining`] keeps those of operators served).
    ///
    /// The others' operators are kept as they stand in [`Mission::others`], so that a site
    /// update can hand one of them to this vehicle ([`crate::mission::Update::Serve`]).
    pub fn serving(&self, u: &[bool]) -> Mission {
        let others: Vec<bool> = (0..self.operators.len())
            .map(|q| !u.get(q).copied().unwrap_or(false))
            .collect();
        let mut m = self.remaining(
            0,
            self.vehicle.start,
            self.vehicle.start_velocity,
            &others,
            self.vehicle.tools_at_start,
        );
        m.others.extend(
            self.operators
                .iter()
                .zip(&others)
                .filter(|(_, o)| **o)
                .map(|(op, _)| op.clone()),
        );
        m
    }
}

/// Another vehicle's planned path, which a vehicle keeps `separation` from at every sample:
/// the separation of a fleet (docs/semantics.md, "Fleets") seen from one vehicle that plans
/// while the others' plans stand. Its safety at sample `k` gains the term
///
/// ```text
/// |p(k) - q(k)|_2 - D
/// ```
///
/// with `q(k)` the other's position (held at its last beyond its end: a vehicle that has
/// ended, or holds, stays where it is).
#[derive(Clone, Debug, PartialEq)]
pub struct Traffic {
    /// The other vehicle's name.
    pub name: String,
    /// Its positions at this mission's samples `0, 1, ...`; at least one.
    pub p: Vec<Enu>,
    /// `D`, metres.
    pub separation: f64,
}

impl Traffic {
    /// The other's position at sample `k`.
    pub fn at(&self, k: usize) -> Enu {
        self.p[k.min(self.p.len() - 1)]
    }

    /// `|x - q(k)|_2 - D`: how far position `x` at sample `k` keeps clear of the separation.
    pub fn clearance(&self, k: usize, x: Enu) -> f64 {
        (x - self.at(k)).norm() - self.separation
    }

    /// The same path seen from sample `k0` on (a mission's rest from `k0`).
    pub fn from(&self, k0: usize) -> Traffic {
        Traffic {
            p: self.p[k0.min(self.p.len() - 1)..].to_vec(),
            ..self.clone()
        }
    }

    /// The same path on a grid `c` times coarser: every `c`-th sample.
    pub fn every(&self, c: usize) -> Traffic {
        Traffic {
            p: self.p.iter().step_by(c.max(1)).copied().collect(),
            ..self.clone()
        }
    }
}
