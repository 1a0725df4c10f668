//! The exit codes, one table for every subcommand (`docs/exit-codes.md`), and the one place
//! where outcomes become them: a command returns `Ok(Exit)` for how it ended or a
//! [`Failure`] with the message to print; `main` turns either into the process's code.

use handover::flight::{say, FlightReport, Outcome, Safety};
use handover::mission::LoadError;
use handover::{spec, tour, traj};
use std::process::ExitCode;

/// How a `handover` command ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Exit {
    /// 0: success (the mission is satisfied where that applies).
    Success = 0,
    /// 1: runtime failure: I/O, link, solver.
    Failure = 1,
    /// 2: bad input: usage, mission or plan file.
    BadInput = 2,
    /// 3: the mission is not satisfied (`eval`/`plan`: exact `rho <= 0` or a vehicle-model
    /// violation; `tour`: the tour cannot fit the horizon; `fly`: flown or aborted with the
    /// vehicle confirmed safe, but not satisfied).
    Unsatisfied = 3,
    /// 4: a flight aborted and the safe state was not confirmed.
    Unsafe = 4,
}

impl From<Exit> for ExitCode {
    fn from(e: Exit) -> Self {
        ExitCode::from(e as u8)
    }
}

/// A satisfied mission is a success, an unsatisfied one exit 3.
pub fn satisfied(yes: bool) -> Exit {
    if yes {
        Exit::Success
    } else {
        Exit::Unsatisfied
    }
}

/// A flight's exit code: 4 when the safe state was not confirmed (or the flight's own code
/// panicked), 1 when it did not fly, 0 when flown and satisfied, else 3.
pub fn flight(r: &FlightReport) -> Exit {
    if r.panic.is_some() {
        return Exit::Unsafe;
    }
    match (&r.outcome, &r.safety) {
        (_, Safety::NotConfirmed(_)) => Exit::Unsafe,
        (Outcome::Refused(_), _) => Exit::Failure,
        (Outcome::Completed, _) if r.satisfied() => Exit::Success,
        _ => Exit::Unsatisfied,
    }
}

/// A fleet's exit code: 4 when any vehicle's safe state was not confirmed, 1 when none flew,
/// 0 when the fleet's flown score is satisfied, else 3.
pub fn fleet(r: &handover::fleet::FleetReport) -> Exit {
    let each: Vec<Exit> = r.flights.iter().map(flight).collect();
    if each.contains(&Exit::Unsafe) {
        Exit::Unsafe
    } else if each.iter().all(|e| *e == Exit::Failure) {
        Exit::Failure
    } else if r.satisfied() {
        Exit::Success
    } else {
        Exit::Unsatisfied
    }
}

/// Usage errors are bad input (exit 2); `--help` and `--version` are a success.
pub fn usage(e: clap::Error) -> ExitCode {
    let code = if e.use_stderr() {
        Exit::BadInput
    } else {
        Exit::Success
    };
    let _ = e.print();
    code.into()
}

/// The process's exit code for how a command ended, after printing a failure's message.
pub fn finish(ran: Result<Exit, Failure>) -> ExitCode {
    match ran {
        Ok(exit) => exit.into(),
        Err(Failure { exit, message }) => {
            if !message.is_empty() {
                say(format_args!("{message}\n"));
            }
            exit.into()
        }
    }
}

/// A command that did not succeed: the exit code and what to tell the user.
pub struct Failure {
    /// The exit code.
    pub exit: Exit,
    /// What to print on stderr (nothing when empty).
    pub message: String,
}

impl From<LoadError> for Failure {
    fn from(e: LoadError) -> Self {
        match &e {
            // A missing, unreadable or non-UTF-8 input file is bad input, as for every command.
            LoadError::Io { .. } | LoadError::NotUtf8 { .. } => bad_input(e.to_string()),
            // Each problem already starts with `file:line:col:`.
            LoadError::Invalid { .. } => Failure {
                exit: Exit::BadInput,
                message: e.to_string(),
            },
        }
    }
}

impl From<std::io::Error> for Failure {
    fn from(e: std::io::Error) -> Self {
        // A closed pipe (`handover ... | head`) is not an error worth a message.
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            return Failure {
                exit: Exit::Success,
                message: String::new(),
            };
        }
        failure(format!("writing output: {e}"))
    }
}

impl From<spec::CsvError> for Failure {
    fn from(e: spec::CsvError) -> Self {
        let exit = match &e {
            spec::CsvError::Io { .. } => Exit::BadInput,
            spec::CsvError::Format { .. } => Exit::BadInput,
        };
        Failure {
            exit,
            message: format!("error: {e}"),
        }
    }
}

impl From<tour::SiteError> for Failure {
    fn from(e: tour::SiteError) -> Self {
        failure(e)
    }
}

/// A planning error: bad settings are bad input, a tour that cannot fit is exit 3.
pub fn plan_failure(e: traj::PlanError) -> Failure {
    if let traj::PlanError::Settings { .. } = &e {
        return bad_input(e.as_flags());
    }
    let exit = match &e {
        traj::PlanError::Settings { .. } => Exit::BadInput,
        // The tour cannot fit the horizon: the mission cannot be satisfied.
        traj::PlanError::Guess(_) => Exit::Unsatisfied,
        traj::PlanError::Site(_) | traj::PlanError::Score(_) => Exit::Failure,
    };
    Failure {
        exit,
        message: format!("error: {e}"),
    }
}

/// A runtime failure (exit 1): I/O, the link, a solver.
pub fn failure(message: impl std::fmt::Display) -> Failure {
    Failure {
        exit: Exit::Failure,
        message: format!("error: {message}"),
    }
}

/// An output file that cannot be written is a runtime failure (exit 1).
pub fn cannot_write(p: &std::path::Path, e: impl std::fmt::Display) -> Failure {
    failure(format!("cannot write {}: {e}", p.display()))
}

/// An input file that cannot be read is bad input (exit 2), whatever the command.
pub fn cannot_read(p: &std::path::Path, e: impl std::fmt::Display) -> Failure {
    bad_input(format!("cannot read {}: {e}", p.display()))
}

/// Bad input (exit 2): usage, a mission, plan or update file.
pub fn bad_input(message: String) -> Failure {
    Failure {
        exit: Exit::BadInput,
        message: format!("error: {message}"),
    }
}

/// The sim's error: bad settings are bad input, anything else a runtime failure.
pub fn sim_failure(e: handover::sim::SimError) -> Failure {
    Failure {
        exit: match e {
            handover::sim::SimError::Settings(_) => Exit::BadInput,
            _ => Exit::Failure,
        },
        message: format!("error: {e}"),
    }
}
