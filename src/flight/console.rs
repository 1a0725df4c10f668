//! What the user sees while flying: events as lines on standard error, and on a terminal a
//! one-line live status rewritten in place. `--quiet` keeps only warnings and errors.

use crate::flightlog::{Record, Recorder};
use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

/// The terminal.
#[derive(Debug)]
pub struct Console {
    quiet: bool,
    tty: bool,
    status_shown: bool,
    last_status: Option<Instant>,
    /// Every event, in order, for the report.
    pub events: Vec<String>,
    log: Recorder,
    /// `NAME: ` before every line on the terminal: a vehicle of a fleet, whose lines mix
    /// with the others' (and no status line, which they would fight over).
    label: String,
}

impl Console {
    /// A console; `quiet` drops informational events and the status line.
    pub fn new(quiet: bool, log: Recorder) -> Self {
        Console {
            quiet,
            tty: std::io::stderr().is_terminal(),
            status_shown: false,
            last_status: None,
            events: Vec::new(),
            log,
            label: String::new(),
        }
    }

    /// This console for vehicle `name` of a fleet: its lines marked with its name, no status
    /// line.
    pub fn for_vehicle(mut self, name: &str) -> Self {
        self.label = format!("{name}: ");
        self.tty = false;
        self
    }

    fn clear(&mut self) {
        if self.status_shown {
            say(format_args!("\r\x1b[2K"));
            self.status_shown = false;
        }
    }

    /// An informational event.
    pub fn event(&mut self, s: &str) {
        self.events.push(s.to_string());
        self.log.record(Record::Event {
            warning: false,
            text: s.to_string(),
        });
        if !self.quiet {
            self.clear();
            say(format_args!("{}{s}\n", self.label));
        }
    }

    /// An event for the log only (acks, mode changes): too many for the terminal.
    pub fn note(&mut self, s: &str) {
        self.log.record(Record::Event {
            warning: false,
            text: s.to_string(),
        });
    }

    /// A warning: shown even when quiet.
    pub fn warn(&mut self, s: &str) {
        self.events.push(format!("warning: {s}"));
        self.log.record(Record::Event {
            warning: true,
            text: s.to_string(),
        });
        self.clear();
        say(format_args!("{}warning: {s}\n", self.label));
    }

    /// The live status line (on a terminal, at most 5 times a second).
    pub fn status(&mut self, s: &str) {
        if self.quiet || !self.tty {
            return;
        }
        if self
            .last_status
            .is_some_and(|t| t.elapsed() < Duration::from_millis(200))
        {
            return;
        }
        self.last_status = Some(Instant::now());
        say(format_args!("\r\x1b[2K{s}"));
        self.status_shown = true;
    }

    /// Ends the status line before the summary.
    pub fn finish(&mut self) {
        self.clear();
    }
}

/// Writes to standard error and ignores failure: a closed pipe or terminal (EPIPE) must never
/// stop a flight. `eprint!` would panic there.
pub fn say(args: std::fmt::Arguments<'_>) {
    let mut e = std::io::stderr().lock();
    let _ = e.write_fmt(args);
    let _ = e.flush();
}
