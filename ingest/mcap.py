"""MCAP bench recordings: read the variants benches write, write clutchbench's own schema.

:func:`read_mcap` turns an MCAP file into a :class:`~ingest.recording.Recording`. It reads

* JSON messages (message encoding ``json``) with one sample each (``{"t": 0.001, "torque": 1.2}``)
  or with arrays of samples (``{"t": [...], "torque": [...]}`` or ``{"t0": 0, "dt": 0.001,
  "torque": [...]}``), through :class:`JsonDecoderFactory` (the mcap core has no JSON decoder);
* ROS 2 messages through ``mcap_ros2.decoder.DecoderFactory``: ``std_msgs/msg/Float64`` (one
  topic per channel, named after the topic) and ``geometry_msgs/msg/WrenchStamped`` (the torque
  about the axis chosen with ``axis=``, in N·m by ROS REP 103), and any message of plain numeric
  fields;
* protobuf messages through ``mcap_protobuf.decoder.DecoderFactory`` (numeric fields, repeated
  numeric fields as arrays of samples, a ``google.protobuf.Timestamp`` field as the time stamp);
* clutchbench's compact batched schema ``clutchbench.block/1`` (docs/formats.md), which
  :func:`write_mcap` writes with zstd chunks and the Recording's metadata, so that
  ``read_mcap(write_mcap(rec, p))`` gives back exactly ``rec``.

Time comes from the payload where it has a stamp (``t`` / ``time`` / ``header.stamp`` / a
Timestamp field / the block's time array), else from the MCAP log time; the choice is recorded
in ``meta["time_source"]``. A time of 10⁹ s or more (after 2001-09-09) is read as Unix time: the
axis is then shifted to start at 0 and ``meta["start_time"]`` is the first sample (UTC).

Arrays are built directly (preallocated from the summary statistics, one row per sample); no
per-message Python objects are kept. A time window (``start=``, ``end=``) is read through the
MCAP chunk index (``iter_messages(starting_at=..., ending_before=...)``, integer ns, half-open),
so only the chunks that overlap it are decompressed. A file whose summary and footer are missing
(the bench crashed) is read record by record with :class:`mcap.stream_reader.StreamReader` up to
the damage and reported as ``truncated``; a corrupt chunk is an :class:`IngestError` naming its
byte offset.
"""

from __future__ import annotations

import collections
import concurrent.futures
import datetime as _dt
import io
import itertools
import json
import math
import numbers
import operator
import os
import struct
import tempfile
import zlib
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from mcap.data_stream import ReadDataStream
from mcap.decoder import DecoderFactory
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Header, Message, Metadata, Schema
from mcap.stream_reader import MAGIC_SIZE, StreamReader, breakup_chunk, lz4, zstandard
from mcap.writer import CompressionType, Writer
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory
from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory
from tqdm import tqdm

from ingest.channels import is_time_name, map_channels, split_name_unit
from ingest.filehash import Fingerprint, fingerprint_file
from ingest.recording import (
    DataIssue,
    IngestError,
    Recording,
    check_and_scan,
    processing_step,
)

#: The 8 bytes every MCAP file starts (and ends) with.
MCAP_MAGIC = b"\x89MCAP0\r\n"
#: clutchbench's batched schema: message encoding, schema name, topic, metadata record name.
BLOCK_ENCODING = "clutchbench.block/1"
BLOCK_SCHEMA = "clutchbench.Block"
BLOCK_TOPIC = "/clutchbench/recording"
META_RECORD = "clutchbench.recording"
_BLOCK_HEAD = struct.Struct("<4sIQ")  # magic, number of channel columns, number of samples
_BLOCK_MAGIC = b"CBB1"
#: A time at or after this many seconds since 1970 is Unix time (2001-09-09T01:46:40Z).
EPOCH_THRESHOLD_S = 1e9
#: Extra log time read on each side of a window (s): covers the offset between a payload stamp
#: and the log time (assumed below 0.5 s: a logger that lags more is a broken logger).
WINDOW_SLACK_S = 0.5
_NS = 1_000_000_000


class JsonDecoderFactory(DecoderFactory):
    """Decode messages with message encoding ``json`` (UTF-8 JSON text) with :func:`json.loads`."""

    def decoder_for(self, message_encoding: str, schema: Schema | None):
        return json.loads if message_encoding == "json" else None


class BlockDecoderFactory(DecoderFactory):
    """Decode ``clutchbench.block/1`` messages with :func:`decode_block`."""

    def decoder_for(self, message_encoding: str, schema: Schema | None):
        return decode_block if message_encoding == BLOCK_ENCODING else None


def decode_block(data: bytes) -> np.ndarray:
    """One ``clutchbench.block/1`` payload -> a read-only ``(1 + m, n)`` float64 view.

    Row 0 is time in s, rows 1..m the channels in the order of the schema's ``columns``.
    """
    if len(data) < _BLOCK_HEAD.size:
        raise ValueError("block payload shorter than its 16-byte header")
    magic, ncols, n = _BLOCK_HEAD.unpack_from(data)
    if magic != _BLOCK_MAGIC or len(data) != _BLOCK_HEAD.size + 8 * n * (ncols + 1):
        raise ValueError(f"not a {BLOCK_ENCODING} payload (magic {magic!r}, {len(data)} bytes "
                         f"for {n} samples x {ncols + 1} arrays)")
    return np.frombuffer(data, "<f8", offset=_BLOCK_HEAD.size).reshape(ncols + 1, n)


def decoder_factories() -> list[DecoderFactory]:
    """The decoders :func:`read_mcap` uses, in the order they are tried."""
    return [BlockDecoderFactory(), JsonDecoderFactory(), Ros2DecoderFactory(),
            ProtobufDecoderFactory()]


