"""Adversarial, user's-eye cases for the readers: files as benches and exporters really write
them, each found wrong once (a silently wrong number, a traceback instead of a one-line error, an
error naming the wrong file). Each test failed before its fix."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import ingest
from ingest import IngestError
from toolkit.cli import main


def _write(tmp_path: Path, name: str, text: str, encoding: str = "utf-8") -> Path:
    p = tmp_path / name
    p.write_bytes(text.encode(encoding))
    return p


# --------------------------------------------------------------------------------------------
# CSV: units in the header
# --------------------------------------------------------------------------------------------
def test_unit_after_in_with_a_slash_is_the_whole_unit(tmp_path):
    # "Drehzahl Antrieb in U/min" was split at the slash: name "Drehzahl Antrieb in U", unit
    # "min", and 60 U/min came out as a channel of 3600 (seconds)
    p = _write(tmp_path, "in_units.csv", "Zeit in s;Drehmoment in kNm;Drehzahl Antrieb in U/min\n"
               "0;1,5;60\n0,001;2;120\n")
    rec = ingest.read(p)
    assert list(rec.data.columns) == ["torque", "speed_drive"]
    assert rec.meta["channels"]["speed_drive"]["unit"] == "U/min"
    np.testing.assert_allclose(rec.data["speed_drive"], [2 * math.pi, 4 * math.pi], rtol=1e-15)
    np.testing.assert_allclose(rec.data["torque"], [1500.0, 2000.0], rtol=1e-15)


# --------------------------------------------------------------------------------------------
# CSV: naive local timestamps across a DST change (timezone=)
# --------------------------------------------------------------------------------------------
def _iso_file(tmp_path, name, stamps):
    return _write(tmp_path, name, "time,torque [N·m]\n" +
                  "".join(f"{s},{k}\n" for k, s in enumerate(stamps)))


def test_naive_times_across_dst_start_keep_the_real_step(tmp_path):
    # Europe/Berlin, 2024-03-31: 01:59:59.999 CET is followed 1 ms later by 03:00:00.000 CEST.
    # Only the first stamp was localised, so the axis had a 3600 s hole ("3600000 samples
    # missing") in a file with none.
    p = _iso_file(tmp_path, "spring.csv", ["2024-03-31 01:59:59.998", "2024-03-31 01:59:59.999",
                                           "2024-03-31 03:00:00.000", "2024-03-31 03:00:00.001"])
    rec = ingest.read(p, timezone="Europe/Berlin")
    np.testing.assert_allclose(rec.data.index, [0.0, 0.001, 0.002, 0.003], atol=1e-12)
    assert rec.meta["issues"] == []
    assert rec.meta["start_time"] == "2024-03-31T00:59:59.998000+00:00"


def test_naive_times_across_dst_end_are_ordered_by_the_file(tmp_path):
    # 2024-10-27: the wall clock goes from 02:59:59.999 CEST back to 02:00:00.000 CET. This
    # was a ValueError traceback from pandas ("Cannot infer dst time").
    p = _iso_file(tmp_path, "fall.csv", ["2024-10-27 02:59:59.998", "2024-10-27 02:59:59.999",
                                         "2024-10-27 02:00:00.000", "2024-10-27 02:00:00.001"])
    rec = ingest.read(p, timezone="Europe/Berlin")
    np.testing.assert_allclose(rec.data.index, [0.0, 0.001, 0.002, 0.003], atol=1e-12)
    assert rec.meta["start_time"] == "2024-10-27T00:59:59.998000+00:00"
    assert rec.meta["time"]["timezone"] == "Europe/Berlin"


def test_naive_times_that_cannot_be_placed_are_a_clear_error(tmp_path):
    inside = _iso_file(tmp_path, "inside.csv", ["2024-10-27 02:30:00.000",
                                                "2024-10-27 02:30:00.001"])
    with pytest.raises(IngestError,
                       match=r"inside\.csv: (line 2: )?local times in Europe/Berlin cannot"):
        ingest.read(inside, timezone="Europe/Berlin")
    skipped = _iso_file(tmp_path, "skipped.csv", ["2024-03-31 02:30:00.000",
                                                  "2024-03-31 02:30:00.001"])
    with pytest.raises(IngestError, match=r"skipped\.csv: .*nonexistent"):
        ingest.read(skipped, timezone="Europe/Berlin")
    with pytest.raises(IngestError, match=r"inside\.csv: unknown time zone 'Mars/Olympus'"):
        ingest.read(inside, timezone="Mars/Olympus")


# --------------------------------------------------------------------------------------------
# CSV: a unit in the header and in a units row
# --------------------------------------------------------------------------------------------
def test_units_row_and_header_unit_must_agree(tmp_path):
    body = "0,1.5,100\n0.001,2,110\n"
    same = _write(tmp_path, "same.csv", "time [s],torque [Nm],speed drive [U/min]\n"
                  "s,N·m,rpm\n" + body)
    rec = ingest.read(same)
    np.testing.assert_array_equal(rec.data["torque"], [1.5, 2.0])
    # the two said kN·m and N·m: the row won silently, a factor 1000 either way
    clash = _write(tmp_path, "clash.csv", "time [s],torque [kN·m],speed drive [rpm]\n"
                   "s,N·m,rpm\n" + body)
    with pytest.raises(IngestError, match=r"clash\.csv: column 2 \('torque'\): the header says "
                       r"'kN·m' but the units row says 'N·m'"):
        ingest.read(clash)
    rec = ingest.read(clash, units={"torque": "kN·m"})  # the user settles it
    np.testing.assert_array_equal(rec.data["torque"], [1500.0, 2000.0])


# --------------------------------------------------------------------------------------------
# Units as exporters spell them
# --------------------------------------------------------------------------------------------
_LBF_FT = 0.45359237 * 9.80665 * 0.3048  # N·m, by the definitions of lb, g_n and ft
_LBF_IN = 0.45359237 * 9.80665 * 0.0254


@pytest.mark.parametrize("unit, kind, factor", [
    ("lbf-ft", "torque", _LBF_FT), ("ft-lbf", "torque", _LBF_FT), ("lb-ft", "torque", _LBF_FT),
    ("ft-lb", "torque", _LBF_FT), ("N-m", "torque", 1.0), ("kN-m", "torque", 1e3),
    ("daNm", "torque", 10.0), ("in-lbf", "torque", _LBF_IN), ("lbf-in", "torque", _LBF_IN),
    ("Ncm", "torque", 0.01), ("N-cm", "torque", 0.01),
    ("N-m/rad", "torsional_stiffness", 1.0),
    ("rev/min", "angular_speed", 2 * math.pi / 60), ("revs/min", "angular_speed",
                                                     2 * math.pi / 60),
])
def test_hyphenated_and_rev_units(unit, kind, factor):
    # each was "unknown unit" (pint reads a hyphen as a minus, knows no "rev"; "daNm" parsed
    # as deca-nanometre, a length)
    assert ingest.units.si_factor(unit, kind) == pytest.approx(factor, rel=1e-12)


def test_torque_in_lbf_ft_spelled_with_a_hyphen_is_read(tmp_path):
    p = _write(tmp_path, "lbfft.csv", "time [s],Torque [lbf-ft],n_out [rev/min]\n"
               "0,1,60\n0.001,2,60\n")
    rec = ingest.read(p)
    np.testing.assert_allclose(rec.data["torque"], [_LBF_FT, 2 * _LBF_FT], rtol=1e-12)
    np.testing.assert_allclose(rec.data["speed_driven"], 2 * math.pi, rtol=1e-12)


# --------------------------------------------------------------------------------------------
# MCAP: windows with infinite or NaN bounds
# --------------------------------------------------------------------------------------------
def _recording(n=3000, rate=1000.0, channels=True):
    t = np.arange(n) / rate
    df = pd.DataFrame({"torque": 100 * np.sin(t), "speed_drive": 10 * t, "speed_driven": 9 * t},
                      index=pd.Index(t, name="time"))
    chans = {k: {"si_unit": u} for k, u in ingest.CANONICAL_UNITS.items()} if channels else {}
    return ingest.Recording(df, {"source": "synthetic", "format": "csv", "nominal_rate": rate,
                                 "channels": chans, "issues": [], "processing": []})


@pytest.fixture(scope="module")
def small_mcap(tmp_path_factory):
    path = tmp_path_factory.mktemp("mcap") / "small.mcap"
    ingest.write_mcap(_recording(), path, block=100, chunk_size=8000)
    return path


@pytest.mark.parametrize("unindexed", [False, True])
def test_infinite_window_bounds_are_no_bound(small_mcap, tmp_path, unindexed):
    # --end inf / start=-inf were an OverflowError traceback (int(inf)) from the log-time map
    path = small_mcap
    if unindexed:  # cut before the summary: streamed, the window applied on the axis
        data = small_mcap.read_bytes()
        path = tmp_path / "cut.mcap"
        path.write_bytes(data[:len(data) - 2000])
    whole = ingest.read(path)
    for kw in ({"end": math.inf}, {"start": -math.inf}, {"start": -math.inf, "end": math.inf}):
        rec = ingest.read(path, **kw)
        assert rec.data.equals(whole.data), kw
    rec = ingest.read(path, start=1.0, end=math.inf)
    assert rec.data.equals(whole.data[whole.data.index >= 1.0])
    for kw in ({"start": math.nan}, {"end": math.nan}):
        with pytest.raises(IngestError, match=r"\.mcap: the window's (start|end) is NaN, not a "
                                              r"time, given with (start|end)=nan"):
            ingest.read(path, **kw)
    for kw in ({"start": math.inf}, {"end": -math.inf}):
        with pytest.raises(IngestError, match=r"\.mcap: empty time window"):
            ingest.read(path, **kw)


def test_cli_convert_end_inf_is_a_whole_read(small_mcap, tmp_path, capsys):
    out = tmp_path / "whole.csv"
    assert main(["convert", str(small_mcap), str(out), "--end", "inf"]) == 0
    assert len(ingest.read(out).data) == 3000
    assert main(["convert", str(small_mcap), str(tmp_path / "x.csv"), "--start", "nan"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "start is NaN, not a time" in err and "--start nan" in err
    assert not (tmp_path / "x.csv").exists()


# --------------------------------------------------------------------------------------------
# convert: where OUT cannot be written
# --------------------------------------------------------------------------------------------
def test_convert_into_a_missing_folder_or_onto_a_directory_names_out(small_mcap, tmp_path,
                                                                      capsys):
    # the errors named the temporary file (".x.csv.244a19bd.csv: No such file or directory")
    out = tmp_path / "nodir" / "x.csv"
    assert main(["convert", str(small_mcap), str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{out}: the folder {str(out.parent)!r} does not exist" in err
    assert ".x.csv." not in err and not out.parent.exists()
    folder = tmp_path / "d.csv"
    folder.mkdir()
    # said at once, with or without --force (without, it first said 'exists; pass --force')
    for force in ([], ["--force"]):
        assert main(["convert", str(small_mcap), str(folder), *force]) == 2
        err = capsys.readouterr().err
        assert f"{folder} is a folder; OUT is the name of the file" in err and ".d.csv." not in err
    assert list(folder.iterdir()) == [] and sorted(p.name for p in tmp_path.iterdir()) == ["d.csv"]


def test_write_mcap_of_a_recording_built_in_code_reads_back(tmp_path):
    # a Recording with no meta["channels"] (built in code, as write_csv accepts it) was
    # written with no unit for its canonical channels, and read_mcap refused the file
    rec = _recording(n=50, channels=False)
    path = ingest.write_mcap(rec, tmp_path / "built.mcap")
    back = ingest.read(path)
    assert back.data.equals(rec.data)
    assert {k: v["unit"] for k, v in back.meta["channels"].items()} == ingest.CANONICAL_UNITS


# --------------------------------------------------------------------------------------------
# MCAP: two clutchbench block channels in one file
# --------------------------------------------------------------------------------------------
def _two_block_topics(path, names_b):
    import json

    from mcap.writer import Writer

    from ingest.mcap_layouts import _BLOCK_HEAD, _BLOCK_MAGIC, BLOCK_ENCODING, BLOCK_SCHEMA

    def spec(cols):
        return json.dumps({"format": BLOCK_ENCODING, "byte_order": "little", "dtype": "float64",
                           "time": {"name": "time", "unit": "s"},
                           "columns": [{"name": n, "unit": u} for n, u in cols]}).encode()

    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start()
        ca = w.register_channel("/a", BLOCK_ENCODING,
                                w.register_schema(BLOCK_SCHEMA, BLOCK_ENCODING,
                                                  spec([("torque", "N·m")])))
        cb = w.register_channel("/b", BLOCK_ENCODING,
                                w.register_schema(BLOCK_SCHEMA, BLOCK_ENCODING, spec(names_b)))
        for k in range(5):
            t = (np.arange(100) + 100 * k) / 1000.0
            for ch, m, scale in ((ca, 1, 1.0), (cb, len(names_b), 2.0)):
                vals = np.tile((scale * t)[:, None], (1, m))
                payload = _BLOCK_HEAD.pack(_BLOCK_MAGIC, m, len(t)) + t.tobytes() + \
                    vals.T.tobytes()
                w.add_message(ch, log_time=int(t[0] * 1e9), publish_time=int(t[0] * 1e9),
                              data=payload)
        w.finish()
    return path


def test_two_block_topics_with_one_column_name_say_ambiguous(tmp_path):
    path = _two_block_topics(tmp_path / "two.mcap", [("torque", "N·m")])
    # said "no torque channel" while listing 'a.torque' [N·m] and 'b.torque' [N·m]
    with pytest.raises(IngestError, match=r"two\.mcap: ambiguous torque channel: 'a\.torque' "
                       r"\[N·m\], 'b\.torque' \[N·m\]"):
        ingest.read(path)
    rec = ingest.read(path, channels={"torque": "b.torque"})
    assert list(rec.data.columns) == ["torque", "a.torque"]
    np.testing.assert_array_equal(rec.data["torque"], 2 * rec.data["a.torque"])
    assert list(ingest.read(path, topics="/a").data.columns) == ["torque"]
    # distinct names: one recording of both topics, as before
    both = ingest.read(_two_block_topics(tmp_path / "ok.mcap", [("speed_drive", "rad/s")]))
    assert list(both.data.columns) == ["torque", "speed_drive"] and len(both.data) == 500


# --------------------------------------------------------------------------------------------
# CSV: one column of values
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("rows", [["1.5"], ["1.5", "2", "-0.0", "1e300"]])
def test_a_lone_torque_column_with_the_rate_in_the_preamble(tmp_path, rows):
    # "no data rows: the file has header text but no numbers (header only?)": a table of one
    # column was never taken as a table
    p = _write(tmp_path, "lone.csv", "Sample rate: 2 kHz\n\ntorque [kN·m]\n" +
               "".join(r + "\n" for r in rows))
    rec = ingest.read(p)
    expected = [1e3 * float(r) for r in rows]
    np.testing.assert_array_equal(rec.data["torque"], expected)
    assert np.signbit(rec.data["torque"].to_numpy()).tolist() == [str(r).startswith("-")
                                                                  for r in rows]
    np.testing.assert_allclose(rec.data.index, np.arange(len(rows)) / 2000.0, atol=0)
    assert rec.meta["nominal_rate"] == 2000.0


def test_integer_pairs_stay_two_columns(tmp_path):
    # the one-column reading must not take "0,100" for a decimal comma
    p = _write(tmp_path, "ints.csv", "time [ms],torque [N·m]\n0,100\n1,102\n2,104\n")
    rec = ingest.read(p)
    np.testing.assert_array_equal(rec.data["torque"], [100.0, 102.0, 104.0])
    np.testing.assert_allclose(rec.data.index, [0.0, 0.001, 0.002], rtol=1e-15)


def test_time_of_day_without_a_date_is_named(tmp_path):
    # was "the file has header text but no numbers (header only?)"
    p = _write(tmp_path, "tod.csv", "Zeit;Drehmoment [N·m]\n23:59:59,999;1,5\n00:00:00,000;2\n")
    with pytest.raises(IngestError, match=r"tod\.csv: line 2: time cell '23:59:59,999' is a "
                       r"time of day without a date"):
        ingest.read(p)


# --------------------------------------------------------------------------------------------
# CSV: errors that named the wrong problem
# --------------------------------------------------------------------------------------------
_TABLE = "time [s],torque [N·m],speed drive [rpm]\n" + \
    "".join(f"{i / 1000!r},{1.5 * i!r},{100 + i}\n" for i in range(6))


@pytest.mark.parametrize("rows", [6, 5000])  # within the sniffed 64 KiB, and beyond it
@pytest.mark.parametrize("tail", ["0.9,7.", "0.9"])
def test_a_last_row_cut_by_a_crash_is_named(tmp_path, rows, tail):
    # was "no time column and no sample rate in the header" (the cut row taken for the table
    # and the rows above it for its header) or "2 fields where the header has 3"
    body = "".join(f"{i / 1000!r},{1.5 * i!r},{100 + i}\n" for i in range(rows))
    p = _write(tmp_path, "cut.csv", "time [s],torque [N·m],speed drive [rpm]\n" + body + tail)
    with pytest.raises(IngestError, match=rf"cut\.csv: line {rows + 2}: the last row is cut off "
                       rf"\({tail.count(',') + 1} of 3 fields and no line end"):
        ingest.read(p)
    # the same rows with a line end are whole: read as they are
    whole = _write(tmp_path, "whole.csv", "time [s],torque [N·m],speed drive [rpm]\n" + body)
    assert len(ingest.read(whole).data) == rows
    unterminated = _write(tmp_path, "unterminated.csv", _TABLE.rstrip("\n"))
    assert len(ingest.read(unterminated).data) == 6


def test_utf16_text_is_not_called_binary(tmp_path):
    p = tmp_path / "excel_unicode.txt"
    p.write_bytes(_TABLE.replace(",", "\t").encode("utf-16"))
    with pytest.raises(IngestError, match=r"excel_unicode\.txt: UTF-16 text .*save it as UTF-8"):
        ingest.read(p)


def test_digit_grouping_is_named_as_such(tmp_path):
    # was "mixed decimal separators: '1.234,5' where line 2 has '1.234,5'"
    p = _write(tmp_path, "grouped.csv", "time [s];torque [N·m]\n0;1.234,5\n0,001;1.235,5\n")
    with pytest.raises(IngestError, match=r"grouped\.csv: line 2, column 2: '1\.234,5' has both "
                       r"'\.' and ','"):
        ingest.read(p)


def test_cr_only_line_ends_are_named(tmp_path):
    # was "the file has header text but no numbers (header only?)"
    p = _write(tmp_path, "mac.csv", _TABLE.replace("\n", "\r"))
    with pytest.raises(IngestError, match=r"mac\.csv: lines end in CR only"):
        ingest.read(p)


# --------------------------------------------------------------------------------------------
# catman: a rate row written in kHz
# --------------------------------------------------------------------------------------------
def test_catman_rate_row_in_khz_is_not_the_units_row(tmp_path):
    # "1 kHz" parses as a unit (pint: 1 * kHz), so the rate row was taken for the units row:
    # every channel "in 1 kHz", the time column lost ("no time column and no sample rate")
    src = Path(__file__).parent / "data" / "csv" / "catman_ascii.txt"
    text = src.read_bytes().decode("latin-1")
    assert "1000 Hz\t1000 Hz\t1000 Hz\t1000 Hz" in text
    p = _write(tmp_path, "catman_khz.txt",
               text.replace("1000 Hz\t1000 Hz\t1000 Hz\t1000 Hz", "1 kHz\t1 kHz\t1 kHz\t1 kHz"),
               encoding="latin-1")
    rec, ref = ingest.read(p), ingest.read(src)
    assert rec.data.equals(ref.data)
    assert rec.meta["nominal_rate"] == 1000.0
    assert {k: v["unit"] for k, v in rec.meta["channels"].items()} == \
        {"torque": "N·m", "speed_drive": "U/min", "speed_driven": "U/min"}


# --------------------------------------------------------------------------------------------
# Preamble rates (files without a time column take their axis from them)
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("line, rate", [
    ("Abtastrate;1;kHz", 1000.0),  # key;value;unit: the unit cell was ignored -> 1 Hz
    ("Abtastrate;1,0;kHz", 1000.0),
    ("Messintervall;1;ms", 1000.0),  # -> 1 s
    ("Abtastrate;1.000;Hz", 1000.0),  # digit grouping in a decimal-comma file -> 1 Hz
    ("Abtastrate: 2.000 Hz", 2000.0),
    ("Abtastrate;500;S/s", 500.0),
    ("Abtastrate;0,5;kHz", 500.0),
])
def test_semicolon_preamble_rates(tmp_path, line, rate):
    p = _write(tmp_path, "pre.csv", line + "\nDrehmoment [N·m];x [V]\n" +
               "".join(f"{k},5;{k}\n" for k in range(5)))
    rec = ingest.read(p)
    assert rec.meta["nominal_rate"] == pytest.approx(rate, rel=1e-12)
    np.testing.assert_allclose(rec.data.index, np.arange(5) / rate, rtol=1e-12)


@pytest.mark.parametrize("line, rate", [
    ("Sample rate: 500 S/s", 500.0),  # NI's unit: was "no sample rate in the header"
    ("Sample rate: 1000 samples/s", 1000.0),
    ("Sample rate: 2 kS/s", 2000.0),
    ("Sample rate: 1,000 Hz", 1000.0),  # digit grouping in a decimal-point file
    ("Sample interval: 0,001 s", 1000.0),  # a decimal comma (a leading 0 is no group)
    ("Sample rate: 1.000 Hz", 1.0),  # a decimal point in a decimal-point file
])
def test_comma_file_preamble_rates(tmp_path, line, rate):
    p = _write(tmp_path, "pre.csv", line + "\ntorque [N·m]\tx [V]\n" +
               "".join(f"{k}.5\t{k}\n" for k in range(5)))
    rec = ingest.read(p)
    assert rec.meta["nominal_rate"] == pytest.approx(rate, rel=1e-12)


# --------------------------------------------------------------------------------------------
# Infinite values: beyond float64, out of range in a binary stream
# --------------------------------------------------------------------------------------------
@pytest.mark.filterwarnings("error::RuntimeWarning")  # reported as an issue, not as a warning
def test_values_beyond_float64_are_reported(tmp_path):
    # the text marker "inf" was NaN and reported, but 1e309 (inf at the parse) and 1e307 kN·m
    # (inf in N·m) were inf with no word: one such sample makes a peak infinite
    p = _write(tmp_path, "ovf.csv", "time [s],torque [kN·m],x [V]\n0,1e307,1e309\n0.001,1,-1e309\n"
               "0.002,2,1e300\n")
    rec = ingest.read(p)
    np.testing.assert_array_equal(rec.data["torque"], [np.inf, 1e3, 2e3])
    np.testing.assert_array_equal(rec.data["x"], [np.inf, -np.inf, 1e300])
    assert [(i["kind"], i["channel"], i["count"], i["start"], i["end"])
            for i in rec.meta["issues"]] == [("infinite_value", "torque", 1, 0.0, 0.0),
                                             ("infinite_value", "x", 2, 0.0, 0.001)]
    # through MCAP and back: the same issues, not listed twice
    back = ingest.read(ingest.write_mcap(rec, tmp_path / "ovf.mcap"))
    assert back.data.equals(rec.data) and back.meta["issues"] == rec.meta["issues"]


@pytest.mark.filterwarnings("error::RuntimeWarning")
@pytest.mark.parametrize("window", [{}, {"start": 0.0, "end": 10.0}])
def test_infinite_samples_in_mcap_blocks_are_reported_and_kept(tmp_path, window):
    rec = _recording(n=500)
    data = rec.data.copy()
    torque = data["torque"].to_numpy().copy()
    torque[[10, 11, 300]] = [np.inf, -np.inf, np.inf]
    data["torque"] = torque
    path = ingest.write_mcap(ingest.Recording(data, dict(rec.meta)), tmp_path / "inf.mcap",
                             block=100, chunk_size=8000)
    back = ingest.read(path, **window)
    assert back.data.equals(data)  # kept bit for bit: write_mcap -> read_mcap is exact
    [issue] = [i for i in back.meta["issues"] if i["kind"] == "infinite_value"]
    assert issue["count"] == 3 and issue["start"] == 0.010 and issue["end"] == 0.300
    assert issue["channel"] == "torque"


def test_an_infinite_time_is_an_error_not_a_traceback(tmp_path):
    # 2e308 ms overflowed to inf: a ZeroDivisionError traceback from the rate
    p = _write(tmp_path, "tinf.csv", "time [ms],torque [N·m]\n0,1\n1e308,1\n2e308,2\n")
    with pytest.raises(IngestError, match=r"tinf\.csv: line 4: time is infinite"):
        ingest.read(p)


# --------------------------------------------------------------------------------------------
# CSV: blank rows that are not empty lines (Excel writes ";;" for a blank row)
# --------------------------------------------------------------------------------------------
_SEMI = "time [s];torque [N·m];speed drive [rpm]\n" + \
    "".join(f"{k / 1000};{1.5 * k};{100 + k}\n".replace(".", ",") for k in range(6))


@pytest.mark.parametrize("name, text", [
    ("trailing_rows.csv", _SEMI + ";;\n;;\n"),  # "header text but no numbers (header only?)"
    ("trailing_unterminated.csv", _SEMI + ";;\n;;"),
    ("short_blank_rows.csv", _SEMI + ";\n   \n\t\n"),  # "cannot parse the table: ..."
    ("blank_row_inside.csv", _SEMI.replace("0,003;", ";;\n0,003;")),  # "time is missing"
    ("blank_before_table.csv", "Abtastrate;1000;\n;;\n" + _SEMI),
])
def test_rows_of_delimiters_only_are_blank_lines(tmp_path, name, text):
    rec = ingest.read(_write(tmp_path, name, text))
    np.testing.assert_allclose(rec.data.index, np.arange(6) / 1000, rtol=1e-15)
    np.testing.assert_array_equal(rec.data["torque"], 1.5 * np.arange(6))
    assert [i for i in rec.meta["issues"] if i["kind"] != "rate_mismatch"] == []


def test_lines_named_after_blank_rows_are_the_files_lines(tmp_path):
    # a blank row before a bad cell / a marker: the line named is still the file's line
    text = _SEMI.replace("0,002;", ";;\n  \n0,002;").replace("4,5;", "OverRange;")
    rec = ingest.read(_write(tmp_path, "marker.csv", text))
    [marker] = [i for i in rec.meta["issues"] if i["kind"] == "error_marker"]
    assert marker["where"] == "line 7"  # header 1, rows on 2, 3, blanks 4, 5, then 6, 7
    bad = _SEMI.replace("0,002;", ";;\n0,002;").replace("4,5;", "4,5x;")
    with pytest.raises(IngestError, match=r"line 6, column 2 \('torque \[N·m\]'\): non-numeric "
                       r"cell '4,5x'"):
        ingest.read(_write(tmp_path, "bad.csv", bad))
    # a row of markers only is a sample (NaN), not a blank row
    rate = "Abtastrate;1000\nDrehmoment [N·m];x [V]\n1;2\nOverRange;OverRange\n3;4\n"
    rec = ingest.read(_write(tmp_path, "markers_only.csv", rate))
    np.testing.assert_array_equal(rec.data["torque"], [1.0, np.nan, 3.0])


# --------------------------------------------------------------------------------------------
# LVM: the Comment column holds text on some rows only
# --------------------------------------------------------------------------------------------
_LVM = Path(__file__).parent / "data" / "csv" / "labview.lvm"


def _lvm_with(tmp_path, name, edit):
    lines = _LVM.read_text(encoding="utf-8").split("\n")
    first = next(k for k, ln in enumerate(lines) if ln.startswith("X_Value")) + 1
    for k, suffix in edit.items():
        lines[first + k] += suffix
    p = tmp_path / name
    p.write_text("\n".join(lines), encoding="utf-8")
    return p


@pytest.mark.parametrize("edit", [
    {3: "\tclutch engaged"},  # "line 26: 5 fields where the header has 4"
    {0: "\tstart", 5: "\tsecond"},  # the first row has one: the others had one field too few
    {2: "\tnote\twith a tab"},
    dict.fromkeys(range(20), "\t"),  # every row with an empty comment: was a NaN 'Comment'
])
def test_lvm_comments_on_some_rows(tmp_path, edit):
    ref = ingest.read(_LVM)
    rec = ingest.read(_lvm_with(tmp_path, "comment.lvm", edit), sha256="eager")
    assert rec.data.equals(ref.data)
    assert rec.meta["issues"] == ref.meta["issues"]
    import hashlib
    assert rec.meta["sha256"] == hashlib.sha256(
        (tmp_path / "comment.lvm").read_bytes()).hexdigest()


def test_lvm_with_comments_still_names_a_bad_cell(tmp_path):
    p = _lvm_with(tmp_path, "bad.lvm", {3: "\tnote"})
    text = p.read_text(encoding="utf-8").replace("112,500000", "112,5x", 1)
    p.write_text(text, encoding="utf-8")
    with pytest.raises(IngestError, match=r"bad\.lvm: line 29, column 2 \('Torque'\): "
                       r"non-numeric cell '112,5x'"):
        ingest.read(p)


def test_lvm_comment_beyond_the_sniffed_head(tmp_path):
    text = _LVM.read_text(encoding="utf-8")
    head = text[:text.index("X_Value")]
    rows = [f"{k / 1000:.6f}\t{k * 0.5:.6f}\t{3000 + k:.6f}\t{2900 + k:.6f}".replace(".", ",")
            for k in range(6000)]
    rows[5000] += "\tlate comment"  # > 64 KiB into the file
    head = head.replace("Samples\t25\t25\t25", "Samples\t6000\t6000\t6000")
    p = tmp_path / "long.lvm"
    p.write_text(head + "X_Value\tTorque\tSpeed Drive\tSpeed Driven\tComment\n" +
                 "\n".join(rows) + "\n", encoding="utf-8")
    assert p.stat().st_size > 64 * 1024
    rec = ingest.read(p, sha256="eager")
    np.testing.assert_array_equal(rec.data["torque"], 0.5 * np.arange(6000))
    assert rec.meta["issues"] == []


# --------------------------------------------------------------------------------------------
# MCAP: cut before the first message
# --------------------------------------------------------------------------------------------
def test_mcap_cut_before_any_message_says_where(tmp_path, small_mcap):
    from ingest.mcap import MCAP_MAGIC
    data = small_mcap.read_bytes()
    for cut in (len(MCAP_MAGIC), 40):
        p = tmp_path / f"cut{cut}.mcap"
        p.write_bytes(data[:cut])
        # was "no messages before the damage", with no place
        with pytest.raises(IngestError, match=rf"cut{cut}\.mcap: no messages before the damage "
                           rf"at byte \d+ \(the file is cut off"):
            ingest.read(p)


# --------------------------------------------------------------------------------------------
# CSV: ISO 8601 with a decimal comma, and date-time forms that are not read
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("zone, start", [("", "2024-05-14T10:21:33+00:00"),
                                         ("+01:00", "2024-05-14T09:21:33+00:00"),
                                         ("Z", "2024-05-14T10:21:33+00:00")])
def test_iso_times_with_a_decimal_comma(tmp_path, zone, start):
    # ISO 8601 allows "10:21:33,001"; the ',' split the time in two ("line 2, column 2
    # ('column 2'): non-numeric cell '000;1'")
    rows = "".join(f"2024-05-14T10:21:33,{k:03d}{zone};{k},5\n" for k in range(4))
    rec = ingest.read(_write(tmp_path, "iso_comma.csv", "Zeit;Drehmoment [N·m]\n" + rows))
    np.testing.assert_allclose(rec.data.index, [0.0, 0.001, 0.002, 0.003], atol=1e-12)
    np.testing.assert_array_equal(rec.data["torque"], [0.5, 1.5, 2.5, 3.5])
    assert rec.meta["start_time"] == start
    bad = rows.replace(f"33,002{zone}", f"33,002x{zone}")
    with pytest.raises(IngestError, match=r"iso_bad\.csv: line 4: '2024-05-14T10:21:33,002x"):
        ingest.read(_write(tmp_path, "iso_bad.csv", "Zeit;Drehmoment [N·m]\n" + bad))


@pytest.mark.parametrize("cell", ["2024/05/14 10:21:33.000", "14.05.2024 10:21:33,000",
                                  "2024-05-14T10:21:33.000+01"])
def test_other_date_time_forms_are_named(tmp_path, cell):
    # "no data rows: the file has header text but no numbers (header only?)"
    p = _write(tmp_path, "dt.csv", f"Zeit;Drehmoment [N·m]\n{cell};1\n{cell};2\n")
    with pytest.raises(IngestError, match=r"dt\.csv: line 2: time cell .* is a date and time in "
                       r"a form not read"):
        ingest.read(p)


def test_a_file_of_delimiters_only_is_empty(tmp_path):
    # was "the file has header text but no numbers (header only?)": there is no header
    with pytest.raises(IngestError, match=r"delims\.csv: file is empty \(blank lines and "
                       r"delimiters only\)"):
        ingest.read(_write(tmp_path, "delims.csv", ";;;\r\n;;;\r\n\r\n"))


# --------------------------------------------------------------------------------------------
# MCAP JSON: arrays of samples with their own time array
# --------------------------------------------------------------------------------------------
def test_json_arrays_with_a_time_array_need_no_rate(tmp_path):
    # {"t": [...], "torque": [...]} without dt or rate= was a TypeError traceback (1.0 / None)
    import json

    from mcap.writer import Writer

    path = tmp_path / "arrays.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start()
        cid = w.register_channel("/bench", "json", 0, metadata={"unit.torque": "N*m"})
        for k in range(0, 40, 10):
            w.add_message(cid, log_time=10**9 + k * 10**6, publish_time=0, data=json.dumps(
                {"t": [j / 1000 for j in range(k, k + 10)],
                 "torque": [float(j) for j in range(k, k + 10)]}).encode())
        w.finish()
    rec = ingest.read(path, progress=False)
    np.testing.assert_allclose(rec.data.index, np.arange(40) / 1000, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(rec.data["torque"], np.arange(40.0))
    assert rec.meta["time_source"] == "payload 't'"


# --------------------------------------------------------------------------------------------
# Time fields and columns that state their unit in the name (time_ms, t [ms], timestamp_ns)
# --------------------------------------------------------------------------------------------
_T0_NS = 1_700_000_000_000_000_000


def _json_mcap(path, key, times, *, arrays=False, metadata=None):
    import json

    from mcap.writer import Writer

    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start()
        cid = w.register_channel("/bench", "json", 0,
                                 metadata={"unit.torque": "N*m", **(metadata or {})})
        if arrays:
            for k in range(0, len(times), 10):
                w.add_message(cid, log_time=_T0_NS + k * 1_000_000, publish_time=0,
                              data=json.dumps({key: times[k:k + 10],
                                               "torque": list(map(float, range(k, k + 10)))
                                               }).encode())
        else:
            for k, t in enumerate(times):
                w.add_message(cid, log_time=_T0_NS + k * 1_000_000, publish_time=0,
                              data=json.dumps({key: t, "torque": float(k)}).encode())
        w.finish()
    return path


@pytest.mark.parametrize("key, scale", [("time_ms", 1.0), ("t [ms]", 1.0), ("t_ms", 1.0),
                                        ("time_us", 1e3), ("time", 1e-3)])
@pytest.mark.parametrize("arrays", [False, True])
def test_json_time_fields_in_ms_and_us(tmp_path, key, scale, arrays):
    # "time_ms" was read as seconds (an axis 1000 times too long, 1 Hz); "t [ms]" and "t_ms"
    # were not taken for time at all
    times = [k * scale for k in range(40)]
    path = _json_mcap(tmp_path / "t.mcap", key, times, arrays=arrays)
    rec = ingest.read(path, progress=False)
    np.testing.assert_allclose(rec.data.index, np.arange(40) / 1000, rtol=1e-12, atol=1e-15)
    assert list(rec.data.columns) == ["torque"]
    assert rec.meta["time_source"] == f"payload {key!r}"
    assert rec.meta["measured_rate"] == pytest.approx(1000.0, rel=1e-9)


def test_json_time_field_unit_declared_in_the_channel_metadata(tmp_path):
    path = _json_mcap(tmp_path / "t.mcap", "t", [float(k) for k in range(40)],
                      metadata={"unit.t": "ms"})
    rec = ingest.read(path, progress=False)
    np.testing.assert_allclose(rec.data.index, np.arange(40) / 1000, rtol=1e-12, atol=1e-15)


def test_json_unix_time_in_ns(tmp_path):
    # "timestamp_ns": an OutOfBoundsDatetime traceback (ns read as s, then as Unix time)
    path = _json_mcap(tmp_path / "ns.mcap", "timestamp_ns",
                      [_T0_NS + k * 1_000_000 for k in range(40)])
    rec = ingest.read(path, progress=False)
    np.testing.assert_allclose(rec.data.index, np.arange(40) / 1000, atol=1e-6)  # float64 ns
    assert rec.meta["start_time"] == "2023-11-14T22:13:20+00:00"


def test_protobuf_time_field_in_ms(tmp_path):
    from google.protobuf import descriptor_pb2, descriptor_pool
    from google.protobuf.message_factory import GetMessageClass
    from mcap.writer import Writer
    from mcap_protobuf.schema import register_schema

    pool = descriptor_pool.DescriptorPool()
    fd = descriptor_pb2.FileDescriptorProto(name="t_ms.proto", package="adv", syntax="proto3")
    m = fd.message_type.add(name="Sample")
    F = descriptor_pb2.FieldDescriptorProto
    m.field.add(name="time_ms", number=1, type=F.TYPE_DOUBLE, label=F.LABEL_OPTIONAL)
    m.field.add(name="torque", number=2, type=F.TYPE_DOUBLE, label=F.LABEL_OPTIONAL)
    pool.Add(fd)
    cls = GetMessageClass(pool.FindMessageTypeByName("adv.Sample"))
    path = tmp_path / "pb.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start()
        cid = w.register_channel("/pb", "protobuf", register_schema(w, cls),
                                 metadata={"unit.torque": "N·m"})
        for k in range(40):
            w.add_message(cid, _T0_NS + k * 1_000_000,
                          cls(time_ms=float(k), torque=float(k)).SerializeToString(), 0)
        w.finish()
    rec = ingest.read(path, progress=False)
    np.testing.assert_allclose(rec.data.index, np.arange(40) / 1000, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("name, step", [("t_ms", 1), ("t_s", 0.001), ("time_ns", 1_000_000),
                                        ("time_us", 1000)])
def test_csv_time_columns_named_with_their_unit(tmp_path, name, step):
    # "t_ms" / "t_s" were no time column ("no time column and no sample rate"); "time_ns" was
    # taken as seconds (unit_assumed), 1e6 s per sample
    rows = "".join(f"{k * step!r},{k}\n" for k in range(5))
    rec = ingest.read(_write(tmp_path, "t.csv", f"{name},torque [N·m]\n" + rows))
    np.testing.assert_allclose(rec.data.index, np.arange(5) / 1000, rtol=1e-12, atol=1e-15)
    assert "unit_assumed" not in rec.meta["time"]


def test_catman_rate_row_with_digit_grouping(tmp_path):
    # "1.000 Hz" in a decimal-comma catman export is 1000 Hz (it was 1 Hz: a stated rate 1000
    # times too low, and a rate_mismatch issue against the file's own time column)
    src = Path(__file__).parent / "data" / "csv" / "catman_ascii.txt"
    text = src.read_bytes().decode("latin-1").replace(
        "1000 Hz\t1000 Hz\t1000 Hz\t1000 Hz", "1.000 Hz\t1.000 Hz\t1.000 Hz\t1.000 Hz")
    rec = ingest.read(_write(tmp_path, "catman_grouped.txt", text, encoding="latin-1"))
    assert rec.meta["nominal_rate"] == 1000.0 and rec.meta["issues"] == []


# --------------------------------------------------------------------------------------------
# CSV: a Unix-time column (a logger writing time.time())
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("head, t0, step, atol", [
    ("timestamp [ms]", 1715682093000, 1, 0.0),  # integer ms: exact
    ("time_us", 1715682093000000, 1000, 0.0),
    ("timestamp [s]", 1715682093.0, 0.001, 3e-7),  # float64 s at 1.7e9: ulp 2.4e-7 s
])
def test_unix_time_column_gives_the_start_time(tmp_path, head, t0, step, atol):
    # the axis was kept at 1.7e9 s and the start time lost (None), though the MCAP reader
    # takes such times as Unix time
    rows = "".join(f"{t0 + k * step!r},{k}\n" for k in range(5))
    rec = ingest.read(_write(tmp_path, "unix.csv", f"{head},torque [N·m]\n" + rows))
    assert rec.meta["start_time"] == "2024-05-14T10:21:33+00:00"
    assert rec.meta["time"]["form"] == "unix"
    np.testing.assert_allclose(rec.data.index, np.arange(5) / 1000, rtol=0, atol=atol)
    back = ingest.read(ingest.write_csv(rec, tmp_path / "back.csv", dialect="header"))
    assert back.meta["start_time"] == rec.meta["start_time"] and back.data.equals(rec.data)


def test_a_time_beyond_datetime64_stays_relative(tmp_path):
    # 1e17 s is no Unix time pandas can hold: an OutOfBoundsDatetime traceback once Unix
    # times were recognised
    rec = ingest.read(_write(tmp_path, "far.csv", "time [s],torque [N·m]\n1e17,1\n"
                             "1.0000000000000001e17,2\n1.0000000000000003e17,3\n"))
    assert rec.meta["start_time"] is None and rec.meta["time"]["form"] == "relative"
    assert rec.data.index[0] == 1e17


def test_json_unix_ms_read_as_seconds_is_a_clear_error(tmp_path):
    # {"t": 1.7e12} (Unix ms in a field named t): an OutOfBoundsDatetime traceback
    times = [1_700_000_000_000.0 + k for k in range(40)]
    path = _json_mcap(tmp_path / "ms.mcap", "t", times)
    for kw in ({}, {"start": 0.0, "end": 0.01}):
        with pytest.raises(IngestError, match=r"ms\.mcap: payload time 1\.7e\+12 s is past the "
                           r"year 2262 as Unix time: is it in ms"):
            ingest.read(path, progress=False, **kw)
    rec = ingest.read(path, progress=False, units={"t": "ms"})  # the fix the message gives
    # scaled to float64 s before the shift: 1.7e9 s carries a 2.4e-7 s ulp
    np.testing.assert_allclose(rec.data.index, np.arange(40) / 1000, atol=3e-7)
    assert rec.meta["start_time"] == "2023-11-14T22:13:20+00:00"


# --------------------------------------------------------------------------------------------
# CSV: two columns whose names differ only in the unit
# --------------------------------------------------------------------------------------------
def test_columns_that_differ_only_in_their_unit(tmp_path):
    # "column name 'Torque' appears twice": a file with Torque [N·m] and Torque [kN·m] (two
    # ranges of one meter) could not be read at all, not even with channels=
    p = _write(tmp_path, "two.csv", "time [s],Torque [N·m],Torque [kN·m],n_in [rpm],"
               "n_in [rad/s]\n0,1,0.001,60,6.25\n0.001,2,0.002,60,6.25\n")
    with pytest.raises(IngestError, match=r"two\.csv: ambiguous torque channel: 'Torque \[N·m\]' "
                       r"\[N·m\], 'Torque \[kN·m\]' \[kN·m\]"):
        ingest.read(p)
    rec = ingest.read(p, channels={"torque": "Torque [kN·m]", "speed_drive": "n_in [rad/s]"})
    assert list(rec.data.columns) == ["torque", "speed_drive", "Torque", "n_in"]
    np.testing.assert_allclose(rec.data["torque"], [1.0, 2.0], rtol=1e-15)
    np.testing.assert_allclose(rec.data["n_in"], 2 * math.pi, rtol=1e-15)  # 60 rpm, in rad/s
    assert rec.meta["channels"]["n_in"]["source"] == "n_in [rpm]"
    assert rec.meta["channels"]["Torque"]["source"] == "Torque [N·m]"
    # the same header twice stays an error
    with pytest.raises(IngestError, match=r"column name 'temp' appears twice"):
        ingest.read(_write(tmp_path, "dup.csv", "time [s],torque [N·m],temp,temp\n0,1,1,2\n"))


def test_naive_times_across_dst_end_without_a_zone_say_which_option_places_them(tmp_path):
    """Without timezone= the repeated hour is a step back of 3600 s: the error says it looks
    like the end of daylight-saving time and names timezone= (not the shared check's
    'pass sort=True', which would interleave the two hours); with the zone it reads, and a
    file that goes back by other amounts keeps the shared message."""
    stamps = ["2024-10-27 02:59:59.998", "2024-10-27 02:59:59.999", "2024-10-27 02:00:00.000",
              "2024-10-27 02:00:00.001"]
    p = _iso_file(tmp_path, "fall.csv", stamps)
    with pytest.raises(IngestError, match=r"fall\.csv.*steps back by 3600 s: naive local times "
                                          r"across the end of daylight-saving time\? .*timezone="):
        ingest.read(p)
    assert len(ingest.read(p, timezone="Europe/Berlin").data) == 4
    q = _iso_file(tmp_path, "back.csv", ["2024-10-27 02:00:00.010", "2024-10-27 02:00:00.000",
                                         "2024-10-27 02:00:00.020"])
    with pytest.raises(IngestError, match="pass sort=True"):
        ingest.read(q)
    assert len(ingest.read(q, sort=True).data) == 3


@pytest.mark.parametrize("fmt", ["csv", "mcap"])
def test_float_unix_seconds_measure_the_rate_the_clock_has(tmp_path, fmt):
    """Time as float Unix seconds (1.7e9 s: float64 resolves 0.24 us there). The 1 ms steps
    come out as 0.99993 or 1.00017 ms, and 1 / their median read 1000.07 Hz for a 1 kHz log;
    1 / the mean step over the span is exact to the stamps' resolution over the record."""
    t = 1.7e9 + np.arange(20_000) / 1000.0
    steps = np.unique(np.diff(t))
    assert len(steps) > 1 and abs(1 / np.median(np.diff(t)) - 1000) > 0.05  # the old reading
    torque = np.random.default_rng(3).normal(5.0, 0.2, len(t))
    path = tmp_path / "unix.csv"
    pd.DataFrame({"time": t, "torque [N*m]": torque}).to_csv(path, index=False,
                                                              float_format="%.6f")
    rec = ingest.read(path, progress=False)
    if fmt == "mcap":
        rec = ingest.read(ingest.write_mcap(rec, tmp_path / "unix.mcap"), progress=False)
    assert rec.meta["measured_rate"] == pytest.approx(1000.0, rel=1e-7)
    assert not [i for i in rec.meta["issues"] if i["kind"] in ("gap", "time_jitter")]


