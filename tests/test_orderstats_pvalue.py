"""Order-statistic tail p-values from Monte Carlo samples: the exact Monte Carlo (rank) test,
never 0 (toolkit/validation/orderstats.py, docs/validation.md Sec. 4).

Checked against closed forms, scipy's beta-binomial distribution, a brute-force simulation of the
null, the ECDF plug-in for large m, and the test's size under a right model (exact and simulated).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import special, stats

from toolkit.validation import extremes, order_statistic
from toolkit.validation.orderstats import _tails


def _plugin_two_sided(sample_sorted, x, n, which):
    """The former ECDF plug-in: F(x)^n and 1 - F(x⁻)^n (0 beyond every sample)."""
    m = sample_sorted.size
    f_le = np.searchsorted(sample_sorted, x, side="right") / m
    f_lt = np.searchsorted(sample_sorted, x, side="left") / m
    if which == "max":
        p_le, p_ge = f_le**n, 1.0 - f_lt**n
    else:
        p_le, p_ge = 1.0 - (1.0 - f_le) ** n, (1.0 - f_lt) ** n
    return min(1.0, 2.0 * min(p_le, p_ge))


@pytest.mark.parametrize("m,n", [(2000, 20), (2000, 1), (200, 5), (50, 20)])
def test_max_above_every_sample_is_n_over_m_plus_n(m, n):
    """Beyond every sample: P(max_n >= x) = 1 - m/(m + n) = n/(m + n) > 0 (all n trials rank above
    the m samples), for both readings; n = 1 is the (1 + 0)/(1 + m) of areametric.py."""
    y = np.random.default_rng(m + n).normal(100.0, 5.0, m)
    for method in ("ecdf", "smooth"):
        e = order_statistic(y, n, "max", observed=y.max() + 1.0, method=method)
        assert e.p_ge == pytest.approx(n / (m + n), rel=1e-12)
        assert e.p_le == pytest.approx(1.0, rel=1e-12)
        assert e.p_two_sided == pytest.approx(min(1.0, 2 * n / (m + n)), rel=1e-12)
        assert e.p_two_sided > 0.0
    if n == 1:
        assert e.p_ge == pytest.approx(1 / (1 + m), rel=1e-12)
    # the plug-in 1 - (m/(m + 1))^n of the plus-one F is never below it (Bernoulli) and, for
    # m >> n, within n/(2m) relative of it
    plug = 1.0 - (m / (m + 1)) ** n
    assert plug >= n / (m + n) - 1e-15
    if m >= 100 * n:
        assert plug == pytest.approx(n / (m + n), rel=n / (2 * m))


def test_min_below_every_sample_mirrors_the_max():
    m, n = 2000, 20
    y = np.random.default_rng(3).gamma(4.0, 2.0, m)
    mn = order_statistic(y, n, "min", observed=y.min() - 0.5)
    assert mn.p_le == pytest.approx(n / (m + n), rel=1e-12)
    assert mn.p_ge == pytest.approx(1.0, rel=1e-12)
    assert mn.p_two_sided == pytest.approx(2 * n / (m + n), rel=1e-12)
    # mirror image at every position: the min of -y at -x has the max's tails swapped; the ECDF
    # with ties (integer-valued samples), the smooth reading without (its CDF at tied samples is
    # not mirror-symmetric: distribution.cdf keeps the lowest plotting position of a tie)
    z = np.random.default_rng(4).integers(0, 40, 300).astype(float)
    w = np.random.default_rng(4).random(300) * 40.0
    for sample, method in ((z, "ecdf"), (w, "ecdf"), (w, "smooth")):
        for x in (-1.0, 0.0, 7.0, 7.5, 20.0, 39.0, 40.0, float(w.max()), float(w.min())):
            a = order_statistic(sample, 7, "max", observed=x, method=method)
            b = order_statistic(-sample, 7, "min", observed=-x, method=method)
            assert (b.p_le, b.p_ge) == pytest.approx((a.p_ge, a.p_le), rel=1e-10, abs=1e-14)


def test_tails_are_the_beta_binomial_rank_distribution():
    """k = #(samples below the max of n) ~ BetaBinomial(m, n, 1) under the model: P(max <= x) =
    cdf(k_<=), P(max >= x) = sf(k_< - 1), with scipy.stats.betabinom as the independent check."""
    m, n = 500, 20
    z = np.sort(np.random.default_rng(5).integers(0, 200, m).astype(float))  # ties
    bb = stats.betabinom(m, n, 1)
    for x in (-1.0, 0.0, 50.0, 150.5, 190.0, 199.0, 250.0):
        k_lt = int(np.searchsorted(z, x, side="left"))
        k_le = int(np.searchsorted(z, x, side="right"))
        e = order_statistic(z, n, "max", observed=x)
        assert e.p_le == pytest.approx(bb.cdf(k_le), rel=1e-10, abs=1e-300)
        assert e.p_ge == pytest.approx(bb.sf(k_lt - 1), rel=1e-10)
        mn = order_statistic(z, n, "min", observed=x)
        assert mn.p_ge == pytest.approx(bb.cdf(m - k_lt), rel=1e-10, abs=1e-300)
        assert mn.p_le == pytest.approx(bb.sf(m - k_le - 1), rel=1e-10)
    # every sample above the measured max: the exact 1/C(m + n, n), not the plug-in (1/(m + 1))^n
    assert order_statistic(z, n, "max", observed=-1.0).p_le == pytest.approx(
        1.0 / special.comb(m + n, n), rel=1e-9)


def test_agrees_with_brute_force_simulation_of_the_null():
    """Simulate the null directly: m samples and n trials, all iid from one continuous law; the
    fraction of simulated campaigns whose max has at most / at least as many samples below it as
    the measured one matches the p-values within 4 binomial standard errors."""
    rng = np.random.default_rng(6)
    m, n, reps = 200, 20, 20_000
    y = np.sort(rng.random(m))
    k_null = (rng.random((reps, m)) < rng.random((reps, n)).max(axis=1)[:, None]).sum(axis=1)
    for x in (0.80, 0.93, 0.985, 0.999, 1.5):
        k = int(np.searchsorted(y, x))
        e = order_statistic(y, n, "max", observed=x)
        for p, sim in ((e.p_le, np.mean(k_null <= k)), (e.p_ge, np.mean(k_null >= k))):
            tol = 4 * math.sqrt(max(p * (1 - p), 1 / reps) / reps)
            assert sim == pytest.approx(p, abs=tol)
    # the minimum: count from above
    for x in (0.0, 0.004, 0.05):
        g = m - int(np.searchsorted(y, x))
        mn = order_statistic(y, n, "min", observed=x)
        tol = 4 * math.sqrt(max(mn.p_le * (1 - mn.p_le), 1 / reps) / reps)
        assert np.mean(k_null >= g) == pytest.approx(mn.p_le, abs=tol)


def test_large_m_agrees_with_the_ecdf_plug_in():
    """For large m the exact test and the plug-in F^n differ by at most 2n/m in the two-sided p
    (about one count in m per trial, doubled); the bound is nearly reached just below the top
    sample and the plug-in's 0 beyond it is the floor 2n/(m + n)."""
    m, n = 20_000, 20
    y = np.arange(m, dtype=float)  # the counts are all that matter
    diffs = []
    for k in list(range(0, m, 97)) + list(range(m - 200, m)):
        x = k - 0.5  # exactly k samples below, no ties
        diffs.append(abs(_tails(None, y, x, n, "max", "ecdf")[2]
                         - _plugin_two_sided(y, x, n, "max")))
        assert abs(_tails(None, y, x, n, "min", "ecdf")[2]
                   - _plugin_two_sided(y, x, n, "min")) <= 2 * n / m
    assert max(diffs) <= 2 * n / m
    assert max(diffs) >= 1.9 * n / m
    beyond = order_statistic(y, n, "max", observed=float(m)).p_two_sided
    assert _plugin_two_sided(y, float(m), n, "max") == 0.0
    assert beyond == pytest.approx(2 * n / (m + n), rel=1e-12)


