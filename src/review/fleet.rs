//! What a fleet's log says (docs/logs.md, "A fleet's log"): each vehicle's summary, read as
//! the log of that vehicle alone, and the fleet's flown score, with `Sep`, from every
//! vehicle's flown samples.

use super::summary::{LogSummary, SummaryError};
use crate::coord::Enu;
use crate::flightlog::{read_vehicle, LogContents};
use crate::mission::{self, Fleet};
use crate::spec::{fleet_score, FleetScore};
use std::fmt;

/// A fleet's log, summarized.
#[derive(Debug)]
pub struct FleetLogSummary {
    /// The vehicles, in the fleet's order.
    pub names: Vec<String>,
    /// Each vehicle's summary.
    pub vehicles: Vec<LogSummary>,
    /// The fleet, as the log's mission attachment gives it.
    pub fleet: Fleet,
    /// Each vehicle's flown positions on the mission's grid, from mission time 0, held at its
    /// last beyond where they stop (a vehicle that left holds there); `None` when a vehicle
    /// has none.
    pub paths: Option<Vec<Vec<Enu>>>,
    /// The fleet's exact score of the flown [`paths`](Self::paths) (docs/semantics.md,
    /// "Fleets"). `None` when a vehicle has none.
    pub flown: Option<FleetScore>,
}

impl FleetLogSummary {
    /// Summarizes the fleet's log `log` (read whole; [`LogContents::fleet_vehicles`] names
    /// the vehicles), reading each vehicle's part of the file again.
    ///
    /// # Errors
    /// The fleet's mission attachment does not load, a vehicle's part does not read or its
    /// summary fails.
    pub fn of(log: &LogContents) -> Result<Self, SummaryError> {
        let bad = |message: String| SummaryError {
            path: log.path.display().to_string(),
            message,
        };
        let names = log.fleet_vehicles();
        let file = log
            .meta("handover", "mission_file")
            .ok_or_else(|| bad("no \"handover\" metadata: not a flight log of handover".into()))?;
        let text = log
            .attachment(file)
            .and_then(|b| std::str::from_utf8(b).ok())
            .ok_or_else(|| bad(format!("the mission attachment {file} is missing")))?;
        let label = format!("{}:{file}", log.path.display());
        let fleet = mission::parse_fleet(text, &label).map_err(|e| bad(e.to_string()))?;
        let mut vehicles = Vec::new();
        for name in &names {
            let part = read_vehicle(&log.path, name).map_err(|e| bad(e.to_string()))?;
            vehicles.push(LogSummary::of(part)?);
        }
        let n = fleet.site().timing.n;
        let paths: Option<Vec<Vec<Enu>>> = vehicles
            .iter()
            .map(|v| {
                let p = &v.flown.as_ref()?.trajectory().p;
                let last = *p.last()?;
                Some((0..=n).map(|k| p.get(k).copied().unwrap_or(last)).collect())
            })
            .collect();
        let flown = paths.as_ref().and_then(|ps| {
            let ps: Vec<&[Enu]> = ps.iter().map(Vec::as_slice).collect();
            fleet_score(&fleet, &ps).ok()
        });
        Ok(FleetLogSummary {
            names,
            vehicles,
            fleet,
            paths,
            flown,
        })
    }

    /// The summary as one JSON object: each vehicle's (as `inspect --json` of its own log),
    /// and the fleet's flown score.
    pub fn to_json(&self) -> serde_json::Value {
        let vehicles: serde_json::Map<String, serde_json::Value> = self
            .names
            .iter()
            .zip(&self.vehicles)
            .map(|(n, v)| (n.clone(), v.to_json()))
            .collect();
        serde_json::json!({
            "vehicles": vehicles,
            "fleet": self.flown.as_ref().map(|s| serde_json::json!({
                "rho": s.rho,
                "exact": s.exact,
                "separation": s.separation.map(|x| x.0),
                "tasks": s.tasks,
                "satisfied": s.rho > 0.0,
            })),
        })
    }
}

impl fmt::Display for FleetLogSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (name, v) in self.names.iter().zip(&self.vehicles) {
            writeln!(f, "── {name} ──")?;
            writeln!(f, "{v}")?;
        }
        writeln!(f, "── the fleet ──")?;
        match &self.flown {
            Some(s) => {
                let dt = self
                    .vehicles
                    .first()
                    .map_or(0.0, |v| v.mission.timing.sample_time);
                writeln!(f, "{}", s.flown_line(&self.names, dt))?;
                write!(f, "rho {} {:.6}", if s.exact { "=" } else { ">=" }, s.rho)
            }
            None => write!(f, "fleet flown: not every vehicle has flown samples"),
        }
    }
}
