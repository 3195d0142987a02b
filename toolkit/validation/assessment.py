"""One validation: measured amplitudes against the model's predicted amplitude samples.

:func:`validate` runs every metric of this package on one comparison and evaluates the acceptance
criteria; :func:`validate_campaign` adds the multi-torque analysis (trend and u-pooling).
Formulas and references: ``docs/validation.md`` and each module's docstring.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from toolkit.criteria import Criteria, CriteriaResult, evaluate, load_criteria
from toolkit.errors import InputError
from toolkit.validation.areametric import AreaMetric, ModifiedArea, area_validation, modified_area
from toolkit.validation.campaign import TorqueTrend, UPooling, torque_trend, u_pooling
from toolkit.validation.distribution import as_sample
from toolkit.validation.orderstats import OrderStatistics, extremes
from toolkit.validation.paper import ExtremeDeviations, _value, extreme_deviations, load_reported
from toolkit.validation.power import N_GRID, Alternative, power_analysis
from toolkit.validation.results import Result, fmt
from toolkit.validation.twosample import (BandFraction, TwoSampleTests, band_fraction,
                                          bootstrap_intervals, two_sample_tests)
from toolkit.validation.vv20 import VV20, MeasurementUncertainty, PeakUnderread, vv20


def _describe(x: np.ndarray) -> dict:
    return {"n": int(x.size), "mean": float(x.mean()), "std": float(x.std(ddof=1)) if x.size > 1
            else float("nan"), "min": float(x[0]), "median": float(np.median(x)),
            "max": float(x[-1])}


def criteria_metrics(result: dict) -> dict:
    """The dict the criteria paths point into, from a ``ValidationResult.to_dict()`` (as stored in
    ``results.json``): the same, with ``band_fraction`` under its short name ``band``."""
    d = dict(result)
    d["band"] = d.pop("band_fraction")
    return d


@dataclass(frozen=True)
class ValidationResult(Result):
    """Every metric of one comparison, and the criteria verdict.

    Attributes
    ----------
    comparison : str
        ``like_with_like`` or ``paper`` (which criteria section applies).
    label : str
        What was compared (``"torque meter vs driven.torque_meter"``).
    n, m : int
        Measured trials, predicted samples.
    measured, predicted : dict
        n, mean, std, min, median, max (N·m).
    band : (float, float), N·m
        Predicted band used for the band deviations and coverage.
    deviations : ExtremeDeviations
        The paper's comparison on these data: measured extremes against the band's ends.
    order_statistics : OrderStatistics
    area : AreaMetric
    modified_area : ModifiedArea
    vv20 : VV20
    underread : PeakUnderread
    tests : TwoSampleTests
    band_fraction : BandFraction
    bootstrap : dict of BootstrapInterval (``mean``, ``median``)
    power : list of PowerResult
    u_pooling : UPooling
    criteria : CriteriaResult or None
    settings : dict
        Seeds, simulation sizes, level, method, uncertainty inputs and their provenance.
    """

    comparison: str
    label: str
    n: int
    m: int
    measured: dict
    predicted: dict
    band: tuple
    deviations: ExtremeDeviations
    order_statistics: OrderStatistics
    area: AreaMetric
    modified_area: ModifiedArea
    vv20: VV20
    underread: PeakUnderread
    tests: TwoSampleTests
    band_fraction: BandFraction
    bootstrap: dict
    power: list
    u_pooling: UPooling
    criteria: CriteriaResult | None
    settings: dict

    @property
    def verdict(self) -> str:
        """``ACCEPT`` / ``REJECT`` / ``INCONCLUSIVE`` from the criteria (``NOT ASSESSED`` without)."""
        return self.criteria.verdict if self.criteria is not None else "NOT ASSESSED"

    def to_dict(self) -> dict:
        d = super().to_dict()
        d["band"] = list(self.band)
        d["verdict"] = self.verdict
        return d

    def metrics(self) -> dict:
        """The dict the criteria paths point into (``to_dict()`` with the short names)."""
        return criteria_metrics(self.to_dict())

    def summary(self) -> str:
        mm, pp = self.measured, self.predicted
        lines = [f"Validation ({self.comparison}): {self.label}",
                 f"  measured  n = {mm['n']}: mean {fmt(mm['mean'])}, min {fmt(mm['min'])}, "
                 f"max {fmt(mm['max'])} N·m",
                 f"  predicted m = {pp['n']}: mean {fmt(pp['mean'])}, band [{fmt(self.band[0])}, "
                 f"{fmt(self.band[1])}] N·m",
                 self.deviations.summary(), self.order_statistics.summary(),
                 self.area.summary(), self.modified_area.summary(), self.vv20.summary(),
                 self.underread.summary(), self.tests.summary(), self.band_fraction.summary(),
                 "Bootstrap (mean and median only; invalid for extremes):"]
        lines += ["  " + b.summary() for b in self.bootstrap.values()]
        lines.append("Power / sample size:")
        lines += ["  " + p.summary() for p in self.power]
        lines.append(self.u_pooling.summary())
        if self.criteria is not None:
            lines.append(self.criteria.summary())
        lines.append(f"VERDICT: {self.verdict}")
        return "\n".join(lines)


#: Keys ``to_dict()`` adds to a result's fields (its derived properties), by class name.
_DERIVED_KEYS = {"ExtremeDistribution": {"inside": bool},
                 "VV20": {"contains_zero": bool, "relative_error_least": float},
                 "ValidationResult": {"verdict": str}}


@functools.lru_cache(maxsize=None)
def _keys(tp) -> dict:
    """Key -> type of the dict a result class turns into (as :func:`criteria_metrics` gives it
    for :class:`ValidationResult`)."""
    keys = {**typing.get_type_hints(tp), **_DERIVED_KEYS.get(tp.__name__, {})}
    if tp is ValidationResult:
        keys["band"] = keys.pop("band_fraction")
        keys.pop("criteria")
    return keys


def _unwrap(tp):
    options = [a for a in typing.get_args(tp) if a is not type(None)]
    return options[0] if isinstance(tp, types.UnionType) and len(options) == 1 else tp


def _resolve(metric: str) -> tuple[str | None, typing.Any]:
    """(why ``metric`` names no single value, or None; the type of the value it names, or None
    where the path goes below a plain dict or list and is not checked)."""
    tp: typing.Any = ValidationResult
    done: list[str] = []
    for part in metric.split("."):
        tp = _unwrap(tp)
        here = ".".join(done) or "the results"
        if dataclasses.is_dataclass(tp):
            keys = _keys(tp)
            if part not in keys:
                near = difflib.get_close_matches(part, keys, n=1)
                hint = f"; did you mean {'.'.join([*done, near[0]])!r}?" if near else ""
                return f"there is no {part!r} in {here} (it has {', '.join(keys)}){hint}", None
            tp = keys[part]
        elif tp in (list, tuple) or typing.get_origin(tp) in (list, tuple):
            if not part.lstrip("-").isdigit():
                return f"{here} is a list: index it by position (0, 1, ...), not {part!r}", None
            return None, None
        elif tp is dict or typing.get_origin(tp) is dict:
            return None, None
        else:
            return f"{here} is a single value: it has no {part!r}", None
        done.append(part)
    tp = _unwrap(tp)
    if dataclasses.is_dataclass(tp) or tp in (dict, list, tuple) or \
            typing.get_origin(tp) in (dict, list, tuple):
        return f"{metric!r} is a group of values, not one value to compare", None
    return None, tp


def metric_path_problem(metric: str) -> str | None:
    """Why the dotted ``metric`` names no single value of a validation result (None when it
    names one). Checked against the result classes' fields, so a misspelled criterion is an
    error before any work, not a criterion 'not evaluated' and a verdict INCONCLUSIVE. Below a
    plain dict or list (the bootstrap, the power list, the settings) the path is not checked."""
    return _resolve(metric)[0]


def check_metric_paths(crit: Criteria) -> None:
    """An :class:`InputError` naming the criteria file and the criterion whose metric names no
    value of a validation result (:func:`metric_path_problem`), or a value of another kind than
    its threshold (a number against ``true``, a yes/no against a number, text): such a
    criterion could never be evaluated."""
    for c in crit.criteria:
        for name, path in (("fail_metric", c.fail_metric),) if c.fail_metric else ():
            problem, kind = _resolve(path)
            if problem is None and kind not in (None, int, float):
                problem = "it is not a number, which the bound's other end must be"
            if problem:
                raise InputError(f"{crit.path}: criterion {c.id!r} {name} {path!r}: {problem}")
        problem, kind = _resolve(c.metric)
        if problem is None and kind is not None:
            if kind is str:
                problem = "it is text, which no threshold compares with"
            elif kind is bool and not isinstance(c.threshold, bool):
                problem = (f"it is true or false: compare it with threshold = true or false, not "
                           f"{c.threshold!r}")
            elif kind in (int, float) and isinstance(c.threshold, bool):
                problem = f"it is a number: compare it with a number, not {c.threshold!r}"
        if problem:
            raise InputError(f"{crit.path}: criterion {c.id!r} metric {c.metric!r}: {problem}")


def _criteria(criteria) -> Criteria | None:
    if criteria is False:
        return None
    if criteria is None or isinstance(criteria, (str, Path)):
        crit = load_criteria(criteria)
    elif isinstance(criteria, Criteria):
        crit = criteria
    else:
        raise InputError(f"criteria must be a Criteria, a path or None, got "
                         f"{type(criteria).__name__}")
    check_metric_paths(crit)
    return crit


def measurement_uncertainty(crit: Criteria | None, *, fs: float | None = None) -> MeasurementUncertainty:
    """The torque-meter and sampling inputs of u_D from a criteria file and the paper's Table 3.

    The meter rating and the sampling rate come from ``data/paper/reported.toml``
    (``conditions.torque_meter_rating``, ``conditions.sampling_rate``) unless the criteria file
    gives ``uncertainty.meter_rating`` / the caller gives ``fs`` (the recording's rate).
    """
    reported = load_reported()
    rating = _value(reported, "conditions.torque_meter_rating")
    rate = _value(reported, "conditions.sampling_rate")
    prov = {"meter_rating": "paper: Table 3, torque meter rated torque (data/paper/reported.toml)",
            "fs": "paper: Table 3, sampling rate (data/paper/reported.toml)"}
    if fs is not None:
        rate, prov["fs"] = float(fs), ("recording: sample rate of the measured campaign (the "
                                       "lowest, if its recordings differ)")
    # the under-read of a peak sampled at fs is defined below the Nyquist frequency only; the
    # default range counts too (a campaign sampled at 80 Hz met vv20's error naming nothing)
    stated = crit is not None and "uncertainty.frequency_max" in crit.params
    f_max = crit.uncertainty("frequency_max") if stated else \
        MeasurementUncertainty().frequency_range[1]
    if f_max >= rate / 2.0:
        where = (f"{crit.path}: uncertainty.frequency_max {f_max:g} Hz" if stated else
                 f"the default transient frequency range's top, {f_max:g} Hz (state "
                 "uncertainty.frequency_max in a criteria file),")
        raise InputError(f"{where} is not below half the sample rate ({rate:g} Hz, "
                         f"{prov['fs'].split(':')[0]})")
    if crit is None:
        mu = MeasurementUncertainty(meter_rating=rating, fs=rate)
        prov.update({k: "assumed: MeasurementUncertainty default" for k in
                     ("meter_accuracy", "frequency_range", "damping_ratio")})
        return MeasurementUncertainty(mu.meter_rating, mu.meter_accuracy, mu.frequency_range,
                                      mu.damping_ratio, mu.fs, prov)
    cp = crit.provenance()
    if "uncertainty.meter_rating" in cp:
        rating, prov["meter_rating"] = crit.uncertainty("meter_rating"), cp["uncertainty.meter_rating"]
    d = MeasurementUncertainty()
    prov.update({"meter_accuracy": cp.get("uncertainty.meter_accuracy", "assumed: default"),
                 "frequency_range": cp.get("uncertainty.frequency_max", "assumed: default"),
                 "damping_ratio": cp.get("uncertainty.damping_ratio", "assumed: default")})
    return MeasurementUncertainty(
        rating, crit.uncertainty("meter_accuracy", d.meter_accuracy),
        (crit.uncertainty("frequency_min", d.frequency_range[0]),
         crit.uncertainty("frequency_max", d.frequency_range[1])),
        crit.uncertainty("damping_ratio", d.damping_ratio), rate, prov)


def validate(measured, predicted, *, n_trials: int | None = None, criteria=None,
             band: tuple | None = None, comparison: str = "like_with_like", label: str = "",
             seed: int = 0, level: float = 0.95, method: str = "ecdf", n_reference: int = 2000,
             n_resamples: int = 999, n_bootstrap: int = 9999, n_power_sim: int = 1000,
             power_grid=N_GRID, fs: float | None = None, power: bool = True) -> ValidationResult:
    """Validate measured amplitudes against predicted amplitude samples (both N·m).

    Parameters
    ----------
    measured : array_like, N·m
        One amplitude per measured trial (the events table's ``amplitude`` column).
    predicted : array_like, N·m
        Predicted amplitude samples of the same shaft section and amplitude definition (the Monte
        Carlo's column for that section).
    n_trials : int, optional
        n for the order statistics (default: the number of measured trials).
    criteria : Criteria, path, None or False
        Acceptance criteria (None: the bundled ``data/criteria/default.toml``; False: none). Also
        the source of the uncertainty inputs and the power alternatives.
    band : (float, float), optional, N·m
        The predicted band (e.g. from ``toolkit.engagement.band``); default: the range of the
        predicted samples.
    comparison : {"like_with_like", "paper"}
        Which criteria section applies.
    seed : int
        Seed of every simulation (reference distributions, permutations, bootstrap, power).
    level : float
        Level of every interval (0.95).
    method : {"ecdf", "smooth"}
        Reading of the predicted samples for the order statistics.
    n_reference, n_resamples, n_bootstrap, n_power_sim : int
        Sizes of the area-metric reference, the AD permutation, the bootstrap and the power
        simulations.
    fs : float, optional, Hz
        Sampling rate of the measurement (default: Table 3's 1000 Hz).
    power : bool
        Run the power / sample-size analysis (the most expensive part: False leaves ``power``
        empty, e.g. for a comparison reported only for comparability).

    Returns
    -------
    ValidationResult
    """
    x = as_sample(measured, "measured amplitudes", min_size=3)
    y = as_sample(predicted, "predicted amplitudes", min_size=10)
    crit = _criteria(criteria)
    n = int(n_trials or x.size)
    band = (float(y[0]), float(y[-1])) if band is None else (float(band[0]), float(band[1]))
    if not (np.isfinite(band).all() and band[0] <= band[1]):  # reversed: every trial 'outside'
        raise InputError(f"band {band}: must be two finite numbers (low, high), low <= high")
    mu = measurement_uncertainty(crit, fs=fs)
    u_num = crit.uncertainty("u_num_rel", 0.0) if crit else 0.0
    u_input = crit.uncertainty("u_input_rel", 0.0) if crit else 0.0
    k = crit.uncertainty("coverage_k", 2.0) if crit else 2.0
    alts = crit.power_alternatives() if crit else [("shift", 1.0), ("scale", 0.1), ("scale", -0.1)]
    target = float(crit.params.option("power.target", 0.8)) if crit else 0.8
    power = [power_analysis(y, Alternative(kind, value), n_current=x.size, alpha=1.0 - level,
                            target=target, n_grid=power_grid, n_sim=n_power_sim, seed=seed)
             for kind, value in alts] if power else []
    result = ValidationResult(
        comparison=comparison, label=label, n=int(x.size), m=int(y.size),
        measured=_describe(x), predicted=_describe(y), band=band,
        deviations=extreme_deviations(x, band[0], band[1], label),
        order_statistics=extremes(x, y, n=n, level=level, method=method),
        area=area_validation(x, y, n_sim=n_reference, seed=seed),
        modified_area=modified_area(x, y, level=level),
        vv20=vv20(x, y, measurement=mu, u_num_rel=u_num, u_input_rel=u_input, k=k),
        underread=mu.underread(),
        tests=two_sample_tests(x, y, n_resamples=n_resamples, seed=seed),
        band_fraction=band_fraction(x, band, level=level),
        bootstrap=bootstrap_intervals(x, y, level=level, n_resamples=n_bootstrap, seed=seed),
        power=power,
        u_pooling=u_pooling({label or comparison: (x, y)}, n_sim=n_reference, seed=seed),
        criteria=None,
        settings={"seed": int(seed), "level": level, "method": method, "n_trials": n,
                  "n_reference": int(n_reference), "n_resamples": int(n_resamples),
                  "n_bootstrap": int(n_bootstrap), "n_power_sim": int(n_power_sim),
                  "measurement": mu.to_dict(), "u_num_rel": u_num, "u_input_rel": u_input,
                  "coverage_k": k,
                  "criteria_file": str(crit.path) if crit else None,
                  "criteria_sha256": crit.sha256 if crit else None})
    if crit is None:
        return result
    from dataclasses import replace

    return replace(result, criteria=evaluate(crit, result.metrics(), comparison))


@dataclass(frozen=True)
class CampaignValidation(Result):
    """Several engaging torques: trend of amplitude with torque and u-pooling over conditions."""

    conditions: list
    trend: TorqueTrend | None
    u_pooling: UPooling

    def summary(self) -> str:
        lines = [f"Campaign over engaging torques {', '.join(self.conditions)} N·m:"]
        if self.trend is not None:
            lines.append("  " + self.trend.summary())
        lines.append("  " + self.u_pooling.summary())
        return "\n".join(lines)


def validate_campaign(conditions: Mapping[float, tuple], *, alpha: float = 0.05, seed: int = 0,
                      n_reference: int = 4000) -> CampaignValidation:
    """Multi-torque analysis.

    Parameters
    ----------
    conditions : mapping engaging torque (N·m) -> (measured, predicted)
        Measured amplitudes and predicted samples (N·m) at each engaging torque.
    """
    if not conditions:
        raise InputError("campaign validation needs at least one condition")
    torques, amps = [], []
    for t, (m, _) in conditions.items():
        m = as_sample(m, f"measured amplitudes at {t} N·m")
        torques.append(np.full(m.size, float(t)))
        amps.append(m)
    trend = None
    if len(conditions) >= 2:
        trend = torque_trend(np.concatenate(torques), np.concatenate(amps), alpha=alpha,
                             predicted_mean={float(t): float(np.mean(p))
                                             for t, (_, p) in conditions.items()})
    # labels of 12 digits: with ':g' (6 digits) two torques could share one and the dict kept
    # only the last condition's trials
    pool = u_pooling({f"{float(t):.12g}": v for t, v in conditions.items()}, n_sim=n_reference,
                     seed=seed)
    return CampaignValidation([f"{float(t):.12g}" for t in conditions], trend, pool)
