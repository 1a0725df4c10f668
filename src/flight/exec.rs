//! The flight sequence (see the module docs for the picture): connect, detect the
//! autopilot, then one [`Flight`] from the preparation to the summary, under the supervisor.
//!
//! Owns the order of the steps, the mission loop, the flight's tasks and the way out; each
//! step is in a file of its own (`connect.rs`, `prepare.rs`, `takeoff.rs`, `link_loss.rs`,
//! `resume.rs`, `fence.rs`), replanning in `replan.rs` and `updates.rs`, the one way out of
//! the air in `safe.rs`.

use super::clock::{seconds, Clock};
use super::connect::{self, detect, open_stations};
use super::console::Console;
use super::course::Course;
use super::link_loss;
use super::link_task::link_task;
use super::prepare::prepare;
use super::replanning::{updates_task, Cause, ReplanRecord, Replanner, Replanning, Step};
use super::report::{FlightReport, Jitter, LinkCounts, Outcome, Safety};
use super::safe::make_safe;
use super::session::Session;
use super::setpoints::Setpoints;
use super::state::{mode_name, Event};
use super::stop::{Recovery, Stop};
use super::stream::Reference;
use super::supervise::{CatchPanic, InjectPanic, PanicPoint};
use super::takeoff::{fly_to_start, take_off};
use super::{FlightError, FlySettings, PlanSource};
use crate::autopilot::timesync::Timesync;
use crate::autopilot::SafeAction;
use crate::flightlog::records::FlownSample;
use crate::flightlog::Record;
use crate::link::Mode;
use crate::mission::Mission;
use crate::monitor::{Flown, Live};
use crate::traj;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::mpsc;
use tokio::task::JoinSet;
use tokio_util::sync::CancellationToken;

/// Flies mission `m` with the plan from `source`, until it ends or `cancel` is cancelled
/// (Ctrl-C), and reports how it went. Never returns before the vehicle is in a safe state or
/// the companion has done all it can (the report says which), nor before the flight's tasks
/// have ended.
pub async fn fly(
    m: &Mission,
    source: PlanSource,
    s: FlySettings,
    cancel: CancellationToken,
) -> FlightReport {
    fly_with(m, source, s, cancel, traj::replan).await
}

