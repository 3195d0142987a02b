"""The validation report: ingest, detect, simulate, validate, then write HTML, JSON and Markdown.

:func:`build_report` runs the whole chain on a campaign and returns a :class:`Report` (every number
in ``.results``, the figures as inline SVG in ``.figures``); :func:`write_report` writes

- ``report.html``: self-contained (inline CSS and SVG, no JavaScript, no URL of any kind);
- ``results.json``: every number and verdict in the report, for programs and tests;
- ``report.md``: the same text in Markdown, with the figures as ``figures/*.svg`` next to it.

Like is compared with like: the measured torque-meter amplitudes against the predicted amplitudes
of the model's torque-meter section (``[compare] torque_meter`` of the bench file), by the same
amplitude definition. The paper's own comparison, the band of a rotor section (``[compare]
driven_rotor``) against the torque-meter readings, is computed the same way and reported apart,
labelled as such; it does not enter the verdict.

What the report reads (recordings from files and folders, manifests, engaging torques, the data's
origin) is in :mod:`toolkit.report_inputs`.
"""

from __future__ import annotations

import datetime as _dt
import importlib.metadata
import os
import platform
import shlex
import shutil
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ingest.recording import file_sha256
from toolkit import __version__
# numbers formatted as the terminal does, and the one default of --n-mc: both live in the light
# CLI modules, whose --help must not wait for this module's imports
from toolkit.text_format import format_value
from toolkit.report_defaults import DEFAULT_N_MC, EXCLUDE_FLAGS
from toolkit.criteria import load_criteria
from toolkit.errors import InputError
from toolkit.report_inputs import (ROOT, check_distinct_runs, data_origin, engaging_torques,
                                   expand_recordings, file_labels, shown_path)
from toolkit.resources import bundled
from toolkit.validation import (paper_deviations, validate, validate_campaign)
from toolkit.validation.assessment import check_metric_paths
from toolkit.validation.orderstats import samples_for_floor
from toolkit.validation.paper import load_reported
from toolkit.validation.results import plain

#: Packages whose versions go into the provenance.
PACKAGES = ("clutchbench", "numpy", "scipy", "pandas", "statsmodels", "matplotlib", "jinja2",
            "pint", "mcap", "pyarrow")
#: Where ``clutchbench report`` writes without ``--out`` (the main job, issue 7). Ignored by git:
#: a committed copy would make the README's first command refuse to overwrite on a fresh clone.
DEFAULT_OUT = Path("reports") / "example"
#: The pages :func:`write_report` writes into its folder, by kind (``figures/`` beside them);
#: ``clutchbench report`` checks these for an earlier report before any work.
REPORT_FILES = {"html": "report.html", "json": "results.json", "md": "report.md"}


# ------------------------------------------------------------------------------------ model
def _mc_column(samples: pd.DataFrame, section: str) -> np.ndarray:
    for name in (section, f"amplitude.{section}", f"amplitude_{section}", f"{section}.amplitude"):
        if name in samples.columns:
            return samples[name].to_numpy(dtype=np.float64)
    raise InputError(f"Monte Carlo samples have no column for section {section!r}; columns: "
                     f"{', '.join(map(str, samples.columns))}")


@dataclass(frozen=True)
class Report:
    """A built report: ``results`` (JSON-safe dict), ``figures`` (name -> inline SVG), and
    ``tables`` for the templates."""

    results: dict
    figures: dict
    tables: dict = field(default_factory=dict)

    @property
    def verdict(self) -> str:
        return self.results["verdict"]


def _worst_verdict(verdicts: Sequence[str]) -> str:
    """A campaign's verdict from its torques' (the report's and the paper comparison's alike):
    REJECT if any rejects, else INCONCLUSIVE if any is, or there are none, else ACCEPT."""
    if "REJECT" in verdicts:
        return "REJECT"
    return "INCONCLUSIVE" if "INCONCLUSIVE" in verdicts or not verdicts else "ACCEPT"


def _versions() -> dict:
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    return out