def test_measured_rate_leaves_gaps_out_of_the_mean():
    """A 1 kHz clock with a 0.5 s hole, and a jittered one (+-0.3 steps) with a 20-sample hole:
    the rate is that of the samples either side, the holes left out."""
    from ingest.data_checks import measured_rate

    t = np.concatenate([np.arange(10_000), 10_500 + np.arange(10_000)]) / 1000.0
    assert measured_rate(t) == pytest.approx(1000.0, rel=1e-12)
    rng = np.random.default_rng(4)
    steps = 1e-3 * (1 + rng.uniform(-0.3, 0.3, 30_000))
    steps[12_345] = 0.021
    t = np.concatenate([[0.0], np.cumsum(steps)])
    expected = 1.0 / np.mean(np.delete(steps, 12_345))
    assert measured_rate(t) == pytest.approx(expected, rel=1e-12)


def test_a_stiffness_column_is_not_taken_as_the_torque(tmp_path):
    """'Kt [N·m/rad]' beside a speed: pint converts N·m/rad to N·m (the radian is
    dimensionless), and the stiffness was read as the torque without a word; beside a torque it
    was kept labelled N·m."""
    alone = tmp_path / "k.csv"
    alone.write_text("time [s];Kt [N·m/rad];Speed [rpm]\n0;5000;1\n0.001;5000;1\n0.002;5000;1\n",
                     encoding="utf-8")
    with pytest.raises(IngestError, match="no torque channel"):
        ingest.read(alone)
    with pytest.raises(IngestError, match="not a unit of torque"):
        ingest.read(alone, channels={"torque": "Kt"})
    beside = tmp_path / "kt.csv"
    beside.write_text("time [s];Torque [N·m];Kt [N·m/rad]\n0;1;5000\n0.001;2;5000\n0.002;3;5000\n",
                      encoding="utf-8")
    rec = ingest.read(beside)
    assert rec.data["torque"].tolist() == [1.0, 2.0, 3.0]
    assert rec.meta["channels"]["Kt"]["si_unit"] != "N·m"


