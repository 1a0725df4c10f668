//! The initial trajectory: rest-to-rest moves along the tour's legs, sampled at `T_s`.
//!
//! Each straight piece of a leg is flown with a bang-coast-bang profile of the path parameter
//! (all axes scaled together, so the vehicle stays on the segment, clear of obstacles) whose
//! switching times are whole samples, so that zero-order-hold accelerations reproduce it
//! exactly: for a move `d`, with `V = min_j vmax_j/|d_j|`, `A = min_j amax_j/|d_j|` and `K_a`
//! acceleration samples, `K_c` cruise samples (`t_a = K_a T_s`, `t_c = K_c T_s`),
//!
//! ```text
//! a = d / (t_a (t_a + t_c))     for K_a samples, 0 for K_c, -a for K_a
//! ```
//!
//! with the fewest samples such that `|a| <= A|d|` and the peak speed `|d| / (t_a + t_c)`
//! `<= V|d|`: per axis within the limits, at rest at both ends. The vehicle holds still at each
//! handover point for the handover dwell (after coming through the approach point) and at each
//! station for the refill dwell, then holds in the final station until `T_N`. Slack — the
//! horizon minus what the moves and dwells need — lengthens every dwell equally, which leaves
//! the flight room for timing errors; what does not divide evenly is held at the end.

use crate::coord::Enu;
use crate::mission::Mission;
use crate::spec::Trajectory;
use crate::tour::{path_limits, SiteTour, Stop};

/// Where the guess puts its slack.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Slack {
    /// Lengthen every dwell equally (default): room for timing errors in flight.
    #[default]
    Dwells,
    /// Slow every move down, in proportion to the square root of its length (the split that
    /// minimizes the energy `12 d²/T³` of rest-to-rest moves for a given total time): the
    /// optimizer's starting point.
    Moves,
    /// Hold it all at the end.
    End,
}

/// How to build the guess.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GuessSettings {
    /// Where the slack goes.
    pub slack: Slack,
    /// When the tour does not fit the horizon, still return a trajectory: dwells shortened
    /// alike, then the moves that no longer fit dropped (holding where the vehicle is). Its
    /// robustness says how far the mission is from being satisfied. Default off (an error).
    pub best_effort: bool,
}

/// The tour squeezed into `n` samples: every dwell shortened by the same fraction, and if the
/// moves alone are too long, the vehicle stops (at rest, between two moves) where the horizon
/// ends.
fn best_effort(m: &Mission, pieces: Vec<Piece>, n: usize) -> Trajectory {
    let t = &m.timing;
    let (vmax, amax) = (m.vehicle.max_velocity, m.vehicle.max_acceleration);
    let flight: usize = pieces
        .iter()
        .map(|p| match p {
            Piece::Move(d) => {
                let (ka, kc, _) = move_samples(*d, vmax, amax, t.sample_time);
                2 * ka + kc
            }
            Piece::Brake(k, _) => *k,
            Piece::Hold(_) => 0,
        })
        .sum();
    let dwell: usize = pieces
        .iter()
        .map(|p| if let Piece::Hold(h) = p { *h } else { 0 })
        .sum();
    let keep = if dwell == 0 {
        0.0
    } else {
        (n.saturating_sub(flight) as f64 / dwell as f64).min(1.0)
    };
    let mut accel: Vec<Enu> = Vec::with_capacity(n);
    for p in &pieces {
        match p {
            Piece::Brake(k, a) => accel.extend(std::iter::repeat_n(*a, (*k).min(n))),
            Piece::Move(d) => {
                let (ka, kc, a) = move_samples(*d, vmax, amax, t.sample_time);
                if accel.len() + 2 * ka + kc > n {
                    break;
                }
                accel.extend(std::iter::repeat_n(a, ka));
                accel.extend(std::iter::repeat_n(Enu::default(), kc));
                accel.extend(std::iter::repeat_n(a * -1.0, ka));
            }
            Piece::Hold(h) => {
                let h = ((*h as f64) * keep).floor() as usize;
                accel.extend(std::iter::repeat_n(Enu::default(), h.min(n - accel.len())));
            }
        }
    }
    accel.resize(n, Enu::default());
    Trajectory::integrate_from(
        m.vehicle.start,
        m.vehicle.start_velocity,
        t.sample_time,
        &accel,
    )
}

