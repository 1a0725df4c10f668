//! The one way out of a flight: [`make_safe`].
//!
//! In the air, the companion keeps streaming a hold setpoint where the vehicle is while it
//! commands the safe action, and stops streaming only once the heartbeat shows the safe mode
//! — so PX4's offboard-loss failsafe never acts first (MAVSDK's `Offboard::stop` stops the
//! stream before the ACK; this does not). An action that is not confirmed escalates (hold →
//! land, rtl → land); when even landing is not confirmed, the report says so (exit 4).

use super::course::Course;
use super::report::Safety;
use super::session::{altitude, Progress, Session};
use super::setpoints::Setpoints;
use super::state::{mode_name, VehicleState};
use super::stream::Reference;
use super::{FlightError, Interrupt, SafeAction};
use crate::autopilot;
use crate::link::Mode;

/// Whether the heartbeat shows action `a` taken.
fn shows(a: SafeAction, s: &VehicleState) -> bool {
    match a {
        SafeAction::Hold => s.mode == Some(Mode::Hold),
        SafeAction::Land => s.mode == Some(Mode::Land) || !s.armed,
        SafeAction::Rtl => matches!(s.mode, Some(Mode::Rtl) | Some(Mode::Land)) || !s.armed,
    }
}

/// Puts the vehicle in the safe state of `action` (for reason `why`) and says whether the
/// autopilot confirmed it. Streams a hold where the vehicle is (inside the workspace) until
/// the safe mode shows, then turns the setpoints off; the stream task itself stays.
pub(super) async fn make_safe(
    sess: &mut Session,
    course: &Course,
    setpoints: &Setpoints,
    action: SafeAction,
    why: &str,
) -> Safety {
    sess.safe_mode = true;
    // A state heard before the link went quiet proves nothing.
    if !sess.link_up() {
        setpoints.fly(Reference::Off);
        return Safety::NotConfirmed(format!(
            "{why}, and the link is down: the vehicle's state is unknown; the autopilot's own failsafe is in charge"
        ));
    }
    if !sess.state.armed {
        setpoints.fly(Reference::Off);
        return Safety::Confirmed(if sess.state.on_ground() {
            "on the ground, disarmed".into()
        } else {
            "disarmed".into()
        });
    }
    if sess.state.on_ground() && sess.state.mode != Some(Mode::External) {
        // Armed on the ground (a takeoff that never started): disarm.
        setpoints.fly(Reference::Off);
        let r = sess
            .command_shown(autopilot::arm(false), "disarming", 3.0, |s| !s.armed)
            .await;
        return match r {
            Ok(()) => Safety::Confirmed("on the ground, disarmed".into()),
            Err(e) => Safety::NotConfirmed(format!("armed on the ground: {e}")),
        };
    }
    // Keep streaming: a hold where the vehicle is now.
    if let Some((p, _)) = course.here(&sess.state) {
        let yaw = setpoints.hold_yaw(&sess.state);
        let p = if course.mission().workspace.robustness(p) >= 0.0 {
            p
        } else {
            course.mission().workspace.nearest_point(p)
        };
        setpoints.fly(Reference::Hold { p, yaw });
    }
    let mut a = action;
    loop {
        sess.console.event(&format!(
            "{why}: commanding {a} (setpoints keep flowing until it shows)"
        ));
        let c = sess.ap.safe_action(a);
        let r = sess
            .command_shown(c, &format!("{a}"), 3.0, move |s| shows(a, s))
            .await;
        match r {
            Ok(()) => break,
            Err(FlightError::Interrupted(Interrupt::LinkLost | Interrupt::Closed(_))) => {
                setpoints.fly(Reference::Off);
                return Safety::NotConfirmed(format!(
                    "the link was lost while commanding {a}; the autopilot's own failsafe is in charge"
                ));
            }
            Err(e) => {
                sess.console.warn(&format!("{a}: {e}"));
                match a.escalate() {
                    Some(next) => a = next,
                    None => {
                        setpoints.fly(Reference::Off);
                        return Safety::NotConfirmed(format!("{a} was not confirmed: {e}"));
                    }
                }
            }
        }
    }
    // The autopilot flies now; our setpoints would only be ignored.
    setpoints.fly(Reference::Off);
    let name = mode_name(&*sess.ap, sess.state.mode);
    match a {
        SafeAction::Hold => {
            // How far it holds from people: the nearest operator's body or behind region.
            let clear = course.here(&sess.state).and_then(|(p, _)| {
                course
                    .mission()
                    .operators
                    .iter()
                    .flat_map(|o| o.keep_out().map(move |(w, b)| (o, w, b)))
                    .map(|(o, w, b)| (-b.robustness(p), format!("{} {w}", o.name)))
                    .min_by(|x, y| x.0.total_cmp(&y.0))
            });
            Safety::Confirmed(match clear {
                Some((d, what)) => {
                    format!("holding in {name}, {d:.2} m from the nearest person's region ({what})")
                }
                None => format!("holding in {name}"),
            })
        }
        SafeAction::Land | SafeAction::Rtl => {
            // Both stacks descend at 0.3–1 m/s; ArduCopter disarms 6.6–7 s after it
            // touches down (4.7 SITL), PX4 about 2 s after. No 5 cm of height change for
            // 20 s before the disarm is a stall.
            let z = course.here(&sess.state).map_or(5.0, |(p, _)| p.z.abs());
            let secs = z / 0.3 + if a == SafeAction::Rtl { 60.0 } else { 15.0 };
            let alt = altitude(course.anchor().cloned());
            let progress = Progress {
                min: 0.05,
                stall: 20.0,
                from_start: true,
                every: 5.0,
                armed: false,
            };
            match sess
                .wait_progress("the landing to end (disarmed)", secs, progress, alt, |s| {
                    !s.armed
                })
                .await
            {
                Ok(()) => Safety::Confirmed(format!("{a}: landed and disarmed")),
                Err(e) => {
                    Safety::Confirmed(format!("{a} confirmed ({name}); not yet disarmed: {e}"))
                }
            }
        }
    }
}