@pytest.mark.parametrize("window", [{}, {"start": 0.5, "end": 0.6}])
def test_two_topics_on_different_clocks_are_an_error_saying_what_was_counted(tmp_path, window):
    """A torque at 1 kHz and a speed at 100 Hz on their own topics cannot share one axis: the
    error says so and how to read them apart; in a windowed read the counts are of the chunks
    decoded for the window, and the message says that rather than passing them off as the
    file's or the window's."""
    import json

    from mcap.writer import Writer

    path = tmp_path / "two.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=4096)
        w.start()
        ct = w.register_channel("/torque", "json", 0, metadata={"unit.torque": "N*m"})
        cs = w.register_channel("/speed", "json", 0, metadata={"unit.speed_drive": "rpm"})
        for k in range(1000):
            log = _T0_NS + k * 1_000_000
            w.add_message(ct, log_time=log, publish_time=log,
                          data=json.dumps({"torque": float(k)}).encode())
            if k % 10 == 0:
                w.add_message(cs, log_time=log, publish_time=log,
                              data=json.dumps({"speed_drive": 300.0}).encode())
        w.finish()
    with pytest.raises(IngestError, match="not sampled at the same times; read them one at a "
                                          "time, as with topics") as err:
        ingest.read(path, progress=False, **window)
    assert ("in the chunks read for the window" in str(err.value)) == bool(window)
    assert "'/torque' (1000 samples)" in str(err.value) or window
    rec = ingest.read(path, progress=False, topics=["/torque"], **window)
    assert len(rec.data) == (100 if window else 1000)


