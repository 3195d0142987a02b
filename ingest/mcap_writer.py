"""``ingest.write_mcap``: a Recording as MCAP in clutchbench's batched schema
(``clutchbench.block/1``, docs/formats.md), zstd chunks, the metadata in a metadata record.
"""

from __future__ import annotations

import datetime as _dt
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from mcap.records import Channel, Schema

from ingest.atomic import replace_atomically
from ingest.mcap_file import DEFAULT_ZSTD_LEVEL, write_single_channel
from ingest.mcap_layouts import (
    BLOCK_ENCODING,
    BLOCK_SCHEMA,
    BLOCK_TOPIC,
    META_RECORD,
    _BLOCK_HEAD,
    _BLOCK_MAGIC,
    _NS,
    _REGULAR_MAGIC,
    _REGULAR_TIME,
    regular_clock,
)
from ingest.recording import CANONICAL_UNITS, Recording, option_text, processing_step


def _jsonable(obj: Any) -> Any:
    # NaN/inf are kept (written with allow_nan=True), so that the meta reads back from the MCAP
    # file as it was; toolkit.text_format._jsonable turns them to null for strict JSON output.
    # ingest may not import toolkit, hence two.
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
               block: int | None = None, chunk_size: int = 1 << 20,
               trail: Mapping[str, Any] | None = None,
               zstd_level: int = DEFAULT_ZSTD_LEVEL, time_form: str = "auto") -> Path:
    """Write a Recording as MCAP in clutchbench's batched schema (docs/formats.md).

    One message per ``block`` samples on topic ``/clutchbench/recording``: a 16-byte header
    then raw little-endian float64 arrays of time (s) and of each channel (or, for a regular
    clock, the two numbers its times are computed from, see ``time_form``); zstd chunks of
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
    block : int, optional
        Samples per message. Default: as many as fill one chunk (32 768 for time and three
        channels in 1 MiB chunks, 33 s at 1 kHz), so that each chunk is one message and a
        whole read decompresses it straight into the columns (:mod:`ingest.mcap_blocks`); a
        window is read by chunks either way, so smaller messages buy nothing there.
    chunk_size : int
        Uncompressed chunk size in bytes.
    zstd_level : int
        zstd level of the chunks (default -1, zstd's first fast level: files about 13 % larger
        than at the library default 3, read about three times faster; see
        :mod:`ingest.mcap_file`).
    time_form : {"auto", "explicit", "regular"}
        How the blocks carry time. ``"regular"``: as ``(k0 + i) / d`` (two numbers a block,
        docs/formats.md), which is possible when the time axis is exactly that for a
        whole-numbered rate ``d`` (a 1 kHz axis read from a CSV, or made as
        ``np.arange(n) / 1000``; ValueError otherwise); a read then computes the times instead
        of decompressing them, which was two thirds of zstd's work on the ingest benchmark's
        hour. ``"explicit"``: every time as a float64 (any axis, jittered or gapped; the only
        form clutchbench before 2026-12-18 reads). ``"auto"`` (default): regular where possible.
        Either way the read gives the axis back bit for bit.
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
        raise FileExistsError(f"{path}: exists; overwrite it with {option_text('force', True)}")
    data = recording.data
    if not len(data):
        raise ValueError("cannot write an empty recording")
    if block is None:
        block = max(1, chunk_size // (8 * (len(data.columns) + 1)))
    if block < 1:
        raise ValueError("block must be at least 1 sample")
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
    # a canonical channel is in its SI unit by definition (as write_csv writes it), also when
    # the Recording was built in code without meta["channels"]: without it the file was
    # unreadable ("taken as torque but has no unit")
    columns = [{"name": n, "unit": (chmeta.get(n) or {}).get("si_unit") or CANONICAL_UNITS.get(n)}
               for n in names]
    if time_form not in ("auto", "explicit", "regular"):
        raise ValueError(f"time_form must be 'auto', 'explicit' or 'regular', not {time_form!r}")
    nominal = recording.meta.get("nominal_rate")
    clock = None
    if time_form != "explicit":
        rates = [nominal, recording.meta.get("measured_rate")]
        if len(time) > 1 and time[-1] > time[0]:
            rates.append(round((len(time) - 1) / (float(time[-1]) - float(time[0]))))
        clock = regular_clock(time, rates)
        if clock is None and time_form == "regular":
            raise ValueError("time_form='regular': the time axis is not (k0 + i) / d for a "
                             "whole-numbered rate d (jittered, gapped or at a fractional rate)")
    # explicit time is said by saying nothing: such a file is byte for byte what clutchbench
    # wrote before regular time existed (the bundled campaigns' MCAP files are)
    time_spec = {"name": "time", "unit": "s"} if clock is None else \
        {"name": "time", "unit": "s", "form": "regular"}
    spec = {"format": BLOCK_ENCODING, "byte_order": "little", "dtype": "float64",
            "time": time_spec, "columns": columns, "dtypes": dtypes}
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

    m = values.shape[1]
    schema = Schema(id=1, name=BLOCK_SCHEMA, encoding=BLOCK_ENCODING,
                    data=json.dumps(spec).encode())
    channel = Channel(id=1, topic=BLOCK_TOPIC, message_encoding=BLOCK_ENCODING, schema_id=1,
                      metadata={"rate": repr(float(nominal))} if nominal else {})

    def messages():
        for seq, i in enumerate(range(0, len(time), block)):
            t = time[i:i + block]
            k = len(t)
            if clock is None:
                head = (_BLOCK_HEAD.pack(_BLOCK_MAGIC, m, k), t.astype("<f8", copy=False).tobytes())
            else:
                head = (_BLOCK_HEAD.pack(_REGULAR_MAGIC, m, k),
                        _REGULAR_TIME.pack(clock[0] + i, clock[1]))
            payload = b"".join((*head, values[i:i + k].T.astype("<f8", copy=False).tobytes()))
            yield base + int(round((float(t[0]) - t0) * _NS)), seq, payload

    def write(tmp: str) -> None:
        with open(tmp, "wb") as out:
            write_single_channel(
                out, profile="clutchbench", library=f"clutchbench ingest.mcap ({BLOCK_ENCODING})",
                metadata={META_RECORD: {"meta": json.dumps(stored, allow_nan=True),
                                        "samples": str(len(time)), "block": str(block),
                                        "format": BLOCK_ENCODING}},
                schema=schema, channel=channel, messages=messages(), chunk_size=chunk_size,
                zstd_level=zstd_level)

    replace_atomically(path, write, suffix=".tmp")
    return path
