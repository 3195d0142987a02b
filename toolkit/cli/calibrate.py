"""``clutchbench calibrate [--params FILE] [--out FILE] [--force] [--json]``: fit the bench set.

Fits the clutch parameters the paper's numbers identify
(toolkit.bench_calibration.calibrate_bench): for every candidate ratchet tooth count z_p, the
dashpot coefficient c and onset L_R are fitted so that the helical-spline peaks 230.04 and 794.15
N·m are met exactly; the z_p with the least error on the shaft responses (59.31, 12.54, band
12.51-32.91 N·m, impact 0.15 s), meshing within 1 s, is kept. Prints every candidate and the
residuals of the chosen one; with --out, writes the parameter file with those values marked
``calibrated`` (comments and layout kept).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from toolkit.bench_calibration import (DRIVEN_ROTOR_READINGS, calibrate_bench, compare_readings,
                                       rewrite_params_text, with_readings)
from toolkit.calibrate import paper_targets, sensitivity
from toolkit.cli.arguments import comma_list
from toolkit.cli.output import check_output_file, print_json, print_table
from toolkit.cli.simulate import check_bench_step, naming_m_t, write_atomic
from toolkit.engagement import load_bench_params
from toolkit.errors import InputError

SPLINE_TARGET = ("helical-spline peaks 230.04 N*m at omega_r = 0 (Sec. 2.2, Fig. 5) and 794.15 "
                 "N*m at omega_rmax (Sec. 2.3, Fig. 8), M_in 6 / M_t 12 N*m, met exactly "
                 "(toolkit.bench_calibration.fit_spline_peaks)")
SHAPE_TARGET = ("shaft responses 59.31 / 12.54 N*m (Sec. 2.2), band 12.51-32.91 N*m (Sec. 2.3, "
                "3.2), impact ~0.15 s (Sec. 3.2): least-squares compromise over the scanned "
                "z_p, meshing within 1 s; residuals in docs/model.md")


#: Newmark steps of the scan (coarse: the candidates are ranked, 3 % amplitude error on the
#: driving side's stiff section) and of the final check of the chosen set (the model's own step).
SCAN_DT, VERIFY_DT = 5e-4, 1e-4
#: Candidate ratchet tooth counts scanned when --z-p is not given.
DEFAULT_Z_P = "1,2,4,8,16,24,32,40,48,56,64"


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "calibrate", help="fit the clutch parameters to the paper's reported numbers",
        description=__doc__.split("\n\n")[0].split(": ", 1)[1])
    p.add_argument("--params", metavar="FILE", help="bench parameter file (default bundled)")
    # extend: repeated (--z-p 8 --z-p 16) kept only the last under the default store action;
    # no default list, which extend would add to (run fills the defaults in)
    p.add_argument("--z-p", action="extend", type=comma_list, metavar="LIST",
                   help="candidate ratchet tooth counts, comma separated or repeated (default "
                        f"{DEFAULT_Z_P})")
    p.add_argument("--driven-rotor", action="extend", type=comma_list, metavar="LIST",
                   help="sections tried as the paper's driven-end rotor, comma separated or "
                        f"repeated (default {','.join(DRIVEN_ROTOR_READINGS)})")
    p.add_argument("--t2-max", type=float, default=1.0, metavar="S",
                   help="meshing must end before this, s (Sec. 2.2: 'less than 1 s')")
    p.add_argument("--dt", type=float, default=SCAN_DT, help="Newmark step of the scan, s")
    p.add_argument("--dt-verify", type=float, default=VERIFY_DT,
                   help="Newmark step of the final check, s")
    p.add_argument("--referral", choices=("i2", "i"),
                   help="calibrate under this referral instead of the file's (no --out)")
    p.add_argument("--j-in", choices=("chain", "member"),
                   help="calibrate under this J_in reading instead of the file's (no --out)")
    p.add_argument("--zeta", type=float, metavar="Z",
                   help="modal damping ratio of both lines instead of the file's (no --out)")
    p.add_argument("--sensitivity", action="store_true",
                   help="print the sensitivity / identifiability table of the set (no fit)")
    p.add_argument("--readings", action="store_true",
                   help="print what each alternative reading of the paper changes (no fit of "
                   "z_p; c and L_R refitted per reading unless --no-refit)")
    p.add_argument("--no-refit", action="store_true", help="with --readings: keep c and L_R")
    p.add_argument("--out", metavar="FILE", help="write the calibrated parameter file here")
    p.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    p.add_argument("--json", action="store_true", help="machine-readable JSON")
    p.set_defaults(func=run)


#: Parameters of the identifiability table (--sensitivity).
SENSITIVITY_PARAMS = ("clutch.c", "clutch.L_R", "clutch.z_p", "clutch.D_t", "clutch.beta",
                      "clutch.f_h", "clutch.f_p", "clutch.f_g", "clutch.m_s", "clutch.J_s",
                      "clutch.L_p", "clutch.L", "conditions.n0", "shafting.damping.zeta",
                      "clutch.J_in")


def _short(key: str) -> str:
    return key.split(".", 1)[1]


def _sensitivity(bp, args) -> int:
    res = sensitivity(bp, list(SENSITIVITY_PARAMS), paper_targets(bp), dt=args.dt_verify)
    tab = res.table()
    if args.json:
        print_json({**res.to_dict(), "table": tab.to_dict(orient="records")})
        return 0
    cols = ["parameter"] + [t for t in res.targets] + ["max_abs_S_after_refit", "identifiable"]
    print(f"d ln(target) / d ln(parameter), central differences of {100 * 0.01:g}%, "
          f"dt = {args.dt_verify:g} s; after refit = what is left once "
          f"{', '.join(res.refit)} are refitted; identifiable if >= {res.threshold:g}")
    print_table(tab[cols].itertuples(index=False),
                ["parameter"] + [_short(t) for t in res.targets] + ["after refit", "ident."],
                digits=3)
    print("singular values: " + ", ".join(f"{v:.3g}" for v in res.singular_values))
    return 0


def _readings(bp, args) -> int:
    tab = compare_readings(bp, refit=not args.no_refit, dt=args.dt)
    if args.json:
        print_json(tab.to_dict(orient="records"))
        return 0
    errs = [c for c in tab.columns if c.endswith(".error_percent")]
    print(f"error % against the paper; dt = {args.dt:g} s; "
          + ("c and L_R refitted to the spline peaks under each reading" if not args.no_refit
             else "c and L_R as in the file"))
    print_table(tab[["reading", "t2_zero"] + errs].itertuples(index=False),
                ["reading", "t2"] + [_short(e).replace(".error_percent", "") for e in errs],
                digits=4)
    return 0


def _line_files_from(ps, out: Path) -> dict[str, str]:
    """[shafting] driving / driven as they must read in ``out``: the shaft-line file names are
    relative to the bench file, so a set written into another folder would name files that are
    not there (it then failed to load)."""
    src, dst = Path(ps.path).resolve().parent, out.resolve().parent
    if src == dst:
        return {}
    moved = {}
    for side in ("driving", "driven"):
        name = Path(ps.option(f"shafting.{side}"))
        if not name.is_absolute():
            moved[f"shafting.{side}"] = Path(os.path.relpath(src / name, dst)).as_posix()
    return moved


def _command(args) -> str:
    parts = ["clutchbench calibrate"]
    if args.params:
        parts.append(f"--params {args.params}")
    parts.append(f"--z-p {','.join(args.z_p)} --driven-rotor {','.join(args.driven_rotor)} "
                 f"--t2-max {args.t2_max:g} --dt {args.dt:g} "
                 f"--dt-verify {args.dt_verify:g}")
    if args.out:
        parts.append(f"--out {args.out} --force")
    return " ".join(parts)


def run(args: argparse.Namespace) -> int:
    if args.z_p is None:
        args.z_p = comma_list(DEFAULT_Z_P)
    if args.driven_rotor is None:
        args.driven_rotor = list(DRIVEN_ROTOR_READINGS)
    given = ",".join(args.z_p)
    try:
        z_p = [float(v) for v in args.z_p]
    except ValueError as exc:
        raise InputError(f"--z-p {given!r}: not a comma-separated list of numbers") from exc
    if not z_p or any(v < 1 or v != int(v) for v in z_p):
        raise InputError(f"--z-p {given!r}: tooth counts must be whole numbers >= 1")
    if not args.t2_max > 0:
        raise InputError(f"--t2-max {args.t2_max}: the limit on the meshing time must be > 0 s")
    out = Path(args.out) if args.out else None
    overrides = {k: v for k, v in (("referral", args.referral), ("j_in", args.j_in),
                                   ("zeta", args.zeta)) if v is not None}
    if out is not None and (overrides or args.sensitivity or args.readings):
        raise InputError("--out writes the file's own readings: not with --referral, --j-in, "
                         "--zeta, --sensitivity or --readings")
    if out is not None:
        # before the fit, which takes minutes: a path it could not write to is known now
        check_output_file(out, args.force)
    bp = with_readings(load_bench_params(args.params), **overrides)
    check_bench_step(bp, args.dt, "--dt", SCAN_DT)
    check_bench_step(bp, args.dt_verify, "--dt-verify", VERIFY_DT)
    with naming_m_t(None, bp.to_dict()["path"]):  # the bench file's working torque
        return _calibrate(bp, args, z_p, out)


def _calibrate(bp, args: argparse.Namespace, z_p: list[float], out: Path | None) -> int:
    """The work of :func:`run`, its options checked."""
    if args.sensitivity:
        return _sensitivity(bp, args)
    if args.readings:
        return _readings(bp, args)
    tty = sys.stderr.isatty() and not args.json

    def progress(row):
        if tty:
            print(f"  z_p = {row['z_p']:g}: cost {row['cost']:.4g}", file=sys.stderr)

    sections = args.driven_rotor
    unknown = [v for v in sections if v not in bp.section_names]
    if not sections or unknown:
        raise InputError(f"--driven-rotor: unknown sections {unknown}; sections: "
                         f"{', '.join(bp.section_names)}")
    cal = calibrate_bench(bp, z_p, driven_rotor=sections, t2_max=args.t2_max, dt=args.dt, dt_verify=args.dt_verify,
                          progress=progress)
    if out is not None:
        ps = bp.params
        text = Path(ps.path).read_text(encoding="utf-8")
        v = cal.values()
        updates = {"clutch.c": (v["clutch.c"], SPLINE_TARGET),
                   "clutch.L_R": (v["clutch.L_R"], SPLINE_TARGET),
                   "clutch.z_p": (v["clutch.z_p"], SHAPE_TARGET),
                   "clutch.L": (v["clutch.L"], "moves with L_R (fitted to the spline peaks): "
                                "L = L_R + the assumed dashpot stroke, kept by the fit"),
                   "clutch.L_p": (v["clutch.L_p"], "moves with L_R (fitted to the spline "
                                  "peaks): L_p / L_R kept by the fit so the ratchet-pawl "
                                  "separates before the dashpot acts; not identifiable")}
        header = [f"reproduce with `{_command(args)}`",
                  f"chosen z_p = {cal.z_p:g}, driven rotor = "
                  f"{cal.best.compare['driven_rotor']}; residuals at dt = {cal.dt_verify:g} s: "
                  + ", ".join(f"{r.key.split('.', 1)[1]} {r.error_percent:+.2f}%"
                              for r in cal.verify.itertuples())]
        options = {"compare.driven_rotor": cal.best.compare["driven_rotor"]}
        options.update(_line_files_from(ps, out))
        new = rewrite_params_text(text, ps, updates, header, options)
        write_atomic(out, lambda p: Path(p).write_text(new, encoding="utf-8"), args.force)
    if args.json:
        d = cal.to_dict()
        d["command"] = _command(args)
        d["written"] = str(out) if out else None
        print_json(d)
        return 0
    cols = ["z_p", "driven_rotor", "c", "L_R", "t2_zero", "t2_max", "cost", "feasible"]
    errs = [c for c in cal.table.columns if c.endswith(".error_percent")]
    print_table(cal.table[cols + errs].itertuples(index=False),
                cols + [e.split(".")[1] + " %" for e in errs])
    print(f"\nchosen z_p = {cal.z_p:g} (b = {cal.best.clutch.b:g}), driven rotor = "
          f"{cal.best.compare['driven_rotor']}; recomputed at "
          f"dt = {cal.dt_verify:g} s:")
    print_table(cal.verify.itertuples(index=False), ["target", "paper", "model", "error %"])
    if out is not None:
        print(f"\nwrote {out}")
    return 0
