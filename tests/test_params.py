"""Parameter files: units to SI, provenance required, dotted keys, copies with new values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from toolkit.errors import InputError
from toolkit.params import load_params, loads_params, si_conversion

GOOD = """
title = "test set"
[driving.inertia]
rotor = { value = 15825.06, unit = "kg*cm^2", provenance = "paper", ref = "Table 1, row 'Rotor'" }
[driving.stiffness]
rotor_disk = { value = 78.20, unit = "kN·m·rad⁻¹", provenance = "paper", ref = "Table 1" }
[damping]
model = "modal"
zeta = { value = 0.064, unit = "1", provenance = "assumed", reason = "reading of Table 1" }
zetas = { value = [0.05, 0.06], unit = "", provenance = "assumed", reason = "per mode" }
[clutch]
c = { value = 2.5, unit = "g/cm", provenance = "calibrated", target = "spline peak 230.04 N*m" }
speed = { value = 1500, unit = "rpm", provenance = "assumed", reason = "bench speed" }
angle = { value = 30, unit = "deg", provenance = "assumed", reason = "helix angle", note = "typ." }
"""


@pytest.fixture()
def good(tmp_path):
    p = tmp_path / "good.toml"
    p.write_text(GOOD, encoding="utf-8")
    return p


def test_units_converted_to_si(good):
    ps = load_params(good)
    # kg*cm^2 -> kg*m^2 is 1e-4 exactly; kN*m/rad -> N*m/rad is 1e3 (radian dimensionless)
    assert ps.si("driving.inertia.rotor") == pytest.approx(1.582506, rel=1e-12)
    assert ps.si("driving.stiffness.rotor_disk") == pytest.approx(78200.0, rel=1e-12)
    assert ps.si("clutch.c") == pytest.approx(0.25, rel=1e-12)  # g/cm -> kg/m
    assert ps.si("clutch.speed") == pytest.approx(1500 * 2 * math.pi / 60, rel=1e-12)
    assert ps.si("clutch.angle") == pytest.approx(math.pi / 6, rel=1e-12)
    assert ps.si("damping.zeta") == 0.064
    np.testing.assert_allclose(ps.si("damping.zetas"), [0.05, 0.06], rtol=0)
    assert ps.get("driving.inertia.rotor").si_unit == "kg·m²"
    assert ps.get("clutch.angle").note == "typ."


def test_provenance_kept_and_options(good):
    ps = load_params(good)
    p = ps.get("driving.inertia.rotor")
    assert (p.provenance, p.ref, p.unit, p.value) == ("paper", "Table 1, row 'Rotor'", "kg*cm^2",
                                                      15825.06)
    assert ps.get("clutch.c").target.startswith("spline peak")
    assert ps.option("damping.model") == "modal"
    assert ps.option("title") == "test set"
    assert ps.option("missing", None) is None
    assert list(ps) == ["driving.inertia.rotor", "driving.stiffness.rotor_disk", "damping.zeta",
                        "damping.zetas", "clutch.c", "clutch.speed", "clutch.angle"]
    assert set(ps.group("driving")) == {"inertia.rotor", "stiffness.rotor_disk"}
    d = ps.to_dict()
    assert d["parameters"]["driving.stiffness.rotor_disk"]["value_si"] == pytest.approx(78200.0)
    assert d["options"]["damping.model"] == "modal"
    assert len(ps.sha256) == 64 and ps.path == good


def test_sha256_is_of_file_bytes(good):
    import hashlib
    assert load_params(good).sha256 == hashlib.sha256(good.read_bytes()).hexdigest()


@pytest.mark.parametrize("body, fragment", [
    ('x = { value = 1.0, provenance = "paper", ref = "T1" }', "has no unit"),
    ('x = { value = 1.0, unit = "kg" }', "has no provenance"),
    ('x = { value = 1.0, unit = "kg", provenance = "paper" }', "'ref'"),
    ('x = { value = 1.0, unit = "kg", provenance = "assumed" }', "'reason'"),
    ('x = { value = 1.0, unit = "kg", provenance = "calibrated", ref = "x" }', "'target'"),
    ('x = { value = 1.0, unit = "kg", provenance = "guess", reason = "x" }', "not one of"),
    ('x = { value = 1.0, unit = "furlongs per blorp", provenance = "assumed", reason = "r" }',
     "unknown unit"),
    ('x = { value = "a", unit = "kg", provenance = "assumed", reason = "r" }', "must be a number"),
    ('x = { unit = "kg", provenance = "assumed", reason = "r" }', "has no value"),
    ('x = { value = 1.0, unit = "kg", provenance = "assumed", reason = "r", colour = "red" }',
     "unknown field"),
    ('x = [ { value = 1.0 } ]', "array of tables"),
    ('x = = 1', "not valid TOML"),
])
def test_bad_parameters_name_file_and_key(tmp_path, body, fragment):
    p = tmp_path / "bad.toml"
    p.write_text("[group.sub]\n" + body + "\n", encoding="utf-8")
    with pytest.raises(InputError) as err:
        load_params(p)
    msg = str(err.value)
    assert str(p) in msg and fragment in msg
    if "TOML" not in fragment:
        assert "group.sub.x" in msg


def test_missing_key_and_option_as_parameter(good):
    ps = load_params(good)
    with pytest.raises(InputError, match="no parameter 'driving.inertia.nope'"):
        ps.si("driving.inertia.nope")
    with pytest.raises(InputError, match="is an option"):
        ps.si("damping.model")


def test_with_values_copy(good):
    ps = load_params(good)
    new = ps.with_values({"clutch.c": 0.5}, target="fitted to 794.15 N*m")
    assert new.si("clutch.c") == 0.5 and ps.si("clutch.c") == pytest.approx(0.25)
    p = new.get("clutch.c")
    assert p.provenance == "calibrated" and p.target == "fitted to 794.15 N*m"
    assert p.value == pytest.approx(5.0) and p.unit == "g/cm"  # re-expressed in its own unit
    assert new.modified == ("clutch.c",) and new.sha256 == ps.sha256
    with pytest.raises(InputError, match="needs target"):
        ps.with_values({"clutch.c": 0.5})
    with pytest.raises(InputError, match="no parameter"):
        ps.with_values({"clutch.nope": 0.5}, target="t")
    with pytest.raises(InputError, match="shape"):
        ps.with_values({"damping.zetas": 0.5}, target="t")


def test_to_toml_round_trip(good):
    ps = load_params(good).with_values({"clutch.c": 0.5}, target="fit")
    back = loads_params(ps.to_toml())
    assert sorted(back) == sorted(ps)
    for key in ps:
        np.testing.assert_allclose(back.si(key), ps.si(key), rtol=1e-15)
        assert back.get(key).source == ps.get(key).source
    assert back.options == ps.options


def test_si_conversion_labels():
    assert si_conversion("kN*m/rad") == (pytest.approx(1000.0), "kg·m²/rad/s²")
    assert si_conversion("1") == (1.0, "1")


def test_a_caller_that_states_the_dimension_gets_an_error_for_another(good):
    """si(key, unit) checks the parameter's dimension: the right one in any unit of it passes
    (kg*cm^2 for kg*m^2, g/cm for kg/m, rpm for rad/s), another is an InputError naming file,
    key, the unit written and the dimension needed. The radian is dimensionless in pint, so an
    angle passes as '1' (stated in the docstring, not hidden)."""
    ps = load_params(good)
    assert ps.si("driving.inertia.rotor", "kg*m^2") == ps.si("driving.inertia.rotor")
    assert ps.si("clutch.c", "kg/m") == pytest.approx(0.25, rel=1e-12)
    assert ps.si("clutch.speed", "rad/s") == pytest.approx(1500 * 2 * math.pi / 60, rel=1e-12)
    assert ps.si("clutch.angle", "1") == ps.si("clutch.angle", "rad")
    with pytest.raises(InputError, match=r"good\.toml: parameter 'driving\.inertia\.rotor' is in "
                                         r"'kg\*cm\^2' \(\[mass\] \* \[length\] \*\* 2\); it needs "
                                         r"a unit of \[length\] such as 'm'"):
        ps.si("driving.inertia.rotor", "m")
    with pytest.raises(InputError, match="'clutch.speed' is in 'rpm'"):
        ps.get("clutch.speed", "N*m")


def test_a_bench_file_with_a_length_in_kg_is_an_error_not_sixty_metres(tmp_path):
    """D_t = 60 kg used to load as D_t = 60 (SI of kg) and end in a message about self-locking;
    the model's loaders now check every clutch, condition and shaft-line parameter's dimension."""
    import shutil

    from toolkit.engagement import load_bench_params
    from toolkit.resources import bundled

    for name in ("bench.toml", "bench-driving.toml", "bench-driven.toml"):
        shutil.copy(bundled("params", name), tmp_path / name)
    bench = tmp_path / "bench.toml"
    text = bench.read_text(encoding="utf-8")
    assert 'D_t = { value = 60.0, unit = "mm"' in text
    bench.write_text(text.replace('D_t = { value = 60.0, unit = "mm"',
                                  'D_t = { value = 60.0, unit = "kg"'), encoding="utf-8")
    with pytest.raises(InputError, match=r"bench\.toml: parameter 'clutch\.D_t' is in 'kg'"):
        load_bench_params(bench)
    bench.write_text(text, encoding="utf-8")
    driven = tmp_path / "bench-driven.toml"
    dtext = driven.read_text(encoding="utf-8")
    k_line = next(ln for ln in dtext.splitlines() if ln.startswith("k = "))
    unit = k_line.split('unit = "', 1)[1].split('"', 1)[0]
    driven.write_text(dtext.replace(k_line, k_line.replace(f'unit = "{unit}"', 'unit = "kg*m^2"'),
                                    1), encoding="utf-8")
    with pytest.raises(InputError, match=r"bench-driven\.toml: parameter '.*\.k' is in 'kg\*m\^2'"):
        load_bench_params(bench)


def test_a_frequency_written_as_an_angular_frequency_is_converted():
    """criteria [uncertainty] frequency_max = 314.159 rad/s was read as 314.159 Hz (pint gives
    rad/s and Hz one dimensionality), 2π too high, into u_D and the Nyquist check; asked for
    in Hz it is now 50 Hz, and one written in Hz is as it was."""
    import math

    ps = loads_params('f = { value = 314.159265358979, unit = "rad/s", provenance = "assumed", '
                      'reason = "test" }\n'
                      'g = { value = 50, unit = "Hz", provenance = "assumed", reason = "test" }\n'
                      'n = { value = 3000, unit = "rpm", provenance = "assumed", reason = "t" }\n')
    assert ps.si("f", "Hz") == pytest.approx(50.0, rel=1e-12)
    assert ps.si("g", "Hz") == pytest.approx(50.0, rel=1e-12)
    assert ps.si("n", "Hz") == pytest.approx(50.0, rel=1e-12)
    assert ps.si("n", "rad/s") == pytest.approx(3000 * 2 * math.pi / 60, rel=1e-12)
    assert ps.si("f") == pytest.approx(314.159265358979)  # no unit asked: SI as written
