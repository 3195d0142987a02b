"""``clutchbench report`` and ``clutchbench validate`` from the command line: files written, one-line
errors with exit 2 on bad input, refusal to overwrite (before any work), the default output
directory, and ``validate --measured/--predicted`` equal to toolkit.validation.validate."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from toolkit.cli import main
from toolkit.report import DEFAULT_OUT
from toolkit.resources import bundled
from toolkit.validation import validate

CAMPAIGN = Path(bundled("bench", "paper-20"))
RUNS = [str(CAMPAIGN / f"run-00{i}.csv") for i in range(3)]


def _one_error_line(err: str, *needles: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def cli_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "rep"
    rc = main(["report", *RUNS, "--n-mc", "100", "--seed", "5", "--out", str(out)])
    assert rc == 0
    return out


def test_report_writes_three_files_and_figures(cli_report):
    for name in ("report.html", "results.json", "report.md"):
        assert (cli_report / name).stat().st_size > 1000
    r = json.loads((cli_report / "results.json").read_text(encoding="utf-8"))
    assert r["n_events"] == len(RUNS) and r["n_recordings"] == len(RUNS)
    assert r["provenance"]["seed"] == 5 and r["model"]["n_mc"] == 100
    assert r["conditions"][0]["like_with_like"]["m"] == 100
    assert r["provenance"]["command"].startswith("clutchbench ")
    assert r["verdict"] in ("ACCEPT", "REJECT", "INCONCLUSIVE")
    svgs = sorted(p.stem for p in (cli_report / "figures").glob("*.svg"))
    assert {"trials", "spline_torque", "band", "cdf", "order_statistics", "power"} <= set(svgs)
    html = (cli_report / "report.html").read_text(encoding="utf-8")
    assert not re.search(r"https?://", html) and "<script" not in html


def test_report_refuses_to_overwrite_before_any_work(cli_report, capsys):
    before = {p.name: p.stat().st_mtime_ns for p in cli_report.iterdir() if p.is_file()}
    # a recording that does not exist: the overwrite check must come first, and no file changes
    rc = main(["report", "no-such-file.csv", "--out", str(cli_report)])
    assert rc == 2
    _one_error_line(capsys.readouterr().err, "exists", "--force", "--out")
    assert {p.name: p.stat().st_mtime_ns for p in cli_report.iterdir() if p.is_file()} == before


def test_any_page_of_an_earlier_report_stops_the_report_before_any_work(tmp_path, monkeypatch,
                                                                         capsys):
    """The CLI's check before the work and write_report's own refusal after it each listed the
    report's pages: a page missing from the CLI's list would be found only after the work. Both
    read REPORT_FILES now."""
    import toolkit.report
    from toolkit.report import REPORT_FILES

    def no_work(*args, **kwargs):
        raise AssertionError("the report was built before the overwrite check")

    monkeypatch.setattr(toolkit.report, "build_report", no_work)
    for kind, name in REPORT_FILES.items():
        out = tmp_path / kind
        out.mkdir()
        (out / name).write_text("earlier")
        assert main(["report", *RUNS, "--out", str(out)]) == 2
        _one_error_line(capsys.readouterr().err, f"{out / name} exists", "--force")
        with pytest.raises(FileExistsError, match=name):  # and the library refuses it too
            toolkit.report.write_report(toolkit.report.Report({}, {}), out)


def test_default_output_and_how_to_overwrite(tmp_path, monkeypatch, capsys):
    """Without --out the report goes to reports/example/ (the main job, issue 7); a second run
    stops before any work, says how to overwrite, and leaves the earlier report as it was."""
    assert DEFAULT_OUT == Path("reports") / "example"
    monkeypatch.chdir(tmp_path)
    (tmp_path / "reports" / "example").mkdir(parents=True)
    (tmp_path / "reports" / "example" / "report.html").write_text("earlier")
    rc = main(["report"])
    assert rc == 2
    line = _one_error_line(capsys.readouterr().err, "reports/example/report.html", "--force")
    assert line.startswith("clutchbench report: error:")
    assert (tmp_path / "reports" / "example" / "report.html").read_text() == "earlier"


def test_missing_directory(tmp_path, capsys):
    rc = main(["report", str(tmp_path / "nope"), "--out", str(tmp_path / "o")])
    assert rc == 2
    _one_error_line(capsys.readouterr().err, str(tmp_path / "nope"), "No such file")
    assert not (tmp_path / "o").exists()


def test_empty_directory(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    rc = main(["report", str(tmp_path / "empty"), "--out", str(tmp_path / "o")])
    assert rc == 2
    _one_error_line(capsys.readouterr().err, "holds no recordings")


def test_unreadable_recording(tmp_path, capsys):
    bad = tmp_path / "junk.csv"
    bad.write_bytes(bytes(range(256)) * 40)
    rc = main(["report", RUNS[0], str(bad), "--out", str(tmp_path / "o")])
    assert rc == 2
    _one_error_line(capsys.readouterr().err, "junk.csv")
    assert not (tmp_path / "o").exists()


def test_no_events(tmp_path, capsys):
    quiet = tmp_path / "quiet.csv"
    rng = np.random.default_rng(0)
    rows = "".join(f"{i / 1000:.3f},{v:.4f}\n" for i, v in enumerate(0.1 * rng.standard_normal(3000)))
    quiet.write_text("time [s],torque [N·m]\n" + rows, encoding="utf-8")
    rc = main(["report", str(quiet), "--out", str(tmp_path / "o")])
    assert rc == 2
    _one_error_line(capsys.readouterr().err, "engagement(s) detected", "at least 3")


def test_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "f"
    f.write_text("x")
    rc = main(["report", *RUNS, "--out", str(f)])
    assert rc == 2
    _one_error_line(capsys.readouterr().err, str(f), "Not a directory")


def test_uncertain_is_repeatable_and_leaves_the_recordings_alone(tmp_path, capsys, monkeypatch):
    """``--uncertain`` takes one spread per use, so a recording written after it stays a
    recording; the spreads reach build_report parsed; a bad spread is a one-line exit 2."""
    import toolkit.report

    seen = {}

    def fake_build_report(recordings, **kw):  # the chain itself is tested in test_report.py
        seen.update(kw, recordings=recordings)
        raise toolkit.errors.InputError("stop here")

    monkeypatch.setattr(toolkit.report, "build_report", fake_build_report)
    rc = main(["report", "--uncertain", "c=lognormal:10%", "--uncertain", "zeta=normal:0.2",
               RUNS[0], RUNS[1], "--out", str(tmp_path / "o")])
    assert rc == 2
    assert seen["recordings"] == [RUNS[0], RUNS[1]]
    assert {k: u.to_dict() for k, u in seen["uncertain"].items()} == {
        "c": {"dist": "lognormal", "spread": 0.1, "relative": True},
        "zeta": {"dist": "normal", "spread": 0.2, "relative": True}}
    capsys.readouterr()
    monkeypatch.undo()
    assert main(["report", *RUNS, "--uncertain", "c=wide:10%", "--out", str(tmp_path / "o")]) == 2
    _one_error_line(capsys.readouterr().err, "wide")
    assert main(["report", *RUNS, "--uncertain", "nosuch=normal:0.1",
                 "--out", str(tmp_path / "o")]) == 2
    _one_error_line(capsys.readouterr().err, "nosuch")


@pytest.mark.parametrize("command", ["report", "validate"])
def test_recordings_may_follow_options_as_for_detect(command, tmp_path, capsys, monkeypatch):
    """``report --n-mc 100 a.csv --seed 1 b.csv`` was 'unrecognized arguments: b.csv'
    (argparse takes the positionals in one run), while detect, info and convert take files
    after options; now every recording reaches build_report, in order."""
    import toolkit.report

    seen = {}

    def fake_build_report(recordings, **kw):  # the chain itself is tested in test_report.py
        seen.update(kw, recordings=recordings)
        raise toolkit.errors.InputError("stop here")

    monkeypatch.setattr(toolkit.report, "build_report", fake_build_report)
    out = ["--out", str(tmp_path / "o")] if command == "report" else []
    assert main([command, "--n-mc", "100", RUNS[0], "--seed", "1", RUNS[1], *out,
                 RUNS[2]]) == 2
    _one_error_line(capsys.readouterr().err, "stop here")
    assert seen["recordings"] == RUNS and seen["n_mc"] == 100 and seen["seed"] == 1


def test_report_without_n_mc_runs_the_library_default(tmp_path, capsys, monkeypatch):
    """The CLI's --n-mc default and build_report's n_mc default were two 2000s typed in two
    modules: a report from the command line and one from the library could differ in size."""
    import inspect

    import toolkit.report
    from toolkit.report_defaults import DEFAULT_N_MC

    seen = {}

    def fake_build_report(recordings, **kw):
        seen.update(kw)
        raise toolkit.errors.InputError("stop here")

    library_default = inspect.signature(toolkit.report.build_report).parameters["n_mc"].default
    monkeypatch.setattr(toolkit.report, "build_report", fake_build_report)
    assert main(["report", *RUNS, "--out", str(tmp_path / "o")]) == 2
    assert seen["n_mc"] == library_default == DEFAULT_N_MC
    capsys.readouterr()
    assert main(["report", "--help"]) == 0
    assert f"(default {library_default})" in " ".join(capsys.readouterr().out.split())


def test_bad_options(tmp_path, capsys):
    assert main(["report", *RUNS, "--n-mc", "3", "--out", str(tmp_path / "o")]) == 2
    _one_error_line(capsys.readouterr().err, "--n-mc")
    assert main(["report", *RUNS, "--section", "driven.nowhere", "--out", str(tmp_path / "o")]) == 2
    _one_error_line(capsys.readouterr().err, "driven.nowhere", "unknown")


# ------------------------------------------------------------------------- validate
@pytest.fixture(scope="module")
def lists(tmp_path_factory):
    d = tmp_path_factory.mktemp("lists")
    rng = np.random.default_rng(42)
    measured = 12.51 + (32.91 - 12.51) * rng.random(20)
    predicted = 12.51 + (32.91 - 12.51) * rng.random(400)
    (d / "m.json").write_text(json.dumps(measured.tolist()))
    (d / "p.csv").write_text("amplitude\n" + "".join(f"{float(v)!r}\n" for v in predicted))
    return d, measured, predicted


def test_validate_lists_json_equals_validate(lists, capsys):
    d, measured, predicted = lists
    rc = main(["validate", "--measured", str(d / "m.json"), "--predicted", str(d / "p.csv"),
               "--seed", "3", "--json"])
    assert rc == 0
    got = json.loads(capsys.readouterr().out)
    want = validate(measured, predicted, seed=3)
    assert got["verdict"] == want.verdict
    assert got["area"]["d"] == pytest.approx(want.area.d, rel=1e-12)
    assert got["area"]["p_value"] == pytest.approx(want.area.p_value, rel=1e-12)
    assert got["tests"]["cvm"]["p_value"] == pytest.approx(want.tests.cvm.p_value, rel=1e-12)
    assert got["order_statistics"]["maximum"]["p_two_sided"] == pytest.approx(
        want.order_statistics.maximum.p_two_sided, rel=1e-12)
    assert got["vv20"]["E"] == pytest.approx(want.vv20.E, rel=1e-12)
    assert got["measured"]["n"] == 20 and got["m"] == 400


def test_validate_lists_text(lists, capsys):
    d, _, _ = lists
    rc = main(["validate", "--measured", str(d / "m.json"), "--predicted", str(d / "p.csv")])
    assert rc == 0
    out = capsys.readouterr().out
    assert "VERDICT:" in out and "area metric" in out and "V&V 20" in out


def test_validate_bad_inputs(lists, tmp_path, capsys):
    d, _, _ = lists
    assert main(["validate", "--measured", str(d / "m.json")]) == 2
    _one_error_line(capsys.readouterr().err, "both --measured and --predicted")
    bad = tmp_path / "bad.json"
    bad.write_text("[1, 2,")
    assert main(["validate", "--measured", str(bad), "--predicted", str(d / "p.csv")]) == 2
    _one_error_line(capsys.readouterr().err, "bad.json", "not valid JSON")
    nan = tmp_path / "nan.csv"
    nan.write_text("amplitude\n1.0\nabc\n3.0\n4.0\n")
    assert main(["validate", "--measured", str(nan), "--predicted", str(d / "p.csv")]) == 2
    _one_error_line(capsys.readouterr().err, "nan.csv")
    assert main(["validate", "--measured", str(tmp_path / "gone.json"),
                 "--predicted", str(d / "p.csv")]) == 2
    _one_error_line(capsys.readouterr().err, "gone.json")
    assert main(["validate", RUNS[0], "--measured", str(d / "m.json"),
                 "--predicted", str(d / "p.csv")]) == 2
    _one_error_line(capsys.readouterr().err, "do not give recordings")


def test_validate_on_recordings_matches_report(cli_report, capsys):
    """``validate`` runs the report's chain without figures: same numbers for the same seed."""
    rc = main(["validate", *RUNS, "--n-mc", "100", "--seed", "5", "--json"])
    assert rc == 0
    got = json.loads(capsys.readouterr().out)
    want = json.loads((cli_report / "results.json").read_text(encoding="utf-8"))
    assert got["verdict"] == want["verdict"]
    for k in ("like_with_like", "paper"):
        a, b = got["conditions"][0][k], want["conditions"][0][k]
        assert a["area"]["d"] == pytest.approx(b["area"]["d"], rel=1e-12)
        assert a["order_statistics"] == b["order_statistics"]
        assert a["criteria"]["outcomes"] == b["criteria"]["outcomes"]


