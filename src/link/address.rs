//! Connection addresses, parsed once: the one grammar of every `--connect`.
//!
//! | form | meaning |
//! |------|---------|
//! | `udpin:HOST:PORT` | listen on UDP `HOST:PORT`, answer whoever talks (PX4 SITL's offboard link: `udpin:0.0.0.0:14540`) |
//! | `udpout:HOST:PORT` | send UDP to `HOST:PORT` |
//! | `tcpout:HOST:PORT` | connect over TCP (ArduPilot SITL: `tcpout:127.0.0.1:5760`) |
//! | `tcpin:HOST:PORT` | accept one TCP connection |
//! | `serial:DEVICE:BAUD` | a serial port, e.g. `serial:/dev/ttyACM0:921600` |
//! | `udpin://HOST:PORT`, `udpout://HOST:PORT`, `tcpin://HOST:PORT`, `tcpout://HOST:PORT` | MAVSDK v2's forms of the above |
//! | `udp://[HOST]:PORT`, `tcp://HOST:PORT`, `serial://DEVICE:BAUD` | MAVSDK v1's: `udp://` listens (`udp://:14540` on every interface), `tcp://` connects |
//! | `udp:HOST:PORT`, `tcp:HOST:PORT` | pymavlink's and MAVProxy's: `udp:` listens, `tcp:` connects |
//! | `/dev/ttyACM0,57600`, `/dev/ttyACM0` | a serial device with its baud after a comma (pymavlink, MAVProxy), or alone at [`DEFAULT_BAUD`] |
//! | `HOST:PORT` | listen on UDP there (pymavlink's reading of a bare address) |
//!
//! The `--help` of every command that takes `--connect` prints [`GRAMMAR`]; a test parses
//! every form it lists and every example of `docs/flying.md`. A wrong string gets the closest
//! accepted form ("did you mean").

use std::fmt;
use std::net::{SocketAddr, ToSocketAddrs};

/// The baud rate of a serial device given without one: MAVProxy's default, and the SiK
/// telemetry radios'.
pub const DEFAULT_BAUD: u32 = 57600;

/// The grammar shown in `--help`.
pub const GRAMMAR: &str = "udpin:HOST:PORT (listen), udpout:HOST:PORT (send), \
tcpout:HOST:PORT (connect), tcpin:HOST:PORT (accept), serial:DEVICE:BAUD; MAVSDK's \
udpin://, udpout://, tcpin://, tcpout://, udp:// (listen), tcp:// (connect) and \
serial://DEVICE:BAUD; pymavlink's and MAVProxy's udp:HOST:PORT (listen), tcp:HOST:PORT \
(connect), DEVICE,BAUD and DEVICE alone (57600 baud); or HOST:PORT (listen on UDP) \
(for example udpin:0.0.0.0:14540, tcpout:127.0.0.1:5760, serial:/dev/ttyACM0:921600, \
udp://:14540, udpin://0.0.0.0:14540, tcp:127.0.0.1:5760, /dev/ttyACM0,57600, 127.0.0.1:14550)";

/// The schemes, each with what it means (for the closest-form hint).
const SCHEMES: [&str; 7] = ["udpin", "udpout", "tcpin", "tcpout", "udp", "tcp", "serial"];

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

/// A serial device and its baud: `DEVICE:BAUD`, `DEVICE,BAUD` or `DEVICE` alone
/// ([`DEFAULT_BAUD`]).
fn serial(text: &str, rest: &str) -> Result<Address, AddressError> {
    let err = |why: String| AddressError {
        text: text.to_string(),
        why,
    };
    let split = rest.rsplit_once(',').or_else(|| {
        rest.rsplit_once(':')
            .filter(|(_, b)| !b.is_empty() && b.chars().all(|c| c.is_ascii_alphanumeric()))
    });
    let (device, baud) = match split {
        Some((device, baud)) => {
            let baud: u32 = baud
                .parse()
                .map_err(|_| err(format!("baud rate \"{baud}\" is not a number")))?;
            (device, baud)
        }
        None => (rest, DEFAULT_BAUD),
    };
    if device.is_empty() {
        return Err(err("missing the serial device".into()));
    }
    if baud == 0 {
        return Err(err("the baud rate must be positive".into()));
    }
    Ok(Address::Serial {
        device: device.to_string(),
        baud,
    })
}

/// The address of `scheme` and the rest after it.
fn of_scheme(text: &str, scheme: &str, rest: &str) -> Option<Result<Address, AddressError>> {
    Some(match scheme {
        "udpin" | "udp" => socket(text, rest, "0.0.0.0").map(Address::UdpIn),
        "udpout" => socket(text, rest, "127.0.0.1").map(Address::UdpOut),
        "tcpout" | "tcp" => {
            socket(text, rest, "127.0.0.1").map(|_| Address::TcpOut(rest.to_string()))
        }
        "tcpin" => socket(text, rest, "0.0.0.0").map(Address::TcpIn),
        "serial" => serial(text, rest),
        _ => return None,
    })
}

/// Whether `t` is a bare `HOST:PORT` (one colon, a port after it, no scheme).
fn bare(t: &str) -> bool {
    t.matches(':').count() == 1
        && t.rsplit_once(':').is_some_and(|(h, p)| {
            !h.is_empty() && !p.is_empty() && p.chars().all(|c| c.is_ascii_digit())
        })
        && !SCHEMES.iter().any(|s| t.starts_with(&format!("{s}:")))
}