def _git(repo: Path) -> dict | None:
    if shutil.which("git") is None or not (repo / ".git").exists():
        return None
    try:
        commit = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True,
                                text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip() != ""
    except (subprocess.SubprocessError, OSError):
        return None
    return {"commit": commit, "dirty": dirty}


def _param_files(bp) -> list[Path]:
    files = []
    if bp.params is not None and bp.params.path is not None:
        main = Path(bp.params.path)
        files.append(main)
        for side in ("driving", "driven"):
            rel = bp.params.options.get(f"shafting.{side}")
            if isinstance(rel, str) and (main.parent / rel).is_file():
                files.append(main.parent / rel)
    return files


def _events_table(events: pd.DataFrame, torques: np.ndarray, label: dict) -> list[dict]:
    cols = [c for c in ("file", "event", "onset_time", "peak_time", "pre_level", "amplitude",
                        "amplitude_peak", "amplitude_overshoot", "amplitude_half_pp", "duration",
                        "noise", "snr_db", "frequency", "quality") if c in events.columns]
    rows = []
    for i, (_, r) in enumerate(events[cols].iterrows()):
        row = {c: (label[str(r[c])] if c == "file" else r[c]) for c in cols}
        row["m_in"] = float(torques[i])
        rows.append(plain(row))
    return rows


def _trace_windows(events: pd.DataFrame, recordings: dict, before: float = 0.05,
                   after: float = 0.6) -> tuple[list, list]:
    traces, peaks = [], []
    for _, ev in events.iterrows():
        rec = recordings[ev["file"]]
        t, x = rec.time, rec.torque
        t0 = float(ev["onset_time"])
        sel = (t >= t0 - before) & (t <= t0 + after)
        pre = float(ev.get("pre_level", 0.0))
        traces.append((t[sel] - t0, x[sel] - pre))
        tp = float(ev["peak_time"])
        k = int(np.argmin(np.abs(t - tp)))
        peaks.append((tp - t0, float(x[k] - pre)))
    return traces, peaks


def _unresolved(assessed: list[dict], n_mc: int) -> list[dict]:
    """The required criteria the data did not decide (toolkit.criteria), per engaging torque
    and comparison: passed at their Monte Carlo floor (``by`` "monte_carlo", with the ``--n-mc``
    that would decide an order statistic's), or a bound whose interval reaches both sides of it
    (``by`` "uncertainty": more trials decide it)."""
    out = []
    for c in assessed:
        for section in ("like_with_like", "paper"):
            for o in c[section].criteria.outcomes:
                if not (o.unresolved and o.required):
                    continue
                need = (samples_for_floor(c["n"], o.floor_needed)
                        if o.unresolved_by == "monte_carlo"
                        and o.metric.startswith("order_statistics.") else None)
                out.append({"m_in": c["m_in"], "section": section, "criterion": o.id,
                            "metric": o.metric, "value": o.value, "floor": o.floor,
                            "floor_needed": o.floor_needed, "n_mc": int(n_mc),
                            "n_mc_needed": need, "by": o.unresolved_by,
                            "fail_metric": o.fail_metric, "fail_value": o.fail_value,
                            "threshold": o.threshold, "n": int(c["n"])})
    return out


