//! `.tlog` telemetry logs (MAVProxy, mavlink-router, QGroundControl, Mission Planner).
//!
//! No file header. Each record: an 8-byte big-endian timestamp in microseconds since the Unix
//! epoch, then one raw MAVLink frame (signature included when signed). MAVProxy stores its link
//! number in the low 2 bits of the timestamp (3 = outgoing); [`TlogRecord::timestamp_us`] keeps
//! the value as written (so the file round-trips byte for byte) and
//! [`TlogRecord::mavproxy_link_bits`] gives those bits.
//!
//! [`TlogReader`] streams a file; bytes between records that are not a record (damage, junk,
//! a cut-off final record) are reported as a [`TlogError`] naming the file and byte offset, and
//! reading continues with the next valid record: nothing valid before or after is lost.

use std::fs::File;
use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use crate::frame::{self, Candidate, FrameCheck, RawFrame, STX_V1, STX_V2};

/// Length of the record timestamp [bytes].
pub const TIMESTAMP_LEN: usize = 8;
const LOOKAHEAD: usize = 2 * (TIMESTAMP_LEN + frame::MAX_FRAME_LEN);
const READ_CHUNK: usize = 1 << 16;

/// One record of a tlog.
#[derive(Debug, Clone, PartialEq)]
pub struct TlogRecord {
    /// Timestamp as stored: microseconds since the Unix epoch (MAVProxy: low 2 bits = link).
    pub timestamp_us: u64,
    /// The frame, byte-exact.
    pub frame: RawFrame,
    /// Byte offset of the record (its timestamp) in the file.
    pub offset: u64,
}

impl TlogRecord {
    /// Timestamp in nanoseconds since the Unix epoch (ROS time).
    pub fn unix_ns(&self) -> i64 {
        (self.timestamp_us as i64).saturating_mul(1000)
    }

    /// The low 2 bits of the timestamp, where MAVProxy writes its link number (3 = a frame it
    /// sent). Meaningless for other writers.
    pub fn mavproxy_link_bits(&self) -> u8 {
        (self.timestamp_us & 3) as u8
    }
}

/// What was wrong at a place in a tlog.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TlogErrorKind {
    /// Bytes that are not a record (junk or a damaged frame); reading resumed after them.
    NotARecord,
    /// The file ends inside a record.
    TruncatedRecord,
}

/// Damage in a tlog, or a read failure.
#[derive(Debug, thiserror::Error)]
pub enum TlogError {
    /// Bytes that are not records.
    #[error("{}: byte offset {offset}: {len} bytes are not a tlog record ({}); {}", path.display(), describe(*kind), resumed(*kind, offset + len))]
    Damaged {
        /// The file.
        path: PathBuf,
        /// Byte offset in the file.
        offset: u64,
        /// Length of the damaged stretch [bytes].
        len: u64,
        /// What kind of damage.
        kind: TlogErrorKind,
    },
    /// The file could not be read.
    #[error("{}: read error at byte offset {offset}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Byte offset in the file.
        offset: u64,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
}

fn describe(kind: TlogErrorKind) -> &'static str {
    match kind {
        TlogErrorKind::NotARecord => "junk or a damaged frame",
        TlogErrorKind::TruncatedRecord => "the file ends inside a record",
    }
}

fn resumed(kind: TlogErrorKind, at: u64) -> String {
    match kind {
        TlogErrorKind::NotARecord => format!("reading resumed at byte offset {at}"),
        TlogErrorKind::TruncatedRecord => "end of file".to_string(),
    }
}

/// Counters of a tlog read; `records * 8 + frame_bytes + damaged_bytes` = bytes read.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct TlogStats {
    /// Records read.
    pub records: u64,
    /// Of them, frames of an unknown message id (not verifiable).
    pub unknown_msgid: u64,
    /// Frame bytes of the records.
    pub frame_bytes: u64,
    /// Damaged stretches reported.
    pub damaged: u64,
    /// Bytes in them.
    pub damaged_bytes: u64,
    /// Bytes read from the file.
    pub bytes_read: u64,
}

