"""Parameter sets from TOML files: every value with its unit and its provenance.

Format
------
A parameter is an inline table with a value, a unit and a provenance::

    [driving.disks.engaging_rotor]
    J = { value = 15825.06, unit = "kg*cm^2", provenance = "paper",
          ref = "Table 1, row 'Rotor of engaging machine', inertia" }
    [driving.damping]
    zeta = { value = 0.064, unit = "1", provenance = "assumed",
             reason = "the paper's 'internal damping coefficient' read as a modal damping ratio" }
    [clutch]
    c = { value = 1.67422e+07, unit = "kg/m", provenance = "calibrated",
          target = "helical-spline peaks 230.04 and 794.15 N*m, Sec. 2.2-2.3" }

(lines as in the bundled ``data/params/bench-driving.toml`` and ``bench.toml``; the layout of a
shaft line is docs/shafting.md §1, of a bench set docs/model.md)

- ``value``: a number or a list of numbers, in ``unit``.
- ``unit``: required; any unit pint parses (as spelt by :func:`ingest.units.parse_unit`:
  ``kg*cm^2``, ``kg·cm²``, ``kN·m/rad``, ``rpm``, ``deg``...). A dimensionless value says so
  explicitly with ``unit = "1"`` (or ``""``). The value is converted once, on loading, to the
  coherent SI unit of its dimensionality (pint base units; note that pint treats the radian as
  dimensionless, so ``kN·m/rad`` becomes N·m/rad with factor 1000, ``kg·cm²`` becomes kg·m² with
  factor 1e-4, ``rpm`` becomes rad/s, ``deg`` becomes rad). Write rotational speeds as ``rpm``,
  ``rev/s`` or ``rad/s``, never ``Hz`` (pint converts ``Hz`` to 1/s with factor 1, which is right
  for a frequency and wrong by 2π for a speed): a reader that needs a speed refuses a unit
  without an angle (:func:`has_angle`). The conversion is kind-free; the reader of a
  value states the dimension it needs (``ps.si("clutch.D_t", "m")``) and a value of another
  dimension is an :class:`~toolkit.errors.InputError`, not a number in the wrong unit.
- ``provenance``: one of ``paper`` (requires ``ref``: table, row, equation or section),
  ``assumed`` (requires ``reason``) or ``calibrated`` (requires ``target``: what it was fitted to).
  An optional ``note`` is kept.

A table that has no ``value`` key is a nested group (any depth); keys are addressed with dots,
``ps.si("driving.disks.engaging_rotor.J")``. A plain scalar (string, boolean, integer or float
that is not an inline table) or a list of plain scalars is an *option*, not a physical parameter,
e.g. ``damping.model = "modal"``: options carry no unit and are read with :meth:`ParameterSet.option`.
A value without a unit, without a provenance, or with a provenance missing its ``ref`` /
``reason`` / ``target`` is an :class:`~toolkit.errors.InputError` naming the file and the dotted key.
"""

from __future__ import annotations

import difflib
import hashlib
import math
import tomllib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ingest.units import UnitError, parse_unit
from toolkit.errors import InputError

#: Allowed provenances and the key each requires.
PROVENANCES = {"paper": "ref", "assumed": "reason", "calibrated": "target"}

_PARAM_KEYS = {"value", "unit", "provenance", "ref", "reason", "target", "note"}


def has_angle(unit: str) -> bool:
    """Whether ``unit`` carries an angle (rad, deg, rev, rpm...) that pint would cancel.

    Pint counts the radian as dimensionless, so ``rad/s`` and ``Hz`` have one dimensionality;
    their root units still tell them apart (``rpm`` -> radian / second, ``Hz`` -> 1 / second).
    """
    return "radian" in (1.0 * parse_unit(unit)).to_root_units().units._units


def si_conversion(unit: str) -> tuple[float, str]:
    """Factor and unit label to convert a value in ``unit`` to coherent SI base units.

    Kind-free: the target is the SI base unit of the unit's own dimensionality.

    Parameters
    ----------
    unit : str
        A unit as written in a file (``"kg*cm^2"``, ``"kN·m/rad"``, ``"1"``).

    Returns
    -------
    factor : float
        Multiply a value in ``unit`` by this to get SI.
    si_unit : str
        The SI unit label (pint's short form, e.g. ``"kg·m²"``; ``"1"`` for dimensionless).

    Raises
    ------
    ingest.units.UnitError
        If pint cannot parse the unit.
    """
    parsed = parse_unit(unit)
    quantity = (1.0 * parsed).to_base_units()
    label = format(quantity.units, "~P") or "1"
    return float(quantity.magnitude), label


