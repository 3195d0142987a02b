"""``clutchbench convert IN OUT [--force]``: CSV <-> MCAP, by the extension of OUT.

IN is read with ``ingest.read`` (any format, recognised from its content). OUT ending in
``.mcap`` is written in clutchbench's batched schema (``ingest.write_mcap``: zstd, exact round
trip, the Recording's metadata kept); ``.csv`` / ``.txt`` / ``.tsv`` with ``ingest.write_csv``
(``--dialect``; a ``.tsv`` is tab-separated unless another dialect is asked for). An existing OUT is never replaced without ``--force``, and OUT is written to a
temporary file in the same directory and renamed (``ingest.atomic.replace_atomically``, with
the mode ``open()`` would give), so a failure never leaves half a file.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ingest.atomic import replace_atomically
from ingest.csv import write_csv
from ingest.csv_writer import DIALECTS as CSV_DIALECTS
from ingest.formats import read
from ingest.mcap import write_mcap
from ingest.mcap_file import DEFAULT_ZSTD_LEVEL
from toolkit.cli.arguments import add_reading_arguments, add_topic_options, intermix, reading_options
from toolkit.cli.output import refuse_overwrite
from toolkit.errors import InputError

WRITERS = {".mcap": "mcap", ".csv": "csv", ".txt": "csv", ".tsv": "csv"}


def register(subparsers) -> None:
    p = subparsers.add_parser("convert", help="convert a recording between CSV and MCAP",
                              description=__doc__.split("\n\n")[0].split(": ", 1)[1])
    p.add_argument("input", metavar="IN", help="recording to read (CSV, LVM, catman, MCAP)")
    p.add_argument("output", metavar="OUT", help="file to write: .mcap, or .csv / .txt / .tsv")
    p.add_argument("--force", action="store_true", help="overwrite OUT if it exists")
    add_reading_arguments(p)
    add_topic_options(p)
    intermix(p)
    p.add_argument("--start", type=float, help="window start, s on the recording's axis (MCAP)")
    p.add_argument("--end", type=float, help="window end (exclusive), s (MCAP)")
    p.add_argument("--dialect", default=None, choices=list(CSV_DIALECTS),
                   help="CSV dialect written (default: tab for a .tsv file, else plain)")
    p.add_argument("--zstd-level", type=int, default=None, metavar="LEVEL",
                   help=f"zstd level of the MCAP chunks written (default {DEFAULT_ZSTD_LEVEL}: "
                        "fast to read; 3 or more for smaller archives, docs/formats.md)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    src, out = Path(args.input), Path(args.output)
    kind = WRITERS.get(out.suffix.lower())
    if kind is None:
        raise InputError(f"{out}: cannot tell the output format from the extension "
                         f"{out.suffix or '(none)'!r}; use one of {sorted(WRITERS)}")
    if out.exists() and src.exists() and out.resolve() == src.resolve():
        raise InputError(f"{out}: output is the input file")
    if out.is_dir():  # refuse_overwrite would suggest --force, which cannot help
        raise InputError(f"{out} is a folder; OUT is the name of the file to write")
    refuse_overwrite(out, args.force)
    # the output options before any reading (a large IN takes a while); one for the other
    # output kind is an error, not ignored
    if kind == "mcap" and args.dialect is not None:
        raise InputError(f"--dialect applies to CSV output; {out} is written as MCAP")
    if kind == "csv" and args.zstd_level is not None:
        raise InputError(f"--zstd-level applies to MCAP output; {out} is written as CSV")
    level = DEFAULT_ZSTD_LEVEL if args.zstd_level is None else args.zstd_level
    if not -100 <= level <= 22:
        raise InputError(f"--zstd-level {level}: zstd levels run from negative (fast, e.g. -1) "
                         "to 22 (smallest)")
    rec = read(src, **reading_options(args), start=args.start, end=args.end)
    if kind == "mcap":
        replace_atomically(out, lambda tmp: write_mcap(rec, tmp, force=True, zstd_level=level))
    else:
        dialect = args.dialect or ("tab" if out.suffix.lower() == ".tsv" else "plain")
        replace_atomically(out, lambda tmp: write_csv(rec, tmp, dialect=dialect, force=True))
    print(f"{src} ({rec.meta['format']}, {len(rec.data)} samples, "
          f"{len(rec.data.columns)} channels) -> {out} ({kind})")
    return 0
