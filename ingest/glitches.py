"""Glitches in a torque record: single bad samples and short bursts, found and bridged.

Used by :mod:`ingest.events` (step 1 of its detection): a glitch is never a peak and never an
event. :func:`find_glitches` finds runs of 1 to ``width`` samples that leave the reading and
come back (a median-of-3 test with curvature and isolation checks; longer runs against the
chord of their neighbours); :func:`patch_glitches` bridges them by a straight line.
"""

from __future__ import annotations

import numpy as np


def find_glitches(x: np.ndarray, sigma: float, k: float = 8.0, width: int = 1) -> np.ndarray:
    """Indices of the samples of glitches in ``x``: runs of 1 to ``width`` samples that leave
    the reading and come back (sorted; a run of w samples gives w indices).

    A single sample is a glitch when it is more than ``k`` sigma from the median of itself and
    its two neighbours, and its departure from the mean of its 1-neighbours is not smaller
    than half its departure from the mean of its 2-neighbours (a smooth peak curves: the
    second is about four times the first; a spike is equally far from both), and its two
    neighbours are closer to each other than to it (a step is not a spike).

    A run of ``w = 2..width`` samples (a burst: a connector, a bus error) is one when every
    sample of it lies more than ``k`` sigma beyond the chord between the samples either side,
    on one side, and by more than those two differ (isolated: a step is not a burst), and
    the chord between the next samples out is not twice as far from it (a smooth peak over
    ``w`` samples, however large, curves: about 8/3 for three samples, 3 for two). Runs
    that touch a single-sample glitch are left to that test.
    """
    n = len(x)
    if n < 5 or not np.isfinite(sigma) or sigma <= 0:
        return np.zeros(0, dtype=np.int64)
    lim = k * sigma
    width = max(1, int(width))
    # necessary: steps into and out of the run of opposite sign, their product beyond lim^2
    # (in cache-sized blocks, the differences once per block for every width: whole-record
    # temporaries cost more than the arithmetic)
    # for runs of w >= 2 samples: both steps beyond 2/3 lim (every sample of the run beyond
    # lim from the chord, which its neighbours' difference cannot tilt by more than 1/(w + 1)
    # of that), collected as the sparse set of such steps
    found, big = [], []
    block = 1 << 15
    for s in range(1, n - 1, block):
        e = min(n - 1, s + block)
        seg = x[s - 1:e + 1]
        d = seg[1:] - seg[:-1]  # d[j] = x[s + j] - x[s - 1 + j]
        prod = d[:-1] * d[1:]
        found.append(np.flatnonzero(prod < -lim * lim) + s)
        if width >= 2:
            big.append(np.flatnonzero(np.abs(d[:e - s]) > (2.0 / 3.0) * lim) + s - 1)
    cand = np.concatenate(found) if found else np.zeros(0, dtype=np.int64)
    cand = cand[(cand >= 2) & (cand < n - 2)]
    single = cand
    if len(single):
        a, b, c = x[cand - 1], x[cand], x[cand + 1]
        med = np.maximum(np.minimum(a, b), np.minimum(np.maximum(a, b), c))
        cand = cand[np.abs(b - med) > lim]
        d1 = x[cand] - 0.5 * (x[cand - 1] + x[cand + 1])
        d2 = x[cand] - 0.5 * (x[cand - 2] + x[cand + 2])
        ok = (np.abs(d2) < 2.0 * np.abs(d1)) & (np.sign(d1) == np.sign(d2))
        # isolated: the neighbours agree with each other better than with the sample (a step
        # into a falling oscillation, the first sample of an engagement with a jump, is not a
        # glitch)
        ok &= np.abs(x[cand + 1] - x[cand - 1]) < np.abs(d1)
        single = cand[ok]
    if width < 2:
        return single
    out = [single]
    taken = set(int(i) for i in single)
    steps = np.concatenate(big) if big else np.zeros(0, dtype=np.int64)  # j: x[j + 1] - x[j]
    for w in range(2, width + 1):
        # into x[i] is step i - 1, out of x[i + w - 1] step i + w - 1
        cand = np.intersect1d(steps + 1, steps - w + 1, assume_unique=True)
        cand = cand[(cand >= 2) & (cand + w + 1 < n)]
        for r in _glitch_runs(x, cand, w, lim):
            # not touching a glitch already found (a sample of it, or next to one)
            if any(j in taken for j in range(r - 1, r + w + 1)):
                continue
            taken.update(range(r, r + w))
            out.append(np.arange(r, r + w))
    return np.unique(np.concatenate(out)).astype(np.int64)


def _glitch_runs(x: np.ndarray, cand: np.ndarray, w: int, lim: float) -> np.ndarray:
    """Those of the candidate first indices ``cand`` whose ``w``-sample runs
    ``x[i:i + w]`` are glitches (the tests of :func:`find_glitches`; vectorised)."""
    if not len(cand):
        return cand
    a, c = x[cand - 1], x[cand + w]
    aa, cc = x[cand - 2], x[cand + w + 1]
    ks = np.arange(w)
    frac1 = (ks + 1) / (w + 1)
    frac2 = (ks + 2) / (w + 3)
    run = x[cand[:, None] + ks]
    d1 = run - (a[:, None] + frac1 * (c - a)[:, None])
    d2 = run - (aa[:, None] + frac2 * (cc - aa)[:, None])
    sign = np.sign(d1[:, :1])
    ok = (np.abs(d1) > lim).all(axis=1) & (np.sign(d1) == sign).all(axis=1)
    ok &= (np.sign(d2) == sign).all(axis=1)
    ok &= np.abs(c - a) < np.abs(d1).min(axis=1)
    ok &= (np.abs(d2) < 1.4 * np.abs(d1)).all(axis=1)
    if w >= 4:
        # over 4 samples and more (a high rate's 1 ms burst) the next chord out no longer
        # tells a smooth crest from a burst (a crest's ratio falls to ((w + 3) / (w + 1))^2,
        # 1.13 at 30 samples): a burst also jumps in and out, its steps at the edges more than
        # 3 x any step inside it, where a crest's edge steps are its steepest inside ones
        inner = np.abs(np.diff(run, axis=1)).max(axis=1)
        edges = np.minimum(np.abs(run[:, 0] - a), np.abs(c - run[:, -1]))
        ok &= edges > 3.0 * inner
    return cand[ok]


def patch_glitches(x: np.ndarray, idx: np.ndarray) -> None:
    """Replace, in place, each run of consecutive indices ``idx`` (sorted; from
    :func:`find_glitches`) by the straight line between the samples either side of it (one
    sample: their mean)."""
    if not len(idx):
        return
    first = np.concatenate(([True], np.diff(idx) != 1))
    starts = idx[first]
    lengths = np.diff(np.concatenate((np.flatnonzero(first), [len(idx)])))
    run = np.repeat(np.arange(len(starts)), lengths)
    before, after = x[starts - 1], x[starts + lengths]
    frac = (idx - starts[run] + 1) / (lengths[run] + 1)
    x[idx] = before[run] + frac * (after[run] - before[run])


__all__ = ["find_glitches", "patch_glitches"]
