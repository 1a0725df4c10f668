//! Coordinate frames: the mission's local ENU frame and the autopilots' local NED frame.
//!
//! Mission files, planning, monitoring and scoring all work in [`Enu`] (x east, y north,
//! z up, metres; headings are ENU yaw, 0 = facing +x, counter-clockwise). PX4 and ArduPilot
//! speak local NED (x north, y east, z down; yaw 0 = north, clockwise). The two are distinct
//! types so that one cannot be passed where the other is expected; the only way across is
//! [`Enu::to_ned`] / [`Ned::to_enu`] and [`yaw_enu_to_ned`] / [`yaw_ned_to_enu`].
//!
//! The conversion is the fixed axis swap
//! `x_ned = y_enu`, `y_ned = x_enu`, `z_ned = -z_enu`, `yaw_ned = pi/2 - yaw_enu`;
//! where the two frames' origins differ (the anchoring rule of the flight executor), the
//! offset is applied in one frame before or after the swap, never mixed into it.

use nalgebra::{Unit, UnitQuaternion, Vector3};
use serde::Serialize;
use std::f64::consts::{FRAC_PI_2, PI};
use std::ops::{Add, Mul, Sub};

/// A point or vector in the mission's local ENU frame, metres (or m/s, m/s² for
/// velocities and accelerations).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Enu {
    /// East, metres.
    pub x: f64,
    /// North, metres.
    pub y: f64,
    /// Up, metres.
    pub z: f64,
}

/// A point or vector in an autopilot's local NED frame, metres.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Ned {
    /// North, metres.
    pub north: f64,
    /// East, metres.
    pub east: f64,
    /// Down, metres.
    pub down: f64,
}

impl Enu {
    /// A point from its three coordinates.
    pub const fn new(x: f64, y: f64, z: f64) -> Self {
        Enu { x, y, z }
    }

    /// The coordinates as an array `[x, y, z]`.
    pub const fn to_array(self) -> [f64; 3] {
        [self.x, self.y, self.z]
    }

    /// A point from an array `[x, y, z]`.
    pub const fn from_array(a: [f64; 3]) -> Self {
        Enu::new(a[0], a[1], a[2])
    }

    /// Euclidean norm.
    pub fn norm(self) -> f64 {
        (self.x * self.x + self.y * self.y + self.z * self.z).sqrt()
    }

    /// The same vector in NED: `(north, east, down) = (y, x, -z)`.
    pub fn to_ned(self) -> Ned {
        Ned {
            north: self.y,
            east: self.x,
            down: -self.z,
        }
    }
}

impl Ned {
    /// The same vector in ENU: `(x, y, z) = (east, north, -down)`.
    pub fn to_enu(self) -> Enu {
        Enu {
            x: self.east,
            y: self.north,
            z: -self.down,
        }
    }
}

impl Add for Enu {
    type Output = Enu;
    fn add(self, o: Enu) -> Enu {
        Enu::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}

impl Sub for Enu {
    type Output = Enu;
    fn sub(self, o: Enu) -> Enu {
        Enu::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}

impl Mul<f64> for Enu {
    type Output = Enu;
    fn mul(self, s: f64) -> Enu {
        Enu::new(self.x * s, self.y * s, self.z * s)
    }
}

/// Wraps an angle to `(-pi, pi]`.
pub fn wrap_angle(a: f64) -> f64 {
    let w = a.rem_euclid(2.0 * PI);
    if w > PI {
        w - 2.0 * PI
    } else {
        w
    }
}

/// ENU yaw (0 = +x east, counter-clockwise) to NED yaw (0 = north, clockwise):
/// `yaw_ned = pi/2 - yaw_enu`, wrapped to `(-pi, pi]`.
pub fn yaw_enu_to_ned(yaw_enu: f64) -> f64 {
    wrap_angle(FRAC_PI_2 - yaw_enu)
}

/// NED yaw to ENU yaw: `yaw_enu = pi/2 - yaw_ned`, wrapped to `(-pi, pi]`.
pub fn yaw_ned_to_enu(yaw_ned: f64) -> f64 {
    wrap_angle(FRAC_PI_2 - yaw_ned)
}

/// The vehicle's attitude as a quaternion `[x, y, z, w]` of its body (x forward, y left,
/// z up) in the mission frame (ENU), from MAVLink's roll, pitch and yaw (body x forward,
/// y right, z down, in NED; ZYX order):
///
/// `q = q_T ⊗ q_z(yaw) ⊗ q_y(pitch) ⊗ q_x(roll) ⊗ q_F`, where `q_T` (a half turn about
/// `(1, 1, 0)/√2`) takes NED to ENU and `q_F` (a half turn about x) takes FLU to FRD.
pub fn attitude_ned_to_enu(roll: f64, pitch: f64, yaw: f64) -> [f64; 4] {
    // nalgebra's Euler angles are applied roll, then pitch, then yaw: R = Rz Ry Rx (ZYX).
    let body_in_ned = UnitQuaternion::from_euler_angles(roll, pitch, yaw);
    let ned_to_enu =
        UnitQuaternion::from_axis_angle(&Unit::new_normalize(Vector3::new(1.0, 1.0, 0.0)), PI);
    let flu_to_frd = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI);
    let q = ned_to_enu * body_in_ned * flu_to_frd;
    [q.i, q.j, q.k, q.w]
}

/// A geodetic position: latitude and longitude in degrees (WGS 84), altitude in m AMSL.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Geodetic {
    /// Latitude, degrees north.
    pub lat: f64,
    /// Longitude, degrees east.
    pub lon: f64,
    /// Altitude, m above mean sea level.
    pub alt: f64,
}

