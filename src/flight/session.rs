//! The executor's view of the vehicle: one link task owns the connection; the session takes
//! in what it forwards, keeps the vehicle state, and sends commands with retries that wait
//! for `COMMAND_ACK` (with the autopilot's reasons when it refuses).
//!
//! Every wait has a deadline in autopilot seconds, and every wait is interrupted by Ctrl-C
//! (unless the session is already making the vehicle safe) and by a lost link: no heartbeat
//! for `link_timeout` seconds of autopilot time (and at least half a second of wall time, so
//! a busy machine is not taken for a lost link).

use super::anchor::Anchor;
use super::clock::Clock;
use super::console::Console;
use super::link_task::{Inbound, LinkTrouble};
use super::state::{Event, VehicleState};
use super::{Closure, FlightError, FlySettings, Interrupt};
use crate::autopilot::telemetry::{AckResult, CommandAck, Severity};
use crate::autopilot::timesync::Timesync;
use crate::autopilot::{Autopilot, Command};
use crate::coord::Ned;
use crate::flightlog::records::Telemetry;
use crate::flightlog::Record;
use crate::link::forward::Note;
use crate::link::{LinkError, Message};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::mpsc;
use tokio_util::sync::CancellationToken;

/// The vehicle's height in the mission frame, m, as [`Session::wait_progress`] measures it
/// (`None` before there is a position, or without an anchor).
pub fn altitude(anchor: Option<Anchor>) -> impl Fn(&VehicleState) -> Option<f64> {
    move |s| Some(anchor.as_ref()?.to_mission(s.position?.p).z)
}

/// How [`Session::wait_progress`] judges progress of the altitude.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    /// The smallest change that counts, in the measure's unit.
    pub min: f64,
    /// No change for this long (autopilot seconds) is a stall.
    pub stall: f64,
    /// Count the stall from the start (else from the first change: a quantity that only
    /// starts moving after a delay).
    pub from_start: bool,
    /// Report the measure this often, autopilot seconds.
    pub every: f64,
    /// The vehicle must stay armed: a disarm ends the wait at once.
    pub armed: bool,
}

/// The executor's session with one autopilot.
pub struct Session {
    /// The adapter.
    pub ap: Box<dyn Autopilot>,
    /// The vehicle state.
    pub state: VehicleState,
    /// Autopilot time.
    pub clock: Arc<Mutex<Clock>>,
    /// Settings.
    pub settings: FlySettings,
    /// Messages for the user.
    pub console: Console,
    /// While making the vehicle safe, Ctrl-C no longer interrupts.
    pub safe_mode: bool,
    /// Frames that could not be decoded.
    pub rejected: u64,
    /// Messages the link could not send.
    pub sends_failed: u64,
    /// While waiting for a lost link to return, a stale heartbeat does not interrupt.
    pub link_down_ok: bool,
    /// Where the mission is, once placed (for the log's poses).
    pub site: Option<super::anchor::Anchor>,
    /// The link's round trips, as the link task times them.
    pub timesync: Arc<Mutex<Timesync>>,
    out: mpsc::Sender<Message>,
    inbox: mpsc::Receiver<Inbound>,
    cancel: CancellationToken,
    fault_told: bool,
}

