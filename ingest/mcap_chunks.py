"""Where an MCAP file's messages come from: the chunks the index selects (read by two
threads, parsed in place, fingerprinted as they are consumed), the mcap library's
``iter_messages``, or record by record for an unindexed or truncated file. Used by
:mod:`ingest.mcap`.
"""

from __future__ import annotations

import collections
import concurrent.futures
import contextlib
import io
import itertools
import os
import struct
import threading
import zlib
from collections.abc import Iterator

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Header, Message, Metadata, Schema
from mcap.stream_reader import MAGIC_SIZE, StreamReader, breakup_chunk, lz4, zstandard

from ingest.filehash import Fingerprint
from ingest.mcap_collect import _BlockRun
from ingest.mcap_layouts import BLOCK_ENCODING
from ingest.recording import IngestError


def _selected_chunks(summary, selected, lo, hi) -> list:
    """Chunk indexes overlapping ``[lo, hi)`` (ns) that may hold a selected topic: the same
    choice as the mcap library's ``_chunks_matching_topics`` (a chunk without message indexes
    may hold anything)."""
    ids = {ch.id for ch in summary.channels.values() if ch.topic in selected}
    out = []
    for ci in summary.chunk_indexes:
        if lo is not None and ci.message_end_time < lo:
            continue
        if hi is not None and ci.message_start_time >= hi:
            continue
        if ci.message_index_offsets and not ids & set(ci.message_index_offsets):
            continue
        out.append(ci)
    return out


def _indexed_messages(fh, summary, selected, lo, hi, validate_crcs, path, state) -> Iterator:
    """Messages of the selected topics with ``lo <= log_time < hi`` (ns), through the index.

    The chunks read are those whose ``[message_start_time, message_end_time]`` overlaps the
    window and whose message index lists a selected channel: the selection
    ``McapReader.iter_messages(topics, starting_at=lo, ending_before=hi)`` makes. They are read
    in file order and their message records parsed in place (payloads are zero-copy views on
    the decompressed chunk), which skips the per-message heap ``iter_messages`` keeps for log
    time order; the collectors restore that order afterwards (:meth:`_Topic.sort_by_log`,
    stable, so ties keep file order exactly as ``iter_messages`` does).
    """
    ids = {ch.id for ch in summary.channels.values() if ch.topic in selected}
    blocks = {ch.id for ch in summary.channels.values() if ch.message_encoding == BLOCK_ENCODING}
    channels = dict(summary.channels)
    schemas = dict(summary.schemas)
    chunks = sorted(_selected_chunks(summary, selected, lo, hi),
                    key=lambda ci: ci.chunk_start_offset)
    state["chunks_read"] = len(chunks)
    record, message_head = struct.Struct("<BQ"), struct.Struct("<HIQQ")
    opcode_message, opcode_channel, opcode_schema = Opcode.MESSAGE, Opcode.CHANNEL, Opcode.SCHEMA
    fd = fh.fileno()

    loader = ChunkLoader(fd, validate_crcs)
    # chunks are consumed in file order: the fingerprint takes each chunk's bytes as decoded
    # and reads the bytes between chunks (message indexes, summary) as it goes
    fingerprint: Fingerprint | None = Fingerprint(path)
    with contextlib.closing(in_file_order(loader.load, chunks)) as loaded:
        for ci, fut in loaded:
            found: list = []
            runs: dict[int, _BlockRun] = {}
            buf = None
            try:
                rawbuf, raw, data, buf = fut.result()
                if fingerprint is not None and not fingerprint.update_at(
                        fd, ci.chunk_start_offset, raw):
                    fingerprint = None
                raw = None
                loader.read_buffers.give(rawbuf)
                pos, end = 0, len(data)
                while pos < end:
                    op, length = record.unpack_from(data, pos)
                    body = pos + 9
                    if body + length > end:
                        raise McapError("a record runs past the end of its chunk")
                    if op == opcode_message:
                        if length < 22:
                            raise McapError(f"message record of {length} bytes is shorter "
                                            "than its 22-byte head")
                        cid, seq, log, pub = message_head.unpack_from(data, body)
                        if cid in ids and (lo is None or log >= lo) and (hi is None or log < hi):
                            if cid in blocks:  # no copy: one run per channel and chunk
                                run = runs.get(cid)
                                if run is None:
                                    run = runs[cid] = _BlockRun(cid, data)
                                    found.append(run)
                                run.append(log, body + 22, body + length)
                            else:  # decoders want bytes
                                found.append(Message(channel_id=cid, sequence=seq,
                                                     log_time=log, publish_time=pub,
                                                     data=bytes(data[body + 22:body + length])))
                    elif op == opcode_channel:
                        ch = Channel.read(ReadDataStream(io.BytesIO(data[body:body + length])))
                        channels.setdefault(ch.id, ch)
                    elif op == opcode_schema:
                        sc = Schema.read(ReadDataStream(io.BytesIO(data[body:body + length])))
                        schemas.setdefault(sc.id, sc)
                    pos = body + length
            except Exception as exc:
                raise IngestError(path, f"chunk is corrupt ({_why(exc)})",
                                  where=f"byte {ci.chunk_start_offset}") from None
            for m in found:
                ch = channels[m.channel_id]
                yield schemas.get(ch.schema_id), ch, m
            # the collector has copied this chunk's samples: its buffer may be decompressed
            # into again (block runs are views on it and are not kept past this point)
            found = runs = data = None
            if buf is not None:
                loader.chunk_buffers.give(buf)
    if fingerprint is not None:
        state["fingerprint"] = fingerprint.finish(fd)


