"""Events benchmark (issue 5): engagement detection over one hour of a 1 kHz bench log with 20
engagements (3.6 M samples), against one ``numpy.cumsum`` pass over the same torque array.

Targets: ``detect_events`` <= 0.3 s and <= 30 x the cumsum pass, both measured in this run.

The record comes from the labelled generator ``tests/engagement_traces.py`` (Fig. 12-shaped
transients of 5-60 N·m, 0.3 N·m noise, 0.1 N·m of 50 Hz hum, 0.5 N·m drift, 50 single-sample
glitches, 5 dropouts, speed channels), so the run also checks that all 20 are found. Each timing
is the median of ``--repeats`` runs after one warm-up, on Recordings built before the clock
starts; ``detect_events`` is also timed on an hour with no engagement (the whole-record part:
the statistic and the hysteresis) and with ``estimator="filtered"`` (no fit), so that the
per-event cost of the fit shows.

Run: ``python benchmarks/bench_events.py [--repeats N] [--write]``; ``--write`` replaces the
``## Events`` section of benchmarks/RESULTS.md with the table printed.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

import engagement_traces as et  # noqa: E402

from ingest import Recording, detect_events  # noqa: E402

from results_md import cpu_model, replace_section  # benchmarks/ is sys.path[0] as a script

SECTION_TITLE = "## Events (`bench_events.py`, issue 5)"


def _median_time(fn, repeats: int) -> float:
    """Median wall time (s) of ``fn`` over ``repeats`` runs after a warm-up; the median CPU time
    of this process over the same runs is kept in ``_LAST_CPU[0]`` (the share of the wall time the
    other jobs on a shared machine cannot take)."""
    fn()  # warm-up (imports, page faults, caches)
    times, cpu = [], []
    for _ in range(repeats):
        c = time.process_time()
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    _LAST_CPU[0] = statistics.median(cpu)
    return statistics.median(times)


_LAST_CPU = [float("nan")]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--write", action="store_true", help="record in benchmarks/RESULTS.md")
    args = ap.parse_args()

    trace = et.campaign(20, spacing=180.0, noise=0.3, hum=0.1, drift=0.5, glitches=50,
                        dropouts=5, seed=2026)
    rec = trace.recording
    x = rec.data["torque"].to_numpy()
    n = len(x)
    out = np.empty_like(x)

    def fresh():  # detect_events appends to the processing trail: a new meta each run
        return Recording(rec.data, dict(rec.meta, processing=[]))

    def timed(make, **kw):
        """Median time of detect_events on recordings built before the clock starts (building
        a Recording validates its index: ingestion, not detection)."""
        recs = iter([make() for _ in range(args.repeats + 1)])
        return _median_time(lambda: detect_events(next(recs), **kw), args.repeats)

    quiet = et.engagement_trace([], et.random_shapes(0, np.random.default_rng(0)),
                                duration=n / 1000.0, noise=0.3, hum=0.1, drift=0.5,
                                glitches=50, dropouts=5, seed=2027).recording

    load0 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    cumsum_s = _median_time(lambda: np.cumsum(x, out=out), max(args.repeats, 20))
    cumsum_cpu = _LAST_CPU[0]
    whole_s = timed(lambda: Recording(quiet.data, dict(quiet.meta, processing=[])))
    whole_cpu = _LAST_CPU[0]
    full_s = timed(fresh)
    full_cpu = _LAST_CPU[0]
    filtered_s = timed(fresh, estimator="filtered")
    filtered_cpu = _LAST_CPU[0]
    df = detect_events(fresh())
    found = len(df)
    onset_err = np.max(np.abs(df["onset_time"].to_numpy() - trace.truth["onset_time"].to_numpy())) \
        if found == len(trace.truth) else float("nan")

    rows = [
        ("one numpy.cumsum pass (baseline)", cumsum_s, 1.0, cumsum_cpu, ""),
        ("whole-record pass (same hour, no engagement)", whole_s, whole_s / cumsum_s, whole_cpu,
         ""),
        ("detect_events, default (estimator='auto')", full_s, full_s / cumsum_s, full_cpu,
         "<= 0.3 s and <= 30 x"),
        ("detect_events (estimator='filtered')", filtered_s, filtered_s / cumsum_s,
         filtered_cpu, ""),
    ]
    lines = [
        SECTION_TITLE,
        "",
        f"{dt.date.today().isoformat()}, {platform.node() or 'sandbox'} "
        f"({cpu_model()}, {os.cpu_count()} cores, {platform.python_implementation()} "
        f"{platform.python_version()}, numpy {np.__version__}); "
        f"`python benchmarks/bench_events.py --repeats {args.repeats}`.",
        f"One hour at 1 kHz ({n:,} samples), 20 engagements, 0.3 N·m noise, hum, drift, 50 "
        f"glitches, 5 dropouts: {found} of 20 found, onset error max {1e3 * onset_err:.2f} ms.",
        "",
        "| step | median wall time (s) | x cumsum | median CPU time (s) | target |",
        "|---|---|---|---|---|",
    ]
    for name, sec, ratio, cpu, target in rows:
        lines.append(f"| {name} | {sec:.4f} | {ratio:.1f} | {cpu:.4f} | {target} |")
    fitted = int((df["estimator"] == "fit").sum())
    per_event_ms = 1e3 * (full_s - filtered_s) / max(found, 1)
    met = full_s <= 0.3 and full_s / cumsum_s <= 30.0
    try:
        load = ("1-minute load average %.2f at the start, %.2f / %.2f / %.2f (1 / 5 / 15 min) "
                "at the end" % ((load0,) + os.getloadavg()))
    except OSError:  # pragma: no cover
        load = "load average unknown"
    lines += [
        "",
        f"Target {'met' if met else 'NOT met'} by the default ({full_s:.3f} s, "
        f"{full_s / cumsum_s:.1f} x cumsum); {load}. The whole-record pass (dropouts bridged, "
        "glitch search, the median spectra that look for hum and other lines, the one-cumsum "
        "detrended statistic in cache-sized blocks, MAD, hysteresis; this hour's hum is under "
        "half the noise and left in) "
        f"takes {whole_s / cumsum_s:.0f} cumsum passes. The rest is per engagement: the default "
        f"fits every one (ingest/transient_fit.py: variable projection, Levenberg-Marquardt with "
        f"Kaufman's analytic Jacobian on onset, decay rates and frequencies, the onset grid one "
        f"sliding-window product; then the onset under the start constraints, four active sets "
        f"on a one-sample grid, ingest/transient_onset.py), {per_event_ms:.1f} ms more per event than the filtered "
        f"estimate; {fitted} of {found} are below 45 dB and are measured on the fit. Timings on "
        "this shared 2-core machine vary by up to 2x with the other jobs on it; the ratios are "
        "measured in the same run.",
        "",
    ]
    section = "\n".join(lines)
    print(section)
    print("target met" if met else "target NOT met", file=sys.stderr)
    if args.write:
        record(section)
    return 0


def record(section: str) -> None:
    """Replace the Events section of RESULTS.md (up to the next ``## ``), nothing else."""
    replace_section("## Events", section)


if __name__ == "__main__":
    sys.exit(main())