@dataclass(frozen=True)
class Parameter:
    """One physical parameter, converted to SI.

    Attributes
    ----------
    key : str
        Dotted key in its parameter set.
    value_si : float or numpy.ndarray
        The value in coherent SI units (``si_unit``).
    unit : str
        The unit as written in the file.
    provenance : str
        ``"paper"``, ``"assumed"`` or ``"calibrated"``.
    ref, reason, target : str or None
        Where it comes from (paper), why it was assumed, what it was calibrated to.
    value : float or numpy.ndarray
        The value in ``unit`` (as written, or re-expressed after :meth:`ParameterSet.with_values`).
    si_unit : str
        Label of the SI unit of ``value_si``.
    note : str or None
        Free comment from the file.
    """

    key: str
    value_si: Any
    unit: str
    provenance: str
    ref: str | None = None
    reason: str | None = None
    target: str | None = None
    value: Any = None
    si_unit: str = ""
    note: str | None = None

    @property
    def source(self) -> str:
        """The provenance with its justification, one line (``"paper: Table 1, ..."``)."""
        detail = {"paper": self.ref, "assumed": self.reason, "calibrated": self.target}[self.provenance]
        return f"{self.provenance}: {detail}"

    def to_dict(self) -> dict:
        def plain(v):
            return v.tolist() if isinstance(v, np.ndarray) else v

        out = {"key": self.key, "value": plain(self.value), "unit": self.unit,
               "value_si": plain(self.value_si), "si_unit": self.si_unit,
               "provenance": self.provenance}
        for name in ("ref", "reason", "target", "note"):
            if getattr(self, name) is not None:
                out[name] = getattr(self, name)
        return out


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _parse_parameter(table: Mapping[str, Any], key: str, where: str) -> Parameter:
    extra = set(table) - _PARAM_KEYS
    if extra:
        raise InputError(f"{where}: parameter {key!r} has unknown field(s) {sorted(extra)}; "
                         f"allowed: {sorted(_PARAM_KEYS)}")
    raw = table["value"]
    if _is_number(raw):
        value: Any = float(raw)
        if not math.isfinite(value):
            raise InputError(f"{where}: parameter {key!r} has a non-finite value {raw!r}")
    elif isinstance(raw, list) and raw and all(_is_number(v) for v in raw):
        value = np.asarray(raw, dtype=float)
        if not np.all(np.isfinite(value)):
            raise InputError(f"{where}: parameter {key!r} has non-finite values")
    else:
        raise InputError(f"{where}: parameter {key!r} value must be a number or a list of "
                         f"numbers, got {raw!r}")
    if "unit" not in table:
        raise InputError(f"{where}: parameter {key!r} has no unit (write unit = \"1\" for a "
                         "dimensionless value)")
    unit = table["unit"]
    if not isinstance(unit, str):
        raise InputError(f"{where}: parameter {key!r} unit must be a string, got {unit!r}")
    try:
        factor, si_unit = si_conversion(unit)
    except UnitError as exc:
        raise InputError(f"{where}: parameter {key!r}: {exc}") from exc
    prov = table.get("provenance")
    if prov is None:
        raise InputError(f"{where}: parameter {key!r} has no provenance "
                         f"(one of {', '.join(PROVENANCES)})")
    if prov not in PROVENANCES:
        raise InputError(f"{where}: parameter {key!r} provenance {prov!r} is not one of "
                         f"{', '.join(PROVENANCES)}")
    needed = PROVENANCES[prov]
    detail = table.get(needed)
    if not isinstance(detail, str) or not detail.strip():
        raise InputError(f"{where}: parameter {key!r} has provenance {prov!r} but no "
                         f"{needed!r} saying {'where in the paper' if prov == 'paper' else 'why' if prov == 'assumed' else 'what it was fitted to'}")
    texts = {}
    for name in ("ref", "reason", "target", "note"):
        v = table.get(name)
        if v is not None and not isinstance(v, str):
            raise InputError(f"{where}: parameter {key!r} field {name!r} must be a string")
        texts[name] = v
    return Parameter(key=key, value_si=value * factor, unit=unit, provenance=prov,
                     value=value, si_unit=si_unit, **texts)


