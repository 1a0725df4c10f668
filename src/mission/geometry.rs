//! Boxes: the one shape a mission is made of.
//!
//! Every region of a site (workspace, obstacle, body, handover, behind, approach, station)
//! is a [`Box3`]: bounds `min`/`max` in the box's own frame, turned counter-clockwise by `yaw`
//! about the vertical axis through its centre. With `yaw = 0` it is axis aligned.
//!
//! The signed distance used everywhere is the box robustness of the mission semantics (docs/semantics.md):
//! `r_B(p) = min_j min(p^j - lo^j, hi^j - p^j)`, positive strictly inside, negative outside,
//! computed in the box's frame when it is turned.

use crate::coord::Enu;
use serde::Serialize;

/// A box in the mission frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Box3 {
    /// Lower corner in the box's own (unturned) frame, metres.
    pub min: Enu,
    /// Upper corner in the box's own (unturned) frame, metres.
    pub max: Enu,
    /// Rotation about the vertical axis through the centre, radians, counter-clockwise.
    pub yaw: f64,
}

impl Box3 {
    /// An axis-aligned box.
    pub const fn aligned(min: Enu, max: Enu) -> Self {
        Box3 { min, max, yaw: 0.0 }
    }

    /// The centre point.
    pub fn center(&self) -> Enu {
        (self.min + self.max) * 0.5
    }

    /// Half the side lengths, in the box's frame.
    pub fn half_extent(&self) -> Enu {
        (self.max - self.min) * 0.5
    }

    /// `p` expressed in the box's unturned frame (the identity when `yaw = 0`).
    fn in_box_frame(&self, p: Enu) -> Enu {
        if self.yaw == 0.0 {
            return p;
        }
        let c = self.center();
        let (s, co) = self.yaw.sin_cos();
        let (dx, dy) = (p.x - c.x, p.y - c.y);
        Enu::new(c.x + co * dx + s * dy, c.y - s * dx + co * dy, p.z)
    }

    /// The box robustness `r_B(p) = min_j min(p^j - lo^j, hi^j - p^j)` (mission semantics,
    /// "Box robustness"): the distance to the nearest face, positive inside.
    pub fn robustness(&self, p: Enu) -> f64 {
        let q = self.in_box_frame(p);
        let lo = self.min;
        let hi = self.max;
        (q.x - lo.x)
            .min(hi.x - q.x)
            .min(q.y - lo.y)
            .min(hi.y - q.y)
            .min(q.z - lo.z)
            .min(hi.z - q.z)
    }

    /// The six faces as affine functions `f_i(p) = c_i · p + d_i`, so that
    /// `r_B(p) = min_i f_i(p)` (each is the signed distance to one face, positive inside).
    pub fn faces(&self) -> [(Enu, f64); 6] {
        let (s, co) = if self.yaw == 0.0 {
            (0.0, 1.0)
        } else {
            self.yaw.sin_cos()
        };
        let c = self.center();
        // Box-frame coordinates: q_x = c_x + co (x - c_x) + s (y - c_y),
        //                        q_y = c_y - s (x - c_x) + co (y - c_y), q_z = z.
        let ux = Enu::new(co, s, 0.0);
        let uy = Enu::new(-s, co, 0.0);
        let uz = Enu::new(0.0, 0.0, 1.0);
        let dot = |a: Enu, b: Enu| a.x * b.x + a.y * b.y + a.z * b.z;
        let ox = c.x - dot(ux, c);
        let oy = c.y - dot(uy, c);
        [
            (ux, ox - self.min.x),
            (ux * -1.0, self.max.x - ox),
            (uy, oy - self.min.y),
            (uy * -1.0, self.max.y - oy),
            (uz, -self.min.z),
            (uz * -1.0, self.max.z),
        ]
    }

    /// Whether `p` lies in the closed box.
    pub fn contains(&self, p: Enu) -> bool {
        self.robustness(p) >= 0.0
    }

    /// The eight corners in the mission frame.
    pub fn corners(&self) -> [Enu; 8] {
        let c = self.center();
        let h = self.half_extent();
        let (s, co) = self.yaw.sin_cos();
        let mut out = [Enu::default(); 8];
        for (i, o) in out.iter_mut().enumerate() {
            let dx = if i & 1 == 0 { -h.x } else { h.x };
            let dy = if i & 2 == 0 { -h.y } else { h.y };
            let dz = if i & 4 == 0 { -h.z } else { h.z };
            *o = if self.yaw == 0.0 {
                Enu::new(c.x + dx, c.y + dy, c.z + dz)
            } else {
                Enu::new(c.x + co * dx - s * dy, c.y + s * dx + co * dy, c.z + dz)
            };
        }
        out
    }

    /// Whether `other` lies entirely inside this box (closed), to `tol` metres.
    pub fn contains_box(&self, other: &Box3, tol: f64) -> bool {
        other.corners().iter().all(|&p| self.robustness(p) >= -tol)
    }

