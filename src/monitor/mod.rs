//! Watching the flight: live robustness and the triggers for a replan ([`live`]), and the
//! flown trajectory as the mission semantics scores it ([`flown`]).
//!
//! The flown trajectory is the vehicle's telemetry in the mission frame, resampled at `T_s`
//! from mission time 0 (plan execution starts at the start point) to `T_N`: `N + 1` rows,
//! position and velocity interpolated linearly between telemetry samples, acceleration by
//! differencing the velocity, `a_k = (v_{k+1} - v_k) / T_s` (the last row 0). This is what the
//! flight summary, `eval --trace` and log exports score.

pub mod flown;
pub mod live;

pub use crate::spec::{Status, TaskState};
pub use flown::{Flown, FlownScore};
pub use live::{Live, MonitorSettings, SettingsError, Trigger};