# --------------------------------------------------------------------------------------------
# Layout of one topic: which fields are samples, where time comes from
# --------------------------------------------------------------------------------------------
class _Layout:
    """How to turn one topic's decoded messages into rows.

    ``mode`` is ``"scalar"`` (one sample per message: ``get(decoded)`` returns the time parts
    followed by the field values), ``"arrays"`` (``get(decoded)`` returns the field sequences;
    time from ``time_get`` (array of s), ``t0_get``/``dt_get`` or the log time plus ``dt``) or
    ``"block"``. ``time_kind``: ``"log"`` (log time, ns), ``"seconds"`` (payload, s) or
    ``"sec_nanos"`` (payload stamp, two integer parts).
    """

    def __init__(self, mode, fields, get, time_kind, time_source, *, ntime=0, time_get=None,
                 t0_get=None, dt=None, dt_get=None, rate=None, keys=None):
        self.mode, self.fields, self.get, self.keys = mode, fields, get, keys
        self.dtypes: list[str] | None = None
        self.si_by_convention = False  # ROS 2: SI units by REP 103 where none is declared
        if mode == "arrays" and time_kind == "seconds":
            ntime = 1
        self.time_kind, self.time_source, self.ntime = time_kind, time_source, ntime
        self.time_get, self.t0_get, self.dt, self.dt_get, self.rate = (time_get, t0_get, dt,
                                                                       dt_get, rate)


def _is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _is_number_list(v: Any) -> bool:
    return isinstance(v, list) and len(v) > 0 and all(_is_number(x) or x is None for x in v[:8])


def _dig(d: Any, path: tuple) -> Any:
    for key in path:
        d = d[key]
    return d


def _dict_getter(paths: list[tuple]) -> Callable:
    if all(len(p) == 1 for p in paths):
        return operator.itemgetter(*[p[0] for p in paths])
    return lambda d: tuple(_dig(d, p) for p in paths)


def _label(topic: str) -> str:
    return topic.strip("/") or topic


def _channel_units(channel: Channel, schema: Schema | None) -> dict[str, str]:
    """Units declared for a channel: metadata ``units`` (JSON object), ``unit.<field>``,
    ``unit`` (single-field topics), or a JSON schema's ``properties.<field>.unit``."""
    units: dict[str, str] = {}
    if schema is not None and schema.encoding == "jsonschema" and schema.data:
        try:
            props = json.loads(schema.data).get("properties", {})
            units.update({k: v["unit"] for k, v in props.items()
                          if isinstance(v, dict) and isinstance(v.get("unit"), str)})
        except (ValueError, AttributeError):
            pass
    meta = channel.metadata or {}
    if "units" in meta:
        try:
            units.update({str(k): str(v) for k, v in json.loads(meta["units"]).items()})
        except (ValueError, AttributeError):
            pass
    units.update({k[5:]: v for k, v in meta.items() if k.startswith("unit.")})
    if "unit" in meta:
        units[""] = meta["unit"]
    return units


def _channel_rate(channel: Channel) -> float | None:
    for key in ("rate", "sample_rate", "nominal_rate", "rate_hz"):
        if key in (channel.metadata or {}):
            try:
                return float(channel.metadata[key])
            except ValueError:
                return None
    return None


def _json_layout(path, topic, d, units, rate) -> _Layout | None:
    if not isinstance(d, dict):
        return None
    time_key = None
    for k, v in d.items():
        if is_time_name(k) and (_is_number(v) or _is_number_list(v) or _is_stamp_dict(v)):
            time_key = k
            break
    header_stamp = isinstance(d.get("header"), dict) and _is_stamp_dict(d["header"].get("stamp"))
    arrays = [k for k, v in d.items() if k != time_key and _is_number_list(v)]
    scalars = [k for k, v in d.items() if k != time_key and _is_number(v)]

    def named(keys):
        out = []
        for k in keys:
            name, unit = split_name_unit(k)
            unit = units.get(k, units.get(name, unit))
            out.append((k if unit is None or name == k else name, unit))
        return out

    if arrays:
        t0_key = next((k for k in ("t0", "start", "time0") if _is_number(d.get(k))), None)
        dt_key = next((k for k in ("dt", "period") if _is_number(d.get(k))), None)
        kw: dict[str, Any] = {}
        if time_key is not None and _is_number_list(d[time_key]):
            kw["time_get"], kind, src = operator.itemgetter(time_key), "seconds", f"payload {time_key!r}"
        elif time_key is not None and _is_number(d[time_key]) and (dt_key or rate):
            t0_key, kind, src = time_key, "seconds", f"payload {time_key!r} + dt"
        elif t0_key and (dt_key or rate):
            kind, src = "seconds", f"payload {t0_key!r} + dt"
        elif dt_key or rate:
            kind, src = "log", "log time + dt"
        else:
            raise IngestError(path, f"topic {topic!r} carries arrays of samples but neither a time "
                              "array ('t'), nor 't0'/'dt', nor a rate; give rate= (Hz)")
        if kind == "seconds" and "time_get" not in kw:
            kw["t0_get"] = operator.itemgetter(t0_key)
        if dt_key:
            kw["dt_get"] = operator.itemgetter(dt_key)
        else:
            kw["dt"] = 1.0 / rate
        fields = named(arrays)
        get = lambda m, keys=tuple(arrays): [m[k] for k in keys]  # noqa: E731
        return _Layout("arrays", fields, get, kind, src, **kw)
    if not scalars:
        return None
    fields = named(scalars)
    if time_key is not None and _is_number(d[time_key]):
        keys, kind, src, ntime = [(time_key,)], "seconds", f"payload {time_key!r}", 1
    else:
        stamp = (time_key,) if time_key is not None else \
            ("header", "stamp") if header_stamp else None
        if stamp is not None:
            s, ns = _stamp_keys(_dig(d, stamp))
            keys, kind, src, ntime = ([stamp + (s,), stamp + (ns,)], "sec_nanos",
                                      f"payload {'.'.join(stamp)!r}", 2)
        else:
            keys, kind, src, ntime = [], "log", "log time", 0
    keys += [(k,) for k in scalars]
    return _Layout("scalar", fields, _dict_getter(keys), kind, src, ntime=ntime, keys=keys)


