//! Flying the mission: the companion's executor.
//!
//! ```text
//! connect ─► heartbeat (detect PX4 / ArduPilot) ─► request telemetry ─► ready (home, estimator)
//!   ─► preflight (armed? landed? battery?) ─► anchor the mission ─► plan ─► [geofence]
//!   ─► take off (the adapter's steps; PX4: pre-stream ≥ 1 s, then OFFBOARD) ─► transit to start
//!   ─► fly the plan (mission time 0 at the start) ─► end (land | hold | rtl) ─► summary
//! ```
//!
//! Safety: every way out after arming goes through [`safe`]: it keeps streaming a hold
//! setpoint until the autopilot shows the safe mode (escalating hold → land when it does not),
//! and only then stops the stream. A lost link stops the mission clock and the stream (the
//! autopilot's own failsafe acts, or ArduPilot holds its last target); when the link is back
//! the companion commands hold, re-reads the vehicle, and resumes by replanning from where the
//! vehicle is, or ends with `--on-abort`.
//!
//! Owns: the flight sequence, the setpoint stream, the summary. Refuses to own: firmware
//! quirks ([`crate::autopilot`]), bytes on the wire ([`crate::link`]), planning
//! ([`crate::traj`]).

mod anchor;
mod clock;
mod connect;
mod console;
mod course;
mod crew;
mod exec;
mod fence;
mod link_loss;
mod link_task;
mod logged;
mod prepare;
mod replanning;
mod report;
mod resume;
mod safe;
mod session;
mod setpoints;
mod state;
mod stop;
mod stream;
mod supervise;
mod takeoff;
mod track;

pub use crate::autopilot::SafeAction;
pub use anchor::{Anchor, Placement};
pub use console::say;
pub use crew::{Board, Member, Phase, Seat, GATE_LEAD, SEPARATION_LOOKAHEAD};
pub use exec::fly;
pub use logged::{with_log, with_logs};
pub use report::{FlightReport, GroundDrift, Jitter, LinkCounts, Outcome, Safety, Takeoff};
pub use supervise::{InjectPanic, InjectPanicError, PanicPoint};

use crate::flightlog::Recorder;
use crate::link::Address;
use crate::mission::Update;
use crate::monitor::MonitorSettings;
use crate::traj::{Plan, TrajSettings};

/// How to fly. Times are seconds of autopilot time unless said otherwise.
#[derive(Clone, Debug)]
pub struct FlySettings {
    /// Where the autopilot is.
    pub connect: Address,
    /// The vehicle's port on a link it shares with others (a fleet's one link carrying
    /// several system ids, [`crate::link::hub`]), opened on `connect` by the caller: taken
    /// instead of opening `connect`. Default none.
    pub shared: Option<crate::link::hub::Port>,
    /// Ground stations' endpoints (`--forward`): the vehicle's frames go out to each, and
    /// what they send goes to the vehicle but for setpoints ([`crate::link::forward`]).
    /// Default none.
    pub forward: Vec<Address>,
    /// Our MAVLink system id. Default 1 (a companion on the vehicle).
    pub system_id: u8,
    /// Our component id. Default 191 (`MAV_COMP_ID_ONBOARD_COMPUTER`).
    pub component_id: u8,
    /// MAVLink 2 signing key.
    pub signing_key: Option<[u8; 32]>,
    /// Where the mission is.
    pub placement: Placement,
    /// Setpoints per second. Default 50.
    pub rate: f64,
    /// Setpoints stream this long before the switch to OFFBOARD. Default 1.0.
    pub prestream: f64,
    /// What to do at the end. Default land.
    pub end: SafeAction,
    /// What to do on an abort (Ctrl-C, refusal, failed replan). Default hold.
    pub on_abort: SafeAction,
    /// When the rest of the mission can no longer be satisfied but the vehicle can stay
    /// clear: `None` flies the best-effort plan (every remaining worker still served, as
    /// close to their box as time allows); `Some(action)` stops with it. Default `None`.
    pub if_unsatisfiable: Option<SafeAction>,
    /// Upload the workspace as the autopilot's geofence.
    pub geofence: bool,
    /// Refuse to fly below this battery level, percent. Default 30.
    pub min_battery: u8,
    /// Wait this long for an autopilot's heartbeat, wall seconds. Default 10.
    pub heartbeat_timeout: f64,
    /// Wait this long for a valid position and home. Default 60.
    pub ready_timeout: f64,
    /// No heartbeat for this long: the link is lost. Default 2.
    pub link_timeout: f64,
    /// After a loss, wait this long for the link to come back. Default 30.
    pub link_return_timeout: f64,
    /// Tries per command. Default 5.
    pub command_attempts: u32,
    /// Time per try. Default 1.0.
    pub command_timeout: f64,
    /// After a link loss, resume by replanning (else end with `on_abort`). Default true.
    pub resume: bool,
    /// Speed of the transit from the takeoff point to the start, m/s. Default 0.5.
    pub transit_speed: f64,
    /// Only warnings and the summary.
    pub quiet: bool,
    /// Planner settings (planning and replanning).
    pub traj: TrajSettings,
    /// The live monitor's triggers and replanning.
    pub monitor: MonitorSettings,
    /// Site updates at given mission times (`--updates FILE`, `demo --move-operator`).
    pub updates: Vec<(f64, Update)>,
    /// Take site updates as JSON lines on this local UDP port (127.0.0.1); 0 takes any free
    /// one, which the flight says when it binds it.
    pub updates_port: Option<u16>,
    /// Where the flight's records go (the flight log). Default: nowhere.
    pub log: Recorder,
    /// A panic to inject, for tests of the supervisor (`HANDOVER_INJECT_PANIC`). Default none.
    pub inject_panic: Option<InjectPanic>,
    /// Told the autopilot time at which the plan starts (mission time 0), once: how the demo's
    /// sim places faults given in mission time. Default none.
    pub mission_start: Option<std::sync::Arc<std::sync::OnceLock<f64>>>,
    /// Set while a replan runs, and the flight's clock paused meanwhile: how the demo's sim
    /// waits for the planner (`demo --sim-waits-for-plans`). Default none: the vehicle flies
    /// on while the companion plans, as a real one does.
    pub planning: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    /// This vehicle's seat in a fleet flown by this companion ([`Seat`]): one mission time 0
    /// for all, the others' plans kept apart from, operators handed over. Default none (a
    /// vehicle alone).
    pub crew: Option<Seat>,
    /// Leave the mission at this mission time, s, into the `--on-abort` safe state, as a
    /// vehicle of a fleet that drops out (`demo --drop NAME,T`). Default none.
    pub leave_at: Option<f64>,
}