def _walk(table: Mapping[str, Any], prefix: str, where: str,
          params: dict[str, Parameter], options: dict[str, Any]) -> None:
    for name, item in table.items():
        key = f"{prefix}{name}"
        if isinstance(item, dict):
            if "value" in item:
                params[key] = _parse_parameter(item, key, where)
            elif set(item) & {"unit", "provenance"}:
                raise InputError(f"{where}: parameter {key!r} has no value")
            else:
                _walk(item, key + ".", where, params, options)
        elif isinstance(item, list) and any(isinstance(v, dict) for v in item):
            raise InputError(f"{where}: {key!r} is an array of tables; use named sub-tables "
                             "instead (every parameter needs a dotted key)")
        elif isinstance(item, (list, str, bool, int, float)):
            options[key] = item
        else:  # dates and times
            raise InputError(f"{where}: option {key!r} has an unsupported type "
                             f"{type(item).__name__}")


@dataclass(frozen=True)
class ParameterSet:
    """A loaded parameter file: physical parameters (SI) and options, addressed by dotted keys.

    Iterating yields the dotted keys of the parameters, in file order. Use :func:`load_params`.

    Attributes
    ----------
    path : pathlib.Path or None
        The file it was read from.
    sha256 : str
        SHA-256 of that file's bytes (for a copy made by :meth:`with_values`, still the source
        file's hash; ``modified`` lists what was changed).
    parameters : dict
        Dotted key -> :class:`Parameter`.
    options : dict
        Dotted key -> plain value (strings, booleans, numbers without units).
    modified : tuple of str
        Keys changed by :meth:`with_values` since loading.
    """

    path: Path | None
    sha256: str
    parameters: Mapping[str, Parameter]
    options: Mapping[str, Any] = field(default_factory=dict)
    modified: tuple[str, ...] = ()

    def __iter__(self) -> Iterator[str]:
        return iter(self.parameters)

    def __len__(self) -> int:
        return len(self.parameters)

    def __contains__(self, key: object) -> bool:
        return key in self.parameters or key in self.options

    def _where(self) -> str:
        return str(self.path) if self.path is not None else "<parameters>"

    def get(self, key: str, unit: str | None = None, *, scalar: bool = False) -> Parameter:
        """The :class:`Parameter` at dotted ``key``; InputError naming file and key if absent.

        ``unit``, when given, is a unit of the dimension the caller needs (``"m"``,
        ``"kg*m^2"``, ``"1"``): a parameter written in a unit of another dimension (``kg`` for
        a diameter) is an InputError, not a number in the wrong unit. Pint counts the radian as
        dimensionless, so an angle and a pure number cannot be told apart; a rotational speed
        is told from a frequency (:func:`has_angle`). ``scalar``: the value must be one number,
        not a list.
        """
        try:
            p = self.parameters[key]
        except KeyError:
            if key in self.options:
                raise InputError(f"{self._where()}: {key!r} is an option "
                                 f"({self.options[key]!r}), not a parameter with a unit") from None
            raise InputError(f"{self._where()}: no parameter {key!r}") from None
        if unit is not None:
            have, want = parse_unit(p.unit).dimensionality, parse_unit(unit).dimensionality
            if have != want:
                raise InputError(f"{self._where()}: parameter {key!r} is in {p.unit!r} "
                                 f"({have}); it needs a unit of {want} such as {unit!r}")
            if (has_angle(unit) and not has_angle(p.unit)
                    and want == parse_unit("1/s").dimensionality):
                # pint takes Hz and 1/s for rad/s with factor 1: a speed would be 2 pi off
                raise InputError(f"{self._where()}: parameter {key!r} is in {p.unit!r}, a "
                                 "frequency without an angle, which pint would read as rad/s "
                                 "(2π too small for revolutions per second); a rotational "
                                 f"speed needs rpm, rev/s or rad/s (such as {unit!r})")
        if scalar and np.ndim(p.value_si) != 0:
            raise InputError(f"{self._where()}: parameter {key!r} needs one number, not a list "
                             f"of {np.size(p.value_si)}")
        return p

    def si(self, key: str, unit: str | None = None, *, scalar: bool = False) -> Any:
        """Value of parameter ``key`` in SI units (float, or ndarray for a list value); ``unit``
        checks its dimension, ``scalar`` that it is one number (:meth:`get`).

        A frequency asked for (``unit`` without an angle, such as ``"Hz"``) and written as an
        angular one (``rad/s``, ``rpm``) is converted by 1 / (2π): pint gives both one
        dimensionality and would take 314.159 rad/s for 314.159 Hz. (The other way round,
        a speed written in Hz, :meth:`get` refuses.)
        """
        p = self.get(key, unit, scalar=scalar)
        if unit is not None and not has_angle(unit) and has_angle(p.unit) and \
                parse_unit(unit).dimensionality == parse_unit("1/s").dimensionality:
            return p.value_si / (2 * math.pi)
        return p.value_si

    def option(self, key: str, default: Any = ...) -> Any:
        """Plain option at ``key``; ``default`` if given and absent, else InputError."""
        if key in self.options:
            return self.options[key]
        if default is not ...:
            return default
        raise InputError(f"{self._where()}: no option {key!r}")

    def keys(self, prefix: str = "") -> list[str]:
        """Dotted parameter keys starting with ``prefix`` (e.g. ``"driving."``)."""
        return [k for k in self.parameters if k.startswith(prefix)]

    def group(self, prefix: str) -> dict[str, Parameter]:
        """Parameters directly and indirectly under ``prefix``, keyed relative to it."""
        p = prefix.rstrip(".") + "."
        return {k[len(p):]: v for k, v in self.parameters.items() if k.startswith(p)}

    def option_group(self, prefix: str) -> dict[str, Any]:
        """Options under ``prefix``, keyed relative to it."""
        p = prefix.rstrip(".") + "."
        return {k[len(p):]: v for k, v in self.options.items() if k.startswith(p)}

    def has_group(self, prefix: str) -> bool:
        p = prefix.rstrip(".") + "."
        return any(k.startswith(p) for k in self.parameters) or any(
            k.startswith(p) for k in self.options)

    def check_known(self, patterns: Sequence[str], prefix: str = "", *, what: str) -> None:
        """InputError naming every key under ``prefix`` that no pattern matches.

        Readers look their keys up by name, so a misspelt one (``referal``, a table
        ``[driven.dampin]``) would otherwise be skipped and its default used without a word.
        ``patterns`` are dotted keys relative to ``prefix``; a ``*`` segment matches any one
        name (``"disks.*.J"``). ``what`` says what the keys belong to, for the message.
        """
        wanted = [p.split(".") for p in patterns]

        def known(rel: str) -> bool:
            parts = rel.split(".")
            return any(len(w) == len(parts) and all(a in ("*", b) for a, b in zip(w, parts))
                       for w in wanted)

        keys = [k for k in [*self.parameters, *self.options] if k.startswith(prefix)]
        unknown = [k for k in keys if not known(k[len(prefix):])]
        if not unknown:
            return
        spelled = [p for p in patterns if "*" not in p]
        hints = []
        for k in unknown:
            near = difflib.get_close_matches(k[len(prefix):], spelled, n=1, cutoff=0.75)
            hints.append(f"{k!r}" + (f" (did you mean {prefix + near[0]!r}?)" if near else ""))
        # what the first unknown key's table takes (or, for an unknown table, the tables)
        group = unknown[0][len(prefix):].split(".")[0]
        same = [p.split(".", 1)[1].replace("*", "<name>") for p in patterns
                if "." in p and p.split(".")[0] == group]
        takes = (f"[{prefix}{group}] takes {', '.join(same)}" if same else
                 f"it takes {', '.join(prefix + g for g in dict.fromkeys(p.split('.')[0] for p in patterns))}")
        raise InputError(f"{self._where()}: unknown key{'s' if len(unknown) > 1 else ''} "
                         f"{', '.join(hints)} in {what}; {takes}")

    def with_values(self, values: Mapping[str, Any], *, provenance: str = "calibrated",
                    target: str | None = None, reason: str | None = None,
                    ref: str | None = None) -> ParameterSet:
        """A copy with some parameters replaced by new SI values.

        Parameters
        ----------
        values : mapping
            Dotted key -> new value in SI units (the key must exist; its unit is kept and the
            written value is re-expressed in it).
        provenance : str
            Provenance of the new values (default ``"calibrated"``).
        target, reason, ref : str, optional
            The justification that ``provenance`` requires (``target`` for calibrated, ...).

        Returns
        -------
        ParameterSet
            A new set; ``modified`` lists the changed keys. The original is unchanged.
        """
        if provenance not in PROVENANCES:
            raise InputError(f"provenance {provenance!r} is not one of {', '.join(PROVENANCES)}")
        detail = {"ref": ref, "reason": reason, "target": target}
        needed = PROVENANCES[provenance]
        if not detail[needed]:
            raise InputError(f"with_values(provenance={provenance!r}) needs {needed}=...")
        new = dict(self.parameters)
        for key, v in values.items():
            old = self.get(key)
            factor, _ = si_conversion(old.unit)
            arr = np.asarray(v, dtype=float)
            if arr.shape != np.shape(old.value_si):
                raise InputError(f"{self._where()}: new value for {key!r} has shape {arr.shape}, "
                                 f"expected {np.shape(old.value_si)}")
            if not np.all(np.isfinite(arr)):
                raise InputError(f"{self._where()}: new value for {key!r} is not finite")
            value_si = float(arr) if arr.ndim == 0 else arr
            new[key] = replace(old, value_si=value_si, value=value_si / factor,
                               provenance=provenance, ref=ref, reason=reason, target=target)
        modified = tuple(dict.fromkeys((*self.modified, *values)))
        return replace(self, parameters=new, modified=modified)

    def to_dict(self) -> dict:
        """Plain dict: path, sha256, modified keys, parameters (with SI values) and options."""
        return {
            "path": str(self.path) if self.path is not None else None,
            "sha256": self.sha256,
            "modified": list(self.modified),
            "parameters": {k: p.to_dict() for k, p in self.parameters.items()},
            "options": dict(self.options),
        }

    def to_toml(self) -> str:
        """The set written back as TOML in this module's format (values in their own units).

        Reading the text back with :func:`loads_params` gives the same SI values and provenances.
        """
        lines = []
        if self.path is not None:
            lines.append(f"# derived from {self.path} (sha256 {self.sha256})")
        for key, value in self.options.items():
            lines.append(f"{_toml_key(key)} = {_toml_value(value)}")
        for key, p in self.parameters.items():
            fields = [f"value = {_toml_value(p.value)}", f"unit = {_toml_value(p.unit)}",
                      f"provenance = {_toml_value(p.provenance)}"]
            for name in ("ref", "reason", "target", "note"):
                if getattr(p, name) is not None:
                    fields.append(f"{name} = {_toml_value(getattr(p, name))}")
            lines.append(f"{_toml_key(key)} = {{ {', '.join(fields)} }}")
        return "\n".join(lines) + "\n"


