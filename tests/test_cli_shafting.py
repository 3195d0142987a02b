"""``clutchbench shafting`` and ``clutchbench modes`` through ``toolkit.cli.main``: the numbers
printed are the library's, and bad load or parameter files exit 2 with one line naming the file."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from toolkit.cli import main
from toolkit.newmark import newmark
from toolkit.resources import bundled
from toolkit.shafting import Damping

DRIVING = bundled("params", "bench-driving.toml")
DRIVEN = bundled("params", "bench-driven.toml")
DATA = Path(__file__).parent / "data" / "shafting"
HALF_SINE = DATA / "half_sine_5ms.csv"


def half_sine_csv_text(amp: float = 230.04, tau: float = 5e-3, dt: float = 1e-4,
                       steps: int = 3001) -> str:
    """The committed tests/data/shafting/half_sine_5ms.csv: a 5 ms half-sine of the paper's
    omega_r = 0 spline peak (230.04 N*m, Fig. 5) on a 1e-4 s grid, 0.3 s, written to 6 decimals."""
    t = dt * np.arange(steps)
    f = np.where(t <= tau, amp * np.sin(np.pi * np.clip(t / tau, 0, 1)), 0.0)
    rows = "".join(f"{ti:.4f},{fi:.6f}\n" for ti, fi in zip(t, f))
    return "time [s],torque [N*m]\n" + rows


def read_load(path):
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return data[:, 0], data[:, 1]


def run_json(capsys, argv):
    assert main([*argv, "--json"]) == 0, capsys.readouterr().err
    return json.loads(capsys.readouterr().out)


def run_bad(capsys, argv, *fragments):
    """Exit 2, nothing on stdout, exactly one line on stderr containing every fragment."""
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"clutchbench {argv[0]}: error: "), lines[0]
    for frag in fragments:
        assert frag in lines[0], (frag, lines[0])
    return lines[0]


def table_rows(text: str) -> dict[str, list[str]]:
    """Rows of the first plain table in ``text``: first cell -> the other cells."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("--"))
    rows = {}
    for line in lines[start + 1:]:
        if not line.strip():
            break
        cells = line.split()
        rows[cells[0]] = cells[1:]
    return rows


def test_committed_load_file_is_what_the_generator_writes():
    assert HALF_SINE.read_text(encoding="utf-8") == half_sine_csv_text()


# ---- shafting ----------------------------------------------------------------------------------

@pytest.mark.parametrize("side, sign", [("driven", -1.0), ("driving", 1.0)])
def test_shafting_json_equals_the_api(capsys, side, sign, driven, driving):
    line = driven if side == "driven" else driving
    params = DRIVEN if side == "driven" else DRIVING
    out = run_json(capsys, ["shafting", "--params", str(params), "--side", side,
                            "--load", str(HALF_SINE)])
    t, torque = read_load(HALF_SINE)
    dt = t[1] - t[0]
    ref = newmark(line, sign * torque, dt)       # Eq. 16 (+T_s) / Eq. 17 (-T_s)
    T = ref.section_torque[0]
    assert out["side"] == side and out["sign"] == sign and out["steps"] == t.size
    assert out["dt"] == pytest.approx(1e-4, rel=1e-9)
    assert out["damping"] == "modal"
    assert [r["section"] for r in out["sections"]] == list(line.sections)
    for i, row in enumerate(out["sections"]):
        k = int(np.argmax(np.abs(T[:, i])))
        assert row["peak"] == pytest.approx(ref.peak[0, i], rel=1e-12)
        assert row["max"] == pytest.approx(ref.section_max[0, i], rel=1e-12)
        assert row["min"] == pytest.approx(ref.section_min[0, i], rel=1e-12)
        assert row["time_of_peak"] == pytest.approx(t[k], abs=1e-12)


