"""``clutchbench detect``: the events table of the bundled campaign and of labelled synthetic
recordings, the three outputs, one-line errors (exit 2) and no overwrite without --force."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import engagement_traces as et  # noqa: E402

from ingest import detect_campaign, write_csv  # noqa: E402
from toolkit.cli import main  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "data" / "bench" / "paper-20"


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Two labelled synthetic CSV recordings (3 and 2 engagements) and a noise-only one."""
    folder = tmp_path_factory.mktemp("detect")
    out = {}
    for name, n, seed in (("three.csv", 3, 21), ("two.csv", 2, 22)):
        trace = et.campaign(n, seed=seed, noise=0.1, spacing=10.0)
        write_csv(trace.recording, folder / name)
        out[name] = (folder / name, trace.truth)
    quiet = et.engagement_trace([], et.random_shapes(0, np.random.default_rng(0)),
                                duration=20.0, noise=0.2, seed=23)
    write_csv(quiet.recording, folder / "quiet.csv")
    out["quiet.csv"] = (folder / "quiet.csv", quiet.truth)
    return out


def _json(capsys, argv):
    code = main(argv)
    captured = capsys.readouterr()
    return code, json.loads(captured.out), captured.err


def test_json_table_matches_the_truth_and_the_api(files, capsys):
    paths = [str(files["three.csv"][0]), str(files["two.csv"][0])]
    code, out, err = _json(capsys, ["detect", *paths, "--json"])
    assert code == 0 and err == ""
    events = pd.DataFrame(out["events"])
    assert events["file"].tolist() == [paths[0]] * 3 + [paths[1]] * 2
    assert events["event"].tolist() == [0, 1, 2, 0, 1]
    truth = pd.concat([files["three.csv"][1], files["two.csv"][1]], ignore_index=True)
    np.testing.assert_allclose(events["onset_time"], truth["onset_time"], atol=5e-3)
    np.testing.assert_allclose(events["amplitude"], truth["amplitude_peak"], rtol=0.02)
    assert out["definition"] == "peak" and out["units"]["amplitude"] == "N·m"
    assert out["files"][paths[1]]["events"] == 2 and out["errors"] == []
    # the same numbers as the library call
    api = detect_campaign(paths)
    np.testing.assert_allclose(events["amplitude_peak"], api["amplitude_peak"], rtol=0, atol=0)


@pytest.mark.parametrize("definition", ["overshoot", "half_pp"])
def test_definition_option(files, capsys, definition):
    path = str(files["three.csv"][0])
    code, out, _ = _json(capsys, ["detect", path, "--definition", definition, "--json"])
    assert code == 0 and out["definition"] == definition
    events = pd.DataFrame(out["events"])
    np.testing.assert_allclose(events["amplitude"], events[f"amplitude_{definition}"], rtol=0)
    np.testing.assert_allclose(events["amplitude"],
                               files["three.csv"][1][f"amplitude_{definition}"], rtol=0.02)


def test_human_table_of_the_bundled_run(capsys):
    manifest = json.loads((BENCH / "manifest.json").read_text(encoding="utf-8"))
    e = next(e for e in manifest["engagements"] if e["file"] == "run-000.csv")
    code = main(["detect", str(BENCH / "run-000.csv")])
    out = capsys.readouterr().out
    assert code == 0
    lines = out.splitlines()
    assert lines[0].startswith("amplitude definition: peak")
    row = lines[3].split()
    assert row[0].endswith("run-000.csv") and row[1] == "0"
    assert float(row[2]) == pytest.approx(e["onset_time"], abs=5e-3)
    assert float(row[3]) == pytest.approx(e["sync_time"], abs=0.015)
    assert float(row[7]) == pytest.approx(e["amplitudes"]["meter_sensed"]["peak"], rel=0.02)
    assert len(lines) == 4  # one engagement in this file


