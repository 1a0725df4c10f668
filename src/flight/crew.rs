//! A flight's seat in a fleet flown by one companion (`docs/fleet.md`, "Flying").
//!
//! Every vehicle of a fleet has a flight of its own (its link, its executor, its setpoint
//! stream, its safe state); what they share is a [`Board`], behind a [`Seat`] each:
//!
//! - **one mission time 0**: each flight, at its start, waits at the gate until every other
//!   has reached its own (or left), and all take the same wall instant as mission time 0;
//! - **the others' paths**: each flight posts the plan it flies (every replan taken) and where
//!   it is; a replan of one vehicle keeps `D` from the others' current plans, and from where a
//!   vehicle that left holds ([`Seat::traffic`]);
//! - **separation watched**: each flight predicts, over the next seconds, its own plan against
//!   the others' (each carried by its current deviation from it), and a predicted loss of
//!   separation starts a replan ([`Seat::threat`]);
//! - **covering**: a flight that stops flying the mission posts where it stops and why
//!   ([`Seat::leave`]); whoever owns the fleet hands its unserved operators to the others
//!   through their inboxes ([`Board::hand`]), which each flight applies as a site update.
//!
//! The board holds data only: no flight waits on another but at the gate, and a flight that
//! stalls or ends never stops the others' streams.

use crate::coord::Enu;
use crate::mission::{Traffic, Update};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// Wall time between the last vehicle reaching the gate and mission time 0: every flight sees
/// the gate open before it is due.
pub const GATE_LEAD: Duration = Duration::from_millis(300);

/// How long a separation prediction looks ahead, mission seconds.
pub const SEPARATION_LOOKAHEAD: f64 = 2.0;

/// Where a vehicle of the fleet is in its flight.
#[derive(Clone, Debug, PartialEq)]
pub enum Phase {
    /// Connecting, preparing, taking off, on its way to the start.
    Preparing,
    /// At its start, waiting for the others.
    AtStart,
    /// Flying the mission.
    Flying,
    /// Flown to the end of the mission.
    Done,
    /// Left the mission (dropped, a lost link, a pilot, a refusal, an abort), for the reason
    /// given; `at` is where it stopped, mission frame, when known. It holds, lands or returns
    /// there: a keep-out point for the others.
    Left {
        /// Where it stopped.
        at: Option<Enu>,
        /// Why.
        why: String,
    },
}

/// One vehicle on the board.
#[derive(Clone, Debug)]
pub struct Member {
    /// Its name.
    pub name: String,
    /// Where it is in its flight.
    pub phase: Phase,
    /// The plan it flies: positions at the mission's samples `0, 1, ...` (mission frame).
    pub path: Vec<Enu>,
    /// Where it was last, at mission time `t`: `(t, position, velocity)`.
    pub at: Option<(f64, Enu, Enu)>,
    /// Every position heard during the mission, `(t, position)`: the flown paths the fleet's
    /// score and separation are computed on.
    pub trace: Vec<(f64, Enu)>,
    /// The operators it is to serve now (its own, and those handed to it).
    pub operators: Vec<String>,
    /// The operators it has served, in order.
    pub served: Vec<String>,
    /// Site updates for it, from the fleet's owner: operators handed over.
    pub inbox: Vec<Update>,
    /// Operators handed to it that it declined (no replan with them met every task) or
    /// released (a later replan with them failed one of its own), not yet seen by the owner.
    pub declined: Vec<String>,
}

/// What the fleet's flights share.
#[derive(Debug)]
pub struct Board {
    /// The vehicles, in the fleet's order.
    pub members: Vec<Member>,
    /// `D`, metres.
    pub separation: f64,
    /// The mission's sample time, s.
    pub sample_time: f64,
    /// The wall instant of mission time 0, once every vehicle reached its start or left.
    pub release: Option<Instant>,
}