def _is_stamp_dict(v: Any) -> bool:
    return isinstance(v, dict) and any(k in v for k in ("sec", "secs", "seconds")) and \
        any(k in v for k in ("nanosec", "nsec", "nanos"))


def _stamp_keys(v: dict) -> tuple[str, str]:
    s = next(k for k in ("sec", "secs", "seconds") if k in v)
    ns = next(k for k in ("nanosec", "nsec", "nanos") if k in v)
    return s, ns


def _ros2_layout(path, topic, schema, decoded, units, axis) -> _Layout | None:
    label = _label(topic)
    slots = getattr(decoded, "__slots__", ())
    stamp = None
    if "header" in slots and hasattr(getattr(decoded, "header"), "stamp"):
        stamp = "header.stamp"
    if schema is not None and schema.name in ("geometry_msgs/msg/WrenchStamped",
                                               "geometry_msgs/WrenchStamped"):
        paths = [f"wrench.torque.{axis}"]
        fields = [(f"{label}.torque.{axis}", units.get(paths[0], units.get("", "N*m")))]
    else:
        paths = []

        def walk(obj, prefix):
            for name in getattr(obj, "__slots__", ()):
                value = getattr(obj, name)
                if prefix + name == "header":
                    continue
                if _is_number(value):
                    paths.append(prefix + name)
                elif hasattr(value, "__slots__"):
                    walk(value, prefix + name + ".")

        walk(decoded, "")
        if not paths:
            return None
        if len(paths) == 1:
            fields = [(label, units.get(paths[0], units.get("")))]
        else:
            fields = [(f"{label}.{p}", units.get(p)) for p in paths]
    if stamp:
        get = operator.attrgetter(f"{stamp}.sec", f"{stamp}.nanosec", *paths)
        layout = _Layout("scalar", fields, get, "sec_nanos", f"payload {stamp!r}", ntime=2)
    else:
        layout = _Layout("scalar", fields, operator.attrgetter(*paths), "log", "log time")
    layout.si_by_convention = True
    return layout


_PB_NUMERIC = {1, 2, 3, 4, 5, 6, 7, 13, 15, 16, 17, 18}  # FieldDescriptor.TYPE_DOUBLE ... SINT64


def _pb_repeated(field) -> bool:
    rep = getattr(field, "is_repeated", None)
    return bool(rep) if rep is not None else field.label == 3


def _protobuf_layout(path, topic, decoded, units, rate) -> _Layout | None:
    scalars, arrays, stamp, time_s, time_arr = [], [], None, None, None

    def walk(desc, prefix):
        nonlocal stamp, time_s, time_arr
        for f in desc.fields:
            name = prefix + f.name
            if f.message_type is not None:
                if _pb_repeated(f):
                    continue
                if f.message_type.full_name == "google.protobuf.Timestamp":
                    stamp = stamp or name
                else:
                    walk(f.message_type, name + ".")
            elif f.type in _PB_NUMERIC:
                if is_time_name(f.name) and f.type in (1, 2):
                    if _pb_repeated(f):
                        time_arr = time_arr or name
                    else:
                        time_s = time_s or name
                elif _pb_repeated(f):
                    arrays.append(name)
                else:
                    scalars.append(name)

    walk(decoded.DESCRIPTOR, "")

    def named(paths):
        return [(split_name_unit(p)[0], units.get(p, split_name_unit(p)[1])) for p in paths]

    if arrays:
        t0 = next((p for p in scalars if p.split(".")[-1] in ("t0", "start")), None)
        dt = next((p for p in scalars if p.split(".")[-1] in ("dt", "period")), None)
        kw: dict[str, Any] = {}
        if time_arr:
            kw["time_get"], kind, src = operator.attrgetter(time_arr), "seconds", f"payload {time_arr!r}"
        elif (t0 or time_s) and (dt or rate):
            kw["t0_get"] = operator.attrgetter(t0 or time_s)
            kind, src = "seconds", f"payload {(t0 or time_s)!r} + dt"
        elif dt or rate:
            kind, src = "log", "log time + dt"
        else:
            raise IngestError(path, f"topic {topic!r} carries arrays of samples but neither a time "
                              "array, nor t0/dt, nor a rate; give rate= (Hz)")
        if dt:
            kw["dt_get"] = operator.attrgetter(dt)
        else:
            kw["dt"] = 1.0 / rate
        getters = [operator.attrgetter(p) for p in arrays]
        return _Layout("arrays", named(arrays), lambda m, g=tuple(getters): [x(m) for x in g],
                       kind, src, **kw)
    if not scalars:
        return None
    if stamp:
        get = operator.attrgetter(f"{stamp}.seconds", f"{stamp}.nanos", *scalars)
        return _Layout("scalar", named(scalars), get, "sec_nanos", f"payload {stamp!r}", ntime=2)
    if time_s:
        get = operator.attrgetter(time_s, *scalars)
        return _Layout("scalar", named(scalars), get, "seconds", f"payload {time_s!r}", ntime=1)
    return _Layout("scalar", named(scalars), operator.attrgetter(*scalars), "log", "log time")


def _block_layout(path, topic, schema) -> _Layout:
    try:
        spec = json.loads(schema.data)
        cols = [(c["name"], c.get("unit")) for c in spec["columns"]]
    except (ValueError, KeyError, TypeError, AttributeError):
        raise IngestError(path, f"topic {topic!r}: {BLOCK_ENCODING} schema is not the JSON "
                          "column list described in docs/formats.md") from None
    layout = _Layout("block", cols, decode_block, "seconds", "payload block time", ntime=1)
    layout.dtypes = spec.get("dtypes")
    return layout


