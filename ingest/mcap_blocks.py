"""Reading a file written by :func:`ingest.write_mcap` the short way: its rows are placed by
the message index before any chunk is decompressed, and the reading threads put each chunk's
samples into the preallocated columns themselves: decompressed straight into them for blocks
of ``STREAM_MIN_BLOCK`` samples or more (write_mcap's default block fills a chunk), else
decompressed into a buffer and copied. Used by :mod:`ingest.mcap` for a whole
(unwindowed) read of one ``clutchbench.block/1`` channel; any file not laid out as described
below is read by the general chunk reader (:func:`ingest.mcap_chunks._indexed_messages`),
which gives the same Recording (``tests/test_mcap.py``).

Why: with the general reader the calling thread copies every sample out of the decompressed
chunks while the two reading threads decompress, and that copy (into freshly mapped pages,
which the kernel zeroes first) was the longest of the three: the read waited on it. Here the
reading threads place what they decompress and scan the rows they placed while those are in
cache (:class:`_AxisScan`), and the calling thread only feeds the fingerprint.

What the file must be, all checked from the index and the headers (else the general reader):

* every chunk selected has a message index for the channel, and its entries, in offset order,
  tile the chunk's records exactly: message ``i`` at ``i * L`` bytes, where
  ``L = 9 + 22 + 16 + 8 * block * (m + 1)`` is the record of a full block of ``block`` samples
  (``9 + 22 + 32 + 8 * block * m`` with regular time, which the schema then says)
  (``block`` from the ``clutchbench.recording`` metadata record, ``m`` channel columns from the
  schema); only the very last message of the file may be shorter;
* each message record's opcode, length, channel id and log time, and its block header (magic,
  ``m``, sample count), agree with that. A disagreement found while copying (an index that does
  not describe its chunk) abandons this path and the general reader, which does not use the
  message index, reads the file from the start; a chunk that does not decompress or check is
  an error naming its offset on either path.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import os
import struct
import zlib

import numpy as np
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.stream_reader import zstandard

from ingest.filehash import Fingerprint
from ingest.mcap_chunks import (ChunkLoader, _selected_chunks, _why, in_file_order,
                                 zstd_decompressor)
from ingest.mcap_collect import _Topic
from ingest.mcap_layouts import (_BLOCK_HEAD, _BLOCK_MAGIC, _REGULAR_HEAD_SIZE, _REGULAR_MAGIC,
                                  BLOCK_ENCODING, _block_layout, decode_block,
                                  regular_parameters, regular_time)
from ingest.recording import IngestError

_RECORD_HEAD = struct.Struct("<BQHIQQ")  # opcode, length; channel, sequence, log, publish time
_HEAD = _RECORD_HEAD.size + _BLOCK_HEAD.size  # 47 bytes before a block's first float64
_REGULAR_HEAD = _RECORD_HEAD.size + _REGULAR_HEAD_SIZE  # 63 with regular time (k0, d)
_INDEX_HEAD = struct.Struct("<BQHI")  # message index: opcode, length, channel id, entries length


class _NotAsPlanned(Exception):
    """A chunk's records are not what its message index and the block size say."""


class _Plan:
    """Where every chunk's rows go: per chunk (in file order) its first row (``rows_at``, one
    more entry = the total), its messages (``counts``), the rows of its last message
    (``last_rows``) and the messages' log times (``logs``). ``regular``: the blocks carry
    their time as ``(k0, d)`` (magic ``CBR1``), so a record holds ``width - 1`` arrays after a
    ``head`` of 63 bytes, else ``width`` arrays after 47."""

    def __init__(self, chunks, rows_at, counts, last_rows, logs, block, width, regular=False):
        self.chunks, self.rows_at, self.counts, self.last_rows = chunks, rows_at, counts, last_rows
        self.logs, self.block, self.width, self.regular = logs, block, width, regular
        self.head, self.stored = _record_shape(width, regular)
        self.record = self.head + 8 * block * self.stored


def _record_shape(width: int, regular: bool) -> tuple[int, int]:
    """(bytes before the first array, arrays stored) of a block message record."""
    return (_REGULAR_HEAD, width - 1) if regular else (_HEAD, width)


