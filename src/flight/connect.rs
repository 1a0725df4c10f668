//! Connecting: the link opened (a `tcpin` accept, a `tcpout` connect, a socket bound) and an
//! autopilot's heartbeat heard, under one deadline (the heartbeat timeout) and Ctrl-C.
//!
//! Owns the wait and the account of what was heard when no autopilot answered; the link's
//! transports are [`crate::autopilot::link`]'s, which adapter fits a heartbeat is
//! [`crate::autopilot::detect`]'s.

use super::console::Console;
use super::session::Inbound;
use super::FlySettings;
use crate::autopilot::link::{Address, Connection, Message};
use crate::autopilot::{self, Autopilot};
use std::collections::BTreeMap;
use tokio::sync::mpsc;
use tokio::time::Instant;
use tokio_util::sync::CancellationToken;

/// Opens the connection of `s`, by `deadline` and unless `cancel` fires first.
///
/// # Errors
/// The transport's error, the deadline, or Ctrl-C, said for the summary.
pub(super) async fn open(
    s: &FlySettings,
    console: &mut Console,
    cancel: &CancellationToken,
    deadline: Instant,
) -> Result<Connection, String> {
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
            c.map_err(|e| e.to_string())
        }
        _ = tokio::time::sleep_until(deadline) => Err(format!(
            "nothing connected on {} within {} s",
            s.connect, s.heartbeat_timeout
        )),
        () = cancel.cancelled() => Err(format!(
            "interrupted (Ctrl-C) while waiting for a connection on {}",
            s.connect
        )),
    }
}

/// Waits for the heartbeat of an autopilot; otherwise says what was heard.
pub(super) async fn detect(
    inbox: &mut mpsc::Receiver<Inbound>,
    cancel: &CancellationToken,
    s: &FlySettings,
    deadline: Instant,
) -> Result<(Box<dyn Autopilot>, u8), String> {
    let mut heard: BTreeMap<(u8, u8), String> = BTreeMap::new();
    let (mut frames, mut rejected, mut last_error) = (0u64, 0u64, None);
    loop {
        tokio::select! {
            _ = tokio::time::sleep_until(deadline) => break,
            () = cancel.cancelled() => {
                return Err("interrupted (Ctrl-C) while waiting for the autopilot".into());
            }
            got = inbox.recv() => match got {
                None => return Err(format!("the link on {} closed", s.connect)),
                Some(Err(e)) => {
                    rejected += 1;
                    last_error = Some(e);
                }
                Some(Ok((h, Message::HEARTBEAT(hb)))) => {
                    if let Some(ap) = autopilot::detect(&hb) {
                        return Ok((ap, u8::try_from(h.system_id).unwrap_or(0)));
                    }
                    heard.insert((u8::try_from(h.system_id).unwrap_or(0), h.component_id), autopilot::describe(&hb));
                }
                Some(Ok(_)) => frames += 1,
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
    Err(format!(
        "no autopilot heartbeat on {} within {} s; heard {}",
        s.connect,
        s.heartbeat_timeout,
        if what.is_empty() {
            "nothing (is the autopilot sending to this address? PX4 SITL sends to UDP 14540, ArduPilot SITL serves TCP 5760)".to_string()
        } else {
            what.join(", ")
        }
    ))
}
