//! What a flight log says: the flight recomputed from what the log recorded (the flown
//! trajectory re-scored against the mission as it was at the end, energy, tracking, setpoint
//! jitter, replans) and its exports, for `handover inspect`. [`crate::flightlog`] records and
//! reads the file; this module only reads what it read.

mod summary;

pub use summary::{FlownPart, LogSummary, SummaryError, Unscored};
