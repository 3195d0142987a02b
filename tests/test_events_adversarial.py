"""``ingest.detect_events`` on recordings it was not designed around: constant, noise-free and
quantised readings, engagements at the very start of the record, bursts of a few bad samples,
engagements closer than the window. Each test names what a user saw before the fix it guards.

Recordings are built with numpy (and ``tests/engagement_traces.py`` for the engagement shape);
tolerances are the issue's (onset 5 ms, amplitude 2 %) unless stated.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import engagement_traces as et  # noqa: E402

from ingest import Recording, detect_events  # noqa: E402



def _rec(x, rate=1000.0):
    x = np.asarray(x, dtype=np.float64)
    t = np.arange(len(x)) / rate
    return Recording(pd.DataFrame({"torque": x}, index=pd.Index(t, name="time")),
                     {"source": "adversarial.csv", "nominal_rate": rate})


def _one(t0, duration, *, amplitude=20.0, noise=0.1, rate=1000.0, seed=0, frequency=25.0, **kw):
    """One Fig. 12-like engagement (25 Hz, 0.15 s impact, 20 % jump) at ``t0``."""
    shape = pd.DataFrame({"amplitude": [amplitude], "frequency": [frequency], "impact": [0.15],
                          "level_fraction": [0.4], "jump": [0.2], "c": [0.2], "sign": [1.0]})
    return et.engagement_trace([t0], shape, duration=duration, rate=rate, noise=noise, seed=seed,
                               **kw)


# -- constant, noise-free and quantised readings ----------------------------------------------

@pytest.mark.parametrize("level", [0.1, 1234.567, -3.3e4, 1e5 + 0.1])
@pytest.mark.parametrize("n", [5_000, 200_000])
def test_a_constant_torque_has_no_event(level, n):
    """A constant reading at an offset that float64 does not hold exactly made 3-5 events of
    amplitude 0 (the cumulative sum's rounding, ~1e-13, against a zero spread)."""
    df = detect_events(_rec(np.full(n, level)))
    assert len(df) == 0


def test_a_noise_free_engagement_is_one_event():
    """A noise-free engagement (a model trace, a simulation without noise) gave a second
    event 2.6 s later, in the 1e-16 tail of its decay."""
    trace = _one(2.0, 5.0, noise=0.0)
    df = detect_events(trace.recording)
    assert len(df) == 1
    assert df["onset_time"].iloc[0] == pytest.approx(2.0, abs=1e-3)
    assert df["amplitude_peak"].iloc[0] == pytest.approx(20.0, rel=1e-3)


@pytest.mark.parametrize("sd", [0.2, 0.4])
def test_a_quiet_quantised_reading_has_no_event(sd):
    """Noise below the reading's step (an ADC count of 1 N·m, noise 0.2-0.4 counts): the MAD
    is 0 and single-count flips were events (64 false events in 20 s at 0.2 counts)."""
    x = np.round(np.random.default_rng(1).normal(0.0, sd, 20_000))
    df = detect_events(_rec(x))
    assert len(df) == 0
    assert df.attrs["noise_sigma"] == pytest.approx(1.0 / np.sqrt(12.0), rel=1e-9)


def test_resolution_only_of_a_quantised_reading():
    from ingest.trigger import resolution

    rng = np.random.default_rng(0)
    assert resolution(np.diff(np.round(rng.normal(0, 0.2, 10_000)))) == 1.0
    assert resolution(np.diff(np.round(rng.normal(0, 3.0, 10_000), 2))) == pytest.approx(0.01)
    assert resolution(np.diff(rng.normal(0, 1.0, 10_000))) == 0.0  # continuous
    step = np.r_[np.zeros(3000), np.full(3000, 10.0)]
    assert resolution(np.diff(step)) == 0.0  # one difference is signal, not a step of the ADC


def test_a_quantised_engagement_has_its_noise_floor():
    """The engagement of a quiet quantised reading is found, with a finite SNR (the
    quantisation noise, not a MAD of 0 and an SNR of inf)."""
    trace = _one(2.0, 5.0, noise=0.0)
    x = np.round(trace.recording.data["torque"].to_numpy()
                 + np.random.default_rng(1).normal(0, 0.5, 5000))
    df = detect_events(_rec(x))
    assert len(df) == 1
    assert df["noise"].iloc[0] == pytest.approx(1.0 / np.sqrt(12.0), rel=1e-9)
    assert np.isfinite(df["snr_db"].iloc[0])
    assert df["onset_time"].iloc[0] == pytest.approx(2.0, abs=5e-3)
    assert df["amplitude_peak"].iloc[0] == pytest.approx(20.0, rel=0.03)


def test_a_noise_free_step_is_measured_not_flagged_clipped():
    """A clean step (no noise: its settled level is the window's flat extreme) was flagged
    clipped and its level dropped from the measurement: post NaN, amplitude 0 N·m."""
    df = detect_events(_rec(np.r_[np.zeros(3000), np.full(3000, 10.0)]))
    assert len(df) == 1
    row = df.iloc[0]
    assert row["onset_time"] == pytest.approx(3.0, abs=1e-3)
    assert row["pre_level"] == 0.0 and row["post_level"] == pytest.approx(10.0, rel=1e-9)
    assert not row["clipped"]
    trace = _one(2.0, 5.0, noise=0.0)
    assert not detect_events(trace.recording)["clipped"].any()


def test_a_quiet_quantised_engagement_is_not_flagged_clipped():
    """0.2 counts of noise on a 1-count reading: peaks repeat a count for 3 samples without any
    clipping; flagged clipped, those samples dropped, the onset came 31 ms early and the
    amplitude 31 % high."""
    trace = _one(2.0, 5.0, noise=0.0)
    x = np.round(trace.recording.data["torque"].to_numpy()
                 + np.random.default_rng(1).normal(0, 0.2, 5000))
    df = detect_events(_rec(x))
    assert len(df) == 1 and not df["clipped"].iloc[0]
    assert df["onset_time"].iloc[0] == pytest.approx(2.0, abs=5e-3)
    assert df["amplitude_peak"].iloc[0] == pytest.approx(20.0, rel=0.03)


def test_clipping_at_the_range_is_still_inferred_from_flat_tops():
    trace = _one(2.0, 5.0, noise=0.1, clip=15.0)
    df = detect_events(trace.recording)
    assert len(df) == 1 and df["clipped"].iloc[0]
    # the clipped samples are left out of the fit, which carries the peak over them
    assert df["amplitude_peak"].iloc[0] == pytest.approx(20.0, rel=0.02)


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("noise", [0.0, 0.001, 0.01])
def test_a_step_is_measured_without_the_filters_overshoot(sign, noise):
    """A step of 10 N·m, clean or at 60-80 dB (the filtered estimator, above 45 dB): its
    peak amplitude is the step. The 100 Hz zero-phase low-pass across the jump rang and its
    overshoot was the peak: 10.68 N·m (+6.8 %), up or down."""
    x = np.r_[np.zeros(3000), np.full(3000, sign * 10.0)]
    x = x + np.random.default_rng(2).normal(0.0, noise, len(x)) if noise else x
    df = detect_events(_rec(x))
    assert len(df) == 1 and df["estimator"].iloc[0] == "filtered"
    row = df.iloc[0]
    assert row["onset_time"] == pytest.approx(3.0, abs=1e-3)
    tol = 10.0 * 1e-9 + 4.0 * noise  # the raw samples' noise, at most a few sigmas
    assert row["amplitude_peak"] == pytest.approx(10.0, abs=tol)
    assert row["amplitude_half_pp"] == pytest.approx(5.0, abs=tol)
    assert row["post_level"] == pytest.approx(sign * 10.0, abs=tol)


# -- the start and the end of the record ------------------------------------------------------

@pytest.mark.parametrize("method", ["mad", "sta_lta"])
@pytest.mark.parametrize("t0, noise", [(0.1, 0.1), (0.15, 1.0)])
def test_an_engagement_in_the_first_fifth_of_a_second(method, t0, noise):
    """Before the statistic had its full 0.21 s baseline it was 0: an engagement at 0.1 s was
    reported at 0.18 s with 14.5 of its 20 N·m, unflagged. Now measured as any other."""
    df = detect_events(_one(t0, 3.0, noise=noise).recording, method=method)
    assert len(df) == 1
    row = df.iloc[0]
    assert row["onset_time"] == pytest.approx(t0, abs=5e-3)
    assert row["amplitude_peak"] == pytest.approx(20.0, rel=0.02)
    assert not row["truncated"]


@pytest.mark.parametrize("method", ["mad", "sta_lta"])
@pytest.mark.parametrize("t0", [0.02, 0.045])
def test_an_engagement_in_the_first_50_ms_is_measured_and_flagged(method, t0):
    """Too little record before it for the pre level and the noise: flagged ``truncated``;
    onset and amplitude are still right here (the pre stretch is what there is)."""
    df = detect_events(_one(t0, 3.0, noise=0.1).recording, method=method)
    assert len(df) == 1
    row = df.iloc[0]
    assert row["truncated"]
    assert row["onset_time"] == pytest.approx(t0, abs=5e-3)
    assert row["amplitude_peak"] == pytest.approx(20.0, rel=0.02)
    assert row["noise"] == pytest.approx(0.1, rel=0.5)


def test_a_record_that_starts_inside_an_engagement_is_flagged_truncated():
    """Cut off at the start: its pre level is not in the record. The ringing was reported as
    an event of 0.6 N·m with the new level as its pre level, flagged only ``no_sync``."""
    df = detect_events(_one(0.0, 3.0, noise=0.1).recording)
    assert len(df) >= 1 and df["truncated"].iloc[0]


@pytest.mark.parametrize("method", ["mad", "sta_lta"])
def test_short_noise_records_have_no_event(method):
    """The statistic now starts 20 ms into the record (a mean baseline until the full one):
    still no false event there, on 100 one-second records of white noise."""
    found = sum(len(detect_events(_rec(np.random.default_rng(s).normal(0.0, 1.0, 1000)),
                                  method=method)) for s in range(100))
    assert found == 0


@pytest.mark.parametrize("duration", [0.3, 0.5, 1.0])
@pytest.mark.parametrize("noise", [0.1, 1.0])
def test_a_short_record_that_is_mostly_engagement(duration, noise):
    """0.3-1 s records (shorter than or about the measurement window) holding one engagement
    at 0.1 s: its statistic was most of the record and its MAD was taken for the noise (5.9
    N·m for 0.1 N·m of noise at 0.3 s: no event found). Now the spread is taken off the
    candidate stretches in a record under 7.1 s."""
    trace = _one(0.1, duration, noise=noise)
    df = detect_events(trace.recording)
    assert len(df) == 1
    assert df["onset_time"].iloc[0] == pytest.approx(0.1, abs=5e-3)
    assert df["amplitude_peak"].iloc[0] == pytest.approx(20.0, rel=0.02)
    assert df["truncated"].iloc[0] == (duration < 0.6)  # the window ends after the record
    # the statistic's spread is the noise's through it (0.48 x the sample sigma), not the event's
    assert df.attrs["statistic_sigma"] == pytest.approx(0.479 * noise, rel=0.15)


@pytest.mark.parametrize("t0", [0.05, 0.07])
@pytest.mark.parametrize("duration", [0.25, 0.35])
def test_an_engagement_early_in_a_short_record_is_found(t0, duration):
    """0.25-0.35 s records with the engagement 50-70 ms in: the 30 ms left out before each
    candidate stretch left under 20 quiet samples, the MAD of the whole (mostly engagement)
    statistic stood, and no event was found. The smoothing's reach (5 samples) is then left
    out instead. (Onsets 30-45 ms in are found by the record's samples before them; within
    ~25 ms there are too few to tell the noise by, and the result says so:
    tests/test_event_levels.py.)"""
    trace = _one(t0, duration, noise=0.1)
    df = detect_events(trace.recording)
    assert len(df) == 1
    assert df["onset_time"].iloc[0] == pytest.approx(t0, abs=5e-3)
    assert df["amplitude_peak"].iloc[0] == pytest.approx(20.0, rel=0.02)


@pytest.mark.parametrize("hum", [0.0, 1.0, 10.0])
def test_short_hummy_noise_records_have_no_event(hum):
    """The short-record spread leaves out candidate stretches: on noise with a 50 Hz hum up to
    10 x the noise, and a slow drift, still no event in records of 0.5-6 s."""
    found = 0
    for s in range(10):
        for duration in (0.5, 3.0, 6.0):
            rng = np.random.default_rng(s)
            t = np.arange(int(duration * 1000)) / 1000.0
            x = (rng.normal(0, 0.1, len(t)) + hum * 0.1 * np.sin(2 * np.pi * 50 * t + s)
                 + 0.05 * np.sin(2 * np.pi * t / 30 + s))
            found += sum(len(detect_events(_rec(x), method=m)) for m in ("mad", "sta_lta"))
    assert found == 0


# -- bursts of bad samples ---------------------------------------------------------------------

@pytest.mark.parametrize("width", [2, 3])
def test_bursts_of_two_or_three_bad_samples_are_not_events(width):
    """Bursts of 2-3 samples of 100 noise sigmas in noise: each was an event of 6-10 N·m
    (only single samples were glitches). Now removed, counted, no event."""
    x = np.random.default_rng(4).normal(0.0, 0.1, 20_000)
    for i, size in ((3000, 10.0), (7000, -10.0), (12000, 10.0)):
        x[i:i + width] += size
    df = detect_events(_rec(x))
    assert len(df) == 0 and df.attrs["glitches"] == 3 * width


@pytest.mark.parametrize("width", [2, 3])
def test_a_burst_in_an_engagement_does_not_set_its_peak(width):
    """A 15 N·m burst 100 ms after the onset: it set the peak (20.44 N·m at 2.100 s for two
    samples, 23.2 N·m and merged_suspect for three); one at 4 s made a second event."""
    trace = _one(2.0, 5.0, noise=0.1)
    x = trace.recording.data["torque"].to_numpy().copy()
    x[2100:2100 + width] += 15.0
    x[4000:4000 + width] -= 15.0
    df = detect_events(_rec(x))
    assert len(df) == 1
    row = df.iloc[0]
    assert row["glitch_removed"] and not row["merged_suspect"]
    assert row["peak_time"] == pytest.approx(trace.truth["peak_time"].iloc[0], abs=1.5e-3)
    assert row["amplitude_peak"] == pytest.approx(20.0, rel=0.02)


def test_smooth_peaks_are_not_bursts():
    """The curvature test: the peaks of a 10-50 Hz oscillation of 100 noise sigmas at 1 kHz
    (three samples beyond 8 sigmas of their chord at 50 Hz) are not glitches."""
    from ingest.glitches import find_glitches

    rng = np.random.default_rng(9)
    t = np.arange(20_000) / 1000.0
    for f in (10.0, 25.0, 50.0):
        x = 10.0 * np.sin(2 * np.pi * f * t + 0.3) + rng.normal(0.0, 0.1, len(t))
        assert len(find_glitches(x, 0.1, 8.0, width=3)) == 0


def test_bursts_at_a_low_rate_are_left_alone():
    """At 200 Hz three samples are 15 ms, half a period of a 33 Hz mode: only single samples
    are glitches there (``glitch_width`` 3 ms)."""
    trace = _one(2.0, 5.0, noise=0.1, rate=200.0)
    x = trace.recording.data["torque"].to_numpy().copy()
    x[200:202] += 10.0  # at 1 s: two samples, 10 ms, could be a real 50 Hz half period
    df = detect_events(_rec(x, rate=200.0))
    assert df.attrs["glitches"] == 0


def _cut_by_the_records_end(t0, *, noise, estimator):
    """The one event of a 3 s record whose engagement starts at ``t0``, checked for what a
    record's end that cuts it must give: flagged truncated, no post level, overshoot or
    duration made up, the onset still right; measured by ``estimator``."""
    df = detect_events(_one(t0, 3.0, noise=noise).recording)
    assert len(df) == 1
    row = df.iloc[0]
    assert row["truncated"] and row["estimator"] == estimator
    assert np.isnan(row["post_level"]) and np.isnan(row["amplitude_overshoot"])
    assert np.isnan(row["duration"])
    assert row["onset_time"] == pytest.approx(t0, abs=5e-3)
    return row


@pytest.mark.parametrize("before_end", [0.03, 0.08])
def test_an_engagement_the_record_cuts_has_no_made_up_post_level_or_duration(before_end):
    """30-80 ms before the record's end (above 45 dB: the filtered estimator): the post level
    was the median of the last 0.15 s, half of it before the onset (30 ms: the pre level, so
    overshoot = peak), and the duration the time to the record's end. Now both NaN (not in
    the record), flagged truncated; the onset and the peak are still right."""
    row = _cut_by_the_records_end(3.0 - before_end, noise=0.1, estimator="filtered")
    assert row["amplitude_peak"] == pytest.approx(20.0, rel=0.02)


def test_an_engagement_that_does_not_settle_in_the_window_has_no_duration():
    """A slowly decaying oscillation (10 % after 3 s) never stays within 10 % of its level
    inside the 0.5 s window: its duration is not 0.5 s, it is not seen (NaN)."""
    shape = pd.DataFrame({"amplitude": [20.0], "frequency": [25.0], "impact": [3.0],
                          "level_fraction": [0.4], "jump": [0.2], "c": [0.2], "sign": [1.0]})
    trace = et.engagement_trace([2.0], shape, duration=10.0, noise=0.1, seed=3)
    df = detect_events(trace.recording)
    row = df.iloc[0]
    assert row["onset_time"] == pytest.approx(2.0, abs=5e-3)
    assert np.isnan(row["duration"])
    # settling engagements keep theirs (the test record's: 0.1 s)
    assert detect_events(_one(2.0, 5.0).recording)["duration"].iloc[0] == pytest.approx(
        0.1, abs=0.01)


# -- missing samples over the peak --------------------------------------------------------------

def _gappy(trace, lo, hi, *, as_nan):
    """The trace's recording with the samples in (lo, hi) s NaN, or cut from the time axis."""
    d = trace.recording.data
    cut = (d.index > lo) & (d.index < hi)
    if as_nan:
        x = d["torque"].to_numpy().copy()
        x[cut] = np.nan
        return _rec(x)
    t = d.index.to_numpy()[~cut]
    return Recording(pd.DataFrame({"torque": d["torque"].to_numpy()[~cut]},
                                  index=pd.Index(t, name="time")), {"source": "gappy.csv"})


@pytest.mark.parametrize("as_nan", [True, False])
@pytest.mark.parametrize("noise", [0.05, 0.3])
def test_samples_missing_over_the_peak(as_nan, noise):
    """20 ms of samples missing over the peak (at 2.018 s), as NaN or as a gap in the time
    axis, at 36-52 dB. The fitted curve spans them: it was only evaluated at the samples there
    were (a time-axis gap: 16.6 of 20 N·m), above 45 dB the filtered window drew a straight
    line across, and next to a NaN run a real sample was 'despiked' against the bridge's line
    (19.55 N·m). Now the peak within 2 %, flagged dropout, both ways alike."""
    trace = _one(2.0, 5.0, noise=noise)
    df = detect_events(_gappy(trace, 2.005, 2.025, as_nan=as_nan))
    assert len(df) == 1
    row = df.iloc[0]
    assert row["dropout"] and not row["glitch_removed"] and row["estimator"] == "fit"
    assert row["amplitude_peak"] == pytest.approx(20.0, rel=0.02)
    assert row["peak_time"] == pytest.approx(2.018, abs=2e-3)
    assert row["onset_time"] == pytest.approx(2.0, abs=5e-3)


@pytest.mark.parametrize("where, sign", [(1.0, 1.0), (2.01, -1.0)])
def test_an_infinite_sample_is_a_dropout_not_the_end_of_the_record(where, sign):
    """A +-inf sample (a DAQ's out-of-range, which the readers keep and report): the statistic
    became NaN everywhere and the engagement vanished (an empty table, no word). Now it is
    missing data: before the engagement it changes nothing, inside its window the event is
    flagged dropout and clipped, and its numbers come from the other samples."""
    trace = _one(2.0, 5.0, noise=0.1)
    x = trace.recording.data["torque"].to_numpy().copy()
    x[int(round(where * 1000))] = sign * np.inf
    df = detect_events(_rec(x))
    assert len(df) == 1
    row = df.iloc[0]
    inside = 2.0 <= where < 2.5
    assert row["dropout"] == inside and row["clipped"] == inside
    assert row["onset_time"] == pytest.approx(2.0, abs=5e-3)
    assert row["amplitude_peak"] == pytest.approx(20.0, rel=0.02)
    assert np.isfinite(df[["pre_level", "post_level", "amplitude_half_pp", "noise"]].to_numpy(
        dtype=float)).all()


@pytest.mark.parametrize("options, word", [({"window": -1.0}, "window"), ({"window": 0.0}, "window"),
                                           ({"window": 1e-4}, "20 samples"),
                                           ({"sensor_range": 0.0}, "sensor_range"),
                                           ({"settle_fraction": 2.0}, "settle_fraction"),
                                           ({"threshold": 0.0}, "threshold"),
                                           ({"modes": 0}, "modes")])
def test_options_out_of_range_are_refused_by_name(options, word):
    """They failed deep inside (IndexError, LinAlgError) or measured nonsense without a word
    (sensor_range 0: every sample clipped, amplitude 0 N·m)."""
    with pytest.raises(ValueError, match=word):
        detect_events(_one(2.0, 5.0).recording, **options)


# -- speed channels -----------------------------------------------------------------------------

@pytest.mark.parametrize("dead", ["speed_drive", "speed_driven"])
def test_an_all_nan_speed_channel_is_no_channel(dead):
    """A speed sensor not connected (its channel all NaN) flagged every event no_sync, 'no
    catching-up seen', as if the speeds had been read; now as without speed channels: no
    sync time, no flag. The torque's numbers are the same either way."""
    trace = _one(2.0, 5.0, noise=0.1)
    data = trace.recording.data.copy()
    data[dead] = np.nan
    df = detect_events(Recording(data, {"source": "dead-speed.csv"}))
    ref = detect_events(_rec(trace.recording.data["torque"].to_numpy()))
    assert len(df) == 1 and not df["no_sync"].iloc[0] and np.isnan(df["sync_time"].iloc[0])
    assert df["amplitude_peak"].iloc[0] == ref["amplitude_peak"].iloc[0]
    # with both channels live the catching-up is found
    live = detect_events(trace.recording)
    assert live["sync_time"].iloc[0] == pytest.approx(trace.truth["sync_time"].iloc[0], abs=2e-3)


def test_speeds_that_never_cross_are_flagged_no_sync():
    """The driving side always slower (or always faster) than the driven one, e.g. speeds in
    the wrong channels: no catching-up before the onset, flagged, the torque unaffected."""
    trace = _one(2.0, 5.0, noise=0.1)
    data = trace.recording.data.copy()
    for drive in (0.5 * data["speed_drive"], data["speed_driven"] + 5.0):
        d = data.copy()
        d["speed_drive"] = drive
        df = detect_events(Recording(d, {"source": "crossed.csv"}))
        assert len(df) == 1 and df["no_sync"].iloc[0] and np.isnan(df["sync_time"].iloc[0])
        assert df["amplitude_peak"].iloc[0] == pytest.approx(20.0, rel=0.02)


def test_a_jittery_clock_is_not_read_as_missing_samples():
    """Time stamps taken on arrival scatter: with +-0.4 steps of jitter many steps exceed 1.5
    steps, which read as one missing sample each (a gap issue per step, every event flagged
    dropout and left out of a report). The threshold is now the median step plus 6 robust
    sigmas of the steps where that is more: no false gap, no dropout flag, the scatter reported
    as time_jitter; a real 20-sample hole is still a gap and still flags its event."""
    from ingest.data_checks import gap_step, scan_data_issues

    rng = np.random.default_rng(5)
    fs, n = 1000.0, 20_000
    t = np.arange(n) / fs + rng.uniform(-0.4, 0.4, n) / fs
    t.sort()
    x = 0.05 * rng.standard_normal(n)
    onset = 6.0
    after = t >= onset
    x[after] += 20.0 + 10.0 * np.exp(-(t[after] - onset) / 0.05) * np.sin(
        2 * np.pi * 25.0 * (t[after] - onset))
    limit, sigma = gap_step(np.diff(t), 1 / fs)
    assert 0.25 / fs < sigma < 0.45 / fs and limit > 1.5 / fs
    issues = scan_data_issues(t, x, ["torque"], nominal_rate=fs)
    assert [i.kind for i in issues] == ["time_jitter"]
    rec = Recording(pd.DataFrame({"torque": x}, index=pd.Index(t, name="time")),
                           {"source": "jitter.csv"})
    ev = detect_events(rec)
    assert len(ev) == 1 and not ev["dropout"].iloc[0]
    assert abs(ev["onset_time"].iloc[0] - onset) < 5e-3
    # a real hole of 20 samples in the event's window: a gap, and the event flagged
    keep = np.ones(n, dtype=bool)
    keep[(t > onset + 0.1) & (t < onset + 0.12)] = False
    issues = scan_data_issues(t[keep], x[keep], ["torque"], nominal_rate=fs)
    assert [i.kind for i in issues] == ["time_jitter", "gap"]
    holed = Recording(pd.DataFrame({"torque": x[keep]},
                                          index=pd.Index(t[keep], name="time")),
                             {"source": "jitter.csv"})
    assert detect_events(holed)["dropout"].iloc[0]


# -- steps that shed load ---------------------------------------------------------------------

def _trip(loaded, amplitude=20.0, noise=0.1, t_trip=3.0, duration=6.0, seed=0):
    """A record loaded at ``loaded`` N·m until a trip at ``t_trip`` s drops the load: the
    mirror image of an engagement (25 Hz, 0.15 s, 20 % jump) from the loaded level to zero."""
    shape = _one(t_trip, duration, amplitude=amplitude, noise=0.0, hold=100.0, speeds=False)
    clean = shape.clean / shape.truth["level"].iloc[0] * abs(loaded)  # 0 -> |loaded|
    x = np.sign(loaded) * (abs(loaded) - clean)
    return x + noise * np.random.default_rng(seed).standard_normal(len(x))


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("noise", [0.1, 1.0])
def test_a_step_that_sheds_the_load_is_flagged_unloading(sign, noise):
    """A trip that drops the load, or two runs joined with continuous time (the second
    starting unloaded), was an 'engagement' with no flag (no_sync only with speed channels):
    its amplitude went into the validation as one. It is still reported, flagged unloading;
    the engagement before it is not. A meter mounted the other way round (loaded torque
    negative) is the same with the signs turned."""
    trace = _one(2.0, 6.0, noise=noise, hold=100.0, speeds=False)
    x = sign * trace.recording.data["torque"].to_numpy().copy()
    x[4000:] -= np.median(x[3500:3990])  # the next run, unloaded, from 4 s
    df = detect_events(_rec(x))
    assert len(df) == 2
    assert list(df["unloading"]) == [False, True]
    assert "unloading" in df["quality"].iloc[1] and "unloading" not in df["quality"].iloc[0]
    trip = detect_events(_rec(_trip(sign * 12.0, noise=noise)))
    assert len(trip) == 1 and trip["unloading"].iloc[0]
    assert trip["onset_time"].iloc[0] == pytest.approx(3.0, abs=5e-3)


@pytest.mark.parametrize("sign, offset", [(1.0, -5.0), (1.0, 4.0), (1.0, 300.0), (1.0, -300.0),
                                          (-1.0, 5.0), (-1.0, -4.0), (-1.0, -300.0),
                                          (-1.0, 300.0)])
def test_engagements_on_a_meter_not_zeroed_are_not_unloading(sign, offset):
    """A meter whose unloaded reading is off zero (along the step's direction, against it by
    less than half the 12.4 N·m step, or far beyond the load either way) still sees an
    engagement as one."""
    trace = _one(2.0, 5.0, noise=0.3, speeds=False)
    df = detect_events(_rec(sign * trace.recording.data["torque"].to_numpy() + offset))
    assert len(df) == 1 and not df["unloading"].iloc[0]


def test_no_synthetic_engagement_is_unloading():
    """The generator's engagements (5-60 N·m, every shape of the sweep, 20-26 dB with hum,
    drift, glitches and dropouts): none flagged."""
    trace = et.campaign(8, seed=5, amplitudes=(5.0, 60.0), noise=1.0, hum=0.3, drift=0.5,
                        glitches=10, dropouts=3, spacing=10.0)
    df = detect_events(trace.recording)
    assert len(df) == 8 and not df["unloading"].any()


# -- mains hum ------------------------------------------------------------------------------------

@pytest.mark.parametrize("mains", [50.0, 60.0])
@pytest.mark.parametrize("frequency", [25.0, 47.0])
def test_engagements_in_strong_mains_hum_are_found(mains, frequency):
    """Hum of 2.5 N·m (a badly grounded bridge; 21 dB against a 20 N·m engagement) in 0.1
    N·m of noise: the record read 'no engagement'. Hum passes the statistic's 5 ms smoothing
    almost whole and a sine's MAD-sigma is 1.5 x its RMS, so 8 sigmas were over the peak. An
    engagement oscillating near the hum's frequency is found too (its leak into the hum
    estimate is left out)."""
    shapes = pd.DataFrame({"amplitude": [20.0, 20.0], "frequency": [frequency] * 2,
                           "impact": [0.15] * 2, "level_fraction": [0.4] * 2, "jump": [0.2] * 2,
                           "c": [0.2] * 2, "sign": [1.0] * 2})
    trace = et.engagement_trace([3.0, 9.0], shapes, duration=12.0, noise=0.1, hold=2.0,
                                ramp=2.0, speeds=False, seed=2)
    t = trace.recording.time
    x = trace.recording.data["torque"].to_numpy() + 2.5 * np.sin(2 * np.pi * mains * t + 1.0)
    df = detect_events(_rec(x))
    assert len(df) == 2
    assert np.allclose(df["onset_time"], [3.0, 9.0], atol=5e-3)
    # measured without the hum too (left in, the 47 Hz ones measured 17 N·m): the issue's 2 %
    assert np.allclose(df["amplitude_peak"], 20.0, rtol=0.02)
    assert [f for f, _ in df.attrs["hum_lines"]] == pytest.approx([mains], abs=0.5)


@pytest.mark.parametrize("mains", [50.0, 60.0])
@pytest.mark.parametrize("duration", [3.5, 20.0])
def test_strong_hum_alone_is_no_event(mains, duration):
    """Hum 30 x the noise, no engagement: no event anywhere, the record's ends included (a
    notch filter's ringing there made events before the hum was estimated by demodulation)."""
    t = np.arange(int(duration * 1000)) / 1000.0
    x = 3.0 * np.sin(2 * np.pi * (mains + 0.07) * t + 0.4) + 0.1 * np.random.default_rng(
        4).standard_normal(len(t))
    assert len(detect_events(_rec(x))) == 0


@pytest.mark.parametrize("signs", [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0)])
def test_speeds_counted_negative_still_give_the_synchronisation(signs):
    """Shafts turning the negative way (or an encoder mounted the other way round) read
    negative speeds: the driving side's catching-up was never seen and every engagement was
    flagged no_sync. The catching-up is of the speeds' magnitudes."""
    trace = _one(2.0, 5.0, noise=0.1)
    data = trace.recording.data.copy()
    data["speed_drive"] *= signs[0]
    data["speed_driven"] *= signs[1]
    df = detect_events(Recording(data, {"source": "reversed-encoder.csv"}))
    ref = detect_events(trace.recording)
    assert len(df) == 1 and not df["no_sync"].iloc[0]
    assert df["sync_time"].iloc[0] == pytest.approx(ref["sync_time"].iloc[0], abs=1e-9)
    assert ref["sync_time"].iloc[0] == pytest.approx(trace.truth["sync_time"].iloc[0], abs=2e-3)


