//! MAVLink 2 message signing (<https://mavlink.io/en/guide/message_signing.html>).
//!
//! Signature block appended to a frame whose incompat flag 0x01 is set: link id (1 byte),
//! timestamp (6 bytes little endian, units of 10 us since 2015-01-01 00:00:00 UTC) and the first
//! 6 bytes of SHA-256(secret key (32) + header (10) + payload + checksum (2) + link id +
//! timestamp).
//!
//! Key files ([`SigningKey::from_file`]) may hold, in this order of precedence:
//! 1. 64 hexadecimal digits (surrounding whitespace ignored): the 32-byte key;
//! 2. exactly 32 bytes, not all printable ASCII: the raw key;
//! 3. otherwise a passphrase (one line of ASCII, trailing newline ignored), turned into the key
//!    with SHA-256 exactly as MAVProxy's `signing setup PASSPHRASE` does
//!    (`hashlib.sha256(passphrase.encode('ascii')).digest()`), so a MAVProxy user reuses theirs.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use crate::frame::{RawFrame, SIGNATURE_LEN, Version};

/// Unix time of the signing epoch, 2015-01-01 00:00:00 UTC [s].
pub const SIGNING_EPOCH_UNIX_S: i64 = 1_420_070_400;

/// How far behind our own timestamp the first frame of a new (sysid, compid, link id) stream may
/// be: one minute, as the MAVLink signing specification says [10 us units].
pub const NEW_STREAM_MAX_AGE: u64 = 60 * 100_000;

/// Signing timestamp for a Unix time [ns] -> [10 us since 2015-01-01].
pub fn signing_timestamp(unix_ns: i64) -> u64 {
    let since = unix_ns - SIGNING_EPOCH_UNIX_S * 1_000_000_000;
    if since <= 0 {
        0
    } else {
        (since / 10_000) as u64
    }
}

/// A 32-byte MAVLink 2 secret key.
#[derive(Clone, PartialEq, Eq)]
pub struct SigningKey([u8; 32]);

impl std::fmt::Debug for SigningKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SigningKey(<secret>)")
    }
}

/// A key file that could not be used.
#[derive(Debug, thiserror::Error)]
pub enum KeyError {
    /// The file could not be read.
    #[error("signing key file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file is neither a hex key, a raw key nor a usable passphrase.
    #[error("signing key file {path}: {reason}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What was wrong.
        reason: String,
    },
}

impl SigningKey {
    /// The key itself.
    pub fn from_bytes(key: [u8; 32]) -> SigningKey {
        SigningKey(key)
    }

    /// The key of a passphrase as MAVProxy derives it: SHA-256 of the ASCII text.
    pub fn from_passphrase(passphrase: &str) -> SigningKey {
        SigningKey(Sha256::digest(passphrase.as_bytes()).into())
    }

    /// Parses 64 hexadecimal digits.
    pub fn from_hex(hex: &str) -> Option<SigningKey> {
        let hex = hex.trim();
        if hex.len() != 64 || !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
            return None;
        }
        let mut key = [0u8; 32];
        for (i, k) in key.iter_mut().enumerate() {
            *k = u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).ok()?;
        }
        Some(SigningKey(key))
    }

    /// Reads a key file (format in the module documentation).
    pub fn from_file(path: &Path) -> Result<SigningKey, KeyError> {
        let data = std::fs::read(path).map_err(|source| KeyError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_file_contents(&data).map_err(|reason| KeyError::Format {
            path: path.to_path_buf(),
            reason,
        })
    }

    /// Interprets the contents of a key file.
    pub fn from_file_contents(data: &[u8]) -> Result<SigningKey, String> {
        if let Ok(text) = std::str::from_utf8(data)
            && let Some(k) = SigningKey::from_hex(text)
        {
            return Ok(k);
        }
        let printable = |b: &u8| (0x20..0x7F).contains(b) || b"\r\n\t".contains(b);
        if data.len() == 32 && !data.iter().all(printable) {
            let mut key = [0u8; 32];
            key.copy_from_slice(data);
            return Ok(SigningKey(key));
        }
        let text = std::str::from_utf8(data)
            .map_err(|e| format!("not 64 hex digits, not 32 raw bytes, and not text: {e}"))?;
        let line = text.strip_suffix('\n').unwrap_or(text);
        let line = line.strip_suffix('\r').unwrap_or(line);
        if line.is_empty() {
            return Err("empty: expected 64 hex digits, 32 raw bytes or a passphrase".into());
        }
        if let Some(pos) = line.find(['\n', '\r']) {
            return Err(format!(
                "passphrase must be one line, but byte {pos} starts a second line"
            ));
        }
        if let Some(pos) = line.bytes().position(|b| !b.is_ascii()) {
            return Err(format!(
                "passphrase must be ASCII (as MAVProxy requires), byte {pos} is not"
            ));
        }
        Ok(SigningKey::from_passphrase(line))
    }

    /// The key bytes.
    pub fn as_bytes(&self) -> &[u8; 32] {
        &self.0
    }

    fn signature(&self, signed_part: &[u8]) -> [u8; 6] {
        let mut h = Sha256::new();
        h.update(self.0);
        h.update(signed_part);
        let d = h.finalize();
        let mut s = [0u8; 6];
        s.copy_from_slice(&d[..6]);
        s
    }
}

