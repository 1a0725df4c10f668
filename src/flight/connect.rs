//! Connecting: the link opened (a `tcpin` accept, a `tcpout` connect, a socket bound) and an
//! autopilot's heartbeat heard, under one deadline (the heartbeat timeout) and Ctrl-C.
//!
//! Owns the wait and the account of what was heard when no autopilot answered; the link's
//! transports are [`crate::autopilot::link`]'s, which adapter fits a heartbeat is
//! [`crate::autopilot::detect`]'s.

use super::console::Console;
use super::link_task::{Inbound, Stations};
use super::FlySettings;
use crate::autopilot::{self, Autopilot};
use crate::link::{forward, Address, Connection, LinkError};
use std::collections::BTreeMap;
use tokio::sync::mpsc;
use tokio::task::JoinSet;
use tokio::time::Instant;
use tokio_util::sync::CancellationToken;

/// Why no autopilot was connected.
#[derive(Debug, thiserror::Error)]
pub enum ConnectError {
    /// The transport could not be opened.
    #[error(transparent)]
    Open(LinkError),
    /// A ground station's endpoint (`--forward`) could not be opened.
    #[error("--forward: {source}")]
    Forward {
        /// The endpoint.
        address: Address,
        /// Why.
        #[source]
        source: LinkError,
    },
    /// Nothing connected by the deadline (a `tcpin` with no client, a `tcpout` unanswered).
    #[error("nothing connected on {address} within {seconds} s")]
    NothingConnected {
        /// Where.
        address: Address,
        /// The heartbeat timeout, s.
        seconds: f64,
    },
    /// Ctrl-C while connecting.
    #[error("interrupted (Ctrl-C) while waiting for a connection on {0}")]
    CancelledConnecting(Address),
    /// Ctrl-C while waiting for a heartbeat.
    #[error("interrupted (Ctrl-C) while waiting for the autopilot")]
    CancelledDetecting,
    /// The link closed while waiting for a heartbeat.
    #[error("the link on {0} closed")]
    Closed(Address),
    /// No autopilot's heartbeat by the deadline.
    #[error("no autopilot heartbeat on {address} within {seconds} s; heard {heard}")]
    NoHeartbeat {
        /// Where.
        address: Address,
        /// The heartbeat timeout, s.
        seconds: f64,
        /// What was heard instead, described.
        heard: String,
    },
}

/// Opens the ground stations' endpoints of `s` (`--forward`) and starts a task for each in
/// `tasks`; they end with the link task (or at `stop`).
///
/// # Errors
/// An endpoint that cannot be opened: nothing is flown.
pub(super) async fn open_stations(
    s: &FlySettings,
    console: &mut Console,
    tasks: &mut JoinSet<()>,
    stop: &CancellationToken,
) -> Result<Stations, ConnectError> {
    let (from_tx, from) = mpsc::channel(256);
    let mut to = Vec::new();
    for address in &s.forward {
        let ep =
            forward::Endpoint::open(address)
                .await
                .map_err(|source| ConnectError::Forward {
                    address: address.clone(),
                    source,
                })?;
        let (tx, rx) = mpsc::channel(1024);
        to.push(tx);
        tasks.spawn(forward::run(ep, rx, from_tx.clone(), stop.clone()));
        console.event(&format!(
            "forward {address}: everything from the vehicle goes out there; what comes back goes to the vehicle, but for setpoints"
        ));
    }
    Ok(Stations { to, from })
}

/// Opens the connection of `s` (or takes its port on a shared link), by `deadline` and
/// unless `cancel` fires first.
///
/// # Errors
/// The transport's error, the deadline, or Ctrl-C, said for the summary.
pub(super) async fn open(
    s: &FlySettings,
    console: &mut Console,
    cancel: &CancellationToken,
    deadline: Instant,
) -> Result<Connection, ConnectError> {
    if let Some(port) = &s.shared {
        console.event(&format!(
            "waiting for the heartbeat of system {} on {} (shared, {} s)",
            port.system_id(),
            s.connect,
            s.heartbeat_timeout
        ));
        // A port is taken once: a second flight on it has no link.
        return port.take().ok_or_else(|| {
            ConnectError::Open(LinkError::Open {
                address: s.connect.to_string(),
                source: std::io::Error::other(format!(
                    "the port of system {} on this shared link is taken",
                    port.system_id()
                )),
            })
        });
    }
    console.event(&format!(
        "waiting for {} on {} ({} s)",
        match s.connect {
            Address::TcpIn(_) => "a client, then its heartbeat",
            _ => "a heartbeat",
        },
        s.connect,
        s.heartbeat_timeout
    ));
    tokio::select! {
        c = Connection::open(&s.connect, s.system_id, s.component_id, s.signing_key) => {
            c.map_err(ConnectError::Open)
        }
        _ = tokio::time::sleep_until(deadline) => Err(ConnectError::NothingConnected {
            address: s.connect.clone(),
            seconds: s.heartbeat_timeout,
        }),
        () = cancel.cancelled() => Err(ConnectError::CancelledConnecting(s.connect.clone())),
    }
}

