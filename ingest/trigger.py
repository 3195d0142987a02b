"""The detection statistics of :mod:`ingest.events`: what turns a torque trace into candidates.

Vectorised numpy over the whole record (the per-event work is in :mod:`ingest.events` and
:mod:`ingest.transient_fit`):

* :func:`detrended_deviation`: a short moving average against a trailing straight-line
  baseline, extrapolated (slow drift and load ramps cancel; a step or an impact does not);
* :func:`robust_sigma`: the noise level as 1.4826 x the median absolute deviation (MAD);
* :func:`bridge_dropouts`: NaN runs bridged, for the statistic only, by a straight line
  between the medians of the samples on either side;
* :func:`hysteresis_runs`: runs above an "off" level that reach an "on" level, quiet spells
  shorter than ``hold`` not splitting a run;
* :func:`split_runs`: a run whose envelope rises again after its peak holds a second engagement;
* :func:`corner_residual`: a stretch less its best-fitting corner (a load ramp starting or
  stopping), which leaves an engagement but not a corner;
* :func:`sta_lta`: the short- to long-term mean-square ratio (ObsPy's classic STA/LTA idea,
  cumsum-based), with the long-term mean seeded before the record so that it works from the
  first sample.

Glitches are found in :mod:`ingest.glitches`, mains hum and other lines in :mod:`ingest.hum`.
"""

from __future__ import annotations

import warnings

import numpy as np

#: 1 / Phi^-1(3/4): MAD -> standard deviation for Gaussian noise.
MAD_TO_SIGMA = 1.482602218505602


def detrended_deviation(x: np.ndarray, m: int, b: int, g: int, block: int = 1 << 14, *,
                        ref: float = 0.0, early: int = 10) -> np.ndarray:
    """Centred ``m``-sample moving mean of ``x`` minus a trailing baseline: the straight line
    through the means of the two halves of ``[i - g - b, i - g)``, extrapolated to ``i``.

    One cumulative sum; then each output sample is a fixed combination of six of its entries,
    evaluated in blocks of ``block`` samples so that the temporaries stay in cache (the
    whole-array version spent most of its time moving memory). No rolling windows. Slow drift
    and slow ramps cancel to first order; a step or an impact does not.

    Near the start, where ``[i - g - b, i - g)`` is not all in the record yet, the baseline is
    the mean of all of ``[0, i - g)`` (a constant: too short a stretch for a slope), from
    ``i = g + early`` on; the first ``g + early`` samples are 0. (With them all 0 up to
    ``g + b``, an engagement in the first 0.21 s went unseen until the full baseline, which by
    then held the step: it was reported 80 ms late and 28 % small, unflagged.)

    ``ref`` (same unit as ``x``) is subtracted before the cumulative sum; the result does not
    depend on it but for rounding: the sum of a record at a large offset carries rounding
    errors of ``eps`` x its running total, which on a constant record of 1234.567 N·m made
    deviations of ~1e-13 that the noise-free record's zero spread turned into events. With
    ``ref`` at the record's typical level a constant record gives exactly 0
    (:func:`rounding_sigma` bounds what is left).
    """
    n = len(x)
    c0 = np.empty(n + 1)
    c0[0] = 0.0
    if ref:
        np.subtract(x, ref, out=c0[1:])
        np.cumsum(c0[1:], out=c0[1:])
    else:
        np.cumsum(x, out=c0[1:])
    h = b // 2
    b = 2 * h
    out = np.zeros(n)
    hm = m // 2
    # with k = i - g - b: older half sum c0[h + k] - c0[k], newer half c0[b + k] - c0[h + k];
    # the newer centre lies g + (h + 1) / 2 before i, the centres h apart, so the line at i is
    # newer / h + kappa / h^2 (newer - older)
    kappa = g + (h + 1) / 2.0
    c_new = 1.0 / h + kappa / (h * h)
    c_old = kappa / (h * h)
    lo_i, hi_i = g + b, n - m + hm + 1  # where the moving mean [i - hm, i - hm + m) exists
    for s in range(lo_i, hi_i, block):
        e = min(hi_i, s + block)
        k = s - g - b
        L = e - s
        seg = out[s:e]
        np.subtract(c0[s - hm + m:e - hm + m], c0[s - hm:e - hm], out=seg)
        seg *= 1.0 / m
        mid = c0[h + k:h + k + L]
        newer = c0[b + k:b + k + L] - mid
        older = mid - c0[k:k + L]
        newer *= c_new
        older *= c_old
        seg -= newer
        seg += older
    e_lo, e_hi = g + max(1, early), min(g + b, hi_i)
    if e_hi > e_lo:
        i = np.arange(e_lo, e_hi)
        out[e_lo:e_hi] = (c0[i - hm + m] - c0[i - hm]) / m - c0[i - g] / (i - g)
    return out


