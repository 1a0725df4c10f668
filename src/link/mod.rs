//! The MAVLink transport: where a connection goes ([`Address`]) and its signing key.
//!
//! Parsed once from the command line; the transports (UDP, TCP, serial) build on the
//! `mavlink` crate and are the only owners of their sockets.

mod address;
mod frame;

pub use address::{signing_key, Address, AddressError, GRAMMAR};
pub use frame::{dialect, read_stream, Codec, DecodeError, Message};