@pytest.mark.parametrize("before_end", [0.008, 0.03, 0.1])
def test_a_fitted_engagement_the_record_cuts_has_no_made_up_post_level(before_end):
    """The same below 45 dB, where the fit measures: its step was taken as the post level
    however little of the record followed the onset (80 N·m for a 12.4 N·m level 8 ms before
    the end; 12.8 at 30 ms), and overshoot with it. Now NaN, as on the filtered path, when the
    record holds less than post_window (0.15 s) after the onset."""
    _cut_by_the_records_end(3.0 - before_end, noise=0.3, estimator="fit")


@pytest.mark.parametrize("code", [9.9e37, 9.91e37, -9.9e37, 3.4028235e38])
def test_an_instruments_overflow_code_is_out_of_range_not_a_number(code):
    """Instruments write an overflow as a number: SCPI's 9.9E37 (9.91E37 for not-a-number),
    a float32 log its largest value. 20 such samples at 3 s made every later engagement
    vanish (the statistic's cumulative sum carried 2e39 from then on, and lost every digit of
    the torque) and reported one 'event' of 0.11 N·m there. They are out of range, as +-inf is:
    bridged, never an event, and an event over them flagged dropout and clipped."""
    trace = et.campaign(3, seed=1, noise=0.1, spacing=10.0)
    x = trace.recording.data["torque"].to_numpy().copy()
    ref = detect_events(_rec(x))
    x[3000:3020] = code
    df = detect_events(_rec(x))
    assert len(df) == len(ref) == 3
    assert np.allclose(df["amplitude_peak"], ref["amplitude_peak"], rtol=1e-9)
    x[int(trace.truth["onset_time"].iloc[1] * 1000) + 40] = code  # in an engagement's window
    hit = detect_events(_rec(x)).iloc[1]
    assert hit["dropout"] and hit["clipped"]
    assert hit["amplitude_peak"] == pytest.approx(ref["amplitude_peak"].iloc[1], rel=0.02)