impl Board {
    /// A board for vehicles `names` keeping `separation` metres, each starting with its
    /// operators, on a mission sampled every `sample_time` s.
    pub fn new(names: &[(String, Vec<String>)], separation: f64, sample_time: f64) -> Self {
        Board {
            members: names
                .iter()
                .map(|(n, ops)| Member {
                    name: n.clone(),
                    phase: Phase::Preparing,
                    path: Vec::new(),
                    at: None,
                    trace: Vec::new(),
                    operators: ops.clone(),
                    served: Vec::new(),
                    inbox: Vec::new(),
                    declined: Vec::new(),
                })
                .collect(),
            separation,
            sample_time,
            release: None,
        }
    }

    /// Hands operator `name` to vehicle `to`: it goes into `to`'s inbox, applied at its next
    /// sample as a site update.
    pub fn hand(&mut self, name: &str, to: usize) {
        let m = &mut self.members[to];
        m.operators.push(name.to_string());
        m.inbox.push(Update::Serve {
            name: name.to_string(),
        });
    }

    /// Vehicle `i` left the mission at `at` (else where it was last), for `why`; the first
    /// reason stays.
    pub fn leave(&mut self, i: usize, at: Option<Enu>, why: &str) {
        let m = &mut self.members[i];
        if !matches!(m.phase, Phase::Left { .. }) {
            m.phase = Phase::Left {
                at: at.or(m.at.map(|a| a.1)),
                why: why.to_string(),
            };
        }
    }

    /// Whether vehicle `i` is still in the air on the mission (at its start or flying).
    pub fn active(&self, i: usize) -> bool {
        matches!(
            self.members[i].phase,
            Phase::Preparing | Phase::AtStart | Phase::Flying
        )
    }
}

/// A flight's handle on the fleet's board: the board, and which vehicle it is.
#[derive(Clone, Debug)]
pub struct Seat {
    board: Arc<Mutex<Board>>,
    index: usize,
}

impl Seat {
    /// Vehicle `index` of `board`.
    pub fn new(board: Arc<Mutex<Board>>, index: usize) -> Self {
        Seat { board, index }
    }

    /// This vehicle's name.
    pub fn name(&self) -> String {
        self.with(|b| b.members[self.index].name.clone())
    }

    fn lock(&self) -> MutexGuard<'_, Board> {
        // A panic while holding the board leaves data only: read on.
        self.board.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn with<R>(&self, f: impl FnOnce(&mut Board) -> R) -> R {
        f(&mut self.lock())
    }

    /// At the start: notes it, and returns the wall instant of mission time 0 once every
    /// vehicle is at its start or gone ([`GATE_LEAD`] after the last arrived), `None` while
    /// the gate is shut.
    pub fn at_gate(&self) -> Option<Instant> {
        self.with(|b| {
            if b.members[self.index].phase == Phase::Preparing {
                b.members[self.index].phase = Phase::AtStart;
            }
            if b.release.is_none() && b.members.iter().all(|m| m.phase != Phase::Preparing) {
                b.release = Some(Instant::now() + GATE_LEAD);
            }
            b.release
        })
    }

    /// Flying the mission from now.
    pub fn flying(&self) {
        self.with(|b| b.members[self.index].phase = Phase::Flying);
    }

    /// Flown to the end.
    pub fn done(&self) {
        self.with(|b| {
            if b.members[self.index].phase == Phase::Flying {
                b.members[self.index].phase = Phase::Done;
            }
        });
    }

    /// Left the mission at `at`, for `why` (the first reason stays).
    pub fn leave(&self, at: Option<Enu>, why: &str) {
        self.with(|b| b.leave(self.index, at, why));
    }

    /// The plan flown from now: its positions at the mission's samples.
    pub fn post_plan(&self, path: &[Enu]) {
        self.with(|b| b.members[self.index].path = path.to_vec());
    }

    /// Where the vehicle is at mission time `t`.
    pub fn post_position(&self, t: f64, p: Enu, v: Enu) {
        self.with(|b| {
            let m = &mut b.members[self.index];
            m.at = Some((t, p, v));
            m.trace.push((t, p));
        });
    }

    /// The operators served so far, by name, in order.
    pub fn post_served(&self, names: Vec<String>) {
        self.with(|b| b.members[self.index].served = names);
    }