def build_report(recordings: Sequence[str | Path] | None = None, *, params: str | Path | None = None,
                 criteria: str | Path | None = None, n_mc: int = DEFAULT_N_MC, seed: int = 0,
                 m_in: float | None = None, band_points: int = 100, section: str | None = None,
                 paper_section: str | None = None, definition: str | None = None,
                 command: str | None = None, figures: bool = True, progress: bool | None = None,
                 validate_options: dict | None = None,
                 exclude_flags: Sequence[str] = EXCLUDE_FLAGS,
                 uncertain: Mapping[str, Any] | None = None,
                 read_options: Mapping[str, Any] | None = None) -> Report:
    """Run the chain on a campaign and collect every result.

    Parameters
    ----------
    recordings : sequence of paths, optional
        Recording files or directories (default: the bundled 20-trial example campaign).
    params : path, optional
        Bench parameter set (default ``data/params/bench.toml``).
    criteria : path, optional
        Acceptance criteria (default ``data/criteria/default.toml``).
    n_mc : int
        Monte Carlo size per engaging torque (default the CLI's ``--n-mc`` default).
    seed : int
        Seed of the Monte Carlo and of every validation simulation.
    m_in : float, optional, N·m
        Engaging torque of every event (default: from headers / manifest / the bench file).
    band_points : int
        ω_r points of the band (Fig. 9).
    section, paper_section : str, optional
        Model sections compared with the measurement (default ``[compare] torque_meter`` and
        ``[compare] driven_rotor`` of the bench file).
    definition : str, optional
        Amplitude definition (default the bench file's, ``peak``); used for the events too.
    command : str, optional
        Command line recorded in the provenance (default ``sys.argv``).
    figures : bool
        Render the figures (False for ``clutchbench validate``).
    exclude_flags : sequence of str
        Events carrying any of these flags are left out of the validation and listed in
        ``results["excluded_events"]`` with the reason (default :data:`EXCLUDE_FLAGS`; empty to
        keep every event).
    uncertain : mapping, optional
        Parameter spreads drawn per Monte Carlo trial beside φ_r (name -> spread, as
        :func:`toolkit.engagement.montecarlo` takes them, e.g. ``{"c": "lognormal:0.1"}``).
        Default none: the paper states no parameter uncertainty, so the predicted distribution
        is that of φ_r alone. A bench with run-to-run spread of its parameters is judged fairly
        only with its spreads stated here; they are recorded in the results.
    read_options : mapping, optional
        Keyword arguments of :func:`ingest.read` for every recording (``channels``, ``units``,
        ``assume_si``, ``sort``, ``topics``); recorded in the results' provenance.
    """
    import ingest
    from ingest.events import detect_campaign
    from ingest.formats import read
    from toolkit import engagement

    timings: dict[str, float] = {}
    clock = time.perf_counter()

    def lap(name: str) -> None:
        nonlocal clock
        now = time.perf_counter()
        timings[name] = now - clock
        clock = now

    if m_in is not None and not (np.isfinite(m_in) and m_in > 0):  # before reading anything
        raise InputError(f"--m-in {m_in:g}: the engaging torque must be a positive number (N·m)")
    paths = expand_recordings(recordings)
    bp = engagement.load_bench_params(params)
    crit = load_criteria(criteria)
    check_metric_paths(crit)  # a misspelled metric is an error now, not after the Monte Carlo
    definition = definition or bp.definition
    section = section or bp.compare.get("torque_meter", "driven.torque_meter")
    paper_section = paper_section or bp.compare.get("driven_rotor", "driven.working_rotor")
    for s in (section, paper_section):
        if s not in bp.section_names:
            raise InputError(f"model section {s!r} unknown; sections: {', '.join(bp.section_names)}")
    unc = {str(k): engagement.parse_uncertainty(v) for k, v in sorted((uncertain or {}).items())}
    lap("setup")

    recs = {}
    for p in paths:
        rec = read(p, **(read_options or {}))
        recs[str(p)] = rec
    check_distinct_runs(recs)
    label = file_labels(recs)  # two run-000.csv: the tables and data issues tell them apart
    lap("read")
    events = detect_campaign(list(recs.values()), definition=definition)
    # detect_campaign names Recording objects by meta["source"]; map back to the paths given
    by_source = {str(r.meta.get("source")): k for k, r in recs.items()}
    events["file"] = [by_source.get(str(f), str(f)) for f in events["file"]]
    # a run whose engagement the detector missed drops out of n; say which, not just how many
    silent = [shown_path(k) for k in recs if k not in set(events["file"].astype(str))]
    flags = [f for f in exclude_flags if f in events.columns]
    flagged = events[flags].fillna(False).astype(bool).to_numpy() if flags else \
        np.zeros((len(events), 0), dtype=bool)
    # an event whose amplitude could not be measured (overshoot of a record that ends inside
    # the window, kept by --keep-flagged) has no number to validate: left out, said why
    no_amp = ~np.isfinite(events["amplitude"].to_numpy(dtype=np.float64))
    bad = flagged.any(axis=1) | no_amp
    reasons = [",".join([f for f, on in zip(flags, row) if on] +
                        ([f"no {definition} amplitude"] if missing else []))
               for row, missing in zip(flagged, no_amp)]
    excluded = [{"file": label[str(r["file"])], "event": int(r["event"]),
                 "onset_time": float(r["onset_time"]), "amplitude": float(r["amplitude"]),
                 "reason": why} for (_, r), why, b in zip(events.iterrows(), reasons, bad) if b]
    events = events[~bad].reset_index(drop=True)
    if len(events) < 3:
        counts = pd.Series([e["reason"] for e in excluded], dtype=object).value_counts()
        extra = (f" ({len(excluded)} more left out: "
                 f"{', '.join(f'{n} {why}' for why, n in counts.items())}"
                 f"{'; --keep-flagged keeps flagged events' if flagged.any() else ''})"
                 if excluded else "")
        raise InputError(f"{len(events)} usable engagement(s) detected in {len(paths)} "
                         f"recording(s){extra}; validation needs at least 3")
    torques, torque_source = engaging_torques(events, recs, bp.m_in, m_in)
    bad_torque = ~(np.isfinite(torques) & (torques > 0))
    if bad_torque.any():  # the model meshes only under a positive engaging torque
        i = int(np.flatnonzero(bad_torque)[0])
        raise InputError(f"{label[str(events['file'].iloc[i])]}, engagement "
                         f"{int(events['event'].iloc[i])}: engaging torque {torques[i]:g} N·m "
                         f"(from {torque_source}) must be a positive number")
    lap("detect")

    # one level per distinct torque, and each event in exactly one (np.isclose to each level
    # put an event into two levels closer than its tolerance, counted in both)
    torques = np.round(torques, 9)
    levels = sorted(set(torques.tolist()))
    counts = {lv: int(np.count_nonzero(torques == lv)) for lv in levels}
    if max(counts.values()) < 3:  # each torque is validated on its own trials
        per = ", ".join(f"{counts[lv]} at {lv:g} N·m" for lv in levels[:6])
        more = f" and {len(levels) - 6} more torques" if len(levels) > 6 else ""
        raise InputError(f"{len(events)} usable engagements in {len(paths)} recording(s), but no "
                         f"engaging torque has 3 or more ({per}{more}, from {torque_source}); "
                         "validation needs at least 3 at one torque (--m-in N·m takes one "
                         "torque for every event)")
    main_m_in = max(levels, key=lambda lv: (counts[lv], -abs(lv - bp.m_in)))
    model: dict[float, dict] = {}
    for lv in levels:
        b = engagement.band(bp, m_in=lv, n=band_points, definition=definition)
        model[lv] = {"band": b}
    lap("band")
    # every torque from the one seed: a torque's prediction is then the same whichever other
    # torques the campaign holds (with seed + level index it moved when one was left out, and
    # seed s's second torque drew what seed s + 1's first did)
    for lv in levels:
        mc = engagement.montecarlo(bp, n=n_mc, seed=seed, m_in=lv, definition=definition,
                                   progress=progress, uncertain=unc)
        model[lv]["mc"] = mc
        model[lv]["samples"] = {s: _mc_column(mc.samples, s) for s in (section, paper_section)}
    lap("montecarlo")
    sims = {"ω_r = 0": engagement.simulate(bp, omega_r=0.0, m_in=main_m_in, definition=definition),
            "ω_r = ω_rmax": engagement.simulate(bp, omega_r=bp.omega_r_max(main_m_in),
                                                m_in=main_m_in, definition=definition)}
    lap("simulate")

    vopts = {"seed": seed, **(validate_options or {})}
    # the lowest rate: a peak sampled at it is under-read the most, so u_D holds for every
    # recording of a campaign of mixed rates (the median held for none of them)
    fs = float(min(r.rate for r in recs.values() if r.rate)) if any(
        r.rate for r in recs.values()) else None
    amps = events["amplitude"].to_numpy(dtype=np.float64)
    conditions = []
    for lv in levels:
        sel = torques == lv
        x = amps[sel]
        if x.size < 3:
            conditions.append({"m_in": lv, "n": int(x.size), "skipped": "fewer than 3 trials"})
            continue
        b = model[lv]["band"]
        like = validate(x, model[lv]["samples"][section], criteria=crit, band=b.range(section),
                        comparison="like_with_like", fs=fs,
                        label=f"torque meter (measured) vs {section} (model), M_in = {lv:g} N·m",
                        **vopts)
        # the paper's comparison is reported for comparability only: no power analysis for it
        # (it would say how many trials tell a rotor's distribution from its alternatives)
        paper = validate(x, model[lv]["samples"][paper_section], criteria=crit,
                         band=b.range(paper_section), comparison="paper", fs=fs,
                         label=f"paper's comparison: torque meter (measured) vs {paper_section} "
                               f"band (model), M_in = {lv:g} N·m", **{**vopts, "power": False})
        conditions.append({"m_in": lv, "n": int(x.size), "like_with_like": like, "paper": paper})
    assessed = [c for c in conditions if "like_with_like" in c]
    campaign = None
    if len(levels) > 1:
        campaign = validate_campaign({lv: (amps[torques == lv], model[lv]["samples"][section])
                                      for lv in levels},
                                     seed=seed)
    unresolved = _unresolved(assessed, n_mc)
    lap("validate")

    reported = load_reported()
    main = next(c for c in assessed if c["m_in"] == main_m_in) if any(
        c["m_in"] == main_m_in for c in assessed) else assessed[0]
    band_main = model[main_m_in]["band"]
    results: dict[str, Any] = {
        "title": "clutchbench validation report",
        "data": data_origin(paths, recs),
        "verdict": _worst_verdict([c["like_with_like"].verdict for c in assessed]),
        "verdict_basis": "like_with_like criteria (measured torque meter vs predicted "
                         f"{section}); worst over engaging torques",
        "paper_comparison_verdict": _worst_verdict([c["paper"].verdict for c in assessed]),
        "unresolved": unresolved,
        "definition": definition,
        "section": section,
        "paper_section": paper_section,
        "main_m_in": main_m_in,
        "m_in_source": torque_source,
        "n_events": int(len(events)),
        "n_recordings": len(paths),
        "recordings_without_events": silent,
        "paper": paper_deviations(reported).to_dict(),
        "conditions": [{k: (v.to_dict() if hasattr(v, "to_dict") else v) for k, v in c.items()}
                       for c in conditions],
        "campaign": campaign.to_dict() if campaign is not None else None,
        "model": {
            "omega_r_max": band_main.omega_r_max,
            "band": {s: list(band_main.range(s)) for s in band_main.amplitudes},
            "band_at_0": {s: float(v[0]) for s, v in band_main.amplitudes.items()},
            "band_at_max": {s: float(v[-1]) for s, v in band_main.amplitudes.items()},
            "spline_peak": {k: float(s.spline_peak) for k, s in sims.items()},
            "t1": {k: float(s.t1) for k, s in sims.items()},
            "t2": {k: float(s.t2) for k, s in sims.items()},
            "n_mc": int(n_mc),
            "mc_seed": int(seed),
            "mc_uncertain": {k: u.to_dict() for k, u in unc.items()},
            "provenance_counts": _provenance_counts(bp),
        },
        "events": _events_table(events, torques, label),
        "excluded_events": plain(excluded),
        "exclude_flags": list(flags),
        "provenance": {},
        "timings": timings,
    }
    figs: dict[str, str] = {}
    if figures:
        figs = _figures(events, recs, sims, model, main, main_m_in, section, paper_section,
                        torques, amps, campaign)
    lap("figures")
    inputs = [{"path": shown_path(p), "sha256": recs[str(p)].meta.get("sha256") or file_sha256(p),
               "format": recs[str(p)].meta.get("format")} for p in paths]
    for p in paths:
        man = p.parent / "manifest.json"
        if man.is_file() and all(i["path"] != shown_path(man) for i in inputs):
            inputs.append({"path": shown_path(man), "sha256": file_sha256(man), "format": "manifest"})
    pfiles = [{"path": shown_path(p), "sha256": file_sha256(p)} for p in _param_files(bp)]
    pfiles.append({"path": shown_path(crit.path), "sha256": crit.sha256})
    rp = bundled("paper", "reported.toml")
    pfiles.append({"path": shown_path(rp), "sha256": file_sha256(rp)})
    results["provenance"] = {
        "inputs": inputs, "parameter_files": pfiles, "seed": int(seed), "n_mc": int(n_mc),
        "read_options": dict(read_options or {}),
        "versions": _versions(), "git": _git(ROOT),
        "command": command if command is not None else " ".join(shlex.quote(a) for a in sys.argv),
        "created_utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "clutchbench": __version__, "platform": f"{platform.system()} {platform.machine()}",
        "ingest_processing": {label[k]: r.meta.get("processing") for k, r in recs.items()},
        "data_issues": {label[k]: r.meta.get("issues") for k, r in recs.items()},
        "uncertainty_inputs": crit.provenance(),
        "ingest_version": getattr(ingest, "__version__", __version__),
    }
    results["timings"]["total"] = float(sum(timings.values()))
    return Report(plain(results), figs)


