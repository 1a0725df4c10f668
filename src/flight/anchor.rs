//! Where the mission is in the autopilot's local frame.
//!
//! The mission is ENU (x east, y north, z up, metres, `z = 0` on the ground); the autopilot's
//! local frame is NED with an origin of its own (its ground `z` is not 0). An [`Anchor`] is
//! the local NED position of the mission's origin; the axes are parallel (ENU x = east), so
//! `north = o_n + y`, `east = o_e + x`, `down = o_d - z`.
//!
//! - **depot** (default): the vehicle, where it stands when the companion starts, is directly
//!   below the mission's start point: a crew puts the drone down at the depot.
//! - **local**: the mission's coordinates are the autopilot's local ENU frame as is.
//! - **geodetic**: the mission gives its origin (`[frame]` lat, lon, alt); it is placed
//!   through the autopilot's home position (geodetic and local).

use crate::coord::{Enu, Ned};
use crate::mission::{Box3, Mission};

/// Why the mission cannot be placed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum AnchorError {
    /// A geodetic mission needs the home position, and there is none.
    #[error(
        "the mission gives a geodetic origin ([frame]) but the autopilot reported no home position"
    )]
    NoHome,
}

/// Why the vehicle cannot start from where it stands.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum StartError {
    /// The vehicle stands outside the workspace.
    #[error(
        "the vehicle is at mission ({:.2}, {:.2}), outside the workspace x {:.2}..{:.2}, y {:.2}..{:.2}; put it down at the depot, or check --frame",
        at.x, at.y, workspace.min.x, workspace.max.x, workspace.min.y, workspace.max.y
    )]
    OutsideWorkspace {
        /// Where the vehicle is, mission frame.
        at: Enu,
        /// The workspace.
        workspace: Box3,
    },
    /// The climb or the transit crosses a keep-out region.
    #[error(
        "the {leg} from ({:.2}, {:.2}, {:.2}) to ({:.2}, {:.2}, {:.2}) crosses the {region} at ({:.2}, {:.2}, {:.2}); move the vehicle or the mission",
        from.x, from.y, from.z, to.x, to.y, to.z, at.x, at.y, at.z
    )]
    Crosses {
        /// `climb` or `transit to the start`.
        leg: &'static str,
        /// The leg's start.
        from: Enu,
        /// The leg's end.
        to: Enu,
        /// The region crossed, named.
        region: String,
        /// The first point inside it.
        at: Enu,
    },
}

/// How to place the mission (`--frame`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Placement {
    /// The vehicle stands below the mission's start; a mission's `[frame]` takes precedence.
    Depot,
    /// Mission coordinates are local ENU.
    Local,
}

/// The local NED position of the mission's origin, and how it was chosen.
#[derive(Clone, Debug, PartialEq)]
pub struct Anchor {
    /// Local NED of mission `(0, 0, 0)`.
    pub origin: Ned,
    /// How it was chosen, with the numbers, for the summary and the log.
    pub how: String,
}

pub use crate::autopilot::telemetry::Home;

impl Anchor {
    /// The anchor for placement `p`, with the vehicle at local `vehicle` and the autopilot's
    /// `home`.
    ///
    /// # Errors
    /// A geodetic mission with no home position known.
    pub fn new(
        p: Placement,
        m: &Mission,
        vehicle: Ned,
        home: Option<Home>,
    ) -> Result<Self, AnchorError> {
        let s = m.vehicle.start;
        match (p, m.origin) {
            (Placement::Depot, Some(o)) => {
                let h = home.ok_or(AnchorError::NoHome)?;
                let d = h.geo.offset_to(o);
                let origin = Ned {
                    north: h.local.north + d.north,
                    east: h.local.east + d.east,
                    down: h.local.down + d.down,
                };
                Ok(Anchor {
                    origin,
                    how: format!(
                        "geodetic: mission origin {:.7}, {:.7}, {:.1} m AMSL is local NED ({:.2}, {:.2}, {:.2}) from home {:.7}, {:.7}, {:.1} m",
                        o.lat, o.lon, o.alt, origin.north, origin.east, origin.down, h.geo.lat, h.geo.lon, h.geo.alt
                    ),
                })
            }
            (Placement::Depot, None) => {
                let origin = Ned {
                    north: vehicle.north - s.y,
                    east: vehicle.east - s.x,
                    down: vehicle.down,
                };
                Ok(Anchor {
                    origin,
                    how: format!(
                        "depot: the vehicle at local NED ({:.2}, {:.2}, {:.2}) stands below the start ({:.2}, {:.2}, {:.2}); mission origin at local NED ({:.2}, {:.2}, {:.2})",
                        vehicle.north, vehicle.east, vehicle.down, s.x, s.y, s.z, origin.north, origin.east, origin.down
                    ),
                })
            }
            (Placement::Local, _) => Ok(Anchor {
                origin: Ned::default(),
                how: "local: mission coordinates are the autopilot's local ENU frame".into(),
            }),
        }
    }

