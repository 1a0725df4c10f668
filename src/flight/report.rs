//! The flight summary: outcome, each task's time, the flown trajectory's exact `rho`,
//! tracking error, setpoint jitter; its last line is `rho = VALUE`.

use super::SafeAction;
use crate::autopilot::timesync::RoundTrips;
use crate::flightlog::records::{OutcomeMsg, Telemetry};
use crate::mission::Mission;
use crate::monitor::flown::FlownPrefix;
use crate::monitor::FlownScore;
use std::fmt;

/// How the flight went.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// The plan was flown to its end.
    Completed,
    /// The flight ended early, for this reason.
    Aborted(String),
    /// The companion refused to fly (nothing was commanded), for this reason.
    Refused(String),
    /// The plan does not satisfy the mission, so the companion did not fly it.
    Unsatisfiable(String),
}

impl Outcome {
    /// The outcome in words, `completed`, `aborted` or `did not fly`, and its reason: as the
    /// summary's `outcome:` line and the log's `/outcome` both say it.
    pub fn parts(&self) -> (&'static str, Option<String>) {
        match self {
            Outcome::Completed => ("completed", None),
            Outcome::Aborted(why) => ("aborted", Some(why.clone())),
            Outcome::Refused(why) => ("did not fly", Some(why.clone())),
            Outcome::Unsatisfiable(why) => (
                "did not fly",
                Some(format!("the plan does not satisfy the mission: {why}")),
            ),
        }
    }
}

/// Whether the vehicle was left safe.
#[derive(Clone, Debug, PartialEq)]
pub enum Safety {
    /// Never armed by us: nothing to make safe.
    Untouched,
    /// The autopilot confirmed the safe state, described.
    Confirmed(String),
    /// The safe state was not confirmed, described.
    NotConfirmed(String),
}

pub use crate::flightlog::Jitter;

/// Everything the summary says.
#[derive(Clone, Debug)]
pub struct FlightReport {
    /// The mission.
    pub mission: Mission,
    /// The connection.
    pub connection: String,
    /// The autopilot, e.g. "PX4 1.16.0 (system 1)".
    pub autopilot: Option<String>,
    /// The anchoring used.
    pub anchor: Option<String>,
    /// How it went.
    pub outcome: Outcome,
    /// How it ended for the vehicle.
    pub safety: Safety,
    /// The planned `rho`.
    pub plan_rho: Option<f64>,
    /// The flown trajectory and its score (padded to the horizon by holding the last
    /// position; the `--trace` CSV and the exit code use it).
    pub flown: Option<FlownScore>,
    /// When the flight stopped before the horizon, what the flown part alone says: the
    /// summary shows this instead of the padded score.
    pub partial: Option<FlownPrefix>,
    /// Tracking error against the plan: RMS and max, m.
    pub tracking: Option<(f64, f64)>,
    /// Setpoint timing.
    pub jitter: Option<Jitter>,
    /// Seconds of setpoints before each entry into OFFBOARD (PX4).
    pub prestreamed: Vec<f64>,
    /// How far the local estimate moved on the ground between placing the mission and
    /// arming.
    pub ground_drift: Option<GroundDrift>,
    /// How the take-off went.
    pub takeoff: Option<Takeoff>,
    /// Replans, each with its reason and what came of it.
    pub replans: Vec<String>,
    /// How many replans came to each verdict, e.g. "2 taken, 1 kept".
    pub replan_tally: String,
    /// Trigger to new setpoints on the wire, per replan taken, ms.
    pub replan_latency_ms: Vec<f64>,
    /// Triggers seen while replanning was off.
    pub triggers: Vec<String>,
    /// The live monitor at the end: the robust satisfaction interval, and the lowest
    /// predicted `rho` of the flight.
    pub monitor: Option<(f64, f64, f64)>,
    /// The largest setpoint speed and acceleration while a replan joined, m/s and m/s².
    pub join_max: Option<(f64, f64)>,
    /// The link's round trips (MAVLink TIMESYNC), once the companion asked.
    pub round_trips: Option<RoundTrips>,
    /// Events in order.
    pub events: Vec<String>,
    /// A panic in the flight's own code, caught by the supervisor (exit 4 whatever the
    /// vehicle's state).
    pub panic: Option<String>,
    /// What the link dropped during the flight.
    pub link: LinkCounts,
}

