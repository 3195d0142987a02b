"""The table body of a CSV file: the one vectorised parse (``pyarrow.csv.read_csv``, the bytes
fingerprinted on the way), its conversion to one float64 block, the slow diagnostic pass that
names the bad line and column when the parse fails, and the DAQ error markers where it found
nulls. Used by :mod:`ingest.csv`.
"""

from __future__ import annotations

import csv as _csv
import functools
import io
import sys
import time

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pacsv

from ingest.csv_preamble import _ISO
from ingest.csv_sniff import _Layout, _NUM_COMMA, _NUM_DOT
from ingest.filehash import HashingReader
from ingest.recording import DataIssue, IngestError


def _float_block(table: pa.Table, names: list[str], factors: list[float]) -> np.ndarray:
    """Columns ``names`` of the parsed table (float64, nulls as NaN) times ``factors``, as one
    ``(n, len(names))`` column-contiguous float64 array.

    Arrow's own conversion to pandas builds the one 2-D block in C++ (one pass, threads,
    memory from Arrow's pool) -- several times faster here than copying the ~200 chunks of each
    column with numpy. A unit factor is applied in Arrow first (an IEEE multiply, the same bits
    as numpy's).
    """
    cols = []
    for name, f in zip(names, factors):
        c = table.column(name)
        cols.append(c if f == 1.0 else pc.multiply(c, pa.scalar(f, pa.float64())))
    frame = pa.table(cols, names=[f"v{k}" for k in range(len(cols))]).to_pandas(
        use_threads=True)
    out = frame.to_numpy(dtype=np.float64, copy=False)
    return out


def _blank_row_skipper(delimiter: str):
    """pyarrow's ``invalid_row_handler``: a row of the wrong field count that holds nothing
    but blanks, quotes and delimiters (``"   "``, ``";"``, a lone tab) is a blank line, skipped;
    any other row of the wrong count stays an error (the diagnostic pass names it)."""
    blank = " \t\r\"" + delimiter

    def handler(row) -> str:
        return "skip" if not (row.text or "").strip(blank) else "error"
    return handler


@functools.lru_cache(maxsize=None)
def _parse_options(delimiter: str) -> pacsv.ParseOptions:
    """The parse options of a body with ``delimiter`` (empty lines ignored, blank rows of the
    wrong field count skipped: :func:`_blank_row_skipper`), made once per delimiter and kept.

    Arrow's threaded reader drops its copy of them on a worker thread, after ``read_csv`` has
    returned. Where that copy was the last one, the worker took the GIL to release the Python
    handler; at interpreter exit that aborted the process ("terminate called without an active
    exception", exit 134: 3-7 of 30-60 runs of ``clutchbench detect`` on a loaded machine, on a
    file refused right after its parse). Kept here, the worker's copy is never the last.
    """
    return pacsv.ParseOptions(delimiter=delimiter, ignore_empty_lines=True,
                              invalid_row_handler=_blank_row_skipper(delimiter))


#: Longest wait (s) for Arrow's reader to let go of a Python stream (:func:`_read_python_stream`)
_RELEASE_WAIT = 1.0


def _read_python_stream(src, **options) -> pa.Table:
    """``pyarrow.csv.read_csv`` over the Python stream ``src`` (a ``pyarrow.PythonFile`` of it),
    returned once Arrow's reader has let go of ``src``. The reader releases it on a worker
    thread after ``read_csv`` has returned, taking the GIL to do so: at interpreter exit that
    aborted the process, as for :func:`_parse_options`. The wait (the GIL let go meanwhile) is
    normally under a millisecond; after :data:`_RELEASE_WAIT` it returns anyway.
    """
    held = sys.getrefcount(src)
    source = pa.PythonFile(src, mode="r")
    try:
        return pacsv.read_csv(source, **options)
    finally:
        del source
        deadline = time.monotonic() + _RELEASE_WAIT
        while sys.getrefcount(src) > held and time.monotonic() < deadline:
            time.sleep(1e-4)


