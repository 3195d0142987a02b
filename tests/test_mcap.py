"""MCAP reader and writer, against the sample files of tests/data/mcap (made by make_samples.py,
so every value is known in closed form) and against the mcap library's own ``iter_messages``.

Tolerances: values that go through no unit conversion must come back bit for bit (the writers
store float64 / JSON repr, which round-trips exactly); converted values (rpm, kN·m) within
1e-12 relative; times within 1e-12 s (payload seconds) or exactly (integer ns / 1e9).

This file: the sample files, windows and topics, channel mapping on MCAP input, and the helpers
shared with test_mcap_chunks.py (order, compression, CRC), test_mcap_write.py (write_mcap round
trips, the index read) and test_mcap_damage.py (damaged and unindexed files).
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

import ingest
from ingest.mcap import read_mcap
from ingest.recording import IngestError, Recording

DATA = Path(__file__).parent / "data" / "mcap"
_spec = importlib.util.spec_from_file_location("make_samples", DATA / "make_samples.py")
samples = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(samples)

EXPECTED = samples.expected()
T0_ISO = "2025-12-06T05:46:40+00:00"
READERS = ("chunks", "iter_messages")
INDEXED = ["json_single", "json_arrays", "ros2_float64", "ros2_wrench", "protobuf", "block"]


@pytest.fixture(params=["inline", "threads"])
def chunk_threads(request, monkeypatch):
    """Run a test with the chunk reader decompressing inline and in its worker threads (the
    sample files are short: without this they would only ever take the inline path)."""
    import ingest.mcap_chunks as im

    monkeypatch.setattr(im, "INLINE_CHUNKS", 10**9 if request.param == "inline" else 0)
    return request.param


def read(name, **kw):
    return read_mcap(DATA / f"{name}.mcap", progress=False, **kw)


def assert_same_recording(a: Recording, b: Recording) -> None:
    pd.testing.assert_frame_equal(a.data, b.data, check_exact=True)
    for key in ("channels", "issues", "start_time", "nominal_rate", "measured_rate",
                "time_source", "sha256"):
        assert a.meta[key] == b.meta[key], key


# --------------------------------------------------------------------------------------------
# every sample file to its known values
# --------------------------------------------------------------------------------------------
# file -> (channels present, time source, relative tolerance of the values, channel units)
SAMPLES = {
    "json_single": (["torque", "speed_drive", "speed_driven"], "payload 't'", 1e-12,
                    {"torque": "N·m", "speed_drive": "rpm"}),
    "json_arrays": (["torque", "speed_drive", "speed_driven"], "payload 't0' + dt", 1e-12,
                    {"torque": "kN*m", "speed_drive": "rad/s"}),
    "ros2_float64": (["torque", "speed_drive"], "log time", 0.0,
                     {"torque": "N·m", "speed_drive": "rpm"}),
    "ros2_wrench": (["torque"], "payload 'header.stamp'", 0.0, {"torque": "N*m"}),
    "protobuf": (["torque", "speed_drive"], "payload 'stamp'", 0.0,
                 {"torque": "N·m", "speed_drive": "rad/s"}),
    "block": (["torque", "speed_drive", "speed_driven"], "payload block time", 0.0,
              {"torque": "N·m", "speed_drive": "rad/s"}),
    "unindexed": (["torque", "speed_drive", "speed_driven"], "log time", 0.0,
                  {"torque": "N*m", "speed_drive": "rad/s"}),
}


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_sample_file_values(name):
    cols, time_source, rtol, units = SAMPLES[name]
    rec = read(name)
    assert list(rec.data.columns) == cols
    assert len(rec.data) == samples.N == 400
    # 1 kHz from 0: the index is i / 1000 s (payload seconds to 1e-12 s, ns exactly)
    np.testing.assert_allclose(rec.time, np.arange(400) / 1000.0, rtol=0, atol=1e-12)
    assert rec.time[0] == 0.0
    for c in cols:
        np.testing.assert_allclose(rec.data[c].to_numpy(), EXPECTED[c].to_numpy(), rtol=rtol,
                                   atol=0)
    assert rec.meta["format"] == "mcap"
    assert rec.meta["start_time"] == T0_ISO
    assert rec.meta["time_source"] == time_source
    assert rec.meta["issues"] == []
    assert rec.meta["measured_rate"] == pytest.approx(1000.0, rel=1e-9)
    for canon, unit in units.items():
        assert rec.meta["channels"][canon]["unit"] == unit
        assert rec.meta["channels"][canon]["si_unit"] == ingest.CANONICAL_UNITS[canon]
    assert len(rec.meta["sha256"]) == 64
    assert rec.meta["processing"][-1]["step"] == "read_mcap"


def test_rpm_and_knm_conversion_factors():
    rec = read("json_single")
    assert rec.meta["channels"]["speed_drive"]["factor"] == pytest.approx(2 * np.pi / 60,
                                                                         rel=1e-15)
    rec = read("json_arrays")
    assert rec.meta["channels"]["torque"]["factor"] == pytest.approx(1000.0, rel=1e-15)
    assert rec.meta["nominal_rate"] is None or rec.meta["nominal_rate"] == pytest.approx(1000.0)


def test_stated_rate_and_mcap_meta():
    rec = read("json_single")
    assert rec.meta["nominal_rate"] == 1000.0  # channel metadata "rate"
    m = rec.meta["mcap"]
    assert m["indexed"] is True and m["messages_decoded"] == 400
    assert m["chunks"] == m["chunks_read"] > 1
    assert m["topics"] == {"/bench": {"messages": 400, "samples": 400,
                                      "time_source": "payload 't'"}}
    assert m["start_time_source"] == "log time of the first message"  # payload time relative


@pytest.mark.parametrize("name", INDEXED)
@pytest.mark.parametrize("window", [(None, None), (0.1, 0.2), (0.0995, 0.3005), (0.25, None)])
def test_chunk_reader_equals_iter_messages(name, window, chunk_threads):
    """The hand-parsed chunk path gives exactly what the library's iter_messages gives."""
    s, e = window
    a = read(name, start=s, end=e, reader="chunks")
    b = read(name, start=s, end=e, reader="iter_messages")
    assert_same_recording(a, b)
    assert a.meta["mcap"]["chunks_read"] == b.meta["mcap"]["chunks_read"]


