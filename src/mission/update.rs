//! Site updates in flight: an operator steps somewhere else (and turns), an obstacle moves.
//!
//! An update names what moved and where to. The operator's boxes follow the mission rules:
//! those the shorthand derived are derived again from the new position and heading; boxes the
//! file wrote move and turn with the operator (rotated about the operator's old position by
//! the change of heading, then carried by the change of position). The updated mission is
//! checked like a file: task boxes inside the workspace and clear of obstacles.
//!
//! On the wire an update is one JSON object per line:
//!
//! ```text
//! {"operator": "ho2", "position": [-2.0, 1.0, 0.0], "heading": 0.3}
//! {"obstacle": "tower", "min": [-0.2, -0.2, 0.0], "max": [0.2, 0.2, 4.5]}
//! {"at": 6.0, "operator": "ho1", "position": [2.0, 1.0, 0.0]}
//! {"serve": "ho4"}
//! ```
//!
//! `serve` is a fleet's: another vehicle left the mission, and this vehicle now serves one of
//! its operators (one of [`Mission::others`]).
//!
//! `heading` is optional (the operator keeps theirs); `at` (mission time, seconds) is for
//! update files: it says when the update happens.

use super::{Box3, Mission};
use crate::coord::Enu;
use serde::Deserialize;

/// What moved.
#[derive(Clone, Debug, PartialEq)]
pub enum Update {
    /// An operator stands at `position`, facing `heading` (ENU yaw) when given.
    Operator {
        /// The operator's name.
        name: String,
        /// Where they stand now, mission frame.
        position: Enu,
        /// Where they face now.
        heading: Option<f64>,
    },
    /// This vehicle of a fleet now serves operator `name`, whom another vehicle was to
    /// serve ([`Mission::others`]): their keep-out regions stop being obstacles and become
    /// theirs again, and they join the operators to serve.
    Serve {
        /// The operator's name.
        name: String,
    },
    /// An obstacle is now the box `min..max` (axis-aligned).
    Obstacle {
        /// The obstacle's name.
        name: String,
        /// The new box.
        region: Box3,
    },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawUpdate {
    at: Option<f64>,
    operator: Option<String>,
    obstacle: Option<String>,
    serve: Option<String>,
    position: Option<[f64; 3]>,
    heading: Option<f64>,
    min: Option<[f64; 3]>,
    max: Option<[f64; 3]>,
}

fn finite3(what: &str, v: [f64; 3]) -> Result<Enu, UpdateError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(Enu::from_array(v))
    } else {
        Err(UpdateError::Malformed(format!(
            "{what} has a value that is not a finite number"
        )))
    }
}

/// Why a site update is refused.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum UpdateError {
    /// The line is not an update: not JSON, an unknown key, a missing field, a number out of
    /// range.
    #[error("{0}")]
    Malformed(String),
    /// The mission has no operator or obstacle of that name.
    #[error("no {kind} named \"{name}\"")]
    NoSuch {
        /// `operator` or `obstacle`.
        kind: &'static str,
        /// The name given.
        name: String,
    },
    /// The operator has no position or body that the move can start from.
    #[error("operator \"{0}\" has no position or body to move from")]
    NoPosition(String),
    /// The mission after the update breaks a placement rule.
    #[error("{0}")]
    Placement(String),
}

