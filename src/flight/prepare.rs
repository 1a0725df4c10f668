//! Preparation: everything before the companion arms the vehicle, and nothing commanded
//! yet. The telemetry rates, a vehicle ready (position, home, estimator, the autopilot's
//! clock rate measured), the preflight checks (disarmed, on the ground, battery), the
//! mission placed (the anchor) with a clear climb and transit, the plan, the geofence.
//!
//! Any refusal here is the flight's outcome, with the reason; the vehicle is untouched.

use super::anchor::{check_start, Anchor};
use super::course::{Course, Placed};
use super::fence::upload_fence;
use super::report::{FlightReport, Outcome};
use super::session::Session;
use super::setpoints::Setpoints;
use super::state::Position;
use super::track::Track;
use super::{FlightError, Interrupt, PlanSource};
use crate::autopilot;
use crate::flightlog::Record;
use crate::traj;
use std::time::Instant;

/// Everything before arming: telemetry rates, the vehicle ready, the preflight checks, the
/// anchor, the plan, the geofence; then the setpoint stream starts (its reference off).
/// `Err` is the outcome (nothing commanded).
pub(super) async fn prepare(
    sess: &mut Session,
    course: &mut Course,
    setpoints: &mut Setpoints,
    source: PlanSource,
    report: &mut FlightReport,
) -> Result<(), Outcome> {
    request_rates(sess).await?;
    let pos = wait_ready(sess).await?;
    record_vehicle(sess, report);
    preflight(sess)?;
    place(sess, course, pos, report)?;
    let (plan, reason) = first_plan(sess, course, source, report).await?;
    // The first plan, version 0.
    let track = Track::new(course.mission(), &plan);
    course.adopt(
        track,
        plan,
        0,
        reason,
        &sess.settings.log,
        &sess.settings.traj,
    );
    if sess.settings.geofence {
        upload_fence(sess, course)
            .await
            .map_err(|e| refused(format!("geofence: {e}")))?;
    }
    setpoints.start(sess, course);
    // From here on the companion commands the vehicle: every way out goes through the
    // safe state.
    Ok(())
}

/// A refusal before anything was commanded, for `why`.
fn refused(why: String) -> Outcome {
    Outcome::Refused(why)
}

/// Asks the autopilot for the telemetry the flight needs, at the personality's rates; a
/// rate refused leaves the autopilot's own.
async fn request_rates(sess: &mut Session) -> Result<(), Outcome> {
    let rates: Vec<(u32, f64)> = sess.ap.telemetry().to_vec();
    for (id, hz) in rates {
        let what = format!("a {hz} Hz stream of message {id}");
        match sess
            .command(autopilot::message_interval(id, hz), &what)
            .await
        {
            Ok(()) => {}
            Err(FlightError::Interrupted(i)) => return Err(refused(interrupted(&i))),
            Err(e) => sess
                .console
                .warn(&format!("{e}; flying with the autopilot's own rate")),
        }
    }
    Ok(())
}

