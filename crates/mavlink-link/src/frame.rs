//! One MAVLink frame exactly as it is on the wire, and the encoder of outgoing frames.

use crate::crc;
use crate::dialect::{self, MavMessage};
use mavlink::{MavlinkVersion, Message};

/// Start marker of a MAVLink 1 frame.
pub const STX_V1: u8 = 0xFE;
/// Start marker of a MAVLink 2 frame.
pub const STX_V2: u8 = 0xFD;
/// MAVLink 1 header length (start marker to message id) [bytes].
pub const HEADER_LEN_V1: usize = 6;
/// MAVLink 2 header length (start marker to the 24-bit message id) [bytes].
pub const HEADER_LEN_V2: usize = 10;
/// Checksum length [bytes].
pub const CHECKSUM_LEN: usize = 2;
/// MAVLink 2 signature block length: link id, 48-bit timestamp, 48-bit signature [bytes].
pub const SIGNATURE_LEN: usize = 13;
/// MAVLink 2 incompatibility flag: the frame is signed.
pub const IFLAG_SIGNED: u8 = 0x01;
/// The incompatibility flags this implementation understands.
pub const IFLAGS_SUPPORTED: u8 = IFLAG_SIGNED;
/// Largest possible frame: MAVLink 2 header, 255 payload bytes, checksum, signature [bytes].
pub const MAX_FRAME_LEN: usize = HEADER_LEN_V2 + 255 + CHECKSUM_LEN + SIGNATURE_LEN;

/// MAVLink protocol version of a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Version {
    /// MAVLink 1 (start marker 0xFE).
    V1,
    /// MAVLink 2 (start marker 0xFD).
    V2,
}

impl Version {
    /// The protocol version number, 1 or 2.
    pub fn number(self) -> u8 {
        match self {
            Version::V1 => 1,
            Version::V2 => 2,
        }
    }

    pub(crate) fn to_mavlink(self) -> MavlinkVersion {
        match self {
            Version::V1 => MavlinkVersion::V1,
            Version::V2 => MavlinkVersion::V2,
        }
    }
}

/// How far a frame's integrity was verified.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum FrameCheck {
    /// Known message id; the checksum (with its CRC_EXTRA) matched and the length is valid.
    Verified,
    /// Unknown message id: without a CRC_EXTRA the checksum cannot be verified. The frame is
    /// kept (forwarded and recorded), but not decoded.
    UnknownMsgId,
}

/// A complete MAVLink frame, start marker to checksum (and signature when signed), byte for byte
/// as received. Stored inline (no allocation): [`MAX_FRAME_LEN`] bytes.
#[derive(Clone)]
pub struct RawFrame {
    buf: [u8; MAX_FRAME_LEN],
    len: u16,
    check: FrameCheck,
}

impl std::fmt::Debug for RawFrame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RawFrame")
            .field("version", &self.version())
            .field("sysid", &self.sysid())
            .field("compid", &self.compid())
            .field("msgid", &self.msgid())
            .field("seq", &self.seq())
            .field("len", &self.len)
            .field("signed", &self.is_signed())
            .field("check", &self.check)
            .finish()
    }
}

impl PartialEq for RawFrame {
    fn eq(&self, other: &Self) -> bool {
        self.bytes() == other.bytes()
    }
}
impl Eq for RawFrame {}

/// Error of [`RawFrame::from_bytes`]: the bytes are not exactly one valid frame.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameDecodeError {
    /// The buffer does not start with 0xFE or 0xFD.
    #[error("byte 0 is 0x{0:02X}, not a MAVLink start marker (0xFE or 0xFD)")]
    NoStartMarker(u8),
    /// The buffer is shorter than the frame its header announces.
    #[error("frame needs {needed} bytes, only {available} given")]
    Truncated {
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        available: usize,
    },
    /// The buffer is longer than the frame its header announces.
    #[error("frame is {frame_len} bytes, but {available} bytes were given")]
    TrailingBytes {
        /// Frame length [bytes].
        frame_len: usize,
        /// Bytes given.
        available: usize,
    },
    /// Unsupported MAVLink 2 incompatibility flags.
    #[error("unsupported MAVLink 2 incompat_flags 0x{0:02X}")]
    BadIncompatFlags(u8),
    /// Checksum mismatch.
    #[error("checksum 0x{got:04X} does not match 0x{expected:04X} (msgid {msgid})")]
    Crc {
        /// Message id.
        msgid: u32,
        /// Checksum in the frame.
        got: u16,
        /// Checksum computed.
        expected: u16,
    },
    /// Payload length impossible for the message id.
    #[error("payload length {len} invalid for msgid {msgid} (allowed {min}..={max})")]
    BadLength {
        /// Message id.
        msgid: u32,
        /// Payload length [bytes].
        len: usize,
        /// Smallest allowed [bytes].
        min: usize,
        /// Largest allowed [bytes].
        max: usize,
    },
}

