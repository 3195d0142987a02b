"""Ingest benchmark: one hour of a 1 kHz, 4-column bench log (3.6 M rows, 115 MB as float64).

Measures, in one run and against baselines measured in the same run on the same files:

* CSV (comma, ``.``): ``ingest.read`` / ``pyarrow.csv.read_csv``                      target <= 1.5
* CSV (``;``, decimal comma, units row): ``ingest.read`` / ``pandas.read_csv(engine="c")``   <= 1.5
* MCAP, clutchbench.block/1 (zstd): rows/s (>= 10 M/s) and ``ingest.read`` / ``numpy.load``  <= 3
* MCAP, one JSON message per sample: ``ingest.read`` / bare ``iter_messages`` + ``json.loads``
  loop                                                                                  <= 1.2
* peak memory of each reader (a fresh subprocess; peak RSS minus RSS before the read) <= 3x the
  decoded arrays (time + 3 channels, float64).
* for both MCAP cases, ``read_mcap(reader="chunks")`` (hand-parsed chunk records, two
  decompressing threads) against ``read_mcap(reader="iter_messages")`` (the mcap library's
  ``make_reader(...).iter_messages``), timed alternately in the same run: the chunk reader is
  kept only if it is faster.

The JSON case is slow (most of a minute per hour of log): ``--json-rows`` (default 360 000 =
6 min of log) sets its size; ratios do not depend on it (both sides are linear in messages).

Run: ``python benchmarks/bench_ingest.py [--rows N] [--json-rows N] [--write]``; ``--write`` replaces the
``## Ingest`` section of benchmarks/RESULTS.md with the table printed.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from results_md import cpu_model, replace_section  # benchmarks/ is sys.path[0] as a script

HERE = Path(__file__).resolve().parent

# one child per measured read: prints {"seconds", "peak_bytes"}; peak = VmHWM - RSS before
# (VmHWM, not ru_maxrss: Linux carries ru_maxrss of the parent across fork + exec)
_CHILD = r"""
import json, sys, time
def status(key):  # VmRSS now / VmHWM peak of this process (kB in /proc; reset by exec)
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024
kind, path = sys.argv[1], sys.argv[2]
import numpy as np, pandas as pd, pyarrow.csv, mcap.reader, ingest

before = status("VmRSS")
t = time.perf_counter()
if kind == "ingest":
    rec = ingest.read(path, progress=False)
    n = len(rec.data)
elif kind == "ingest_iter_messages":
    n = len(ingest.read(path, progress=False, reader="iter_messages").data)
elif kind == "pyarrow":
    n = pyarrow.csv.read_csv(path).num_rows
elif kind == "pandas_semicolon":
    n = len(pd.read_csv(path, engine="c", sep=";", decimal=",", skiprows=[1]))
elif kind == "numpy":
    n = len(np.load(path))
elif kind == "json_loop":
    n = 0
    with open(path, "rb") as fh:
        for _, _, m in mcap.reader.make_reader(fh).iter_messages():
            json.loads(m.data)
            n += 1
seconds = time.perf_counter() - t
peak = status("VmHWM") - before
print(json.dumps({"seconds": seconds, "peak_bytes": peak, "rows": n}))
"""


def child(kind: str, path: Path) -> dict:
    out = subprocess.run([sys.executable, "-c", _CHILD, kind, str(path)], check=True,
                         capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def timed(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def timed_pair(fa, fb, repeat: int, cpu: list | None = None) -> tuple[float, float]:
    """Best of ``repeat`` for each, run alternately (a, b, a, b, ...) so that a change in the
    machine's load during the run falls on both."""
    return tuple(timed_alternately([fa, fb], repeat, cpu))


