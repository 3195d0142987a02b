"""Adversarial, user's-eye cases for the readers: files as benches and exporters really write
them, each found wrong once (a silently wrong number, a traceback instead of a one-line error, an
error naming the wrong file). Each test failed before its fix."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import ingest
from ingest import IngestError
from toolkit.cli import main


def _write(tmp_path: Path, name: str, text: str, encoding: str = "utf-8") -> Path:
    p = tmp_path / name
    p.write_bytes(text.encode(encoding))
    return p


# --------------------------------------------------------------------------------------------
# CSV: units in the header
# --------------------------------------------------------------------------------------------
def test_unit_after_in_with_a_slash_is_the_whole_unit(tmp_path):
    # "Drehzahl Antrieb in U/min" was split at the slash: name "Drehzahl Antrieb in U", unit
    # "min", and 60 U/min came out as a channel of 3600 (seconds)
    p = _write(tmp_path, "in_units.csv", "Zeit in s;Drehmoment in kNm;Drehzahl Antrieb in U/min\n"
               "0;1,5;60\n0,001;2;120\n")
    rec = ingest.read(p)
    assert list(rec.data.columns) == ["torque", "speed_drive"]
    assert rec.meta["channels"]["speed_drive"]["unit"] == "U/min"
    np.testing.assert_allclose(rec.data["speed_drive"], [2 * math.pi, 4 * math.pi], rtol=1e-15)
    np.testing.assert_allclose(rec.data["torque"], [1500.0, 2000.0], rtol=1e-15)
