"""The validation and report side as an analyst meets it with inputs nobody planned for: a campaign
whose torques each have too few trials, criteria files with mistakes, degenerate measurements,
the same run given twice, interrupted writes. Each test pins a bug that once gave a traceback, a
silently wrong number or a misleading verdict."""

from __future__ import annotations

import json
import re
import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from test_cli_report import _one_error_line  # tests/ is on sys.path, as for test_mcap
from toolkit.cli import main
from toolkit.errors import InputError
from toolkit.resources import bundled
from toolkit.validation.results import plain

PAPER = Path(bundled("bench", "paper-20"))
MULTI = Path(bundled("bench", "multi-torque"))


@pytest.fixture(scope="module")
def lists(tmp_path_factory):
    """Measured (20) and predicted (500) amplitudes as the JSON lists validate reads."""
    d = tmp_path_factory.mktemp("lists")
    rng = np.random.default_rng(1)
    (d / "m.json").write_text(json.dumps(rng.normal(20, 3, 20).tolist()), encoding="utf-8")
    (d / "p.json").write_text(json.dumps(rng.normal(20, 3, 500).tolist()), encoding="utf-8")
    return d


def test_no_torque_with_three_trials_is_a_one_line_error(tmp_path, capsys):
    """Two runs of the multi-torque campaign: 4 engagements, 2 at 3 N·m and 2 at 4.5 N·m. Each
    torque is validated on its own trials, so none can be; this was an IndexError traceback
    (and, had it got further, a paper-comparison verdict ACCEPT over no comparison at all)."""
    rc = main(["validate", str(MULTI / "run-000.csv"), str(MULTI / "run-002.csv"),
               "--n-mc", "10"])
    assert rc == 2
    _one_error_line(capsys.readouterr().err, "no engaging torque has 3 or more",
                    "2 at 3 N·m", "2 at 4.5 N·m")


# ---------------------------------------------------------------------------- criteria files
DEFAULT_TEXT = Path(bundled("criteria", "default.toml")).read_text(encoding="utf-8")


def _criteria_variant(tmp_path, old: str, new: str) -> Path:
    assert old in DEFAULT_TEXT
    p = tmp_path / "mine.toml"
    p.write_text(DEFAULT_TEXT.replace(old, new, 1), encoding="utf-8")
    return p


@pytest.mark.parametrize("old, new, words", [
    # a misspelled input was ignored and its default used without a word
    ("meter_accuracy =", "meter_acuracy =", ["unknown key 'uncertainty.meter_acuracy'"]),
    ('[meta]\nname = "default"', '[meta]\nname = "default"\nmultiplicty = "holm"',
     ["unknown key 'meta.multiplicty'"]),
    ("[power]\n", "[powr]\n", ["unknown table or key 'powr."]),
    # 'required = "no"' read as required (bool of a non-empty string)
    ("required = false", 'required = "no"', ["'kolmogorov_smirnov' required", "true or false"]),
    # a negative coverage factor turned the V&V 20 interval inside out: [0.65, -1.14]
    ("coverage_k = { value = 2.0", "coverage_k = { value = -2.0", ["coverage_k = -2", "> 0"]),
    ("damping_ratio = { value = 0.064", "damping_ratio = { value = 1.5",
     ["damping_ratio = 1.5", "[0, 1)"]),
    ("u_num_rel = { value = 0.001", "u_num_rel = { value = -0.001", ["u_num_rel", ">= 0"]),
    # a 5 (%) threshold for a p-value failed every criterion; 0 passes every one
    ("threshold = 0.05", "threshold = 5", ["'max_of_n' threshold 5", "(0, 1)"]),
    ("threshold = 0.05", "threshold = 0", ["'max_of_n' threshold 0", "(0, 1)"]),
    ("threshold = 0.95", "threshold = 95", ["'band_coverage' threshold 95", "[0, 1]"]),
    ("threshold = 0.05", "threshold = nan", ["'max_of_n' threshold must be a finite number"]),
    # 'p <= 0.05' passed exactly the models the test rejects: the verdict inverted
    ('comparison = ">="\nthreshold = 0.05\nsection = "like_with_like"\nrequired = true\n'
     'description = "the measured maximum', 'comparison = "<="\nthreshold = 0.05\n'
     'section = "like_with_like"\nrequired = true\ndescription = "the measured maximum',
     ["'max_of_n' passes when", "comparison = '>='"]),
    # multiplicity = "holm" without a family adjusted nothing, silently
    ('[meta]\nname = "default"', '[meta]\nname = "default"\nmultiplicity = "holm"',
     ["multiplicity is 'holm' but no criterion has a family"]),
    # a power target that is not a number was a ValueError traceback
    ("target = 0.8", 'target = "high"', ["power.target = 'high'", "(0, 1)"]),
    ("scale = { value = 0.10", "scale = { value = 10", ["power.scale = 10"]),
])
def test_criteria_file_mistakes_are_named_at_load(lists, tmp_path, capsys, old, new, words):
    p = _criteria_variant(tmp_path, old, new)
    rc = main(["validate", "--measured", str(lists / "m.json"), "--predicted",
               str(lists / "p.json"), "--criteria", str(p)])
    assert rc == 2
    _one_error_line(capsys.readouterr().err, str(p), *words)


def test_a_misspelled_metric_is_an_error_before_any_work(tmp_path, capsys, monkeypatch):
    """'area.pvalue' was looked up, found missing, and the criterion 'not evaluated': the verdict
    INCONCLUSIVE, after the whole Monte Carlo. Now the file is checked against the result
    classes' fields when the report starts, and the error says what was meant."""
    p = _criteria_variant(tmp_path, 'metric = "area.p_value"', 'metric = "area.pvalue"')
    import toolkit.engagement

    def no_model(*a, **k):
        raise AssertionError("the model ran before the criteria were checked")

    monkeypatch.setattr(toolkit.engagement, "montecarlo", no_model)
    rc = main(["report", *(str(PAPER / f"run-00{i}.csv") for i in range(3)), "--criteria",
               str(p), "--out", str(tmp_path / "out")])
    assert rc == 2
    _one_error_line(capsys.readouterr().err, str(p), "'area_metric'", "no 'pvalue' in area",
                    "did you mean 'area.p_value'")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("metric, problem", [
    ("order_statistics.max.p_two_sided", "did you mean 'order_statistics.maximum'"),
    ("band.ci.upper", "index it by position"),
    ("vv20.E.value", "single value"),
    ("tests.ks", "group of values"),
])
def test_metric_paths_are_checked_against_the_results(metric, problem):
    from toolkit.validation.assessment import metric_path_problem

    assert problem in metric_path_problem(metric)


