//! The operator shorthand: boxes derived from where a person stands and faces.
//!
//! An operator written as `position`, `heading` and `approach = ["front", ...]` gets its
//! body, handover, behind and approach boxes from the dimensions below. They are laid out in
//! the operator's own frame — `forward` along the heading, `left` 90° counter-clockwise from
//! it, `up` from the ground at `position.z` — and turned into the mission frame by the heading.
//!
//! | box      | forward                     | left                         | up                          |
//! |----------|-----------------------------|------------------------------|-----------------------------|
//! | body     | `±body_depth/2`             | `±body_width/2`              | `0 .. body_height`          |
//! | handover | `reach ± s/2`               | `±s/2`                       | `handover_height ± s/2`     |
//! | behind   | `-body_depth/2 - behind_depth .. -body_depth/2` | `±behind_width/2` | `0 .. behind_height` |
//! | front    | `reach + s/2 .. + approach_depth` | `±(s/2 + m)`           | `handover_height ± (s/2 + m)` |
//! | left     | `reach ± s/2`               | `s/2 .. s/2 + approach_depth` | `handover_height ± (s/2 + m)` |
//! | right    | `reach ± s/2`               | `-(s/2 + approach_depth) .. -s/2` | `handover_height ± (s/2 + m)` |
//! | top      | `reach ± s/2`               | `±(s/2 + m)`                 | `handover_height + s/2 .. + approach_depth` |
//!
//! with `s = handover_size`, `m = approach_margin`. The defaults reproduce the seed's mock-up
//! (`missions/mockup.toml`) exactly. A heading that is a multiple of 90° gives axis-aligned
//! boxes; any other heading gives boxes turned by the heading (`yaw`).

use super::geometry::Box3;
use crate::coord::Enu;
use serde::Serialize;
use std::f64::consts::FRAC_PI_2;

/// The dimensions of the shorthand, metres. Every field can be set in `[shorthand]`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Shorthand {
    /// Forward distance from the operator to the handover box centre. Default 0.8.
    pub reach: f64,
    /// Height of the handover box centre above the operator's feet. Default 1.3.
    pub handover_height: f64,
    /// Side of the (cubic) handover box. Default 0.4.
    pub handover_size: f64,
    /// Body box `[depth, width, height]`. Default `[0.4, 0.5, 1.9]`.
    pub body_size: [f64; 3],
    /// Depth of the behind region, from the body's back face. Default 1.3.
    pub behind_depth: f64,
    /// Width of the behind region. Default 1.6.
    pub behind_width: f64,
    /// Height of the behind region. Default 2.5.
    pub behind_height: f64,
    /// How far an approach box extends away from the handover box. Default 0.5.
    pub approach_depth: f64,
    /// How much wider than the handover box an approach box is on its other axes. Default 0.1.
    pub approach_margin: f64,
}

impl Default for Shorthand {
    fn default() -> Self {
        Shorthand {
            reach: 0.8,
            handover_height: 1.3,
            handover_size: 0.4,
            body_size: [0.4, 0.5, 1.9],
            behind_depth: 1.3,
            behind_width: 1.6,
            behind_height: 2.5,
            approach_depth: 0.5,
            approach_margin: 0.1,
        }
    }
}

/// A side from which an operator likes to be approached.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// From in front of the handover box, on the operator's line of sight.
    Front,
    /// From the operator's left.
    Left,
    /// From the operator's right.
    Right,
    /// From above the handover box.
    Top,
}

impl Side {
    /// Every side, in the order the file format lists them.
    pub const ALL: [Side; 4] = [Side::Front, Side::Left, Side::Right, Side::Top];

    /// The name used in mission files.
    pub fn name(self) -> &'static str {
        match self {
            Side::Front => "front",
            Side::Left => "left",
            Side::Right => "right",
            Side::Top => "top",
        }
    }

    /// Parses a side name.
    pub fn parse(s: &str) -> Option<Side> {
        Side::ALL.into_iter().find(|side| side.name() == s)
    }
}

/// A range on each of the operator's axes: forward, left, up (from the feet).
struct Local {
    forward: (f64, f64),
    left: (f64, f64),
    up: (f64, f64),
}

impl Shorthand {
    fn handover_local(&self) -> Local {
        let h = self.handover_size / 2.0;
        Local {
            forward: (self.reach - h, self.reach + h),
            left: (-h, h),
            up: (self.handover_height - h, self.handover_height + h),
        }
    }

    /// The body box.
    pub fn body(&self, position: Enu, heading: f64) -> Box3 {
        let [d, w, h] = self.body_size;
        place(
            position,
            heading,
            Local {
                forward: (-d / 2.0, d / 2.0),
                left: (-w / 2.0, w / 2.0),
                up: (0.0, h),
            },
        )
    }

