"""The campaign a report reads: recordings from files and folders, their manifests, the engaging
torque of each event, and what the data are (simulated or measured).

A folder stands for the recordings in it (``RECORDING_SUFFIXES``), in the order of its
``manifest.json`` when it has one; a run's CSV and MCAP copies count once, and a run given twice
(the same file, or both copies, or a file and its folder) is an error. The engaging torque
of an event comes from ``--m-in``, else the manifest, else the recording's header, else the
bench file (:func:`engaging_torques`). Paths under the checkout are shown relative to it
(:func:`shown_path`), so a report on the bundled data reads the same on every machine.
"""

from __future__ import annotations

import json
import re
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from ingest.recording import Recording
from ingest.units import UnitError, si_factor
from toolkit.daq import data_sha256
from toolkit.errors import InputError
from toolkit.resources import bundled

#: File suffixes taken as recordings when a directory is given.
RECORDING_SUFFIXES = (".csv", ".mcap", ".lvm", ".txt", ".tsv", ".asc")

#: The checkout (or installed tree) the toolkit runs from: files under it are shown relative to it.
ROOT = Path(__file__).resolve().parent.parent


def shown_path(path: str | Path) -> str:
    """A file's path for the provenance: relative to :data:`ROOT` when under it (the bundled data,
    so that a report reads the same on every machine), else absolute."""
    p = Path(path).resolve()
    try:
        return p.relative_to(ROOT).as_posix()
    except ValueError:
        return str(p)


def file_labels(paths: Iterable[str | Path]) -> dict[str, str]:
    """How the report names each recording: by its file name, unless two share one (run-000.csv
    of two campaigns), then those by :func:`shown_path`, so that neither's entry hides the other's.
    Keyed by ``str(path)`` as given."""
    keys = [str(p) for p in paths]
    uses = Counter(Path(k).name for k in keys)
    return {k: Path(k).name if uses[Path(k).name] == 1 else shown_path(k) for k in keys}


# ------------------------------------------------------------------------------------ inputs
def default_campaign() -> Path:
    """The bundled 20-trial example campaign: ``data/bench/paper-20`` (else the campaign
    directory of ``data/bench`` whose manifest lists closest to 20 engagements)."""
    root = bundled("bench")
    candidates = sorted(p.parent for p in root.glob("*/manifest.json")) if root.is_dir() else []
    if not candidates:
        raise InputError(f"no bundled example campaign found under {root} (a directory with a "
                         "manifest.json); give recordings on the command line")
    by_name = {c.name: c for c in candidates}
    if "paper-20" in by_name:
        return by_name["paper-20"]
    scored = [(abs(len(_manifest_entries(c)) - 20), c.name, c) for c in candidates]
    return sorted(scored)[0][-1]


def _manifest(directory: Path) -> dict | list | None:
    p = directory / "manifest.json"
    if not p.is_file():
        return None
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise InputError(f"{p}: not valid JSON: {exc}") from exc


def _manifest_entries(directory: Path) -> list[dict]:
    m = _manifest(directory)
    if m is None:
        return []
    if isinstance(m, dict):
        for key in ("engagements", "events", "trials", "records"):
            if isinstance(m.get(key), list):
                return [e for e in m[key] if isinstance(e, dict)]
        return []
    return [e for e in m if isinstance(e, dict)]


def _campaign_files(directory: Path) -> list[Path]:
    """Recording files of a directory: one per run when a manifest lists them (a run written as
    both CSV and MCAP is the same data twice; a listed run with none of its files present is an
    error), else every recording file with duplicates of the same stem dropped (MCAP
    preferred)."""
    m = _manifest(directory)
    if isinstance(m, dict) and isinstance(m.get("files"), list) and m["files"]:
        out, missing = [], []
        for f in m["files"]:
            names = f.get("names") or ([f["name"]] if "name" in f else [])
            present = [directory / n for n in names if (directory / n).is_file()]
            if present:
                out.append(present[0])
            elif names:
                missing.append(" / ".join(names))
        if missing:  # a campaign short of runs, read without a word, would look whole
            raise InputError(f"{directory / 'manifest.json'} lists {len(missing)} recording(s) "
                             f"not in the folder: {', '.join(missing[:5])}"
                             f"{' ...' if len(missing) > 5 else ''}; restore them, or give the "
                             "recordings as files")
        # and recordings it does not list would be left out without a word (one's own runs
        # copied into a simulated campaign's folder, or a synth run into one's own folder)
        listed = {n for f in m["files"] for n in (f.get("names") or
                                                   ([f["name"]] if "name" in f else []))}
        # of the kinds of file the manifest lists (.csv, .mcap): a README.txt beside them is
        # no recording, though .txt may be one elsewhere
        kinds = {Path(n).suffix.lower() for n in listed}
        unlisted = sorted(f.name for f in directory.iterdir() if f.is_file() and
                          f.suffix.lower() in kinds & set(RECORDING_SUFFIXES) and
                          f.name not in listed)
        if unlisted:
            raise InputError(f"{directory}: holds {len(unlisted)} recording(s) its manifest.json "
                             f"does not list: {', '.join(unlisted[:5])}"
                             f"{' ...' if len(unlisted) > 5 else ''}; a folder with a manifest "
                             "is read as the manifest lists it: move them out, or give the "
                             "recordings as files")
        if out:
            return out
    files = [f for f in directory.iterdir() if f.is_file() and f.suffix.lower() in RECORDING_SUFFIXES]
    by_stem: dict[str, Path] = {}
    for f in sorted(files, key=lambda f: (f.stem, f.suffix.lower() != ".mcap", f.suffix)):
        by_stem.setdefault(f.stem, f)
    return [by_stem[k] for k in sorted(by_stem)]


