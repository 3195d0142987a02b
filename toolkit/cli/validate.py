"""``clutchbench validate [RECORDINGS...] [--json]``: the validation metrics, without the report.

Runs the same chain as ``clutchbench report`` (ingest, detect, simulate, validate) and prints
the verdict, the paper's deviations and every metric of the like-with-like comparison (with
``--json``: the whole results dict of the report). With ``--measured FILE --predicted FILE`` it
validates two lists of amplitudes directly (CSV with an ``amplitude`` column or one column, or a
JSON list), with no recordings and no simulation.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from ingest.channels import split_name_unit
from ingest.units import UnitError, si_factor
from toolkit.cli.arguments import intermix, reading_options
from toolkit.cli.output import print_json
from toolkit.cli.report import (add_campaign_arguments, build, print_left_out,
                                print_torque_source, print_unresolved)
from toolkit.errors import InputError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "validate", help="print the validation metrics and verdict (no report written)",
        description=__doc__.split("\n\n")[0].split(": ", 1)[1])
    add_campaign_arguments(p)
    p.add_argument("--measured", metavar="FILE", help="measured amplitudes (N·m), CSV or JSON")
    p.add_argument("--predicted", metavar="FILE", help="predicted amplitude samples (N·m)")
    p.add_argument("--json", action="store_true", help="machine-readable JSON")
    intermix(p)  # recordings after options, as detect, info and convert take them
    p.set_defaults(func=run)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_values(path: str | Path, what: str, column: str | None = None) -> np.ndarray:
    """Amplitudes (N·m) from a JSON list (or {"amplitude": [...]}) or a CSV column: ``column``
    if given (a model section of a ``clutchbench montecarlo --out`` file, picked with
    ``--section``), else the one named ``amplitude``, with its unit if the header gives one
    (``amplitude [kN·m]``), else the only column."""
    p = Path(path)
    if p.suffix.lower() == ".json":
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise InputError(f"{p}: not valid JSON: {exc}") from exc
        if isinstance(data, dict):
            data = data.get(column or "amplitude")
        elif column is not None:  # a bare list has no columns to pick: said, not ignored
            raise InputError(f"{p}: a JSON list has no column {column!r} to pick (--section "
                             "picks a column of a CSV or a key of a JSON object)")
        if not isinstance(data, list):
            raise InputError(f"{p}: expected a JSON list of {what} (or {{\"amplitude\": [...]}})")
        try:
            values = np.asarray([np.nan if v is None else v for v in data], dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InputError(f"{p}: {what} must be a list of numbers: {exc}") from exc
    else:
        try:
            df = pd.read_csv(p)
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
            raise InputError(f"{p}: not a CSV of {what}: {exc}") from exc
        if df.shape[1] == 1 and _is_number(str(df.columns[0])):
            # no header: the first line is the first amplitude, not a column name to drop
            df = pd.read_csv(p, header=None, names=["amplitude"])
        # 'amplitude [kN·m]' is an amplitude in kN·m: converted, never taken as N·m
        named = [c for c in df.columns if split_name_unit(str(c))[0] == (column or "amplitude")]
        if column is not None and not named:
            raise InputError(f"{p}: no column {column!r}; columns: {', '.join(map(str, df.columns))}")
        if len(named) > 1:
            raise InputError(f"{p}: {len(named)} amplitude columns ({', '.join(named)}); keep one")
        if named:
            col = df[named[0]]
        elif df.shape[1] == 1:
            col = df.iloc[:, 0]
        else:
            raise InputError(f"{p}: {df.shape[1]} columns and none named 'amplitude' "
                             f"({', '.join(map(str, df.columns[:12]))}); pick one with "
                             "--section NAME (a montecarlo --out file: e.g. "
                             "driven.torque_meter)")
        unit = split_name_unit(str(col.name))[1]
        try:
            factor = 1.0 if unit is None else si_factor(unit, "torque")
        except UnitError as exc:
            raise InputError(f"{p}: column {col.name!r}: {exc}") from exc
        values = pd.to_numeric(col, errors="coerce").to_numpy(dtype=np.float64)
        bad = np.flatnonzero(~np.isfinite(values) & col.notna().to_numpy())
        if bad.size:  # a cell that is not a number is an error, never a silent NaN
            raise InputError(f"{p}: line {int(bad[0]) + 2}: {col.iloc[bad[0]]!r} is not a number")
        values = values * factor
    if values.ndim != 1 or not np.all(np.isfinite(values)):
        raise InputError(f"{p}: {what} must be finite numbers (found missing or non-finite values)")
    return values


def run(args: argparse.Namespace) -> int:
    if (args.measured is None) != (args.predicted is None):
        raise InputError("give both --measured and --predicted, or neither")
    if args.measured is not None:
        if args.recordings:
            raise InputError("--measured/--predicted validate two lists; do not give recordings too")
        # options of the recording chain have nothing to act on here: said, not ignored
        unused = [flag for flag, given in (
            ("--params", args.params is not None),
            ("--n-mc", args.n_mc is not None),
            ("--m-in", args.m_in is not None),
            ("--paper-section", args.paper_section is not None),
            ("--definition", args.definition is not None), ("--uncertain", bool(args.uncertain)),
            ("--keep-flagged", args.keep_flagged),
            ("the reading options", bool(reading_options(args)))) if given]
        if unused:
            raise InputError(f"{', '.join(unused)} act on recordings and the model, which "
                             "--measured/--predicted do not use; drop them")
        from toolkit.validation import validate

        # --section picks the predicted file's column (a montecarlo --out file has one per
        # model section); the measured list is one column of amplitudes
        res = validate(read_values(args.measured, "measured amplitudes"),
                       read_values(args.predicted, "predicted amplitudes", args.section),
                       criteria=args.criteria, seed=args.seed,
                       label=f"{args.measured} vs {args.predicted}")
        if args.json:
            print_json(res.to_dict())
        else:
            print(res.summary())
        return 0
    report = build(args, figures=False)
    r = report.results
    if args.json:
        print_json(r)
        return 0
    from toolkit.criteria import unresolved_text

    if r["data"]["simulated"]:
        print("SIMULATED DATA: the trials are simulated, not measurements")
    print(f"VERDICT: {r['verdict']} ({r['verdict_basis']})")
    print(f"paper's comparison (rotor band vs torque meter): {r['paper_comparison_verdict']}")
    print_torque_source(r)
    for c in (r["paper"]["maximum"], r["paper"]["minimum"]):
        state = (f"reproduces ({c['reading']})" if c["reproduces"] else "does NOT reproduce")
        print(f"  paper {c['key']}: printed {c['printed']}%, recomputed "
              f"{c['deviation']['relative_to_theory']:+.2f}% of theory / "
              f"{c['deviation']['relative_to_measured']:+.2f}% of measurement: {state}")
    for c in r["conditions"]:
        if "like_with_like" not in c:
            print(f"M_in = {c['m_in']:g} N·m: {c['n']} trial(s), {c['skipped']}")
            continue
        v = c["like_with_like"]
        print(f"\n{v['label']}: {v['verdict']}")
        os_ = v["order_statistics"]
        for k in ("maximum", "minimum"):
            e = os_[k]
            print(f"  {k} of {os_['n']}: measured {e['observed']:.4g}, expected {e['expected']:.4g}, "
                  f"95% [{e['interval'][0]:.4g}, {e['interval'][1]:.4g}], two-sided p "
                  f"{e['p_two_sided']:.3g}")
        a = v["area"]
        print(f"  area metric {a['d']:.4g} N·m (perfect model 95th pct {a['reference_q95']:.4g}, "
              f"p {a['p_value']:.3g}); modified d+ {v['modified_area']['d_plus']:.4g}, "
              f"d- {v['modified_area']['d_minus']:.4g}")
        w = v["vv20"]
        print(f"  V&V 20: E = {w['E']:.4g} N·m, u_val = {w['u_val']:.4g}, model error in "
              f"[{w['interval'][0]:.4g}, {w['interval'][1]:.4g}] N·m")
        t = v["tests"]
        print(f"  KS p {t['ks']['p_value']:.3g}, CvM p {t['cvm']['p_value']:.3g}, AD p "
              f"{t['ad']['p_value']:.3g}; inside band {v['band_fraction']['inside']}/"
              f"{v['band_fraction']['n']}")
        if v["criteria"].get("undecidable"):
            print("    no required criterion of the file applies to this comparison, so nothing "
                  "can decide it")
        for o in v["criteria"]["outcomes"]:
            why = f": {unresolved_text(o)}" if o["unresolved"] else ""
            print(f"    [{o['state']}] {o['id']}{'' if o['required'] else ' (advisory)'}{why}")
    if r["recordings_without_events"]:
        print(f"no engagement detected in: {', '.join(r['recordings_without_events'])}")
    print_left_out(r)
    print_unresolved(r)
    return 0
