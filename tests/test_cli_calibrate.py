"""``clutchbench calibrate`` from the command line: the list options (the fit itself, and its
errors, are tested in test_calibrate.py)."""

from __future__ import annotations

import pytest

import toolkit.cli.calibrate
from toolkit.bench_calibration import DRIVEN_ROTOR_READINGS
from toolkit.cli import main
from toolkit.errors import InputError


@pytest.fixture
def fit_inputs(monkeypatch):
    """What calibrate_bench is handed; the fit (minutes) is stopped before it starts."""
    seen = {}

    def fake_calibrate_bench(bp, z_p, **kw):
        seen.update(kw, z_p=z_p)
        raise InputError("stop here")

    monkeypatch.setattr(toolkit.cli.calibrate, "calibrate_bench", fake_calibrate_bench)
    return seen


def test_list_options_repeated_keep_every_value(fit_inputs, capsys):
    """``--z-p 8 --z-p 16`` (as the other repeatable options are written) scanned only 16 and
    ``--driven-rotor A --driven-rotor B`` tried only B, silently: the default store action
    kept the last. Repeated and comma-separated now hand the fit the same lists."""
    a, b = DRIVEN_ROTOR_READINGS[:2]
    runs = []
    for argv in (["--z-p", "8", "--z-p", "16", "--driven-rotor", a, "--driven-rotor", b],
                 ["--z-p", "8,16", "--driven-rotor", f"{a},{b}"]):
        assert main(["calibrate", *argv]) == 2
        assert "stop here" in capsys.readouterr().err
        runs.append((fit_inputs["z_p"], fit_inputs["driven_rotor"]))
    assert runs[0] == runs[1] == ([8.0, 16.0], [a, b])


def test_defaults_are_the_documented_lists(fit_inputs, capsys):
    assert main(["calibrate"]) == 2
    capsys.readouterr()
    assert fit_inputs["z_p"] == [float(v) for v in toolkit.cli.calibrate.DEFAULT_Z_P.split(",")]
    assert fit_inputs["driven_rotor"] == list(DRIVEN_ROTOR_READINGS)
