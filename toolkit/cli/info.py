"""``clutchbench info FILE... [--json]``: what a bench recording holds, or why it cannot be read.

For each file: the format recognised, samples, duration, stated and measured sample rate,
absolute start time, the channel map (canonical name <- source column and unit) and every data
issue found. A file that cannot be read prints its one-line error on stderr; the others are
still summarised, and the exit code is then 2.
"""

from __future__ import annotations

import argparse
import sys

from ingest.formats import read
from toolkit.cli import BAD_INPUT, _one_line
from toolkit.cli.arguments import (add_reading_arguments, add_topic_options, intermix,
                                   reading_options, recording_files)
from toolkit.cli.output import format_value, print_json, print_table


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "info", help="summarise bench recordings (format, channels, rate, duration, issues)",
        description=__doc__.split("\n\n")[0].split(": ", 1)[1])
    p.add_argument("files", nargs="+", metavar="FILE",
                   help="CSV / LVM / catman / MCAP files, or folders of them (read as report "
                        "reads a campaign folder)")
    p.add_argument("--json", action="store_true", help="machine-readable JSON (a list)")
    add_reading_arguments(p)
    add_topic_options(p)
    intermix(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    summaries, failed = [], 0
    reading = reading_options(args)
    for name in recording_files(args.files):
        try:
            rec = read(name, **reading)
        except BAD_INPUT as exc:
            failed += 1
            line = _one_line(exc)
            print(f"clutchbench info: error: {line}", file=sys.stderr)
            summaries.append({"source": name, "error": line})
            continue
        summary = rec.summary()
        summary["time_source"] = rec.meta.get("time_source")
        summaries.append(summary)
        if not args.json:
            _print_human(summary)
    if args.json:
        print_json(summaries)
    return 2 if failed else 0


def _print_human(s: dict) -> None:
    out = sys.stdout
    print(f"{s['source']}  ({s['format']}, sha256 {s['sha256'][:12]}...)", file=out)
    # a value the file does not give is said in words ("rate - Hz stated" read as a number)
    stated = "not stated" if s["nominal_rate_hz"] is None else \
        f"{format_value(s['nominal_rate_hz'])} Hz stated"
    measured = "none measured (one sample)" if s["measured_rate_hz"] is None else \
        f"{format_value(s['measured_rate_hz'], 6)} Hz measured"
    print(f"  samples {s['samples']}, duration {format_value(s['duration_s'], 7)} s, "
          f"rate {stated} / {measured}, start {s['start_time'] or 'not stated'}", file=out)
    if s.get("time_source"):
        print(f"  time from {s['time_source']}", file=out)
    rows = [(name, c.get("source"), c.get("unit"), c.get("si_unit"),
             "assumed SI" if c.get("assumed_unit") else c.get("note", ""))
            for name, c in s["channels"].items()]
    print_table(rows, ["channel", "source", "unit", "si unit", "note"], stream=out)
    if s["issues"]:
        rows = [(i["kind"], i.get("where") or _span(i), i["message"]) for i in s["issues"]]
        print_table(rows, ["issue", "where", "what"], stream=out)
    else:
        print("  no data issues found", file=out)
    print(file=out)


def _span(issue: dict) -> str:
    if issue.get("start") is None:
        return ""
    if issue.get("end") is None:
        return f"t = {issue['start']:.6g} s"
    return f"t = {issue['start']:.6g} .. {issue['end']:.6g} s"
