//! The `[frame]`, `[timing]` and `[vehicle]` parts of the mission file, and whether the
//! shortest valid sequence's dwells fit in the horizon.

use super::values::AXES;
use super::Checker;
use crate::coord::{Enu, Geodetic};
use crate::mission::raw::{RawFrame, RawMission, RawVehicle};
use crate::mission::source::{Diagnostic, FieldPath};
use crate::mission::{Mission, Timing, Vehicle};

impl Checker {
    pub(super) fn origin(&mut self, f: &RawFrame) -> Option<Geodetic> {
        let path = FieldPath::root("frame");
        let mut ok = true;
        for (key, v, range) in [("lat", f.lat, 90.0), ("lon", f.lon, 180.0)] {
            if !(v.is_finite() && v.abs() <= range) {
                ok = false;
                self.report(
                    Diagnostic::new(
                        path.clone().key(key),
                        format!("{key} = {v} is not between -{range} and {range} degrees"),
                    )
                    .fix("give the mission origin in decimal degrees (WGS 84)"),
                );
            }
        }
        if !(f.alt.is_finite() && (-500.0..=9000.0).contains(&f.alt)) {
            ok = false;
            self.report(
                Diagnostic::new(
                    path.key("alt"),
                    format!("alt = {} m is not a ground altitude AMSL", f.alt),
                )
                .fix("give the altitude of the mission's z = 0 in metres above mean sea level"),
            );
        }
        ok.then_some(Geodetic {
            lat: f.lat,
            lon: f.lon,
            alt: f.alt,
        })
    }

    pub(super) fn timing(&mut self, raw: &RawMission) -> Option<Timing> {
        let t = &raw.timing;
        let p = FieldPath::root("timing");
        let horizon = self.positive(p.key("horizon"), t.horizon, "seconds");
        let ts = self.positive(p.key("sample_time"), t.sample_time, "seconds");
        let han = self.positive(p.key("handover_time"), t.handover_time, "seconds");
        let rs = self.positive(p.key("refill_time"), t.refill_time, "seconds");
        let app = t.approach_window.unwrap_or(2.0);
        let app = if !app.is_finite() || app < 0.0 {
            self.report(
                Diagnostic::new(
                    p.key("approach_window"),
                    format!("must be 0 or a positive number of seconds, not {app}"),
                )
                .fix("write 0 (the approach box must hold as the handover starts) or more"),
            );
            None
        } else {
            Some(app)
        };
        let ts = ts?;
        let n = horizon.and_then(|h| self.samples(p.key("horizon"), h, ts, 1));
        let n_han = han.and_then(|h| self.samples(p.key("handover_time"), h, ts, 1));
        let n_rs = rs.and_then(|h| self.samples(p.key("refill_time"), h, ts, 1));
        let n_app = app.and_then(|h| self.samples(p.key("approach_window"), h, ts, 0));
        Some(Timing {
            horizon: horizon?,
            sample_time: ts,
            handover_time: han?,
            refill_time: rs?,
            approach_window: app?,
            n: n?,
            n_han: n_han?,
            n_rs: n_rs?,
            n_app: n_app?,
        })
    }