def _provenance_counts(bp) -> dict:
    out = {"paper": 0, "assumed": 0, "calibrated": 0}
    if bp.params is not None:
        for k in bp.params:
            out[bp.params.get(k).provenance] += 1
    return out


#: Every figure a report can have (``torque_trend`` only for a campaign at several torques):
#: an overwritten report removes those of its folder it does not draw again.
FIGURE_NAMES = ("trials", "spline_torque", "band", "cdf", "cdf_paper", "order_statistics",
                "order_statistics_paper", "power", "torque_trend")


def _figures(events, recs, sims, model, main, main_m_in, section, paper_section, torques, amps,
             campaign) -> dict[str, str]:
    from toolkit import plots

    out = {}
    sel = torques == main_m_in
    ev_main = events[sel]
    traces, peaks = _trace_windows(ev_main, recs)
    model_traces = {}
    for label, s in sims.items():
        step = max(1, int(round(1e-3 / s.dt)))  # drawn at 1 kHz, like the measurement
        t = (s.time - s.t1)[::step]
        x = s.sections[section][::step]
        model_traces[f"{section} {label}"] = (t[t >= -0.05], x[t >= -0.05])
    like = main["like_with_like"]
    paper = main["paper"]
    figs = {
        "trials": plots.trials_figure(traces, peaks, model=model_traces,
                                      title=f"{len(traces)} measured trials at M_in = {main_m_in:g} N·m "
                                            f"and the model's {section}"),
        "spline_torque": plots.spline_torque_figure(
            {k: (s.time, s.spline_torque) for k, s in sims.items()},
            peaks={k: s.spline_peak for k, s in sims.items()}),
        "band": plots.band_figure(model[main_m_in]["band"].omega_r,
                                  {s: model[main_m_in]["band"].amplitudes[s]
                                   for s in (section, paper_section)},
                                  amps[sel], place_on=section),
        "cdf": plots.cdf_figure(amps[sel], model[main_m_in]["samples"][section], area=like.area.d,
                                title=f"Like with like: measured vs predicted {section}"),
        "cdf_paper": plots.cdf_figure(amps[sel], model[main_m_in]["samples"][paper_section],
                                      area=paper.area.d,
                                      title=f"The paper's comparison: measured vs {paper_section}"),
        "order_statistics": plots.order_statistics_figure(like.order_statistics, band=like.band,
                                                          title=f"Extremes of {like.n} trials: "
                                                                f"predicted {section} and measured"),
        "order_statistics_paper": plots.order_statistics_figure(
            paper.order_statistics, band=paper.band,
            title=f"The paper's comparison: extremes against {paper_section}"),
        "power": plots.power_figure(like.power, n_current=like.n),
    }
    if campaign is not None and campaign.trend is not None:
        figs["torque_trend"] = plots.torque_trend_figure(torques, amps, campaign.trend)
    import matplotlib.pyplot as plt

    for k, f in figs.items():
        out[k] = plots.to_svg(f)
        plt.close(f)
    return out


