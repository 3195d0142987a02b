"""The engagement: SSS-clutch meshing (toolkit.clutch) driving both shaft lines (Eq. (16)-(17)).

The helical-spline torque T_s(t) of :mod:`toolkit.clutch` is applied at the clutch member of each
shaft line, +T_s on the driving side (Eq. (16)) and -T_s on the driven side (Eq. (17)), both
lines starting from rest, and integrated by :func:`toolkit.newmark.newmark` at ``dt`` with the
jump times of T_s passed on, so the dashpot-onset jump keeps second-order accuracy. Every
section's torque history is reported under ``"<side>.<section>"`` (``driving.engaging_rotor``,
``driving.clutch_shaft``, ``driven.torque_meter``, ``driven.load_rotor``,
``driven.working_rotor``, ``driven.branch_shaft`` for the bench); amplitudes are taken by
:func:`ingest.amplitude.amplitude`, the function measured events use.

Sign: the paper's Eq. (16)-(17) load the driving side with +T_s and the driven side with -T_s
(``load_sign = "paper"``, the bench set's choice); the reaction of the spline on each member is
the opposite (-T_s on the driving member, which it brakes, +T_s on the driven member, which it
drives: ``load_sign = "physical"``). The two give the same amplitudes (linear lines from rest)
and opposite torque histories.

``band`` sweeps ω_r over [0, ω_rmax] (Fig. 8-9) in one batched clutch solve and one batched
run per side of :class:`toolkit.sectionpeaks.SectionPeaks` (the section-torque extremes of the
same Newmark recurrence), each trial over its own window [0, t2 + tail] as :func:`simulate`
takes it; ``montecarlo`` (:mod:`toolkit.montecarlo`, re-exported here) samples the ratchet-pawl
angle φ_r uniformly on [0, φ_rmax] (Eq. (18)), ω_r = sqrt(2·M_in·φ_r/J_in), with optional
parameter uncertainties.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from ingest.amplitude import DEFINITIONS, amplitude
from toolkit.clutch import (ClutchParams, MeshingResult, omega_r_max, simulate_meshing,
                            solve_meshing)
from toolkit.errors import InputError
from toolkit.newmark import DEFAULT_DT, NewmarkSolver, jump_correct
from toolkit.params import ParameterSet, load_params
from toolkit.resources import bundled
from toolkit.sectionpeaks import SectionPeaks
from toolkit.shafting import Damping, ShaftLine, damping_from_params, load_shaft_line

#: Clutch parameters read from ``[clutch]`` of the bench file (SI after loading).
CLUTCH_KEYS = ("D_t", "beta", "alpha1", "f_h", "D_p", "alpha2", "f_p", "D_g", "alpha3", "f_g",
               "m_s", "J_s", "L_p", "L_R", "L", "c", "b", "z_p")
#: The SI unit of each clutch parameter (toolkit.clutch_params.ClutchParams): a file's value must
#: be of that dimension (a diameter in kg is an error, not 60 m).
CLUTCH_UNITS = {"D_t": "m", "beta": "rad", "alpha1": "rad", "f_h": "1", "D_p": "m",
                "alpha2": "rad", "f_p": "1", "D_g": "m", "alpha3": "rad", "f_g": "1", "m_s": "kg",
                "J_s": "kg*m^2", "L_p": "m", "L_R": "m", "L": "m", "c": "kg/m", "b": "1", "z_p": "1"}
J_IN_READINGS = ("chain", "member")
LOAD_SIGNS = ("paper", "physical")
#: What ``[compare]`` names: the sections the paper's rotor numbers and the bench's torque meter
#: refer to.
COMPARE_ROLES = ("driving_rotor", "driven_rotor", "torque_meter")
#: The keys of a bench file (docs/model.md); any other is an error, since a misspelt one would
#: be skipped and its default used.
BENCH_KEYS = ("shafting.driving", "shafting.driven", "shafting.damping.model",
              "shafting.damping.zeta", "shafting.damping.f_ref", "shafting.damping.reference_mode",
              "shafting.damping.rayleigh_modes", "model.referral", "model.spline_torque", "model.load_law",
              "model.lockup", "model.lockup_duration", "model.j_in", "model.load_sign",
              "model.amplitude", "conditions.m_in", "conditions.m_t", "conditions.n0",
              "conditions.tail", *(f"compare.{r}" for r in COMPARE_ROLES),
              *(f"clutch.{k}" for k in CLUTCH_KEYS))


@dataclass(frozen=True, eq=False)
class BenchParams:
    """Everything one engagement needs: clutch, operating point, both shaft lines, options.

    Attributes
    ----------
    params : ParameterSet
        The bench file (``data/params/bench.toml`` by default).
    clutch : ClutchParams
        Clutch parameters (scalars, SI), with J_in, J_out, J_front, J_rear, i from the lines.
    driving, driven : ShaftLine
    m_in, m_t : float, N·m
        Engaging and working machine torques (Sec. 2.2: 6 and 12).
    tail : float, s
        Simulated time after the latest t2.
    definition : str
        Amplitude definition (``ingest.amplitude``), default ``"peak"`` from rest.
    load_sign : {"paper", "physical"}
    j_in : {"chain", "member"}
        What J_in of Eq. (1)/(19) is: the whole driving chain of Table 1 or the clutch's driving
        member alone.
    compare : dict
        Which sections the paper's numbers refer to (``driving_rotor``, ``driven_rotor``).
    """

    params: ParameterSet | None
    clutch: ClutchParams
    driving: ShaftLine
    driven: ShaftLine
    m_in: float = 6.0
    m_t: float = 12.0
    tail: float = 0.5
    definition: str = "peak"
    load_sign: str = "paper"
    j_in: str = "chain"
    compare: Mapping[str, str] = field(default_factory=dict)

    def with_clutch(self, **changes) -> BenchParams:
        """A copy with clutch fields replaced (SI values or options)."""
        return replace(self, clutch=replace(self.clutch, **changes))

    def with_damping(self, zeta: float, model: str = "modal") -> BenchParams:
        """A copy with both lines' damping replaced (``model``, damping ratio ``zeta``)."""
        d = Damping(model=model, zeta=zeta, source="override")
        return replace(self, driving=self.driving.with_damping(d),
                       driven=self.driven.with_damping(d))

    def omega_r_max(self, m_in: float | None = None) -> float:
        """ω_rmax of Eq. (19) for this clutch, rad/s."""
        return float(omega_r_max(self.m_in if m_in is None else m_in, self.clutch.J_in,
                                 self.clutch.b, self.clutch.z_p))

    @property
    def section_names(self) -> tuple[str, ...]:
        return tuple([f"driving.{s}" for s in self.driving.sections]
                     + [f"driven.{s}" for s in self.driven.sections])

    def to_dict(self) -> dict:
        return {"path": str(self.params.path) if self.params is not None else None,
                "sha256": self.params.sha256 if self.params is not None else None,
                "clutch": self.clutch.to_dict(), "m_in": self.m_in, "m_t": self.m_t,
                "tail": self.tail, "definition": self.definition, "load_sign": self.load_sign,
                "j_in": self.j_in, "compare": dict(self.compare),
                "driving_damping": _damping_dict(self.driving.damping),
                "driven_damping": _damping_dict(self.driven.damping)}


