//! The flight's supervisor: a panic in the flight's own code (the executor, the monitor it
//! runs, the setpoint stream) is caught here instead of ending the process, so that the
//! vehicle can still be made safe through the link, whose task lives on.
//!
//! A panic is a bug in the companion, never a judgement on the vehicle: the flight then ends
//! with `--on-abort` and the command exits 4 with the panic's message, whether or not the
//! autopilot confirmed the safe state (`docs/exit-codes.md`).
//!
//! Tests reach the failure paths through [`InjectPanic`] (`HANDOVER_INJECT_PANIC`), which
//! nothing sets in a real flight.

pub use crate::text::panic_message;
use std::future::Future;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::pin::Pin;
use std::str::FromStr;
use std::task::{Context, Poll};

/// A panic caught by [`CatchPanic`]: its message.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub(super) struct Panicked {
    /// What the panic said.
    pub(super) message: String,
}

/// A future that turns a panic while it is polled into `Err(Panicked)`.
pub(super) struct CatchPanic<F> {
    inner: Pin<Box<F>>,
}

impl<F: Future> CatchPanic<F> {
    pub(super) fn new(f: F) -> Self {
        CatchPanic { inner: Box::pin(f) }
    }
}

impl<F: Future> Future for CatchPanic<F> {
    type Output = Result<F::Output, Panicked>;

    fn poll(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Self::Output> {
        let inner = self.get_mut().inner.as_mut();
        // The state the future leaves behind is not trusted after a panic: the caller only
        // uses the parts that make the vehicle safe (the session, the link, the stream).
        match catch_unwind(AssertUnwindSafe(|| inner.poll(cx))) {
            Ok(Poll::Pending) => Poll::Pending,
            Ok(Poll::Ready(v)) => Poll::Ready(Ok(v)),
            Err(p) => Poll::Ready(Err(Panicked {
                message: panic_message(p.as_ref()),
            })),
        }
    }
}

/// Where a test makes the flight panic.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PanicPoint {
    /// The executor's mission loop.
    Executor,
    /// The live monitor, as the executor feeds it a sample.
    Monitor,
    /// The setpoint stream's task.
    Stream,
    /// The flight log's writer thread.
    Log,
}

/// A panic to inject at mission time `at` (seconds): `WHERE@T`, WHERE one of `executor`,
/// `monitor`, `stream`, `log`. Read from `HANDOVER_INJECT_PANIC` by the command line, for
/// tests of the failure paths.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InjectPanic {
    /// Where.
    pub point: PanicPoint,
    /// Mission time, s.
    pub at: f64,
}

impl InjectPanic {
    /// Panics when this injection is for `point` and mission time `t` has come.
    pub fn fire(this: Option<&InjectPanic>, point: PanicPoint, t: f64) {
        if let Some(i) = this {
            if i.point == point && t >= i.at {
                panic!("injected panic in the {point:?} at mission time {t:.2} s");
            }
        }
    }
}

/// Why an injection (`WHERE@T`) was refused.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum InjectPanicError {
    /// No `@`.
    #[error("{0:?}: expected WHERE@T, e.g. executor@5")]
    Form(String),
    /// An unknown place.
    #[error("{0:?}: one of executor, monitor, stream, log")]
    Where(String),
    /// Not a finite time of at least 0.
    #[error("{0:?}: a mission time in seconds, >= 0")]
    Time(String),
}

impl FromStr for InjectPanic {
    type Err = InjectPanicError;

    fn from_str(s: &str) -> Result<Self, InjectPanicError> {
        let (w, t) = s
            .split_once('@')
            .ok_or_else(|| InjectPanicError::Form(s.to_string()))?;
        let point = match w {
            "executor" => PanicPoint::Executor,
            "monitor" => PanicPoint::Monitor,
            "stream" => PanicPoint::Stream,
            "log" => PanicPoint::Log,
            _ => return Err(InjectPanicError::Where(w.to_string())),
        };
        let at: f64 = t
            .parse()
            .ok()
            .filter(|x: &f64| x.is_finite() && *x >= 0.0)
            .ok_or_else(|| InjectPanicError::Time(t.to_string()))?;
        Ok(InjectPanic { point, at })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn a_panic_while_polled_becomes_its_message() {
        let r = CatchPanic::new(async {
            tokio::task::yield_now().await;
            if std::hint::black_box(true) {
                panic!("boom {}", 7);
            }
            1
        })
        .await;
        assert_eq!(r.map_err(|p| p.message), Err("boom 7".to_string()));
        assert_eq!(CatchPanic::new(async { 5 }).await, Ok(5));
    }

    #[test]
    fn injections_parse_and_refuse_nonsense() {
        assert_eq!(
            "stream@2.5".parse::<InjectPanic>(),
            Ok(InjectPanic {
                point: PanicPoint::Stream,
                at: 2.5
            })
        );
        assert_eq!(
            "stream".parse::<InjectPanic>().unwrap_err().to_string(),
            "\"stream\": expected WHERE@T, e.g. executor@5"
        );
        assert!("disk@1".parse::<InjectPanic>().is_err());
        assert!("log@nan".parse::<InjectPanic>().is_err());
        assert!("log@-1".parse::<InjectPanic>().is_err());
    }
}
