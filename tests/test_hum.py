"""``ingest.hum.hum_estimate`` against the estimate it replaced for speed.

``_reference_whole`` below is ``ingest.hum._hum_estimate_whole`` as it was before the phasor
tables and the slice-wise window sums (commit 1fd2e4b): every sample demodulated with
``numpy.exp``, the averages by gathers, the modulation back by a second ``exp``. The estimate
must not move: on every case here the two agree within 1e-6 of the largest line's amplitude
(``TOLERANCE``; measured 2e-13 to 4e-10 on a regular time axis, where the phasors come from
tables, and 4e-16 on an irregular one, which keeps ``exp``). Also the hum's part in
``detect_events`` (step 2b): none taken out of the samples bridged across dropouts.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import engagement_traces as et  # noqa: E402

from ingest import hum as hum_lines  # noqa: E402

#: Largest difference allowed between the estimate and the reference, as a fraction of the
#: largest line's amplitude
TOLERANCE = 1e-6


def _reference_whole(x, fs, freqs, weight=None, span=1.0, time=None):
    """The estimate of 1fd2e4b, unchanged (its docstring: ingest/hum.py's)."""
    n = len(x)
    t = np.arange(n) / fs if time is None else np.asarray(time, dtype=np.float64) - time[0]
    hum = np.zeros(n)
    w = np.ones(n) if weight is None else np.asarray(weight, dtype=np.float64)
    cw = np.concatenate(([0.0], np.cumsum(w)))
    cx = np.concatenate(([0.0], np.cumsum(x)))
    for f0 in freqs:
        f = float(f0)
        period = max(1, int(round(fs / f)))
        a = np.clip(np.arange(n) - period // 2, 0, n - period)
        level_free = x - (cx[a + period] - cx[a]) / period
        for attempt in range(3):
            half = max(1, int(round(0.5 * span * f))) * fs / f
            lo = np.clip(np.arange(n) - int(round(half)), 0, n)
            hi = np.clip(np.arange(n) + int(round(half)) + 1, 0, n)
            z = (level_free * w) * np.exp(-2j * np.pi * f * t)
            cz = np.concatenate(([0.0], np.cumsum(z)))
            have = (cw[hi] - cw[lo]) >= 0.5 * (2 * int(round(half)) + 1)
            mean = np.zeros(n, dtype=np.complex128)
            if not have.any():
                break
            mean[have] = (cz[hi] - cz[lo])[have] / (cw[hi] - cw[lo])[have]
            if not have.all():
                i_have = np.flatnonzero(have)
                i_not = np.flatnonzero(~have)
                mean[i_not] = (np.interp(i_not, i_have, mean.real[i_have])
                               + 1j * np.interp(i_not, i_have, mean.imag[i_have]))
            step = max(1, int(round(half)) // 2)
            idx = np.arange(int(half), n - int(half), step)
            idx = idx[have[idx]]
            if attempt == 2 or len(idx) < 3:
                break
            phase = np.unwrap(np.angle(mean[idx]))
            offset = np.polyfit(t[idx], phase, 1)[0] / (2.0 * np.pi)
            if abs(offset) < 1e-3:
                break
            f += offset
        hum += 2.0 * np.real(mean * np.exp(2j * np.pi * f * t))
    return hum


def _reference(x, fs, freqs, weight=None, span=1.0, time=None):
    """The block loop of ``hum_estimate`` (unchanged) around the reference."""
    n = len(x)
    margin = int(math.ceil(4.0 * span * fs))
    block = hum_lines.HUM_BLOCK
    if n <= block + 2 * margin:
        return _reference_whole(x, fs, freqs, weight, span, time)
    out = np.empty(n)
    for start in range(0, n, block):
        stop = min(n, start + block)
        a, b = max(0, start - margin), min(n, stop + margin)
        part = _reference_whole(x[a:b], fs, freqs, None if weight is None else weight[a:b],
                                span, None if time is None else time[a:b])
        out[start:stop] = part[start - a:stop - a]
    return out


def _record(duration, lines, *, fs=1000.0, noise=0.3, seed=0, time=None):
    """Noise, the ``lines`` ((Hz, N·m) sines at the sample times) and two load steps."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(duration * fs))) / fs if time is None else time
    x = rng.normal(0.0, noise, len(t)) + 12.0 * (t > 0.37 * t[-1]) - 12.0 * (t > 0.81 * t[-1])
    for k, (f, a) in enumerate(lines):
        x += a * np.sin(2 * np.pi * f * t + 0.7 * k + 0.3)
    return x


def _left_out(n, every, length, first):
    keep = np.ones(n)
    for s in range(first, n, every):
        keep[s:s + length] = 0.0
    return keep


def _agree(x, fs, freqs, lines, **kw):
    new = hum_lines.hum_estimate(x, fs, freqs, **kw)
    old = _reference(x, fs, freqs, **kw)
    size = max(a for _, a in lines)
    assert np.max(np.abs(new - old)) <= TOLERANCE * size
    return new


SHAFT = [(16.7 * k, 2.5 / k) for k in range(1, 15)]  # a ripple and 13 harmonics, to 234 Hz


@pytest.mark.parametrize("lines, freqs", [
    ([(50.0, 1.0)], [50.0]),
    ([(50.05, 1.0)], [50.0]),  # off its bin by 0.05 Hz: refined
    ([(49.95, 2.5), (99.9, 0.8), (149.85, 0.4)], [50.0, 100.0, 150.0]),
    ([(60.05, 1.0), (16.72, 2.5)], [60.0, 16.75]),
    (SHAFT, [f for f, _ in SHAFT]),
])
@pytest.mark.parametrize("weighted", [False, True])
def test_the_estimate_is_the_reference_on_a_regular_time_axis(lines, freqs, weighted):
    """30 s at 1 kHz, the time axis as a recording's (float64 seconds from 3000 s on, less
    its first), engagements left out or not."""
    fs = 1000.0
    t = 3000.0 + np.arange(30_000) / fs
    x = _record(30.0, lines, time=t)
    weight = _left_out(len(x), 4_000, 900, 1_500) if weighted else None
    _agree(x, fs, freqs, lines, weight=weight, time=t)
    _agree(x, fs, freqs, lines, weight=weight)  # no time: fs's grid


@pytest.mark.parametrize("axis", ["gap", "jitter", "epoch", "drop"])
def test_the_estimate_is_the_reference_on_an_irregular_time_axis(axis):
    """A 33 ms gap, a clock jittered by 2 us, times in s since 1970 (steps rounded to 0.24
    us), 1 % of the samples lost at random: the phasors are those of each sample's time."""
    fs, n = 1000.0, 40_000
    rng = np.random.default_rng(4)
    t = np.arange(n) / fs
    if axis == "gap":
        t[21_000:] += 0.033
    elif axis == "jitter":
        t = t + rng.normal(0.0, 2e-6, n)
    elif axis == "epoch":
        t = 1.7e9 + t
    else:
        t = np.sort(rng.choice(np.arange(int(n * 1.01)), n, replace=False)) / fs
    lines = [(50.05, 1.0), (100.1, 0.4)]
    x = _record(0.0, lines, time=t)
    _agree(x, fs, [50.0, 100.0], lines, weight=_left_out(n, 9_000, 800, 3_000), time=t)


def test_the_estimate_is_the_reference_block_by_block():
    """Blocks of 20 000 samples (margins 4 s) over 150 s with a gap in the time axis in one
    block: the regular blocks take the tables, the gapped one ``exp``; left-out stretches
    across the blocks' joints, 14 lines."""
    fs, n = 1000.0, 150_000
    t = np.arange(n) / fs
    t[70_500:] += 0.021
    x = _record(0.0, SHAFT, time=t, noise=0.1)
    keep = np.ones(n)
    for s in (19_500, 37_000, 59_800, 91_500):
        keep[s - 100:s + 600] = 0.0
    mp = pytest.MonkeyPatch()
    try:
        mp.setattr(hum_lines, "HUM_BLOCK", 20_000)
        _agree(x, fs, [f for f, _ in SHAFT], SHAFT, weight=keep, time=t)
    finally:
        mp.undo()


def test_the_estimate_is_the_reference_where_a_line_has_no_window():
    """0.6 s left in every 2.5 s: a 1 Hz line's 2 s windows never hold half their samples
    (skipped), the 50 Hz line's do."""
    fs = 1000.0
    lines = [(50.0, 0.5)]
    x = _record(12.0, lines, noise=0.05)
    keep = ((np.arange(len(x)) / fs) % 2.5 < 0.6).astype(float)
    _agree(x, fs, [1.0, 50.0], lines, weight=keep)


def test_a_record_shorter_than_a_period_has_no_hum():
    """7 samples and a 2 Hz line (a period of 500 samples): the mean over a period was indexed
    outside the record (IndexError, in the reference too). No window of the line holds half
    its samples there: no hum."""
    x = np.sin(2 * np.pi * 2.0 * np.arange(7) / 1000.0) + 3.0
    assert np.array_equal(hum_lines.hum_estimate(x, 1000.0, [2.0]), np.zeros(7))


@pytest.mark.parametrize("start", [49.834, 50.3])
def test_the_estimate_is_the_reference_across_a_left_out_engagement(start):
    """The case of test_the_hum_estimate_follows_the_hum_across_a_left_out_engagement: 0.3 N·m
    of 50 Hz hum, a 100 N·m engagement left out, demodulated 0.17 or 0.3 Hz off."""
    shape = et.random_shapes(1, np.random.default_rng(0), amplitudes=(100.0, 100.0))
    trace = et.engagement_trace([2.4], shape, duration=3.6, noise=0.1, hold=100.0,
                                speeds=False, seed=1)
    t = trace.recording.time
    x = trace.recording.data["torque"].to_numpy() + 0.3 * np.sin(2 * np.pi * 50.0 * t + 1)
    keep = ((t < 2.35) | (t > 3.2)).astype(float)
    _agree(x, 1000.0, [start], [(50.0, 0.3)], weight=keep, time=t)


@pytest.mark.parametrize("f", [0.5, 50.0, 233.8, 449.0])
def test_a_regular_axis_gives_the_phasors_of_exp(f):
    """The tables' phasors are ``exp(-2j pi f t)`` within the phase tolerance on an hour's
    float64 time axis (a block at 1 kHz from 3000 s on), and an axis off the grid by more than
    the tolerance gets ``exp`` itself."""
    n = 270_000
    t = (3000.0 + np.arange(n) / 1000.0) - 3000.0
    work = hum_lines._Work(n)
    count, scratch, out = work.count, work.real[4, :n], work.phasor
    grid = hum_lines._grid_departure(t, count, scratch)
    assert 2 * np.pi * f * grid[1] <= hum_lines.PHASE_TOLERANCE
    exact = np.exp(-2j * np.pi * f * t)
    assert np.max(np.abs(hum_lines._phasor(f, t, grid, out) - exact)) <= hum_lines.PHASE_TOLERANCE
    off = t.copy()
    off[1000] += 1e-6
    grid = hum_lines._grid_departure(off, count, scratch)
    assert np.array_equal(hum_lines._phasor(f, off, grid, out), np.exp(-2j * np.pi * f * off))


def test_dropouts_in_strong_hum_are_no_events():
    """1 N·m of 50 Hz hum in 0.3 N·m of noise, two engagements, four dropouts (NaN runs of
    5-40 samples) away from them: each dropout was an 'event' of 0.2-0.8 N·m (flagged
    dropout, no_sync), since the straight bridge across it holds no hum and the hum taken out
    of the record left its negative there, 1 N·m against a threshold of a few tenths. No hum
    is taken out of the bridged samples: the two engagements and nothing else."""
    from ingest import detect_events

    shapes = et.random_shapes(2, np.random.default_rng(7), amplitudes=(20.0, 20.0))
    trace = et.engagement_trace([8.0, 22.0], shapes, duration=30.0, noise=0.3, hum=1.0,
                                dropouts=4, seed=7, speeds=False)
    torque = trace.recording.data["torque"].to_numpy()
    assert np.isnan(torque).sum() >= 20  # the dropouts are there
    df = detect_events(trace.recording)
    assert [f for f, _ in df.attrs["hum_lines"]] == pytest.approx([50.0], abs=0.3)
    assert len(df) == 2
    assert df["onset_time"].to_numpy() == pytest.approx([8.0, 22.0], abs=5e-3)
    assert df["amplitude_peak"].to_numpy() == pytest.approx(
        trace.truth["amplitude_peak"].to_numpy(), rel=0.02)