def test_validate_on_recordings_text_says_what_the_json_says(cli_report, capsys):
    """The human printout of ``validate`` on recordings: the verdict, each extreme's p-value, each
    criterion's state (pass / FAIL / unresolved / not evaluated) and, for an unresolved order
    statistic, the --n-mc that would decide it, all as in the report's results.json. (3 trials
    and 100 samples: the floor 6/103 = 0.058 lies above 0.05, so a measured extreme beyond every
    sample is unresolved.)"""
    rc = main(["validate", *RUNS, "--n-mc", "100", "--seed", "5"])
    assert rc == 0
    out = capsys.readouterr().out
    want = json.loads((cli_report / "results.json").read_text(encoding="utf-8"))
    assert f"VERDICT: {want['verdict']} (" in out
    assert f"paper's comparison (rotor band vs torque meter): {want['paper_comparison_verdict']}" \
        in out
    like = want["conditions"][0]["like_with_like"]
    for k in ("maximum", "minimum"):
        assert f"two-sided p {like['order_statistics'][k]['p_two_sided']:.3g}" in out
    for o in like["criteria"]["outcomes"]:
        assert re.search(rf"^    \[{re.escape(o['state'])}\] {o['id']}\b", out, re.M), o["id"]
    assert want["unresolved"], "the fixture has one (paper_max_of_n): the loop would be empty"
    for u in want["unresolved"]:
        if u["n_mc_needed"]:
            assert (f"unresolved: {u['criterion']} ({u['section']}, M_in = {u['m_in']:g} N·m) at "
                    f"--n-mc 100; --n-mc {u['n_mc_needed']} or more decides it") in out