def test_shafting_text_table_equals_the_api(capsys, driven):
    assert main(["shafting", "--params", str(DRIVEN), "--side", "driven",
                 "--load", str(HALF_SINE)]) == 0
    text = capsys.readouterr().out
    assert "3001 steps of 0.0001 s" in text and "load x -1" in text
    t, torque = read_load(HALF_SINE)
    ref = newmark(driven, -torque, t[1] - t[0])
    rows = table_rows(text)
    assert list(rows) == list(driven.sections)
    for i, name in enumerate(driven.sections):
        peak, at, tmax, tmin = (float(v) for v in rows[name])
        # printed to 4 significant digits
        assert peak == pytest.approx(ref.peak[0, i], rel=5e-4)
        assert tmax == pytest.approx(ref.section_max[0, i], rel=5e-4)
        assert tmin == pytest.approx(ref.section_min[0, i], rel=5e-4)


def test_shafting_defaults_and_overrides_equal_the_api(capsys, driven):
    t, torque = read_load(HALF_SINE)
    dt = t[1] - t[0]
    # no --params: the bundled driven side
    out = run_json(capsys, ["shafting", "--load", str(HALF_SINE)])
    assert out["side"] == "driven"
    np.testing.assert_allclose([r["peak"] for r in out["sections"]],
                               newmark(driven, -torque, dt).peak[0], rtol=1e-12)
    # --sign, --damping loss_factor
    out = run_json(capsys, ["shafting", "--params", str(DRIVEN), "--load", str(HALF_SINE),
                            "--sign", "1", "--damping", "loss_factor"])
    lf = driven.with_damping(Damping("loss_factor"))
    assert out["damping"] == "loss_factor" and out["sign"] == 1.0
    np.testing.assert_allclose([r["peak"] for r in out["sections"]],
                               newmark(lf, torque, dt).peak[0], rtol=1e-12)
    # --damping rayleigh --zeta
    out = run_json(capsys, ["shafting", "--params", str(DRIVEN), "--load", str(HALF_SINE),
                            "--damping", "rayleigh", "--zeta", "0.1"])
    ray = driven.with_damping(Damping("rayleigh", zeta=0.1))
    np.testing.assert_allclose([r["peak"] for r in out["sections"]],
                               newmark(ray, -torque, dt).peak[0], rtol=1e-12)


def test_shafting_reads_its_params_file_once(tmp_path, monkeypatch, capsys, driven):
    """--params FILE was read and parsed twice (once for the sides it holds, once for the line):
    one read now serves both, and the line is the same."""
    import hashlib

    params = tmp_path / "line.toml"
    params.write_bytes(DRIVEN.read_bytes())
    reads = []
    real_read_bytes = Path.read_bytes

    def counting_read_bytes(self):
        if self.name == params.name:
            reads.append(self)
        return real_read_bytes(self)

    monkeypatch.setattr(Path, "read_bytes", counting_read_bytes)
    out = run_json(capsys, ["shafting", "--params", str(params), "--load", str(HALF_SINE)])
    assert len(reads) == 1
    t, torque = read_load(HALF_SINE)
    assert out["side"] == "driven"  # the one side the file holds
    assert out["sha256"] == hashlib.sha256(DRIVEN.read_bytes()).hexdigest()
    np.testing.assert_allclose([r["peak"] for r in out["sections"]],
                               newmark(driven, -torque, t[1] - t[0]).peak[0], rtol=1e-12)


def test_shafting_jump_option_equals_the_api(tmp_path, capsys, driving):
    # a dashpot-onset-like load: a ramp that drops to a plateau at t = 12.34 ms (inside a step)
    dt, tj = 1e-4, 0.01234
    t = dt * np.arange(1501)
    f = np.where(t < tj, 8000.0 * t, 20.0)
    path = tmp_path / "jump.csv"
    path.write_text("time [s],torque [N*m]\n" + "".join(f"{a:.4f},{b:.6f}\n" for a, b in zip(t, f)),
                    encoding="utf-8")
    out = run_json(capsys, ["shafting", "--params", str(DRIVING), "--load", str(path),
                            "--jump", str(tj)])
    assert out["jumps"] == [tj]
    ref = newmark(driving, f, dt, jumps=[tj])
    plain = newmark(driving, f, dt)
    got = [r["peak"] for r in out["sections"]]
    np.testing.assert_allclose(got, ref.peak[0], rtol=1e-12)
    assert np.abs(np.array(got) - plain.peak[0]).max() > 1e-6 * plain.peak.max()  # it mattered


