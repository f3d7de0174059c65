//! The crash-safe rosbag2 bag writer.
//!
//! A bag directory `<dir>/` holds `<name>_0.mcap`, `<name>_1.mcap`, ... (`name` defaults to the
//! directory's file name, as rosbag2's `SequentialWriter::format_storage_uri`) and, once closed,
//! `metadata.yaml` (version 9). Each file is MCAP with profile `ros2`, as rosbag2's MCAP storage
//! plugin writes it: chunked records (768 KiB chunks by default), a message index after every
//! chunk, and a summary (schemas, channels, statistics, chunk indexes, metadata indexes, summary
//! offsets, summary CRC). The `rosbag2` metadata record (`serialized_metadata`) is written at
//! open, before each split, at the start of each new file and at close.
//!
//! Crash safety (beyond rosbag2): messages are gathered into a chunk in memory; the chunk is
//! written with one `write` of complete records when it is full **or** when its oldest message
//! has waited [`FLUSH_TRIGGER_FRACTION`] of `flush_interval`, and the file is `fdatasync`ed at
//! that flush (chunks written because they were full are synced once their oldest message has
//! waited as long, so a high rate costs one `fdatasync` per interval, not per chunk). So the file
//! on disk is always a valid MCAP prefix plus at most one torn record,
//! and a SIGKILL or power loss loses at most the last `flush_interval` of data;
//! [`crate::recover()`] (or just reading, see [`crate::BagReader`]) gets the rest back. The
//! flush deadline is checked on every [`BagWriter::write`] and by [`BagWriter::flush_if_due`],
//! which a caller with gaps between messages must call periodically (the recorder does so from
//! its timer; [`crate::ThreadedWriter`] does it itself).
//!
//! `metadata.yaml` is written at close and, replaced atomically, at every split (listing the
//! finished files with their final counts and the newly opened file with none), so a crash in a
//! long, split recording leaves the finished files listed for rosbag2 even before recovery.

use crate::error::{BagError, Result};
use crate::mcap::{
    self, ChannelRecord, ChunkIndex, MessageHeader, MetadataIndex, MetadataRecord, SchemaRecord,
    Statistics,
};
use crate::metadata::{
    BagMetadata, FileInformation, NO_START_TIME, TopicInformation, TopicMetadata,
};
use crate::qos::{QosProfile, serialize_offered_qos_profiles};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::fs::{self, File, OpenOptions};
use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// rosbag2's MCAP plugin default chunk size: 768 KiB (mcap `McapWriterOptions::chunkSize`,
/// unchanged by rosbag2_storage_mcap), bytes.
pub const DEFAULT_CHUNK_SIZE: u64 = 768 * 1024;
/// Chunk size of rosbag2's `zstd_small` preset: 4 MiB (mcap_storage.cpp `SetOptionsForPreset`), bytes.
pub const ZSTD_SMALL_CHUNK_SIZE: u64 = 4 * 1024 * 1024;
/// zstd level of libmcap's `CompressionLevel::Default` (1), what rosbag2 uses for
/// `compression: Zstd` in a storage config.
pub const ZSTD_DEFAULT_LEVEL: i32 = 1;
/// zstd level of rosbag2's `zstd_fast` preset (`CompressionLevel::Fastest` = -5 in libmcap).
pub const ZSTD_FAST_LEVEL: i32 = -5;
/// zstd level of rosbag2's `zstd_small` preset (`CompressionLevel::Slowest` = 19 in libmcap).
pub const ZSTD_SMALL_LEVEL: i32 = 19;
/// Default flush interval: 1 s (issue 5: "at most the last --flush-interval (default 1 s) of
/// data is lost").
pub const DEFAULT_FLUSH_INTERVAL: Duration = Duration::from_secs(1);
/// A pending chunk is written once its oldest message has waited this fraction of
/// `flush_interval`, leaving the rest as headroom for compressing, writing and syncing it
/// before the interval is over (our choice; a 1 s interval flushes after 0.8 s).
pub const FLUSH_TRIGGER_FRACTION: f64 = 0.8;
/// Smallest `max_bag_size` accepted: 1024 bytes, rosbag2's MCAP plugin
/// `get_minimum_split_file_size()`.
pub const MIN_SPLIT_SIZE: u64 = 1024;
/// If the disk is full, messages are still accepted into memory until the pending data reaches
/// this many chunks; past that `write` refuses new messages with [`BagError::DiskFull`]
/// (bounds memory while nothing can be written; our choice).
pub const MAX_PENDING_CHUNKS_ON_ERROR: u64 = 8;

/// Chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Compression {
    /// No compression (rosbag2's MCAP default).
    None,
    /// zstd at the given level.
    Zstd {
        /// zstd level (-5 = rosbag2 `zstd_fast`, 1 = libmcap default, 19 = `zstd_small`).
        level: i32,
    },
    /// LZ4 frame.
    Lz4,
}

impl Compression {
    /// The MCAP `compression` string.
    pub fn as_mcap_str(&self) -> &'static str {
        match self {
            Compression::None => "",
            Compression::Zstd { .. } => "zstd",
            Compression::Lz4 => "lz4",
        }
    }
}

/// Schema of a topic's type as stored in MCAP.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Schema {
    /// `ros2msg`, `ros2idl`, or empty when no definition was found (as rosbag2 writes it).
    pub encoding: String,
    /// The full definition text (root .msg plus dependencies, see [`crate::definitions`]).
    pub text: String,
}

impl Schema {
    /// The empty schema rosbag2 writes when it finds no definition.
    pub fn empty() -> Schema {
        Schema {
            encoding: String::new(),
            text: String::new(),
        }
    }
    /// A `ros2msg` schema.
    pub fn ros2msg(text: impl Into<String>) -> Schema {
        Schema {
            encoding: "ros2msg".into(),
            text: text.into(),
        }
    }
}

/// A topic to record.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TopicInfo {
    /// Topic name, e.g. `/imu/data`.
    pub name: String,
    /// Type name, e.g. `sensor_msgs/msg/Imu`.
    pub type_name: String,
    /// Serialization format, `cdr`.
    pub serialization_format: String,
    /// QoS profiles the publishers offered.
    pub offered_qos_profiles: Vec<QosProfile>,
    /// REP-2011 type hash `RIHS01_<hex>`, or empty.
    pub type_description_hash: String,
    /// The schema; `None` writes rosbag2's empty schema.
    pub schema: Option<Schema>,
}

impl TopicInfo {
    /// A CDR topic with the given type and schema, no QoS and no hash.
    pub fn new(
        name: impl Into<String>,
        type_name: impl Into<String>,
        schema: Option<Schema>,
    ) -> TopicInfo {
        TopicInfo {
            name: name.into(),
            type_name: type_name.into(),
            serialization_format: "cdr".into(),
            offered_qos_profiles: Vec::new(),
            type_description_hash: String::new(),
            schema,
        }
    }
    pub(crate) fn to_metadata(&self) -> TopicMetadata {
        TopicMetadata {
            name: self.name.clone(),
            type_name: self.type_name.clone(),
            serialization_format: self.serialization_format.clone(),
            offered_qos_profiles: self.offered_qos_profiles.clone(),
            type_description_hash: self.type_description_hash.clone(),
        }
    }
}

/// Writer options. Defaults are rosbag2's MCAP defaults plus our crash-safety settings.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct WriterOptions {
    /// File name stem (`<name>_N.mcap`); default: the directory's file name, as rosbag2.
    pub name: Option<String>,
    /// Chunk compression; default none, as rosbag2's MCAP plugin.
    pub compression: Compression,
    /// Chunk size threshold, bytes of uncompressed records; default [`DEFAULT_CHUNK_SIZE`].
    pub chunk_size: u64,
    /// Write chunk CRCs. rosbag2 sets `noChunkCRC` (CRC 0); we default to on, so damage inside a
    /// chunk is detected (costs one CRC32 pass over the data, a few GB/s).
    pub chunk_crc: bool,
    /// Most data a crash may lose; default [`DEFAULT_FLUSH_INTERVAL`].
    pub flush_interval: Duration,
    /// `fdatasync` the file at every time-triggered flush (power-loss safety); default on.
    pub sync: bool,
    /// Split when a file reaches this size, bytes (rosbag2 `--max-bag-size`); `None`: no split.
    pub max_bag_size: Option<u64>,
    /// Split when a file spans more than this (rosbag2 `--max-bag-duration`); `None`: no split.
    pub max_bag_duration: Option<Duration>,
    /// `ros_distro` in the metadata; default `$ROS_DISTRO` (as rosbag2), else `jazzy`.
    pub ros_distro: String,
    /// `custom_data` in the metadata (`--custom-data`).
    pub custom_data: BTreeMap<String, String>,
    /// MCAP header `library` string.
    pub library: String,
}

impl Default for WriterOptions {
    fn default() -> Self {
        WriterOptions {
            name: None,
            compression: Compression::None,
            chunk_size: DEFAULT_CHUNK_SIZE,
            chunk_crc: true,
            flush_interval: DEFAULT_FLUSH_INTERVAL,
            sync: true,
            max_bag_size: None,
            max_bag_duration: None,
            // rosbag2 stores $ROS_DISTRO; we fall back to the distribution we target.
            ros_distro: std::env::var("ROS_DISTRO")
                .ok()
                .filter(|d| !d.is_empty())
                .unwrap_or_else(|| "jazzy".into()),
            custom_data: BTreeMap::new(),
            library: format!("morphwing_bag {}", env!("CARGO_PKG_VERSION")),
        }
    }
}

