//! What a log says about its flight, recomputed from what it recorded: how it ended (the
//! outcome, the vehicle's final state, the events: `ending`), the flown trajectory
//! and its exact mission `rho` (the mission attachment, with the site updates applied in
//! order), energy, tracking error, setpoint jitter, replans, the monitor's lowest prediction;
//! and the exports: the flown trajectory as the trajectory CSV (docs/trajectory-csv.md), the raw MAVLink stream
//! as a `.tlog`.
//!
//! A flight whose samples stop before the horizon (the log was cut short, is damaged, or the
//! flight stopped) is scored only as far as it went, never padded: the flown part, its
//! energy, each operator's task at its end, and the robust satisfaction interval of the
//! mission over it from the online monitor ([`crate::spec::Monitor`]) instead of one `rho`.
//! Samples after a damaged stretch of the log follow a gap in the trajectory and are not
//! scored.

use super::ending;
use crate::flightlog::{Jitter, LogContents, LoggedFrame};
use crate::mission::{self, Mission, Update};
use crate::monitor::flown::FlownPrefix;
use crate::monitor::{Flown, FlownScore};
use crate::spec::{Score, Task, TaskState, Trajectory};
use std::collections::BTreeMap;
use std::fmt;
use std::io::Write;
use std::path::Path;

/// Why a log cannot be summarized.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct SummaryError {
    /// The log.
    pub path: String,
    /// What is missing or wrong.
    pub message: String,
}

/// The flown trajectory as a log has it.
#[derive(Clone, Debug)]
pub enum FlownPart {
    /// Flown to the horizon: the exact score, as the flight's summary gives it.
    Complete(FlownScore),
    /// The samples stop before the horizon: the flown part only.
    Partial(FlownPrefix),
}

impl FlownPart {
    /// The trajectory on the mission grid from mission time 0: `N + 1` rows when complete,
    /// else the flown rows only.
    pub fn trajectory(&self) -> &Trajectory {
        match self {
            FlownPart::Complete(f) => &f.trajectory,
            FlownPart::Partial(p) => &p.trajectory,
        }
    }

    /// Mission time of its last row, s.
    pub fn end(&self) -> f64 {
        let t = self.trajectory();
        t.len().saturating_sub(1) as f64 * t.dt
    }

    /// Whether it covers the whole mission.
    pub fn complete(&self) -> bool {
        matches!(self, FlownPart::Complete(_))
    }

    /// The exact `rho`, when complete.
    pub fn rho(&self) -> Option<f64> {
        match self {
            FlownPart::Complete(f) => Some(f.score.rho),
            FlownPart::Partial(_) => None,
        }
    }

    /// The exact score and its schedule, when complete.
    pub fn score(&self) -> Option<&Score> {
        match self {
            FlownPart::Complete(f) => Some(&f.score),
            FlownPart::Partial(_) => None,
        }
    }

    /// The robust satisfaction interval of the mission: `[rho, rho]` when complete.
    pub fn interval(&self) -> (f64, f64) {
        match self {
            FlownPart::Complete(f) => (f.score.rho, f.score.rho),
            FlownPart::Partial(p) => p.interval,
        }
    }

    /// Energy `E` of the flown rows.
    pub fn energy(&self) -> f64 {
        match self {
            FlownPart::Complete(f) => f.energy,
            FlownPart::Partial(p) => p.energy,
        }
    }

    /// Mission time of the last telemetry sample scored, s.
    pub fn covered(&self) -> f64 {
        match self {
            FlownPart::Complete(f) => f.covered,
            FlownPart::Partial(p) => p.covered,
        }
    }
}

/// Flown samples that follow a gap in the log (a damaged stretch) and are not scored.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Unscored {
    /// How many.
    pub samples: usize,
    /// Mission time of the last sample before the gap (0 when the gap is at the start), s.
    pub from: f64,
    /// Mission time of the first sample after it, s.
    pub to: f64,
}

/// The summary of a log.
#[derive(Clone, Debug)]
pub struct LogSummary {
    /// The contents it was made from.
    pub log: LogContents,
    /// The mission, with the site updates applied.
    pub mission: Mission,
    /// The flown trajectory and its score (`None` when nothing was flown).
    pub flown: Option<FlownPart>,
    /// Flown samples it was made from.
    pub flown_samples: usize,
    /// Flown samples after a gap in the log, not scored.
    pub unscored: Option<Unscored>,
    /// Largest tracking error, m.
    pub max_error: Option<f64>,
    /// Setpoint jitter.
    pub jitter: Option<Jitter>,
    /// The monitor's lowest prediction of `rho`.
    pub min_predicted: Option<f64>,
}