def deviation_gain(m: int, b: int, g: int) -> float:
    """RMS of :func:`detrended_deviation` per unit RMS of white noise in ``x``:
    ``sqrt(1/m + h (c_new^2 + c_old^2))``, the moving mean's share and the extrapolated line's
    (``h = b // 2`` samples per half, weights as in :func:`detrended_deviation`)."""
    h = b // 2
    kappa = g + (h + 1) / 2.0
    c_new = 1.0 / h + kappa / (h * h)
    c_old = kappa / (h * h)
    return float(np.sqrt(1.0 / m + h * (c_new ** 2 + c_old ** 2)))


def rounding_sigma(x: np.ndarray, ref: float) -> float:
    """Bound (same unit as ``x``) of the floating-point rounding in :func:`detrended_deviation`
    of ``x`` with ``ref`` subtracted: each output combines differences of cumulative sums whose
    terms are each rounded by at most ``eps`` x the running total, at most ``n`` x
    ``max |x - ref|``; 4 x ``eps`` x that total covers the combination's weights (at most
    about 3.2 for the default windows). A spread below this is rounding, not signal."""
    if len(x) == 0:
        return 0.0
    top = max(float(np.max(x)) - ref, ref - float(np.min(x)))
    return 4.0 * float(np.finfo(np.float64).eps) * len(x) * max(top, 0.0)


def resolution(d: np.ndarray, min_count: int = 20) -> float:
    """The reading's resolution ``q`` from differences ``d`` between consecutive samples: the
    smallest nonzero |difference| when at least ``min_count`` of them are nonzero and 90 % of
    those are whole multiples of it (within 1 %), else 0 (NaN ignored).

    A quantised reading (an ADC count, a rounded log) cannot show noise below about
    ``q / sqrt(12)``. The multiples test keeps a continuous reading (whose smallest difference
    is an accident of its noise) and a noise-free one (a model trace, a clean step: a few
    differences, which are signal) from being read as quantised.
    """
    a = np.abs(d[np.isfinite(d)])
    a = a[a > 0]
    if len(a) < min_count:
        return 0.0
    q = float(a.min())
    r = a / q
    if np.mean(np.abs(r - np.round(r)) < 0.01) < 0.9:
        return 0.0
    return q


