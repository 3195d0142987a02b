"""Load ramps: the rig's load set-point moved at a steady rate (10 N·m/s or more, e.g. 30 N·m
over 2 s). The statistic cancels a straight ramp, not its corners (the slope changing from one
sample to the next, or over a few tens of ms): each corner came out as an "engagement" of
5-25 N·m with a post level of 20-700 N·m, unflagged (issue 5: no false events at 20 dB, never
a silently wrong number). A candidate that the best-fitting corner explains is dropped now
(ingest.events._ramp_corners); an engagement, a step ringing at 10-50 Hz, is not a corner."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.ndimage import uniform_filter1d
from scipy.signal import lfilter

sys.path.insert(0, str(Path(__file__).resolve().parent))

import engagement_traces as et  # noqa: E402

import ingest.event_measure as event_measure  # noqa: E402
import ingest.events as events  # noqa: E402
from ingest import Recording, detect_events  # noqa: E402
from ingest.trigger import _corner_shapes, corner_residual  # noqa: E402


def _rec(x, rate=1000.0):
    t = np.arange(len(x)) / rate
    return Recording(pd.DataFrame({"torque": np.asarray(x, dtype=np.float64)},
                                  index=pd.Index(t, name="time")),
                     {"source": "ramp.csv", "nominal_rate": rate})


def _ramp(slope, height, *, noise, seed=0, rate=1000.0, t0=3.0, duration=8.0, corner="sharp",
          offset=0.0):
    """``offset`` plus a ramp of ``slope`` N·m/s from 0 at ``t0`` to ``height`` (its sign the
    direction), its corners ``corner``: "sharp", "rounded N" (averaged over N ms), "cosine N"
    (the slope turning along a raised cosine over N ms, starting N / 2 ms before ``t0``) or
    "lag N" (behind a first-order lag of N ms, a servo following its set-point), in white
    noise."""
    t = np.arange(int(round(duration * rate))) / rate
    x = np.clip(np.sign(height) * slope * (t - t0), min(0.0, height), max(0.0, height))
    kind, _, ms = corner.partition(" ")
    if kind == "cosine":
        w = float(ms) * 1e-3
        v = np.clip((t - t0) / w + 0.5, 0.0, 1.0)  # the slope's share, 0 to 1 over w
        x = np.where(v < 1.0, w * (v * v / 2.0 - (1.0 - np.cos(2.0 * np.pi * v))
                                   / (4.0 * np.pi ** 2)), t - t0)
        x = np.minimum(slope * x, height)
    elif kind == "rounded":
        x = uniform_filter1d(x, int(round(float(ms) * 1e-3 * rate)))
    elif kind == "lag":
        a = math.exp(-1.0 / (float(ms) * 1e-3 * rate))
        x = lfilter([1.0 - a], [1.0, -a], x)
    return offset + x + noise * np.random.default_rng(seed).standard_normal(len(t))


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("corner", ["sharp", "rounded 20", "rounded 80", "lag 20"])
@pytest.mark.parametrize("slope, noise", [(10.0, 0.1), (30.0, 0.3), (50.0, 0.1)])
def test_a_load_ramp_is_no_engagement(slope, noise, corner, sign):
    """30 N·m ramped up (from 0) or down (from 40 N·m) at 10-50 N·m/s: both corners were
    engagements (at 10 N·m/s in 0.1 N·m of noise: 4.9 and 5.0 N·m, post level 227 N·m)."""
    x = _ramp(slope, sign * 30.0, noise=noise, corner=corner,
              offset=40.0 if sign < 0 else 0.0, seed=int(slope))
    df = detect_events(_rec(x))
    assert len(df) == 0, df[["onset_time", "amplitude_peak", "post_level"]]
    assert len(detect_events(_rec(x), method="sta_lta")) == 0


@pytest.mark.parametrize("noise", [0.01, 0.001])
@pytest.mark.parametrize("width", [50, 100])
def test_a_smooth_corner_in_little_noise_is_no_engagement(noise, width):
    """Noise far under the issue's 0.05 N·m shows how a corner differs from the shapes fitted:
    a 50 N·m/s ramp whose slope turns along a raised cosine over 50-100 ms left 1.6-16 x the
    threshold once its best corner was taken out, though only 0.02-0.03 of its own peak, and
    was an 'engagement' of 23-24 N·m. What is left is compared with the candidate's peak."""
    x = _ramp(50.0, 30.0, noise=noise, corner=f"cosine {width}", seed=6)
    assert len(detect_events(_rec(x))) == 0