/// [`fly`] with a given replanner.
pub(crate) async fn fly_with(
    m: &Mission,
    source: PlanSource,
    s: FlySettings,
    cancel: CancellationToken,
    replanner: Replanner,
) -> FlightReport {
    let mut console = Console::new(s.quiet, s.log.clone());
    if let Some(seat) = &s.crew {
        console = console.for_vehicle(&seat.name());
    }
    let mut report = FlightReport::refused(m.clone(), s.connect.to_string(), "");
    if let Err(e) = s.validate() {
        report.outcome = Outcome::Refused(e.to_string());
        return report;
    }
    // One bound for the connection (a `tcpin` accept, a `tcpout` connect) and the first
    // heartbeat: the heartbeat timeout, and Ctrl-C.
    let deadline = tokio::time::Instant::now() + seconds(s.heartbeat_timeout);
    let opened = connect::open(&s, &mut console, &cancel, deadline).await;
    let conn = match opened {
        Ok(c) => c,
        Err(e) => {
            report.outcome = Outcome::Refused(e.to_string());
            return report;
        }
    };
    let (out_tx, out_rx) = mpsc::channel(512);
    let (in_tx, mut in_rx) = mpsc::channel(4096);
    // The flight's tasks, each awaited on the way out. The link task ends once every sender
    // is gone, after sending what was queued (the safe state goes through it, so no signal
    // stops it before), and the ground stations' endpoints with it (a station watches the
    // safe state too). The others stop at `shutdown`, a child of `cancel` that the way out
    // cancels too.
    let mut tasks = JoinSet::new();
    let shutdown = cancel.child_token();
    let sync = Timesync::new((s.system_id, s.component_id), Instant::now());
    let sync = Arc::new(Mutex::new(sync));
    let way_out = CancellationToken::new();
    let stations = match open_stations(&s, &mut console, &mut tasks, &way_out).await {
        Ok(st) => st,
        Err(e) => {
            report.outcome = Outcome::Refused(e.to_string());
            wind_down(&[&shutdown, &way_out], tasks).await;
            return report;
        }
    };
    tasks.spawn(link_task(
        conn,
        out_rx,
        in_tx,
        s.log.clone(),
        stations,
        sync.clone(),
    ));
    match detect(&mut in_rx, &cancel, &s, deadline).await {
        Err(e) => {
            report.outcome = Outcome::Refused(e.to_string());
        }
        Ok((ap, system)) => {
            report.autopilot = Some(format!("{} (system {system})", ap.name()));
            console.event(&format!(
                "connected to {} (system {system}) on {}",
                ap.name(),
                s.connect
            ));
            let clock = Arc::new(Mutex::new(Clock::default()));
            let sess = Session::new(ap, system, clock, s, console, out_tx, in_rx, cancel, sync);
            let mut f = Flight::new(m.clone(), sess, replanner);
            if let Some(port) = f.sess.settings.updates_port {
                match tokio::net::UdpSocket::bind(("127.0.0.1", port)).await {
                    Ok(sock) => {
                        // The port bound: the one asked for, or the free one port 0 took.
                        let bound = sock.local_addr().map_or(port, |a| a.port());
                        let (tx, rx) = mpsc::channel(64);
                        tasks.spawn(updates_task(sock, tx, shutdown.clone()));
                        f.replanning.listen(rx);
                        f.sess.console.event(&format!(
                            "site updates: JSON lines on udp 127.0.0.1:{bound}"
                        ));
                    }
                    Err(e) => {
                        report.outcome = Outcome::Refused(format!(
                            "cannot listen for site updates on udp 127.0.0.1:{port}: {e}"
                        ));
                        drop(f);
                        wind_down(&[&shutdown, &way_out], tasks).await;
                        return report;
                    }
                }
            }
            // The supervisor: a panic in the flight's own code ends in the safe state, sent
            // through the link, whose task outlives it.
            let ran = CatchPanic::new(f.run(source, &mut report)).await;
            if let Err(p) = ran {
                f.after_panic(&p.message, &mut report).await;
            }
            if let Err(p) = CatchPanic::new(f.finish(&mut report)).await {
                report.panic.get_or_insert(p.message);
            }
            f.sess.log_outcome(&report, f.end_action);
            report.events = std::mem::take(&mut f.sess.console.events);
            report.link = LinkCounts {
                rejected: f.sess.rejected,
                sends_failed: f.sess.sends_failed,
            };
        }
    }
    wind_down(&[&shutdown, &way_out], tasks).await;
    report
}

/// The way out: the tokens the tasks select on cancelled, then each task awaited, two
/// seconds at most in all (the link's queue drains meanwhile); what is left is aborted.
async fn wind_down(tokens: &[&CancellationToken], mut tasks: JoinSet<()>) {
    for t in tokens {
        t.cancel();
    }
    let all = async { while tasks.join_next().await.is_some() {} };
    let _ = tokio::time::timeout(Duration::from_secs(2), all).await;
    tasks.shutdown().await;
}

/// One flight, by owner: the session with the vehicle, the course flown, the setpoint
/// stream, the replanning state, and the trace of what was flown. Each step of the flight
/// takes only the parts it changes.
struct Flight {
    sess: Session,
    course: Course,
    setpoints: Setpoints,
    replanning: Replanning,
    trace: Trace,
    /// The safe action commanded first at the end, once the flight ends with one.
    end_action: Option<SafeAction>,
}

/// What was flown: the trace the score is computed on, and the tracking error.
#[derive(Default)]
struct Trace {
    flown: Flown,
    tracking: TrackingError,
}

/// The tracking error against the plan over the samples within the mission.
#[derive(Default)]
struct TrackingError {
    /// Sum of the squared errors, m².
    squares: f64,
    /// Samples.
    count: usize,
    /// The largest, m.
    max: f64,
}

impl TrackingError {
    /// One more sample's error `e`, m.
    fn add(&mut self, e: f64) {
        self.squares += e * e;
        self.count += 1;
        self.max = self.max.max(e);
    }

