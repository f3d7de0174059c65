//! MAVLink frame encoding and a byte-stream frame parser (v1 and v2, signed or not), on top of
//! rust-mavlink's generated ardupilotmega messages.

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavlinkVersion, Message};

/// Start-of-frame marker of MAVLink 1.
pub const STX_V1: u8 = 0xFE;
/// Start-of-frame marker of MAVLink 2.
pub const STX_V2: u8 = 0xFD;
/// MAVLink 2 incompatibility flag: the frame is signed (13 more bytes).
const IFLAG_SIGNED: u8 = 0x01;

/// Encodes a MAVLink 2 frame (unsigned) from a raw payload.
pub fn frame_v2(
    seq: u8,
    sysid: u8,
    compid: u8,
    msgid: u32,
    payload: &[u8],
    extra_crc: u8,
) -> Vec<u8> {
    let len = payload.len().min(255);
    let mut f = Vec::with_capacity(12 + len);
    f.extend_from_slice(&[
        STX_V2,
        len as u8,
        0,
        0,
        seq,
        sysid,
        compid,
        (msgid & 0xFF) as u8,
        ((msgid >> 8) & 0xFF) as u8,
        ((msgid >> 16) & 0xFF) as u8,
    ]);
    f.extend_from_slice(&payload[..len]);
    let crc = mavlink::calculate_crc(&f[1..], extra_crc);
    f.extend_from_slice(&crc.to_le_bytes());
    f
}

/// Encodes `msg` as a MAVLink 2 frame.
pub fn encode(seq: u8, sysid: u8, compid: u8, msg: &MavMessage) -> Vec<u8> {
    let mut buf = [0u8; 255];
    let len = msg.ser(MavlinkVersion::V2, &mut buf);
    let id = msg.message_id();
    frame_v2(
        seq,
        sysid,
        compid,
        id,
        &buf[..len],
        MavMessage::extra_crc(id),
    )
}

/// One frame read off a link, checked but not yet decoded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawFrame {
    /// Protocol version.
    pub version: u8,
    /// Sequence number.
    pub seq: u8,
    /// Sender's system id.
    pub sysid: u8,
    /// Sender's component id.
    pub compid: u8,
    /// Message id.
    pub msgid: u32,
    /// Payload as received (MAVLink 2 payloads may be truncated of trailing zeros).
    pub payload: Vec<u8>,
}

impl RawFrame {
    /// Decodes the payload with the ardupilotmega dialect.
    pub fn decode(&self) -> Result<MavMessage, mavlink::error::ParserError> {
        let version = if self.version == 1 {
            MavlinkVersion::V1
        } else {
            MavlinkVersion::V2
        };
        MavMessage::parse(version, self.msgid, &self.payload)
    }

    /// The payload zero-padded to `len` bytes (MAVLink 2 truncation undone).
    pub fn padded(&self, len: usize) -> Vec<u8> {
        let mut p = self.payload.clone();
        if p.len() < len {
            p.resize(len, 0);
        }
        p
    }
}

/// Counts of what a parser dropped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ParseStats {
    /// Frames accepted.
    pub frames: u64,
    /// Frames with a bad checksum.
    pub crc_errors: u64,
    /// Frames of message ids the dialect does not know (their CRC cannot be checked).
    pub unknown_ids: u64,
    /// Bytes skipped while looking for a start of frame.
    pub skipped_bytes: u64,
}

/// Incremental frame parser: push bytes as they arrive, pop whole checked frames.
#[derive(Debug, Default)]
pub struct FrameParser {
    buf: Vec<u8>,
    /// What was accepted and dropped so far.
    pub stats: ParseStats,
}

fn known_extra_crc(msgid: u32) -> Option<u8> {
    MavMessage::default_message_from_id(msgid).map(|_| MavMessage::extra_crc(msgid))
}