/// Why no guess fits.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GuessError {
    /// The moves and dwells need more samples than the horizon has.
    #[error("the tour does not fit: it needs {needs:.2} s (flight {flight:.2} s + dwells {dwell:.2} s), the horizon is {horizon} s")]
    DoesNotFit {
        /// Seconds needed.
        needs: f64,
        /// Flight seconds.
        flight: f64,
        /// Dwell seconds.
        dwell: f64,
        /// The horizon.
        horizon: f64,
    },
}

/// Samples of a rest-to-rest straight move `d`: `(K_a, K_c, a)` with `a` the acceleration of
/// the first `K_a` samples (the last `K_a` use `-a`).
pub fn move_samples(d: Enu, vmax: [f64; 3], amax: [f64; 3], dt: f64) -> (usize, usize, Enu) {
    let (v, a) = path_limits(d.to_array(), vmax, amax);
    if !v.is_finite() {
        return (0, 0, Enu::default());
    }
    let ta_star = (v / a).min((1.0 / a).sqrt());
    let k0 = ((ta_star / dt) - 1e-9).ceil().max(1.0) as usize;
    let mut best: Option<(usize, usize)> = None;
    for ka in k0..k0 + 4 {
        let ta = ka as f64 * dt;
        let tc = (1.0 / v - ta).max(1.0 / (a * ta) - ta).max(0.0);
        let kc = ((tc / dt) - 1e-9).ceil().max(0.0) as usize;
        if best.is_none_or(|(bka, bkc)| 2 * ka + kc < 2 * bka + bkc) {
            best = Some((ka, kc));
        }
    }
    let (ka, kc) = best.expect("at least one candidate");
    let (ta, tc) = (ka as f64 * dt, kc as f64 * dt);
    (ka, kc, d * (1.0 / (ta * (ta + tc))))
}

/// A rest-to-rest move of `d` in exactly `2 K_a + K_c = K_min + extra` samples, the profile
/// of least energy `2 K_a T_s |a|²` within the limits.
fn move_in(d: Enu, vmax: [f64; 3], amax: [f64; 3], dt: f64, extra: usize) -> (usize, usize, Enu) {
    let (ka0, kc0, a0) = move_samples(d, vmax, amax, dt);
    if extra == 0 || ka0 == 0 {
        return (ka0, kc0, a0);
    }
    let k = 2 * ka0 + kc0 + extra;
    let (v, a) = path_limits(d.to_array(), vmax, amax);
    let mut best = (ka0, k - 2 * ka0, f64::INFINITY);
    for ka in 1..=k / 2 {
        let kc = k - 2 * ka;
        let (ta, tc) = (ka as f64 * dt, kc as f64 * dt);
        let s = 1.0 / (ta * (ta + tc));
        if s > a * (1.0 + 1e-12) || s * ta > v * (1.0 + 1e-12) {
            continue;
        }
        let energy = 2.0 * ta * s * s;
        if energy < best.2 {
            best = (ka, kc, energy);
        }
    }
    let (ta, tc) = (best.0 as f64 * dt, best.1 as f64 * dt);
    (best.0, best.1, d * (1.0 / (ta * (ta + tc))))
}

enum Piece {
    /// Come to rest from the start velocity: `K` samples of a constant acceleration.
    Brake(usize, Enu),
    Move(Enu),
    Hold(usize),
}