def _damping_dict(d: Damping) -> dict:
    z = d.zeta
    return {"model": d.model, "zeta": z.tolist() if isinstance(z, np.ndarray) else z}


def clutch_from_lines(values: Mapping[str, float], driving: ShaftLine, driven: ShaftLine, *,
                      omega_0: float, j_in: str = "chain", **options) -> ClutchParams:
    """Build :class:`ClutchParams` from clutch values (SI) and the two shaft lines.

    J_in: the driving line's inertias referred to its clutch member's shaft, all of them
    (``j_in="chain"``) or the clutch member's DOF alone (``"member"``). J_out: the driven line's
    clutch member. J_front / J_rear (Eq. (9)): physical inertias of the driven disks at the
    clutch shaft's speed / at the speed of the gear stage's other shaft (the gearwheel side,
    slower for a reduction, faster for a step-up gear); i: the ratio of the clutch shaft's speed
    to that shaft's. Speeds are taken relative to each line's clutch member, whichever disk the
    line's file names as its reference.
    """
    if j_in not in J_IN_READINGS:
        raise InputError(f"j_in {j_in!r}: choose one of {J_IN_READINGS}")
    J_drv = np.sum(driving.J) if j_in == "chain" else driving.J[driving.input_dof]
    J_in = float(J_drv) / driving.input_ratio ** 2
    inp = driven.dof_names[driven.input_dof]
    # speed of each driven disk relative to the clutch member's shaft
    rel = {d.name: d.speed_ratio / driven.input_ratio for d in driven.disks}
    on_clutch_shaft = {n: abs(v - 1.0) < 1e-12 for n, v in rel.items()}
    geared = sorted({v for n, v in rel.items() if not on_clutch_shaft[n]})
    if len(geared) > 1 and not np.allclose(geared, geared[0], rtol=1e-12):
        raise InputError(f"driven line has disks at {len(geared)} speeds other than the clutch "
                         f"shaft's ({', '.join(f'{v:g}' for v in geared)} times it); Eq. (8)-(9) "
                         "model one gear stage")
    i = 1.0 / geared[0] if geared else 1.0
    # the clutch member's DOF may hold a gear meshed to it: its geared disks are J_rear's
    J_out = sum(d.J for d in driven.disks
                if (d.name == inp or d.dof == driven.input_dof) and on_clutch_shaft[d.name])
    J_front = sum(d.J for d in driven.disks
                  if d.dof != driven.input_dof and on_clutch_shaft[d.name])
    J_rear = sum(d.J for d in driven.disks if not on_clutch_shaft[d.name])
    return ClutchParams(J_in=J_in, J_out=float(J_out), J_front=float(J_front),
                        J_rear=float(J_rear), i=float(i), omega_0=float(omega_0),
                        **{k: float(values[k]) for k in CLUTCH_KEYS}, **options)