def _library_messages(fh, summary, selected, lo, hi, validate_crcs, path, state) -> Iterator:
    """The same messages as :func:`_indexed_messages`, through ``McapReader.iter_messages``.

    Log-time order (ties by chunk offset, then position in the chunk) comes from the library's
    heap. A chunk that fails to decode is found again by reading the selected chunks one by
    one, so that the error names its byte offset.
    """
    state["chunks_read"] = len(_selected_chunks(summary, selected, lo, hi))
    fh.seek(0)
    reader = make_reader(fh, validate_crcs=validate_crcs)
    try:
        yield from reader.iter_messages(topics=selected, starting_at=lo, ending_before=hi)
    except Exception as exc:
        offset, why = _find_bad_chunk(fh, _selected_chunks(summary, selected, lo, hi))
        if offset is None:
            raise IngestError(path, f"cannot read messages ({_why(exc)})") from None
        raise IngestError(path, f"chunk is corrupt ({why})", where=f"byte {offset}") from None


def _find_bad_chunk(fh, chunk_indexes) -> tuple[int | None, str]:
    """After a failed read: the byte offset of the first chunk that does not decode."""
    for ci in sorted(chunk_indexes, key=lambda c: c.chunk_start_offset):
        try:
            fh.seek(ci.chunk_start_offset + 9)  # opcode (1 byte) and record length (8)
            breakup_chunk(Chunk.read(ReadDataStream(fh)), validate_crc=True)
        except Exception as exc:
            return ci.chunk_start_offset, _why(exc)
    return None, ""


#: ``read_mcap(reader=...)``: how the messages of an indexed file are read.
MESSAGE_READERS = {"chunks": _indexed_messages, "iter_messages": _library_messages}


#: Up to this many chunks, :func:`_indexed_messages` decompresses in the calling thread.
INLINE_CHUNKS = 4


class _InlinePool:
    """The part of ``ThreadPoolExecutor`` :func:`_indexed_messages` uses, run in the caller."""

    def submit(self, fn, *args) -> concurrent.futures.Future:
        fut: concurrent.futures.Future = concurrent.futures.Future()
        try:
            fut.set_result(fn(*args))
        except Exception as exc:
            fut.set_exception(exc)
        return fut

    def shutdown(self, wait: bool = True) -> None:
        return None


def in_file_order(work, items: list):
    """``(item, future of work(item))`` for each item in order, ``work`` running in the
    reading threads three items ahead (inline for few items, :func:`chunk_pool`). Close the
    generator when done (``contextlib.closing``): what is still in flight is cancelled and the
    threads are joined."""
    pool = chunk_pool(len(items))
    ahead: collections.deque = collections.deque()
    todo = iter(items)
    try:
        for item in itertools.islice(todo, 3):
            ahead.append((item, pool.submit(work, item)))
        while ahead:
            item, fut = ahead.popleft()
            nxt = next(todo, None)
            if nxt is not None:
                ahead.append((nxt, pool.submit(work, nxt)))
            yield item, fut
    finally:
        for _, fut in ahead:
            fut.cancel()
        pool.shutdown(wait=True)


def chunk_pool(n_chunks: int):
    """Two reading threads, or the calling thread for a file of few chunks (the pool's
    start-up costs more than it saves there)."""
    if n_chunks > INLINE_CHUNKS:
        return concurrent.futures.ThreadPoolExecutor(2)
    return _InlinePool()


