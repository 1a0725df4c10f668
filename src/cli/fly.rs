//! `handover fly` and `handover demo`: the flight's flags, turned into the executor's
//! settings, and the two runners.

use super::exit::{
    self, bad_input, cannot_read, cannot_write, failure, plan_failure, Exit, Failure,
};
use super::sim::{personality_name, VehicleArgs};
use super::{read_key, runtime};
use clap::ValueEnum;
use handover::demo::{self, SimEnd};
use handover::flight::{self, say, FlySettings};
use handover::{flightlog, mission, traj};
use std::io::Write;
use std::path::PathBuf;

/// `handover fly`'s flags.
#[derive(clap::Args)]
pub struct FlyCommand {
    /// The mission file.
    pub(super) mission: PathBuf,
    /// Where the autopilot is (see the grammar below). For a fleet, NAME=URL once per
    /// vehicle: one link each; vehicles given the same URL, or a URL alone (every vehicle),
    /// share one link and are told apart by the system_id of their [[vehicles]] entry.
    #[arg(
        help_heading = "Connection",
        long,
        default_value = "udpin:0.0.0.0:14540",
        value_name = "URL"
    )]
    pub(super) connect: Vec<String>,
    /// The companion's MAVLink system id (the vehicle's own, for a companion on board).
    #[arg(
        help_heading = "Connection",
        long,
        default_value_t = 1,
        value_name = "N"
    )]
    pub(super) system_id: u8,
    /// The companion's MAVLink component id (191: onboard computer).
    #[arg(
        help_heading = "Connection",
        long,
        default_value_t = 191,
        value_name = "N"
    )]
    pub(super) component_id: u8,
    /// MAVLink 2 signing key file: 64 hex characters (the 32-byte key), or a passphrase
    /// hashed with SHA-256 as MAVProxy does. [default: unsigned]
    #[arg(help_heading = "Connection", long, value_name = "FILE")]
    pub(super) signing_key: Option<PathBuf>,
    /// Wait this long for an autopilot's heartbeat, seconds.
    #[arg(
        help_heading = "Connection",
        long,
        default_value_t = 10.0,
        value_name = "SECONDS"
    )]
    pub(super) heartbeat_timeout: f64,
    #[command(flatten)]
    pub(super) fly: FlyArgs,
}

/// `handover demo`'s flags.
#[derive(clap::Args)]
pub struct DemoCommand {
    /// The mission file (default: the mock-up, built in).
    pub(super) mission: Option<PathBuf>,
    /// Sign MAVLink 2 on both sides with this key file (as `fly --signing-key`).
    /// [default: unsigned]
    #[arg(help_heading = "Connection", long, value_name = "FILE")]
    pub(super) signing_key: Option<PathBuf>,
    /// An operator steps somewhere else during the flight: NAME,T,X,Y,Z[,HEADING] (mission
    /// time T, seconds; the new position, and heading, in the mission frame); repeatable.
    #[arg(
        help_heading = "Faults",
        long = "move-operator",
        value_name = "NAME,T,X,Y,Z[,H]",
        allow_negative_numbers = true
    )]
    pub(super) move_operator: Vec<String>,
    /// Sim time stands still while the companion replans, so the flight in sim time is the
    /// same however long planning takes on this machine (a busy machine, a slow one). For
    /// tests and comparisons: a real vehicle flies on while the companion plans, and by
    /// default the sim does too.
    #[arg(help_heading = "Sim vehicle", long)]
    pub(super) sim_waits_for_plans: bool,
    /// A fleet's vehicle leaves the mission at mission time T, into its --on-abort safe state,
    /// as one whose link is lost or a pilot takes: NAME,T (repeatable). The others cover its
    /// operators not yet served (unless --no-cover). [default: none]
    #[arg(help_heading = "Faults", long = "drop", value_name = "NAME,T")]
    pub(super) drop: Vec<String>,
    /// A fleet flies on without covering a vehicle that leaves: its operators not yet served
    /// stay unserved (for comparisons). [default: cover]
    #[arg(help_heading = "Faults", long)]
    pub(super) no_cover: bool,
    #[command(flatten)]
    pub(super) vehicle: VehicleArgs,
    #[command(flatten)]
    pub(super) fly: FlyArgs,
}

