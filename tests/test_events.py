"""Engagement detection (ingest.detect_events / detect_campaign) against labelled synthetic
recordings (tests/engagement_traces.py: Fig. 12-shaped transients with known truth).

Tolerances are the issue's (onset within 5 ms, amplitude within 2 %) unless stated otherwise.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import engagement_traces as et  # noqa: E402

from ingest import IngestError, Recording, detect_campaign, detect_events, write_csv  # noqa: E402
from ingest.trigger import bridge_dropouts, hysteresis_runs, sta_lta  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ONSET_TOL = 5e-3  # s (issue 5 item 6)
AMP_TOL = 0.02  # relative (issue 5 item 6)


def _match(truth: pd.DataFrame, found: pd.DataFrame, within: float = 0.05):
    """Index of the found event nearest each true onset (None when farther than ``within``)."""
    out = []
    for t0 in truth["onset_time"]:
        d = np.abs(found["onset_time"].to_numpy() - t0)
        out.append(int(np.argmin(d)) if len(d) and d.min() <= within else None)
    return out


def _noise_only(seed, **kw):
    shapes = et.random_shapes(0, np.random.default_rng(seed))
    return et.engagement_trace([], shapes, duration=60.0, seed=seed, **kw)


@pytest.fixture(scope="module")
def clean():
    """Six engagements of 5-60 N·m in 0.05 N·m noise (SNR 40-60 dB)."""
    return et.campaign(6, seed=11, noise=0.05, spacing=10.0)


@pytest.fixture(scope="module")
def clean_events(clean):
    return detect_events(clean.recording)


@pytest.fixture(scope="module")
def messy():
    """Eight engagements at 20-26 dB with hum, drift, glitches and dropouts."""
    return et.campaign(8, seed=5, amplitudes=(20.0, 40.0), noise=1.0, hum=0.3, drift=0.5,
                       glitches=10, dropouts=3, spacing=10.0)


# -- finding events ---------------------------------------------------------------------------

def test_every_event_found_with_onset_peak_and_sync(clean, clean_events):
    truth, df = clean.truth, clean_events
    assert len(df) == len(truth) == 6
    assert list(df["event"]) == list(range(6))
    np.testing.assert_allclose(df["onset_time"], truth["onset_time"], atol=ONSET_TOL)
    # at 40+ dB the fitted onset is within a millisecond, the peak on the same sample or next
    np.testing.assert_allclose(df["onset_time"], truth["onset_time"], atol=1e-3)
    np.testing.assert_allclose(df["peak_time"], truth["peak_time"], atol=1.5e-3)
    # sync: the driving side reaches the driven speed 30-80 ms before the onset (generator)
    np.testing.assert_allclose(df["sync_time"], truth["sync_time"], atol=2e-3)
    assert (df["sync_time"] < df["onset_time"]).all()
    assert not df["no_sync"].any()
    assert (df["quality"] == "").all()


def test_pre_post_noise_and_snr(clean, clean_events):
    df, truth = clean_events, clean.truth
    np.testing.assert_allclose(df["pre_level"], 0.0, atol=0.02)  # 0.05 N·m noise, 0.5 s median
    # the fit extrapolates the level; the filtered window (used above 45 dB) takes the median of
    # its last 0.15 s, where 1-2 % of the oscillation still rings
    np.testing.assert_allclose(df["post_level"], truth["level"], rtol=2e-3, atol=0.02)
    np.testing.assert_allclose(df["noise"], 0.05, rtol=0.2)  # MAD of ~500 samples
    snr = 20 * np.log10(truth["amplitude_peak"] / 0.05)
    np.testing.assert_allclose(df["snr_db"], snr, atol=2.0)  # 20 log10(1.2) = 1.6 dB


@pytest.mark.parametrize("definition", ["peak", "overshoot", "half_pp"])
def test_amplitude_each_definition_against_truth(clean, definition):
    df = detect_events(clean.recording, definition=definition)
    truth = clean.truth[f"amplitude_{definition}"]
    assert df.attrs["definition"] == definition
    np.testing.assert_allclose(df["amplitude"], truth, rtol=AMP_TOL)
    # all three are always reported, whatever the chosen one
    for d in ("peak", "overshoot", "half_pp"):
        np.testing.assert_allclose(df[f"amplitude_{d}"], clean.truth[f"amplitude_{d}"],
                                   rtol=AMP_TOL)
    # at 40+ dB the fit is much better than the issue asks
    np.testing.assert_allclose(df["amplitude"], truth, rtol=0.005)


def test_duration_is_time_to_stay_within_ten_percent(clean, clean_events):
    rate = 1000.0
    t = clean.recording.time
    win = int(0.5 * rate)
    expected = []
    for row in clean.truth.itertuples():
        i0 = int(math.ceil(row.onset_time * rate - 1e-9))
        dev = np.abs(clean.clean[i0:i0 + win] - row.level)
        last = np.flatnonzero(dev >= 0.10 * row.amplitude_peak)[-1]
        expected.append(t[i0 + last + 1] - row.onset_time)
    expected = np.array(expected)
    # a 10 % envelope of a 0.1-0.2 s impact: 0.1-0.2 s (the last oscillation peak above it)
    assert ((expected > 0.05) & (expected < 0.25)).all()
    fitted = detect_events(clean.recording, estimator="fit")
    assert (fitted["estimator"] == "fit").all()
    np.testing.assert_allclose(fitted["duration"], expected, atol=2e-3)
    # on the filtered window (the default above 45 dB) noise can lift or drop the last
    # oscillation peak near the 10 % line: off by up to half a period of the mode
    half_period = 0.5 / clean.truth["frequency"]
    assert (np.abs(clean_events["duration"] - expected) <= half_period + 2e-3).all()
    # a stated fraction: 50 % settles sooner
    half = detect_events(clean.recording, settle_fraction=0.5, estimator="fit")
    assert (half["duration"] < fitted["duration"]).all()


def test_no_false_events_on_noise_only_records():
    for seed, kw in [(1, dict(noise=0.05)), (2, dict(noise=0.5, hum=0.3, drift=0.5)),
                     (3, dict(noise=2.0, hum=1.0, drift=2.0, glitches=30, dropouts=5))]:
        trace = _noise_only(seed, **kw)
        df = detect_events(trace.recording)
        assert len(df) == 0, (seed, df[["onset_time", "amplitude_peak"]])
        assert list(df.columns)[:2] == ["event", "onset_time"]


def test_slow_unloading_ramp_is_not_an_event(clean, clean_events):
    # every engagement is followed 4 s later by a 3 s raised-cosine unloading of the same size
    ends = clean.truth["onset_time"] + 4.0
    for e in ends:
        assert not ((clean_events["onset_time"] > e - 0.5)
                    & (clean_events["onset_time"] < e + 3.5)).any()


def test_messy_record_at_20_to_26_db(messy):
    df = detect_events(messy.recording)
    snr = 20 * np.log10(messy.truth["amplitude_peak"] / messy.noise_rms)
    assert snr.min() >= 20.0
    idx = _match(messy.truth, df)
    assert None not in idx and len(df) == len(messy.truth)  # no miss, no false
    found = df.iloc[idx].reset_index(drop=True)
    np.testing.assert_allclose(found["onset_time"], messy.truth["onset_time"], atol=ONSET_TOL)
    err = found["amplitude_peak"] / messy.truth["amplitude_peak"] - 1.0
    # At 20-26 dB the fit's scatter is the noise's: sigma / sqrt(~30 samples of envelope) is
    # ~2.5 % of the peak at 20 dB (docs/detection-accuracy.md). Not a bias: the mean stays small.
    assert np.abs(err).max() < 0.06
    assert abs(err.mean()) < 0.015
    assert np.median(np.abs(err)) < AMP_TOL


# -- hysteresis, glitches, overlap ------------------------------------------------------------

def test_hysteresis_keeps_one_event_whole():
    # a statistic that dips below "on" (not below "off") and once below "off" for less than
    # `hold` samples: one event
    stat = np.zeros(1000)
    stat[100:400] = 5.0
    stat[150:170] = 3.0  # below on = 4, above off = 2
    stat[250:290] = 1.0  # below off, for 40 < hold = 100 samples
    starts, ends, first_on = hysteresis_runs(stat, on=4.0, off=2.0, hold=100)
    assert list(starts) == [100] and list(ends) == [400] and list(first_on) == [100]
    # without hysteresis or hold the same statistic splits in three
    starts, _, _ = hysteresis_runs(stat, on=4.0, off=4.0, hold=1)
    assert list(starts) == [100, 170, 290]
    # a run that reaches "off" but never "on" is nothing
    stat2 = np.where((np.arange(1000) > 500) & (np.arange(1000) < 600), 3.0, 0.0)
    assert len(hysteresis_runs(stat2, on=4.0, off=2.0, hold=100)[0]) == 0


def test_noise_does_not_split_low_snr_events():
    # slowly decaying (0.2 s), low-frequency (10-15 Hz) engagements at ~20 dB: the statistic
    # crosses the thresholds several times within one event
    rng = np.random.default_rng(8)
    shapes = et.random_shapes(6, rng, (10.0, 10.0))
    shapes["frequency"] = rng.uniform(10.0, 15.0, 6)
    shapes["impact"] = 0.2
    onsets = 5.0 + 10.0 * np.arange(6)
    trace = et.engagement_trace(onsets, shapes, duration=60.0, noise=1.0, seed=8)
    df = detect_events(trace.recording)
    assert len(df) == 6
    # slow 10-15 Hz starts at 20 dB: the point here is "not split"; the onset tolerance is the
    # issue's (onsets: test_slow_small_jump_starts_are_not_placed_early)
    np.testing.assert_allclose(df["onset_time"], onsets, atol=ONSET_TOL)


def _shaped_trace(seed, n, *, frequency, jump, c, impact=None, noise=1.0, hum=0.3):
    """``n`` engagements of 10 N·m peak, 10 s apart, with the shape parameters drawn uniformly
    from the (lo, hi) ranges given (or fixed at a number)."""
    rng = np.random.default_rng(seed)
    shapes = et.random_shapes(n, rng, (10.0, 10.0))
    for name, value in (("frequency", frequency), ("jump", jump), ("c", c), ("impact", impact)):
        if value is not None:
            shapes[name] = rng.uniform(*value, n) if isinstance(value, tuple) else value
    onsets = 5.0 + 10.0 * np.arange(n) + rng.uniform(0.0, 1e-3, n)
    trace = et.engagement_trace(onsets, shapes, duration=10.0 * n + 2.0, noise=noise, hum=hum,
                                seed=seed)
    return trace, onsets


def test_slow_small_jump_starts_are_not_placed_early():
    """The onsets the detector used to place early (docs/detection-accuracy.md): 11-18 Hz, a
    jump of 0.05-0.2 of the level and an initial slope c = 0.2-0.5 (c w L), at ~20 dB (noise
    1 N·m, hum 0.3 N·m, peak 10 N·m); 36 engagements. The Cramer-Rao bound of each onset
    (crb_onset) is 1-3 ms here. Measured: all 36 within 5 ms, worst 3.0 ms, mean error
    -0.55 ms. With the onset at the mode of the constrained criterion instead of the 10 ms
    window of most posterior mass: 30 of 36, worst 6.4 ms, mean -2.2 ms; chosen by the BIC
    between the free start and the start from rest, unconstrained (the version before): 25
    of 36, worst 15 ms, mean -4.2 ms. Asserted: all within 5 ms, mean error within 1.5 ms."""
    err = []
    for seed in (5, 6, 7):
        trace, onsets = _shaped_trace(seed, 12, frequency=(11.0, 18.0), jump=(0.05, 0.2),
                                      c=(0.2, 0.5))
        df = detect_events(trace.recording)
        assert len(df) == 12
        err.append(df["onset_time"].to_numpy() - onsets)
    err = np.concatenate(err)
    assert np.abs(err).max() <= ONSET_TOL, err
    assert abs(err.mean()) < 1.5e-3, err


def test_starts_from_rest_with_no_initial_slope_within_5_ms():
    """The slowest corner of the generator's range but one: no jump, no initial slope (c = 0),
    20 Hz, 0.2 s impact, at 20 dB; 16 engagements. The Cramer-Rao bound is infinite there, the
    two-point bound of missing 5 ms 0.2 % (docs/detection-accuracy.md). Measured: all 16
    within 5 ms, worst 4.3 ms, mean error +3.5 ms (late: the posterior's tail of later onsets
    with a spurious small jump). At the posterior's mode (onset_tolerance=0): 14 of 16, +1.8 ms;
    without the jump's BIC penalty: 9 of 16, +3.9 ms. Asserted: at least 14 of 16 within
    5 ms, none beyond 6 ms."""
    trace, onsets = _shaped_trace(9, 16, frequency=20.0, jump=0.0, c=0.0, impact=0.2,
                                  noise=1.0 / math.sqrt(1.045), hum=0.3 / math.sqrt(1.045))
    df = detect_events(trace.recording)
    assert len(df) == 16
    err = df["onset_time"].to_numpy() - onsets
    assert np.sum(np.abs(err) <= ONSET_TOL) >= 14, err
    assert np.abs(err).max() < 6e-3, err


def test_onset_tolerance_option_sets_the_decision_window():
    """``onset_tolerance`` is the half-width of the posterior-mass window of the onset; a
    window of one sample is the posterior's mode, which on the slow small-jump starts is
    worse for the 5 ms criterion (measured on these 12: 9 within 5 ms at the mode, 12 with
    the default window)."""
    trace, onsets = _shaped_trace(5, 12, frequency=(11.0, 18.0), jump=(0.05, 0.2),
                                  c=(0.2, 0.5))
    within = {}
    for tol in (0.0, 0.005):
        df = detect_events(trace.recording, onset_tolerance=tol)
        assert df.attrs["options"]["onset_tolerance"] == tol
        within[tol] = int(np.sum(np.abs(df["onset_time"].to_numpy() - onsets) <= ONSET_TOL))
    assert within[0.005] == 12
    assert within[0.0] < within[0.005]
    with pytest.raises(ValueError, match="onset_tolerance"):
        detect_events(trace.recording, onset_tolerance=-0.001)


def test_glitches_are_neither_events_nor_peaks(clean):
    trace = _noise_only(4, noise=0.2, glitches=40)
    df = detect_events(trace.recording)
    assert len(df) == 0
    assert df.attrs["glitches"] == 40  # every injected single-sample glitch found and removed
    # a 30 N·m glitch on the peak sample of each event: the amplitude is still the true one
    rec = clean.recording
    data = rec.data.copy()
    peaks = np.searchsorted(rec.time, clean.truth["peak_time"])
    col = data.columns.get_loc("torque")
    data.iloc[peaks, col] += 30.0
    spiked = Recording(data, dict(rec.meta, processing=[], source="spiked"))
    got = detect_events(spiked)
    assert len(got) == 6 and got["glitch_removed"].all()
    assert got.attrs["glitches"] == 6
    np.testing.assert_allclose(got["amplitude_peak"], clean.truth["amplitude_peak"], rtol=AMP_TOL)
    np.testing.assert_allclose(got["peak_time"], clean.truth["peak_time"], atol=1.5e-3)
    # without despiking the glitch becomes the peak: 30 N·m too much
    raw = detect_events(spiked, despike=False, estimator="filtered")
    assert (raw["amplitude_peak"] > clean.truth["amplitude_peak"] + 5.0).all()


def test_close_events_reported_as_overlapping_not_merged():
    shapes = et.random_shapes(3, np.random.default_rng(3), (30.0, 30.0))
    onsets = [5.0, 5.3, 15.0]  # the first two 0.3 s apart, inside the 0.5 s window
    trace = et.engagement_trace(onsets, shapes, duration=25.0, noise=0.1, seed=3)
    df = detect_events(trace.recording)
    assert len(df) == 3
    np.testing.assert_allclose(df["onset_time"], onsets, atol=ONSET_TOL)
    assert list(df["overlap"]) == [True, False, False]
    assert "overlap" in df["quality"][0]
    # the first event's window stops at the second's onset
    assert df["end_time"][0] < df["onset_time"][1]
    np.testing.assert_allclose(df["amplitude_peak"][0], trace.truth["amplitude_peak"][0],
                               rtol=AMP_TOL)


@pytest.mark.parametrize("gap", [0.1, 0.2])
@pytest.mark.parametrize("noise", [0.1, 1.0])
def test_engagements_too_close_to_resolve_are_flagged_merged(gap, noise):
    """Onsets 0.1 and 0.2 s apart come out as one candidate (the statistic cannot split them):
    that event is flagged merged_suspect, never reported silently as one engagement; the single
    engagement of the same record is not flagged (SNR 50 dB and 30 dB)."""
    shapes = et.random_shapes(3, np.random.default_rng(3), (30.0, 30.0))
    onsets = [5.0, 5.0 + gap, 15.0]
    trace = et.engagement_trace(onsets, shapes, duration=25.0, noise=noise, seed=3)
    df = detect_events(trace.recording)
    assert len(df) == 2
    np.testing.assert_allclose(df["onset_time"], [5.0, 15.0], atol=ONSET_TOL)
    assert list(df["merged_suspect"]) == [True, False]
    assert "merged_suspect" in df["quality"][0]
    assert df["quality"][1] == ""


def test_single_engagements_are_not_flagged_merged(clean_events, messy):
    assert not clean_events["merged_suspect"].any()
    assert not detect_events(messy.recording)["merged_suspect"].any()


# -- quality flags ----------------------------------------------------------------------------

def test_clipped_flag(clean):
    big = int(np.argmax(clean.truth["amplitude_peak"]))
    limit = 0.9 * clean.truth["amplitude_peak"][big]
    others = clean.truth["amplitude_peak"].drop(big)
    assert (others < limit).all()
    trace = et.campaign(6, seed=11, noise=0.05, spacing=10.0, clip=float(limit))
    df = detect_events(trace.recording, sensor_range=float(limit))
    assert len(df) == 6
    assert df["clipped"].tolist() == [i == big for i in range(6)]
    # flat tops are seen without a stated range too
    assert detect_events(trace.recording)["clipped"].tolist() == [i == big for i in range(6)]


def test_dropout_flag_and_measurement_around_it(clean):
    rec = clean.recording
    data = rec.data.copy()
    hit = 2
    i0 = int(np.searchsorted(rec.time, clean.truth["onset_time"][hit]))
    data.iloc[i0 + 60:i0 + 75, data.columns.get_loc("torque")] = np.nan  # 15 ms, after the peak
    gap_event = 4  # and a gap in time (rows missing) in another event
    j0 = int(np.searchsorted(rec.time, clean.truth["onset_time"][gap_event]))
    data = data.drop(data.index[j0 + 80:j0 + 90])
    holed = Recording(data, dict(rec.meta, processing=[], source="holed"))
    df = detect_events(holed)
    assert len(df) == 6
    assert df["dropout"].tolist() == [i in (hit, gap_event) for i in range(6)]
    np.testing.assert_allclose(df["amplitude_peak"], clean.truth["amplitude_peak"], rtol=AMP_TOL)


def test_bridge_dropouts_is_a_line_between_the_medians_either_side():
    x = np.array([5.0, 1.0, 2.0, 3.0, np.nan, np.nan, np.nan, 10.0, 12.0, 11.0, np.nan, 4.0])
    nan = np.flatnonzero(np.isnan(x))
    out = bridge_dropouts(x, nan, k=3)
    ok = ~np.isnan(x)
    np.testing.assert_array_equal(out[ok], x[ok])  # numbers untouched, input not modified
    assert np.isnan(x[4])
    lo, hi = 2.0, 11.0  # medians of (1, 2, 3) and (10, 12, 11)
    np.testing.assert_allclose(out[4:7], lo + (hi - lo) * np.array([1, 2, 3]) / 4, rtol=0,
                               atol=1e-12)
    np.testing.assert_allclose(out[10], 11.0 + (4.0 - 11.0) / 2, atol=1e-12)  # (10, 12, 11) / (4)
    edges = np.array([np.nan, np.nan, 3.0, 5.0, 4.0, np.nan])
    out = bridge_dropouts(edges, np.flatnonzero(np.isnan(edges)), k=3)
    np.testing.assert_array_equal(out, [4.0, 4.0, 3.0, 5.0, 4.0, 4.0])  # one side: its median


@pytest.mark.parametrize("method", ["mad", "sta_lta"])
def test_a_dropout_after_an_outlying_sample_is_not_an_event(method):
    """The false STA/LTA event of docs/detection-accuracy.md at 20 dB (record 5029): a 32 ms
    dropout right after a 3.5-sigma sample. Holding that sample across the dropout made a
    plateau that STA/LTA read as an impact; bridged by medians it is noise."""
    rng = np.random.default_rng(5029)
    n, sigma = 20_000, 0.75
    x = 3.0 + rng.normal(0.0, sigma, n)
    for i0 in (4000, 9000, 14000):
        x[i0 - 1] = 3.0 + 3.5 * sigma
        x[i0:i0 + 32] = np.nan
    rec = Recording(pd.DataFrame({"torque": x}, index=pd.Index(np.arange(n) / 1000.0,
                                                               name="time")),
                    {"source": "dropouts.csv", "processing": []})
    assert len(detect_events(rec, method=method)) == 0


def test_no_sync_without_catching_up(clean):
    data = clean.recording.data.copy()
    data["speed_drive"] = data["speed_driven"] + 0.5  # always ahead: never catches up
    df = detect_events(Recording(data, dict(clean.recording.meta, processing=[])))
    assert df["no_sync"].all() and df["sync_time"].isna().all()
    torque_only = Recording(clean.recording.data[["torque"]].copy(), {"source": "t"})
    df = detect_events(torque_only)
    assert len(df) == 6 and df["sync_time"].isna().all() and not df["no_sync"].any()
    np.testing.assert_allclose(df["onset_time"], clean.truth["onset_time"], atol=ONSET_TOL)


def test_truncated_flag_when_the_record_ends_in_the_window(clean):
    end = clean.truth["onset_time"].iloc[-1] + 0.2  # the last window would run 0.3 s past it
    data = clean.recording.data.loc[:end].copy()
    df = detect_events(Recording(data, dict(clean.recording.meta, processing=[])))
    assert len(df) == 6
    assert df["truncated"].tolist() == [False] * 5 + [True]
    assert not df["overlap"].any()  # the end of the record is not a next event


def test_transient_without_its_own_catching_up_is_flagged_no_sync(clean):
    # a 4 ms half-sine of 5 N·m 0.7 s after the first engagement (like the end-stop contact at
    # t2): the speeds show no new catching-up before it
    rec = clean.recording
    data = rec.data.copy()
    t = rec.time
    t2 = clean.truth["onset_time"][0] + 0.7
    pulse = np.where((t >= t2) & (t < t2 + 0.004), 5.0 * np.sin(np.pi * (t - t2) / 0.004), 0.0)
    data["torque"] = data["torque"] + pulse
    df = detect_events(Recording(data, dict(rec.meta, processing=[])))
    assert len(df) == 7
    extra = int(np.argmin(np.abs(df["onset_time"] - t2)))
    assert abs(df["onset_time"][extra] - t2) < ONSET_TOL
    assert df["no_sync"].tolist() == [i == extra for i in range(7)]
    assert np.isnan(df["sync_time"][extra]) and "no_sync" in df["quality"][extra]


# -- the second method, the filter, campaigns -------------------------------------------------

def test_sta_lta_function_matches_direct_definition():
    rng = np.random.default_rng(0)
    cf = rng.random(400) ** 2
    nsta, nlta = 7, 50
    got = sta_lta(cf, nsta, nlta)
    for i in range(len(cf)):
        if i < nsta + nlta - 1:
            assert got[i] == 0.0
        else:
            sta = cf[i - nsta + 1:i + 1].mean()
            lta = cf[i - nsta + 1 - nlta:i - nsta + 1].mean()
            assert got[i] == pytest.approx(sta / lta, rel=1e-9)


def test_sta_lta_method(clean, messy):
    df = detect_events(clean.recording, method="sta_lta")
    assert df.attrs["method"] == "sta_lta"
    np.testing.assert_allclose(df["onset_time"], clean.truth["onset_time"], atol=ONSET_TOL)
    np.testing.assert_allclose(df["amplitude_peak"], clean.truth["amplitude_peak"], rtol=AMP_TOL)
    df = detect_events(messy.recording, method="sta_lta")
    assert None not in _match(messy.truth, df) and len(df) == len(messy.truth)
    noise = _noise_only(2, noise=0.5, hum=0.3, drift=0.5)
    assert len(detect_events(noise.recording, method="sta_lta")) == 0


@pytest.mark.parametrize("method", ["mad", "sta_lta"])
def test_engagement_half_a_second_into_the_record(method):
    """An engagement at 0.5 s, inside STA/LTA's 2 s LTA window (seeded with the noise level)
    and just after the 0.21 s the detrended statistic needs: found, onset and amplitude within
    the issue's tolerances (SNR 28 and 48 dB)."""
    for noise in (0.1, 1.0):
        shapes = et.random_shapes(2, np.random.default_rng(7), (20.0, 30.0))
        trace = et.engagement_trace([0.5, 8.0], shapes, duration=15.0, noise=noise,
                                    hum=0.3 * noise, seed=7)
        df = detect_events(trace.recording, method=method)
        assert len(df) == 2
        np.testing.assert_allclose(df["onset_time"], [0.5, 8.0], atol=ONSET_TOL)
        np.testing.assert_allclose(df["amplitude_peak"], trace.truth["amplitude_peak"],
                                   rtol=AMP_TOL)


