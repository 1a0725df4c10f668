//! Resuming after a lost link came back: a replan from where the vehicle is, over what is
//! left of the mission, flown on from the next sample.
//!
//! Mission time stopped at the loss; the rest is planned from the vehicle's fresh position and
//! velocity, with the operators the monitor saw served and the tools on board. The resumed
//! plan counts as a replan in the summary ("the link came back"), without a latency (nothing
//! flew meanwhile).

use super::course::Course;
use super::replanning::{Cause, ReplanRecord, Replanning, Verdict};
use super::report::FlightReport;
use super::session::Session;
use super::setpoints::Setpoints;
use super::stream::Reference;
use super::takeoff::{prestream, switch_mode};
use super::FlightError;
use crate::coord::Enu;
use crate::link::Mode;
use crate::traj::{PlanError, ReplanFrom};
use std::sync::Arc;
use std::time::Instant;

/// Why the flight could not resume.
#[derive(Debug, thiserror::Error)]
pub enum ResumeError {
    /// The vehicle's position is not known in the mission frame.
    #[error("no position")]
    NoPosition,
    /// There was no plan to resume.
    #[error("no plan")]
    NoPlan,
    /// Nothing was left to do.
    #[error("the mission's tasks were done when the link was lost")]
    TasksDone,
    /// The planner failed.
    #[error("the replan after the link loss failed: {0}")]
    Replan(#[source] PlanError),
    /// The planner's task failed (it panicked).
    #[error("the replan after the link loss failed: {0}")]
    ReplanTask(#[source] tokio::task::JoinError),
    /// The rest cannot be satisfied from where the vehicle is, and the flight does not keep
    /// serving.
    #[error(
        "the rest of the mission cannot be satisfied from ({:.2}, {:.2}, {:.2}) at {t:.2} s: replanned rho = {rho:.4}{}",
        from.x, from.y, from.z, weakest.as_ref().map(|w| format!(" ({w})")).unwrap_or_default()
    )]
    Unsatisfiable {
        /// Where the vehicle is, mission frame.
        from: Enu,
        /// Mission time of the loss, s.
        t: f64,
        /// The replan's robustness.
        rho: f64,
        /// The replan's weakest part, described.
        weakest: Option<String>,
    },
    /// The pre-stream or the switch back to the companion's mode failed.
    #[error("{0}")]
    Flight(#[from] FlightError),
}

/// Replans from where the vehicle is at mission time `t` (the loss) and flies on: the new
/// plan starts at the next sample, mission time 0 moves so that it is now, and the stream
/// holds for the pre-stream time before the switch back to the companion's mode.
///
/// # Errors
/// Nothing to resume from, a replan that fails or cannot satisfy the rest (unless the flight
/// keeps serving), a pre-stream or mode switch that fails.
pub(super) async fn resume(
    t: f64,
    sess: &mut Session,
    course: &mut Course,
    setpoints: &Setpoints,
    replanning: &mut Replanning,
    report: &mut FlightReport,
) -> Result<(), ResumeError> {
    let dt = course.mission().timing.sample_time;
    let k0 = ((t / dt).ceil() as usize).min(course.mission().timing.n.saturating_sub(1));
    let (p, v) = course.here(&sess.state).ok_or(ResumeError::NoPosition)?;
    let track = course.track().cloned().ok_or(ResumeError::NoPlan)?;
    let (served, tools) = course.progress(k0);
    if served.iter().all(|s| *s) && track.next_task(k0).is_none() {
        return Err(ResumeError::TasksDone);
    }
    let from = ReplanFrom {
        sample: k0,
        position: p,
        velocity: v,
        served: served.clone(),
        tools,
    };
    let (m, ts, prev) = (
        course.mission().clone(),
        sess.settings.traj.clone(),
        course.plan().cloned(),
    );
    let replan = replanning.replanner();
    let started = Instant::now();
    let got = tokio::task::spawn_blocking(move || {
        super::replanning::in_background(move || replan(&m, &from, prev.as_ref(), &ts))
    })
    .await;
    let ms = started.elapsed().as_secs_f64() * 1000.0;
    let plan = match got {
        Ok(Ok(p)) => p,
        Ok(Err(e)) => return Err(ResumeError::Replan(e)),
        Err(e) => return Err(ResumeError::ReplanTask(e)),
    };
    let keep_serving = sess.settings.if_unsatisfiable.is_none() && plan.score.safety > 0.0;
    if plan.score.rho <= 0.0 && keep_serving {
        let why = format!(
            "the replan after the link loss has rho = {:.4}",
            plan.score.rho
        );
        replanning.keep_serving(&mut sess.console, &why);
    }
    if plan.score.rho <= 0.0 && !keep_serving {
        return Err(ResumeError::Unsatisfiable {
            from: p,
            t,
            rho: plan.score.rho,
            weakest: plan.weakest.clone(),
        });
    }
    let mut track = track;
    track.splice(course.mission(), k0, &served, &plan);
    let note = format!(
        "after the link loss at {t:.2} s: resumed at mission time {:.2} s from ({:.2}, {:.2}, {:.2}), rest rho {:.4}, planned in {ms:.0} ms",
        k0 as f64 * dt, p.x, p.y, p.z, plan.score.rho
    );
    sess.console.event(&format!("replan {note}"));
    replanning.record(ReplanRecord {
        t,
        cause: Cause::LinkBack,
        at: started,
        version: Some(replanning.version() + 1),
        verdict: Verdict::Taken {
            at: k0,
            late: None,
            best_effort: plan.score.rho <= 0.0,
        },
        outcome: note,
    });
    prestream(sess, course, setpoints).await?;
    switch_mode(sess, setpoints, Mode::External, report).await?;
    course.restart_clock(sess.now() - k0 as f64 * dt);
    let version = replanning.advance_version();
    let reason = Cause::LinkBack.to_string();
    course.adopt(
        track.clone(),
        plan,
        version,
        &reason,
        &sess.settings.log,
        &sess.settings.traj,
    );
    setpoints.fly(Reference::Plan {
        track: Arc::new(track),
        t0: course.t0(),
        join: None,
        version,
    });
    Ok(())
}

/// Back to the companion's mode after a link loss before mission time 0: nothing of the plan
/// was flown, so nothing is replanned; the stream holds where the vehicle is for the
/// pre-stream time, then the switch, and the transit to the start follows.
///
/// # Errors
/// A pre-stream or mode switch that fails.
pub(super) async fn resume_transit(
    sess: &mut Session,
    course: &Course,
    setpoints: &Setpoints,
    report: &mut FlightReport,
) -> Result<(), ResumeError> {
    prestream(sess, course, setpoints).await?;
    switch_mode(sess, setpoints, Mode::External, report).await?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unsatisfiable_rest_says_where_from_and_why() {
        let e = ResumeError::Unsatisfiable {
            from: Enu::new(1.0, -2.5, 1.234),
            t: 17.5,
            rho: -0.1234,
            weakest: Some("handover ho1".into()),
        };
        assert_eq!(
            e.to_string(),
            "the rest of the mission cannot be satisfied from (1.00, -2.50, 1.23) at 17.50 s: replanned rho = -0.1234 (handover ho1)"
        );
        assert_eq!(
            ResumeError::TasksDone.to_string(),
            "the mission's tasks were done when the link was lost"
        );
    }
}