@pytest.mark.parametrize("frequency", [60.0, 80.0, 120.0])
def test_a_clean_engagement_above_50_hz_is_not_cut_by_the_100_hz_filter(frequency):
    """Above 45 dB the amplitudes come from the window low-passed at 100 Hz: an engagement
    ringing at 80 or 120 Hz (a stiffer bench than Fig. 12's) measured 18.5 and 14.0 of its
    20 N·m, unflagged, the cleaner recording giving the worse number. The cut-off is now at
    least 3 x the fitted modes' frequencies (the filter then keeps 99.97 % of them)."""
    trace = _one(2.0, 5.0, noise=0.02, frequency=frequency)
    df = detect_events(trace.recording)
    assert len(df) == 1 and df["estimator"].iloc[0] == "filtered"
    assert df["amplitude_peak"].iloc[0] == pytest.approx(trace.truth["amplitude_peak"].iloc[0],
                                                         rel=0.02)


@pytest.mark.parametrize("start", [49.834, 50.3])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_hum_estimate_follows_the_hum_across_a_left_out_engagement(start, seed):
    """0.3 N·m of 50 Hz hum in a 3.6 s record with a 100 N·m engagement left out of the
    estimate, demodulated from a spectrum bin's frequency (49.83 Hz on a short record) or
    0.3 Hz off: the estimate was modulated back at a frequency refined once more than the
    one it was demodulated at, and drifted by 0.4-0.8 of the hum's amplitude over the record
    (the bundled runs' hum was 'removed' with errors of half its size). Now within 15 % of
    it everywhere (the noise allows about 5 %)."""
    from ingest.hum import hum_estimate

    trace = _one(2.4, 3.6, amplitude=100.0, noise=0.1, hold=100.0, speeds=False, seed=seed)
    t = trace.recording.time
    hum = 0.3 * np.sin(2 * np.pi * 50.0 * t + seed)
    x = trace.recording.data["torque"].to_numpy() + hum
    keep = ((t < 2.35) | (t > 3.2)).astype(float)
    estimate = hum_estimate(x, 1000.0, [start], weight=keep)
    assert np.abs(estimate - hum).max() < 0.15 * 0.3


