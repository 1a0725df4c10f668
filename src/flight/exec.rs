//! The flight sequence (see the module docs for the picture).

use super::anchor::{check_start, Anchor};
use super::clock::seconds;
use super::clock::Clock;
use super::console::Console;
use super::replan::ReplanRecord;
use super::report::{FlightReport, Jitter, Outcome, Safety};
use super::session::{altitude, link_task, Inbound, Progress, Session};
use super::state::{mode_name, Event};
use super::stream::{self, Reference, StreamConfig, StreamStats};
use super::supervise::{CatchPanic, InjectPanic, PanicPoint};
use super::track::{Line, Track};
use super::{FlightError, FlySettings, Interrupt, PlanSource};
use crate::autopilot::{self, Autopilot, SafeAction, Step};
use crate::coord::yaw_ned_to_enu;
use crate::coord::Enu;
use crate::flightlog::records::FlownSample;
use crate::flightlog::Record;
use crate::link::dialect as d;
use crate::link::{Connection, Message, Mode};
use crate::mission::{Mission, Update};
use crate::monitor::{Flown, Live, Trigger};
use crate::traj::{self, Plan, ReplanFrom};
use std::collections::BTreeMap;
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{mpsc, watch};

/// The longest a healthy vehicle takes from an accepted takeoff to 0.1 m up, autopilot
/// seconds: ArduCopter's spool-up takes 2.8–3.4 s (4.7 SITL), PX4 SIH none; 15 s is past
/// anything healthy, and a stall (no climb for 5 s once it started) ends the wait sooner.
const TAKEOFF_BOUND: f64 = 15.0;

/// No 5 cm of climb for this long, autopilot seconds, is a stalled climb (both stacks climb
/// at 0.5–1 m/s once airborne).
const CLIMB_STALL: f64 = 5.0;

/// The planner of replans in flight (`traj::replan`; tests put in one that fails).
pub(crate) type Replanner =
    fn(&Mission, &ReplanFrom, Option<&Plan>, &traj::TrajSettings) -> Result<Plan, traj::PlanError>;

/// Flies mission `m` with the plan from `source`, until it ends or `cancel` turns true, and
/// reports how it went. Never returns before the vehicle is in a safe state or the companion
/// has done all it can (the report says which).
pub async fn fly(
    m: &Mission,
    source: PlanSource,
    s: FlySettings,
    cancel: watch::Receiver<bool>,
) -> FlightReport {
    fly_with(m, source, s, cancel, traj::replan).await
}

/// [`fly`] with a given replanner.
pub(crate) async fn fly_with(
    m: &Mission,
    source: PlanSource,
    s: FlySettings,
    cancel: watch::Receiver<bool>,
    replanner: Replanner,
) -> FlightReport {
    let mut console = Console::new(s.quiet, s.log.clone());
    let mut report = FlightReport {
        mission: m.clone(),
        connection: s.connect.to_string(),
        autopilot: None,
        anchor: None,
        outcome: Outcome::Refused(String::new()),
        safety: Safety::Untouched,
        plan_rho: None,
        flown: None,
        partial: None,
        tracking: None,
        jitter: None,
        prestreamed: Vec::new(),
        replans: Vec::new(),
        replan_latency_ms: Vec::new(),
        triggers: Vec::new(),
        monitor: None,
        join_max: None,
        events: Vec::new(),
        panic: None,
    };
    if let Err(e) = s.validate() {
        report.outcome = Outcome::Refused(e);
        return report;
    }
    // One bound for the connection (a `tcpin` accept, a `tcpout` connect) and the first
    // heartbeat: the heartbeat timeout, and Ctrl-C.
    let deadline = tokio::time::Instant::now() + seconds(s.heartbeat_timeout);
    let mut cancel_rx = cancel.clone();
    console.event(&format!(
        "waiting for {} on {} ({} s)",
        match s.connect {
            crate::link::Address::TcpIn(_) => "a client, then its heartbeat",
            _ => "a heartbeat",
        },
        s.connect,
        s.heartbeat_timeout
    ));
    let opened = tokio::select! {
        c = Connection::open(&s.connect, s.system_id, s.component_id, s.signing_key) => {
            c.map_err(|e| e.to_string())
        }
        _ = tokio::time::sleep_until(deadline) => Err(format!(
            "nothing connected on {} within {} s",
            s.connect, s.heartbeat_timeout
        )),
        _ = cancelled(&mut cancel_rx) => Err(format!(
            "interrupted (Ctrl-C) while waiting for a connection on {}",
            s.connect
        )),
    };
    let conn = match opened {
        Ok(c) => c,
        Err(e) => {
            report.outcome = Outcome::Refused(e);
            return report;
        }
    };
    let (out_tx, out_rx) = mpsc::channel(512);
    let (in_tx, mut in_rx) = mpsc::channel(4096);
    let link = tokio::spawn(link_task(conn, out_rx, in_tx, s.log.clone()));
    match detect(&mut in_rx, &mut cancel_rx, &s, deadline).await {
        Err(e) => {
            report.outcome = Outcome::Refused(e);
        }
        Ok((ap, system)) => {
            report.autopilot = Some(format!("{} (system {system})", ap.name()));
            console.event(&format!(
                "connected to {} (system {system}) on {}",
                ap.name(),
                s.connect
            ));
            let clock = Arc::new(Mutex::new(Clock::default()));
            let sess = Session::new(ap, system, clock, s, console, out_tx, in_rx, cancel);
            let mut f = Flight::new(m.clone(), sess, replanner);
            if let Some(port) = f.sess.s.updates_port {
                match tokio::net::UdpSocket::bind(("127.0.0.1", port)).await {
                    Ok(sock) => {
                        let (tx, rx) = mpsc::channel(64);
                        tokio::spawn(updates_task(sock, tx));
                        f.updates_rx = Some(rx);
                        f.sess
                            .console
                            .event(&format!("site updates: JSON lines on udp 127.0.0.1:{port}"));
                    }
                    Err(e) => {
                        report.outcome = Outcome::Refused(format!(
                            "cannot listen for site updates on udp 127.0.0.1:{port}: {e}"
                        ));
                        drop(f);
                        let _ = tokio::time::timeout(Duration::from_secs(2), link).await;
                        return report;
                    }
                }
            }
            // The supervisor: a panic in the flight's own code ends in the safe state, sent
            // through the link, whose task outlives it.
            let ran = CatchPanic::new(f.run(source, &mut report)).await;
            if let Err(msg) = ran {
                f.after_panic(&msg, &mut report).await;
            }
            if let Err(msg) = CatchPanic::new(f.finish(&mut report)).await {
                report.panic.get_or_insert(msg);
            }
            report.events = std::mem::take(&mut f.sess.console.events);
        }
    }
    // The link task ends once every sender is gone, after sending what was queued.
    let _ = tokio::time::timeout(Duration::from_secs(2), link).await;
    report
}

