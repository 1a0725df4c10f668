//! The built-in sim's flags (`sim` and `demo` share the vehicle's), and `handover sim`.

use super::exit::{bad_input, failure, sim_failure, Exit, Failure};
use super::{read_key, runtime};
use clap::ValueEnum;
use handover::flight::say;
use std::path::PathBuf;

/// `handover sim`'s flags.
#[derive(clap::Args)]
pub struct SimArgs {
    /// Where to send telemetry until someone talks back (HOST:PORT).
    #[arg(
        help_heading = "Connection",
        long,
        default_value = "127.0.0.1:14540",
        value_name = "HOST:PORT"
    )]
    udp_out: std::net::SocketAddr,
    /// Also serve MAVLink over TCP on this port (one client at a time), as ArduPilot SITL does
    /// on 5760. [default: none]
    #[arg(help_heading = "Connection", long, value_name = "PORT")]
    tcp_listen: Option<u16>,
    /// The vehicle's MAVLink system id.
    #[arg(
        help_heading = "Connection",
        long,
        default_value_t = 1,
        value_name = "N"
    )]
    system_id: u8,
    /// MAVLink 2 signing key file (64 hex characters, or a passphrase): unsigned or badly
    /// signed messages are then rejected.
    #[arg(help_heading = "Connection", long, value_name = "FILE")]
    signing_key: Option<PathBuf>,
    #[command(flatten)]
    vehicle: VehicleArgs,
}

/// The simulated vehicle and what goes wrong with it (`sim` and `demo`). In a fleet's demo
/// every fault flag takes `NAME:` before its value for one vehicle only (`--gust
/// uav2:m+5,2,6,0,0`); without it, the value is every vehicle's.

#[derive(clap::Args)]
pub struct VehicleArgs {
    /// Which autopilot to behave like.
    #[arg(help_heading = "Sim vehicle", long, value_enum, default_value_t = AutopilotArg::Px4)]
    autopilot: AutopilotArg,
    /// Run this many times faster than real time (0 < K <= 100); timeouts scale with it.
    /// [default: 1 for `sim`, 5 for `demo`]
    #[arg(help_heading = "Sim vehicle", long, value_name = "K")]
    speed: Option<f64>,
    /// Set a parameter at start, e.g. COM_OBL_RC_ACT=0 (repeatable).
    /// [default: the stack's own values]
    #[arg(
        help_heading = "Sim vehicle",
        long = "param",
        value_name = "NAME=VALUE"
    )]
    params: Vec<String>,
    /// Disturbances and faults from a TOML file (sitl/README.md); the flags below add to it.
    /// [default: none: calm air, no faults]
    #[arg(help_heading = "Faults", long, value_name = "FILE")]
    scenario: Option<PathBuf>,
    /// Steady wind in the local NED frame, m/s: NORTH,EAST,DOWN.
    /// [default: 0,0,0, or the scenario's]
    #[arg(
        help_heading = "Faults",
        long,
        value_name = "N,E,D",
        allow_negative_numbers = true
    )]
    wind: Vec<String>,
    /// A gust: START,DURATION,NORTH,EAST,DOWN (START in sim seconds, or in `demo` m+T,
    /// mission seconds after the plan starts; s; m/s); repeatable.
    /// [default: none, or the scenario's]
    #[arg(
        help_heading = "Faults",
        long = "gust",
        value_name = "T,D,N,E,D",
        allow_negative_numbers = true
    )]
    gusts: Vec<String>,
    /// Standard deviation of the position estimate's noise, m. [default: 0, or the scenario's]
    #[arg(help_heading = "Faults", long, value_name = "M")]
    position_noise: Option<f64>,
    /// Wander of the position estimate, m: a slow random walk about the truth with this
    /// standard deviation per axis (0.3 gives about PX4 SIH's 0.5 m of error).
    /// [default: 0, or the scenario's]
    #[arg(help_heading = "Faults", long, value_name = "M")]
    position_wander: Option<f64>,
    /// Drift of the position estimate from boot, NED m/s: NORTH,EAST,DOWN.
    /// [default: 0,0,0, or the scenario's]
    #[arg(
        help_heading = "Faults",
        long,
        value_name = "N,E,D",
        allow_negative_numbers = true
    )]
    position_drift: Vec<String>,
    /// Fraction of frames lost in each direction (0..1). [default: 0, or the scenario's]
    #[arg(help_heading = "Faults", long, value_name = "FRACTION")]
    loss: Option<f64>,
    /// Added one-way latency, seconds. [default: 0, or the scenario's]
    #[arg(help_heading = "Faults", long, value_name = "SECONDS")]
    latency: Option<f64>,
    /// No frame gets through between these times: START,END (sim seconds, or in `demo` both
    /// in mission seconds: m+12,m+15). [default: none, or the scenario's]
    #[arg(help_heading = "Faults", long, value_name = "START,END")]
    blackout: Vec<String>,
    /// The estimator fails at this time (sim seconds; in `demo` also m+T, mission seconds).
    /// [default: never, or the scenario's]
    #[arg(help_heading = "Faults", long, value_name = "TIME")]
    estimator_failure_at: Vec<String>,
    /// The battery drops to 15% at this time (sim seconds; in `demo` also m+T).
    /// [default: never, or the scenario's]
    #[arg(help_heading = "Faults", long, value_name = "TIME")]
    low_battery_at: Vec<String>,
    /// A pilot takes the vehicle out of offboard/guided at this time (sim seconds; in `demo`
    /// also m+T, mission seconds). [default: never, or the scenario's]
    #[arg(help_heading = "Faults", long, value_name = "TIME")]
    pilot_at: Vec<String>,
    /// The autopilot refuses to arm, with this reason (a failing pre-arm check).
    /// [default: arming allowed, or the scenario's]
    #[arg(help_heading = "Faults", long, value_name = "REASON")]
    deny_arming: Vec<String>,
    /// Seed of the random faults (noise, loss). [default: 0, or the scenario's]
    #[arg(help_heading = "Faults", long, value_name = "N")]
    seed: Option<u64>,
    /// Run sim time on the wall clock alone. By default the sim is in lockstep with a
    /// companion streaming setpoints: it waits (up to 1 s of wall time) for one kept off the
    /// CPU, so a busy machine slows the flight down instead of breaking it.
    #[arg(help_heading = "Sim vehicle", long)]
    free_run: bool,
    /// The vehicle's physics and controller gains (TOML, as sitl/vehicle.toml).
    /// [default: the built-in quadrotor, as sitl/vehicle.toml]
    #[arg(help_heading = "Sim vehicle", long = "vehicle", value_name = "FILE")]
    vehicle_file: Option<PathBuf>,
    /// Geodetic origin of the local frame (GLOBAL_POSITION_INT, HOME_POSITION, fences):
    /// LAT,LON,ALT (degrees, degrees, metres AMSL). [default: 47.397742,8.545594,488 as PX4 SITL]
    #[arg(
        help_heading = "Sim vehicle",
        long,
        value_name = "LAT,LON,ALT",
        allow_negative_numbers = true
    )]
    origin: Option<String>,
    /// Sim seconds after boot until the position estimate is valid (default: PX4 2, ArduPilot 20).
    #[arg(help_heading = "Sim vehicle", long, value_name = "SECONDS")]
    ready_after: Option<f64>,
    /// Sim seconds from an accepted takeoff until the climb begins, the motors' spool-up
    /// (default: PX4 0, ArduPilot 2.85, which puts the first 5 cm of climb 3.1 s after the
    /// takeoff, as ArduCopter SITL does).
    #[arg(help_heading = "Sim vehicle", long, value_name = "SECONDS")]
    takeoff_delay: Option<f64>,
}