/// Result of examining the bytes at a candidate start marker.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Candidate {
    /// Not enough bytes yet to decide; `needed` bytes in total would be.
    NeedMore { needed: usize },
    /// MAVLink 2 header with incompatibility flags this implementation does not know.
    BadIncompat { flags: u8 },
    /// Known message id, complete frame, checksum mismatch.
    Crc {
        len: usize,
        hdr: Header,
        got: u16,
        expected: u16,
    },
    /// Known message id, checksum correct, length impossible for the message.
    BadLength {
        len: usize,
        hdr: Header,
        min: usize,
        max: usize,
    },
    /// A verified frame of `len` bytes.
    Valid { len: usize },
    /// A complete frame of an unknown message id (checksum not verifiable).
    Unknown { len: usize },
}

/// Header fields of a frame (or of a frame candidate whose checksum failed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct Header {
    /// Protocol version.
    pub version: Version,
    /// Payload length [bytes].
    pub payload_len: u8,
    /// Sequence number.
    pub seq: u8,
    /// Sender system id.
    pub sysid: u8,
    /// Sender component id.
    pub compid: u8,
    /// Message id.
    pub msgid: u32,
}

/// Examines `b`, which starts with a start marker.
#[inline]
pub(crate) fn examine(b: &[u8]) -> Candidate {
    let (version, header_len) = match b.first() {
        Some(&STX_V1) => (Version::V1, HEADER_LEN_V1),
        _ => (Version::V2, HEADER_LEN_V2),
    };
    if b.len() < 3 {
        return Candidate::NeedMore { needed: header_len };
    }
    let payload_len = b[1] as usize;
    let mut frame_len = header_len + payload_len + CHECKSUM_LEN;
    if version == Version::V2 {
        let flags = b[2];
        if flags & !IFLAGS_SUPPORTED != 0 {
            return Candidate::BadIncompat { flags };
        }
        if flags & IFLAG_SIGNED != 0 {
            frame_len += SIGNATURE_LEN;
        }
    }
    if b.len() < frame_len {
        return Candidate::NeedMore { needed: frame_len };
    }
    let hdr = header_of(&b[..frame_len], version);
    let Some(info) = dialect::msg_info(hdr.msgid) else {
        return Candidate::Unknown { len: frame_len };
    };
    let body_end = header_len + payload_len;
    let expected = crc::frame_crc(&b[1..body_end], info.crc_extra);
    let got = u16::from_le_bytes([b[body_end], b[body_end + 1]]);
    if got != expected {
        return Candidate::Crc {
            len: frame_len,
            hdr,
            got,
            expected,
        };
    }
    let (min, max) = allowed_len(version, info);
    if payload_len < min || payload_len > max {
        return Candidate::BadLength {
            len: frame_len,
            hdr,
            min,
            max,
        };
    }
    Candidate::Valid { len: frame_len }
}

/// The payload lengths a frame of this message may have.
///
/// MAVLink 1: the base fields, optionally with extensions (the C library sends the base length;
/// pymavlink accepts longer frames and cuts them). MAVLink 2: trailing zero bytes are trimmed by
/// the sender but at least one byte stays (C library `_mav_trim_payload`, pymavlink `_pack`), so
/// 1 up to the length with every extension.
pub(crate) fn allowed_len(version: Version, info: dialect::MsgInfo) -> (usize, usize) {
    match version {
        Version::V1 => (info.min_len as usize, info.max_len as usize),
        Version::V2 => (1, info.max_len as usize),
    }
}

