"""The Cramer-Rao bounds of the peak amplitude and of the onset, the two-point bound of missing
the onset by 5 ms (tests/engagement_traces.py: crb_peak, crb_onset, onset_miss_bound), the
constrained onset profile of ingest.transient_onset.onset_rss, and the detector's errors against
the bounds (docs/detection-accuracy.md)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import functools

import numpy as np
from scipy.optimize import minimize
from scipy.special import erf
from scipy.stats import norm

sys.path.insert(0, str(Path(__file__).resolve().parent))

import engagement_traces as et  # noqa: E402

from ingest import detect_events  # noqa: E402
from ingest.transient_basis import basis  # noqa: E402
from ingest.transient_onset import START_SETS, onset_rss, start_rows  # noqa: E402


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


@functools.lru_cache(maxsize=1)
def _records_20db():
    """Three records of eight engagements at 20 dB (noise, hum, drift, glitches, dropouts as in
    the accuracy table; seeds other than the table's): (truth, detected) pairs, white sigma."""
    sigma = 1.0
    amp = 10.0 * sigma * math.sqrt(1.0 + 0.3 ** 2 / 2.0)  # 20 dB with the hum
    out = []
    for r in range(3):
        trace = et.campaign(8, seed=700 + r, amplitudes=(amp, amp), noise=sigma,
                            hum=0.3 * sigma, drift=0.5, glitches=5, dropouts=2, spacing=10.0)
        out.append((trace.truth, detect_events(trace.recording)))
    return out, sigma


def test_amplitude_error_at_20_db_is_near_the_bound():
    """Three records of eight engagements at 20 dB: the peak errors in units of each event's
    bound have a mean square below 2.2 (measured over 160 such events: 1.3, the bound taking
    the hum and drift as known; 1.04 in white noise alone; the sampling sd for 24 events is
    ~0.4), a mean within 0.8 (160 events: +0.09), and none beyond 4.5 bound-sigmas."""
    z = []
    records, sigma = _records_20db()
    for truth, df in records:
        assert len(df) == 8
        for row, (_, found) in zip(truth.itertuples(index=False), df.iterrows()):
            assert abs(found.onset_time - row.onset_time) < 0.05
            err = found.amplitude_peak / row.amplitude_peak - 1.0
            z.append(err / (et.crb_peak(row, sigma) / row.amplitude_peak))
    z = np.asarray(z)
    assert np.mean(z ** 2) < 2.2
    assert abs(np.mean(z)) < 0.8
    assert np.abs(z).max() < 4.5


def test_onset_at_20_db_within_5_ms():
    """The issue's onset target at 20 dB on the same 24 engagements: every onset within 5 ms
    and the mean error within 1 ms (measured: worst 2.5 ms, mean -0.05 ms; with the onset
    chosen by the BIC between free start and start from rest, before the start constraints:
    worst 6.0 ms, mean -1.3 ms). The onset errors in units of each event's crb_onset have a
    mean square below 3 (measured 1.4: the bound takes the hum and the drift as known, and
    holds the jump; see crb_onset)."""
    records, sigma = _records_20db()
    err, z = [], []
    for truth, df in records:
        for row, (_, found) in zip(truth.itertuples(index=False), df.iterrows()):
            err.append(found.onset_time - row.onset_time)
            z.append(err[-1] / et.crb_onset(row, sigma))
    err, z = np.asarray(err), np.asarray(z)
    assert np.abs(err).max() <= 5e-3, err
    assert abs(err.mean()) < 1e-3
    assert np.mean(z ** 2) < 3.0


def _shape_row(jump, c, frequency, impact, onset=1.0004):
    shape = et.random_shapes(1, np.random.default_rng(0))
    shape.loc[0, ["jump", "c", "frequency", "impact"]] = [jump, c, frequency, impact]
    return et.engagement_trace([onset], shape, duration=3.0, speeds=False).truth.iloc[0]


def _numerical_crb_onset(row, sigma, rate=1000.0, pre=0.5, window=0.5):
    """crb_onset in the generator's own parameters (pre level, onset, scale, c, impact,
    frequency; the jump fraction held, which for jump = 0 is crb_onset's "J held"), the
    Jacobian by central differences of et.transient (the onset step small enough that no sample
    changes side)."""
    t0 = float(row.onset_time)
    t = np.arange(math.ceil((t0 - pre) * rate - 1e-9), math.ceil((t0 + window) * rate - 1e-9)) \
        / rate
    p = np.array([0.0, t0, row.scale, row.c, row.impact, row.frequency])

    def x(q):
        return q[0] + q[2] * et.transient(t - q[1], level=1.0, frequency=q[5], impact=q[4],
                                          jump=row.jump, c=q[3])

    J = np.empty((len(t), len(p)))
    for k in range(len(p)):
        step = 1e-7 if k == 1 else 1e-6 * max(1.0, abs(p[k]))
        dp = np.zeros_like(p)
        dp[k] = step
        J[:, k] = (x(p + dp) - x(p - dp)) / (2 * step)
    return sigma * math.sqrt(np.linalg.inv(J.T @ J)[1, 1])


def test_onset_crb_matches_the_generator_numerically_for_starts_from_rest():
    for c, f, impact in ((0.3, 15.0, 0.15), (0.1, 40.0, 0.1), (0.5, 10.0, 0.2)):
        row = _shape_row(0.0, c, f, impact)
        np.testing.assert_allclose(et.crb_onset(row, 0.1), _numerical_crb_onset(row, 0.1),
                                   rtol=1e-3)


def test_onset_crb_grows_as_the_initial_slope_vanishes():
    """A start from rest with zero initial slope: a shift of the onset is, to first order, a
    change of the slope (the Fisher matrix is singular); the bound grows without limit as c ->
    0 and falls with more slope or a higher frequency."""
    b = [et.crb_onset(_shape_row(0.0, c, 10.0, 0.2), 0.1) for c in (0.3, 0.1, 0.01, 0.0)]
    assert b[0] < b[1] < b[2]
    assert b[3] > 100 * b[2] or not np.isfinite(b[3])
    assert et.crb_onset(_shape_row(0.0, 0.1, 40.0, 0.2), 0.1) < b[1]


def test_onset_miss_bound_properties():
    """The two-point bound: at least Q(D / 2 sigma) for the look-alike that is the same
    engagement shifted (the least distance is at most that one's, for the free-start class);
    never below the constrained class's (a subset of the free start); and, the least distance
    D being independent of the noise, Q(3 Q^-1(bound)) at a third of the noise."""
    row = _shape_row(0.0, 0.1, 10.0, 0.2)
    sigma = row.amplitude_peak / 10.0  # 20 dB of white noise
    t = np.arange(500, 1500) / 1000.0

    def x(t0):
        return row.scale * et.transient(t - t0, level=1.0, frequency=row.frequency,
                                        impact=row.impact, jump=row.jump, c=row.c)

    shifted = np.linalg.norm(x(row.onset_time) - x(row.onset_time - 0.01))
    free = et.onset_miss_bound(row, sigma, constrained=False)
    constrained = et.onset_miss_bound(row, sigma)
    assert free >= norm.sf(shifted / (2 * sigma)) - 1e-12
    assert free >= constrained - 1e-12
    assert constrained > 0.05  # this slow corner of the range: 5 ms is not reachable always
    np.testing.assert_allclose(et.onset_miss_bound(row, sigma / 3.0),
                               norm.sf(3.0 * norm.isf(constrained)), rtol=1e-4)


def test_onset_rss_is_the_constrained_least_squares_optimum():
    """onset_rss against scipy's SLSQP on the same inequality-constrained least squares
    (direction * jump >= 0, direction * initial slope >= 0) at each onset of a small grid, on a
    noisy slow start (where the free start's optimum breaks the constraints at early onsets)."""
    rng = np.random.default_rng(3)
    dt = 1e-3
    t = np.arange(0.0, 0.45, dt)
    y = 5.0 * et.transient(t - 0.0304, level=1.0, frequency=14.0, impact=0.15, jump=0.1, c=0.3)
    y = -(y + rng.normal(0.0, 0.8, len(t)))  # a negative step: direction -1
    rates, freqs = np.array([15.0]), np.array([14.0])
    grid = t[10:45:5]
    sets = onset_rss(t, y, grid, dt, rates, freqs, -1.0)
    rss, which = sets.min(axis=1), sets.argmin(axis=1)
    R = -start_rows(rates, freqs)
    for g, r_fast, k in zip(grid, rss, which):
        A = basis(t, g, dt, rates, freqs, soft=True)
        c0 = np.linalg.lstsq(A, y, rcond=None)[0]
        res = minimize(lambda c: float(np.sum((y - A @ c) ** 2)), c0,
                       jac=lambda c: -2.0 * A.T @ (y - A @ c), method="SLSQP",
                       constraints=[{"type": "ineq", "fun": lambda c: R @ c,
                                     "jac": lambda c: R}], options={"ftol": 1e-12,
                                                                    "maxiter": 500})
        np.testing.assert_allclose(r_fast, res.fun, rtol=1e-6)
        # the active set reported: its constraints hold with equality at SLSQP's optimum
        for row in {"free": (), "rest": (0,), "flat": (1,), "rest_flat": (0, 1)}[START_SETS[k]]:
            assert abs(R[row] @ res.x) < 1e-6 * np.abs(R[row]).sum() * np.abs(res.x).max()
    assert set(which) - {0}  # some onsets of the grid have a constraint active
