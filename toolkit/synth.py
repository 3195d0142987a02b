"""Simulated bench campaigns with labels: the toolkit's example data (SIMULATED, not measured).

No bench recordings of SSS-clutch engagements are public, so the example campaigns in
``data/bench/`` come from a simulated bench. Testing a model against data that the same model
produced with the same parameters would prove nothing, so the simulated bench departs from the
reference model in stated ways (every one listed in ``docs/example-data.md``):

* **Parameters drawn per trial** around the bundled set (:data:`DEFAULT_SPREADS`: friction
  coefficients, dashpot coefficient, shaft damping, stiffness of the torque-meter section, the
  driving inertia; log-normal with the stated relative spreads), through
  :meth:`toolkit.params.ParameterSet.with_values`.
* **Motor torques** scatter around their set points (``BenchTruth.torque_sd``).
* **End-stop contact at full travel**: the reference model removes the relative speed left at
  t2 by a rigid, instantaneous lock-up whose impulse it does not put into the spline torque; the
  bench passes a drawn share of that impulse to both shaft lines as a half-sine pulse of a drawn
  contact time at t2 (the dashpot's oil film takes the rest).
* **Motor torque ripple** of the working and load motors (order ``ripple_order`` per revolution,
  ``ripple_fraction`` of their rated torques, random phases) on the driven shaft line.
* **The torque meter's finite bandwidth** and the rest of the measurement chain
  (:mod:`toolkit.daq`).
* **A bench cycle**: before the ratchet-pawl contact the driving side accelerates freely through
  the driven speed and turns on by the drawn relative angle φ_r (uniform on [0, φ_rmax], Eq. (18),
  so ω_r² is uniform, ω_r = sqrt(2 M_in φ_r / J_in), Eq. (19)); in a recording that holds several
  engagements the torque is taken off again by a raised-cosine release between them.

Everything at the torque meter comes from running the model code: the meshing and both shaft
lines through :func:`toolkit.engagement.simulate` with the drawn parameters, the end-stop pulse
and the ripple through :func:`toolkit.newmark.newmark` on the same shaft lines; nothing is typed
in. The labels (``manifest.json``) give, per engagement, the file, the true impact onset, φ_r and
ω_r, the drawn parameters, the true amplitudes before sensor effects (by
:func:`ingest.amplitude.amplitude`, with the definition and windows recorded), the seed and the
command that regenerates the campaign bit for bit.

Randomness: one :class:`numpy.random.SeedSequence` per campaign seed; engagement ``j`` draws from
``SeedSequence(seed, spawn_key=(0, j))`` and the DAQ of file ``f`` from
``SeedSequence(seed, spawn_key=(1, f))``, so any file can be regenerated alone
(``simulate_campaign(..., only=[f])``).

The departures and one engagement on the bench are in :mod:`toolkit.synth_bench`; this module
builds the recordings (sensor chain, files, labels) and the campaign, and re-exports
:class:`Spread`, :data:`DEFAULT_SPREADS`, :class:`BenchTruth` and :func:`engagement_draws`.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import secrets
import shlex
import shutil
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import scipy

from ingest.amplitude import amplitude
from toolkit.daq import SensorChain, data_sha256, to_recording
from toolkit.errors import InputError
from toolkit.report_inputs import RECORDING_SUFFIXES, says_simulated
from toolkit.synth_bench import (DEFAULT_SPREADS, FINE_DT, BenchTruth, SimulatedEngagement, Spread,
                                 draw_engagement, engagement_draws, load_bench, meter_section,
                                 motor_ripple, read_sign, run_engagement)

#: Name and version of the generator, written into every manifest. Bump the version whenever a
#: change alters the bytes written for the same seed.
GENERATOR = "toolkit.synth"
GENERATOR_VERSION = "1.2"
#: The write stamp recorded in every MCAP file's processing trail (with the file's bare name as
#: its path), in place of the wall-clock time and the output path: so a campaign regenerates
#: byte for byte wherever it is written. Deliberately not a plausible time.
MCAP_TRAIL = {"at": "1970-01-01T00:00:00+00:00"}

#: CSV dialects used in turn across the files of a campaign (ingest.write_csv).
CSV_DIALECTS = ("plain", "semicolon_decimal_comma", "header")

FORMATS = ("csv", "mcap", "both")

#: Definition of the labelled amplitudes (ingest.amplitude) and their windows, s.
AMPLITUDE_DEFINITION = "peak"
AMPLITUDE_WINDOW = 0.5  # from the true onset; the events detector's default window
PRE_WINDOW = 0.1  # mean of the truth over [onset - 0.1, onset) is the pre level
POST_WINDOW = 0.15  # mean over the last 0.15 s of the window is the post level



#: The bundled campaigns: name -> the options that regenerate them (see docs/example-data.md).
PRESETS: dict[str, dict[str, Any]] = {
    "paper-20": {"trials": 20, "m_in": [6.0], "m_t": 12.0, "seed": 20260612, "format": "both",
                 "engagements_per_file": 1},
    "multi-torque": {"trials": 4, "m_in": [3.0, 4.5, 6.0, 7.5, 9.0], "m_t": 12.0,
                     "seed": 20260613, "format": "csv", "engagements_per_file": 2},
}


@dataclass(frozen=True)
class Campaign:
    """A simulated campaign on disk: its directory and its manifest.

    Attributes
    ----------
    path : pathlib.Path
        The campaign directory.
    manifest : dict
        The content of ``manifest.json``.
    """

    path: Path
    manifest: dict = field(repr=False)

    @property
    def manifest_path(self) -> Path:
        return self.path / "manifest.json"

    @property
    def files(self) -> list[Path]:
        """Every recording file, in order (CSV and MCAP of the same run both listed)."""
        return [self.path / name for f in self.manifest["files"] for name in f["names"]]

    @property
    def seed(self) -> int:
        return int(self.manifest["seed"])

    @property
    def command(self) -> str:
        return self.manifest["command"]

    def to_dict(self) -> dict:
        return self.manifest

    def to_frame(self) -> pd.DataFrame:
        """One row per engagement: file, onset, φ_r, ω_r, amplitudes (flattened), set points."""
        rows = []
        for e in self.manifest["engagements"]:
            row = {k: v for k, v in e.items() if not isinstance(v, (dict, list))}
            row["files"] = ",".join(e["files"])
            for group, amps in e["amplitudes"].items():
                for name, value in amps.items():
                    row[f"amplitude.{group}.{name}"] = value
            for key, p in e["parameters"].items():
                row[f"param.{key}"] = p["value_si"]
            rows.append(row)
        return pd.DataFrame(rows)


def load_campaign(path: str | Path) -> Campaign:
    """Open a campaign directory (or its ``manifest.json``) written by :func:`simulate_campaign`."""
    path = Path(path)
    if path.is_dir():
        path = path / "manifest.json"
    if not path.exists():
        raise FileNotFoundError(f"{path}: no campaign manifest")
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not a JSON manifest ({exc})") from exc
    if manifest.get("generator", {}).get("name") != GENERATOR:
        raise InputError(f"{path}: not written by {GENERATOR}")
    return Campaign(path=path.parent, manifest=manifest)


def bundled_campaign(name: str) -> Campaign:
    """One of the bundled campaigns (``"paper-20"``, ``"multi-torque"``) in ``data/bench/``."""
    from toolkit.resources import bundled

    if name not in PRESETS:
        raise InputError(f"no bundled campaign {name!r}; bundled: {sorted(PRESETS)}")
    return load_campaign(bundled("bench", name))


def _raised_cosine_off(t: np.ndarray, start: float, width: float) -> np.ndarray:
    """1 before ``start``, 0 after ``start + width``, a raised cosine between."""
    s = np.clip((t - start) / width, 0.0, 1.0)
    return 0.5 * (1.0 + np.cos(np.pi * s))


# ----------------------------------------------------------------------------- one recording
def _window_amplitudes(t: np.ndarray, x: np.ndarray, onset: float) -> dict[str, float]:
    """The three amplitude definitions of ``x`` over the labelled window (module constants)."""
    pre_mask = (t >= onset - PRE_WINDOW) & (t < onset)
    win = (t >= onset) & (t <= onset + AMPLITUDE_WINDOW)
    xw = x[win]
    pre = float(np.mean(x[pre_mask]))
    post = float(np.mean(xw[t[win] >= onset + AMPLITUDE_WINDOW - POST_WINDOW]))
    out = {d: float(amplitude(xw, d, pre=pre, post=post)) for d in ("peak", "overshoot",
                                                                    "half_pp")}
    out.update(pre_level=pre, post_level=post,
               peak_time=float(t[win][np.argmax(np.abs(xw - pre))]))
    return out


def _build_file(f: int, engs: list[SimulatedEngagement], truth: BenchTruth, chain: SensorChain,
                seed: int, header: dict):
    """Assemble the truth of one recording on the fine grid, record it, and label it."""
    from toolkit.daq import record

    dt = FINE_DT
    # place the engagements: sync, contact (on the fine grid), onset, hold, release
    start = 0.0
    last = len(engs) - 1
    for k, e in enumerate(engs):
        d = e.draws
        e.sync = start + d["pre_time"]
        e.i_contact = int(math.ceil((e.sync + d["omega_r"] * d["J_in"] / d["m_in"]) / dt))
        e.contact = e.i_contact * dt
        e.sync = e.contact - d["omega_r"] * d["J_in"] / d["m_in"]
        d["sync_time"] = e.sync
        d["contact_time"] = e.contact
        d["onset_time"] = e.contact + d["t1_model"]
        d["t2_time"] = e.contact + d["t2_model"]
        d["hold_end"] = d["onset_time"] + truth.hold_time
        start = d["hold_end"] + (truth.release_time if k < last else 0.0)
    n = int(round(start / dt)) + 1
    t = dt * np.arange(n)

    file_rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2, f)))
    ripple, ripple_info = motor_ripple(engs[0].bp, t, truth, file_rng)
    sections = {k: v.copy() for k, v in ripple.items()}
    for key in engs[0].res.sections:
        sections.setdefault(key, np.zeros(n))
    drive = np.zeros(n)
    driven = np.zeros(n)
    weight_prev_off = np.zeros(n)  # 1 - (weight of the previous engagements)
    for k, e in enumerate(engs):
        res, d = e.res, e.draws
        off = (_raised_cosine_off(t, d["hold_end"], truth.release_time) if k < last
               else np.ones(n))
        on = 1.0 - weight_prev_off if k else np.ones(n)
        w = on * off
        weight_prev_off = off
        i0, m = e.i_contact, len(res.time)
        seg = slice(i0, min(n, i0 + m))
        length = seg.stop - seg.start
        fade = off[seg]
        for key, v in res.sections.items():
            sections[key][seg] += (v[:length] + e.stop[key][:length]) * fade
        # speeds of this engagement over the whole file, blended by its weight
        mr = res.meshing
        tau = t - e.contact
        ev = mr.evaluate(np.clip(tau, 0.0, res.time[-1]))
        slope_in = d["m_in"] / d["J_in"]
        w_in = np.where(tau < 0, mr.omega_in[0] + slope_in * tau, ev["omega_in"])
        w_s = np.where(tau < 0, mr.omega_s[0], ev["omega_s"])
        late = tau > res.time[-1]
        if late.any():
            g = (ev["omega_s"][~late][-1] - mr.evaluate(np.array([res.time[-1] - 0.1]))
                 ["omega_s"][0]) / 0.1
            w_in = np.where(late, ev["omega_in"] + g * (tau - res.time[-1]), w_in)
            w_s = np.where(late, ev["omega_s"] + g * (tau - res.time[-1]), w_s)
        drive += w * w_in
        driven += w * w_s

    sign = read_sign(engs[0].bp)
    meter_key = meter_section(engs[0].bp)
    meter_true = sign * sections[meter_key]
    # no glitch or dropout from before the synchronisation to after the end-stop contact's
    # response (t2 can come well over the detector's 0.5 s window after the onset)
    protect = [(min(e.sync, e.draws["onset_time"] - 0.6) - 0.05,
                min(e.draws["hold_end"], max(e.draws["onset_time"] + 0.6,
                                             e.draws["t2_time"] + 0.3)))
               for e in engs]
    daq_rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(1, f)))
    out = record(t, meter_true, drive, driven, daq_rng, chain=chain, protect=protect)

    labels = []
    compare = dict(engs[0].bp.compare)
    rotor_keys = [v for k, v in compare.items() if k != "torque_meter" and v in sections]
    for e in engs:
        d = e.draws
        onset = d["onset_time"]
        amps = {"meter": _window_amplitudes(t, meter_true, onset),
                "meter_sensed": _window_amplitudes(t, out.meter, onset)}
        for key in rotor_keys:
            amps[key] = _window_amplitudes(t, sections[key], onset)
        amps["model"] = {k: float(v) for k, v in e.res.amplitudes(AMPLITUDE_DEFINITION).items()}
        labels.append(amps)
    return t, out, meter_true, labels, ripple_info, float(np.std(sign * ripple[meter_key]))


# ----------------------------------------------------------------------------------- campaign
def _layout(trials: int, m_in: Sequence[float], per_file: int) -> list[list[tuple[int, float]]]:
    """Files as lists of (engagement index, engaging torque): torques in turn, trials each."""
    files, j = [], 0
    for m in m_in:
        idx = list(range(j, j + trials))
        j += trials
        for a in range(0, trials, per_file):
            files.append([(i, float(m)) for i in idx[a:a + per_file]])
    return files


def _command(out_dir, trials, m_in, m_t, seed, fmt, per_file, params_label, preset) -> str:
    if preset is not None:
        return f"clutchbench synth --preset {preset} --out data/bench/{preset} --force"
    parts = ["clutchbench", "synth", "--out", str(out_dir), "--trials", str(trials), "--m-in",
             *[repr(float(m)) for m in m_in], "--m-t", repr(float(m_t)), "--seed", str(seed),
             "--format", fmt, "--engagements-per-file", str(per_file)]
    if params_label and params_label != "data/params/bench.toml":
        parts += ["--params", params_label]
    return shlex.join(parts) + " --force"


def simulate_campaign(out_dir: str | Path, *, trials: int = 20, m_in: float | Sequence[float] = 6.0,
                      m_t: float = 12.0, seed: int = 20260612, format: str = "csv",
                      engagements_per_file: int = 1, params=None, force: bool = False,
                      only: Sequence[int] | None = None, chain: SensorChain = SensorChain(),
                      truth: BenchTruth = BenchTruth(), name: str | None = None,
                      preset: str | None = None) -> Campaign:
    """Simulate a bench campaign of rapid engagements and write its recordings and manifest.

    Parameters
    ----------
    out_dir : str or Path
        Campaign directory (created). Holds ``run-NNN.csv`` / ``run-NNN.mcap`` and
        ``manifest.json``.
    trials : int
        Engagements per engaging torque.
    m_in : float or sequence of float, N·m
        Engaging-motor set torque(s) (paper: 6 N·m); with several, ``trials`` each, in turn.
    m_t : float, N·m
        Working-motor set torque (paper: 12 N·m).
    seed : int
        Campaign seed (see the module docstring for how it is split).
    format : {"csv", "mcap", "both"}
        CSV files rotate through the dialects of :data:`CSV_DIALECTS` by file index.
    engagements_per_file : int
        Engagements in one long recording (released in between, as a bench that engages and
        disengages repeatedly).
    params : path or ParameterSet, optional
        Bench parameter file (default ``data/params/bench.toml``).
    force : bool
        Overwrite an existing campaign (its listed files are replaced, once the new campaign
        is complete: on a failure the folder is as it was); without it an existing manifest or
        recording is a :class:`FileExistsError`.
    only : sequence of int, optional
        Write only these file indices (each depends on its own seeds only); the manifest then
        lists only them.
    chain, truth : SensorChain, BenchTruth
        The measurement chain and the bench's departures from the model.
    name, preset : str, optional
        Campaign name (default the directory name); ``preset`` marks a bundled campaign (its
        regeneration command is written in the canonical form).

    Returns
    -------
    Campaign
    """
    from tqdm import tqdm

    from ingest import write_csv, write_mcap
    from ingest.atomic import replace_atomically

    if format not in FORMATS:
        raise InputError(f"format {format!r}: choose one of {FORMATS}")
    m_list = [float(m_in)] if np.ndim(m_in) == 0 else [float(m) for m in m_in]
    if not m_list or any(not (m > 0 and math.isfinite(m)) for m in m_list):
        raise InputError(f"engaging torque(s) must be positive numbers, got {m_in!r}")
    if not (m_t > 0 and math.isfinite(m_t)):
        raise InputError(f"working torque must be a positive number, got {m_t!r}")
    if int(trials) < 1 or int(engagements_per_file) < 1:
        raise InputError("trials and engagements_per_file must be at least 1")
    trials, per_file, seed = int(trials), int(engagements_per_file), int(seed)
    out_dir = Path(out_dir)
    manifest_path = out_dir / "manifest.json"
    layout = _layout(trials, m_list, per_file)
    wanted = range(len(layout)) if only is None else sorted(set(int(i) for i in only))
    if any(i < 0 or i >= len(layout) for i in wanted):
        raise InputError(f"only={list(only)}: file indices run from 0 to {len(layout) - 1}")
    exts = {"csv": ("csv",), "mcap": ("mcap",), "both": ("csv", "mcap")}[format]
    names = {f: [f"run-{f:03d}.{x}" for x in exts] for f in wanted}
    targets = [manifest_path] + [out_dir / nm for f in wanted for nm in names[f]]
    if not force:
        for p in targets:
            if p.exists():
                raise FileExistsError(f"{p} exists; pass force=True (--force) to overwrite it")
    _refuse_foreign_recordings(out_dir, manifest_path, targets)
    ps, line_ps, params_label = load_bench(params)
    if out_dir.exists() and not out_dir.is_dir():
        raise NotADirectoryError(f"{out_dir}: a file, not a campaign folder")
    # the earlier campaign's runs go when the new one is complete (its manifest lists them)
    replaced = _listed_runs(manifest_path) if force else []
    with _staged(out_dir, replaced) as staging:
        name = name or preset or out_dir.name
        files_meta, engagements_meta = [], []
        bar = tqdm(total=sum(len(layout[f]) for f in wanted), desc=f"synth {name}",
                   unit="engagement", disable=None)
        for f in wanted:
            engs = []
            for j, m in layout[f]:
                e = draw_engagement(j, m, m_t, ps, line_ps, truth, seed)
                run_engagement(e, truth)
                engs.append(e)
                bar.update(1)
            header = {"data": "SIMULATED by toolkit.synth (not a measurement)", "campaign": name,
                      "run": f, "generator": f"{GENERATOR} {GENERATOR_VERSION}", "seed": seed,
                      "m_in_set": layout[f][0][1], "m_t_set": float(m_t)}
            t, out, meter_true, labels, ripple_info, ripple_rms = _build_file(
                f, engs, truth, chain, seed, header)
            rec = to_recording(out, header)
            dialect = CSV_DIALECTS[f % len(CSV_DIALECTS)]
            sha = {}
            for nm in names[f]:
                path = staging / nm
                if nm.endswith(".csv"):
                    write_csv(rec, path, dialect=dialect, force=True)
                    sha[nm] = hashlib.sha256(path.read_bytes()).hexdigest()
                else:
                    write_mcap(rec, path, force=True, trail=dict(MCAP_TRAIL, path=nm))
            files_meta.append({
                "run": f, "names": names[f], "csv_dialect": dialect if "csv" in exts else None,
                "sha256": sha, "data_sha256": data_sha256(rec), "samples": int(len(rec.data)),
                "duration": float(rec.duration), "engagements": [e.index for e in engs],
                "defects": out.defects, "clipped_samples": out.clipped,
                "daq": {"offset": out.offset, "slope": out.slope, "hum_phase": out.hum_phase},
                "ripple": ripple_info, "ripple_rms_at_meter": ripple_rms,
                "seed": {"entropy": seed, "daq_spawn_key": [1, f], "bench_spawn_key": [2, f]}})
            for k, (e, amps) in enumerate(zip(engs, labels)):
                d = dict(e.draws)
                row = {"engagement": e.index, "file": names[f][0], "files": names[f], "run": f,
                       "index_in_file": k, "m_in_set": e.m_in_set, "m_t_set": e.m_t_set}
                row.update({key: d.pop(key) for key in (
                    "onset_time", "sync_time", "contact_time", "t2_time", "phi_r", "phi_r_max",
                    "omega_r", "omega_r_max", "m_in", "m_t")})
                row["amplitudes"] = amps
                row.update(d)
                engagements_meta.append(row)
        bar.close()
        command = _command(out_dir, trials, m_list, m_t, seed, format, per_file,
                           params_label.get("path"), preset)
        manifest = {
            "data": "SIMULATED: recordings of a simulated test bench (toolkit.synth), not "
                    "measurements; see docs/example-data.md",
            "campaign": name,
            "generator": {"name": GENERATOR, "version": GENERATOR_VERSION},
            "command": command,
            "seed": seed,
            "options": {"trials": trials, "m_in": m_list, "m_t": float(m_t), "format": format,
                        "engagements_per_file": per_file, "only": None if only is None
                        else list(wanted)},
            "params": params_label,
            "units": {"time": "s", "torque": "N·m", "speed": "rad/s", "angle": "rad",
                      "parameters": "SI (value_si, si_unit)"},
            "amplitude": {"definition": AMPLITUDE_DEFINITION, "window": AMPLITUDE_WINDOW,
                          "pre_window": PRE_WINDOW, "post_window": POST_WINDOW,
                          "groups": {
                              "meter": "true torque at the meter (reading sign: positive when the "
                                       "clutch drives the gearbox), before any sensor effect",
                              "meter_sensed": "the same after the meter's bandwidth only (no noise,"
                                              " drift, range or quantisation)",
                              "model": "the reference model alone with the trial's drawn "
                                       "parameters and omega_r (EngagementResult.amplitudes, "
                                       "from rest, whole simulated span)",
                              "<side>.<section>": "true section torque (model sign) of the rotors "
                                                  "the paper compares"}},
            "sensor_chain": chain.to_dict(),
            "bench_truth": truth.to_dict(),
            "files": files_meta,
            "engagements": engagements_meta,
            "environment": {"python": platform.python_version(), "numpy": np.__version__,
                            "scipy": scipy.__version__, "pandas": pd.__version__},
        }
        text = json.dumps(manifest, indent=1, ensure_ascii=False, allow_nan=False)
        # whole or not at all: a half-written manifest would be a campaign without its labels
        replace_atomically(staging / manifest_path.name,
                           lambda tmp: Path(tmp).write_text(text + "\n", encoding="utf-8"))
    return Campaign(path=out_dir, manifest=manifest)


def _listed_runs(manifest_path: Path) -> list[str]:
    """The recordings the folder's present manifest lists (names inside the folder only; a
    manifest that cannot be read lists none: :func:`_refuse_foreign_recordings` has judged it)."""
    if not manifest_path.exists():
        return []
    try:
        old = json.loads(manifest_path.read_text(encoding="utf-8"))
        return [nm for f in old.get("files", []) for nm in f.get("names", [])
                if isinstance(nm, str) and Path(nm).name == nm]
    except (ValueError, AttributeError, TypeError):
        return []


def _new_sibling(out_dir: Path, role: str) -> Path:
    """A new, empty hidden folder beside ``out_dir`` (same file system: moves are renames),
    made with the umask's mode as ``mkdir`` makes ``out_dir`` (mkdtemp's would be private);
    inside an existing ``out_dir`` where its parent may not be written to (a user's folder in
    a shared one) or lies on another file system (``out_dir`` a mount point, or a link to a
    folder on another disk: a move from beside it is no rename and fails)."""
    beside = not (out_dir.is_dir()
                  and os.stat(out_dir).st_dev != os.stat(out_dir.parent).st_dev)
    for _ in range(100):
        name = f".{out_dir.name}.synth-{role}-{secrets.token_hex(4)}"
        try:
            folder = (out_dir.parent if beside else out_dir) / name
            try:
                folder.mkdir()
            except PermissionError:
                if not (beside and out_dir.is_dir()):
                    raise
                folder = out_dir / name
                folder.mkdir()
        except FileExistsError:
            continue
        return folder
    raise FileExistsError(f"{out_dir.parent}: no free name for a folder beside {out_dir.name}")


@contextmanager
def _staged(out_dir: Path, replaced: list[str]) -> Iterator[Path]:
    """A staging folder beside ``out_dir`` to write a campaign in; its files go into
    ``out_dir`` only when the block completes, replacing the earlier campaign's ``replaced``
    runs and manifest (:func:`_move_in`).

    Run by run into ``out_dir`` itself, a trial the model refused mid-run left the runs written
    so far, and under ``force`` the earlier campaign's manifest listing runs already deleted
    or rewritten. Now a failure leaves ``out_dir`` as it was (or not made, with any parent
    folders made for it), which an InputError says. The cost: the disk holds the new campaign
    beside the earlier one until the move (a few MB for the bundled presets)."""
    made = [p for p in reversed(out_dir.parents) if not p.exists()]
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    staging = _new_sibling(out_dir, "new")
    try:
        yield staging
    except BaseException as exc:
        shutil.rmtree(staging, ignore_errors=True)
        for p in reversed(made):
            try:
                p.rmdir()
            except OSError:
                break
        if isinstance(exc, InputError):
            left = f"{out_dir} is left as it was" if out_dir.exists() else "no folder was made"
            raise InputError(f"{exc}; {left}") from exc
        raise
    _move_in(staging, out_dir, replaced)


def _move_in(staging: Path, out_dir: Path, replaced: list[str]) -> None:
    """Move a complete campaign from ``staging`` into ``out_dir``.

    A new ``out_dir`` is the staging folder renamed. Into an existing one, the earlier
    manifest is set aside first, then the ``replaced`` runs and any file a new one replaces
    (into a hidden folder beside), then the new runs move in and the new manifest last: at no
    moment does the folder hold a manifest listing runs it does not hold, and a crash half-way
    loses neither campaign (the earlier one is in ``.<name>.synth-old-*``, the new one in
    ``.<name>.synth-new-*`` or in place). An error half-way puts the earlier campaign back."""
    manifest = "manifest.json"
    if not out_dir.exists():
        staging.rename(out_dir)
        return
    new_runs = sorted(p.name for p in staging.iterdir() if p.name != manifest)
    backup = _new_sibling(out_dir, "old")
    aside: list[str] = []
    placed: list[str] = []
    try:
        for nm in [manifest] + sorted(set(replaced) | set(new_runs)):
            if (out_dir / nm).is_file():
                os.replace(out_dir / nm, backup / nm)
                aside.append(nm)
        for nm in new_runs + [manifest]:
            os.replace(staging / nm, out_dir / nm)
            placed.append(nm)
    except BaseException:
        for nm in placed:
            (out_dir / nm).unlink(missing_ok=True)
        for nm in reversed(aside):  # the runs first, the manifest that lists them last
            os.replace(backup / nm, out_dir / nm)
        shutil.rmtree(staging, ignore_errors=True)
        backup.rmdir()
        raise
    shutil.rmtree(backup, ignore_errors=True)
    staging.rmdir()


def _refuse_foreign_recordings(out_dir: Path, manifest_path: Path, targets: list[Path]) -> None:
    """Refuse a folder that holds recordings other than this campaign's.

    Written beside them, the SIMULATED runs would mix with (say) real bench recordings, and the
    folder's manifest would then describe only some of its recordings; ``--force`` overwrites
    a campaign, it does not make a foreign folder one. The campaign's own files are those its
    present manifest lists, if that manifest says SIMULATED as this module writes it (a
    measured campaign's manifest in the same layout made its real runs 'own', and --force
    deleted them), and the ones about to be written."""
    if not out_dir.is_dir():
        return
    own = {p.name for p in targets}
    if manifest_path.exists():
        try:
            manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
            listed = manifest.get("files", [])
            own |= {nm for f in listed for nm in f.get("names", [])}
        except (json.JSONDecodeError, AttributeError, TypeError, UnicodeDecodeError) as exc:
            raise InputError(f"{manifest_path}: not a campaign manifest ({exc}); write the "
                             f"simulated campaign to another folder") from None
        data = manifest.get("data")
        if not says_simulated(data):
            raise InputError(f"{manifest_path}: the manifest of a campaign not SIMULATED (its "
                             f"'data' is {data!r}); a SIMULATED campaign is written to a new "
                             f"or empty folder, or over its own: choose another --out")
    foreign = sorted(f.name for f in out_dir.iterdir() if f.is_file()
                     and f.suffix.lower() in RECORDING_SUFFIXES and f.name not in own)
    if foreign:
        raise InputError(f"{out_dir}: holds {len(foreign)} recording(s) that are not this "
                         f"campaign's ({', '.join(foreign[:5])}{' ...' if len(foreign) > 5 else ''}"
                         f"); a SIMULATED campaign is written to a new or empty folder, or over "
                         f"its own: choose another --out")


def simulate_preset(preset: str, out_dir: str | Path | None = None, *, force: bool = False,
                    only: Sequence[int] | None = None) -> Campaign:
    """Regenerate a bundled campaign (:data:`PRESETS`), by default into ``data/bench/<preset>``."""
    from toolkit.resources import data_dir

    if preset not in PRESETS:
        raise InputError(f"no preset {preset!r}; presets: {sorted(PRESETS)}")
    if out_dir is None:
        out_dir = data_dir() / "bench" / preset
    return simulate_campaign(out_dir, **PRESETS[preset], force=force, only=only, preset=preset)


__all__ = ["AMPLITUDE_DEFINITION", "AMPLITUDE_WINDOW", "BenchTruth", "CSV_DIALECTS",
           "Campaign", "DEFAULT_SPREADS", "FINE_DT", "FORMATS", "GENERATOR",
           "GENERATOR_VERSION", "POST_WINDOW", "PRE_WINDOW", "PRESETS", "SensorChain", "Spread",
           "bundled_campaign", "data_sha256", "engagement_draws", "load_campaign", "simulate_campaign",
           "simulate_preset"]
