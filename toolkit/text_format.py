"""Numbers and JSON as clutchbench writes them: in the terminal, in reports and in results.json.

One definition for the command line (:mod:`toolkit.cli.output`) and the report
(:mod:`toolkit.report`), so that a number reads the same in both: ``format_value`` gives "-"
for a missing or non-finite value, ``dumps`` strict JSON (NaN and inf as null).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np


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


def format_value(value: Any, digits: int = 4) -> str:
    if value is None:
        return "-"
    if isinstance(value, (float, np.floating)):
        if not math.isfinite(value):
            return "-"
        return f"{value:.{digits}g}"
    return str(value)


__all__ = ["dumps", "format_value"]
