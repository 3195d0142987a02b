"""ingest.atomic.replace_atomically: whole file or none, and the permissions open() would give."""

from __future__ import annotations

import os
import stat

import pytest

from ingest.atomic import replace_atomically
from toolkit.cli import main


@pytest.fixture
def umask_022():
    old = os.umask(0o022)
    yield
    os.umask(old)


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def test_writes_whole_file_with_the_umask_mode(tmp_path, umask_022):
    out = tmp_path / "table.csv"
    seen = []

    def write(p):
        seen.append(p)
        assert p.endswith(".csv") and os.path.dirname(p) == str(tmp_path)
        assert not out.exists()  # the output appears only when the write is complete
        with open(p, "w", encoding="utf-8") as fh:
            fh.write("a,b\n1,2\n")

    assert replace_atomically(out, write) == out
    assert out.read_text(encoding="utf-8") == "a,b\n1,2\n"
    assert _mode(out) == 0o644  # as open() gives under umask 022 (mkstemp would give 0o600)
    assert not os.path.exists(seen[0])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.csv"]


def test_failure_leaves_the_old_file_and_no_temporary(tmp_path):
    out = tmp_path / "keep.txt"
    out.write_text("old", encoding="utf-8")

    def broken(p):
        with open(p, "w", encoding="utf-8") as fh:
            fh.write("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        replace_atomically(out, broken)
    assert out.read_text(encoding="utf-8") == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.txt"]


def test_cli_outputs_are_readable_by_the_group(tmp_path, umask_022, capsys):
    """`clutchbench band --out` writes through replace_atomically: mode 0o644, not 0o600."""
    out = tmp_path / "band.csv"
    assert main(["band", "--n", "3", "--out", str(out)]) == 0
    assert out.is_file() and _mode(out) == 0o644
