"""Validation metrics: hand-computed small cases, scipy/statsmodels where they overlap, closed
forms, and the paper's numbers recomputed from data/paper/reported.toml."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import special, stats

from toolkit.errors import InputError
from toolkit.validation.campaign import (u_pooling_reference, u_pooling_reference_statistics,
                                         uniform_ks)
from toolkit.validation import (Alternative, area_metric, area_reference, area_validation,
                                band_fraction, bootstrap_intervals, deviation, extreme_cdf,
                                modified_area, order_statistic, paper_deviations,
                                peak_underread, peak_underread_closed_form, power_at,
                                power_analysis, two_sample_tests, u_pooling, u_values, vv20,
                                wilks_confidence)
from toolkit.validation.areametric import quantile_area
from toolkit.validation.campaign import torque_trend, uniform_area
from toolkit.validation.paper import load_reported
from toolkit.validation.vv20 import MeasurementUncertainty

A, B = 12.51, 32.91  # the paper's band, read here only for the notes' sampling-noise check


# ---------------------------------------------------------------- the paper's own numbers
def test_paper_max_deviation_reproduces_relative_to_theory():
    pd_ = paper_deviations()
    mx = pd_.maximum
    rep = load_reported()
    m, t = rep["measured"]["max_amplitude"]["value"], rep["model"]["band_max"]["value"]
    assert mx.deviation.relative_to_theory == pytest.approx(100 * (m - t) / t, rel=1e-12)
    assert mx.deviation.relative_to_theory == pytest.approx(-3.555, abs=5e-4)  # signed: below
    assert mx.reproduces and mx.reading == "relative to theory"


def test_paper_min_deviation_does_not_reproduce():
    mn = paper_deviations().minimum
    assert mn.deviation.relative_to_theory == pytest.approx(12.47, abs=0.005)
    assert mn.deviation.relative_to_measured == pytest.approx(11.09, abs=0.005)
    assert not mn.reproduces and mn.reading == "none"
    # what the theoretical minimum would have to be for 8.86%
    assert mn.implied_theory_relative_to_theory == pytest.approx(12.92, abs=0.005)
    assert mn.implied_theory_relative_to_measured == pytest.approx(12.82, abs=0.005)
    alt = mn.alternatives["model.driven_rotor_response"]
    assert alt.relative_to_theory == pytest.approx(12.20, abs=0.005)
    assert alt.relative_to_measured == pytest.approx(10.87, abs=0.005)


def test_deviation_sign_and_errors():
    d = deviation("max", 9.0, 10.0)
    assert d.relative_to_theory == pytest.approx(-10.0)
    assert d.relative_to_measured == pytest.approx(-100.0 / 9.0)
    with pytest.raises(InputError):
        deviation("min", 1.0, 0.0)


def test_paper_deviations_from_a_modified_file(tmp_path):
    rep = load_reported()
    rep["derived"]["deviation_min"]["value"] = 12.47
    pd_ = paper_deviations(rep)
    assert pd_.minimum.reproduces and pd_.minimum.reading == "relative to theory"


# ---------------------------------------------------------------- order statistics
def test_sampling_noise_uniform_band_matches_notes():
    """notes/validation.md: uniform [12.51, 32.91], n = 20: E[min] 13.48, E[max] 31.94."""
    U = stats.Uniform(a=A, b=B)
    assert order_statistic(U, 20, "min").expected == pytest.approx(13.48, abs=0.005)
    assert order_statistic(U, 20, "max").expected == pytest.approx(31.94, abs=0.005)
    # closed form a + (b - a) r / (n + 1)
    assert order_statistic(U, 20, "max").expected == pytest.approx(A + (B - A) * 20 / 21, rel=1e-10)


def test_sampling_noise_right_triangular_matches_notes_and_beta_closed_form():
    """Right-triangular (omega_r^2 uniform, amplitude linear in omega_r): 16.48 / 32.41."""
    T = stats.triang(c=1.0, loc=A, scale=B - A)
    e_min = A + (B - A) * special.beta(1.5, 20) / special.beta(1, 20)
    e_max = A + (B - A) * special.beta(20.5, 1) / special.beta(20, 1)
    assert order_statistic(T, 20, "min").expected == pytest.approx(e_min, abs=1e-4)
    assert order_statistic(T, 20, "max").expected == pytest.approx(e_max, abs=1e-4)
    assert e_min == pytest.approx(16.48, abs=0.005) and e_max == pytest.approx(32.41, abs=0.005)


def test_ecdf_order_statistic_converges_to_distribution():
    # a stratified "sample" (quantiles at (k - 1/2)/m) so that only the method's error remains
    sample = A + (B - A) * np.sqrt((np.arange(20_000) + 0.5) / 20_000)
    T = stats.triang(c=1.0, loc=A, scale=B - A)
    for which in ("min", "max"):
        for method in ("ecdf", "smooth"):
            e = order_statistic(sample, 20, which, method=method)
            ref = order_statistic(T, 20, which)
            assert e.expected == pytest.approx(ref.expected, abs=2e-3)
            assert e.interval[0] == pytest.approx(ref.interval[0], abs=5e-3)
            assert e.interval[1] == pytest.approx(ref.interval[1], abs=5e-3)


def test_ecdf_order_statistic_hand_case():
    """Sample {1, 2}, n = 2: max is 2 unless both draws are 1 -> E[max] = 1/4 + 2 * 3/4."""
    e = order_statistic([1.0, 2.0], 2, "max", observed=2.0)
    assert e.expected == pytest.approx(1.75, rel=1e-12)
    assert e.std == pytest.approx(math.sqrt(0.25 * 0.75), rel=1e-12)
    # tails: the exact Monte Carlo test. Of the 4 exchangeable draws (2 samples, 2 trials) the
    # trials are the two lowest with probability 1/C(4, 2) = 1/6, the only way fewer than
    # k_< = 1 sample lies below their max -> P(>=) = 5/6 (the ECDF plug-in said 1 - (1/2)^2 = 3/4)
    assert e.p_ge == pytest.approx(5 / 6, rel=1e-12) and e.p_le == pytest.approx(1.0, rel=1e-12)
    mn = order_statistic([1.0, 2.0], 2, "min", observed=1.0)
    assert mn.expected == pytest.approx(1.25) and mn.p_le == pytest.approx(5 / 6, rel=1e-12)
    assert mn.p_ge == pytest.approx(1.0, rel=1e-12)


def test_new_style_distribution_uses_scipy_order_statistic_and_tails():
    U = stats.Uniform(a=0.0, b=1.0)
    e = order_statistic(U, 10, "max", observed=0.9)
    assert e.method == "distribution"
    assert e.p_le == pytest.approx(0.9**10, rel=1e-12)
    assert e.p_ge == pytest.approx(1 - 0.9**10, rel=1e-12)
    assert e.interval == pytest.approx((0.025 ** 0.1, 0.975 ** 0.1), rel=1e-9)
    mn = order_statistic(U, 10, "min", observed=0.05)
    assert mn.p_le == pytest.approx(1 - 0.95**10, rel=1e-12)


def test_p_value_monte_carlo_standard_error_against_repetition():
    """The delta-method s.e. of the order-statistic p-value matches the scatter of p over
    independent Monte Carlo predictions (uniform, m = 1000, n = 20, measured max at F = 0.99,
    the closed form 2·20·0.99^19·sqrt(0.99·0.01/1000) = 0.104)."""
    rng = np.random.default_rng(11)
    ps, ses = [], []
    for _ in range(400):
        e = order_statistic(rng.random(1000), 20, "max", observed=0.99)
        ps.append(e.p_two_sided)
        ses.append(e.p_mc_se)
    closed = 2 * 20 * 0.99**19 * math.sqrt(0.99 * 0.01 / 1000)
    assert np.mean(ps) == pytest.approx(2 * (1 - 0.99**20), abs=0.02)
    assert np.std(ps, ddof=1) == pytest.approx(closed, rel=0.15)
    assert np.median(ses) == pytest.approx(closed, rel=0.1)
    mn = order_statistic(rng.random(1000), 20, "min", observed=0.01)
    assert mn.p_mc_se == pytest.approx(closed, rel=0.35)
    assert order_statistic(stats.Uniform(a=0.0, b=1.0), 20, "max", observed=0.99).p_mc_se is None


def test_extreme_cdf_against_simulation():
    rng = np.random.default_rng(0)
    y = rng.normal(20, 3, 5000)
    maxes = rng.choice(y, size=(20000, 20)).max(axis=1)
    xs = np.array([22.0, 25.0, 27.0])
    assert extreme_cdf(xs, y, 20, "max") == pytest.approx(
        [np.mean(maxes <= v) for v in xs], abs=0.01)
    with pytest.raises(InputError):
        extreme_cdf(xs, y, 0, "max")


# ---------------------------------------------------------------- area metrics
def test_area_metric_hand_cases_and_scipy():
    assert area_metric([0.0, 1.0], [0.5]) == pytest.approx(0.5)
    assert area_metric([1.0, 2.0, 3.0], [1.0, 2.0, 3.0]) == 0.0
    assert area_metric([0.0], [2.0]) == pytest.approx(2.0)
    rng = np.random.default_rng(1)
    x, y = rng.normal(size=17), rng.normal(0.3, 1.2, size=331)
    assert quantile_area(np.sort(x), np.sort(y)) == pytest.approx(
        stats.wasserstein_distance(x, y), rel=1e-10)
    # independent: integrate |F - S| on a fine grid
    grid = np.linspace(-6, 6, 400_001)
    F = np.searchsorted(np.sort(y), grid, side="right") / y.size
    S = np.searchsorted(np.sort(x), grid, side="right") / x.size
    assert np.trapezoid(np.abs(F - S), grid) == pytest.approx(area_metric(x, y), rel=1e-3)


def test_area_reference_of_uniform_matches_direct_loop():
    rng = np.random.default_rng(2)
    x, y = rng.uniform(0, 1, 10), rng.uniform(0, 1, 500)
    ref = area_reference(x, y, n_sim=50, seed=4)
    # random splits of the pooled values: the first 10 of each permutation against the rest
    pooled = np.concatenate([np.sort(x), np.sort(y)])
    keys = np.random.default_rng(4).random((50, 510))
    splits = pooled[np.argsort(keys, axis=1)]
    direct = [stats.wasserstein_distance(s[:10], s[10:]) for s in splits]
    assert ref == pytest.approx(direct, rel=1e-10)


def test_area_metric_rejects_a_right_model_at_its_level_with_a_small_prediction():
    """A right model (measured and predicted samples from one normal law), n = 20 trials
    against m = 50 predicted runs, 400 campaigns: the area test at 5 % rejects about 5 %.
    Taking the 50 predicted values as the model's distribution itself (the measured side
    drawn alone) rejected 13.5 % of these campaigns. Tolerance: +-3.3 binomial standard
    errors of 400 campaigns (1.1 %)."""
    rng = np.random.default_rng(7)
    rejected = 0
    for k in range(400):
        predicted, measured = rng.normal(20, 4, 50), rng.normal(20, 4, 20)
        rejected += area_validation(measured, predicted, n_sim=500, seed=k).p_value <= 0.05
    assert 0.05 - 0.036 <= rejected / 400 <= 0.05 + 0.036


def test_area_validation_p_value_detects_a_shift():
    rng = np.random.default_rng(5)
    y = rng.uniform(10, 30, 4000)
    ok = area_validation(rng.uniform(10, 30, 20), y, n_sim=1000, seed=1)
    bad = area_validation(rng.uniform(10, 30, 20) + 8.0, y, n_sim=1000, seed=1)
    assert ok.p_value > 0.05 and bad.p_value < 0.01
    # perfect-model mean area for Uniform(10, 30), n = 20: 20 * E|S_n - F| area ~ 20 * 0.07
    assert 0.8 < ok.reference_mean < 2.2


def test_modified_area_identity_and_sides():
    rng = np.random.default_rng(6)
    x, y = rng.normal(20, 2, 20), rng.normal(21, 2, 3000)
    tiny = modified_area(x, y, level=1e-12)
    assert tiny.delta == pytest.approx(0.0, abs=1e-9)
    assert tiny.d_plus + tiny.d_minus == pytest.approx(area_metric(x, y), rel=1e-6)
    # the model above the data by 5 N*m: all the area is on the d- side
    far = modified_area(x, y + 5.0)
    assert far.d_plus == 0.0 and far.d_minus > 4.0
    t = stats.t.ppf(0.975, 19) * np.std(x, ddof=1) / np.sqrt(20)
    assert far.delta == pytest.approx(t, rel=1e-12)
    # hand case: data {0, 2} (delta = t * 1.414/1.414 * ...), model {10}
    hand = modified_area([0.0, 2.0], [10.0])
    d = stats.t.ppf(0.975, 1) * math.sqrt(2.0) / math.sqrt(2.0)
    assert hand.d_minus == pytest.approx(max(10 - 0 - d, 0) / 2 + max(10 - 2 - d, 0) / 2)


# ---------------------------------------------------------------- V&V 20 and under-read
@pytest.mark.parametrize("f", [10.0, 12.5, 20.0, 25.0, 50.0])
def test_peak_underread_matches_closed_form_for_undamped_integer_ratio(f):
    # |x| peaks every half period: with fs / (2 f) an integer every peak is sampled alike
    r = peak_underread(f, fs=1000.0, damping_ratio=0.0)
    mean, worst = peak_underread_closed_form(f, 1000.0)
    assert r.mean == pytest.approx(mean, rel=1e-4)
    assert r.worst == pytest.approx(worst, rel=1e-3)


def test_peak_underread_values_at_50_hz_and_damped():
    mean, worst = peak_underread_closed_form(50.0, 1000.0)
    assert mean == pytest.approx(1 - math.sin(math.pi / 20) / (math.pi / 20), rel=1e-12)
    assert 100 * mean == pytest.approx(0.411, abs=0.001) and 100 * worst == pytest.approx(1.231, abs=0.001)
    # damped: the first peak dominates, so the nearest-sample law holds even off integer ratios
    d = peak_underread(33.0, damping_ratio=0.064)
    assert d.mean == pytest.approx(peak_underread_closed_form(33.0)[0], rel=0.03)
    with pytest.raises(InputError):
        peak_underread(600.0)


def test_vv20_hand_case():
    x = np.array([10.0, 12.0, 14.0])
    y = np.array([11.0, 13.0, 15.0, 11.0, 13.0, 15.0])
    mu = MeasurementUncertainty(meter_rating=200.0, meter_accuracy=0.001,
                                frequency_range=(10.0, 20.0), damping_ratio=0.0, fs=1000.0)
    r = vv20(x, y, measurement=mu, u_num_rel=0.01, u_input_rel=0.0, k=2.0)
    assert r.E == pytest.approx(1.0)
    u_meter = 0.2 / math.sqrt(3)
    ur = peak_underread(20.0, damping_ratio=0.0)
    u_samp = ur.rms * 12.0
    u_scatter = 2.0 / math.sqrt(3)
    u_D = math.sqrt(u_meter**2 + u_samp**2 + u_scatter**2)
    u_in = np.std(y, ddof=1) / math.sqrt(6)
    u_val = math.sqrt(0.13**2 + u_in**2 + u_D**2)
    assert r.u_D == pytest.approx(u_D, rel=1e-12) and r.u_val == pytest.approx(u_val, rel=1e-12)
    # Welch-Satterthwaite: the scatter from 2 degrees of freedom, the Monte Carlo part from 5
    dof = u_val**4 / (u_scatter**4 / 2 + u_in**4 / 5)
    assert r.dof == pytest.approx(dof, rel=1e-12)
    k_t = stats.t.ppf(stats.norm.cdf(2.0), dof)
    assert r.k == pytest.approx(k_t, rel=1e-12) and r.k_stated == 2.0
    assert r.interval == pytest.approx((1 - k_t * u_val, 1 + k_t * u_val))
    assert r.contains_zero


# ---------------------------------------------------------------- tests, band, bootstrap
def test_two_sample_tests_agree_with_scipy():
    rng = np.random.default_rng(8)
    x, y = rng.normal(0, 1, 20), rng.normal(0.2, 1, 500)
    t = two_sample_tests(x, y, n_resamples=499, seed=3)
    assert t.ks.p_value == pytest.approx(stats.ks_2samp(x, y).pvalue, rel=1e-12)
    assert t.cvm.statistic == pytest.approx(stats.cramervonmises_2samp(x, y).statistic)
    ad = stats.anderson_ksamp([np.sort(x), np.sort(y)], variant="midrank",
                              method=stats.PermutationMethod(499, rng=np.random.default_rng(3)))
    assert t.ad.p_value == pytest.approx(ad.pvalue, rel=1e-12)
    assert t.ad.p_value < 0.25 or t.ad.p_value > 0.25  # permutation p is not capped at 0.25
    assert 0.0 < t.ad.p_value <= 1.0


def test_band_fraction_clopper_pearson():
    x = np.arange(20.0)
    b = band_fraction(x, (2.0, 18.0))
    assert (b.inside, b.below, b.above) == (17, 2, 1)
    lo = stats.beta.ppf(0.025, 17, 4)
    hi = stats.beta.ppf(0.975, 18, 3)
    assert b.ci == pytest.approx((lo, hi), rel=1e-9)
    assert wilks_confidence(20, 0.9) == pytest.approx(0.61, abs=0.005)


def test_bootstrap_mean_interval_is_near_t_interval():
    rng = np.random.default_rng(9)
    x = rng.normal(20, 2, 40)
    b = bootstrap_intervals(x, np.full(100, 20.0), n_resamples=4999, seed=1)
    t_lo, t_hi = stats.t.interval(0.95, 39, loc=x.mean(), scale=x.std(ddof=1) / np.sqrt(40))
    assert b["mean"].ci[0] == pytest.approx(t_lo, abs=0.15)
    assert b["mean"].ci[1] == pytest.approx(t_hi, abs=0.15)
    assert set(b) == {"mean", "median"}


# ---------------------------------------------------------------- power
def test_power_uniform_vs_triangular_matches_notes():
    """notes/validation.md: at n = 20, CvM 0.76 and KS 0.67 tell a uniform from a triangular."""
    rng = np.random.default_rng(10)
    U = rng.uniform(A, B, 20000)
    T = A + (B - A) * np.sqrt(rng.uniform(size=20000))
    p = power_at(U, Alternative("sample", sample=tuple(T)), 20, n_sim=4000, seed=2)
    assert p["cvm"] == pytest.approx(0.76, abs=0.03)
    assert p["ks"] == pytest.approx(0.67, abs=0.03)


def test_power_null_is_alpha_and_t_test_n_matches_statsmodels():
    rng = np.random.default_rng(11)
    y = rng.normal(20, 4, 5000)
    p0 = power_at(y, Alternative("shift", 0.0), 20, n_sim=4000, seed=3)
    assert p0["ks"] == pytest.approx(0.05, abs=0.015) and p0["cvm"] == pytest.approx(0.05, abs=0.015)
    r = power_analysis(y, Alternative("shift", 1.0), n_current=20, n_grid=(10, 50, 200),
                       n_sim=500, seed=1)
    # t-test power: effect 1/4, closed form n = ((z_.975 + z_.8) / 0.25)^2 + ~2
    n_approx = ((stats.norm.ppf(0.975) + stats.norm.ppf(0.8)) / 0.25) ** 2
    assert r.n_required["t_mean"] == pytest.approx(n_approx, abs=4)
    assert r.power_curve["cvm"][0] < r.power_curve["cvm"][-1]


# ---------------------------------------------------------------- campaigns
def test_uniform_area_exact():
    assert uniform_area([0.5]) == pytest.approx(0.25)
    assert uniform_area([0.0]) == pytest.approx(0.5)
    u = np.random.default_rng(12).uniform(size=13)
    assert uniform_area(u) == pytest.approx(
        stats.wasserstein_distance(u, np.linspace(0, 1, 1_000_001)), abs=1e-5)


def test_u_pooling_perfect_and_biased():
    rng = np.random.default_rng(13)
    conds = {}
    for t in (4.0, 6.0, 8.0):
        pred = rng.normal(3 * t, 2, 3000)
        # measured at the model's own quantiles: u is nearly the uniform grid
        conds[t] = (stats.norm.ppf((np.arange(15) + 0.5) / 15, 3 * t, 2), pred)
    ok = u_pooling(conds, n_sim=2000, seed=1)
    assert ok.n == 45 and ok.area < 0.02 and ok.area_p_value > 0.5
    biased = {t: (m + 3.0, p) for t, (m, p) in conds.items()}
    assert u_pooling(biased, n_sim=2000, seed=1).area_p_value < 0.01
    assert u_values([0.0, 1.0, 5.0], [1.0, 2.0, 3.0, 4.0]) == pytest.approx([0.0, 0.125, 1.0])


def test_u_pooling_reference_matches_a_direct_loop():
    """Each simulation: per condition n measured and m predicted values drawn from the m
    predicted samples (ties among them included), the measured ones' mid-point u-values under
    the drawn prediction (u_values), pooled; the area against Uniform(0, 1)."""
    rng = np.random.default_rng(21)
    # ties, none; sorted, as the reference draws positions in the sorted sample
    conds = [(4, np.sort(np.round(rng.normal(20, 3, 40), 0))), (6, np.sort(rng.normal(30, 3, 25)))]
    ref = u_pooling_reference(conds, n_sim=30, seed=5)
    # two streams per condition (measured, predicted), one double per index
    streams = [np.random.default_rng(s) for s in np.random.SeedSequence(5).spawn(4)]
    idx = [tuple(np.floor(streams[2 * c + side].random((30, size)) * y.size).astype(int)
                 for side, size in ((0, n), (1, y.size)))
           for c, (n, y) in enumerate(conds)]
    pooled = [np.concatenate([u_values(y[ix[i]], y[iy[i]]) for (_, y), (ix, iy) in zip(conds, idx)])
              for i in range(30)]
    assert ref == pytest.approx([uniform_area(u) for u in pooled], rel=1e-12)
    # the KS reference comes from the same simulated campaigns, D as scipy computes it
    areas, ks = u_pooling_reference_statistics(conds, n_sim=30, seed=5)
    assert np.array_equal(areas, ref)
    assert ks == pytest.approx([stats.kstest(u, "uniform").statistic for u in pooled], abs=1e-12)


def test_uniform_ks_is_scipys_statistic():
    rng = np.random.default_rng(4)
    for n in (1, 2, 7, 40):
        u = rng.random(n)
        assert uniform_ks(u) == pytest.approx(stats.kstest(u, "uniform").statistic, abs=1e-15)
    batch = rng.random((5, 12))
    assert uniform_ks(batch) == pytest.approx([stats.kstest(r, "uniform").statistic
                                               for r in batch], abs=1e-15)


def _right_model_rejection_rate(p_value: str) -> float:
    """Share of 400 campaigns of a right model (two conditions of n = 10 trials against m = 30
    predicted runs each) whose u-pooling ``p_value`` is at most 5 %."""
    rng = np.random.default_rng(3)
    rejected = 0
    for k in range(400):
        conds = {lv: (rng.normal(20, 4, 10), rng.normal(20, 4, 30)) for lv in (3.0, 6.0)}
        rejected += getattr(u_pooling(conds, n_sim=500, seed=k), p_value) <= 0.05
    return rejected / 400


def test_u_pooling_rejects_a_right_model_at_its_level_with_small_predictions():
    """The pooled area test at 5 % rejects a right model about 5 % of the time. With the
    u-values' reference drawn Uniform(0, 1) (the 30 predicted values taken as F itself) it
    rejected 10.3 %. Tolerance: +-3.3 binomial standard errors of 400 campaigns (1.1 %)."""
    assert abs(_right_model_rejection_rate("area_p_value") - 0.05) <= 0.036


def test_u_pooling_ks_p_value_holds_its_level_with_small_predictions():
    """The KS p-value came from scipy's formula, which takes the 30 predicted runs per
    condition as F itself: a right model was rejected 12.5 % of the time at 5 % (2000
    campaigns). It is now read against the same perfect-model reference as the area.
    Tolerance: +-3.3 binomial standard errors of 400 campaigns (1.1 %)."""
    assert abs(_right_model_rejection_rate("ks_p_value") - 0.05) <= 0.036


def test_area_and_u_pooling_read_their_references_by_one_monte_carlo_p_value():
    """The area metric and the u-pooling each wrote the (1 + k)/(1 + K) p-value and its floor
    1/(1 + K) out; both now call monte_carlo_p_value. The numbers are those of the seeded
    references counted here, and a measurement beyond every reference sits at the floor."""
    from toolkit.validation.areametric import monte_carlo_p_value

    rng = np.random.default_rng(3)
    y = rng.normal(20, 3, 400)
    x = rng.normal(21, 3, 12)
    a = area_validation(x, y, n_sim=300, seed=2)
    ref = area_reference(x, y, n_sim=300, seed=2)
    assert (a.p_value, a.p_value_floor) == ((1 + np.sum(ref >= a.d)) / 301, 1 / 301)
    u = u_pooling({6.0: (x, y)}, n_sim=300, seed=2)
    uref = u_pooling_reference([(x.size, y)], n_sim=300, seed=2)
    assert u.area_p_value == pytest.approx((1 + np.sum(uref >= u.area)) / 301, abs=1e-15)
    assert u.area_p_value_floor == 1 / 301
    assert monte_carlo_p_value(ref, ref.max() + 1.0) == (1 / 301, 1 / 301)
    assert monte_carlo_p_value(ref, ref.min() - 1.0) == (1.0, 1 / 301)


def test_torque_trend_against_closed_form_ols():
    t = np.repeat([4.0, 6.0, 8.0], 5)
    a = 2.0 + 3.0 * t + np.tile([-1.0, -0.5, 0.0, 0.5, 1.0], 3)
    tr = torque_trend(t, a)
    assert tr.ols_params["slope"] == pytest.approx(3.0) and tr.ols_params["const"] == pytest.approx(2.0)
    s = np.sqrt(np.sum((a - 2 - 3 * t) ** 2) / 13)
    x0 = 6.0
    se = s * np.sqrt(1 + 1 / 15 + (x0 - t.mean()) ** 2 / np.sum((t - t.mean()) ** 2))
    row = tr.prediction[1]
    assert row["obs_ci_upper"] == pytest.approx(20.0 + stats.t.ppf(0.975, 13) * se, rel=1e-10)
    assert tr.rlm_params["slope"] == pytest.approx(3.0, abs=1e-6)
    with pytest.raises(InputError):
        torque_trend([6.0, 6.0, 6.0], [1.0, 2.0, 3.0])
