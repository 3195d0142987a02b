"""toolkit.report on a small campaign (four runs of the bundled SIMULATED paper-20 campaign, a small
Monte Carlo): results.json holds what toolkit.validation computes on the same inputs, the HTML is
self-contained, the Markdown has the tables, the paper's comparison is apart, a seed fixes every
number, and writing refuses to overwrite.

No model number is typed in here: the bench parameters are being calibrated, so every expected
value is recomputed from the toolkit's own functions on the same inputs.
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

import numpy as np
import pytest

from toolkit import engagement
from toolkit.report import build_report, data_origin, render, write_report
from toolkit.resources import bundled
from toolkit.validation import paper_deviations, validate
from toolkit.validation.paper import load_reported


def _sha256(path) -> str:
    """SHA-256 of a file, computed here rather than by the code under test."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()

CAMPAIGN = Path(bundled("bench", "paper-20"))
RUNS = [CAMPAIGN / f"run-00{i}.csv" for i in range(4)]
SEED = 7
N_MC = 120
BAND_POINTS = 40
# Smaller simulation sizes than the defaults keep the file to a few tens of seconds; the report
# passes them to toolkit.validation.validate unchanged, and the recomputation below uses the same.
SMALL = {"n_reference": 300, "n_resamples": 199, "n_bootstrap": 999, "n_power_sim": 100,
         "power_grid": (10, 20, 40)}


@pytest.fixture(scope="module")
def report():
    return build_report(RUNS, n_mc=N_MC, seed=SEED, band_points=BAND_POINTS,
                        validate_options=SMALL, command="pytest")


