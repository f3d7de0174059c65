//! Recovery of crashed or damaged bags: rebuild fully indexed MCAP files (message indexes, chunk
//! indexes, statistics, summary, footer) and `metadata.yaml` from what is on disk.
//!
//! Per file:
//! - intact footer and summary: left alone;
//! - a valid prefix followed by a torn record or simply no summary (a killed recorder, power
//!   loss, a full disk): finalized **in place** — the torn tail is cut off (the complete records of
//!   a chunk cut short are kept, as a new chunk), the message indexes
//!   of the last chunk are regenerated if they were lost, and a `rosbag2` metadata record, data
//!   end, summary and footer are appended (the file is read once to check every chunk; what is
//!   written is proportional to the summary);
//! - damage in the middle (a chunk failing its CRC or decompression, garbage between records):
//!   rewritten to a new file holding every valid chunk (message indexes regenerated), and the
//!   original kept beside it as `<file>.damaged`.
//!
//! Then `metadata.yaml` (version 9) is written from the recovered files, keeping `custom_data` and
//! `ros_distro` from the old `metadata.yaml` or the last `rosbag2` record.

use crate::error::{BagError, Result};
use crate::mcap::{self, ChunkIndex, MetadataIndex, MetadataRecord, Statistics};
use crate::metadata::{
    BagMetadata, FileInformation, NO_START_TIME, TopicInformation, TopicMetadata,
};
use crate::qos;
use crate::reader::{
    Block, BlockKind, FileIndex, ReadOptions, decompress, index_file, index_file_mode,
    parse_chunk_records,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fs::{self, File, OpenOptions};
use std::io::{Seek, SeekFrom, Write};
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

/// What was done to one file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum RecoveryAction {
    /// Footer and summary were intact; nothing changed.
    Intact,
    /// Torn tail cut off (if any) and summary appended in place.
    Finalized,
    /// Rewritten without its damaged parts; the original is kept as `<file>.damaged`.
    Rewritten,
    /// Nothing readable (e.g. killed before its header was written); left alone and not listed in
    /// `metadata.yaml`.
    Unreadable,
}

/// Data that could not be kept.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Dropped {
    /// Offset of the damage, bytes.
    pub offset: u64,
    /// What it was.
    pub reason: String,
}

/// Recovery of one file.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FileRecovery {
    /// The file.
    pub path: PathBuf,
    /// What was done.
    pub action: RecoveryAction,
    /// Messages in the recovered file.
    pub messages: u64,
    /// Size before recovery, bytes.
    pub size_before: u64,
    /// Size after recovery, bytes.
    pub size_after: u64,
    /// Bytes of the original whose data is not in the recovered file (torn tail, damaged chunks,
    /// garbage; the old summary when it was rebuilt; salvaged records count as kept), bytes.
    pub bytes_dropped: u64,
    /// Each damage found.
    pub dropped: Vec<Dropped>,
    /// Where the original was kept (rewritten files).
    pub backup: Option<PathBuf>,
}

/// What [`recover`] did.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RecoveryReport {
    /// The bag directory (or the file's directory).
    pub dir: PathBuf,
    /// Per file, in bag order.
    pub files: Vec<FileRecovery>,
    /// The metadata written to `metadata.yaml` (None when recovering a single file).
    pub metadata: Option<BagMetadata>,
    /// Messages in the recovered bag.
    pub messages: u64,
}

impl RecoveryReport {
    /// Whether anything was changed.
    pub fn changed(&self) -> bool {
        self.files.iter().any(|f| {
            matches!(
                f.action,
                RecoveryAction::Finalized | RecoveryAction::Rewritten
            )
        })
    }
}

