"""Laying out an indexed MCAP file of one schema and one channel, with zstd chunks compressed
at a chosen level, from the mcap library's own record classes. Used by
:func:`ingest.write_mcap`.

Why not ``mcap.writer.Writer``: it compresses every chunk with ``zstandard.compress`` at
zstd's default level 3 and offers no level. Float64 bench samples compress little at any level
(81 MB at level 3, 91 MB at level -1, for the 115 MB of the ingest benchmark), but decompress
three times faster at -1 (0.086 s against 0.244 s for those 115 MB on this project's machine,
one thread): for a file read far more often than written, the read is what counts
(benchmarks/RESULTS.md, Ingest). The records and their byte layout are the library's
(``mcap.records``); only the choice of compressor differs.

Integrity: each chunk is one zstd frame with its content checksum (XXH64 of the uncompressed
records), which every zstd decoder verifies, so a damaged chunk is an error for any reader.
The chunk record's CRC-32 field is left 0, which the MCAP specification defines as "not
computed": it would check the same bytes a second time at a quarter of XXH64's speed.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterable, Mapping
from typing import BinaryIO

import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"

#: zstd level of the chunks :func:`write_single_channel` writes by default (see the module
#: docstring for the measurement behind it).
DEFAULT_ZSTD_LEVEL = -1


def write_single_channel(
    out: BinaryIO,
    *,
    profile: str,
    library: str,
    metadata: Mapping[str, Mapping[str, str]],
    schema: Schema,
    channel: Channel,
    messages: Iterable[tuple[int, int, bytes]],
    chunk_size: int = 1 << 20,
    zstd_level: int = DEFAULT_ZSTD_LEVEL,
) -> None:
    """Write a whole MCAP file: header, metadata records, schema and channel, the messages in
    zstd chunks each followed by its message index, then the summary (schema, channel,
    statistics, chunk indexes, metadata indexes), summary offsets and footer.

    Parameters
    ----------
    out : binary file
        Positioned at the start of an empty file.
    profile, library : str
        The header's fields.
    metadata : mapping
        Metadata record name -> its string map, written before the data.
    schema, channel : mcap.records.Schema, mcap.records.Channel
        The one schema and the channel of every message (``channel.schema_id == schema.id``).
    messages : iterable of (log_time, sequence, payload)
        In log-time order; log time in ns, also used as the publish time.
    chunk_size : int
        A chunk is closed once its uncompressed records reach this many bytes.
    zstd_level : int
        zstd compression level of the chunks (negative levels are zstd's fast modes).
    """
    if channel.schema_id != schema.id:
        raise ValueError("the channel must use the schema given")
    compressor = zstandard.ZstdCompressor(level=zstd_level, write_checksum=True)
    builder = RecordBuilder()
    offset = 0  # bytes written to ``out`` so far

    def flush() -> int:
        nonlocal offset
        data = builder.end()
        out.write(data)
        offset += len(data)
        return len(data)

    out.write(MAGIC)
    offset = len(MAGIC)
    Header(profile=profile, library=library).write(builder)
    flush()
    metadata_indexes = []
    for name, values in metadata.items():
        start = offset
        Metadata(name=name, metadata=dict(values)).write(builder)
        metadata_indexes.append(MetadataIndex(offset=start, length=flush(), name=name))
    schema.write(builder)
    channel.write(builder)
    flush()

    chunk_indexes: list[ChunkIndex] = []
    records = RecordBuilder()
    index: list[tuple[int, int]] = []
    count = 0
    first_time = last_time = None

    def close_chunk() -> None:
        nonlocal index
        data = records.end()
        compressed = compressor.compress(data)
        start = offset
        Chunk(compression="zstd", data=compressed, message_start_time=index[0][0],
              message_end_time=max(t for t, _ in index), uncompressed_crc=0,
              uncompressed_size=len(data)).write(builder)
        length = flush()
        index_start = offset
        MessageIndex(channel_id=channel.id, records=index).write(builder)
        chunk_indexes.append(ChunkIndex(
            message_start_time=index[0][0], message_end_time=max(t for t, _ in index),
            chunk_start_offset=start, chunk_length=length,
            message_index_offsets={channel.id: index_start}, message_index_length=flush(),
            compression="zstd", compressed_size=len(compressed), uncompressed_size=len(data)))
        index = []

    for log_time, sequence, payload in messages:
        if index and records.count >= chunk_size:
            close_chunk()
        index.append((log_time, records.count))
        Message(channel_id=channel.id, sequence=sequence, log_time=log_time,
                publish_time=log_time, data=payload).write(records)
        count += 1
        first_time = log_time if first_time is None else min(first_time, log_time)
        last_time = log_time if last_time is None else max(last_time, log_time)
    if index:
        close_chunk()
    DataEnd(data_section_crc=0).write(builder)
    flush()

    summary_start = offset
    summary = bytearray()
    groups = []
    for opcode, group in ((Opcode.SCHEMA, [schema]), (Opcode.CHANNEL, [channel]),
                          (Opcode.STATISTICS, [Statistics(
                              message_count=count, schema_count=1, channel_count=1,
                              attachment_count=0, metadata_count=len(metadata_indexes),
                              chunk_count=len(chunk_indexes),
                              message_start_time=first_time or 0,
                              message_end_time=last_time or 0,
                              channel_message_counts={channel.id: count})]),
                          (Opcode.CHUNK_INDEX, chunk_indexes),
                          (Opcode.METADATA_INDEX, metadata_indexes)):
        if not group:
            continue
        for record in group:
            record.write(builder)
        data = builder.end()
        groups.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + len(summary),
                                    group_length=len(data)))
        summary += data
    summary_offset_start = summary_start + len(summary)
    for group in groups:
        group.write(builder)
    summary += builder.end()
    # the footer's CRC covers the summary and the footer's own fields before it
    crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start,
                                 summary_offset_start), zlib.crc32(summary))
    out.write(summary)
    Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
           summary_crc=crc).write(builder)
    out.write(builder.end())
    out.write(MAGIC)