# --------------------------------------------------------------------------------------------
# time windows and topics
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", INDEXED + ["unindexed"])
def test_window_is_half_open_on_the_time_axis(name):
    rec = read(name, start=0.1, end=0.2)
    np.testing.assert_allclose(rec.time, np.arange(100, 200) / 1000.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rec.torque, EXPECTED.torque.to_numpy()[100:200], rtol=1e-12)
    step = rec.meta["processing"][-1]
    assert step["params"]["start"] == 0.1 and step["params"]["end"] == 0.2


def test_window_matches_iter_messages_starting_at_ending_before():
    """ros2_float64 is on log time: the window [0.1, 0.2) s is the library's
    [T0 + 100 ms, T0 + 200 ms) in ns, message for message."""
    with open(DATA / "ros2_float64.mcap", "rb") as fh:
        logs = [m.log_time for _, ch, m in make_reader(fh).iter_messages(
            topics=["/torque"], starting_at=samples.T0_NS + 100_000_000,
            ending_before=samples.T0_NS + 200_000_000)]
    rec = read("ros2_float64", start=0.1, end=0.2)
    np.testing.assert_array_equal(rec.time, (np.array(logs) - samples.T0_NS) / 1e9)
    assert rec.meta["mcap"]["chunks_read"] < rec.meta["mcap"]["chunks"]


def test_window_with_absolute_times():
    rec = read("ros2_wrench", start="2025-12-06T05:46:40.050Z",
               end=pd.Timestamp("2025-12-06 05:46:40.075", tz="UTC"))
    np.testing.assert_allclose(rec.time, np.arange(50, 75) / 1000.0, atol=1e-12)
    with pytest.raises(IngestError, match="empty time window"):
        read("block", start=0.2, end=0.1)
    with pytest.raises(IngestError, match=r"no samples in the window"):
        read("block", start=5.0, end=6.0)


def test_topic_selection():
    both = read("ros2_float64")
    only = read("ros2_float64", topics="/torque")
    assert list(only.data.columns) == ["torque"]
    np.testing.assert_array_equal(only.torque, both.torque)
    assert only.meta["processing"][-1]["params"]["topics"] == ["/torque"]
    with pytest.raises(IngestError, match=r"no topic '/nope' in the file, .*; topics found: "
                                          r"\['/speed_drive', '/torque'\]"):
        read("ros2_float64", topics=["/nope"])
    with pytest.raises(IngestError, match="no torque channel"):
        read("ros2_float64", topics=["/speed_drive"])
    with pytest.raises(IngestError, match="no topic '/nope'"):
        read("unindexed", topics=["/nope"])


