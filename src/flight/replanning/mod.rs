//! What replanning in flight keeps between samples: the replan running in the background,
//! a trigger that came meanwhile, the time of the last one, the slowest replan so far, what
//! the current plan promised, the plan version, the site updates still to apply, and the
//! record of every replan for the summary.
//!
//! Owns that state and nothing else, behind its methods: the plan being flown is the
//! [`Course`]'s, the vehicle is the [`Session`]'s. How a replan is started and taken is in
//! `replan.rs`, site updates in `updates.rs`; each method takes the parts it changes as
//! arguments.
//!
//! [`Course`]: super::course::Course
//! [`Session`]: super::session::Session

mod cost;
mod replan;
mod updates;
mod verdict;

pub(super) use replan::Step;
pub(super) use updates::updates_task;
#[cfg(test)]
pub(super) use verdict::Keep;
pub(super) use verdict::{Cause, Verdict};

use super::clock::Clock;
use super::console::Console;
use crate::mission::{Box3, Mission, Update};
use crate::monitor::Trigger;
use crate::traj::{self, Plan, ReplanFrom};
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;
use tokio::sync::mpsc;

/// The planner of replans in flight (`traj::replan`; tests put in one that fails).
pub(crate) type Replanner =
    fn(&Mission, &ReplanFrom, Option<&Plan>, &traj::TrajSettings) -> Result<Plan, traj::PlanError>;

/// One replan, for the summary.
#[derive(Clone, Debug)]
pub struct ReplanRecord {
    /// Mission time of the trigger, s.
    pub t: f64,
    /// Why.
    pub cause: Cause,
    /// When the trigger fired (wall).
    pub at: Instant,
    /// The plan version it produced, when taken.
    pub version: Option<u64>,
    /// What came of it.
    pub verdict: Verdict,
    /// What came of it, in words, with its numbers.
    pub outcome: String,
}

/// How much lower than the flight's own threads a replan's threads run: the `nice` value
/// they add (Linux: per thread, inherited by the schedule search's workers).
const PLANNING_NICENESS: i32 = 10;

/// `f` run on a thread of its own at a lower priority ([`PLANNING_NICENESS`]), its result
/// returned here (a panic in it resumes here, as if `f` ran inline). Planning in flight is
/// background work: the setpoint stream, the link and an autopilot or simulator sharing the
/// cores come first, and a replan only takes the CPU they leave. Where no thread can be
/// spawned, `f` runs here.
pub(super) fn in_background<R: Send + 'static>(f: impl FnOnce() -> R + Send + 'static) -> R {
    let f = std::sync::Arc::new(std::sync::Mutex::new(Some(f)));
    let run = {
        let f = f.clone();
        move || {
            lower_priority();
            let f = f.lock().ok().and_then(|mut f| f.take());
            f.map(|f| f())
        }
    };
    let spawned = std::thread::Builder::new().name("replan".into()).spawn(run);
    let ran = match spawned {
        Ok(h) => h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)),
        Err(_) => None,
    };
    match ran {
        Some(r) => r,
        None => {
            let f = f.lock().ok().and_then(|mut f| f.take());
            f.expect("the planner ran on neither thread")()
        }
    }
}

/// The calling thread's priority lowered by [`PLANNING_NICENESS`] (a no-op where threads have
/// no priority of their own, or when the system refuses).
fn lower_priority() {
    #[cfg(target_os = "linux")]
    // SAFETY: `gettid` and `setpriority` take and return plain integers; a refusal only
    // leaves the priority as it was.
    unsafe {
        let tid = libc::gettid();
        let now = libc::getpriority(libc::PRIO_PROCESS, tid as libc::id_t);
        libc::setpriority(
            libc::PRIO_PROCESS,
            tid as libc::id_t,
            (now + PLANNING_NICENESS).min(19),
        );
    }
}

/// While a replan runs, against a sim that waits for the planner (`demo
/// --sim-waits-for-plans`): the sim is told the companion plans and the flight's clock stands
/// still, until the planner returns (dropped then, in the planner's thread, however it ends).
pub(super) struct Thinking {
    flag: Arc<AtomicBool>,
    clock: Arc<Mutex<Clock>>,
}

