"""Campaigns over several engaging torques: amplitude trend and u-pooling.

Trend: measured amplitude against engaging torque M_in by ordinary least squares
(``statsmodels.api.OLS``) and by a robust fit (``statsmodels.api.RLM`` with Huber's T norm), with
prediction intervals for a new trial (``OLS(...).fit().get_prediction(X).summary_frame(alpha)``,
columns ``obs_ci_lower`` / ``obs_ci_upper``), and the model's predicted mean amplitude per torque
for comparison.

u-pooling (Ferson, Oberkampf & Ginzburg 2008, Sec. 5): each measured value x_i at condition c_i is
mapped through that condition's predicted CDF, u_i = F_{c_i}(x_i). If the model is right every u_i
is Uniform(0, 1), whatever the condition, so the trials of all conditions pool into one sample.
It is compared with Uniform(0, 1) by the area metric ∫_0^1 |S_u(t) - t| dt (exact) and by the
one-sample Kolmogorov-Smirnov statistic D = sup |S_u(t) - t| (as ``scipy.stats.kstest(u,
"uniform")`` computes it), both read against their perfect-model reference simulated at the
same n. The mid-point ECDF u = (#{y < x} + #{y <= x}) / (2m) is used so that ties in the Monte
Carlo samples do not bias u.

The reference redraws, for each condition, both its n measured values and its m predicted ones
from the prediction and takes their u-values: F is known only through m samples, so the
observed u carry that sample's error and its 1/m steps. (The area metric's reference drew the
same way until the shared atoms of the redraws were found to make it anti-conservative at small
m; it is now a permutation, :mod:`toolkit.validation.areametric`. Here the u are mid-point
ranks, and the level holds: 2.3-4.8 % at m = 10-30 per condition, docs/validation.md Sec. 10a.) Uniform draws (F taken as exact) made the test
reject a right model 10 % of the time at 5 % with m = 30 per condition; the KS p-value from
scipy's formula (which takes F as exact) rejected it 12.5 % of the time there (both now 4-5 %).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd
import statsmodels.api as sm

from toolkit.errors import InputError
from toolkit.validation.areametric import ROW_BLOCK_ELEMENTS, draw_indices, monte_carlo_p_value
from toolkit.validation.distribution import as_sample, ecdf
from toolkit.validation.results import Result, fmt


def uniform_area(u) -> np.ndarray:
    """Exact ∫_0^1 |S_u(t) - t| dt for samples u in [0, 1] (last axis; batches allowed).

    In quantile form: Σ_i ∫_{(i-1)/n}^{i/n} |u_(i) - p| dp, each term in closed form.
    """
    u = np.sort(np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0), axis=-1)
    n = u.shape[-1]
    a = np.arange(n) / n
    b = a + 1.0 / n

    def seg(c):
        # ∫_a^b |c - p| dp
        lo = np.minimum(np.maximum(c, a), b)
        left = (lo - a) * (c - (a + lo) / 2.0)     # p in [a, lo], c >= p
        right = (b - lo) * ((lo + b) / 2.0 - c)    # p in [lo, b], p >= c
        return left + right

    return seg(u).sum(axis=-1)


def uniform_ks(u) -> np.ndarray:
    """Kolmogorov-Smirnov D = sup_t |S_u(t) - t| of samples u in [0, 1] against Uniform(0, 1)
    (last axis; batches allowed): max over the order statistics of i/n - u_(i) and
    u_(i) - (i - 1)/n, the statistic of ``scipy.stats.kstest(u, "uniform")``."""
    u = np.sort(np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0), axis=-1)
    n = u.shape[-1]
    i = np.arange(1, n + 1)
    return np.maximum(np.max(i / n - u, axis=-1), np.max(u - (i - 1) / n, axis=-1))


@dataclass(frozen=True)
class UPooling(Result):
    """Pooled u-values against Uniform(0, 1).

    Attributes
    ----------
    n : int
    conditions : list of str
    u : list of float
        The pooled u-values, in input order.
    area : float
        ∫ |S_u - t| dt (dimensionless, at most 0.5).
    area_reference_q95, area_p_value : float
        95th percentile of the area for a perfect model at the same n, and P(area_ref >= area).
    ks_statistic, ks_p_value : float
        Kolmogorov-Smirnov D against Uniform(0, 1), and P(D_ref >= D) under the same
        perfect-model reference as the area (not scipy's formula, which takes F as exact).
    area_p_value_floor : float
        1 / (1 + n_sim), the least ``area_p_value`` (and ``ks_p_value``) n_sim references can
        give.
    """

    n: int
    conditions: list
    u: list
    area: float
    area_reference_q95: float
    area_p_value: float
    ks_statistic: float
    ks_p_value: float
    area_p_value_floor: float | None = None

    def summary(self) -> str:
        return (f"u-pooling over {len(self.conditions)} condition(s), n = {self.n}: area to "
                f"Uniform(0,1) {fmt(self.area, 3)} (perfect-model 95th percentile "
                f"{fmt(self.area_reference_q95, 3)}, p = {fmt(self.area_p_value, 3)}); KS p = "
                f"{fmt(self.ks_p_value, 3)}")


def u_values(measured, predicted) -> np.ndarray:
    """u = F(x) of each measured value under the predicted samples (mid-point ECDF)."""
    x = np.asarray(measured, dtype=np.float64).ravel()
    y = as_sample(predicted, "predicted amplitudes")
    return 0.5 * (ecdf(y, x, side="left") + ecdf(y, x, side="right"))


def u_pooling_reference(conditions, *, n_sim: int = 4000, seed: int = 0) -> np.ndarray:
    """The pooled u-values' area for a perfect model, ``n_sim`` times (the first of
    :func:`u_pooling_reference_statistics`)."""
    return u_pooling_reference_statistics(conditions, n_sim=n_sim, seed=seed)[0]


def u_pooling_reference_statistics(conditions, *, n_sim: int = 4000,
                                   seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The pooled u-values' area and KS D for a perfect model, ``n_sim`` times each, from the
    same simulated campaigns.

    ``conditions``: (n, predicted samples) per condition. Each simulation draws, per condition,
    n measured and m predicted values from the m predicted samples (m their number) and takes
    the measured ones' mid-point u-values under the drawn prediction; the area is that of all
    conditions' u-values pooled. Draws are indices into the sample's distinct values, so the
    u-values are counts (no sort of the m draws).
    """
    sides = []
    for n, predicted in conditions:
        values, cls = np.unique(as_sample(predicted, "predicted amplitudes"), return_inverse=True)
        sides.append((int(n), cls.ravel(), values.size))
    # two streams per condition (its measured and its predicted draws), each read in order
    # across the blocks, so the blocks change no number
    streams = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2 * len(sides))]
    total = sum(n for n, _, _ in sides)
    # bounded temporaries for thousands of trials: (rows, m) index draws and (rows, k) counts
    rows = max(1, ROW_BLOCK_ELEMENTS // (total + max(c.size + k for _, c, k in sides)))
    areas, ks = [], []
    for start in range(0, int(n_sim), rows):
        r = min(rows, int(n_sim) - start)
        u = []
        for c, (n, cls, k) in enumerate(sides):
            m = cls.size
            x = cls[draw_indices(streams[2 * c], m, (r, n))]
            y = cls[draw_indices(streams[2 * c + 1], m, (r, m))]
            rowx = np.arange(r)[:, None]
            # below[:, j]: how many drawn predicted values are in the classes under j
            below = np.bincount((rowx * (k + 1) + y + 1).ravel(),
                                minlength=r * (k + 1)).reshape(r, k + 1).cumsum(axis=1)
            u.append(0.5 * (below[rowx, x] + below[rowx, x + 1]) / m)
        pooled = np.concatenate(u, axis=1)
        areas.append(uniform_area(pooled))
        ks.append(uniform_ks(pooled))
    return np.concatenate(areas), np.concatenate(ks)


def u_pooling(conditions: Mapping[str, tuple], *, n_sim: int = 4000, seed: int = 0) -> UPooling:
    """Pool u-values over conditions.

    Parameters
    ----------
    conditions : mapping label -> (measured, predicted)
        For each condition (an engaging torque, say) the measured amplitudes and the model's
        predicted amplitude samples there (N·m).
    """
    if not conditions:
        raise InputError("u-pooling needs at least one condition")
    u = np.concatenate([u_values(as_sample(m, f"measured amplitudes ({k})"), p)
                        for k, (m, p) in conditions.items()])
    area = float(uniform_area(u))
    ref, ref_ks = u_pooling_reference_statistics(
        [(np.size(m), p) for m, p in conditions.values()], n_sim=n_sim, seed=seed)
    ks = float(uniform_ks(u))
    p, floor = monte_carlo_p_value(ref, area)
    # (D lies on a grid and the observed u are computed in another order of operations than
    # the reference's: monte_carlo_p_value counts a tie within rounding as reached)
    ks_p, _ = monte_carlo_p_value(ref_ks, ks)
    return UPooling(int(u.size), [str(k) for k in conditions], u.tolist(), area,
                    float(np.quantile(ref, 0.95)), p, ks, ks_p, floor)


@dataclass(frozen=True)
class TorqueTrend(Result):
    """Amplitude against engaging torque: OLS and robust (Huber) fits with prediction intervals.

    Attributes
    ----------
    n : int
    torques : list of float
        Distinct engaging torques, N·m.
    ols_params, ols_bse : dict
        ``const`` (N·m) and ``slope`` (N·m per N·m) with standard errors.
    ols_rsquared : float
    rlm_params, rlm_bse : dict
        The same for RLM with HuberT.
    alpha : float
    prediction : list of dict
        Per distinct torque: ``torque``, ``mean``, ``mean_ci_lower/upper``, ``obs_ci_lower/upper``
        (the prediction interval for one new trial), the measured mean there and, when given, the
        model's predicted mean.
    """

    n: int
    torques: list
    ols_params: dict
    ols_bse: dict
    ols_rsquared: float
    rlm_params: dict
    rlm_bse: dict
    alpha: float
    prediction: list

    def to_frame(self) -> pd.DataFrame:
        return pd.DataFrame(self.prediction)

    def summary(self) -> str:
        return (f"amplitude vs engaging torque ({self.n} trials at {len(self.torques)} torques): "
                f"OLS slope {fmt(self.ols_params['slope'])} ± {fmt(self.ols_bse['slope'])}, "
                f"R² {fmt(self.ols_rsquared, 3)}; Huber slope {fmt(self.rlm_params['slope'])} ± "
                f"{fmt(self.rlm_bse['slope'])}")


def torque_trend(torque, amplitude, *, alpha: float = 0.05,
                 predicted_mean: Mapping[float, float] | None = None) -> TorqueTrend:
    """Fit amplitude (N·m) against engaging torque (N·m); needs at least two distinct torques."""
    t = np.asarray(torque, dtype=np.float64).ravel()
    a = np.asarray(amplitude, dtype=np.float64).ravel()
    if t.size != a.size:
        raise InputError(f"torque trend: {t.size} torques for {a.size} amplitudes")
    levels = np.unique(t)
    if levels.size < 2 or t.size < 3:
        raise InputError("torque trend needs at least 3 trials at 2 or more engaging torques")
    X = sm.add_constant(t)
    ols = sm.OLS(a, X).fit()
    rlm = sm.RLM(a, X, M=sm.robust.norms.HuberT()).fit()
    frame = ols.get_prediction(sm.add_constant(levels, has_constant="add")).summary_frame(alpha=alpha)
    rows = []
    for lev, (_, r) in zip(levels, frame.iterrows()):
        row = {"torque": float(lev), **{k: float(r[k]) for k in
               ("mean", "mean_ci_lower", "mean_ci_upper", "obs_ci_lower", "obs_ci_upper")},
               "measured_mean": float(a[t == lev].mean()), "n": int(np.count_nonzero(t == lev))}
        if predicted_mean is not None and float(lev) in predicted_mean:
            row["predicted_mean"] = float(predicted_mean[float(lev)])
        rows.append(row)
    names = ("const", "slope")
    return TorqueTrend(int(a.size), levels.tolist(),
                       dict(zip(names, map(float, ols.params))), dict(zip(names, map(float, ols.bse))),
                       float(ols.rsquared), dict(zip(names, map(float, rlm.params))),
                       dict(zip(names, map(float, rlm.bse))), float(alpha), rows)
