"""``clutchbench info`` and ``clutchbench convert`` through ``toolkit.cli.main([...])``."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import ingest
from toolkit.cli import main

DATA = Path(__file__).parent / "data"
GOOD = sorted(p for p in DATA.rglob("*") if p.suffix in (".csv", ".tsv", ".txt", ".lvm", ".mcap")
              and not p.name.startswith(("bad_", "corrupt")))
BAD = sorted(p for p in DATA.rglob("*") if p.name.startswith(("bad_", "corrupt")))


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


# --------------------------------------------------------------------------------------------
# info
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("path", GOOD, ids=lambda p: p.name)
def test_info_summarises_every_good_file(capsys, path):
    code, out, err = run(capsys, "info", "--json", path)
    assert code == 0 and err == ""
    [s] = json.loads(out)
    rec = ingest.read(path, progress=False)
    assert s["source"] == str(path) and s["format"] == rec.meta["format"]
    assert s["samples"] == len(rec.data) and s["duration_s"] == pytest.approx(rec.duration)
    assert s["sha256"] == rec.meta["sha256"]
    assert set(s["channels"]) == set(rec.data.columns)
    assert "torque" in s["channels"]
    assert [i["kind"] for i in s["issues"]] == [i["kind"] for i in rec.meta["issues"]]


@pytest.mark.parametrize("path", BAD, ids=lambda p: p.name)
def test_info_on_a_bad_file_is_one_line_and_exit_2(capsys, path):
    code, out, err = run(capsys, "info", path)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith(f"clutchbench info: error: {path}")


def test_info_human_output_numbers(capsys):
    code, out, err = run(capsys, "info", DATA / "mcap" / "json_single.mcap")
    assert code == 0
    assert "(mcap, sha256 " in out
    assert "samples 400, duration 0.399 s, rate 1000 Hz stated / 1000 Hz measured, " \
           "start 2025-12-06T05:46:40+00:00" in out
    assert "time from payload 't'" in out
    row = next(line for line in out.splitlines() if line.startswith("speed_drive"))
    assert row.split()[:4] == ["speed_drive", "speed_drive", "rpm", "rad/s"]
    assert "no data issues found" in out


def test_info_lists_issues(capsys):
    code, out, _ = run(capsys, "info", DATA / "mcap" / "truncated.mcap",
                       DATA / "csv" / "gap_and_nan.csv")
    assert code == 0
    assert "truncated  byte 3867" in out
    assert "gap" in out and "nan_run" in out


def test_info_mixed_good_and_bad_files(capsys):
    good, bad = DATA / "csv" / "plain_comma.csv", DATA / "csv" / "bad_no_torque.csv"
    code, out, err = run(capsys, "info", "--json", good, bad)
    assert code == 2
    summaries = json.loads(out)
    assert summaries[0]["samples"] == 20
    assert summaries[1]["source"] == str(bad) and "no torque channel" in summaries[1]["error"]
    assert len(err.strip().splitlines()) == 1 and str(bad) in err


def test_info_sort_and_topics_options(capsys):
    code, _, err = run(capsys, "info", DATA / "csv" / "bad_backwards_time.csv")
    assert code == 2 and "line 14" in err
    code, out, _ = run(capsys, "info", "--json", "--sort", DATA / "csv" / "bad_backwards_time.csv")
    assert code == 0
    assert "sorted" in [i["kind"] for i in json.loads(out)[0]["issues"]]
    code, out, _ = run(capsys, "info", "--json", DATA / "mcap" / "ros2_float64.mcap",
                       "--topics", "/torque")
    assert code == 0 and list(json.loads(out)[0]["channels"]) == ["torque"]


def test_info_files_after_topic_options_are_files_not_topics(capsys, tmp_path):
    ros = DATA / "mcap" / "ros2_float64.mcap"
    other = tmp_path / "second.mcap"
    shutil.copy(ros, other)
    # a FILE after --topic / --topics is a file (nargs="+" used to swallow it as a topic)
    for opts in (["--topic", "/torque"], ["--topics", "/torque"]):
        code, out, err = run(capsys, "info", "--json", ros, *opts, other)
        assert code == 0 and err == ""
        a, b = json.loads(out)
        assert (a["source"], b["source"]) == (str(ros), str(other))
        assert list(a["channels"]) == list(b["channels"]) == ["torque"]
    # several topics: repeated or comma-separated give the same
    topics = ingest.read(ros, progress=False).meta["mcap"]["topics"]
    assert len(topics) >= 2
    names = sorted(topics)
    code, rep, _ = run(capsys, "info", "--json", "--topic", names[0], "--topic", names[1], ros)
    code2, comma, _ = run(capsys, "info", "--json", "--topics", ",".join(names[:2]), ros)
    assert code == code2 == 0
    assert json.loads(rep)[0]["channels"] == json.loads(comma)[0]["channels"]
    assert len(json.loads(rep)[0]["channels"]) == 2
    code, _, err = run(capsys, "info", ros, "--topic", "/nope")
    assert code == 2 and "no topic '/nope'" in err


def test_info_missing_file_and_bad_usage(capsys, tmp_path):
    code, _, err = run(capsys, "info", tmp_path / "nope.csv")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "nope.csv" in err
    code, _, _ = run(capsys, "info")  # argparse: FILE is required
    assert code == 2


def test_info_unknown_option_is_infos_usage_error(capsys):
    """info (positionals after options) with a mistyped option printed the top-level usage;
    now info's own, the option named with its near miss, exit 2."""
    code, out, err = run(capsys, "info", DATA / "csv" / "plain_comma.csv", "--tiemzone", "UTC")
    assert code == 2 and out == ""
    assert err.startswith("usage: clutchbench info ")
    assert [line for line in err.splitlines() if "error:" in line] == [
        "clutchbench info: error: unknown option --tiemzone (did you mean --timezone?)"]