/// WGS 84 equatorial radius, m.
const EARTH_RADIUS: f64 = 6_378_137.0;

impl Geodetic {
    /// The NED offset from `self` to `to` on the local tangent plane (equirectangular: good
    /// to a centimetre over a site of a kilometre): `north = R dlat`, `east = R cos(lat) dlon`,
    /// `down = -(alt_to - alt)`.
    pub fn offset_to(self, to: Geodetic) -> Ned {
        Ned {
            north: (to.lat - self.lat).to_radians() * EARTH_RADIUS,
            east: (to.lon - self.lon).to_radians() * EARTH_RADIUS * self.lat.to_radians().cos(),
            down: -(to.alt - self.alt),
        }
    }

    /// The position at NED offset `d` from `self` (the inverse of [`Geodetic::offset_to`]).
    pub fn moved(self, d: Ned) -> Geodetic {
        Geodetic {
            lat: self.lat + (d.north / EARTH_RADIUS).to_degrees(),
            lon: self.lon + (d.east / (EARTH_RADIUS * self.lat.to_radians().cos())).to_degrees(),
            alt: self.alt - d.down,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `v` turned by the unit quaternion `q` (`[x, y, z, w]`).
    fn turn(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[3], q[0], q[1], q[2]));
        let p = q * Vector3::from(v);
        [p.x, p.y, p.z]
    }

    #[test]
    fn attitude_in_the_mission_frame_points_the_nose_where_the_vehicle_looks() {
        let near = |a: [f64; 3], b: [f64; 3]| (0..3).all(|i| (a[i] - b[i]).abs() < 1e-12);
        // Level, facing north (NED yaw 0): nose along +y (north), up along +z.
        let q = attitude_ned_to_enu(0.0, 0.0, 0.0);
        assert!(near(turn(q, [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0]));
        assert!(near(turn(q, [0.0, 0.0, 1.0]), [0.0, 0.0, 1.0]));
        // Any yaw alone is the ENU heading of yaw_ned_to_enu.
        for yaw in [-2.0, -0.3, 0.7, 3.0] {
            let h = yaw_ned_to_enu(yaw);
            let nose = turn(attitude_ned_to_enu(0.0, 0.0, yaw), [1.0, 0.0, 0.0]);
            assert!(near(nose, [h.cos(), h.sin(), 0.0]), "{yaw}: {nose:?}");
        }
        // Nose up 0.3 rad facing north: forward is north and up.
        let nose = turn(attitude_ned_to_enu(0.0, 0.3, 0.0), [1.0, 0.0, 0.0]);
        assert!(near(nose, [0.0, 0.3f64.cos(), 0.3f64.sin()]), "{nose:?}");
        // Rolled right 0.2 rad facing north: the left side (body +y) rises.
        let left = turn(attitude_ned_to_enu(0.2, 0.0, 0.0), [0.0, 1.0, 0.0]);
        assert!(near(left, [-(0.2f64.cos()), 0.0, 0.2f64.sin()]), "{left:?}");
    }
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn geodetic_offsets_round_trip(n in -2000.0..2000.0f64, e in -2000.0..2000.0f64,
                                       d in -100.0..100.0f64, lat in -70.0..70.0f64) {
            let o = Geodetic { lat, lon: 8.5, alt: 488.0 };
            let back = o.offset_to(o.moved(Ned { north: n, east: e, down: d }));
            prop_assert!((back.north - n).abs() < 1e-3 && (back.east - e).abs() < 1e-3
                && (back.down - d).abs() < 1e-6);
        }
    }

    #[test]
    fn axes_swap_as_documented() {
        let n = Enu::new(1.0, 2.0, 3.0).to_ned();
        assert_eq!(
            n,
            Ned {
                north: 2.0,
                east: 1.0,
                down: -3.0
            }
        );
        // Facing east in ENU (yaw 0) is yaw pi/2 in NED; facing north is 0 in NED.
        assert!((yaw_enu_to_ned(0.0) - FRAC_PI_2).abs() < 1e-12);
        assert!(yaw_enu_to_ned(FRAC_PI_2).abs() < 1e-12);
        assert!((yaw_enu_to_ned(PI) - -FRAC_PI_2).abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn position_round_trip(x in -1e4..1e4f64, y in -1e4..1e4f64, z in -1e3..1e3f64) {
            let p = Enu::new(x, y, z);
            prop_assert_eq!(p.to_ned().to_enu(), p);
        }

        #[test]
        fn yaw_round_trip(yaw in -10.0..10.0f64) {
            let back = yaw_ned_to_enu(yaw_enu_to_ned(yaw));
            prop_assert!(wrap_angle(back - yaw).abs() < 1e-9);
        }

        #[test]
        fn yaw_rotates_directions_consistently(yaw in -PI..PI) {
            // The unit vector of an ENU heading, converted to NED, has the NED heading's angle.
            let dir = Enu::new(yaw.cos(), yaw.sin(), 0.0).to_ned();
            let ned_yaw = dir.east.atan2(dir.north);
            prop_assert!(wrap_angle(ned_yaw - yaw_enu_to_ned(yaw)).abs() < 1e-9);
        }
    }
}