/// Signs outgoing frames with one key and link id.
#[derive(Debug, Clone)]
pub struct Signer {
    key: SigningKey,
    /// Link id written into every signature.
    pub link_id: u8,
    timestamp: u64,
}

impl Signer {
    /// A signer whose first timestamp is `unix_ns` (current time) in signing units.
    pub fn new(key: SigningKey, link_id: u8, unix_ns: i64) -> Signer {
        Signer {
            key,
            link_id,
            timestamp: signing_timestamp(unix_ns),
        }
    }

    /// Advances the timestamp to the clock (it never goes back; frames signed within one 10 us
    /// tick get consecutive timestamps, as the specification requires).
    pub fn update_clock(&mut self, unix_ns: i64) {
        self.timestamp = self.timestamp.max(signing_timestamp(unix_ns));
    }

    /// Timestamp the next signature will carry [10 us since 2015].
    pub fn timestamp(&self) -> u64 {
        self.timestamp
    }

    /// Returns `frame` signed: the incompat flag set and the signature block appended (an
    /// existing signature is replaced). MAVLink 1 frames cannot be signed and are returned
    /// unchanged.
    pub fn sign(&mut self, frame: &RawFrame) -> RawFrame {
        if frame.version() == Version::V1 {
            return frame.clone();
        }
        let mut bytes = [0u8; crate::frame::MAX_FRAME_LEN];
        let unsigned_len = crate::frame::HEADER_LEN_V2 + frame.payload().len() + 2;
        bytes[..unsigned_len].copy_from_slice(&frame.bytes()[..unsigned_len]);
        if bytes[2] & crate::frame::IFLAG_SIGNED == 0 {
            // Setting the flag changes the checksummed header: recompute the checksum.
            bytes[2] |= crate::frame::IFLAG_SIGNED;
            let body_end = unsigned_len - 2;
            let extra = crate::dialect::msg_info(frame.msgid())
                .map(|i| i.crc_extra)
                .unwrap_or(0);
            let c = crate::crc::frame_crc(&bytes[1..body_end], extra);
            bytes[body_end..unsigned_len].copy_from_slice(&c.to_le_bytes());
        }
        let ts = self.timestamp;
        self.timestamp += 1;
        bytes[unsigned_len] = self.link_id;
        bytes[unsigned_len + 1..unsigned_len + 7].copy_from_slice(&ts.to_le_bytes()[..6]);
        let sig = self.key.signature(&bytes[..unsigned_len + 7]);
        bytes[unsigned_len + 7..unsigned_len + 13].copy_from_slice(&sig);
        RawFrame::from_checked(&bytes[..unsigned_len + SIGNATURE_LEN], frame.check())
    }
}

