//! The `handover` command: parses arguments, calls the library, maps the outcome to an exit
//! code (`docs/exit-codes.md`). Nothing else lives here.

use clap::{Parser, Subcommand, ValueEnum};
use handover::exit::Exit;
use handover::flight::say;
use handover::flightlog;
use handover::mission::{self, LoadError};
use handover::spec;
use handover::tour;
use handover::traj;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

/// Plan, fly and check tool-handover missions for multirotors, specified in Signal Temporal
/// Logic.
#[derive(Parser)]
#[command(name = "handover", version, about, long_about = None)]
#[command(after_help = "Exit codes: 0 success, 1 runtime failure, 2 bad input, \
3 mission not satisfied, 4 flight aborted without a confirmed safe state \
(docs/exit-codes.md).\n\nStart with: handover check missions/mockup.toml\n  then:     handover plan missions/mockup.toml --svg plan.svg")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Validate a mission file and print a summary of the site, the vehicle and the timing.
    ///
    /// Every problem in the file is reported at once, as `file:line:col: field: what`, with a
    /// fix. The summary ends with a lower bound on the mission time (dwells plus straight-line
    /// rest-to-rest legs), a first check that the horizon is long enough: a horizon below it
    /// cannot be satisfied (exit 3, naming the horizon's line).
    #[command(after_help = "Examples:\n  handover check missions/mockup.toml\n  \
handover check --explain missions/mockup-front.toml   # show the boxes the shorthand derived")]
    Check {
        /// The mission file (TOML, see docs/mission-format.md).
        mission: PathBuf,
        /// Also print every operator's boxes, marking those derived from the shorthand.
        #[arg(long)]
        explain: bool,
    },
    /// Print the mission's STL formula, exactly what planning, monitoring and scoring check.
    ///
    /// The formula is `safety and (sequence_1 or sequence_2 or ...)` over every valid order of
    /// handovers and refills (written out for up to 4 operators; above that, the formula of one
    /// sequence with a note). Its text syntax is documented in docs/stl.md and parses back.
    #[command(after_help = "Examples:\n  handover spec missions/mockup.toml\n  \
handover spec missions/substation.toml --width 120")]
    Spec {
        /// The mission file.
        mission: PathBuf,
        /// Break lines longer than this many characters.
        #[arg(long, default_value_t = 100)]
        width: usize,
        /// Write every sequence out for up to this many operators.
        #[arg(long, default_value_t = 4)]
        max_operators: usize,
    },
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
    Tour {
        /// The mission file.
        mission: PathBuf,
        /// What to minimize.
        #[arg(long, value_enum, default_value_t = CostArg::Time)]
        cost: CostArg,
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
    },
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
    Plan {
        /// The mission file.
        mission: PathBuf,
        /// Weight W of the energy in the objective rho - W E (W >= 0) [default: 0].
        #[arg(long, value_name = "W", allow_negative_numbers = true)]
        energy_weight: Option<f64>,
        /// Least energy subject to rho >= R (metres), instead of rho - W E.
        #[arg(
            long,
            value_name = "R",
            allow_negative_numbers = true,
            conflicts_with = "energy_weight"
        )]
        min_rho: Option<f64>,
        /// Which robustness the optimizer climbs; the reported rho is always the exact one.
        #[arg(long, value_enum, default_value_t = RobustnessArg::Exact)]
        robustness: RobustnessArg,
        /// LSE temperature for `--robustness lse`.
        #[arg(long, default_value_t = 200.0)]
        lse_k: f64,
        /// Stop after the initial trajectory (no optimizer).
        #[arg(long)]
        guess_only: bool,
        /// Write the trajectory CSV here.
        #[arg(long, value_name = "OUT")]
        csv: Option<PathBuf>,
        /// Write the plan file (JSON, read by `fly --plan`) here.
        #[arg(long, value_name = "PLAN.json")]
        out: Option<PathBuf>,
        /// Draw the plan (views of the site, speed, acceleration, robustness) to this SVG.
        #[arg(long, value_name = "OUT.svg")]
        svg: Option<PathBuf>,
        /// Print one JSON object instead of the text report.
        #[arg(long)]
        json: bool,
        /// What the tour minimizes.
        #[arg(long, value_enum, default_value_t = CostArg::Time)]
        cost: CostArg,
    },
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
    Sim(Box<SimArgs>),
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
    #[command(after_help = fly_help())]
    Fly(Box<FlyCommand>),
    /// Fly a mission against the built-in sim, in-process on loopback: no other program, no
    /// fixed port. The mock-up by default.
    ///
    /// The same flight and summary as `fly`, with the sim's own account of the vehicle at the
    /// end (on stderr). --speed (default 5) and --autopilot pass to the sim, as do its faults
    /// (--wind, --gust, --blackout, --pilot-at, ...; see `handover sim --help`).
    #[command(after_help = "Examples:\n  handover demo\n  \
handover demo --autopilot ardupilot --speed 10\n  \
handover demo missions/substation.toml --trace flown.csv && handover eval missions/substation.toml flown.csv --trace\n  \
handover demo --blackout 12,15 --speed 2\n  \
handover demo --speed 1 --live        # and in Foxglove: Open connection, ws://127.0.0.1:8765")]
    Demo(Box<DemoCommand>),
    /// Draw a plan file or a flight log to SVG and PNG.
    ///
    /// Top, side and front views of the site with every box and the planned (and flown)
    /// paths; velocity and acceleration per axis against the limits; each task's robustness
    /// over time; from a log, the position error and the live robust satisfaction interval;
    /// and the energy profile (|a|² over time, normalized), with and without the energy term,
    /// as in the seed's figure 2. The second plan of that comparison is --compare, or planned
    /// now with W = 0 (when the plan has an energy term) or W = 0.01 (when it has none).
    #[command(
        after_help = "Examples:\n  handover plan missions/mockup.toml --out plan.json && handover plot plan.json --mission missions/mockup.toml\n  \
handover plot logs/20261212-101500-mockup.mcap --out flight\n  \
handover plan missions/mockup.toml --energy-weight 0.01 --out w.json && handover plot plan.json --mission missions/mockup.toml --compare w.json"
    )]
    Plot {
        /// A plan file (from `handover plan --out`) or a flight log (.mcap).
        input: PathBuf,
        /// The mission of a plan file (a log carries its own).
        #[arg(long, value_name = "FILE")]
        mission: Option<PathBuf>,
        /// The plan to compare the energy profile with.
        #[arg(long, value_name = "PLAN.json")]
        compare: Option<PathBuf>,
        /// Write OUT.svg and OUT.png (default: next to the input, with its name).
        #[arg(long, short, value_name = "OUT")]
        out: Option<PathBuf>,
    },
    /// Summarize a flight log, recomputing the flight from what it recorded.
    ///
    /// Duration, vehicle, topics and counts, plans and replans with their reasons, events,
    /// setpoint jitter, tracking error, the monitor's lowest prediction, and the flown
    /// trajectory's exact mission rho and energy E recomputed from the logged telemetry (the
    /// last line is `rho = VALUE`, as after the flight).
    ///
    /// A log cut short (a crash, kill -9) is read up to its last complete chunk and said to
    /// be truncated. --csv exports the flown trajectory in the semantics page's CSV (for
    /// `handover eval --trace`); --tlog the raw MAVLink stream, both ways, as a .tlog for
    /// MAVProxy, QGroundControl or pymavlink; --json prints the summary as one JSON object.
    /// Exit 0; 2 when the file is not a readable log.
    #[command(
        after_help = "Examples:\n  handover inspect logs/20261212-101500-mockup.mcap\n  \
handover inspect flight.mcap --csv flown.csv && handover eval missions/mockup.toml flown.csv --trace\n  \
handover inspect flight.mcap --tlog flight.tlog && mavproxy.py --master flight.tlog"
    )]
    Inspect {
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
    },
    /// Score a trajectory against a mission: exact robustness, safety, schedule, energy.
    ///
    /// Prints the exact mission robustness rho (docs/stl.md, mission semantics), the safety
    /// margin S, the best sequence with its start times, the energy E, the seed's smooth AGM and
    /// LSE values, and every violation of the vehicle model. The last line is `rho = VALUE`.
    /// Exit 0 when satisfied (rho > 0 and feasible), 3 when not, 2 for bad input.
    #[command(
        after_help = "The trajectory CSV has the header t,x,y,z,vx,vy,vz,ax,ay,az, one row \
per sample from t = 0 to the horizon, in the mission's ENU frame.\n\nExamples:\n  \
handover eval missions/mockup.toml plan.csv\n  \
handover eval missions/mockup.toml flown.csv --trace --json"
    )]
    Eval {
        /// The mission file.
        mission: PathBuf,
        /// The trajectory (CSV).
        trajectory: PathBuf,
        /// Print one JSON object instead of the text report.
        #[arg(long)]
        json: bool,
        /// The CSV is a measured flight: score rho and E, do not check the vehicle model.
        #[arg(long)]
        trace: bool,
        /// Temperature of the reported LSE smooth robustness.
        #[arg(long, default_value_t = 200.0)]
        lse_k: f64,
    },
}

