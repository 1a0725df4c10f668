//! The geofence (`--geofence`): the mission's workspace, as the autopilot's inclusion polygon,
//! uploaded over the mission protocol before arming (`MISSION_COUNT`, then each
//! `MISSION_ITEM_INT` the autopilot asks for, until its `MISSION_ACK`).
//!
//! The polygon is the workspace's four corners, placed through the anchor and the home
//! position (geodetic, 1e-7 degrees); the autopilot enforces it with its own fence action,
//! independently of the companion.

use super::course::Course;
use super::session::Session;
use super::state::Event;
use super::FlightError;
use crate::autopilot::fence::FenceUpload;
use crate::autopilot::telemetry::MissionResult;
use crate::coord::Enu;
use std::time::Instant;

/// Why the fence was not uploaded.
#[derive(Debug, thiserror::Error)]
pub enum FenceError {
    /// The autopilot has reported no home position.
    #[error("no home position")]
    NoHome,
    /// The mission is not placed yet.
    #[error("no anchor")]
    NoAnchor,
    /// The autopilot asked for an item the fence does not have.
    #[error("the autopilot asked for fence item {seq} of {count}")]
    NoSuchItem {
        /// The item asked for.
        seq: u16,
        /// Items in the fence.
        count: usize,
    },
    /// The autopilot refused the fence.
    #[error("the autopilot refused the fence: {0:?}")]
    Refused(MissionResult),
    /// No answer after every attempt.
    #[error("the autopilot did not answer the fence upload")]
    NoAnswer,
    /// The link failed, or the wait was interrupted.
    #[error("{0}")]
    Flight(#[from] FlightError),
}

/// Uploads the workspace of `course` as an inclusion polygon fence (mission protocol).
///
/// # Errors
/// No home or anchor yet, a link that fails, an autopilot that refuses or never answers.
pub(super) async fn upload_fence(sess: &mut Session, course: &Course) -> Result<(), FenceError> {
    let home = sess.state.home.ok_or(FenceError::NoHome)?;
    let a = course.anchor().cloned().ok_or(FenceError::NoAnchor)?;
    let ws = course.mission().workspace;
    let corners = [
        Enu::new(ws.min.x, ws.min.y, 0.0),
        Enu::new(ws.max.x, ws.min.y, 0.0),
        Enu::new(ws.max.x, ws.max.y, 0.0),
        Enu::new(ws.min.x, ws.max.y, 0.0),
    ];
    let vertices: Vec<_> = corners
        .iter()
        .map(|c| {
            let l = a.to_local(*c);
            home.geo.moved(crate::coord::Ned {
                north: l.north - home.local.north,
                east: l.east - home.local.east,
                down: 0.0,
            })
        })
        .collect();
    let fence = FenceUpload::inclusion_polygon(&vertices, sess.state.system);
    let count = fence.count();
    for attempt in 0..sess.settings.command_attempts.max(1) {
        sess.send(count.clone()).await?;
        let mut deadline = Instant::now() + sess.wall(sess.settings.command_timeout);
        while Instant::now() < deadline {
            match sess.step().await? {
                Some(Event::MissionRequest(seq)) => {
                    let it = fence.item(seq).ok_or(FenceError::NoSuchItem {
                        seq,
                        count: fence.len(),
                    })?;
                    sess.send(it).await?;
                    deadline = Instant::now() + sess.wall(sess.settings.command_timeout);
                }
                Some(Event::MissionAck(r)) => {
                    if r.is_accepted() {
                        sess.console.event(&format!(
                            "geofence: the workspace x {:.2}..{:.2}, y {:.2}..{:.2} is the autopilot's inclusion fence",
                            ws.min.x, ws.max.x, ws.min.y, ws.max.y
                        ));
                        return Ok(());
                    }
                    return Err(FenceError::Refused(r));
                }
                _ => {}
            }
        }
        sess.console.event(&format!(
            "no answer to the fence upload (attempt {} of {})",
            attempt + 1,
            sess.settings.command_attempts
        ));
    }
    Err(FenceError::NoAnswer)
}
