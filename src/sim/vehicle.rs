//! The simulated multirotor: translational dynamics, attitude and thrust lags, drag, ground
//! contact, and a cascaded position/velocity controller of the PX4 kind.
//!
//! All in the autopilot's local NED frame (metres, seconds), the frame the MAVLink
//! personalities speak. Per step of `dt`:
//!
//! ```text
//! v_sp = sat_v( K_p (p_sp - p) + v_ff )                         position loop (P)
//! a_sp = sat_a( K_v e + K_i ∫e + K_d de/dt + a_ff ),  e = v_sp - v   velocity loop (PID)
//! F_sp = m (a_sp - g e_down)      thrust vector; tilt <= max_tilt, |F| within [0, T_max]
//! F   += (F_sp - F) dt / tau      first-order attitude and thrust response
//! m dv/dt = F + m g e_down - c_d (v - w) ,  dp/dt = v          drag against the wind w
//! ```
//!
//! On the ground (`p_down >= ground`) the vehicle cannot sink: downward velocity is cut and,
//! with too little thrust to lift, it rests. It counts as landed after resting for
//! `land_detect_time`.

use crate::coord::Ned;

/// Physical and controller parameters. Defaults: a 1.5 kg quadrotor that tracks the mock-up's
/// plan (1.1 m/s, 1.1 m/s²) the way a small real one does: about 0.1 m of lag at cruise.
/// `sitl/vehicle.toml` writes them all out; `handover sim --vehicle FILE` reads such a file.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleParams {
    /// Mass, kg. Default 1.5.
    pub mass: f64,
    /// Maximum total thrust, N. Default 30 (2 g).
    pub max_thrust: f64,
    /// Maximum tilt from vertical, radians. Default 0.6 (34°).
    pub max_tilt: f64,
    /// Attitude/thrust response time constant, s. Default 0.08.
    pub tau: f64,
    /// Linear drag coefficient, N/(m/s). Default 0.3.
    pub drag: f64,
    /// Position gain, 1/s. Default 1.2.
    pub kp_pos: f64,
    /// Velocity gains: proportional (1/s), integral (1/s²), derivative (-). Defaults 3.0, 0.4, 0.05.
    pub kv: [f64; 3],
    /// Horizontal and vertical speed limits of the position loop, m/s. Default 5, 3.
    pub max_speed: [f64; 2],
    /// Horizontal and vertical acceleration limits of the velocity loop, m/s². Default 5, 4.
    pub max_accel: [f64; 2],
    /// Resting time before the vehicle counts as landed, s. Default 0.5.
    pub land_detect_time: f64,
}

impl VehicleParams {
    /// Reads a vehicle file (`sitl/vehicle.toml`).
    ///
    /// # Errors
    /// The file cannot be read or is not valid (the message names the line).
    pub fn read(path: &std::path::Path) -> Result<Self, super::FileError> {
        super::file::read_toml(path)
    }
}

impl Default for VehicleParams {
    fn default() -> Self {
        VehicleParams {
            mass: 1.5,
            max_thrust: 30.0,
            max_tilt: 0.6,
            tau: 0.08,
            drag: 0.3,
            kp_pos: 1.2,
            kv: [3.0, 0.4, 0.05],
            max_speed: [5.0, 3.0],
            max_accel: [5.0, 4.0],
            land_detect_time: 0.5,
        }
    }
}

/// Gravity, m/s².
pub const G: f64 = 9.80665;

/// What the controller is asked to do (any part may be absent).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Setpoint {
    /// Position target.
    pub position: Option<Ned>,
    /// Velocity target or feed-forward.
    pub velocity: Option<Ned>,
    /// Acceleration feed-forward.
    pub acceleration: Option<Ned>,
}

/// The vehicle's state.
#[derive(Clone, Debug, PartialEq)]
pub struct Vehicle {
    /// Parameters.
    pub params: VehicleParams,
    /// Position, NED.
    pub p: Ned,
    /// Velocity, NED.
    pub v: Ned,
    /// Current thrust force vector (the attitude and thrust the motors produce), N.
    pub force: [f64; 3],
    /// The ground's `down` coordinate.
    pub ground: f64,
    /// Whether the motors run.
    pub armed: bool,
    integral: [f64; 3],
    last_error: [f64; 3],
    resting: f64,
}

fn arr(n: Ned) -> [f64; 3] {
    [n.north, n.east, n.down]
}

