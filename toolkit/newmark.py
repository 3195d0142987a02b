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

``method="modal"`` (what the default ``"auto"`` uses)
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

The step map (:func:`step_matrices`) and the modal evaluation (:class:`ModalRecurrence`) are in
:mod:`toolkit.newmark_modal`; this module holds the solver around them (inputs checked, outputs
chosen as linear maps of (x, v), trials chunked, the step-by-step evaluation, the result,
:func:`decay_time`) and re-exports ``step_matrices``.

Load jumps: :func:`toolkit.load_jumps.jump_correct` keeps second order across a load that jumps
inside a step (the dashpot onset); re-exported here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from toolkit.errors import InputError
from toolkit.load_jumps import jump_correct
from toolkit.newmark_modal import ModalRecurrence, step_matrices
from toolkit.shafting import ShaftLine

#: Default time step, s: 10 steps per ms-scale pulse, (omega_max dt)**2/12 < 4e-4 for the
#: bench (110 Hz highest mode), 10x finer than the 1 kHz torque-meter sampling.
DEFAULT_DT = 1e-4

OUTPUTS = ("theta", "omega", "section_torque")

#: Largest period elongation of a line's highest mode that the command line accepts from a
#: time step (:func:`check_step`): 2 %, about 13 steps per period. On the bench's driving side
#: (110.4 Hz) that is dt <= 0.71 ms; at dt = 1 ms (9 steps) the clutch-shaft amplitude is 10 %
#: low, at 2 ms 33 % (against dt = 25 us), at 0.5 ms 3 %.
MAX_PERIOD_ERROR = 0.02

# elements of complex workspace per chunk of trials (bounds memory for big batches)
_CHUNK_ELEMENTS = 4_000_000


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
        check_stable(line, dt, beta, gamma)
        self.line, self.dt, self.beta, self.gamma = line, float(dt), float(beta), float(gamma)
        self._step = None
        self._modal = None
        self.method = "step" if method == "step" else "modal"
        if self.method == "modal":
            modal = ModalRecurrence(line, self.dt, self.beta, self.gamma)
            if modal.exact:
                self._modal = modal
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
        run = self._modal.run if self.method == "modal" else self._run_step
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


def check_stable(line: ShaftLine, dt: float, beta: float, gamma: float) -> None:
    """InputError if Newmark (``beta``, ``gamma``) is unstable at ``dt`` on ``line``.

    Numerics, not from the paper (it names "the Newmark method" without its parameters).

    Conditionally stable members (2 beta < gamma: central difference, Fox-Goodwin, linear
    acceleration) grow without bound past omega dt = 1/sqrt(gamma/2 - beta) (the undamped
    limit, Hughes 1987, Sec. 9.1, the conservative one); the others are stable at any step.
    """
    if 2 * beta >= gamma:
        return
    w_max = float(line.modes().omega.max())
    limit = 1.0 / math.sqrt(gamma / 2 - beta)
    if w_max * dt >= limit:
        raise InputError(f"Newmark beta = {beta:g}, gamma = {gamma:g} is stable only for "
                         f"omega dt < {limit:.4g}; the line's highest mode "
                         f"({w_max / (2 * math.pi):.4g} Hz) needs dt < {limit / w_max:.3g} s "
                         f"(got {dt:g})")


def period_elongation(omega: float | np.ndarray, dt: float) -> float | np.ndarray:
    """Relative period error of a mode of ``omega`` rad/s under average-acceleration Newmark.

    Numerics, not from the paper.

    The scheme turns ``exp(i omega dt)`` into ``(1 + i x) / (1 - i x)`` with ``x = omega dt / 2``,
    a rotation by ``2 atan(x)`` per step, so the period grows by ``x / atan(x) - 1``
    (``~ (omega dt)**2 / 12``); the amplitude is kept exactly.
    """
    x = 0.5 * np.asarray(omega, dtype=float) * dt
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(x > 0, x / np.arctan(np.where(x > 0, x, 1.0)) - 1.0, 0.0)
    return float(out) if out.ndim == 0 else out


def check_step(lines: dict[str, ShaftLine], dt: float, what: str, remedy: str = "") -> None:
    """InputError unless ``dt`` resolves the highest mode of every line (:data:`MAX_PERIOD_ERROR`).

    Numerics, not from the paper (it gives no time step).

    Newmark average acceleration is stable at any step, so a step that does not resolve a mode
    gives no warning by itself, only amplitudes that are too low. ``what`` names the step in the
    message (``"--dt 0.001"``); ``remedy`` is added to it.
    """
    if not (dt > 0 and math.isfinite(dt)):
        raise InputError(f"{what}: the time step must be a finite value > 0 s")
    for side, line in lines.items():
        omega = float(line.modes().omega.max())
        err = period_elongation(omega, dt)
        if err > MAX_PERIOD_ERROR:
            # the largest step with the accepted error: x / atan(x) - 1 is increasing in x
            lo, hi = 0.0, 2.0 * dt
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if period_elongation(omega, mid) <= MAX_PERIOD_ERROR else (lo, mid)
            raise InputError(
                f"{what}: {2 * math.pi / (omega * dt):.3g} steps per period of the {side} "
                f"side's highest mode ({omega / (2 * math.pi):.4g} Hz), whose period Newmark "
                f"then stretches by {err:.1%} (amplitudes come out too low); a step of at most "
                f"{lo:.3g} s keeps it within {MAX_PERIOD_ERROR:.0%}{remedy}")


def decay_time(line: ShaftLine, section: str, *, fraction: float = 0.1, pulse: float = 2e-3,
               duration: float = 2.0, dt: float = DEFAULT_DT) -> float:
    """Time after its peak for a section's torque envelope to stay below ``fraction`` of the peak.

    The line is struck by a half-sine torque pulse of width ``pulse`` at the clutch member (the
    shape of the clutch's impact); the envelope is the running maximum of |T| from the end.
    Not from the paper: a measure of a damping reading against the test's "the impact lasts
    about 0.15 s" (Sec. 3.2, docs/shafting.md §4). The calibration's target uses the engagement
    itself instead (:func:`toolkit.calibrate.decay_time`).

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


__all__ = ["DEFAULT_DT", "MAX_PERIOD_ERROR", "NewmarkResult", "NewmarkSolver", "check_stable",
           "check_step", "decay_time", "jump_correct", "newmark", "period_elongation",
           "step_matrices"]
