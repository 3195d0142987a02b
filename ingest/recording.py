"""The Recording object, the ingest error, and the vocabulary of data issues (the checks that
find them are in :mod:`ingest.data_checks`).

Every reader returns a :class:`Recording`: a time-indexed :class:`pandas.DataFrame` in SI units
plus a metadata dict whose keys are fixed here (``META_KEYS``), so that a CSV reader and an MCAP
reader hand back the same thing. Readers never repair data silently: what they find goes into
``meta["issues"]`` (a list of :class:`DataIssue` dicts) or is raised as an :class:`IngestError`.
An error about an option names it as both its users type it, the API's keyword and the
``clutchbench`` option (:func:`option_text`, :data:`COMMAND_LINE_OPTIONS`).
"""

from __future__ import annotations

import copy as _copy
import dataclasses
import datetime as _dt
import hashlib
import shlex
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ingest.filehash import PendingSha256

#: Canonical channels and their SI units. ``torque`` is required.
CANONICAL_UNITS = {"torque": "N·m", "speed_drive": "rad/s", "speed_driven": "rad/s"}

#: Keys every Recording.meta carries (values may be None where the file gives nothing).
META_KEYS = (
    "source",  # path of the file read, as given
    "format",  # "csv", "lvm", "catman", "mcap", ...
    "sha256",  # of the file's bytes (computed on first access: see RecordingMeta)
    "nominal_rate",  # Hz, from the file's metadata (None if it states none)
    "measured_rate",  # Hz, 1 / mean time step leaving gaps out (data_checks.measured_rate)
    "start_time",  # absolute start, ISO 8601 UTC string, when the file gives one
    "channels",  # canonical or kept name -> {"source": name, "unit": source unit, "si_unit": ...}
    "issues",  # list of DataIssue.to_dict()
    "processing",  # trail of steps, each {"step", "params", "at"}
    "header",  # free-form metadata found in the file (preamble, MCAP metadata record, ...)
)

#: The kinds of data issue a reader may report.
ISSUE_KINDS = (
    "gap",  # time step larger than 1.5 nominal steps (more on a jittery clock): samples missing
    "time_jitter",  # the steps scatter so much that a gap is counted only beyond the scatter
    "duplicate_row",  # identical time and values: dropped
    "duplicate_time",  # same time, different values
    "backwards_time",  # time decreasing
    "sorted",  # the user asked to sort; rows were reordered
    "nan_run",  # a run of NaN in one channel (kept, never interpolated)
    "error_marker",  # a DAQ error string (OverRange, -inf, ...) read as NaN
    "infinite_value",  # a ±inf sample (binary out-of-range, beyond float64): kept, reported
    "rate_mismatch",  # measured rate differs from the stated one by more than 1 %
    "truncated",  # the file ends mid-record (bench crash); data before the damage kept
    "header_mismatch",  # the header states something the data contradicts (e.g. sample count)
    "header_unread",  # the header states a start time in a form not read: left unset
    "other_time_base",  # columns on another time column (multi-rate export): left out
)


class IngestError(ValueError):
    """A file cannot be read as a bench recording.

    The message always starts with the file name, then where (line, column, message or byte
    offset) and what was expected, so that one line tells the user what to fix.
    """

    def __init__(self, path: str | Path | None, message: str, *, where: str | None = None):
        self.path = None if path is None else str(path)
        self.where = where
        self.reason = message
        parts = [self.path or "<input>"]
        if where:
            parts.append(where)
        super().__init__(": ".join(parts + [message]))


#: The ``clutchbench`` option that sets each keyword of the readers and writers that the
#: command line offers, spelt as toolkit/cli/arguments.py adds them. ``ingest`` never imports
#: ``toolkit``, so the spellings are kept here, once, for every message that says how to give
#: an option (tests/test_reader_messages.py checks each against the command's parsers). A
#: keyword not here (``format``, ``axis``, ``reader``, ...) has no option: its messages name
#: the keyword alone.
COMMAND_LINE_OPTIONS = {"channels": "--channel", "units": "--unit", "assume_si": "--assume-si",
                        "sort": "--sort", "timezone": "--timezone", "rate": "--rate",
                        "time_column": "--time-column", "topics": "--topic", "start": "--start",
                        "end": "--end", "force": "--force"}


class Metavar(str):
    """The name of a value the user fills in (argparse's *metavar*), written bare in both
    spellings: ``NAME`` in ``channels={'torque': NAME} (command line: --channel torque=NAME)``."""

    def __repr__(self) -> str:
        return str(self)


_UNSET = object()


