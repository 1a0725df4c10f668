//! The `handover` command: parses the arguments ([`cli`]) and hands each subcommand to its
//! runner; how it ended becomes the exit code in one place ([`cli::exit`]).

mod cli;

use clap::Parser;
use cli::{exit, fly, logs, plan, sim, Command};
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = match cli::Cli::try_parse() {
        Ok(args) => args,
        Err(e) => return exit::usage(e),
    };
    let ran = match args.command {
        Command::Check(a) => plan::check(a),
        Command::Spec(a) => plan::spec(a),
        Command::Tour(a) => plan::tour(a),
        Command::Plan(a) => plan::plan(*a),
        Command::Eval(a) => plan::eval(a),
        Command::Sim(a) => sim::sim(*a),
        Command::Fly(a) => fly::fly(*a),
        Command::Demo(a) => fly::demo(*a),
        Command::Plot(a) => logs::plot(a),
        Command::Inspect(a) => logs::inspect(a),
    };
    exit::finish(ran)
}
