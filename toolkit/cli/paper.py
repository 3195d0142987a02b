"""``clutchbench paper [--params FILE] [--json]``: the reproduction ledger of the paper's numbers.

Every number of ``data/paper/reported.toml`` with the paper's value, the toolkit's
recomputation, the difference and a verdict. Model numbers (spline peaks, rotor responses, the
band, the meshing time) are recomputed by running the model now on the bench set; percentages
are recomputed from the paper's own numbers by the formula stored with them (and, for
information, with the model's numbers in place of the paper's model numbers); the two
validation deviations by :func:`toolkit.validation.paper.paper_deviations`. Measurements cannot
be recomputed: they are listed with the model's value of the same quantity where there is one.
"""

from __future__ import annotations

import argparse
import ast
import operator
from collections.abc import Mapping

import numpy as np

from toolkit.calibrate import model_outputs, paper_targets, reported
from toolkit.cli.output import print_json, print_table
from toolkit.cli.simulate import check_bench_step, naming_m_t
from toolkit.engagement import BenchParams, band, load_bench_params
from toolkit.errors import InputError
from toolkit.newmark import DEFAULT_DT
from toolkit.validation.paper import paper_deviations

#: A model number is reproduced when the toolkit's value is within this relative difference
#: (the calibration's criterion for the spline peaks).
MODEL_TOL = 5e-3
#: "The impact lasts about 0.15 s": a rough reading of Fig. 12, taken as +-0.05 s.
DURATION_TOL = 0.05

COMPROMISE = ("the calibration's best compromise (docs/model.md, section 4): with the 1/i² "
              "referral and damping ratio 0.064, no physically consistent parameter set meets "
              "59.31, 12.54 and 32.91 N·m together")


# -- formulas of reported.toml ---------------------------------------------------------------------
_OPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
        ast.Div: operator.truediv, ast.USub: operator.neg}


def evaluate_formula(formula: str, values: Mapping[str, float]) -> float:
    """Evaluate ``formula`` (numbers, + - * /, parentheses, dotted keys of ``values``)."""
    try:
        tree = ast.parse(formula, mode="eval")
    except SyntaxError as exc:
        raise InputError(f"reported formula {formula!r}: {exc}") from exc

    def name(node):
        if isinstance(node, ast.Name):
            return node.id
        if isinstance(node, ast.Attribute):
            return f"{name(node.value)}.{node.attr}"
        raise InputError(f"reported formula {formula!r}: unsupported {ast.dump(node)}")

    def ev(node):
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)):
            return float(node.value)
        if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
            return _OPS[type(node.op)](ev(node.left), ev(node.right))
        if isinstance(node, ast.UnaryOp) and type(node.op) in _OPS:
            return _OPS[type(node.op)](ev(node.operand))
        key = name(node)
        if key not in values:
            raise InputError(f"reported formula {formula!r}: unknown key {key!r}")
        return float(values[key])

    return ev(tree)


def decimals(value: float) -> int:
    """Decimals of a value as printed (typed with at most 4 decimals in reported.toml)."""
    text = f"{value:.4f}".rstrip("0").rstrip(".")
    return len(text.split(".")[1]) if "." in text else 0


def digit_slip(printed: float, recomputed: float) -> str | None:
    """The recomputed value at the printed precision if it differs from the print in one digit."""
    d = decimals(printed)
    a, b = f"{printed:.{d}f}", f"{recomputed:.{d}f}"
    if len(a) == len(b) and sum(x != y for x, y in zip(a, b)) == 1:
        return b
    return None


# -- the ledger ------------------------------------------------------------------------------------
def _row(key, entry, toolkit, verdict, reason, how, model_based=None):
    paper = float(entry["value"])
    diff = None if toolkit is None else float(toolkit) - paper
    rel = None if toolkit is None or paper == 0 else 100.0 * diff / paper
    return {"key": key, "kind": entry.get("kind"), "section": entry.get("section"),
            "unit": entry.get("unit"), "paper": paper,
            "toolkit": None if toolkit is None else float(toolkit), "difference": diff,
            "difference_percent": rel, "verdict": verdict, "reason": reason, "how": how,
            "model_based": model_based}


