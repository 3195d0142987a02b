"""Write a file whole or not at all: a temporary file beside it, renamed into place.

A bench log or a results table that a crash leaves half-written is worse than none, so every
writer of the project writes through :func:`replace_atomically`. The temporary file is created
with mode 0o666 and the process umask, as ``open()`` would create the final file; a temporary
file from :func:`tempfile.mkstemp` would be private (0o600) and the renamed output unreadable
to the rest of a bench team.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Callable
from pathlib import Path


def _create_beside(path: Path, suffix: str) -> Path:
    """A new, empty file in ``path``'s folder that no other writer can have claimed."""
    folder = path.parent if str(path.parent) else Path(".")
    for _ in range(100):
        tmp = folder / f".{path.name}.{secrets.token_hex(4)}{suffix}"
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        os.close(fd)
        return tmp
    raise FileExistsError(f"{folder}: no free temporary name for {path.name}")


def replace_atomically(path: str | os.PathLike, write: Callable[[str], object], *,
                       suffix: str | None = None) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it to ``path``.

    Parameters
    ----------
    path : path-like
        The output file (replaced if it exists: the caller decides whether it may be).
    write : callable
        Writes the whole content to the path it is given (a ``str``).
    suffix : str, optional
        Suffix of the temporary file (default ``path``'s, for writers that choose the format
        by extension).

    Returns
    -------
    pathlib.Path
        ``path``. On any error the temporary file is removed and ``path`` is untouched.

    Raises
    ------
    FileNotFoundError
        ``path``'s folder does not exist (naming ``path``).
    IsADirectoryError
        ``path`` is a directory.
    """
    path = Path(path)
    # said of the output the user named, not of the temporary file the error would name
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise FileNotFoundError(f"{path}: the folder {str(folder)!r} does not exist")
    if path.is_dir():
        raise IsADirectoryError(f"{path}: is a directory, not a file")
    tmp = _create_beside(path, path.suffix if suffix is None else suffix)
    try:
        write(str(tmp))
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


__all__ = ["replace_atomically"]
