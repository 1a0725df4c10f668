//! Take-off: from armed on the ground to hovering at the start under the companion's
//! setpoints, in the adapter's steps (PX4: arm, take off, climb, pre-stream, OFFBOARD;
//! ArduPilot: GUIDED, arm, take off, climb), then the transit to the start.
//!
//! Every step waits until the vehicle shows it (the heartbeat's mode and arming, the climb),
//! never trusting an ACK alone; a climb that stalls ends the wait before its bound.

use super::course::{Course, Placed};
use super::report::{FlightReport, GroundDrift, Takeoff};
use super::session::{altitude, Progress, Session};
use super::setpoints::{heading, Setpoints};
use super::state::{mode_name, VehicleState};
use super::stream::Reference;
use super::track::Line;
use super::FlightError;
use crate::autopilot::telemetry::Landed;
use crate::autopilot::{self, Step, TakeoffDone};
use crate::coord::{Enu, Ned};
use crate::link::Mode;
use std::sync::atomic::{AtomicBool, Ordering};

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
    let climb_to = course.mission().vehicle.start.z;
    let steps: Vec<Step> = sess.ap.takeoff_steps().to_vec();
    // Where the take-off began (mission frame), the climb asked and when.
    let mut began: Option<(Enu, f64, f64)> = None;
    for step in steps {
        match step {
            Step::Arm => {
                // Armed shows in the heartbeat (1 Hz): 5 s rides out four lost in a row.
                sess.command_shown(autopilot::arm(true), "arming", 5.0, |s| s.armed)
                    .await?;
                sess.console.event("armed");
                // Still on the ground, and the state fresh from the wait (planning took
                // the time before it without reading the link).
                report.ground_drift = ground_drift(sess, course);
                if let Some(d) = report.ground_drift.filter(|d| d.worst() > DRIFT_WARN) {
                    sess.console.warn(&d.to_string());
                }
            }
            Step::Mode(mode) => switch_mode(sess, setpoints, mode, report).await?,
            Step::Takeoff => {
                let (at, _) = course.here(&sess.state).unwrap_or_default();
                let home = sess.state.home.map_or(0.0, |h| h.geo.alt);
                let climb = climb_to - at.z;
                began = Some((at, climb, sess.now()));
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
                let alt = altitude(course.anchor().cloned());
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
                let (at, climb, asked) = began.unwrap_or((Enu::default(), climb_to, sess.now()));
                let alt = altitude(course.anchor().cloned());
                let secs = climb_to / 0.3 + 15.0;
                let done = climb_done(
                    sess.ap.takeoff_done(),
                    altitude(course.anchor().cloned()),
                    climb_to,
                    sess.state.mode,
                );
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
                    |s| done(s).is_some(),
                )
                .await?;
                let by = match done(&sess.state) {
                    Some(Done::OwnMode) => {
                        format!("{} ended its take-off mode in the air", sess.ap.name())
                    }
                    Some(Done::Height) | None => "the climb reached the start's height".into(),
                };
                let z = alt(&sess.state).unwrap_or(at.z);
                let height = z - at.z;
                let floor = SAFE_HEIGHT.min(climb / 2.0);
                if height < floor {
                    return Err(FlightError::TakeoffLow { by, height, floor });
                }
                let t = Takeoff {
                    seconds: sess.now() - asked,
                    height,
                    climb,
                    by,
                    short: climb_to - z,
                };
                sess.console.event(&t.to_string());
                report.takeoff = Some(t);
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

/// Within this of the start's height the climb is done by height alone, m.
const CLIMB_TOLERANCE: f64 = 0.15;

/// A take-off said done below this height above where it began is refused, m (or below half
/// the climb asked, when the start is lower than twice this).
const SAFE_HEIGHT: f64 = 1.0;

/// A ground drift past this is warned of when it is measured, m.
const DRIFT_WARN: f64 = 0.1;

/// The test of a finished climb, by the adapter's rule ([`TakeoffDone`]): `Some(what said
/// so)` once done. Under either rule, reaching the start's height less [`CLIMB_TOLERANCE`]
/// in the mission frame is done. Under [`TakeoffDone::OwnMode`] the autopilot's word is done
/// too: its take-off mode seen (now, `mode`, or in a later state), then its hold mode with
/// the vehicle in the air; the height it stopped at may be short of the start, in a frame of
/// its own (PX4: AMSL), and the transit to the start closes what is left.
fn climb_done(
    rule: TakeoffDone,
    alt: impl Fn(&VehicleState) -> Option<f64>,
    climb_to: f64,
    mode: Option<Mode>,
) -> impl Fn(&VehicleState) -> Option<Done> {
    let seen = AtomicBool::new(mode == Some(Mode::Takeoff));
    move |s| {
        if alt(s).is_some_and(|z| z >= climb_to - CLIMB_TOLERANCE) {
            return Some(Done::Height);
        }
        match rule {
            TakeoffDone::Climbed => None,
            TakeoffDone::OwnMode => {
                if s.mode == Some(Mode::Takeoff) {
                    seen.store(true, Ordering::Relaxed);
                }
                let handed_over = s.mode == Some(Mode::Hold) && s.landed == Some(Landed::InAir);
                (seen.load(Ordering::Relaxed) && handed_over).then_some(Done::OwnMode)
            }
        }
    }
}

/// What said the climb was done.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Done {
    /// The start's height, less the tolerance, reached in the mission frame.
    Height,
    /// The autopilot's take-off mode handed over to its hold in the air.
    OwnMode,
}

/// How far the local estimate moved since the mission was placed, the vehicle still on the
/// ground (`None` without a placement or a position).
fn ground_drift(sess: &Session, course: &Course) -> Option<GroundDrift> {
    let Placed {
        at: p0,
        time: t0,
        above_home,
    } = course.placed()?;
    let p = sess.state.position?.p;
    Some(GroundDrift {
        above_home,
        moved: Ned {
            north: p.north - p0.north,
            east: p.east - p0.east,
            down: p.down - p0.down,
        },
        seconds: sess.now() - t0,
    })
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
    let need = sess.settings.prestream;
    let started = sess.now();
    loop {
        sess.step().await?;
        let now = sess.now();
        let since = setpoints.since();
        // Counted in the autopilot's own time, from when its first setpoint reached it (one
        // round trip past the extrapolated time it was sent at) to the newest time it has said
        // (not the extrapolated one): an autopilot that slowed down (a busy machine, a
        // lockstep sim) or a slow link must not see less than the whole pre-stream.
        if since.is_some_and(|t| sess.heard() - (t.max(started) + sess.lag()) >= need) {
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
    let start = course.mission().vehicle.start;
    let (here, _) = course.here(&sess.state).unwrap_or((start, Enu::default()));
    let v = &course.mission().vehicle;
    if (here - start).norm() > 0.05 {
        let line = Line {
            from: here,
            to: start,
            vmax: sess
                .settings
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
    let Some(a) = course.anchor().cloned() else {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autopilot::telemetry::Position;

    fn at(z: f64, mode: Mode, landed: Landed) -> VehicleState {
        let mut s = VehicleState::new(1);
        s.position = Some(Position {
            boot: 0.0,
            p: Ned {
                north: 0.0,
                east: 0.0,
                down: -z,
            },
            v: Ned::default(),
        });
        s.mode = Some(mode);
        s.landed = Some(landed);
        s
    }

    /// The local NED `z` as the mission height (the local frame as the mission's).
    fn height(s: &VehicleState) -> Option<f64> {
        s.position.map(|p| -p.p.down)
    }

    #[test]
    fn px4s_climb_ends_on_its_word_after_its_takeoff_mode_and_not_before() {
        let done = climb_done(TakeoffDone::OwnMode, height, 2.5, Some(Mode::Hold));
        // HOLD in the air, but the take-off mode never shown: the heartbeat's HOLD is the one
        // from before the take-off (PX4 arms in AUTO.LOITER), so it says nothing yet.
        assert_eq!(done(&at(0.5, Mode::Hold, Landed::InAir)), None);
        assert_eq!(done(&at(1.0, Mode::Takeoff, Landed::InAir)), None);
        // Still landing-gear-on-the-ground: not done either.
        assert_eq!(done(&at(2.0, Mode::Hold, Landed::Takeoff)), None);
        assert_eq!(
            done(&at(2.0, Mode::Hold, Landed::InAir)),
            Some(Done::OwnMode)
        );
        // The start's height is done whatever the mode says.
        let fresh = climb_done(TakeoffDone::OwnMode, height, 2.5, Some(Mode::Hold));
        assert_eq!(
            fresh(&at(2.36, Mode::Hold, Landed::Takeoff)),
            Some(Done::Height)
        );
    }

    #[test]
    fn ardupilots_climb_ends_on_the_height_in_its_own_frame() {
        let done = climb_done(TakeoffDone::Climbed, height, 2.5, Some(Mode::External));
        assert_eq!(done(&at(2.0, Mode::Takeoff, Landed::InAir)), None);
        assert_eq!(done(&at(2.0, Mode::Hold, Landed::InAir)), None);
        assert_eq!(
            done(&at(2.35, Mode::External, Landed::InAir)),
            Some(Done::Height)
        );
    }
}