def test_wrench_axis_option():
    assert read("ros2_wrench").meta["channels"]["torque"]["source"] == \
        "torque_meter/wrench.torque.z"
    x = read("ros2_wrench", axis="x")
    np.testing.assert_array_equal(x.torque, -EXPECTED.torque.to_numpy())
    y = read("ros2_wrench", axis="y")
    np.testing.assert_array_equal(y.torque, np.full(400, 0.5))
    with pytest.raises(IngestError, match="axis='w'"):
        read("ros2_wrench", axis="w")


def test_ros2_units_are_si_by_rep_103():
    rec = read("ros2_float64")
    ch = rec.meta["channels"]["torque"]
    assert ch["unit"] == "N·m" and ch["factor"] == 1.0 and "assumed_unit" not in ch
    assert "REP 103" in ch["note"]
    # a declared unit wins over the convention
    assert rec.meta["channels"]["speed_drive"]["unit"] == "rpm"
    # the same values as JSON without units are not taken as SI: that would be a guess
    with pytest.raises(IngestError, match="has no unit"):
        read("unindexed", units={"torque": None})


# --------------------------------------------------------------------------------------------
# channel mapping, time-axis problems and the progress bar on MCAP input
# --------------------------------------------------------------------------------------------
def _json_file(path: Path, rows: list[dict], *, meta: dict | None = None) -> Path:
    with open(path, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD, chunk_size=512)
        w.start()
        cid = w.register_channel("/bench", "json", 0, metadata=meta or {})
        for i, row in enumerate(rows):
            w.add_message(cid, 1000 + i * 1_000_000, json.dumps(row).encode(),
                          1000 + i * 1_000_000)
        w.finish()
    return path


def test_ambiguous_torque_lists_the_fields_and_explicit_channels_win(tmp_path):
    rows = [{"t": i / 1000, "Torque A [N·m]": 1.0 + i, "Torque B [kN·m]": 2.0 + i,
             "n_in [rpm]": 60.0} for i in range(30)]
    p = _json_file(tmp_path / "two.mcap", rows)
    with pytest.raises(IngestError) as err:
        read_mcap(p, progress=False)
    text = str(err.value)
    assert text.startswith(str(p)) and "ambiguous torque channel" in text
    assert "'Torque A' [N·m], 'Torque B' [kN·m]" in text and "'n_in' [rpm]" in text
    rec = read_mcap(p, progress=False, channels={"torque": "Torque B"})
    np.testing.assert_allclose(rec.torque, (2.0 + np.arange(30)) * 1000, rtol=1e-15)
    np.testing.assert_array_equal(rec.data["Torque A"], 1.0 + np.arange(30))  # kept, SI
    assert rec.meta["channels"]["torque"] == {"source": "Torque B", "unit": "kN·m",
                                              "si_unit": "N·m", "factor": 1000.0,
                                              "kind": "torque"}
    np.testing.assert_allclose(rec.data["speed_drive"], 2 * np.pi, rtol=1e-15)
    assert rec.meta["processing"][-1]["params"]["channels"] == {"torque": "Torque B"}
    with pytest.raises(IngestError, match=r"no column 'MD1' in the file, .*; columns found: "
                                          r"'Torque A'"):
        read_mcap(p, progress=False, channels={"torque": "MD1"})


def test_backwards_and_repeated_time_name_the_sample_unless_sorted(tmp_path):
    t = [0.000, 0.001, 0.002, 0.0015, 0.003, 0.004]
    p = _json_file(tmp_path / "back.mcap", [{"t": x, "torque": 10 * x} for x in t],
                   meta={"unit.torque": "N*m"})
    with pytest.raises(IngestError) as err:
        read_mcap(p, progress=False)
    assert err.value.where == "sample 3 of topic '/bench'" and "time goes backwards" in str(
        err.value)
    rec = read_mcap(p, progress=False, sort=True)
    np.testing.assert_array_equal(rec.time, sorted(t))
    np.testing.assert_allclose(rec.torque, 10 * np.array(sorted(t)), rtol=1e-15)
    assert [i["kind"] for i in rec.meta["issues"]][:2] == ["backwards_time", "sorted"]
    rep = _json_file(tmp_path / "rep.mcap",
                     [{"t": x, "torque": v} for x, v in [(0, 1.0), (0.001, 2.0), (0.001, 2.5),
                                                          (0.002, 3.0)]],
                     meta={"unit.torque": "N*m"})
    with pytest.raises(IngestError, match="repeated with different values") as err:
        read_mcap(rep, progress=False)
    assert err.value.where == "sample 2 of topic '/bench'"
    dup = _json_file(tmp_path / "dup.mcap",
                     [{"t": x, "torque": v} for x, v in [(0, 1.0), (0.001, 2.0), (0.001, 2.0),
                                                          (0.002, 3.0)]],
                     meta={"unit.torque": "N*m"})
    rec = read_mcap(dup, progress=False)
    assert len(rec.data) == 3
    assert rec.meta["issues"][0]["kind"] == "duplicate_row" and rec.meta["issues"][0]["count"] == 1


