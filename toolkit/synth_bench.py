"""The simulated bench behind the example data: how it departs from the reference model, and one
engagement on it (SIMULATED, not measured).

:data:`DEFAULT_SPREADS` and :class:`BenchTruth` state every departure (parameters drawn per
trial, motor-torque scatter, the end-stop contact at full travel, motor ripple; all assumed, the
paper states no tolerances; docs/example-data.md lists them with their reasons).
:func:`draw_engagement` makes every random choice of one engagement in a fixed order
(:func:`engagement_draws`), :func:`run_engagement` runs the reference model with the drawn
parameters (:func:`toolkit.engagement.simulate`) and the end-stop pulse through
:class:`toolkit.newmark.NewmarkSolver` on the same shaft lines; :func:`motor_ripple` is the motors'
torque ripple on the driven line. The recording chain and the campaign files are in
:mod:`toolkit.synth`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from toolkit.errors import InputError

#: Fine time step of the truth, s (the model's default Newmark step).
FINE_DT = 1e-4


@dataclass(frozen=True)
class Spread:
    """A parameter the bench draws per trial: ``value = nominal * exp(N(0, sd))``.

    Attributes
    ----------
    key : str
        Dotted key in the bench parameter set (``data/params/bench.toml``).
    sd : float
        Relative standard deviation (of the log), 1.
    reason : str
        Why this spread (all assumed: the paper states no tolerances).
    """

    key: str
    sd: float
    reason: str


#: Spreads of the bench's parameters around the bundled set (all assumed). Keys absent from the
#: parameter set in use are skipped and listed in the manifest (``spreads_skipped``).
DEFAULT_SPREADS: tuple[Spread, ...] = (
    Spread("clutch.c", 0.10, "dashpot coefficient c = ρA_c³/(2μ²A²), Eq. (3): oil viscosity and "
           "temperature change the flow coefficient μ from run to run"),
    Spread("clutch.f_h", 0.15, "helical-spline friction: lubrication state varies between runs"),
    Spread("clutch.f_p", 0.15, "ratchet-pawl friction: as above"),
    Spread("clutch.f_g", 0.15, "main-gear friction: as above"),
    Spread("driving.damping.zeta", 0.20, "shaft damping is the least known bench property "
           "(Table 1's 0.064 is undefined); ±20 % covers its reading as ratio or loss factor"),
    Spread("driven.damping.zeta", 0.20, "as for the driving side (Table 2)"),
    Spread("driven.sections.torque_meter.k", 0.03, "stiffness of the meter section: coupling "
           "fit and clamping, a few per cent"),
    Spread("driving.disks.engaging_rotor.J", 0.01, "rotor inertia known to about 1 %"),
)


@dataclass(frozen=True)
class BenchTruth:
    """How the simulated bench departs from the reference model (see the module docstring).

    Attributes
    ----------
    spreads : tuple of Spread
    torque_sd : float
        Relative standard deviation of the actual engaging and working motor torques around their
        set points, 1 (1.5 %, assumed: a torque-controlled drive's accuracy).
    end_stop_share : (float, float)
        Bounds of the share of the model's rigid lock-up impulse that reaches the shaft lines
        through the end stop at full travel (uniform), 1 (0.05 to 0.20, assumed: the dashpot's
        oil film cushions the last of the travel and takes the rest).
    contact_time : (float, float)
        Bounds of the end-stop contact duration (uniform), s (2 to 5 ms, assumed).
    ripple_fraction : float
        Torque ripple of each driven-side motor as a fraction of its rated torque, 1 (1 %,
        assumed).
    ripple_order : int
        Ripple periods per motor revolution (6, assumed: a six-pulse drive).
    rated_working : float, N·m
        Rated torque of the working motor: 25 N·m (Sec. 2.2, "motors of the test bench ... rated
        torque of 25 N·m").
    rated_load : float, N·m
        Rated torque of the load motor: 10 kW at 2000 r/min = 47.75 N·m (assumed: Table 3 gives
        the rated power 10 kW and the *maximum* speed 2000 r/min, not the rated speed; at a
        lower rated speed the rated torque, and the ripple, would be larger).
    pre_time : (float, float)
        Bounds of the time from the start of a recording (or of the end of the previous
        engagement's release) to the speed synchronisation, when the free-running driving side
        passes the driven speed (uniform; 2.1 to 2.6 s, assumed: a bench log starts some
        seconds before the engagement, and the detector then has more than its 2 s STA/LTA
        long-term window of quiet record before each impact and sees the synchronisation).
    hold_time : float
        Time kept after the impact onset, s (1.2 s: the impact is over in ~0.15 s, Fig. 12).
    release_time : float
        Raised-cosine release of the torque between two engagements in one recording, s (0.3 s,
        assumed: the paper describes one engagement per test).
    """

    spreads: tuple[Spread, ...] = DEFAULT_SPREADS
    torque_sd: float = 0.015
    end_stop_share: tuple[float, float] = (0.05, 0.20)
    contact_time: tuple[float, float] = (2e-3, 5e-3)
    ripple_fraction: float = 0.01
    ripple_order: int = 6
    rated_working: float = 25.0
    rated_load: float = 10e3 / (2000 * 2 * math.pi / 60)
    pre_time: tuple[float, float] = (2.1, 2.6)
    hold_time: float = 1.2
    release_time: float = 0.3

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["spreads"] = [asdict(s) for s in self.spreads]
        out["units"] = {"torque_sd": "1", "end_stop_share": "1", "contact_time": "s",
                        "ripple_fraction": "1", "rated_working": "N·m", "rated_load": "N·m",
                        "pre_time": "s", "hold_time": "s", "release_time": "s"}
        return out


# --------------------------------------------------------------------------- the trial's bench
def load_bench(params):
    """The bench parameter set, the two shaft-line parameter sets and the manifest label."""
    from toolkit.params import ParameterSet, load_params
    from toolkit.resources import bundled, data_dir

    if params is None:
        params = bundled("params", "bench.toml")
    ps = params if isinstance(params, ParameterSet) else load_params(params)
    base = Path(ps.path).parent if ps.path is not None else bundled("params")
    lines = {}
    for side in ("driving", "driven"):
        p = Path(ps.option(f"shafting.{side}"))
        lines[side] = load_params(p if p.is_absolute() else base / p)
    label = {"sha256": ps.sha256, "modified": list(ps.modified),
             "lines": {s: lp.sha256 for s, lp in lines.items()}}
    label["path"] = None
    if ps.path is not None:
        p = Path(ps.path).resolve()
        try:
            label["path"] = p.relative_to(data_dir().resolve().parent).as_posix()
        except ValueError:
            label["path"] = str(p)
    return ps, lines, label


def engagement_draws(j: int, seed: int, truth: BenchTruth = BenchTruth()) -> dict[str, Any]:
    """The raw random numbers of engagement ``j`` of a campaign, drawn in a fixed order.

    From ``SeedSequence(seed, spawn_key=(0, j))``: one standard normal per spread (``z``), the
    motor-torque factors (``m_in_factor``, ``m_t_factor``), ``u_phi`` (uniform on [0, 1); the
    relative angle is φ_r = u_phi · φ_rmax, Eq. (18)), the end-stop share and contact time and
    the pre-synchronisation time. :func:`simulate_campaign` uses exactly these.
    """
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0, j)))
    return {"z": rng.normal(size=len(truth.spreads)),
            "m_in_factor": 1.0 + truth.torque_sd * float(rng.normal()),
            "m_t_factor": 1.0 + truth.torque_sd * float(rng.normal()),
            "u_phi": float(rng.uniform()),
            "end_stop_share": float(rng.uniform(*truth.end_stop_share)),
            "end_stop_contact": float(rng.uniform(*truth.contact_time)),
            "pre_time": float(rng.uniform(*truth.pre_time))}


def trial_bench(ps, line_ps: dict, truth: BenchTruth, z: np.ndarray):
    """Build the trial's bench from one standard normal per spread (``z``, in spread order).

    ``clutch.*`` keys are drawn in the bench file, ``driving.*`` / ``driven.*`` keys in the shaft
    line files (the lines are rebuilt and the clutch's J_in, J_out, ... recomputed from them);
    ``<side>.damping.zeta`` multiplies the damping ratio the line ends up with (after any
    ``[shafting.damping]`` override of the bench file).

    Returns
    -------
    bp : toolkit.engagement.BenchParams
    drawn : dict key -> {value_si, nominal_si, si_unit, relative, sd}
    skipped : list of keys not found
    """
    from toolkit import engagement
    from toolkit.shafting import Damping, shaft_line_from_params

    bench_values: dict[str, float] = {}
    line_values: dict[str, dict[str, float]] = {"driving": {}, "driven": {}}
    damping: dict[str, float] = {}
    drawn, skipped = {}, []

    def note(key, p_si, unit, mult, sd):
        drawn[key] = {"value_si": float(p_si * mult), "nominal_si": float(p_si), "si_unit": unit,
                      "relative": float(mult), "sd": sd}

    for s, zi in zip(truth.spreads, z):
        mult = math.exp(s.sd * float(zi))
        side = s.key.split(".")[0]
        if side in line_values and s.key == f"{side}.damping.zeta":
            damping[side] = mult
        elif s.key in ps.parameters:
            p = ps.get(s.key)
            bench_values[s.key] = p.value_si * mult
            note(s.key, p.value_si, p.si_unit, mult, s.sd)
        elif side in line_values and s.key in line_ps[side].parameters:
            p = line_ps[side].get(s.key)
            line_values[side][s.key] = p.value_si * mult
            note(s.key, p.value_si, p.si_unit, mult, s.sd)
        else:
            skipped.append(s.key)
    reason = "drawn per trial by the simulated bench (toolkit.synth)"
    if bench_values:
        ps = ps.with_values(bench_values, provenance="assumed", reason=reason)
    bp = engagement.load_bench_params(ps)
    lines = {"driving": bp.driving, "driven": bp.driven}
    rebuilt = False
    for side, values in line_values.items():
        if values:
            line = shaft_line_from_params(
                line_ps[side].with_values(values, provenance="assumed", reason=reason), side)
            if ps.has_group("shafting.damping"):  # the bench file's override, as load_bench_params
                line = line.with_damping(Damping(
                    model=ps.option("shafting.damping.model", "modal"),
                    zeta=ps.si("shafting.damping.zeta", "1"),
                    source=ps.get("shafting.damping.zeta").source))
            lines[side], rebuilt = line, True
    for side, mult in damping.items():
        d = lines[side].damping
        if d.zeta is None:
            skipped.append(f"{side}.damping.zeta")
            continue
        zeta = np.asarray(d.zeta, dtype=float) * mult
        lines[side] = lines[side].with_damping(
            Damping(model=d.model, zeta=float(zeta) if zeta.ndim == 0 else zeta,
                    omega_ref=d.omega_ref, reference_mode=d.reference_mode,
                    rayleigh_modes=d.rayleigh_modes, source=reason))
        nominal = np.asarray(d.zeta, dtype=float)
        drawn[f"{side}.damping.zeta"] = {
            "value_si": zeta.tolist() if zeta.ndim else float(zeta),
            "nominal_si": nominal.tolist() if nominal.ndim else float(nominal), "si_unit": "1",
            "relative": mult, "sd": next(s.sd for s in truth.spreads
                                          if s.key == f"{side}.damping.zeta")}
    cp = bp.clutch
    if rebuilt:
        cp = engagement.clutch_from_lines(
            {k: getattr(cp, k) for k in engagement.CLUTCH_KEYS}, lines["driving"],
            lines["driven"], omega_0=cp.omega_0, j_in=bp.j_in, referral=cp.referral,
            spline_torque=cp.spline_torque, load_law=cp.load_law, lockup=cp.lockup,
            lockup_duration=cp.lockup_duration)
        cp.check()
    from dataclasses import replace

    bp = replace(bp, clutch=cp, driving=lines["driving"], driven=lines["driven"])
    return bp, drawn, skipped


def half_sine(t: np.ndarray, start: float, width: float) -> np.ndarray:
    """Unit half-sine pulse on [start, start + width]."""
    s = (t - start) / width
    return np.where((s >= 0) & (s <= 1), np.sin(np.pi * np.clip(s, 0, 1)), 0.0)


@dataclass
class SimulatedEngagement:
    """One engagement's draws, its reference run and its place in its file (internal)."""

    index: int
    m_in_set: float
    m_t_set: float
    draws: dict
    bp: Any
    res: Any = None
    stop: Any = None  # end-stop pulse section torques: {"driving.x": array, "driven.y": ...}
    sync: float = 0.0  # file times, s
    contact: float = 0.0
    i_contact: int = 0


def draw_engagement(j: int, m_in: float, m_t: float, ps, line_ps, truth: BenchTruth,
                     seed: int) -> SimulatedEngagement:
    """Every random choice of engagement ``j`` (seed spawn key (0, j)), in a fixed order."""
    from toolkit.clutch import omega_r_from_phi, omega_r_max, phi_r_max

    r = engagement_draws(j, seed, truth)
    bp, drawn, skipped = trial_bench(ps, line_ps, truth, r["z"])
    m_in_true = float(m_in * r["m_in_factor"])
    m_t_true = float(m_t * r["m_t_factor"])
    u_phi, share = r["u_phi"], r["end_stop_share"]
    contact, pre = r["end_stop_contact"], r["pre_time"]
    cp = bp.clutch
    pmax = float(phi_r_max(cp.b, cp.z_p))
    phi = u_phi * pmax
    draws = {"m_in": m_in_true, "m_t": m_t_true, "phi_r": phi, "phi_r_max": pmax,
             "omega_r": float(omega_r_from_phi(phi, m_in_true, cp.J_in)),
             "omega_r_max": float(omega_r_max(m_in_true, cp.J_in, cp.b, cp.z_p)),
             "J_in": float(cp.J_in), "end_stop_share": share, "end_stop_contact": contact,
             "pre_time": pre, "parameters": drawn, "skipped": skipped,
             "seed": {"entropy": seed, "spawn_key": [0, j]}}
    return SimulatedEngagement(index=j, m_in_set=float(m_in), m_t_set=float(m_t), draws=draws, bp=bp)


def meter_section(bp) -> str:
    """Section the bench's torque meter sits in: the bench file's ``[compare] torque_meter``."""
    key = dict(bp.compare).get("torque_meter", "driven.torque_meter")
    if not key.startswith("driven."):
        raise InputError(f"[compare] torque_meter = {key!r}: the simulated bench's meter is on "
                         "the driven line (between the clutch and the gearbox, Sec. 3.1)")
    return key


def read_sign(bp) -> float:
    """Sign that turns the model's driven-side section torque into the meter's reading.

    The bench's meter reads positive when the clutch drives the gearbox. With the paper's sign
    (Eq. (17): -T_s on the driven line) the model's section torque has the opposite sign.
    """
    return -1.0 if bp.load_sign == "paper" else 1.0


def run_engagement(e: SimulatedEngagement, truth: BenchTruth) -> None:
    """The reference model with the trial's parameters, then the end-stop pulse on both lines."""
    from toolkit import engagement
    from toolkit.newmark import NewmarkSolver

    d = e.draws
    need = truth.hold_time + truth.release_time + 0.05
    t_end = 1.0 + need
    while True:
        res = engagement.simulate(e.bp, omega_r=d["omega_r"], m_in=d["m_in"], m_t=d["m_t"],
                                  dt=FINE_DT, t_end=t_end)
        if res.t1 + need <= t_end:
            break
        t_end = res.t1 + need + 0.1
    e.res = res
    mr = res.meshing
    # end stop: a share of the rigid lock-up's impulse as a half-sine pulse at t2 (area = share*I)
    tau = d["end_stop_contact"]
    impulse = d["end_stop_share"] * mr.lockup_impulse
    amp = impulse * math.pi / (2.0 * tau)
    pulse = amp * half_sine(res.time, mr.t2, tau)
    sd, sn = (1.0, -1.0) if e.bp.load_sign == "paper" else (-1.0, 1.0)
    e.stop = {}
    for side, line, sign in (("driving", e.bp.driving, sd), ("driven", e.bp.driven, sn)):
        r = NewmarkSolver(line, FINE_DT).run(sign * pulse[None, :], outputs=("section_torque",))
        for k, s in enumerate(line.sections):
            e.stop[f"{side}.{s}"] = r.section_torque[0, :, k]
    d.update({"t1_model": float(mr.t1), "t2_model": float(mr.t2),
              "spline_peak": float(mr.peak), "lockup_impulse": float(mr.lockup_impulse),
              "omega_rel_lockup": float(mr.omega_rel_lockup), "end_stop_impulse": float(impulse),
              "end_stop_peak": float(amp),
              # size of the departure where it is measured: the end-stop response alone
              "end_stop_meter_peak": float(np.max(np.abs(e.stop[meter_section(e.bp)])))})


def motor_ripple(bp, t: np.ndarray, truth: BenchTruth, rng: np.random.Generator, lead: float = 2.0):
    """Section torques of the driven line under the working and load motors' torque ripple.

    Each motor's ripple is ``ripple_fraction * rated * sin(order * omega * t + phase)``, omega its
    own shaft's speed at n0; run from ``lead`` seconds before the recording so that the start-up
    transient of the lightly damped line has died out.
    """
    from toolkit.newmark import NewmarkSolver

    line = bp.driven
    n0 = float(bp.clutch.omega_0)
    phases = rng.uniform(0.0, 2 * np.pi, 2)
    nlead = int(round(lead / FINE_DT))
    tt = np.concatenate([t[0] - FINE_DT * np.arange(nlead, 0, -1), t])
    load = np.zeros((1, len(tt), line.ndof))
    info = {}
    for (disk, rated), ph in zip((("working_rotor", truth.rated_working),
                                  ("load_rotor", truth.rated_load)), phases):
        d = next((x for x in line.disks if x.name == disk), None)
        if d is None:
            continue
        freq = truth.ripple_order * n0 * d.speed_ratio / (2 * np.pi)
        a = truth.ripple_fraction * rated
        load[0, :, d.dof] += d.speed_ratio * a * np.sin(2 * np.pi * freq * tt + ph)
        info[disk] = {"amplitude": a, "frequency": freq, "phase": float(ph)}
    r = NewmarkSolver(line, FINE_DT).run(load, outputs=("section_torque",))
    out = {f"driven.{s}": r.section_torque[0, nlead:, k] for k, s in enumerate(line.sections)}
    return out, info


__all__ = ["BenchTruth", "DEFAULT_SPREADS", "FINE_DT", "SimulatedEngagement", "Spread",
           "draw_engagement", "engagement_draws", "half_sine", "load_bench", "meter_section",
           "motor_ripple", "read_sign", "run_engagement", "trial_bench"]
