"""``clutchbench detect FILE... [--definition D] [--json | --csv OUT]``: the engagements in bench
recordings, one row each, measured by a stated amplitude definition.

Every file is read (CSV / LVM / catman / MCAP, by content) and searched with
``ingest.detect_events``; the rows of all files form one table with the file and the event index
(``ingest.detect_campaign``). A file that cannot be read, or read but not searched (too short, no
numbers), prints its one-line error on stderr and the exit code is 2 (the other files are still
listed; ``--csv`` then writes nothing, since the table would be incomplete). ``--csv OUT`` never
replaces an existing OUT without ``--force``, nor one of the input files even with it. A file
with no engagement says so and adds no row (exit 0).
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import pandas as pd

from ingest.amplitude import DEFINITIONS
from ingest.atomic import replace_atomically
from ingest.events import COLUMN_UNITS, METHODS, detect_events, validate_options
from ingest.formats import read
from toolkit.cli import BAD_INPUT, _one_line
from toolkit.cli.arguments import (add_reading_arguments, add_topic_options, intermix,
                                   reading_options, recording_files)
from toolkit.cli.output import print_json, print_table, refuse_overwrite
from toolkit.errors import InputError

#: Columns of the human table: (column, header).
HUMAN = [("file", "file"), ("event", "#"), ("onset_time", "onset s"), ("sync_time", "sync s"),
         ("peak_time", "peak s"), ("pre_level", "pre N·m"), ("post_level", "post N·m"),
         ("amplitude", "amplitude N·m"), ("duration", "duration s"), ("snr_db", "SNR dB"),
         ("quality", "flags")]


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "detect", help="find the engagements in bench recordings and measure their amplitude",
        description=__doc__.split("\n\n")[0].split(": ", 1)[1])
    p.add_argument("files", nargs="+", metavar="FILE",
                   help="CSV / LVM / catman / MCAP files, or folders of them (read as report "
                        "reads a campaign folder)")
    p.add_argument("--definition", choices=DEFINITIONS, default="peak",
                   help="amplitude definition for the 'amplitude' column (docs/amplitude.md; "
                        "all three are always in --json / --csv); default peak")
    p.add_argument("--method", choices=METHODS, default="mad",
                   help="trigger: robust MAD threshold (default) or STA/LTA")
    p.add_argument("--lowpass", type=float, metavar="HZ",
                   help="zero-phase Butterworth low-pass before detection (recorded)")
    p.add_argument("--window", type=float, metavar="S",
                   help="measurement window from the onset, s (default 0.5)")
    p.add_argument("--sensor-range", type=float, metavar="N·m",
                   help="torque-meter range: samples at it are flagged 'clipped'")
    out = p.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="machine-readable JSON")
    out.add_argument("--csv", type=Path, metavar="OUT", help="write the table to a CSV file")
    p.add_argument("--force", action="store_true", help="overwrite an existing --csv OUT")
    add_reading_arguments(p)
    add_topic_options(p)
    intermix(p)  # files after options, as info and convert take them
    p.set_defaults(func=run)


#: detect_events' options this command sets, by the flag that sets them.
OPTION_FLAGS = {"lowpass": "--lowpass", "window": "--window", "sensor_range": "--sensor-range"}


def _options(args) -> dict:
    opts = {}
    for key in OPTION_FLAGS:
        value = getattr(args, key)
        if value is not None:
            opts[key] = value
    return opts


def _as_flags(message: str) -> str:
    """detect_events' error about one of its options with the option named as the command line
    spells it ('sensor_range must be ...' -> '--sensor-range must be ...'): the user gave a
    flag, and the API's name is not one (nor is its None, which no flag can give)."""
    key = re.match(r"\w+", message)
    if key and key.group() in OPTION_FLAGS:
        return OPTION_FLAGS[key.group()] + message[key.end():].replace(" (or None)", "")
    return message