/// `handover fly`'s flags.
#[derive(clap::Args)]
struct FlyCommand {
    /// The mission file.
    mission: PathBuf,
    /// Where the autopilot is (see the grammar below).
    #[arg(long, default_value = "udpin:0.0.0.0:14540", value_name = "URL")]
    connect: String,
    /// The companion's MAVLink system id (the vehicle's own, for a companion on board).
    #[arg(long, default_value_t = 1, value_name = "N")]
    system_id: u8,
    /// The companion's MAVLink component id (191: onboard computer).
    #[arg(long, default_value_t = 191, value_name = "N")]
    component_id: u8,
    /// MAVLink 2 signing key file: 64 hex characters (the 32-byte key), or a passphrase
    /// hashed with SHA-256 as MAVProxy does.
    #[arg(long, value_name = "FILE")]
    signing_key: Option<PathBuf>,
    /// Wait this long for an autopilot's heartbeat, seconds.
    #[arg(long, default_value_t = 10.0, value_name = "SECONDS")]
    heartbeat_timeout: f64,
    #[command(flatten)]
    fly: FlyArgs,
}

/// `handover demo`'s flags.
#[derive(clap::Args)]
struct DemoCommand {
    /// The mission file (default: the mock-up, built in).
    mission: Option<PathBuf>,
    /// Sign MAVLink 2 on both sides with this key file (as `fly --signing-key`).
    #[arg(long, value_name = "FILE")]
    signing_key: Option<PathBuf>,
    /// An operator steps somewhere else during the flight: NAME,T,X,Y,Z[,HEADING] (mission
    /// time T, seconds; the new position, and heading, in the mission frame); repeatable.
    #[arg(
        long = "move-operator",
        value_name = "NAME,T,X,Y,Z[,H]",
        allow_negative_numbers = true
    )]
    move_operator: Vec<String>,
    #[command(flatten)]
    vehicle: VehicleArgs,
    #[command(flatten)]
    fly: FlyArgs,
}

/// The mock-up mission, for `demo` with no mission file.
const MOCKUP: &str = include_str!("../missions/mockup.toml");

/// `fly --help`'s end: the connection grammar (`link::GRAMMAR`, the one definition), then
/// examples.
fn fly_help() -> String {
    format!(
        "Connection URLs: {}.\n\n{FLY_EXAMPLES}",
        handover::link::GRAMMAR
    )
}

const FLY_EXAMPLES: &str = "Examples:\n  \
handover fly missions/mockup.toml --connect udpin:0.0.0.0:14540        # PX4 SITL\n  \
handover fly missions/mockup.toml --connect tcpout:127.0.0.1:5760      # ArduPilot SITL\n  \
handover fly missions/mockup.toml --connect serial:/dev/ttyACM0:921600 --geofence\n  \
handover plan missions/mockup.toml --out plan.json && handover fly missions/mockup.toml --plan plan.json\n  \
handover fly missions/mockup.toml --connect udpin:0.0.0.0:14540 --log flight.mcap --live\n\n\
Every flight writes a log (MCAP; --log, default logs/<UTC time>-<mission>.mcap), checked \
before take-off; open it in Foxglove or read it with `handover inspect` (docs/logs.md).\n\n\
PX4: set COM_OBL_RC_ACT=5 (hold) when flying without RC. See docs/flying.md.";

/// `handover sim`'s flags.
#[derive(clap::Args)]
struct SimArgs {
    /// Where to send telemetry until someone talks back (HOST:PORT).
    #[arg(long, default_value = "127.0.0.1:14540", value_name = "HOST:PORT")]
    udp_out: std::net::SocketAddr,
    /// Also serve MAVLink over TCP on this port (one client at a time), as ArduPilot SITL does
    /// on 5760.
    #[arg(long, value_name = "PORT")]
    tcp_listen: Option<u16>,
    /// The vehicle's MAVLink system id.
    #[arg(long, default_value_t = 1, value_name = "N")]
    system_id: u8,
    /// MAVLink 2 signing key file (64 hex characters, or a passphrase): unsigned or badly
    /// signed messages are then rejected.
    #[arg(long, value_name = "FILE")]
    signing_key: Option<PathBuf>,
    #[command(flatten)]
    vehicle: VehicleArgs,
}