    /// The handover box.
    pub fn handover(&self, position: Enu, heading: f64) -> Box3 {
        place(position, heading, self.handover_local())
    }

    /// The behind region.
    pub fn behind(&self, position: Enu, heading: f64) -> Box3 {
        let back = -self.body_size[0] / 2.0;
        let w = self.behind_width / 2.0;
        place(
            position,
            heading,
            Local {
                forward: (back - self.behind_depth, back),
                left: (-w, w),
                up: (0.0, self.behind_height),
            },
        )
    }

    /// The approach box on one side of the handover box.
    pub fn approach(&self, position: Enu, heading: f64, side: Side) -> Box3 {
        let hb = self.handover_local();
        let s = self.handover_size / 2.0;
        let m = self.approach_margin;
        let a = self.approach_depth;
        let wide = (-s - m, s + m);
        let tall = (hb.up.0 - m, hb.up.1 + m);
        let local = match side {
            Side::Front => Local {
                forward: (hb.forward.1, hb.forward.1 + a),
                left: wide,
                up: tall,
            },
            Side::Left => Local {
                forward: hb.forward,
                left: (s, s + a),
                up: tall,
            },
            Side::Right => Local {
                forward: hb.forward,
                left: (-s - a, -s),
                up: tall,
            },
            Side::Top => Local {
                forward: hb.forward,
                left: wide,
                up: (hb.up.1, hb.up.1 + a),
            },
        };
        place(position, heading, local)
    }
}

/// Turns a box from the operator's frame into the mission frame.
fn place(position: Enu, heading: f64, b: Local) -> Box3 {
    let z = (position.z + b.up.0, position.z + b.up.1);
    let quarter = heading / FRAC_PI_2;
    if (quarter - quarter.round()).abs() < 1e-9 {
        // A multiple of 90 degrees: exact axis-aligned bounds, no rounding noise.
        let (c, s) = match (quarter.round() as i64).rem_euclid(4) {
            0 => (1.0, 0.0),
            1 => (0.0, 1.0),
            2 => (-1.0, 0.0),
            _ => (0.0, -1.0),
        };
        let mut xs = [0.0; 4];
        let mut ys = [0.0; 4];
        for (i, (f, l)) in [
            (b.forward.0, b.left.0),
            (b.forward.0, b.left.1),
            (b.forward.1, b.left.0),
            (b.forward.1, b.left.1),
        ]
        .into_iter()
        .enumerate()
        {
            xs[i] = position.x + c * f - s * l;
            ys[i] = position.y + s * f + c * l;
        }
        let lo = |v: &[f64; 4]| v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = |v: &[f64; 4]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        return Box3::aligned(
            Enu::new(lo(&xs), lo(&ys), z.0),
            Enu::new(hi(&xs), hi(&ys), z.1),
        );
    }
    let (s, c) = heading.sin_cos();
    let fc = (b.forward.0 + b.forward.1) / 2.0;
    let lc = (b.left.0 + b.left.1) / 2.0;
    let cx = position.x + c * fc - s * lc;
    let cy = position.y + s * fc + c * lc;
    let hf = (b.forward.1 - b.forward.0) / 2.0;
    let hl = (b.left.1 - b.left.0) / 2.0;
    Box3 {
        min: Enu::new(cx - hf, cy - hl, z.0),
        max: Enu::new(cx + hf, cy + hl, z.1),
        yaw: heading,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn turned_boxes_keep_their_size_and_face_the_heading() {
        let sh = Shorthand::default();
        let p = Enu::new(0.0, 0.0, 0.0);
        let h = sh.handover(p, PI / 6.0);
        let c = h.center();
        assert!((c.x - 0.8 * (PI / 6.0).cos()).abs() < 1e-12);
        assert!((c.y - 0.8 * (PI / 6.0).sin()).abs() < 1e-12);
        assert!((h.max.x - h.min.x - 0.4).abs() < 1e-12);
        assert_eq!(h.yaw, PI / 6.0);
        // The approach box in front lies further along the heading than the handover box.
        let f = sh.approach(p, PI / 6.0, Side::Front).center();
        assert!((f.x.hypot(f.y) - 1.25).abs() < 1e-12);
    }

    #[test]
    fn left_is_counter_clockwise_from_the_heading() {
        let sh = Shorthand::default();
        // Facing +x, the left box lies at +y.
        let b = sh.approach(Enu::new(0.0, 0.0, 0.0), 0.0, Side::Left);
        assert!(b.min.y > 0.0);
        // Facing +y, the left box lies at -x.
        let b = sh.approach(Enu::new(0.0, 0.0, 0.0), FRAC_PI_2, Side::Left);
        assert!(b.max.x < 0.0);
    }
}
