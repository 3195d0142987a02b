"""``ingest.write_csv``: a Recording as CSV in three dialects that :func:`ingest.read_csv`
reads back exactly.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv

from ingest.csv_preamble import _DT_KEYS, _RATE_KEYS, _START_KEYS, _norm_key
from ingest.recording import Recording, option_text


DIALECTS = ("plain", "semicolon_decimal_comma", "header", "tab")


def write_csv(recording: Recording, path: str | Path, *, dialect: str = "plain",
              force: bool = False) -> Path:
    """Write a Recording as CSV so that :func:`read_csv` gives it back.

    Parameters
    ----------
    recording : Recording
    path : str or Path
    dialect : {"plain", "semicolon_decimal_comma", "header", "tab"}
        ``plain``: comma-delimited, ``.`` decimal, units in the header (``torque [N·m]``),
        relative time in s, values to full float64 precision (shortest round-trip repr), so the
        read-back is exact. ``semicolon_decimal_comma``: ``;`` and decimal comma, units in a
        separate row (European exporter style), also exact. ``header``: like ``plain`` with a
        ``key: value`` metadata preamble (start time, sample rate, source, sha256 and the
        recording's header), so start_time and nominal_rate come back too. ``tab``: like
        ``plain`` with tabs between the fields (a ``.tsv`` file).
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
        raise FileExistsError(f"{path}: exists; overwrite it with {option_text('force', True)}")
    data = recording.data
    chan_meta = recording.meta.get("channels") or {}
    names = ["time"] + [str(c) for c in data.columns]
    units = ["s"] + [(chan_meta.get(c, {}).get("si_unit") or _default_unit(c))
                     for c in data.columns]
    delim = {"semicolon_decimal_comma": ";", "tab": "\t"}.get(dialect, ",")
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