/// The flown samples that can be scored: from the start up to the first gap a damaged
/// stretch of the log leaves in them (consecutive samples more than a sample time apart).
fn scorable(log: &LogContents, dt: f64) -> (usize, Option<Unscored>) {
    let f = &log.flown;
    for c in &log.corrupted {
        let i = c.flown_before;
        if i >= f.len() {
            break;
        }
        let (from, gap) = match i {
            // Nothing before the damage: the start of the flight is lost unless the first
            // sample after it is at mission time 0.
            0 => (0.0, f[0].t > dt),
            _ => (f[i - 1].t, f[i].t - f[i - 1].t > dt),
        };
        if gap {
            let unscored = Unscored {
                samples: f.len() - i,
                from,
                to: f[i].t,
            };
            return (i, Some(unscored));
        }
    }
    (f.len(), None)
}

/// JSON has no infinities: they are written as strings.
fn number(x: f64) -> serde_json::Value {
    if x.is_finite() {
        serde_json::json!(x)
    } else if x > 0.0 {
        serde_json::json!("inf")
    } else if x < 0.0 {
        serde_json::json!("-inf")
    } else {
        serde_json::Value::Null
    }
}

fn state_name(s: TaskState) -> &'static str {
    match s {
        TaskState::Served => "served",
        TaskState::InProgress => "now",
        TaskState::Pending => "pending",
    }
}

impl LogSummary {
    /// Summarizes `log`.
    ///
    /// # Errors
    /// The mission attachment is missing or does not load, or an update does not apply.
    pub fn of(log: LogContents) -> Result<Self, SummaryError> {
        let bad = |message: String| SummaryError {
            path: log.path.display().to_string(),
            message: match log.corrupted.first() {
                Some(c) => format!("{message} (the file is corrupted {c})"),
                None => message,
            },
        };
        let file = log
            .meta("handover", "mission_file")
            .ok_or_else(|| bad("no \"handover\" metadata: not a flight log of handover".into()))?
            .to_string();
        let bytes = log
            .attachment(&file)
            .ok_or_else(|| bad(format!("the mission attachment {file} is missing")))?;
        let text = std::str::from_utf8(bytes)
            .map_err(|_| bad(format!("the mission attachment {file} is not UTF-8")))?;
        let label = format!("{}:{file}", log.path.display());
        let mut m = match log.meta("handover", "fleet_vehicle") {
            None => mission::parse(text, &label).map_err(|e| bad(e.to_string()))?,
            // One vehicle's log of a fleet's flight: its part of the fleet's mission.
            Some(name) => {
                let f = mission::parse_fleet(text, &label).map_err(|e| bad(e.to_string()))?;
                let serves: Vec<&str> = log.meta("handover", "serves").map_or_else(Vec::new, |s| {
                    s.split(',').filter(|x| !x.is_empty()).collect()
                });
                let v = f
                    .vehicles
                    .iter()
                    .find(|v| v.name == name)
                    .ok_or_else(|| bad(format!("the fleet has no vehicle {name}")))?;
                let u: Vec<bool> = v
                    .mission
                    .operators
                    .iter()
                    .map(|o| serves.contains(&o.name.as_str()))
                    .collect();
                v.mission.serving(&u)
            }
        };
        for u in &log.updates {
            let (_, up) = Update::parse(&u.line)
                .map_err(|e| bad(format!("site update at {:.2} s: {e}", u.t)))?;
            m = m
                .apply(&up)
                .map_err(|e| bad(format!("site update at {:.2} s: {e}", u.t)))?;
        }
        let (usable, unscored) = scorable(&log, m.timing.sample_time);
        let mut flown = Flown::default();
        for s in &log.flown[..usable] {
            flown.push(
                s.t,
                crate::coord::Enu::from_array(s.p),
                crate::coord::Enu::from_array(s.v),
            );
        }
        let part = if flown.covers(&m) {
            Some(FlownPart::Complete(
                flown.score(&m).map_err(|e| bad(e.to_string()))?,
            ))
        } else {
            let p = flown.score_prefix(&m).map_err(|e| bad(e.to_string()))?;
            (!p.trajectory.is_empty()).then_some(FlownPart::Partial(p))
        };
        let max_error = log.flown.iter().map(|s| s.error).reduce(f64::max);
        // No period spans a damaged stretch: the setpoints lost there were sent.
        let gaps: Vec<usize> = log.corrupted.iter().map(|c| c.setpoints_before).collect();
        let periods: Vec<f64> = log
            .setpoints
            .windows(2)
            .enumerate()
            .filter(|(i, w)| !w[1].first && !gaps.contains(&(i + 1)))
            .map(|(_, w)| w[1].boot - w[0].boot)
            .collect();
        let rate = log
            .meta("handover", "rate")
            .and_then(|r| r.parse::<f64>().ok())
            .unwrap_or(50.0);
        let jitter = Jitter::of(&periods, log.setpoints.len() as u64, rate);
        let min_predicted = log
            .monitor
            .iter()
            .filter_map(|x| x.rho_predicted)
            .reduce(f64::min);
        Ok(LogSummary {
            mission: m,
            flown: part,
            flown_samples: usable,
            unscored,
            max_error,
            jitter,
            min_predicted,
            log,
        })
    }

