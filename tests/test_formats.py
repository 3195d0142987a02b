"""``ingest.read``: the format is recognised from the content, never from the extension."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import ingest
from ingest.formats import FORMATS, MCAP_ONLY, Format, sniff
from ingest.recording import IngestError

DATA = Path(__file__).parent / "data"
MCAP = sorted(p.name for p in (DATA / "mcap").glob("*.mcap"))
TEXT = {"catman_ascii.txt": "catman", "labview.lvm": "lvm", "plain_comma.csv": "csv",
        "semicolon_decimal_comma_latin1.csv": "csv", "tab_ms_knm.tsv": "csv",
        "iso_time_lbfft.csv": "csv", "preamble_rate_no_time.csv": "csv"}


@pytest.mark.parametrize("name", MCAP)
def test_every_mcap_sample_is_recognised(name):
    assert sniff(DATA / "mcap" / name).name == "mcap"


@pytest.mark.parametrize("name", sorted(TEXT))
def test_text_samples_are_recognised(name):
    assert sniff(DATA / "csv" / name).name == TEXT[name]
    rec = ingest.read(DATA / "csv" / name)
    assert rec.meta["format"] == TEXT[name]
    pd.testing.assert_frame_equal(rec.data, ingest.read_csv(DATA / "csv" / name).data,
                                  check_exact=True)


def test_csv_named_mcap_is_read_as_csv(tmp_path):
    src = DATA / "csv" / "plain_comma.csv"
    fake = tmp_path / "recording.mcap"
    shutil.copy(src, fake)
    rec = ingest.read(fake)
    assert rec.meta["format"] == "csv" and rec.meta["source"] == str(fake)
    pd.testing.assert_frame_equal(rec.data, ingest.read_csv(src).data, check_exact=True)
    assert rec.meta["sha256"] == ingest.read_csv(src).meta["sha256"]


def test_mcap_named_csv_is_read_as_mcap(tmp_path):
    src = DATA / "mcap" / "json_single.mcap"
    fake = tmp_path / "recording.csv"
    shutil.copy(src, fake)
    rec = ingest.read(fake, progress=False)
    assert rec.meta["format"] == "mcap"
    pd.testing.assert_frame_equal(rec.data, ingest.read_mcap(src, progress=False).data,
                                  check_exact=True)


def test_lvm_named_csv_is_read_as_lvm(tmp_path):
    fake = tmp_path / "export.csv"
    shutil.copy(DATA / "csv" / "labview.lvm", fake)
    assert ingest.read(fake).meta["format"] == "lvm"


@pytest.mark.parametrize("suffix", [".csv", ".mcap", ".bin"])
def test_binary_junk_is_a_clear_error(tmp_path, suffix):
    junk = tmp_path / f"junk{suffix}"
    rng = np.random.default_rng(1)
    junk.write_bytes(b"\x7fELF\x02\x01" + rng.integers(0, 256, 4000, dtype=np.uint8).tobytes())
    with pytest.raises(IngestError) as err:
        ingest.read(junk)
    text = str(err.value)
    assert text.startswith(str(junk))
    assert "not a bench recording" in text and "binary" in text and "\\x7fELF" in text


def test_empty_file_and_missing_file(tmp_path):
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(IngestError, match=r"empty\.mcap: empty file \(0 bytes\)"):
        ingest.read(empty)
    with pytest.raises(FileNotFoundError):
        ingest.read(tmp_path / "nope.csv")


def test_latin1_text_is_text_not_binary(tmp_path):
    p = tmp_path / "latin.csv"
    p.write_bytes("Zeit [s];Drehmoment [N·m]\n0,000;1,5\n0,001;1,6\n".encode("latin-1"))
    assert sniff(p).name == "csv"
    rec = ingest.read(p)
    np.testing.assert_array_equal(rec.torque, [1.5, 1.6])


def test_mcap_only_options_on_text_are_refused():
    src = DATA / "csv" / "plain_comma.csv"
    for option in sorted(MCAP_ONLY):
        with pytest.raises(IngestError, match=f"{option}= .*apply to MCAP files only"):
            ingest.read(src, **{option: 1})
    # None means "not given" (what the CLI passes for an absent flag)
    assert len(ingest.read(src, topics=None, start=None).data) == 20


def test_explicit_format_and_unknown_format(tmp_path):
    src = DATA / "csv" / "plain_comma.csv"
    assert ingest.read(src, format="csv").meta["format"] == "csv"
    with pytest.raises(IngestError, match="unknown format 'hdf5', given with format='hdf5'"):
        ingest.read(src, format="hdf5")
    with pytest.raises(IngestError, match="not an MCAP file"):
        ingest.read(src, format="mcap")


def test_options_reach_the_mcap_reader():
    p = DATA / "mcap" / "ros2_float64.mcap"
    rec = ingest.read(p, topics=["/torque"], start=0.1, end=0.2, reader="iter_messages",
                      progress=False)
    assert list(rec.data.columns) == ["torque"] and len(rec.data) == 100


def test_registry_restores_the_file_position(tmp_path):
    calls = []

    def greedy(fh):
        calls.append(fh.tell())
        fh.read(100)
        return False

    p = DATA / "csv" / "plain_comma.csv"
    FORMATS.insert(0, Format("greedy", greedy, ingest.read_csv, "reads and says no"))
    try:
        assert sniff(p).name == "csv"  # the later checks saw the file from its start
    finally:
        FORMATS.pop(0)
    assert calls == [0]
