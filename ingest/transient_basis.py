"""The linear part of the engagement-transient model of :mod:`ingest.transient_fit`: its basis
columns, and its linear least squares for one onset or for a whole grid of onsets at once.

The model (the free response of a lightly damped shaft line after the spline impact, paper Eqs.
(16)-(17): each mode rings as a damped sinusoid; the new load share is a step) is, with
``tau = t - t0``::

    y(t) = H(t - t0) [delta + sum_k exp(-s_k tau) (a_k cos(2 pi f_k tau) + b_k sin(2 pi f_k tau))]

``delta, a_k, b_k`` enter linearly; here they are solved for given onset ``t0``, decay rates
``s_k`` and frequencies ``f_k`` (:func:`solve_linear`), and, for a grid of onsets with the
modes held, by one sliding-window product whose ``t0``-dependence is a shift of one set of
basis columns (:func:`grid_normal`, :func:`grid_rss`). The start from rest (``y(t0) = 0``) is
the same basis through :func:`rest_map`. The nonlinear fit is in :mod:`ingest.transient_fit`,
the onset under the start constraints in :mod:`ingest.transient_onset`.
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy.linalg.lapack import dposv


def spd_solve(G, b):
    """Solve ``G x = b`` for a small symmetric positive definite ``G`` (Cholesky, LAPACK dposv:
    a fifth of numpy.linalg.solve's call overhead at p <= 7); LinAlgError when not SPD."""
    _, x, info = dposv(G, b)
    if info != 0:
        raise np.linalg.LinAlgError(f"dposv info {info}")
    return x



def basis(t, t0, dt, rates, freqs, soft=True):
    """Columns ``(h, C_1, S_1, ..., C_K, S_K)`` of the free-start model at times ``t`` (s).

    ``h`` is the step (``soft``: a ramp over one sample centred on ``t0``), ``C_k, S_k`` the
    damped cosine and sine of mode ``k`` (rate ``rates[k]`` 1/s, frequency ``freqs[k]`` Hz).
    """
    tau = np.maximum(t - t0, 0.0)
    if soft:
        h = np.minimum(np.maximum((t - t0) / dt + 0.5, 0.0), 1.0)
    else:
        h = (t >= t0).astype(np.float64)
    A = np.empty((len(t), 1 + 2 * len(rates)))
    A[:, 0] = h
    for j, (s, f) in enumerate(zip(rates, freqs)):
        env = h * np.exp(-s * tau)
        w = (2.0 * np.pi * f) * tau
        A[:, 1 + 2 * j] = env * np.cos(w)
        A[:, 2 + 2 * j] = env * np.sin(w)
    return A


def rest_map(k: int) -> np.ndarray:
    """Free columns (h, C_1, S_1, ...) -> start-from-rest columns (C_1 - h, S_1, ...):
    ``A_rest = A @ rest_map(k)``, and the full coefficients are ``rest_map(k) @ c_rest``."""
    M = np.zeros((1 + 2 * k, 2 * k))
    M[1:, :] = np.eye(2 * k)
    M[0, 0::2] = -1.0
    return M


def solve_linear(t, y, t0, dt, rates, freqs, continuous=False, soft=True):
    """Full coefficients ``(delta, a_1, b_1, ...)`` for given nonlinear ones, and the residual."""
    A = basis(t, t0, dt, rates, freqs, soft)
    B = A @ rest_map(len(rates)) if continuous else A
    try:  # normal equations: p <= 7 well-separated columns (a small fraction of lstsq's time)
        coef = spd_solve(B.T @ B, B.T @ y)
    except np.linalg.LinAlgError:
        coef = np.linalg.lstsq(B, y, rcond=None)[0]
    if continuous:
        coef = rest_map(len(rates)) @ coef
    return coef, y - A @ coef


def model(t, fit, dt):
    """The fitted transient at times ``t`` (hard step at ``fit["t0"]``)."""
    return basis(t, fit["t0"], dt, fit["rates"], fit["freqs"], soft=False) @ fit["coef"]


def grid_normal(t, y, grid, dt, rates, cands):
    """Normal equations ``(A^T A, A^T y)`` of the soft-step free-start model for each onset of
    ``grid`` and each frequency candidate of ``cands`` (a list of frequency arrays), stacked as
    ``(C * G, p, p)`` and ``(C * G, p)``, and ``y^T y``.

    With the onset on a sample, the model columns are one sequence ``u(n)`` (``n`` samples
    after the onset, the soft step's half weight at ``n = 0``) shifted: the normal equations of
    every grid onset come from one sliding-window product (a reversed cumulative sum when no
    sample is missing). Missing samples (gaps in ``t``) get zero weight.
    """
    idx = np.rint((t - t[0]) / dt).astype(np.int64)
    n = int(idx[-1]) + 1
    j = np.minimum(np.maximum(np.rint((np.asarray(grid) - t[0]) / dt).astype(np.int64), 0), n - 1)
    gaps = n != len(t)
    wy = np.zeros(n + int(j.max()) + 1)
    wy[idx] = y
    WYj = sliding_window_view(wy, n)[j]  # (G, n): the data from each onset on
    if gaps:
        w = np.zeros_like(wy)
        w[idx] = 1.0
        Wj = sliding_window_view(w, n)[j]
    tau = np.arange(n) * dt
    K = len(rates)
    p = 1 + 2 * K
    C = len(cands)
    # u(n) for every candidate at once, rows contiguous in n: (C, p, n)
    fr = np.array([np.asarray(f, dtype=np.float64) for f in cands])  # (C, K)
    h = np.ones(n)
    h[0] = 0.5
    E = h * np.exp(-np.asarray(rates)[:, None] * tau)  # (K, n)
    wt = (2.0 * np.pi) * fr[:, :, None] * tau  # (C, K, n)
    V = np.empty((C, p, n))
    V[:, 0] = h
    V[:, 1::2] = E * np.cos(wt)
    V[:, 2::2] = E * np.sin(wt)
    VV = V[:, :, None, :] * V[:, None, :, :]  # (C, p, p, n)
    G_ = len(j)
    if gaps:
        AtA = VV @ Wj.T  # (C, p, p, G)
    else:  # sum of u u^T over the n - j samples after the onset
        AtA = np.cumsum(VV, axis=-1)[..., n - 1 - j]
    AtA = np.moveaxis(AtA, -1, 1).reshape(C * G_, p, p)
    Aty = np.swapaxes(V @ WYj.T, 1, 2).reshape(C * G_, p)  # (C, G, p)
    return AtA, Aty, float(np.dot(y, y))


def solve_batch(G, b):
    """Solutions of the batched normal equations ``G c = b`` (``b``: one vector or a matrix of
    right-hand sides per system; a tiny ridge where singular)."""
    vector = b.ndim == G.ndim - 1
    B = b[..., None] if vector else b
    try:
        X = np.linalg.solve(G, B)
    except np.linalg.LinAlgError:
        G = G + 1e-9 * np.trace(G, axis1=1, axis2=2)[:, None, None] * np.eye(G.shape[1])
        X = np.linalg.solve(G, B)
    return X[..., 0] if vector else X


def grid_rss(t, y, grid, dt, rates, freqs):
    """Residual sums of squares for each onset of ``grid`` (sample times of ``t``, rates and
    frequencies held), for the free start and for the start from rest: two arrays.

    ``freqs`` may be a list of frequency arrays (candidates): the arrays are then
    ``(candidates, grid)``. See :func:`grid_normal` for how the grid is computed at once.
    """
    many = isinstance(freqs, list)
    cands = freqs if many else [freqs]
    AtA, Aty, yy = grid_normal(t, y, grid, dt, rates, cands)
    M = rest_map(len(rates))
    G_ = len(np.atleast_1d(grid))
    outs = []
    for G, b in ((AtA, Aty), (M.T @ AtA @ M, Aty @ M)):
        coef = solve_batch(G, b)
        outs.append((yy - np.sum(coef * b, axis=1)).reshape(len(cands), G_))
    if many:
        return outs[0], outs[1]
    return outs[0][0], outs[1][0]
