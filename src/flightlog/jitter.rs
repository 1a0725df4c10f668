//! Setpoint timing: how far each period between two setpoints sent strays from the period
//! asked for, in autopilot time. The flight reports it when it ends, and a log's summary
//! recomputes it from the setpoints recorded.

use std::fmt;

/// Setpoint timing, in autopilot time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jitter {
    /// Setpoints sent.
    pub sent: u64,
    /// The rate asked for, Hz.
    pub rate: f64,
    /// Median of `|period - 1/rate|`, ms.
    pub median_ms: f64,
    /// 99th percentile, ms.
    pub p99_ms: f64,
    /// Maximum, ms.
    pub max_ms: f64,
}

impl Jitter {
    /// Jitter of `periods` (s) against `rate`.
    pub fn of(periods: &[f64], sent: u64, rate: f64) -> Option<Self> {
        if periods.is_empty() {
            return None;
        }
        let mut dev: Vec<f64> = periods
            .iter()
            .map(|p| (p - 1.0 / rate).abs() * 1000.0)
            .collect();
        dev.sort_by(f64::total_cmp);
        let q = |f: f64| dev[((dev.len() - 1) as f64 * f).round() as usize];
        Some(Jitter {
            sent,
            rate,
            median_ms: q(0.5),
            p99_ms: q(0.99),
            max_ms: dev[dev.len() - 1],
        })
    }
}

impl fmt::Display for Jitter {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "setpoints: {} at {:.0} Hz of autopilot time; jitter |period - {:.0} ms|: median {:.2} ms, p99 {:.2} ms, max {:.2} ms",
            self.sent,
            self.rate,
            1000.0 / self.rate,
            self.median_ms,
            self.p99_ms,
            self.max_ms
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jitter_is_the_deviation_from_the_period() {
        let j = Jitter::of(&[0.020, 0.021, 0.019, 0.020, 0.030], 6, 50.0).unwrap();
        assert!((j.median_ms - 1.0).abs() < 1e-9);
        assert!((j.max_ms - 10.0).abs() < 1e-9);
        assert!(Jitter::of(&[], 0, 50.0).is_none());
    }
}
