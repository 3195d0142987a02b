"""The Cramer-Rao bound of the peak amplitude (tests/engagement_traces.py::crb_peak) and the
detector's amplitude error against it (docs/detection-accuracy.md, "The amplitude target at
20 dB against the Cramer-Rao bound")."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from scipy.special import erf

sys.path.insert(0, str(Path(__file__).resolve().parent))

import engagement_traces as et  # noqa: E402

from ingest import detect_events  # noqa: E402


def _numerical_crb(row, sigma, rate=1000.0, pre=0.5, window=0.5, h=1e-6):
    """The same bound in the generator's own parameters (pre level, scale, jump, c, impact,
    frequency; the onset held, as in crb_peak), the Jacobian by central differences of
    et.transient: an independent check of crb_peak's analytic Jacobian (the bound does not
    depend on the parametrisation)."""
    t0 = float(row.onset_time)
    i = np.arange(math.ceil((t0 - pre) * rate - 1e-9), math.ceil((t0 + window) * rate - 1e-9))
    t = i / rate
    p = np.array([0.0, t0, row.scale, row.jump, row.c, row.impact, row.frequency])

    def x(q):
        return q[0] + q[2] * et.transient(t - q[1], level=1.0, frequency=q[6], impact=q[5],
                                          jump=q[3], c=q[4])

    base = x(p)
    J = np.empty((len(t), len(p)))
    for k in (0, 2, 3, 4, 5, 6):  # not the onset (see crb_peak)
        step = h * max(1.0, abs(p[k]))
        dp = np.zeros_like(p)
        dp[k] = step
        J[:, k] = (x(p + dp) - x(p - dp)) / (2 * step)
    J = np.delete(J, 1, axis=1)
    f = base - p[0]
    j = int(np.argmax(np.abs(f)))
    g = np.sign(f[j]) * J[j]
    g[0] = 0.0
    return sigma * math.sqrt(g @ np.linalg.solve(J.T @ J, g))


def test_crb_analytic_jacobian_matches_the_generator_numerically():
    rng = np.random.default_rng(4)
    shapes = et.random_shapes(6, rng, (10.0, 40.0))
    # onsets off the sample grid, so that the sampled step is not on a sample
    onsets = 1.0 + 2.0 * np.arange(6) + rng.uniform(0.0, 1e-3, 6)
    trace = et.engagement_trace(onsets, shapes, duration=14.0, noise=0.1, speeds=False)
    for row in trace.truth.itertuples(index=False):
        np.testing.assert_allclose(et.crb_peak(row, 0.1), _numerical_crb(row, 0.1), rtol=1e-3)


def test_onset_is_not_identifiable_between_samples():
    """Why crb_peak holds t0: with it, the Fisher matrix of the sampled model is singular (a
    shift of t0 within a sample is a change of A and B)."""
    row = et.engagement_trace([1.0004], et.random_shapes(1, np.random.default_rng(2)),
                              duration=3.0, speeds=False).truth.iloc[0]
    t = np.arange(500, 1500) / 1000.0

    def x(t0):
        return row.scale * et.transient(t - t0, level=1.0, frequency=row.frequency,
                                        impact=row.impact, jump=row.jump, c=row.c)

    # the samples after a t0 shift of 0.3 samples are fitted exactly by the same model with
    # other linear coefficients: residual at rounding level
    tau = np.maximum(t - 1.0004, 0.0)
    s, w = math.log(10.0) / row.impact, 2 * math.pi * row.frequency
    A = np.column_stack([t >= 1.0004, np.exp(-s * tau) * np.cos(w * tau) * (t >= 1.0004),
                         np.exp(-s * tau) * np.sin(w * tau) * (t >= 1.0004)]).astype(float)
    y = x(1.0007)
    resid = y - A @ np.linalg.lstsq(A, y, rcond=None)[0]
    assert np.abs(resid).max() < 1e-9 * np.abs(y).max()


def test_two_per_cent_at_20_db_is_out_of_reach_of_any_unbiased_estimator():
    """For the issue's shapes at 20 dB (noise sigma = peak / 10) the bound lets well under 95 %
    of the events fall within 2 % (docs: ~58 %), so the issue's target cannot be met there; at
    30 dB it can (> 95 %)."""
    rng = np.random.default_rng(8)
    shapes = et.random_shapes(40, rng, (30.0, 30.0))
    onsets = 1.0 + 2.0 * np.arange(40) + rng.uniform(0.0, 1e-3, 40)
    trace = et.engagement_trace(onsets, shapes, duration=82.0, noise=0.1, speeds=False)
    share = {}
    for snr in (20.0, 30.0):
        sd = np.array([et.crb_peak(r, r.amplitude_peak * 10 ** (-snr / 20)) / r.amplitude_peak
                       for r in trace.truth.itertuples(index=False)])
        share[snr] = float(np.mean(erf(0.02 / (sd * math.sqrt(2)))))
    assert 0.45 < share[20.0] < 0.75
    assert share[30.0] > 0.95


def test_amplitude_error_at_20_db_is_near_the_bound():
    """Three records of eight engagements at 20 dB (noise, hum, drift, glitches, dropouts as in
    the accuracy table): the peak errors in units of each event's bound have a mean square
    below 2.2 (measured over 160 such events: 1.3, the bound taking the hum and drift as known;
    1.04 in white noise alone; the sampling sd for 24 events is ~0.4), a mean within 0.8 (160
    events: +0.09), and none beyond 4.5 bound-sigmas."""
    z = []
    for r in range(3):
        sigma = 1.0
        amp = 10.0 * sigma * math.sqrt(1.0 + 0.3 ** 2 / 2.0)  # 20 dB with the hum
        trace = et.campaign(8, seed=700 + r, amplitudes=(amp, amp), noise=sigma,
                            hum=0.3 * sigma, drift=0.5, glitches=5, dropouts=2, spacing=10.0)
        df = detect_events(trace.recording)
        assert len(df) == 8
        for row, (_, found) in zip(trace.truth.itertuples(index=False), df.iterrows()):
            assert abs(found.onset_time - row.onset_time) < 0.05
            err = found.amplitude_peak / row.amplitude_peak - 1.0
            z.append(err / (et.crb_peak(row, sigma) / row.amplitude_peak))
    z = np.asarray(z)
    assert np.mean(z ** 2) < 2.2
    assert abs(np.mean(z)) < 0.8
    assert np.abs(z).max() < 4.5
