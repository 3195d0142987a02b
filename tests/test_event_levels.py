"""The levels an event is measured from: the pre-event level when the reading moves before the
engagement (a load ramp, a slow swing of the rig), and the noise of a record too short to
tell it apart from its engagement. Each test names what a user saw before the fix it guards
(issue 5: never a silently wrong number)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import engagement_traces as et  # noqa: E402

from ingest import Recording, detect_campaign, detect_events, write_csv  # noqa: E402
from toolkit.cli import main  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _rec(x, rate=1000.0):
    x = np.asarray(x, dtype=np.float64)
    t = np.arange(len(x)) / rate
    return Recording(pd.DataFrame({"torque": x}, index=pd.Index(t, name="time")),
                     {"source": "levels.csv", "nominal_rate": rate})


def _one(t0, duration, *, amplitude=20.0, noise=0.1, seed=0, **kw):
    """One Fig. 12-like engagement (25 Hz, 0.15 s impact, 20 % jump) at ``t0``."""
    shape = pd.DataFrame({"amplitude": [amplitude], "frequency": [25.0], "impact": [0.15],
                          "level_fraction": [0.4], "jump": [0.2], "c": [0.2], "sign": [1.0]})
    return et.engagement_trace([t0], shape, duration=duration, noise=noise, seed=seed, **kw)


# -- a pre-event level that moves ---------------------------------------------------------------

@pytest.mark.parametrize("phase", np.arange(8) * np.pi / 4)
def test_a_slow_swing_under_an_engagement_is_flagged_unsteady_pre(phase):
    """A rig's load swinging at 0.5 Hz by 10 N·m under a 20 N·m engagement (below the 1 Hz
    that the stationary-line search covers): the pre level, the median of the 0.5 s before,
    is not the level under the peak, and the peak read 10.3-34 N·m with no flag at all.
    It is flagged now: what the level does under the event cannot be told from before it."""
    trace = _one(13.0, 30.0, hold=100.0, speeds=False, seed=2)
    t = trace.recording.time
    x = trace.recording.data["torque"].to_numpy() + 10.0 * np.sin(np.pi * t + phase)
    df = detect_events(_rec(x))
    event = df.iloc[int(np.argmin(np.abs(df["onset_time"] - 13.0)))]
    assert event["onset_time"] == pytest.approx(13.0, abs=0.01)  # the swing moves it too
    assert event["unsteady_pre"] and "unsteady_pre" in event["quality"]


@pytest.mark.parametrize("cutoff", [150.0, 200.0])
def test_a_band_limited_meters_noise_is_no_unsteady_pre_level(cutoff):
    """A torque meter's noise through its own bandwidth (a 4th-order 150-200 Hz low-pass at
    1 kHz; the simulated bench's meter is 200 Hz) is not white: its neighbouring differences,
    the record's white-noise sigma, are under half its spread, and the pre stretch's spread
    about its parabola was taken for a swing too fast for one: at 30 dB every one of 8
    ordinary 20 N·m engagements was flagged unsteady_pre at 150 Hz, 2-3 of 8 at 200 Hz, and
    the report leaves those out of the validation. Noise is told from a swing by its
    differences over 10 ms, which hold a slow swing's little and noise's all."""
    from scipy import signal

    shapes = et.random_shapes(8, np.random.default_rng(1), (20.0, 20.0))
    trace = et.engagement_trace(5.0 + 10.0 * np.arange(8), shapes, duration=85.0, noise=0.0,
                                speeds=False, seed=1)
    x = trace.recording.data["torque"].to_numpy()
    sos = signal.butter(4, cutoff, fs=1000.0, output="sos")
    noise = signal.sosfilt(sos, np.random.default_rng(2).standard_normal(len(x) + 2000))[2000:]
    df = detect_events(_rec(x + 20.0 / 10 ** 1.5 * noise / np.std(noise)))
    assert len(df) == 8
    assert not df["unsteady_pre"].any()


@pytest.mark.parametrize("slope", [1.0, 5.0, -5.0])
def test_an_engagement_on_a_load_ramp_is_measured_from_the_ramp(slope):
    """A 20 N·m engagement in the middle of a slow load ramp (N·m/s, from 10 s to 16 s): the
    pre level was the median of the 0.5 s before the onset search, 0.28 s of ramp behind the
    onset, and the noise the ramp's spread. At 5 N·m/s the peak read 12 % high (22.4 N·m),
    the noise 9 x the true 0.1 N·m, with no flag. The pre stretch's significant straight line
    is taken out of the window now: the peak within the issue's 2 %, the pre level the ramp's
    value at the onset, the noise the noise, no flag (a line is followed, not guessed)."""
    for seed in range(3):
        trace = _one(13.0, 30.0, hold=100.0, speeds=False, seed=seed)
        t = trace.recording.time
        # (a falling one from 30 N·m: the step then leads away from zero, as an engagement's)
        start = 30.0 if slope < 0 else 0.0
        ramp = start + slope * np.clip(t - 10.0, 0.0, 6.0)
        df = detect_events(_rec(trace.recording.data["torque"].to_numpy() + ramp))
        assert len(df) == 1
        event = df.iloc[0]
        assert event["onset_time"] == pytest.approx(13.0, abs=5e-3)
        assert event["amplitude_peak"] == pytest.approx(20.0, rel=0.02)
        # the ramp's value at the onset (3 s into it), within a few noise sigmas
        assert event["pre_level"] == pytest.approx(start + 3.0 * slope, abs=0.05)
        assert event["post_level"] - event["pre_level"] == pytest.approx(
            trace.truth["level"].iloc[0], rel=0.02)
        assert event["noise"] == pytest.approx(0.1, rel=0.3)
        assert event["quality"] == ""


def test_the_sweeps_records_keep_their_levels_and_no_event_is_unsteady_pre():
    """The accuracy sweep's records (scripts/detection_accuracy.py: 0.5 N·m of slow drift,
    hum of 0.3 noise sigmas, glitches, dropouts, a slow unloading ramp 4 s after each
    engagement) at high and low SNR: no event is flagged, and the pre level is the median
    of the pre stretch as before (the drift is far below the significance of a line)."""
    flagged = []
    for seed, (amp, sigma) in enumerate([(20.0, 0.2), (20.0, 2.0), (5.0, 1.6)]):
        trace = et.campaign(8, seed=300 + seed, amplitudes=(amp, amp), noise=sigma,
                            hum=0.3 * sigma, drift=0.5, glitches=5, dropouts=2, spacing=10.0)
        df = detect_events(trace.recording)
        flagged += df.loc[df["unsteady_pre"], "onset_time"].tolist()
    assert flagged == []


def test_no_event_of_the_bundled_campaigns_is_unsteady_pre():
    for campaign in ("paper-20", "multi-torque"):
        files = sorted((ROOT / "data" / "bench" / campaign).glob("*.csv"))
        df = detect_campaign(files)
        assert len(df) and not df["unsteady_pre"].any()


# -- the noise of a record that is mostly engagement -----------------------------------------

@pytest.mark.parametrize("t0", [0.03, 0.04, 0.045])
@pytest.mark.parametrize("duration", [0.25, 0.3])
def test_an_engagement_in_the_first_45_ms_of_a_short_record_is_found(t0, duration):
    """A 0.25-0.3 s record with its engagement 30-45 ms in: no quiet stretch of the statistic
    was left beside the engagement, the whole record's MAD (mostly engagement: 2.8-3.8 N·m
    through the statistic for 0.1 N·m of noise) set the threshold, and the engagement was
    missed without a word. The record's own samples before it tell its noise now."""
    df = detect_events(_one(t0, duration).recording)
    assert len(df) == 1
    assert df["onset_time"].iloc[0] == pytest.approx(t0, abs=5e-3)
    assert df["amplitude_peak"].iloc[0] == pytest.approx(20.0, rel=0.02)
    assert df.attrs["statistic_sigma_from"] == "head" and df.attrs["warnings"] == []
    # the noise through the statistic (0.48 x the sample sigma), from ~25 samples
    assert df.attrs["statistic_sigma"] == pytest.approx(0.479 * 0.1, rel=0.4)


