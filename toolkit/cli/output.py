"""Printing for the CLI: human tables by default, JSON with ``--json``.

The number and JSON formats are :mod:`toolkit.text_format`'s, the rules for output files
:mod:`toolkit.output_files`' (both shared with the report); re-exported here for the commands.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable, Sequence
from typing import Any

from toolkit.output_files import check_output_file, refuse_overwrite
from toolkit.text_format import dumps, format_value


def print_json(obj: Any, stream=None) -> None:
    print(dumps(obj), file=stream or sys.stdout)


def print_table(rows: Iterable[Sequence[Any]], header: Sequence[str], stream=None,
                digits: int = 4) -> None:
    """A plain aligned table (no colour, no box drawing: it must survive a log file)."""
    text_rows = [[format_value(v, digits) for v in row] for row in rows]
    widths = [len(h) for h in header]
    for row in text_rows:
        widths = [max(w, len(c)) for w, c in zip(widths, row)]
    out = stream or sys.stdout
    print("  ".join(h.ljust(w) for h, w in zip(header, widths)).rstrip(), file=out)
    print("  ".join("-" * w for w in widths), file=out)
    for row in text_rows:
        print("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip(), file=out)


__all__ = ["check_output_file", "dumps", "format_value", "print_json", "print_table",
           "refuse_overwrite"]