/// Site updates from a UDP port: each datagram holds one or more JSON lines. Ends when the
/// flight stops listening. A full queue drops the line (the flight is busy; a later update
/// supersedes it).
async fn updates_task(sock: tokio::net::UdpSocket, tx: mpsc::Sender<String>) {
    let mut buf = vec![0u8; 65_536];
    loop {
        let Ok(n) = sock.recv(&mut buf).await else {
            continue;
        };
        for line in String::from_utf8_lossy(&buf[..n]).lines() {
            if line.trim().is_empty() {
                continue;
            }
            match tx.try_send(line.to_string()) {
                Ok(()) => {}
                Err(mpsc::error::TrySendError::Full(_)) => {}
                Err(mpsc::error::TrySendError::Closed(_)) => return,
            }
        }
        if tx.is_closed() {
            return;
        }
    }
}

/// Completes when `cancel` turns true (never, once its sender is gone).
async fn cancelled(cancel: &mut watch::Receiver<bool>) {
    loop {
        if *cancel.borrow_and_update() {
            return;
        }
        if cancel.changed().await.is_err() {
            std::future::pending::<()>().await;
        }
    }
}

/// Waits for the heartbeat of an autopilot; otherwise says what was heard.
async fn detect(
    inbox: &mut mpsc::Receiver<Inbound>,
    cancel: &mut watch::Receiver<bool>,
    s: &FlySettings,
    deadline: tokio::time::Instant,
) -> Result<(Box<dyn Autopilot>, u8), String> {
    let mut heard: BTreeMap<(u8, u8), String> = BTreeMap::new();
    let (mut frames, mut rejected, mut last_error) = (0u64, 0u64, None);
    loop {
        tokio::select! {
            _ = tokio::time::sleep_until(deadline) => break,
            c = cancel.changed() => {
                if c.is_ok() && *cancel.borrow() {
                    return Err("interrupted (Ctrl-C) while waiting for the autopilot".into());
                }
            }
            got = inbox.recv() => match got {
                None => return Err(format!("the link on {} closed", s.connect)),
                Some(Err(e)) => {
                    rejected += 1;
                    last_error = Some(e.to_string());
                }
                Some(Ok((h, Message::HEARTBEAT(hb)))) => {
                    if let Some(ap) = autopilot::detect(&hb) {
                        return Ok((ap, u8::try_from(h.system_id).unwrap_or(0)));
                    }
                    heard.insert((u8::try_from(h.system_id).unwrap_or(0), h.component_id), autopilot::describe(&hb));
                }
                Some(Ok(_)) => frames += 1,
            }
        }
    }
    let mut what = Vec::new();
    for ((sys, comp), d) in &heard {
        what.push(format!("a heartbeat from {sys}/{comp} ({d})"));
    }
    if frames > 0 {
        what.push(format!("{frames} other frames"));
    }
    if rejected > 0 {
        what.push(format!(
            "{rejected} rejected frames (last: {})",
            last_error.unwrap_or_default()
        ));
    }
    Err(format!(
        "no autopilot heartbeat on {} within {} s; heard {}",
        s.connect,
        s.heartbeat_timeout,
        if what.is_empty() {
            "nothing (is the autopilot sending to this address? PX4 SITL sends to UDP 14540, ArduPilot SITL serves TCP 5760)".to_string()
        } else {
            what.join(", ")
        }
    ))
}

/// Why the mission loop stopped.
pub(super) enum Stop {
    /// The plan was flown to its end.
    Done,
    /// The flight must end with this action, for this reason.
    Abort(SafeAction, String),
    /// The mission can no longer be satisfied, for this reason: hold, then `--on-abort`.
    Unsatisfiable(String),
    /// Someone else took the vehicle (pilot or failsafe): the companion stands back.
    Taken(String),
    /// The vehicle's state is final (link never came back, or already made safe).
    Final(Safety, String),
    /// A part of the flight panicked (its message): the supervisor makes the vehicle safe.
    Panicked(String),
}

/// One flight.
pub(super) struct Flight {
    pub(super) m: Mission,
    pub(super) sess: Session,
    pub(super) reference: watch::Sender<Reference>,
    pub(super) stats: Arc<Mutex<StreamStats>>,
    stream_stop: watch::Sender<bool>,
    stream: Option<tokio::task::JoinHandle<()>>,
    pub(super) anchor: Option<Anchor>,
    pub(super) track: Option<Track>,
    pub(super) plan: Option<Plan>,
    flown: Flown,
    /// Tracking error: sum of squares, count, max.
    tracking: (f64, usize, f64),
    /// Autopilot time of mission time 0.
    pub(super) t0: f64,
    pub(super) replanner: Replanner,
    /// The live monitor (from mission time 0).
    pub(super) live: Option<Live>,
    /// The latest prediction of `rho`.
    pub(super) predicted: Option<f64>,
    /// The replan in progress.
    pub(super) pending: Option<Pending>,
    /// A trigger that came while a replan ran.
    pub(super) retrigger: Option<Trigger>,
    /// Mission time of the last replan's trigger.
    pub(super) last_replan: f64,
    /// The plan version being flown.
    pub(super) version: u64,
    /// Replans so far.
    pub(super) replans: Vec<ReplanRecord>,
    /// Triggers seen with replanning off.
    pub(super) triggers: Vec<String>,
    /// Timed site updates not yet applied.
    pub(super) updates: VecDeque<(f64, Update)>,
    /// Site updates from the updates port.
    pub(super) updates_rx: Option<mpsc::Receiver<String>>,
    /// The slowest replan so far (wall time).
    pub(super) replan_wall: Duration,
    /// The prediction a replan could not improve on (no new trigger until it drops).
    pub(super) kept_at: f64,
    /// The first prediction after the current plan took over: what it promised.
    pub(super) promised: Option<f64>,
    /// Whether the flight already said it flies a best effort (the rest cannot be met).
    pub(super) best_effort: bool,
}

/// A replan running in the background.
pub(super) struct Pending {
    pub(super) handle: tokio::task::JoinHandle<Result<Plan, traj::PlanError>>,
    pub(super) trigger: Trigger,
    pub(super) at: Instant,
    pub(super) t: f64,
    pub(super) k0: usize,
    pub(super) served: Vec<bool>,
    pub(super) mission: Mission,
    /// A dwell the replan counts on finishing under the current plan: its box.
    pub(super) continued: Option<crate::mission::Box3>,
}

impl Flight {
    fn new(m: Mission, sess: Session, replanner: Replanner) -> Self {
        let (reference, _) = watch::channel(Reference::Off);
        let (stream_stop, _) = watch::channel(false);
        Flight {
            m,
            sess,
            reference,
            stats: Arc::new(Mutex::new(StreamStats::default())),
            stream_stop,
            stream: None,
            anchor: None,
            track: None,
            plan: None,
            flown: Flown::default(),
            tracking: (0.0, 0, 0.0),
            t0: 0.0,
            replanner,
            live: None,
            predicted: None,
            pending: None,
            retrigger: None,
            last_replan: f64::NEG_INFINITY,
            version: 0,
            replans: Vec::new(),
            triggers: Vec::new(),
            updates: VecDeque::new(),
            updates_rx: None,
            replan_wall: Duration::from_millis(60),
            kept_at: f64::INFINITY,
            promised: None,
            best_effort: false,
        }
    }

