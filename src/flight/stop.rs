//! How the mission loop ends, and what a lost link came to: the executor turns each into the
//! report's outcome and, through the safe state, its safety.
//!
//! A [`Stop`] always ends the loop; a link that came back and a resumed plan is not a stop
//! but [`Recovery::Resumed`], so a loop can never take "flown on" for "flown to the end".

use super::SafeAction;

/// Why the mission loop stopped.
#[derive(Debug)]
pub(super) enum Stop {
    /// The plan was flown to its end: the end action follows.
    Done,
    /// The flight must end with `action`, for reason `why` (Ctrl-C, a refusal, a failed
    /// replan, a lost link not resumed).
    Aborted {
        /// The safe action.
        action: SafeAction,
        /// Why, for the report.
        why: String,
    },
    /// The mission can no longer be satisfied, for this reason: hold, then `--on-abort`.
    Unsatisfiable(String),
    /// Someone else took the vehicle (pilot or failsafe): the companion stands back.
    Taken(String),
    /// The link is gone (it closed, or did not come back): nothing can be commanded, and the
    /// autopilot's own failsafe is in charge.
    LinkGone {
        /// Why, for the report.
        why: String,
        /// What is known of the vehicle's state (never confirmed).
        state: String,
    },
    /// A part of the flight panicked (its message): the supervisor makes the vehicle safe.
    Panicked(String),
}

impl Stop {
    /// Why the flight stopped flying the mission, in words.
    pub(super) fn why(&self) -> String {
        match self {
            Stop::Done => "the mission was flown".into(),
            Stop::Aborted { why, .. }
            | Stop::Unsatisfiable(why)
            | Stop::Taken(why)
            | Stop::LinkGone { why, .. } => why.clone(),
            Stop::Panicked(msg) => format!("internal error: {msg}"),
        }
    }

    /// An abort with `action` for `why`.
    pub(super) fn aborted(action: SafeAction, why: impl Into<String>) -> Self {
        Stop::Aborted {
            action,
            why: why.into(),
        }
    }

    /// The link is gone for `why`; the autopilot's own failsafe is in charge.
    pub(super) fn link_gone(why: String) -> Self {
        Stop::LinkGone {
            state: format!("{why}; the autopilot's own failsafe is in charge"),
            why,
        }
    }
}

/// What came of an interruption in flight.
#[derive(Debug)]
pub(super) enum Recovery {
    /// The link came back and the flight resumed on a new plan: fly on.
    Resumed,
    /// The flight ends.
    Ended(Stop),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_gone_link_leaves_the_vehicle_to_its_failsafe() {
        match Stop::link_gone("the link was closed by the other end".into()) {
            Stop::LinkGone { why, state } => {
                assert_eq!(why, "the link was closed by the other end");
                assert_eq!(
                    state,
                    "the link was closed by the other end; the autopilot's own failsafe is in charge"
                );
            }
            other => panic!("{other:?}"),
        }
    }
}
