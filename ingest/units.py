"""Unit parsing and conversion at the edge, with pint.

Files spell units many ways (``N·m``, ``Nm``, ``kN.m``, ``lbf·ft``, ``rpm``, ``1/min``, ``U/min``,
``kg·cm²``, ``kN·m·rad⁻¹``). :func:`parse_unit` normalises the spelling and lets pint parse it;
:func:`si_factor` gives the factor to SI for a physical kind.

One trap pint cannot know about: a *rotational speed* written in ``Hz`` means revolutions per
second (2π rad/s), while pint treats the radian as dimensionless and would convert Hz to rad/s
with a factor of 1. Speeds are therefore converted with ``Hz`` read as ``rev/s``.

The same dimensionless radian makes a torsional stiffness (``N·m/rad``, ``N·m/deg``) convert to
a torque, and a torque to a stiffness, so a stiffness column read as the torque. The power of
the angle a unit is written with (:func:`angle_power`, from pint's root units, which keep the
radian) tells them apart: a torque has none, a stiffness or a damping coefficient one per
radian (:data:`ANGLE_POWERS`). An energy (``J``, ``kW·h``) has a torque's dimensions too:
:func:`kind_of` takes a unit for a torque only where it is written with a force. Speeds and
angles are left as pint reads them (``1/s`` and ``Hz`` are speeds, a bare number an angle).
"""

from __future__ import annotations

import functools
import math
import re

import pint

UREG = pint.UnitRegistry()
UREG.define("U = revolution")  # German "U/min"

#: Physical kinds and the SI unit each is converted to.
SI_UNITS = {
    "torque": "N*m",
    "angular_speed": "rad/s",
    "time": "s",
    "inertia": "kg*m**2",
    "torsional_stiffness": "N*m/rad",
    "torsional_damping": "N*m*s/rad",
    "angle": "rad",
    "force": "N",
    "length": "m",
    "area": "m**2",
    "mass": "kg",
    "density": "kg/m**3",
    "dimensionless": "",
}

#: The power of the angle a unit of each kind must be written with, where it tells kinds apart
#: that pint's dimensionless radian would merge (a torque and a torsional stiffness).
ANGLE_POWERS = {"torque": 0, "torsional_stiffness": -1, "torsional_damping": -1}

_SUPERSCRIPTS = str.maketrans({"²": "**2", "³": "**3", "⁻": "**-", "¹": "1", "⁴": "**4"})
_ALIASES = {
    "nm": "N*m",
    "knm": "kN*m",
    "nmm": "N*mm",
    "ncm": "N*cm",  # pint would read "Ncm" as nothing it knows
    "ftlb": "ft*lbf",
    "ftlbf": "ft*lbf",
    "lbft": "lbf*ft",
    "lbfft": "lbf*ft",
    "rpm": "rpm",
    "r/min": "rpm",
    "1/min": "rpm",
    "u/min": "rpm",
    "min-1": "rpm",
    "min^-1": "rpm",
    "rev/min": "rpm",
    "revs/min": "rpm",
    "min1": "rpm",  # "min-1" with its hyphen dropped by the key
    "danm": "daN*m",  # decanewton-metre (French exports); pint reads "daNm" as a length
    "inlb": "lbf*in",
    "inlbf": "lbf*in",
    "lbin": "lbf*in",
    "lbfin": "lbf*in",
    "rps": "revolution/s",
    "rev/s": "revolution/s",
    "r/s": "revolution/s",
    "": "",
    "-": "",
    "1": "",
}


class UnitError(ValueError):
    """A unit string that cannot be parsed, or that is not of the expected kind."""


def _normalise(text: str) -> str:
    s = text.strip().strip("[]()").strip()
    # the key drops the separators exporters put between unit symbols, the hyphen included
    # ("N-m", "lbf-ft", "ft-lb"): pint would read a hyphen as a minus
    key = re.sub(r"[\s·.*⋅-]", "", s).lower()
    if key in _ALIASES:
        return _ALIASES[key]
    s = s.replace("⁻¹", "**-1").translate(_SUPERSCRIPTS)
    s = re.sub(r"\*\*-\*\*", "**-", s)
    s = re.sub(r"[·⋅]", "*", s)
    # "N.m" / "kN.m" (a dot as multiplication between letters)
    s = re.sub(r"(?<=[A-Za-z])\.(?=[A-Za-z])", "*", s)
    s = re.sub(r"(?<=[A-Za-z])\s+(?=[A-Za-z])", "*", s)
    s = re.sub(r"(?<=[A-Za-z])-(?=[A-Za-z])", "*", s)  # "N-m/rad"
    # "Nm" / "kNm" / "Nmm": pint would read "Nm" as nanometre
    s = re.sub(r"^(k|M|m)?Nm(m)?(?=$|[*/])", lambda m: f"{m.group(1) or ''}N*m{m.group(2) or ''}", s)
    s = re.sub(r"(?<=\d)\^", "**", s).replace("^", "**")
    return s


