"""SSS-clutch meshing dynamics: Eq. (1)-(15) of the paper -> the helical-spline torque T_s(t).

The model
---------
Three rigid members (driving, middle, driven) and the rear shafting lumped into the driven side.
At every instant the four unknowns (M_hr, M_r, dω_in/dt, dω_s/dt) solve the linear system of
Eq. (15)::

    [ A1   0   J_in   0  ] [ M_hr      ]   [ M_in ]
    [ A1  -1   0    -J_s ] [ M_r       ] = [ 0    ]
    [ A2  A3  -A4    A4  ] [ dω_in/dt  ]   [ F_R  ]
    [ 0    1   0     A5  ] [ dω_s/dt   ]   [ C1   ]

with A1 = 1 + tanβ·f_h/cosα1, A2 = 2(tanβ·cosα1 - f_h)/(D_t·cosα1), A3 = -2f_p/(D_p·cosα2)
while x_s < L_p (ratchet-pawl contact) and -2f_g/(D_g·cosα3) after (main gear), A4 = m_s·r,
A5 = -(J_out + J~/i²) (or the paper's literal -(J_out + J~/i), see ``referral``),
C1 = (M_pro - i·M_T)/i, r = D_t/(2·tanβ). The dashpot force is F_R = c·r²·(ω_in - ω_s)² for
x_s >= L_R (Eq. (2)-(3)), the axial speed v_s = r·(ω_in - ω_s) (Eq. (5)), x_s = ∫v_s dt (Eq. (13)).
Meshing is complete at full travel x_s = L (time t2); after it the clutch is locked (row 3 of
Eq. (15) replaced by dω_in/dt = dω_s/dt).

The matrix is constant within a phase, so it is inverted once per phase and the right side is
linear in F_R and C1. The phase boundaries are fixed positions (L_p, L_R, L), so the fast solver
integrates with the axial position as the independent variable: phase changes land exactly on
nodes and the torque jump at the dashpot onset t1 is resolved exactly (never read off a grid).
State in that form: u = (ω_in - ω_s)², ω_s and t; the first phase uses ξ = sqrt(x_s) so that a
start from rest (ω_r = 0, u = 0) is regular, its time and ω_s at constant relative acceleration
taken in closed form. Classical RK4 with step counts set from the
dashpot's decay rate; :func:`simulate_meshing` with ``method="ivp"`` is an independent
time-domain formulation (``scipy.integrate.solve_ivp``, a ``numpy.linalg.solve`` of the 4x4 at
every call, terminal events at each threshold) used by the tests and the benchmark baseline.

The parameters and Eq. (18)-(19) are in :mod:`toolkit.clutch_params`, the matrix of Eq. (15) and
the load term C1 in :mod:`toolkit.clutch_equations`, the solved meshing (:class:`MeshingBatch`,
:class:`MeshingResult`, their dense output) in :mod:`toolkit.clutch_solution`, the reference
solver in :mod:`toolkit.clutch_reference`. This module holds the fast solver
(:func:`solve_meshing`) and the one-trial front door (:func:`simulate_meshing`), and re-exports
(``__all__``) the parameter names, ``eq15_matrix``, ``load_c1``, ``MeshingBatch`` and
``MeshingResult``, so ``from toolkit.clutch import X`` keeps working for all of them.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from toolkit.clutch_equations import _arr, _bcast, _segment, eq15_matrix, load_c1
from toolkit.clutch_params import (LOAD_LAWS, LOCKUPS, NUMERIC_FIELDS, REFERRALS,
                                   SPLINE_TORQUES, ClutchParams, omega_r_from_phi, omega_r_max,
                                   phi_r_max)
from toolkit.clutch_reference import simulate_ivp
from toolkit.clutch_solution import MeshingBatch, MeshingResult
from toolkit.errors import InputError


# -- the fast solver: position as the independent variable ---------------------------------------
#: Largest lam*h of an RK4 step after the dashpot's decay (lam: its decay rate per metre of
#: travel). RK4's stability interval on the negative real axis ends at -2.785; at 1 a residual
#: of the decay is damped by |R(-1)| = 0.375 per step.
_RK4_STIFF_STEP = 1.0
#: End of classical RK4's stability interval on the negative real axis (|R(z)| = 1 at
#: z = -2.785): a decaying mode whose rate times the step lies beyond it grows instead.
_RK4_STABLE = 2.785


def _check_load_stiffness(cp: ClutchParams, h_c1, omega_s, m_t, steps, phase: str,
                          sane=None) -> None:
    """An InputError naming ``m_t`` where the load law makes the driven speed's equation too
    stiff for the steps taken (an absurd working torque, not a bench's).

    The propeller law C1 = M_T((ω_s/ω_0)² - 1) (Eq. (10)-(11)) holds ω_s with
    dC1/dω_s = 2 M_T ω_s/ω_0², a decay of ω_s at rate λ = |∂(dω_s/dt)/∂C1| · |dC1/dω_s|
    (``h_c1``: ∂(dω_s/dt)/∂C1 of Eq. (15)'s inverse). Explicit RK4 is unstable for
    λ·Δt > 2.785: M_T = 1e6 N·m on the bench gave a 71658 N·m spline 'peak' (solve_ivp:
    230 N·m), 1e12 a non-finite solution. The bench's 12 N·m has λ·Δt ~ 1e-4. ``h_c1`` and
    ``omega_s`` (n, k) at the start of each of the (n, k) ``steps`` (s); ``m_t`` (n,).
    ``sane`` (n, k): the steps whose start the solution can be trusted at (the steps and
    speeds after another instability are its numbers, not the load's)."""
    if cp.load_law == "constant":  # C1 = 0: no hold on ω_s
        return
    omega_0 = _arr(cp.omega_0, len(m_t))[:, None]
    rate = np.abs(h_c1) * 2.0 * np.abs(m_t)[:, None] * np.abs(omega_s) / omega_0 ** 2
    with np.errstate(invalid="ignore"):
        product = np.where(np.isfinite(rate * steps), rate * steps, 0.0)
    if sane is not None:
        product = np.where(sane, product, 0.0)
    if np.any(product > _RK4_STABLE):
        # the first such step: the ones after it are the instability's own numbers
        k, j = (int(v[0]) for v in np.nonzero(product > _RK4_STABLE))
        raise InputError(
            f"m_t = {m_t[k]:g} N·m: the load law holds the driven speed too stiffly for the "
            f"solver (in the {phase}, rate {rate[k, j]:.3g} 1/s x RK4 step {steps[k, j]:.3g} "
            f"s = {product[k, j]:.3g}, beyond RK4's stability limit {_RK4_STABLE}): not a "
            "working torque the model can be solved at")

def _rk4(f, s0, h, nsteps, v0):
    """Classical RK4 for ``d state / d v = f(v, state)`` (state: tuple of (n,) arrays).

    ``h`` and ``v0`` are (n,) arrays (a step per trial). Returns a list of nsteps+1 states.
    """
    out = [s0]
    s = s0
    v = v0
    for _ in range(nsteps):
        k1 = f(v, s)
        k2 = f(v + 0.5 * h, tuple(a + 0.5 * h * b for a, b in zip(s, k1)))
        k3 = f(v + 0.5 * h, tuple(a + 0.5 * h * b for a, b in zip(s, k2)))
        k4 = f(v + h, tuple(a + h * b for a, b in zip(s, k3)))
        s = tuple(a + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                  for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4))
        v = v + h
        out.append(s)
    return out

def solve_meshing(cp: ClutchParams, omega_r, m_in, m_t, *, t_end=None, tail: float = 0.5,
                  n_start: int = 200, n_smooth: int = 200, n_decay: int = 800,
                  n_lock: int = 100, decay_step: float = 0.05) -> MeshingBatch:
    """Solve Eq. (15) for a batch of trials, phase changes exactly on nodes.

    Parameters
    ----------
    cp : ClutchParams
        Scalars or (n,) arrays.
    omega_r : float or (n,) array, rad/s
        Relative speed ω_in - ω_s at ratchet-pawl contact (t = 0), Sec. 2.3.
    m_in, m_t : float or (n,) array, N·m
        Engaging machine torque M_in (Eq. (1)) and working machine torque M_T (Eq. (8)).
    t_end : float, optional, s
        Solve the locked phase up to this time (default: the latest t2 plus ``tail``).
    n_start, n_smooth, n_decay, n_lock : int
        RK4 steps: first segment (in ξ = sqrt(x_s)), segments without dashpot, the dashpot's
        decay range (refined so that one step covers at most ``decay_step`` e-folds of the
        relative-speed decay), locked phase.

    Returns
    -------
    MeshingBatch
    """
    cp.check()
    n = max(cp.n_trials, np.size(omega_r), np.size(m_in), np.size(m_t))
    w_r = _arr(omega_r, n)
    M_in = _arr(m_in, n)
    M_T = _arr(m_t, n)
    for name, v in (("omega_r", w_r), ("m_in", M_in), ("m_t", M_T)):
        if not np.all(np.isfinite(v)):
            raise InputError(f"{name} must be finite, got {v[~np.isfinite(v)][0]}")
    if np.any(w_r < 0):
        raise InputError("omega_r must be >= 0 (the driving member overtakes the driven one)")
    if np.any(M_in <= 0):
        raise InputError("m_in must be > 0: without an engaging torque the clutch does not mesh")
    P = {k: _arr(getattr(cp, k), n) for k in NUMERIC_FIELDS}
    cpn = replace(cp, **P)
    r = cpn.r
    Lp, LR, L = P["L_p"], P["L_R"], P["L"]
    if np.any(Lp <= 0) or np.any(LR <= 0):
        raise InputError("L_p and L_R must be > 0 (meshing starts on the ratchet-pawl, no dashpot)")
    b1 = np.minimum(np.minimum(Lp, LR), L)
    b2 = np.minimum(np.maximum(Lp, LR), L)
    bounds = [(np.zeros(n), b1), (b1, b2), (b2, L)]
    # each segment's contact (x_s >= L_p) and dashpot (x_s >= L_R) flags hold from its start
    segs = [_segment(cpn, Lp <= xa, LR <= xa) for xa, _ in bounds]
    locked = _segment(cpn, np.ones(n), np.zeros(n), locked=True)
    crr = P["c"] * r ** 2
    tfac = 1.0 if cp.spline_torque == "M_hr" else cpn.A1

    def torque_coef(sg):
        return np.stack([tfac * sg.hM[:, 0] * M_in, tfac * sg.hF[:, 0] * crr * sg.dash,
                         tfac * sg.hC[:, 0]], axis=1)

    coef = np.stack([torque_coef(sg) for sg in segs] + [np.stack(
        [tfac * locked.hM[:, 0] * M_in, np.zeros(n), tfac * locked.hC[:, 0]], axis=1)], axis=1)

    def accel(sg, u, ws):
        FR = sg.dash * crr * np.maximum(u, 0.0)
        C1 = load_c1(cpn, ws, M_T)
        a = sg.hM[:, 2] * M_in + sg.hF[:, 2] * FR + sg.hC[:, 2] * C1
        s = sg.hM[:, 3] * M_in + sg.hF[:, 3] * FR + sg.hC[:, 3] * C1
        return a, s

    # segment 0 in ξ = sqrt(x): u = ω_r² + (2 p0 / r) ξ² + e keeps y > 0 at every RK stage
    a0, s0 = accel(segs[0], w_r ** 2, P["omega_0"])
    p0 = a0 - s0
    if np.any(p0 <= 0):
        raise InputError("the driving member does not overtake the driven one at contact "
                         "(dω_in/dt <= dω_s/dt): the clutch cannot start meshing")
    sg0 = segs[0]
    kq = 2.0 * p0 / r
    lim = np.sqrt(2.0 / (r * p0))

    # dt/dξ = 2ξ/(r y) rises from 0 to its limit within ξ ~ ω_r/sqrt(kq): for a small ω_r > 0
    # that is far inside the first RK4 step, which then missed a sixth of it (t1 1.2e-4 s
    # early at ω_r = 1e-6 rad/s, against the same t1 at ω_r = 0). Its part at constant
    # relative acceleration, y0 = sqrt(ω_r² + kq ξ²), is integrated exactly,
    # t0(ξ) = (y0 - ω_r)/p0, and RK4 takes only the smooth remainder (of time and of ω_s).
    def g_of(xi, y):
        return np.where(y > 0, 2.0 * xi / (r * np.where(y > 0, y, 1.0)), lim)

    def t0_of(xi):
        return (np.sqrt(w_r ** 2 + kq * xi ** 2) - w_r) / p0

    def f0(xi, st):
        e, nu, _ = st
        u = w_r ** 2 + kq * xi ** 2 + e
        ws = P["omega_0"] + s0 * t0_of(xi) + nu
        a, s = accel(sg0, u, ws)
        g = g_of(xi, np.sqrt(np.maximum(u, 0.0)))
        g0 = g_of(xi, np.sqrt(w_r ** 2 + kq * xi ** 2))
        return (2.0 * xi * 2.0 * ((a - s) - p0) / r, s * g - s0 * g0, g - g0)

    xi_end = np.sqrt(b1)
    st = _rk4(f0, (np.zeros(n), np.zeros(n), np.zeros(n)), xi_end / n_start, n_start,
              np.zeros(n))
    xi_nodes = xi_end[None, :] * (np.arange(n_start + 1)[:, None] / n_start)
    X = [xi_nodes ** 2]
    U = [np.stack([w_r ** 2 + kq * xi_nodes[k] ** 2 + st[k][0]
                   for k in range(n_start + 1)])]
    WS = [np.stack([P["omega_0"] + s0 * t0_of(xi_nodes[k]) + st[k][1]
                    for k in range(n_start + 1)])]
    T = [np.stack([t0_of(xi_nodes[k]) + st[k][2] for k in range(n_start + 1)])]
    SEG = [np.zeros(n_start + 1, dtype=int)]

    def fx(sg):
        def f(_x, st_):
            u, ws, _ = st_
            a, s = accel(sg, u, ws)
            inv = 1.0 / (r * np.sqrt(np.maximum(u, 1e-300)))
            return (2.0 * (a - s) / r, s * inv, inv)
        return f

    for k in (1, 2):
        sg = segs[k]
        xa, xb = bounds[k]
        start = (U[-1][-1], WS[-1][-1], T[-1][-1])
        dx = xb - xa
        lam = 2.0 * np.abs((sg.hF[:, 2] - sg.hF[:, 3]) * crr * sg.dash) / r
        if np.any(sg.dash > 0):
            # fine uniform steps over the first 40 e-folds of the decay, then coarse steps
            x_fine = np.minimum(dx, 40.0 / np.maximum(lam, 1e-300))
            nf = int(np.clip(np.ceil(np.max(lam * x_fine) / decay_step), n_smooth, n_decay))
            # past the decay the relative speed sits on its quasi-static level, but explicit
            # RK4 stays stable there only for lam*h < 2.79: a stiffer dashpot needs more steps
            # (else the coarse steps blow up to NaN; c ten times the bench's did)
            nc = max(n_smooth // 2,
                     int(np.ceil(np.max(lam * (dx - x_fine)) / _RK4_STIFF_STEP)))
            pieces = [(xa, x_fine, nf), (xa + x_fine, dx - x_fine, nc)]
        else:
            pieces = [(xa, dx, n_smooth)]
        for j, (x0, width, ns) in enumerate(pieces):
            sts = _rk4(fx(sg), start, width / ns, ns, x0)
            if j > 0:
                sts = sts[1:]
            xs = x0[None, :] + width[None, :] * (np.arange(ns + 1)[:, None] / ns)
            if j > 0:
                xs = xs[1:]
            X.append(xs)
            U.append(np.stack([s_[0] for s_ in sts]))
            WS.append(np.stack([s_[1] for s_ in sts]))
            T.append(np.stack([s_[2] for s_ in sts]))
            SEG.append(np.full(len(sts), k, dtype=int))
            start = sts[-1]
    x_all = np.concatenate(X).T
    u_all = np.maximum(np.concatenate(U).T, 0.0)
    ws_all = np.concatenate(WS).T
    t_all = np.concatenate(T).T
    seg_all = np.concatenate(SEG)
    # time derivatives at the nodes, each with its own segment's equations
    dudt = np.empty_like(u_all)
    dwsdt = np.empty_like(u_all)
    for k in range(3):
        m = seg_all == k
        sg = segs[k]
        uu, ww = u_all[:, m], ws_all[:, m]
        FR = sg.dash[:, None] * crr[:, None] * uu
        C1 = load_c1(_bcast(cpn, n), ww, M_T[:, None])
        a = sg.hM[:, 2, None] * M_in[:, None] + sg.hF[:, 2, None] * FR + sg.hC[:, 2, None] * C1
        s = sg.hM[:, 3, None] * M_in[:, None] + sg.hF[:, 3, None] * FR + sg.hC[:, 3, None] * C1
        dudt[:, m] = 2.0 * np.sqrt(uu) * (a - s)
        dwsdt[:, m] = s
    dxdt = r[:, None] * np.sqrt(u_all)
    # phase times
    idx_b1 = n_start
    t_b1 = t_all[:, idx_b1]
    last1 = np.nonzero(seg_all == 1)[0][-1]
    t_b2 = t_all[:, last1]
    t2 = t_all[:, -1]
    t_p = np.where(Lp <= LR, t_b1, t_b2)
    t_1 = np.where(LR < Lp, t_b1, t_b2)
    t_p = np.where(Lp >= L, np.nan, t_p)
    # before the finiteness check below: an unstable ω_s is the working torque's doing, if
    # no step before it was past the dashpot's stability (a step count too small for the
    # dashpot's decay, whose blow-up makes the later steps' times and speeds nonsense)
    h_c3 = np.stack([segs[k].hC[:, 3] for k in range(3)], axis=1)[:, seg_all]  # (n, nodes)
    lam_x = np.stack([2.0 * np.abs((segs[k].hF[:, 2] - segs[k].hF[:, 3]) * crr * segs[k].dash)
                      / r for k in range(3)], axis=1)[:, seg_all]  # 1/m, as for the steps above
    dashpot_unstable = lam_x[:, :-1] * np.diff(x_all, axis=1) > _RK4_STABLE
    sane = np.cumsum(dashpot_unstable, axis=1) == 0
    _check_load_stiffness(cpn, h_c3[:, :-1], ws_all[:, :-1], M_T, np.diff(t_all, axis=1),
                          "meshing phase", sane)
    bad = ~(np.isfinite(t2) & np.all(np.isfinite(u_all), axis=1)
            & np.all(np.isfinite(ws_all), axis=1))
    if np.any(bad):
        # never hand on NaN as a result (a stiff dashpot once did): say which trial it was
        k = int(np.flatnonzero(bad)[0])
        raise RuntimeError(f"the meshing solution of trial {k} (omega_r = {w_r[k]:g} rad/s, c = "
                           f"{P['c'][k]:g} kg/m) is not finite: RK4 steps too coarse for it; "
                           "simulate_meshing(..., method='ivp') is the reference solver")
    # lock-up: momentum-conserving rigid impact, then the locked clutch (row 3 -> a = s)
    y2 = np.sqrt(u_all[:, -1])
    w_s2 = ws_all[:, -1]
    J_drv = cpn.J_s + cpn.J_driven
    w_lock = (cpn.J_in * (w_s2 + y2) + J_drv * w_s2) / (cpn.J_in + J_drv)
    impulse = J_drv * (w_lock - w_s2)
    t_stop = float(np.max(t2) + tail) if t_end is None else float(t_end)
    t_stop = np.maximum(t_stop, t2 + 1e-9)
    hl = (t_stop - t2) / n_lock
    _check_load_stiffness(cpn, locked.hC[:, 3, None], w_lock[:, None], M_T, hl[:, None],
                          "locked phase")

    def fl(_t, st_):
        (ws,) = st_
        C1 = load_c1(cpn, ws, M_T)
        return (locked.hM[:, 3] * M_in + locked.hC[:, 3] * C1,)

    stl = _rk4(fl, (w_lock,), hl, n_lock, t2)
    wl = np.stack([s_[0] for s_ in stl]).T
    tl = t2[:, None] + hl[:, None] * np.arange(n_lock + 1)[None, :]
    dwl = np.stack([fl(None, (s_[0],))[0] for s_ in stl]).T
    t_all = np.concatenate([t_all, tl], axis=1)
    x_all = np.concatenate([x_all, np.broadcast_to(L[:, None], tl.shape)], axis=1)
    zero = np.zeros_like(tl)
    return MeshingBatch(
        cp=cp, omega_r=w_r, m_in=M_in, m_t=M_T, t=t_all, x=x_all,
        u=np.concatenate([u_all, zero], axis=1),
        omega_s=np.concatenate([ws_all, wl], axis=1),
        dudt=np.concatenate([dudt, zero], axis=1),
        dwsdt=np.concatenate([dwsdt, dwl], axis=1),
        dxdt=np.concatenate([dxdt, zero], axis=1),
        seg=np.concatenate([seg_all, np.full(n_lock + 1, 3, dtype=int)]),
        coef=coef, t_p=t_p, t1=t_1, t2=t2, omega_rel_lockup=y2, lockup_impulse=impulse)

def simulate_meshing(cp: ClutchParams, omega_r: float = 0.0, m_in: float = 6.0,
                     m_t: float = 12.0, *, t_end: float | None = None, tail: float = 0.5,
                     method: str = "x", rtol: float = 1e-10, atol: float = 1e-12,
                     ivp_method: str = "DOP853") -> MeshingResult:
    """Simulate one meshing of the SSS clutch, Eq. (15), phase changes located exactly.

    Parameters
    ----------
    cp : ClutchParams
        Scalar parameters.
    omega_r : rad/s
        Relative speed ω_in - ω_s at ratchet-pawl contact (0 ... :func:`omega_r_max`).
    m_in, m_t : N·m
        Engaging and working machine torques (paper: 6 and 12).
    t_end : s, optional
        End of the solution (default t2 + ``tail``).
    method : {"x", "ivp"}
        ``"x"``: position-domain RK4 (:func:`solve_meshing`, the solver the toolkit uses).
        ``"ivp"``: independent reference: ``solve_ivp`` in time (``ivp_method``, ``rtol``,
        ``atol``) on the plain formulation (``numpy.linalg.solve`` of the 4x4 at each call),
        terminal events at L_p, L_R and L, restarted per phase.

    Returns
    -------
    MeshingResult
    """
    if cp.n_trials != 1:
        raise InputError("simulate_meshing takes scalar parameters; use solve_meshing for a batch")
    if method == "ivp":
        return simulate_ivp(cp, float(omega_r), float(m_in), float(m_t), t_end, tail, rtol,
                             atol, ivp_method)
    if method != "x":
        raise InputError(f"method {method!r}: choose 'x' or 'ivp'")
    b = solve_meshing(cp, omega_r, m_in, m_t, t_end=t_end, tail=tail)
    ts = b.node_torque()[0]
    u = b.u[0]
    k = int(np.argmax(ts))

    def ev(tq):
        out = b.evaluate(tq[None, :])
        return {key: v[0] for key, v in out.items()}

    jumps = tuple(float(v) for v in b.jump_times()[0] if np.isfinite(v))
    return MeshingResult(t=b.t[0], T_s=ts, omega_in=b.omega_s[0] + np.sqrt(u),
                         omega_s=b.omega_s[0], x_s=b.x[0], t_p=float(b.t_p[0]),
                         t1=float(b.t1[0]), t2=float(b.t2[0]), peak=float(ts[k]),
                         peak_time=float(b.t[0, k]), jumps=jumps,
                         omega_rel_lockup=float(b.omega_rel_lockup[0]),
                         lockup_impulse=float(b.lockup_impulse[0]), omega_r=float(omega_r),
                         m_in=float(m_in), m_t=float(m_t), method="x", _evaluate=ev)


__all__ = ["ClutchParams", "MeshingBatch", "MeshingResult", "eq15_matrix", "load_c1",
           "omega_r_from_phi", "omega_r_max", "phi_r_max", "simulate_meshing", "solve_meshing",
           "REFERRALS", "SPLINE_TORQUES", "LOAD_LAWS", "LOCKUPS"]