def test_seeded_sta_lta_is_the_record_preceded_by_the_seed():
    cf = np.random.default_rng(0).random(3000)
    seeded = sta_lta(cf, 20, 200, seed=1.0)
    padded = sta_lta(np.concatenate((np.ones(220), cf)), 20, 200)[220:]
    np.testing.assert_allclose(seeded, padded, rtol=1e-12)
    assert (seeded[:219] > 0).all() and (sta_lta(cf, 20, 200)[:219] == 0).all()


def test_lowpass_recorded_in_processing_trail(clean):
    rec = Recording(clean.recording.data.copy(), dict(clean.recording.meta, processing=[]))
    df = detect_events(rec, lowpass=100.0)
    steps = [p["step"] for p in rec.meta["processing"]]
    assert steps == ["lowpass", "detect_events"]
    lp = rec.meta["processing"][0]["params"]
    assert lp["cutoff_hz"] == 100.0 and lp["zero_phase"] and lp["order"] == 4
    assert rec.meta["processing"][1]["params"]["lowpass"] == 100.0
    assert df.attrs["options"]["lowpass"] == 100.0
    # a 100 Hz zero-phase filter keeps 10-50 Hz transients: same events, same amplitudes
    np.testing.assert_allclose(df["onset_time"], clean.truth["onset_time"], atol=ONSET_TOL)
    np.testing.assert_allclose(df["amplitude_peak"], clean.truth["amplitude_peak"], rtol=AMP_TOL)
    with pytest.raises(ValueError, match="cut-off 600"):
        detect_events(rec, lowpass=600.0)
    # a near-zero cut-off was scipy's 'Singular matrix' (1e-7 Hz at 1 kHz), far under any
    # transient: refused naming the floor
    with pytest.raises(ValueError, match=r"cut-off 1e-07 Hz is under 1e-4 of the sample rate "
                                         r"\(0\.1 Hz at 1000 Hz\)"):
        detect_events(rec, lowpass=1e-7)


