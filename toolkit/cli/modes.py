"""``clutchbench modes --params FILE --side driven``: natural frequencies and mode shapes.

Free-free by default (the paper's Eq. 16-17 have no ground); ``--fixed`` holds DOFs or disks at
zero. Prints frequencies, modal damping ratios and 10 % decay times; ``--json`` adds the mode
shapes (mass-normalised and scaled to a largest component of 1) in referred coordinates.
"""

from __future__ import annotations

import argparse

import numpy as np

from toolkit.cli.output import print_json, print_table
from toolkit.cli.shafting import add_line_arguments, line_from_args
from toolkit.errors import InputError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "modes", help="natural frequencies and mode shapes of a shaft line",
        description=__doc__.split("\n\n")[0].split(": ", 1)[1])
    add_line_arguments(p)
    p.add_argument("--fixed", action="append", default=[], metavar="NAME",
                   help="DOF or disk held fixed (repeatable)")
    p.add_argument("--json", action="store_true", help="machine-readable JSON with mode shapes")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    path, line = line_from_args(args)
    try:
        m = line.modes(fixed=args.fixed)
    except InputError as exc:
        raise InputError(f"{path}: --fixed {' '.join(args.fixed)}: {exc}") from None
    decay = m.decay_time(0.1) if m.damping_ratio is not None else np.full(m.omega.shape, np.nan)
    if args.json:
        print_json({"params": str(path), "sha256": line.source.get("sha256"), "side": args.side,
                    "damping": line.damping.model, "reference_shaft": line.reference_shaft,
                    "modes": m.to_dict(), "decay_time_10pct_s": decay})
        return 0
    print(f"{args.side} side of {path}, referred to {line.reference_shaft}; damping "
          f"{line.damping.model}; fixed: {', '.join(m.fixed) or 'none (free-free)'}")
    zeta = m.damping_ratio if m.damping_ratio is not None else np.full(m.omega.shape, np.nan)
    print_table([[i, f, z, d] for i, (f, z, d) in enumerate(zip(m.frequencies_hz, zeta, decay))],
                ["mode", "frequency Hz", "damping ratio", "10% decay s"])
    print()
    scale = np.max(np.abs(m.shapes), axis=0)
    shapes = m.shapes / np.where(scale == 0, 1, scale)
    print_table([[name, *shapes[j]] for j, name in enumerate(m.dof_names)],
                ["DOF", *[f"mode {i}" for i in range(m.omega.size)]], digits=3)
    return 0