@pytest.fixture(scope="module")
def written(report, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("rep") / "out"
    write_report(report, out)
    return out


@pytest.fixture(scope="module")
def recomputed(report):
    """The chain run again by hand: detect, Monte Carlo, band, validate."""
    from ingest.events import detect_campaign
    from ingest.formats import read

    bp = engagement.load_bench_params(None)
    recs = [read(p) for p in RUNS]
    events = detect_campaign(recs, definition=bp.definition)
    amps = events["amplitude"].to_numpy(dtype=float)
    m_in = report.results["main_m_in"]
    mc = engagement.montecarlo(bp, n=N_MC, seed=SEED, m_in=m_in, definition=bp.definition,
                               progress=False)
    band = engagement.band(bp, m_in=m_in, n=BAND_POINTS, definition=bp.definition)
    section = bp.compare["torque_meter"]
    paper_section = bp.compare["driven_rotor"]
    fs = float(min(r.rate for r in recs))  # the lowest rate, as the report takes it
    # the labels are text the report writes (they also key the u-pooling); the numbers are not
    labels = {k: report.results["conditions"][0][k]["label"] for k in ("like_with_like", "paper")}
    like = validate(amps, mc.samples[section].to_numpy(), band=band.range(section),
                    comparison="like_with_like", fs=fs, seed=SEED, label=labels["like_with_like"],
                    **SMALL)
    paper = validate(amps, mc.samples[paper_section].to_numpy(), band=band.range(paper_section),
                     comparison="paper", fs=fs, seed=SEED, label=labels["paper"], power=False,
                     **SMALL)
    return {"bp": bp, "amps": amps, "mc": mc, "band": band, "like": like, "paper": paper,
            "section": section, "paper_section": paper_section}


def _close(a, b, path=""):
    """Recursive equality of JSON-like trees, floats to 1e-12 relative."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), f"{path}: keys {set(a) ^ set(b)}"
        for k in a:
            _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, (list, tuple)):
        assert isinstance(b, (list, tuple)) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _close(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and isinstance(b, (int, float)) and not isinstance(b, bool):
        assert b == pytest.approx(a, rel=1e-12, abs=1e-12), path
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


def _json(obj):
    from toolkit.text_format import dumps

    return json.loads(dumps(obj))


# ------------------------------------------------------------------------- numbers
def test_like_with_like_equals_validation_on_same_inputs(report, recomputed):
    r = report.results
    assert r["n_events"] == len(RUNS) == recomputed["amps"].size
    np.testing.assert_allclose([e["amplitude"] for e in r["events"]], recomputed["amps"],
                               rtol=1e-12)
    cond = r["conditions"][0]
    expected = _json(recomputed["like"].to_dict())
    got = cond["like_with_like"]
    assert got["label"].startswith("torque meter (measured) vs " + recomputed["section"])
    _close(expected, got, "like_with_like")


def test_paper_comparison_equals_validation_on_rotor_section(report, recomputed):
    cond = report.results["conditions"][0]
    expected = _json(recomputed["paper"].to_dict())
    got = cond["paper"]
    assert got["label"].startswith("paper's comparison")
    _close(expected, got, "paper")


def test_predicted_samples_are_the_torque_meter_section(report, recomputed):
    """Like with like: the predicted side is the Monte Carlo column of the section the torque
    meter measures, by the amplitude definition the events used."""
    r = report.results
    bp = recomputed["bp"]
    assert r["section"] == bp.compare["torque_meter"] and r["definition"] == bp.definition
    assert r["paper_section"] == bp.compare["driven_rotor"] != r["section"]
    y = np.sort(recomputed["mc"].samples[r["section"]].to_numpy())
    like = r["conditions"][0]["like_with_like"]
    assert like["m"] == N_MC
    assert like["predicted"]["mean"] == pytest.approx(y.mean(), rel=1e-12)
    assert like["predicted"]["max"] == pytest.approx(y[-1], rel=1e-12)
    assert like["band"] == pytest.approx(list(recomputed["band"].range(r["section"])), rel=1e-12)
    assert r["section"] in like["label"] and r["paper_section"] in r["conditions"][0]["paper"]["label"]


def test_verdict_is_the_like_with_like_verdict(report):
    r = report.results
    cond = r["conditions"][0]
    assert r["verdict"] == cond["like_with_like"]["verdict"] == cond["like_with_like"]["criteria"]["verdict"]
    assert r["paper_comparison_verdict"] == cond["paper"]["verdict"]
    assert cond["paper"]["criteria"]["section"] == "paper"
    assert cond["like_with_like"]["criteria"]["section"] == "like_with_like"


@pytest.mark.parametrize("verdicts, worst", [
    (["ACCEPT", "INCONCLUSIVE", "REJECT"], "REJECT"), (["ACCEPT", "INCONCLUSIVE"], "INCONCLUSIVE"),
    (["ACCEPT", "ACCEPT"], "ACCEPT"), ([], "INCONCLUSIVE")])
def test_the_campaign_verdicts_combine_their_torques_by_one_rule(verdicts, worst):
    """The report's verdict and the paper comparison's were combined by two copies of the rule,
    and only one said that no assessed torque is INCONCLUSIVE (the other said ACCEPT)."""
    from toolkit.report import _worst_verdict

    assert _worst_verdict(verdicts) == worst


def test_the_report_prints_a_number_as_the_terminal_does():
    """The report's number filter was a second copy of the terminal's format_value (4 significant
    digits, "-" for none or non-finite); it now is that function, plus yes/no for a flag."""
    from toolkit.text_format import format_value
    from toolkit.report import _num

    for v in (None, 0, -3, np.int64(12345678), 0.1234567, 1e-9, -2.5e5, np.float32(2.5),
              float("nan"), -np.inf, "text"):
        for digits in (3, 4, 6):
            assert _num(v, digits) == format_value(v, digits)
    assert _num(0.1234567) == "0.1235" and _num(float("nan")) == "-" and _num(7) == "7"
    assert (_num(True), _num(False)) == ("yes", "no")


def test_paper_deviations_are_the_recomputed_ones(report):
    r = report.results
    expected = _json(paper_deviations(load_reported()).to_dict())
    _close(expected, r["paper"], "paper")
    assert r["paper"]["maximum"]["reproduces"] is True
    assert r["paper"]["minimum"]["reproduces"] is False
    # (14.07 - 12.51) / 12.51, from data/paper/reported.toml
    assert r["paper"]["minimum"]["deviation"]["relative_to_theory"] == pytest.approx(12.47, abs=0.005)


def test_model_numbers_are_the_band_and_simulation(report, recomputed):
    r = report.results
    band = recomputed["band"]
    assert r["model"]["omega_r_max"] == pytest.approx(band.omega_r_max, rel=1e-12)
    for s, v in band.amplitudes.items():
        assert r["model"]["band"][s] == pytest.approx(list(band.range(s)), rel=1e-12)
        assert r["model"]["band_at_0"][s] == pytest.approx(v[0], rel=1e-12)
    sim0 = engagement.simulate(recomputed["bp"], omega_r=0.0, m_in=r["main_m_in"])
    assert r["model"]["spline_peak"]["ω_r = 0"] == pytest.approx(sim0.spline_peak, rel=1e-12)
    assert r["model"]["n_mc"] == N_MC and r["model"]["mc_seed"] == SEED


def test_results_json_is_the_results(report, written):
    on_disk = json.loads((written / "results.json").read_text(encoding="utf-8"))
    _close(_json(report.results), on_disk, "results.json")


def test_simulated_data_said_plainly(report, written):
    assert report.results["data"]["simulated"] is True
    assert "SIMULATED" in report.results["data"]["statement"]
    html = (written / "report.html").read_text(encoding="utf-8")
    md = (written / "report.md").read_text(encoding="utf-8")
    top = html.split('id="verdict"', 1)[0]
    assert "SIMULATED DATA." in top  # before the verdict, not in a footnote
    assert md.split("**Verdict", 1)[0].count("**SIMULATED DATA.**") == 1


def test_data_origin_of_unmarked_recordings(tmp_path):
    """A recording with no simulation marker is not called simulated."""
    from ingest.formats import read

    p = tmp_path / "bench.csv"
    p.write_text("time [s],torque [N·m]\n" + "".join(f"{i / 1000:.3f},{np.sin(i / 7):.4f}\n"
                                                    for i in range(300)), encoding="utf-8")
    out = data_origin([p], {str(p): read(p)})
    assert out["simulated"] is False and out["sources"] == {}


def test_provenance(report):
    prov = report.results["provenance"]

    by_path = {Path(i["path"]).name: i["sha256"] for i in prov["inputs"]}
    for p in RUNS:
        assert by_path[p.name] == _sha256(p)
    assert by_path["manifest.json"] == _sha256(CAMPAIGN / "manifest.json")
    params = {Path(i["path"]).name: i["sha256"] for i in prov["parameter_files"]}
    for name in ("bench.toml", "default.toml", "reported.toml"):
        assert name in params
    assert params["bench.toml"] == _sha256(bundled("params", "bench.toml"))
    assert prov["seed"] == SEED and prov["n_mc"] == N_MC and prov["command"] == "pytest"
    assert prov["versions"]["numpy"] == np.__version__


# ------------------------------------------------------------------------- rendering
def test_html_self_contained(report, written):
    html = (written / "report.html").read_text(encoding="utf-8")
    assert not re.search(r"https?://", html)
    assert "<script" not in html.lower() and "<link" not in html.lower()
    assert not re.search(r"\s(src|href)\s*=", html, flags=re.I)
    assert "@import" not in html
    assert re.findall(r"url\((.)", html) == ["#"] * html.count("url(")  # only in-page SVG refs
    # every figure inline, as SVG
    assert html.count("<svg") == len(report.figures) >= 8
    for name in ("trials", "spline_torque", "band", "cdf", "order_statistics", "power"):
        assert name in report.figures


def test_html_has_verdict_and_deviation_table(report, written):
    html = (written / "report.html").read_text(encoding="utf-8")
    assert f"Verdict: <strong>{report.verdict}</strong>" in html
    table = html.split('id="deviation-table"', 1)[1].split("</table>", 1)[0]
    assert "3.56%" in table and "8.86%" in table and "does not reproduce" in table
    # the paper's comparison is its own section, labelled
    assert "The paper's comparison (a rotor band against torque-meter readings)" in html


def test_markdown_tables_and_figures(report, written):
    md = (written / "report.md").read_text(encoding="utf-8")
    assert md == render(report, "md")
    dev = md.split("## The paper's deviations", 1)[1].split("##", 1)[0]
    rows = [ln for ln in dev.splitlines() if ln.startswith("| `")]
    assert len(rows) == 2 and "3.56%" in rows[0] and "8.86%" in rows[1]
    events = md.split("## Engagements detected", 1)[1].split("##", 1)[0]
    assert sum(ln.startswith("| run-") for ln in events.splitlines()) == len(RUNS)
    assert "| criterion | metric | value | rule | result |" in md
    assert "| >= 0.05 |" in md and "&gt;" not in md and "&amp;" not in md  # not HTML-escaped
    for ref in re.findall(r"\]\((figures/[^)]+\.svg)\)", md):
        svg = (written / ref).read_text(encoding="utf-8")
        assert svg.startswith('<svg xmlns="http://www.w3.org/2000/svg"')


def test_write_refuses_to_overwrite(report, tmp_path):
    out = tmp_path / "r"
    write_report(report, out)
    before = (out / "results.json").read_bytes()
    with pytest.raises(FileExistsError, match="--force"):
        write_report(report, out)
    assert (out / "results.json").read_bytes() == before
    # a figure of the report replaced that this one does not draw (a torque trend) was left
    # beside the new pages; the report's own stale figures go, anything else stays
    (out / "figures" / "torque_trend.svg").write_text("<svg/>", encoding="utf-8")
    (out / "figures" / "my-notes.svg").write_text("<svg/>", encoding="utf-8")
    assert "torque_trend" not in report.figures
    write_report(report, out, force=True)
    assert not (out / "figures" / "torque_trend.svg").exists()
    assert (out / "figures" / "my-notes.svg").exists()
    assert {p.stem for p in (out / "figures").glob("*.svg")} == set(report.figures) | {"my-notes"}
    (tmp_path / "afile").write_text("x")
    with pytest.raises(NotADirectoryError):
        write_report(report, tmp_path / "afile", force=True)


# ------------------------------------------------------------------------- determinism
def _stable(results: dict) -> dict:
    r = json.loads(json.dumps(_json(results)))
    r.pop("timings")
    # wall-clock stamps, and the state of the working tree (others commit while tests run)
    for k in ("created_utc", "ingest_processing", "git"):
        r["provenance"].pop(k)
    return r


def test_deterministic_with_a_seed(report):
    again = build_report(RUNS, n_mc=N_MC, seed=SEED, band_points=BAND_POINTS,
                         validate_options=SMALL, command="pytest", figures=False)
    assert _stable(again.results) == _stable(report.results)
    # and the seed is what fixes them: the provenance records it, the Monte Carlo uses it
    assert again.results["provenance"]["seed"] == again.results["model"]["mc_seed"] == SEED


# ------------------------------------------------------------------------- several torques
def test_stated_parameter_spreads_go_into_the_monte_carlo(report):
    """``uncertain=`` draws the stated spreads in the report's Monte Carlo (the same samples as
    engagement.montecarlo with them) and is recorded; without it the report says no parameter
    uncertainty was drawn."""
    assert report.results["model"]["mc_uncertain"] == {}
    spreads = {"c": "lognormal:0.1", "zeta": "lognormal:0.2"}
    rep = build_report(RUNS, n_mc=N_MC, seed=SEED, band_points=BAND_POINTS,
                       validate_options=SMALL, uncertain=spreads)
    model = rep.results["model"]
    assert model["mc_uncertain"] == {"c": {"dist": "lognormal", "spread": 0.1, "relative": True},
                                     "zeta": {"dist": "lognormal", "spread": 0.2, "relative": True}}
    bp = engagement.load_bench_params(None)
    mc = engagement.montecarlo(bp, n=N_MC, seed=SEED, m_in=rep.results["main_m_in"],
                               definition=bp.definition, uncertain=spreads, progress=False)
    section = bp.compare["torque_meter"]
    like = rep.results["conditions"][0]["like_with_like"]
    want = mc.samples[section].to_numpy()
    assert like["predicted"]["n"] == want.size
    assert like["predicted"]["mean"] == pytest.approx(float(np.mean(want)), rel=1e-12)
    assert like["predicted"]["std"] == pytest.approx(float(np.std(want, ddof=1)), rel=1e-12)
    # the same phi_r draws (same seed) with c and the damping ratio drawn beside them: other
    # amplitudes than the phi_r-only prediction's
    plain = report.results["conditions"][0]["like_with_like"]["predicted"]
    assert like["predicted"]["mean"] != pytest.approx(plain["mean"], rel=1e-6)
    assert set(spreads) <= set(mc.samples.columns)
    html = render(rep, "html")
    assert "parameters drawn per trial" in html and "c lognormal" in html
    assert "no parameter uncertainty drawn" in render(report, "html")


def test_multi_torque_campaign_trend_and_u_pooling(tmp_path):
    """Two engaging torques of the bundled multi-torque campaign (engaging torque from its
    manifest): one like-with-like validation per torque, the OLS/Huber trend over torque, and
    u-pooling over both, equal to toolkit.validation on the same inputs."""
    from toolkit.validation import validate_campaign

    multi = Path(bundled("bench", "multi-torque"))
    runs = [multi / f"run-00{i}.csv" for i in range(4)]  # 2 files x 2 engagements per torque
    rep = build_report(runs, n_mc=60, seed=SEED, band_points=20, validate_options=SMALL)
    r = rep.results
    assert r["m_in_source"] == "manifest.json"
    levels = [c["m_in"] for c in r["conditions"]]
    assert len(levels) == 2 and levels == sorted(levels)
    # every engagement the manifest lists is validated, and only those: detection's extra events
    # flagged truncated / clipped / dropout are left out and listed with the reason
    manifest = json.loads((multi / "manifest.json").read_text(encoding="utf-8"))
    names = {p.name for p in runs}
    listed = [e["m_in_set"] for e in manifest["engagements"] if e["file"] in names]
    assert [c["n"] for c in r["conditions"]] == [listed.count(lv) for lv in levels]
    assert sorted({e["m_in"] for e in r["events"]}) == levels
    from ingest.events import detect_campaign
    from ingest.formats import read

    detected = detect_campaign([read(p) for p in runs])
    flagged = detected[list(r["exclude_flags"])].any(axis=1)
    assert len(r["excluded_events"]) == int(flagged.sum())
    assert r["n_events"] == int((~flagged).sum())
    assert all(e["reason"] for e in r["excluded_events"])
    camp = r["campaign"]
    assert camp["u_pooling"]["n"] == len(listed) and len(camp["u_pooling"]["conditions"]) == 2
    assert "torque_trend" in rep.figures
    # the same analysis by hand, from the report's own measured amplitudes and a fresh MC
    bp = engagement.load_bench_params(None)
    section = r["section"]
    amps = np.array([e["amplitude"] for e in r["events"]])
    tq = np.array([e["m_in"] for e in r["events"]])
    conds = {}
    for lv in levels:  # every torque from the report's seed
        mc = engagement.montecarlo(bp, n=60, seed=SEED, m_in=lv, progress=False)
        conds[lv] = (amps[np.isclose(tq, lv)], mc.samples[section].to_numpy())
    want = _json(validate_campaign(conds, seed=SEED).to_dict())
    _close(want, camp, "campaign")
    slope = camp["trend"]["ols_params"]["slope"]
    assert slope == pytest.approx(np.polyfit(tq, amps, 1)[0], rel=1e-9)  # closed-form OLS
    write_report(rep, tmp_path / "m")
    md = (tmp_path / "m" / "report.md").read_text(encoding="utf-8")
    assert md.count("## Like with like (M_in =") == 2 and "## Campaign over engaging torques" in md
    # a torque's prediction does not depend on the campaign's other torques: the second
    # torque's runs alone give it the same samples (with seed + level index it moved)
    alone = build_report(runs[2:], n_mc=60, seed=SEED, band_points=20,
                         validate_options=SMALL).results["conditions"]
    assert [c["m_in"] for c in alone] == levels[1:]
    assert alone[0]["like_with_like"]["predicted"] == r["conditions"][1]["like_with_like"]["predicted"]


def test_shown_path_relative_inside_the_tree_absolute_outside(tmp_path):
    from toolkit.report import ROOT, shown_path

    assert shown_path(RUNS[0]) == RUNS[0].resolve().relative_to(ROOT).as_posix()
    assert shown_path(ROOT / "data" / "params" / "bench.toml") == "data/params/bench.toml"
    assert shown_path(tmp_path / "x.csv") == str((tmp_path / "x.csv").resolve())


def test_unresolved_criteria_are_listed_with_the_monte_carlo_size_that_decides(report, written):
    """Every required pass at its Monte Carlo floor is listed, and for an order statistic the
    least --n-mc whose floor 2n/(m + n) is below the threshold. (With 4 trials and 120 samples the
    floor is 8/124 = 0.065 > 0.05: a maximum beyond every sample cannot fail; m = 157 gives
    8/161 < 0.05, m = 156 gives 8/160 = 0.05, not below.)"""
    r = report.results
    listed = {(u["section"], u["criterion"]) for u in r["unresolved"]}
    for c in r["conditions"]:
        for section in ("like_with_like", "paper"):
            for o in c[section]["criteria"]["outcomes"]:
                assert ((section, o["id"]) in listed) == (o["unresolved"] and o["required"])
                assert (o["state"] == "unresolved") == o["unresolved"]
    by_mc = [u for u in r["unresolved"] if u["by"] == "monte_carlo"]
    assert by_mc, "the fixture has one (paper_max_of_n): the check above would be empty"
    n = r["conditions"][0]["n"]
    for u in by_mc:
        assert u["value"] == pytest.approx(u["floor"]) and u["floor"] >= u["floor_needed"]
        if u["metric"].startswith("order_statistics."):
            m = u["n_mc_needed"]
            assert 2 * n / (m + n) < u["floor_needed"] <= 2 * n / (m - 1 + n)
    html = (written / "report.html").read_text(encoding="utf-8")
    md = (written / "report.md").read_text(encoding="utf-8")
    for u in by_mc:
        assert f"--n-mc {u['n_mc_needed']}</code> or more decides it" in html
        assert f"`--n-mc {u['n_mc_needed']}` or more decides it" in md
    # a bound whose interval reaches both sides of it (4 trials): listed apart, with the
    # interval, and never with a Monte Carlo size (more samples cannot decide it)
    by_trials = [u for u in r["unresolved"] if u["by"] == "uncertainty"]
    assert [u["criterion"] for u in by_trials] == ["mean_error_bound"]
    for u in by_trials:
        assert u["fail_value"] <= u["threshold"] < u["value"] and u["n_mc_needed"] is None
        assert "Not shown either way by the trials: `mean_error_bound`" in md
        assert "Not shown either way by the trials: <code>mean_error_bound</code>" in html


def test_a_step_that_sheds_load_is_left_out_of_the_validation(tmp_path):
    """A recording whose step sheds the load (here a bundled run mirrored about its mid level:
    a trip from the loaded to the unloaded level) is detected flagged 'unloading' and was
    validated as an engagement; it is left out, with that reason, and the runs beside it are
    validated as before."""
    from ingest import read, write_csv

    rec = read(RUNS[0])
    torque = rec.data["torque"].to_numpy()
    rec.data["torque"] = torque[:200].mean() + torque[-200:].mean() - torque
    write_csv(rec, tmp_path / "trip.csv")
    files = [*RUNS[1:], tmp_path / "trip.csv"]
    r = build_report(files, m_in=6.0, n_mc=60, seed=SEED, band_points=20,
                     validate_options=SMALL).results
    assert [(e["file"].endswith("trip.csv"), "unloading" in e["reason"])
            for e in r["excluded_events"]] == [(True, True)]
    assert r["n_events"] == len(RUNS) - 1


def test_a_transient_the_speeds_do_not_sync_is_left_out_of_the_validation(tmp_path):
    """A recording with speed channels whose driving side never catches the driven one (an end
    stop's contact, a load bump, or speeds not to be trusted) has its transient flagged
    no_sync; it was validated as an engagement. It is left out, with that reason."""
    from ingest import read, write_csv

    rec = read(RUNS[0])
    rec.data["speed_drive"] = rec.data["speed_driven"] - 5.0
    write_csv(rec, tmp_path / "nosync.csv")
    r = build_report([*RUNS[1:], tmp_path / "nosync.csv"], m_in=6.0, n_mc=60, seed=SEED,
                     band_points=20, validate_options=SMALL).results
    assert [(e["file"].endswith("nosync.csv"), "no_sync" in e["reason"])
            for e in r["excluded_events"]] == [(True, True)]
    assert r["n_events"] == len(RUNS) - 1


def test_an_event_whose_estimate_does_not_follow_its_window_is_left_out(tmp_path):
    """An engagement ringing at 300 Hz (beyond what the fit and the 100 Hz filter follow at
    1 kHz) is measured flagged fit_poor: its amplitude is the filtered window's, which misses
    the crests (docs/amplitude.md). It was validated as an engagement; it is left out, with that
    reason, and the runs beside it are validated as before."""
    from ingest import detect_events, read, write_csv

    rec = read(RUNS[0])
    onset = float(detect_events(read(RUNS[0]))["onset_time"].iloc[0])
    after = np.clip(rec.time - onset, 0.0, None)
    ringing = 60.0 * np.exp(-after / 0.03) * np.sin(2 * np.pi * 300.0 * after)
    rec.data["torque"] = rec.data["torque"].to_numpy() + np.where(after > 0, ringing, 0.0)
    write_csv(rec, tmp_path / "stiff.csv")
    assert detect_events(read(tmp_path / "stiff.csv"))["fit_poor"].tolist() == [True]
    r = build_report([*RUNS[1:], tmp_path / "stiff.csv"], m_in=6.0, n_mc=60, seed=SEED,
                     band_points=20, validate_options=SMALL).results
    assert [(e["file"].endswith("stiff.csv"), "fit_poor" in e["reason"])
            for e in r["excluded_events"]] == [(True, True)]
    assert r["n_events"] == len(RUNS) - 1