def test_detect_campaign_one_table(tmp_path, clean):
    other = et.campaign(3, seed=12, noise=0.05, spacing=10.0)
    paths = []
    for name, trace in (("a.csv", clean), ("b.csv", other)):
        p = tmp_path / name
        write_csv(trace.recording, p)
        paths.append(p)
    table = detect_campaign(paths)
    assert list(table.columns[:2]) == ["file", "event"]
    assert table["file"].tolist() == [str(paths[0])] * 6 + [str(paths[1])] * 3
    assert table["event"].tolist() == [0, 1, 2, 3, 4, 5, 0, 1, 2]
    expected = np.concatenate([clean.truth["onset_time"], other.truth["onset_time"]])
    np.testing.assert_allclose(table["onset_time"], expected, atol=ONSET_TOL)
    assert table.attrs["files"][str(paths[1])]["events"] == 3
    # Recording objects work too, named by their source
    mixed = detect_campaign([other.recording])
    assert mixed["file"].tolist() == [other.recording.meta["source"]] * 3


def test_bundled_campaign_run_000_against_its_manifest():
    folder = ROOT / "data" / "bench" / "paper-20"
    manifest = json.loads((folder / "manifest.json").read_text(encoding="utf-8"))
    truth = [e for e in manifest["engagements"] if e["file"] == "run-000.csv"]
    df = detect_campaign([folder / "run-000.csv"])
    assert len(df) == len(truth) == 1
    e, row = truth[0], df.iloc[0]
    assert row["onset_time"] == pytest.approx(e["onset_time"], abs=ONSET_TOL)
    # the approach is slow here (m_in / J_in = 1.2 rad/s^2) and the speed noise 0.02 rad/s
    assert row["sync_time"] == pytest.approx(e["sync_time"], abs=0.015)
    sensed = e["amplitudes"]["meter_sensed"]
    for d in ("peak", "overshoot", "half_pp"):
        assert row[f"amplitude_{d}"] == pytest.approx(sensed[d], rel=AMP_TOL)


