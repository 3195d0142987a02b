"""CSV preambles: the metadata lines real exporters write before the table (``key: value`` /
``key;value`` lines, LVM header tags, catman global lines) -> a dict, and the sample rate and
absolute start time they state. Used by :mod:`ingest.csv`.
"""

from __future__ import annotations

import csv as _csv
import re
from typing import Any

import pandas as pd

from ingest.recording import IngestError
from ingest.units import UREG, UnitError, parse_unit


#: An ISO 8601 time (a data cell or a preamble value).
_ISO = re.compile(r"^\d{4}-\d{2}-\d{2}[T ]\d{2}:\d{2}(:\d{2}(\.\d+)?)?(?P<tz>Z|[+-]\d{2}:?\d{2})?$")
_KEY_VALUE = re.compile(r"^\s*(?:#+|//|%)?\s*(?P<key>[^:=;\t,]*[^:=;\t,\s])\s*[:=;\t,]\s*(?P<value>.*)$")
_RATE_KEYS = {"samplerate", "samplingrate", "rate", "fs", "abtastrate", "messrate",
              "samplingfrequency", "samplefrequency", "abtastfrequenz", "nominalrate",
              "datarate", "scanrate", "samplerateHz".lower()}
_DT_KEYS = {"deltax", "dt", "sampleinterval", "samplinginterval", "interval", "timestep",
            "abtastintervall", "increment", "xinc", "messintervall"}
_START_KEYS = {"starttime", "start", "startzeit", "t0", "datetime", "recordingstart",
               "starttimeutc", "startdatetime", "triggertime", "aufnahmestart"}


def _cells(line: str, delim: str) -> list[str]:
    if '"' in line:
        return next(_csv.reader([line], delimiter=delim))
    return line.split(delim)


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
