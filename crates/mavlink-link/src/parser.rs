//! Streaming MAVLink framing with error accounting.
//!
//! [`FrameParser`] is fed byte chunks of any size (UDP datagrams, TCP or serial reads, tlog
//! payloads) and yields [`ParseEvent`]s in stream order: every verified frame, every frame of an
//! unknown message id (kept, unverified), and every stretch of bytes that is not a frame, each
//! with its byte offset in the stream. Every input byte ends up in exactly one event, so the
//! counters in [`ParserStats`] always add up to the bytes fed.
//!
//! Resynchronisation: after a checksum failure the parser does not skip the failed frame's
//! length; it searches for the next start marker from the byte after the failed one, so that a
//! valid frame hidden behind a false start marker (or right after a truncated frame) is found.
//! A failed candidate inside which a valid frame starts is reported as [`FrameErrorKind::Truncated`]
//! (its bytes up to that frame); one with no valid frame inside as
//! [`FrameErrorKind::CrcMismatch`] (its announced length). A candidate of an unknown message id
//! is accepted (unverified) only when no verified frame starts inside it and a start marker (or
//! the end of the data) follows it.

use std::collections::VecDeque;

use crate::frame::{self, Candidate, FrameCheck, Header, RawFrame, STX_V1, STX_V2};

/// What a run of rejected bytes was.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum FrameErrorKind {
    /// Bytes that are not part of any frame (noise, partial frames with no readable header, false
    /// start markers).
    Junk,
    /// A complete frame of a known message id whose checksum did not match.
    CrcMismatch {
        /// Checksum in the frame.
        got: u16,
        /// Checksum computed with the message's CRC_EXTRA.
        expected: u16,
    },
    /// A frame cut short: a valid frame started inside it, or the stream ended inside it.
    Truncated {
        /// Frame length its header announced [bytes], when the header was complete.
        announced: Option<usize>,
    },
    /// A frame with a correct checksum whose payload length is impossible for its message id
    /// (the whole frame is skipped).
    BadLength {
        /// Shortest allowed payload [bytes].
        min: usize,
        /// Longest allowed payload [bytes].
        max: usize,
    },
}

/// A stretch of the stream that is not a valid frame.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct FrameError {
    /// What it was.
    pub kind: FrameErrorKind,
    /// Offset of its first byte in the stream (bytes fed since the parser was made).
    pub offset: u64,
    /// Its length [bytes].
    pub len: usize,
    /// The frame header, for failed frames whose header was complete.
    pub header: Option<Header>,
}

impl std::fmt::Display for FrameError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.kind {
            FrameErrorKind::Junk => write!(f, "{} junk bytes", self.len)?,
            FrameErrorKind::CrcMismatch { got, expected } => write!(
                f,
                "checksum mismatch (0x{got:04X}, expected 0x{expected:04X}) in a {}-byte frame",
                self.len
            )?,
            FrameErrorKind::Truncated { announced } => match announced {
                Some(a) => write!(f, "truncated frame: {} of {a} bytes", self.len)?,
                None => write!(f, "truncated frame: {} bytes, header incomplete", self.len)?,
            },
            FrameErrorKind::BadLength { min, max } => {
                write!(f, "bad payload length (allowed {min}..={max})")?
            }
        }
        write!(f, " at byte offset {}", self.offset)?;
        if let Some(h) = &self.header {
            write!(
                f,
                " (MAVLink {} msgid {} from {}/{}, payload length {})",
                h.version.number(),
                h.msgid,
                h.sysid,
                h.compid,
                h.payload_len
            )?;
        }
        Ok(())
    }
}

/// One result of parsing.
#[derive(Debug, Clone, PartialEq)]
// The frame is stored inline on purpose: no allocation per frame.
#[allow(clippy::large_enum_variant)]
pub enum ParseEvent {
    /// A frame (check [`RawFrame::check`] for whether it was verified) and its stream offset.
    Frame {
        /// The frame.
        frame: RawFrame,
        /// Offset of its start marker in the stream.
        offset: u64,
    },
    /// Bytes that are not a valid frame.
    Error(FrameError),
}