# --------------------------------------------------------------------------------------------
# Collecting one topic into preallocated arrays
# --------------------------------------------------------------------------------------------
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
        self.add = {"scalar": self._add_scalar, "arrays": self._add_arrays,
                    "block": self._add_block}[layout.mode]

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
        return self.table[:n, 0], False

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


def _axis(raw: np.ndarray, is_ns: bool, origin: Any) -> tuple[np.ndarray, Any, str | None]:
    """Time axis in s from raw time; ``origin`` (first raw value of the file) decides whether
    the time is absolute (shifted to 0, start time returned) or relative (kept)."""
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
            raise IngestError(path, f"message on topic {channel.topic!r} cannot be read as "
                              f"samples: {exc}", where=f"message {n}, log time "
                              f"{message.log_time}") from None
        if bar is not None and n - shown >= step:
            bar.update(n - shown)
            shown = n
        if limit is not None and n >= limit:
            break
    if bar is not None:
        bar.update(n - shown)
    return n


def _window_bound(value, start_time: str | None, a0: float) -> float | None:
    """A window bound -> seconds on the recording's axis (datetime / ISO text = absolute)."""
    if value is None:
        return None
    if isinstance(value, (_dt.datetime, pd.Timestamp, str, np.datetime64)):
        stamp = pd.Timestamp(value)
        stamp = stamp.tz_localize("UTC") if stamp.tzinfo is None else stamp.tz_convert("UTC")
        if start_time is None:
            raise ValueError("absolute window bound but the file gives no absolute start time; "
                             "give start=/end= in seconds")
        return a0 + (stamp - pd.Timestamp(start_time)).total_seconds()
    return float(value)


def read_mcap(
    path: str | Path,
    *,
    channels: Mapping[str, str | None] | None = None,
    topics: str | Iterable[str] | None = None,
    start: float | str | _dt.datetime | None = None,
    end: float | str | _dt.datetime | None = None,
    sort: bool = False,
    axis: str = "z",
    progress: bool | None = None,
    units: Mapping[str, str | None] | None = None,
    rate: float | None = None,
    assume_si: bool = False,
    validate_crcs: bool = True,
    reader: str = "chunks",
    sha256: str = "lazy",
) -> Recording:
    """Read an MCAP bench recording.

    Parameters
    ----------
    path : str or Path
        The MCAP file.
    channels : dict, optional
        Explicit mapping ``canonical name -> source column`` (``{"torque": "torque_meter"}``),
        see :func:`ingest.channels.map_channels`. Source columns are the JSON / protobuf field
        names, the topic (without its leading ``/``) for ROS 2 single-value messages, or
        ``"<topic>.torque.<axis>"`` for ``WrenchStamped``.
    topics : str or list of str, optional
        Topics to read (default: every topic with numeric samples). All topics read must share
        one time axis.
    start, end : float (s) or datetime / ISO 8601 text, optional
        Time window ``start <= t < end``. Seconds are on the returned recording's time axis
        (the same numbers as ``read_mcap(path).data.index``); a datetime or ISO text is absolute
        (UTC unless it says otherwise) and needs a file with an absolute start time. Read
        through the MCAP chunk index: only overlapping chunks are decompressed.
    sort : bool
        Reorder samples whose time goes backwards (reported) instead of raising.
    axis : {"x", "y", "z"}
        For ``geometry_msgs/msg/WrenchStamped``: the torque component about this axis is the
        torque-meter reading (N·m).
    progress : bool, optional
        Progress bar over messages; ``None`` (default) shows it only on a terminal.
    units : dict, optional
        ``source column -> unit`` where the file declares none (or wrongly).
    rate : float, optional
        Nominal sample rate (Hz) where the file states none; needed for arrays of samples that
        carry neither a time array nor ``dt``.
    assume_si : bool
        Take canonical channels without a unit as SI (marked ``assumed_unit``).
    validate_crcs : bool
        Check each chunk's CRC (default True: a flipped bit is an error, not a wrong number).
    reader : {"chunks", "iter_messages"}
        How an indexed file's messages are read. ``"chunks"`` (default): the chunks the index
        selects, decompressed by two threads and parsed in place, rows put in log-time order
        afterwards (:func:`_indexed_messages`). ``"iter_messages"``: the mcap library's
        ``iter_messages(topics, starting_at, ending_before)``, the reference the first is
        tested against and benchmarked against (benchmarks/RESULTS.md). Both give the same
        Recording; unindexed and truncated files are always streamed.
    sha256 : {"lazy", "eager"}
        When ``meta["sha256"]`` is computed: on first access (default; the file is read again
        and checked against the XXH3-128 fingerprint taken while reading,
        ``meta["fingerprint"]``, see :mod:`ingest.filehash`) or now.

    Returns
    -------
    Recording
        ``meta["format"] == "mcap"``; ``meta["time_source"]`` (per topic if they differ);
        ``meta["mcap"]`` holds the topics read or skipped, the messages decoded, the chunks in
        the file and the chunks read.

    Raises
    ------
    IngestError
        Not an MCAP file, a corrupt chunk (naming its byte offset), an unknown topic, no
        numeric samples, a torque channel that cannot be found, time going backwards.
    """
    path = Path(path)
    if axis not in ("x", "y", "z"):
        raise IngestError(path, f"axis={axis!r}: must be 'x', 'y' or 'z'")
    if reader not in MESSAGE_READERS:
        raise IngestError(path, f"reader={reader!r}: must be one of {sorted(MESSAGE_READERS)}")
    if isinstance(topics, str):
        topics = [topics]
    topics = None if topics is None else list(topics)
    if sha256 not in ("lazy", "eager"):
        raise ValueError(f"sha256={sha256!r}: must be 'lazy' or 'eager'")
    with open(path, "rb") as fh:
        if fh.read(8) != MCAP_MAGIC:
            raise IngestError(path, "not an MCAP file (the first 8 bytes are not the MCAP "
                              "magic \\x89MCAP0\\r\\n)")
        fh.seek(0)
        opened = os.fstat(fh.fileno())
        size = opened.st_size
        state = _read(fh, size, path, channels=channels, topics=topics, start=start,
                      end=end, axis=axis, progress=progress, units=units, rate=rate,
                      validate_crcs=validate_crcs, reader=reader)
    # the chunk reader fingerprints the chunks it decoded and the bytes between them; the
    # other paths read through the mcap library, so the file is fingerprinted after them
    pending = state.get("fingerprint") or fingerprint_file(path, since=opened)
    digest = pending.resolve() if sha256 == "eager" else pending
    return _build(path, state, digest, pending.tagged_fingerprint, channels=channels,
                  start=start, end=end, sort=sort, units=units, assume_si=assume_si,
                  rate=rate, axis=axis)


