//! How a logged flight ended, from what the log recorded: the outcome and the safe state the
//! flight recorded at its end (`/outcome`), the vehicle's last state (that record's, or the
//! last telemetry when the log ends before it), where the flown samples stop, the events in
//! order with their times, and the link's round trip from the telemetry.

use crate::flightlog::records::{FlownSample, OutcomeMsg, Telemetry};
use crate::flightlog::LogContents;
use serde_json::{json, Value};
use std::fmt::Write;

/// The vehicle's last state in the log, and whether the flight recorded it at its end (else
/// it is the last telemetry sample read).
pub fn final_state(log: &LogContents) -> Option<(&Telemetry, bool)> {
    match log.outcome.as_ref().and_then(|o| o.last.as_ref()) {
        Some(t) => Some((t, true)),
        None => log.telemetry.last().map(|t| (t, false)),
    }
}

/// The last flown sample, and whether it is before the horizon (more than half a sample
/// time short of it).
pub fn stopped(log: &LogContents, horizon: f64, dt: f64) -> Option<(&FlownSample, bool)> {
    log.flown.last().map(|s| (s, s.t + dt / 2.0 < horizon))
}

fn xyz(p: [f64; 3]) -> String {
    format!("({:.2}, {:.2}, {:.2})", p[0], p[1], p[2])
}

/// The outcome line: `outcome: completed`, `outcome: aborted: WHY`, `outcome: did not fly:
/// WHY`, or why the log does not say.
pub fn outcome_line(log: &LogContents) -> String {
    match &log.outcome {
        Some(o) => match &o.reason {
            Some(why) => format!("outcome: {}: {why}", o.outcome),
            None => format!("outcome: {}", o.outcome),
        },
        None if log.truncated.is_some() || !log.corrupted.is_empty() => {
            "outcome: not recorded (the log ends before the flight did, or lost it)".into()
        }
        None => "outcome: not recorded in this log".into(),
    }
}

/// The safe state the flight recorded: `safety: ...` as the flight's summary said it.
fn safety_line(o: &OutcomeMsg) -> String {
    match o.safety.as_str() {
        "not confirmed" => format!("safety: SAFE STATE NOT CONFIRMED: {}", o.vehicle),
        _ => format!("safety: {}", o.vehicle),
    }
}

/// The vehicle's state in words: mode, armed, where (mission frame, or local NED before the
/// mission was placed), and when (autopilot time).
fn state_words(t: &Telemetry) -> String {
    let armed = if t.armed { "armed" } else { "disarmed" };
    let at = match t.position {
        Some(p) => format!("at {} m (mission frame)", xyz(p)),
        None => format!("at local NED {} m", xyz(t.ned)),
    };
    format!("{}, {armed}, {at}, autopilot time {:.2} s", t.mode, t.boot)
}

/// The lines on how the flight ended: outcome, safety, final state, where the flown samples
/// stop.
pub fn lines(log: &LogContents, horizon: f64, dt: f64) -> Vec<String> {
    let mut out = vec![outcome_line(log)];
    if let Some(o) = &log.outcome {
        out.push(safety_line(o));
        if let Some(p) = &o.panic {
            out.push(format!(
                "internal error (a bug in the companion, caught): {p}"
            ));
        }
    }
    match final_state(log) {
        Some((t, true)) => out.push(format!("final state: {}", state_words(t))),
        Some((t, false)) => out.push(format!(
            "final state (the last telemetry in the log): {}",
            state_words(t)
        )),
        None => out.push("final state: no telemetry in the log".into()),
    }
    match stopped(log, horizon, dt) {
        Some((s, before)) => out.push(format!(
            "stopped at mission time {:.2} s of {horizon:.2} s, at {} m: {}",
            s.t,
            xyz(s.p),
            if before {
                "before the horizon"
            } else {
                "the whole mission flown"
            }
        )),
        None => out.push("stopped: no flown sample (mission time 0 was never reached)".into()),
    }
    out
}

/// Mission time at log time `ns`, from the flown samples around it (`at`: their log times,
/// in step): interpolated between the two neighbours, when they are consecutive (at most
/// 2.5 sample times and a second of log time apart); `None` before the first, after the last
/// or across a gap (a lost link, a damaged stretch).
pub fn mission_time(flown: &[FlownSample], at: &[u64], ns: u64, dt: f64) -> Option<f64> {
    let n = flown.len().min(at.len());
    let at = &at[..n];
    let i = at.partition_point(|&a| a < ns);
    if i < n && at[i] == ns {
        return Some(flown[i].t);
    }
    if i == 0 || i == n {
        return None;
    }
    let (a, b) = (&flown[i - 1], &flown[i]);
    let (na, nb) = (at[i - 1], at[i]);
    if b.t - a.t > 2.5 * dt || nb - na > 1_000_000_000 {
        return None;
    }
    let w = (ns - na) as f64 / (nb - na) as f64;
    Some(a.t + w * (b.t - a.t))
}

/// Each event: seconds since the log's first message, mission time when flying, warning,
/// text.
pub fn events(log: &LogContents, dt: f64) -> Vec<(f64, Option<f64>, bool, &str)> {
    let start = log.span.map_or(0, |s| s.0);
    log.events
        .iter()
        .map(|(ns, warning, text)| {
            (
                ns.saturating_sub(start) as f64 / 1e9,
                mission_time(&log.flown, &log.flown_at, *ns, dt),
                *warning,
                text.as_str(),
            )
        })
        .collect()
}