def _size(m, n, alpha, p_of_k):
    """Exact P(p <= alpha) under the model: k_null ~ BetaBinomial(m, n, 1)."""
    pmf = stats.betabinom(m, n, 1).pmf(np.arange(m + 1))
    return float(sum(pmf[k] for k in range(m + 1) if p_of_k(k) <= alpha))


@pytest.mark.parametrize("m", [50, 200, 1000, 2000])
def test_exact_size_never_exceeds_alpha(m):
    """The two-sided p of the maximum (min: the mirror image) rejects a right model with
    probability <= alpha, exactly, for iid predictions; the former plug-in does not."""
    y = np.arange(m, dtype=float)
    for n in (1, 5, 20, 50):
        p2 = [_tails(None, y, k - 0.5, n, "max", "ecdf")[2] for k in range(m + 1)]
        old = [_plugin_two_sided(y, k - 0.5, n, "max") for k in range(m + 1)]
        for alpha in (0.001, 0.01, 0.05, 0.1):
            assert _size(m, n, alpha, lambda k: p2[k]) <= alpha + 1e-12
            if n > 1 and m in (200, 1000):  # the test can fail: the plug-in is too liberal
                assert _size(m, n, alpha, lambda k: old[k]) > alpha
    if m == 2000:  # the report's Monte Carlo size, n = 20: 0.0449 at 5 % (the plug-in 0.0549)
        assert _size(m, 20, 0.05, lambda k: _tails(None, y, k - 0.5, 20, "max", "ecdf")[2]) \
            == pytest.approx(0.0449, abs=5e-4)


