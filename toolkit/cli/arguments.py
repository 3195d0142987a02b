"""Arguments the subcommands share: argument types (a bad value is argparse's one usage error,
exit 2, never a traceback from deep inside the run) and the options of reading a recording."""

from __future__ import annotations

import argparse
import difflib
import math

from toolkit.errors import InputError


def seed(text: str) -> int:
    """A random seed: a non-negative integer (numpy's ``SeedSequence`` takes no other)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value}: a seed is a non-negative integer")
    return value


class SubcommandParser(argparse.ArgumentParser):
    """A subcommand's parser: an argument it does not know is its own usage error (its usage,
    exit 2, the option named with its near miss). argparse hands unknown arguments of a
    subcommand back to the top-level parser, whose error shows the top-level usage, which
    says nothing of the subcommand's options."""

    def parse_known_args(self, args=None, namespace=None):
        namespace, extras = self._parse_own(args, namespace)
        if extras:
            self.error(self._unknown_message(extras))
        return namespace, extras

    def _parse_own(self, args, namespace):
        return super().parse_known_args(args, namespace)

    def _unknown_message(self, extras: list[str]) -> str:
        options = [a for a in extras if a.startswith("-") and len(a) > 1
                   and not self._negative_number_matcher.match(a)]
        if not options:
            return "unrecognized arguments: " + " ".join(extras)
        names = [a.partition("=")[0] for a in options]
        # compared without the dashes, which every option shares ("--out" is no "--unit")
        known = {o.lstrip("-"): o for o in self._option_string_actions if o.startswith("--")}
        hints = []
        for name in names:
            close = difflib.get_close_matches(name.lstrip("-"), list(known), n=1)
            hints.append(f"{name} (did you mean {known[close[0]]}?)" if close else name)
        return ("unknown option " if len(names) == 1 else "unknown options ") + ", ".join(hints)


class _Intermixed(SubcommandParser):
    """A subcommand parser that lets positionals follow options (``info a.mcap --topic /t
    b.mcap``): argparse's intermixed parsing, used for this parser's own arguments."""

    _inner = False

    def _parse_own(self, args, namespace):
        if self._inner:  # parse_known_intermixed_args calls back into parse_known_args
            return argparse.ArgumentParser.parse_known_args(self, args, namespace)
        self._inner = True
        try:
            return self.parse_known_intermixed_args(args, namespace)
        finally:
            self._inner = False

    def parse_known_args(self, args=None, namespace=None):
        if self._inner:  # a pass of the intermixed parse: its extras are the other pass's
            return self._parse_own(args, namespace)
        return super().parse_known_args(args, namespace)


def intermix(p: argparse.ArgumentParser) -> None:
    """Make subcommand parser ``p`` accept positionals after its options."""
    p.__class__ = _Intermixed