fn storage_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut listed = Vec::new();
    let myaml = dir.join("metadata.yaml");
    if let Ok(t) = fs::read_to_string(&myaml)
        && let Ok(md) = BagMetadata::from_metadata_yaml(&t)
    {
        for p in md.relative_file_paths {
            let p = dir.join(
                Path::new(&p)
                    .file_name()
                    .map(PathBuf::from)
                    .unwrap_or_default(),
            );
            if p.is_file() && !listed.contains(&p) {
                listed.push(p);
            }
        }
    }
    let mut others: Vec<PathBuf> = fs::read_dir(dir)
        .map_err(|e| BagError::io(dir, "read directory", e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_file() && p.extension().is_some_and(|x| x == "mcap") && !listed.contains(p)
        })
        .collect();
    others.sort_by_key(|p| {
        crate::reader::natural_key(
            &p.file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
        )
    });
    listed.extend(others);
    Ok(listed)
}

/// Recover a bag directory (or a single `.mcap` file). Safe to run on an intact bag (it then only
/// rewrites `metadata.yaml`).
pub fn recover(path: impl AsRef<Path>) -> Result<RecoveryReport> {
    recover_with(path, &ReadOptions::default())
}

/// [`recover`] with progress reporting while files are scanned.
pub fn recover_with(path: impl AsRef<Path>, opts: &ReadOptions) -> Result<RecoveryReport> {
    let path = path.as_ref();
    let meta = fs::metadata(path).map_err(|e| BagError::io(path, "open", e))?;
    let (dir, paths, is_dir) = if meta.is_dir() {
        (path.to_path_buf(), storage_files(path)?, true)
    } else {
        (
            path.parent().map(Path::to_path_buf).unwrap_or_default(),
            vec![path.to_path_buf()],
            false,
        )
    };
    if paths.is_empty() {
        return Err(BagError::Invalid {
            what: "bag".into(),
            problem: format!("{} holds no .mcap storage files", path.display()),
        });
    }
    let old_md = fs::read_to_string(dir.join("metadata.yaml"))
        .ok()
        .and_then(|t| BagMetadata::from_metadata_yaml(&t).ok());

    // Phase 1: index everything.
    let mut indexes: Vec<(PathBuf, Option<FileIndex>, Option<String>)> = Vec::new();
    for p in &paths {
        match index_file(p, opts) {
            Ok(ix) if ix.summary.indexed && !chunks_ok(p, &ix) => {
                // The summary is intact but a chunk is damaged: index by a full scan.
                match index_file_mode(p, opts, true) {
                    Ok(mut ix) => {
                        // A scan of a file with a footer stops at its data end, cleanly.
                        ix.resynced = true;
                        indexes.push((p.clone(), Some(ix), None))
                    }
                    Err(e) => indexes.push((p.clone(), None, Some(e.to_string()))),
                }
            }
            Ok(ix) => indexes.push((p.clone(), Some(ix), None)),
            Err(e) => indexes.push((p.clone(), None, Some(e.to_string()))),
        }
    }
    if indexes.iter().all(|(_, ix, _)| ix.is_none()) {
        let why: Vec<String> = indexes
            .iter()
            .filter_map(|(p, _, e)| e.as_ref().map(|e| format!("{}: {e}", p.display())))
            .collect();
        return Err(BagError::Invalid {
            what: "bag".into(),
            problem: format!("nothing recoverable: {}", why.join("; ")),
        });
    }
    // Phase 2: the bag metadata from what is valid.
    let last_record = indexes
        .iter()
        .rev()
        .filter_map(|(_, ix, _)| ix.as_ref()?.rosbag2.as_ref())
        .find_map(|m| {
            m.metadata
                .get("serialized_metadata")
                .and_then(|s| BagMetadata::from_serialized(s).ok())
        });
    let base = old_md.clone().or(last_record).unwrap_or_default();
    let md = bag_metadata(&indexes, &base);

    // Phase 3: fix the files.
    let mut files = Vec::new();
    for (p, ix, err) in &indexes {
        let size_before = fs::metadata(p).map(|m| m.len()).unwrap_or(0);
        let Some(ix) = ix else {
            files.push(FileRecovery {
                path: p.clone(),
                action: RecoveryAction::Unreadable,
                messages: 0,
                size_before,
                size_after: size_before,
                bytes_dropped: size_before,
                dropped: vec![Dropped {
                    offset: 0,
                    reason: err.clone().unwrap_or_default(),
                }],
                backup: None,
            });
            continue;
        };
        let dropped: Vec<Dropped> = ix
            .damage
            .iter()
            .map(|(_, e)| Dropped {
                offset: e.offset().unwrap_or(0),
                reason: e.to_string(),
            })
            .collect();
        let messages = ix.summary.message_count;
        if ix.summary.indexed && ix.damage.is_empty() {
            files.push(FileRecovery {
                path: p.clone(),
                action: RecoveryAction::Intact,
                messages,
                size_before,
                size_after: size_before,
                bytes_dropped: 0,
                dropped,
                backup: None,
            });
            continue;
        }
        let torn_only = !ix.resynced
            && ix
                .damage
                .iter()
                .all(|(_, e)| matches!(e, BagError::Truncated { .. }));
        let chunks: Vec<&Block> = ix.blocks.iter().collect();
        let indexes_ok = chunks.iter().enumerate().all(|(i, b)| match &b.kind {
            BlockKind::Salvaged { .. } => true,
            BlockKind::Chunk { .. } => {
                i + 1 == chunks.len()
                    || (i + 2 == chunks.len()
                        && matches!(chunks[i + 1].kind, BlockKind::Salvaged { .. }))
                    || b.channels
                        .as_ref()
                        .is_some_and(|c| c.iter().eq(b.msg_index.keys()))
            }
            BlockKind::Loose { .. } => true,
        });
        let (action, size_after, backup) = if torn_only && indexes_ok {
            (
                RecoveryAction::Finalized,
                finalize_in_place(p, ix, &md)?,
                None,
            )
        } else {
            let (size, backup) = rewrite(p, ix, &md)?;
            (RecoveryAction::Rewritten, size, Some(backup))
        };
        let kept = kept_bytes(ix);
        files.push(FileRecovery {
            path: p.clone(),
            action,
            messages,
            size_before,
            size_after,
            bytes_dropped: size_before.saturating_sub(kept),
            dropped,
            backup,
        });
    }
    // Phase 4: metadata.yaml.
    let metadata = if is_dir {
        let target = dir.join("metadata.yaml");
        let tmp = dir.join(".metadata.yaml.tmp");
        (|| -> std::io::Result<()> {
            let mut f = File::create(&tmp)?;
            f.write_all(md.to_metadata_yaml().as_bytes())?;
            f.sync_all()?;
            fs::rename(&tmp, &target)
        })()
        .map_err(|e| BagError::io(&target, "write", e))?;
        if let Ok(d) = File::open(&dir) {
            let _ = d.sync_all();
        }
        Some(md.clone())
    } else {
        None
    };
    Ok(RecoveryReport {
        dir,
        messages: md.message_count,
        files,
        metadata,
    })
}

