"""The one amplitude function, used on measured events and on model traces alike.

The paper never says how it measured "amplitude". Three definitions are offered (see
``docs/amplitude.md``); every result records which one it used:

``peak``
    max |x - pre|: the largest excursion from the level before the event. The default, and the
    one that matches a model response that starts from rest (pre = 0).
``overshoot``
    max |x - post|: the largest excursion from the level the trace settles to.
``half_pp``
    (max x - min x) / 2 over the window.

The window starts at the pre level: with ``pre`` given it is taken as the window's first
sample, so ``overshoot`` is at least |post - pre| and ``half_pp`` spans ``pre``. A window that
starts after it (a model trace whose first sample is already the jump) would otherwise leave
the step out of both, where a measured event's window, which starts at its last sample
before the onset, keeps it: one function, one answer for both.

Arrays in, arrays out; the last axis (or ``axis``) is time, so a batch of trials x steps is one
call.
"""

from __future__ import annotations

import warnings

import numpy as np

DEFINITIONS = ("peak", "overshoot", "half_pp")


def _level(x: np.ndarray, level, index: int) -> np.ndarray:
    if level is None:
        return np.take(x, [index], axis=-1)
    return np.expand_dims(np.asarray(level, dtype=np.float64), -1)


def amplitude(x, definition: str = "peak", *, pre=None, post=None, axis: int = -1) -> np.ndarray:
    """Transient amplitude of ``x`` along ``axis`` by the named definition.

    Parameters
    ----------
    x : array_like, N·m (any unit; the result has the same unit)
        Samples of the window holding the event, time along ``axis``.
    definition : {"peak", "overshoot", "half_pp"}
    pre, post : scalar or array broadcastable to ``x`` without its time axis, optional
        Pre- and post-event levels. Default: the first and the last sample of the window.
        With ``pre`` given the window is taken to start at it (``overshoot`` >= |post - pre|,
        ``half_pp`` spans ``pre``).

    Returns
    -------
    ndarray
        ``x``'s shape without the time axis. NaN samples are ignored; all-NaN gives NaN.
    """
    if definition not in DEFINITIONS:
        raise ValueError(f"unknown amplitude definition {definition!r}; choose from {DEFINITIONS}")
    x = np.moveaxis(np.asarray(x, dtype=np.float64), axis, -1)
    if x.shape[-1] == 0:
        raise ValueError("amplitude of an empty window")
    if not np.isnan(x).any():  # the usual case, without the NaN machinery (~10x faster)
        if definition == "peak":
            return np.max(np.abs(x - _level(x, pre, 0)), axis=-1)
        if definition == "overshoot":
            return _overshoot(np.max(np.abs(x - _level(x, post, -1)), axis=-1), x, pre, post)
        return _half_pp(np.max(x, axis=-1), np.min(x, axis=-1), pre)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN windows give NaN
        if definition == "peak":
            return np.nanmax(np.abs(x - _level(x, pre, 0)), axis=-1)
        if definition == "overshoot":
            return _overshoot(np.nanmax(np.abs(x - _level(x, post, -1)), axis=-1), x, pre, post)
        return _half_pp(np.nanmax(x, axis=-1), np.nanmin(x, axis=-1), pre)


def _overshoot(over, x, pre, post):
    """``over`` widened to |post - pre| when ``pre`` is given (the window starts there)."""
    if pre is None:
        return over
    p = np.asarray(pre, dtype=np.float64)
    q = _level(x, post, -1)[..., 0]
    return np.maximum(over, np.abs(q - p))  # an all-NaN window stays NaN


def _half_pp(hi, lo, pre):
    """Half of ``hi - lo``, the range widened to ``pre`` when given (the window starts there)."""
    if pre is not None:
        p = np.asarray(pre, dtype=np.float64)
        hi, lo = np.maximum(hi, p), np.minimum(lo, p)  # an all-NaN window stays NaN
    return 0.5 * (hi - lo)


def peak_index(x, definition: str = "peak", *, pre=None, post=None, axis: int = -1) -> np.ndarray:
    """Index along ``axis`` of the sample that sets the amplitude; for ``half_pp``, whose two
    extremes both do, the one farther from ``pre`` (default the first sample), so that a
    meter reading ``-x`` gives the same sample (the maximum was the pre level at the start
    of a negative-going engagement's window)."""
    if definition not in DEFINITIONS:
        raise ValueError(f"unknown amplitude definition {definition!r}; choose from {DEFINITIONS}")
    x = np.moveaxis(np.asarray(x, dtype=np.float64), axis, -1)
    if definition in ("peak", "half_pp"):  # half_pp: the extreme farther from pre
        dev = np.abs(x - _level(x, pre, 0))
    else:
        dev = np.abs(x - _level(x, post, -1))
    return np.nanargmax(np.where(np.isnan(dev), -np.inf, dev), axis=-1)
