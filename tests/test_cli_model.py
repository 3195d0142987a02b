"""``clutchbench simulate``, ``band`` and ``montecarlo``: exit codes, one-line errors, and JSON /
written numbers equal to the API's at the same inputs (no number is typed in here)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from toolkit import engagement as eng
from toolkit.cli import main
from toolkit.resources import bundled


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def run_json(capsys, *argv):
    code, out, err = run(capsys, *argv, "--json")
    assert code == 0, err
    return json.loads(out)


def bad(capsys, *argv, match: str):
    code, out, err = run(capsys, *argv)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and match in lines[0], err
    return lines[0]


# -- simulate -------------------------------------------------------------------------------------
def test_simulate_json_equals_api(capsys, bp):
    w = 0.4 * bp.omega_r_max()  # the bench set is being calibrated: never a typed-in ω_r
    d = run_json(capsys, "simulate", "--omega-r", repr(w))
    ref = eng.simulate(bp, omega_r=w)
    assert d["omega_r"] == w
    assert d["spline_peak"] == pytest.approx(ref.spline_peak, rel=1e-15)
    assert d["t1"] == pytest.approx(ref.t1, rel=1e-15)
    assert d["amplitudes"].keys() == ref.amplitudes().keys()
    for k, v in ref.amplitudes().items():
        assert d["amplitudes"][k] == pytest.approx(v, rel=1e-15), k
    assert d["omega_r_max"] == pytest.approx(bp.omega_r_max(), rel=1e-15)
    assert d["params"] == bp.to_dict()["path"]


def test_simulate_omega_r_max_and_m_in(capsys, bp):
    d = run_json(capsys, "simulate", "--omega-r-max", "--m-in", "9")
    assert d["m_in"] == 9.0
    assert d["omega_r"] == pytest.approx(bp.omega_r_max(9.0), rel=1e-15)
    ref = eng.simulate(bp, omega_r=bp.omega_r_max(9.0), m_in=9.0)
    assert d["amplitudes"]["driven.torque_meter"] == pytest.approx(
        ref.amplitudes()["driven.torque_meter"], rel=1e-15)


def test_simulate_human_names_torque_meter_and_rotors(capsys):
    code, out, _ = run(capsys, "simulate")
    assert code == 0
    assert "driven.torque_meter" in out and "driven.working_rotor" in out
    assert "torque_meter" in out and "driven_rotor" in out  # the [compare] roles


def test_simulate_traces_csv_and_no_overwrite(capsys, tmp_path, bp):
    out = tmp_path / "traces.csv"
    w = 0.3 * bp.omega_r_max()
    code, _, err = run(capsys, "simulate", "--omega-r", repr(w), "--traces", str(out))
    assert code == 0, err
    frame = pd.read_csv(out)
    ref = eng.simulate(bp, omega_r=w).to_frame()
    assert list(frame.columns) == ["time [s]", "spline_torque [N*m]"] + [
        f"{c} [N*m]" for c in ref.columns[2:]]
    np.testing.assert_allclose(frame["driven.torque_meter [N*m]"], ref["driven.torque_meter"],
                               rtol=1e-8, atol=1e-9)
    bad(capsys, "simulate", "--traces", str(out), match="exists")
    code, _, _ = run(capsys, "simulate", "--traces", str(out), "--force")
    assert code == 0


@pytest.mark.parametrize("argv, match", [
    (("--omega-r", "-1"), "outside [0, ω_rmax"),
    (("--omega-r", "1e3"), "outside [0, ω_rmax"),
    (("--m-in", "0"), "--m-in 0.0"),
    (("--dt", "0"), "--dt 0.0"),
    (("--params", "/nonexistent/bench.toml"), "/nonexistent/bench.toml"),
    (("--params", str(bundled("params", "bench-driven.toml"))), "not a bench parameter set"),
    (("--traces", "x.txt"), "write a .csv"),
])
def test_simulate_bad_input(capsys, argv, match):
    bad(capsys, "simulate", *argv, match=match)


def test_simulate_omega_r_exclusive(capsys):
    code, _, err = run(capsys, "simulate", "--omega-r", "0", "--omega-r-max")
    assert code == 2 and "not allowed with" in err


@pytest.mark.parametrize("argv", [
    ("simulate", "--m-t", "1e12"),
    # finite before: a 71658 N·m 'peak' where solve_ivp gives the bench's 230 N·m
    ("simulate", "--m-t", "1e6"),
    ("band", "--n", "2", "--m-t", "1e12"), ("montecarlo", "--n", "2", "--m-t", "1e12")])
def test_a_working_torque_the_solver_cannot_follow_is_one_line_naming_the_option(capsys, argv):
    """``simulate --m-t 1e12`` ended in a RuntimeError traceback (the meshing solution not
    finite) after a screen of overflow warnings, and 1e6 printed a wrong amplitude: the load
    law makes the driven speed's equation too stiff for the solver's RK4 steps. One line
    now, exit 2, naming --m-t and why."""
    line = bad(capsys, *argv, match=f"--m-t {float(argv[-1]):g}: ")
    assert "too stiffly" in line and "stability limit" in line


def test_synth_names_the_option_not_its_trials_varied_torque(capsys, tmp_path):
    """synth varies M_T per trial about --m-t: the error said 'm_t = 1.00345e+12 N·m', a
    value nobody typed, and no option."""
    line = bad(capsys, "synth", "--out", str(tmp_path / "c"), "--trials", "1", "--m-t", "1e12",
               match="clutchbench synth: error: --m-t 1e+12: ")
    assert "too stiffly" in line


@pytest.fixture
def absurd_m_t_bench(tmp_path):
    """A copy of the bundled bench set with [conditions] m_t = 1e12 N·m."""
    import shutil

    src = Path(bundled("params", "bench.toml"))
    for name in ("bench.toml", "bench-driving.toml", "bench-driven.toml"):
        shutil.copy(src.parent / name, tmp_path / name)
    bench = tmp_path / "bench.toml"
    text = bench.read_text(encoding="utf-8")
    assert text.count("m_t = { value = 12.0,") == 1
    bench.write_text(text.replace("m_t = { value = 12.0,", "m_t = { value = 1e12,"),
                     encoding="utf-8")
    return bench


@pytest.mark.parametrize("argv", [
    ("simulate",), ("band", "--n", "2"), ("montecarlo", "--n", "2"), ("paper",),
    ("calibrate", "--sensitivity"),
    ("validate", str(Path(bundled("bench", "paper-20"))), "--n-mc", "20"),
    ("report", str(Path(bundled("bench", "paper-20"))), "--n-mc", "20", "--out", "{tmp}")])
def test_a_parameter_files_unsolvable_working_torque_names_the_file(capsys, tmp_path, argv,
                                                                      absurd_m_t_bench):
    """The bench file's m_t, where no --m-t was given: a RuntimeError traceback before; the
    one line names the file (report, validate, paper and calibrate said 'm_t = ...' of no file,
    after a screen of overflow warnings)."""
    argv = [a.replace("{tmp}", str(tmp_path / "out")) for a in argv]
    line = bad(capsys, *argv, "--params", str(absurd_m_t_bench),
               match=f"{absurd_m_t_bench}: [conditions] m_t = 1e+12 N·m: ")
    assert "too stiffly" in line


# -- band -----------------------------------------------------------------------------------------
def test_band_json_equals_api(capsys, bp, tmp_path):
    out = tmp_path / "band.csv"
    d = run_json(capsys, "band", "--n", "3", "--m-in", "6", "9", "--out", str(out))
    assert [b["m_in"] for b in d["bands"]] == [6.0, 9.0]
    for b in d["bands"]:
        ref = eng.band(bp, m_in=b["m_in"], n=3)
        assert b["omega_r"] == pytest.approx(ref.omega_r.tolist(), rel=1e-15)
        for k, v in ref.amplitudes.items():
            assert b["curves"][k] == pytest.approx(v.tolist(), rel=1e-15), k
    frame = pd.read_csv(out)
    assert len(frame) == 6 and set(frame["m_in"]) == {6.0, 9.0}
    assert frame["driven.torque_meter"].iloc[-1] == pytest.approx(
        d["bands"][1]["curves"]["driven.torque_meter"][-1], rel=1e-8)
    bad(capsys, "band", "--n", "3", "--out", str(out), match="--force")


def test_band_m_in_repeated_keeps_every_torque(capsys):
    """``--m-in`` was nargs="+" with the default store action: ``--m-in 6 --m-in 9`` (as synth
    and the other repeatable options take it) kept only 9, one band, silently. Both forms now
    give the same two bands."""
    repeated = run_json(capsys, "band", "--n", "2", "--m-in", "6", "--m-in", "9")
    listed = run_json(capsys, "band", "--n", "2", "--m-in", "6", "9")
    assert [b["m_in"] for b in repeated["bands"]] == [6.0, 9.0]
    assert repeated == listed


@pytest.mark.parametrize("argv, match", [
    (("--n", "1"), "--n 1"), (("--m-in", "6", "-2"), "--m-in -2.0"),
    (("--out", "band.parquet"), "write a .csv")])
def test_band_bad_input(capsys, argv, match):
    bad(capsys, "band", *argv, match=match)


# -- montecarlo -----------------------------------------------------------------------------------
def test_montecarlo_json_and_parquet_equal_api(capsys, bp, tmp_path):
    out = tmp_path / "s.parquet"
    d = run_json(capsys, "montecarlo", "--n", "5", "--seed", "4", "--uncertain", "c=normal:10%",
                 "--out", str(out))
    ref = eng.montecarlo(bp, n=5, seed=4, uncertain={"c": "normal:10%"})
    frame = pd.read_parquet(out)
    pd.testing.assert_frame_equal(frame, ref.samples, check_exact=False, rtol=1e-12)
    assert d["seed"] == 4 and d["n"] == 5
    assert d["uncertain"] == {"c": {"dist": "normal", "spread": 0.1, "relative": True}}
    for k in ("driven.torque_meter", "spline_peak"):
        assert d["summary"][k]["mean"] == pytest.approx(ref.samples[k].mean(), rel=1e-12)
    bad(capsys, "montecarlo", "--n", "5", "--out", str(out), match="exists")


def test_montecarlo_csv_and_quiet_when_not_a_terminal(capsys, bp, tmp_path):
    out = tmp_path / "s.csv"
    code, text, err = run(capsys, "montecarlo", "--n", "3", "--seed", "1", "--out", str(out))
    assert code == 0
    assert err == ""  # no progress bar when stderr is not a terminal
    assert "driven.torque_meter" in text
    frame = pd.read_csv(out)
    ref = eng.montecarlo(bp, n=3, seed=1)
    np.testing.assert_allclose(frame["driven.torque_meter"], ref.samples["driven.torque_meter"],
                               rtol=1e-15)
    np.testing.assert_array_equal(frame["phi_r"], ref.samples["phi_r"])


@pytest.mark.parametrize("argv, match", [
    (("--n", "0"), "--n 0"), (("--n", "2", "--out", "x.xlsx"), ".parquet or .csv"),
    (("--n", "2", "--uncertain", "c"), "NAME=DIST:SPREAD"),
    (("--n", "2", "--uncertain", "c=gauss:1%"), "gauss"),
    (("--n", "2", "--uncertain", "nope=normal:1%"), "'nope' unknown"),
    (("--n", "2", "--uncertain", "c=normal:1%", "c=uniform:1%"), "given twice"),
    # the spread's own check said only "spread must be a finite number >= 0, got -0.1"
    (("--n", "2", "--uncertain", "c=normal:-10%"), "--uncertain 'c=normal:-10%': uncertainty "
                                                   "spread must be a finite number >= 0"),
    (("--n", "2", "--uncertain", "c=lognormal:0.1abs"), "--uncertain 'c=lognormal:0.1abs'")])
def test_montecarlo_bad_input(capsys, argv, match):
    bad(capsys, "montecarlo", *argv, match=match)


@pytest.mark.parametrize("form", [
    ("--uncertain", "c=normal:10%", "--uncertain", "f_h=uniform:0.2"),
    ("--uncertain", "c=normal:10%", "f_h=uniform:0.2")])
def test_montecarlo_uncertain_repeated_or_listed_keeps_every_spread(capsys, bp, form):
    """``--uncertain`` was nargs="+" with the default store action: repeated as ``report`` takes
    it, the last use replaced the earlier ones and c ran without its spread, silently. Both
    forms now give both spreads, and the same samples as the API with both."""
    d = run_json(capsys, "montecarlo", "--n", "4", "--seed", "2", "--no-progress", *form)
    assert set(d["uncertain"]) == {"c", "f_h"}
    ref = eng.montecarlo(bp, n=4, seed=2, uncertain={"c": "normal:10%", "f_h": "uniform:0.2"})
    assert d["summary"]["spline_peak"]["mean"] == pytest.approx(
        ref.samples["spline_peak"].mean(), rel=1e-12)


def test_montecarlo_needs_n(capsys):
    code, _, err = run(capsys, "montecarlo")
    assert code == 2 and "--n" in err


@pytest.mark.parametrize("command", ["montecarlo", "report", "validate", "synth"])
@pytest.mark.parametrize("value, match", [("-1", "-1: a seed is a non-negative integer"),
                                          ("1.5", "'1.5' is not an integer")])
def test_a_bad_seed_is_a_usage_error_not_a_traceback(capsys, tmp_path, command, value, match):
    """--seed -1 reached numpy's SeedSequence and ended in a ValueError traceback (exit 1) in
    every command that takes a seed; now argparse refuses it before any work (exit 2)."""
    code, out, err = run(capsys, command, "--seed", value, "--out", str(tmp_path / "o")) \
        if command != "validate" else run(capsys, command, "--seed", value)
    assert code == 2 and f"argument --seed: {match}" in err.strip().splitlines()[-1]
    assert "Traceback" not in err and not (tmp_path / "o").exists()


def test_synth_refused_mid_run_leaves_no_folder_it_made(capsys, tmp_path):
    """A trial the model refuses (here its working torque) stopped synth after it had made the
    --out folder, so an empty (or half-written, with no manifest) campaign folder stayed. A
    folder synth made goes with the failure; one that was there stays, empty as it was."""
    bad(capsys, "synth", "--out", str(tmp_path / "new"), "--trials", "1", "--m-t", "1e12",
        match="clutchbench synth: error: --m-t 1e+12: ")
    assert not (tmp_path / "new").exists()
    (tmp_path / "there").mkdir()
    bad(capsys, "synth", "--out", str(tmp_path / "there"), "--trials", "1", "--m-t", "1e12",
        match="clutchbench synth: error: --m-t 1e+12: ")
    assert (tmp_path / "there").is_dir() and not any((tmp_path / "there").iterdir())
