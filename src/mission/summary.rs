//! What `handover check` prints: the mission at a glance and a first feasibility figure.

use super::source::{Diagnostic, FieldPath};
use super::{Box3, Fleet, Mission, Vehicle};
use crate::coord::Enu;
use std::fmt;

/// Time of a rest-to-rest move of length `d` on one axis under `|v| <= vmax`, `|a| <= amax`
/// (bang-bang, with a cruise phase when the distance allows reaching `vmax`):
/// `t = 2 sqrt(d / amax)` if `d <= vmax² / amax`, else `t = d / vmax + vmax / amax`.
pub fn rest_to_rest_time(d: f64, vmax: f64, amax: f64) -> f64 {
    let d = d.abs();
    if d <= vmax * vmax / amax {
        2.0 * (d / amax).sqrt()
    } else {
        d / vmax + vmax / amax
    }
}

/// The figures `handover check` reports.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary<'m> {
    /// The mission.
    pub mission: &'m Mission,
    /// A lower bound on the mission time, seconds (`tour::time_lower_bound`): no trajectory
    /// with a shorter horizon satisfies the mission.
    pub time_lower_bound: f64,
    /// Refills the shortest valid sequence needs: `ceil(operators / capacity) - 1`.
    pub min_refills: usize,
    /// The fleet, for a mission of two vehicles or more: each vehicle is shown, and the
    /// bound is the fleet's ([`Fleet::time_lower_bound`]).
    pub fleet: Option<&'m Fleet>,
}

/// Builds the summary of a checked mission, with its lower bound on the mission time
/// (`tour::time_lower_bound`, which knows the valid sequences).
pub fn summary(m: &Mission, time_lower_bound: f64) -> Summary<'_> {
    let ops = m.operators.len();
    let min_refills = ops.div_ceil(m.vehicle.capacity).saturating_sub(1);
    Summary {
        mission: m,
        time_lower_bound,
        min_refills,
        fleet: None,
    }
}

/// [`summary`] of a fleet's mission, with its lower bound on the mission time
/// ([`Fleet::time_lower_bound`]): every vehicle shown, and the separation.
pub fn fleet_summary(f: &Fleet, time_lower_bound: f64) -> Summary<'_> {
    if f.vehicles.len() == 1 {
        return summary(f.site(), time_lower_bound);
    }
    Summary {
        fleet: Some(f),
        min_refills: 0,
        ..summary(f.site(), time_lower_bound)
    }
}

/// One vehicle's figures, as the summary shows them.
fn vehicle_line(v: &Vehicle) -> String {
    format!(
        "start {}, max velocity {} m/s, max acceleration {} m/s², capacity {}",
        p3(v.start),
        per_axis(v.max_velocity),
        per_axis(v.max_acceleration),
        v.capacity
    )
}

/// Why no trajectory can satisfy a checked mission, found without planning: the horizon is
/// below `bound`, the mission's [`Summary::time_lower_bound`]. Empty when the bound leaves room. The diagnostics
/// name their field (`timing.horizon`) but carry no line: [`super::check`] locates them.
///
/// This is not a reason to refuse the file: every command still loads such a mission.
pub fn feasibility(m: &Mission, bound: f64) -> Vec<Diagnostic> {
    let t = &m.timing;
    if bound <= t.horizon + 1e-9 {
        return Vec::new();
    }
    // The shortest horizon the bound allows, as a whole number of samples.
    let need = ((bound / t.sample_time - 1e-9).ceil() * t.sample_time * 1e9).round() / 1e9;
    vec![Diagnostic::new(
        FieldPath::root("timing").key("horizon"),
        format!(
            "the horizon {} s is below the lower bound on the mission time, {bound:.2} s: \
             the mission cannot be satisfied",
            t.horizon
        ),
    )
    .fix(format!(
        "lengthen the horizon to at least {need} s, or shorten the dwells, raise the vehicle's \
         limits or bring the boxes closer to the start"
    ))]
}

fn p3(p: Enu) -> String {
    format!("[{}, {}, {}]", r(p.x), r(p.y), r(p.z))
}

fn r(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0 + 0.0
}

fn per_axis(a: [f64; 3]) -> String {
    if a[0] == a[1] && a[1] == a[2] {
        format!("{}", a[0])
    } else {
        format!("[{}, {}, {}]", a[0], a[1], a[2])
    }
}

