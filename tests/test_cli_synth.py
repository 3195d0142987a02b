"""``clutchbench synth`` from the command line: its errors name the options the user typed (the
campaign itself is tested in test_synth.py)."""

from __future__ import annotations

import pytest

from toolkit.cli import main


@pytest.mark.parametrize("argv, flag", [
    (["--trials", "0"], "--trials 0"),
    (["--engagements-per-file", "0"], "--engagements-per-file 0"),
    (["--m-in", "4", "0"], "--m-in 0"),
    (["--m-t", "-5"], "--m-t -5"),
    (["--m-t", "nan"], "--m-t nan"),
    (["--trials", "2", "--only", "3", "--only", "99"], "--only 3 99"),
    (["--preset", "paper-20", "--only", "99"], "--only 99")])
def test_an_option_out_of_range_is_named_as_typed(tmp_path, capsys, argv, flag):
    """simulate_campaign's checks named its keywords, or nothing: 'trials and
    engagements_per_file must be at least 1', 'only=[3, 99]: ...', 'working torque must be a
    positive number, got -5.0'. One line naming the option now, exit 2, nothing written."""
    out = tmp_path / "campaign"
    assert main(["synth", "--out", str(out), *argv]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"clutchbench synth: error: {flag}"), lines
    assert not out.exists()
