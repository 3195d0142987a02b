"""The readers' messages about their options read from both sides.

They named the API's keywords only (``channels= key 'x' is not a canonical channel``,
``time_column='x': no such column``, ``timezone=...``, ``start=nan``), which a user of the
command line cannot type, or the command-line flag only after a rewrite in the CLI. Each now
says in words what is wrong, then the keyword and the option it is given with, through
:func:`ingest.recording.option_text`: through ``clutchbench`` exit 2 and one line naming the
option, through the API the keyword.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

import ingest
from ingest.recording import COMMAND_LINE_OPTIONS, IngestError, option_text
from toolkit.cli import build_parser, main

DATA = Path(__file__).parent / "data"
PLAIN = DATA / "csv" / "plain_comma.csv"  # columns time, torque, speed drive, speed driven
MCAP = DATA / "mcap" / "json_single.mcap"
T0_NS = 1_700_000_000_000_000_000


def run(capsys, *argv) -> tuple[int, str]:
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    return code, err


# ---- files that make the readers refuse -----------------------------------------------------
def bare_csv(tmp: Path) -> Path:
    """No time column, no rate."""
    p = tmp / "bare.csv"
    p.write_text("Torque [N·m]\n1\n2\n3\n4\n", encoding="utf-8")
    return p


def clash_csv(tmp: Path) -> Path:
    """The header says kN·m, the units row N·m."""
    p = tmp / "clash.csv"
    p.write_text("time [s],torque [kN·m],speed drive [rpm]\ns,N·m,rpm\n0,1.5,100\n0.001,2,110\n",
                 encoding="utf-8")
    return p


def fall_csv(tmp: Path) -> Path:
    """Naive local times across the end of daylight-saving time."""
    p = tmp / "fall.csv"
    stamps = ["2024-10-27 02:59:59.998", "2024-10-27 02:59:59.999", "2024-10-27 02:00:00.000",
              "2024-10-27 02:00:00.001"]
    p.write_text("time,torque [N·m]\n" + "".join(f"{s},{k}\n" for k, s in enumerate(stamps)),
                 encoding="utf-8")
    return p


def second_clock_csv(tmp: Path) -> Path:
    """The torque on a second, slower time column (catman's multi-rate export)."""
    p = tmp / "clocks.csv"
    p.write_text("time [s],speed drive [rpm],time 2 [s],torque [N·m]\n"
                 "0,1,0,5\n0.001,1,0.002,6\n0.002,1,0.004,7\n0.003,1,,\n", encoding="utf-8")
    return p


def _mcap(path: Path, messages) -> Path:
    from mcap.writer import Writer

    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=4096)
        w.start()
        ids = {}
        for topic, log, payload, unit in messages:
            if topic not in ids:
                ids[topic] = w.register_channel(topic, "json", 0, metadata=unit)
            w.add_message(ids[topic], log_time=log, publish_time=log,
                          data=json.dumps(payload).encode())
        w.finish()
    return path


def two_clocks_mcap(tmp: Path) -> Path:
    """A torque at 1 kHz and a speed at 100 Hz on their own topics."""
    msgs = []
    for k in range(200):
        log = T0_NS + k * 1_000_000
        msgs.append(("/torque", log, {"torque": float(k)}, {"unit.torque": "N*m"}))
        if k % 10 == 0:
            msgs.append(("/speed", log, {"speed_drive": 300.0}, {"unit.speed_drive": "rpm"}))
    return _mcap(tmp / "two.mcap", msgs)


def ms_mcap(tmp: Path) -> Path:
    """Unix ms in a field named t."""
    return _mcap(tmp / "ms.mcap", [("/bench", T0_NS + k * 1_000_000,
                                    {"t": 1.7e12 + k, "torque": float(k)}, {"unit.torque": "N*m"})
                                   for k in range(40)])


def relative_mcap(tmp: Path) -> Path:
    """Payload time relative to the start (no absolute start time)."""
    return _mcap(tmp / "relative.mcap", [("/bench", T0_NS + k * 1_000_000,
                                          {"t": k / 1000, "torque": float(k)},
                                          {"unit.torque": "N*m"}) for k in range(40)])


def no_time_arrays_mcap(tmp: Path) -> Path:
    """Arrays of samples with no time array, no t0/dt and no rate."""
    return _mcap(tmp / "arrays.mcap", [("/bench", T0_NS + k * 10_000_000,
                                        {"torque": [float(k)] * 10}, {"unit.torque": "N*m"})
                                       for k in range(5)])


