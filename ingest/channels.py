"""Mapping a file's columns (name, unit) to clutchbench's canonical channels.

Used by every reader (CSV, MCAP). A bench file names its torque-meter channel in many ways
(``Torque``, ``MD1 Torque``, ``Drehmoment``, ``torque_meter``, ``T [N·m]``) and its speeds
(``speed drive``, ``engaging speed``, ``n_in`` / ``driven speed``, ``output``, ``n_out``).
:func:`map_channels` maps them to

* ``torque`` [N·m] (required),
* ``speed_drive`` [rad/s] (engaging side of the clutch) and ``speed_driven`` [rad/s] (driven side),

by name *and* physical kind of the unit (``ingest.units.kind_of``), only where that is
unambiguous. An explicit ``channels={"torque": "MD1 Torque"}`` always wins. An ambiguous or
missing torque channel is an :class:`~ingest.recording.IngestError` that lists the columns found
(name and unit), so that the user can say which one is meant. Every other column is kept under
its own name, converted to SI when the kind of its unit is known.

The result is a :class:`ChannelMap`: a dict ``output name -> (source name, source unit)`` (the
form agreed between the readers), which also knows the conversion factor of each channel and the
``meta["channels"]`` entry of the Recording (:meth:`ChannelMap.meta`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from ingest.recording import CANONICAL_UNITS, IngestError, Metavar, option_text
from ingest.units import SI_UNITS, UnitError, kind_of, parse_unit, si_factor

#: Canonical channel -> physical kind of its unit (ingest.units kinds).
CANONICAL_KINDS = {"torque": "torque", "speed_drive": "angular_speed",
                   "speed_driven": "angular_speed"}

# Name vocabulary (lower-case tokens). English and German, as bench software writes them.
_TORQUE_WORDS = {"torque", "drehmoment", "trq", "tq", "torquemeter", "moment"}
_TORQUE_SYMBOLS = {"t", "m", "md", "tm", "mt"}  # only with a torque unit
_SPEED_WORDS = {"speed", "drehzahl", "rpm", "omega", "n", "w", "velocity", "rotational",
                "angular", "rotation", "revs", "spd", "nspeed"}
_DRIVE_WORDS = {"drive", "driving", "engaging", "engage", "input", "in", "antrieb",
                "antriebsseite", "primary", "incoming", "turbine", "eingang"}
_DRIVEN_WORDS = {"driven", "output", "out", "abtrieb", "abtriebsseite", "secondary", "load",
                 "working", "ausgang", "outgoing"}
_TIME_WORDS = {"time", "zeit", "t", "timestamp", "x_value", "xvalue", "seconds", "sec",
               "elapsed", "datetime", "date_time", "relativetime", "abstime", "time_s",
               "zeitstempel"}

# "Torque [N·m]", "Torque (Nm)", "Torque/kN·m", "Torque in N·m": name and unit.
_UNIT_IN_BRACKETS = re.compile(r"^(?P<name>.*?)\s*[\[(](?P<unit>[^\[\]()]*)[\])]\s*$")
_UNIT_AFTER_SLASH = re.compile(r"^(?P<name>[^/]*?[A-Za-z0-9_)\]])\s*/\s*(?P<unit>[^/].*)$")
_UNIT_AFTER_IN = re.compile(r"^(?P<name>.+?)\s+in\s+(?P<unit>\S+)$")
# "torque_Nm", "speed_drive_rpm": as scripts and loggers name columns; taken as a unit only
# where it is one of a torque or a speed (so "torque_meter" and "n_in" stay names; a time
# column's "_ms" is time_unit_in_name's), and starting with a letter: pint takes a leading 1
# as a factor, and "n_drive_1kHz" (a rate in the name) read as a speed in units of 1 kHz
_UNIT_AFTER_UNDERSCORE = re.compile(r"^(?P<name>.*[A-Za-z0-9])_(?P<unit>[A-Za-zµ][^_\s]*)$")
_UNDERSCORE_UNIT_KINDS = ("torque", "angular_speed")
# the word before a slash unit, after a space or an underscore ("Drehzahl 1/min", "n_1/min")
_WORD_BEFORE_SLASH = re.compile(r"^(?P<name>.*[A-Za-z0-9)\]])[\s_]+(?P<word>[^\s_/]+)$")


def split_name_unit(header: str) -> tuple[str, str | None]:
    """Split a column header into (name, unit).

    Recognises ``Torque [N·m]``, ``Torque (Nm)``, ``Torque/kN·m``, ``Torque in N·m`` and
    ``Torque_Nm``. A slash form is only taken as a unit when the part after the slash parses as
    a unit (so that ``n_in/n_out`` stays a name), an underscore form only when the part after
    the last underscore is a unit of torque or speed (``torque_meter`` stays a name). Returns
    ``(header, None)`` when no unit is written.

    >>> split_name_unit("Torque [N·m]")
    ('Torque', 'N·m')
    >>> split_name_unit("Torque/kN·m")
    ('Torque', 'kN·m')
    >>> split_name_unit("Drehzahl Antrieb in U/min")
    ('Drehzahl Antrieb', 'U/min')
    >>> split_name_unit("speed_drive_rpm"), split_name_unit("torque_meter")
    (('speed_drive', 'rpm'), ('torque_meter', None))
    >>> split_name_unit("speed")
    ('speed', None)
    """
    text = header.strip()
    # "in" before the slash: in "Drehzahl Antrieb in U/min" the unit is "U/min", not "min"
    # after a name "Drehzahl Antrieb in U" (which read 60 U/min as 3600 s)
    for pattern, must_parse in ((_UNIT_IN_BRACKETS, False), (_UNIT_AFTER_IN, True),
                                (_UNIT_AFTER_SLASH, True)):
        m = pattern.match(text)
        if not m or not m.group("name").strip():
            continue
        unit = m.group("unit").strip()
        if must_parse:
            try:
                parse_unit(unit)
            except UnitError:
                continue
            if not unit or kind_of(unit) is None and not _looks_like_unit(unit):
                continue
        if pattern is _UNIT_AFTER_SLASH:
            # "Drehzahl 1/min", "speed_drive_rad/s": the word before the slash belongs to the
            # unit where the two are a speed's or a torque's (read as "Drehzahl 1" in
            # minutes: a speed 60 times too large, as a time)
            w = _WORD_BEFORE_SLASH.match(m.group("name").strip())
            whole = f"{w.group('word')}/{unit}" if w else ""
            if w and kind_of(whole) in _UNDERSCORE_UNIT_KINDS:
                return w.group("name").strip(), whole
        return m.group("name").strip(), (unit or None)
    m = _UNIT_AFTER_UNDERSCORE.match(text)
    if m and kind_of(m.group("unit")) in _UNDERSCORE_UNIT_KINDS:
        return m.group("name"), m.group("unit")
    return text, None


def _looks_like_unit(text: str) -> bool:
    # a slash suffix that parses but has no known kind ("V", "bar", "°C"): accept short symbols
    return len(text) <= 6 and not text.isdigit()


def _tokens(name: str) -> list[str]:
    """Lower-case word tokens of a channel name (camelCase, digits and separators split)."""
    s = re.sub(r"(?<=[a-z])(?=[A-Z])", " ", name)
    s = re.sub(r"(?<=[A-Za-z])(?=\d)|(?<=\d)(?=[A-Za-z])", " ", s)
    return [t for t in re.split(r"[^0-9a-zäöüß]+", s.lower()) if t]


def is_time_name(name: str) -> bool:
    """True if a column name reads as a time axis (``Time``, ``Zeit``, ``X_Value``, ``t``...)."""
    low = name.strip().lower()
    if low in _TIME_WORDS:
        return True
    toks = _tokens(name)
    if len(toks) == 2 and toks[0] == "t" and toks[1] in _TIME_UNIT_WORDS:  # "t_ms", "t_s"
        return True
    return bool(toks) and toks[0] in {"time", "zeit", "timestamp", "datetime", "zeitstempel"}


#: Unit words a time column's name may end in ("time_ms", "t_us", "timestamp_ns").
_TIME_UNIT_WORDS = {"s", "sec", "secs", "ms", "us", "µs", "ns"}


def time_unit_in_name(name: str) -> str | None:
    """The time unit a name states after its first word (``time_ms`` -> ``"ms"``, ``t_s`` ->
    ``"s"``), or None.

    >>> time_unit_in_name("timestamp_ns"), time_unit_in_name("time")
    ('ns', None)
    """
    toks = re.split(r"[^a-zµ]+", name.lower())
    for t in toks[1:]:
        if t in _TIME_UNIT_WORDS:
            return "s" if t in ("sec", "secs") else t
    return None


def _is_torque_name(name: str, kind: str | None) -> bool:
    toks = _tokens(name)
    if any(t in _TORQUE_WORDS for t in toks) or "torque" in name.lower() or \
            "drehmoment" in name.lower():
        return True
    # symbols like "T", "M", "MD1": a torque only if the unit says so
    if kind == "torque":
        letters = [t for t in toks if not t.isdigit()]
        return len(letters) == 1 and letters[0] in _TORQUE_SYMBOLS
    return False


def _speed_side(name: str) -> str | None:
    """'speed_drive', 'speed_driven', 'both' or None from the name's words."""
    toks = set(_tokens(name))
    low = name.lower()
    drive = bool(toks & _DRIVE_WORDS) or bool(re.search(r"antrieb|engag", low))
    driven = bool(toks & _DRIVEN_WORDS) or bool(re.search(r"driven|abtrieb|output", low))
    if toks & {"n", "drehzahl"}:  # German "n_an" / "n_ab" (Antrieb / Abtrieb)
        drive = drive or "an" in toks
        driven = driven or "ab" in toks
    if drive and driven:
        return "both"
    if driven:
        return "speed_driven"
    if drive:
        return "speed_drive"
    return None