impl VehicleArgs {
    /// The sim's settings from these flags (speed `default_speed` unless given), checked:
    /// the vehicle and scenario files read, the flags merged onto them
    /// ([`handover::sim::settings::merge`]).
    pub fn settings(&self, default_speed: f64) -> Result<handover::sim::SimSettings, Failure> {
        self.settings_for(default_speed, None)
    }

    /// [`VehicleArgs::settings`] for vehicle `who.0` of a fleet of `who.1`: the faults marked
    /// for it (`NAME:`) and the unmarked.
    pub fn settings_for(
        &self,
        default_speed: f64,
        who: Option<(&str, &[&str])>,
    ) -> Result<handover::sim::SimSettings, Failure> {
        let unreadable = |e: handover::sim::FileError| bad_input(e.to_string());
        let vehicle = self
            .vehicle_file
            .as_deref()
            .map(handover::sim::VehicleParams::read)
            .transpose()
            .map_err(unreadable)?;
        let scenario = self
            .scenario
            .as_deref()
            .map(handover::sim::Scenario::read)
            .transpose()
            .map_err(unreadable)?;
        handover::sim::settings::merge(scenario, vehicle, &overrides(self, who)?, default_speed)
            .map_err(|e| bad_input(e.to_string()))
    }
}

/// The flags as the sim's overrides, their values as given (the library checks them): for
/// the one vehicle (`who` none), or for vehicle `who.0` of a fleet of `who.1`, which takes
/// the values marked `NAME:` for it and those unmarked.
fn overrides(
    v: &VehicleArgs,
    who: Option<(&str, &[&str])>,
) -> Result<handover::sim::Overrides, Failure> {
    let many = |flag: &str, values: &[String]| pick_all(flag, values, who);
    let one = |flag: &str, values: &[String]| -> Result<Option<String>, Failure> {
        let mut got = pick_all(flag, values, who)?;
        match got.len() {
            0 | 1 => Ok(got.pop()),
            _ => Err(bad_input(format!(
                "--{flag} is given {} times{}: give it once",
                got.len(),
                who.map_or(String::new(), |(n, _)| format!(" for {n}"))
            ))),
        }
    };
    Ok(handover::sim::Overrides {
        personality: v.autopilot.into(),
        speed: v.speed,
        params: many("param", &v.params)?,
        origin: v.origin.clone(),
        ready_after: v.ready_after,
        takeoff_delay: v.takeoff_delay,
        wind: one("wind", &v.wind)?,
        gusts: many("gust", &v.gusts)?,
        position_noise: v.position_noise,
        position_wander: v.position_wander,
        position_drift: one("position-drift", &v.position_drift)?,
        loss: v.loss,
        latency: v.latency,
        blackout: one("blackout", &v.blackout)?,
        estimator_failure_at: one("estimator-failure-at", &v.estimator_failure_at)?,
        low_battery_at: one("low-battery-at", &v.low_battery_at)?,
        pilot_at: one("pilot-at", &v.pilot_at)?,
        deny_arming: one("deny-arming", &v.deny_arming)?,
        // Each vehicle its own noise.
        seed: match who {
            Some((n, names)) => {
                let i = names.iter().position(|x| *x == n).unwrap_or(0) as u64;
                Some(v.seed.unwrap_or(0).wrapping_add(i))
            }
            None => v.seed,
        },
        free_run: v.free_run,
    })
}