def test_a_line_with_no_window_to_tell_it_by_leaves_the_other_lines_estimated():
    """Stretches of 0.6 s left in every 2.5 s: a 1 Hz line's 2 s windows never hold half their
    samples, a 50 Hz line's 1 s windows do. The 1 Hz line given first ended the whole estimate
    (4c940b8 fixed it without a test): the 50 Hz hum after it was not estimated at all. Now the
    1 Hz line is skipped alone and the 50 Hz estimate is the one made without it."""
    from ingest.hum import hum_estimate

    fs = 1000.0
    t = np.arange(int(12 * fs)) / fs
    hum = 0.5 * np.sin(2 * np.pi * 50.0 * t + 0.7)
    x = hum + 0.05 * np.random.default_rng(3).standard_normal(len(t))
    keep = ((t % 2.5) < 0.6).astype(float)
    alone = hum_estimate(x, fs, [50.0], weight=keep)
    assert np.abs(alone - hum).max() < 0.1 * 0.5  # the estimate is of the hum
    assert np.array_equal(hum_estimate(x, fs, [1.0, 50.0], weight=keep), alone)


def test_hum_of_one_to_two_noise_sigmas_is_taken_out_of_the_measurement():
    """Hum of 1.9 white-noise sigmas at 20 dB (noise and hum together), 12 engagements of the
    generator's shapes: left in the measurement (the statistic only took out hum above 2
    sigmas) the fit's modes took it up and the peaks were off by up to 19 %; taken out,
    the noise left is the white noise, and every peak is within 6 % (the table's white-noise
    records at 20 dB: p95 4.7 %, max 6.1 %)."""
    sigma, hum = 0.5, 0.95
    rms = np.hypot(sigma, hum / np.sqrt(2.0))
    errors = []
    for seed in (100, 101):
        shapes = et.random_shapes(6, np.random.default_rng(seed), amplitudes=(10 * rms, 10 * rms))
        trace = et.engagement_trace(np.arange(6) * 10.0 + 3.0, shapes, duration=62.0,
                                    noise=sigma, hum=hum, seed=seed - 100, speeds=False)
        df = detect_events(trace.recording)
        assert len(df) == 6
        assert [f for f, _ in df.attrs["hum_lines"]] == pytest.approx([50.0], abs=0.3)
        assert df.attrs["hum_lines_in_statistic"] == []
        errors += list(df["amplitude_peak"].to_numpy() / trace.truth["amplitude_peak"] - 1)
    assert np.max(np.abs(errors)) < 0.06