/// The event list as text, one event a line, indented.
pub fn event_lines(log: &LogContents, dt: f64) -> String {
    let mut s = String::new();
    for (t, m, warning, text) in events(log, dt) {
        let mission = m.map_or(String::new(), |m| format!("t = {m:.2} s"));
        let w = if warning { "warning: " } else { "" };
        let _ = writeln!(s, "  +{t:9.3} s  {mission:<12}  {w}{text}");
    }
    s
}

/// The link's round trips as the telemetry recorded them (each distinct measurement once):
/// count, median and max, ms.
pub fn round_trips(log: &LogContents) -> Option<(usize, f64, f64)> {
    let mut v: Vec<f64> = Vec::new();
    for x in log.telemetry.iter().filter_map(|t| t.link_rtt_ms) {
        if v.last() != Some(&x) {
            v.push(x);
        }
    }
    if v.is_empty() {
        return None;
    }
    let n = v.len();
    v.sort_by(f64::total_cmp);
    Some((n, v[n / 2], v[n - 1]))
}

fn state_json(t: &Telemetry, at_end: bool) -> Value {
    json!({
        "recorded_at_end": at_end,
        "boot": t.boot,
        "mode": t.mode,
        "armed": t.armed,
        "position": t.position,
        "ned": t.ned,
    })
}

/// The JSON keys of how the flight ended: `outcome`, `final_state`, `stopped`, `event_list`,
/// `link_rtt_ms`.
pub fn json(log: &LogContents, horizon: f64, dt: f64) -> Vec<(&'static str, Value)> {
    let outcome = log.outcome.as_ref().map(|o| {
        json!({
            "outcome": o.outcome,
            "reason": o.reason,
            "safety": o.safety,
            "vehicle": o.vehicle,
            "panic": o.panic,
            "action": o.action,
        })
    });
    let stopped = stopped(log, horizon, dt).map(|(s, before)| {
        json!({"t": s.t, "position": s.p, "horizon": horizon, "before_horizon": before})
    });
    let events: Vec<Value> = events(log, dt)
        .into_iter()
        .map(|(t, m, warning, text)| {
            json!({"t": t, "mission_t": m, "warning": warning, "text": text})
        })
        .collect();
    let rtt = round_trips(log)
        .map(|(n, median, max)| json!({"measured": n, "median": median, "max": max}));
    vec![
        ("outcome", outcome.unwrap_or(Value::Null)),
        (
            "final_state",
            final_state(log).map_or(Value::Null, |(t, e)| state_json(t, e)),
        ),
        ("stopped", stopped.unwrap_or(Value::Null)),
        ("event_list", Value::Array(events)),
        ("link_rtt_ms", rtt.unwrap_or(Value::Null)),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t: f64) -> FlownSample {
        FlownSample {
            t,
            p: [0.0; 3],
            v: [0.0; 3],
            error: 0.0,
        }
    }

    #[test]
    fn an_events_mission_time_is_read_between_consecutive_samples_only() {
        // Samples every 0.02 s of mission time, 10 ms of log time apart (a sim at 2x), then
        // a pause of 3 s of log time (a lost link) with the mission clock stopped.
        let mut flown: Vec<FlownSample> = (0..5).map(|k| sample(0.02 * f64::from(k))).collect();
        let mut at: Vec<u64> = (0..5).map(|k| 1_000_000_000 + k * 10_000_000).collect();
        flown.push(sample(0.10));
        at.push(4_050_000_000);
        let t = |ns| mission_time(&flown, &at, ns, 0.02);
        assert_eq!(t(1_000_000_000), Some(0.0));
        assert!((t(1_015_000_000).unwrap() - 0.03).abs() < 1e-12);
        assert_eq!(t(999_999_999), None, "before the first sample");
        assert_eq!(t(2_000_000_000), None, "in the pause");
        assert_eq!(t(4_050_000_000), Some(0.10));
        assert_eq!(t(5_000_000_000), None, "after the last");
        // A log without the samples' times gives none.
        assert_eq!(mission_time(&flown, &[], 1_000_000_000, 0.02), None);
    }

    #[test]
    fn a_log_without_an_outcome_says_why_and_falls_back_on_the_telemetry() {
        let tel = Telemetry {
            boot: 12.5,
            ned: [1.0, 2.0, -3.0],
            ned_velocity: [0.0; 3],
            position: None,
            geodetic: None,
            attitude: None,
            battery: None,
            mode: "OFFBOARD".into(),
            armed: true,
            link_rtt_ms: Some(3.0),
        };
        let mut log = LogContents {
            telemetry: vec![tel.clone(), tel],
            ..LogContents::default()
        };
        let l = lines(&log, 23.0, 0.05);
        assert_eq!(l[0], "outcome: not recorded in this log");
        assert_eq!(
            l[1],
            "final state (the last telemetry in the log): OFFBOARD, armed, at local NED (1.00, 2.00, -3.00) m, autopilot time 12.50 s"
        );
        assert_eq!(
            l[2],
            "stopped: no flown sample (mission time 0 was never reached)"
        );
        assert_eq!(round_trips(&log), Some((1, 3.0, 3.0)));
        log.truncated = Some(crate::flightlog::Truncation {
            size: 10,
            at: 10,
            data_complete: false,
            why: "cut".into(),
        });
        assert!(outcome_line(&log).contains("the log ends before the flight did"));
    }
}