    /// The vehicle's position in the mission frame (needs the anchor).
    pub(super) fn here(&self) -> Option<(Enu, Enu)> {
        let a = self.anchor.as_ref()?;
        let p = self.sess.state.position?;
        Some((a.to_mission(p.p), p.v.to_enu()))
    }

    /// The vehicle's heading, ENU yaw.
    pub(super) fn heading(&self) -> f64 {
        self.sess.state.yaw.map_or(0.0, yaw_ned_to_enu)
    }

    /// The heading to hold: the last setpoint's, else the vehicle's own.
    pub(super) fn hold_yaw(&self) -> f64 {
        self.stats
            .lock()
            .ok()
            .and_then(|s| s.last)
            .map_or(self.heading(), |l| l.1)
    }

    async fn run(&mut self, source: PlanSource, report: &mut FlightReport) {
        if let Err(e) = self.prepare(source, report).await {
            report.outcome = e;
            return;
        }
        let stop = match self.take_off(report).await {
            Err(e) => Stop::Abort(self.sess.s.on_abort, format!("taking off: {e}")),
            Ok(()) => self.mission_loop(report).await,
        };
        let (outcome, safety) = match stop {
            Stop::Done => {
                let end = self.sess.s.end;
                (
                    Outcome::Completed,
                    self.make_safe(end, "mission complete").await,
                )
            }
            Stop::Abort(a, why) => {
                self.sess.console.warn(&format!("aborting: {why}"));
                (Outcome::Aborted(why.clone()), self.make_safe(a, &why).await)
            }
            Stop::Unsatisfiable(why) => {
                self.sess.console.warn(&format!("aborting: {why}"));
                // Hold first (where the plan kept the vehicle clear of people), then the
                // abort policy.
                let held = self.make_safe(SafeAction::Hold, &why).await;
                let a = self.sess.s.if_unsatisfiable.unwrap_or(self.sess.s.on_abort);
                let safety = match held {
                    Safety::Confirmed(_) if a != SafeAction::Hold => {
                        self.make_safe(a, "after holding").await
                    }
                    other => other,
                };
                (Outcome::Aborted(why), safety)
            }
            Stop::Taken(why) => {
                self.reference.send_replace(Reference::Off);
                self.sess.console.warn(&why);
                let mode = mode_name(&*self.sess.ap, self.sess.state.mode);
                let s = if self.sess.state.armed {
                    Safety::Confirmed(format!(
                        "in {mode} under the autopilot's or the pilot's control; the companion stopped its setpoints"
                    ))
                } else {
                    Safety::Confirmed("disarmed".into())
                };
                (Outcome::Aborted(why), s)
            }
            Stop::Final(s, why) => (Outcome::Aborted(why), s),
            Stop::Panicked(msg) => {
                self.after_panic(&msg, report).await;
                return;
            }
        };
        report.outcome = outcome;
        report.safety = safety;
    }

    /// After a panic with message `msg`: the vehicle to the `--on-abort` state through the
    /// link, with a stream running (the stream may be what failed). When making it safe
    /// panics too, the safe action is sent without waiting, and the report says so.
    async fn after_panic(&mut self, msg: &str, report: &mut FlightReport) {
        let why = format!("internal error: {msg}");
        self.sess
            .console
            .warn(&format!("{why}; making the vehicle safe"));
        report.panic = Some(msg.to_string());
        report.outcome = Outcome::Aborted(why.clone());
        self.restart_stream_if_dead().await;
        let a = self.sess.s.on_abort;
        report.safety = match CatchPanic::new(self.make_safe(a, &why)).await {
            Ok(s) => s,
            Err(again) => {
                self.reference.send_replace(Reference::Off);
                let mut c = self.sess.ap.safe_action(a);
                c.target_system = self.sess.state.system;
                c.target_component = 1;
                for _ in 0..3 {
                    let _ = self.sess.send(Message::COMMAND_LONG(c.clone())).await;
                }
                Safety::NotConfirmed(format!(
                    "making the vehicle safe failed too ({again}); {a} was sent three times without waiting for it"
                ))
            }
        };
    }

    /// Starts a new setpoint stream when the current one has ended unasked (it panicked).
    async fn restart_stream_if_dead(&mut self) {
        let dead = self.stream.as_ref().is_some_and(|h| h.is_finished());
        if !dead {
            return;
        }
        if let Some(h) = self.stream.take() {
            let _ = h.await;
        }
        if self.stats.is_poisoned() {
            self.stats = Arc::new(Mutex::new(StreamStats::default()));
        }
        self.start_stream();
    }

    /// The panic of a stream that ended unasked, once.
    async fn stream_panic(&mut self) -> Option<String> {
        if !self.stream.as_ref().is_some_and(|h| h.is_finished()) || *self.stream_stop.borrow() {
            return None;
        }
        let h = self.stream.take()?;
        Some(match h.await {
            Err(e) if e.is_panic() => format!(
                "the setpoint stream panicked: {}",
                super::supervise::panic_message(e.into_panic().as_ref())
            ),
            _ => "the setpoint stream stopped".into(),
        })
    }