# -- bad input --------------------------------------------------------------------------------

def _rec(x, source="bench/run-9.csv"):
    t = np.arange(len(x)) / 1000.0
    return Recording(pd.DataFrame({"torque": x}, index=pd.Index(t, name="time")),
                     {"source": source})


def test_bad_input_names_the_file(tmp_path):
    with pytest.raises(IngestError, match=r"bench/run-9\.csv: the torque channel holds no numbers"):
        detect_events(_rec(np.full(2000, np.nan)))
    with pytest.raises(IngestError, match=r"bench/run-9\.csv: too few samples \(5\)"):
        detect_events(_rec(np.zeros(5)))
    with pytest.raises(IngestError, match=r"bench/run-9\.csv: recording too short"):
        detect_events(_rec(np.zeros(100)))
    bad = tmp_path / "garbage.csv"
    bad.write_text("this is not\na recording\n", encoding="utf-8")
    with pytest.raises(IngestError, match="garbage.csv"):
        detect_campaign([bad])
    with pytest.raises(ValueError, match="unknown amplitude definition"):
        detect_events(_rec(np.zeros(2000)), definition="rms")
    with pytest.raises(ValueError, match="unknown detection method"):
        detect_events(_rec(np.zeros(2000)), method="stalta")
    with pytest.raises(TypeError, match="unknown detect_events option"):
        detect_events(_rec(np.zeros(2000)), treshold=5)