impl WriterOptions {
    /// rosbag2's `zstd_fast` preset: zstd level -5, default chunk size.
    pub fn zstd_fast() -> Self {
        WriterOptions {
            compression: Compression::Zstd {
                level: ZSTD_FAST_LEVEL,
            },
            ..Default::default()
        }
    }
    /// rosbag2's `zstd_small` preset: zstd level 19, 4 MiB chunks.
    pub fn zstd_small() -> Self {
        WriterOptions {
            compression: Compression::Zstd {
                level: ZSTD_SMALL_LEVEL,
            },
            chunk_size: ZSTD_SMALL_CHUNK_SIZE,
            ..Default::default()
        }
    }
}

/// I/O counters of a writer.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct WriterStats {
    /// Chunks written.
    pub chunks: u64,
    /// Bytes written to storage files.
    pub bytes: u64,
    /// `fdatasync` calls made at flushes.
    pub syncs: u64,
    /// Time spent in those calls, s.
    pub sync_seconds: f64,
}

impl WriterStats {
    fn add(&mut self, o: &WriterStats) {
        self.chunks += o.chunks;
        self.bytes += o.bytes;
        self.syncs += o.syncs;
        self.sync_seconds += o.sync_seconds;
    }
}

/// What a closed bag holds.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BagSummary {
    /// The bag directory.
    pub dir: PathBuf,
    /// The storage files, in order.
    pub files: Vec<PathBuf>,
    /// Total size of the storage files, bytes.
    pub bytes: u64,
    /// The metadata written to `metadata.yaml`.
    pub metadata: BagMetadata,
    /// I/O counters.
    pub io: WriterStats,
}

struct TopicState {
    info: TopicInfo,
    count: u64,
}

/// The chunk being gathered.
#[derive(Default)]
struct PendingChunk {
    records: Vec<u8>,
    start: u64,
    end: u64,
    messages: u64,
    index: BTreeMap<u16, Vec<(u64, u64)>>,
    oldest: Option<Instant>,
}

/// Append complete records (`parts`, in order) with vectored writes; on failure cut the file
/// back to the last complete record so that it stays a valid MCAP prefix.
fn append_parts(
    file: &mut File,
    path: &Path,
    written: &mut u64,
    unsynced: &mut bool,
    parts: &[&[u8]],
) -> Result<()> {
    let total: usize = parts.iter().map(|p| p.len()).sum();
    let mut done = 0usize;
    while done < total {
        // Slices of what is left.
        let mut skip = done;
        let mut iov = Vec::with_capacity(parts.len());
        for p in parts {
            if skip >= p.len() {
                skip -= p.len();
                continue;
            }
            iov.push(std::io::IoSlice::new(&p[skip..]));
            skip = 0;
        }
        match file.write_vectored(&iov) {
            Ok(0) => {
                let e = std::io::Error::new(std::io::ErrorKind::WriteZero, "write returned 0");
                let _ = file.set_len(*written);
                let _ = file.seek(SeekFrom::Start(*written));
                return Err(BagError::io_at(
                    path,
                    format!("write at byte {}", *written),
                    *written,
                    e,
                ));
            }
            Ok(n) => done += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => {
                let _ = file.set_len(*written);
                let _ = file.seek(SeekFrom::Start(*written));
                return Err(BagError::io_at(
                    path,
                    format!("write at byte {}", *written + done as u64),
                    *written,
                    e,
                ));
            }
        }
    }
    *written += total as u64;
    *unsynced = true;
    Ok(())
}

/// One MCAP file being written.
struct FileWriter {
    path: PathBuf,
    file: File,
    /// Bytes on disk, all complete records.
    written: u64,
    chunk: PendingChunk,
    schemas: Vec<SchemaRecord>,
    channels: Vec<ChannelRecord>,
    schema_ids: HashMap<String, u16>,
    channel_ids: HashMap<String, u16>,
    stats: Statistics,
    chunk_indexes: Vec<ChunkIndex>,
    metadata_indexes: Vec<MetadataIndex>,
    compression: Compression,
    chunk_crc: bool,
    zstd: Option<zstd::bulk::Compressor<'static>>,
    scratch: Vec<u8>,
    out: Vec<u8>,
    unsynced: bool,
    /// When the oldest message written but not yet synced was handed to the writer.
    unsynced_oldest: Option<Instant>,
    io: WriterStats,
    start: u64,
    end: u64,
    messages: u64,
}

