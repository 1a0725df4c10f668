//! The demo: a flight against the built-in sim, both in this process, on loopback.
//!
//! [`on_loopback`] wires the two together: the sim sends to the companion's loopback port,
//! the flight tells the sim when the plan starts (faults given in mission time, `m+T`), and
//! both sign with the same key. [`fly`] runs the sim in a task, flies, lets the sim run on for
//! [`SETTLE`] seconds of sim time, so that its account shows the vehicle settled in whatever
//! state the flight left it, then stops it.

use crate::flight::{self, FlightReport, FlySettings, PlanSource};
use crate::link::Address;
use crate::mission::Mission;
use crate::sim::{SimError, SimReport, SimSettings};
use std::net::SocketAddr;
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

/// The sim's and the flight's settings, wired to each other on loopback with the signing key
/// `key` on both sides.
///
/// # Errors
/// No free UDP port on loopback.
pub fn on_loopback(
    sim: SimSettings,
    mut fly: FlySettings,
    key: Option<[u8; 32]>,
) -> std::io::Result<(SimSettings, FlySettings)> {
    let (mut sim, port) = sim.on_loopback()?;
    sim.signing_key = key;
    fly.mission_start = Some(sim.autopilot.mission_start.0.clone());
    fly.connect = Address::UdpIn(SocketAddr::from(([127, 0, 0, 1], port)));
    fly.signing_key = key;
    Ok((sim, fly))
}

/// Flies mission `m` against the sim: the sim in a task, the flight until it ends or `cancel`
/// turns true, [`SETTLE`] sim seconds, then the sim is stopped and its account taken.
pub async fn fly(
    m: &Mission,
    source: PlanSource,
    sim: SimSettings,
    s: FlySettings,
    cancel: CancellationToken,
) -> DemoReport {
    let settle = Duration::from_secs_f64(SETTLE / sim.speed.max(0.01));
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let vehicle = tokio::spawn(crate::sim::run(sim, async {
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