/// Counters of a parser; they add up: `bytes_fed = frame_bytes + unknown_bytes + junk_bytes +
/// crc_error_bytes + truncated_bytes + bad_length_bytes + buffered`.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct ParserStats {
    /// Bytes given to [`FrameParser::push`].
    pub bytes_fed: u64,
    /// Verified frames.
    pub frames: u64,
    /// Bytes of verified frames.
    pub frame_bytes: u64,
    /// Frames of unknown message ids (kept unverified).
    pub unknown_msgid: u64,
    /// Bytes of those frames.
    pub unknown_bytes: u64,
    /// Runs of junk bytes.
    pub junk_runs: u64,
    /// Junk bytes.
    pub junk_bytes: u64,
    /// Frames with a checksum mismatch.
    pub crc_errors: u64,
    /// Bytes of those frames.
    pub crc_error_bytes: u64,
    /// Truncated frames.
    pub truncated: u64,
    /// Bytes of truncated frames.
    pub truncated_bytes: u64,
    /// Frames with an impossible payload length.
    pub bad_length: u64,
    /// Bytes of those frames.
    pub bad_length_bytes: u64,
    /// MAVLink 2 start markers followed by unsupported incompat flags (treated as junk; their
    /// bytes are in `junk_bytes`).
    pub bad_incompat_flags: u64,
    /// MAVLink 1 frames among the accepted ones.
    pub v1_frames: u64,
    /// MAVLink 2 frames among the accepted ones.
    pub v2_frames: u64,
}

impl ParserStats {
    /// Errors that are not checksum errors: junk runs, truncated frames, bad lengths.
    pub fn parse_errors(&self) -> u64 {
        self.junk_runs + self.truncated + self.bad_length
    }
}

#[derive(Debug, Clone)]
struct Pending {
    start: u64,
    end: u64,
    hdr: Option<Header>,
    kind: PendingKind,
}

#[derive(Debug, Clone, Copy)]
enum PendingKind {
    Crc {
        got: u16,
        expected: u16,
    },
    /// The frame was cut: the stream ended inside it, or the next frame starts before its
    /// header was complete. It announced this length.
    Cut {
        announced: usize,
    },
}

/// The streaming frame parser. Memory: one buffer of at most the unconsumed input plus one
/// frame; no allocation per frame.
#[derive(Debug)]
pub struct FrameParser {
    buf: Vec<u8>,
    /// Stream offset of `buf[0]`.
    base: u64,
    /// Scan position in `buf`.
    pos: usize,
    final_: bool,
    pending: Option<Pending>,
    junk: Option<(u64, usize)>,
    queue: VecDeque<ParseEvent>,
    stats: ParserStats,
}

impl Default for FrameParser {
    fn default() -> Self {
        Self::new()
    }
}

enum Step {
    Continue,
    NeedMore,
}