@pytest.mark.parametrize("line_hz, size", [(16.67, 2.5), (2.0, 5.0)])
def test_an_engagement_under_a_stationary_line_other_than_the_mains_is_found(line_hz, size):
    """A driven shaft's once-per-revolution ripple (16.7 Hz at 1000 r/min, 2.5 N·m) or a rig's
    load swinging at 2 Hz (5 N·m) under a 20 N·m engagement in 0.1 N·m of noise, 30 s: the
    record read 'no engagement', as with strong mains hum. Such lines are found in the median
    spectrum (records of 20 s or more) and taken out like the hum."""
    trace = _one(13.0, 30.0, noise=0.1, hold=100.0, speeds=False, seed=2)
    t = trace.recording.time
    x = trace.recording.data["torque"].to_numpy() + size * np.sin(2 * np.pi * line_hz * t + 0.5)
    df = detect_events(_rec(x))
    assert len(df) == 1
    assert df["onset_time"].iloc[0] == pytest.approx(13.0, abs=5e-3)
    assert df["amplitude_peak"].iloc[0] == pytest.approx(trace.truth["amplitude_peak"].iloc[0],
                                                         rel=0.02)
    assert [f for f, _ in df.attrs["hum_lines"]] == pytest.approx([line_hz], abs=0.25)