    /// A mission point in the local frame.
    pub fn to_local(&self, p: Enu) -> Ned {
        Ned {
            north: self.origin.north + p.y,
            east: self.origin.east + p.x,
            down: self.origin.down - p.z,
        }
    }

    /// A local point in the mission frame.
    pub fn to_mission(&self, n: Ned) -> Enu {
        Enu::new(
            n.east - self.origin.east,
            n.north - self.origin.north,
            self.origin.down - n.down,
        )
    }
}

/// Checks that the vehicle at mission position `at` (on the ground) can start: inside the
/// workspace horizontally, and its climb to `climb_to` (straight up) and its transit on to the
/// start (straight) clear of every obstacle, body and behind region.
///
/// # Errors
/// What is in the way, with the numbers.
pub fn check_start(m: &Mission, at: Enu, climb_to: f64) -> Result<(), StartError> {
    let ws = &m.workspace;
    if at.x < ws.min.x || at.x > ws.max.x || at.y < ws.min.y || at.y > ws.max.y {
        return Err(StartError::OutsideWorkspace { at, workspace: *ws });
    }
    let top = Enu::new(at.x, at.y, climb_to);
    let legs = [
        ("climb", at, top),
        ("transit to the start", top, m.vehicle.start),
    ];
    for (what, a, b) in legs {
        let n = ((b - a).norm() / 0.02).ceil().max(1.0) as usize;
        for i in 0..=n {
            let p = a + (b - a) * (i as f64 / n as f64);
            for (name, r) in m.keep_out() {
                if r.contains(p) {
                    return Err(StartError::Crosses {
                        leg: what,
                        from: a,
                        to: b,
                        region: name,
                        at: p,
                    });
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coord::Geodetic;

    fn mockup() -> Mission {
        crate::mission::load(std::path::Path::new("missions/mockup.toml")).unwrap()
    }

    #[test]
    fn the_depot_anchor_puts_the_start_above_the_vehicle() {
        let m = mockup();
        let v = Ned {
            north: 3.0,
            east: -2.0,
            down: 0.15,
        };
        let a = Anchor::new(Placement::Depot, &m, v, None).unwrap();
        let below = a.to_mission(v);
        assert!(
            (below.x - m.vehicle.start.x).abs() < 1e-12
                && (below.y - m.vehicle.start.y).abs() < 1e-12
        );
        assert!(
            below.z.abs() < 1e-12,
            "the vehicle's ground is mission z = 0"
        );
        let p = Enu::new(0.3, -1.0, 2.0);
        let back = a.to_mission(a.to_local(p));
        assert!((back - p).norm() < 1e-12);
        assert!(a.how.starts_with("depot"));
    }

    #[test]
    fn a_geodetic_mission_is_placed_through_home() {
        let mut m = mockup();
        let home = Home {
            geo: Geodetic {
                lat: 47.0,
                lon: 8.0,
                alt: 500.0,
            },
            local: Ned {
                north: 1.0,
                east: 2.0,
                down: 0.2,
            },
        };
        // The mission origin 10 m north and 1 m below home.
        m.origin = Some(home.geo.moved(Ned {
            north: 10.0,
            east: 0.0,
            down: 1.0,
        }));
        let a = Anchor::new(Placement::Depot, &m, Ned::default(), Some(home)).unwrap();
        assert!((a.origin.north - 11.0).abs() < 1e-3);
        assert!((a.origin.east - 2.0).abs() < 1e-3);
        assert!((a.origin.down - 1.2).abs() < 1e-6);
        assert!(Anchor::new(Placement::Depot, &m, Ned::default(), None).is_err());
    }

    #[test]
    fn refuses_a_start_outside_the_workspace_or_a_climb_through_an_obstacle() {
        let m = mockup();
        assert!(check_start(&m, Enu::new(0.5, 2.0, 0.0), 1.0).is_ok());
        let e = check_start(&m, Enu::new(5.0, 2.0, 0.0), 1.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("outside the workspace x -3.50..3.50"), "{e}");
        // Below the tower: the climb crosses it.
        let e = check_start(&m, Enu::new(0.0, 0.0, 0.0), 1.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("climb") && e.contains("obstacle tower"), "{e}");
        // Behind ho1: the climb crosses the behind region.
        let e = check_start(&m, Enu::new(3.0, 0.0, 0.0), 1.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("ho1 behind"), "{e}");
    }
}
