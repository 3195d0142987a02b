"""MCAP messages -> samples: the decoders and, per topic, the layout (which fields are
samples, where time comes from), made from the topic's first message.

JSON (one sample or arrays of samples per message), ROS 2 (``std_msgs/msg/Float64``,
``geometry_msgs/msg/WrenchStamped``, plain numeric messages), protobuf, and clutchbench's
batched schema ``clutchbench.block/1`` (docs/formats.md). Used by :mod:`ingest.mcap`.
"""

from __future__ import annotations

import json
import numbers
import operator
import struct
from collections.abc import Callable
from typing import Any

import numpy as np
from mcap.decoder import DecoderFactory
from mcap.records import Channel, Schema
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory
from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory

from ingest.channels import is_time_name, split_name_unit, time_unit_in_name
from ingest.recording import IngestError, Metavar, option_text
from ingest.units import UnitError, si_factor


#: The 8 bytes every MCAP file starts (and ends) with.
MCAP_MAGIC = b"\x89MCAP0\r\n"
#: clutchbench's batched schema: message encoding, schema name, topic, metadata record name.
BLOCK_ENCODING = "clutchbench.block/1"
BLOCK_SCHEMA = "clutchbench.Block"
BLOCK_TOPIC = "/clutchbench/recording"
META_RECORD = "clutchbench.recording"
_BLOCK_HEAD = struct.Struct("<4sIQ")  # magic, number of channel columns, number of samples
_BLOCK_MAGIC = b"CBB1"  # explicit time: n float64 times, then each column's n float64 values
#: regular time: after the head, int64 ``k0`` and float64 ``d``; the times are (k0 + i) / d
#: (docs/formats.md), then each column's n float64 values
_REGULAR_MAGIC = b"CBR1"
_REGULAR_TIME = struct.Struct("<qd")
_REGULAR_HEAD_SIZE = _BLOCK_HEAD.size + _REGULAR_TIME.size  # 32 bytes before the first column
#: float64 holds every integer up to this exactly: the bound on k0 + n of a regular block
_EXACT_INTEGERS = 2 ** 53
#: A time at or after this many seconds since 1970 is Unix time (2001-09-09T01:46:40Z).
EPOCH_THRESHOLD_S = 1e9
_NS = 1_000_000_000


class JsonDecoderFactory(DecoderFactory):
    """Decode messages with message encoding ``json`` (UTF-8 JSON text) with :func:`json.loads`."""

    def decoder_for(self, message_encoding: str, schema: Schema | None):
        return json.loads if message_encoding == "json" else None


class BlockDecoderFactory(DecoderFactory):
    """Decode ``clutchbench.block/1`` messages with :func:`decode_block`."""

    def decoder_for(self, message_encoding: str, schema: Schema | None):
        return decode_block if message_encoding == BLOCK_ENCODING else None


def regular_time(k0: int, d: float, n: int, out: np.ndarray | None = None) -> np.ndarray:
    """The times of a regular block, ``(k0 + i) / d`` for ``i < n``, in float64: the integers
    are exact (below 2**53) and the division is IEEE-754's, correctly rounded, so any reader
    gets the same bits. Written into ``out`` if given."""
    return np.divide(np.arange(k0, k0 + n, dtype=np.float64), d, out=out)


def regular_parameters(head, offset: int, n: int) -> tuple[int, float]:
    """``(k0, d)`` of a regular block's head at ``offset``; ValueError if they cannot be (d
    not a positive finite number, k0 + n beyond float64's exact integers)."""
    k0, d = _REGULAR_TIME.unpack_from(head, offset)
    if not (0.0 < d < float("inf")) or abs(k0) + n > _EXACT_INTEGERS:
        raise ValueError(f"regular {BLOCK_ENCODING} block with k0 = {k0}, d = {d!r}: the times "
                         "(k0 + i) / d need a positive finite d and |k0| + n <= 2**53")
    return k0, d


