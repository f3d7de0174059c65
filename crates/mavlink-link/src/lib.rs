//! MAVLink framing, signing, link health, transports, tlog files and the MAVROS-compatible
//! conversion to ROS messages: no DDS.
//!
//! Layers, bottom up:
//! - [`frame`]: [`RawFrame`] (one frame, byte-exact, stored inline) and [`FrameEncoder`];
//!   [`dialect`]: the ardupilotmega dialect's CRC extras and payload lengths; [`crc`];
//! - [`parser`]: [`FrameParser`], streaming framing that resynchronises inside failed frames and
//!   counts every kind of bad input (junk, checksum, truncation, length, incompat flags, unknown
//!   ids) with its byte offset;
//! - [`signing`]: MAVLink 2 signing and verification with replay protection; MAVProxy key files;
//! - [`stats`]: per-(sysid, compid) link statistics (sequence loss across the wrap, late and
//!   duplicate frames, rates, heartbeat timeout);
//! - [`frames`], [`modes`], [`geoid`], [`convert`]: the MAVROS conversions to ROS messages
//!   ([`convert::Converter`], tagged with their topics);
//! - [`link`]: [`link::LinkProcessor`], parser + signing + statistics + conversion of one link,
//!   and the LinkStatus / DiagnosticArray messages;
//! - [`tlog`]: `.tlog` reader (damage reported with file and offset) and writer;
//!   [`offline`]: tlog to ROS messages with the live code, and back;
//! - [`wing`]: the wing deploy command and release protocol, the command protocol with retries;
//!   [`outgoing`]: our HEARTBEAT and stream-rate requests;
//! - [`transport`]: udpin / udpout / tcpin / tcpout / serial on tokio with reconnection;
//!   [`gcs`]: `--gcs` forwarding; [`bridge`]: the I/O core of the mavlink_bridge node.
//!
//! Units are SI, frames REP-103 (body FLU, world ENU) unless a name says NED/FRD; times are
//! nanoseconds since the Unix epoch (`i64`) unless stated.

#![warn(missing_docs)]
// Units are written in brackets, "[m]", "[rad/s]": not intra-doc links.
#![allow(rustdoc::broken_intra_doc_links)]

pub mod bridge;
pub mod convert;
pub mod crc;
pub mod dialect;
pub mod frame;
pub mod frames;
pub mod gcs;
pub mod geoid;
pub mod link;
pub mod modes;
pub mod offline;
pub mod outgoing;
pub mod parser;
pub mod signing;
pub mod stats;
pub mod tlog;
pub mod transport;
pub mod wing;

pub use dialect::MavMessage;
pub use frame::{FrameCheck, FrameEncoder, RawFrame, Version};
/// The rust-mavlink dialect module, for building outgoing messages.
pub use mavlink::dialects::ardupilotmega;
pub use parser::{FrameError, FrameErrorKind, FrameParser, ParseEvent, ParserStats};
pub use signing::{Signer, SigningKey, Verifier};