def load_bench_params(path: str | Path | ParameterSet | None = None) -> BenchParams:
    """Load a bench parameter file (default the bundled ``data/params/bench.toml``).

    The file holds ``[clutch]`` (the clutch parameters, each with provenance), ``[conditions]``
    (``m_in``, ``m_t``, ``n0`` start speed, ``tail``), ``[model]`` options (``referral``,
    ``spline_torque``, ``load_law``, ``lockup``, ``j_in``, ``load_sign``, ``amplitude``),
    ``[shafting]`` (``driving`` / ``driven`` file names relative to the bench file, optional
    ``[shafting.damping]`` override of both lines) and ``[compare]`` (section names the paper's
    rotor numbers refer to). See docs/model.md.
    """
    if isinstance(path, ParameterSet):
        ps = path
    else:
        ps = load_params(bundled("params", "bench.toml") if path is None else path)
    base = Path(ps.path).parent if ps.path is not None else bundled("params")
    missing = [k for k in ("shafting.driving", "shafting.driven") if k not in ps.options]
    if missing:
        raise InputError(f"{ps.path}: not a bench parameter set: [shafting] needs driving and "
                         f"driven shaft-line files ({', '.join(missing)} missing; see "
                         "data/params/bench.toml)")
    ps.check_known(BENCH_KEYS, what="a bench parameter set")

    def line(side):
        name = ps.option(f"shafting.{side}")
        if not isinstance(name, str):
            raise InputError(f"{ps.path}: [shafting] {side} = {name!r}: give the shaft-line "
                             "file's name, relative to this file")
        p = Path(name)
        full = p if p.is_absolute() else base / p
        if not full.is_file():
            raise InputError(f"{ps.path}: [shafting] {side} = {name!r}: "
                             f"{'no such file' if not full.exists() else 'not a file'} {full}"
                             + ("" if p.is_absolute() else " (names are relative to the bench "
                                "file)"))
        return load_shaft_line(full, side)

    driving, driven = line("driving"), line("driven")
    if ps.has_group("shafting.damping"):
        try:
            # the same keys and checks as a shaft line's own [damping] (shafting module)
            d = damping_from_params(ps, "shafting.damping.", "modal")
            driving, driven = driving.with_damping(d), driven.with_damping(d)
        except InputError as exc:
            where = str(ps.path)
            raise (exc if str(exc).startswith(where) else
                   InputError(f"{where}: [shafting.damping]: {exc}")) from None
    j_in = ps.option("model.j_in", "chain")
    opts = {k: ps.option(f"model.{k}") for k in ("referral", "spline_torque", "load_law",
                                                 "lockup") if f"model.{k}" in ps.options}
    if "model.lockup_duration" in ps.parameters:
        opts["lockup_duration"] = ps.si("model.lockup_duration", "s", scalar=True)
    values = {k: ps.si(f"clutch.{k}", CLUTCH_UNITS[k], scalar=True) for k in CLUTCH_KEYS}
    try:
        clutch = clutch_from_lines(values, driving, driven,
                                   omega_0=ps.si("conditions.n0", "rad/s", scalar=True), j_in=j_in, **opts)
        clutch.check()
    except InputError as exc:
        where = str(ps.path)
        raise (exc if str(exc).startswith(where) else InputError(f"{where}: {exc}")) from None
    load_sign = ps.option("model.load_sign", "paper")
    if load_sign not in LOAD_SIGNS:
        raise InputError(f"{ps.path}: model.load_sign {load_sign!r}: choose one of {LOAD_SIGNS}")
    definition = ps.option("model.amplitude", "peak")
    if definition not in DEFINITIONS:
        raise InputError(f"{ps.path}: model.amplitude {definition!r}: choose one of {DEFINITIONS}")
    compare = ps.option_group("compare")
    sections = [f"{side}.{s}" for side, line in (("driving", driving), ("driven", driven))
                for s in line.sections]
    for role, name in compare.items():
        if name not in sections:
            raise InputError(f"{ps.path}: [compare] {role} = {name!r} is not a section of the "
                             f"shaft lines; sections: {', '.join(sections)}")
    conditions = {"m_in": ps.si("conditions.m_in", "N*m", scalar=True), "m_t": ps.si("conditions.m_t", "N*m", scalar=True),
                  "tail": (ps.si("conditions.tail", "s", scalar=True) if "conditions.tail" in ps.parameters
                           else 0.5)}
    # as the command line takes them: without an engaging torque the clutch does not mesh; a
    # window ending at t2 or before it cuts off the response to the impact
    for key, ok, need in (("m_in", conditions["m_in"] > 0, "> 0"),
                          ("m_t", conditions["m_t"] >= 0, ">= 0"),
                          ("tail", conditions["tail"] > 0, "> 0")):
        if not ok:
            raise InputError(f"{ps.path}: conditions.{key} = {conditions[key]:g} (SI) must be "
                             f"{need}")
    for key in ("b", "z_p"):  # counts of pawls and teeth, Eq. (18)
        v = values[key]
        if v != round(v):
            raise InputError(f"{ps.path}: clutch.{key} = {v:g} must be a whole number (a count "
                             "of pawls / ratchet teeth, Eq. (18))")
    return BenchParams(params=ps, clutch=clutch, driving=driving, driven=driven,
                       definition=definition, load_sign=load_sign, j_in=j_in, compare=compare,
                       **conditions)


