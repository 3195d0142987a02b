"""The bench set's calibration: the spline peaks exactly, then the shaft-response compromise.

:func:`calibrate_bench` (the engine of ``clutchbench calibrate``) meets the two helical-spline
peaks of the paper (230.04 N·m at ω_r = 0, Sec. 2.2, Fig. 5; 794.15 N·m at ω_rmax, Sec. 2.3,
Fig. 8) exactly with c and L_R (:func:`fit_spline_peaks`), then chooses z_p and the driven
rotor reading by the least-squares compromise over the shaft responses, the band and the impact
duration; :func:`compare_readings` tabulates what each reading the paper leaves open does to
the targets (referral 1/i² or 1/i, the spline torque, the driving inertia, the load law, the
lock-up, the damping ratio, the driven rotor), with the spline peaks refitted under each;
:func:`rewrite_params_text` puts new values into a parameter file's text, keeping its layout
and comments. Built on
:mod:`toolkit.calibrate` (targets, fit, identifiability); docs/model.md and docs/calibration.md
give the procedure and its results.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from toolkit.calibrate import (PAPER_TARGET_MAP, CalibrationResult, CalParam, SensitivityResult,
                               Target, apply_values, calibrate, decay_time, get_value,
                               model_outputs, paper_targets, reported, sensitivity)
from toolkit.clutch import phi_r_max
from toolkit.engagement import BenchParams, load_bench_params
from toolkit.errors import InputError

SPLINE_KEYS = ("model.spline_peak_omega_r_zero", "model.spline_peak_omega_r_max")


def fit_spline_peaks(bp: BenchParams, targets: Sequence[Target] | None = None, *,
                     tol: float = 1e-10) -> tuple[BenchParams, np.ndarray]:
    """Fit the dashpot coefficient c and onset L_R so the two spline peaks are met exactly.

    The peak ratio (ω_rmax over ω_r = 0) fixes L_R·b·z_p / r (through φ_rmax of Eq. (18)) and
    the ω_r = 0 peak then fixes c (the quasi-static balance M_hr(t1+) ≈ F_R/(A2 + A1·A3) with
    F_R of Eq. (2)). Start: the constant-relative-acceleration estimate
    L_R ≈ r·φ_rmax / (ratio - 1); the full travel L and the ratchet-pawl separation L_p move
    with L_R (:func:`apply_values`). Only the clutch is solved (no shaft lines).

    Returns
    -------
    (BenchParams, residuals)
        The set with c and L_R replaced and the log residuals ln(model / paper) of both peaks.
    """
    targets = list(targets or paper_targets(bp, keys=SPLINE_KEYS))
    if [t.omega_r for t in targets] != ["zero", "max"]:
        raise InputError("fit_spline_peaks needs the omega_r = 0 and omega_r_max spline peaks")
    p0, p1 = (t.value for t in targets)
    cp = bp.clutch
    L_R = float(cp.r * phi_r_max(cp.b, cp.z_p) / (p1 / p0 - 1.0))
    first = model_outputs(apply_values(bp, {"clutch.L_R": L_R}), targets)
    c = float(cp.c) * p0 / first[targets[0].key]

    def fun(x):
        b = apply_values(bp, {"clutch.c": math.exp(x[0]), "clutch.L_R": math.exp(x[1])})
        out = model_outputs(b, targets)
        return np.array([math.log(out[t.key] / t.value) for t in targets])

    sol = least_squares(fun, np.log([c, L_R]), xtol=tol, ftol=tol, gtol=tol, diff_step=1e-6)
    best = apply_values(bp, {"clutch.c": math.exp(sol.x[0]), "clutch.L_R": math.exp(sol.x[1])})
    return best, fun(sol.x)


@dataclass(frozen=True, eq=False)
class BenchCalibration:
    """Outcome of :func:`calibrate_bench`.

    Attributes
    ----------
    table : DataFrame, one row per candidate z_p
        c, L_R, t2, every target's model value and relative error (percent), the cost and
        whether meshing ends before ``t2_max``.
    best : BenchParams
        The chosen candidate, spline peaks fitted exactly.
    verify : DataFrame
        The chosen candidate's targets recomputed at ``dt_verify``: key, paper, model,
        error_percent.
    z_p : float
        The chosen number of ratchet teeth.
    outputs : dict
        All model outputs of the chosen set at ``dt_verify``.
    dt, dt_verify : float, s
    """

    table: pd.DataFrame
    best: BenchParams
    verify: pd.DataFrame
    z_p: float
    outputs: dict
    dt: float
    dt_verify: float

    def values(self) -> dict:
        """The calibrated values (SI): c, L_R, z_p, and L, L_p moved with L_R."""
        cp = self.best.clutch
        return {"clutch.c": float(cp.c), "clutch.L_R": float(cp.L_R), "clutch.z_p": float(cp.z_p),
                "clutch.L": float(cp.L), "clutch.L_p": float(cp.L_p)}

    def to_dict(self) -> dict:
        return {"z_p": self.z_p, "driven_rotor": self.best.compare.get("driven_rotor"),
                "values": self.values(), "dt": self.dt,
                "dt_verify": self.dt_verify, "outputs": self.outputs,
                "candidates": self.table.to_dict(orient="records"),
                "verify": self.verify.to_dict(orient="records")}


def _cost(targets, outs, t2_max, skip=SPLINE_KEYS):
    r = [t.weight * (outs[t.key] - t.value) / t.value for t in targets if t.key not in skip]
    wall = max(0.0, outs["t2_zero"] - t2_max, outs["t2_max"] - t2_max) / 0.01
    return float(np.sum(np.square(r))), wall


#: Readings of the paper's "rotor at the driven end" (Fig. 7, 9) tried by :func:`calibrate_bench`.
DRIVEN_ROTOR_READINGS = ("driven.working_rotor", "driven.load_rotor")


def calibrate_bench(bp: BenchParams | None = None,
                    z_p: Sequence[float] = (1, 2, 4, 8, 16, 24, 32, 40, 48, 56, 64), *,
                    driven_rotor: Sequence[str] = DRIVEN_ROTOR_READINGS, t2_max: float = 1.0,
                    dt: float = 5e-4, dt_verify: float = 1e-4,
                    values: Mapping[str, float] | None = None,
                    progress: Any = None) -> BenchCalibration:
    """Calibrate the bench set: spline peaks exactly, shaft responses by the best compromise.

    For every candidate number of ratchet teeth ``z_p`` (the pawl count b stays as given), c and
    L_R are fitted so that both spline peaks are met exactly (:func:`fit_spline_peaks`); the
    remaining targets (driving rotor 59.31, driven rotor 12.54, band 12.51-32.91 N·m, impact
    duration 0.15 s, weight 0.2) are evaluated and the candidate with the least sum of squared
    weighted relative errors among those whose meshing ends within ``t2_max`` (Sec. 2.2: "less
    than 1 s") is chosen. b·z_p sets the width of the impact pulse (through φ_rmax and the
    relative speed at the dashpot onset), the one shape parameter the spline peaks leave free.
    Each candidate is scored for every reading in ``driven_rotor`` of which section the paper's
    "rotor at the driven end" is (the paper does not say: the working-machine rotor or the
    load-machine rotor, both on the driven side); the chosen reading goes to ``[compare]``.
    The scan runs at ``dt`` and the chosen set is recomputed at ``dt_verify``.

    Parameters
    ----------
    bp : BenchParams
        Start (default the bundled bench set); the other parameters are kept.
    z_p : sequence of numbers
        Candidate ratchet tooth counts (integers: a tooth count).
    t2_max : s
    dt, dt_verify : s
        Newmark steps of the scan and of the verification.
    values : mapping, optional
        Target values replacing the paper's (keys of :data:`PAPER_TARGET_MAP`).
    progress : callable, optional
        Called with each candidate's row (dict) as it is done.
    """
    if not t2_max > 0:  # NaN would pass every candidate: max(0, nan) is 0 in _cost
        raise InputError(f"t2_max = {t2_max} s: the limit on the meshing time must be > 0 "
                         "(Sec. 2.2: 'less than 1 s')")
    bp = bp or load_bench_params()
    spline = paper_targets(bp, keys=SPLINE_KEYS, values=values)
    rows, fitted = [], []
    for z in z_p:
        cand, res = fit_spline_peaks(bp.with_clutch(z_p=float(z)), spline)
        for section in driven_rotor:
            c2 = replace(cand, compare={**cand.compare, "driven_rotor": section})
            targets = paper_targets(c2, values=values)
            outs = model_outputs(c2, targets, dt)
            cost, wall = _cost(targets, outs, t2_max)
            row = {"z_p": float(z), "b": float(cand.clutch.b), "driven_rotor": section,
                   "c": float(cand.clutch.c), "L_R": float(cand.clutch.L_R),
                   "t2_zero": outs["t2_zero"], "t2_max": outs["t2_max"],
                   "spline_residual_max": float(np.max(np.abs(res))), "cost": cost,
                   "feasible": wall == 0.0}
            for t in targets:
                row[t.key] = outs[t.key]
                row[t.key + ".error_percent"] = 100.0 * (outs[t.key] - t.value) / t.value
            rows.append(row)
            fitted.append(c2)
            if progress is not None:
                progress(row)
    table = pd.DataFrame(rows)
    ok = table[table["feasible"]]
    if ok.empty:
        raise InputError(f"no candidate z_p meshes within t2_max = {t2_max} s; "
                         f"t2 = {table[['t2_zero', 't2_max']].max(axis=1).tolist()}")
    k = int(ok["cost"].idxmin())
    best = fitted[k]
    targets = paper_targets(best, values=values)
    outs = model_outputs(best, targets, dt_verify)
    verify = pd.DataFrame([{"key": t.key, "paper": t.value, "model": outs[t.key],
                            "error_percent": 100.0 * (outs[t.key] - t.value) / t.value}
                           for t in targets])
    return BenchCalibration(table=table, best=best, verify=verify, z_p=float(table["z_p"][k]),
                            outputs=outs, dt=dt, dt_verify=dt_verify)


def with_readings(bp: BenchParams, *, referral: str | None = None, j_in: str | None = None,
                  zeta: float | None = None, spline_torque: str | None = None,
                  load_law: str | None = None, lockup: str | None = None,
                  driven_rotor: str | None = None) -> BenchParams:
    """A copy of ``bp`` under other readings of the paper (docs/model.md, options).

    ``referral`` ("i2" / "i", Eq. (8)/(11)), ``j_in`` ("chain": the whole Table 1 chain;
    "member": the driving part of the clutch alone, Eq. (1)), ``zeta`` (modal damping ratio of
    both lines instead of the 0.064 reading), ``spline_torque``, ``load_law``, ``lockup`` (clutch
    options) and ``driven_rotor`` (the section the paper's driven-end rotor numbers refer to).
    """
    out = bp
    opts = {k: v for k, v in (("referral", referral), ("spline_torque", spline_torque),
                              ("load_law", load_law), ("lockup", lockup)) if v is not None}
    if opts:
        out = out.with_clutch(**opts)
    if j_in is not None:
        J = np.asarray(out.driving.J, dtype=float)
        if j_in == "chain":
            value = float(np.sum(J))
        elif j_in == "member":
            value = float(J[out.driving.input_dof])
        else:
            raise InputError(f"j_in {j_in!r}: choose 'chain' or 'member'")
        out = replace(out.with_clutch(J_in=value), j_in=j_in)
    if zeta is not None:
        out = out.with_damping(float(zeta))
    if driven_rotor is not None:
        if driven_rotor not in out.section_names:
            raise InputError(f"no section {driven_rotor!r}; sections: {out.section_names}")
        out = replace(out, compare={**out.compare, "driven_rotor": driven_rotor})
    return out


#: The alternative readings :func:`compare_readings` measures, one change each from the set.
READINGS = (
    ("bench set", {}),
    ("referral 1/i (paper-literal Eq. (11))", {"referral": "i"}),
    ("T_s = M_hr + M_fr", {"spline_torque": "M_hr+M_fr"}),
    ("J_in = driving member only", {"j_in": "member"}),
    ("load law constant", {"load_law": "constant"}),
    ("lock-up as a 2 ms pulse", {"lockup": "pulse"}),
    ("damping ratio 0.3", {"zeta": 0.3}),
    ("driven rotor = working rotor", {"driven_rotor": "driven.working_rotor"}),
    ("driven rotor = torque meter", {"driven_rotor": "driven.torque_meter"}),
)


def compare_readings(bp: BenchParams | None = None, readings=READINGS, *, refit: bool = True,
                     dt: float = 5e-4) -> pd.DataFrame:
    """What each alternative reading changes: every target's model value and error (percent).

    With ``refit`` the spline peaks are re-fitted (c, L_R) under each reading first, so the
    rows show what the reading does to the shaft responses at matched peaks; without, the raw
    effect of the reading on the calibrated set.
    """
    bp = bp or load_bench_params()
    rows = []
    for label, change in readings:
        b = with_readings(bp, **change)
        if refit:
            b, _ = fit_spline_peaks(b)
        targets = paper_targets(b)
        outs = model_outputs(b, targets, dt)
        row = {"reading": label, "c": float(b.clutch.c), "L_R": float(b.clutch.L_R),
               "t2_zero": outs["t2_zero"]}
        for t in targets:
            row[t.key] = outs[t.key]
            row[t.key + ".error_percent"] = 100.0 * (outs[t.key] - t.value) / t.value
        rows.append(row)
    return pd.DataFrame(rows)


def rewrite_params_text(text: str, ps, updates: Mapping[str, tuple[float, str]],
                        header: Sequence[str] = (), options: Mapping[str, str] | None = None
                        ) -> str:
    """Replace parameters in a parameter file's text, keeping its layout and comments.

    Parameters
    ----------
    text : str
        The file's text.
    ps : ParameterSet
        The same file loaded (for each key's unit).
    updates : mapping
        Dotted key -> (new SI value, calibration target text); each becomes
        ``key = { value = ..., unit = <its unit>, provenance = "calibrated", target = ... }``.
    header : sequence of str
        Comment lines (without ``#``) that replace every ``# calibration:`` line at the top.
    options : mapping, optional
        Dotted key -> new string value of an existing option line (its trailing comment kept).
    """
    from toolkit.params import si_conversion

    lines = text.splitlines()
    section = ""
    done = set()
    for n, line in enumerate(lines):
        stripped = line.strip()
        if stripped.startswith("[") and stripped.endswith("]"):
            section = stripped.strip("[]").strip()
            continue
        for key, (value, target) in updates.items():
            group, name = key.rsplit(".", 1)
            if section == group and stripped.split("=", 1)[0].strip() == name:
                unit = ps.get(key).unit
                factor, _ = si_conversion(unit)
                v = float(value) / factor
                vtxt = repr(int(round(v))) if name in ("b", "z_p") else f"{v:.6g}"
                tq = target.replace("\\", "\\\\").replace('"', '\\"')
                lines[n] = (f'{name} = {{ value = {vtxt}, unit = "{unit}", '
                            f'provenance = "calibrated", target = "{tq}" }}')
                done.add(key)
        for key, value in (options or {}).items():
            group, name = key.rsplit(".", 1)
            if section == group and stripped.split("=", 1)[0].strip() == name:
                comment = line[line.index("#"):] if "#" in line else ""
                lines[n] = f'{name} = "{value}"' + (f"   {comment}" if comment else "")
                done.add(key)
    missing = (set(updates) | set(options or {})) - done
    if missing:
        raise InputError(f"{ps.path}: no line for {sorted(missing)}")
    body = [ln for ln in lines if not ln.startswith("# calibration:")]
    if header:
        k = 0
        while k < len(body) and body[k].startswith("#"):
            k += 1
        body = body[:k] + [f"# calibration: {h}" for h in header] + body[k:]
    return "\n".join(body) + "\n"


__all__ = ["BenchCalibration", "CalParam", "CalibrationResult", "READINGS", "calibrate_bench",
           "compare_readings", "with_readings",
           "fit_spline_peaks", "rewrite_params_text", "PAPER_TARGET_MAP", "SensitivityResult", "Target",
           "apply_values", "calibrate", "decay_time", "get_value", "model_outputs",
           "paper_targets", "reported", "sensitivity"]
