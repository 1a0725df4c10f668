//! The `handover` command: parses arguments, calls the library, maps the outcome to an exit
//! code (`docs/exit-codes.md`). Nothing else lives here.

use clap::{Parser, Subcommand, ValueEnum};
use handover::exit::Exit;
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
    /// rest-to-rest legs), a first check that the horizon is long enough.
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
        /// Weight W of the energy in the objective rho - W E (W >= 0).
        #[arg(
            long,
            default_value_t = 0.0,
            value_name = "W",
            allow_negative_numbers = true
        )]
        energy_weight: f64,
        /// Least energy subject to rho >= R (metres), instead of rho - W E.
        #[arg(long, value_name = "R", allow_negative_numbers = true)]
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

/// `handover sim`'s flags.
#[derive(clap::Args)]
struct SimArgs {
    /// Which autopilot to behave like.
    #[arg(long, value_enum, default_value_t = AutopilotArg::Px4)]
    autopilot: AutopilotArg,
    /// Where to send telemetry until someone talks back (HOST:PORT).
    #[arg(long, default_value = "127.0.0.1:14540", value_name = "HOST:PORT")]
    udp_out: std::net::SocketAddr,
    /// Also serve MAVLink over TCP on this port (one client at a time), as ArduPilot SITL does
    /// on 5760.
    #[arg(long, value_name = "PORT")]
    tcp_listen: Option<u16>,
    /// Run this many times faster than real time (0 < K <= 100); timeouts scale with it.
    #[arg(long, default_value_t = 1.0, value_name = "K")]
    speed: f64,
    /// The vehicle's MAVLink system id.
    #[arg(long, default_value_t = 1, value_name = "N")]
    system_id: u8,
    /// Set a parameter at start, e.g. COM_OBL_RC_ACT=0 (repeatable).
    #[arg(long = "param", value_name = "NAME=VALUE")]
    params: Vec<String>,
    /// Disturbances and faults from a TOML file (sitl/README.md); the flags below add to it.
    #[arg(long, value_name = "FILE")]
    scenario: Option<PathBuf>,
    /// Steady wind in the local NED frame, m/s: NORTH,EAST,DOWN.
    #[arg(long, value_name = "N,E,D", allow_negative_numbers = true)]
    wind: Option<String>,
    /// A gust: START,DURATION,NORTH,EAST,DOWN (s, s, m/s); repeatable.
    #[arg(long = "gust", value_name = "T,D,N,E,D", allow_negative_numbers = true)]
    gusts: Vec<String>,
    /// Standard deviation of the position estimate's noise, m.
    #[arg(long, value_name = "M")]
    position_noise: Option<f64>,
    /// Drift of the position estimate from boot, NED m/s: NORTH,EAST,DOWN.
    #[arg(long, value_name = "N,E,D", allow_negative_numbers = true)]
    position_drift: Option<String>,
    /// Fraction of frames lost in each direction (0..1).
    #[arg(long, value_name = "FRACTION")]
    loss: Option<f64>,
    /// Added one-way latency, seconds.
    #[arg(long, value_name = "SECONDS")]
    latency: Option<f64>,
    /// No frame gets through between these sim times: START,END seconds.
    #[arg(long, value_name = "START,END")]
    blackout: Option<String>,
    /// The estimator fails at this sim time (seconds).
    #[arg(long, value_name = "SECONDS")]
    estimator_failure_at: Option<f64>,
    /// The battery drops to 15% at this sim time (seconds).
    #[arg(long, value_name = "SECONDS")]
    low_battery_at: Option<f64>,
    /// A pilot takes the vehicle out of offboard/guided at this sim time (seconds).
    #[arg(long, value_name = "SECONDS")]
    pilot_at: Option<f64>,
    /// Seed of the random faults (noise, loss).
    #[arg(long, value_name = "N")]
    seed: Option<u64>,
    /// The vehicle's physics and controller gains (TOML, as sitl/vehicle.toml).
    #[arg(long, value_name = "FILE")]
    vehicle: Option<PathBuf>,
    /// Geodetic origin of the local frame (GLOBAL_POSITION_INT, HOME_POSITION, fences):
    /// LAT,LON,ALT (degrees, degrees, metres AMSL).
    #[arg(long, value_name = "LAT,LON,ALT", allow_negative_numbers = true)]
    origin: Option<String>,
    /// Sim seconds after boot until the position estimate is valid (default: PX4 2, ArduPilot 20).
    #[arg(long, value_name = "SECONDS")]
    ready_after: Option<f64>,
    /// MAVLink 2 signing key file (64 hex characters, or a passphrase): unsigned or badly
    /// signed messages are then rejected.
    #[arg(long, value_name = "FILE")]
    signing_key: Option<PathBuf>,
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
                eprintln!("{message}");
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
            LoadError::Io { .. } => Failure {
                exit: Exit::Failure,
                message: format!("error: {e}"),
            },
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
        Failure {
            exit: Exit::Failure,
            message: format!("error: writing output: {e}"),
        }
    }
}

