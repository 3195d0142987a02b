"""``ingest.read``: one entry point; the format is recognised from the file's content.

Like ObsPy's ``read()``, a registry of ``(name, is_format, reader)`` entries is tried in order;
each ``is_format`` looks at the start of the open file and the file position is restored after
every check, so the checks cannot disturb one another. The extension is never trusted: an MCAP
file named ``.csv`` is read as MCAP, and binary junk named ``.csv`` is a clear
:class:`~ingest.recording.IngestError`, not a parse error deep inside the CSV reader.

=========  ===========================================================  ==========================
format     recognised by                                                reader
=========  ===========================================================  ==========================
mcap       the 8 magic bytes ``\\x89MCAP0\\r\\n``                          :func:`ingest.read_mcap`
lvm        text starting ``LabVIEW Measurement``                        :func:`ingest.read_csv`
catman     text starting ``catman`` (HBM catman ASCII export)           :func:`ingest.read_csv`
csv        text (UTF-8 or Latin-1, no NUL bytes, few control bytes)     :func:`ingest.read_csv`
=========  ===========================================================  ==========================
"""

from __future__ import annotations

import dataclasses
import functools
import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from ingest.csv import read_csv
from ingest.mcap import MCAP_MAGIC, read_mcap
from ingest.recording import IngestError, Recording, option_text

#: Bytes looked at to recognise a format.
SNIFF_BYTES = 65536
#: Options only the MCAP reader understands (others are shared or CSV-only).
MCAP_ONLY = frozenset({"topics", "start", "end", "axis", "validate_crcs", "reader"})
#: Options only the text reader understands: given for an MCAP file they were a TypeError
#: traceback from read_mcap (``clutchbench info x.mcap --timezone Europe/Berlin``).
TEXT_ONLY = frozenset({"timezone", "error_markers", "time_column", "time_unit", "encoding",
                       "delimiter", "decimal"})
#: Options that only matter for MCAP but are harmless elsewhere (a batch may mix formats): a
#: text file is read in well under a second per hour of log, so it shows no progress bar.
MCAP_HINTS = frozenset({"progress"})


@dataclasses.dataclass(frozen=True)
class Format:
    """One entry of the registry: a name, a content check and a reader."""

    name: str
    is_format: Callable[[IO[bytes]], bool]
    reader: Callable[..., Recording]
    description: str

    def check(self, fh: IO[bytes]) -> bool:
        """``is_format`` with the file position restored afterwards."""
        pos = fh.tell()
        try:
            return bool(self.is_format(fh))
        finally:
            fh.seek(pos)


def _is_mcap(fh: IO[bytes]) -> bool:
    return fh.read(len(MCAP_MAGIC)) == MCAP_MAGIC


def _text_head(fh: IO[bytes]) -> str | None:
    """The start of the file as text, or None if it is binary."""
    return _decode_head(fh.read(SNIFF_BYTES))


#: Control characters that do not occur in text: C0 except tab, LF, VT, FF, CR; DEL; C1
#: (not Latin-1 text either).
_CONTROL = re.compile("[\x00-\x08\x0e-\x1f\x7f-\x9f]")