FILES = {"plain": lambda tmp: PLAIN, "mcap": lambda tmp: MCAP, "bare": bare_csv,
         "clash": clash_csv, "fall": fall_csv, "clocks": second_clock_csv,
         "two_clocks": two_clocks_mcap, "ms": ms_mcap, "arrays": no_time_arrays_mcap,
         "ambiguous": lambda tmp: DATA / "csv" / "bad_ambiguous_torque.csv",
         "no_torque": lambda tmp: DATA / "csv" / "bad_no_torque.csv",
         "no_unit": lambda tmp: DATA / "csv" / "bad_no_unit.csv",
         "unknown_unit": lambda tmp: DATA / "csv" / "bad_unknown_unit.csv"}

#: (file, command-line options, the same as ingest.read keywords, the words of the message,
#: what the command line's message names, what the API's names)
CASES = {
    "channel not canonical": (
        "plain", ["--channel", "x=torque"], {"channels": {"x": "torque"}},
        "'x' is not a canonical channel", "--channel x=torque", "channels={'x': 'torque'}"),
    "channel no such column": (
        "plain", ["--channel", "torque=MD2"], {"channels": {"torque": "MD2"}},
        "no column 'MD2' in the file", "--channel torque=MD2", "channels={'torque': 'MD2'}"),
    "one column for two channels": (
        "plain", ["--channel", "torque=torque", "--channel", "speed_drive=torque"],
        {"channels": {"torque": "torque", "speed_drive": "torque"}},
        "column 'torque' is given for two channels",
        "--channel torque=torque --channel speed_drive=torque",
        "channels={'torque': 'torque', 'speed_drive': 'torque'}"),
    "ambiguous torque": (
        "ambiguous", [], {}, "ambiguous torque channel", "--channel 'torque=Torque A'",
        "channels={'torque': 'Torque A'}"),
    "no torque": (
        "no_torque", [], {}, "no torque channel", "--channel torque=NAME",
        "channels={'torque': NAME}"),
    "no unit": (
        "no_unit", [], {}, "taken as torque but has no unit",
        "--unit 'torque=N·m') or take it as SI with assume_si=True (command line: --assume-si)",
        "units={'torque': 'N·m'} (command line: --unit 'torque=N·m') or take it as SI with "
        "assume_si=True"),
    "unknown unit": (
        "unknown_unit", [], {}, "unknown unit 'Nmx'", "--unit ", "units={"),
    "header and units row disagree": (
        "clash", [], {}, "the header says 'kN·m' but the units row says 'N·m'",
        "--unit torque=UNIT", "units={'torque': UNIT}"),
    "unit for no column": (
        "plain", ["--unit", "Momnet=kN*m"], {"units": {"Momnet": "kN*m"}},
        "no column 'Momnet' in the file", "--unit 'Momnet=kN*m'", "units={'Momnet': 'kN*m'}"),
    "no time column nor rate": (
        "bare", [], {}, "no time column and no sample rate", "--rate HZ) or the time column",
        "rate=HZ"),
    "torque on another clock": (
        "clocks", [], {}, "the torque column 'torque' is sampled on the time column 'time 2'",
        "--time-column 'time 2'", "time_column='time 2'"),
    "time column no such column": (
        "plain", ["--time-column", "zeit"], {"time_column": "zeit"},
        "no column 'zeit' in the file", "--time-column zeit", "time_column='zeit'"),
    "naive times across DST": (
        "fall", [], {}, "naive local times across the end of daylight-saving time",
        "--timezone Europe/Berlin", "timezone='Europe/Berlin'"),
    "DST of another zone": (
        "fall", ["--timezone", "America/New_York"], {"timezone": "America/New_York"},
        "are the times in another zone?", "--timezone ZONE", "timezone=ZONE"),
    "unknown zone": (
        "plain", ["--timezone", "Europe/Berln"], {"timezone": "Europe/Berln"},
        "unknown time zone 'Europe/Berln'", "--timezone Europe/Berln",
        "timezone='Europe/Berln'"),
    "text option for MCAP": (
        "mcap", ["--time-column", "t"], {"time_column": "t"}, "apply to text files",
        "(command line: --time-column)", "time_column="),
    "MCAP option for text": (
        "plain", ["--topic", "/x"], {"topics": ["/x"]}, "apply to MCAP files only",
        "(command line: --topic)", "topics="),
    "no such topic": (
        "mcap", ["--topic", "/nope"], {"topics": ["/nope"]}, "no topic '/nope' in the file",
        "--topic /nope", "topics=['/nope']"),
    "topics on two clocks": (
        "two_clocks", [], {}, "are not sampled at the same times", "--topic /torque",
        "topics=['/torque']"),
    "payload ms read as s": (
        "ms", [], {}, "past the year 2262 as Unix time", "--unit FIELD=ms",
        "units={FIELD: 'ms'}"),
    "arrays with no time": (
        "arrays", [], {}, "carries arrays of samples but neither a time", "--rate HZ",
        "rate=HZ"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_reader_error_names_the_option_on_the_command_line(capsys, tmp_path, case):
    file, argv, _, words, typed, _ = CASES[case]
    code, err = run(capsys, "info", FILES[file](tmp_path), *argv)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err
    assert words in lines[0] and typed in lines[0], lines[0]


@pytest.mark.parametrize("case", list(CASES))
def test_a_reader_error_names_the_keyword_in_the_api(tmp_path, case):
    file, _, options, words, _, keyword = CASES[case]
    with pytest.raises(IngestError) as caught:
        ingest.read(FILES[file](tmp_path), progress=False, **options)
    assert words in str(caught.value) and keyword in str(caught.value), str(caught.value)


@pytest.mark.parametrize("argv, words, typed", [
    (["--start", "nan"], "the window's start is NaN, not a time", "--start nan"),
    (["--end", "nan"], "the window's end is NaN, not a time", "--end nan"),
    (["--start", "inf"], "empty time window: it starts at +inf", "--start inf"),
    (["--end=-inf"], "empty time window: it ends at -inf", "--end -inf")])
def test_a_bad_window_names_the_option_on_the_command_line_and_in_the_api(capsys, tmp_path,
                                                                          argv, words, typed):
    code, err = run(capsys, "convert", MCAP, tmp_path / "out.csv", *argv)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and words in lines[0] and typed in lines[0], err
    name, _, value = " ".join(argv).lstrip("-").replace("=", " ").partition(" ")
    with pytest.raises(IngestError, match=re.escape(f"{words}, given with {name}="
                                                    f"{float(value)!r}")):
        ingest.read(MCAP, progress=False, **{name: float(value)})


def test_api_only_keywords_are_named_alone(tmp_path):
    """Keywords the command line has no option for: named as the API spells them, with no
    command-line part that could not be typed."""
    for options, words, keyword in [
            ({"format": "hdf5"}, "unknown format 'hdf5'", "format='hdf5'"),
            ({"axis": "w"}, "unknown vector axis 'w'", "axis='w'"),
            ({"reader": "fast"}, "unknown message reader 'fast'", "reader='fast'"),
            ({"start": "2024-01-01T00:00:00"}, "absolute window bound",
             "start=S (command line: --start S)")]:
        path = PLAIN if "format" in options else relative_mcap(tmp_path)
        with pytest.raises(IngestError) as caught:
            ingest.read(path, progress=False, **options)
        text = str(caught.value)
        assert words in text and keyword in text, text
        if "start" not in options:
            assert "command line" not in text, text
    with pytest.raises(IngestError) as caught:
        ingest.read_csv(PLAIN, time_column=7)
    # an index is the API's alone: the command line names the column
    assert "time column index 7, given with time_column=7, is out of range" in str(caught.value)
    assert "(command line: --time-column NAME)" in str(caught.value)


def test_a_writer_refusing_to_overwrite_names_force_both_ways(tmp_path):
    rec = ingest.read(PLAIN)
    for write, name in ((ingest.write_csv, "x.csv"), (ingest.write_mcap, "x.mcap")):
        (tmp_path / name).write_text("there\n", encoding="utf-8")
        with pytest.raises(FileExistsError, match=r"exists; overwrite it with force=True "
                                                  r"\(command line: --force\)"):
            write(rec, tmp_path / name)


def test_every_command_line_option_named_is_a_real_one():
    """ingest cannot import the command line, so it keeps the option names itself
    (COMMAND_LINE_OPTIONS): each must be an option of a subcommand that reads recordings."""
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    options = {name: {o for a in p._actions for o in a.option_strings}
               for name, p in sub.choices.items()}
    for keyword, flag in COMMAND_LINE_OPTIONS.items():
        users = [name for name, opts in options.items() if flag in opts]
        assert users, f"{keyword}: no subcommand has {flag}"
        if keyword != "force":  # a reading option: info reads recordings, convert windows them
            assert {"info", "convert"} & set(users), (keyword, users)


def test_option_text_quotes_for_the_shell_and_keeps_metavars_bare():
    from ingest.recording import Metavar

    assert option_text("channels", {"torque": "MD1 Torque", "speed_drive": None}) == (
        "channels={'torque': 'MD1 Torque', 'speed_drive': None} (command line: --channel "
        "'torque=MD1 Torque' --channel speed_drive=)")
    assert option_text("rate", Metavar("HZ")) == "rate=HZ (command line: --rate HZ)"
    assert option_text("sort", True) == "sort=True (command line: --sort)"
    assert option_text("encoding", "latin-1") == "encoding='latin-1'"
