//! The setpoint stream as the executor holds it: the reference the stream task flies (a
//! `watch` it reads at every setpoint), the statistics it keeps, its stop signal and the task
//! itself.
//!
//! Owns the stream's task from its start to its end. Refuses to own what goes on the wire at
//! each period (`stream.rs`) and when the stream may stop: only [`stop`](Setpoints::stop),
//! called once the vehicle is safe, ends it.

use super::course::Course;
use super::session::Session;
use super::state::VehicleState;
use super::stream::{self, Reference, StreamConfig, StreamStats};
use super::supervise::{panic_message, PanicPoint};
use crate::coord::yaw_ned_to_enu;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::watch;
use tokio::task::JoinHandle;

/// The vehicle's heading, ENU yaw (0 before it reports one).
pub(super) fn heading(st: &VehicleState) -> f64 {
    st.yaw.map_or(0.0, yaw_ned_to_enu)
}

/// The executor's handle on the setpoint stream.
pub(super) struct Setpoints {
    reference: watch::Sender<Reference>,
    stats: Arc<Mutex<StreamStats>>,
    stop: watch::Sender<bool>,
    task: Option<JoinHandle<()>>,
}

impl Setpoints {
    /// No stream yet; the reference is off.
    pub(super) fn new() -> Self {
        let (reference, _) = watch::channel(Reference::Off);
        let (stop, _) = watch::channel(false);
        Setpoints {
            reference,
            stats: Arc::new(Mutex::new(StreamStats::default())),
            stop,
            task: None,
        }
    }

    /// From now on the stream flies `r`.
    pub(super) fn fly(&self, r: Reference) {
        self.reference.send_replace(r);
    }

    /// Autopilot time at which the current stream started (`None` while off).
    pub(super) fn since(&self) -> Option<f64> {
        self.stats.lock().ok().and_then(|s| s.since)
    }

    /// The first setpoint that fell outside the workspace, described.
    pub(super) fn violation(&self) -> Option<String> {
        self.stats.lock().ok().and_then(|s| s.violation.clone())
    }

    /// `f` of the stream's statistics (`None` when a panic poisoned them).
    pub(super) fn with_stats<R>(&self, f: impl FnOnce(&StreamStats) -> R) -> Option<R> {
        self.stats.lock().ok().map(|s| f(&s))
    }

    /// The heading to hold: the last setpoint's, else the vehicle's own.
    pub(super) fn hold_yaw(&self, st: &VehicleState) -> f64 {
        self.stats
            .lock()
            .ok()
            .and_then(|s| s.last)
            .map_or(heading(st), |l| l.1)
    }

    /// Starts the stream task for `course` (nothing before the course is anchored).
    pub(super) fn start(&mut self, sess: &Session, course: &Course) {
        let Some(anchor) = course.anchor().cloned() else {
            return;
        };
        let c = StreamConfig {
            rate: sess.settings.rate,
            anchor,
            workspace: course.mission().workspace,
            mask: sess.ap.full_setpoint_mask(),
            target: (sess.state.system, 1),
            log: sess.settings.log.clone(),
            inject_panic: sess
                .settings
                .inject_panic
                .filter(|i| i.point == PanicPoint::Stream)
                .map(|i| i.at),
        };
        let task = stream::run(
            c,
            self.reference.subscribe(),
            sess.clock.clone(),
            sess.sender(),
            self.stats.clone(),
            self.stop.subscribe(),
            heading(&sess.state),
        );
        self.task = Some(tokio::spawn(task));
    }

    /// Starts a new stream when the current one has ended unasked (it panicked).
    pub(super) async fn restart_if_dead(&mut self, sess: &Session, course: &Course) {
        let dead = self.task.as_ref().is_some_and(|h| h.is_finished());
        if !dead {
            return;
        }
        if let Some(h) = self.task.take() {
            let _ = h.await;
        }
        if self.stats.is_poisoned() {
            self.stats = Arc::new(Mutex::new(StreamStats::default()));
        }
        self.start(sess, course);
    }

    /// The panic of a stream that ended unasked, once.
    pub(super) async fn panicked(&mut self) -> Option<String> {
        if !self.task.as_ref().is_some_and(|h| h.is_finished()) || *self.stop.borrow() {
            return None;
        }
        let h = self.task.take()?;
        Some(match h.await {
            Err(e) if e.is_panic() => format!(
                "the setpoint stream panicked: {}",
                panic_message(e.into_panic().as_ref())
            ),
            _ => "the setpoint stream stopped".into(),
        })
    }

    /// Stops the stream and waits for its task (a second at most). Only once the vehicle is
    /// safe: the setpoints are what keeps PX4's offboard-loss failsafe from acting.
    pub(super) async fn stop(&mut self) {
        self.stop.send_replace(true);
        if let Some(t) = self.task.take() {
            let _ = tokio::time::timeout(Duration::from_secs(1), t).await;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn before_a_stream_there_is_nothing_to_stop_or_report() {
        let mut s = Setpoints::new();
        assert!(s.since().is_none() && s.violation().is_none());
        assert!(s.panicked().await.is_none());
        s.stop().await;
        assert_eq!(s.with_stats(|st| st.sent), Some(0));
        assert_eq!(s.hold_yaw(&VehicleState::new(1)), 0.0);
    }
}
