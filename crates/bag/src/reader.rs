//! The streaming bag reader.
//!
//! Opens a bag directory (with or without `metadata.yaml`; metadata v4..v9; split files), a single
//! `.mcap` file, or a crashed or damaged bag. Each file is indexed from its summary when the
//! footer and summary are intact (summary CRC checked), else by a linear scan that decompresses
//! and checks every chunk, stops at a torn tail and re-synchronises on the next chunk after
//! garbage. Messages are streamed in log-time order across all files (split files may overlap in
//! time, rosbag2 #857) with a k-way merge over chunks, so memory holds only the chunks that
//! overlap the current time, whatever the bag size. Damage is reported as an `Err` item in the
//! stream at the point it sits, after every valid message before it; the stream then goes on
//! with what is valid after it.

use crate::error::{BagError, Result};
use crate::mcap::{self, ChannelRecord, ChunkHeader, MetadataRecord, RecordIter, SchemaRecord, op};
use crate::metadata::BagMetadata;
use crate::qos::{self, QosProfile};
use crate::writer::Schema;
use bytes::Bytes;
use serde::{Deserialize, Serialize};
use std::cmp::Reverse;
use std::collections::{BTreeMap, BTreeSet, BinaryHeap, HashMap, HashSet, VecDeque};
use std::fs::File;
use std::io::Read;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Largest uncompressed chunk accepted, bytes (guards allocations against corrupt headers; our
/// choice: 1 GiB, far above any rosbag2 preset's 4 MiB chunks).
pub const MAX_CHUNK_UNCOMPRESSED: u64 = 1 << 30;
/// A run of messages outside chunks is cut into blocks of at most this many bytes for merging
/// (our choice: 4 MiB, the `zstd_small` chunk size).
pub const LOOSE_BLOCK_BYTES: u64 = 4 << 20;

/// Progress callback: (bytes done, bytes total).
pub type Progress = Arc<dyn Fn(u64, u64) + Send + Sync>;

/// Options for opening a bag.
#[derive(Clone, Default)]
pub struct ReadOptions {
    /// Called while files are scanned (files without an intact summary).
    pub progress: Option<Progress>,
}

/// One message from a bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagMessage {
    /// Topic name.
    pub topic: Arc<str>,
    /// Index into [`BagReader::topics`].
    pub topic_index: usize,
    /// Log (receive) time, ns since the Unix epoch.
    pub log_time: u64,
    /// Publish (send) time, ns since the Unix epoch.
    pub publish_time: u64,
    /// MCAP sequence number.
    pub sequence: u32,
    /// The serialized message (CDR for rosbag2).
    pub data: Bytes,
    /// Index into [`BagReader::files`].
    pub file_index: usize,
}

/// A topic of the bag, merged over all files.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicSummary {
    /// Topic name.
    pub name: String,
    /// Type name.
    pub type_name: String,
    /// Serialization format (MCAP message encoding), `cdr`.
    pub serialization_format: String,
    /// Offered QoS profiles as recorded.
    pub offered_qos_profiles: Vec<QosProfile>,
    /// The raw `offered_qos_profiles` text when it could not be parsed, with the error.
    pub qos_error: Option<String>,
    /// REP-2011 type hash or empty.
    pub type_description_hash: String,
    /// Schema (encoding + definition text), if the file had one.
    pub schema: Option<Schema>,
    /// Messages on the topic (all files).
    pub message_count: u64,
}

impl TopicSummary {
    /// Whether the topic was latched: the player's QoS is transient local, so the last message
    /// should be re-sent to late joiners (and at every loop).
    pub fn is_latched(&self) -> bool {
        self.playback_qos().0.durability == qos::Durability::TransientLocal
    }

    /// The publisher QoS rosbag2's player would use (see [`qos::adapt_offer_to_recorded_offers`]).
    pub fn playback_qos(&self) -> (QosProfile, bool) {
        qos::adapt_offer_to_recorded_offers(&self.offered_qos_profiles)
    }
}

/// A block of messages: a chunk or a run of messages outside chunks.
#[derive(Debug, Clone)]
pub(crate) struct Block {
    /// File offset of the (first) record.
    pub offset: u64,
    pub kind: BlockKind,
    pub start: u64,
    pub end: u64,
    /// Channels in the block, if known.
    pub channels: Option<BTreeSet<u16>>,
    /// Message index records after the chunk: channel -> file offset.
    pub msg_index: BTreeMap<u16, u64>,
    /// Total length of those records, bytes.
    pub msg_index_len: u64,
}

#[derive(Debug, Clone)]
pub(crate) enum BlockKind {
    Chunk {
        header: ChunkHeader,
        record_len: u64,
    },
    Loose {
        end_offset: u64,
    },
    /// Complete records decoded from a chunk cut short at the end of the file (a writer killed
    /// while writing it); held decoded, at most one chunk per file.
    Salvaged {
        data: Bytes,
    },
}

/// What was found in one storage file.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FileSummary {
    /// Path of the file.
    pub path: PathBuf,
    /// Size on disk, bytes.
    pub size: u64,
    /// MCAP profile (`ros2`).
    pub profile: String,
    /// MCAP writing library.
    pub library: String,
    /// Whether the footer and summary were intact (else the file was scanned).
    pub indexed: bool,
    /// Messages in the file.
    pub message_count: u64,
    /// Earliest log time, ns (None without messages).
    pub start_time: Option<u64>,
    /// Latest log time, ns.
    pub end_time: Option<u64>,
    /// Chunk compressions used (`""` = none).
    pub compressions: BTreeSet<String>,
    /// Chunks in the file.
    pub chunk_count: u64,
    /// End of the last complete, valid record of the data section, bytes (for recovery).
    pub valid_end: u64,
    /// Problems found while indexing (rendered).
    pub problems: Vec<String>,
}

pub(crate) struct FileIndex {
    pub summary: FileSummary,
    pub file: Option<File>,
    pub blocks: Vec<Block>,
    pub schemas: BTreeMap<u16, SchemaRecord>,
    pub channels: BTreeMap<u16, ChannelRecord>,
    pub channel_counts: BTreeMap<u16, u64>,
    pub rosbag2: Option<MetadataRecord>,
    /// (time position, error): damage found while indexing.
    pub damage: Vec<(u64, BagError)>,
    /// Whether data ended cleanly (footer, data end) — false for a torn or unterminated file.
    pub terminated: bool,
    /// Whether the file ends with an intact footer record and the closing magic.
    pub has_footer: bool,
    /// Metadata records in the data section (offset, length, name).
    pub metadata_records: Vec<mcap::MetadataIndex>,
    /// Offsets of records the scan could not use (damage), for recovery decisions.
    pub resynced: bool,
}

pub(crate) struct Inner {
    pub dir: Option<PathBuf>,
    pub files: Vec<FileIndex>,
    pub topics: Vec<TopicSummary>,
    pub topic_names: Vec<Arc<str>>,
    /// Per file: channel id -> topic index.
    pub chan_topic: Vec<HashMap<u16, usize>>,
    pub metadata_yaml: Option<BagMetadata>,
    pub problems: Vec<BagError>,
}

/// A bag opened for reading. Cheap to clone (shared).
#[derive(Clone)]
pub struct BagReader {
    pub(crate) inner: Arc<Inner>,
}

/// Which messages to read.
#[derive(Debug, Clone, Default)]
pub struct MessageFilter {
    /// Only these topics (None: all).
    pub topics: Option<Vec<String>>,
    /// Only messages with log time >= this, ns.
    pub start_time: Option<u64>,
    /// Only messages with log time <= this, ns.
    pub end_time: Option<u64>,
}

