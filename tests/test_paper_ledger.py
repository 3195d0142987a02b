"""The reproduction ledger (``clutchbench paper``): every reported number, recomputed.

Expected values are formed here from ``data/paper/reported.toml`` (never retyped) or from an
independent run of the model; the verdicts must follow from the numbers.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from toolkit import engagement as eng
from toolkit.calibrate import reported
from toolkit.cli import main
from toolkit.cli.paper import MODEL_TOL, decimals, digit_slip, evaluate_formula, ledger

DT = 5e-4


@pytest.fixture(scope="module")
def rows(bp):
    return {r["key"]: r for r in ledger(bp, n=5, dt=DT)}


@pytest.fixture(scope="module")
def rep():
    return reported()


def v(rep, key):
    return float(rep[key]["value"])


def test_every_reported_number_has_one_row(rows, rep):
    assert set(rows) == set(rep)
    for r in rows.values():
        assert r["paper"] == v(rep, r["key"])
        assert r["verdict"]
        if r["toolkit"] is not None:
            assert r["difference"] == pytest.approx(r["toolkit"] - r["paper"], abs=1e-12)


def test_spline_peaks_reproduced(rows, rep):
    for key in ("model.spline_peak_omega_r_zero", "model.spline_peak_omega_r_max"):
        r = rows[key]
        assert r["verdict"] == "reproduced"
        assert r["toolkit"] == pytest.approx(v(rep, key), rel=MODEL_TOL)


def test_model_numbers_come_from_the_model_and_verdicts_follow(bp, rows):
    sim = eng.simulate(bp, omega_r=0.0, dt=DT)
    amp = sim.amplitudes()
    assert rows["model.driving_rotor_response"]["toolkit"] == pytest.approx(
        amp[bp.compare["driving_rotor"]], rel=1e-6)
    assert rows["model.driven_rotor_response"]["toolkit"] == pytest.approx(
        amp[bp.compare["driven_rotor"]], rel=1e-6)
    assert rows["model.spline_peak_omega_r_zero"]["toolkit"] == pytest.approx(sim.spline_peak,
                                                                              rel=1e-9)
    for key, r in rows.items():
        if key.startswith("model."):
            within = abs(r["toolkit"] - r["paper"]) <= MODEL_TOL * r["paper"]
            assert (r["verdict"] == "reproduced") == within, key
    # the band's ends bracket the omega_r = 0 value
    assert rows["model.band_min"]["toolkit"] <= rows["model.driven_rotor_response"]["toolkit"]
    assert rows["model.band_max"]["toolkit"] >= rows["model.driven_rotor_response"]["toolkit"]


def test_percentages_from_the_papers_own_numbers(rows, rep):
    drv = 100 * v(rep, "model.driving_rotor_response") / v(rep, "conditions.rated_torque_motor")
    r = rows["derived.driving_response_percent_rated"]
    assert r["toolkit"] == pytest.approx(drv, rel=1e-12)
    assert r["verdict"] == "not reproduced"
    assert f"typo for {drv:.2f}" in r["reason"]  # 237.24, printed 237.34
    drn = 100 * v(rep, "model.driven_rotor_response") / v(rep, "conditions.rated_torque_motor")
    assert rows["derived.driven_response_percent_rated"]["toolkit"] == pytest.approx(drn)
    inc = 100 * (v(rep, "model.spline_peak_omega_r_max") / v(rep, "model.spline_peak_omega_r_zero")
                 - 1)
    assert rows["derived.spline_peak_increase"]["toolkit"] == pytest.approx(inc)
    band = 100 * (v(rep, "model.band_max") / v(rep, "model.band_min") - 1)
    assert rows["derived.band_increase"]["toolkit"] == pytest.approx(band)
    for key in ("derived.driven_response_percent_rated", "derived.spline_peak_increase",
                "derived.band_increase"):
        assert rows[key]["verdict"] == "reproduced", key
    text_reading = 100 * (v(rep, "model.band_max") / v(rep, "model.driven_rotor_response") - 1)
    assert f"{text_reading:.2f}%" in rows["derived.band_increase"]["reason"]


def test_deviations_reuse_the_validation_recomputation(rows, rep):
    mx = rows["derived.deviation_max"]
    expect = 100 * (v(rep, "model.band_max") - v(rep, "measured.max_amplitude")) / v(
        rep, "model.band_max")
    assert mx["toolkit"] == pytest.approx(expect, rel=1e-12)
    assert mx["verdict"] == "reproduced"
    mn = rows["derived.deviation_min"]
    expect = 100 * (v(rep, "measured.min_amplitude") - v(rep, "model.band_min")) / v(
        rep, "model.band_min")
    assert mn["toolkit"] == pytest.approx(expect, rel=1e-12)
    assert mn["verdict"] == "not reproducible"
    assert abs(mn["toolkit"] - mn["paper"]) > 1.0


def test_measurements_are_not_recomputed_and_the_bound_is_checked(rows, bp):
    for key in ("measured.example_amplitude", "measured.min_amplitude",
                "measured.max_amplitude"):
        assert rows[key]["toolkit"] is None and rows[key]["verdict"] == "measurement"
    t2 = rows["claims.meshing_time"]["toolkit"]
    mb = eng.band(bp, n=5, dt=DT)
    assert t2 == pytest.approx(float(np.max(mb.t2)), rel=1e-12)
    assert (rows["claims.meshing_time"]["verdict"] == "reproduced") == (t2 < 1.0)


def test_formula_helpers():
    assert evaluate_formula("100 * (a.b / c.d - 1)", {"a.b": 3.0, "c.d": 2.0}) == 50.0
    assert decimals(237.34) == 2 and decimals(3.5) == 1 and decimals(20.0) == 0
    assert digit_slip(237.34, 237.24) == "237.24"
    assert digit_slip(8.86, 12.47) is None
    with pytest.raises(Exception, match="unknown key"):
        evaluate_formula("x.y + 1", {})
    with pytest.raises(Exception, match="unsupported"):
        evaluate_formula("__import__('os')", {})


def test_cli_json_exit_0(capsys):
    assert main(["paper", "--json", "--n", "3", "--dt", "5e-4"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["counts"]["reproduced"] >= 2
    keys = {r["key"] for r in out["rows"]}
    assert "derived.deviation_min" in keys


def test_cli_bad_n_is_exit_2(capsys):
    assert main(["paper", "--n", "1"]) == 2
    assert "--n" in capsys.readouterr().err
