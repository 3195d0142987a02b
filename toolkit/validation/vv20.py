"""ASME V&V 20 comparison error and validation uncertainty, and the measurement's uncertainty.

ASME V&V 20-2009 (Standard for Verification and Validation in Computational Fluid Dynamics and
Heat Transfer), Sec. 1-5: for a validation quantity with simulated value S and measured value D,

    E = S - D,      u_val = sqrt(u_num² + u_input² + u_D²),

and the model error δ_model lies in E ± k·u_val (k = 2 for about 95% when the errors are roughly
normal and u_val is known from many degrees of freedom).

Coverage factor (GUM, JCGM 100:2008, Annex G.3-G.4, to which V&V 20 defers for the expanded
uncertainty): u_val is an estimate, its trial scatter s/sqrt(n) from n - 1 degrees of freedom
and its Monte Carlo standard error from m - 1, so the stated k (a normal coverage factor, 2:
95.45 %) becomes the Student t quantile of the same coverage at the Welch-Satterthwaite
effective degrees of freedom

    ν_eff = u_val⁴ / (u_scatter⁴/(n - 1) + u_MC⁴/(m - 1)),    k_t = t⁻¹(Φ(k); ν_eff),

the other parts (meter class, sampling under-read, u_num, the stated input part) counted with
infinite degrees of freedom. With k = 2 kept as it is, E ± 2 u_val held zero for a right model
only 80-85 % of the time with n = 3 trials, 86-90 % with n = 5 (docs/validation.md Sec. 6);
k_t is 4.5 at n = 3 and 2.1 at n = 20. Here the validation quantity is the mean amplitude over the trials (the quantity a band
comparison cannot bias): S is the mean of the predicted samples, D the mean of the measured
amplitudes, and

- u_num: numerical uncertainty of the simulation (time step; a stated relative value);
- u_input: input uncertainty propagated to S; here the Monte Carlo standard error s_pred/sqrt(m)
  plus a stated relative parameter uncertainty (the paper gives none);
- u_D: measurement uncertainty of D: the torque meter's accuracy (a stated class, e.g. 0.1% of the
  200 N·m rating of Table 3, rectangular, u = a/sqrt(3)), the peak under-read of sampling a
  10-50 Hz transient at 1 kHz (:func:`peak_underread`; uncorrected, so its RMS is counted), and
  the trial-to-trial scatter of the mean s/sqrt(n).

Peak under-read of a sampled oscillation: a peak x(t) ≈ A cos(ω (t - t_p)) sampled every 1/f_s with
a random phase has its nearest sample at a phase offset δ ~ U(-π f/f_s, π f/f_s), so the largest
sample reads A cos δ: relative under-read 1 - cos δ, mean 1 - sinc(π f/f_s) (sinc(z) = sin z / z),
largest 1 - cos(π f / f_s). At 50 Hz and 1 kHz: mean 0.41%, largest 1.23%. For a decaying
oscillation :func:`peak_underread` computes it numerically over the sample phase.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from toolkit.errors import InputError
from toolkit.validation.distribution import as_sample
from toolkit.validation.results import Result, fmt


@dataclass(frozen=True)
class PeakUnderread(Result):
    """Relative under-read of a peak by the largest sample (fractions of the true peak).

    Attributes
    ----------
    frequency : float, Hz
    fs : float, Hz
    damping_ratio : float
    mean, std, worst : float
        Mean, standard deviation and largest relative under-read over a uniform sample phase.
    rms : float
        sqrt(mean² + std²): the standard uncertainty counted when the bias is not corrected.
    """

    frequency: float
    fs: float
    damping_ratio: float
    mean: float
    std: float
    worst: float
    rms: float

    def summary(self) -> str:
        return (f"peak under-read at {fmt(self.frequency)} Hz sampled at {fmt(self.fs)} Hz "
                f"(ζ = {fmt(self.damping_ratio)}): mean {100 * self.mean:.3f}%, worst "
                f"{100 * self.worst:.3f}%")


def peak_underread_closed_form(frequency: float, fs: float = 1000.0) -> tuple[float, float]:
    """Mean and worst relative under-read of an undamped peak: 1 - sinc(π f/f_s), 1 - cos(π f/f_s)."""
    z = math.pi * float(frequency) / float(fs)
    return 1.0 - math.sin(z) / z, 1.0 - math.cos(z)


def peak_underread(frequency: float, *, fs: float = 1000.0, damping_ratio: float = 0.0,
                   n_phase: int = 2000, periods: float = 3.0) -> PeakUnderread:
    """Under-read of the peak of a decaying oscillation by its largest sample.

    The signal is the free response x(t) = exp(-ζ ω_n t) sin(ω_d t), t >= 0 (ω_n = 2π f,
    ω_d = ω_n sqrt(1 - ζ²)), whose true peak |x| is at its first extremum
    t* = atan(sqrt(1 - ζ²) / ζ) / ω_d. It is sampled at t_k = t_0 + k / f_s over ``periods``
    periods, for ``n_phase`` sample phases t_0 uniform on [0, 1/f_s); the relative under-read is
    1 - max_k |x(t_k)| / |x(t*)|.

    Parameters
    ----------
    frequency : float, Hz
        Oscillation (natural) frequency, 0 < f < f_s / 2.
    fs : float, Hz
        Sampling rate (Table 3: 1000 Hz).
    damping_ratio : float
        ζ in [0, 1).

    Returns
    -------
    PeakUnderread
        For ζ = 0 and f_s / (2 f) an integer (|x| peaks every half period, so then every peak
        is sampled at the same offset), equal to :func:`peak_underread_closed_form`; otherwise
        later peaks fill in and an undamped signal under-reads less.
    """
    f, fs, zeta = float(frequency), float(fs), float(damping_ratio)
    if not 0.0 < f < fs / 2.0:
        raise InputError(f"peak under-read: frequency {f} Hz must be in (0, fs/2 = {fs / 2} Hz)")
    if not 0.0 <= zeta < 1.0:
        raise InputError(f"peak under-read: damping ratio {zeta} must be in [0, 1)")
    wn = 2.0 * math.pi * f
    wd = wn * math.sqrt(1.0 - zeta**2)
    t_star = (math.pi / 2.0 if zeta == 0.0 else math.atan(math.sqrt(1.0 - zeta**2) / zeta)) / wd
    true_peak = math.exp(-zeta * wn * t_star) * abs(math.sin(wd * t_star))
    t0 = (np.arange(n_phase) + 0.5) / (n_phase * fs)
    k = np.arange(int(math.ceil(periods * fs / f)) + 1)
    t = t0[:, None] + k[None, :] / fs
    x = np.abs(np.exp(-zeta * wn * t) * np.sin(wd * t))
    under = 1.0 - x.max(axis=1) / true_peak
    mean, std = float(under.mean()), float(under.std())
    return PeakUnderread(f, fs, zeta, mean, std, float(under.max()), math.hypot(mean, std))


@dataclass(frozen=True)
class MeasurementUncertainty(Result):
    """Inputs to u_D, each with its provenance.

    Attributes
    ----------
    meter_rating : float, N·m
        Torque-meter rating (Table 3: 200 N·m).
    meter_accuracy : float
        Accuracy class as a fraction of the rating (a limit, read as rectangular).
    frequency_range : (float, float), Hz
        Range of the transient's dominant frequency; the worst (highest) sets the under-read.
    damping_ratio : float
    fs : float, Hz
    provenance : dict
        For each field, where the value came from.
    """

    meter_rating: float = 200.0
    meter_accuracy: float = 0.001
    frequency_range: tuple = (10.0, 50.0)
    damping_ratio: float = 0.064
    fs: float = 1000.0
    provenance: dict | None = None

    @property
    def u_meter(self) -> float:
        """Standard uncertainty of one reading from the accuracy class, N·m (a / sqrt(3))."""
        return self.meter_accuracy * self.meter_rating / math.sqrt(3.0)

    def underread(self) -> PeakUnderread:
        """Peak under-read at the worst frequency of the range."""
        return peak_underread(max(self.frequency_range), fs=self.fs,
                              damping_ratio=self.damping_ratio)


@dataclass(frozen=True)
class VV20(Result):
    """ASME V&V 20 comparison for one validation quantity.

    Attributes
    ----------
    quantity : str
    S, D, E : float, N·m
        Simulated value, measured value, comparison error E = S - D.
    u_num, u_input, u_D, u_val : float, N·m
    u_D_parts : dict
        Parts of u_D (meter, sampling, scatter), N·m.
    k : float
        Coverage factor.
    interval : (float, float), N·m
        E - k u_val, E + k u_val: where the model error δ_model lies.
    relative_error_bound : float
        max(|interval|) / D: the largest relative model error consistent with the data.
    relative_error_least : float (property, in ``to_dict``)
        The smallest: 0 where the interval holds zero, else min(|interval|) / D. Where it is
        within a bound that ``relative_error_bound`` exceeds, the data show the error neither
        within the bound nor beyond it (``toolkit.criteria``: ``fail_metric``).
    k_stated : float
        The stated (normal) coverage factor; ``k`` is the t factor of the same coverage at
        ``dof`` (module docstring).
    dof : float
        Welch-Satterthwaite effective degrees of freedom of u_val (inf: no estimated part).
    """

    quantity: str
    S: float
    D: float
    E: float
    u_num: float
    u_input: float
    u_D: float
    u_val: float
    u_D_parts: dict
    k: float
    interval: tuple
    relative_error_bound: float
    k_stated: float = 2.0
    dof: float = float("inf")

    @property
    def contains_zero(self) -> bool:
        return bool(self.interval[0] <= 0.0 <= self.interval[1])

    @property
    def relative_error_least(self) -> float:
        if self.contains_zero:
            return 0.0
        return min(abs(self.interval[0]), abs(self.interval[1])) / abs(self.D)

    def to_dict(self) -> dict:
        d = super().to_dict()
        d["contains_zero"] = self.contains_zero
        d["relative_error_least"] = self.relative_error_least
        return d

    def summary(self) -> str:
        return (f"V&V 20 ({self.quantity}): S = {fmt(self.S)}, D = {fmt(self.D)}, E = S - D = "
                f"{fmt(self.E)} N·m; u_val = {fmt(self.u_val)} (u_num {fmt(self.u_num)}, u_input "
                f"{fmt(self.u_input)}, u_D {fmt(self.u_D)}); model error in "
                f"[{fmt(self.interval[0])}, {fmt(self.interval[1])}] N·m (k = {fmt(self.k)}), "
                f"up to {100 * self.relative_error_bound:.1f}% of D")


def vv20(measured, predicted, *, measurement: MeasurementUncertainty | None = None,
         u_num_rel: float = 0.0, u_input_rel: float = 0.0, k: float = 2.0) -> VV20:
    """ASME V&V 20 comparison of the mean amplitude (N·m).

    Parameters
    ----------
    measured, predicted : array_like, N·m
    measurement : MeasurementUncertainty
        Torque-meter class and sampling (defaults: 0.1% of 200 N·m, 10-50 Hz at 1 kHz, ζ 0.064).
    u_num_rel : float
        Numerical uncertainty of S as a fraction of S.
    u_input_rel : float
        Parameter-input uncertainty of S as a fraction of S (added in quadrature to the Monte
        Carlo standard error).
    k : float
        Coverage factor for normal errors known exactly (2: 95.45 %); the interval uses the
        Student t factor of that coverage at the effective degrees of freedom of u_val.
    """
    x = as_sample(measured, "measured amplitudes", min_size=2)
    y = as_sample(predicted, "predicted amplitudes", min_size=2)
    mu = measurement or MeasurementUncertainty()
    S, D = float(y.mean()), float(x.mean())
    u_num = abs(u_num_rel) * S
    u_mc = float(np.std(y, ddof=1)) / math.sqrt(y.size)
    u_input = math.hypot(abs(u_input_rel) * S, u_mc)
    ur = mu.underread()
    parts = {"meter": mu.u_meter, "sampling": ur.rms * D,
             "scatter": float(np.std(x, ddof=1)) / math.sqrt(x.size)}
    u_D = math.sqrt(sum(v**2 for v in parts.values()))
    u_val = math.sqrt(u_num**2 + u_input**2 + u_D**2)
    E = S - D
    estimated = parts["scatter"] ** 4 / (x.size - 1) + u_mc**4 / (y.size - 1)
    dof = u_val**4 / estimated if estimated > 0.0 else math.inf
    k_t = float(stats.t.ppf(stats.norm.cdf(float(k)), dof))
    interval = (E - k_t * u_val, E + k_t * u_val)
    return VV20("mean amplitude", S, D, E, u_num, u_input, u_D, u_val, parts, k_t, interval,
                max(abs(interval[0]), abs(interval[1])) / abs(D), float(k), float(dof))
