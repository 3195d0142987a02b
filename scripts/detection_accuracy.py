"""Measure how engagement detection and amplitude measurement degrade with the signal-to-noise
ratio, on labelled synthetic recordings (tests/engagement_traces.py), and write the tables into
docs/detection-accuracy.md (between the ``<!-- accuracy:... -->`` markers).

SNR of an event: ``20 log10(amplitude_peak / noise_rms)``, with ``amplitude_peak`` the true peak
amplitude (max |x - pre| of the noise-free trace) and ``noise_rms`` the RMS of the additive
disturbance at the full 1 kHz bandwidth (white noise and 50 Hz hum together).

    /work/venv/bin/python scripts/detection_accuracy.py            # the full table (~1-2 min)
    /work/venv/bin/python scripts/detection_accuracy.py --quick    # fewer records, no writing
    /work/venv/bin/python scripts/detection_accuracy.py --records 3 --snr 20,25   # print only
    /work/venv/bin/python scripts/detection_accuracy.py --bench-only   # the bundled campaigns
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import engagement_traces as et  # noqa: E402
from engagement_traces import crb_onset, crb_peak, onset_miss_bound  # noqa: E402  (bounds)

from ingest.events import detect_events  # noqa: E402

SNRS = (40.0, 30.0, 25.0, 20.0, 17.0, 14.0, 11.0, 8.0)
#: an event counts as found when a detected onset lies within this of the true one (s)
MATCH = 0.05
EVENTS_PER_RECORD = 8


def noise_for(snr_db: float, rng: np.random.Generator) -> tuple[float, float]:
    """(white noise sigma, peak amplitude) for one record: noise log-uniform in 0.05-2 N·m and
    amplitude in 5-60 N·m (the issue's ranges) where the SNR allows both; the total noise RMS
    (white plus hum of 0.3 sigma amplitude) sets the SNR exactly."""
    ratio = 10 ** (snr_db / 20.0)
    hum_factor = math.sqrt(1.0 + 0.3 ** 2 / 2.0)  # rms of noise + hum per unit sigma
    lo = max(0.05, 5.0 / ratio / hum_factor)
    hi = min(2.0, 60.0 / ratio / hum_factor)
    sigma = math.exp(rng.uniform(math.log(lo), math.log(hi))) if lo < hi else min(lo, 2.0)
    return sigma, sigma * hum_factor * ratio


def crb_share_within(sd_rel: np.ndarray, tol: float) -> float:
    """Share of events whose error would fall within ``tol`` (relative) for an unbiased
    Gaussian estimator at the bound: mean of erf(tol / (sd sqrt 2))."""
    from scipy.special import erf

    return float(np.mean(erf(tol / (np.asarray(sd_rel) * math.sqrt(2.0)))))


def crb_quantile(sd_rel: np.ndarray, q: float = 0.95) -> float:
    """q-quantile of |error| over the events (a mixture of zero-mean Gaussians at the bound)."""
    from scipy.optimize import brentq

    sd_rel = np.asarray(sd_rel)
    return float(brentq(lambda x: crb_share_within(sd_rel, x) - q, 0.0, 20.0 * sd_rel.max()))


def snr_for_target(sd_rel_at: np.ndarray, snr_at: float, tol: float = 0.02,
                   share: float = 0.95) -> float:
    """SNR (dB, this page's definition) at which the bound lets ``share`` of the events fall
    within ``tol``: the bound scales as the noise, 10^(-dSNR / 20)."""
    from scipy.optimize import brentq

    sd = np.asarray(sd_rel_at)
    return float(brentq(lambda d: crb_share_within(sd * 10 ** (-d / 20.0), tol) - share,
                        -40.0, 60.0)) + snr_at


def match(truth: pd.DataFrame, found: pd.DataFrame):
    """Pairs (truth row, found row) by nearest onset within MATCH; unmatched on both sides."""
    pairs, used = [], set()
    for i, t0 in enumerate(truth["onset_time"].to_numpy()):
        if len(found) == 0:
            break
        d = np.abs(found["onset_time"].to_numpy() - t0)
        j = int(np.argmin(d))
        if d[j] <= MATCH and j not in used:
            pairs.append((i, j))
            used.add(j)
    missed = len(truth) - len(pairs)
    false = len(found) - len(used)
    return pairs, missed, false


#: the onset bounds of each true event (record seed, event index) -> (crb_onset, miss bound):
#: the same records for both methods, computed once
_ONSET_BOUNDS: dict = {}


def onset_bounds(key, row, sigma: float) -> tuple[float, float]:
    """(Cramer-Rao bound of the onset, s; two-point bound of P(|onset error| > 5 ms)) of one
    true event, under the start constraints (tests/engagement_traces.py)."""
    if key not in _ONSET_BOUNDS:
        _ONSET_BOUNDS[key] = (crb_onset(row, sigma), onset_miss_bound(row, sigma))
    return _ONSET_BOUNDS[key]


def run(records: int, seed: int = 2026, method: str = "mad", snrs=SNRS) -> pd.DataFrame:
    """One row per true event (and per false event) over the SNR levels ``snrs``."""
    rows = []
    for level, snr in enumerate(SNRS):
        if snr not in snrs:
            continue
        for r in range(records):
            rs = seed + 1000 * level + r
            rng = np.random.default_rng(rs)
            sigma, amp = noise_for(snr, rng)
            trace = et.campaign(EVENTS_PER_RECORD, seed=rs, amplitudes=(amp, amp), noise=sigma,
                                hum=0.3 * sigma, drift=0.5, glitches=5, dropouts=2,
                                spacing=10.0)
            found = detect_events(trace.recording, method=method)
            pairs, missed, false = match(trace.truth, found)
            for i, j in pairs:
                tr, fd = trace.truth.iloc[i], found.iloc[j]
                crb_t0, miss = onset_bounds((rs, i), tr, sigma)
                row = {"snr_db": snr, "record": rs, "found": True,
                       "fit": fd.estimator == "fit",
                       "crb_peak": crb_peak(tr, sigma) / tr.amplitude_peak,
                       "crb_onset": crb_t0, "onset_miss_bound": miss, "sigma": sigma,
                       "jump": tr.jump, "c": tr.c, "scale": tr.scale,
                       "frequency": tr.frequency, "impact": tr.impact,
                       "onset_error": fd.onset_time - tr.onset_time,
                       "sync_error": fd.sync_time - tr.sync_time}
                for d in ("peak", "overshoot", "half_pp"):
                    row[f"err_{d}"] = fd[f"amplitude_{d}"] / tr[f"amplitude_{d}"] - 1.0
                rows.append(row)
            rows += [{"snr_db": snr, "record": rs, "found": False}] * missed
            rows += [{"snr_db": snr, "record": rs, "found": None}] * false
    return pd.DataFrame(rows)


def summarise(raw: pd.DataFrame) -> pd.DataFrame:
    out = []
    for snr, g in raw.groupby("snr_db", sort=False):
        true_events = int((g["found"] == True).sum() + (g["found"] == False).sum())  # noqa: E712
        hit = g[g["found"] == True]  # noqa: E712
        onset_ms = 1e3 * hit["onset_error"].abs()
        peak = 100 * hit["err_peak"].abs()
        out.append({
            "SNR (dB)": f"{snr:g}",
            "events": true_events,
            "miss rate": (g["found"] == False).sum() / max(true_events, 1),  # noqa: E712
            "false / event": (g["found"].isna()).sum() / max(true_events, 1),
            "onset |err| median (ms)": onset_ms.median(),
            "onset |err| p95 (ms)": onset_ms.quantile(0.95),
            "onset |err| max (ms)": onset_ms.max(),
            "onset within 5 ms": (onset_ms <= 5.0).mean(),
            "onset err mean (ms)": 1e3 * hit["onset_error"].mean(),
            "CRB: onset median (ms)": 1e3 * hit["crb_onset"].median(),
            # to 1e-4 %: below that "0" (the bound falls like a Gaussian tail with the SNR)
            "bound: onset miss 5 ms, mean (%)": round(100 * hit["onset_miss_bound"].mean(), 4),
            "bound: onset miss 5 ms, max (%)": round(100 * hit["onset_miss_bound"].max(), 4),
            "peak err mean (%)": 100 * hit["err_peak"].mean(),
            "peak |err| median (%)": peak.median(),
            "peak |err| p95 (%)": peak.quantile(0.95),
            "peak |err| max (%)": peak.max(),
            "peak within 2 %": (peak <= 2.0).mean(),
            "CRB: peak |err| p95 (%)": 100 * crb_quantile(hit["crb_peak"]) if len(hit) else np.nan,
            "CRB: within 2 %": crb_share_within(hit["crb_peak"], 0.02) if len(hit) else np.nan,
            "MSE / CRB": (float(np.mean(hit["err_peak"] ** 2) / np.mean(hit["crb_peak"] ** 2))
                          if len(hit) else np.nan),
            "overshoot |err| p95 (%)": 100 * hit["err_overshoot"].abs().quantile(0.95),
            "half_pp |err| p95 (%)": 100 * hit["err_half_pp"].abs().quantile(0.95),
            "sync |err| p95 (ms)": 1e3 * hit["sync_error"].abs().quantile(0.95),
            "fitted": hit["fit"].astype(float).mean(),
        })
    return pd.DataFrame(out)


def markdown(table: pd.DataFrame) -> str:
    def fmt(v):
        if isinstance(v, str):
            return v
        if isinstance(v, (int, np.integer)):
            return str(v)
        if not np.isfinite(v):
            return "-"
        return f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"

    head = "| " + " | ".join(c.replace("|", "\\|") for c in table.columns) + " |"
    sep = "|" + "|".join("---" for _ in table.columns) + "|"
    lines = [head, sep] + ["| " + " | ".join(fmt(v) for v in row) + " |"
                           for row in table.itertuples(index=False)]
    return "\n".join(lines)


def replace_block(text: str, name: str, body: str) -> str:
    start, end = f"<!-- accuracy:{name}:start -->", f"<!-- accuracy:{name}:end -->"
    pattern = re.compile(re.escape(start) + ".*?" + re.escape(end), re.S)
    if not pattern.search(text):
        raise SystemExit(f"markers {start} ... {end} not found in the document")
    return pattern.sub(lambda _m: f"{start}\n{body}\n{end}", text)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--records", type=int, default=12, help="records per SNR level (8 events each)")
    ap.add_argument("--quick", action="store_true", help="3 records per level, print only")
    ap.add_argument("--snr", type=str, default=None,
                    help="comma-separated SNR levels (dB) of the table to run, print only "
                         "(while iterating, e.g. --snr 20,25)")
    ap.add_argument("--doc", type=Path, default=ROOT / "docs" / "detection-accuracy.md")
    ap.add_argument("--bench-only", action="store_true",
                    help="refresh only the bundled-campaign table (after regenerating data/bench)")
    args = ap.parse_args(argv)
    if args.bench_only:
        text = replace_block(args.doc.read_text(encoding="utf-8"), "bench", bench_table())
        args.doc.write_text(text, encoding="utf-8")
        print(f"wrote the bench table of {args.doc}")
        return 0
    records = 3 if args.quick else args.records
    snrs = SNRS if args.snr is None else tuple(float(v) for v in args.snr.split(","))
    unknown = set(snrs) - set(SNRS)
    if unknown:
        raise SystemExit(f"--snr: no such level {sorted(unknown)}; the table's: {SNRS}")
    print_only = args.quick or args.snr is not None
    tables, raws = {}, {}
    for method in ("mad",) if print_only else ("mad", "sta_lta"):
        raws[method] = run(records, method=method, snrs=snrs)
        tables[method] = summarise(raws[method])
        print(f"method={method}")
        print(tables[method].to_string(index=False))
    crb_text = crb_summary(raws["mad"])
    onset_text = onset_summary(raws["mad"])
    print(crb_text)
    print(onset_text)
    if print_only:
        return 0
    text = args.doc.read_text(encoding="utf-8")
    stamp = (f"_Generated by `python scripts/detection_accuracy.py --records {records}` on "
             f"{dt.date.today().isoformat()}: {len(SNRS)} SNR levels x {records} records x "
             f"{EVENTS_PER_RECORD} engagements, seeds from 2026._")
    text = replace_block(text, "mad", stamp + "\n\n" + markdown(tables["mad"]))
    text = replace_block(text, "sta_lta", markdown(tables["sta_lta"]))
    text = replace_block(text, "bench", bench_table())
    text = replace_block(text, "crb", crb_text)
    text = replace_block(text, "onset", onset_text)
    args.doc.write_text(text, encoding="utf-8")
    print(f"wrote {args.doc}")
    return 0


#: SNR offset of an in-band (10-50 Hz) definition over the full-band one, white noise at 1 kHz:
#: the noise power in 40 Hz of the 500 Hz Nyquist band
IN_BAND_DB = 10.0 * math.log10(500.0 / 40.0)


def crb_summary(raw: pd.DataFrame, at: float = 20.0) -> str:
    """The bound against the issue's "amplitude within 2 % at SNR >= 20 dB", in words and
    numbers (from the MAD run's matched events)."""
    hit = raw[raw["found"] == True]  # noqa: E712
    g = hit[hit["snr_db"] == at]
    if len(g) == 0:
        return "_No matched event at the reference SNR._"
    sd = g["crb_peak"].to_numpy()
    z = (g["err_peak"] / g["crb_peak"]).to_numpy()
    s95 = snr_for_target(sd, at, 0.02, 0.95)
    s99 = snr_for_target(sd, at, 0.02, 0.99)
    reached = [snr for snr, gg in hit.groupby("snr_db")
               if np.quantile(np.abs(gg["err_peak"]), 0.95) <= 0.02]
    lines = [
        f"* At {at:g} dB the Cramer-Rao bound of the `peak` amplitude is {100 * np.median(sd):.2f} % "
        f"(median over {len(g)} events; {100 * sd.min():.2f}-{100 * sd.max():.2f} %): an unbiased "
        f"estimator at the bound has {100 * crb_share_within(sd, 0.02):.0f} % of the events within "
        f"2 % and a p95 of {100 * crb_quantile(sd):.1f} %. The estimator's errors in units of the "
        f"bound (z = error / bound): mean {z.mean():+.2f}, standard deviation {z.std(ddof=1):.2f} "
        f"(0 and 1 for an efficient unbiased estimator), MSE / CRB "
        f"{np.mean(g['err_peak'] ** 2) / np.mean(sd ** 2):.2f}.",
        f"* The bound lets 95 % of the events fall within 2 % from {s95:.1f} dB, 99 % from "
        f"{s99:.1f} dB (the {at:g} dB events' bounds scaled with the noise). The estimator's p95 "
        f"is within 2 % at " + (", ".join(f"{v:g}" for v in sorted(reached, reverse=True))
                                 or "no level") + " dB in the table.",
        f"* Under an in-band SNR (noise counted in 10-50 Hz only, +{IN_BAND_DB:.1f} dB for white "
        f"noise) the same events would read {at + IN_BAND_DB:.1f} dB, and the bound's 95 % "
        f"level {s95 + IN_BAND_DB:.1f} dB.",
    ]
    return "\n".join(lines)


def _corner_row(jump: float, c: float, frequency: float, impact: float) -> pd.Series:
    """The truth row of one engagement of the generator with this shape (its amplitude does
    not matter: the bounds are computed at a given SNR)."""
    shape = pd.DataFrame({"amplitude": [10.0], "frequency": [frequency], "impact": [impact],
                          "level_fraction": [0.4], "jump": [jump], "c": [c], "sign": [1.0]})
    return et.engagement_trace([1.0004], shape, duration=3.0, speeds=False).truth.iloc[0]


def _white_sigma(peak: float, snr_db: float) -> float:
    """The white-noise sigma of a record of this page's SNR (noise plus 0.3-sigma hum)."""
    return peak / 10 ** (snr_db / 20.0) / math.sqrt(1.0 + 0.3 ** 2 / 2.0)


#: engagements per corner shape in onset_summary's detector run
CORNER_EVENTS = 16


def corner_errors(jump: float, c: float, frequency: float, impact: float, snr_db: float,
                  seed: int = 9) -> np.ndarray:
    """Onset errors (ms) of the detector on CORNER_EVENTS engagements of one fixed shape at
    ``snr_db`` (10 N·m peak, 10 s apart, white noise and 0.3-sigma hum as in the table)."""
    rng = np.random.default_rng(seed)
    shapes = et.random_shapes(CORNER_EVENTS, rng, (10.0, 10.0))
    shapes["frequency"], shapes["impact"], shapes["jump"], shapes["c"] = (frequency, impact,
                                                                          jump, c)
    onsets = 5.0 + 10.0 * np.arange(CORNER_EVENTS) + rng.uniform(0.0, 1e-3, CORNER_EVENTS)
    sigma = _white_sigma(10.0, snr_db)
    trace = et.engagement_trace(onsets, shapes, duration=10.0 * CORNER_EVENTS + 2.0,
                                noise=sigma, hum=0.3 * sigma, seed=seed)
    found = detect_events(trace.recording)
    pairs, _, _ = match(trace.truth, found)
    return np.array([1e3 * (found.onset_time.iloc[j] - onsets[i]) for i, j in pairs])


def onset_summary(raw: pd.DataFrame, at: float = 20.0) -> str:
    """The onset against the issue's "within 5 ms at SNR >= 20 dB": the estimator, the
    Cramer-Rao bound and the two-point bound, in words and numbers (from the MAD run)."""
    from scipy.special import erf

    hit = raw[raw["found"] == True]  # noqa: E712
    g = hit[hit["snr_db"] == at]
    if len(g) == 0:
        return "_No matched event at the reference SNR._"
    err = 1e3 * g["onset_error"].to_numpy()
    crb = 1e3 * g["crb_onset"].to_numpy()
    miss = g["onset_miss_bound"].to_numpy()
    slow = g[1e3 * g["crb_onset"] > 2.5]
    free = np.array([onset_miss_bound(r, r.sigma, constrained=False)
                     for r in g.assign(onset_time=1.0004).itertuples(index=False)])
    lines = [
        f"* At {at:g} dB, {int(np.sum(np.abs(err) <= 5.0))} of {len(g)} onsets are within 5 ms "
        f"(mean error {err.mean():+.2f} ms, worst {err[np.argmax(np.abs(err))]:+.1f} ms).",
        f"* Cramer-Rao bound of the onset (`crb_onset`; jump held, exact for a start from rest): "
        f"median {np.median(crb):.2f} ms over these events ({crb.min():.2f}-{crb.max():.1f} ms); "
        + (f"{len(slow)} of them above 2.5 ms (where an unbiased Gaussian estimator at the bound "
         f"misses 5 ms more than 5 % of the time), all with a small initial slope "
         f"(c {slow['c'].max():.2f} or less, of the generator's 0-0.5; jumps "
         f"{(slow['jump'] * slow['scale'] / slow['sigma']).min():.1f}-"
         f"{(slow['jump'] * slow['scale'] / slow['sigma']).max():.1f} noise sigmas, which the "
         f"bound leaves out: a jump pins the onset to its sample the more, the larger it is); "
         f"the estimator's errors there {1e3 * slow['onset_error'].abs().max():.1f} ms at most."
         if len(slow) else "none of them above 2.5 ms (where an unbiased Gaussian estimator at "
         "the bound misses 5 ms more than 5 % of the time)."),
    ]
    corner = []
    for jump, c in ((0.0, 0.1), (0.0, 0.0)):
        for f in (10.0, 20.0):
            row = _corner_row(jump, c, f, 0.2)
            sigma = _white_sigma(row.amplitude_peak, at)
            sd = crb_onset(row, sigma)
            p_crb = 1.0 - float(erf(0.005 / (sd * math.sqrt(2.0)))) if np.isfinite(sd) else 1.0
            corner.append((jump, c, f, 1e3 * sd, p_crb, onset_miss_bound(row, sigma),
                           corner_errors(jump, c, f, 0.2, at)))
    lines.append(
        "* The slowest starts of the generator's range, at " f"{at:g} dB (0.2 s impact; the "
        f"detector on {CORNER_EVENTS} such engagements, noise and hum as in the table): "
        + "; ".join(f"jump {j:g}, c {c:g}, {f:g} Hz: CRB "
                    + (f"{sd:.1f} ms (unbiased at the bound: {100 * p:.0f} % beyond 5 ms)"
                       if sd < 1e3 else "infinite (zero initial slope: a shift of the onset is, to "
                       "first order, a change of the slope)")
                    + f", two-point bound {100 * m:.2g} %; detector {int(np.sum(np.abs(e) <= 5))}"
                    f" of {len(e)} within 5 ms, mean error {e.mean():+.1f} ms"
                    for j, c, f, sd, p, m, e in corner)
        + ". The two-point bound (`onset_miss_bound`) holds for any estimator, biased or not: on "
        "such an engagement or on its look-alike 10 ms away, 5 ms is missed at least that often."
        " So 'every onset within 5 ms at 20 dB' cannot hold over the issue's whole range of "
        "shapes; the table's random events rarely come that close to the corner.")
    lines.append(
        f"* The same two-point bound on the {len(g)} events at {at:g} dB: mean "
        f"{100 * miss.mean():.2g} %, max {100 * miss.max():.2g} % with the start constraints the detector uses; without them "
        f"(any free start may be the look-alike) mean {100 * free.mean():.1f} %, max "
        f"{100 * free.max():.0f} %: an estimator for that wider class (an early onset followed "
        "by a fall, or a jump against the step, allowed) misses 5 ms at least that often on "
        "these events or their look-alikes, whatever it does.")
    return "\n".join(lines)


def bench_expected(folder: Path) -> pd.DataFrame:
    """The manifest's engagements of one bundled campaign: file, onset, sync and the true
    amplitudes (``meter``: torque at the meter; ``meter_sensed``: after its bandwidth)."""
    manifest = json.loads((folder / "manifest.json").read_text(encoding="utf-8"))
    rows = []
    for e in manifest["engagements"]:
        row = {"file": str(folder / e["file"]), "onset_time": e["onset_time"],
               "sync_time": e.get("sync_time")}
        for group in ("meter", "meter_sensed"):
            for d, v in e.get("amplitudes", {}).get(group, {}).items():
                row[f"{group}.{d}"] = v
        rows.append(row)
    return pd.DataFrame(rows)


def bench_compare(folder: Path) -> dict:
    """Run detect_campaign on one bundled campaign and compare with its manifest."""
    from ingest.events import detect_campaign

    expected = bench_expected(folder)
    files = list(dict.fromkeys(expected["file"]))
    found = detect_campaign(files)
    n_true = n_missed = n_false = n_false_flagged = 0
    onset, sync, peak_sensed, peak_meter = [], [], [], []
    for f in files:
        tr = expected[expected["file"] == f].reset_index(drop=True)
        fd = found[found["file"] == f].reset_index(drop=True)
        pairs, missed, false = match(tr, fd)
        n_true += len(tr)
        n_missed += missed
        n_false += false
        matched = {j for _, j in pairs}
        n_false_flagged += int(sum(bool(fd.no_sync[j]) for j in range(len(fd))
                                   if j not in matched))
        for i, j in pairs:
            onset.append(abs(fd.onset_time[j] - tr.onset_time[i]))
            if tr.sync_time[i] is not None and np.isfinite(fd.sync_time[j]):
                sync.append(abs(fd.sync_time[j] - tr.sync_time[i]))
            if "meter_sensed.peak" in tr:
                peak_sensed.append(fd.amplitude_peak[j] / tr["meter_sensed.peak"][i] - 1)
            if "meter.peak" in tr:
                peak_meter.append(fd.amplitude_peak[j] / tr["meter.peak"][i] - 1)
    q = (lambda v, p: float(np.quantile(np.abs(v), p)) if len(v) else float("nan"))
    return {"campaign": folder.name, "files": len(files), "events": n_true, "missed": n_missed,
            "false": n_false, "of them flagged no_sync": n_false_flagged,
            "onset |err| max (ms)": 1e3 * max(onset, default=float("nan")),
            "sync |err| max (ms)": 1e3 * max(sync, default=float("nan")),
            "peak vs meter_sensed |err| median (%)": 100 * q(peak_sensed, 0.5),
            "peak vs meter_sensed |err| max (%)": 100 * q(peak_sensed, 1.0),
            "peak vs meter |err| median (%)": 100 * q(peak_meter, 0.5)}


def bench_table() -> str:
    """Accuracy on the bundled example campaigns (data/bench/*/manifest.json), when present."""
    folders = sorted(p.parent for p in (ROOT / "data" / "bench").glob("*/manifest.json"))
    if not folders:
        return "_No bundled campaign in data/bench/ when this was generated._"
    return markdown(pd.DataFrame([bench_compare(f) for f in folders]))


if __name__ == "__main__":
    sys.exit(main())