/// Bytes of a file the recovered file keeps from it: header and all valid data records.
fn kept_bytes(ix: &FileIndex) -> u64 {
    if !ix.resynced
        && ix
            .damage
            .iter()
            .all(|(_, e)| matches!(e, BagError::Truncated { .. }))
    {
        // The valid prefix, plus the records salvaged from a chunk cut short.
        let salvaged: u64 = ix
            .blocks
            .iter()
            .map(|b| match &b.kind {
                BlockKind::Salvaged { data } => data.len() as u64,
                _ => 0,
            })
            .sum();
        return ix.summary.valid_end + salvaged;
    }
    let mut k = 8u64;
    for b in &ix.blocks {
        k += match &b.kind {
            BlockKind::Chunk { record_len, .. } => record_len + b.msg_index_len,
            BlockKind::Loose { end_offset } => end_offset - b.offset,
            BlockKind::Salvaged { data } => data.len() as u64,
        };
    }
    k
}

fn bag_metadata(
    indexes: &[(PathBuf, Option<FileIndex>, Option<String>)],
    base: &BagMetadata,
) -> BagMetadata {
    let mut topics: Vec<TopicInformation> = Vec::new();
    let mut files = Vec::new();
    let (mut start, mut end, mut total) = (u64::MAX, 0u64, 0u64);
    for (p, ix, _) in indexes {
        let Some(ix) = ix else { continue };
        for (id, ch) in &ix.channels {
            let type_name = ix
                .schemas
                .get(&ch.schema_id)
                .map(|s| s.name.clone())
                .unwrap_or_default();
            let n = ix.channel_counts.get(id).copied().unwrap_or(0);
            match topics.iter_mut().find(|t| {
                t.topic_metadata.name == ch.topic && t.topic_metadata.type_name == type_name
            }) {
                Some(t) => t.message_count += n,
                None => topics.push(TopicInformation {
                    topic_metadata: TopicMetadata {
                        name: ch.topic.clone(),
                        type_name,
                        serialization_format: ch.message_encoding.clone(),
                        offered_qos_profiles: qos::parse_offered_qos_profiles(
                            ch.metadata
                                .get("offered_qos_profiles")
                                .map(String::as_str)
                                .unwrap_or(""),
                        )
                        .unwrap_or_default(),
                        type_description_hash: ch
                            .metadata
                            .get("topic_type_hash")
                            .cloned()
                            .unwrap_or_default(),
                    },
                    message_count: n,
                }),
            }
        }
        let s = &ix.summary;
        total += s.message_count;
        if let (Some(a), Some(b)) = (s.start_time, s.end_time) {
            start = start.min(a);
            end = end.max(b);
        }
        files.push(FileInformation {
            path: p
                .file_name()
                .map(|x| x.to_string_lossy().into_owned())
                .unwrap_or_default(),
            starting_time_ns: s.start_time.map(|t| t as i64).unwrap_or(NO_START_TIME),
            duration_ns: match (s.start_time, s.end_time) {
                (Some(a), Some(b)) => (b - a) as i64,
                _ => 0,
            },
            message_count: s.message_count,
        });
    }
    // Topics that metadata.yaml knew but no file holds a channel for (0 messages) stay listed.
    for t in &base.topics_with_message_count {
        if !topics
            .iter()
            .any(|x| x.topic_metadata.name == t.topic_metadata.name)
        {
            topics.push(TopicInformation {
                topic_metadata: t.topic_metadata.clone(),
                message_count: 0,
            });
        }
    }
    BagMetadata {
        relative_file_paths: files.iter().map(|f| f.path.clone()).collect(),
        files,
        duration_ns: if total == 0 { 0 } else { (end - start) as i64 },
        starting_time_ns: if total == 0 {
            NO_START_TIME
        } else {
            start as i64
        },
        message_count: total,
        topics_with_message_count: topics,
        custom_data: base.custom_data.clone(),
        ros_distro: base.ros_distro.clone(),
        ..BagMetadata::default()
    }
}

