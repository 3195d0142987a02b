"""Order statistics: the minimum and the maximum of n trials under the predicted distribution.

The minimum and maximum of n draws are biased estimates of a band's ends. Under a predicted CDF
F, with n independent trials,

    P(max_n <= x) = F(x)^n,          P(min_n <= x) = 1 - (1 - F(x))^n,

and the r-th order statistic is X_(r) = F⁻¹(U_(r)) with U_(r) ~ Beta(r, n - r + 1), so

    E[X_(r)] = ∫_0^1 F⁻¹(u) · Beta(r, n - r + 1).pdf(u) du,
    q-quantile of X_(r) = F⁻¹(Beta(r, n - r + 1).ppf(q)).

For the predicted ECDF of m Monte Carlo samples (``method="ecdf"``) F⁻¹ is a step function and the
integral is the exact finite sum Σ_k x_(k) [B(k/m) - B((k-1)/m)] (B the Beta CDF). ``"smooth"`` uses
the piecewise-linear quantile function (see :mod:`toolkit.validation.distribution`) and integrates
numerically. A scipy distribution (``scipy.stats.Uniform(...)``, any new-style continuous
distribution) can be given instead of samples; then ``scipy.stats.order_statistic`` is used.

Where the measured extreme falls is reported as tail probabilities, P(<=) and P(>=), and a
two-sided p-value 2·min(P(<=), P(>=)) capped at 1.

For a scipy distribution the tails are exact: for the maximum P(max_n <= x) = F(x)^n and
P(max_n >= x) = 1 - F(x)^n; for the minimum P(min_n <= x) = 1 - (1 - F(x))^n and
P(min_n >= x) = (1 - F(x))^n.

For m Monte Carlo samples they are the exact Monte Carlo (rank) test, which is never 0. Under the
model the m samples and the n trials are m + n independent draws of one distribution, so
U = F(max_n) ~ Beta(n, 1) and the number k of samples below the measured maximum is
k | U ~ Binomial(m, U), that is k ~ BetaBinomial(m, n, 1):

    P(k_null <= k) = Π_{i=0}^{n-1} (k + 1 + i)/(m + 1 + i),

the probability that all n trials rank among the k + n lowest of the m + n draws. Hence, with
k_< = #(samples < x_obs) and k_<= = #(samples <= x_obs) (ties count against rejection),

    maximum:  P(max_n <= x) = Π_{i=0}^{n-1} (k_<= + 1 + i)/(m + 1 + i),
              P(max_n >= x) = 1 - Π_{i=0}^{n-1} (k_< + i)/(m + 1 + i),

and the mirror image for the minimum, with g_> = #(samples > x_obs), g_>= = #(samples >= x_obs):

    minimum:  P(min_n >= x) = Π_{i=0}^{n-1} (g_>= + 1 + i)/(m + 1 + i),
              P(min_n <= x) = 1 - Π_{i=0}^{n-1} (g_> + i)/(m + 1 + i).

For n = 1 these are the (1 + k)/(1 + m) Monte Carlo p-values of Davison & Hinkley (1997) and
Phipson & Smyth (2010), the form :mod:`toolkit.validation.areametric` uses; for n > 1 each factor
is that plus-one estimate of F with the earlier trials counted among the draws, and for m >> n
the product is close to the plug-in (k/(m + 1))^n. A measured maximum above every sample gives
P(max_n >= x) = n/(m + n), not 0: m samples cannot show a smaller tail. The plug-in
(k/(m + 1))^n is not used because its lower tail is liberal (it reads (1/(m + 1))^n when every
sample lies above the measured maximum, against the exact 1/C(m + n, n)); the product is an
exact test for iid samples (tests/test_orderstats_pvalue.py) and an approximate one for a
Latin-hypercube prediction, whose samples are not independent (docs/validation.md Sec. 4).

``method="smooth"`` uses the same products with the count replaced by m·F_s(x_obs), F_s the
smooth CDF of :mod:`toolkit.validation.distribution` (both k_< and k_<= become m·F_s(x); at a
sample this lies between them): it interpolates between the samples and, where F_s is clamped to
1 beyond the samples, gives the same floor n/(m + n) as the ECDF, so neither reading claims a
tail that m samples cannot resolve.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import stats

from toolkit.errors import InputError
from toolkit.validation.distribution import as_sample, cdf, quantile
from toolkit.validation.results import Result, fmt

_U_EDGES = np.linspace(0.0, 1.0, 20001)
_U_MID = 0.5 * (_U_EDGES[1:] + _U_EDGES[:-1])


@lru_cache(maxsize=64)
def _beta(r: int, n: int):
    """Beta(r, n - r + 1), the law of U_(r); frozen once per (r, n) (freezing a scipy
    distribution costs more than the rest of :func:`order_statistic`)."""
    return stats.beta(r, n - r + 1)


def _beta_moments(qfun, beta) -> tuple[float, float]:
    """Mean and std of Q(U), U ~ ``beta``: midpoint rule with exact Beta weights per cell."""
    w = np.diff(beta.cdf(_U_EDGES))
    q = np.asarray(qfun(_U_MID), dtype=np.float64)
    mean = float(w @ q)
    return mean, float(np.sqrt(max(w @ (q - mean) ** 2, 0.0)))


@dataclass(frozen=True)
class ExtremeDistribution(Result):
    """Distribution of one order statistic (min or max) of n trials, and a measured value in it.

    Attributes
    ----------
    which : "min" or "max"
    n : int
        Number of trials.
    method : str
        ``ecdf``, ``smooth`` or ``distribution`` (a scipy distribution was given).
    expected : float, N·m
        E[X_(r)], r = 1 for the minimum and n for the maximum.
    std : float, N·m
    level : float
        Probability content of ``interval`` (0.95).
    interval : (float, float), N·m
        Central interval of the order statistic.
    observed : float or None, N·m
        The measured extreme.
    p_le, p_ge : float or None
        P(X_(r) <= observed) and P(X_(r) >= observed) under the prediction: exact for a
        distribution, the exact Monte Carlo (rank) test for samples, never 0 (module docstring).
    p_two_sided : float or None
        min(1, 2 min(p_le, p_ge)).
    band_end : float or None, N·m
        The predicted band's end (for comparison: the bias of the extreme is ``expected - band_end``).
    p_mc_se : float or None
        Monte Carlo standard error of ``p_two_sided`` when the prediction is m samples: the delta
        method on the binomial error of F̂(observed), |dp/dF| · sqrt(F̃(1 - F̃)/m), with
        dp/dF = 2·n·F^(n-1) (maximum) or 2·n·(1 - F)^(n-1) (minimum) and F̃ = (k + 1/2)/(m + 1)
        so that an observation beyond every sample does not claim zero error. None for a
        distribution or when p is capped at 1.
    p_two_sided_floor : float or None
        The least two-sided p-value the m samples can give on the observed side (the tail that
        gave ``p_two_sided``): that of an observation beyond every sample, 2n/(m + n) for a
        maximum above or a minimum below them all. ``p_two_sided`` equal to it means that the
        measured extreme lies beyond every sample, where m samples cannot show how far out it
        is (:func:`toolkit.criteria.evaluate` then calls a pass unresolved). None for a
        distribution (exact, no floor).
    """

    which: str
    n: int
    method: str
    expected: float
    std: float
    level: float
    interval: tuple
    observed: float | None
    p_le: float | None
    p_ge: float | None
    p_two_sided: float | None
    band_end: float | None
    p_mc_se: float | None = None
    p_two_sided_floor: float | None = None

    @property
    def inside(self) -> bool | None:
        """Whether the observed extreme lies in the central interval."""
        if self.observed is None:
            return None
        return bool(self.interval[0] <= self.observed <= self.interval[1])

    def to_dict(self) -> dict:
        d = super().to_dict()
        d["inside"] = self.inside
        return d

    def summary(self) -> str:
        text = (f"{self.which} of {self.n}: expected {fmt(self.expected)} N·m, "
                f"{100 * self.level:g}% interval [{fmt(self.interval[0])}, {fmt(self.interval[1])}]")
        if self.band_end is not None:
            text += f" (band end {fmt(self.band_end)})"
        if self.observed is not None:
            text += (f"; measured {fmt(self.observed)}: P(<=) {fmt(self.p_le, 3)}, "
                     f"P(>=) {fmt(self.p_ge, 3)}, two-sided p {fmt(self.p_two_sided, 3)}")
            if self.p_mc_se is not None:
                text += f" (Monte Carlo s.e. {fmt(self.p_mc_se, 2)})"
        return text


def _rank(which: str, n: int) -> int:
    if which not in ("min", "max"):
        raise InputError(f"order statistic {which!r}: choose 'min' or 'max'")
    if int(n) < 1:
        raise InputError(f"order statistic of n = {n} trials: n must be >= 1")
    return 1 if which == "min" else int(n)


def extreme_cdf(x, predicted, n: int, which: str, method: str = "ecdf") -> np.ndarray:
    """CDF of the minimum or maximum of ``n`` trials at ``x`` (N·m).

    ``F^n`` for the maximum, ``1 - (1 - F)^n`` for the minimum, F the predicted CDF (samples by
    ``method``, or a scipy distribution with a ``cdf`` method).
    """
    _rank(which, n)
    if hasattr(predicted, "cdf"):
        f = np.asarray(predicted.cdf(np.asarray(x, dtype=np.float64)), dtype=np.float64)
    else:
        f = cdf(as_sample(predicted, "predicted amplitudes"), x, method)
    return f**n if which == "max" else 1.0 - (1.0 - f) ** n


def _all_below(k, m: int, n: int) -> float:
    """Π_{i=0}^{n-1} (k + i)/(m + 1 + i): the BetaBinomial(m, n, 1) probability that the rank
    count of the n-th order statistic is below ``k`` (k a count, or a fractional one for
    ``smooth``; 0 <= k <= m + 1)."""
    return float(np.prod((float(k) + np.arange(n)) / (m + 1.0 + np.arange(n))))


def _tails(predicted, sample, observed: float, n: int, which: str, method: str):
    """P(X_(r) <= observed), P(X_(r) >= observed) and the two-sided p (formulas in the module
    docstring)."""
    if sample is None:  # a distribution: exact
        f = float(predicted.cdf(observed))
        if which == "max":
            p_le, p_ge = f**n, 1.0 - f**n
        else:
            p_le, p_ge = 1.0 - (1.0 - f) ** n, (1.0 - f) ** n
        return p_le, p_ge, min(1.0, 2.0 * min(p_le, p_ge))
    m = sample.size
    if method == "ecdf":
        below = float(np.searchsorted(sample, observed, side="left"))  # #(samples < x)
        at_or_below = float(np.searchsorted(sample, observed, side="right"))  # #(samples <= x)
    else:
        below = at_or_below = m * float(cdf(sample, observed, method))
    if which == "max":
        p_le, p_ge = _all_below(at_or_below + 1.0, m, n), 1.0 - _all_below(below, m, n)
    else:  # counted from above: #(samples > x) = m - #(<= x), #(samples >= x) = m - #(< x)
        p_le, p_ge = 1.0 - _all_below(m - at_or_below, m, n), _all_below(m - below + 1.0, m, n)
    return p_le, p_ge, min(1.0, 2.0 * min(p_le, p_ge))


def _p_mc_se(sample: np.ndarray, observed: float, n: int, which: str, p2: float) -> float | None:
    """Delta-method Monte Carlo standard error of the two-sided tail p-value (see
    :class:`ExtremeDistribution`)."""
    if p2 >= 1.0:
        return None
    m = sample.size
    k = float(np.searchsorted(sample, observed, side="right"))
    f = (k + 0.5) / (m + 1.0)
    slope = n * (f ** (n - 1) if which == "max" else (1.0 - f) ** (n - 1))
    return float(2.0 * slope * np.sqrt(f * (1.0 - f) / m))


def order_statistic(predicted, n: int, which: str, *, observed: float | None = None,
                    level: float = 0.95, method: str = "ecdf") -> ExtremeDistribution:
    """Distribution of the minimum or maximum of ``n`` trials under the prediction.

    Parameters
    ----------
    predicted : array_like (N·m) or scipy continuous distribution
        Predicted amplitude samples (Monte Carlo), or a new-style scipy distribution
        (``scipy.stats.Uniform(a=12.51, b=32.91)``), for which ``scipy.stats.order_statistic``
        gives the answer.
    n : int
        Number of trials.
    which : {"min", "max"}
    observed : float, optional, N·m
        The measured extreme, for tail probabilities.
    level : float
        Probability content of the central interval.
    method : {"ecdf", "smooth"}
        Reading of the samples (ignored for a distribution).

    Returns
    -------
    ExtremeDistribution
    """
    r = _rank(which, n)
    n = int(n)
    if not 0.0 < level < 1.0:
        raise InputError(f"interval level {level} must be in (0, 1)")
    lo_q, hi_q = (1.0 - level) / 2.0, (1.0 + level) / 2.0
    beta = _beta(r, n)
    sample = None
    if hasattr(predicted, "cdf") and hasattr(predicted, "icdf"):  # new-style scipy distribution
        os_ = stats.order_statistic(predicted, r=r, n=n)
        expected, std = float(os_.mean()), float(os_.standard_deviation())
        interval = (float(os_.icdf(lo_q)), float(os_.icdf(hi_q)))
        used, band_end = "distribution", float(predicted.support()[0 if which == "min" else 1])
    elif hasattr(predicted, "cdf") and hasattr(predicted, "ppf"):  # frozen rv_continuous
        expected, std = _beta_moments(predicted.ppf, beta)
        interval = (float(predicted.ppf(beta.ppf(lo_q))), float(predicted.ppf(beta.ppf(hi_q))))
        used, band_end = "distribution", float(predicted.support()[0 if which == "min" else 1])
    else:
        sample = as_sample(predicted, "predicted amplitudes")
        m = sample.size
        if method == "ecdf":
            weights = np.diff(beta.cdf(np.arange(m + 1) / m))
            expected = float(weights @ sample)
            std = float(np.sqrt(max(weights @ (sample - expected) ** 2, 0.0)))
        else:
            expected, std = _beta_moments(lambda u: quantile(sample, u, "smooth"), beta)
        interval = tuple(float(v) for v in quantile(sample, beta.ppf([lo_q, hi_q]), method))
        used, band_end = method, float(sample[0] if which == "min" else sample[-1])
    p_le = p_ge = p2 = se = floor = None
    if observed is not None:
        p_le, p_ge, p2 = _tails(predicted, sample, float(observed), n, which, method)
        if sample is not None:
            se = _p_mc_se(sample, float(observed), n, which, p2)
            beyond = np.inf if p_ge <= p_le else -np.inf  # the observed side
            floor = _tails(predicted, sample, beyond, n, which, method)[2]
    return ExtremeDistribution(which, n, used, expected, std, level, interval,
                               None if observed is None else float(observed), p_le, p_ge, p2,
                               band_end, se, floor)


def samples_for_floor(n: int, target: float) -> int:
    """The least Monte Carlo size m whose order-statistic floor 2n/(m + n) lies below ``target``
    (so that an extreme of n trials beyond every sample can reach a two-sided p < target)."""
    if not 0.0 < target:
        raise InputError(f"target floor {target} must be > 0")
    n = int(n)
    m = max(1, math.floor(2.0 * n / target - n))
    while 2.0 * n / (m + n) >= target:  # the division rounds; step to the exact least m
        m += 1
    return m


@dataclass(frozen=True)
class OrderStatistics(Result):
    """Minimum and maximum of the measured trials against their predicted distributions."""

    n: int
    minimum: ExtremeDistribution
    maximum: ExtremeDistribution

    def summary(self) -> str:
        return (f"Order statistics for n = {self.n} trials:\n  {self.maximum.summary()}\n"
                f"  {self.minimum.summary()}")


def extremes(measured, predicted, *, n: int | None = None, level: float = 0.95,
             method: str = "ecdf") -> OrderStatistics:
    """Both extremes of ``measured`` (N·m) placed in the predicted min/max-of-n distributions.

    ``n`` defaults to the number of measured trials.
    """
    x = as_sample(measured, "measured amplitudes")
    n = int(n or x.size)
    return OrderStatistics(n, order_statistic(predicted, n, "min", observed=x[0], level=level,
                                              method=method),
                           order_statistic(predicted, n, "max", observed=x[-1], level=level,
                                           method=method))