def test_every_bundled_criterion_names_a_value_that_validate_computes():
    """The check accepts what is there: each bundled metric, looked up in a real result, is a
    number or a boolean (so the check cannot pass a path that evaluates to nothing)."""
    from toolkit.criteria import load_criteria, lookup
    from toolkit.validation import validate
    from toolkit.validation.assessment import metric_path_problem

    rng = np.random.default_rng(3)
    r = validate(rng.normal(20, 3, 12), rng.normal(20, 3, 300), power=False, n_reference=50,
                 n_resamples=19, n_bootstrap=99).metrics()
    for name in ("default", "familywise"):
        for c in load_criteria(name).criteria:
            assert metric_path_problem(c.metric) is None, c.metric
            assert isinstance(lookup(r, c.metric), (bool, int, float)), c.metric


def test_a_transient_frequency_beyond_nyquist_names_the_criteria_file(lists, tmp_path, capsys):
    p = _criteria_variant(tmp_path, "frequency_max = { value = 50.0",
                          "frequency_max = { value = 600.0")
    rc = main(["validate", "--measured", str(lists / "m.json"), "--predicted",
               str(lists / "p.json"), "--criteria", str(p)])
    assert rc == 2
    _one_error_line(capsys.readouterr().err, str(p), "frequency_max 600 Hz",
                    "half the sample rate")


def test_a_campaign_sampled_below_twice_the_default_frequency_range_says_so():
    """Without uncertainty.frequency_max the default range (10-50 Hz) was not checked against
    the sample rate: a campaign at 80 Hz reached vv20's 'frequency 50.0 Hz must be in (0,
    fs/2)', naming neither the file nor the default. A stated one below fs/2 passes."""
    from toolkit.criteria import load_criteria
    from toolkit.validation.assessment import measurement_uncertainty

    with pytest.raises(InputError, match=r"the default transient frequency range's top, 50 Hz "
                                         r"\(state uncertainty.frequency_max"):
        measurement_uncertainty(None, fs=80.0)
    crit = load_criteria(None)  # the bundled file states 50 Hz
    with pytest.raises(InputError, match=r"default.toml: uncertainty.frequency_max 50 Hz"):
        measurement_uncertainty(crit, fs=80.0)
    assert measurement_uncertainty(None, fs=1000.0).frequency_range[1] == 50.0


# ---------------------------------------------------------------------------- degenerate data
def test_trials_that_all_read_the_same_have_a_point_bootstrap_interval():
    """Twenty identical amplitudes: BCa divides 0 by 0, scipy warned and returned NaN, and the
    report read 'bootstrap [-, -]; predicted ... (OUTSIDE)'. Every resample's mean and median is
    the one value, so the interval is that point, exactly."""
    from toolkit.validation.twosample import bootstrap_intervals

    y = np.random.default_rng(0).normal(20.0, 3.0, 400)
    for value in (20.0, float(np.median(y))):
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # no scipy warning reaches the user
            got = bootstrap_intervals([value] * 20, y, n_resamples=199)
        for name, b in got.items():
            assert b.ci == (value, value)
            assert b.predicted_inside == (b.predicted == value)
            assert "same value" in b.method


def test_a_median_with_many_ties_gets_the_percentile_interval_not_nan():
    """19 trials at 5 N·m and one at 7: the jackknife medians are all 5, BCa is undefined (NaN,
    'OUTSIDE'). The percentile interval of the resampled medians is [5, 5], which every
    resample median lies in unless it draws 7 at least 10 times."""
    from toolkit.validation.twosample import bootstrap_intervals

    x = [5.0] * 19 + [7.0]
    y = np.random.default_rng(0).normal(5.0, 1.0, 400)
    b = bootstrap_intervals(x, y, n_resamples=999)["median"]
    assert b.ci == (5.0, 5.0) and b.method.startswith("percentile")
    assert bootstrap_intervals(x, y, n_resamples=999)["mean"].method == "BCa"


def test_the_percentile_fallback_reads_the_bca_resamples_and_draws_no_more(monkeypatch):
    """Where BCa is undefined the percentile interval is read off the resamples BCa drew (it once
    resampled all over again, doubling the work). Same seed, same numbers: the interval equals
    scipy's percentile interval of a fresh run from that seed. The middle three of the eleven
    tie, so every jackknife median is 5 but the resampled medians spread."""
    from scipy import stats

    from toolkit.validation.twosample import bootstrap_intervals

    x = np.array([1.3, 2.1, 3.7, 4.2, 5.0, 5.0, 5.0, 6.4, 7.9, 8.1, 9.6])
    y = np.random.default_rng(0).normal(5.0, 1.0, 400)
    drawn = []
    real_bootstrap = stats.bootstrap

    def counting_bootstrap(*args, **kwargs):
        drawn.append(kwargs["n_resamples"])
        return real_bootstrap(*args, **kwargs)

    for seed, level in ((0, 0.95), (7, 0.8)):
        fresh = real_bootstrap((x,), np.median, method="percentile", n_resamples=999,
                               confidence_level=level, vectorized=True,
                               rng=np.random.default_rng(seed)).confidence_interval
        drawn.clear()
        with monkeypatch.context() as m:
            m.setattr(stats, "bootstrap", counting_bootstrap)
            b = bootstrap_intervals(x, y, level=level, n_resamples=999, seed=seed)["median"]
        assert b.method.startswith("percentile")
        assert b.ci == (float(fresh.low), float(fresh.high)) and b.ci[0] < b.ci[1]
        assert sum(drawn) == 2 * 999  # the mean's BCa and the median's, nothing more


