//! A general discrete-time Signal Temporal Logic engine. It knows nothing of drones.
//!
//! - [`formula`]: the formula tree ([`Formula`]), predicates over named channels;
//! - [`syntax`]: the text syntax, [`parse`] and [`print`];
//! - [`Signal`]: named real channels sampled every `dt` seconds;
//! - [`Compiled`]: a formula bound to a signal's channels and sample time;
//! - exact robustness ([`Compiled::robustness`], [`Convention`]), smooth robustness with
//!   analytic gradients ([`Smooth`], [`Compiled::smooth`]).
//!
//! The semantics and end-of-trace conventions are documented in `docs/stl.md`.

mod compile;
mod exact;
pub mod formula;
mod signal;
mod smooth;
pub mod syntax;

pub use compile::{CompileError, Compiled};
pub use exact::{window_ahead, window_behind, Convention, Extreme, MonoDeque, Trace};
pub use formula::{Cmp, Formula, Interval, LinExpr, Predicate, VectorRef};
pub use signal::{Signal, SignalError};
pub use smooth::{agm_and, agm_or, lse_max, lse_min, Smooth, SmoothValue, Workspace};
pub use syntax::{parse, pretty, print, ParseError};