@pytest.mark.parametrize("time_form", ["explicit", "regular"])
def test_a_window_of_a_file_with_one_block_message(tmp_path, time_form):
    """write_mcap's default block (32 768 samples, 33 s at 1 kHz) makes a short recording one
    message; with no spacing between messages to go by, the window's lower bound did not reach
    back to that message's start, and start= found 'no samples in the window' (every bundled
    MCAP file: 'convert run-000.mcap x.csv --start 2.0 --end 3.3')."""
    n = 5000
    t = np.arange(n) / 1000.0
    if time_form == "explicit":
        t = t + np.random.default_rng(2).uniform(0, 2e-5, n)
    rec = ingest.Recording(pd.DataFrame({"torque": np.arange(n, dtype=float)},
                                 index=pd.Index(t, name="time")),
                    {"nominal_rate": 1000.0, "channels": {"torque": {"si_unit": "N·m"}}})
    p = ingest.write_mcap(rec, tmp_path / "one.mcap")
    part = ingest.read(p, progress=False, start=2.0, end=3.3)
    pd.testing.assert_frame_equal(part.data, rec.data[(t >= 2.0) & (t < 3.3)], check_exact=True)
    assert len(ingest.read(p, progress=False, start=2.0).data) == int((t >= 2.0).sum())


