//! MAVLink framing, signing, link health, transports, tlog files and the MAVROS-compatible
//! conversion to ROS messages: no DDS.
//!
//! Layers, bottom up:
//! - [`frame`]: [`RawFrame`] (one frame, byte-exact) and the encoder of outgoing frames;
//! - [`parser`]: [`FrameParser`], streaming framing that counts every kind of bad input;
//! - [`signing`]: MAVLink 2 signing and verification;
//! - [`stats`]: per-(sysid, compid) link statistics;
//! - [`tlog`]: `.tlog` reader and writer.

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