def _as_bench(params) -> BenchParams:
    if isinstance(params, BenchParams):
        return params
    return load_bench_params(params)


# -- the coupled run ------------------------------------------------------------------------------
def _signs(load_sign: str) -> tuple[float, float]:
    return (1.0, -1.0) if load_sign == "paper" else (-1.0, 1.0)


def _run_lines(bp: BenchParams, ts: np.ndarray, jumps: np.ndarray, dt: float, keep: bool,
               solvers: dict | None = None, steps=None) -> dict:
    """Section torque (histories or max/min) of both lines under ±T_s, all trials at once.

    ``solvers``: side -> :class:`SectionPeaks` to reuse (extremes only, ``keep=False``);
    ``steps``: per-trial window length in samples (extremes only); ``jumps``: jump times of
    T_s (:func:`toolkit.newmark.jump_correct`), or None for loads already corrected.
    """
    sd, sn = _signs(bp.load_sign)
    out = {}
    # the jump correction is linear in the load and the same for both lines: once
    f = ts if jumps is None else jump_correct(ts, dt, jumps)
    for side, line, sign in (("driving", bp.driving, sd), ("driven", bp.driven, sn)):
        if keep:
            res = NewmarkSolver(line, dt).run(sign * f, outputs=("section_torque",))
        else:
            # extremes only: the fast modal evaluation of the same recurrence
            solver = (solvers or {}).get(side) or SectionPeaks(line, dt)
            lo, hi = solver.run(f, steps=steps, scale=sign)
        for j, s in enumerate(line.sections):
            key = f"{side}.{s}"
            out[key] = res.section_torque[:, :, j] if keep else (lo[:, j], hi[:, j])
    return out


