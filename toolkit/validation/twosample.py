"""Distribution tests, band coverage and bootstrap intervals for the measured amplitudes.

- Two-sample tests of "measured and predicted come from the same distribution":
  Kolmogorov-Smirnov (``scipy.stats.ks_2samp``), Cramér-von Mises (the statistic of
  ``scipy.stats.cramervonmises_2samp``, computed from the two ECDFs at the pooled values, with
  a permutation p-value by ``scipy.stats.permutation_test``) and Anderson-Darling k-sample
  (``scipy.stats.anderson_ksamp``) with a permutation p-value
  (``method=scipy.stats.PermutationMethod(n_resamples, rng)``, seeded; without it scipy caps the
  p-value at 0.25 and floors it at 0.001).
  scipy's own Cramér-von Mises p-value is not used: its rank formula assumes no ties (tied
  values get mid-ranks, which inflates the statistic) and its p-value is asymptotic beyond 20
  values per side; with a prediction rounded to 0.01 N·m (m = 2000 on a 20 N·m band) it
  rejected a right model 17 % of the time at 5 % with n = 3 trials, 9.5 % with n = 5. The
  permutation test is exact for exchangeable samples, ties or not (docs/validation.md Sec. 7).
- Fraction of trials inside the predicted band [lo, hi], with a Clopper-Pearson interval
  (``statsmodels.stats.proportion.proportion_confint(method="beta")``), and Wilks' statement of
  what the range of n trials covers: [X_(1), X_(n)] contains a fraction p of the population with
  confidence 1 - n p^(n-1) + (n-1) p^n.
- Bootstrap intervals (``scipy.stats.bootstrap``, BCa, seeded) for the mean and the median only
  (the percentile interval where BCa is undefined, as for the median of data with many ties;
  the one value itself for trials that all read the same).
  The bootstrap is not used for the minimum or the maximum: resampling can never produce a value
  beyond the sample's extreme, so the bootstrap distribution of the maximum piles up on X_(n) (it
  equals X_(n) with probability 1 - (1 - 1/n)^n ≈ 0.64 at n = 20) and its interval's end sticks to
  the sample extreme: the method is inconsistent for extremes (Bickel & Freedman 1981). The
  order-statistic distributions of :mod:`toolkit.validation.orderstats` answer that question.
"""

from __future__ import annotations

import inspect
import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy import stats
from statsmodels.stats.proportion import proportion_confint

from toolkit.validation.areametric import ROW_BLOCK_ELEMENTS
from toolkit.validation.distribution import as_sample
from toolkit.validation.results import Result, fmt


@dataclass(frozen=True)
class TestResult(Result):
    """One two-sample test: statistic and p-value (and how the p-value was obtained).

    ``p_value_floor`` is the least p-value a Monte Carlo p-value can take (a permutation test of
    R resamples: 1/(R + 1), the observed statistic beyond every resample); None for a p-value
    from a formula or an exact enumeration."""

    name: str
    statistic: float
    p_value: float
    method: str
    p_value_floor: float | None = None

    def summary(self) -> str:
        return f"{self.name}: statistic {fmt(self.statistic)}, p = {fmt(self.p_value, 3)} ({self.method})"


@dataclass(frozen=True)
class TwoSampleTests(Result):
    """KS, CvM and AD tests of measured against predicted samples."""

    ks: TestResult
    cvm: TestResult
    ad: TestResult

    def summary(self) -> str:
        return "\n".join(["Two-sample tests (H0: same distribution):",
                          "  " + self.ks.summary(), "  " + self.cvm.summary(),
                          "  " + self.ad.summary()])


def _anderson(x, y, method):
    kwargs = {"method": method}
    if "variant" in inspect.signature(stats.anderson_ksamp).parameters:
        kwargs["variant"] = "midrank"
    return stats.anderson_ksamp([x, y], **kwargs)


