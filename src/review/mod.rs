//! What a flight log or a plan says: the flight recomputed from what the log recorded (the
//! flown trajectory re-scored against the mission as it was at the end, energy, tracking,
//! setpoint jitter, replans) and its exports, for `handover inspect`; and what a picture of a
//! plan or a flight compares it with, for `handover plot`. [`crate::flightlog`] records and
//! reads the file, [`crate::plot`] draws; this module computes what they show.

mod compare;
mod ending;
mod fleet;
mod halts;
mod summary;

pub use compare::{other_weight, Comparison, LogReview, LoggedPlan, PlanReview, ReviewError};
pub use fleet::FleetLogSummary;
pub use halts::{halts, Halt, HaltKind};
pub use summary::{FlownPart, LogSummary, SummaryError, Unscored, WithEvents};