    /// Everything before arming. `Err` is the outcome (nothing commanded).
    async fn prepare(
        &mut self,
        source: PlanSource,
        report: &mut FlightReport,
    ) -> Result<(), Outcome> {
        let refused = |e: String| Outcome::Refused(e);
        // Telemetry.
        let rates: Vec<(u32, f64)> = self.sess.ap.telemetry().to_vec();
        for (id, hz) in rates {
            let what = format!("a {hz} Hz stream of message {id}");
            match self
                .sess
                .command(autopilot::message_interval(id, hz), &what)
                .await
            {
                Ok(()) => {}
                Err(FlightError::Interrupted(i)) => return Err(refused(interrupted(&i))),
                Err(e) => self
                    .sess
                    .console
                    .warn(&format!("{e}; flying with the autopilot's own rate")),
            }
        }
        // Ready: position, home, estimator, and the autopilot's clock rate measured.
        let deadline = Instant::now() + self.sess.wall(self.sess.s.ready_timeout);
        let mut asked: Option<Instant> = None;
        let mut told: Option<Instant> = None;
        loop {
            let st = &self.sess.state;
            let measured = self
                .sess
                .clock
                .lock()
                .map(|c| c.measured())
                .unwrap_or(false);
            let ready = st.position.is_some() && st.home.is_some() && st.estimator_ok == Some(true);
            if ready && measured {
                break;
            }
            let mut missing = Vec::new();
            if st.position.is_none() {
                missing.push("no LOCAL_POSITION_NED");
            }
            if st.home.is_none() {
                missing.push("no HOME_POSITION");
            }
            match st.estimator_ok {
                None => missing.push("no estimator report"),
                Some(false) => missing.push("the estimator reports no valid position"),
                Some(true) => {}
            }
            if !measured {
                missing.push("the autopilot's clock rate not yet measured");
            }
            // Say what is awaited at once, then every 10 s.
            if told.is_none_or(|t| t.elapsed() > self.sess.wall(10.0)) {
                let first = told.is_none();
                told = Some(Instant::now());
                let text = format!(
                    "{} for the vehicle to be ready ({} s): {}",
                    if first { "waiting" } else { "still waiting" },
                    self.sess.s.ready_timeout,
                    missing.join(", ")
                );
                self.sess.console.event(&text);
            }
            if Instant::now() > deadline {
                return Err(refused(format!(
                    "the vehicle is not ready after {} s: {}",
                    self.sess.s.ready_timeout,
                    missing.join(", ")
                )));
            }
            if asked.is_none_or(|t| t.elapsed() > self.sess.wall(2.0)) {
                asked = Some(Instant::now());
                let ids: Vec<u32> = self.sess.ap.requested_once().to_vec();
                for id in ids {
                    let have = match id {
                        autopilot::ids::HOME_POSITION => self.sess.state.home.is_some(),
                        autopilot::ids::AUTOPILOT_VERSION => self.sess.state.version.is_some(),
                        _ => false,
                    };
                    if !have {
                        let mut c = autopilot::request_message(id);
                        c.target_system = self.sess.state.system;
                        c.target_component = 1;
                        self.sess
                            .send(Message::COMMAND_LONG(c))
                            .await
                            .map_err(|e| refused(e.to_string()))?;
                    }
                }
            }
            if let Err(FlightError::Interrupted(i)) = self.sess.step().await {
                return Err(refused(interrupted(&i)));
            }
        }
        self.sess.s.log.record(Record::Metadata(
            "vehicle".into(),
            [
                ("autopilot", self.sess.ap.name().to_string()),
                ("system", self.sess.state.system.to_string()),
                (
                    "firmware",
                    self.sess
                        .state
                        .version
                        .clone()
                        .unwrap_or_else(|| "unknown".into()),
                ),
            ]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect(),
        ));
        if let Some(v) = &self.sess.state.version {
            report.autopilot = Some(format!(
                "{} {v} (system {})",
                self.sess.ap.name(),
                self.sess.state.system
            ));
        }
        // Preflight.
        let st = &self.sess.state;
        if st.armed {
            return Err(refused("the vehicle is already armed: the companion flies only a vehicle it arms itself; disarm it first".into()));
        }
        if !st.on_ground() {
            return Err(refused(format!(
                "the vehicle is not on the ground (landed state {:?})",
                st.landed
            )));
        }
        match st.battery {
            Some(b) if b < self.sess.s.min_battery => {
                return Err(refused(format!(
                    "the battery is at {b}%, below --min-battery {}%",
                    self.sess.s.min_battery
                )))
            }
            Some(_) => {}
            None => self
                .sess
                .console
                .warn("the autopilot reports no battery level"),
        }
        // Where the mission is.
        let pos = st.position.expect("checked ready");
        let anchor =
            Anchor::new(self.sess.s.placement, &self.m, pos.p, st.home).map_err(refused)?;
        let at = anchor.to_mission(pos.p);
        self.sess.console.event(&format!("frame: {}", anchor.how));
        report.anchor = Some(anchor.how.clone());
        check_start(&self.m, at, self.m.vehicle.start.z).map_err(refused)?;
        if self.m.vehicle.start.z - at.z < 0.3 {
            return Err(refused(format!(
                "the start is {:.2} m above the vehicle; the takeoff needs at least 0.3 m",
                self.m.vehicle.start.z - at.z
            )));
        }
        self.sess.site = Some(anchor.clone());
        self.anchor = Some(anchor);
        // The plan.
        let given = matches!(source, PlanSource::Given(_));
        let plan = match source {
            PlanSource::Given(p) => *p,
            PlanSource::Compute => {
                let (m, ts) = (self.m.clone(), self.sess.s.traj.clone());
                let t = Instant::now();
                match tokio::task::spawn_blocking(move || traj::plan(&m, &ts)).await {
                    Ok(Ok(p)) => {
                        self.sess.console.event(&format!(
                            "planned in {:.0} ms: {}, E = {:.2}",
                            t.elapsed().as_secs_f64() * 1000.0,
                            p.score.rho_line(4),
                            p.energy
                        ));
                        p
                    }
                    Ok(Err(e)) => return Err(refused(format!("planning failed: {e}"))),
                    Err(e) => return Err(refused(format!("planning failed: {e}"))),
                }
            }
        };
        report.plan_rho = Some(plan.score.rho);
        if plan.score.rho <= 0.0 || !plan.violations.is_empty() {
            return Err(Outcome::Unsatisfiable(format!(
                "rho = {:.4}{}",
                plan.score.rho,
                plan.weakest
                    .as_ref()
                    .map(|w| format!(" ({w})"))
                    .unwrap_or_default()
            )));
        }
        self.track = Some(Track::new(&self.m, &plan));
        self.plan = Some(plan);
        self.log_plan(if given {
            "initial (from a plan file)"
        } else {
            "initial"
        });
        if self.sess.s.geofence {
            self.upload_fence()
                .await
                .map_err(|e| refused(format!("geofence: {e}")))?;
        }
        self.start_stream();
        // From here on the companion commands the vehicle: every way out goes through the
        // safe state.
        Ok(())
    }

    fn start_stream(&mut self) {
        let Some(anchor) = self.anchor.clone() else {
            return;
        };
        let c = StreamConfig {
            rate: self.sess.s.rate,
            anchor,
            workspace: self.m.workspace,
            mask: self.sess.ap.full_setpoint_mask(),
            target: (self.sess.state.system, 1),
            log: self.sess.s.log.clone(),
            inject_panic: self
                .sess
                .s
                .inject_panic
                .filter(|i| i.point == PanicPoint::Stream)
                .map(|i| i.at),
        };
        let task = stream::run(
            c,
            self.reference.subscribe(),
            self.sess.clock.clone(),
            self.sess.sender(),
            self.stats.clone(),
            self.stream_stop.subscribe(),
            self.heading(),
        );
        self.stream = Some(tokio::spawn(task));
    }