/// Why an incoming frame was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SignatureError {
    /// Signing is required but the frame is unsigned (or MAVLink 1).
    #[error("unsigned frame (msgid {msgid}) from {sysid}/{compid} while signing is required")]
    Unsigned {
        /// Sender system id.
        sysid: u8,
        /// Sender component id.
        compid: u8,
        /// Message id.
        msgid: u32,
    },
    /// The signature does not match the key.
    #[error("bad signature on msgid {msgid} from {sysid}/{compid}, link {link_id}")]
    BadSignature {
        /// Sender system id.
        sysid: u8,
        /// Sender component id.
        compid: u8,
        /// Message id.
        msgid: u32,
        /// Signature link id.
        link_id: u8,
    },
    /// The timestamp is not newer than the last accepted one of the same stream.
    #[error(
        "replayed or reordered frame from {sysid}/{compid} link {link_id}: timestamp {timestamp} <= last {last}"
    )]
    Replayed {
        /// Sender system id.
        sysid: u8,
        /// Sender component id.
        compid: u8,
        /// Signature link id.
        link_id: u8,
        /// Signature timestamp [10 us since 2015-01-01].
        timestamp: u64,
        /// Last accepted timestamp of the stream [10 us].
        last: u64,
    },
    /// First frame of a new stream, more than a minute older than our timestamp.
    #[error(
        "new stream {sysid}/{compid} link {link_id} starts with timestamp {timestamp}, more than 1 min before {local}"
    )]
    TooOld {
        /// Sender system id.
        sysid: u8,
        /// Sender component id.
        compid: u8,
        /// Signature link id.
        link_id: u8,
        /// Signature timestamp [10 us since 2015-01-01].
        timestamp: u64,
        /// Our timestamp [10 us].
        local: u64,
    },
}

/// Verifies incoming frames: signature, then the timestamp per (sysid, compid, link id) stream
/// (strictly increasing; a new stream at most one minute behind our timestamp).
///
/// Unlike pymavlink, a stream's timestamp is only advanced by a frame whose signature verified,
/// so a forged frame cannot block the real stream.
#[derive(Debug, Clone)]
pub struct Verifier {
    key: SigningKey,
    streams: HashMap<(u8, u8, u8), u64>,
    local_timestamp: u64,
    /// Message ids accepted without a signature (e.g. RADIO_STATUS 109 injected by a SiK radio,
    /// which cannot sign). Empty by default: everything must be signed.
    pub allow_unsigned: Vec<u32>,
}

impl Verifier {
    /// A verifier for `key`.
    pub fn new(key: SigningKey) -> Verifier {
        Verifier {
            key,
            streams: HashMap::new(),
            local_timestamp: 0,
            allow_unsigned: Vec::new(),
        }
    }