def _toml_key(key: str) -> str:
    parts = key.split(".")
    return ".".join(p if p.replace("_", "").replace("-", "").isalnum() else _toml_value(p)
                    for p in parts)


def _toml_value(v: Any) -> str:
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        escaped = v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
        return f'"{escaped}"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def loads_params(text: str, *, path: str | Path | None = None) -> ParameterSet:
    """Parse parameter-file text (see the module docstring for the format).

    Parameters
    ----------
    text : str
        TOML text.
    path : str or Path, optional
        Name used in error messages and kept as ``.path``.
    """
    where = str(path) if path is not None else "<parameters>"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{where}: not valid TOML: {exc}") from exc
    params: dict[str, Parameter] = {}
    options: dict[str, Any] = {}
    _walk(data, "", where, params, options)
    return ParameterSet(path=Path(path) if path is not None else None,
                        sha256=hashlib.sha256(text.encode("utf-8")).hexdigest(),
                        parameters=params, options=options)


def load_params(path: str | Path) -> ParameterSet:
    """Load a parameter file (TOML, values with unit and provenance) with values in SI.

    Parameters
    ----------
    path : str or Path
        The TOML file.

    Returns
    -------
    ParameterSet
        ``.si(key)`` SI value, ``.get(key)`` the :class:`Parameter`, ``.path``, ``.sha256``
        (of the file's bytes), ``.to_dict()``, ``.with_values(...)``.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    toolkit.errors.InputError
        Invalid TOML, a value without unit or provenance, an unknown unit, ... (naming the file
        and the dotted key).
    """
    path = Path(path)
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text ({exc})") from exc
    ps = loads_params(text, path=path)
    return replace(ps, sha256=hashlib.sha256(raw).hexdigest())


__all__ = ["PROVENANCES", "Parameter", "ParameterSet", "has_angle", "load_params",
           "loads_params", "si_conversion"]
