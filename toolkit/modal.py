"""Modes and damping of a lumped torsional line: natural frequencies, mode shapes, C matrices.

Used by :mod:`toolkit.shafting` on its referred matrices J (diagonal inertia) and K; the
functions take plain arrays, so they serve any lumped line.

Damping models (the paper's "internal damping coefficient 0.064" is undefined)
-----------------------------------------------------------------------------
``modal``
    Damping ratio ``zeta`` for every elastic mode (or one per mode):
    ``C = M Phi diag(2 zeta_i omega_i) Phi^T M`` with mass-normalised free-free modes ``Phi``;
    the rigid-body mode is undamped. No section dashpots.
``loss_factor``
    Section dashpots ``c = eta * k / omega_ref`` (hysteretic loss factor ``eta`` made viscous at
    ``omega_ref``, default the first elastic natural frequency, so that mode gets ``zeta ~ eta/2``).
``rayleigh``
    ``C = alpha M' + beta K`` with ``alpha, beta`` fitted so that two elastic modes (default 1 and 2)
    have damping ratio ``zeta``; ``M'`` is ``M`` with its rigid-body part removed
    (``M - M R R^T M``) so the line as a whole is not braked. Section dashpots ``beta * k``.
``explicit``
    Section dashpots ``c`` given per section (N·m·s/rad).
``none``
    Undamped.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
import scipy.linalg

from toolkit.errors import InputError

DAMPING_MODELS = ("modal", "loss_factor", "rayleigh", "explicit", "none")

#: Relative size below which an eigenvalue of K counts as a rigid-body mode.
_RIGID_TOL = 1e-9


@dataclass(frozen=True)
class Damping:
    """A damping model (see the module docstring). ``zeta``: float or per elastic mode.

    The C matrices of Eq. (16)-(17). None of the models is the paper's: it gives only the
    undefined "internal damping coefficient 0.064" of Tables 1-2; these are its readings
    (docs/shafting.md §4).
    """

    model: str = "modal"
    zeta: Any = None
    omega_ref: float | None = None
    reference_mode: int = 1
    rayleigh_modes: tuple[int, int] = (1, 2)
    source: str = ""

    def __post_init__(self):
        if self.model not in DAMPING_MODELS:
            raise InputError(f"damping model {self.model!r} is not one of {', '.join(DAMPING_MODELS)}")
        if self.model in ("modal", "rayleigh") and self.zeta is None:
            raise InputError(f"damping model {self.model!r} needs a damping ratio zeta")
        # a negative ratio is negative damping: the response would grow without bound
        if self.zeta is not None:
            z = np.asarray(self.zeta, dtype=float)
            if not np.all(np.isfinite(z) & (z >= 0)):
                raise InputError(f"damping ratio zeta = {self.zeta}: it must be >= 0 (a negative "
                                 "ratio feeds energy into the line)")
        if self.omega_ref is not None and not (math.isfinite(self.omega_ref)
                                               and self.omega_ref > 0):
            raise InputError(f"loss_factor damping: reference frequency {self.omega_ref} rad/s "
                             "must be > 0")


@dataclass(frozen=True)
class ModalResult:
    """Natural frequencies and mass-normalised mode shapes of a shaft line.

    Attributes
    ----------
    frequencies_hz : ndarray (nmodes,)
        Undamped natural frequencies, Hz, ascending (free-free: the first is the rigid-body 0).
    omega : ndarray (nmodes,)
        The same in rad/s.
    shapes : ndarray (ndof, nmodes)
        Mode shapes in referred coordinates, mass-normalised (``Phi^T M Phi = I``).
    dof_names : tuple of str
        Names of the DOFs that were kept (fixed DOFs removed).
    fixed : tuple of str
        Fixed (grounded) DOFs.
    damping_ratio : ndarray (nmodes,) or None
        Modal damping ratio ``phi^T C phi / (2 omega)`` (exact for classical damping; NaN for
        rigid-body modes).
    """

    frequencies_hz: np.ndarray
    omega: np.ndarray
    shapes: np.ndarray
    dof_names: tuple[str, ...]
    fixed: tuple[str, ...] = ()
    damping_ratio: np.ndarray | None = None

    @property
    def elastic(self) -> np.ndarray:
        """Boolean mask of the elastic (non rigid-body) modes."""
        return self.omega > _RIGID_TOL * max(float(self.omega.max()), 1.0)

    def decay_time(self, fraction: float = 0.1) -> np.ndarray:
        """Time for each damped mode's envelope to fall to ``fraction``: ln(1/f)/(zeta*omega), s."""
        if self.damping_ratio is None:
            raise InputError("no damping ratios (undamped line)")
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.log(1.0 / fraction) / (self.damping_ratio * self.omega)

    def to_dict(self) -> dict:
        scale = np.max(np.abs(self.shapes), axis=0)
        scale[scale == 0] = 1.0
        return {
            "dof_names": list(self.dof_names),
            "fixed": list(self.fixed),
            "frequencies_hz": self.frequencies_hz.tolist(),
            "damping_ratio": None if self.damping_ratio is None else self.damping_ratio.tolist(),
            "shapes_mass_normalised": self.shapes.T.tolist(),
            "shapes_max_one": (self.shapes / scale).T.tolist(),
        }

    def to_frame(self) -> pd.DataFrame:
        df = pd.DataFrame(self.shapes.T, columns=list(self.dof_names))
        df.insert(0, "frequency_hz", self.frequencies_hz)
        if self.damping_ratio is not None:
            df.insert(1, "damping_ratio", self.damping_ratio)
        df.index.name = "mode"
        return df