    /// Checks `frame` received at `unix_ns`. `Ok(true)`: signed and verified; `Ok(false)`:
    /// unsigned but its message id is in `allow_unsigned`.
    pub fn verify(&mut self, frame: &RawFrame, unix_ns: i64) -> Result<bool, SignatureError> {
        self.local_timestamp = self.local_timestamp.max(signing_timestamp(unix_ns));
        let (sysid, compid, msgid) = (frame.sysid(), frame.compid(), frame.msgid());
        let Some(sig) = frame.signature() else {
            if self.allow_unsigned.contains(&msgid) {
                return Ok(false);
            }
            return Err(SignatureError::Unsigned {
                sysid,
                compid,
                msgid,
            });
        };
        let link_id = sig[0];
        let signed_part = &frame.bytes()[..frame.len() - 6];
        if self.key.signature(signed_part) != sig[7..13] {
            return Err(SignatureError::BadSignature {
                sysid,
                compid,
                msgid,
                link_id,
            });
        }
        let timestamp = frame.signature_timestamp().unwrap_or(0);
        let stream = (sysid, compid, link_id);
        match self.streams.get(&stream) {
            Some(&last) if timestamp <= last => {
                return Err(SignatureError::Replayed {
                    sysid,
                    compid,
                    link_id,
                    timestamp,
                    last,
                });
            }
            Some(_) => {}
            None => {
                if timestamp + NEW_STREAM_MAX_AGE < self.local_timestamp {
                    return Err(SignatureError::TooOld {
                        sysid,
                        compid,
                        link_id,
                        timestamp,
                        local: self.local_timestamp,
                    });
                }
            }
        }
        self.streams.insert(stream, timestamp);
        self.local_timestamp = self.local_timestamp.max(timestamp);
        Ok(true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dialect::MavMessage;
    use crate::frame::{FrameEncoder, RawFrame};
    use mavlink::dialects::ardupilotmega::HEARTBEAT_DATA;

    const NOW: i64 = 1_700_000_000_000_000_000;

    #[test]
    fn sign_verify_reject_replay() {
        let key = SigningKey::from_passphrase("morphwing");
        let mut signer = Signer::new(key.clone(), 3, NOW);
        let mut enc = FrameEncoder::new(1, 1);
        let msg = MavMessage::HEARTBEAT(HEARTBEAT_DATA::default());
        let f1 = enc.encode_signed(&msg, &mut signer);
        let f2 = enc.encode_signed(&msg, &mut signer);
        assert!(f1.is_signed());
        assert_eq!(f1.signature_link_id(), Some(3));
        assert_eq!(
            f2.signature_timestamp(),
            Some(f1.signature_timestamp().unwrap() + 1)
        );
        // The signed frame is still a valid frame (checksum covers the flag).
        assert_eq!(RawFrame::from_bytes(f1.bytes()).unwrap(), f1);

        let mut v = Verifier::new(key);
        assert_eq!(v.verify(&f1, NOW), Ok(true));
        assert_eq!(v.verify(&f2, NOW), Ok(true));
        assert!(matches!(
            v.verify(&f1, NOW),
            Err(SignatureError::Replayed { .. })
        ));

        let mut other = Verifier::new(SigningKey::from_passphrase("wrong"));
        assert!(matches!(
            other.verify(&f1, NOW),
            Err(SignatureError::BadSignature { .. })
        ));

        let unsigned = enc.encode(&msg);
        assert!(matches!(
            v.verify(&unsigned, NOW),
            Err(SignatureError::Unsigned { .. })
        ));
        v.allow_unsigned.push(0);
        assert_eq!(v.verify(&unsigned, NOW), Ok(false));

        // A new stream more than a minute old is refused.
        let mut old_signer = Signer::new(
            SigningKey::from_passphrase("morphwing"),
            4,
            NOW - 120_000_000_000,
        );
        let old = enc.encode_signed(&msg, &mut old_signer);
        assert!(matches!(
            v.verify(&old, NOW),
            Err(SignatureError::TooOld { .. })
        ));
        // Tampering with one payload byte breaks the signature (checksum fixed up).
        let mut b = f2.bytes().to_vec();
        b[10] ^= 1;
        let forged = RawFrame::from_checked(&b, f2.check());
        let mut v2 = Verifier::new(SigningKey::from_passphrase("morphwing"));
        assert!(matches!(
            v2.verify(&forged, NOW),
            Err(SignatureError::BadSignature { .. })
        ));
    }

    #[test]
    fn key_file_formats() {
        let hex = "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff";
        let k = SigningKey::from_file_contents(format!("{hex}\n").as_bytes()).unwrap();
        assert_eq!(k.as_bytes()[1], 0x11);
        let raw: Vec<u8> = (0..32u8).collect();
        assert_eq!(
            SigningKey::from_file_contents(&raw).unwrap().as_bytes()[..],
            raw[..]
        );
        // MAVProxy: sha256("secret") =
        // 2bb80d537b1da3e38bd30361aa855686bde0eacd7162fef6a25fe97bf527a25b
        let p = SigningKey::from_file_contents(b"secret\n").unwrap();
        assert_eq!(
            p,
            SigningKey::from_hex(
                "2bb80d537b1da3e38bd30361aa855686bde0eacd7162fef6a25fe97bf527a25b"
            )
            .unwrap()
        );
        assert!(SigningKey::from_file_contents(b"").is_err());
        assert!(SigningKey::from_file_contents(b"two\nlines").is_err());
        assert!(SigningKey::from_file_contents("ünïcode".as_bytes()).is_err());
    }
}
