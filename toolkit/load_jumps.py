"""Loads that jump inside a time step, made second order for a fixed-step integrator.

A load that jumps inside a step (the dashpot onset is a jump) costs first-order accuracy if it is
simply sampled. Pass the jump times with ``jumps=``: the two nodal load values around each jump
are replaced by the projection of the jump on the piecewise-linear hat functions, which for a
jump exactly on a node is the mean of both sides (left and right limits are extrapolated linearly
from the samples on each side). The error then falls as ``dt**2`` again (tests/test_newmark.py).
"""

from __future__ import annotations

import numpy as np

from toolkit.errors import InputError


def jump_correct(f: np.ndarray, dt: float, jumps, *, t0: float = 0.0) -> np.ndarray:
    """Nodal load values that keep second order across load jumps.

    Numerics, not from the paper: the T_s(t) of Eq. (16)-(17) jumps at the dashpot onset t1
    (Eq. (2)), which a sampled load would read to first order only.

    Parameters
    ----------
    f : ndarray (trials, steps[, ndof])
        Load samples at ``t0 + n dt``.
    dt : float, s
    jumps : array_like, ``"detect"`` or None
        Float values are jump *times* (s), integer values are *step indices* of the first node
        carrying the post-jump value (the jump is on that node). Shape ``(k,)`` for every trial or
        ``(trials, k)`` per trial (NaN / negative entries are ignored). ``"detect"`` finds jumps as
        differences at least 8x larger than both neighbouring differences (and above 1e-6 of the
        load's range) and places them on the node after the step (a sampled load cannot say where
        inside the step it jumped: pass times when known).

    Returns
    -------
    ndarray
        A corrected copy: around a jump at ``t_n + s dt`` (0 <= s < 1) with left/right limits
        ``fL``, ``fR`` (linear extrapolation from each side), ``J = fR - fL``, node n becomes
        ``fL_n + J (1/2 - s + s**2/2)`` and node n+1 becomes ``fR_{n+1} - J s**2/2`` (hat-function
        projection of the step; ``s = 0`` gives the mean of both sides).
    """
    if jumps is None:
        return np.asarray(f, dtype=float)
    f = np.array(f, dtype=float, copy=True)
    trials, steps = f.shape[:2]
    if isinstance(jumps, str):
        if jumps != "detect":
            raise InputError(f"jumps must be times, step indices or 'detect', got {jumps!r}")
        d = np.abs(np.diff(f, axis=1))
        if d.ndim == 3:
            d = d.max(axis=2)
        span = np.ptp(f.reshape(trials, steps, -1), axis=(1, 2))[:, None]
        left = np.pad(d, ((0, 0), (1, 0)))[:, :-1]
        right = np.pad(d, ((0, 0), (0, 1)))[:, 1:]
        mask = (d > 8 * left) & (d > 8 * right) & (d > 1e-6 * span)
        counts = mask.sum(axis=1)
        idx = np.full((trials, max(int(counts.max(initial=0)), 1)), -1, dtype=np.int64)
        rows, cols = np.nonzero(mask)                 # row-major: hits of each trial in order
        slot = np.arange(rows.size) - np.repeat(np.cumsum(counts) - counts, counts)
        idx[rows, slot] = cols + 1
        jumps = idx
    arr = np.asarray(jumps)
    if arr.ndim == 0:
        arr = arr[None]
    if arr.ndim == 1:
        arr = np.broadcast_to(arr, (trials, arr.size))
    if arr.shape[0] != trials or arr.ndim != 2:
        raise InputError(f"jumps shape {np.shape(jumps)} does not fit {trials} trials")
    if np.issubdtype(arr.dtype, np.integer):
        valid = arr >= 0
        n = np.where(valid, arr, 0).astype(np.int64)
        s = np.zeros(arr.shape)
    else:
        pos = (arr.astype(float) - t0) / dt
        valid = np.isfinite(pos) & (pos >= 0)
        pos = np.where(valid, pos, 0.0)
        n = np.floor(pos + 1e-9).astype(np.int64)
        s = pos - n
        s[s < 1e-9] = 0.0
    valid &= n < steps
    rows = np.arange(trials)
    for j in range(arr.shape[1]):
        ok = valid[:, j]
        if not ok.any():
            continue
        r, nj, sj = rows[ok], n[ok, j], s[ok, j]
        on_node = sj == 0.0

        def at(k):
            return f[r, np.clip(k, 0, steps - 1)]

        ext = lambda v: v.reshape(v.shape + (1,) * (f.ndim - 2))  # noqa: E731
        # on a node: right limit = f[n], left = linear extrapolation of n-1, n-2
        fl_node = np.where(ext(nj >= 2), 2 * at(nj - 1) - at(nj - 2), at(nj - 1))
        # inside (n, n+1): left from n, n-1; right from n+1, n+2
        fl_in = at(nj) + ext(sj) * np.where(ext(nj >= 1), at(nj) - at(nj - 1), 0.0)
        fr_in = at(nj + 1) - ext(1 - sj) * np.where(ext(nj + 2 < steps),
                                                    at(nj + 2) - at(nj + 1), 0.0)
        jn = np.where(ext(on_node), at(nj) - fl_node, fr_in - fl_in)
        coef_n = np.where(on_node, -0.5, 0.5 - sj + sj**2 / 2)
        coef_n1 = np.where(on_node, 0.0, -(sj**2) / 2)
        f[r, nj] += ext(coef_n) * jn
        inside = (~on_node) & (nj + 1 < steps)
        f[r[inside], nj[inside] + 1] += ext(coef_n1[inside]) * jn[inside]
    return f


__all__ = ["jump_correct"]
