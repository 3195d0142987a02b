"""The investigation notebooks (notebooks/*.ipynb): committed clean, and they run.

Every notebook is executed with nbclient in a ``python3`` kernel of the running interpreter, the
working directory being ``notebooks/`` (what ``jupyter lab`` and ``papermill`` in that directory
do). Small parameters are injected the way papermill does it, as a new cell tagged
``injected-parameters`` right after the cell tagged ``parameters``, so the test needs neither
papermill nor a second copy of the notebooks. Each notebook ends with a ``result`` dict (a compact,
JSON-able record of its run); the test reads it back and checks the notebook's numbers against
each other and against the paper's.

Also checked without running anything: no outputs or execution counts are committed, a
``parameters`` cell exists, and the notebook opens with a markdown paragraph (the question it
answers).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOK_DIR = ROOT / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
EXPECTED = ("01-ingest-and-detect.ipynb", "02-model-and-band.ipynb", "03-validation.ipynb")

#: Seconds a single cell may take before the run fails (the slowest cell with the small
#: parameters takes a few seconds; the margin is for a loaded 2-core CI machine).
CELL_TIMEOUT = 300

#: Small parameters per notebook: the whole set runs in a couple of minutes on 2 cores.
SMALL = {
    "01-ingest-and-detect.ipynb": {"n_files": 6, "n_traces": 6},
    "02-model-and-band.ipynb": {"dt": 2e-4, "n_band": 9, "m_in_values": [3.0, 6.0],
                                "damping_ratios": [0.032, 0.064]},
    "03-validation.ipynb": {"n_mc": 300, "n_band": 21, "trial_counts": [5, 10, 20],
                            "n_subsets": 3, "mc_sizes": [100, 300], "validate_options": {"n_reference": 500, "n_resamples": 199, "n_bootstrap": 999, "n_power_sim": 100}},
}

RESULT_MARK = "__clutchbench_notebook_result__ "


def _ids(paths):
    return [p.name for p in paths]


def test_the_three_notebooks_exist():
    names = {p.name for p in NOTEBOOKS}
    assert set(EXPECTED) <= names, f"missing: {sorted(set(EXPECTED) - names)}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=_ids(NOTEBOOKS))
def test_committed_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    for i, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        assert cell.get("outputs") == [], f"{path.name} cell {i} has outputs committed"
        assert cell.get("execution_count") is None, f"{path.name} cell {i} has an execution count"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=_ids(NOTEBOOKS))
def test_has_one_parameters_cell_and_opens_with_a_paragraph(path):
    nb = nbformat.read(path, as_version=4)
    tagged = [i for i, c in enumerate(nb.cells) if "parameters" in c.metadata.get("tags", [])]
    assert len(tagged) == 1, f"{path.name}: {len(tagged)} cells tagged 'parameters'"
    assert nb.cells[tagged[0]].cell_type == "code"
    first = nb.cells[0]
    assert first.cell_type == "markdown", f"{path.name} does not open with markdown"
    prose = [ln for ln in first.source.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    assert sum(len(ln.split()) for ln in prose) >= 20, \
        f"{path.name}: the opening cell needs a paragraph saying what question it answers"
    # every parameter of the small run is a parameter of the notebook (a renamed parameter would
    # otherwise be injected silently and ignored)
    names = {ln.split("=")[0].strip() for ln in nb.cells[tagged[0]].source.splitlines()
             if "=" in ln and not ln.lstrip().startswith("#")}
    assert set(SMALL.get(path.name, {})) <= names, sorted(set(SMALL.get(path.name, {})) - names)


def inject_parameters(nb, parameters: dict):
    """Insert papermill's ``injected-parameters`` cell after the ``parameters`` cell."""
    idx = next(i for i, c in enumerate(nb.cells) if "parameters" in c.metadata.get("tags", []))
    lines = ["# Parameters (injected by tests/test_notebooks.py)"]
    lines += [f"{k} = {v!r}" for k, v in parameters.items()]
    # the kernel is the interpreter running the tests, not some other Python on PATH
    lines.append(f"import sys as _sys; assert _sys.prefix == {sys.prefix!r}, _sys.prefix")
    cell = nbformat.v4.new_code_cell("\n".join(lines))
    cell.metadata["tags"] = ["injected-parameters"]
    nb.cells.insert(idx + 1, cell)
    return nb


