//! How long a replan takes, in the autopilot's time, so that its take-over comes after it is
//! ready.
//!
//! A replan costs its schedule search, which stops at a time limit, plus a part that grows
//! with the rest's samples (the QPs of the rest on the mission's grid, and the ones before
//! and after the search):
//!
//! ```text
//! cost(S) = search + a S,     a = max_i (cost_i - search_i)^+ / S_i
//! lead(S) = max(lookahead, 1.5 cost(S) + 2 / setpoint rate)
//! ```
//!
//! `a` is the most per sample any replan of this flight took beyond its search (a prior
//! before the first), so a rest of more samples, or a machine that got slower, gets a longer
//! lead; the half as much again covers the spread of one replan to the next. All in autopilot
//! seconds: a sped-up sim's clock runs faster than the planner, and one that waits for the
//! planner does not run at all meanwhile (its costs are then about 0).

/// The replan costs measured in one flight.
#[derive(Clone, Debug, Default, PartialEq)]
pub(super) struct ReplanCost {
    /// The most autopilot seconds per sample of the rest, beyond the search, so far.
    per_sample: Option<f64>,
}

/// Wall seconds per sample of the rest before any replan was measured: the mock-up's rest of
/// 340 samples replans in about 0.1 s on two cores, beyond its search.
const PRIOR_PER_SAMPLE: f64 = 0.3e-3;

impl ReplanCost {
    /// The estimated cost of a replan of `samples` samples whose search may take `search`
    /// autopilot seconds, on a clock running `rate` autopilot seconds per wall second.
    pub(super) fn estimate(&self, samples: usize, search: f64, rate: f64) -> f64 {
        let a = self.per_sample.unwrap_or(PRIOR_PER_SAMPLE * rate);
        search + a * samples as f64
    }

    /// The lead of the take-over after the trigger: the estimate half as much again, two
    /// setpoint periods for the join, at least `lookahead`.
    pub(super) fn lead(
        &self,
        samples: usize,
        search: f64,
        rate: f64,
        lookahead: f64,
        setpoint_rate: f64,
    ) -> f64 {
        lookahead.max(1.5 * self.estimate(samples, search, rate) + 2.0 / setpoint_rate)
    }

    /// A replan of `samples` samples with a search of at most `search` took `took` autopilot
    /// seconds.
    pub(super) fn measured(&mut self, samples: usize, search: f64, took: f64) {
        let a = (took - search).max(0.0) / samples.max(1) as f64;
        self.per_sample = Some(self.per_sample.map_or(a, |b| b.max(a)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lead_grows_with_the_rest_and_with_what_was_measured() {
        let mut c = ReplanCost::default();
        // Before any replan: the prior, scaled by the clock's rate.
        let first = c.estimate(340, 0.2, 2.0);
        assert!((first - (0.2 + 340.0 * 0.3e-3 * 2.0)).abs() < 1e-12);
        // A slow replan raises the estimate of every later one, by its rest's samples.
        c.measured(340, 0.2, 0.2 + 0.68);
        assert!((c.estimate(340, 0.2, 2.0) - 0.88).abs() < 1e-12);
        assert!((c.estimate(170, 0.2, 2.0) - 0.54).abs() < 1e-12);
        // A quicker one does not lower it: the slowest so far counts.
        c.measured(340, 0.2, 0.3);
        assert!((c.estimate(340, 0.2, 2.0) - 0.88).abs() < 1e-12);
        // The lead: half as much again, two setpoint periods, at least the look-ahead.
        assert!((c.lead(340, 0.2, 2.0, 0.3, 50.0) - (1.5 * 0.88 + 0.04)).abs() < 1e-12);
        assert_eq!(c.lead(0, 0.0, 2.0, 0.3, 50.0), 0.3);
    }

    #[test]
    fn against_a_sim_that_waits_the_costs_are_about_nothing() {
        let mut c = ReplanCost::default();
        c.measured(340, 0.0, 0.0);
        assert_eq!(c.estimate(340, 0.0, 2.0), 0.0);
        assert_eq!(c.lead(340, 0.0, 2.0, 0.3, 50.0), 0.3);
    }
}