def _read(fh, size, path, *, channels, topics, start, end, axis, progress, units, rate,
          validate_crcs, reader="chunks") -> dict[str, Any]:
    """Read messages into per-topic arrays; returns the state :func:`_build` turns into a
    Recording."""
    state: dict[str, Any] = {"truncated": None, "metadata": {}, "header": None}
    if reader == "chunks" and not hasattr(os, "pread"):  # no positional reads (Windows)
        reader = "iter_messages"
    messages_of = MESSAGE_READERS[reader]
    reader = make_reader(fh, validate_crcs=validate_crcs, decoder_factories=decoder_factories())
    try:
        summary = reader.get_summary()
    except Exception:  # no footer / summary: a crashed bench or a damaged tail
        summary = None
    indexed = summary is not None and bool(summary.chunk_indexes)
    state["indexed"] = indexed
    if indexed:
        try:
            state["header"] = reader.get_header()
            for record in reader.iter_metadata():
                state["metadata"][record.name] = dict(record.metadata)
        except Exception as exc:
            raise IngestError(path, f"header or metadata record is damaged: {exc}") from None
        by_topic = {}
        for ch in summary.channels.values():
            by_topic.setdefault(ch.topic, []).append(ch)
        if topics is not None:
            missing = [t for t in topics if t not in by_topic]
            if missing:
                raise IngestError(path, f"no topic {missing[0]!r}; topics found: "
                                  f"{sorted(by_topic) or 'none'}")
        counts = dict(summary.statistics.channel_message_counts) if summary.statistics else {}
        selected = topics if topics is not None else sorted(by_topic)
        stats = summary.statistics
        lo = hi = None
        scale = 1.0
        if start is not None or end is not None:
            state["selected"] = selected
            first = _first(reader, selected, path)
            if first is not None:
                lo, hi = _log_window(first, state, path, start, end, units, rate, axis,
                                     summary, counts)
                if stats and stats.message_end_time > stats.message_start_time:
                    span = stats.message_end_time - stats.message_start_time
                    top = stats.message_end_time if hi is None else min(hi,
                                                                        stats.message_end_time)
                    bottom = stats.message_start_time if lo is None else max(
                        lo, stats.message_start_time)
                    scale = min(1.0, max(0.0, (top - bottom) / span) + 0.01)
        plan = _Plan(path, summary.schemas, summary.channels, topics, counts, axis, units, rate,
                     scale)
        total = sum(counts.get(ch.id, 0) for t in selected for ch in by_topic.get(t, []))
        state["chunks"] = len(summary.chunk_indexes)
        bar = _bar(progress, int(total * scale), path)
        try:
            messages = messages_of(fh, summary, selected, lo, hi, validate_crcs, path, state)
            state["decoded"] = _collect(messages, plan, bar, path)
        finally:
            if bar is not None:
                bar.close()
        for col in plan.topics.values():
            col.sort_by_log()
    else:
        plan = _Plan(path, {}, {}, topics, {}, axis, units, rate, 1.0)
        bar = _bar(progress, None, path)
        fh.seek(0)
        try:
            state["decoded"] = _collect(_stream_messages(fh, size, path, state, topics), plan,
                                        bar, path)
        finally:
            if bar is not None:
                bar.close()
        for col in plan.topics.values():
            col.sort_by_log()
        state["chunks"] = state.get("chunks_seen", 0)
        state["chunks_read"] = state["chunks"]
        if topics is not None:
            seen = set(plan.topics) | set(plan.skipped)
            missing = [t for t in topics if t not in seen]
            if missing:
                raise IngestError(path, f"no topic {missing[0]!r}; topics found: "
                                  f"{sorted(state.get('topics_seen', ())) or 'none'}")
    state["plan"] = plan
    return state


def _bar(progress, total, path):
    if progress is False:
        return None
    return tqdm(total=total, unit="msg", unit_scale=True, desc=Path(path).name,
                disable=None if progress is None else not progress, leave=False)


def _first(reader, selected, path):
    try:
        for item in reader.iter_messages(topics=selected):
            return item
    except Exception as exc:
        raise IngestError(path, f"cannot read the first message: {exc}") from None
    return None