def execute(path: Path, parameters: dict) -> tuple[dict, object]:
    """Run a notebook; return its ``result`` dict (JSON round trip) and the executed notebook."""
    from nbclient import NotebookClient

    nb = inject_parameters(nbformat.read(path, as_version=4), parameters)
    nb.cells.append(nbformat.v4.new_code_cell(
        "import json as _json\n"
        f"print({RESULT_MARK!r} + _json.dumps(result, default=float))"))
    client = NotebookClient(nb, timeout=CELL_TIMEOUT, kernel_name="python3",
                            allow_errors=False, resources={"metadata": {"path": str(NOTEBOOK_DIR)}})
    client.execute()
    text = "".join(o.get("text", "") for o in nb.cells[-1].outputs if o.get("name") == "stdout")
    line = next(ln for ln in text.splitlines() if ln.startswith(RESULT_MARK))
    return json.loads(line[len(RESULT_MARK):]), nb


def _figures(nb) -> int:
    return sum(1 for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
               if "image/png" in o.get("data", {}))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Executed notebooks by name (each is run once, by the first test that needs it).

    The ``python3`` kernel spec is pinned to this interpreter: a spec directory first on
    ``JUPYTER_PATH`` (searched before the user's and the system's kernels, which may name another
    Python).
    """
    spec_dir = tmp_path_factory.mktemp("jupyter") / "kernels" / "python3"
    spec_dir.mkdir(parents=True)
    (spec_dir / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "Python 3 (clutchbench tests)", "language": "python"}))
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("JUPYTER_PATH", str(spec_dir.parent.parent))
        yield {}


def run(runs, name):
    if name not in runs:
        path = NOTEBOOK_DIR / name
        if not path.exists():
            pytest.fail(f"{name} missing")
        runs[name] = execute(path, SMALL[name])
    return runs[name]


def _close(a, b, rel=1e-9, abs_=1e-9):
    return math.isclose(float(a), float(b), rel_tol=rel, abs_tol=abs_)


def test_01_ingest_and_detect(runs):
    result, nb = run(runs, "01-ingest-and-detect.ipynb")
    assert _figures(nb) >= 3
    n = SMALL["01-ingest-and-detect.ipynb"]["n_files"]
    # the CSV and the MCAP copy of each run hold the same samples: the bundled MCAP files were
    # written from the CSV's numbers, so the two readers must agree exactly
    assert result["n_files"] == n
    assert result["max_abs_csv_mcap_difference"] <= 1e-12
    # one engagement per run in the bundled campaign (its manifest), found in both formats with
    # the same amplitude
    assert result["events_csv"] == result["events_mcap"] == result["engagements_in_manifest"]
    assert result["engagements_missed"] == 0
    for a, b in zip(result["amplitude_csv"], result["amplitude_mcap"]):
        assert abs(a - b) <= 1e-6 * max(1.0, abs(a))
    # detected amplitudes against the manifest's labels (true torque at the meter after its
    # bandwidth): within 5 % + 3 noise sigmas per event
    for got, true, noise in zip(result["amplitude_csv"], result["label_amplitude"],
                                result["noise"]):
        assert abs(got - true) <= 0.05 * true + 3 * noise, (got, true, noise)
    # the amplitude definitions: half_pp <= peak whenever the window includes the pre level
    for row in result["definitions"]:
        assert row["half_pp"] <= row["peak"] + 1e-9
        assert row["half_pp"] > 0


def test_02_model_and_band(runs):
    result, nb = run(runs, "02-model-and-band.ipynb")
    assert _figures(nb) >= 5
    assert result["omega_r_max"] > 0
    for s, (lo, hi) in result["band"].items():
        ends = result["band_at_ends"][s]
        # the batched band and two single simulations agree at ω_r = 0 and ω_rmax
        for a, b in zip(ends, result["simulate_at_ends"][s]):
            assert _close(a, b, rel=1e-6), (s, a, b)
        assert lo <= min(ends) + 1e-12 and max(ends) <= hi + 1e-12
    peaks = list(result["spline_peak"].values())
    assert peaks[1] > peaks[0] > 0  # a faster approach makes a larger impact (Fig. 5 vs 8)
    # the prose says the spline torque does not depend on the shaft damping
    assert result["spline_peak_spread_over_damping"] <= 1e-9 * max(peaks)


def test_03_validation(runs):
    result, nb = run(runs, "03-validation.ipynb")
    small = SMALL["03-validation.ipynb"]
    assert _figures(nb) >= 4
    assert result["n_mc"] == small["n_mc"]
    assert result["verdict"] in ("ACCEPT", "REJECT", "INCONCLUSIVE")
    # the paper's claims recomputed from its printed numbers (docs/validation.md): the 3.56 %
    # reproduces relative to theory, the 8.86 % does not
    paper = result["paper"]
    assert abs(paper["maximum"]["relative_to_theory"] - 100 * (31.74 - 32.91) / 32.91) < 1e-9
    assert abs(paper["minimum"]["relative_to_theory"] - 100 * (14.07 - 12.51) / 12.51) < 1e-9
    assert abs(paper["minimum"]["relative_to_measured"] - 100 * (14.07 - 12.51) / 14.07) < 1e-9
    assert paper["maximum"]["reproduces"] and not paper["minimum"]["reproduces"]
    # the Monte Carlo's ω_r draws follow F(w) = (w/ω_rmax)² (Eq. (18)-(19)); seeded, so this
    # p-value is a fixed number, far from 0 unless the sampler is wrong
    assert result["omega_r_ks_p"] > 1e-3
    # the sensitivity study has one row per (trial count, subset) and the full campaign's row
    # reproduces the full validation's verdict
    counts = result["sensitivity"]["n"]
    assert sorted(set(counts)) == sorted(small["trial_counts"])
    full = [v for n, v in zip(counts, result["sensitivity"]["verdict"]) if n == result["n_trials"]]
    assert full and all(v == result["verdict"] for v in full)
    assert result["n_trials"] == len(result["measured"]) == 20   # the bundled campaign
    assert result["mc_sensitivity"]["m"] == small["mc_sizes"]
    # each row of the Monte Carlo size study is the Monte Carlo clutchbench report --n-mc m
    # draws (stratified over m): the first m of the n_mc stratified draws, once used, are not one
    from toolkit import engagement
    bench = engagement.load_bench_params(None)
    for m, mean, top in zip(result["mc_sensitivity"]["m"], result["mc_sensitivity"]["mean"],
                            result["mc_sensitivity"]["max"]):
        y = engagement.montecarlo(bench, n=m, seed=result["mc_seed"], m_in=result["m_in"]
                                  ).samples[bench.compare["torque_meter"]].to_numpy()
        assert _close(mean, y.mean()) and _close(top, y.max()), (m, mean, y.mean())
    # what the notebook calls failed is what the criteria call FAIL: a criterion that passed at
    # its Monte Carlo floor (passed None, state 'unresolved') was once listed as failed
    states = result["criteria_states"]
    assert result["failed"] == [k for k, s in states.items() if s == "FAIL"]
    assert result["unresolved"] == [k for k, s in states.items() if s == "unresolved"]


#: Sizes of a quick run of notebook 03 on a second campaign (its numbers are compared with the
#: report's, run with the same sizes, not judged).
QUICK_03 = {"n_mc": 100, "n_band": 11, "trial_counts": [4], "n_subsets": 1, "mc_sizes": [100],
            "validate_options": {"n_reference": 200, "n_resamples": 99, "n_bootstrap": 199,
                                 "n_power_sim": 20}}


def test_03_at_one_torque_of_a_multi_torque_campaign_gives_the_reports_numbers(runs):
    """Notebook 03 on the bundled multi-torque campaign at m_in = 6 validates the engagements at
    6 N·m with the numbers ``clutchbench report`` gives for that torque. ``m_in`` once made every
    event of the campaign a 6 N·m event (its 20 engagements at 3 to 9 N·m validated as 20 at
    6 N·m), although the docs say to run 03 once per torque; and its Monte Carlo seed and
    sampling rate were not the report's."""
    from toolkit.report import build_report

    campaign = ROOT / "data" / "bench" / "multi-torque"
    result, _ = execute(NOTEBOOK_DIR / "03-validation.ipynb",
                        {**QUICK_03, "campaign": str(campaign), "m_in": 6.0})
    report = build_report([campaign], n_mc=QUICK_03["n_mc"], band_points=QUICK_03["n_band"],
                          validate_options=QUICK_03["validate_options"], figures=False,
                          progress=False).results
    cond = next(c for c in report["conditions"] if c["m_in"] == 6.0)
    like = cond["like_with_like"]
    assert result["m_in"] == 6.0
    assert result["n_trials"] == cond["n"] == 4
    assert result["verdict"] == like["verdict"]
    assert result["paper_comparison_verdict"] == cond["paper"]["verdict"]
    got = result["like_with_like"]
    for path in (("order_statistics", "maximum", "p_two_sided"),
                 ("order_statistics", "minimum", "p_two_sided"), ("area", "d"),
                 ("area", "p_value"), ("tests", "cvm", "p_value"), ("tests", "ks", "p_value"),
                 ("vv20", "u_D"), ("vv20", "E")):
        a, b = got, like
        for key in path:
            a, b = a[key], b[key]
        assert _close(a, b), (path, a, b)


