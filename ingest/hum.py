"""Mains hum and other stationary lines in a torque record: found, and estimated to be taken out.

Used by :mod:`ingest.events` (step 2b of its detection):

* :func:`mains_hum`: lines at 50 / 60 Hz and their 2nd and 3rd harmonics, from the median of
  up to eight segments' flat-top spectra (an engagement lies in one segment, the hum in all);
* :func:`stationary_lines`: every other narrow peak of that median spectrum between 1 and 250 Hz
  (a shaft's once-per-revolution ripple, a swinging load), in records of 20 s or more;
* :func:`hum_estimate`: the lines' waveform by demodulation (each line's complex amplitude
  averaged over whole periods, its frequency refined from the average's phase slope), block by
  block in bounded memory (two threads), optionally with the engagements left out
  (``weight``).

Why it matters, and the limits: docs/detection-accuracy.md, "Mains hum".
"""

from __future__ import annotations

import concurrent.futures
import math

import numpy as np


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
#: work arrays, fourteen float64 per sample, then take ~30 MB per thread
#: (:data:`HUM_THREADS`) whatever the record's length, besides the estimate returned; over a
#: whole hour at 1 kHz they took 580 MB, at 10 kHz about 6 GB.
HUM_BLOCK = 1 << 18

#: Largest phase error (rad) the demodulating phasors may make where they are built from a
#: regular grid ``k step`` instead of from each sample's time: ``2 pi f`` times the time axis's
#: largest departure from the grid. An hour's float64 axis at 1 kHz departs from it by ~1e-12
#: s (1e-9 rad at 250 Hz); a jittered or gapped axis by far more, and keeps ``exp`` of each
#: sample's time.
PHASE_TOLERANCE = 1e-8

#: Phasors on a regular grid: a table of this many steps, times one phasor per this many steps
_PHASOR_TABLE = 4096

#: Threads :func:`hum_estimate` shares a record's blocks between, each with its own work
#: arrays (the result does not depend on it)
HUM_THREADS = 2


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

    def blocks(starts):  # in a thread of its own, with its own work arrays
        work = _Work(HUM_BLOCK + 2 * margin)
        for start in starts:
            stop = min(n, start + HUM_BLOCK)
            a, b = max(0, start - margin), min(n, stop + margin)
            part = _hum_estimate_whole(x[a:b], fs, freqs,
                                       None if weight is None else weight[a:b], span,
                                       None if time is None else time[a:b], work)
            out[start:stop] = part[start - a:stop - a]

    # the blocks are independent (numpy lets go of the interpreter in its loops): every other
    # one in a second thread, as the MCAP reader decompresses in two
    starts = list(range(0, n, HUM_BLOCK))
    with concurrent.futures.ThreadPoolExecutor(HUM_THREADS) as pool:
        for done in [pool.submit(blocks, starts[k::HUM_THREADS]) for k in range(HUM_THREADS)]:
            done.result()
    return out