/// Waits for the vehicle to be ready: a position, home, a good estimator, and the
/// autopilot's clock rate measured, asking again for what is sent only on request; says
/// what is awaited at once and every 10 s. Returns the position then.
async fn wait_ready(sess: &mut Session) -> Result<Position, Outcome> {
    let deadline = Instant::now() + sess.wall(sess.settings.ready_timeout);
    let mut asked: Option<Instant> = None;
    let mut told: Option<Instant> = None;
    loop {
        let st = &sess.state;
        let measured = sess.clock.lock().map(|c| c.measured()).unwrap_or(false);
        let good = st.home.is_some() && st.estimator_ok == Some(true);
        if let (Some(pos), true, true) = (st.position, good, measured) {
            return Ok(pos);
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
        if told.is_none_or(|t| t.elapsed() > sess.wall(10.0)) {
            let first = told.is_none();
            told = Some(Instant::now());
            let text = format!(
                "{} for the vehicle to be ready ({} s): {}",
                if first { "waiting" } else { "still waiting" },
                sess.settings.ready_timeout,
                missing.join(", ")
            );
            sess.console.event(&text);
        }
        if Instant::now() > deadline {
            return Err(refused(format!(
                "the vehicle is not ready after {} s: {}",
                sess.settings.ready_timeout,
                missing.join(", ")
            )));
        }
        if asked.is_none_or(|t| t.elapsed() > sess.wall(2.0)) {
            asked = Some(Instant::now());
            let ids: Vec<u32> = sess.ap.requested_once().to_vec();
            for id in ids {
                let have = match id {
                    crate::link::ids::HOME_POSITION => sess.state.home.is_some(),
                    crate::link::ids::AUTOPILOT_VERSION => sess.state.version.is_some(),
                    _ => false,
                };
                if !have {
                    let c = autopilot::Command::from(autopilot::request_message(id));
                    sess.send(c.message((sess.state.system, 1), 0))
                        .await
                        .map_err(|e| refused(e.to_string()))?;
                }
            }
        }
        if let Err(FlightError::Interrupted(i)) = sess.step().await {
            return Err(refused(interrupted(&i)));
        }
    }
}

/// Records which autopilot this is (name, system id, firmware) to the log and the report.
fn record_vehicle(sess: &Session, report: &mut FlightReport) {
    sess.settings.log.record(Record::Metadata(
        "vehicle".into(),
        [
            ("autopilot", sess.ap.name().to_string()),
            ("system", sess.state.system.to_string()),
            (
                "firmware",
                sess.state
                    .version
                    .clone()
                    .unwrap_or_else(|| "unknown".into()),
            ),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect(),
    ));
    if let Some(v) = &sess.state.version {
        let (name, system) = (sess.ap.name(), sess.state.system);
        report.autopilot = Some(if v == "unknown" {
            format!("{name} (firmware version unknown, system {system})")
        } else {
            format!("{name} {v} (system {system})")
        });
    }
}

/// The preflight checks: disarmed, on the ground, the battery above the minimum.
fn preflight(sess: &mut Session) -> Result<(), Outcome> {
    let st = &sess.state;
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
        Some(b) if b < sess.settings.min_battery => Err(refused(format!(
            "the battery is at {b}%, below --min-battery {}%",
            sess.settings.min_battery
        ))),
        Some(_) => Ok(()),
        None => {
            sess.console.warn("the autopilot reports no battery level");
            Ok(())
        }
    }
}

/// Places the mission in the autopilot's frame from where the vehicle stands (`pos`): the
/// anchor, checked for a clear climb to a start above the vehicle, and where the vehicle was
/// then (with its height above home, see [`GroundDrift`](super::GroundDrift)).
fn place(
    sess: &mut Session,
    course: &mut Course,
    pos: Position,
    report: &mut FlightReport,
) -> Result<(), Outcome> {
    let home = sess.state.home;
    let anchor = Anchor::new(sess.settings.placement, course.mission(), pos.p, home)
        .map_err(|e| refused(e.to_string()))?;
    let at = anchor.to_mission(pos.p);
    sess.console.event(&format!("frame: {}", anchor.how));
    report.anchor = Some(anchor.how.clone());
    check_start(course.mission(), at, course.mission().vehicle.start.z)
        .map_err(|e| refused(e.to_string()))?;
    if course.mission().vehicle.start.z - at.z < 0.3 {
        return Err(refused(format!(
            "the start is {:.2} m above the vehicle; the takeoff needs at least 0.3 m",
            course.mission().vehicle.start.z - at.z
        )));
    }
    sess.site = Some(anchor.clone());
    // Home, where the estimate first held (PX4) or the last arming was, is on the ground: a
    // vehicle standing beside it at another height is the estimate's drift since.
    let above_home = home.and_then(|h| {
        let across = (pos.p.north - h.local.north).hypot(pos.p.east - h.local.east);
        (across <= 1.0).then_some(h.local.down - pos.p.down)
    });
    course.place(
        anchor,
        Placed {
            at: pos.p,
            time: sess.now(),
            above_home,
        },
    );
    Ok(())
}

/// The first plan: the one given, or planned now; refused when it does not satisfy the
/// mission. Returns it with the reason it is flown.
async fn first_plan(
    sess: &mut Session,
    course: &Course,
    source: PlanSource,
    report: &mut FlightReport,
) -> Result<(traj::Plan, &'static str), Outcome> {
    let (plan, reason) = match source {
        PlanSource::Given(p) => (*p, "initial (from a plan file)"),
        PlanSource::Compute => {
            let (m, ts) = (course.mission().clone(), sess.settings.traj.clone());
            let t = Instant::now();
            match tokio::task::spawn_blocking(move || traj::plan(&m, &ts)).await {
                Ok(Ok(p)) => {
                    sess.console.event(&format!(
                        "planned in {:.0} ms: {}, E = {:.2}",
                        t.elapsed().as_secs_f64() * 1000.0,
                        p.score.rho_line(4),
                        p.energy
                    ));
                    (p, "initial")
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
    Ok((plan, reason))
}

fn interrupted(i: &Interrupt) -> String {
    FlightError::Interrupted(i.clone()).to_string()
}