    /// RMS and max, m (`None` before a sample).
    fn summary(&self) -> Option<(f64, f64)> {
        (self.count > 0).then(|| ((self.squares / self.count as f64).sqrt(), self.max))
    }
}

impl Flight {
    fn new(m: Mission, sess: Session, replanner: Replanner) -> Self {
        Flight {
            sess,
            course: Course::new(m),
            setpoints: Setpoints::new(),
            replanning: Replanning::new(replanner),
            trace: Trace::default(),
            end_action: None,
        }
    }

    /// The vehicle in the safe state of `action`, for `why` ([`make_safe`]).
    async fn make_safe(&mut self, action: SafeAction, why: &str) -> Safety {
        make_safe(&mut self.sess, &self.course, &self.setpoints, action, why).await
    }

    /// What an interruption in flight comes to ([`link_loss::interrupted`]).
    async fn interrupted(&mut self, e: FlightError, report: &mut FlightReport) -> Recovery {
        link_loss::interrupted(
            e,
            &mut self.sess,
            &mut self.course,
            &self.setpoints,
            &mut self.replanning,
            report,
        )
        .await
    }

    async fn run(&mut self, source: PlanSource, report: &mut FlightReport) {
        if let Err(e) = prepare(
            &mut self.sess,
            &mut self.course,
            &mut self.setpoints,
            source,
            report,
        )
        .await
        {
            if let Some(seat) = &self.sess.settings.crew {
                let (what, why) = e.parts();
                seat.leave(
                    None,
                    &why.map_or(what.to_string(), |w| format!("{what}: {w}")),
                );
            }
            report.outcome = e;
            return;
        }
        let stop = match take_off(&mut self.sess, &self.course, &self.setpoints, report).await {
            Err(e) => Stop::aborted(self.sess.settings.on_abort, format!("taking off: {e}")),
            Ok(()) => self.mission_loop(report).await,
        };
        // In a fleet the others learn at once: they cover for a vehicle that left while it
        // is being made safe.
        if let Some(seat) = &self.sess.settings.crew {
            match &stop {
                Stop::Done => seat.done(),
                other => seat.leave(
                    self.course.here(&self.sess.state).map(|(p, _)| p),
                    &other.why(),
                ),
            }
        }
        self.end_action = match &stop {
            Stop::Done => Some(self.sess.settings.end),
            Stop::Aborted { action, .. } => Some(*action),
            Stop::Unsatisfiable(_) => Some(SafeAction::Hold),
            Stop::Taken(_) | Stop::LinkGone { .. } | Stop::Panicked(_) => None,
        };
        let (outcome, safety) = match stop {
            Stop::Done => {
                let end = self.sess.settings.end;
                (
                    Outcome::Completed,
                    self.make_safe(end, "mission complete").await,
                )
            }
            Stop::Aborted { action, why } => {
                self.sess.console.warn(&format!("aborting: {why}"));
                (
                    Outcome::Aborted(why.clone()),
                    self.make_safe(action, &why).await,
                )
            }
            Stop::Unsatisfiable(why) => {
                self.sess.console.warn(&format!("aborting: {why}"));
                // Hold first (where the plan kept the vehicle clear of people), then the
                // abort policy.
                let held = self.make_safe(SafeAction::Hold, &why).await;
                let a = self
                    .sess
                    .settings
                    .if_unsatisfiable
                    .unwrap_or(self.sess.settings.on_abort);
                let safety = match held {
                    Safety::Confirmed(_) if a != SafeAction::Hold => {
                        self.make_safe(a, "after holding").await
                    }
                    other => other,
                };
                (Outcome::Aborted(why), safety)
            }
            Stop::Taken(why) => {
                self.setpoints.fly(Reference::Off);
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
            Stop::LinkGone { why, state } => (Outcome::Aborted(why), Safety::NotConfirmed(state)),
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
        if let Some(seat) = &self.sess.settings.crew {
            seat.leave(self.course.here(&self.sess.state).map(|(p, _)| p), &why);
        }
        self.end_action = Some(self.sess.settings.on_abort);
        self.setpoints
            .restart_if_dead(&self.sess, &self.course)
            .await;
        let a = self.sess.settings.on_abort;
        report.safety = match CatchPanic::new(self.make_safe(a, &why)).await {
            Ok(s) => s,
            Err(again) => {
                self.setpoints.fly(Reference::Off);
                let c = crate::autopilot::Command::from(self.sess.ap.safe_action(a));
                for _ in 0..3 {
                    let _ = self
                        .sess
                        .send(c.message((self.sess.state.system, 1), 0))
                        .await;
                }
                Safety::NotConfirmed(format!(
                    "making the vehicle safe failed too ({again}); {a} was sent three times without waiting for it"
                ))
            }
        };
    }

    /// Flies the plan from mission time 0 to its end.
    async fn mission_loop(&mut self, report: &mut FlightReport) -> Stop {
        // A link lost and back before mission time 0: to the start again from where the
        // vehicle holds.
        while let Err(e) = fly_to_start(&mut self.sess, &self.course, &self.setpoints).await {
            if let Recovery::Ended(stop) = self.interrupted(e, report).await {
                return stop;
            }
        }
        let Some(track) = self.course.track().cloned() else {
            return Stop::aborted(self.sess.settings.on_abort, "no plan");
        };
        let order = crate::spec::handover_order(track.schedule.iter().map(|s| s.task));
        let live = Live::new(self.course.mission(), order).ok();
        let crew = self.sess.settings.crew.clone();
        // A fleet's vehicles share mission time 0: each waits at its start for the others.
        let t0 = match &crew {
            None => self.sess.now(),
            Some(seat) => match self.gather(seat).await {
                Ok(t0) => t0,
                Err(e) => match self.interrupted(e, report).await {
                    Recovery::Ended(stop) => return stop,
                    Recovery::Resumed => self.sess.now(),
                },
            },
        };
        self.course.start(t0, live);
        if let Some(seat) = &crew {
            seat.flying();
            seat.post_plan(&track.trajectory.p);
        }
        let mut posted = self.replanning.version();
        if let Some(cell) = &self.sess.settings.mission_start {
            let _ = cell.set(self.course.t0());
        }
        self.replanning
            .schedule_updates(&self.sess.settings.updates);
        self.setpoints.fly(Reference::Plan {
            track: Arc::new(track),
            t0: self.course.t0(),
            join: None,
            version: self.replanning.version(),
        });
        self.sess.console.event(&format!(
            "mission time 0 (autopilot time {:.2} s): flying the plan",
            self.course.t0()
        ));
        let horizon = self.course.mission().timing.horizon;
        let ext = mode_name(&*self.sess.ap, Some(Mode::External));
        loop {
            let step = self
                .replanning
                .step(&mut self.sess, &mut self.course, &self.setpoints)
                .await;
            let got = match step {
                Step::Vehicle(got) => got,
                Step::Ended(stop) => return stop,
            };
            match got {
                Ok(Some(Event::Position(p))) => {
                    let t = p.boot - self.course.t0();
                    let inject = self.sess.settings.inject_panic;
                    InjectPanic::fire(inject.as_ref(), PanicPoint::Executor, t);
                    let error = self.record(t);
                    InjectPanic::fire(inject.as_ref(), PanicPoint::Monitor, t);
                    self.replanning
                        .watch(t, error, &mut self.sess, &mut self.course);
                    self.replanning
                        .poll_updates(t, &mut self.sess, &mut self.course);
                    if let Some(seat) = &crew {
                        self.crew_step(seat, t, &mut posted);
                    }
                    if t >= horizon {
                        return Stop::Done;
                    }
                    if let Some(at) = self.sess.settings.leave_at.filter(|at| t >= *at) {
                        return Stop::aborted(
                            self.sess.settings.on_abort,
                            format!("left the mission at {at:.2} s, as told (--drop)"),
                        );
                    }
                }
                Ok(_) => {}
                Err(e) => {
                    match self.interrupted(e, report).await {
                        // Resumed after a link loss: fly on.
                        Recovery::Resumed => continue,
                        Recovery::Ended(stop) => return stop,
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
            if let Some(v) = self.setpoints.violation() {
                return Stop::aborted(self.sess.settings.on_abort, v);
            }
            if let Some(msg) = self.setpoints.panicked().await {
                return Stop::Panicked(msg);
            }
            self.status();
        }
    }

    /// At the start, in a fleet: waits (the stream holding the vehicle there) until every
    /// vehicle is at its start or gone, and returns the autopilot time of the fleet's mission
    /// time 0.
    async fn gather(&mut self, seat: &super::Seat) -> Result<f64, FlightError> {
        let said = Instant::now();
        let mut told = false;
        loop {
            if let Some(at) = seat.at_gate() {
                if Instant::now() >= at {
                    let clock = self.sess.clock.lock().map(|c| c.at(at));
                    return Ok(clock.unwrap_or_else(|_| self.sess.now()));
                }
            } else if !told && said.elapsed() > Duration::from_secs(1) {
                self.sess
                    .console
                    .event("at the start: waiting for the fleet's other vehicles");
                told = true;
            }
            self.sess.pass(0.01 * self.sess.rate().max(0.1)).await?;
        }
    }

    /// A fleet's share of a sample at mission time `t`: where this vehicle is, what it has
    /// served, the plan it flies (when a replan took over since `posted`), the operators
    /// handed to it, and the separation ahead.
    fn crew_step(&mut self, seat: &super::Seat, t: f64, posted: &mut u64) {
        let Some((p, v)) = self.course.here(&self.sess.state) else {
            return;
        };
        seat.post_position(t, p, v);
        if let Some(live) = self.course.live() {
            let served = self
                .course
                .mission()
                .operators
                .iter()
                .zip(&live.status().operators)
                .filter(|(_, s)| **s == crate::monitor::TaskState::Served)
                .map(|(o, _)| o.name.clone())
                .collect();
            seat.post_served(served);
        }
        if self.replanning.version() != *posted {
            *posted = self.replanning.version();
            if let Some(track) = self.course.track() {
                seat.post_plan(&track.trajectory.p);
            }
        }
        for u in seat.take_inbox() {
            self.replanning
                .apply_update(u, t, &mut self.sess, &mut self.course);
        }
        let threat = self
            .course
            .track()
            .and_then(|track| seat.threat(t, &track.trajectory.p, p));
        // Beyond the next seconds: this vehicle's plan against the plans of those it yields
        // to, as they stand (two replans at once may have crossed).
        let dt = self.course.mission().timing.sample_time;
        let k = (t / dt).max(0.0) as usize;
        let ahead = || {
            self.course
                .track()
                .and_then(|track| seat.clearance(&track.trajectory.p, k, true))
                .filter(|c| c.0 < 0.0)
        };
        if let Some((margin, with, at)) = threat.or_else(ahead) {
            let cause = super::replanning::Cause::Separation { with, margin, at };
            self.replanning
                .separation(t, cause, &mut self.sess, &mut self.course);
        }
    }

    /// A position sample at mission time `t`: into the flown trace, against the plan.
    /// Returns the tracking error, when the sample is within the mission.
    fn record(&mut self, t: f64) -> Option<f64> {
        let (Some((p, v)), Some(track)) = (self.course.here(&self.sess.state), self.course.track())
        else {
            return None;
        };
        if t < -self.course.mission().timing.sample_time
            || t > self.course.mission().timing.horizon + self.course.mission().timing.sample_time
        {
            return None;
        }
        self.trace.flown.push(t, p, v);
        let e = (track.sample(t).p - p).norm();
        self.sess.settings.log.record(Record::Flown(FlownSample {
            t,
            p: p.to_array(),
            v: v.to_array(),
            error: e,
        }));
        self.trace.tracking.add(e);
        Some(e)
    }

    fn status(&mut self) {
        let Some((p, _)) = self.course.here(&self.sess.state) else {
            return;
        };
        let t = self.sess.now() - self.course.t0();
        let Some(track) = self.course.track() else {
            return;
        };
        let k = (t / self.course.mission().timing.sample_time).max(0.0) as usize;
        let err = (track.sample(t).p - p).norm();
        let next = track
            .next_task(k)
            .map(|n| {
                // A task of a site being changed (a plan not yet replanned for it) says so.
                let m = self.course.mission();
                let name = if n.task.is_of(m) {
                    n.task.name(m)
                } else {
                    "(replanning)"
                };
                format!("{} {name}", n.task.kind())
            })
            .unwrap_or_else(|| "end".into());
        let (_, tools) = self.course.progress(k);
        // Each operator: done, in progress (in the box now), pending.
        let ops = self.course.live().map_or_else(String::new, |l| {
            use crate::monitor::TaskState as S;
            let st = l.status();
            let each: Vec<String> = self
                .course
                .mission()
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
        let rob = match (
            self.course.live().map(|l| l.interval()),
            self.course.predicted(),
        ) {
            (Some((lo, hi)), Some(p)) => {
                format!("  rho in [{lo:.2}, {hi:.2}] pred {p:.2}")
            }
            _ => String::new(),
        };
        let hb = self
            .sess
            .state
            .heartbeat_at
            .map_or(0.0, |h| h.elapsed().as_secs_f64());
        let rtt = self.sess.round_trip().map_or("-".into(), |d| {
            format!("{:.0} ms", d.as_secs_f64() * 1000.0)
        });
        let line = format!(
            "flying t={t:5.1}/{:.0} s  pos ({:5.2}, {:5.2}, {:4.2})  err {err:.2} m{rob}{ops}  next {next}  tools {tools}  link rtt {rtt}  hb {hb:.1} s ago",
            self.course.mission().timing.horizon, p.x, p.y, p.z
        );
        self.sess.console.status(&line);
    }

    /// Stops the stream and fills in the report's numbers.
    async fn finish(&mut self, report: &mut FlightReport) {
        self.setpoints.stop().await;
        let rate = self.sess.settings.rate;
        if let Some(j) = self
            .setpoints
            .with_stats(|st| Jitter::of(&st.periods, st.sent, rate))
        {
            report.jitter = j;
        }
        if !self.trace.flown.is_empty() {
            report.flown = self.trace.flown.score(self.course.mission()).ok();
            if !self.trace.flown.covers(self.course.mission()) {
                report.partial = self.trace.flown.score_prefix(self.course.mission()).ok();
            }
        }
        if let Some(live) = self.course.live() {
            let (lo, hi) = live.interval();
            report.monitor = Some((lo, hi, live.min_predicted));
        }
        let first: Vec<(u64, Instant)> = self
            .setpoints
            .with_stats(|s| s.first_sent.clone())
            .unwrap_or_default();
        for r in self.replanning.records() {
            let wire = r.version.and_then(|v| first.iter().find(|(x, _)| *x == v));
            let line = match wire {
                Some((_, at)) => {
                    let ms = at.saturating_duration_since(r.at).as_secs_f64() * 1000.0;
                    if r.cause != Cause::LinkBack {
                        report.replan_latency_ms.push(ms);
                    }
                    format!(
                        "at {:.2} s, {}: {}; on the wire {ms:.0} ms after the trigger",
                        r.t, r.cause, r.outcome
                    )
                }
                None => format!("at {:.2} s, {}: {}", r.t, r.cause, r.outcome),
            };
            report.replans.push(line);
        }
        report.replan_tally = tally(self.replanning.records());
        report.triggers = self.replanning.triggers();
        report.join_max = self
            .setpoints
            .with_stats(|s| s.join_max)
            .filter(|j| j.0 > 0.0);
        report.mission = self.course.mission().clone();
        report.round_trips = self.sess.timesync.lock().ok().and_then(|t| t.summary());
        report.tracking = self.trace.tracking.summary();
        self.sess.console.finish();
    }
}

/// How many of `records` came to each verdict, in the order first seen: "2 taken, 1 kept".
fn tally(records: &[ReplanRecord]) -> String {
    let mut counts: Vec<(String, usize)> = Vec::new();
    for r in records {
        let v = r.verdict.to_string();
        match counts.iter_mut().find(|(k, _)| *k == v) {
            Some((_, n)) => *n += 1,
            None => counts.push((v, 1)),
        }
    }
    counts
        .iter()
        .map(|(k, n)| format!("{n} {k}"))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{AutopilotConfig, Personality, SimSettings};
    use crate::traj::{Plan, ReplanFrom};

    #[test]
    fn the_summary_counts_replans_by_verdict() {
        use super::super::replanning::Verdict;
        let r = |verdict: Verdict| ReplanRecord {
            t: 1.0,
            cause: Cause::LinkBack,
            at: Instant::now(),
            version: None,
            verdict,
            outcome: String::new(),
        };
        let taken = || Verdict::Taken {
            at: 10,
            late: None,
            best_effort: false,
        };
        let records = [
            r(taken()),
            r(Verdict::Kept(super::super::replanning::Keep::Failed(
                "x".into(),
            ))),
            r(taken()),
        ];
        assert_eq!(tally(&records), "2 taken, 1 kept");
        assert_eq!(tally(&[]), "");
    }

    fn panicking(
        _: &Mission,
        _: &ReplanFrom,
        _: Option<&Plan>,
        _: &traj::TrajSettings,
    ) -> Result<Plan, traj::PlanError> {
        panic!("a bug in the planner")
    }

    /// The mock-up flown against a PX4 sim on loopback at 5x whose link is cut over sim
    /// seconds `blackout`, with `replanner`; `tune` adjusts the flight's settings. The report
    /// and the sim's account of the vehicle.
    async fn fly_through_a_blackout(
        blackout: [f64; 2],
        source: PlanSource,
        tune: impl FnOnce(&mut FlySettings),
        replanner: Replanner,
    ) -> (FlightReport, crate::sim::SimReport) {
        let m = crate::mission::load(std::path::Path::new("missions/mockup.toml")).unwrap();
        let mut ap = AutopilotConfig::new(Personality::Px4);
        ap.scenario.blackout = Some(blackout);
        let mut settings = SimSettings::new(ap);
        settings.speed = 5.0;
        let sim = crate::sim::Sim::on_loopback(settings).unwrap();
        let at = sim.udp_addr().unwrap();
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let vehicle = tokio::spawn(sim.run(async {
            let _ = stopped.await;
        }));
        let mut s = FlySettings::new(crate::link::Address::UdpOut(at));
        s.quiet = true;
        tune(&mut s);
        let r = fly_with(&m, source, s, CancellationToken::new(), replanner).await;
        let _ = stop.send(());
        (r, vehicle.await.unwrap().unwrap())
    }

    /// A panic in the replan after a lost link ends in the safe action, not in a vehicle
    /// left to its failsafe.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_panic_in_a_replan_ends_in_the_safe_action() {
        let (r, seen) =
            fly_through_a_blackout([15.5, 19.0], PlanSource::Compute, |_| {}, panicking).await;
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

    /// A link lost and back on the way to the start: the flight goes on to the start and
    /// flies the whole mission (it used to end there as if complete, and land).
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_link_lost_before_mission_time_0_flies_on_to_the_start() {
        let m = crate::mission::load(std::path::Path::new("missions/mockup.toml")).unwrap();
        let plan = traj::plan(&m, &traj::TrajSettings::default()).unwrap();
        // The slow transit runs from about 5.5 s to 13.5 s of sim time.
        let source = PlanSource::Given(Box::new(plan));
        let slow = |s: &mut FlySettings| s.transit_speed = 0.01;
        let (r, seen) = fly_through_a_blackout([7.0, 10.0], source, slow, traj::replan).await;
        let said = r.events.join("\n");
        assert!(said.contains("link lost before mission time 0"), "{said}");
        assert!(
            said.contains("link back before mission time 0: on to the start"),
            "{said}"
        );
        assert_eq!(r.outcome, Outcome::Completed, "{r}");
        // The whole mission was flown after the loss, not skipped.
        assert!(r.flown.is_some() && r.partial.is_none(), "{r}");
        assert!(r.satisfied(), "{r}");
        assert!(r.replans.is_empty(), "{r}");
        assert!(seen.on_ground && !seen.armed);
    }
}