    /// Whether the interiors of two boxes overlap (touching faces do not count).
    ///
    /// Separating-axis test: boxes turned only about z overlap iff their z ranges overlap
    /// and no edge normal of either footprint rectangle separates the footprints.
    pub fn overlaps(&self, other: &Box3) -> bool {
        const EPS: f64 = 1e-9;
        if self.max.z <= other.min.z + EPS || other.max.z <= self.min.z + EPS {
            return false;
        }
        let a = self.corners();
        let b = other.corners();
        for yaw in [self.yaw, other.yaw] {
            let (s, c) = yaw.sin_cos();
            for axis in [(c, s), (-s, c)] {
                let proj = |p: &Enu| p.x * axis.0 + p.y * axis.1;
                let (amin, amax) = min_max(a.iter().map(proj));
                let (bmin, bmax) = min_max(b.iter().map(proj));
                if amax <= bmin + EPS || bmax <= amin + EPS {
                    return false;
                }
            }
        }
        true
    }

    /// The point of the box nearest to `p` (axis-aligned boxes exactly; a turned box
    /// through its frame).
    pub fn nearest_point(&self, p: Enu) -> Enu {
        let q = self.in_box_frame(p);
        let clamped = Enu::new(
            q.x.clamp(self.min.x, self.max.x),
            q.y.clamp(self.min.y, self.max.y),
            q.z.clamp(self.min.z, self.max.z),
        );
        if self.yaw == 0.0 {
            return clamped;
        }
        let c = self.center();
        let (s, co) = self.yaw.sin_cos();
        let (dx, dy) = (clamped.x - c.x, clamped.y - c.y);
        Enu::new(c.x + co * dx - s * dy, c.y + s * dx + co * dy, clamped.z)
    }
}

fn min_max(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_4;

    fn unit() -> Box3 {
        Box3::aligned(Enu::new(0.0, 0.0, 0.0), Enu::new(1.0, 1.0, 1.0))
    }

    #[test]
    fn robustness_is_distance_to_nearest_face() {
        let b = unit();
        assert!((b.robustness(Enu::new(0.5, 0.5, 0.5)) - 0.5).abs() < 1e-15);
        assert!((b.robustness(Enu::new(0.9, 0.5, 0.5)) - 0.1).abs() < 1e-12);
        assert!((b.robustness(Enu::new(1.5, 0.5, 0.5)) + 0.5).abs() < 1e-12);
        assert_eq!(b.robustness(Enu::new(1.0, 0.5, 0.5)), 0.0);
    }

    #[test]
    fn turned_box_is_tested_in_its_own_frame() {
        // A 2 x 0.2 bar turned by 45 degrees: a point on the diagonal is inside,
        // a point on the unturned bar's end is not.
        let b = Box3 {
            min: Enu::new(-1.0, -0.1, 0.0),
            max: Enu::new(1.0, 0.1, 1.0),
            yaw: FRAC_PI_4,
        };
        assert!(b.contains(Enu::new(0.6, 0.6, 0.5)));
        assert!(!b.contains(Enu::new(0.9, 0.0, 0.5)));
    }

    #[test]
    fn overlap_and_containment() {
        let a = unit();
        let touching = Box3::aligned(Enu::new(1.0, 0.0, 0.0), Enu::new(2.0, 1.0, 1.0));
        let inside = Box3::aligned(Enu::new(0.2, 0.2, 0.2), Enu::new(0.8, 0.8, 0.8));
        assert!(!a.overlaps(&touching));
        assert!(a.overlaps(&inside));
        assert!(a.contains_box(&inside, 0.0));
        assert!(!inside.contains_box(&a, 0.0));
        // A diamond that only meets the unit box near a corner's diagonal gap.
        let diamond = Box3 {
            min: Enu::new(1.2, 1.2, 0.0),
            max: Enu::new(1.8, 1.8, 1.0),
            yaw: FRAC_PI_4,
        };
        assert!(!a.overlaps(&diamond));
    }

    #[test]
    fn faces_give_the_robustness() {
        let boxes = [
            unit(),
            Box3 {
                min: Enu::new(-1.0, -0.1, 0.0),
                max: Enu::new(1.0, 0.1, 1.0),
                yaw: FRAC_PI_4,
            },
            Box3 {
                min: Enu::new(2.0, 1.0, 0.5),
                max: Enu::new(3.0, 1.5, 2.0),
                yaw: -2.0,
            },
        ];
        for b in boxes {
            for i in 0..50 {
                let t = i as f64;
                let p = Enu::new(
                    (t * 0.37).sin() * 3.0,
                    (t * 0.71).cos() * 2.0,
                    (t * 0.13).sin() + 1.0,
                );
                let via = b
                    .faces()
                    .iter()
                    .map(|(c, d)| c.x * p.x + c.y * p.y + c.z * p.z + d)
                    .fold(f64::INFINITY, f64::min);
                assert!((via - b.robustness(p)).abs() < 1e-12, "{b:?} {p:?}");
            }
        }
    }

    #[test]
    fn nearest_point_clamps() {
        let b = unit();
        assert_eq!(
            b.nearest_point(Enu::new(2.0, 0.5, -1.0)),
            Enu::new(1.0, 0.5, 0.0)
        );
    }
}