# ---------------------------------------------------------------------------- campaign inputs
@pytest.mark.parametrize("given, words", [
    (["run-000.csv", "run-000.mcap", "run-001.csv"], ["run-000.csv and", "run-000.mcap",
                                                      "one run in two formats"]),
    (["run-000.csv", "REL/run-000.csv", "run-001.csv"], ["the same file"]),
    ([".", "run-003.csv"], ["run-003.csv: given twice"]),
])
def test_one_run_given_twice_is_an_error_not_a_doubled_campaign(capsys, given, words):
    """The CSV and the MCAP copy of one run (or one file by two paths, or a file and its folder)
    were read as separate recordings: each engagement counted twice, n and every p-value those
    of a campaign that never ran."""
    args = [os.path.relpath(PAPER / g[4:]) if g.startswith("REL/") else
            str(PAPER if g == "." else PAPER / g) for g in given]
    rc = main(["validate", *args, "--n-mc", "10"])
    assert rc == 2
    _one_error_line(capsys.readouterr().err, *words, "count twice")


# ---------------------------------------------------------------------------- writing the report
def _tiny_report():
    from toolkit.report import Report

    return Report({"verdict": "ACCEPT"}, {"cdf": "<svg></svg>"})


def test_a_failure_while_writing_leaves_no_half_report(tmp_path, monkeypatch):
    """report.html was written before results.json was even made: a failure there left a
    report.html without its results, and the next run refused to overwrite it. Every text is
    now made first and each file replaced whole, so an earlier report survives intact."""
    import toolkit.report
    import toolkit.text_format

    out = tmp_path / "rep"
    out.mkdir()
    for name in ("report.html", "results.json", "report.md"):
        (out / name).write_text(f"old {name}", encoding="utf-8")
    monkeypatch.setattr(toolkit.report, "render", lambda report, kind="html": f"new {kind}")

    def broken(obj):
        raise ValueError("results not serialisable")

    monkeypatch.setattr(toolkit.text_format, "dumps", broken)
    with pytest.raises(ValueError):
        toolkit.report.write_report(_tiny_report(), out, force=True)
    for name in ("report.html", "results.json", "report.md"):
        assert (out / name).read_text(encoding="utf-8") == f"old {name}"
    assert sorted(p.name for p in out.iterdir()) == ["report.html", "report.md", "results.json"]


def test_an_out_folder_under_a_file_fails_before_any_work(tmp_path, capsys, monkeypatch):
    """--out f/sub with f a file: the check looked at f/sub only (it does not exist), so the
    whole chain ran and mkdir then failed."""
    import toolkit.report

    f = tmp_path / "f"
    f.write_text("x")

    def no_work(*a, **k):
        raise AssertionError("the report was built before --out was checked")

    monkeypatch.setattr(toolkit.report, "build_report", no_work)
    rc = main(["report", str(PAPER / "run-000.csv"), "--out", str(f / "sub")])
    assert rc == 2
    _one_error_line(capsys.readouterr().err, str(f), "Not a directory", "would lie in it")


def _cut(src: Path, dst: Path, t_end: float) -> Path:
    """``src`` ended at ``t_end`` s: a record that stops inside the engagement's window."""
    lines = src.read_text(encoding="utf-8").splitlines()
    keep = [ln for i, ln in enumerate(lines) if i == 0 or float(ln.split(",")[0]) < t_end]
    dst.write_text("\n".join(keep) + "\n", encoding="utf-8")
    return dst


def test_an_event_without_an_amplitude_is_left_out_and_said_why(tmp_path, capsys):
    """A record ending 45 ms after the onset has no post-event level, so no overshoot amplitude
    (NaN). Kept by --keep-flagged it stopped the validation with 'measured amplitudes: 1 of 4
    values are NaN', naming no file or event; the other error listed every flag checked
    ('excluded as clipped, dropout, truncated, merged_suspect'), not the reason found."""
    cut = _cut(PAPER / "run-000.csv", tmp_path / "cut-000.csv", 2.66)
    others = [str(PAPER / f"run-00{i}.csv") for i in (1, 2, 3)]
    rc = main(["validate", str(cut), *others, "--n-mc", "10", "--definition", "overshoot",
               "--keep-flagged", "--json"])
    assert rc == 0
    r = json.loads(capsys.readouterr().out)
    assert r["n_events"] == 3
    assert [(e["file"], e["reason"]) for e in r["excluded_events"]] == [
        ("cut-000.csv", "no overshoot amplitude")]
    rc = main(["validate", str(cut), *others[:2], "--n-mc", "10", "--definition", "overshoot"])
    assert rc == 2
    _one_error_line(capsys.readouterr().err, "1 more left out: 1 truncated",
                    "--keep-flagged keeps flagged events")


def test_each_engagement_counts_at_one_engaging_torque(tmp_path, capsys):
    """Torques 6 and 6.00005 N·m are two levels, but np.isclose (tolerance 6e-5 N·m here) put
    all four trials into both: each validation used a trial of the other torque."""
    import shutil

    for i in range(4):
        shutil.copy(PAPER / f"run-00{i}.csv", tmp_path)
    torques = [6.0, 6.0, 6.0, 6.00005]
    (tmp_path / "manifest.json").write_text(json.dumps({"engagements": [
        {"file": f"run-00{i}.csv", "m_in_set": t} for i, t in enumerate(torques)]}),
        encoding="utf-8")
    rc = main(["validate", str(tmp_path), "--n-mc", "10", "--json"])
    assert rc == 0
    r = json.loads(capsys.readouterr().out)
    assert [(c["m_in"], c["n"]) for c in r["conditions"]] == [(6.0, 3), (6.00005, 1)]
    assert r["campaign"]["u_pooling"]["n"] == 4