def expand_recordings(items: Sequence[str | Path] | None) -> list[Path]:
    """Recording paths: files as given; directories expanded by :func:`_campaign_files`."""
    if not items:
        items = [default_campaign()]
    out: list[Path] = []
    for item in items:
        p = Path(item)
        if p.is_dir():
            files = _campaign_files(p)
            if not files:
                raise InputError(f"{p}: directory holds no recordings ({', '.join(RECORDING_SUFFIXES)})")
            out.extend(files)
        elif p.exists():
            out.append(p)
        else:
            raise FileNotFoundError(2, "No such file or directory", str(p))
    # one run read twice would count each of its engagements twice: n, the extremes' order
    # statistics and every p-value would be those of a campaign that never ran
    seen: dict[tuple, Path] = {}
    for p in out:
        r = p.resolve()
        for key in (("file", r), ("run", r.parent, r.stem.lower())):
            if key in seen:
                first = seen[key]
                if key[0] == "file":
                    where = (f"{p}: given twice (or also through its folder)" if str(first) ==
                             str(p) else f"{first} and {p}: the same file")
                else:
                    where = (f"{first} and {p}: one run in two formats (one stem in one folder, "
                             "as a folder is read)")
                raise InputError(f"{where}; each engagement would count twice. Give each run "
                                 "once")
            seen[key] = p
    return out


def check_distinct_runs(recordings: Mapping[str, Recording]) -> None:
    """InputError if two of the recordings hold the same samples: a copy under another name, or
    a run converted to the other format under another stem (which :func:`expand_recordings`,
    going by paths and stems, cannot tell). Each of its engagements would count twice, as for
    a run given twice. Compared by :func:`toolkit.daq.data_sha256` (time and every channel,
    bit for bit), which a CSV and its MCAP conversion share."""
    seen: dict[str, str] = {}
    for name, rec in recordings.items():
        key = data_sha256(rec)
        if key in seen:
            raise InputError(f"{shown_path(seen[key])} and {shown_path(name)}: the same samples "
                             "(a copy, or one run in two formats); each engagement would count "
                             "twice. Give each run once")
        seen[key] = name


_M_IN_KEYS = ("m_in_set", "m_in", "engaging_torque", "M_in")
#: How :func:`engaging_torques` names the bench file's default torque among its sources (the
#: CLI says it loudly when it was used)
DEFAULT_TORQUE_SOURCE = "bench parameter set m_in"


