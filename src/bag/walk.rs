//! The record walk: a bag's chunks read, decompressed and CRC-checked one at a time on a
//! second thread while the caller's thread parses the previous one, and their messages
//! handed on in log-time order.
//!
//! Two walks, as the file allows:
//! - **indexed** (an intact summary with a chunk index): each chunk is read at the offset
//!   the index gives, after its own header has been checked against the index; a damaged
//!   chunk costs only its messages, and the index's start times tell how far the messages
//!   read so far can be handed on (chunks may overlap in time: they are merged).
//! - **linear** (no usable summary, e.g. a truncated file): the file is read from the
//!   start with the `mcap` crate's sans-io [`mcap::sans_io::LinearReader`], fed in reads
//!   of at most 1 MiB, up to the first record that cannot be read.
//!
//! Memory: the chunk being decompressed, at most [`QUEUE`] decoded chunks waiting, and the
//! chunks held for the merge (normally one or two; never more than [`HELD_BYTES`] of them,
//! beyond which messages are handed on even if a later chunk might still hold older ones,
//! and counted in [`ScanReport::unordered`]). No size from an index or a record is
//! allocated before it has been checked against the file and the record itself, and no
//! chunk may exceed [`MAX_CHUNK`] bytes.

use super::file::{guard_mcap, BagMessage, ChannelInfo, Damage, ScanReport, Source};
use crate::error::Result;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::mpsc::{sync_channel, Receiver, Sender, SyncSender};
use std::sync::Arc;

/// The largest chunk (compressed or not) or record accepted (bytes).
pub const MAX_CHUNK: usize = 1 << 30;
/// Decoded chunks that may wait between the two threads.
pub const QUEUE: usize = 2;
/// Decompressed bytes of the chunks held for the log-time merge before messages are handed
/// on regardless.
pub const HELD_BYTES: usize = 32 << 20;
/// The largest summary section read (bytes); a larger one is not used.
const MAX_SUMMARY: u64 = 16 << 20;
/// The largest read fed to the linear reader at once.
const READ_STEP: usize = 1 << 20;

const OP_HEADER: u8 = 0x01;
const OP_FOOTER: u8 = 0x02;
const OP_SCHEMA: u8 = 0x03;
const OP_CHANNEL: u8 = 0x04;
const OP_MESSAGE: u8 = 0x05;
const OP_CHUNK: u8 = 0x06;
const OP_CHUNK_INDEX: u8 = 0x08;
const OP_STATISTICS: u8 = 0x0B;
const OP_DATA_END: u8 = 0x0F;

/// A little-endian cursor over a record body.
pub(super) struct Le<'a>(pub &'a [u8]);

impl<'a> Le<'a> {
    pub fn take(&mut self, n: usize) -> std::result::Result<&'a [u8], String> {
        if self.0.len() < n {
            return Err(format!("record ends {} bytes early", n - self.0.len()));
        }
        let (a, b) = self.0.split_at(n);
        self.0 = b;
        Ok(a)
    }
    pub fn u16(&mut self) -> std::result::Result<u16, String> {
        let b = self.take(2)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }
    pub fn u32(&mut self) -> std::result::Result<u32, String> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    pub fn u64(&mut self) -> std::result::Result<u64, String> {
        let b = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }
}

/// One entry of the summary's chunk index.
#[derive(Debug, Clone, Copy)]
pub(super) struct ChunkIdx {
    pub offset: u64,
    pub length: u64,
    pub start: u64,
    pub end: u64,
    pub uncompressed_size: u64,
}

/// What the summary section gives.
#[derive(Debug, Default)]
pub(super) struct Summary {
    pub channels: BTreeMap<u16, ChannelInfo>,
    pub chunks: Vec<ChunkIdx>,
    pub message_count: Option<u64>,
}

/// Reads up to `buf.len()` bytes at `offset`; the number read (short only at the end).
fn read_full(src: &Source, offset: u64, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut done = 0;
    while done < buf.len() {
        let n = src.read_at(offset + done as u64, &mut buf[done..])?;
        if n == 0 {
            break;
        }
        done += n;
    }
    Ok(done)
}

