"""``clutchbench simulate [--params FILE] [--omega-r X | --omega-r-max]``: one engagement.

Solves the SSS-clutch meshing (Eq. (15)) from ratchet-pawl contact at relative speed ω_r, applies
the helical-spline torque to both shaft lines (Eq. (16)-(17)) and prints the impact (t1, t2,
spline peak) and every section's torque amplitude, the torque-meter and rotor sections by name.
``--traces OUT.csv`` writes the histories (time, T_s, every section; units in the header). The
bench parameter set defaults to the bundled data/params/bench.toml.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ingest.amplitude import DEFINITIONS
from ingest.atomic import replace_atomically
from toolkit import engagement
from toolkit.cli.output import check_output_file, format_value, print_json, print_table
from toolkit.errors import InputError
from toolkit.newmark import check_step


def add_bench_arguments(p: argparse.ArgumentParser) -> None:
    """--params / --m-t / --dt / --definition, shared with ``band`` and ``montecarlo``."""
    p.add_argument("--params", metavar="FILE",
                   help="bench parameter set (default: the bundled data/params/bench.toml)")
    p.add_argument("--m-t", type=float, metavar="N·m",
                   help="working machine torque (default: the parameter set's, 12)")
    p.add_argument("--dt", type=float, default=engagement.DEFAULT_DT, metavar="S",
                   help=f"Newmark time step of the shaft lines (default {engagement.DEFAULT_DT})")
    p.add_argument("--definition", choices=DEFINITIONS,
                   help="amplitude definition (default: the parameter set's, peak)")


def bench_from_args(args: argparse.Namespace) -> engagement.BenchParams:
    """The bench parameters of --params, with the common options checked."""
    if not (args.dt > 0 and args.dt < 0.01):
        raise InputError(f"--dt {args.dt}: give a time step in (0, 0.01) s")
    if args.m_t is not None and not 0 <= args.m_t < math.inf:
        raise InputError(f"--m-t {args.m_t}: the working torque must be a finite value >= 0 N·m")
    bp = engagement.load_bench_params(args.params)
    check_bench_step(bp, args.dt, "--dt")
    return bp


def check_bench_step(bp: engagement.BenchParams, dt: float, option: str,
                     default: float = engagement.DEFAULT_DT) -> None:
    """``option``'s time step resolves both shaft lines' highest modes (:func:`check_step`)."""
    check_step({"driving": bp.driving, "driven": bp.driven}, dt, f"{option} {dt:g}",
               f" (default {default:g} s)")


def check_m_in(value: float) -> float:
    if not 0 < value < math.inf:
        raise InputError(f"--m-in {value}: the engaging torque must be a finite value > 0 N·m "
                         "(without it the clutch does not mesh)")
    return float(value)


@contextmanager
def naming_m_t(option: float | None, params: str | None = None) -> Iterator[None]:
    """The model's refusal of a working torque ('m_t = 1e+12 N·m: why', toolkit.clutch) named
    as the user set it: ``--m-t`` when given (``option``, its value), else the parameter file
    ``params`` whose [conditions] m_t it is. The solver's overflow warnings on the way to the
    refusal are not printed: it checks its solution itself, and the error is one line."""
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            yield
    except InputError as exc:
        text = str(exc)
        if not text.startswith("m_t = "):
            raise
        if option is not None:  # (synth's trials vary it about the value given)
            raise InputError(f"--m-t {option:g}: {text.partition(': ')[2]}") from None
        raise InputError(f"{params}: [conditions] {text}") from None


def write_atomic(path: Path, write, force: bool) -> None:
    """Write via a temporary file in the same directory, then rename (never half a file)."""
    path = Path(path)
    check_output_file(path, force)
    replace_atomically(path, write)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "simulate", help="one engagement: clutch impact and every section's torque amplitude",
        description=__doc__.split("\n\n", 1)[1])
    add_bench_arguments(p)
    which = p.add_mutually_exclusive_group()
    which.add_argument("--omega-r", type=float, default=0.0, metavar="RAD/S",
                       help="relative speed at ratchet-pawl contact, 0 ... ω_rmax (default 0)")
    which.add_argument("--omega-r-max", action="store_true",
                       help="contact at the largest relative speed ω_rmax of Eq. (19)")
    p.add_argument("--m-in", type=float, metavar="N·m",
                   help="engaging machine torque (default: the parameter set's, 6)")
    p.add_argument("--traces", type=Path, metavar="OUT.csv",
                   help="write time, T_s and every section's torque to this CSV")
    p.add_argument("--force", action="store_true", help="overwrite an existing --traces file")
    p.add_argument("--json", action="store_true", help="machine-readable JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    bp = bench_from_args(args)
    m_in = bp.m_in if args.m_in is None else check_m_in(args.m_in)
    wmax = bp.omega_r_max(m_in)
    if args.traces is not None:
        if args.traces.suffix.lower() != ".csv":
            raise InputError(f"--traces {args.traces}: write a .csv file")
        check_output_file(args.traces, args.force)
    w = wmax if args.omega_r_max else float(args.omega_r)
    if not 0.0 <= w <= wmax * (1 + 1e-12):
        raise InputError(f"--omega-r {w}: outside [0, ω_rmax = {wmax:.6g} rad/s] (Eq. (19) for "
                         f"M_in = {m_in:g} N·m)")
    with naming_m_t(args.m_t, bp.to_dict()["path"]):
        res = engagement.simulate(bp, omega_r=min(w, wmax), m_in=m_in, m_t=args.m_t,
                                  dt=args.dt, definition=args.definition)
    if args.traces is not None:
        frame = res.to_frame()
        frame.columns = [f"{c} [s]" if c == "time" else f"{c} [N*m]" for c in frame.columns]
        write_atomic(args.traces, lambda p: frame.to_csv(p, index=False, float_format="%.9g"),
                     args.force)
    if args.json:
        print_json({"params": bp.to_dict()["path"], "sha256": bp.to_dict()["sha256"],
                    "omega_r_max": wmax, **res.to_dict(), "compare": dict(bp.compare),
                    "traces": str(args.traces) if args.traces else None})
        return 0
    mr = res.meshing
    print(f"engagement of {bp.to_dict()['path']}: ω_r = {format_value(res.omega_r, 6)} rad/s "
          f"(ω_rmax {format_value(wmax, 6)}), M_in {res.m_in:g} N·m, M_T {res.m_t:g} N·m, "
          f"dt {res.dt:g} s, amplitude '{res.definition}'")
    print(f"  spline peak T_s {format_value(res.spline_peak, 6)} N·m at "
          f"t = {format_value(mr.peak_time, 6)} s; dashpot onset t1 {format_value(res.t1, 6)} s, "
          f"meshing complete t2 {format_value(res.t2, 6)} s, relative speed left at t2 "
          f"{format_value(mr.omega_rel_lockup, 4)} rad/s")
    role = {v: k for k, v in bp.compare.items()}
    amps = res.amplitudes()
    rows = [[name, amps[name], float(res.sections[name].max()), float(res.sections[name].min()),
             role.get(name, "")] for name in res.sections]
    print_table(rows, ["section", "amplitude N·m", "max N·m", "min N·m", "compared as"])
    if args.traces is not None:
        print(f"traces written to {args.traces}")
    return 0
