//! `handover`: plan, fly and check tool-handover missions for multirotors from a Signal
//! Temporal Logic specification.
//!
//! Data flows one way: [`mission`] (file model, validation, geometry, frames) feeds the rest.
//! Each module has one job; see `docs/` for the user's guide.

#![warn(missing_docs)]

pub mod autopilot;
pub mod coord;
pub mod demo;
pub mod fleet;
pub mod flight;
pub mod flightlog;
pub mod link;
pub mod mission;
pub mod monitor;
pub mod plot;
pub mod review;
pub mod sim;
pub mod spec;
pub mod stl;
pub mod text;
pub mod tour;
pub mod traj;
