"""CSV bench recordings: dialects, preambles, units and time forms -> :class:`Recording`.

How a file is read (see ``docs/csv-dialects.md``):

1. The first 64 KiB are *sniffed*: encoding (UTF-8, else Latin-1), the exporter (plain CSV,
   NI LabVIEW ``.lvm``, HBM catman ASCII), the delimiter (tab, ``;``, ``,``), the decimal mark,
   the preamble (``key: value`` / ``key;value`` lines, LVM header blocks, catman global lines),
   the names row, a units row and other per-channel rows, and the line where the numbers start.
2. The table body is handed to ONE vectorised parser, :func:`pyarrow.csv.read_csv`, starting at
   that byte offset, with every column typed (float64, or timestamp for ISO 8601 time) and the
   DAQ error markers (``OverRange``, ``-inf``, ``NaN``, ...) as null values. No Python loop runs
   over rows on the happy path.
3. Only if that parse fails does a slow diagnostic pass run, to name the exact line and column
   (a non-numeric cell, a mixed decimal separator, a row with the wrong number of fields).
4. Columns are mapped to canonical channels (:func:`ingest.channels.map_channels`), converted to
   SI, the time axis is checked (:func:`ingest.data_checks.check_and_scan`) and gaps, NaN runs
   and rate mismatches are reported (:func:`ingest.data_checks.scan_data_issues`), never repaired.

:func:`write_csv` writes a Recording in three dialects that :func:`read_csv` reads back.

The pieces, one idea each: :mod:`ingest.csv_sniff` (step 1), :mod:`ingest.csv_preamble`
(metadata lines: rate, start time), :mod:`ingest.csv_table` (steps 2, 3 and the markers) and
:mod:`ingest.csv_writer` (:func:`write_csv`); this module reads (step 4).
"""

from __future__ import annotations

import csv as _csv
import re
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc

from ingest.channels import is_time_name, map_channels, split_name_unit, time_unit_in_name
from ingest.csv_preamble import (
    _ISO,
    check_zone,
    _parse_start,
    _quantity,
    _rate_from_header,
    _start_from_header,
)
from ingest.csv_sniff import ERROR_MARKERS, SNIFF_BYTES, _DELIM_NAMES, _is_value, _sniff
from ingest.csv_table import _Locator, _drop_blank_rows, _float_block, _marker_issues, _parse
from ingest.csv_writer import DIALECTS, write_csv
from ingest.filehash import Fingerprint
from ingest.mcap_layouts import EPOCH_THRESHOLD_S, MCAP_MAGIC
from ingest.data_checks import check_and_scan
from ingest.recording import (DataIssue, IngestError, Metavar, Recording, option_text,
                              processing_step)
from ingest.units import kind_of, same_unit, si_factor