    /// Declines operator `name`, handed to it: it is not this vehicle's to serve.
    pub fn decline(&self, name: &str) {
        self.with(|b| {
            let m = &mut b.members[self.index];
            m.operators.retain(|o| o != name);
            m.declined.push(name.to_string());
        });
    }

    /// The updates handed to this vehicle since last asked.
    pub fn take_inbox(&self) -> Vec<Update> {
        self.with(|b| std::mem::take(&mut b.members[self.index].inbox))
    }

    /// The others as traffic for a plan of this vehicle (mission time from 0): each flying
    /// vehicle's current plan, each that left where it stopped, each done where its plan
    /// ends. A vehicle not yet known (no plan, no position) is left out.
    pub fn traffic(&self) -> Vec<Traffic> {
        self.with(|b| {
            b.members
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != self.index)
                .filter_map(|(_, m)| keep_clear(m, b.separation))
                .map(|(t, _)| t)
                .collect()
        })
    }

    /// The least separation margin of path `own` (positions at the mission's samples) from
    /// sample `from` to its end against the others' posted plans, undisturbed,
    ///
    /// ```text
    /// min over k >= from, others q of |own(k) - q(k)|_2 - D
    /// ```
    ///
    /// (a vehicle that left: where it stopped; a plan held at its last sample beyond its
    /// end). With `yielding`, only the vehicles this one yields to count: those before it in
    /// the fleet's order, and those that left (two vehicles that replan at once each keep
    /// clear of the other's old plan, and may meet on the new: the later in the order moves).
    /// Returns the margin, the other's name and the mission time.
    pub fn clearance(
        &self,
        own: &[Enu],
        from: usize,
        yielding: bool,
    ) -> Option<(f64, String, f64)> {
        let b = self.lock();
        let dt = b.sample_time;
        let mut worst = Worst::default();
        for (i, m) in b.members.iter().enumerate() {
            if i == self.index {
                continue;
            }
            let t = match keep_clear(m, b.separation) {
                Some((t, Clear::Stopped)) => t,
                Some((_, Clear::Plan)) if yielding && i > self.index => continue,
                Some((t, Clear::Plan)) => t,
                Some((_, Clear::Position)) | None => continue,
            };
            for (k, p) in own.iter().enumerate().skip(from) {
                worst.note(t.clearance(k, *p), &t.name, k as f64 * dt);
            }
        }
        worst.0
    }

    /// A predicted loss of separation: over the next [`SEPARATION_LOOKAHEAD`] s from mission
    /// time `t`, this vehicle along `own` (its plan at the mission's samples) and every other
    /// along its plan, each carried by its deviation from its plan now,
    ///
    /// ```text
    /// min over k in [t, t + L] of |(own(k) + e_own) - (q(k) + e_q)|_2 - D  <  0
    /// ```
    ///
    /// (a vehicle that left: where it stopped). Returns the least margin, the other's name and
    /// the mission time, when it is below 0.
    pub fn threat(&self, t: f64, own: &[Enu], here: Enu) -> Option<(f64, String, f64)> {
        if own.is_empty() {
            return None;
        }
        let b = self.lock();
        let dt = b.sample_time;
        let k0 = (t / dt).floor().max(0.0) as usize;
        let k1 = k0 + (SEPARATION_LOOKAHEAD / dt).ceil() as usize;
        let at = |k: usize| own[k.min(own.len() - 1)];
        let e_own = here - at(k0);
        let mut worst = Worst::default();
        for (i, m) in b.members.iter().enumerate() {
            if i == self.index || m.phase == Phase::Preparing {
                continue;
            }
            // A plan is carried by the other's deviation from it now; a point stays put.
            let (q, e) = match (keep_clear(m, b.separation), m.at) {
                (Some((q, Clear::Plan)), Some((_, p, _))) => {
                    let e = p - q.at(k0);
                    (q, e)
                }
                (Some((_, Clear::Plan)), None) | (None, _) => continue,
                (Some((q, _)), _) => (q, Enu::default()),
            };
            for k in k0..=k1 {
                worst.note(q.clearance(k, at(k) + e_own - e), &q.name, k as f64 * dt);
            }
        }
        worst.0.filter(|w| w.0 < 0.0)
    }
}

