//! The link task: the one owner of the connection to the autopilot. It sends what the
//! executor queues, forwards what arrives to the executor and to every ground station's
//! endpoint (`--forward`), passes the stations' frames to the vehicle, and keeps the
//! companion's heartbeat and the TIMESYNC round trip going.
//!
//! It outlives Ctrl-C and the executor's own failures (the safe state goes through it): it
//! ends only when every sender is gone, after sending what was queued, or when the link
//! closes.

use crate::autopilot::companion_heartbeat;
use crate::autopilot::timesync::Timesync;
use crate::flightlog::{Record, Recorder};
use crate::link::forward::{FromStation, Note, ToStation};
use crate::link::{Connection, Header, LinkError, Message};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::mpsc;

/// Why the link task forwards no message.
#[derive(Debug, thiserror::Error)]
pub enum LinkTrouble {
    /// Receiving failed: a frame was rejected, reading failed, or the other end closed the
    /// link ([`LinkError::Closed`], the last thing forwarded).
    #[error(transparent)]
    Receive(LinkError),
    /// A message could not be sent.
    #[error("send failed: {0}")]
    Send(LinkError),
    /// News of a ground station's endpoint (`--forward`), which never stops the flight.
    #[error(transparent)]
    Station(Note),
}

/// The ground stations' endpoints (`--forward`) as the link task holds them: where the
/// vehicle's frames go, and what the stations send.
pub struct Stations {
    /// One sender per endpoint.
    pub to: Vec<ToStation>,
    /// Frames for the vehicle and news, from every endpoint.
    pub from: mpsc::Receiver<FromStation>,
}

/// What the link task forwards.
pub type Inbound = Result<(Header, Message), LinkTrouble>;

/// Owns the connection: sends what it is given, forwards what arrives (to the executor and
/// to every ground station), passes the stations' frames to the vehicle, and sends the
/// companion's heartbeat and a TIMESYNC request once a second, answering the autopilot's
/// TIMESYNC requests at once and timing the answers to ours (`sync`, which the session reads).
/// Ends when the executor drops its sender (after sending what was queued) or the link closes.
pub async fn link_task(
    mut conn: Connection,
    mut outbox: mpsc::Receiver<Message>,
    inbox: mpsc::Sender<Inbound>,
    log: Recorder,
    mut stations: Stations,
    sync: Arc<Mutex<Timesync>>,
) {
    let frame = |out: bool, m: &Message, bytes: Vec<u8>| Record::Frame {
        out,
        name: crate::link::message_name(m),
        bytes,
    };
    let mut beat = tokio::time::interval(Duration::from_secs(1));
    beat.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut from_stations = !stations.to.is_empty();
    loop {
        tokio::select! {
            m = outbox.recv() => {
                let Some(m) = m else { return };
                match conn.send(&m).await {
                    Ok(Some(bytes)) => log.record(frame(true, &m, bytes)),
                    Ok(None) => {}
                    Err(e) => {
                        let _ = inbox.try_send(Err(LinkTrouble::Send(e)));
                    }
                }
            }
            got = conn.recv_frame() => {
                let item = match got {
                    Ok((h, m, bytes)) => {
                        if !stations.to.is_empty() {
                            // A station that is behind misses frames rather than hold the link.
                            let shared: Arc<[u8]> = bytes.as_slice().into();
                            for s in &stations.to {
                                let _ = s.try_send(shared.clone());
                            }
                        }
                        log.record(frame(false, &m, bytes));
                        let now = Instant::now();
                        let answer = sync.lock().ok().and_then(|mut t| t.take(&h, &m, now));
                        if let Some(a) = answer {
                            if let Ok(Some(bytes)) = conn.send(&a).await {
                                log.record(frame(true, &a, bytes));
                            }
                        }
                        Ok((h, m))
                    }
                    Err(LinkError::Closed) => {
                        let _ = inbox.send(Err(LinkTrouble::Receive(LinkError::Closed))).await;
                        return;
                    }
                    Err(e) => Err(LinkTrouble::Receive(e)),
                };
                // Telemetry is the latest state: when the executor is behind, drop rather
                // than block the link (counted as rejected by nobody; the state catches up).
                let _ = inbox.try_send(item);
            }
            got = stations.from.recv(), if from_stations => match got {
                None => from_stations = false,
                Some(FromStation::Frame { name, bytes }) => match conn.send_raw(&bytes).await {
                    Ok(true) => log.record(Record::Frame { out: true, name, bytes }),
                    Ok(false) => {}
                    Err(e) => {
                        let _ = inbox.try_send(Err(LinkTrouble::Send(e)));
                    }
                },
                Some(FromStation::Note(n)) => {
                    let _ = inbox.try_send(Err(LinkTrouble::Station(n)));
                }
            },
            _ = beat.tick() => {
                let hb = companion_heartbeat();
                if let Ok(Some(bytes)) = conn.send(&hb).await {
                    log.record(frame(true, &hb, bytes));
                }
                let ask = sync.lock().ok().map(|t| t.request(Instant::now()));
                if let Some(ask) = ask {
                    if let Ok(Some(bytes)) = conn.send(&ask).await {
                        log.record(frame(true, &ask, bytes));
                        if let Ok(mut t) = sync.lock() {
                            t.sent(&ask);
                        }
                    }
                }
            }
        }
    }
}
