"""CSV reader and writer (ingest/csv.py) on the sample files in tests/data/csv/.

The sample files are written by ``samples()`` below, so that their content is known exactly;
``python tests/test_csv.py`` rewrites them, and ``test_sample_files_are_current`` checks that the
committed files are what it makes. Every good sample carries the same signal (N = 20 samples at
1 kHz): time t_i = i / 1000 s, torque 100 + 2.5 i N·m, speed_drive 3000 + 10 i rpm,
speed_driven 2900 + 12 i rpm, each written in the file's own units and number format.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ingest import IngestError, read_csv, write_csv
N = 20
RATE = 1000.0
DIR = Path(__file__).parent / "data" / "csv"
RPM = 2 * math.pi / 60


def t(i):
    return i / RATE


def torque(i):
    return 100 + 2.5 * i


def n_drive(i):
    return 3000 + 10 * i


def n_driven(i):
    return 2900 + 12 * i


def _num(x, dec=".", fmt="{:.6f}"):
    return fmt.format(x).replace(".", dec)


def _rows(fmt_row, n=N):
    return "".join(fmt_row(i) + "\n" for i in range(n))


def samples() -> dict[str, bytes]:
    s: dict[str, bytes] = {}
    # 1. plain comma, units in the header, UTF-8
    s["plain_comma.csv"] = (
        "time [s],torque [N·m],speed drive [rpm],speed driven [rpm]\n"
        + _rows(lambda i: f"{t(i):.3f},{torque(i):.3f},{n_drive(i):.1f},{n_driven(i):.1f}")
    ).encode("utf-8")
    # 2. semicolon, decimal comma, German names, units row, Latin-1
    s["semicolon_decimal_comma_latin1.csv"] = (
        "Zeit;Drehmoment;Drehzahl Antrieb;Drehzahl Abtrieb\n"
        "s;N·m;U/min;U/min\n"
        + _rows(lambda i: ";".join([_num(t(i), ","), _num(torque(i), ","),
                                    _num(n_drive(i), ","), _num(n_driven(i), ",")]))
    ).encode("latin-1")
    # 3. tab, time in ms, torque in kN·m, speeds in rad/s, units in parentheses
    s["tab_ms_knm.tsv"] = (
        "Time (ms)\tTorque (kNm)\tn_in (rad/s)\tn_out (rad/s)\n"
        + _rows(lambda i: f"{i:d}\t{torque(i) / 1000:.7f}\t{n_drive(i) * RPM!r}\t"
                          f"{n_driven(i) * RPM!r}")
    ).encode("utf-8")
    # 4. key: value preamble, no time column (rate from the preamble), N·mm and Hz (rev/s)
    s["preamble_rate_no_time.csv"] = (
        "Test: rapid engagement 7\n"
        "Bench: SSS-3\n"
        "Sample rate: 1 kHz\n"
        "Start time: 2024-05-14T10:21:33Z\n"
        "\n"
        "Torque/N·mm,Speed drive/Hz,Speed driven/Hz\n"
        + _rows(lambda i: f"{torque(i) * 1000:.1f},{n_drive(i) / 60!r},{n_driven(i) / 60!r}")
    ).encode("utf-8")
    # 5. ISO 8601 absolute time with a zone, torque in lbf·ft, one speed
    lbfft = 1.3558179483314004
    s["iso_time_lbfft.csv"] = (
        "timestamp,MD1 Torque [lbf·ft],n_out [rpm]\n"
        + _rows(lambda i: f"2024-05-14T10:21:33.{i:03d}+02:00,{torque(i) / lbfft!r},"
                          f"{n_driven(i):.1f}")
    ).encode("utf-8")
    # 6. `key;value` preamble above a two-column `;` table with decimal comma
    s["semicolon_keyvalue_preamble.csv"] = (
        "Prüfstand;SSS-3\n"
        "Abtastrate;1000\n"
        "Startzeit;2024-05-14 10:21:33\n"
        "Zeit [s];Drehmoment [N·m]\n"
        + _rows(lambda i: f"{_num(t(i), ',')};{_num(torque(i), ',')}")
    ).encode("utf-8")
    # 7. NI LabVIEW LVM: two header blocks, decimal comma, X_Value, wrong Samples count
    s["labview.lvm"] = (
        "LabVIEW Measurement\t\n"
        "Writer_Version\t2\n"
        "Reader_Version\t2\n"
        "Separator\tTab\n"
        "Decimal_Separator\t,\n"
        "Multi_Headings\tNo\n"
        "X_Columns\tOne\n"
        "Time_Pref\tRelative\n"
        "Operator\tbench\n"
        "Date\t2024/05/14\n"
        "Time\t10:21:33,5\n"
        "***End_of_Header***\t\n"
        "\t\n"
        "Channels\t3\t\t\t\n"
        "Samples\t25\t25\t25\t\n"
        "Date\t2024/05/14\t2024/05/14\t2024/05/14\t\n"
        "Time\t10:21:33,5\t10:21:33,5\t10:21:33,5\t\n"
        "Y_Unit_Label\tN·m\trpm\trpm\t\n"
        "X_Dimension\tTime\tTime\tTime\t\n"
        "X0\t0,0000000000000000E+0\t0,0000000000000000E+0\t0,0000000000000000E+0\t\n"
        "Delta_X\t0,001000\t0,001000\t0,001000\t\n"
        "***End_of_Header***\t\t\t\t\n"
        "X_Value\tTorque\tSpeed Drive\tSpeed Driven\tComment\n"
        + _rows(lambda i: "\t".join([_num(t(i), ","), _num(torque(i), ","),
                                     _num(n_drive(i), ","), _num(n_driven(i), ",")]))
    ).encode("utf-8")
    # 8. HBM catman ASCII: Latin-1, tab, global header, rows of name / unit / comment per channel
    s["catman_ascii.txt"] = (
        "catman®Easy ASCII Export\n"
        "Datei\tD:\\Messungen\\Einkuppeln_07.BIN\n"
        "Anzahl Kanäle\t4\n"
        "Kommentar\tSchnelleinkupplung, Prüfstand SSS-3\n"
        "Startzeit\t14.05.2024 10:21:33\n"
        "\n"
        "Zeit  1 - Standardmessrate\tMD1 Drehmoment\tn_an\tn_ab\n"
        "s\tN·m\tU/min\tU/min\n"
        "Zeitkanal\tMessflansch T40B\tInkrementalgeber\tInkrementalgeber\n"
        "1000 Hz\t1000 Hz\t1000 Hz\t1000 Hz\n"
        + _rows(lambda i: "\t".join([_num(t(i), ","), _num(torque(i), ","),
                                     _num(n_drive(i), ","), _num(n_driven(i), ",")]))
    ).encode("latin-1")
    # 9. DAQ error markers in numeric cells
    def marker_row(i):
        tq = {3: "OverRange", 4: "OverRange", 9: "-inf"}.get(i, f"{torque(i):.3f}")
        sp = {12: "NaN"}.get(i, f"{n_drive(i):.1f}")
        return f"{t(i):.3f},{tq},{sp}"
    s["error_markers.csv"] = ("time [s],torque [N·m],speed drive [rpm]\n"
                              + _rows(marker_row)).encode("utf-8")
    # 10. a gap (samples 8..10 missing) and a run of empty cells (speed 14..16)
    def gap_row(i):
        if 8 <= i <= 10:
            return None
        sp = "" if 14 <= i <= 16 else f"{n_drive(i):.1f}"
        return f"{t(i):.3f},{torque(i):.3f},{sp}"
    s["gap_and_nan.csv"] = ("time [s],torque [N·m],speed drive [rpm]\n"
                            + "".join(r + "\n" for i in range(N) if (r := gap_row(i)))
                            ).encode("utf-8")
    # 11. an exact duplicate row (line 6 repeats line 5): dropped and reported
    rows = [f"{t(i):.3f},{torque(i):.3f}" for i in range(N)]
    rows.insert(4, rows[3])
    s["duplicate_row.csv"] = ("time [s],torque [N·m]\n" + "\n".join(rows) + "\n").encode()
    # ---- bad files
    s["bad_empty.csv"] = b""
    s["bad_header_only.csv"] = "time [s],torque [N·m],speed drive [rpm]\n".encode()
    rows = [f"{t(i):.3f},{torque(i):.3f}" for i in range(N)]
    rows[5] = f"{t(5):.3f},12.5x"  # file line 7
    s["bad_non_numeric.csv"] = ("time [s],torque [N·m]\n" + "\n".join(rows) + "\n").encode()
    rows = [f"{_num(t(i))}\t{_num(torque(i))}" for i in range(N)]
    rows[9] = f"{_num(t(9))}\t{_num(torque(9), ',')}"  # file line 11
    s["bad_mixed_decimal.tsv"] = ("time [s]\ttorque [N·m]\n" + "\n".join(rows) + "\n").encode()
    s["bad_unknown_unit.csv"] = ("time [s],torque [Nmx]\n"
                                 + _rows(lambda i: f"{t(i):.3f},{torque(i):.3f}")).encode()
    s["bad_no_torque.csv"] = ("time [s],speed drive [rpm],temperature [°C]\n"
                              + _rows(lambda i: f"{t(i):.3f},{n_drive(i):.1f},40.0")
                              ).encode("utf-8")
    s["bad_ambiguous_torque.csv"] = ("time [s],Torque A [N·m],Torque B [N·m]\n"
                                     + _rows(lambda i: f"{t(i):.3f},{torque(i):.3f},1.0")
                                     ).encode("utf-8")
    rows = [f"{t(i):.3f},{torque(i):.3f}" for i in range(N)]
    rows[7] = f"{t(6):.3f},{torque(7):.3f}"  # file line 9 repeats the time of line 8
    s["bad_duplicate_time.csv"] = ("time [s],torque [N·m]\n" + "\n".join(rows) + "\n").encode()
    rows = [f"{t(i):.3f},{torque(i):.3f}" for i in range(N)]
    rows[11], rows[12] = rows[12], rows[11]  # file lines 13 and 14 swapped
    s["bad_backwards_time.csv"] = ("time [s],torque [N·m]\n" + "\n".join(rows) + "\n").encode()
    s["bad_no_unit.csv"] = ("time,torque\n" + _rows(lambda i: f"{t(i):.3f},{torque(i):.3f}")
                            ).encode()
    return s


def write_samples(directory: Path = DIR) -> list[Path]:
    directory.mkdir(parents=True, exist_ok=True)
    out = []
    for name, content in samples().items():
        p = directory / name
        p.write_bytes(content)
        out.append(p)
    return out



# ------------------------------------------------------------------------------------ tests
I = np.arange(N)
T = I / RATE
TORQUE = 100 + 2.5 * I
W_DRIVE = (3000 + 10 * I) * RPM
W_DRIVEN = (2900 + 12 * I) * RPM


def _p(name):
    return DIR / name


def test_sample_files_are_current():
    for name, content in samples().items():
        assert _p(name).read_bytes() == content, f"{name}: run python tests/test_csv.py"


GOOD = {
    # name: (format, encoding, delimiter, decimal, channels, nominal_rate, start_time)
    "plain_comma.csv": ("csv", "utf-8", ",", ".", 3, None, None),
    "semicolon_decimal_comma_latin1.csv": ("csv", "latin-1", ";", ",", 3, None, None),
    "tab_ms_knm.tsv": ("csv", "utf-8", "\t", ".", 3, None, None),
    "preamble_rate_no_time.csv": ("csv", "utf-8", ",", ".", 3, 1000.0,
                                  "2024-05-14T10:21:33+00:00"),
    "iso_time_lbfft.csv": ("csv", "utf-8", ",", ".", 2, None, "2024-05-14T08:21:33+00:00"),
    "semicolon_keyvalue_preamble.csv": ("csv", "utf-8", ";", ",", 1, 1000.0,
                                        "2024-05-14T10:21:33+00:00"),
    "labview.lvm": ("lvm", "utf-8", "\t", ",", 3, 1000.0, "2024-05-14T10:21:33.500000+00:00"),
    "catman_ascii.txt": ("catman", "latin-1", "\t", ",", 3, 1000.0,
                         "2024-05-14T10:21:33+00:00"),
}


@pytest.mark.parametrize("name", sorted(GOOD))
def test_good_dialects_recover_the_signal(name):
    fmt, enc, delim, dec, nch, rate, start = GOOD[name]
    rec = read_csv(_p(name))
    m = rec.meta
    assert (m["format"], m["encoding"], m["delimiter"], m["decimal"]) == (fmt, enc, delim, dec)
    assert m["nominal_rate"] == rate
    assert m["start_time"] == start
    assert m["measured_rate"] == pytest.approx(1000.0, rel=1e-9)
    assert len(m["sha256"]) == 64 and m["source"] == str(_p(name))
    # time to 1e-12 s; values: exact decimals written with >= 3 digits, conversions to 1e-12 rel
    np.testing.assert_allclose(rec.time, T, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rec.data["torque"], TORQUE, rtol=1e-12, atol=1e-9)
    expected = {"speed_drive": W_DRIVE, "speed_driven": W_DRIVEN}
    canon = [c for c in rec.data.columns if c in expected]
    assert len(canon) == nch - 1
    for c in canon:
        np.testing.assert_allclose(rec.data[c], expected[c], rtol=1e-12)
        assert m["channels"][c]["si_unit"] == "rad/s"
    assert m["channels"]["torque"]["si_unit"] == "N·m"
    bad = [i for i in m["issues"] if i["kind"] != "header_mismatch"]
    assert bad == []
    step = m["processing"][0]
    assert step["step"] == "read_csv" and step["params"]["detected"]["encoding"] == enc


def test_units_and_sources_in_meta():
    ch = read_csv(_p("tab_ms_knm.tsv")).meta["channels"]
    assert ch["torque"] == {"source": "Torque", "unit": "kNm", "si_unit": "N·m",
                            "factor": 1000.0, "kind": "torque"}
    assert ch["speed_drive"]["source"] == "n_in"
    ch = read_csv(_p("iso_time_lbfft.csv")).meta["channels"]
    assert ch["torque"]["unit"] == "lbf·ft"
    assert ch["torque"]["factor"] == pytest.approx(1.3558179483314004, rel=1e-12)
    ch = read_csv(_p("preamble_rate_no_time.csv")).meta["channels"]
    assert ch["speed_drive"]["factor"] == pytest.approx(2 * math.pi, rel=1e-12)  # Hz = rev/s


@pytest.mark.parametrize("line", ["Date\t14.05.2024 10:21:33", "Datum\t14.05.2024 10:21:33",
                                  "Datum/Uhrzeit\t14.05.2024 10:21:33",
                                  "Start date\t14.05.2024 10:21:33",
                                  "Date:\t2024-05-14 10:21:33",
                                  # a date line and a time line of other names than LVM's
                                  "Datum\t14.05.2024\nUhrzeit\t10:21:33",
                                  "Date\t14.05.2024\nStart time\t10:21:33"])
def test_catman_date_line_is_the_start_time(tmp_path, line):
    """catman writes its start date and time in one ``Date`` line; only a start key
    (``Startzeit``) or LVM's separate Date and Time lines were read, so the recording had no
    start time although the file states one. Now the same start as the Startzeit sample's."""
    text = _p("catman_ascii.txt").read_bytes().decode("latin-1")
    assert "Startzeit\t14.05.2024 10:21:33\n" in text
    path = tmp_path / "catman_date.txt"
    path.write_bytes(text.replace("Startzeit\t14.05.2024 10:21:33", line).encode("latin-1"))
    reference = read_csv(_p("catman_ascii.txt")).meta
    meta = read_csv(path).meta
    assert meta["format"] == "catman"
    assert meta["start_time"] == reference["start_time"] == GOOD["catman_ascii.txt"][6]
    assert meta["time"]["timezone"] == "not stated; taken as UTC"
    berlin = read_csv(path, timezone="Europe/Berlin").meta["start_time"]
    assert berlin == read_csv(_p("catman_ascii.txt"), timezone="Europe/Berlin").meta["start_time"]
    assert berlin == "2024-05-14T08:21:33+00:00"  # CEST is UTC+2 in May