def read_csv(
    path: str | Path,
    *,
    channels: dict[str, str | None] | None = None,
    sort: bool = False,
    encoding: str | None = None,
    delimiter: str | None = None,
    decimal: str | None = None,
    time_column: str | int | None = None,
    time_unit: str | None = None,
    rate: float | None = None,
    sha256: str = "lazy",
    **options: Any,
) -> Recording:
    """Read a CSV / LVM / catman ASCII bench recording.

    Parameters
    ----------
    path : str or Path
    channels : dict, optional
        ``canonical -> source column`` (``{"torque": "MD1 Torque"}``); wins over the automatic
        mapping (:func:`ingest.channels.map_channels`).
    sort : bool
        Reorder rows whose time goes backwards / keep the first of a repeated time (reported);
        without it those are an :class:`IngestError` naming the line.
    encoding, delimiter, decimal : str, optional
        Override the sniffed text encoding, field delimiter and decimal mark.
    time_column : str or int, optional
        Name or 0-based index of the time column; ``-1`` or ``False``-like ``"none"``: no time
        column (time from ``rate``).
    time_unit : str, optional
        Unit of a relative time column when the file does not state it (``"s"``, ``"ms"``).
    rate : float, optional
        Sample rate in Hz: the nominal rate, and the time axis when the file has no time column.
    sha256 : {"lazy", "eager"}
        When ``meta["sha256"]`` is computed. ``"lazy"`` (default): on first access, from the
        file read again and checked against the XXH3-128 fingerprint of the bytes parsed
        (``meta["fingerprint"]``); a file changed since is an :class:`IngestError` then.
        ``"eager"``: now, before returning (the same check).
    **options
        ``units`` (dict source name -> unit, overriding the file), ``assume_si`` (bool: take a
        canonical channel without unit as N·m / rad/s), ``timezone`` (IANA name for naive
        timestamps; default: taken as UTC), ``error_markers`` (extra marker strings).

    Returns
    -------
    Recording
        ``data`` in SI (time s, torque N·m, speeds rad/s); ``meta`` with source, format
        (``"csv"``, ``"lvm"``, ``"catman"``), sha256, nominal_rate, measured_rate, start_time
        (UTC ISO), channels, issues, processing, header, plus encoding, delimiter, decimal, time.

    Raises
    ------
    IngestError
        Naming the file and, where it applies, the line and column.
    """
    path = Path(path)
    if sha256 not in ("lazy", "eager"):
        raise ValueError(f"sha256={sha256!r}: must be 'lazy' or 'eager'")
    known = {"units", "assume_si", "timezone", "error_markers"}
    unknown = set(options) - known
    if unknown:
        raise TypeError(f"read_csv() got unexpected option(s) {sorted(unknown)}; "
                        f"known: {sorted(known)}")
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    check_zone(path, options.get("timezone"))
    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(SNIFF_BYTES)
    # ingest.read sniffs the content first; read_csv called directly on a binary file (an
    # MCAP, an executable) ended in the csv module's "new-line character seen in unquoted
    # field" traceback
    if head.startswith(MCAP_MAGIC):
        raise IngestError(path, "an MCAP file, not CSV text: read it with ingest.read or "
                          "ingest.read_mcap")
    if encoding is None and b"\x00" in head and not head.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise IngestError(path, "binary content (NUL bytes), not CSV text")
    try:
        lay = _sniff(path, head, size <= SNIFF_BYTES, encoding=encoding, delimiter=delimiter,
                     decimal=decimal)
    except _csv.Error as exc:
        raise IngestError(path, f"not delimited text ({exc})") from None
    markers = tuple(ERROR_MARKERS) + tuple(options.get("error_markers") or ())
    nf = lay.n_fields
    names = list(lay.names[:nf]) + [f"column {k + 1}" for k in range(len(lay.names), nf)]
    units = list(lay.units[:nf]) if lay.units else [None] * nf
    units += [None] * (nf - len(units))
    # unit in the header text ("Torque [N·m]") where no units row gave one; where both give
    # one they must agree (a file saying kN·m and N·m for one column is not to be guessed at)
    given = options.get("units") or {}
    headers = list(names)
    for k, name in enumerate(names):
        bare, unit = split_name_unit(name)
        names[k] = bare
        if units[k] is None:
            units[k] = unit
        elif unit is not None and bare not in given and same_unit(unit, units[k]) is False:
            raise IngestError(path, f"the header says {unit!r} but the units row says "
                              f"{units[k]!r}; give the unit with "
                              f"{option_text('units', {bare: Metavar('UNIT')})}",
                              where=f"column {k + 1} ({bare!r})")
    comment = lay.lvm.get("comment_index") if lay.lvm else None  # text, never a channel
    keep = [k for k in range(nf) if k != comment and
            (names[k] != "" or _is_value(lay.first_row[k]))]
    for k in keep:
        if names[k] == "":
            names[k] = f"column {k + 1}"
    # "Speed [rpm]" and "Speed [rad/s]": one name, two columns; their headers tell them apart
    bare_count: dict[str, int] = {}
    for k in keep:
        bare_count[names[k]] = bare_count.get(names[k], 0) + 1
    for k in keep:
        if bare_count[names[k]] > 1 and headers[k].strip() != names[k] and \
                sum(headers[j].strip() == headers[k].strip() for j in keep) == 1:
            names[k] = headers[k].strip()

    # units= names a column by its bare name or its header text, the time column too; a name
    # that is no column is an error (a mistyped one was skipped without a word, and the unit
    # it was to correct stood: 1000 x for kN·m, or ms read as s for the time)
    for key, unit in given.items():
        hit = [k for k in keep if names[k] == str(key) or headers[k].strip() == str(key)]
        if not hit:
            raise IngestError(path, f"no column {str(key)!r} in the file, given with "
                              f"{option_text('units', {key: unit})}; columns found: "
                              + ", ".join(repr(names[k]) for k in keep))
        for k in hit:
            units[k] = None if unit is None or str(unit).strip() == "" else str(unit)

    header_rate = _rate_from_header(lay.header, path, lay.decimal) or \
        _rate_from_header(lay.lvm.get("segment", {}), path, lay.decimal)
    nominal = float(rate) if rate else header_rate

    # ---- the time column
    tcol = _find_time_column(path, lay, names, units, keep, time_column)
    iso = tcol is not None and bool(_ISO.match(lay.first_row[tcol].strip().strip('"')))
    tz_aware = iso and bool(_ISO.match(lay.first_row[tcol].strip().strip('"')).group("tz"))

    # ---- the one fast parse
    col = [f"c{k}" for k in range(nf)]
    types = {col[k]: pa.float64() for k in keep}
    iso_comma = iso and "," in lay.first_row[tcol]  # pyarrow's ISO parser takes "." only
    if iso:
        types[col[tcol]] = pa.string() if iso_comma else \
            pa.timestamp("ns", tz="UTC" if tz_aware else None)
    # the fingerprint of exactly the bytes used: the head the sniffer read up to the table,
    # then the body as the parser reads it (meta["sha256"] is checked against it later)
    fingerprint = Fingerprint(path)
    fingerprint.update(head[:lay.data_offset])
    table = _parse(path, lay, col, types, [col[k] for k in keep], markers, fingerprint)
    pending = fingerprint.finish()
    digest = pending.resolve() if sha256 == "eager" else pending
    pa.default_memory_pool().release_unused()  # the parse's scratch buffers, kept by the pool
    table, kept = _drop_blank_rows(path, lay, table)
    n = table.num_rows
    if n == 0:
        raise IngestError(path, "no data rows (header only?)")
    locate = _Locator(path, lay, kept)

    # ---- time axis
    time_meta: dict[str, Any] = {}
    start_time = None
    wall_clock = False
    timezone = options.get("timezone")
    if tcol is not None:
        tarr = table.column(col[tcol])
        time_meta["column"] = names[tcol]
        if iso:
            if iso_comma:
                tarr = _iso_comma_times(path, tarr, tz_aware, locate)
            if tarr.null_count:
                i = int(np.flatnonzero(tarr.is_null().to_numpy(zero_copy_only=False))[0])
                raise IngestError(path, "time is missing or not a timestamp", where=locate(i))
            ints = tarr.cast(pa.int64()).to_numpy(zero_copy_only=False)
            if not tz_aware and timezone:
                # every stamp to UTC, not only the first: the elapsed time across a DST change
                # is the real one (1 ms, not 1 h + 1 ms), and the repeated hour is ordered
                ints = _local_to_utc(path, ints, timezone, locate)
            t0 = int(ints.min())
            raw_t = (ints - t0).astype(np.float64) / 1e9
            wall_clock = not tz_aware  # naive stamps, taken as UTC or localised
            stamp = pd.Timestamp(t0, unit="ns").tz_localize("UTC")
            if not tz_aware:
                time_meta["timezone"] = timezone or "not stated; taken as UTC"
            start_time = stamp.tz_convert("UTC").isoformat()
            time_meta.update(form="iso8601", unit="s")
        else:
            raw_t = None  # converted with the channels below, in one block
            time_meta.update(form="relative")
    else:
        if not nominal:
            raise IngestError(path, "no time column and no sample rate in the header; give "
                              f"the rate with {option_text('rate', Metavar('HZ'))} or the "
                              "time column with "
                              f"{option_text('time_column', Metavar('NAME'))}")
        x0 = 0.0
        seg = lay.lvm.get("segment", {}) if lay.lvm else {}
        if "X0" in seg:
            q = _quantity(seg["X0"], "s")
            x0 = float(q.to("s").magnitude) if q is not None else 0.0
        raw_t = x0 + np.arange(n, dtype=np.float64) / nominal
        time_meta.update(form="rate", unit="s", rate=nominal)
    header_issues: list[DataIssue] = []
    if start_time is None:
        text = _start_from_header(lay.header)
        if text:
            start_time = _parse_start(text, timezone, time_meta, path)
            if start_time is None:  # said, not guessed (05/06/2024: May or June?)
                header_issues.append(DataIssue(
                    "header_unread", f"the header states a start time {text.strip()!r} in a "
                    "form not read (read: ISO 8601, 2024/05/14 10:21:33, 14.05.2024 "
                    "10:21:33); start_time left unset"))

    # ---- channels
    data_cols = [k for k in keep if k != tcol]
    cmap = map_channels([(names[k], units[k]) for k in data_cols], channels, path,
                        units=options.get("units"), assume_si=bool(options.get("assume_si")))
    src_index = {names[k]: k for k in data_cols}
    out_names = list(cmap)
    src_cols = [col[src_index[cmap[out][0]]] for out in out_names]
    relative = raw_t is None
    full = _float_block(table, ([col[tcol]] if relative else []) + src_cols,
                        [1.0] * relative + [cmap.factor(out) for out in out_names])
    values = full[:, 1:] if relative else full  # (n, m), columns contiguous, no copy
    if relative:
        raw = full[:, 0]
        tunit, assumed = _time_unit(path, names[tcol], units[tcol], time_unit, raw, nominal)
        factor = si_factor(tunit, "time")
        if len(raw) and EPOCH_THRESHOLD_S <= raw[0] * factor < _UNIX_MAX_S:
            # Unix time (1e9 s or more: after 2001-09-09), as the MCAP reader takes it: the
            # axis from 0 (shifted in the file's unit, exact for integer ms / us / ns), the
            # first sample the start time
            origin = float(raw[0])
            per_ns = factor * 1e9
            ns = int(origin) * int(round(per_ns)) if origin.is_integer() and \
                per_ns >= 1 and float(per_ns).is_integer() else int(round(origin * per_ns))
            start_time = pd.Timestamp(ns, unit="ns", tz="UTC").isoformat()
            time_meta.update(form="unix", start="the first sample's Unix time")
            raw = raw - origin
        raw_t = raw * factor if factor != 1.0 else raw
        time_meta["unit"] = tunit
        if assumed:
            time_meta["unit_assumed"] = assumed
    issues: list[DataIssue] = header_issues
    if relative and table.column(col[tcol]).null_count:
        i = int(np.flatnonzero(np.isnan(raw_t))[0])
        raise IngestError(path, "time is missing or not a number", where=locate(i))
    foreign = _other_time_bases(path, raw_t, values, out_names, cmap,
                                [src_index[cmap[out][0]] for out in out_names], tcol, names)
    if foreign:
        left_out = {out for group in foreign.values() for out in group}
        issues.append(DataIssue("other_time_base", "; ".join(
            f"{', '.join(repr(cmap[out][0]) for out in group)} sampled on the time column "
            f"{clock!r}, not on {names[tcol]!r}" for clock, group in foreign.items())
            + ": left out (one recording has one time axis; a multi-rate export holds one "
            "per rate)"))
        kept_j = [j for j, out in enumerate(out_names) if out not in left_out]
        values = values[:, kept_j]
        src_cols = [src_cols[j] for j in kept_j]
        out_names = [out_names[j] for j in kept_j]
    for out, c in zip(out_names, src_cols):
        arr = table.column(c)
        if arr.null_count:
            issues += _marker_issues(path, lay, c, out, arr, raw_t, locate, kept)

    # The parsed table is copied out: give its memory (and what the parse left in Arrow's
    # pool) back before the time-axis checks allocate their temporaries; this keeps the peak
    # near the parse's own instead of table + arrays + temporaries.
    table = tarr = arr = None
    pa.default_memory_pool().release_unused()
    try:
        time, values, t_issues, rate_measured = check_and_scan(
            raw_t, values, out_names, path=path, locate=locate, sort=sort, nominal_rate=nominal)
    except IngestError:
        if wall_clock:  # a step back by an hour has a better explanation than "sort"
            _check_wall_clock_hour(path, raw_t, locate, timezone)
        raise
    issues += t_issues
    seg = lay.lvm.get("segment", {}) if lay.lvm else {}
    if "Samples" in seg:
        samples = seg["Samples"] if isinstance(seg["Samples"], list) else [seg["Samples"]]
        samples = [str(s).strip() for s in samples if str(s).strip()]
        counts = [s for s in samples if re.fullmatch(r"\d+(\.0*)?", s)]
        if len(counts) < len(samples):  # '2s5': a float() ValueError traceback
            issues.append(DataIssue("header_mismatch", f"the LVM header's Samples "
                                    f"{samples} are not all counts of rows"))
        stated = {int(float(s)) for s in counts}
        if stated and stated != {n}:
            issues.append(DataIssue("header_mismatch", f"the LVM header states Samples "
                                    f"{sorted(stated)} but the file has {n} data rows",
                                    count=n))

    data = pd.DataFrame(values, index=pd.Index(time, name="time", copy=False),
                        columns=out_names,
                        copy=False)
    params = {k: v for k, v in dict(channels=channels, sort=sort, encoding=encoding,
                                    delimiter=delimiter, decimal=decimal,
                                    time_column=time_column, time_unit=time_unit, rate=rate,
                                    **options).items() if v not in (None, False)}
    params["detected"] = {"encoding": lay.encoding, "delimiter": _DELIM_NAMES[lay.delimiter],
                          "decimal": lay.decimal, "data_line": lay.data_line + 1}
    meta = {
        "source": str(path), "format": lay.format, "sha256": digest,
        "fingerprint": pending.tagged_fingerprint,
        "nominal_rate": nominal, "measured_rate": rate_measured,
        "start_time": start_time,
        "channels": {out: entry for out, entry in cmap.meta().items() if out in out_names},
        "issues": [i.to_dict() for i in issues],
        "processing": [processing_step("read_csv", **params)],
        "header": lay.header, "encoding": lay.encoding,
        "delimiter": lay.delimiter, "decimal": lay.decimal, "time": time_meta,
    }
    return Recording(data, meta)