def test_no_stationary_line_is_read_into_regular_engagements():
    """Engagements every 4 s, all at 25 Hz (one in every 4 s spectrum segment) are not a
    line: nothing is taken out, and every one is found."""
    shapes = et.random_shapes(8, np.random.default_rng(3), amplitudes=(20.0, 20.0))
    shapes["frequency"] = 25.0
    trace = et.engagement_trace(np.arange(8) * 4.0 + 2.0, shapes, duration=34.0, noise=0.1,
                                hold=1.5, ramp=1.0, speeds=False, seed=3)
    df = detect_events(trace.recording)
    assert df.attrs["hum_lines"] == [] and len(df) == 8


@pytest.mark.parametrize("frequency", [25.0, 50.0])
def test_lightly_damped_regular_engagements_are_not_read_as_a_line(frequency):
    """Engagements every 4 s ringing long (10 % left after 1.5 s) make a narrow peak at their
    frequency in the median spectrum: it was taken for a 3.3 N·m line (a stationary one at
    25 Hz, mains hum at 50 Hz), and subtracting it took 2.1-2.5 % off every peak, silently.
    Between the engagements that 'line' is mostly gone (0.2 of its size): not a line, nothing
    taken out, the peaks as the generator's truth (within 1 %; 0.3 % without the hum pass)."""
    shapes = pd.DataFrame({"amplitude": [20.0] * 8, "frequency": [frequency] * 8,
                           "impact": [1.5] * 8, "level_fraction": [0.4] * 8, "jump": [0.2] * 8,
                           "c": [0.2] * 8, "sign": [1.0] * 8})
    trace = et.engagement_trace(np.arange(8) * 4.0 + 2.0, shapes, duration=34.0, noise=0.1,
                                hold=1.5, ramp=1.0, speeds=False, seed=2)
    df = detect_events(trace.recording)
    assert len(df) == 8 and df.attrs["hum_lines"] == []
    assert np.allclose(df["amplitude_peak"], trace.truth["amplitude_peak"], rtol=0.01)


