//! MAVLink 2 frames on the wire, through the `mavlink` crate (never parsed by hand): the
//! dialect, the sender's identity and sequence, and message signing.

use mavlink::{MavHeader, MavlinkVersion, SigningConfig, SigningData};

/// The dialect spoken everywhere: ArduPilot's, a superset of `common`.
pub use mavlink::dialects::ardupilotmega as dialect;
/// A message of the dialect.
pub type Message = dialect::MavMessage;

/// Ids of the messages requested and streamed (`SET_MESSAGE_INTERVAL`, `REQUEST_MESSAGE`),
/// from the generated dialect.
pub mod ids {
    use super::dialect as d;
    use mavlink::MessageData;

    /// HEARTBEAT.
    pub const HEARTBEAT: u32 = d::HEARTBEAT_DATA::ID;
    /// SYS_STATUS (battery).
    pub const SYS_STATUS: u32 = d::SYS_STATUS_DATA::ID;
    /// ATTITUDE.
    pub const ATTITUDE: u32 = d::ATTITUDE_DATA::ID;
    /// LOCAL_POSITION_NED.
    pub const LOCAL_POSITION_NED: u32 = d::LOCAL_POSITION_NED_DATA::ID;
    /// GLOBAL_POSITION_INT.
    pub const GLOBAL_POSITION_INT: u32 = d::GLOBAL_POSITION_INT_DATA::ID;
    /// BATTERY_STATUS.
    pub const BATTERY_STATUS: u32 = d::BATTERY_STATUS_DATA::ID;
    /// AUTOPILOT_VERSION.
    pub const AUTOPILOT_VERSION: u32 = d::AUTOPILOT_VERSION_DATA::ID;
    /// EKF_STATUS_REPORT (ArduPilot).
    pub const EKF_STATUS_REPORT: u32 = d::EKF_STATUS_REPORT_DATA::ID;
    /// ESTIMATOR_STATUS (PX4).
    pub const ESTIMATOR_STATUS: u32 = d::ESTIMATOR_STATUS_DATA::ID;
    /// HOME_POSITION.
    pub const HOME_POSITION: u32 = d::HOME_POSITION_DATA::ID;
    /// EXTENDED_SYS_STATE (landed state).
    pub const EXTENDED_SYS_STATE: u32 = d::EXTENDED_SYS_STATE_DATA::ID;
    /// GPS_GLOBAL_ORIGIN (the EKF origin).
    pub const GPS_GLOBAL_ORIGIN: u32 = d::GPS_GLOBAL_ORIGIN_DATA::ID;
    /// SIM_STATE (ArduPilot SITL's ground truth).
    pub const SIM_STATE: u32 = d::SIM_STATE_DATA::ID;
}

/// Encodes and decodes frames for one endpoint.
pub struct Codec {
    system_id: u8,
    component_id: u8,
    sequence: u8,
    signing: Option<SigningData>,
}

/// A frame that was not accepted.
#[derive(Clone, Debug, thiserror::Error)]
pub enum DecodeError {
    /// Not a valid frame of the dialect (bad CRC, unknown id, truncated), or a frame whose
    /// signature is missing or wrong when signing is required.
    #[error("rejected frame: {0}")]
    Rejected(String),
}

impl Codec {
    /// An endpoint with identity `system_id/component_id`; with a key, outgoing frames are
    /// signed and incoming frames must be signed with it.
    pub fn new(system_id: u8, component_id: u8, key: Option<[u8; 32]>) -> Self {
        let signing = key.map(|k| SigningData::from_config(SigningConfig::new(k, 0, true, false)));
        Codec {
            system_id,
            component_id,
            sequence: 0,
            signing,
        }
    }

    /// The frame of `msg`, with the next sequence number.
    pub fn encode(&mut self, msg: &Message) -> Vec<u8> {
        let header = MavHeader {
            system_id: self.system_id.into(),
            component_id: self.component_id,
            sequence: self.sequence,
        };
        self.sequence = self.sequence.wrapping_add(1);
        let mut out = Vec::with_capacity(64);
        // Writing into a Vec cannot fail.
        let _ = mavlink::write_v2_msg_signed(&mut out, header, msg, self.signing.as_ref());
        out
    }

