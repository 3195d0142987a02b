"""Checks of a read's time axis and samples, shared by every reader: time that is missing,
goes backwards or repeats (an error naming the sample, unless sorting was asked for), exact
duplicate rows (dropped, reported), gaps, NaN runs and a rate mismatch (reported, never
repaired), and the measured sample rate.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ingest.recording import DataIssue, IngestError


@dataclass(frozen=True)
class AxisFacts:
    """What the checks need, found by a reader on the way (the MCAP block reader computes them
    chunk by chunk while its threads decompress the next chunks), for the axis and columns
    exactly as they are checked.

    Attributes
    ----------
    step : (n - 1,) float64 array, s
        ``np.diff(time)``.
    step_min, step_max : float, s
        Its least and greatest element (NaN if it holds a NaN).
    nan_free : tuple of bool
        Per value column: True if the column certainly holds no NaN and no infinity (its sum
        is finite; False: look).
    """

    step: np.ndarray
    step_min: float
    step_max: float
    nan_free: tuple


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
    ends_finite = len(time) == 0 or (math.isfinite(float(time[0])) and
                                     math.isfinite(float(time[-1])))
    if len(time) >= 2 and ends_finite:
        step = np.diff(time)
        if step.min() > 0:  # the usual case, one reduction: increasing, no NaN (NaN -> min NaN)
            return time, values, issues, step
    if np.isnan(time).any():
        i = int(np.flatnonzero(np.isnan(time))[0])
        raise IngestError(path, "time is missing or not a number", where=locate(i))
    if np.isinf(time).any():
        i = int(np.flatnonzero(np.isinf(time))[0])
        raise IngestError(path, "time is infinite (a value beyond float64?)", where=locate(i))
    if len(time) < 2:
        return time, values, issues, None

    order = np.arange(len(time))
    if (step < 0).any():
        i = int(np.flatnonzero(step < 0)[0]) + 1
        if not sort:
            raise IngestError(path, _backwards_message(time, step, i), where=locate(i))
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
                    "pass sort=True (command line: --sort) to keep the first and go on",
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


def _backwards_message(time: np.ndarray, step: np.ndarray, i: int) -> str:
    """Why time goes backwards at row ``i``, and what to do. A time that starts again at
    about the first one after more than a hundred steps is two recordings written one after
    the other (a logger that restarts its clock, files appended): sorting would interleave
    them, so the advice is to split the file; otherwise sort=True reorders."""
    dt = float(np.median(step[:i - 1])) if i > 2 and np.all(step[:i - 1] > 0) else None
    text = f"time goes backwards ({time[i - 1]:.6g} s then {time[i]:.6g} s)"
    if dt and i > 100 and abs(float(time[i]) - float(time[0])) <= 10 * dt:
        return (text + f": it starts again at about the first time after {i} samples, as two "
                "recordings one after the other do (a restarted logger, appended files); "
                "split the file there (sort=True would interleave the two)")
    return text + "; pass sort=True (command line: --sort) to reorder"


def check_and_scan(time, values, channel_names, *, path, locate, sort=False,
                   nominal_rate=None, known: AxisFacts | None = None,
                   ) -> tuple[np.ndarray, np.ndarray, list[DataIssue], float | None]:
    """:func:`check_time_axis`, :func:`measured_rate` and :func:`scan_data_issues` in one, with
    one ``np.diff`` of the axis shared by the three (3.6 M rows: each pass is ~30 MB).

    ``known``: facts the reader found on the way (:class:`AxisFacts`); where they show the
    usual case (time strictly increasing, no NaN) the passes they stand for are skipped, and
    the result is the same as without them.

    Returns
    -------
    time, values, issues, measured_rate
    """
    if known is not None and len(time) >= 2 and known.step_min > 0 and \
            math.isfinite(float(time[0])) and math.isfinite(float(time[-1])):  # increasing, finite
        time = np.asarray(time, dtype=np.float64)
        values = np.asarray(values, dtype=np.float64)
        if values.ndim == 1:
            values = values[:, None]
        issues: list[DataIssue] = []
        step = known.step
    else:
        time, values, issues, step = _check_time_axis(time, values, path=path, locate=locate,
                                                      sort=sort)
        known = None
    if step is None and len(time) >= 2:
        step = np.diff(time)
    # known.step_min > 0: the steps hold no NaN, the median need not look for one
    rate = measured_rate(time, step, nan_free=known is not None,
                         step_min=None if known is None else known.step_min,
                         step_max=None if known is None else known.step_max)
    # one sum per column tells the finite ones (a NaN or an infinity makes it non-finite)
    with np.errstate(invalid="ignore", over="ignore"):  # inf + -inf: NaN, no warning
        finite = known.nan_free if known is not None else tuple(
            bool(math.isfinite(float(np.add.reduce(values[:, j]))))
            for j in range(values.shape[1]))
    issues += _infinite_issues(time, values, channel_names, finite)
    issues += scan_data_issues(time, values, channel_names, nominal_rate=nominal_rate,
                               measured=rate, step=step, known=known, finite=finite)
    return time, values, issues, rate


def _infinite_issues(time, values, channel_names, finite) -> list[DataIssue]:
    """±inf samples, reported (``infinite_value``) and kept: a DAQ's out-of-range in a binary
    stream, or a value beyond float64 (``1e309``, or ``1e307`` kN·m in N·m). Kept, because a
    Recording round-trips through MCAP bit for bit; reported, because one such sample makes a
    peak, a mean or a fit infinite downstream (a CSV's text markers ``inf`` / ``-inf`` are
    DAQ error markers instead: NaN, ``error_marker``)."""
    issues: list[DataIssue] = []
    for j, name in enumerate(channel_names):
        if finite[j]:
            continue
        bad = np.isinf(values[:, j])
        if not bad.any():
            continue
        rows = np.flatnonzero(bad)
        issues.append(DataIssue(
            "infinite_value", f"{len(rows)} infinite value(s) in {name!r} (kept; out of range, "
            "or beyond float64 in SI)", start=float(time[rows[0]]), end=float(time[rows[-1]]),
            count=int(len(rows)), channel=name))  # no "where": the same issue read back from
    return issues  # an MCAP copy equals it (as a nan_run does), so it is not listed twice


def measured_rate(time: np.ndarray, step: np.ndarray | None = None, *,
                  nan_free: bool = False, step_min: float | None = None,
                  step_max: float | None = None) -> float | None:
    """1 / the mean time step between samples not separated by a gap, Hz.

    On a regular clock (every step within 1.5 x the least, so no step can be a gap) that is
    ``(n - 1) / (t[-1] - t[0])``; otherwise the steps beyond the gap limit of the median step
    (:func:`gap_step`) are left out of the mean. Not the median step itself: a time stamp
    resolves its float64's last bit, so the steps of float Unix seconds (0.24 us at 1.7e9 s)
    take two values either side of 1 ms and their median read 1000.07 Hz for 1 kHz; the mean
    over the span is exact to the stamps' resolution over the whole record.

    ``step`` is ``np.diff(time)`` when the caller has it already; ``nan_free``: the caller
    knows it holds no NaN (:func:`median`); ``step_min`` / ``step_max``: its least and
    greatest element, when known.
    """
    n = len(time)
    if n < 2:
        return None
    if step is None:
        step = np.diff(time)
    lo = float(step.min()) if step_min is None else step_min
    hi = float(step.max()) if step_max is None else step_max
    if 0 < lo and hi <= 1.5 * lo:
        return float((n - 1) / (float(time[-1]) - float(time[0])))
    med = median(step, nan_free=nan_free)
    limit, _ = gap_step(step, med, med)
    kept = step[step <= limit]
    if not len(kept):  # only NaN steps: no rate to measure
        return float(1.0 / med)
    return float(len(kept) / np.add.reduce(kept))


def median(x: np.ndarray, *, nan_free: bool = False) -> float:
    """``np.median(x)`` exactly, without sorting a copy of ``x`` when a sample tells it.

    A time step takes few distinct values (a regular clock), so the median of a strided sample
    is usually an element ``c`` that sits at both middle ranks of ``x``: that is checked
    exactly by counting (``#(x < c) <= k < #(x <= c)`` for both middle ranks ``k``), and then
    ``c`` is the median numpy would give. Otherwise (or with NaN) ``np.median`` decides.
    ``nan_free=True`` (the caller knows ``x`` holds no NaN) skips the pass that looks for one.
    """
    n = len(x)
    if n < 20_000:
        return float(np.median(x))
    c = np.median(x[:: max(1, n // 4001)])
    if np.isfinite(c):
        below = int(np.count_nonzero(x < c))
        at_most = int(np.count_nonzero(x <= c))
        if below <= (n - 1) // 2 and n // 2 < at_most and \
                (nan_free or at_most + int(np.count_nonzero(x > c)) == n):  # else a NaN
            return float(c)
    return float(np.median(x))


#: Robust sigmas of the steps beyond the median step before a step counts as a gap.
JITTER_SIGMAS = 6.0


def gap_step(step: np.ndarray, dt: float, med: float | None = None) -> tuple[float, float]:
    """The least step that counts as a gap, and the robust sigma of the steps (1.4826 MAD, s).

    1.5 sample steps ``dt`` where the steps agree (a regular clock: one missing sample shows);
    on a jittery clock (time stamps taken on arrival) the median step plus
    :data:`JITTER_SIGMAS` robust sigmas, when that is more, so that the scatter of the stamps is
    never read as missing samples. A missing sample inside the scatter cannot be told from it.
    ``med``: the median step, when the caller has it.
    """
    if med is None:
        med = median(step)
    sigma = 1.4826 * median(np.abs(step - med))
    return max(1.5 * dt, med + JITTER_SIGMAS * sigma), float(sigma)


def scan_data_issues(
    time: np.ndarray,
    values: np.ndarray,
    channel_names: list[str],
    *,
    nominal_rate: float | None,
    max_listed: int = 20,
    measured: float | None = None,
    step: np.ndarray | None = None,
    known: AxisFacts | None = None,
    finite: tuple | None = None,
) -> list[DataIssue]:
    """Gaps, NaN runs and a rate mismatch, reported (never repaired). Vectorised.

    ``measured`` is :func:`measured_rate` of ``time`` and ``step`` is ``np.diff(time)`` when
    the caller has them already (each costs a pass over the whole axis); ``known`` are facts
    found on the way (:class:`AxisFacts`: the greatest step, the columns free of NaN).
    """
    issues: list[DataIssue] = []
    if len(time) < 2:
        return issues
    if step is None:
        step = np.diff(time)
    rate = measured if measured is not None else measured_rate(time, step)
    dt_nom = 1.0 / nominal_rate if nominal_rate else 1.0 / rate
    if nominal_rate and abs(rate - nominal_rate) > 0.01 * nominal_rate:
        issues.append(DataIssue("rate_mismatch",
                                f"measured rate {rate:.6g} Hz differs from the stated "
                                f"{nominal_rate:.6g} Hz"))
    # one reduction first: the usual clock has no gap and no NaN, and skipping the masks (a
    # bool array per test) saves most of this function's time on an hour of log
    step_max = known.step_max if known is not None else step.max()
    gaps = ()
    if step_max > 1.5 * dt_nom:  # only then the steps' scatter is worth a pass
        limit, sigma = gap_step(step, dt_nom)
        if limit > 1.5 * dt_nom:
            issues.append(DataIssue("time_jitter", f"time steps scatter by {sigma:.3g} s "
                                    f"({100 * sigma / dt_nom:.3g} % of a step, robust sigma): "
                                    f"a gap is counted only beyond {limit:.6g} s, and a missing "
                                    "sample within the scatter cannot be told from it"))
        gaps = np.flatnonzero(step > limit)
    for i in gaps[:max_listed]:
        steps = float(step[i]) / dt_nom
        if not math.isfinite(steps) or steps > 2.0 ** 53:  # a wild time (9e306 s): no count
            issues.append(DataIssue("gap", f"a step of {float(step[i]):.6g} s",
                                    start=float(time[i]), end=float(time[i + 1])))
            continue
        missing = int(round(steps)) - 1
        issues.append(DataIssue("gap", f"{missing} sample(s) missing",
                                start=float(time[i]), end=float(time[i + 1]), count=missing))
    if len(gaps) > max_listed:
        issues.append(DataIssue("gap", f"{len(gaps) - max_listed} more gap(s) not listed",
                                count=int(len(gaps) - max_listed)))
    values = np.asarray(values)
    if values.ndim == 1:
        values = values[:, None]
    for j, name in enumerate(channel_names):
        if known is not None and known.nan_free[j] or finite is not None and finite[j]:
            continue
        if finite is None and math.isfinite(float(np.add.reduce(values[:, j]))):  # NaN -> NaN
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
