//! A lower bound on the mission time: no trajectory of the vehicle model that satisfies the
//! mission (`rho > 0`) has a shorter horizon. `handover check` prints it and refuses a horizon
//! below it.
//!
//! The tasks of a valid sequence dwell in disjoint time windows, so the horizon is at least
//! the dwells plus the legs between them. Each leg is bounded axis by axis, ignoring every
//! obstacle (they can only lengthen it):
//!
//! - it must cover the gap `d_j` between the two boxes' axis-aligned bounds;
//! - at the end of a dwell of `D` seconds in a box `w_j` wide the vehicle's speed is at most
//!   `u(w, D) = sqrt(2 a w)` when `sqrt(2 a w) <= a D`, else `w / D + a D / 2` (it spent the
//!   dwell inside, and no faster than that could it have covered less than `w`; `w` grows by
//!   `a T_s² / 2` because only the samples are held inside), and the same at the start of a
//!   dwell; at the mission's start the vehicle is at rest (the rest of a mission in flight
//!   starts at the vehicle's speed, `|v_j|` along each axis);
//! - the fastest 1-D move over `d` from speed `u0` to speed `u1` under `|v| <= V`,
//!   `|a| <= A` follows `v(x) = min(V, sqrt(u0² + 2 A x), sqrt(u1² + 2 A (d - x)))`
//!   ([`fastest`]);
//! - the last leg ends at rest (`v_N = 0`) in its station: it takes at least the fastest move
//!   ending at rest at the station's near face;
//! - a leg to a handover with approach boxes passes through one of them first, at a sample of
//!   the `n_app` samples up to the handover's first ([semantics](../../docs/semantics.md),
//!   "Tasks"): at least the move to the approach box and on to the handover box
//!   ([`to_handover`]). Along an axis where the approach box lies beyond both ends (the
//!   vehicle inside the handover box on the operator's side, say), the vehicle turns back:
//!   its speed along that axis is 0 at the turn, which lies in the approach box's span, so
//!   that axis takes at least the fastest move to the turn ending at rest plus the fastest
//!   from rest to the handover box. The approach is counted only where it cannot have been
//!   passed during the previous task (its box clear of the approach box, its dwell no
//!   shorter than the window).
//!
//! The legs' minimum over every valid sequence (refills where they serve best) is a tour
//! problem ([`super::solve`], its lower bound when the tour is heuristic), with each arrival
//! carrying its dwell.

use super::{solve, Problem, Stop, TourSettings};
use crate::coord::Enu;
use crate::mission::{Box3, Mission};

/// The fastest time to move `d >= 0` along one axis starting at a speed of at most `u0` and
/// ending at a speed of at most `u1` (both towards the target), under `|v| <= vmax` and
/// `|a| <= amax`: the integral of `dx / v(x)` with
/// `v(x) = min(vmax, sqrt(u0² + 2 amax x), sqrt(u1² + 2 amax (d - x)))`.
pub fn fastest(d: f64, u0: f64, u1: f64, vmax: f64, amax: f64) -> f64 {
    let d = d.max(0.0);
    if d == 0.0 {
        return 0.0;
    }
    let (u0, u1) = (u0.clamp(0.0, vmax), u1.clamp(0.0, vmax));
    let a = amax;
    let up = |x: f64| (u0 * u0 + 2.0 * a * x).sqrt();
    let down = |x: f64| (u1 * u1 + 2.0 * a * (d - x)).sqrt();
    // Where the two parabolas meet, and where each reaches vmax.
    let meet = (u1 * u1 - u0 * u0 + 2.0 * a * d) / (4.0 * a);
    let full_up = (vmax * vmax - u0 * u0) / (2.0 * a);
    let full_down = d - (vmax * vmax - u1 * u1) / (2.0 * a);
    let accel_end = meet.min(full_up).clamp(0.0, d);
    let decel_start = meet.max(full_down).clamp(0.0, d);
    (up(accel_end) - up(0.0)) / a
        + (decel_start - accel_end).max(0.0) / vmax
        + (down(decel_start) - down(d)) / a
}

/// The greatest speed along one axis at the end (or the start) of a dwell of `dwell`
/// seconds inside an interval `width` wide: `sqrt(2 a w)` when that is reached within the
/// dwell, `w / D + a D / 2` otherwise; at most `vmax`.
pub fn dwell_speed(width: f64, dwell: f64, vmax: f64, amax: f64) -> f64 {
    if dwell <= 0.0 {
        return vmax;
    }
    let u = (2.0 * amax * width.max(0.0)).sqrt();
    let u = if u <= amax * dwell {
        u
    } else {
        width / dwell + amax * dwell / 2.0
    };
    u.min(vmax)
}

