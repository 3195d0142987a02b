"""Adversarial checks of the model side: inputs a bench analyst may give, and the numerics
checked against an independent calculation (the solve_ivp reference of the clutch, closed forms
of a single-DOF line). Each test here was written against a bug it found; the docstring says
what the old code did."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from toolkit import clutch as cl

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
