//! The MAVLink transport: where a connection goes ([`Address`]) and its signing key.
//!
//! Parsed once from the command line; a [`Connection`] (UDP in or out, TCP out or in) owns
//! its socket and speaks typed messages through the `mavlink` crate ([`Codec`]); one link
//! carrying several vehicles is a [`hub`] with a port per system id.

mod address;
mod connection;
pub mod forward;
mod frame;
pub mod hub;
mod modes;

pub use address::{signing_key, Address, AddressError, SigningKeyError, GRAMMAR};
pub use connection::{Connection, Header, LinkError};
pub use frame::{dialect, ids, message_name, read_stream, Codec, DecodeError, Message, Received};
pub use modes::{Mode, Personality};
