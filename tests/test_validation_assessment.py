"""validate() end to end on arrays, and the acceptance criteria files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from toolkit.criteria import evaluate, load_criteria, lookup
from toolkit.errors import InputError
from toolkit.validation import validate, validate_campaign

FAST = dict(n_reference=500, n_resamples=199, n_bootstrap=999, n_power_sim=200,
            power_grid=(10, 20, 100))


def _model(m=2000, seed=0):
    rng = np.random.default_rng(seed)
    return 12.51 + 20.4 * np.sqrt(rng.uniform(size=m))  # amplitude linear in omega_r


def test_perfect_model_is_accepted_and_json_safe():
    y = _model()
    x = np.quantile(y, (np.arange(20) + 0.5) / 20)  # a "campaign" at the model's quantiles
    r = validate(x, y, label="synthetic", seed=1, **FAST)
    assert r.verdict == "ACCEPT", r.criteria.summary()
    d = r.to_dict()
    text = json.dumps(d, allow_nan=False)
    assert json.loads(text)["verdict"] == "ACCEPT"
    assert d["order_statistics"]["maximum"]["n"] == 20
    assert d["vv20"]["E"] == pytest.approx(np.mean(y) - np.mean(x), rel=1e-12)
    assert "VERDICT: ACCEPT" in r.summary()


def test_criteria_evaluated_again_from_the_stored_dict():
    """criteria_metrics(to_dict()) is what the criteria paths point into: evaluating a stored
    result (results.json) again gives the outcomes validate() gave, band coverage included."""
    from toolkit.validation import criteria_metrics

    y = _model()
    x = np.quantile(y, (np.arange(20) + 0.5) / 20) - 1.0
    r = validate(x, y, seed=1, **FAST)
    again = evaluate(load_criteria(), criteria_metrics(r.to_dict()))
    assert again.to_dict() == r.criteria.to_dict()
    assert any(o.id == "band_coverage" and o.passed is not None for o in again.outcomes)


def test_biased_model_is_rejected():
    """A model 6 N·m high (E/D about 30 %) is rejected by the distribution criteria; its mean
    error bound is not met (E ± k u_val reaches 18-42 % of D) and not shown missed either, so
    it is unresolved, not failed (the interval reaches both sides of 20 %). 8 N·m high, the
    whole interval lies beyond 20 % (31-57 %) and the bound fails too."""
    y = _model()
    x = np.quantile(y, (np.arange(20) + 0.5) / 20) - 6.0
    r = validate(x, y, seed=1, **FAST)
    assert r.verdict == "REJECT"
    failed = {o.id for o in r.criteria.outcomes if o.passed is False}
    assert "area_metric" in failed
    bound = next(o for o in r.criteria.outcomes if o.id == "mean_error_bound")
    assert (bound.state, bound.unresolved_by) == ("unresolved", "uncertainty")
    assert bound.fail_value <= 0.20 < bound.value
    x = np.quantile(y, (np.arange(20) + 0.5) / 20) - 8.0
    r = validate(x, y, seed=1, **FAST)
    bound = next(o for o in r.criteria.outcomes if o.id == "mean_error_bound")
    assert bound.passed is False and 0.20 < bound.fail_value < bound.value


def test_paper_section_uses_its_own_criteria():
    y = _model()
    x = np.quantile(y, (np.arange(20) + 0.5) / 20)
    r = validate(x, y, comparison="paper", **FAST)
    assert {o.id for o in r.criteria.outcomes} == {"paper_max_of_n", "paper_min_of_n",
                                                    "paper_band_coverage"}


def test_uncertainty_inputs_come_from_criteria_and_reported_toml():
    y = _model()
    x = np.quantile(y, (np.arange(20) + 0.5) / 20)
    r = validate(x, y, criteria=False, **FAST)
    assert r.verdict == "NOT ASSESSED"
    meas = r.settings["measurement"]
    assert meas["meter_rating"] == 200.0 and meas["fs"] == 1000.0
    r2 = validate(x, y, **FAST)
    assert r2.settings["measurement"]["meter_accuracy"] == 0.001
    assert r2.vv20.u_D_parts["meter"] == pytest.approx(0.2 / np.sqrt(3))


def _write(tmp_path, body):
    p = tmp_path / "c.toml"
    p.write_text(body, encoding="utf-8")
    return p


def test_criteria_verdicts(tmp_path):
    p = _write(tmp_path, """
