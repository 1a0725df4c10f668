//! A MAVLink connection to one vehicle, over the transport its [`Address`] names.
//!
//! One owner: the connection owns its socket; callers send and receive typed messages.
//! Receive errors are returned, never swallowed, so link health is visible to the caller.

use super::address::Address;
use super::frame::{read_stream, Codec, DecodeError, Message, Received};
use mavlink::MavHeader;
use std::net::SocketAddr;
use std::pin::Pin;
use tokio::io::{AsyncWrite, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream, UdpSocket};
use tokio::sync::mpsc;

/// Why a connection failed.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The socket or device could not be opened.
    #[error("cannot open {address}: {source}")]
    Open {
        /// The address.
        address: String,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// Reading or writing failed.
    #[error("link I/O: {0}")]
    Io(#[from] std::io::Error),
    /// A frame was rejected (bad CRC, unknown message, bad signature).
    #[error(transparent)]
    Frame(#[from] DecodeError),
    /// The other end closed a TCP connection or the serial device went away.
    #[error("the link was closed by the other end")]
    Closed,
}

/// The sender of a received message.
pub type Header = MavHeader;

enum Transport {
    Udp {
        sock: UdpSocket,
        /// Where replies go: fixed for `udpout:`, the last sender for `udpin:`.
        peer: Option<SocketAddr>,
        fixed: bool,
        pending: Vec<Received>,
    },
    /// A byte stream: TCP or a serial port. Reading runs in its own task (`read_stream`).
    Stream {
        write: Pin<Box<dyn AsyncWrite + Send>>,
        read: mpsc::Receiver<Result<Received, DecodeError>>,
    },
    /// One vehicle's share of a link that carries several ([`super::hub`]): frames out go
    /// to the hub with the vehicle's system id, frames in come from the hub, only that
    /// vehicle's.
    Port {
        system: u8,
        to: mpsc::Sender<(u8, Vec<u8>)>,
        from: mpsc::Receiver<Result<Received, LinkError>>,
    },
}

/// A MAVLink 2 connection with our own identity (system and component id).
pub struct Connection {
    transport: Transport,
    codec: Codec,
    key: Option<[u8; 32]>,
    buf: Vec<u8>,
}

impl Connection {
    /// Opens `address` as `system_id/component_id`; with a key, frames are signed and
    /// unsigned ones rejected. `tcpin:` waits for the first client.
    ///
    /// # Errors
    /// The socket cannot be bound or connected, or the serial device cannot be opened.
    pub async fn open(
        address: &Address,
        system_id: u8,
        component_id: u8,
        key: Option<[u8; 32]>,
    ) -> Result<Self, LinkError> {
        let open = |source| LinkError::Open {
            address: address.to_string(),
            source,
        };
        let stream =
            |w: Pin<Box<dyn AsyncWrite + Send>>, r| Transport::Stream { write: w, read: r };
        let transport = match address {
            Address::UdpIn(a) => Transport::Udp {
                sock: UdpSocket::bind(a).await.map_err(open)?,
                peer: None,
                fixed: false,
                pending: Vec::new(),
            },
            Address::UdpOut(a) => {
                let sock = UdpSocket::bind(if a.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" })
                    .await
                    .map_err(open)?;
                Transport::Udp {
                    sock,
                    peer: Some(*a),
                    fixed: true,
                    pending: Vec::new(),
                }
            }
            Address::TcpOut(a) => {
                let s = TcpStream::connect(a).await.map_err(open)?;
                let _ = s.set_nodelay(true);
                let (r, w) = s.into_split();
                stream(Box::pin(w), read_stream(r, key))
            }
            Address::TcpIn(a) => {
                let l = TcpListener::bind(a).await.map_err(open)?;
                let (s, _) = l.accept().await.map_err(open)?;
                let _ = s.set_nodelay(true);
                let (r, w) = s.into_split();
                stream(Box::pin(w), read_stream(r, key))
            }
            Address::Serial { device, baud } => {
                use tokio_serial::SerialPortBuilderExt;
                let port = tokio_serial::new(device, *baud)
                    .open_native_async()
                    .map_err(|e| open(std::io::Error::other(e.to_string())))?;
                let (r, w) = tokio::io::split(port);
                stream(Box::pin(w), read_stream(r, key))
            }
        };
        Ok(Self::with(transport, system_id, component_id, key))
    }

    /// A connection over any byte stream (a serial port, a pty, a TCP stream).
    pub fn over_stream<S>(s: S, system_id: u8, component_id: u8, key: Option<[u8; 32]>) -> Self
    where
        S: tokio::io::AsyncRead + AsyncWrite + Send + 'static,
    {
        let (r, w) = tokio::io::split(s);
        let t = Transport::Stream {
            write: Box::pin(w),
            read: read_stream(r, key),
        };
        Self::with(t, system_id, component_id, key)
    }

    /// Vehicle `system`'s share of a hub's link ([`super::hub`]).
    pub(super) fn port(
        system: u8,
        to: mpsc::Sender<(u8, Vec<u8>)>,
        from: mpsc::Receiver<Result<Received, LinkError>>,
        system_id: u8,
        component_id: u8,
        key: Option<[u8; 32]>,
    ) -> Self {
        let t = Transport::Port { system, to, from };
        Self::with(t, system_id, component_id, key)
    }

    fn with(transport: Transport, system_id: u8, component_id: u8, key: Option<[u8; 32]>) -> Self {
        Connection {
            transport,
            codec: Codec::new(system_id, component_id, key),
            key,
            buf: vec![0u8; 4096],
        }
    }

    /// The local address of a UDP connection (to tell a sim where to send).
    pub fn local_addr(&self) -> Option<SocketAddr> {
        match &self.transport {
            Transport::Udp { sock, .. } => sock.local_addr().ok(),
            Transport::Stream { .. } | Transport::Port { .. } => None,
        }
    }

    /// Sends `msg`, returning its frame. On `udpin:` before anyone has talked to us there
    /// is no peer yet: nothing is sent and `None` comes back.
    ///
    /// # Errors
    /// The socket or stream fails.
    pub async fn send(&mut self, msg: &Message) -> Result<Option<Vec<u8>>, LinkError> {
        let frame = self.codec.encode(msg);
        Ok(self.send_raw(&frame).await?.then_some(frame))
    }

    /// Sends a frame as it is (another endpoint's, passed through). On `udpin:` before
    /// anyone has talked to us there is no peer yet: nothing is sent and `false` comes back.
    ///
    /// # Errors
    /// The socket or stream fails.
    pub async fn send_raw(&mut self, frame: &[u8]) -> Result<bool, LinkError> {
        match &mut self.transport {
            Transport::Udp { sock, peer, .. } => match peer {
                Some(p) => {
                    sock.send_to(frame, *p).await?;
                    Ok(true)
                }
                None => Ok(false),
            },
            Transport::Stream { write, .. } => {
                write.write_all(frame).await?;
                Ok(true)
            }
            Transport::Port { system, to, .. } => {
                to.send((*system, frame.to_vec()))
                    .await
                    .map_err(|_| LinkError::Closed)?;
                Ok(true)
            }
        }
    }

    /// Sends a frame to `to` on `udpin:` (a hub's vehicle, where it was last heard from;
    /// `None`: not heard yet, nothing is sent and `false` comes back); as [`Self::send_raw`]
    /// on every other transport.
    ///
    /// # Errors
    /// The socket or stream fails.
    pub(super) async fn send_raw_to(
        &mut self,
        frame: &[u8],
        to: Option<SocketAddr>,
    ) -> Result<bool, LinkError> {
        match (&mut self.transport, to) {
            (Transport::Udp { fixed: false, .. }, None) => Ok(false),
            (
                Transport::Udp {
                    sock, fixed: false, ..
                },
                Some(a),
            ) => {
                sock.send_to(frame, a).await?;
                Ok(true)
            }
            _ => self.send_raw(frame).await,
        }
    }

    /// Where a UDP connection sends: the fixed peer of `udpout:`, the last sender on
    /// `udpin:` (`None` before anyone talked, and for streams).
    pub fn peer_addr(&self) -> Option<SocketAddr> {
        match &self.transport {
            Transport::Udp { peer, .. } => *peer,
            Transport::Stream { .. } | Transport::Port { .. } => None,
        }
    }

    /// The next message and its sender. Cancel-safe: no message is lost when the future is
    /// dropped in a `select!`.
    ///
    /// # Errors
    /// A rejected frame (the caller decides whether to go on), a socket error, or a closed
    /// stream.
    pub async fn recv(&mut self) -> Result<(Header, Message), LinkError> {
        self.recv_frame().await.map(|(h, m, _)| (h, m))
    }

    /// [`Self::recv`], with the frame's bytes as received (for a flight log).
    ///
    /// # Errors
    /// As [`Self::recv`].
    pub async fn recv_frame(&mut self) -> Result<Received, LinkError> {
        match &mut self.transport {
            Transport::Udp {
                sock,
                peer,
                fixed,
                pending,
            } => loop {
                if let Some(m) = pending.pop() {
                    return Ok(m);
                }
                let (n, from) = sock.recv_from(&mut self.buf).await?;
                if !*fixed {
                    *peer = Some(from);
                }
                let mut got = Vec::new();
                let mut bad = None;
                for r in self.codec.decode(&self.buf[..n]) {
                    match r {
                        Ok(hm) => got.push(hm),
                        Err(e) => bad = Some(e),
                    }
                }
                got.reverse();
                *pending = got;
                if let Some(e) = bad {
                    return Err(e.into());
                }
            },
            Transport::Stream { read, .. } => match read.recv().await {
                Some(r) => Ok(r?),
                None => Err(LinkError::Closed),
            },
            Transport::Port { from, .. } => match from.recv().await {
                Some(r) => r,
                None => Err(LinkError::Closed),
            },
        }
    }

    /// Whether frames are signed.
    pub fn signed(&self) -> bool {
        self.key.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::dialect as d;
    use crate::sim::{AutopilotConfig, Personality, Sim, SimSettings};

    async fn ack_of(c: &mut Connection, cmd: d::MavCmd) -> d::MavResult {
        let req = Message::COMMAND_LONG(d::COMMAND_LONG_DATA {
            command: cmd,
            param1: 148.0,
            target_system: 1,
            target_component: 1,
            ..Default::default()
        });
        c.send(&req).await.unwrap();
        loop {
            if let (_, Message::COMMAND_ACK(a)) = c.recv().await.unwrap() {
                return a.result;
            }
        }
    }

    /// A serial link through a pseudo-terminal pair: the companion opens the device by its
    /// `serial:DEVICE:BAUD` address, the far end speaks MAVLink on the other side.
    #[tokio::test]
    async fn talks_over_a_serial_device() {
        use tokio_serial::SerialPort;
        let (far, near) = tokio_serial::SerialStream::pair().expect("a pty pair");
        let device = near.name().expect("the pty has a name");
        drop(near);
        let addr: Address = format!("serial:{device}:57600").parse().unwrap();
        let mut me = Connection::open(&addr, 1, 191, None).await.unwrap();
        let mut vehicle = Connection::over_stream(far, 1, 1, None);
        let hb = Message::HEARTBEAT(d::HEARTBEAT_DATA::default());
        let five = std::time::Duration::from_secs(5);
        vehicle.send(&hb).await.unwrap();
        let (h, got) = tokio::time::timeout(five, me.recv())
            .await
            .unwrap()
            .unwrap();
        assert!(matches!(got, Message::HEARTBEAT(_)));
        assert_eq!((h.system_id, h.component_id), (1, 1));
        me.send(&hb).await.unwrap();
        let (h, _) = tokio::time::timeout(five, vehicle.recv())
            .await
            .unwrap()
            .unwrap();
        assert_eq!(h.component_id, 191);
        // A device that is not there: the error names the address.
        let gone: Address = "serial:/dev/does-not-exist:57600".parse().unwrap();
        let e = Connection::open(&gone, 1, 191, None).await.err().unwrap();
        assert!(
            e.to_string()
                .starts_with("cannot open serial:/dev/does-not-exist:57600"),
            "{e}"
        );
    }

    #[tokio::test]
    async fn talks_to_the_sim_over_udp_and_tcp() {
        let mut c = Connection::open(&"udpin:127.0.0.1:0".parse().unwrap(), 1, 191, None)
            .await
            .unwrap();
        let mut s = SimSettings::new(AutopilotConfig::new(Personality::Px4));
        s.udp_out = c.local_addr().unwrap();
        s.bind = "127.0.0.1:0".parse().unwrap();
        // Any free port, bound by the sim and kept: no port is found free and let go.
        s.tcp_listen = Some("127.0.0.1:0".parse().unwrap());
        s.speed = 10.0;
        let sim = Sim::bind(s).unwrap();
        let tcp = sim.tcp_addr().unwrap().expect("the sim serves TCP");
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let sim = tokio::spawn(sim.run(async {
            let _ = stopped.await;
        }));
        let five = std::time::Duration::from_secs(5);
        // UDP: the sim finds us; we answer to whoever sent.
        let hb = tokio::time::timeout(five, async {
            loop {
                if let (_, Message::HEARTBEAT(h)) = c.recv().await.unwrap() {
                    return h;
                }
            }
        })
        .await
        .unwrap();
        assert_eq!(hb.autopilot, d::MavAutopilot::MAV_AUTOPILOT_PX4);
        assert_eq!(
            tokio::time::timeout(five, ack_of(&mut c, d::MavCmd::MAV_CMD_REQUEST_MESSAGE))
                .await
                .unwrap(),
            d::MavResult::MAV_RESULT_ACCEPTED
        );
        // TCP, as to ArduPilot SITL's 5760.
        let mut t = tokio::time::timeout(
            five,
            Connection::open(&format!("tcpout:{tcp}").parse().unwrap(), 1, 191, None),
        )
        .await
        .unwrap()
        .unwrap();
        assert_eq!(
            tokio::time::timeout(five, ack_of(&mut t, d::MavCmd::MAV_CMD_REQUEST_MESSAGE))
                .await
                .unwrap(),
            d::MavResult::MAV_RESULT_ACCEPTED
        );
        let _ = stop.send(());
        sim.await.unwrap().unwrap();
    }
}
