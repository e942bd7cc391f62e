//! MCAP records as bytes (little-endian, as the MCAP specification lays them out): each
//! record is its opcode (1 byte), its content length (u64) and its fields; strings are a
//! u32 byte length and UTF-8, maps a u32 byte length and their entries in key order.
//!
//! Written with plain pushes onto a `Vec<u8>`, so that appending a message to a chunk costs
//! a few copies and no I/O.

use std::collections::BTreeMap;

/// The magic that opens and closes an MCAP file.
pub(super) const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Record opcodes.
pub(super) mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const MESSAGE_INDEX: u8 = 0x07;
    pub const CHUNK_INDEX: u8 = 0x08;
    pub const STATISTICS: u8 = 0x0B;
    pub const SUMMARY_OFFSET: u8 = 0x0E;
    pub const DATA_END: u8 = 0x0F;
}

/// Bytes of a message record before its payload: opcode, length, channel id, sequence, log
/// and publish time.
pub(super) const MESSAGE_OVERHEAD: usize = 1 + 8 + 2 + 4 + 8 + 8;

#[inline]
pub(super) fn put_u16(b: &mut Vec<u8>, v: u16) {
    b.extend_from_slice(&v.to_le_bytes());
}
#[inline]
pub(super) fn put_u32(b: &mut Vec<u8>, v: u32) {
    b.extend_from_slice(&v.to_le_bytes());
}
#[inline]
pub(super) fn put_u64(b: &mut Vec<u8>, v: u64) {
    b.extend_from_slice(&v.to_le_bytes());
}
/// A string: u32 byte length, then its bytes.
pub(super) fn put_str(b: &mut Vec<u8>, s: &str) {
    put_u32(b, s.len() as u32);
    b.extend_from_slice(s.as_bytes());
}
/// Opcode and a placeholder length; returns where the length is, for [`end_record`].
fn begin_record(b: &mut Vec<u8>, opcode: u8) -> usize {
    b.push(opcode);
    let at = b.len();
    put_u64(b, 0);
    at
}
/// Fills in the length of the record begun at `at`.
fn end_record(b: &mut [u8], at: usize) {
    let len = (b.len() - at - 8) as u64;
    b[at..at + 8].copy_from_slice(&len.to_le_bytes());
}

/// Header: profile and library.
pub(super) fn header(b: &mut Vec<u8>, profile: &str, library: &str) {
    let at = begin_record(b, op::HEADER);
    put_str(b, profile);
    put_str(b, library);
    end_record(b, at);
}

/// A schema (id, name, encoding, data).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) struct SchemaRec {
    pub id: u16,
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

impl SchemaRec {
    pub fn write(&self, b: &mut Vec<u8>) {
        let at = begin_record(b, op::SCHEMA);
        put_u16(b, self.id);
        put_str(b, &self.name);
        put_str(b, &self.encoding);
        put_u32(b, self.data.len() as u32);
        b.extend_from_slice(&self.data);
        end_record(b, at);
    }
}

/// A channel (id, schema id, topic, message encoding, metadata).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) struct ChannelRec {
    pub id: u16,
    pub schema_id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
}

impl ChannelRec {
    pub fn write(&self, b: &mut Vec<u8>) {
        let at = begin_record(b, op::CHANNEL);
        put_u16(b, self.id);
        put_u16(b, self.schema_id);
        put_str(b, &self.topic);
        put_str(b, &self.message_encoding);
        let len: usize = self
            .metadata
            .iter()
            .map(|(k, v)| 8 + k.len() + v.len())
            .sum();
        put_u32(b, len as u32);
        for (k, v) in &self.metadata {
            put_str(b, k);
            put_str(b, v);
        }
        end_record(b, at);
    }
}

/// A message record: header fields, then the payload.
#[inline]
pub(super) fn message(
    b: &mut Vec<u8>,
    channel_id: u16,
    sequence: u32,
    log_time: u64,
    publish_time: u64,
    data: &[u8],
) {
    b.reserve(MESSAGE_OVERHEAD + data.len());
    b.push(op::MESSAGE);
    put_u64(b, (2 + 4 + 8 + 8 + data.len()) as u64);
    put_u16(b, channel_id);
    put_u32(b, sequence);
    put_u64(b, log_time);
    put_u64(b, publish_time);
    b.extend_from_slice(data);
}