/// The summary section through the footer: `Ok(None)` for a file without one, `Err` (why)
/// for an end that cannot be read (a truncated or damaged file).
pub(super) fn read_summary(src: &Source) -> std::result::Result<Option<Summary>, String> {
    let len = src.len();
    let magic = mcap::MAGIC;
    const FOOTER: u64 = 1 + 8 + 20;
    let tail = FOOTER + magic.len() as u64;
    if len < tail + magic.len() as u64 {
        return Err("the file is too short for a footer".into());
    }
    let mut end = vec![0u8; tail as usize];
    let n = read_full(src, len - tail, &mut end).map_err(|e| e.to_string())?;
    if n != end.len() || &end[FOOTER as usize..] != magic {
        return Err("the file does not end with the MCAP magic bytes".into());
    }
    let mut r = Le(&end[..FOOTER as usize]);
    if r.take(1)?[0] != OP_FOOTER || r.u64()? != 20 {
        return Err("no footer record before the end magic".into());
    }
    let summary_start = r.u64()?;
    if summary_start == 0 {
        return Ok(None);
    }
    let footer_at = len - tail;
    if summary_start < magic.len() as u64 || summary_start > footer_at {
        return Err(format!(
            "the footer puts the summary at byte {summary_start}, outside the file"
        ));
    }
    let size = footer_at - summary_start;
    if size > MAX_SUMMARY {
        return Err(format!(
            "the summary section is {size} bytes, more than the {MAX_SUMMARY} read"
        ));
    }
    let mut bytes = vec![0u8; size as usize];
    if read_full(src, summary_start, &mut bytes).map_err(|e| e.to_string())? != bytes.len() {
        return Err("the summary section ends early".into());
    }
    parse_summary(&bytes).map(Some)
}

fn parse_summary(bytes: &[u8]) -> std::result::Result<Summary, String> {
    use mcap::records::Record;
    let mut s = Summary::default();
    let mut schemas: BTreeMap<u16, (String, String, Vec<u8>)> = BTreeMap::new();
    let mut channels = Vec::new();
    let mut r = Le(bytes);
    while !r.0.is_empty() {
        let op = r.take(1)?[0];
        let len = usize::try_from(r.u64()?).map_err(|e| e.to_string())?;
        let body = r.take(len)?;
        if !matches!(op, OP_SCHEMA | OP_CHANNEL | OP_CHUNK_INDEX | OP_STATISTICS) {
            continue;
        }
        match mcap::parse_record(op, body).map_err(|e| e.to_string())? {
            Record::Schema { header, data } => {
                schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            Record::Channel(c) => channels.push(c),
            Record::ChunkIndex(c) => s.chunks.push(ChunkIdx {
                offset: c.chunk_start_offset,
                length: c.chunk_length,
                start: c.message_start_time,
                end: c.message_end_time,
                uncompressed_size: c.uncompressed_size,
            }),
            Record::Statistics(st) => s.message_count = Some(st.message_count),
            _ => {}
        }
    }
    for c in channels {
        // A channel whose schema is missing is kept without one (schema id 0 means none).
        let (name, enc, data) = schemas.get(&c.schema_id).cloned().unwrap_or_default();
        s.channels.insert(
            c.id,
            ChannelInfo {
                part: 0,
                id: c.id,
                topic: c.topic,
                message_encoding: c.message_encoding,
                schema_name: name,
                schema_encoding: enc,
                schema_data: data,
                metadata: c.metadata,
            },
        );
    }
    s.chunks.sort_by_key(|c| c.offset);
    s.chunks.dedup_by_key(|c| c.offset);
    Ok(s)
}

/// A chunk record's header fields and where its records are.
struct ChunkHeader<'a> {
    start: u64,
    end: u64,
    uncompressed_size: usize,
    crc: u32,
    compression: &'a [u8],
    /// Offset of the (compressed) records from the start of the record body, and length.
    records_at: usize,
    records_len: usize,
}