    /// The adapter's steps from armed on the ground to hovering under our setpoints.
    async fn take_off(&mut self, report: &mut FlightReport) -> Result<(), FlightError> {
        let climb_to = self.m.vehicle.start.z;
        let steps: Vec<Step> = self.sess.ap.takeoff_steps().to_vec();
        for step in steps {
            match step {
                Step::Arm => {
                    // Armed shows in the heartbeat (1 Hz): 5 s rides out four lost in a row.
                    self.sess
                        .command_shown(autopilot::arm(true), "arming", 5.0, |s| s.armed)
                        .await?;
                    self.sess.console.event("armed");
                }
                Step::Mode(mode) => self.switch_mode(mode, report).await?,
                Step::Takeoff => {
                    let (at, _) = self.here().unwrap_or_default();
                    let home = self.sess.state.home.map_or(0.0, |h| h.geo.alt);
                    let climb = climb_to - at.z;
                    self.sess
                        .console
                        .event(&format!("taking off to {climb_to:.2} m"));
                    let c = self.sess.ap.takeoff(climb, home);
                    match self.sess.command(c, "the takeoff").await {
                        // Unanswered but perhaps taken: the climb will tell.
                        Ok(()) | Err(FlightError::NoAck { .. }) => {}
                        Err(e) => return Err(e),
                    }
                    // Shown by the climb: 0.1 m up (or PX4's takeoff mode). ArduCopter
                    // spools its motors up first: its first 5 cm of climb come 2.8–3.4 s
                    // after the takeoff is accepted (4.7 SITL); PX4 SIH climbs at once.
                    let alt = altitude(self.anchor.clone());
                    let up = |s: &super::state::VehicleState| {
                        s.mode == Some(Mode::Takeoff) || alt(s).is_some_and(|z| z > at.z + 0.1)
                    };
                    self.sess
                        .wait_progress(
                            "the vehicle to leave the ground",
                            TAKEOFF_BOUND,
                            Progress {
                                min: 0.02,
                                stall: 5.0,
                                from_start: false,
                                every: 2.0,
                                armed: true,
                            },
                            &alt,
                            up,
                        )
                        .await?;
                }
                Step::Climb => {
                    let alt = altitude(self.anchor.clone());
                    let secs = climb_to / 0.3 + 15.0;
                    self.sess
                        .wait_progress(
                            &format!("the climb to {climb_to:.2} m"),
                            secs,
                            Progress {
                                min: 0.05,
                                stall: CLIMB_STALL,
                                from_start: true,
                                every: 2.0,
                                armed: true,
                            },
                            &alt,
                            |s| alt(s).is_some_and(|z| z >= climb_to - 0.15),
                        )
                        .await?;
                }
                Step::Prestream => self.prestream().await?,
            }
        }
        let live = self.sess.state.armed
            && self.sess.state.mode == Some(Mode::External)
            && self.stats.lock().is_ok_and(|s| s.since.is_some());
        if !live {
            return Err(FlightError::Timeout {
                what: "control: armed, in the companion's mode, and setpoints flowing".into(),
                seconds: 0.0,
            });
        }
        Ok(())
    }

    /// Streams a hold where the vehicle is for the pre-stream time, counted from the later of
    /// the stream's start and this call: after a link loss the autopilot saw none of what was
    /// sent meanwhile, so the pre-stream starts afresh.
    async fn prestream(&mut self) -> Result<(), FlightError> {
        let (p, _) = self.here().unwrap_or_default();
        self.reference.send_replace(Reference::Hold {
            p,
            yaw: self.heading(),
        });
        let need = self.sess.s.prestream;
        let started = self.sess.now();
        loop {
            self.sess.step().await?;
            let now = self.sess.now();
            let since = self.stats.lock().ok().and_then(|s| s.since);
            if since.is_some_and(|t| now - t.max(started) >= need) {
                return Ok(());
            }
            if now - started > need + 5.0 {
                return Err(FlightError::Timeout {
                    what: "the setpoint stream to start".into(),
                    seconds: need + 5.0,
                });
            }
        }
    }

    /// Switches mode and waits until the heartbeat shows it (never trusting the ACK alone).
    async fn switch_mode(
        &mut self,
        mode: Mode,
        report: &mut FlightReport,
    ) -> Result<(), FlightError> {
        let name = mode_name(&*self.sess.ap, Some(mode));
        let streamed = {
            let now = self.sess.now();
            self.stats
                .lock()
                .ok()
                .and_then(|s| s.since)
                .map(|t| now - t)
        };
        let c = self.sess.ap.set_mode(mode);
        self.sess
            .command_shown(c, &format!("the switch to {name}"), 3.0, move |s| {
                s.mode == Some(mode)
            })
            .await?;
        if mode == Mode::External {
            if let Some(t) = streamed {
                report.prestreamed.push(t);
                self.sess
                    .console
                    .event(&format!("{name} after {t:.2} s of setpoints"));
            } else {
                self.sess
                    .console
                    .event(&format!("{name} (setpoints follow once airborne)"));
            }
        }
        Ok(())
    }

    /// From the takeoff point to the start, then mission time 0.
    async fn fly_to_start(&mut self) -> Result<(), FlightError> {
        let start = self.m.vehicle.start;
        let (here, _) = self.here().unwrap_or((start, Enu::default()));
        let v = &self.m.vehicle;
        if (here - start).norm() > 0.05 {
            let line = Line {
                from: here,
                to: start,
                vmax: self
                    .sess
                    .s
                    .transit_speed
                    .min(v.max_velocity[0])
                    .min(v.max_velocity[1]),
                amax: 0.5f64.min(v.max_acceleration[0]).min(v.max_acceleration[1]),
            };
            self.sess.console.event(&format!(
                "to the start: {:.2} m in {:.1} s",
                (here - start).norm(),
                line.duration()
            ));
            let t = self.sess.now();
            self.reference
                .send_replace(Reference::Transit { line, start: t });
            self.sess.pass(line.duration()).await?;
        }
        let yaw = self.hold_yaw();
        self.reference
            .send_replace(Reference::Hold { p: start, yaw });
        let a = self.anchor.clone().expect("anchored");
        let settled = self
            .sess
            .wait("the vehicle to settle at the start", 10.0, move |s| {
                s.position.is_some_and(|p| {
                    (a.to_mission(p.p) - start).norm() < 0.15 && p.v.to_enu().norm() < 0.15
                })
            })
            .await;
        match settled {
            Ok(()) => Ok(()),
            Err(FlightError::Timeout { .. }) => {
                self.sess
                    .console
                    .warn("the vehicle did not settle within 0.15 m of the start; starting anyway");
                Ok(())
            }
            Err(e) => Err(e),
        }
    }