def test_units_override_reaches_the_time_column_and_names_only_columns(tmp_path):
    """--unit Zeit=ms on a file whose time column gives no unit (or says s) was skipped: the
    time was read as seconds (a 5 ms record 'lasting' 4 s at 1 Hz); a units= key that names no
    column (a typo, 'Momnet') was skipped too, and the unit it was to correct stood."""
    bare = tmp_path / "bare.csv"
    bare.write_text("Zeit;Moment\n0;1\n1;2\n2;3\n3;4\n4;5\n", encoding="utf-8")
    rec = ingest.read(bare, units={"Moment": "kN*m", "Zeit": "ms"})
    np.testing.assert_allclose(rec.data.index, np.arange(5) / 1000.0, rtol=0, atol=1e-15)
    assert rec.meta["measured_rate"] == pytest.approx(1000.0)
    np.testing.assert_allclose(rec.data["torque"], 1000.0 * np.arange(1, 6))
    said = tmp_path / "said.csv"
    said.write_text("Zeit [s];Moment [N·m]\n0;1\n1;2\n2;3\n3;4\n4;5\n", encoding="utf-8")
    assert ingest.read(said, units={"Zeit": "ms"}).meta["measured_rate"] == pytest.approx(1000)
    # the header text names the column as well as its bare name
    back = ingest.read(said, units={"Moment [N·m]": "kN*m"})
    np.testing.assert_allclose(back.data["torque"], 1000.0 * np.arange(1, 6))
    with pytest.raises(IngestError, match=r"no column 'Momnet' in the file, given with "
                                          r"units=.*--unit.*; columns found: 'Zeit', 'Moment'"):
        ingest.read(said, units={"Momnet": "kN*m"})


