//! The scenario's faults acting at their times (an estimator failure lands the vehicle, a
//! low battery is said, a pilot takes over), and the position estimate the vehicle reports
//! and flies: the truth plus drift, an Ornstein–Uhlenbeck wander and white noise, all drawn
//! from the scenario's seeded generator.

use super::{Autopilot, Mode};
use crate::coord::Ned;
use crate::link::dialect as d;

impl Autopilot {
    /// The estimate's error now (drift since boot, plus the wander), NED.
    pub(super) fn estimate_error(&self) -> Ned {
        let d = self.config.scenario.position_drift;
        let w = self.wander;
        Ned {
            north: d[0] * self.now + w[0],
            east: d[1] * self.now + w[1],
            down: d[2] * self.now + w[2] + self.ground_drift,
        }
    }

    /// Advances the ground drift by `dt` (`ground_drift`): on an even ramp from boot until
    /// the vehicle first flies, then settling back with time constant
    /// [`GROUND_DRIFT_SETTLE`](crate::sim::scenario::GROUND_DRIFT_SETTLE):
    /// `g += -g dt / tau` once airborne.
    pub(super) fn ground_drift_step(&mut self, dt: f64) {
        let Some([down, seconds]) = self.config.scenario.ground_drift else {
            return;
        };
        if self.flew {
            self.ground_drift -= self.ground_drift * dt / crate::sim::scenario::GROUND_DRIFT_SETTLE;
        } else {
            let share = if seconds > 0.0 {
                (self.now / seconds).min(1.0)
            } else {
                1.0
            };
            self.ground_drift = down * share;
        }
    }