impl Update {
    /// Parses one JSON line: the update and its `at` (mission time) when given.
    ///
    /// # Errors
    /// Not JSON, an unknown key, a missing field, a non-finite number; the message names it.
    pub fn parse(line: &str) -> Result<(Option<f64>, Update), UpdateError> {
        let r: RawUpdate = serde_json::from_str(line.trim()).map_err(|e| {
            UpdateError::Malformed(if e.is_syntax() || e.is_eof() {
                format!("not a JSON object ({e})")
            } else {
                e.to_string()
            })
        })?;
        if let Some(t) = r.at {
            if !(t.is_finite() && t >= 0.0) {
                return Err(UpdateError::Malformed(format!(
                    "\"at\" = {t} is not a mission time >= 0"
                )));
            }
        }
        if let Some(name) = r.serve {
            if r.operator.is_some()
                || r.obstacle.is_some()
                || r.position.is_some()
                || r.heading.is_some()
                || r.min.is_some()
                || r.max.is_some()
            {
                return Err(UpdateError::Malformed(
                    "a \"serve\" update names the operator and nothing else".into(),
                ));
            }
            return Ok((r.at, Update::Serve { name }));
        }
        let u = match (r.operator, r.obstacle) {
            (Some(name), None) => {
                if r.min.is_some() || r.max.is_some() {
                    return Err(UpdateError::Malformed(
                        "an operator update takes position and heading, not min/max".into(),
                    ));
                }
                let position = finite3(
                    "position",
                    r.position.ok_or_else(|| {
                        UpdateError::Malformed("an operator update needs \"position\"".into())
                    })?,
                )?;
                if let Some(h) = r.heading {
                    if !h.is_finite() {
                        return Err(UpdateError::Malformed(
                            "heading is not a finite angle".into(),
                        ));
                    }
                }
                Update::Operator {
                    name,
                    position,
                    heading: r.heading,
                }
            }
            (None, Some(name)) => {
                let min = finite3(
                    "min",
                    r.min.ok_or_else(|| {
                        UpdateError::Malformed(
                            "an obstacle update needs \"min\" and \"max\"".into(),
                        )
                    })?,
                )?;
                let max = finite3(
                    "max",
                    r.max.ok_or_else(|| {
                        UpdateError::Malformed(
                            "an obstacle update needs \"min\" and \"max\"".into(),
                        )
                    })?,
                )?;
                if !(min.x < max.x && min.y < max.y && min.z < max.z) {
                    return Err(UpdateError::Malformed(
                        "min must be below max on every axis".into(),
                    ));
                }
                Update::Obstacle {
                    name,
                    region: Box3::aligned(min, max),
                }
            }
            (Some(_), Some(_)) => {
                return Err(UpdateError::Malformed(
                    "an update names an operator or an obstacle, not both".into(),
                ))
            }
            (None, None) => {
                return Err(UpdateError::Malformed(
                    "an update names an \"operator\" or an \"obstacle\"".into(),
                ))
            }
        };
        Ok((r.at, u))
    }

    /// The update as one JSON line of the wire format ([`Update::parse`] reads it back to
    /// the same update).
    pub fn to_line(&self) -> String {
        let j = match self {
            Update::Operator {
                name,
                position: p,
                heading,
            } => {
                let mut j = serde_json::json!({"operator": name, "position": p.to_array()});
                if let Some(h) = heading {
                    j["heading"] = serde_json::json!(h);
                }
                j
            }
            Update::Serve { name } => serde_json::json!({ "serve": name }),
            Update::Obstacle { name, region } => serde_json::json!({
                "obstacle": name,
                "min": region.min.to_array(),
                "max": region.max.to_array(),
            }),
        };
        j.to_string()
    }

    /// What moved, for messages.
    pub fn describe(&self) -> String {
        match self {
            Update::Operator {
                name,
                position: p,
                heading,
            } => format!(
                "operator {name} now at ({:.2}, {:.2}, {:.2}){}",
                p.x,
                p.y,
                p.z,
                heading
                    .map(|h| format!(" facing {h:.2} rad"))
                    .unwrap_or_default()
            ),
            Update::Serve { name } => format!("now serving operator {name}"),
            Update::Obstacle { name, region } => format!(
                "obstacle {name} now ({:.2}, {:.2}, {:.2})..({:.2}, {:.2}, {:.2})",
                region.min.x, region.min.y, region.min.z, region.max.x, region.max.y, region.max.z
            ),
        }
    }
}

/// `b` turned by `dyaw` about the vertical through `pivot`, then moved by `shift`.
fn carry(b: &Box3, pivot: Enu, dyaw: f64, shift: Enu) -> Box3 {
    let c = b.center();
    let h = b.half_extent();
    let (s, co) = dyaw.sin_cos();
    let (dx, dy) = (c.x - pivot.x, c.y - pivot.y);
    let c2 = Enu::new(
        pivot.x + co * dx - s * dy + shift.x,
        pivot.y + s * dx + co * dy + shift.y,
        c.z + shift.z,
    );
    Box3 {
        min: c2 - h,
        max: c2 + h,
        yaw: crate::coord::wrap_angle(b.yaw + dyaw),
    }
}