/// `handover fly`: connect, plan, fly, land; the summary; the exit code of the flight.
pub fn fly(a: FlyCommand) -> Result<Exit, Failure> {
    if a.connect.iter().any(|c| named(c).is_some()) {
        let (fleet, bytes) = mission::load_fleet_with_bytes(&a.mission)?;
        return super::fleet::fly(a, fleet, bytes);
    }
    let connect = match a.connect.as_slice() {
        [one] => one
            .parse::<handover::link::Address>()
            .map_err(|e| bad_input(format!("--connect {one}: {e}")))?,
        _ => {
            return Err(bad_input(format!(
                "--connect is given {} times: one vehicle takes one URL (NAME=URL, once per vehicle, is for a fleet)",
                a.connect.len()
            )))
        }
    };
    let mut settings = a.fly.settings(connect)?;
    settings.system_id = a.system_id;
    settings.component_id = a.component_id;
    settings.heartbeat_timeout = a.heartbeat_timeout;
    // Every number is checked before any file is read or anything connects.
    settings.validate().map_err(|e| bad_input(e.to_string()))?;
    // Read once: one vehicle's mission, or a fleet whose vehicles share this one link.
    let (fleet, bytes) = mission::load_fleet_with_bytes(&a.mission)?;
    if fleet.vehicles.len() > 1 {
        return super::fleet::fly(a, fleet, bytes);
    }
    let FlyCommand {
        mission: path,
        signing_key,
        fly,
        ..
    } = a;
    settings.signing_key = read_key(signing_key.as_deref())?;
    let m = fleet.site().clone();
    read_update_files(&fly, &m, &mut settings)?;
    let source = plan_source(&m, &bytes, fly.plan.as_deref())?;
    let log = fly.log_setup(&m, &path.display().to_string(), bytes, &settings);
    let rt = runtime()?;
    let report = rt.block_on(async {
        let cancel = ctrl_c_token();
        flight::with_log(
            log,
            settings,
            |r: &flight::FlightReport| r.autopilot.is_some(),
            |s| flight::fly(&m, source, s, cancel),
        )
        .await
    });
    let report = report.map_err(failure)?;
    finish_flight(&report, fly.trace.as_deref())
}

/// `--connect NAME=URL`: the vehicle's name and the URL (`None`: a URL alone). A URL's own
/// `=` comes after its scheme's `:`.
pub(super) fn named(text: &str) -> Option<(&str, &str)> {
    let (name, url) = text.split_once('=')?;
    (!name.contains(':')).then_some((name.trim(), url.trim()))
}

/// `handover demo`: the same flight against the built-in sim in this process, and the sim's
/// account of the vehicle at the end.
pub fn demo(a: DemoCommand) -> Result<Exit, Failure> {
    // Read once: one vehicle's mission, or a fleet (one sim per vehicle).
    let (m, bytes) = match &a.mission {
        Some(p) => {
            let (fleet, bytes) = mission::load_fleet_with_bytes(p)?;
            if fleet.vehicles.len() > 1 {
                return super::fleet::demo(a, fleet, bytes);
            }
            (fleet.site().clone(), bytes)
        }
        None => (
            mission::parse(MOCKUP, "missions/mockup.toml (built in)")?,
            MOCKUP.as_bytes().to_vec(),
        ),
    };
    if let Some(d) = a.drop.first() {
        return Err(bad_input(format!(
            "--drop {d}: a vehicle of a fleet leaves; this mission has one vehicle"
        )));
    }
    let DemoCommand {
        mission: path,
        signing_key,
        move_operator: moves,
        sim_waits_for_plans,
        vehicle,
        fly,
        ..
    } = a;
    let sim_base = vehicle.settings(5.0)?;
    let placeholder =
        handover::link::Address::UdpIn(std::net::SocketAddr::from(([127, 0, 0, 1], 0)));
    let mut settings = fly.settings(placeholder)?;
    settings.validate().map_err(|e| bad_input(e.to_string()))?;
    let mut moved = Vec::new();
    for mv in &moves {
        moved.push(move_operator(mv)?);
    }
    settings.updates.extend(moved);
    read_update_files(&fly, &m, &mut settings)?;
    let source = plan_source(&m, &bytes, fly.plan.as_deref())?;
    let key = read_key(signing_key.as_deref())?;
    let (sim, mut settings) =
        demo::on_loopback(sim_base, settings, key).map_err(exit::sim_failure)?;
    if sim_waits_for_plans {
        settings.planning = Some(sim.settings().planning.0.clone());
    }
    if !fly.quiet {
        say(format_args!(
            "demo: the built-in {} sim at {}x real time on 127.0.0.1, mission \"{}\"\n",
            personality_name(sim.settings().autopilot.personality),
            sim.settings().speed,
            m.name
        ));
    }
    let label = path
        .as_ref()
        .map_or("mockup.toml".to_string(), |p| p.display().to_string());
    // The log is checked before the sim starts: a bad --log path flies nothing.
    let log = fly.log_setup(&m, &label, bytes, &settings);
    let rt = runtime()?;
    let ran = rt.block_on(async {
        let cancel = ctrl_c_token();
        flight::with_log(
            log,
            settings,
            |r: &demo::DemoReport| r.flight.autopilot.is_some(),
            |s| demo::fly(&m, source, sim, s, cancel),
        )
        .await
    });
    let ran = ran.map_err(failure)?;
    match ran.sim {
        SimEnd::Report(r) => say(format_args!("{r}\n")),
        SimEnd::Failed(e) => return Err(exit::sim_failure(e)),
        SimEnd::Abnormal(e) => say(format_args!("sim: ended abnormally: {e}\n")),
    }
    finish_flight(&ran.flight, fly.trace.as_deref())
}

