"""Acceptance criteria: which metric, which threshold, which comparison; a pass/fail table.

A criteria file is a parameter file (:mod:`toolkit.params` format) with two parts:

``[uncertainty.*]``
    physical inputs of the validation (torque-meter accuracy class, frequency range of the
    transient, damping ratio, numerical and input uncertainty of the model), each a table with
    ``value``, ``unit`` and ``provenance`` (and ``ref`` / ``reason`` / ``target``).
``[criteria.<id>]``
    one table per criterion, plain options::

        [criteria.max_of_n]
        metric = "order_statistics.maximum.p_two_sided"  # dotted path into ValidationResult.to_dict()
        comparison = ">="                                  # >=, >, <=, <, ==
        threshold = 0.05                                   # number or boolean
        section = "like_with_like"                         # which comparison it applies to
        required = true                                    # false: advisory, not in the verdict
        description = "the measured maximum is a plausible maximum of n trials of the model"

    ``metric`` may index lists by position (``"band.ci.1"``: the upper Clopper-Pearson bound).
    ``section`` is ``like_with_like`` (measured torque-meter amplitudes against the predicted
    torque-meter section) or ``paper`` (the paper's own comparison: a rotor section's band against
    the torque-meter readings).

Verdict: ``ACCEPT`` when every required criterion of the section passes, ``REJECT`` when one fails,
``INCONCLUSIVE`` when a required metric could not be computed (missing or not finite) or a
required criterion is unresolved (below).

A bound with an uncertainty. A criterion may name a ``fail_metric`` beside its ``metric``: the
other end of an interval the data give for the same quantity, e.g. ``vv20.relative_error_bound``
(the largest relative model error E ± k·u_val allows) and ``vv20.relative_error_least`` (the
smallest). It passes when ``metric`` meets the threshold (the whole interval within the bound),
fails when ``fail_metric`` misses it too (the whole interval beyond), and is *unresolved*
(``unresolved_by = "uncertainty"``) when the interval reaches both sides: the data show the
requirement neither met nor missed, the decision rule of ISO 14253-1 for conformity under
measurement uncertainty. More trials (or a smaller uncertainty) decide it. Without a
``fail_metric`` a miss of ``metric`` fails, whatever its uncertainty. The pass condition is the
same either way: a fail metric turns some REJECTs into INCONCLUSIVE, never anything into ACCEPT.

Monte Carlo resolution. A p-value estimated from m Monte Carlo samples cannot fall below a floor
(an order statistic's 2n/(m + n), a reference distribution's 1/(1 + m)): at the floor the
observation lies beyond every sample, and the samples cannot show how far. A metric that has such
a floor gives it beside itself in the result, under its own name with ``_floor`` appended
(``order_statistics.maximum.p_two_sided_floor``). A ``>=`` or ``>`` criterion whose value is at
its floor and that passes is *unresolved* (``passed`` None, ``unresolved`` True,
``unresolved_by = "monte_carlo"``): more samples
could lower the p-value past the threshold, so the pass says only that m was too small to
decide. ``floor_needed`` is a floor that would decide: the threshold, divided by the number of
the family's p-values under a multiplicity adjustment (sufficient for Holm and Bonferroni). A
fail at the floor stands: more samples can only lower the p-value further.

Multiplicity. Several required p-value criteria, each at 5 %, reject a right model in more than
5 % of campaigns (docs/report.md measures it for the bundled default file). A file may
put p-value criteria into one ``family = "<name>"`` and set ``[meta] multiplicity = "holm"`` (or
``"bonferroni"``): the p-values of a family's criteria in a section are then adjusted together
(``statsmodels.stats.multitest.multipletests``) and each criterion passes when its *adjusted*
p-value meets the threshold, so the family rejects a right model in at most ``threshold`` of
campaigns. Family members must compare ``>=`` against one common threshold. The outcome keeps
the raw value and gives the adjusted one (``adjusted``). ``data/criteria/familywise.toml`` is the
default file with its four p-value criteria in one Holm family.
"""

from __future__ import annotations

import dataclasses
import math
import operator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from statsmodels.stats.multitest import multipletests

from toolkit.errors import InputError
from toolkit.params import ParameterSet, load_params
from toolkit.resources import bundled


