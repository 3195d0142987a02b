"""Which recordings a report reads when given folders, and where each engagement's torque comes
from (toolkit/report_inputs.py)."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from toolkit.errors import InputError
from toolkit.report_inputs import default_campaign, engaging_torques, expand_recordings
from toolkit.resources import bundled


def _touch(d: Path, *names: str) -> None:
    for n in names:
        (d / n).write_text("t,torque\n", encoding="utf-8")


def test_a_folder_without_manifest_reads_each_run_once_mcap_first(tmp_path):
    """A run written as both CSV and MCAP is the same data twice: one file per stem, the MCAP;
    files that are not recordings are left out; the order is by name."""
    _touch(tmp_path, "run-2.csv", "run-1.csv", "run-1.mcap", "notes.md", "run-3.lvm")
    got = expand_recordings([tmp_path])
    assert [p.name for p in got] == ["run-1.mcap", "run-2.csv", "run-3.lvm"]


def test_a_manifest_file_list_picks_the_first_name_present(tmp_path):
    _touch(tmp_path, "b.mcap", "a.csv", "a.mcap")
    (tmp_path / "manifest.json").write_text(json.dumps({"files": [
        {"names": ["a.csv", "a.mcap"]}, {"names": ["b.csv", "b.mcap"]}]}), encoding="utf-8")
    assert [p.name for p in expand_recordings([tmp_path])] == ["a.csv", "b.mcap"]
    # a recording the manifest does not list was left out without a word (a new-user
    # walkthrough: 8 of one's own runs in a folder a synth campaign was written into)
    _touch(tmp_path, "README.txt")  # of a kind the manifest does not list: not a recording
    assert [p.name for p in expand_recordings([tmp_path])] == ["a.csv", "b.mcap"]
    _touch(tmp_path, "stray.csv")
    with pytest.raises(InputError, match=r"holds 1 recording\(s\) its manifest.json does not "
                                         r"list: stray.csv"):
        expand_recordings([tmp_path])


def test_a_run_the_manifest_lists_but_the_folder_lacks_is_an_error(tmp_path):
    """It was skipped without a word: a campaign of 20 runs with one file lost in a copy read
    as a campaign of 19, its report looking whole."""
    _touch(tmp_path, "a.csv", "b.mcap")
    (tmp_path / "manifest.json").write_text(json.dumps({"files": [
        {"names": ["a.csv", "a.mcap"]}, {"names": ["b.csv", "b.mcap"]}, {"name": "gone.csv"}]}),
        encoding="utf-8")
    with pytest.raises(InputError, match=r"manifest\.json lists 1 recording\(s\) not in the "
                                         r"folder: gone\.csv"):
        expand_recordings([tmp_path])


def test_folders_and_files_mix_and_bad_inputs_are_clear(tmp_path):
    _touch(tmp_path, "x.csv")
    sub = tmp_path / "campaign"
    sub.mkdir()
    _touch(sub, "r1.csv", "r2.csv")
    assert [p.name for p in expand_recordings([tmp_path / "x.csv", sub])] == ["x.csv", "r1.csv",
                                                                              "r2.csv"]
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(InputError, match="empty: directory holds no recordings"):
        expand_recordings([empty])
    with pytest.raises(FileNotFoundError, match="gone.csv"):
        expand_recordings([tmp_path / "gone.csv"])
    (sub / "manifest.json").write_text("{not json", encoding="utf-8")
    with pytest.raises(InputError, match=r"manifest\.json: not valid JSON"):
        expand_recordings([sub])


def test_no_recordings_means_the_bundled_paper_campaign():
    assert default_campaign() == Path(bundled("bench", "paper-20"))
    got = expand_recordings(None)
    assert len(got) == 20 and all(p.parent == default_campaign() for p in got)


def test_engaging_torque_precedence_override_manifest_header_default(tmp_path):
    """--m-in beats everything; else the manifest entry of the same file nearest in onset time
    (its set torque m_in_set before m_in); else the recording header; else the parameter set's
    m_in where no event's torque is stated; the sources are said. Some stated and some not is an
    error naming the silent files: the parameter set's torque was put among the stated ones."""
    _touch(tmp_path, "a.csv", "b.csv", "c.csv")
    (tmp_path / "manifest.json").write_text(json.dumps({"engagements": [
        {"file": "a.csv", "onset_time": 1.0, "m_in_set": 6.0, "m_in": 6.04},
        {"file": "a.csv", "onset_time": 5.0, "m_in": 9.0}]}), encoding="utf-8")
    events = pd.DataFrame({"file": [str(tmp_path / n) for n in ("a.csv", "a.csv", "b.csv",
                                                                 "c.csv")],
                           "onset_time": [1.1, 4.8, 1.0, 1.0]})
    recs = {str(tmp_path / "b.csv"): SimpleNamespace(meta={"header": {"engaging_torque": 7.5}}),
            str(tmp_path / "c.csv"): SimpleNamespace(meta={"header": {}})}
    got, source = engaging_torques(events.iloc[:3], recs, default=4.0)
    np.testing.assert_array_equal(got, [6.0, 9.0, 7.5])
    assert source == "manifest.json, recording header"
    with pytest.raises(InputError, match=r"1 recording\(s\) state no engaging torque \(c\.csv\) "
                                         r"while the others' is stated.*give --m-in"):
        engaging_torques(events, recs, default=4.0)
    got, source = engaging_torques(events.iloc[3:], recs, default=4.0)
    np.testing.assert_array_equal(got, [4.0])
    assert source == "bench parameter set m_in"
    got, source = engaging_torques(events, recs, default=4.0, override=3.0)
    np.testing.assert_array_equal(got, [3.0] * 4)
    assert source == "command line (--m-in)"