fn stats_for(ix: &FileIndex, chunk_count: u32, metadata_count: u32) -> Statistics {
    Statistics {
        message_count: ix.summary.message_count,
        schema_count: ix.schemas.len() as u16,
        channel_count: ix.channels.len() as u32,
        attachment_count: 0,
        metadata_count,
        chunk_count,
        message_start_time: ix.summary.start_time.unwrap_or(0),
        message_end_time: ix.summary.end_time.unwrap_or(0),
        channel_message_counts: ix.channel_counts.clone(),
    }
}

fn chunk_index(
    b: &Block,
    offset: u64,
    msg_index: BTreeMap<u16, u64>,
    msg_index_len: u64,
) -> Option<ChunkIndex> {
    match &b.kind {
        BlockKind::Chunk { header, record_len } => Some(ChunkIndex {
            message_start_time: b.start,
            message_end_time: b.end,
            chunk_start_offset: offset,
            chunk_length: *record_len,
            message_index_offsets: msg_index,
            message_index_length: msg_index_len,
            compression: header.compression.clone(),
            compressed_size: header.records_len,
            uncompressed_size: header.uncompressed_size,
        }),
        BlockKind::Loose { .. } | BlockKind::Salvaged { .. } => None,
    }
}

/// A new uncompressed chunk (with CRC) and its message indexes from salvaged records, to be
/// written at byte `at`; and its chunk index.
fn salvaged_chunk(path: &Path, b: &Block, data: &[u8], at: u64) -> Result<(Vec<u8>, ChunkIndex)> {
    let entries = parse_chunk_records(
        path,
        b.offset,
        data,
        &mut BTreeMap::new(),
        &mut BTreeMap::new(),
    )?;
    let mut out = Vec::with_capacity(data.len() + 128);
    mcap::put_record(&mut out, mcap::op::CHUNK, |o| {
        use mcap::Enc;
        o.put_u64(b.start);
        o.put_u64(b.end);
        o.put_u64(data.len() as u64);
        o.put_u32(crc32fast::hash(data));
        o.put_str("");
        o.put_u64(data.len() as u64);
        o.extend_from_slice(data);
    });
    let chunk_length = out.len() as u64;
    let mut m: BTreeMap<u16, Vec<(u64, u64)>> = BTreeMap::new();
    for e in entries {
        m.entry(e.channel)
            .or_default()
            .push((e.log_time, (e.start - 9 - mcap::MESSAGE_HEADER_LEN) as u64));
    }
    let mut offs = BTreeMap::new();
    for (ch, v) in &m {
        offs.insert(*ch, at + out.len() as u64);
        mcap::put_message_index(&mut out, *ch, v);
    }
    let ci = ChunkIndex {
        message_start_time: b.start,
        message_end_time: b.end,
        chunk_start_offset: at,
        chunk_length,
        message_index_offsets: offs,
        message_index_length: out.len() as u64 - chunk_length,
        compression: String::new(),
        compressed_size: data.len() as u64,
        uncompressed_size: data.len() as u64,
    };
    Ok((out, ci))
}