def _other_time_bases(path, t, values, out_names, cmap, source, tcol, names) -> dict:
    """Channels sampled on another time base than the time column ``tcol``: a further clock
    (a column of time named as time) whose values are not ``t`` up to a constant offset (within half a step: a
    sample belongs to the row whose time it is), and the columns after it up to the next time
    column (catman's multi-rate export: each time channel, then its channels, the slower ones
    padded with empty cells). Returns ``{its time column: [output names, itself first]}``;
    the torque in such a group is an IngestError."""
    # a clock: of time and named as one ('Pulse [ms]', a duration, is none)
    is_clock = [cmap.kinds[out] == "time" and is_time_name(cmap[out][0]) for out in out_names]
    clocks = sorted(source[j] for j in range(len(out_names)) if is_clock[j])
    if not clocks or tcol is None or len(t) < 2:
        return {}
    step = float(np.median(np.abs(np.diff(t))))
    bounds = sorted(set(clocks) | {tcol})
    out: dict[str, list[str]] = {}
    for j in range(len(out_names)):
        if not is_clock[j]:
            continue
        clock = values[:, j]
        ok = np.isfinite(clock)
        offset = clock[ok] - t[ok]
        if not ok.any() or np.max(np.abs(offset - np.median(offset))) <= step / 2:
            continue  # the same rows' clock (ms beside s, an offset): the same time base
        start = source[j]
        stop = next((b for b in bounds if b > start), len(names))
        group = sorted((k for k, src in enumerate(source) if start <= src < stop),
                       key=lambda k: source[k])
        if "torque" in (out_names[k] for k in group):
            raise IngestError(path, f"the torque column {cmap['torque'][0]!r} is sampled on the "
                              f"time column {names[start]!r}, not on {names[tcol]!r}: read it "
                              f"with {option_text('time_column', names[start])}")
        out[names[start]] = [out_names[k] for k in group]
    return out


