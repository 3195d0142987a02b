"""Collecting an MCAP topic's messages into preallocated arrays (one row per sample), and
the one time axis of the topics read. Used by :mod:`ingest.mcap`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np
import pandas as pd
from mcap.records import Channel, Message, Schema

from ingest.mcap_layouts import (
    BLOCK_ENCODING,
    EPOCH_THRESHOLD_S,
    _BLOCK_HEAD,
    _BLOCK_MAGIC,
    _Layout,
    _NS,
    _block_layout,
    _channel_rate,
    _channel_units,
    _dig,
    _is_number,
    _json_layout,
    _protobuf_layout,
    _ros2_layout,
    decode_block,
    decoder_factories,
)
from ingest.recording import IngestError, Metavar, option_text


class _Topic:
    """Rows of one topic: ``table`` (F-ordered float64, time parts then fields), ``log`` (ns)."""

    def __init__(self, topic: str, layout: _Layout, decode: Callable, capacity: int):
        self.topic, self.layout, self.decode = topic, layout, decode
        cap = max(int(capacity), 16)
        self.table = np.empty((cap, layout.ntime + len(layout.fields)), order="F")
        # blocks keep one log time per message (a row's is its message's), made per row only
        # if the messages must be reordered; other layouts keep one per row
        self.blocks = layout.mode == "block"
        self.log = np.empty(0 if self.blocks else cap, np.int64)
        self.block_logs: list[int] = []
        self.block_rows: list[int] = []
        self.n = 0
        self.messages = 0
        self.markers = 0
        # (step, step min, step max, NaN-free per field) of the rows as collected, when a
        # reader found them on the way (ingest.mcap_blocks); void once rows are reordered
        self.axis_facts: tuple | None = None

    @property
    def add(self) -> Callable:
        """The adder for this topic's layout. Looked up, not stored: a bound method kept on
        the instance is a reference cycle, and the table (a whole recording's samples) would
        then be freed only when the cyclic garbage collector next runs."""
        return getattr(self, "_add_" + self.layout.mode)

    def _grow(self, need: int) -> None:
        cap = max(need, int(self.table.shape[0] * 1.5) + 16)
        table = np.empty((cap, self.table.shape[1]), order="F")
        table[: self.n] = self.table[: self.n]
        if not self.blocks:
            log = np.empty(cap, np.int64)
            log[: self.n] = self.log[: self.n]
            self.log = log
        self.table = table

    @property
    def first_log(self) -> int:
        """Log time (ns) of the first row."""
        return int(self.block_logs[0] if self.blocks else self.log[0])

    def _add_scalar(self, message: Message) -> None:
        i = self.n
        decoded = self.decode(message.data)
        try:
            self.table[i] = self.layout.get(decoded)
        except IndexError:
            if i < self.table.shape[0]:
                raise
            self._grow(i + 1)
            self.table[i] = self.layout.get(decoded)
        except (KeyError, TypeError, ValueError, AttributeError):
            self.table[i] = self._tolerant(decoded)
        self.log[i] = message.log_time
        self.n = i + 1
        self.messages += 1

    def _tolerant(self, decoded: Any) -> list[float]:
        """A message with a missing field, a null or a DAQ error string: NaN, counted."""
        keys = self.layout.keys
        if not isinstance(decoded, dict) or not keys:
            raise TypeError("message fields do not match the topic's first message")
        out = []
        for k in keys:
            try:
                v = _dig(decoded, k)
            except (KeyError, TypeError):
                v = None
            if _is_number(v):
                out.append(float(v))
            else:
                if v is not None:
                    self.markers += 1
                out.append(math.nan)
        if self.layout.ntime and not math.isfinite(out[0]):
            raise TypeError("time stamp missing")
        return out

    def _reserve(self, k: int) -> int:
        i = self.n
        if i + k > self.table.shape[0]:
            self._grow(i + k)
        self.n = i + k
        return i

    def _add_arrays(self, message: Message) -> None:
        lay = self.layout
        decoded = self.decode(message.data)
        cols = lay.get(decoded)
        k = len(cols[0])
        if any(len(c) != k for c in cols):
            raise ValueError("arrays of different lengths in one message")
        i = self._reserve(k)
        tab = self.table
        for j, c in enumerate(cols):
            tab[i:i + k, lay.ntime + j] = np.asarray(
                [math.nan if v is None else v for v in c] if None in c else c, dtype=np.float64)
        dt = lay.dt_get(decoded) if lay.dt_get else lay.dt
        if lay.time_get is not None:
            t = np.asarray(lay.time_get(decoded), dtype=np.float64)
            if len(t) != k:
                raise ValueError("time array and sample arrays differ in length")
            tab[i:i + k, 0] = t
        elif lay.t0_get is not None:
            tab[i:i + k, 0] = lay.t0_get(decoded) + dt * np.arange(k)
        if lay.time_kind == "log":
            self.log[i:i + k] = message.log_time + np.round(np.arange(k) * (dt * _NS)).astype(
                np.int64)
        else:
            self.log[i:i + k] = message.log_time
        if lay.rate is None and dt:
            lay.rate = 1.0 / dt
        self.messages += 1

    def _add_block(self, message: Message | _BlockRun) -> None:
        width = self.table.shape[1]
        if isinstance(message, _BlockRun):
            shape = message.regular(width)
            if shape is not None:  # one strided view and one copy per column for the chunk
                k, stride = shape
                nmsg = len(message)
                blocks = np.ndarray((nmsg, width, k), dtype="<f8", buffer=message.buf,
                                    offset=message.starts[0] + _BLOCK_HEAD.size,
                                    strides=(stride, 8 * k, 8))
                i = self._reserve(nmsg * k)
                for j in range(width):
                    self.table[i:i + nmsg * k, j].reshape(nmsg, k)[...] = blocks[:, j, :]
                self.block_logs += message.logs
                self.block_rows += [k] * nmsg
                self.messages += nmsg
                return
            runs = message.runs
        else:
            runs = ((message.log_time, message.data),)
        for log_time, payload in runs:
            block = decode_block(payload)
            k = block.shape[1]
            if block.shape[0] != width:
                raise ValueError(f"block has {block.shape[0]} arrays, the schema {width}")
            i = self._reserve(k)
            self.table[i:i + k] = block.T
            self.block_logs.append(log_time)
            self.block_rows.append(k)
        self.messages += len(runs)

    # ---- after reading ----
    def sort_by_log(self) -> None:
        """Stream reads come in file order; put rows in log-time order as iter_messages would."""
        if self.blocks:
            logs = np.asarray(self.block_logs, dtype=np.int64)
            if len(logs) < 2 or not (logs[1:] < logs[:-1]).any():
                return
            self.log = np.repeat(logs, self.block_rows)
            self.blocks = False  # rows now carry their own log times
            self.axis_facts = None
        log = self.log[: self.n]
        if len(log) > 1 and (log[1:] < log[:-1]).any():
            order = np.argsort(log, kind="stable")
            self.table[: self.n] = self.table[: self.n][order]
            self.log[: self.n] = log[order]

    def raw_time(self) -> tuple[np.ndarray, bool]:
        """(time, is_ns): int64 ns or float64 s, before the origin is chosen."""
        n, kind = self.n, self.layout.time_kind
        if kind == "log":
            return self.log[:n], True
        if kind == "sec_nanos":
            t = self.table[:n, 0].astype(np.int64) * _NS + self.table[:n, 1].astype(np.int64)
            return t, True
        scale = self.layout.time_scale
        return (self.table[:n, 0] if scale == 1.0 else self.table[:n, 0] * scale), False

    def values(self) -> np.ndarray:
        return self.table[: self.n, self.layout.ntime:]


class _BlockRun:
    """The ``clutchbench.block/1`` messages of one channel in one chunk, in chunk order, handed
    to the collector at once (one Python call per chunk instead of one per message). Looks
    like its first :class:`Message` where one is needed (``data``, ``log_time``)."""

    __slots__ = ("channel_id", "buf", "logs", "starts", "ends")

    def __init__(self, channel_id: int, buf):
        self.channel_id, self.buf = channel_id, buf  # buf: the decompressed chunk
        self.logs: list[int] = []  # log time (ns) of each message
        self.starts: list[int] = []  # payload start / end offsets in buf
        self.ends: list[int] = []

    def append(self, log_time: int, start: int, end: int) -> None:
        self.logs.append(log_time)
        self.starts.append(start)
        self.ends.append(end)

    @property
    def runs(self) -> list[tuple[int, memoryview]]:
        view = memoryview(self.buf)
        return [(t, view[a:b]) for t, a, b in zip(self.logs, self.starts, self.ends)]

    @property
    def data(self):
        return memoryview(self.buf)[self.starts[0]:self.ends[0]]

    @property
    def log_time(self) -> int:
        return self.logs[0]

    def __len__(self) -> int:
        return len(self.logs)

    def regular(self, width: int) -> tuple[int, int] | None:
        """``(k, stride)`` if every payload is a valid block of ``width`` arrays of the same
        ``k`` samples and the payloads lie ``stride`` bytes apart (a writer's usual chunk):
        then the whole run is one strided array. Else None (read message by message)."""
        starts, ends, buf = self.starts, self.ends, self.buf
        if len(starts) < 2:
            return None
        size = ends[0] - starts[0]
        stride = starts[1] - starts[0]
        head = _BLOCK_HEAD.unpack_from
        k = None
        for a, b in zip(starts, ends):
            magic, ncols, n = head(buf, a)
            if magic != _BLOCK_MAGIC or ncols + 1 != width or b - a != size or \
                    size != _BLOCK_HEAD.size + 8 * n * width or (k is not None and n != k):
                return None
            k = n
        if any(b - a != stride for a, b in zip(starts, starts[1:])):
            return None
        return k, stride


class TimeOutOfRange(ValueError):
    """A payload time in seconds past what Unix time can be (2262): a time in ms / us / ns."""


#: Payload seconds at or beyond this (2262-04-11, the end of datetime64[ns]) are no Unix time.
_UNIX_MAX_S = 9.2e9


def _axis(raw: np.ndarray, is_ns: bool, origin: Any) -> tuple[np.ndarray, Any, str | None]:
    """Time axis in s from raw time; ``origin`` (first raw value of the file) decides whether
    the time is absolute (shifted to 0, start time returned) or relative (kept).

    Raises :class:`TimeOutOfRange` for payload seconds past 2262 (``{"t": 1.7e12}``: Unix ms
    read as s), which was an OutOfBoundsDatetime traceback."""
    if not is_ns and origin is not None and origin >= _UNIX_MAX_S:
        raise TimeOutOfRange(f"payload time {origin:.6g} s is past the year 2262 as Unix time: "
                             "is it in ms, us or ns? Say so with "
                             f"{option_text('units', {Metavar('FIELD'): 'ms'})}, FIELD the "
                             "time field, or a field name like time_ms")
    if is_ns:
        if origin is not None and origin >= EPOCH_THRESHOLD_S * _NS:
            return (raw - origin) / 1e9, origin, _iso(int(origin))
        return raw / 1e9, None, None
    if origin is not None and origin >= EPOCH_THRESHOLD_S:
        return raw - origin, origin, _iso(int(round(origin * _NS)))
    return np.asarray(raw, dtype=np.float64), None, None


def _iso(ns: int) -> str:
    return pd.Timestamp(ns, unit="ns", tz="UTC").isoformat()


# --------------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------------
class _Plan:
    """Topics chosen, their layouts (made from each topic's first message) and collectors."""

    def __init__(self, path, schemas, channels, topics, counts, axis, units, rate, scale):
        self.path, self.axis, self.units, self.rate, self.scale = path, axis, units, rate, scale
        self.factories = decoder_factories()
        self.topics: dict[str, _Topic] = {}
        self.adders: dict[int, Callable] = {}
        self.skipped: dict[str, str] = {}
        self.counts = counts or {}
        self.wanted = topics

    def adder_for(self, schema: Schema | None, channel: Channel, message: Message) -> Callable:
        topic = channel.topic
        if topic in self.topics:
            add = self.topics[topic].add
        else:
            add = self._new_topic(schema, channel, message)
        self.adders[channel.id] = add
        return add

    def _new_topic(self, schema, channel, message) -> Callable:
        path, topic = self.path, channel.topic
        decode = None
        for factory in self.factories:
            try:
                decode = factory.decoder_for(channel.message_encoding, schema)
            except Exception as exc:  # a schema the support library cannot parse
                raise IngestError(path, f"topic {topic!r}: schema {getattr(schema, 'name', '')!r} "
                                  f"cannot be used: {exc}") from None
            if decode is not None:
                break
        if decode is None:
            return self._skip(topic, f"no decoder for message encoding "
                                     f"{channel.message_encoding!r}")
        try:
            decoded = decode(message.data)
        except Exception as exc:
            raise IngestError(path, f"first message on topic {topic!r} cannot be decoded: {exc}",
                              where=f"log time {message.log_time}") from None
        units = _channel_units(channel, schema)
        if self.units:
            units.update({k: v for k, v in self.units.items() if v is not None})
        rate = self.rate or _channel_rate(channel)
        enc = channel.message_encoding
        if enc == BLOCK_ENCODING:
            layout = _block_layout(path, topic, schema)
        elif enc == "json":
            layout = _json_layout(path, topic, decoded, units, rate)
        elif enc == "cdr":
            layout = _ros2_layout(path, topic, schema, decoded, units, self.axis)
        elif enc == "protobuf":
            layout = _protobuf_layout(path, topic, decoded, units, rate)
        else:
            layout = None
        if layout is None:
            return self._skip(topic, "no numeric fields")
        if layout.rate is None:
            layout.rate = rate
        per_msg = 1
        if layout.mode == "block":
            per_msg = decode_block(message.data).shape[1]
        elif layout.mode == "arrays":
            per_msg = len(layout.get(decoded)[0])
        capacity = int(self.counts.get(channel.id, 1) * self.scale * per_msg) + per_msg
        col = _Topic(topic, layout, decode, capacity)
        self.topics[topic] = col
        return col.add

    def _skip(self, topic, why) -> Callable:
        if self.wanted is not None and topic in self.wanted:
            raise IngestError(self.path, f"topic {topic!r} cannot be read: {why}")
        self.skipped[topic] = why
        return _ignore


def _ignore(message: Message) -> None:
    return None


def _collect(messages: Iterable, plan: _Plan, bar, path, limit: int | None = None) -> int:
    """Feed messages to their topic collectors; returns the number of messages seen."""
    adders = plan.adders
    n = 0
    step = 4096
    shown = 0
    for schema, channel, message in messages:
        n += len(message) if isinstance(message, _BlockRun) else 1
        add = adders.get(channel.id)
        if add is None:
            add = plan.adder_for(schema, channel, message)
        try:
            add(message)
        except IngestError:
            raise
        except Exception as exc:
            # a run is a chunk's block messages, fed together: name them all
            where = f"messages {n - len(message) + 1}-{n} from log time {message.log_time}" \
                if isinstance(message, _BlockRun) and len(message) > 1 else \
                f"message {n}, log time {message.log_time}"
            raise IngestError(path, f"message on topic {channel.topic!r} cannot be read as "
                              f"samples: {exc}", where=where) from None
        if bar is not None and n - shown >= step:
            bar.update(n - shown)
            shown = n
        if limit is not None and n >= limit:
            break
    if bar is not None:
        bar.update(n - shown)
    return n
