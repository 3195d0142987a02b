"""The glitch finder (ingest/glitches.py) against modes sampled coarsely: a stiff bench's
engagement ringing at 150-250 Hz has only 4-7 samples a period at 1 kHz, and its crests pass
the chord tests that find single bad samples and bursts."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import engagement_traces as et  # noqa: E402

from ingest import detect_events  # noqa: E402
from ingest.glitches import find_glitches  # noqa: E402


def _ringing(frequency, *, amplitude=20.0, noise=0.1, seed=0, jump=0.2, impact=0.15,
             duration=5.0):
    """One engagement (``amplitude`` N·m) at 2 s ringing at ``frequency`` (1 kHz)."""
    shape = pd.DataFrame({"amplitude": [amplitude], "frequency": [frequency], "impact": [impact],
                          "level_fraction": [0.4], "jump": [jump], "c": [0.2], "sign": [1.0]})
    return et.engagement_trace([2.0], shape, duration=duration, noise=noise, seed=seed)


@pytest.mark.parametrize("frequency", [170.0, 180.0, 190.0])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_an_engagement_ringing_at_180_hz_keeps_its_crests(frequency, seed):
    """At 1 kHz a clean engagement ringing at 170-190 Hz (5-6 samples a period) had its
    half-periods taken for bursts of 3 bad samples, 3 to 60 of them removed: 17.7 or 12.4 of
    its 20 N·m, flagged glitch_removed. The samples either side of each crest follow the
    oscillation through it; now none is removed and the peak is within 2 % of the noise-free
    one (the noise, 0.1 N·m, allows about 1 %)."""
    trace = _ringing(frequency, seed=seed)
    df = detect_events(trace.recording)
    assert len(df) == 1 and df.attrs["glitches"] == 0
    assert not df["glitch_removed"].iloc[0]
    assert df["amplitude_peak"].iloc[0] == pytest.approx(trace.truth["amplitude_peak"].iloc[0],
                                                         rel=0.02)


@pytest.mark.parametrize("seed", range(5))
def test_a_glitch_on_a_180_hz_ringing_engagement_is_still_removed(seed):
    """A 30 N·m glitch on the peak sample of the same engagement departs from the ringing's
    continuation on both sides: it alone is removed, bridged by that continuation (the
    straight line between its neighbours cut the crest it sat on: 12.3 of 20 N·m), and the
    peak is within 2.5 % of the true one (the peak sample is now the continuation from the
    samples after it, the samples before being the onset: one-sided, its noise is about
    twice the clean record's, up to 0.47 N·m over 20 seeds); without despiking the peak is
    12 % or more off, the fit failing."""
    trace = _ringing(180.0, seed=seed)
    rec = trace.recording
    data = rec.data.copy()
    peak = int(np.searchsorted(rec.time, trace.truth["peak_time"].iloc[0]))
    data.iloc[peak, data.columns.get_loc("torque")] += 30.0
    spiked = type(rec)(data, dict(rec.meta, processing=[], source="spiked.csv"))
    df = detect_events(spiked)
    assert len(df) == 1 and df.attrs["glitches"] == 1 and df["glitch_removed"].iloc[0]
    assert df["amplitude_peak"].iloc[0] == pytest.approx(trace.truth["amplitude_peak"].iloc[0],
                                                         rel=0.025)
    raw = detect_events(spiked, despike=False)
    assert abs(raw["amplitude_peak"].iloc[0] / trace.truth["amplitude_peak"].iloc[0] - 1) > 0.1


@pytest.mark.parametrize("size", [8.0, -8.0])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_glitch_smaller_than_the_ringing_is_found_alone(size, seed):
    """8 N·m single-sample glitches 20-119 ms into a 20 N·m engagement ringing at 180 Hz:
    the chord tests missed 6 of these 36 each way (on a flank a glitch can land next to its
    neighbour's value; on a crest it must be twice the crest's curvature), and a glitch in a
    crest's neighbourhood made that crest no pattern, so it went as a burst (17-18 crest
    samples removed with them). Now each is found from the ringing on both sides, which
    agree on where it should be, and the crests' patterns are judged with it bridged."""
    x0 = _ringing(180.0, seed=seed).recording.data["torque"].to_numpy()
    for pos in range(2020, 2120, 9):
        x = x0.copy()
        x[pos] += size
        assert find_glitches(x, 0.1, 8.0, width=3).tolist() == [pos], pos


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_burst_on_a_180_hz_ringing_is_found_alone(seed):
    """15 N·m bursts of two samples at the same places: the one 20 ms in was found, and took
    with it the crest 7-9 ms in, whose side held it (the crests were judged with only the
    single glitches bridged). Crests are now judged with the bursts found bridged too, and
    bursts are also found from the ringing on both sides."""
    x0 = _ringing(180.0, seed=seed).recording.data["torque"].to_numpy()
    for pos in range(2020, 2120, 9):
        x = x0.copy()
        x[pos:pos + 2] += 15.0
        assert find_glitches(x, 0.1, 8.0, width=3).tolist() == [pos, pos + 1], pos