@functools.lru_cache(maxsize=8)
def _decode_head(head: bytes) -> str | None:
    """Cached: the three text checks of one :func:`sniff` look at the same head."""
    if not head or b"\x00" in head:
        return None
    if head.startswith(b"\xef\xbb\xbf"):
        head = head[3:]
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError as exc:
        text = head[:exc.start].decode("utf-8") if exc.start >= len(head) - 4 else \
            head.decode("latin-1")
    control = len(_CONTROL.findall(text))
    return None if control > max(2, len(text) // 200) else text


def _is_lvm(fh: IO[bytes]) -> bool:
    text = _text_head(fh)
    return text is not None and text.lstrip().startswith("LabVIEW Measurement")


def _is_catman(fh: IO[bytes]) -> bool:
    text = _text_head(fh)
    return text is not None and text.lstrip().lower().startswith("catman")


def _is_text_table(fh: IO[bytes]) -> bool:
    return _text_head(fh) is not None  # the CSV reader names what is wrong with the text


def _is_json_document(fh: IO[bytes]) -> bool:
    """Whether a text file is one JSON object (a campaign's manifest.json, given with the
    recordings as in 'detect folder/*'): read as a table it said 'no data rows', which sent the
    user looking at its header. Only a text starting with '{' is parsed (a preamble may start
    with an INI-like '[section]'), and only up to 64 MiB."""
    text = _text_head(fh)
    if text is None or not text.lstrip().startswith("{"):
        return False
    fh.seek(0)
    data = fh.read(1 << 26)
    try:
        return isinstance(json.loads(data), dict)
    except ValueError:
        return False


#: The registry, tried in order (the most specific check first).
FORMATS: list[Format] = [
    Format("mcap", _is_mcap, read_mcap, "MCAP (JSON, ROS 2, protobuf, clutchbench.block/1)"),
    Format("lvm", _is_lvm, read_csv, "NI LabVIEW measurement file (LVM)"),
    Format("catman", _is_catman, read_csv, "HBM catman ASCII export"),
    Format("csv", _is_text_table, read_csv, "delimited text (CSV / TSV, with a preamble)"),
]


def sniff(path: str | Path) -> Format:
    """The registry entry whose content check accepts the file.

    Raises
    ------
    IngestError
        Empty file, or content no entry recognises (binary that is not MCAP).
    FileNotFoundError, IsADirectoryError
    """
    path = Path(path)
    with open(path, "rb") as fh:
        first = fh.read(16)
        if not first:
            raise IngestError(path, "empty file (0 bytes); expected a bench recording "
                              "(MCAP, CSV, LVM or catman ASCII)")
        fh.seek(0)
        for fmt in FORMATS:
            if fmt.check(fh):
                if fmt.name == "csv" and _is_json_document(fh):
                    raise IngestError(path, "a JSON document, not a bench recording (MCAP, "
                                      "CSV, LVM or catman ASCII); a campaign's manifest.json "
                                      "is read with its folder (give the folder)")
                return fmt
    if first.startswith((b"\xff\xfe", b"\xfe\xff")):
        # Excel's "Unicode Text" and some Windows DAQ exports: text, but not one the readers
        # read; saying "binary content" of it sent the user looking for the wrong problem
        raise IngestError(path, "UTF-16 text (a byte-order mark FF FE / FE FF: e.g. Excel's "
                          "'Unicode Text'); save it as UTF-8 or Latin-1 CSV")
    raise IngestError(path, f"not a bench recording: binary content (starts {first[:8]!r}) "
                      "that is neither MCAP (magic \\x89MCAP0\\r\\n) nor text (CSV, LVM, catman)")


def read(path: str | Path, *, format: str | None = None, **options: Any) -> Recording:
    """Read a bench recording of any supported format into a :class:`Recording`.

    Parameters
    ----------
    path : str or Path
    format : {"mcap", "csv", "lvm", "catman"}, optional
        Skip recognition and use this reader (default: recognise the content).
    **options
        Passed to the reader (:func:`ingest.read_mcap` or :func:`ingest.read_csv`): e.g.
        ``channels={"torque": "MD1 Torque"}``, ``sort=True``, ``units=...``, ``rate=...``;
        MCAP only: ``topics``, ``start``, ``end``, ``axis``, ``validate_crcs``, ``reader``
        (an error for a text file); ``progress`` (ignored for a text file); text only:
        ``timezone``, ``error_markers``, ``time_column``, ``time_unit``, ``encoding``,
        ``delimiter``, ``decimal`` (an error for an MCAP file).
        Options whose value is None are left out.

    Returns
    -------
    Recording
        ``meta["format"]`` names the format read.

    Raises
    ------
    IngestError
        Unknown content, or the reader's own error (naming the file and the place).
    """
    path = Path(path)
    if format is None:
        fmt = sniff(path)
    else:
        by_name = {f.name: f for f in FORMATS}
        if format not in by_name:
            raise IngestError(path, f"unknown format {format!r}, given with "
                              f"{option_text('format', format)}; the formats are "
                              f"{', '.join(map(repr, sorted(by_name)))}")
        fmt = by_name[format]
    options = {k: v for k, v in options.items() if v is not None}
    if fmt.reader is not read_mcap:
        options = {k: v for k, v in options.items() if k not in MCAP_HINTS}
        wrong = sorted(set(options) & MCAP_ONLY)
        if wrong:
            raise IngestError(path, f"{_options(wrong)} apply to MCAP files only; this file "
                              f"is {fmt.name}")
    else:
        wrong = sorted(set(options) & TEXT_ONLY)
        if wrong:
            raise IngestError(path, f"{_options(wrong)} apply to text files (CSV, LVM, "
                              f"catman) only; this file is {fmt.name}")
    return fmt.reader(path, **options)


def _options(keywords: list[str]) -> str:
    """'the option(s) time_column= (command line: --time-column), timezone= (...)'."""
    return "the option(s) " + ", ".join(option_text(k) for k in keywords)


__all__ = ["Format", "FORMATS", "MCAP_ONLY", "TEXT_ONLY", "read", "sniff"]