/// Parses the fixed part of a chunk record body (`body` may be only its beginning);
/// `body_len` is the whole body's length.
fn chunk_header(body: &[u8], body_len: u64) -> std::result::Result<ChunkHeader<'_>, String> {
    let mut r = Le(body);
    let start = r.u64()?;
    let end = r.u64()?;
    let uncompressed_size = r.u64()?;
    let crc = r.u32()?;
    let clen = r.u32()? as usize;
    if clen > 64 {
        return Err(format!("a compression name of {clen} bytes"));
    }
    let compression = r.take(clen)?;
    let records_len = r.u64()?;
    let records_at = 8 + 8 + 8 + 4 + 4 + clen + 8;
    if records_len > body_len.saturating_sub(records_at as u64) {
        return Err(format!(
            "its records ({records_len} bytes) run past the end of the chunk"
        ));
    }
    if uncompressed_size > MAX_CHUNK as u64 || records_len > MAX_CHUNK as u64 {
        return Err(format!(
            "implausible size ({uncompressed_size} bytes uncompressed, {records_len} compressed)"
        ));
    }
    Ok(ChunkHeader {
        start,
        end,
        uncompressed_size: uncompressed_size as usize,
        crc,
        compression,
        records_at,
        records_len: records_len as usize,
    })
}

/// Decompresses `data` (compressed with `h.compression`) into `out` and checks the CRC.
fn decompress(
    h: &ChunkHeader<'_>,
    data: &[u8],
    out: &mut Vec<u8>,
) -> std::result::Result<(), String> {
    out.clear();
    match h.compression {
        b"zstd" => {
            out.reserve(h.uncompressed_size);
            let n = zstd::bulk::Decompressor::new()
                .and_then(|mut d| d.decompress_to_buffer(data, out))
                .map_err(|e| format!("zstd: {e}"))?;
            if n != h.uncompressed_size {
                return Err(format!(
                    "decompressed to {n} bytes, the chunk says {}",
                    h.uncompressed_size
                ));
            }
        }
        b"lz4" => {
            use std::io::Read;
            let mut d = lz4::Decoder::new(data).map_err(|e| format!("lz4: {e}"))?;
            // Grows with the data actually decoded, never past the declared size + 1.
            (&mut d)
                .take(h.uncompressed_size as u64 + 1)
                .read_to_end(out)
                .map_err(|e| format!("lz4: {e}"))?;
            if out.len() != h.uncompressed_size {
                return Err(format!(
                    "decompressed to {} bytes, the chunk says {}",
                    out.len(),
                    h.uncompressed_size
                ));
            }
        }
        b"" => {
            if data.len() != h.uncompressed_size {
                return Err(format!(
                    "{} bytes of records, the chunk says {}",
                    data.len(),
                    h.uncompressed_size
                ));
            }
            out.extend_from_slice(data);
        }
        other => {
            return Err(format!(
                "unsupported compression `{}`",
                String::from_utf8_lossy(other)
            ))
        }
    }
    if h.crc != 0 {
        let got = crc32fast::hash(out);
        if got != h.crc {
            return Err(format!("CRC {got:08x}, the chunk says {:08x}", h.crc));
        }
    }
    Ok(())
}

/// A decoded chunk on its way to the parsing thread.
pub(super) struct Decoded {
    /// Byte offset in the file (indexed walk) or number (linear walk, from 1).
    pub at: u64,
    pub start: u64,
    pub end: u64,
    pub records: Vec<u8>,
    /// No message of a later chunk has a log time before this (as far as is known).
    pub bound: u64,
}

/// What the walking thread sends.
pub(super) enum Item {
    Chunk(Decoded),
    /// A schema, channel or message record outside chunks (linear walk).
    Record(u8, Vec<u8>),
    /// A chunk that could not be used: where, its time span, why.
    BadChunk {
        at: u64,
        start: u64,
        end: u64,
        why: String,
    },
    /// The linear walk cannot read further.
    Stuck(String),
    /// The linear walk reached the data end record.
    DataEnd,
}

/// Buffers handed back by the parsing thread for reuse.
struct Spares(Receiver<Vec<u8>>);

impl Spares {
    fn get(&self) -> Vec<u8> {
        self.0.try_recv().unwrap_or_default()
    }
}