    /// The summary as one JSON object (the keys of the text summary; numbers unrounded,
    /// infinities as the strings `"inf"` and `"-inf"`).
    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::json;
        let l = &self.log;
        let m = &self.mission;
        let dt = m.timing.sample_time;
        let flown = self.flown.as_ref().map(|f| {
            let (lo, hi) = f.interval();
            let mut o = json!({
                "samples": self.flown_samples,
                "covered": f.covered(),
                "span": [0.0, f.end()],
                "horizon": m.timing.horizon,
                "complete": f.complete(),
                "rho": f.rho(),
                "rho_interval": [number(lo), number(hi)],
                "energy": f.energy(),
                "unscored": self.unscored.map(|u| json!({
                    "samples": u.samples, "from": u.from, "to": u.to,
                })),
            });
            match f {
                FlownPart::Complete(f) => {
                    o["tasks"] = f
                        .score
                        .schedule
                        .iter()
                        .map(|s| {
                            json!({
                                "kind": s.task.kind(),
                                "name": s.task.name(m),
                                "start": s.start as f64 * dt,
                                "robustness": s.value,
                            })
                        })
                        .collect();
                }
                FlownPart::Partial(p) => {
                    o["operators"] = p
                        .operators
                        .iter()
                        .enumerate()
                        .map(|(q, (state, since))| {
                            json!({
                                "name": Task::Handover(q).name(m),
                                "state": state_name(*state),
                                "served_by": since,
                            })
                        })
                        .collect();
                    o["tools_left"] = json!(p.tools_left);
                }
            }
            o
        });
        let mut o = json!({
            "log": l.path.display().to_string(),
            "truncated": l.truncated.as_ref().map(|t| json!({
                "message": t.to_string(),
                "at_byte": t.at,
                "size": t.size,
                "data_complete": t.data_complete,
            })),
            "corrupted": l.corrupted.iter().map(|c| json!({
                "message": c.to_string(),
                "at_byte": c.at,
                "resumed_at_byte": c.resumed,
            })).collect::<Vec<_>>(),
            "mission": m.name,
            "duration": l.span.map_or(0.0, |(a, b)| (b - a) as f64 / 1e9),
            "metadata": l.metadata,
            "topics": l.counts,
            "attachments": l.attachments.iter().map(|a| a.0.clone()).collect::<Vec<_>>(),
            "plans": l.plans.iter().map(|p| json!({
                "version": p.version, "reason": p.reason, "t0": p.t0, "rho": p.rho,
            })).collect::<Vec<_>>(),
            "updates": l.updates.iter().map(|u| json!({"t": u.t, "what": u.what})).collect::<Vec<_>>(),
            "events": l.events.len(),
            "warnings": l.events.iter().filter(|e| e.1).map(|e| e.2.clone()).collect::<Vec<_>>(),
            "jitter": self.jitter.map(|j| json!({
                "sent": j.sent, "rate": j.rate, "median_ms": j.median_ms,
                "p99_ms": j.p99_ms, "max_ms": j.max_ms,
            })),
            "max_error": self.max_error,
            "tracking": self.max_error.map(|max| json!({
                "rms": (l.flown.iter().map(|s| s.error * s.error).sum::<f64>()
                    / l.flown.len() as f64).sqrt(),
                "max": max,
            })),
            "min_predicted": self.min_predicted,
            "flown": flown,
            "horizon": m.timing.horizon,
            "span": self.flown.as_ref().map(|f| [0.0, f.end()]),
            "rho": self.flown.as_ref().and_then(FlownPart::rho),
            "rho_exact": self.flown.as_ref().and_then(FlownPart::score).map(|s| s.method.is_exact()),
            "rho_interval": self.flown.as_ref().map(|f| {
                let (lo, hi) = f.interval();
                [number(lo), number(hi)]
            }),
        });
        for (k, v) in ending::json(l, m.timing.horizon, dt) {
            o[k] = v;
        }
        o
    }

    /// The flown trajectory as the trajectory CSV (docs/trajectory-csv.md) (what `eval --trace` reads): its flown
    /// rows only when it stops before the horizon.
    pub fn csv(&self) -> Option<String> {
        self.flown.as_ref().map(|f| f.trajectory().to_csv())
    }

    /// Messages of each type in the raw stream, both ways.
    pub fn frame_counts(&self) -> BTreeMap<String, u64> {
        let mut c = BTreeMap::new();
        for f in &self.log.frames {
            *c.entry(f.name.clone()).or_default() += 1;
        }
        c
    }

    /// Writes the raw MAVLink stream, both ways in log order, as a `.tlog`: each frame
    /// preceded by its time, microseconds since the Unix epoch, big-endian `u64` (the format
    /// of MAVProxy and QGroundControl).
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn write_tlog(&self, path: &Path) -> std::io::Result<u64> {
        let mut frames: Vec<&LoggedFrame> = self.log.frames.iter().collect();
        frames.sort_by_key(|f| f.ns);
        let tmp = path.with_extension("tlog.partial");
        let mut w = std::io::BufWriter::new(std::fs::File::create(&tmp)?);
        for f in &frames {
            w.write_all(&(f.ns / 1000).to_be_bytes())?;
            w.write_all(&f.bytes)?;
        }
        w.into_inner().map_err(|e| e.into_error())?.sync_all()?;
        std::fs::rename(&tmp, path)?;
        Ok(frames.len() as u64)
    }
}

