"""Shaft lines: the bench's tables, the referral rule, modes against independent eigen-solutions,
damping models, gear referral against a hand-referred twin (the CLI: test_cli_shafting.py)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from toolkit.errors import InputError
from toolkit.newmark import newmark
from toolkit.params import load_params, loads_params
from toolkit.resources import bundled
from toolkit.shafting import (Damping, Mesh, Section, build_shaft_line, load_shaft_line,
                              modal_analysis)

DRIVING = bundled("params", "bench-driving.toml")
DRIVEN = bundled("params", "bench-driven.toml")


def half_sine(t, amp, tau):
    return np.where(t <= tau, amp * np.sin(np.pi * np.clip(t / tau, 0, 1)), 0.0)


# ---- the bundled lines -----------------------------------------------------------------------

def test_driving_line_from_table_1(driving):
    assert driving.dof_names == ("engaging_rotor", "inertia_disk", "clutch_driving")
    assert driving.sections == ("engaging_rotor", "clutch_shaft")
    assert driving.input_dof == 2 and driving.reference_shaft == "clutch_driving"
    # kg*cm^2 -> kg*m^2 (1e-4), kN*m/rad -> N*m/rad (1e3), Table 1
    np.testing.assert_allclose(driving.J, [1.582506, 2.307854, 0.9954], rtol=1e-12)
    np.testing.assert_allclose(driving.K, [[78200, -78200, 0], [-78200, 78200 + 326290, -326290],
                                           [0, -326290, 326290]], rtol=1e-12)
    assert np.allclose(driving.K @ np.ones(3), 0) and np.allclose(driving.C @ np.ones(3), 0)


def test_driven_line_from_table_2_with_ratio_squared_referral(driven):
    assert driven.dof_names == ("clutch_driven", "pinion+gearwheel+pinion_b1", "load_rotor",
                                "inertia_disk_b1", "working_rotor")
    assert driven.sections == ("torque_meter", "load_rotor", "working_rotor", "branch_shaft")
    assert driven.input_dof == 0 and driven.input_ratio == 1.0
    ratios = {d.name: d.speed_ratio for d in driven.disks}
    assert ratios["gearwheel"] == pytest.approx(1 / 3) and ratios["load_rotor"] == pytest.approx(1 / 3)
    assert ratios["pinion"] == ratios["pinion_b1"] == ratios["working_rotor"] == 1.0
    i2 = 9.0
    J = [3.137786, 0.8616855 + 24.57497 / i2 + 0.621873, 5.544619 / i2, 2.669727, 1.582506]
    np.testing.assert_allclose(driven.J, J, rtol=1e-12)
    k_tm, k_load, k_work, k_branch = 46450.0, 49350.0 / i2, 78200.0, 71790.0
    K = np.array([[k_tm, -k_tm, 0, 0, 0],
                  [-k_tm, k_tm + k_load + k_branch, -k_load, -k_branch, 0],
                  [0, -k_load, k_load, 0, 0],
                  [0, -k_branch, 0, k_branch + k_work, -k_work],
                  [0, 0, 0, -k_work, k_work]])
    np.testing.assert_allclose(driven.K, K, rtol=1e-12)


def test_every_bundled_value_traced(driving, driven):
    for path in (DRIVING, DRIVEN):
        ps = load_params(path)
        for key in ps:
            p = ps.get(key)
            assert p.provenance in ("paper", "assumed")
            assert "Table" in p.source, key


def test_free_free_frequencies_match_the_notes(driving, driven):
    # notes/model.md (independent prototype, consistent ratio-squared referral), 0.1 Hz rounding
    np.testing.assert_allclose(driving.modes().frequencies_hz, [0, 42.5, 110.4], atol=0.05)
    np.testing.assert_allclose(driven.modes().frequencies_hz, [0, 15.2, 19.3, 31.7, 49.1],
                               atol=0.05)


# ---- modal analysis against independent solutions ---------------------------------------------

@pytest.mark.parametrize("which", ["driving", "driven"])
def test_modes_against_numpy_eig_of_Minv_K(which, driving, driven):
    line = driving if which == "driving" else driven
    m = line.modes()
    lam = np.sort(np.linalg.eigvals(np.diag(1 / line.J) @ line.K).real)
    lam[np.abs(lam) < 1e-6 * lam.max()] = 0
    np.testing.assert_allclose(m.omega, np.sqrt(lam), rtol=1e-9, atol=1e-6)
    # mass-normalised, K-orthogonal, eigen-residual small
    P = m.shapes
    np.testing.assert_allclose(P.T @ line.M @ P, np.eye(line.ndof), atol=1e-12)
    np.testing.assert_allclose(P.T @ line.K @ P, np.diag(m.omega**2), atol=1e-6 * m.omega.max()**2)
    # rigid-body mode: uniform rotation
    assert np.allclose(P[:, 0] / P[0, 0], 1.0)


def test_driving_free_free_closed_form(driving):
    # free-free 3-DOF chain J1 -k1- J2 -k2- J3: the elastic omega**2 are the roots of
    # w**4 - (k1 (1/J1 + 1/J2) + k2 (1/J2 + 1/J3)) w**2 + k1 k2 (J1 + J2 + J3)/(J1 J2 J3) = 0
    J1, J2, J3 = 1.582506, 2.307854, 0.9954      # Table 1, kg*cm^2 -> kg*m^2
    k1, k2 = 78200.0, 326290.0                   # Table 1, kN*m/rad -> N*m/rad
    b = k1 * (1 / J1 + 1 / J2) + k2 * (1 / J2 + 1 / J3)
    c = k1 * k2 * (J1 + J2 + J3) / (J1 * J2 * J3)
    w2 = np.array([(b - math.sqrt(b * b - 4 * c)) / 2, (b + math.sqrt(b * b - 4 * c)) / 2])
    np.testing.assert_allclose(driving.modes().omega[1:], np.sqrt(w2), rtol=1e-10)
    np.testing.assert_allclose(np.sqrt(w2) / (2 * math.pi), [42.5, 110.4], atol=0.05)


def test_driven_modes_against_the_characteristic_polynomial(driven):
    # an independent route: p(lam) = det(K - lam M) is a polynomial of degree ndof; sample it at
    # ndof + 1 points (LU determinants), interpolate exactly, take its roots
    n = driven.ndof
    scale = np.trace(np.diag(1 / driven.J) @ driven.K)
    u = np.linspace(0.0, 1.0, n + 1)
    p = [np.linalg.det(driven.K - ui * scale * driven.M) for ui in u]
    coeffs = np.linalg.solve(np.vander(u), p)
    lam = np.sort(np.roots(coeffs).real) * scale
    lam[np.abs(lam) < 1e-8 * lam.max()] = 0.0
    np.testing.assert_allclose(driven.modes().omega, np.sqrt(lam), rtol=1e-6, atol=1e-4)


def test_two_dof_closed_forms():
    J1, J2, k = 1.5, 0.5, 2.0e4
    line = build_shaft_line({"a": J1, "b": J2}, [Section("s", "a", "b", k)], input="a")
    m = line.modes()
    assert m.omega[0] == 0.0
    assert m.omega[1] == pytest.approx(math.sqrt(k * (1 / J1 + 1 / J2)), rel=1e-12)
    # mode shape: J1 phi_a = -J2 phi_b
    assert m.shapes[0, 1] * J1 == pytest.approx(-m.shapes[1, 1] * J2, rel=1e-12)
    # with b fixed: a single oscillator
    fixed = line.modes(fixed=["b"])
    assert fixed.fixed == ("b",) and fixed.dof_names == ("a",)
    assert fixed.omega[0] == pytest.approx(math.sqrt(k / J1), rel=1e-12)


def test_fixed_boundary_against_grounded_line(driven):
    # fixing the load rotor equals a line whose load-rotor section is grounded
    fixed = driven.modes(fixed=["load_rotor"])
    specs = [s for s in driven.section_specs]
    disks = {d.name: d.J for d in driven.disks if d.name != "load_rotor"}
    secs = [Section(s.name, s.a, "ground" if s.b == "load_rotor" else s.b, s.k) for s in specs]
    meshes = list(driven.meshes)
    grounded = build_shaft_line(disks, secs, meshes, input="clutch_driven")
    np.testing.assert_allclose(fixed.frequencies_hz, grounded.modes().frequencies_hz, rtol=1e-10)
    assert fixed.frequencies_hz[0] > 1.0  # no rigid-body mode left


# ---- damping models --------------------------------------------------------------------------

def test_modal_damping_ratio_on_every_elastic_mode(driven):
    m = driven.modes()
    np.testing.assert_allclose(m.damping_ratio[1:], 0.064, rtol=1e-10)
    assert np.allclose(driven.C @ np.ones(driven.ndof), 0, atol=1e-9)   # rigid mode undamped
    # exact: complex eigenvalues of the damped state space have zeta = 0.064 (classical damping)
    n = driven.ndof
    Mi = np.diag(1 / driven.J)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ driven.K, -Mi @ driven.C]])
    s = np.linalg.eigvals(A)
    # the rigid mode is a double zero eigenvalue (a Jordan block): rounding splits it by
    # ~sqrt(eps) x the scale, 2.5e-6j with one BLAS build, so it is told by its size, not by
    # the sign of its imaginary part
    s = s[(s.imag > 0) & (np.abs(s) > 1e-3 * m.omega[1])]
    np.testing.assert_allclose(-s.real / np.abs(s), 0.064, rtol=1e-8)
    np.testing.assert_allclose(np.sort(np.abs(s)), m.omega[1:], rtol=1e-8)


def test_loss_factor_damping(driven):
    lf = driven.with_damping(Damping("loss_factor"))
    w1 = driven.modes().omega[1]
    for spec in lf.section_specs:
        assert spec.c == pytest.approx(0.064 * spec.k / w1, rel=1e-12)
    # referred: c * n^2 on the load-rotor section (n = 1/3)
    i = lf.sections.index("load_rotor")
    assert lf.C[2, 2] == pytest.approx(lf.section_specs[i].c / 9, rel=1e-12)
    z = lf.modes().damping_ratio
    assert z[1] == pytest.approx(0.032, rel=0.02)   # eta/2 at the reference mode (weak coupling)
    assert np.all(np.diff(z[1:]) > 0)               # stiffness-like: grows with frequency
    at = driven.with_damping(Damping("loss_factor", omega_ref=2 * math.pi * 30))
    assert at.section_specs[0].c == pytest.approx(0.064 * 46450 / (2 * math.pi * 30))


def test_rayleigh_damping_hits_two_modes(driven):
    r = driven.with_damping(Damping("rayleigh", zeta=0.064, rayleigh_modes=(1, 3)))
    z = r.modes().damping_ratio
    assert z[1] == pytest.approx(0.064, rel=1e-9) and z[3] == pytest.approx(0.064, rel=1e-9)
    assert z[2] < 0.064 and z[4] > 0.064
    assert np.allclose(r.C @ np.ones(r.ndof), 0, atol=1e-9)  # mass term kept off the rigid mode


def test_damping_model_errors(driven):
    with pytest.raises(InputError, match="not one of"):
        Damping("viscous")
    with pytest.raises(InputError, match="zeta"):
        Damping("modal")
    with pytest.raises(InputError, match="ratios for 4"):
        driven.with_damping(Damping("modal", zeta=[0.1, 0.2]))
    with pytest.raises(InputError, match="modes"):
        driven.with_damping(Damping("rayleigh", zeta=0.05, rayleigh_modes=(1, 9)))
    per_mode = driven.with_damping(Damping("modal", zeta=[0.01, 0.02, 0.03, 0.04]))
    np.testing.assert_allclose(per_mode.modes().damping_ratio[1:], [0.01, 0.02, 0.03, 0.04])


# ---- gear referral ---------------------------------------------------------------------------

def _hand_referred_twin(driven):
    """The driven side written out by hand on the pinion shaft: no meshes, J/9 and k/9 on the
    gearwheel shaft, the three gearbox inertias lumped."""
    i2 = 9.0
    disks = {"clutch_driven": 3.137786, "gearbox": 0.8616855 + 24.57497 / i2 + 0.621873,
             "load_rotor": 5.544619 / i2, "inertia_disk_b1": 2.669727, "working_rotor": 1.582506}
    secs = [Section("torque_meter", "clutch_driven", "gearbox", 46450.0),
            Section("load_rotor", "gearbox", "load_rotor", 49350.0 / i2),
            Section("working_rotor", "working_rotor", "inertia_disk_b1", 78200.0),
            Section("branch_shaft", "inertia_disk_b1", "gearbox", 71790.0)]
    return build_shaft_line(disks, secs, input="clutch_driven", damping=driven.damping,
                            name="twin")


def test_geared_model_equals_hand_referred_twin(driven):
    twin = _hand_referred_twin(driven)
    np.testing.assert_allclose(driven.J, twin.J, rtol=1e-12)
    np.testing.assert_allclose(driven.K, twin.K, rtol=1e-12)
    np.testing.assert_allclose(driven.C, twin.C, rtol=1e-9, atol=1e-9 * np.abs(twin.C).max())
    t = 1e-4 * np.arange(3000)
    f = -half_sine(t, 230.04, 5e-3)
    geared = newmark(driven, f, 1e-4)
    hand = newmark(twin, f, 1e-4)
    np.testing.assert_allclose(geared.theta, hand.theta, rtol=1e-9,
                               atol=1e-9 * np.abs(hand.theta).max())
    # physical torque on the gearwheel shaft = referred torque x 3 (power: T w conserved)
    scale = np.array([1.0, 3.0, 1.0, 1.0])
    np.testing.assert_allclose(geared.section_torque, hand.section_torque * scale, rtol=1e-9,
                               atol=1e-9 * np.abs(hand.section_torque).max())


def test_reference_shaft_choice_changes_nothing_physical(driven):
    text = DRIVEN.read_text(encoding="utf-8").replace('reference = "clutch_driven"',
                                                      'reference = "gearwheel"')
    on_gearwheel = load_shaft_line(loads_params(text, path="on_gearwheel.toml"), "driven")
    assert on_gearwheel.input_ratio == pytest.approx(3.0)
    np.testing.assert_allclose(on_gearwheel.J, driven.J * 9, rtol=1e-12)
    np.testing.assert_allclose(on_gearwheel.modes().frequencies_hz, driven.modes().frequencies_hz,
                               rtol=1e-10, atol=1e-9)
    t = 1e-4 * np.arange(2000)
    f = -half_sine(t, 230.04, 4e-3)  # physical torque on the clutch member
    a, b = newmark(driven, f, 1e-4), newmark(on_gearwheel, f, 1e-4)
    np.testing.assert_allclose(a.section_torque, b.section_torque, rtol=1e-9,
                               atol=1e-9 * np.abs(a.section_torque).max())
    pa, pb = driven.physical_angles(a.theta[0]), on_gearwheel.physical_angles(b.theta[0])
    for name in pa:
        np.testing.assert_allclose(pa[name], pb[name], rtol=1e-9, atol=1e-12)


def test_mesh_kinematics_and_power(driven):
    t = 1e-4 * np.arange(1500)
    res = newmark(driven, -half_sine(t, 230.04, 4e-3), 1e-4)
    ang = driven.physical_angles(res.theta[0])
    np.testing.assert_allclose(ang["gearwheel"], ang["pinion"] / 3, rtol=1e-12)
    np.testing.assert_allclose(ang["pinion_b1"], ang["pinion"], rtol=1e-12)
    # torque x speed of the load-rotor section is the same in physical and referred terms
    i = driven.sections.index("load_rotor")
    T_phys = res.section_torque[0, :, i]
    w_phys = res.omega[0, :, 2] / 3
    referred_T = driven.K[2, 2] * (res.theta[0, :, 1] - res.theta[0, :, 2])
    np.testing.assert_allclose(T_phys * w_phys, referred_T * res.omega[0, :, 2], rtol=1e-9,
                               atol=1e-9 * np.abs(referred_T * res.omega[0, :, 2]).max())


# ---- assembly errors -------------------------------------------------------------------------

@pytest.mark.parametrize("sections, meshes, fragment", [
    ([Section("s", "b", "c", 1.0), Section("t", "a", "c", 1.0)], [Mesh("m", "a", "b", 2.0)],
     "inconsistent speed ratios"),
    ([Section("s", "a", "b", 1.0)], [Mesh("m", "a", "b", 2.0)], "inconsistent speed ratios"),
    ([Section("s", "a", "b", 1.0), Section("t", "b", "c", 1.0)], [Mesh("m", "a", "b", 1.0)],
     "rigidly together"),
    ([Section("s", "a", "x", 1.0)], [], "unknown disk"),
    ([Section("s", "a", "b", 1.0)], [], "not connected"),
    ([Section("s", "a", "b", -1.0)], [], "k > 0"),
    ([], [Mesh("m", "a", "b", 2.0), Mesh("n", "b", "c", 2.0), Mesh("o", "a", "c", 2.0)],
     "inconsistent"),
    ([], [Mesh("m", "a", "b", -3.0)], "ratio must be > 0"),
])
def test_assembly_errors(sections, meshes, fragment):
    with pytest.raises(InputError, match=fragment):
        build_shaft_line({"a": 1.0, "b": 1.0, "c": 1.0}, sections, meshes, input="a")


def test_file_errors_and_locations(tmp_path):
    text = DRIVING.read_text(encoding="utf-8")
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('from = "engaging_rotor"\n', ""), encoding="utf-8")
    with pytest.raises(InputError, match="needs from"):
        load_shaft_line(bad, "driving")
    with pytest.raises(InputError, match="no shaft line for side 'driven'"):
        load_shaft_line(DRIVING, "driven")
    # a combined file with [shafting.driving...] tables
    nested = tmp_path / "bench.toml"
    nested.write_text(text.replace("[driving", "[shafting.driving"), encoding="utf-8")
    line = load_shaft_line(nested, "driving")
    np.testing.assert_allclose(line.K, load_shaft_line(DRIVING, "driving").K)
    assert line.source["prefix"] == "shafting.driving."


def test_modal_analysis_function_and_dicts(driven):
    m = modal_analysis(driven.J, driven.K, driven.C, driven.dof_names)
    d = m.to_dict()
    assert len(d["shapes_max_one"]) == driven.ndof
    assert max(abs(v) for v in d["shapes_max_one"][2]) == pytest.approx(1.0)
    json.dumps(driven.to_dict())
    assert list(m.to_frame().columns[:2]) == ["frequency_hz", "damping_ratio"]