/// One end of a leg: where the vehicle is (its axis-aligned bounds) and how fast it can move
/// there, per axis.
#[derive(Clone, Copy, Debug)]
struct End {
    lo: [f64; 3],
    hi: [f64; 3],
    speed: [f64; 3],
}

impl End {
    /// The vehicle at `p` moving at `v`: no faster than `|v_j|` along any axis towards
    /// anything (at rest at a mission's start; in flight, the rest of a mission).
    fn start(p: Enu, v: Enu) -> End {
        End {
            lo: p.to_array(),
            hi: p.to_array(),
            speed: v.to_array().map(f64::abs),
        }
    }

    fn dwell(m: &Mission, b: &Box3, dwell: f64) -> End {
        let (lo, hi) = bounds(b);
        let mut speed = [0.0; 3];
        for j in 0..3 {
            // Only the samples are held inside: the argument's window is a whole number of
            // samples, which costs at most `a T_s² / 2` of width.
            let a = m.vehicle.max_acceleration[j];
            let slack = a * m.timing.sample_time.powi(2) / 2.0;
            speed[j] = dwell_speed(
                hi[j] - lo[j] + slack,
                dwell,
                m.vehicle.max_velocity[j],
                m.vehicle.max_acceleration[j],
            );
        }
        End { lo, hi, speed }
    }
}

/// The axis-aligned bounds of a (possibly turned) box.
fn bounds(b: &Box3) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for c in b.corners() {
        for (j, x) in c.to_array().into_iter().enumerate() {
            lo[j] = lo[j].min(x);
            hi[j] = hi[j].max(x);
        }
    }
    (lo, hi)
}

/// The least time of a leg from `a` to `b`, the slowest axis deciding; `rest` when it must
/// end at rest.
fn leg(m: &Mission, a: &End, b: &End, rest: bool) -> f64 {
    (0..3)
        .map(|j| {
            let u1 = if rest { 0.0 } else { b.speed[j] };
            fastest(
                gap(a, b, j),
                a.speed[j],
                u1,
                m.vehicle.max_velocity[j],
                m.vehicle.max_acceleration[j],
            )
        })
        .fold(0.0, f64::max)
}

/// The gap along axis `j` from `a` to `b` (0 where their spans overlap).
fn gap(a: &End, b: &End, j: usize) -> f64 {
    (b.lo[j] - a.hi[j]).max(a.lo[j] - b.hi[j]).max(0.0)
}

/// Whether the axis-aligned bounds of `a` and `b` touch or overlap.
fn touches(a: &End, b: &End) -> bool {
    (0..3).all(|j| a.lo[j] <= b.hi[j] && b.lo[j] <= a.hi[j])
}

/// The least time from `a` by way of `via` (passed at any speed) to `b`, arriving no
/// faster than `b` allows: each part at least its slowest axis, and each axis at least its
/// own moves, turning back (at rest along that axis) where `via` lies beyond both ends
/// (module docs).
fn by_way_of(m: &Mission, a: &End, via: &End, b: &End) -> f64 {
    let (vmax, amax) = (&m.vehicle.max_velocity, &m.vehicle.max_acceleration);
    let fast = |j: usize, d: f64, u0: f64, u1: f64| fastest(d, u0, u1, vmax[j], amax[j]);
    let first: [f64; 3] = std::array::from_fn(|j| fast(j, gap(a, via, j), a.speed[j], vmax[j]));
    let second: [f64; 3] = std::array::from_fn(|j| fast(j, gap(via, b, j), vmax[j], b.speed[j]));
    let max = |x: [f64; 3]| x.into_iter().fold(0.0, f64::max);
    let axes: [f64; 3] = std::array::from_fn(|j| {
        let turns = (a.lo[j] > via.hi[j] && b.lo[j] >= via.hi[j])
            || (a.hi[j] < via.lo[j] && b.hi[j] <= via.lo[j]);
        if turns {
            fast(j, gap(a, via, j), a.speed[j], 0.0) + fast(j, gap(via, b, j), 0.0, b.speed[j])
        } else {
            first[j] + second[j]
        }
    });
    (max(first) + max(second)).max(max(axes))
}