fn ned(a: [f64; 3]) -> Ned {
    Ned {
        north: a[0],
        east: a[1],
        down: a[2],
    }
}

/// Scales the horizontal part of `x` to at most `h` and clamps the vertical to `±v`.
fn saturate(mut x: [f64; 3], h: f64, v: f64) -> [f64; 3] {
    let n = x[0].hypot(x[1]);
    if n > h {
        x[0] *= h / n;
        x[1] *= h / n;
    }
    x[2] = x[2].clamp(-v, v);
    x
}

impl Vehicle {
    /// A vehicle resting on the ground at `p` (its `down` is the ground).
    pub fn on_ground(p: Ned, params: VehicleParams) -> Self {
        Vehicle {
            params,
            p,
            v: Ned::default(),
            force: [0.0; 3],
            ground: p.down,
            armed: false,
            integral: [0.0; 3],
            last_error: [0.0; 3],
            resting: 0.0,
        }
    }

    /// Whether it is on the ground and has rested there long enough to count as landed.
    pub fn landed(&self) -> bool {
        self.p.down >= self.ground - 1e-6 && self.resting >= self.params.land_detect_time
    }

    /// Whether it touches the ground.
    pub fn on_the_ground(&self) -> bool {
        self.p.down >= self.ground - 1e-6
    }

    /// The thrust force the controller asks for, N.
    fn control(&mut self, sp: &Setpoint, dt: f64) -> [f64; 3] {
        let pr = &self.params;
        let mut v_sp = sp.velocity.map(arr).unwrap_or([0.0; 3]);
        if let Some(target) = sp.position {
            let (t, p) = (arr(target), arr(self.p));
            for j in 0..3 {
                v_sp[j] += pr.kp_pos * (t[j] - p[j]);
            }
        }
        let v_sp = saturate(v_sp, pr.max_speed[0], pr.max_speed[1]);
        let v = arr(self.v);
        let mut a_sp = sp.acceleration.map(arr).unwrap_or([0.0; 3]);
        for j in 0..3 {
            let e = v_sp[j] - v[j];
            self.integral[j] = (self.integral[j] + e * dt).clamp(-2.0, 2.0);
            let de = (e - self.last_error[j]) / dt;
            self.last_error[j] = e;
            a_sp[j] += pr.kv[0] * e + pr.kv[1] * self.integral[j] + pr.kv[2] * de;
        }
        let a_sp = saturate(a_sp, pr.max_accel[0], pr.max_accel[1]);
        // Thrust vector: m (a - g e_down); it points up (negative down component).
        let mut f = [
            pr.mass * a_sp[0],
            pr.mass * a_sp[1],
            pr.mass * (a_sp[2] - G),
        ];
        let up = (-f[2]).max(0.0);
        let horizontal = f[0].hypot(f[1]);
        let max_h = up * pr.max_tilt.tan();
        if horizontal > max_h && horizontal > 0.0 {
            f[0] *= max_h / horizontal;
            f[1] *= max_h / horizontal;
        }
        f[2] = -up;
        let norm = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
        if norm > pr.max_thrust {
            for x in &mut f {
                *x *= pr.max_thrust / norm;
            }
        }
        f
    }