def _fmt(x: Any) -> str:
    if isinstance(x, float):
        return f"{x:.4g}" if math.isfinite(x) else "-"
    return "-" if x is None else str(x)


class _AsDict:
    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

COMPARISONS = {">=": operator.ge, ">": operator.gt, "<=": operator.le, "<": operator.lt,
               "==": operator.eq}
SECTIONS = ("like_with_like", "paper")
VERDICTS = ("ACCEPT", "REJECT", "INCONCLUSIVE")
MULTIPLICITY = ("none", "holm", "bonferroni")
#: The dimension of each ``[uncertainty]`` input the validation reads (a value of another
#: dimension is an error, not a number in the wrong unit).
UNCERTAINTY_UNITS = {"meter_rating": "N*m", "meter_accuracy": "1", "frequency_min": "Hz",
                     "frequency_max": "Hz", "damping_ratio": "1", "u_num_rel": "1",
                     "u_input_rel": "1", "coverage_k": "1"}


@dataclass(frozen=True)
class Criterion:
    """One acceptance criterion (see the module docstring)."""

    id: str
    metric: str
    comparison: str
    threshold: Any
    section: str = "like_with_like"
    required: bool = True
    description: str = ""
    family: str | None = None
    fail_metric: str | None = None  # the interval's other end: a fail needs it to miss too

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True)
class Criteria:
    """A loaded criteria file: the criteria and the uncertainty inputs (a ParameterSet)."""

    criteria: tuple
    params: ParameterSet
    path: Path | None
    sha256: str
    name: str
    multiplicity: str = "none"

    def for_section(self, section: str) -> tuple:
        return tuple(c for c in self.criteria if c.section == section)

    def uncertainty(self, key: str, default: float | None = None) -> float:
        """SI value of ``uncertainty.<key>`` (``default`` when the file does not give it), of the
        dimension :data:`UNCERTAINTY_UNITS` gives for the keys the validation reads."""
        full = f"uncertainty.{key}"
        if full in self.params:
            return float(self.params.si(full, UNCERTAINTY_UNITS.get(key)))
        if default is None:
            raise InputError(f"{self.path}: missing parameter {full!r}")
        return default

    def power_alternatives(self) -> list[tuple[str, float]]:
        """(kind, value) of each stated alternative: ``power.shift`` (N·m, both signs not
        implied) and ``power.scale`` (fraction; tried as +value and -value)."""
        out: list[tuple[str, float]] = []
        if "power.shift" in self.params:
            out.append(("shift", float(self.params.si("power.shift", "N*m"))))
        if "power.scale" in self.params:
            v = float(self.params.si("power.scale", "1"))
            out += [("scale", v), ("scale", -v)]
        return out

    def provenance(self) -> dict:
        """Key -> one-line provenance of every uncertainty input."""
        return {k: self.params.get(k).source for k in self.params}

    def to_dict(self) -> dict:
        return {"name": self.name, "path": str(self.path) if self.path else None,
                "sha256": self.sha256, "multiplicity": self.multiplicity,
                "criteria": [c.to_dict() for c in self.criteria],
                "parameters": {k: self.params.get(k).to_dict() for k in self.params}}


#: What a criteria file may hold besides ``[criteria.<id>]`` tables: a misspelled key would
#: otherwise be ignored and its default used without a word.
META_KEYS = ("name", "description", "multiplicity")
POWER_UNITS = {"shift": "N*m", "scale": "1"}
#: The range of each ``[uncertainty]`` input: (low, high, low inclusive, high inclusive, why).
UNCERTAINTY_RANGES = {
    "meter_rating": (0.0, math.inf, False, False, "a rated torque"),
    "meter_accuracy": (0.0, 1.0, True, False, "a fraction of the rating"),
    "frequency_min": (0.0, math.inf, False, False, "a frequency"),
    "frequency_max": (0.0, math.inf, False, False, "a frequency"),
    "damping_ratio": (0.0, 1.0, True, False, "the under-read is that of an underdamped peak"),
    "u_num_rel": (0.0, math.inf, True, False, "a relative standard uncertainty"),
    "u_input_rel": (0.0, math.inf, True, False, "a relative standard uncertainty"),
    "coverage_k": (0.0, math.inf, False, False, "a coverage factor"),
}