def test_file_without_engagement_is_exit_0_and_says_so(files, capsys):
    path = str(files["quiet.csv"][0])
    assert main(["detect", path]) == 0
    out = capsys.readouterr().out
    assert f"{path}: no engagement found" in out and "no engagement found" in out.splitlines()[-1]
    code, data, err = _json(capsys, ["detect", path, "--json"])
    assert code == 0 and data["events"] == [] and data["files"][path]["events"] == 0
    assert "no engagement found" in err


def test_unreadable_files_exit_2_with_one_line(files, tmp_path, capsys):
    garbage = tmp_path / "garbage.csv"
    garbage.write_text("hello\nworld\n", encoding="utf-8")
    missing = tmp_path / "missing.csv"
    good = str(files["two.csv"][0])
    code = main(["detect", str(garbage), good, str(missing)])
    captured = capsys.readouterr()
    assert code == 2
    errs = captured.err.strip().splitlines()
    assert len(errs) == 2
    assert errs[0].startswith("clutchbench detect: error: ") and "garbage.csv" in errs[0]
    assert "missing.csv" in errs[1] and "No such file" in errs[1]
    assert good in captured.out  # the readable file is still listed
    # nothing readable: the error only, not "no engagement found" (nothing was looked at)
    assert main(["detect", str(missing)]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "missing.csv" in captured.err
    # a bad option for the file: one line too
    assert main(["detect", good, "--lowpass", "900"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "two.csv" in err[0] and "--lowpass cut-off" in err[0]


def test_csv_output_refuses_to_overwrite(files, tmp_path, capsys):
    path = str(files["three.csv"][0])
    out = tmp_path / "events.csv"
    assert main(["detect", path, "--csv", str(out)]) == 0
    assert "3 engagement(s) from 1 file(s)" in capsys.readouterr().out
    table = pd.read_csv(out)
    assert list(table.columns[:3]) == ["file", "event", "onset_time [s]"]
    assert "amplitude_peak [N·m]" in table.columns
    np.testing.assert_allclose(table["onset_time [s]"], files["three.csv"][1]["onset_time"],
                               atol=5e-3)
    before = out.read_bytes()
    assert main(["detect", path, "--csv", str(out)]) == 2
    err = capsys.readouterr().err
    assert "exists" in err and "--force" in err and out.read_bytes() == before
    out.write_text("mine\n", encoding="utf-8")
    assert main(["detect", path, "--csv", str(out), "--force"]) == 0
    assert pd.read_csv(out).shape[0] == 3
    # an unreadable input: nothing written
    out2 = tmp_path / "partial.csv"
    assert main(["detect", path, str(tmp_path / "nope.csv"), "--csv", str(out2)]) == 2
    assert not out2.exists()


def test_json_and_csv_are_exclusive(files, tmp_path, capsys):
    code = main(["detect", str(files["two.csv"][0]), "--json", "--csv", str(tmp_path / "x.csv")])
    assert code == 2
    assert "not allowed with argument" in capsys.readouterr().err


def test_a_file_too_short_to_search_is_one_error_line_and_the_others_are_listed(files, tmp_path,
                                                                                 capsys):
    """A file that reads but cannot be searched (too short, no numbers) is an input error of
    that file, like an unreadable one: the other files are still searched and listed (it
    used to abort the whole command with the first such file, hiding the good files' rows)."""
    from ingest import Recording

    short = tmp_path / "short.csv"
    t = np.arange(100) / 1000.0
    write_csv(Recording(pd.DataFrame({"torque": np.zeros(100)}, index=pd.Index(t, name="time")),
                        {"source": str(short)}), short)
    good = str(files["two.csv"][0])
    code = main(["detect", good, str(short)])
    captured = capsys.readouterr()
    assert code == 2
    errs = captured.err.strip().splitlines()
    assert len(errs) == 1 and "short.csv" in errs[0] and "too short" in errs[0]
    assert captured.out.count(good) == 2  # its two engagements are listed
    out = tmp_path / "events.csv"
    assert main(["detect", good, str(short), "--csv", str(out)]) == 2
    assert not out.exists()  # an incomplete table is not written


def test_csv_output_never_replaces_an_input_file(files, tmp_path, capsys):
    """``--csv OUT --force`` with OUT one of the recordings would replace the recording by its
    events table (it did); refused as ``convert`` refuses OUT == IN, whatever --force says."""
    src = tmp_path / "run.csv"
    src.write_bytes(files["two.csv"][0].read_bytes())
    before = src.read_bytes()
    assert main(["detect", str(src), "--csv", str(src), "--force"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "run.csv" in err[0] and "input" in err[0]
    assert src.read_bytes() == before


@pytest.mark.parametrize("argv", [["--window", "-1"], ["--window", "0"],
                                  ["--sensor-range", "0"], ["--lowpass", "-5"]])
def test_an_option_out_of_range_is_one_line_before_any_file_is_read(files, capsys, argv):
    """``--window -1`` ended in an IndexError traceback, ``--window 0`` in a LinAlgError, and
    ``--sensor-range 0`` flagged every sample clipped and measured 0 N·m; now one line
    naming the option as the command line spells it (it said 'sensor_range must be ...', the
    Python API's name), exit 2, said once however many files."""
    paths = [str(files["three.csv"][0]), str(files["two.csv"][0])]
    assert main(["detect", *paths, *argv]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in captured.err
    assert err[0].startswith(f"clutchbench detect: error: {argv[0]} must be "), err[0]
    assert "None" not in err[0]  # the API's default, which no flag gives
    assert captured.out == ""


def test_csv_output_naming_a_folder_says_so_before_the_work(files, tmp_path, capsys):
    """``--csv FOLDER`` said 'exists; pass --force to overwrite it', and with --force failed
    only after the whole search; now one line saying it is a folder, at once."""
    for extra in ([], ["--force"]):
        assert main(["detect", str(files["two.csv"][0]), "--csv", str(tmp_path), *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "folder" in err[0] and "--force" not in err[0]


def test_reading_options_read_a_file_whose_header_gives_no_unit(files, capsys, tmp_path):
    """A torque column headed 'MD1 Torque' with no unit anywhere cannot be read alone (the reader
    never guesses a unit); on the command line --unit (or --assume-si) and --channel say what
    ingest.read's units= / assume_si= / channels= say, and the table is that of the file with
    its units written out."""
    src = files["three.csv"][0]
    lines = src.read_text(encoding="utf-8").splitlines()
    names = [c.split(" [")[0] for c in lines[0].split(",")]
    assert names[:2] == ["time", "torque"], lines[0]
    bare = tmp_path / "bare.csv"
    head = ",".join([lines[0].split(",")[0], "MD1 Torque", *lines[0].split(",")[2:]])
    bare.write_text("\n".join([head, *lines[1:]]) +
                    "\n", encoding="utf-8")
    assert main(["detect", str(bare)]) == 2
    assert "MD1 Torque" in capsys.readouterr().err
    code, want, _ = _json(capsys, ["detect", str(src), "--json"])
    for extra in (["--unit", "MD1 Torque=N*m"], ["--assume-si"],
                  ["--channel", "torque=MD1 Torque", "--unit", "MD1 Torque=N·m"]):
        code, got, err = _json(capsys, ["detect", str(bare), "--json", *extra])
        assert code == 0, err
        assert len(got["events"]) == 3
        for a, b in zip(got["events"], want["events"]):
            assert a["amplitude"] == pytest.approx(b["amplitude"], rel=1e-12)
            assert a["onset_time"] == pytest.approx(b["onset_time"], abs=1e-12)
    code = main(["detect", str(bare), "--unit", "MD1 Torque"])
    assert code == 2 and "--unit 'MD1 Torque': expected SOURCE=UNIT" in capsys.readouterr().err


def test_detect_and_info_take_a_folder_as_report_does(files, capsys):
    """'detect DIR' and 'info DIR' said 'Is a directory' while report and validate read a
    campaign folder; they now read it the same way (its recordings, one per stem, in name
    order), with the same events as the files given one by one."""
    folder = files["three.csv"][0].parent
    names = sorted(str(p) for p, _ in files.values())
    code, by_folder, _ = _json(capsys, ["detect", str(folder), "--json"])
    assert code == 0
    code, by_file, _ = _json(capsys, ["detect", *names, "--json"])
    assert code == 0 and by_folder["events"] == by_file["events"]
    assert sorted(by_folder["files"]) == names
    code, summaries, _ = _json(capsys, ["info", str(folder), "--json"])
    assert code == 0 and sorted(s["source"] for s in summaries) == names
    empty = folder / "empty"
    empty.mkdir()
    assert main(["detect", str(empty)]) == 2
    assert "holds no recordings" in capsys.readouterr().err


def test_an_unknown_option_is_the_subcommands_usage_error_naming_it(files, capsys):
    """``detect x.csv --definiton peak`` printed the top-level usage ('clutchbench [-h]
    [--version] COMMAND ...'), which says nothing of detect's options; now detect's own usage
    and one error line naming the option, with the near miss, exit 2."""
    path = str(files["two.csv"][0])
    assert main(["detect", path, "--definiton", "peak"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith("usage: clutchbench detect ")
    errors = [line for line in captured.err.splitlines() if "error:" in line]
    assert errors == ["clutchbench detect: error: unknown option --definiton "
                      "(did you mean --definition?)"]
    # no suggestion that only shares the dashes (--out is not near --unit)
    assert main(["detect", path, "--out", "x.csv"]) == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert errors == ["clutchbench detect: error: unknown option --out"]
    # an extra word that is no option is named as argparse names it
    assert main(["montecarlo", "--n", "2", "stray"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: clutchbench montecarlo ")
    assert "clutchbench montecarlo: error: unrecognized arguments: stray" in err
    # an unknown option before the command stays the top-level parser's
    assert main(["--definiton", "detect", path]) == 2
    assert capsys.readouterr().err.startswith("usage: clutchbench [-h]")


def test_files_may_follow_options_as_for_info_and_convert(files, capsys):
    """``detect a.csv --definition peak b.csv`` was 'unrecognized arguments: b.csv' (argparse
    takes the positionals in one run), while info and convert take files after options; now
    the same table as with the files together."""
    a, b = str(files["three.csv"][0]), str(files["two.csv"][0])
    code, split, err = _json(capsys, ["detect", a, "--definition", "peak", b, "--json"])
    assert code == 0 and err == ""
    code, together, _ = _json(capsys, ["detect", a, b, "--json"])
    assert split == together and len(split["events"]) == 5


def test_the_cut_off_error_names_the_measured_rate_and_the_bound_it_checks(tmp_path, capsys):
    """On a file measured at 1000.0004 Hz the cut-off error said 'must lie in (0, 500) Hz' (the
    half rate to 6 digits) while --lowpass 500 passed and 500.0003 was refused; it names the
    measured rate and the bound the check uses."""
    import re

    rate = 1000.0004
    trace = et.engagement_trace([], et.random_shapes(0, np.random.default_rng(0)),
                                duration=3.0, rate=rate, noise=0.2, seed=1)
    path = tmp_path / "odd-rate.csv"
    write_csv(trace.recording, path)
    assert main(["detect", str(path), "--lowpass", "500.0003"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "odd-rate.csv" in lines[0] and str(rate) in lines[0], lines
    bound = float(re.search(r"= ([0-9.]+) Hz\)", lines[0]).group(1))
    assert bound == pytest.approx(rate / 2, rel=1e-9)
    assert 500 < bound < 500.0003  # what is refused is above it, what passes below
    assert main(["detect", str(path), "--lowpass", "500"]) == 0
