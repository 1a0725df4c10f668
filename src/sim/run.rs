//! The sim on the wire: one UDP socket, the autopilot stepped in sim time, `--speed` times
//! faster than the wall clock.
//!
//! Like PX4 SITL it sends to a fixed address (default `127.0.0.1:14540`, PX4's offboard
//! port) and answers whoever talks back. Every 10 ms of wall time the autopilot advances
//! `10 ms × speed` of sim time in physics steps of 4 ms; the messages due in those steps go
//! out at once.

use super::autopilot::{Autopilot, AutopilotConfig};
use crate::link::Codec;
use crate::mission::Ned;
use std::future::Future;
use std::net::SocketAddr;
use tokio::net::UdpSocket;
use tokio::time::{interval, Duration, MissedTickBehavior};

/// How to run the sim.
#[derive(Clone, Debug, PartialEq)]
pub struct SimSettings {
    /// The autopilot and vehicle.
    pub autopilot: AutopilotConfig,
    /// Where telemetry goes until someone talks back. Default `127.0.0.1:14540`.
    pub udp_out: SocketAddr,
    /// The local address to bind. Default `0.0.0.0:0` (any free port).
    pub bind: SocketAddr,
    /// Sim seconds per wall second. Default 1.
    pub speed: f64,
    /// Steady wind, NED, m/s. Default none.
    pub wind: Ned,
    /// MAVLink 2 signing key: with one, unsigned or badly signed messages are rejected.
    pub signing_key: Option<[u8; 32]>,
    /// Physics step, sim seconds. Default 0.004.
    pub physics_dt: f64,
}

impl SimSettings {
    /// Defaults for an autopilot.
    pub fn new(autopilot: AutopilotConfig) -> Self {
        SimSettings {
            autopilot,
            udp_out: SocketAddr::from(([127, 0, 0, 1], 14540)),
            bind: SocketAddr::from(([0, 0, 0, 0], 0)),
            speed: 1.0,
            wind: Ned::default(),
            signing_key: None,
            physics_dt: 0.004,
        }
    }
}

/// Why the sim stopped.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The socket failed.
    #[error("the sim's UDP socket on {bind}: {source}")]
    Socket {
        /// The address.
        bind: SocketAddr,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// A setting out of range.
    #[error("{0}")]
    Settings(String),
}

/// Runs the sim until `shutdown` completes.
///
/// # Errors
/// The socket cannot be bound, or bad settings.
pub async fn run(s: SimSettings, shutdown: impl Future<Output = ()>) -> Result<(), SimError> {
    if !(s.speed.is_finite() && s.speed > 0.0 && s.speed <= 100.0) {
        return Err(SimError::Settings(format!(
            "--speed must be in (0, 100], not {}",
            s.speed
        )));
    }
    let sock = UdpSocket::bind(s.bind)
        .await
        .map_err(|source| SimError::Socket {
            bind: s.bind,
            source,
        })?;
    let mut peer = s.udp_out;
    let mut codec = Codec::new(s.autopilot.system_id, 1, s.signing_key);
    let mut ap = Autopilot::new(s.autopilot.clone());
    let wall = Duration::from_millis(10);
    let per_tick = wall.as_secs_f64() * s.speed;
    let steps = ((per_tick / s.physics_dt).round() as usize).max(1);
    let dt = per_tick / steps as f64;
    let mut tick = interval(wall);
    tick.set_missed_tick_behavior(MissedTickBehavior::Burst);
    let mut buf = vec![0u8; 2048];
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => return Ok(()),
            got = sock.recv_from(&mut buf) => {
                // A receive error (for example ICMP port unreachable from a closed peer)
                // does not stop the vehicle.
                let Ok((n, from)) = got else { continue };
                peer = from;
                for m in codec.decode(&buf[..n]) {
                    match m {
                        Ok((_, msg)) => ap.handle(&msg),
                        Err(e) => ap.reject(&e.to_string()),
                    }
                }
            }
            _ = tick.tick() => {
                for _ in 0..steps {
                    for msg in ap.step(dt, s.wind) {
                        let frame = codec.encode(&msg);
                        // Sending is best effort, like a radio link.
                        let _ = sock.send_to(&frame, peer).await;
                    }
                }
            }
        }
    }
}