def _in_range(v: float, lo: float, hi: float, lo_in: bool, hi_in: bool) -> bool:
    return (v >= lo if lo_in else v > lo) and (v <= hi if hi_in else v < hi)


def _interval(lo: float, hi: float, lo_in: bool, hi_in: bool) -> str:
    if math.isinf(hi):
        return f"{'>=' if lo_in else '>'} {lo:g}"
    return f"{'[' if lo_in else '('}{lo:g}, {hi:g}{']' if hi_in else ')'}"


def _check_inputs(ps: ParameterSet, p: Path) -> None:
    """The file's tables other than ``[criteria.*]``: every key known, every value of its
    dimension and in its range (an error naming the file and the key, at load, not a default
    used silently or a number that turns an interval inside out)."""
    keys = list(ps.parameters) + list(ps.options)
    for k in keys:
        top, _, rest = k.partition(".")
        known = {"meta": META_KEYS, "uncertainty": tuple(UNCERTAINTY_UNITS),
                 "power": (*POWER_UNITS, "target")}
        if top == "criteria":
            continue
        if top not in known:
            raise InputError(f"{p}: unknown table or key {k!r}; a criteria file holds [meta], "
                             "[uncertainty], [power] and [criteria.<id>] tables")
        if rest not in known[top]:
            raise InputError(f"{p}: unknown key {k!r}; [{top}] takes {', '.join(known[top])}")
    for key, unit in UNCERTAINTY_UNITS.items():
        full = f"uncertainty.{key}"
        if full not in ps:
            continue
        v = float(ps.si(full, unit))  # an option, or a unit of another dimension, is an error
        lo, hi, lo_in, hi_in, what = UNCERTAINTY_RANGES[key]
        if not _in_range(v, lo, hi, lo_in, hi_in):
            raise InputError(f"{p}: {full} = {v:g} must be {_interval(lo, hi, lo_in, hi_in)} "
                             f"({what})")
    if "uncertainty.frequency_min" in ps and "uncertainty.frequency_max" in ps and \
            ps.si("uncertainty.frequency_min") > ps.si("uncertainty.frequency_max"):
        raise InputError(f"{p}: uncertainty.frequency_min is above uncertainty.frequency_max")
    for key, unit in POWER_UNITS.items():
        if f"power.{key}" in ps:
            v = float(ps.si(f"power.{key}", unit))
            if key == "scale" and not 0.0 < abs(v) < 1.0:
                raise InputError(f"{p}: power.scale = {v:g} must be a fraction in (0, 1) (it is "
                                 "tried as a gain error of +value and -value)")
    if "power.target" in ps.parameters:
        raise InputError(f"{p}: power.target is a plain number (target = 0.8), not a value with "
                         "a unit")
    target = ps.option("power.target", 0.8)
    if not _number(target) or not 0.0 < target < 1.0:
        raise InputError(f"{p}: power.target = {target!r} must be a number in (0, 1) (the power "
                         "asked for)")


def _is_test_p_value(metric: str) -> bool:
    """Whether a metric path names a test's p-value (two-sided or of a test statistic: small
    when the data speak against the model), as opposed to a one-sided tail ``p_le``/``p_ge``."""
    leaf = metric.rsplit(".", 1)[-1]
    return leaf in ("p_value", "p_two_sided") or leaf.endswith("_p_value")


def _is_p_value(metric: str) -> bool:
    """Whether a metric path names a p-value of the validation results."""
    return _is_test_p_value(metric) or metric.rsplit(".", 1)[-1] in ("p_le", "p_ge")


def _is_probability(metric: str) -> bool:
    """Whether a metric path names a probability (a p-value, a fraction or its interval)."""
    return (_is_p_value(metric) or metric.rsplit(".", 1)[-1] in ("fraction", "level")
            or metric.startswith("band.ci."))


def default_criteria_path() -> Path:
    return bundled("criteria", "default.toml")


