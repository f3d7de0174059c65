//! The MCAP record layer: opcodes, record encoding and a bounds-checked decoder.
//!
//! Written from the MCAP specification (foxglove/mcap `website/docs/spec/index.md`): every record
//! is `opcode: u8, length: u64 LE, content`; strings are `u32 length + UTF-8`, byte arrays
//! `u32` (or `u64` for chunk records and attachments) length + bytes, maps `u32 byte length +
//! entries`. All integers little-endian. Timestamps are nanoseconds (`u64`).

use std::collections::BTreeMap;

/// The 8-byte magic at the start and end of every MCAP file.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Record opcodes (MCAP spec, "Records").
#[allow(missing_docs)]
pub mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const MESSAGE_INDEX: u8 = 0x07;
    pub const CHUNK_INDEX: u8 = 0x08;
    pub const ATTACHMENT: u8 = 0x09;
    pub const ATTACHMENT_INDEX: u8 = 0x0A;
    pub const STATISTICS: u8 = 0x0B;
    pub const METADATA: u8 = 0x0C;
    pub const METADATA_INDEX: u8 = 0x0D;
    pub const SUMMARY_OFFSET: u8 = 0x0E;
    pub const DATA_END: u8 = 0x0F;
}

/// Size of a record's opcode + length prefix, bytes.
pub const RECORD_PREFIX: u64 = 9;
/// Size of a complete footer record (prefix + 8 + 8 + 4), bytes.
pub const FOOTER_RECORD_LEN: u64 = 9 + 20;

/// A decoding failure inside one record, at `at` bytes from the start of the decoded slice.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DecodeError {
    /// Which field could not be read.
    pub what: &'static str,
    /// Offset of the field from the start of the slice being decoded, bytes.
    pub at: usize,
}