    /// Flies the plan from mission time 0 to its end.
    async fn mission_loop(&mut self, report: &mut FlightReport) -> Stop {
        if let Err(e) = self.fly_to_start().await {
            return self.interrupted_stop(e, report).await;
        }
        let Some(track) = self.track.clone() else {
            return Stop::Abort(self.sess.s.on_abort, "no plan".into());
        };
        self.t0 = self.sess.now();
        if let Some(cell) = &self.sess.s.mission_start {
            let _ = cell.set(self.t0);
        }
        let order = crate::spec::handover_order(track.schedule.iter().map(|s| s.task));
        self.live = Live::new(&self.m, order).ok();
        let mut updates = self.sess.s.updates.clone();
        updates.sort_by(|a, b| a.0.total_cmp(&b.0));
        self.updates = updates.into();
        self.reference.send_replace(Reference::Plan {
            track: Arc::new(track),
            t0: self.t0,
            join: None,
            version: self.version,
        });
        self.sess.console.event(&format!(
            "mission time 0 (autopilot time {:.2} s): flying the plan",
            self.t0
        ));
        let horizon = self.m.timing.horizon;
        let ext = mode_name(&*self.sess.ap, Some(Mode::External));
        loop {
            let got = match self.pending.take() {
                Some(mut p) => tokio::select! {
                    r = self.sess.step() => {
                        self.pending = Some(p);
                        r
                    }
                    done = &mut p.handle => {
                        if let Some(stop) = self.replan_done(p, done) {
                            return stop;
                        }
                        if let Some(tr) = self.retrigger.take() {
                            let now = self.sess.now() - self.t0;
                            self.start_replan(tr, now);
                        }
                        Ok(None)
                    }
                },
                None => self.sess.step().await,
            };
            match got {
                Ok(Some(Event::Position(p))) => {
                    let t = p.boot - self.t0;
                    let inject = self.sess.s.inject_panic;
                    InjectPanic::fire(inject.as_ref(), PanicPoint::Executor, t);
                    let error = self.record(t);
                    InjectPanic::fire(inject.as_ref(), PanicPoint::Monitor, t);
                    self.watch(t, error);
                    self.poll_updates(t);
                    if t >= horizon {
                        return Stop::Done;
                    }
                }
                Ok(_) => {}
                Err(e) => {
                    let stop = self.interrupted_stop(e, report).await;
                    match stop {
                        // Resumed after a link loss: fly on.
                        Stop::Done => continue,
                        other => return other,
                    }
                }
            }
            let st = &self.sess.state;
            if !st.armed {
                return Stop::Taken("the vehicle disarmed in flight".into());
            }
            if st.mode != Some(Mode::External) {
                let now = mode_name(&*self.sess.ap, st.mode);
                return Stop::Taken(format!(
                    "the vehicle left {ext} for {now} (a pilot, or the autopilot's own failsafe); the companion stands back"
                ));
            }
            if let Some(v) = self.stats.lock().ok().and_then(|s| s.violation.clone()) {
                return Stop::Abort(self.sess.s.on_abort, v);
            }
            if let Some(msg) = self.stream_panic().await {
                return Stop::Panicked(msg);
            }
            self.status();
        }
    }

    /// A position sample at mission time `t`: into the flown trace, against the plan.
    /// Returns the tracking error, when the sample is within the mission.
    fn record(&mut self, t: f64) -> Option<f64> {
        let (Some((p, v)), Some(track)) = (self.here(), self.track.as_ref()) else {
            return None;
        };
        if t < -self.m.timing.sample_time || t > self.m.timing.horizon + self.m.timing.sample_time {
            return None;
        }
        self.flown.push(t, p, v);
        let e = (track.sample(t).p - p).norm();
        self.sess.s.log.record(Record::Flown(FlownSample {
            t,
            p: p.to_array(),
            v: v.to_array(),
            error: e,
        }));
        self.tracking.0 += e * e;
        self.tracking.1 += 1;
        self.tracking.2 = self.tracking.2.max(e);
        Some(e)
    }

    /// Records the plan being flown, version `self.version` (1-based in the log).
    pub(super) fn log_plan(&self, reason: &str) {
        let (Some(plan), Some(track)) = (&self.plan, &self.track) else {
            return;
        };
        if !self.sess.s.log.is_on() {
            return;
        }
        self.sess.s.log.record(Record::Plan {
            version: self.version + 1,
            reason: reason.to_string(),
            plan: Box::new(plan.clone()),
            settings: traj::SettingsRecord::of(&self.sess.s.traj),
            mission: Box::new(self.m.clone()),
            path: track.trajectory.p.iter().map(|p| p.to_array()).collect(),
        });
    }

    /// What is done by sample `k`: operators served and tools on board, as the live monitor
    /// saw them (the plan's schedule says it before the monitor starts).
    pub(super) fn progress(&self, k: usize) -> (Vec<bool>, usize) {
        match (self.live.as_ref(), self.track.as_ref()) {
            (Some(l), _) => {
                let st = l.status();
                let served = st
                    .operators
                    .iter()
                    .map(|o| *o == crate::monitor::TaskState::Served)
                    .collect();
                (served, st.tools_left)
            }
            (None, Some(track)) => track.progress(&self.m, k),
            (None, None) => (
                vec![false; self.m.operators.len()],
                self.m.vehicle.tools_at_start,
            ),
        }
    }

    fn status(&mut self) {
        let Some((p, _)) = self.here() else { return };
        let t = self.sess.now() - self.t0;
        let Some(track) = self.track.as_ref() else {
            return;
        };
        let k = (t / self.m.timing.sample_time).max(0.0) as usize;
        let err = (track.sample(t).p - p).norm();
        let next = track
            .next_task(k)
            .map(|n| format!("{} {}", n.task.kind(), n.task.name(&self.m)))
            .unwrap_or_else(|| "end".into());
        let (_, tools) = self.progress(k);
        // Each operator: done, in progress (in the box now), pending.
        let ops = self.live.as_ref().map_or_else(String::new, |l| {
            use crate::monitor::TaskState as S;
            let st = l.status();
            let each: Vec<String> = self
                .m
                .operators
                .iter()
                .zip(&st.operators)
                .map(|(o, s)| {
                    let mark = match s {
                        S::Served => "done",
                        S::InProgress => "now",
                        S::Pending => "todo",
                    };
                    format!("{} {mark}", o.name)
                })
                .collect();
            format!("  [{}]", each.join(", "))
        });
        let rob = match (self.live.as_ref().map(|l| l.interval()), self.predicted) {
            (Some((lo, hi)), Some(p)) => {
                format!("  rho in [{lo:.2}, {hi:.2}] pred {p:.2}")
            }
            _ => String::new(),
        };
        let hb = self
            .sess
            .state
            .heartbeat_at
            .map_or(0, |h| h.elapsed().as_millis());
        let line = format!(
            "flying t={t:5.1}/{:.0} s  pos ({:5.2}, {:5.2}, {:4.2})  err {err:.2} m{rob}{ops}  next {next}  tools {tools}  link {hb} ms",
            self.m.timing.horizon, p.x, p.y, p.z
        );
        self.sess.console.status(&line);
    }

    /// What an interrupted mission does: Ctrl-C aborts, a lost link pauses and recovers
    /// (returns `Stop::Done` when the flight resumes), a closed link is final.
    async fn interrupted_stop(&mut self, e: FlightError, report: &mut FlightReport) -> Stop {
        match e {
            FlightError::Interrupted(Interrupt::Cancelled) => {
                Stop::Abort(self.sess.s.on_abort, "interrupted (Ctrl-C)".into())
            }
            FlightError::Interrupted(Interrupt::LinkLost) => self.link_lost(report).await,
            FlightError::Interrupted(Interrupt::Closed(why)) => Stop::Final(
                Safety::NotConfirmed(format!("{why}; the autopilot's own failsafe is in charge")),
                why,
            ),
            other => Stop::Abort(self.sess.s.on_abort, other.to_string()),
        }
    }