def regular_clock(time: np.ndarray, rates) -> tuple[int, float] | None:
    """``(k0, d)`` such that ``time[i] == (k0 + i) / d`` bit for bit for every ``i``, trying each
    whole-numbered rate of ``rates`` (Hz) as ``d``; None if none does. A 1 kHz axis read from
    a CSV (``0.001``, ``0.002``, ...: each the float64 nearest to k / 1000, as the division
    gives) or made as ``np.arange(n) / 1000`` is one; a jittered or gapped one is not."""
    n = len(time)
    if not n:
        return None
    tried = set()
    for rate in rates:
        try:
            d = float(rate)
        except (TypeError, ValueError):
            continue
        if not (0.0 < d < _EXACT_INTEGERS) or d != round(d) or d in tried:
            continue  # (the stated and the measured rate are often the same: one pass)
        tried.add(d)
        k0 = round(float(time[0]) * d)
        if abs(k0) + n > _EXACT_INTEGERS or abs(float(time[0]) * d - k0) > 1e-6:
            continue
        if np.array_equal(regular_time(k0, d, n), time):
            return int(k0), d
    return None


def decode_block(data: bytes) -> np.ndarray:
    """One ``clutchbench.block/1`` payload -> a ``(1 + m, n)`` float64 array: a read-only view
    on the payload for explicit time (magic ``CBB1``), a new array for regular time
    (``CBR1``, its times computed by :func:`regular_time`).

    Row 0 is time in s, rows 1..m the channels in the order of the schema's ``columns``.
    """
    if len(data) < _BLOCK_HEAD.size:
        raise ValueError("block payload shorter than its 16-byte header")
    magic, ncols, n = _BLOCK_HEAD.unpack_from(data)
    if magic == _BLOCK_MAGIC and len(data) == _BLOCK_HEAD.size + 8 * n * (ncols + 1):
        return np.frombuffer(data, "<f8", offset=_BLOCK_HEAD.size).reshape(ncols + 1, n)
    if magic == _REGULAR_MAGIC and len(data) == _REGULAR_HEAD_SIZE + 8 * n * ncols:
        k0, d = regular_parameters(data, _BLOCK_HEAD.size, n)
        out = np.empty((ncols + 1, n))
        regular_time(k0, d, n, out=out[0])
        out[1:] = np.frombuffer(data, "<f8", offset=_REGULAR_HEAD_SIZE).reshape(ncols, n)
        return out
    raise ValueError(f"not a {BLOCK_ENCODING} payload (magic {magic!r}, {len(data)} bytes "
                     f"for {n} samples x {ncols + 1} arrays)")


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
                 t0_get=None, dt=None, dt_get=None, rate=None, keys=None, time_scale=1.0):
        self.mode, self.fields, self.get, self.keys = mode, fields, get, keys
        self.time_scale = time_scale  # s per unit of a "seconds" payload time (ms: 1e-3)
        self.time_form = "explicit"  # block time: "explicit" arrays or "regular" (k0 + i) / d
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


def _time_scale(path, topic, key: str, units: dict) -> float:
    """Seconds per unit of a JSON time field: its declared unit, the unit in its name
    (``t [ms]``), or a unit word after its first word (``time_ms``); else 1 (seconds)."""
    name, unit = split_name_unit(key)
    unit = units.get(key, units.get(name, unit)) or time_unit_in_name(name)
    if unit is None:
        return 1.0
    try:
        return si_factor(unit, "time")
    except UnitError:
        raise IngestError(path, f"topic {topic!r}: time field {key!r} has unit {unit!r}, not a "
                          "unit of time") from None