impl Thinking {
    /// Tells the sim and stops the clock.
    pub(super) fn start(flag: Arc<AtomicBool>, clock: Arc<Mutex<Clock>>) -> Self {
        flag.store(true, Ordering::Release);
        if let Ok(mut c) = clock.lock() {
            c.pause(Instant::now());
        }
        Thinking { flag, clock }
    }
}

impl Drop for Thinking {
    fn drop(&mut self) {
        if let Ok(mut c) = self.clock.lock() {
            c.resume(Instant::now());
        }
        self.flag.store(false, Ordering::Release);
    }
}

/// A replan running in the background.
struct Pending {
    handle: tokio::task::JoinHandle<replan::Replanned>,
    /// Why it runs.
    cause: Cause,
    /// When the trigger fired (wall).
    at: Instant,
    /// Mission time of the trigger, s.
    t: f64,
    /// The sample the new plan takes over at.
    k0: usize,
    /// The operators it counts served.
    served: Vec<bool>,
    /// The mission it plans for (a site update meanwhile discards it).
    mission: Mission,
    /// A dwell the replan counts on finishing under the current plan: its box.
    continued: Option<Box3>,
    /// The samples of the rest when it started, and its search's time limit (autopilot
    /// seconds): what its cost is measured against.
    samples: usize,
    search: f64,
}

/// The replanning state of one flight.
pub(in crate::flight) struct Replanning {
    /// The planner.
    replanner: Replanner,
    /// The replan in progress.
    pending: Option<Pending>,
    /// A trigger that came while a replan ran.
    retrigger: Option<Cause>,
    /// Mission time of the last replan's trigger.
    last_replan: f64,
    /// A separation threat was said with replanning off.
    separation_said: bool,
    /// The plan version being flown (0 for the first plan).
    version: u64,
    /// Replans so far.
    replans: Vec<ReplanRecord>,
    /// Triggers seen with replanning off.
    triggers: Vec<(f64, Trigger)>,
    /// Timed site updates not yet applied, by mission time.
    updates: VecDeque<(f64, Update)>,
    /// Site updates from the updates port.
    updates_rx: Option<mpsc::Receiver<String>>,
    /// What replans of this flight cost, in autopilot seconds (the time the vehicle flew on
    /// while they ran).
    cost: cost::ReplanCost,
    /// The prediction a replan could not improve on (no new trigger until it drops).
    kept_at: f64,
    /// The first prediction after the current plan took over: what it promised.
    promised: Option<f64>,
    /// Whether the flight already said it flies a best effort (the rest cannot be met).
    best_effort: bool,
    /// Operators handed over (a fleet's) whose replan has not been judged yet, with the site
    /// before the first of them: taken only when the replan is taken.
    on_trial: Option<(Vec<String>, Mission)>,
    /// Operators handed over and taken (the replan serving them was taken).
    taken: Vec<String>,
}

impl Replanning {
    /// Nothing replanned yet, with planner `replanner`.
    pub(in crate::flight) fn new(replanner: Replanner) -> Self {
        Replanning {
            replanner,
            pending: None,
            retrigger: None,
            last_replan: f64::NEG_INFINITY,
            separation_said: false,
            version: 0,
            replans: Vec::new(),
            triggers: Vec::new(),
            updates: VecDeque::new(),
            updates_rx: None,
            cost: cost::ReplanCost::default(),
            kept_at: f64::INFINITY,
            promised: None,
            best_effort: false,
            on_trial: None,
            taken: Vec::new(),
        }
    }

    /// The timed site updates to apply, sorted by their mission time.
    pub(in crate::flight) fn schedule_updates(&mut self, updates: &[(f64, Update)]) {
        let mut updates = updates.to_vec();
        updates.sort_by(|a, b| a.0.total_cmp(&b.0));
        self.updates = updates.into();
    }

    /// Site update lines arrive on `rx` from now on (the updates port).
    pub(in crate::flight) fn listen(&mut self, rx: mpsc::Receiver<String>) {
        self.updates_rx = Some(rx);
    }

