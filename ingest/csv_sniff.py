"""Sniffing a CSV bench recording: from the first 64 KiB, the encoding, the exporter (plain,
NI LabVIEW ``.lvm``, HBM catman), the delimiter, the decimal mark, the preamble, the names and
units rows and the byte offset where the numbers start (docs/csv-dialects.md). Used by
:mod:`ingest.csv`.
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np

from ingest.csv_preamble import _ISO, _cells, _key_values, _quantity
from ingest.recording import IngestError
from ingest.units import UnitError, kind_of, parse_unit


#: Bytes read to sniff the dialect and the preamble.
SNIFF_BYTES = 64 * 1024
#: Strings DAQ software writes into numeric cells; read as NaN and reported as ``error_marker``.
ERROR_MARKERS = (
    "OverRange", "Overrange", "OVERRANGE", "overrange", "Over Range", "UnderRange", "Underrange",
    "UNDERRANGE", "underrange", "Overflow", "OVERFLOW", "overflow", "Error", "ERROR", "error",
    "Err", "ERR", "-inf", "inf", "+inf", "-Inf", "Inf", "+Inf", "-INF", "INF", "+INF",
    "-Infinity", "Infinity", "+Infinity", "NaN", "nan", "NAN", "-nan", "-NaN", "#N/A", "N/A",
    "n/a", "#NV", "NA", "1.#INF", "-1.#INF", "1.#IND", "-1.#IND", "1.#QNAN", "-1.#QNAN",
    "---", "***", "####", "Invalid", "INVALID", "invalid", "Unbekannt", "Fehler",
)
_DELIMITERS = ("\t", ";", ",", "|")
_DELIM_NAMES = {"\t": "tab", ";": "semicolon", ",": "comma", "|": "pipe"}
_NUM_DOT = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")
_NUM_COMMA = re.compile(r"^[+-]?(\d+,?\d*|,\d+)([eE][+-]?\d+)?$")
_HAS_DOT = re.compile(r"\d\.\d|^\.\d|\d\.$")
_HAS_COMMA = re.compile(r"\d,\d|^,\d|\d,$")
_DURATION = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)\s*(sec|secs|s|ms|min|hr|hrs)$")
_MARKER_SET = frozenset(ERROR_MARKERS)
_QUANTITY = re.compile(r"^[+-]?(\d+[.,]?\d*|[.,]\d+)([eE][+-]?\d+)?\s*[A-Za-zµ°%]")
_DATE_TIME = re.compile(r"^(\d{1,4}[./-]\d{1,2}[./-]\d{2,4})[ T]\d{1,2}:\d{2}")
_TIME_OF_DAY = re.compile(r"^\d{1,2}:\d{2}:\d{2}([.,]\d+)?$")


@dataclasses.dataclass
class _Layout:
    """What the sniffer found in the head of the file."""

    format: str = "csv"
    encoding: str = "utf-8"
    delimiter: str = ","
    decimal: str = "."
    header: dict = dataclasses.field(default_factory=dict)
    names: list = dataclasses.field(default_factory=list)
    units: list | None = None
    data_line: int = 0  # 0-based index of the first data line
    data_offset: int = 0  # byte offset of the first data line
    n_fields: int = 0
    lvm: dict = dataclasses.field(default_factory=dict)
    first_row: list = dataclasses.field(default_factory=list)


#: What a blank line may hold: Excel writes a blank row as ";;;" (the parse drops such rows).
_FILLER = " \t\r\";,|"
_FILLER_B = _FILLER.encode()


def _blank(line: str) -> bool:
    """A line of nothing but blanks, quotes and delimiters."""
    return not line.strip(_FILLER)


def _is_number(cell: str) -> bool:
    c = cell.strip().strip('"')
    return bool(_NUM_DOT.match(c) or _NUM_COMMA.match(c))


def _is_value(cell: str) -> bool:
    """A cell that belongs to a data row: a number, an ISO time or an error marker."""
    c = cell.strip().strip('"')
    return _is_number(c) or c in _MARKER_SET or bool(_ISO.match(c))


def _decode_head(head: bytes, encoding: str | None) -> tuple[str, str]:
    if encoding:
        return head.decode(encoding, errors="replace"), encoding
    if head.startswith(b"\xef\xbb\xbf"):
        return head[3:].decode("utf-8", errors="replace"), "utf-8"
    try:
        return head.decode("utf-8"), "utf-8"
    except UnicodeDecodeError as exc:
        if exc.start >= len(head) - 4:  # a character cut at the end of the sniffed block
            try:
                return head[:exc.start].decode("utf-8"), "utf-8"
            except UnicodeDecodeError:
                pass
        return head.decode("latin-1"), "latin-1"


def _is_units_row(cells: list[str]) -> bool:
    nonempty = [c.strip().strip('"') for c in cells if c.strip().strip('"')]
    if not nonempty:
        return False
    known = False
    for c in nonempty:
        if _is_number(c) or _QUANTITY.match(c):
            return False  # "1 kHz" (catman's rate row) is a quantity, not a unit
        try:
            parse_unit(c)
        except UnitError:
            return False
        bracketed = c[0] in "[(" and c[-1] in "])"
        known = known or bracketed or kind_of(c) in ("torque", "angular_speed", "time")
    return known


def _sniff(path, head: bytes, complete: bool, *, encoding, delimiter, decimal) -> _Layout:
    if not head.strip():
        raise IngestError(path, "file is empty")
    if b"\n" not in head and head.count(b"\r") > 1:
        raise IngestError(path, "lines end in CR only (classic Mac OS line ends); only LF "
                          "and CR LF line ends are read: convert the file")
    text, enc = _decode_head(head, encoding)
    bom = 3 if head.startswith(b"\xef\xbb\xbf") and not encoding else 0
    raw_lines = head[bom:].split(b"\n")
    if not complete:
        raw_lines = raw_lines[:-1]  # a line cut by the end of the sniffed block
    lines = [ln.decode(enc, errors="replace").rstrip("\r") for ln in raw_lines]
    offsets = np.concatenate(([0], np.cumsum([len(b) + 1 for b in raw_lines]))) + bom
    lay = _Layout(encoding=enc)
    first = next((ln for ln in lines if ln.strip()), "")
    if first.strip().startswith("LabVIEW Measurement"):
        _sniff_lvm(path, lines, lay, delimiter, decimal)
    else:
        if any("catman" in ln.lower() for ln in lines[:8]):
            lay.format = "catman"
        # a last line with no line end (complete head): perhaps a row cut by a crash
        unterminated = complete and bool(raw_lines) and bool(raw_lines[-1].strip(_FILLER_B))
        _sniff_table(path, lines, lay, delimiter, decimal, unterminated)
    lay.data_offset = int(offsets[lay.data_line])
    return lay


#: Lines after the data rows looked through for the last data row (a footer is short).
_FOOTER_LINES = 20


def _is_text(line: str, d: str) -> bool:
    """A line of text, no data row: its first cell neither a value nor number-like (``12.5x``
    is a bad cell of a data row, which the parse names)."""
    first = _cells(line, d)[0].strip().strip('"')
    return not _is_value(first) and not re.match(r"[+-]?[\d.,]", first)


def _sniff_table(path, lines, lay: _Layout, delimiter, decimal, unterminated=False) -> None:
    # the delimiter that gives the longest trailing run of data rows with a constant field count
    end = len(lines)
    while end and _blank(lines[end - 1]):
        end -= 1
    best = single = None
    for d in ([delimiter] if delimiter else _DELIMITERS):
        run, nf = 0, None
        i = end - 1
        # text lines after the data (a footer: 'End of data', a summary block), found by a data
        # row above them: the error of the layout if this delimiter is chosen (the run found
        # none and 'no data rows' was said of a file full of them)
        footer = None
        k = i
        while k > 0 and i - k < _FOOTER_LINES and (_blank(lines[k]) or _is_text(lines[k], d)):
            k -= 1
        if k < i and k > 0 and not _blank(lines[k - 1]) and \
                len(_cells(lines[k], d)) == len(_cells(lines[k - 1], d)) >= 2 and \
                _is_value(_cells(lines[k], d)[0]) and _is_value(_cells(lines[k - 1], d)[0]):
            footer = next(j for j in range(k + 1, i + 1) if not _blank(lines[j]))
            i = k
        # a data row with a field missing or extra (its first cell a value, the rows next to
        # it data): inside the table, the error of the layout if this delimiter is chosen (the
        # run stopped there and the rows above became a preamble: 'no time column')
        wrong = None
        if footer is None and unterminated and i > 0 and not _blank(lines[i - 1]) and \
                len(_cells(lines[i], d)) < len(_cells(lines[i - 1], d)):
            i -= 1  # a row cut short by the end of the file: not the table; the parse names it
        elif i > 1 and not any(_blank(lines[k]) for k in (i - 1, i - 2)):
            last, above, above2 = (_cells(lines[k], d) for k in (i, i - 1, i - 2))
            if len(last) != len(above) == len(above2) and \
                    all(_is_value(c[0]) for c in (last, above, above2)):
                wrong = (i, len(last))
                i -= 1
        while i >= 0:
            line = lines[i]
            if _blank(line):
                i -= 1
                continue
            cells = _cells(line, d)
            if nf is None:
                nf = len(cells)
            if len(cells) != nf:
                above = lines[i - 1] if i > 0 else ""
                up = _cells(above, d) if not _blank(above) else []
                # a data row (below the header or between data rows), or a line of text
                # between data rows ('# pause')
                if run and len(up) == nf and (_is_value(cells[0]) or _is_value(up[0])):
                    wrong = (i, len(cells))
                    run += 1
                    i -= 1
                    continue
                break
            if not _is_value(cells[0]):
                # a bad first cell between data rows is data (the parse names it), and a
                # number-like one in the last row ('12.5x'; the file was 'no data rows'); else
                # stop
                above = lines[i - 1] if i > 0 else ""
                up = _cells(above, d) if not _blank(above) else []
                if not ((run or not _is_text(line, d)) and len(up) == nf and _is_value(up[0])):
                    break
            run += 1
            i -= 1
        if nf and (nf >= 2 or delimiter) and run and (best is None or run > best[1]):
            best = (d, run, nf, i + 1, wrong, footer)
        elif nf == 1 and run and single is None:
            single = (d, run, nf, i + 1, None, None)
    if best is None and single is not None:
        # one column of values (a lone torque channel, the rate in the preamble): taken only
        # when no delimiter splits the rows, so "0,100" rows stay two columns, not 0.1 kN·m
        best = single
    if best is None:
        # no numbers: header only, or not a table at all
        for k, ln in enumerate(lines):
            for d in _DELIMITERS:
                first = _cells(ln, d)[0].strip().strip('"') if d in ln else ""
                if _DATE_TIME.match(first):
                    raise IngestError(
                        path, f"time cell {first!r} is a date and time in a form not read "
                        "(read: ISO 8601 as 2024-05-14T10:21:33.001, with Z or +01:00 if "
                        "zoned); export it so, or as relative seconds", where=f"line {k + 1}")
                if _TIME_OF_DAY.match(first):
                    # no date: the axis would be ambiguous at midnight and across DST
                    raise IngestError(
                        path, f"time cell {first!r} is a time of day without a date; export "
                        "date and time (ISO 8601, e.g. 2024-05-14T10:21:33.001) or relative "
                        "seconds", where=f"line {k + 1}")
                if _DURATION.match(first):
                    raise IngestError(
                        path, f"time cell {first!r} is duration text (MATLAB writetable of a "
                        "timetable writes row times so); write the times as numbers of seconds, "
                        "e.g. tt.Time = seconds(tt.Time) before writetable",
                        where=f"line {k + 1}")
        if any(not _blank(ln) for ln in lines):
            raise IngestError(path, "no data rows: the file has text but no rows of numbers "
                              "(a header only, or not a bench recording at all: notes, a "
                              "script, a table of other things)")
        raise IngestError(path, "file is empty (blank lines and delimiters only)"
                          if any(ln.strip() for ln in lines) else "file is empty")
    d, _, nf, start, wrong, footer = best
    if wrong is not None:
        line, count = wrong
        if _is_text(lines[line], d):
            raise IngestError(path, f"{lines[line].strip()!r} between the data rows is no data "
                              "row (a comment?); delete that line to read the file",
                              where=f"line {line + 1}")
        raise IngestError(path, f"{count} field{'s' if count != 1 else ''} where the header "
                          f"has {nf}", where=f"line {line + 1}")
    if footer is not None:
        raise IngestError(path, f"{lines[footer].strip()!r} follows the data rows but is no "
                          "data row (a footer?); delete the lines from here to the end to read "
                          "the rows above", where=f"line {footer + 1}")
    # the first data row: skip blank lines forward
    while _blank(lines[start]):
        start += 1
    # a bad first cell in an inner row was taken as data above; in the first rows keep it too
    lay.delimiter, lay.n_fields, lay.data_line = d, nf, start
    lay.first_row = _cells(lines[start], d)

    # data rows that all end in empty fields (a delimiter after the last value, "0,1,", as
    # DAQ loops writing "value," per column do): a header without them is that much shorter
    body = [row for row in (_cells(ln, d) for ln in lines[start:end] if not _blank(ln))
            if len(row) == nf]  # (a last row cut short is not the table's: the parse names it)
    empty_tail = 0
    while empty_tail < nf - 1 and all(not row[nf - 1 - empty_tail].strip().strip('"')
                                      for row in body):
        empty_tail += 1
    # the header block: contiguous non-blank rows with the same field count above the data
    block: list[int] = []
    j = start - 1
    while j >= 0 and not _blank(lines[j]) and len(_cells(lines[j], d)) >= nf - empty_tail and \
            len(block) < 12:
        block.insert(0, j)
        j -= 1
    unit_row = None
    for k in range(len(block) - 1, 0, -1):
        if _is_units_row(_cells(lines[block[k]], d)):
            unit_row = k
            break
    if unit_row is not None:
        names_row = unit_row - 1
    elif block:
        names_row = len(block) - 1
    else:
        names_row = None
    pre_end = block[names_row] if names_row is not None else start
    if names_row is not None:
        lay.names = [c.strip().strip('"') for c in _cells(lines[block[names_row]], d)]
        lay.names += [""] * (nf - len(lay.names))  # the empty trailing fields: no column
    else:
        lay.names = [f"column {k + 1}" for k in range(nf)]
    if unit_row is not None:
        lay.units = [c.strip().strip('"').strip("[]()").strip() or None
                     for c in _cells(lines[block[unit_row]], d)]
        extra = block[unit_row + 1:]
        if extra:
            lay.header["channel_rows"] = [[c.strip() for c in _cells(lines[r], d)]
                                          for r in extra]
    lay.header.update(_key_values(lines[:pre_end], d))
    lay.decimal = decimal or _sniff_decimal(path, lines, start, d)
    if lay.format == "catman" and "channel_rows" in lay.header:
        for row in lay.header["channel_rows"]:
            qs = [_quantity(c, "", lay.decimal) for c in row if c]
            hz = {round(float(q.to("Hz").magnitude), 9) for q in qs
                  if q is not None and q.check("[frequency]")}
            if len(hz) == 1 and len(qs) == len([c for c in row if c]):
                lay.header.setdefault("sample rate", f"{hz.pop()!r} Hz")


def _sniff_decimal(path, lines, start, d) -> str:
    if d == ",":
        return "."
    first_dot = first_comma = None
    for i, line in enumerate(lines[start:start + 2000], start=start):
        cells = _cells(line, d)
        for j, c in enumerate(cells):
            c = c.strip()
            if _ISO.match(c):
                continue
            if first_dot is None and _HAS_DOT.search(c):
                first_dot = (i, j, c)
            if first_comma is None and _HAS_COMMA.search(c):
                first_comma = (i, j, c)
        if first_dot and first_comma:
            break
    if first_dot and first_comma:
        if first_dot[:2] == first_comma[:2]:  # both marks in one cell: digit grouping
            i, j, c = first_dot
            raise IngestError(path, f"{c!r} has both '.' and ',' (a thousands separator?); "
                              "export the numbers without digit grouping",
                              where=f"line {i + 1}, column {j + 1}")
        early, later = sorted((first_dot, first_comma))
        raise IngestError(path, f"mixed decimal separators: {later[2]!r} where line "
                          f"{early[0] + 1} has {early[2]!r}", where=f"line {later[0] + 1}, "
                          f"column {later[1] + 1}")
    return "," if first_comma else "."


def _sniff_lvm(path, lines, lay: _Layout, delimiter, decimal) -> None:
    lay.format = "lvm"
    ends = [i for i, ln in enumerate(lines) if ln.strip().startswith("***End_of_Header***")]
    if len(ends) < 2:
        raise IngestError(path, "LabVIEW LVM file without its two ***End_of_Header*** blocks "
                          "in the first 64 KiB")
    sep = delimiter
    dec = decimal
    for ln in lines[:ends[0]]:
        key = re.split(r"[\t,]", ln.strip(), maxsplit=1)
        if key[0] == "Separator" and len(key) > 1 and not sep:
            sep = {"tab": "\t", "comma": ","}.get(key[1].strip(" \t,").lower())
        if key[0] == "Decimal_Separator" and len(key) > 1 and not dec:
            dec = key[1].strip(" \t") or "."
            dec = dec[0]
    sep = sep or "\t"
    lay.delimiter, lay.decimal = sep, dec or "."
    lay.header.update(_key_values(lines[1:ends[0]], sep))
    segment = _key_values(lines[ends[0] + 1:ends[1]], sep)
    lay.header["segment"] = segment
    lay.lvm = {"segment": segment, "x_columns": str(lay.header.get("X_Columns", "One"))}
    if lay.lvm["x_columns"].lower().startswith("multi"):
        raise IngestError(path, "LVM with one X column per channel (X_Columns Multi) is not "
                          "supported; export with X_Columns One or No")
    k = ends[1] + 1
    while k < len(lines) and not lines[k].strip():
        k += 1
    if k >= len(lines):
        raise IngestError(path, "no data rows after the LVM header (header only?)")
    names = [c.strip() for c in _cells(lines[k], sep)]
    k += 1
    while k < len(lines) and not lines[k].strip():
        k += 1
    if k >= len(lines):
        raise IngestError(path, "no data rows after the LVM column names (header only?)",
                          where=f"line {k}")
    first = _cells(lines[k], sep)
    nf = len(first)
    # LabVIEW's last column, "Comment", holds text on the rows that have a comment only: the
    # rows may have one field more or fewer than the first (ingest.csv_table reads them so)
    if names and names[-1] == "Comment":
        lay.lvm["comment_index"] = len(names) - 1
    while len(names) > nf and names[-1] in ("", "Comment"):
        names.pop()
    if len(names) < nf:
        names += [""] * (nf - len(names))
    lay.names, lay.n_fields, lay.data_line, lay.first_row = names, nf, k, first
    units = segment.get("Y_Unit_Label")
    if units:
        units = units if isinstance(units, list) else [units]
        has_x = names and names[0] == "X_Value"
        xu = segment.get("X_Dimension")
        xunit = "s" if has_x and str(xu[0] if isinstance(xu, list) else xu).lower() == "time" \
            else None
        lay.units = ([xunit] if has_x else []) + [u or None for u in units]
        lay.units += [None] * (nf - len(lay.units))
    if not decimal and lay.decimal == ".":
        _sniff_decimal(path, lines, k, sep)  # raises on a mixed file


