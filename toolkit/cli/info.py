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
from toolkit.cli.output import format_value, print_json, print_table


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "info", help="summarise bench recordings (format, channels, rate, duration, issues)",
        description=__doc__.split("\n\n")[0].split(": ", 1)[1])
    p.add_argument("files", nargs="+", metavar="FILE", help="CSV / LVM / catman / MCAP files")
    p.add_argument("--json", action="store_true", help="machine-readable JSON (a list)")
    p.add_argument("--sort", action="store_true",
                   help="reorder samples whose time goes backwards instead of failing")
    add_topic_options(p)
    intermix(p)
    p.set_defaults(func=run)


class _Intermixed(argparse.ArgumentParser):
    """A subcommand parser that lets positionals follow options (``info a.mcap --topic /t
    b.mcap``): argparse's intermixed parsing, used for this parser's own arguments."""

    _inner = False

    def parse_known_args(self, args=None, namespace=None):
        if self._inner:  # parse_known_intermixed_args calls back into this method
            return super().parse_known_args(args, namespace)
        self._inner = True
        try:
            return self.parse_known_intermixed_args(args, namespace)
        finally:
            self._inner = False


def intermix(p: argparse.ArgumentParser) -> None:
    """Make subcommand parser ``p`` accept positionals after its options."""
    p.__class__ = _Intermixed


def _one(value: str) -> list[str]:
    return [value]


def _comma_list(value: str) -> list[str]:
    return [v.strip() for v in value.split(",") if v.strip()]


def add_topic_options(p: argparse.ArgumentParser) -> None:
    """``--topic TOPIC`` (repeatable, taken verbatim) and ``--topics A,B`` (one comma-separated
    argument), both into ``args.topics``. Each takes exactly one argument, so a FILE written
    after them is never read as a topic (``nargs="+"`` did that)."""
    p.add_argument("--topic", dest="topics", action="extend", type=_one, metavar="TOPIC",
                   help="an MCAP topic to read (repeat for several)")
    p.add_argument("--topics", dest="topics", action="extend", type=_comma_list,
                   metavar="A,B", help="MCAP topics to read, comma-separated")


def run(args: argparse.Namespace) -> int:
    summaries, failed = [], 0
    for name in args.files:
        try:
            rec = read(name, sort=args.sort or None, topics=args.topics)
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
    print(f"  samples {s['samples']}, duration {format_value(s['duration_s'], 7)} s, "
          f"rate {format_value(s['nominal_rate_hz'])} Hz stated / "
          f"{format_value(s['measured_rate_hz'], 6)} Hz measured, "
          f"start {s['start_time'] or '-'}", file=out)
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
