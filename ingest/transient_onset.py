"""The onset of an engagement transient under the start constraints of an engagement: the jump
and the initial slope of the transient are not against the direction of its step
(:func:`onset_rss`, exact by enumerating the four active sets), and the onset chosen from the
resulting posterior over a one-sample grid (:func:`constrained_onset`). Used by
:func:`ingest.transient_fit.fit_transient` after the free fit, whose decay rates and frequencies
it holds; the model and its linear least squares are in :mod:`ingest.transient_basis`.
"""

from __future__ import annotations

import math

import numpy as np

from ingest.transient_basis import grid_normal, solve_batch


def start_rows(rates, freqs) -> np.ndarray:
    """Rows ``(jump, slope)`` with ``jump = r_0 @ coef`` the model's value just after the onset
    (``delta + sum a_k``, N·m) and ``slope = r_1 @ coef`` its initial slope
    (``sum (-s_k a_k + 2 pi f_k b_k)``, N·m/s), for full coefficients ``(delta, a_1, b_1, ...)``."""
    K = len(rates)
    R = np.zeros((2, 1 + 2 * K))
    R[0, 0] = 1.0
    R[0, 1::2] = 1.0
    R[1, 1::2] = -np.asarray(rates, dtype=np.float64)
    R[1, 2::2] = 2.0 * np.pi * np.asarray(freqs, dtype=np.float64)
    return R


#: Active sets of the start constraints, the columns of ``onset_rss``'s array: none (free
#: start), jump = 0 (start from rest), initial slope = 0, both.
START_SETS = ("free", "rest", "flat", "rest_flat")


def onset_rss(t, y, grid, dt, rates, freqs, direction):
    """Residual sums of squares for each onset of ``grid`` (sample times; modes held) under the
    start constraints of an engagement: the jump and the initial slope of the transient are
    not against the direction of its level, ``direction * jump >= 0`` and
    ``direction * slope >= 0`` (``direction`` = +-1, the sign of the step).

    Why: at engagement the shaft line's twist starts to build up, so the torque at the meter
    rises towards the new level (Sect. 3.2, Fig. 12): a part of it may be instantaneous (the
    jump), and its initial rate ``k (omega_drive - omega_driven)`` has the sign of the load
    (Eq. (16)'s spring torque; the driving side is the faster at contact). Without the
    constraints an early onset followed by a *falling* start (or a jump the wrong way) fits a
    few samples of noise, and the free start's onset drifts early on slow, small-jump starts.

    The inequality-constrained linear least squares is solved exactly by enumerating the four
    active sets (:data:`START_SETS`): each gives an equality-constrained solution; the optimum
    is the feasible one of least RSS (the problem is convex; "both active" is always
    feasible). The equality-constrained solutions come from the unconstrained one ``c`` by
    the Lagrange correction, ``c_E = c - G^-1 R_E^T (R_E G^-1 R_E^T)^-1 R_E c`` with
    ``RSS_E = RSS + (R_E c)^T (R_E G^-1 R_E^T)^-1 (R_E c)`` (``G = A^T A``): one batched solve
    with three right-hand sides for the whole grid.

    Returns
    -------
    ndarray, shape (len(grid), 4)
        The RSS of each active set's solution (N·m^2), ``inf`` where it breaks an inactive
        constraint; the constrained optimum is the row minimum.
    """
    AtA, Aty, yy = grid_normal(t, y, grid, dt, rates, [freqs])
    R = start_rows(rates, freqs) * float(direction)  # (2, p)
    G_ = len(Aty)
    rhs = np.concatenate([Aty[:, :, None], np.broadcast_to(R.T, (G_,) + R.T.shape)], axis=2)
    X = solve_batch(AtA, rhs)  # (G, p, 3): the unconstrained c, and G^-1 R^T
    c, U = X[:, :, 0], X[:, :, 1:]
    rss = yy - np.sum(c * Aty, axis=1)
    v = c @ R.T  # (G, 2): direction * (jump, slope) of the unconstrained solution
    S = np.einsum("kp,gpj->gkj", R, U)  # R G^-1 R^T, (G, 2, 2)
    tiny = 1e-300
    out = np.full((G_, len(START_SETS)), np.inf)
    # free: both constraints must hold
    ok = np.all(v >= -1e-9 * (1.0 + np.abs(v)), axis=1)
    out[ok, 0] = rss[ok]
    # one constraint active (k), the other (m) must hold at the corrected solution
    for col, k, m in ((1, 0, 1), (2, 1, 0)):
        skk = np.maximum(S[:, k, k], tiny)
        vm = v[:, m] - S[:, m, k] * v[:, k] / skk
        ok = vm >= -1e-9 * (1.0 + np.abs(vm))
        out[ok, col] = (rss + v[:, k] ** 2 / skk)[ok]
    # both active: always feasible
    det = S[:, 0, 0] * S[:, 1, 1] - S[:, 0, 1] * S[:, 1, 0]
    det = np.where(np.abs(det) > tiny, det, tiny)
    quad = (S[:, 1, 1] * v[:, 0] ** 2 - (S[:, 0, 1] + S[:, 1, 0]) * v[:, 0] * v[:, 1]
            + S[:, 0, 0] * v[:, 1] ** 2) / det
    out[:, 3] = rss + quad
    return out