fn header_of(b: &[u8], version: Version) -> Header {
    match version {
        Version::V1 => Header {
            version,
            payload_len: b[1],
            seq: b[2],
            sysid: b[3],
            compid: b[4],
            msgid: b[5] as u32,
        },
        Version::V2 => Header {
            version,
            payload_len: b[1],
            seq: b[4],
            sysid: b[5],
            compid: b[6],
            msgid: u32::from_le_bytes([b[7], b[8], b[9], 0]),
        },
    }
}

/// Header fields of a possibly incomplete candidate, when enough bytes are there to read them.
pub(crate) fn partial_header(b: &[u8]) -> Option<Header> {
    let version = match *b.first()? {
        STX_V1 => Version::V1,
        STX_V2 => Version::V2,
        _ => return None,
    };
    let need = match version {
        Version::V1 => HEADER_LEN_V1,
        Version::V2 => HEADER_LEN_V2,
    };
    (b.len() >= need).then(|| header_of(b, version))
}

impl RawFrame {
    pub(crate) fn from_checked(bytes: &[u8], check: FrameCheck) -> RawFrame {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = bytes.len().min(MAX_FRAME_LEN);
        buf[..n].copy_from_slice(&bytes[..n]);
        RawFrame {
            buf,
            len: n as u16,
            check,
        }
    }

    /// Parses exactly one frame from `bytes` (no leading or trailing bytes), verifying the
    /// checksum when the message id is known.
    pub fn from_bytes(bytes: &[u8]) -> Result<RawFrame, FrameDecodeError> {
        match bytes.first() {
            Some(&STX_V1) | Some(&STX_V2) => {}
            Some(&b) => return Err(FrameDecodeError::NoStartMarker(b)),
            None => {
                return Err(FrameDecodeError::Truncated {
                    needed: HEADER_LEN_V1,
                    available: 0,
                });
            }
        }
        let (len, check) = match examine(bytes) {
            Candidate::NeedMore { needed } => {
                return Err(FrameDecodeError::Truncated {
                    needed,
                    available: bytes.len(),
                });
            }
            Candidate::BadIncompat { flags } => {
                return Err(FrameDecodeError::BadIncompatFlags(flags));
            }
            Candidate::Crc {
                hdr, got, expected, ..
            } => {
                return Err(FrameDecodeError::Crc {
                    msgid: hdr.msgid,
                    got,
                    expected,
                });
            }
            Candidate::BadLength { hdr, min, max, .. } => {
                return Err(FrameDecodeError::BadLength {
                    msgid: hdr.msgid,
                    len: hdr.payload_len as usize,
                    min,
                    max,
                });
            }
            Candidate::Valid { len } => (len, FrameCheck::Verified),
            Candidate::Unknown { len } => (len, FrameCheck::UnknownMsgId),
        };
        if len != bytes.len() {
            return Err(FrameDecodeError::TrailingBytes {
                frame_len: len,
                available: bytes.len(),
            });
        }
        Ok(RawFrame::from_checked(bytes, check))
    }

    /// The whole frame, start marker to checksum (and signature), unchanged.
    #[inline]
    pub fn bytes(&self) -> &[u8] {
        &self.buf[..self.len as usize]
    }

    /// Frame length [bytes].
    #[inline]
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// Always false: a frame has at least a header.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// How far the frame was verified.
    #[inline]
    pub fn check(&self) -> FrameCheck {
        self.check
    }

    /// Protocol version.
    #[inline]
    pub fn version(&self) -> Version {
        if self.buf[0] == STX_V1 {
            Version::V1
        } else {
            Version::V2
        }
    }

    fn header_len(&self) -> usize {
        match self.version() {
            Version::V1 => HEADER_LEN_V1,
            Version::V2 => HEADER_LEN_V2,
        }
    }

    /// All header fields.
    #[inline]
    pub fn header(&self) -> Header {
        header_of(self.bytes(), self.version())
    }

    /// Sender system id.
    #[inline]
    pub fn sysid(&self) -> u8 {
        match self.version() {
            Version::V1 => self.buf[3],
            Version::V2 => self.buf[5],
        }
    }

    /// Sender component id.
    #[inline]
    pub fn compid(&self) -> u8 {
        match self.version() {
            Version::V1 => self.buf[4],
            Version::V2 => self.buf[6],
        }
    }

    /// Packet sequence number.
    #[inline]
    pub fn seq(&self) -> u8 {
        match self.version() {
            Version::V1 => self.buf[2],
            Version::V2 => self.buf[4],
        }
    }