/// What the others keep clear of vehicle `m`: where it stopped, once it left; else the plan
/// it flies; else where it is. `None` while nothing of it is known.
fn keep_clear(m: &Member, separation: f64) -> Option<(Traffic, Clear)> {
    let (p, kind) = match &m.phase {
        Phase::Left { at, .. } => (vec![at.or(m.at.map(|a| a.1))?], Clear::Stopped),
        _ if !m.path.is_empty() => (m.path.clone(), Clear::Plan),
        _ => (vec![m.at?.1], Clear::Position),
    };
    let t = Traffic {
        name: m.name.clone(),
        p,
        separation,
    };
    Some((t, kind))
}

/// Which of [`keep_clear`]'s answers it is.
enum Clear {
    /// Where a vehicle that left stopped.
    Stopped,
    /// The plan it flies.
    Plan,
    /// Where it is (no plan posted yet).
    Position,
}

/// The least separation margin seen, with the other's name and the mission time.
#[derive(Default)]
struct Worst(Option<(f64, String, f64)>);

impl Worst {
    fn note(&mut self, margin: f64, name: &str, t: f64) {
        if self.0.as_ref().is_none_or(|w| margin < w.0) {
            self.0 = Some((margin, name.to_string(), t));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn board() -> Arc<Mutex<Board>> {
        let names = vec![
            ("a".to_string(), vec!["ho1".to_string()]),
            ("b".to_string(), vec!["ho2".to_string()]),
        ];
        Arc::new(Mutex::new(Board::new(&names, 1.0, 0.1)))
    }

    #[test]
    fn the_gate_opens_once_every_vehicle_is_at_its_start_or_gone() {
        let b = board();
        let (a, c) = (Seat::new(b.clone(), 0), Seat::new(b.clone(), 1));
        assert!(a.at_gate().is_none(), "b is still preparing");
        c.leave(None, "take-off refused");
        let open = a.at_gate().expect("b left: the gate opens");
        assert!(
            open > Instant::now(),
            "mission time 0 is ahead of every flight"
        );
        assert_eq!(a.at_gate(), Some(open), "one instant for every flight");
    }

    #[test]
    fn a_vehicle_that_left_is_traffic_where_it_stopped_and_a_threat_within_d() {
        let b = board();
        let (a, c) = (Seat::new(b.clone(), 0), Seat::new(b.clone(), 1));
        let path: Vec<Enu> = (0..50)
            .map(|k| Enu::new(k as f64 * 0.1, 0.0, 1.0))
            .collect();
        a.post_plan(&path);
        a.flying();
        c.flying();
        c.post_plan(&[Enu::new(3.0, 3.0, 1.0)]);
        c.post_position(1.0, Enu::new(3.0, 3.0, 1.0), Enu::default());
        assert!(a.threat(1.0, &path, path[10]).is_none(), "3 m apart");
        c.leave(Some(Enu::new(2.2, 0.0, 1.0)), "dropped");
        let t = a.traffic();
        assert_eq!(t.len(), 1);
        assert_eq!(t[0].p, vec![Enu::new(2.2, 0.0, 1.0)]);
        // At 1 s, a is at x = 1.0 and heads to x = 3.0 within 2 s: it passes within D.
        let (margin, who, at) = a.threat(1.0, &path, path[10]).expect("a threat");
        assert_eq!(who, "b");
        assert!(margin < -0.9 && (at - 2.2).abs() < 0.05, "{margin} at {at}");
    }

    #[test]
    fn a_handed_operator_lands_in_the_inbox_once() {
        let b = board();
        let a = Seat::new(b.clone(), 0);
        b.lock().unwrap().hand("ho2", 0);
        assert_eq!(a.take_inbox(), vec![Update::Serve { name: "ho2".into() }]);
        assert!(a.take_inbox().is_empty());
        assert_eq!(b.lock().unwrap().members[0].operators, vec!["ho1", "ho2"]);
    }
}
