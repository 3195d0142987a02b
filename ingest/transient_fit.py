"""Least-squares fit of an engagement transient: a step plus damped modes, by variable projection.

The model is the free response of a lightly damped shaft line after the spline impact (paper
Eqs. (16)-(17): each mode of the linear chain rings as a damped sinusoid; the new load share is a
step), started at the onset ``t0``, on the pre-level-removed torque ``y``::

    y(t) = H(t - t0) [delta + sum_k exp(-s_k tau) (a_k cos(2 pi f_k tau) + b_k sin(2 pi f_k tau))]

with ``tau = t - t0``. The free start has a jump ``delta + sum a_k`` at ``t0`` of either sign
and an initial slope ``sum (-s_k a_k + 2 pi f_k b_k)`` of either sign; the start from rest is its
special case ``y(t0) = 0`` (``delta = -sum a_k``). The amplitude is measured on the free start.
The onset is estimated under the start constraints of an engagement (jump and initial slope not
against the step, :func:`ingest.transient_onset.onset_rss`), which contain the start from rest and exclude the early
onsets followed by a fall that the free start fits to noise.

``delta, a_k, b_k`` enter linearly: for given nonlinear parameters (``t0``, ``s_k``, ``f_k``) they
are solved by linear least squares inside (variable projection, Golub & Pereyra 1973), and only
the ``1 + 2K`` nonlinear parameters are optimised, by Levenberg-Marquardt with Kaufman's (1975)
analytic Jacobian of the projected residual. The onset starts from a batched grid whose
``t0``-dependence is a shift of one set of basis columns (one sliding-window product for the
whole grid). The basis and the linear least squares are in :mod:`ingest.transient_basis`, the
onset under the start constraints in :mod:`ingest.transient_onset`.

The step is spread over one sample in the fit (the cost is then smooth in ``t0``); the result
is snapped to a hard step between samples where that fits better (a real jump).
"""

from __future__ import annotations

import math

import numpy as np

from ingest.transient_basis import grid_rss, rest_map, solve_linear, spd_solve
from ingest.transient_onset import constrained_onset


#: initial decay rate of a new mode, 1/s: the envelope to 10 % in 0.15 s (Fig. 12's impact)
INITIAL_RATE = math.log(10.0) / 0.15

def spectral_lines(resid, dt, f_max, count=3):
    """Frequencies (Hz) of the ``count`` strongest local maxima of the windowed spectrum."""
    # zero-padded to 4096+ points: 0.24 Hz bins at 1 kHz, an eighth of the ~3 Hz width of a line
    # of a 0.3 s window (the refinement moves the frequency on from there)
    nfft = 1 << max(12, int(np.ceil(np.log2(len(resid)))) + 1)
    spec = np.abs(np.fft.rfft((resid - resid.mean()) * np.hanning(len(resid)), nfft))
    fr = np.fft.rfftfreq(nfft, dt)
    band = (fr >= 2.0) & (fr <= f_max)
    if not band.any():
        return np.zeros(0)
    sb, fb = spec[band], fr[band]
    peaks = np.flatnonzero((sb[1:-1] >= sb[:-2]) & (sb[1:-1] >= sb[2:])) + 1
    if len(peaks) == 0:
        peaks = np.array([int(np.argmax(sb))])
    return fb[peaks[np.argsort(sb[peaks])[::-1][:count]]]