def plan_block_rows(fd: int, summary, channel, block: int, width: int,
                    regular: bool = False) -> _Plan | None:
    """The rows of each chunk of ``channel``, from the message indexes; None if the file is not
    laid out as the module docstring says (the general reader then reads it). ``regular``:
    the schema says the blocks carry regular time."""
    if block < 1 or regular and width < 2:
        return None
    chunks = sorted(_selected_chunks(summary, {channel.topic}, None, None),
                    key=lambda ci: ci.chunk_start_offset)
    if not chunks or any(channel.id not in ci.message_index_offsets for ci in chunks):
        return None
    head_size, stored = _record_shape(width, regular)
    record = head_size + 8 * block * stored
    counts, logs, rows_at, last_rows = [], [], [], []
    row = 0
    for k, ci in enumerate(chunks):
        at = ci.message_index_offsets[channel.id]
        head = os.pread(fd, _INDEX_HEAD.size, at)
        if len(head) < _INDEX_HEAD.size:
            return None
        op, length, cid, size = _INDEX_HEAD.unpack(head)
        if op != Opcode.MESSAGE_INDEX or cid != channel.id or size % 16 or size + 6 != length:
            return None
        body = os.pread(fd, size, at + _INDEX_HEAD.size)
        if len(body) != size or not size:
            return None
        entries = np.frombuffer(body, dtype=[("log", "<u8"), ("offset", "<u8")])
        n = len(entries)
        entries = entries[np.argsort(entries["offset"], kind="stable")]  # file order
        if not np.array_equal(entries["offset"], np.arange(n, dtype=np.uint64) * record):
            return None
        tail = ci.uncompressed_size - (n - 1) * record  # bytes of the chunk's last message
        if k < len(chunks) - 1:
            if tail != record:
                return None
            last = block
        else:
            last, rest = divmod(tail - head_size, 8 * stored)
            if rest or not 1 <= last <= block:
                return None
        counts.append(n)
        last_rows.append(last)
        rows_at.append(row)
        row += (n - 1) * block + last
        logs.append(entries["log"])
    return _Plan(chunks, rows_at + [row], counts, last_rows, logs, block, width, regular)


def read_block_rows(fh, summary, channel, block: int, path, state, bar, validate_crcs) -> \
        _Topic | None:
    """All rows of the block channel ``channel``, copied by the reading threads into one
    :class:`ingest.mcap_collect._Topic`; None if the file is not laid out for it (then nothing
    of what was read is kept). Sets ``state["chunks_read"]``, ``state["decoded"]`` and
    ``state["fingerprint"]``."""
    schema = summary.schemas.get(channel.schema_id)
    if schema is None:
        return None
    layout = _block_layout(path, channel.topic, schema)
    width = len(layout.fields) + 1
    fd = fh.fileno()
    plan = plan_block_rows(fd, summary, channel, block, width, layout.time_form == "regular")
    if plan is None:
        return None
    total = plan.rows_at[-1]
    col = _Topic(channel.topic, layout, decode_block, total)
    table = col.table
    loader = ChunkLoader(fd, validate_crcs)
    scan = _AxisScan(table, total, len(plan.chunks))

    # large blocks are decompressed straight into the columns (a few calls per block); small
    # ones into a buffer and copied from there (a call per column and block would cost more)
    stream = block >= STREAM_MIN_BLOCK and zstandard is not None

    def place(k: int):  # in a reading thread: read, decompress, check and place chunk k
        rawbuf, raw, chunk = loader.read(plan.chunks[k])
        buf = None
        try:
            if stream and chunk.compression == "zstd":
                _stream_chunk(chunk, k, plan, channel.id, table, validate_crcs)
            else:
                data, buf = loader.decompress(chunk)
                _copy_chunk(data, k, plan, channel.id, table)
            scan.add(k, plan.rows_at[k], plan.rows_at[k + 1])  # its rows, still in cache
        except BaseException:
            loader.read_buffers.give(rawbuf)
            raise
        finally:
            if buf is not None:
                loader.chunk_buffers.give(buf)
        return rawbuf, raw

    state["chunks_read"] = len(plan.chunks)
    fingerprint: Fingerprint | None = Fingerprint(path)
    with contextlib.closing(in_file_order(place, list(range(len(plan.chunks))))) as placed:
        for k, fut in placed:
            ci = plan.chunks[k]
            try:
                rawbuf, raw = fut.result()
            except _NotAsPlanned:
                if bar is not None:
                    bar.reset()
                return None
            except Exception as exc:
                raise IngestError(path, f"chunk is corrupt ({_why(exc)})",
                                  where=f"byte {ci.chunk_start_offset}") from None
            if fingerprint is not None and not fingerprint.update_at(
                    fd, ci.chunk_start_offset, raw):
                fingerprint = None
            raw = None
            loader.read_buffers.give(rawbuf)
            if bar is not None:
                bar.update(plan.counts[k])
    if fingerprint is not None:
        state["fingerprint"] = fingerprint.finish(fd)
    col.n = total
    col.axis_facts = scan.facts(plan.rows_at)
    col.messages = sum(plan.counts)
    col.block_logs = np.concatenate(plan.logs).astype(np.int64).tolist()
    col.block_rows = list(itertools.chain.from_iterable(
        [block] * (n - 1) + [last] for n, last in zip(plan.counts, plan.last_rows)))
    state["decoded"] = col.messages
    return col


