"""Lumped torsional shaft lines with rigid gear meshes and branches: J, C, K, modes (Eq. 16-17).

A shaft line is a set of *disks* (rigid inertias), elastic *sections* (shafts, couplings, torque
meters) between two disks turning at the same speed, and rigid *meshes* between disks on
different shafts. Disks joined by meshes move as one degree of freedom (DOF).

Referral rule (stated once, used everywhere)
--------------------------------------------
One disk is the *reference* (default: the clutch member, ``input``); every disk ``d`` has a speed
ratio ``n_d = omega_d / omega_ref > 0`` fixed by the meshes. The DOF coordinate ``q`` is the
angle *referred to the reference shaft*; a disk's physical angle is ``theta_d = n_d * q``. Energy
equivalence then gives, for a disk and for a section whose two ends turn at ``n``::

    J_ref = n**2 * J        K_ref = n**2 * k        c_ref = n**2 * c

(speed ratio squared for inertia, stiffness and damping alike), and a physical torque ``T`` acting
on disk ``d`` enters the referred equations as the generalised torque ``n_d * T``.

Sign convention across a mesh
-----------------------------
Every shaft's angle, speed and torque are measured positive in that shaft's *own running
direction*. An external mesh reverses the physical sense of rotation, but with this convention
the constraint is ``theta_a = ratio * theta_b`` with ``ratio = omega_a / omega_b > 0`` and a torque
that drives ``a`` forward appears on ``b`` as ``ratio`` times that torque driving ``b`` forward
(power is conserved; there is no sign flip anywhere, unlike OpenTorsion's undocumented one).

Section torque
--------------
``T = k * (theta_from - theta_to)`` in *physical* angles of the section's own shaft, i.e.
``k * n * (q_from - q_to)`` (an end named ``"ground"`` is the fixed frame, angle 0): positive when the ``from`` end leads, i.e. when the section transmits
torque from ``from`` to ``to``. The bundled lines orient every section along the bench's normal
power flow (motor -> clutch -> gearbox -> load). This is the elastic (twist) torque that a strain
torque meter reads; :meth:`ShaftLine.section_torques` adds the section's dashpot torque when
velocities are given and the damping model has section dashpots.

Damping models: see :mod:`toolkit.modal` (the paper's "internal damping coefficient 0.064" is
undefined; five readings are offered).

Bundled bench lines (``data/params/bench-driving.toml``, ``bench-driven.toml``)
------------------------------------------------------------------------------
Driving side (Table 1), 3 DOF, reference = input = ``clutch_driving``; disks ``engaging_rotor``,
``inertia_disk``, ``clutch_driving``; sections ``engaging_rotor`` (engaging_rotor -> inertia_disk,
78.20 kN·m/rad) and ``clutch_shaft`` (inertia_disk -> clutch_driving, 326.29 kN·m/rad).

Driven side (Table 2), 5 DOF, reference = input = ``clutch_driven``; disks ``clutch_driven``,
``pinion``, ``gearwheel``, ``load_rotor``, ``pinion_b1``, ``inertia_disk_b1``, ``working_rotor``;
meshes pinion:gearwheel 3:1 and pinion_b1:gearwheel 3:1 (both pinions at 3x the gearwheel), so the
DOFs are ``clutch_driven``, ``pinion+gearwheel+pinion_b1``, ``load_rotor``, ``inertia_disk_b1``,
``working_rotor``; sections ``torque_meter`` (clutch_driven -> pinion, 46.45), ``load_rotor``
(gearwheel -> load_rotor, 49.35), ``working_rotor`` (working_rotor -> inertia_disk_b1, 78.20) and
``branch_shaft`` (inertia_disk_b1 -> pinion_b1, 71.79). The clutch torque is applied at the input
DOF (Eq. 16 with +T_s on the driving side, Eq. 17 with -T_s on the driven side).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from toolkit.errors import InputError
from toolkit.modal import DAMPING_MODELS, Damping, ModalResult, damping_matrix, modal_analysis
from toolkit.params import ParameterSet, has_angle, load_params

#: Name of the fixed frame: a section from or to ``"ground"`` is a support (a grounded spring).
GROUND = "ground"

#: The keys of a shaft line in a parameter file (docs/shafting.md); ``*`` is a disk, section or
#: mesh name. Any other key under the line is an error (a misspelt one would be skipped).
LINE_KEYS = ("input", "reference", "disks.*.J", "sections.*.from", "sections.*.to",
             "sections.*.k", "sections.*.c", "sections.*.eta", "meshes.*.a", "meshes.*.b",
             "meshes.*.ratio", "damping.model", "damping.zeta", "damping.f_ref",
             "damping.reference_mode", "damping.rayleigh_modes")




@dataclass(frozen=True)
class Disk:
    """A rigid inertia (a component row of Tables 1-2, "a lumped parameter model ... of a chained
    system", Sec. 2.2). ``J`` physical kg·m²; ``speed_ratio`` omega/omega_ref; ``dof`` index."""

    name: str
    J: float
    speed_ratio: float
    dof: int
    source: str = ""


@dataclass(frozen=True)
class Section:
    """An elastic section between two disks on one shaft (a stiffness entry of Tables 1-2; how
    the rows are read is docs/shafting.md §2, not the paper's).

    ``k`` N·m/rad and ``c`` N·m·s/rad are physical (on the section's own shaft, speed ratio
    ``speed_ratio``); ``eta`` is the loss factor for the ``loss_factor`` model (or None).
    """

    name: str
    a: str
    b: str
    k: float
    c: float = 0.0
    eta: float | None = None
    speed_ratio: float = 1.0
    source: str = ""


@dataclass(frozen=True)
class Mesh:
    """A rigid gear mesh: ``omega_a = ratio * omega_b`` (each positive in its own direction).

    Not a paper element: Table 2 has a "-" stiffness between the pinion and the gearwheel, read
    as a rigid mesh of the 3:1 gearbox (Table 3; docs/shafting.md §2)."""

    name: str
    a: str
    b: str
    ratio: float
    source: str = ""


@dataclass(frozen=True, eq=False)
class ShaftLine:
    """A shaft line assembled and referred to one shaft (Eq. 16 / Eq. 17 matrices).

    Attributes
    ----------
    name : str
        ``"driving"``, ``"driven"`` or the file's name for the line.
    dof_names : tuple of str
        One name per DOF; a DOF holding several mesh-joined disks is named ``"a+b+c"``.
    J : ndarray (ndof,)
        Referred inertias, kg·m² (``sum n_d**2 J_d`` over the DOF's disks).
    K, C : ndarray (ndof, ndof)
        Referred stiffness N·m/rad and damping N·m·s/rad.
    sections : tuple of str
        Section names, in the order of the last axis of section torques.
    input_dof : int
        Index of the DOF of the clutch member where the clutch torque acts.
    reference_shaft : str
        The disk whose speed is the reference (speed ratio 1).
    disks, section_specs, meshes : tuples of :class:`Disk`, :class:`Section`, :class:`Mesh`
    damping : :class:`Damping`
    section_stiffness : ndarray (nsec, ndof)
        ``T = section_stiffness @ q`` gives physical elastic section torques (N·m).
    section_damping : ndarray (nsec, ndof)
        ``section_damping @ q_dot`` gives physical section dashpot torques (N·m).
    input_ratio : float
        Speed ratio of the input disk; a physical torque T on it is the generalised force
        ``input_ratio * T``.
    source : dict
        Where it came from (path, sha256, prefix).
    """

    name: str
    dof_names: tuple[str, ...]
    J: np.ndarray
    K: np.ndarray
    C: np.ndarray
    sections: tuple[str, ...]
    input_dof: int
    reference_shaft: str
    disks: tuple[Disk, ...]
    section_specs: tuple[Section, ...]
    meshes: tuple[Mesh, ...]
    damping: Damping
    section_stiffness: np.ndarray
    section_damping: np.ndarray
    input_ratio: float = 1.0
    source: Mapping[str, Any] = field(default_factory=dict)

    @property
    def ndof(self) -> int:
        return len(self.dof_names)

    @property
    def M(self) -> np.ndarray:
        """Referred inertia matrix ``diag(J)``, kg·m²."""
        return np.diag(self.J)

    def dof_of(self, disk: str) -> int:
        """Index of the DOF that carries ``disk``."""
        for d in self.disks:
            if d.name == disk:
                return d.dof
        raise InputError(f"shaft line {self.name!r} has no disk {disk!r}; disks: "
                         f"{[d.name for d in self.disks]}")

    def section_index(self, name: str) -> int:
        try:
            return self.sections.index(name)
        except ValueError:
            raise InputError(f"shaft line {self.name!r} has no section {name!r}; sections: "
                             f"{list(self.sections)}") from None

    def section_torques(self, theta: np.ndarray, omega: np.ndarray | None = None) -> np.ndarray:
        """Physical torques in the sections, N·m, on their own shafts.

        Parameters
        ----------
        theta : array (..., ndof)
            Referred angles, rad.
        omega : array (..., ndof), optional
            Referred speeds, rad/s; if given, section dashpot torques are added.

        Returns
        -------
        ndarray (..., nsections)
            ``k (theta_from - theta_to)`` (+ ``c (omega_from - omega_to)``), physical.
        """
        out = np.asarray(theta) @ self.section_stiffness.T
        if omega is not None:
            out = out + np.asarray(omega) @ self.section_damping.T
        return out

    def physical_angles(self, theta: np.ndarray) -> dict[str, np.ndarray]:
        """Physical angle of every disk (rad, own running direction) from referred ``theta``."""
        theta = np.asarray(theta)
        return {d.name: d.speed_ratio * theta[..., d.dof] for d in self.disks}

    def modes(self, fixed: Sequence[str] = ()) -> ModalResult:
        """Natural frequencies and mode shapes; ``fixed``: DOF or disk names held at zero.

        Free-free by default (the paper's Eq. 16-17 have no ground).
        """
        keep = np.ones(self.ndof, dtype=bool)
        names = []
        for f in fixed:
            idx = self.dof_names.index(f) if f in self.dof_names else self.dof_of(f)
            keep[idx] = False
            names.append(self.dof_names[idx])
        if not keep.any():
            raise InputError("every DOF is fixed")
        sub = np.ix_(keep, keep)
        return modal_analysis(self.J[keep], self.K[sub], self.C[sub],
                              [n for n, k in zip(self.dof_names, keep) if k], names)

    def with_damping(self, damping: Damping) -> ShaftLine:
        """The same line with another damping model (C and section dashpots rebuilt). For a
        line read from a file, explicit damping needs the file's dashpots (a bench file's
        ``[shafting.damping] model = "explicit"`` or ``--damping explicit`` on a line without
        them ran undamped); a line built in code may be explicit with none."""
        if damping.model == "explicit" and self.source.get("path"):
            _require_dashpots(self.section_specs, str(self.source["path"]))
        rows = self.section_stiffness / np.array([s.k for s in self.section_specs])[:, None]
        C, c_sec = damping_matrix(self.J, self.K, damping, self.section_specs, rows)
        specs = tuple(replace(s, c=c) for s, c in zip(self.section_specs, c_sec))
        return replace(self, C=C, damping=damping, section_specs=specs,
                       section_damping=rows * c_sec[:, None])

    def to_dict(self) -> dict:
        return {
            "name": self.name, "dof_names": list(self.dof_names), "J": self.J.tolist(),
            "K": self.K.tolist(), "C": self.C.tolist(), "sections": list(self.sections),
            "input_dof": self.input_dof, "reference_shaft": self.reference_shaft,
            "input_ratio": self.input_ratio,
            "disks": [vars(d) for d in self.disks],
            "section_specs": [vars(s) for s in self.section_specs],
            "meshes": [vars(m) for m in self.meshes],
            "damping": {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                        for k, v in vars(self.damping).items()},
            "source": dict(self.source),
        }


def _require_dashpots(sections, where: str) -> None:
    """InputError unless a section has a dashpot: ``c`` defaults to 0, so explicit damping of
    a file's line without any ran undamped while saying 'explicit'."""
    if not any(s.c > 0 for s in sections):
        raise InputError(f"{where}: explicit damping: no section has a dashpot c > 0 (give c "
                         "in N*m*s/rad per section, or use model 'none' for no damping)")


def build_shaft_line(disks: Mapping[str, float] | Sequence[Disk], sections: Sequence[Section],
                     meshes: Sequence[Mesh] = (), *, input: str, reference: str | None = None,
                     damping: Damping | None = None, name: str = "line",
                     source: Mapping[str, Any] | None = None) -> ShaftLine:
    """Assemble a shaft line: merge mesh-joined disks, refer J, K, C to ``reference``.

    The matrices J, C, K of Eq. (16)-(17). The referral rule (n² for J, k and c) is not the
    paper's, which gives none: it is the energy-consistent one (module docstring; the paper's
    Eq. (11) refers by 1/i, docs/shafting.md §3).

    Parameters
    ----------
    disks : mapping name -> J (kg·m², physical) or sequence of :class:`Disk`
    sections : elastic sections (physical k N·m/rad, c N·m·s/rad, eta)
    meshes : rigid meshes (``omega_a = ratio * omega_b``)
    input : disk where the clutch torque acts
    reference : disk whose shaft speed is the reference (default ``input``)
    damping : damping model (default none)

    Returns
    -------
    ShaftLine

    Raises
    ------
    InputError
        Unknown disk names, a section between disks at different speeds or on one DOF, an
        inconsistent gear loop, a line that is not connected, non-positive values.
    """
    if isinstance(disks, Mapping):
        disk_J = {k: float(v) for k, v in disks.items()}
        disk_src = {k: "" for k in disks}
    else:
        disk_J = {d.name: float(d.J) for d in disks}
        disk_src = {d.name: d.source for d in disks}
    names = list(disk_J)
    where = f"shaft line {name!r}"
    for n, v in disk_J.items():
        if not v > 0:
            raise InputError(f"{where}: disk {n!r} inertia must be > 0, got {v}")
    if GROUND in disk_J:
        raise InputError(f"{where}: {GROUND!r} is reserved for the fixed frame")
    for item in [*sections, *meshes]:
        for end in (item.a, item.b):
            if end not in disk_J and not (end == GROUND and isinstance(item, Section)
                                          and item.a != item.b):
                raise InputError(f"{where}: {item.name!r} refers to unknown disk {end!r}; "
                                 f"disks: {names}")
    for s in sections:
        if not s.k > 0 or s.c < 0:
            raise InputError(f"{where}: section {s.name!r} needs k > 0 and c >= 0")
    for m in meshes:
        if not m.ratio > 0:
            raise InputError(f"{where}: mesh {m.name!r} ratio must be > 0 (speeds are positive in "
                             f"each shaft's own running direction), got {m.ratio}")
    if len({s.name for s in sections}) != len(sections):
        raise InputError(f"{where}: duplicate section names")
    reference = reference or input
    if input not in disk_J or reference not in disk_J:
        raise InputError(f"{where}: input {input!r} / reference {reference!r} must be disks: {names}")

    # speed ratios by graph traversal from the reference (sections: equal speed; meshes: ratio)
    edges: dict[str, list[tuple[str, float, str]]] = {n: [] for n in names}
    for s in sections:
        if GROUND in (s.a, s.b):
            continue
        edges[s.a].append((s.b, 1.0, s.name))
        edges[s.b].append((s.a, 1.0, s.name))
    for m in meshes:
        edges[m.a].append((m.b, 1.0 / m.ratio, m.name))  # n_b = n_a / ratio
        edges[m.b].append((m.a, m.ratio, m.name))
    ratio = {reference: 1.0}
    stack = [reference]
    while stack:
        u = stack.pop()
        for v, factor, via in edges[u]:
            nv = ratio[u] * factor
            if v not in ratio:
                ratio[v] = nv
                stack.append(v)
            elif not math.isclose(ratio[v], nv, rel_tol=1e-12):
                raise InputError(f"{where}: inconsistent speed ratios around {via!r} "
                                 f"({v} at {ratio[v]:g} and {nv:g} times the reference; a "
                                 "section joins two disks turning at the same speed)")
    unreached = [n for n in names if n not in ratio]
    if unreached:
        raise InputError(f"{where}: disk(s) {unreached} are not connected to {reference!r}")

    # DOFs: connected components of the mesh graph, in order of first disk
    parent = {n: n for n in names}

    def root(n):
        while parent[n] != n:
            parent[n] = parent[parent[n]]
            n = parent[n]
        return n

    for m in meshes:
        ra, rb = root(m.a), root(m.b)
        if ra != rb:
            parent[rb] = ra
    groups: dict[str, list[str]] = {}
    for n in names:
        groups.setdefault(root(n), []).append(n)
    dof_names = tuple("+".join(g) for g in groups.values())
    dof_index = {n: i for i, g in enumerate(groups.values()) for n in g}
    ndof = len(dof_names)

    J = np.zeros(ndof)
    for n in names:
        J[dof_index[n]] += ratio[n] ** 2 * disk_J[n]
    rows = np.zeros((len(sections), ndof))
    specs = []
    for i, s in enumerate(sections):
        if GROUND in (s.a, s.b):
            end = s.b if s.a == GROUND else s.a
            sign = 1.0 if s.a == end else -1.0
            rows[i, dof_index[end]] += sign * ratio[end]
            specs.append(replace(s, speed_ratio=ratio[end]))
            continue
        if dof_index[s.a] == dof_index[s.b]:
            raise InputError(f"{where}: section {s.name!r} joins disks that a mesh already "
                             "holds rigidly together")
        n = ratio[s.a]
        rows[i, dof_index[s.a]] += n
        rows[i, dof_index[s.b]] -= n
        specs.append(replace(s, speed_ratio=n))
    k = np.array([s.k for s in sections], dtype=float)
    K = rows.T @ np.diag(k) @ rows  # = sum n^2 k (e_a - e_b)(e_a - e_b)^T
    damping = damping or Damping(model="none")
    C, c_sec = damping_matrix(J, K, damping, specs, rows)
    specs = tuple(replace(s, c=c) for s, c in zip(specs, c_sec))
    disk_objs = tuple(Disk(n, disk_J[n], ratio[n], dof_index[n], disk_src[n]) for n in names)
    return ShaftLine(name=name, dof_names=dof_names, J=J, K=K, C=C,
                     sections=tuple(s.name for s in sections), input_dof=dof_index[input],
                     reference_shaft=reference, disks=disk_objs, section_specs=specs,
                     meshes=tuple(meshes), damping=damping, section_stiffness=rows * k[:, None],
                     section_damping=rows * c_sec[:, None], input_ratio=ratio[input],
                     source=dict(source or {}))


def _side_prefix(ps: ParameterSet, side: str | None) -> str:
    candidates = ([f"{side}.", f"shafting.{side}."] if side else []) + [""]
    for p in candidates:
        if ps.has_group(p + "disks") if p else ps.has_group("disks"):
            return p
    raise InputError(f"{ps.path}: no shaft line for side {side!r} (expected tables "
                     f"[{side}.disks.<name>] or [shafting.{side}.disks.<name>])")


def _names_under(ps: ParameterSet, prefix: str) -> list[str]:
    p = prefix.rstrip(".") + "."
    seen = dict.fromkeys(k[len(p):].split(".")[0] for k in [*ps.parameters, *ps.options]
                         if k.startswith(p))
    return list(seen)


def shaft_line_from_params(ps: ParameterSet, side: str | None = None, *,
                           damping: Damping | None = None) -> ShaftLine:
    """Build the line of ``side`` from a loaded parameter set (format: docs/shafting.md).

    The line is looked for under ``<side>.``, then ``shafting.<side>.``, then the top level.
    ``damping`` overrides the file's damping model. Every error names the file.
    """
    try:
        return _shaft_line_from_params(ps, side, damping)
    except InputError as exc:
        where = str(ps.path)
        if ps.path is None or str(exc).startswith(where):
            raise
        raise InputError(f"{where}: {exc}") from None


def damping_from_params(ps: ParameterSet, prefix: str, default_model: str) -> Damping:
    """The damping model a parameter table states (``model``, ``zeta``, ``f_ref``,
    ``reference_mode``, ``rayleigh_modes`` under ``prefix``): a shaft line's ``[damping]``
    (default model ``"none"``) or a bench file's ``[shafting.damping]`` override (default
    ``"modal"``), read by one piece of code so that both take the same keys and checks."""
    where = str(ps.path)
    model = ps.option(prefix + "model", default_model)
    zeta = ps.si(prefix + "zeta", "1") if prefix + "zeta" in ps.parameters else None
    f_ref = None
    if prefix + "f_ref" in ps.parameters:
        fp = ps.get(prefix + "f_ref", "Hz", scalar=True)
        # a frequency (Hz) is 2 pi f; an angular frequency (rad/s, rpm) already is omega,
        # though pint gives both one dimensionality
        f_ref = fp.value_si if has_angle(fp.unit) else 2 * math.pi * fp.value_si
    src = ps.get(prefix + "zeta").source if zeta is not None else ""

    def whole(v):
        return isinstance(v, int) and not isinstance(v, bool)

    ref_mode = ps.option(prefix + "reference_mode", 1)
    if not whole(ref_mode):
        raise InputError(f"{where}: {prefix}reference_mode = {ref_mode!r}: give the "
                         "number of an elastic mode (1 = the first)")
    pair = ps.option(prefix + "rayleigh_modes", [1, 2])
    if not (isinstance(pair, list) and len(pair) == 2 and all(whole(v) for v in pair)):
        raise InputError(f"{where}: {prefix}rayleigh_modes = {pair!r}: give two "
                         "elastic mode numbers, e.g. [1, 2]")
    return Damping(model=model, zeta=zeta, omega_ref=f_ref, reference_mode=ref_mode,
                   rayleigh_modes=tuple(pair), source=src)


def _shaft_line_from_params(ps: ParameterSet, side: str | None, damping: Damping | None) -> ShaftLine:
    where = str(ps.path)
    pre = _side_prefix(ps, side)
    ps.check_known(LINE_KEYS, pre, what=f"shaft line {side or 'of the file'!r}")
    disks = []
    for n in _names_under(ps, pre + "disks"):
        p = ps.get(f"{pre}disks.{n}.J", "kg*m^2", scalar=True)
        disks.append(Disk(n, p.value_si, 1.0, -1, p.source))
    sections = []
    for n in _names_under(ps, pre + "sections"):
        base = f"{pre}sections.{n}"
        try:
            a, b = ps.option(base + ".from"), ps.option(base + ".to")
        except InputError:
            raise InputError(f"{where}: section {base!r} needs from = \"<disk>\" and "
                             "to = \"<disk>\"") from None
        kp = ps.get(base + ".k", "N*m/rad", scalar=True)
        c = ps.si(base + ".c", "N*m*s/rad", scalar=True) if base + ".c" in ps.parameters else 0.0
        eta = ps.si(base + ".eta", "1", scalar=True) if base + ".eta" in ps.parameters else None
        sections.append(Section(n, a, b, kp.value_si, c, eta, 1.0, kp.source))
    meshes = []
    for n in _names_under(ps, pre + "meshes"):
        base = f"{pre}meshes.{n}"
        try:
            a, b = ps.option(base + ".a"), ps.option(base + ".b")
        except InputError:
            raise InputError(f"{where}: mesh {base!r} needs a = \"<disk>\" and b = \"<disk>\"") from None
        rp = ps.get(base + ".ratio", "1", scalar=True)
        meshes.append(Mesh(n, a, b, rp.value_si, rp.source))
    if damping is None:
        damping = damping_from_params(ps, pre + "damping.", "none")
    if damping.model == "explicit":
        _require_dashpots(sections, where)
    try:
        inp = ps.option(pre + "input")
    except InputError:
        raise InputError(f"{where}: shaft line needs {pre}input = \"<disk of the clutch member>\"") from None
    return build_shaft_line(disks, sections, meshes, input=inp,
                            reference=ps.option(pre + "reference", None), damping=damping,
                            name=side or (Path(where).stem if ps.path else "line"),
                            source={"path": where, "sha256": ps.sha256, "prefix": pre})


def load_shaft_line(path: str | Path | ParameterSet, side: str = "driving", *,
                    damping: Damping | None = None) -> ShaftLine:
    """Load one side's shaft line from a parameter file (or a loaded :class:`ParameterSet`).

    Parameters
    ----------
    path : str, Path or ParameterSet
        TOML parameter file, e.g. ``toolkit.resources.bundled("params", "bench-driven.toml")``.
    side : {"driving", "driven"} or another table name
        The line is read from ``[<side>...]`` (or ``[shafting.<side>...]``, or the top level).
    damping : Damping, optional
        Override the file's damping model.

    Returns
    -------
    ShaftLine
        Referred to the file's ``reference`` disk (default the clutch member ``input``).
    """
    ps = path if isinstance(path, ParameterSet) else load_params(path)
    return shaft_line_from_params(ps, side, damping=damping)


__all__ = ["GROUND", "DAMPING_MODELS", "Damping", "Disk", "Mesh", "ModalResult", "Section", "ShaftLine",
           "build_shaft_line", "damping_matrix", "load_shaft_line", "modal_analysis",
           "shaft_line_from_params"]