/// The least time from leaving `a` (after a dwell of `held` samples; `None` at the start,
/// sample 0) to the first sample of operator `q`'s handover, arriving as `h`: by way of one
/// of its approach boxes where the approach must come after `a` (module docs), else the
/// plain leg.
fn to_handover(m: &Mission, a: &End, held: Option<usize>, q: usize, h: &End) -> f64 {
    let direct = leg(m, a, h, false);
    let o = &m.operators[q];
    // With a window longer than the previous dwell the approach may come before it.
    if o.approach.is_empty() || held.is_some_and(|n| m.timing.n_app > n) {
        return direct;
    }
    o.approach
        .iter()
        .map(|ap| {
            let (lo, hi) = bounds(&ap.region);
            let via = End {
                lo,
                hi,
                speed: m.vehicle.max_velocity,
            };
            // Passed during the previous task's dwell, perhaps.
            if held.is_some() && touches(a, &via) {
                direct
            } else {
                by_way_of(m, a, &via, h).max(direct)
            }
        })
        .fold(f64::INFINITY, f64::min)
}

/// The least time of each leg of the tour `stops` of `m`, seconds, as the bound counts them
/// (module docs): from the vehicle's start, each stop's box entered and left no faster than
/// its dwell allows, a handover's by way of an approach box, the last leg ending at rest. A schedule with a leg shorter than its bound
/// cannot satisfy the mission.
pub fn leg_bounds(m: &Mission, stops: &[Stop]) -> Vec<f64> {
    let mut from = (End::start(m.vehicle.start, m.vehicle.start_velocity), None);
    stops
        .iter()
        .map(|s| {
            let to = at_stop(m, s);
            let time = arrival(m, &from.0, from.1, s, &to);
            from = (to, Some(held(m, s)));
            time
        })
        .collect()
}

/// Where the vehicle is at stop `s` of `m`, and how fast it can leave or reach it.
fn at_stop(m: &Mission, s: &Stop) -> End {
    let t = &m.timing;
    match *s {
        Stop::Handover(q) => End::dwell(m, &m.operators[q].handover, t.handover_time),
        Stop::Refill(r) => End::dwell(m, &m.stations[r].region, t.refill_time),
        // The end is flown to rest; its dwell does not cap the speed of the arrival.
        Stop::End(r) => End::dwell(m, &m.stations[r].region, 0.0),
    }
}

/// The samples stop `s`'s dwell holds.
fn held(m: &Mission, s: &Stop) -> usize {
    match *s {
        Stop::Handover(_) => m.timing.n_han,
        Stop::Refill(_) | Stop::End(_) => m.timing.n_rs,
    }
}

/// The least time from leaving `a` (after a dwell of `held` samples, `None` at the start) to
/// stop `s`, reached as `to`: by way of an approach to a handover, to rest at the end.
fn arrival(m: &Mission, a: &End, held: Option<usize>, s: &Stop, to: &End) -> f64 {
    match *s {
        Stop::Handover(q) => to_handover(m, a, held, q, to),
        Stop::Refill(_) => leg(m, a, to, false),
        Stop::End(_) => leg(m, a, to, true),
    }
}