/// The indexed walk: reads `plan`'s chunks in order, sending each decoded (or why not).
fn walk_indexed(src: &Source, plan: &[ChunkIdx], tx: &SyncSender<Item>, spares: &Spares) {
    // bound[k]: the earliest start of the chunks after k.
    let mut bound = vec![u64::MAX; plan.len()];
    for k in (0..plan.len().saturating_sub(1)).rev() {
        bound[k] = bound[k + 1].min(plan[k + 1].start);
    }
    let mut compressed = Vec::new();
    let mut head = [0u8; 9 + 8 * 3 + 4 + 4 + 64 + 8];
    for (k, idx) in plan.iter().enumerate() {
        let mut records = spares.get();
        let item = match read_indexed_chunk(src, idx, &mut head, &mut compressed, &mut records) {
            Ok(()) => Item::Chunk(Decoded {
                at: idx.offset,
                start: idx.start,
                end: idx.end,
                records,
                bound: bound[k],
            }),
            Err(why) => Item::BadChunk {
                at: idx.offset,
                start: idx.start,
                end: idx.end,
                why,
            },
        };
        if tx.send(item).is_err() {
            return;
        }
    }
}

fn read_indexed_chunk(
    src: &Source,
    idx: &ChunkIdx,
    head: &mut [u8],
    compressed: &mut Vec<u8>,
    out: &mut Vec<u8>,
) -> std::result::Result<(), String> {
    let file_len = src.len();
    if idx
        .offset
        .checked_add(idx.length)
        .is_none_or(|e| e > file_len)
        || idx.length < 9
    {
        return Err("the index points past the end of the file".into());
    }
    let want = usize::try_from(idx.length)
        .unwrap_or(usize::MAX)
        .min(head.len());
    let n = read_full(src, idx.offset, &mut head[..want]).map_err(|e| e.to_string())?;
    let mut r = Le(&head[..n]);
    if r.take(1)?[0] != OP_CHUNK {
        return Err("the index does not point at a chunk".into());
    }
    let body_len = r.u64()?;
    if body_len.checked_add(9) != Some(idx.length) {
        return Err(format!(
            "the chunk is {} bytes long, the index says {}",
            body_len.saturating_add(9),
            idx.length
        ));
    }
    let h = chunk_header(r.0, body_len)?;
    if h.uncompressed_size as u64 != idx.uncompressed_size {
        return Err(format!(
            "the chunk says {} uncompressed bytes, the index {}",
            h.uncompressed_size, idx.uncompressed_size
        ));
    }
    if (h.start, h.end) != (idx.start, idx.end) {
        return Err(format!(
            "the chunk spans log time {}..{} ns, the index {}..{} ns",
            h.start, h.end, idx.start, idx.end
        ));
    }
    let at = idx.offset + 9 + h.records_at as u64;
    compressed.resize(h.records_len, 0);
    if read_full(src, at, compressed).map_err(|e| e.to_string())? != h.records_len {
        return Err("the chunk ends early".into());
    }
    decompress(&h, compressed, out)
}

/// The linear walk: every record from the start of the file with the sans-io reader.
fn walk_linear(src: &Source, tx: &SyncSender<Item>, spares: &Spares) {
    use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_emit_chunks(true)
            .with_record_length_limit(MAX_CHUNK),
    );
    let mut pos = 0u64;
    let mut chunk_no = 0u64;
    let send = |item: Item| tx.send(item).is_ok();
    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let buf = reader.insert(need.min(READ_STEP));
                match src.read_at(pos, buf) {
                    Ok(n) => {
                        pos += n as u64;
                        reader.notify_read(n);
                    }
                    Err(e) => {
                        send(Item::Stuck(e.to_string()));
                        return;
                    }
                }
            }
            Ok(LinearReadEvent::Record { opcode, data }) => {
                let ok = match opcode {
                    OP_CHUNK => {
                        chunk_no += 1;
                        let mut records = spares.get();
                        let parsed = chunk_header(data, data.len() as u64).and_then(|h| {
                            let d = &data[h.records_at..h.records_at + h.records_len];
                            decompress(&h, d, &mut records).map(|()| (h.start, h.end))
                        });
                        match parsed {
                            Ok((start, end)) => send(Item::Chunk(Decoded {
                                at: chunk_no,
                                start,
                                end,
                                records,
                                bound: start,
                            })),
                            Err(why) => {
                                let mut r = Le(data);
                                let start = r.u64().unwrap_or(0);
                                let end = r.u64().unwrap_or(0);
                                send(Item::BadChunk {
                                    at: chunk_no,
                                    start,
                                    end,
                                    why,
                                })
                            }
                        }
                    }
                    OP_SCHEMA | OP_CHANNEL | OP_MESSAGE => {
                        send(Item::Record(opcode, data.to_vec()))
                    }
                    OP_DATA_END => {
                        send(Item::DataEnd);
                        return;
                    }
                    _ => true,
                };
                if !ok {
                    return;
                }
            }
            Err(e) => {
                send(Item::Stuck(e.to_string()));
                return;
            }
        }
    }
}

