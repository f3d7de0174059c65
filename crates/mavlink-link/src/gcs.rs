//! `--gcs` forwarding, as MAVROS's `gcs_url` and mavlink-router do: every frame accepted from
//! the vehicle goes to the ground station, every valid frame from the ground station goes to the
//! vehicle, byte for byte (signature included). Junk from the ground station is not forwarded;
//! it is counted by the forwarder's own parser.

use crate::frame::{FrameCheck, RawFrame};
use crate::parser::{FrameParser, ParseEvent, ParserStats};

/// Parses the ground-station side and counts what crosses.
#[derive(Debug, Default)]
pub struct GcsForwarder {
    parser: FrameParser,
    /// Frames sent to the ground station.
    pub to_gcs: u64,
    /// Frames sent to the vehicle.
    pub to_vehicle: u64,
    /// Forward frames of unknown message ids from the ground station too (default true: the
    /// bridge does not know every dialect a GCS may speak).
    pub forward_unknown: bool,
}

impl GcsForwarder {
    /// A forwarder.
    pub fn new() -> GcsForwarder {
        GcsForwarder {
            forward_unknown: true,
            ..Default::default()
        }
    }

    /// Bytes from the ground station (`datagram`: one UDP datagram); returns the frames to send
    /// to the vehicle, unchanged.
    pub fn from_gcs(&mut self, data: &[u8], datagram: bool) -> Vec<RawFrame> {
        self.parser.push(data);
        if datagram {
            self.parser.finish();
        }
        let mut out = Vec::new();
        while let Some(ev) = self.parser.next_event() {
            if let ParseEvent::Frame { frame, .. } = ev
                && (frame.check() == FrameCheck::Verified || self.forward_unknown)
            {
                out.push(frame);
            }
        }
        self.to_vehicle += out.len() as u64;
        out
    }

    /// A frame accepted from the vehicle: the bytes to send to the ground station.
    pub fn from_vehicle<'a>(&mut self, frame: &'a RawFrame) -> &'a [u8] {
        self.to_gcs += 1;
        frame.bytes()
    }

    /// Counters of the ground-station side parser.
    pub fn gcs_parser_stats(&self) -> &ParserStats {
        self.parser.stats()
    }
}
