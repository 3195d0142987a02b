"""MCAP reader and writer, against the sample files of tests/data/mcap (made by make_samples.py,
so every value is known in closed form) and against the mcap library's own ``iter_messages``.

Tolerances: values that go through no unit conversion must come back bit for bit (the writers
store float64 / JSON repr, which round-trips exactly); converted values (rpm, kN·m) within
1e-12 relative; times within 1e-12 s (payload seconds) or exactly (integer ns / 1e9).
"""

from __future__ import annotations

import importlib.util
import json
import shutil
import struct
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

import ingest
from ingest.mcap import BLOCK_ENCODING, META_RECORD, read_mcap, write_mcap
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
# log-time order, ties, overlapping chunks, compression, CRC
# --------------------------------------------------------------------------------------------
def _shuffled_file(path: Path, compression: CompressionType, *, chunk_size: int = 600,
                   n: int = 240, seed: int = 7) -> np.ndarray:
    """JSON samples written out of log-time order, with ties (several messages per log time),
    small chunks whose time ranges overlap. Payload ``t`` is the rank in log-time order with
    ties broken by file position (the order iter_messages yields), in ms: reading the file
    must give t = 0, 1, 2, ... ms, or the time axis goes backwards and the read fails."""
    rng = np.random.default_rng(seed)
    log_ms = np.repeat(np.arange(n // 2), 2)  # every log time twice: ties
    order = rng.permutation(n)  # file position -> message
    log_in_file = log_ms[order]
    rank = np.lexsort((np.arange(n), log_in_file))  # by log time, then file position
    t_ms = np.empty(n)
    t_ms[rank] = np.arange(n)
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=chunk_size, compression=compression)
        w.start()
        cid = w.register_channel("/bench", "json", 0, metadata={"unit.torque": "N*m"})
        for pos in range(n):
            log = 1_765_000_000_000_000_000 + int(log_in_file[pos]) * 1_000_000
            msg = {"t": t_ms[pos] / 1000.0, "torque": float(t_ms[pos]) * 0.5}
            w.add_message(cid, log, json.dumps(msg).encode(), log, sequence=pos)
        w.finish()
    return t_ms


@pytest.mark.parametrize("compression", [CompressionType.ZSTD, CompressionType.LZ4,
                                         CompressionType.NONE])
@pytest.mark.parametrize("reader", READERS)
def test_log_time_order_with_ties_and_overlapping_chunks(tmp_path, compression, reader,
                                                        chunk_threads):
    p = tmp_path / "shuffled.mcap"
    _shuffled_file(p, compression)
    with open(p, "rb") as fh:
        chunks = sorted(make_reader(fh).get_summary().chunk_indexes,
                        key=lambda c: c.chunk_start_offset)
    assert len(chunks) >= 4
    spans = [(c.message_start_time, c.message_end_time) for c in chunks]
    assert any(a[1] > b[0] for a, b in zip(spans, spans[1:]))  # chunk time ranges overlap
    rec = read_mcap(p, progress=False, reader=reader)
    np.testing.assert_array_equal(rec.time, np.arange(240) / 1000.0)
    np.testing.assert_array_equal(rec.torque, np.arange(240) * 0.5)
    assert rec.meta["issues"] == []


@pytest.mark.parametrize("reader", READERS)
def test_window_on_overlapping_chunks_is_half_open_like_iter_messages(tmp_path, reader):
    """Log-time window [lo, hi) through the index: the same messages iter_messages gives."""
    p = tmp_path / "shuffled.mcap"
    _shuffled_file(p, CompressionType.ZSTD)
    # the payload t is in ms of rank; the log time of rank r is floor(r / 2) ms. Without a
    # payload time the window maps to log time directly, so read log time: drop t.
    p2 = tmp_path / "logtime.mcap"
    with open(p, "rb") as fh, open(p2, "wb") as out:
        w = Writer(out, chunk_size=600, compression=CompressionType.ZSTD)
        w.start()
        cid = w.register_channel("/bench", "json", 0, metadata={"unit.torque": "N*m"})
        for _, _, m in make_reader(fh).iter_messages(log_time_order=False):
            d = json.loads(m.data)
            w.add_message(cid, m.log_time, json.dumps({"torque": d["torque"]}).encode(),
                          m.log_time, sequence=m.sequence)
        w.finish()
    # duplicate log times with different torque: allowed only with sort=True (first kept)
    with pytest.raises(IngestError, match="repeated with different values"):
        read_mcap(p2, progress=False, reader=reader)
    rec = read_mcap(p2, progress=False, reader=reader, sort=True, start=0.010, end=0.050)
    np.testing.assert_array_equal(rec.time, np.arange(10, 50) / 1000.0)
    # first of each tie kept = the one iter_messages yields first
    t0 = 1_765_000_000_000_000_000
    with open(p2, "rb") as fh:
        first = {}
        for _, _, m in make_reader(fh).iter_messages(starting_at=t0 + 10_000_000,
                                                     ending_before=t0 + 50_000_000):
            first.setdefault(m.log_time, json.loads(m.data)["torque"])
    assert len(first) == 40
    np.testing.assert_array_equal(rec.torque, [first[k] for k in sorted(first)])
    kinds = {i["kind"]: i for i in rec.meta["issues"]}
    assert kinds["duplicate_time"]["count"] == 40


def _flip_in_chunk(path: Path, out: Path, which: int = 1) -> int:
    data = bytearray(path.read_bytes())
    with open(path, "rb") as fh:
        chunks = sorted(make_reader(fh).get_summary().chunk_indexes,
                        key=lambda c: c.chunk_start_offset)
    ci = chunks[which]
    at = ci.chunk_start_offset + ci.chunk_length - 20  # inside the last message's payload
    data[at] ^= 0x01
    out.write_bytes(bytes(data))
    return ci.chunk_start_offset


@pytest.mark.parametrize("reader", READERS)
def test_crc_catches_a_flipped_bit_in_an_uncompressed_chunk(tmp_path, reader, chunk_threads):
    rec = Recording(EXPECTED.copy(), {"nominal_rate": 1000.0,
                                      "channels": {"torque": {"si_unit": "N·m"}}})
    good = tmp_path / "good.mcap"
    w_chunk = 2048
    with open(good, "wb") as fh:  # the batched schema, but uncompressed: only the CRC sees it
        w = Writer(fh, chunk_size=w_chunk, compression=CompressionType.NONE)
        w.start()
        sid = w.register_schema("clutchbench.Block", BLOCK_ENCODING, json.dumps(
            {"columns": [{"name": "torque", "unit": "N·m"}]}).encode())
        cid = w.register_channel("/b", BLOCK_ENCODING, sid)
        for i in range(0, 400, 50):
            t = rec.time[i:i + 50]
            payload = struct.pack("<4sIQ", b"CBB1", 1, 50) + t.tobytes() + \
                rec.torque[i:i + 50].tobytes()
            log = 1_765_000_000_000_000_000 + i * 1_000_000
            w.add_message(cid, log, payload, log)
        w.finish()
    bad = tmp_path / "bad.mcap"
    offset = _flip_in_chunk(good, bad)
    with pytest.raises(IngestError) as err:
        read_mcap(bad, progress=False, reader=reader)
    text = str(err.value)
    assert text.startswith(str(bad)) and f"byte {offset}" in text and "CRC" in text
    # without the CRC check the flipped bit is a silently wrong number: why the check is on
    loose = read_mcap(bad, progress=False, reader=reader, validate_crcs=False,
                      channels={"torque": "torque"}, assume_si=True)
    diff = np.flatnonzero(loose.torque != rec.torque)
    assert len(diff) == 1


@pytest.mark.parametrize("reader", READERS)
def test_corrupt_chunk_names_file_and_offset(reader, chunk_threads):
    src = DATA / "block.mcap"
    with open(src, "rb") as fh:
        chunks = sorted(make_reader(fh).get_summary().chunk_indexes,
                        key=lambda c: c.chunk_start_offset)
    with pytest.raises(IngestError) as err:
        read("corrupt_chunk", reader=reader)
    assert str(err.value).startswith(str(DATA / "corrupt_chunk.mcap"))
    assert err.value.where == f"byte {chunks[1].chunk_start_offset}"
    assert "corrupt" in str(err.value)


def test_corrupt_chunk_outside_the_window_is_not_read():
    """The window is read through the index: the damaged second chunk is never decompressed."""
    with open(DATA / "block.mcap", "rb") as fh:
        chunks = sorted(make_reader(fh).get_summary().chunk_indexes,
                        key=lambda c: c.chunk_start_offset)
    first_end_s = (chunks[0].message_end_time - samples.T0_NS) / 1e9
    rec = read("corrupt_chunk", start=0.0, end=first_end_s)
    assert rec.meta["mcap"]["chunks_read"] == 1 < rec.meta["mcap"]["chunks"]
    np.testing.assert_array_equal(rec.torque, EXPECTED.torque.to_numpy()[:len(rec.data)])


# --------------------------------------------------------------------------------------------
# write_mcap -> read_mcap: exact
# --------------------------------------------------------------------------------------------
def _recording(n=3001, seed=3) -> Recording:
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.0009, 0.0011, n))  # jittered: no regular grid to lean on
    data = pd.DataFrame({"torque": rng.normal(20, 7, n), "speed_drive": rng.normal(300, 1, n),
                         "oil_temp": rng.normal(60, 1, n)}, index=pd.Index(t, name="time"))
    data.iloc[100:104, 0] = np.nan
    data.iloc[7, 2] = -np.inf
    meta = {"source": "bench_07.csv", "format": "csv", "sha256": "ab" * 32,
            "nominal_rate": 1000.0, "measured_rate": 1000.0,
            "start_time": "2026-03-01T10:00:00.123456+00:00",
            "channels": {"torque": {"source": "MD1", "unit": "kN*m", "si_unit": "N·m",
                                    "factor": 1000.0, "kind": "torque"},
                         "speed_drive": {"source": "n_in", "unit": "rpm", "si_unit": "rad/s",
                                         "factor": 2 * np.pi / 60, "kind": "angular_speed"},
                         "oil_temp": {"source": "oil_temp", "unit": "degC", "si_unit": "degC",
                                      "factor": 1.0, "kind": None}},
            "issues": [{"kind": "nan_run", "message": "4 NaN sample(s) in 'torque'",
                        "start": float(t[100]), "end": float(t[103]), "count": 4,
                        "channel": "torque"},
                       {"kind": "gap", "message": "late", "start": float(t[2500]),
                        "end": float(t[2501]), "count": 1}],
            "processing": [{"step": "read_csv", "params": {}, "at": "2026-03-01T10:00:00+00:00"}],
            "header": {"bench": "SSS rig 2", "operator": "ÄÖ"}}
    return Recording(data, meta)


