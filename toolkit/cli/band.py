"""``clutchbench band [--params FILE] [--m-in N·m ...] [--n N]``: the theoretical band.

Sweeps the relative speed at ratchet-pawl contact ω_r over [0, ω_rmax] (Eq. (19)) and prints,
for every section (torque meter and rotors by name), the amplitude at ω_r = 0, at ω_rmax and its
range over the band (the paper's Fig. 8-9), for each engaging torque given. ``--json`` adds the
curves; ``--out band.csv`` writes them (one row per ω_r and engaging torque).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from toolkit import engagement
from toolkit.cli.output import check_output_file, format_value, print_json, print_table
from toolkit.cli.simulate import (add_bench_arguments, bench_from_args, check_m_in, naming_m_t,
                                  write_atomic)
from toolkit.errors import InputError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "band", help="amplitude of every section against ω_r over [0, ω_rmax] (Fig. 8-9)",
        description=__doc__.split("\n\n", 1)[1])
    add_bench_arguments(p)
    # extend: repeated (--m-in 6 --m-in 9) kept only the last under nargs="+" alone
    p.add_argument("--m-in", type=float, nargs="+", action="extend", metavar="N·m",
                   help="engaging machine torque(s), after one flag or repeated (default: the "
                        "parameter set's, 6)")
    p.add_argument("--n", type=int, default=200, metavar="N",
                   help="ω_r points, evenly spaced, both ends included (default 200)")
    p.add_argument("--out", type=Path, metavar="band.csv", help="write the curves to this CSV")
    p.add_argument("--force", action="store_true", help="overwrite an existing --out file")
    p.add_argument("--json", action="store_true", help="machine-readable JSON with the curves")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    bp = bench_from_args(args)
    if not 2 <= args.n <= 100_000:
        raise InputError(f"--n {args.n}: give 2 to 100000 points")
    levels = [bp.m_in] if not args.m_in else [check_m_in(v) for v in args.m_in]
    if args.out is not None:
        if args.out.suffix.lower() != ".csv":
            raise InputError(f"--out {args.out}: write a .csv file")
        check_output_file(args.out, args.force)  # before any work
    with naming_m_t(args.m_t, bp.to_dict()["path"]):
        bands = [engagement.band(bp, m_in=lv, n=args.n, m_t=args.m_t, dt=args.dt,
                                 definition=args.definition) for lv in levels]
    if args.out is not None:
        frame = pd.concat([b.to_frame().assign(m_in=b.m_in) for b in bands], ignore_index=True)
        write_atomic(args.out, lambda p: frame.to_csv(p, index=False, float_format="%.9g"),
                     args.force)
    info = bp.to_dict()
    if args.json:
        print_json({"params": info["path"], "sha256": info["sha256"], "n": args.n,
                    "dt": args.dt, "compare": dict(bp.compare),
                    "bands": [b.to_dict() for b in bands],
                    "out": str(args.out) if args.out else None})
        return 0
    role = {v: k for k, v in bp.compare.items()}
    for b in bands:
        print(f"band of {info['path']}: M_in {b.m_in:g} N·m, ω_r 0 ... "
              f"{format_value(b.omega_r_max, 6)} rad/s in {b.omega_r.size} points, amplitude "
              f"'{b.definition}'")
        print(f"  spline peak {format_value(float(b.spline_peak[0]), 6)} N·m at ω_r = 0, "
              f"{format_value(float(b.spline_peak[-1]), 6)} N·m at ω_rmax; meshing takes "
              f"{format_value(float(b.t2.min()), 4)} to {format_value(float(b.t2.max()), 4)} s")
        rows = []
        for name, v in b.amplitudes.items():
            lo, hi = b.range(name)
            rows.append([name, float(v[0]), float(v[-1]), lo, hi, role.get(name, "")])
        print_table(rows, ["section", "at 0 N·m", "at ω_rmax N·m", "min N·m", "max N·m",
                           "compared as"])
        print()
    if args.out is not None:
        print(f"curves written to {args.out}")
    return 0