/// The simulated vehicle and what goes wrong with it (`sim` and `demo`).
#[derive(clap::Args)]
struct VehicleArgs {
    /// Which autopilot to behave like.
    #[arg(long, value_enum, default_value_t = AutopilotArg::Px4)]
    autopilot: AutopilotArg,
    /// Run this many times faster than real time (0 < K <= 100); timeouts scale with it.
    #[arg(long, value_name = "K")]
    speed: Option<f64>,
    /// Set a parameter at start, e.g. COM_OBL_RC_ACT=0 (repeatable).
    #[arg(long = "param", value_name = "NAME=VALUE")]
    params: Vec<String>,
    /// Disturbances and faults from a TOML file (sitl/README.md); the flags below add to it.
    #[arg(long, value_name = "FILE")]
    scenario: Option<PathBuf>,
    /// Steady wind in the local NED frame, m/s: NORTH,EAST,DOWN.
    #[arg(long, value_name = "N,E,D", allow_negative_numbers = true)]
    wind: Option<String>,
    /// A gust: START,DURATION,NORTH,EAST,DOWN (START in sim seconds, or in `demo` m+T,
    /// mission seconds after the plan starts; s; m/s); repeatable.
    #[arg(long = "gust", value_name = "T,D,N,E,D", allow_negative_numbers = true)]
    gusts: Vec<String>,
    /// Standard deviation of the position estimate's noise, m.
    #[arg(long, value_name = "M")]
    position_noise: Option<f64>,
    /// Wander of the position estimate, m: a slow random walk about the truth with this
    /// standard deviation per axis (0.3 gives about PX4 SIH's 0.5 m of error).
    #[arg(long, value_name = "M")]
    position_wander: Option<f64>,
    /// Drift of the position estimate from boot, NED m/s: NORTH,EAST,DOWN.
    #[arg(long, value_name = "N,E,D", allow_negative_numbers = true)]
    position_drift: Option<String>,
    /// Fraction of frames lost in each direction (0..1).
    #[arg(long, value_name = "FRACTION")]
    loss: Option<f64>,
    /// Added one-way latency, seconds.
    #[arg(long, value_name = "SECONDS")]
    latency: Option<f64>,
    /// No frame gets through between these times: START,END (sim seconds, or in `demo` both
    /// in mission seconds: m+12,m+15).
    #[arg(long, value_name = "START,END")]
    blackout: Option<String>,
    /// The estimator fails at this time (sim seconds; in `demo` also m+T, mission seconds).
    #[arg(long, value_name = "TIME")]
    estimator_failure_at: Option<String>,
    /// The battery drops to 15% at this time (sim seconds; in `demo` also m+T).
    #[arg(long, value_name = "TIME")]
    low_battery_at: Option<String>,
    /// A pilot takes the vehicle out of offboard/guided at this time (sim seconds; in `demo`
    /// also m+T, mission seconds).
    #[arg(long, value_name = "TIME")]
    pilot_at: Option<String>,
    /// The autopilot refuses to arm, with this reason (a failing pre-arm check).
    #[arg(long, value_name = "REASON")]
    deny_arming: Option<String>,
    /// Seed of the random faults (noise, loss).
    #[arg(long, value_name = "N")]
    seed: Option<u64>,
    /// The vehicle's physics and controller gains (TOML, as sitl/vehicle.toml).
    #[arg(long = "vehicle", value_name = "FILE")]
    vehicle_file: Option<PathBuf>,
    /// Geodetic origin of the local frame (GLOBAL_POSITION_INT, HOME_POSITION, fences):
    /// LAT,LON,ALT (degrees, degrees, metres AMSL).
    #[arg(long, value_name = "LAT,LON,ALT", allow_negative_numbers = true)]
    origin: Option<String>,
    /// Sim seconds after boot until the position estimate is valid (default: PX4 2, ArduPilot 20).
    #[arg(long, value_name = "SECONDS")]
    ready_after: Option<f64>,
    /// Sim seconds from an accepted takeoff until the climb begins, the motors' spool-up
    /// (default: PX4 0, ArduPilot 2.85, which puts the first 5 cm of climb 3.1 s after the
    /// takeoff, as ArduCopter SITL does).
    #[arg(long, value_name = "SECONDS")]
    takeoff_delay: Option<f64>,
}

/// How to fly (`fly` and `demo`).
#[derive(clap::Args)]
struct FlyArgs {
    /// Fly this plan (from `handover plan --out`) instead of planning after connecting.
    #[arg(long, value_name = "PLAN.json")]
    plan: Option<PathBuf>,
    /// Where the mission is: `depot` puts the vehicle, where it stands, below the mission's
    /// start (a mission's [frame] origin takes precedence); `local` takes mission coordinates
    /// as the autopilot's local ENU frame.
    #[arg(long, value_enum, default_value_t = FrameArg::Depot)]
    frame: FrameArg,
    /// Setpoints per second of autopilot time.
    #[arg(long, default_value_t = 50.0, value_name = "HZ")]
    rate: f64,
    /// What to do when the plan is flown.
    #[arg(long, value_enum, default_value_t = SafeArg::Land)]
    end: SafeArg,
    /// What to do on an abort: Ctrl-C, a refused command, a failed replan.
    #[arg(long, value_enum, default_value_t = SafeArg::Hold)]
    on_abort: SafeArg,
    /// When the rest of the mission can no longer be satisfied but the vehicle can stay clear
    /// of people and obstacles: fly the best-effort plan, every remaining worker still served
    /// as close to their box as time allows (continue), or stop with a safe action. Danger
    /// (a plan that cannot keep clear, a lost link, a refusal, Ctrl-C) always stops.
    #[arg(long, value_enum, default_value_t = UnsatArg::Continue, value_name = "WHAT")]
    if_unsatisfiable: UnsatArg,
    /// Upload the workspace as the autopilot's own geofence before take-off.
    #[arg(long)]
    geofence: bool,
    /// Refuse to fly below this battery level, percent.
    #[arg(long, default_value_t = 30, value_name = "PERCENT")]
    min_battery: u8,
    /// Wait this long (autopilot seconds) for the vehicle to be ready: a position
    /// estimate, home and the estimator's flags (ArduCopter SITL takes about 42 s).
    #[arg(long, default_value_t = 60.0, value_name = "SECONDS")]
    ready_timeout: f64,
    /// After a lost link comes back, end with --on-abort instead of replanning and flying on.
    #[arg(long)]
    no_resume: bool,
    /// Write the flown trajectory (telemetry in the mission frame, on the mission's time grid)
    /// as CSV, for `handover eval --trace`.
    #[arg(long, value_name = "FILE")]
    trace: Option<PathBuf>,
    /// Only warnings and the summary.
    #[arg(long)]
    quiet: bool,
    /// Energy weight W of the planner (as `handover plan`).
    #[arg(long, default_value_t = 0.0, value_name = "W")]
    energy_weight: f64,
    /// Watch only: the monitor reports its triggers but the plan is never changed in flight
    /// (a lost link still replans to resume, unless --no-resume).
    #[arg(long)]
    no_replan: bool,
    /// Replan when the predicted rho (flown so far + the rest of the plan) falls below this, m.
    #[arg(long, default_value_t = 0.05, value_name = "M")]
    replan_margin: f64,
    /// Replan when the tracking error stays above --tracking-tolerance (m) for
    /// --tracking-time (s).
    #[arg(long, default_value_t = 0.35, value_name = "M")]
    tracking_tolerance: f64,
    /// See --tracking-tolerance.
    #[arg(long, default_value_t = 0.5, value_name = "SECONDS")]
    tracking_time: f64,
    /// Site updates at given mission times: a file of JSON lines, each with "at" (seconds),
    /// e.g. {"at": 3, "operator": "ho1", "position": [2, 1, 0]} (docs/monitoring.md).
    #[arg(long, value_name = "FILE")]
    updates: Option<PathBuf>,
    /// Take site updates as JSON lines on this UDP port of 127.0.0.1 while flying.
    #[arg(long, value_name = "PORT")]
    updates_port: Option<u16>,
    /// Write the flight log (MCAP: raw MAVLink both ways, telemetry, setpoints, plans, the
    /// monitor, events; docs/logs.md) here. Default: logs/<UTC time>-<mission>.mcap. An
    /// existing file is never overwritten.
    #[arg(long, value_name = "FILE.mcap")]
    log: Option<PathBuf>,
    /// Write no flight log.
    #[arg(long, conflicts_with_all = ["log", "live"])]
    no_log: bool,
    /// Refuse to fly when the log's disk has less than this free, MiB (a flight of the
    /// mock-up takes about 1 MiB; a minute about 2).
    #[arg(long, default_value_t = 64, value_name = "MIB")]
    log_min_free: u64,
    /// Serve the log's channels live over the Foxglove WebSocket protocol while flying
    /// (default address 127.0.0.1:8765; in Foxglove: Open connection, Foxglove WebSocket).
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
    live: Option<std::net::SocketAddr>,
}