def timed_alternately(fns, repeat: int, cpu: list | None = None) -> list[float]:
    """Best wall time of ``repeat`` for each of ``fns``, run in turn (a, b, c, a, b, c, ...).

    ``cpu``, if given, receives the best CPU time of this process (all its threads) for each:
    on a machine other jobs keep busy, the work done is steadier than the wall time.
    """
    best = [float("inf")] * len(fns)
    best_cpu = [float("inf")] * len(fns)
    for _ in range(repeat):
        for k, fn in enumerate(fns):
            t, c = time.perf_counter(), time.process_time()
            fn()
            best[k] = min(best[k], time.perf_counter() - t)
            best_cpu[k] = min(best_cpu[k], time.process_time() - c)
    if cpu is not None:
        cpu[:] = best_cpu
    return best


def read_and_hash(path, **kw):
    """``ingest.read`` and then the first access to ``meta["sha256"]`` (the file is read again
    and hashed then, checked against the fingerprint taken by the read)."""
    import ingest

    rec = ingest.read(path, **kw)
    return rec.meta["sha256"]


def decompress_all(path: Path) -> int:
    """Decompress every chunk of an MCAP file (into one buffer used again, as the reader does)
    and check its CRC where one is stored, in one thread: the least work any reader of the
    file must do (what the chunk reader's threads share)."""
    from mcap.reader import make_reader

    from ingest.mcap_chunks import _chunk_view, _zstd_chunk_into

    n = 0
    buf = bytearray(0)
    with open(path, "rb") as fh:
        summary = make_reader(fh).get_summary()
        for ci in summary.chunk_indexes:
            chunk = _chunk_view(os.pread(fh.fileno(), ci.chunk_length, ci.chunk_start_offset))
            if len(buf) < chunk.uncompressed_size:
                buf = bytearray(chunk.uncompressed_size)
            n += len(_zstd_chunk_into(chunk, buf, True))
    return n


def loadavg() -> str:
    try:
        return " / ".join(f"{x:.1f}" for x in os.getloadavg())
    except OSError:
        return "?"


def make_recording(rows: int):
    from ingest.recording import Recording

    rng = np.random.default_rng(20261212)
    t = np.arange(rows) / 1000.0
    torque = 5 + 3 * np.sin(2 * np.pi * 0.5 * t) + rng.normal(0, 0.2, rows)
    drive = 300 + 5 * np.sin(2 * np.pi * 0.01 * t) + rng.normal(0, 0.05, rows)
    driven = 290 + 5 * np.sin(2 * np.pi * 0.01 * t + 0.3) + rng.normal(0, 0.05, rows)
    data = pd.DataFrame({"torque": torque, "speed_drive": drive, "speed_driven": driven},
                        index=pd.Index(t, name="time"))
    meta = {"source": "bench", "format": "synthetic", "nominal_rate": 1000.0,
            "channels": {"torque": {"source": "torque", "unit": "N·m", "si_unit": "N·m"},
                         "speed_drive": {"source": "speed_drive", "unit": "rad/s",
                                         "si_unit": "rad/s"},
                         "speed_driven": {"source": "speed_driven", "unit": "rad/s",
                                          "si_unit": "rad/s"}}}
    return Recording(data, meta)