impl MessageFilter {
    /// All messages.
    pub fn all() -> Self {
        Self::default()
    }
    /// Only the given topics.
    pub fn topics<I: IntoIterator<Item = S>, S: Into<String>>(topics: I) -> Self {
        MessageFilter {
            topics: Some(topics.into_iter().map(Into::into).collect()),
            ..Default::default()
        }
    }
}

// ---- positional buffered reading ---------------------------------------------------------------

struct PosReader<'a> {
    file: &'a File,
    size: u64,
    buf: Vec<u8>,
    buf_start: u64,
}

impl<'a> PosReader<'a> {
    const WINDOW: usize = 1 << 20;
    fn new(file: &'a File, size: u64) -> Self {
        PosReader {
            file,
            size,
            buf: Vec::new(),
            buf_start: 0,
        }
    }
    /// `len` bytes at `pos` (fewer only if the file ends).
    fn read(&mut self, pos: u64, len: usize) -> std::io::Result<&[u8]> {
        let end = (pos + len as u64).min(self.size);
        let len = end.saturating_sub(pos) as usize;
        if pos >= self.buf_start && end <= self.buf_start + self.buf.len() as u64 {
            let o = (pos - self.buf_start) as usize;
            return Ok(&self.buf[o..o + len]);
        }
        let want = len
            .max(Self::WINDOW)
            .min(self.size.saturating_sub(pos) as usize);
        self.buf.resize(want, 0);
        self.file.read_exact_at(&mut self.buf, pos)?;
        self.buf_start = pos;
        Ok(&self.buf[..len])
    }
}

// ---- chunk decoding ----------------------------------------------------------------------------

/// A message inside a decoded block.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Entry {
    pub log_time: u64,
    pub publish_time: u64,
    pub channel: u16,
    pub sequence: u32,
    pub start: usize,
    pub end: usize,
}

/// Decompress a chunk's records and check its CRC.
pub(crate) fn decompress(
    path: &Path,
    offset: u64,
    h: &ChunkHeader,
    data: &[u8],
) -> Result<Vec<u8>> {
    if h.uncompressed_size > MAX_CHUNK_UNCOMPRESSED {
        return Err(BagError::Corrupt {
            path: path.into(),
            offset,
            problem: format!(
                "chunk claims {} uncompressed bytes (limit {MAX_CHUNK_UNCOMPRESSED})",
                h.uncompressed_size
            ),
        });
    }
    let size = h.uncompressed_size as usize;
    let corrupt = |p: String| BagError::Corrupt {
        path: path.into(),
        offset,
        problem: p,
    };
    let out = match h.compression.as_str() {
        "" => {
            if data.len() != size {
                return Err(corrupt(format!(
                    "uncompressed chunk holds {} bytes but says {}",
                    data.len(),
                    size
                )));
            }
            data.to_vec()
        }
        "zstd" | "lz4" => {
            let mut out = Vec::with_capacity(size.min(64 << 20));
            let r = if h.compression == "zstd" {
                zstd::stream::read::Decoder::with_buffer(data)
                    .and_then(|d| d.take(size as u64 + 1).read_to_end(&mut out))
            } else {
                lz4::Decoder::new(data).and_then(|d| d.take(size as u64 + 1).read_to_end(&mut out))
            };
            if let Err(e) = r {
                return Err(corrupt(format!(
                    "{} decompression failed: {e}",
                    h.compression
                )));
            }
            if out.len() != size {
                return Err(corrupt(format!(
                    "{} chunk decompressed to {} bytes but says {}",
                    h.compression,
                    out.len(),
                    size
                )));
            }
            out
        }
        other => {
            return Err(BagError::UnknownCompression {
                path: path.into(),
                offset,
                compression: other.to_string(),
            });
        }
    };
    if h.uncompressed_crc != 0 {
        let crc = crc32fast::hash(&out);
        if crc != h.uncompressed_crc {
            return Err(corrupt(format!(
                "chunk CRC mismatch (stored {:#010x}, computed {crc:#010x})",
                h.uncompressed_crc
            )));
        }
    }
    Ok(out)
}

/// Parse the records of an uncompressed chunk: messages, plus schemas and channels found.
pub(crate) fn parse_chunk_records(
    path: &Path,
    offset: u64,
    data: &[u8],
    schemas: &mut BTreeMap<u16, SchemaRecord>,
    channels: &mut BTreeMap<u16, ChannelRecord>,
) -> Result<Vec<Entry>> {
    let mut v = Vec::new();
    let corrupt = |at: usize, what: &str| BagError::Corrupt {
        path: path.into(),
        offset,
        problem: format!("inside the chunk at uncompressed byte {at}: {what}"),
    };
    for r in RecordIter::new(data) {
        let (at, opcode, c) = r.map_err(|e| corrupt(e.at, e.what))?;
        match opcode {
            op::MESSAGE => {
                let h =
                    mcap::parse_message_header(c).map_err(|e| corrupt(at + 9 + e.at, e.what))?;
                v.push(Entry {
                    log_time: h.log_time,
                    publish_time: h.publish_time,
                    channel: h.channel_id,
                    sequence: h.sequence,
                    start: at + 9 + mcap::MESSAGE_HEADER_LEN,
                    end: at + 9 + c.len(),
                });
            }
            op::SCHEMA => {
                let s = mcap::parse_schema(c).map_err(|e| corrupt(at + 9 + e.at, e.what))?;
                schemas.entry(s.id).or_insert(s);
            }
            op::CHANNEL => {
                let ch = mcap::parse_channel(c).map_err(|e| corrupt(at + 9 + e.at, e.what))?;
                channels.entry(ch.id).or_insert(ch);
            }
            _ => {}
        }
    }
    Ok(v)
}

// ---- indexing ----------------------------------------------------------------------------------

fn valid_opcode(o: u8) -> bool {
    (0x01..=0x0F).contains(&o) || o >= 0x80
}

struct Scan<'a> {
    size: u64,
    progress: Option<&'a Progress>,
}

impl Scan<'_> {
    /// Whether a plausible chunk record starts at `p`.
    fn plausible_chunk(&self, r: &mut PosReader, p: u64) -> bool {
        let Ok(b) = r.read(p, 9 + 8 * 3 + 4 + 4 + 8) else {
            return false;
        };
        if b.len() < 9 + 28 || b[0] != op::CHUNK {
            return false;
        }
        let len = u64::from_le_bytes(b[1..9].try_into().unwrap_or([0; 8]));
        if len > self.size - p - 9 || len < 40 {
            return false;
        }
        let c = b[9..].to_vec();
        let start = u64::from_le_bytes(c[0..8].try_into().unwrap_or([0; 8]));
        let end = u64::from_le_bytes(c[8..16].try_into().unwrap_or([0; 8]));
        let usize_ = u64::from_le_bytes(c[16..24].try_into().unwrap_or([0; 8]));
        let clen = u32::from_le_bytes(c[28..32].try_into().unwrap_or([0; 4])) as u64;
        if start > end || clen > 8 || usize_ > MAX_CHUNK_UNCOMPRESSED {
            return false;
        }
        let Ok(h) = r.read(p + 9, (32 + clen + 8) as usize) else {
            return false;
        };
        let Ok(h) = mcap::parse_chunk_header(h) else {
            return false;
        };
        if !matches!(h.compression.as_str(), "" | "zstd" | "lz4") {
            return false;
        }
        if h.records_at + h.records_len != len {
            return false;
        }
        !(h.compression.is_empty() && h.uncompressed_size != h.records_len)
    }

    /// Next plausible chunk at or after `from`.
    fn resync(&self, r: &mut PosReader, from: u64) -> Option<u64> {
        let mut p = from;
        while p + 46 <= self.size {
            let win = (self.size - p).min(1 << 20) as usize;
            let found = {
                let Ok(b) = r.read(p, win) else { return None };
                b.iter().position(|&x| x == op::CHUNK)
            };
            match found {
                None => p += win as u64,
                Some(i) => {
                    let q = p + i as u64;
                    if self.plausible_chunk(r, q) {
                        return Some(q);
                    }
                    p = q + 1;
                }
            }
        }
        None
    }
}

