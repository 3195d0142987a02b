"""Per-topic arrays -> one :class:`~ingest.recording.Recording`: the time axis, the channel
map, the window, the checks and ``meta``; a file written by :func:`ingest.write_mcap` gets
its Recording's own metadata back. Used by :mod:`ingest.mcap`.
"""

from __future__ import annotations

import datetime as _dt
import json
from typing import Any

import numpy as np
import pandas as pd

from ingest.channels import map_channels
from ingest.data_checks import AxisFacts, check_and_scan
from ingest.mcap_collect import TimeOutOfRange, _Plan, _axis, _iso
from ingest.mcap_layouts import EPOCH_THRESHOLD_S, META_RECORD, _NS, _label
from ingest.recording import (DataIssue, IngestError, Metavar, Recording, option_text,
                              processing_step)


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
        why = (f"no messages before the damage at byte {state['truncated']} (the file is "
               "cut off or damaged before its first message)"
               if state["truncated"] is not None else "no messages with numeric samples")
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
    try:
        axes = [_axis(r, is_ns, origin) for r, is_ns in raws]
    except TimeOutOfRange as exc:
        raise IngestError(path, str(exc)) from None
    time, _, start_time = axes[0]
    # a windowed read decoded the chunks that overlap the window, which is what is counted
    counted = " in the chunks read for the window" if start is not None or end is not None \
        else ""
    for c, (t, _, _) in zip(cols[1:], axes[1:]):
        if len(t) != len(time) or not np.array_equal(t, time):
            raise IngestError(path, f"topics {cols[0].topic!r} ({len(time)} samples{counted}) "
                              f"and {c.topic!r} ({len(t)} samples) are not sampled at the same "
                              "times; read them one at a time, as with "
                              f"{option_text('topics', [cols[0].topic])}")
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
        if "torque" not in present:
            # not one write_mcap file (a Recording always has a torque): e.g. two block topics
            # whose columns clash ('a.torque', 'b.torque'); map the torque by name and unit,
            # so that the error says it is ambiguous rather than that there is none
            del explicit["torque"]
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
    known = None
    facts = cols[0].axis_facts if len(cols) == 1 else None
    if facts is not None and time is raws[0][0] and s is None and e is None:
        # the block reader's facts are of these very rows and this very axis (not shifted,
        # not cut, not reordered)
        step, step_min, step_max, nan_free = facts
        known = AxisFacts(step, step_min, step_max, tuple(nan_free[j] for j in order))
    time, values, issues, rate_measured = check_and_scan(
        time, values, out_names, path=path, sort=sort, nominal_rate=nominal,
        locate=lambda i: f"sample {i} of topic {first_topic!r}", known=known)
    markers = sum(c.markers for c in cols)
    if markers:
        issues.append(DataIssue("error_marker", f"{markers} non-numeric value(s) in numeric "
                                "fields read as NaN", count=markers))
    if state["truncated"] is not None:
        issues.append(DataIssue(
            "truncated", f"file ends mid-record at byte {state['truncated']} (no summary or "
            f"footer: the recording was cut off); {state['decoded']} message(s) before the "
            "damage were recovered", where=f"byte {state['truncated']}"))

    data = pd.DataFrame(values, index=pd.Index(time, name="time", copy=False),
                        columns=out_names,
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
                 "chunks_read": int(state.get("chunks_read", 0)),
                 "rows_by_index": bool(state.get("rows_by_index", False))},
    }
    if stored is not None:
        _restore(meta, stored, channels, (s, e), units)
    params: dict[str, Any] = {"topics": sorted(sources), "start": s, "end": e, "sort": sort}
    if any(c.layout.fields and ".torque." in c.layout.fields[0][0] for c in cols):
        params["axis"] = axis
    if channels:
        params["channels"] = dict(channels)
    meta["processing"].append(processing_step("read_mcap", **params))
    return Recording(data, meta)


def _restore(meta, stored, channels, window, units=None) -> None:
    """A file written by :func:`write_mcap`: give back the Recording's own metadata.

    ``source`` / ``format`` / ``sha256`` describe the MCAP file; those of the file the
    Recording was first read from move to ``meta["derived_from"]``. Stored issues are kept
    (within the window, if one was read) and new ones added; the processing trail continues.
    A channel whose unit the caller overrode (``units=``) keeps the entry of this read, which
    says the unit and factor applied (the stored one would say its values are as written).
    """
    for key, value in stored.items():
        if key not in ("source", "format", "sha256", "fingerprint", "measured_rate", "issues",
                       "processing", "channels", "time_source", "mcap"):
            meta[key] = value
    meta["derived_from"] = stored.get("derived_from") or {
        k: stored.get(k) for k in ("source", "format", "sha256")}
    if channels is None:
        stored_ch = stored.get("channels") or {}
        overridden = set(units or ())
        meta["channels"] = {name: entry if entry.get("source") in overridden
                            else stored_ch.get(name, entry)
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


def _window_bound(value, start_time: str | None, a0: float) -> float | None:
    """A window bound -> seconds on the recording's axis (datetime / ISO text = absolute)."""
    if value is None:
        return None
    if isinstance(value, (_dt.datetime, pd.Timestamp, str, np.datetime64)):
        stamp = pd.Timestamp(value)
        stamp = stamp.tz_localize("UTC") if stamp.tzinfo is None else stamp.tz_convert("UTC")
        if start_time is None:
            raise ValueError("an absolute window bound (a date and time) but the file gives "
                             "no absolute start time; give the window in seconds on the "
                             f"recording's axis, with {option_text('start', Metavar('S'))} "
                             f"and {option_text('end', Metavar('S'))}")
        return a0 + (stamp - pd.Timestamp(start_time)).total_seconds()
    return float(value)


def _window(path, start, end, start_time, a0) -> tuple[float | None, float | None]:
    try:
        s = _window_bound(start, start_time, a0)
        e = _window_bound(end, start_time, a0)
    except ValueError as exc:
        raise IngestError(path, str(exc)) from None
    # an infinite bound on its own side is no bound (--end inf: to the end); NaN is no time
    for name, v in (("start", s), ("end", e)):
        if v is not None and np.isnan(v):
            raise IngestError(path, f"the window's {name} is NaN, not a time, given with "
                              f"{option_text(name, float(v))}; give seconds or leave it out")
    if s == -np.inf:
        s = None
    if e == np.inf:
        e = None
    if s == np.inf or e == -np.inf:
        name, value, how = ("start", s, "starts at +inf") if s == np.inf else \
            ("end", e, "ends at -inf")
        raise IngestError(path, f"empty time window: it {how}, given with "
                          f"{option_text(name, value)}")
    if s is not None and e is not None and e <= s:
        raise IngestError(path, f"empty time window: end ({e:g} s) is not after start ({s:g} s)")
    return s, e
