//! The command line: the flags of every subcommand (clap), turned into the library's
//! settings by conversions, and each subcommand's runner. `main.rs` only dispatches.
//!
//! - [`plan`]: `check`, `spec`, `tour`, `plan`, `eval`, the commands that read a mission;
//! - [`sim`]: the built-in sim's flags, and `sim`;
//! - [`fly`]: `fly` and `demo`;
//! - [`logs`]: `plot` and `inspect`;
//! - [`exit`]: the exit codes, mapped from every outcome in one place.

pub mod exit;
pub mod fleet;
pub mod fly;
pub mod logs;
pub mod plan;
pub mod sim;

use clap::{Parser, Subcommand};

/// Plan, fly and check tool-handover missions for multirotors, specified in Signal Temporal
/// Logic.
#[derive(Parser)]
#[command(name = "handover", version, about, long_about = None, max_term_width = 100)]
#[command(after_help = "Exit codes: 0 success, 1 runtime failure, 2 bad input, \
3 mission not satisfied, 4 flight aborted without a confirmed safe state \
(docs/exit-codes.md).\n\nStart with: handover check missions/mockup.toml\n  then:     handover plan missions/mockup.toml --svg plan.svg")]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands, each with its arguments.
#[derive(Subcommand)]
pub enum Command {
    /// Validate a mission file and print a summary of the site, the vehicle and the timing.
    ///
    /// Every problem in the file is reported at once, as `file:line:col: field: what`, with a
    /// fix. The summary ends with a lower bound on the mission time (dwells plus straight-line
    /// rest-to-rest legs), a first check that the horizon is long enough: a horizon below it
    /// cannot be satisfied (exit 3, naming the horizon's line).
    #[command(after_help = "Examples:\n  handover check missions/mockup.toml\n  \
handover check --explain missions/mockup-front.toml   # show the boxes the shorthand derived")]
    Check(plan::CheckArgs),
    /// Print the mission's STL formula, exactly what planning, monitoring and scoring check.
    ///
    /// The formula is `safety and (sequence_1 or sequence_2 or ...)` over every valid order of
    /// handovers and refills (written out for up to 4 operators; above that, the formula of one
    /// sequence with a note). Its text syntax is documented in docs/stl.md and parses back.
    #[command(after_help = "Examples:\n  handover spec missions/mockup.toml\n  \
handover spec missions/substation.toml --width 120")]
    Spec(plan::SpecArgs),
    /// Choose the order of handovers and refills: the tour, exact up to 12 operators.
    ///
    /// Every operator is served once, never more than `capacity` handovers between refills,
    /// ending at a station. `--cost time` (default) minimizes flight time along obstacle-free
    /// paths (rest-to-rest legs under the vehicle's limits, entering each handover through an
    /// approach box); `--cost distance` minimizes the straight-line distance between box
    /// centres, the seed paper's objective. Prints each leg, the dwells and the total against
    /// the horizon. Exit 3 when the tour cannot fit the horizon.
    #[command(after_help = "Examples:\n  handover tour missions/mockup.toml\n  \
handover tour missions/substation.toml --cost distance --json")]
    Tour(plan::TourArgs),
    /// Plan the mission: the tour, an initial trajectory, then the STL optimizer.
    ///
    /// The optimizer maximizes the exact mission robustness rho minus `--energy-weight` times
    /// the energy E (or, with `--min-rho R`, uses the least energy with rho >= R) under the
    /// vehicle model, by sequential convex QPs (docs/planner.md). It never returns a plan worse
    /// than the initial trajectory. Prints the tour, rho, the safety margin S, E, the task
    /// schedule, the QP count and each stage's time; the last line is `rho = VALUE`. Exit 0
    /// when satisfied, 3 when not (saying which task or safety margin fails), 2 for bad input.
    #[command(
        after_help = "Examples:\n  handover plan missions/mockup.toml --out plan.json --svg plan.svg\n  \
handover plan missions/mockup.toml --energy-weight 0.01 --csv plan.csv\n  \
handover plan missions/mockup.toml --min-rho 0.15 --json\n  \
handover plan missions/mockup.toml --guess-only --csv guess.csv"
    )]
    Plan(Box<plan::PlanArgs>),
    /// Run the built-in simulated vehicle: a MAVLink quadrotor that behaves like PX4 or
    /// ArduPilot on the points that matter for offboard/guided flight.
    ///
    /// It sends MAVLink 2 over UDP to `--udp-out` (PX4 SITL's offboard port by default) and
    /// answers whoever talks back, so `handover fly --connect udpin:0.0.0.0:14540` or pymavlink's
    /// `udpin:0.0.0.0:14540` find it with no flags. `time_boot_ms` is sim time. Stop it with
    /// Ctrl-C. Its rules are listed in sitl/README.md.
    #[command(after_help = "Examples:\n  handover sim\n  \