impl FrameParser {
    /// A parser at stream offset 0.
    pub fn new() -> FrameParser {
        FrameParser {
            buf: Vec::with_capacity(4096),
            base: 0,
            pos: 0,
            final_: false,
            pending: None,
            junk: None,
            queue: VecDeque::new(),
            stats: ParserStats::default(),
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> &ParserStats {
        &self.stats
    }

    /// Bytes held back because they may be the start of a frame not complete yet.
    pub fn buffered(&self) -> usize {
        self.buf.len() - self.pos
    }

    /// Stream offset of the next byte to be fed.
    pub fn offset(&self) -> u64 {
        self.base + self.buf.len() as u64
    }

    /// Appends bytes to the stream. Ends the effect of a previous [`FrameParser::finish`].
    pub fn push(&mut self, data: &[u8]) {
        self.final_ = false;
        if self.pos > 0 && self.pos == self.buf.len() {
            self.base += self.pos as u64;
            self.buf.clear();
            self.pos = 0;
        }
        self.buf.extend_from_slice(data);
        self.stats.bytes_fed += data.len() as u64;
    }

    /// Declares the end of the stream (or of a datagram): what is buffered is decided now, an
    /// incomplete frame becomes [`FrameErrorKind::Truncated`]. Drain with
    /// [`FrameParser::next_event`] afterwards.
    pub fn finish(&mut self) {
        self.final_ = true;
    }

    /// Feeds `data` and collects every event it completes.
    pub fn feed(&mut self, data: &[u8], out: &mut Vec<ParseEvent>) {
        self.push(data);
        while let Some(e) = self.next_event() {
            out.push(e);
        }
    }

    /// The next event, or `None` when more input is needed (or, after `finish`, when everything
    /// was reported).
    pub fn next_event(&mut self) -> Option<ParseEvent> {
        loop {
            if let Some(e) = self.queue.pop_front() {
                return Some(e);
            }
            match self.step() {
                Step::Continue => {}
                Step::NeedMore => {
                    if let Some(e) = self.queue.pop_front() {
                        return Some(e);
                    }
                    self.compact();
                    return None;
                }
            }
        }
    }

    fn compact(&mut self) {
        if self.pos > 0 && (self.pos >= 4096 || self.pos * 2 >= self.buf.len()) {
            self.buf.drain(..self.pos);
            self.base += self.pos as u64;
            self.pos = 0;
        }
    }

    #[inline]
    fn abs(&self, i: usize) -> u64 {
        self.base + i as u64
    }

    fn close_junk(&mut self) {
        if let Some((offset, len)) = self.junk.take() {
            self.stats.junk_runs += 1;
            self.queue.push_back(ParseEvent::Error(FrameError {
                kind: FrameErrorKind::Junk,
                offset,
                len,
                header: None,
            }));
        }
    }

    /// Reports the pending failed frame as a checksum mismatch.
    fn finalize_pending(&mut self) {
        if let Some(p) = self.pending.take() {
            let len = (p.end - p.start) as usize;
            let kind = match p.kind {
                PendingKind::Crc { got, expected } => {
                    self.stats.crc_errors += 1;
                    self.stats.crc_error_bytes += len as u64;
                    FrameErrorKind::CrcMismatch { got, expected }
                }
                PendingKind::Cut { announced } => {
                    self.stats.truncated += 1;
                    self.stats.truncated_bytes += len as u64;
                    FrameErrorKind::Truncated {
                        announced: Some(announced),
                    }
                }
            };
            self.queue.push_back(ParseEvent::Error(FrameError {
                kind,
                offset: p.start,
                len,
                header: p.hdr,
            }));
        }
    }

    /// A frame (or a bad-length frame) starts at `at`: the pending failure was truncated there.
    fn resolve_pending_truncated(&mut self, at: u64) {
        if let Some(p) = self.pending.take() {
            let len = (at - p.start) as usize;
            self.stats.truncated += 1;
            self.stats.truncated_bytes += len as u64;
            self.queue.push_back(ParseEvent::Error(FrameError {
                kind: FrameErrorKind::Truncated {
                    announced: Some(match p.kind {
                        PendingKind::Crc { .. } => (p.end - p.start) as usize,
                        PendingKind::Cut { announced } => announced,
                    }),
                },
                offset: p.start,
                len,
                header: p.hdr,
            }));
        }
    }

    /// Attributes `n` bytes at `pos` to the pending failure or to a junk run, and advances.
    fn absorb(&mut self, mut n: usize) {
        while n > 0 {
            let here = self.abs(self.pos);
            if let Some(p) = &self.pending {
                if here < p.end {
                    let k = n.min((p.end - here) as usize);
                    self.pos += k;
                    n -= k;
                    if self.abs(self.pos) >= p.end {
                        self.finalize_pending();
                    }
                    continue;
                }
                self.finalize_pending();
            }
            match &mut self.junk {
                Some((_, len)) => *len += n,
                None => self.junk = Some((here, n)),
            }
            self.stats.junk_bytes += n as u64;
            self.pos += n;
            n = 0;
        }
    }

    fn accept(&mut self, len: usize, check: FrameCheck) {
        let at = self.abs(self.pos);
        self.resolve_pending_truncated(at);
        self.close_junk();
        let frame = RawFrame::from_checked(&self.buf[self.pos..self.pos + len], check);
        match check {
            FrameCheck::Verified => {
                self.stats.frames += 1;
                self.stats.frame_bytes += len as u64;
            }
            FrameCheck::UnknownMsgId => {
                self.stats.unknown_msgid += 1;
                self.stats.unknown_bytes += len as u64;
            }
        }
        match frame.version() {
            frame::Version::V1 => self.stats.v1_frames += 1,
            frame::Version::V2 => self.stats.v2_frames += 1,
        }
        self.queue
            .push_back(ParseEvent::Frame { frame, offset: at });
        self.pos += len;
    }

    /// Whether a verified frame (or a checksum-correct frame of bad length) starts inside
    /// `buf[from..to]`. `None`: cannot tell yet (more input needed).
    fn verified_frame_inside(&self, from: usize, to: usize) -> Option<Option<usize>> {
        let mut i = from;
        while i < to {
            let Some(k) = find_start(&self.buf[i..to]) else {
                return Some(None);
            };
            i += k;
            match frame::examine(&self.buf[i..]) {
                Candidate::Valid { .. } | Candidate::BadLength { .. } => return Some(Some(i)),
                Candidate::NeedMore { .. } if !self.final_ => return None,
                _ => {}
            }
            i += 1;
        }
        Some(None)
    }

    fn step(&mut self) -> Step {
        if let Some(p) = &self.pending
            && self.abs(self.pos) >= p.end
        {
            self.finalize_pending();
            return Step::Continue;
        }
        if self.pos >= self.buf.len() {
            if self.final_ {
                self.finalize_pending();
                self.close_junk();
            }
            return Step::NeedMore;
        }
        let Some(k) = find_start(&self.buf[self.pos..]) else {
            let n = self.buf.len() - self.pos;
            self.absorb(n);
            return Step::Continue;
        };
        if k > 0 {
            self.absorb(k);
            return Step::Continue;
        }
        let in_pending = self.pending.is_some();
        match frame::examine(&self.buf[self.pos..]) {
            Candidate::NeedMore { needed } => {
                if !self.final_ {
                    return Step::NeedMore;
                }
                // End of stream inside a frame.
                let avail = self.buf.len() - self.pos;
                if in_pending {
                    self.absorb(1);
                } else if let Some(hdr) = frame::partial_header(&self.buf[self.pos..]) {
                    self.close_junk();
                    // Pending with its end at the end of the stream: a valid frame inside it
                    // resolves it as truncated, reaching the end as well.
                    self.pending = Some(Pending {
                        start: self.abs(self.pos),
                        end: self.abs(self.pos) + avail as u64,
                        hdr: Some(hdr),
                        kind: PendingKind::Cut { announced: needed },
                    });
                    self.absorb(1);
                } else {
                    self.absorb(1);
                }
                Step::Continue
            }
            Candidate::BadIncompat { .. } => {
                self.stats.bad_incompat_flags += 1;
                self.absorb(1);
                Step::Continue
            }
            Candidate::Crc {
                len,
                hdr,
                got,
                expected,
            } => {
                if !in_pending {
                    self.close_junk();
                    let start = self.abs(self.pos);
                    self.pending = Some(Pending {
                        start,
                        end: start + len as u64,
                        hdr: Some(hdr),
                        kind: PendingKind::Crc { got, expected },
                    });
                }
                self.absorb(1);
                Step::Continue
            }
            Candidate::BadLength { len, hdr, min, max } => {
                let at = self.abs(self.pos);
                self.resolve_pending_truncated(at);
                self.close_junk();
                self.stats.bad_length += 1;
                self.stats.bad_length_bytes += len as u64;
                self.queue.push_back(ParseEvent::Error(FrameError {
                    kind: FrameErrorKind::BadLength { min, max },
                    offset: at,
                    len,
                    header: Some(hdr),
                }));
                self.pos += len;
                Step::Continue
            }
            Candidate::Valid { len } => {
                self.accept(len, FrameCheck::Verified);
                Step::Continue
            }
            Candidate::Unknown { len } => {
                if in_pending {
                    self.absorb(1);
                    return Step::Continue;
                }
                match self.verified_frame_inside(self.pos + 1, self.pos + len) {
                    None => Step::NeedMore,
                    Some(Some(inner)) => {
                        // A verified frame starts inside. Before the candidate's header was
                        // complete: a frame cut short (its message id was read from the next
                        // frame's bytes). After: a false start marker.
                        let header_len = if self.buf[self.pos] == STX_V1 {
                            frame::HEADER_LEN_V1
                        } else {
                            frame::HEADER_LEN_V2
                        };
                        if inner - self.pos < header_len {
                            self.close_junk();
                            let start = self.abs(self.pos);
                            self.pending = Some(Pending {
                                start,
                                end: self.abs(inner),
                                hdr: None,
                                kind: PendingKind::Cut { announced: len },
                            });
                        }
                        self.absorb(1);
                        Step::Continue
                    }
                    Some(None) => {
                        // Junk easily looks like a frame of an unknown id; a real one is followed
                        // by the next frame's start marker or by the end of the data.
                        match self.buf.get(self.pos + len) {
                            Some(&STX_V1) | Some(&STX_V2) => {
                                self.accept(len, FrameCheck::UnknownMsgId)
                            }
                            None if self.final_ => self.accept(len, FrameCheck::UnknownMsgId),
                            None => return Step::NeedMore,
                            Some(_) => self.absorb(1),
                        }
                        Step::Continue
                    }
                }
            }
        }
    }
}

#[inline]
fn find_start(b: &[u8]) -> Option<usize> {
    b.iter().position(|&x| x == STX_V2 || x == STX_V1)
}