    /// The plan version being flown (0 the first).
    pub(in crate::flight) fn version(&self) -> u64 {
        self.version
    }

    /// The next plan version, now flown.
    pub(in crate::flight) fn advance_version(&mut self) -> u64 {
        self.version += 1;
        self.version
    }

    /// The planner.
    pub(in crate::flight) fn replanner(&self) -> Replanner {
        self.replanner
    }

    /// A replan made outside the monitor's triggers (a resume), for the summary.
    pub(in crate::flight) fn record(&mut self, r: ReplanRecord) {
        self.replans.push(r);
    }

    /// Every replan so far, for the summary.
    pub(in crate::flight) fn records(&self) -> &[ReplanRecord] {
        &self.replans
    }

    /// The triggers seen with replanning off, for the summary.
    pub(in crate::flight) fn triggers(&self) -> Vec<String> {
        self.triggers
            .iter()
            .map(|(t, x)| format!("at {t:.2} s: {x}"))
            .collect()
    }

    /// The rest can no longer be satisfied, but the vehicle keeps clear: it flies on with the
    /// best effort (`--if-unsatisfiable continue`), and says so once.
    pub(in crate::flight) fn keep_serving(&mut self, console: &mut Console, why: &str) {
        if !self.best_effort {
            self.best_effort = true;
            console.warn(&format!(
                "the mission can no longer be satisfied ({why}); serving every worker as well as time allows (--if-unsatisfiable continue)"
            ));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timed_updates_are_applied_in_mission_time_order() {
        let mut r = Replanning::new(traj::replan);
        let u = |name: &str| Update::Operator {
            name: name.into(),
            position: crate::coord::Enu::new(0.0, 0.0, 0.0),
            heading: None,
        };
        r.schedule_updates(&[(5.0, u("b")), (1.0, u("a"))]);
        let at: Vec<f64> = r.updates.iter().map(|(t, _)| *t).collect();
        assert_eq!(at, vec![1.0, 5.0]);
        assert_eq!(r.version, 0);
        assert!(r.pending.is_none() && r.last_replan == f64::NEG_INFINITY);
    }

    #[test]
    #[cfg(target_os = "linux")]
    fn a_replan_runs_below_the_flights_priority_and_its_panic_comes_back() {
        // SAFETY: plain integer calls on the calling thread.
        let nice =
            || unsafe { libc::getpriority(libc::PRIO_PROCESS, libc::gettid() as libc::id_t) };
        let flight = nice();
        let planner = in_background(nice);
        assert_eq!(planner, (flight + PLANNING_NICENESS).min(19));
        // The flight's own thread keeps its priority.
        assert_eq!(nice(), flight);
        let r = std::panic::catch_unwind(|| in_background(|| -> u8 { panic!("a planner bug") }));
        assert!(r.is_err(), "the planner's panic is the caller's");
        assert_eq!(in_background(|| 7), 7);
    }

    #[test]
    fn a_planner_that_panics_still_lets_the_sim_and_the_clock_run_on() {
        let flag = Arc::new(AtomicBool::new(false));
        let clock = Arc::new(Mutex::new(Clock::default()));
        // Two seconds of telemetry at 1x, the last just now.
        let w0 = Instant::now() - std::time::Duration::from_secs(2);
        for i in 0..=20u32 {
            clock.lock().unwrap().observe(
                100 * i,
                w0 + std::time::Duration::from_millis(100 * u64::from(i)),
            );
        }
        let thinking = Thinking::start(flag.clone(), clock.clone());
        assert!(flag.load(Ordering::Acquire));
        let stood = clock.lock().unwrap().now();
        std::thread::sleep(std::time::Duration::from_millis(30));
        assert_eq!(clock.lock().unwrap().now(), stood);
        let ran = std::thread::spawn(move || {
            let _thinking = thinking;
            panic!("a bug in the planner");
        })
        .join();
        assert!(ran.is_err());
        assert!(!flag.load(Ordering::Acquire), "the sim still waits");
        std::thread::sleep(std::time::Duration::from_millis(30));
        assert!(
            clock.lock().unwrap().now() > stood,
            "the clock still stands"
        );
    }
}
