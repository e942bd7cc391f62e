#!/usr/bin/env python3
"""Structure check of MCAP files with the Python `mcap` reader and by hand from the bytes.

  mcapcheck.py NEW.mcap REFERENCE.mcap   check both, then compare NEW with REFERENCE

Each file: opened with `make_reader(..., validate_crcs=True)`; its summary (schemas,
channels, statistics, chunk indexes) against the messages an indexed read gives; the
indexed read in log-time order against a non-indexed stream read in file order (the
same messages; the stream read validates the chunk CRCs and the
data-section CRC); and by hand: the data-section and summary CRCs, every chunk index
against its chunk record (offset, length, sizes, compression, time bounds, uncompressed
CRC), every message index entry against the message record it points to, every summary
offset against the group of records it names. Then NEW and REFERENCE must have the same
header, schemas, channels, statistics (but the chunk sizes) and messages (channel, sequence,
log and publish time, bytes), in the same order.

Prints a JSON line (message, chunk and message-index counts of NEW) on stdout; exit status
1 with a message on stderr when a check fails.
"""
import io
import json
import struct
import sys
import zlib
from collections import Counter

import lz4.frame
import zstandard
from mcap.reader import NonSeekingReader, make_reader

MAGIC = b"\x89MCAP0\r\n"


def fail(msg):
    print(f"mcapcheck: {msg}", file=sys.stderr)
    sys.exit(1)


def u16(b, o):
    return struct.unpack_from("<H", b, o)[0]


def u32(b, o):
    return struct.unpack_from("<I", b, o)[0]


def u64(b, o):
    return struct.unpack_from("<Q", b, o)[0]


def walk(b, start, end):
    """(offset, opcode, content) of the records in b[start:end]."""
    o = start
    while o < end:
        op, n = b[o], u64(b, o + 1)
        yield o, op, b[o + 9:o + 9 + n]
        o += 9 + n
    if o != end:
        fail(f"records overrun their section: {o} != {end}")