[criteria.a]
metric = "x.p"
comparison = ">="
threshold = 0.05
[criteria.b]
metric = "flags.0"
comparison = "=="
threshold = true
required = false
""")
    c = load_criteria(p)
    assert [k.id for k in c.criteria] == ["a", "b"]
    assert evaluate(c, {"x": {"p": 0.2}, "flags": [True]}).verdict == "ACCEPT"
    assert evaluate(c, {"x": {"p": 0.01}, "flags": [True]}).verdict == "REJECT"
    res = evaluate(c, {"x": {"p": None}})
    assert res.verdict == "INCONCLUSIVE" and res.outcomes[1].passed is None
    assert lookup({"a": [1, {"b": 2}]}, "a.1.b") == 2 and lookup({"a": 1}, "a.b") is None


@pytest.mark.parametrize("body, word", [
    ("[criteria.a]\nmetric = 'x'\ncomparison = '=>'\nthreshold = 1\n", "comparison"),
    ("[criteria.a]\nmetric = 'x'\ncomparison = '>='\n", "threshold"),
    ("[criteria.a]\nmetric = 'x'\ncomparison = '>='\nthreshold = 1\nsection = 'rotor'\n", "section"),
    ("[uncertainty]\nmeter_accuracy = { value = 0.001 }\n[criteria.a]\nmetric='x'\n"
     "comparison='>='\nthreshold=1\n", "unit"),
    ("[meta]\nname = 'empty'\n", "no [criteria"),
])
def test_bad_criteria_files(tmp_path, body, word):
    with pytest.raises(InputError, match=word.replace("[", r"\[")):
        load_criteria(_write(tmp_path, body))


HOLM = """
[meta]
multiplicity = "holm"
[criteria.a]
metric = "p.a"
comparison = ">="
threshold = 0.05
family = "fit"
[criteria.b]
metric = "p.b"
comparison = ">="
threshold = 0.05
family = "fit"
[criteria.c]
metric = "p.c"
comparison = ">="
threshold = 0.05
family = "fit"
[criteria.d]
metric = "p.d"
comparison = ">="
threshold = 0.05
"""


def test_holm_family_adjusts_its_p_values_together(tmp_path):
    """Holm by hand. A p-value criterion passes when p >= 0.05 (no evidence against the model);
    in a Holm family it passes when its adjusted p-value does. Sorted p (0.01, 0.02, 0.04) give
    adjusted values running-max(3 p1, 2 p2, 1 p3) = (0.03, 0.04, 0.04): all below 0.05, all fail.
    Sorted (0.02, 0.03, 0.04) give (0.06, 0.06, 0.06): all pass, although each fails alone.
    The criterion outside the family is compared raw."""
    c = load_criteria(_write(tmp_path, HOLM))
    assert c.multiplicity == "holm"
    res = evaluate(c, {"p": {"a": 0.04, "b": 0.01, "c": 0.02, "d": 0.03}})
    adj = {o.id: o.adjusted for o in res.outcomes}
    assert adj["b"] == pytest.approx(0.03) and adj["c"] == pytest.approx(0.04)
    assert adj["a"] == pytest.approx(0.04) and adj["d"] is None
    assert res.outcomes[0].value == 0.04  # the raw value is kept
    assert [o.passed for o in res.outcomes] == [False, False, False, False]
    res = evaluate(c, {"p": {"a": 0.04, "b": 0.02, "c": 0.03, "d": 0.5}})
    assert {o.id: o.adjusted for o in res.outcomes if o.family} == {
        "a": pytest.approx(0.06), "b": pytest.approx(0.06), "c": pytest.approx(0.06)}
    assert res.verdict == "ACCEPT"
    # the same p-values without the family: each fails alone
    plain = load_criteria(_write(tmp_path, HOLM.replace('multiplicity = "holm"', "").replace(
        'family = "fit"\n', "")))
    assert evaluate(plain, {"p": {"a": 0.04, "b": 0.02, "c": 0.03, "d": 0.5}}).verdict == "REJECT"
    # one small p-value among large ones: Holm multiplies the smallest by the family size
    res = evaluate(c, {"p": {"a": 0.6, "b": 0.03, "c": 0.7, "d": 0.5}})
    assert next(o for o in res.outcomes if o.id == "b").adjusted == pytest.approx(0.09)
    assert res.verdict == "ACCEPT"
    res = evaluate(c, {"p": {"a": 0.6, "b": 0.01, "c": 0.7, "d": 0.5}})
    assert res.verdict == "REJECT"
    # a missing member is not evaluated (INCONCLUSIVE) and the rest adjust among themselves
    res = evaluate(c, {"p": {"a": 0.6, "b": None, "c": 0.04, "d": 0.5}})
    assert res.verdict == "INCONCLUSIVE"
    assert next(o for o in res.outcomes if o.id == "c").adjusted == pytest.approx(0.08)
    assert next(o for o in res.outcomes if o.id == "b").passed is None


def test_bonferroni_family(tmp_path):
    c = load_criteria(_write(tmp_path, HOLM.replace('"holm"', '"bonferroni"')))
    res = evaluate(c, {"p": {"a": 0.04, "b": 0.01, "c": 0.02, "d": 0.03}})
    adj = {o.id: o.adjusted for o in res.outcomes}
    assert adj == {"a": pytest.approx(0.12), "b": pytest.approx(0.03), "c": pytest.approx(0.06),
                   "d": None}


@pytest.mark.parametrize("old, new, word", [
    ('multiplicity = "holm"', 'multiplicity = "none"', "multiplicity is 'none'"),
    ('multiplicity = "holm"', 'multiplicity = "fdr"', "not one of"),
    ('threshold = 0.05\nfamily', 'threshold = 0.10\nfamily', "mixes thresholds"),
    ('comparison = ">="\nthreshold = 0.05\nfamily', 'comparison = "<="\nthreshold = 0.05\nfamily',
     "not p-value criteria"),
    ('family = "fit"', 'family = ""', "non-empty name"),
])
def test_bad_families(tmp_path, old, new, word):
    body = HOLM.replace(old, new, 1)
    assert body != HOLM
    with pytest.raises(InputError, match=word):
        load_criteria(_write(tmp_path, body))


def test_familywise_file_is_the_default_with_holm_families():
    """data/criteria/familywise.toml differs from the default only by the Holm families."""
    d, f = load_criteria(), load_criteria("familywise")
    assert f.multiplicity == "holm" and d.multiplicity == "none"
    strip = [dict(k.to_dict(), family=None) for k in f.criteria]
    assert strip == [k.to_dict() for k in d.criteria]
    assert {k.id for k in f.criteria if k.family == "fit"} == {
        "max_of_n", "min_of_n", "area_metric", "cramer_von_mises"}
    assert {k.id for k in f.criteria if k.family == "paper_fit"} == {
        "paper_max_of_n", "paper_min_of_n"}
    assert f.provenance() == d.provenance()


def test_default_criteria_file_is_complete():
    c = load_criteria()
    assert c.name == "default"
    ids = {k.id for k in c.for_section("like_with_like")}
    assert {"max_of_n", "min_of_n", "area_metric", "cramer_von_mises", "mean_error_bound",
            "band_coverage"} <= ids
    assert all(v.startswith(("assumed", "paper", "calibrated")) for v in c.provenance().values())


def test_validate_campaign_trend_and_pooling():
    rng = np.random.default_rng(4)
    conds = {}
    for t in (4.0, 6.0, 8.0):
        pred = 3 * t + rng.normal(0, 1, 2000)
        conds[t] = (3 * t + rng.normal(0, 1, 10), pred)
    cv = validate_campaign(conds, n_reference=500)
    assert cv.trend.ols_params["slope"] == pytest.approx(3.0, abs=0.3)
    assert cv.u_pooling.n == 30
    assert [row["predicted_mean"] for row in cv.trend.prediction] == pytest.approx(
        [np.mean(conds[t][1]) for t in (4.0, 6.0, 8.0)])
    one = validate_campaign({6.0: conds[6.0]}, n_reference=200)
    assert one.trend is None


def test_bad_inputs():
    with pytest.raises(InputError, match="NaN"):
        validate([1.0, np.nan, 3.0], _model(), **FAST)
    with pytest.raises(InputError, match="at least"):
        validate([1.0, 2.0], _model(), **FAST)


def test_a_pass_at_the_monte_carlo_floor_is_unresolved(tmp_path):
    """A p-value at its floor (the observation beyond every Monte Carlo sample) that passes says
    only that the samples were too few: the outcome is 'unresolved' and the verdict INCONCLUSIVE.
    The same value above its floor passes; a fail at the floor stands (more samples can only
    lower p). In a Holm family of three, a floor below 0.05/3 is needed to decide."""
    c = load_criteria(_write(tmp_path, HOLM))
    at_floor = {"p": {"a": 0.5, "b": 0.0198, "b_floor": 0.0198, "c": 0.7, "d": 0.5}}
    res = evaluate(c, at_floor)
    b = next(o for o in res.outcomes if o.id == "b")
    assert b.adjusted == pytest.approx(3 * 0.0198) and b.adjusted >= 0.05  # Holm passes it ...
    assert b.unresolved and b.passed is None and b.state == "unresolved"  # ... at its floor
    assert b.floor == 0.0198 and b.floor_needed == pytest.approx(0.05 / 3)
    assert res.verdict == "INCONCLUSIVE"
    assert b.to_dict()["state"] == "unresolved" and "floor below 0.01667" in res.summary()
    above = {"p": {**at_floor["p"], "b": 0.0199}}
    assert evaluate(c, above).verdict == "ACCEPT"
    low = {"p": {**at_floor["p"], "b": 0.01, "b_floor": 0.01}}  # 3 x 0.01 < 0.05: fails
    res = evaluate(c, low)
    assert res.verdict == "REJECT" and not any(o.unresolved for o in res.outcomes)
    # outside a family the threshold itself is the floor needed; a floor only matters for p-values
    # compared '>=' (a pass means "no evidence against the model")
    d = next(o for o in evaluate(c, {"p": {"a": .5, "b": .5, "c": .5, "d": .06, "d_floor": .06}})
             .outcomes if o.id == "d")
    assert d.unresolved and d.floor_needed == 0.05
    le = load_criteria(_write(tmp_path, "[criteria.e]\nmetric = 'e'\ncomparison = '<='\n"
                                        "threshold = 0.2\n"))
    assert evaluate(le, {"e": 0.1, "e_floor": 0.1}).verdict == "ACCEPT"


def test_too_few_monte_carlo_samples_leave_the_maximum_unresolved():
    """End to end: a measured maximum beyond all of 100 samples has p = 2n/(m + n) = 1/3 at
    n = 20 (it would pass 0.05), which m = 100 cannot push lower: unresolved, INCONCLUSIVE. With
    m = 2000 the same data give p = 0.0198 and REJECT."""
    y = _model(m=2000, seed=4)
    x = np.quantile(y, (np.arange(20) + 0.5) / 20)
    x[-1] = y.max() + 5.0
    small = validate(x, y[:100], seed=1, **FAST)
    o = next(o for o in small.criteria.outcomes if o.id == "max_of_n")
    assert o.value == pytest.approx(40 / 120) and o.floor == pytest.approx(40 / 120)
    assert o.unresolved and small.verdict == "INCONCLUSIVE", small.criteria.summary()
    big = validate(x, y, seed=1, **FAST)
    o = next(o for o in big.criteria.outcomes if o.id == "max_of_n")
    assert o.value == pytest.approx(40 / 2020) and o.passed is False and big.verdict == "REJECT"
    # the other Monte Carlo p-values say their floors too: 1/(1 + references), 1/(1 + resamples)
    d = big.to_dict()
    assert d["area"]["p_value_floor"] == pytest.approx(1 / (1 + FAST["n_reference"]))
    assert d["tests"]["ad"]["p_value_floor"] == pytest.approx(1 / (1 + FAST["n_resamples"]))
    assert d["tests"]["cvm"]["p_value_floor"] == pytest.approx(1 / (1 + FAST["n_resamples"]))
    assert d["tests"]["ks"]["p_value_floor"] is None  # a formula's p-value has none
    assert d["u_pooling"]["area_p_value_floor"] == pytest.approx(1 / (1 + FAST["n_reference"]))


def test_to_frame_is_the_dict_one_row_per_scalar():
    """ValidationResult.to_frame(): one row per scalar of to_dict(), by dotted name (lists of
    scalars kept whole), NaN as None; a notebook can filter it by name."""
    y = _model()
    x = np.quantile(y, (np.arange(20) + 0.5) / 20)
    r = validate(x, y, seed=1, **FAST)
    d, frame = r.to_dict(), r.to_frame()
    assert frame.index.name == "name" and frame.index.is_unique
    assert frame.loc["order_statistics.maximum.p_two_sided", "value"] == \
        d["order_statistics"]["maximum"]["p_two_sided"]
    assert frame.loc["criteria.verdict", "value"] == r.verdict
    assert frame.loc["band", "value"] == list(r.band)

    def leaves(v):
        return sum(leaves(w) for w in v.values()) if isinstance(v, dict) else 1
    assert len(frame) == leaves(d)


BOUND = """
[criteria.bound]
metric = "v.largest"
fail_metric = "v.least"
comparison = "<="
threshold = 0.2
"""


def test_a_bound_whose_interval_reaches_both_sides_of_it_is_unresolved(tmp_path):
    """With a fail_metric (the interval's other end) a bound fails only where the whole
    interval misses it and is unresolved (INCONCLUSIVE) where it reaches both sides: ISO
    14253-1's rule. Before, a right model's mean_error_bound failed whenever E ± k u_val
    reached past 20 % (92-94 % of comparisons at n = 3), so its REJECT said the model was
    wrong where the data showed nothing either way. The pass condition is unchanged."""
    c = load_criteria(_write(tmp_path, BOUND))
    assert evaluate(c, {"v": {"largest": 0.15, "least": 0.0}}).verdict == "ACCEPT"
    res = evaluate(c, {"v": {"largest": 0.35, "least": 0.05}})
    o = res.outcomes[0]
    assert res.verdict == "INCONCLUSIVE"
    assert (o.state, o.unresolved_by, o.fail_value, o.passed) == (
        "unresolved", "uncertainty", 0.05, None)
    assert "reaches both sides" in res.summary()
    res = evaluate(c, {"v": {"largest": 0.5, "least": 0.25}})
    assert res.verdict == "REJECT" and res.outcomes[0].passed is False
    # the other end missing where it is needed: not evaluated, never a silent fail or pass
    res = evaluate(c, {"v": {"largest": 0.5}})
    assert res.verdict == "INCONCLUSIVE" and res.outcomes[0].state == "not evaluated"
    assert evaluate(c, {"v": {"largest": 0.1}}).verdict == "ACCEPT"
    # without a fail_metric a miss fails, as before
    strict = load_criteria(_write(tmp_path, BOUND.replace('fail_metric = "v.least"\n', "")))
    assert evaluate(strict, {"v": {"largest": 0.35, "least": 0.05}}).verdict == "REJECT"


@pytest.mark.parametrize("old, new", [
    ('threshold = 0.2', 'threshold = true'),
    ('comparison = "<="', 'comparison = "=="'),
    ('fail_metric = "v.least"', 'fail_metric = ""'),
    ('threshold = 0.2', 'threshold = 0.2\nfamily = "f"'),
])
def test_bad_fail_metrics(tmp_path, old, new):
    body = ("[meta]\nmultiplicity = 'holm'\n" if "family" in new else "") + BOUND.replace(old, new)
    with pytest.raises(InputError, match="fail_metric"):
        load_criteria(_write(tmp_path, body))


def test_the_default_mean_error_bound_fails_a_right_model_only_where_its_interval_misses_20_pct():
    """The bundled criteria's mean_error_bound on a right model (the paper's band's amplitude
    shape, tests/test_validation_levels.py) with 3 trials: before, it failed 92-94 % of
    comparisons (docs/validation.md Sec. 10a); now it fails only where the whole interval
    E ± k u_val lies beyond 20 % of D, which a right model's reaches only when it also misses
    zero (at most the interval's 9-11 % at n = 3, here measured 0.3 %); mostly it is
    unresolved. A model 40 % low with 10 trials is still shown beyond (85 % measured)."""
    from test_validation_levels import amplitudes, level_bound

    from toolkit.validation.vv20 import vv20

    c = load_criteria()
    crit = next(k for k in c.criteria if k.id == "mean_error_bound")
    only = type(c)((crit,), c.params, c.path, c.sha256, c.name)
    rng = np.random.default_rng(8)
    reps = 400
    states = [evaluate(only, {"vv20": vv20(amplitudes(rng, 3), amplitudes(rng, 2000)).to_dict()}
                       ).outcomes[0].state for _ in range(reps)]
    assert states.count("FAIL") / reps <= level_bound(reps, 0.0455)
    assert states.count("unresolved") / reps > 0.8  # not shown within 20 %, nor beyond
    low = [evaluate(only, {"vv20": vv20(amplitudes(rng, 10), 0.6 * amplitudes(rng, 2000))
                           .to_dict()}).outcomes[0].state for _ in range(100)]
    assert low.count("FAIL") >= 70


@pytest.mark.parametrize("path, words", [
    ("vv20.relative_error_leest", "did you mean 'vv20.relative_error_least'"),
    ("vv20.contains_zero", "not a number"),
])
def test_a_misspelled_fail_metric_is_an_error_before_any_work(tmp_path, path, words):
    """A fail_metric naming no number of the result would leave the bound 'not evaluated'
    (INCONCLUSIVE) whenever it is needed, after the whole Monte Carlo: checked with the
    metrics, before any work."""
    from toolkit.validation.assessment import check_metric_paths

    body = BOUND.replace("v.largest", "vv20.relative_error_bound").replace("v.least", path)
    with pytest.raises(InputError, match=f"fail_metric '{path}': .*{words}"):
        check_metric_paths(load_criteria(_write(tmp_path, body)))
    check_metric_paths(load_criteria())  # the bundled files' fail_metric names a number
    check_metric_paths(load_criteria("familywise"))