def test_gaps_nan_runs_and_rate_mismatch_are_reported_not_repaired(tmp_path):
    t = [i / 1000 for i in range(50) if not 20 <= i < 25]
    rows = [{"t": x, "torque": (math_nan if 30 <= round(x * 1000) < 33 else 1.0)}
            for x in t for math_nan in [float("nan")]]
    p = tmp_path / "gaps.mcap"
    with open(p, "wb") as fh:  # json.dumps writes NaN as the bare token NaN, as Python reads it
        w = Writer(fh, compression=CompressionType.ZSTD)
        w.start()
        cid = w.register_channel("/bench", "json", 0, metadata={"unit.torque": "N*m",
                                                                "rate": "1000"})
        for i, row in enumerate(rows):
            w.add_message(cid, i, json.dumps(row).encode(), i)
        w.finish()
    rec = read_mcap(p, progress=False)
    assert len(rec.data) == 45  # nothing filled in
    issues = {i["kind"]: i for i in rec.meta["issues"]}
    assert issues["gap"]["count"] == 5 and issues["gap"]["start"] == pytest.approx(0.019)
    assert issues["nan_run"]["count"] == 3 and issues["nan_run"]["start"] == pytest.approx(0.030)
    assert "rate_mismatch" not in issues and rec.meta["nominal_rate"] == 1000.0
    assert np.isnan(rec.torque).sum() == 3
    stated = read_mcap(p, progress=False, rate=900.0)  # the user's rate wins, and is checked
    mismatch = [i for i in stated.meta["issues"] if i["kind"] == "rate_mismatch"]
    assert len(mismatch) == 1 and "900 Hz" in mismatch[0]["message"]


def test_progress_bar_only_when_asked_or_on_a_terminal(capsys):
    read_mcap(DATA / "json_single.mcap", progress=True)
    assert "json_single.mcap" in capsys.readouterr().err  # tqdm writes its bar to stderr
    read_mcap(DATA / "json_single.mcap")  # progress=None: stderr is not a terminal here
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("reader", READERS)
def test_chunk_indexes_without_message_indexes(tmp_path, reader):
    """Chunk indexes but no message indexes (mcap issue #1735): every chunk may hold anything,
    so every chunk in the window is read, and nothing is lost."""
    from mcap.writer import IndexType

    p = tmp_path / "no_msg_index.mcap"
    with open(p, "wb") as fh:
        w = Writer(fh, chunk_size=1024, compression=CompressionType.ZSTD,
                   index_types=IndexType.CHUNK)
        w.start()
        cid = w.register_channel("/bench", "json", 0, metadata={"unit.torque": "N*m"})
        for i, v in enumerate(EXPECTED.torque):
            w.add_message(cid, samples.T0_NS + i * 1_000_000,
                          json.dumps({"torque": v}).encode(), samples.T0_NS + i * 1_000_000)
        w.finish()
    with open(p, "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary.chunk_indexes and not any(c.message_index_offsets
                                             for c in summary.chunk_indexes)
    rec = read_mcap(p, progress=False, reader=reader)
    np.testing.assert_array_equal(rec.torque, EXPECTED.torque.to_numpy())
    part = read_mcap(p, progress=False, reader=reader, topics=["/bench"], start=0.2, end=0.3)
    np.testing.assert_array_equal(part.torque, EXPECTED.torque.to_numpy()[200:300])


@pytest.mark.parametrize("path", [DATA / "block.mcap", DATA / "json_single.mcap",
                                  DATA / "json_arrays.mcap", DATA / "ros2_float64.mcap",
                                  DATA.parent / "csv" / "plain_comma.csv"])
def test_samples_are_freed_with_the_recording_not_by_the_garbage_collector(path):
    """No reference cycle holds a read's arrays: the samples go when the Recording goes. (The
    MCAP collector once kept a bound method on itself; an hour of log then stayed in memory
    until the cyclic collector ran, and the next read had to map fresh pages.)"""
    import gc
    import weakref

    def root(a):
        while isinstance(a.base, np.ndarray):
            a = a.base
        return a

    gc.collect()
    gc.disable()
    try:
        rec = ingest.read(path, progress=False)
        refs = [weakref.ref(root(rec.time)), weakref.ref(root(rec.torque))]
        del rec
        assert [r() for r in refs] == [None, None]
    finally:
        gc.enable()