def test_a_unit_override_on_a_clutchbench_mcap_is_said_in_its_channel_entry(tmp_path):
    """units={'torque': 'kN*m'} on a write_mcap file scaled the values by 1000 but the channel
    entry, restored from the file, still said N·m: 'info' showed the override as ignored."""
    n = 100
    rec = ingest.Recording(pd.DataFrame({"torque": np.ones(n)},
                                        index=pd.Index(np.arange(n) / 1000.0, name="time")),
                           {"nominal_rate": 1000.0, "channels": {"torque": {"si_unit": "N·m"}}})
    p = ingest.write_mcap(rec, tmp_path / "r.mcap")
    back = ingest.read(p, progress=False, units={"torque": "kN*m"})
    assert back.data["torque"].iloc[0] == 1000.0
    entry = back.meta["channels"]["torque"]
    assert entry["unit"] == "kN*m" and entry["factor"] == 1000.0
    # without the override, the Recording's own entry as written
    assert ingest.read(p, progress=False).meta["channels"]["torque"] == {"si_unit": "N·m"}


def test_a_file_holding_two_recordings_one_after_the_other_says_so(tmp_path):
    """Two runs appended (or a logger restarting its clock): the time starts again at about
    the first one. The error said 'pass sort=True to reorder', which interleaves the two runs
    into one trace of neither (a new-user walkthrough measured 70.61 N·m for runs of 87.91 and
    91.14, flagged only 'overlap'); it now says what it looks like and to split the file. An
    ordinary step back keeps the sort advice, with its command-line form."""
    t = np.arange(500) / 1000.0
    rows = "\n".join(f"{x:.3f},{k % 5}" for k, x in enumerate(np.concatenate([t, t])))
    two = tmp_path / "two.csv"
    two.write_text("time [s],torque [N·m]\n" + rows + "\n", encoding="utf-8")
    with pytest.raises(IngestError, match=r"starts again at about the first time after 500 "
                                          r"samples.*split the file"):
        ingest.read(two)
    rows = "\n".join(f"{x:.3f},{k % 5}" for k, x in enumerate(np.r_[t[:300], t[250:260]]))
    back = tmp_path / "back.csv"
    back.write_text("time [s],torque [N·m]\n" + rows + "\n", encoding="utf-8")
    with pytest.raises(IngestError, match=r"pass sort=True \(command line: --sort\)"):
        ingest.read(back)