/// `--frame`.
#[derive(Clone, Copy, ValueEnum)]
enum FrameArg {
    /// The vehicle stands below the mission's start.
    Depot,
    /// Mission coordinates are the autopilot's local ENU frame.
    Local,
}

/// `--if-unsatisfiable`.
#[derive(Clone, Copy, ValueEnum)]
enum UnsatArg {
    /// Keep serving: fly the best-effort plan.
    Continue,
    /// Hover in the autopilot's hold mode.
    Hold,
    /// Land where the vehicle is.
    Land,
    /// Return to launch and land.
    Rtl,
}

impl UnsatArg {
    fn action(self) -> Option<handover::flight::SafeAction> {
        match self {
            UnsatArg::Continue => None,
            UnsatArg::Hold => Some(SafeArg::Hold.into()),
            UnsatArg::Land => Some(SafeArg::Land.into()),
            UnsatArg::Rtl => Some(SafeArg::Rtl.into()),
        }
    }
}

/// `--end`, `--on-abort`.
#[derive(Clone, Copy, ValueEnum)]
enum SafeArg {
    /// Hover in the autopilot's hold mode (PX4 HOLD, ArduPilot LOITER).
    Hold,
    /// Land where the vehicle is.
    Land,
    /// Return to launch and land.
    Rtl,
}

impl From<SafeArg> for handover::flight::SafeAction {
    fn from(a: SafeArg) -> Self {
        match a {
            SafeArg::Hold => Self::Hold,
            SafeArg::Land => Self::Land,
            SafeArg::Rtl => Self::Rtl,
        }
    }
}

/// `--autopilot`.
#[derive(Clone, Copy, ValueEnum)]
enum AutopilotArg {
    /// PX4 (OFFBOARD).
    Px4,
    /// ArduPilot copter (GUIDED).
    Ardupilot,
}

/// `--robustness`.
#[derive(Clone, Copy, ValueEnum)]
enum RobustnessArg {
    /// The exact max-min (default).
    Exact,
    /// The seed's arithmetic-geometric mean robustness.
    Agm,
    /// Log-sum-exp with temperature --lse-k.
    Lse,
}

/// `--cost`.
#[derive(Clone, Copy, ValueEnum)]
enum CostArg {
    /// Flight time along obstacle-free paths.
    Time,
    /// Straight-line distance between box centres (the seed's objective).
    Distance,
}

impl From<CostArg> for tour::Cost {
    fn from(c: CostArg) -> Self {
        match c {
            CostArg::Time => tour::Cost::Time,
            CostArg::Distance => tour::Cost::Distance,
        }
    }
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() {
                Exit::BadInput
            } else {
                Exit::Success
            };
            let _ = e.print();
            return code.into();
        }
    };
    match run(cli) {
        Ok(exit) => exit.into(),
        Err(Failure { exit, message }) => {
            if !message.is_empty() {
                say(format_args!("{message}\n"));
            }
            exit.into()
        }
    }
}

/// A command that did not succeed: the exit code and what to tell the user.
struct Failure {
    exit: Exit,
    message: String,
}

impl From<LoadError> for Failure {
    fn from(e: LoadError) -> Self {
        match &e {
            // A missing, unreadable or non-UTF-8 input file is bad input, as for every command.
            LoadError::Io { .. } => bad_input(e.to_string()),
            // Each problem already starts with `file:line:col:`.
            LoadError::Invalid { .. } => Failure {
                exit: Exit::BadInput,
                message: e.to_string(),
            },
        }
    }
}

impl From<std::io::Error> for Failure {
    fn from(e: std::io::Error) -> Self {
        // A closed pipe (`handover ... | head`) is not an error worth a message.
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            return Failure {
                exit: Exit::Success,
                message: String::new(),
            };
        }
        failure(format!("writing output: {e}"))
    }
}

impl From<spec::CsvError> for Failure {
    fn from(e: spec::CsvError) -> Self {
        let exit = match &e {
            spec::CsvError::Io { .. } => Exit::BadInput,
            spec::CsvError::Format { .. } => Exit::BadInput,
        };
        Failure {
            exit,
            message: format!("error: {e}"),
        }
    }
}

impl From<tour::SiteError> for Failure {
    fn from(e: tour::SiteError) -> Self {
        failure(e)
    }
}

fn plan_failure(e: traj::PlanError) -> Failure {
    if let traj::PlanError::Settings { .. } = &e {
        return bad_input(e.as_flags());
    }
    let exit = match &e {
        traj::PlanError::Settings { .. } => Exit::BadInput,
        // The tour cannot fit the horizon: the mission cannot be satisfied.
        traj::PlanError::Guess(_) => Exit::Unsatisfied,
        traj::PlanError::Site(_) | traj::PlanError::Score(_) => Exit::Failure,
    };
    Failure {
        exit,
        message: format!("error: {e}"),
    }
}

/// A runtime failure (exit 1): I/O, the link, a solver.
fn failure(message: impl std::fmt::Display) -> Failure {
    Failure {
        exit: Exit::Failure,
        message: format!("error: {message}"),
    }
}

fn cannot_write(p: &std::path::Path, e: impl std::fmt::Display) -> Failure {
    failure(format!("cannot write {}: {e}", p.display()))
}

/// An input file that cannot be read is bad input (exit 2), whatever the command.
fn cannot_read(p: &std::path::Path, e: impl std::fmt::Display) -> Failure {
    bad_input(format!("cannot read {}: {e}", p.display()))
}

fn bad_input(message: String) -> Failure {
    Failure {
        exit: Exit::BadInput,
        message: format!("error: {message}"),
    }
}

