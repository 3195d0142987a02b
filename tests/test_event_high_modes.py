"""The measurement (ingest/event_measure.py) of engagements ringing above Fig. 12's 10-50 Hz: a
stiffer bench's mode at 250-490 Hz has 2-4 samples a period at 1 kHz. The fit searched modes
up to 200 Hz only, and the window low-passed at 100 Hz read about 12 of 20 N·m with no flag."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import engagement_traces as et  # noqa: E402

from ingest import detect_events  # noqa: E402
from ingest.events import detect_campaign  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _ringing(frequency, snr_db, *, rate=1000.0, seed=0):
    """One 20 N·m engagement at 2 s ringing at ``frequency``, white noise ``snr_db`` below its
    peak (20 log10(peak / sigma))."""
    shape = pd.DataFrame({"amplitude": [20.0], "frequency": [frequency], "impact": [0.15],
                          "level_fraction": [0.4], "jump": [0.2], "c": [0.2], "sign": [1.0]})
    return et.engagement_trace([2.0], shape, duration=5.0, rate=rate,
                               noise=20.0 / 10 ** (snr_db / 20.0), seed=seed)


def _one(trace, glitches=0, **options):
    """The one event of a trace (or of a recording), with ``glitches`` samples despiked
    (None: any)."""
    df = detect_events(getattr(trace, "recording", trace), **options)
    assert len(df) == 1 and glitches in (None, df.attrs["glitches"])
    return df.iloc[0]


@pytest.mark.parametrize("snr_db", [30.0, 50.0])
@pytest.mark.parametrize("frequency", [250.0, 300.0, 350.0, 400.0, 450.0, 480.0])
def test_an_engagement_ringing_above_200_hz_is_measured(frequency, snr_db):
    """At 1 kHz a clean engagement ringing at 250-450 Hz read about 12 of its 20 N·m at 50 dB with
    no flag (the fit looked for modes up to 200 Hz and missed the noise; above 45 dB the
    window low-passed at 100 Hz was used) and 13-17 N·m at 30 dB, flagged fit_poor. A fit in
    the 200 Hz band that misses the noise is now tried again with modes up to 0.49 of the
    rate; above 45 dB its curve is used where the filter (its cut-off at most 0.4 x the rate)
    would move the curve's extremes by more than 0.5 %: the peak within 2 % of the noise-free
    one (the issue's tolerance; the errors are under 1 % at 30 dB), unflagged."""
    trace = _ringing(frequency, snr_db)
    row = _one(trace)
    assert not row["fit_poor"], row["quality"]
    if row["estimator"] == "fit":
        assert row["frequency"] == pytest.approx(frequency, rel=0.01)
    assert row["amplitude_peak"] == pytest.approx(trace.truth["amplitude_peak"].iloc[0],
                                                  rel=0.02)


@pytest.mark.parametrize("snr_db", [30.0, 50.0])
@pytest.mark.parametrize("seed", [1, 2])
def test_a_mode_at_the_first_bands_edge_is_measured(seed, snr_db):
    """A 200 Hz mode, at the edge of the fit's first band: the refined frequency lands just
    above 200 Hz and the mode is dropped ("wandered off"), or a second, heavily damped mode
    takes the fit's largest coefficients and the filter's cut-off was set from it (3 x 44 Hz):
    0.62 and 0.64 of the peak at 50 dB, unflagged (0.67 at 30 dB, flagged fit_poor). The wide search refits the
    first case; in the second the fit reaches the noise and the filter would cut its curve's
    extremes by more than 0.5 %: its curve is used. Within 2 %, unflagged."""
    trace = _ringing(200.0, snr_db, seed=seed)
    row = _one(trace)
    assert not row["fit_poor"], row["quality"]
    assert row["amplitude_peak"] == pytest.approx(trace.truth["amplitude_peak"].iloc[0],
                                                  rel=0.02)


@pytest.mark.parametrize("frequency", [300.0, 1000.0, 4000.0])
def test_at_10_khz_a_mode_above_200_hz_is_measured(frequency):
    """At 10 kHz the 200 Hz band was the limit too (a quarter of the rate is 2.5 kHz): a
    300 Hz mode read 11.8 of 20 N·m at 50 dB, unflagged. The wide search follows it: at 300 Hz
    and 1 kHz the filter's cut-off follows the fitted mode (3 x, under 0.4 of the rate), at
    4 kHz the fit's curve is used."""
    trace = _ringing(frequency, 50.0, rate=10000.0)
    row = _one(trace)
    assert not row["fit_poor"], row["quality"]
    assert row["amplitude_peak"] == pytest.approx(trace.truth["amplitude_peak"].iloc[0],
                                                  rel=0.02)


@pytest.mark.parametrize("snr_db", [30.0, 50.0])
@pytest.mark.parametrize("frequency", [495.0, 500.0])
def test_a_mode_beyond_049_of_the_rate_is_flagged(frequency, snr_db):
    """Beyond the wide search's 0.49 of the rate (a mode at Nyquist has no sine column on the
    samples) the fit misses the noise and the filtered window falls short of the crests: the
    number is wrong (about 0.6 and 0.96 of the peak) and says so, fit_poor."""
    trace = _ringing(frequency, snr_db)
    row = _one(trace)
    assert row["fit_poor"] and "fit_poor" in row["quality"]
    assert row["amplitude_peak"] < 0.98 * trace.truth["amplitude_peak"].iloc[0]


@pytest.mark.parametrize("frequency", [300.0, 100.0])
def test_a_filtered_estimate_that_cuts_the_crests_is_flagged(frequency):
    """The filtered estimate asked for (estimator="filtered": no fit, the 100 Hz low-pass) on
    an engagement ringing at 100 or 300 Hz reads 0.8 or 0.6 of its peak; it was unflagged.
    Its extremes fall short of the despiked window's by far more than the noise (5 sigma)
    and 1 % of the peak: flagged fit_poor."""
    trace = _ringing(frequency, 50.0)
    row = _one(trace, estimator="filtered")
    assert row["estimator"] == "filtered"
    assert row["amplitude_peak"] < 0.9 * trace.truth["amplitude_peak"].iloc[0]
    assert row["fit_poor"] and "fit_poor" in row["quality"]


def test_a_bad_sample_on_the_peak_does_not_flag_the_filtered_estimate():
    """A 0.6 N·m glitch (about 10 noise sigmas) on the peak sample of a 30 Hz engagement at
    50 dB, which the despiker lets through on this seed: the filtered estimate is right
    (within 1 %) and the window's largest sample is beyond it by more than 5 sigmas and 1 %
    of the peak, so the crest test on the largest sample flagged it fit_poor. A crest cut
    off a mode is cut off its neighbouring samples too: the test takes the second largest."""
    trace = _ringing(30.0, 50.0)
    rec = trace.recording
    data = rec.data.copy()
    peak = int(np.searchsorted(rec.time, trace.truth["peak_time"].iloc[0]))
    data.iloc[peak, data.columns.get_loc("torque")] += 0.6
    row = _one(type(rec)(data, dict(rec.meta, processing=[], source="spiked.csv")),
               glitches=None)
    assert row["estimator"] == "filtered" and not row["fit_poor"], row["quality"]
    assert row["amplitude_peak"] == pytest.approx(trace.truth["amplitude_peak"].iloc[0],
                                                  rel=0.01)


@pytest.mark.parametrize("snr_db", [50.0, 80.0])
@pytest.mark.parametrize("frequency", [10.0, 30.0, 50.0])
def test_a_filtered_estimate_that_follows_the_window_is_not_flagged(frequency, snr_db):
    """The same test on Fig. 12's modes: the 100 Hz low-pass keeps their crests (at 80 dB its
    own loss, under 0.1 %, is several noise sigmas but under the 1 % of relevance)."""
    trace = _ringing(frequency, snr_db)
    row = _one(trace, estimator="filtered")
    assert not row["fit_poor"], row["quality"]
    assert row["amplitude_peak"] == pytest.approx(trace.truth["amplitude_peak"].iloc[0],
                                                  rel=0.01)


def test_the_bundled_campaign_is_not_flagged():
    """The bundled SIMULATED campaign's engagements (above 45 dB: filtered) are within 0.2 % of
    the meter's sensed peak (docs/detection-accuracy.md), but the spline impact's sharp start
    leaves a residual RMS of 1.2-2.3 x the noise against the 100 Hz low-pass: a test on it at
    the fit's 1.5 x would flag 17 of the 20. The crest test leaves them alone."""
    files = sorted((ROOT / "data" / "bench" / "paper-20").glob("run-*.csv"))
    assert files
    df = detect_campaign(files)
    assert (df["estimator"] == "filtered").all()
    assert not df["fit_poor"].any()
