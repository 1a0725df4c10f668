//! The site and the paths as Foxglove scene entities, in the `site` frame (the mission frame:
//! x east, y north, z up, metres), coloured by role like `handover plot`.

use super::records::topics::FRAME_ID;
use crate::coord::Enu;
use crate::mission::{Box3, Mission};
use foxglove::messages::{
    line_primitive, Color, CubePrimitive, FrameTransform, FrameTransforms, LinePrimitive,
    LocationFix, Point3, Pose, PoseInFrame, Quaternion, SceneEntity, SceneUpdate, TextPrimitive,
    Timestamp, Vector3,
};

fn rgba(r: u8, g: u8, b: u8, a: f64) -> Color {
    Color {
        r: f64::from(r) / 255.0,
        g: f64::from(g) / 255.0,
        b: f64::from(b) / 255.0,
        a,
    }
}

/// A rotation about the vertical by `yaw` (ENU, counter-clockwise).
fn about_z(yaw: f64) -> Quaternion {
    let q = nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), yaw);
    Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    }
}

fn pose(p: Enu, yaw: f64) -> Pose {
    Pose {
        position: Some(Vector3 {
            x: p.x,
            y: p.y,
            z: p.z,
        }),
        orientation: Some(about_z(yaw)),
    }
}

fn cube(b: &Box3, color: Color) -> CubePrimitive {
    let size = b.max - b.min;
    CubePrimitive {
        pose: Some(pose(b.center(), b.yaw)),
        size: Some(Vector3 {
            x: size.x,
            y: size.y,
            z: size.z,
        }),
        color: Some(color),
    }
}

/// The 12 edges of `b`, as a line list.
fn edges(b: &Box3, color: Color) -> LinePrimitive {
    let c = b.corners();
    // Corners are ordered by (x, y, z) bits; an edge joins corners one bit apart.
    let mut points = Vec::new();
    for i in 0..8usize {
        for bit in [1usize, 2, 4] {
            let j = i ^ bit;
            if i < j {
                for k in [i, j] {
                    points.push(Point3 {
                        x: c[k].x,
                        y: c[k].y,
                        z: c[k].z,
                    });
                }
            }
        }
    }
    LinePrimitive {
        r#type: line_primitive::Type::LineList as i32,
        pose: Some(pose(Enu::default(), 0.0)),
        thickness: 2.0,
        scale_invariant: true,
        points,
        color: Some(color),
        ..Default::default()
    }
}

fn label(p: Enu, text: &str) -> TextPrimitive {
    TextPrimitive {
        pose: Some(pose(p, 0.0)),
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color: Some(rgba(20, 20, 20, 1.0)),
        text: text.to_string(),
    }
}

fn entity(id: &str, ts: Timestamp) -> SceneEntity {
    SceneEntity {
        timestamp: Some(ts),
        frame_id: FRAME_ID.to_string(),
        id: id.to_string(),
        frame_locked: true,
        ..Default::default()
    }
}

