//! The commands that read what was flown or planned and show it: `plot` and `inspect`.

use super::exit::{bad_input, cannot_write, failure, Exit, Failure};
use handover::flight::say;
use handover::{flightlog, mission, plot, review, traj};
use std::io::Write;
use std::path::PathBuf;

/// `handover plot`'s arguments.
#[derive(clap::Args)]
pub struct PlotArgs {
    /// A plan file (from `handover plan --out`) or a flight log (.mcap).
    input: PathBuf,
    /// The mission of a plan file (a log carries its own).
    #[arg(long, value_name = "FILE")]
    mission: Option<PathBuf>,
    /// The plan to compare the energy profile with.
    #[arg(long, value_name = "PLAN.json")]
    compare: Option<PathBuf>,
    /// Write OUT.svg and OUT.png; OUT.svg or OUT.png alone when OUT ends so (default: both,
    /// next to the input, with its name).
    #[arg(long, short, value_name = "OUT")]
    out: Option<PathBuf>,
}

/// `handover plot`: a flight log or a plan file (with its mission) to SVG and PNG, or to the
/// one `--out` names.
pub fn plot(a: PlotArgs) -> Result<Exit, Failure> {
    let PlotArgs {
        input,
        mission: mission_path,
        compare,
        out,
    } = a;
    if let Some(p) = &out {
        // Before any reading or planning: a name that says no format is refused at once.
        plot::Format::of(p).map_err(|e| bad_input(e.to_string()))?;
    }
    let is_log =
        flightlog::is_log(&input).map_err(|e| bad_input(format!("{}: {e}", input.display())))?;
    let fig = if is_log {
        let contents = flightlog::read(&input).map_err(|e| bad_input(e.to_string()))?;
        if !contents.fleet_vehicles().is_empty() {
            return plot_fleet(&input, &contents, compare.as_deref(), out.as_deref());
        }
        let summary = review::LogSummary::of(contents).map_err(|e| bad_input(e.to_string()))?;
        review::LogReview::of(&summary, compare.as_deref()).map(|r| plot::log_figure(&summary, &r))
    } else {
        let mp = mission_path.ok_or_else(|| {
            bad_input(format!(
                "{}: a plan file needs its mission: --mission FILE",
                input.display()
            ))
        })?;
        let (m, bytes) = mission::load_with_bytes(&mp)?;
        let f = traj::PlanFile::read(&input).map_err(|e| bad_input(e.to_string()))?;
        f.check_mission(&m, &bytes, &input)
            .map_err(|e| bad_input(e.to_string()))?;
        review::PlanReview::of(&m, &bytes, &f, compare.as_deref())
            .map(|r| plot::plan_figure(&m, &r))
    }
    .map_err(|e| bad_input(format!("{}: {e}", input.display())))?;
    let written = match &out {
        Some(p) => plot::write(&fig, p),
        None => plot::write_both(&fig, &input.with_extension("")),
    }
    .map_err(failure)?;
    let mut out = std::io::stdout().lock();
    for p in written {
        writeln!(out, "{}", p.display())?;
    }
    Ok(Exit::Success)
}

/// `handover plot` of a fleet's log: the fleet's picture (every vehicle's path in its
/// colour, the separation over time) to `OUT.svg` and `.png`, then each vehicle's flight
/// drawn as its own log would be, to `OUT-NAME.svg` and `.png` (`OUT` from --out, else the
/// log's name).
fn plot_fleet(
    input: &std::path::Path,
    contents: &flightlog::LogContents,
    compare: Option<&std::path::Path>,
    out: Option<&std::path::Path>,
) -> Result<Exit, Failure> {
    let fleet = review::FleetLogSummary::of(contents).map_err(|e| bad_input(e.to_string()))?;
    let draw = |fig: &plot::Figure, name: Option<&str>| {
        let named = |p: &std::path::Path| match name {
            Some(n) => super::plan::per_vehicle(p, n),
            None => p.to_path_buf(),
        };
        match out {
            Some(p) => plot::write(fig, &named(p)),
            None => plot::write_both(fig, &named(&input.with_extension(""))),
        }
        .map_err(failure)
    };
    let mut written = draw(&plot::fleet_figure(&fleet), None)?;
    for (name, summary) in fleet.names.iter().zip(&fleet.vehicles) {
        let fig = review::LogReview::of(summary, compare)
            .map(|r| plot::log_figure(summary, &r))
            .map_err(|e| bad_input(format!("{}: {name}: {e}", input.display())))?;
        written.extend(draw(&fig, Some(name))?);
    }
    let mut o = std::io::stdout().lock();
    for p in written {
        writeln!(o, "{}", p.display())?;
    }
    Ok(Exit::Success)
}

