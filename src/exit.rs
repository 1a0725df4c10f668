//! The exit codes, one table for every subcommand (`docs/exit-codes.md`).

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

impl Exit {
    /// The process exit code.
    pub fn code(self) -> u8 {
        self as u8
    }
}

impl From<Exit> for std::process::ExitCode {
    fn from(e: Exit) -> Self {
        std::process::ExitCode::from(e.code())
    }
}

/// The text of a panic's payload (what `panic!` was given).
pub fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "a panic with no message".into()
    }
}