/// Decode what can be decoded of a chunk that runs past the end of the file: returns the number
/// of complete messages kept and the latest log time, after adding the block to `idx`.
fn salvage_torn_chunk(
    path: &Path,
    r: &mut PosReader,
    pos: u64,
    size: u64,
    idx: &mut FileIndex,
) -> Option<(u64, u64)> {
    let avail = r
        .read(
            pos + 9,
            (size - pos - 9).min(MAX_CHUNK_UNCOMPRESSED) as usize,
        )
        .ok()?
        .to_vec();
    // Fixed fields; the records length may be a placeholder (!0), so take what is there.
    let mut d = mcap::Dec::new(&avail);
    let _start = d.u64("").ok()?;
    let _end = d.u64("").ok()?;
    let _usize = d.u64("").ok()?;
    let _crc = d.u32("").ok()?;
    let compression = d.string("").ok()?;
    let _rlen = d.u64("").ok()?;
    let data = &avail[d.pos()..];
    let mut out = Vec::new();
    let limit = MAX_CHUNK_UNCOMPRESSED;
    let read_partial = |rd: &mut dyn Read, out: &mut Vec<u8>| {
        let mut buf = vec![0u8; 64 << 10];
        loop {
            match rd.read(&mut buf) {
                Ok(0) | Err(_) => break,
                Ok(n) => {
                    out.extend_from_slice(&buf[..n]);
                    if out.len() as u64 >= limit {
                        break;
                    }
                }
            }
        }
    };
    match compression.as_str() {
        "" => out.extend_from_slice(data),
        "zstd" => {
            let mut dec = zstd::stream::read::Decoder::with_buffer(data).ok()?;
            read_partial(&mut dec, &mut out);
        }
        "lz4" => {
            let mut dec = lz4::Decoder::new(data).ok()?;
            read_partial(&mut dec, &mut out);
        }
        _ => return None,
    }
    // Keep the complete records only.
    let mut keep = 0usize;
    for rec in RecordIter::new(&out) {
        match rec {
            Ok((at, opcode, c)) => {
                if opcode == op::MESSAGE && mcap::parse_message_header(c).is_err() {
                    break;
                }
                keep = at + 9 + c.len();
            }
            Err(_) => break,
        }
    }
    out.truncate(keep);
    let entries = parse_chunk_records(path, pos, &out, &mut idx.schemas, &mut idx.channels).ok()?;
    if entries.is_empty() {
        return None;
    }
    let mut chans = BTreeSet::new();
    let (mut s, mut e) = (u64::MAX, 0u64);
    for en in &entries {
        chans.insert(en.channel);
        *idx.channel_counts.entry(en.channel).or_insert(0) += 1;
        s = s.min(en.log_time);
        e = e.max(en.log_time);
    }
    idx.blocks.push(Block {
        offset: pos,
        start: s,
        end: e,
        channels: Some(chans),
        kind: BlockKind::Salvaged {
            data: Bytes::from(out),
        },
        msg_index: BTreeMap::new(),
        msg_index_len: 0,
    });
    Some((entries.len() as u64, e))
}

pub(crate) fn index_file(path: &Path, opts: &ReadOptions) -> Result<FileIndex> {
    index_file_mode(path, opts, false)
}

/// Index a file; `force_scan` ignores an intact summary and scans (checking every chunk).
pub(crate) fn index_file_mode(
    path: &Path,
    opts: &ReadOptions,
    force_scan: bool,
) -> Result<FileIndex> {
    let file = File::open(path).map_err(|e| BagError::io(path, "open", e))?;
    let size = file
        .metadata()
        .map_err(|e| BagError::io(path, "stat", e))?
        .len();
    let mut r = PosReader::new(&file, size);
    let magic = r
        .read(0, 8)
        .map_err(|e| BagError::io(path, "read at byte 0", e))?
        .to_vec();
    let magic = magic.as_slice();
    if magic.len() < 8 {
        if mcap::MAGIC.starts_with(magic) {
            return Err(BagError::Truncated {
                path: path.into(),
                offset: magic.len() as u64,
                problem: "file ends inside the MCAP magic".into(),
            });
        }
        return Err(BagError::NotMcap {
            path: path.into(),
            problem: "too short for the MCAP magic".into(),
        });
    }
    let mut bad_magic = None;
    if magic != mcap::MAGIC {
        // A damaged magic in front of an MCAP header record is damage, not a foreign file.
        let pre = r
            .read(8, 9)
            .map_err(|e| BagError::io(path, "read at byte 8", e))?
            .to_vec();
        let header_follows = pre.len() == 9
            && pre[0] == op::HEADER
            && u64::from_le_bytes(pre[1..9].try_into().unwrap_or([0; 8])) < 4096
            && magic
                .iter()
                .zip(mcap::MAGIC.iter())
                .filter(|(a, b)| a == b)
                .count()
                >= 6;
        if !header_follows {
            return Err(BagError::NotMcap {
                path: path.into(),
                problem: format!("bad magic {magic:02x?}"),
            });
        }
        bad_magic = Some(BagError::Corrupt {
            path: path.into(),
            offset: 0,
            problem: format!("damaged MCAP magic {magic:02x?}"),
        });
    }
    let mut idx = FileIndex {
        summary: FileSummary {
            path: path.to_path_buf(),
            size,
            profile: String::new(),
            library: String::new(),
            indexed: false,
            message_count: 0,
            start_time: None,
            end_time: None,
            compressions: BTreeSet::new(),
            chunk_count: 0,
            valid_end: 8,
            problems: Vec::new(),
        },
        file: None,
        blocks: Vec::new(),
        schemas: BTreeMap::new(),
        channels: BTreeMap::new(),
        channel_counts: BTreeMap::new(),
        rosbag2: None,
        damage: Vec::new(),
        terminated: false,
        has_footer: false,
        metadata_records: Vec::new(),
        resynced: false,
    };
    if let Some(e) = bad_magic {
        idx.damage.push((0, e));
        idx.resynced = true;
    }
    // Header.
    let pre = r
        .read(8, 9)
        .map_err(|e| BagError::io(path, "read at byte 8", e))?
        .to_vec();
    if pre.len() == 9 && pre[0] == op::HEADER {
        let len = u64::from_le_bytes(pre[1..9].try_into().unwrap_or([0; 8]));
        if len <= size.saturating_sub(17) {
            let c = r
                .read(17, len as usize)
                .map_err(|e| BagError::io(path, "read at byte 17", e))?
                .to_vec();
            if let Ok(h) = mcap::parse_header(&c) {
                idx.summary.profile = h.profile;
                idx.summary.library = h.library;
            }
        }
    }
    let summary = if force_scan {
        Ok(false)
    } else {
        read_summary(path, &mut r, size, &mut idx)
    };
    match summary {
        Ok(true) => {
            idx.summary.indexed = true;
            idx.terminated = true;
        }
        Ok(false) => {
            scan(path, &mut r, size, &mut idx, opts, false)?;
            // A file cut after its data section (in or before the summary) scans cleanly: every
            // message is there, yet the file is not whole, and nothing else would say so.
            if !idx.has_footer && idx.damage.is_empty() && idx.summary.problems.is_empty() {
                idx.summary.problems.push(format!(
                    "truncated at byte {size}: no intact summary and footer after the data \
                     section, which ends at byte {} (file scanned; recording interrupted?)",
                    idx.summary.valid_end
                ));
            }
        }
        Err(e) => {
            idx.summary
                .problems
                .push(format!("summary unusable, file scanned instead: {e}"));
            idx.blocks.clear();
            idx.schemas.clear();
            idx.channels.clear();
            idx.channel_counts.clear();
            scan(path, &mut r, size, &mut idx, opts, true)?
        }
    }
    drop(r);
    for b in &idx.blocks {
        if let BlockKind::Chunk { header, .. } = &b.kind {
            idx.summary.compressions.insert(header.compression.clone());
        }
    }
    idx.summary.chunk_count = idx
        .blocks
        .iter()
        .filter(|b| matches!(b.kind, BlockKind::Chunk { .. }))
        .count() as u64;
    idx.summary.message_count = idx.channel_counts.values().sum();
    if idx.summary.message_count > 0 {
        idx.summary.start_time = idx.blocks.iter().map(|b| b.start).min();
        idx.summary.end_time = idx.blocks.iter().map(|b| b.end).max();
    }
    idx.file = Some(file);
    Ok(idx)
}