def _parse(path, lay: _Layout, col, types, include, markers, fingerprint=None) -> pa.Table:
    read_opts = pacsv.ReadOptions(column_names=col, encoding=lay.encoding)
    parse_opts = _parse_options(lay.delimiter)
    conv = pacsv.ConvertOptions(column_types=types, null_values=list(markers) + [""],
                                strings_can_be_null=True, include_columns=include,
                                decimal_point=lay.decimal,
                                timestamp_parsers=[pacsv.ISO8601])
    comment = lay.lvm.get("comment_index") if lay.lvm else None
    for attempt in ("fast", "lvm comments") if comment is not None else ("fast",):
        try:
            with open(path, "rb", buffering=0) as raw:
                if attempt != "fast" and fingerprint is not None:
                    fingerprint.restart()  # the failed parse fed part of the body
                    fingerprint.update(raw.read(lay.data_offset))
                raw.seek(lay.data_offset)
                src = HashingReader(raw, fingerprint) if fingerprint is not None else raw
                if attempt != "fast":
                    src = _LvmCommentCut(src, lay.delimiter.encode(), lay.n_fields, comment)
                table = _read_python_stream(src, read_options=read_opts,
                                            parse_options=parse_opts, convert_options=conv)
                if attempt != "fast":  # the marker pass reads the body the same way
                    lay.lvm["comment_cut"] = True
                return table
        except (pa.ArrowInvalid, UnicodeDecodeError) as exc:
            error = exc
    _diagnose(path, lay, col, types, set(markers))
    raise IngestError(path, f"cannot parse the table: {error}") from None


class _LvmCommentCut(io.RawIOBase):
    """The body of an LVM whose ``Comment`` column holds text on some rows only, as rows of
    ``n_fields`` fields: a row without the comment field gets an empty one, a comment holding
    the delimiter is one field. A line-by-line pass in Python, run only when the fast parse
    failed on such a file (the comment column is not parsed: csv.py leaves it out)."""

    def __init__(self, src, sep: bytes, n_fields: int, comment: int):
        super().__init__()
        self._src, self._sep, self._nf, self._comment = src, sep, n_fields, comment
        self._rest, self._out, self._eof = b"", b"", False

    def readable(self) -> bool:
        return True

    def _fix(self, line: bytes) -> bytes:
        f = line.count(self._sep) + 1
        if f == self._nf or not line.strip(b" \t\r"):
            return line
        cr = line.endswith(b"\r")
        body = line[:-1] if cr else line
        parts = body.split(self._sep)
        if self._comment >= self._nf:  # the first row had no comment: drop the comment
            parts = parts[:self._nf] if len(parts) > self._nf else parts
        elif self._comment == self._nf - 1:  # the first row had one: keep its place
            if len(parts) == self._nf - 1:
                parts.append(b"")
            elif len(parts) > self._nf:
                parts = parts[:self._nf - 1] + [b" ".join(parts[self._nf - 1:])]
        return self._sep.join(parts) + (b"\r" if cr else b"")

    def read(self, size: int = -1) -> bytes:
        while not self._eof and (size < 0 or len(self._out) < size):
            block = self._src.read(1 << 20)
            if not block:
                self._eof = True
                if self._rest:
                    self._out += self._fix(self._rest)
                    self._rest = b""
                break
            lines = (self._rest + block).split(b"\n")
            self._rest = lines.pop()
            self._out += b"".join(self._fix(ln) + b"\n" for ln in lines)
        if size < 0:
            out, self._out = self._out, b""
        else:
            out, self._out = self._out[:size], self._out[size:]
        return out

    def readinto(self, buffer) -> int:
        data = self.read(len(buffer))
        buffer[:len(data)] = data
        return len(data)