@functools.lru_cache(maxsize=512)
def parse_unit(text: str) -> pint.Unit:
    """Parse a unit as files spell it; raises :class:`UnitError` naming the unit."""
    norm = _normalise(text)
    try:
        return UREG.parse_units(norm) if norm else UREG.dimensionless
    except Exception as exc:  # pint raises several types for bad strings
        raise UnitError(f"unknown unit {text!r}") from exc


def _speed_unit(text: str) -> pint.Unit:
    norm = _normalise(text)
    norm = re.sub(r"(?<![A-Za-z])(k?)Hz(?![A-Za-z])", lambda m: f"{m.group(1)}revolution/s", norm)
    return parse_unit(norm)


def angle_power(unit: pint.Unit) -> float:
    """The power of the angle in ``unit``: 0 for ``N·m``, -1 for ``N·m/rad`` or ``N·m/deg``, 1
    for ``rpm``."""
    _, root = UREG.get_root_units(unit)
    return float(dict((1.0 * root).unit_items()).get("radian", 0))


def kind_of(text: str) -> str | None:
    """The physical kind of a unit (``'torque'``, ``'angular_speed'``, ``'time'``, ...) or None.
    ``N·m/rad`` is not a torque (:func:`angle_power`)."""
    try:
        unit = parse_unit(text)
    except UnitError:
        return None
    dims = unit.dimensionality
    if dims == UREG.N.dimensionality * UREG.m.dimensionality:
        # written with a force (N·m, lbf·ft, kgf·m): a joule, erg or kW·h is an energy (a
        # clutch's friction work, "E [kJ]", was taken as the torque channel)
        force = UREG.N.dimensionality
        with_force = any(UREG.parse_units(name).dimensionality == force
                         for name, _ in (1.0 * unit).unit_items())
        return "torque" if angle_power(unit) == 0 and with_force else None
    if dims == UREG.s.dimensionality:
        return "time"
    if dims == (1 / UREG.s).dimensionality:
        return "angular_speed"
    return None


@functools.lru_cache(maxsize=512)
def si_factor(text: str, kind: str) -> float:
    """Multiply a value in unit ``text`` by this to get the SI unit of ``kind``.

    >>> round(si_factor("rpm", "angular_speed"), 6)
    0.10472
    >>> si_factor("Hz", "angular_speed") == 2 * math.pi
    True
    """
    if kind not in SI_UNITS:
        raise UnitError(f"unknown physical kind {kind!r}")
    unit = _speed_unit(text) if kind == "angular_speed" else parse_unit(text)
    target = UREG.parse_units(SI_UNITS[kind]) if SI_UNITS[kind] else UREG.dimensionless
    if kind in ANGLE_POWERS and angle_power(unit) != ANGLE_POWERS[kind]:
        why = ("per radian or degree is a stiffness or damping, not a torque" if kind == "torque"
               else "a stiffness or damping is per radian or degree")
        raise UnitError(f"unit {text!r} is not a unit of {kind.replace('_', ' ')} (expected "
                        f"something convertible to {SI_UNITS[kind]}; {why})")
    try:
        return float((1.0 * unit).to(target).magnitude)
    except pint.DimensionalityError as exc:
        raise UnitError(f"unit {text!r} is not a unit of {kind.replace('_', ' ')} "
                        f"(expected something convertible to {SI_UNITS[kind] or '1'})") from exc


def same_unit(a: str, b: str) -> bool | None:
    """Whether two unit spellings mean the same unit (``"Nm"`` and ``"N·m"``: True;
    ``"kN·m"`` and ``"N·m"``: False); None if either does not parse.

    >>> same_unit("Nm", "N·m"), same_unit("kNm", "N·m"), same_unit("U/min", "rpm")
    (True, False, True)
    """
    try:
        ua, ub = parse_unit(a), parse_unit(b)
    except UnitError:
        return None
    try:
        return math.isclose(float((1.0 * ua).to(ub).magnitude), 1.0, rel_tol=1e-12)
    except pint.DimensionalityError:
        return False


def to_si(value, text: str, kind: str):
    """Convert a value or array from unit ``text`` to the SI unit of ``kind``."""
    return value * si_factor(text, kind)


__all__ = ["UREG", "SI_UNITS", "ANGLE_POWERS", "UnitError", "parse_unit", "angle_power", "kind_of",
           "si_factor", "same_unit", "to_si"]