handover sim --autopilot ardupilot --speed 5\n  \
handover sim --udp-out 127.0.0.1:14550 --param COM_OBL_RC_ACT=0 --wind 0,2,0")]
    Sim(Box<sim::SimArgs>),
    /// Fly a mission: connect to a PX4 or ArduPilot autopilot, plan, take off, fly the
    /// handover tour by streaming setpoints, and land.
    ///
    /// The sequence: wait for the autopilot's heartbeat, request telemetry, wait for a valid
    /// position, home and estimator, refuse to fly with a reason when something is off (armed
    /// already, not on the ground, low battery, the start not reachable), plan (or --plan),
    /// take off to the mission's start, switch to OFFBOARD (PX4, after streaming setpoints for
    /// a second) or GUIDED (ArduPilot), fly the plan at 50 Hz with velocity and acceleration
    /// feed-forward and a heading, and end with --end. Ctrl-C, a refused command or a failure
    /// ends with --on-abort; the companion keeps streaming until the autopilot shows the safe
    /// mode. A lost link (no heartbeat for 2 s) stops the mission clock; when it is back the
    /// companion commands hold and resumes by replanning from where the vehicle is.
    ///
    /// The summary gives the outcome, each task's time, the flown trajectory's exact rho
    /// (from telemetry, in the mission frame), tracking error and setpoint jitter; its last
    /// line is `rho = VALUE`. The flight log (MCAP) records everything sent and received, the
    /// plans, the monitor and the events; --live serves it to Foxglove while flying.
    ///
    /// Exit 0: flown and satisfied; 1: did not fly (link, preflight, the log cannot be
    /// written); 3: flown or aborted with the vehicle safe, but not satisfied; 4: the safe
    /// state was not confirmed. See docs/flying.md and docs/logs.md.
    #[command(after_help = fly::fly_help())]
    Fly(Box<fly::FlyCommand>),
    /// Fly a mission against the built-in sim, in-process on loopback: no other program, no
    /// fixed port. The mock-up by default.
    ///
    /// The same flight and summary as `fly`, with the sim's own account of the vehicle at the
    /// end (on stderr). --speed (default 5) and --autopilot pass to the sim, as do its faults
    /// (--wind, --gust, --blackout, --pilot-at, ...; see `handover sim --help`).
    ///
    /// A fleet (`[[vehicles]]`) flies from this one companion against one sim per vehicle, one
    /// flight each: `NAME:` before a fault's value gives it to that vehicle alone, --drop
    /// NAME,T makes one leave the mission and the others cover its workers (docs/fleet.md).
    #[command(after_help = "Examples:\n  handover demo\n  \
