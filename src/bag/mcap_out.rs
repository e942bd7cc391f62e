//! A chunked MCAP file being written: message records are appended to an in-memory chunk
//! (a plain byte buffer, with a per-channel message index); a chunk that has grown past the
//! target size is compressed with one bulk call (zstd with a reused context, or one lz4
//! frame) and written with its message indexes. [`McapOut::finish`] writes the data-end
//! record and the summary (schemas, channels, statistics, chunk indexes, summary offsets),
//! the footer and the closing magic.
//!
//! CRC-32s as the MCAP specification has them: of each chunk's uncompressed records, of
//! the data section (magic to the last record before data end) and of the summary section
//! (through the footer's summary-offset start).

use super::mcap_records::{self as rec, op, ChannelRec, ChunkHead, ChunkIndexRec, SchemaRec};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, BufWriter, Write};

/// How chunks are compressed.
enum Codec {
    None,
    Zstd(Box<zstd::bulk::Compressor<'static>>),
    Lz4(u32),
}

impl Codec {
    fn name(&self) -> &'static str {
        match self {
            Codec::None => "",
            Codec::Zstd(_) => "zstd",
            Codec::Lz4(_) => "lz4",
        }
    }
}

/// The file, with its position and the running CRC of the data section.
struct Sink {
    out: BufWriter<File>,
    pos: u64,
    crc: crc32fast::Hasher,
}

impl Sink {
    fn write(&mut self, b: &[u8]) -> io::Result<()> {
        self.out.write_all(b)?;
        self.crc.update(b);
        self.pos += b.len() as u64;
        Ok(())
    }
}

/// The open chunk: its records, time bounds and message index.
struct Chunk {
    records: Vec<u8>,
    /// A record (schema, channel or message) has been appended since the last flush.
    open: bool,
    bounds: Option<(u64, u64)>,
    /// (log time ns, offset in `records`) of each message, by channel id.
    index: Vec<Vec<[u64; 2]>>,
}

/// An MCAP file being written (see the module documentation).
pub(super) struct McapOut {
    sink: Sink,
    codec: Codec,
    /// Target uncompressed chunk size (bytes): a chunk is closed before the first message
    /// that finds it larger.
    chunk_size: u64,
    chunk: Chunk,
    packed: Vec<u8>,
    scratch: Vec<u8>,
    schemas: Vec<SchemaRec>,
    channels: Vec<ChannelRec>,
    chunk_indexes: Vec<ChunkIndexRec>,
    /// Messages by channel id.
    counts: Vec<u64>,
    bounds: Option<(u64, u64)>,
}

fn bad(what: &str) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, what.to_string())
}

fn widen(b: Option<(u64, u64)>, t: u64) -> Option<(u64, u64)> {
    Some(b.map_or((t, t), |(s, e)| (s.min(t), e.max(t))))
}

impl McapOut {
    /// Starts the file on `file`: magic and header record. `compression` and `level` as in
    /// [`super::BagWriteOptions`] (level 0: the codec's default).
    pub fn new(
        file: File,
        profile: &str,
        library: &str,
        compression: Option<mcap::Compression>,
        level: u32,
        chunk_size: u64,
    ) -> io::Result<McapOut> {
        let codec = match compression {
            None => Codec::None,
            Some(mcap::Compression::Zstd) => {
                let level = i32::try_from(level).map_err(|_| bad("zstd level too large"))?;
                Codec::Zstd(Box::new(zstd::bulk::Compressor::new(level)?))
            }
            Some(mcap::Compression::Lz4) => Codec::Lz4(level),
        };
        let mut sink = Sink {
            out: BufWriter::with_capacity(1 << 20, file),
            pos: 0,
            crc: crc32fast::Hasher::new(),
        };
        let mut head = rec::MAGIC.to_vec();
        rec::header(&mut head, profile, library);
        sink.write(&head)?;
        let cap = usize::try_from(chunk_size.min(64 << 20)).unwrap_or(1 << 20) + (64 << 10);
        Ok(McapOut {
            sink,
            codec,
            chunk_size,
            chunk: Chunk {
                records: Vec::with_capacity(cap),
                open: false,
                bounds: None,
                index: vec![Vec::new()],
            },
            packed: Vec::new(),
            scratch: Vec::new(),
            schemas: Vec::new(),
            channels: Vec::new(),
            chunk_indexes: Vec::new(),
            counts: vec![0],
            bounds: None,
        })
    }