/// Read the summary; Ok(false) if the file has no (usable) footer so that it must be scanned.
fn read_summary(path: &Path, r: &mut PosReader, size: u64, idx: &mut FileIndex) -> Result<bool> {
    let tail = 8 + mcap::FOOTER_RECORD_LEN;
    if size < 8 + tail {
        return Ok(false);
    }
    let fpos = size - tail;
    let b = r
        .read(fpos, tail as usize)
        .map_err(|e| BagError::io(path, format!("read at byte {fpos}"), e))?
        .to_vec();
    if &b[29..37] != mcap::MAGIC
        || b[0] != op::FOOTER
        || u64::from_le_bytes(b[1..9].try_into().unwrap_or([0; 8])) != 20
    {
        return Ok(false);
    }
    idx.has_footer = true;
    let corrupt = |offset: u64, p: String| BagError::Corrupt {
        path: path.into(),
        offset,
        problem: p,
    };
    let (ss, sos, crc) =
        mcap::parse_footer(&b[9..29]).map_err(|e| corrupt(fpos, e.what.to_string()))?;
    if ss == 0 {
        return Ok(false);
    }
    if ss < 8 || ss > fpos || (sos != 0 && (sos < ss || sos > fpos)) {
        return Err(corrupt(
            fpos,
            format!("footer points outside the file (summary_start {ss})"),
        ));
    }
    let sum = r
        .read(ss, (fpos - ss) as usize)
        .map_err(|e| BagError::io(path, format!("read at byte {ss}"), e))?
        .to_vec();
    if crc != 0 {
        let mut h = crc32fast::Hasher::new();
        h.update(&sum);
        h.update(&b[0..25]);
        let got = h.finalize();
        if got != crc {
            return Err(corrupt(
                ss,
                format!("summary CRC mismatch (stored {crc:#010x}, computed {got:#010x})"),
            ));
        }
    }
    let mut stats = None;
    let mut chunk_indexes = Vec::new();
    let mut md_indexes = Vec::new();
    for rec in RecordIter::new(&sum) {
        let (at, opcode, c) =
            rec.map_err(|e| corrupt(ss + e.at as u64, format!("summary: {}", e.what)))?;
        let at = ss + at as u64;
        let m = |e: mcap::DecodeError| corrupt(at, format!("summary: {}", e.what));
        match opcode {
            op::SCHEMA => {
                let s = mcap::parse_schema(c).map_err(m)?;
                idx.schemas.insert(s.id, s);
            }
            op::CHANNEL => {
                let ch = mcap::parse_channel(c).map_err(m)?;
                idx.channels.insert(ch.id, ch);
            }
            op::STATISTICS => stats = Some(mcap::parse_statistics(c).map_err(m)?),
            op::CHUNK_INDEX => chunk_indexes.push(mcap::parse_chunk_index(c).map_err(m)?),
            op::METADATA_INDEX => md_indexes.push(mcap::parse_metadata_index(c).map_err(m)?),
            _ => {}
        }
    }
    let Some(stats) = stats else { return Ok(false) };
    if chunk_indexes.is_empty() && stats.message_count > 0 {
        // Messages outside chunks: they can only be found by a scan.
        idx.schemas.clear();
        idx.channels.clear();
        return Ok(false);
    }
    for ci in &chunk_indexes {
        if ci.chunk_start_offset < 8 || ci.chunk_start_offset.saturating_add(ci.chunk_length) > ss {
            return Err(corrupt(
                ss,
                format!(
                    "chunk index points outside the data section (offset {})",
                    ci.chunk_start_offset
                ),
            ));
        }
        let hb = r
            .read(ci.chunk_start_offset, 9 + 32 + ci.compression.len() + 8)
            .map_err(|e| BagError::io(path, format!("read at byte {}", ci.chunk_start_offset), e))?
            .to_vec();
        if hb.len() < 9 || hb[0] != op::CHUNK {
            return Err(corrupt(
                ci.chunk_start_offset,
                "chunk index does not point at a chunk record".into(),
            ));
        }
        let header = mcap::parse_chunk_header(&hb[9..])
            .map_err(|e| corrupt(ci.chunk_start_offset, e.what.into()))?;

        let rec_len = u64::from_le_bytes(hb[1..9].try_into().unwrap_or([0; 8]));
        if rec_len.saturating_add(9) != ci.chunk_length
            || header.records_at.saturating_add(header.records_len) > rec_len
        {
            idx.damage.push((
                ci.message_start_time,
                corrupt(
                    ci.chunk_start_offset,
                    format!(
                        "chunk header disagrees with its index (length {rec_len}, index says {})",
                        ci.chunk_length.saturating_sub(9)
                    ),
                ),
            ));
            continue;
        }
        idx.blocks.push(Block {
            offset: ci.chunk_start_offset,
            start: ci.message_start_time,
            end: ci.message_end_time,
            channels: if ci.message_index_offsets.is_empty() {
                None
            } else {
                Some(ci.message_index_offsets.keys().copied().collect())
            },
            kind: BlockKind::Chunk {
                header,
                record_len: ci.chunk_length,
            },
            msg_index: ci.message_index_offsets.clone(),
            msg_index_len: ci.message_index_length,
        });
    }
    idx.metadata_records = md_indexes.clone();
    idx.channel_counts = stats.channel_message_counts.clone();
    if let Some(mi) = md_indexes.iter().rev().find(|m| m.name == "rosbag2")
        && mi.offset >= 8
        && mi.offset + mi.length <= ss
        && mi.length >= 9
    {
        let c = r
            .read(mi.offset + 9, (mi.length - 9) as usize)
            .map_err(|e| BagError::io(path, "read", e))?
            .to_vec();
        if let Ok(m) = mcap::parse_metadata(&c) {
            idx.rosbag2 = Some(m);
        }
    }
    idx.summary.valid_end = ss;
    Ok(true)
}