def test_03_m_in_not_among_the_campaigns_torques_is_a_clear_error(runs):
    from nbclient.exceptions import CellExecutionError

    campaign = ROOT / "data" / "bench" / "multi-torque"
    with pytest.raises(CellExecutionError, match=r"m_in = 5 N·m: the campaign's engagements are at"):
        execute(NOTEBOOK_DIR / "03-validation.ipynb",
                {**QUICK_03, "campaign": str(campaign), "m_in": 5.0})


def test_01_matches_each_true_engagement_to_one_detected_event(runs):
    """Notebook 01 on a run of the multi-torque campaign (two engagements in one recording, and a
    third detection: the end-stop contact at the end of the second meshing, flagged) checks
    each true engagement against one detected event. The nearest-onset lookup once gave the
    end-stop detection the second engagement's true amplitude, so the 'detected − true' table
    showed a 46 N·m error that no amplitude had."""
    campaign = ROOT / "data" / "bench" / "multi-torque"
    result, _ = execute(NOTEBOOK_DIR / "01-ingest-and-detect.ipynb",
                        {"campaign": str(campaign), "n_files": 1, "n_traces": 3})
    labelled = [(got, true, noise) for got, true, noise in
                zip(result["amplitude_csv"], result["label_amplitude"], result["noise"])
                if true is not None]
    assert len(labelled) == result["engagements_in_manifest"] == 2
    for got, true, noise in labelled:
        assert abs(got - true) <= 0.05 * true + 3 * noise, (got, true, noise)


