"""How often the validation's decisions reject a right model, at the sizes the toolkit uses.

A right model: measured and predicted amplitudes drawn from one distribution, shaped like the
model's (the paper's band [12.51, 32.91] N·m with amplitude linear in ω_r and ω_r² uniform, so
more mass near the top), continuous or rounded as a user's --predicted file may be. Each test
counts rejections at the 5 % level over R simulated comparisons and allows the binomial Monte
Carlo error: under a level-0.05 test the count is Binomial(R, 0.05), and the bound used is
0.05 + 3 sqrt(0.05 · 0.95 / R) (a right test exceeds it with probability about 0.002). A power
check against a 1-sd shift keeps a "fix" from passing by never rejecting. docs/validation.md
records the measured levels of every decision.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from toolkit.validation.twosample import cramervonmises_statistic, two_sample_tests

BAND = (12.51, 32.91)


def amplitudes(rng, size, decimals=None):
    """Draws of the right-triangular amplitude on the paper's band, rounded if asked."""
    x = BAND[0] + (BAND[1] - BAND[0]) * np.sqrt(rng.random(size))
    return x if decimals is None else np.round(x, decimals)


def level_bound(reps: int, alpha: float = 0.05) -> float:
    """alpha plus three binomial standard errors of a rejection rate over ``reps`` trials."""
    return alpha + 3.0 * math.sqrt(alpha * (1.0 - alpha) / reps)


def test_cramer_von_mises_statistic_is_scipys_without_ties_and_the_ecdf_definition_with_them():
    from scipy import stats

    rng = np.random.default_rng(0)
    x, y = rng.random(7), rng.random(40)
    assert cramervonmises_statistic(x, y) == pytest.approx(stats.cramervonmises_2samp(x, y).statistic,
                                                           rel=1e-12)
    # with ties: n m / N² Σ over the pooled values of (F_n - G_m)², each ECDF counting <= z
    x, y = np.round(rng.random(6), 1), np.round(rng.random(30), 1)
    z = np.concatenate([x, y])
    f = np.searchsorted(np.sort(x), z, side="right") / x.size
    g = np.searchsorted(np.sort(y), z, side="right") / y.size
    expected = x.size * y.size / z.size**2 * np.sum((f - g) ** 2)
    assert cramervonmises_statistic(x, y) == pytest.approx(expected, rel=1e-12)
    # batched as scipy.stats.permutation_test calls it
    xb, yb = rng.random((4, 5)), rng.random((4, 30))
    assert np.allclose(cramervonmises_statistic(xb, yb),
                       [cramervonmises_statistic(a, b) for a, b in zip(xb, yb)], rtol=1e-12)


def test_cramer_von_mises_holds_its_level_with_tied_predictions():
    """scipy's rank formula counts ties as spread: predictions rounded to 0.1 N·m (m = 200 on a
    20 N·m band, the tie density of m = 2000 rounded to 0.01 N·m) rejected a right model 17 % of
    the time at 5 % with n = 3 trials (4000 comparisons). The permutation p-value of the ECDF
    statistic holds the level."""
    rng = np.random.default_rng(11)
    reps = 400
    rejected = sum(two_sample_tests(amplitudes(rng, 3, 1), amplitudes(rng, 200, 1), n_resamples=199,
                                    seed=r).cvm.p_value < 0.05 for r in range(reps))
    assert rejected / reps <= level_bound(reps)


def test_cramer_von_mises_detects_a_one_sd_shift():
    rng = np.random.default_rng(12)
    reps = 100
    hits = 0
    for r in range(reps):
        y = amplitudes(rng, 200, 1)
        hits += two_sample_tests(amplitudes(rng, 20) + np.std(y), y, n_resamples=199,
                                 seed=r).cvm.p_value < 0.05
    assert hits / reps >= 0.8  # measured 0.95 at n = 20, m = 200 (docs/validation.md Sec. 7)