impl FileWriter {
    fn create(path: PathBuf, opts: &WriterOptions) -> Result<FileWriter> {
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
            .map_err(|e| BagError::io(&path, "create", e))?;
        let zstd = match opts.compression {
            Compression::Zstd { level } => Some(zstd::bulk::Compressor::new(level).map_err(
                |e| BagError::Invalid {
                    what: "zstd level".into(),
                    problem: e.to_string(),
                },
            )?),
            _ => None,
        };
        let mut w = FileWriter {
            path,
            file,
            written: 0,
            chunk: PendingChunk::default(),
            schemas: Vec::new(),
            channels: Vec::new(),
            schema_ids: HashMap::new(),
            channel_ids: HashMap::new(),
            stats: Statistics::default(),
            chunk_indexes: Vec::new(),
            metadata_indexes: Vec::new(),
            compression: opts.compression,
            chunk_crc: opts.chunk_crc,
            zstd,
            scratch: Vec::new(),
            out: Vec::new(),
            unsynced: false,
            unsynced_oldest: None,
            io: WriterStats::default(),
            start: u64::MAX,
            end: 0,
            messages: 0,
        };
        let mut buf = Vec::with_capacity(64);
        buf.extend_from_slice(mcap::MAGIC);
        mcap::put_header(
            &mut buf,
            &mcap::Header {
                profile: "ros2".into(),
                library: opts.library.clone(),
            },
        );
        w.append(&buf)?;
        Ok(w)
    }

    /// Append complete records; on failure cut the file back to the last complete record.
    fn append(&mut self, bytes: &[u8]) -> Result<()> {
        append_parts(
            &mut self.file,
            &self.path,
            &mut self.written,
            &mut self.unsynced,
            &[bytes],
        )?;
        self.unsynced_oldest.get_or_insert_with(Instant::now);
        Ok(())
    }

    fn sync(&mut self) -> Result<()> {
        if self.unsynced {
            let t = Instant::now();
            self.file
                .sync_data()
                .map_err(|e| BagError::io_at(&self.path, "fdatasync", self.written, e))?;
            self.unsynced = false;
            self.unsynced_oldest = None;
            self.io.syncs += 1;
            self.io.sync_seconds += t.elapsed().as_secs_f64();
        }
        Ok(())
    }

    fn pending_bytes(&self) -> u64 {
        self.chunk.records.len() as u64
    }

    fn add_topic(&mut self, t: &TopicInfo) -> Result<u16> {
        if let Some(id) = self.channel_ids.get(&t.name) {
            return Ok(*id);
        }
        let mut buf = Vec::new();
        let schema_id = match self.schema_ids.get(&t.type_name) {
            Some(id) => *id,
            None => {
                let id = self.schemas.len() as u16 + 1;
                let s = t.schema.clone().unwrap_or_else(Schema::empty);
                let rec = SchemaRecord {
                    id,
                    name: t.type_name.clone(),
                    encoding: s.encoding,
                    data: s.text.into_bytes(),
                };
                mcap::put_schema(&mut buf, &rec);
                self.schemas.push(rec);
                self.schema_ids.insert(t.type_name.clone(), id);
                id
            }
        };
        if self.channels.len() >= u16::MAX as usize {
            return Err(BagError::Invalid {
                what: "topic".into(),
                problem: "more than 65535 topics in one file".into(),
            });
        }
        let id = self.channels.len() as u16 + 1;
        let mut md = BTreeMap::new();
        md.insert(
            "offered_qos_profiles".to_string(),
            serialize_offered_qos_profiles(&t.offered_qos_profiles),
        );
        md.insert(
            "topic_type_hash".to_string(),
            t.type_description_hash.clone(),
        );
        let rec = ChannelRecord {
            id,
            schema_id,
            topic: t.name.clone(),
            message_encoding: t.serialization_format.clone(),
            metadata: md,
        };
        mcap::put_channel(&mut buf, &rec);
        // Schema and channel records go to the file at once, outside chunks, so a topic is on
        // disk before any of its messages.
        self.append(&buf)?;
        self.channels.push(rec);
        self.channel_ids.insert(t.name.clone(), id);
        self.stats.schema_count = self.schemas.len() as u16;
        self.stats.channel_count = self.channels.len() as u32;
        Ok(id)
    }