/// A channel's message index entries: (log time, offset in the chunk).
type ChannelIndex = (u16, Vec<(u64, u64)>);

/// Message index records for a chunk, from its contents.
fn regen_message_indexes(path: &Path, file: &File, b: &Block) -> Result<Vec<ChannelIndex>> {
    let BlockKind::Chunk { header, .. } = &b.kind else {
        return Ok(Vec::new());
    };
    let mut buf = vec![0u8; header.records_len as usize];
    file.read_exact_at(&mut buf, b.offset + 9 + header.records_at)
        .map_err(|e| BagError::io(path, format!("read chunk at byte {}", b.offset), e))?;
    let raw = decompress(path, b.offset, header, &buf)?;
    let entries = parse_chunk_records(
        path,
        b.offset,
        &raw,
        &mut BTreeMap::new(),
        &mut BTreeMap::new(),
    )?;
    let mut m: BTreeMap<u16, Vec<(u64, u64)>> = BTreeMap::new();
    for e in entries {
        m.entry(e.channel)
            .or_default()
            .push((e.log_time, (e.start - 9 - mcap::MESSAGE_HEADER_LEN) as u64));
    }
    Ok(m.into_iter().collect())
}

fn rosbag2_record(md: &BagMetadata) -> Vec<u8> {
    let mut b = Vec::new();
    mcap::put_metadata(
        &mut b,
        &MetadataRecord {
            name: "rosbag2".into(),
            metadata: [("serialized_metadata".to_string(), md.to_serialized())]
                .into_iter()
                .collect(),
        },
    );
    b
}

