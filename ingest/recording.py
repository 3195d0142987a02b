"""The Recording object, the ingest error, and the vocabulary of data issues.

Every reader returns a :class:`Recording`: a time-indexed :class:`pandas.DataFrame` in SI units
plus a metadata dict whose keys are fixed here (``META_KEYS``), so that a CSV reader and an MCAP
reader hand back the same thing. Readers never repair data silently: what they find goes into
``meta["issues"]`` (a list of :class:`DataIssue` dicts) or is raised as an :class:`IngestError`.
"""

from __future__ import annotations

import copy as _copy
import dataclasses
import datetime as _dt
import hashlib
import math
from collections.abc import Callable, Mapping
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
    "measured_rate",  # Hz, 1 / median time step
    "start_time",  # absolute start, ISO 8601 UTC string, when the file gives one
    "channels",  # canonical or kept name -> {"source": name, "unit": source unit, "si_unit": ...}
    "issues",  # list of DataIssue.to_dict()
    "processing",  # trail of steps, each {"step", "params", "at"}
    "header",  # free-form metadata found in the file (preamble, MCAP metadata record, ...)
)

#: The kinds of data issue a reader may report.
ISSUE_KINDS = (
    "gap",  # time step larger than 1.5 nominal steps: samples missing
    "duplicate_row",  # identical time and values: dropped
    "duplicate_time",  # same time, different values
    "backwards_time",  # time decreasing
    "sorted",  # the user asked to sort; rows were reordered
    "nan_run",  # a run of NaN in one channel (kept, never interpolated)
    "error_marker",  # a DAQ error string (OverRange, -inf, ...) read as NaN
    "rate_mismatch",  # measured rate differs from the stated one by more than 1 %
    "truncated",  # the file ends mid-record (bench crash); data before the damage kept
    "header_mismatch",  # the header states something the data contradicts (e.g. sample count)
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


def check_time_axis(
    time: np.ndarray,
    values: np.ndarray,
    *,
    path: str | Path,
    locate: Callable[[int], str],
    sort: bool = False,
) -> tuple[np.ndarray, np.ndarray, list[DataIssue]]:
    """Check a raw time axis and make it strictly increasing without hiding anything.

    Parameters
    ----------
    time : (n,) float64, s
    values : (n, m) float64, one column per channel (NaN allowed)
    path : file name, for error messages
    locate : maps a row index to a place in the file ("line 12", "message 7")
    sort : if True, rows out of order are sorted (stable) and reported instead of raising

    Returns
    -------
    time, values, issues
        Exact duplicate rows are dropped (reported). A repeated time with different values, or a
        time going backwards, raises :class:`IngestError` naming the place unless ``sort`` is
        true; with ``sort`` the rows are reordered, the first of each repeated time is kept and
        both are reported.
    """
    time, values, issues, _ = _check_time_axis(time, values, path=path, locate=locate,
                                               sort=sort)
    return time, values, issues


def _check_time_axis(time, values, *, path, locate, sort):
    """:func:`check_time_axis`, also returning ``np.diff`` of the returned time when it was
    computed on the way (else None)."""
    issues: list[DataIssue] = []
    time = np.asarray(time, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    if values.ndim == 1:
        values = values[:, None]
    if len(time) >= 2:
        step = np.diff(time)
        if step.min() > 0:  # the usual case, one reduction: increasing, no NaN (NaN -> min NaN)
            return time, values, issues, step
    if np.isnan(time).any():
        i = int(np.flatnonzero(np.isnan(time))[0])
        raise IngestError(path, "time is missing or not a number", where=locate(i))
    if len(time) < 2:
        return time, values, issues, None

    order = np.arange(len(time))
    if (step < 0).any():
        i = int(np.flatnonzero(step < 0)[0]) + 1
        if not sort:
            raise IngestError(
                path,
                f"time goes backwards ({time[i - 1]:.6g} s then {time[i]:.6g} s); "
                "pass sort=True to reorder",
                where=locate(i),
            )
        n_back = int((step < 0).sum())
        issues.append(
            DataIssue("backwards_time", f"time went backwards {n_back} time(s); rows were sorted",
                      start=float(time[i]), count=n_back, where=locate(i))
        )
        order = np.argsort(time, kind="stable")
        time, values = time[order], values[order]
        issues.append(DataIssue("sorted", "rows reordered by time at the user's request",
                                count=n_back))
        step = np.diff(time)

    if (step == 0).any():
        same = np.flatnonzero(step == 0) + 1  # the later row of each equal pair
        vals_prev, vals_next = values[same - 1], values[same]
        identical = np.all((vals_prev == vals_next) | (np.isnan(vals_prev) & np.isnan(vals_next)),
                           axis=1)
        if identical.any():
            n = int(identical.sum())
            first = int(order[same[identical][0]])
            issues.append(DataIssue("duplicate_row", f"{n} exact duplicate row(s) dropped",
                                    start=float(time[same[identical][0]]), count=n,
                                    where=locate(first)))
        conflicting = same[~identical]
        if len(conflicting):
            first = int(order[conflicting[0]])
            if not sort:
                raise IngestError(
                    path,
                    f"time {time[conflicting[0]]:.6g} s is repeated with different values; "
                    "pass sort=True to keep the first and go on",
                    where=locate(first),
                )
            issues.append(DataIssue(
                "duplicate_time",
                f"{len(conflicting)} repeated time(s) with different values; the first was kept",
                start=float(time[conflicting[0]]), count=len(conflicting), where=locate(first)))
        keep = np.ones(len(time), dtype=bool)
        keep[same] = False
        time, values = time[keep], values[keep]
    return time, values, issues, None


def check_and_scan(time, values, channel_names, *, path, locate, sort=False,
                   nominal_rate=None) -> tuple[np.ndarray, np.ndarray, list[DataIssue], float | None]:
    """:func:`check_time_axis`, :func:`measured_rate` and :func:`scan_data_issues` in one, with
    one ``np.diff`` of the axis shared by the three (3.6 M rows: each pass is ~30 MB).

    Returns
    -------
    time, values, issues, measured_rate
    """
    time, values, issues, step = _check_time_axis(time, values, path=path, locate=locate,
                                                  sort=sort)
    if step is None and len(time) >= 2:
        step = np.diff(time)
    rate = measured_rate(time, step)
    issues += scan_data_issues(time, values, channel_names, nominal_rate=nominal_rate,
                               measured=rate, step=step)
    return time, values, issues, rate


def measured_rate(time: np.ndarray, step: np.ndarray | None = None) -> float | None:
    """1 / median time step, Hz (robust to gaps and jitter).

    ``step`` is ``np.diff(time)`` when the caller has it already.
    """
    if len(time) < 2:
        return None
    return float(1.0 / median(np.diff(time) if step is None else step))


def median(x: np.ndarray) -> float:
    """``np.median(x)`` exactly, without sorting a copy of ``x`` when a sample tells it.

    A time step takes few distinct values (a regular clock), so the median of a strided sample
    is usually an element ``c`` that sits at both middle ranks of ``x``: that is checked
    exactly by counting (``#(x < c) <= k < #(x <= c)`` for both middle ranks ``k``), and then
    ``c`` is the median numpy would give. Otherwise (or with NaN) ``np.median`` decides.
    """
    n = len(x)
    if n < 20_000:
        return float(np.median(x))
    c = np.median(x[:: max(1, n // 4001)])
    if np.isfinite(c):
        below = int(np.count_nonzero(x < c))
        at_most = int(np.count_nonzero(x <= c))
        if below <= (n - 1) // 2 and n // 2 < at_most and \
                at_most + int(np.count_nonzero(x > c)) == n:  # else a NaN: numpy gives NaN
            return float(c)
    return float(np.median(x))


def scan_data_issues(
    time: np.ndarray,
    values: np.ndarray,
    channel_names: list[str],
    *,
    nominal_rate: float | None,
    max_listed: int = 20,
    measured: float | None = None,
    step: np.ndarray | None = None,
) -> list[DataIssue]:
    """Gaps, NaN runs and a rate mismatch, reported (never repaired). Vectorised.

    ``measured`` is :func:`measured_rate` of ``time`` and ``step`` is ``np.diff(time)`` when
    the caller has them already (each costs a pass over the whole axis).
    """
    issues: list[DataIssue] = []
    if len(time) < 2:
        return issues
    if step is None:
        step = np.diff(time)
    rate = measured if measured is not None else float(1.0 / median(step))
    dt_nom = 1.0 / nominal_rate if nominal_rate else 1.0 / rate
    if nominal_rate and abs(rate - nominal_rate) > 0.01 * nominal_rate:
        issues.append(DataIssue("rate_mismatch",
                                f"measured rate {rate:.6g} Hz differs from the stated "
                                f"{nominal_rate:.6g} Hz"))
    # one reduction first: the usual clock has no gap and no NaN, and skipping the masks (a
    # bool array per test) saves most of this function's time on an hour of log
    gaps = np.flatnonzero(step > 1.5 * dt_nom) if step.max() > 1.5 * dt_nom else ()
    for i in gaps[:max_listed]:
        missing = int(round(step[i] / dt_nom)) - 1
        issues.append(DataIssue("gap", f"{missing} sample(s) missing",
                                start=float(time[i]), end=float(time[i + 1]), count=missing))
    if len(gaps) > max_listed:
        issues.append(DataIssue("gap", f"{len(gaps) - max_listed} more gap(s) not listed",
                                count=int(len(gaps) - max_listed)))
    values = np.asarray(values)
    if values.ndim == 1:
        values = values[:, None]
    for j, name in enumerate(channel_names):
        if math.isfinite(float(np.add.reduce(values[:, j]))):  # a NaN anywhere makes it NaN
            continue
        isnan = np.isnan(values[:, j])
        if not isnan.any():
            continue
        edges = np.diff(np.concatenate(([0], isnan.view(np.int8), [0])))
        starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        for s, e in list(zip(starts, ends))[:max_listed]:
            issues.append(DataIssue("nan_run", f"{e - s} NaN sample(s) in {name!r}",
                                    start=float(time[s]), end=float(time[e - 1]), count=int(e - s),
                                    channel=name))
        if len(starts) > max_listed:
            issues.append(DataIssue("nan_run", f"{len(starts) - max_listed} more NaN run(s) in "
                                    f"{name!r} not listed", count=int(len(starts) - max_listed),
                                    channel=name))
    return issues