/// The header record's profile, read with the sans-io reader.
pub(super) fn read_profile(src: &Source) -> std::result::Result<String, String> {
    use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_emit_chunks(true)
            .with_record_length_limit(1 << 20),
    );
    let mut pos = 0u64;
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| format!("cannot read the MCAP header: {e}"))? {
            LinearReadEvent::ReadRequest(need) => {
                let buf = reader.insert(need.min(READ_STEP));
                let n = src
                    .read_at(pos, buf)
                    .map_err(|e| format!("cannot read the MCAP header: {e}"))?;
                pos += n as u64;
                reader.notify_read(n);
            }
            LinearReadEvent::Record { opcode, data } => {
                if opcode != OP_HEADER {
                    break;
                }
                // Profile and library strings, both within the record.
                let mut r = Le(data);
                let mut string = || -> std::result::Result<String, String> {
                    let n = r.u32()? as usize;
                    let s = r.take(n)?;
                    String::from_utf8(s.to_vec()).map_err(|_| "a string that is not UTF-8".into())
                };
                let header = string().and_then(|p| string().map(|_| p));
                return header.map_err(|e| format!("cannot read the MCAP header: {e}"));
            }
        }
    }
    Err("no MCAP header record".into())
}

/// Which walk a scan takes.
pub(super) enum Plan {
    Indexed(Vec<ChunkIdx>),
    Linear,
}

/// One message found in a chunk: where its data is and its header.
#[derive(Clone, Copy)]
struct MsgRef {
    log: u64,
    publish: u64,
    sequence: u32,
    channel: u16,
    at: u32,
    len: u32,
}

/// A chunk held for the merge.
struct Held {
    records: Vec<u8>,
    msgs: Vec<MsgRef>,
    next: usize,
}

/// The parsing side of a scan: channels, the chunks held for the merge, counts.
struct Parser<'f> {
    path: &'f Path,
    part: u16,
    indexed: bool,
    channels: Vec<Option<Arc<ChannelInfo>>>,
    schemas: BTreeMap<u16, (String, String, Vec<u8>)>,
    held: Vec<Held>,
    held_bytes: usize,
    recycle: Sender<Vec<u8>>,
    /// Messages parsed out of chunks (for the damage texts of the linear walk).
    parsed: u64,
    unknown_channel: u64,
    last_log: u64,
}