/// The values of `--FLAG` that are vehicle `who.0`'s: `NAME:VALUE` for it, and the unmarked.
/// A `NAME:` of no vehicle of the fleet is bad input; for one vehicle (`who` none) every value
/// is its own, and a `NAME:` is refused.
fn pick_all(
    flag: &str,
    values: &[String],
    who: Option<(&str, &[&str])>,
) -> Result<Vec<String>, Failure> {
    let mut out = Vec::new();
    for value in values {
        // A reason (`--deny-arming`) may hold a colon of its own: only a leading name counts.
        let marked = value
            .split_once(':')
            .filter(|(n, _)| {
                let mut c = n.chars();
                c.next().is_some_and(|c| c.is_ascii_alphabetic())
                    && c.all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            })
            .filter(|(n, _)| flag != "deny-arming" || who.is_some_and(|(_, ns)| ns.contains(n)));
        match (marked, who) {
            (None, _) => out.push(value.clone()),
            (Some((n, rest)), Some((me, names))) => {
                if !names.contains(&n) {
                    return Err(bad_input(format!(
                        "--{flag} {value}: no vehicle {n} in this fleet ({})",
                        names.join(", ")
                    )));
                }
                if n == me {
                    out.push(rest.to_string());
                }
            }
            (Some((n, _)), None) => {
                return Err(bad_input(format!(
                "--{flag} {value}: `{n}:` picks a vehicle of a fleet; this mission has one vehicle"
            )))
            }
        }
    }
    Ok(out)
}

/// `handover sim`: the simulated vehicle until Ctrl-C.
pub fn sim(a: SimArgs) -> Result<Exit, Failure> {
    let SimArgs {
        udp_out,
        tcp_listen,
        system_id,
        signing_key,
        vehicle,
    } = a;
    let mut settings = vehicle.settings(1.0)?;
    if !settings.autopilot.scenario.deferred.is_empty() {
        return Err(bad_input(
            "mission times (m+T) need the companion in the same process to say when the plan starts: use them with `handover demo`, or give sim seconds".to_string(),
        ));
    }
    settings.autopilot.system_id = system_id;
    settings.validate().map_err(|e| bad_input(e.to_string()))?;
    settings.udp_out = udp_out;
    settings.tcp_listen = tcp_listen.map(|p| std::net::SocketAddr::from(([0, 0, 0, 0], p)));
    settings.signing_key = read_key(signing_key.as_deref())?;
    let speed = settings.speed;
    let personality = settings.autopilot.personality;
    // Bound before it is said, so that the ports said (any free one for port 0) are the
    // sim's own.
    let sim = handover::sim::Sim::bind(settings).map_err(sim_failure)?;
    let from = sim.udp_addr().map_err(failure)?;
    let tcp = match sim.tcp_addr().map_err(failure)? {
        Some(a) => format!(", serving TCP on {a}"),
        None => String::new(),
    };
    say(format_args!(
        "handover sim: {} vehicle, system id {system_id}, sending to {udp_out} from {from}{tcp}, {speed}x real time; Ctrl-C stops it\n",
        personality_name(personality)
    ));
    let rt = runtime()?;
    rt.block_on(sim.run(async {
        let _ = tokio::signal::ctrl_c().await;
    }))
    .map_err(sim_failure)?;
    Ok(Exit::Success)
}

/// The stack's name, for what the sim and the demo say.
pub fn personality_name(p: handover::sim::Personality) -> &'static str {
    match p {
        handover::sim::Personality::Px4 => "PX4",
        handover::sim::Personality::ArduPilot => "ArduPilot",
    }
}

/// `--autopilot`.
#[derive(Clone, Copy, ValueEnum)]
pub enum AutopilotArg {
    /// PX4 (OFFBOARD).
    Px4,
    /// ArduPilot copter (GUIDED).
    Ardupilot,
}

impl From<AutopilotArg> for handover::sim::Personality {
    fn from(a: AutopilotArg) -> Self {
        match a {
            AutopilotArg::Px4 => handover::sim::Personality::Px4,
            AutopilotArg::Ardupilot => handover::sim::Personality::ArduPilot,
        }
    }
}