/// The lower bound on the mission time of `m`, seconds (module docs).
pub fn time_lower_bound(m: &Mission) -> f64 {
    let t = &m.timing;
    let n = m.operators.len();
    // Nodes as in the tour: the start, the operators' handover boxes, the stations.
    let stops: Vec<Option<Stop>> = std::iter::once(None)
        .chain((0..n).map(|q| Some(Stop::Handover(q))))
        .chain((0..m.stations.len()).map(|r| Some(Stop::Refill(r))))
        .collect();
    let ends: Vec<End> = stops
        .iter()
        .map(|s| match s {
            Some(s) => at_stop(m, s),
            None => End::start(m.vehicle.start, m.vehicle.start_velocity),
        })
        .collect();
    let nodes = ends.len();
    // Each arrival carries its dwell: a refill's at every station, taken back once for the end.
    let dwell = |j: usize| {
        if j <= n {
            t.handover_time
        } else {
            t.refill_time
        }
    };
    let mut cost = vec![0.0; nodes * nodes];
    for i in 0..nodes {
        for j in 1..nodes {
            if i == j {
                continue;
            }
            // Every node but the start is a stop.
            let Some(to) = stops[j].as_ref() else {
                continue;
            };
            let from = stops[i].as_ref().map(|s| held(m, s));
            cost[i * nodes + j] = arrival(m, &ends[i], from, to, &ends[j]) + dwell(j);
        }
    }
    // The end comes from a handover and stops at rest: at least this much longer than a
    // refill's arrival.
    let mut end_extra = f64::INFINITY;
    for q in 1..=n {
        for r in n + 1..nodes {
            let extra = leg(m, &ends[q], &ends[r], true) - leg(m, &ends[q], &ends[r], false);
            end_extra = end_extra.min(extra);
        }
    }
    if n == 0 || !end_extra.is_finite() {
        end_extra = 0.0;
    }
    let p = Problem {
        operators: n,
        stations: m.stations.len(),
        capacity: m.vehicle.capacity,
        tools_at_start: m.vehicle.tools_at_start,
        cost,
    };
    match solve(&p, &TourSettings::default()) {
        Ok(tour) => (tour.lower_bound - t.refill_time + end_extra).max(0.0),
        // A valid mission always has a station and a capacity; without them nothing is known.
        Err(_) => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::rest_to_rest_time;

    #[test]
    fn the_fastest_move_from_and_to_rest_is_the_rest_to_rest_time() {
        for d in [0.05, 0.5, 1.1, 1.5, 4.0] {
            let t = fastest(d, 0.0, 0.0, 1.1, 1.1);
            assert!(
                (t - rest_to_rest_time(d, 1.1, 1.1)).abs() < 1e-12,
                "{d}: {t}"
            );
        }
        // At full speed at both ends it is a cruise.
        assert!((fastest(2.2, 1.1, 1.1, 1.1, 1.1) - 2.0).abs() < 1e-12);
        // A moving start saves time; an end at rest costs it.
        let free = fastest(1.5, 0.9, 0.9, 1.1, 1.1);
        assert!(free < fastest(1.5, 0.0, 0.9, 1.1, 1.1));
        assert!(fastest(1.5, 0.9, 0.0, 1.1, 1.1) > free);
        // A short move between fast ends: no time to speed up, v(x) is the ends' parabolas.
        let t = fastest(0.01, 1.0, 1.0, 1.1, 1.1);
        assert!(t > 0.01 / 1.1 && t < 0.01 / 1.0 + 1e-12, "{t}");
    }

    #[test]
    fn a_dwell_caps_the_speed_by_the_box_width() {
        // 0.4 m at 1.1 m/s² over 3 s: sqrt(0.88).
        assert!((dwell_speed(0.4, 3.0, 1.1, 1.1) - 0.88f64.sqrt()).abs() < 1e-12);
        // A wide box leaves the speed limit.
        assert_eq!(dwell_speed(5.0, 3.0, 1.1, 1.1), 1.1);
        // A short dwell: at speed u for D seconds, no less than u D - a D² / 2 is covered.
        let u = dwell_speed(0.4, 0.2, 5.0, 1.1);
        assert!((u * 0.2 - 1.1 * 0.04 / 2.0 - 0.4).abs() < 1e-12, "{u}");
        assert_eq!(dwell_speed(0.4, 0.0, 1.1, 1.1), 1.1);
    }

    #[test]
    fn the_mockup_bound_counts_every_leg_of_its_best_sequence() {
        let m = crate::mission::parse(include_str!("../../missions/mockup.toml"), "mockup.toml")
            .unwrap();
        let b = time_lower_bound(&m);
        // Four legs, each at least its y gap at full speed, and three dwells of 3 s.
        let cruise = (1.8 + 1.55 * 3.0) / 1.1;
        assert!(b > 9.0 + cruise, "{b}");
        // A satisfying plan exists at 17 s (tests/plan.rs); the bound is below it.
        assert!(b < 17.0, "{b}");
    }

    #[test]
    fn the_rest_of_a_flight_is_bounded_from_the_vehicles_speed() {
        let m = crate::mission::parse(include_str!("../../missions/mockup.toml"), "mockup.toml")
            .unwrap();
        let (p, v) = (Enu::new(1.0, 0.5, 1.2), Enu::new(0.0, -0.8, 0.0));
        let served = [false, false];
        let still = time_lower_bound(&m.remaining(100, p, Enu::new(0.0, 0.0, 0.0), &served, 1));
        let moving = time_lower_bound(&m.remaining(100, p, v, &served, 1));
        // A moving start may save time, never cost it; the bound stays above the dwells.
        assert!(moving <= still && moving > 9.0, "{moving} {still}");
        assert!(still - moving > 0.1, "the speed counts: {moving} {still}");
    }
}