impl Mission {
    /// The mission after update `u`.
    ///
    /// # Errors
    /// No such operator or obstacle, an operator without a position to move from, or a
    /// result that breaks the mission's rules (a task box outside the workspace or in an
    /// obstacle); the message says which.
    pub fn apply(&self, u: &Update) -> Result<Mission, UpdateError> {
        let mut m = self.clone();
        match u {
            Update::Operator {
                name,
                position,
                heading,
            } => {
                let sh = m.shorthand.clone();
                let op = m
                    .operators
                    .iter_mut()
                    .find(|o| o.name == *name)
                    .ok_or_else(|| UpdateError::NoSuch {
                        kind: "operator",
                        name: name.clone(),
                    })?;
                // Where they stood: their position, or the middle of their body at the
                // ground (people move across the ground: no vertical shift then).
                let (from, dz) = match (op.position, op.body) {
                    (Some(p), _) => (p, position.z - p.z),
                    (None, Some(b)) => (b.center(), 0.0),
                    (None, None) => return Err(UpdateError::NoPosition(name.clone())),
                };
                let h0 = op.heading.unwrap_or(0.0);
                let h1 = heading.unwrap_or(h0);
                let dyaw = h1 - h0;
                let shift = Enu::new(position.x - from.x, position.y - from.y, dz);
                let derived = |k: &str| op.derived.contains(&k);
                let (p, h) = (*position, h1);
                op.body = if derived("body") {
                    Some(sh.body(p, h))
                } else {
                    op.body.map(|b| carry(&b, from, dyaw, shift))
                };
                op.handover = if derived("handover") {
                    sh.handover(p, h)
                } else {
                    carry(&op.handover, from, dyaw, shift)
                };
                op.behind = if derived("behind") {
                    Some(sh.behind(p, h))
                } else {
                    op.behind.map(|b| carry(&b, from, dyaw, shift))
                };
                for a in &mut op.approach {
                    a.region = match a.side {
                        Some(side) => sh.approach(p, h, side),
                        None => carry(&a.region, from, dyaw, shift),
                    };
                }
                op.position = Some(p);
                op.heading = Some(h);
            }
            Update::Serve { name } => {
                let q = m
                    .others
                    .iter()
                    .position(|o| o.name == *name)
                    .ok_or_else(|| UpdateError::NoSuch {
                        kind: "operator served by another vehicle",
                        name: name.clone(),
                    })?;
                let op = m.others.remove(q);
                let theirs: Vec<String> = op
                    .keep_out()
                    .map(|(what, _)| format!("{name} {what}"))
                    .collect();
                m.obstacles.retain(|o| !theirs.contains(&o.name));
                m.operators.push(op);
            }
            Update::Obstacle { name, region } => {
                let o = m
                    .obstacles
                    .iter_mut()
                    .find(|o| o.name == *name)
                    .ok_or_else(|| UpdateError::NoSuch {
                        kind: "obstacle",
                        name: name.clone(),
                    })?;
                o.region = *region;
            }
        }
        m.check_placement()?;
        Ok(m)
    }