class _Work:
    """The work arrays of :func:`_hum_estimate_whole` for blocks of up to ``size`` samples,
    made once for all the blocks of a record: fresh memory costs a page fault per 4 kB on its
    first touch, which for arrays made anew per line and block took as long as the arithmetic
    on them."""

    def __init__(self, size: int):
        self.size = size
        self.count = np.arange(size + 1, dtype=np.float64)  # 0, 1, ..., size
        self.real = np.empty((5, size + 1))
        self.have = np.empty(size, dtype=bool)
        rows = -(-(size + 1) // _PHASOR_TABLE)
        self.phasor = np.empty(rows * _PHASOR_TABLE, dtype=np.complex128)
        self.complex = np.empty((3, size + 1), dtype=np.complex128)

    def arrays(self, n: int):
        """(count, t, level_free, scratch, hum, weights, have, phasor, z, cz, sums) for a
        block of ``n``; ``sums``: room for the prefix sums of the samples and the weights."""
        if n > self.size:
            raise ValueError(f"block of {n} samples in work arrays for {self.size}")
        r, c = self.real, self.complex
        return (self.count[:n + 1], r[0, :n], r[1, :n], r[2, :n], r[3, :n], r[4, :n],
                self.have[:n], self.phasor, c[0, :n], c[1, :n + 1], c[2, :n + 1])


def _grid_departure(t: np.ndarray, count: np.ndarray, scratch: np.ndarray):
    """``(step, departure)``: the regular grid ``k step`` through the first and last of the
    times ``t`` (``t[0] = 0``), and the largest ``|t[k] - k step|``; None under two samples.
    ``count`` holds ``0, 1, ...``; ``scratch`` is written."""
    n = len(t)
    if n < 2:
        return None
    step = float(t[-1] - t[0]) / (n - 1)
    np.multiply(count[:n], step, out=scratch)
    scratch -= t
    return step, max(float(scratch.max()), -float(scratch.min()))


def _phasor(f: float, t: np.ndarray, grid, out: np.ndarray) -> np.ndarray:
    """``exp(-2j pi f t)``, written into ``out`` (at least ``len(t)`` rounded up to
    :data:`_PHASOR_TABLE`). On a regular time axis (:func:`_grid_departure` within
    :data:`PHASE_TOLERANCE`) from two short tables, ``exp(-2j pi f (q T + r) step) =
    exp(-2j pi f q T step) exp(-2j pi f r step)``: one complex product per sample instead of a
    complex exponential (20 x the time); else ``exp`` of each sample's time."""
    n = len(t)
    c = -2.0 * np.pi * f  # as exp(-2j * np.pi * f * t) scales t
    if grid is None or 2.0 * math.pi * abs(f) * grid[1] > PHASE_TOLERANCE:
        phasor = out[:n]
        phasor.real = 0.0
        np.multiply(t, c, out=phasor.imag)
        return np.exp(phasor, out=phasor)
    step = grid[0]
    size = min(n, _PHASOR_TABLE)
    rows = -(-n // size)
    fine = np.exp(1j * (c * step) * np.arange(size))
    coarse = np.exp(1j * (c * step * size) * np.arange(rows))
    table = out[:rows * size].reshape(rows, size)
    np.multiply(coarse[:, None], fine, out=table)
    return out[:n]


def _window_sums(c: np.ndarray, h: int, out: np.ndarray) -> np.ndarray:
    """``c[min(n, i + h + 1)] - c[max(0, i - h)]`` for every ``i < n`` of the prefix sums ``c``
    (length ``n + 1``, ``c[0] = 0``), into ``out``: the sums over the windows ``i - h .. i +
    h``, cut at the ends, by slices rather than gathers."""
    n = len(c) - 1
    k = max(0, n - h)  # i < k: the window's end inside the record
    out[:k] = c[h + 1:h + 1 + k]
    out[k:] = c[n]
    m = min(h, n)  # i < m: its start cut at 0, where c is 0
    out[m:] -= c[:n - m]
    return out


def _level_free(x: np.ndarray, cx: np.ndarray, period: int, out: np.ndarray) -> np.ndarray:
    """``x`` less its mean over the ``period`` samples centred on each (``period // 2``
    before; the window kept inside the record at its ends), from the prefix sums ``cx``, into
    ``out``."""
    n = len(x)
    if n < period:  # shorter than a period: the whole record's mean (an IndexError before)
        out[:] = cx[-1] / n
    else:
        first, m = period // 2, n + 1 - period  # i < first: the window x[0:period]
        np.subtract(cx[period:], cx[:-period], out=out[first:first + m])  # x[j:j + period]
        out[:first] = out[first]
        out[first + m:] = out[first + m - 1]
        out /= period
    np.subtract(x, out, out=out)
    return out


def _window_means_at(z: np.ndarray, cw: np.ndarray, idx: np.ndarray, h: int) -> np.ndarray:
    """The means of ``z`` over the windows ``i - h .. i + h`` (cut at the ends) at the sorted
    ``idx``, weighted by the prefix sums ``cw``: sums of the pieces between the windows'
    edges, which takes a fraction of the time of the cumulative sum of all of ``z``."""
    n = len(z)
    lo, hi = np.maximum(idx - h, 0), np.minimum(idx + h + 1, n)
    edges = np.sort(np.concatenate((lo, hi)))
    edges = edges[np.concatenate(([True], edges[1:] != edges[:-1])) & (edges < n)]
    # the sums of z from the first edge to each edge, and to the end
    before = np.concatenate(([0.0], np.cumsum(np.add.reduceat(z, edges))))
    at = np.append(edges, n)
    sums = before[np.searchsorted(at, hi)] - before[np.searchsorted(at, lo)]
    return sums / (cw[hi] - cw[lo])


def _hum_estimate_whole(x: np.ndarray, fs: float, freqs, weight: np.ndarray | None = None,
                        span: float = 1.0, time: np.ndarray | None = None,
                        work: _Work | None = None) -> np.ndarray:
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

    The work, per line and demodulation: the phasors (from short tables where the time axis
    is regular, :func:`_phasor`), their product with the samples, and the averages where the
    phase slope is read (every quarter window; from sums of pieces at the first
    demodulation, which is seldom the last, else from the cumulative sum the last one needs);
    for the last, the window sums by slices and the modulation back with the same phasors. It
    is the estimate of demodulating every sample with ``exp`` and averaging by gathers, to
    rounding (``tests/test_hum.py`` keeps that as its reference). ``work``: the arrays to
    compute in (:class:`_Work`; None: made here).
    """
    n = len(x)
    own = work is None  # the estimate returned is then an array of its own
    work = _Work(n) if own else work
    count, t, level_free, scratch, hum, weights_out, have_out, phasor_out, z, cz, sums = \
        work.arrays(n)
    x = np.asarray(x, dtype=np.float64)
    if time is None:
        np.divide(count[:n], fs, out=t)
    else:
        time = np.asarray(time, dtype=np.float64)
        np.subtract(time, time[0], out=t)
    grid = _grid_departure(t, count, scratch)
    if own:
        hum = np.zeros(n)
    else:
        hum[:] = 0.0
    if weight is None:  # the weights' prefix sums are the sample counts
        w, cw = None, count
        cx = sums.view(np.float64)[:n + 1]
        cx[0] = 0.0
        np.cumsum(x, out=cx[1:])
    else:  # the prefix sums of the samples and the weights in one complex cumulative sum,
        # as fast as one of reals
        w = np.asarray(weight, dtype=np.float64)
        sums[0] = 0.0
        sums.real[1:] = x
        sums.imag[1:] = w
        np.cumsum(sums[1:], out=sums[1:])
        cx, cw = sums.real, sums.imag
    # half-width -> (weight in each window, windows at least half left in, any, all)
    windows = {}
    cz[0] = 0.0
    for f0 in freqs:
        f = float(f0)
        # less its mean over one period of the line (which the mean does not hold): the load's
        # level and its steps, which leaked into averages over part of a window (at the edges
        # of a stretch left out) as much as their own size
        period = max(1, int(round(fs / f)))
        _level_free(x, cx, period, level_free)
        if w is not None:
            level_free *= w
        # demodulate at the bin's frequency, refine it from the phase slope, demodulate again
        # (twice at most); modulated back at the frequency of the last demodulation
        final = False
        for attempt in range(3):
            # samples, half the window: a whole number of periods, one at least (a line
            # under 1 Hz got a window of 3 samples, i.e. the signal itself)
            half = max(1, int(round(0.5 * span * f))) * fs / f
            h = int(round(half))
            if h not in windows:
                first = not windows  # the first width in the work arrays
                weights = _window_sums(cw, h, weights_out if first else np.empty(n))
                # windows at least half of whose samples are left in
                have = np.greater_equal(weights, 0.5 * (2 * h + 1),
                                        out=have_out if first else np.empty(n, dtype=bool))
                windows[h] = (weights, have, bool(have.any()), bool(have.all()))
            weights, have, any_have, all_have = windows[h]
            if not any_have:  # no window to tell this line by: none subtracted
                break
            phasor = _phasor(f, t, grid, phasor_out)
            np.multiply(level_free, phasor, out=z)
            # the phase slope over the middle of the record: the line's frequency offset
            step = max(1, h // 2)
            idx = np.arange(int(half), n - int(half), step)
            idx = idx[have[idx]]  # not the stretches interpolated across
            last = attempt == 2 or len(idx) < 3
            # the cumulative sum where this is likely the last demodulation (a refined one
            # mostly is: the next offset is under 1e-3 Hz), else only the slope's averages
            summed = last or attempt > 0
            if summed:
                np.cumsum(z, out=cz[1:])
            if last:
                final = True
                break
            if summed:
                lo, hi = np.maximum(idx - h, 0), np.minimum(idx + h + 1, n)
                means = (cz[hi] - cz[lo]) / (cw[hi] - cw[lo])
            else:
                means = _window_means_at(z, cw, idx, h)
            offset = np.polyfit(t[idx], np.unwrap(np.angle(means)), 1)[0] / (2.0 * np.pi)
            if abs(offset) < 1e-3:
                final = True
                break
            f += offset
        if final:  # f: that of `phasor`
            if not summed:
                np.cumsum(z, out=cz[1:])
            _add_modulated(hum, _window_sums(cz, h, z), weights, None if all_have else have,
                           phasor, scratch)
    return hum


def _add_modulated(hum: np.ndarray, sums: np.ndarray, weights: np.ndarray,
                   have: np.ndarray | None, phasor: np.ndarray, scratch: np.ndarray) -> None:
    """Adds to ``hum`` ``2 Re(mean exp(2j pi f t))`` of the window averages ``mean = sums /
    weights`` where a window ``have``s half its samples or more (None: all do), else
    interpolated (real and imaginary parts) from the nearest such windows either side;
    ``phasor`` is ``exp(-2j pi f t)``. ``sums`` and ``phasor`` are overwritten, ``scratch`` is
    written."""
    partial = have is not None
    if partial:  # across stretches left out: interpolated from either side
        i_not = np.flatnonzero(~have)
        # the windows either side of each such stretch: those np.interp over all the windows
        # kept would take
        edges = np.flatnonzero(np.diff(have.view(np.int8)))
        ends = np.unique(np.concatenate((edges, edges + 1)))
        ends = ends[have[ends]]
        mean = sums[ends] / weights[ends]
        inside = np.interp(i_not, ends, mean.real) + 1j * np.interp(i_not, ends, mean.imag)
    np.conjugate(phasor, out=phasor)  # exp(2j pi f t)
    np.multiply(sums, phasor, out=sums)
    with np.errstate(divide="ignore", invalid="ignore"):  # no weight: interpolated below
        np.divide(sums.real, weights, out=scratch)
    if partial:
        scratch[i_not] = (inside * phasor[i_not]).real
    scratch *= 2.0
    hum += scratch


__all__ = ["MAINS", "HUM_BLOCK", "HUM_THREADS", "hum_estimate", "mains_hum",
           "stationary_lines"]