def sample_rate(text: str) -> float:
    """A sample rate in Hz: a finite positive number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number (Hz)") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text}: a sample rate is a positive number of Hz")
    return value


def one(value: str) -> list[str]:
    """One argument as a list (for ``action="extend"``: taken verbatim, commas and all)."""
    return [value]


def comma_list(value: str) -> list[str]:
    """``"a, b"`` -> ``["a", "b"]`` (for ``action="extend"``)."""
    return [v.strip() for v in value.split(",") if v.strip()]


def pairs(items: list[str] | None, option: str, form: str,
          example: str) -> dict[str, str | None] | None:
    """``["torque=MD1 Torque", "speed_driven="]`` -> ``{"torque": "MD1 Torque", "speed_driven":
    None}`` (None: an empty right side); an item without ``=`` is an InputError naming
    ``option`` and the ``form`` it takes; one key given two different values is an InputError
    too (the later one silently replaced the earlier)."""
    if not items:
        return None
    out: dict[str, str | None] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise InputError(f"{option} {item!r}: expected {form}, e.g. {example}")
        key, value = key.strip(), value.strip() or None
        if key in out and out[key] != value:
            raise InputError(f"{option}: {key!r} given twice, as {out[key] or ''!r} and "
                             f"{value or ''!r}; give it once")
        out[key] = value
    return out


def add_reading_arguments(p: argparse.ArgumentParser) -> None:
    """The options of :func:`ingest.read` a user of the command line needs to read a file the
    reader cannot map alone: the channel mapping, units the file does not state, the SI
    assumption, sorting a backwards time axis, the zone of naive local timestamps, the sample
    rate and the time column where the file does not say. (The MCAP topics are
    :func:`add_topic_options`.)"""
    p.add_argument("--channel", dest="channels", action="extend", type=one,
                   metavar="CANONICAL=SOURCE", default=None,
                   help="explicit channel mapping, repeatable, e.g. --channel 'torque=MD1 "
                        "Torque' --channel speed_driven=n_out (SOURCE empty: do not map it)")
    p.add_argument("--channels", dest="channels", action="extend", type=comma_list,
                   metavar="C=S,C=S", help="the same, several comma-separated in one argument")
    p.add_argument("--unit", dest="units", action="extend", type=one, metavar="SOURCE=UNIT",
                   default=None,
                   help="the unit of a column the file gives none (or a wrong one) for, "
                        "repeatable, e.g. --unit 'Torque=N*m' --unit n_out=rpm")
    p.add_argument("--assume-si", action="store_true",
                   help="take channels that carry no unit as SI (N·m, rad/s) instead of failing")
    p.add_argument("--sort", action="store_true",
                   help="reorder samples whose time goes backwards instead of failing")
    p.add_argument("--timezone", metavar="ZONE",
                   help="IANA zone (e.g. Europe/Berlin) of a CSV's naive local timestamps")
    p.add_argument("--rate", type=sample_rate, metavar="HZ",
                   help="sample rate where the file states none (a CSV without a time column: "
                        "its time axis)")
    p.add_argument("--time-column", metavar="NAME",
                   help="the CSV's time column, where its name and unit do not say so")


def add_topic_options(p: argparse.ArgumentParser) -> None:
    """``--topic TOPIC`` (repeatable, taken verbatim) and ``--topics A,B`` (one comma-separated
    argument), both into ``args.topics``. Each takes exactly one argument, so a FILE written
    after them is never read as a topic (``nargs="+"`` did that)."""
    p.add_argument("--topic", dest="topics", action="extend", type=one, metavar="TOPIC",
                   help="an MCAP topic to read (repeat for several)")
    p.add_argument("--topics", dest="topics", action="extend", type=comma_list,
                   metavar="A,B", help="MCAP topics to read, comma-separated")


def reading_options(args: argparse.Namespace) -> dict:
    """The keyword arguments of :func:`ingest.read` that the options of
    :func:`add_reading_arguments` (and :func:`add_topic_options`, where added) ask for; only
    those given, so that a text file is never handed an MCAP-only option."""
    out: dict = {}
    channels = pairs(getattr(args, "channels", None), "--channel", "CANONICAL=SOURCE",
                     "torque='MD1 Torque'")
    if channels:
        out["channels"] = channels
    units = pairs(getattr(args, "units", None), "--unit", "SOURCE=UNIT", "'Torque=N*m'")
    if units:
        out["units"] = units
    if getattr(args, "assume_si", False):
        out["assume_si"] = True
    if getattr(args, "sort", False):
        out["sort"] = True
    if getattr(args, "timezone", None):
        out["timezone"] = args.timezone
    if getattr(args, "rate", None):
        out["rate"] = args.rate
    if getattr(args, "time_column", None):
        out["time_column"] = args.time_column
    if getattr(args, "topics", None):
        out["topics"] = args.topics
    return out


def recording_files(names: list[str]) -> list[str]:
    """The recordings named on the command line, a folder expanded as ``report`` and
    ``validate`` expand it (its manifest's runs, one file each, or its recording files, one
    per stem: :func:`toolkit.report_inputs.expand_recordings`); files as given, in order."""
    from pathlib import Path

    from toolkit.report_inputs import expand_recordings

    out: list[str] = []
    for name in names:
        if not name.strip():
            # Path("") is the current folder: `info "$FILE"` with FILE unset read all of it
            raise InputError("an empty FILE argument (an unset shell variable?); name a "
                             "recording or a folder ('.' for the current one)")
        if Path(name).is_dir():
            out.extend(str(p) for p in expand_recordings([name]))
        else:
            out.append(name)
    return out
