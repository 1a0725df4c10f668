//! A lost link in flight: no heartbeat for the link timeout.
//!
//! The mission clock stops at the last position heard and the setpoints stop (PX4's
//! offboard-loss failsafe acts, ArduPilot keeps its last target). The companion waits for
//! the link, in wall time, up to the return timeout; Ctrl-C or an impossible report meanwhile
//! only marks the flight for the safe state once the link is back. When it is back: hold
//! first (PX4 would re-enter OFFBOARD by itself as soon as setpoints flow), a fresh position,
//! then resume (`resume.rs`) or end with `--on-abort`.

use super::clock::seconds;
use super::course::Course;
use super::replanning::Replanning;
use super::report::FlightReport;
use super::resume::{resume, resume_transit};
use super::session::Session;
use super::setpoints::Setpoints;
use super::stop::{Recovery, Stop};
use super::stream::Reference;
use super::{FlightError, Interrupt, SafeAction};
use crate::flightlog::records::said::{LINK_BACK, LINK_LOST};
use crate::link::Mode;
use std::time::Instant;

/// What an interrupted mission does: Ctrl-C aborts, a lost link pauses and recovers
/// ([`Recovery::Resumed`] when the flight flies on), a closed link is final.
pub(super) async fn interrupted(
    e: FlightError,
    sess: &mut Session,
    course: &mut Course,
    setpoints: &Setpoints,
    replanning: &mut Replanning,
    report: &mut FlightReport,
) -> Recovery {
    let stop = match e {
        FlightError::Interrupted(Interrupt::Cancelled) => {
            Stop::aborted(sess.settings.on_abort, "interrupted (Ctrl-C)")
        }
        FlightError::Interrupted(Interrupt::LinkLost) => {
            match link_lost(sess, course, setpoints, replanning, report).await {
                Ok(()) => return Recovery::Resumed,
                Err(stop) => stop,
            }
        }
        FlightError::Interrupted(Interrupt::Closed(why)) => Stop::link_gone(why.to_string()),
        other => Stop::aborted(sess.settings.on_abort, other.to_string()),
    };
    Recovery::Ended(stop)
}

/// A lost link: stop the clock and the stream; when it is back, hold, re-read, and resume by
/// replanning from where the vehicle is (`Ok`), or end (`Err`, how).
async fn link_lost(
    sess: &mut Session,
    course: &mut Course,
    setpoints: &Setpoints,
    replanning: &mut Replanning,
    report: &mut FlightReport,
) -> Result<(), Stop> {
    // The mission clock stops at the last position heard: what the vehicle last did.
    let lost_at = sess.state.position.map_or_else(|| sess.now(), |p| p.boot);
    let t_loss = (lost_at - course.t0()).max(0.0);
    // The warning starts with LINK_LOST and the time, which the log's review reads back.
    let (lost, when) = if course.started() {
        (
            format!("{LINK_LOST}{t_loss:.2} s"),
            format!("at mission time {t_loss:.2} s"),
        )
    } else {
        (
            "link lost before mission time 0".to_string(),
            "before mission time 0".to_string(),
        )
    };
    setpoints.fly(Reference::Off);
    let failsafe = if sess.ap.fails_safe_on_stream_loss() {
        "the autopilot's offboard-loss failsafe acts (COM_OBL_RC_ACT)"
    } else {
        "the autopilot keeps its last target"
    };
    sess.console.warn(&format!(
        "{lost} (no heartbeat for {} s): the mission clock and the setpoints stop; {failsafe}",
        sess.settings.link_timeout
    ));
    // Wait for the link to return (wall time: the autopilot's clock is not visible).
    sess.link_down_ok = true;
    let wait = seconds(sess.settings.link_return_timeout);
    let deadline = Instant::now() + sess.wall(sess.settings.link_return_timeout).max(wait / 10);
    let mut cancelled = false;
    while !sess.link_up() {
        if Instant::now() > deadline {
            sess.link_down_ok = false;
            let why = format!(
                "the link did not come back within {} s",
                sess.settings.link_return_timeout
            );
            return Err(Stop::link_gone(why));
        }
        match sess.step().await {
            Err(FlightError::Interrupted(Interrupt::Cancelled)) => {
                if !cancelled {
                    sess.console.warn("Ctrl-C: the link is down; the companion will make the vehicle safe when it is back");
                }
                cancelled = true;
                sess.safe_mode = true;
            }
            Err(FlightError::Interrupted(Interrupt::Closed(why))) => {
                return Err(Stop::LinkGone {
                    state: why.to_string(),
                    why: why.to_string(),
                })
            }
            Err(FlightError::Interrupted(Interrupt::Fault(why))) => {
                // No resume from an estimate that cannot be trusted: safe when back.
                sess.console.warn(&format!(
                    "the vehicle reported {why} while the link was down; the companion will make it safe when it is back"
                ));
                cancelled = true;
                sess.safe_mode = true;
            }
            _ => {}
        }
    }
    sess.link_down_ok = false;
    sess.console.event(LINK_BACK);
    // PX4 would re-enter OFFBOARD by itself as soon as setpoints flow: hold first.
    let hold = sess.ap.safe_action(SafeAction::Hold);
    let held = sess
        .command_shown(hold, "hold", 3.0, |s| s.mode == Some(Mode::Hold))
        .await;
    if let Err(e) = held {
        return Err(Stop::aborted(
            sess.settings.on_abort,
            format!("after the link loss: {e}"),
        ));
    }
    // Re-read the vehicle: a position newer than the loss.
    let since = lost_at;
    if let Err(e) = sess
        .wait("a fresh position after the link loss", 3.0, move |s| {
            s.position.is_some_and(|p| p.boot > since)
        })
        .await
    {
        return Err(Stop::aborted(
            sess.settings.on_abort,
            format!("after the link loss: {e}"),
        ));
    }
    if cancelled || sess.cancelled() {
        return Err(Stop::aborted(
            sess.settings.on_abort,
            "interrupted (Ctrl-C) during a link loss",
        ));
    }
    if !sess.settings.resume {
        return Err(Stop::aborted(
            sess.settings.on_abort,
            format!("the link was lost {when}"),
        ));
    }
    if !course.started() {
        // Nothing of the mission was flown: the flight goes on to the start.
        sess.console
            .event("link back before mission time 0: on to the start");
        return resume_transit(sess, course, setpoints, report)
            .await
            .map_err(|why| Stop::aborted(sess.settings.on_abort, why.to_string()));
    }
    resume(t_loss, sess, course, setpoints, replanning, report)
        .await
        .map_err(|why| Stop::aborted(sess.settings.on_abort, why.to_string()))
}