/// Waits for the heartbeat of an autopilot; otherwise says what was heard.
pub(super) async fn detect(
    inbox: &mut mpsc::Receiver<Inbound>,
    cancel: &CancellationToken,
    s: &FlySettings,
    deadline: Instant,
) -> Result<(Box<dyn Autopilot>, u8), ConnectError> {
    let mut heard: BTreeMap<(u8, u8), String> = BTreeMap::new();
    let (mut frames, mut rejected, mut last_error) = (0u64, 0u64, None);
    loop {
        tokio::select! {
            _ = tokio::time::sleep_until(deadline) => break,
            () = cancel.cancelled() => {
                return Err(ConnectError::CancelledDetecting);
            }
            got = inbox.recv() => match got {
                None => return Err(ConnectError::Closed(s.connect.clone())),
                Some(Err(e)) => {
                    rejected += 1;
                    last_error = Some(e.to_string());
                }
                Some(Ok((h, m))) => match autopilot::identify(&m) {
                    Some(Ok(ap)) => return Ok((ap, u8::try_from(h.system_id).unwrap_or(0))),
                    Some(Err(other)) => {
                        heard.insert((u8::try_from(h.system_id).unwrap_or(0), h.component_id), other);
                    }
                    None => frames += 1,
                },
            }
        }
    }
    let mut what = Vec::new();
    for ((sys, comp), d) in &heard {
        what.push(format!("a heartbeat from {sys}/{comp} ({d})"));
    }
    if frames > 0 {
        what.push(format!("{frames} other frames"));
    }
    if rejected > 0 {
        what.push(format!(
            "{rejected} rejected frames (last: {})",
            last_error.unwrap_or_default()
        ));
    }
    Err(ConnectError::NoHeartbeat {
        address: s.connect.clone(),
        seconds: s.heartbeat_timeout,
        heard: if what.is_empty() {
            "nothing (is the autopilot sending to this address? PX4 SITL sends to UDP 14540, ArduPilot SITL serves TCP 5760)".to_string()
        } else {
            what.join(", ")
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> FlySettings {
        FlySettings::new("udpin:127.0.0.1:14540".parse().unwrap())
    }

    #[tokio::test]
    async fn a_closed_link_or_ctrl_c_ends_the_wait_for_a_heartbeat() {
        let s = settings();
        let deadline = Instant::now() + std::time::Duration::from_secs(5);
        let (tx, mut rx) = mpsc::channel::<Inbound>(1);
        drop(tx);
        let e = detect(&mut rx, &CancellationToken::new(), &s, deadline)
            .await
            .err()
            .unwrap();
        assert_eq!(e.to_string(), "the link on udpin:127.0.0.1:14540 closed");
        let (_tx, mut rx) = mpsc::channel::<Inbound>(1);
        let cancel = CancellationToken::new();
        cancel.cancel();
        let e = detect(&mut rx, &cancel, &s, deadline).await.err().unwrap();
        assert_eq!(
            e.to_string(),
            "interrupted (Ctrl-C) while waiting for the autopilot"
        );
    }

    #[tokio::test]
    async fn silence_says_that_nothing_was_heard() {
        let s = settings();
        let (_tx, mut rx) = mpsc::channel::<Inbound>(1);
        // The deadline is the caller's; the message names the heartbeat timeout (10 s).
        let deadline = Instant::now() + std::time::Duration::from_millis(50);
        let e = detect(&mut rx, &CancellationToken::new(), &s, deadline)
            .await
            .err()
            .unwrap();
        assert!(
            e.to_string().starts_with(
                "no autopilot heartbeat on udpin:127.0.0.1:14540 within 10 s; heard nothing"
            ),
            "{e}"
        );
    }
}
