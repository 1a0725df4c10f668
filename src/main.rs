//! The `handover` command: parses arguments, calls the library, maps the outcome to an exit
//! code (`docs/exit-codes.md`). Nothing else lives here.

use clap::{Parser, Subcommand};
use handover::exit::Exit;
use handover::mission::{self, LoadError};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

/// Plan, fly and check tool-handover missions for multirotors, specified in Signal Temporal
/// Logic.
#[derive(Parser)]
#[command(name = "handover", version, about, long_about = None)]
#[command(after_help = "Exit codes: 0 success, 1 runtime failure, 2 bad input, \
3 mission not satisfied, 4 flight aborted without a confirmed safe state \
(docs/exit-codes.md).\n\nStart with: handover check missions/mockup.toml")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Validate a mission file and print a summary of the site, the vehicle and the timing.
    ///
    /// Every problem in the file is reported at once, as `file:line:col: field: what`, with a
    /// fix. The summary ends with a lower bound on the mission time (dwells plus straight-line
    /// rest-to-rest legs), a first check that the horizon is long enough.
    #[command(after_help = "Examples:\n  handover check missions/mockup.toml\n  \
handover check --explain missions/mockup-front.toml   # show the boxes the shorthand derived")]
    Check {
        /// The mission file (TOML, see docs/mission-format.md).
        mission: PathBuf,
        /// Also print every operator's boxes, marking those derived from the shorthand.
        #[arg(long)]
        explain: bool,
    },
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() {
                Exit::BadInput
            } else {
                Exit::Success
            };
            let _ = e.print();
            return code.into();
        }
    };
    match run(cli) {
        Ok(exit) => exit.into(),
        Err(Failure { exit, message }) => {
            if !message.is_empty() {
                eprintln!("{message}");
            }
            exit.into()
        }
    }
}

/// A command that did not succeed: the exit code and what to tell the user.
struct Failure {
    exit: Exit,
    message: String,
}

impl From<LoadError> for Failure {
    fn from(e: LoadError) -> Self {
        match &e {
            LoadError::Io { .. } => Failure {
                exit: Exit::Failure,
                message: format!("error: {e}"),
            },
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
        Failure {
            exit: Exit::Failure,
            message: format!("error: writing output: {e}"),
        }
    }
}

fn run(cli: Cli) -> Result<Exit, Failure> {
    let mut out = std::io::stdout().lock();
    match cli.command {
        Command::Check {
            mission: path,
            explain,
        } => {
            let m = mission::load(&path)?;
            write!(out, "{}", mission::summary(&m))?;
            if explain {
                writeln!(out)?;
                write!(out, "{}", mission::explain(&m))?;
            }
            writeln!(out, "{}: ok", path.display())?;
            Ok(Exit::Success)
        }
    }
}