/// The fields of a chunk record before its compressed records.
pub(super) struct ChunkHead<'a> {
    pub start: u64,
    pub end: u64,
    pub uncompressed_size: u64,
    pub uncompressed_crc: u32,
    pub compression: &'a str,
    pub compressed_size: u64,
}

impl ChunkHead<'_> {
    /// Opcode, length (with the records that follow) and the fields up to the records'
    /// byte length.
    pub fn write(&self, b: &mut Vec<u8>) {
        let fields = 8 + 8 + 8 + 4 + 4 + self.compression.len() + 8;
        b.push(op::CHUNK);
        put_u64(b, fields as u64 + self.compressed_size);
        put_u64(b, self.start);
        put_u64(b, self.end);
        put_u64(b, self.uncompressed_size);
        put_u32(b, self.uncompressed_crc);
        put_str(b, self.compression);
        put_u64(b, self.compressed_size);
    }
}

/// A message index: channel id, then (log time, offset in the uncompressed chunk) pairs.
pub(super) fn message_index(b: &mut Vec<u8>, channel_id: u16, entries: &[[u64; 2]]) {
    let at = begin_record(b, op::MESSAGE_INDEX);
    put_u16(b, channel_id);
    put_u32(b, (entries.len() * 16) as u32);
    for &[t, off] in entries {
        put_u64(b, t);
        put_u64(b, off);
    }
    end_record(b, at);
}

/// A chunk index (summary section).
#[derive(Debug, Clone)]
pub(super) struct ChunkIndexRec {
    pub start: u64,
    pub end: u64,
    pub chunk_start_offset: u64,
    pub chunk_length: u64,
    pub message_index_offsets: BTreeMap<u16, u64>,
    pub message_index_length: u64,
    pub compression: &'static str,
    pub compressed_size: u64,
    pub uncompressed_size: u64,
}

impl ChunkIndexRec {
    pub fn write(&self, b: &mut Vec<u8>) {
        let at = begin_record(b, op::CHUNK_INDEX);
        put_u64(b, self.start);
        put_u64(b, self.end);
        put_u64(b, self.chunk_start_offset);
        put_u64(b, self.chunk_length);
        put_u32(b, (self.message_index_offsets.len() * 10) as u32);
        for (&id, &off) in &self.message_index_offsets {
            put_u16(b, id);
            put_u64(b, off);
        }
        put_u64(b, self.message_index_length);
        put_str(b, self.compression);
        put_u64(b, self.compressed_size);
        put_u64(b, self.uncompressed_size);
        end_record(b, at);
    }
}

/// Statistics (summary section).
pub(super) struct StatisticsRec<'a> {
    pub message_count: u64,
    pub schema_count: u16,
    pub channel_count: u32,
    pub chunk_count: u32,
    pub start: u64,
    pub end: u64,
    pub channel_message_counts: &'a BTreeMap<u16, u64>,
}

impl StatisticsRec<'_> {
    pub fn write(&self, b: &mut Vec<u8>) {
        let at = begin_record(b, op::STATISTICS);
        put_u64(b, self.message_count);
        put_u16(b, self.schema_count);
        put_u32(b, self.channel_count);
        put_u32(b, 0); // attachments
        put_u32(b, 0); // metadata records
        put_u32(b, self.chunk_count);
        put_u64(b, self.start);
        put_u64(b, self.end);
        put_u32(b, (self.channel_message_counts.len() * 10) as u32);
        for (&id, &n) in self.channel_message_counts {
            put_u16(b, id);
            put_u64(b, n);
        }
        end_record(b, at);
    }
}

/// A summary offset: the opcode of a group of summary records, its start and length.
pub(super) fn summary_offset(b: &mut Vec<u8>, opcode: u8, start: u64, length: u64) {
    let at = begin_record(b, op::SUMMARY_OFFSET);
    b.push(opcode);
    put_u64(b, start);
    put_u64(b, length);
    end_record(b, at);
}

/// Data end: the CRC-32 of the data section.
pub(super) fn data_end(b: &mut Vec<u8>, crc: u32) {
    let at = begin_record(b, op::DATA_END);
    put_u32(b, crc);
    end_record(b, at);
}

/// The footer's opcode, length, summary start and summary-offset start (the part its CRC
/// covers); the summary CRC follows.
pub(super) fn footer_head(b: &mut Vec<u8>, summary_start: u64, summary_offset_start: u64) {
    b.push(op::FOOTER);
    put_u64(b, 8 + 8 + 4);
    put_u64(b, summary_start);
    put_u64(b, summary_offset_start);
}