@pytest.mark.filterwarnings("ignore:invalid value encountered in sqrt")  # the trend's, not tested
def test_u_pooling_keeps_torques_that_print_alike():
    """validate_campaign labelled each torque by ':g' (6 digits): 6 and 6.0000001 N·m were both
    '6', the dict kept the second, and the pool silently lost the first torque's trials."""
    from toolkit.validation import validate_campaign

    rng = np.random.default_rng(2)
    y = rng.normal(20.0, 3.0, 200)
    got = validate_campaign({6.0: (rng.normal(20, 3, 5), y), 6.0000001: (rng.normal(20, 3, 4), y)},
                            n_reference=50)
    assert got.u_pooling.n == 9 and len(set(got.conditions)) == 2


# ---------------------------------------------------------------------------- validate's lists
def test_amplitude_lists_in_a_stated_unit_and_without_a_header(lists, tmp_path, capsys):
    """'amplitude [kN·m]' was not the 'amplitude' column, and as the only column its values were
    read as N·m (1000x too small); a one-column CSV without a header lost its first amplitude
    to the header row (19 trials of 20)."""
    x = np.asarray(json.loads((lists / "m.json").read_text(encoding="utf-8")))
    files = {"kNm.csv": "amplitude [kN·m]\n" + "".join(f"{v / 1000:.9f}\n" for v in x),
             "two.csv": "event,amplitude [kN·m]\n" + "".join(f"{i},{v / 1000:.9f}\n"
                                                            for i, v in enumerate(x)),
             "bare.csv": "".join(f"{v:.6f}\n" for v in x)}
    for name, text in files.items():
        (tmp_path / name).write_text(text, encoding="utf-8")
        rc = main(["validate", "--measured", str(tmp_path / name), "--predicted",
                   str(lists / "p.json"), "--json"])
        assert rc == 0
        r = json.loads(capsys.readouterr().out)
        assert r["n"] == x.size, name
        assert r["measured"]["mean"] == pytest.approx(x.mean(), rel=1e-6), name
    (tmp_path / "rpm.csv").write_text("amplitude [rpm]\n1\n2\n3\n", encoding="utf-8")
    rc = main(["validate", "--measured", str(tmp_path / "rpm.csv"), "--predicted",
               str(lists / "p.json")])
    assert rc == 2
    _one_error_line(capsys.readouterr().err, "rpm.csv", "not a unit of torque")


def test_synth_never_leaves_a_half_written_manifest(tmp_path, monkeypatch):
    """The manifest (the campaign's labels) was written in place: a write failing part-way
    (disk full) left half a JSON file where the previous labels were."""
    from toolkit.synth import simulate_campaign

    out = tmp_path / "camp"
    simulate_campaign(out, trials=1)
    before = (out / "manifest.json").read_text(encoding="utf-8")
    real = Path.write_text

    def disk_full(self, text, *a, **k):
        if self.name.endswith(".json") or ".json." in self.name:
            real(self, text[:100], *a, **k)
            raise OSError(28, "No space left on device")
        return real(self, text, *a, **k)

    monkeypatch.setattr(Path, "write_text", disk_full)
    with pytest.raises(OSError):
        simulate_campaign(out, trials=1, seed=5, force=True)
    assert (out / "manifest.json").read_text(encoding="utf-8") == before
    assert json.loads(before)["engagements"]


# ---------------------------------------------------------------------------- large campaigns
def _resampling_metrics(x, y):
    from toolkit.validation.areametric import area_validation
    from toolkit.validation.campaign import u_pooling
    from toolkit.validation.twosample import bootstrap_intervals, two_sample_tests

    return [lambda: area_validation(x, y, n_sim=2000), lambda: u_pooling({"a": (x, y)}, n_sim=2000),
            lambda: bootstrap_intervals(x, y, n_resamples=9999), lambda: two_sample_tests(x, y)]


def test_resampling_memory_is_bounded_for_thousands_of_trials():
    """At 3000 trials the area metric's reference, the u-pooling's, the bootstrap and the AD
    permutation test each made one (resamples x n) block and its temporaries at once: 170, 275,
    460 and 150 MB traced (about 2.5 GB for the whole validation at 10 000 trials). They now
    work in blocks of bounded size."""
    import tracemalloc

    rng = np.random.default_rng(0)
    for run in _resampling_metrics(rng.normal(20, 3, 3000), rng.normal(20, 3, 2000)):
        tracemalloc.start()
        try:
            run()
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        assert peak < 128 * 2**20, f"{peak / 2**20:.0f} MB"


def test_the_blocks_change_no_number(monkeypatch):
    """Blocks of rows of the same draws (and scipy's batches of the same resamples): every
    number equals the one-block computation's."""
    import toolkit.validation.areametric as areametric
    import toolkit.validation.campaign as campaign
    import toolkit.validation.twosample as twosample

    rng = np.random.default_rng(4)
    # odd sizes: a stream of Generator.integers drawn in odd-sized blocks shifts by half a word
    x, y = rng.normal(20, 3, 301), rng.normal(20, 3, 499)
    runs = {}
    for size in (1 << 14, 1 << 40):  # many blocks, one block
        for module in (areametric, campaign, twosample):
            monkeypatch.setattr(module, "ROW_BLOCK_ELEMENTS", size)
        runs[size] = [run() for run in _resampling_metrics(x, y)]
    small, whole = runs.values()
    assert [plain(a) for a in small] == [plain(b) for b in whole]


@pytest.mark.parametrize("value", ["-6", "nan", "inf"])
def test_an_engaging_torque_that_is_not_positive_is_named(capsys, value):
    """--m-in -6 or inf ended in 'omega_r must be finite, got nan' from deep in the model;
    --m-in nan in 'no engaging torque has 3 or more (0 at nan N·m, ...)'."""
    rc = main(["validate", *(str(PAPER / f"run-00{i}.csv") for i in range(3)), "--n-mc", "10",
               f"--m-in={value}"])
    assert rc == 2
    _one_error_line(capsys.readouterr().err, f"--m-in {value}", "positive number")


