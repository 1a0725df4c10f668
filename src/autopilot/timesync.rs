//! The link's round-trip time, over MAVLink's TIMESYNC (<https://mavlink.io/en/services/timesync.html>).
//!
//! One message does both ways: a request has `tc1 = 0` and the sender's time in `ts1`; the
//! answer echoes `ts1` and puts the answerer's time in `tc1`, addressed to the requester. The
//! companion asks about once a second and times the answers (RTT = now − `ts1`, both its own
//! clock, so no clock offset enters); PX4 and ArduPilot answer. Both also ask themselves (PX4
//! streams requests at 10 Hz on an onboard link, ArduPilot every 10 s), and the companion
//! answers them with its own time, as MAVSDK and MAVROS do.
//!
//! The companion's time is nanoseconds of a monotonic clock since the link opened: a wall
//! clock that steps would make a round trip negative.

use crate::link::dialect as d;
use crate::link::{Header, Message};
use std::collections::VecDeque;
use std::fmt;
use std::time::{Duration, Instant};

/// Requests remembered for their answers: an answer to an older one is ignored.
const OUTSTANDING: usize = 8;

/// The companion's side of TIMESYNC: the requests it sent, the round trips of their answers,
/// and the autopilot's requests it answered.
#[derive(Clone, Debug)]
pub struct Timesync {
    /// Our system and component id.
    us: (u8, u8),
    /// Time 0 of our clock.
    epoch: Instant,
    /// The `ts1` of our latest requests, oldest first.
    outstanding: VecDeque<i64>,
    /// Every round trip measured, in order.
    round_trips: Vec<Duration>,
    /// Requests sent.
    requests: u64,
    /// The other side's requests answered.
    answered: u64,
}

/// What TIMESYNC measured over a flight.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoundTrips {
    /// Requests sent.
    pub requests: u64,
    /// Of those, answered.
    pub answers: u64,
    /// The latest round trip (`None` without an answer, as the two below).
    pub latest: Option<Duration>,
    /// The median round trip.
    pub median: Option<Duration>,
    /// The largest round trip.
    pub max: Option<Duration>,
    /// The autopilot's own requests the companion answered.
    pub answered: u64,
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1000.0
}

impl fmt::Display for RoundTrips {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.median, self.max) {
            (Some(med), Some(max)) => write!(
                f,
                "link round trip (TIMESYNC): median {:.1} ms, max {:.1} ms; {} of {} requests answered",
                ms(med),
                ms(max),
                self.answers,
                self.requests
            )?,
            _ => write!(
                f,
                "link round trip (TIMESYNC): none of {} requests answered",
                self.requests
            )?,
        }
        write!(
            f,
            "; {} of the autopilot's requests answered",
            self.answered
        )
    }
}

impl Timesync {
    /// Nothing sent yet, as system `us.0`, component `us.1`, with our clock starting at
    /// `epoch`.
    pub fn new(us: (u8, u8), epoch: Instant) -> Self {
        Timesync {
            us,
            epoch,
            outstanding: VecDeque::new(),
            round_trips: Vec::new(),
            requests: 0,
            answered: 0,
        }
    }

    /// Our time at `at`, ns: never 0, which would read as a request.
    fn stamp(&self, at: Instant) -> i64 {
        let ns = at.saturating_duration_since(self.epoch).as_nanos();
        i64::try_from(ns).unwrap_or(i64::MAX).max(1)
    }

    /// A request stamped `at` (broadcast: the autopilot answers it); [`Timesync::sent`]
    /// once it is on the wire.
    pub fn request(&self, at: Instant) -> Message {
        Message::TIMESYNC(d::TIMESYNC_DATA {
            tc1: 0,
            ts1: self.stamp(at),
            target_system: 0,
            target_component: 0,
        })
    }

    /// Notes that request `m` was sent: its answer is awaited.
    pub fn sent(&mut self, m: &Message) {
        let Message::TIMESYNC(t) = m else {
            return;
        };
        self.outstanding.push_back(t.ts1);
        if self.outstanding.len() > OUTSTANDING {
            self.outstanding.pop_front();
        }
        self.requests += 1;
    }

    /// Takes in a message received at `at`: for a request to us, the answer to send; for an
    /// answer to one of our requests, its round trip is kept. Anything else (another
    /// message, a request or answer for someone else, an answer to no request of ours, our
    /// own request heard back) is ignored.
    pub fn take(&mut self, h: &Header, m: &Message, at: Instant) -> Option<Message> {
        let Message::TIMESYNC(t) = m else {
            return None;
        };
        let (sys, comp) = self.us;
        let for_us = (t.target_system == 0 || t.target_system == sys)
            && (t.target_component == 0 || t.target_component == comp);
        let ours = h.system_id == u32::from(sys) && h.component_id == comp;
        if ours {
            return None;
        }
        if t.tc1 == 0 {
            // A request: answered when it is addressed to us (or to everyone).
            if !for_us {
                return None;
            }
            self.answered += 1;
            return Some(Message::TIMESYNC(d::TIMESYNC_DATA {
                tc1: self.stamp(at),
                ts1: t.ts1,
                target_system: u8::try_from(h.system_id).unwrap_or(0),
                target_component: h.component_id,
            }));
        }
        // An answer is ours when it echoes one of our requests' times, whatever its target:
        // PX4 (main, 2025) leaves the answer's target fields uninitialised.
        let i = self.outstanding.iter().position(|x| *x == t.ts1)?;
        self.outstanding.remove(i);
        let rtt = self.stamp(at).saturating_sub(t.ts1).max(0);
        self.round_trips
            .push(Duration::from_nanos(u64::try_from(rtt).unwrap_or(0)));
        None
    }