@pytest.mark.parametrize("block", [1, 7, 1000])
def test_write_read_exact_round_trip(tmp_path, block):
    rec = _recording()
    p = write_mcap(rec, tmp_path / "r.mcap", block=block, chunk_size=4096)
    back = read_mcap(p, progress=False)
    pd.testing.assert_frame_equal(back.data, rec.data, check_exact=True)
    assert back.time.tobytes() == rec.time.tobytes()  # bit for bit, jittered time included
    for key in ("start_time", "channels", "header", "nominal_rate"):
        assert back.meta[key] == rec.meta[key], key
    assert back.meta["issues"][:2] == rec.meta["issues"]
    assert back.meta["derived_from"] == {"source": "bench_07.csv", "format": "csv",
                                         "sha256": "ab" * 32}
    assert back.meta["source"] == str(p) and back.meta["format"] == "mcap"
    steps = [s["step"] for s in back.meta["processing"]]
    assert steps == ["read_csv", "write_mcap", "read_mcap"]
    with open(p, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert {c.compression for c in _chunks(fh, summary)} == {"zstd"}
        assert [m.name for m in reader.iter_metadata()] == [META_RECORD]
        assert summary.statistics.message_count == -(-3001 // block)


def test_fixed_trail_entry_makes_writes_byte_identical(tmp_path):
    """By default a write records its time and path; fixing them gives the same bytes wherever
    and whenever the file is written (how the bundled campaigns regenerate bit for bit)."""
    rec = _recording()
    trail = {"at": "1970-01-01T00:00:00+00:00", "path": "r.mcap"}
    (tmp_path / "a").mkdir()
    a = write_mcap(rec, tmp_path / "a" / "r.mcap", trail=trail)
    b = write_mcap(rec, tmp_path / "b.mcap", trail=trail)
    assert a.read_bytes() == b.read_bytes()
    step = read_mcap(a, progress=False).meta["processing"][-2]
    assert step["step"] == "write_mcap"
    assert step["at"] == trail["at"] and step["params"]["path"] == "r.mcap"
    default = read_mcap(write_mcap(rec, tmp_path / "c.mcap"), progress=False)
    step = default.meta["processing"][-2]
    assert step["params"]["path"] == str(tmp_path / "c.mcap") and step["at"] != trail["at"]


def _chunks(fh, summary):
    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk

    for ci in summary.chunk_indexes:
        fh.seek(ci.chunk_start_offset + 9)
        yield Chunk.read(ReadDataStream(fh))


def test_written_file_is_valid_mcap_for_the_library(tmp_path):
    """ingest.mcap_file lays the file out itself (for the zstd level): the mcap library must
    read it as its own, summary, statistics, indexes and footer CRC included."""
    import io
    import zlib

    from mcap.data_stream import ReadDataStream
    from mcap.records import Footer

    rec = _recording()
    p = write_mcap(rec, tmp_path / "r.mcap", block=100, chunk_size=4096)
    raw = p.read_bytes()
    with open(p, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        summary = reader.get_summary()
        assert reader.get_header().profile == "clutchbench"
        got = [(m.log_time, m.sequence, m.data) for _, _, m in reader.iter_messages()]
        assert [m.name for m in reader.iter_metadata()] == [META_RECORD]
    assert len(got) == summary.statistics.message_count == 31
    assert summary.statistics.channel_message_counts == {1: 31}
    assert [s for _, s, _ in got] == list(range(31))
    assert sum(len(d) for _, _, d in got) == 31 * 16 + 8 * len(rec.time) * 4
    assert len(summary.chunk_indexes) == summary.statistics.chunk_count > 5
    for ci in summary.chunk_indexes:  # each index entry points at its chunk and message index
        assert raw[ci.chunk_start_offset] == 0x06  # chunk opcode
        assert raw[ci.message_index_offsets[1]] == 0x07  # message index opcode
        assert ci.message_index_offsets[1] == ci.chunk_start_offset + ci.chunk_length
    footer = Footer.read(ReadDataStream(io.BytesIO(raw[-8 - 20:-8])))  # the footer's fields
    crc = zlib.crc32(raw[footer.summary_start:-8 - 4])  # summary .. footer fields before CRC
    assert footer.summary_crc == crc
    assert raw[:8] == raw[-8:] == b"\x89MCAP0\r\n"


@pytest.mark.parametrize("block,chunk_size,n", [(100, 4096, 3001), (None, 1 << 17, 20000)])
def test_written_chunks_are_checked_by_their_zstd_checksum(tmp_path, chunk_threads, block,
                                                           chunk_size, n):
    """Chunk CRC 0 ('not computed'), each chunk one zstd frame with its content checksum: a
    flipped bit in a chunk is an error naming the chunk's offset for both readers, with or
    without validate_crcs (zstd checks its own checksum), blocks copied or streamed."""
    import zstandard

    rec = _recording(n=n)
    good = write_mcap(rec, tmp_path / "good.mcap", block=block, chunk_size=chunk_size)
    with open(good, "rb") as fh:
        chunks = list(_chunks(fh, make_reader(fh).get_summary()))
    assert {c.uncompressed_crc for c in chunks} == {0}
    assert all(zstandard.get_frame_parameters(c.data).has_checksum for c in chunks)
    bad = tmp_path / "bad.mcap"
    offset = _flip_in_chunk(good, bad)
    for reader in READERS:
        for validate in (True, False):
            with pytest.raises(IngestError) as err:
                read_mcap(bad, progress=False, reader=reader, validate_crcs=validate)
            assert str(err.value).startswith(str(bad)) and err.value.where == f"byte {offset}"


def test_zstd_level_is_the_one_asked_for(tmp_path):
    """write_mcap(zstd_level=...) reaches the compressor: level 3 packs float64 noise tighter
    than the default -1 (about 13 % on the benchmark's log); both read back bit for bit."""
    rec = _recording(n=20_000)
    fast = write_mcap(rec, tmp_path / "fast.mcap")
    tight = write_mcap(rec, tmp_path / "tight.mcap", zstd_level=3)
    assert tight.stat().st_size < 0.97 * fast.stat().st_size
    for p in (fast, tight):
        pd.testing.assert_frame_equal(read_mcap(p, progress=False).data, rec.data,
                                      check_exact=True)


@pytest.mark.parametrize("block,chunk_size,n", [(1, 4096, 3001), (7, 4096, 3001),
                                                (100, 2500, 3000), (1000, 1 << 20, 3001),
                                                (None, 1 << 17, 30001), (5000, 1 << 16, 30000)])
def test_whole_block_read_by_the_index_equals_the_general_reader(tmp_path, chunk_threads,
                                                                 block, chunk_size, n):
    """A whole read of a write_mcap file places rows by the message index and copies them in
    the reading threads (ingest.mcap_blocks): the same Recording as the library's iter_messages
    and as the general chunk reader (a window over everything takes that one), with a last
    block that is short (3001 rows) or full (3000 = 30 x 100); blocks of 4096 samples or more
    (the default fills a chunk: 4096 here) are decompressed straight into the columns."""
    rec = _recording(n=n)
    p = write_mcap(rec, tmp_path / "r.mcap", block=block, chunk_size=chunk_size)
    fast = read_mcap(p, progress=False)
    assert fast.meta["mcap"]["rows_by_index"] is True
    general = read_mcap(p, progress=False, start=-1.0, end=1e9)
    library = read_mcap(p, progress=False, reader="iter_messages")
    assert general.meta["mcap"]["rows_by_index"] is library.meta["mcap"]["rows_by_index"] is False
    for other in (general, library):
        assert_same_recording(fast, other)
        assert fast.meta["mcap"]["messages_decoded"] == other.meta["mcap"]["messages_decoded"]
        assert fast.meta["fingerprint"] == other.meta["fingerprint"]
    pd.testing.assert_frame_equal(fast.data, rec.data, check_exact=True)


@pytest.mark.parametrize("block,chunk_size", [(100, 4096), (None, 1 << 17)])
def test_index_read_finds_the_same_gaps_nan_runs_and_rate_as_the_general_reader(
        tmp_path, monkeypatch, block, chunk_size):
    """The index read computes the steps, their extremes and the NaN-free columns chunk by
    chunk (ingest.mcap_blocks._AxisScan) and the checks skip those passes: the issues and the
    measured rate must be those of the general reader, gaps and NaN runs across chunk
    boundaries included."""
    import ingest.data_checks as dc

    rec = _recording(n=12000)
    keep = np.ones(12000, bool)
    keep[[999, 1000, 1001, 4095, 8000]] = False  # gaps, at a boundary of blocks of 100 / 4096
    data = rec.data[keep].copy()
    data.iloc[995:1010, 1] = np.nan  # NaN runs across block boundaries
    data.iloc[4090:4100, 1] = np.nan
    rec = Recording(data, dict(rec.meta, issues=[]))
    p = write_mcap(rec, tmp_path / "gaps.mcap", block=block, chunk_size=chunk_size)
    used = []
    real = dc.check_and_scan

    def spy(*a, **k):
        used.append(k.get("known") is not None)
        return real(*a, **k)

    monkeypatch.setattr("ingest.mcap_build.check_and_scan", spy)
    fast = read_mcap(p, progress=False)
    general = read_mcap(p, progress=False, start=-1.0, end=1e9)
    assert used == [True, False]
    assert_same_recording(fast, general)
    kinds = sorted(i["kind"] for i in fast.meta["issues"])
    assert kinds.count("gap") == 3 and kinds.count("nan_run") == 3  # torque's, speed's two


def test_streamed_chunk_checks_a_stored_crc(tmp_path):
    """A chunk streamed into the columns that carries a CRC (write_mcap's carry 0) has it
    computed over the same bytes in order: the right CRC passes, a wrong one is an error."""
    import zlib

    import zstandard

    import ingest.mcap_blocks as mb
    from ingest.mcap_chunks import ChunkLoader

    rec = _recording(n=9000)
    p = write_mcap(rec, tmp_path / "r.mcap", chunk_size=1 << 17)  # blocks of 4096: streamed
    with open(p, "rb") as fh:
        summary = make_reader(fh).get_summary()
        channel = summary.channels[1]
        plan = mb.plan_block_rows(fh.fileno(), summary, channel, 4096, 4)
        _, _, chunk = ChunkLoader(fh.fileno(), True).read(plan.chunks[1])
        records = zstandard.ZstdDecompressor().decompress(bytes(chunk.data))
        for crc, ok in ((zlib.crc32(records), True), (zlib.crc32(records) ^ 1, False)):
            table = np.zeros((plan.rows_at[-1], 4), order="F")
            signed = type(chunk)(**{**chunk.__dict__, "uncompressed_crc": crc})
            if ok:
                mb._stream_chunk(signed, 1, plan, channel.id, table, True)
                rows = slice(plan.rows_at[1], plan.rows_at[2])
                np.testing.assert_array_equal(table[rows, 0], rec.time[rows])
            else:
                with pytest.raises(Exception, match="CRC mismatch"):
                    mb._stream_chunk(signed, 1, plan, channel.id, table, True)


@pytest.mark.parametrize("clock", ["i/1000", "jitter", "offset", "late", "one jittered chunk",
                                   "even"])
def test_index_read_measured_rate_is_the_general_readers(tmp_path, clock):
    """The steps the index read computes chunk by chunk (ingest.mcap_blocks._AxisScan) give the
    measured rate of the general reader to the bit: on a regular clock (i / 1000: steps that
    differ in the last bits from binade to binade), one started at an offset, one late in the
    hour (t ~ 3000 s), a jittered one, one jittered in a single chunk only, and an even count
    of steps whose two middle ranks differ (the median is then their mean)."""
    from ingest.data_checks import median

    n = 40_000
    rng = np.random.default_rng(9)
    if clock == "jitter":
        t = np.cumsum(rng.uniform(0.0009, 0.0011, n))
    elif clock == "offset":
        t = 0.1234567 + np.arange(n) / 1000.0
    elif clock == "late":
        t = 3000.0 + np.arange(n) * 1e-3
    elif clock == "one jittered chunk":
        t = np.arange(n) / 1000.0
        t[20_000:24_000] += rng.uniform(-2e-4, 2e-4, 4000)
    elif clock == "even":  # 40 001 samples: 40 000 steps, half one value, half another
        n = 40_001
        t = np.concatenate([np.arange(20_001) * 1e-3, 20.0 + np.arange(1, 20_001) * 2e-3])
    else:
        t = np.arange(n) / 1000.0
    rec = Recording(pd.DataFrame({"torque": rng.normal(5, 1, n)},
                                 index=pd.Index(t, name="time")),
                    {"nominal_rate": 1000.0, "channels": {"torque": {"si_unit": "N·m"}}})
    p = write_mcap(rec, tmp_path / "r.mcap", chunk_size=1 << 16)  # blocks of 4096: streamed
    fast = read_mcap(p, progress=False)
    general = read_mcap(p, progress=False, reader="iter_messages")
    assert fast.meta["mcap"]["rows_by_index"]
    assert fast.meta["measured_rate"] == general.meta["measured_rate"] == \
        1.0 / median(np.diff(t)) == 1.0 / float(np.median(np.diff(t)))
    assert_same_recording(fast, general)


def _block_file(path: Path, sizes: list[int], *, channels: int = 1, block: str | None = None):
    """clutchbench.block/1 messages of the given sample counts, written by the mcap library's
    Writer (zstd chunks of 4 KiB), on ``channels`` channels; the metadata record states
    ``block`` if given."""
    rng = np.random.default_rng(5)
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=4096, compression=CompressionType.ZSTD)
        w.start()
        if block is not None:
            w.add_metadata(META_RECORD, {"block": block})
        sid = w.register_schema("clutchbench.Block", BLOCK_ENCODING, json.dumps(
            {"columns": [{"name": "torque", "unit": "N·m"}]}).encode())
        cids = [w.register_channel(f"/b{c}", BLOCK_ENCODING, sid) for c in range(channels)]
        i = 0
        for k in sizes:
            t = np.arange(i, i + k) / 1000.0
            payload = struct.pack("<4sIQ", b"CBB1", 1, k) + t.tobytes() + \
                rng.normal(5, 1, k).tobytes()
            for cid in cids:
                w.add_message(cid, 1_765_000_000_000_000_000 + i * 1_000_000, payload,
                              1_765_000_000_000_000_000 + i * 1_000_000)
            i += k
        w.finish()
    return path


@pytest.mark.parametrize("case", ["no block size", "blocks of several sizes", "wrong size",
                                  "two channels"])
def test_files_not_laid_out_for_the_index_are_read_by_the_general_reader(tmp_path, case,
                                                                         chunk_threads):
    sizes = {"blocks of several sizes": [50, 50, 30, 50, 50, 50, 50, 50, 50, 50, 50, 20]}.get(
        case, [50] * 12 + [20])
    block = {"no block size": None, "wrong size": "40"}.get(case, "50")
    p = _block_file(tmp_path / "f.mcap", sizes, channels=2 if case == "two channels" else 1,
                    block=block)
    kw = {"topics": "/b0"} if case == "two channels" else {}
    rec = read_mcap(p, progress=False, channels={"torque": "torque"}, **kw)
    ref = read_mcap(p, progress=False, channels={"torque": "torque"}, reader="iter_messages",
                    **kw)
    assert_same_recording(rec, ref)
    assert len(rec.data) == sum(sizes)
    # the library's Writer puts the schema and channel records in the first chunk, and two
    # channels interleave: neither tiles a chunk with one channel's blocks
    assert rec.meta["mcap"]["rows_by_index"] is False


@pytest.mark.parametrize("how", ["_copy_chunk", "_stream_chunk"])
def test_an_index_that_does_not_describe_its_chunk_falls_back(tmp_path, monkeypatch,
                                                              chunk_threads, how):
    """A chunk found not to match its message index while copying or streaming
    (ingest.mcap_blocks raises _NotAsPlanned) abandons the index path: the general reader
    reads the file from the start."""
    import ingest.mcap_blocks as mb

    rec = _recording(n=3001 if how == "_copy_chunk" else 30001)
    p = write_mcap(rec, tmp_path / "r.mcap", block=100 if how == "_copy_chunk" else None,
                   chunk_size=4096 if how == "_copy_chunk" else 1 << 17)
    real = getattr(mb, how)

    def fail_third(chunk_or_data, k, *args):
        if k == 2:
            raise mb._NotAsPlanned("message 0 of the chunk does not match its message index")
        return real(chunk_or_data, k, *args)

    monkeypatch.setattr(mb, how, fail_third)
    back = read_mcap(p, progress=False)
    assert back.meta["mcap"]["rows_by_index"] is False
    pd.testing.assert_frame_equal(back.data, rec.data, check_exact=True)
    assert back.meta["fingerprint"] == read_mcap(p, progress=False,
                                                 reader="iter_messages").meta["fingerprint"]


def test_round_trip_window_keeps_the_issues_inside_it(tmp_path):
    rec = _recording()
    p = write_mcap(rec, tmp_path / "r.mcap", block=100, chunk_size=4096)
    s, e = float(rec.time[50]), float(rec.time[2000])
    back = read_mcap(p, progress=False, start=s, end=e)
    keep = (rec.time >= s) & (rec.time < e)
    pd.testing.assert_frame_equal(back.data, rec.data[keep], check_exact=True)
    assert [i["kind"] for i in back.meta["issues"]] == ["nan_run"]  # the gap is after `end`
    assert back.meta["mcap"]["chunks_read"] < back.meta["mcap"]["chunks"]


def test_write_refuses_to_overwrite_and_leaves_no_temporary(tmp_path):
    rec = _recording()
    p = write_mcap(rec, tmp_path / "r.mcap")
    before = p.read_bytes()
    with pytest.raises(FileExistsError):
        write_mcap(rec, p)
    assert p.read_bytes() == before
    write_mcap(rec, p, force=True)
    bad = Recording(rec.data.assign(label="x"), rec.meta)  # a text channel cannot be written
    with pytest.raises(ValueError, match="numeric"):
        write_mcap(bad, tmp_path / "bad.mcap")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["r.mcap"]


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
    with pytest.raises(IngestError, match=r"no topic '/nope'; topics found: \['/speed_drive', "
                                          r"'/torque'\]"):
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
# damaged and unindexed files
# --------------------------------------------------------------------------------------------
def test_truncated_file_keeps_what_came_before_the_damage():
    src = DATA / "json_single.mcap"
    with open(src, "rb") as fh:
        chunks = sorted(make_reader(fh).get_summary().chunk_indexes,
                        key=lambda c: c.chunk_start_offset)
    size = (DATA / "truncated.mcap").stat().st_size
    whole = [c for c in chunks if c.chunk_start_offset + c.chunk_length <= size]
    kept = int((whole[-1].message_end_time - samples.T0_NS) // 1_000_000) + 1
    rec = read("truncated")
    assert len(rec.data) == kept == 57
    np.testing.assert_array_equal(rec.torque, EXPECTED.torque.to_numpy()[:kept])
    [issue] = rec.meta["issues"]
    assert issue["kind"] == "truncated"
    assert issue["where"] == f"byte {chunks[len(whole)].chunk_start_offset}"
    assert f"{kept} message(s) before the damage were recovered" in issue["message"]
    assert rec.meta["mcap"]["indexed"] is False


def test_truncated_before_any_message_is_an_error(tmp_path):
    p = tmp_path / "cut.mcap"
    p.write_bytes((DATA / "json_single.mcap").read_bytes()[:200])
    with pytest.raises(IngestError, match="no messages before the damage"):
        read_mcap(p, progress=False)


def test_unindexed_file_is_streamed():
    rec = read("unindexed")
    assert rec.meta["mcap"]["indexed"] is False and rec.meta["mcap"]["chunks"] == 0
    assert rec.meta["mcap"]["start_time_source"] == "log time"
    np.testing.assert_array_equal(rec.data["speed_driven"], EXPECTED.speed_driven)
    w = read("unindexed", start=0.3)
    np.testing.assert_allclose(w.time, np.arange(300, 400) / 1000.0, atol=1e-12)


def test_not_mcap_and_bad_options(tmp_path):
    p = tmp_path / "x.mcap"
    p.write_bytes(b"time,torque\n0,1\n")
    with pytest.raises(IngestError, match="not an MCAP file"):
        read_mcap(p)
    with pytest.raises(IngestError, match="reader='fast'"):
        read("block", reader="fast")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x89MCAP0\r\n" + bytes(range(256)) * 8)
    with pytest.raises(IngestError) as err:
        read_mcap(junk, progress=False)
    assert str(err.value).startswith(str(junk))


def test_json_error_markers_become_nan_and_are_reported(tmp_path):
    p = tmp_path / "markers.mcap"
    with open(p, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD)
        w.start()
        cid = w.register_channel("/bench", "json", 0, metadata={"unit.torque": "N*m"})
        for i in range(20):
            v = "OverRange" if i in (5, 6) else (None if i == 9 else float(i))
            w.add_message(cid, i * 1_000_000, json.dumps({"t": i / 1000, "torque": v}).encode(),
                          i * 1_000_000)
        w.finish()
    rec = read_mcap(p, progress=False)
    assert np.isnan(rec.torque[[5, 6, 9]]).all()
    np.testing.assert_array_equal(np.delete(rec.torque, [5, 6, 9]),
                                  np.delete(np.arange(20.0), [5, 6, 9]))
    kinds = [i["kind"] for i in rec.meta["issues"]]
    assert kinds.count("nan_run") == 2 and "error_marker" in kinds
    marker = next(i for i in rec.meta["issues"] if i["kind"] == "error_marker")
    assert marker["count"] == 2  # null is a missing value, not a DAQ error string
    assert rec.meta["start_time"] is None  # log time from 0: relative, no absolute start


def test_committed_samples_match_their_generator(tmp_path):
    """The generator run now writes files that read to the same data as the committed ones."""
    samples.main(tmp_path)
    for name in SAMPLES:
        a, b = read(name), read_mcap(tmp_path / f"{name}.mcap", progress=False)
        pd.testing.assert_frame_equal(a.data, b.data, check_exact=True)
    shutil.rmtree(tmp_path)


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
    with pytest.raises(IngestError, match=r"no such column; columns found: 'Torque A'"):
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