handover demo --autopilot ardupilot --speed 10\n  \
handover demo missions/substation.toml --trace flown.csv\n  \
handover eval missions/substation.toml flown.csv --trace     # score what was flown\n  \
handover demo --blackout 12,15 --speed 2\n  \
handover demo missions/fleet/mockup-pair.toml --gust uav2:m+3,1,4,0,0\n  \
handover demo missions/fleet/substation-crew.toml --drop uav2,8      # the others cover\n  \
handover demo --speed 1 --live        # and in Foxglove: Open connection, ws://127.0.0.1:8765")]
    Demo(Box<fly::DemoCommand>),
    /// Draw a plan file or a flight log to SVG and PNG.
    ///
    /// Top, side and front views of the site with every box and the planned (and flown)
    /// paths; velocity and acceleration per axis against the limits; each task's robustness
    /// over time; from a log, the position error and the live robust satisfaction interval;
    /// and the energy profile (|a|² over time, normalized), with and without the energy term,
    /// as in the seed's figure 2. The second plan of that comparison is --compare, or planned
    /// now with W = 0 (when the plan has an energy term) or W = 0.01 (when it has none).
    #[command(
        after_help = "Examples:\n  handover plan missions/mockup.toml --out plan.json\n  \
handover plot plan.json --mission missions/mockup.toml\n  \
handover plot logs/20261212-101500-mockup.mcap --out flight\n  \
handover plan missions/mockup.toml --energy-weight 0.01 --out w.json\n  \
handover plot plan.json --mission missions/mockup.toml --compare w.json   # energy term or not"
    )]
    Plot(logs::PlotArgs),
    /// Summarize a flight log, recomputing the flight from what it recorded.
    ///
    /// Duration, vehicle, how the flight ended (its outcome, the safe state, the vehicle's
    /// final mode, arming and position, where the flown samples stop), topics and counts,
    /// plans and replans with their reasons, events (--events: all of them, with their
    /// times), setpoint jitter, tracking error, the monitor's lowest prediction, and the flown
    /// trajectory's exact mission rho and energy E recomputed from the logged telemetry (the
    /// last line is `rho = VALUE`, as after the flight).
    ///
    /// A log cut short (a crash, kill -9) is read up to its last complete chunk and said to
    /// be truncated. --csv exports the flown trajectory in the trajectory CSV (docs/trajectory-csv.md) (for
    /// `handover eval --trace`); --tlog the raw MAVLink stream, both ways, as a .tlog for
    /// MAVProxy, QGroundControl or pymavlink; --json prints the summary as one JSON object.
    /// Exit 0; 2 when the file is not a readable log.
    #[command(
        after_help = "Examples:\n  handover inspect logs/20261212-101500-mockup.mcap\n  \
handover inspect flight.mcap --events                         # every event, with its time\n  \
handover inspect flight.mcap --csv flown.csv\n  \
handover eval missions/mockup.toml flown.csv --trace\n  \
handover inspect flight.mcap --tlog flight.tlog && mavproxy.py --master flight.tlog"
    )]
    Inspect(logs::InspectArgs),
    /// Score a trajectory against a mission: exact robustness, safety, schedule, energy.
    ///
    /// Prints the exact mission robustness rho (docs/semantics.md), the safety
    /// margin S, the best sequence with its start times, the energy E, the seed's smooth AGM and
    /// LSE values, and every violation of the vehicle model. The last line is `rho = VALUE`.
    /// For a fleet (`[[vehicles]]`), one trajectory per vehicle in the file's order: each
    /// vehicle's report on the operators it serves in the best assignment, then the fleet's
    /// separation Sep, safety, tasks, the summed energy and rho (docs/fleet.md).
    /// Exit 0 when satisfied (rho > 0 and feasible), 3 when not, 2 for bad input.
    #[command(
        after_help = "The trajectory CSV has the header t,x,y,z,vx,vy,vz,ax,ay,az, one row \
per sample from t = 0 to the horizon, in the mission's ENU frame.\n\nExamples:\n  \
handover eval missions/mockup.toml plan.csv\n  \
handover eval missions/mockup.toml flown.csv --trace --json\n  \
handover eval tests/data/fleet-mockup.toml uav1.csv uav2.csv   # a fleet: one per vehicle"
    )]
    Eval(plan::EvalArgs),
}

/// A MAVLink 2 signing key from `--signing-key FILE`: 64 hex characters, or a passphrase.
fn read_key(f: Option<&std::path::Path>) -> Result<Option<[u8; 32]>, exit::Failure> {
    let Some(f) = f else { return Ok(None) };
    let text = std::fs::read_to_string(f).map_err(|e| exit::cannot_read(f, e))?;
    handover::link::signing_key(&text)
        .map(Some)
        .map_err(|e| exit::bad_input(format!("{}: {e}", f.display())))
}

/// The runtime of `sim`, `fly` and `demo`: two worker threads.
fn runtime() -> Result<tokio::runtime::Runtime, exit::Failure> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(exit::failure)
}

#[cfg(test)]
mod tests {
    use super::Cli;
    use clap::{CommandFactory, Parser};

    /// Every example of every subcommand's help is whole on its line (not wrapped) and, copied
    /// and pasted, parses: each `handover ...` of it, split at `&&`, without its `# comment`.
    #[test]
    fn every_help_example_copies_and_pastes() {
        let mut cli = Cli::command();
        let names: Vec<String> = cli
            .get_subcommands()
            .map(|c| c.get_name().to_string())
            .collect();
        let mut seen = 0;
        for name in names {
            let help = cli
                .find_subcommand_mut(&name)
                .unwrap()
                .render_long_help()
                .to_string();
            let Some((_, examples)) = help.split_once("Examples:\n") else {
                continue;
            };
            for line in examples.lines().take_while(|l| !l.is_empty()) {
                let line = line
                    .strip_prefix("  ")
                    .unwrap_or_else(|| panic!("`{name} --help`: an example is wrapped: {line:?}"));
                let command = line.split(" #").next().unwrap();
                for part in command.split("&&").map(str::trim) {
                    let words: Vec<&str> = part.split_whitespace().collect();
                    // An example runs handover, or a ground station beside it; anything
                    // else is the tail of a wrapped line.
                    match words.first() {
                        Some(&"handover") => {}
                        Some(&"mavproxy.py") => continue,
                        _ => panic!("`{name} --help`: an example is wrapped: {line:?}"),
                    }
                    if let Err(e) = Cli::try_parse_from(&words) {
                        panic!("`{name} --help`: {part:?} does not parse:\n{e}");
                    }
                    seen += 1;
                }
            }
        }
        assert!(seen >= 20, "only {seen} examples found");
    }
}