fn run(cli: Cli) -> Result<Exit, Failure> {
    let mut out = std::io::stdout().lock();
    match cli.command {
        Command::Check {
            mission: path,
            explain,
        } => {
            let (m, bound, unsatisfiable) = mission::check(&path, tour::time_lower_bound)?;
            write!(out, "{}", mission::summary(&m, bound))?;
            if explain {
                writeln!(out)?;
                write!(out, "{}", mission::explain(&m))?;
            }
            out.flush()?;
            for u in tour::unreachable(&m) {
                say(format_args!("{}: warning: {u}\n", path.display()));
            }
            if let Some(why) = unsatisfiable {
                say(format_args!("{why}\n"));
                return Ok(Exit::Unsatisfied);
            }
            writeln!(out, "{}: ok", path.display())?;
            Ok(Exit::Success)
        }
        Command::Spec {
            mission: path,
            width,
            max_operators,
        } => {
            if !(20..=100_000).contains(&width) {
                return Err(bad_input(format!(
                    "--width must be 20..100000, not {width}"
                )));
            }
            if max_operators > 6 {
                return Err(bad_input(format!(
                    "--max-operators {max_operators}: writing every sequence out is bounded at 6 operators (6! orders and their refills)"
                )));
            }
            let m = mission::load(&path)?;
            // Too many operators to write every sequence: show the tour's.
            let one = if m.operators.len() > max_operators {
                let t = tour::plan(&m, tour::Cost::Time, &tour::TourSettings::default())?;
                traj::tasks_of(&t.tour.stops)
            } else {
                Vec::new()
            };
            write!(out, "{}", spec::spec_text(&m, max_operators, width, &one))?;
            Ok(Exit::Success)
        }
        Command::Tour {
            mission: path,
            cost,
            json,
        } => {
            let m = mission::load(&path)?;
            let t = tour::plan(&m, cost.into(), &tour::TourSettings::default())?;
            if json {
                writeln!(out, "{}", t.to_json())?;
            } else {
                writeln!(out, "{t}")?;
            }
            Ok(if t.fits() {
                Exit::Success
            } else {
                Exit::Unsatisfied
            })
        }
        Command::Plan {
            mission: path,
            energy_weight,
            min_rho,
            robustness,
            lse_k,
            guess_only,
            csv,
            out: plan_out,
            svg,
            json,
            cost,
        } => {
            let settings = traj::TrajSettings {
                energy_weight: energy_weight.unwrap_or(0.0),
                min_rho,
                robustness: match robustness {
                    RobustnessArg::Exact => traj::Robustness::Exact,
                    RobustnessArg::Agm => traj::Robustness::Agm,
                    RobustnessArg::Lse => traj::Robustness::Lse { k: lse_k },
                },
                max_iterations: if matches!(robustness, RobustnessArg::Exact) {
                    6
                } else {
                    30
                },
                cost: cost.into(),
                ..traj::TrajSettings::default()
            };
            check_lse_k(lse_k)?;
            settings.validate().map_err(plan_failure)?;
            let (m, bytes) = read_mission(&path)?;
            let plan = if guess_only {
                traj::plan_guess(&m, &settings)
            } else {
                traj::plan(&m, &settings)
            };
            let plan = plan.map_err(plan_failure)?;
            let report = traj::PlanReport::new(&m, &plan, &settings)
                .map_err(|e| bad_input(e.to_string()))?;
            if let Some(p) = &csv {
                std::fs::write(p, plan.trajectory.to_csv()).map_err(|e| cannot_write(p, e))?;
            }
            if let Some(p) = &plan_out {
                traj::PlanFile::new(&m, &bytes, &plan, report.settings_record())
                    .write(p)
                    .map_err(|e| cannot_write(p, e))?;
            }
            if let Some(p) = &svg {
                handover::plot::plan_svg(&m, &plan.trajectory, &plan.score, p)
                    .map_err(|e| cannot_write(p, e))?;
            }
            if json {
                writeln!(out, "{}", report.to_json())?;
            } else {
                writeln!(out, "{report}")?;
            }
            Ok(if report.satisfied() {
                Exit::Success
            } else {
                Exit::Unsatisfied
            })
        }
        Command::Sim(args) => {
            let SimArgs {
                udp_out,
                tcp_listen,
                system_id,
                signing_key,
                vehicle,
            } = *args;
            let mut settings = sim_settings(&vehicle, 1.0)?;
            if !settings.autopilot.scenario.deferred.is_empty() {
                return Err(bad_input(
                    "mission times (m+T) need the companion in the same process to say when the plan starts: use them with `handover demo`, or give sim seconds".to_string(),
                ));
            }
            settings.autopilot.system_id = system_id;
            settings.validate().map_err(bad_input)?;
            settings.udp_out = udp_out;
            settings.tcp_listen = tcp_listen.map(|p| std::net::SocketAddr::from(([0, 0, 0, 0], p)));
            settings.signing_key = read_key(signing_key.as_deref())?;
            let speed = settings.speed;
            say(format_args!(
                "handover sim: {} vehicle, system id {system_id}, sending to {udp_out}, {speed}x real time; Ctrl-C stops it\n",
                personality_name(settings.autopilot.personality)
            ));
            let rt = runtime()?;
            rt.block_on(handover::sim::run(settings, async {
                let _ = tokio::signal::ctrl_c().await;
            }))
            .map_err(sim_failure)?;
            Ok(Exit::Success)
        }
        Command::Fly(args) => {
            let FlyCommand {
                mission: path,
                connect,
                system_id,
                component_id,
                signing_key,
                heartbeat_timeout,
                fly,
            } = *args;
            let address: handover::link::Address = connect
                .parse()
                .map_err(|e| bad_input(format!("--connect: {e}")))?;
            let mut settings = fly_settings(&fly, address)?;
            settings.system_id = system_id;
            settings.component_id = component_id;
            settings.heartbeat_timeout = heartbeat_timeout;
            // Every number is checked before any file is read or anything connects.
            settings.validate().map_err(bad_input)?;
            settings.signing_key = read_key(signing_key.as_deref())?;
            let (m, bytes) = read_mission(&path)?;
            read_update_files(&fly, &m, &mut settings)?;
            let source = plan_source(&m, &bytes, fly.plan.as_deref())?;
            let log = log_setup(&fly, &m, &path.display().to_string(), bytes, &settings);
            let rt = runtime()?;
            let report = rt.block_on(async {
                let cancel = ctrl_c_watch();
                logged(
                    log,
                    settings,
                    fly.quiet,
                    |r: &handover::flight::FlightReport| r.autopilot.is_some(),
                    |s| handover::flight::fly(&m, source, s, cancel),
                )
                .await
            })?;
            finish_flight(&mut out, &report, fly.trace.as_deref())
        }
        Command::Demo(args) => {
            let DemoCommand {
                mission: path,
                signing_key,
                move_operator: moves,
                vehicle,
                fly,
            } = *args;
            // Every number is checked before any file is read or anything starts.
            let sim_base = sim_settings(&vehicle, 5.0)?;
            let placeholder: handover::link::Address = "udpin:127.0.0.1:0"
                .parse()
                .map_err(|e| bad_input(format!("{e}")))?;
            let mut settings = fly_settings(&fly, placeholder)?;
            settings.validate().map_err(bad_input)?;
            let mut moved = Vec::new();
            for mv in &moves {
                moved.push(move_operator(mv)?);
            }
            let (m, bytes) = match &path {
                Some(p) => read_mission(p)?,
                None => (
                    mission::parse(MOCKUP, "missions/mockup.toml (built in)")?,
                    MOCKUP.as_bytes().to_vec(),
                ),
            };
            settings.updates.extend(moved);
            read_update_files(&fly, &m, &mut settings)?;
            let source = plan_source(&m, &bytes, fly.plan.as_deref())?;
            let key = read_key(signing_key.as_deref())?;
            let (mut sim, port) = sim_base
                .on_loopback()
                .map_err(|e| failure(format!("no free UDP port on loopback: {e}")))?;
            sim.signing_key = key;
            // The flight tells the sim when the plan starts (faults given as m+T).
            settings.mission_start = Some(sim.autopilot.mission_start.0.clone());
            settings.connect = format!("udpin:127.0.0.1:{port}")
                .parse()
                .map_err(|e| bad_input(format!("{e}")))?;
            settings.signing_key = key;
            if !fly.quiet {
                say(format_args!(
                    "demo: the built-in {} sim at {}x real time on 127.0.0.1, mission \"{}\"\n",
                    personality_name(sim.autopilot.personality),
                    sim.speed,
                    m.name
                ));
            }
            // After the flight the sim runs on for 3 s of sim time, so its account shows the
            // vehicle settled in whatever state the flight left it.
            let settle = std::time::Duration::from_secs_f64(3.0 / sim.speed.max(0.01));
            let label = path
                .as_ref()
                .map_or("mockup.toml".to_string(), |p| p.display().to_string());
            let log = log_setup(&fly, &m, &label, bytes, &settings);
            let rt = runtime()?;
            let (report, seen) = rt.block_on(async {
                let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
                let cancel = ctrl_c_watch();
                // The log is checked before the sim starts: a bad --log path flies nothing.
                type Ran = (
                    handover::flight::FlightReport,
                    Result<
                        Result<handover::sim::SimReport, handover::sim::SimError>,
                        tokio::task::JoinError,
                    >,
                );
                let connected = |r: &Ran| r.0.autopilot.is_some();
                let report = logged(log, settings, fly.quiet, connected, |s| async {
                    let vehicle = tokio::spawn(handover::sim::run(sim, async {
                        let _ = stopped.await;
                    }));
                    let report = handover::flight::fly(&m, source, s, cancel).await;
                    tokio::time::sleep(settle).await;
                    let _ = stop.send(());
                    (report, vehicle.await)
                })
                .await?;
                Ok::<_, Failure>(report)
            })?;
            match seen {
                Ok(Ok(r)) => say(format_args!("{r}\n")),
                Ok(Err(e)) => return Err(sim_failure(e)),
                Err(e) => say(format_args!("sim: ended abnormally: {e}\n")),
            }
            finish_flight(&mut out, &report, fly.trace.as_deref())
        }
        Command::Plot {
            input,
            mission: mission_path,
            compare,
            out: stem,
        } => {
            let head = {
                use std::io::Read;
                let mut b = [0u8; 8];
                std::fs::File::open(&input)
                    .and_then(|mut f| f.read(&mut b).map(|n| b[..n].to_vec()))
                    .map_err(|e| bad_input(format!("{}: {e}", input.display())))?
            };
            let fig = if head.starts_with(b"\x89MCAP") {
                let contents = flightlog::read(&input).map_err(|e| bad_input(e.to_string()))?;
                let summary = handover::review::LogSummary::of(contents)
                    .map_err(|e| bad_input(e.to_string()))?;
                handover::review::LogReview::of(&summary, compare.as_deref())
                    .map(|r| handover::plot::log_figure(&summary, &r))
            } else {
                let mp = mission_path.ok_or_else(|| {
                    bad_input(format!(
                        "{}: a plan file needs its mission: --mission FILE",
                        input.display()
                    ))
                })?;
                let (m, bytes) = read_mission(&mp)?;
                let f = traj::PlanFile::read(&input).map_err(|e| bad_input(e.to_string()))?;
                f.check_mission(&m, &bytes, &input)
                    .map_err(|e| bad_input(e.to_string()))?;
                handover::review::PlanReview::of(&m, &bytes, &f, compare.as_deref())
                    .map(|r| handover::plot::plan_figure(&m, &r))
            }
            .map_err(|e| bad_input(format!("{}: {e}", input.display())))?;
            let stem = stem.unwrap_or_else(|| input.with_extension(""));
            let written = handover::plot::write(&fig, &stem).map_err(failure)?;
            for p in written {
                writeln!(out, "{}", p.display())?;
            }
            Ok(Exit::Success)
        }
        Command::Inspect {
            log,
            csv,
            tlog,
            json,
        } => {
            let contents = flightlog::read(&log).map_err(|e| bad_input(e.to_string()))?;
            let summary =
                handover::review::LogSummary::of(contents).map_err(|e| bad_input(e.to_string()))?;
            if let Some(p) = &csv {
                let text = summary.csv().ok_or_else(|| {
                    failure(format!(
                        "{}: nothing was flown, so there is no flown trajectory",
                        log.display()
                    ))
                })?;
                std::fs::write(p, text).map_err(|e| cannot_write(p, e))?;
            }
            if let Some(p) = &tlog {
                let n = summary.write_tlog(p).map_err(|e| cannot_write(p, e))?;
                say(format_args!("tlog: {n} frames to {}\n", p.display()));
            }
            if json {
                writeln!(out, "{}", summary.to_json())?;
            } else {
                writeln!(out, "{summary}")?;
            }
            Ok(Exit::Success)
        }
        Command::Eval {
            mission: path,
            trajectory,
            json,
            trace,
            lse_k,
        } => {
            check_lse_k(lse_k)?;
            let m = mission::load(&path)?;
            let traj = spec::Trajectory::read_csv(&trajectory)?;
            let settings = spec::EvalSettings { trace, lse_k };
            let ev = spec::evaluate(&m, &traj, &settings)
                .map_err(|e| bad_input(format!("{}: {e}", trajectory.display())))?;
            if json {
                writeln!(out, "{}", ev.to_json())?;
            } else {
                writeln!(out, "{ev}")?;
            }
            Ok(if ev.satisfied() {
                Exit::Success
            } else {
                Exit::Unsatisfied
            })
        }
    }
}