# ------------------------------------------------------------------------------------ writing
def _environment():
    import jinja2

    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(Path(__file__).parent / "templates")),
                             # HTML escaped; Markdown not (its tables would show "&gt;")
                             autoescape=jinja2.select_autoescape(["html", "html.j2"],
                                                                 default_for_string=False),
                             trim_blocks=True, lstrip_blocks=True, undefined=jinja2.StrictUndefined)
    env.filters["num"] = _num
    env.filters["pct"] = lambda x, d=2: "-" if x is None else f"{x:+.{d}f}%"
    env.filters["p"] = lambda x: _num(x, 3)
    return env


def _num(x: Any, digits: int = 4) -> str:
    """A number as the terminal prints it (:func:`toolkit.text_format.format_value`: "-" for
    none or non-finite), a yes/no for a flag."""
    if isinstance(x, bool):
        return "yes" if x else "no"
    return format_value(x, digits)


def render(report: Report, kind: str = "html") -> str:
    """Report text: ``kind`` ``"html"`` (self-contained) or ``"md"``."""
    env = _environment()
    name = {"html": "report.html.j2", "md": "report.md.j2"}[kind]
    return env.get_template(name).render(r=report.results, figures=report.figures)


def write_report(report: Report, out: str | Path, *, force: bool = False) -> dict[str, Path]:
    """Write ``report.html``, ``results.json``, ``report.md`` and ``figures/*.svg`` into ``out``.

    Refuses (FileExistsError) when any of them exists, unless ``force``. Every text is made
    before the first file is written, and each file is written whole or not at all
    (:func:`ingest.atomic.replace_atomically`): a failure leaves no half-written report, which
    would then stand in the way of the next run without ``--force``.
    """
    from ingest.atomic import replace_atomically
    from toolkit.output_files import refuse_overwrite
    from toolkit.text_format import dumps

    out = Path(out)
    paths = {kind: out / name for kind, name in REPORT_FILES.items()}
    for p in paths.values():
        refuse_overwrite(p, force)
    check_out_dir(out)
    texts = {"html": render(report, "html"), "json": dumps(report.results) + "\n",
             "md": render(report, "md")}
    svgs = {out / "figures" / f"{k}.svg": '<svg xmlns="http://www.w3.org/2000/svg" '
            'xmlns:xlink="http://www.w3.org/1999/xlink"' + svg[len("<svg"):] + "\n"
            for k, svg in report.figures.items()}
    (out / "figures").mkdir(parents=True, exist_ok=True)

    def put(path: Path, text: str) -> None:
        replace_atomically(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))

    for path, text in svgs.items():
        put(path, text)
    for kind in ("json", "md", "html"):  # the figures first: the pages refer to them
        put(paths[kind], texts[kind])
    # a figure of the report this one replaces that it does not draw (the torque trend of a
    # campaign at several torques) would stand beside the new pages as if it were theirs;
    # only the report's own figure names are touched
    for name in FIGURE_NAMES:
        stale = out / "figures" / f"{name}.svg"
        if name not in report.figures and stale.is_file():
            stale.unlink()
    return paths


def check_out_dir(out: Path) -> None:
    """A NotADirectoryError naming the file when ``out``, or a folder it would be made in, is a
    file, and an InputError when that folder is not writable (found before any work by the
    CLI, which calls this first)."""
    for p in (out, *out.parents):
        if p.exists():
            if not p.is_dir():
                raise NotADirectoryError(20, "Not a directory (the report folder "
                                         f"{str(out)!r} would lie in it)" if p != out else
                                         "Not a directory (--out must be a directory)", str(p))
            if not os.access(p, os.W_OK | os.X_OK):  # found now, not after the whole chain
                raise InputError(f"{p}: not writable, so the report cannot be written "
                                 f"{'there' if p == out else f'to {out}'}; give --out DIR")
            return