impl FlySettings {
    /// Defaults for a connection.
    pub fn new(connect: Address) -> Self {
        FlySettings {
            connect,
            shared: None,
            forward: Vec::new(),
            system_id: 1,
            component_id: 191,
            signing_key: None,
            placement: Placement::Depot,
            rate: 50.0,
            prestream: 1.0,
            end: SafeAction::Land,
            on_abort: SafeAction::Hold,
            if_unsatisfiable: None,
            geofence: false,
            min_battery: 30,
            heartbeat_timeout: 10.0,
            ready_timeout: 60.0,
            link_timeout: 2.0,
            link_return_timeout: 30.0,
            command_attempts: 5,
            command_timeout: 1.0,
            resume: true,
            transit_speed: 0.5,
            quiet: false,
            traj: TrajSettings::default(),
            monitor: MonitorSettings::default(),
            updates: Vec::new(),
            updates_port: None,
            log: Recorder::off(),
            inject_panic: None,
            mission_start: None,
            planning: None,
            crew: None,
            leave_at: None,
        }
    }

    /// Checks the numbers: each finite and in its documented range, so that no later
    /// conversion (to a `Duration`, a rate) can fail.
    ///
    /// # Errors
    /// The first setting out of range, named as its flag.
    pub fn validate(&self) -> Result<(), SettingsError> {
        let within = |name: &'static str, v: f64, lo: f64, hi: f64, unit: &'static str| {
            if v.is_finite() && v > lo && v <= hi {
                Ok(())
            } else {
                Err(SettingsError::OutOfRange {
                    name,
                    value: v,
                    lo,
                    hi,
                    unit,
                })
            }
        };
        within("rate", self.rate, 0.0, 500.0, "Hz")?;
        if self.rate < 2.0 {
            return Err(SettingsError::RateTooLow(self.rate));
        }
        within("prestream", self.prestream, 0.0, 60.0, "s")?;
        within(
            "heartbeat-timeout",
            self.heartbeat_timeout,
            0.0,
            3600.0,
            "s",
        )?;
        within("ready-timeout", self.ready_timeout, 0.0, 3600.0, "s")?;
        within("link-timeout", self.link_timeout, 0.0, 60.0, "s")?;
        within(
            "link-return-timeout",
            self.link_return_timeout,
            0.0,
            3600.0,
            "s",
        )?;
        within("command-timeout", self.command_timeout, 0.0, 60.0, "s")?;
        within("transit-speed", self.transit_speed, 0.0, 20.0, "m/s")?;
        if self.command_attempts == 0 || self.command_attempts > 100 {
            return Err(SettingsError::CommandAttempts(self.command_attempts));
        }
        if self.min_battery > 100 {
            return Err(SettingsError::MinBattery(self.min_battery));
        }
        if self.system_id == 0 {
            return Err(SettingsError::Broadcast("system-id"));
        }
        if self.component_id == 0 {
            return Err(SettingsError::Broadcast("component-id"));
        }
        self.monitor.validate().map_err(SettingsError::Monitor)?;
        self.traj.validate().map_err(SettingsError::Planner)
    }
}