def test_a_manifest_torque_that_is_not_positive_names_the_event(tmp_path, capsys):
    import shutil

    for i in range(3):
        shutil.copy(PAPER / f"run-00{i}.csv", tmp_path)
    (tmp_path / "manifest.json").write_text(json.dumps({"engagements": [
        {"file": f"run-00{i}.csv", "m_in_set": t} for i, t in enumerate([6.0, -6.0, 6.0])]}),
        encoding="utf-8")
    rc = main(["validate", str(tmp_path), "--n-mc", "10"])
    assert rc == 2
    _one_error_line(capsys.readouterr().err, "run-001.csv, engagement 0", "-6 N·m",
                    "manifest.json", "positive number")


def test_a_section_without_required_criteria_says_why_it_is_inconclusive(lists, tmp_path,
                                                                         capsys):
    """A file whose criteria are all for the paper's comparison (or all advisory) gave
    'like_with_like: INCONCLUSIVE' and an empty table: nothing said that no criterion could
    decide."""
    p = tmp_path / "paper-only.toml"
    p.write_text('[criteria.a]\nmetric = "area.p_value"\ncomparison = ">="\nthreshold = 0.05\n'
                 'section = "paper"\n', encoding="utf-8")
    rc = main(["validate", "--measured", str(lists / "m.json"), "--predicted",
               str(lists / "p.json"), "--criteria", str(p)])
    assert rc == 0
    out = capsys.readouterr().out
    assert "INCONCLUSIVE" in out and "no required criterion applies" in out
    rc = main(["validate", "--measured", str(lists / "m.json"), "--predicted",
               str(lists / "p.json"), "--criteria", str(p), "--json"])
    assert json.loads(capsys.readouterr().out)["criteria"]["undecidable"] is True


def test_the_power_figure_draws_the_target_the_criteria_ask_for():
    """The dotted target line was drawn at 0.8 whatever [power] target said, beside curves and
    'trials for power 0.9' computed for 0.9."""
    from toolkit.plots import power_figure
    from toolkit.validation.power import Alternative, power_analysis

    y = np.random.default_rng(0).normal(20, 3, 300)
    res = power_analysis(y, Alternative("shift", 1.0), n_current=20, target=0.9,
                         n_grid=(10, 20), n_sim=50)
    fig = power_figure([res], n_current=20)
    flat = [ln for ln in fig.axes[0].lines if len(set(ln.get_ydata())) == 1
            and len(set(ln.get_xdata())) == 2 and list(ln.get_xdata()) == [0, 1]]
    assert [ln.get_ydata()[0] for ln in flat] == [0.9]


@pytest.mark.parametrize("metric, threshold, words", [
    ("vv20.relative_error_bound", "true", "it is a number"),
    ("vv20.contains_zero", "0.5", "it is true or false"),
    ("verdict", "1", "it is text"),
])
def test_a_threshold_of_another_kind_than_its_metric_is_an_error(lists, tmp_path, capsys,
                                                                 metric, threshold, words):
    """A number compared with 'true' (or a yes/no with a number) was never evaluated: the
    criterion 'not evaluated', the verdict INCONCLUSIVE, and no word why."""
    p = tmp_path / "kinds.toml"
    p.write_text(f'[criteria.a]\nmetric = "{metric}"\ncomparison = "=="\n'
                 f"threshold = {threshold}\n", encoding="utf-8")
    rc = main(["validate", "--measured", str(lists / "m.json"), "--predicted",
               str(lists / "p.json"), "--criteria", str(p)])
    assert rc == 2
    _one_error_line(capsys.readouterr().err, str(p), "'a'", words)


def test_a_yes_no_criterion_against_true_is_evaluated(lists, tmp_path, capsys):
    p = tmp_path / "zero.toml"
    p.write_text('[criteria.a]\nmetric = "vv20.contains_zero"\ncomparison = "=="\n'
                 "threshold = true\n", encoding="utf-8")
    rc = main(["validate", "--measured", str(lists / "m.json"), "--predicted",
               str(lists / "p.json"), "--criteria", str(p), "--json"])
    assert rc == 0
    r = json.loads(capsys.readouterr().out)
    assert r["criteria"]["outcomes"][0]["passed"] is r["vv20"]["contains_zero"]


# ---------------------------------------------------------------------------- report vs JSON
@pytest.fixture(scope="module")
def small_report():
    from toolkit.report import build_report

    return build_report([PAPER / f"run-00{i}.csv" for i in range(5)], n_mc=40, seed=3,
                        band_points=15, command="pytest",
                        validate_options={"n_reference": 200, "n_resamples": 99,
                                          "n_bootstrap": 499, "n_power_sim": 50,
                                          "power_grid": (5, 10)})


def test_the_report_prints_the_numbers_of_its_results(small_report):
    """Every criterion row, extreme row and area row of report.md and report.html shows the
    value results.json holds for it (formatted as the report formats numbers), and no cell
    shows nan or None."""
    import html as html_lib

    from toolkit.report import _num, render

    r = small_report.results
    md, page = render(small_report, "md"), html_lib.unescape(render(small_report, "html"))
    for sec in ("like_with_like", "paper"):
        v = r["conditions"][0][sec]
        for o in v["criteria"]["outcomes"]:
            rows = [ln for ln in md.splitlines() if ln.startswith(f"| {o['id']} |")]
            assert len(rows) == 1, o["id"]
            cells = [c.strip() for c in rows[0].split("|")[1:-1]]
            assert cells[2].split(" ")[0] == _num(o["value"]) and o["state"] in cells[4]
            assert f"<td>{o['id']}</td><td><code>{o['metric']}</code></td><td>" \
                   f"{_num(o['value'])}" in page
        for key in ("maximum", "minimum"):
            e, dev = v["order_statistics"][key], v["deviations"][key]
            want = (f"| {key} | {_num(dev['measured'])} | {_num(dev['theory'])} | "
                    f"{dev['relative_to_theory']:+.2f}% | {dev['relative_to_measured']:+.2f}% | "
                    f"{_num(e['expected'])} | [{_num(e['interval'][0])}, "
                    f"{_num(e['interval'][1])}] | {_num(e['p_two_sided'], 3)}")
            assert want in md, want
        a = v["area"]
        assert (f"| area metric d | {_num(a['d'])} N·m | perfect model: mean "
                f"{_num(a['reference_mean'])}, 95th pct {_num(a['reference_q95'])}; p = "
                f"{_num(a['p_value'], 3)} |") in md
    assert f"**Verdict: {r['verdict']}**" in md
    # the model's table is at one engaging torque, and says which (the Markdown did not)
    assert f"At M_in = {_num(r['main_m_in'])} N·m" in md.split("## The model", 1)[1]
    for text in (md, page):
        words = set(re.findall(r"[A-Za-z]+", text))
        assert not {"nan", "NaN", "None", "inf"} & words