@pytest.mark.parametrize("mains", [50.0, 60.0])
@pytest.mark.parametrize("gap_at", [1.7, 2.2])
def test_hum_is_followed_across_a_gap_in_the_time_axis(mains, gap_at):
    """33 samples lost from the time axis 0.3-0.8 s before an engagement in 2.5 N·m of hum: the
    hum was estimated by sample count, whose phase the gap moved away from the time's, and
    the wrong-phase hum subtracted around the gap held the statistic up into the engagement,
    which the rise gate then dropped: 'no engagement'. The hum's phase now runs with time."""
    trace = _one(2.5, 6.0, noise=0.1, speeds=False, seed=1, frequency=30.0)
    t = trace.recording.time
    x = trace.recording.data["torque"].to_numpy() + 2.5 * np.sin(2 * np.pi * mains * t + 0.3)
    keep = ~((t > gap_at) & (t < gap_at + 0.033))
    rec = Recording(pd.DataFrame({"torque": x[keep]}, index=pd.Index(t[keep], name="time")),
                    {"source": "gap.csv"})
    df = detect_events(rec)
    assert len(df) == 1
    assert df["onset_time"].iloc[0] == pytest.approx(2.5, abs=5e-3)
    assert df["amplitude_peak"].iloc[0] == pytest.approx(trace.truth["amplitude_peak"].iloc[0],
                                                         rel=0.02)