def test_validate_reads_recordings_with_the_reading_options(tmp_path, capsys):
    """The campaign commands take ingest.read's options: runs whose torque header lost its unit
    are refused alone (exit 2, naming the column) and, with --unit, give the numbers of the
    original runs; the options are recorded in the results' provenance."""
    import ingest

    (tmp_path / "with").mkdir()
    (tmp_path / "bare").mkdir()
    units, bare = [], []
    for run in RUNS:  # each run as a plain CSV with units in the header, and without the torque's
        out = tmp_path / "with" / Path(run).name
        ingest.write_csv(ingest.read(run), out)
        lines = out.read_text(encoding="utf-8").splitlines()
        cells = lines[0].split(",")
        assert cells[1] == "torque [N·m]", cells
        (tmp_path / "bare" / out.name).write_text(
            "\n".join([",".join([cells[0], "Torque", *cells[2:]]), *lines[1:]]) + "\n",
            encoding="utf-8")
        units.append(str(out))
        bare.append(str(tmp_path / "bare" / out.name))
    assert main(["validate", *bare, "--n-mc", "20"]) == 2
    _one_error_line(capsys.readouterr().err, "Torque", "no unit")
    assert main(["validate", *units, "--n-mc", "20", "--json"]) == 0
    want = json.loads(capsys.readouterr().out)
    assert main(["validate", *bare, "--n-mc", "20", "--json", "--unit", "Torque=N*m"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["provenance"]["read_options"] == {"units": {"Torque": "N*m"}}
    assert want["provenance"]["read_options"] == {}
    a, b = got["conditions"][0]["like_with_like"], want["conditions"][0]["like_with_like"]
    assert a["measured"] == b["measured"] and a["criteria"] == b["criteria"]


def test_report_prints_each_unresolved_criterion(tmp_path, capsys):
    """``report`` says beside its verdict which criteria passed only at their Monte Carlo floor
    and the --n-mc that decides them, the lines of results.json['unresolved'] (3 trials against
    20 samples: the floor 6/23 = 0.26 lies far above 0.05)."""
    out = tmp_path / "rep"
    assert main(["report", *RUNS, "--n-mc", "20", "--seed", "5", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    r = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert r["unresolved"], "3 trials at m = 20: an extreme beyond all samples is likely"
    lines = [ln for ln in text.splitlines() if ln.startswith("unresolved: ")]
    assert len(lines) == len(r["unresolved"])
    for ln, u in zip(lines, r["unresolved"]):
        assert ln.startswith(f"unresolved: {u['criterion']} ({u['section']}, ")
        if u["by"] == "uncertainty":  # a bound the 3 trials' interval reaches both sides of
            assert ln.endswith(f"the bound {u['threshold']:g} inside it; more trials decide it")
            continue
        assert ln.endswith(f"--n-mc {u['n_mc_needed']} or more decides it" if u["n_mc_needed"]
                           else "a larger reference simulation would decide it")


def test_validate_says_loudly_when_the_torque_is_the_bench_files(tmp_path, capsys):
    """A folder of recordings without manifest.json whose headers state no engaging torque is
    validated at the bench file's M_in; the terminal said nothing of it (one line near the end
    of the report did), so a campaign run at another torque passed for one at 6 N·m."""
    import shutil

    for run in (0, 3, 6):  # the 'plain' dialect: no preamble, so no torque in a header
        shutil.copy(bundled("bench", "paper-20", f"run-{run:03d}.csv"), tmp_path)
    assert main(["validate", str(tmp_path), "--n-mc", "20"]) == 0
    out = capsys.readouterr().out
    assert "engaging torque M_in = 6 N·m, from bench parameter set m_in (no manifest.json or " \
           "recording header states it: check that it is the campaign's, or give --m-in)" in out
    assert main(["validate", "--n-mc", "20"]) == 0  # the bundled campaign: its manifest says it
    assert "engaging torque M_in = 6 N·m, from manifest.json\n" in capsys.readouterr().out


def test_the_terminal_counts_the_events_left_out_by_reason(tmp_path, capsys):
    """The report listed the events it left out (flagged, or without an amplitude), but the
    terminal said only how many were used, so 4 of 5 looked like a campaign of 4."""
    import shutil

    src = bundled("bench", "paper-20")
    lines = (src / "run-000.csv").read_text(encoding="utf-8").splitlines()
    cut = [ln for i, ln in enumerate(lines) if i == 0 or float(ln.split(",")[0]) < 2.66]
    (tmp_path / "cut-000.csv").write_text("\n".join(cut) + "\n", encoding="utf-8")
    for run in (1, 2, 3):  # a record ending inside the engagement's window: truncated
        shutil.copy(src / f"run-00{run}.csv", tmp_path)
    # out of their folder only run-002's header states the torque: --m-in for the rest
    assert main(["validate", str(tmp_path), "--n-mc", "20"]) == 2
    assert "2 recording(s) state no engaging torque (cut-000.csv, run-001.csv, run-003.csv)" \
        not in capsys.readouterr().err
    assert main(["validate", str(tmp_path), "--n-mc", "20", "--m-in", "6"]) == 0
    out = capsys.readouterr().out
    assert "left out: 1 event(s), 1 truncated (listed in the report; --keep-flagged keeps the " \
           "flagged ones)" in out


def test_keep_flagged_help_names_every_flag_the_report_leaves_out(capsys):
    """--keep-flagged's help listed the flags by hand and missed 'unloading' when it was added
    to the flags the report leaves out; it is now written from the one tuple."""
    from toolkit.report import EXCLUDE_FLAGS

    assert main(["report", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert all(flag in text.split("--keep-flagged", 2)[2] for flag in EXCLUDE_FLAGS)