    /// A lost link: stop the clock and the stream; when it is back, hold, re-read, and
    /// resume by replanning from where the vehicle is (`Stop::Done`), or end.
    async fn link_lost(&mut self, report: &mut FlightReport) -> Stop {
        // The mission clock stops at the last position heard: what the vehicle last did.
        let lost_at = self
            .sess
            .state
            .position
            .map_or_else(|| self.sess.now(), |p| p.boot);
        let t_loss = (lost_at - self.t0).max(0.0);
        self.reference.send_replace(Reference::Off);
        let failsafe = if self.sess.ap.fails_safe_on_stream_loss() {
            "the autopilot's offboard-loss failsafe acts (COM_OBL_RC_ACT)"
        } else {
            "the autopilot keeps its last target"
        };
        self.sess.console.warn(&format!(
            "link lost at mission time {t_loss:.2} s (no heartbeat for {} s): the mission clock and the setpoints stop; {failsafe}",
            self.sess.s.link_timeout
        ));
        // Wait for the link to return (wall time: the autopilot's clock is not visible).
        self.sess.link_down_ok = true;
        let wait = seconds(self.sess.s.link_return_timeout);
        let deadline = Instant::now()
            + self
                .sess
                .wall(self.sess.s.link_return_timeout)
                .max(wait / 10);
        let mut cancelled = false;
        while !self.sess.link_up() {
            if Instant::now() > deadline {
                self.sess.link_down_ok = false;
                let why = format!(
                    "the link did not come back within {} s",
                    self.sess.s.link_return_timeout
                );
                return Stop::Final(
                    Safety::NotConfirmed(format!(
                        "{why}; the autopilot's own failsafe is in charge"
                    )),
                    why,
                );
            }
            match self.sess.step().await {
                Err(FlightError::Interrupted(Interrupt::Cancelled)) => {
                    if !cancelled {
                        self.sess.console.warn("Ctrl-C: the link is down; the companion will make the vehicle safe when it is back");
                    }
                    cancelled = true;
                    self.sess.safe_mode = true;
                }
                Err(FlightError::Interrupted(Interrupt::Closed(why))) => {
                    return Stop::Final(Safety::NotConfirmed(why.clone()), why)
                }
                Err(FlightError::Interrupted(Interrupt::Fault(why))) => {
                    // No resume from an estimate that cannot be trusted: safe when back.
                    self.sess.console.warn(&format!(
                        "the vehicle reported {why} while the link was down; the companion will make it safe when it is back"
                    ));
                    cancelled = true;
                    self.sess.safe_mode = true;
                }
                _ => {}
            }
        }
        self.sess.link_down_ok = false;
        self.sess
            .console
            .event("link back: commanding hold before anything else");
        // PX4 would re-enter OFFBOARD by itself as soon as setpoints flow: hold first.
        let hold = self.sess.ap.safe_action(SafeAction::Hold);
        let held = self
            .sess
            .command_shown(hold, "hold", 3.0, |s| s.mode == Some(Mode::Hold))
            .await;
        if let Err(e) = held {
            return Stop::Abort(self.sess.s.on_abort, format!("after the link loss: {e}"));
        }
        // Re-read the vehicle: a position newer than the loss.
        let since = lost_at;
        if let Err(e) = self
            .sess
            .wait("a fresh position after the link loss", 3.0, move |s| {
                s.position.is_some_and(|p| p.boot > since)
            })
            .await
        {
            return Stop::Abort(self.sess.s.on_abort, format!("after the link loss: {e}"));
        }
        if cancelled || self.sess.cancelled() {
            return Stop::Abort(
                self.sess.s.on_abort,
                "interrupted (Ctrl-C) during a link loss".into(),
            );
        }
        if !self.sess.s.resume {
            return Stop::Abort(
                self.sess.s.on_abort,
                format!("the link was lost at mission time {t_loss:.2} s"),
            );
        }
        match self.resume(t_loss, report).await {
            Ok(()) => Stop::Done,
            Err(why) => Stop::Abort(self.sess.s.on_abort, why),
        }
    }

    /// Replans from where the vehicle is at mission time `t` and flies on.
    async fn resume(&mut self, t: f64, report: &mut FlightReport) -> Result<(), String> {
        let dt = self.m.timing.sample_time;
        let k0 = ((t / dt).ceil() as usize).min(self.m.timing.n.saturating_sub(1));
        let (p, v) = self.here().ok_or("no position")?;
        let track = self.track.clone().ok_or("no plan")?;
        let (served, tools) = self.progress(k0);
        if served.iter().all(|s| *s) && track.next_task(k0).is_none() {
            return Err("the mission's tasks were done when the link was lost".into());
        }
        let from = ReplanFrom {
            sample: k0,
            position: p,
            velocity: v,
            served: served.clone(),
            tools,
        };
        let (m, ts, prev) = (self.m.clone(), self.sess.s.traj.clone(), self.plan.clone());
        let replan = self.replanner;
        let started = Instant::now();
        let got = tokio::task::spawn_blocking(move || replan(&m, &from, prev.as_ref(), &ts)).await;
        let ms = started.elapsed().as_secs_f64() * 1000.0;
        let plan = match got {
            Ok(Ok(p)) => p,
            Ok(Err(e)) => return Err(format!("the replan after the link loss failed: {e}")),
            Err(e) => return Err(format!("the replan after the link loss failed: {e}")),
        };
        let keep_serving = self.sess.s.if_unsatisfiable.is_none() && plan.score.safety > 0.0;
        if plan.score.rho <= 0.0 && keep_serving {
            self.keep_serving(&format!(
                "the replan after the link loss has rho = {:.4}",
                plan.score.rho
            ));
        }
        if plan.score.rho <= 0.0 && !keep_serving {
            return Err(format!(
                "the rest of the mission cannot be satisfied from ({:.2}, {:.2}, {:.2}) at {t:.2} s: replanned rho = {:.4}{}",
                p.x, p.y, p.z, plan.score.rho,
                plan.weakest.as_ref().map(|w| format!(" ({w})")).unwrap_or_default()
            ));
        }
        let mut track = track;
        track.splice(&self.m, k0, &served, &plan);
        let note = format!(
            "after the link loss at {t:.2} s: resumed at mission time {:.2} s from ({:.2}, {:.2}, {:.2}), rest rho {:.4}, planned in {ms:.0} ms",
            k0 as f64 * dt, p.x, p.y, p.z, plan.score.rho
        );
        self.sess.console.event(&format!("replan {note}"));
        self.replans.push(ReplanRecord {
            t,
            trigger: "the link came back".into(),
            at: started,
            version: Some(self.version + 1),
            outcome: note,
        });
        self.track = Some(track.clone());
        self.plan = Some(plan);
        self.prestream().await.map_err(|e| e.to_string())?;
        self.switch_mode(Mode::External, report)
            .await
            .map_err(|e| e.to_string())?;
        self.t0 = self.sess.now() - k0 as f64 * dt;
        self.version += 1;
        self.log_plan("the link came back");
        self.reference.send_replace(Reference::Plan {
            track: Arc::new(track),
            t0: self.t0,
            join: None,
            version: self.version,
        });
        Ok(())
    }