def cramervonmises_statistic(x, y, axis: int = -1) -> np.ndarray:
    """Two-sample Cramér-von Mises T = n m / (n + m)² Σ_z (F_n(z) - G_m(z))² over the n + m
    pooled values z (each ECDF taken at the end of its tie block: the definition, which needs
    no ranks). Equal to ``scipy.stats.cramervonmises_2samp``'s statistic without ties. Batched
    along the leading axes, as ``scipy.stats.permutation_test`` calls it."""
    x = np.moveaxis(np.asarray(x, dtype=np.float64), axis, -1)
    y = np.moveaxis(np.asarray(y, dtype=np.float64), axis, -1)
    n, m = x.shape[-1], y.shape[-1]
    shape = np.broadcast_shapes(x.shape[:-1], y.shape[:-1])
    z = np.concatenate([np.broadcast_to(x, (*shape, n)), np.broadcast_to(y, (*shape, m))], axis=-1)
    order = np.argsort(z, axis=-1, kind="stable")
    zs = np.take_along_axis(z, order, axis=-1)
    step = np.where(order < n, 1.0 / n, -1.0 / m)  # F_n - G_m rises by 1/n, falls by 1/m
    diff = np.cumsum(step, axis=-1)
    total = z.shape[-1]
    # each value's ECDFs are those at the last of its ties
    last = np.append(zs[..., 1:] != zs[..., :-1], np.ones((*shape, 1), dtype=bool), axis=-1)
    end = np.where(last, np.arange(total), total - 1)
    end = np.minimum.accumulate(end[..., ::-1], axis=-1)[..., ::-1]
    diff = np.take_along_axis(diff, end, axis=-1)
    return n * m / total**2 * np.sum(diff**2, axis=-1)