def test_a_json_document_or_notes_are_said_not_to_be_recordings(tmp_path):
    """'detect folder/*' hands over the campaign's manifest.json, and a folder may hold notes:
    both were 'no data rows ... (header only?)', which sent the user to the file's header."""
    manifest = tmp_path / "manifest.json"
    manifest.write_text('{"files": [{"run": 0, "names": ["run-000.csv"]}]}\n', encoding="utf-8")
    with pytest.raises(IngestError, match="a JSON document, not a bench recording.*give the "
                                          "folder"):
        ingest.read(manifest)
    notes = tmp_path / "notes.txt"
    notes.write_text("Run 3 was aborted.\nSee the log book.\n", encoding="utf-8")
    with pytest.raises(IngestError, match="no rows of numbers.*not a bench recording"):
        ingest.read(notes)
    # a preamble in INI style is not taken for JSON
    ini = tmp_path / "ini.csv"
    ini.write_text("[Measurement]\nrate: 1000 Hz\ntime [s],torque [N·m]\n0,1\n0.001,2\n0.002,3\n",
                   encoding="utf-8")
    assert len(ingest.read(ini).data) == 3


def test_read_csv_on_a_binary_file_is_an_ingest_error(tmp_path):
    """ingest.read sniffs the content first; read_csv called on an MCAP or a binary file ended
    in the csv module's 'new-line character seen in unquoted field' traceback."""
    binary = tmp_path / "data.bin"
    binary.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(IngestError, match="binary content"):
        ingest.read_csv(binary)
    mcap = Path(__file__).parent / "data" / "mcap" / "block.mcap"
    with pytest.raises(IngestError, match="an MCAP file, not CSV text"):
        ingest.read_csv(mcap)


def test_kept_channels_in_si_are_spelt_as_the_canonical_ones(tmp_path):
    """A second torque column kept under its own name said its SI unit was 'N*m' (pint's
    spelling) beside the torque's 'N·m', a speed 'rad/s' either way."""
    f = tmp_path / "two.csv"
    f.write_text("time [s],torque [N*m],torque_b [kN*m],n_x [rpm]\n0,1,1,1\n0.001,2,2,2\n"
                 "0.002,3,3,3\n", encoding="utf-8")
    ch = ingest.read(f, channels={"torque": "torque"}).meta["channels"]
    assert ch["torque"]["si_unit"] == ch["torque_b"]["si_unit"] == "N·m"
    assert ch["n_x"]["si_unit"] == "rad/s"