/// The initial trajectory along a tour.
///
/// # Errors
/// [`GuessError::DoesNotFit`] when the moves and dwells need more than the horizon.
pub fn initial(m: &Mission, tour: &SiteTour, s: &GuessSettings) -> Result<Trajectory, GuessError> {
    let t = &m.timing;
    let dt = t.sample_time;
    let (vmax, amax) = (m.vehicle.max_velocity, m.vehicle.max_acceleration);
    let mut pieces: Vec<Piece> = Vec::new();
    let mut dwell_at: Vec<usize> = Vec::new();
    let (mut flight, mut dwell) = (0usize, 0usize);
    for leg in &tour.legs {
        for w in leg.points.windows(2) {
            let (ka, kc, _) = move_samples(w[1] - w[0], vmax, amax, dt);
            flight += 2 * ka + kc;
            pieces.push(Piece::Move(w[1] - w[0]));
        }
        let n = match leg.to {
            Stop::Handover(_) => t.n_han,
            Stop::Refill(_) => t.n_rs,
            Stop::End(_) => 0,
        };
        if !matches!(leg.to, Stop::End(_)) {
            dwell_at.push(pieces.len());
            pieces.push(Piece::Hold(n));
            dwell += n;
        }
    }
    // Starting in motion (a replan in flight): brake to rest first, as hard as the limits
    // allow, and aim the first move from where the vehicle stops.
    let v0 = m.vehicle.start_velocity;
    if v0.norm() > 0.0 {
        let t_brake = v0
            .to_array()
            .iter()
            .zip(amax)
            .map(|(v, a)| v.abs() / a)
            .fold(0.0, f64::max);
        let k = ((t_brake / dt) - 1e-9).ceil().max(1.0) as usize;
        let tb = k as f64 * dt;
        let a = v0 * (-1.0 / tb);
        let shift = v0 * (0.5 * tb);
        if let Some(Piece::Move(d)) = pieces.iter_mut().find(|p| matches!(p, Piece::Move(_))) {
            let (ka, kc, _) = move_samples(*d, vmax, amax, dt);
            *d = *d - shift;
            let (ka2, kc2, _) = move_samples(*d, vmax, amax, dt);
            flight = flight + 2 * ka2 + kc2 - 2 * ka - kc;
        }
        for i in &mut dwell_at {
            *i += 1;
        }
        pieces.insert(0, Piece::Brake(k, a));
        flight += k;
    }
    let needed = flight + dwell;
    if needed > t.n && s.best_effort {
        return Ok(best_effort(m, pieces, t.n));
    }
    if needed > t.n {
        return Err(GuessError::DoesNotFit {
            needs: needed as f64 * dt,
            flight: flight as f64 * dt,
            dwell: dwell as f64 * dt,
            horizon: t.horizon,
        });
    }
    let slack = t.n - needed;
    // Extra samples per piece.
    let mut extra = vec![0usize; pieces.len()];
    match s.slack {
        Slack::Dwells if !dwell_at.is_empty() => {
            let share = slack / (dwell_at.len() + 1);
            for &i in &dwell_at {
                extra[i] = share;
            }
        }
        Slack::Moves => {
            let w: Vec<f64> = pieces
                .iter()
                .map(|p| {
                    if let Piece::Move(d) = p {
                        d.norm().sqrt()
                    } else {
                        0.0
                    }
                })
                .collect();
            let total: f64 = w.iter().sum();
            if total > 0.0 {
                for (e, wi) in extra.iter_mut().zip(&w) {
                    *e = (slack as f64 * wi / total).floor() as usize;
                }
            }
        }
        _ => {}
    }
    let mut accel: Vec<Enu> = Vec::with_capacity(t.n);
    for (p, e) in pieces.iter().zip(&extra) {
        match p {
            Piece::Brake(k, a) => accel.extend(std::iter::repeat_n(*a, *k)),
            Piece::Move(d) => {
                let (ka, kc, a) = move_in(*d, vmax, amax, dt, *e);
                accel.extend(std::iter::repeat_n(a, ka));
                accel.extend(std::iter::repeat_n(Enu::default(), kc));
                accel.extend(std::iter::repeat_n(a * -1.0, ka));
            }
            Piece::Hold(n) => accel.extend(std::iter::repeat_n(Enu::default(), n + e)),
        }
    }
    accel.resize(t.n, Enu::default());
    Ok(Trajectory::integrate_from(
        m.vehicle.start,
        m.vehicle.start_velocity,
        dt,
        &accel,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moves_land_exactly_and_respect_the_limits() {
        let dt = 0.05;
        for d in [
            Enu::new(1.0, 0.0, 0.0),
            Enu::new(-2.3, 0.7, 0.3),
            Enu::new(0.01, 0.0, 0.0),
            Enu::new(6.0, -5.0, 1.0),
        ] {
            let (vmax, amax) = ([1.1, 1.0, 0.8], [1.1, 0.9, 1.0]);
            let (ka, kc, a) = move_samples(d, vmax, amax, dt);
            let mut acc = vec![a; ka];
            acc.extend(vec![Enu::default(); kc]);
            acc.extend(vec![a * -1.0; ka]);
            let t = Trajectory::integrate(Enu::default(), dt, &acc);
            let end = *t.p.last().unwrap();
            assert!((end - d).norm() < 1e-12, "{d:?}: ended at {end:?}");
            assert!(t.v.last().unwrap().norm() < 1e-12);
            for (v, a) in t.v.iter().zip(&t.a) {
                for j in 0..3 {
                    assert!(
                        v.to_array()[j].abs() <= vmax[j] + 1e-12
                            && a.to_array()[j].abs() <= amax[j] + 1e-12
                    );
                }
            }
            // No more than a few samples slower than the continuous optimum.
            let best = crate::tour::leg_time(d.to_array(), vmax, amax);
            assert!(((2 * ka + kc) as f64 * dt) < best + 3.0 * dt, "{d:?}");
        }
    }
}