def two_sample_tests(measured, predicted, *, n_resamples: int = 999, seed: int = 0) -> TwoSampleTests:
    """KS, Cramér-von Mises and Anderson-Darling (both by permutation) two-sample tests."""
    x = as_sample(measured, "measured amplitudes", min_size=2)
    y = as_sample(predicted, "predicted amplitudes", min_size=2)
    ks = stats.ks_2samp(x, y)
    batch = max(1, ROW_BLOCK_ELEMENTS // (x.size + y.size))
    # the Cramér-von Mises permutations from their own stream: the Anderson-Darling ones stay
    # those of the seed
    cvm = stats.permutation_test((x, y), cramervonmises_statistic, vectorized=True,
                                 n_resamples=int(n_resamples), alternative="greater",
                                 rng=np.random.default_rng([int(seed), 1]), batch=batch)
    method = stats.PermutationMethod(n_resamples=int(n_resamples),
                                     rng=np.random.default_rng(seed), batch=batch)
    ad = _anderson(x, y, method)
    floor = _permutation_floor(x.size, y.size, int(n_resamples))
    return TwoSampleTests(
        TestResult("Kolmogorov-Smirnov", float(ks.statistic), float(ks.pvalue),
                   "scipy ks_2samp, method auto"),
        TestResult("Cramér-von Mises", float(cvm.statistic), float(cvm.pvalue),
                   f"permutation, {int(n_resamples)} resamples, seed ({seed}, 1)", floor),
        TestResult("Anderson-Darling", float(ad.statistic), float(ad.pvalue),
                   f"permutation, {int(n_resamples)} resamples, seed {seed}", floor))


def _permutation_floor(n: int, m: int, resamples: int) -> float | None:
    """The least p-value of scipy's randomized two-sample permutation test, 1/(R + 1); None when
    R resamples cover every split and scipy enumerates them (an exact test: more resamples
    would change nothing)."""
    return None if resamples >= math.comb(n + m, n) else 1.0 / (resamples + 1.0)


def wilks_confidence(n: int, p: float) -> float:
    """Confidence that [X_(1), X_(n)] of n trials covers a fraction ``p`` of the population."""
    return float(1.0 - n * p ** (n - 1) + (n - 1) * p**n)


@dataclass(frozen=True)
class BandFraction(Result):
    """Fraction of measured trials inside the predicted band.

    Attributes
    ----------
    band : (float, float), N·m
    inside, below, above, n : int
    fraction : float
    ci : (float, float)
        Clopper-Pearson interval of the fraction at ``level``.
    level : float
    wilks_p90 : float
        Confidence that the range of n trials covers 90% of the population (Wilks).
    """

    band: tuple
    inside: int
    below: int
    above: int
    n: int
    fraction: float
    ci: tuple
    level: float
    wilks_p90: float

    def summary(self) -> str:
        return (f"{self.inside} of {self.n} trials inside the band [{fmt(self.band[0])}, "
                f"{fmt(self.band[1])}] N·m ({self.below} below, {self.above} above): fraction "
                f"{fmt(self.fraction, 3)}, {100 * self.level:g}% Clopper-Pearson "
                f"[{fmt(self.ci[0], 3)}, {fmt(self.ci[1], 3)}]")


def band_fraction(measured, band: tuple, *, level: float = 0.95) -> BandFraction:
    """Count the measured amplitudes inside ``band`` = (lo, hi) N·m with a Clopper-Pearson interval."""
    x = as_sample(measured, "measured amplitudes")
    lo, hi = float(band[0]), float(band[1])
    inside = int(np.count_nonzero((x >= lo) & (x <= hi)))
    ci = proportion_confint(inside, x.size, alpha=1.0 - level, method="beta")
    return BandFraction((lo, hi), inside, int(np.count_nonzero(x < lo)),
                        int(np.count_nonzero(x > hi)), int(x.size), inside / x.size,
                        (float(ci[0]), float(ci[1])), level, wilks_confidence(x.size, 0.9))


@dataclass(frozen=True)
class BootstrapInterval(Result):
    """BCa bootstrap interval of a statistic of the measured amplitudes, with the predicted value."""

    statistic: str
    estimate: float
    ci: tuple
    level: float
    predicted: float
    predicted_inside: bool
    n_resamples: int
    seed: int
    method: str = "BCa"

    def summary(self) -> str:
        where = "inside" if self.predicted_inside else "OUTSIDE"
        how = "" if self.method == "BCa" else f", {self.method}"
        return (f"{self.statistic}: measured {fmt(self.estimate)} N·m, {100 * self.level:g}% "
                f"bootstrap [{fmt(self.ci[0])}, {fmt(self.ci[1])}]{how}; predicted "
                f"{fmt(self.predicted)} ({where})")


def _bootstrap(x: np.ndarray, fn, level: float, n_resamples: int, seed: int):
    """(low, high, method) of a bootstrap interval of ``fn(x)``: BCa, or where BCa is undefined
    the percentile interval of the same resamples, and for data of one value that value."""
    if x[0] == x[-1]:  # every resample is the one value; BCa's acceleration would be 0/0
        return float(x[0]), float(x[0]), "every trial the same value: no scatter to resample"
    # resamples in batches of bounded memory (the same resamples: scipy draws them in turn)
    kwargs = {"confidence_level": level, "n_resamples": int(n_resamples), "vectorized": True,
              "batch": max(1, ROW_BLOCK_ELEMENTS // x.size)}
    with warnings.catch_warnings():  # the NaN it warns of is handled below
        warnings.simplefilter("ignore", RuntimeWarning)
        warnings.simplefilter("ignore", stats.DegenerateDataWarning)
        res = stats.bootstrap((x,), fn, method="BCa", rng=np.random.default_rng(seed), **kwargs)
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    if math.isfinite(lo) and math.isfinite(hi):
        return lo, hi, "BCa"
    # BCa needs the jackknife values to vary: the median of data with many ties can leave them
    # all equal (acceleration 0/0), so the percentile interval is given instead, and said; it is
    # read off the same resampled statistics (n_resamples=0 draws none anew)
    res = stats.bootstrap((x,), fn, method="percentile", bootstrap_result=res,
                          **{**kwargs, "n_resamples": 0})
    return (float(res.confidence_interval.low), float(res.confidence_interval.high),
            "percentile (BCa undefined: the jackknife values do not vary)")


def bootstrap_intervals(measured, predicted, *, level: float = 0.95, n_resamples: int = 9999,
                        seed: int = 0) -> dict[str, BootstrapInterval]:
    """BCa bootstrap intervals for the mean and the median (never for the extremes)."""
    x = as_sample(measured, "measured amplitudes", min_size=3)
    y = as_sample(predicted, "predicted amplitudes")
    out = {}
    for name, fn in (("mean", np.mean), ("median", np.median)):
        lo, hi, how = _bootstrap(x, fn, level, n_resamples, seed)
        pred = float(fn(y))
        out[name] = BootstrapInterval(name, float(fn(x)), (lo, hi), level, pred,
                                      bool(lo <= pred <= hi), int(n_resamples), int(seed), how)
    return out