def _amplitudes(sections: dict, definition: str, keep: bool) -> dict:
    """Amplitude per section via ingest.amplitude (from rest: pre = 0)."""
    out = {}
    for key, v in sections.items():
        if keep:
            out[key] = amplitude(v, definition, pre=0.0)
        else:
            if definition == "overshoot":
                raise InputError("the 'overshoot' amplitude needs the torque histories")
            # the extremes are the only samples that can set 'peak' or 'half_pp'
            out[key] = amplitude(np.stack([v[0], v[1]], axis=-1), definition, pre=0.0)
    return out


@dataclass(frozen=True, eq=False)
class EngagementResult:
    """One engagement: spline torque and every section's torque on a common time grid.

    Attributes
    ----------
    time : ndarray, s
    spline_torque : ndarray, N·m
        T_s(t) as applied (sampled at ``time``; exact jump values are in ``meshing``).
    sections : dict
        ``"driving.<section>"`` / ``"driven.<section>"`` -> torque history, N·m.
    meshing : MeshingResult
        The clutch solution (t1, t2, exact peak, states).
    definition : str
        Default amplitude definition.
    omega_r, m_in, m_t, dt : float
    """

    time: np.ndarray
    spline_torque: np.ndarray
    sections: dict
    meshing: MeshingResult
    definition: str
    omega_r: float
    m_in: float
    m_t: float
    dt: float

    @property
    def t1(self) -> float:
        return self.meshing.t1

    @property
    def t2(self) -> float:
        return self.meshing.t2

    @property
    def spline_peak(self) -> float:
        """Exact largest T_s (at t1+), N·m."""
        return self.meshing.peak

    def amplitudes(self, definition: str | None = None) -> dict:
        """Section name -> amplitude (N·m) by :func:`ingest.amplitude.amplitude` (pre = 0)."""
        d = definition or self.definition
        return {k: float(amplitude(v, d, pre=0.0)) for k, v in self.sections.items()}

    def to_dict(self) -> dict:
        return {"omega_r": self.omega_r, "m_in": self.m_in, "m_t": self.m_t, "dt": self.dt,
                "definition": self.definition, "spline_peak": self.spline_peak,
                "t1": self.t1, "t2": self.t2, "meshing": self.meshing.to_dict(),
                "amplitudes": self.amplitudes()}

    def to_frame(self) -> pd.DataFrame:
        cols = {"time": self.time, "spline_torque": self.spline_torque}
        cols.update(self.sections)
        return pd.DataFrame(cols)


