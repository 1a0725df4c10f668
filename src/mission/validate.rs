//! From text to a checked [`Mission`], reporting every problem at once.
//!
//! Order: TOML syntax (stops here on error) → unknown keys (all of them, with suggestions) →
//! serde types → the semantic rules below, each as a [`Diagnostic`] on the field at fault.
//! Rules (also in `docs/mission-format.md`):
//! - times finite and positive (`approach_window` may be 0); `horizon`, `handover_time`,
//!   `refill_time`, `approach_window` whole numbers of `sample_time` (`T / T_s` within 1e-9 of
//!   its rounding — never `fmod`, which misjudges 23 / 0.05);
//! - the dwells of the shortest valid sequence fit in the horizon;
//! - every box has `min < max` on every axis, finite numbers;
//! - the start lies strictly inside the workspace and outside every obstacle, body and behind
//!   region (every operator's);
//! - handover, approach and station boxes lie inside the workspace and overlap no obstacle;
//! - no handover or station box lies entirely inside an obstacle, a body or a behind region
//!   (any operator's): the vehicle could never dwell there;
//! - an operator's heading is `heading` (radians, `|h| <= 2π`) or `heading_deg` (degrees,
//!   `|h| <= 360`), not both;
//! - positive velocity and acceleration limits; capacity at least 1;
//! - at least one station and one operator; names unique across obstacles, stations and
//!   operators; every operator has a handover box, written or derived from the shorthand.

use super::raw::{RawApproach, RawBox, RawMission, RawShorthand, KEYS};
use super::source::{Diagnostic, FieldPath, Source};
use super::{Approach, Box3, Mission, Operator, Region, Shorthand, Side, Timing, Vehicle};
use crate::coord::Enu;
use crate::text::did_you_mean;
use std::collections::BTreeMap;
use std::f64::consts::TAU;

/// The most samples any duration may have (`10^7`: 5.8 days at 50 ms).
const MAX_SAMPLES: usize = 10_000_000;

/// Tolerance for "a whole number of samples".
const WHOLE_SAMPLES_TOL: f64 = 1e-9;

pub(super) fn parse(text: &str) -> Result<Mission, Vec<Diagnostic>> {
    let source = Source::parse(text).map_err(|d| vec![d])?;
    let unknown = source.unknown_keys(&KEYS);
    let raw = deserialize(text, &source, &unknown);
    let mut problems: Vec<Diagnostic> = unknown.into_iter().map(|(_, d)| d).collect();
    let mission = match raw {
        Ok(raw) => {
            let mut c = Checker::default();
            let m = c.mission(&raw);
            problems.extend(c.problems);
            m
        }
        Err(d) => {
            problems.push(d);
            None
        }
    };
    for d in &mut problems {
        if d.at.is_none() {
            d.at = Some(source.locate(&d.path));
        }
    }
    problems.sort_by_key(|d| d.at);
    match mission {
        Some(m) if problems.is_empty() => Ok(m),
        _ => Err(problems),
    }
}

/// Serde pass. With unknown keys present, they are dropped first so that the rest of the file
/// is still checked in the same run.
fn deserialize(
    text: &str,
    source: &Source<'_>,
    unknown: &[(FieldPath, Diagnostic)],
) -> Result<RawMission, Diagnostic> {
    let serde_problem = |e: toml::de::Error| {
        let path = e
            .span()
            .map_or_else(FieldPath::default, |s| source.path_at(s.start));
        let mut d = Diagnostic::new(path, e.message().trim().to_string());
        d.at = e.span().map(|s| source.line_col(s.start));
        d
    };
    if unknown.is_empty() {
        return toml::from_str::<RawMission>(text).map_err(serde_problem);
    }
    let mut table: toml::Table = toml::from_str(text).map_err(serde_problem)?;
    for (path, _) in unknown {
        remove(&mut table, &path.0);
    }
    toml::Value::Table(table)
        .try_into::<RawMission>()
        .map_err(serde_problem)
}