@pytest.mark.parametrize("frequency", [100.0, 150.0, 200.0, 250.0, 300.0, 350.0, 400.0, 460.0])
def test_no_crest_of_a_mode_below_046_of_the_rate_is_a_glitch(frequency):
    """Where the boundary lies (docs/amplitude.md): engagements ringing at up to 0.46 of the
    sample rate, at 0.02-0.5 N·m of noise, short and long decays, with and without a jump,
    five seeds each: no sample of any taken for a glitch (before, every record from 180 Hz up
    lost crests). At 0.47 and 0.48 of the rate 1 of these 45 records still loses one (the
    recurrence's prediction carries 2.4 times a sample's noise there)."""
    for seed in range(5):
        for noise in (0.02, 0.1, 0.5):
            for jump, impact in ((0.2, 0.15), (0.0, 0.05), (0.5, 0.3)):
                trace = _ringing(frequency, noise=noise, seed=seed, jump=jump, impact=impact,
                                 duration=3.0)
                x = trace.recording.data["torque"].to_numpy()
                assert len(find_glitches(x, noise, 8.0, width=3)) == 0, (seed, noise, jump)


@pytest.mark.parametrize("period", [4, 5, 8])
def test_a_train_of_glitches_is_still_removed(period):
    """Spikes every 4th sample or further apart follow no damped sinusoid: every one is
    found. (Every 2nd or 3rd sample they are exactly a level plus a line at half or a third
    of the rate, and are taken for one: docs/amplitude.md.)"""
    x = np.random.default_rng(0).normal(0.0, 0.1, 4000)
    spikes = np.arange(1000, 1100, period)
    x[spikes] += 10.0
    assert np.array_equal(find_glitches(x, 0.1, 8.0, width=3), spikes)


def test_a_train_every_third_sample_is_taken_for_a_mode():
    """The limit stated in docs/amplitude.md: a spike every third sample is a level plus a
    sinusoid at a third of the rate, sample for sample; it is left in."""
    x = np.random.default_rng(0).normal(0.0, 0.1, 4000)
    x[np.arange(1000, 1100, 3)] += 10.0
    assert len(find_glitches(x, 0.1, 8.0, width=3)) == 0


def _passes_the_chord_tests(x, i, lim):
    """The single-sample tests of find_glitches' docstring, written out for sample ``i``:
    ``lim`` from the median of three, curving no more than a spike, neighbours closer to each
    other than to it."""
    d1 = x[i] - 0.5 * (x[i - 1] + x[i + 1])
    d2 = x[i] - 0.5 * (x[i - 2] + x[i + 2])
    return bool(abs(x[i] - np.median(x[i - 1:i + 2])) > lim and abs(d2) < 2.0 * abs(d1)
                and np.sign(d1) == np.sign(d2) and abs(x[i + 1] - x[i - 1]) < abs(d1))


@pytest.mark.parametrize("frequency", [12.0, 30.0, 48.0])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_glitch_on_a_10_to_50_hz_engagement_is_not_taken_for_a_coarse_modes_crest(frequency,
                                                                                    seed):
    """10-sigma glitches 0-0.5 s into a 1.8 N·m engagement at 0.1 N·m of noise (25 dB),
    ringing at Fig. 12's 10-50 Hz: 6-11 of the 79-88 of 100 that the chord tests find were
    kept, the pattern test's recurrence, fitted to 12 near-straight samples, passing
    within the threshold of them (docs/amplitude.md). The pattern test now needs the reading
    around the sample to ring in the high band, as a coarsely sampled mode does: every glitch
    the chord tests find is removed, nothing else. The crests of a mode at 180 and 250 Hz
    (half-periods of 3 samples, and single crests, that pass the chord tests) are still
    kept."""
    x0 = _ringing(frequency, amplitude=1.8, seed=seed).recording.data["torque"].to_numpy()
    by_chord = 0
    for k, pos in enumerate(range(2000, 2500, 5)):
        x = x0.copy()
        x[pos] += (-1.0) ** k
        found = find_glitches(x, 0.1, 8.0, width=3).tolist()
        assert found in ([], [pos]), pos
        if _passes_the_chord_tests(x, pos, 0.8):
            by_chord += 1
            assert found == [pos], pos
    assert by_chord >= 50
    for coarse in (180.0, 250.0):
        x = _ringing(coarse, seed=seed).recording.data["torque"].to_numpy()
        assert len(find_glitches(x, 0.1, 8.0, width=3)) == 0, coarse
    # (at 250 Hz the single crests pass the chord tests: the pattern test is what keeps them)
    assert any(_passes_the_chord_tests(x, i, 0.8) for i in range(2, len(x) - 2))