impl Parser<'_> {
    fn channel_record(&mut self, op: u8, body: &[u8]) -> std::result::Result<(), String> {
        use mcap::records::Record;
        match mcap::parse_record(op, body).map_err(|e| e.to_string())? {
            Record::Schema { header, data } => {
                self.schemas
                    .insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            Record::Channel(c) => {
                let (name, enc, data) = self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
                let id = c.id as usize;
                if self.channels.len() <= id {
                    self.channels.resize(id + 1, None);
                }
                self.channels[id] = Some(Arc::new(ChannelInfo {
                    part: self.part,
                    id: c.id,
                    topic: c.topic,
                    message_encoding: c.message_encoding,
                    schema_name: name,
                    schema_encoding: enc,
                    schema_data: data,
                    metadata: c.metadata,
                }));
            }
            _ => {}
        }
        Ok(())
    }

    /// Walks a chunk's records: channels and schemas at once (linear walk), the messages
    /// listed (in log-time order) for the merge.
    fn add_chunk(&mut self, records: Vec<u8>) -> std::result::Result<(), String> {
        let mut msgs = Vec::new();
        let mut r = Le(&records);
        let total = records.len();
        while !r.0.is_empty() {
            let op = r.take(1)?[0];
            let len = usize::try_from(r.u64()?).map_err(|e| e.to_string())?;
            let body = r.take(len)?;
            match op {
                OP_MESSAGE => {
                    let at = total - r.0.len() - len;
                    let mut m = Le(body);
                    let channel = m.u16()?;
                    let sequence = m.u32()?;
                    let log = m.u64()?;
                    let publish = m.u64()?;
                    msgs.push(MsgRef {
                        log,
                        publish,
                        sequence,
                        channel,
                        at: (at + 22) as u32,
                        len: (len - 22) as u32,
                    });
                }
                OP_SCHEMA | OP_CHANNEL if !self.indexed => self.channel_record(op, body)?,
                _ => {}
            }
        }
        self.parsed += msgs.len() as u64;
        if !msgs.windows(2).all(|w| w[0].log <= w[1].log) {
            msgs.sort_by_key(|m| m.log);
        }
        if msgs.is_empty() {
            let _ = self.recycle.send(records);
            return Ok(());
        }
        self.held_bytes += records.capacity();
        self.held.push(Held {
            records,
            msgs,
            next: 0,
        });
        Ok(())
    }

    /// Hands on, in log-time order, every held message up to `bound` (all with `u64::MAX`),
    /// and more while the held chunks exceed [`HELD_BYTES`].
    fn emit(
        &mut self,
        bound: u64,
        report: &mut ScanReport,
        f: &mut dyn FnMut(BagMessage<'_>) -> Result<()>,
    ) -> Result<()> {
        loop {
            // The held chunk with the earliest next message (the earlier chunk on a tie).
            let mut best: Option<(usize, u64)> = None;
            for (i, h) in self.held.iter().enumerate() {
                let t = h.msgs[h.next].log;
                if best.is_none_or(|(_, b)| t < b) {
                    best = Some((i, t));
                }
            }
            let Some((i, t)) = best else { return Ok(()) };
            if t > bound && self.held_bytes <= HELD_BYTES {
                return Ok(());
            }
            // Up to the next chunk's next message (or the bound), this chunk goes alone.
            let other = self
                .held
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(j, h)| (h.msgs[h.next].log, j))
                .min();
            let limit = match other {
                // On a tie the earlier chunk (lower index) goes first.
                Some((o, j)) => {
                    if j < i {
                        o.saturating_sub(1)
                    } else {
                        o
                    }
                }
                None => u64::MAX,
            };
            let limit = if self.held_bytes > HELD_BYTES {
                limit
            } else {
                limit.min(bound)
            };
            let h = &mut self.held[i];
            let mut first = true;
            while h.next < h.msgs.len() {
                let m = h.msgs[h.next];
                if m.log > limit && !first {
                    break;
                }
                first = false;
                h.next += 1;
                if m.log < self.last_log {
                    report.unordered += 1;
                }
                self.last_log = self.last_log.max(m.log);
                let Some(Some(ch)) = self.channels.get(m.channel as usize) else {
                    if !self.indexed {
                        self.unknown_channel += 1;
                    }
                    continue;
                };
                report.messages += 1;
                f(BagMessage {
                    channel: ch,
                    sequence: m.sequence,
                    log_time_ns: m.log,
                    publish_time_ns: m.publish,
                    data: &h.records[m.at as usize..m.at as usize + m.len as usize],
                })?;
            }
            if h.next == h.msgs.len() {
                let done = self.held.remove(i);
                self.held_bytes -= done.records.capacity();
                let _ = self.recycle.send(done.records);
            }
        }
    }
}