    fn add_message(&mut self, channel_id: u16, log_time: u64, publish_time: u64, data: &[u8]) {
        let c = &mut self.chunk;
        if c.messages == 0 {
            c.start = log_time;
            c.end = log_time;
        }
        if c.oldest.is_none() {
            c.oldest = Some(Instant::now());
        }
        c.start = c.start.min(log_time);
        c.end = c.end.max(log_time);
        let offset = c.records.len() as u64;
        mcap::put_message(
            &mut c.records,
            &MessageHeader {
                channel_id,
                sequence: 0,
                log_time,
                publish_time,
            },
            data,
        );
        c.index
            .entry(channel_id)
            .or_default()
            .push((log_time, offset));
        c.messages += 1;
        self.stats.message_count += 1;
        *self
            .stats
            .channel_message_counts
            .entry(channel_id)
            .or_insert(0) += 1;
        if self.messages == 0 {
            self.start = log_time;
            self.end = log_time;
        }
        self.start = self.start.min(log_time);
        self.end = self.end.max(log_time);
        self.messages += 1;
    }

    /// Write the pending chunk and its message indexes with one write.
    fn write_chunk(&mut self) -> Result<()> {
        if self.chunk.messages == 0 {
            return Ok(());
        }
        let raw = &self.chunk.records;
        let crc = if self.chunk_crc {
            crc32fast::hash(raw)
        } else {
            0
        };
        let compressed: &[u8] = match self.compression {
            Compression::None => raw,
            Compression::Zstd { .. } => {
                let z = self.zstd.as_mut().ok_or_else(|| BagError::Invalid {
                    what: "zstd".into(),
                    problem: "no compressor".into(),
                })?;
                self.scratch.clear();
                self.scratch
                    .reserve(zstd::zstd_safe::compress_bound(raw.len()));
                z.compress_to_buffer(raw, &mut self.scratch)
                    .map_err(|e| BagError::Invalid {
                        what: "zstd compression".into(),
                        problem: e.to_string(),
                    })?;
                &self.scratch
            }
            Compression::Lz4 => {
                self.scratch.clear();
                let mut enc = lz4::EncoderBuilder::new()
                    .level(0)
                    .build(&mut self.scratch)
                    .map_err(|e| BagError::Invalid {
                        what: "lz4 compression".into(),
                        problem: e.to_string(),
                    })?;
                enc.write_all(raw).map_err(|e| BagError::Invalid {
                    what: "lz4 compression".into(),
                    problem: e.to_string(),
                })?;
                let (_, r) = enc.finish();
                r.map_err(|e| BagError::Invalid {
                    what: "lz4 compression".into(),
                    problem: e.to_string(),
                })?;
                &self.scratch
            }
        };
        let comp = self.compression.as_mcap_str();
        let chunk_start = self.written;
        // Chunk record prefix and fixed fields, then the records, then the message indexes:
        // written with one vectored write, without copying the records again.
        let mut head = Vec::with_capacity(64);
        {
            use mcap::Enc;
            let content_len = 8 + 8 + 8 + 4 + 4 + comp.len() as u64 + 8 + compressed.len() as u64;
            head.put_u8(mcap::op::CHUNK);
            head.put_u64(content_len);
            head.put_u64(self.chunk.start);
            head.put_u64(self.chunk.end);
            head.put_u64(raw.len() as u64);
            head.put_u32(crc);
            head.put_str(comp);
            head.put_u64(compressed.len() as u64);
        }
        let chunk_length = head.len() as u64 + compressed.len() as u64;
        let tail = &mut self.out;
        tail.clear();
        let mut offsets = BTreeMap::new();
        for (ch, entries) in &self.chunk.index {
            offsets.insert(*ch, chunk_start + chunk_length + tail.len() as u64);
            mcap::put_message_index(tail, *ch, entries);
        }
        let ci = ChunkIndex {
            message_start_time: self.chunk.start,
            message_end_time: self.chunk.end,
            chunk_start_offset: chunk_start,
            chunk_length,
            message_index_offsets: offsets,
            message_index_length: tail.len() as u64,
            compression: comp.to_string(),
            compressed_size: compressed.len() as u64,
            uncompressed_size: raw.len() as u64,
        };
        append_parts(
            &mut self.file,
            &self.path,
            &mut self.written,
            &mut self.unsynced,
            &[&head, compressed, tail],
        )?;
        let oldest = self.chunk.oldest.unwrap_or_else(Instant::now);
        self.unsynced_oldest = Some(self.unsynced_oldest.map_or(oldest, |t| t.min(oldest)));
        self.chunk_indexes.push(ci);
        self.stats.chunk_count += 1;
        self.io.chunks += 1;
        let mut records = std::mem::take(&mut self.chunk.records);
        records.clear();
        self.chunk = PendingChunk {
            records,
            ..PendingChunk::default()
        };
        Ok(())
    }

    fn write_metadata(&mut self, md: &BagMetadata) -> Result<()> {
        self.write_chunk()?;
        let rec = MetadataRecord {
            name: "rosbag2".into(),
            metadata: [("serialized_metadata".to_string(), md.to_serialized())]
                .into_iter()
                .collect(),
        };
        let mut buf = Vec::new();
        mcap::put_metadata(&mut buf, &rec);
        let offset = self.written;
        self.append(&buf)?;
        self.metadata_indexes.push(MetadataIndex {
            offset,
            length: buf.len() as u64,
            name: rec.name,
        });
        self.stats.metadata_count += 1;
        Ok(())
    }