def _json_layout(path, topic, d, units, rate) -> _Layout | None:
    if not isinstance(d, dict):
        return None
    time_key = None
    for k, v in d.items():
        if is_time_name(split_name_unit(k)[0]) and (_is_number(v) or _is_number_list(v) or
                                                    _is_stamp_dict(v)):
            time_key = k
            break
    # a time field in ms / us / ns ("time_ms", "t [ms]", "timestamp_ns", or a declared unit)
    # is scaled to s; it was read as seconds (an axis 1000 times too long)
    scale = 1.0 if time_key is None or _is_stamp_dict(d[time_key]) else \
        _time_scale(path, topic, time_key, units)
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
                              "array ('t'), nor 't0'/'dt', nor a rate; give the sample rate "
                              f"with {option_text('rate', Metavar('HZ'))}")
        if scale != 1.0 and "time_get" not in kw:
            raise IngestError(path, f"topic {topic!r}: time field {time_key!r} is not in seconds "
                              "and the samples are spaced by dt; write the time in s")
        if kind == "seconds" and "time_get" not in kw:
            kw["t0_get"] = operator.itemgetter(t0_key)
        if dt_key:
            kw["dt_get"] = operator.itemgetter(dt_key)
        elif rate:  # a time array needs neither (1.0 / None was a TypeError traceback)
            kw["dt"] = 1.0 / rate
        fields = named(arrays)
        get = lambda m, keys=tuple(arrays): [m[k] for k in keys]  # noqa: E731
        return _Layout("arrays", fields, get, kind, src, time_scale=scale, **kw)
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
    return _Layout("scalar", fields, _dict_getter(keys), kind, src, ntime=ntime, keys=keys,
                   time_scale=scale if kind == "seconds" else 1.0)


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
    tname = time_arr or time_s
    scale = _time_scale(path, topic, tname.split(".")[-1], units) if tname else 1.0

    def named(paths):
        return [(split_name_unit(p)[0], units.get(p, split_name_unit(p)[1])) for p in paths]

    if arrays:
        t0 = next((p for p in scalars if p.split(".")[-1] in ("t0", "start")), None)
        dt = next((p for p in scalars if p.split(".")[-1] in ("dt", "period")), None)
        kw: dict[str, Any] = {}
        if time_arr:
            kw["time_get"], kind, src = operator.attrgetter(time_arr), "seconds", f"payload {time_arr!r}"
        elif (t0 or time_s) and (dt or rate):
            if scale != 1.0 and not t0:
                raise IngestError(path, f"topic {topic!r}: time field {time_s!r} is not in "
                                  "seconds and the samples are spaced by dt; write it in s")
            kw["t0_get"] = operator.attrgetter(t0 or time_s)
            kind, src = "seconds", f"payload {(t0 or time_s)!r} + dt"
        elif dt or rate:
            kind, src = "log", "log time + dt"
        else:
            raise IngestError(path, f"topic {topic!r} carries arrays of samples but neither a time "
                              "array, nor t0/dt, nor a rate; give the sample rate with "
                              f"{option_text('rate', Metavar('HZ'))}")
        if dt:
            kw["dt_get"] = operator.attrgetter(dt)
        elif rate:
            kw["dt"] = 1.0 / rate
        getters = [operator.attrgetter(p) for p in arrays]
        return _Layout("arrays", named(arrays), lambda m, g=tuple(getters): [x(m) for x in g],
                       kind, src, time_scale=scale if time_arr else 1.0, **kw)
    if not scalars:
        return None
    if stamp:
        get = operator.attrgetter(f"{stamp}.seconds", f"{stamp}.nanos", *scalars)
        return _Layout("scalar", named(scalars), get, "sec_nanos", f"payload {stamp!r}", ntime=2)
    if time_s:
        get = operator.attrgetter(time_s, *scalars)
        return _Layout("scalar", named(scalars), get, "seconds", f"payload {time_s!r}", ntime=1,
                       time_scale=scale)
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
    # how write_mcap wrote the blocks' time (each block's magic says it too): the index read
    # of ingest/mcap_blocks.py needs it before decompressing anything, for the record size
    time_spec = spec.get("time")
    layout.time_form = time_spec.get("form", "explicit") if isinstance(time_spec, dict) \
        else "explicit"
    return layout