_NUMBER_AND_UNIT = re.compile(r"^\s*([-+]?(?:\d+(?:[.,]\d*)?|[.,]\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


def _torque_from(entry: dict, where: str = "") -> float | None:
    """The engaging torque (N·m) an entry states under one of :data:`_M_IN_KEYS`: a number, a
    ``{"value": ...}`` table, or text as a CSV preamble holds it (``"6.0"``, ``"6 N·m"``,
    ``"0,006 kN·m"``; a unit is converted). Text that is not a torque is an error naming
    ``where``: a preamble line 'm_in: 6.0' was once ignored for not being a number, and the
    bench file's torque used in its place."""
    for k in _M_IN_KEYS:
        v = entry.get(k)
        if isinstance(v, dict):
            v = v.get("value")
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            return float(v)
        if isinstance(v, str) and v.strip():
            m = _NUMBER_AND_UNIT.match(v)
            try:
                if m is None:
                    raise UnitError("not a number")
                factor = si_factor(m.group(2), "torque") if m.group(2) else 1.0
            except UnitError as exc:
                raise InputError(f"{where}: {k} = {v!r} is not an engaging torque ({exc})") \
                    from None
            return float(m.group(1).replace(",", ".")) * factor
    return None


def engaging_torques(events: pd.DataFrame, recordings: dict, default: float,
                     override: float | None = None) -> tuple[np.ndarray, str]:
    """Engaging torque (N·m) of each event, and where it came from.

    In order: ``override`` (the ``--m-in`` option); the campaign's ``manifest.json`` (the
    engagement of the same file nearest in onset time; its set torque ``m_in_set``, else
    ``m_in``); the recording's header (``m_in`` / ``engaging_torque``); the bench parameter
    set's ``m_in``, only where no event's torque is stated: a campaign where some files state
    it and others do not is an error naming the silent ones (the bench file's torque put
    among stated ones would validate those runs at a torque nobody set).
    """
    if override is not None:
        return np.full(len(events), float(override)), "command line (--m-in)"
    out = np.full(len(events), np.nan)
    sources = set()
    manifests: dict[Path, list[dict]] = {}
    for i, (_, ev) in enumerate(events.iterrows()):
        p = Path(str(ev["file"]))
        if p.parent not in manifests:
            manifests[p.parent] = _manifest_entries(p.parent) if p.parent.is_dir() else []
        where = f"{p.parent / 'manifest.json'} (engagement of {p.name})"
        cands = [e for e in manifests[p.parent]
                 if p.name in ([e.get("file")] + list(e.get("files") or []))
                 and _torque_from(e, where) is not None]
        if cands:
            onset = float(ev.get("onset_time", 0.0))
            best = min(cands, key=lambda e: abs(float(e.get("onset_time", onset)) - onset))
            out[i] = _torque_from(best, where)
            sources.add("manifest.json")
            continue
        rec = recordings.get(str(ev["file"]))
        header = rec.meta.get("header") if rec is not None else None
        v = _torque_from(header, f"{p} (header)") if isinstance(header, dict) else None
        if v is not None:
            out[i] = v
            sources.add("recording header")
    missing = np.isnan(out)
    if missing.any() and sources:
        label = file_labels(dict.fromkeys(str(f) for f in events["file"]))  # as the report
        silent = sorted({label[str(f)] for f in events.loc[missing, "file"]})
        raise InputError(f"{len(silent)} recording(s) state no engaging torque "
                         f"({', '.join(silent[:5])}{' ...' if len(silent) > 5 else ''}) while "
                         f"the others' is stated (in {', '.join(sorted(sources))}): the bench "
                         f"file's {default:g} N·m would be taken for them without a word; give "
                         "--m-in N·m, or state the torque for every recording")
    if missing.any():
        out[missing] = default
        sources.add(DEFAULT_TORQUE_SOURCE)
    return out, ", ".join(sorted(sources))


def says_simulated(statement) -> bool:
    """Whether a manifest's or a header's ``data`` statement marks the data simulated: a
    string beginning with ``SIMULATED`` (any case), as :mod:`toolkit.synth` writes it."""
    return isinstance(statement, str) and statement.strip().upper().startswith("SIMULATED")


def data_origin(paths: Sequence[Path], recordings: dict) -> dict:
    """Whether the campaign is simulated, from what its files say about themselves.

    A campaign directory's ``manifest.json`` ``data`` field and a recording header's ``data``
    entry (``toolkit.synth`` writes both) that begin with ``SIMULATED`` mark the data simulated.
    The report then says so at its top: a verdict on simulated trials is a test of the toolkit,
    not evidence about a real clutch.

    Returns
    -------
    dict
        ``simulated`` (bool), ``statement`` (one sentence for the report) and ``sources``
        (file name -> the statement found there).
    """
    sources: dict[str, str] = {}
    for d in sorted({p.parent for p in paths}):
        m = _manifest(d)
        if isinstance(m, dict) and isinstance(m.get("data"), str):
            sources[shown_path(d / "manifest.json")] = m["data"]
    label = file_labels(recordings)
    for k, rec in recordings.items():
        header = rec.meta.get("header")
        if isinstance(header, dict) and isinstance(header.get("data"), str):
            sources[label[str(k)]] = header["data"]
    simulated = [k for k, v in sources.items() if says_simulated(v)]
    if simulated:
        first = simulated[0]
        statement = (f"The trials in this report are SIMULATED, not measurements ({Path(first).name} "
                     f"says: \"{sources[first]}\"). The verdict tests the toolkit on data whose "
                     "truth is known; it says nothing about a real clutch.")
    else:
        statement = ("No input file says its data are simulated; the trials are taken as "
                     "bench measurements.")
    return {"simulated": bool(simulated), "statement": statement, "sources": sources}


__all__ = ["RECORDING_SUFFIXES", "ROOT", "data_origin", "default_campaign", "engaging_torques",
           "expand_recordings", "file_labels", "says_simulated", "shown_path"]
