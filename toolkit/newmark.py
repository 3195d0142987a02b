"""Batched Newmark-beta integration of a linear shaft line (Eq. 16-17, "the Newmark method").

The scheme, at fixed step ``dt`` with parameters ``beta``, ``gamma`` (average acceleration
``beta = 1/4, gamma = 1/2`` by default: unconditionally stable, second order, no numerical
damping)::

    x[n+1] = x[n] + dt v[n] + dt**2 ((1/2 - beta) a[n] + beta a[n+1])
    v[n+1] = v[n] + dt ((1 - gamma) a[n] + gamma a[n+1])
    M a[n+1] + C v[n+1] + K x[n+1] = f[n+1]

solved through the effective stiffness ``M + gamma dt C + beta dt**2 K``, factorised once
(Cholesky). Because the line is linear and time invariant, one step is an exact linear map
``z[n+1] = A z[n] + B0 f[n] + B1 f[n+1]`` on ``z = (x, v)``. Two evaluations of that same map:

``method="modal"`` (default)
    The M-orthonormal change of coordinates ``x = R p + Phi eta`` (rigid-body modes ``R``,
    elastic modes ``Phi``) leaves the Newmark recurrence unchanged (it is linear with scalar
    coefficients) and splits it exactly into the rigid-body part, a running sum
    (``numpy.cumsum``), and the elastic part, whose step matrix is diagonalised once; each
    eigen-coordinate is then a first-order recurrence run in C by ``scipy.signal.lfilter`` over a
    whole batch of trials at once. No Python loop over trials or over time steps.
``method="step"``
    The step map applied as a matrix product per time step, vectorised over trials (used when the
    diagonalisation is ill conditioned, and as the cross-check in the tests).

Both give the Newmark solution itself, not an approximation of it (agreement ~1e-12).

Load jumps: :func:`toolkit.load_jumps.jump_correct` keeps second order across a load that jumps
inside a step (the dashpot onset); re-exported here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
import scipy.linalg
import scipy.signal

from toolkit.errors import InputError
from toolkit.load_jumps import jump_correct
from toolkit.shafting import ShaftLine

#: Default time step, s: 10 steps per ms-scale pulse, (omega_max dt)**2/12 < 4e-4 for the
#: bench (110 Hz highest mode), 10x finer than the 1 kHz torque-meter sampling.
DEFAULT_DT = 1e-4

OUTPUTS = ("theta", "omega", "section_torque")

# elements of complex workspace per chunk of trials (bounds memory for big batches)
_CHUNK_ELEMENTS = 4_000_000

# m*n*k below which OpenBLAS runs a matrix product on one thread (65536 x its default
# GEMM_MULTITHREAD_THRESHOLD of 4), halved for margin
_GEMM_SINGLE_THREAD = 131_072


def step_matrices(M: np.ndarray, C: np.ndarray, K: np.ndarray, dt: float, beta: float = 0.25,
                  gamma: float = 0.5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The Newmark step as a linear map ``z[n+1] = A z[n] + B0 f[n] + B1 f[n+1]``, z = (x, v).

    ``a[n]`` is eliminated with the equation of motion at node n. The effective stiffness
    ``M + gamma dt C + beta dt**2 K`` is factorised once (Cholesky, LU if not positive definite).

    Parameters
    ----------
    M, C, K : (ndof, ndof) kg·m², N·m·s/rad, N·m/rad
    dt : float, s
    beta, gamma : Newmark parameters

    Returns
    -------
    A : (2 ndof, 2 ndof);  B0, B1 : (2 ndof, ndof)
    """
    n = M.shape[0]
    eye = np.eye(n)
    Mi = np.linalg.inv(M)
    keff = M + gamma * dt * C + beta * dt**2 * K
    try:
        fac = scipy.linalg.cho_factor(keff)
        solve = lambda b: scipy.linalg.cho_solve(fac, b)  # noqa: E731
    except np.linalg.LinAlgError:
        lu = scipy.linalg.lu_factor(keff)
        solve = lambda b: scipy.linalg.lu_solve(lu, b)  # noqa: E731
    ax, av, af = -Mi @ K, -Mi @ C, Mi                      # a[n] = ax x + av v + af f0
    c1, c2 = (0.5 - beta) * dt**2, (1 - gamma) * dt
    Xx, Xv, Xf = eye + c1 * ax, dt * eye + c1 * av, c1 * af  # predictors
    Vx, Vv, Vf = c2 * ax, eye + c2 * av, c2 * af
    Ax1 = -solve(C @ Vx + K @ Xx)                            # a[n+1]
    Av1 = -solve(C @ Vv + K @ Xv)
    Af0 = -solve(C @ Vf + K @ Xf)
    Af1 = solve(eye)
    b, g = beta * dt**2, gamma * dt
    A = np.block([[Xx + b * Ax1, Xv + b * Av1], [Vx + g * Ax1, Vv + g * Av1]])
    B0 = np.vstack([Xf + b * Af0, Vf + g * Af0])
    B1 = np.vstack([b * Af1, g * Af1])
    return A, B0, B1