fn finalize_in_place(path: &Path, ix: &FileIndex, md: &BagMetadata) -> Result<u64> {
    let src = ix.file.as_ref().ok_or_else(|| BagError::Invalid {
        what: "file".into(),
        problem: "not open".into(),
    })?;
    let mut cut = ix.summary.valid_end;
    let mut tail = Vec::new();
    let mut cis = Vec::new();
    let n = ix.blocks.len();
    for (i, b) in ix.blocks.iter().enumerate() {
        if let BlockKind::Salvaged { data } = &b.kind {
            // The torn chunk at the end: cut it and write its complete records as a new chunk.
            cut = cut.min(b.offset);
            let (bytes, ci) = salvaged_chunk(path, b, data, cut + tail.len() as u64)?;
            tail.extend_from_slice(&bytes);
            cis.push(ci);
            continue;
        }
        let BlockKind::Chunk { record_len, .. } = &b.kind else {
            continue;
        };
        let last_real = i + 1 == n
            || (i + 2 == n && matches!(ix.blocks[i + 1].kind, BlockKind::Salvaged { .. }));
        let complete = b
            .channels
            .as_ref()
            .is_some_and(|c| c.iter().eq(b.msg_index.keys()));
        if complete {
            cis.extend(chunk_index(
                b,
                b.offset,
                b.msg_index.clone(),
                b.msg_index_len,
            ));
        } else if last_real {
            // The last chunk's message indexes were (partly) lost: cut them and write them anew.
            cut = b.offset + record_len;
            let mut offs = BTreeMap::new();
            let start = tail.len();
            for (ch, entries) in regen_message_indexes(path, src, b)? {
                offs.insert(ch, cut + tail.len() as u64);
                mcap::put_message_index(&mut tail, ch, &entries);
            }
            let len = (tail.len() - start) as u64;
            cis.extend(chunk_index(b, b.offset, offs, len));
        }
    }
    let mut mds: Vec<MetadataIndex> = ix
        .metadata_records
        .iter()
        .filter(|m| m.offset + m.length <= cut)
        .cloned()
        .collect();
    let rec = rosbag2_record(md);
    mds.push(MetadataIndex {
        offset: cut + tail.len() as u64,
        length: rec.len() as u64,
        name: "rosbag2".into(),
    });
    tail.extend_from_slice(&rec);
    let stats = stats_for(ix, cis.len() as u32, mds.len() as u32);
    let schemas: Vec<_> = ix.schemas.values().cloned().collect();
    let channels: Vec<_> = ix.channels.values().cloned().collect();
    let at = cut + tail.len() as u64;
    tail.extend(mcap::build_tail(
        at,
        &mcap::SummaryParts {
            schemas: &schemas,
            channels: &channels,
            stats: &stats,
            chunk_indexes: &cis,
            metadata_indexes: &mds,
        },
    ));
    let mut f = OpenOptions::new()
        .write(true)
        .open(path)
        .map_err(|e| BagError::io(path, "open for writing", e))?;
    f.set_len(cut)
        .map_err(|e| BagError::io(path, format!("truncate to {cut} bytes"), e))?;
    f.seek(SeekFrom::Start(cut))
        .map_err(|e| BagError::io(path, "seek", e))?;
    f.write_all(&tail)
        .map_err(|e| BagError::io_at(path, format!("write at byte {cut}"), cut, e))?;
    f.sync_all().map_err(|e| BagError::io(path, "fsync", e))?;
    Ok(cut + tail.len() as u64)
}