/// The mock-up mission, for `demo` with no mission file.
const MOCKUP: &str = include_str!("../../missions/mockup.toml");

/// `fly --help`'s end: the connection grammar (`link::GRAMMAR`, the one definition), then
/// examples.
pub fn fly_help() -> String {
    format!(
        "Connection URLs: {}.\n\n{FLY_EXAMPLES}",
        handover::link::GRAMMAR
    )
}

const FLY_EXAMPLES: &str = "Examples:\n  \
handover fly missions/mockup.toml --connect udpin:0.0.0.0:14540        # PX4 SITL\n  \
handover fly missions/mockup.toml --connect tcpout:127.0.0.1:5760      # ArduPilot SITL\n  \
handover fly missions/mockup.toml --connect serial:/dev/ttyACM0:921600 --geofence\n  \
handover plan missions/mockup.toml --out plan.json\n  \
handover fly missions/mockup.toml --plan plan.json                     # a plan made beforehand\n  \
handover fly missions/mockup.toml --connect udpin:0.0.0.0:14540 --log flight.mcap --live\n  \
handover fly missions/mockup.toml --forward udpout:127.0.0.1:14550     # QGroundControl alongside\n\n\
Every flight writes a log (MCAP; --log, default logs/<UTC time>-<mission>.mcap), checked \
before take-off; open it in Foxglove or read it with `handover inspect` (docs/logs.md).\n\n\
PX4: set COM_OBL_RC_ACT=5 (hold) when flying without RC. See docs/flying.md.";

