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
//!
//! One file per part of the mission file: `timing` (`[frame]`, `[timing]`, `[vehicle]`,
//! and whether the dwells fit), `operators` (`[shorthand]` and each `[[operators]]`
//! table), `placement` (unique names, and where the start and the task boxes lie); the
//! checks every part uses (numbers, boxes, names) in `values`.

mod fleet;
mod operators;
mod placement;
mod timing;
mod values;

use super::raw::{RawMission, KEYS};
use super::source::{Diagnostic, FieldPath, Source};
use super::{Mission, Operator, Region, Vehicle};
pub(super) use fleet::NamedVehicle;
use values::indexed;

/// A checked mission file: the site and the job with its first vehicle, and the fleet it
/// names.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Parsed {
    /// The mission, flown by the file's `[vehicle]` or its first `[[vehicles]]` entry.
    pub mission: Mission,
    /// Every `[[vehicles]]` entry, in file order; empty for a `[vehicle]` file.
    pub fleet: Vec<NamedVehicle>,
    /// `[fleet] separation`, metres; 0 for one vehicle.
    pub separation: f64,
}

/// Checks mission text that one vehicle flies: `[vehicle]`, or `[[vehicles]]` with one
/// entry (the same mission). A fleet of more is refused, at its second entry.
pub(super) fn parse_one(text: &str) -> Result<Mission, Vec<Diagnostic>> {
    let p = parse(text)?;
    if p.fleet.len() <= 1 {
        return Ok(p.mission);
    }
    let names: Vec<String> = p.fleet.iter().map(|v| format!("\"{}\"", v.name)).collect();
    let path = FieldPath::root("vehicles").index(1);
    let mut d = Diagnostic::new(
        path.clone(),
        format!(
            "the mission is a fleet of {} vehicles ({}); this command takes one vehicle",
            names.len(),
            names.join(", ")
        ),
    )
    .fix("`check`, `tour`, `plan`, `eval MISSION A.csv B.csv ...`, `demo` and `fly --connect NAME=URL ...` (once per vehicle) take a fleet (docs/fleet.md); to fly one vehicle's part alone, write it as a mission with [vehicle]");
    if let Ok(source) = Source::parse(text) {
        d.at = Some(source.locate(&path));
    }
    Err(vec![d])
}

pub(super) fn parse(text: &str) -> Result<Parsed, Vec<Diagnostic>> {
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
    fn mission(&mut self, raw: &RawMission) -> Option<Parsed> {
        if raw.name.trim().is_empty() {
            self.report(
                Diagnostic::new(FieldPath::root("name"), "the mission name is empty")
                    .fix("give the mission a short name, e.g. name = \"tower-42\""),
            );
        }
        let shorthand = self.shorthand(&raw.shorthand);
        let timing = self.timing(raw);
        let workspace = self.boxed(&FieldPath::root("workspace"), &raw.workspace);
        let entries = self.vehicle_entries(raw);
        let vehicles: Vec<Option<Vehicle>> =
            entries.iter().map(|(p, v)| self.vehicle(v, p)).collect();
        let (fleet, separation) = self.fleet(raw, &vehicles);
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
        let starts: Vec<(FieldPath, crate::coord::Enu)> = entries
            .iter()
            .filter_map(|(p, v)| {
                let sp = p.key("start");
                self.finite3(sp.clone(), v.start).map(|s| (sp, s))
            })
            .collect();
        if let Some(ws) = &workspace {
            // Keep each part's index in the file: paths name the part as written.
            let obs: Vec<Region> = obstacles.iter().flatten().cloned().collect();
            let sts: Vec<(usize, Region)> = indexed(&stations);
            let ops: Vec<(usize, Operator)> = indexed(&operators)
                .into_iter()
                .map(|(i, (op, _))| (i, op))
                .collect();
            self.placement(&starts, ws, &obs, &sts, &ops);
        }
        let obstacles: Option<Vec<Region>> = obstacles.into_iter().collect();
        let stations: Option<Vec<Region>> = stations.into_iter().collect();
        let operators: Option<Vec<Operator>> = operators
            .into_iter()
            .map(|o| o.and_then(|(op, ok)| ok.then_some(op)))
            .collect();
        let vehicles: Option<Vec<Vehicle>> = vehicles.into_iter().collect();
        let fleet: Option<Vec<NamedVehicle>> = fleet.into_iter().collect();
        let (timing, workspace, vehicles, fleet, obstacles, stations, operators) = (
            timing?, workspace?, vehicles?, fleet?, obstacles?, stations?, operators?,
        );
        let vehicle = vehicles.first()?.clone();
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
            traffic: Vec::new(),
            others: Vec::new(),
        };
        self.dwells_fit(&m, &vehicles);
        Some(Parsed {
            mission: m,
            fleet,
            separation,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(super) const MOCKUP: &str = include_str!("../../../missions/mockup.toml");

    /// The mock-up with `from` replaced by `to` (which must be there).
    pub(super) fn mockup_with(edits: &[(&str, &str)]) -> String {
        let mut text = MOCKUP.to_string();
        for (from, to) in edits {
            assert!(text.contains(from), "the mock-up has no {from:?}");
            text = text.replacen(from, to, 1);
        }
        text
    }

    pub(super) fn problems(text: &str) -> Vec<Diagnostic> {
        parse(text).expect_err("the text is not a valid mission")
    }

    /// The one problem of `text`, as `path: message`.
    pub(super) fn only(text: &str) -> (String, Diagnostic) {
        let p = problems(text);
        assert_eq!(p.len(), 1, "{p:#?}");
        let d = p.into_iter().next().unwrap();
        (format!("{}: {}", d.path, d.message), d)
    }

    #[test]
    fn the_mockup_is_valid() {
        assert!(parse(MOCKUP).is_ok());
        assert!(parse_one(MOCKUP).is_ok());
    }
}
