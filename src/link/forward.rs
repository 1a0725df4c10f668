//! Forwarding to ground stations (`--forward URL`): a MAVLink endpoint beside the
//! companion's own link, as MAVProxy's `--out` or mavlink-router's endpoints.
//!
//! Every frame from the vehicle goes out to each endpoint as it came (the vehicle's own
//! system id, sequence and signature). What a ground station sends goes to the vehicle as it
//! came, except the setpoint messages ([`HELD_BACK`]), which would fight the companion's own
//! stream. A ground station's mode change or command (hold, RTL, land) therefore reaches the
//! autopilot, which changes mode, and the companion sees that as a pilot taking over.
//!
//! An endpoint never stops the flight: a ground station that goes away, an endpoint that
//! fails, a queue that is full are noted and the flight goes on. A `tcpin:` endpoint takes a
//! new client whenever the last one has gone.

use super::address::Address;
use super::connection::{Connection, LinkError};
use super::frame::{message_name, Message};
use std::sync::Arc;
use tokio::net::TcpListener;
use tokio::sync::mpsc;
use tokio_util::sync::CancellationToken;

/// The messages a ground station sends that are not passed to the vehicle: setpoints, which
/// would fight the companion's stream while it flies the plan.
pub const HELD_BACK: [&str; 3] = [
    "SET_POSITION_TARGET_LOCAL_NED",
    "SET_POSITION_TARGET_GLOBAL_INT",
    "SET_ATTITUDE_TARGET",
];

/// Whether `m`, from a ground station, is held back from the vehicle ([`HELD_BACK`]).
pub fn held_back(m: &Message) -> bool {
    HELD_BACK.contains(&message_name(m))
}

/// An endpoint, opened: bound or connected, or (`tcpin:`) listening for its client.
pub struct Endpoint {
    address: Address,
    state: EndpointState,
}

enum EndpointState {
    Open(Box<Connection>),
    Listening(TcpListener),
}

impl Endpoint {
    /// Opens `address` (binds a `udpin:` or `tcpin:` port, connects a `tcpout:`, opens a
    /// serial port). A `tcpin:` endpoint takes its client later, in [`run`].
    ///
    /// # Errors
    /// The socket cannot be bound or connected, the device cannot be opened.
    pub async fn open(address: &Address) -> Result<Self, LinkError> {
        let state = match address {
            Address::TcpIn(a) => {
                EndpointState::Listening(TcpListener::bind(a).await.map_err(|source| {
                    LinkError::Open {
                        address: address.to_string(),
                        source,
                    }
                })?)
            }
            // The identity is never used: frames pass through as they came.
            other => EndpointState::Open(Box::new(Connection::open(other, 0, 0, None).await?)),
        };
        Ok(Endpoint {
            address: address.clone(),
            state,
        })
    }

    /// The local address of a `udpin:`/`udpout:` or `tcpin:` endpoint.
    pub fn local_addr(&self) -> Option<std::net::SocketAddr> {
        match &self.state {
            EndpointState::Open(c) => c.local_addr(),
            EndpointState::Listening(l) => l.local_addr().ok(),
        }
    }
}

/// What an endpoint passes to the link: a frame for the vehicle, or news of the endpoint.
#[derive(Debug)]
pub enum FromStation {
    /// A frame for the vehicle, as the ground station sent it.
    Frame {
        /// Its message's name.
        name: &'static str,
        /// The frame.
        bytes: Vec<u8>,
    },
    /// News of an endpoint.
    Note(Note),
}

/// News of a forward endpoint, for the user.
#[derive(Debug, thiserror::Error)]
pub enum Note {
    /// A ground station connected (`tcpin:`) or was first heard (`udpin:`).
    #[error("forward {endpoint}: a ground station is on {peer}")]
    Joined {
        /// The endpoint.
        endpoint: String,
        /// The ground station's address.
        peer: String,
    },
    /// The ground station went away; a `tcpin:` endpoint waits for another.
    #[error("forward {endpoint}: the ground station went away{}", if *.waits { "; waiting for another" } else { "" })]
    Left {
        /// The endpoint.
        endpoint: String,
        /// Whether the endpoint waits for another client.
        waits: bool,
    },
    /// A ground station sent a message that is held back ([`HELD_BACK`]); said once per
    /// message name.
    #[error("forward {endpoint}: {name} from the ground station is not passed to the vehicle (it would fight the companion's setpoints)")]
    HeldBack {
        /// The endpoint.
        endpoint: String,
        /// The message.
        name: &'static str,
    },
    /// Sending to the endpoint failed; said once until a send succeeds again.
    #[error("forward {endpoint}: {source}")]
    Failed {
        /// The endpoint.
        endpoint: String,
        /// What failed.
        #[source]
        source: LinkError,
    },
}

/// The link's side of one endpoint: where the vehicle's frames go.
pub type ToStation = mpsc::Sender<Arc<[u8]>>;