def write_json_per_sample(rec, path: Path) -> None:
    from mcap.writer import CompressionType, Writer

    t = rec.time
    cols = [rec.data[c].to_numpy() for c in rec.data.columns]
    names = list(rec.data.columns)
    with open(path, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD)
        w.start()
        cid = w.register_channel("/bench", "json", 0, metadata={"units": json.dumps(
            {"torque": "N*m", "speed_drive": "rad/s", "speed_driven": "rad/s"}),
            "rate": "1000"})
        t0 = 1_765_000_000_000_000_000
        dumps = json.dumps
        for i in range(len(t)):
            msg = {"t": float(t[i])}
            for name, col in zip(names, cols):
                msg[name] = float(col[i])
            log = t0 + i * 1_000_000
            w.add_message(cid, log, dumps(msg).encode(), log, i)
        w.finish()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rows", type=int, default=3_600_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--write", action="store_true", help="record in benchmarks/RESULTS.md")
    ap.add_argument("--skip-json", action="store_true", help="skip the slow JSON case")
    ap.add_argument("--json-rows", type=int, default=360_000,
                    help="rows of the one-JSON-message-per-sample file (default 360 000)")
    args = ap.parse_args()

    import mcap.reader
    import pyarrow.csv

    import ingest
    from ingest.csv import write_csv
    from ingest.mcap import write_mcap

    rows = args.rows
    decoded = rows * 4 * 8  # time + 3 channels, float64
    results = []
    readers = []  # chunk reader vs the library's iter_messages, per MCAP case
    load_before = loadavg()
    with tempfile.TemporaryDirectory(prefix="bench_ingest_") as tmp:
        tmp = Path(tmp)
        rec = make_recording(rows)
        plain, semi = tmp / "plain.csv", tmp / "semicolon.csv"
        block, npy, js = tmp / "block.mcap", tmp / "same.npy", tmp / "json.mcap"
        block_explicit = tmp / "block-explicit.mcap"
        t = time.perf_counter()
        write_csv(rec, plain, dialect="plain")
        write_csv(rec, semi, dialect="semicolon_decimal_comma")
        write_mcap(rec, block)  # the default write: the 1 kHz axis is regular time
        write_mcap(rec, block_explicit, time_form="explicit")  # as a jittered clock is written
        np.save(npy, np.column_stack([rec.time, rec.data.to_numpy()]))
        print(f"wrote CSV x2, MCAP, npy in {time.perf_counter() - t:.1f} s", file=sys.stderr)

        def row(name, ours, base, base_name, target, path, base_kind, extra="", base_path=None,
                n_decoded=decoded, with_sha=None, cpu=None):
            mem = child("ingest", path)
            bmem = child(base_kind, base_path or path)
            results.append({"case": name, "ours_s": ours, "baseline": base_name,
                            "baseline_s": base, "ratio": ours / base, "target": target,
                            "sha_s": with_sha, "sha_ratio": with_sha / base,
                            "cpu_ratio": cpu[0] / cpu[-1],
                            "peak_mb": mem["peak_bytes"] / 1e6,
                            "baseline_peak_mb": bmem["peak_bytes"] / 1e6,
                            "peak_x_decoded": mem["peak_bytes"] / n_decoded, "extra": extra,
                            "file_mb": path.stat().st_size / 1e6})
            print(results[-1], file=sys.stderr)

        from ingest.recording import file_sha256

        def sha_note(path, base):  # the SHA-256 meta["sha256"] needs, alone, against the baseline
            sha = timed(lambda: file_sha256(path), args.repeat)
            return f"SHA-256 of the file alone {sha:.3f} s = {sha / base:.2f} x baseline;"

        cpu: list = []
        ours, hashed, base = timed_alternately(
            [lambda: ingest.read(plain), lambda: read_and_hash(plain),
             lambda: pyarrow.csv.read_csv(plain)], args.repeat, cpu)
        row("CSV `,` `.`", ours, base, "pyarrow.csv.read_csv", 1.5, plain, "pyarrow",
            extra=sha_note(plain, base), with_sha=hashed, cpu=cpu)

        cpu = []
        ours, hashed, base = timed_alternately(
            [lambda: ingest.read(semi), lambda: read_and_hash(semi),
             lambda: pd.read_csv(semi, engine="c", sep=";", decimal=",", skiprows=[1])],
            args.repeat, cpu)
        row("CSV `;` decimal comma", ours, base, 'pandas.read_csv(engine="c")', 1.5, semi,
            "pandas_semicolon", extra=sha_note(semi, base), with_sha=hashed, cpu=cpu)

        def reader_pair(name, path, n_rows, n_decoded, repeat):
            cpu: list = []
            chunks, library = timed_pair(
                lambda: ingest.read(path, progress=False, reader="chunks"),
                lambda: ingest.read(path, progress=False, reader="iter_messages"), repeat, cpu)
            a = ingest.read(path, progress=False, reader="chunks")
            b = ingest.read(path, progress=False, reader="iter_messages")
            same = a.data.equals(b.data) and a.meta["issues"] == b.meta["issues"]
            mem = child("ingest_iter_messages", path)
            readers.append({"case": name, "chunks_s": chunks, "iter_messages_s": library,
                            "ratio": chunks / library, "rows": n_rows, "same": same,
                            "cpu_ratio": cpu[0] / cpu[1],
                            "iter_peak_x_decoded": mem["peak_bytes"] / n_decoded})
            print(readers[-1], file=sys.stderr)

        def block_case(name, path):
            floor = timed(lambda: decompress_all(path), args.repeat)
            np.load(npy)  # numpy.load at its best: back to back, after a warm-up call
            warm = timed(lambda: np.load(npy), max(5, args.repeat))
            cpu: list = []
            ours, hashed, base = timed_alternately(
                [lambda: ingest.read(path, progress=False),
                 lambda: read_and_hash(path, progress=False), lambda: np.load(npy)],
                args.repeat, cpu)
            # the baseline at its best, as every other time here is the best of its runs;
            # timed in turn with the reads it is given beside it (it was several times slower
            # while a reference cycle kept each read's arrays alive until the garbage
            # collector ran)
            in_turn = base
            base = min(base, warm)
            row(name, ours, base, "numpy.load (.npy), its best", 3.0, path, "numpy",
                extra=f"{rows / ours / 1e6:.1f} M rows/s (target >= 10), "
                f"{rows / hashed / 1e6:.1f} M rows/s with the SHA-256; numpy.load timed in "
                f"turn with the reads: {in_turn:.3f} s, ingest.read / that = "
                f"{ours / in_turn:.2f}; zstd decompression (+ CRC where stored) of the chunks "
                f"alone, one thread: {floor:.3f} s = {floor / base:.2f} x baseline; "
                + sha_note(path, base),
                base_path=npy, with_sha=hashed, cpu=cpu)

        reader_pair("MCAP clutchbench.block/1 zstd", block, rows, decoded, args.repeat)
        block_case("MCAP clutchbench.block/1 zstd (write_mcap's default: regular time)", block)
        block_case("MCAP clutchbench.block/1 zstd, time_form=\"explicit\" (as a jittered clock "
                   "is written)", block_explicit)

        if not args.skip_json:
            t = time.perf_counter()
            jrows = min(args.json_rows, rows)
            write_json_per_sample(make_recording(jrows), js)
            print(f"wrote JSON MCAP in {time.perf_counter() - t:.1f} s", file=sys.stderr)

            def bare():
                with open(js, "rb") as fh:
                    for _, _, m in mcap.reader.make_reader(fh).iter_messages():
                        json.loads(m.data)

            cpu = []
            ours, hashed, base = timed_alternately(
                [lambda: ingest.read(js, progress=False),
                 lambda: read_and_hash(js, progress=False), bare], 2, cpu)
            row(f"MCAP one JSON message per sample ({jrows:,} rows)", ours, base,
                "iter_messages + json.loads loop", 1.2, js, "json_loop",
                extra=f"{jrows / ours / 1e3:.0f} k rows/s;", n_decoded=jrows * 32,
                with_sha=hashed, cpu=cpu)
            reader_pair(f"MCAP one JSON message per sample ({jrows:,} rows)", js, jrows,
                        jrows * 32, 2)

    command = " ".join(["python benchmarks/bench_ingest.py", *sys.argv[1:]]).replace(
        " --write", "")
    text = report(results, readers, rows, load_before, loadavg(), command)

    print(text)
    if args.write:
        record(text)
    return 0


