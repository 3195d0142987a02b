"""MCAP chunk reading: log-time order with ties and overlapping chunks, compression, CRC and
corrupt chunks (moved from tests/test_mcap.py; shared helpers and tolerances there)."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from ingest.mcap import BLOCK_ENCODING, read_mcap
from ingest.recording import IngestError, Recording
import test_mcap
from test_mcap import DATA, EXPECTED, READERS, read, samples

chunk_threads = test_mcap.chunk_threads  # the fixture, shared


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