def _diagnose(path, lay: _Layout, col, types, markers) -> None:
    """The slow pass, run only after the fast parse failed: name the line and column."""
    other = "," if lay.decimal == "." else "."
    num = _NUM_DOT if lay.decimal == "." else _NUM_COMMA
    with open(path, "rb") as fh:
        fh.seek(lay.data_offset)
        body = io.TextIOWrapper(fh, encoding=lay.encoding, errors="replace", newline="")
        reader = _csv.reader(body, delimiter=lay.delimiter)
        for row in reader:
            line = lay.data_line + reader.line_num
            if not row or all(not c.strip() for c in row) and len(row) != lay.n_fields:
                continue  # a blank line, or one of blanks and delimiters only (skipped)
            comment = lay.lvm.get("comment_index") if lay.lvm else None
            if len(row) != lay.n_fields and comment is not None and \
                    (len(row) > lay.n_fields or len(row) == comment):
                row = (row + [""])[:lay.n_fields]  # a comment present or left out (read so)
            if len(row) != lay.n_fields:
                joined = lay.delimiter.join(row)
                if "End_of_Header" in joined or "LabVIEW" in joined:
                    raise IngestError(path, "a second LVM segment starts here; only "
                                      "single-segment LVM files are read", where=f"line {line}")
                if len(row) < lay.n_fields and next(reader, None) is None and \
                        not _ends_with_newline(path):
                    raise IngestError(path, f"the last row is cut off ({len(row)} of "
                                      f"{lay.n_fields} fields and no line end: was the "
                                      "recording interrupted?); delete that line to read the "
                                      "rows before it", where=f"line {line}")
                raise IngestError(path, f"{len(row)} field{'s' if len(row) != 1 else ''} "
                                  "where the header has "
                                  f"{lay.n_fields}", where=f"line {line}")
            for k, cell in enumerate(row):
                t = types.get(col[k])
                if t is None or pa.types.is_string(t):  # text: checked after the parse
                    continue
                c = cell.strip()
                if c == "" or c in markers:
                    continue
                name = lay.names[k] if k < len(lay.names) and lay.names[k] else f"#{k + 1}"
                where = f"line {line}, column {k + 1} ({name!r})"
                if pa.types.is_timestamp(t):
                    if not _ISO.match(c):
                        raise IngestError(path, f"{c!r} is not an ISO 8601 time like the first "
                                          "row's", where=where)
                    if bool(_ISO.match(c).group("tz")) != (t.tz is not None):
                        raise IngestError(path, "ISO 8601 times with and without a zone "
                                          "offset mixed", where=where)
                    continue
                if num.match(c):
                    continue
                alt = _NUM_COMMA if other == "," else _NUM_DOT
                if alt.match(c) and (other in c):
                    raise IngestError(path, f"mixed decimal separators: {c!r} uses "
                                      f"{other!r} but the file uses {lay.decimal!r}",
                                      where=where)
                raise IngestError(path, f"non-numeric cell {c!r} (expected a number or a DAQ "
                                  "error marker)", where=where)


def _ends_with_newline(path) -> bool:
    with open(path, "rb") as fh:
        fh.seek(0, 2)
        if fh.tell() == 0:
            return False
        fh.seek(-1, 2)
        return fh.read(1) == b"\n"


def _body_rows(path, lay: _Layout) -> tuple[np.ndarray, np.ndarray]:
    """The rows the parser made of the body, as the file's 1-based line numbers, and which of
    them are blank rows: empty cells only (``;;``, Excel's blank rows), the right field count.

    Rows are the lines the parser did not skip: not empty, and not blanks and delimiters with
    the wrong field count (:func:`_blank_row_skipper`). One pass over the body's bytes, run
    only on the issue path (a line to name, or nulls that may be blank rows).
    """
    with open(path, "rb") as fh:
        fh.seek(lay.data_offset)
        buf = np.frombuffer(fh.read(), dtype=np.uint8)
    nl = np.flatnonzero(buf == 10)
    starts = np.concatenate(([0], nl + 1))
    ends = np.concatenate((nl, [len(buf)]))
    if len(buf) and buf[-1] == 10:  # no line after the last line end
        starts, ends = starts[:-1], ends[:-1]
    filler = np.isin(buf, np.frombuffer((" \t\r\"" + lay.delimiter).encode(), np.uint8))
    content = np.concatenate(([0], np.cumsum(~filler)))
    delims = np.concatenate(([0], np.cumsum(buf == ord(lay.delimiter))))
    length = ends - starts
    cr = (length > 0) & (buf[np.clip(ends - 1, 0, max(len(buf) - 1, 0))] == 13) \
        if len(buf) else np.zeros(len(starts), bool)
    blank = (content[ends] - content[starts]) == 0
    fields = delims[ends] - delims[starts] + 1
    is_row = ((length - cr) > 0) & ~(blank & (fields != lay.n_fields))
    lines = np.flatnonzero(is_row) + lay.data_line + 1
    return lines, blank[is_row]


