"""The Newmark-beta step as an exact linear map, and that map evaluated in modal coordinates.

:func:`step_matrices` writes one Newmark step (Eq. (16)-(17), "the Newmark method") of a linear
line as ``z[n+1] = A z[n] + B0 f[n] + B1 f[n+1]`` on ``z = (x, v)``. :class:`ModalRecurrence`
evaluates that recurrence exactly for a whole batch of trials: the M-orthonormal change of
coordinates ``x = R p + Phi eta`` (rigid-body modes ``R``, elastic modes ``Phi``) leaves it
unchanged and splits it into the rigid-body part, a running sum (``numpy.cumsum``), and the
elastic part, whose step matrix is diagonalised once; each eigen-coordinate is then a
first-order recurrence run in C by ``scipy.signal.lfilter``. This is ``method="modal"`` of
:class:`toolkit.newmark.NewmarkSolver`, which holds the rest (inputs, outputs, chunking, the
step-by-step cross-check ``method="step"``) and re-exports :func:`step_matrices`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal

from toolkit.shafting import ShaftLine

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


@dataclass(frozen=True)
class ModalSplit:
    """The Newmark step of a line in its M-orthonormal modes: ``x = R p + P eta``.

    Attributes
    ----------
    R, P : (ndof, nr), (ndof, m)
        Rigid-body and elastic mode shapes (``scipy.linalg.eigh(K, M)``).
    mu, V, U : (2m,), (2m, 2m), (2m, 2m) complex
        Eigenvalues and eigenvectors of the elastic step matrix, ``U = V^-1``.
    B0, B1 : (2m, m)
        The elastic step's load matrices (:func:`step_matrices` in modal coordinates).
    """

    R: np.ndarray
    P: np.ndarray
    mu: np.ndarray
    V: np.ndarray
    U: np.ndarray
    B0: np.ndarray
    B1: np.ndarray


def modal_split(line: ShaftLine, dt: float, beta: float, gamma: float) -> ModalSplit | None:
    """The exact modal split of ``line``'s Newmark recurrence, or None where there is none:
    no elastic mode, damping acting on a rigid-body mode (the split is then not exact), or an
    elastic step matrix too ill conditioned to diagonalise (cond(V) >= 1e8). Shared by
    :class:`ModalRecurrence` and :class:`toolkit.sectionpeaks.SectionPeaks`."""
    M, C, K = line.M, line.C, line.K
    lam, phi = scipy.linalg.eigh(K, M)
    rigid = np.abs(lam) < 1e-9 * max(abs(lam).max(), 1.0)
    R, P = phi[:, rigid], phi[:, ~rigid]
    if not P.size:
        return None
    if R.size and np.abs(C @ R).max() > 1e-9 * max(np.abs(C).max(), 1e-300):
        return None  # damping acts on the rigid-body mode: no exact split
    Ae, B0e, B1e = step_matrices(np.eye(P.shape[1]), P.T @ C @ P, np.diag(lam[~rigid]),
                                 dt, beta, gamma)
    mu, V = np.linalg.eig(Ae)
    if not np.linalg.cond(V) < 1e8:
        return None
    return ModalSplit(R, P, mu, V, np.linalg.inv(V), B0e, B1e)


class ModalRecurrence:
    """The Newmark recurrence (Eq. (16)-(17)) of one shaft line, split exactly into modes.

    Parameters
    ----------
    line : ShaftLine
    dt : float, s
    beta, gamma : float
        Newmark parameters.

    Attributes
    ----------
    exact : bool
        False when the split is not exact or not accurate (:func:`modal_split` gives None:
        then :meth:`run` must not be used; :class:`toolkit.newmark.NewmarkSolver` falls back to
        ``method="step"``).
    """

    def __init__(self, line: ShaftLine, dt: float, beta: float, gamma: float):
        self.line, self.dt, self.beta, self.gamma = line, dt, beta, gamma
        split = modal_split(line, dt, beta, gamma)
        if split is not None:
            U, P, mu = split.U, split.P, split.mu
            self._R, self._P, self._mu, self._V = split.R, P, mu, split.V
            self._G0, self._G1 = U @ split.B0 @ P.T, U @ split.B1 @ P.T   # (2m, ndof) per mode
            self._U = U
            # conjugate pairs: keep Im > 0 (weight 2) and real eigenvalues (weight 1)
            imag = mu.imag
            tol = 1e-12
            keep = imag > tol
            real = np.abs(imag) <= tol
            self._modes = np.flatnonzero(keep | real)
            self._weight = np.where(keep, 2.0, 1.0)[self._modes]
        self.exact = split is not None

    def run(self, f, general, x0, v0, W):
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
