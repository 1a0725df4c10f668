//! The `handover` command: parses arguments, calls the library, maps the outcome to an exit
//! code (`docs/exit-codes.md`). Nothing else lives here.

use clap::{Parser, Subcommand};
use handover::exit::Exit;
use handover::mission::{self, LoadError};
use handover::spec;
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
    /// Print the mission's STL formula, exactly what planning, monitoring and scoring check.
    ///
    /// The formula is `safety and (sequence_1 or sequence_2 or ...)` over every valid order of
    /// handovers and refills (written out for up to 4 operators; above that, the formula of one
    /// sequence with a note). Its text syntax is documented in docs/stl.md and parses back.
    #[command(after_help = "Examples:\n  handover spec missions/mockup.toml\n  \
handover spec missions/substation.toml --width 120")]
    Spec {
        /// The mission file.
        mission: PathBuf,
        /// Break lines longer than this many characters.
        #[arg(long, default_value_t = 100)]
        width: usize,
        /// Write every sequence out for up to this many operators.
        #[arg(long, default_value_t = 4)]
        max_operators: usize,
    },
    /// Score a trajectory against a mission: exact robustness, safety, schedule, energy.
    ///
    /// Prints the exact mission robustness rho (docs/stl.md, mission semantics), the safety
    /// margin S, the best sequence with its start times, the energy E, the seed's smooth AGM and
    /// LSE values, and every violation of the vehicle model. The last line is `rho = VALUE`.
    /// Exit 0 when satisfied (rho > 0 and feasible), 3 when not, 2 for bad input.
    #[command(
        after_help = "The trajectory CSV has the header t,x,y,z,vx,vy,vz,ax,ay,az, one row \
per sample from t = 0 to the horizon, in the mission's ENU frame.\n\nExamples:\n  \
handover eval missions/mockup.toml plan.csv\n  \
handover eval missions/mockup.toml flown.csv --trace --json"
    )]
    Eval {
        /// The mission file.
        mission: PathBuf,
        /// The trajectory (CSV).
        trajectory: PathBuf,
        /// Print one JSON object instead of the text report.
        #[arg(long)]
        json: bool,
        /// The CSV is a measured flight: score rho and E, do not check the vehicle model.
        #[arg(long)]
        trace: bool,
        /// Temperature of the reported LSE smooth robustness.
        #[arg(long, default_value_t = 200.0)]
        lse_k: f64,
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

impl From<spec::CsvError> for Failure {
    fn from(e: spec::CsvError) -> Self {
        let exit = match &e {
            spec::CsvError::Io { .. } => Exit::Failure,
            spec::CsvError::Format { .. } => Exit::BadInput,
        };
        Failure {
            exit,
            message: format!("error: {e}"),
        }
    }
}

fn bad_input(message: String) -> Failure {
    Failure {
        exit: Exit::BadInput,
        message: format!("error: {message}"),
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
        Command::Spec {
            mission: path,
            width,
            max_operators,
        } => {
            let m = mission::load(&path)?;
            write!(out, "{}", spec::spec_text(&m, max_operators, width))?;
            Ok(Exit::Success)
        }
        Command::Eval {
            mission: path,
            trajectory,
            json,
            trace,
            lse_k,
        } => {
            let m = mission::load(&path)?;
            let traj = spec::Trajectory::read_csv(&trajectory)?;
            if !(lse_k.is_finite() && lse_k > 0.0) {
                return Err(bad_input(format!(
                    "--lse-k must be a positive number, not {lse_k}"
                )));
            }
            let settings = spec::EvalSettings { trace, lse_k };
            let ev = spec::evaluate(&m, &traj, &settings)
                .map_err(|e| bad_input(format!("{}: {e}", trajectory.display())))?;
            if json {
                writeln!(out, "{}", ev.to_json())?;
            } else {
                writeln!(out, "{ev}")?;
            }
            Ok(if ev.satisfied() {
                Exit::Success
            } else {
                Exit::Unsatisfied
            })
        }
    }
}