def load_criteria(path: str | Path | None = None) -> Criteria:
    """Load a criteria file (default: the bundled ``data/criteria/default.toml``).

    ``path`` may also be the name of a bundled file without its extension (``"default"``,
    ``"familywise"``) when no file of that name exists.
    """
    p = Path(path) if path is not None else default_criteria_path()
    if path is not None and not p.exists() and not p.suffix and p.name == str(path):
        named = bundled("criteria", f"{p.name}.toml")
        if Path(named).is_file():
            p = Path(named)
    ps = load_params(p)
    _check_inputs(ps, p)
    ids = list(dict.fromkeys(k.split(".")[1] for k in ps.options if k.startswith("criteria.")))
    crits = []
    for cid in ids:
        opts = ps.option_group(f"criteria.{cid}")
        opts = {k.split(".")[-1]: v for k, v in opts.items()}
        for needed in ("metric", "comparison", "threshold"):
            if needed not in opts:
                raise InputError(f"{p}: criterion {cid!r} has no {needed!r}")
        extra = set(opts) - {"metric", "comparison", "threshold", "section", "required",
                             "description", "family", "fail_metric"}
        if extra:
            raise InputError(f"{p}: criterion {cid!r} has unknown field(s) {sorted(extra)}")
        if opts["comparison"] not in COMPARISONS:
            raise InputError(f"{p}: criterion {cid!r} comparison {opts['comparison']!r} is not "
                             f"one of {', '.join(COMPARISONS)}")
        section = opts.get("section", "like_with_like")
        if section not in SECTIONS:
            raise InputError(f"{p}: criterion {cid!r} section {section!r} is not one of "
                             f"{', '.join(SECTIONS)}")
        thr = opts["threshold"]
        if not isinstance(thr, bool) and not _number(thr):
            raise InputError(f"{p}: criterion {cid!r} threshold must be a finite number or a "
                             "boolean")
        if not isinstance(opts["metric"], str) or not opts["metric"].strip():
            raise InputError(f"{p}: criterion {cid!r} metric must be a dotted path (a string)")
        for name, kind in (("required", bool), ("description", str)):
            if name in opts and not isinstance(opts[name], kind):
                raise InputError(f"{p}: criterion {cid!r} {name} must be "
                                 f"{'true or false' if kind is bool else 'a string'}, got "
                                 f"{opts[name]!r}")
        if _is_probability(opts["metric"]) and not isinstance(thr, bool):
            # a p-value passes when it is large: 0 and 1 are no thresholds for it
            pvalue_pass = opts["comparison"] in (">=", ">") and _is_p_value(opts["metric"])
            lo_in = not pvalue_pass
            if not _in_range(thr, 0.0, 1.0, lo_in, lo_in):
                why = ("a threshold of 0 passes every p-value and one of 1 almost none"
                       if pvalue_pass else "it is a probability")
                raise InputError(f"{p}: criterion {cid!r} threshold {thr:g} for "
                                 f"{opts['metric']!r} must be in "
                                 f"{_interval(0.0, 1.0, lo_in, lo_in)} ({why}; 5 % is 0.05)")
        if opts["comparison"] in ("<=", "<", "==") and _is_test_p_value(opts["metric"]):
            # a criterion says when the model passes; a test's p-value is small when the data
            # speak against the model, so 'p <= 0.05' would pass the models the test rejects
            raise InputError(f"{p}: criterion {cid!r} passes when {opts['metric']} "
                             f"{opts['comparison']} {thr!r}, that is when the test rejects the "
                             "model; a p-value criterion passes when the p-value is large: "
                             "comparison = '>='")
        family = opts.get("family")
        if family is not None and (not isinstance(family, str) or not family.strip()):
            raise InputError(f"{p}: criterion {cid!r} family must be a non-empty name")
        fail_metric = opts.get("fail_metric")
        if fail_metric is not None:
            if not isinstance(fail_metric, str) or not fail_metric.strip():
                raise InputError(f"{p}: criterion {cid!r} fail_metric must be a dotted path (a "
                                 "string)")
            if isinstance(thr, bool) or family is not None or opts["comparison"] == "==":
                raise InputError(f"{p}: criterion {cid!r} has a fail_metric, which needs a "
                                 "numeric bound (comparison <=, <, >= or >, a number) and no "
                                 "family")
        crits.append(Criterion(cid, str(opts["metric"]), opts["comparison"], thr, section,
                               opts.get("required", True), opts.get("description", ""),
                               family, fail_metric))
    if not crits:
        raise InputError(f"{p}: no [criteria.<id>] tables")
    multiplicity = str(ps.option("meta.multiplicity", "none"))
    if multiplicity not in MULTIPLICITY:
        raise InputError(f"{p}: [meta] multiplicity {multiplicity!r} is not one of "
                         f"{', '.join(MULTIPLICITY)}")
    families: dict[tuple[str, str], list[Criterion]] = {}
    for c in crits:
        if c.family is not None:
            families.setdefault((c.section, c.family), []).append(c)
    for (section, family), members in families.items():
        bad = [c.id for c in members if c.comparison != ">=" or isinstance(c.threshold, bool)
               or not 0 < c.threshold < 1]
        if bad:
            raise InputError(f"{p}: family {family!r}: criteria {bad} are not p-value criteria "
                             "(comparison '>=' a threshold between 0 and 1)")
        if len({c.threshold for c in members}) > 1:
            raise InputError(f"{p}: family {family!r} ({section}) mixes thresholds "
                             f"{sorted({c.threshold for c in members})}; give its criteria one")
    if families and multiplicity == "none":
        raise InputError(f"{p}: criteria have families but [meta] multiplicity is 'none'; set "
                         "'holm' or 'bonferroni', or drop the family fields")
    if not families and multiplicity != "none":  # it would adjust nothing, without a word
        raise InputError(f"{p}: [meta] multiplicity is {multiplicity!r} but no criterion has a "
                         "family; put the p-value criteria to adjust together into one "
                         "(family = \"<name>\")")
    return Criteria(tuple(crits), ps, p, ps.sha256, str(ps.option("meta.name", p.stem)),
                    multiplicity)


