"""Independent reference solution of the SSS-clutch meshing, Eq. (15), in the time domain.

``scipy.integrate.solve_ivp`` on the plain formulation: the 4x4 system of Eq. (15) solved by
``numpy.linalg.solve`` at every right-hand-side call, terminal events at the thresholds L_p, L_R
and L, restarted per phase. It shares no code with the position-domain RK4 solver of
:mod:`toolkit.clutch` beyond the parameters, so the tests and the benchmark use it as the second
solver that the fast one is checked against (``simulate_meshing(..., method="ivp")``).
"""

from __future__ import annotations

import math

import numpy as np

from toolkit.clutch_solution import MeshingResult
from toolkit.errors import InputError


def simulate_ivp(cp, omega_r, m_in, m_t, t_end, tail, rtol, atol, ivp_method):
    """Reference: Eq. (15) solved as a 4x4 system at every call, events at each threshold.

    State (ω_in, ω_s, x_s): dω/dt from Eq. (15) with F_R of Eq. (2) and C1 of Eq. (11),
    dx_s/dt = v_s of Eq. (5) (x_s = ∫v_s dt, Eq. (13)); A1-A5 are written out here again from
    the paper's definitions, not taken from :class:`~toolkit.clutch_params.ClutchParams`. After
    full travel the same momentum-conserving lock-up as the fast solver (not in the paper;
    ``lockup``). Arguments as :func:`toolkit.clutch.simulate_meshing` takes them.
    """
    from scipy.integrate import solve_ivp

    cp.check()
    p = cp.take(0)
    tb, ta1 = math.tan(p.beta), math.cos(p.alpha1)
    r = p.D_t / (2 * tb)
    A1 = 1 + tb * p.f_h / ta1
    A2 = 2 * (tb * ta1 - p.f_h) / (p.D_t * ta1)
    A4 = p.m_s * p.D_t / (2 * tb)
    J_tilde = p.i ** 2 * p.J_front + p.J_rear
    A5 = -(p.J_out + J_tilde / (p.i ** 2 if p.referral == "i2" else p.i))
    tfac = 1.0 if p.spline_torque == "M_hr" else A1

    def c1(ws):
        m_pro = p.i * m_t * ((ws / p.omega_0) ** 2 if p.load_law == "propeller" else 1.0)
        return (m_pro - p.i * m_t) / p.i

    def system(w_in, w_s, gear, dash, locked):
        A3 = (-2 * p.f_g / (p.D_g * math.cos(p.alpha3)) if gear
              else -2 * p.f_p / (p.D_p * math.cos(p.alpha2)))
        row3 = [0.0, 0.0, 1.0, -1.0] if locked else [A2, A3, -A4, A4]
        M = np.array([[A1, 0.0, p.J_in, 0.0], [A1, -1.0, 0.0, -p.J_s], row3,
                      [0.0, 1.0, 0.0, A5]])
        rel = w_in - w_s
        F_R = p.c * r ** 2 * rel ** 2 if (dash and not locked) else 0.0
        rhs = np.array([m_in, 0.0, 0.0 if locked else F_R, c1(w_s)])
        return np.linalg.solve(M, rhs)

    def rhs_fn(flags):
        def f(_t, y):
            z = system(y[0], y[1], *flags, False)
            v_s = r * (y[0] - y[1]) if y[0] >= y[1] else 0.0  # Eq. (5)
            return [z[2], z[3], v_s]
        return f

    thresholds = sorted({("gear", p.L_p), ("dash", p.L_R)}, key=lambda v: v[1])
    y = np.array([p.omega_0 + omega_r, p.omega_0, 0.0])
    t0 = 0.0
    gear = dash = False
    pieces, times = [], {"gear": math.nan, "dash": math.nan}
    targets = [(k, v) for k, v in thresholds if v < p.L] + [("end", p.L)]
    for what, x_next in targets:
        def event(_t, yy, x_next=x_next):
            return yy[2] - x_next
        event.terminal = True
        event.direction = 1
        # a stiff dashpot (c 10x the bench's) makes the explicit default's trial stages
        # overflow; the step control rejects them, so the warnings say nothing
        with np.errstate(over="ignore", invalid="ignore"):
            sol = solve_ivp(rhs_fn((gear, dash)), (t0, t0 + 100.0), y, method=ivp_method,
                            rtol=rtol, atol=atol, events=event, dense_output=True)
        if sol.status != 1:
            raise InputError(f"meshing did not reach x_s = {x_next} m within 100 s")
        te = float(sol.t_events[0][0])
        pieces.append((t0, te, sol.sol, (gear, dash, False)))
        y = sol.y_events[0][0].copy()
        y[2] = x_next
        t0 = te
        if what == "gear":
            gear, times["gear"] = True, te
        elif what == "dash":
            dash, times["dash"] = True, te
    t2 = t0
    rel = y[0] - y[1]
    J_drv = p.J_s - A5
    w_lock = (p.J_in * y[0] + J_drv * y[1]) / (p.J_in + J_drv)
    impulse = J_drv * (w_lock - y[1])
    t_stop = t2 + tail if t_end is None else max(float(t_end), t2 + 1e-9)

    def f_lock(_t, yy):
        z = system(yy[0], yy[0], True, False, True)
        return [z[3]]

    sl = solve_ivp(f_lock, (t2, t_stop), [w_lock], method=ivp_method, rtol=rtol, atol=atol,
                   dense_output=True)

    def lock_sol(tt, sl=sl):
        w = sl.sol(tt)[0]
        return np.vstack([w, w, np.full_like(w, p.L)])

    pieces.append((t2, t_stop, lock_sol, (True, False, True)))

    def ev(tq):
        out = {k: np.full(tq.shape, np.nan) for k in ("T_s", "omega_in", "omega_s", "x_s")}
        for j, (ta, tb_, solf, flags) in enumerate(pieces):
            last = j == len(pieces) - 1
            m = (tq >= ta) & ((tq < tb_) | (last & (tq >= tb_)))
            if j == 0:
                m |= tq < ta
            if not np.any(m):
                continue
            yy = solf(tq[m])
            ts = np.array([system(a, b_, *flags)[0] for a, b_ in zip(yy[0], yy[1])]) * tfac
            if flags[2] and p.lockup == "pulse":
                ts = ts + np.where(tq[m] < t2 + p.lockup_duration, impulse / p.lockup_duration,
                                   0.0)
            out["T_s"][m] = ts
            out["omega_in"][m], out["omega_s"][m], out["x_s"][m] = yy[0], yy[1], yy[2]
        return out

    nodes_t, nodes = [], []
    for ta, tb_, solf, flags in pieces:
        tt = np.linspace(ta, tb_, 400)
        yy = solf(tt)
        ts = np.array([system(a, b_, *flags)[0] for a, b_ in zip(yy[0], yy[1])]) * tfac
        if flags[2] and p.lockup == "pulse":
            ts = ts + np.where(tt < t2 + p.lockup_duration, impulse / p.lockup_duration, 0.0)
        nodes_t.append(tt)
        nodes.append(np.vstack([ts, yy]))
    tn = np.concatenate(nodes_t)
    nd = np.concatenate(nodes, axis=1)
    k = int(np.argmax(nd[0]))
    jumps = [v for v in (times["gear"], times["dash"], t2) if np.isfinite(v)]
    if p.lockup == "pulse":
        jumps.append(t2 + p.lockup_duration)
    return MeshingResult(t=tn, T_s=nd[0], omega_in=nd[1], omega_s=nd[2], x_s=nd[3],
                         t_p=times["gear"], t1=times["dash"], t2=t2, peak=float(nd[0, k]),
                         peak_time=float(tn[k]), jumps=tuple(sorted(jumps)),
                         omega_rel_lockup=float(rel), lockup_impulse=float(impulse),
                         omega_r=omega_r, m_in=m_in, m_t=m_t, method="ivp", _evaluate=ev)