def robust_sigma(x: np.ndarray, max_samples: int = 100_000) -> float:
    """1.4826 MAD of ``x`` (a strided subsample of at most ``max_samples`` for speed)."""
    step = max(1, len(x) // max_samples)
    sub = x[::step]
    sub = sub[np.isfinite(sub)]
    if len(sub) == 0:
        return float("nan")
    return float(MAD_TO_SIGMA * np.median(np.abs(sub - np.median(sub))))


def bridge_dropouts(x: np.ndarray, nan_idx: np.ndarray, k: int = 8) -> np.ndarray:
    """A copy of ``x`` with its NaN samples (``nan_idx``, sorted) replaced by a straight line,
    per run, from the median of the ``k`` samples before the run to the median of the ``k``
    after it (a run at either end of the record: the one side it has).

    For the detection statistic only (the measurement skips the NaN and flags the event). Why
    medians of ``k`` and not the last number: holding a single sample across a dropout turns
    that sample's noise (or an outlier) into a plateau as long as the dropout, which STA/LTA
    reads as an impact (a 32 ms run after a 3.5-sigma sample made a false event at 20 dB); the
    median of 8 is about 0.4 sigma off instead. A step inside the dropout is still a step.
    """
    n = len(x)
    out = x.copy()
    if not len(nan_idx):
        return out
    starts = nan_idx[np.concatenate(([True], np.diff(nan_idx) != 1))]
    ends = nan_idx[np.concatenate((np.diff(nan_idx) != 1, [True]))] + 1  # exclusive
    offs = np.arange(1, k + 1)
    with warnings.catch_warnings():  # all-NaN side (the record's edge): nanmedian warns, gives NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        before_i, after_i = starts[:, None] - offs, ends[:, None] + offs - 1
        before = np.where(before_i >= 0, x[np.clip(before_i, 0, n - 1)], np.nan)
        after = np.where(after_i < n, x[np.clip(after_i, 0, n - 1)], np.nan)
        lo, hi = np.nanmedian(before, axis=1), np.nanmedian(after, axis=1)
    lo = np.where(np.isnan(lo), hi, lo)
    hi = np.where(np.isnan(hi), lo, hi)
    run = np.repeat(np.arange(len(starts)), ends - starts)  # the run of each NaN sample
    frac = (nan_idx - starts[run] + 1) / (ends - starts + 1)[run]
    out[nan_idx] = lo[run] + frac * (hi[run] - lo[run])
    return out


def hysteresis_runs(stat: np.ndarray, on: float, off: float, hold: int):
    """Hysteresis on ``stat``: runs above ``off``, merged across quiet gaps shorter than ``hold``
    samples, kept when they reach ``on``.

    Returns starts, ends (exclusive) and, for each run, the first index where ``stat > on``.
    Vectorised over samples; the loop runs over candidate runs only.
    """
    n = len(stat)
    mask = stat > off
    idx = np.flatnonzero(mask[1:] != mask[:-1]) + 1
    if n and mask[0]:
        idx = np.concatenate(([0], idx))
    if n and mask[-1]:
        idx = np.concatenate((idx, [n]))
    starts, ends = idx[0::2], idx[1::2]
    if len(starts) == 0:
        return starts, ends, starts
    keep_gap = (starts[1:] - ends[:-1]) >= hold
    starts = starts[np.concatenate(([True], keep_gap))]
    ends = ends[np.concatenate((keep_gap, [True]))]
    first_on = np.array([s + int(np.argmax(stat[s:e] > on)) if stat[s:e].max() > on else -1
                         for s, e in zip(starts, ends)], dtype=np.int64)
    sel = first_on >= 0
    return starts[sel], ends[sel], first_on[sel]


def split_runs(adev: np.ndarray, starts, ends, first_on, *, on: float, width: int, factor: float,
               rise: int, lead: int):
    """Split hysteresis runs where a second engagement starts before the first has died out.

    After the largest ``adev`` (|detrended deviation|) of an event, its envelope (the trailing
    maximum over ``width`` samples, at least one period of the slowest 10 Hz mode) only decays. A
    sample that rises above ``factor`` x the lowest envelope seen since that peak, and above
    ``on``, starts a new event (``lead`` samples earlier: the statistic lags the onset). Loops
    over runs and over the events found in them; each step is vectorised.

    Returns the new ``starts`` and ``first_on`` (index of the first sample above ``on``).
    """
    from scipy.ndimage import maximum_filter1d

    width = max(3, width | 1)  # odd, so that the trailing window is exact
    out_s, out_f = [], []
    for s, e, f in zip(starts, ends, first_on):
        s, e, f = int(s), int(e), int(f)
        out_s.append(s)
        out_f.append(f)
        seg = adev[s:e]
        env = maximum_filter1d(seg, width, origin=(width - 1) // 2)  # max of [i - w + 1, i]
        i = s
        while True:
            a = i - s
            p = a + int(np.argmax(seg[a:min(len(seg), a + rise + 1)]))  # this event's peak
            if p + width >= len(seg):
                break
            low = np.minimum.accumulate(env[p + width:])
            trig = (seg[p + width:] > factor * low) & (seg[p + width:] > on)
            if not trig.any():
                break
            j = p + width + int(np.argmax(trig))
            i = s + j
            out_s.append(max(s + p + 1, i - lead))
            out_f.append(i)
    return np.asarray(out_s, dtype=np.int64), np.asarray(out_f, dtype=np.int64)


def _corner_shapes(u: np.ndarray, fs: float):
    """Unit changes of slope (1 per second, in the unit of ``x`` per s) at ``u = 0`` (``u`` in
    samples, one row per knot): sharp, rounded over 5-160 ms (the hinge averaged over a box
    of that width: a parabola across it), turning along a raised cosine over 10-160 ms, and
    behind a first-order lag of 5-80 ms (a load servo following its set-point)."""
    shapes = [np.maximum(u, 0.0) / fs]
    for width in (0.005, 0.01, 0.02, 0.04, 0.08, 0.16):
        w = width * fs
        q = np.clip(u + w / 2.0, 0.0, w)
        shapes.append(np.where(u > w / 2.0, u, q * q / (2.0 * w)) / fs)
    for width in (0.01, 0.02, 0.04, 0.08, 0.16):
        # the slope turning along a raised cosine over the width (a smooth set-point profile)
        w = width * fs
        v = np.clip(u / w + 0.5, 0.0, 1.0)
        shapes.append(np.where(u > w / 2.0, u, w * (v * v / 2.0 - (1.0 - np.cos(2.0 * np.pi * v))
                                                     / (4.0 * np.pi ** 2))) / fs)
    up = np.maximum(u, 0.0)
    for lag in (0.005, 0.01, 0.02, 0.04, 0.08):
        tau = lag * fs
        shapes.append((up - tau * -np.expm1(-up / tau)) / fs)
    return shapes


def corner_residual(y: np.ndarray, knot_lo: int, knot_hi: int, fs: float) -> np.ndarray:
    """``y`` (regularly sampled at ``fs``) less the least-squares continuous corner: a straight
    line whose slope changes once, at a sample ``knot_lo <= p < knot_hi`` (indices into
    ``y``), sharply, rounded or behind a lag (:func:`_corner_shapes`), whichever fits best
    (no knot, ``knot_hi <= knot_lo``: the straight line).

    A load ramp that starts or stops is such a corner; an engagement (a step to a new level
    ringing at 10-50 Hz) is not, and most of it is left in the residual. Linear least squares
    for every knot and shape: with the line's two columns projected out, the fit of a shape
    at knot ``p`` lowers the residual by ``(h_p . y)^2 / |h_p|^2``, and since every knot's
    column is the same function shifted, its products with ``y`` and the line are
    correlations (scipy's FFT convolution, all knots at once; 1.5 ms for a 0.6 s stretch).
    """
    from scipy.signal import fftconvolve

    n = len(y)
    i = np.arange(n, dtype=np.float64)
    line = np.linalg.qr(np.column_stack([np.ones(n), (i - i.mean()) / max(n, 1)]))[0]
    yp = y - line @ (line.T @ y)
    if knot_hi <= knot_lo:
        return yp  # no knot: the straight line's residual
    # the shape at knot p is phi(i - p) = phi_grid[i + d], d = knot_hi - 1 - p
    u = np.arange(n + knot_hi - knot_lo - 1, dtype=np.float64) - (knot_hi - 1)
    rows = np.vstack([yp, line.T])[:, ::-1]
    phis = np.vstack(_corner_shapes(u, fs))
    # (shape, [y, line 1, line 2], d): one FFT convolution for all
    prods = fftconvolve(phis[:, None, :], rows[None, :, :], mode="valid", axes=2)
    sq = np.concatenate((np.zeros((len(phis), 1)), np.cumsum(phis * phis, axis=1)), axis=1)
    whole = sq[:, n:] - sq[:, :-n]
    norm2 = whole - prods[:, 1] ** 2 - prods[:, 2] ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        # (a column that is all line, as before the stretch or ramping from its start, has no
        # part left beyond rounding)
        gain = np.where(norm2 > 1e-9 * whole, prods[:, 0] ** 2 / norm2, 0.0)
    k, d = np.unravel_index(int(np.argmax(gain)), gain.shape)
    best_gain, best = float(gain[k, d]), phis[k, d:d + n]
    if not best_gain > 0:
        return yp
    hp = best - line @ (line.T @ best)  # the winner's fit, exactly
    return yp - (hp @ yp) / (hp @ hp) * hp


def sta_lta(cf: np.ndarray, nsta: int, nlta: int, seed: float | None = None) -> np.ndarray:
    """Ratio of the short-term mean of ``cf`` over ``[i - nsta + 1, i]`` to the long-term mean over
    the ``nlta`` samples before that (ObsPy ``classic_sta_lta`` idea, delayed LTA). Vectorised.

    ``seed`` None: the first ``nsta + nlta`` samples get 0 (no full LTA window yet). ``seed``
    a number: the record is taken to be preceded by ``cf = seed`` (the expected value of ``cf``
    in noise), so that the ratio exists from the first sample and an engagement in the first
    ``nlta`` samples still triggers; as the record grows the seed's share of the LTA falls to 0.
    """
    n = len(cf)
    pad = 0 if seed is None else nsta + nlta
    c = np.empty(n + pad + 1)
    c[0] = 0.0
    if pad:
        c[1:pad + 1] = float(seed) * np.arange(1, pad + 1)
    np.cumsum(cf, out=c[pad + 1:])
    if pad:
        c[pad + 1:] += c[pad]
    out = np.zeros(n)
    first = max(0, nsta + nlta - 1 - pad)
    i = np.arange(first, n) + pad
    sta = (c[i + 1] - c[i + 1 - nsta]) / nsta
    lta = (c[i + 1 - nsta] - c[i + 1 - nsta - nlta]) / nlta
    with np.errstate(divide="ignore", invalid="ignore"):
        out[first:] = np.where(lta > 0, sta / lta, 0.0)
    return out


__all__ = ["MAD_TO_SIGMA", "bridge_dropouts", "corner_residual", "detrended_deviation",
           "deviation_gain", "hysteresis_runs", "resolution", "robust_sigma", "rounding_sigma",
           "split_runs", "sta_lta"]