/// Bounds-checked little-endian reader over a byte slice.
pub struct Dec<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Dec<'a> {
    /// A decoder at the start of `data`.
    pub fn new(data: &'a [u8]) -> Self {
        Dec { data, pos: 0 }
    }
    /// Current position, bytes.
    pub fn pos(&self) -> usize {
        self.pos
    }
    /// Bytes left.
    pub fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }
    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], DecodeError> {
        if self.remaining() < n {
            return Err(DecodeError { what, at: self.pos });
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    /// Read a `u8`.
    pub fn u8(&mut self, what: &'static str) -> Result<u8, DecodeError> {
        Ok(self.take(1, what)?[0])
    }
    /// Read a `u16`.
    pub fn u16(&mut self, what: &'static str) -> Result<u16, DecodeError> {
        let b = self.take(2, what)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }
    /// Read a `u32`.
    pub fn u32(&mut self, what: &'static str) -> Result<u32, DecodeError> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    /// Read a `u64`.
    pub fn u64(&mut self, what: &'static str) -> Result<u64, DecodeError> {
        let b = self.take(8, what)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }
    /// Read a `u32`-prefixed UTF-8 string.
    pub fn string(&mut self, what: &'static str) -> Result<String, DecodeError> {
        let at = self.pos;
        let n = self.u32(what)? as usize;
        let b = self.take(n, what)?;
        String::from_utf8(b.to_vec()).map_err(|_| DecodeError { what, at })
    }
    /// Read `u32`-prefixed bytes.
    pub fn bytes32(&mut self, what: &'static str) -> Result<&'a [u8], DecodeError> {
        let n = self.u32(what)? as usize;
        self.take(n, what)
    }
    /// Read `u64`-prefixed bytes.
    pub fn bytes64(&mut self, what: &'static str) -> Result<&'a [u8], DecodeError> {
        let at = self.pos;
        let n = self.u64(what)?;
        let n = usize::try_from(n).map_err(|_| DecodeError { what, at })?;
        self.take(n, what)
    }
    /// The rest of the slice.
    pub fn rest(&mut self) -> &'a [u8] {
        let s = &self.data[self.pos..];
        self.pos = self.data.len();
        s
    }
    /// Read a `Map<string, string>`.
    pub fn map_str(&mut self, what: &'static str) -> Result<BTreeMap<String, String>, DecodeError> {
        let body = self.bytes32(what)?;
        let base = self.pos - body.len();
        let mut d = Dec::new(body);
        let mut m = BTreeMap::new();
        while d.remaining() > 0 {
            let k = d.string(what).map_err(|e| DecodeError {
                what,
                at: base + e.at,
            })?;
            let v = d.string(what).map_err(|e| DecodeError {
                what,
                at: base + e.at,
            })?;
            m.insert(k, v);
        }
        Ok(m)
    }
    /// Read a `Map<u16, u64>`.
    pub fn map_u16_u64(&mut self, what: &'static str) -> Result<BTreeMap<u16, u64>, DecodeError> {
        let body = self.bytes32(what)?;
        let base = self.pos - body.len();
        let mut d = Dec::new(body);
        let mut m = BTreeMap::new();
        while d.remaining() > 0 {
            let k = d.u16(what).map_err(|e| DecodeError {
                what,
                at: base + e.at,
            })?;
            let v = d.u64(what).map_err(|e| DecodeError {
                what,
                at: base + e.at,
            })?;
            m.insert(k, v);
        }
        Ok(m)
    }
}

/// Little-endian encoding helpers on a byte vector.
pub trait Enc {
    /// Append a `u8`.
    fn put_u8(&mut self, v: u8);
    /// Append a `u16`.
    fn put_u16(&mut self, v: u16);
    /// Append a `u32`.
    fn put_u32(&mut self, v: u32);
    /// Append a `u64`.
    fn put_u64(&mut self, v: u64);
    /// Append a `u32`-prefixed string.
    fn put_str(&mut self, s: &str);
    /// Append `u32`-prefixed bytes.
    fn put_bytes32(&mut self, b: &[u8]);
    /// Append a `Map<string,string>`.
    fn put_map_str(&mut self, m: &BTreeMap<String, String>);
}

impl Enc for Vec<u8> {
    fn put_u8(&mut self, v: u8) {
        self.push(v);
    }
    fn put_u16(&mut self, v: u16) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn put_u32(&mut self, v: u32) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn put_u64(&mut self, v: u64) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn put_str(&mut self, s: &str) {
        self.put_u32(s.len() as u32);
        self.extend_from_slice(s.as_bytes());
    }
    fn put_bytes32(&mut self, b: &[u8]) {
        self.put_u32(b.len() as u32);
        self.extend_from_slice(b);
    }
    fn put_map_str(&mut self, m: &BTreeMap<String, String>) {
        let len: usize = m.iter().map(|(k, v)| 8 + k.len() + v.len()).sum();
        self.put_u32(len as u32);
        for (k, v) in m {
            self.put_str(k);
            self.put_str(v);
        }
    }
}

/// Append one record: opcode, length placeholder, `body`, then patch the length.
pub fn put_record(buf: &mut Vec<u8>, opcode: u8, body: impl FnOnce(&mut Vec<u8>)) {
    buf.push(opcode);
    let len_at = buf.len();
    buf.put_u64(0);
    body(buf);
    let len = (buf.len() - len_at - 8) as u64;
    buf[len_at..len_at + 8].copy_from_slice(&len.to_le_bytes());
}

/// Header record (op 0x01).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Header {
    /// Profile, `ros2` for rosbag2.
    pub profile: String,
    /// Writing library.
    pub library: String,
}

/// Schema record (op 0x03).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchemaRecord {
    /// Schema id (> 0).
    pub id: u16,
    /// Type name, e.g. `sensor_msgs/msg/Imu`.
    pub name: String,
    /// `ros2msg`, `ros2idl` or empty.
    pub encoding: String,
    /// The definition text.
    pub data: Vec<u8>,
}

/// Channel record (op 0x04).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelRecord {
    /// Channel id.
    pub id: u16,
    /// Schema id (0 = none).
    pub schema_id: u16,
    /// Topic name.
    pub topic: String,
    /// Message encoding, `cdr`.
    pub message_encoding: String,
    /// Channel metadata (`offered_qos_profiles`, `topic_type_hash`).
    pub metadata: BTreeMap<String, String>,
}