/// Runs one endpoint until `to_station` closes (the link ended) or `stop`: the vehicle's
/// frames out, the ground station's frames (all but [`HELD_BACK`]) and notes to `from`.
pub async fn run(
    endpoint: Endpoint,
    mut to_station: mpsc::Receiver<Arc<[u8]>>,
    from: mpsc::Sender<FromStation>,
    stop: CancellationToken,
) {
    let name = endpoint.address.to_string();
    let (mut conn, listener) = match endpoint.state {
        EndpointState::Open(c) => (Some(*c), None),
        EndpointState::Listening(l) => (None, Some(l)),
    };
    let note = |n: Note| {
        let _ = from.try_send(FromStation::Note(n));
    };
    let mut heard = false;
    let mut failing = false;
    let mut told: Vec<&'static str> = Vec::new();
    loop {
        let Some(c) = conn.as_mut() else {
            let Some(l) = listener.as_ref() else { return };
            tokio::select! {
                () = stop.cancelled() => return,
                frame = to_station.recv() => if frame.is_none() { return },
                got = l.accept() => if let Ok((s, peer)) = got {
                    let _ = s.set_nodelay(true);
                    note(Note::Joined { endpoint: name.clone(), peer: peer.to_string() });
                    conn = Some(Connection::over_stream(s, 0, 0, None));
                },
            }
            continue;
        };
        tokio::select! {
            () = stop.cancelled() => return,
            frame = to_station.recv() => {
                let Some(frame) = frame else { return };
                match c.send_raw(&frame).await {
                    Ok(_) => failing = false,
                    Err(LinkError::Closed) => {}
                    Err(source) => {
                        if !failing {
                            note(Note::Failed { endpoint: name.clone(), source });
                        }
                        failing = true;
                    }
                }
            }
            got = c.recv_frame() => match got {
                Ok((_, m, bytes)) => {
                    if !heard {
                        heard = true;
                        if let Some(peer) = c.peer_addr() {
                            note(Note::Joined { endpoint: name.clone(), peer: peer.to_string() });
                        }
                    }
                    let name_of = message_name(&m);
                    if held_back(&m) {
                        if !told.contains(&name_of) {
                            told.push(name_of);
                            note(Note::HeldBack { endpoint: name.clone(), name: name_of });
                        }
                    } else {
                        let _ = from.try_send(FromStation::Frame { name: name_of, bytes });
                    }
                }
                Err(LinkError::Closed) => {
                    let waits = listener.is_some();
                    note(Note::Left { endpoint: name.clone(), waits });
                    conn = None;
                    heard = false;
                    if !waits {
                        return;
                    }
                }
                // A frame the ground station garbled, a read that failed: the next one.
                Err(_) => {}
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::dialect as d;

    #[test]
    fn setpoints_are_held_back_and_commands_pass() {
        let sp = Message::SET_POSITION_TARGET_LOCAL_NED(Default::default());
        let cmd = Message::COMMAND_LONG(d::COMMAND_LONG_DATA {
            command: d::MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH,
            ..Default::default()
        });
        let hb = Message::HEARTBEAT(Default::default());
        assert!(held_back(&sp));
        assert!(held_back(&Message::SET_ATTITUDE_TARGET(Default::default())));
        assert!(!held_back(&cmd) && !held_back(&hb));
    }

    /// Frames pass both ways unchanged, setpoints from the station are held back (and said
    /// once), and a station that goes away from a `tcpin:` endpoint can come back.
    #[tokio::test]
    async fn frames_pass_both_ways_over_tcpin_and_a_station_may_come_back() {
        let addr: Address = "tcpin:127.0.0.1:0".parse().unwrap();
        let ep = Endpoint::open(&addr).await.unwrap();
        let port = ep.local_addr().unwrap().port();
        let (to_tx, to_rx) = mpsc::channel(16);
        let (from_tx, mut from_rx) = mpsc::channel(16);
        let stop = CancellationToken::new();
        let task = tokio::spawn(run(ep, to_rx, from_tx, stop.clone()));
        let out: Address = format!("tcpout:127.0.0.1:{port}").parse().unwrap();
        for round in 0..2 {
            let mut gcs = Connection::open(&out, 255, 190, None).await.unwrap();
            match from_rx.recv().await {
                Some(FromStation::Note(Note::Joined { .. })) => {}
                other => panic!("round {round}: {other:?}"),
            }
            // Vehicle to station: the frame as it came.
            let mut vehicle = crate::link::Codec::new(1, 1, None);
            let hb = vehicle.encode(&Message::HEARTBEAT(Default::default()));
            to_tx.send(Arc::from(hb.as_slice())).await.unwrap();
            let (h, m, bytes) = gcs.recv_frame().await.unwrap();
            assert_eq!((h.system_id, message_name(&m)), (1, "HEARTBEAT"));
            assert_eq!(bytes, hb);
            // Station to vehicle: a setpoint held back, a command passed as sent.
            gcs.send(&Message::SET_POSITION_TARGET_LOCAL_NED(Default::default()))
                .await
                .unwrap();
            let cmd = gcs
                .send(&Message::COMMAND_LONG(Default::default()))
                .await
                .unwrap()
                .unwrap();
            let mut got = Vec::new();
            while got.len() < if round == 0 { 2 } else { 1 } {
                got.push(from_rx.recv().await.unwrap());
            }
            if round == 0 {
                assert!(
                    matches!(&got[0], FromStation::Note(Note::HeldBack { name, .. }) if *name == "SET_POSITION_TARGET_LOCAL_NED"),
                    "{got:?}"
                );
            }
            match got.last() {
                Some(FromStation::Frame { name, bytes }) => {
                    assert_eq!(*name, "COMMAND_LONG");
                    assert_eq!(bytes, &cmd);
                }
                other => panic!("{other:?}"),
            }
            drop(gcs);
            match from_rx.recv().await {
                Some(FromStation::Note(Note::Left { waits: true, .. })) => {}
                other => panic!("round {round}: {other:?}"),
            }
        }
        drop(to_tx);
        task.await.unwrap();
    }
}
