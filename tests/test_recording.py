"""The Recording object and the time-axis checks every reader shares."""

import numpy as np
import pandas as pd
import pytest

from ingest.data_checks import check_time_axis, scan_data_issues
from ingest.recording import IngestError, Recording


def _loc(i):
    return f"line {i + 2}"


def test_recording_requires_float_increasing_index_and_torque():
    t = np.arange(5) / 1000.0
    rec = Recording(pd.DataFrame({"torque": np.ones(5)}, index=t), {"source": "x.csv"})
    assert rec.duration == pytest.approx(0.004)
    assert rec.meta["issues"] == [] and rec.meta["processing"] == []
    with pytest.raises(ValueError, match="strictly increasing"):
        Recording(pd.DataFrame({"torque": np.ones(3)}, index=np.array([0.0, 0.002, 0.001])), {})
    with pytest.raises(ValueError, match="torque"):
        Recording(pd.DataFrame({"speed": np.ones(5)}, index=t), {})


def test_exact_duplicate_rows_are_dropped_and_reported():
    t = np.array([0.0, 0.001, 0.001, 0.002])
    v = np.array([[1.0], [2.0], [2.0], [3.0]])
    t2, v2, issues = check_time_axis(t, v, path="f.csv", locate=_loc)
    assert t2.tolist() == [0.0, 0.001, 0.002] and v2[:, 0].tolist() == [1.0, 2.0, 3.0]
    assert [i.kind for i in issues] == ["duplicate_row"] and issues[0].where == "line 4"


def test_repeated_time_with_other_values_names_the_line_unless_sorting():
    t = np.array([0.0, 0.001, 0.001, 0.002])
    v = np.array([[1.0], [2.0], [5.0], [3.0]])
    with pytest.raises(IngestError, match=r"f\.csv: line 4: time 0\.001 s is repeated"):
        check_time_axis(t, v, path="f.csv", locate=_loc)
    t2, v2, issues = check_time_axis(t, v, path="f.csv", locate=_loc, sort=True)
    assert v2[:, 0].tolist() == [1.0, 2.0, 3.0]
    assert [i.kind for i in issues] == ["duplicate_time"]


def test_backwards_time_is_an_error_or_sorted_and_reported():
    t = np.array([0.0, 0.002, 0.001, 0.003])
    v = np.array([[0.0], [2.0], [1.0], [3.0]])
    with pytest.raises(IngestError, match="line 4: time goes backwards"):
        check_time_axis(t, v, path="f.csv", locate=_loc)
    t2, v2, issues = check_time_axis(t, v, path="f.csv", locate=_loc, sort=True)
    assert t2.tolist() == [0.0, 0.001, 0.002, 0.003] and v2[:, 0].tolist() == [0.0, 1.0, 2.0, 3.0]
    assert {i.kind for i in issues} == {"backwards_time", "sorted"}


def test_gaps_nan_runs_and_rate_mismatch_are_reported_not_repaired():
    t = np.concatenate([np.arange(100), np.arange(105, 200)]) / 1000.0
    v = np.zeros((len(t), 1))
    v[10:13, 0] = np.nan
    issues = scan_data_issues(t, v, ["torque"], nominal_rate=1000.0)
    gap = [i for i in issues if i.kind == "gap"]
    nan = [i for i in issues if i.kind == "nan_run"]
    assert len(gap) == 1 and gap[0].count == 5 and gap[0].start == pytest.approx(0.099)
    assert len(nan) == 1 and nan[0].count == 3 and nan[0].channel == "torque"
    mismatch = scan_data_issues(t, v, ["torque"], nominal_rate=500.0)
    assert any(i.kind == "rate_mismatch" for i in mismatch)
    assert np.isnan(v[10:13, 0]).all()  # never interpolated


def test_a_wild_time_is_a_gap_without_a_count_not_an_overflow():
    """A time of 9e306 s (a mangled cell, sorted to the end with sort=True) made the sample
    count of its gap infinite: an OverflowError traceback from int(). The gap is reported with
    its step and no count."""
    t = np.array([0.0, 0.001, 0.002, 9e306])
    issues = scan_data_issues(t, np.zeros((4, 1)), ["torque"], nominal_rate=1000.0)
    [gap] = [i for i in issues if i.kind == "gap"]
    assert gap.count is None and "9e+306 s" in gap.message and gap.end == 9e306


# ---- the same object whatever the format (issue 2, item 1) -----------------------------------
from pathlib import Path  # noqa: E402

import ingest  # noqa: E402
from ingest.recording import CANONICAL_UNITS, ISSUE_KINDS, META_KEYS  # noqa: E402

_DATA = Path(__file__).parent / "data"
_GOOD = sorted(p for p in _DATA.rglob("*")
               if p.suffix in (".csv", ".tsv", ".txt", ".lvm", ".mcap")
               and not p.name.startswith(("bad_", "corrupt")))


@pytest.mark.parametrize("path", _GOOD, ids=lambda p: p.name)
def test_every_reader_returns_the_same_contract(path):
    rec = ingest.read(path, progress=False)
    idx = rec.data.index
    assert idx.name == "time" and idx.dtype == np.float64 and idx[0] >= 0
    assert np.all(np.diff(idx.to_numpy()) > 0)
    assert list(rec.meta)[:len(META_KEYS)] == list(META_KEYS)
    m = rec.meta
    assert m["source"] == str(path) and m["format"] in ("csv", "lvm", "catman", "mcap")
    import hashlib
    assert m["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert m["measured_rate"] == pytest.approx(1 / np.median(np.diff(idx.to_numpy())))
    assert m["nominal_rate"] is None or m["nominal_rate"] > 0
    if m["start_time"] is not None:
        assert pd.Timestamp(m["start_time"]).utcoffset().total_seconds() == 0
    assert "torque" in rec.data.columns and set(m["channels"]) == set(rec.data.columns)
    for name, entry in m["channels"].items():
        assert {"source", "unit", "si_unit"} <= set(entry)
        if name in CANONICAL_UNITS:
            assert entry["si_unit"] == CANONICAL_UNITS[name]
    assert all(i["kind"] in ISSUE_KINDS and i["message"] for i in m["issues"])
    assert [s["step"] for s in m["processing"]][-1] in ("read_csv", "read_mcap")
    assert isinstance(m["header"], dict)


@pytest.mark.parametrize("case", ["regular", "jitter", "two_values", "gaps", "nan", "odd",
                                  "constant", "small"])
def test_fast_median_equals_numpy_median_exactly(case):
    from ingest.data_checks import median

    rng = np.random.default_rng(7)
    n = 200_001 if case == "odd" else 200_000
    t = np.arange(n) / 1000.0
    if case == "jitter":
        t = t + rng.normal(0, 1e-6, n)
    step = np.diff(t) if case not in ("two_values", "constant", "small") else None
    if case == "two_values":  # half the steps one value, half another: the median is the mean
        step = np.where(np.arange(n) < n // 2, 1e-3, 2e-3)
    if case == "constant":
        step = np.full(n, 1e-3)
    if case == "small":
        step = rng.random(101)
    if case == "gaps":
        step[::1000] = 0.5
    if case == "nan":
        step[5] = np.nan
    expected = np.median(step)
    got = median(step)
    assert got == expected or (np.isnan(got) and np.isnan(expected))