def test_a_short_record_whose_noise_cannot_be_told_says_so(tmp_path, capsys):
    """An engagement 25 ms into a 0.25 s record leaves fewer than 20 samples before it: the
    whole record's spread stands and the engagement is missed. That is said now, in the
    table's attrs and on the command line's stderr, not left as 'no engagement found'."""
    trace = _one(0.025, 0.25, speeds=False)
    df = detect_events(trace.recording)
    assert df.attrs["statistic_sigma_from"] == "none"
    assert len(df.attrs["warnings"]) == 1
    assert "could not be estimated apart from a possible engagement" in df.attrs["warnings"][0]
    path = tmp_path / "short.csv"
    write_csv(trace.recording, path)
    assert main(["detect", str(path)]) == 0
    err = capsys.readouterr().err
    assert f"{path}: warning: the noise could not be estimated" in err


def test_a_record_with_its_noise_known_has_no_warning():
    for duration in (0.5, 3.0):
        df = detect_events(_one(0.1, duration).recording)
        assert len(df) == 1 and df.attrs["warnings"] == []
        assert df.attrs["statistic_sigma_from"] == "quiet"
    df = detect_events(et.campaign(2, seed=5, spacing=10.0).recording)
    assert df.attrs["warnings"] == [] and df.attrs["statistic_sigma_from"] == "record"