def test_a_date_without_a_time_of_day_is_no_start_time(tmp_path):
    text = _p("catman_ascii.txt").read_bytes().decode("latin-1")
    path = tmp_path / "catman_day.txt"
    path.write_bytes(text.replace("Startzeit\t14.05.2024 10:21:33", "Date\t14.05.2024")
                     .encode("latin-1"))
    assert read_csv(path).meta["start_time"] is None


@pytest.mark.parametrize("line", ["Date\t05/14/2024 10:21:33 AM", "Startzeit\t14/05/2024 10:21"])
def test_a_header_start_in_a_form_not_read_is_reported(tmp_path, line):
    """A start time the header states in a form not read (US or slashed day-first dates, which
    the reader does not guess between) left start_time None without a word; it is now a
    header_unread issue quoting the text, start_time still unset."""
    text = _p("catman_ascii.txt").read_bytes().decode("latin-1")
    path = tmp_path / "catman_us.txt"
    path.write_bytes(text.replace("Startzeit\t14.05.2024 10:21:33", line).encode("latin-1"))
    meta = read_csv(path).meta
    assert meta["start_time"] is None
    [issue] = [i for i in meta["issues"] if i["kind"] == "header_unread"]
    assert repr(line.split("\t")[1]) in issue["message"] and "start" in issue["message"]