def modal_analysis(J: np.ndarray, K: np.ndarray, C: np.ndarray | None = None,
                   dof_names: Sequence[str] | None = None,
                   fixed: Sequence[str] = ()) -> ModalResult:
    """Generalised symmetric eigenproblem ``K phi = omega^2 M phi`` with ``M = diag(J)``.

    Modal analysis of the undamped Eq. (16)-(17) (not in the paper, which gives no modes).

    Parameters
    ----------
    J : (ndof,) kg·m²;  K, C : (ndof, ndof) N·m/rad, N·m·s/rad
    dof_names : names of the DOFs (for the result)
    fixed : names recorded as fixed (the caller has already removed them)
    """
    J = np.asarray(J, dtype=float)
    lam, phi = scipy.linalg.eigh(K, np.diag(J))
    scale = max(abs(lam).max(), 1.0)
    lam = np.where(np.abs(lam) < _RIGID_TOL * scale, 0.0, lam)
    if np.any(lam < 0):
        raise InputError("stiffness matrix is not positive semi-definite")
    omega = np.sqrt(lam)
    # sign: largest component positive, for reproducible shapes
    idx = np.argmax(np.abs(phi), axis=0)
    phi = phi * np.sign(phi[idx, np.arange(phi.shape[1])])
    zeta = None
    if C is not None and np.any(C):
        with np.errstate(divide="ignore", invalid="ignore"):
            zeta = np.einsum("im,ij,jm->m", phi, C, phi) / (2 * omega)
        zeta[omega == 0] = np.nan
    names = tuple(dof_names) if dof_names is not None else tuple(f"dof{i}" for i in range(len(J)))
    return ModalResult(omega / (2 * math.pi), omega, phi, names, tuple(fixed), zeta)


