//! The vehicle as the flight reads it: the state and events that `autopilot::telemetry`
//! decodes from the autopilot's messages, and how the flight names a mode it may not know.

pub use crate::autopilot::telemetry::{Event, Position, VehicleState};
use crate::autopilot::Autopilot;
use crate::link::Mode;

/// A mode's name as the stack's ground stations show it, or "an unknown mode" when the
/// adapter does not know the heartbeat's.
pub fn mode_name(ap: &dyn Autopilot, m: Option<Mode>) -> &'static str {
    m.map_or("an unknown mode", |m| ap.mode_name(m))
}