# --------------------------------------------------------------------------------------------
# convert
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["plain_comma.csv", "semicolon_decimal_comma_latin1.csv",
                                  "labview.lvm", "catman_ascii.txt", "gap_and_nan.csv"])
def test_convert_csv_to_mcap_and_back_is_exact(capsys, tmp_path, name):
    src = DATA / "csv" / name
    original = ingest.read(src)
    mc, back = tmp_path / "rec.mcap", tmp_path / "back.csv"
    code, out, err = run(capsys, "convert", src, mc)
    assert code == 0 and err == ""
    assert out.strip() == (f"{src} ({original.meta['format']}, {len(original.data)} samples, "
                           f"{len(original.data.columns)} channels) -> {mc} (mcap)")
    via_mcap = ingest.read(mc, progress=False)
    pd.testing.assert_frame_equal(via_mcap.data, original.data, check_exact=True)
    assert via_mcap.meta["start_time"] == original.meta["start_time"]
    assert via_mcap.meta["derived_from"]["sha256"] == original.meta["sha256"]
    assert via_mcap.meta["issues"] == original.meta["issues"]
    code, _, _ = run(capsys, "convert", mc, back)
    assert code == 0
    pd.testing.assert_frame_equal(ingest.read(back).data, original.data, check_exact=True)


def test_convert_zstd_level(capsys, tmp_path):
    """--zstd-level reaches the writer (level 9 packs an hour-like noisy log tighter than the
    default -1; both read back exactly); a level zstd has not is exit 2 with one line."""
    rng = np.random.default_rng(11)
    n = 20_000
    src = tmp_path / "noisy.csv"
    pd.DataFrame({"time [s]": np.arange(n) / 1000, "torque [N·m]": rng.normal(20, 2, n)}
                 ).to_csv(src, index=False)
    fast, tight = tmp_path / "fast.mcap", tmp_path / "tight.mcap"
    assert run(capsys, "convert", src, fast)[0] == 0
    assert run(capsys, "convert", src, tight, "--zstd-level", "9")[0] == 0
    assert tight.stat().st_size < 0.97 * fast.stat().st_size
    for p in (fast, tight):
        pd.testing.assert_frame_equal(ingest.read(p, progress=False).data, ingest.read(src).data,
                                      check_exact=True)
    code, out, err = run(capsys, "convert", src, tmp_path / "bad.mcap", "--zstd-level", "30")
    assert code == 2 and "--zstd-level 30" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "bad.mcap").exists()


def test_convert_mcap_to_csv_dialects_and_window(capsys, tmp_path):
    src = DATA / "mcap" / "json_arrays.mcap"
    original = ingest.read(src, progress=False)
    for dialect in ("plain", "semicolon_decimal_comma", "header", "tab"):
        out = tmp_path / f"{dialect}.csv"
        assert run(capsys, "convert", src, out, "--dialect", dialect)[0] == 0
        pd.testing.assert_frame_equal(ingest.read(out).data, original.data, check_exact=True)
    # a .tsv is tab-separated without being told (it was written comma-separated)
    out = tmp_path / "out.tsv"
    assert run(capsys, "convert", src, out)[0] == 0
    assert out.read_text(encoding="utf-8").splitlines()[0].count("\t") == 3
    pd.testing.assert_frame_equal(ingest.read(out).data, original.data, check_exact=True)
    out = tmp_path / "window.mcap"
    assert run(capsys, "convert", src, out, "--start", "0.1", "--end", "0.2")[0] == 0
    rec = ingest.read(out, progress=False)
    np.testing.assert_allclose(rec.time, np.arange(100, 200) / 1000, atol=1e-12)
    np.testing.assert_array_equal(rec.torque, original.torque[100:200])