def model_numbers(bp: BenchParams, n: int = 41, dt: float = DEFAULT_DT) -> dict:
    """The model's value of every model number of reported.toml, by running the model now."""
    missing = [r for r in ("driving_rotor", "driven_rotor") if r not in bp.compare]
    if missing:
        where = bp.params.path if bp.params is not None else "the bench set"
        raise InputError(f"{where}: no [compare] {' / '.join(missing)}: the ledger needs the "
                         "sections the paper's rotor numbers refer to")
    bd = band(bp, n=n, dt=dt)
    drv, drn = bp.compare["driving_rotor"], bp.compare["driven_rotor"]
    meter = bp.compare.get("torque_meter", "driven.torque_meter")
    a_drn = bd.amplitudes[drn]
    out = {
        "model.spline_peak_omega_r_zero": float(bd.spline_peak[0]),
        "model.spline_peak_omega_r_max": float(bd.spline_peak[-1]),
        "model.driving_rotor_response": float(bd.amplitudes[drv][0]),
        "model.driven_rotor_response": float(a_drn[0]),
        "model.band_min": float(np.min(a_drn)),
        "model.band_max": float(np.max(a_drn)),
        "band_argmin": int(np.argmin(a_drn)),
        "band_argmax": int(np.argmax(a_drn)),
        "meter_band": (float(np.min(bd.amplitudes[meter])), float(np.max(bd.amplitudes[meter]))),
        "claims.meshing_time": float(np.max(bd.t2)),
        "sections": {"driving_rotor": drv, "driven_rotor": drn, "torque_meter": meter},
    }
    dur = paper_targets(bp, keys=("measured.impact_duration",))
    out["measured.impact_duration"] = model_outputs(bp, dur, dt)["measured.impact_duration"]
    return out


def ledger(bp: BenchParams | None = None, *, n: int = 41, dt: float = DEFAULT_DT) -> list[dict]:
    """One row per number of reported.toml: paper, toolkit, difference, verdict, reason.

    Parameters
    ----------
    bp : BenchParams
        The bench set to run (default the bundled one).
    n : int
        ω_r points of the band (Eq. (19) range).
    dt : s
        Newmark step.
    """
    bp = bp or load_bench_params()
    rep = reported()
    mod = model_numbers(bp, n=n, dt=dt)
    paper_vals = {k: float(v["value"]) for k, v in rep.items()}
    model_vals = {**paper_vals, **{k: v for k, v in mod.items() if k.startswith("model.")}}
    devs = paper_deviations()
    rows = []
    for key, entry in rep.items():
        kind = entry.get("kind")
        paper = float(entry["value"])
        if key.startswith("conditions."):
            used = {"conditions.working_torque": bp.m_t, "conditions.engaging_torque": bp.m_in,
                    "conditions.gear_ratio": float(bp.clutch.i)}.get(key)
            if used is None:
                rows.append(_row(key, entry, None, "input",
                                 "not a model input (used by ingest / validation as printed)",
                                 "-"))
            else:
                ok = abs(used - paper) <= 1e-12 * max(1.0, abs(paper))
                rows.append(_row(key, entry, used, "input, used" if ok else "input, CHANGED",
                                 "the bench set's value" if ok else
                                 "the bench set uses another value", "bench set"))
        elif key.startswith("model."):
            got = mod[key]
            rel = abs(got - paper) / paper
            if rel <= MODEL_TOL:
                verdict, reason = "reproduced", f"within {100 * MODEL_TOL:g}%"
                if key.startswith("model.spline_peak"):
                    reason += " (c and L_R are calibrated to it)"
            else:
                verdict, reason = "not reproduced", COMPROMISE
            if key == "model.band_min" and mod["band_argmin"] == 0:
                reason += ("; the paper's band minimum 12.51 and its omega_r = 0 response "
                           "12.54 should be one number: the model's band minimum is at "
                           "omega_r = 0")
            section = {"model.driving_rotor_response": "driving_rotor"}.get(
                key, "driven_rotor" if "rotor" in key or "band" in key else None)
            how = "model now" + (f", section {mod['sections'][section]}" if section else "")
            rows.append(_row(key, entry, got, verdict, reason, how))
        elif key == "measured.impact_duration":
            got = mod[key]
            ok = abs(got - paper) <= DURATION_TOL
            rows.append(_row(key, entry, got, "reproduced" if ok else "not reproduced",
                             f"model torque-meter decay to 10% after t1 (omega_r = 0) against "
                             f"'about 0.15 s' (+-{DURATION_TOL:g} s); the decay is set by the "
                             "damping reading 0.064 (docs/shafting.md)",
                             "model now, section " + mod["sections"]["torque_meter"]))
        elif kind == "measured":
            lo, hi = mod["meter_band"]
            rows.append(_row(key, entry, None, "measurement",
                             "a bench measurement: the recordings are not published, so it "
                             "cannot be recomputed; the model's torque-meter band is "
                             f"{lo:.2f}-{hi:.2f} N·m (the paper compares the rotor band)", "-"))
        elif key in ("derived.deviation_max", "derived.deviation_min"):
            claim = devs.maximum if key.endswith("max") else devs.minimum
            d = claim.deviation
            if claim.reproduces:
                val = abs(d.relative_to_theory if claim.reading == "relative to theory"
                          else d.relative_to_measured)
                verdict, reason = "reproduced", f"{claim.reading}, at the printed precision"
            else:
                val = abs(d.relative_to_theory)
                verdict = "not reproducible"
                reason = (f"from the paper's numbers: {abs(d.relative_to_theory):.2f}% of "
                          f"theory, {abs(d.relative_to_measured):.2f}% of measurement; "
                          f"{claim.printed:g}% would need a theoretical value of "
                          f"{claim.implied_theory_relative_to_theory:.2f} (or "
                          f"{claim.implied_theory_relative_to_measured:.2f}) N·m")
                for alt, dv in claim.alternatives.items():
                    reason += (f"; against {alt} {dv.theory:g}: "
                               f"{abs(dv.relative_to_theory):.2f}%")
            formula = entry.get("formula")
            mb = evaluate_formula(formula, model_vals) if formula else None
            rows.append(_row(key, entry, val, verdict, reason,
                             "toolkit.validation.paper.paper_deviations", mb))
        elif kind in ("derived",):
            formula = entry.get("formula")
            if not formula:
                raise InputError(f"reported.toml: {key} is derived but has no formula")
            val = evaluate_formula(formula, paper_vals)
            tol = 0.5 * 10.0 ** (-decimals(paper)) + 1e-9
            if abs(val - paper) <= tol:
                verdict, reason = "reproduced", "at the printed precision"
            else:
                slip = digit_slip(paper, val)
                verdict = "not reproduced"
                reason = (f"a typo for {slip}: one digit differs" if slip else
                          "the paper's numbers do not give it")
            if key == "derived.band_increase":
                # the text says "higher than that under omega_r of 0", which Sec. 2.2 gives as
                # the driven response 12.54, not the band minimum 12.51 the print matches
                alt = evaluate_formula(formula.replace("model.band_min",
                                                       "model.driven_rotor_response"),
                                       paper_vals)
                reason += (f"; with the omega_r = 0 response 12.54 N·m of Sec. 2.2 (what the "
                           f"text says) it would be {alt:.2f}%")
            rows.append(_row(key, entry, val, verdict, reason, f"paper numbers: {formula}",
                             evaluate_formula(formula, model_vals)))
        elif kind == "bound":
            got = mod[key]
            ok = got < paper
            rows.append(_row(key, entry, got, "reproduced" if ok else "not reproduced",
                             f"largest t2 over the band {'below' if ok else 'above'} "
                             f"{paper:g} s", "model now"))
        else:
            raise InputError(f"reported.toml: {key} has unknown kind {kind!r}")
    return rows


