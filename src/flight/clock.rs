//! The mission clock follows the autopilot's own time (`time_boot_ms`), not the wall clock,
//! so a companion flies correctly against a sped-up sim or PX4's `SIM_SPEED_FACTOR`.
//!
//! Between telemetry messages the autopilot's time is extrapolated at the measured rate:
//! `t_ap(now) = b_last + (now - w_last) · r`, where `r = (b_last - b_first) / (w_last -
//! w_first)` over the whole connection (a long baseline: arrival jitter averages out).
//!
//! Against a sim that waits for the planner (`demo --sim-waits-for-plans`) the clock is
//! paused while the companion plans: autopilot time stands still, and on resuming the wall
//! time paused is taken out of both ends of the rate's baseline.

use std::time::{Duration, Instant};

/// Wall time before the rate is measured rather than assumed 1.
const BASELINE: Duration = Duration::from_millis(300);

/// Autopilot time, seconds since its boot, as seen from here.
#[derive(Clone, Copy, Debug)]
pub struct Clock {
    first: Option<(f64, Instant)>,
    last: Option<(f64, Instant)>,
    rate: f64,
    /// Since when the clock stands still (wall time), while paused.
    paused: Option<Instant>,
}

impl Default for Clock {
    fn default() -> Self {
        Clock {
            first: None,
            last: None,
            rate: 1.0,
            paused: None,
        }
    }
}

impl Clock {
    /// Notes an autopilot timestamp received at wall time `at`. A timestamp that goes back
    /// by more than a second (the autopilot rebooted) restarts the measurement.
    pub fn observe(&mut self, boot_ms: u32, at: Instant) {
        // Heard while paused: as if at the pause (the wall time after it is taken out).
        let at = self.paused.map_or(at, |p| at.min(p));
        let b = f64::from(boot_ms) / 1000.0;
        if let Some((lb, _)) = self.last {
            if b + 1.0 < lb {
                *self = Clock {
                    paused: self.paused,
                    ..Clock::default()
                };
            } else if b < lb {
                return;
            }
        }
        let (b0, w0) = *self.first.get_or_insert((b, at));
        let wall = at.saturating_duration_since(w0);
        if wall >= BASELINE && b > b0 {
            self.rate = (b - b0) / wall.as_secs_f64();
        }
        self.last = Some((b, at));
    }

    /// Whether the rate has been measured (timestamps over at least 0.3 s of wall time).
    pub fn measured(&self) -> bool {
        match (self.first, self.last) {
            (Some((_, w0)), Some((_, w1))) => w1.saturating_duration_since(w0) >= BASELINE,
            _ => false,
        }
    }

    /// Autopilot seconds per wall second.
    pub fn rate(&self) -> f64 {
        self.rate
    }

    /// Stops the clock at wall time `at` (a sim that waits for the planner stops its own).
    pub fn pause(&mut self, at: Instant) {
        self.paused.get_or_insert(at);
    }

    /// Runs the clock on from where it stood, at wall time `at`.
    pub fn resume(&mut self, at: Instant) {
        let Some(p) = self.paused.take() else { return };
        let gap = at.saturating_duration_since(p);
        for (_, w) in self.first.iter_mut().chain(self.last.iter_mut()) {
            *w += gap;
        }
    }

    /// Autopilot time at wall time `at`, s (0 before any timestamp).
    pub fn at(&self, at: Instant) -> f64 {
        let at = self.paused.map_or(at, |p| at.min(p));
        match self.last {
            Some((b, w)) => b + at.saturating_duration_since(w).as_secs_f64() * self.rate,
            None => 0.0,
        }
    }

    /// The newest autopilot timestamp heard, s (0 before any): a time the autopilot has
    /// certainly reached, where [`Clock::now`] may run ahead of an autopilot that slowed down.
    pub fn heard(&self) -> f64 {
        self.last.map_or(0.0, |(b, _)| b)
    }

    /// Autopilot time now.
    pub fn now(&self) -> f64 {
        self.at(Instant::now())
    }

    /// The wall time that `seconds` of autopilot time take.
    pub fn wall(&self, seconds: f64) -> Duration {
        Duration::try_from_secs_f64((seconds / self.rate).clamp(0.0, 1e6)).unwrap_or_default()
    }
}

/// `x` seconds as a `Duration`, saturating (settings are checked; this is the backstop
/// that keeps a conversion from panicking).
pub fn seconds(x: f64) -> Duration {
    Duration::try_from_secs_f64(x.max(0.0)).unwrap_or(Duration::MAX / 4)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn follows_a_sim_running_five_times_faster() {
        let w0 = Instant::now();
        let mut c = Clock::default();
        assert_eq!(c.rate(), 1.0);
        for i in 0..=50u32 {
            // Every 20 ms of wall time, 100 ms of autopilot time, from 7 s after boot.
            c.observe(
                7000 + 100 * i,
                w0 + Duration::from_millis(20 * u64::from(i)),
            );
        }
        assert!((c.rate() - 5.0).abs() < 1e-9, "rate {}", c.rate());
        let end = w0 + Duration::from_millis(1000);
        assert!((c.at(end) - 12.0).abs() < 1e-9);
        // What was heard is the newest timestamp; now runs on from it at the rate.
        assert_eq!(c.heard(), 12.0);
        assert!((c.at(end + Duration::from_millis(100)) - 12.5).abs() < 1e-9);
        assert_eq!(c.wall(1.0), Duration::from_millis(200));
        // An older timestamp (reordered) is ignored; a reboot restarts.
        c.observe(11_000, end);
        assert!((c.at(end) - 12.0).abs() < 1e-9);
        c.observe(500, end);
        assert_eq!(c.rate(), 1.0);
        assert!((c.at(end) - 0.5).abs() < 1e-9);
    }

    #[test]
    fn a_paused_clock_stands_still_and_runs_on_at_the_same_rate() {
        let w0 = Instant::now();
        let ms = |x: u64| w0 + Duration::from_millis(x);
        let mut c = Clock::default();
        for i in 0..=50u32 {
            c.observe(100 * i, ms(20 * u64::from(i)));
        }
        // Paused at 1.0 s of wall time (5.0 s of autopilot time) for 2 s: it stands still,
        // and what is heard meanwhile counts as heard at the pause.
        c.pause(ms(1000));
        assert!((c.at(ms(2500)) - 5.0).abs() < 1e-9);
        c.observe(5000, ms(2000));
        assert!((c.at(ms(2900)) - 5.0).abs() < 1e-9);
        c.resume(ms(3000));
        // On again from 5.0 s at 5x, and the rate is still 5 when the sim runs on.
        assert!((c.at(ms(3100)) - 5.5).abs() < 1e-9);
        c.observe(5500, ms(3100));
        assert!((c.rate() - 5.0).abs() < 1e-9, "rate {}", c.rate());
    }
}