def option_text(keyword: str, value: Any = _UNSET) -> str:
    """How to give option ``keyword`` (set to ``value``), for a caller of the API and a user of
    the command line alike: the keyword as Python spells it, then the option in parentheses.

    Every reader message about an option says first, in words, what is wrong, then this:
    "... given with <it>" for the value that is wrong, "give ... with <it>" for the remedy::

        option_text("channels", {"torque": "MD1 Torque"})
        -> "channels={'torque': 'MD1 Torque'} (command line: --channel 'torque=MD1 Torque')"
        option_text("assume_si", True) -> "assume_si=True (command line: --assume-si)"
        option_text("timezone") -> "timezone= (command line: --timezone)"
        option_text("axis", "w") -> "axis='w'"

    A mapping is one ``KEY=VALUE`` option each (an empty right side for None), a list one
    option per item; the command-line values are quoted for a POSIX shell."""
    api = f"{keyword}=" if value is _UNSET else f"{keyword}={value!r}"
    flag = COMMAND_LINE_OPTIONS.get(keyword)
    if flag is None:
        return api
    if value is _UNSET or value is True:
        typed = [flag]
    elif isinstance(value, Mapping):
        typed = [f"{flag} " + shlex.quote(f"{k}={'' if v is None else v}")
                 for k, v in value.items()]
    elif isinstance(value, (list, tuple)):
        typed = [f"{flag} {shlex.quote(str(v))}" for v in value]
    else:
        typed = [f"{flag} {shlex.quote(str(value))}"]
    return f"{api} (command line: {' '.join(typed)})"


@dataclasses.dataclass(frozen=True)
class DataIssue:
    """One problem found in a file: what kind, a sentence, and where (times in s)."""

    kind: str
    message: str
    start: float | None = None
    end: float | None = None
    count: int | None = None
    channel: str | None = None
    where: str | None = None

    def __post_init__(self):
        if self.kind not in ISSUE_KINDS:
            raise ValueError(f"unknown data issue kind {self.kind!r}; known: {ISSUE_KINDS}")

    def to_dict(self) -> dict[str, Any]:
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}


def file_sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def processing_step(step: str, **params: Any) -> dict[str, Any]:
    """One entry of the processing trail (ObsPy's ``stats.processing`` idea)."""
    return {
        "step": step,
        "params": params,
        "at": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }


class RecordingMeta(dict):
    """``Recording.meta``: a plain dict, except that ``"sha256"`` may be computed on first use.

    A reader stores a :class:`~ingest.filehash.PendingSha256` under ``"sha256"`` (the file's
    fingerprint taken at read time); whatever reads the value -- ``meta["sha256"]``, ``get``,
    ``items``/``values``, ``dict(meta)``, ``{**meta}``, ``json.dumps``, ``==``, ``repr``,
    ``pickle`` -- gets the hex digest, computed once (the file is read again and checked
    against the fingerprint; a changed file is an :class:`IngestError`, never a hash of other
    bytes). ``copy.copy`` / ``copy.deepcopy`` / ``.copy()`` keep it pending (the copies share
    one pending hash). Nothing else differs from ``dict``.
    """

    __slots__ = ()

    def _resolved(self, key, value):
        if isinstance(value, PendingSha256):
            value = value.resolve()
            dict.__setitem__(self, key, value)
        return value

    def _resolve_all(self) -> None:
        for key, value in list(dict.items(self)):
            if isinstance(value, PendingSha256):
                self._resolved(key, value)

    def is_pending(self, key: str = "sha256") -> bool:
        """True while ``key``'s value has not been computed yet (no file is read)."""
        return isinstance(dict.get(self, key), PendingSha256)

    def __getitem__(self, key):
        return self._resolved(key, dict.__getitem__(self, key))

    def get(self, key, default=None):
        if key in self:
            return self[key]
        return default

    def pop(self, key, *default):
        value = dict.pop(self, key, *default)
        return value.resolve() if isinstance(value, PendingSha256) else value

    def popitem(self):
        key, value = dict.popitem(self)
        return key, (value.resolve() if isinstance(value, PendingSha256) else value)

    def setdefault(self, key, default=None):
        if key in self:
            return self[key]
        dict.__setitem__(self, key, default)
        return default

    # Overriding __iter__ makes dict(meta), {**meta} and dict.update(meta) take the keys() +
    # __getitem__ path instead of copying the raw values (CPython's dict_merge fast path).
    def __iter__(self):
        return dict.__iter__(self)

    def items(self):
        self._resolve_all()
        return dict.items(self)

    def values(self):
        self._resolve_all()
        return dict.values(self)

    def __eq__(self, other):
        if not isinstance(other, Mapping):
            return NotImplemented
        self._resolve_all()
        if isinstance(other, RecordingMeta):
            other._resolve_all()
        return dict.__eq__(self, dict(other) if not isinstance(other, dict) else other)

    def __ne__(self, other):
        eq = self.__eq__(other)
        return eq if eq is NotImplemented else not eq

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        self._resolve_all()
        return dict.__repr__(self)

    def __or__(self, other):
        if not isinstance(other, Mapping):
            return NotImplemented
        out = self.copy()
        out.update(other)
        return out

    def __ror__(self, other):
        if not isinstance(other, Mapping):
            return NotImplemented
        self._resolve_all()
        out = dict(other)
        out.update(dict.items(self))
        return out

    def copy(self) -> RecordingMeta:
        return RecordingMeta(dict.items(self))

    def __copy__(self) -> RecordingMeta:
        return self.copy()

    def __deepcopy__(self, memo) -> RecordingMeta:
        out = RecordingMeta()
        memo[id(self)] = out
        for key, value in dict.items(self):
            dict.__setitem__(out, _copy.deepcopy(key, memo), _copy.deepcopy(value, memo))
        return out

    def __reduce__(self):
        # a pickle is self-contained: it holds the digest, not a promise about a file
        self._resolve_all()
        return (RecordingMeta, (dict(dict.items(self)),))

    def __reduce_ex__(self, protocol):
        return self.__reduce__()