def constrained_onset(t, y, dt, lo, hi, free, tolerance=0.005):
    """The onset under the start constraints (:func:`onset_rss`), with the free fit's modes.

    The constrained RSS is computed on a one-sample grid over ``[lo, hi]`` (the onset search
    range) for the two families of starts: with a jump (active sets "free" and "flat") and
    from rest ("rest", "rest_flat": one parameter fewer). The families are weighed by the
    Bayesian information criterion with the noise known (the free fit's residual variance
    ``r^2``; the jump costs ``ln(N) r^2`` of RSS), which gives a (profile) posterior of the
    onset over the grid, ``p(t0) ~ sum over families of exp(-(RSS + penalty) / (2 r^2))``
    (RSS: the family's constrained optimum at ``t0``)
    (a flat prior over the search range). The onset is the centre of the window of
    ``+-tolerance`` that holds the most posterior mass: the Bayes decision for the loss "the
    error exceeds the tolerance" (the issue's 5 ms), ties (a posterior narrower than the window)
    broken towards the posterior's mode.

    Why not the mode: where the posterior is skewed (a slow start: a long tail of earlier or
    later onsets that fit almost as well) the mode sits at its steep edge and misses the
    tolerance more often; and taking one family only (the BIC's choice) put the onset of a
    small real jump taken for none early, the choice of a spurious small jump late.

    Sub-sample placement: where the free fit's own onset lies within 1.5 samples of the
    chosen sample, the free fit's (refined, snapped) onset is kept; else the sample's
    hard-step equivalent, the midpoint before it (a soft step centred on a sample is a hard
    step half a sample earlier; ``_snap``'s convention).

    Returns ``(t0, active)``: the onset (s) and the name (:data:`START_SETS`) of the active
    set of least criterion at the chosen sample.
    """
    coef = free["coef"]
    direction = 1.0 if coef[0] >= 0 else -1.0  # the sign of the step (the new load share)
    jump, slope = direction * (start_rows(free["rates"], free["freqs"]) @ coef)
    if jump > 15.0 * free["rms"] and slope >= 0.0:
        # a clear jump the right way (15 residual sigmas: moving it by a sample costs ~225
        # noise variances) pins the onset to its sample: the posterior is one spike there,
        # at the free fit's onset, which keeps to the constraints
        return float(free["t0"]), "free"
    fine = np.arange(lo, hi + dt / 2, dt)
    rss = onset_rss(t, y, fine, dt, free["rates"], free["freqs"], direction)
    r2 = max(free["rms"] ** 2, 1e-300)
    crit = rss.copy()
    crit[:, [0, 2]] += math.log(len(y)) * r2  # the jump's BIC penalty
    # each family's constrained optimum (its feasible active set of least RSS), then the two
    # families summed: the posterior of the onset
    family = np.stack([np.minimum(crit[:, 0], crit[:, 2]), np.minimum(crit[:, 1], crit[:, 3])],
                      axis=1)
    loglik = -family / (2.0 * r2)
    top = np.max(loglik)
    post = np.sum(np.exp(loglik - top), axis=1)
    half = int(round(tolerance / dt))
    mass = np.convolve(post, np.ones(2 * half + 1), mode="same")
    best = np.flatnonzero(mass >= mass.max() * (1.0 - 1e-9))
    mode = int(np.argmax(post))
    j = int(best[np.argmin(np.abs(best - mode))])
    g = float(fine[j])
    active = START_SETS[int(np.argmin(crit[j]))]
    if abs(free["t0"] - g) <= 1.5 * dt:
        return float(free["t0"]), active
    return g - 0.5 * dt, active
