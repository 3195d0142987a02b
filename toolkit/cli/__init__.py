"""The ``clutchbench`` command.

Each subcommand lives in its own module of this package and exposes ``register(subparsers)``,
which adds its parser and sets ``func`` to a function ``(args) -> int``; the modules are found
by listing the package, so adding a subcommand is adding its module. Exit codes: 0 success,
2 bad usage or bad input (one line on stderr saying what is wrong), 1 internal failure.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys

from ingest.recording import IngestError
from ingest.units import UnitError
from toolkit import __version__
from toolkit.cli.arguments import SubcommandParser
from toolkit.errors import InputError

#: The order ``clutchbench --help`` lists subcommands in, from a recording to a verdict; a
#: subcommand module not named here is listed after these, alphabetically.
ORDER = ["report", "validate", "info", "detect", "convert", "simulate", "band", "montecarlo",
         "paper", "calibrate", "shafting", "modes", "synth"]


#: Modules of this package that serve the subcommands and are none themselves.
SHARED = ("output", "arguments")


def subcommands() -> list[str]:
    """Names of the subcommand modules of this package, in :data:`ORDER`."""
    found = [m.name for m in pkgutil.iter_modules(__path__)
             if not m.name.startswith("_") and m.name not in SHARED]
    rank = {name: i for i, name in enumerate(ORDER)}
    return sorted(found, key=lambda n: (rank.get(n, len(ORDER)), n))

#: Errors that mean "the input is bad": exit 2 with one line.
BAD_INPUT = (IngestError, InputError, UnitError, FileNotFoundError, FileExistsError,
             IsADirectoryError, NotADirectoryError, PermissionError)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="clutchbench",
        description="SSS-clutch rapid-engagement bench recordings -> a validated verdict on the "
        "engagement-impact model.",
    )
    parser.add_argument("--version", action="version", version=f"clutchbench {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=SubcommandParser)
    for name in subcommands():
        importlib.import_module(f"toolkit.cli.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on bad usage, 0 on --help
        return int(exc.code or 0)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except BAD_INPUT as exc:
        print(f"clutchbench {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("clutchbench: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (`clutchbench detect ... | head`): not an error of ours. Point
        # stdout at devnull so the interpreter's final flush does not raise again.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1


def _one_line(exc: BaseException) -> str:
    text = str(exc)
    if isinstance(exc, OSError) and exc.filename and exc.strerror:
        text = f"{exc.filename}: {exc.strerror}"
    return " ".join(text.split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
