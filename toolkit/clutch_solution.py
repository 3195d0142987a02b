"""A solved SSS-clutch meshing, Eq. (15): node grids, dense output of T_s(t), one-trial results.

:class:`MeshingBatch` holds the event-exact solutions of a batch of trials as the position-domain
solver of :mod:`toolkit.clutch` leaves them (per-trial node grids, phase jumps as double nodes,
T_s linear in the squared relative speed and in C1 of Eq. (11) per segment) and evaluates T_s
and the states anywhere by cubic Hermite interpolation (:meth:`MeshingBatch.sample_torque`,
:meth:`MeshingBatch.evaluate`). :class:`MeshingResult` is one meshing from contact to past
lock-up, as :func:`toolkit.clutch.simulate_meshing` returns it from either solver (the reference
:mod:`toolkit.clutch_reference` builds it too): phase times, the exact peak, the jumps, the
phases. The equations they evaluate are in :mod:`toolkit.clutch_equations`;
:mod:`toolkit.clutch` re-exports both classes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from toolkit.clutch_equations import _bcast, load_c1
from toolkit.clutch_params import ClutchParams


@dataclass(frozen=True)
class MeshingBatch:
    """Event-exact meshing solutions of a batch of trials, on per-trial node grids.

    Nodes are shared in count (not in time) by all trials; ``seg[k]`` is node k's segment
    (0-2: position segments bounded by min(L_p, L_R), max(L_p, L_R), L; 3: locked). A segment
    boundary appears twice (end of one segment, start of the next) at the same time, so a jump
    of T_s is represented exactly. Evaluate anywhere with :meth:`evaluate`.

    Attributes
    ----------
    cp : ClutchParams
    omega_r, m_in, m_t : (n,) arrays, rad/s, N·m, N·m
    t, x, u, omega_s, dudt, dwsdt, dxdt : (n, nodes) arrays
        Time s, axial travel m, squared relative speed (rad/s)², driven speed rad/s and their
        time derivatives.
    seg : (nodes,) int array
    coef : (n, 4 segments, 3) array
        T_s = coef[..., 0] + coef[..., 1]·u + coef[..., 2]·C1(ω_s) per segment.
    t_p, t1, t2 : (n,) arrays, s
        Ratchet-pawl separation (x_s = L_p), dashpot onset (x_s = L_R), meshing complete (x_s = L).
    omega_rel_lockup, lockup_impulse : (n,) arrays
        Relative speed at t2 (rad/s) and the angular impulse of the rigid lock-up (N·m·s).
    """

    cp: ClutchParams
    omega_r: np.ndarray
    m_in: np.ndarray
    m_t: np.ndarray
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    omega_s: np.ndarray
    dudt: np.ndarray
    dwsdt: np.ndarray
    dxdt: np.ndarray
    seg: np.ndarray
    coef: np.ndarray
    t_p: np.ndarray
    t1: np.ndarray
    t2: np.ndarray
    omega_rel_lockup: np.ndarray
    lockup_impulse: np.ndarray

    @property
    def n_trials(self) -> int:
        return self.t.shape[0]

    def node_torque(self) -> np.ndarray:
        """T_s at the nodes, N·m, (n, nodes)."""
        c = self.coef[:, self.seg, :]
        c1 = load_c1(_bcast(self.cp, self.n_trials), self.omega_s, self.m_t[:, None])
        return c[..., 0] + c[..., 1] * self.u + c[..., 2] * c1 + self._pulse(self.t, self.seg)

    def _pulse(self, t, seg) -> np.ndarray:
        if self.cp.lockup != "pulse":
            return np.zeros_like(t)
        tau = self.cp.lockup_duration
        t2 = self.t2[:, None]
        on = (seg == 3) & (t >= t2) & (t < t2 + tau)
        return np.where(on, (self.lockup_impulse / tau)[:, None], 0.0)

    @property
    def peak(self) -> np.ndarray:
        """Largest T_s, N·m (the dashpot-onset value t1+ in practice), (n,)."""
        return self.node_torque().max(axis=1)

    @property
    def peak_time(self) -> np.ndarray:
        tt = self.node_torque()
        k = tt.argmax(axis=1)
        return self.t[np.arange(self.n_trials), k]

    def jump_times(self) -> np.ndarray:
        """Times at which T_s jumps, (n, 3 or 4): t_p, t1, t2 (and t2 + pulse width)."""
        cols = [self.t_p, self.t1, self.t2]
        if self.cp.lockup == "pulse":
            cols.append(self.t2 + self.cp.lockup_duration)
        return np.stack(cols, axis=1)

    def sample_torque(self, tq) -> np.ndarray:
        """T_s at query times, N·m, (n, k): cubic Hermite of T_s itself between nodes.

        Faster than :meth:`evaluate` (one interpolation instead of three); exact at the nodes,
        value after the jump at a jump time. ``tq``: (k,) common or (n, k) per trial, s.
        """
        n = self.n_trials
        tq = np.asarray(tq, dtype=float)
        tq = np.broadcast_to(tq, (n, tq.shape[-1])) if tq.ndim == 1 else tq
        c = self.coef[:, self.seg, :]
        cpb = _bcast(self.cp, n)
        ts = self.node_torque() - self._pulse(self.t, self.seg)
        if self.cp.load_law == "propeller":
            dc1 = 2.0 * self.m_t[:, None] * self.omega_s / cpb.omega_0 ** 2
        else:
            dc1 = np.zeros_like(self.omega_s)
        dts = c[..., 1] * self.dudt + c[..., 2] * dc1 * self.dwsdt
        nodes = self.t.shape[1]
        out = np.empty(tq.shape)
        for k in range(n):
            tk = self.t[k]
            idx = np.clip(np.searchsorted(tk, tq[k], side="right") - 1, 0, nodes - 2)
            t0 = tk[idx]
            h = tk[idx + 1] - t0
            safe = np.where(h > 0, h, 1.0)
            s = np.where(h > 0, (tq[k] - t0) / safe, 0.0)
            y0, y1 = ts[k, idx], ts[k, idx + 1]
            d0, d1 = dts[k, idx] * h, dts[k, idx + 1] * h
            # Hermite in Horner form
            a2 = -3.0 * y0 + 3.0 * y1 - 2.0 * d0 - d1
            a3 = 2.0 * y0 - 2.0 * y1 + d0 + d1
            out[k] = y0 + s * (d0 + s * (a2 + s * a3))
        if self.cp.lockup == "pulse":
            tau = self.cp.lockup_duration
            t2 = self.t2[:, None]
            out += np.where((tq >= t2) & (tq < t2 + tau), (self.lockup_impulse / tau)[:, None],
                            0.0)
        return out

    def evaluate(self, tq) -> dict:
        """States and T_s at query times (cubic Hermite on the nodes, exact at the nodes).

        Parameters
        ----------
        tq : (k,) or (n, k) array, s
            Query times; at a jump time the value after the jump is returned.

        Returns
        -------
        dict of (n, k) arrays: ``T_s`` N·m, ``omega_in``, ``omega_s`` rad/s, ``x_s`` m.
        """
        n = self.n_trials
        tq = np.asarray(tq, dtype=float)
        tq = np.broadcast_to(tq, (n, tq.shape[-1])) if tq.ndim == 1 else tq
        nodes = self.t.shape[1]
        idx = np.empty(tq.shape, dtype=np.intp)
        for k in range(n):
            idx[k] = np.searchsorted(self.t[k], tq[k], side="right") - 1
        idx = np.clip(idx, 0, nodes - 2)
        rows = np.arange(n)[:, None]
        t0, t1 = self.t[rows, idx], self.t[rows, idx + 1]
        h = t1 - t0
        safe = np.where(h > 0, h, 1.0)
        s = np.where(h > 0, (tq - t0) / safe, 0.0)
        h00 = 2 * s ** 3 - 3 * s ** 2 + 1
        h10 = s ** 3 - 2 * s ** 2 + s
        h01 = -2 * s ** 3 + 3 * s ** 2
        h11 = s ** 3 - s ** 2

        def herm(v, dv):
            return (h00 * v[rows, idx] + h10 * h * dv[rows, idx]
                    + h01 * v[rows, idx + 1] + h11 * h * dv[rows, idx + 1])

        u = np.maximum(herm(self.u, self.dudt), 0.0)
        ws = herm(self.omega_s, self.dwsdt)
        xs = herm(self.x, self.dxdt)
        seg = self.seg[idx]
        c = self.coef[rows, seg, :]
        c1 = load_c1(_bcast(self.cp, n), ws, self.m_t[:, None])
        ts = c[..., 0] + c[..., 1] * u + c[..., 2] * c1 + self._pulse(tq, seg)
        return {"T_s": ts, "omega_in": ws + np.sqrt(u), "omega_s": ws, "x_s": xs}

# -- one trial ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MeshingResult:
    """One meshing, Eq. (15), from ratchet-pawl contact (t = 0) to past lock-up.

    Attributes
    ----------
    t, T_s, omega_in, omega_s, x_s : arrays
        Solution nodes: time s, helical-spline torque N·m (M_hr, or A1·M_hr with
        ``spline_torque="M_hr+M_fr"``; plus the lock-up pulse with ``lockup="pulse"``), driving
        and middle/driven member speeds rad/s (ω_s = ω_out, Eq. (7)), axial travel m
        (Eq. (13)). A jump appears as two nodes at the same time.
    t_p, t1, t2 : float, s
        Ratchet-pawl separation (x_s = L_p; NaN if L_p >= L), dashpot onset (x_s = L_R, the
        impact), meshing complete (x_s = L).
    peak, peak_time : float
        Largest T_s (N·m) and when (s): the value just after t1.
    jumps : tuple of float
        Times at which T_s is discontinuous (pass them to the Newmark integration).
    omega_rel_lockup : float, rad/s
        Relative speed ω_in - ω_s left at t2.
    lockup_impulse : float, N·m·s
        Angular impulse of the rigid lock-up that removes it (``cp.lockup``).
    omega_r, m_in, m_t : float
        Inputs. ``method``: ``"x"`` (position-domain RK4) or ``"ivp"`` (solve_ivp reference).
    """

    t: np.ndarray
    T_s: np.ndarray
    omega_in: np.ndarray
    omega_s: np.ndarray
    x_s: np.ndarray
    t_p: float
    t1: float
    t2: float
    peak: float
    peak_time: float
    jumps: tuple
    omega_rel_lockup: float
    lockup_impulse: float
    omega_r: float
    m_in: float
    m_t: float
    method: str
    _evaluate: Any = None

    def torque(self, t) -> np.ndarray:
        """T_s at arbitrary times (dense output; after a jump at an exact jump time), N·m."""
        return self.evaluate(t)["T_s"]

    def evaluate(self, t) -> dict:
        """``T_s``, ``omega_in``, ``omega_s``, ``x_s`` at arbitrary times (arrays like ``t``)."""
        return self._evaluate(np.atleast_1d(np.asarray(t, dtype=float)))

    @property
    def phases(self) -> tuple:
        """(name, start, end) of each phase, s."""
        out = []
        marks = sorted([(self.t_p, "main gear"), (self.t1, "dashpot")],
                       key=lambda m: (math.inf if math.isnan(m[0]) else m[0]))
        start, name = 0.0, "ratchet-pawl"
        label = {"main gear": "main gear", "dashpot": "dashpot"}
        current = [name]
        for tm, what in marks:
            if math.isnan(tm) or tm >= self.t2:
                continue
            out.append((" + ".join(current), start, tm))
            if what == "main gear":
                current = ["main gear" if c == "ratchet-pawl" else c for c in current]
            else:
                current = current + [label[what]]
            start = tm
        out.append((" + ".join(current), start, self.t2))
        out.append(("locked", self.t2, float(self.t[-1])))
        return tuple(out)

    def to_dict(self) -> dict:
        return {"omega_r": self.omega_r, "m_in": self.m_in, "m_t": self.m_t,
                "t_p": self.t_p, "t1": self.t1, "t2": self.t2, "peak": self.peak,
                "peak_time": self.peak_time, "omega_rel_lockup": self.omega_rel_lockup,
                "lockup_impulse": self.lockup_impulse, "method": self.method,
                "phases": [list(p) for p in self.phases]}

    def to_frame(self) -> pd.DataFrame:
        return pd.DataFrame({"t": self.t, "T_s": self.T_s, "omega_in": self.omega_in,
                             "omega_s": self.omega_s, "x_s": self.x_s})