/// What the autopilot's local position estimate did while the vehicle stood on the ground:
/// where it had the vehicle against home when the mission was placed (the anchor), and how
/// far it moved from then to arming. The vehicle did not move: both are the estimate settling
/// or wandering (PX4 SIH's local `z` moves 0.5 m "up" in the seconds after start-up, and comes
/// back in the air). The mission frame stays where it was placed, on the vehicle's estimate
/// then; an estimate that settles back in the air lifts the whole mission by as much.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GroundDrift {
    /// The vehicle's height above home in the local estimate when the mission was placed, m
    /// (`None`: no home, or home more than 1 m away across: a vehicle carried since).
    pub above_home: Option<f64>,
    /// The estimate's move from placing the mission to arming, local NED, m.
    pub moved: crate::coord::Ned,
    /// Over how long, autopilot seconds.
    pub seconds: f64,
}

impl GroundDrift {
    /// The length of the move, m.
    pub fn norm(&self) -> f64 {
        self.moved.to_enu().norm()
    }

    /// The largest height the frame may be off by, m: above home, then the move on.
    pub fn worst(&self) -> f64 {
        (self.above_home.unwrap_or(0.0) - self.moved.down)
            .abs()
            .max(self.norm())
    }
}

impl fmt::Display for GroundDrift {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let up = -self.moved.down;
        write!(f, "ground drift: ")?;
        if let Some(h) = self.above_home {
            write!(
                f,
                "the local estimate had the vehicle {:.2} m {} home when the mission was placed; ",
                h.abs(),
                if h >= 0.0 { "above" } else { "below" }
            )?;
        }
        write!(
            f,
            "it moved {:.2} m ({:.2} m {}) in {:.1} s on the ground between placing the mission and arming; the mission frame stays where it was placed",
            self.norm(),
            up.abs(),
            if up >= 0.0 { "up" } else { "down" },
            self.seconds
        )
    }
}

/// How the take-off ended: the climb from the take-off command until the autopilot's word
/// (or the climb in the local frame) said it was done.
#[derive(Clone, Debug, PartialEq)]
pub struct Takeoff {
    /// Autopilot seconds from the take-off command to done.
    pub seconds: f64,
    /// The height gained, local frame, m.
    pub height: f64,
    /// What was asked, m.
    pub climb: f64,
    /// What said it was done.
    pub by: String,
    /// Left for the transit to the start to close, m (positive: below the start).
    pub short: f64,
}

impl fmt::Display for Takeoff {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "take-off: {:.2} m of {:.2} m in {:.1} s ({}); {:.2} m to the start's height left to the transit",
            self.height, self.climb, self.seconds, self.by, self.short
        )
    }
}

/// What the link dropped: frames that could not be decoded or read, and messages it could not
/// send (each failure was also warned of as it happened, the first and every hundredth).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LinkCounts {
    /// Frames received that could not be decoded (bad CRC, unknown message, bad signature)
    /// or reads that failed.
    pub rejected: u64,
    /// Messages that could not be sent.
    pub sends_failed: u64,
}

impl fmt::Display for LinkCounts {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "link: {} frame(s) rejected, {} send(s) failed",
            self.rejected, self.sends_failed
        )
    }
}

impl FlightReport {
    /// The report of a flight of `m` over `connection` that flew nothing, refused for `why`
    /// (what a flight's report is until it goes further).
    pub fn refused(mission: Mission, connection: String, why: &str) -> Self {
        FlightReport {
            mission,
            connection,
            autopilot: None,
            anchor: None,
            outcome: Outcome::Refused(why.to_string()),
            safety: Safety::Untouched,
            plan_rho: None,
            flown: None,
            partial: None,
            tracking: None,
            jitter: None,
            prestreamed: Vec::new(),
            ground_drift: None,
            takeoff: None,
            replans: Vec::new(),
            replan_tally: String::new(),
            replan_latency_ms: Vec::new(),
            triggers: Vec::new(),
            monitor: None,
            join_max: None,
            round_trips: None,
            events: Vec::new(),
            panic: None,
            link: LinkCounts::default(),
        }
    }

    /// Whether the flown trajectory satisfies the mission.
    pub fn satisfied(&self) -> bool {
        self.flown.as_ref().is_some_and(|f| f.score.rho > 0.0)
    }

    /// The flown `rho` (NaN when nothing was flown).
    pub fn rho(&self) -> f64 {
        self.flown.as_ref().map_or(f64::NAN, |f| f.score.rho)
    }

    /// How the flight ended, as the log records it, with the vehicle's `last` state and the
    /// safe `action` commanded first at the end.
    pub fn outcome_msg(&self, last: Option<Telemetry>, action: Option<SafeAction>) -> OutcomeMsg {
        let (outcome, reason) = self.outcome.parts();
        let (safety, vehicle) = match &self.safety {
            Safety::Untouched => ("untouched", "not armed by the companion".to_string()),
            Safety::Confirmed(s) => ("confirmed", s.clone()),
            Safety::NotConfirmed(s) => ("not confirmed", s.clone()),
        };
        OutcomeMsg {
            outcome: outcome.into(),
            reason,
            safety: safety.into(),
            vehicle,
            panic: self.panic.clone(),
            action: action.map(|a| a.to_string()),
            last,
        }
    }
}

