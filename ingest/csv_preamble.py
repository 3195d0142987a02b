"""CSV preambles: the metadata lines real exporters write before the table (``key: value`` /
``key;value`` lines, LVM header tags, catman global lines) -> a dict, and the sample rate and
absolute start time they state. Used by :mod:`ingest.csv`.
"""

from __future__ import annotations

import csv as _csv
import difflib
import re
import zoneinfo
from typing import Any

import pandas as pd

from ingest.recording import IngestError, option_text
from ingest.units import UREG, UnitError, parse_unit


#: An ISO 8601 time (a data cell or a preamble value).
#: ISO 8601 allows a decimal comma in the seconds (``10:21:33,001``, as European exporters write).
_ISO = re.compile(r"^\d{4}-\d{2}-\d{2}[T ]\d{2}:\d{2}(:\d{2}([.,]\d+)?)?(?P<tz>Z|[+-]\d{2}:?\d{2})?$")
_KEY_VALUE = re.compile(r"^\s*(?:#+|//|%)?\s*(?P<key>[^:=;\t,]*[^:=;\t,\s])\s*[:=;\t,]\s*(?P<value>.*)$")
_RATE_KEYS = {"samplerate", "samplingrate", "rate", "fs", "abtastrate", "messrate",
              "samplingfrequency", "samplefrequency", "abtastfrequenz", "nominalrate",
              "datarate", "scanrate", "samplerateHz".lower()}
_DT_KEYS = {"deltax", "dt", "sampleinterval", "samplinginterval", "interval", "timestep",
            "abtastintervall", "increment", "xinc", "messintervall"}
_START_KEYS = {"starttime", "start", "startzeit", "t0", "datetime", "recordingstart",
               "starttimeutc", "startdatetime", "triggertime", "aufnahmestart"}
#: Keys of a date line, the start when its value holds a time of day too (catman writes its
#: start as ``Date<TAB>14.05.2024 10:21:33``); a date alone is one (LVM) only with a Time line.
_DATE_KEYS = {"date", "datum", "datumuhrzeit", "datumzeit", "dateandtime", "startdate",
              "startdatum"}
#: Keys of a time-of-day line, the start with a date line beside it.
_TIME_KEYS = {"time", "uhrzeit", "zeit", "starttime", "startzeit", "starttimeofday"}
_DATE = re.compile(r"\d{4}|\d{1,2}[./]\d{1,2}[./]\d{2,4}")
_TIME_OF_DAY = re.compile(r"\d{1,2}:\d{2}")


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


#: Sample-rate units as DAQ software writes them (NI "S/s"), which pint reads otherwise
#: ("S" is the siemens).
_SAMPLES_PER_S = re.compile(r"^(k|M)?(S|Sa|SPS|sps|Sps|samples?|Samples?)(\s*/\s*s(ec)?)?$")


def _unit_cell(value: Any) -> bool:
    text = str(value).strip().strip("[]()")
    if not text or re.match(r"^[+-]?[\d.,]", text):
        return False
    if _SAMPLES_PER_S.match(text):
        return True
    try:
        parse_unit(text)
    except UnitError:
        return False
    return True


def _joined(value: Any) -> Any:
    """``["1", "kHz"]`` (a ``key;value;unit`` line) -> ``"1 kHz"``; other values as they are
    (a list of numbers is one value per channel, LVM style)."""
    if isinstance(value, list) and len(value) == 2 and _unit_cell(value[1]) and \
            not _unit_cell(value[0]):
        return f"{value[0]} {value[1]}"
    return value


def _quantity(value: Any, default_unit: str, decimal: str | None = None):
    """A preamble value (``"1 kHz"``, ``"0,001"``, ``["1", "ms"]``) -> a pint quantity, or None.

    ``decimal`` is the file's decimal mark: the other mark between groups of three digits is
    digit grouping (``1.000 Hz`` in a decimal-comma file is 1000 Hz, ``1,000 Hz`` in a
    decimal-point file too); without it (or otherwise) a comma is a decimal comma.
    """
    value = _joined(value)
    if isinstance(value, list):
        value = value[0] if value else ""
    text = str(value).strip()
    if decimal in (",", "."):
        other = "." if decimal == "," else ","
        m = re.match(rf"^([+-]?[1-9]\d{{0,2}}(?:{re.escape(other)}\d{{3}})+)(?![\d.,])", text)
        if m:
            text = m.group(1).replace(other, "") + text[m.end():]
    text = re.sub(r"^([+-]?\d*),(\d)", r"\1.\2", text)  # a decimal comma
    m = re.match(r"^([+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?)\s*(.*)$", text)
    if not m:
        return None
    unit = m.group(4).strip().strip("[]()") or default_unit
    sps = _SAMPLES_PER_S.match(unit)
    if sps:
        unit = f"{sps.group(1) or ''}Hz"
    try:
        return float(m.group(1)) * UREG.Quantity(1, parse_unit(unit))
    except (UnitError, ValueError):
        return None


