//! Connection addresses, parsed once.
//!
//! | form | meaning |
//! |------|---------|
//! | `udpin:HOST:PORT` | listen on UDP `HOST:PORT`, answer whoever talks (PX4 SITL's offboard link: `udpin:0.0.0.0:14540`) |
//! | `udpout:HOST:PORT` | send UDP to `HOST:PORT` |
//! | `tcpout:HOST:PORT` | connect over TCP (ArduPilot SITL: `tcpout:127.0.0.1:5760`) |
//! | `tcpin:HOST:PORT` | accept one TCP connection |
//! | `serial:DEVICE:BAUD` | a serial port, e.g. `serial:/dev/ttyACM0:921600` |
//! | `udp://[HOST]:PORT` | MAVSDK's form of `udpin:` (`udp://:14540` listens on every interface) |
//! | `udpout://HOST:PORT` | MAVSDK's form of `udpout:` |
//! | `tcp://HOST:PORT` | MAVSDK's form of `tcpout:` |
//! | `serial:///dev/ttyUSB0:57600` | MAVSDK's form of `serial:` |
//!
//! The `--help` of every command that takes `--connect` prints [`GRAMMAR`], and a test parses
//! every form it lists.

use std::fmt;
use std::net::{SocketAddr, ToSocketAddrs};

/// The grammar shown in `--help`.
pub const GRAMMAR: &str = "udpin:HOST:PORT, udpout:HOST:PORT, tcpout:HOST:PORT, tcpin:HOST:PORT, \
serial:DEVICE:BAUD, or MAVSDK-style udp://[HOST]:PORT, udpout://HOST:PORT, tcp://HOST:PORT, \
serial:///DEVICE:BAUD (for example udpin:0.0.0.0:14540, tcpout:127.0.0.1:5760, \
serial:/dev/ttyACM0:921600, udp://:14540)";

/// Where a MAVLink connection goes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Address {
    /// Listen on UDP, reply to the last sender.
    UdpIn(SocketAddr),
    /// Send UDP to a fixed peer.
    UdpOut(SocketAddr),
    /// Connect over TCP.
    TcpOut(String),
    /// Accept one TCP connection.
    TcpIn(SocketAddr),
    /// A serial device at a baud rate.
    Serial {
        /// The device path.
        device: String,
        /// Baud rate.
        baud: u32,
    },
}

/// Why an address does not parse.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("\"{text}\" is not a connection address: {why}\n  expected {GRAMMAR}")]
pub struct AddressError {
    /// The text given.
    pub text: String,
    /// What is wrong with it.
    pub why: String,
}

fn socket(text: &str, hostport: &str, default_host: &str) -> Result<SocketAddr, AddressError> {
    let err = |why: String| AddressError {
        text: text.to_string(),
        why,
    };
    let (host, port) = hostport
        .rsplit_once(':')
        .ok_or_else(|| err("missing :PORT".into()))?;
    let host = if host.is_empty() {
        default_host
    } else {
        host.trim_start_matches('[').trim_end_matches(']')
    };
    let port: u16 = port
        .parse()
        .map_err(|_| err(format!("port \"{port}\" is not a number from 0 to 65535")))?;
    (host, port)
        .to_socket_addrs()
        .map_err(|e| err(format!("cannot resolve host \"{host}\": {e}")))?
        .next()
        .ok_or_else(|| err(format!("host \"{host}\" has no address")))
}

fn serial(text: &str, rest: &str) -> Result<Address, AddressError> {
    let err = |why: String| AddressError {
        text: text.to_string(),
        why,
    };
    let (device, baud) = rest
        .rsplit_once(':')
        .ok_or_else(|| err("missing :BAUD after the device".into()))?;
    if device.is_empty() {
        return Err(err("missing the serial device".into()));
    }
    let baud: u32 = baud
        .parse()
        .map_err(|_| err(format!("baud rate \"{baud}\" is not a number")))?;
    if baud == 0 {
        return Err(err("the baud rate must be positive".into()));
    }
    Ok(Address::Serial {
        device: device.to_string(),
        baud,
    })
}

impl std::str::FromStr for Address {
    type Err = AddressError;