    /// Every message in a datagram (a datagram may carry several frames), each with its
    /// frame's bytes as received.
    pub fn decode(&self, bytes: &[u8]) -> Vec<Result<Received, DecodeError>> {
        let mut reader = mavlink::MavlinkReader::new(bytes);
        let mut out = Vec::new();
        loop {
            let raw = reader
                .read_raw_message_signed::<Message>(MavlinkVersion::V2, self.signing.as_ref());
            match raw.map(|r| parse_raw(&r)) {
                Ok(Ok(m)) => out.push(Ok(m)),
                Ok(Err(e)) => {
                    out.push(Err(e));
                    break;
                }
                Err(mavlink::error::MessageReadError::Io(_)) => break,
                Err(e) => {
                    out.push(Err(DecodeError::Rejected(e.to_string())));
                    break;
                }
            }
        }
        if out.is_empty() && !bytes.is_empty() {
            // The reader skips what it cannot accept; say so rather than return nothing.
            let why = if self.signing.is_some() {
                "no valid frame: unsigned, badly signed or corrupt"
            } else {
                "no valid frame: corrupt or of another dialect"
            };
            out.push(Err(DecodeError::Rejected(why.to_string())));
        }
        out
    }
}

/// The message's MAVLink name, e.g. `HEARTBEAT`.
pub fn message_name(m: &Message) -> &'static str {
    mavlink::Message::message_name(m)
}

/// A received message: its header, the message, and the frame's bytes as they came.
pub type Received = (MavHeader, Message, Vec<u8>);

/// The message of a frame that passed the CRC (and signature) check.
fn parse_raw(raw: &mavlink::MAVLinkMessageRaw) -> Result<Received, DecodeError> {
    use mavlink::Message as _;
    let mavlink::MAVLinkMessageRaw::V2(v2) = raw else {
        return Err(DecodeError::Rejected("a MAVLink 1 frame".into()));
    };
    let header = MavHeader {
        system_id: v2.system_id(),
        component_id: v2.component_id(),
        sequence: v2.sequence(),
    };
    let msg = Message::parse(MavlinkVersion::V2, v2.message_id(), v2.payload())
        .map_err(|e| DecodeError::Rejected(e.to_string()))?;
    Ok((header, msg, v2.raw_bytes().to_vec()))
}

/// Reads frames from a byte stream (TCP, serial) as they arrive, in a task of its own, and
/// passes every message — or why a frame was refused — to the channel it returns. The task
/// ends when the stream does or the receiver is dropped.
pub fn read_stream<R>(
    stream: R,
    key: Option<[u8; 32]>,
) -> tokio::sync::mpsc::Receiver<Result<Received, DecodeError>>
where
    R: tokio::io::AsyncRead + Unpin + Send + 'static,
{
    let (tx, rx) = tokio::sync::mpsc::channel(256);
    tokio::spawn(async move {
        let signing = key.map(|k| SigningData::from_config(SigningConfig::new(k, 0, true, false)));
        let mut reader = mavlink::AsyncMavlinkReader::new(stream);
        loop {
            let got = reader
                .read_raw_message_signed::<Message>(MavlinkVersion::V2, signing.as_ref())
                .await;
            let item = match got {
                Ok(raw) => parse_raw(&raw),
                Err(mavlink::error::MessageReadError::Io(_)) => return,
                Err(e) => Err(DecodeError::Rejected(e.to_string())),
            };
            if tx.send(item).await.is_err() {
                return;
            }
        }
    });
    rx
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::{
        MavAutopilot, MavModeFlag, MavState, MavType, HEARTBEAT_DATA,
    };

    fn heartbeat() -> Message {
        Message::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 6 << 16,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            system_status: MavState::MAV_STATE_STANDBY,
            mavlink_version: 3,
        })
    }

    #[test]
    fn frames_round_trip_and_count_their_sequence() {
        let mut a = Codec::new(1, 1, None);
        let b = Codec::new(255, 190, None);
        let mut bytes = a.encode(&heartbeat());
        bytes.extend(a.encode(&heartbeat()));
        let got = b.decode(&bytes);
        assert_eq!(got.len(), 2);
        let (h0, m0, f0) = got[0].as_ref().unwrap();
        let (h1, _, _) = got[1].as_ref().unwrap();
        // The bytes as they came, frame by frame.
        assert_eq!(f0.as_slice(), &bytes[..f0.len()]);
        assert_eq!(
            (h0.system_id, h0.component_id, h0.sequence, h1.sequence),
            (1, 1, 0, 1)
        );
        assert_eq!(*m0, heartbeat());
    }

    #[test]
    fn signing_rejects_unsigned_and_wrongly_signed_frames() {
        let key = [7u8; 32];
        let mut signed = Codec::new(1, 1, Some(key));
        let mut plain = Codec::new(1, 1, None);
        let mut other = Codec::new(1, 1, Some([8u8; 32]));
        let receiver = Codec::new(2, 1, Some(key));
        assert!(receiver.decode(&signed.encode(&heartbeat()))[0].is_ok());
        assert!(receiver.decode(&plain.encode(&heartbeat()))[0].is_err());
        assert!(receiver.decode(&other.encode(&heartbeat()))[0].is_err());
    }
}