@dataclass(frozen=True, eq=False)
class NewmarkResult:
    """Response of a shaft line to a batch of loads.

    Attributes
    ----------
    time : ndarray (steps,), s
    theta, omega : ndarray (trials, steps, ndof) or None
        Referred angles (rad) and speeds (rad/s), if requested.
    section_torque : ndarray (trials, steps, nsections) or None
        Physical section torques, N·m, on their own shafts, if requested.
    section_max, section_min : ndarray (trials, nsections)
        Largest and smallest section torque over the run, N·m (always computed).
    dof_names, sections : tuple of str
    dt, beta, gamma : float
    method : str
        ``"modal"`` or ``"step"``.
    """

    time: np.ndarray
    theta: np.ndarray | None
    omega: np.ndarray | None
    section_torque: np.ndarray | None
    section_max: np.ndarray
    section_min: np.ndarray
    dof_names: tuple[str, ...]
    sections: tuple[str, ...]
    dt: float
    beta: float
    gamma: float
    method: str

    @property
    def peak(self) -> np.ndarray:
        """max |T| per trial and section, N·m (the ``peak`` amplitude from rest)."""
        return np.maximum(np.abs(self.section_max), np.abs(self.section_min))

    @property
    def half_pp(self) -> np.ndarray:
        """(max T - min T)/2 per trial and section, N·m."""
        return 0.5 * (self.section_max - self.section_min)

    def peaks(self) -> dict[str, np.ndarray]:
        """Section name -> peak |T| per trial, N·m."""
        return {s: self.peak[:, i] for i, s in enumerate(self.sections)}

    def to_dict(self) -> dict:
        return {"dt": self.dt, "beta": self.beta, "gamma": self.gamma, "method": self.method,
                "steps": int(self.time.size), "trials": int(self.section_max.shape[0]),
                "sections": {s: {"peak": self.peak[:, i].tolist(),
                                 "max": self.section_max[:, i].tolist(),
                                 "min": self.section_min[:, i].tolist()}
                             for i, s in enumerate(self.sections)}}

    def to_frame(self, trial: int = 0) -> pd.DataFrame:
        """Time series of one trial: section torques, angles and speeds that were kept."""
        cols = {"time": self.time}
        if self.section_torque is not None:
            cols.update({f"torque.{s}": self.section_torque[trial, :, i]
                         for i, s in enumerate(self.sections)})
        for label, arr in (("theta", self.theta), ("omega", self.omega)):
            if arr is not None:
                cols.update({f"{label}.{d}": arr[trial, :, i] for i, d in enumerate(self.dof_names)})
        return pd.DataFrame(cols)