def run(args: argparse.Namespace) -> int:
    if args.csv is not None:
        # never the events table over a recording, --force or not (as convert refuses OUT == IN)
        inputs = {Path(name).resolve() for name in args.files if Path(name).exists()}
        if args.csv.exists() and args.csv.resolve() in inputs:
            raise InputError(f"{args.csv} is one of the input recordings; choose another "
                             "--csv OUT")
        if args.csv.is_dir():  # (refuse_overwrite would suggest --force, which cannot help)
            raise InputError(f"{args.csv} is a folder; --csv takes the name of a file")
        refuse_overwrite(args.csv, args.force)  # before any work
    opts = _options(args)
    try:  # an option out of range is the same error for every file: said once, before reading
        validate_options(opts)
    except ValueError as exc:
        raise InputError(_as_flags(str(exc))) from None
    reading = reading_options(args)
    frames, errors, files = [], [], {}
    for name in recording_files(args.files):
        try:
            rec = read(name, **reading)
            df = detect_events(rec, definition=args.definition, method=args.method, **opts)
        except (*BAD_INPUT, ValueError) as exc:
            # unreadable, or read but not searchable (too short, no numbers, an option the
            # recording cannot take such as the cut-off): an error of this file, the others
            # are still searched
            line = _one_line(exc)
            if not isinstance(exc, BAD_INPUT):  # an option the file cannot take
                line = _as_flags(line)
                if name not in line:
                    line = f"{name}: {line}"
            errors.append({"file": name, "error": line})
            print(f"clutchbench detect: error: {line}", file=sys.stderr)
            continue
        files[name] = {"events": int(len(df)), "glitches": df.attrs["glitches"],
                       "noise_sigma": df.attrs["noise_sigma"],
                       "threshold": df.attrs["threshold"],
                       "warnings": list(df.attrs["warnings"])}
        for warning in df.attrs["warnings"]:  # e.g. a record too short to tell its noise by
            print(f"{name}: warning: {warning}", file=sys.stderr)
        if len(df) == 0:
            print(f"{name}: no engagement found", file=sys.stderr if args.json else sys.stdout)
        df = df.copy()
        df.insert(0, "file", name)
        frames.append(df)
    table = (pd.concat(frames, ignore_index=True) if frames
             else pd.DataFrame(columns=["file"] + list(COLUMN_UNITS)))
    if args.json:
        print_json({"definition": args.definition, "method": args.method, "options": opts,
                    "units": dict(COLUMN_UNITS), "files": files, "errors": errors,
                    "events": table.to_dict(orient="records")})
    elif args.csv is not None:
        if errors:
            print(f"clutchbench detect: {args.csv} not written: {len(errors)} file(s) could "
                  "not be read", file=sys.stderr)
        else:
            _write_csv(table, args.csv)
            print(f"{len(table)} engagement(s) from {len(files)} file(s) -> {args.csv}")
    elif files:  # with no file read the errors say it all ("no engagement found" would be false)
        _print_human(table, args)
    return 2 if errors else 0


def _print_human(table: pd.DataFrame, args) -> None:
    print(f"amplitude definition: {args.definition} (docs/amplitude.md); method: {args.method}")
    if len(table) == 0:
        print("no engagement found")
        return
    rows = [[row[c] for c, _ in HUMAN] for _, row in table.iterrows()]
    print_table(rows, [h for _, h in HUMAN])


def _write_csv(table: pd.DataFrame, out: Path) -> None:
    """Columns named with their units (``onset_time [s]``); written to a temporary file in the
    same folder and renamed, so a failure never leaves half a file."""
    units = dict(COLUMN_UNITS, file="")
    named = table.rename(columns={c: (f"{c} [{units[c]}]" if units.get(c) else c)
                                  for c in table.columns})
    # the project's one write-then-rename (its temporary file gets the umask's mode, as open()
    # would give the output; mkstemp's was private)
    replace_atomically(out, lambda tmp: named.to_csv(tmp, index=False, encoding="utf-8"),
                       suffix=".csv")