class _Point:
    """The variable-projection problem at one ``theta = (t0 / dt, log s_k, log f_k)``: the
    residual ``r`` and full linear coefficients ``coef`` at once, the Kaufman Jacobian on
    demand (only for accepted Levenberg-Marquardt steps)."""

    __slots__ = ("theta", "r", "cost", "coef", "_parts")

    def __init__(self, t, y, dt, theta, K, continuous):
        t0 = theta[0] * dt
        rates = np.exp(theta[1:1 + K])
        om = 2.0 * np.pi * np.exp(theta[1 + K:])
        u = (t - t0) * (1.0 / dt) + 0.5
        h = np.minimum(np.maximum(u, 0.0), 1.0)
        tau = np.maximum(t - t0, 0.0)
        E = np.exp(-rates[:, None] * tau)  # (K, N)
        HE = h * E
        wt = om[:, None] * tau
        cs = np.cos(wt)
        sn = np.sin(wt)
        A = np.empty((1 + 2 * K, len(t)))  # rows: the columns of the design matrix
        A[0] = h
        np.multiply(HE, cs, out=A[1::2])
        np.multiply(HE, sn, out=A[2::2])
        if continuous:
            M = rest_map(K)
            B = M.T @ A
        else:
            M = None
            B = A
        G = B @ B.T
        try:
            cb = spd_solve(G, B @ y)
        except np.linalg.LinAlgError:
            cb = np.linalg.lstsq(B.T, y, rcond=None)[0]
        self.coef = M @ cb if continuous else cb
        self.r = y - self.coef @ A
        self.cost = float(self.r @ self.r)
        self.theta = theta
        self._parts = (t, dt, t0, rates, om, u, tau, E, HE, cs, sn, B, G)

    def jacobian(self):
        """Kaufman's (1975) Jacobian of the projected residual, ``-P_perp (dA/dtheta) coef``
        (N x (1 + 2K)); the term it drops vanishes with the residual at the optimum."""
        t, dt, t0, rates, om, u, tau, E, HE, cs, sn, B, G = self._parts
        coef = self.coef
        K = len(rates)
        a = coef[1::2, None]
        b = coef[2::2, None]
        s = rates[:, None]
        w = om[:, None]
        osc = a * cs + b * sn  # (K, N), without the envelope
        D = np.empty((1 + 2 * K, len(t)))  # rows: (dA / dtheta_j) @ coef
        # d / d(t0 / dt): the shift of the damped sinusoids (where t > t0; tau is clamped
        # before) and, on the one sample of the soft step's ramp, the ramp itself
        HEa = np.where(t > t0, HE, 0.0)
        D[0] = dt * np.sum(HEa * ((s * a - w * b) * cs + (s * b + w * a) * sn), axis=0)
        ramp = np.flatnonzero((u > 0.0) & (u < 1.0))
        if len(ramp):
            D[0, ramp] -= coef[0] + np.sum(E[:, ramp] * osc[:, ramp], axis=0)
        HEt = HE * tau
        D[1:1 + K] = -s * HEt * osc  # d / d log s_k
        D[1 + K:] = w * HEt * (b * cs - a * sn)  # d / d log f_k
        # P_perp D = D - B^T G^-1 B D
        try:
            J = spd_solve(G, B @ D.T).T @ B
        except np.linalg.LinAlgError:
            J = np.linalg.lstsq(G, B @ D.T, rcond=None)[0].T @ B
        J -= D
        return J.T


def _projected(t, y, dt, theta, K, continuous, want_jac=True):
    """Residual, Kaufman Jacobian (or None) and full coefficients at ``theta``."""
    p = _Point(t, y, dt, theta, K, continuous)
    return p.r, (p.jacobian() if want_jac else None), p.coef


def refine(t, y, dt, t0, rates, freqs, continuous, max_iter=30):
    """Levenberg-Marquardt on ``(t0 / dt, log s_k, log f_k)`` with the linear part projected
    out. Returns ``t0`` (s), ``rates``, ``freqs`` and the final point (its residual ``r``, cost
    and full coefficients ``coef``)."""
    K = len(rates)
    cur = _Point(t, y, dt, np.concatenate(([t0 / dt], np.log(rates), np.log(freqs))), K,
                 continuous)
    J = cur.jacobian()
    tol = 0.05 / len(y)
    lim = np.concatenate(([1.0], np.full(2 * K, 0.5)))
    lam = 1e-2
    for _ in range(max_iter):
        g = J.T @ cur.r
        H = J.T @ J
        dH = np.diag(H).copy()
        dH[dH <= 0] = 1e-12
        improved = False
        for _inner in range(10):
            try:
                step = spd_solve(H + lam * np.diag(dH), -g)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            # the cost is smooth in t0 only between samples (the soft step's ramp): at most one
            # sample of onset per step, and a factor e^0.5 in a rate or frequency
            step = np.clip(step, -lim, lim)
            new = _Point(t, y, dt, cur.theta + step, K, continuous)
            if np.isfinite(new.cost) and new.cost < cur.cost:
                improved = True
                rel = (cur.cost - new.cost) / max(cur.cost, 1e-300)
                cur = new
                lam = max(lam / 10.0, 1e-9)
                break
            lam *= 10.0
        # converged: the cost (~N sigma^2) falls by less than 1/20 of one sample's noise
        # variance (a parameter change of ~0.2 of its standard error), or the step is 1e-4 of a
        # sample / of a per cent
        if not improved or rel < tol or np.max(np.abs(step)) < 1e-4:
            break
        J = cur.jacobian()
    theta = cur.theta
    return float(theta[0] * dt), np.exp(theta[1:1 + K]), np.exp(theta[1 + K:]), cur


