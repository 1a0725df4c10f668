//! The demo: a flight against the built-in sim, both in this process, on loopback.
//!
//! [`on_loopback`] wires the two together: the sim binds a free port on loopback and the
//! companion connects to it (`udpout:`; no port is found free, let go and bound again), the
//! flight tells the sim when the plan starts (faults given in mission time, `m+T`), and both
//! sign with the same key. [`fly`] runs the sim in a task, flies, lets the sim run on for
//! [`SETTLE`] seconds of sim time, so that its account shows the vehicle settled in whatever
//! state the flight left it, then stops it. [`fly_fleet`] does the same for a fleet: one sim
//! per vehicle, each on its own port with its own faults, and the fleet flown by
//! [`crate::fleet::fly`].

use crate::fleet::{self, FleetReport, FleetSettings};
use crate::flight::{self, FlightReport, FlySettings, PlanSource};
use crate::link::Address;
use crate::mission::{Fleet, Mission};
use crate::sim::{Sim, SimError, SimReport, SimSettings};
use crate::traj::FleetPlan;
use std::time::Duration;
use tokio_util::sync::CancellationToken;

/// Sim seconds the sim runs on after the flight ends.
pub const SETTLE: f64 = 3.0;

/// How the demo went: the flight's report and the sim's own account.
#[derive(Debug)]
pub struct DemoReport {
    /// The flight, as `fly` reports it.
    pub flight: FlightReport,
    /// The sim's account of the vehicle at the end.
    pub sim: SimEnd,
}

/// How the sim ended.
#[derive(Debug)]
pub enum SimEnd {
    /// It ran to the end and says what it saw.
    Report(SimReport),
    /// It stopped with an error.
    Failed(SimError),
    /// Its task ended abnormally (a panic), with what the runtime said.
    Abnormal(String),
}

/// The sim, bound on loopback, and the flight's settings wired to it, with the signing key
/// `key` on both sides.
///
/// # Errors
/// The sim cannot bind its socket.
pub fn on_loopback(
    mut sim: SimSettings,
    mut fly: FlySettings,
    key: Option<[u8; 32]>,
) -> Result<(Sim, FlySettings), SimError> {
    sim.signing_key = key;
    let sim = Sim::on_loopback(sim)?;
    let at = sim.udp_addr().map_err(|source| SimError::Socket {
        bind: sim.settings().bind,
        source,
    })?;
    fly.mission_start = Some(sim.settings().autopilot.mission_start.0.clone());
    fly.connect = Address::UdpOut(at);
    fly.signing_key = key;
    Ok((sim, fly))
}

/// Flies mission `m` against the sim: the sim in a task, the flight until it ends or `cancel`
/// turns true, [`SETTLE`] sim seconds, then the sim is stopped and its account taken.
pub async fn fly(
    m: &Mission,
    source: PlanSource,
    sim: Sim,
    s: FlySettings,
    cancel: CancellationToken,
) -> DemoReport {
    let running = Running::start(vec![sim]);
    let report = flight::fly(m, source, s, cancel).await;
    let sim = running.settle().await.pop().expect("one sim");
    DemoReport {
        flight: report,
        sim,
    }
}

/// How a fleet's demo went: the fleet's report and each sim's account, in the fleet's order.
#[derive(Debug)]
pub struct FleetDemoReport {
    /// The fleet, as [`fleet::fly`] reports it.
    pub fleet: FleetReport,
    /// Each vehicle's sim at the end.
    pub sims: Vec<SimEnd>,
}

/// Flies fleet `f` with its plan against one sim per vehicle (`sims`, each wired to its
/// vehicle's settings in `s` by [`on_loopback`]): the sims in tasks, the fleet until every
/// flight ends or `cancel` turns true, [`SETTLE`] sim seconds, then every sim is stopped.
pub async fn fly_fleet(
    f: &Fleet,
    plan: &FleetPlan,
    sims: Vec<Sim>,
    s: FleetSettings,
    cancel: CancellationToken,
) -> FleetDemoReport {
    let running = Running::start(sims);
    let report = fleet::fly(f, plan, s, cancel).await;
    FleetDemoReport {
        fleet: report,
        sims: running.settle().await,
    }
}

/// A sim running in its task.
type SimTask = tokio::task::JoinHandle<Result<SimReport, SimError>>;

/// Sims running in tasks, until [`Running::settle`].
struct Running {
    settle: Duration,
    each: Vec<(tokio::sync::oneshot::Sender<()>, SimTask)>,
}

impl Running {
    fn start(sims: Vec<Sim>) -> Self {
        let speed = sims
            .iter()
            .map(|s| s.settings().speed)
            .fold(f64::INFINITY, f64::min);
        let settle = Duration::from_secs_f64(SETTLE / speed.clamp(0.01, 1e6));
        let each = sims
            .into_iter()
            .map(|sim| {
                let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
                let task = tokio::spawn(sim.run(async {
                    let _ = stopped.await;
                }));
                (stop, task)
            })
            .collect();
        Running { settle, each }
    }

    /// Lets the sims run on [`SETTLE`] sim seconds, stops them, and takes their accounts.
    async fn settle(self) -> Vec<SimEnd> {
        tokio::time::sleep(self.settle).await;
        let mut out = Vec::new();
        for (stop, task) in self.each {
            let _ = stop.send(());
            out.push(match task.await {
                Ok(Ok(r)) => SimEnd::Report(r),
                Ok(Err(e)) => SimEnd::Failed(e),
                Err(e) => SimEnd::Abnormal(e.to_string()),
            });
        }
        out
    }
}