def _is_speed_name(name: str) -> bool:
    toks = set(_tokens(name))
    low = name.lower()
    return bool(toks & _SPEED_WORDS) or "speed" in low or "drehzahl" in low


def _describe(columns: Iterable[tuple[str, str | None]]) -> str:
    return ", ".join(f"{n!r} [{u}]" if u else f"{n!r} [no unit]" for n, u in columns)


class ChannelMap(dict):
    """``output name -> (source name, source unit)``; canonical channels first.

    Besides the plain mapping it holds, per output name, the physical kind, the SI unit the
    values are converted to and the factor (``value_si = value_source * factor``), and a note
    for columns left under their own name because their role was ambiguous.
    """

    def __init__(self, items, *, kinds, si_units, factors, notes, assumed):
        super().__init__(items)
        self.kinds: dict[str, str | None] = kinds
        self.si_units: dict[str, str | None] = si_units
        self.factors: dict[str, float] = factors
        self.notes: dict[str, str] = notes
        self.assumed: set[str] = assumed

    @property
    def by_source(self) -> dict[str, str]:
        """source name -> output name."""
        return {src: out for out, (src, _) in self.items()}

    def factor(self, name: str) -> float:
        """Factor from the source unit of output channel ``name`` to its SI unit."""
        return self.factors[name]

    def meta(self) -> dict[str, dict[str, Any]]:
        """The ``Recording.meta["channels"]`` map: output name -> source, unit, si_unit, factor."""
        out = {}
        for name, (src, unit) in self.items():
            entry: dict[str, Any] = {"source": src, "unit": unit, "si_unit": self.si_units[name],
                                     "factor": self.factors[name], "kind": self.kinds[name]}
            if name in self.assumed:
                entry["assumed_unit"] = True
            if name in self.notes:
                entry["note"] = self.notes[name]
            out[name] = entry
        return out