@pytest.mark.parametrize("rate", [5000.0, 10000.0])
def test_a_1_ms_burst_at_a_high_rate_is_a_glitch_not_an_engagement(rate):
    """A 1 ms burst of +10 N·m, which at 1 kHz is one bad sample (removed), is 5-10 samples at
    5-10 kHz: bursts were capped at 3 samples whatever glitch_width (3 ms) said, and it was an
    'engagement' of 6.8-6.9 N·m, unflagged. The cap is in time now."""
    trace = _one(3.0, 6.0, rate=rate, noise=0.1, speeds=False)
    x = trace.recording.data["torque"].to_numpy().copy()
    width = int(round(1e-3 * rate))
    x[int(1.5 * rate):int(1.5 * rate) + width] += 10.0
    df = detect_events(_rec(x, rate=rate))
    assert len(df) == 1 and df["onset_time"].iloc[0] == pytest.approx(3.0, abs=5e-3)
    assert df.attrs["glitches"] == width


@pytest.mark.parametrize("rate", [5000.0, 10000.0])
@pytest.mark.parametrize("frequency", [25.0, 50.0, 80.0])
@pytest.mark.parametrize("noise", [0.001, 0.01])
def test_smooth_crests_at_a_high_rate_are_not_bursts(rate, frequency, noise):
    """Over 4 samples and more the next-chord-out test no longer tells a crest from a burst
    (a 30-sample crest's ratio is 1.13, under its 1.4): a burst must also jump in and out (its
    edge steps over 3 x any step inside it). Quiet engagements at 5-10 kHz keep their crests."""
    shape = pd.DataFrame({"amplitude": [20.0], "frequency": [frequency], "impact": [0.15],
                          "level_fraction": [0.4], "jump": [0.0], "c": [0.2], "sign": [1.0]})
    trace = et.engagement_trace([2.0], shape, duration=4.0, rate=rate, noise=noise, seed=1,
                                speeds=False)
    df = detect_events(trace.recording)
    assert len(df) == 1 and df.attrs["glitches"] == 0
    assert df["amplitude_peak"].iloc[0] == pytest.approx(trace.truth["amplitude_peak"].iloc[0],
                                                         rel=0.02)


def test_the_hum_estimate_goes_block_by_block_in_bounded_memory(monkeypatch):
    """hum_estimate held about ten full-length complex and integer arrays per line: 580 MB for
    an hour at 1 kHz, about 6 GB at 10 kHz. It now works in blocks with margins. Blocks of
    20 000 samples on a 150 s record (50.03 Hz hum and its harmonic, noise, load steps, left-out
    stretches across block joints) give the one-block estimate within 1e-3 N·m (0.07 % of the
    hum); and
    2 M samples take under 100 MB (the whole record at once: ~320 MB)."""
    import tracemalloc

    from ingest import hum as hum_lines

    fs, n = 1000.0, 150_000
    t = np.arange(n) / fs
    rng = np.random.default_rng(8)
    hum = 1.0 * np.cos(2 * np.pi * 50.03 * t + 0.4) + 0.4 * np.cos(2 * np.pi * 100.06 * t)
    x = hum + rng.normal(0.0, 0.1, n) + 12.0 * (t > 37.0) - 12.0 * (t > 91.5)
    keep = np.ones(n)
    for s in (19_500, 37_000, 59_800, 91_500):  # across the joints of 20 000-sample blocks too
        keep[s - 100:s + 600] = 0.0
    whole = hum_lines._hum_estimate_whole(x, fs, [50.0, 100.0], weight=keep, time=t)
    monkeypatch.setattr(hum_lines, "HUM_BLOCK", 20_000)
    blocked = hum_lines.hum_estimate(x, fs, [50.0, 100.0], weight=keep, time=t)
    assert np.max(np.abs(blocked - whole)) < 1e-3  # measured 9e-5
    assert np.sqrt(np.mean((blocked - hum) ** 2)) < 0.05
    monkeypatch.undo()
    big = np.cos(2 * np.pi * 50.0 * np.arange(2_000_000) / fs)
    tracemalloc.start()
    try:
        hum_lines.hum_estimate(big, fs, [50.0])
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 100 * 2**20, f"{peak / 2**20:.0f} MB"