/// How to fly (`fly` and `demo`).
#[derive(clap::Args)]
pub struct FlyArgs {
    /// A ground station's endpoint, as MAVProxy's --out (same URL grammar as --connect;
    /// `udpout:127.0.0.1:14550` for a QGroundControl on this machine); repeatable. Every
    /// frame from the vehicle goes out there; what the station sends goes to the vehicle,
    /// but for setpoints (SET_POSITION_TARGET_*, SET_ATTITUDE_TARGET), which would fight the
    /// companion's. A mode the station commands (hold, RTL, land) is a pilot taking over.
    /// [default: none]
    #[arg(help_heading = "Connection", long, value_name = "URL")]
    pub(super) forward: Vec<handover::link::Address>,
    /// Fly this plan (from `handover plan --out`) instead of planning after connecting.
    /// [default: plan after connecting]
    #[arg(help_heading = "Planning", long, value_name = "PLAN.json")]
    pub(super) plan: Option<PathBuf>,
    /// Where the mission is: `depot` puts the vehicle, where it stands, below the mission's
    /// start (a mission's [frame] origin takes precedence); `local` takes mission coordinates
    /// as the autopilot's local ENU frame.
    #[arg(help_heading = "Flight", long, value_enum, default_value_t = FrameArg::Depot)]
    frame: FrameArg,
    /// Setpoints per second of autopilot time.
    #[arg(
        help_heading = "Flight",
        long,
        default_value_t = 50.0,
        value_name = "HZ"
    )]
    pub(super) rate: f64,
    /// What to do when the plan is flown.
    #[arg(help_heading = "Flight", long, value_enum, default_value_t = SafeArg::Land)]
    end: SafeArg,
    /// What to do on an abort: Ctrl-C, a refused command, a failed replan.
    #[arg(help_heading = "Flight", long, value_enum, default_value_t = SafeArg::Hold)]
    on_abort: SafeArg,
    /// When the rest of the mission can no longer be satisfied but the vehicle can stay clear
    /// of people and obstacles: fly the best-effort plan, every remaining worker still served
    /// as close to their box as time allows (continue), or stop with a safe action. Danger
    /// (a plan that cannot keep clear, a lost link, a refusal, Ctrl-C) always stops.
    #[arg(help_heading = "Flight", long, value_enum, default_value_t = UnsatArg::Continue, value_name = "WHAT")]
    if_unsatisfiable: UnsatArg,
    /// Upload the workspace as the autopilot's own geofence before take-off.
    #[arg(help_heading = "Flight", long)]
    pub(super) geofence: bool,
    /// Refuse to fly below this battery level, percent.
    #[arg(
        help_heading = "Flight",
        long,
        default_value_t = 30,
        value_name = "PERCENT"
    )]
    pub(super) min_battery: u8,
    /// Wait this long (autopilot seconds) for the vehicle to be ready: a position
    /// estimate, home and the estimator's flags (ArduCopter SITL takes about 42 s).
    #[arg(
        help_heading = "Flight",
        long,
        default_value_t = 60.0,
        value_name = "SECONDS"
    )]
    pub(super) ready_timeout: f64,
    /// After a lost link comes back, end with --on-abort instead of replanning and flying on.
    #[arg(help_heading = "Flight", long)]
    pub(super) no_resume: bool,
    /// Write the flown trajectory (telemetry in the mission frame, on the mission's time grid)
    /// as CSV, for `handover eval --trace`. [default: not written]
    #[arg(help_heading = "Flight", long, value_name = "FILE")]
    pub(super) trace: Option<PathBuf>,
    /// Only warnings and the summary.
    #[arg(help_heading = "Flight", long)]
    pub(super) quiet: bool,
    /// Energy weight W of the planner (as `handover plan`).
    #[arg(
        help_heading = "Planning",
        long,
        default_value_t = 0.0,
        value_name = "W"
    )]
    pub(super) energy_weight: f64,
    /// Watch only: the monitor reports its triggers but the plan is never changed in flight
    /// (a lost link still replans to resume, unless --no-resume).
    #[arg(help_heading = "Monitoring", long)]
    pub(super) no_replan: bool,
    /// Replan when the predicted rho (flown so far + the rest of the plan) falls below this, m.
    #[arg(
        help_heading = "Monitoring",
        long,
        default_value_t = 0.05,
        value_name = "M"
    )]
    pub(super) replan_margin: f64,
    /// Replan when the tracking error stays above --tracking-tolerance (m) for
    /// --tracking-time (s).
    #[arg(
        help_heading = "Monitoring",
        long,
        default_value_t = 0.35,
        value_name = "M"
    )]
    pub(super) tracking_tolerance: f64,
    /// See --tracking-tolerance.
    #[arg(
        help_heading = "Monitoring",
        long,
        default_value_t = 0.5,
        value_name = "SECONDS"
    )]
    pub(super) tracking_time: f64,
    /// Re-time replans: the most time a replan spends searching the schedule of the rest (leg
    /// lengths, approach leads), seconds of wall time; the new plan takes over late enough to
    /// cover it. A dwell broken by a gust needs it: the dwell is flown again and what follows
    /// moves. The search runs below the flight's priority, on the CPU the stream and the
    /// autopilot leave. 0 keeps the schedule the rest inherits (quicker, and it cannot redo a
    /// dwell); docs/monitoring.md, "Re-timed".
    #[arg(
        help_heading = "Monitoring",
        long,
        default_value_t = 0.08,
        value_name = "SECONDS"
    )]
    pub(super) replan_search: f64,
    /// Site updates at given mission times: a file of JSON lines, each with "at" (seconds),
    /// e.g. {"at": 3, "operator": "ho1", "position": [2, 1, 0]} (docs/monitoring.md).
    /// [default: none]
    #[arg(help_heading = "Monitoring", long, value_name = "FILE")]
    pub(super) updates: Option<PathBuf>,
    /// Take site updates as JSON lines on this UDP port of 127.0.0.1 while flying (0: any free
    /// one, said when the flight connects). [default: none]
    #[arg(help_heading = "Monitoring", long, value_name = "PORT")]
    pub(super) updates_port: Option<u16>,
    /// Write the flight log (MCAP: raw MAVLink both ways, telemetry, setpoints, plans, the
    /// monitor, events; docs/logs.md) here. Default: logs/<UTC time>-<mission>.mcap. An
    /// existing file is never overwritten.
    #[arg(help_heading = "Log", long, value_name = "FILE.mcap")]
    pub(super) log: Option<PathBuf>,
    /// Write no flight log.
    #[arg(help_heading = "Log", long, conflicts_with_all = ["log", "live"])]
    pub(super) no_log: bool,
    /// Refuse to fly when the log's disk has less than this free, MiB (a flight of the
    /// mock-up takes about 1 MiB; a minute about 2).
    #[arg(help_heading = "Log", long, default_value_t = 64, value_name = "MIB")]
    pub(super) log_min_free: u64,
    /// Serve the log's channels live over the Foxglove WebSocket protocol while flying
    /// (default address 127.0.0.1:8765; in Foxglove: Open connection, Foxglove WebSocket).
    #[arg(help_heading = "Log", long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
    pub(super) live: Option<std::net::SocketAddr>,
}