class Recording:
    """A bench recording: ``.data`` (time-indexed, SI) and ``.meta`` (see ``META_KEYS``).

    ``data.index`` is time in seconds from the start of the recording (float64, strictly
    increasing, named ``"time"``). ``data["torque"]`` is the torque-meter reading in N·m;
    ``speed_drive`` / ``speed_driven`` (rad/s) are the engaging and driven sides of the clutch
    where the file has them; other channels keep their own names (converted to SI where their
    unit is known).
    """

    __slots__ = ("data", "meta")

    def __init__(self, data: pd.DataFrame, meta: dict[str, Any]):
        index = data.index
        if index.dtype != np.float64:
            raise ValueError("Recording time index must be float64 seconds")
        t = index.to_numpy()
        if len(t) > 1 and not bool((t[1:] > t[:-1]).all()):  # no float temporary
            raise ValueError("Recording time index must be strictly increasing")
        if "torque" not in data.columns:
            raise ValueError("Recording needs a 'torque' channel")
        data.index.name = "time"
        self.data = data
        # raw values: a pending SHA-256 is carried over, not computed
        raw = dict.items(meta) if isinstance(meta, dict) else meta.items()
        raw = dict(raw)
        m = RecordingMeta((key, raw.get(key)) for key in META_KEYS)
        dict.update(m, ((k, v) for k, v in raw.items() if k not in META_KEYS))
        for key in ("issues", "processing"):
            if dict.__getitem__(m, key) is None:
                dict.__setitem__(m, key, [])
        if dict.__getitem__(m, "channels") is None:
            dict.__setitem__(m, "channels", {})
        if dict.__getitem__(m, "header") is None:
            dict.__setitem__(m, "header", {})
        self.meta = m

    # -- convenience ---------------------------------------------------------------------------
    @property
    def time(self) -> np.ndarray:
        """Time in s from the start of the recording."""
        return self.data.index.to_numpy()

    @property
    def torque(self) -> np.ndarray:
        """Torque-meter reading in N·m."""
        return self.data["torque"].to_numpy()

    @property
    def duration(self) -> float:
        t = self.time
        return float(t[-1] - t[0]) if len(t) else 0.0

    @property
    def rate(self) -> float | None:
        """Sample rate in Hz: the stated one if the file gives it, else the measured one."""
        return self.meta.get("nominal_rate") or self.meta.get("measured_rate")

    @property
    def issues(self) -> list[dict[str, Any]]:
        return self.meta["issues"]

    def sha256(self) -> str | None:
        """SHA-256 (hex) of the file read: ``meta["sha256"]``, computed now if still pending.

        Raises
        ------
        IngestError
            The file changed since it was read (or cannot be read again): a hash of its
            present bytes would not describe this recording's data.
        """
        return self.meta["sha256"]

    def add_processing(self, step: str, **params: Any) -> None:
        self.meta["processing"].append(processing_step(step, **params))

    def summary(self) -> dict[str, Any]:
        """What ``clutchbench info`` prints: JSON-serialisable."""
        return {
            "source": self.meta["source"],
            "format": self.meta["format"],
            "sha256": self.meta["sha256"],
            "samples": int(len(self.data)),
            "duration_s": self.duration,
            "nominal_rate_hz": self.meta["nominal_rate"],
            "measured_rate_hz": self.meta["measured_rate"],
            "start_time": self.meta["start_time"],
            "channels": self.meta["channels"],
            "issues": self.meta["issues"],
        }

    def __repr__(self) -> str:
        rate = self.rate
        rate_text = f"{rate:g} Hz" if rate else "unknown rate"
        return (
            f"<Recording {self.meta.get('source')!s} ({self.meta.get('format')}): "
            f"{len(self.data)} samples, {self.duration:.3f} s, {rate_text}, "
            f"channels {list(self.data.columns)}, {len(self.issues)} issue(s)>"
        )