def _find_time_column(path, lay, names, units, keep, time_column) -> int | None:
    if isinstance(time_column, str) and time_column.lower() == "none" or time_column == -1:
        return None
    if time_column is not None:
        if isinstance(time_column, int):
            if not 0 <= time_column < lay.n_fields:
                # an index is the API's alone: the command line's option names the column
                raise IngestError(path, f"time column index {time_column}, given with "
                                  f"time_column={time_column}, is out of range: the file has "
                                  f"{lay.n_fields} fields, numbered 0 to {lay.n_fields - 1}; "
                                  "or name the column with "
                                  f"{option_text('time_column', Metavar('NAME'))}")
            return time_column
        bare = split_name_unit(time_column)[0]
        for k in keep:
            if names[k] in (time_column, bare) or names[k].lower() == bare.lower():
                return k
        raise IngestError(path, f"no column {time_column!r} in the file, given with "
                          f"{option_text('time_column', time_column)}; columns found: "
                          f"{[names[k] for k in keep]}")
    if lay.format == "lvm" and lay.lvm.get("x_columns", "").lower().startswith("no"):
        return None
    for k in keep:
        cell = lay.first_row[k].strip().strip('"')
        kind = kind_of(units[k]) if units[k] else None
        if _ISO.match(cell) or kind == "time" or (is_time_name(names[k]) and kind is None):
            return k
    return None