/// Message record header (op 0x05); the data is the rest of the record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageHeader {
    /// Channel id.
    pub channel_id: u16,
    /// Sequence number (rosbag2 writes 0).
    pub sequence: u32,
    /// Log (receive) time, ns since the Unix epoch.
    pub log_time: u64,
    /// Publish (send) time, ns since the Unix epoch.
    pub publish_time: u64,
}

/// Chunk record header (op 0x06), without its records.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChunkHeader {
    /// Earliest message log time in the chunk, ns.
    pub message_start_time: u64,
    /// Latest message log time in the chunk, ns.
    pub message_end_time: u64,
    /// Size of the uncompressed records, bytes.
    pub uncompressed_size: u64,
    /// CRC32 of the uncompressed records (0 = none).
    pub uncompressed_crc: u32,
    /// `""`, `zstd` or `lz4`.
    pub compression: String,
    /// Size of the (compressed) records field, bytes.
    pub records_len: u64,
    /// Offset of the records field from the start of the record's content, bytes.
    pub records_at: u64,
}

/// Chunk index record (op 0x08).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ChunkIndex {
    /// Earliest message log time, ns.
    pub message_start_time: u64,
    /// Latest message log time, ns.
    pub message_end_time: u64,
    /// File offset of the chunk record's opcode, bytes.
    pub chunk_start_offset: u64,
    /// Length of the chunk record including its prefix, bytes.
    pub chunk_length: u64,
    /// File offset of each channel's message index record.
    pub message_index_offsets: BTreeMap<u16, u64>,
    /// Total length of the message index records after the chunk, bytes.
    pub message_index_length: u64,
    /// Compression of the chunk.
    pub compression: String,
    /// Size of the compressed records, bytes.
    pub compressed_size: u64,
    /// Size of the uncompressed records, bytes.
    pub uncompressed_size: u64,
}

/// Statistics record (op 0x0B).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Statistics {
    /// Number of messages.
    pub message_count: u64,
    /// Number of schemas.
    pub schema_count: u16,
    /// Number of channels.
    pub channel_count: u32,
    /// Number of attachments.
    pub attachment_count: u32,
    /// Number of metadata records.
    pub metadata_count: u32,
    /// Number of chunks.
    pub chunk_count: u32,
    /// Earliest message log time, ns (0 without messages).
    pub message_start_time: u64,
    /// Latest message log time, ns (0 without messages).
    pub message_end_time: u64,
    /// Messages per channel id.
    pub channel_message_counts: BTreeMap<u16, u64>,
}

/// Metadata record (op 0x0C).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MetadataRecord {
    /// Name (`rosbag2` for the bag metadata).
    pub name: String,
    /// Key/values (`serialized_metadata` for rosbag2).
    pub metadata: BTreeMap<String, String>,
}

/// Metadata index record (op 0x0D).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MetadataIndex {
    /// File offset of the metadata record, bytes.
    pub offset: u64,
    /// Length of the record including its prefix, bytes.
    pub length: u64,
    /// Name of the metadata record.
    pub name: String,
}

// ---- encoders -------------------------------------------------------------------------------

/// Encode a header record.
pub fn put_header(buf: &mut Vec<u8>, h: &Header) {
    put_record(buf, op::HEADER, |b| {
        b.put_str(&h.profile);
        b.put_str(&h.library);
    });
}

