"""Eq. (11) and Eq. (15) of the paper as arrays over a batch of trials.

What the SSS-clutch meshing solver of :mod:`toolkit.clutch` integrates, phase by phase: the 4x4
matrix of Eq. (15) (:func:`eq15_matrix`; ratchet-pawl or main-gear contact, free or locked), the
columns of its inverse that map M_in, F_R and C1 to the four unknowns (``_segment``, inverted
once per phase), and the load term C1 of Eq. (11) under the chosen load law (:func:`load_c1`),
with the broadcasting of scalar parameters to a batch of n trials. The solved meshing that
evaluates them is in :mod:`toolkit.clutch_solution`; the parameters and A1-A5 are in
:mod:`toolkit.clutch_params`. :mod:`toolkit.clutch` re-exports ``eq15_matrix`` and ``load_c1``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from toolkit.clutch_params import ClutchParams


# -- the linear algebra of Eq. (15) ------------------------------------------------------------
def eq15_matrix(cp: ClutchParams, gear, *, locked=False) -> np.ndarray:
    """The 4x4 matrix of Eq. (15), shape (n, 4, 4) (``gear``: x_s >= L_p; ``locked``: after t2).

    Rows as printed in the paper (index 0-3 here): 1 the driving member, Eq. (1); 2 and 3 the
    middle member, circumferential and axial, Eq. (4) with Eq. (5); 4 the driven side, Eq. (11).
    ``locked`` is not in the paper (it ends at full engagement): row 3 becomes
    dω_in/dt = dω_s/dt, the clutch turning as one body (docs/model.md, option ``lockup``).
    """
    n = cp.n_trials
    one = np.ones(n)
    A1 = cp.A1 * one
    A3 = np.where(np.asarray(gear) * one > 0, cp.A3_gear * one, cp.A3_pawl * one)
    M = np.zeros((n, 4, 4))
    M[:, 0, 0] = A1
    M[:, 0, 2] = cp.J_in * one
    M[:, 1, 0] = A1
    M[:, 1, 1] = -1.0
    M[:, 1, 3] = -cp.J_s * one
    if locked:
        M[:, 2, 2] = 1.0
        M[:, 2, 3] = -1.0
    else:
        M[:, 2, 0] = cp.A2 * one
        M[:, 2, 1] = A3
        M[:, 2, 2] = -cp.A4 * one
        M[:, 2, 3] = cp.A4 * one
    M[:, 3, 1] = 1.0
    M[:, 3, 3] = cp.A5 * one
    return M


def load_c1(cp: ClutchParams, omega_s, m_t):
    """C1 of Eq. (11)/(15), N·m: (M_pro - i·M_T)/i with the load law of ``cp.load_law``.

    Propeller law, Eq. (10): M_pro = K_Q·ρ_w·n_p²·D⁵ = k·n² (K_Q, ρ_w, D are not given for the
    bench's load motor), with k set so that M_pro = i·M_T at the start speed ω_0 (the working
    machine alone balanced the load before the engagement, Sec. 3.2 step 1), hence
    C1 = M_T·((ω_s/ω_0)² - 1). ``"constant"``: M_pro = i·M_T throughout, C1 = 0 (an assumed
    alternative, not in the paper).
    """
    if cp.load_law == "constant":
        return np.zeros_like(np.asarray(omega_s, dtype=float))
    return m_t * ((omega_s / cp.omega_0) ** 2 - 1.0)


@dataclass(frozen=True)
class _Segment:
    """Inverse of Eq. (15) for one segment: z = h_M·M_in + h_F·F_R + h_C·C1, each (n, 4)."""

    hM: np.ndarray
    hF: np.ndarray
    hC: np.ndarray
    dash: np.ndarray  # (n,) 1.0 where the dashpot acts


def _segment(cp: ClutchParams, gear, dash, locked=False) -> _Segment:
    inv = np.linalg.inv(eq15_matrix(cp, gear, locked=locked))
    n = inv.shape[0]
    return _Segment(hM=inv[:, :, 0], hF=inv[:, :, 2], hC=inv[:, :, 3],
                    dash=(np.asarray(dash) * np.ones(n) > 0).astype(float))

# -- parameters broadcast to a batch of trials --------------------------------------------------
def _arr(v, n):
    return np.broadcast_to(np.asarray(v, dtype=float), (n,)).astype(float)

def _bcast(cp: ClutchParams, n: int) -> ClutchParams:
    """Parameters with ``omega_0`` (the one field :func:`load_c1` reads per trial) a (n, 1)
    column, to broadcast against (n, nodes) arrays."""
    return replace(cp, **{k: _arr(getattr(cp, k), n)[:, None] for k in ("omega_0",)})