def test_a_t_test_that_does_not_apply_is_not_called_more_than_1000_trials():
    """n_required['t_mean'] is None when the alternative leaves the mean alone (or the
    prediction has no spread); the summary printed it as '> 1000' trials, the grid's end."""
    from toolkit.validation.power import Alternative, power_analysis

    y = np.random.default_rng(0).normal(20, 3, 300)
    res = power_analysis(y, Alternative("shift", 0.0), n_current=20, n_grid=(10, 20), n_sim=50)
    assert res.n_required["t_mean"] is None
    assert "t_mean -" in res.summary() and "t_mean >" not in res.summary()


@pytest.mark.parametrize("band", [(30.0, 10.0), (10.0, float("nan"))])
def test_a_reversed_or_missing_band_is_an_error(band):
    """validate(band=(hi, lo)) counted every trial outside the band and compared the measured
    maximum with the band's low end, without a word."""
    from toolkit.errors import InputError
    from toolkit.validation import validate

    rng = np.random.default_rng(0)
    with pytest.raises(InputError, match="low <= high"):
        validate(rng.normal(20, 3, 10), rng.normal(20, 3, 100), band=band, power=False)


def test_report_says_which_torques_its_verdict_leaves_out(tmp_path, capsys):
    """Three trials at 6 N·m and one at 7.5: the verdict is over 6 N·m only, and 'report'
    printed the verdict without saying that 7.5 N·m was not assessed (validate said it)."""
    import shutil

    for i in range(4):
        shutil.copy(PAPER / f"run-00{i}.csv", tmp_path)
    (tmp_path / "manifest.json").write_text(json.dumps({"engagements": [
        {"file": f"run-00{i}.csv", "m_in_set": t} for i, t in enumerate([6, 6, 6, 7.5])]}),
        encoding="utf-8")
    rc = main(["report", str(tmp_path), "--n-mc", "10", "--out", str(tmp_path / "out")])
    assert rc == 0
    out = capsys.readouterr().out
    assert "not assessed: M_in = 7.5 N·m, 1 trial(s) (fewer than 3 trials)" in out


def test_a_campaign_of_mixed_rates_takes_the_sampling_uncertainty_at_the_lowest(tmp_path,
                                                                                capsys):
    """Three runs at 1 kHz and three at 250 Hz: the peak under-read of u_D was computed at the
    median rate, 625 Hz, which no recording has; at 250 Hz a 50 Hz peak is under-read by up to
    18 %, not 3 % (vv20.peak_underread). The lowest rate bounds every recording's under-read."""
    plain = [0, 3, 6, 9, 12, 15]  # the runs written in the plain CSV dialect: one header row
    for k, i in enumerate(plain):
        lines = (PAPER / f"run-{i:03d}.csv").read_text(encoding="utf-8").splitlines()
        keep = lines if k < 3 else lines[:1] + lines[1::4]
        (tmp_path / f"run-{i:03d}.csv").write_text("\n".join(keep) + "\n", encoding="utf-8")
    rc = main(["validate", *(str(tmp_path / f"run-{i:03d}.csv") for i in plain), "--n-mc", "10",
               "--m-in", "6", "--json"])
    assert rc == 0
    r = json.loads(capsys.readouterr().out)
    fs = r["conditions"][0]["like_with_like"]["settings"]["measurement"]["fs"]
    assert 245 < fs < 255


def test_an_out_folder_that_is_not_writable_fails_before_any_work(tmp_path, capsys,
                                                                  monkeypatch):
    """An --out that cannot be written was found by the first write, after the whole chain, as
    a PermissionError traceback. (Run as root, every folder is writable: os.access is made to
    say what it says to a user without the right.)"""
    import os as os_module

    import toolkit.report

    locked = tmp_path / "locked"
    locked.mkdir()
    real = os_module.access
    monkeypatch.setattr(toolkit.report.os, "access",
                        lambda p, mode: False if Path(p) == locked else real(p, mode))
    monkeypatch.setattr(toolkit.report, "build_report",
                        lambda *a, **k: pytest.fail("built before --out was checked"))
    rc = main(["report", str(PAPER / "run-000.csv"), "--out", str(locked / "rep")])
    assert rc == 2
    _one_error_line(capsys.readouterr().err, str(locked), "not writable")


def test_a_file_the_user_may_not_read_is_one_line_not_a_traceback(lists, tmp_path, capsys,
                                                                    monkeypatch):
    """A PermissionError (a criteria file or recording without read permission, a folder
    without write permission) was not among the CLI's bad-input errors: a traceback, exit 1."""
    import toolkit.criteria

    def denied(path):
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(toolkit.criteria, "load_params", denied)
    rc = main(["validate", "--measured", str(lists / "m.json"), "--predicted",
               str(lists / "p.json"), "--criteria", str(tmp_path / "c.toml")])
    assert rc == 2
    _one_error_line(capsys.readouterr().err, "c.toml", "Permission denied")