class _AxisScan:
    """The time steps, their least and greatest, and whether each value column has a NaN,
    computed by each reading thread for the chunk it has just placed (its rows still in
    cache), the step across each chunk boundary at the end: the checks after the read then
    skip those passes (:class:`ingest.data_checks.AxisFacts`)."""

    def __init__(self, table: np.ndarray, total: int, chunks: int):
        self.table = table
        self.time = table[:total, 0]
        self.step = np.empty(max(total - 1, 0))
        self.mins = np.full(chunks, np.inf)
        self.maxs = np.full(chunks, -np.inf)
        self.sums = np.zeros((chunks, table.shape[1] - 1))

    def add(self, k: int, a: int, b: int) -> None:
        """Chunk ``k``'s rows ``[a, b)`` are in place: the steps within them (each thread
        writes its own slots)."""
        if b - a > 1:
            step = self.step[a:b - 1]
            np.subtract(self.time[a + 1:b], self.time[a:b - 1], out=step)
            self.mins[k] = step.min()
            self.maxs[k] = step.max()
        with np.errstate(invalid="ignore", over="ignore"):  # inf + -inf: NaN, reported later
            self.sums[k] = np.add.reduce(self.table[a:b, 1:], axis=0)

    def facts(self, rows_at: list[int]) -> tuple:
        """``(step, step_min, step_max, nan_free per value column)`` once every chunk is in
        place; NaN min/max if a step is NaN (np.min / np.max propagate it)."""
        edges = np.asarray(rows_at[1:-1], dtype=np.intp)  # first row of every chunk but one
        edges = edges[edges > 0]
        if len(edges):
            self.step[edges - 1] = self.time[edges] - self.time[edges - 1]
            across = self.step[edges - 1]
            lo, hi = min(np.min(self.mins), across.min()), max(np.max(self.maxs), across.max())
            if np.isnan(across).any():
                lo = hi = math.nan
        else:
            lo, hi = np.min(self.mins), np.max(self.maxs)
        if not len(self.step):
            lo = hi = math.nan
        nan_free = np.isfinite(self.sums.sum(axis=0))
        return self.step, float(lo), float(hi), tuple(bool(v) for v in nan_free)


#: Blocks of at least this many samples are decompressed straight into the columns.
STREAM_MIN_BLOCK = 4096

def _check_head(head, i: int, rows: int, plan: _Plan, channel_id: int, log: int):
    """Message ``i``'s record head and block header against the plan (else _NotAsPlanned);
    for a regular block its ``(k0, d)``, else None."""
    op, length, cid, _, log_time, _ = _RECORD_HEAD.unpack_from(head, 0)
    magic, m, count = _BLOCK_HEAD.unpack_from(head, _RECORD_HEAD.size)
    if op != Opcode.MESSAGE or length != plan.head - 9 + 8 * rows * plan.stored or \
            cid != channel_id or log_time != log or \
            magic != (_REGULAR_MAGIC if plan.regular else _BLOCK_MAGIC) or \
            m + 1 != plan.width or count != rows:
        raise _NotAsPlanned(f"message {i} of the chunk does not match its message index "
                            f"(a {BLOCK_ENCODING} block of {rows} samples)")
    if not plan.regular:
        return None
    try:
        return regular_parameters(head, _RECORD_HEAD.size + _BLOCK_HEAD.size, rows)
    except ValueError as exc:  # the general reader says what is wrong, naming the chunk
        raise _NotAsPlanned(str(exc)) from None