def test_time_forms_in_meta():
    assert read_csv(_p("tab_ms_knm.tsv")).meta["time"] == {"column": "Time", "form": "relative",
                                                          "unit": "ms"}
    assert read_csv(_p("preamble_rate_no_time.csv")).meta["time"]["form"] == "rate"
    assert read_csv(_p("iso_time_lbfft.csv")).meta["time"]["form"] == "iso8601"
    # a naive start time is taken as UTC and says so
    m = read_csv(_p("semicolon_keyvalue_preamble.csv")).meta
    assert m["time"]["timezone"] == "not stated; taken as UTC"
    m = read_csv(_p("semicolon_keyvalue_preamble.csv"), timezone="Europe/Berlin").meta
    assert m["start_time"] == "2024-05-14T08:21:33+00:00"


def _wall_clock_file(path, utc_start, n, step="1ms", zone="Europe/Berlin"):
    """A CSV of naive wall-clock times in ``zone`` of ``n`` samples ``step`` apart in real
    time from ``utc_start``; returns the real (UTC) times, as pandas converts them."""
    utc = pd.date_range(utc_start, periods=n, freq=step, tz="UTC")
    wall = utc.tz_convert(zone).tz_localize(None)
    path.write_text("time,torque [N·m]\n" + "".join(
        f"{w.strftime('%Y-%m-%d %H:%M:%S.%f')},{k}\n" for k, w in enumerate(wall)))
    return utc