impl fmt::Display for Summary<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let m = self.mission;
        let t = &m.timing;
        let v = &m.vehicle;
        writeln!(f, "mission \"{}\"", m.name)?;
        writeln!(
            f,
            "  timing     horizon {} s = {} samples of {} s; handover {} s, refill {} s, approach window {} s",
            t.horizon, t.n, t.sample_time, t.handover_time, t.refill_time, t.approach_window
        )?;
        match self.fleet {
            None => writeln!(f, "  vehicle    {}", vehicle_line(v))?,
            Some(fleet) => {
                writeln!(
                    f,
                    "  fleet      {} vehicles, separation {} m",
                    fleet.vehicles.len(),
                    fleet.separation
                )?;
                for fv in &fleet.vehicles {
                    let id = fv
                        .system_id
                        .map_or(String::new(), |id| format!(" (system {id})"));
                    writeln!(
                        f,
                        "  vehicle    {}{id}: {}",
                        fv.name,
                        vehicle_line(&fv.mission.vehicle)
                    )?;
                }
            }
        }
        writeln!(
            f,
            "  workspace  {} .. {}{}",
            p3(m.workspace.min),
            p3(m.workspace.max),
            if m.workspace.yaw != 0.0 {
                format!(", yaw {}", m.workspace.yaw)
            } else {
                String::new()
            }
        )?;
        let names: Vec<&str> = m.obstacles.iter().map(|o| o.name.as_str()).collect();
        writeln!(
            f,
            "  obstacles  {}: {}",
            names.len(),
            if names.is_empty() {
                "none".into()
            } else {
                names.join(", ")
            }
        )?;
        writeln!(f)?;
        writeln!(
            f,
            "  {:<12} {:<20} {:>8}  {:<22} {:<16} derived",
            "operator", "position", "heading", "handover centre", "approach"
        )?;
        for op in &m.operators {
            let pos = op.position.map_or("-".to_string(), p3);
            let heading = op
                .heading
                .map_or("-".to_string(), |h| format!("{:.1}°", h.to_degrees()));
            let approach = if op.approach.is_empty() {
                "any".to_string()
            } else {
                op.approach
                    .iter()
                    .map(|a| a.side.map_or("box", |s| s.name()))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            let derived = if op.derived.is_empty() {
                "-".to_string()
            } else {
                op.derived.join(", ")
            };
            writeln!(
                f,
                "  {:<12} {:<20} {:>8}  {:<22} {:<16} {}",
                op.name,
                pos,
                heading,
                p3(op.handover.center()),
                approach,
                derived
            )?;
        }
        writeln!(f)?;
        writeln!(f, "  {:<12} centre", "station")?;
        for s in &m.stations {
            writeln!(f, "  {:<12} {}", s.name, p3(s.region.center()))?;
        }
        writeln!(f)?;
        let slack = t.horizon - self.time_lower_bound;
        let why = match self.fleet {
            None => format!(
                "the best sequence's dwells, at least {} refill(s), and its legs straight at the vehicle's limits",
                self.min_refills
            ),
            Some(_) => "the operator whose handover alone takes longest, by the vehicle quickest to serve it".to_string(),
        };
        writeln!(
            f,
            "  mission time >= {:.2} s ({why}); horizon {} s, slack <= {:.2} s",
            self.time_lower_bound, t.horizon, slack
        )
    }
}

/// The boxes of every operator, marking those the shorthand derived (`check --explain`).
pub fn explain(m: &Mission) -> String {
    let mut out = String::new();
    let sh = &m.shorthand;
    out.push_str(&format!(
        "shorthand: reach {} m, handover height {} m, handover size {} m, body {:?} m, behind depth {} m width {} m height {} m, approach depth {} m margin {} m\n",
        sh.reach, sh.handover_height, sh.handover_size, sh.body_size, sh.behind_depth, sh.behind_width, sh.behind_height, sh.approach_depth, sh.approach_margin
    ));
    let line = |name: &str, b: &Box3, derived: bool| {
        let yaw = if b.yaw != 0.0 {
            format!(" yaw {:.4}", b.yaw)
        } else {
            String::new()
        };
        format!(
            "    {:<16} min {:<22} max {:<22}{yaw}{}\n",
            name,
            p3(b.min),
            p3(b.max),
            if derived { "  (derived)" } else { "" }
        )
    };
    for op in &m.operators {
        out.push_str(&format!("operator \"{}\"\n", op.name));
        let d = |k: &str| op.derived.contains(&k);
        if let Some(b) = &op.body {
            out.push_str(&line("body", b, d("body")));
        }
        out.push_str(&line("handover", &op.handover, d("handover")));
        if let Some(b) = &op.behind {
            out.push_str(&line("behind", b, d("behind")));
        }
        for a in &op.approach {
            let name = match a.side {
                Some(s) => format!("approach {}", s.name()),
                None => "approach".to_string(),
            };
            out.push_str(&line(&name, &a.region, a.side.is_some()));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const MOCKUP: &str = include_str!("../../missions/mockup.toml");

    #[test]
    fn a_horizon_below_the_bound_cannot_be_satisfied() {
        let m = crate::mission::parse(MOCKUP, "mockup.toml").unwrap();
        assert!(feasibility(&m, 15.9).is_empty());
        let p = feasibility(&m, 23.04);
        assert_eq!(p.len(), 1, "{p:#?}");
        assert_eq!(p[0].path.to_string(), "timing.horizon");
        assert_eq!(
            p[0].message,
            "the horizon 23 s is below the lower bound on the mission time, 23.04 s: the mission cannot be satisfied"
        );
        // The horizon suggested is the bound rounded up to a whole number of samples.
        assert!(
            p[0].fix
                .as_deref()
                .unwrap()
                .starts_with("lengthen the horizon to at least 23.05 s"),
            "{:?}",
            p[0].fix
        );
    }

    #[test]
    fn rest_to_rest_matches_the_closed_form() {
        // Triangle profile: 1 m at 1 m/s² peaks at 1 m/s after 1 s: 2 s total.
        assert!((rest_to_rest_time(1.0, 2.0, 1.0) - 2.0).abs() < 1e-12);
        // Trapezoid: 4 m at vmax 1, amax 1: 1 s up, 3 s cruise... t = 4/1 + 1/1 = 5 s.
        assert!((rest_to_rest_time(4.0, 1.0, 1.0) - 5.0).abs() < 1e-12);
        // Continuous at the switch point d = vmax² / amax.
        let d = 1.1 * 1.1 / 1.1;
        assert!((rest_to_rest_time(d, 1.1, 1.1) - (d / 1.1 + 1.0)).abs() < 1e-12);
        assert_eq!(rest_to_rest_time(0.0, 1.0, 1.0), 0.0);
    }
}
