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

mod records;
mod thread;

pub(super) use records::{read_profile, read_summary};

use super::file::{guard_mcap, BagMessage, ChannelInfo, Damage, ScanReport, Source};
use crate::error::Result;
use records::{ChunkIdx, Le, OP_CHANNEL, OP_MESSAGE, OP_SCHEMA};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::mpsc::{sync_channel, Receiver, Sender};
use std::sync::Arc;
use thread::{walk_indexed, walk_linear, Item, Spares};

/// The largest chunk (compressed or not) or record accepted (bytes).
pub const MAX_CHUNK: usize = 1 << 30;
/// Decoded chunks that may wait between the two threads.
pub const QUEUE: usize = 2;
/// Decompressed bytes of the chunks held for the log-time merge before messages are handed
/// on regardless.
pub const HELD_BYTES: usize = 32 << 20;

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
                if best.map_or(true, |(_, b)| t < b) {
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