# Europe/Berlin, 2024-10-27: the wall clock shows 02:00-03:00 twice, first in CEST (00:00-01:00
# UTC), then in CET (01:00-02:00 UTC).
@pytest.mark.parametrize("utc_start, n", [
    ("2024-10-26 23:59:59.995", 20),   # enters the repeated hour from before, ends in its 1st pass
    ("2024-10-27 00:59:59.995", 20),   # across the clock's step back
    ("2024-10-27 01:59:59.995", 20),   # starts in the 2nd pass, leaves the hour
    ("2024-10-26 23:59:00", 130),      # 1 s steps: before, through both passes, after
    ("2024-10-27 01:30:00", 3)])       # 20 min steps: 2nd pass, then after the hour
def test_naive_times_in_the_repeated_hour_are_placed_by_their_order(tmp_path, utc_start, n):
    """timezone= localised with pandas' ambiguous="infer", which decides only a run of the
    repeated hour holding the clock's step back: a file entering the hour and ending in it, or
    starting in its second pass, was an error although real time running forward decides
    it. The axis is now the real one (against pandas' own UTC -> local conversion)."""
    step = {20: "1ms", 130: "60s", 3: "20min"}[n]
    utc = _wall_clock_file(tmp_path / "wall.csv", utc_start, n, step)
    rec = read_csv(tmp_path / "wall.csv", timezone="Europe/Berlin")
    np.testing.assert_array_equal(rec.time, (utc - utc[0]).total_seconds().to_numpy())
    assert rec.meta["start_time"] == utc[0].isoformat()
    assert [i for i in rec.meta["issues"] if i["kind"] != "gap"] == []


def test_naive_times_the_zone_cannot_place_name_the_file_and_line(tmp_path):
    inside = tmp_path / "inside.csv"
    _wall_clock_file(inside, "2024-10-27 00:30:00", 5)
    with pytest.raises(IngestError, match=r"inside\.csv: line 2: .*every sample .* lies in the "
                                          r"hour repeated"):
        read_csv(inside, timezone="Europe/Berlin")
    # 01:30, 02:30, 03:30 on the wall clock: 02:30 is either pass, an hour's jump either way
    through = tmp_path / "through.csv"
    through.write_text("time,torque [N·m]\n2024-10-27 01:30:00,1\n2024-10-27 02:30:00,2\n"
                       "2024-10-27 03:30:00,3\n")
    with pytest.raises(IngestError, match=r"through\.csv: line 3: .*without stepping back"):
        read_csv(through, timezone="Europe/Berlin")
    gap = tmp_path / "gap.csv"
    gap.write_text("time,torque [N·m]\n2024-03-31 01:59:59.999,1\n2024-03-31 02:00:00.000,2\n")
    with pytest.raises(IngestError, match=r"gap\.csv: line 3: .*2024-03-31 02:00:00 is "
                                          r"nonexistent there"):
        read_csv(gap, timezone="Europe/Berlin")


def test_a_fall_back_in_another_zone_than_the_one_given_says_so(tmp_path):
    """New York wall-clock times across its fall-back (2024-11-03) read with
    timezone='Europe/Berlin' (which changed its clock a week before) still step back by an
    hour; the error was the shared 'time goes backwards; pass sort=True', which would
    interleave the two hours. Now it says the step is another zone's clock change."""
    path = tmp_path / "ny.csv"
    _wall_clock_file(path, "2024-11-03 05:59:59.995", 10, zone="America/New_York")
    with pytest.raises(IngestError, match=r"ny\.csv: line 7: time steps back by 3600 s as a "
                                          r"clock does .* not when Europe/Berlin changes"):
        read_csv(path, timezone="Europe/Berlin")
    utc = pd.date_range("2024-11-03 05:59:59.995", periods=10, freq="1ms", tz="UTC")
    assert read_csv(path, timezone="America/New_York").meta["start_time"] == utc[0].isoformat()


@pytest.mark.parametrize("start, word", [("2024-10-27 02:30:00", "repeated"),
                                         ("2024-03-31 02:30:00", "skipped")])
def test_a_header_start_the_zone_cannot_place_is_an_ingest_error(tmp_path, start, word):
    """A preamble start in the repeated or the skipped hour was pandas' ValueError (a
    traceback on the command line); now an IngestError naming the file."""
    path = tmp_path / "start.csv"
    path.write_text(f"Start time: {start}\nSample rate: 1 kHz\n\nTorque [N·m]\n1\n2\n3\n")
    assert read_csv(path).meta["start_time"] == pd.Timestamp(start, tz="UTC").isoformat()
    with pytest.raises(IngestError, match=rf"start\.csv: the header's start time '{start}' "
                                          rf"cannot be placed in Europe/Berlin: .*{word}"):
        read_csv(path, timezone="Europe/Berlin")


def test_an_unknown_zone_is_an_error_whatever_the_file(tmp_path):
    """A mistyped zone was a ZoneInfoNotFoundError traceback for a header start time, and
    passed unnoticed for a file of relative time."""
    path = tmp_path / "start.csv"
    path.write_text("Start time: 2024-05-14 10:00:00\nSample rate: 1 kHz\n\nTorque [N·m]\n1\n2\n")
    for name in (path, _p("plain_comma.csv")):
        with pytest.raises(IngestError, match=r"unknown time zone 'Europe/Berln', given with "
                                              r"timezone='Europe/Berln' \(command line: "
                                              r"--timezone Europe/Berln\); did you mean "
                                              r"'Europe/Berlin'\?"):
            read_csv(name, timezone="Europe/Berln")
    # the names are case-sensitive: the one meant is named
    with pytest.raises(IngestError, match=r"did you mean 'Europe/Berlin'\?"):
        read_csv(path, timezone="europe/berlin")
    with pytest.raises(IngestError, match=r"unknown time zone .*; give an IANA name"):
        read_csv(path, timezone="Mars/Olympus")


@pytest.mark.parametrize("index, row", [(25, "0.024"), (25, "0.024,3,9"), (49, "0.048"),
                                        (49, "0.048,3,9"), (1, "0.000")])