def _bic(rss, npts, nparam):
    return npts * math.log(max(rss, 1e-300) / npts) + nparam * math.log(npts)


def _snap(t, y, dt, fit):
    """Hard step: a jump between two samples is placed at their midpoint (the soft step's
    optimum) or left where the fit put it, whichever leaves the smaller residual."""
    npts = len(y)
    k = (fit["t0"] - t[0]) / dt
    # the midpoint with the same samples after it as the fit's t0 is left out: between two
    # samples a shift of t0 is a change of the linear coefficients, the residual is the same
    same = math.ceil(k) - 1 - math.floor(k)  # -1 when k is a sample, else 0
    cands = {fit["t0"]} | {t[0] + (math.floor(k) + j + 0.5) * dt for j in (-1, 0, 1)
                           if j != same}
    scored = []
    for t0 in sorted(cands):
        coef, res = solve_linear(t, y, t0, dt, fit["rates"], fit["freqs"], fit["continuous"],
                                 soft=False)
        scored.append((float(np.dot(res, res)), t0, coef, res))
    at_fit = next(item for item in scored if item[1] == fit["t0"])
    snapped = min(scored, key=lambda item: item[0])
    # a misplaced jump sample costs ~jump^2 (snap when that beats a 5-sigma sample); a smooth
    # start costs next to nothing either way and keeps the fitted sub-sample onset
    noise2 = at_fit[0] / npts
    rss, t0, coef, res = snapped if snapped[0] < at_fit[0] - 25.0 * noise2 else at_fit
    return dict(fit, t0=float(t0), coef=coef, resid=res, rms=math.sqrt(rss / npts))


def _result(t, y, dt, t0, rates, freqs, continuous, point=None):
    """The fit's record at these parameters (``point``: the refinement's final point there, whose
    residual and coefficients are reused)."""
    if point is not None and point.theta[0] * dt == t0:
        coef, res = point.coef, point.r
    else:
        coef, res = solve_linear(t, y, t0, dt, rates, freqs, continuous)
    rss = float(np.dot(res, res))
    k = len(rates)
    nparam = 1 + 2 * k + (2 * k if continuous else 1 + 2 * k)
    return {"t0": float(t0), "rates": rates, "freqs": freqs, "coef": coef,
            "continuous": continuous, "resid": res, "rms": math.sqrt(rss / len(y)),
            "bic": _bic(rss, len(y), nparam)}


def _onset_refined(t, y, dt, lo, hi, t0, rates, freqs, continuous):
    """Refine from ``t0``; then the onset again on a one-sample grid with the refined modes,
    refined once more when the grid's best lies more than 1.5 samples away (a neighbouring
    local minimum of the oscillating cost). Returns ``t0, rates, freqs`` and the refinement's
    final point."""
    t0, rr, ff, point = refine(t, y, dt, t0, rates, freqs, continuous)
    fine = np.arange(lo, hi + dt / 2, dt)
    rss = grid_rss(t, y, fine, dt, rr, ff)[int(continuous)]
    g_best = float(fine[int(np.argmin(rss))])
    if abs(g_best - t0) > 1.5 * dt:
        t1, r1, f1, p1 = refine(t, y, dt, g_best, rr, ff, continuous)
        if p1.cost < point.cost:
            t0, rr, ff, point = t1, r1, f1, p1
    return t0, rr, ff, point