# ---------------------------------------------------------------------------- coverage by simulation
def test_the_extremes_intervals_cover_the_extremes_of_the_predicted_distribution():
    """The 95 % intervals of the minimum and maximum of n = 20 trials (ECDF reading of m = 200
    samples) contain the extremes of 20 draws from those samples in at least 95 % of 4000
    simulated campaigns, less 3 binomial standard errors (0.0103): found 0.975 and 0.973 here.
    The ECDF is discrete, so the coverage may exceed 95 %, never fall short of it."""
    from toolkit.validation.orderstats import order_statistic

    rng = np.random.default_rng(11)
    y = rng.gamma(9.0, 2.0, 200)
    draws = rng.choice(y, size=(4000, 20))
    for which, v in (("max", draws.max(axis=1)), ("min", draws.min(axis=1))):
        lo, hi = order_statistic(y, 20, which).interval
        assert np.mean((v >= lo) & (v <= hi)) >= 0.95 - 3 * np.sqrt(0.95 * 0.05 / 4000)


def test_the_band_fraction_interval_covers_the_true_fraction():
    """Clopper-Pearson at 95 % (band_fraction) covers the true fraction of trials inside a band
    in at least 95 % of 4000 simulated campaigns of 20 (less 3 standard errors), at three true
    fractions; it is conservative by construction."""
    from scipy import stats

    from toolkit.validation.twosample import band_fraction

    rng = np.random.default_rng(12)
    for p_in in (0.5, 0.9, 0.97):
        lo, hi = stats.norm.ppf([(1 - p_in) / 2, (1 + p_in) / 2])  # true fraction p_in
        hits = 0
        for _ in range(4000):
            ci = band_fraction(rng.standard_normal(20), (lo, hi)).ci
            hits += ci[0] <= p_in <= ci[1]
        assert hits / 4000 >= 0.95 - 3 * np.sqrt(0.95 * 0.05 / 4000), p_in


def test_a_csv_preamble_states_the_engaging_torque_as_text(tmp_path, capsys):
    """A CSV preamble's values are text ('m_in_set: 9.0'); the torque was read from numbers
    only, so a bench CSV without a manifest was validated at the bench file's 6 N·m whatever
    its preamble said. Text is read now, with its unit ('9 N·m', '0,009 kN·m'), and text that
    is not a torque is an error naming the file."""
    src = (PAPER / "run-002.csv").read_text(encoding="utf-8")  # the 'header' dialect
    assert "m_in_set: 6.0\n" in src
    names = []
    for k, stated in enumerate(["9.0", "9 N·m", "0,009 kN·m"]):
        f = tmp_path / f"run-{k}.csv"
        # each copy ends a sample earlier: the same samples in two files are one run given
        # twice, which the report refuses (check_distinct_runs)
        body = src.rstrip("\n").rsplit("\n", k + 1)[0] + "\n"
        f.write_text(body.replace("m_in_set: 6.0\n", f"m_in_set: {stated}\n"), encoding="utf-8")
        names.append(str(f))
    rc = main(["validate", *names, "--n-mc", "10", "--json"])
    assert rc == 0
    r = json.loads(capsys.readouterr().out)
    assert r["m_in_source"] == "recording header"
    assert [c["m_in"] for c in r["conditions"]] == [9.0]
    bad = tmp_path / "bad.csv"
    bad.write_text(src.replace("m_in_set: 6.0\n", "m_in_set: 9 rpm\n"), encoding="utf-8")
    rc = main(["validate", *names, str(bad), "--n-mc", "10"])
    assert rc == 2
    _one_error_line(capsys.readouterr().err, "bad.csv (header)", "m_in_set = '9 rpm'",
                    "not a unit of torque")


def test_recordings_of_one_name_in_two_folders_keep_their_data_issues_apart(tmp_path, capsys):
    """run-000.csv of two campaigns: the provenance's data issues and ingest processing were
    keyed by file name, so the second recording's overwrote the first's; the events table
    named both rows run-000.csv."""
    import shutil

    dirs = [tmp_path / "a", tmp_path / "b"]
    for d, runs in zip(dirs, ((0, 1), (2,))):
        d.mkdir()
        for k, i in enumerate(runs):
            shutil.copy(PAPER / f"run-00{i}.csv", d / f"run-00{k}.csv")
    rc = main(["validate", *(str(d) for d in dirs), "--n-mc", "10", "--m-in", "6", "--json"])
    assert rc == 0
    results = json.loads(capsys.readouterr().out)
    prov = results["provenance"]
    assert len(prov["data_issues"]) == len(prov["ingest_processing"]) == 3
    assert "run-001.csv" in prov["data_issues"]  # a name of its own stays a name
    # the events table named both run-000.csv alike, so a reader could not tell whose row it was
    assert [e["file"] for e in results["events"]] == list(prov["data_issues"])


def test_a_simulated_recording_is_said_so_beside_a_measured_one_of_the_same_name():
    """data_origin keyed each header's statement by file name: a measured run-000.csv read
    after a simulated one of the same name hid it, and the report said no file was simulated."""
    from types import SimpleNamespace

    from toolkit.report_inputs import data_origin

    recs = {"/x/a/run-000.csv": SimpleNamespace(meta={"header": {"data": "SIMULATED by synth"}}),
            "/x/b/run-000.csv": SimpleNamespace(meta={"header": {"data": "bench 3, 2026-05"}})}
    got = data_origin([Path(k) for k in recs], recs)
    assert got["simulated"] and len(got["sources"]) == 2


