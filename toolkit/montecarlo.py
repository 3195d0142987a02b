"""Monte Carlo of the engagement over the random ratchet-pawl position (Eq. (18)-(19)).

The relative angle φ_r between ratchet and pawl at the moment the pawl drops in is uniform on
[0, φ_rmax], φ_rmax = 2π/(b·z_p) (Eq. (18)); the driving member accelerates freely through it
under M_in, so ω_r = sqrt(2·M_in·φ_r/J_in) and ω_r² (not ω_r) is uniform on [0, ω_rmax²]
(Eq. (19)). Stated uncertainties of other parameters (:class:`Uncertainty`) may be drawn with
it. Trials run through the batched path of :mod:`toolkit.engagement`; the functions are also
available as ``toolkit.engagement.montecarlo`` and friends.

Sampling. By default the draws are stratified (Latin hypercube sampling, McKay, Beckman &
Conover 1979): each input's n uniforms fall one in each of n equal strata, in an independent
random order per input. Every trial is still a draw from the stated distribution, but the
samples cover it evenly, in particular its tails: the extreme-value p-values of the validation
(``toolkit.validation.orderstats``) read the top and bottom of the predicted distribution,
which n iid draws leave sparse and seed-dependent (with 2,000 iid draws the maximum's test
rejected a right model in 3.5-9 % of campaigns, depending on the seed; stratified, in 5.5 % for
each of three seeds: docs/report.md, from scripts/example_verdict.py). ``stratified=False`` gives the plain iid draws. The standard error
of an iid mean, sd/sqrt(n), overstates the error of a stratified mean; it is kept where it is
used (V&V 20's input uncertainty), which errs on the safe side.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pandas as pd

from ingest.amplitude import DEFINITIONS
from toolkit.clutch import omega_r_from_phi, phi_r_max
from toolkit.engagement import (BAND_CHUNK, CLUTCH_KEYS, BenchParams, _as_bench,
                                _line_amplitudes, _loads)
from toolkit.errors import InputError
from toolkit.newmark import DEFAULT_DT, jump_correct
from toolkit.sectionpeaks import SectionPeaks

UNCERTAIN_DISTS = ("uniform", "normal", "lognormal")
#: Clutch parameters a Monte Carlo may vary (b and z_p are integers that set φ_rmax; the
#: inertias come from the shaft lines).
UNCERTAIN_CLUTCH = tuple(k for k in CLUTCH_KEYS if k not in ("b", "z_p"))
#: Number of equally probable levels a damping-ratio distribution is discretised into: every
#: damping value needs its own Newmark step map, so "zeta" is drawn from the K-point
#: quantile discretisation (stratum midpoints) of its distribution.
ZETA_LEVELS = 32
#: Trials per batched clutch solve: the band's bound (:data:`toolkit.engagement.BAND_CHUNK`), one
#: item of either costing the same memory; the line responses then run in blocks of
#: :data:`toolkit.sectionpeaks._PEAK_BLOCK`.
MC_CHUNK = BAND_CHUNK


@dataclass(frozen=True)
class Uncertainty:
    """A stated spread of one parameter around its nominal (bench-file) value.

    Attributes
    ----------
    dist : {"uniform", "normal", "lognormal"}
        ``uniform``: nominal·(1 ± spread) (or nominal ± spread if not relative);
        ``normal``: nominal·(1 + spread·z) with z standard normal truncated to |z| <= 3, so a
        relative spread below 1/3 never flips a sign; ``lognormal``: nominal·exp(spread·z)
        (median = nominal; always relative).
    spread : float
        Relative (fraction of the nominal) unless ``relative`` is False, then in SI units.
    relative : bool
    """

    dist: str
    spread: float
    relative: bool = True

    def __post_init__(self):
        if self.dist not in UNCERTAIN_DISTS:
            raise InputError(f"uncertainty distribution {self.dist!r}: choose one of "
                             f"{UNCERTAIN_DISTS}")
        if not (math.isfinite(self.spread) and self.spread >= 0):
            raise InputError(f"uncertainty spread must be a finite number >= 0, got {self.spread}")
        if self.dist == "lognormal" and not self.relative:
            raise InputError("a lognormal spread is relative (sigma of log)")

    def ppf(self, nominal: float, q: np.ndarray) -> np.ndarray:
        """Values at probabilities ``q`` (inverse CDF), SI."""
        from scipy import stats

        q = np.asarray(q, dtype=float)
        if self.dist == "uniform":
            d = (2.0 * q - 1.0) * self.spread
        elif self.dist == "normal":
            d = stats.truncnorm.ppf(q, -3.0, 3.0) * self.spread
        else:
            return nominal * np.exp(self.spread * stats.norm.ppf(q))
        return nominal * (1.0 + d) if self.relative else nominal + d

    def to_dict(self) -> dict:
        return {"dist": self.dist, "spread": self.spread, "relative": self.relative}


def parse_uncertainty(spec) -> Uncertainty:
    """An :class:`Uncertainty` from itself, ``(dist, spread[, "abs"])``, a dict or a string.

    Strings: ``"normal:10%"``, ``"uniform:0.2"`` (relative), ``"normal:0.01abs"`` (absolute, SI),
    ``"lognormal:0.3"``.
    """
    if isinstance(spec, Uncertainty):
        return spec
    if isinstance(spec, Mapping):
        return Uncertainty(str(spec.get("dist")), float(spec.get("spread")),
                           bool(spec.get("relative", True)))
    if isinstance(spec, str):
        dist, sep, rest = spec.partition(":")
        if not sep:
            raise InputError(f"uncertainty {spec!r}: write DIST:SPREAD, e.g. normal:10%")
        rest = rest.strip()
        relative = True
        if rest.endswith("abs"):
            relative, rest = False, rest[:-3]
        try:
            value = float(rest[:-1]) / 100.0 if rest.endswith("%") else float(rest)
        except ValueError:
            raise InputError(f"uncertainty {spec!r}: spread {rest!r} is not a number") from None
        return Uncertainty(dist.strip(), value, relative)
    try:
        dist, spread, *more = spec
    except (TypeError, ValueError):
        raise InputError(f"uncertainty {spec!r}: give (dist, spread) or 'dist:spread'") from None
    return Uncertainty(str(dist), float(spread), not (more and more[0] in ("abs", False)))


def _nominal(bp: BenchParams, name: str) -> float:
    if name in UNCERTAIN_CLUTCH:
        return float(getattr(bp.clutch, name))
    if name == "zeta":
        vals = []
        for line in (bp.driving, bp.driven):
            d = line.damping
            if d.model not in ("modal", "rayleigh") or np.ndim(d.zeta) != 0:
                raise InputError(f"uncertain 'zeta' needs a single damping ratio on both lines "
                                 f"(modal or rayleigh model); {line.name} has {d.model} with "
                                 f"zeta {d.zeta}")
            vals.append(float(d.zeta))
        if abs(vals[0] - vals[1]) > 1e-12 * max(abs(vals[0]), 1e-300):
            raise InputError(f"uncertain 'zeta': the two lines have different damping ratios "
                             f"{vals}; vary them together only when equal")
        return vals[0]
    raise InputError(f"uncertain parameter {name!r} unknown; choose from "
                     f"{', '.join(UNCERTAIN_CLUTCH + ('zeta',))}")


@dataclass(frozen=True, eq=False)
class MonteCarloResult:
    """Monte Carlo samples of the engagement (Eq. (18): φ_r uniform on [0, φ_rmax]).

    Attributes
    ----------
    samples : DataFrame
        One row per trial: ``phi_r`` rad, ``omega_r`` rad/s, one column per uncertain
        parameter (SI), ``spline_peak`` N·m, ``t1``, ``t2`` s, ``omega_rel_lockup`` rad/s and
        one amplitude column per section, named as the section (``"driven.torque_meter"``),
        N·m.
    seed, n : int
    m_in, m_t : float, N·m
    definition : str
    uncertain : dict name -> Uncertainty
    nominal : dict name -> nominal value (SI)
    phi_r_max, omega_r_max : float, rad, rad/s
    dt : float, s
    sections : tuple of str
    stratified : bool
        Latin hypercube draws (True) or iid (False).
    """

    samples: pd.DataFrame
    seed: int
    n: int
    m_in: float
    m_t: float
    definition: str
    uncertain: Mapping[str, Uncertainty]
    nominal: Mapping[str, float]
    phi_r_max: float
    omega_r_max: float
    dt: float
    sections: tuple
    stratified: bool = True

    def to_frame(self) -> pd.DataFrame:
        """The samples (a copy)."""
        return self.samples.copy()

    def to_dict(self) -> dict:
        """Settings and per-column summaries (mean, std, min, 5/50/95 %, max)."""
        summary = {}
        for col in ("omega_r", "spline_peak", *self.sections):
            v = self.samples[col].to_numpy(dtype=float)
            q = np.quantile(v, [0.05, 0.5, 0.95])
            summary[col] = {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1
                            else 0.0, "min": float(v.min()), "q05": float(q[0]),
                            "median": float(q[1]), "q95": float(q[2]), "max": float(v.max())}
        return {"seed": self.seed, "n": self.n, "m_in": self.m_in, "m_t": self.m_t,
                "definition": self.definition, "dt": self.dt, "phi_r_max": self.phi_r_max,
                "omega_r_max": self.omega_r_max, "stratified": self.stratified,
                "uncertain": {k: u.to_dict() for k, u in self.uncertain.items()},
                "nominal": dict(self.nominal), "summary": summary}


def _show_progress(progress) -> bool:
    if progress is None:
        import sys
        return bool(getattr(sys.stderr, "isatty", lambda: False)())
    return bool(progress)


def _uniforms(rng: np.random.Generator, n: int, stratified: bool) -> np.ndarray:
    """n uniforms on [0, 1): iid, or one in each of n equal strata in random order (LHS)."""
    if not stratified:
        return rng.random(n)
    return (rng.permutation(n) + rng.random(n)) / n


def draw_inputs(params, n: int, seed: int, *, m_in: float | None = None,
                uncertain: Mapping[str, Any] | None = None, stratified: bool = True) -> tuple:
    """The random inputs of :func:`montecarlo`, in its fixed draw order.

    Returns ``(phi_r, omega_r, drawn)``: φ_r uniform on [0, φ_rmax] (Eq. (18)), rad;
    ω_r = sqrt(2·M_in·φ_r/J_in), rad/s; ``drawn`` maps each uncertain parameter (sorted by
    name) to its n values, SI. One ``numpy.random.default_rng(seed)`` draws φ_r's uniforms
    first, then n uniforms per parameter (in sorted name order) mapped through its inverse
    CDF; ``stratified`` (default) makes each input's uniforms a Latin hypercube column (one per
    stratum [i/n, (i+1)/n), strata in random order), else they are iid.
    """
    bp = _as_bench(params)
    m_in = bp.m_in if m_in is None else float(m_in)
    unc = {str(k): parse_uncertainty(v) for k, v in sorted((uncertain or {}).items())}
    cp0 = bp.clutch
    rng = np.random.default_rng(seed)
    phi = float(phi_r_max(cp0.b, cp0.z_p)) * _uniforms(rng, int(n), stratified)
    omega_r = omega_r_from_phi(phi, m_in, cp0.J_in)
    drawn = {}
    for k, u in unc.items():
        q = _uniforms(rng, int(n), stratified)
        if k == "zeta":
            q = (np.floor(q * ZETA_LEVELS) + 0.5) / ZETA_LEVELS
        v = u.ppf(_nominal(bp, k), q)
        if not np.all(np.isfinite(v)):
            raise InputError(f"uncertain {k!r} drew non-finite values")
        if k == "zeta" and np.any(v < 0):
            raise InputError(f"uncertain 'zeta' {u} draws negative damping ratios")
        drawn[k] = v
    return phi, omega_r, drawn


def montecarlo(params=None, n: int = 2000, seed: int = 0, *, m_in: float | None = None,
               m_t: float | None = None, uncertain: Mapping[str, Any] | None = None,
               dt: float = DEFAULT_DT, definition: str | None = None,
               progress: bool | None = None, chunk: int = MC_CHUNK,
               stratified: bool = True) -> MonteCarloResult:
    """Monte Carlo of the engagement over the random ratchet-pawl position (Eq. (18)-(19)).

    Each trial draws the relative angle φ_r uniformly on [0, φ_rmax] with φ_rmax = 2π/(b·z_p)
    (Eq. (18)); the driving member accelerates freely through φ_r under M_in, so the relative
    speed at contact is ω_r = sqrt(2·M_in·φ_r/J_in) (ω_r² is uniform on [0, ω_rmax²], Eq. (19)).
    Optionally, other parameters are drawn around their nominal values (``uncertain``). Trials
    run through the batched clutch + Newmark path in chunks of ``chunk`` (memory bounded).

    Parameters
    ----------
    params : bench parameters (see :func:`simulate`)
    n : int
        Number of trials.
    seed : int
        Seed of ``numpy.random.default_rng``; the draws are made in a fixed order (φ_r first,
        then the uncertain parameters in sorted name order), so a seed gives identical samples.
    stratified : bool
        Latin hypercube draws (default: even coverage of the distribution's tails, see the
        module docstring); False for iid draws.
    m_in, m_t : N·m, optional
        Engaging / working torque (default the bench file's).
    uncertain : mapping, optional
        Parameter name -> spread: an :class:`Uncertainty` or anything :func:`parse_uncertainty`
        reads, e.g. ``{"f_h": ("uniform", 0.2), "c": "normal:10%", "zeta": "lognormal:0.3"}``.
        Names: the clutch parameters of :data:`UNCERTAIN_CLUTCH` (friction f_h, f_p, f_g,
        dashpot c, geometry, m_s, J_s, ...) and ``zeta``, the damping ratio of both shaft
        lines, which is drawn from the :data:`ZETA_LEVELS`-point equal-probability quantile
        discretisation of its distribution (one Newmark step map per level).
    dt : s
        Newmark step.
    definition : amplitude definition (default the bench file's)
    progress : bool, optional
        tqdm progress bar on stderr; default only when stderr is a terminal.
    chunk : int
        Trials per batched run.

    Returns
    -------
    MonteCarloResult
    """
    from tqdm import tqdm

    bp = _as_bench(params)
    n = int(n)
    if n < 1:
        raise InputError(f"Monte Carlo needs n >= 1 trials, got {n}")
    if chunk < 1:
        raise InputError(f"chunk must be >= 1, got {chunk}")
    m_in = bp.m_in if m_in is None else float(m_in)
    m_t = bp.m_t if m_t is None else float(m_t)
    d = definition or bp.definition
    if d not in DEFINITIONS:
        raise InputError(f"amplitude definition {d!r}: choose one of {DEFINITIONS}")
    unc = {str(k): parse_uncertainty(v) for k, v in sorted((uncertain or {}).items())}
    nominal = {k: _nominal(bp, k) for k in unc}
    cp0 = bp.clutch
    phimax = float(phi_r_max(cp0.b, cp0.z_p))
    wmax = bp.omega_r_max(m_in)

    phi, omega_r, drawn = draw_inputs(bp, n, seed, m_in=m_in, uncertain=unc,
                                      stratified=stratified)

    # the clutch does not see the shaft damping: one meshing solve per chunk, then the lines
    # per damping level present (each level needs its own step map, cached)
    if "zeta" in drawn:
        levels, level_of = np.unique(drawn["zeta"], return_inverse=True)
    else:
        levels, level_of = np.array([np.nan]), np.zeros(n, dtype=int)
    solvers: dict[int, tuple] = {}

    def lines_for(li):
        if li not in solvers:
            z = levels[li]
            if math.isnan(z):
                lines = (bp.driving, bp.driven)
            else:
                lines = tuple(line.with_damping(replace(line.damping, zeta=float(z)))
                              for line in (bp.driving, bp.driven))
            solvers[li] = (lines, {"driving": SectionPeaks(lines[0], dt),
                                   "driven": SectionPeaks(lines[1], dt)})
        return solvers[li]

    cols = {"spline_peak": np.empty(n), "t1": np.empty(n), "t2": np.empty(n),
            "omega_rel_lockup": np.empty(n)}
    amps = {s: np.empty(n) for s in bp.section_names}
    bar = tqdm(total=n, unit="trial", desc="montecarlo", disable=not _show_progress(progress),
               leave=False)
    try:
        # trials in order of ω_r, so that a chunk's windows [0, t2 + tail] are alike (less
        # padding); results go back to their rows, so the order never shows in the samples
        order = np.argsort(omega_r, kind="stable")
        for lo in range(0, n, chunk):
            sel = order[lo:lo + chunk]
            changes = {k: v[sel] for k, v in drawn.items() if k != "zeta"}
            cp = replace(cp0, **changes) if changes else cp0
            try:
                mb, ts, own = _loads(bp, cp, omega_r[sel], m_in, m_t, dt)
            except InputError as exc:
                if not changes:
                    raise
                raise InputError(f"the drawn parameters ({', '.join(changes)}) include a clutch "
                                 f"that cannot mesh: {exc}; narrow the spreads") from None
            ts = jump_correct(ts, dt, mb.jump_times())  # once for every line and level
            cols["spline_peak"][sel], cols["t1"][sel], cols["t2"][sel] = mb.peak, mb.t1, mb.t2
            cols["omega_rel_lockup"][sel] = mb.omega_rel_lockup
            for li in np.unique(level_of[sel]):
                part = np.flatnonzero(level_of[sel] == li)
                lines, sv = lines_for(int(li))
                steps = int(own[part].max())
                out = _line_amplitudes(bp, ts[part, :steps], None, own[part], dt, d,
                                       solvers=sv, lines=lines)
                for s in amps:
                    amps[s][sel[part]] = out[s]
            bar.update(sel.size)
    finally:
        bar.close()
    frame = {"phi_r": phi, "omega_r": omega_r, **drawn, **cols, **amps}
    return MonteCarloResult(samples=pd.DataFrame(frame), seed=int(seed), n=n, m_in=m_in,
                            m_t=m_t, definition=d, uncertain=unc, nominal=nominal,
                            phi_r_max=phimax, omega_r_max=wmax, dt=float(dt),
                            sections=bp.section_names, stratified=bool(stratified))