class NewmarkSolver:
    """Newmark-beta for one shaft line and step, precomputed once, reusable for many batches.

    Parameters
    ----------
    line : ShaftLine
    dt : float, s
    beta, gamma : float
        Newmark parameters (default average acceleration).
    method : {"auto", "modal", "step"}
        ``auto`` uses ``modal`` unless the elastic step matrix is ill conditioned to diagonalise.
    """

    def __init__(self, line: ShaftLine, dt: float = DEFAULT_DT, *, beta: float = 0.25,
                 gamma: float = 0.5, method: str = "auto"):
        if not (dt > 0 and math.isfinite(dt)):
            raise InputError(f"time step must be > 0, got {dt}")
        if method not in ("auto", "modal", "step"):
            raise InputError(f"method must be auto, modal or step, got {method!r}")
        if gamma < 0.5 or beta < 0:
            raise InputError(f"Newmark needs gamma >= 1/2 and beta >= 0 (got {beta}, {gamma})")
        self.line, self.dt, self.beta, self.gamma = line, float(dt), float(beta), float(gamma)
        M, C, K = line.M, line.C, line.K
        self._step = None
        self.method = "step" if method == "step" else "modal"
        if self.method == "modal":
            lam, phi = scipy.linalg.eigh(K, M)
            rigid = np.abs(lam) < 1e-9 * max(abs(lam).max(), 1.0)
            R, P = phi[:, rigid], phi[:, ~rigid]
            if R.size and np.abs(C @ R).max() > 1e-9 * max(np.abs(C).max(), 1e-300):
                ok = False  # damping acts on the rigid-body mode: no exact split
            else:
                Ce = P.T @ C @ P
                Ae, B0e, B1e = step_matrices(np.eye(P.shape[1]), Ce, np.diag(lam[~rigid]),
                                             dt, beta, gamma)
                mu, V = np.linalg.eig(Ae)
                ok = np.linalg.cond(V) < 1e8
            if ok:
                U = np.linalg.inv(V)
                self._R, self._P, self._mu, self._V = R, P, mu, V
                self._G0, self._G1 = U @ B0e @ P.T, U @ B1e @ P.T   # (2m, ndof) per-mode input
                self._U = U
                # conjugate pairs: keep Im > 0 (weight 2) and real eigenvalues (weight 1)
                imag = mu.imag
                tol = 1e-12
                keep = imag > tol
                real = np.abs(imag) <= tol
                self._modes = np.flatnonzero(keep | real)
                self._weight = np.where(keep, 2.0, 1.0)[self._modes]
            elif method == "modal":
                raise InputError("modal Newmark: the step matrix cannot be diagonalised "
                                 "accurately for this line; use method='step'")
            else:
                self.method = "step"

    @property
    def step_map(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B0, B1)`` of the full line: ``z[n+1] = A z[n] + B0 f[n] + B1 f[n+1]``."""
        if self._step is None:
            line = self.line
            self._step = step_matrices(line.M, line.C, line.K, self.dt, self.beta, self.gamma)
        return self._step

    # ---- outputs as linear maps of (x, v) -------------------------------------------------
    def _output_map(self, outputs: Sequence[str], damping_torque: bool) -> tuple[np.ndarray, list]:
        line, n = self.line, self.line.ndof
        blocks, slices, start = [], [], 0
        for name in outputs:
            if name == "theta":
                W = np.hstack([np.eye(n), np.zeros((n, n))])
            elif name == "omega":
                W = np.hstack([np.zeros((n, n)), np.eye(n)])
            else:
                Sc = line.section_damping if damping_torque else np.zeros_like(line.section_damping)
                W = np.hstack([line.section_stiffness, Sc])
            blocks.append(W)
            slices.append((name, slice(start, start + W.shape[0])))
            start += W.shape[0]
        return np.vstack(blocks), slices

    def run(self, load, *, jumps=None, outputs: Sequence[str] | str = OUTPUTS,
            theta0=None, omega0=None, steps: int | None = None,
            damping_torque: bool = False) -> NewmarkResult:
        """Integrate a batch of loads; see :func:`newmark` for the parameters."""
        line, dt, n = self.line, self.dt, self.line.ndof
        if isinstance(outputs, str):
            outputs = () if outputs == "peaks" else (outputs,)
        for o in outputs:
            if o not in OUTPUTS:
                raise InputError(f"unknown output {o!r}; choose from {OUTPUTS} or 'peaks'")
        outputs = tuple(dict.fromkeys(outputs))
        f, general = self._load_array(load, steps)
        trials, nsteps = f.shape[:2]
        time = dt * np.arange(nsteps)
        f = jump_correct(f, dt, jumps)
        x0 = self._initial(theta0, trials, "theta0")
        v0 = self._initial(omega0, trials, "omega0")
        wanted = tuple(dict.fromkeys((*outputs, "section_torque")))
        W, slices = self._output_map(wanted, damping_torque)
        nout = W.shape[0]
        store = {name: np.empty((trials, nsteps, sl.stop - sl.start)) for name, sl in slices
                 if name in outputs}
        smax = np.empty((trials, len(line.sections)))
        smin = np.empty_like(smax)
        width = nsteps * max(2 * n, nout, 8) * (4 if general else 3)
        chunk = max(1, _CHUNK_ELEMENTS // max(width, 1))
        run = self._run_modal if self.method == "modal" else self._run_step
        for lo in range(0, trials, chunk):
            hi = min(trials, lo + chunk)
            out = run(f[lo:hi], general, x0[lo:hi], v0[lo:hi], W)  # (chunk, nout, steps)
            for name, sl in slices:
                if name in store:
                    store[name][lo:hi] = out[:, sl].transpose(0, 2, 1)
                if name == "section_torque":
                    smax[lo:hi] = out[:, sl].max(axis=2)
                    smin[lo:hi] = out[:, sl].min(axis=2)
        return NewmarkResult(time=time, theta=store.get("theta"), omega=store.get("omega"),
                             section_torque=store.get("section_torque"), section_max=smax,
                             section_min=smin, dof_names=line.dof_names, sections=line.sections,
                             dt=dt, beta=self.beta, gamma=self.gamma, method=self.method)

    def _load_array(self, load, steps):
        line = self.line
        if callable(load):
            if steps is None:
                raise InputError("a callable load needs steps=")
            load = load(self.dt * np.arange(int(steps)))
        f = np.asarray(load, dtype=float)
        if f.ndim == 1:
            f = f[None, :]
        if f.ndim == 3:
            if f.shape[2] != line.ndof:
                raise InputError(f"load of shape {f.shape}: last axis must be ndof={line.ndof}")
            general = True
        elif f.ndim == 2:
            general = False
        else:
            raise InputError(f"load must be (steps,), (trials, steps) or (trials, steps, ndof); "
                             f"got shape {f.shape}")
        if f.shape[1] < 2:
            raise InputError("load needs at least 2 time steps")
        if not np.all(np.isfinite(f)):
            raise InputError("load has NaN or infinite values")
        return f, general

    def _initial(self, value, trials, name):
        n = self.line.ndof
        if value is None:
            return np.zeros((trials, n))
        v = np.asarray(value, dtype=float)
        try:
            return np.broadcast_to(v, (trials, n)).copy()
        except ValueError:
            raise InputError(f"{name} shape {v.shape} does not fit ({trials}, {n})") from None

    def _generalised(self, f, general):
        """Referred generalised forces (chunk, steps, ndof)."""
        if general:
            return f
        g = np.zeros(f.shape + (self.line.ndof,))
        g[..., self.line.input_dof] = self.line.input_ratio * f
        return g

    def _run_step(self, f, general, x0, v0, W):
        """Step map as one matrix product per time step over the whole batch."""
        A, B0, B1 = self.step_map
        g = self._generalised(f, general)           # (c, s, n)
        z = np.concatenate([x0, v0], axis=1)        # (c, 2n)
        out = np.empty((f.shape[0], W.shape[0], f.shape[1]))
        out[:, :, 0] = z @ W.T
        drive = g[:, :-1] @ B0.T + g[:, 1:] @ B1.T  # (c, s-1, 2n)
        At, Wt = A.T, W.T
        for k in range(f.shape[1] - 1):
            z = z @ At + drive[:, k]
            out[:, :, k + 1] = z @ Wt
        return out

    def _run_modal(self, f, general, x0, v0, W):
        """Rigid-body part by running sums, elastic part by modal IIR filters; (c, nout, s)."""
        line, dt, beta, gamma = self.line, self.dt, self.beta, self.gamma
        c, s = f.shape[:2]
        n = line.ndof
        Wx, Wv = W[:, :n], W[:, n:]
        M = line.M
        R, P = self._R, self._P
        out = None
        WR = np.hstack([Wx @ R, Wv @ R]) if R.size else np.zeros((W.shape[0], 0))
        # rigid-body part: free unit masses under Newmark, exactly a running sum (section
        # torques do not see it: skipped when no requested output does)
        if R.size and np.abs(WR).max() > 1e-12 * max(np.abs(W).max(), 1e-300):
            nr = R.shape[1]
            if general:
                gr = np.einsum("csn,nr->crs", f, R)          # (c, nr, s)
            else:
                gr = (line.input_ratio * R[line.input_dof])[None, :, None] * f[:, None, :]
            p0, pd0 = x0 @ M @ R, v0 @ M @ R                 # (c, nr)
            dv = dt * ((1 - gamma) * gr[..., :-1] + gamma * gr[..., 1:])
            vel = np.concatenate([np.zeros((c, nr, 1)), np.cumsum(dv, axis=2)], axis=2)
            vel += pd0[:, :, None]
            dx = dt * vel[..., :-1] + dt**2 * ((0.5 - beta) * gr[..., :-1] + beta * gr[..., 1:])
            pos = np.concatenate([np.zeros((c, nr, 1)), np.cumsum(dx, axis=2)], axis=2)
            pos += p0[:, :, None]
            out = np.matmul(WR[:, :nr], pos) + np.matmul(WR[:, nr:], vel)
        if P.size:
            eta0 = np.concatenate([x0 @ M @ P, v0 @ M @ P], axis=1)  # (c, 2m)
            y0 = eta0 @ self._U.T                                    # (c, 2m) complex
            Q = np.hstack([Wx @ P, Wv @ P]) @ self._V                # (nout, 2m) complex
            el = self._filter_modes(f, general, y0, Q)
            out = el if out is None else out + el
        if out is None:
            out = np.zeros((c, W.shape[0], s))
        return out

    def _filter_modes(self, f, general, y0, Q):
        """Elastic eigen-coordinates y[n] = mu y[n-1] + e[n] as real IIR filters (C loops).

        A conjugate pair contributes ``2 Re(Q y)``; with ``a(z) = (1 - mu/z)(1 - conj(mu)/z)``
        real, ``y = e (1 - conj(mu)/z) / a(z)``, so one real filter ``w = input / a(z)`` per pair
        (two when the input is complex) and three FIR taps give every output. A real eigenvalue
        is a first-order real filter. Returns (c, nout, s) (a transposed view).

        Layout: the filtered signals are rows of one array ``(nw, c, s + 2)`` whose first two
        columns per trial are zeros, so in the flattened ``(nw, c (s + 2))`` view the taps at
        lags 0, 1, 2 are three column offsets of the same rows and every output is three plain
        matrix products (BLAS), without copying shifted signals.
        """
        line = self.line
        c, s = f.shape[:2]
        nout = Q.shape[0]
        inputs, filters, taps, homog = [], [], [], []
        for k, weight in zip(self._modes, self._weight):
            mu = self._mu[k]
            pair = weight == 2.0
            a = [1.0, -2 * mu.real, abs(mu) ** 2] if pair else [1.0, -mu.real]
            q = weight * Q[:, k]                                     # (nout,) complex
            if general:
                w0, w1 = f @ self._G0[k], f @ self._G1[k]            # (c, s) complex
                e = np.empty((c, s), dtype=complex)
                e[:, 0] = y0[:, k]
                e[:, 1:] = w0[:, :-1] + w1[:, 1:]
                p = np.array([1.0, -np.conj(mu), 0.0]) if pair else np.array([1.0, 0.0, 0.0])
                qp = p[:, None] * q[None, :]                         # (3, nout)
                inputs += [e.real, e.imag]
                filters += [a, a]
                taps += [qp.real, -qp.imag]
            else:
                c0 = self._G0[k, line.input_dof] * line.input_ratio
                c1 = self._G1[k, line.input_dof] * line.input_ratio
                p = (np.array([c1, c0 - c1 * np.conj(mu), -c0 * np.conj(mu)]) if pair
                     else np.array([c1, c0, 0.0]))
                inputs.append(f)
                filters.append(a)
                taps.append((p[:, None] * q[None, :]).real)          # (3, nout)
                h = y0[:, k] - c1 * f[:, 0]                          # (c,) initial + f[0] term
                if np.any(h != 0):
                    homog.append((mu, h, q))
        nw, width = len(inputs), s + 2
        stack = np.empty((nw, c, width))
        stack[:, :, :2] = 0.0
        for i, (x, a) in enumerate(zip(inputs, filters)):
            stack[i, :, 2:] = scipy.signal.lfilter([1.0], a, x, axis=1)
        T = np.stack(taps, axis=1)                                   # (3, nw, nout)
        flat = stack.reshape(nw, c * width)
        n_all = c * width - 2
        out = np.empty((nout, c * width))
        # column blocks small enough for OpenBLAS to stay on one thread: its thread hand-off
        # costs more than these thin products (10-20x on a busy machine)
        cols = max(256, _GEMM_SINGLE_THREAD // max(nw * nout, 1))
        T0, T1, T2 = (np.ascontiguousarray(T[j].T) for j in range(3))
        tmp = np.empty((nout, cols))
        for lo in range(0, n_all, cols):
            hi = min(n_all, lo + cols)
            blk, tb = out[:, lo:hi], tmp[:, :hi - lo]
            np.matmul(T0, flat[:, lo + 2:hi + 2], out=blk)           # lag 0
            np.matmul(T1, flat[:, lo + 1:hi + 1], out=tb)            # lag 1
            blk += tb
            np.matmul(T2, flat[:, lo:hi], out=tb)                    # lag 2
            blk += tb
        out = out.reshape(nout, c, width)[:, :, :s].transpose(1, 0, 2)   # (c, nout, s) view
        if homog:
            nn = np.arange(s)
            basis = np.empty((2 * len(homog), s))
            coef = np.empty((c, nout, 2 * len(homog)))
            for i, (mu, h, q) in enumerate(homog):
                pw = mu ** nn
                basis[2 * i], basis[2 * i + 1] = pw.real, pw.imag
                qh = h[:, None] * q[None, :]                          # (c, nout)
                coef[:, :, 2 * i], coef[:, :, 2 * i + 1] = qh.real, -qh.imag
            out += np.matmul(coef, basis)
        return out


def newmark(line: ShaftLine, load, dt: float = DEFAULT_DT, *, beta: float = 0.25,
            gamma: float = 0.5, jumps=None, outputs: Sequence[str] | str = OUTPUTS,
            theta0=None, omega0=None, steps: int | None = None, method: str = "auto",
            damping_torque: bool = False) -> NewmarkResult:
    """Newmark-beta response of a shaft line to a batch of loads (Eq. 16 / Eq. 17).

    Parameters
    ----------
    line : ShaftLine
        From :func:`toolkit.shafting.load_shaft_line`.
    load : array_like or callable
        ``(steps,)`` or ``(trials, steps)``: physical torque (N·m) on the clutch member
        ``line.input_dof`` at ``t = n dt`` (pass ``+T_s`` on the driving side, ``-T_s`` on the
        driven side). ``(trials, steps, ndof)``: referred generalised torques on every DOF (a
        physical torque T on a disk with speed ratio n contributes ``n T``). A callable is called
        once with the time grid ``(steps,)`` and returns one of these shapes (needs ``steps``).
    dt : float
        Time step, s (default 1e-4 s, see :data:`DEFAULT_DT`).
    beta, gamma : float
        Newmark parameters; default average acceleration (1/4, 1/2).
    jumps : array_like, "detect" or None
        Load discontinuities (times in s, or integer step indices; ``(k,)`` or ``(trials, k)``);
        see :func:`jump_correct`. Without it a jump inside a step costs first-order accuracy.
    outputs : sequence of {"theta", "omega", "section_torque"} or "peaks"
        What to keep over time; ``"peaks"`` keeps only ``section_max`` / ``section_min``
        (memory for 1000 trials x 10,000 steps stays a few tens of MB).
    theta0, omega0 : array_like (ndof,) or (trials, ndof), optional
        Initial referred angles (rad) and speeds (rad/s); default at rest.
    steps : int, optional
        Number of steps for a callable load.
    method : {"auto", "modal", "step"}
        See the module docstring; all give the same Newmark solution.
    damping_torque : bool
        Add the section dashpot torques to the section torques (models with section dashpots).

    Returns
    -------
    NewmarkResult
        ``theta``, ``omega`` (trials, steps, ndof), ``section_torque`` (trials, steps, nsections),
        ``section_max`` / ``section_min`` / ``peak`` (trials, nsections).
    """
    return NewmarkSolver(line, dt, beta=beta, gamma=gamma, method=method).run(
        load, jumps=jumps, outputs=outputs, theta0=theta0, omega0=omega0, steps=steps,
        damping_torque=damping_torque)


def decay_time(line: ShaftLine, section: str, *, fraction: float = 0.1, pulse: float = 2e-3,
               duration: float = 2.0, dt: float = DEFAULT_DT) -> float:
    """Time after its peak for a section's torque envelope to stay below ``fraction`` of the peak.

    The line is struck by a half-sine torque pulse of width ``pulse`` at the clutch member (the
    shape of the clutch's impact); the envelope is the running maximum of |T| from the end.

    Parameters
    ----------
    line : ShaftLine
    section : str
        Section name, e.g. ``"torque_meter"``.
    fraction : float
        Envelope level (0.1 = 10 % decay time).
    pulse, duration, dt : float, s

    Returns
    -------
    float, s (NaN if the envelope does not fall that far within ``duration``)
    """
    steps = int(round(duration / dt)) + 1
    t = dt * np.arange(steps)
    f = np.where(t <= pulse, np.sin(np.pi * np.clip(t / pulse, 0, 1)), 0.0)
    res = newmark(line, f, dt, outputs=("section_torque",))
    T = np.abs(res.section_torque[0, :, line.section_index(section)])
    ipk = int(np.argmax(T))
    env = np.maximum.accumulate(T[::-1])[::-1]  # max |T| from each instant to the end
    below = np.flatnonzero(env[ipk:] < fraction * T[ipk])
    return float(t[ipk + below[0]] - t[ipk]) if below.size else float("nan")


__all__ = ["DEFAULT_DT", "NewmarkResult", "NewmarkSolver", "decay_time", "jump_correct",
           "newmark", "step_matrices"]
