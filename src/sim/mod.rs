//! The built-in simulated vehicle, for tests and demos.
//!
//! [`vehicle`] is its physics and flight controller. The MAVLink personalities (PX4 and
//! ArduPilot rules, telemetry, faults) build on it.

pub mod vehicle;

pub use vehicle::{Setpoint, Vehicle, VehicleParams};