/// Encode a schema record.
pub fn put_schema(buf: &mut Vec<u8>, s: &SchemaRecord) {
    put_record(buf, op::SCHEMA, |b| {
        b.put_u16(s.id);
        b.put_str(&s.name);
        b.put_str(&s.encoding);
        b.put_bytes32(&s.data);
    });
}

/// Encode a channel record.
pub fn put_channel(buf: &mut Vec<u8>, c: &ChannelRecord) {
    put_record(buf, op::CHANNEL, |b| {
        b.put_u16(c.id);
        b.put_u16(c.schema_id);
        b.put_str(&c.topic);
        b.put_str(&c.message_encoding);
        b.put_map_str(&c.metadata);
    });
}

/// Encode a message record.
pub fn put_message(buf: &mut Vec<u8>, h: &MessageHeader, data: &[u8]) {
    buf.push(op::MESSAGE);
    buf.put_u64((2 + 4 + 8 + 8 + data.len()) as u64);
    buf.put_u16(h.channel_id);
    buf.put_u32(h.sequence);
    buf.put_u64(h.log_time);
    buf.put_u64(h.publish_time);
    buf.extend_from_slice(data);
}

/// Encode a message index record.
pub fn put_message_index(buf: &mut Vec<u8>, channel_id: u16, entries: &[(u64, u64)]) {
    put_record(buf, op::MESSAGE_INDEX, |b| {
        b.put_u16(channel_id);
        b.put_u32((entries.len() * 16) as u32);
        for (t, o) in entries {
            b.put_u64(*t);
            b.put_u64(*o);
        }
    });
}

/// Encode a chunk index record.
pub fn put_chunk_index(buf: &mut Vec<u8>, c: &ChunkIndex) {
    put_record(buf, op::CHUNK_INDEX, |b| {
        b.put_u64(c.message_start_time);
        b.put_u64(c.message_end_time);
        b.put_u64(c.chunk_start_offset);
        b.put_u64(c.chunk_length);
        b.put_u32((c.message_index_offsets.len() * 10) as u32);
        for (k, v) in &c.message_index_offsets {
            b.put_u16(*k);
            b.put_u64(*v);
        }
        b.put_u64(c.message_index_length);
        b.put_str(&c.compression);
        b.put_u64(c.compressed_size);
        b.put_u64(c.uncompressed_size);
    });
}

/// Encode a statistics record.
pub fn put_statistics(buf: &mut Vec<u8>, s: &Statistics) {
    put_record(buf, op::STATISTICS, |b| {
        b.put_u64(s.message_count);
        b.put_u16(s.schema_count);
        b.put_u32(s.channel_count);
        b.put_u32(s.attachment_count);
        b.put_u32(s.metadata_count);
        b.put_u32(s.chunk_count);
        b.put_u64(s.message_start_time);
        b.put_u64(s.message_end_time);
        b.put_u32((s.channel_message_counts.len() * 10) as u32);
        for (k, v) in &s.channel_message_counts {
            b.put_u16(*k);
            b.put_u64(*v);
        }
    });
}

/// Encode a metadata record.
pub fn put_metadata(buf: &mut Vec<u8>, m: &MetadataRecord) {
    put_record(buf, op::METADATA, |b| {
        b.put_str(&m.name);
        b.put_map_str(&m.metadata);
    });
}

/// Encode a metadata index record.
pub fn put_metadata_index(buf: &mut Vec<u8>, m: &MetadataIndex) {
    put_record(buf, op::METADATA_INDEX, |b| {
        b.put_u64(m.offset);
        b.put_u64(m.length);
        b.put_str(&m.name);
    });
}

/// Encode a summary offset record.
pub fn put_summary_offset(buf: &mut Vec<u8>, group_opcode: u8, start: u64, length: u64) {
    put_record(buf, op::SUMMARY_OFFSET, |b| {
        b.put_u8(group_opcode);
        b.put_u64(start);
        b.put_u64(length);
    });
}