def lookup(data: Any, dotted: str) -> Any:
    """Value at a dotted path in nested dicts and lists (integer parts index lists)."""
    cur = data
    for part in dotted.split("."):
        if isinstance(cur, dict) and part in cur:
            cur = cur[part]
        elif isinstance(cur, (list, tuple)) and part.lstrip("-").isdigit() and \
                -len(cur) <= int(part) < len(cur):
            cur = cur[int(part)]
        else:
            return None
    return cur


@dataclass(frozen=True)
class Outcome(_AsDict):
    """One criterion evaluated: the value found and whether it passes (None: not evaluated)."""

    id: str
    metric: str
    comparison: str
    threshold: Any
    value: Any
    passed: bool | None
    required: bool
    section: str
    description: str
    family: str | None = None
    adjusted: float | None = None  # the family's multiplicity-adjusted p-value (None: no family)
    floor: float | None = None  # the least value the metric's Monte Carlo can give (None: none)
    unresolved: bool = False  # not decided by the data (unresolved_by says why)
    floor_needed: float | None = None  # a floor below which the criterion is decided
    fail_metric: str | None = None
    fail_value: Any = None
    # "monte_carlo": passed at its floor, too few samples to decide; "uncertainty": the
    # interval between metric and fail_metric reaches both sides of the threshold
    unresolved_by: str | None = None

    @property
    def state(self) -> str:
        """``pass``, ``FAIL``, ``unresolved`` or ``not evaluated``."""
        if self.unresolved:
            return "unresolved"
        return "not evaluated" if self.passed is None else ("pass" if self.passed else "FAIL")

    def to_dict(self) -> dict:
        return {**dataclasses.asdict(self), "state": self.state}


@dataclass(frozen=True)
class CriteriaResult(_AsDict):
    """Pass/fail table and the overall verdict for one comparison section."""

    section: str
    name: str
    sha256: str
    outcomes: list
    verdict: str

    @property
    def undecidable(self) -> bool:
        """No required criterion applies to this section: the verdict is INCONCLUSIVE whatever
        the data."""
        return not any(o.required for o in self.outcomes)

    def to_dict(self) -> dict:
        return {**{k: getattr(self, k) for k in ("section", "name", "sha256")},
                "outcomes": [o.to_dict() for o in self.outcomes], "verdict": self.verdict,
                "undecidable": self.undecidable}

    def summary(self) -> str:
        lines = [f"Acceptance criteria '{self.name}' ({self.section}): {self.verdict}"]
        if self.undecidable:
            lines.append(f"  no required criterion applies to the {self.section} comparison, "
                         "so nothing can decide it")
        for o in self.outcomes:
            tag = "" if o.required else " (advisory)"
            adj = "" if o.adjusted is None else f" (adjusted {_fmt(o.adjusted)})"
            why = "" if not o.unresolved else f": {unresolved_text(o)}"
            lines.append(f"  [{o.state}] {o.id}: {o.metric} = {_fmt(o.value)}{adj} {o.comparison} "
                         f"{_fmt(o.threshold)}{tag}{why}")
        return "\n".join(lines)


