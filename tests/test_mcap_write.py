"""``ingest.write_mcap`` -> ``read_mcap``: exact round trips, the files the writer lays out and
the block reader's index path (moved from tests/test_mcap.py; shared helpers and tolerances
there)."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from ingest.mcap import BLOCK_ENCODING, META_RECORD, read_mcap, write_mcap
from ingest.recording import IngestError, Recording
import test_mcap
from test_mcap import READERS, assert_same_recording
from test_mcap_chunks import _flip_in_chunk

chunk_threads = test_mcap.chunk_threads  # the fixture, shared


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
@pytest.mark.parametrize("clock", ["jittered", "regular"])
def test_whole_block_read_by_the_index_equals_the_general_reader(tmp_path, chunk_threads,
                                                                 block, chunk_size, n, clock):
    """A whole read of a write_mcap file places rows by the message index and copies them in
    the reading threads (ingest.mcap_blocks): the same Recording as the library's iter_messages
    and as the general chunk reader (a window over everything takes that one), with a last
    block that is short (3001 rows) or full (3000 = 30 x 100); blocks of 4096 samples or more
    (the default fills a chunk: 4096 here) are decompressed straight into the columns. A
    regular clock (i / 1000) is written as regular time (k0, d) and computed on reading."""
    rec = _recording(n=n)
    if clock == "regular":
        rec = Recording(rec.data.set_axis(pd.Index(np.arange(n) / 1000.0, name="time")),
                        rec.meta)
    p = write_mcap(rec, tmp_path / "r.mcap", block=block, chunk_size=chunk_size)
    assert _time_spec(p).get("form", "explicit") == ("regular" if clock == "regular"
                                                      else "explicit")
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


def _time_spec(path) -> dict:
    with open(path, "rb") as fh:
        (schema,) = make_reader(fh).get_summary().schemas.values()
    return json.loads(schema.data)["time"]


def _magics(path) -> set:
    with open(path, "rb") as fh:
        return {m.data[:4] for _, _, m in make_reader(fh).iter_messages()}


def _regular(n=20_000, k0=0, rate=1000.0, seed=5) -> Recording:
    rng = np.random.default_rng(seed)
    t = np.arange(k0, k0 + n) / rate
    data = pd.DataFrame({"torque": rng.normal(20, 7, n), "speed_drive": rng.normal(300, 1, n)},
                        index=pd.Index(t, name="time"))
    return Recording(data, {"nominal_rate": rate, "channels": {
        "torque": {"si_unit": "N·m"}, "speed_drive": {"si_unit": "rad/s"}}})


@pytest.mark.parametrize("block", [None, 1000])  # streamed into the columns / copied
@pytest.mark.parametrize("k0,rate", [(0, 1000.0), (12_345, 1000.0), (3_600_000, 1000.0),
                                     (7, 2500.0), (0, 1024.0)])
def test_a_regular_clock_is_written_as_two_numbers_and_read_back_bit_for_bit(
        tmp_path, chunk_threads, block, k0, rate):
    """time[i] == (k0 + i) / d exactly: each block carries k0 and d instead of its times
    (magic CBR1), the reading threads compute them (np.arange, one IEEE division: the same
    bits on any machine), and every path reads the axis back bit for bit: the index read,
    the general chunk reader (a window over everything), the library's iter_messages, and a
    window inside the record. The file is smaller than with explicit time, which reads the
    same."""
    rec = _regular(k0=k0, rate=rate)
    p = write_mcap(rec, tmp_path / "r.mcap", block=block, chunk_size=1 << 16)
    assert _time_spec(p)["form"] == "regular" and _magics(p) == {b"CBR1"}
    fast = read_mcap(p, progress=False)
    assert fast.meta["mcap"]["rows_by_index"] is True
    pd.testing.assert_frame_equal(fast.data, rec.data, check_exact=True)
    assert np.array_equal(fast.data.index.to_numpy().view(np.uint64),
                          rec.data.index.to_numpy().view(np.uint64))
    for other in (read_mcap(p, progress=False, start=-1.0, end=1e9),
                  read_mcap(p, progress=False, reader="iter_messages")):
        assert_same_recording(fast, other)
    t = rec.data.index.to_numpy()
    lo, hi = t[0] + 3.0, t[0] + 7.5
    part = read_mcap(p, progress=False, start=lo, end=hi)
    pd.testing.assert_frame_equal(part.data, rec.data[(t >= lo) & (t < hi)], check_exact=True)
    explicit = write_mcap(rec, tmp_path / "e.mcap", block=block, chunk_size=1 << 16,
                          time_form="explicit")
    assert "form" not in _time_spec(explicit) and _magics(explicit) == {b"CBB1"}
    pd.testing.assert_frame_equal(read_mcap(explicit, progress=False).data, fast.data,
                                  check_exact=True)  # another file: another sha256
    assert p.stat().st_size < explicit.stat().st_size


@pytest.mark.parametrize("clock", ["jitter", "offset", "times 1e-3", "gap", "rate 999.5"])
def test_a_clock_that_is_not_k_over_d_keeps_explicit_time(tmp_path, clock):
    """Jittered, started off the grid, made by multiplying (i * 1e-3 differs from i / 1000 in
    the last bit for some i), gapped, or at a fractional rate: 'auto' keeps every time as
    written, and 'regular' is refused."""
    rec = _regular(n=5000)
    t = rec.data.index.to_numpy().copy()
    if clock == "jitter":
        t += np.random.default_rng(1).uniform(-2e-5, 2e-5, len(t))
    elif clock == "offset":
        t += 0.0001234
    elif clock == "times 1e-3":
        t = np.arange(len(t)) * 1e-3
        assert not np.array_equal(t, np.arange(len(t)) / 1000.0)
    elif clock == "gap":
        t[2500:] += 0.01
    else:
        t = np.arange(len(t)) / 999.5
    rec = Recording(rec.data.set_axis(pd.Index(t, name="time")), rec.meta)
    p = write_mcap(rec, tmp_path / "r.mcap")
    assert "form" not in _time_spec(p) and _magics(p) == {b"CBB1"}
    pd.testing.assert_frame_equal(read_mcap(p, progress=False).data, rec.data, check_exact=True)
    with pytest.raises(ValueError, match="not \\(k0 \\+ i\\) / d"):
        write_mcap(rec, tmp_path / "r2.mcap", time_form="regular")
    with pytest.raises(ValueError, match="time_form must be"):
        write_mcap(rec, tmp_path / "r3.mcap", time_form="even")


def test_a_csv_axis_is_regular_time_in_mcap(tmp_path):
    """A 1 kHz CSV's times (0.000, 0.001, ...: each parsed to the float64 nearest k / 1000,
    which is what the division gives) convert to regular time, and back bit for bit."""
    from ingest import read

    rows = "\n".join(f"{12.345 + k / 1000:.3f},{k % 7}.5" for k in range(3000))
    src = tmp_path / "r.csv"
    src.write_text("time [s],torque [N·m]\n" + rows + "\n", encoding="utf-8")
    rec = read(src, progress=False)
    p = write_mcap(rec, tmp_path / "r.mcap")
    assert _time_spec(p)["form"] == "regular"
    back = read_mcap(p, progress=False)
    assert np.array_equal(back.data.index.to_numpy().view(np.uint64),
                          rec.data.index.to_numpy().view(np.uint64))


@pytest.mark.parametrize("k0,d", [(0, 0.0), (0, -1000.0), (0, float("nan")), (0, float("inf")),
                                  (2 ** 53, 1000.0)])
def test_a_regular_block_whose_k0_or_d_cannot_be_is_an_error_naming_the_chunk(tmp_path, k0, d):
    """A CBR1 block with d <= 0, NaN or inf, or k0 beyond float64's exact integers, as a damaged
    or foreign writer might leave it: an IngestError naming the chunk, not NaN times."""
    from ingest.mcap_layouts import _BLOCK_HEAD, _REGULAR_TIME

    spec = {"format": BLOCK_ENCODING, "byte_order": "little", "dtype": "float64",
            "time": {"name": "time", "unit": "s", "form": "regular"},
            "columns": [{"name": "torque", "unit": "N*m"}], "dtypes": ["float64"]}
    path = tmp_path / "bad.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh, compression=CompressionType.NONE)
        w.start()
        sid = w.register_schema("clutchbench.Block", BLOCK_ENCODING, json.dumps(spec).encode())
        cid = w.register_channel("/clutchbench/recording", BLOCK_ENCODING, sid)
        for b in range(3):
            payload = _BLOCK_HEAD.pack(b"CBR1", 1, 100) + _REGULAR_TIME.pack(
                k0 + 100 * b, d if b == 1 else 1000.0) + np.ones(100).tobytes()
            w.add_message(cid, log_time=b * 10**8, publish_time=b * 10**8, data=payload)
        w.finish()
    for how in ({}, {"reader": "iter_messages"}, {"start": 0.0, "end": 1.0}):
        with pytest.raises(IngestError, match=r"log time .*need a positive finite d"):
            read_mcap(path, progress=False, **how)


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
    of steps whose two middle ranks differ (a clock that halves its rate half way: its
    median step is the mean of the two middle ones)."""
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
    step = np.diff(t)
    if step.max() <= 1.5 * step.min():  # regular: the span over the steps
        expected = (len(t) - 1) / (t[-1] - t[0])
    else:  # the mean of the steps within the gap limit: no clock here has a gap
        expected = 1.0 / float(np.mean(step))
    assert fast.meta["measured_rate"] == general.meta["measured_rate"] == \
        pytest.approx(expected, rel=1e-12)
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