    /// A standard normal draw (Box–Muller).
    fn gauss(&mut self) -> f64 {
        use rand::RngExt;
        let (u1, u2): (f64, f64) = (
            self.rng.random::<f64>().max(1e-12),
            self.rng.random::<f64>(),
        );
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// Advances the wander by `dt`: `w += -w dt / tau + sigma sqrt(2 dt / tau) N(0, 1)`, whose
    /// stationary standard deviation is `sigma`.
    pub(super) fn wander_step(&mut self, dt: f64) {
        let sigma = self.config.scenario.position_wander;
        if sigma <= 0.0 {
            return;
        }
        let tau = crate::sim::scenario::WANDER_TIME;
        for j in 0..3 {
            let g = self.gauss();
            self.wander[j] += -self.wander[j] * dt / tau + sigma * (2.0 * dt / tau).sqrt() * g;
        }
    }

    /// The position the estimator reports: true + drift (+ noise, drawn per report).
    pub(super) fn estimate(&mut self) -> Ned {
        let e = self.estimate_error();
        let s = self.config.scenario.position_noise;
        let mut n = [0.0; 3];
        if s > 0.0 {
            for x in &mut n {
                *x = s * self.gauss();
            }
        }
        let p = self.vehicle.p;
        Ned {
            north: p.north + e.north + n[0],
            east: p.east + e.east + n[1],
            down: p.down + e.down + n[2],
        }
    }

    /// Acts on each of the scenario's faults once its time has come.
    pub(super) fn faults(&mut self) {
        let s = self.config.scenario.clone();
        if let Some(t) = s.estimator_failure_at {
            if self.now >= t && !self.faults_done[0] {
                self.faults_done[0] = true;
                self.text(
                    d::MavSeverity::MAV_SEVERITY_CRITICAL,
                    "Position estimate lost",
                );
                if self.vehicle.armed && !self.vehicle.on_the_ground() {
                    self.text(
                        d::MavSeverity::MAV_SEVERITY_CRITICAL,
                        "Failsafe: no position, landing",
                    );
                    self.set_mode(Mode::Land);
                }
            }
        }
        if let Some(t) = s.low_battery_at {
            if self.now >= t && !self.faults_done[1] {
                self.faults_done[1] = true;
                self.battery = self.battery.min(0.15);
                self.text(
                    d::MavSeverity::MAV_SEVERITY_WARNING,
                    "Low battery: 15% remaining",
                );
            }
        }
        if let Some(t) = s.pilot_at {
            if self.now >= t && !self.faults_done[2] {
                self.faults_done[2] = true;
                self.rc_present = true;
                self.failsafe = false;
                self.restore = None;
                self.set_mode(self.rules.pilot_mode);
                self.text(d::MavSeverity::MAV_SEVERITY_WARNING, "Pilot took control");
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::testkit::*;
    use crate::link::dialect::MavMessage as Msg;
    use crate::link::ids;
    use crate::sim::Mode;

    #[test]
    fn the_ground_drift_ramps_on_the_ground_and_settles_in_the_air() {
        use super::super::{Autopilot, AutopilotConfig};
        use crate::link::dialect as d;
        use crate::sim::{Personality, Scenario};
        let mut c = AutopilotConfig::new(Personality::Px4);
        c.scenario = Scenario {
            ground_drift: Some([-0.5, 10.0]),
            ..Scenario::default()
        };
        let ground = c.ground_z;
        let mut ap = Autopilot::new(c);
        fly(&mut ap, 4.0, None);
        // 4 s of 10 on the ground: 0.2 m "up", the truth where it was.
        assert!((ap.estimate().down - (ground - 0.2)).abs() < 1e-3);
        assert_eq!(ap.vehicle.p.down, ground);
        fly(&mut ap, 8.0, None);
        assert!(
            (ap.estimate().down - (ground - 0.5)).abs() < 1e-9,
            "it stays"
        );
        // A 2 m take-off (AMSL): the truth climbs 2 m, and once airborne the estimate comes
        // back to it, so the estimate gains 1.5 m.
        ap.handle(&cmd(
            d::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ));
        let amsl = (ap.config.origin.2 + 2.0) as f32;
        ap.handle(&cmd(
            d::MavCmd::MAV_CMD_NAV_TAKEOFF,
            [0.0, 0.0, 0.0, f32::NAN, 0.0, 0.0, amsl],
        ));
        fly(&mut ap, 10.0, None);
        assert_eq!(ap.mode, Mode::Hold, "the take-off is done");
        let truth = ap.vehicle.p.down - ground;
        assert!((truth + 2.0).abs() < 0.15, "2 m up: {truth}");
        assert!(
            (ap.estimate().down - ap.vehicle.p.down).abs() < 0.01,
            "settled"
        );
    }

    #[test]
    fn every_fault_acts_at_its_time() {
        use crate::sim::{Gust, Scenario};
        // A sideways gust pushes the vehicle off its setpoint while it blows.
        let mut ap = offboard_hover(Scenario {
            gusts: vec![Gust {
                start: 10.0,
                duration: 1.5,
                velocity: [0.0, 4.0, 0.0],
            }],
            ..Scenario::default()
        });
        let mut worst: f64 = 0.0;
        for _ in 0..(3.0 / 0.004) as usize {
            if (ap.now * 250.0).round() as i64 % 12 == 0 {
                ap.handle(&target(0.0, 0.0, -2.0));
            }
            ap.step(0.004);
            worst = worst.max(ap.vehicle.p.east.abs());
        }
        assert!(worst > 0.1, "the gust moved it {worst} m");
        // The estimator fails: the vehicle lands.
        let mut ap = offboard_hover(Scenario {
            estimator_failure_at: Some(10.0),
            ..Scenario::default()
        });
        let out = fly(&mut ap, 1.0, Some((0.0, 0.0, -2.0)));
        assert_eq!(ap.mode, Mode::Land);
        assert!(out.iter().any(|m| matches!(m, Msg::STATUSTEXT(t) if t.text.to_str().unwrap_or("").starts_with("Position estimate lost"))));
        assert!(!ap.ready());
        // A low battery is reported.
        let mut ap = offboard_hover(Scenario {
            low_battery_at: Some(10.0),
            ..Scenario::default()
        });
        fly(&mut ap, 1.0, Some((0.0, 0.0, -2.0)));
        assert!(ap.battery <= 0.15);
        // A pilot takes over: out of OFFBOARD, holding with the sticks.
        let mut ap = offboard_hover(Scenario {
            pilot_at: Some(10.0),
            ..Scenario::default()
        });
        fly(&mut ap, 3.0, Some((0.0, 0.0, -2.0)));
        assert_eq!(ap.mode, Mode::Position);
        assert!(
            (ap.vehicle.p.down + 2.0).abs() < 0.2,
            "holds, does not sink: {}",
            ap.vehicle.p.down
        );
        // A drifting estimate moves the true vehicle while the reported position stays put.
        let mut ap = offboard_hover(Scenario {
            position_drift: [0.05, 0.0, 0.0],
            ..Scenario::default()
        });
        fly(&mut ap, 4.0, Some((0.0, 0.0, -2.0)));
        let Some(Msg::LOCAL_POSITION_NED(l)) = ap.message(ids::LOCAL_POSITION_NED) else {
            panic!("a local position")
        };
        assert!(l.x.abs() < 0.1, "reported {}", l.x);
        assert!(ap.vehicle.p.north < -0.4, "true {}", ap.vehicle.p.north);
    }
}