def test_convert_explicit_channels(capsys, tmp_path):
    src = DATA / "csv" / "bad_ambiguous_torque.csv"
    code, _, err = run(capsys, "convert", src, tmp_path / "x.mcap")
    assert code == 2 and "ambiguous torque channel" in err and "'Torque B'" in err
    code, _, _ = run(capsys, "convert", src, tmp_path / "x.mcap", "--channels",
                     "torque=Torque B")
    assert code == 0
    rec = ingest.read(tmp_path / "x.mcap", progress=False)
    assert rec.meta["channels"]["torque"]["source"] == "Torque B"
    assert "Torque A" in rec.data.columns
    code, _, err = run(capsys, "convert", src, tmp_path / "y.mcap", "--channels", "torque")
    assert code == 2 and "expected CANONICAL=SOURCE" in err
    # options before the positionals take one argument each: IN and OUT stay IN and OUT
    code, _, _ = run(capsys, "convert", "--channel", "torque=Torque B", src, tmp_path / "z.mcap")
    assert code == 0
    assert ingest.read(tmp_path / "z.mcap", progress=False).meta["channels"]["torque"][
        "source"] == "Torque B"


def test_convert_refuses_to_overwrite_without_force(capsys, tmp_path):
    src = DATA / "csv" / "plain_comma.csv"
    out = tmp_path / "out.mcap"
    out.write_bytes(b"precious")
    code, stdout, err = run(capsys, "convert", src, out)
    assert code == 2 and stdout == ""
    assert err.strip() == f"clutchbench convert: error: {out} exists; pass --force to overwrite it"
    assert out.read_bytes() == b"precious"
    code, _, _ = run(capsys, "convert", src, out, "--force")
    assert code == 0
    pd.testing.assert_frame_equal(ingest.read(out, progress=False).data, ingest.read(src).data,
                                  check_exact=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.mcap"]


def test_convert_bad_input_and_bad_output_name(capsys, tmp_path):
    code, _, err = run(capsys, "convert", DATA / "csv" / "bad_non_numeric.csv",
                       tmp_path / "x.mcap")
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "bad_non_numeric.csv: line 7, column 2" in err
    code, _, err = run(capsys, "convert", DATA / "csv" / "plain_comma.csv", tmp_path / "x.parquet")
    assert code == 2 and "cannot tell the output format" in err
    same = tmp_path / "same.csv"
    shutil.copy(DATA / "csv" / "plain_comma.csv", same)
    code, _, err = run(capsys, "convert", same, same, "--force")
    assert code == 2 and "output is the input file" in err
    assert list(tmp_path.iterdir()) == [same]


@pytest.mark.parametrize("kind", ["mcap", "csv"])
def test_convert_failure_leaves_no_partial_file(capsys, tmp_path, monkeypatch, kind):
    """A writer that dies half way: neither OUT nor a temporary file is left behind, and an
    existing OUT (with --force) is untouched."""
    import toolkit.cli.convert as convert

    def dying(rec, path, **kw):
        Path(path).write_bytes(b"half a file")
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(convert, "write_mcap" if kind == "mcap" else "write_csv", dying)
    out = tmp_path / f"out.{kind}"
    with pytest.raises(OSError):
        main(["convert", str(DATA / "csv" / "plain_comma.csv"), str(out)])
    assert list(tmp_path.iterdir()) == []
    out.write_bytes(b"old")
    with pytest.raises(OSError):
        main(["convert", str(DATA / "csv" / "plain_comma.csv"), str(out), "--force"])
    assert out.read_bytes() == b"old" and list(tmp_path.iterdir()) == [out]


def test_write_mcap_failure_leaves_no_partial_file(tmp_path, monkeypatch):
    """The file writer itself: an error after some chunks were written leaves nothing."""
    import ingest.mcap_file as mf
    import ingest.mcap_writer as im

    rec = ingest.read(DATA / "csv" / "plain_comma.csv")
    calls = {"n": 0}
    real = mf.MessageIndex.write

    def write(self, stream):  # the index after each chunk: fails after two chunks are out
        calls["n"] += 1
        if calls["n"] == 3:
            raise RuntimeError("disk gone")
        return real(self, stream)

    monkeypatch.setattr(mf.MessageIndex, "write", write)
    with pytest.raises(RuntimeError):
        im.write_mcap(rec, tmp_path / "x.mcap", block=2, chunk_size=64)
    assert calls["n"] == 3
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("suffix", [".mcap", ".csv"])
def test_outputs_get_the_mode_open_would_give(capsys, tmp_path, suffix):
    """Written through ingest.atomic.replace_atomically: 0o666 less the umask (mkstemp's
    temporary files were 0o600, so a renamed output was unreadable to the rest of a team)."""
    import os

    old = os.umask(0o022)
    try:
        src = DATA / "csv" / "plain_comma.csv"
        out = tmp_path / f"out{suffix}"
        assert run(capsys, "convert", src, out)[0] == 0
        direct = ingest.write_mcap(ingest.read(src), tmp_path / "direct.mcap")
    finally:
        os.umask(old)
    assert out.stat().st_mode & 0o777 == 0o644
    assert direct.stat().st_mode & 0o777 == 0o644
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([out.name, "direct.mcap"])


def test_info_and_convert_take_the_units_a_file_does_not_give(tmp_path, capsys):
    """A torque column with no unit anywhere is refused (exit 2, the column named); --unit states
    it (kN*m: converted to N·m), --assume-si takes it as N·m; convert writes what was read."""
    src = tmp_path / "bare.csv"
    src.write_text("time [s],Torque\n0,1.5\n0.001,2.5\n0.002,3.5\n0.003,4.5\n", encoding="utf-8")
    code, _, err = run(capsys, "info", str(src), "--json")
    assert code == 2 and "'Torque'" in err and "no unit" in err
    code, out, err = run(capsys, "info", str(src), "--json", "--unit", "Torque=kN*m")
    assert code == 0, err
    summary = json.loads(out)[0]
    assert summary["channels"]["torque"]["unit"] == "kN*m"
    assert summary["channels"]["torque"]["factor"] == 1000.0
    code, out, err = run(capsys, "convert", str(src), str(tmp_path / "x.mcap"), "--assume-si")
    assert code == 0, err
    rec = ingest.read(tmp_path / "x.mcap", progress=False)
    np.testing.assert_array_equal(rec.data["torque"].to_numpy(), [1.5, 2.5, 3.5, 4.5])
    code, _, err = run(capsys, "convert", str(src), str(tmp_path / "y.mcap"), "--unit", "Torque")
    assert code == 2 and "expected SOURCE=UNIT" in err and not (tmp_path / "y.mcap").exists()


@pytest.mark.parametrize("command", ["info", "detect"])
def test_a_text_only_option_for_an_mcap_file_is_one_line(capsys, command):
    """``--timezone`` (naive CSV times) given for an MCAP file reached read_mcap, which has no
    such parameter: a TypeError traceback, exit 1. Now one line naming the option, exit 2."""
    code, out, err = run(capsys, command, DATA / "mcap" / "json_single.mcap",
                         "--timezone", "Europe/Berlin")
    assert code == 2 and "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "json_single.mcap" in lines[0]
    assert "option(s) timezone= (command line: --timezone) apply to text files (CSV, LVM, " \
           "catman) only" in lines[0]


@pytest.mark.parametrize("argv, flags", [
    (["info", "{csv}", "--topic", "/x"], "topics= (command line: --topic)"),
    (["detect", "{csv}", "--topics", "/x,/y"], "topics= (command line: --topic)"),
    (["convert", "{csv}", "{out}", "--start", "1", "--end", "2"],
     "end= (command line: --end), start= (command line: --start)"),
    (["info", "{mcap}", "--time-column", "t", "--timezone", "Europe/Berlin"],
     "time_column= (command line: --time-column), timezone= (command line: --timezone)")])
def test_options_for_the_other_format_are_named_as_typed(capsys, tmp_path, argv, flags):
    """The refusal of options for the other format named ingest.read's keywords ('option(s)
    time_column, timezone apply to text files ...', 'option(s) topics apply to MCAP files
    only'), not the flags given; it names both now (ingest.recording.option_text)."""
    src = tmp_path / "x.csv"
    src.write_text("time [s],Torque [N*m]\n0,1\n0.001,2\n0.002,3\n0.003,4\n", encoding="utf-8")
    names = {"{csv}": str(src), "{out}": str(tmp_path / "y.mcap"),
             "{mcap}": str(DATA / "mcap" / "json_single.mcap")}
    code, _, err = run(capsys, *[names.get(a, a) for a in argv])
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err
    assert f"option(s) {flags} apply to " in lines[0], lines[0]


def test_rate_and_time_column_options_read_a_file_that_states_neither(capsys, tmp_path):
    """A CSV with no time column the reader knows and no rate in its header was refused with
    'pass rate=<Hz> or time_column=<name>', which the command line had no option for: the file
    could not be read from it at all. --rate and --time-column are now reading options, and the
    error names them."""
    bare = tmp_path / "bare.csv"
    bare.write_text("Torque [N·m]\n1\n2\n3\n4\n")
    code, _, err = run(capsys, "info", bare)
    assert code == 2 and "rate=HZ (command line: --rate HZ)" in err
    assert "time_column=NAME (command line: --time-column NAME)" in err
    code, out, _ = run(capsys, "info", bare, "--rate", "500", "--json")
    summary = json.loads(out)[0]
    assert summary["nominal_rate_hz"] == 500.0 and summary["duration_s"] == 3 / 500.0
    stamp = tmp_path / "stamp.csv"
    stamp.write_text("Stamp,Torque [N·m]\n0,1\n0.002,2\n0.004,3\n")
    code, out, _ = run(capsys, "info", stamp, "--time-column", "Stamp", "--json")
    summary = json.loads(out)[0]
    assert summary["samples"] == 3 and summary["measured_rate_hz"] == pytest.approx(500.0)
    for value in ("0", "-5", "nan", "fast"):
        code, _, err = run(capsys, "info", bare, "--rate", value)
        assert code == 2 and "--rate" in err and "Traceback" not in err


def test_info_says_in_words_what_a_file_does_not_state(capsys, tmp_path):
    """'rate - Hz stated / 1000 Hz measured, start -' read as a number with a unit; a rate or
    start the file does not give is now said so."""
    code, out, _ = run(capsys, "info", DATA / "csv" / "plain_comma.csv")
    assert code == 0
    assert "rate not stated / 1000 Hz measured, start not stated" in out
    one = tmp_path / "one.csv"
    one.write_text("time [s],torque [N·m]\n0,1\n")
    code, out, _ = run(capsys, "info", one)
    assert code == 0 and "rate not stated / none measured (one sample)" in out


@pytest.mark.parametrize("command", ["info", "detect"])
def test_an_empty_file_argument_is_an_error_not_the_current_folder(capsys, tmp_path,
                                                                   monkeypatch, command):
    """``info ""`` (``info "$FILE"`` with FILE unset) read every recording of the current
    folder, since Path("") is "."; now one line saying the argument is empty, exit 2."""
    (tmp_path / "a.csv").write_bytes((DATA / "csv" / "plain_comma.csv").read_bytes())
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, command, "")
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "an empty FILE argument" in lines[0]