def test_a_row_with_a_field_missing_or_extra_is_named_in_a_small_file(tmp_path, index, row):
    """One data row with a field missing or extra inside the sniffed head (the first 64 KiB,
    a whole file of some 3000 rows) made the sniffer take the rows above it for a preamble: the
    error was 'no time column and no sample rate in the header', about a file whose header
    names its time column. Beyond the head the parser named the row; now it is named here too."""
    lines = ["Time [s],Torque [N·m]"] + [f"{k / 1000!r},{k % 7}" for k in range(50)]
    lines[1 + index] = row
    path = tmp_path / "fields.csv"
    path.write_text("\n".join(lines) + "\n")
    n = len(row.split(","))
    with pytest.raises(IngestError, match=rf"fields\.csv: line {index + 2}: {n} field"
                                          rf"{'s' if n > 1 else ''} where the header has 2"):
        read_csv(path)


@pytest.mark.parametrize("header, row", [
    ("Time [s],Torque [N·m]\n", "{t!r},{q!r},\n"),
    ("Zeit\tDrehmoment\ns\tN·m\n", "{t!r}\t{q!r}\t\n"),
    ("Time [s],Torque [N·m]\n", "{t!r},{q!r},,\n")])
def test_data_rows_ending_in_a_delimiter_under_a_header_without_it(tmp_path, header, row):
    """Rows that end in a delimiter ('0.001,2,', as DAQ loops writing 'value,' per column do)
    under a header without it: the header had fewer fields than the rows, so it was not taken
    for the header; it became a preamble line and the error was 'no time column and no sample
    rate in the header'. The empty trailing fields are now no column, as under a header that
    ends in the delimiter too."""
    path = tmp_path / "trailing.csv"
    path.write_text(header + "".join(row.format(t=k / 1000, q=float(k % 7)) for k in range(30)))
    rec = read_csv(path)
    assert list(rec.data.columns) == ["torque"]
    np.testing.assert_array_equal(rec.time, np.arange(30) / 1000)
    np.testing.assert_array_equal(rec.data["torque"], np.arange(30) % 7)
    assert rec.meta["issues"] == []


@pytest.mark.parametrize("footer", ["End of data\n", "\nSummary,peak,3\nSamples,30\n"])
def test_text_after_the_data_rows_is_named_not_taken_for_the_file(tmp_path, footer):
    """A footer after the data ('End of data', a summary block) was taken for the end of the
    table; no run of data rows ended the file, and the error said 'no data rows: the file has
    text but no rows of numbers' of a file full of them. Now it names the footer's line."""
    lines = "".join(f"{k / 1000!r},{k % 7}\n" for k in range(30))
    path = tmp_path / "footer.csv"
    path.write_text("Time [s],Torque [N·m]\n" + lines + footer)
    first = 32 + footer.startswith("\n")
    with pytest.raises(IngestError, match=rf"footer\.csv: line {first}: .* follows the data "
                                          r"rows but is no data row"):
        read_csv(path)


def test_a_line_of_text_between_the_data_rows_is_named(tmp_path):
    """'# pause' between data rows stopped the sniffer's run of data rows there; the rows
    above, header included, became a preamble and the error was 'no time column and no sample
    rate in the header'. Now the line is named."""
    rows = [f"{k / 1000!r},{k % 7}\n" for k in range(30)]
    rows.insert(12, "# pause\n")
    path = tmp_path / "comment.csv"
    path.write_text("Time [s],Torque [N·m]\n" + "".join(rows))
    with pytest.raises(IngestError, match=r"comment\.csv: line 14: '# pause' between the data "
                                          r"rows is no data row"):
        read_csv(path)


def test_a_bad_first_cell_in_the_last_row_is_named(tmp_path):
    """'12.5x' as the last row's time: the run of data rows the sniffer looks for ends the
    file, so none was found, and the error was 'no data rows' of a file full of them. Now the
    parse names the cell, as it does for such a cell between data rows."""
    path = tmp_path / "last.csv"
    path.write_text("Time [s],Torque [N·m]\n" + "".join(f"{k / 1000!r},{k % 7}\n"
                                                       for k in range(30)) + "12.5x,4\n")
    with pytest.raises(IngestError, match=r"last\.csv: line 32, column 1 .*non-numeric cell "
                                          r"'12\.5x'"):
        read_csv(path)


def _catman_multirate(path, slow_time="Zeit  2 - Messrate 100 Hz"):
    """A catman multi-rate export: torque at 1 kHz beside a temperature at 100 Hz with its own
    time channel, padded with empty cells after its five samples."""
    lines = ["catman®Easy ASCII Export", "Datei\tD:\\x.BIN", "",
             f"Zeit  1 - Standardmessrate\tMD1 Drehmoment\t{slow_time}\tTemperatur",
             "s\tN·m\ts\t°C"]
    for k in range(50):
        slow = [_num(k / 100, ","), _num(20.5 + k, ",")] if k < 5 else ["", ""]
        lines.append("\t".join([_num(k / 1000, ","), _num(float(k % 7), ",")] + slow))
    path.write_bytes(("\n".join(lines) + "\n").encode("latin-1"))
    return path


def test_channels_on_another_time_base_are_left_out_and_reported(tmp_path):
    """The temperature of a catman multi-rate export (100 Hz, its own time channel) was put on
    the 1 kHz axis row by row: its sample at 0.01 s read as at 0.001 s, and so on, with only a
    NaN run said. Such a group (a further time column not the time column's, up to a constant
    offset, and the channels after it) is now left out with an other_time_base issue."""
    rec = read_csv(_catman_multirate(tmp_path / "multi.txt"))
    assert list(rec.data.columns) == ["torque"]
    assert set(rec.meta["channels"]) == {"torque"}
    np.testing.assert_array_equal(rec.data["torque"], np.arange(50) % 7)
    [issue] = rec.meta["issues"]
    assert issue["kind"] == "other_time_base"
    assert "'Zeit  2 - Messrate 100 Hz'" in issue["message"] and "'Temperatur'" in issue["message"]