/// A flight setting out of range, named as its flag.
#[derive(Debug, thiserror::Error)]
pub enum SettingsError {
    /// A number outside `(lo, hi]`, or not finite.
    #[error("--{name} must be a number above {lo} and at most {hi} {unit}, not {value}")]
    OutOfRange {
        /// The flag.
        name: &'static str,
        /// What was given.
        value: f64,
        /// The bound it must be above.
        lo: f64,
        /// The bound it may reach.
        hi: f64,
        /// The unit.
        unit: &'static str,
    },
    /// A setpoint rate PX4 takes for a lost stream.
    #[error("--rate {0} Hz: PX4 needs more than 2 Hz; use 2..500")]
    RateTooLow(f64),
    /// Tries per command outside 1..100.
    #[error("--command-attempts must be 1..100, not {0}")]
    CommandAttempts(u32),
    /// A battery level over 100%.
    #[error("--min-battery {0} is over 100%")]
    MinBattery(u8),
    /// A MAVLink id of 0 (the flag named).
    #[error("--{0} 0 is the broadcast address; use 1..255")]
    Broadcast(&'static str),
    /// A monitor setting, as the monitor says it.
    #[error("{0}")]
    Monitor(crate::monitor::SettingsError),
    /// A planner setting, named as its flag.
    #[error("{}", .0.as_flags())]
    Planner(crate::traj::PlanError),
}

/// The plan to fly.
#[derive(Clone, Debug)]
pub enum PlanSource {
    /// Plan after connecting, with the flight's planner settings.
    Compute,
    /// A plan made before (from `handover plan --out`).
    Given(Box<Plan>),
}

/// What cut a wait short.
#[derive(Clone, Debug, PartialEq)]
pub enum Interrupt {
    /// Ctrl-C.
    Cancelled,
    /// No heartbeat for the link timeout.
    LinkLost,
    /// The link closed.
    Closed(Closure),
    /// The vehicle reported something impossible (described): a non-finite or absurd
    /// estimate, a reboot.
    Fault(String),
}

/// How the link closed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum Closure {
    /// The other end closed it (TCP, a serial device that went away).
    #[error("the link was closed by the other end")]
    ByPeer,
    /// The task that owns the connection ended.
    #[error("the link task ended")]
    TaskEnded,
}

/// Why a step of the flight failed.
#[derive(Debug, thiserror::Error)]
pub enum FlightError {
    /// A command was refused.
    #[error("{what} was refused ({result:?}){}", reasons_text(.reasons))]
    Refused {
        /// The command.
        what: String,
        /// The autopilot's answer.
        result: crate::autopilot::telemetry::Refusal,
        /// Its reasons (status texts, PX4 events).
        reasons: Vec<String>,
    },
    /// A command was never answered.
    #[error("{what} was not answered after {attempts} tries")]
    NoAck {
        /// The command.
        what: String,
        /// Tries.
        attempts: u32,
    },
    /// The autopilot said its take-off was done with the vehicle below a safe height.
    #[error("{by}, but the vehicle is only {} where it took off, below the {floor:.2} m it must reach before the companion flies it; check the take-off altitude the autopilot accepts (PX4: its altitude acceptance, MIS_TAKEOFF_ALT) and its height estimate", above_or_below(*.height))]
    TakeoffLow {
        /// What said the take-off was done.
        by: String,
        /// The height gained, m.
        height: f64,
        /// The least safe height, m.
        floor: f64,
    },
    /// A wait ran out.
    #[error("timed out after {seconds:.1} s waiting for {what}")]
    Timeout {
        /// What was awaited.
        what: String,
        /// For how long, autopilot seconds.
        seconds: f64,
    },
    /// Interrupted.
    #[error("{}", match .0 { Interrupt::Cancelled => "interrupted (Ctrl-C)".to_string(), Interrupt::LinkLost => "the link was lost".to_string(), Interrupt::Closed(e) => e.to_string(), Interrupt::Fault(e) => format!("the vehicle reported {e}") })]
    Interrupted(Interrupt),
}

/// A height against a reference: "0.40 m above" or "0.30 m below".
fn above_or_below(h: f64) -> String {
    if h >= 0.0 {
        format!("{h:.2} m above")
    } else {
        format!("{:.2} m below", -h)
    }
}

fn reasons_text(r: &[String]) -> String {
    if r.is_empty() {
        " with no reason given".into()
    } else {
        format!(": {}", r.join("; "))
    }
}
