//! The built-in simulated vehicle, for tests and demos.
//!
//! [`vehicle`] is its physics and flight controller. [`autopilot`] is the MAVLink side, one
//! state machine whose PX4 and ArduPilot differences are data ([`autopilot::rules`]);
//! [`scenario`] its faults; [`settings`] merges a command line's flags onto a scenario; `run`
//! puts it on the wire.

pub mod autopilot;
mod file;
mod run;
pub mod scenario;
pub mod settings;
pub mod vehicle;

pub use autopilot::{Autopilot, AutopilotConfig, Mode, Personality};
pub use file::FileError;
pub use run::{run, Planning, SettingsError, Sim, SimError, SimReport, SimSettings};
pub use scenario::{FlagError, Gust, Scenario, ScenarioError};
pub use settings::{OverrideError, Overrides};
pub use vehicle::{Setpoint, Vehicle, VehicleParams};