#: Unix times beyond this (2262-04-11, the end of datetime64[ns]) are left relative.
_UNIX_MAX_S = 9.2e9


def _iso_comma_times(path, text: pa.ChunkedArray, tz_aware: bool, locate) -> pa.ChunkedArray:
    """ISO 8601 times with a decimal comma in the seconds (parsed as text) -> timestamps, by
    one vectorised replace and cast; a cell that is not such a time is named."""
    fixed = pc.replace_substring(text, ",", ".")
    try:
        return fixed.cast(pa.timestamp("ns", tz="UTC" if tz_aware else None))
    except pa.ArrowInvalid:
        pattern = r"^\s*\d{4}-\d{2}-\d{2}[T ]\d{2}:\d{2}(:\d{2}(\.\d+)?)?" + \
            (r"(Z|[+-]\d{2}:?\d{2})\s*$" if tz_aware else r"\s*$")
        ok = pc.match_substring_regex(fixed, pattern).fill_null(True)
        i = int(np.flatnonzero(~ok.to_numpy(zero_copy_only=False))[0])
        cell = text[i].as_py()
        raise IngestError(path, f"{cell!r} is not an ISO 8601 time like the first row's",
                          where=locate(i)) from None


def _check_wall_clock_hour(path, t: np.ndarray, locate, timezone: str | None = None) -> None:
    """Naive stamps that step back by about an hour are a wall clock across the end of
    daylight-saving time, not a time axis to sort: say so, and how to place them
    (``timezone=``), rather than the shared check's "pass sort=True", which would interleave
    the two hours. With ``timezone`` given the step is still there after placing the stamps in
    it, so the clock kept another zone's DST (a New York logger read as Berlin). Called only
    when that check has failed (no pass over a good axis)."""
    if len(t) < 2:
        return
    step = np.diff(t)
    i = int(np.argmin(step))
    if step[i] < 0 and abs(step[i] + 3600.0) <= 60.0:
        if timezone:
            raise IngestError(path, f"time steps back by {-step[i]:.6g} s as a clock does at "
                              f"the end of daylight-saving time, but not when {timezone} "
                              "changes its clock: are the times in another zone? Give theirs "
                              f"with {option_text('timezone', Metavar('ZONE'))}",
                              where=locate(i + 1))
        raise IngestError(path, f"time steps back by {-step[i]:.6g} s: naive local times across "
                          "the end of daylight-saving time? Give the logger's zone, its IANA "
                          f"name, with {option_text('timezone', 'Europe/Berlin')}",
                          where=locate(i + 1))


