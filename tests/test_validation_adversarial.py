"""The validation and report side as an analyst meets it with inputs nobody planned for: a campaign
whose torques each have too few trials, criteria files with mistakes, degenerate measurements,
the same run given twice, interrupted writes. Each test pins a bug that once gave a traceback, a
silently wrong number or a misleading verdict."""

from __future__ import annotations

from pathlib import Path


from toolkit.cli import main
from toolkit.resources import bundled

PAPER = Path(bundled("bench", "paper-20"))
MULTI = Path(bundled("bench", "multi-torque"))


def _one_error_line(err: str, *needles: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


def test_no_torque_with_three_trials_is_a_one_line_error(tmp_path, capsys):
    """Two runs of the multi-torque campaign: 4 engagements, 2 at 3 N·m and 2 at 4.5 N·m. Each
    torque is validated on its own trials, so none can be; this was an IndexError traceback
    (and, had it got further, a paper-comparison verdict ACCEPT over no comparison at all)."""
    rc = main(["validate", str(MULTI / "run-000.csv"), str(MULTI / "run-002.csv"),
               "--n-mc", "10"])
    assert rc == 2
    _one_error_line(capsys.readouterr().err, "no engaging torque has 3 or more",
                    "2 at 3 N·m", "2 at 4.5 N·m")