fn rewrite(path: &Path, ix: &FileIndex, md: &BagMetadata) -> Result<(u64, PathBuf)> {
    let src = ix.file.as_ref().ok_or_else(|| BagError::Invalid {
        what: "file".into(),
        problem: "not open".into(),
    })?;
    let name = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.recovering"));
    let backup = path.with_file_name(format!("{name}.damaged"));
    let mut out = File::create(&tmp).map_err(|e| BagError::io(&tmp, "create", e))?;
    let mut w = 0u64;
    let put = |out: &mut File, b: &[u8], w: &mut u64| -> Result<()> {
        out.write_all(b)
            .map_err(|e| BagError::io_at(&tmp, format!("write at byte {w}"), *w, e))?;
        *w += b.len() as u64;
        Ok(())
    };
    let mut head = Vec::new();
    head.extend_from_slice(mcap::MAGIC);
    let profile = if ix.summary.profile.is_empty() {
        "ros2".to_string()
    } else {
        ix.summary.profile.clone()
    };
    mcap::put_header(
        &mut head,
        &mcap::Header {
            profile,
            library: ix.summary.library.clone(),
        },
    );
    for s in ix.schemas.values() {
        mcap::put_schema(&mut head, s);
    }
    for c in ix.channels.values() {
        mcap::put_channel(&mut head, c);
    }
    put(&mut out, &head, &mut w)?;
    let mut cis = Vec::new();
    for b in &ix.blocks {
        match &b.kind {
            BlockKind::Chunk { record_len, .. } => {
                let mut rec = vec![0u8; *record_len as usize];
                src.read_exact_at(&mut rec, b.offset)
                    .map_err(|e| BagError::io(path, format!("read at byte {}", b.offset), e))?;
                let at = w;
                put(&mut out, &rec, &mut w)?;
                let mut idx = Vec::new();
                let mut offs = BTreeMap::new();
                for (ch, entries) in regen_message_indexes(path, src, b)? {
                    offs.insert(ch, w + idx.len() as u64);
                    mcap::put_message_index(&mut idx, ch, &entries);
                }
                put(&mut out, &idx, &mut w)?;
                cis.extend(chunk_index(b, at, offs, idx.len() as u64));
            }
            BlockKind::Loose { end_offset } => {
                let mut rec = vec![0u8; (end_offset - b.offset) as usize];
                src.read_exact_at(&mut rec, b.offset)
                    .map_err(|e| BagError::io(path, format!("read at byte {}", b.offset), e))?;
                put(&mut out, &rec, &mut w)?;
            }
            BlockKind::Salvaged { data } => {
                let (bytes, ci) = salvaged_chunk(path, b, data, w)?;
                put(&mut out, &bytes, &mut w)?;
                cis.push(ci);
            }
        }
    }
    let mut mds = Vec::new();
    for m in ix.metadata_records.iter().filter(|m| m.name != "rosbag2") {
        let mut rec = vec![0u8; m.length as usize];
        if src.read_exact_at(&mut rec, m.offset).is_ok() {
            mds.push(MetadataIndex {
                offset: w,
                length: m.length,
                name: m.name.clone(),
            });
            put(&mut out, &rec, &mut w)?;
        }
    }
    let rec = rosbag2_record(md);
    mds.push(MetadataIndex {
        offset: w,
        length: rec.len() as u64,
        name: "rosbag2".into(),
    });
    put(&mut out, &rec, &mut w)?;
    let stats = stats_for(ix, cis.len() as u32, mds.len() as u32);
    let schemas: Vec<_> = ix.schemas.values().cloned().collect();
    let channels: Vec<_> = ix.channels.values().cloned().collect();
    let t = mcap::build_tail(
        w,
        &mcap::SummaryParts {
            schemas: &schemas,
            channels: &channels,
            stats: &stats,
            chunk_indexes: &cis,
            metadata_indexes: &mds,
        },
    );
    put(&mut out, &t, &mut w)?;
    out.sync_all().map_err(|e| BagError::io(&tmp, "fsync", e))?;
    fs::rename(path, &backup)
        .map_err(|e| BagError::io(path, format!("rename to {}", backup.display()), e))?;
    fs::rename(&tmp, path)
        .map_err(|e| BagError::io(&tmp, format!("rename to {}", path.display()), e))?;
    if let Some(d) = path.parent().and_then(|d| File::open(d).ok()) {
        let _ = d.sync_all();
    }
    Ok((w, backup))
}

/// Whether every chunk of an indexed file decompresses and passes its CRC.
fn chunks_ok(path: &Path, ix: &FileIndex) -> bool {
    let Some(file) = ix.file.as_ref() else {
        return false;
    };
    ix.blocks.iter().all(|b| match &b.kind {
        BlockKind::Chunk { header, record_len } => {
            if header
                .records_at
                .saturating_add(header.records_len)
                .saturating_add(9)
                > *record_len
            {
                return false;
            }
            let mut buf = vec![0u8; header.records_len as usize];
            file.read_exact_at(&mut buf, b.offset + 9 + header.records_at)
                .is_ok()
                && decompress(path, b.offset, header, &buf)
                    .and_then(|raw| {
                        parse_chunk_records(
                            path,
                            b.offset,
                            &raw,
                            &mut BTreeMap::new(),
                            &mut BTreeMap::new(),
                        )
                    })
                    .is_ok()
        }
        BlockKind::Loose { .. } | BlockKind::Salvaged { .. } => true,
    }) && ix.damage.is_empty()
}
