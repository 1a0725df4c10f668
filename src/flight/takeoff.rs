//! Take-off: from armed on the ground to hovering at the start under the companion's
//! setpoints, in the adapter's steps (PX4: arm, take off, climb, pre-stream, OFFBOARD;
//! ArduPilot: GUIDED, arm, take off, climb), then the transit to the start.
//!
//! Every step waits until the vehicle shows it (the heartbeat's mode and arming, the climb),
//! never trusting an ACK alone; a climb that stalls ends the wait before its bound.

use super::course::Course;
use super::report::FlightReport;
use super::session::{altitude, Progress, Session};
use super::setpoints::{heading, Setpoints};
use super::state::{mode_name, VehicleState};
use super::stream::Reference;
use super::track::Line;
use super::FlightError;
use crate::autopilot::{self, Step};
use crate::coord::Enu;
use crate::link::Mode;

/// The longest a healthy vehicle takes from an accepted takeoff to 0.1 m up, autopilot
/// seconds: ArduCopter's spool-up takes 2.8–3.4 s (4.7 SITL), PX4 SIH none; 15 s is past
/// anything healthy, and a stall (no climb for 5 s once it started) ends the wait sooner.
const TAKEOFF_BOUND: f64 = 15.0;

/// No 5 cm of climb for this long, autopilot seconds, is a stalled climb (both stacks climb
/// at 0.5–1 m/s once airborne).
const CLIMB_STALL: f64 = 5.0;

/// The adapter's steps from armed on the ground to hovering under our setpoints.
///
/// # Errors
/// A step refused, unanswered or timed out, or an interruption (Ctrl-C, the link).
pub(super) async fn take_off(
    sess: &mut Session,
    course: &Course,
    setpoints: &Setpoints,
    report: &mut FlightReport,
) -> Result<(), FlightError> {
    let climb_to = course.m.vehicle.start.z;
    let steps: Vec<Step> = sess.ap.takeoff_steps().to_vec();
    for step in steps {
        match step {
            Step::Arm => {
                // Armed shows in the heartbeat (1 Hz): 5 s rides out four lost in a row.
                sess.command_shown(autopilot::arm(true), "arming", 5.0, |s| s.armed)
                    .await?;
                sess.console.event("armed");
            }
            Step::Mode(mode) => switch_mode(sess, setpoints, mode, report).await?,
            Step::Takeoff => {
                let (at, _) = course.here(&sess.state).unwrap_or_default();
                let home = sess.state.home.map_or(0.0, |h| h.geo.alt);
                let climb = climb_to - at.z;
                sess.console
                    .event(&format!("taking off to {climb_to:.2} m"));
                let c = sess.ap.takeoff(climb, home);
                match sess.command(c, "the takeoff").await {
                    // Unanswered but perhaps taken: the climb will tell.
                    Ok(()) | Err(FlightError::NoAck { .. }) => {}
                    Err(e) => return Err(e),
                }
                // Shown by the climb: 0.1 m up (or PX4's takeoff mode). ArduCopter
                // spools its motors up first: its first 5 cm of climb come 2.8–3.4 s
                // after the takeoff is accepted (4.7 SITL); PX4 SIH climbs at once.
                let alt = altitude(course.anchor.clone());
                let up = |s: &VehicleState| {
                    s.mode == Some(Mode::Takeoff) || alt(s).is_some_and(|z| z > at.z + 0.1)
                };
                sess.wait_progress(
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
                let alt = altitude(course.anchor.clone());
                let secs = climb_to / 0.3 + 15.0;
                sess.wait_progress(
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
            Step::Prestream => prestream(sess, course, setpoints).await?,
        }
    }
    let live =
        sess.state.armed && sess.state.mode == Some(Mode::External) && setpoints.since().is_some();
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
///
/// # Errors
/// The stream did not start within five seconds past the pre-stream time, or an interruption.
pub(super) async fn prestream(
    sess: &mut Session,
    course: &Course,
    setpoints: &Setpoints,
) -> Result<(), FlightError> {
    let (p, _) = course.here(&sess.state).unwrap_or_default();
    setpoints.fly(Reference::Hold {
        p,
        yaw: heading(&sess.state),
    });
    let need = sess.s.prestream;
    let started = sess.now();
    loop {
        sess.step().await?;
        let now = sess.now();
        let since = setpoints.since();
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

/// Switches mode and waits until the heartbeat shows it (never trusting the ACK alone). A
/// switch to the companion's mode records how long setpoints had streamed before it.
///
/// # Errors
/// The switch refused, unanswered or not shown, or an interruption.
pub(super) async fn switch_mode(
    sess: &mut Session,
    setpoints: &Setpoints,
    mode: Mode,
    report: &mut FlightReport,
) -> Result<(), FlightError> {
    let name = mode_name(&*sess.ap, Some(mode));
    let streamed = {
        let now = sess.now();
        setpoints.since().map(|t| now - t)
    };
    let c = sess.ap.set_mode(mode);
    sess.command_shown(c, &format!("the switch to {name}"), 3.0, move |s| {
        s.mode == Some(mode)
    })
    .await?;
    if mode == Mode::External {
        if let Some(t) = streamed {
            report.prestreamed.push(t);
            sess.console
                .event(&format!("{name} after {t:.2} s of setpoints"));
        } else {
            sess.console
                .event(&format!("{name} (setpoints follow once airborne)"));
        }
    }
    Ok(())
}

/// From the takeoff point to the start, where mission time 0 begins: a straight transit at
/// the transit speed, then a hold until the vehicle settles (or 10 s).
///
/// # Errors
/// An interruption (Ctrl-C, the link); a vehicle that does not settle is only warned of.
pub(super) async fn fly_to_start(
    sess: &mut Session,
    course: &Course,
    setpoints: &Setpoints,
) -> Result<(), FlightError> {
    let start = course.m.vehicle.start;
    let (here, _) = course.here(&sess.state).unwrap_or((start, Enu::default()));
    let v = &course.m.vehicle;
    if (here - start).norm() > 0.05 {
        let line = Line {
            from: here,
            to: start,
            vmax: sess
                .s
                .transit_speed
                .min(v.max_velocity[0])
                .min(v.max_velocity[1]),
            amax: 0.5f64.min(v.max_acceleration[0]).min(v.max_acceleration[1]),
        };
        sess.console.event(&format!(
            "to the start: {:.2} m in {:.1} s",
            (here - start).norm(),
            line.duration()
        ));
        let t = sess.now();
        setpoints.fly(Reference::Transit { line, start: t });
        sess.pass(line.duration()).await?;
    }
    let yaw = setpoints.hold_yaw(&sess.state);
    setpoints.fly(Reference::Hold { p: start, yaw });
    // The preparation placed the mission before anything flew; without a placement there is
    // nothing to settle against (and no stream: the hold above is not flown).
    let Some(a) = course.anchor.clone() else {
        return Ok(());
    };
    let settled = sess
        .wait("the vehicle to settle at the start", 10.0, move |s| {
            s.position.is_some_and(|p| {
                (a.to_mission(p.p) - start).norm() < 0.15 && p.v.to_enu().norm() < 0.15
            })
        })
        .await;
    match settled {
        Ok(()) => Ok(()),
        Err(FlightError::Timeout { .. }) => {
            sess.console
                .warn("the vehicle did not settle within 0.15 m of the start; starting anyway");
            Ok(())
        }
        Err(e) => Err(e),
    }
}
