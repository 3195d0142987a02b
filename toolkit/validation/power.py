"""Power and sample size: how many trials would tell the prediction from a stated alternative.

By simulation (seeded): draw n trials from the prediction (H0) and from an alternative (the
prediction shifted by a stated amount, scaled by a stated factor, or another sample), compute the
one-sample Kolmogorov-Smirnov statistic D_n = sup |S_n - F| and the Cramér-von Mises statistic
W² = 1/(12 n) + Σ (F(x_(i)) - (2i - 1)/(2n))² against the predicted CDF F (smooth reading of the
Monte Carlo samples, which stand for the model's distribution), take the critical value as the
(1 - α) quantile of the statistic under H0 (simulated the same way), and count how often the
alternative exceeds it. With the Monte Carlo size m much larger than n this is the power of the
two-sample tests used in :mod:`toolkit.validation.twosample`.

For the mean, ``statsmodels.stats.power.TTestPower`` (one-sample t-test of the measured mean
against the predicted mean) gives n in closed form from the effect size (mean shift / predicted
standard deviation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from statsmodels.stats.power import TTestPower

from toolkit.errors import InputError
from toolkit.validation.distribution import as_sample, cdf
from toolkit.validation.results import Result, fmt

#: Trial counts the power curve is evaluated at.
N_GRID = (5, 10, 20, 30, 50, 75, 100, 150, 200, 300, 500, 1000)


@dataclass(frozen=True)
class Alternative:
    """A stated alternative to the predicted distribution.

    ``kind="shift"``: x + value (N·m); ``kind="scale"``: x · (1 + value) (value a fraction);
    ``kind="sample"``: draws from ``sample`` (N·m) instead.
    """

    kind: str
    value: float = 0.0
    sample: tuple | None = None
    label: str = ""

    def describe(self) -> str:
        if self.label:
            return self.label
        if self.kind == "shift":
            return f"shift {self.value:+g} N·m"
        if self.kind == "scale":
            return f"scale {100 * self.value:+g}%"
        return "other distribution"

    def mean(self, predicted_sorted: np.ndarray) -> float:
        """Mean of the alternative (N·m), exactly."""
        mu = float(np.mean(predicted_sorted))
        if self.kind == "shift":
            return mu + self.value
        if self.kind == "scale":
            return mu * (1.0 + self.value)
        return float(np.mean(self.sample))

    def draw(self, predicted_sorted: np.ndarray, size, rng) -> np.ndarray:
        if self.kind == "sample":
            if self.sample is None:
                raise InputError("alternative of kind 'sample' needs a sample")
            return rng.choice(np.asarray(self.sample, dtype=np.float64), size=size, replace=True)
        x = rng.choice(predicted_sorted, size=size, replace=True)
        if self.kind == "shift":
            return x + self.value
        if self.kind == "scale":
            return x * (1.0 + self.value)
        raise InputError(f"unknown alternative kind {self.kind!r}; choose shift, scale or sample")


def statistics(draws: np.ndarray, predicted_sorted: np.ndarray) -> dict[str, np.ndarray]:
    """One-sample KS and CvM statistics of each row of ``draws`` against the predicted CDF."""
    x = np.sort(draws, axis=-1)
    n = x.shape[-1]
    f = cdf(predicted_sorted, x, "smooth")
    i = np.arange(1, n + 1)
    ks = np.maximum((i / n - f).max(axis=-1), (f - (i - 1) / n).max(axis=-1))
    cvm = 1.0 / (12.0 * n) + ((f - (2 * i - 1) / (2.0 * n)) ** 2).sum(axis=-1)
    return {"ks": ks, "cvm": cvm}


def power_at(predicted, alternative: Alternative, n: int, *, alpha: float = 0.05,
             n_sim: int = 2000, seed: int = 0) -> dict[str, float]:
    """Simulated power of the KS and CvM tests at ``n`` trials against ``alternative``."""
    y = as_sample(predicted, "predicted amplitudes", min_size=2)
    rng = np.random.default_rng([seed, int(n)])
    null = statistics(rng.choice(y, size=(n_sim, int(n)), replace=True), y)
    alt = statistics(alternative.draw(y, (n_sim, int(n)), rng), y)
    return {k: float(np.mean(alt[k] > np.quantile(null[k], 1.0 - alpha))) for k in null}


@dataclass(frozen=True)
class PowerResult(Result):
    """Power against one alternative and the trial count needed.

    Attributes
    ----------
    alternative : str
    alpha, target : float
        Test level and the power asked for.
    n_current : int
        The campaign's number of trials.
    power_current : dict
        Power of KS and CvM at ``n_current``.
    n_grid : list of int
    power_curve : dict
        Test -> power at each ``n_grid`` value.
    n_required : dict
        Test -> smallest n of ``n_grid`` reaching ``target`` (None if none does), plus ``t_mean``:
        the one-sample t-test n (statsmodels TTestPower, rounded up), None when the alternative
        does not move the mean.
    effect_size : float
        Mean shift / predicted standard deviation.
    n_sim, seed : int
    """

    alternative: str
    alpha: float
    target: float
    n_current: int
    power_current: dict
    n_grid: list
    power_curve: dict
    n_required: dict
    effect_size: float
    n_sim: int
    seed: int

    def summary(self) -> str:
        # None: no n of the grid reaches the target; for the t-test, the alternative does not
        # move the mean (or the prediction has no spread), so the t-test does not apply
        beyond = f">{self.n_grid[-1]}"
        need = ", ".join(f"{k} {v if v is not None else '-' if k == 't_mean' else beyond}"
                         for k, v in self.n_required.items())
        now = ", ".join(f"{k} {fmt(v, 2)}" for k, v in self.power_current.items())
        return (f"against {self.alternative}: power at n = {self.n_current}: {now}; trials for "
                f"power {self.target:g} at α = {self.alpha:g}: {need}")


def power_analysis(predicted, alternative: Alternative, *, n_current: int, alpha: float = 0.05,
                   target: float = 0.8, n_grid=N_GRID, n_sim: int = 2000,
                   seed: int = 0) -> PowerResult:
    """Power of the KS / CvM tests and of the t-test on the mean against ``alternative``."""
    y = as_sample(predicted, "predicted amplitudes", min_size=2)
    grid = sorted(set(int(v) for v in n_grid) | {int(n_current)})
    curve: dict[str, list[float]] = {"ks": [], "cvm": []}
    for n in grid:
        p = power_at(y, alternative, n, alpha=alpha, n_sim=n_sim, seed=seed)
        for k in curve:
            curve[k].append(p[k])
    required: dict[str, int | None] = {}
    for k, values in curve.items():
        hits = [n for n, v in zip(grid, values) if v >= target]
        required[k] = hits[0] if hits else None
    alt_mean = alternative.mean(y)
    sd = float(np.std(y, ddof=1))
    effect = (alt_mean - float(np.mean(y))) / sd if sd > 0 else 0.0
    if abs(effect) > 1e-9:
        n_t = TTestPower().solve_power(effect_size=abs(effect), alpha=alpha, power=target,
                                       alternative="two-sided")
        required["t_mean"] = int(np.ceil(float(np.squeeze(n_t))))
    else:
        required["t_mean"] = None
    i = grid.index(int(n_current))
    return PowerResult(alternative.describe(), alpha, target, int(n_current),
                       {k: v[i] for k, v in curve.items()}, grid, curve, required, effect,
                       int(n_sim), int(seed))