@pytest.mark.parametrize("slope, noise", [(20.0, 0.1), (10.0, 0.3)])
def test_a_record_that_starts_on_a_ramp_has_no_event(slope, noise):
    """The statistic's first 0.21 s compare with the mean of the record so far (no full
    baseline yet), which a ramp leaves behind: an 'engagement' 10-60 ms in (5-10 N·m), some
    without a flag."""
    for seed in range(3):
        x = _ramp(slope, 30.0, noise=noise, t0=-0.5 + 0.37e-3 * seed, seed=seed)
        assert len(detect_events(_rec(x))) == 0


@pytest.mark.parametrize("rate, slope", [(200.0, 50.0), (10_000.0, 15.0)])
def test_a_load_ramp_is_no_engagement_at_other_rates(rate, slope):
    x = _ramp(slope, 30.0, noise=0.1, rate=rate, seed=4)
    assert len(detect_events(_rec(x, rate))) == 0


def _engagement(frequency, jump, noise=0.1, seed=1):
    shape = pd.DataFrame({"amplitude": [20.0], "frequency": [frequency], "impact": [0.15],
                          "level_fraction": [0.4], "jump": [jump], "c": [0.2 * jump],
                          "sign": [1.0]})
    return et.engagement_trace([13.0], shape, duration=20.0, noise=noise, hold=100.0,
                               speeds=False, seed=seed)


@pytest.mark.parametrize("where", ["starts", "ends"])
@pytest.mark.parametrize("frequency, jump", [(10.0, 0.0), (25.0, 0.3), (50.0, 0.0)])
def test_an_engagement_at_a_ramps_corner_is_still_found(frequency, jump, where):
    """An engagement at the moment a 15 N·m/s ramp starts or ends is found, once: the corner
    takes up little of it (the ramp's other corner, 2 s away, was a second 'engagement')."""
    trace = _engagement(frequency, jump)
    t = trace.recording.time
    x = trace.recording.data["torque"].to_numpy()
    x = x + 15.0 * np.clip(t - (13.0 if where == "starts" else 11.0), 0.0, 2.0)
    df = detect_events(_rec(x))
    assert len(df) == 1
    assert df["onset_time"].iloc[0] == pytest.approx(13.0, abs=5e-3)


@pytest.mark.parametrize("slope", [5.0, 30.0])
@pytest.mark.parametrize("corner", [13.0, 13.1, 11.0])
@pytest.mark.parametrize("frequency, jump", [(10.0, 0.0), (25.0, 0.3), (50.0, 0.0)])
def test_a_ramp_that_starts_or_ends_with_an_engagement_is_flagged_unsteady_pre(frequency, jump,
                                                                               corner, slope):
    """A load ramp (N·m/s, over 2 s from ``corner``) starting with a 20 N·m engagement at 13 s,
    0.1 s after it, or ending with it: the pre stretch shows none of it (or all of it, and
    its line was followed into the window, where the load no longer moves): the peak read up
    to 13 % high at 15 N·m/s, 50 % at 30 N·m/s (the window's end, on the ramp, became the
    peak), 8 % low where the ramp ends, the step (post less pre level) 2 N·m high at 5 N·m/s
    and up to 500 N·m off in 1 N·m of noise, unflagged: the fit is a step plus decaying
    modes, and a slope after the onset is none of them. The record after the window, on
    another line than the pre stretch, flags it now."""
    trace = _engagement(frequency, jump)
    t = trace.recording.time
    x = trace.recording.data["torque"].to_numpy() + slope * np.clip(t - corner, 0.0, 2.0)
    df = detect_events(_rec(x))
    assert len(df) == 1
    event = df.iloc[0]
    assert event["onset_time"] == pytest.approx(13.0, abs=5e-3)
    assert event["unsteady_pre"] and "unsteady_pre" in event["quality"]