    /// Message id (24 bits in MAVLink 2).
    #[inline]
    pub fn msgid(&self) -> u32 {
        match self.version() {
            Version::V1 => self.buf[5] as u32,
            Version::V2 => u32::from_le_bytes([self.buf[7], self.buf[8], self.buf[9], 0]),
        }
    }

    /// MAVLink 2 incompatibility flags (0 for MAVLink 1).
    #[inline]
    pub fn incompat_flags(&self) -> u8 {
        match self.version() {
            Version::V1 => 0,
            Version::V2 => self.buf[2],
        }
    }

    /// MAVLink 2 compatibility flags (0 for MAVLink 1).
    #[inline]
    pub fn compat_flags(&self) -> u8 {
        match self.version() {
            Version::V1 => 0,
            Version::V2 => self.buf[3],
        }
    }

    /// The payload as sent (MAVLink 2: trailing zeros possibly trimmed).
    #[inline]
    pub fn payload(&self) -> &[u8] {
        let h = self.header_len();
        &self.buf[h..h + self.buf[1] as usize]
    }

    /// The checksum field.
    pub fn checksum(&self) -> u16 {
        let e = self.header_len() + self.buf[1] as usize;
        u16::from_le_bytes([self.buf[e], self.buf[e + 1]])
    }

    /// True when the frame carries a MAVLink 2 signature.
    #[inline]
    pub fn is_signed(&self) -> bool {
        self.version() == Version::V2 && self.buf[2] & IFLAG_SIGNED != 0
    }

    /// The 13-byte signature block (link id, timestamp, signature) of a signed frame.
    pub fn signature(&self) -> Option<&[u8]> {
        self.is_signed()
            .then(|| &self.bytes()[self.len() - SIGNATURE_LEN..])
    }

    /// Link id of a signed frame.
    pub fn signature_link_id(&self) -> Option<u8> {
        self.signature().map(|s| s[0])
    }

    /// Signature timestamp of a signed frame [10 us since 2015-01-01 00:00:00 UTC].
    pub fn signature_timestamp(&self) -> Option<u64> {
        self.signature().map(|s| {
            let mut t = [0u8; 8];
            t[..6].copy_from_slice(&s[1..7]);
            u64::from_le_bytes(t)
        })
    }

    /// Decodes the payload into a typed message of the ardupilotmega dialect.
    pub fn decode(&self) -> Result<MavMessage, DecodeError> {
        if self.check != FrameCheck::Verified {
            return Err(DecodeError::UnknownMsgId(self.msgid()));
        }
        MavMessage::parse(self.version().to_mavlink(), self.msgid(), self.payload()).map_err(|e| {
            DecodeError::Payload {
                msgid: self.msgid(),
                name: dialect::msg_name(self.msgid()).unwrap_or("?"),
                reason: e.to_string(),
            }
        })
    }
}

/// A frame whose payload could not be decoded into a typed message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// The dialect does not know the message id.
    #[error("message id {0} is not in the ardupilotmega dialect")]
    UnknownMsgId(u32),
    /// rust-mavlink rejected the payload (e.g. an enum value it does not know).
    #[error("payload of {name} (msgid {msgid}) not decodable: {reason}")]
    Payload {
        /// Message id.
        msgid: u32,
        /// Message name.
        name: &'static str,
        /// What was wrong.
        reason: String,
    },
}

/// Identity of the sender of outgoing frames, and its sequence counter.
#[derive(Debug, Clone)]
pub struct FrameEncoder {
    /// Our system id.
    pub sysid: u8,
    /// Our component id.
    pub compid: u8,
    /// Protocol version of outgoing frames.
    pub version: Version,
    seq: u8,
}

impl FrameEncoder {
    /// An encoder sending as (`sysid`, `compid`) in MAVLink 2.
    pub fn new(sysid: u8, compid: u8) -> FrameEncoder {
        FrameEncoder {
            sysid,
            compid,
            version: Version::V2,
            seq: 0,
        }
    }

    /// Sequence number the next frame will carry.
    pub fn next_seq(&self) -> u8 {
        self.seq
    }