/// Linear scan of the data section.
fn scan(
    path: &Path,
    r: &mut PosReader,
    size: u64,
    idx: &mut FileIndex,
    opts: &ReadOptions,
    after_bad_summary: bool,
) -> Result<()> {
    let sc = Scan {
        size,
        progress: opts.progress.as_ref(),
    };
    let mut pos = 8u64;
    let mut time_pos = 0u64;
    let mut loose: Option<Block> = None;
    let mut loose_counts: BTreeMap<u16, u64> = BTreeMap::new();
    let mut last_progress = 0u64;
    let flush_loose = |loose: &mut Option<Block>, idx: &mut FileIndex| {
        if let Some(b) = loose.take() {
            idx.blocks.push(b);
        }
    };
    loop {
        if let Some(p) = sc.progress
            && pos - last_progress > (16 << 20)
        {
            p(pos, size);
            last_progress = pos;
        }
        if pos >= size {
            flush_loose(&mut loose, idx);
            if !after_bad_summary {
                idx.damage.push((
                    time_pos,
                    BagError::Truncated {
                        path: path.into(),
                        offset: size,
                        problem: "file ends without data end, summary and footer (recording interrupted?)".into(),
                    },
                ));
            }
            break;
        }
        let pre = r
            .read(pos, 9)
            .map_err(|e| BagError::io(path, format!("read at byte {pos}"), e))?
            .to_vec();
        if pre.len() < 9 {
            flush_loose(&mut loose, idx);
            idx.damage.push((
                time_pos,
                BagError::Truncated {
                    path: path.into(),
                    offset: pos,
                    problem: format!("record prefix cut after {} of 9 bytes", pre.len()),
                },
            ));
            break;
        }
        let opcode = pre[0];
        let len = u64::from_le_bytes(pre[1..9].try_into().unwrap_or([0; 8]));
        let fits = len <= size - pos - 9;
        if !valid_opcode(opcode) || !fits {
            flush_loose(&mut loose, idx);
            let err = if !valid_opcode(opcode) {
                BagError::Corrupt {
                    path: path.into(),
                    offset: pos,
                    problem: format!("invalid record opcode {opcode:#04x}"),
                }
            } else {
                BagError::Truncated {
                    path: path.into(),
                    offset: pos,
                    problem: format!(
                        "record (opcode {opcode:#04x}) of {len} bytes runs past the end of the file ({} bytes left)",
                        size - pos - 9
                    ),
                }
            };
            match sc.resync(r, pos + 1) {
                Some(next) => {
                    let err = match err {
                        BagError::Truncated {
                            path,
                            offset,
                            problem,
                        } => BagError::Corrupt {
                            path,
                            offset,
                            problem: format!(
                                "{problem}; {} bytes skipped up to the next chunk at byte {next}",
                                next - offset
                            ),
                        },
                        BagError::Corrupt {
                            path,
                            offset,
                            problem,
                        } => BagError::Corrupt {
                            path,
                            offset,
                            problem: format!(
                                "{problem}; {} bytes skipped up to the next chunk at byte {next}",
                                next - offset
                            ),
                        },
                        e => e,
                    };
                    idx.damage.push((time_pos, err));
                    idx.resynced = true;
                    pos = next;
                    continue;
                }
                None => {
                    // The tail. A chunk cut short (ours torn mid-write, or a streaming writer's
                    // placeholder-length chunk): keep its complete records.
                    let err = if opcode == op::CHUNK && valid_opcode(opcode) {
                        match salvage_torn_chunk(path, r, pos, size, idx) {
                            Some((n, t)) => {
                                time_pos = time_pos.max(t);
                                match err {
                                    BagError::Truncated {
                                        path,
                                        offset,
                                        problem,
                                    } => BagError::Truncated {
                                        path,
                                        offset,
                                        problem: format!(
                                            "{problem}; {n} complete messages salvaged from the incomplete chunk"
                                        ),
                                    },
                                    e => e,
                                }
                            }
                            None => err,
                        }
                    } else {
                        err
                    };
                    idx.damage.push((time_pos, err));
                    break;
                }
            }
        }
        let rec_end = pos + 9 + len;
        match opcode {
            op::CHUNK => {
                flush_loose(&mut loose, idx);
                let c = r
                    .read(pos + 9, len as usize)
                    .map_err(|e| BagError::io(path, format!("read at byte {pos}"), e))?
                    .to_vec();
                let res = mcap::parse_chunk_header(&c)
                    .map_err(|e| BagError::Corrupt {
                        path: path.into(),
                        offset: pos,
                        problem: format!("chunk header: {}", e.what),
                    })
                    .and_then(|h| {
                        if h.records_at + h.records_len > c.len() as u64 {
                            return Err(BagError::Corrupt {
                                path: path.into(),
                                offset: pos,
                                problem: "chunk records run past the record".into(),
                            });
                        }
                        let data =
                            &c[h.records_at as usize..(h.records_at + h.records_len) as usize];
                        let raw = decompress(path, pos, &h, data)?;
                        let entries = parse_chunk_records(
                            path,
                            pos,
                            &raw,
                            &mut idx.schemas,
                            &mut idx.channels,
                        )?;
                        Ok((h, entries))
                    });
                match res {
                    Ok((h, entries)) => {
                        let mut chans = BTreeSet::new();
                        let (mut s, mut e) = (u64::MAX, 0u64);
                        for en in &entries {
                            chans.insert(en.channel);
                            *idx.channel_counts.entry(en.channel).or_insert(0) += 1;
                            s = s.min(en.log_time);
                            e = e.max(en.log_time);
                        }
                        if !entries.is_empty() {
                            time_pos = time_pos.max(e);
                            idx.blocks.push(Block {
                                offset: pos,
                                start: s,
                                end: e,
                                channels: Some(chans),
                                kind: BlockKind::Chunk {
                                    header: h,
                                    record_len: 9 + len,
                                },
                                msg_index: BTreeMap::new(),
                                msg_index_len: 0,
                            });
                        }
                    }
                    Err(err) => idx.damage.push((time_pos, err)),
                }
            }
            op::MESSAGE => {
                let c = r
                    .read(pos + 9, len.min(mcap::MESSAGE_HEADER_LEN as u64) as usize)
                    .map_err(|e| BagError::io(path, "read", e))?
                    .to_vec();
                match mcap::parse_message_header(&c) {
                    Ok(h) => {
                        *loose_counts.entry(h.channel_id).or_insert(0) += 1;
                        *idx.channel_counts.entry(h.channel_id).or_insert(0) += 1;
                        time_pos = time_pos.max(h.log_time);
                        let b = loose.get_or_insert_with(|| Block {
                            offset: pos,
                            start: h.log_time,
                            end: h.log_time,
                            channels: Some(BTreeSet::new()),
                            kind: BlockKind::Loose { end_offset: pos },
                            msg_index: BTreeMap::new(),
                            msg_index_len: 0,
                        });
                        b.start = b.start.min(h.log_time);
                        b.end = b.end.max(h.log_time);
                        if let Some(c) = b.channels.as_mut() {
                            c.insert(h.channel_id);
                        }
                        b.kind = BlockKind::Loose {
                            end_offset: rec_end,
                        };
                        if rec_end - b.offset >= LOOSE_BLOCK_BYTES {
                            flush_loose(&mut loose, idx);
                        }
                    }
                    Err(e) => idx.damage.push((
                        time_pos,
                        BagError::Corrupt {
                            path: path.into(),
                            offset: pos,
                            problem: format!("message: {}", e.what),
                        },
                    )),
                }
            }
            op::SCHEMA | op::CHANNEL | op::METADATA => {
                let c = r
                    .read(pos + 9, len as usize)
                    .map_err(|e| BagError::io(path, "read", e))?
                    .to_vec();
                let bad = |w: &str| BagError::Corrupt {
                    path: path.into(),
                    offset: pos,
                    problem: w.to_string(),
                };
                match opcode {
                    op::SCHEMA => match mcap::parse_schema(&c) {
                        Ok(s) => {
                            idx.schemas.entry(s.id).or_insert(s);
                        }
                        Err(e) => idx.damage.push((time_pos, bad(e.what))),
                    },
                    op::CHANNEL => match mcap::parse_channel(&c) {
                        Ok(ch) => {
                            idx.channels.entry(ch.id).or_insert(ch);
                        }
                        Err(e) => idx.damage.push((time_pos, bad(e.what))),
                    },
                    _ => match mcap::parse_metadata(&c) {
                        Ok(m) => {
                            idx.metadata_records.push(mcap::MetadataIndex {
                                offset: pos,
                                length: 9 + len,
                                name: m.name.clone(),
                            });
                            if m.name == "rosbag2" {
                                idx.rosbag2 = Some(m);
                            }
                        }
                        Err(e) => idx.damage.push((time_pos, bad(e.what))),
                    },
                }
            }
            op::MESSAGE_INDEX => {
                // Record where the message indexes of the chunk just before lie.
                if let Some(b) = idx.blocks.last_mut()
                    && let BlockKind::Chunk { record_len, .. } = b.kind
                    && b.offset + record_len + b.msg_index_len == pos
                    && len >= 2
                {
                    let c = r
                        .read(pos + 9, 2)
                        .map_err(|e| BagError::io(path, "read", e))?
                        .to_vec();
                    b.msg_index.insert(u16::from_le_bytes([c[0], c[1]]), pos);
                    b.msg_index_len += 9 + len;
                }
            }
            op::DATA_END | op::FOOTER => {
                flush_loose(&mut loose, idx);
                idx.summary.valid_end = pos;
                idx.terminated = true;
                return Ok(());
            }
            _ => {}
        }
        pos = rec_end;
        idx.summary.valid_end = pos;
    }
    if let Some(p) = sc.progress {
        p(size, size);
    }
    Ok(())
}