def test_an_engagement_whose_line_holds_is_measured_as_before(monkeypatch):
    """The slope-change test flags nothing where the line holds after the window, and moves no
    number: the accuracy sweep's records at 40, 20 and 14 dB (drift, hum, glitches, dropouts,
    an unloading ramp 4 s after each engagement), an engagement in the middle of a steady ramp,
    and ramps that start 1.1 s after the onset or end 1.1 s before it (beyond the stretches
    compared) come out the same, every column, with the test as without it."""
    records = []
    for k, snr in enumerate((40.0, 20.0, 14.0)):
        sigma = 10.0 / 10 ** (snr / 20.0)
        records.append(et.campaign(8, seed=91 + k, amplitudes=(10.0, 10.0), noise=sigma,
                                   hum=0.3 * sigma, drift=0.5, glitches=5, dropouts=2,
                                   spacing=10.0).recording)
    trace = _engagement(25.0, 0.2)
    t = trace.recording.time
    x = trace.recording.data["torque"].to_numpy()
    for start, length in ((10.0, 6.0), (14.1, 2.0), (9.9, 2.0)):
        records.append(_rec(x + 15.0 * np.clip(t - start, 0.0, length)))
    with_test = [detect_events(rec) for rec in records]
    assert sum(len(df) for df in with_test) == 27  # every engagement found
    assert not any(df["unsteady_pre"].any() for df in with_test)
    monkeypatch.setattr(event_measure, "_slope_changes", lambda *a, **k: False)
    for rec, df in zip(records, with_test):
        pd.testing.assert_frame_equal(detect_events(rec), df)


def test_a_band_limited_meters_noise_is_no_change_of_slope(monkeypatch):
    """Noise through a 4th-order 100 Hz low-pass at 1 kHz (a meter's bandwidth) is correlated
    over a few samples: a line's standard error from its per-sample spread is too small, and
    2 of 48 ordinary 20 N·m engagements at 20 dB were flagged unsteady_pre as a change of
    slope. The slopes are fitted through means over 10 ms, where such noise is decorrelated:
    the events come out as without the test (some are unsteady_pre by the pre stretch's own
    swing test, tests/test_event_levels.py, in noise so far below the bench meter's 200 Hz)."""
    from scipy import signal

    sos = signal.butter(4, 100.0, fs=1000.0, output="sos")
    records = []
    for seed in range(6):
        shapes = et.random_shapes(8, np.random.default_rng(seed), (20.0, 20.0))
        trace = et.engagement_trace(5.0 + 10.0 * np.arange(8), shapes, duration=85.0,
                                    noise=0.0, speeds=False, seed=seed)
        x = trace.recording.data["torque"].to_numpy()
        noise = signal.sosfilt(sos, np.random.default_rng(100 + seed).standard_normal(
            len(x) + 2000))[2000:]
        records.append(_rec(x + 2.0 * noise / np.std(noise)))
    with_test = [detect_events(rec) for rec in records]
    assert sum(len(df) for df in with_test) == 48  # every engagement found
    monkeypatch.setattr(event_measure, "_slope_changes", lambda *a, **k: False)
    for rec, df in zip(records, with_test):
        pd.testing.assert_frame_equal(detect_events(rec), df)


@pytest.mark.parametrize("t0", [0.12, 0.14])
def test_an_engagement_early_in_a_record_is_no_corner(t0):
    """With less than a baseline's length of record before the knots, a line and a corner
    tilted into an engagement's step (one at 10 Hz 0.12-0.14 s in kept 0.44-0.5 of its peak)
    and 20 N·m engagements in 1-2 N·m of noise were dropped as corners; so early, a candidate
    is tried against a straight line alone."""
    shape = pd.DataFrame({"amplitude": [20.0], "frequency": [10.0], "impact": [0.15],
                          "level_fraction": [0.4], "jump": [0.5], "c": [0.1], "sign": [1.0]})
    for noise in (1.0, 2.0):
        for seed in range(2):
            trace = et.engagement_trace([t0], shape, duration=3.0, noise=noise, speeds=False,
                                        seed=seed)
            df = detect_events(trace.recording)
            assert len(df) == 1
            assert df["onset_time"].iloc[0] == pytest.approx(t0, abs=0.01)