impl FrameParser {
    /// A parser with an empty buffer.
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// The next complete, checked frame, or None when more bytes are needed.
    pub fn next_frame(&mut self) -> Option<RawFrame> {
        loop {
            let start = self.buf.iter().position(|&b| b == STX_V1 || b == STX_V2);
            match start {
                None => {
                    self.stats.skipped_bytes += self.buf.len() as u64;
                    self.buf.clear();
                    return None;
                }
                Some(i) if i > 0 => {
                    self.stats.skipped_bytes += i as u64;
                    self.buf.drain(..i);
                }
                _ => {}
            }
            if self.buf.len() < 2 {
                return None;
            }
            let v2 = self.buf[0] == STX_V2;
            let len = self.buf[1] as usize;
            let header = if v2 { 10 } else { 6 };
            if v2 && self.buf.len() >= 3 && self.buf[2] & !IFLAG_SIGNED != 0 {
                // Unknown incompatibility flags: not a frame start (or one we must not parse).
                self.stats.skipped_bytes += 1;
                self.buf.drain(..1);
                continue;
            }
            if self.buf.len() < header {
                return None;
            }
            let signed = v2 && self.buf[2] & IFLAG_SIGNED != 0;
            let total = header + len + 2 + if signed { 13 } else { 0 };
            if self.buf.len() < total {
                return None;
            }
            let (seq, sysid, compid, msgid) = if v2 {
                let id = u32::from(self.buf[7])
                    | u32::from(self.buf[8]) << 8
                    | u32::from(self.buf[9]) << 16;
                (self.buf[4], self.buf[5], self.buf[6], id)
            } else {
                (
                    self.buf[2],
                    self.buf[3],
                    self.buf[4],
                    u32::from(self.buf[5]),
                )
            };
            let Some(extra) = known_extra_crc(msgid) else {
                // Unknown message: its CRC cannot be checked; skip this start byte and resync
                // (a real unknown frame is then skipped byte by byte, as MAVProxy does).
                self.stats.unknown_ids += 1;
                self.buf.drain(..1);
                continue;
            };
            let crc = u16::from_le_bytes([self.buf[header + len], self.buf[header + len + 1]]);
            if mavlink::calculate_crc(&self.buf[1..header + len], extra) != crc {
                self.stats.crc_errors += 1;
                self.buf.drain(..1);
                continue;
            }
            let frame = RawFrame {
                version: if v2 { 2 } else { 1 },
                seq,
                sysid,
                compid,
                msgid,
                payload: self.buf[header..header + len].to_vec(),
            };
            self.buf.drain(..total);
            self.stats.frames += 1;
            return Some(frame);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::{
        HEARTBEAT_DATA, MavAutopilot, MavModeFlag, MavState, MavType,
    };

    fn heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 10,
            mavtype: MavType::MAV_TYPE_FIXED_WING,
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    }

    #[test]
    fn round_trip_through_a_noisy_split_stream() {
        let a = encode(7, 1, 1, &heartbeat());
        let mut p = FrameParser::new();
        p.push(&[0x00, 0x13, 0xFD]); // garbage including a false start byte
        p.push(&a[..5]);
        assert!(p.next_frame().is_none());
        p.push(&a[5..]);
        let f = p.next_frame().expect("frame");
        assert_eq!((f.seq, f.sysid, f.compid, f.msgid), (7, 1, 1, 0));
        assert_eq!(f.decode().expect("decodes"), heartbeat());
        assert!(p.next_frame().is_none());
    }

    #[test]
    fn a_corrupted_frame_is_counted_and_the_next_one_read() {
        let mut bad = encode(1, 1, 1, &heartbeat());
        let n = bad.len();
        bad[n - 3] ^= 0xFF;
        let good = encode(2, 1, 1, &heartbeat());
        let mut p = FrameParser::new();
        p.push(&bad);
        p.push(&good);
        let f = p.next_frame().expect("the good frame");
        assert_eq!(f.seq, 2);
        assert_eq!(p.stats.crc_errors, 1);
    }
}