class _Locator:
    """Row index of the table -> ``"line N"`` of the file (built lazily: issue path only).

    ``kept``: the parsed rows the table kept (blank rows dropped), in order."""

    def __init__(self, path, lay: _Layout, kept: np.ndarray | None = None):
        self.path, self.lay, self.lines, self.kept = path, lay, None, kept

    def __call__(self, i: int) -> str:
        if self.lines is None:
            self.lines = _body_rows(self.path, self.lay)[0]
            if self.kept is not None:
                self.lines = self.lines[self.kept]
        return f"line {int(self.lines[i])}" if i < len(self.lines) else f"data row {i + 1}"


def _drop_blank_rows(path, lay: _Layout, table: pa.Table) -> tuple[pa.Table, np.ndarray | None]:
    """Drop the rows of empty cells only (Excel writes ``;;;`` for a blank row): they are blank
    lines, no sample. Cheap unless every column has a null (a blank row makes one in each).

    Returns the table and the kept row indices (None when nothing was dropped)."""
    if table.num_rows == 0 or any(c.null_count == 0 for c in table.columns):
        return table, None
    lines, blank = _body_rows(path, lay)
    if len(blank) != table.num_rows or not blank.any():
        return table, None  # rows not as the parser made them: leave them to the checks
    kept = np.flatnonzero(~blank)
    return table.filter(pa.array(~blank)), kept


def _marker_issues(path, lay, cname, out, arr, time, locate, kept=None) -> list[DataIssue]:
    """Which error markers stand where the fast parse found nulls (second, narrow parse;
    ``kept``: the rows the table kept, see :func:`_drop_blank_rows`)."""
    read_opts = pacsv.ReadOptions(column_names=[f"c{k}" for k in range(lay.n_fields)],
                                  encoding=lay.encoding)
    conv = pacsv.ConvertOptions(column_types={cname: pa.string()}, include_columns=[cname],
                                null_values=[], strings_can_be_null=False)
    parse = _parse_options(lay.delimiter)
    # through a Python stream, whose release the read waits for: a file not in UTF-8 is
    # transcoded by a Python object that Arrow's worker drops as late (read through Arrow's
    # own file, 4 of 20 reads of a cp1252 file returned with it held)
    with open(path, "rb", buffering=0) as fh:
        fh.seek(lay.data_offset)
        src = fh
        if lay.lvm.get("comment_cut"):  # an LVM the first parse read through the comment cut
            src = _LvmCommentCut(fh, lay.delimiter.encode(), lay.n_fields,
                                 lay.lvm["comment_index"])
        raw = _read_python_stream(src, read_options=read_opts, convert_options=conv,
                                  parse_options=parse)
    isnull = arr.is_null().to_numpy(zero_copy_only=False)
    text = raw.column(cname).to_numpy(zero_copy_only=False)
    if kept is not None:
        text = text[kept]
    text = text[isnull]
    rows = np.flatnonzero(isnull)
    issues = []
    stripped = np.array([s.strip() for s in text], dtype=object)
    for marker in sorted(set(stripped) - {""}):
        where_rows = rows[stripped == marker]
        issues.append(DataIssue(
            "error_marker", f"{len(where_rows)} cell(s) {marker!r} in {out!r} read as NaN",
            start=float(time[where_rows[0]]), end=float(time[where_rows[-1]]),
            count=int(len(where_rows)), channel=out, where=locate(int(where_rows[0]))))
    return issues