class ChunkLoader:
    """Reads a chunk record at its index entry, checks it is one, decompresses it and checks
    its CRC; run in the reading threads (pread, zstd and crc32 release the GIL).

    Compressed and decompressed bytes go into buffers used again chunk after chunk: a new
    ``bytes`` per chunk is a fresh mapping of pages each time (and an unmapping, which stalls
    the other threads of the process), which cost more than zstd itself here. The caller gives
    the buffers :meth:`load` returns back to ``read_buffers`` / ``chunk_buffers`` when done.
    """

    def __init__(self, fd: int, validate_crcs: bool):
        self.fd, self.validate_crcs = fd, validate_crcs
        self.read_buffers, self.chunk_buffers = _Buffers(), _Buffers()

    def load(self, ci):
        """``(rawbuf, raw, data, buf)``: the buffer read into and the chunk record in it, the
        decompressed records and the buffer holding them (None if they are ``bytes``)."""
        rawbuf, raw, chunk = self.read(ci)
        try:
            data, buf = self.decompress(chunk)
        except BaseException:
            self.read_buffers.give(rawbuf)
            raise
        return rawbuf, raw, data, buf

    def read(self, ci):
        """``(rawbuf, raw, chunk)``: the chunk record read into a buffer (``raw``, a view on
        ``rawbuf``) and its :class:`Chunk`, whose ``data`` is a view on it."""
        rawbuf = self.read_buffers.take(ci.chunk_length)
        try:
            raw = memoryview(rawbuf)[:ci.chunk_length]
            got = os.preadv(self.fd, [raw], ci.chunk_start_offset)
            if got < ci.chunk_length:
                raise McapError(f"chunk runs past the end of the file ({got} of "
                                f"{ci.chunk_length} bytes)")
            if raw[0] != Opcode.CHUNK:
                raise McapError(f"the chunk index points at a record of opcode {raw[0]:#04x}, "
                                "not a chunk")
            return rawbuf, raw, _chunk_view(raw)
        except BaseException:
            self.read_buffers.give(rawbuf)
            raise

    def decompress(self, chunk: Chunk):
        """``(data, buf)``: the chunk's records (CRC checked) and the buffer holding them (None
        if they are ``bytes``)."""
        if chunk.compression != "zstd" or zstandard is None:
            return _chunk_bytes(chunk, self.validate_crcs), None
        buf = self.chunk_buffers.take(chunk.uncompressed_size)
        try:
            return _zstd_chunk_into(chunk, buf, self.validate_crcs), buf
        except BaseException:
            self.chunk_buffers.give(buf)
            raise


class _Buffers:
    """Chunk buffers handed back and forth between the reading threads and the consumer: a
    buffer is taken for a chunk's read (or its decompression) and given back once the consumer
    is done with that chunk, so a file is read through a handful of buffers, not one new
    ``bytes`` per chunk."""

    def __init__(self):
        self._free: list[bytearray] = []
        self._lock = threading.Lock()

    def take(self, size: int) -> bytearray:
        with self._lock:
            for i, buf in enumerate(self._free):
                if len(buf) >= size:
                    return self._free.pop(i)
        return bytearray(size)

    def give(self, buf: bytearray) -> None:
        with self._lock:
            self._free.append(buf)


_DECOMPRESSORS = threading.local()  # a ZstdDecompressor is not safe to share between threads


def zstd_decompressor():
    """This thread's ``zstandard.ZstdDecompressor`` (made on first use, then kept)."""
    dctx = getattr(_DECOMPRESSORS, "dctx", None)
    if dctx is None:
        dctx = _DECOMPRESSORS.dctx = zstandard.ZstdDecompressor()
    return dctx


def _zstd_chunk_into(chunk: Chunk, buf: bytearray, validate_crc: bool) -> memoryview:
    """A zstd chunk's records decompressed into ``buf`` (a view on its first
    ``uncompressed_size`` bytes), length and CRC checked as :func:`_chunk_bytes` does."""
    dctx = zstd_decompressor()
    size = chunk.uncompressed_size
    out = memoryview(buf)[:size]
    with dctx.stream_reader(chunk.data, read_across_frames=True) as reader:
        got = 0
        while got < size:
            n = reader.readinto(out[got:])
            if not n:
                break
            got += n
        extra = reader.read(1) if got == size else b""
    if got != size or extra:
        raise McapError(f"chunk decompresses to {'more than ' if extra else ''}{got} bytes, "
                        f"its header says {size}")
    if validate_crc and chunk.uncompressed_crc != 0:
        crc = zlib.crc32(out)
        if crc != chunk.uncompressed_crc:
            raise McapError(f"CRC mismatch (stored {chunk.uncompressed_crc:#010x}, computed "
                            f"{crc:#010x})")
    return out