impl From<spec::CsvError> for Failure {
    fn from(e: spec::CsvError) -> Self {
        let exit = match &e {
            spec::CsvError::Io { .. } => Exit::Failure,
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
        Failure {
            exit: Exit::Failure,
            message: format!("error: {e}"),
        }
    }
}

fn plan_failure(e: traj::PlanError) -> Failure {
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
            let m = mission::load(&path)?;
            write!(out, "{}", mission::summary(&m))?;
            if explain {
                writeln!(out)?;
                write!(out, "{}", mission::explain(&m))?;
            }
            writeln!(out, "{}: ok", path.display())?;
            Ok(Exit::Success)
        }
        Command::Spec {
            mission: path,
            width,
            max_operators,
        } => {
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
            let bytes = std::fs::read(&path).map_err(|source| LoadError::Io {
                path: path.clone(),
                source,
            })?;
            let m = mission::parse(
                &String::from_utf8_lossy(&bytes),
                &path.display().to_string(),
            )?;
            let settings = traj::TrajSettings {
                energy_weight,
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
            let plan = if guess_only {
                traj::plan_guess(&m, &settings)
            } else {
                traj::plan(&m, &settings)
            };
            let plan = plan.map_err(plan_failure)?;
            let report = traj::PlanReport::new(&m, &plan, &settings)
                .map_err(|e| bad_input(e.to_string()))?;
            let write_err = |p: &PathBuf, e: String| Failure {
                exit: Exit::Failure,
                message: format!("error: cannot write {}: {e}", p.display()),
            };
            if let Some(p) = &csv {
                std::fs::write(p, plan.trajectory.to_csv())
                    .map_err(|e| write_err(p, e.to_string()))?;
            }
            if let Some(p) = &plan_out {
                traj::PlanFile::new(&m, &bytes, &plan, report.settings_record())
                    .write(p)
                    .map_err(|e| write_err(p, e.to_string()))?;
            }
            if let Some(p) = &svg {
                handover::plot::plan_svg(&m, &plan.trajectory, &plan.score, p)
                    .map_err(|e| write_err(p, e.to_string()))?;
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
                autopilot,
                udp_out,
                tcp_listen,
                speed,
                system_id,
                params,
                scenario,
                wind,
                gusts,
                position_noise,
                position_drift,
                loss,
                latency,
                blackout,
                estimator_failure_at,
                low_battery_at,
                pilot_at,
                seed,
                vehicle,
                origin,
                ready_after,
                signing_key,
            } = *args;
            let personality = match autopilot {
                AutopilotArg::Px4 => handover::sim::Personality::Px4,
                AutopilotArg::Ardupilot => handover::sim::Personality::ArduPilot,
            };
            let mut ap = handover::sim::AutopilotConfig::new(personality);
            ap.system_id = system_id;
            if let Some(r) = ready_after {
                ap.ready_after = r;
            }
            if let Some(f) = &vehicle {
                ap.vehicle = handover::sim::VehicleParams::read(f).map_err(bad_input)?;
            }
            if let Some(o) = &origin {
                let v = handover::sim::scenario::numbers(o, 3)
                    .map_err(|e| bad_input(format!("--origin {o}: {e}")))?;
                ap.origin = (v[0], v[1], v[2]);
            }
            let mut settings = handover::sim::SimSettings::new(ap);
            settings.udp_out = udp_out;
            settings.tcp_listen = tcp_listen.map(|p| std::net::SocketAddr::from(([0, 0, 0, 0], p)));
            settings.speed = speed;
            let mut sc = match &scenario {
                Some(f) => handover::sim::Scenario::read(f).map_err(bad_input)?,
                None => handover::sim::Scenario::default(),
            };
            let triple = |flag: &str, v: &str, n: usize| {
                handover::sim::scenario::numbers(v, n)
                    .map_err(|e| bad_input(format!("--{flag} {v}: {e}")))
            };
            if let Some(w) = &wind {
                let v = triple("wind", w, 3)?;
                sc.wind = [v[0], v[1], v[2]];
            }
            for g in &gusts {
                let v = triple("gust", g, 5)?;
                sc.gusts.push(handover::sim::Gust {
                    start: v[0],
                    duration: v[1],
                    velocity: [v[2], v[3], v[4]],
                });
            }
            if let Some(d) = &position_drift {
                let v = triple("position-drift", d, 3)?;
                sc.position_drift = [v[0], v[1], v[2]];
            }
            if let Some(b) = &blackout {
                let v = triple("blackout", b, 2)?;
                sc.blackout = Some([v[0], v[1]]);
            }
            sc.position_noise = position_noise.unwrap_or(sc.position_noise);
            sc.loss = loss.unwrap_or(sc.loss);
            sc.latency = latency.unwrap_or(sc.latency);
            sc.estimator_failure_at = estimator_failure_at.or(sc.estimator_failure_at);
            sc.low_battery_at = low_battery_at.or(sc.low_battery_at);
            sc.pilot_at = pilot_at.or(sc.pilot_at);
            sc.seed = seed.unwrap_or(sc.seed);
            sc.validate().map_err(bad_input)?;
            settings.autopilot.scenario = sc;
            if let Some(f) = signing_key {
                let text = std::fs::read_to_string(&f).map_err(|e| Failure {
                    exit: Exit::Failure,
                    message: format!("error: cannot read {}: {e}", f.display()),
                })?;
                settings.signing_key = Some(
                    handover::link::signing_key(&text)
                        .map_err(|e| bad_input(format!("{}: {e}", f.display())))?,
                );
            }
            let known = handover::sim::autopilot::default_params(personality);
            let mut overrides = Vec::new();
            for p in &params {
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
                let v: f32 = value
                    .parse()
                    .map_err(|_| bad_input(format!("--param {p}: {value} is not a number")))?;
                overrides.push((name.to_string(), v));
            }
            settings.autopilot.params = overrides;
            eprintln!("handover sim: {} vehicle, system id {system_id}, sending to {udp_out}, {speed}x real time; Ctrl-C stops it", match personality { handover::sim::Personality::Px4 => "PX4", handover::sim::Personality::ArduPilot => "ArduPilot" });
            let rt = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
                .map_err(|e| Failure {
                    exit: Exit::Failure,
                    message: format!("error: {e}"),
                })?;
            rt.block_on(handover::sim::run(settings, async {
                let _ = tokio::signal::ctrl_c().await;
            }))
            .map_err(|e| Failure {
                exit: match e {
                    handover::sim::SimError::Settings(_) => Exit::BadInput,
                    _ => Exit::Failure,
                },
                message: format!("error: {e}"),
            })?;
            Ok(Exit::Success)
        }
        Command::Eval {
            mission: path,
            trajectory,
            json,
            trace,
            lse_k,
        } => {
            let m = mission::load(&path)?;
            let traj = spec::Trajectory::read_csv(&trajectory)?;
            if !(lse_k.is_finite() && lse_k > 0.0) {
                return Err(bad_input(format!(
                    "--lse-k must be a positive number, not {lse_k}"
                )));
            }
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