impl Session {
    /// A session with the autopilot of system `system`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        ap: Box<dyn Autopilot>,
        system: u8,
        clock: Arc<Mutex<Clock>>,
        s: FlySettings,
        console: Console,
        out: mpsc::Sender<Message>,
        inbox: mpsc::Receiver<Inbound>,
        cancel: CancellationToken,
        timesync: Arc<Mutex<Timesync>>,
    ) -> Self {
        Session {
            ap,
            state: VehicleState::new(system),
            clock,
            settings: s,
            console,
            safe_mode: false,
            rejected: 0,
            sends_failed: 0,
            link_down_ok: false,
            site: None,
            timesync,
            out,
            inbox,
            cancel,
            fault_told: false,
        }
    }

    /// Whether Ctrl-C was pressed.
    pub fn cancelled(&self) -> bool {
        self.cancel.is_cancelled()
    }

    /// Autopilot time now.
    pub fn now(&self) -> f64 {
        self.clock.lock().map(|c| c.now()).unwrap_or(0.0)
    }

    /// The newest autopilot time heard (see [`Clock::heard`]).
    pub fn heard(&self) -> f64 {
        self.clock.lock().map(|c| c.heard()).unwrap_or(0.0)
    }

    /// Wall time of `seconds` of autopilot time.
    pub fn wall(&self, seconds: f64) -> Duration {
        self.clock
            .lock()
            .map(|c| c.wall(seconds))
            .unwrap_or_else(|_| super::clock::seconds(seconds))
    }

    /// The link's latest round trip (TIMESYNC), when one was measured.
    pub fn round_trip(&self) -> Option<Duration> {
        self.timesync.lock().ok().and_then(|t| t.latest())
    }

    /// The link's round trip in autopilot seconds (0.1 s of wall time until one is measured):
    /// how far the autopilot's receipt of a message sent now lies past [`Session::now`], which
    /// runs one downlink latency behind the autopilot (it extrapolates from a timestamp sent
    /// that long ago) and then the message takes one uplink latency to arrive.
    pub fn lag(&self) -> f64 {
        self.round_trip().map_or(0.1, |d| d.as_secs_f64()) * self.rate()
    }

    /// Autopilot seconds per wall second (see [`Clock::rate`]).
    pub fn rate(&self) -> f64 {
        self.clock.lock().map(|c| c.rate()).unwrap_or(1.0)
    }

    /// The link's sender (for the setpoint stream).
    pub fn sender(&self) -> mpsc::Sender<Message> {
        self.out.clone()
    }

    /// Sends a message.
    ///
    /// # Errors
    /// The link task has ended.
    pub async fn send(&mut self, m: Message) -> Result<(), FlightError> {
        self.out
            .send(m)
            .await
            .map_err(|_| FlightError::Interrupted(Interrupt::Closed(Closure::TaskEnded)))
    }

    /// Whether an ACK may answer our command: MAVLink 2 names its target, and one for
    /// another system or component is not ours (0 is an autopilot that does not fill it).
    fn for_us(&self, a: &CommandAck) -> bool {
        (a.target_system == 0 || a.target_system == self.settings.system_id)
            && (a.target_component == 0 || a.target_component == self.settings.component_id)
    }

    /// How long without a heartbeat means the link is lost, in wall time.
    fn link_timeout(&self) -> Duration {
        self.wall(self.settings.link_timeout)
            .max(Duration::from_millis(500))
    }

    /// Whether the link is up (a heartbeat within the link timeout).
    pub fn link_up(&self) -> bool {
        self.state
            .heartbeat_at
            .is_some_and(|t| t.elapsed() <= self.link_timeout())
    }

    /// Takes in the next message (or 50 ms of nothing).
    ///
    /// # Errors
    /// Ctrl-C (outside the safe path), a lost link, a closed link.
    pub async fn step(&mut self) -> Result<Option<Event>, FlightError> {
        if !self.safe_mode && self.cancel.is_cancelled() {
            return Err(FlightError::Interrupted(Interrupt::Cancelled));
        }
        // An impossible report interrupts once; the safe path that follows takes no more
        // from the faulty estimate (it never entered the state).
        if !self.safe_mode && !self.fault_told {
            if let Some(f) = &self.state.fault {
                self.fault_told = true;
                return Err(FlightError::Interrupted(Interrupt::Fault(f.clone())));
            }
        }
        // What already arrived first: a backlog (after a pause for planning) is news, not a
        // lost link.
        match self.inbox.try_recv() {
            Ok(m) => return self.take(Some(m)),
            Err(mpsc::error::TryRecvError::Disconnected) => return self.take(None),
            Err(mpsc::error::TryRecvError::Empty) => {}
        }
        if !self.link_down_ok && self.state.heartbeat_at.is_some() && !self.link_up() {
            return Err(FlightError::Interrupted(Interrupt::LinkLost));
        }
        let watch_cancel = !self.safe_mode;
        tokio::select! {
            () = self.cancel.cancelled(), if watch_cancel => {
                Err(FlightError::Interrupted(Interrupt::Cancelled))
            }
            m = self.inbox.recv() => self.take(m),
            _ = tokio::time::sleep(Duration::from_millis(50)) => Ok(None),
        }
    }

    /// Takes in what the link task forwarded (`None`: it ended).
    fn take(&mut self, m: Option<Inbound>) -> Result<Option<Event>, FlightError> {
        match m {
            None => Err(FlightError::Interrupted(Interrupt::Closed(
                Closure::TaskEnded,
            ))),
            Some(Err(LinkTrouble::Receive(LinkError::Closed))) => {
                Err(FlightError::Interrupted(Interrupt::Closed(Closure::ByPeer)))
            }
            Some(Err(LinkTrouble::Receive(
                LinkError::Frame(_) | LinkError::Io(_) | LinkError::Open { .. },
            ))) => {
                self.rejected += 1;
                Ok(None)
            }
            Some(Err(e @ LinkTrouble::Send(_))) => {
                // The first failure, then every hundredth: a dead transport fails each send.
                self.sends_failed += 1;
                if self.sends_failed == 1 {
                    self.console.warn(&e.to_string());
                } else if self.sends_failed.is_multiple_of(100) {
                    self.console
                        .warn(&format!("{e} ({} sends failed)", self.sends_failed));
                }
                Ok(None)
            }
            Some(Err(LinkTrouble::Station(n))) => {
                match n {
                    Note::Joined { .. } => self.console.event(&n.to_string()),
                    _ => self.console.warn(&n.to_string()),
                }
                Ok(None)
            }
            Some(Ok((h, msg))) => {
                let now = Instant::now();
                let was = (self.state.mode, self.state.armed, self.state.heartbeats);
                let ev = match self.clock.lock() {
                    Ok(mut c) => self
                        .state
                        .update(&*self.ap, &h, &msg, now, &mut |ms, at| c.observe(ms, at)),
                    Err(_) => None,
                };
                if was.2 > 0 && (was.0, was.1) != (self.state.mode, self.state.armed) {
                    let name = |m| super::state::mode_name(&*self.ap, m);
                    let arm = |a: bool| if a { "armed" } else { "disarmed" };
                    let note = format!(
                        "the vehicle shows {} {} (was {} {})",
                        arm(self.state.armed),
                        name(self.state.mode),
                        arm(was.1),
                        name(was.0)
                    );
                    self.console.note(&note);
                }
                if let Some(Event::Position(p)) = &ev {
                    self.log_telemetry(p);
                }
                if let Some(Event::Text(sev, t)) = &ev {
                    if *sev <= Severity::Warning {
                        self.console.event(&format!("autopilot: {t}"));
                    }
                }
                Ok(ev)
            }
        }
    }

    fn log_telemetry(&self, p: &super::state::Position) {
        if self.settings.log.is_on() {
            self.settings
                .log
                .record(Record::Telemetry(self.telemetry(p)));
        }
    }

    /// Records how the flight ended: the report's outcome, the safe `action` commanded first
    /// at the end, and the vehicle as it is now.
    pub fn log_outcome(&self, r: &super::FlightReport, action: Option<super::SafeAction>) {
        if self.settings.log.is_on() {
            let last = self.state.position.as_ref().map(|p| self.telemetry(p));
            self.settings
                .log
                .record(Record::Outcome(Box::new(r.outcome_msg(last, action))));
        }
    }

    /// The vehicle's state at position sample `p`, as the log records it.
    fn telemetry(&self, p: &super::state::Position) -> Telemetry {
        let st = &self.state;
        Telemetry {
            boot: p.boot,
            ned: [p.p.north, p.p.east, p.p.down],
            ned_velocity: [p.v.north, p.v.east, p.v.down],
            position: self.site.as_ref().map(|a| a.to_mission(p.p).to_array()),
            geodetic: st.home.map(|h| {
                // The home's geodetic position and its local coordinates place the local frame.
                let g = h.geo.moved(Ned {
                    north: p.p.north - h.local.north,
                    east: p.p.east - h.local.east,
                    down: p.p.down - h.local.down,
                });
                [g.lat, g.lon, g.alt]
            }),
            attitude: st.roll_pitch.zip(st.yaw).map(|((r, pi), y)| [r, pi, y]),
            battery: st.battery,
            mode: super::state::mode_name(&*self.ap, st.mode).to_string(),
            armed: st.armed,
            link_rtt_ms: self.round_trip().map(|d| d.as_secs_f64() * 1000.0),
        }
    }

    /// Waits until `pred` holds, at most `seconds` of autopilot time.
    ///
    /// # Errors
    /// The deadline passes (named `what`), or the wait is interrupted.
    pub async fn wait(
        &mut self,
        what: &str,
        seconds: f64,
        pred: impl Fn(&VehicleState) -> bool,
    ) -> Result<(), FlightError> {
        let deadline = Instant::now() + self.wall(seconds);
        let start = self.now();
        let mut told = false;
        loop {
            if pred(&self.state) {
                return Ok(());
            }
            if Instant::now() > deadline {
                return Err(FlightError::Timeout {
                    what: what.to_string(),
                    seconds,
                });
            }
            // Most waits end within a heartbeat; say what a longer one waits for.
            if !told && self.now() - start > 1.5 {
                told = true;
                self.console
                    .event(&format!("waiting for {what} (up to {seconds} s)"));
            }
            self.step().await?;
        }
    }

    /// Waits until `done` holds while the altitude (`measure`, see [`altitude`]) makes
    /// progress: at most `bound` seconds of autopilot time in all, a bound no healthy
    /// vehicle reaches, and it gives up sooner on a stall (no change of `progress.min` in
    /// `progress.stall` seconds, counted from the first change, or from the start when
    /// `progress.from_start`). Says what it waits for when it begins, and the quantity every
    /// `progress.every` seconds.
    ///
    /// # Errors
    /// A stall or the bound (as a timeout naming `what`), or an interruption.
    pub async fn wait_progress(
        &mut self,
        what: &str,
        bound: f64,
        progress: Progress,
        measure: impl Fn(&VehicleState) -> Option<f64>,
        done: impl Fn(&VehicleState) -> bool,
    ) -> Result<(), FlightError> {
        let start = self.now();
        let deadline = Instant::now() + self.wall(bound);
        let mut told = start;
        let mut best = measure(&self.state);
        let mut moved = progress.from_start.then_some(start);
        loop {
            if done(&self.state) {
                return Ok(());
            }
            if progress.armed && !self.state.armed {
                return Err(FlightError::Timeout {
                    what: format!("{what}: the vehicle disarmed"),
                    seconds: self.now() - start,
                });
            }
            let now = self.now();
            let m = measure(&self.state);
            if let Some(x) = m {
                match best {
                    Some(b) if (x - b).abs() < progress.min => {}
                    _ => {
                        if best.is_some() {
                            moved = Some(now);
                        }
                        best = Some(x);
                    }
                }
            }
            if moved.is_some_and(|t| now - t > progress.stall) {
                return Err(FlightError::Timeout {
                    what: format!(
                        "{what}: no progress for {} s ({})",
                        progress.stall,
                        m.map_or("no altitude".into(), |x| format!("altitude {x:.2} m"))
                    ),
                    seconds: now - start,
                });
            }
            if Instant::now() > deadline {
                return Err(FlightError::Timeout {
                    what: what.to_string(),
                    seconds: bound,
                });
            }
            if now - told >= progress.every {
                told = now;
                self.console.event(&format!(
                    "waiting for {what}: {:.1} s of at most {bound:.0} s{}",
                    now - start,
                    m.map_or(String::new(), |x| format!(", altitude {x:.2} m"))
                ));
            }
            self.step().await?;
        }
    }

    /// Lets `seconds` of autopilot time pass, taking in messages.
    ///
    /// # Errors
    /// Interrupted.
    pub async fn pass(&mut self, seconds: f64) -> Result<(), FlightError> {
        let deadline = Instant::now() + self.wall(seconds);
        while Instant::now() < deadline {
            self.step().await?;
        }
        Ok(())
    }

    /// Sends a command and waits until the vehicle shows its effect (`shown`, at most
    /// `seconds`): the ACK alone is not trusted, and a command whose every ACK was lost on a
    /// lossy link still counts when the heartbeat shows it done.
    ///
    /// # Errors
    /// Refused, or neither answered nor shown, or interrupted.
    pub async fn command_shown(
        &mut self,
        c: impl Into<Command>,
        what: &str,
        seconds: f64,
        shown: impl Fn(&VehicleState) -> bool,
    ) -> Result<(), FlightError> {
        let sent = self.command(c, what).await;
        let waited = match &sent {
            Ok(()) | Err(FlightError::NoAck { .. }) => {
                self.wait(&format!("the vehicle to show {what}"), seconds, &shown)
                    .await
            }
            Err(_) => return sent,
        };
        match (sent, waited) {
            (Ok(()), w) => w,
            (Err(no_ack), Ok(())) => {
                self.console.event(&format!(
                    "{what}: no ACK heard ({no_ack}), but the vehicle shows it done"
                ));
                Ok(())
            }
            (Err(no_ack), Err(FlightError::Timeout { .. })) => Err(no_ack),
            (Err(_), Err(e)) => Err(e),
        }
    }

    /// Sends a command and waits for its `COMMAND_ACK`, retrying on silence
    /// (`command_attempts` tries of `command_timeout` autopilot seconds each; every retry is
    /// reported).
    ///
    /// # Errors
    /// Refused (with the autopilot's reasons), unanswered, or interrupted.
    pub async fn command(&mut self, c: impl Into<Command>, what: &str) -> Result<(), FlightError> {
        let c = c.into();
        let target = (self.state.system, 1);
        let since = Instant::now();
        let attempts = self.settings.command_attempts.max(1);
        let mut events = Vec::new();
        for attempt in 0..attempts {
            self.send(c.message(target, attempt)).await?;
            let mut deadline = Instant::now()
                + self
                    .wall(self.settings.command_timeout)
                    .max(Duration::from_millis(100));
            while Instant::now() < deadline {
                match self.step().await? {
                    Some(Event::Ack(a)) if a.answers(&c) && self.for_us(&a) => match a.result {
                        AckResult::Accepted => {
                            self.console.note(&format!(
                                "{what}: accepted (attempt {} of {attempts})",
                                attempt + 1
                            ));
                            return Ok(());
                        }
                        AckResult::InProgress => {
                            deadline = Instant::now()
                                + self
                                    .wall(self.settings.command_timeout)
                                    .max(Duration::from_millis(100));
                        }
                        AckResult::Refused(refusal) => {
                            // Reasons come as status texts around the ACK: take a moment
                            // to collect those that follow it.
                            let grace =
                                Instant::now() + self.wall(0.2).max(Duration::from_millis(30));
                            while Instant::now() < grace {
                                if let Some(Event::PxEvent(id)) = self.step().await? {
                                    events.push(id);
                                }
                            }
                            let mut reasons = self.state.texts_since(since);
                            reasons.extend(events.iter().map(|id| format!("PX4 event {id:#010x}")));
                            return Err(FlightError::Refused {
                                what: what.to_string(),
                                result: refusal,
                                reasons,
                            });
                        }
                    },
                    Some(Event::PxEvent(id)) => events.push(id),
                    _ => {}
                }
            }
            if attempt + 1 < attempts {
                self.console.event(&format!(
                    "no answer to {what} (attempt {} of {attempts}); sending it again",
                    attempt + 1
                ));
            }
        }
        Err(FlightError::NoAck {
            what: what.to_string(),
            attempts,
        })
    }
}