def damping_matrix(J: np.ndarray, K: np.ndarray, damping: Damping,
                   sections: Sequence[Any], section_rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Referred damping matrix and per-section physical dashpots for a damping model.

    Parameters
    ----------
    J, K : referred inertia (ndof,) kg·m² and stiffness (ndof, ndof) N·m/rad
    damping : the model
    sections : the line's sections (physical ``k``, ``c``, ``eta``)
    section_rows : (nsec, ndof) incidence, +n at ``from``, -n at ``to`` (speed ratio n)

    Returns
    -------
    C : (ndof, ndof) N·m·s/rad referred
    c_sec : (nsec,) physical section dashpots, N·m·s/rad (zero for ``modal``)
    """
    M = np.diag(J)
    nsec = len(sections)
    modes = modal_analysis(J, K)
    elastic = modes.elastic
    om_e = modes.omega[elastic]
    phi_e = modes.shapes[:, elastic]

    def _sec_C(c_sec):
        return section_rows.T @ np.diag(c_sec) @ section_rows

    if damping.model == "none":
        return np.zeros_like(K), np.zeros(nsec)
    if damping.model == "explicit":
        c_sec = np.array([s.c for s in sections], dtype=float)
        return _sec_C(c_sec), c_sec
    if damping.model == "modal":
        if np.size(damping.zeta) not in (1, om_e.size):
            raise InputError(f"modal damping: {np.size(damping.zeta)} ratios for {om_e.size} "
                             "elastic modes")
        zeta = np.broadcast_to(np.asarray(damping.zeta, dtype=float), om_e.shape)
        Mphi = M @ phi_e
        return Mphi @ np.diag(2 * zeta * om_e) @ Mphi.T, np.zeros(nsec)
    if damping.model == "loss_factor":
        etas = [s.eta for s in sections]
        if any(e is None for e in etas):
            missing = [s.name for s in sections if s.eta is None]
            raise InputError(f"loss_factor damping: no loss factor eta for section(s) {missing}")
        negative = [s.name for s in sections if not s.eta >= 0]
        if negative:
            raise InputError(f"loss_factor damping: loss factor eta < 0 for section(s) {negative} "
                             "(negative damping)")
        if damping.omega_ref is not None:
            w_ref = damping.omega_ref
        else:
            m = damping.reference_mode
            if not 1 <= m <= om_e.size:
                raise InputError(f"loss_factor damping: reference mode {m} not in 1..{om_e.size}")
            w_ref = om_e[m - 1]
        c_sec = np.array([e * s.k / w_ref for e, s in zip(etas, sections)])
        return _sec_C(c_sec), c_sec
    # rayleigh
    i, j = damping.rayleigh_modes
    if not (1 <= i <= om_e.size and 1 <= j <= om_e.size and i != j):
        raise InputError(f"rayleigh damping: modes {damping.rayleigh_modes} not two of 1..{om_e.size}")
    if np.size(damping.zeta) not in (1, 2):
        raise InputError(f"rayleigh damping: {np.size(damping.zeta)} ratios; give one, or two "
                         f"for modes {damping.rayleigh_modes}")
    zeta = np.broadcast_to(np.asarray(damping.zeta, dtype=float), (2,))
    wi, wj = om_e[i - 1], om_e[j - 1]
    # zeta_m = alpha/(2 w) + beta w/2 at both modes
    alpha, beta = np.linalg.solve([[1 / (2 * wi), wi / 2], [1 / (2 * wj), wj / 2]], zeta)
    # pure mass- or stiffness-proportional ratios (zeta_j / zeta_i = w_i / w_j, or w_j / w_i)
    # give the other coefficient as rounding, +-1e-17 of the damping: that is zero, not negative
    tol = 1e-9 * float(np.max(np.abs(zeta)))
    if abs(alpha / (2 * wi)) < tol:
        alpha = 0.0
    if abs(beta * wi / 2) < tol:
        beta = 0.0
    if alpha < 0 or beta < 0:
        # then zeta(omega) = alpha/(2 omega) + beta omega/2 is negative for some frequencies
        raise InputError(f"rayleigh damping: ratios {zeta.tolist()} at modes {i} and {j} need "
                         f"alpha = {alpha:.4g}, beta = {beta:.4g}; a negative one is negative "
                         "damping at low or high frequencies")
    R = modes.shapes[:, ~elastic]
    M_el = M - M @ R @ R.T @ M
    c_sec = np.array([beta * s.k for s in sections])
    return alpha * M_el + beta * K, c_sec


__all__ = ["DAMPING_MODELS", "Damping", "ModalResult", "damping_matrix", "modal_analysis"]