def test_shafting_load_in_other_units(tmp_path, capsys, driven):
    # time in ms and torque in kN*m are converted by the CSV reader; same peaks
    t, torque = read_load(HALF_SINE)
    path = tmp_path / "ms.csv"
    path.write_text("time [ms],torque [kN*m]\n" + "".join(f"{a * 1e3:.1f},{b / 1e3:.9f}\n"
                                                         for a, b in zip(t, torque)),
                    encoding="utf-8")
    out = run_json(capsys, ["shafting", "--params", str(DRIVEN), "--load", str(path)])
    np.testing.assert_allclose([r["peak"] for r in out["sections"]],
                               newmark(driven, -torque, 1e-4).peak[0], rtol=1e-9)


def test_shafting_load_without_units_takes_the_reading_options(tmp_path, capsys, driven):
    """A load file headed 'time,torque' (no units) is refused alone; --unit states them on the
    command line (kN*m here, converted), --assume-si takes SI: the same peaks as the API."""
    t, torque = read_load(HALF_SINE)
    path = tmp_path / "bare.csv"
    path.write_text("time,torque\n" + "".join(f"{a:.4f},{b / 1e3:.9f}\n"
                                              for a, b in zip(t, torque)), encoding="utf-8")
    run_bad(capsys, ["shafting", "--params", str(DRIVEN), "--load", str(path)], "bare.csv",
            "no unit")
    want = newmark(driven, -torque, 1e-4).peak[0]
    out = run_json(capsys, ["shafting", "--params", str(DRIVEN), "--load", str(path),
                            "--unit", "torque=kN*m", "--unit", "time=s"])
    np.testing.assert_allclose([r["peak"] for r in out["sections"]], want, rtol=1e-9)
    out = run_json(capsys, ["shafting", "--params", str(DRIVEN), "--load", str(path),
                            "--assume-si"])
    np.testing.assert_allclose([r["peak"] for r in out["sections"]], want / 1e3, rtol=1e-9)


@pytest.mark.parametrize("name, text, fragment", [
    ("nonuniform.csv", "time [s],torque [N*m]\n0,1\n0.001,2\n0.0015,3\n", "not uniform"),
    ("hole.csv", "time [s],torque [N*m]\n0,1\n0.001,\n0.002,3\n", "missing values"),
    ("one.csv", "time [s],torque [N*m]\n0,1\n", "at least two samples"),
    ("notorque.csv", "time [s],speed [rpm]\n0,1\n0.001,2\n0.002,3\n", "no torque channel"),
    ("empty.csv", "", "empty"),
    ("binary.csv", "\x00\x01\x02garbage\x00", ""),
])
def test_shafting_bad_load_file_exits_2_with_one_line(tmp_path, capsys, name, text, fragment):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    run_bad(capsys, ["shafting", "--params", str(DRIVEN), "--load", str(path)], name, fragment)


def test_shafting_missing_load_file(tmp_path, capsys):
    run_bad(capsys, ["shafting", "--load", str(tmp_path / "nope.csv")], "nope.csv")


def _bad_params(tmp_path):
    text = DRIVEN.read_text(encoding="utf-8")
    cases = {
        "syntax.toml": ("[driven\nx = 1\n", "not valid TOML"),
        "noside.toml": ('title = "no line"\n', "no shaft line for side 'driven'"),
        "nounit.toml": (text.replace('unit = "kN*m/rad", ', "", 1), "unit"),
        "negative.toml": (text.replace("value = 46.45", "value = -46.45"), "k > 0"),
        "badmodel.toml": (text.replace('model = "modal"', 'model = "sticky"'), "not one of"),
        "nofrom.toml": (text.replace('from = "clutch_driven"\n', ""), "needs from"),
        "unknown.toml": (text.replace('to = "pinion"', 'to = "pinon"'), "unknown disk 'pinon'"),
    }
    out = []
    for name, (body, frag) in cases.items():
        p = tmp_path / name
        p.write_text(body, encoding="utf-8")
        out.append((p, frag))
    return out