// ---- the reader --------------------------------------------------------------------------------

pub(crate) fn natural_key(name: &str) -> (String, u64) {
    // `<stem>_<N>.mcap` sorts by N.
    let stem = name.strip_suffix(".mcap").unwrap_or(name);
    match stem.rsplit_once('_') {
        Some((a, n)) if n.chars().all(|c| c.is_ascii_digit()) && !n.is_empty() => {
            (a.to_string(), n.parse().unwrap_or(0))
        }
        _ => (stem.to_string(), 0),
    }
}

impl BagReader {
    /// Open a bag directory or a single `.mcap` file.
    pub fn open(path: impl AsRef<Path>) -> Result<BagReader> {
        Self::open_with(path, &ReadOptions::default())
    }

    /// Open with options (progress reporting).
    pub fn open_with(path: impl AsRef<Path>, opts: &ReadOptions) -> Result<BagReader> {
        let path = path.as_ref();
        let meta = std::fs::metadata(path).map_err(|e| BagError::io(path, "open", e))?;
        let mut problems = Vec::new();
        let mut metadata_yaml = None;
        let (dir, paths) = if meta.is_dir() {
            let myaml = path.join("metadata.yaml");
            let mut listed = Vec::new();
            if myaml.exists() {
                match std::fs::read_to_string(&myaml) {
                    Ok(t) => match BagMetadata::from_metadata_yaml(&t) {
                        Ok(md) => {
                            listed = md.relative_file_paths.clone();
                            metadata_yaml = Some(md);
                        }
                        Err(e) => problems.push(BagError::Metadata {
                            path: myaml.clone(),
                            source: e,
                        }),
                    },
                    Err(e) => problems.push(BagError::io(&myaml, "read", e)),
                }
            }
            let mut paths: Vec<PathBuf> = Vec::new();
            for rel in &listed {
                // rosbag2 (and rosbags) take the file name within the bag directory.
                let name = Path::new(rel)
                    .file_name()
                    .map(PathBuf::from)
                    .unwrap_or_else(|| PathBuf::from(rel));
                let p = path.join(name);
                if p.exists() {
                    if !paths.contains(&p) {
                        paths.push(p);
                    }
                } else {
                    problems.push(BagError::io(
                        &p,
                        "open (listed in metadata.yaml)",
                        std::io::Error::from(std::io::ErrorKind::NotFound),
                    ));
                }
            }
            let mut others: Vec<PathBuf> = std::fs::read_dir(path)
                .map_err(|e| BagError::io(path, "read directory", e))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.is_file() && p.extension().is_some_and(|x| x == "mcap") && !paths.contains(p)
                })
                .collect();
            others.sort_by_key(|p| {
                natural_key(
                    &p.file_name()
                        .map(|s| s.to_string_lossy().into_owned())
                        .unwrap_or_default(),
                )
            });
            paths.extend(others);
            if paths.is_empty() {
                return Err(BagError::Invalid {
                    what: "bag".into(),
                    problem: format!("{} holds no .mcap storage files", path.display()),
                });
            }
            (Some(path.to_path_buf()), paths)
        } else {
            (None, vec![path.to_path_buf()])
        };
        let mut files = Vec::new();
        let mut first_err = None;
        for p in &paths {
            match index_file(p, opts) {
                Ok(f) => files.push(f),
                Err(e) => {
                    tracing::warn!("{e}");
                    if first_err.is_none() && !matches!(e, BagError::Truncated { .. }) {
                        first_err = Some(e.to_string());
                    }
                    problems.push(e);
                }
            }
        }
        if files.is_empty() {
            return Err(problems.pop().unwrap_or(BagError::Invalid {
                what: "bag".into(),
                problem: "no readable files".into(),
            }));
        }
        // Merge topics over files.
        let mut topics: Vec<TopicSummary> = Vec::new();
        let mut key: HashMap<(String, String), usize> = HashMap::new();
        let mut chan_topic = Vec::new();
        for f in &files {
            let mut m = HashMap::new();
            for (id, ch) in &f.channels {
                let schema = f.schemas.get(&ch.schema_id);
                let type_name = schema.map(|s| s.name.clone()).unwrap_or_default();
                let k = (ch.topic.clone(), type_name.clone());
                let ti = *key.entry(k).or_insert_with(|| {
                    let raw = ch
                        .metadata
                        .get("offered_qos_profiles")
                        .cloned()
                        .unwrap_or_default();
                    let (offered, qos_error) = match qos::parse_offered_qos_profiles(&raw) {
                        Ok(p) => (p, None),
                        Err(e) => (Vec::new(), Some(format!("{e} (text: {raw:?})"))),
                    };
                    topics.push(TopicSummary {
                        name: ch.topic.clone(),
                        type_name: type_name.clone(),
                        serialization_format: ch.message_encoding.clone(),
                        offered_qos_profiles: offered,
                        qos_error,
                        type_description_hash: ch
                            .metadata
                            .get("topic_type_hash")
                            .cloned()
                            .unwrap_or_default(),
                        schema: schema.map(|s| Schema {
                            encoding: s.encoding.clone(),
                            text: String::from_utf8_lossy(&s.data).into_owned(),
                        }),
                        message_count: 0,
                    });
                    topics.len() - 1
                });
                topics[ti].message_count += f.channel_counts.get(id).copied().unwrap_or(0);
                m.insert(*id, ti);
            }
            chan_topic.push(m);
        }
        // Topics known only from metadata.yaml (e.g. 0 messages and not in any file) are added;
        // metadata.yaml's QoS and hash win over the channel metadata, as in rosbag2.
        if let Some(md) = &metadata_yaml {
            for t in &md.topics_with_message_count {
                let tm = &t.topic_metadata;
                match topics.iter_mut().find(|x| x.name == tm.name) {
                    Some(x) => {
                        // rosbag2's reader takes the topics from metadata.yaml when it exists.
                        if !tm.offered_qos_profiles.is_empty() || x.qos_error.is_some() {
                            x.offered_qos_profiles = tm.offered_qos_profiles.clone();
                            x.qos_error = None;
                        }
                        if !tm.type_description_hash.is_empty() {
                            x.type_description_hash = tm.type_description_hash.clone();
                        }
                    }
                    None => topics.push(TopicSummary {
                        name: tm.name.clone(),
                        type_name: tm.type_name.clone(),
                        serialization_format: tm.serialization_format.clone(),
                        offered_qos_profiles: tm.offered_qos_profiles.clone(),
                        qos_error: None,
                        type_description_hash: tm.type_description_hash.clone(),
                        schema: None,
                        message_count: 0,
                    }),
                }
            }
        }
        for f in &files {
            for (_, e) in &f.damage {
                tracing::warn!("{e}");
            }
        }
        let _ = first_err;
        // A metadata.yaml that disagrees with the files (e.g. written at a split before a crash).
        if let Some(md) = &metadata_yaml {
            let in_files: u64 = files.iter().map(|f| f.summary.message_count).sum();
            if md.message_count != in_files {
                problems.push(BagError::Metadata {
                    path: path.join("metadata.yaml"),
                    source: crate::metadata::MetadataError {
                        field: "message_count".into(),
                        problem: format!(
                            "says {} messages but the storage files hold {in_files} (stale after a crash? recover rewrites it)",
                            md.message_count
                        ),
                    },
                });
            }
        }
        let topic_names = topics
            .iter()
            .map(|t| Arc::<str>::from(t.name.as_str()))
            .collect();
        Ok(BagReader {
            inner: Arc::new(Inner {
                dir,
                files,
                topics,
                topic_names,
                chan_topic,
                metadata_yaml,
                problems,
            }),
        })
    }

    /// The bag directory (None for a single file).
    pub fn dir(&self) -> Option<&Path> {
        self.inner.dir.as_deref()
    }
    /// Topics, merged over the files.
    pub fn topics(&self) -> &[TopicSummary] {
        &self.inner.topics
    }
    /// The topic with this name.
    pub fn topic(&self, name: &str) -> Option<&TopicSummary> {
        self.inner.topics.iter().find(|t| t.name == name)
    }
    /// Per-file summaries, in bag order.
    pub fn files(&self) -> Vec<&FileSummary> {
        self.inner.files.iter().map(|f| &f.summary).collect()
    }
    /// `metadata.yaml`, if the directory had a readable one.
    pub fn metadata_yaml(&self) -> Option<&BagMetadata> {
        self.inner.metadata_yaml.as_ref()
    }
    /// The last `rosbag2` metadata record of the last file that has one.
    pub fn rosbag2_record(&self) -> Option<BagMetadata> {
        self.inner
            .files
            .iter()
            .rev()
            .filter_map(|f| f.rosbag2.as_ref())
            .find_map(|m| {
                m.metadata
                    .get("serialized_metadata")
                    .and_then(|s| BagMetadata::from_serialized(s).ok())
            })
    }
    /// Total messages.
    pub fn message_count(&self) -> u64 {
        self.inner
            .files
            .iter()
            .map(|f| f.summary.message_count)
            .sum()
    }
    /// Earliest log time, ns.
    pub fn start_time(&self) -> Option<u64> {
        self.inner
            .files
            .iter()
            .filter_map(|f| f.summary.start_time)
            .min()
    }
    /// Latest log time, ns.
    pub fn end_time(&self) -> Option<u64> {
        self.inner
            .files
            .iter()
            .filter_map(|f| f.summary.end_time)
            .max()
    }
    /// Problems found when opening: unreadable files and metadata, and damage inside files (each
    /// damage is also yielded by [`BagReader::messages`] at its place in the stream).
    pub fn problems(&self) -> Vec<String> {
        let mut v: Vec<String> = self.inner.problems.iter().map(|e| e.to_string()).collect();
        for f in &self.inner.files {
            v.extend(
                f.summary
                    .problems
                    .iter()
                    .map(|p| format!("{}: {p}", f.summary.path.display())),
            );
            v.extend(f.damage.iter().map(|(_, e)| e.to_string()));
        }
        v
    }
    /// Whether some file lacks an intact summary or is damaged ([`crate::recover()`] fixes it).
    pub fn needs_recovery(&self) -> bool {
        self.inner
            .files
            .iter()
            .any(|f| !f.summary.indexed || !f.damage.is_empty())
            || self.inner.problems.iter().any(|e| {
                matches!(
                    e,
                    BagError::Truncated { .. }
                        | BagError::Corrupt { .. }
                        | BagError::Metadata { .. }
                )
            })
    }

    /// Stream messages in log-time order (ties: file order, then position in the file).
    pub fn messages(&self, filter: &MessageFilter) -> MessageIter {
        MessageIter::new(self.inner.clone(), filter)
    }
}