    /// Bytes written to the file so far (the closed chunks; not the open one).
    pub fn written(&self) -> u64 {
        self.sink.pos
    }

    /// Adds a schema (to the open chunk and the summary); returns its id (1, 2, ...).
    pub fn add_schema(&mut self, name: &str, encoding: &str, data: &[u8]) -> io::Result<u16> {
        let id = u16::try_from(self.schemas.len() + 1).map_err(|_| bad("too many schemas"))?;
        let s = SchemaRec {
            id,
            name: name.to_string(),
            encoding: encoding.to_string(),
            data: data.to_vec(),
        };
        s.write(&mut self.chunk.records);
        self.chunk.open = true;
        self.schemas.push(s);
        Ok(id)
    }

    /// Adds a channel (to the open chunk and the summary); returns its id (1, 2, ...).
    pub fn add_channel(
        &mut self,
        schema_id: u16,
        topic: &str,
        message_encoding: &str,
        metadata: BTreeMap<String, String>,
    ) -> io::Result<u16> {
        if schema_id != 0 && usize::from(schema_id) > self.schemas.len() {
            return Err(bad("unknown schema id"));
        }
        let id = u16::try_from(self.channels.len() + 1).map_err(|_| bad("too many channels"))?;
        let c = ChannelRec {
            id,
            schema_id,
            topic: topic.to_string(),
            message_encoding: message_encoding.to_string(),
            metadata,
        };
        c.write(&mut self.chunk.records);
        self.chunk.open = true;
        self.channels.push(c);
        self.chunk.index.push(Vec::new());
        self.counts.push(0);
        Ok(id)
    }

    /// Appends a message on `channel_id` (log and publish time in ns since the epoch),
    /// closing the open chunk first if it has reached the target size.
    #[inline]
    pub fn message(
        &mut self,
        channel_id: u16,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: &[u8],
    ) -> io::Result<()> {
        let k = usize::from(channel_id);
        if k == 0 || k >= self.counts.len() {
            return Err(bad("unknown channel id"));
        }
        if self.chunk.records.len() as u64 > self.chunk_size {
            self.flush_chunk()?;
        }
        let c = &mut self.chunk;
        c.open = true;
        c.bounds = widen(c.bounds, log_time);
        self.bounds = widen(self.bounds, log_time);
        c.index[k].push([log_time, c.records.len() as u64]);
        self.counts[k] += 1;
        rec::message(
            &mut c.records,
            channel_id,
            sequence,
            log_time,
            publish_time,
            data,
        );
        Ok(())
    }