# -- the command -----------------------------------------------------------------------------------
def register(subparsers) -> None:
    p = subparsers.add_parser(
        "paper", help="the reproduction ledger: every number of the paper, recomputed",
        description=__doc__.split("\n\n")[0].split(": ", 1)[1])
    p.add_argument("--params", metavar="FILE", help="bench parameter file (default bundled)")
    p.add_argument("--n", type=int, default=41, help="omega_r points of the band (default 41)")
    p.add_argument("--dt", type=float, default=DEFAULT_DT, help="Newmark step, s")
    p.add_argument("--json", action="store_true", help="machine-readable JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.n < 2:
        raise InputError("--n must be >= 2")
    bp = load_bench_params(args.params)
    check_bench_step(bp, args.dt, "--dt")
    with naming_m_t(None, bp.to_dict()["path"]):
        rows = ledger(bp, n=args.n, dt=args.dt)
    counts = {}
    for r in rows:
        counts[r["verdict"]] = counts.get(r["verdict"], 0) + 1
    if args.json:
        print_json({"params": str(bp.params.path) if bp.params is not None else None,
                    "sha256": bp.params.sha256 if bp.params is not None else None,
                    "n": args.n, "dt": args.dt, "model_tolerance": MODEL_TOL,
                    "counts": counts, "rows": rows})
        return 0
    print_table([(r["key"], r["paper"], r["toolkit"], r["difference"], r["verdict"])
                 for r in rows], ["number", "paper", "toolkit", "difference", "verdict"],
                digits=6)
    print()
    for r in rows:
        if r["verdict"] not in ("input", "input, used"):
            extra = (f" [with the model's numbers: {r['model_based']:.4g}]"
                     if r["model_based"] is not None else "")
            print(f"{r['key']}: {r['reason']} ({r['how']}){extra}")
    print("\n" + ", ".join(f"{v}: {k}" for k, v in counts.items()))
    return 0
