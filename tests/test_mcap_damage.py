"""Damaged and unindexed MCAP files, bad options, DAQ error markers in JSON messages (moved from
tests/test_mcap.py; shared helpers and tolerances there)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from ingest.mcap import read_mcap
from ingest.recording import IngestError
from test_mcap import DATA, EXPECTED, SAMPLES, read, samples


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