def test_cramer_von_mises_permutation_floor_is_reported():
    rng = np.random.default_rng(13)
    res = two_sample_tests(amplitudes(rng, 20), amplitudes(rng, 200), n_resamples=199)
    assert res.cvm.p_value_floor == pytest.approx(1.0 / 200.0)
    assert res.cvm.p_value >= res.cvm.p_value_floor


def test_vv20_interval_holds_zero_at_its_coverage_with_few_trials():
    """E ± k u_val with the normal k = 2 (95.45 %) held zero for a right model only about 82 %
    of the time with n = 3 trials (|t_2| > 2 has probability 0.18): u_val's scatter part is
    estimated from n - 1 degrees of freedom. The t factor at the Welch-Satterthwaite degrees of
    freedom holds the coverage. Normal amplitudes here, for which the t factor is exact up to
    the Welch-Satterthwaite approximation; the skewed amplitude shape is measured in
    docs/validation.md Sec. 6."""
    from scipy import stats

    from toolkit.validation.vv20 import vv20

    rng = np.random.default_rng(21)
    reps, alpha = 800, 2.0 * stats.norm.sf(2.0)
    outside = sum(not vv20(rng.normal(22.0, 4.0, 3), rng.normal(22.0, 4.0, 2000)).contains_zero
                  for _ in range(reps))
    assert outside / reps <= level_bound(reps, alpha)
    shifted = sum(not vv20(rng.normal(26.0, 4.0, 20), rng.normal(22.0, 4.0, 2000)).contains_zero
                  for _ in range(100))
    assert shifted >= 80  # a 1-sd bias at n = 20: power about 0.98


def test_area_metric_holds_its_level_with_a_small_prediction():
    """The area metric's reference redrew both sides from the m predicted values (a bootstrap):
    the n and m redraws share atoms of the one sample, so they lay closer than trials and runs
    of the continuous model. With m = 10 runs (the least validate takes), n = 20 trials it
    rejected a right model 12 % of the time at 5 % (10 % at n = 3; 7.6 % at m = 20, n = 10;
    5.9-7.5 % at m = 30, n = 20). The permutation reference (random splits of the pooled n + m
    values) is exact for exchangeable samples: 4.5-5 % at the same sizes."""
    from toolkit.validation.areametric import area_validation

    rng = np.random.default_rng(31)
    reps = 4000
    rejected = sum(area_validation(amplitudes(rng, 20), amplitudes(rng, 10), n_sim=999,
                                   seed=r).p_value < 0.05 for r in range(reps))
    assert rejected / reps <= level_bound(reps)
    hits = 0
    for r in range(200):
        y = amplitudes(rng, 30)
        hits += area_validation(amplitudes(rng, 20) + np.std(y), y, n_sim=199,
                                seed=r).p_value < 0.05
    assert hits / 200 >= 0.7  # measured 0.86 against a 1-sd shift (docs/validation.md Sec. 5)


def test_area_permutation_counts_the_splits_that_give_the_observed_d():
    """With tied values (amplitudes rounded to 0.1 N·m, n = 10, m = 30) many random splits
    reproduce the observed d, which the permutation p-value must count as reached; but d is
    computed by scipy's wasserstein_distance and the reference by the quantile form, a few
    ulp apart, and those below by rounding were dropped: 13 of the 26 here, p 0.284 for
    0.291. The count is checked against the reference's own value of d for the observed
    split."""
    from toolkit.validation.areametric import area_reference, area_validation, quantile_area

    rng = np.random.default_rng(1)
    x, y = (np.round(20.0 + rng.standard_normal(k), 1) for k in (10, 30))
    a = area_validation(x, y, n_sim=2000, seed=0)
    ref = area_reference(x, y, n_sim=2000, seed=0)
    d_own = float(quantile_area(np.sort(x), np.sort(y)))
    tied = np.isclose(ref, d_own, rtol=1e-12, atol=0.0)
    assert (ref[tied] < a.d).any()  # the case this test is about: ties a few ulp below d
    assert a.p_value == (1 + np.count_nonzero(tied | (ref > d_own))) / 2001