def check_file(path):
    with open(path, "rb") as f:
        b = f.read()
    if not (b.startswith(MAGIC) and b.endswith(MAGIC)):
        fail(f"{path}: no MCAP magic at both ends")
    # Footer, summary CRC, data end and data-section CRC, by hand.
    fo = len(b) - 8 - 29
    if b[fo] != 0x02 or u64(b, fo + 1) != 20:
        fail(f"{path}: no footer before the closing magic")
    summary_start, offsets_start, summary_crc = u64(b, fo + 9), u64(b, fo + 17), u32(b, fo + 25)
    if summary_crc == 0 or zlib.crc32(b[summary_start:fo + 25]) != summary_crc:
        fail(f"{path}: summary CRC {summary_crc:#x} does not match")
    de = summary_start - 13
    if b[de] != 0x0F or u64(b, de + 1) != 4:
        fail(f"{path}: no data end record before the summary")
    if u32(b, de + 9) == 0 or zlib.crc32(b[:de]) != u32(b, de + 9):
        fail(f"{path}: data section CRC does not match")
    # Summary offsets: each names the group of records of its opcode.
    groups = [(c[0], u64(c, 1), u64(c, 9)) for _, op, c in walk(b, offsets_start, fo) if op == 0x0E]
    covered = summary_start
    for opcode, start, length in groups:
        if start != covered:
            fail(f"{path}: summary group {opcode:#x} starts at {start}, expected {covered}")
        ops = {op for _, op, _ in walk(b, start, start + length)}
        if ops != {opcode}:
            fail(f"{path}: summary group {opcode:#x} holds records {ops}")
        covered = start + length
    if covered != offsets_start or {g[0] for g in groups} != {0x03, 0x04, 0x0B, 0x08}:
        fail(f"{path}: summary groups {groups} do not cover the summary")

    reader = make_reader(io.BytesIO(b), validate_crcs=True)
    header = reader.get_header()
    summary = reader.get_summary()
    if summary is None or summary.statistics is None:
        fail(f"{path}: no summary or no statistics")
    indexed = [(c.id, m.sequence, m.log_time, m.publish_time, bytes(m.data))
               for _, c, m in reader.iter_messages(log_time_order=True)]
    stream = [(c.id, m.sequence, m.log_time, m.publish_time, bytes(m.data))
              for _, c, m in NonSeekingReader(io.BytesIO(b), validate_crcs=True).iter_messages()]
    if sorted(indexed) != sorted(stream):
        fail(f"{path}: the indexed read ({len(indexed)} messages) differs from the stream read "
             f"({len(stream)})")
    if any(a[2] > c[2] for a, c in zip(indexed, indexed[1:])):
        fail(f"{path}: the indexed read in log-time order is not in log-time order")
    # File order from here on.
    indexed = stream
    st = summary.statistics
    counts = Counter(m[0] for m in indexed)
    times = [m[2] for m in indexed]
    if (st.message_count != len(indexed) or dict(st.channel_message_counts) != dict(counts)
            or st.chunk_count != len(summary.chunk_indexes)
            or st.schema_count != len(summary.schemas) or st.channel_count != len(summary.channels)
            or (times and (st.message_start_time, st.message_end_time) != (min(times), max(times)))):
        fail(f"{path}: statistics {st} disagree with the messages read")

    # Chunk indexes against the chunks, message indexes against the messages.
    n_index = 0
    in_chunks = 0
    for ci in summary.chunk_indexes:
        o = ci.chunk_start_offset
        if b[o] != 0x06 or 9 + u64(b, o + 1) != ci.chunk_length:
            fail(f"{path}: chunk index at {o}: no chunk of length {ci.chunk_length} there")
        start, end, usize, ucrc = u64(b, o + 9), u64(b, o + 17), u64(b, o + 25), u32(b, o + 33)
        clen = u32(b, o + 37)
        comp = b[o + 41:o + 41 + clen].decode()
        csize = u64(b, o + 41 + clen)
        data = b[o + 49 + clen:o + 49 + clen + csize]
        if (start, end, usize, comp, csize) != (ci.message_start_time, ci.message_end_time,
                                                ci.uncompressed_size, ci.compression,
                                                ci.compressed_size):
            fail(f"{path}: chunk at {o} disagrees with its index")
        if o + 49 + clen + csize != o + ci.chunk_length:
            fail(f"{path}: chunk at {o}: records do not end the record")
        raw = {"zstd": zstandard.ZstdDecompressor().decompressobj().decompress,
               "lz4": lz4.frame.decompress, "": bytes}[comp](data)
        if len(raw) != usize or zlib.crc32(raw) != ucrc:
            fail(f"{path}: chunk at {o}: uncompressed size or CRC does not match")
        msgs = {off: (u16(c, 0), u64(c, 6)) for off, op, c in walk(raw, 0, len(raw)) if op == 0x05}
        in_chunks += len(msgs)
        pointed = set()
        mi_start = o + ci.chunk_length
        if min(ci.message_index_offsets.values(), default=mi_start) != mi_start:
            fail(f"{path}: chunk at {o}: message indexes do not follow it")
        for ch, mo in ci.message_index_offsets.items():
            if b[mo] != 0x07 or u16(b, mo + 9) != ch:
                fail(f"{path}: no message index of channel {ch} at {mo}")
            n = u32(b, mo + 11) // 16
            for k in range(n):
                t, off = u64(b, mo + 15 + 16 * k), u64(b, mo + 23 + 16 * k)
                if msgs.get(off) != (ch, t):
                    fail(f"{path}: index entry ({t}, {off}) of channel {ch} points at no such message")
                pointed.add(off)
            n_index += 1
        mi_end = max((mo + 9 + u64(b, mo + 1) for mo in ci.message_index_offsets.values()),
                     default=mi_start)
        if mi_end - mi_start != ci.message_index_length:
            fail(f"{path}: chunk at {o}: message index length {ci.message_index_length}")
        if pointed != set(msgs):
            fail(f"{path}: chunk at {o}: {len(msgs)} messages, {len(pointed)} indexed")
        if msgs and (start, end) != (min(t for _, t in msgs.values()), max(t for _, t in msgs.values())):
            fail(f"{path}: chunk at {o}: time bounds do not match its messages")
    if in_chunks != len(indexed):
        fail(f"{path}: {in_chunks} messages in chunks, {len(indexed)} read")
    schemas = sorted((s.id, s.name, s.encoding, bytes(s.data)) for s in summary.schemas.values())
    channels = sorted((c.id, c.schema_id, c.topic, c.message_encoding, sorted(c.metadata.items()))
                      for c in summary.channels.values())
    stats = (st.message_count, st.schema_count, st.channel_count, st.attachment_count,
             st.metadata_count, st.chunk_count, st.message_start_time, st.message_end_time,
             sorted(st.channel_message_counts.items()))
    return {
        "header": (header.profile, header.library), "schemas": schemas, "channels": channels,
        "stats": stats, "messages": indexed, "chunks": len(summary.chunk_indexes),
        "message_indexes": n_index,
        "compression": sorted({ci.compression for ci in summary.chunk_indexes}),
    }


def main():
    if len(sys.argv) != 3:
        fail(__doc__)
    new, ref = check_file(sys.argv[1]), check_file(sys.argv[2])
    for key in ["header", "schemas", "channels", "stats", "compression"]:
        if new[key] != ref[key]:
            fail(f"{key} differ:\n  new: {new[key]}\n  reference: {ref[key]}")
    if new["messages"] != ref["messages"]:
        diff = next(i for i, (a, c) in enumerate(zip(new["messages"] + [None], ref["messages"] + [None]))
                    if a != c)
        fail(f"messages differ from the {diff}th on ({len(new['messages'])} against "
             f"{len(ref['messages'])})")
    print(json.dumps({"messages": len(new["messages"]), "chunks": new["chunks"],
                      "message_indexes": new["message_indexes"],
                      "compression": new["compression"]}))


if __name__ == "__main__":
    main()
