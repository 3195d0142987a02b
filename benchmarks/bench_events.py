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

That hour's hum (0.1 N·m in 0.3 N·m of noise) is under half the noise and left in. Two more
cases take lines out (ingest/hum.py, docs/detection-accuracy.md "Mains hum"): the same hour
with 1 N·m of 50 Hz hum (a badly grounded bridge amplifier; above twice the noise, so it is
estimated and taken out of the measurement and the statistic), against the same target, and
for scale the first hour with a driven shaft's 16.7 Hz ripple and its harmonics to 234 Hz
added (2.5 / k N·m for the k-th: 14 lines, the strongest also taken out of the statistic),
timed over ``--scale-repeats`` runs.

Run: ``python benchmarks/bench_events.py [--repeats N] [--scale-repeats N] [--write]``;
``--write`` replaces the ``## Events`` section of benchmarks/RESULTS.md with the table printed.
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
    ap.add_argument("--scale-repeats", type=int, default=3,
                    help="runs of the 14-line case (seconds each)")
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

    def timed(make, repeats=args.repeats, **kw):
        """Median time of detect_events on recordings built before the clock starts (building
        a Recording validates its index: ingestion, not detection)."""
        recs = iter([make() for _ in range(repeats + 1)])
        return _median_time(lambda: detect_events(next(recs), **kw), repeats)

    def with_torque(torque):
        """The hour with another torque channel (the same time axis, speeds, meta)."""
        data = rec.data.copy()
        data["torque"] = torque
        return lambda: Recording(data, dict(rec.meta, processing=[]))

    t_axis = rec.time
    hummy = et.campaign(20, spacing=180.0, noise=0.3, hum=1.0, drift=0.5, glitches=50,
                        dropouts=5, seed=2026)
    hummy_make = with_torque(hummy.recording.data["torque"].to_numpy())
    ripple = sum(2.5 / k * np.sin(2 * np.pi * 16.7 * k * t_axis + 0.9 * k) for k in range(1, 15))
    shaft_make = with_torque(x + ripple)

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
    hummy_s = timed(hummy_make)
    hummy_cpu = _LAST_CPU[0]
    shaft_s = timed(shaft_make, repeats=args.scale_repeats)
    shaft_cpu = _LAST_CPU[0]
    df = detect_events(fresh())
    found = len(df)
    onset_err = np.max(np.abs(df["onset_time"].to_numpy() - trace.truth["onset_time"].to_numpy())) \
        if found == len(trace.truth) else float("nan")

    def matched(frame, truth):
        """(engagements found within 5 ms of their onset, worst onset error s, other events
        and their flags)"""
        onsets = frame["onset_time"].to_numpy()
        err = np.array([np.min(np.abs(onsets - t0)) for t0 in truth["onset_time"]])
        near = np.array([np.min(np.abs(truth["onset_time"].to_numpy() - t0)) < 0.005
                         for t0 in onsets], dtype=bool)
        others = sorted(set(frame.loc[~near, "quality"])) if (~near).any() else []
        return int((err < 0.005).sum()), float(err.max()), int((~near).sum()), others

    hummy_df = detect_events(hummy_make())
    shaft_df = detect_events(shaft_make())
    hummy_found = matched(hummy_df, hummy.truth)
    shaft_found = matched(shaft_df, trace.truth)

    rows = [
        ("one numpy.cumsum pass (baseline)", cumsum_s, 1.0, cumsum_cpu, ""),
        ("whole-record pass (same hour, no engagement)", whole_s, whole_s / cumsum_s, whole_cpu,
         ""),
        ("detect_events, default (estimator='auto')", full_s, full_s / cumsum_s, full_cpu,
         "<= 0.3 s and <= 30 x"),
        ("detect_events (estimator='filtered')", filtered_s, filtered_s / cumsum_s,
         filtered_cpu, ""),
        ("detect_events, default, 1 N·m of 50 Hz hum (taken out)", hummy_s,
         hummy_s / cumsum_s, hummy_cpu, "<= 0.3 s and <= 30 x"),
        (f"detect_events, default, 16.7 Hz shaft ripple, {len(shaft_df.attrs['hum_lines'])} "
         f"lines (median of {args.scale_repeats})", shaft_s, shaft_s / cumsum_s, shaft_cpu,
         "(for scale)"),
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
    hummy_met = hummy_s <= 0.3 and hummy_s / cumsum_s <= 30.0

    def found_text(name, frame, result):
        n_found, worst, n_other, flags = result
        other = (f"; {n_other} other event(s), flagged {', '.join(flags)}" if n_other else
                 "; no other event")
        return (f"{name}: {n_found} of 20 found within 5 ms (onset error max "
                f"{1e3 * worst:.2f} ms){other}; lines taken out "
                f"{len(frame.attrs['hum_lines'])}, of them in the statistic "
                f"{len(frame.attrs['hum_lines_in_statistic'])}")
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
        f"Hum taken out: target {'met' if hummy_met else 'NOT met'} by the hour with 1 N·m of "
        f"50 Hz hum ({hummy_s:.3f} s, {hummy_s / cumsum_s:.1f} x cumsum, "
        f"{hummy_s - full_s:+.3f} s on the same hour's 0.1 N·m). "
        + found_text("50 Hz hum", hummy_df, hummy_found) + ". "
        + found_text("Shaft ripple", shaft_df, shaft_found) + ".",
        "",
    ]
    section = "\n".join(lines)
    print(section)
    print("target met" if met else "target NOT met", file=sys.stderr)
    print("target with hum taken out " + ("met" if hummy_met else "NOT met"), file=sys.stderr)
    if args.write:
        record(section)
    return 0


def record(section: str) -> None:
    """Replace the Events section of RESULTS.md (up to the next ``## ``), nothing else."""
    replace_section("## Events", section)


if __name__ == "__main__":
    sys.exit(main())
