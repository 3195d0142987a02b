"""SSS-clutch parameters and the ratchet-pawl contact kinematics, Eq. (18)-(19).

:class:`ClutchParams` holds the clutch's values (Tables 1-2 of the paper, the assumptions and the
calibration stated in ``data/params/bench.toml``; every field says its unit) and the modelling
choices where the paper is ambiguous (``referral``: the gearbox-side inertia referred by 1/i² or
by the paper's literal 1/i; ``spline_torque``; ``load_law``; ``lockup``). A scalar set or a
batch of trials (arrays of equal length). The meshing dynamics that use them are in
:mod:`toolkit.clutch`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np

from toolkit.errors import InputError

REFERRALS = ("i2", "i")
SPLINE_TORQUES = ("M_hr", "M_hr+M_fr")
LOAD_LAWS = ("propeller", "constant")
LOCKUPS = ("rigid", "pulse")


@dataclass(frozen=True)
class ClutchParams:
    """Clutch, driven-side lumped inertia and operating point, all SI.

    Numeric fields may be floats or 1-D arrays of one length (a batch of trials).

    Attributes
    ----------
    J_in : kg·m²
        Inertia in the driving member's equation, Eq. (1) (the driving member alone or the whole
        driving chain, chosen by whoever builds the parameters; see docs/model.md).
    J_s : kg·m²
        Middle (sliding) member, Eq. (4).
    m_s : kg
        Mass of the middle member, Eq. (4).
    J_out : kg·m²
        Driven member, Eq. (6).
    J_front, J_rear : kg·m²
        Undecelerated (incl. pinion) and decelerated (incl. gearwheel) parts of the rear
        shafting, Eq. (9): J~ = i²·J_front + J_rear (referred to the slow shaft).
    i : 1
        Gearbox reduction ratio, Eq. (8).
    D_t, beta, alpha1, f_h : m, rad, rad, 1
        Helical spline reference diameter, helix angle, pressure angle, friction, Eq. (2), (15).
    D_p, alpha2, f_p : m, rad, 1
        Ratchet-pawl contact diameter, equivalent pressure angle, friction (A3, x_s < L_p).
    D_g, alpha3, f_g : m, rad, 1
        Main-gear pitch diameter, equivalent pressure angle, friction (A3, x_s >= L_p).
    L_p, L_R, L : m
        Axial travel at ratchet-pawl separation (the switch of A3, Eq. (15)), at dashpot onset
        (Eq. (2)) and at full engagement (t2). The paper names L_p and L_R but gives no values;
        the full travel L is not in the paper at all (it says only that the member "slides
        gradually to the meshing at t2", Sec. 2.2).
    c : kg/m
        Damping coefficient of the dashpot force F_R of Eq. (2); Eq. (3) writes it as
        c = ρ·A_c³/(2·μ²·A²), whose geometry the paper does not give, so c itself is the
        parameter.
    b, z_p : 1
        Number of pawls and of ratchet teeth, Eq. (18)-(19).
    omega_0 : rad/s
        Driven-member speed at the start of meshing (speed n0 of the working machine's shafting
        on the clutch shaft).
    referral : {"i2", "i"}
        ``"i2"``: A5 = -(J_out + J~/i²), the consistent referral (default). ``"i"``: the paper's
        literal Eq. (11), -(J_out + J~/i).
    spline_torque : {"M_hr", "M_hr+M_fr"}
        What T_s is: the pressure moment M_hr (default) or pressure plus friction moments
        (= A1·M_hr).
    load_law : {"propeller", "constant"}
        Load motor: M_pro = k·n² balanced at the start (``M_pro(ω_0) = i·M_T``, so C1 = 0 at
        t = 0), or constant M_pro = i·M_T (C1 = 0 throughout).
    lockup : {"rigid", "pulse"}
        Residual relative speed at full travel: removed by an instantaneous momentum-conserving
        impact whose angular impulse is reported but not put into T_s (``"rigid"``, default), or
        the same impulse added to T_s as a rectangular pulse of ``lockup_duration``.
    lockup_duration : s
        Width of that pulse (only for ``lockup="pulse"``).
    """

    J_in: Any
    J_s: Any
    m_s: Any
    J_out: Any
    J_front: Any
    J_rear: Any
    i: Any
    D_t: Any
    beta: Any
    alpha1: Any
    f_h: Any
    D_p: Any
    alpha2: Any
    f_p: Any
    D_g: Any
    alpha3: Any
    f_g: Any
    L_p: Any
    L_R: Any
    L: Any
    c: Any
    b: Any
    z_p: Any
    omega_0: Any
    referral: str = "i2"
    spline_torque: str = "M_hr"
    load_law: str = "propeller"
    lockup: str = "rigid"
    lockup_duration: float = 2e-3

    def __post_init__(self):
        for name, allowed in (("referral", REFERRALS), ("spline_torque", SPLINE_TORQUES),
                              ("load_law", LOAD_LAWS), ("lockup", LOCKUPS)):
            if getattr(self, name) not in allowed:
                raise InputError(f"clutch option {name}={getattr(self, name)!r}: choose one of "
                                 f"{allowed}")

    # -- derived quantities (Eq. (2), (15)) -------------------------------------------------
    @property
    def r(self):
        """Axial travel per radian of relative rotation, D_t/(2·tanβ), m/rad (Eq. (2), (5))."""
        return self.D_t / (2.0 * np.tan(self.beta))

    @property
    def A1(self):
        """A1 = 1 + tanβ·f_h/cosα1 of Eq. (15): (M_hr + M_fr)/M_hr, the spline's friction moment
        added to its pressure moment (rows 1-2)."""
        return 1.0 + np.tan(self.beta) * self.f_h / np.cos(self.alpha1)

    @property
    def A2(self):
        """A2 = 2(tanβ·cosα1 - f_h)/(D_t·cosα1) of Eq. (15), 1/m: (F_ha - F_fa)/M_hr, the net
        axial force of the helix per unit pressure moment (row 3, from Eq. (4))."""
        return 2.0 * (np.tan(self.beta) * np.cos(self.alpha1) - self.f_h) / (
            self.D_t * np.cos(self.alpha1))

    @property
    def A3_pawl(self):
        """A3 of Eq. (15) for x_s < L_p, 1/m: -2f_p/(D_p·cosα2), the ratchet-pawl axial friction
        -F_fp per unit restricting moment M_r = M_p (row 3)."""
        return -2.0 * self.f_p / (self.D_p * np.cos(self.alpha2))

    @property
    def A3_gear(self):
        """A3 of Eq. (15) for x_s >= L_p, 1/m: -2f_g/(D_g·cosα3), the main-gear axial friction
        -F_fg per unit restricting moment M_r = M_g (row 3)."""
        return -2.0 * self.f_g / (self.D_g * np.cos(self.alpha3))

    @property
    def A4(self):
        """A4 = m_s·D_t/(2·tanβ) = m_s·r of Eq. (15), kg·m: the middle member's axial inertia,
        m_s·dv_s/dt = A4·(dω_in/dt - dω_s/dt) by Eq. (5) (row 3)."""
        return self.m_s * self.r

    @property
    def J_tilde(self):
        """Equivalent inertia of the rear shafting on the slow shaft, Eq. (9), kg·m²:
        J~ = i²·J_front + J_rear."""
        return self.i ** 2 * self.J_front + self.J_rear

    @property
    def J_driven(self):
        """-A5, kg·m²: the driven member plus the rear shafting on the clutch shaft, Eq. (11):
        J_out + J~/i² (``referral="i2"``, consistent: J~ is on the slow shaft, Eq. (9)) or the
        paper's literal J_out + J~/i (``"i"``)."""
        power = 2.0 if self.referral == "i2" else 1.0
        return self.J_out + self.J_tilde / self.i ** power

    @property
    def A5(self):
        """A5 of Eq. (15) = -(J_out + J~/i²) (or the literal -(J_out + J~/i)), row 4: Eq. (11)."""
        return -self.J_driven

    @property
    def n_trials(self) -> int:
        sizes = {np.size(getattr(self, f.name)) for f in fields(self)
                 if f.name in NUMERIC_FIELDS}
        sizes.discard(1)
        if len(sizes) > 1:
            raise InputError(f"clutch parameter arrays of different lengths {sorted(sizes)}")
        return sizes.pop() if sizes else 1

    def take(self, k: int) -> ClutchParams:
        """The k-th trial of a batch as scalar parameters."""
        vals = {}
        for name in NUMERIC_FIELDS:
            v = np.asarray(getattr(self, name), dtype=float)
            vals[name] = float(v if v.ndim == 0 else v.reshape(-1)[k if v.size > 1 else 0])
        return replace(self, **vals)

    def check(self) -> None:
        """Raise InputError for parameters with which the clutch cannot mesh."""
        for name in NUMERIC_FIELDS:  # NaN passes every comparison below
            if not np.all(np.isfinite(np.asarray(getattr(self, name), dtype=float))):
                raise InputError(f"clutch parameter {name} must be finite")
        # L_p, L_R > 0: meshing starts on the ratchet-pawl, without the dashpot
        # (toolkit.clutch.solve_meshing integrates from that contact)
        positive = ("J_in", "J_s", "m_s", "J_out", "i", "D_t", "D_p", "D_g", "L_p", "L_R", "L",
                    "c", "b", "z_p", "omega_0")
        for name in positive:
            if np.any(np.asarray(getattr(self, name)) <= 0):
                raise InputError(f"clutch parameter {name} must be > 0")
        for name in ("J_front", "J_rear", "f_h", "f_p", "f_g"):
            if np.any(np.asarray(getattr(self, name)) < 0):
                raise InputError(f"clutch parameter {name} must be >= 0")
        if self.lockup == "pulse" and not 0 < self.lockup_duration < np.inf:
            raise InputError(f"lockup_duration = {self.lockup_duration} s: the lock-up pulse "
                             "needs a finite width > 0")
        if np.any(np.asarray(self.L_R) >= np.asarray(self.L)):
            raise InputError("dashpot onset L_R must lie before full travel L")
        # Eq. (2), (5) and A1-A4 of Eq. (15) take the tangent and cosine of these: outside
        # (0, 90) deg they change sign and the self-locking test below would name friction for
        # a geometry error
        for name in ("beta", "alpha1", "alpha2", "alpha3"):
            a = np.asarray(getattr(self, name), dtype=float)
            low_ok = a > 0 if name == "beta" else a >= 0
            if not np.all(low_ok & (a < np.pi / 2)):
                bad = float(a.reshape(-1)[np.flatnonzero(~(low_ok & (a < np.pi / 2)))[0]])
                raise InputError(f"clutch parameter {name} = {np.degrees(bad):.6g} deg: an angle "
                                 f"{'in (0, 90)' if name == 'beta' else 'in [0, 90)'} deg is "
                                 "needed")
        for a3, name in ((self.A3_pawl, "ratchet-pawl"), (self.A3_gear, "main-gear")):
            if np.any(self.A2 + self.A1 * a3 <= 0):
                raise InputError(f"A2 + A1*A3 <= 0 with {name} friction: the helix cannot "
                                 "overcome the axial friction, the clutch self-locks and never "
                                 "meshes")

    def to_dict(self) -> dict:
        out = {}
        for k, v in asdict(self).items():
            out[k] = v.tolist() if isinstance(v, np.ndarray) else v
        return out


#: Fields that may hold one value per trial (a batch); the modelling choices and
#: ``lockup_duration`` take one value for the whole batch.
NUMERIC_FIELDS = tuple(f.name for f in fields(ClutchParams)
                 if f.name not in ("referral", "spline_torque", "load_law", "lockup",
                                   "lockup_duration"))


# -- Eq. (18)-(19) ----------------------------------------------------------------------------
def phi_r_max(b, z_p):
    """Largest ratchet-pawl relative angle before contact, Eq. (18): 2π/(b·z_p), rad."""
    return 2.0 * np.pi / (np.asarray(b, dtype=float) * np.asarray(z_p, dtype=float))


def omega_r_from_phi(phi_r, m_in, j_in):
    """Relative speed at contact after a free relative rotation φ_r: sqrt(2·M_in·φ_r/J_in), rad/s.

    Not numbered in the paper: the kinematics behind Eq. (19) (J_in accelerated by M_in from
    relative rest through φ_r), which is its value at φ_r = φ_rmax of Eq. (18).
    """
    return np.sqrt(2.0 * np.asarray(m_in, dtype=float) * np.asarray(phi_r, dtype=float)
                   / np.asarray(j_in, dtype=float))


def omega_r_max(m_in, j_in, b, z_p):
    """Largest relative speed at ratchet-pawl contact, Eq. (19): sqrt(4π·M_in/(b·z_p·J_in)), rad/s.

    Parameters
    ----------
    m_in : N·m
        Engaging machine torque.
    j_in : kg·m²
        Driving-side inertia accelerated by ``m_in``.
    b, z_p : 1
        Number of pawls and ratchet teeth.
    """
    return np.sqrt(4.0 * np.pi * np.asarray(m_in, dtype=float)
                   / (np.asarray(b, dtype=float) * np.asarray(z_p, dtype=float)
                      * np.asarray(j_in, dtype=float)))


__all__ = ["ClutchParams", "omega_r_from_phi", "omega_r_max", "phi_r_max", "REFERRALS",
           "SPLINE_TORQUES", "LOAD_LAWS", "LOCKUPS", "NUMERIC_FIELDS"]