/// The text summary with every event listed ([`LogSummary::with_events`]).
pub struct WithEvents<'a>(&'a LogSummary);

impl fmt::Display for WithEvents<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.write(f, true)
    }
}

impl fmt::Display for LogSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.write(f, false)
    }
}

impl LogSummary {
    /// The text summary with every event, in order, with its time since the log's first
    /// message and its mission time while flying (`inspect --events`), instead of the
    /// warnings only.
    pub fn with_events(&self) -> WithEvents<'_> {
        WithEvents(self)
    }

    fn write(&self, f: &mut fmt::Formatter<'_>, all_events: bool) -> fmt::Result {
        let l = &self.log;
        let m = &self.mission;
        writeln!(f, "log: {}", l.path.display())?;
        const SHOWN: usize = 5;
        for c in l.corrupted.iter().take(SHOWN) {
            match c.at {
                Some(_) => writeln!(f, "CORRUPTED {c}")?,
                None => writeln!(f, "CORRUPTED: {c}")?,
            }
        }
        if l.corrupted.len() > SHOWN {
            writeln!(
                f,
                "CORRUPTED: {} more damaged stretches",
                l.corrupted.len() - SHOWN
            )?;
        }
        let dur = l.span.map_or(0.0, |(a, b)| (b - a) as f64 / 1e9);
        if let Some(t) = &l.truncated {
            writeln!(f, "TRUNCATED: {t}; read up to {dur:.1} s of recording")?;
        }
        writeln!(f, "mission \"{}\"; recorded {dur:.1} s", m.name)?;
        let meta = |k: &str| l.meta("handover", k).unwrap_or("?");
        writeln!(
            f,
            "companion {}, connection {}",
            meta("companion"),
            meta("connection")
        )?;
        match l.metadata.get("vehicle") {
            Some(v) => writeln!(
                f,
                "vehicle: {} firmware {}",
                v.get("autopilot").map_or("?", String::as_str),
                v.get("firmware").map_or("unknown", String::as_str)
            )?,
            None => writeln!(f, "vehicle: never connected")?,
        }
        for line in ending::lines(l, m.timing.horizon, m.timing.sample_time) {
            writeln!(f, "{line}")?;
        }
        if let Some((n, median, max)) = ending::round_trips(l) {
            writeln!(
                f,
                "link round trip (TIMESYNC, in the telemetry): median {median:.1} ms, max {max:.1} ms over {n} measurement{}",
                if n == 1 { "" } else { "s" }
            )?;
        }
        writeln!(f, "topics:")?;
        for (t, n) in &l.counts {
            writeln!(f, "  {t:<20} {n:>7}")?;
        }
        let names: Vec<&str> = l.attachments.iter().map(|a| a.0.as_str()).collect();
        writeln!(f, "attachments: {}", names.join(", "))?;
        for p in &l.plans {
            if p.version == 1 {
                writeln!(f, "plan 1: {} (rho {:.4})", p.reason, p.rho)?;
            } else {
                writeln!(
                    f,
                    "replan {} at {:.2} s: {} (rho {:.4})",
                    p.version, p.t0, p.reason, p.rho
                )?;
            }
        }
        if l.plans.len() <= 1 {
            writeln!(f, "replans: none")?;
        }
        for u in &l.updates {
            writeln!(f, "site update at {:.2} s: {}", u.t, u.what)?;
        }
        let warnings = l.events.iter().filter(|e| e.1).count();
        if all_events {
            writeln!(
                f,
                "events: {} ({warnings} warnings), from the log's first message (+s) and in mission time (t) while flying:",
                l.events.len()
            )?;
            write!(f, "{}", ending::event_lines(l, m.timing.sample_time))?;
        } else {
            writeln!(f, "events: {} ({warnings} warnings)", l.events.len())?;
            for e in l.events.iter().filter(|e| e.1) {
                writeln!(f, "  {}", e.2)?;
            }
        }
        if let Some(j) = &self.jitter {
            writeln!(f, "{j}")?;
        }
        if let Some(e) = self.max_error {
            writeln!(f, "max tracking error {e:.3} m")?;
        }
        if let Some(p) = self.min_predicted {
            writeln!(f, "monitor: lowest predicted rho {p:.3}")?;
        }
        let horizon = m.timing.horizon;
        let Some(fl) = &self.flown else {
            return match self.unscored {
                Some(u) => write!(
                    f,
                    "nothing scored: the flown samples start at {:.2} s, after a damaged part of the log; no rho",
                    u.to
                ),
                None => write!(f, "nothing flown: no rho"),
            };
        };
        let end = fl.end();
        write!(
            f,
            "flown ({} samples), recomputed from the log: covers mission time 0–{end:.2} s of {horizon:.2} s",
            self.flown_samples
        )?;
        if fl.complete() {
            writeln!(f)?;
        } else {
            writeln!(f, "; the rest is not in the log")?;
        }
        if let Some(u) = self.unscored {
            writeln!(
                f,
                "  {} flown samples after a damaged part of the log (nothing between {:.2} s and {:.2} s) are not scored",
                u.samples, u.from, u.to
            )?;
        }
        match fl {
            FlownPart::Complete(fl) => {
                for l in fl.task_lines(m) {
                    writeln!(f, "{l}")?;
                }
                writeln!(f, "flown energy E = {:.2}", fl.energy)?;
                write!(f, "{}", fl.score.rho_line(4))
            }
            FlownPart::Partial(p) => write!(f, "{}", p.lines(m).join("\n")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flown_samples_after_a_gap_the_damage_left_are_not_scored() {
        use crate::flightlog::records::FlownSample;
        use crate::flightlog::Corruption;
        let sample = |i: u32| FlownSample {
            t: f64::from(i) * 0.02,
            p: [0.0; 3],
            v: [0.0; 3],
            error: 0.0,
        };
        // Samples 0..100, then the damage, then 150..200: 1.02 s missing.
        let mut log = LogContents {
            flown: (0..100).chain(150..200).map(sample).collect(),
            ..LogContents::default()
        };
        let damage = |flown_before| Corruption {
            at: Some(1000),
            resumed: Some(2000),
            why: "a chunk that does not read".into(),
            flown_before,
            setpoints_before: 0,
        };
        log.corrupted = vec![damage(100)];
        let (n, u) = scorable(&log, 0.05);
        assert_eq!(n, 100);
        let u = u.unwrap();
        assert_eq!(u.samples, 50);
        assert!((u.from - 1.98).abs() < 1e-12 && (u.to - 3.0).abs() < 1e-12);
        // Damage where no flown sample was lost cuts nothing: before the first one (which is
        // at mission time 0), after the last one, or between two a sample period apart.
        log.flown = (0..200).map(sample).collect();
        for before in [0, 120, 200] {
            log.corrupted = vec![damage(before)];
            assert_eq!(scorable(&log, 0.05), (200, None), "{before}");
        }
        // The start lost: nothing to score from mission time 0.
        log.flown = (40..200).map(sample).collect();
        log.corrupted = vec![damage(0)];
        let (n, u) = scorable(&log, 0.05);
        assert_eq!(n, 0);
        assert_eq!(u.unwrap().samples, 160);
    }
}
