"""Verification of the SSS-clutch meshing model (toolkit.clutch, Eq. (1)-(19)).

Every expected number comes from a second formulation (solve_ivp on the plain 4x4 of Eq. (15)),
from a closed form, or from the paper's reported numbers (data/paper/reported.toml); none is
typed in from a run of the code under test.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from toolkit import clutch as cl
from toolkit.calibrate import reported
from toolkit.engagement import clutch_from_lines
from toolkit.errors import InputError

M_IN, M_T = 6.0, 12.0


@pytest.fixture(scope="module")
def cp(bp):
    return bp.clutch


@pytest.fixture(scope="module")
def wmax(cp):
    return float(cl.omega_r_max(M_IN, cp.J_in, cp.b, cp.z_p))


@pytest.fixture(scope="module")
def runs(cp, wmax):
    """Fast (position-domain RK4) and reference (solve_ivp, rtol 1e-10) runs at both ends."""
    out = {}
    for name, w in (("zero", 0.0), ("max", wmax)):
        out[name] = (cl.simulate_meshing(cp, w, M_IN, M_T),
                     cl.simulate_meshing(cp, w, M_IN, M_T, method="ivp"))
    return out


# -- the ODE against an independent solver --------------------------------------------------------
@pytest.mark.parametrize("end", ["zero", "max"])
def test_fast_solver_matches_solve_ivp(runs, end):
    fast, ref = runs[end]
    assert fast.peak == pytest.approx(ref.peak, rel=1e-9)
    assert fast.t1 == pytest.approx(ref.t1, rel=1e-9)
    assert fast.t_p == pytest.approx(ref.t_p, rel=1e-9)
    assert fast.t2 == pytest.approx(ref.t2, rel=1e-7)
    assert fast.lockup_impulse == pytest.approx(ref.lockup_impulse, rel=1e-5)
    tt = np.linspace(0.0, fast.t2 + 0.2, 2001)
    a, b = fast.evaluate(tt), ref.evaluate(tt)
    assert np.max(np.abs(a["T_s"] - b["T_s"])) <= 1e-6 * ref.peak
    for k in ("omega_in", "omega_s"):
        assert np.max(np.abs(a[k] - b[k])) <= 1e-6
    assert np.max(np.abs(a["x_s"] - b["x_s"])) <= 1e-9  # m


def test_bundled_spline_peaks_reproduce_the_paper(runs):
    rep = reported()
    for end, key in (("zero", "model.spline_peak_omega_r_zero"),
                     ("max", "model.spline_peak_omega_r_max")):
        paper = rep[key]["value"]
        for run in runs[end]:
            assert run.peak == pytest.approx(paper, rel=5e-3), (end, run.method)


# -- Eq. (4)-(5), (13): the axial equation holds along the integrated path -----------------------
def test_axial_identity_along_a_solution(cp, runs):
    """A4·(dω_in/dt - dω_s/dt) from the 4x4 solve equals m_s·dv_s/dt of the integrated x_s."""
    ref = runs["zero"][1]
    p = cp.take(0)
    r = p.D_t / (2 * math.tan(p.beta))
    checked = 0
    for ta, tb in ((0.02, ref.t_p), (ref.t_p, ref.t1), (ref.t1, ref.t2)):
        h = 2e-6
        t = np.linspace(ta + 20 * h, tb - 20 * h, 60)
        x = [ref.evaluate(t + k * h)["x_s"] for k in (-2, -1, 0, 1, 2)]
        # 5-point second derivative of x_s (m/s²) and first derivative (m/s)
        acc = (-x[0] + 16 * x[1] - 30 * x[2] + 16 * x[3] - x[4]) / (12 * h * h)
        vel = (x[0] - 8 * x[1] + 8 * x[3] - x[4]) / (12 * h)
        st = ref.evaluate(t)
        gear = t >= ref.t_p
        dash = t >= ref.t1
        lhs = np.empty_like(t)
        for j in range(t.size):
            M = cl.eq15_matrix(p, gear[j])[0]
            rel = st["omega_in"][j] - st["omega_s"][j]
            F_R = p.c * r ** 2 * rel ** 2 if dash[j] else 0.0
            c1 = cl.load_c1(p, st["omega_s"][j], M_T)
            z = np.linalg.solve(M, [M_IN, 0.0, F_R, c1])
            lhs[j] = p.A4 * (z[2] - z[3])
        scale = np.max(np.abs(lhs))
        assert np.max(np.abs(lhs - p.m_s * acc)) <= 1e-4 * scale
        # Eq. (5)/(13): dx_s/dt = r·(ω_in - ω_s)
        assert np.max(np.abs(vel - r * (st["omega_in"] - st["omega_s"]))) <= 1e-7
        checked += 1
    assert checked == 3


def test_phase_positions_are_hit_exactly(cp, runs):
    fast, _ = runs["zero"]
    at = fast.evaluate(np.array([fast.t_p, fast.t1, fast.t2]))["x_s"]
    p = cp.take(0)
    assert at == pytest.approx([p.L_p, p.L_R, p.L], abs=1e-12)
    # the spline torque jumps at t1: the node grid holds both sides of the jump at one time
    k = int(np.argmax(fast.T_s))
    assert fast.t[k] == pytest.approx(fast.t1, abs=1e-15)
    before = fast.T_s[k - 1]
    assert fast.t[k - 1] == pytest.approx(fast.t1, abs=1e-15)
    assert fast.peak > 3 * before


def test_peak_off_a_1khz_grid_under_reads(runs):
    """The exact peak is the t1+ value; a 1 kHz sampling of the same T_s(t) misses it."""
    for end in ("zero", "max"):
        fast, ref = runs[end]
        assert fast.peak == pytest.approx(float(ref.torque(np.array([ref.t1]))[0]), rel=1e-9)
        grid_peaks = []
        for offset in np.linspace(0.0, 1e-3, 10, endpoint=False):
            t = offset + 1e-3 * np.arange(int((fast.t2 + 0.1) / 1e-3))
            grid_peaks.append(float(np.max(fast.torque(t))))
        grid_peaks = np.array(grid_peaks)
        assert np.all(grid_peaks <= fast.peak * (1 + 1e-12))
        assert np.min(grid_peaks) < 0.95 * fast.peak, (end, grid_peaks / fast.peak)


# -- Eq. (18)-(19) --------------------------------------------------------------------------------
def test_omega_r_max_is_eq19_and_a_free_relative_rotation(cp):
    J_in, b, z = cp.J_in, cp.b, cp.z_p
    closed = math.sqrt(4 * math.pi * M_IN / (b * z * J_in))
    assert float(cl.omega_r_max(M_IN, J_in, b, z)) == pytest.approx(closed, rel=1e-14)
    phi = float(cl.phi_r_max(b, z))
    assert phi == pytest.approx(2 * math.pi / (b * z), rel=1e-14)
    # the driving end accelerated by M_in through the free angle φ_rmax (Eq. (18)) reaches ω_rmax
    ev = lambda _t, y: y[1] - phi  # noqa: E731
    ev.terminal = True
    sol = solve_ivp(lambda _t, y: [M_IN / J_in, y[0]], (0, 100), [0.0, 0.0], events=ev,
                    rtol=1e-12, atol=1e-14)
    assert sol.y_events[0][0][0] == pytest.approx(closed, rel=1e-9)
    assert float(cl.omega_r_from_phi(phi, M_IN, J_in)) == pytest.approx(closed, rel=1e-14)


# -- the options do what they say ---------------------------------------------------------------------
def test_referral_i_equals_i2_with_the_difference_added_to_j_out(cp):
    lit = replace(cp, referral="i")
    p = cp.take(0)
    J_tilde = p.i ** 2 * p.J_front + p.J_rear  # Eq. (9)
    assert cp.J_driven == pytest.approx(p.J_out + J_tilde / p.i ** 2, rel=1e-14)
    assert lit.J_driven == pytest.approx(p.J_out + J_tilde / p.i, rel=1e-14)
    twin = replace(cp, J_out=p.J_out + J_tilde * (1 / p.i - 1 / p.i ** 2))
    a = cl.solve_meshing(lit, 0.0, M_IN, M_T)
    b = cl.solve_meshing(twin, 0.0, M_IN, M_T)
    assert a.peak[0] == pytest.approx(b.peak[0], rel=1e-12)
    assert a.t2[0] == pytest.approx(b.t2[0], rel=1e-12)
    c = cl.solve_meshing(cp, 0.0, M_IN, M_T)
    assert abs(a.t2[0] / c.t2[0] - 1) > 1e-3  # and it is a different model


def test_spline_torque_with_friction_is_A1_times_the_pressure_moment(cp):
    a = cl.solve_meshing(cp, 0.0, M_IN, M_T)
    b = cl.solve_meshing(replace(cp, spline_torque="M_hr+M_fr"), 0.0, M_IN, M_T)
    np.testing.assert_allclose(b.omega_s, a.omega_s, rtol=1e-13)
    np.testing.assert_allclose(b.node_torque(), cp.A1 * a.node_torque(), rtol=1e-12)
    assert cp.A1 == pytest.approx(1 + math.tan(cp.beta) * cp.f_h / math.cos(cp.alpha1))


@pytest.mark.parametrize("law", ["propeller", "constant"])
def test_load_law_sets_the_locked_acceleration(cp, law):
    """Locked clutch: Eq. (15) rows 1, 2, 4 give dω/dt = (M_in - C1)/(J_in + J_s + J_driven)."""
    c = replace(cp, load_law=law)
    mb = cl.solve_meshing(c, 0.0, M_IN, M_T, tail=0.3)
    lock = mb.seg == 3
    w = mb.omega_s[0, lock]
    c1 = M_T * ((w / cp.omega_0) ** 2 - 1) if law == "propeller" else np.zeros_like(w)
    expect = (M_IN - c1) / (cp.J_in + cp.J_s + cp.J_driven)
    np.testing.assert_allclose(mb.dwsdt[0, lock], expect, rtol=1e-12)
    np.testing.assert_allclose(cl.load_c1(c, w, M_T), c1, rtol=1e-14, atol=1e-14)
    if law == "constant":
        # constant load: the driven line's final speed rise is exactly linear in time
        t = mb.t[0, lock]
        slope = np.polyfit(t, w, 1)[0]
        assert slope == pytest.approx(M_IN / (cp.J_in + cp.J_s + cp.J_driven), rel=1e-10)


def test_lockup_rigid_conserves_momentum_and_pulse_carries_the_impulse(cp):
    a = cl.simulate_meshing(cp, 0.0, M_IN, M_T)
    st = a.evaluate(np.array([a.t2 - 1e-12]))
    J_drv = cp.J_s + cp.J_driven
    w_in, w_s = float(st["omega_in"][0]), float(st["omega_s"][0])
    w_lock = (cp.J_in * w_in + J_drv * w_s) / (cp.J_in + J_drv)
    assert a.omega_rel_lockup == pytest.approx(w_in - w_s, rel=1e-6)
    assert a.lockup_impulse == pytest.approx(J_drv * (w_lock - w_s), rel=1e-6)
    after = a.evaluate(np.array([a.t2]))
    assert float(after["omega_s"][0]) == pytest.approx(w_lock, rel=1e-12)
    tau = 2e-3
    pul = cl.simulate_meshing(replace(cp, lockup="pulse", lockup_duration=tau), 0.0, M_IN, M_T)
    t = np.linspace(a.t2 - 5e-3, a.t2 + 5e-3, 200001)
    extra = pul.torque(t) - a.torque(t)
    area = float(np.sum(extra) * (t[1] - t[0]))
    assert area == pytest.approx(a.lockup_impulse, rel=1e-3)
    assert np.max(extra) == pytest.approx(a.lockup_impulse / tau, rel=1e-9)
    assert min(abs(j - (a.t2 + tau)) for j in pul.jumps) < 1e-12


def test_j_in_readings(bp):
    values = {k: getattr(bp.clutch, k) for k in ("D_t", "beta", "alpha1", "f_h", "D_p",
                                                  "alpha2", "f_p", "D_g", "alpha3", "f_g",
                                                  "m_s", "J_s", "L_p", "L_R", "L", "c", "b",
                                                  "z_p")}
    chain = clutch_from_lines(values, bp.driving, bp.driven, omega_0=1.0, j_in="chain")
    member = clutch_from_lines(values, bp.driving, bp.driven, omega_0=1.0, j_in="member")
    # Table 1 (kg·cm²): 15825.06 + 23078.54 + 9954, and the driving part of the clutch alone
    assert chain.J_in == pytest.approx((15825.06 + 23078.54 + 9954) * 1e-4, rel=1e-12)
    assert member.J_in == pytest.approx(9954e-4, rel=1e-12)


def test_bad_options_and_parameters_are_errors(cp):
    with pytest.raises(InputError, match="referral"):
        replace(cp, referral="1/i")
    with pytest.raises(InputError, match="self-locks"):
        replace(cp, f_g=5.0).check()
    with pytest.raises(InputError, match="omega_r"):
        cl.solve_meshing(cp, -1.0, M_IN, M_T)


@pytest.mark.parametrize("name, deg", [("beta", 95.0), ("beta", 0.0), ("beta", -30.0),
                                       ("alpha1", -5.0), ("alpha2", 90.0), ("alpha3", 120.0)])
def test_an_angle_outside_its_quadrant_is_a_geometry_error(cp, name, deg):
    """A helix angle of 95 deg (or a pressure angle of 120 deg) flips the sign of tan / cos in
    Eq. (3)-(11): it used to be reported as friction self-locking; now it is named as the angle
    it is. In range, the bench set passes; a batch with one bad trial names that trial's angle."""
    cp.check()
    with pytest.raises(InputError, match=rf"{name} = {deg:g} deg: an angle in [\[(]0, 90\) deg"):
        replace(cp, **{name: np.radians(deg)}).check()
    batch = replace(cp, **{name: np.radians([10.0, deg, 20.0])})
    with pytest.raises(InputError, match=rf"{name} = {deg:g} deg"):
        batch.check()
