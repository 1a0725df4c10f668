//! The `[shorthand]` part of the mission file and each `[[operators]]` table: position,
//! heading (radians or degrees, at most one, within a turn), the body, handover and behind
//! boxes (written, or derived from the shorthand), the approach boxes or sides.

use super::Checker;
use crate::coord::Enu;
use crate::mission::raw::{RawApproach, RawBox, RawOperator, RawShorthand};
use crate::mission::source::{Diagnostic, FieldPath};
use crate::mission::{Approach, Box3, Operator, Shorthand, Side};
use crate::text::did_you_mean;
use std::f64::consts::TAU;

impl Checker {
    pub(super) fn shorthand(&mut self, raw: &RawShorthand) -> Shorthand {
        let d = Shorthand::default();
        let p = FieldPath::root("shorthand");
        let mut get = |key: &str, v: Option<f64>, def: f64| match v {
            None => def,
            Some(x) => self.positive(p.key(key), x, "metres").unwrap_or(def),
        };
        let mut sh = Shorthand {
            reach: get("reach", raw.reach, d.reach),
            handover_height: get("handover_height", raw.handover_height, d.handover_height),
            handover_size: get("handover_size", raw.handover_size, d.handover_size),
            body_size: d.body_size,
            behind_depth: get("behind_depth", raw.behind_depth, d.behind_depth),
            behind_width: get("behind_width", raw.behind_width, d.behind_width),
            behind_height: get("behind_height", raw.behind_height, d.behind_height),
            approach_depth: get("approach_depth", raw.approach_depth, d.approach_depth),
            approach_margin: get("approach_margin", raw.approach_margin, d.approach_margin),
        };
        if let Some(b) = raw.body_size {
            for (j, x) in b.iter().enumerate() {
                if let Some(x) = self.positive(p.key("body_size"), *x, "metres") {
                    sh.body_size[j] = x;
                }
            }
        }
        sh
    }

    /// The operator, and whether every part of it was valid (an operator with a bad approach
    /// entry is still returned, without that entry, so that its placement can be checked).
    pub(super) fn operator(
        &mut self,
        raw: &RawOperator,
        i: usize,
        sh: &Shorthand,
    ) -> Option<(Operator, bool)> {
        let path = FieldPath::root("operators").index(i);
        self.name(&path, &raw.name);
        let position = raw
            .position
            .and_then(|p| self.finite3(path.key("position"), p));
        let heading = self.heading(&path, raw);
        let pose = position.zip(heading);
        let mut derived = Vec::new();
        let mut pick = |key: &'static str,
                        explicit: &Option<RawBox>,
                        c: &mut Checker,
                        make: &dyn Fn(Enu, f64) -> Box3| {
            match explicit {
                Some(b) => Some(c.boxed(&path.key(key), b)),
                None => pose.map(|(p, h)| {
                    derived.push(key);
                    Some(make(p, h))
                }),
            }
        };
        let body = pick("body", &raw.body, self, &|p, h| sh.body(p, h));
        let handover = pick("handover", &raw.handover, self, &|p, h| sh.handover(p, h));
        let behind = pick("behind", &raw.behind, self, &|p, h| sh.behind(p, h));
        let handover = match handover {
            Some(h) => h,
            None => {
                let has_heading = raw.heading.is_some() || raw.heading_deg.is_some();
                let missing = match (raw.position.is_some(), has_heading) {
                    (false, false) => "position and heading",
                    (false, true) => "position",
                    (true, false) => "heading",
                    (true, true) => "",
                };
                if !missing.is_empty() {
                    self.report(
                        Diagnostic::new(
                            path.clone(),
                            format!("operator \"{}\" has no handover box and no {missing} to derive one from", raw.name),
                        )
                        .fix("write handover = { min = [...], max = [...] }, or give position and heading"),
                    );
                }
                None
            }
        };
        let mut approach = Vec::new();
        let mut approach_ok = true;
        for (k, a) in raw.approach.iter().flatten().enumerate() {
            let ap = path.key("approach").index(k);
            match a {
                RawApproach::Box(b) => match self.boxed(&ap, b) {
                    Some(region) => approach.push(Approach { side: None, region }),
                    None => approach_ok = false,
                },
                RawApproach::Side(s) => match (Side::parse(s), pose) {
                    (Some(side), Some((p, h))) => {
                        derived.push("approach");
                        approach.push(Approach {
                            side: Some(side),
                            region: sh.approach(p, h, side),
                        })
                    }
                    (Some(_), None) => {
                        approach_ok = false;
                        self.report(
                            Diagnostic::new(
                                ap,
                                format!("approach \"{s}\" needs the operator's position and heading"),
                            )
                            .fix("add position = [x, y, z] and heading (radians) or heading_deg, or write the approach box"),
                        );
                    }
                    (None, _) => {
                        approach_ok = false;
                        let names: Vec<&str> = Side::ALL.iter().map(|s| s.name()).collect();
                        let mut d = Diagnostic::new(ap, format!("unknown approach side \"{s}\""));
                        d = match did_you_mean(s, &names) {
                            Some(n) => d.fix(format!("did you mean \"{n}\"?")),
                            None => d.fix(
                                "write one of \"front\", \"left\", \"right\", \"top\", or a box",
                            ),
                        };
                        self.report(d);
                    }
                },
            }
        }
        derived.dedup();
        let handover = handover?;
        let body = body.map_or(Some(None), |b| b.map(Some))?;
        let behind = behind.map_or(Some(None), |b| b.map(Some))?;
        let op = Operator {
            name: raw.name.clone(),
            position,
            heading,
            body,
            handover,
            behind,
            approach,
            derived,
        };
        Some((op, approach_ok))
    }

