"""The engagement (clutch on both shaft lines), the band and the Monte Carlo.

The bundled bench set's clutch values are being calibrated, so no test here types in an
amplitude of the current set: every expected number is re-derived (from a second formulation,
from another call of the toolkit at the same inputs, or from a closed form) with a stated
tolerance.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from toolkit import engagement as eng
from toolkit.clutch import solve_meshing
from toolkit.errors import InputError
from toolkit.newmark import NewmarkSolver
from toolkit.params import load_params
from toolkit.resources import bundled

#: A trial of a batch against the same trial simulated alone: same Newmark recurrence and the
#: same window [0, t2 + tail], but the clutch's RK4 step count in a batch is set by its stiffest
#: trial (toolkit.clutch.solve_meshing), so a batched trial can be integrated on a finer grid:
#: the two differ at the RK4 truncation level (~1e-8 seen), far below any physical tolerance.
SAME = 1e-6


@pytest.fixture(scope="module")
def sim0(bp):
    return eng.simulate(bp, omega_r=0.0)


@pytest.fixture(scope="module")
def simmax(bp):
    return eng.simulate(bp, omega_r=bp.omega_r_max())


def _close(a: dict, b: dict, rtol: float):
    assert a.keys() == b.keys()
    for k in a:
        assert a[k] == pytest.approx(b[k], rel=rtol), k


# -- the coupled run ------------------------------------------------------------------------------
def test_section_names_distinct_torque_meter_and_rotors(bp, sim0):
    names = bp.section_names
    assert len(set(names)) == len(names)
    for s in ("driven.torque_meter", "driven.working_rotor", "driving.engaging_rotor"):
        assert s in names
    assert set(sim0.sections) == set(names)
    a = sim0.amplitudes()
    # the paper compares a rotor response with a torque-meter reading: they are not the same
    # quantity, and the toolkit keeps them apart
    assert not np.allclose(sim0.sections["driven.torque_meter"],
                           sim0.sections["driven.working_rotor"], rtol=0.01)
    assert abs(a["driven.torque_meter"] / a["driven.working_rotor"] - 1.0) > 0.01


def test_torque_meter_torque_is_stiffness_times_twist(bp, sim0):
    """T_meter = k·(θ_clutch_driven - θ_pinion), k = 46.45 kN·m/rad from Table 2 (via the file)."""
    line = bp.driven
    k = load_params(bundled("params", "bench-driven.toml")).si("driven.sections.torque_meter.k")
    assert k == pytest.approx(46.45e3, rel=1e-12)
    i_from, i_to = line.dof_of("clutch_driven"), line.dof_of("pinion")
    # the paper loads the driven side with -T_s (Eq. (17)); integrate the angles independently
    res = NewmarkSolver(line, sim0.dt, method="step").run(
        -sim0.spline_torque, jumps=np.asarray(sim0.meshing.jumps), outputs=("theta",))
    theta = res.theta[0]
    # both DOFs turn at the clutch-shaft speed (the referral reference), so no ratio enters
    twist = theta[:, i_from] - theta[:, i_to]
    ref = k * twist
    got = sim0.sections["driven.torque_meter"]
    scale = np.max(np.abs(ref))
    assert scale > 0
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9 * scale)


def test_sign_conventions_equal_amplitudes_opposite_histories(bp, sim0):
    phys = eng.simulate(replace(bp, load_sign="physical"), omega_r=0.0)
    _close(phys.amplitudes(), sim0.amplitudes(), 1e-12)
    for k, v in sim0.sections.items():
        np.testing.assert_allclose(phys.sections[k], -v, rtol=0,
                                   atol=1e-12 * np.max(np.abs(v)))
    # Eq. (16): the paper's sign loads the driving side with +T_s (the driven side's -T_s is
    # checked by the torque-meter test above)
    ref = NewmarkSolver(bp.driving, sim0.dt).run(sim0.spline_torque,
                                                 jumps=np.asarray(sim0.meshing.jumps),
                                                 outputs=("section_torque",))
    j = bp.driving.section_index("clutch_shaft")
    v = sim0.sections["driving.clutch_shaft"]
    np.testing.assert_allclose(v, ref.section_torque[0, :, j], rtol=0,
                               atol=1e-9 * np.max(np.abs(v)))


def test_band_endpoints_equal_simulate(bp, sim0, simmax):
    b = eng.band(bp, n=3)
    assert b.omega_r[0] == 0.0 and b.omega_r[-1] == pytest.approx(bp.omega_r_max(), rel=1e-15)
    _close({k: v[0] for k, v in b.amplitudes.items()}, sim0.amplitudes(), SAME)
    _close({k: v[-1] for k, v in b.amplitudes.items()}, simmax.amplitudes(), SAME)
    assert b.spline_peak[0] == pytest.approx(sim0.spline_peak, rel=SAME)
    assert b.spline_peak[-1] == pytest.approx(simmax.spline_peak, rel=SAME)
    assert b.t2[0] == pytest.approx(sim0.t2, rel=SAME)
    frame = b.to_frame()
    assert list(frame.columns[:4]) == ["omega_r", "spline_peak", "t1", "t2"]
    d = json.loads(json.dumps(b.to_dict()))
    assert d["sections"]["driven.torque_meter"]["at_max"] == pytest.approx(
        simmax.amplitudes()["driven.torque_meter"], rel=SAME)


def test_band_overshoot_uses_each_trials_own_window(bp, sim0, simmax):
    """'overshoot' is measured from the level at the end of the window: the band's histories
    path must end each trial where simulate() ends it (t2 + tail)."""
    b = eng.band(bp, n=2, definition="overshoot")
    _close({k: v[0] for k, v in b.amplitudes.items()}, sim0.amplitudes("overshoot"), SAME)
    _close({k: v[-1] for k, v in b.amplitudes.items()}, simmax.amplitudes("overshoot"), SAME)


def test_dt_refinement(bp, simmax):
    """Halving dt moves every amplitude by < 0.2% (Newmark is second order with the jump
    correction; the spline peak is event-exact and does not depend on dt at all)."""
    fine = eng.simulate(bp, omega_r=bp.omega_r_max(), dt=simmax.dt / 2)
    _close(fine.amplitudes(), simmax.amplitudes(), 2e-3)
    assert fine.spline_peak == simmax.spline_peak


def test_section_peaks_equal_newmark_solver(bp):
    """The fast extremes (SectionPeaks) are NewmarkSolver's own recurrence: equal to 1e-10."""
    w = np.array([0.0, 0.4, 1.0]) * bp.omega_r_max()
    mb = solve_meshing(bp.clutch, w, bp.m_in, bp.m_t, tail=0.2)
    dt = 1e-4
    steps = int(math.floor((mb.t2.max() + 0.2) / dt)) + 1
    ts = mb.sample_torque(dt * np.arange(steps))
    for line in (bp.driving, bp.driven):
        ref = NewmarkSolver(line, dt).run(ts, jumps=mb.jump_times(), outputs="peaks")
        lo, hi = eng.SectionPeaks(line, dt).run(ts, jumps=mb.jump_times())
        scale = np.abs(ref.section_max).max()
        np.testing.assert_allclose(hi, ref.section_max, rtol=0, atol=1e-10 * scale)
        np.testing.assert_allclose(lo, ref.section_min, rtol=0, atol=1e-10 * scale)
        # own windows: the extremes over each trial's first samples only
        short = np.array([steps // 3, steps // 2, steps])
        lo2, hi2 = eng.SectionPeaks(line, dt).run(ts, jumps=mb.jump_times(), steps=short)
        full = NewmarkSolver(line, dt).run(ts, jumps=mb.jump_times(),
                                           outputs=("section_torque",)).section_torque
        for i, n in enumerate(short):
            np.testing.assert_allclose(hi2[i], full[i, :n].max(axis=0), atol=1e-10 * scale)
            np.testing.assert_allclose(lo2[i], full[i, :n].min(axis=0), atol=1e-10 * scale)


# -- Monte Carlo ----------------------------------------------------------------------------------
def test_omega_r_squared_is_uniform(bp):
    """φ_r ~ U[0, φ_rmax] (Eq. (18)) makes ω_r² uniform: ω_r ~ powerlaw(a=2, scale=ω_rmax)."""
    n = 20000
    phi, w, drawn = eng.draw_inputs(bp, n, seed=11)
    assert drawn == {}
    phimax = 2 * math.pi / (bp.clutch.b * bp.clutch.z_p)
    assert 0.0 <= phi.min() and phi.max() <= phimax
    wmax = bp.omega_r_max()
    assert w.max() <= wmax * (1 + 1e-12)
    # KS test at alpha = 0.01 (the seed is fixed, so the verdict is deterministic)
    assert stats.kstest(w, stats.powerlaw(a=2, scale=wmax).cdf).pvalue > 0.01
    # the uniform-in-ω_r reading, which the paper's Eq. (18) rules out, is rejected
    assert stats.kstest(w, stats.uniform(scale=wmax).cdf).pvalue < 1e-6
    # E[ω_r] = 2/3 ω_rmax; sd of ω_r = ω_rmax/sqrt(18): within 4 standard errors
    assert abs(w.mean() - 2 / 3 * wmax) < 4 * wmax / math.sqrt(18 * n)


def test_draws_are_a_latin_hypercube_by_default(bp):
    """Stratified (default): exactly one φ_r and one uniform of each uncertain parameter in each
    of the n equal strata, the strata of the inputs in independent orders; iid on request,
    where the same seed gives numpy's plain uniforms."""
    n = 400
    phimax = 2 * math.pi / (bp.clutch.b * bp.clutch.z_p)
    phi, _, drawn = eng.draw_inputs(bp, n, seed=3, uncertain={"c": "uniform:0.2"})
    strata = np.floor(phi / phimax * n).astype(int)
    assert sorted(strata) == list(range(n))
    c0 = bp.clutch.c
    q = (drawn["c"] / c0 - 0.8) / 0.4  # uniform:0.2 relative is c0 * (1 + 0.2 * (2q - 1))
    assert sorted(np.floor(q * n).astype(int)) == list(range(n))
    assert abs(stats.spearmanr(phi, drawn["c"]).statistic) < 0.2  # orders independent
    phi_iid, _, _ = eng.draw_inputs(bp, n, seed=3, stratified=False)
    np.testing.assert_array_equal(phi_iid, phimax * np.random.default_rng(3).random(n))
    assert sorted(np.floor(phi_iid / phimax * n).astype(int)) != list(range(n))
    mc = eng.montecarlo(bp, n=3, seed=2, stratified=False)
    assert mc.stratified is False and mc.to_dict()["stratified"] is False
    np.testing.assert_array_equal(mc.samples["phi_r"],
                                  eng.draw_inputs(bp, 3, seed=2, stratified=False)[0])


def test_montecarlo_amplitudes_equal_simulate(bp):
    mc = eng.montecarlo(bp, n=4, seed=5)
    phi, w, _ = eng.draw_inputs(bp, 4, seed=5)
    np.testing.assert_array_equal(mc.samples["phi_r"], phi)
    np.testing.assert_array_equal(mc.samples["omega_r"], w)
    for i in (0, 3):
        one = eng.simulate(bp, omega_r=float(w[i]))
        got = {s: mc.samples[s].iloc[i] for s in bp.section_names}
        _close(got, one.amplitudes(), SAME)
        assert mc.samples["spline_peak"].iloc[i] == pytest.approx(one.spline_peak, rel=SAME)
        assert mc.samples["t2"].iloc[i] == pytest.approx(one.t2, rel=SAME)


def test_montecarlo_with_uncertainty_equals_simulate_with_drawn_values(bp):
    unc = {"c": "normal:10%", "zeta": "lognormal:0.3", "f_h": ("uniform", 0.2)}
    mc = eng.montecarlo(bp, n=5, seed=2, uncertain=unc)
    row = mc.samples.iloc[1]
    b2 = bp.with_clutch(c=float(row["c"]), f_h=float(row["f_h"])).with_damping(
        float(row["zeta"]), model=bp.driving.damping.model)
    one = eng.simulate(b2, omega_r=float(row["omega_r"]))
    _close({s: row[s] for s in bp.section_names}, one.amplitudes(), SAME)
    assert row["spline_peak"] == pytest.approx(one.spline_peak, rel=SAME)


def test_montecarlo_and_band_batch_to_one_memory_bound():
    """The Monte Carlo's trials and the band's ω_r points cost the same memory per item; their
    batch sizes were two constants typed in twice, free to drift apart."""
    import inspect

    from toolkit import montecarlo as mc

    assert mc.MC_CHUNK == eng.BAND_CHUNK
    assert inspect.signature(mc.montecarlo).parameters["chunk"].default == eng.BAND_CHUNK


def test_montecarlo_reproducible_with_seed(bp):
    unc = {"c": "normal:10%", "zeta": "uniform:20%"}
    a = eng.montecarlo(bp, n=6, seed=7, uncertain=unc, chunk=4)
    b = eng.montecarlo(bp, n=6, seed=7, uncertain=unc, chunk=6)
    pd.testing.assert_frame_equal(a.samples, b.samples, check_exact=False, rtol=1e-12)
    assert (a.seed, a.n, a.m_in) == (7, 6, bp.m_in)
    c = eng.montecarlo(bp, n=6, seed=8, uncertain=unc)
    assert not np.allclose(a.samples["phi_r"], c.samples["phi_r"])
    for s in bp.section_names:
        assert s in a.samples.columns
    d = json.loads(json.dumps(a.to_dict()))
    assert d["uncertain"]["c"] == {"dist": "normal", "spread": 0.1, "relative": True}
    assert d["summary"]["driven.torque_meter"]["max"] == pytest.approx(
        a.samples["driven.torque_meter"].max(), rel=1e-12)
    assert a.to_frame().equals(a.samples)


def test_uncertainties_widen_the_distribution(bp):
    """Same seed, so the same φ_r: without uncertainty the amplitude is a function of ω_r alone;
    drawn dashpot and damping spread it at fixed ω_r."""
    n = 40
    base = eng.montecarlo(bp, n=n, seed=3)
    wide = eng.montecarlo(bp, n=n, seed=3, uncertain={"c": "normal:20%",
                                                      "zeta": "lognormal:0.4"})
    np.testing.assert_array_equal(base.samples["omega_r"], wide.samples["omega_r"])
    for s in ("driven.torque_meter", "driving.engaging_rotor", "spline_peak"):
        x, y = base.samples[s].to_numpy(), wide.samples[s].to_numpy()
        assert np.std(y) > 1.02 * np.std(x), s
        # at the same ω_r the drawn parameters move the amplitude
        assert np.max(np.abs(y / x - 1.0)) > 0.02, s


def test_uncertainty_distributions(bp):
    q = np.linspace(0.0005, 0.9995, 2000)
    u = eng.parse_uncertainty("uniform:20%")
    v = u.ppf(2.0, q)
    assert v.min() >= 1.6 and v.max() <= 2.4
    v = eng.parse_uncertainty("normal:0.1").ppf(2.0, q)
    assert np.median(v) == pytest.approx(2.0, rel=1e-3)
    assert v.min() >= 2.0 * (1 - 0.3) - 1e-12 and v.max() <= 2.0 * 1.3 + 1e-12
    v = eng.parse_uncertainty(("normal", 0.05, "abs")).ppf(2.0, np.array([0.5, 0.8413447]))
    assert v == pytest.approx([2.0, 2.05], abs=2e-4)
    v = eng.parse_uncertainty({"dist": "lognormal", "spread": 0.3}).ppf(2.0, np.array([0.5]))
    assert v[0] == pytest.approx(2.0, rel=1e-12)
    _, _, drawn = eng.draw_inputs(bp, 500, seed=1, uncertain={"zeta": "normal:10%"})
    assert len(np.unique(drawn["zeta"])) <= eng.ZETA_LEVELS
    assert np.mean(drawn["zeta"]) == pytest.approx(bp.driving.damping.zeta, rel=0.02)


@pytest.mark.parametrize("bad", [{"nope": "normal:10%"}, {"c": "normal"}, {"c": "gauss:10%"},
                                 {"c": "normal:x%"}, {"c": ("normal", -1)}, {"b": "normal:1%"}])
def test_bad_uncertainty_is_input_error(bp, bad):
    with pytest.raises(InputError):
        eng.montecarlo(bp, n=2, seed=0, uncertain=bad)


def test_drawn_parameters_that_cannot_mesh_are_named(bp):
    # L_R beyond full travel L (dashpot after the end of meshing) for about half the draws
    spread = 2.0 * (bp.clutch.L - bp.clutch.L_R) / bp.clutch.L_R
    with pytest.raises(InputError, match=r"drawn parameters \(L_R\).*cannot mesh"):
        eng.montecarlo(bp, n=20, seed=0, uncertain={"L_R": ("uniform", spread)})


def test_montecarlo_progress_bar_when_asked(bp, capsys):
    eng.montecarlo(bp, n=3, seed=0, progress=True)
    err = capsys.readouterr().err
    assert "montecarlo" in err and "3/3" in err
    eng.montecarlo(bp, n=3, seed=0)  # stderr is not a terminal under pytest: quiet
    assert capsys.readouterr().err == ""


def test_montecarlo_bad_n(bp):
    with pytest.raises(InputError, match="n >= 1"):
        eng.montecarlo(bp, n=0)


def test_a_window_too_long_to_hold_is_an_input_error_before_the_arrays():
    """An engaging torque of 1e-9 N·m meshes for 5e4 s (5e8 steps of 1e-4 s) and a step of
    1e-9 s makes 1.1e9 of them for the bench's 1.1 s window: both ended in the process killed
    for memory. They are InputErrors saying the window, its steps and the way out; the bench's
    own engagements hold 1.2e7 samples per batch of 1000 trials, far under the limit."""
    bp = eng.load_bench_params(None)
    with pytest.raises(InputError, match=r"window, 5002\d\.\d s .*M_in = 1e-09 N·m.*"
                                         r"larger engaging torque or step"):
        eng.simulate(bp, m_in=1e-9)
    with pytest.raises(InputError, match=r"1,1\d\d,\d{3},\d{3} steps of dt = 1e-09 s, for each "
                                         r"of 2 trials"):
        eng.montecarlo(bp, n=2, dt=1e-9, progress=False)
    own = eng._loads(bp, bp.clutch, np.zeros(3), bp.m_in, bp.m_t, 1e-4)[2]
    assert 1000 * own.max() < eng.MAX_LOAD_SAMPLES / 10
