"""``clutchbench montecarlo [--params FILE] --n N [--seed S] [--out samples.parquet]``: samples.

Monte Carlo of the engagement: the ratchet-pawl angle at contact φ_r is uniform on
[0, 2π/(b·z_p)] (Eq. (18)), so ω_r² is uniform; ``--uncertain NAME=DIST:SPREAD``, once per
parameter, adds stated spreads of other parameters (e.g. ``c=normal:10%``, ``f_h=uniform:0.2``,
``zeta=lognormal:0.3``, ``f_p=normal:0.02abs``). Prints a summary of every section's amplitude; ``--out`` writes one
row per trial (Parquet or CSV by extension; never over an existing file without ``--force``).
A progress bar shows on a terminal.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from toolkit import engagement
from toolkit.cli.arguments import seed
from toolkit.cli.output import check_output_file, format_value, print_json, print_table
from toolkit.cli.simulate import (add_bench_arguments, bench_from_args, check_m_in, naming_m_t,
                                  write_atomic)
from toolkit.errors import InputError

FORMATS = {".parquet": "parquet", ".pq": "parquet", ".csv": "csv"}


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "montecarlo", help="amplitude samples over the random ratchet-pawl position (Eq. (18))",
        description=__doc__.split("\n\n", 1)[1])
    add_bench_arguments(p)
    p.add_argument("--n", type=int, required=True, metavar="N", help="number of trials")
    p.add_argument("--seed", type=seed, default=0, metavar="S", help="random seed (default 0)")
    p.add_argument("--m-in", type=float, metavar="N·m",
                   help="engaging machine torque (default: the parameter set's, 6)")
    # extend: repeated once per spread as `report` takes it (a repeat replaced the earlier
    # ones under nargs="+" alone), several after one flag still accepted
    p.add_argument("--uncertain", action="extend", nargs="+", default=[],
                   metavar="NAME=DIST:SPREAD",
                   help="a parameter spread, repeatable (--uncertain c=normal:10%% --uncertain "
                        "f_h=uniform:0.2), DIST uniform|normal|lognormal, SPREAD relative "
                        "(0.1 or 10%%) or absolute SI with 'abs'; NAME a clutch parameter "
                        "(f_h, f_p, f_g, c, L_R, ...) or zeta (shaft damping ratio)")
    p.add_argument("--out", type=Path, metavar="samples.parquet",
                   help="write the samples (.parquet or .csv)")
    p.add_argument("--force", action="store_true", help="overwrite an existing --out file")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="machine-readable JSON summary")
    p.set_defaults(func=run)


def parse_uncertain(items: list[str]) -> dict:
    out = {}
    for item in items:
        name, sep, spec = item.partition("=")
        if not sep or not name.strip():
            raise InputError(f"--uncertain {item!r}: write NAME=DIST:SPREAD, e.g. c=normal:10%")
        if name.strip() in out:
            raise InputError(f"--uncertain: {name.strip()!r} given twice")
        try:
            out[name.strip()] = engagement.parse_uncertainty(spec)
        except InputError as exc:
            # "spread must be a finite number >= 0, got -0.1" did not say which option
            if repr(spec) in str(exc):
                raise
            raise InputError(f"--uncertain {item!r}: {exc}") from None
    return out


def run(args: argparse.Namespace) -> int:
    bp = bench_from_args(args)
    if args.n < 1:
        raise InputError(f"--n {args.n}: give at least 1 trial")
    m_in = bp.m_in if args.m_in is None else check_m_in(args.m_in)
    unc = parse_uncertain(args.uncertain)
    fmt = None
    if args.out is not None:
        fmt = FORMATS.get(args.out.suffix.lower())
        if fmt is None:
            raise InputError(f"--out {args.out}: write .parquet or .csv")
        check_output_file(args.out, args.force)  # before any work
    with naming_m_t(args.m_t, bp.to_dict()["path"]):
        mc = engagement.montecarlo(bp, n=args.n, seed=args.seed, m_in=m_in, m_t=args.m_t,
                                   uncertain=unc, dt=args.dt, definition=args.definition,
                                   progress=False if args.no_progress else None)
    if args.out is not None:
        frame = mc.to_frame()
        if fmt == "parquet":
            write_atomic(args.out, lambda p: frame.to_parquet(p, index=False), args.force)
        else:
            write_atomic(args.out, lambda p: frame.to_csv(p, index=False, float_format="%.17g"),
                         args.force)
    info = bp.to_dict()
    summary = mc.to_dict()
    if args.json:
        print_json({"params": info["path"], "sha256": info["sha256"], **summary,
                    "compare": dict(bp.compare), "out": str(args.out) if args.out else None})
        return 0
    spreads = ", ".join(f"{k} {u.dist} {u.spread:g}{'' if u.relative else ' abs'}"
                        for k, u in mc.uncertain.items()) or "none"
    print(f"Monte Carlo of {info['path']}: {mc.n} trials, seed {mc.seed}, M_in {mc.m_in:g} N·m, "
          f"φ_r uniform on [0, {format_value(mc.phi_r_max, 6)}] rad (ω_rmax "
          f"{format_value(mc.omega_r_max, 6)} rad/s), uncertain: {spreads}")
    role = {v: k for k, v in bp.compare.items()}
    rows = []
    for name in ("spline_peak", *mc.sections):
        s = summary["summary"][name]
        rows.append([name, s["mean"], s["std"], s["min"], s["q05"], s["median"], s["q95"],
                     s["max"], role.get(name, "")])
    print_table(rows, ["amplitude N·m", "mean", "std", "min", "5%", "median", "95%", "max",
                       "compared as"])
    if args.out is not None:
        print(f"samples written to {args.out}")
    return 0
