//! What a log says about its flight, recomputed from what it recorded: the flown trajectory
//! and its exact mission `rho` (the mission attachment, with the site updates applied in
//! order), energy, tracking error, setpoint jitter, replans, the monitor's lowest prediction;
//! and the exports: the flown trajectory as the semantics page's CSV, the raw MAVLink stream
//! as a `.tlog`.

use super::read::LogContents;
use crate::mission::{self, Mission, Update};
use crate::monitor::{Flown, FlownScore};
use std::collections::BTreeMap;
use std::fmt;
use std::io::Write;
use std::path::Path;

/// Setpoint timing, in autopilot time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jitter {
    /// Setpoints sent.
    pub sent: u64,
    /// The rate asked for, Hz.
    pub rate: f64,
    /// Median of `|period - 1/rate|`, ms.
    pub median_ms: f64,
    /// 99th percentile, ms.
    pub p99_ms: f64,
    /// Maximum, ms.
    pub max_ms: f64,
}

impl Jitter {
    /// Jitter of `periods` (s) against `rate`.
    pub fn of(periods: &[f64], sent: u64, rate: f64) -> Option<Self> {
        if periods.is_empty() {
            return None;
        }
        let mut dev: Vec<f64> = periods
            .iter()
            .map(|p| (p - 1.0 / rate).abs() * 1000.0)
            .collect();
        dev.sort_by(f64::total_cmp);
        let q = |f: f64| dev[((dev.len() - 1) as f64 * f).round() as usize];
        Some(Jitter {
            sent,
            rate,
            median_ms: q(0.5),
            p99_ms: q(0.99),
            max_ms: dev[dev.len() - 1],
        })
    }
}

impl fmt::Display for Jitter {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "setpoints: {} at {:.0} Hz of autopilot time; jitter |period - {:.0} ms|: median {:.2} ms, p99 {:.2} ms, max {:.2} ms",
            self.sent,
            self.rate,
            1000.0 / self.rate,
            self.median_ms,
            self.p99_ms,
            self.max_ms
        )
    }
}

/// Why a log cannot be summarized.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct SummaryError {
    /// The log.
    pub path: String,
    /// What is missing or wrong.
    pub message: String,
}

/// The summary of a log.
#[derive(Clone, Debug)]
pub struct LogSummary {
    /// The contents it was made from.
    pub log: LogContents,
    /// The mission, with the site updates applied.
    pub mission: Mission,
    /// The flown trajectory's exact score (`None` when nothing was flown).
    pub flown: Option<FlownScore>,
    /// Largest tracking error, m.
    pub max_error: Option<f64>,
    /// Setpoint jitter.
    pub jitter: Option<Jitter>,
    /// The monitor's lowest prediction of `rho`.
    pub min_predicted: Option<f64>,
}

impl LogSummary {
    /// Summarizes `log`.
    ///
    /// # Errors
    /// The mission attachment is missing or does not load, or an update does not apply.
    pub fn of(log: LogContents) -> Result<Self, SummaryError> {
        let bad = |message: String| SummaryError {
            path: log.path.display().to_string(),
            message,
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
        let mut m = mission::parse(text, &label).map_err(|e| bad(e.to_string()))?;
        for u in &log.updates {
            let (_, up) = Update::parse(&u.line)
                .map_err(|e| bad(format!("site update at {:.2} s: {e}", u.t)))?;
            m = m
                .apply(&up)
                .map_err(|e| bad(format!("site update at {:.2} s: {e}", u.t)))?;
        }
        let mut flown = Flown::default();
        for s in &log.flown {
            flown.push(
                s.t,
                mission::Enu::from_array(s.p),
                mission::Enu::from_array(s.v),
            );
        }
        let score = if flown.is_empty() {
            None
        } else {
            Some(flown.score(&m).map_err(|e| bad(e.to_string()))?)
        };
        let max_error = log.flown.iter().map(|s| s.error).reduce(f64::max);
        let periods: Vec<f64> = log
            .setpoints
            .windows(2)
            .filter(|w| !w[1].first)
            .map(|w| w[1].boot - w[0].boot)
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
            flown: score,
            max_error,
            jitter,
            min_predicted,
            log,
        })
    }

    /// The summary as one JSON object (the keys of the text summary; numbers unrounded).
    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::json;
        let l = &self.log;
        let m = &self.mission;
        let flown = self.flown.as_ref().map(|f| {
            json!({
                "samples": l.flown.len(),
                "covered": f.covered,
                "rho": f.score.rho,
                "energy": f.energy,
                "tasks": f.score.schedule.iter().map(|s| json!({
                    "kind": s.task.kind(),
                    "name": s.task.name(m),
                    "start": s.start as f64 * m.timing.sample_time,
                    "robustness": s.value,
                })).collect::<Vec<_>>(),
            })
        });
        json!({
            "log": l.path.display().to_string(),
            "truncated": l.truncated,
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
            "min_predicted": self.min_predicted,
            "flown": flown,
            "rho": self.flown.as_ref().map(|f| f.score.rho),
        })
    }

    /// The flown trajectory as the semantics page's CSV (what `eval --trace` reads).
    pub fn csv(&self) -> Option<String> {
        self.flown.as_ref().map(|f| f.trajectory.to_csv())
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
        let mut frames: Vec<&super::read::LoggedFrame> = self.log.frames.iter().collect();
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

impl fmt::Display for LogSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let l = &self.log;
        let m = &self.mission;
        writeln!(f, "log: {}", l.path.display())?;
        if let Some(t) = &l.truncated {
            writeln!(f, "TRUNCATED: {t}")?;
        }
        let dur = l.span.map_or(0.0, |(a, b)| (b - a) as f64 / 1e9);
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
        writeln!(f, "events: {} ({warnings} warnings)", l.events.len())?;
        for e in l.events.iter().filter(|e| e.1) {
            writeln!(f, "  {}", e.2)?;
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
        match &self.flown {
            Some(fl) => {
                writeln!(
                    f,
                    "flown ({} samples, mission time 0..{:.2} s of {:.2} s), recomputed from the log:",
                    l.flown.len(),
                    fl.covered,
                    m.timing.horizon
                )?;
                for l in fl.task_lines(m) {
                    writeln!(f, "{l}")?;
                }
                writeln!(f, "flown energy E = {:.2}", fl.energy)?;
                write!(f, "rho = {:.4}", fl.score.rho)
            }
            None => write!(f, "nothing flown: no rho"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jitter_is_the_deviation_from_the_period() {
        let j = Jitter::of(&[0.020, 0.021, 0.019, 0.020, 0.030], 6, 50.0).unwrap();
        assert!((j.median_ms - 1.0).abs() < 1e-9);
        assert!((j.max_ms - 10.0).abs() < 1e-9);
        assert!(Jitter::of(&[], 0, 50.0).is_none());
    }
}