_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size and CRC, len(compression)


def _chunk_view(raw: bytes) -> Chunk:
    """A whole chunk record (opcode, length, body) -> :class:`Chunk` whose ``data`` is a
    zero-copy view on ``raw`` (``Chunk.read`` copies the compressed bytes once more)."""
    view = memoryview(raw)
    length = struct.unpack_from("<Q", raw, 1)[0]
    end = 9 + length
    if end > len(raw):
        raise McapError("chunk record runs past its index's chunk length")
    start, stop, usize, crc, clen = _CHUNK_HEAD.unpack_from(raw, 9)
    pos = 9 + _CHUNK_HEAD.size
    compression = bytes(view[pos:pos + clen]).decode()
    pos += clen
    (dlen,) = struct.unpack_from("<Q", raw, pos)
    pos += 8
    if pos + dlen > end:
        raise McapError("chunk records run past the end of the chunk record")
    return Chunk(message_start_time=start, message_end_time=stop, uncompressed_size=usize,
                 uncompressed_crc=crc, compression=compression, data=view[pos:pos + dlen])


def _chunk_bytes(chunk: Chunk, validate_crc: bool) -> bytes:
    """A chunk's records, decompressed, CRC-checked (as ``mcap.stream_reader`` does)."""
    if chunk.compression == "zstd":
        if zstandard is None:
            raise McapError("zstd chunk but the zstandard package is not installed")
        data = zstandard.decompress(chunk.data, chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        if lz4 is None:
            raise McapError("lz4 chunk but the lz4 package is not installed")
        data = lz4.decompress(chunk.data)
    elif chunk.compression == "":
        data = bytes(chunk.data)  # decoders want bytes, not a view
    else:
        raise McapError(f"unknown chunk compression {chunk.compression!r}")
    if len(data) != chunk.uncompressed_size:
        raise McapError(f"chunk decompresses to {len(data)} bytes, its header says "
                        f"{chunk.uncompressed_size}")
    if validate_crc and chunk.uncompressed_crc != 0 and zlib.crc32(data) != chunk.uncompressed_crc:
        raise McapError(f"CRC mismatch (stored {chunk.uncompressed_crc:#010x}, computed "
                        f"{zlib.crc32(data):#010x})")
    return data


def _stream_messages(fh, size, path, state, topics) -> Iterator:
    """Messages in file order, record by record, stopping at the first incomplete record."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    seen: set[str] = set()
    state["topics_seen"] = seen
    records = StreamReader(fh, skip_magic=False, emit_chunks=True).records
    pos = MAGIC_SIZE
    chunks = 0
    while True:
        try:
            record = next(records)
            inner = breakup_chunk(record, validate_crc=True) if isinstance(record, Chunk) \
                else [record]
        except StopIteration:
            break
        except Exception as exc:
            _damage(fh, pos, size, path, state, exc)
            break
        chunks += isinstance(record, Chunk)
        state["chunks_seen"] = chunks
        pos = fh.tell()
        for r in inner:
            if isinstance(r, Schema):
                schemas[r.id] = r
            elif isinstance(r, Channel):
                channels[r.id] = r
                seen.add(r.topic)
            elif isinstance(r, Message):
                ch = channels.get(r.channel_id)
                if ch is None:
                    raise IngestError(path, f"message refers to channel {r.channel_id}, which "
                                      "no channel record defines", where=f"byte {pos}")
                if topics is not None and ch.topic not in topics:
                    continue
                yield schemas.get(ch.schema_id), ch, r
            elif isinstance(r, Metadata):
                state["metadata"][r.name] = dict(r.metadata)
            elif isinstance(r, Header):
                state["header"] = r


def _damage(fh, pos, size, path, state, exc) -> None:
    """Truncated (the record at ``pos`` runs past the end of the file) or corrupt (raise)."""
    fh.seek(pos)
    head = fh.read(9)
    if len(head) < 9 or pos + 9 + struct.unpack("<BQ", head)[1] > size:
        state["truncated"] = pos
        return
    raise IngestError(path, f"record is corrupt ({_why(exc)})", where=f"byte {pos}")


def _why(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