// ---- merge iterator ----------------------------------------------------------------------------

fn block_bytes(b: &Block) -> u64 {
    match &b.kind {
        BlockKind::Chunk { record_len, .. } => *record_len,
        BlockKind::Loose { end_offset } => end_offset - b.offset,
        BlockKind::Salvaged { data } => data.len() as u64,
    }
}

enum Event {
    Block { file: usize, block: usize },
    Damage { file: usize, damage: usize },
}

struct Loaded {
    file: usize,
    data: Bytes,
    entries: Vec<Entry>,
    pos: usize,
}

/// Iterator over messages in log-time order; `Err` items mark damage (see the module docs).
pub struct MessageIter {
    inner: Arc<Inner>,
    /// (sort key, event), sorted.
    events: Vec<((u64, u8, usize, u64), Event)>,
    next_event: usize,
    heap: BinaryHeap<Reverse<(u64, usize, usize, usize)>>,
    slots: Vec<Option<Loaded>>,
    free: Vec<usize>,
    pending_err: VecDeque<BagError>,
    wanted: Option<Vec<HashSet<u16>>>,
    start: Option<u64>,
    end: Option<u64>,
    bytes_read: u64,
    bytes_total: u64,
}

impl MessageIter {
    fn new(inner: Arc<Inner>, filter: &MessageFilter) -> MessageIter {
        let wanted: Option<Vec<HashSet<u16>>> = filter.topics.as_ref().map(|names| {
            inner
                .chan_topic
                .iter()
                .map(|m| {
                    m.iter()
                        .filter(|(_, t)| names.iter().any(|n| *n == inner.topics[**t].name))
                        .map(|(c, _)| *c)
                        .collect()
                })
                .collect()
        });
        let mut events = Vec::new();
        for (fi, f) in inner.files.iter().enumerate() {
            for (bi, b) in f.blocks.iter().enumerate() {
                if filter.start_time.is_some_and(|s| b.end < s)
                    || filter.end_time.is_some_and(|e| b.start > e)
                {
                    continue;
                }
                if let (Some(w), Some(ch)) = (&wanted, &b.channels)
                    && ch.is_disjoint(&w[fi].iter().copied().collect())
                {
                    continue;
                }
                events.push((
                    (b.start, 0u8, fi, b.offset),
                    Event::Block {
                        file: fi,
                        block: bi,
                    },
                ));
            }
            for (di, (t, _)) in f.damage.iter().enumerate() {
                events.push((
                    (*t, 1u8, fi, di as u64),
                    Event::Damage {
                        file: fi,
                        damage: di,
                    },
                ));
            }
        }
        events.sort_by_key(|e| e.0);
        let bytes_total = events
            .iter()
            .filter_map(|(_, e)| match e {
                Event::Block { file, block } => {
                    Some(block_bytes(&inner.files[*file].blocks[*block]))
                }
                Event::Damage { .. } => None,
            })
            .sum();
        MessageIter {
            inner,
            events,
            next_event: 0,
            heap: BinaryHeap::new(),
            slots: Vec::new(),
            free: Vec::new(),
            pending_err: VecDeque::new(),
            wanted,
            start: filter.start_time,
            end: filter.end_time,
            bytes_read: 0,
            bytes_total,
        }
    }