impl fmt::Display for FlightReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let m = &self.mission;
        writeln!(
            f,
            "flight: mission \"{}\" on {} via {}",
            m.name,
            self.autopilot.as_deref().unwrap_or("no autopilot"),
            self.connection
        )?;
        if let Some(a) = &self.anchor {
            writeln!(f, "frame: {a}")?;
        }
        match self.outcome.parts() {
            (kind, Some(why)) => writeln!(f, "outcome: {kind}: {why}")?,
            (kind, None) => writeln!(f, "outcome: {kind}")?,
        }
        match &self.safety {
            Safety::Untouched => writeln!(f, "vehicle: not armed by the companion")?,
            Safety::Confirmed(s) => writeln!(f, "vehicle: {s}")?,
            Safety::NotConfirmed(s) => writeln!(f, "vehicle: SAFE STATE NOT CONFIRMED: {s}")?,
        }
        if let (Some(p), Some(fl)) = (&self.partial, &self.flown) {
            writeln!(
                f,
                "telemetry covers mission time 0–{:.2} s of {:.2} s: scored as far as it goes",
                fl.covered, m.timing.horizon
            )?;
            for l in p.lines(m) {
                // The last line, the interval, ends the summary.
                if l.starts_with("rho in ") {
                    continue;
                }
                writeln!(f, "{l}")?;
            }
        } else if let Some(fl) = &self.flown {
            writeln!(f, "tasks (from telemetry, mission time):")?;
            for l in fl.task_lines(m) {
                writeln!(f, "{l}")?;
            }
            writeln!(
                f,
                "safety robustness {:+.3} at {:.2} s; flown energy E = {:.2}",
                fl.score.safety,
                fl.score.safety_at as f64 * m.timing.sample_time,
                fl.energy
            )?;
            if fl.covered + m.timing.sample_time < m.timing.horizon {
                writeln!(
                    f,
                    "telemetry covers mission time 0..{:.2} s of {:.2} s; the rest holds the last position",
                    fl.covered, m.timing.horizon
                )?;
            }
        }
        if let Some((rms, max)) = self.tracking {
            writeln!(f, "tracking error: rms {rms:.3} m, max {max:.3} m")?;
        }
        if let Some(j) = &self.jitter {
            writeln!(f, "{j}")?;
        }
        if let Some(d) = &self.ground_drift {
            writeln!(f, "{d}")?;
        }
        if let Some(t) = &self.takeoff {
            writeln!(f, "{t}")?;
        }
        for p in &self.prestreamed {
            writeln!(f, "offboard/guided entered after {p:.2} s of setpoints")?;
        }
        if let Some((lo, hi, min)) = self.monitor {
            writeln!(
                f,
                "monitor: robust satisfaction interval [{lo:.3}, {hi:.3}]; lowest predicted rho {min:.3}"
            )?;
        }
        for t in &self.triggers {
            writeln!(f, "trigger (replanning off): {t}")?;
        }
        if self.replans.is_empty() {
            writeln!(f, "replans: none")?;
        } else {
            writeln!(f, "replans: {}", self.replan_tally)?;
        }
        for r in &self.replans {
            writeln!(f, "replan: {r}")?;
        }
        if let Some((v, a)) = self.join_max {
            let m = &self.mission.vehicle;
            writeln!(
                f,
                "replan joins: setpoint speed up to {v:.2} m/s, acceleration up to {a:.2} m/s² on any axis (the plans' limits {:.2} m/s, {:.2} m/s²; a join adds at most as much again)",
                m.max_velocity[0], m.max_acceleration[0]
            )?;
        }
        if self.link != LinkCounts::default() {
            writeln!(f, "{}", self.link)?;
        }
        if let Some(l) = &self.round_trips {
            writeln!(f, "{l}")?;
        }
        if let Some(p) = &self.panic {
            writeln!(f, "internal error (a bug in the companion, caught): {p}")?;
        }
        if let Some(r) = self.plan_rho {
            writeln!(f, "planned rho = {r:.4}")?;
        }
        match &self.partial {
            Some(p) => {
                let last = p.lines(&self.mission).pop().unwrap_or_default();
                write!(f, "{last}")
            }
            None => match &self.flown {
                Some(fl) => write!(f, "{}", fl.score.rho_line(4)),
                None => write!(f, "rho = {:.4}", self.rho()),
            },
        }
    }
}
