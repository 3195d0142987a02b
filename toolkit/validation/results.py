"""Result objects of the validation: frozen dataclasses that turn into JSON-safe dicts.

Every result class derives from :class:`Result`, which gives ``to_dict()`` (plain Python: floats,
ints, bools, strings, lists, dicts; NaN and infinities become ``None``) and ``to_frame()`` (one
row per scalar, dotted names). Each class writes its own ``summary()`` (human text).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pandas as pd


def plain(obj: Any) -> Any:
    """``obj`` made JSON-safe: numpy scalars and arrays to Python, NaN/inf to None."""
    if isinstance(obj, Result):
        return obj.to_dict()
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        if callable(getattr(obj, "to_dict", None)):  # its own dict (derived fields too)
            return plain(obj.to_dict())
        return {f.name: plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        value = float(obj)
        return value if math.isfinite(value) else None
    return obj


def flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    """Dotted-key view of a nested dict (lists of scalars are kept whole)."""
    out: dict[str, Any] = {}
    if isinstance(d, dict):
        for k, v in d.items():
            out.update(flatten(v, f"{prefix}{k}."))
    else:
        out[prefix[:-1]] = d
    return out


class Result:
    """Mixin for frozen result dataclasses."""

    def to_dict(self) -> dict:
        """JSON-safe nested dict of every field."""
        return {f.name: plain(getattr(self, f.name)) for f in dataclasses.fields(self)}

    def to_frame(self) -> pd.DataFrame:
        """One row per scalar value, indexed by dotted name."""
        flat = flatten(self.to_dict())
        return pd.DataFrame({"value": list(flat.values())}, index=pd.Index(list(flat), name="name"))


def fmt(x: Any, digits: int = 4) -> str:
    """Short number formatting for summaries (``-`` for missing)."""
    if x is None:
        return "-"
    if isinstance(x, (float, np.floating)):
        if not math.isfinite(float(x)):
            return "-"
        return f"{float(x):.{digits}g}"
    return str(x)
