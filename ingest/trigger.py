"""The detection statistics of :mod:`ingest.events`: what turns a torque trace into candidates.

Vectorised numpy over the whole record (the per-event work is in :mod:`ingest.events` and
:mod:`ingest.transient_fit`):

* :func:`detrended_deviation`: a short moving average against a trailing straight-line
  baseline, extrapolated (slow drift and load ramps cancel; a step or an impact does not);
* :func:`robust_sigma`: the noise level as 1.4826 x the median absolute deviation (MAD);
* :func:`bridge_dropouts`: NaN runs bridged, for the statistic only, by a straight line
  between the medians of the samples on either side;
* :func:`find_glitches`: glitches of one sample (median-of-3 test, curvature, isolation) and
  bursts of two or three (chord, curvature, isolation); :func:`patch_glitches` bridges them;
* :func:`mains_hum`, :func:`stationary_lines` and :func:`hum_estimate`: mains hum (50 / 60
  Hz and harmonics) and other stationary lines found from the median of segment spectra, and
  estimated (by demodulation) to be taken out of the statistic and the measurement;
* :func:`hysteresis_runs`: runs above an "off" level that reach an "on" level, quiet spells
  shorter than ``hold`` not splitting a run;
* :func:`split_runs`: a run whose envelope rises again after its peak holds a second engagement;
* :func:`sta_lta`: the short- to long-term mean-square ratio (ObsPy's classic STA/LTA idea,
  cumsum-based), with the long-term mean seeded before the record so that it works from the
  first sample.
"""

from __future__ import annotations

import math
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


#: Mains frequencies (Hz) whose hum, and its 2nd and 3rd harmonics, :func:`mains_hum` looks for.
MAINS = (50.0, 60.0)


