"""Area validation metric and modified area metric.

Area validation metric (Ferson, Oberkampf & Ginzburg 2008, Comput. Methods Appl. Mech. Engrg.
197:2408-2430): the area between the predicted CDF F and the measured ECDF S_n,

    d = ∫ |F(x) - S_n(x)| dx = ∫_0^1 |F⁻¹(u) - S_n⁻¹(u)| du,

in the unit of the quantity (N·m). It equals the 1-D Wasserstein (earth mover's) distance, computed
by ``scipy.stats.wasserstein_distance``. Even a perfect model gives d > 0 with n trials, so d is
reported against its *reference distribution* for a perfect model: the permutation distribution
of d, d between n and m values of a random split of the n + m pooled values (seeded), and the
p-value is P(d_ref >= d_obs) with the (1 + k)/(1 + K) Monte Carlo convention. Under a right
model the n trials and the m Monte Carlo runs are n + m exchangeable draws of one distribution,
so the test is exact at every n and m, ties or not (a stratified, Latin-hypercube prediction
is not exchangeable with the trials: the test is then approximate and conservative, its
quantiles erring less than an iid sample's).

Two earlier references were anti-conservative at the sizes ``validate --predicted`` meets:
taking the m predicted values as the model's distribution itself (only the measured side
drawn) rejected a right model 13 % of the time at 5 % with m = 50, n = 20; drawing both sides
from the m values (a bootstrap) still rejected it 6.4-7.5 % at m = 30 and 6.2 % at m = 50,
n = 3, because the n and m redraws share atoms of the one sample and so lie closer together
than trials and runs from the continuous model do. The permutation reference: 3.6-5.4 %
(docs/validation.md Sec. 5).

Modified area metric (Voyles & Roy 2015, AIAA 2015-1374; Whiting et al. 2023, J. Verif. Valid.
Uncert. Quantif. 8:011001): the measured ECDF is widened on both sides by the half-width of the
t-interval of the mean, δ = t_{(1+level)/2, n-1} · s / sqrt(n), and the area outside that
widened band is split by side:

    d+ = ∫_0^1 max(S_n⁻¹(u) - δ - F⁻¹(u), 0) du   (measurements above the model: under-prediction)
    d- = ∫_0^1 max(F⁻¹(u) - S_n⁻¹(u) - δ, 0) du   (model above the measurements: over-prediction)

The model-form interval for a predicted value y is then [y - d-, y + d+]. With δ = 0,
d+ + d- = d. (Sign conventions for d+ and d- differ between papers; these are the ones used here.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from toolkit.validation.distribution import as_sample
from toolkit.validation.results import Result, fmt


#: Elements of the largest temporary array a resampling computation makes at once (8 MB).
ROW_BLOCK_ELEMENTS = 1 << 20


def area_metric(measured, predicted) -> float:
    """Area validation metric d (N·m) = 1-D Wasserstein distance between the two samples."""
    x = as_sample(measured, "measured amplitudes")
    y = as_sample(predicted, "predicted amplitudes")
    return float(stats.wasserstein_distance(x, y))


def _quantile_grid(n: int, m: int):
    edges = np.union1d(np.arange(n + 1) / n, np.arange(m + 1) / m)
    mid = 0.5 * (edges[1:] + edges[:-1])
    return np.diff(edges), np.minimum((mid * n).astype(np.int64), n - 1), \
        np.minimum((mid * m).astype(np.int64), m - 1)


def quantile_area(a_sorted: np.ndarray, b_sorted: np.ndarray, *, shift: float = 0.0,
                  part: str = "abs") -> np.ndarray:
    """∫_0^1 g(Q_a(u) - Q_b(u)) du for sorted samples, exact on the union of step points.

    ``a_sorted`` may be a batch (..., n) of sorted rows; ``b_sorted`` is (m,) or a batch of the
    same leading shape as ``a_sorted``. ``part``:
    ``"abs"`` g = |·|; ``"plus"`` g = max(· - shift, 0); ``"minus"`` g = max(-· - shift, 0).
    """
    a = np.asarray(a_sorted, dtype=np.float64)
    b = np.asarray(b_sorted, dtype=np.float64)
    du, ia, ib = _quantile_grid(a.shape[-1], b.shape[-1])
    diff = a[..., ia] - b[..., ib]
    if part == "abs":
        g = np.abs(diff)
    elif part == "plus":
        g = np.maximum(diff - shift, 0.0)
    else:
        g = np.maximum(-diff - shift, 0.0)
    return g @ du


def monte_carlo_p_value(reference: np.ndarray, observed: float) -> tuple[float, float]:
    """P(reference >= observed) by the (1 + k)/(1 + K) Monte Carlo convention (Davison & Hinkley
    1997; Phipson & Smyth 2010: the observed value counted among the K simulated ones), and its
    floor 1/(1 + K), the least it can be (observed beyond all of them), which tells a criterion
    that fails apart from a reference too small to decide it. The area metric and the u-pooling
    both read their reference so."""
    # a reference value equal to the observed one within rounding counts as reached: the
    # observed statistic comes from another routine (the area metric's from scipy's
    # wasserstein_distance, the reference's from the quantile form), and on tied values the
    # permutation reproduces the observed split, a few ulp either side of it
    k = np.count_nonzero(reference >= observed - 1e-9 * abs(observed))
    return (1.0 + k) / (1.0 + reference.size), 1.0 / (1.0 + reference.size)


def draw_indices(rng: np.random.Generator, m: int, size) -> np.ndarray:
    """Uniform indices 0..m-1, one double per index, so that a stream drawn in blocks of rows
    gives the same indices whatever the blocks (``Generator.integers`` drops half a 64-bit
    word at the end of an odd-sized call, which shifts the next block's draws)."""
    return np.minimum((rng.random(size) * m).astype(np.int64), m - 1)


def area_reference(measured, predicted, *, n_sim: int = 2000, seed: int = 0) -> np.ndarray:
    """The permutation distribution of the area metric: d between the first n and the last m
    of a random permutation of the n + m pooled values, ``n_sim`` times (seeded; one stream of
    uniform keys read in order, so the row blocks change no number). See the module docstring
    for why the pooled values are split rather than redrawn.
    """
    x = as_sample(measured, "measured amplitudes")
    y = as_sample(predicted, "predicted amplitudes")
    pooled = np.concatenate([x, y])
    n, total = x.size, pooled.size
    rng = np.random.default_rng(seed)
    # in blocks of rows: the permutations and the exact area work on (rows, n + m) arrays,
    # which for thousands of references would take gigabytes at once
    rows = max(1, ROW_BLOCK_ELEMENTS // total)
    out = []
    for start in range(0, int(n_sim), rows):
        split = pooled[np.argsort(rng.random((min(rows, int(n_sim) - start), total)), axis=1)]
        out.append(quantile_area(np.sort(split[:, :n], axis=1), np.sort(split[:, n:], axis=1)))
    return np.concatenate(out)


@dataclass(frozen=True)
class AreaMetric(Result):
    """Area validation metric with its perfect-model reference.

    Attributes
    ----------
    d : float, N·m
    d_relative : float
        d divided by the mean measured amplitude.
    reference_mean, reference_q95 : float, N·m
        Mean and 95th percentile of d for a perfect model at the same n, against a prediction
        of the same size m (the permutation distribution of d).
    p_value : float
        P(d_ref >= d) (Monte Carlo, (1 + k) / (1 + n_sim)).
    n, n_sim, seed : int
    p_value_floor : float
        1 / (1 + n_sim), the least p-value n_sim references can give (d beyond all of them).
    """

    d: float
    d_relative: float
    reference_mean: float
    reference_q95: float
    p_value: float
    n: int
    n_sim: int
    seed: int
    p_value_floor: float | None = None

    def summary(self) -> str:
        return (f"area metric d = {fmt(self.d)} N·m ({100 * self.d_relative:.1f}% of the measured "
                f"mean); a perfect model gives {fmt(self.reference_mean)} on average, 95th "
                f"percentile {fmt(self.reference_q95)} (n = {self.n}); p = {fmt(self.p_value, 3)}")


def area_validation(measured, predicted, *, n_sim: int = 2000, seed: int = 0) -> AreaMetric:
    """The area validation metric of ``measured`` against ``predicted`` (both N·m) with its
    reference distribution for a perfect model at the same number of trials."""
    x = as_sample(measured, "measured amplitudes")
    y = as_sample(predicted, "predicted amplitudes")
    d = area_metric(x, y)
    ref = area_reference(x, y, n_sim=n_sim, seed=seed)
    p, floor = monte_carlo_p_value(ref, d)
    return AreaMetric(d, d / float(np.mean(x)), float(ref.mean()), float(np.quantile(ref, 0.95)),
                      float(p), int(x.size), int(n_sim), int(seed), floor)


@dataclass(frozen=True)
class ModifiedArea(Result):
    """Modified area validation metric (one-sided areas outside the widened measured ECDF).

    Attributes
    ----------
    d_plus : float, N·m
        Area where the measurements lie above the model (under-prediction).
    d_minus : float, N·m
        Area where the model lies above the measurements (over-prediction).
    delta : float, N·m
        Widening: half-width of the t-interval of the measured mean.
    level : float
    """

    d_plus: float
    d_minus: float
    delta: float
    level: float

    def summary(self) -> str:
        return (f"modified area metric: d+ = {fmt(self.d_plus)} N·m (under-prediction), "
                f"d- = {fmt(self.d_minus)} N·m (over-prediction), widening ±{fmt(self.delta)} N·m "
                f"({100 * self.level:g}% t-interval of the mean)")


def modified_area(measured, predicted, *, level: float = 0.95) -> ModifiedArea:
    """Modified area metric d+ and d- (N·m); see the module docstring for the formulas."""
    x = as_sample(measured, "measured amplitudes", min_size=2)
    y = as_sample(predicted, "predicted amplitudes")
    n = x.size
    delta = float(stats.t.ppf(0.5 + level / 2.0, n - 1) * np.std(x, ddof=1) / np.sqrt(n))
    d_plus = float(quantile_area(x, y, shift=delta, part="plus"))
    d_minus = float(quantile_area(x, y, shift=delta, part="minus"))
    return ModifiedArea(d_plus, d_minus, delta, level)