fn remove(table: &mut toml::Table, path: &[super::source::Seg]) {
    use super::source::Seg;
    match path {
        [Seg::Key(k)] => {
            table.remove(k);
        }
        [Seg::Key(k), rest @ ..] => match (table.get_mut(k), rest) {
            (Some(toml::Value::Table(t)), _) => remove(t, rest),
            (Some(toml::Value::Array(a)), [Seg::Index(i), rest @ ..]) => {
                if let Some(toml::Value::Table(t)) = a.get_mut(*i) {
                    remove(t, rest);
                }
            }
            _ => {}
        },
        _ => {}
    }
}

#[derive(Default)]
struct Checker {
    problems: Vec<Diagnostic>,
}

impl Checker {
    fn report(&mut self, d: Diagnostic) {
        self.problems.push(d);
    }

    fn mission(&mut self, raw: &RawMission) -> Option<Mission> {
        if raw.name.trim().is_empty() {
            self.report(
                Diagnostic::new(FieldPath::root("name"), "the mission name is empty")
                    .fix("give the mission a short name, e.g. name = \"tower-42\""),
            );
        }
        let shorthand = self.shorthand(&raw.shorthand);
        let timing = self.timing(raw);
        let workspace = self.boxed(&FieldPath::root("workspace"), &raw.workspace);
        let vehicle = self.vehicle(raw);
        let obstacles = self.regions(&raw.obstacles, "obstacles");
        let stations = self.regions(&raw.stations, "stations");
        let operators: Vec<Option<(Operator, bool)>> = raw
            .operators
            .iter()
            .enumerate()
            .map(|(i, op)| self.operator(op, i, &shorthand))
            .collect();

        if raw.stations.is_empty() {
            self.report(
                Diagnostic::new(FieldPath::default(), "the mission has no refill station")
                    .fix("add a [[stations]] table: the vehicle refills there and ends there"),
            );
        }
        if raw.operators.is_empty() {
            self.report(
                Diagnostic::new(FieldPath::default(), "the mission has no operator")
                    .fix("add an [[operators]] table for each person to serve"),
            );
        }
        let most = super::MAX_OPERATORS;
        if raw.operators.len() > most {
            self.report(
                Diagnostic::new(
                    FieldPath::root("operators").index(most),
                    format!(
                        "the mission has {} operators; at most {most} can be served in one flight",
                        raw.operators.len()
                    ),
                )
                .fix("split the site into missions of fewer operators"),
            );
        }
        self.unique_names(raw);

        // Placement needs only the geometry: check it with every part that is well formed,
        // even when timing, limits or other parts are wrong.
        let start = self.finite3(FieldPath::root("vehicle").key("start"), raw.vehicle.start);
        if let (Some(ws), Some(start)) = (&workspace, start) {
            // Keep each part's index in the file: paths name the part as written.
            let obs: Vec<Region> = obstacles.iter().flatten().cloned().collect();
            let sts: Vec<(usize, Region)> = indexed(&stations);
            let ops: Vec<(usize, Operator)> = indexed(&operators)
                .into_iter()
                .map(|(i, (op, _))| (i, op))
                .collect();
            self.placement(start, ws, &obs, &sts, &ops);
        }
        let obstacles: Option<Vec<Region>> = obstacles.into_iter().collect();
        let stations: Option<Vec<Region>> = stations.into_iter().collect();
        let operators: Option<Vec<Operator>> = operators
            .into_iter()
            .map(|o| o.and_then(|(op, ok)| ok.then_some(op)))
            .collect();
        let (timing, workspace, vehicle, obstacles, stations, operators) = (
            timing?, workspace?, vehicle?, obstacles?, stations?, operators?,
        );
        let origin = raw.frame.as_ref().and_then(|f| self.origin(f));
        let m = Mission {
            name: raw.name.clone(),
            origin,
            timing,
            vehicle,
            workspace,
            obstacles,
            stations,
            operators,
            shorthand,
        };
        self.dwells_fit(&m);
        Some(m)
    }

    fn origin(&mut self, f: &super::raw::RawFrame) -> Option<crate::coord::Geodetic> {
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
        ok.then_some(crate::coord::Geodetic {
            lat: f.lat,
            lon: f.lon,
            alt: f.alt,
        })
    }