def _stream_chunk(chunk, k: int, plan: _Plan, channel_id: int, table: np.ndarray,
                  validate_crc: bool) -> None:
    """Decompress zstd chunk ``k`` straight into ``table``: each message's 47-byte head (63 with
    regular time) into a scratch buffer (checked), then each of its arrays into its column's
    rows, as bytes (their little-endian float64 bits); regular time is computed into its rows.
    The frame must end exactly there (zstd then checks its content checksum); a stored chunk
    CRC is computed over the same bytes in order."""
    dctx = zstd_decompressor()
    n, last, block, width = plan.counts[k], plan.last_rows[k], plan.block, plan.width
    first = 1 if plan.regular else 0  # the first column stored in the record
    head = bytearray(plan.head)
    crc = 0 if validate_crc and chunk.uncompressed_crc else None
    r = plan.rows_at[k]
    with dctx.stream_reader(chunk.data, read_across_frames=True) as reader:

        def fill(view) -> None:
            got = 0
            while got < len(view):
                m = reader.readinto(view[got:])
                if not m:
                    raise McapError(f"chunk decompresses to fewer bytes than its header's "
                                    f"{chunk.uncompressed_size}")
                got += m

        for i in range(n):
            rows = block if i < n - 1 else last
            fill(memoryview(head))
            clock = _check_head(head, i, rows, plan, channel_id, int(plan.logs[k][i]))
            if clock is not None:
                regular_time(*clock, rows, out=table[r:r + rows, 0])
            if crc is not None:
                crc = zlib.crc32(head, crc)
            for j in range(first, width):
                piece = memoryview(table[r:r + rows, j].view(np.uint8))
                fill(piece)
                if crc is not None:
                    crc = zlib.crc32(piece, crc)
            r += rows
        if reader.read(1):
            raise McapError(f"chunk decompresses to more than its header's "
                            f"{chunk.uncompressed_size} bytes")
    if crc is not None and crc != chunk.uncompressed_crc:
        raise McapError(f"CRC mismatch (stored {chunk.uncompressed_crc:#010x}, computed "
                        f"{crc:#010x})")


def _copy_chunk(data, k: int, plan: _Plan, channel_id: int, table: np.ndarray) -> None:
    """Check chunk ``k``'s message records against the plan and copy its samples into
    ``table`` (rows ``plan.rows_at[k]`` on), as bytes: a record's head is 47 (or 63) bytes, so the
    float64s are not 8-byte aligned in the chunk, and the bytes are their little-endian bits.
    Regular time is computed into its rows."""
    n, last, block = plan.counts[k], plan.last_rows[k], plan.block
    record, head, stored = plan.record, plan.head, plan.stored
    first = 1 if plan.regular else 0  # the table column of the first array stored
    logs = plan.logs[k]
    view = memoryview(data)
    r = plan.rows_at[k]
    for i in range(n):
        rows = block if i < n - 1 else last
        clock = _check_head(view[i * record:i * record + head], i, rows, plan, channel_id,
                            int(logs[i]))
        if clock is not None:
            regular_time(*clock, rows, out=table[r + i * block:r + i * block + rows, 0])
    full = n - 1 if last < block else n
    if full:
        src = np.ndarray((full, stored, 8 * block), dtype=np.uint8, buffer=data,
                         offset=head, strides=(record, 8 * block, 1))
        for j in range(stored):
            table[r:r + full * block, first + j].view(np.uint8).reshape(full, 8 * block)[...] = \
                src[:, j, :]
        r += full * block
    if full < n:  # the file's last, shorter block
        src = np.ndarray((stored, 8 * last), dtype=np.uint8, buffer=data,
                         offset=full * record + head, strides=(8 * last, 1))
        for j in range(stored):
            table[r:r + last, first + j].view(np.uint8)[...] = src[j]
