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
//!   region;
//! - handover, approach and station boxes lie inside the workspace and overlap no obstacle;
//! - positive velocity and acceleration limits; capacity at least 1;
//! - at least one station and one operator; names unique across obstacles, stations and
//!   operators; every operator has a handover box, written or derived from the shorthand.

use super::raw::{RawApproach, RawBox, RawMission, RawShorthand, KEYS};
use super::source::{did_you_mean, Diagnostic, FieldPath, Source};
use super::{Approach, Box3, Enu, Mission, Operator, Region, Shorthand, Side, Timing, Vehicle};
use std::collections::BTreeMap;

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
        self.unique_names(raw);

        // Placement needs only the geometry: check it with every part that is well formed,
        // even when timing, limits or other parts are wrong.
        let start = self.finite3(FieldPath::root("vehicle").key("start"), raw.vehicle.start);
        if let (Some(ws), Some(start)) = (&workspace, start) {
            let valid = |v: &[Option<Region>]| v.iter().flatten().cloned().collect::<Vec<_>>();
            let ops: Vec<Operator> = operators.iter().flatten().map(|(o, _)| o.clone()).collect();
            self.placement(start, ws, &valid(&obstacles), &valid(&stations), &ops);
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

    fn origin(&mut self, f: &super::raw::RawFrame) -> Option<super::Geodetic> {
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
        ok.then_some(super::Geodetic {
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
        let heading = raw.heading.and_then(|h| {
            if h.is_finite() {
                Some(h)
            } else {
                self.report(
                    Diagnostic::new(path.key("heading"), format!("heading = {h} is not a finite angle"))
                        .fix("write the direction the operator faces, radians, 0 = +x, counter-clockwise"),
                );
                None
            }
        });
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
                let missing = match (raw.position.is_some(), raw.heading.is_some()) {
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
                            .fix("add position = [x, y, z] and heading = radians, or write the approach box"),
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

    /// Where things are: the start is free; task boxes are reachable.
    fn placement(
        &mut self,
        start: Enu,
        workspace: &Box3,
        obstacles: &[Region],
        stations: &[Region],
        operators: &[Operator],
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
        let keep_out = obstacles
            .iter()
            .map(|o| (format!("obstacle \"{}\"", o.name), o.region))
            .chain(
                operators
                    .iter()
                    .flat_map(|op| op.keep_out().map(|(w, b)| (format!("{} {w}", op.name), *b))),
            );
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
        let mut task_boxes: Vec<(FieldPath, String, Box3)> = Vec::new();
        for (i, s) in stations.iter().enumerate() {
            task_boxes.push((
                FieldPath::root("stations").index(i),
                format!("station \"{}\"", s.name),
                s.region,
            ));
        }
        for (i, op) in operators.iter().enumerate() {
            let p = FieldPath::root("operators").index(i);
            let hp = if op.derived.contains(&"handover") {
                p.clone()
            } else {
                p.key("handover")
            };
            task_boxes.push((
                hp,
                format!("the handover box of \"{}\"", op.name),
                op.handover,
            ));
            for (k, a) in op.approach.iter().enumerate() {
                let ap = p.key("approach").index(k);
                let label = match a.side {
                    Some(s) => format!("the {} approach box of \"{}\"", s.name(), op.name),
                    None => format!("approach box {k} of \"{}\"", op.name),
                };
                task_boxes.push((ap, label, a.region));
            }
        }
        for (path, label, b) in task_boxes {
            if !workspace.contains_box(&b, 1e-9) {
                self.report(
                    Diagnostic::new(path.clone(), format!("{label} is not inside the workspace"))
                        .fix("move or shrink the box, or widen the workspace"),
                );
            }
            for o in obstacles {
                if b.overlaps(&o.region) {
                    self.report(
                        Diagnostic::new(
                            path.clone(),
                            format!("{label} overlaps obstacle \"{}\"", o.name),
                        )
                        .fix("move the box clear of the obstacle"),
                    );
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

fn fmt3(p: Enu) -> String {
    format!("[{}, {}, {}]", p.x, p.y, p.z)
}