/// `--lse-k` (`plan` and `eval`): a positive temperature, at most 1e6.
fn check_lse_k(lse_k: f64) -> Result<(), Failure> {
    if lse_k.is_finite() && lse_k > 0.0 && lse_k <= 1e6 {
        Ok(())
    } else {
        Err(bad_input(format!(
            "--lse-k must be a positive number, at most 1e6, not {lse_k}"
        )))
    }
}

/// A mission file and its bytes (a plan file is checked against their hash).
fn read_mission(path: &std::path::Path) -> Result<(mission::Mission, Vec<u8>), Failure> {
    let bytes = std::fs::read(path).map_err(|source| LoadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let text = std::str::from_utf8(&bytes).map_err(|e| {
        bad_input(format!(
            "cannot read mission file {}: it is not UTF-8 text (byte {} is not)",
            path.display(),
            e.valid_up_to()
        ))
    })?;
    let m = mission::parse(text, &path.display().to_string())?;
    Ok((m, bytes))
}

fn runtime() -> Result<tokio::runtime::Runtime, Failure> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(failure)
}

fn sim_failure(e: handover::sim::SimError) -> Failure {
    Failure {
        exit: match e {
            handover::sim::SimError::Settings(_) => Exit::BadInput,
            _ => Exit::Failure,
        },
        message: format!("error: {e}"),
    }
}

fn personality_name(p: handover::sim::Personality) -> &'static str {
    match p {
        handover::sim::Personality::Px4 => "PX4",
        handover::sim::Personality::ArduPilot => "ArduPilot",
    }
}