def test_bad_params_files_exit_2_with_one_line(tmp_path, capsys):
    for path, frag in _bad_params(tmp_path):
        run_bad(capsys, ["shafting", "--params", str(path), "--side", "driven",
                         "--load", str(HALF_SINE)], path.name, frag)
        run_bad(capsys, ["modes", "--params", str(path), "--side", "driven"], path.name, frag)
    run_bad(capsys, ["modes", "--params", str(tmp_path / "absent.toml")], "absent.toml")


def test_bad_options_exit_2(capsys):
    run_bad(capsys, ["shafting", "--load", str(HALF_SINE), "--zeta", "0.1"], "--zeta")
    run_bad(capsys, ["modes", "--damping", "modal"], "zeta")
    run_bad(capsys, ["modes", "--fixed", "flywheel"], "flywheel")
    # argparse usage errors are exit 2 as well
    assert main(["shafting", "--side", "driven"]) == 2
    capsys.readouterr()


# ---- modes -------------------------------------------------------------------------------------

@pytest.mark.parametrize("side, fixed", [("driven", []), ("driving", []),
                                         ("driven", ["load_rotor", "working_rotor"])])
def test_modes_json_equals_the_api(capsys, side, fixed, driven, driving):
    line = driven if side == "driven" else driving
    params = DRIVEN if side == "driven" else DRIVING
    argv = ["modes", "--params", str(params), "--side", side]
    for f in fixed:
        argv += ["--fixed", f]
    out = run_json(capsys, argv)
    m = line.modes(fixed=fixed)
    assert out["side"] == side and out["reference_shaft"] == line.reference_shaft
    assert out["modes"]["dof_names"] == list(m.dof_names)
    assert out["modes"]["fixed"] == list(m.fixed)
    np.testing.assert_allclose(out["modes"]["frequencies_hz"], m.frequencies_hz, rtol=1e-14)
    np.testing.assert_allclose(np.array(out["modes"]["shapes_mass_normalised"]).T, m.shapes,
                               rtol=1e-14, atol=1e-15)
    z = np.array([np.nan if v is None else v for v in out["modes"]["damping_ratio"]])
    np.testing.assert_allclose(z, m.damping_ratio, rtol=1e-14)
    d = np.array([np.nan if v is None else v for v in out["decay_time_10pct_s"]])
    np.testing.assert_allclose(d, m.decay_time(0.1), rtol=1e-14)
    if not fixed:
        # the notes' free-free figures (consistent ratio-squared referral)
        expect = [0, 15.2, 19.3, 31.7, 49.1] if side == "driven" else [0, 42.5, 110.4]
        np.testing.assert_allclose(out["modes"]["frequencies_hz"], expect, atol=0.05)


def test_modes_text_equals_the_api(capsys, driven):
    assert main(["modes", "--params", str(DRIVEN), "--side", "driven"]) == 0
    text = capsys.readouterr().out
    assert "referred to clutch_driven" in text and "free-free" in text
    m = driven.modes()
    rows = table_rows(text)
    assert len(rows) == driven.ndof
    for i in range(driven.ndof):
        f, zeta, decay = rows[str(i)]
        assert float(f) == pytest.approx(m.frequencies_hz[i], rel=5e-4, abs=1e-12)
        if i == 0:
            assert zeta == "-" and decay == "-"     # the rigid-body mode
        else:
            assert float(zeta) == pytest.approx(0.064, rel=1e-3)
            assert float(decay) == pytest.approx(math.log(10) / (0.064 * m.omega[i]), rel=5e-4)


def test_modes_fixed_against_closed_form(capsys):
    assert main(["modes", "--params", str(DRIVING), "--fixed", "engaging_rotor"]) == 0
    text = capsys.readouterr().out
    # engaging rotor held: inertia disk on a grounded 78.20 kN*m/rad spring, then the clutch part
    J2, J3, k1, k2 = 2.307854, 0.9954, 78200.0, 326290.0
    tr, det = (k1 + k2) / J2 + k2 / J3, k1 * k2 / (J2 * J3)
    f = [math.sqrt((tr - s * math.sqrt(tr**2 - 4 * det)) / 2) / (2 * math.pi) for s in (1, -1)]
    rows = table_rows(text)
    np.testing.assert_allclose([float(rows["0"][0]), float(rows["1"][0])], f, rtol=5e-4)
    assert "fixed: engaging_rotor" in text