    fn positive(&mut self, path: FieldPath, v: f64, unit: &str) -> Option<f64> {
        if !v.is_finite() || v <= 0.0 {
            self.report(
                Diagnostic::new(
                    path,
                    format!("must be a positive number of {unit}, not {v}"),
                )
                .fix(format!("write a value greater than 0 {unit}")),
            );
            None
        } else {
            Some(v)
        }
    }

    fn finite3(&mut self, path: FieldPath, v: [f64; 3]) -> Option<Enu> {
        if let Some(j) = v.iter().position(|x| !x.is_finite()) {
            self.report(
                Diagnostic::new(
                    path,
                    format!("{} = {} is not a finite number", AXES[j], v[j]),
                )
                .fix("write a finite number of metres"),
            );
            None
        } else {
            Some(Enu::from_array(v))
        }
    }

    /// A whole number of samples: `T / T_s` within 1e-9 of its rounding.
    fn samples(&mut self, path: FieldPath, t: f64, ts: f64, min: usize) -> Option<usize> {
        let r = t / ts;
        let n = r.round();
        if (r - n).abs() > WHOLE_SAMPLES_TOL {
            let lo = (r.floor() * ts * 1e9).round() / 1e9;
            let hi = (r.ceil() * ts * 1e9).round() / 1e9;
            self.report(
                Diagnostic::new(
                    path,
                    format!("{t} s is not a whole number of samples of {ts} s ({r:.6} samples)"),
                )
                .fix(format!("use a multiple of sample_time, e.g. {lo} or {hi}")),
            );
            return None;
        }
        if n > MAX_SAMPLES as f64 {
            self.report(
                Diagnostic::new(path, format!("{t} s is {n:.0} samples of {ts} s, more than the {MAX_SAMPLES} a mission may have"))
                    .fix("shorten the duration or lengthen the sample time"),
            );
            return None;
        }
        if (n as usize) < min {
            self.report(
                Diagnostic::new(
                    path,
                    format!("{t} s is shorter than {min} sample(s) of {ts} s"),
                )
                .fix("make it longer, or the sample time shorter"),
            );
            return None;
        }
        Some(n as usize)
    }