    /// Bytes of the blocks (chunks) read so far, for progress bars.
    pub fn bytes_read(&self) -> u64 {
        self.bytes_read
    }

    /// Chunks (blocks) held in memory right now: the ones whose time ranges overlap the read
    /// position. This is what bounds the iterator's memory.
    pub fn chunks_in_memory(&self) -> usize {
        self.slots.iter().filter(|s| s.is_some()).count()
    }

    /// Bytes of all blocks this iterator will read, for progress bars.
    pub fn bytes_total(&self) -> u64 {
        self.bytes_total
    }

    fn load(&mut self, fi: usize, bi: usize) -> Result<Option<Loaded>> {
        let f = &self.inner.files[fi];
        let path = &f.summary.path;
        let b = &f.blocks[bi];
        self.bytes_read += block_bytes(b);
        let Some(file) = f.file.as_ref() else {
            return Ok(None);
        };
        let mut schemas = BTreeMap::new();
        let mut channels = BTreeMap::new();
        let (data, mut entries) = match &b.kind {
            BlockKind::Chunk { header, record_len } => {
                if header
                    .records_at
                    .saturating_add(header.records_len)
                    .saturating_add(9)
                    > *record_len
                {
                    return Err(BagError::Corrupt {
                        path: path.clone(),
                        offset: b.offset,
                        problem: "chunk record length disagrees with its header".into(),
                    });
                }
                let mut buf = vec![0u8; header.records_len as usize];
                file.read_exact_at(&mut buf, b.offset + 9 + header.records_at)
                    .map_err(|e| {
                        BagError::io(path, format!("read chunk at byte {}", b.offset), e)
                    })?;
                let raw = decompress(path, b.offset, header, &buf)?;
                let entries =
                    parse_chunk_records(path, b.offset, &raw, &mut schemas, &mut channels)?;
                (Bytes::from(raw), entries)
            }
            BlockKind::Salvaged { data } => {
                let entries =
                    parse_chunk_records(path, b.offset, data, &mut schemas, &mut channels)?;
                (data.clone(), entries)
            }
            BlockKind::Loose { end_offset } => {
                let mut buf = vec![0u8; (end_offset - b.offset) as usize];
                file.read_exact_at(&mut buf, b.offset)
                    .map_err(|e| BagError::io(path, format!("read at byte {}", b.offset), e))?;
                let entries =
                    parse_chunk_records(path, b.offset, &buf, &mut schemas, &mut channels)?;
                (Bytes::from(buf), entries)
            }
        };
        let wanted = self.wanted.as_ref().map(|w| &w[fi]);
        entries.retain(|e| {
            wanted.is_none_or(|w| w.contains(&e.channel))
                && self.start.is_none_or(|s| e.log_time >= s)
                && self.end.is_none_or(|x| e.log_time <= x)
        });
        entries.sort_by_key(|e| (e.log_time, e.start));
        Ok(Some(Loaded {
            file: fi,
            data,
            entries,
            pos: 0,
        }))
    }

    fn push_slot(&mut self, l: Loaded, order: usize) {
        if l.entries.is_empty() {
            return;
        }
        let key = (l.entries[0].log_time, l.file, order, 0);
        let slot = match self.free.pop() {
            Some(s) => {
                self.slots[s] = Some(l);
                s
            }
            None => {
                self.slots.push(Some(l));
                self.slots.len() - 1
            }
        };
        self.heap.push(Reverse((key.0, key.1, key.2, slot)));
    }
}

impl Iterator for MessageIter {
    type Item = Result<BagMessage>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(e) = self.pending_err.pop_front() {
                return Some(Err(e));
            }
            let top = self.heap.peek().map(|Reverse(k)| k.0);
            if self.next_event < self.events.len() {
                let (k, _) = &self.events[self.next_event];
                let open = match top {
                    None => true,
                    Some(t) => (k.0, k.1) <= (t, 0) || (k.1 == 1 && k.0 < t),
                };
                if open {
                    let i = self.next_event;
                    self.next_event += 1;
                    match self.events[i].1 {
                        Event::Block { file, block } => match self.load(file, block) {
                            Ok(Some(l)) => self.push_slot(l, i),
                            Ok(None) => {}
                            Err(e) => self.pending_err.push_back(e),
                        },
                        Event::Damage { file, damage } => {
                            let e = &self.inner.files[file].damage[damage].1;
                            self.pending_err.push_back(clone_err(e));
                        }
                    }
                    continue;
                }
            }
            let Reverse((_, _, order, slot)) = self.heap.pop()?;
            let Some(l) = self.slots[slot].as_mut() else {
                continue;
            };
            let e = l.entries[l.pos];
            l.pos += 1;
            let file = l.file;
            let data = l.data.slice(e.start..e.end);
            if l.pos < l.entries.len() {
                let nt = l.entries[l.pos].log_time;
                self.heap.push(Reverse((nt, file, order, slot)));
            } else {
                self.slots[slot] = None;
                self.free.push(slot);
            }
            let Some(&ti) = self.inner.chan_topic[file].get(&e.channel) else {
                tracing::warn!(
                    "{}: message on unknown channel {} skipped",
                    self.inner.files[file].summary.path.display(),
                    e.channel
                );
                continue;
            };
            return Some(Ok(BagMessage {
                topic: self.inner.topic_names[ti].clone(),
                topic_index: ti,
                log_time: e.log_time,
                publish_time: e.publish_time,
                sequence: e.sequence,
                data,
                file_index: file,
            }));
        }
    }
}

/// Errors hold `io::Error`s, which do not clone; damage is re-created for each stream.
pub(crate) fn clone_err(e: &BagError) -> BagError {
    match e {
        BagError::Truncated {
            path,
            offset,
            problem,
        } => BagError::Truncated {
            path: path.clone(),
            offset: *offset,
            problem: problem.clone(),
        },
        BagError::Corrupt {
            path,
            offset,
            problem,
        } => BagError::Corrupt {
            path: path.clone(),
            offset: *offset,
            problem: problem.clone(),
        },
        BagError::UnknownCompression {
            path,
            offset,
            compression,
        } => BagError::UnknownCompression {
            path: path.clone(),
            offset: *offset,
            compression: compression.clone(),
        },
        BagError::NotMcap { path, problem } => BagError::NotMcap {
            path: path.clone(),
            problem: problem.clone(),
        },
        other => BagError::Invalid {
            what: "bag".into(),
            problem: other.to_string(),
        },
    }
}