    /// The placement rules an update must keep: task boxes inside the workspace and clear of
    /// obstacles.
    fn check_placement(&self) -> Result<(), UpdateError> {
        let mut boxes: Vec<(String, Box3)> = Vec::new();
        for op in &self.operators {
            boxes.push((format!("the handover box of {}", op.name), op.handover));
            for (k, a) in op.approach.iter().enumerate() {
                boxes.push((format!("approach box {k} of {}", op.name), a.region));
            }
        }
        for s in &self.stations {
            boxes.push((format!("station {}", s.name), s.region));
        }
        for (what, b) in &boxes {
            if !self.workspace.contains_box(b, 1e-9) {
                return Err(UpdateError::Placement(format!(
                    "{what} would leave the workspace"
                )));
            }
            for o in &self.obstacles {
                if b.overlaps(&o.region) {
                    return Err(UpdateError::Placement(format!(
                        "{what} would overlap obstacle {}",
                        o.name
                    )));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_update_written_as_a_line_reads_back_the_same() {
        for line in [
            r#"{"operator": "ho2", "position": [-2.0, 1.25, 0.0], "heading": 0.3}"#,
            r#"{"operator": "ho1", "position": [2.0, 1.0, 0.1]}"#,
            r#"{"obstacle": "tower", "min": [-0.2, -0.2, 0.0], "max": [0.2, 0.2, 4.5]}"#,
            r#"{"serve": "ho2"}"#,
        ] {
            let (_, u) = Update::parse(line).unwrap();
            assert_eq!(Update::parse(&u.to_line()).unwrap(), (None, u));
        }
    }

    fn mockup() -> Mission {
        super::super::load(std::path::Path::new("missions/mockup.toml")).unwrap()
    }

    #[test]
    fn serving_an_operator_of_another_vehicle_makes_them_a_task_and_no_longer_keep_out() {
        let m = mockup();
        // ho2 is another vehicle's: its body and behind are keep-out, as obstacles.
        let mine = m.serving(&[true, false]);
        assert_eq!(mine.operators.len(), 1);
        assert_eq!(mine.others.len(), 1);
        let kept_out = |m: &Mission| {
            m.obstacles
                .iter()
                .filter(|o| o.name.starts_with("ho2 "))
                .count()
        };
        assert!(kept_out(&mine) > 0);
        let serve = Update::Serve { name: "ho2".into() };
        let both = mine.apply(&serve).unwrap();
        assert_eq!(
            both.operators
                .iter()
                .map(|o| o.name.as_str())
                .collect::<Vec<_>>(),
            ["ho1", "ho2"]
        );
        assert!(both.others.is_empty());
        assert_eq!(
            kept_out(&both),
            0,
            "ho2's own regions are no obstacle to the vehicle serving them"
        );
        assert_eq!(both.obstacles.len(), m.obstacles.len());
        // Twice, or someone no other vehicle serves: refused, with the reason.
        let again = both.apply(&serve).unwrap_err().to_string();
        assert!(
            again.contains("operator served by another vehicle"),
            "{again}"
        );
    }

    #[test]
    fn parses_updates_and_rejects_bad_ones_with_a_reason() {
        let (at, u) =
            Update::parse(r#"{"operator":"ho2","position":[-2,1,0],"heading":0.3}"#).unwrap();
        assert_eq!(at, None);
        assert_eq!(
            u,
            Update::Operator {
                name: "ho2".into(),
                position: Enu::new(-2.0, 1.0, 0.0),
                heading: Some(0.3)
            }
        );
        let (at, _) =
            Update::parse(r#"{"at": 6, "obstacle":"tower","min":[0,0,0],"max":[1,1,1]}"#).unwrap();
        assert_eq!(at, Some(6.0));
        for (bad, why) in [
            ("not json", "expected"),
            (r#"{"operator":"ho2"}"#, "needs \"position\""),
            (r#"{"operator":"ho2","position":[1,2]}"#, "invalid length"),
            (
                r#"{"operator":"ho2","position":[1,2,3],"speed":4}"#,
                "unknown field `speed`",
            ),
            (r#"{"position":[1,2,3]}"#, "names an \"operator\""),
            (
                r#"{"obstacle":"t","min":[1,1,1],"max":[0,2,2]}"#,
                "min must be below max",
            ),
            (
                r#"{"at":-1,"operator":"ho2","position":[1,2,3]}"#,
                "not a mission time",
            ),
        ] {
            let e = Update::parse(bad).unwrap_err();
            assert!(matches!(e, UpdateError::Malformed(_)), "{bad}: {e:?}");
            assert!(e.to_string().contains(why), "{bad}: {e}");
        }
    }

    #[test]
    fn explicit_boxes_move_and_turn_with_the_operator() {
        let m = mockup();
        let u = Update::Operator {
            name: "ho1".into(),
            position: Enu::new(2.0, 1.0, 0.0),
            heading: None,
        };
        let m2 = m.apply(&u).unwrap();
        let (a, b) = (&m.operators[0], &m2.operators[0]);
        assert!(
            (b.handover.center() - a.handover.center() - Enu::new(0.0, 1.0, 0.0)).norm() < 1e-12
        );
        assert!(
            (b.behind.unwrap().center() - a.behind.unwrap().center() - Enu::new(0.0, 1.0, 0.0))
                .norm()
                < 1e-12
        );
        assert_eq!(b.position, Some(Enu::new(2.0, 1.0, 0.0)));
        // A quarter turn: the handover box, 0.8 m in front (towards -x), ends up 0.8 m
        // towards -y, turned with the operator.
        let turned = m
            .apply(&Update::Operator {
                name: "ho1".into(),
                position: Enu::new(2.0, 0.0, 0.0),
                heading: Some(std::f64::consts::PI + std::f64::consts::FRAC_PI_2),
            })
            .unwrap();
        let c = turned.operators[0].handover.center();
        assert!((c - Enu::new(2.0, -0.8, 1.3)).norm() < 1e-9, "{c:?}");
        assert!((turned.operators[0].handover.yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        // Out of the workspace, into the tower, or nobody by that name: refused.
        let far = Update::Operator {
            name: "ho1".into(),
            position: Enu::new(2.0, 2.9, 0.0),
            heading: None,
        };
        let e = m.apply(&far).unwrap_err();
        assert!(matches!(e, UpdateError::Placement(_)), "{e:?}");
        assert!(e.to_string().contains("would leave the workspace"));
        let nobody = Update::Operator {
            name: "ho9".into(),
            position: Enu::default(),
            heading: None,
        };
        let e = m.apply(&nobody).unwrap_err();
        assert_eq!(
            e,
            UpdateError::NoSuch {
                kind: "operator",
                name: "ho9".into()
            }
        );
        assert_eq!(e.to_string(), "no operator named \"ho9\"");
    }
}