    fn timing(&mut self, raw: &RawMission) -> Option<Timing> {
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

    fn vehicle(&mut self, raw: &RawMission) -> Option<Vehicle> {
        let v = &raw.vehicle;
        let p = FieldPath::root("vehicle");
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

    fn boxed(&mut self, path: &FieldPath, b: &RawBox) -> Option<Box3> {
        let lo = self.finite3(path.key("min"), b.min);
        let hi = self.finite3(path.key("max"), b.max);
        if !b.yaw.is_finite() {
            self.report(
                Diagnostic::new(
                    path.key("yaw"),
                    format!("yaw = {} is not a finite angle", b.yaw),
                )
                .fix("write the rotation about z in radians, e.g. yaw = 0.5"),
            );
            return None;
        }
        let (lo, hi) = (lo?, hi?);
        let mut ok = true;
        for ((a, z), ax) in lo.to_array().into_iter().zip(hi.to_array()).zip(AXES) {
            if a >= z {
                ok = false;
                self.report(
                    Diagnostic::new(
                        path.key("min"),
                        format!("min.{ax} = {a} is not below max.{ax} = {z}"),
                    )
                    .fix(format!(
                        "swap the two values, or check the sign of max.{ax}"
                    )),
                );
            }
        }
        ok.then_some(Box3 {
            min: lo,
            max: hi,
            yaw: b.yaw,
        })
    }

    fn regions(&mut self, raw: &[super::raw::RawNamedBox], key: &str) -> Vec<Option<Region>> {
        raw.iter()
            .enumerate()
            .map(|(i, r)| {
                let path = FieldPath::root(key).index(i);
                self.name(&path, &r.name);
                Some(Region {
                    name: r.name.clone(),
                    region: self.boxed(&path, &r.bounds())?,
                })
            })
            .collect()
    }

    fn name(&mut self, path: &FieldPath, name: &str) {
        if name.trim().is_empty() {
            self.report(
                Diagnostic::new(path.key("name"), "the name is empty")
                    .fix("give it a unique name: sequences and logs refer to it"),
            );
        }
    }

    fn shorthand(&mut self, raw: &RawShorthand) -> Shorthand {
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
    fn operator(
        &mut self,
        raw: &super::raw::RawOperator,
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
    fn heading(&mut self, path: &FieldPath, raw: &super::raw::RawOperator) -> Option<f64> {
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

    fn unique_names(&mut self, raw: &RawMission) {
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

    /// Where things are: the start is free; task boxes are reachable (inside the workspace,
    /// clear of obstacles, and not wholly inside a region the vehicle must never enter).
    fn placement(
        &mut self,
        start: Enu,
        workspace: &Box3,
        obstacles: &[Region],
        stations: &[(usize, Region)],
        operators: &[(usize, Operator)],
    ) {
        let sp = FieldPath::root("vehicle").key("start");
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
        let people: Vec<(String, Box3)> = operators
            .iter()
            .flat_map(|(_, op)| {
                let named = |what: &str, b: Option<Box3>| {
                    b.map(|b| (format!("the {what} of \"{}\"", op.name), b))
                };
                named("body", op.body)
                    .into_iter()
                    .chain(named("behind region", op.behind))
            })
            .collect();
        let keep_out = obstacles
            .iter()
            .map(|o| (format!("obstacle \"{}\"", o.name), o.region))
            .chain(people.iter().cloned());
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

    /// The shortest valid sequence — every handover, the fewest refills, the end — must fit:
    /// `n_ops n_han + (ceil(n_ops / C) - 1) n_rs <= N`.
    fn dwells_fit(&mut self, m: &Mission) {
        let t = &m.timing;
        let ops = m.operators.len();
        if ops == 0 {
            return;
        }
        let refills = ops.div_ceil(m.vehicle.capacity) - 1;
        let need = ops
            .saturating_mul(t.n_han)
            .saturating_add(refills.saturating_mul(t.n_rs));
        if need > t.n {
            let secs = need as f64 * t.sample_time;
            self.report(
                Diagnostic::new(
                    FieldPath::root("timing").key("horizon"),
                    format!(
                        "the dwells alone need {secs:.2} s ({ops} handover(s) of {} s and {refills} refill(s) of {} s) but the horizon is {} s",
                        t.handover_time, t.refill_time, t.horizon
                    ),
                )
                .fix("lengthen the horizon, shorten the dwells, or raise the capacity"),
            );
        }
    }
}

const AXES: [&str; 3] = ["x", "y", "z"];

/// The parts that were valid, each with its index in the file.
fn indexed<T: Clone>(parts: &[Option<T>]) -> Vec<(usize, T)> {
    parts
        .iter()
        .enumerate()
        .filter_map(|(i, p)| p.clone().map(|p| (i, p)))
        .collect()
}

fn fmt3(p: Enu) -> String {
    format!("[{}, {}, {}]", p.x, p.y, p.z)
}

#[cfg(test)]
mod tests {
    use super::*;

    const MOCKUP: &str = include_str!("../../missions/mockup.toml");

    /// The mock-up with `from` replaced by `to` (which must be there).
    fn mockup_with(edits: &[(&str, &str)]) -> String {
        let mut text = MOCKUP.to_string();
        for (from, to) in edits {
            assert!(text.contains(from), "the mock-up has no {from:?}");
            text = text.replacen(from, to, 1);
        }
        text
    }

    fn problems(text: &str) -> Vec<Diagnostic> {
        parse(text).expect_err("the text is not a valid mission")
    }

    /// The one problem of `text`, as `path: message`.
    fn only(text: &str) -> (String, Diagnostic) {
        let p = problems(text);
        assert_eq!(p.len(), 1, "{p:#?}");
        let d = p.into_iter().next().unwrap();
        (format!("{}: {}", d.path, d.message), d)
    }

    const HO1_BODY: &str = "body = { min = [1.8, -0.25, 0.0], max = [2.2, 0.25, 1.9] }";
    const HO1_HANDOVER: &str = "handover = { min = [1.0, -0.2, 1.1], max = [1.4, 0.2, 1.5] }";
    const RS1: &str = "min = [-0.25, -2.25, 0.75]\nmax = [0.25, -1.75, 1.25]";

    #[test]
    fn the_mockup_is_valid() {
        assert!(parse(MOCKUP).is_ok());
    }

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