def _log_window(first, state, path, start, end, units, rate, axis, summary, counts):
    """Map a window on the recording's axis to log time (ns), through the first message."""
    schema, channel, message = first
    probe = _Plan(path, {}, {}, None, {}, axis, units, rate, 0.0)
    probe.adder_for(schema, channel, message)(message)
    col = probe.topics.get(channel.topic)
    if col is None:
        raise IngestError(path, f"topic {channel.topic!r} has no numeric samples")
    raw, is_ns = col.raw_time()
    t_axis, origin, start_time = _axis(raw, is_ns, raw[0])
    meta = _stored_meta(state["metadata"])
    if start_time is None and meta:
        start_time = meta.get("start_time")
    a0 = float(t_axis[0])
    if col.layout.mode != "block":
        state["origin"] = raw[0]
    state["first_log"] = message.log_time
    s, e = _window(path, start, end, start_time, a0)
    state["window"] = (s, e)
    spacing = 0.0
    st = summary.statistics
    n_msgs = counts.get(channel.id, 0)
    if st and n_msgs > 1:  # mean log-time spacing of this topic's messages (ns)
        spacing = (st.message_end_time - st.message_start_time) / (n_msgs - 1)
    # Where the recording's time is the log time (or a block written by write_mcap, whose log
    # time is its first sample's time) the window maps to log time exactly, up to float
    # rounding (1 us); a payload stamp may lag or lead its log time, by WINDOW_SLACK_S at most.
    # A message carrying several samples starts before them: the lower bound reaches back two
    # message spacings. What is read beyond the window is cut exactly on the time axis later.
    same_kind = all(ch.message_encoding == channel.message_encoding and
                    ch.schema_id == channel.schema_id
                    for ch in summary.channels.values() if ch.topic in (state.get("selected")
                                                                         or ()))
    exact = col.layout.mode == "block" or (col.layout.time_kind == "log" and same_kind)
    base = 1_000 if exact else WINDOW_SLACK_S * _NS
    lo_slack = base + (0 if col.layout.mode == "scalar" else 2 * spacing)
    lo = None if s is None else max(0, int(message.log_time + (s - a0) * _NS - lo_slack))
    hi = None if e is None else max(0, int(message.log_time + (e - a0) * _NS + base))
    if lo is not None and hi is not None and hi <= lo:
        hi = lo + 1
    return lo, hi


def _window(path, start, end, start_time, a0) -> tuple[float | None, float | None]:
    try:
        s = _window_bound(start, start_time, a0)
        e = _window_bound(end, start_time, a0)
    except ValueError as exc:
        raise IngestError(path, str(exc)) from None
    if s is not None and e is not None and e <= s:
        raise IngestError(path, f"empty time window: end ({e:g} s) is not after start ({s:g} s)")
    return s, e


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

    def load(ci) -> bytes:  # in a worker thread: positional read, decompress, CRC (GIL freed)
        raw = os.pread(fd, ci.chunk_length, ci.chunk_start_offset)
        if len(raw) < ci.chunk_length:
            raise McapError(f"chunk runs past the end of the file ({len(raw)} of "
                            f"{ci.chunk_length} bytes)")
        if raw[0] != Opcode.CHUNK:
            raise McapError(f"the chunk index points at a record of opcode {raw[0]:#04x}, "
                            "not a chunk")
        return raw, _chunk_bytes(_chunk_view(raw), validate_crcs)

    # Threads pay off only with several chunks to overlap; a short file is read inline (the
    # pool's start-up costs more than it saves there).
    pool = concurrent.futures.ThreadPoolExecutor(2) if len(chunks) > INLINE_CHUNKS else \
        _InlinePool()
    ahead: collections.deque = collections.deque()
    todo = iter(chunks)
    # chunks are consumed in file order: the fingerprint takes each chunk's bytes as decoded
    # and reads the bytes between chunks (message indexes, summary) as it goes
    fingerprint: Fingerprint | None = Fingerprint(path)
    try:
        for ci in itertools.islice(todo, 3):  # keep three chunks in flight
            ahead.append((ci, pool.submit(load, ci)))
        while ahead:
            ci, fut = ahead.popleft()
            nxt = next(todo, None)
            if nxt is not None:
                ahead.append((nxt, pool.submit(load, nxt)))
            found: list = []
            runs: dict[int, _BlockRun] = {}
            try:
                raw, data = fut.result()
                if fingerprint is not None:
                    if ci.chunk_start_offset < fingerprint.size:  # overlapping index entries
                        fingerprint = None
                    else:
                        fingerprint.update_range(fd, ci.chunk_start_offset)
                        fingerprint.update(raw)
                        raw = None
                view = memoryview(data)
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
                                                     data=data[body + 22:body + length]))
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
        if fingerprint is not None:
            state["fingerprint"] = fingerprint.finish(fd)
    finally:
        for _, fut in ahead:
            fut.cancel()
        pool.shutdown(wait=True)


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


def _stored_meta(metadata: dict[str, dict[str, str]]) -> dict[str, Any] | None:
    rec = metadata.get(META_RECORD)
    if not rec or "meta" not in rec:
        return None
    try:
        return json.loads(rec["meta"])
    except ValueError:
        return None