    fn from_str(text: &str) -> Result<Self, AddressError> {
        let t = text.trim();
        let err = |why: &str| AddressError {
            text: text.to_string(),
            why: why.to_string(),
        };
        if let Some(rest) = t.strip_prefix("udp://") {
            return Ok(Address::UdpIn(socket(text, rest, "0.0.0.0")?));
        }
        if let Some(rest) = t.strip_prefix("udpout://") {
            return Ok(Address::UdpOut(socket(text, rest, "127.0.0.1")?));
        }
        if let Some(rest) = t.strip_prefix("tcp://") {
            socket(text, rest, "127.0.0.1")?;
            return Ok(Address::TcpOut(rest.to_string()));
        }
        if let Some(rest) = t.strip_prefix("serial://") {
            return serial(text, rest);
        }
        let (scheme, rest) = t
            .split_once(':')
            .ok_or_else(|| err("missing the scheme (udpin:, udpout:, tcpout:, tcpin:, serial:)"))?;
        match scheme {
            "udpin" => Ok(Address::UdpIn(socket(text, rest, "0.0.0.0")?)),
            "udpout" => Ok(Address::UdpOut(socket(text, rest, "127.0.0.1")?)),
            "tcpout" => {
                socket(text, rest, "127.0.0.1")?;
                Ok(Address::TcpOut(rest.to_string()))
            }
            "tcpin" => Ok(Address::TcpIn(socket(text, rest, "0.0.0.0")?)),
            "serial" => serial(text, rest),
            other => Err(err(&format!("unknown scheme \"{other}\""))),
        }
    }
}

impl fmt::Display for Address {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Address::UdpIn(a) => write!(f, "udpin:{a}"),
            Address::UdpOut(a) => write!(f, "udpout:{a}"),
            Address::TcpOut(a) => write!(f, "tcpout:{a}"),
            Address::TcpIn(a) => write!(f, "tcpin:{a}"),
            Address::Serial { device, baud } => write!(f, "serial:{device}:{baud}"),
        }
    }
}

/// A MAVLink 2 signing key: 64 hex characters, or any other text taken as a passphrase and
/// hashed with SHA-256 (as MAVProxy's `signing setup` does).
pub fn signing_key(text: &str) -> Result<[u8; 32], String> {
    let t = text.trim();
    if t.is_empty() {
        return Err("the signing key file is empty".to_string());
    }
    if t.len() == 64 && t.chars().all(|c| c.is_ascii_hexdigit()) {
        let mut key = [0u8; 32];
        for (i, k) in key.iter_mut().enumerate() {
            *k = u8::from_str_radix(&t[2 * i..2 * i + 2], 16).map_err(|e| e.to_string())?;
        }
        return Ok(key);
    }
    use sha2::Digest;
    Ok(sha2::Sha256::digest(t.as_bytes()).into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_form_in_the_grammar_parses() {
        let cases = [
            ("udpin:0.0.0.0:14540", "udpin:0.0.0.0:14540"),
            ("udpout:127.0.0.1:14550", "udpout:127.0.0.1:14550"),
            ("tcpout:127.0.0.1:5760", "tcpout:127.0.0.1:5760"),
            ("tcpin:0.0.0.0:5760", "tcpin:0.0.0.0:5760"),
            ("serial:/dev/ttyACM0:921600", "serial:/dev/ttyACM0:921600"),
            ("udp://:14540", "udpin:0.0.0.0:14540"),
            ("udp://127.0.0.1:14540", "udpin:127.0.0.1:14540"),
            ("udpout://127.0.0.1:14550", "udpout:127.0.0.1:14550"),
            ("tcp://127.0.0.1:5760", "tcpout:127.0.0.1:5760"),
            ("serial:///dev/ttyUSB0:57600", "serial:/dev/ttyUSB0:57600"),
        ];
        for (text, canonical) in cases {
            let a: Address = text.parse().unwrap_or_else(|e| panic!("{text}: {e}"));
            assert_eq!(a.to_string(), canonical);
            assert_eq!(a.to_string().parse::<Address>().unwrap(), a);
        }
        // The examples in the grammar itself parse.
        let examples = GRAMMAR
            .split("for example ")
            .nth(1)
            .unwrap()
            .trim_end_matches(')');
        for e in examples.split(", ") {
            assert!(e.parse::<Address>().is_ok(), "{e}");
        }
    }

    #[test]
    fn bad_addresses_say_why() {
        for (text, why) in [
            ("udpin:0.0.0.0", "missing :PORT"),
            ("udpin:0.0.0.0:99999", "port \"99999\" is not a number"),
            ("serial:/dev/ttyACM0", "missing :BAUD"),
            ("serial:/dev/ttyACM0:fast", "baud rate \"fast\""),
            ("http://x:1", "unknown scheme \"http\""),
            ("14540", "missing the scheme"),
        ] {
            let e = text.parse::<Address>().unwrap_err();
            assert!(e.to_string().contains(why), "{text}: {e}");
            assert!(e.to_string().contains("expected udpin:HOST:PORT"));
        }
    }

    #[test]
    fn signing_keys_are_hex_or_passphrases() {
        let hex = "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff";
        let k = signing_key(hex).unwrap();
        assert_eq!(k[1], 0x11);
        assert_eq!(k[31], 0xff);
        // SHA-256("abc"), the FIPS 180-2 test vector.
        let k = signing_key("abc").unwrap();
        assert_eq!(k[..4], [0xba, 0x78, 0x16, 0xbf]);
        assert!(signing_key("  ").is_err());
    }
}
