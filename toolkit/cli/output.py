"""Printing for the CLI: human tables by default, JSON with ``--json``."""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from toolkit.errors import InputError


def _jsonable(obj: Any) -> Any:
    # NaN/inf become None: what the CLI prints is strict JSON for other programs. The MCAP
    # writer's copy (ingest.mcap_writer._jsonable) keeps them on purpose, so that a recording's
    # meta reads back as it was; ingest may not import toolkit, hence two.
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        value = float(obj)
        return value if math.isfinite(value) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "to_dict"):
        return _jsonable(obj.to_dict())
    return obj


def dumps(obj: Any) -> str:
    """JSON text with NaN/inf as null and numpy types made plain."""
    return json.dumps(_jsonable(obj), indent=2, ensure_ascii=False, allow_nan=False)


def print_json(obj: Any, stream=None) -> None:
    print(dumps(obj), file=stream or sys.stdout)


def format_value(value: Any, digits: int = 4) -> str:
    if value is None:
        return "-"
    if isinstance(value, (float, np.floating)):
        if not math.isfinite(value):
            return "-"
        return f"{value:.{digits}g}"
    return str(value)


def print_table(rows: Iterable[Sequence[Any]], header: Sequence[str], stream=None,
                digits: int = 4) -> None:
    """A plain aligned table (no colour, no box drawing: it must survive a log file)."""
    text_rows = [[format_value(v, digits) for v in row] for row in rows]
    widths = [len(h) for h in header]
    for row in text_rows:
        widths = [max(w, len(c)) for w, c in zip(widths, row)]
    out = stream or sys.stdout
    print("  ".join(h.ljust(w) for h, w in zip(header, widths)).rstrip(), file=out)
    print("  ".join("-" * w for w in widths), file=out)
    for row in text_rows:
        print("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip(), file=out)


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