impl FlyArgs {
    /// The executor's settings from these flags, connecting to `address`.
    pub(super) fn settings(
        &self,
        address: handover::link::Address,
    ) -> Result<FlySettings, Failure> {
        let f = self;
        let mut s = FlySettings::new(address);
        s.forward = f.forward.clone();
        s.placement = match f.frame {
            FrameArg::Depot => flight::Placement::Depot,
            FrameArg::Local => flight::Placement::Local,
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
        s.monitor.search_time = f.replan_search;
        s.updates_port = f.updates_port;
        s.ready_timeout = f.ready_timeout;
        s.inject_panic = injected_panic()?;
        Ok(s)
    }

    /// The flight log of `fly` or `demo` (`None` with --no-log), and its header.
    pub(super) fn log_setup(
        &self,
        m: &mission::Mission,
        mission_file: &str,
        bytes: Vec<u8>,
        s: &handover::flight::FlySettings,
    ) -> Option<(flightlog::LogSettings, flightlog::LogHeader)> {
        let f = self;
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
                vehicles: Vec::new(),
            },
        ))
    }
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
pub(super) fn read_update_files(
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
    let v = handover::sim::scenario::numbers(rest, n.len()).map_err(|e| bad(&e.to_string()))?;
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
pub(super) fn plan_source(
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

/// A token cancelled on Ctrl-C.
pub(super) fn ctrl_c_token() -> tokio_util::sync::CancellationToken {
    let token = tokio_util::sync::CancellationToken::new();
    let cancel = token.clone();
    tokio::spawn(async move {
        if tokio::signal::ctrl_c().await.is_ok() {
            cancel.cancel();
        }
    });
    token
}

/// Prints the summary, writes the flown trace, and picks the exit code.
pub(super) fn finish_flight(
    report: &handover::flight::FlightReport,
    trace: Option<&std::path::Path>,
) -> Result<Exit, Failure> {
    if let (Some(p), Some(f)) = (trace, &report.flown) {
        std::fs::write(p, f.trajectory.to_csv()).map_err(|e| cannot_write(p, e))?;
    }
    // The flight is over: a closed stdout loses the summary, not the flight's exit code.
    let _ = writeln!(std::io::stdout().lock(), "{report}");
    Ok(exit::flight(report))
}
