//! The walking thread: reads the chunks (at the index's offsets, or linearly from the
//! start), decompresses and checks them, and sends them to the parsing thread.

use super::records::{
    chunk_header, decompress, read_full, ChunkIdx, Le, OP_CHANNEL, OP_CHUNK, OP_DATA_END,
    OP_MESSAGE, OP_SCHEMA, READ_STEP,
};
use super::MAX_CHUNK;
use crate::bag::file::Source;
use std::sync::mpsc::{Receiver, SyncSender};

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
pub(super) struct Spares(pub Receiver<Vec<u8>>);

impl Spares {
    fn get(&self) -> Vec<u8> {
        self.0.try_recv().unwrap_or_default()
    }
}

/// The indexed walk: reads `plan`'s chunks in order, sending each decoded (or why not).
pub(super) fn walk_indexed(
    src: &Source,
    plan: &[ChunkIdx],
    tx: &SyncSender<Item>,
    spares: &Spares,
) {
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

pub(super) fn read_indexed_chunk(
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
        .map_or(true, |e| e > file_len)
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
pub(super) fn walk_linear(src: &Source, tx: &SyncSender<Item>, spares: &Spares) {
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