    /// Compresses the open chunk (one call) and writes it with its message indexes.
    fn flush_chunk(&mut self) -> io::Result<()> {
        if !self.chunk.open {
            return Ok(());
        }
        let records = &self.chunk.records;
        let uncompressed_crc = crc32fast::hash(records);
        let data: &[u8] = match &mut self.codec {
            Codec::None => records,
            Codec::Zstd(z) => {
                self.packed.clear();
                self.packed
                    .reserve(zstd::zstd_safe::compress_bound(records.len()));
                z.compress_to_buffer(records.as_slice(), &mut self.packed)?;
                &self.packed
            }
            Codec::Lz4(level) => {
                self.packed.clear();
                let mut enc = lz4::EncoderBuilder::new()
                    .level(*level)
                    // As the mcap crate writes lz4 chunks: the chunk has its own CRC.
                    .block_checksum(lz4::liblz4::BlockChecksum::NoBlockChecksum)
                    .build(std::mem::take(&mut self.packed))?;
                enc.write_all(records)?;
                let (v, r) = enc.finish();
                self.packed = v;
                r?;
                &self.packed
            }
        };
        let compression = self.codec.name();
        let (start, end) = self.chunk.bounds.unwrap_or((0, 0));
        let chunk_start = self.sink.pos;
        self.scratch.clear();
        ChunkHead {
            start,
            end,
            uncompressed_size: records.len() as u64,
            uncompressed_crc,
            compression,
            compressed_size: data.len() as u64,
        }
        .write(&mut self.scratch);
        self.sink.write(&self.scratch)?;
        self.sink.write(data)?;
        let chunk_length = self.sink.pos - chunk_start;
        let index_start = self.sink.pos;
        self.scratch.clear();
        let mut offsets = BTreeMap::new();
        for (id, entries) in self.chunk.index.iter_mut().enumerate() {
            if entries.is_empty() {
                continue;
            }
            offsets.insert(id as u16, index_start + self.scratch.len() as u64);
            rec::message_index(&mut self.scratch, id as u16, entries);
            entries.clear();
        }
        self.sink.write(&self.scratch)?;
        self.chunk_indexes.push(ChunkIndexRec {
            start,
            end,
            chunk_start_offset: chunk_start,
            chunk_length,
            message_index_offsets: offsets,
            message_index_length: self.sink.pos - index_start,
            compression,
            compressed_size: data.len() as u64,
            uncompressed_size: self.chunk.records.len() as u64,
        });
        self.chunk.records.clear();
        self.chunk.open = false;
        self.chunk.bounds = None;
        Ok(())
    }

    /// Closes the open chunk and writes data end, the summary, the footer and the magic;
    /// returns the file (flushed, not synced).
    pub fn finish(mut self) -> io::Result<File> {
        self.flush_chunk()?;
        let crc = std::mem::take(&mut self.sink.crc).finalize();
        self.scratch.clear();
        rec::data_end(&mut self.scratch, crc);
        self.sink.write(&self.scratch)?;
        let summary_start = self.sink.pos;
        let s = &mut self.scratch;
        s.clear();
        let mut groups = Vec::new();
        let mut group = |s: &mut Vec<u8>, opcode: u8, from: usize| {
            groups.push((opcode, summary_start + from as u64, (s.len() - from) as u64));
        };
        let from = s.len();
        if !self.schemas.is_empty() {
            self.schemas.iter().for_each(|x| x.write(s));
            group(s, op::SCHEMA, from);
        }
        let from = s.len();
        if !self.channels.is_empty() {
            self.channels.iter().for_each(|x| x.write(s));
            group(s, op::CHANNEL, from);
        }
        let from = s.len();
        let counts: BTreeMap<u16, u64> = (self.counts.iter().enumerate())
            .filter(|&(_, &n)| n > 0)
            .map(|(id, &n)| (id as u16, n))
            .collect();
        let (first, last) = self.bounds.unwrap_or((0, 0));
        rec::StatisticsRec {
            message_count: counts.values().sum(),
            schema_count: self.schemas.len() as u16,
            channel_count: self.channels.len() as u32,
            chunk_count: self.chunk_indexes.len() as u32,
            start: first,
            end: last,
            channel_message_counts: &counts,
        }
        .write(s);
        group(s, op::STATISTICS, from);
        let from = s.len();
        if !self.chunk_indexes.is_empty() {
            self.chunk_indexes.iter().for_each(|x| x.write(s));
            group(s, op::CHUNK_INDEX, from);
        }
        let offsets_start = summary_start + s.len() as u64;
        for (opcode, start, length) in groups {
            rec::summary_offset(s, opcode, start, length);
        }
        rec::footer_head(s, summary_start, offsets_start);
        let summary_crc = crc32fast::hash(s);
        rec::put_u32(s, summary_crc);
        s.extend_from_slice(rec::MAGIC);
        self.sink.out.write_all(s)?;
        self.sink.out.into_inner().map_err(|e| e.into_error())
    }
}