    /// Uploads the workspace as an inclusion polygon fence (mission protocol).
    async fn upload_fence(&mut self) -> Result<(), String> {
        let home = self.sess.state.home.ok_or("no home position")?;
        let a = self.anchor.clone().ok_or("no anchor")?;
        let ws = self.m.workspace;
        let corners = [
            Enu::new(ws.min.x, ws.min.y, 0.0),
            Enu::new(ws.max.x, ws.min.y, 0.0),
            Enu::new(ws.max.x, ws.max.y, 0.0),
            Enu::new(ws.min.x, ws.max.y, 0.0),
        ];
        let items: Vec<d::MISSION_ITEM_INT_DATA> = corners
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let l = a.to_local(*c);
                let g = home.geo.moved(crate::coord::Ned {
                    north: l.north - home.local.north,
                    east: l.east - home.local.east,
                    down: 0.0,
                });
                d::MISSION_ITEM_INT_DATA {
                    param1: 4.0,
                    x: (g.lat * 1e7).round() as i32,
                    y: (g.lon * 1e7).round() as i32,
                    seq: i as u16,
                    command: d::MavCmd::MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                    target_system: self.sess.state.system,
                    target_component: 1,
                    frame: d::MavFrame::MAV_FRAME_GLOBAL,
                    mission_type: d::MavMissionType::MAV_MISSION_TYPE_FENCE,
                    ..Default::default()
                }
            })
            .collect();
        let count = Message::MISSION_COUNT(d::MISSION_COUNT_DATA {
            count: items.len() as u16,
            target_system: self.sess.state.system,
            target_component: 1,
            mission_type: d::MavMissionType::MAV_MISSION_TYPE_FENCE,
            ..Default::default()
        });
        for attempt in 0..self.sess.s.command_attempts.max(1) {
            self.sess
                .send(count.clone())
                .await
                .map_err(|e| e.to_string())?;
            let mut deadline = Instant::now() + self.sess.wall(self.sess.s.command_timeout);
            while Instant::now() < deadline {
                match self.sess.step().await.map_err(|e| e.to_string())? {
                    Some(Event::MissionRequest(seq)) => {
                        let it = items.get(usize::from(seq)).ok_or(format!(
                            "the autopilot asked for fence item {seq} of {}",
                            items.len()
                        ))?;
                        self.sess
                            .send(Message::MISSION_ITEM_INT(it.clone()))
                            .await
                            .map_err(|e| e.to_string())?;
                        deadline = Instant::now() + self.sess.wall(self.sess.s.command_timeout);
                    }
                    Some(Event::MissionAck(r)) => {
                        if r.is_accepted() {
                            self.sess.console.event(&format!(
                                "geofence: the workspace x {:.2}..{:.2}, y {:.2}..{:.2} is the autopilot's inclusion fence",
                                ws.min.x, ws.max.x, ws.min.y, ws.max.y
                            ));
                            return Ok(());
                        }
                        return Err(format!("the autopilot refused the fence: {r:?}"));
                    }
                    _ => {}
                }
            }
            self.sess.console.event(&format!(
                "no answer to the fence upload (attempt {} of {})",
                attempt + 1,
                self.sess.s.command_attempts
            ));
        }
        Err("the autopilot did not answer the fence upload".into())
    }

    /// Stops the stream and fills in the report's numbers.
    async fn finish(&mut self, report: &mut FlightReport) {
        self.stream_stop.send_replace(true);
        if let Some(t) = self.stream.take() {
            let _ = tokio::time::timeout(Duration::from_secs(1), t).await;
        }
        if let Ok(st) = self.stats.lock() {
            report.jitter = Jitter::of(&st.periods, st.sent, self.sess.s.rate);
        }
        if !self.flown.is_empty() {
            report.flown = self.flown.score(&self.m).ok();
            if !self.flown.covers(&self.m) {
                report.partial = self.flown.score_prefix(&self.m).ok();
            }
        }
        if let Some(live) = self.live.as_ref() {
            let (lo, hi) = live.interval();
            report.monitor = Some((lo, hi, live.min_predicted));
        }
        let first: Vec<(u64, Instant)> = self
            .stats
            .lock()
            .map(|s| s.first_sent.clone())
            .unwrap_or_default();
        for r in &self.replans {
            let wire = r.version.and_then(|v| first.iter().find(|(x, _)| *x == v));
            let line = match wire {
                Some((_, at)) => {
                    let ms = at.saturating_duration_since(r.at).as_secs_f64() * 1000.0;
                    if r.trigger != "the link came back" {
                        report.replan_latency_ms.push(ms);
                    }
                    format!(
                        "at {:.2} s, {}: {}; on the wire {ms:.0} ms after the trigger",
                        r.t, r.trigger, r.outcome
                    )
                }
                None => format!("at {:.2} s, {}: {}", r.t, r.trigger, r.outcome),
            };
            report.replans.push(line);
        }
        report.triggers = self.triggers.clone();
        report.join_max = self
            .stats
            .lock()
            .ok()
            .map(|s| s.join_max)
            .filter(|j| j.0 > 0.0);
        report.mission = self.m.clone();
        if self.tracking.1 > 0 {
            report.tracking = Some((
                (self.tracking.0 / self.tracking.1 as f64).sqrt(),
                self.tracking.2,
            ));
        }
        self.sess.console.finish();
    }
}

fn interrupted(i: &Interrupt) -> String {
    FlightError::Interrupted(i.clone()).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{AutopilotConfig, Personality, SimSettings};

    fn panicking(
        _: &Mission,
        _: &ReplanFrom,
        _: Option<&Plan>,
        _: &traj::TrajSettings,
    ) -> Result<Plan, traj::PlanError> {
        panic!("a bug in the planner")
    }

    /// A panic in the replan after a lost link ends in the safe action, not in a vehicle
    /// left to its failsafe.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_panic_in_a_replan_ends_in_the_safe_action() {
        let m = crate::mission::load(std::path::Path::new("missions/mockup.toml")).unwrap();
        let mut ap = AutopilotConfig::new(Personality::Px4);
        ap.scenario.blackout = Some([15.5, 19.0]);
        let (mut sim, port) = SimSettings::new(ap).on_loopback().unwrap();
        sim.speed = 5.0;
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let vehicle = tokio::spawn(crate::sim::run(sim, async {
            let _ = stopped.await;
        }));
        let mut s = FlySettings::new(format!("udpin:127.0.0.1:{port}").parse().unwrap());
        s.quiet = true;
        let (_keep, cancel) = watch::channel(false);
        let r = fly_with(&m, PlanSource::Compute, s, cancel, panicking).await;
        let _ = stop.send(());
        let seen = vehicle.await.unwrap().unwrap();
        match &r.outcome {
            Outcome::Aborted(why) => assert!(why.contains("panicked"), "{why}"),
            other => panic!("{other:?}"),
        }
        match &r.safety {
            Safety::Confirmed(s) => assert!(s.starts_with("holding in HOLD, "), "{s}"),
            other => panic!("{other:?}"),
        }
        assert_eq!(seen.mode, Mode::Hold);
        assert!(seen.armed && !seen.on_ground);
    }
}