def _local_to_utc(path, ints: np.ndarray, timezone: str, locate) -> np.ndarray:
    """Naive local wall-clock times (int64 ns) in ``timezone`` -> UTC ns.

    A time in the hour repeated when DST ends is placed by the order of the samples, real time
    running forward: within a run of such times, those before the clock's step back are the
    first pass (summer time), those after it the second (the largest step back, where placing
    the passes so makes the real step shorter than the clock's, as it does only there); a run
    without that step takes the pass its neighbours outside the hour imply (after a sample
    before the hour, the first pass; before a sample after it, the second: the other choice
    would put an hour's jump where the clock shows a sample's step). A run that cannot be told
    (the whole file inside the repeated hour; entered from before and left after without the
    step back) and a time in the hour skipped when DST starts are errors naming the line,
    never a guess. (pandas' ``ambiguous="infer"`` decides only a run holding the step back.)
    """
    local = pd.DatetimeIndex(ints.view("datetime64[ns]"))
    n = len(ints)
    summer = local.tz_localize(timezone, ambiguous=np.ones(n, dtype=bool), nonexistent="NaT")
    skipped = np.asarray(summer.isna())
    if skipped.any():
        i = int(np.flatnonzero(skipped)[0])
        raise IngestError(path, f"local times in {timezone} cannot be placed: {local[i]} is "
                          "nonexistent there (inside the hour skipped when daylight-saving time "
                          "starts); write the times with a UTC offset, or give the zone the "
                          "logger's clock kept", where=locate(i))
    summer_ns = summer.as_unit("ns").asi8
    winter_ns = local.tz_localize(timezone, ambiguous=np.zeros(n, dtype=bool),
                                  nonexistent="NaT").as_unit("ns").asi8
    repeated = summer_ns != winter_ns
    if not repeated.any():
        return summer_ns
    first_pass = np.ones(n, dtype=bool)
    edges = np.diff(np.concatenate(([0], repeated.view(np.int8), [0])))
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
        steps = np.diff(ints[a:b])
        if len(steps):
            k = a + int(np.argmin(steps))  # the largest step back: the clock's fall-back if
            real = winter_ns[k + 1] - summer_ns[k]  # placing the passes there shortens it
            if 0 <= real < ints[k] - ints[k + 1]:  # (a glitch back would become ~1 h)
                first_pass[k + 1:b] = False
                continue
        passes = set()  # the pass each neighbour outside the hour implies (True: the first)
        if a > 0:
            passes.add(bool(ints[a - 1] < ints[a]))  # after a sample before the hour: first
        if b < n:
            passes.add(bool(ints[b] < ints[b - 1]))  # before a sample after the hour: second
        if not passes:
            raise IngestError(path, f"local times in {timezone} cannot be placed: every sample "
                              f"({local[a]} to {local[b - 1]}) lies in the hour repeated when "
                              "daylight-saving time ends, so the file does not say which pass "
                              "it is; write the times with a UTC offset", where=locate(a))
        if len(passes) == 2:
            raise IngestError(path, f"local times in {timezone} cannot be placed: the clock "
                              f"goes through the hour repeated when daylight-saving time ends "
                              f"({local[a]} to {local[b - 1]}) without stepping back by an hour, "
                              "as local time there does; are the times in another zone (UTC, "
                              "or standard time all year)?", where=locate(a))
        first_pass[a:b] = passes.pop()
    return np.where(first_pass, summer_ns, winter_ns)


def _time_unit(path, name, unit, time_unit, raw, nominal):
    if unit:
        if kind_of(unit) != "time":
            raise IngestError(path, f"time column {name!r} has unit {unit!r}, not a unit of time")
        return unit, None
    if time_unit:
        return time_unit, None
    stated = time_unit_in_name(name)  # "time_ms", "t_s", "timestamp_ns"
    if stated:
        return stated, None
    finite = raw[np.isfinite(raw)][:10000]
    if nominal and len(finite) > 2:
        step = float(np.median(np.diff(finite)))
        if step > 0:
            for u, f in (("s", 1.0), ("ms", 1e-3)):
                if abs(step * f * nominal - 1) < 0.05:
                    return u, f"{u} (the file states no unit; matches the stated rate)"
    return "s", "s (the file states no unit; taken as seconds)"


__all__ = ["read_csv", "write_csv", "ERROR_MARKERS", "DIALECTS", "SNIFF_BYTES"]