    /// Write data end, summary and footer, sync and close.
    fn finish(mut self, md: &BagMetadata) -> Result<u64> {
        self.write_metadata(md)?;
        if self.stats.message_count > 0 {
            self.stats.message_start_time = self.start;
            self.stats.message_end_time = self.end;
        }
        let b = mcap::build_tail(
            self.written,
            &mcap::SummaryParts {
                schemas: &self.schemas,
                channels: &self.channels,
                stats: &self.stats,
                chunk_indexes: &self.chunk_indexes,
                metadata_indexes: &self.metadata_indexes,
            },
        );
        self.append(&b)?;
        self.file
            .sync_all()
            .map_err(|e| BagError::io_at(&self.path, "fsync", self.written, e))?;
        Ok(self.written)
    }

    fn file_info(&self, rel: &str) -> FileInformation {
        FileInformation {
            path: rel.to_string(),
            starting_time_ns: if self.messages == 0 {
                NO_START_TIME
            } else {
                self.start as i64
            },
            duration_ns: if self.messages == 0 {
                0
            } else {
                (self.end - self.start) as i64
            },
            message_count: self.messages,
        }
    }
}

/// Writes a rosbag2 bag directory. See the module documentation for the format and the crash
/// guarantees. Not thread-safe by itself; see [`crate::ThreadedWriter`] for a writer thread.
pub struct BagWriter {
    dir: PathBuf,
    name: String,
    opts: WriterOptions,
    file: Option<FileWriter>,
    done_files: Vec<FileInformation>,
    done_bytes: u64,
    topics: Vec<TopicState>,
    topic_ids: HashMap<String, usize>,
    start: u64,
    end: u64,
    messages: u64,
    closed: bool,
    io_done: WriterStats,
}

fn sync_dir(dir: &Path) {
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}

impl BagWriter {
    /// Create the bag directory `dir` (it may exist only if empty, where rosbag2 refuses any
    /// existing directory) and open `<name>_0.mcap`.
    pub fn create(dir: impl AsRef<Path>, opts: WriterOptions) -> Result<BagWriter> {
        let dir = dir.as_ref().to_path_buf();
        if let Some(max) = opts.max_bag_size
            && max < MIN_SPLIT_SIZE
        {
            return Err(BagError::Invalid {
                what: "max_bag_size".into(),
                problem: format!(
                    "{max} bytes is below the minimum split size of {MIN_SPLIT_SIZE} bytes"
                ),
            });
        }
        if opts.chunk_size == 0 {
            return Err(BagError::Invalid {
                what: "chunk_size".into(),
                problem: "must be > 0".into(),
            });
        }
        if opts.flush_interval.is_zero() {
            return Err(BagError::Invalid {
                what: "flush_interval".into(),
                problem: "must be > 0".into(),
            });
        }
        if dir.exists() {
            let mut it = fs::read_dir(&dir).map_err(|e| BagError::io(&dir, "read directory", e))?;
            if it.next().is_some() {
                return Err(BagError::Invalid {
                    what: "bag directory".into(),
                    problem: format!(
                        "{} already exists and is not empty; can't overwrite an existing bag",
                        dir.display()
                    ),
                });
            }
        } else {
            fs::create_dir_all(&dir).map_err(|e| BagError::io(&dir, "create directory", e))?;
        }
        let name = match &opts.name {
            Some(n) => n.clone(),
            None => dir
                .canonicalize()
                .ok()
                .and_then(|p| p.file_name().map(|s| s.to_string_lossy().into_owned()))
                .unwrap_or_else(|| "bag".into()),
        };
        let mut w = BagWriter {
            dir,
            name,
            opts,
            file: None,
            done_files: Vec::new(),
            done_bytes: 0,
            topics: Vec::new(),
            topic_ids: HashMap::new(),
            start: 0,
            end: 0,
            messages: 0,
            closed: false,
            io_done: WriterStats::default(),
        };
        w.open_file()?;
        Ok(w)
    }

    /// The bag directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The file currently written.
    pub fn current_file(&self) -> Option<&Path> {
        self.file.as_ref().map(|f| f.path.as_path())
    }

    fn rel_name(&self, i: usize) -> String {
        format!("{}_{}.mcap", self.name, i)
    }