def _median_spectrum(x: np.ndarray, fs: float, seg: int, max_segments: int):
    """(frequencies, amplitudes, segments): the median over up to ``max_segments`` consecutive
    segments of ``seg`` samples of their flat-top amplitude spectra, less their means (a line
    of amplitude A reads A wherever it falls between bins); None if ``x`` is not finite."""
    from scipy import signal

    used = x[:seg * min(max_segments, len(x) // seg)]
    if not np.isfinite(used).all():
        return None
    blocks = used.reshape(-1, seg)
    window = signal.get_window("flattop", seg)
    spectra = np.abs(np.fft.rfft((blocks - blocks.mean(axis=1, keepdims=True)) * window,
                                 axis=1))
    return (np.fft.rfftfreq(seg, 1.0 / fs), np.median(spectra, axis=0) * (2.0 / window.sum()),
            len(blocks))


def mains_hum(x: np.ndarray, fs: float, floor: float, max_segments: int = 8):
    """The mains-hum lines of ``x`` (sampled at ``fs`` Hz) of amplitude above ``floor``:
    a list of (frequency Hz, amplitude), strongest first, at 50 or 60 Hz and their 2nd and 3rd
    harmonics below 0.45 ``fs``.

    Amplitudes from flat-top periodograms of up to ``max_segments`` consecutive segments of
    ``min(4 s, n / 3)`` (at least 1 s: the 50 and 60 Hz lines apart), less their means, and
    their median over the segments: a line runs through every segment, an engagement's
    oscillation (10-50 Hz, ~0.15 s) through one or two, which the median ignores. The flat-top
    window reads a line's amplitude within a fraction of a per cent wherever it falls between
    bins; each line is the largest bin within 1 Hz x its harmonic number of the nominal
    frequency (the mains frequency wanders by well under 1 %). Records too short for three 1 s
    segments give none.
    """
    seg = int(min(4.0 * fs, len(x) // 3))
    if seg < fs:
        return []
    spectrum = _median_spectrum(x, fs, seg, max_segments)
    if spectrum is None:
        return []
    f, amp, _ = spectrum
    lines = []
    for mains in MAINS:
        for k in (1, 2, 3):
            near = np.flatnonzero(np.abs(f - k * mains) <= 1.0 * k)
            if k * mains >= 0.45 * fs or len(near) == 0:
                continue
            i = int(near[np.argmax(amp[near])])
            if amp[i] > floor:
                lines.append((float(f[i]), float(amp[i])))
    return sorted(lines, key=lambda line: -line[1])


def stationary_lines(x: np.ndarray, fs: float, floor: float, known=(), max_segments: int = 8,
                     f_lo: float = 1.0, f_hi: float = 250.0):
    """Other lines than the mains' (a driven shaft's once-per-revolution ripple, 16.7 Hz at
    1000 r/min; a test rig's load oscillating): the (frequency Hz, amplitude) of every narrow
    peak of the median of eight 4 s segments' flat-top spectra (as :func:`mains_hum`) between
    ``f_lo`` and ``min(f_hi, 0.45 fs)`` of amplitude above ``floor``, not within 2 Hz of a
    frequency of ``known``, strongest first. Narrow: the largest bin within +-5 bins (the
    window's main lobe), and more than 5 x the median of the bins 10-30 bins away either side
    (an engagement's decaying oscillation, ~5 Hz wide, stays under that even where it is in
    most segments). Only records of at least five 4 s segments (20 s): a shorter record's few,
    short segments cannot tell an engagement from a line.
    """
    seg = int(round(4.0 * fs))
    if len(x) < 5 * seg:
        return []
    spectrum = _median_spectrum(x, fs, seg, max_segments)
    if spectrum is None:
        return []
    f, amp, _ = spectrum
    top = min(f_hi, 0.45 * fs)
    lines = []
    for i in np.flatnonzero((f >= f_lo) & (f <= top) & (amp > floor)):
        if amp[i] < amp[max(0, i - 5):i + 6].max():
            continue
        around = np.concatenate((amp[max(0, i - 30):max(0, i - 10)], amp[i + 11:i + 31]))
        if len(around) and amp[i] > 5.0 * np.median(around) and \
                all(abs(f[i] - k) > 2.0 for k in known):
            lines.append((float(f[i]), float(amp[i])))
    return sorted(lines, key=lambda line: -line[1])


#: Samples per block of :func:`hum_estimate` (each computed with a margin either side): its
#: arrays, about ten complex or integer ones per sample, then take ~45 MB whatever the record's
#: length; over a whole hour at 1 kHz they took 580 MB, at 10 kHz about 6 GB.
HUM_BLOCK = 1 << 18


def hum_estimate(x: np.ndarray, fs: float, freqs, weight: np.ndarray | None = None,
                 span: float = 1.0, time: np.ndarray | None = None) -> np.ndarray:
    """The hum of ``x`` at the lines ``freqs``, block by block (:data:`HUM_BLOCK` samples),
    each block estimated with ``4 span`` seconds of the record either side, which hold every
    average and the interpolation across a left-out engagement that reach into it; each block
    refines the line's frequency on its own (a mains frequency that wanders is followed).
    See :func:`_hum_estimate_whole` for the estimate itself; a record of up to a block and
    its margins is estimated whole, as one block.
    """
    n = len(x)
    margin = int(math.ceil(4.0 * span * fs))
    if n <= HUM_BLOCK + 2 * margin:
        return _hum_estimate_whole(x, fs, freqs, weight, span, time)
    out = np.empty(n)
    for start in range(0, n, HUM_BLOCK):
        stop = min(n, start + HUM_BLOCK)
        a, b = max(0, start - margin), min(n, stop + margin)
        part = _hum_estimate_whole(x[a:b], fs, freqs, None if weight is None else weight[a:b],
                                   span, None if time is None else time[a:b])
        out[start:stop] = part[start - a:stop - a]
    return out


def _hum_estimate_whole(x: np.ndarray, fs: float, freqs, weight: np.ndarray | None = None,
                        span: float = 1.0, time: np.ndarray | None = None) -> np.ndarray:
    """The hum of ``x`` at the lines ``freqs`` (Hz, from :func:`mains_hum` or
    :func:`stationary_lines`), as an array to subtract: each line demodulated
    (``x exp(-i 2 pi f t)``), averaged over a centred
    window of the whole number of its periods nearest ``span`` seconds (cut at the record's
    ends: no filter ringing there, where a notch filter's made events), and modulated back.

    A line off its nominal frequency by ``d`` Hz rotates in the demodulated signal and the
    average keeps ``sinc(d span)`` of it: the frequency read from the spectrum's bins (+-0.5
    Hz on a 3 s record) is refined from the average's phase slope and the line demodulated
    again. Everything but the line averages out: a step of the load leaks ``1 / (pi f span)``
    of it (1/157 at 50 Hz), an engagement's oscillation at the line's frequency about its
    decay time over ``span`` of it. ``weight`` (0-1 per sample; None: all 1) leaves samples
    out of the averages, e.g. engagements, the hum across them interpolated from either side.
    ``time`` (s; None: ``fs``'s regular grid) is when each sample was taken: the hum's phase
    runs with time, not with the sample count, which a gap in the time axis (samples lost)
    moves away from it (a 33 ms gap shifted 60 Hz hum by a fifth of a period, and the
    estimate around it subtracted a hum of the wrong phase).
    """
    n = len(x)
    t = np.arange(n) / fs if time is None else np.asarray(time, dtype=np.float64) - time[0]
    hum = np.zeros(n)
    w = np.ones(n) if weight is None else np.asarray(weight, dtype=np.float64)
    cw = np.concatenate(([0.0], np.cumsum(w)))
    cx = np.concatenate(([0.0], np.cumsum(x)))
    for f0 in freqs:
        f = float(f0)
        # less its mean over one period of the line (which the mean does not hold): the load's
        # level and its steps, which leaked into averages over part of a window (at the edges
        # of a stretch left out) as much as their own size
        period = max(1, int(round(fs / f)))
        a = np.clip(np.arange(n) - period // 2, 0, n - period)
        level_free = x - (cx[a + period] - cx[a]) / period
        # demodulate at the bin's frequency, refine it from the phase slope, demodulate again
        # (twice at most); modulated back at the frequency of the last demodulation
        for attempt in range(3):
            # samples, half the window: a whole number of periods, one at least (a line
            # under 1 Hz got a window of 3 samples, i.e. the signal itself)
            half = max(1, int(round(0.5 * span * f))) * fs / f
            lo = np.clip(np.arange(n) - int(round(half)), 0, n)
            hi = np.clip(np.arange(n) + int(round(half)) + 1, 0, n)
            z = (level_free * w) * np.exp(-2j * np.pi * f * t)
            cz = np.concatenate(([0.0], np.cumsum(z)))
            # windows at least half of whose samples are left in
            have = (cw[hi] - cw[lo]) >= 0.5 * (2 * int(round(half)) + 1)
            mean = np.zeros(n, dtype=np.complex128)
            if not have.any():  # no window to tell this line by: none subtracted
                break
            mean[have] = (cz[hi] - cz[lo])[have] / (cw[hi] - cw[lo])[have]
            if not have.all():  # across stretches left out: interpolated from either side
                i_have = np.flatnonzero(have)
                i_not = np.flatnonzero(~have)
                mean[i_not] = (np.interp(i_not, i_have, mean.real[i_have])
                               + 1j * np.interp(i_not, i_have, mean.imag[i_have]))
            # the phase slope over the middle of the record: the line's frequency offset
            step = max(1, int(round(half)) // 2)
            idx = np.arange(int(half), n - int(half), step)
            idx = idx[have[idx]]  # not the stretches interpolated across
            if attempt == 2 or len(idx) < 3:
                break
            phase = np.unwrap(np.angle(mean[idx]))
            offset = np.polyfit(t[idx], phase, 1)[0] / (2.0 * np.pi)
            if abs(offset) < 1e-3:
                break
            f += offset
        hum += 2.0 * np.real(mean * np.exp(2j * np.pi * f * t))  # f: that of `mean`
    return hum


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


__all__ = ["MAD_TO_SIGMA", "bridge_dropouts", "detrended_deviation", "deviation_gain",
           "find_glitches", "hysteresis_runs", "patch_glitches", "resolution", "robust_sigma",
           "rounding_sigma", "split_runs", "sta_lta"]