@pytest.mark.parametrize("name", ["01-ingest-and-detect.ipynb", "03-validation.ipynb"])
def test_every_figure_of_the_data_says_simulated_where_the_data_are(name):
    """The figures of 01 and 03 draw a campaign's trials, which for the bundled campaigns are
    SIMULATED (their manifests say so): each says it in its title when the files do, as the
    report does (``toolkit.report_inputs.data_origin``). They once showed simulated trials as
    'measured' with no word of it. The power figure draws the model alone."""
    nb = nbformat.read(NOTEBOOK_DIR / name, as_version=4)
    drawing = [c.source for c in nb.cells if c.cell_type == "code"
               and ("plt.subplots(" in c.source or "_figure(" in c.source)
               and "power_figure(" not in c.source]
    assert drawing
    for src in drawing:   # a title of each figure (of its first panel) begins with the tag
        assert "title=f\"{simulated}" in src, src[:200]


@pytest.mark.parametrize("name", ["01-ingest-and-detect.ipynb", "03-validation.ipynb"])
def test_the_bundled_campaign_is_known_simulated(runs, name):
    result, _ = run(runs, name)
    assert result["simulated"] is True


@pytest.mark.parametrize("path", NOTEBOOKS, ids=_ids(NOTEBOOKS))
def test_every_parameter_says_what_it_is_on_its_own_line(path):
    """``papermill --help-notebook NOTEBOOK`` (docs/notebooks.md) shows, for each parameter, the
    comment on its own line and nothing else: 03's ``exclude_quality`` was explained only in
    comment lines above it (its help was empty) and ``m_in``'s help stopped mid-sentence."""
    nb = nbformat.read(path, as_version=4)
    cell = next(c for c in nb.cells if "parameters" in c.metadata.get("tags", []))
    lines = cell.source.splitlines()
    for ln in lines:
        if "=" in ln.split("#")[0]:
            assert "#" in ln and ln.split("#", 1)[1].strip(), f"{path.name}: no help: {ln!r}"
    # comment lines other than the cell's heading would be lost
    assert [ln for ln in lines[1:] if ln.lstrip().startswith("#")] == [], path.name
