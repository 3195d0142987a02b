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
   SI, the time axis is checked (:func:`ingest.recording.check_and_scan`) and gaps, NaN runs
   and rate mismatches are reported (:func:`ingest.recording.scan_data_issues`), never repaired.

:func:`write_csv` writes a Recording in three dialects that :func:`read_csv` reads back.
"""

from __future__ import annotations

import csv as _csv
import dataclasses
import io
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pacsv

from ingest.channels import is_time_name, map_channels, split_name_unit
from ingest.filehash import Fingerprint, HashingReader
from ingest.recording import DataIssue, IngestError, Recording, check_and_scan, processing_step
from ingest.units import UREG, UnitError, kind_of, parse_unit, si_factor

#: Bytes read to sniff the dialect and the preamble.
SNIFF_BYTES = 64 * 1024

#: Strings DAQ software writes into numeric cells; read as NaN and reported as ``error_marker``.
ERROR_MARKERS = (
    "OverRange", "Overrange", "OVERRANGE", "overrange", "Over Range", "UnderRange", "Underrange",
    "UNDERRANGE", "underrange", "Overflow", "OVERFLOW", "overflow", "Error", "ERROR", "error",
    "Err", "ERR", "-inf", "inf", "+inf", "-Inf", "Inf", "+Inf", "-INF", "INF", "+INF",
    "-Infinity", "Infinity", "+Infinity", "NaN", "nan", "NAN", "-nan", "-NaN", "#N/A", "N/A",
    "n/a", "#NV", "NA", "1.#INF", "-1.#INF", "1.#IND", "-1.#IND", "1.#QNAN", "-1.#QNAN",
    "---", "***", "####", "Invalid", "INVALID", "invalid", "Unbekannt", "Fehler",
)
_DELIMITERS = ("\t", ";", ",", "|")
_DELIM_NAMES = {"\t": "tab", ";": "semicolon", ",": "comma", "|": "pipe"}

_NUM_DOT = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")
_NUM_COMMA = re.compile(r"^[+-]?(\d+,?\d*|,\d+)([eE][+-]?\d+)?$")
_HAS_DOT = re.compile(r"\d\.\d|^\.\d|\d\.$")
_HAS_COMMA = re.compile(r"\d,\d|^,\d|\d,$")
_ISO = re.compile(r"^\d{4}-\d{2}-\d{2}[T ]\d{2}:\d{2}(:\d{2}(\.\d+)?)?(?P<tz>Z|[+-]\d{2}:?\d{2})?$")
_DURATION = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)\s*(sec|secs|s|ms|min|hr|hrs)$")
_KEY_VALUE = re.compile(r"^\s*(?:#+|//|%)?\s*(?P<key>[^:=;\t,]*[^:=;\t,\s])\s*[:=;\t,]\s*(?P<value>.*)$")
_MARKER_SET = frozenset(ERROR_MARKERS)

_RATE_KEYS = {"samplerate", "samplingrate", "rate", "fs", "abtastrate", "messrate",
              "samplingfrequency", "samplefrequency", "abtastfrequenz", "nominalrate",
              "datarate", "scanrate", "samplerateHz".lower()}
_DT_KEYS = {"deltax", "dt", "sampleinterval", "samplinginterval", "interval", "timestep",
            "abtastintervall", "increment", "xinc", "messintervall"}
_START_KEYS = {"starttime", "start", "startzeit", "t0", "datetime", "recordingstart",
               "starttimeutc", "startdatetime", "triggertime", "aufnahmestart"}


@dataclasses.dataclass
class _Layout:
    """What the sniffer found in the head of the file."""

    format: str = "csv"
    encoding: str = "utf-8"
    delimiter: str = ","
    decimal: str = "."
    header: dict = dataclasses.field(default_factory=dict)
    names: list = dataclasses.field(default_factory=list)
    units: list | None = None
    data_line: int = 0  # 0-based index of the first data line
    data_offset: int = 0  # byte offset of the first data line
    n_fields: int = 0
    lvm: dict = dataclasses.field(default_factory=dict)
    first_row: list = dataclasses.field(default_factory=list)


# ------------------------------------------------------------------------------------- sniff
def _cells(line: str, delim: str) -> list[str]:
    if '"' in line:
        return next(_csv.reader([line], delimiter=delim))
    return line.split(delim)


def _is_number(cell: str) -> bool:
    c = cell.strip().strip('"')
    return bool(_NUM_DOT.match(c) or _NUM_COMMA.match(c))


def _is_value(cell: str) -> bool:
    """A cell that belongs to a data row: a number, an ISO time or an error marker."""
    c = cell.strip().strip('"')
    return _is_number(c) or c in _MARKER_SET or bool(_ISO.match(c))


def _decode_head(head: bytes, encoding: str | None) -> tuple[str, str]:
    if encoding:
        return head.decode(encoding, errors="replace"), encoding
    if head.startswith(b"\xef\xbb\xbf"):
        return head[3:].decode("utf-8", errors="replace"), "utf-8"
    try:
        return head.decode("utf-8"), "utf-8"
    except UnicodeDecodeError as exc:
        if exc.start >= len(head) - 4:  # a character cut at the end of the sniffed block
            try:
                return head[:exc.start].decode("utf-8"), "utf-8"
            except UnicodeDecodeError:
                pass
        return head.decode("latin-1"), "latin-1"


def _key_values(lines: list[str], delim: str | None = None) -> dict[str, Any]:
    """Preamble lines -> dict (``key: value``, ``key;value``, ``key<TAB>value``...)."""
    out: dict[str, Any] = {}
    text: list[str] = []
    for line in lines:
        s = line.strip()
        if not s or set(s) <= set(delim or "\t;,"):
            continue
        if delim and delim in s and not re.search(r"[:=]", s.split(delim)[0]):
            parts = [p.strip() for p in _cells(s, delim)]
            while parts and parts[-1] == "":
                parts.pop()
            if len(parts) >= 2 and parts[0]:
                key = parts[0].lstrip("#/% ").rstrip(":=").strip()
                vals = parts[1:]
                out[key] = vals[0] if len(vals) == 1 else vals
                continue
        m = _KEY_VALUE.match(s)
        if m:
            value = m.group("value").strip().rstrip("\t;,").strip()
            out[m.group("key").strip()] = value
        else:
            text.append(s.lstrip("#/% "))
    if text:
        out["text"] = text
    return out


def _norm_key(key: str) -> str:
    return re.sub(r"[^a-z0-9]", "", key.lower())


def _quantity(value: Any, default_unit: str):
    if isinstance(value, list):
        value = value[0] if value else ""
    text = re.sub(r"^([+-]?\d*),(\d)", r"\1.\2", str(value).strip())  # a decimal comma
    m = re.match(r"^([+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?)\s*(.*)$", text)
    if not m:
        return None
    unit = m.group(4).strip().strip("[]()") or default_unit
    try:
        return float(m.group(1)) * UREG.Quantity(1, parse_unit(unit))
    except (UnitError, ValueError):
        return None


def _rate_from_header(header: dict, path) -> float | None:
    """Nominal sample rate (Hz) from a preamble: a rate key or an interval key."""
    for key, value in header.items():
        nk = _norm_key(key)
        q = None
        if nk in _RATE_KEYS:
            q = _quantity(value, "Hz")
            if q is not None:
                try:
                    return float(q.to("Hz").magnitude)
                except Exception:
                    q = None
        if nk in _DT_KEYS:
            vals = value if isinstance(value, list) else [value]
            qs = [_quantity(v, "s") for v in vals if str(v).strip()]
            secs = []
            for q in qs:
                if q is None:
                    continue
                try:
                    secs.append(float(q.to("s").magnitude))
                except Exception:
                    pass
            if secs and secs[0] > 0:
                if any(abs(s - secs[0]) > 1e-9 * secs[0] for s in secs):
                    raise IngestError(path, f"header {key!r} gives different sample intervals "
                                      f"per channel ({vals}); only one rate is supported")
                return 1.0 / secs[0]
    return None


def _start_from_header(header: dict) -> str | None:
    """An absolute start (text) from a preamble: a start key, or Date + Time (LVM)."""
    for key, value in header.items():
        if _norm_key(key) in _START_KEYS and value:
            v = value[0] if isinstance(value, list) else value
            if re.search(r"\d{4}|\d{1,2}[./]\d{1,2}[./]\d{2,4}", str(v)):
                return str(v)
    low = {_norm_key(k): v for k, v in header.items()}
    if "date" in low and "time" in low:
        d, t = (x[0] if isinstance(x, list) else x for x in (low["date"], low["time"]))
        return f"{d} {t}"
    return None


def _is_units_row(cells: list[str]) -> bool:
    nonempty = [c.strip().strip('"') for c in cells if c.strip().strip('"')]
    if not nonempty:
        return False
    known = False
    for c in nonempty:
        if _is_number(c):
            return False
        try:
            parse_unit(c)
        except UnitError:
            return False
        bracketed = c[0] in "[(" and c[-1] in "])"
        known = known or bracketed or kind_of(c) in ("torque", "angular_speed", "time")
    return known


def _sniff(path, head: bytes, complete: bool, *, encoding, delimiter, decimal) -> _Layout:
    if not head.strip():
        raise IngestError(path, "file is empty")
    text, enc = _decode_head(head, encoding)
    bom = 3 if head.startswith(b"\xef\xbb\xbf") and not encoding else 0
    raw_lines = head[bom:].split(b"\n")
    if not complete:
        raw_lines = raw_lines[:-1]  # a line cut by the end of the sniffed block
    lines = [ln.decode(enc, errors="replace").rstrip("\r") for ln in raw_lines]
    offsets = np.concatenate(([0], np.cumsum([len(b) + 1 for b in raw_lines]))) + bom
    lay = _Layout(encoding=enc)
    first = next((ln for ln in lines if ln.strip()), "")
    if first.strip().startswith("LabVIEW Measurement"):
        _sniff_lvm(path, lines, lay, delimiter, decimal)
    else:
        if any("catman" in ln.lower() for ln in lines[:8]):
            lay.format = "catman"
        _sniff_table(path, lines, lay, delimiter, decimal)
    lay.data_offset = int(offsets[lay.data_line])
    return lay


def _sniff_table(path, lines, lay: _Layout, delimiter, decimal) -> None:
    # the delimiter that gives the longest trailing run of data rows with a constant field count
    end = len(lines)
    while end and not lines[end - 1].strip():
        end -= 1
    best = None
    for d in ([delimiter] if delimiter else _DELIMITERS):
        run, nf = 0, None
        i = end - 1
        while i >= 0:
            line = lines[i]
            if not line.strip():
                i -= 1
                continue
            cells = _cells(line, d)
            if nf is None:
                nf = len(cells)
            if len(cells) != nf:
                break
            if not _is_value(cells[0]):
                # a bad first cell between data rows is data (the parse names it); else stop
                above = lines[i - 1] if i > 0 else ""
                up = _cells(above, d) if above.strip() else []
                if not (run and len(up) == nf and _is_value(up[0])):
                    break
            run += 1
            i -= 1
        if nf and (nf >= 2 or delimiter) and run and (best is None or run > best[1]):
            best = (d, run, nf, i + 1)
    if best is None:
        # no numbers: header only, or not a table at all
        for k, ln in enumerate(lines):
            for d in _DELIMITERS:
                first = _cells(ln, d)[0].strip().strip('"') if d in ln else ""
                if _DURATION.match(first):
                    raise IngestError(
                        path, f"time cell {first!r} is duration text (MATLAB writetable of a "
                        "timetable writes row times so); write the times as numbers of seconds, "
                        "e.g. tt.Time = seconds(tt.Time) before writetable",
                        where=f"line {k + 1}")
        if any(ln.strip() for ln in lines):
            raise IngestError(path, "no data rows: the file has header text but no numbers "
                              "(header only?)")
        raise IngestError(path, "file is empty")
    d, _, nf, start = best
    # the first data row: skip blank lines forward
    while not lines[start].strip():
        start += 1
    # a bad first cell in an inner row was taken as data above; in the first rows keep it too
    lay.delimiter, lay.n_fields, lay.data_line = d, nf, start
    lay.first_row = _cells(lines[start], d)

    # the header block: contiguous non-blank rows with the same field count above the data
    block: list[int] = []
    j = start - 1
    while j >= 0 and lines[j].strip() and len(_cells(lines[j], d)) >= nf and \
            len(block) < 12:
        block.insert(0, j)
        j -= 1
    unit_row = None
    for k in range(len(block) - 1, 0, -1):
        if _is_units_row(_cells(lines[block[k]], d)):
            unit_row = k
            break
    if unit_row is not None:
        names_row = unit_row - 1
    elif block:
        names_row = len(block) - 1
    else:
        names_row = None
    pre_end = block[names_row] if names_row is not None else start
    if names_row is not None:
        lay.names = [c.strip().strip('"') for c in _cells(lines[block[names_row]], d)]
    else:
        lay.names = [f"column {k + 1}" for k in range(nf)]
    if unit_row is not None:
        lay.units = [c.strip().strip('"').strip("[]()").strip() or None
                     for c in _cells(lines[block[unit_row]], d)]
        extra = block[unit_row + 1:]
        if extra:
            lay.header["channel_rows"] = [[c.strip() for c in _cells(lines[r], d)]
                                          for r in extra]
    lay.header.update(_key_values(lines[:pre_end], d))
    lay.decimal = decimal or _sniff_decimal(path, lines, start, d)
    if lay.format == "catman" and "channel_rows" in lay.header:
        for row in lay.header["channel_rows"]:
            qs = [_quantity(c, "") for c in row if c]
            hz = {round(float(q.to("Hz").magnitude), 9) for q in qs
                  if q is not None and q.check("[frequency]")}
            if len(hz) == 1 and len(qs) == len([c for c in row if c]):
                lay.header.setdefault("sample rate", f"{hz.pop()!r} Hz")


def _sniff_decimal(path, lines, start, d) -> str:
    if d == ",":
        return "."
    first_dot = first_comma = None
    for i, line in enumerate(lines[start:start + 2000], start=start):
        cells = _cells(line, d)
        for j, c in enumerate(cells):
            c = c.strip()
            if _ISO.match(c):
                continue
            if first_dot is None and _HAS_DOT.search(c):
                first_dot = (i, j, c)
            if first_comma is None and _HAS_COMMA.search(c):
                first_comma = (i, j, c)
        if first_dot and first_comma:
            break
    if first_dot and first_comma:
        early, later = sorted((first_dot, first_comma))
        raise IngestError(path, f"mixed decimal separators: {later[2]!r} where line "
                          f"{early[0] + 1} has {early[2]!r}", where=f"line {later[0] + 1}, "
                          f"column {later[1] + 1}")
    return "," if first_comma else "."


def _sniff_lvm(path, lines, lay: _Layout, delimiter, decimal) -> None:
    lay.format = "lvm"
    ends = [i for i, ln in enumerate(lines) if ln.strip().startswith("***End_of_Header***")]
    if len(ends) < 2:
        raise IngestError(path, "LabVIEW LVM file without its two ***End_of_Header*** blocks "
                          "in the first 64 KiB")
    sep = delimiter
    dec = decimal
    for ln in lines[:ends[0]]:
        key = re.split(r"[\t,]", ln.strip(), maxsplit=1)
        if key[0] == "Separator" and len(key) > 1 and not sep:
            sep = {"tab": "\t", "comma": ","}.get(key[1].strip(" \t,").lower())
        if key[0] == "Decimal_Separator" and len(key) > 1 and not dec:
            dec = key[1].strip(" \t") or "."
            dec = dec[0]
    sep = sep or "\t"
    lay.delimiter, lay.decimal = sep, dec or "."
    lay.header.update(_key_values(lines[1:ends[0]], sep))
    segment = _key_values(lines[ends[0] + 1:ends[1]], sep)
    lay.header["segment"] = segment
    lay.lvm = {"segment": segment, "x_columns": str(lay.header.get("X_Columns", "One"))}
    if lay.lvm["x_columns"].lower().startswith("multi"):
        raise IngestError(path, "LVM with one X column per channel (X_Columns Multi) is not "
                          "supported; export with X_Columns One or No")
    k = ends[1] + 1
    while k < len(lines) and not lines[k].strip():
        k += 1
    if k >= len(lines):
        raise IngestError(path, "no data rows after the LVM header (header only?)")
    names = [c.strip() for c in _cells(lines[k], sep)]
    k += 1
    while k < len(lines) and not lines[k].strip():
        k += 1
    if k >= len(lines):
        raise IngestError(path, "no data rows after the LVM column names (header only?)",
                          where=f"line {k}")
    first = _cells(lines[k], sep)
    nf = len(first)
    while len(names) > nf and names[-1] in ("", "Comment"):
        names.pop()
    if len(names) < nf:
        names += [""] * (nf - len(names))
    lay.names, lay.n_fields, lay.data_line, lay.first_row = names, nf, k, first
    units = segment.get("Y_Unit_Label")
    if units:
        units = units if isinstance(units, list) else [units]
        has_x = names and names[0] == "X_Value"
        xu = segment.get("X_Dimension")
        xunit = "s" if has_x and str(xu[0] if isinstance(xu, list) else xu).lower() == "time" \
            else None
        lay.units = ([xunit] if has_x else []) + [u or None for u in units]
        lay.units += [None] * (nf - len(lay.units))
    if not decimal and lay.decimal == ".":
        _sniff_decimal(path, lines, k, sep)  # raises on a mixed file


# ------------------------------------------------------------------------------------- read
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
    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(SNIFF_BYTES)
    lay = _sniff(path, head, size <= SNIFF_BYTES, encoding=encoding, delimiter=delimiter,
                 decimal=decimal)
    markers = tuple(ERROR_MARKERS) + tuple(options.get("error_markers") or ())
    nf = lay.n_fields
    names = list(lay.names[:nf]) + [f"column {k + 1}" for k in range(len(lay.names), nf)]
    units = list(lay.units[:nf]) if lay.units else [None] * nf
    units += [None] * (nf - len(units))
    # unit in the header text ("Torque [N·m]") where no units row gave one
    for k, name in enumerate(names):
        bare, unit = split_name_unit(name)
        names[k] = bare
        if units[k] is None:
            units[k] = unit
    keep = [k for k in range(nf) if names[k] != "" or _is_value(lay.first_row[k])]
    for k in keep:
        if names[k] == "":
            names[k] = f"column {k + 1}"

    header_rate = _rate_from_header(lay.header, path) or \
        _rate_from_header(lay.lvm.get("segment", {}), path)
    nominal = float(rate) if rate else header_rate

    # ---- the time column
    tcol = _find_time_column(path, lay, names, units, keep, time_column)
    iso = tcol is not None and bool(_ISO.match(lay.first_row[tcol].strip().strip('"')))
    tz_aware = iso and bool(_ISO.match(lay.first_row[tcol].strip().strip('"')).group("tz"))

    # ---- the one fast parse
    col = [f"c{k}" for k in range(nf)]
    types = {col[k]: pa.float64() for k in keep}
    if iso:
        types[col[tcol]] = pa.timestamp("ns", tz="UTC" if tz_aware else None)
    # the fingerprint of exactly the bytes used: the head the sniffer read up to the table,
    # then the body as the parser reads it (meta["sha256"] is checked against it later)
    fingerprint = Fingerprint(path)
    fingerprint.update(head[:lay.data_offset])
    table = _parse(path, lay, col, types, [col[k] for k in keep], markers, fingerprint)
    pending = fingerprint.finish()
    digest = pending.resolve() if sha256 == "eager" else pending
    pa.default_memory_pool().release_unused()  # the parse's scratch buffers, kept by the pool
    n = table.num_rows
    if n == 0:
        raise IngestError(path, "no data rows (header only?)")
    locate = _Locator(path, lay)

    # ---- time axis
    time_meta: dict[str, Any] = {}
    start_time = None
    timezone = options.get("timezone")
    if tcol is not None:
        tarr = table.column(col[tcol])
        time_meta["column"] = names[tcol]
        if iso:
            if tarr.null_count:
                i = int(np.flatnonzero(tarr.is_null().to_numpy(zero_copy_only=False))[0])
                raise IngestError(path, "time is missing or not a timestamp", where=locate(i))
            ints = tarr.cast(pa.int64()).to_numpy(zero_copy_only=False)
            t0 = int(ints.min())
            raw_t = (ints - t0).astype(np.float64) / 1e9
            stamp = pd.Timestamp(t0, unit="ns")
            if tz_aware:
                stamp = stamp.tz_localize("UTC")
            else:
                stamp = stamp.tz_localize(timezone or "UTC")
                time_meta["timezone"] = timezone or "not stated; taken as UTC"
            start_time = stamp.tz_convert("UTC").isoformat()
            time_meta.update(form="iso8601", unit="s")
        else:
            raw_t = None  # converted with the channels below, in one block
            time_meta.update(form="relative")
    else:
        if not nominal:
            raise IngestError(path, "no time column and no sample rate in the header; pass "
                              "rate=<Hz> or time_column=<name>")
        x0 = 0.0
        seg = lay.lvm.get("segment", {}) if lay.lvm else {}
        if "X0" in seg:
            q = _quantity(seg["X0"], "s")
            x0 = float(q.to("s").magnitude) if q is not None else 0.0
        raw_t = x0 + np.arange(n, dtype=np.float64) / nominal
        time_meta.update(form="rate", unit="s", rate=nominal)
    if start_time is None:
        text = _start_from_header(lay.header)
        if text:
            start_time = _parse_start(text, timezone, time_meta)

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
        raw_t = raw * factor if factor != 1.0 else raw
        time_meta["unit"] = tunit
        if assumed:
            time_meta["unit_assumed"] = assumed
    issues: list[DataIssue] = []
    for out, c in zip(out_names, src_cols):
        arr = table.column(c)
        if arr.null_count:
            issues += _marker_issues(path, lay, c, out, arr, raw_t, locate)
    if relative and table.column(col[tcol]).null_count:
        i = int(np.flatnonzero(np.isnan(raw_t))[0])
        raise IngestError(path, "time is missing or not a number", where=locate(i))

    # The parsed table is copied out: give its memory (and what the parse left in Arrow's
    # pool) back before the time-axis checks allocate their temporaries; this keeps the peak
    # near the parse's own instead of table + arrays + temporaries.
    table = tarr = arr = None
    pa.default_memory_pool().release_unused()
    time, values, t_issues, rate_measured = check_and_scan(
        raw_t, values, out_names, path=path, locate=locate, sort=sort, nominal_rate=nominal)
    issues += t_issues
    seg = lay.lvm.get("segment", {}) if lay.lvm else {}
    if "Samples" in seg:
        samples = seg["Samples"] if isinstance(seg["Samples"], list) else [seg["Samples"]]
        stated = {int(float(s)) for s in samples if str(s).strip()}
        if stated and stated != {n}:
            issues.append(DataIssue("header_mismatch", f"the LVM header states Samples "
                                    f"{sorted(stated)} but the file has {n} data rows",
                                    count=n))

    data = pd.DataFrame(values, index=pd.Index(time, name="time"), columns=out_names,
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
        "start_time": start_time, "channels": cmap.meta(),
        "issues": [i.to_dict() for i in issues],
        "processing": [processing_step("read_csv", **params)],
        "header": lay.header, "encoding": lay.encoding,
        "delimiter": lay.delimiter, "decimal": lay.decimal, "time": time_meta,
    }
    return Recording(data, meta)


def _float_block(table: pa.Table, names: list[str], factors: list[float]) -> np.ndarray:
    """Columns ``names`` of the parsed table (float64, nulls as NaN) times ``factors``, as one
    ``(n, len(names))`` column-contiguous float64 array.

    Arrow's own conversion to pandas builds the one 2-D block in C++ (one pass, threads,
    memory from Arrow's pool) -- several times faster here than copying the ~200 chunks of each
    column with numpy. A unit factor is applied in Arrow first (an IEEE multiply, the same bits
    as numpy's).
    """
    cols = []
    for name, f in zip(names, factors):
        c = table.column(name)
        cols.append(c if f == 1.0 else pc.multiply(c, pa.scalar(f, pa.float64())))
    frame = pa.table(cols, names=[f"v{k}" for k in range(len(cols))]).to_pandas(
        use_threads=True)
    out = frame.to_numpy(dtype=np.float64, copy=False)
    return out


def _find_time_column(path, lay, names, units, keep, time_column) -> int | None:
    if isinstance(time_column, str) and time_column.lower() == "none" or time_column == -1:
        return None
    if time_column is not None:
        if isinstance(time_column, int):
            if not 0 <= time_column < lay.n_fields:
                raise IngestError(path, f"time_column={time_column} is out of range "
                                  f"(0..{lay.n_fields - 1})")
            return time_column
        bare = split_name_unit(time_column)[0]
        for k in keep:
            if names[k] in (time_column, bare) or names[k].lower() == bare.lower():
                return k
        raise IngestError(path, f"time_column={time_column!r}: no such column; columns found: "
                          f"{[names[k] for k in keep]}")
    if lay.format == "lvm" and lay.lvm.get("x_columns", "").lower().startswith("no"):
        return None
    for k in keep:
        cell = lay.first_row[k].strip().strip('"')
        kind = kind_of(units[k]) if units[k] else None
        if _ISO.match(cell) or kind == "time" or (is_time_name(names[k]) and kind is None):
            return k
    return None


def _time_unit(path, name, unit, time_unit, raw, nominal):
    if unit:
        if kind_of(unit) != "time":
            raise IngestError(path, f"time column {name!r} has unit {unit!r}, not a unit of time")
        return unit, None
    if time_unit:
        return time_unit, None
    toks = re.split(r"[^a-zµ]+", name.lower())
    for t in ("ms", "us", "µs", "s", "sec"):
        if t in toks[1:]:
            return ("s" if t == "sec" else t), None
    finite = raw[np.isfinite(raw)][:10000]
    if nominal and len(finite) > 2:
        step = float(np.median(np.diff(finite)))
        if step > 0:
            for u, f in (("s", 1.0), ("ms", 1e-3)):
                if abs(step * f * nominal - 1) < 0.05:
                    return u, f"{u} (the file states no unit; matches the stated rate)"
    return "s", "s (the file states no unit; taken as seconds)"


def _parse_start(text: str, timezone: str | None, time_meta: dict) -> str | None:
    s = text.strip()
    try:
        if _ISO.match(s):
            stamp = pd.Timestamp(s)
        elif re.match(r"^\d{4}/\d{2}/\d{2}", s):  # LVM: 2024/05/14 10:21:33.5221
            s = s.replace(",", ".")
            stamp = pd.to_datetime(s, format="%Y/%m/%d %H:%M:%S.%f" if "." in s
                                   else "%Y/%m/%d %H:%M:%S")
        elif re.match(r"^\d{1,2}\.\d{1,2}\.\d{4}", s):  # catman (German): 14.05.2024 10:21:33
            stamp = pd.to_datetime(s, dayfirst=True, format="mixed")
        else:
            return None
    except (ValueError, TypeError):
        return None
    if stamp.tzinfo is None:
        stamp = stamp.tz_localize(timezone or "UTC")
        time_meta["timezone"] = timezone or "not stated; taken as UTC"
    return stamp.tz_convert("UTC").isoformat()


def _parse(path, lay: _Layout, col, types, include, markers, fingerprint=None) -> pa.Table:
    read_opts = pacsv.ReadOptions(column_names=col, encoding=lay.encoding)
    parse_opts = pacsv.ParseOptions(delimiter=lay.delimiter, ignore_empty_lines=True)
    conv = pacsv.ConvertOptions(column_types=types, null_values=list(markers) + [""],
                                strings_can_be_null=True, include_columns=include,
                                decimal_point=lay.decimal,
                                timestamp_parsers=[pacsv.ISO8601])
    try:
        with open(path, "rb", buffering=0) as raw:
            raw.seek(lay.data_offset)
            src = pa.PythonFile(HashingReader(raw, fingerprint), mode="r") \
                if fingerprint is not None else pa.PythonFile(raw, mode="r")
            return pacsv.read_csv(src, read_options=read_opts, parse_options=parse_opts,
                                  convert_options=conv)
    except (pa.ArrowInvalid, UnicodeDecodeError) as exc:
        _diagnose(path, lay, col, types, set(markers))
        raise IngestError(path, f"cannot parse the table: {exc}") from None


def _diagnose(path, lay: _Layout, col, types, markers) -> None:
    """The slow pass, run only after the fast parse failed: name the line and column."""
    other = "," if lay.decimal == "." else "."
    num = _NUM_DOT if lay.decimal == "." else _NUM_COMMA
    with open(path, "rb") as fh:
        fh.seek(lay.data_offset)
        body = io.TextIOWrapper(fh, encoding=lay.encoding, errors="replace", newline="")
        reader = _csv.reader(body, delimiter=lay.delimiter)
        for row in reader:
            line = lay.data_line + reader.line_num
            if not row or all(not c.strip() for c in row) and len(row) <= 1:
                continue
            if len(row) != lay.n_fields:
                joined = lay.delimiter.join(row)
                if "End_of_Header" in joined or "LabVIEW" in joined:
                    raise IngestError(path, "a second LVM segment starts here; only "
                                      "single-segment LVM files are read", where=f"line {line}")
                raise IngestError(path, f"{len(row)} fields where the header has "
                                  f"{lay.n_fields}", where=f"line {line}")
            for k, cell in enumerate(row):
                t = types.get(col[k])
                if t is None:
                    continue
                c = cell.strip()
                if c == "" or c in markers:
                    continue
                name = lay.names[k] if k < len(lay.names) and lay.names[k] else f"#{k + 1}"
                where = f"line {line}, column {k + 1} ({name!r})"
                if pa.types.is_timestamp(t):
                    if not _ISO.match(c):
                        raise IngestError(path, f"{c!r} is not an ISO 8601 time like the first "
                                          "row's", where=where)
                    if bool(_ISO.match(c).group("tz")) != (t.tz is not None):
                        raise IngestError(path, "ISO 8601 times with and without a zone "
                                          "offset mixed", where=where)
                    continue
                if num.match(c):
                    continue
                alt = _NUM_COMMA if other == "," else _NUM_DOT
                if alt.match(c) and (other in c):
                    raise IngestError(path, f"mixed decimal separators: {c!r} uses "
                                      f"{other!r} but the file uses {lay.decimal!r}",
                                      where=where)
                raise IngestError(path, f"non-numeric cell {c!r} (expected a number or a DAQ "
                                  "error marker)", where=where)


class _Locator:
    """Row index of the table -> ``"line N"`` of the file (built lazily: issue path only)."""

    def __init__(self, path, lay: _Layout):
        self.path, self.lay, self.lines = path, lay, None

    def __call__(self, i: int) -> str:
        if self.lines is None:
            with open(self.path, "rb") as fh:
                fh.seek(self.lay.data_offset)
                buf = np.frombuffer(fh.read(), dtype=np.uint8)
            nl = np.flatnonzero(buf == 10)
            starts = np.concatenate(([0], nl + 1))
            ends = np.concatenate((nl, [len(buf)]))
            length = ends - starts
            cr = (length > 0) & (buf[np.minimum(np.maximum(ends - 1, 0), len(buf) - 1)] == 13)
            nonblank = (length - cr) > 0
            self.lines = np.flatnonzero(nonblank) + self.lay.data_line + 1
        return f"line {int(self.lines[i])}" if i < len(self.lines) else f"data row {i + 1}"


def _marker_issues(path, lay, cname, out, arr, time, locate) -> list[DataIssue]:
    """Which error markers stand where the fast parse found nulls (second, narrow parse)."""
    read_opts = pacsv.ReadOptions(column_names=[f"c{k}" for k in range(lay.n_fields)],
                                  encoding=lay.encoding)
    conv = pacsv.ConvertOptions(column_types={cname: pa.string()}, include_columns=[cname],
                                null_values=[], strings_can_be_null=False)
    with pa.OSFile(str(path)) as fh:
        fh.seek(lay.data_offset)
        raw = pacsv.read_csv(fh, read_options=read_opts, convert_options=conv,
                             parse_options=pacsv.ParseOptions(delimiter=lay.delimiter))
    isnull = arr.is_null().to_numpy(zero_copy_only=False)
    text = raw.column(cname).to_numpy(zero_copy_only=False)[isnull]
    rows = np.flatnonzero(isnull)
    issues = []
    stripped = np.array([s.strip() for s in text], dtype=object)
    for marker in sorted(set(stripped) - {""}):
        where_rows = rows[stripped == marker]
        issues.append(DataIssue(
            "error_marker", f"{len(where_rows)} cell(s) {marker!r} in {out!r} read as NaN",
            start=float(time[where_rows[0]]), end=float(time[where_rows[-1]]),
            count=int(len(where_rows)), channel=out, where=locate(int(where_rows[0]))))
    return issues


# ------------------------------------------------------------------------------------- write
DIALECTS = ("plain", "semicolon_decimal_comma", "header")


def write_csv(recording: Recording, path: str | Path, *, dialect: str = "plain",
              force: bool = False) -> Path:
    """Write a Recording as CSV so that :func:`read_csv` gives it back.

    Parameters
    ----------
    recording : Recording
    path : str or Path
    dialect : {"plain", "semicolon_decimal_comma", "header"}
        ``plain``: comma-delimited, ``.`` decimal, units in the header (``torque [N·m]``),
        relative time in s, values to full float64 precision (shortest round-trip repr), so the
        read-back is exact. ``semicolon_decimal_comma``: ``;`` and decimal comma, units in a
        separate row (European exporter style), also exact. ``header``: like ``plain`` with a
        ``key: value`` metadata preamble (start time, sample rate, source, sha256 and the
        recording's header), so start_time and nominal_rate come back too.
    force : bool
        Overwrite an existing file; without it an existing file is a :class:`FileExistsError`.

    Returns
    -------
    Path
    """
    path = Path(path)
    if dialect not in DIALECTS:
        raise ValueError(f"unknown CSV dialect {dialect!r}; known: {DIALECTS}")
    if path.exists() and not force:
        raise FileExistsError(f"{path}: exists; pass force=True to overwrite")
    data = recording.data
    chan_meta = recording.meta.get("channels") or {}
    names = ["time"] + [str(c) for c in data.columns]
    units = ["s"] + [(chan_meta.get(c, {}).get("si_unit") or _default_unit(c))
                     for c in data.columns]
    delim = ";" if dialect == "semicolon_decimal_comma" else ","
    arrays = [pa.array(data.index.to_numpy(dtype=np.float64))] + \
        [pa.array(data[c].to_numpy(dtype=np.float64), from_pandas=True) for c in data.columns]
    table = pa.table(arrays, names=[f"c{k}" for k in range(len(arrays))])
    buf = io.BytesIO()
    pacsv.write_csv(table, buf, write_options=pacsv.WriteOptions(
        include_header=False, delimiter=delim, quoting_style="none"))
    body = buf.getvalue()
    lines: list[str] = []
    if dialect == "header":
        meta = recording.meta
        lines.append("clutchbench recording")
        for key, value in (("Source", meta.get("source")), ("Format", meta.get("format")),
                           ("Source sha256", meta.get("sha256")),
                           ("Start time", meta.get("start_time")),
                           ("Sample rate", f"{meta['nominal_rate']!r} Hz"
                            if meta.get("nominal_rate") else None)):
            if value is not None:
                lines.append(f"{key}: {value}")
        for key, value in (meta.get("header") or {}).items():
            if isinstance(value, (str, int, float)) and _norm_key(str(key)) not in (
                    _RATE_KEYS | _DT_KEYS | _START_KEYS | {"text", "source", "format"}) \
                    and "\n" not in str(value) and str(key).strip():
                lines.append(f"{key}: {value}")
        lines.append("")
    if dialect == "semicolon_decimal_comma":
        body = body.replace(b".", b",")
        lines.append(delim.join(names))
        lines.append(delim.join(u or "" for u in units))
    else:
        lines.append(delim.join(f"{n} [{u}]" if u else n for n, u in zip(names, units)))
    with open(path, "wb") as fh:
        fh.write(("\n".join(lines) + "\n").encode("utf-8"))
        fh.write(body)
    return path


def _default_unit(name: str) -> str | None:
    from ingest.recording import CANONICAL_UNITS
    return CANONICAL_UNITS.get(name)


__all__ = ["read_csv", "write_csv", "ERROR_MARKERS", "DIALECTS", "SNIFF_BYTES"]
