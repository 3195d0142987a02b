"""``clutchbench shafting --params FILE --side driven --load LOAD.csv``: section torques of a side.

Applies a torque history at the clutch member of one side of the shaft line and prints the peak
torque of every section. LOAD.csv holds time and torque columns (any unit the CSV reader
understands, e.g. ``time [s],torque [N*m]``) on a uniform time step, which is the Newmark step.
The torque is the helical-spline torque T_s(t): by Eq. (16)-(17) the driving side receives +T_s
and the driven side -T_s (``--sign`` overrides).
"""

from __future__ import annotations

import argparse

import numpy as np

import ingest
from toolkit.cli.arguments import add_reading_arguments, reading_options
from toolkit.cli.output import print_json, print_table
from toolkit.errors import InputError
from toolkit.engagement import load_bench_params
from toolkit.newmark import check_step, newmark
from toolkit.params import load_params
from toolkit.resources import bundled
from toolkit.shafting import DAMPING_MODELS, Damping, load_shaft_line


def add_line_arguments(p: argparse.ArgumentParser) -> None:
    """--params / --side / --damping / --zeta, shared with ``clutchbench modes``."""
    p.add_argument("--params", metavar="FILE",
                   help="shaft-line parameter file (default: the bundled bench-<side>.toml)")
    p.add_argument("--side", choices=("driving", "driven"),
                   help="which side of the clutch (default: the one side the file holds; "
                        "driven for the bundled files)")
    p.add_argument("--damping", choices=DAMPING_MODELS,
                   help="override the file's damping model (docs/shafting.md)")
    p.add_argument("--zeta", type=float, help="damping ratio for --damping modal / rayleigh")


def line_from_args(args: argparse.Namespace):
    """(path, ShaftLine) from --params / --side / --damping / --zeta; sets ``args.side``."""
    bench = None
    if args.params is None:
        args.side = args.side or "driven"
        path = bundled("params", f"bench-{args.side}.toml")
    else:
        path = args.params
    ps = load_params(path)  # read once: which sides it holds, and the line itself
    if any(isinstance(ps.options.get(f"shafting.{s}"), str) for s in ("driving", "driven")):
        # a bench set names its two line files: its lines, with its damping override
        # (it said 'holds no side(s)')
        if args.side is None:
            raise InputError(f"{path}: a bench set holds the driving and the driven side; "
                             "choose one with --side driving|driven")
        bench = load_bench_params(ps)
    elif args.side is None:
        sides = [s for s in ("driving", "driven")
                 if ps.has_group(f"{s}.disks") or ps.has_group(f"shafting.{s}.disks")]
        if len(sides) != 1:
            raise InputError(f"{path}: holds {' and '.join(sides) or 'no'} side(s); "
                             "choose one with --side driving|driven")
        args.side = sides[0]
    damping = None
    if args.damping:
        try:
            damping = Damping(args.damping, zeta=args.zeta)
        except InputError as exc:
            given = "" if args.zeta is None else f" --zeta {args.zeta:g}"
            raise InputError(f"--damping {args.damping}{given}: {exc}") from None
    elif args.zeta is not None:
        raise InputError("--zeta needs --damping modal or rayleigh")
    if bench is not None:
        line = bench.driving if args.side == "driving" else bench.driven
        return path, line if damping is None else line.with_damping(damping)
    return path, load_shaft_line(ps, args.side, damping=damping)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "shafting", help="peak section torques of a shaft line under a clutch torque history",
        description=__doc__.split("\n\n")[0].split(": ", 1)[1])
    add_line_arguments(p)
    p.add_argument("--load", required=True, metavar="LOAD.csv",
                   help="time and torque at the clutch member, uniform time step")
    p.add_argument("--sign", type=float, choices=(1.0, -1.0),
                   help="multiply the load by this (default +1 driving, -1 driven: Eq. 16-17)")
    p.add_argument("--jump", type=float, action="append", metavar="TIME",
                   help="time (s) of a load discontinuity, e.g. the dashpot onset (repeatable)")
    p.add_argument("--json", action="store_true", help="machine-readable JSON")
    add_reading_arguments(p)
    p.set_defaults(func=run)


