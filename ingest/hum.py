"""Mains hum and other stationary lines in a torque record: found, and estimated to be taken out.

Used by :mod:`ingest.events` (step 2b of its detection):

* :func:`mains_hum`: lines at 50 / 60 Hz and their 2nd and 3rd harmonics, from the median of
  up to eight segments' flat-top spectra (an engagement lies in one segment, the hum in all);
* :func:`stationary_lines`: every other narrow peak of that median spectrum between 1 and 250 Hz
  (a shaft's once-per-revolution ripple, a swinging load), in records of 20 s or more;
* :func:`hum_estimate`: the lines' waveform by demodulation (each line's complex amplitude
  averaged over whole periods, its frequency refined from the average's phase slope), block by
  block in bounded memory, optionally with the engagements left out (``weight``).

Why it matters, and the limits: docs/detection-accuracy.md, "Mains hum".
"""

from __future__ import annotations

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


__all__ = ["MAINS", "HUM_BLOCK", "hum_estimate", "mains_hum", "stationary_lines"]