fn read_key(f: Option<&std::path::Path>) -> Result<Option<[u8; 32]>, Failure> {
    let Some(f) = f else { return Ok(None) };
    let text = std::fs::read_to_string(f).map_err(|e| cannot_read(f, e))?;
    handover::link::signing_key(&text)
        .map(Some)
        .map_err(|e| bad_input(format!("{}: {e}", f.display())))
}

/// The sim's settings from its flags (speed `default_speed` unless given).
fn sim_settings(
    v: &VehicleArgs,
    default_speed: f64,
) -> Result<handover::sim::SimSettings, Failure> {
    let personality = match v.autopilot {
        AutopilotArg::Px4 => handover::sim::Personality::Px4,
        AutopilotArg::Ardupilot => handover::sim::Personality::ArduPilot,
    };
    let mut ap = handover::sim::AutopilotConfig::new(personality);
    if let Some(r) = v.ready_after {
        ap.ready_after = r;
    }
    if let Some(d) = v.takeoff_delay {
        ap.takeoff_delay = d;
    }
    if let Some(f) = &v.vehicle_file {
        ap.vehicle = handover::sim::VehicleParams::read(f).map_err(bad_input)?;
    }
    if let Some(o) = &v.origin {
        let x = handover::sim::scenario::numbers(o, 3)
            .map_err(|e| bad_input(format!("--origin {o}: {e}")))?;
        ap.origin = (x[0], x[1], x[2]);
    }
    let mut settings = handover::sim::SimSettings::new(ap);
    settings.speed = v.speed.unwrap_or(default_speed);
    let mut sc = match &v.scenario {
        Some(f) => handover::sim::Scenario::read(f).map_err(bad_input)?,
        None => handover::sim::Scenario::default(),
    };
    let triple = |flag: &str, x: &str, n: usize| {
        handover::sim::scenario::numbers(x, n).map_err(|e| bad_input(format!("--{flag} {x}: {e}")))
    };
    if let Some(w) = &v.wind {
        let x = triple("wind", w, 3)?;
        sc.wind = [x[0], x[1], x[2]];
    }
    use handover::sim::scenario::{Deferred, When};
    let when =
        |flag: &str, x: &str| When::parse(x).map_err(|e| bad_input(format!("--{flag} {x}: {e}")));
    for g in &v.gusts {
        let (start, rest) = g.split_once(',').unwrap_or((g.as_str(), ""));
        let x = triple("gust", &format!("0,{rest}"), 5)?;
        let gust = |start| handover::sim::Gust {
            start,
            duration: x[1],
            velocity: [x[2], x[3], x[4]],
        };
        match when("gust", start)? {
            When::Sim(t) => sc.gusts.push(gust(t)),
            When::Mission(t) => sc.deferred.push(Deferred::Gust(gust(t))),
        }
    }
    if let Some(d) = &v.position_drift {
        let x = triple("position-drift", d, 3)?;
        sc.position_drift = [x[0], x[1], x[2]];
    }
    if let Some(b) = &v.blackout {
        let (a, e) = b
            .split_once(',')
            .ok_or_else(|| bad_input(format!("--blackout {b}: expected START,END")))?;
        match (when("blackout", a)?, when("blackout", e)?) {
            (When::Sim(a), When::Sim(e)) => sc.blackout = Some([a, e]),
            (When::Mission(a), When::Mission(e)) => sc.deferred.push(Deferred::Blackout([a, e])),
            _ => {
                return Err(bad_input(format!(
                "--blackout {b}: both ends in sim seconds or both in mission seconds (m+12,m+15)"
            )))
            }
        }
    }
    for (flag, given, field, deferred) in [
        (
            "estimator-failure-at",
            &v.estimator_failure_at,
            &mut sc.estimator_failure_at,
            Deferred::EstimatorFailure as fn(f64) -> Deferred,
        ),
        (
            "low-battery-at",
            &v.low_battery_at,
            &mut sc.low_battery_at,
            Deferred::LowBattery,
        ),
        ("pilot-at", &v.pilot_at, &mut sc.pilot_at, Deferred::Pilot),
    ] {
        match given.as_deref().map(|x| when(flag, x)).transpose()? {
            Some(When::Sim(t)) => *field = Some(t),
            Some(When::Mission(t)) => sc.deferred.push(deferred(t)),
            None => {}
        }
    }
    sc.position_noise = v.position_noise.unwrap_or(sc.position_noise);
    sc.position_wander = v.position_wander.unwrap_or(sc.position_wander);
    sc.loss = v.loss.unwrap_or(sc.loss);
    sc.latency = v.latency.unwrap_or(sc.latency);
    sc.deny_arming = v.deny_arming.clone().or(sc.deny_arming);
    sc.seed = v.seed.unwrap_or(sc.seed);
    settings.autopilot.scenario = sc;
    let known = handover::sim::autopilot::default_params(personality);
    let mut overrides = Vec::new();
    for p in &v.params {
        let (name, value) = p
            .split_once('=')
            .ok_or_else(|| bad_input(format!("--param {p}: expected NAME=VALUE")))?;
        if !known.contains_key(name) {
            let names: Vec<&str> = known.keys().map(String::as_str).collect();
            return Err(bad_input(format!(
                "--param {p}: unknown parameter {name}; known: {}",
                names.join(", ")
            )));
        }
        let x: f32 = value
            .parse()
            .ok()
            .filter(|x: &f32| x.is_finite())
            .ok_or_else(|| bad_input(format!("--param {p}: {value} is not a finite number")))?;
        overrides.push((name.to_string(), x));
    }
    settings.autopilot.params = overrides;
    settings.validate().map_err(bad_input)?;
    Ok(settings)
}

fn fly_settings(
    f: &FlyArgs,
    address: handover::link::Address,
) -> Result<handover::flight::FlySettings, Failure> {
    let mut s = handover::flight::FlySettings::new(address);
    s.placement = match f.frame {
        FrameArg::Depot => handover::flight::Placement::Depot,
        FrameArg::Local => handover::flight::Placement::Local,
    };
    s.rate = f.rate;
    s.end = f.end.into();
    s.on_abort = f.on_abort.into();
    s.if_unsatisfiable = f.if_unsatisfiable.action();
    s.geofence = f.geofence;
    s.min_battery = f.min_battery;
    s.resume = !f.no_resume;
    s.quiet = f.quiet;
    s.traj.energy_weight = f.energy_weight;
    s.monitor.replan = !f.no_replan;
    s.monitor.margin = f.replan_margin;
    s.monitor.tracking_tolerance = f.tracking_tolerance;
    s.monitor.tracking_time = f.tracking_time;
    s.updates_port = f.updates_port;
    s.ready_timeout = f.ready_timeout;
    s.inject_panic = injected_panic()?;
    Ok(s)
}

/// `HANDOVER_INJECT_PANIC=WHERE@T`: a panic at mission time T in the executor, the monitor,
/// the stream or the log writer, for tests of the supervisor (docs/flying.md). Unset in a
/// real flight.
fn injected_panic() -> Result<Option<handover::flight::InjectPanic>, Failure> {
    match std::env::var("HANDOVER_INJECT_PANIC") {
        Ok(v) if !v.is_empty() => v
            .parse()
            .map(Some)
            .map_err(|e| bad_input(format!("HANDOVER_INJECT_PANIC: {e}"))),
        _ => Ok(None),
    }
}

