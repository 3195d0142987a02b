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

The reader is in pieces, one idea each: :mod:`ingest.mcap_layouts` (decoders; which fields of a
topic's messages are samples and where time comes from), :mod:`ingest.mcap_chunks` (where
messages come from: indexed chunks, the library's ``iter_messages``, record by record),
:mod:`ingest.mcap_collect` (messages -> preallocated arrays), :mod:`ingest.mcap_build` (arrays
-> Recording) and :mod:`ingest.mcap_writer` (:func:`write_mcap`); this module drives them.
"""

from __future__ import annotations

import datetime as _dt
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from mcap.reader import make_reader
from tqdm import tqdm

from ingest.filehash import fingerprint_file
from ingest.recording import IngestError, Recording, option_text

from ingest.mcap_blocks import read_block_rows
from ingest.mcap_build import _build, _stored_meta, _window
from ingest.mcap_chunks import MESSAGE_READERS, _indexed_messages, _stream_messages
from ingest.mcap_collect import TimeOutOfRange, _Plan, _axis, _collect
from ingest.mcap_layouts import (
    BLOCK_ENCODING,
    BLOCK_SCHEMA,
    BLOCK_TOPIC,
    BlockDecoderFactory,
    JsonDecoderFactory,
    MCAP_MAGIC,
    META_RECORD,
    _NS,
    decode_block,
    decoder_factories,
)
from ingest.mcap_writer import write_mcap

#: Extra log time read on each side of a window (s): covers the offset between a payload stamp
#: and the log time (assumed below 0.5 s: a logger that lags more is a broken logger).
WINDOW_SLACK_S = 0.5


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
        raise IngestError(path, f"unknown vector axis {axis!r}, given with "
                          f"{option_text('axis', axis)}; the axes are 'x', 'y' and 'z'")
    if reader not in MESSAGE_READERS:
        raise IngestError(path, f"unknown message reader {reader!r}, given with "
                          f"{option_text('reader', reader)}; the readers are "
                          f"{', '.join(map(repr, sorted(MESSAGE_READERS)))}")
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
                raise IngestError(path, f"no topic {missing[0]!r} in the file, given with "
                                  f"{option_text('topics', topics)}; topics found: "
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
            col = None
            if messages_of is _indexed_messages and lo is None and hi is None:
                col = _whole_block_channel(fh, summary, selected, by_topic, path, state, bar,
                                           validate_crcs)
            state["rows_by_index"] = col is not None
            if col is not None:
                plan.topics[col.topic] = col
            else:
                messages = messages_of(fh, summary, selected, lo, hi, validate_crcs, path,
                                       state)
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
                raise IngestError(path, f"no topic {missing[0]!r} in the file, given with "
                                  f"{option_text('topics', topics)}; topics found: "
                                  f"{sorted(state.get('topics_seen', ())) or 'none'}")
    state["plan"] = plan
    return state


def _whole_block_channel(fh, summary, selected, by_topic, path, state, bar, validate_crcs):
    """A whole read of one ``clutchbench.block/1`` channel written by :func:`write_mcap`
    (its metadata record states the block size): rows placed by the message index and put in
    place by the reading threads (:mod:`ingest.mcap_blocks`); None when that does not apply."""
    chans = [ch for t in selected for ch in by_topic.get(t, [])]
    if len(chans) != 1 or chans[0].message_encoding != BLOCK_ENCODING:
        return None
    try:
        block = int(state["metadata"].get(META_RECORD, {}).get("block", ""))
    except ValueError:
        return None
    return read_block_rows(fh, summary, chans[0], block, path, state, bar, validate_crcs)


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
    try:
        t_axis, origin, start_time = _axis(raw, is_ns, raw[0])
    except TimeOutOfRange as exc:
        raise IngestError(path, str(exc)) from None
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
    # without a spacing (one message on the topic: write_mcap's default block is 33 s at
    # 1 kHz; or no statistics) how far a message reaches back is unknown: read from the start
    reach_unknown = col.layout.mode != "scalar" and spacing <= 0
    lo = None if s is None or reach_unknown else \
        max(0, int(message.log_time + (s - a0) * _NS - lo_slack))
    hi = None if e is None else max(0, int(message.log_time + (e - a0) * _NS + base))
    if lo is not None and hi is not None and hi <= lo:
        hi = lo + 1
    return lo, hi

__all__ = ["read_mcap", "write_mcap", "decode_block", "decoder_factories", "JsonDecoderFactory",
           "BlockDecoderFactory", "MCAP_MAGIC", "BLOCK_ENCODING", "BLOCK_SCHEMA", "BLOCK_TOPIC",
           "META_RECORD"]