/// Streaming tlog reader.
pub struct TlogReader<R: Read> {
    reader: R,
    path: PathBuf,
    buf: Vec<u8>,
    pos: usize,
    base: u64,
    eof: bool,
    stats: TlogStats,
    failed: bool,
}

impl TlogReader<std::io::BufReader<File>> {
    /// Opens a tlog file.
    pub fn open(path: &Path) -> Result<Self, TlogError> {
        let f = File::open(path).map_err(|source| TlogError::Io {
            path: path.to_path_buf(),
            offset: 0,
            source,
        })?;
        Ok(TlogReader::new(std::io::BufReader::new(f), path))
    }
}

impl<R: Read> TlogReader<R> {
    /// Reads a tlog from `reader`; `path` names it in errors.
    pub fn new(reader: R, path: &Path) -> Self {
        TlogReader {
            reader,
            path: path.to_path_buf(),
            buf: Vec::with_capacity(READ_CHUNK + LOOKAHEAD),
            pos: 0,
            base: 0,
            eof: false,
            stats: TlogStats::default(),
            failed: false,
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> &TlogStats {
        &self.stats
    }

    /// The file name errors report.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Makes at least `n` bytes available after `pos`, unless the file ends first.
    fn fill(&mut self, n: usize) -> Result<(), TlogError> {
        while !self.eof && self.buf.len() - self.pos < n {
            if self.pos > 0 {
                self.buf.drain(..self.pos);
                self.base += self.pos as u64;
                self.pos = 0;
            }
            let old = self.buf.len();
            self.buf.resize(old + READ_CHUNK, 0);
            let got = loop {
                match self.reader.read(&mut self.buf[old..]) {
                    Ok(k) => break k,
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                    Err(source) => {
                        self.buf.truncate(old);
                        return Err(TlogError::Io {
                            path: self.path.clone(),
                            offset: self.base + old as u64,
                            source,
                        });
                    }
                }
            };
            self.buf.truncate(old + got);
            self.stats.bytes_read += got as u64;
            if got == 0 {
                self.eof = true;
            }
        }
        Ok(())
    }

    /// Is there a record at `buf[i..]`? `strict`: only a verified frame counts (used while
    /// resynchronising); otherwise an unknown-id frame counts when a record or the end of file
    /// follows it.
    fn record_at(&self, i: usize, strict: bool) -> Option<(usize, FrameCheck)> {
        let b = self.buf.get(i + TIMESTAMP_LEN..)?;
        match b.first() {
            Some(&STX_V1) | Some(&STX_V2) => {}
            _ => return None,
        }
        match frame::examine(b) {
            Candidate::Valid { len } => Some((len, FrameCheck::Verified)),
            Candidate::Unknown { len } if !strict => {
                let next = i + TIMESTAMP_LEN + len;
                let at_eof = self.eof && next == self.buf.len();
                // Junk easily looks like a frame of an unknown id: accept one only when a
                // verified record follows it.
                let followed = self
                    .buf
                    .get(next + TIMESTAMP_LEN..)
                    .is_some_and(|n| matches!(frame::examine(n), Candidate::Valid { .. }));
                (at_eof || followed).then_some((len, FrameCheck::UnknownMsgId))
            }
            _ => None,
        }
    }

    fn next_record(&mut self) -> Option<Result<TlogRecord, TlogError>> {
        if let Err(e) = self.fill(LOOKAHEAD) {
            self.failed = true;
            return Some(Err(e));
        }
        let remaining = self.buf.len() - self.pos;
        if remaining == 0 {
            return None;
        }
        if let Some((len, check)) = self.record_at(self.pos, false) {
            let p = self.pos;
            let mut ts = [0u8; 8];
            ts.copy_from_slice(&self.buf[p..p + TIMESTAMP_LEN]);
            let frame = RawFrame::from_checked(
                &self.buf[p + TIMESTAMP_LEN..p + TIMESTAMP_LEN + len],
                check,
            );
            let rec = TlogRecord {
                timestamp_us: u64::from_be_bytes(ts),
                frame,
                offset: self.base + p as u64,
            };
            self.pos += TIMESTAMP_LEN + len;
            self.stats.records += 1;
            self.stats.frame_bytes += len as u64;
            if check == FrameCheck::UnknownMsgId {
                self.stats.unknown_msgid += 1;
            }
            return Some(Ok(rec));
        }
        // Not a record here: find the next verified record. The damaged bytes are counted, not
        // kept, so a long damaged stretch needs no memory.
        let from = self.base + self.pos as u64;
        self.pos += 1;
        loop {
            if self.buf.len() - self.pos < LOOKAHEAD && !self.eof {
                if let Err(e) = self.fill(LOOKAHEAD) {
                    self.failed = true;
                    return Some(Err(e));
                }
                continue;
            }
            if self.pos >= self.buf.len() || self.record_at(self.pos, true).is_some() {
                let at_end = self.pos >= self.buf.len();
                let here = self.base + self.pos as u64;
                let len = (here - from) as usize;
                let kind = if at_end {
                    self.truncation_kind(from)
                } else {
                    TlogErrorKind::NotARecord
                };
                self.stats.damaged += 1;
                self.stats.damaged_bytes += len as u64;
                return Some(Err(TlogError::Damaged {
                    path: self.path.clone(),
                    offset: from,
                    len: len as u64,
                    kind,
                }));
            }
            self.pos += 1;
        }
    }

    /// At end of file: a cut-off record if the damaged stretch from `from` starts like a record
    /// (when still buffered).
    fn truncation_kind(&self, from: u64) -> TlogErrorKind {
        let Some(i) = from.checked_sub(self.base).map(|i| i as usize) else {
            return TlogErrorKind::NotARecord;
        };
        let Some(rest) = self.buf.get(i..) else {
            return TlogErrorKind::NotARecord;
        };
        let starts_like_record = rest.len() <= TIMESTAMP_LEN
            || matches!(rest[TIMESTAMP_LEN], STX_V1 | STX_V2)
                && matches!(
                    frame::examine(&rest[TIMESTAMP_LEN..]),
                    Candidate::NeedMore { .. }
                );
        if starts_like_record {
            TlogErrorKind::TruncatedRecord
        } else {
            TlogErrorKind::NotARecord
        }
    }
}

impl<R: Read> Iterator for TlogReader<R> {
    type Item = Result<TlogRecord, TlogError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        self.next_record()
    }
}

/// Writes tlog records.
pub struct TlogWriter<W: Write> {
    out: W,
    records: u64,
}

impl TlogWriter<BufWriter<File>> {
    /// Creates (truncates) a tlog file.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        Ok(TlogWriter::new(BufWriter::new(File::create(path)?)))
    }
}

impl<W: Write> TlogWriter<W> {
    /// A writer on `out`.
    pub fn new(out: W) -> Self {
        TlogWriter { out, records: 0 }
    }

    /// Appends a record: `timestamp_us` (microseconds since the Unix epoch, written as is) and
    /// the frame bytes unchanged.
    pub fn write_frame(&mut self, timestamp_us: u64, frame: &[u8]) -> std::io::Result<()> {
        self.out.write_all(&timestamp_us.to_be_bytes())?;
        self.out.write_all(frame)?;
        self.records += 1;
        Ok(())
    }

    /// Appends a record read from another tlog, unchanged.
    pub fn write_record(&mut self, rec: &TlogRecord) -> std::io::Result<()> {
        self.write_frame(rec.timestamp_us, rec.frame.bytes())
    }

    /// Records written.
    pub fn records(&self) -> u64 {
        self.records
    }

    /// Flushes and returns the inner writer.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}
