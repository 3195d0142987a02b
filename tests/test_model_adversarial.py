"""Adversarial checks of the model side: inputs a bench analyst may give, and the numerics
checked against an independent calculation (the solve_ivp reference of the clutch, closed forms
of a single-DOF line). Each test here was written against a bug it found; the docstring says
what the old code did."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from toolkit import clutch as cl
from toolkit.cli import main
from toolkit.engagement import CLUTCH_KEYS, clutch_from_lines, load_bench_params, simulate
from toolkit.errors import InputError
from toolkit.modal import Damping
from toolkit.newmark import newmark, period_elongation
from toolkit.params import loads_params
from toolkit.resources import bundled
from toolkit.sectionpeaks import SectionPeaks
from toolkit.shafting import Mesh, Section, build_shaft_line, load_shaft_line

M_IN, M_T = 6.0, 12.0


@pytest.mark.parametrize("factor", [10.0, 60.0])
def test_a_stiff_dashpot_matches_the_reference_solver(bp, factor):
    """A dashpot coefficient c 10x the bench's gave t2 = NaN and a NaN spline peak without any
    message (RK4 steps past the dashpot's decay were too coarse for its stiffness and blew up);
    the solve_ivp reference meshes in 2-10 s. Both solvers now agree."""
    cp = replace(bp.clutch, c=bp.clutch.c * factor)
    for w in (0.0, 2.0):
        fast = cl.simulate_meshing(cp, w, M_IN, M_T)
        ref = cl.simulate_meshing(cp, w, M_IN, M_T, method="ivp")
        assert fast.peak == pytest.approx(ref.peak, rel=1e-8)
        assert fast.t2 == pytest.approx(ref.t2, rel=1e-6)
        tt = np.linspace(0.0, ref.t2 + 0.1, 4001)
        a, b = fast.evaluate(tt), ref.evaluate(tt)
        assert np.max(np.abs(a["T_s"] - b["T_s"])) <= 1e-5 * ref.peak
        assert np.max(np.abs(a["x_s"] - b["x_s"])) <= 1e-9  # m


# -- damping that is negative ------------------------------------------------------------------
def _sdof_text(damping: str, section_extra: str = "") -> str:
    """One disk on a grounded spring (k = 8 kN·m/rad, J = 2 kg·m²) with the given damping."""
    prov = 'provenance = "assumed", reason = "test"'
    return f"""
[line]
input = "disk"
[line.disks.disk]
J = {{ value = 2.0, unit = "kg*m^2", {prov} }}
[line.sections.spring]
from = "disk"
to = "ground"
k = {{ value = 8.0, unit = "kN*m/rad", {prov} }}
{section_extra}
[line.damping]
{damping}
"""


@pytest.mark.parametrize("damping, extra, fragment", [
    ('model = "modal"\nzeta = { value = -0.05, unit = "1", provenance = "assumed", '
     'reason = "test" }', "", "zeta = -0.05: it must be >= 0"),
    ('model = "loss_factor"', 'eta = { value = -0.1, unit = "1", provenance = "assumed", '
     'reason = "test" }', "eta < 0 for section(s) ['spring']"),
    ('model = "loss_factor"\nf_ref = { value = -10, unit = "Hz", provenance = "assumed", '
     'reason = "test" }', 'eta = { value = 0.1, unit = "1", provenance = "assumed", '
     'reason = "test" }', "reference frequency"),
])
def test_negative_damping_in_a_file_is_an_error_naming_it(damping, extra, fragment):
    """A negative damping ratio, loss factor or reference frequency was taken as given: the
    line's response then grew without bound (zeta = -0.05 on a single DOF under a unit step:
    a twist 5x the static one after 0.5 s and rising) and every amplitude was a number."""
    ps = loads_params(_sdof_text(damping, extra), path="neg.toml")
    with pytest.raises(InputError, match=r"^neg\.toml: .*" + re.escape(fragment)):
        load_shaft_line(ps, "line")


def test_rayleigh_ratios_that_need_negative_damping_are_an_error(driven):
    """Rayleigh with zeta 0.01 at mode 1 and 0.5 at mode 2 needs alpha < 0: modes below mode 1's
    frequency and the rigid-body mass term get negative damping. It was built silently."""
    with pytest.raises(InputError, match="alpha = -"):
        driven.with_damping(Damping("rayleigh", zeta=[0.01, 0.5]))
    with pytest.raises(InputError, match="3 ratios"):
        driven.with_damping(Damping("rayleigh", zeta=[0.01, 0.02, 0.03]))
    ok = driven.with_damping(Damping("rayleigh", zeta=[0.05, 0.06]))
    z = ok.modes().damping_ratio
    assert z[1] == pytest.approx(0.05, rel=1e-9) and z[2] == pytest.approx(0.06, rel=1e-9)


def test_cli_negative_zeta_exits_2_naming_the_option(capsys):
    assert main(["modes", "--side", "driven", "--damping", "modal", "--zeta", "-0.1"]) == 2
    out, err = capsys.readouterr()
    assert err.strip().splitlines() == [
        "clutchbench modes: error: --damping modal --zeta -0.1: damping ratio zeta = -0.1: it "
        "must be >= 0 (a negative ratio feeds energy into the line)"]


def test_bench_damping_override_errors_name_the_bench_file(tmp_path):
    """A bad [shafting.damping] override of a bench file (unknown model, negative zeta) was an
    error that did not say which file or table it came from."""
    for name in ("bench-driving.toml", "bench-driven.toml"):
        (tmp_path / name).write_text(bundled("params", name).read_text(encoding="utf-8"),
                                     encoding="utf-8")
    text = bundled("params", "bench.toml").read_text(encoding="utf-8")
    for model, zeta, fragment in (("modal", -0.1, "zeta = -0.1"),
                                  ("viscous", 0.1, "'viscous' is not one of")):
        override = (f'[shafting.damping]\nmodel = "{model}"\nzeta = {{ value = {zeta}, unit = "1", '
                    'provenance = "assumed", reason = "test" }\n\n')
        path = tmp_path / "bench.toml"
        path.write_text(text.replace("[shafting]\n", override + "[shafting]\n", 1),
                        encoding="utf-8")
        with pytest.raises(InputError, match=re.escape(f"{path}: [shafting.damping]: ")
                           + ".*" + re.escape(fragment)):
            load_bench_params(path)


# -- the clutch's inertias from the shaft lines --------------------------------------------------
# Table 2 inertias, kg·cm²: on the clutch shaft (driven part of the clutch, pinion, branch-1
# pinion, inertia disk, working rotor) and on the gearwheel's shaft (gearwheel, load rotor)
_CLUTCH_SHAFT = 31377.86 + 8616.855 + 6218.73 + 26697.27 + 15825.06
_GEAR_SHAFT = 245749.7 + 55446.19


def _driven_text(**replacements) -> str:
    text = bundled("params", "bench-driven.toml").read_text(encoding="utf-8")
    for old, new in replacements.items():
        assert old in text
        text = text.replace(old, new)
    return text


def _clutch_with(bp, driven_line):
    values = {k: getattr(bp.clutch, k) for k in CLUTCH_KEYS}
    return clutch_from_lines(values, bp.driving, driven_line, omega_0=bp.clutch.omega_0)


def test_a_step_up_gear_keeps_the_gearwheel_side_in_the_driven_inertia(bp):
    """With the gear stage speeding up (mesh ratio 1/2: the gearwheel's shaft at twice the
    clutch's), the gearwheel and the load rotor were left out of the driven inertia of Eq. (11)
    altogether (only disks slower than the clutch shaft counted as J_rear): 8.87 kg·m² instead
    of 129.35. Now i = 1/2 and Eq. (9) refers them by 1/i² = 4."""
    text = _driven_text(**{'ratio = { value = 3, unit = "1", provenance = "paper"':
                           'ratio = { value = 0.5, unit = "1", provenance = "paper"',
                           'ratio = { value = 3, unit = "1", provenance = "assumed"':
                           'ratio = { value = 0.5, unit = "1", provenance = "assumed"'})
    line = load_shaft_line(loads_params(text, path="step_up.toml"), "driven")
    cp = _clutch_with(bp, line)
    assert cp.i == pytest.approx(0.5, rel=1e-12)
    assert cp.J_driven == pytest.approx((_CLUTCH_SHAFT + 4 * _GEAR_SHAFT) * 1e-4, rel=1e-12)


def test_the_driven_inertia_does_not_depend_on_the_file_s_reference_disk(bp):
    """A driven file referred to the gearwheel (reference = "gearwheel", a choice the shaft-line
    format allows and which changes nothing physical in the line) gave the clutch i = 1, the
    gearwheel side's inertias unreferred and the pinions left out: J_driven 33.2 kg·m² instead of
    12.22. Speeds are now taken relative to the clutch member."""
    text = _driven_text(**{'reference = "clutch_driven"': 'reference = "gearwheel"'})
    line = load_shaft_line(loads_params(text, path="on_gearwheel.toml"), "driven")
    cp = _clutch_with(bp, line)
    assert cp.i == pytest.approx(3.0, rel=1e-12)
    assert cp.J_driven == pytest.approx((_CLUTCH_SHAFT + _GEAR_SHAFT / 9) * 1e-4, rel=1e-12)
    assert cp.J_driven == pytest.approx(bp.clutch.J_driven, rel=1e-12)


# -- values that are not finite ------------------------------------------------------------------
@pytest.mark.parametrize("argv, fragment", [
    (["simulate", "--m-in", "inf"], "--m-in inf: the engaging torque must be a finite value"),
    (["band", "--m-in", "inf"], "--m-in inf: the engaging torque must be a finite value"),
    (["simulate", "--m-t", "inf"], "--m-t inf: the working torque must be a finite value"),
])
def test_cli_infinite_torques_exit_2(capsys, argv, fragment):
    """--m-in inf passed the '> 0' check and ended in a ValueError traceback (exit 1) from
    deep inside the simulation ('cannot convert float NaN to integer')."""
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and fragment in err[0], err


def test_api_non_finite_inputs_are_errors(bp):
    """Through the API, an infinite torque was the same traceback and a NaN clutch parameter
    (it passes every 'must be > 0' comparison) gave NaN results without a message."""
    for kw, name in ((dict(m_in=np.inf), "m_in"), (dict(m_t=np.nan), "m_t"),
                     (dict(omega_r=np.nan), "omega_r")):
        with pytest.raises(InputError, match=f"{name} must be finite"):
            cl.solve_meshing(bp.clutch, **{"omega_r": 0.0, "m_in": M_IN, "m_t": M_T, **kw})
    with pytest.raises(InputError, match="clutch parameter c must be finite"):
        replace(bp.clutch, c=np.nan).check()


# -- time steps that do not resolve the line ----------------------------------------------------
def test_period_elongation_against_a_free_single_dof_run():
    """The period-error law that check_step uses, against the zero crossings of a free
    undamped single-DOF Newmark run (omega dt = 0.8: 7.85 steps per period)."""
    J, k = 2.0, 8.0e3
    omega = np.sqrt(k / J)
    dt = 0.8 / omega
    line = build_shaft_line({"a": J}, [Section("s", "a", "ground", k)], input="a")
    n = 4000
    res = newmark(line, np.zeros(n), dt, theta0=[1.0], outputs=("theta",))
    x = res.theta[0, :, 0]
    up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    frac = up + x[up] / (x[up] - x[up + 1])     # linear interpolation of each crossing
    period = dt * np.mean(np.diff(frac))
    # the linear interpolation of the two end crossings costs ~1e-4 of the elongation; the
    # series (omega dt)^2/12 = 0.0533 is 4 % off the exact 0.0512
    assert period / (2 * np.pi / omega) - 1 == pytest.approx(period_elongation(omega, dt),
                                                             rel=1e-3)


@pytest.mark.parametrize("argv", [["simulate", "--dt", "1e-3"], ["band", "--dt", "2e-3"],
                                  ["paper", "--dt", "1e-3"],
                                  ["calibrate", "--sensitivity", "--dt-verify", "1e-3"]])
def test_cli_refuses_a_step_that_does_not_resolve_the_lines(capsys, argv):
    """--dt 1e-3 (the torque meter's rate) was accepted and gave the clutch-shaft amplitude 10 %
    low, --dt 9e-3 84 % low (against dt = 25 us), without a word: Newmark average acceleration
    is stable at any step. calibrate's --dt-verify 0 said 'a load needs at least 3 time steps'."""
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "steps per period of the driving side's highest mode (110.4 Hz)" in err[0]
    assert "a step of at most 0.000712 s keeps it within 2%" in err[0]
    assert main(["calibrate", "--sensitivity", "--dt-verify", "0"]) == 2
    assert "--dt-verify 0: the time step must be a finite value > 0 s" in capsys.readouterr().err


def test_cli_shafting_refuses_a_load_step_too_coarse_for_the_side(tmp_path, capsys):
    t = np.arange(0.0, 0.2, 1e-3)
    torque = np.where(t < 5e-3, 230.0 * np.sin(np.pi * t / 5e-3), 0.0)
    load = tmp_path / "load_1khz.csv"
    load.write_text("time [s],torque [N*m]\n" + "".join(f"{a:.6f},{b:.6f}\n"
                                                         for a, b in zip(t, torque)))
    assert main(["shafting", "--side", "driving", "--load", str(load)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{load}: time step 0.001 s: 9.06 steps per period" in err[0]
    assert err[0].endswith("resample the load to a finer step")
    # the driven side's highest mode (49 Hz) is resolved at that step
    assert main(["shafting", "--side", "driven", "--load", str(load)]) == 0


# -- keys a reader would skip --------------------------------------------------------------------
def _bench_copy(tmp_path, bench_edit=None, driven_edit=None):
    """The bundled bench set copied to tmp_path, each file optionally edited (old, new)."""
    for name, edit in (("bench.toml", bench_edit), ("bench-driving.toml", None),
                       ("bench-driven.toml", driven_edit)):
        text = bundled("params", name).read_text(encoding="utf-8")
        if edit is not None:
            assert edit[0] in text
            text = text.replace(edit[0], edit[1])
        (tmp_path / name).write_text(text, encoding="utf-8")
    return tmp_path / "bench.toml"


@pytest.mark.parametrize("edit, fragment", [
    (('referral = "i2"', 'referal = "i"'),
     "unknown key 'model.referal' (did you mean 'model.referral'?) in a bench parameter set"),
    (("[conditions]", "[condition]"), "'condition.m_in' (did you mean 'conditions.m_in'?)"),
    (("driven_rotor = ", "driven_rotr = "), "'compare.driven_rotr' (did you mean"),
])
def test_a_misspelt_bench_key_is_an_error_naming_it(tmp_path, edit, fragment):
    """[model] referal = "i" was skipped and the default referral i2 used; a misspelt
    [compare] driven_rotor left the report on its default section (driven.working_rotor, not the
    set's driven.load_rotor): each ran on as if the key were not there."""
    bench = _bench_copy(tmp_path, bench_edit=edit)
    with pytest.raises(InputError, match=re.escape(f"{bench}: ") + ".*" + re.escape(fragment)):
        load_bench_params(bench)


def test_a_misspelt_shaft_line_table_is_an_error_naming_it(tmp_path):
    """[driven.dampin] (for [driven.damping]) made the driven line undamped (damping 'none')
    without a word; the section key 'etta' was skipped likewise."""
    bench = _bench_copy(tmp_path, driven_edit=("[driven.damping]", "[driven.dampin]"))
    with pytest.raises(InputError, match=re.escape("bench-driven.toml: unknown keys "
                                                   "'driven.dampin.zeta' (did you mean "
                                                   "'driven.damping.zeta'?)")):
        load_bench_params(bench)
    text = _driven_text(**{"eta = { value = 0.064": "etta = { value = 0.064"})
    with pytest.raises(InputError, match=r"'driven\.sections\.torque_meter\.etta'.*"
                       r"\[driven\.sections\] takes <name>\.from"):
        load_shaft_line(loads_params(text, path="etta.toml"), "driven")


def test_a_compare_entry_that_names_no_section_is_an_error(tmp_path, capsys):
    """[compare] driven_rotor = "driven.load_rotr" loaded, and `clutchbench paper` ended in a
    KeyError traceback (exit 1)."""
    bench = _bench_copy(tmp_path, bench_edit=('driven_rotor = "driven.load_rotor"',
                                              'driven_rotor = "driven.load_rotr"'))
    assert main(["paper", "--params", str(bench), "--n", "3"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and (f"{bench}: [compare] driven_rotor = 'driven.load_rotr' is not a "
                              "section of the shaft lines") in err[0], err


# -- windows and conditions ---------------------------------------------------------------------
def test_a_window_ending_before_lock_up_is_an_error(bp):
    """simulate(t_end=0.1) ended the window before the dashpot onset (t1 = 0.21 s) and reported
    a torque-meter amplitude of 0.003 N·m as the engagement's; t_end = -1 said 'load needs at
    least 2 time steps'; a negative tail cut the window off before t2 likewise."""
    for t_end in (0.1, 0.5, -1.0):
        with pytest.raises(InputError, match=rf"t_end = {t_end:g} s: the simulated window ends "
                           r"at or before meshing is complete \(t2 = 0\.737"):
            simulate(bp, t_end=t_end)
    with pytest.raises(InputError, match=r"tail = -0\.5 s: the simulated window ends"):
        simulate(replace(bp, tail=-0.5))
    assert simulate(bp, t_end=1.0).time[-1] == pytest.approx(1.0)


@pytest.mark.parametrize("edit, fragment", [
    (("m_t = { value = 12.0", "m_t = { value = -12.0"), "conditions.m_t = -12 (SI) must be >= 0"),
    (("m_in = { value = 6.0", "m_in = { value = 0.0"), "conditions.m_in = 0 (SI) must be > 0"),
    (("tail = { value = 0.5", "tail = { value = -0.5"), "conditions.tail = -0.5 (SI) must be > 0"),
    (("b = { value = 2,", "b = { value = 2.5,"), "clutch.b = 2.5 must be a whole number"),
    (("n0 = { value = 1528.0", "n0 = { value = -1528.0"), "clutch parameter omega_0 must be > 0"),
])
def test_bench_conditions_the_cli_refuses_are_refused_in_the_file(tmp_path, edit, fragment):
    """A bench file with m_t = -12 N·m (which --m-t refuses), 2.5 pawls or a negative tail loaded
    and ran; m_in = 0 and n0 < 0 were refused later without naming the file."""
    bench = _bench_copy(tmp_path, bench_edit=edit)
    with pytest.raises(InputError, match=re.escape(f"{bench}: ") + ".*" + re.escape(fragment)):
        load_bench_params(bench)


def test_a_lock_up_pulse_without_width_is_an_error(bp):
    """lockup = "pulse" with lockup_duration = 0 (or < 0) dropped the lock-up impulse from T_s
    without a word (the pulse covered no time)."""
    for tau in (0.0, -1e-3):
        with pytest.raises(InputError, match="lock-up pulse needs a finite width > 0"):
            replace(bp.clutch, lockup="pulse", lockup_duration=tau).check()


def test_calibrate_out_that_cannot_be_written_is_refused_before_the_fit(tmp_path, capsys,
                                                                        monkeypatch):
    """calibrate --out into a missing folder (or onto a folder, with --force) ran the whole fit
    and then failed on its temporary file ('nodir/b.toml.tmp: No such file or directory'); it
    is now refused before the fit, naming the path the user gave."""
    import toolkit.cli.calibrate as cli_cal

    def no_fit(*_args, **_kwargs):
        raise AssertionError("the fit ran")

    monkeypatch.setattr(cli_cal, "calibrate_bench", no_fit)
    (tmp_path / "folder.toml").mkdir()
    for out, extra, message in ((tmp_path / "nodir" / "b.toml", [],
                                 f"{tmp_path / 'nodir' / 'b.toml'}: directory "
                                 f"{tmp_path / 'nodir'} does not exist"),
                                (tmp_path / "folder.toml", ["--force"],
                                 f"{tmp_path / 'folder.toml'} is a folder; give the name of "
                                 "the file to write"),
                                # said first without --force too (it said 'pass --force')
                                (tmp_path / "folder.toml", [],
                                 f"{tmp_path / 'folder.toml'} is a folder; give the name of "
                                 "the file to write")):
        assert main(["calibrate", "--z-p", "48", "--out", str(out), *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert err == [f"clutchbench calibrate: error: {message}"]


@pytest.mark.parametrize("jump", ["5", "-1", "nan"])
def test_cli_shafting_jump_outside_the_load_is_an_error(capsys, jump):
    """--jump 5 on a 0.3 s load (a time given in the wrong unit) was skipped without a word,
    and the JSON listed it under "jumps" as if it had been applied."""
    load = Path(__file__).parent / "data" / "shafting" / "half_sine_5ms.csv"
    assert main(["shafting", "--side", "driven", "--load", str(load), "--jump", jump]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"--jump {float(jump):g}: not within the load's time span" in err[0]


# -- speeds and frequencies, which pint gives one dimensionality --------------------------------
def test_a_start_speed_in_hz_is_an_error_not_a_speed_2pi_too_small(tmp_path):
    """n0 = 25.47 Hz (the rated speed as revolutions per second) loaded as 25.47 rad/s, 2π too
    small, since pint converts Hz to 1/s with factor 1 and counts the radian as no unit."""
    bench = _bench_copy(tmp_path, bench_edit=('n0 = { value = 1528.0, unit = "rpm"',
                                              'n0 = { value = 25.47, unit = "Hz"'))
    with pytest.raises(InputError, match=re.escape(f"{bench}: parameter 'conditions.n0' is in "
                                                   "'Hz', a frequency without an angle")):
        load_bench_params(bench)
    same = _bench_copy(tmp_path, bench_edit=('n0 = { value = 1528.0, unit = "rpm"',
                                             f'n0 = {{ value = {1528.0 / 60.0!r}, unit = "rev/s"'))
    # 1528 rpm by hand: 2π/60 rad/s per rpm
    assert load_bench_params(same).clutch.omega_0 == pytest.approx(1528.0 * 2 * np.pi / 60.0,
                                                                   rel=1e-12)


def test_loss_factor_reference_frequency_in_rad_per_s_is_omega_not_two_pi_omega():
    """damping.f_ref = 188.5 rad/s was taken as 188.5 Hz (2π f_ref = 1184 rad/s), so every
    loss-factor dashpot c = eta k / omega_ref came out 2π too small; in Hz it was right."""
    prov = 'provenance = "assumed", reason = "test"'
    lines = []
    for unit, value in (("Hz", 30.0), ("rad/s", 2 * np.pi * 30.0), ("rpm", 30.0 * 60.0)):
        extra = f'eta = {{ value = 0.1, unit = "1", {prov} }}'
        damping = f'model = "loss_factor"\nf_ref = {{ value = {value!r}, unit = "{unit}", {prov} }}'
        lines.append(load_shaft_line(loads_params(_sdof_text(damping, extra), path="f.toml"),
                                     "line"))
    expected = 0.1 * 8.0e3 / (2 * np.pi * 30.0)  # c = eta k / omega_ref
    for line in lines:
        assert line.section_specs[0].c == pytest.approx(expected, rel=1e-12)


def test_a_gear_meshed_to_the_clutch_member_is_counted_once(bp):
    """A driven line whose clutch member meshes directly with the gearwheel (no torque meter
    between: one DOF clutch+gearwheel) counted the gearwheel twice, unreferred in J_out and
    again in J_rear: J_driven = J1 + J2 + (J2 + J3)/9 instead of J1 + (J2 + J3)/9."""
    J1, J2, J3 = 3.0, 24.0, 5.0
    line = build_shaft_line({"clutch": J1, "gearwheel": J2, "load": J3},
                            [Section("shaft", "gearwheel", "load", 5e4)],
                            [Mesh("main", "clutch", "gearwheel", 3.0)], input="clutch",
                            name="driven")
    cp = _clutch_with(bp, line)
    assert cp.i == pytest.approx(3.0, rel=1e-12)
    assert cp.J_driven == pytest.approx(J1 + (J2 + J3) / 9.0, rel=1e-12)
    assert cp.J_driven == pytest.approx(float(np.sum(line.J)), rel=1e-12)


def test_paper_without_a_compare_rotor_exits_2(tmp_path, capsys):
    """A bench file without [compare] driving_rotor ran the whole band and then ended in a
    KeyError traceback in `clutchbench paper` (calibrate named the missing entry)."""
    bench = _bench_copy(tmp_path, bench_edit=('driving_rotor = "driving.engaging_rotor"', ""))
    assert main(["paper", "--params", str(bench), "--n", "3"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"clutchbench paper: error: {bench}: no [compare] driving_rotor: the ledger "
                   "needs the sections the paper's rotor numbers refer to"]


@pytest.mark.parametrize("name, edit, fragment", [
    ("bench.toml", ("D_t = { value = 60.0,", "D_t = { value = [60.0, 70.0],"),
     "parameter 'clutch.D_t' needs one number, not a list of 2"),
    ("bench.toml", ("m_in = { value = 6.0,", "m_in = { value = [6.0, 7.0],"),
     "parameter 'conditions.m_in' needs one number, not a list of 2"),
    ("bench-driven.toml", ("J = { value = 31377.86,", "J = { value = [31377.86, 1.0],"),
     "parameter 'driven.disks.clutch_driven.J' needs one number, not a list of 2"),
])
def test_a_list_where_one_number_is_needed_is_an_error(tmp_path, name, edit, fragment):
    """A list value (the format allows lists, e.g. a damping ratio per mode) for a clutch
    value, a condition or an inertia ended in a TypeError / ValueError traceback."""
    bench = _bench_copy(tmp_path, **{("bench_edit" if name == "bench.toml" else "driven_edit"):
                                     edit})
    with pytest.raises(InputError, match=re.escape(f"{tmp_path / name}: {fragment}")):
        load_bench_params(bench)


@pytest.mark.parametrize("damping, fragment", [
    ('model = "loss_factor"\nreference_mode = "one"', "reference_mode = 'one': give the number"),
    ('model = "loss_factor"\nreference_mode = 1.5', "reference_mode = 1.5: give the number"),
    ('model = "rayleigh"\nzeta = { value = 0.05, unit = "1", provenance = "assumed", '
     'reason = "test" }\nrayleigh_modes = [1]', "rayleigh_modes = [1]: give two"),
])
def test_bad_damping_mode_numbers_are_an_error_naming_the_file(damping, fragment):
    """reference_mode = "one" and rayleigh_modes = [1] were ValueError tracebacks, and
    reference_mode = 1.5 was taken as mode 1 without a word."""
    extra = 'eta = { value = 0.1, unit = "1", provenance = "assumed", reason = "test" }'
    ps = loads_params(_sdof_text(damping, extra), path="modes.toml")
    with pytest.raises(InputError, match=r"^modes\.toml: line\.damping\." + re.escape(fragment)):
        load_shaft_line(ps, "line")


@pytest.mark.parametrize("value, fragment", [
    ("5", "[shafting] driving = 5: give the shaft-line file's name"),
    ('"nope.toml"', "[shafting] driving = 'nope.toml': no such file"),
])
def test_a_bad_shaft_line_file_name_is_an_error_naming_the_bench_file(tmp_path, value,
                                                                      fragment):
    """[shafting] driving = 5 was a TypeError traceback; a missing file was reported by its bare
    name ('nope.toml: No such file or directory'), without the bench file that named it or the
    folder it was looked for in."""
    bench = _bench_copy(tmp_path, bench_edit=('driving = "bench-driving.toml"',
                                              f"driving = {value}"))
    with pytest.raises(InputError, match=re.escape(f"{bench}: {fragment}")):
        load_bench_params(bench)


def test_explicit_damping_without_any_dashpot_is_an_error(capsys):
    """--damping explicit on a line whose sections give no c (the bundled ones) ran undamped and
    printed 'damping explicit', since c defaults to 0; a line with a dashpot keeps it."""
    assert main(["modes", "--side", "driven", "--damping", "explicit"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "explicit damping: no section has a dashpot c > 0" in err[0]
    prov = 'provenance = "assumed", reason = "test"'
    text = _sdof_text('model = "explicit"', f'c = {{ value = 20.0, unit = "N*m*s/rad", {prov} }}')
    line = load_shaft_line(loads_params(text, path="c.toml"), "line")
    # one disk on a grounded spring and dashpot: zeta = c / (2 sqrt(k J))
    assert line.modes().damping_ratio[0] == pytest.approx(20.0 / (2 * np.sqrt(8e3 * 2.0)),
                                                          rel=1e-12)


def test_a_zero_ratchet_or_dashpot_travel_is_refused_on_loading(tmp_path):
    """L_p = 0 passed ClutchParams.check (which asked L_p, L_R >= 0) and the bench file loaded;
    the solver then refused it ('L_p and L_R must be > 0') without naming the file."""
    bench = _bench_copy(tmp_path, bench_edit=("L_p = { value = 0.69384,", "L_p = { value = 0.0,"))
    with pytest.raises(InputError, match=re.escape(f"{bench}: clutch parameter L_p must be > 0")):
        load_bench_params(bench)


def test_cli_shafting_reads_a_load_by_its_content(capsys):
    """--load with an MCAP recording was handed to the CSV reader: a _csv.Error traceback, exit
    1. The load is now read by ingest.read (format by content); this recording's clock jitters,
    so it is refused as a load with a non-uniform step, one line, exit 2."""
    mcap = bundled("bench", "paper-20", "run-000.mcap")
    assert main(["shafting", "--side", "driven", "--load", str(mcap)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{mcap}: time step is not uniform" in err[0], err


def test_a_meshing_solution_that_is_not_finite_is_never_returned(bp):
    """The fast solver returned NaN for t2 and the peak without a word when its steps were too
    coarse (it was the stiff dashpot, now fixed); it now raises instead of returning NaN."""
    cp = replace(bp.clutch, c=bp.clutch.c * 30)
    # one RK4 step over the dashpot's first 40 e-folds of decay: far past RK4's stability
    with pytest.raises(RuntimeError, match="trial 0 .* is not finite"):
        with np.errstate(all="ignore"):
            cl.solve_meshing(cp, 0.0, M_IN, M_T, n_decay=1, decay_step=1e3)


def test_calibrate_t2_max_nan_is_an_error(bp, capsys):
    """--t2-max nan ran the scan with the meshing-time constraint switched off (max(0, nan) is 0
    in the cost's wall term, so every candidate was 'feasible') and wrote 'nan' into the file's
    reproduce-with line."""
    assert main(["calibrate", "--z-p", "48", "--t2-max", "nan"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["clutchbench calibrate: error: --t2-max nan: the limit on the meshing time "
                   "must be > 0 s"]
    from toolkit.bench_calibration import calibrate_bench
    with pytest.raises(InputError, match="t2_max = nan s"):
        calibrate_bench(bp, [48], t2_max=float("nan"))


def test_cli_modes_fixing_every_dof_names_the_file(capsys):
    """modes --fixed on every DOF said only 'every DOF is fixed', naming neither the file nor
    the option."""
    driving = bundled("params", "bench-driving.toml")
    argv = ["modes", "--params", str(driving), "--fixed", "engaging_rotor", "--fixed",
            "inertia_disk", "--fixed", "clutch_driving"]
    assert main(argv) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        f"clutchbench modes: error: {driving}: --fixed engaging_rotor inertia_disk "
        "clutch_driving: every DOF is fixed"]


def test_bench_damping_override_without_zeta_for_a_model_that_needs_none(tmp_path):
    """[shafting.damping] model = "none" (or loss_factor) was refused with 'no parameter
    shafting.damping.zeta', a ratio those models do not take; modal without one still says so."""
    bench = _bench_copy(tmp_path, bench_edit=("[shafting]\n",
                                              '[shafting.damping]\nmodel = "none"\n\n[shafting]\n'))
    bp = load_bench_params(bench)
    assert bp.driving.damping.model == bp.driven.damping.model == "none"
    assert not np.any(bp.driven.C)
    bench.write_text(bench.read_text(encoding="utf-8").replace('model = "none"',
                                                               'model = "modal"'),
                     encoding="utf-8")
    with pytest.raises(InputError, match="needs a damping ratio zeta"):
        load_bench_params(bench)


def test_cli_shafting_takes_a_load_whose_times_are_rounded_in_print(tmp_path, capsys):
    """A 3 kHz load written with whole microseconds (steps of 333 and 334 us) was refused as
    'time step is not uniform ... resample the load'. The samples lie within 1 % of a step of a
    uniform grid, which is now the load's time; a jittery clock is still refused (the MCAP
    test above)."""
    import json

    dt = 1.0 / 3000.0
    t = dt * np.arange(900)
    torque = np.where(t < 5e-3, 230.0 * np.sin(np.pi * t / 5e-3), 0.0)
    load = tmp_path / "load_3khz.csv"
    load.write_text("time [s],torque [N*m]\n" + "".join(f"{a:.6f},{b:.6f}\n"
                                                         for a, b in zip(t, torque)))
    assert main(["shafting", "--side", "driven", "--load", str(load), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["dt"] == pytest.approx(dt, rel=1e-5)   # the last time is rounded to 1 us
    driven = load_shaft_line(bundled("params", "bench-driven.toml"), "driven")
    printed = np.round(torque, 6)
    ref = newmark(driven, -printed, dt)
    for i, row in enumerate(out["sections"]):
        assert row["peak"] == pytest.approx(ref.peak[0, i], rel=1e-5)


@pytest.mark.parametrize("w", [1e-9, 1e-6, 1e-4])
def test_a_small_relative_speed_at_contact_matches_the_reference_solver(bp, w):
    """At 0 < omega_r <~ 1e-4 rad/s the fast solver put t_p and t1 1.2e-4 s early (6e-4
    relative; t2 likewise), a jump away from its own omega_r = 0 result, while solve_ivp is
    continuous: dt/dxi rises from 0 to its limit inside the first RK4 step, which missed a sixth
    of it. That part is now integrated in closed form."""
    fast = cl.simulate_meshing(bp.clutch, w, M_IN, M_T)
    ref = cl.simulate_meshing(bp.clutch, w, M_IN, M_T, method="ivp")
    at_zero = cl.simulate_meshing(bp.clutch, 0.0, M_IN, M_T)
    assert fast.t1 == pytest.approx(ref.t1, rel=1e-9)
    assert fast.t_p == pytest.approx(ref.t_p, rel=1e-9)
    assert fast.t2 == pytest.approx(ref.t2, rel=1e-7)
    assert fast.peak == pytest.approx(ref.peak, rel=1e-9)
    if w <= 1e-6:  # the solution is continuous in omega_r
        assert fast.t1 == pytest.approx(at_zero.t1, rel=1e-5)


def test_a_conditionally_stable_newmark_past_its_limit_is_an_error():
    """beta = 0 (central difference) at omega dt = 2.1 ran and returned a response growing by
    orders of magnitude per period, as numbers; the limit omega dt < 1/sqrt(gamma/2 - beta) is
    now checked (2 for central difference, sqrt(12) for linear acceleration)."""
    J, k = 2.0, 8.0e4
    omega = np.sqrt(k / J)
    line = build_shaft_line({"a": J}, [Section("s", "a", "ground", k)], input="a")
    for beta, limit in ((0.0, 2.0), (1 / 6, np.sqrt(12.0))):
        with pytest.raises(InputError, match="stable only for omega dt <"):
            newmark(line, np.ones(50), 1.05 * limit / omega, beta=beta)
        with pytest.raises(InputError, match="stable only for omega dt <"):
            SectionPeaks(line, 1.05 * limit / omega, beta=beta)
        ok = newmark(line, np.ones(400), 0.95 * limit / omega, beta=beta, outputs=("theta",))
        # a unit step on a spring: the exact twist swings between 0 and 2/k, and a stable
        # scheme keeps that bound (its discrete rotation has modulus 1)
        assert np.abs(ok.theta).max() <= 2.0 / k * (1 + 1e-6)


def test_band_in_chunks_equals_one_batch(bp, monkeypatch):
    """band solved every omega_r point in one batch: ~0.3 MB per point on the bench, so the
    100,000 points `clutchbench band --n` allows needed ~30 GB. It now runs in chunks
    (engagement.BAND_CHUNK); a chunked band equals the one-batch band."""
    from toolkit import engagement

    whole = engagement.band(bp, n=7)
    monkeypatch.setattr(engagement, "BAND_CHUNK", 3)
    chunked = engagement.band(bp, n=7)
    np.testing.assert_allclose(chunked.spline_peak, whole.spline_peak, rtol=1e-12)
    np.testing.assert_allclose(chunked.t2, whole.t2, rtol=1e-12)
    for k, v in whole.amplitudes.items():
        np.testing.assert_allclose(chunked.amplitudes[k], v, rtol=1e-9)


def test_cli_modes_of_a_bench_set_take_its_lines_and_damping(tmp_path, capsys):
    """modes / shafting --params bench.toml said 'holds no side(s)' (the bench set names its two
    line files rather than holding them); they now take the set's line, with the set's
    [shafting.damping] override, and ask for --side."""
    import json

    override = ('[shafting.damping]\nmodel = "modal"\nzeta = { value = 0.1, unit = "1", '
                'provenance = "assumed", reason = "test" }\n\n[shafting]\n')
    bench = _bench_copy(tmp_path, bench_edit=("[shafting]\n", override))
    assert main(["modes", "--params", str(bench)]) == 2
    assert "choose one with --side" in capsys.readouterr().err
    assert main(["modes", "--params", str(bench), "--side", "driven", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    zeta = out["modes"]["damping_ratio"]
    assert zeta[0] is None and zeta[1:] == pytest.approx([0.1] * 4, rel=1e-9)
    assert main(["modes", "--params", str(tmp_path / "bench-driven.toml"), "--json"]) == 0
    alone = json.loads(capsys.readouterr().out)
    assert out["modes"]["frequencies_hz"] == pytest.approx(alone["modes"]["frequencies_hz"],
                                                           rel=1e-12)


def test_calibrate_out_into_another_folder_writes_a_set_that_loads(tmp_path, capsys):
    """calibrate --out elsewhere/bench.toml copied [shafting] driving = "bench-driving.toml",
    a name relative to the bench file, so the written set named files that were not beside it
    and could not be loaded ('no such file'). The names are now rewritten to resolve from the
    new folder."""
    src = tmp_path / "src"
    src.mkdir()
    bench = _bench_copy(src)
    out = tmp_path / "elsewhere" / "bench.toml"
    out.parent.mkdir()
    assert main(["calibrate", "--params", str(bench), "--z-p", "48", "--driven-rotor",
                 "driven.load_rotor", "--dt", "5e-4", "--dt-verify", "5e-4",
                 "--out", str(out)]) == 0, capsys.readouterr().err
    capsys.readouterr()
    written = load_bench_params(out)
    assert written.params.option("shafting.driving") == "../src/bench-driving.toml"
    original = load_bench_params(bench)
    np.testing.assert_allclose(written.driven.J, original.driven.J, rtol=1e-15)
    assert written.clutch.c == pytest.approx(original.clutch.c, rel=1e-5)


def test_explicit_damping_without_dashpots_is_refused_on_every_path(tmp_path):
    """The check that a line asked for explicit damping has a dashpot ran only in the shaft-
    line loader: a bench file's [shafting.damping] model = "explicit", and 'modes --params
    bench.toml --side driven --damping explicit', ran the bundled lines (no c) undamped while
    saying 'explicit'. It is now in ShaftLine.with_damping for lines read from a file; a line
    built in code may still be explicit without dashpots."""
    from toolkit.cli import main
    from toolkit.shafting import Damping

    bench = _bench_copy(tmp_path, bench_edit=("[shafting]\n", '[shafting.damping]\nmodel = '
                                              '"explicit"\n\n[shafting]\n'))
    with pytest.raises(InputError, match=r"explicit damping: no section has a dashpot"):
        load_bench_params(bench)
    assert main(["modes", "--params", str(bundled("params", "bench.toml")), "--side", "driven",
                 "--damping", "explicit"]) == 2
    line = load_bench_params(None).driven
    coded = replace(line, source={})  # as built in code: no file behind it
    assert coded.with_damping(Damping(model="explicit")).damping.model == "explicit"


def test_pure_mass_or_stiffness_proportional_rayleigh_ratios_are_taken():
    """zeta_2 / zeta_1 = w_2 / w_1 is stiffness-proportional damping (alpha = 0), its inverse
    mass-proportional (beta = 0); the solve gives the zero coefficient as +-1e-17 of rounding,
    and the 'alpha < 0 or beta < 0' check refused 38 of 100 such valid pairs as negative
    damping. Both modes get the ratios asked for."""
    from toolkit.shafting import Damping

    line = load_bench_params(None).driven
    om = line.modes().omega[1:]
    for a in np.linspace(0.01, 0.1, 50):
        for z in ([a, a * om[1] / om[0]], [a, a * om[0] / om[1]]):
            r = line.with_damping(Damping(model="rayleigh", zeta=z, rayleigh_modes=(1, 2)))
            np.testing.assert_allclose(r.modes().damping_ratio[1:3], z, rtol=1e-9)
    with pytest.raises(InputError, match="negative one is negative damping"):
        line.with_damping(Damping(model="rayleigh", zeta=[0.05, 0.2], rayleigh_modes=(1, 2)))


def test_a_bench_damping_override_takes_the_keys_of_a_line_damping_table(tmp_path):
    """The bench file's [shafting.damping] was read by a cut-down copy of the shaft line's
    [damping] reader: a Rayleigh override could not choose its modes (rayleigh_modes, refused
    as an unknown key) and a loss-factor one not its reference. One reader now serves both."""
    override = ('[shafting.damping]\nmodel = "rayleigh"\nrayleigh_modes = [2, 1]\n'
                'zeta = { value = 0.05, unit = "1", provenance = "assumed", reason = "test" }\n'
                '\n[shafting]\n')
    bp = load_bench_params(_bench_copy(tmp_path, bench_edit=("[shafting]\n", override)))
    for line in (bp.driving, bp.driven):
        assert line.damping.model == "rayleigh" and line.damping.rayleigh_modes == (2, 1)
        zeta = line.modes().damping_ratio
        np.testing.assert_allclose(zeta[[1, 2]], 0.05, rtol=1e-9)  # at the two modes named
    bad = '[shafting.damping]\nmodel = "rayleigh"\nrayleigh_modes = [1]\n\n[shafting]\n'
    with pytest.raises(InputError, match=r"rayleigh_modes = \[1\]: give two"):
        load_bench_params(_bench_copy(tmp_path, bench_edit=("[shafting]\n", bad)))