    /// The latest round trip measured.
    pub fn latest(&self) -> Option<Duration> {
        self.round_trips.last().copied()
    }

    /// What was measured so far (`None` before the first request).
    pub fn summary(&self) -> Option<RoundTrips> {
        if self.requests == 0 {
            return None;
        }
        let mut sorted = self.round_trips.clone();
        sorted.sort();
        Some(RoundTrips {
            requests: self.requests,
            answers: self.round_trips.len() as u64,
            latest: self.latest(),
            median: sorted.get(sorted.len() / 2).copied(),
            max: sorted.last().copied(),
            answered: self.answered,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn from(system_id: u32, component_id: u8) -> Header {
        Header {
            system_id,
            component_id,
            sequence: 0,
        }
    }

    fn data(m: &Message) -> d::TIMESYNC_DATA {
        match m {
            Message::TIMESYNC(t) => t.clone(),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn an_answer_to_our_request_is_a_round_trip_of_our_own_clock() {
        let t0 = Instant::now();
        let mut s = Timesync::new((1, 191), t0);
        let m = s.request(t0 + Duration::from_millis(100));
        s.sent(&m);
        let req = data(&m);
        assert_eq!(req.tc1, 0);
        assert!(req.ts1 > 0);
        // The autopilot's clock is elsewhere: only ts1, ours, counts.
        let answer = Message::TIMESYNC(d::TIMESYNC_DATA {
            tc1: 987_654_321_000,
            ts1: req.ts1,
            target_system: 1,
            target_component: 191,
        });
        let at = t0 + Duration::from_millis(112);
        assert!(s.take(&from(1, 1), &answer, at).is_none());
        assert_eq!(s.latest(), Some(Duration::from_millis(12)));
        // The same answer again, or an answer to a request we never sent: nothing.
        assert!(s.take(&from(1, 1), &answer, at).is_none());
        let stray = Message::TIMESYNC(d::TIMESYNC_DATA {
            ts1: 5,
            ..data(&answer)
        });
        s.take(&from(1, 1), &stray, at);
        let sum = s.summary().unwrap();
        assert_eq!((sum.requests, sum.answers), (1, 1));
        assert_eq!(sum.median, Some(Duration::from_millis(12)));
        assert!(sum.to_string().contains("median 12.0 ms"), "{sum}");
        // PX4 leaves its answer's target fields as they happen to be: the echoed time is
        // what makes it ours.
        let m = s.request(t0 + Duration::from_millis(200));
        s.sent(&m);
        let garbled = Message::TIMESYNC(d::TIMESYNC_DATA {
            tc1: 1,
            ts1: data(&m).ts1,
            target_system: 77,
            target_component: 3,
        });
        s.take(&from(1, 1), &garbled, t0 + Duration::from_millis(205));
        assert_eq!(s.latest(), Some(Duration::from_millis(5)));
    }

    #[test]
    fn the_autopilots_request_is_answered_with_our_time_and_addressed_to_it() {
        let t0 = Instant::now();
        let mut s = Timesync::new((1, 191), t0);
        let req = Message::TIMESYNC(d::TIMESYNC_DATA {
            tc1: 0,
            ts1: 42_000_000_001,
            target_system: 0,
            target_component: 0,
        });
        let a = data(
            &s.take(&from(1, 1), &req, t0 + Duration::from_secs(2))
                .unwrap(),
        );
        assert_eq!(a.ts1, 42_000_000_001);
        assert_eq!(a.tc1, 2_000_000_000);
        assert_eq!((a.target_system, a.target_component), (1, 1));
        // A request for another component, or our own heard back, is not answered.
        let other = Message::TIMESYNC(d::TIMESYNC_DATA {
            target_system: 1,
            target_component: 190,
            ..data(&req)
        });
        assert!(s.take(&from(1, 1), &other, t0).is_none());
        assert!(s.take(&from(1, 191), &req, t0).is_none());
        assert_eq!(s.summary(), None, "no request of ours yet");
        let m = s.request(t0);
        s.sent(&m);
        let sum = s.summary().unwrap();
        assert_eq!((sum.answered, sum.answers), (1, 0));
        assert!(
            sum.to_string().contains("none of 1 requests answered"),
            "{sum}"
        );
    }

    #[test]
    fn only_the_latest_requests_are_remembered() {
        let t0 = Instant::now();
        let mut s = Timesync::new((1, 191), t0);
        let first = data(&s.request(t0 + Duration::from_secs(1)));
        for k in 1..=(OUTSTANDING as u64 + 1) {
            let m = s.request(t0 + Duration::from_secs(k));
            s.sent(&m);
        }
        let late = Message::TIMESYNC(d::TIMESYNC_DATA { tc1: 1, ..first });
        s.take(&from(1, 1), &late, t0 + Duration::from_secs(20));
        assert_eq!(s.latest(), None);
    }
}