    /// Advances by `dt` under a setpoint and a wind (NED, m/s). Disarmed, the motors stop.
    pub fn step(&mut self, sp: &Setpoint, wind: Ned, dt: f64) {
        let target = if self.armed {
            self.control(sp, dt)
        } else {
            [0.0; 3]
        };
        let k = (dt / self.params.tau).min(1.0);
        for (f, t) in self.force.iter_mut().zip(target) {
            *f += (t - *f) * k;
        }
        let (m, c) = (self.params.mass, self.params.drag);
        let (v, w) = (arr(self.v), arr(wind));
        let mut a = [0.0; 3];
        for j in 0..3 {
            a[j] = (self.force[j] - c * (v[j] - w[j])) / m;
        }
        a[2] += G;
        let mut v1 = [v[0] + a[0] * dt, v[1] + a[1] * dt, v[2] + a[2] * dt];
        let mut p1 = arr(self.p);
        for j in 0..3 {
            p1[j] += 0.5 * (v[j] + v1[j]) * dt;
        }
        if p1[2] >= self.ground {
            // Ground contact: no sinking, friction stops sliding.
            p1[2] = self.ground;
            if v1[2] > 0.0 {
                v1 = [0.0, 0.0, 0.0];
            }
            let resting = v1.iter().all(|x| x.abs() < 1e-3);
            self.resting = if resting { self.resting + dt } else { 0.0 };
        } else {
            self.resting = 0.0;
        }
        self.p = ned(p1);
        self.v = ned(v1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hover_at(down: f64) -> Vehicle {
        let mut v = Vehicle::on_ground(
            Ned {
                north: 0.0,
                east: 0.0,
                down: 0.0,
            },
            VehicleParams::default(),
        );
        v.armed = true;
        v.p.down = down;
        v.force = [0.0, 0.0, -v.params.mass * G];
        v
    }

    #[test]
    fn a_one_metre_step_settles_within_documented_bounds() {
        let mut v = hover_at(-2.0);
        let sp = Setpoint {
            position: Some(Ned {
                north: 1.0,
                east: 0.0,
                down: -2.0,
            }),
            ..Setpoint::default()
        };
        let dt = 0.004;
        let mut peak: f64 = 0.0;
        let mut settled_at = None;
        for i in 0..(6.0 / dt) as usize {
            v.step(&sp, Ned::default(), dt);
            peak = peak.max(v.p.north);
            let t = i as f64 * dt;
            if (v.p.north - 1.0).abs() > 0.05 {
                settled_at = None;
            } else if settled_at.is_none() {
                settled_at = Some(t);
            }
        }
        let settled = settled_at.expect("settles");
        assert!(settled < 4.0, "within 5% after {settled} s");
        assert!(peak < 1.10, "overshoot {:.0}%", (peak - 1.0) * 100.0);
        assert!(
            (v.p.down + 2.0).abs() < 0.02,
            "holds altitude: {}",
            v.p.down
        );
    }

    #[test]
    fn it_tracks_a_moving_setpoint_with_feed_forward() {
        // 1.1 m/s along north with the velocity fed forward: small lag at cruise.
        let mut v = hover_at(-1.0);
        let dt = 0.004;
        let mut worst: f64 = 0.0;
        for i in 0..(8.0 / dt) as usize {
            let t = i as f64 * dt;
            let sp = Setpoint {
                position: Some(Ned {
                    north: 1.1 * t,
                    east: 0.0,
                    down: -1.0,
                }),
                velocity: Some(Ned {
                    north: 1.1,
                    east: 0.0,
                    down: 0.0,
                }),
                acceleration: None,
            };
            v.step(&sp, Ned::default(), dt);
            if t > 3.0 {
                worst = worst.max((v.p.north - 1.1 * t).abs());
            }
        }
        assert!(worst < 0.1, "tracking error at cruise {worst} m");
    }

    #[test]
    fn the_ground_holds_and_landing_is_detected() {
        let mut v = Vehicle::on_ground(
            Ned {
                north: 0.0,
                east: 0.0,
                down: 0.0,
            },
            VehicleParams::default(),
        );
        for _ in 0..500 {
            v.step(&Setpoint::default(), Ned::default(), 0.004);
        }
        assert_eq!(v.p.down, 0.0);
        assert!(v.landed(), "disarmed on the ground counts as landed");
        // Armed and asked to climb, it lifts off.
        v.armed = true;
        let up = Setpoint {
            position: Some(Ned {
                north: 0.0,
                east: 0.0,
                down: -1.0,
            }),
            ..Setpoint::default()
        };
        for _ in 0..1000 {
            v.step(&up, Ned::default(), 0.004);
        }
        assert!(v.p.down < -0.8 && !v.landed(), "{}", v.p.down);
    }

    #[test]
    fn wind_pushes_and_the_integrator_pulls_back() {
        let mut v = hover_at(-2.0);
        let sp = Setpoint {
            position: Some(Ned {
                north: 0.0,
                east: 0.0,
                down: -2.0,
            }),
            ..Setpoint::default()
        };
        let wind = Ned {
            north: 0.0,
            east: 4.0,
            down: 0.0,
        };
        let mut worst: f64 = 0.0;
        for _ in 0..(1.5 / 0.004) as usize {
            v.step(&sp, wind, 0.004);
            worst = worst.max(v.p.east.abs());
        }
        assert!(worst > 0.05, "a 4 m/s gust moves it ({worst} m)");
        for _ in 0..(20.0 / 0.004) as usize {
            v.step(&sp, wind, 0.004);
        }
        assert!(
            v.p.east.abs() < 0.05,
            "steady wind is rejected: {}",
            v.p.east
        );
    }
}