def test_data_origin_names_the_recordings_as_the_provenance_does(tmp_path):
    """The data's statements and the provenance's data issues name a recording by one rule
    (file_labels): its file name, or its path where two recordings share the name; the two
    copies of that rule could drift apart."""
    from types import SimpleNamespace

    from toolkit.report_inputs import data_origin, file_labels, shown_path

    paths = [tmp_path / "a" / "run-000.csv", tmp_path / "b" / "run-000.csv",
             tmp_path / "b" / "run-001.csv", PAPER / "run-000.csv"]
    recs = {str(p): SimpleNamespace(meta={"header": {"data": f"bench, run {i}"}})
            for i, p in enumerate(paths)}
    label = file_labels(recs)
    assert label == {str(paths[0]): str(paths[0]), str(paths[1]): str(paths[1]),
                     str(paths[2]): "run-001.csv",
                     str(paths[3]): "data/bench/paper-20/run-000.csv"}
    assert label[str(paths[3])] == shown_path(paths[3])  # under the checkout: relative to it
    sources = data_origin(paths, recs)["sources"]  # with paper-20's manifest.json
    assert [sources[label[k]] for k in recs] == [r.meta["header"]["data"] for r in recs.values()]


def test_validate_lists_say_which_options_they_do_not_use(lists, capsys):
    """validate --measured/--predicted --m-in 9 --n-mc 5000 ran, ignoring both: the lists are
    validated as given, no model is run and no torque chosen."""
    rc = main(["validate", "--measured", str(lists / "m.json"), "--predicted",
               str(lists / "p.json"), "--m-in", "9", "--n-mc", "5000"])
    assert rc == 2
    _one_error_line(capsys.readouterr().err, "--n-mc, --m-in", "drop them")


def test_an_unresolved_reference_p_value_is_not_called_an_extreme(small_report):
    """The report's unresolved sentence said 'the measured extreme lies beyond all of them' of
    every criterion at its floor, also of an area metric or AD p-value at 1/(1 + references)."""
    import copy

    from toolkit.report import Report, render

    results = copy.deepcopy(small_report.results)
    results["unresolved"] = [{"m_in": 6.0, "section": "like_with_like", "criterion": "area_metric",
                              "metric": "area.p_value", "value": 0.1, "floor": 0.1,
                              "floor_needed": 0.05, "n_mc": 40, "n_mc_needed": None,
                              "by": "monte_carlo"}]
    md = render(Report(results, small_report.figures), "md")
    line = next(ln for ln in md.splitlines() if ln.startswith("Unresolved at"))
    assert "reference simulations" in line and "measured extreme" not in line


def test_a_recording_without_a_detected_engagement_is_named(tmp_path, capsys):
    """Of four recordings one held no engagement the detector found (a quiet run): the
    campaign was validated on three with only '3 engagements in 4 recordings' to show it."""
    rng = np.random.default_rng(0)
    quiet = tmp_path / "quiet.csv"
    rows = "".join(f"{i / 1000:.3f},{v:.4f}\n" for i, v in enumerate(0.1 * rng.standard_normal(3000)))
    quiet.write_text("time [s],torque [N·m]\n" + rows, encoding="utf-8")
    runs = [str(PAPER / f"run-00{i}.csv") for i in range(3)]
    rc = main(["report", *runs, str(quiet), "--n-mc", "10", "--out", str(tmp_path / "out")])
    assert rc == 0
    assert f"no engagement detected in: {quiet}" in capsys.readouterr().out
    r = json.loads((tmp_path / "out" / "results.json").read_text(encoding="utf-8"))
    assert r["recordings_without_events"] == [str(quiet)]
    assert "No engagement was detected in 1 recording(s)" in (
        tmp_path / "out" / "report.md").read_text(encoding="utf-8")


def test_validate_predicted_reads_a_montecarlo_out_file_by_section(tmp_path, capsys):
    """'montecarlo --out mc.csv' writes a column per model section; 'validate --predicted
    mc.csv' said '12 columns and none named amplitude' and --section was refused as unused.
    --section now picks the column, and the error without it lists the columns."""
    assert main(["montecarlo", "--n", "30", "--out", str(tmp_path / "mc.csv")]) == 0
    measured = tmp_path / "measured.csv"
    measured.write_text("amplitude\n50\n55\n60\n52\n58\n", encoding="utf-8")
    capsys.readouterr()
    assert main(["validate", "--measured", str(measured), "--predicted",
                 str(tmp_path / "mc.csv")]) == 2
    assert "pick one with --section NAME" in capsys.readouterr().err
    assert main(["validate", "--measured", str(measured), "--predicted",
                 str(tmp_path / "mc.csv"), "--section", "driven.torque_meter", "--json"]) == 0
    import pandas as pd
    expected = pd.read_csv(tmp_path / "mc.csv")["driven.torque_meter"]
    r = json.loads(capsys.readouterr().out)
    assert r["m"] == r["predicted"]["n"] == 30
    assert r["predicted"]["mean"] == pytest.approx(float(expected.mean()), rel=1e-12)
    assert main(["validate", "--measured", str(measured), "--predicted",
                 str(tmp_path / "mc.csv"), "--section", "nope"]) == 2
    assert "no column 'nope'" in capsys.readouterr().err


def test_validate_lists_refuse_an_explicit_n_mc_and_a_section_for_a_json_list(tmp_path, capsys):
    """The unused-option check compared --n-mc with its default, so '--n-mc 2000' passed
    unsaid; and --section with a JSON list --predicted was ignored (a JSON list has no
    columns)."""
    m, p = tmp_path / "m.json", tmp_path / "p.json"
    m.write_text(json.dumps([50.0, 55.0, 60.0, 52.0]), encoding="utf-8")
    p.write_text(json.dumps([float(x) for x in range(40, 80)]), encoding="utf-8")
    assert main(["validate", "--measured", str(m), "--predicted", str(p), "--n-mc", "2000"]) == 2
    assert "--n-mc" in capsys.readouterr().err
    assert main(["validate", "--measured", str(m), "--predicted", str(p), "--section",
                 "driven.torque_meter"]) == 2
    assert "a JSON list has no column 'driven.torque_meter'" in capsys.readouterr().err
    keyed = tmp_path / "keyed.json"
    keyed.write_text(json.dumps({"driven.torque_meter": [float(x) for x in range(40, 80)]}),
                     encoding="utf-8")
    assert main(["validate", "--measured", str(m), "--predicted", str(keyed), "--section",
                 "driven.torque_meter", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["m"] == 40