#: The SI unit of a kind as the Recording's canonical channels spell it.
_SI_SPELLING = {"torque": CANONICAL_UNITS["torque"], "angular_speed": CANONICAL_UNITS["speed_drive"]}


def map_channels(
    columns: list[tuple[str, str | None]],
    explicit: Mapping[str, str | None] | None = None,
    path: str | Path | None = None,
    *,
    units: Mapping[str, str | None] | None = None,
    assume_si: bool = False,
) -> ChannelMap:
    """Map source columns to canonical channels; keep the rest under their own names.

    Parameters
    ----------
    columns : list of (name, unit or None)
        The data columns of the file, without the time axis, in file order. Units as written
        (``"N·m"``, ``"kNm"``, ``"lbf·ft"``, ``"rpm"``, ``"rad/s"``, ``"Hz"`` = rev/s for speeds).
    explicit : dict, optional
        ``canonical name -> source name`` (e.g. ``{"torque": "MD1 Torque"}``); always wins over
        the automatic mapping. The source may be given as its bare name or with its unit
        (``"MD1 Torque [N·m]"``). ``None`` as a value switches a canonical channel off
        (``{"speed_driven": None}`` keeps that column under its own name).
    path : str or Path, optional
        The file, for error messages.
    units : dict, optional
        ``source name -> unit`` overriding (or supplying) the unit written in the file; ``None``
        as a value means "no unit, keep the values as they are".
    assume_si : bool
        If True, a canonical channel whose file gives no unit is taken to be in its SI unit
        (N·m, rad/s) and marked ``assumed_unit`` in the meta; if False (default) that is an
        :class:`IngestError`, because a torque in kN·m read as N·m is a wrong verdict later.

    Returns
    -------
    ChannelMap
        dict ``output name -> (source name, unit)``; ``.factors``, ``.si_units``, ``.meta()``.

    Raises
    ------
    IngestError
        No torque channel, more than one candidate, an explicit source not in the file, a unit
        that is unknown or of the wrong kind, or a canonical channel without a unit.
    """
    cols = [(str(n), (None if u is None or str(u).strip() == "" else str(u).strip()))
            for n, u in columns]
    if units:
        override = {str(k): v for k, v in units.items()}
        cols = [(n, override[n] if n in override else u) for n, u in cols]
    names = [n for n, _ in cols]
    seen: set[str] = set()
    for n in names:
        if n in seen:
            raise IngestError(path, f"column name {n!r} appears twice; columns found: "
                              f"{_describe(cols)}")
        seen.add(n)
    unit_of = dict(cols)

    kinds: dict[str, str | None] = {}
    for n, u in cols:
        if u is None:
            kinds[n] = None
            continue
        try:
            parse_unit(u)
        except UnitError:
            raise IngestError(path, f"unknown unit {u!r}; give the unit with "
                              f"{option_text('units', {n: Metavar('UNIT')})}",
                              where=f"column {n!r}") from None
        kinds[n] = kind_of(u)

    explicit = dict(explicit or {})
    for key in explicit:
        if key not in CANONICAL_UNITS:
            raise IngestError(path, f"{key!r} is not a canonical channel (those are "
                              f"{', '.join(sorted(CANONICAL_UNITS))}), given with "
                              f"{option_text('channels', {key: explicit[key]})}")
    chosen: dict[str, str] = {}
    for canon, src in explicit.items():
        if src is None:
            continue
        match = _find_source(str(src), names)
        if match is None:
            raise IngestError(path, f"no column {src!r} in the file, given with "
                              f"{option_text('channels', {canon: src})}; columns found: "
                              f"{_describe(cols)}")
        if match in chosen.values():
            other = next(c for c, m in chosen.items() if m == match)
            raise IngestError(path, f"column {match!r} is given for two channels, {other} and "
                              f"{canon}, with "
                              f"{option_text('channels', {other: explicit[other], canon: src})}")
        chosen[canon] = match

    taken = set(chosen.values())
    notes: dict[str, str] = {}
    if "torque" not in chosen and "torque" not in explicit:
        cands = [n for n in names if n not in taken and kinds[n] in ("torque", None)
                 and _is_torque_name(n, kinds[n])]
        if not cands:
            cands = [n for n in names if n not in taken and kinds[n] == "torque"]
        if len(cands) > 1:
            with_unit = [n for n in cands if kinds[n] == "torque"]
            if len(with_unit) == 1:
                cands = with_unit
        if len(cands) > 1:
            raise IngestError(
                path, f"ambiguous torque channel: {_describe((n, unit_of[n]) for n in cands)} "
                f"could each be it; say which with "
                f"{option_text('channels', {'torque': cands[0]})}. "
                f"Columns found: {_describe(cols)}")
        if cands:
            chosen["torque"] = cands[0]
            taken.add(cands[0])
    if "torque" not in chosen:
        raise IngestError(path, "no torque channel (a column named like 'Torque' / "
                          "'Drehmoment' or with a torque unit such as N·m); columns found: "
                          f"{_describe(cols) or 'none'}; say which with "
                          f"{option_text('channels', {'torque': Metavar('NAME')})}")

    for canon in ("speed_drive", "speed_driven"):
        if canon in chosen or canon in explicit:
            continue
        cands = [n for n in names if n not in taken and kinds[n] in ("angular_speed", None)
                 and _speed_side(n) == canon
                 and (_is_speed_name(n) or kinds[n] == "angular_speed")
                 and not _is_torque_name(n, kinds[n]) and not is_time_name(n)]
        if len(cands) == 1:
            chosen[canon] = cands[0]
            taken.add(cands[0])
        else:
            for n in cands:
                notes[n] = (f"could be {canon}; kept under its own name because "
                            f"{len(cands)} columns could; choose with "
                            f"{option_text('channels', {canon: n})}")

    items: list[tuple[str, tuple[str, str | None]]] = []
    out_kinds: dict[str, str | None] = {}
    si_units: dict[str, str | None] = {}
    factors: dict[str, float] = {}
    assumed: set[str] = set()
    for canon in CANONICAL_UNITS:
        if canon not in chosen:
            continue
        src = chosen[canon]
        unit, kind = unit_of[src], CANONICAL_KINDS[canon]
        if unit is None:
            if not assume_si:
                raise IngestError(
                    path, f"taken as {canon} but has no unit; give it with "
                    f"{option_text('units', {src: CANONICAL_UNITS[canon]})} or take it as SI "
                    f"with {option_text('assume_si', True)}", where=f"column {src!r}")
            factor = 1.0
            assumed.add(canon)
        else:
            try:
                factor = si_factor(unit, kind)
            except UnitError as exc:
                raise IngestError(path, f"taken as {canon}: {exc}",
                                  where=f"column {src!r}") from None
        items.append((canon, (src, unit)))
        out_kinds[canon], si_units[canon], factors[canon] = kind, CANONICAL_UNITS[canon], factor

    used_out = {c for c, _ in items}
    for n, u in cols:
        if n in taken:
            continue
        # a source named with its unit ("speed drive [rpm]", where two columns share the bare
        # name) is output without it: the values are in SI, and the name must not say rpm
        base = split_name_unit(n)[0] if u is not None and split_name_unit(n)[1] else n
        out = base
        k = 2
        while out in used_out:
            out = f"{base}_{k}"
            k += 1
        used_out.add(out)
        kind = kinds[n]
        factor, si_unit = 1.0, u
        if kind == "angular_speed" and not _is_speed_name(n) and _is_plain_frequency(u):
            kind = None  # a frequency in Hz that is not a shaft speed: kept as it is
        if kind is not None:
            factor = si_factor(u, kind)
            # spelt as the canonical channels' (N·m, rad/s), not pint's N*m
            si_unit = _SI_SPELLING.get(kind, SI_UNITS[kind])
        items.append((out, (n, u)))
        out_kinds[out], si_units[out], factors[out] = kind, si_unit, factor
        if n in notes:
            notes[out] = notes.pop(n) if out != n else notes[n]

    for f in factors.values():
        if not math.isfinite(f) or f == 0:
            raise IngestError(path, "a unit conversion factor is not finite")
    return ChannelMap(items, kinds=out_kinds, si_units=si_units, factors=factors, notes=notes,
                      assumed=assumed)


def _is_plain_frequency(unit: str) -> bool:
    return re.sub(r"\s", "", unit).lower() in {"hz", "khz", "1/s", "s^-1", "s-1", "s**-1"}


def _find_source(wanted: str, names: list[str]) -> str | None:
    if wanted in names:
        return wanted
    low = {n.lower(): n for n in names}
    if wanted.lower() in low:
        return low[wanted.lower()]
    bare, _ = split_name_unit(wanted)
    if bare in names:
        return bare
    if bare.lower() in low:
        return low[bare.lower()]
    return None


__all__ = ["CANONICAL_KINDS", "ChannelMap", "map_channels", "split_name_unit", "is_time_name",
           "time_unit_in_name"]