def simulate(params=None, omega_r: float = 0.0, m_in: float | None = None,
             m_t: float | None = None, dt: float = DEFAULT_DT, *, t_end: float | None = None,
             definition: str | None = None) -> EngagementResult:
    """Simulate one engagement: clutch meshing, then both shaft lines under ±T_s (Eq. (16)-(17)).

    Parameters
    ----------
    params : BenchParams, path, ParameterSet or None
        Bench parameters (default the bundled ``data/params/bench.toml``).
    omega_r : rad/s
        Relative speed at ratchet-pawl contact (0 ... ``params.omega_r_max()``).
    m_in, m_t : N·m, optional
        Engaging / working machine torque (default the bench file's, 6 and 12).
    dt : s
        Newmark step (default 1e-4 s).
    t_end : s, optional
        End of the simulated window (default t2 + ``params.tail``).
    definition : str, optional
        Amplitude definition for :meth:`EngagementResult.amplitudes`.

    Returns
    -------
    EngagementResult
    """
    bp = _as_bench(params)
    m_in = bp.m_in if m_in is None else float(m_in)
    m_t = bp.m_t if m_t is None else float(m_t)
    mr = simulate_meshing(bp.clutch, omega_r, m_in, m_t, t_end=t_end, tail=bp.tail)
    stop = mr.t2 + bp.tail if t_end is None else float(t_end)
    if not stop > mr.t2:
        # the window would end before the clutch has locked: not the engagement's response
        given = f"tail = {bp.tail:g} s" if t_end is None else f"t_end = {stop:g} s"
        raise InputError(f"{given}: the simulated window ends at or before meshing is complete "
                         f"(t2 = {mr.t2:.6g} s, dashpot onset t1 = {mr.t1:.6g} s)")
    steps = int(math.floor(stop / dt + 1e-9)) + 1
    # the section histories of both lines, the load and the time: ~10 arrays of this length
    _check_window(10, steps, stop, dt, mr.t2, m_in, what="arrays held")
    time = dt * np.arange(steps)
    ts = mr.torque(time)
    secs = _run_lines(bp, ts[None, :], np.asarray(mr.jumps)[None, :], dt, keep=True)
    return EngagementResult(time=time, spline_torque=ts,
                            sections={k: v[0] for k, v in secs.items()}, meshing=mr,
                            definition=definition or bp.definition, omega_r=float(omega_r),
                            m_in=m_in, m_t=m_t, dt=dt)


#: Samples of T_s (trials x time steps) one batch may hold: 2.5e8 float64 are 2 GB; a single
#: trial's simulation holds about ten arrays of its steps (sections, load, time). The bench's
#: engagement is ~1.2 s, 12 000 steps at the default 1e-4 s (1.2e7 for a batch of 1000).
MAX_LOAD_SAMPLES = 250_000_000


def _check_window(rows: int, steps: int, stop: float, dt: float, t2: float, m_in, *,
                  what: str = "trials") -> None:
    """An InputError, before the arrays are made, where a window is too long to hold: a tiny
    engaging torque meshes for hours (M_in = 1e-9 N·m: t2 = 5e4 s), a tiny step makes billions
    of them; either ended in the process being killed for memory."""
    if rows * steps > MAX_LOAD_SAMPLES:
        m = np.atleast_1d(np.asarray(m_in, dtype=float))
        torque = f"{m.min():g}" if m.min() == m.max() else f"{m.min():g}-{m.max():g}"
        raise InputError(
            f"the simulated window, {stop:.6g} s (meshing complete at t2 = {t2:.6g} s with "
            f"M_in = {torque} N·m, then the tail), is {steps:,} steps of dt = {dt:g} s"
            f"{f', for each of {rows} {what}' if rows > 1 else ''}: over the "
            f"{MAX_LOAD_SAMPLES:,} samples a batch may hold; it needs a larger engaging torque "
            f"or step")


