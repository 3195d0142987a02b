"""Files a command or the report writes: a user's file is never replaced unless told to.

Used by the command line (:mod:`toolkit.cli`) and by :func:`toolkit.report.write_report`.
"""

from __future__ import annotations

from pathlib import Path

from toolkit.errors import InputError


def refuse_overwrite(path: Path, force: bool) -> None:
    """Commands that write never replace a user's file unless told to (``--force``)."""
    if path.exists() and not force:
        raise FileExistsError(f"{path} exists; pass --force to overwrite it")


def check_output_file(path: Path, force: bool) -> None:
    """An output file a command may write, checked before any work: not a folder (said
    first, since --force cannot help there), not an existing file without ``--force``, in a
    folder that exists."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{path} is a folder; give the name of the file to write")
    refuse_overwrite(path, force)
    if not path.parent.exists():
        raise InputError(f"{path}: directory {path.parent} does not exist")


__all__ = ["check_output_file", "refuse_overwrite"]
