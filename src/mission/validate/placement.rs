//! Names and places: every obstacle, station and operator has its own name; the start lies
//! inside the workspace and outside every region the vehicle must never enter; every task
//! box lies inside the workspace, clear of obstacles, and not wholly inside a body or behind
//! region.

use super::values::fmt3;
use super::Checker;
use crate::coord::Enu;
use crate::mission::raw::RawMission;
use crate::mission::source::{Diagnostic, FieldPath};
use crate::mission::{Box3, Operator, Region};
use std::collections::BTreeMap;

impl Checker {
    pub(super) fn unique_names(&mut self, raw: &RawMission) {
        let mut seen: BTreeMap<&str, String> = BTreeMap::new();
        let all = raw
            .obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| (FieldPath::root("obstacles").index(i), o.name.as_str()))
            .chain(
                raw.stations
                    .iter()
                    .enumerate()
                    .map(|(i, o)| (FieldPath::root("stations").index(i), o.name.as_str())),
            )
            .chain(
                raw.operators
                    .iter()
                    .enumerate()
                    .map(|(i, o)| (FieldPath::root("operators").index(i), o.name.as_str())),
            );
        for (path, name) in all {
            if name.trim().is_empty() {
                continue;
            }
            match seen.get(name) {
                Some(first) => {
                    let d = Diagnostic::new(
                        path.key("name"),
                        format!("the name \"{name}\" is already used by {first}"),
                    )
                    .fix("give every obstacle, station and operator its own name");
                    self.report(d);
                }
                None => {
                    seen.insert(name, path.to_string());
                }
            }
        }
    }

    /// Where things are: every vehicle's start (each at its path) is free; task boxes are
    /// reachable (inside the workspace, clear of obstacles, and not wholly inside a region the
    /// vehicle must never enter).
    pub(super) fn placement(
        &mut self,
        starts: &[(FieldPath, Enu)],
        workspace: &Box3,
        obstacles: &[Region],
        stations: &[(usize, Region)],
        operators: &[(usize, Operator)],
    ) {
        for (sp, start) in starts {
            self.start_placement(sp, *start, workspace, obstacles, operators);
        }
        self.task_boxes(workspace, obstacles, stations, operators);
    }

    /// A start strictly inside the workspace and outside every obstacle, body and behind
    /// region (any operator's).
    fn start_placement(
        &mut self,
        sp: &FieldPath,
        start: Enu,
        workspace: &Box3,
        obstacles: &[Region],
        operators: &[(usize, Operator)],
    ) {
        let r_ws = workspace.robustness(start);
        if r_ws <= 0.0 {
            self.report(
                Diagnostic::new(
                    sp.clone(),
                    format!(
                        "the start {} is not inside the workspace (by {:.3} m)",
                        fmt3(start),
                        -r_ws
                    ),
                )
                .fix("move the start inside [workspace], or widen the workspace"),
            );
        }
        // Every region the vehicle must never enter: obstacles, and every operator's body and
        // behind region.
        let people = people_of(operators);
        let keep_out = obstacles
            .iter()
            .map(|o| (format!("obstacle \"{}\"", o.name), o.region))
            .chain(people);
        for (what, b) in keep_out {
            let r = b.robustness(start);
            if r >= 0.0 {
                self.report(
                    Diagnostic::new(
                        sp.clone(),
                        format!("the start {} is inside {what} ({r:.3} m deep)", fmt3(start)),
                    )
                    .fix(format!("move the start out of {what}")),
                );
            }
        }
    }

    /// Task boxes are reachable: inside the workspace, clear of obstacles, and not wholly
    /// inside a region the vehicle must never enter.
    fn task_boxes(
        &mut self,
        workspace: &Box3,
        obstacles: &[Region],
        stations: &[(usize, Region)],
        operators: &[(usize, Operator)],
    ) {
        let people = people_of(operators);
        // Boxes the vehicle must dwell in (stations, handover boxes) and boxes it may pass
        // through (approach boxes: one of an operator's is enough, so one that cannot be
        // entered does not doom the mission on its own).
        let mut task_boxes: Vec<(FieldPath, String, Box3, bool)> = Vec::new();
        for (i, s) in stations {
            task_boxes.push((
                FieldPath::root("stations").index(*i),
                format!("station \"{}\"", s.name),
                s.region,
                true,
            ));
        }
        for (i, op) in operators {
            let p = FieldPath::root("operators").index(*i);
            let hp = if op.derived.contains(&"handover") {
                p.clone()
            } else {
                p.key("handover")
            };
            task_boxes.push((
                hp,
                format!("the handover box of \"{}\"", op.name),
                op.handover,
                true,
            ));
            for (k, a) in op.approach.iter().enumerate() {
                let ap = p.key("approach").index(k);
                let label = match a.side {
                    Some(s) => format!("the {} approach box of \"{}\"", s.name(), op.name),
                    None => format!("approach box {k} of \"{}\"", op.name),
                };
                task_boxes.push((ap, label, a.region, false));
            }
        }
        // Every region here is a box, so convex: all eight corners inside means the whole
        // box is inside.
        let inside = |b: &Box3, region: &Box3| region.contains_box(b, 1e-9);
        let entirely_inside = |path: &FieldPath, label: &str, what: &str| {
            Diagnostic::new(
                path.clone(),
                format!("{label} lies entirely inside {what}, which the vehicle must never enter"),
            )
        };
        for (path, label, b, dwell) in task_boxes {
            if !workspace.contains_box(&b, 1e-9) {
                self.report(
                    Diagnostic::new(path.clone(), format!("{label} is not inside the workspace"))
                        .fix("move or shrink the box, or widen the workspace"),
                );
            }
            for o in obstacles {
                let what = format!("obstacle \"{}\"", o.name);
                if dwell && inside(&b, &o.region) {
                    self.report(
                        entirely_inside(&path, &label, &what)
                            .fix("move the box clear of the obstacle"),
                    );
                } else if b.overlaps(&o.region) {
                    self.report(
                        Diagnostic::new(path.clone(), format!("{label} overlaps {what}"))
                            .fix("move the box clear of the obstacle"),
                    );
                }
            }
            // Touching or overlapping a body or behind region is allowed: only the part
            // outside is flown.
            if dwell {
                for (what, region) in &people {
                    if inside(&b, region) {
                        self.report(entirely_inside(&path, &label, what).fix(format!(
                            "move the box out of {what}, or correct that region's bounds"
                        )));
                    }
                }
            }
        }
    }
}