    fn open_file(&mut self) -> Result<()> {
        let idx = self.done_files.len();
        let path = self.dir.join(self.rel_name(idx));
        let mut f = FileWriter::create(path, &self.opts)?;
        sync_dir(&self.dir);
        let md = self.metadata_with_current(Some(&f));
        f.write_metadata(&md)?;
        for t in &self.topics {
            f.add_topic(&t.info)?;
        }
        if self.opts.sync {
            f.sync()?;
        }
        self.file = Some(f);
        Ok(())
    }

    /// The bag metadata as of now (the current file included with its counts so far).
    pub fn metadata(&self) -> BagMetadata {
        self.metadata_with_current(self.file.as_ref())
    }

    fn metadata_with_current(&self, cur: Option<&FileWriter>) -> BagMetadata {
        let mut files = self.done_files.clone();
        if let Some(f) = cur {
            files.push(f.file_info(&self.rel_name(self.done_files.len())));
        }
        BagMetadata {
            relative_file_paths: files.iter().map(|f| f.path.clone()).collect(),
            files,
            duration_ns: if self.messages == 0 {
                0
            } else {
                (self.end - self.start) as i64
            },
            starting_time_ns: if self.messages == 0 {
                NO_START_TIME
            } else {
                self.start as i64
            },
            message_count: self.messages,
            topics_with_message_count: self
                .topics
                .iter()
                .map(|t| TopicInformation {
                    topic_metadata: t.info.to_metadata(),
                    message_count: t.count,
                })
                .collect(),
            custom_data: self.opts.custom_data.clone(),
            ros_distro: self.opts.ros_distro.clone(),
            ..BagMetadata::default()
        }
    }

    fn file_mut(&mut self) -> Result<&mut FileWriter> {
        let dir = self.dir.clone();
        self.file.as_mut().ok_or(BagError::Closed(dir))
    }

    /// Add a topic (topics may be added at any time; adding one again is a no-op). Its schema and
    /// channel records are written to the file at once.
    pub fn add_topic(&mut self, topic: TopicInfo) -> Result<()> {
        if self.topic_ids.contains_key(&topic.name) {
            return Ok(());
        }
        if topic.name.is_empty() {
            return Err(BagError::Invalid {
                what: "topic name".into(),
                problem: "empty".into(),
            });
        }
        self.file_mut()?.add_topic(&topic)?;
        self.topic_ids.insert(topic.name.clone(), self.topics.len());
        self.topics.push(TopicState {
            info: topic,
            count: 0,
        });
        Ok(())
    }

    /// Whether a topic was added.
    pub fn has_topic(&self, name: &str) -> bool {
        self.topic_ids.contains_key(name)
    }

    /// Write one message: `log_time_ns` = receive time, `publish_time_ns` = the sample's source
    /// time, both ns since the Unix epoch; `data` = the serialized (CDR) message.
    ///
    /// On an I/O error (e.g. [`BagError::DiskFull`]) the message is still kept (unless the
    /// in-memory backlog is already [`MAX_PENDING_CHUNKS_ON_ERROR`] chunks, then it is refused)
    /// and written by the next successful flush; the file stays a valid, recoverable prefix.
    pub fn write(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        publish_time_ns: u64,
        data: &[u8],
    ) -> Result<()> {
        let Some(&ti) = self.topic_ids.get(topic) else {
            return Err(BagError::UnknownTopic(topic.to_string()));
        };
        if self.closed {
            return Err(BagError::Closed(self.dir.clone()));
        }
        self.maybe_split(log_time_ns)?;
        let chunk_size = self.opts.chunk_size;
        let f = self.file_mut()?;
        if f.pending_bytes() >= chunk_size.saturating_mul(MAX_PENDING_CHUNKS_ON_ERROR) {
            // Backlog after earlier write failures: try once more, refuse the message if it fails.
            f.write_chunk()?;
        }
        let ch = match f.channel_ids.get(topic) {
            Some(c) => *c,
            None => return Err(BagError::UnknownTopic(topic.to_string())),
        };
        f.add_message(ch, log_time_ns, publish_time_ns, data);
        if self.messages == 0 {
            self.start = log_time_ns;
            self.end = log_time_ns;
        }
        self.start = self.start.min(log_time_ns);
        self.end = self.end.max(log_time_ns);
        self.messages += 1;
        self.topics[ti].count += 1;
        let f = self.file_mut()?;
        if f.pending_bytes() >= chunk_size {
            f.write_chunk()?;
        }
        self.flush_if_due()
    }

    fn maybe_split(&mut self, log_time: u64) -> Result<()> {
        let Some(f) = self.file.as_ref() else {
            return Ok(());
        };
        if f.messages == 0 {
            return Ok(());
        }
        let by_size = self
            .opts
            .max_bag_size
            .is_some_and(|m| f.written + f.pending_bytes() >= m);
        let by_time = self
            .opts
            .max_bag_duration
            .is_some_and(|d| log_time.saturating_sub(f.start) as u128 > d.as_nanos());
        if by_size || by_time {
            self.split()?;
        }
        Ok(())
    }