@pytest.mark.parametrize("argv, word", [
    (["--channel", "torque=torque", "--channel", "torque=speed drive"], "--channel: 'torque'"),
    (["--channels", "torque=torque,torque=speed drive"], "--channel: 'torque'"),
    (["--unit", "torque=N*m", "--unit", "torque=kN*m"], "--unit: 'torque'")])
def test_a_reading_option_naming_one_column_twice_is_an_error(capsys, argv, word):
    """``--channel torque=torque --channel 'torque=speed drive'`` kept the later one: the
    torque read from the speed column, no word said. Two values for one key are now one line,
    exit 2; the same value twice is harmless."""
    path = DATA / "csv" / "plain_comma.csv"
    code, out, err = run(capsys, "info", path, *argv)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and word in lines[0] and "given twice" in lines[0]
    code, _, _ = run(capsys, "info", path, "--channel", "torque=torque", "--channel",
                     "torque=torque")
    assert code == 0


@pytest.mark.parametrize("argv, word", [
    (["out.mcap", "--zstd-level", "30"], "--zstd-level 30"),
    (["out.mcap", "--dialect", "tab"], "--dialect applies to CSV output"),
    (["out.csv", "--zstd-level", "9"], "--zstd-level applies to MCAP output")])
def test_convert_checks_its_output_options_before_reading(capsys, tmp_path, monkeypatch, argv,
                                                           word):
    """A bad --zstd-level was refused only after IN was read (a long wait for a large file), and
    --dialect for an MCAP OUT or --zstd-level for a CSV OUT were ignored without a word. Each is
    now one line before any reading."""
    import toolkit.cli.convert as convert

    def no_read(*args, **kwargs):
        raise AssertionError("read before the output options were checked")

    monkeypatch.setattr(convert, "read", no_read)
    code, out, err = run(capsys, "convert", DATA / "csv" / "plain_comma.csv",
                         tmp_path / argv[0], *argv[1:])
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and word in lines[0]
    assert not (tmp_path / argv[0]).exists()
