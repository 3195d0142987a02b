"""meta["sha256"] computed on first access, checked against the fingerprint taken at read time.

Every expected value is computed independently here (hashlib / xxhash over the file's bytes), and
every way a user or the project touches ``meta`` is checked to give the real hex digest.
"""

import copy
import hashlib
import json
import os
import pickle
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xxhash

import ingest
from ingest.filehash import PendingSha256, fingerprint_file
from ingest.recording import IngestError, Recording, RecordingMeta

DATA = Path(__file__).parent / "data"


def _sha(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _xxh(path) -> str:
    return "xxh3_128:" + xxhash.xxh3_128(Path(path).read_bytes()).hexdigest()


@pytest.fixture
def csv_file(tmp_path):
    dst = tmp_path / "plain.csv"
    shutil.copy(DATA / "csv" / "plain_comma.csv", dst)
    return dst


@pytest.fixture
def mcap_file(tmp_path):
    """A block file of several chunks (so the two-thread chunk reader and the gaps between
    chunks are exercised), with a metadata record."""
    t = np.arange(40_000) / 1000.0
    data = pd.DataFrame({"torque": np.sin(t), "speed_drive": np.cos(t)}, index=t)
    channels = {c: {"source": c, "unit": u, "si_unit": u}
                for c, u in (("torque", "N·m"), ("speed_drive", "rad/s"))}
    rec = Recording(data, {"source": "x", "format": "synthetic", "nominal_rate": 1000.0,
                           "channels": channels})
    return ingest.write_mcap(rec, tmp_path / "blocks.mcap", chunk_size=64 << 10)


def test_sha256_is_pending_after_read_and_right_when_asked(csv_file):
    rec = ingest.read(csv_file)
    assert rec.meta.is_pending("sha256")
    assert rec.meta["fingerprint"] == _xxh(csv_file)  # of the whole file, head + parsed body
    assert rec.meta["sha256"] == _sha(csv_file)
    assert not rec.meta.is_pending("sha256")
    assert rec.sha256() == _sha(csv_file)


ACCESSES = {
    "getitem": lambda m: m["sha256"],
    "get": lambda m: m.get("sha256"),
    "items": lambda m: dict(m.items())["sha256"],
    "values": lambda m: [v for v in m.values() if isinstance(v, str) and len(v) == 64][0],
    "dict": lambda m: dict(m)["sha256"],
    "splat": lambda m: {**m}["sha256"],
    "dict.update": lambda m: (lambda d: (d.update(m), d)[1])({})["sha256"],
    "kwargs": lambda m: (lambda **kw: kw["sha256"])(**m),
    "json": lambda m: json.loads(json.dumps(m))["sha256"],
    "json_indent_sorted": lambda m: json.loads(json.dumps(m, indent=2, sort_keys=True))["sha256"],
    "pickle": lambda m: dict.__getitem__(pickle.loads(pickle.dumps(m)), "sha256"),
    "copy": lambda m: copy.copy(m)["sha256"],
    "deepcopy": lambda m: copy.deepcopy(m)["sha256"],
    "method_copy": lambda m: m.copy()["sha256"],
    "or": lambda m: (m | {"x": 1})["sha256"],
    "ror": lambda m: ({"x": 1} | m)["sha256"],
    "pop": lambda m: m.pop("sha256"),
    "setdefault": lambda m: m.setdefault("sha256", "other"),
    "repr": lambda m: repr(m).split("'sha256': '")[1][:64],
    "summary": None,  # Recording.summary(), what `clutchbench info` prints
}


@pytest.mark.parametrize("how", sorted(ACCESSES))
@pytest.mark.parametrize("kind", ["csv", "mcap"])
def test_every_way_of_reading_meta_gives_the_digest(how, kind, csv_file, mcap_file):
    path = csv_file if kind == "csv" else mcap_file
    rec = ingest.read(path)
    assert rec.meta.is_pending()
    got = rec.summary()["sha256"] if how == "summary" else ACCESSES[how](rec.meta)
    assert got == _sha(path)


@pytest.mark.parametrize("kind", ["csv", "mcap"])
def test_equality_both_ways_and_plain_json(kind, csv_file, mcap_file):
    path = csv_file if kind == "csv" else mcap_file
    a, b = ingest.read(path).meta, ingest.read(path).meta
    assert a.is_pending() and b.is_pending()
    plain = {k: (_sha(path) if k == "sha256" else dict.__getitem__(a, k)) for k in a}
    assert plain == b and b == plain and not (b != plain)  # the subclass's __eq__ runs first
    assert a == b
    assert "PendingSha256" not in json.dumps(a)
    assert "sha256" in a and len(a) == len(plain) and list(a) == list(plain)


def test_pickle_holds_the_digest_not_a_promise(csv_file):
    meta = ingest.read(csv_file).meta
    back = pickle.loads(pickle.dumps(meta))
    assert type(back) is RecordingMeta and not back.is_pending()
    csv_file.unlink()  # a pickle does not need the file any more
    assert back["sha256"] == hashlib.sha256(
        (DATA / "csv" / "plain_comma.csv").read_bytes()).hexdigest()


def test_copies_stay_pending_and_share_one_hash(csv_file):
    rec = ingest.read(csv_file)
    again = Recording(rec.data, rec.meta)  # how derived recordings are made
    deep = copy.deepcopy(rec.meta)
    assert again.meta.is_pending() and deep.is_pending()
    assert deep["sha256"] == _sha(csv_file)
    # the shared pending object computed it once: the others are done without reading again
    csv_file.unlink()
    assert again.meta["sha256"] == rec.meta["sha256"] == deep["sha256"]


@pytest.mark.parametrize("kind", ["csv", "mcap"])
@pytest.mark.parametrize("change", ["same_size", "appended", "deleted"])
def test_a_file_changed_after_reading_is_an_error_not_another_hash(kind, change, csv_file,
                                                                  mcap_file):
    path = csv_file if kind == "csv" else mcap_file
    rec = ingest.read(path)
    raw = bytearray(path.read_bytes())
    if change == "same_size":
        i = len(raw) // 2  # inside the table body / inside a chunk
        raw[i] ^= 0x01
        path.write_bytes(bytes(raw))
    elif change == "appended":
        path.write_bytes(bytes(raw) + b"\n")
    else:
        path.unlink()
    expected = {"same_size": "changed since it was read", "appended": "changed since it was read",
                "deleted": "cannot be read again"}[change]
    with pytest.raises(IngestError, match=expected) as err:
        rec.meta["sha256"]
    assert str(path.absolute()) in str(err.value)
    assert "would not describe" in str(err.value)
    with pytest.raises(IngestError):  # every path to the value refuses, not only [] once
        dict(rec.meta)


def test_touching_a_file_without_changing_it_is_fine(csv_file):
    rec = ingest.read(csv_file)
    st = csv_file.stat()
    os.utime(csv_file, ns=(st.st_atime_ns, st.st_mtime_ns + 5_000_000_000))
    assert rec.meta["sha256"] == _sha(csv_file)


@pytest.mark.parametrize("kind", ["csv", "mcap"])
def test_eager_sha256_is_computed_at_read_time(kind, csv_file, mcap_file):
    path = csv_file if kind == "csv" else mcap_file
    rec = ingest.read(path, sha256="eager")
    assert not rec.meta.is_pending() and dict.__getitem__(rec.meta, "sha256") == _sha(path)
    path.unlink()
    assert rec.meta["sha256"] == rec.sha256()
    with pytest.raises(ValueError, match="lazy"):
        ingest.read_csv(DATA / "csv" / "plain_comma.csv", sha256="sometimes")


@pytest.mark.parametrize("reader", ["chunks", "iter_messages"])
@pytest.mark.parametrize("window", [None, (10.0, 12.5)])
def test_mcap_fingerprint_covers_the_whole_file(reader, window, mcap_file):
    start, end = window or (None, None)
    rec = ingest.read_mcap(mcap_file, reader=reader, start=start, end=end)
    assert rec.meta["mcap"]["chunks"] > 4  # the two-thread path, with gaps between chunks
    assert rec.meta["fingerprint"] == _xxh(mcap_file)
    assert rec.meta["sha256"] == _sha(mcap_file)


@pytest.mark.parametrize("name", ["truncated.mcap", "unindexed.mcap", "json_single.mcap"])
def test_mcap_streamed_and_small_files_fingerprint_and_hash(name):
    path = DATA / "mcap" / name
    rec = ingest.read_mcap(path)
    assert rec.meta["fingerprint"] == _xxh(path)
    assert rec.meta["sha256"] == _sha(path)


def test_a_file_changing_while_read_through_a_library_is_refused(tmp_path, csv_file):
    st = csv_file.stat()
    os.utime(csv_file, ns=(st.st_atime_ns, st.st_mtime_ns + 1))  # "modified during the read"
    pending = fingerprint_file(csv_file, since=st)
    with pytest.raises(IngestError, match="changed while it was being read"):
        pending.resolve()
    assert fingerprint_file(csv_file, since=csv_file.stat()).resolve() == _sha(csv_file)


def test_converted_mcap_records_the_source_digest(tmp_path, csv_file):
    rec = ingest.read(csv_file)
    out = ingest.write_mcap(rec, tmp_path / "out.mcap")
    back = ingest.read(out)
    assert back.meta["derived_from"]["sha256"] == _sha(csv_file)
    assert back.meta["sha256"] == _sha(out) and back.meta["fingerprint"] == _xxh(out)


def test_meta_without_pending_values_is_a_plain_dict():
    t = np.arange(5) / 1000.0
    rec = Recording(pd.DataFrame({"torque": np.ones(5)}, index=t), {"sha256": "ab" * 32})
    assert not rec.meta.is_pending() and rec.meta["sha256"] == "ab" * 32
    assert rec.meta == dict(rec.meta) and json.loads(json.dumps(rec.meta)) == dict(rec.meta)
    assert isinstance(rec.meta, dict) and rec.meta.get("nope", 3) == 3
    assert repr(PendingSha256("x", 1, 0, "00")).startswith("<PendingSha256")