/// Runs a scan: the walk on a second thread, the parsing and `f` on this one.
pub(super) fn run(
    src: &Source,
    path: &Path,
    part: u16,
    plan: Plan,
    channels: BTreeMap<u16, ChannelInfo>,
    report: &mut ScanReport,
    f: &mut dyn FnMut(BagMessage<'_>) -> Result<()>,
) -> Result<()> {
    let indexed = matches!(plan, Plan::Indexed(_));
    let (tx, rx) = sync_channel::<Item>(QUEUE);
    let (recycle, spare_rx) = std::sync::mpsc::channel::<Vec<u8>>();
    let mut table: Vec<Option<Arc<ChannelInfo>>> = Vec::new();
    for (id, mut c) in channels {
        c.part = part;
        let id = id as usize;
        if table.len() <= id {
            table.resize(id + 1, None);
        }
        table[id] = Some(Arc::new(c));
    }
    std::thread::scope(|s| {
        let walker = s.spawn(move || {
            let spares = Spares(spare_rx);
            let what = "walking the records";
            let r = guard_mcap(path, what, || {
                match &plan {
                    Plan::Indexed(p) => walk_indexed(src, p, &tx, &spares),
                    Plan::Linear => walk_linear(src, &tx, &spares),
                }
                Ok(())
            });
            if let Err(e) = r {
                let _ = tx.send(Item::Stuck(e.to_string()));
            }
        });
        let mut p = Parser {
            path,
            part,
            indexed,
            channels: table,
            schemas: BTreeMap::new(),
            held: Vec::new(),
            held_bytes: 0,
            recycle,
            parsed: 0,
            unknown_channel: 0,
            last_log: 0,
        };
        let r = consume(&mut p, rx, report, f);
        // The walker stops at its next send once the receiver is gone.
        let _ = walker.join();
        r
    })
}

fn consume(
    p: &mut Parser<'_>,
    rx: Receiver<Item>,
    report: &mut ScanReport,
    f: &mut dyn FnMut(BagMessage<'_>) -> Result<()>,
) -> Result<()> {
    let mut saw_end = false;
    let mut stuck = false;
    for item in rx.iter() {
        match item {
            Item::Chunk(d) => {
                let bound = d.bound;
                if let Err(why) = p.add_chunk(d.records) {
                    report
                        .damage
                        .push(chunk_damage(p.indexed, d.at, d.start, d.end, &why));
                }
                p.emit(bound, report, f)?;
            }
            Item::BadChunk {
                at,
                start,
                end,
                why,
            } => report
                .damage
                .push(chunk_damage(p.indexed, at, start, end, &why)),
            Item::Record(OP_MESSAGE, body) => {
                // A message outside any chunk: a chunk of its own.
                let mut rec = Vec::with_capacity(body.len() + 9);
                rec.push(OP_MESSAGE);
                rec.extend_from_slice(&(body.len() as u64).to_le_bytes());
                rec.extend_from_slice(&body);
                let log = Le(body.get(6..14).unwrap_or(&[])).u64().unwrap_or(0);
                if let Err(why) = p.add_chunk(rec) {
                    report.damage.push(Damage(format!(
                        "a message record outside the chunks is damaged ({why}); skipped"
                    )));
                }
                p.emit(log, report, f)?;
            }
            Item::Record(op, body) => {
                if let Err(why) = p.channel_record(op, &body) {
                    report.damage.push(Damage(format!(
                        "a schema or channel record is damaged ({why}); skipped"
                    )));
                }
            }
            Item::Stuck(e) => {
                p.emit(u64::MAX, report, f)?;
                report.damage.push(Damage(format!(
                    "cannot read past {} messages ({e}): the file is truncated or corrupt \
                     from there on",
                    p.parsed
                )));
                stuck = true;
            }
            Item::DataEnd => saw_end = true,
        }
    }
    p.emit(u64::MAX, report, f)?;
    if !p.indexed {
        if !saw_end && !stuck {
            report.damage.push(Damage(format!(
                "the data section ends without its end record after {} messages: the file \
                 is truncated",
                p.parsed
            )));
        }
        if p.unknown_channel > 0 {
            report.damage.push(Damage(format!(
                "{} messages refer to channels never defined; skipped",
                p.unknown_channel
            )));
        }
    }
    if report.unordered > 0 {
        log::info!(
            "{}: {} messages handed on out of log-time order (chunks overlapping by more \
             than the merge holds)",
            p.path.display(),
            report.unordered
        );
    }
    Ok(())
}

fn chunk_damage(indexed: bool, at: u64, start: u64, end: u64, why: &str) -> Damage {
    if indexed {
        Damage(format!(
            "chunk at byte {at} (log time {start}..{end} ns) is damaged ({why}); its messages \
             are skipped"
        ))
    } else {
        Damage(format!(
            "chunk {at} (log time {start}..{end} ns) is damaged ({why}); its messages are \
             skipped"
        ))
    }
}