/// `handover inspect`'s arguments.
#[derive(clap::Args)]
pub struct InspectArgs {
    /// The flight log (.mcap).
    log: PathBuf,
    /// Write the flown trajectory as CSV.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// Write the raw MAVLink stream as a .tlog.
    #[arg(long, value_name = "FILE")]
    tlog: Option<PathBuf>,
    /// Print one JSON object instead of the text summary.
    #[arg(long)]
    json: bool,
    /// List every event of the flight, in order, with its time (since the log's first
    /// message, and in mission time while flying), not only the warnings. The JSON always has
    /// them (`event_list`).
    #[arg(long)]
    events: bool,
    /// Write a Foxglove (or Lichtblick) layout for this log: for one vehicle
    /// docs/foxglove-layout.json; for a fleet's, every vehicle in the 3D view, on the map,
    /// in the plots and its events (Layouts, Import from file).
    #[arg(long, value_name = "OUT.json")]
    foxglove_layout: Option<PathBuf>,
}

/// Writes the Foxglove layout of a log of `vehicles` (none: one vehicle's) to `p`.
fn write_layout(p: &std::path::Path, vehicles: &[String]) -> Result<(), Failure> {
    let names: Vec<&str> = vehicles.iter().map(String::as_str).collect();
    let text = serde_json::to_string_pretty(&flightlog::foxglove_layout(&names))
        .expect("a layout serializes");
    std::fs::write(p, text + "\n").map_err(|e| cannot_write(p, e))?;
    say(format_args!("layout: {}\n", p.display()));
    Ok(())
}

/// `handover inspect`: the summary of a flight log, and its flown trajectory or raw MAVLink
/// when asked.
pub fn inspect(a: InspectArgs) -> Result<Exit, Failure> {
    let contents = flightlog::read(&a.log).map_err(|e| bad_input(e.to_string()))?;
    if let Some(p) = &a.foxglove_layout {
        write_layout(p, &contents.fleet_vehicles())?;
    }
    if !contents.fleet_vehicles().is_empty() {
        return inspect_fleet(&a, &contents);
    }
    let summary = review::LogSummary::of(contents).map_err(|e| bad_input(e.to_string()))?;
    if let Some(p) = &a.csv {
        let text = summary.csv().ok_or_else(|| {
            failure(format!(
                "{}: nothing was flown, so there is no flown trajectory",
                a.log.display()
            ))
        })?;
        std::fs::write(p, text).map_err(|e| cannot_write(p, e))?;
    }
    if let Some(p) = &a.tlog {
        let n = summary.write_tlog(p).map_err(|e| cannot_write(p, e))?;
        say(format_args!("tlog: {n} frames to {}\n", p.display()));
    }
    let mut out = std::io::stdout().lock();
    if a.json {
        writeln!(out, "{}", summary.to_json())?;
    } else if a.events {
        writeln!(out, "{}", summary.with_events())?;
    } else {
        writeln!(out, "{summary}")?;
    }
    Ok(Exit::Success)
}

/// `handover inspect` of a fleet's log: each vehicle's summary, then the fleet's flown score;
/// `--csv OUT.csv` and `--tlog OUT.tlog` write one file per vehicle, `OUT-NAME.csv`.
fn inspect_fleet(a: &InspectArgs, contents: &flightlog::LogContents) -> Result<Exit, Failure> {
    let fleet = review::FleetLogSummary::of(contents).map_err(|e| bad_input(e.to_string()))?;
    for (name, v) in fleet.names.iter().zip(&fleet.vehicles) {
        if let Some(p) = &a.csv {
            let out = super::plan::per_vehicle(p, name);
            match v.csv() {
                Some(text) => std::fs::write(&out, text).map_err(|e| cannot_write(&out, e))?,
                None => say(format_args!(
                    "{name}: nothing was flown, so no {}\n",
                    out.display()
                )),
            }
        }
        if let Some(p) = &a.tlog {
            let out = super::plan::per_vehicle(p, name);
            let n = v.write_tlog(&out).map_err(|e| cannot_write(&out, e))?;
            say(format_args!(
                "tlog: {name}: {n} frames to {}\n",
                out.display()
            ));
        }
    }
    let mut out = std::io::stdout().lock();
    if a.json {
        writeln!(out, "{}", fleet.to_json())?;
    } else if a.events {
        for (name, v) in fleet.names.iter().zip(&fleet.vehicles) {
            writeln!(out, "── {name} ──\n{}", v.with_events())?;
        }
    } else {
        writeln!(out, "{fleet}")?;
    }
    Ok(Exit::Success)
}
