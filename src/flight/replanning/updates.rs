//! Site updates in flight: an operator who moved, an obstacle that changed, given at mission
//! times (`--updates FILE`) or as JSON lines on a local UDP port (`--updates-port`).
//!
//! An update changes the course's mission, retargets the track and the monitor to it, and
//! starts a replan (or waits for the one running). A malformed line or an update the mission
//! refuses is said and dropped; the flight flies on.

use super::verdict::Cause;
use super::Replanning;
use crate::flight::course::Course;
use crate::flight::session::Session;
use crate::flightlog::records::SiteUpdate;
use crate::flightlog::Record;
use crate::mission::Update;
use crate::monitor::TaskState;
use tokio::net::UdpSocket;
use tokio::sync::mpsc;
use tokio_util::sync::CancellationToken;

/// Site updates from a UDP port: each datagram holds one or more JSON lines. Ends when the
/// flight stops listening or `cancel` fires. A full queue drops the line (the flight is
/// busy; a later update supersedes it).
pub(in crate::flight) async fn updates_task(
    sock: UdpSocket,
    tx: mpsc::Sender<String>,
    cancel: CancellationToken,
) {
    let mut buf = vec![0u8; 65_536];
    loop {
        let got = tokio::select! {
            got = sock.recv(&mut buf) => got,
            () = cancel.cancelled() => return,
            () = tx.closed() => return,
        };
        let Ok(n) = got else {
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
    }
}

impl Replanning {
    /// Site updates due at mission time `t` (timed, and from the updates port).
    pub(in crate::flight) fn poll_updates(
        &mut self,
        t: f64,
        sess: &mut Session,
        course: &mut Course,
    ) {
        while self.updates.front().is_some_and(|(at, _)| *at <= t) {
            let (_, u) = self.updates.pop_front().expect("checked non-empty");
            self.apply_update(u, t, sess, course);
        }
        let mut lines = Vec::new();
        if let Some(rx) = self.updates_rx.as_mut() {
            while let Ok(l) = rx.try_recv() {
                lines.push(l);
            }
        }
        for line in lines {
            match Update::parse(&line) {
                Ok((_, u)) => self.apply_update(u, t, sess, course),
                Err(e) => sess
                    .console
                    .warn(&format!("update rejected: {e}: {}", line.trim())),
            }
        }
    }

    /// Applies site update `u` at mission time `t` and replans for it (a fleet's operator
    /// handed over comes this way too).
    pub(in crate::flight) fn apply_update(
        &mut self,
        u: Update,
        t: f64,
        sess: &mut Session,
        course: &mut Course,
    ) {
        let what = u.describe();
        let m2 = match course.mission().apply(&u) {
            Ok(m2) => m2,
            Err(e) => {
                sess.console.warn(&format!("update rejected ({what}): {e}"));
                return;
            }
        };
        if let (Update::Operator { name, .. }, Some(live)) = (&u, course.live()) {
            let q = course
                .mission()
                .operators
                .iter()
                .position(|o| o.name == *name);
            let st = live.status();
            if q.is_some_and(|q| st.operators[q] == TaskState::Served) {
                sess.console
                    .event(&format!("at {t:.2} s: {what}: served already; noted"));
                return;
            }
        }
        if let Update::Serve { name } = &u {
            let before = course.mission().clone();
            let trial = self.on_trial.get_or_insert_with(|| (Vec::new(), before));
            trial.0.push(name.clone());
        }
        sess.console.event(&format!("at {t:.2} s: {what}"));
        sess.settings.log.record(Record::Update(
            SiteUpdate {
                t,
                what: what.clone(),
                line: u.to_line(),
            },
            Box::new(m2.clone()),
        ));
        course.change_site(m2);
        // The prediction now is that of the current plan on the changed site.
        let recovery = sess.settings.monitor.recovery;
        course.predict(self.version, recovery);
        let cause = Cause::SiteUpdate(what);
        if self.pending.is_some() {
            self.retrigger = Some(cause);
        } else {
            self.start_replan(cause, t, sess, course);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn the_updates_port_forwards_each_line_and_ends_when_cancelled() {
        let sock = UdpSocket::bind("127.0.0.1:0").await.unwrap();
        let at = sock.local_addr().unwrap();
        let (tx, mut rx) = mpsc::channel(8);
        let cancel = CancellationToken::new();
        let task = tokio::spawn(updates_task(sock, tx, cancel.clone()));
        let out = UdpSocket::bind("127.0.0.1:0").await.unwrap();
        out.send_to(b"{\"a\": 1}\n\n{\"b\": 2}\n", at)
            .await
            .unwrap();
        let wait = std::time::Duration::from_secs(5);
        let first = tokio::time::timeout(wait, rx.recv()).await.unwrap();
        let second = tokio::time::timeout(wait, rx.recv()).await.unwrap();
        assert_eq!(first.as_deref(), Some("{\"a\": 1}"));
        assert_eq!(second.as_deref(), Some("{\"b\": 2}"));
        cancel.cancel();
        tokio::time::timeout(wait, task).await.unwrap().unwrap();
    }
}