def unresolved_text(o) -> str:
    """Why the outcome ``o`` (an :class:`Outcome` or its ``to_dict()``) is unresolved, in words."""
    get = o.get if isinstance(o, dict) else lambda k: getattr(o, k)
    if get("unresolved_by") == "uncertainty":
        return (f"{get('fail_metric')} = {_fmt(get('fail_value'))} meets {get('comparison')} "
                f"{_fmt(get('threshold'))} where {get('metric')} does not: the interval reaches "
                "both sides of the bound; more trials (or a smaller uncertainty) decide it")
    return (f"at its Monte Carlo floor {_fmt(get('floor'))}; a floor below "
            f"{_fmt(get('floor_needed'))} decides")


def evaluate(criteria: Criteria, result: dict, section: str = "like_with_like") -> CriteriaResult:
    """Evaluate the criteria of ``section`` on a validation result dict (``to_dict()`` output)."""
    crits = criteria.for_section(section)
    values = [lookup(result, c.metric) for c in crits]
    adjusted = _adjusted(criteria, crits, values)
    family_size = {}
    for c in crits:
        if c.id in adjusted:
            family_size[c.family] = family_size.get(c.family, 0) + 1
    outcomes = []
    for c, value in zip(crits, values):
        tested = adjusted.get(c.id, value)
        passed: bool | None
        if isinstance(value, bool) or isinstance(c.threshold, bool):
            passed = None if not isinstance(value, bool) else bool(
                COMPARISONS[c.comparison](value, c.threshold))
        elif _number(tested):
            passed = bool(COMPARISONS[c.comparison](tested, c.threshold))
        else:
            passed = None
        floor = lookup(result, c.metric + "_floor")
        floor = float(floor) if _number(floor) else None
        needed = None
        if floor is not None and c.comparison in (">=", ">") and _number(c.threshold):
            needed = float(c.threshold) / (family_size.get(c.family, 1) if c.id in adjusted else 1)
        # a pass at the floor: the samples cannot show how far beyond them the data lie
        unresolved = bool(passed and needed is not None and _number(value)
                          and value <= floor * (1.0 + 1e-9))
        by = "monte_carlo" if unresolved else None
        fail_value = None
        if c.fail_metric is not None:
            fail_value = lookup(result, c.fail_metric)
            if passed is False:  # a fail needs the interval's other end to miss too
                if not _number(fail_value):
                    passed = None  # cannot tell: not evaluated
                elif COMPARISONS[c.comparison](fail_value, c.threshold):
                    unresolved, by = True, "uncertainty"
        outcomes.append(Outcome(c.id, c.metric, c.comparison, c.threshold, value,
                                None if unresolved else passed, c.required, c.section,
                                c.description, c.family, adjusted.get(c.id), floor, unresolved,
                                needed, c.fail_metric, fail_value, by))
    required = [o for o in outcomes if o.required]
    if any(o.passed is False for o in required):
        verdict = "REJECT"
    elif any(o.passed is None for o in required) or not required:
        verdict = "INCONCLUSIVE"
    else:
        verdict = "ACCEPT"
    return CriteriaResult(section, criteria.name, criteria.sha256, outcomes, verdict)


def _number(v: Any) -> bool:
    """A finite int or float (not a bool)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _adjusted(criteria: Criteria, crits, values) -> dict[str, float]:
    """Criterion id -> multiplicity-adjusted p-value, per family (only finite p-values count;
    a family member whose p-value is missing is not evaluated and adjusts nothing)."""
    if criteria.multiplicity == "none":
        return {}
    families: dict[str, list[tuple[str, float]]] = {}
    for c, v in zip(crits, values):
        if c.family is not None and _number(v):
            families.setdefault(c.family, []).append((c.id, float(v)))
    out: dict[str, float] = {}
    for members in families.values():
        ids, p = zip(*members)
        adj = multipletests(list(p), method=criteria.multiplicity)[1]
        out.update({i: float(a) for i, a in zip(ids, adj)})
    return out