def test_the_torque_on_another_time_base_than_the_chosen_one_is_an_error(tmp_path):
    path = tmp_path / "two_bases.csv"
    path.write_text("time_fast [s],Torque [N·m],time_slow [s],Temperature [degC]\n" + "".join(
        f"{k / 1000!r},{k % 7},{k / 100!r},{20 + k}\n" for k in range(30)))
    with pytest.raises(IngestError, match=r"two_bases\.csv: the torque column 'Torque' is "
                                          r"sampled on the time column 'time_fast'"):
        read_csv(path, time_column="time_slow")
    rec = read_csv(path)  # the first time column: the slow group is left out
    assert list(rec.data.columns) == ["torque"]


def test_a_second_time_column_on_the_same_base_is_kept(tmp_path):
    """A second clock of the same rows (the time in ms beside the time in s, or offset by a
    constant) is the same time base: kept as a channel, its group too; so is a duration (a
    column of time not named as a clock) and what follows it."""
    path = tmp_path / "two_clocks.csv"
    path.write_text("Time [s],Torque [N·m],Time_ms [ms],Pulse [ms],Temperature [degC]\n" +
                    "".join(f"{k / 1000!r},{k % 7},{5000 + k},{k % 3},{20 + k}\n"
                            for k in range(30)))
    rec = read_csv(path)
    assert list(rec.data.columns) == ["torque", "Time_ms", "Pulse", "Temperature"]
    assert rec.meta["issues"] == []


def test_an_lvm_samples_tag_that_is_no_count_is_reported(tmp_path):
    """'Samples<TAB>2s5' (a garbled LVM header) was a float() ValueError traceback; it is a
    header_mismatch issue, the data read."""
    text = _p("labview.lvm").read_text()
    assert "Samples\t25\t25\t25\t\n" in text
    path = tmp_path / "samples.lvm"
    path.write_text(text.replace("Samples\t25\t25\t25\t\n", "Samples\t2s5\t25\t25\t\n"))
    rec = read_csv(path)
    np.testing.assert_allclose(rec.data["torque"], TORQUE, rtol=1e-12)
    messages = [i["message"] for i in rec.meta["issues"] if i["kind"] == "header_mismatch"]
    assert any("'2s5'" in m and "not all counts" in m for m in messages)


def test_lvm_with_comments_on_some_rows_and_an_error_marker(tmp_path):
    """An LVM whose Comment column holds text on some rows only is read by a line-by-line
    pass; the second, narrow parse that tells DAQ markers from empty cells read the raw body
    and failed on those rows: an ArrowInvalid traceback for such a file with one NaN cell. It
    now reads the body as the first parse did."""
    lines = _p("labview.lvm").read_text().split("\n")
    head = next(i for i, line in enumerate(lines) if line.startswith("X_Value")) + 1
    lines[head + 2] += "\tvalve opened"
    cells = lines[head + 4].split("\t")
    lines[head + 4] = "\t".join([cells[0], "NaN"] + cells[2:])
    path = tmp_path / "comments.lvm"
    path.write_text("\n".join(lines))
    rec = read_csv(path)
    torque = rec.data["torque"].to_numpy()
    assert np.flatnonzero(np.isnan(torque)).tolist() == [4]
    np.testing.assert_allclose(np.delete(torque, 4), np.delete(TORQUE, 4), rtol=1e-12)
    [marker] = [i for i in rec.meta["issues"] if i["kind"] == "error_marker"]
    assert marker["channel"] == "torque" and "'NaN'" in marker["message"]


def test_preamble_in_header():
    h = read_csv(_p("preamble_rate_no_time.csv")).meta["header"]
    assert h["Test"] == "rapid engagement 7" and h["Bench"] == "SSS-3"
    h = read_csv(_p("catman_ascii.txt")).meta["header"]
    assert h["Kommentar"] == "Schnelleinkupplung, Prüfstand SSS-3"
    assert h["channel_rows"][0] == ["Zeitkanal", "Messflansch T40B", "Inkrementalgeber",
                                    "Inkrementalgeber"]
    h = read_csv(_p("semicolon_keyvalue_preamble.csv")).meta["header"]
    assert h["Prüfstand"] == "SSS-3"


def test_lvm_sample_count_mismatch_is_reported():
    issues = read_csv(_p("labview.lvm")).issues
    assert [i["kind"] for i in issues] == ["header_mismatch"]
    assert "Samples [25]" in issues[0]["message"] and issues[0]["count"] == 20


def test_error_markers_are_nan_and_reported():
    rec = read_csv(_p("error_markers.csv"))
    tq = rec.data["torque"].to_numpy()
    assert np.flatnonzero(np.isnan(tq)).tolist() == [3, 4, 9]
    assert np.flatnonzero(np.isnan(rec.data["speed_drive"].to_numpy())).tolist() == [12]
    markers = {(i["channel"], i["message"].split("'")[1]): i for i in rec.issues
               if i["kind"] == "error_marker"}
    assert set(markers) == {("torque", "OverRange"), ("torque", "-inf"), ("speed_drive", "NaN")}
    assert markers[("torque", "OverRange")]["count"] == 2
    assert markers[("torque", "OverRange")]["where"] == "line 5"
    assert markers[("torque", "OverRange")]["start"] == pytest.approx(0.003)
    assert markers[("torque", "-inf")]["where"] == "line 11"
    np.testing.assert_allclose(np.delete(tq, [3, 4, 9]), np.delete(TORQUE, [3, 4, 9]))


def test_gaps_and_nan_runs_are_kept_and_reported():
    rec = read_csv(_p("gap_and_nan.csv"))
    assert len(rec.data) == N - 3  # nothing inserted
    gaps = [i for i in rec.issues if i["kind"] == "gap"]
    assert len(gaps) == 1 and gaps[0]["count"] == 3
    assert gaps[0]["start"] == pytest.approx(0.007) and gaps[0]["end"] == pytest.approx(0.011)
    runs = [i for i in rec.issues if i["kind"] == "nan_run"]
    assert len(runs) == 1 and runs[0]["count"] == 3 and runs[0]["channel"] == "speed_drive"
    assert int(np.isnan(rec.data["speed_drive"]).sum()) == 3  # never interpolated
    assert not [i for i in rec.issues if i["kind"] == "error_marker"]  # empty cells: no marker


def test_exact_duplicate_row_dropped_and_reported():
    rec = read_csv(_p("duplicate_row.csv"))
    assert len(rec.data) == N
    np.testing.assert_allclose(rec.data["torque"], TORQUE)
    (dup,) = [i for i in rec.issues if i["kind"] == "duplicate_row"]
    assert dup["count"] == 1 and dup["where"] == "line 6"


