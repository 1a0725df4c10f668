//! Where and when a flight was aborted or held, from its log: the outcome the flight records
//! at its end (`/outcome`), and the warnings of a lost link that came back, each placed at the
//! flown sample of its mission time.

use crate::coord::Enu;
use crate::flightlog::records::said;
use crate::flightlog::LogContents;

/// What happened at a [`Halt`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HaltKind {
    /// The flight ended early: the companion landed or returned the vehicle, or a pilot,
    /// the autopilot's failsafe or a lost link had it.
    Aborted,
    /// The vehicle held where it was: the flight ended holding, or a lost link came back and
    /// the companion held before flying on.
    Held,
}

/// Where and when a flight stopped flying its plan.
#[derive(Clone, Debug, PartialEq)]
pub struct Halt {
    /// Aborted or held.
    pub kind: HaltKind,
    /// Mission time, s (`None`: before mission time 0, in the take-off or on the way to the
    /// start).
    pub t: Option<f64>,
    /// Where the vehicle was then, mission frame (`None`: not known).
    pub p: Option<Enu>,
    /// Why, in the flight's words.
    pub why: String,
}

/// The last flown sample at or before mission time `t`: its time and position.
fn flown_until(log: &LogContents, t: f64) -> Option<(f64, Enu)> {
    log.flown
        .iter()
        .rev()
        .find(|s| s.t <= t + 1e-6)
        .map(|s| (s.t, Enu::from_array(s.p)))
}

/// The holds of the lost links that came back: each at the mission time its clock stopped.
fn link_holds(log: &LogContents) -> Vec<Halt> {
    let ev = &log.events;
    ev.iter()
        .enumerate()
        .filter(|(_, e)| e.1)
        .filter_map(|(i, e)| {
            let rest = e.2.strip_prefix(said::LINK_LOST)?;
            let t: f64 = rest.split(' ').next()?.parse().ok()?;
            let back = ev[i + 1..]
                .iter()
                .take_while(|e| !e.2.starts_with(said::LINK_LOST))
                .any(|e| e.2 == said::LINK_BACK);
            back.then(|| Halt {
                kind: HaltKind::Held,
                t: Some(t),
                p: flown_until(log, t).map(|(_, p)| p),
                why: "the link was lost; held when it came back, then flew on".into(),
            })
        })
        .collect()
}

/// How the flight ended, when it was aborted: at its last flown sample (none when it ended
/// before mission time 0).
fn end(log: &LogContents) -> Option<Halt> {
    let o = log.outcome.as_ref()?;
    if o.outcome != "aborted" {
        return None;
    }
    let kind = if o.action.as_deref() == Some("hold") {
        HaltKind::Held
    } else {
        HaltKind::Aborted
    };
    let last = log.flown.last().map(|s| (s.t, Enu::from_array(s.p)));
    Some(Halt {
        kind,
        t: last.map(|l| l.0),
        p: last.map(|l| l.1),
        why: o.reason.clone().unwrap_or_default(),
    })
}

/// Every halt of the flight in `log`, in mission time order (one before mission time 0
/// first).
pub fn halts(log: &LogContents) -> Vec<Halt> {
    let mut v = link_holds(log);
    v.extend(end(log));
    v.sort_by(|a, b| {
        let t = |h: &Halt| h.t.unwrap_or(f64::NEG_INFINITY);
        t(a).total_cmp(&t(b))
    });
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flightlog::records::{FlownSample, OutcomeMsg};

    fn log(events: &[(bool, &str)], outcome: Option<[(&str, &str); 3]>) -> LogContents {
        let sample = |i: u32| FlownSample {
            t: f64::from(i) * 0.05,
            p: [f64::from(i), 0.0, 1.0],
            v: [0.0; 3],
            error: 0.0,
        };
        let mut l = LogContents {
            flown: (0..100).map(sample).collect(),
            events: events
                .iter()
                .enumerate()
                .map(|(i, (w, s))| (i as u64, *w, s.to_string()))
                .collect(),
            ..LogContents::default()
        };
        if let Some(o) = outcome {
            let get = |k: &str| o.iter().find(|(x, _)| *x == k).map(|(_, v)| v.to_string());
            l.outcome = Some(OutcomeMsg {
                outcome: get("outcome").unwrap_or_default(),
                reason: get("why"),
                safety: "confirmed".into(),
                vehicle: String::new(),
                panic: None,
                action: get("action"),
                last: None,
            });
        }
        l
    }

    #[test]
    fn an_aborted_flight_halts_at_its_last_flown_sample_and_a_link_that_came_back_held() {
        let lost = format!("{}2.00 s (no heartbeat for 2 s): ...", said::LINK_LOST);
        let l = log(
            &[
                (true, &lost),
                (false, said::LINK_BACK),
                (false, "replan ..."),
            ],
            Some([
                ("outcome", "aborted"),
                ("why", "interrupted (Ctrl-C)"),
                ("action", "land"),
            ]),
        );
        let h = halts(&l);
        assert_eq!(h.len(), 2, "{h:?}");
        assert_eq!(h[0].kind, HaltKind::Held);
        assert_eq!(h[0].t, Some(2.0));
        assert_eq!(h[0].p, Some(Enu::new(40.0, 0.0, 1.0)));
        assert_eq!(h[1].kind, HaltKind::Aborted);
        assert_eq!(h[1].why, "interrupted (Ctrl-C)");
        assert!((h[1].t.unwrap() - 4.95).abs() < 1e-9);
        assert_eq!(h[1].p, Some(Enu::new(99.0, 0.0, 1.0)));
    }

    #[test]
    fn a_flight_that_ends_holding_is_held_and_a_completed_one_has_no_halt() {
        let held = [("outcome", "aborted"), ("why", "x"), ("action", "hold")];
        assert_eq!(halts(&log(&[], Some(held)))[0].kind, HaltKind::Held);
        let done = [("outcome", "completed"), ("why", ""), ("action", "land")];
        assert!(halts(&log(&[], Some(done))).is_empty());
        // A link lost for good is no hold: the end says how it ended.
        let lost = format!("{}2.00 s (...)", said::LINK_LOST);
        assert!(halts(&log(&[(true, &lost)], None)).is_empty());
    }
}