def report(results, readers, rows, load_before, load_after,
           command: str = "python benchmarks/bench_ingest.py") -> str:
    busy_load = [float(x) for x in (load_before + " / " + load_after).split(" / ")[::3]
                 if x.replace(".", "", 1).isdigit()] or [0.0]
    machine = (f"{os.cpu_count()}-core {platform.machine()} {cpu_model()}, "
               f"python {platform.python_version()}")
    lines = [
        SECTION,
        "",
        f"{dt.date.today().isoformat()}, {machine}; `{command}` "
        f"({rows:,} rows = {rows / 3.6e6:g} h at 1 kHz, time + 3 channels, "
        f"{rows * 32 / 1e6:.0f} MB decoded as float64). Times are the best of the runs; peak "
        "memory is VmHWM minus VmRSS before the read, in a fresh process. Load average "
        f"(1/5/15 min) at the start {load_before}, at the end {load_after}: the machine is "
        "shared, so absolute times are noisy; each ratio is of two times measured in the "
        "same run.",
        "",
        "`meta[\"sha256\"]` is computed on first access (docs/formats.md): *ingest.read* is "
        "the read alone, as a user who never looks at the hash pays it; *read + sha256* is the "
        "read followed by the first `meta[\"sha256\"]` (the file read again and hashed, "
        "checked against the read's XXH3-128 fingerprint), as `clutchbench info` or a report "
        "pays it. The target applies to the read; both are ratios against the same baseline, "
        "timed in turn (read, read + sha256, baseline, ...).",
        "",
        "| case | ingest.read (s) | baseline | baseline (s) | ratio | target | read + sha256 (s) "
        "| ratio with sha256 | CPU-time ratio (read) | peak MB (x decoded) | baseline peak MB "
        "| notes |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        ok = "ok" if r["ratio"] <= r["target"] else "MISSED"
        mem_ok = "" if r["peak_x_decoded"] <= 3 else " MISSED (> 3x)"
        lines.append(
            f"| {r['case']} | {r['ours_s']:.3f} | {r['baseline']} | {r['baseline_s']:.3f} | "
            f"{r['ratio']:.2f} ({ok}) | <= {r['target']:g} | {r['sha_s']:.3f} | "
            f"{r['sha_ratio']:.2f} | {r['cpu_ratio']:.2f} | {r['peak_mb']:.0f} "
            f"({r['peak_x_decoded']:.2f}x){mem_ok} | {r['baseline_peak_mb']:.0f} | "
            f"{r['extra']} file {r['file_mb']:.0f} MB |")
    if readers:
        lines += [
            "",
            "MCAP message path: `read_mcap(reader=\"chunks\")` (for the batched schema the "
            "index read of ingest/mcap_blocks.py; else chunk records parsed in place; two "
            "decompressing threads, stable sort to log-time order) against "
            "`read_mcap(reader=\"iter_messages\")` (the mcap library's "
            "`make_reader(...).iter_messages`), timed alternately:",
            "",
            "| case | rows | chunks (s) | iter_messages (s) | chunks / iter_messages | CPU-time "
            "ratio | same Recording | iter_messages peak (x decoded) |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in readers:
            lines.append(f"| {r['case']} | {r['rows']:,} | {r['chunks_s']:.3f} | "
                         f"{r['iter_messages_s']:.3f} | {r['ratio']:.2f} | {r['cpu_ratio']:.2f} | "
                         f"{'yes' if r['same'] else 'NO'} | {r['iter_peak_x_decoded']:.2f}x |")
        slower = [r["case"] for r in readers if r["ratio"] >= 1 or not r["same"]]
        busy = max(busy_load) > 0.75 * (os.cpu_count() or 1)
        lines += ["", "Verdict: " + (
            "the chunk reader gives the same Recording and is faster in every case, so it "
            "stays the default (`reader=\"chunks\"`); `reader=\"iter_messages\"` remains as "
            "the reference the tests compare it with." if not slower else
            "the chunk reader is NOT faster (or not the same) in this run in: "
            + ", ".join(slower) + (
                "; the machine was busy (load average above), so its two decompressing "
                "threads had no free core to overlap on: this run does not decide the "
                "default, an idle run does." if busy else
                "; the library path should be the default."))]
    lines += ["", NOTES]
    return "\n".join(lines) + "\n"


#: What the figures mean (no numbers here: those are in the tables above, from the run).
NOTES = """Reading the figures. (1) The machine is shared (the load average is given above); with
a load near or above its 2 cores every absolute time is inflated, and ratios of times taken in
turn in one run are the meaningful figures. Both the readers and the baselines use both cores
(pyarrow's parse, the chunk reader's two decompressing threads), so the ratios also depend on
how much of the second core the other jobs leave. The `numpy.load` baseline is pure memory
traffic (the file is in the page cache; the same in a fresh process), so it depends on the
machine's memory bandwidth more than anything here (the CPU model is given above; earlier
sections of this file ran on other CPUs), and varies several-fold with the load; the MCAP ratio is against
its best time (back to back after a warm-up), as every other time here is the best of its runs;
its time in turn with the reads is in the notes column. (Until the fix of 2026-12-15 it came out
several times slower there: a reference cycle in the MCAP collector kept each read's 115 MB
alive until the cyclic garbage collector ran, so the next allocation, the reader's or
`numpy.load`'s, got pages the kernel had to map and zero afresh, which is slow on this VM.)
(2) The SHA-256: on a CPU without SHA instructions (the Xeon of the runs before 2026-12-18)
hashing the file alone costs about the whole 1.5 target for CSV and more than the whole 3x
target for MCAP; with them (SHA-NI) still more than the MCAP read itself (notes column). The
read therefore takes only an XXH3-128 fingerprint of the bytes it uses (several GB/s) and
`meta["sha256"]` is computed on first access, from the file read again and checked against
that fingerprint; the *read + sha256* columns show what a caller who asks for the hash pays.
(3) CSV: beyond the baseline parse, `ingest.read` sniffs the head, fingerprints the bytes the
parser reads (a file object between pyarrow and the file), turns the parsed columns into one
float64 block with Arrow's own conversion (C++, threads; a numpy copy per chunk was several
times slower), and checks the time axis with one `np.diff` shared by every check and an
exact median that does not sort a copy. The baseline infers the column types; the reader
gives them, which is why it can come out faster than `pyarrow.csv.read_csv`. Peak memory is
set by the parse itself (`pyarrow.csv.read_csv` alone peaks higher, baseline column) and the
table and the float64 block side by side while it is converted; the reader hands the parse's
scratch buffers and then the table back to Arrow's pool (`release_unused`).
(4) MCAP batched schema: beyond `numpy.load` (one read into one array) the reader must read
and decompress every zstd chunk, fingerprint the bytes, copy the blocks into the arrays and
check the time axis. `write_mcap` compresses at zstd level -1 (docs/formats.md: level 3, the
mcap library's only level, decompresses three times slower for 11 % smaller files) and relies
on zstd's frame checksum instead of a second CRC pass; its default block fills a chunk, and a
whole read places rows by the message index so that the two reading threads decompress each
chunk straight into the columns and scan the rows they placed (ingest/mcap_blocks.py) while
the calling thread fingerprints the bytes. A regular clock (the benchmark's 1 kHz axis, as a
DAQ's or a CSV's) is written as regular time, each block's times as two numbers that the
reading threads turn into the axis (docs/formats.md); the float64 times compressed into many
short zstd matches and were two thirds of the decompression, while zstd stores the
noise-like channels raw at level -1. The second MCAP row is the same log with every time
written out, as a jittered or gapped clock is. What is left is work `numpy.load` does not
do: the decompression (notes column, one thread), the fingerprint, the time-axis and NaN
checks the issue asks for, on top of the page zeroing of the new arrays that both pay (on this
VM a first touch of fresh memory costs about as much as the copy `numpy.load` makes). Two
reading threads streaming memory on two cores, beside the calling thread, run each of those
markedly slower than alone, so the read's wall time is about 60 % of its CPU time
(*CPU-time ratio*), not half.
The *CPU-time ratio* is of the CPU time of this process (all threads) for the read and for the
baseline: the work each does, which other jobs on the machine disturb less than the wall time.
(5) One JSON message per sample: most of the time is `json.loads` itself, which
both sides pay; the chunk reader saves the library's per-message heap. A small file's peak
memory is dominated by fixed costs (imports, one decompressed chunk, the thread pool), not by
the arrays."""


SECTION = "## Ingest (`bench_ingest.py`, issue 2)"


def record(section: str) -> None:
    """Replace the Ingest section of RESULTS.md (up to the next ``## ``), nothing else."""
    replace_section("## Ingest", section)


if __name__ == "__main__":
    sys.exit(main())