impl std::str::FromStr for Address {
    type Err = AddressError;

    fn from_str(text: &str) -> Result<Self, AddressError> {
        let t = text.trim();
        let err = |why: String| AddressError {
            text: text.to_string(),
            why,
        };
        // A device path: /dev/ttyACM0,57600 or /dev/ttyACM0 (pymavlink, MAVProxy).
        if t.starts_with('/') {
            return serial(text, t);
        }
        if bare(t) {
            return socket(text, t, "0.0.0.0").map(Address::UdpIn);
        }
        let (scheme, rest) = match t.split_once("://") {
            Some((s, r)) => (s, r),
            None => t.split_once(':').ok_or_else(|| {
                err("missing the scheme (udpin:, udpout:, tcpout:, tcpin:, serial:, ...)".into())
            })?,
        };
        if let Some(a) = of_scheme(text, scheme, rest) {
            return a;
        }
        // The first of the closest in `SCHEMES`' order (the canonical forms first).
        let closest = SCHEMES
            .iter()
            .map(|s| (strsim::levenshtein(&scheme.to_ascii_lowercase(), s), *s))
            .min_by_key(|(d, _)| *d)
            .filter(|(d, _)| *d <= 2);
        Err(err(match closest {
            Some((_, s)) => format!("unknown scheme \"{scheme}\"; did you mean \"{s}:{rest}\"?"),
            None => format!("unknown scheme \"{scheme}\""),
        }))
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

/// Why a signing key file holds no key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SigningKeyError {
    /// Nothing but white space.
    #[error("the signing key file is empty")]
    Empty,
    /// A pair of the 64 hex characters is not hex (never, once checked; kept typed rather
    /// than unwrapped).
    #[error(transparent)]
    Hex(#[from] std::num::ParseIntError),
}

/// A MAVLink 2 signing key: 64 hex characters, or any other text taken as a passphrase and
/// hashed with SHA-256 (as MAVProxy's `signing setup` does).
///
/// # Errors
/// The text is empty.
pub fn signing_key(text: &str) -> Result<[u8; 32], SigningKeyError> {
    let t = text.trim();
    if t.is_empty() {
        return Err(SigningKeyError::Empty);
    }
    if t.len() == 64 && t.chars().all(|c| c.is_ascii_hexdigit()) {
        let mut key = [0u8; 32];
        for (i, k) in key.iter_mut().enumerate() {
            *k = u8::from_str_radix(&t[2 * i..2 * i + 2], 16)?;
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
            // MAVSDK v2.
            ("udpin://0.0.0.0:14540", "udpin:0.0.0.0:14540"),
            ("tcpin://0.0.0.0:5762", "tcpin:0.0.0.0:5762"),
            ("tcpout://127.0.0.1:5760", "tcpout:127.0.0.1:5760"),
            // pymavlink and MAVProxy.
            ("udp:127.0.0.1:14550", "udpin:127.0.0.1:14550"),
            ("tcp:127.0.0.1:5760", "tcpout:127.0.0.1:5760"),
            ("/dev/ttyACM0,57600", "serial:/dev/ttyACM0:57600"),
            ("/dev/ttyUSB0", "serial:/dev/ttyUSB0:57600"),
            ("serial:/dev/ttyUSB0", "serial:/dev/ttyUSB0:57600"),
            ("127.0.0.1:14550", "udpin:127.0.0.1:14550"),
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
            ("serial:/dev/ttyACM0,fast", "baud rate \"fast\""),
            ("http://x:1", "unknown scheme \"http\""),
            (
                "udpn:0.0.0.0:14540",
                "did you mean \"udpin:0.0.0.0:14540\"?",
            ),
            (
                "tpcout://127.0.0.1:5760",
                "did you mean \"tcpout:127.0.0.1:5760\"?",
            ),
            ("14540", "missing the scheme"),
        ] {
            let e = text.parse::<Address>().unwrap_err();
            assert!(e.to_string().contains(why), "{text}: {e}");
            assert!(e.to_string().contains("expected udpin:HOST:PORT (listen)"));
        }
    }

    #[test]
    fn every_connection_in_the_flying_guide_parses() {
        let page = include_str!("../../docs/flying.md");
        let start = page
            .find("## Connections")
            .expect("docs/flying.md has its Connections");
        let rows = page[start..]
            .lines()
            .skip_while(|l| !l.starts_with('|'))
            .take_while(|l| l.starts_with('|'));
        let mut seen = 0;
        for row in rows.filter(|l| l.starts_with("| `")) {
            let first = row.split(" | ").next().unwrap_or_default();
            for example in first.split('`').skip(1).step_by(2) {
                if example.contains("HOST") || example.contains("PORT") {
                    continue;
                }
                seen += 1;
                assert!(example.parse::<Address>().is_ok(), "{example}");
            }
        }
        assert!(seen >= 10, "only {seen} examples in docs/flying.md's table");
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
        assert_eq!(signing_key("  "), Err(SigningKeyError::Empty));
        assert_eq!(
            SigningKeyError::Empty.to_string(),
            "the signing key file is empty"
        );
    }
}