/// Reads `--updates FILE` and checks every update, with `--move-operator`'s, against the
/// mission before anything flies: an unknown operator or an impossible position is bad input.
fn read_update_files(
    f: &FlyArgs,
    m: &mission::Mission,
    s: &mut handover::flight::FlySettings,
) -> Result<(), Failure> {
    if let Some(path) = &f.updates {
        s.updates.extend(read_updates(path)?);
    }
    let mut sorted: Vec<&(f64, handover::mission::Update)> = s.updates.iter().collect();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut site = m.clone();
    for (t, u) in sorted {
        site = site.apply(u).map_err(|e| {
            bad_input(format!(
                "the site update at mission time {t} s ({}): {e}",
                u.describe()
            ))
        })?;
    }
    Ok(())
}

/// A file of timed site updates: one JSON object per line, each with "at".
fn read_updates(path: &std::path::Path) -> Result<Vec<(f64, handover::mission::Update)>, Failure> {
    let text = std::fs::read_to_string(path).map_err(|e| cannot_read(path, e))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        let at = |why: String| bad_input(format!("{}:{}: {why}", path.display(), i + 1));
        let (t, u) = handover::mission::Update::parse(l).map_err(|e| at(e.to_string()))?;
        let t = t.ok_or_else(|| {
            at("an update in a file needs \"at\": the mission time, seconds".into())
        })?;
        out.push((t, u));
    }
    Ok(out)
}

/// `--move-operator NAME,T,X,Y,Z[,HEADING]`.
fn move_operator(text: &str) -> Result<(f64, handover::mission::Update), Failure> {
    let bad = |why: &str| bad_input(format!("--move-operator {text}: {why}"));
    let (name, rest) = text
        .split_once(',')
        .ok_or_else(|| bad("expected NAME,T,X,Y,Z[,HEADING]"))?;
    let n: Vec<&str> = rest.split(',').collect();
    if !(n.len() == 4 || n.len() == 5) {
        return Err(bad("expected NAME,T,X,Y,Z[,HEADING]"));
    }
    let v = handover::sim::scenario::numbers(rest, n.len()).map_err(|e| bad(&e))?;
    if v[0] < 0.0 {
        return Err(bad("T is a mission time, >= 0"));
    }
    Ok((
        v[0],
        handover::mission::Update::Operator {
            name: name.trim().to_string(),
            position: handover::coord::Enu::new(v[1], v[2], v[3]),
            heading: v.get(4).copied(),
        },
    ))
}

/// The plan to fly: read and checked against the mission when given, else planned in flight.
fn plan_source(
    m: &mission::Mission,
    bytes: &[u8],
    plan: Option<&std::path::Path>,
) -> Result<handover::flight::PlanSource, Failure> {
    let Some(p) = plan else {
        return Ok(handover::flight::PlanSource::Compute);
    };
    let f = traj::PlanFile::read(p).map_err(|e| bad_input(e.to_string()))?;
    f.check_mission(m, bytes, p)
        .map_err(|e| bad_input(e.to_string()))?;
    let plan = traj::plan_from_trajectory(m, f.trajectory()).map_err(plan_failure)?;
    Ok(handover::flight::PlanSource::Given(Box::new(plan)))
}

/// The flight log of `fly` or `demo` (`None` with --no-log), and its header.
fn log_setup(
    f: &FlyArgs,
    m: &mission::Mission,
    mission_file: &str,
    bytes: Vec<u8>,
    s: &handover::flight::FlySettings,
) -> Option<(flightlog::LogSettings, flightlog::LogHeader)> {
    if f.no_log {
        return None;
    }
    let mut ls = match &f.log {
        Some(p) => flightlog::LogSettings::at(p.clone()),
        None => flightlog::LogSettings {
            numbered: true,
            ..flightlog::LogSettings::at(flightlog::default_path(
                std::path::Path::new("logs"),
                &m.name,
            ))
        },
    };
    ls.live = f.live;
    ls.min_free = f.log_min_free.saturating_mul(1 << 20);
    ls.inject_panic = s
        .inject_panic
        .filter(|i| i.point == handover::flight::PanicPoint::Log)
        .map(|i| i.at);
    let file = std::path::Path::new(mission_file)
        .file_name()
        .map_or("mission.toml".into(), |n| n.to_string_lossy().to_string());
    let metadata = [
        ("connection", s.connect.to_string()),
        ("rate", s.rate.to_string()),
        ("command", std::env::args().collect::<Vec<_>>().join(" ")),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    Some((
        ls,
        flightlog::LogHeader {
            mission: m.clone(),
            mission_bytes: bytes,
            mission_file: file,
            metadata,
        },
    ))
}

/// Runs `flight` with the log open (created and checked first: a log that cannot be
/// written is an error before anything flies), then closes the log and says where it is.
/// A flight that never reached an autopilot (`connected` false) leaves no log.
async fn logged<T, F, Fut>(
    log: Option<(flightlog::LogSettings, flightlog::LogHeader)>,
    mut s: handover::flight::FlySettings,
    quiet: bool,
    connected: impl Fn(&T) -> bool,
    flight: F,
) -> Result<T, Failure>
where
    F: FnOnce(handover::flight::FlySettings) -> Fut,
    Fut: std::future::Future<Output = T>,
{
    let Some((ls, header)) = log else {
        return Ok(flight(s).await);
    };
    let log = flightlog::FlightLog::create(&ls, &header)
        .await
        .map_err(failure)?;
    s.log = log.recorder();
    if !quiet {
        say(format_args!("log: writing {}\n", log.path().display()));
        if let (Some(port), Some(a)) = (log.live_port(), ls.live) {
            say(format_args!(
                "live: Foxglove WebSocket on ws://{}:{port} (Foxglove: Open connection, Foxglove WebSocket)\n",
                a.ip()
            ));
        }
    }
    let out = flight(s).await;
    let stats = log.finish().await;
    if connected(&out) {
        say(format_args!("{stats}\n"));
    } else if std::fs::remove_file(&stats.path).is_ok() && !quiet {
        say(format_args!(
            "log: no autopilot was reached, so {} was removed\n",
            stats.path.display()
        ));
    }
    Ok(out)
}

/// A watch that turns true on Ctrl-C.
fn ctrl_c_watch() -> tokio::sync::watch::Receiver<bool> {
    let (tx, rx) = tokio::sync::watch::channel(false);
    tokio::spawn(async move {
        if tokio::signal::ctrl_c().await.is_ok() {
            let _ = tx.send(true);
            // Keep the sender: a dropped sender is not a Ctrl-C.
            std::future::pending::<()>().await;
        }
    });
    rx
}

/// Prints the summary, writes the flown trace, and picks the exit code.
fn finish_flight(
    out: &mut impl Write,
    report: &handover::flight::FlightReport,
    trace: Option<&std::path::Path>,
) -> Result<Exit, Failure> {
    if let (Some(p), Some(f)) = (trace, &report.flown) {
        std::fs::write(p, f.trajectory.to_csv()).map_err(|e| cannot_write(p, e))?;
    }
    // The flight is over: a closed stdout loses the summary, not the flight's exit code.
    let _ = writeln!(out, "{report}");
    Ok(report.exit())
}
