"""Glitches in a torque record: single bad samples and short bursts, found and bridged.

Used by :mod:`ingest.events` (step 1 of its detection): a glitch is never a peak and never an
event. :func:`find_glitches` finds runs of 1 to ``width`` samples that leave the reading and
come back (a median-of-3 test with curvature and isolation checks; longer runs against the
chord of their neighbours), unless the samples on either side follow a pattern that continues
through them and the reading around rings in the high band (a mode sampled coarsely), and runs
that the patterns on both sides place elsewhere; :func:`patch_glitches` bridges them by a
straight line, or by that pattern's continuation where the samples either side follow one.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage, signal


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

    A single sample or a run is also a glitch when the samples on both sides of it follow
    patterns that agree on where it should be, and it is ``k`` sigma from both
    (:func:`_leaves_pattern`): on a coarsely sampled mode the chord tests miss glitches
    smaller than about twice it. Runs are judged with the glitches found so far bridged.

    Neither is a glitch when the samples on one side of it follow a pattern that continues
    through it (:func:`_continues_pattern`) and the reading around it, the run bridged, rings
    above the noise in the band where such a pattern lives (:func:`_rings_coarsely`): a mode
    of a few samples a period (170-460 Hz at 1 kHz, a stiff bench) passes the tests above, its
    half-periods taken for bursts, and was removed (a 180 Hz engagement measured 17.7 of its
    20 N·m, flagged glitch_removed; ``tests/test_glitches.py``); on a 10-50 Hz engagement the
    pattern alone kept about a tenth of the real glitches of 8-10 sigma.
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
    single = stepped = cand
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
        single = single[~_continues_pattern(x, single, 1, lim, sigma)]
        # on a mode of a few samples a period the chord tests miss glitches smaller than about
        # twice it (one on a flank can land next to its neighbour's value); the pattern on both
        # sides, where it continues through, sees them
        other = np.setdiff1d(stepped, single, assume_unique=True)
        single = np.union1d(single, other[_leaves_pattern(x, other, lim)])
    if width < 2:
        return single
    out = [single]
    taken = set(int(i) for i in single)
    # the runs' patterns are judged with the glitches found so far bridged (a glitch in a
    # side's samples made it no pattern, and a crest next to it went as a burst)
    bridged = (single, _bridge_values(x, single, lim))
    steps = np.concatenate(big) if big else np.zeros(0, dtype=np.int64)  # j: x[j + 1] - x[j]
    for w in range(2, width + 1):
        # into x[i] is step i - 1, out of x[i + w - 1] step i + w - 1
        cand = np.intersect1d(steps + 1, steps - w + 1, assume_unique=True)
        cand = cand[(cand >= 2) & (cand + w + 1 < n)]
        runs = _glitch_runs(x, cand, w, lim, sigma, bridged)
        rest = np.setdiff1d(cand, runs, assume_unique=True)
        # leaving and coming back: steps in and out of opposite signs (the flanks of a smooth
        # curve, every sample of a record ringing at 25 Hz, step one way)
        rest = rest[(x[rest] - x[rest - 1]) * (x[rest + w] - x[rest + w - 1]) < 0]
        runs = np.union1d(runs, rest[_leaves_pattern(x, rest, lim, w, bridged)])
        if len(runs) > 1:
            # once more with this width's runs bridged too: a crest whose side held a burst
            # of the same width is judged on the ringing alone
            found = np.unique(np.concatenate(out + [(runs[:, None] + np.arange(w)).ravel()]))
            again = (found, _bridge_values(x, found, lim))
            runs = runs[~_continues_pattern(x, runs, w, lim, sigma, again)]
        for r in runs:
            # not touching a glitch already found (a sample of it, or next to one)
            if any(j in taken for j in range(r - 1, r + w + 1)):
                continue
            taken.update(range(r, r + w))
            out.append(np.arange(r, r + w))
        if len(out) > 1:
            found = np.unique(np.concatenate(out))
            bridged = (found, _bridge_values(x, found, lim))
    return np.unique(np.concatenate(out)).astype(np.int64)


def _glitch_runs(x: np.ndarray, cand: np.ndarray, w: int, lim: float, sigma: float,
                 bridged=None) -> np.ndarray:
    """Those of the candidate first indices ``cand`` whose ``w``-sample runs
    ``x[i:i + w]`` are glitches (the tests of :func:`find_glitches`; vectorised).
    ``bridged``: (indices, values) of glitches already found, replaced in the patterns."""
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
    cand = cand[ok]
    return cand[~_continues_pattern(x, cand, w, lim, sigma, bridged)]


#: samples on each side of a candidate run that :func:`_continues_pattern` fits (12: two
#: periods of a 180 Hz mode at 1 kHz, ten equations for the four unknowns)
PATTERN_SAMPLES = 12
#: a side's fit is a pattern when its rms residual is under this fraction of the glitch
#: threshold, 6 sigma at 8 (the recurrence's own noise is sigma sqrt(1 + p^2 + q^2), up to
#: 2.45 sigma, and over 10 equations its rms reaches 2.5 times that: 4 sigma cut some short)
PATTERN_FIT_RMS = 0.75
#: and it explains the run when every sample is within the glitch threshold of its prediction,
#: or this many of the fit's rms residuals where that is more (near Nyquist the prediction,
#: carried through the run, has about twice the noise of a chord)
PATTERN_TOLERANCE = 3.0


def _continues_pattern(x: np.ndarray, cand: np.ndarray, w: int, lim: float, sigma: float,
                       bridged=None) -> np.ndarray:
    """For each candidate run ``x[i:i + w]`` (``i`` in ``cand``), whether the samples on one
    side of it follow a pattern that continues through it: a sampled oscillation, not a
    glitch.

    A damped sinusoid on a level and a ramp, sampled at any rate above twice its frequency,
    obeys ``x[j] = p x[j-1] + q x[j-2] + c + d j`` exactly (``p = 2 r cos(wT)``, ``q = -r^2``);
    one oscillation, however few samples a period (near Nyquist too), is predicted from its own
    past, where the chord of the neighbours (the tests of :func:`find_glitches`) only holds
    for curves that are smooth over the run. The recurrence is fitted to each side of the run
    (:func:`_pattern_predictions`). A side explains the run when its fit is at the noise (rms
    residual under :data:`PATTERN_FIT_RMS` of ``lim``: 6 sigma at 8 sigma; a step or another
    glitch in it is not a pattern) and every sample of the run is within ``lim`` of its
    prediction (or :data:`PATTERN_TOLERANCE` rms residuals): a glitch is ``lim`` away from
    where the reading should be by every credible account of where that is. A glitch on a
    ringing engagement is ``lim`` from the ringing's continuation, and stays a glitch. A run
    is explained only where the reading around it rings in the high band
    (:func:`_rings_coarsely`): a near-straight side is fitted too, and its continuation passes
    within ``lim`` of glitches near the threshold.

    What it cannot tell: equal spikes every second or third sample are a level plus a line at
    half or a third of the rate, sample for sample; they are taken for one.
    """
    explained = np.zeros(len(cand), dtype=bool)
    for pred, rms, _ in _pattern_predictions(x, cand, w, bridged):
        with np.errstate(invalid="ignore"):  # NaN: no such side (the record's end)
            worst = np.abs(x[cand[:, None] + np.arange(w)] - pred).max(axis=1)
            explained |= ((rms < PATTERN_FIT_RMS * lim)
                          & (worst < np.maximum(lim, PATTERN_TOLERANCE * rms)))
    at = np.flatnonzero(explained)
    explained[at] = _rings_coarsely(x, cand[at], w, sigma, bridged)
    return explained


#: the high band in which a coarsely sampled mode rings: a zero-phase FIR high-pass at 0.11 of
#: the rate (Kaiser window, 41 taps: Fig. 12's modes, up to 0.05 of the rate at 1 kHz, at
#: -61 dB and less; 0.15 of the rate and up, the modes whose crests pass the chord tests, within
#: 0.1 dB)
HIGH_BAND = signal.firwin(41, 0.11, window=("kaiser", signal.kaiser_beta(60.0)),
                          pass_zero=False, fs=1.0)
#: samples each side of a run over which :func:`_rings_coarsely` takes the high band's power
#: (about 9 periods of a 180 Hz mode at 1 kHz)
RINGING_SAMPLES = 24
#: a run rings when the high band's rms there (the run bridged) exceeds this many times what
#: white noise of ``sigma`` gives (0.87 sigma): measured 0.8-1.33 times around glitches of
#: 8-12 sigma on 10-50 Hz engagements at 20-30 dB, 2.4 times and more around the crests the
#: pattern keeps of modes at 100-480 Hz (0.02-0.5 N·m of noise on 20 N·m); 1.8 about halfway
RINGING_FACTOR = 1.8


def _rings_coarsely(x: np.ndarray, cand: np.ndarray, w: int, sigma: float,
                    bridged=None) -> np.ndarray:
    """For each run ``x[i:i + w]`` (``i`` in ``cand``), whether the reading around it rings in
    the high band (:data:`HIGH_BAND`) above the noise, with the run bridged by its chord:
    whether a coarsely sampled mode is there for :func:`_continues_pattern` to follow.

    A mode of a few samples a period rings for many periods, and its energy stays in the high
    band with a crest bridged; around a glitch on a 10-50 Hz engagement the high band holds only
    the noise once the glitch is bridged. Needed since a 12-sample side of such an engagement is
    a near-straight arc that the recurrence fits with 2-4 sigma of scatter of its own, and its
    continuation came within the threshold of real glitches of 8-12 sigma (a tenth of them
    kept), where its frequency, undetermined on that arc, cannot tell a slow curve from a
    coarse mode. Where the record ends too near, the reading that is there (under
    :data:`RINGING_SAMPLES` outputs of the band: ringing, as the pattern says)."""
    if not len(cand):
        return np.zeros(0, dtype=bool)
    n = len(x)
    half, span = len(HIGH_BAND) // 2, RINGING_SAMPLES
    offsets = np.arange(-span - half, w + span + half)
    out = np.empty(len(cand), dtype=bool)
    for lo in range(0, len(cand), 1 << 12):
        at = cand[lo:lo + (1 << 12)]
        idx = at[:, None] + offsets
        inside = (idx >= 0) & (idx < n)
        idx = np.clip(idx, 0, n - 1)
        seg = _with_bridged(x[idx].astype(np.float64), idx, bridged)
        before, after = x[at - 1], x[at + w]
        seg[:, span + half:span + half + w] = (
            before[:, None] + (np.arange(1, w + 1) / (w + 1)) * (after - before)[:, None])
        seg[~inside] = np.nan  # NaN in every output it reaches, left out below
        band = ndimage.correlate1d(seg, HIGH_BAND, axis=1, mode="nearest")[:, half:-half]
        valid = np.isfinite(band)
        count = valid.sum(axis=1)
        mean_square = np.square(np.where(valid, band, 0.0)).sum(axis=1) / np.maximum(count, 1)
        rings = mean_square > (RINGING_FACTOR * sigma) ** 2 * (HIGH_BAND ** 2).sum()
        # under a side's worth of band left by the record's end: too little to tell, the
        # pattern's word stands
        out[lo:lo + len(at)] = rings | (count < span)
    return out


def _leaves_pattern(x: np.ndarray, cand: np.ndarray, lim: float, w: int = 1,
                    bridged=None) -> np.ndarray:
    """For each run ``x[i:i + w]`` (``i`` in ``cand``), whether the samples on both sides of
    it follow a pattern (:func:`_continues_pattern`), the two patterns agree on where it
    should be, and every sample of it is more than ``lim`` (and :data:`PATTERN_TOLERANCE` rms
    residuals) from both, on one side: a glitch on a ringing the chord tests cannot judge.
    One side alone is not enough: the first sample of an engagement with a jump departs from
    the flat pre level before it."""
    (before, rms_b, edge_b), (after, rms_a, edge_a) = _pattern_predictions(x, cand, w, bridged)
    run = x[cand[:, None] + np.arange(w)]
    with np.errstate(invalid="ignore"):  # NaN, inf: no such side (the record's end)
        tol = np.maximum(lim, PATTERN_TOLERANCE * np.maximum(rms_b, rms_a))[:, None]
        both = (rms_b < PATTERN_FIT_RMS * lim) & (rms_a < PATTERN_FIT_RMS * lim)
        # each prediction starts from the sample next to the run: on the pattern too (else
        # the first sample of a longer burst is taken for a shorter one)
        both &= (edge_b < lim) & (edge_a < lim) & (np.abs(before - after) < tol).all(axis=1)
        dev_b, dev_a = run - before, run - after
        sign = np.sign(dev_b[:, :1])
        return (both & (np.abs(dev_b) > tol).all(axis=1) & (np.abs(dev_a) > tol).all(axis=1)
                & (np.sign(dev_b) == sign).all(axis=1) & (np.sign(dev_a) == sign).all(axis=1))


def _pattern_predictions(x: np.ndarray, cand: np.ndarray, w: int, bridged=None):
    """The recurrence of :func:`_continues_pattern` fitted by least squares to the
    :data:`PATTERN_SAMPLES` samples before each run ``x[i:i + w]`` and, run backwards, to
    those after it (each side alone: at an engagement's onset the samples before are the
    flat pre level, a pattern that does not continue), and carried through the run.

    Two triples (before, after): the predicted run ``(len(cand), w)``, in the run's order,
    the fit's rms residual and its residual at the sample next to the run ``(len(cand),)``;
    NaN and inf where the record ends first.
    ``bridged``: (sorted indices, values) replacing samples of ``x`` in the sides.
    """
    K = PATTERN_SAMPLES
    m, n = len(cand), len(x)
    out = []
    for side in ("before", "after"):
        pred = np.full((m, w), np.nan)
        rms = np.full(m, np.inf)
        edge = np.full(m, np.inf)
        if side == "before":
            have = np.flatnonzero(cand - K >= 0)
        else:
            have = np.flatnonzero(cand + w + K <= n)
        # in chunks: a record ringing at 300 Hz throughout has a candidate every few samples
        for lo in range(0, len(have), 1 << 14):
            at = have[lo:lo + (1 << 14)]
            if side == "before":
                idx = (cand[at] - K)[:, None] + np.arange(K)  # oldest first, x[i - 1] last
            else:
                idx = (cand[at] + w + K - 1)[:, None] - np.arange(K)  # x[i + w] last
            win = _with_bridged(x[idx], idx, bridged)
            level = win.mean(axis=1, keepdims=True)  # centred: the normal equations keep
            win = win - level                          # their precision on a large level
            j = np.arange(2, K, dtype=np.float64) - K / 2.0
            design = np.stack(np.broadcast_arrays(win[:, 1:-1], win[:, :-2], 1.0, j), axis=-1)
            target = win[:, 2:]
            design_t = design.transpose(0, 2, 1)
            normal = design_t @ design
            # a ridge of 1e-9 of the trace: a reading without an oscillation (a constant, a
            # ramp) leaves the recurrence undetermined, and any solution predicts it
            normal += (1e-9 * np.trace(normal, axis1=1, axis2=2) + 1e-300)[:, None, None] \
                * np.eye(4)
            coef = np.linalg.solve(normal, design_t @ target[..., None])
            resid = target - (design @ coef)[..., 0]
            edge[at] = np.abs(resid[:, -1])
            rms[at] = np.sqrt((resid ** 2).sum(axis=1) / (K - 2 - 4))
            p, q, c, d = (coef[:, k, 0] for k in range(4))
            prev, prev2 = win[:, -1], win[:, -2]
            ahead = np.empty((len(win), w))
            for k in range(w):
                ahead[:, k] = p * prev + q * prev2 + c + d * (K / 2.0 + k)
                prev2, prev = prev, ahead[:, k]
            ahead += level
            pred[at] = ahead if side == "before" else ahead[:, ::-1]
        out.append((pred, rms, edge))
    return out


def patch_glitches(x: np.ndarray, idx: np.ndarray, lim: float | None = None) -> None:
    """Replace, in place, each run of consecutive indices ``idx`` (sorted; from
    :func:`find_glitches`) by the straight line between the samples either side of it (one
    sample: their mean), or, given ``lim`` (the threshold of :func:`find_glitches`, N·m), by
    the continuation of the pattern the samples either side follow where one does (the mean
    of both sides' predictions where both do; :func:`_pattern_predictions`, credible as in
    :func:`_continues_pattern`): on a mode of a few samples a period the line cuts the crest
    the glitch sat on (a 30 N·m glitch on the peak of a 180 Hz engagement left 12.3 of its
    20 N·m)."""
    if len(idx):
        x[idx] = _bridge_values(x, idx, lim)


def _with_bridged(values: np.ndarray, idx: np.ndarray, bridged) -> np.ndarray:
    """``values`` (the samples ``x[idx]``, a copy) with those at the glitches already found
    replaced by their bridge: ``bridged`` is (sorted indices, values), or None."""
    if bridged is not None and len(bridged[0]):
        at_glitch = np.minimum(np.searchsorted(bridged[0], idx), len(bridged[0]) - 1)
        hit = bridged[0][at_glitch] == idx
        values[hit] = bridged[1][at_glitch[hit]]
    return values


def _bridge_values(x: np.ndarray, idx: np.ndarray, lim: float | None) -> np.ndarray:
    """The values :func:`patch_glitches` puts at ``idx``."""
    if not len(idx):
        return np.zeros(0)
    first = np.concatenate(([True], np.diff(idx) != 1))
    starts = idx[first]
    lengths = np.diff(np.concatenate((np.flatnonzero(first), [len(idx)])))
    run = np.repeat(np.arange(len(starts)), lengths)
    before, after = x[starts - 1], x[starts + lengths]
    frac = (idx - starts[run] + 1) / (lengths[run] + 1)
    fill = before[run] + frac * (after[run] - before[run])
    if lim is not None:
        # every prediction from the unpatched record (a glitch in a side's samples makes
        # that side's fit no pattern)
        for w in np.unique(lengths):
            which = np.flatnonzero(lengths == w)
            total = np.zeros((len(which), w))
            count = np.zeros(len(which))
            for pred, rms, _ in _pattern_predictions(x, starts[which], int(w)):
                ok = rms < PATTERN_FIT_RMS * lim
                total[ok] += pred[ok]
                count += ok
            use = count > 0
            at = (np.flatnonzero(first)[which[use]][:, None] + np.arange(w)).ravel()
            fill[at] = (total[use] / count[use, None]).ravel()
    return fill


__all__ = ["find_glitches", "patch_glitches"]
