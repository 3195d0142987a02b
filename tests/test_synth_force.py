"""``synth --force`` over the folder's own earlier campaign, refused mid-run.

The earlier runs were deleted before the first new trial was drawn, so a trial the model
refused left the folder with the OLD manifest listing runs that were no longer there (and the
runs already rewritten under the old manifest's checksums). The new campaign is now written in
a staging folder beside ``--out`` and moved in only when complete: a refused run leaves the
folder exactly as it was, and the error says so.
"""

from __future__ import annotations

from pathlib import Path

import pytest

import toolkit.synth as synth
from toolkit.cli import main
from toolkit.errors import InputError
from toolkit.synth import load_campaign

REAL_RUN = synth.run_engagement


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def refusing(monkeypatch, nth: int) -> None:
    """The model refuses the ``nth`` trial run (as it refuses a torque it cannot engage)."""
    calls = {"n": 0}
    real = synth.run_engagement

    def run_engagement(e, truth):
        calls["n"] += 1
        if calls["n"] == nth:
            raise InputError("m_t = 1e+12 N·m: refused by the model")
        return real(e, truth)

    monkeypatch.setattr(synth, "run_engagement", run_engagement)


@pytest.fixture
def earlier(tmp_path) -> Path:
    """A folder holding an earlier campaign of three runs, and a file of the user's."""
    there = tmp_path / "there"
    synth.simulate_campaign(there, trials=3, seed=3)
    (there / "notes.md").write_text("mine\n", encoding="utf-8")
    return there


def test_force_refused_mid_run_leaves_the_earlier_campaign_as_it_was(earlier, monkeypatch):
    before = snapshot(earlier)
    refusing(monkeypatch, nth=2)
    with pytest.raises(InputError, match="refused by the model") as caught:
        synth.simulate_campaign(earlier, trials=2, seed=4, force=True)
    assert f"{earlier} is left as it was" in str(caught.value)
    assert snapshot(earlier) == before
    campaign = load_campaign(earlier)
    assert all(p.exists() for p in campaign.files) and len(campaign.files) == 3
    # no staging folder left beside it
    assert sorted(p.name for p in earlier.parent.iterdir()) == ["there"]
    monkeypatch.undo()
    new = synth.simulate_campaign(earlier, trials=2, seed=4, force=True)
    assert sorted(p.name for p in earlier.iterdir()) == ["manifest.json", "notes.md",
                                                         "run-000.csv", "run-001.csv"]
    assert new.seed == load_campaign(earlier).seed == 4
    assert all(p.exists() for p in load_campaign(earlier).files)
    assert sorted(p.name for p in earlier.parent.iterdir()) == ["there"]


def test_force_refused_on_its_first_trial_through_the_command_line(capsys, earlier):
    before = snapshot(earlier)
    code = main(["synth", "--out", str(earlier), "--trials", "1", "--m-t", "1e12", "--force"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith("clutchbench synth: error: --m-t 1e+12: ")
    assert err[0].endswith(f"{earlier} is left as it was")
    assert snapshot(earlier) == before
    assert sorted(p.name for p in earlier.parent.iterdir()) == ["there"]


def test_a_refused_campaign_into_a_new_folder_leaves_no_folder(tmp_path, monkeypatch):
    refusing(monkeypatch, nth=2)
    with pytest.raises(InputError, match="no folder was made"):
        synth.simulate_campaign(tmp_path / "new", trials=2, seed=4)
    assert list(tmp_path.iterdir()) == []


def test_a_failure_while_moving_the_new_runs_in_puts_the_earlier_ones_back(earlier,
                                                                          monkeypatch):
    """The swap itself failing half-way (a file system error) puts the earlier campaign back:
    neither it nor a mix of the two is lost or left."""
    import os

    before = snapshot(earlier)
    real = os.replace
    moved = {"n": 0}

    def fail_on_the_second_new_run(src, dst):
        if Path(dst).parent == earlier and Path(src).parent.name.startswith(".there.synth-new"):
            moved["n"] += 1
            if moved["n"] == 2:
                raise OSError(28, "No space left on device", str(dst))
        return real(src, dst)

    monkeypatch.setattr(os, "replace", fail_on_the_second_new_run)
    with pytest.raises(OSError, match="No space left"):
        synth.simulate_campaign(earlier, trials=2, seed=4, force=True)
    monkeypatch.undo()
    assert snapshot(earlier) == before
    assert sorted(p.name for p in earlier.parent.iterdir()) == ["there"]


def test_a_folder_whose_parent_cannot_be_written_to_is_staged_inside_it(earlier, monkeypatch):
    """A user's campaign folder inside a shared one they may not write to: the staging folder
    goes inside the campaign folder, and leaves it as the campaign beside would."""
    real = Path.mkdir

    def parent_read_only(self, *args, **kwargs):
        if self.parent == earlier.parent:
            raise PermissionError(13, "Permission denied", str(self))
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Path, "mkdir", parent_read_only)
    before = snapshot(earlier)
    refusing(monkeypatch, nth=2)
    with pytest.raises(InputError, match="is left as it was"):
        synth.simulate_campaign(earlier, trials=2, seed=4, force=True)
    assert snapshot(earlier) == before
    monkeypatch.setattr(synth, "run_engagement", REAL_RUN)
    synth.simulate_campaign(earlier, trials=2, seed=4, force=True)
    assert sorted(p.name for p in earlier.iterdir()) == ["manifest.json", "notes.md",
                                                         "run-000.csv", "run-001.csv"]
    assert load_campaign(earlier).seed == 4


def test_a_folder_on_another_file_system_than_its_parent_is_staged_inside_it(tmp_path):
    """A campaign folder that is a mount point, or a link to a folder on another disk (here a
    tmpfs): staged beside it, on its parent's file system, the move in failed with 'Invalid
    cross-device link' after the whole campaign was simulated. It is staged inside it."""
    import os
    import tempfile

    shm = Path("/dev/shm")
    if not shm.is_dir() or os.stat(shm).st_dev == os.stat(tmp_path).st_dev:
        pytest.skip("needs /dev/shm on another file system than the test's folder")
    target = Path(tempfile.mkdtemp(dir=shm))
    try:
        link = tmp_path / "there"
        link.symlink_to(target, target_is_directory=True)
        synth.simulate_campaign(link, trials=2, seed=3)
        synth.simulate_campaign(link, trials=3, seed=4, force=True)
        assert sorted(p.name for p in target.iterdir()) == ["manifest.json", "run-000.csv",
                                                            "run-001.csv", "run-002.csv"]
        assert load_campaign(link).seed == 4
        assert sorted(p.name for p in tmp_path.iterdir()) == ["there"]
    finally:
        import shutil
        shutil.rmtree(target, ignore_errors=True)