    /// `[vehicle]`, or one `[[vehicles]]` entry at `p`.
    pub(super) fn vehicle(&mut self, v: &RawVehicle, p: &FieldPath) -> Option<Vehicle> {
        let start = v
            .start
            .iter()
            .all(|x| x.is_finite())
            .then(|| Enu::from_array(v.start));
        let mut limits = |key: &str, vals: [f64; 3], unit: &str| -> Option<[f64; 3]> {
            let mut ok = true;
            for (j, x) in vals.iter().enumerate() {
                if !x.is_finite() || *x <= 0.0 {
                    ok = false;
                    self.report(
                        Diagnostic::new(
                            p.key(key),
                            format!("the {} limit must be a positive number of {unit}, not {x}", AXES[j]),
                        )
                        .fix(format!("write a value greater than 0 {unit} (one number applies to every axis)")),
                    );
                }
            }
            ok.then_some(vals)
        };
        let vmax = limits("max_velocity", v.max_velocity.per_axis(), "m/s");
        let amax = limits("max_acceleration", v.max_acceleration.per_axis(), "m/s²");
        let capacity = if v.capacity < 1 {
            self.report(
                Diagnostic::new(
                    p.key("capacity"),
                    format!("the vehicle must carry at least 1 tool, not {}", v.capacity),
                )
                .fix("write capacity = 1 or more"),
            );
            None
        } else {
            Some(v.capacity as usize)
        };
        Some(Vehicle {
            start: start?,
            max_velocity: vmax?,
            max_acceleration: amax?,
            capacity: capacity?,
            tools_at_start: capacity?,
            start_velocity: Enu::default(),
        })
    }

    /// The shortest valid sequence — every handover, the fewest refills, the end — must fit:
    /// `n_ops n_han + (ceil(n_ops / C) - 1) n_rs <= N`. For a fleet of `V` vehicles, the
    /// busiest serves at least `k = ceil(n_ops / V)` operators, with at most the largest
    /// capacity: `k n_han + (ceil(k / C_max) - 1) n_rs <= N`.
    pub(super) fn dwells_fit(&mut self, m: &Mission, fleet: &[Vehicle]) {
        let t = &m.timing;
        let ops = m.operators.len().div_ceil(fleet.len().max(1));
        if ops == 0 {
            return;
        }
        let capacity = fleet.iter().map(|v| v.capacity).max().unwrap_or(1).max(1);
        let refills = ops.div_ceil(capacity) - 1;
        let need = ops
            .saturating_mul(t.n_han)
            .saturating_add(refills.saturating_mul(t.n_rs));
        let busiest = if fleet.len() > 1 {
            format!(" on the busiest of {} vehicles", fleet.len())
        } else {
            String::new()
        };
        if need > t.n {
            let secs = need as f64 * t.sample_time;
            self.report(
                Diagnostic::new(
                    FieldPath::root("timing").key("horizon"),
                    format!(
                        "the dwells alone need {secs:.2} s ({ops} handover(s) of {} s and {refills} refill(s) of {} s{busiest}) but the horizon is {} s",
                        t.handover_time, t.refill_time, t.horizon
                    ),
                )
                .fix("lengthen the horizon, shorten the dwells, or raise the capacity"),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{mockup_with, only};

    #[test]
    fn dwells_that_do_not_fit_the_horizon_are_refused_on_the_horizon() {
        let (said, d) = only(&mockup_with(&[("horizon = 23.0 ", "horizon = 2.0 ")]));
        assert!(
            said.starts_with("timing.horizon: the dwells alone need"),
            "{said}"
        );
        assert!(d.fix.unwrap().contains("lengthen the horizon"));
    }

    #[test]
    fn a_sample_time_that_does_not_divide_a_duration_names_the_duration() {
        let (said, d) = only(&mockup_with(&[("horizon = 23.0 ", "horizon = 23.01 ")]));
        assert!(
            said.starts_with("timing.horizon: 23.01 s is not a whole number of samples of 0.05 s"),
            "{said}"
        );
        assert_eq!(
            d.fix.as_deref(),
            Some("use a multiple of sample_time, e.g. 23 or 23.05")
        );
    }

    #[test]
    fn a_zero_capacity_is_refused() {
        let text = super::super::tests::MOCKUP;
        let line = text
            .lines()
            .find(|l| l.trim_start().starts_with("capacity"))
            .expect("the mock-up gives a capacity");
        let (said, _) = only(&mockup_with(&[(line, "capacity = 0")]));
        assert_eq!(
            said,
            "vehicle.capacity: the vehicle must carry at least 1 tool, not 0"
        );
    }
}