def _build(path, state, sha256, fingerprint, *, channels, start, end, sort, units, assume_si, rate,
           axis) -> Recording:
    """Per-topic arrays -> one Recording: time axis, channel map, window, checks, meta."""
    plan: _Plan = state["plan"]
    cols = [c for c in plan.topics.values() if c.n]
    if not cols:
        why = "no messages before the damage" if state["truncated"] is not None else \
            "no messages with numeric samples"
        if (start is not None or end is not None) and state.get("decoded", 0) == 0:
            why = f"no samples in the window [{start}, {end})"
        if plan.skipped:
            why += "; skipped: " + ", ".join(f"{t!r} ({w})" for t, w in plan.skipped.items())
        raise IngestError(path, why)
    stored = _stored_meta(state["metadata"])
    own = all(c.layout.mode == "block" for c in cols)

    # one time axis for every topic (clutchbench blocks keep their time exactly as written)
    raws = [c.raw_time() for c in cols]
    origin = None if own else state.get("origin", raws[0][0][0] if len(raws[0][0]) else None)
    axes = [_axis(r, is_ns, origin) for r, is_ns in raws]
    time, _, start_time = axes[0]
    for c, (t, _, _) in zip(cols[1:], axes[1:]):
        if len(t) != len(time) or not np.array_equal(t, time):
            raise IngestError(path, f"topics {cols[0].topic!r} ({len(time)} samples) and "
                              f"{c.topic!r} ({len(t)} samples) are not sampled at the same "
                              "times; read them one at a time with topics=[...]")
    start_time_source = None
    if start_time:
        start_time_source = "log time" if cols[0].layout.time_kind == "log" else "payload"
    if stored is not None:
        start_time, start_time_source = stored.get("start_time"), None
    elif start_time is None:  # payload time relative: the log time says when it began
        first_log = state.get("first_log", cols[0].first_log)
        if first_log >= EPOCH_THRESHOLD_S * _NS:
            start_time, start_time_source = _iso(first_log), "log time of the first message"

    # columns: field names (prefixed with the topic where two topics use the same name)
    fields = [(c, name, unit) for c in cols for name, unit in c.layout.fields]
    plain = [name for _, name, _ in fields]
    clash = len(set(plain)) < len(plain)
    names_units = [((f"{_label(c.topic)}.{name}" if clash else name), unit)
                   for c, name, unit in fields]
    values = cols[0].values() if len(cols) == 1 else np.hstack([c.values() for c in cols])
    explicit = channels
    if own and channels is None:  # a clutchbench file: its columns already are the channels
        present = {n for n, _ in names_units}
        explicit = {k: (k if k in present else None)
                    for k in ("torque", "speed_drive", "speed_driven")}
    by_convention = any(c.layout.si_by_convention for c in cols)
    chmap = map_channels(names_units, explicit, path, units=units,
                         assume_si=assume_si or by_convention)
    channel_meta = chmap.meta()
    if by_convention and not assume_si:  # not a guess: ROS 2 messages are SI by definition
        for entry in channel_meta.values():
            if entry.pop("assumed_unit", False):
                entry["unit"] = entry["si_unit"]
                entry["note"] = "no unit declared; SI by ROS REP 103"
    index = {n: j for j, (n, _) in enumerate(names_units)}
    order = [index[src] for src, _ in chmap.values()]
    if order != list(range(values.shape[1])):
        values = np.asfortranarray(values[:, order])
    out_names = list(chmap.keys())
    for j, name in enumerate(out_names):
        f = chmap.factor(name)
        if f != 1.0:
            values[:, j] *= f

    # the window, exact on the axis; then the time-axis checks
    s = e = None
    if start is not None or end is not None:
        s, e = state["window"] if "window" in state else \
            _window(path, start, end, start_time, float(time[0]))
        keep = np.ones(len(time), dtype=bool)
        if s is not None:
            keep &= time >= s
        if e is not None:
            keep &= time < e
        time, values = time[keep], values[keep]
        if not len(time):
            raise IngestError(path, f"no samples in the window [{s}, {e}) s")
    first_topic = cols[0].topic
    if rate:
        nominal = float(rate)
    elif stored is not None:
        nominal = stored.get("nominal_rate")
    else:
        nominal = next((c.layout.rate for c in cols if c.layout.rate), None)
    time, values, issues, rate_measured = check_and_scan(
        time, values, out_names, path=path, sort=sort, nominal_rate=nominal,
        locate=lambda i: f"sample {i} of topic {first_topic!r}")
    markers = sum(c.markers for c in cols)
    if markers:
        issues.append(DataIssue("error_marker", f"{markers} non-numeric value(s) in numeric "
                                "fields read as NaN", count=markers))
    if state["truncated"] is not None:
        issues.append(DataIssue(
            "truncated", f"file ends mid-record at byte {state['truncated']} (no summary or "
            f"footer: the recording was cut off); {state['decoded']} message(s) before the "
            "damage were recovered", where=f"byte {state['truncated']}"))

    data = pd.DataFrame(values, index=pd.Index(time, name="time"), columns=out_names,
                        copy=False)
    if own and cols[0].layout.dtypes:
        src_dtype = dict(zip([n for n, _ in cols[0].layout.fields], cols[0].layout.dtypes))
        for name, (src, _) in chmap.items():
            if src_dtype.get(src, "float64") != "float64":
                data[name] = data[name].astype(src_dtype[src])
    sources = {c.topic: c.layout.time_source for c in cols}
    time_source = next(iter(sources.values())) if len(set(sources.values())) == 1 else sources
    header = state["header"]
    meta: dict[str, Any] = {
        "source": str(path), "format": "mcap", "sha256": sha256, "fingerprint": fingerprint,
        "nominal_rate": nominal,
        "measured_rate": rate_measured, "start_time": start_time,
        "channels": channel_meta, "issues": [i.to_dict() for i in issues], "processing": [],
        "header": {"metadata": {k: v for k, v in state["metadata"].items() if k != META_RECORD}},
        "time_source": time_source,
        "mcap": {"start_time_source": start_time_source, "profile": getattr(header, "profile", None),
                 "library": getattr(header, "library", None),
                 "topics": {c.topic: {"messages": c.messages, "samples": int(c.n),
                                      "time_source": c.layout.time_source} for c in cols},
                 "skipped_topics": dict(plan.skipped), "indexed": state["indexed"],
                 "messages_decoded": int(state.get("decoded", 0)),
                 "chunks": int(state.get("chunks", 0)),
                 "chunks_read": int(state.get("chunks_read", 0))},
    }
    if stored is not None:
        _restore(meta, stored, channels, (s, e))
    params: dict[str, Any] = {"topics": sorted(sources), "start": s, "end": e, "sort": sort}
    if any(c.layout.fields and ".torque." in c.layout.fields[0][0] for c in cols):
        params["axis"] = axis
    if channels:
        params["channels"] = dict(channels)
    meta["processing"].append(processing_step("read_mcap", **params))
    return Recording(data, meta)