def test_the_corner_test_keeps_every_engagement_as_it_was(monkeypatch):
    """The generator's engagements (the accuracy sweep's records at 14-40 dB, with hum,
    drift, glitches and dropouts; starts from rest with no jump and no initial slope at 10
    and 50 Hz at 14 dB; one on a load ramp) come out the same, every column, with the
    corner test as without it: it leaves 0.75-0.95 of their statistic's peak."""
    records = []
    for k, snr in enumerate((40.0, 20.0, 14.0)):
        rs = 77 + k
        sigma = 10.0 / 10 ** (snr / 20.0)
        records.append(et.campaign(8, seed=rs, amplitudes=(10.0, 10.0), noise=sigma,
                                   hum=0.3 * sigma, drift=0.5, glitches=5, dropouts=2,
                                   spacing=10.0).recording)
    for frequency, impact in ((10.0, 0.2), (50.0, 0.1)):
        shapes = et.random_shapes(6, np.random.default_rng(9), (10.0, 10.0))
        shapes["frequency"], shapes["impact"], shapes["jump"], shapes["c"] = (frequency, impact,
                                                                              0.0, 0.0)
        sigma = 10.0 / 10 ** (14.0 / 20.0)
        records.append(et.engagement_trace(5.0 + 10.0 * np.arange(6), shapes, duration=62.0,
                                           noise=sigma, hum=0.3 * sigma, seed=9).recording)
    trace = _engagement(25.0, 0.2)
    t = trace.recording.time
    records.append(_rec(trace.recording.data["torque"].to_numpy()
                        + 5.0 * np.clip(t - 10.0, 0.0, 6.0)))
    with_test = [detect_events(rec) for rec in records]
    # (most of the 41: at 14 dB the detector misses some, as in the sweep)
    assert sum(len(df) for df in with_test) >= 30
    monkeypatch.setattr(events, "_ramp_corners",
                        lambda x, adev, starts, *a, **k: np.zeros(len(starts), dtype=bool))
    for rec, df in zip(records, with_test):
        pd.testing.assert_frame_equal(detect_events(rec), df)


def test_corner_residual_is_the_least_squares_one():
    """The best corner by FFT correlations, against a direct least-squares fit of a line and
    every shape at every knot (numpy's lstsq), on random walks with a corner in them."""
    rng = np.random.default_rng(3)
    n, lo, hi, fs = 300, 40, 200, 1000.0
    i = np.arange(n, dtype=np.float64)
    for _ in range(3):
        y = 0.1 * np.cumsum(rng.standard_normal(n)) + 0.05 * np.maximum(i - rng.uniform(60, 180), 0)
        best = None
        for p in range(lo, hi):
            for shape in _corner_shapes((i - p)[None, :], fs):
                X = np.column_stack([np.ones(n), i, shape[0]])
                r = y - X @ np.linalg.lstsq(X, y, rcond=None)[0]
                if best is None or r @ r < best @ best:
                    best = r
        np.testing.assert_allclose(corner_residual(y, lo, hi, fs), best, atol=1e-9)


def test_a_noise_free_corner_leaves_nothing_and_a_step_most_of_itself():
    n, fs = 600, 1000.0
    i = np.arange(n, dtype=np.float64)
    for shape in _corner_shapes((i - 250.0)[None, :], fs):
        y = 3.0 + 0.01 * i + 40.0 * shape[0]
        assert np.max(np.abs(corner_residual(y, 150, 350, fs))) < 1e-9
    step = (i >= 250).astype(np.float64)
    # a continuous curve changes little from one sample to the next, so across the jump it
    # leaves at least half the step (less that change) on one side
    assert np.max(np.abs(corner_residual(step, 150, 350, fs))) > 0.45
