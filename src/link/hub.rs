//! One link carrying several vehicles, told apart by their MAVLink system ids: a telemetry
//! radio that several autopilots share, a router's one UDP port, or several SITL instances
//! sending to one companion port.
//!
//! The hub owns the one [`Connection`] and hands out a [`Connection`] per vehicle, its
//! *port*, that behaves as a link of its own: what arrives from system id `N` goes to `N`'s
//! port alone, what a port sends goes out on the link (on `udpin:` to the address `N` was
//! last heard from, so that each vehicle gets its own frames; on a stream every vehicle
//! hears them all, and each autopilot takes only what is addressed to it). A frame that
//! does not decode, or a link error, reaches every port; a frame of a system id no port
//! has (a ground station, another vehicle) is dropped. A port that is behind loses frames
//! rather than hold the others (telemetry is the latest state). The hub ends when the link
//! closes (every port then hears it closed) or when every port is gone.

use super::address::Address;
use super::connection::{Connection, LinkError};
use super::frame::Received;
use std::collections::HashMap;
use std::fmt;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use tokio::sync::mpsc;

/// Frames queued for one port before it loses the newest.
const PORT_QUEUE: usize = 1024;

/// A vehicle's port on a shared link, until its flight takes it. Clones share the one port:
/// the first [`Port::take`] has it.
#[derive(Clone)]
pub struct Port {
    system: u8,
    conn: Arc<Mutex<Option<Connection>>>,
}

impl Port {
    /// The system id whose frames the port carries.
    pub fn system_id(&self) -> u8 {
        self.system
    }

    /// The port's connection, the first time it is asked for (`None` after).
    pub fn take(&self) -> Option<Connection> {
        self.conn.lock().unwrap_or_else(|e| e.into_inner()).take()
    }
}

impl fmt::Debug for Port {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Port(system {})", self.system)
    }
}

/// A shared link, opened.
#[derive(Debug)]
pub struct Hub {
    /// One port per system id asked for, in the order asked.
    pub ports: Vec<Port>,
    /// The link's local address (UDP), to tell vehicles where to send.
    pub local: Option<SocketAddr>,
}

/// Opens `address` once as `system_id/component_id` (with `key`, signed), with a port for
/// each of `vehicles` (their system ids, distinct), and starts routing (module docs) in a
/// task of the current runtime.
///
/// # Errors
/// The link cannot be opened (as [`Connection::open`]).
///
/// # Panics
/// Two equal system ids in `vehicles` (the caller checks them).
pub async fn open(
    address: &Address,
    system_id: u8,
    component_id: u8,
    key: Option<[u8; 32]>,
    vehicles: &[u8],
) -> Result<Hub, LinkError> {
    let conn = Connection::open(address, system_id, component_id, key).await?;
    let local = conn.local_addr();
    let (out_tx, out_rx) = mpsc::channel(PORT_QUEUE);
    let mut routes = HashMap::new();
    let mut ports = Vec::new();
    for &sys in vehicles {
        let (tx, rx) = mpsc::channel(PORT_QUEUE);
        assert!(routes.insert(sys, tx).is_none(), "system id {sys} twice");
        let c = Connection::port(sys, out_tx.clone(), rx, system_id, component_id, key);
        ports.push(Port {
            system: sys,
            conn: Arc::new(Mutex::new(Some(c))),
        });
    }
    drop(out_tx);
    tokio::spawn(route(conn, out_rx, routes));
    Ok(Hub { ports, local })
}

/// A copy of a link error for every port (an I/O error keeps its kind and words).
fn copy(e: &LinkError) -> LinkError {
    match e {
        LinkError::Io(io) => LinkError::Io(std::io::Error::new(io.kind(), io.to_string())),
        LinkError::Frame(f) => LinkError::Frame(f.clone()),
        LinkError::Closed => LinkError::Closed,
        LinkError::Open { address, source } => LinkError::Open {
            address: address.clone(),
            source: std::io::Error::new(source.kind(), source.to_string()),
        },
    }
}