def test_size_by_simulation_of_a_right_model():
    """Many (campaign, prediction) pairs drawn from one model (the right-triangular amplitude of
    the paper's band, m = 1000 iid samples, n = 20): the measured max and min each give p <= 0.05
    in at most 5 % + 3 binomial s.e. of pairs, and p > 0 in every pair, including those whose
    max lies beyond every sample (p was exactly 0 there)."""
    rng = np.random.default_rng(7)
    m, n, reps = 1000, 20, 2500

    def draw(size):
        return 12.51 + (32.91 - 12.51) * np.sqrt(rng.random(size))

    rejected = {"max": 0, "min": 0}
    beyond = 0
    for _ in range(reps):
        y, x = draw(m), draw(n)
        o = extremes(x, y)
        for which, e in (("max", o.maximum), ("min", o.minimum)):
            assert e.p_two_sided > 0.0
            rejected[which] += e.p_two_sided <= 0.05
        beyond += x.max() > y.max()
    tol = 3 * math.sqrt(0.05 * 0.95 / reps)
    for which in ("max", "min"):
        assert rejected[which] / reps <= 0.05 + tol
    # the beyond-every-sample case is frequent enough to have been exercised: n/(m + n) ~ 2 %
    assert beyond / reps == pytest.approx(n / (m + n), abs=4 * math.sqrt(0.02 / reps))


@pytest.mark.parametrize("which", ["max", "min"])
def test_floor_is_the_p_value_beyond_every_sample_on_the_observed_side(which):
    """p_two_sided_floor = 2n/(m + n) on the outer side (a maximum above, a minimum below every
    sample), 2/C(m + n, n) on the inner side; p_two_sided reaches it exactly beyond every sample
    and stays above it inside; None for a scipy distribution (exact)."""
    m, n = 500, 20
    y = np.random.default_rng(7).normal(100.0, 5.0, m)
    sign = 1.0 if which == "max" else -1.0
    outer = 100.0 + sign * 50.0
    for method in ("ecdf", "smooth"):
        e = order_statistic(y, n, which, observed=outer, method=method)
        assert e.p_two_sided_floor == pytest.approx(2 * n / (m + n), rel=1e-12)
        assert e.p_two_sided == pytest.approx(e.p_two_sided_floor, rel=1e-12)
        inner = order_statistic(y, n, which, observed=100.0 - sign * 50.0, method=method)
        assert inner.p_two_sided_floor == pytest.approx(2 / math.comb(m + n, n), rel=1e-9)
        inside = order_statistic(y, n, which, observed=float(np.quantile(y, 0.97 if sign > 0
                                                                        else 0.03)), method=method)
        assert inside.p_two_sided > 2 * inside.p_two_sided_floor
    assert order_statistic(stats.norm(100, 5), n, which, observed=outer).p_two_sided_floor is None
