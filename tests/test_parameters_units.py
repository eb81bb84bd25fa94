"""Description parameters have a unit and a sign range (issue 30, minor).

Before, an angle parameter (a rail inclination alpha) printed as ``alpha = 0.261799 m`` and was
refused at 0 as not "a positive finite length"; every parameter had to be positive.  Now a
parameter is a length (``unit = "m"``, the default) or an angle (``unit = "rad"``), with
``sign = "positive"`` (the default: old descriptions mean what they meant), ``"nonnegative"``
or ``"any"``; angles print in rad and deg.  Also: an error in a ``let`` line found when the
description is evaluated names the file and the line, and the internal ``_vars`` key is no
longer among the allowed keys of a limb.
"""

from __future__ import annotations

import math
import tomllib

import pytest

from parakin.core.parameters import check_parameters, format_parameter
from parakin.mechanisms import DescriptionError, load, parse_description

TRICEPT = load("tricept").text


def _with_parameter(table: str) -> str:
    """tricept.toml with one more parameter (unused by its expressions)."""
    head, sep, rest = TRICEPT.partition("[[parameters]]")
    assert sep
    return head + "[[parameters]]\n" + table + "\n\n[[parameters]]" + rest


def _spec(text: str, source: str = "angles.toml"):
    return parse_description(tomllib.loads(text), source, text)


ALPHA = 'name = "alpha"\ndefault = 0.2617993877991494\nunit = "rad"\nsign = "any"\ndoc = "rail inclination"'


def test_an_angle_of_any_sign_is_accepted_at_zero_and_below():
    spec = _spec(_with_parameter(ALPHA))
    alpha = spec.parameters[0]
    assert (alpha.name, alpha.unit, alpha.sign, alpha.kind) == ("alpha", "rad", "any", "angle")
    for value in (0.0, -0.3, 0.3):
        assert check_parameters(spec, {"alpha": value}, "t")[0] == value
    with pytest.raises(ValueError, match=r"^t: parameter alpha must be a finite angle \[rad\], got nan$"):
        check_parameters(spec, {"alpha": math.nan}, "t")


def test_a_positive_angle_and_a_nonnegative_length_say_what_they_are():
    spec = _spec(_with_parameter('name = "alpha"\ndefault = 0.1\nunit = "rad"'))
    with pytest.raises(ValueError, match=r"^t: parameter alpha must be a positive finite angle \[rad\], got 0.0$"):
        check_parameters(spec, {"alpha": 0.0}, "t")
    spec = _spec(_with_parameter('name = "gap"\ndefault = 0\nsign = "nonnegative"'))
    assert check_parameters(spec, {"gap": 0.0}, "t")[0] == 0.0
    with pytest.raises(ValueError, match=r"^t: parameter gap must be a nonnegative finite length \[m\], got -0.001$"):
        check_parameters(spec, {"gap": -0.001}, "t")


def test_old_descriptions_keep_positive_lengths():
    spec = load("tricept")
    assert all(p.sign == "positive" and p.kind == "length" for p in spec.parameters)
    with pytest.raises(ValueError, match=r"parameter a must be a positive finite length \[m\], got 0"):
        check_parameters(spec, {"a": 0}, "tricept")


@pytest.mark.parametrize("table, match", [
    ('name = "alpha"\ndefault = 0.1\nsign = "negative"', r"angles\.toml:\d+: parameters\[0\]: sign must be "
                                                          r"'positive', 'nonnegative', 'any', got 'negative'"),
    ('name = "gap"\ndefault = -0.1\nsign = "nonnegative"', r"parameters\[0\]: default must be a nonnegative number "
                                                           r"\[m\] \(sign = 'nonnegative'\)"),
    ('name = "alpha"\ndefault = 0.0\nunit = "rad"', r"parameters\[0\]: default must be a positive number \[rad\]"),
    ('name = "alpha"\ndefault = 0.1\nunit = "deg"', r"unit must be 'm' \(a length\) or 'rad' \(an angle\)"),
])
def test_bad_parameter_declarations_are_refused(table, match):
    with pytest.raises(DescriptionError, match=match):
        _spec(_with_parameter(table))


def test_angles_print_in_rad_and_deg_lengths_in_the_length_unit():
    alpha = _spec(_with_parameter(ALPHA)).parameters[0]
    assert format_parameter(alpha, math.radians(15)) == "alpha = 0.261799 rad (15 deg)"
    a = load("tricept").parameters[0]
    assert format_parameter(a, 0.1, "mm", 1e3) == "a = 100 mm"


def test_parakin_info_prints_the_parameters_with_their_units(capsys):
    from parakin.cli import app

    assert app.main(["info", "--mechanism", "tricept"]) == 0
    out = capsys.readouterr().out
    data = tomllib.loads(TRICEPT)
    expected = ", ".join(f"{p['name']} = {p['default']:g} m" for p in data["parameters"])
    assert f"parameters (defaults): {expected}\n" in out


def test_the_workspace_summary_prints_an_angle_parameter_as_an_angle():
    """summary.txt of a workspace map: before, every parameter was printed as a length."""
    from parakin.analysis.workspace.summary import geometry_line

    at = {"geometry": {"a": 0.25, "alpha": math.radians(15)}, "geometry_units": {"a": "m", "alpha": "rad"}}
    assert geometry_line(at, "mm") == f"geometry: a = 250 mm, alpha = {math.radians(15):g} rad (15 deg)"
    assert geometry_line({"geometry": {"a": 0.25}}, "mm") == "geometry: a = 250 mm"  # a map of parakin 0.3


def test_derive_gives_sympy_the_declared_sign():
    sp = pytest.importorskip("sympy")
    from parakin.derive.mechanism import parameter_symbols

    text = _with_parameter(ALPHA)
    text = text.replace('name = "a"\n', 'name = "a"\nsign = "nonnegative"\n', 1)
    syms = dict((s.name, s) for s in parameter_symbols(_spec(text)))
    assert syms["alpha"].is_real and syms["alpha"].is_positive is None
    assert syms["a"].is_nonnegative and syms["a"].is_positive is None
    assert syms["b"].is_positive
    assert sp.sqrt(syms["alpha"] ** 2) != syms["alpha"]  # no positivity assumed for an angle of any sign


def test_an_error_in_a_let_line_names_the_file_and_the_line():
    from parakin.formulas.backend import NUMPY
    from parakin.mechanisms.model import MechanismModel

    good = 'B = "[b*cos(beta), b*sin(beta), 0]"'
    assert TRICEPT.count(good) == 1
    text = TRICEPT.replace(good, 'B = "[b*cos(beta), b*sin(beta), 0] + undefined"')
    line = text.splitlines().index('B = "[b*cos(beta), b*sin(beta), 0] + undefined"') + 1
    spec = _spec(text, "my_robot.toml")
    with pytest.raises(DescriptionError) as info:
        MechanismModel(spec, NUMPY, dict(spec.defaults(), theta1=0.0, theta2=0.0, rho=0.6))
    assert str(info.value) == (f"my_robot.toml:{line}: leg 1: let B: '[b*cos(beta), b*sin(beta), 0] + undefined': "
                               "unknown name 'undefined'")


def test_the_internal_foreach_key_is_not_an_allowed_key():
    text = TRICEPT.replace("[limbs.let]", "_vars = 1\n\n[limbs.let]", 1)
    with pytest.raises(DescriptionError) as info:
        _spec(text)
    msg = str(info.value)
    assert "unknown key(s) _vars (allowed: name, let, joints," in msg
    assert "_vars" not in msg.split("(allowed:", 1)[1]