/// Routes between the link and the ports (module docs).
async fn route(
    mut conn: Connection,
    mut out: mpsc::Receiver<(u8, Vec<u8>)>,
    mut routes: HashMap<u8, mpsc::Sender<Result<Received, LinkError>>>,
) {
    // Where each system id was last heard from (udpin: the replies go there).
    let mut heard: HashMap<u8, SocketAddr> = HashMap::new();
    loop {
        tokio::select! {
            o = out.recv() => {
                let Some((sys, frame)) = o else { return };
                if let Err(e) = conn.send_raw_to(&frame, heard.get(&sys).copied()).await {
                    if let Some(tx) = routes.get(&sys) {
                        let _ = tx.try_send(Err(e));
                    }
                }
            }
            got = conn.recv_frame() => match got {
                Ok(r) => {
                    let Ok(sys) = u8::try_from(r.0.system_id) else { continue };
                    if let Some(a) = conn.peer_addr() {
                        heard.insert(sys, a);
                    }
                    if let Some(tx) = routes.get(&sys) {
                        if let Err(mpsc::error::TrySendError::Closed(_)) = tx.try_send(Ok(r)) {
                            routes.remove(&sys);
                        }
                    }
                }
                Err(LinkError::Closed) => {
                    for tx in routes.values() {
                        let _ = tx.send(Err(LinkError::Closed)).await;
                    }
                    return;
                }
                Err(e) => {
                    for tx in routes.values() {
                        let _ = tx.try_send(Err(copy(&e)));
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::{dialect as d, Message};
    use std::time::Duration;

    fn heartbeat() -> Message {
        Message::HEARTBEAT(d::HEARTBEAT_DATA::default())
    }

    async fn next(c: &mut Connection) -> (u8, Message) {
        let (h, m) = tokio::time::timeout(Duration::from_secs(5), c.recv())
            .await
            .expect("a frame within 5 s")
            .expect("a frame");
        (u8::try_from(h.system_id).unwrap(), m)
    }

    /// Two vehicles (system ids 1 and 2) send to one companion port; each port hears its
    /// own vehicle only, and each vehicle gets only its own port's frames.
    #[tokio::test]
    async fn each_vehicle_on_one_udp_link_hears_and_is_heard_by_its_port_alone() {
        let at: Address = "udpin:127.0.0.1:0".parse().unwrap();
        let hub = open(&at, 191, 191, None, &[1, 2]).await.unwrap();
        let local = hub.local.expect("a UDP link has an address");
        let out: Address = format!("udpout:{local}").parse().unwrap();
        let mut v1 = Connection::open(&out, 1, 1, None).await.unwrap();
        let mut v2 = Connection::open(&out, 2, 1, None).await.unwrap();
        let mut stranger = Connection::open(&out, 9, 1, None).await.unwrap();
        let (mut p1, mut p2) = (hub.ports[0].take().unwrap(), hub.ports[1].take().unwrap());
        assert!(hub.ports[0].take().is_none(), "a port is taken once");
        stranger.send(&heartbeat()).await.unwrap();
        v1.send(&heartbeat()).await.unwrap();
        v2.send(&heartbeat()).await.unwrap();
        assert_eq!(next(&mut p1).await.0, 1);
        assert_eq!(next(&mut p2).await.0, 2);
        // Each port's frame goes to its vehicle, where it was heard from.
        let ask = |sys: u8| {
            Message::COMMAND_LONG(d::COMMAND_LONG_DATA {
                target_system: sys,
                command: d::MavCmd::MAV_CMD_REQUEST_MESSAGE,
                ..Default::default()
            })
        };
        p2.send(&ask(2)).await.unwrap();
        p1.send(&ask(1)).await.unwrap();
        for (v, sys) in [(&mut v1, 1u8), (&mut v2, 2u8)] {
            let (from, m) = next(v).await;
            assert_eq!(from, 191);
            let Message::COMMAND_LONG(c) = m else {
                panic!("{m:?}")
            };
            assert_eq!(c.target_system, sys, "vehicle {sys} got another's frame");
        }
        // A port whose flight is gone does not stop the other's.
        drop(p1);
        v1.send(&heartbeat()).await.unwrap();
        v2.send(&heartbeat()).await.unwrap();
        assert_eq!(next(&mut p2).await.0, 2);
    }

    /// The link closing (a TCP peer gone) reaches every port as a closed link.
    #[tokio::test]
    async fn a_closed_link_is_closed_for_every_port() {
        let l = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let at: Address = format!("tcpout:{}", l.local_addr().unwrap())
            .parse()
            .unwrap();
        let (hub, accepted) = tokio::join!(open(&at, 191, 191, None, &[1, 2]), l.accept());
        let hub = hub.unwrap();
        drop(accepted.unwrap());
        for p in &hub.ports {
            let mut c = p.take().unwrap();
            let e = tokio::time::timeout(Duration::from_secs(5), c.recv())
                .await
                .expect("within 5 s")
                .expect_err("an error");
            assert!(matches!(e, LinkError::Closed), "{e}");
        }
    }
}