def _restore(meta, stored, channels, window) -> None:
    """A file written by :func:`write_mcap`: give back the Recording's own metadata.

    ``source`` / ``format`` / ``sha256`` describe the MCAP file; those of the file the
    Recording was first read from move to ``meta["derived_from"]``. Stored issues are kept
    (within the window, if one was read) and new ones added; the processing trail continues.
    """
    for key, value in stored.items():
        if key not in ("source", "format", "sha256", "fingerprint", "measured_rate", "issues",
                       "processing", "channels", "time_source", "mcap"):
            meta[key] = value
    meta["derived_from"] = stored.get("derived_from") or {
        k: stored.get(k) for k in ("source", "format", "sha256")}
    if channels is None:
        stored_ch = stored.get("channels") or {}
        meta["channels"] = {name: stored_ch.get(name, entry)
                            for name, entry in meta["channels"].items()}
    s, e = window
    kept = []
    for issue in stored.get("issues") or []:
        t = issue.get("start")
        if t is not None and ((s is not None and t < s) or (e is not None and t >= e)):
            continue
        kept.append(issue)
    meta["issues"] = kept + [i for i in meta["issues"] if i not in kept]
    meta["processing"] = list(stored.get("processing") or [])


# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------
def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, (Path, _dt.datetime, _dt.date, pd.Timestamp)):
        return str(obj)
    return obj


def write_mcap(recording: Recording, path: str | Path, *, force: bool = False,
               block: int = 1000, chunk_size: int = 1 << 20,
               trail: Mapping[str, Any] | None = None) -> Path:
    """Write a Recording as MCAP in clutchbench's batched schema (docs/formats.md).

    One message per ``block`` samples on topic ``/clutchbench/recording``: a 16-byte header
    then raw little-endian float64 arrays of time (s) and of each channel; zstd chunks of
    about ``chunk_size`` bytes; the Recording's ``meta`` as JSON in the metadata record
    ``clutchbench.recording``. :func:`read_mcap` gives the same data (bit for bit), channel map,
    start time, header, issues and processing trail back.

    Parameters
    ----------
    recording : Recording
    path : str or Path
        The output file; written to a temporary file in the same directory and renamed, so a
        failure never leaves a half-written file.
    force : bool
        Overwrite an existing file (default: refuse, :class:`FileExistsError`).
    block : int
        Samples per message (default 1000 = 1 s at 1 kHz).
    chunk_size : int
        Uncompressed chunk size in bytes.
    trail : mapping, optional
        Replacements for this write's processing-trail entry, e.g. ``{"at": ..., "path": ...}``:
        by default it records the time of writing and ``path`` as given, so two writes of one
        Recording differ in those bytes; fixed values make the file byte-reproducible (the
        bundled example campaigns use this).

    Returns
    -------
    Path
    """
    path = Path(path)
    if path.exists() and not force:
        raise FileExistsError(f"{path} exists; pass force=True (--force) to overwrite it")
    if block < 1:
        raise ValueError("block must be at least 1 sample")
    data = recording.data
    if not len(data):
        raise ValueError("cannot write an empty recording")
    names = [str(c) for c in data.columns]
    dtypes = [str(data[c].dtype) for c in data.columns]
    try:
        values = data.to_numpy(dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"every channel must be numeric to be written as MCAP: {exc}") from None
    for j, (name, dt, col) in enumerate(zip(names, dtypes, data.columns)):
        if dt != "float64" and not np.array_equal(values[:, j], data[col].to_numpy(),
                                                  equal_nan=True):
            raise ValueError(f"channel {name!r} ({dt}) is not exactly representable as float64")
    time = recording.time
    chmeta = recording.meta.get("channels") or {}
    columns = [{"name": n, "unit": (chmeta.get(n) or {}).get("si_unit")} for n in names]
    spec = {"format": BLOCK_ENCODING, "byte_order": "little", "dtype": "float64",
            "time": {"name": "time", "unit": "s"}, "columns": columns, "dtypes": dtypes}
    stored = _jsonable(dict(recording.meta))
    step = processing_step("write_mcap", path=str(path), block=block)
    if trail:
        step["params"]["path"] = str(trail.get("path", step["params"]["path"]))
        step["at"] = str(trail.get("at", step["at"]))
    stored["processing"] = list(stored.get("processing") or []) + [step]
    base = 0
    if recording.meta.get("start_time"):
        try:
            base = int(pd.Timestamp(recording.meta["start_time"]).value)
        except (ValueError, TypeError):
            base = 0
        base = max(base, 0)
    t0 = float(time[0])
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "wb") as out:
            writer = Writer(out, chunk_size=chunk_size, compression=CompressionType.ZSTD)
            writer.start(profile="clutchbench", library=f"clutchbench ingest.mcap ({BLOCK_ENCODING})")
            writer.add_metadata(META_RECORD, {"meta": json.dumps(stored, allow_nan=True),
                                              "samples": str(len(time)), "block": str(block),
                                              "format": BLOCK_ENCODING})
            schema_id = writer.register_schema(BLOCK_SCHEMA, BLOCK_ENCODING,
                                               json.dumps(spec).encode())
            nominal = recording.meta.get("nominal_rate")
            channel_id = writer.register_channel(
                BLOCK_TOPIC, BLOCK_ENCODING, schema_id,
                metadata={"rate": repr(float(nominal))} if nominal else {})
            m = values.shape[1]
            for seq, i in enumerate(range(0, len(time), block)):
                t = time[i:i + block]
                k = len(t)
                payload = b"".join((_BLOCK_HEAD.pack(_BLOCK_MAGIC, m, k),
                                    t.astype("<f8", copy=False).tobytes(),
                                    values[i:i + k].T.astype("<f8", copy=False).tobytes()))
                log_time = base + int(round((float(t[0]) - t0) * _NS))
                writer.add_message(channel_id, log_time, payload, log_time, sequence=seq)
            writer.finish()
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


__all__ = ["read_mcap", "write_mcap", "decode_block", "decoder_factories", "JsonDecoderFactory",
           "BlockDecoderFactory", "MCAP_MAGIC", "BLOCK_ENCODING", "BLOCK_SCHEMA", "BLOCK_TOPIC",
           "META_RECORD"]
