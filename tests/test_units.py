"""Unit parsing at the edge: every spelling the readers meet, against hand-computed factors."""

import math

import pytest

from ingest.units import UnitError, kind_of, si_factor


@pytest.mark.parametrize(
    "text, kind, factor",
    [
        ("N·m", "torque", 1.0),
        ("Nm", "torque", 1.0),  # pint alone would read nanometre
        ("N.m", "torque", 1.0),
        ("N*m", "torque", 1.0),
        ("[N·m]", "torque", 1.0),
        ("kN·m", "torque", 1e3),
        ("kNm", "torque", 1e3),
        ("N·mm", "torque", 1e-3),
        ("lbf·ft", "torque", 0.45359237 * 9.80665 * 0.3048),
        ("ft·lbf", "torque", 0.45359237 * 9.80665 * 0.3048),
        ("rpm", "angular_speed", 2 * math.pi / 60),
        ("r/min", "angular_speed", 2 * math.pi / 60),
        ("1/min", "angular_speed", 2 * math.pi / 60),
        ("U/min", "angular_speed", 2 * math.pi / 60),
        ("rad/s", "angular_speed", 1.0),
        ("Hz", "angular_speed", 2 * math.pi),  # a rotational speed in Hz is rev/s
        ("rev/s", "angular_speed", 2 * math.pi),
        ("ms", "time", 1e-3),
        ("s", "time", 1.0),
        ("kg·cm²", "inertia", 1e-4),
        ("kg*cm^2", "inertia", 1e-4),
        ("kN·m·rad⁻¹", "torsional_stiffness", 1e3),
        ("kN·m/rad", "torsional_stiffness", 1e3),
    ],
)
def test_si_factor(text, kind, factor):
    assert si_factor(text, kind) == pytest.approx(factor, rel=1e-12)


def test_unknown_unit_is_an_error_naming_it():
    with pytest.raises(UnitError, match="furlong-ish"):
        si_factor("furlong-ish", "torque")


def test_wrong_kind_is_an_error():
    with pytest.raises(UnitError, match="not a unit of torque"):
        si_factor("rpm", "torque")


@pytest.mark.parametrize("text, kind", [("N·m", "torque"), ("kN·m", "torque"), ("rpm", "angular_speed"),
                                        ("rad/s", "angular_speed"), ("ms", "time"), ("V", None),
                                        ("not a unit", None)])
def test_kind_of(text, kind):
    assert kind_of(text) == kind


@pytest.mark.parametrize("text", ["N·m/rad", "Nm/rad", "kN·m·rad⁻¹", "N*m/deg", "N·m·s/rad"])
def test_per_radian_is_not_a_torque(text):
    """pint's radian is dimensionless, so N·m/rad converted to N·m with a factor of 1 and a
    stiffness column could be read as the torque."""
    assert kind_of(text) is None
    with pytest.raises(UnitError, match="stiffness or damping, not a torque"):
        si_factor(text, "torque")


@pytest.mark.parametrize("text, kind, factor", [
    ("N·m/rad", "torsional_stiffness", 1.0),
    ("kN·m/rad", "torsional_stiffness", 1e3),
    ("N·m/deg", "torsional_stiffness", 180 / math.pi),
    ("N·m·s/rad", "torsional_damping", 1.0),
])
def test_stiffness_units_convert_with_their_angle(text, kind, factor):
    assert si_factor(text, kind) == pytest.approx(factor, rel=1e-12)


@pytest.mark.parametrize("text, kind", [("N·m", "torsional_stiffness"),
                                        ("N·m·s", "torsional_damping")])
def test_a_torque_unit_is_not_a_stiffness(text, kind):
    with pytest.raises(UnitError, match="not a unit of torsional"):
        si_factor(text, kind)


@pytest.mark.parametrize("text", ["J", "kJ", "erg", "W·s", "kW·h", "cal"])
def test_an_energy_is_not_a_torque(text):
    """A joule is a newton-metre to pint, so an energy column (a clutch's friction work,
    'E [kJ]', 'Reibarbeit_kJ') was of the torque's kind and, in a file whose torque is not
    named as one, was taken as the torque channel, silently. A torque is written with a force."""
    assert kind_of(text) is None


@pytest.mark.parametrize("text", ["N·m", "kN·m", "lbf·ft", "ft-lb", "kgf·m", "daNm", "N·cm",
                                  "dyn·cm", "mN·m", "lbf·in"])
def test_a_torque_written_with_a_force_is_a_torque(text):
    assert kind_of(text) == "torque"