    /// Encodes `msg` into a frame (unsigned), advancing the sequence number. MAVLink 2 payloads
    /// are trimmed of trailing zeros as the specification says.
    pub fn encode(&mut self, msg: &MavMessage) -> RawFrame {
        let seq = self.seq;
        self.seq = self.seq.wrapping_add(1);
        encode_frame(self.version, seq, self.sysid, self.compid, msg)
    }

    /// Encodes and signs `msg` (MAVLink 2 only; a MAVLink 1 encoder sends it unsigned).
    pub fn encode_signed(
        &mut self,
        msg: &MavMessage,
        signer: &mut crate::signing::Signer,
    ) -> RawFrame {
        if self.version == Version::V1 {
            return self.encode(msg);
        }
        let seq = self.seq;
        self.seq = self.seq.wrapping_add(1);
        let unsigned = encode_frame_flags(Version::V2, seq, self.sysid, self.compid, msg, true);
        signer.sign(&unsigned)
    }
}

/// Encodes one frame of `msg` with the given header fields (unsigned).
pub fn encode_frame(
    version: Version,
    seq: u8,
    sysid: u8,
    compid: u8,
    msg: &MavMessage,
) -> RawFrame {
    encode_frame_flags(version, seq, sysid, compid, msg, false)
}

/// Encodes a frame; with `signed_flag` the incompat flag is set and the signature block is left
/// for [`crate::signing::Signer::sign`] to append.
pub(crate) fn encode_frame_flags(
    version: Version,
    seq: u8,
    sysid: u8,
    compid: u8,
    msg: &MavMessage,
    signed_flag: bool,
) -> RawFrame {
    let msgid = msg.message_id();
    let crc_extra = MavMessage::extra_crc(msgid);
    let mut payload = [0u8; 255];
    let plen = msg.ser(version.to_mavlink(), &mut payload);
    let mut buf = [0u8; MAX_FRAME_LEN];
    let hlen = match version {
        Version::V1 => {
            buf[..HEADER_LEN_V1].copy_from_slice(&[
                STX_V1,
                plen as u8,
                seq,
                sysid,
                compid,
                msgid as u8,
            ]);
            HEADER_LEN_V1
        }
        Version::V2 => {
            let id = msgid.to_le_bytes();
            buf[..HEADER_LEN_V2].copy_from_slice(&[
                STX_V2,
                plen as u8,
                if signed_flag { IFLAG_SIGNED } else { 0 },
                0,
                seq,
                sysid,
                compid,
                id[0],
                id[1],
                id[2],
            ]);
            HEADER_LEN_V2
        }
    };
    buf[hlen..hlen + plen].copy_from_slice(&payload[..plen]);
    let c = crc::frame_crc(&buf[1..hlen + plen], crc_extra);
    buf[hlen + plen..hlen + plen + 2].copy_from_slice(&c.to_le_bytes());
    RawFrame {
        buf,
        len: (hlen + plen + 2) as u16,
        check: FrameCheck::Verified,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::{ATTITUDE_DATA, HEARTBEAT_DATA};

    #[test]
    fn encode_then_parse_both_versions() {
        let msg = MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: 1234,
            roll: 0.5,
            pitch: -0.25,
            yaw: 3.0,
            rollspeed: 0.01,
            pitchspeed: 0.02,
            yawspeed: 0.03,
        });
        for v in [Version::V1, Version::V2] {
            let f = encode_frame(v, 7, 1, 1, &msg);
            let g = RawFrame::from_bytes(f.bytes()).unwrap();
            assert_eq!(g.version(), v);
            assert_eq!((g.seq(), g.sysid(), g.compid(), g.msgid()), (7, 1, 1, 30));
            assert_eq!(g.check(), FrameCheck::Verified);
            assert_eq!(g.decode().unwrap(), msg);
        }
        let mut bad = encode_frame(Version::V2, 0, 1, 1, &msg).bytes().to_vec();
        let n = bad.len();
        bad[n - 1] ^= 0xFF;
        assert!(matches!(
            RawFrame::from_bytes(&bad),
            Err(FrameDecodeError::Crc { msgid: 30, .. })
        ));
        // A zero-payload heartbeat in MAVLink 2 keeps one byte.
        let hb = encode_frame(
            Version::V2,
            0,
            1,
            1,
            &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()),
        );
        assert!(!hb.payload().is_empty());
    }
}