/// Encode a data end record.
pub fn put_data_end(buf: &mut Vec<u8>, crc: u32) {
    put_record(buf, op::DATA_END, |b| b.put_u32(crc));
}

// ---- decoders -------------------------------------------------------------------------------

/// Decode a header record's content.
pub fn parse_header(c: &[u8]) -> Result<Header, DecodeError> {
    let mut d = Dec::new(c);
    Ok(Header {
        profile: d.string("header.profile")?,
        library: d.string("header.library")?,
    })
}

/// Decode a schema record's content.
pub fn parse_schema(c: &[u8]) -> Result<SchemaRecord, DecodeError> {
    let mut d = Dec::new(c);
    Ok(SchemaRecord {
        id: d.u16("schema.id")?,
        name: d.string("schema.name")?,
        encoding: d.string("schema.encoding")?,
        data: d.bytes32("schema.data")?.to_vec(),
    })
}

/// Decode a channel record's content.
pub fn parse_channel(c: &[u8]) -> Result<ChannelRecord, DecodeError> {
    let mut d = Dec::new(c);
    Ok(ChannelRecord {
        id: d.u16("channel.id")?,
        schema_id: d.u16("channel.schema_id")?,
        topic: d.string("channel.topic")?,
        message_encoding: d.string("channel.message_encoding")?,
        metadata: d.map_str("channel.metadata")?,
    })
}

/// Decode a message record's content into its header and the offset of its data.
pub fn parse_message_header(c: &[u8]) -> Result<MessageHeader, DecodeError> {
    let mut d = Dec::new(c);
    Ok(MessageHeader {
        channel_id: d.u16("message.channel_id")?,
        sequence: d.u32("message.sequence")?,
        log_time: d.u64("message.log_time")?,
        publish_time: d.u64("message.publish_time")?,
    })
}

/// Size of a message record's fixed header, bytes.
pub const MESSAGE_HEADER_LEN: usize = 22;

/// Decode a chunk record's fixed fields (the records field is not copied).
pub fn parse_chunk_header(c: &[u8]) -> Result<ChunkHeader, DecodeError> {
    let mut d = Dec::new(c);
    let message_start_time = d.u64("chunk.message_start_time")?;
    let message_end_time = d.u64("chunk.message_end_time")?;
    let uncompressed_size = d.u64("chunk.uncompressed_size")?;
    let uncompressed_crc = d.u32("chunk.uncompressed_crc")?;
    let compression = d.string("chunk.compression")?;
    let records_len = d.u64("chunk.records")?;
    Ok(ChunkHeader {
        message_start_time,
        message_end_time,
        uncompressed_size,
        uncompressed_crc,
        compression,
        records_len,
        records_at: d.pos() as u64,
    })
}

/// Decode a message index record: channel id and (log_time, offset) entries.
pub fn parse_message_index(c: &[u8]) -> Result<(u16, Vec<(u64, u64)>), DecodeError> {
    let mut d = Dec::new(c);
    let ch = d.u16("message_index.channel_id")?;
    let body = d.bytes32("message_index.records")?;
    let mut e = Dec::new(body);
    let mut v = Vec::with_capacity(body.len() / 16);
    while e.remaining() >= 16 {
        v.push((
            e.u64("message_index.log_time")?,
            e.u64("message_index.offset")?,
        ));
    }
    if e.remaining() != 0 {
        return Err(DecodeError {
            what: "message_index.records",
            at: 6 + e.pos(),
        });
    }
    Ok((ch, v))
}