#: Largest distance of a load sample from its uniform grid, in steps: 1 % of a step moves the
#: load by far less than the Newmark step's own error, and a jittery clock (a bench logger's
#: +-10 % of a step) is still refused.
GRID_TOLERANCE = 0.01


def read_load(path, **options) -> tuple[np.ndarray, np.ndarray]:
    """Time (s) and torque (N·m) from a load file (``options`` as :func:`ingest.read` takes
    them): a CSV, or any recording ingest recognises by its content (an MCAP file handed to the
    CSV reader was a traceback); the time step must be uniform.

    Uniform means every sample within :data:`GRID_TOLERANCE` of a step of the straight line
    through the first and the last: a time column printed to a fixed number of decimals (3 kHz
    written in whole microseconds) is uniform, and its step is that line's, not the rounded
    difference of two printed times. The returned time is then that grid.
    """
    rec = ingest.read(path, **options)
    t, torque = np.asarray(rec.time, dtype=float), np.asarray(rec.torque, dtype=float)
    if t.size < 2:
        raise InputError(f"{path}: a load needs at least two samples")
    steps = np.diff(t)
    dt = float(np.median(steps))
    if not dt > 0:
        raise InputError(f"{path}: time does not increase")
    if np.abs(steps - dt).max() > 1e-6 * dt + 1e-12:  # not exactly uniform: rounded times?
        dt = float((t[-1] - t[0]) / (t.size - 1))
        t = t[0] + dt * np.arange(t.size)
        if np.abs(np.asarray(rec.time, dtype=float) - t).max() > GRID_TOLERANCE * dt:
            raise InputError(f"{path}: time step is not uniform (from {steps.min():.6g} to "
                             f"{steps.max():.6g} s); resample the load to a fixed step")
    if not np.all(np.isfinite(torque)):
        raise InputError(f"{path}: torque has missing values")
    return t, torque


def run(args: argparse.Namespace) -> int:
    path, line = line_from_args(args)
    t, torque = read_load(args.load, **reading_options(args))
    dt = float(t[1] - t[0])
    check_step({args.side: line}, dt, f"{args.load}: time step {dt:g} s",
               "; resample the load to a finer step")
    sign = args.sign if args.sign is not None else (1.0 if args.side == "driving" else -1.0)
    # a jump outside the load (a time in ms, a sign slip) would be skipped by jump_correct
    outside = [j for j in args.jump or [] if not t[0] <= j <= t[-1]]
    if outside:
        raise InputError(f"--jump {outside[0]:g}: not within the load's time span "
                         f"[{t[0]:g}, {t[-1]:g}] s of {args.load}")
    jumps = None if not args.jump else np.asarray(args.jump, dtype=float) - t[0]
    res = newmark(line, sign * torque, dt, jumps=jumps, outputs=("section_torque",))
    T = res.section_torque[0]
    rows = []
    for i, name in enumerate(line.sections):
        k = int(np.argmax(np.abs(T[:, i])))
        rows.append({"section": name, "peak": float(abs(T[k, i])), "time_of_peak": float(t[k]),
                     "max": float(res.section_max[0, i]), "min": float(res.section_min[0, i])})
    if args.json:
        print_json({"params": str(path), "sha256": line.source.get("sha256"), "side": args.side,
                    "load": str(args.load), "dt": dt, "steps": int(t.size), "sign": sign,
                    "damping": line.damping.model, "jumps": args.jump or [], "sections": rows})
    else:
        print(f"{args.side} side of {path}: {t.size} steps of {dt:g} s, load x {sign:+g}, "
              f"damping {line.damping.model}")
        print_table([[r["section"], r["peak"], r["time_of_peak"], r["max"], r["min"]] for r in rows],
                    ["section", "peak N·m", "at s", "max N·m", "min N·m"])
    return 0