    /// I/O counters so far (bytes of finished files count up to their summary).
    pub fn stats(&self) -> WriterStats {
        let mut s = self.io_done;
        if let Some(f) = &self.file {
            let mut io = f.io;
            io.bytes = f.written;
            s.add(&io);
        }
        s
    }

    /// How long the oldest message not yet written to the file has waited.
    pub fn pending_age(&self) -> Option<Duration> {
        self.file
            .as_ref()
            .and_then(|f| f.chunk.oldest.map(|t| t.elapsed()))
    }

    /// Flush if the oldest pending message has waited [`FLUSH_TRIGGER_FRACTION`] of the flush
    /// interval. Call this periodically (e.g. every tenth of the interval) when messages may
    /// pause.
    ///
    /// Chunks that filled up were written at once but not synced; they are synced here once
    /// their oldest message has waited as long, so power loss too loses at most the interval.
    pub fn flush_if_due(&mut self) -> Result<()> {
        let trigger = self.opts.flush_interval.mul_f64(FLUSH_TRIGGER_FRACTION);
        if self.pending_age().is_some_and(|a| a >= trigger) {
            self.flush()?;
        } else if self.opts.sync
            && let Some(f) = self.file.as_mut()
            && f.unsynced_oldest.is_some_and(|t| t.elapsed() >= trigger)
        {
            f.sync()?;
        }
        Ok(())
    }

    /// Write the pending chunk and sync the file (if `sync` is on).
    pub fn flush(&mut self) -> Result<()> {
        let sync = self.opts.sync;
        let f = self.file_mut()?;
        f.write_chunk()?;
        if sync {
            f.sync()?;
        }
        Ok(())
    }

    fn write_metadata_yaml(&self, md: &BagMetadata) -> Result<()> {
        let path = self.dir.join("metadata.yaml");
        let tmp = self.dir.join(".metadata.yaml.tmp");
        let text = md.to_metadata_yaml();
        (|| -> std::io::Result<()> {
            let mut f = File::create(&tmp)?;
            f.write_all(text.as_bytes())?;
            f.sync_all()?;
            fs::rename(&tmp, &path)
        })()
        .map_err(|e| BagError::io_at(&path, "write", 0, e))?;
        sync_dir(&self.dir);
        Ok(())
    }

    /// Finish the current file and continue in the next (`<name>_<N+1>.mcap`).
    pub fn split(&mut self) -> Result<()> {
        let Some(f) = self.file.take() else {
            return Err(BagError::Closed(self.dir.clone()));
        };
        let rel = self.rel_name(self.done_files.len());
        let info = f.file_info(&rel);
        let md = self.metadata_with_current(Some(&f));
        let mut io = f.io;
        io.bytes = f.written;
        self.io_done.add(&io);
        let bytes = match f.finish(&md) {
            Ok(b) => b,
            Err(e) => {
                self.closed = true;
                return Err(e);
            }
        };
        self.done_bytes += bytes;
        self.done_files.push(info);
        self.open_file()?;
        let md = self.metadata();
        self.write_metadata_yaml(&md)?;
        Ok(())
    }

    /// Finish the bag: last chunk, final `rosbag2` metadata record, summary, footer, and
    /// `metadata.yaml`.
    pub fn close(mut self) -> Result<BagSummary> {
        self.close_inner()
    }

    fn close_inner(&mut self) -> Result<BagSummary> {
        if self.closed {
            return Err(BagError::Closed(self.dir.clone()));
        }
        self.closed = true;
        let Some(f) = self.file.take() else {
            return Err(BagError::Closed(self.dir.clone()));
        };
        let rel = self.rel_name(self.done_files.len());
        let info = f.file_info(&rel);
        let md = self.metadata_with_current(Some(&f));
        let mut io = f.io;
        io.bytes = f.written;
        self.io_done.add(&io);
        let bytes = f.finish(&md)?;
        self.done_bytes += bytes;
        self.done_files.push(info);
        let md = self.metadata_with_current(None);
        self.write_metadata_yaml(&md)?;
        Ok(BagSummary {
            dir: self.dir.clone(),
            files: md
                .relative_file_paths
                .iter()
                .map(|p| self.dir.join(p))
                .collect(),
            bytes: self.done_bytes,
            metadata: md,
            io: self.io_done,
        })
    }
}

impl Drop for BagWriter {
    fn drop(&mut self) {
        if !self.closed
            && let Err(e) = self.close_inner()
        {
            tracing::error!("closing bag {} on drop failed: {e}", self.dir.display());
        }
    }
}