/// Decode a chunk index record.
pub fn parse_chunk_index(c: &[u8]) -> Result<ChunkIndex, DecodeError> {
    let mut d = Dec::new(c);
    Ok(ChunkIndex {
        message_start_time: d.u64("chunk_index.message_start_time")?,
        message_end_time: d.u64("chunk_index.message_end_time")?,
        chunk_start_offset: d.u64("chunk_index.chunk_start_offset")?,
        chunk_length: d.u64("chunk_index.chunk_length")?,
        message_index_offsets: d.map_u16_u64("chunk_index.message_index_offsets")?,
        message_index_length: d.u64("chunk_index.message_index_length")?,
        compression: d.string("chunk_index.compression")?,
        compressed_size: d.u64("chunk_index.compressed_size")?,
        uncompressed_size: d.u64("chunk_index.uncompressed_size")?,
    })
}

/// Decode a statistics record.
pub fn parse_statistics(c: &[u8]) -> Result<Statistics, DecodeError> {
    let mut d = Dec::new(c);
    Ok(Statistics {
        message_count: d.u64("statistics.message_count")?,
        schema_count: d.u16("statistics.schema_count")?,
        channel_count: d.u32("statistics.channel_count")?,
        attachment_count: d.u32("statistics.attachment_count")?,
        metadata_count: d.u32("statistics.metadata_count")?,
        chunk_count: d.u32("statistics.chunk_count")?,
        message_start_time: d.u64("statistics.message_start_time")?,
        message_end_time: d.u64("statistics.message_end_time")?,
        channel_message_counts: d.map_u16_u64("statistics.channel_message_counts")?,
    })
}

/// Decode a metadata record.
pub fn parse_metadata(c: &[u8]) -> Result<MetadataRecord, DecodeError> {
    let mut d = Dec::new(c);
    Ok(MetadataRecord {
        name: d.string("metadata.name")?,
        metadata: d.map_str("metadata.metadata")?,
    })
}

/// Decode a metadata index record.
pub fn parse_metadata_index(c: &[u8]) -> Result<MetadataIndex, DecodeError> {
    let mut d = Dec::new(c);
    Ok(MetadataIndex {
        offset: d.u64("metadata_index.offset")?,
        length: d.u64("metadata_index.length")?,
        name: d.string("metadata_index.name")?,
    })
}

/// Decode a footer record: (summary_start, summary_offset_start, summary_crc).
pub fn parse_footer(c: &[u8]) -> Result<(u64, u64, u32), DecodeError> {
    let mut d = Dec::new(c);
    Ok((
        d.u64("footer.summary_start")?,
        d.u64("footer.summary_offset_start")?,
        d.u32("footer.summary_crc")?,
    ))
}

/// Iterate the records of an uncompressed chunk: yields (offset in the chunk, opcode, content).
pub struct RecordIter<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> RecordIter<'a> {
    /// Records in `data`.
    pub fn new(data: &'a [u8]) -> Self {
        RecordIter { data, pos: 0 }
    }
}

impl<'a> Iterator for RecordIter<'a> {
    type Item = Result<(usize, u8, &'a [u8]), DecodeError>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.pos >= self.data.len() {
            return None;
        }
        let at = self.pos;
        let rest = &self.data[at..];
        if rest.len() < 9 {
            self.pos = self.data.len();
            return Some(Err(DecodeError {
                what: "record prefix (truncated)",
                at,
            }));
        }
        let opcode = rest[0];
        let mut l = [0u8; 8];
        l.copy_from_slice(&rest[1..9]);
        let len = u64::from_le_bytes(l);
        if len > (rest.len() - 9) as u64 {
            self.pos = self.data.len();
            return Some(Err(DecodeError {
                what: "record length (runs past the end)",
                at,
            }));
        }
        let len = len as usize;
        self.pos = at + 9 + len;
        Some(Ok((at, opcode, &rest[9..9 + len])))
    }
}

/// Everything a summary section holds.
pub struct SummaryParts<'a> {
    /// Schemas, in id order.
    pub schemas: &'a [SchemaRecord],
    /// Channels, in id order.
    pub channels: &'a [ChannelRecord],
    /// File statistics.
    pub stats: &'a Statistics,
    /// One per chunk, in file order.
    pub chunk_indexes: &'a [ChunkIndex],
    /// One per metadata record.
    pub metadata_indexes: &'a [MetadataIndex],
}