/// The site: workspace (edges), obstacles, operator bodies, handover, behind and approach
/// boxes, stations, each an entity with a label.
pub fn site(m: &Mission, ts: Timestamp) -> SceneUpdate {
    let mut entities = Vec::new();
    let mut ws = entity("workspace", ts);
    ws.lines.push(edges(&m.workspace, rgba(90, 90, 90, 1.0)));
    entities.push(ws);
    for o in &m.obstacles {
        let mut e = entity(&format!("obstacle/{}", o.name), ts);
        e.cubes.push(cube(&o.region, rgba(120, 120, 120, 0.8)));
        e.texts.push(label(o.region.center(), &o.name));
        entities.push(e);
    }
    for op in &m.operators {
        let mut e = entity(&format!("operator/{}", op.name), ts);
        e.cubes
            .extend(op.body.iter().map(|b| cube(b, rgba(150, 100, 60, 0.9))));
        e.cubes
            .extend(op.behind.iter().map(|b| cube(b, rgba(220, 60, 60, 0.2))));
        e.cubes.extend(
            op.approach
                .iter()
                .map(|a| cube(&a.region, rgba(140, 210, 120, 0.3))),
        );
        e.cubes.push(cube(&op.handover, rgba(40, 160, 60, 0.45)));
        let top = op.handover.center() + Enu::new(0.0, 0.0, 0.4);
        e.texts.push(label(top, &op.name));
        entities.push(e);
    }
    for s in &m.stations {
        let mut e = entity(&format!("station/{}", s.name), ts);
        e.cubes.push(cube(&s.region, rgba(50, 90, 220, 0.4)));
        e.texts.push(label(s.region.center(), &s.name));
        entities.push(e);
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

/// A path as a line strip entity `id` (`plan` black, `flown` orange).
pub fn path(id: &str, points: &[[f64; 3]], ts: Timestamp) -> SceneUpdate {
    let color = if id == "flown" {
        rgba(240, 130, 20, 1.0)
    } else {
        rgba(20, 20, 20, 1.0)
    };
    let mut e = entity(id, ts);
    e.lines.push(LinePrimitive {
        r#type: line_primitive::Type::LineStrip as i32,
        pose: Some(pose(Enu::default(), 0.0)),
        thickness: 3.0,
        scale_invariant: true,
        points: points
            .iter()
            .map(|p| Point3 {
                x: p[0],
                y: p[1],
                z: p[2],
            })
            .collect(),
        color: Some(color),
        ..Default::default()
    });
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![e],
    }
}

/// The vehicle's pose at `p` with attitude `q` (`[x, y, z, w]`, body FLU in ENU).
pub fn vehicle(p: [f64; 3], q: [f64; 4], ts: Timestamp) -> PoseInFrame {
    PoseInFrame {
        timestamp: Some(ts),
        frame_id: FRAME_ID.to_string(),
        pose: Some(Pose {
            position: Some(Vector3 {
                x: p[0],
                y: p[1],
                z: p[2],
            }),
            orientation: Some(Quaternion {
                x: q[0],
                y: q[1],
                z: q[2],
                w: q[3],
            }),
        }),
    }
}

/// The vehicle's body frame in the site frame, at `p` turned by `q` (`[x, y, z, w]`, ENU).
pub fn body_transform(p: [f64; 3], q: [f64; 4], body: &str, ts: Timestamp) -> FrameTransforms {
    FrameTransforms {
        transforms: vec![FrameTransform {
            timestamp: Some(ts),
            parent_frame_id: FRAME_ID.to_string(),
            child_frame_id: body.to_string(),
            translation: Some(Vector3 {
                x: p[0],
                y: p[1],
                z: p[2],
            }),
            rotation: Some(Quaternion {
                x: q[0],
                y: q[1],
                z: q[2],
                w: q[3],
            }),
        }],
    }
}

/// Where the vehicle is on Earth, `g` = latitude, longitude (degrees), altitude (m AMSL), with
/// its heading (NED yaw: clockwise from north, as `LocationFix` wants) and its ENU velocity;
/// the fix is of body frame `body` (`base_link`, `NAME/base_link` in a fleet's log).
pub fn location(
    g: [f64; 3],
    heading: Option<f64>,
    velocity_enu: [f64; 3],
    body: &str,
    ts: Timestamp,
) -> LocationFix {
    LocationFix {
        timestamp: Some(ts),
        frame_id: body.to_string(),
        latitude: g[0],
        longitude: g[1],
        altitude: g[2],
        heading,
        velocity: Some(Vector3 {
            x: velocity_enu[0],
            y: velocity_enu[1],
            z: velocity_enu[2],
        }),
        color: Some(rgba(230, 120, 20, 1.0)),
        ..LocationFix::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_box_has_twelve_edges_and_its_cube_its_size_and_turn() {
        let b = Box3 {
            min: Enu::new(0.0, 0.0, 0.0),
            max: Enu::new(2.0, 1.0, 3.0),
            yaw: std::f64::consts::FRAC_PI_2,
        };
        let l = edges(&b, rgba(0, 0, 0, 1.0));
        assert_eq!(l.points.len(), 24);
        // Every edge is as long as one of the box's sides.
        for e in l.points.chunks(2) {
            let d =
                ((e[0].x - e[1].x).powi(2) + (e[0].y - e[1].y).powi(2) + (e[0].z - e[1].z).powi(2))
                    .sqrt();
            assert!([1.0, 2.0, 3.0].iter().any(|s| (d - s).abs() < 1e-9), "{d}");
        }
        let c = cube(&b, rgba(0, 0, 0, 1.0));
        let s = c.size.unwrap();
        assert_eq!((s.x, s.y, s.z), (2.0, 1.0, 3.0));
        let q = c.pose.unwrap().orientation.unwrap();
        assert!((q.z - (std::f64::consts::FRAC_PI_4).sin()).abs() < 1e-12);
    }
}