#: Trials whose full section-torque histories are held at once ('overshoot' amplitudes).
_HISTORY_BLOCK = 64
#: ω_r points of a band, or trials of a Monte Carlo (:data:`toolkit.montecarlo.MC_CHUNK` is this),
#: solved in one batch: memory ~chunk x steps floats per array, ~100 MB for the bench at 1000.
BAND_CHUNK = 1000


def _loads(bp: BenchParams, cp: ClutchParams, omega_r: np.ndarray, m_in, m_t, dt: float):
    """Clutch meshing of a batch and its T_s sampled at n·dt, with each trial's own window.

    Returns ``(meshing batch, T_s (trials, steps), own (trials,))``: trial i's window is its
    first ``own[i]`` samples, [0, t2 + tail], as :func:`simulate` takes it.
    """
    mb = solve_meshing(cp, omega_r, m_in, m_t, tail=bp.tail)
    own = np.floor((mb.t2 + bp.tail) / dt + 1e-9).astype(int) + 1
    longest = int(np.argmax(own))
    _check_window(own.size, int(own[longest]), float(np.ravel(mb.t2)[longest] + bp.tail), dt,
                  float(np.ravel(mb.t2)[longest]), m_in)
    ts = mb.sample_torque(dt * np.arange(int(own.max())))
    return mb, ts, own


def _line_amplitudes(bp: BenchParams, ts: np.ndarray, jumps: np.ndarray, own: np.ndarray,
                     dt: float, definition: str, solvers=None, lines: tuple | None = None) -> dict:
    """Section amplitudes of both lines under ±T_s, each trial over its own window."""
    b = bp if lines is None else replace(bp, driving=lines[0], driven=lines[1])
    if definition != "overshoot":
        secs = _run_lines(b, ts, jumps, dt, keep=False, solvers=solvers, steps=own)
        return _amplitudes(secs, definition, keep=False)
    # 'overshoot' needs the settled level at the end of each trial's own window, so the
    # histories: in blocks of _HISTORY_BLOCK trials (memory bounded)
    out: dict[str, list] = {}
    for lo in range(0, own.size, _HISTORY_BLOCK):
        sl = slice(lo, lo + _HISTORY_BLOCK)
        secs = _run_lines(b, ts[sl], None if jumps is None else jumps[sl], dt, keep=True)
        for k, v in secs.items():
            out.setdefault(k, []).extend(float(amplitude(v[i, :n], definition, pre=0.0))
                                         for i, n in enumerate(own[sl]))
    return {k: np.array(v) for k, v in out.items()}


def _batch(bp: BenchParams, cp: ClutchParams, omega_r: np.ndarray, m_in, m_t, dt: float,
           definition: str, solvers=None, lines: tuple | None = None) -> dict:
    """Clutch + lines for a batch of trials; returns peaks, t1, t2 and amplitudes per section."""
    mb, ts, own = _loads(bp, cp, omega_r, m_in, m_t, dt)
    amps = _line_amplitudes(bp, ts, mb.jump_times(), own, dt, definition, solvers, lines)
    return {"spline_peak": mb.peak, "t1": mb.t1, "t2": mb.t2,
            "omega_rel_lockup": mb.omega_rel_lockup, "amplitudes": amps}