/// Every operator's body and behind region, named as messages name them.
fn people_of(operators: &[(usize, Operator)]) -> Vec<(String, Box3)> {
    operators
        .iter()
        .flat_map(|(_, op)| {
            let named = |what: &str, b: Option<Box3>| {
                b.map(|b| (format!("the {what} of \"{}\"", op.name), b))
            };
            named("body", op.body)
                .into_iter()
                .chain(named("behind region", op.behind))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::parse_one as parse;
    use super::super::tests::{mockup_with, only, problems};

    const HO1_BODY: &str = "body = { min = [1.8, -0.25, 0.0], max = [2.2, 0.25, 1.9] }";
    const HO1_HANDOVER: &str = "handover = { min = [1.0, -0.2, 1.1], max = [1.4, 0.2, 1.5] }";
    const RS1: &str = "min = [-0.25, -2.25, 0.75]\nmax = [0.25, -1.75, 1.25]";

    #[test]
    fn the_start_is_refused_in_an_obstacle_a_body_or_any_behind_region() {
        for (start, region) in [
            ("[0.0, 0.0, 1.0]", "obstacle \"tower\""),
            ("[2.0, 0.0, 1.0]", "the body of \"ho1\""),
            ("[-2.0, 0.0, 1.0]", "the body of \"ho2\""),
            ("[3.0, 0.0, 1.0]", "the behind region of \"ho1\""),
            ("[-3.0, 0.0, 1.0]", "the behind region of \"ho2\""),
        ] {
            let text = mockup_with(&[("start = [0.5, 2.0, 1.0]", &format!("start = {start}"))]);
            let (what, d) = only(&text);
            assert!(
                what.starts_with(&format!(
                    "vehicle.start: the start {}",
                    start.replace(".0", "")
                )) && what.contains(&format!(" is inside {region} (")),
                "{what}"
            );
            assert_eq!(
                d.fix.as_deref(),
                Some(format!("move the start out of {region}").as_str())
            );
        }
    }

    #[test]
    fn a_handover_box_inside_its_own_body_is_refused() {
        let text = mockup_with(&[(
            HO1_BODY,
            "body = { min = [0.9, -0.5, 0.0], max = [2.2, 0.5, 1.9] }",
        )]);
        let (what, _) = only(&text);
        assert_eq!(
            what,
            "operators[0].handover: the handover box of \"ho1\" lies entirely inside the body of \"ho1\", which the vehicle must never enter"
        );
    }

    #[test]
    fn a_handover_box_inside_another_operators_behind_region_is_refused() {
        let text = mockup_with(&[(
            "handover = { min = [-1.4, -0.2, 1.1], max = [-1.0, 0.2, 1.5] }",
            "handover = { min = [2.6, -0.2, 1.1], max = [3.0, 0.2, 1.5] }",
        )]);
        let (what, d) = only(&text);
        assert_eq!(
            what,
            "operators[1].handover: the handover box of \"ho2\" lies entirely inside the behind region of \"ho1\", which the vehicle must never enter"
        );
        assert_eq!(
            d.fix.as_deref(),
            Some(
                "move the box out of the behind region of \"ho1\", or correct that region's bounds"
            )
        );
    }

    #[test]
    fn a_station_inside_an_obstacle_gets_one_message() {
        let text = mockup_with(&[(
            "[[stations]]",
            "[[obstacles]]\nname = \"container\"\nmin = [-1.0, -2.8, 0.0]\nmax = [1.0, -1.2, 2.0]\n\n[[stations]]",
        )]);
        let (what, _) = only(&text);
        assert_eq!(
            what,
            "stations[0]: station \"rs1\" lies entirely inside obstacle \"container\", which the vehicle must never enter"
        );
        // Only partly inside: the overlap message as before.
        let text = mockup_with(&[(
            "[[stations]]",
            "[[obstacles]]\nname = \"container\"\nmin = [-1.0, -2.8, 0.0]\nmax = [1.0, -2.0, 2.0]\n\n[[stations]]",
        )]);
        let (what, _) = only(&text);
        assert_eq!(
            what,
            "stations[0]: station \"rs1\" overlaps obstacle \"container\""
        );
    }

    #[test]
    fn partial_overlap_with_a_body_or_behind_region_is_allowed() {
        // ho1's handover box reaches 0.1 m into its body; the station half into ho2's behind.
        let text = mockup_with(&[
            (
                HO1_HANDOVER,
                "handover = { min = [1.5, -0.2, 1.1], max = [1.9, 0.2, 1.5] }",
            ),
            (RS1, "min = [-2.4, -0.25, 0.75]\nmax = [-2.0, 0.25, 1.25]"),
        ]);
        let m = parse(&text).unwrap();
        assert!(m.operators[0]
            .handover
            .overlaps(m.operators[0].body.as_ref().unwrap()));
        // Touching the region from inside still counts as inside.
        let text = mockup_with(&[(
            HO1_HANDOVER,
            "handover = { min = [1.8, -0.2, 1.1], max = [2.2, 0.2, 1.5] }",
        )]);
        let (what, _) = only(&text);
        assert!(
            what.ends_with(
                "lies entirely inside the body of \"ho1\", which the vehicle must never enter"
            ),
            "{what}"
        );
    }

    #[test]
    fn turned_boxes_are_judged_by_their_corners() {
        // ho2's behind region narrowed to 1.0 x 2.0 m around (-2.8, 0), and ho1's handover box
        // moved there: a 0.8 m square turned by 45°. Its bounds before turning fit (0.4 m
        // from the centre), its corners (0.57 m from the centre) do not.
        let behind = "behind = { min = [-3.5, -0.8, 0.0], max = [-2.2, 0.8, 2.5] }";
        let narrow = "behind = { min = [-3.3, -1.0, 0.0], max = [-2.3, 1.0, 2.5] }";
        let turned =
            "handover = { min = [-3.2, -0.4, 1.1], max = [-2.4, 0.4, 1.5], yaw = 0.7853981633974483 }";
        let text = mockup_with(&[(HO1_HANDOVER, turned), (behind, narrow)]);
        assert!(parse(&text).is_ok(), "{:#?}", parse(&text).err());
        // The region turned with the square: inside.
        let narrow_turned = "behind = { min = [-3.3, -1.0, 0.0], max = [-2.3, 1.0, 2.5], yaw = 0.7853981633974483 }";
        let text = mockup_with(&[(HO1_HANDOVER, turned), (behind, narrow_turned)]);
        let (what, _) = only(&text);
        assert_eq!(
            what,
            "operators[0].handover: the handover box of \"ho1\" lies entirely inside the behind region of \"ho2\", which the vehicle must never enter"
        );
        // A shorthand operator turned by 30°, its handover box inside its own (large) body.
        let text = mockup_with(&[
            ("heading = 0.0 ", "heading_deg = 30 "),
            (
                "body = { min = [-2.2, -0.25, 0.0], max = [-1.8, 0.25, 1.9] }\nhandover = { min = [-1.4, -0.2, 1.1], max = [-1.0, 0.2, 1.5] }\n",
                "",
            ),
            ("[workspace]", "[shorthand]\nbody_size = [2.0, 1.0, 1.9]\n\n[workspace]"),
        ]);
        let p = problems(&text);
        assert!(
            p.iter().any(|d| d.path.to_string() == "operators[1]"
                && d.message == "the handover box of \"ho2\" lies entirely inside the body of \"ho2\", which the vehicle must never enter"),
            "{p:#?}"
        );
    }
}
