"""Argument types the subcommands share: a bad value is argparse's one usage error (exit 2),
never a traceback from deep inside the run."""

from __future__ import annotations

import argparse


def seed(text: str) -> int:
    """A random seed: a non-negative integer (numpy's ``SeedSequence`` takes no other)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value}: a seed is a non-negative integer")
    return value