@dataclass(frozen=True, eq=False)
class BandResult:
    """Amplitude against ω_r for every section (the paper's Fig. 8-9).

    Attributes
    ----------
    omega_r : (n,) rad/s, from 0 to ``omega_r_max``
    spline_peak, t1, t2 : (n,) N·m, s, s
    amplitudes : dict section -> (n,) N·m
    omega_r_max, m_in : float
    definition : str
    """

    omega_r: np.ndarray
    spline_peak: np.ndarray
    t1: np.ndarray
    t2: np.ndarray
    amplitudes: dict
    omega_r_max: float
    m_in: float
    definition: str

    def range(self, section: str) -> tuple[float, float]:
        """(min, max) amplitude of a section over the band, N·m."""
        a = self.amplitudes[section]
        return float(np.min(a)), float(np.max(a))

    def to_frame(self) -> pd.DataFrame:
        cols = {"omega_r": self.omega_r, "spline_peak": self.spline_peak, "t1": self.t1,
                "t2": self.t2}
        cols.update(self.amplitudes)
        return pd.DataFrame(cols)

    def to_dict(self) -> dict:
        return {"m_in": self.m_in, "omega_r_max": self.omega_r_max,
                "definition": self.definition,
                "spline_peak": [float(self.spline_peak[0]), float(self.spline_peak[-1])],
                "t2_max": float(np.max(self.t2)),
                "sections": {k: {"at_0": float(v[0]), "at_max": float(v[-1]),
                                 "min": float(np.min(v)), "max": float(np.max(v))}
                             for k, v in self.amplitudes.items()},
                "omega_r": self.omega_r.tolist(),
                "curves": {k: v.tolist() for k, v in self.amplitudes.items()}}


def band(params=None, m_in: float | None = None, n: int = 200, *, m_t: float | None = None,
         dt: float = DEFAULT_DT, definition: str | None = None) -> BandResult:
    """Sweep ω_r over [0, ω_rmax] (Eq. (19)): amplitude per section against ω_r (Fig. 8-9).

    One batched clutch solve and one batched Newmark run per side for all ``n`` points.

    Parameters
    ----------
    params : bench parameters (see :func:`simulate`)
    m_in, m_t : N·m, optional (default the bench file's)
    n : int
        Number of ω_r points, evenly spaced, both ends included.
    dt : s
    definition : amplitude definition (default the bench file's, ``"peak"``)
    """
    bp = _as_bench(params)
    if n < 2:
        raise InputError("band needs n >= 2 points")
    m_in = bp.m_in if m_in is None else float(m_in)
    m_t = bp.m_t if m_t is None else float(m_t)
    d = definition or bp.definition
    wmax = bp.omega_r_max(m_in)
    w = np.linspace(0.0, wmax, n)
    # in chunks, as the Monte Carlo runs: memory grows by ~0.3 MB per point on the bench, so
    # the 100,000 points the command line allows took ~30 GB in one batch
    solvers = {"driving": SectionPeaks(bp.driving, dt), "driven": SectionPeaks(bp.driven, dt)}
    parts = [_batch(bp, bp.clutch, w[lo:lo + BAND_CHUNK], m_in, m_t, dt, d, solvers=solvers)
             for lo in range(0, n, BAND_CHUNK)]

    def joined(key):
        return np.concatenate([p[key] for p in parts])

    amplitudes = {k: np.concatenate([p["amplitudes"][k] for p in parts])
                  for k in parts[0]["amplitudes"]}
    return BandResult(omega_r=w, spline_peak=joined("spline_peak"), t1=joined("t1"),
                      t2=joined("t2"), amplitudes=amplitudes, omega_r_max=wmax, m_in=m_in,
                      definition=d)


#: Names of :mod:`toolkit.montecarlo` offered here too (``engagement.montecarlo(...)``); loaded
#: on first use (PEP 562), since that module builds on this one.
_MONTECARLO_NAMES = ("montecarlo", "MonteCarloResult", "Uncertainty", "parse_uncertainty",
                     "draw_inputs", "UNCERTAIN_DISTS", "UNCERTAIN_CLUTCH", "ZETA_LEVELS",
                     "MC_CHUNK")


def __getattr__(name: str):
    if name in _MONTECARLO_NAMES:
        from toolkit import montecarlo as _mc
        return getattr(_mc, name)
    raise AttributeError(f"module 'toolkit.engagement' has no attribute {name!r}")