/// The end of a file written at byte `at`: data end record (CRC 0, as libmcap's default), the
/// summary (schemas, channels, statistics, chunk indexes, metadata indexes, as libmcap orders
/// them), summary offsets, footer with summary CRC, and the closing magic.
pub fn build_tail(at: u64, p: &SummaryParts) -> Vec<u8> {
    let mut b = Vec::new();
    put_data_end(&mut b, 0);
    let s0 = b.len();
    let abs = |i: usize| at + i as u64;
    for s in p.schemas {
        put_schema(&mut b, s);
    }
    let c0 = b.len();
    for c in p.channels {
        put_channel(&mut b, c);
    }
    let st0 = b.len();
    put_statistics(&mut b, p.stats);
    let ci0 = b.len();
    for c in p.chunk_indexes {
        put_chunk_index(&mut b, c);
    }
    let mi0 = b.len();
    for m in p.metadata_indexes {
        put_metadata_index(&mut b, m);
    }
    let so0 = b.len();
    if !p.schemas.is_empty() {
        put_summary_offset(&mut b, op::SCHEMA, abs(s0), (c0 - s0) as u64);
    }
    if !p.channels.is_empty() {
        put_summary_offset(&mut b, op::CHANNEL, abs(c0), (st0 - c0) as u64);
    }
    put_summary_offset(&mut b, op::STATISTICS, abs(st0), (ci0 - st0) as u64);
    if !p.chunk_indexes.is_empty() {
        put_summary_offset(&mut b, op::CHUNK_INDEX, abs(ci0), (mi0 - ci0) as u64);
    }
    if !p.metadata_indexes.is_empty() {
        put_summary_offset(&mut b, op::METADATA_INDEX, abs(mi0), (so0 - mi0) as u64);
    }
    b.put_u8(op::FOOTER);
    b.put_u64(20);
    b.put_u64(abs(s0));
    b.put_u64(abs(so0));
    let crc = crc32fast::hash(&b[s0..]);
    b.put_u32(crc);
    b.extend_from_slice(MAGIC);
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_round_trip() {
        let mut buf = Vec::new();
        let ch = ChannelRecord {
            id: 3,
            schema_id: 1,
            topic: "/imu".into(),
            message_encoding: "cdr".into(),
            metadata: [("a".to_string(), "b".to_string())].into_iter().collect(),
        };
        put_channel(&mut buf, &ch);
        let ci = ChunkIndex {
            message_start_time: 5,
            message_end_time: 9,
            chunk_start_offset: 100,
            chunk_length: 50,
            message_index_offsets: [(3u16, 150u64)].into_iter().collect(),
            message_index_length: 31,
            compression: "zstd".into(),
            compressed_size: 20,
            uncompressed_size: 40,
        };
        put_chunk_index(&mut buf, &ci);
        let recs: Vec<_> = RecordIter::new(&buf).collect::<Result<_, _>>().unwrap();
        assert_eq!(recs.len(), 2);
        assert_eq!(recs[0].1, op::CHANNEL);
        assert_eq!(parse_channel(recs[0].2).unwrap(), ch);
        assert_eq!(parse_chunk_index(recs[1].2).unwrap(), ci);
    }

    #[test]
    fn truncated_fields_are_errors_not_panics() {
        let mut buf = Vec::new();
        put_schema(
            &mut buf,
            &SchemaRecord {
                id: 1,
                name: "a/msg/B".into(),
                encoding: "ros2msg".into(),
                data: b"int32 x".to_vec(),
            },
        );
        let content = &buf[9..];
        for cut in 0..content.len() {
            assert!(parse_schema(&content[..cut]).is_err(), "cut {cut}");
        }
        assert!(parse_schema(content).is_ok());
    }
}