@pytest.mark.parametrize("name, pattern", [
    ("bad_empty.csv", "file is empty"),
    ("bad_header_only.csv", "no data rows"),
    ("bad_non_numeric.csv", r"line 7, column 2 \('torque \[N·m\]'\): non-numeric cell '12.5x'"),
    ("bad_mixed_decimal.tsv", r"line 11, column 2: mixed decimal separators"),
    ("bad_unknown_unit.csv", "unknown unit 'Nmx'"),
    ("bad_no_torque.csv", r"no torque channel.*'speed drive' \[rpm\], 'temperature' \[°C\]"),
    ("bad_ambiguous_torque.csv", r"ambiguous torque channel.*'Torque A' \[N·m\], 'Torque B'"),
    ("bad_duplicate_time.csv", r"line 9: time 0.006 s is repeated with different values"),
    ("bad_backwards_time.csv", r"line 14: time goes backwards"),
    ("bad_no_unit.csv", r"column 'torque'.*has no unit"),
])
def test_bad_files_raise_naming_file_and_place(name, pattern):
    with pytest.raises(IngestError, match=pattern) as exc:
        read_csv(_p(name))
    assert str(exc.value).startswith(str(_p(name)))


def test_sort_reorders_and_reports():
    rec = read_csv(_p("bad_backwards_time.csv"), sort=True)
    np.testing.assert_allclose(rec.time, T, atol=1e-12)
    np.testing.assert_allclose(rec.data["torque"], TORQUE)
    kinds = [i["kind"] for i in rec.issues]
    assert "backwards_time" in kinds and "sorted" in kinds
    rec = read_csv(_p("bad_duplicate_time.csv"), sort=True)
    (dup,) = [i for i in rec.issues if i["kind"] == "duplicate_time"]
    assert dup["where"] == "line 9" and len(rec.data) == N - 1
    assert rec.data["torque"].iloc[6] == TORQUE[6]  # the first of the repeated time is kept


def test_explicit_channels_and_units():
    rec = read_csv(_p("bad_ambiguous_torque.csv"), channels={"torque": "Torque B"})
    assert rec.meta["channels"]["torque"]["source"] == "Torque B"
    np.testing.assert_allclose(rec.data["Torque A"], TORQUE)
    rec = read_csv(_p("bad_no_unit.csv"), units={"torque": "kN·m"})
    np.testing.assert_allclose(rec.data["torque"], TORQUE * 1e3)
    rec = read_csv(_p("bad_no_unit.csv"), assume_si=True)
    assert rec.meta["channels"]["torque"]["assumed_unit"] is True
    assert rec.meta["time"]["unit_assumed"].startswith("s (the file states no unit")
    rec = read_csv(_p("bad_no_torque.csv"), channels={"torque": "temperature"},
                   units={"temperature": "N·m"})
    assert rec.data["torque"].iloc[0] == 40.0


def test_options_time_column_rate_and_unknown():
    rec = read_csv(_p("plain_comma.csv"), time_column="none", rate=500.0)
    np.testing.assert_allclose(rec.time, I / 500.0)
    assert "time" in rec.data.columns and rec.meta["nominal_rate"] == 500.0
    assert rec.meta["channels"]["time"]["si_unit"] == "s"
    with pytest.raises(IngestError, match="no column 'zeit' in the file"):
        read_csv(_p("plain_comma.csv"), time_column="zeit")
    with pytest.raises(TypeError, match="unexpected option"):
        read_csv(_p("plain_comma.csv"), skiprows=3)
    with pytest.raises(FileNotFoundError):
        read_csv(DIR / "no_such_file.csv")


def _big(tmp_path, name, rows, header="time [s],torque [N·m]\n", enc="utf-8"):
    p = tmp_path / name
    p.write_bytes((header + "".join(r + "\n" for r in rows)).encode(enc))
    return p


def test_bad_cell_beyond_the_sniffed_block_names_its_line(tmp_path):
    rows = [f"{i / 1000:.3f},{100 + i * 0.001:.6f}" for i in range(8000)]  # > 64 KiB
    rows[6000] = "6.000,Overload"
    with pytest.raises(IngestError, match=r"line 6002, column 2.*non-numeric cell 'Overload'"):
        read_csv(_big(tmp_path, "a.csv", rows))
    rows[6000] = "6.000,100.5;"
    with pytest.raises(IngestError, match=r"line 6002, column 2"):
        read_csv(_big(tmp_path, "b.csv", rows))
    rows = [f"{i / 1000:.3f};{100 + i * 0.001:.6f}".replace(".", ",") for i in range(8000)]
    rows[7000] = "7,000;100.5"
    with pytest.raises(IngestError, match=r"line 7002, column 2.*mixed decimal separators"):
        read_csv(_big(tmp_path, "c.csv", rows, header="t [s];torque [N·m]\n"))
    rows[7000] = "7,000;1,5;3"
    with pytest.raises(IngestError, match=r"line 7002: 3 fields where the header has 2"):
        read_csv(_big(tmp_path, "d.csv", rows, header="t [s];torque [N·m]\n"))


def test_markers_beyond_the_sniffed_block(tmp_path):
    rows = [f"{i / 1000:.3f},{100 + i * 0.001:.6f}" for i in range(8000)]
    rows[7000] = "7.000,OverRange"
    rec = read_csv(_big(tmp_path, "a.csv", rows, enc="latin-1"))
    (mk,) = [i for i in rec.issues if i["kind"] == "error_marker"]
    assert mk["where"] == "line 7002" and mk["start"] == pytest.approx(7.0)
    assert np.isnan(rec.data["torque"].iloc[7000]) and len(rec.data) == 8000