def test_a_silent_recording_is_named_apart_from_a_stated_one_of_the_same_name(tmp_path):
    """Two campaigns' run-000.csv, one stating its torque in the header and one not: the error
    named the silent one 'run-000.csv', which is also the stated one's name, so it did not say
    which file to fix. It names it as the report does (file_labels: by path where two share a
    name)."""
    from toolkit.report_inputs import shown_path

    stated, silent = tmp_path / "bench-a" / "run-000.csv", tmp_path / "bench-b" / "run-000.csv"
    for p in (stated, silent):
        p.parent.mkdir()
        p.write_text("", encoding="utf-8")
    events = pd.DataFrame({"file": [str(stated), str(silent)], "onset_time": [1.0, 1.0]})
    recs = {str(stated): SimpleNamespace(meta={"header": {"m_in": 6.0}}),
            str(silent): SimpleNamespace(meta={"header": {}})}
    with pytest.raises(InputError) as err:
        engaging_torques(events, recs, default=4.0)
    assert f"({shown_path(silent)})" in str(err.value)


def test_the_same_samples_under_two_names_are_one_run_given_twice(tmp_path):
    """A byte copy under another name, and a run's MCAP conversion under another stem, passed
    the path-and-stem check and each engagement counted twice (a new-user walkthrough: 10
    events for 8 runs, one amplitude three times). The report and validate now refuse them
    after reading, naming both files; distinct runs pass."""
    import shutil

    from toolkit.cli import main

    src = bundled("bench", "paper-20")
    for name in ("run-000.csv", "run-001.csv", "run-002.csv"):
        shutil.copy(src / name, tmp_path / name)
    shutil.copy(src / "run-001.mcap", tmp_path / "extra.mcap")  # run-001 in the other format
    assert main(["validate", str(tmp_path), "--n-mc", "20"]) == 2
    (tmp_path / "extra.mcap").unlink()
    shutil.copy(src / "run-002.csv", tmp_path / "run-002 (copy).csv")
    with pytest.raises(InputError, match=r"run-002 \(copy\)\.csv.*the same samples"):
        from toolkit.report import build_report
        build_report([tmp_path], n_mc=20)
