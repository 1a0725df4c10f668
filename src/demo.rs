//! The demo: a flight against the built-in sim, both in this process, on loopback.
//!
//! [`on_loopback`] wires the two together: the sim binds a free port on loopback and the
//! companion connects to it (`udpout:`; no port is found free, let go and bound again), the
//! flight tells the sim when the plan starts (faults given in mission time, `m+T`), and both
//! sign with the same key. [`fly`] runs the sim in a task, flies, lets the sim run on for
//! [`SETTLE`] seconds of sim time, so that its account shows the vehicle settled in whatever
//! state the flight left it, then stops it.

use crate::flight::{self, FlightReport, FlySettings, PlanSource};
use crate::link::Address;
use crate::mission::Mission;
use crate::sim::{Sim, SimError, SimReport, SimSettings};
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
    let settle = Duration::from_secs_f64(SETTLE / sim.settings().speed.max(0.01));
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let vehicle = tokio::spawn(sim.run(async {
        let _ = stopped.await;
    }));
    let report = flight::fly(m, source, s, cancel).await;
    tokio::time::sleep(settle).await;
    let _ = stop.send(());
    let sim = match vehicle.await {
        Ok(Ok(r)) => SimEnd::Report(r),
        Ok(Err(e)) => SimEnd::Failed(e),
        Err(e) => SimEnd::Abnormal(e.to_string()),
    };
    DemoReport {
        flight: report,
        sim,
    }
}