def test_lvm_without_x_column(tmp_path):
    text = _p("labview.lvm").read_text("utf-8").replace("X_Columns\tOne", "X_Columns\tNo")
    lines = text.splitlines()
    head_end = lines.index("X_Value\tTorque\tSpeed Drive\tSpeed Driven\tComment")
    lines[head_end] = "Torque\tSpeed Drive\tSpeed Driven\tComment"
    body = [ln.split("\t", 1)[1] for ln in lines[head_end + 1:]]
    text = "\n".join(lines[:head_end + 1] + body) + "\n"
    text = text.replace("X0\t0,0000000000000000E+0", "X0\t2,0000000000000000E+0")
    p = tmp_path / "x.lvm"
    p.write_text(text, "utf-8")
    rec = read_csv(p)
    np.testing.assert_allclose(rec.time, 2.0 + T, atol=1e-12)
    np.testing.assert_allclose(rec.data["torque"], TORQUE)
    assert rec.meta["time"]["form"] == "rate"


def test_utf8_bom_and_crlf(tmp_path):
    p = tmp_path / "bom.csv"
    p.write_bytes(b"\xef\xbb\xbf" + _p("plain_comma.csv").read_bytes().replace(b"\n", b"\r\n"))
    rec = read_csv(p)
    np.testing.assert_allclose(rec.data["torque"], TORQUE)
    assert rec.meta["channels"]["torque"]["source"] == "torque"


def _recording_with_nan():
    rec = read_csv(_p("error_markers.csv"))
    rec.meta["start_time"] = "2024-05-14T10:21:33.250000+00:00"
    rec.meta["nominal_rate"] = 1000.0
    return rec


@pytest.mark.parametrize("dialect", ["plain", "semicolon_decimal_comma", "header"])
def test_write_read_round_trip_is_exact(tmp_path, dialect):
    rec = _recording_with_nan()
    rng = np.random.default_rng(7)
    rec.data["torque"] = rec.data["torque"] * (1 + rng.normal(size=len(rec.data)) * 1e-3)
    out = write_csv(rec, tmp_path / "out.csv", dialect=dialect)
    back = read_csv(out)
    assert list(back.data.columns) == list(rec.data.columns)
    assert np.array_equal(back.time, rec.time)
    for c in rec.data.columns:  # bit-exact, NaN where NaN
        assert np.array_equal(back.data[c].to_numpy(), rec.data[c].to_numpy(), equal_nan=True)
    if dialect == "header":
        assert back.meta["start_time"] == rec.meta["start_time"]
        assert back.meta["nominal_rate"] == 1000.0
        assert back.meta["header"]["Source sha256"] == rec.meta["sha256"]
    if dialect == "semicolon_decimal_comma":
        assert back.meta["decimal"] == "," and back.meta["delimiter"] == ";"


def test_write_refuses_to_overwrite(tmp_path):
    rec = read_csv(_p("plain_comma.csv"))
    out = write_csv(rec, tmp_path / "x.csv")
    with pytest.raises(FileExistsError):
        write_csv(rec, out)
    write_csv(rec, out, force=True, dialect="header")
    assert out.read_text("utf-8").startswith("clutchbench recording")
    with pytest.raises(ValueError, match="unknown CSV dialect"):
        write_csv(rec, tmp_path / "y.csv", dialect="excel")


if __name__ == "__main__":
    for path in write_samples():
        print(path)


def test_matlab_duration_text_is_a_clear_error(tmp_path):
    """MATLAB writetable of a timetable writes row times as '0.001 sec' (notes/ingest.md)."""
    p = tmp_path / "matlab.csv"
    p.write_text("Time,Torque\n0 sec,1.0\n0.001 sec,2.0\n0.002 sec,3.0\n")
    with pytest.raises(IngestError, match=r"line 2: time cell '0 sec' is duration text") as exc:
        read_csv(p)
    assert str(exc.value).startswith(str(p))


def test_the_csv_reader_has_let_go_of_its_python_objects_when_a_read_returns():
    """Arrow's threaded CSV reader released the Python stream it read (and its copy of the
    invalid-row handler) on a worker thread after read_csv had returned, taking the GIL to do
    so; where the interpreter was exiting by then, the process aborted ("terminate called
    without an active exception", exit 134: `clutchbench detect` on a file refused right after
    its parse, 3-7 of 30-60 runs on a loaded machine). With pa.PythonFile and read_csv alone,
    11 of 50 reads of this body still held the stream on return. The read now returns once
    Arrow has let go of it, and the parse options (with the handler) are made once and kept,
    so that the worker's copy is never the last."""
    import io
    import sys

    import pyarrow.csv as pacsv

    from ingest.csv_table import _parse_options, _read_python_stream

    body = b"".join(b"%d,%d\n" % (i, i * i) for i in range(20000))
    options = dict(read_options=pacsv.ReadOptions(column_names=["a", "b"]),
                   parse_options=_parse_options(","))
    for _ in range(50):
        src = io.BytesIO(body)
        held = sys.getrefcount(src)
        table = _read_python_stream(src, **options)
        assert sys.getrefcount(src) == held
        assert table.num_rows == 20000
    assert _parse_options(",") is _parse_options(",")
    assert _parse_options(";") is not _parse_options(",")


def test_a_non_utf8_files_marker_pass_has_let_go_of_its_transcoder_when_a_read_returns(
        tmp_path, monkeypatch):
    """A file not in UTF-8 (cp1252, as Windows exporters write) is transcoded by a Python
    object (pyarrow's Transcoder) that Arrow's threaded reader releases on a worker thread,
    as it does the Python stream of test_the_csv_reader_has_let_go_...: the error-marker pass
    read the file through Arrow's own file, with no wait, and 4 of 20 reads of this file
    returned with its Transcoder still held, the process free to exit (and abort) meanwhile.
    It reads through the Python stream now, returning once Arrow has let go of it."""
    import weakref

    import pyarrow.lib

    made = []

    class Spy(pyarrow.lib.Transcoder):
        def __init__(self, *args):
            super().__init__(*args)
            made.append(weakref.ref(self))

    monkeypatch.setattr(pyarrow.lib, "Transcoder", Spy)
    p = tmp_path / "latin.csv"
    rows = "".join(f"{k / 1000:.3f};{'Fehler' if k == 100 else 5 + k % 7};{600 + k % 3}\n"
                   for k in range(3000))
    p.write_text("Zeit [s];Drehmoment [N·m];Drehzahl Antrieb [U/min]\n" + rows,
                 encoding="cp1252")
    for _ in range(50):
        made.clear()
        rec = read_csv(p)
        assert len(made) == 2  # the parse's and the marker pass's
        assert all(ref() is None for ref in made)
    assert any(i["kind"] == "error_marker" for i in rec.meta["issues"])