def fit_transient(t, y, *, t0_range, dt, modes, f_max, target=None, onset=True,
                  onset_tolerance=0.005):
    """Fit the step-plus-damped-modes model to ``y`` (pre level removed; ``t`` in s).

    The free start is fitted first: modes are added one at a time (up to ``modes``), each
    started at one of the three strongest spectral lines of the residual (the first with the
    onset from a two-sample grid over ``t0_range``), until the residual RMS is at or below
    ``target`` (N·m) or one more mode no longer lowers it by 2 %. The amplitude is measured on
    this curve. Then (``onset=True``) the onset is estimated again with those modes under the
    start constraints of an engagement (:func:`constrained_onset`: jump and initial slope not
    against the step), which the free start does not obey; ``onset=False`` skips that (when
    only the free start's curve or residual is wanted). ``onset_tolerance`` (s): the onset
    error the estimate is chosen to stay within most often (the issue's 5 ms).

    Returns
    -------
    dict or None
        The free start's fit (``t0`` s, ``rates`` 1/s, ``freqs`` Hz, ``coef`` (delta, a_1,
        b_1, ...), ``continuous`` (False), ``resid``, ``rms`` N·m, ``bic``) with ``t0``
        replaced by the constrained onset and ``start`` the active constraint set
        (:data:`ingest.transient_onset.START_SETS`) there, and ``"free"``: the free start's fit unchanged (its ``t0``
        the unconstrained one). The amplitude should be measured on ``"free"``.
        (Before: the onset came from the free start or the start from rest, unconstrained,
        chosen per event by the BIC; a start from rest chosen for a small real jump put the
        onset up to 11 ms early at 20 dB, and the free start alone drifted early too: see
        docs/detection-accuracy.md.)
    """
    lo, hi = t0_range
    near = (t >= lo) & (t <= lo + 0.3)  # the impact: Fig. 12, ~0.15 s
    post_guess = np.median(y[-max(5, len(y) // 5):])
    best = None
    for k in range(1, modes + 1):
        resid = (y - post_guess)[near] if best is None else best["resid"][near]
        if len(resid) < 8:
            break
        f_cands = spectral_lines(resid, dt, f_max)
        if len(f_cands) == 0:
            break
        rates = np.append(best["rates"], INITIAL_RATE) if best else np.array([INITIAL_RATE])
        if best is None:
            grid = np.arange(lo, hi + dt / 2, 2.0 * dt)
            rss = grid_rss(t, y, grid, dt, rates, [np.array([f_c]) for f_c in f_cands])[0]
            trials = [(float(r.min()), float(grid[int(np.argmin(r))]), np.array([f_c]))
                      for r, f_c in zip(rss, f_cands)]
        else:
            trials = []
            for f_c in f_cands:
                freqs_c = np.append(best["freqs"], f_c)
                res = solve_linear(t, y, best["t0"], dt, rates, freqs_c)[1]
                trials.append((float(res @ res), best["t0"], freqs_c))
        _, t0, freqs = min(trials, key=lambda item: item[0])
        try:
            if best is None:
                t0, rr, ff, point = _onset_refined(t, y, dt, lo, hi, t0, rates, freqs, False)
            else:
                t0, rr, ff, point = refine(t, y, dt, t0, rates, freqs, False)
        except (ValueError, np.linalg.LinAlgError):
            break
        if not (lo - dt <= t0 <= hi + 2 * dt) or np.any(ff > f_max):
            break  # wandered off
        cand = _result(t, y, dt, t0, rr, ff, False, point)
        if best is not None and cand["rms"] > 0.98 * best["rms"]:
            break  # one more mode did not help
        best = cand
        if target is not None and best["rms"] <= target:
            break
    if best is None:
        return None
    free = _snap(t, y, dt, best)
    if not onset:
        return dict(free, free=free)
    t0, active = constrained_onset(t, y, dt, lo, hi, free, onset_tolerance)
    return dict(free, t0=t0, start=active, free=free)


def second_step(t, fit, lo, hi):
    """A second engagement inside a one-onset fit's span, seen as a second step in its
    residual: for each split time ``t_b`` in ``[lo, hi]`` (s), the drop of the residual sum of
    squares over ``t >= fit["t0"]`` when its two sides get their own means,
    ``n1 n2 / (n1 + n2) (m2 - m1)^2`` (the two-sample statistic; one reversed cumulative sum).
    Returns ``(t_b, drop)`` at the largest drop (N·m^2), or ``(nan, 0)``.

    A second engagement steps the level again (its own load share), which a single step with
    decaying modes cannot follow; a misfit of the modes oscillates and hardly shifts a mean.
    """
    t = np.asarray(t)
    after = t >= fit["t0"]
    r = fit["resid"][after]
    ta = t[after]
    n = len(r)
    if n < 4:
        return float("nan"), 0.0
    c = np.cumsum(r)
    k = np.arange(1, n)  # n1: samples before the split
    m1 = c[:-1] / k
    m2 = (c[-1] - c[:-1]) / (n - k)
    drop = k * (n - k) / n * (m2 - m1) ** 2
    ok = (ta[1:] >= lo) & (ta[1:] <= hi)
    if not ok.any():
        return float("nan"), 0.0
    j = int(np.argmax(np.where(ok, drop, -np.inf)))
    return float(ta[j + 1]), float(drop[j])
