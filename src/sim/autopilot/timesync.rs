//! TIMESYNC (<https://mavlink.io/en/services/timesync.html>): a request (`tc1 = 0`) is
//! answered at once with the autopilot's time since boot in `tc1` (ns, to the microsecond, as
//! both stacks keep it) and `ts1` echoed; and the autopilot asks itself, as often as its
//! [`Rules::timesync_interval`](super::Rules) says, counting the answers that echo its
//! latest request.

use super::Autopilot;
use crate::link::dialect::{self as d, MavMessage as Msg};

/// The autopilot's side of TIMESYNC.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Timesync {
    /// Requests answered.
    pub answered: u64,
    /// Requests sent.
    pub requests: u64,
    /// Of those, answered (the answer echoed the request's `ts1`).
    pub answers: u64,
    /// When the latest request was sent, sim s.
    asked_at: Option<f64>,
    /// Its `ts1`.
    asked: Option<i64>,
}

impl Autopilot {
    /// The autopilot's time, ns since boot, to the microsecond.
    fn time_ns(&self) -> i64 {
        (self.now * 1e6).round() as i64 * 1000
    }

    /// A TIMESYNC from system `from.0`, component `from.1`: a request is answered (addressed
    /// to the requester when the rules say so); an answer to our latest request is counted.
    pub(super) fn timesync(&mut self, from: (u8, u8), t: &d::TIMESYNC_DATA) {
        if t.tc1 != 0 {
            if self.timesync.asked == Some(t.ts1) {
                self.timesync.asked = None;
                self.timesync.answers += 1;
            }
            return;
        }
        let (target_system, target_component) = if self.rules.timesync_reply_addressed {
            from
        } else {
            (0, 0)
        };
        self.timesync.answered += 1;
        self.outbox.push(Msg::TIMESYNC(d::TIMESYNC_DATA {
            tc1: self.time_ns().max(1),
            ts1: t.ts1,
            target_system,
            target_component,
        }));
    }

    /// Our own request, when one is due.
    pub(super) fn timesync_due(&mut self) -> Option<Msg> {
        let every = self.rules.timesync_interval?;
        if self
            .timesync
            .asked_at
            .is_some_and(|t| self.now - t + 1e-9 < every)
        {
            return None;
        }
        // ArduPilot adds its system id, to tell its own requests' answers from others'.
        let tag = if self.rules.timesync_tags_system_id {
            i64::from(self.config.system_id)
        } else {
            0
        };
        let ts1 = self.time_ns().max(1) + tag;
        self.timesync.asked_at = Some(self.now);
        self.timesync.asked = Some(ts1);
        self.timesync.requests += 1;
        Some(Msg::TIMESYNC(d::TIMESYNC_DATA {
            tc1: 0,
            ts1,
            target_system: 0,
            target_component: 0,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::super::testkit::fly;
    use super::super::{Autopilot, AutopilotConfig, Personality};
    use crate::link::dialect::{self as d, MavMessage as Msg};

    fn syncs(out: &[Msg]) -> Vec<d::TIMESYNC_DATA> {
        out.iter()
            .filter_map(|m| match m {
                Msg::TIMESYNC(t) => Some(t.clone()),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn both_personalities_answer_a_request_at_once_with_their_time() {
        for p in [Personality::Px4, Personality::ArduPilot] {
            let mut ap = Autopilot::new(AutopilotConfig::new(p));
            fly(&mut ap, 2.5, None);
            let request = d::TIMESYNC_DATA {
                tc1: 0,
                ts1: 123_456_789,
                target_system: 0,
                target_component: 0,
            };
            ap.handle_from((1, 191), &Msg::TIMESYNC(request));
            let out = ap.step(0.004);
            let answers: Vec<_> = syncs(&out).into_iter().filter(|t| t.tc1 != 0).collect();
            assert_eq!(answers.len(), 1, "{p:?}: {out:?}");
            let a = &answers[0];
            assert_eq!(a.ts1, 123_456_789, "{p:?}");
            // Its time since boot, ns: 2.5 s and the step it was answered in.
            assert!(
                (a.tc1 - 2_500_000_000).abs() <= 5_000_000,
                "{p:?}: {}",
                a.tc1
            );
            assert_eq!(a.tc1 % 1000, 0, "to the microsecond");
            let to = (a.target_system, a.target_component);
            match p {
                Personality::Px4 => assert_eq!(to, (1, 191)),
                Personality::ArduPilot => assert_eq!(to, (0, 0)),
            }
            // An answer (tc1 set) is not answered again.
            ap.handle_from((1, 191), &Msg::TIMESYNC(a.clone()));
            let out = ap.step(0.004);
            assert!(syncs(&out).iter().all(|t| t.tc1 == 0), "{p:?}: {out:?}");
        }
    }

    #[test]
    fn each_personality_asks_at_its_own_rate_and_counts_the_answers() {
        for (p, per_10s) in [(Personality::Px4, 100), (Personality::ArduPilot, 1)] {
            let mut ap = Autopilot::new(AutopilotConfig::new(p));
            let out = fly(&mut ap, 10.0 - 0.01, None);
            let asked: Vec<_> = syncs(&out).into_iter().filter(|t| t.tc1 == 0).collect();
            assert_eq!(asked.len(), per_10s, "{p:?}");
            let last = asked.last().unwrap().clone();
            if p == Personality::ArduPilot {
                // Its system id in the last digits.
                assert_eq!(last.ts1 % 1000, 1);
            }
            let answer = d::TIMESYNC_DATA { tc1: 77, ..last };
            ap.handle_from((1, 191), &Msg::TIMESYNC(answer.clone()));
            ap.handle_from((1, 191), &Msg::TIMESYNC(answer));
            assert_eq!(ap.timesync.answers, 1, "{p:?}: one answer per request");
            assert_eq!(ap.timesync.requests, per_10s as u64);
        }
    }
}
