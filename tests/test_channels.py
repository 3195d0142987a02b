"""Channel mapping: names and units -> canonical channels (ingest/channels.py)."""

import math

import pytest

from ingest.channels import is_time_name, map_channels, split_name_unit
from ingest.recording import IngestError

RPM = 2 * math.pi / 60


@pytest.mark.parametrize("header, expected", [
    ("Torque [N·m]", ("Torque", "N·m")),
    ("Torque (Nm)", ("Torque", "Nm")),
    ("Torque/kN·m", ("Torque", "kN·m")),
    ("Torque in lbf·ft", ("Torque", "lbf·ft")),
    ("MD1 Torque", ("MD1 Torque", None)),
    ("n_in/n_out", ("n_in/n_out", None)),
    ("Zeit [s]", ("Zeit", "s")),
    (" speed drive [rpm] ", ("speed drive", "rpm")),
    # a unit after the last underscore, as scripts and loggers write it (torque_Nm was "no
    # unit" and needed --unit), but only a torque's or a speed's: the rest stay names
    ("torque_Nm", ("torque", "Nm")),
    ("Torque_kNm", ("Torque", "kNm")),
    ("speed_drive_rpm", ("speed_drive", "rpm")),
    ("torque_meter", ("torque_meter", None)),
    ("n_in", ("n_in", None)),
    ("speed_out", ("speed_out", None)),
    ("time_ms", ("time_ms", None)),
    ("Temp_C", ("Temp_C", None)),
    ("MD_1", ("MD_1", None)),
])
def test_split_name_unit(header, expected):
    assert split_name_unit(header) == expected


@pytest.mark.parametrize("name", ["Torque", "MD1 Torque", "Drehmoment", "torque_meter",
                                  "TorqueMeter", "trq"])
def test_torque_names(name):
    m = map_channels([("time2", "s"), (name, "N·m"), ("Temp", "°C")], path="f.csv")
    assert m["torque"] == (name, "N·m")
    assert m.factor("torque") == 1.0


@pytest.mark.parametrize("unit, factor", [("N·m", 1.0), ("kN·m", 1e3), ("N·mm", 1e-3),
                                          ("kNm", 1e3), ("lbf·ft", 1.3558179483314004)])
def test_torque_symbol_with_unit(unit, factor):
    m = map_channels([("T", unit)])
    assert m["torque"] == ("T", unit)
    assert m.factor("torque") == pytest.approx(factor, rel=1e-12)


def test_symbol_without_torque_unit_is_not_torque():
    with pytest.raises(IngestError, match="no torque channel"):
        map_channels([("T", "s"), ("M", None)], path="f.csv")


def test_unit_alone_identifies_single_torque_column():
    m = map_channels([("MD1", "N·m"), ("n", "rpm")])
    assert m["torque"][0] == "MD1"
    assert m["n"] == ("n", "rpm")  # a speed with no side stays under its own name
    assert m.factor("n") == pytest.approx(RPM, rel=1e-12)


@pytest.mark.parametrize("drive, driven", [
    ("speed drive", "speed driven"), ("engaging speed", "output speed"), ("n_in", "n_out"),
    ("Drehzahl Antrieb", "Drehzahl Abtrieb"), ("DriveSpeed", "DrivenSpeed"),
    ("input shaft speed", "load speed"),
])
def test_speed_sides(drive, driven):
    m = map_channels([(driven, "rad/s"), ("Torque", "N·m"), (drive, "rpm")])
    assert m["speed_drive"] == (drive, "rpm")
    assert m["speed_driven"] == (driven, "rad/s")
    assert m.factor("speed_drive") == pytest.approx(RPM, rel=1e-12)
    assert m.factor("speed_driven") == 1.0
    assert list(m)[:3] == ["torque", "speed_drive", "speed_driven"]


def test_speed_in_hz_is_revolutions_per_second():
    m = map_channels([("Torque", "N·m"), ("n_in", "Hz"), ("Frequency", "Hz")])
    assert m.factor("speed_drive") == pytest.approx(2 * math.pi, rel=1e-12)
    # a frequency that is not a shaft speed is not multiplied by 2π
    assert m.factor("Frequency") == 1.0 and m.si_units["Frequency"] == "Hz"


def test_explicit_wins_and_accepts_header_text():
    cols = [("Torque A", "N·m"), ("Torque B", "kN·m")]
    with pytest.raises(IngestError, match="ambiguous torque"):
        map_channels(cols, path="f.csv")
    m = map_channels(cols, {"torque": "Torque B [kN·m]"}, path="f.csv")
    assert m["torque"] == ("Torque B", "kN·m") and m.factor("torque") == 1e3
    assert m["Torque A"] == ("Torque A", "N·m")


def test_explicit_none_switches_a_channel_off():
    m = map_channels([("Torque", "N·m"), ("n_in", "rpm")], {"speed_drive": None})
    assert "speed_drive" not in m and m["n_in"] == ("n_in", "rpm")


def test_ambiguous_speed_is_kept_with_note():
    m = map_channels([("Torque", "N·m"), ("n_in A", "rpm"), ("n_in B", "rpm")])
    assert "speed_drive" not in m
    assert "could be speed_drive" in m.meta()["n_in A"]["note"]


