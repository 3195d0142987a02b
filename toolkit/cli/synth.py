"""``clutchbench synth``: simulate a labelled bench campaign (SIMULATED example data).

Examples::

    clutchbench synth --out campaign --trials 20 --m-in 6 --seed 7 --format both
    clutchbench synth --out sweep --trials 4 --m-in 3 4.5 6 7.5 9 --engagements-per-file 2
    clutchbench synth --preset paper-20 --out data/bench/paper-20 --force   # bundled data
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from toolkit.cli.arguments import seed
from toolkit.cli.output import print_json, print_table
from toolkit.errors import InputError


def register(subparsers) -> None:
    from toolkit.synth import FORMATS, PRESETS

    p = subparsers.add_parser(
        "synth", help="simulate a labelled bench campaign (SIMULATED example data)",
        description="Simulate repeated rapid engagements on the paper's test bench, recorded "
        "through a simulated torque meter and 1 kHz DAQ, and write one recording per run plus "
        "manifest.json with the truth of every engagement. The data is SIMULATED; see "
        "docs/example-data.md for how and how it departs from the reference model.",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, help="campaign directory to write (default for --preset: "
                   "data/bench/<preset>)")
    p.add_argument("--preset", choices=sorted(PRESETS),
                   help="regenerate a bundled campaign with its own options and seed")
    p.add_argument("--trials", type=int, default=20, help="engagements per engaging torque "
                   "(default 20)")
    # extend: repeated (--m-in 4 --m-in 8) kept only the last under nargs="+" alone; no
    # default list, which extend would add to (6 is filled in by run)
    p.add_argument("--m-in", type=float, nargs="+", action="extend", metavar="N·m",
                   help="engaging-motor torque(s), N·m (default 6; several, after one flag or "
                   "repeated: a multi-torque campaign)")
    p.add_argument("--m-t", type=float, default=12.0, metavar="N·m",
                   help="working-motor torque, N·m (default 12)")
    p.add_argument("--seed", type=seed, default=20260612, help="campaign seed (default 20260612)")
    p.add_argument("--format", choices=FORMATS, default="csv",
                   help="recording format (default csv; CSV dialects rotate across files)")
    p.add_argument("--engagements-per-file", type=int, default=1, metavar="K",
                   help="engagements in one long recording (default 1)")
    p.add_argument("--params", type=Path, help="bench parameter file (default the bundled "
                   "data/params/bench.toml)")
    p.add_argument("--only", type=int, nargs="+", action="extend", metavar="RUN",
                   help="write only these run indices, after one flag or repeated (each "
                   "depends on its own seeds)")
    p.add_argument("--force", action="store_true", help="overwrite an existing campaign")
    p.add_argument("--json", action="store_true", help="print the manifest as JSON")
    p.set_defaults(func=run)


@contextmanager
def naming_only(only: list[int] | None) -> Iterator[None]:
    """simulate_campaign's refusal of a run index ('only=[99]: file indices run from 0 to 19')
    named as the option it came from."""
    try:
        yield
    except InputError as exc:
        text = str(exc)
        if only is None or not text.startswith("only="):
            raise
        raise InputError(f"--only {' '.join(map(str, only))}: {text.partition(': ')[2]}") \
            from None


def run(args) -> int:
    from toolkit.cli.simulate import check_m_in, naming_m_t
    from toolkit.synth import simulate_campaign, simulate_preset

    if args.m_in is None:
        args.m_in = [6.0]
    if args.preset:
        explicit = [flag for flag, value, default in (
            ("--trials", args.trials, 20), ("--m-in", args.m_in, [6.0]), ("--m-t", args.m_t, 12.0),
            ("--seed", args.seed, 20260612), ("--format", args.format, "csv"),
            ("--engagements-per-file", args.engagements_per_file, 1),
            ("--params", args.params, None)) if value != default]
        if explicit:
            raise InputError(f"--preset {args.preset} fixes its own options; drop "
                             f"{', '.join(explicit)}")
        with naming_only(args.only):
            campaign = simulate_preset(args.preset, args.out, force=args.force, only=args.only)
    else:
        if args.out is None:
            raise InputError("--out DIR is required (or --preset NAME)")
        # checked here, not by simulate_campaign, whose errors name its keywords
        # ('trials and engagements_per_file must be at least 1'), not the options
        for flag, count in (("--trials", args.trials),
                            ("--engagements-per-file", args.engagements_per_file)):
            if count < 1:
                raise InputError(f"{flag} {count}: give at least 1")
        for m_in in args.m_in:
            check_m_in(m_in)
        if not 0 < args.m_t < math.inf:
            raise InputError(f"--m-t {args.m_t}: the working torque must be a finite value > "
                             "0 N·m")
        with naming_m_t(args.m_t), naming_only(args.only):
            campaign = simulate_campaign(
                args.out, trials=args.trials, m_in=args.m_in, m_t=args.m_t, seed=args.seed,
                format=args.format, engagements_per_file=args.engagements_per_file,
                params=args.params, force=args.force, only=args.only)
    if args.json:
        print_json(campaign.manifest)
        return 0
    m = campaign.manifest
    print(f"SIMULATED campaign {m['campaign']!r} written to {campaign.path} "
          f"({len(m['files'])} recording(s), {len(m['engagements'])} engagement(s), "
          f"seed {m['seed']})")
    rows = [(e["file"], e["index_in_file"], e["m_in_set"], e["onset_time"], e["omega_r"],
             e["amplitudes"]["meter"]["peak"]) for e in m["engagements"]]
    print_table(rows, ["file", "event", "M_in N·m", "onset s", "omega_r rad/s",
                       "meter peak N·m"])
    print(f"labels: {campaign.manifest_path}")
    print(f"regenerate: {m['command']}")
    return 0