    /// The operator's heading in radians, from `heading` (radians) or `heading_deg` (degrees),
    /// at most one of them. A heading beyond a full turn is refused: it is almost always
    /// degrees written as radians.
    pub(super) fn heading(&mut self, path: &FieldPath, raw: &RawOperator) -> Option<f64> {
        match (raw.heading, raw.heading_deg) {
            (None, None) => None,
            (Some(_), Some(_)) => {
                self.report(
                    Diagnostic::new(
                        path.key("heading_deg"),
                        "both heading and heading_deg are given",
                    )
                    .fix("keep one of them: heading in radians or heading_deg in degrees"),
                );
                None
            }
            (Some(h), None) if !h.is_finite() => {
                self.report(
                    Diagnostic::new(path.key("heading"), format!("heading = {h} is not a finite angle"))
                        .fix("write the direction the operator faces, radians, 0 = +x, counter-clockwise"),
                );
                None
            }
            (Some(h), None) if h.abs() > TAU => {
                self.report(
                    Diagnostic::new(
                        path.key("heading"),
                        format!(
                            "heading = {h} is more than a full turn (2π rad): headings are radians"
                        ),
                    )
                    .fix(format!(
                        "did you mean {:.4} rad ({h}°)? or write heading_deg = {h}",
                        h.to_radians()
                    )),
                );
                None
            }
            (Some(h), None) => Some(h),
            (None, Some(d)) if !d.is_finite() => {
                self.report(
                    Diagnostic::new(path.key("heading_deg"), format!("heading_deg = {d} is not a finite angle"))
                        .fix("write the direction the operator faces, degrees, 0 = +x, counter-clockwise"),
                );
                None
            }
            (None, Some(d)) if d.abs() > 360.0 => {
                self.report(
                    Diagnostic::new(
                        path.key("heading_deg"),
                        format!("heading_deg = {d} is more than a full turn (360°)"),
                    )
                    .fix(format!(
                        "write the same direction within one turn: heading_deg = {}",
                        d % 360.0
                    )),
                );
                None
            }
            (None, Some(d)) => Some(d.to_radians()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::parse_one as parse;
    use super::super::tests::{mockup_with, only, problems, MOCKUP};

    #[test]
    fn a_heading_beyond_a_full_turn_suggests_radians() {
        let text = mockup_with(&[("heading = 0.0 ", "heading = 180 ")]);
        let (what, d) = only(&text);
        assert_eq!(
            what,
            "operators[1].heading: heading = 180 is more than a full turn (2π rad): headings are radians"
        );
        assert_eq!(
            d.fix.as_deref(),
            Some("did you mean 3.1416 rad (180°)? or write heading_deg = 180")
        );
        // A full turn itself, either way round, is still an angle.
        let text = mockup_with(&[("heading = 0.0 ", "heading = -6.283185307179586 ")]);
        assert!(parse(&text).is_ok());
    }

    #[test]
    fn heading_deg_is_the_heading_in_degrees() {
        let deg = mockup_with(&[("heading = 3.141592653589793", "heading_deg = 180")]);
        let a = parse(MOCKUP).unwrap();
        let b = parse(&deg).unwrap();
        assert_eq!(b.operators[0].heading, Some(std::f64::consts::PI));
        assert_eq!(a, b);
    }

    #[test]
    fn heading_and_heading_deg_together_are_refused() {
        let text = mockup_with(&[("heading = 0.0 ", "heading = 0.0\nheading_deg = 0 ")]);
        let (what, _) = only(&text);
        assert_eq!(
            what,
            "operators[1].heading_deg: both heading and heading_deg are given"
        );
        let text = mockup_with(&[("heading = 0.0 ", "heading_deg = 400 ")]);
        let (what, d) = only(&text);
        assert_eq!(
            what,
            "operators[1].heading_deg: heading_deg = 400 is more than a full turn (360°)"
        );
        assert_eq!(
            d.fix.as_deref(),
            Some("write the same direction within one turn: heading_deg = 40")
        );
    }

    #[test]
    fn paths_keep_the_index_in_the_file_after_an_invalid_operator() {
        let text = mockup_with(&[
            ("heading = 3.141592653589793", "heading = 180"),
            (
                "handover = { min = [-1.4, -0.2, 1.1], max = [-1.0, 0.2, 1.5] }",
                "handover = { min = [-1.4, -0.2, 3.8], max = [-1.0, 0.2, 4.2] }",
            ),
        ]);
        let p = problems(&text);
        let paths: Vec<String> = p.iter().map(|d| d.path.to_string()).collect();
        assert_eq!(
            paths,
            ["operators[0].heading", "operators[1].handover"],
            "{p:#?}"
        );
    }
}