def _rate_from_header(header: dict, path, decimal: str | None = None) -> float | None:
    """Nominal sample rate (Hz) from a preamble: a rate key or an interval key (``decimal``:
    the file's decimal mark, see :func:`_quantity`)."""
    for key, value in header.items():
        nk = _norm_key(key)
        q = None
        value = _joined(value)
        if nk in _RATE_KEYS:
            q = _quantity(value, "Hz", decimal)
            if q is not None:
                try:
                    return float(q.to("Hz").magnitude)
                except Exception:
                    q = None
        if nk in _DT_KEYS:
            vals = value if isinstance(value, list) else [value]
            qs = [_quantity(v, "s", decimal) for v in vals if str(v).strip()]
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
    """An absolute start (text) from a preamble: a start key, Date + Time (LVM), or a date
    line that holds the time of day too (catman)."""
    def first(value):
        return str(value[0] if isinstance(value, list) else value)

    for key, value in header.items():
        if _norm_key(key) in _START_KEYS and value and _DATE.search(first(value)):
            return first(value)
    low = {_norm_key(k): v for k, v in header.items() if v}
    if "date" in low and "time" in low:
        return f"{first(low['date'])} {first(low['time'])}"
    for key, value in low.items():
        if key in _DATE_KEYS and _DATE.search(first(value)) and \
                _TIME_OF_DAY.search(first(value)):
            return first(value)
    # a date line and a time-of-day line of other names ('Datum' + 'Uhrzeit', 'Date' +
    # 'Start time')
    day = next((first(v) for k, v in low.items() if k in _DATE_KEYS and _DATE.search(first(v))),
               None)
    clock = next((first(v) for k, v in low.items() if k in _TIME_KEYS and
                  _TIME_OF_DAY.search(first(v)) and not _DATE.search(first(v))), None)
    if day and clock:
        return f"{day} {clock}"
    return None


def check_zone(path, timezone: str | None) -> None:
    """``timezone=`` is a zone pandas knows (an IANA name), else an IngestError, checked before
    the read: a mistyped zone was a traceback, or passed unnoticed in a file whose times it
    does not concern."""
    if timezone is None:
        return
    try:
        pd.Timestamp("2000-01-01").tz_localize(timezone)
    except (LookupError, ValueError, TypeError):
        # IANA names are case-sensitive ('europe/berlin' is unknown): name the one meant
        names = {n.lower(): n for n in zoneinfo.available_timezones()}
        close = names.get(str(timezone).lower()) or next(iter(difflib.get_close_matches(
            str(timezone).lower(), list(names), n=1)), None)
        hint = f"did you mean {names[close.lower()]!r}?" if close else \
            "give an IANA name such as 'Europe/Berlin'"
        raise IngestError(path, f"unknown time zone {timezone!r}, given with "
                          f"{option_text('timezone', timezone)}; {hint}") from None


def _parse_start(text: str, timezone: str | None, time_meta: dict, path=None) -> str | None:
    """A preamble's start text -> UTC ISO text, or None for a form not read. A naive start
    is taken as UTC, or localised to ``timezone``; one that zone cannot place (in the hour
    repeated or skipped at a DST change: a single time, no neighbours to tell the pass) is an
    IngestError naming ``path``."""
    s = text.strip()
    try:
        if _ISO.match(s):
            stamp = pd.Timestamp(s.replace(",", "."))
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
        zone = timezone or "UTC"
        summer = stamp.tz_localize(zone, ambiguous=True, nonexistent="NaT")
        winter = stamp.tz_localize(zone, ambiguous=False, nonexistent="NaT")
        if summer is pd.NaT or summer != winter:
            which = "skipped when daylight-saving time starts" if summer is pd.NaT else \
                "repeated when daylight-saving time ends"
            raise IngestError(path, f"the header's start time {text.strip()!r} cannot be placed "
                              f"in {zone}: it lies in the hour {which}; write it with a UTC "
                              "offset")
        stamp = summer
        time_meta["timezone"] = timezone or "not stated; taken as UTC"
    return stamp.tz_convert("UTC").isoformat()