def test_missing_torque_lists_columns():
    with pytest.raises(IngestError) as exc:
        map_channels([("a", "rpm"), ("b", None)], path="bench.csv")
    text = str(exc.value)
    assert text.startswith("bench.csv") and "'a' [rpm]" in text and "'b' [no unit]" in text


def test_explicit_unknown_column():
    with pytest.raises(IngestError, match="no column 'MD2' in the file"):
        map_channels([("Torque", "N·m")], {"torque": "MD2"}, path="f.csv")


def test_wrong_kind_unit_for_explicit_torque():
    with pytest.raises(IngestError, match="not a unit of torque"):
        map_channels([("x", "rpm")], {"torque": "x"}, path="f.csv")


def test_unknown_unit_and_missing_unit():
    with pytest.raises(IngestError, match="unknown unit 'Nmx'"):
        map_channels([("Torque", "N·m"), ("x", "Nmx")], path="f.csv")
    with pytest.raises(IngestError, match="has no unit"):
        map_channels([("Torque", None)], path="f.csv")
    m = map_channels([("Torque", None)], assume_si=True)
    assert m.meta()["torque"]["assumed_unit"] is True
    m = map_channels([("Torque", None)], units={"Torque": "kN·m"})
    assert m.factor("torque") == 1e3


def test_meta_entry():
    meta = map_channels([("MD1 Torque", "kN·m"), ("n_out", "rpm")]).meta()
    assert meta["torque"] == {"source": "MD1 Torque", "unit": "kN·m", "si_unit": "N·m",
                              "factor": 1000.0, "kind": "torque"}
    assert meta["speed_driven"]["si_unit"] == "rad/s"


def test_duplicate_column_name():
    with pytest.raises(IngestError, match="appears twice"):
        map_channels([("Torque", "N·m"), ("Torque", "N·m")], path="f.csv")


@pytest.mark.parametrize("name, expected", [("Time", True), ("Zeit", True), ("X_Value", True),
                                            ("t", True), ("time_ms", True), ("Torque", False)])
def test_is_time_name(name, expected):
    assert is_time_name(name) is expected


def test_a_csv_naming_its_units_after_an_underscore_reads_without_unit_options(tmp_path):
    """time_s, torque_Nm, speed_drive_rpm: read as they say, with no --unit or --assume-si
    (the torque was refused as having no unit)."""
    from ingest import read

    p = tmp_path / "log.csv"
    rows = "".join(f"{k / 1000:.3f},{5 + k % 7},{600 + k % 3}\n" for k in range(50))
    p.write_text("time_s,torque_kNm,speed_drive_rpm\n" + rows, encoding="utf-8")
    rec = read(p)
    assert rec.data["torque"].iloc[1] == pytest.approx(6e3, rel=1e-12)
    assert rec.data["speed_drive"].iloc[1] == pytest.approx(601 * RPM, rel=1e-12)


@pytest.mark.parametrize("header, expected", [
    ("Drehzahl 1/min", ("Drehzahl", "1/min")),
    ("Drehzahl U/min", ("Drehzahl", "U/min")),
    ("n_1/min", ("n", "1/min")),
    ("speed_drive_rad/s", ("speed_drive", "rad/s")),
    ("omega rev/min", ("omega", "rev/min")),
    ("Torque/kN·m", ("Torque", "kN·m")),
])
def test_a_speed_unit_with_a_slash_after_a_space_or_an_underscore_is_read_whole(header, expected):
    """'Drehzahl 1/min', 'n_1/min', 'speed_drive_rad/s': the slash form took the word before
    the slash as the name's ('Drehzahl 1', 'speed_drive_rad') and the unit as the time after
    it (min, s), so the speed was no speed channel and read 60 times too large, as a time."""
    assert split_name_unit(header) == expected


def test_a_speed_in_1_per_min_after_an_underscore_reads_as_a_speed(tmp_path):
    from ingest import read

    p = tmp_path / "log.csv"
    rows = "".join(f"{k / 1000:.3f},{5 + k % 7},{600 + k % 3}\n" for k in range(50))
    p.write_text("time_s,torque_Nm,speed_drive_1/min\n" + rows, encoding="utf-8")
    rec = read(p)
    assert rec.data["speed_drive"].iloc[1] == pytest.approx(601 * RPM, rel=1e-12)


@pytest.mark.parametrize("header", ["n_drive_1kHz", "speed_1Hz", "torque_1kNm"])
def test_a_number_after_an_underscore_is_no_unit(header):
    """'n_drive_1kHz' (a channel named with its sample rate) was read as a speed in units of
    1 kHz (601 as 3.8e6 rad/s, silently; it was refused as having no unit before 1092f8c):
    pint takes a leading 1 as a factor. A unit after an underscore starts with a letter."""
    assert split_name_unit(header) == (header, None)


def test_an_energy_column_is_not_taken_for_the_torque(tmp_path):
    """'E_kJ' beside a torque column not named as one ('MD1', no unit) was read as the torque
    channel, in J (the engagements found on the friction work); it is refused as no torque
    channel, naming the columns, as before 1092f8c."""
    from ingest import read

    p = tmp_path / "log.csv"
    rows = "".join(f"{k / 1000:.3f},{5 + k % 7},{600 + k % 3}\n" for k in range(50))
    p.write_text("time_s,MD1,E_kJ\n" + rows, encoding="utf-8")
    with pytest.raises(IngestError, match="no torque channel"):
        read(p)
