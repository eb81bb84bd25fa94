"""Description errors name the file, the line and the key: ``file:line: key: message`` (issue 14
item 4; tomllib gives no positions for a bad value, parakin.mechanisms.locate finds the key).

Each case edits one line of the packaged Exechon description (two [[limbs]] tables, the second
one not expanded, multi-line arrays of inline tables, a multi-line description string); the
expected line is the edited line itself, found here by a plain text search for its new content.
"""

from __future__ import annotations

import tomllib

import pytest

from parakin.mechanism import Mechanism
from parakin.mechanisms import DescriptionError, load, load_description, parse_description
from parakin.mechanisms.locate import key_lines

TEXT = load("exechon").text
SPR_STROKE = TEXT.index("stroke", TEXT.index('name = "SPR 2"'))  # the second limb's stroke

CASES = [
    # (what, old, new, start, key, message)
    ("stroke min above max", "stroke = [0.45, 1.05]", "stroke = [1.05, 0.45]", SPR_STROKE,
     "limbs[1] (SPR 2).limits.stroke", "min 1.05 must be below max 0.45"),
    ("a misspelt joint key", 'axis = "k"', 'axsi = "k"', 0,
     "limbs[1] (SPR 2).joints[2]", "unknown key(s) axsi"),
    ("an unknown top-level key", 'length = "a"', 'length = "a"\ncolour = "red"', 0,
     "", "unknown key(s) colour"),
    ("a broken expression in a let", 'k = "R @ [1, 0, 0]"', 'k = "R @ [1, 0, 0"', 0,
     "limbs[1] (SPR 2).let.k", "not a valid expression"),
    ("a negative parameter", "default = 0.35", "default = -0.35", 0,
     "parameters[3]", "default must be a positive number"),
    ("a bad cone in an array of inline tables", "half_angle = 0.7854", "half_angle = 7.854", 0,
     "limbs[1] (SPR 2).limits.angles[0].half_angle", "a cone half-angle must be in (0, pi) rad"),
    ("a joint type", 'type = "S"', 'type = "X"', 0, "limbs[1] (SPR 2).joints[0].type", "joint type 'X'"),
    ("a coordinate unit", '{ name = "z", unit = "m"', '{ name = "z", unit = "mm"', 0,
     "pose.coordinates[2]", "unit must be 'rad' or 'm'"),
]


def _edit(old, new, start):
    k = TEXT.index(old, start)
    return TEXT[:k] + new + TEXT[k + len(old):]


@pytest.mark.parametrize("what, old, new, start, key, message", CASES, ids=[c[0] for c in CASES])
def test_errors_give_file_line_and_key(tmp_path, what, old, new, start, key, message):
    text = _edit(old, new, start)
    lines = text.splitlines()
    marker = new.splitlines()[-1]
    expected = [n for n, line in enumerate(lines, start=1) if marker in line]
    assert len(expected) == 1, (what, expected)
    path = tmp_path / "my_head.toml"
    path.write_text(text)
    with pytest.raises(DescriptionError) as exc:
        load_description(path)
    msg = str(exc.value)
    head = f"{path}:{expected[0]}: " + (f"{key}: " if key else "")
    assert msg.startswith(head) and message in msg, msg
    # the same through the Mechanism constructor (what a user calls)
    with pytest.raises(DescriptionError, match=f":{expected[0]}: "):
        Mechanism(str(path))


def test_lines_of_the_built_ins_keys():
    """Spot checks of the scan against a text search, on every built-in: each [[limbs]] header,
    each stroke line and the home line."""
    from parakin.mechanisms import BUILTIN

    for name in BUILTIN:
        text = load(name).text
        lines = key_lines(text)
        rows = text.splitlines()
        headers = [n for n, r in enumerate(rows, start=1) if r.strip() == "[[limbs]]"]
        assert [lines[f"limbs[{k}]"] for k in range(len(headers))] == headers
        strokes = [n for n, r in enumerate(rows, start=1) if r.startswith("stroke = ")]
        assert sorted(v for k, v in lines.items() if k.endswith(".limits.stroke")) == strokes
        assert rows[lines["pose.home"] - 1].startswith("home = ")


def test_a_key_inside_a_multiline_string_is_not_a_key():
    text = 'description = """\n[pose]\nname = 1\n"""\nname = "x"\n'
    assert key_lines(text) == {"description": 1, "name": 5}


def test_messages_without_a_key_are_unchanged():
    text = TEXT.replace('name = "exechon"', 'name = "Exechon"')
    with pytest.raises(DescriptionError, match=r"^x\.toml:2: name: name 'Exechon' must be lower-case"):
        parse_description(tomllib.loads(text), "x.toml", text)
    # not a TOML table where one belongs: the top level's message, placed where it can be
    with pytest.raises(DescriptionError, match=r"^x\.toml: "):
        parse_description({"name": "x"}, "x.toml", "")


def test_inertia_file_errors_name_the_key_once(tmp_path):
    """Was: ``f.toml: body 'rod 1'.mass: f.toml: body 'rod 1'.mass: '2*' is not a valid ...``."""
    from parakin.dynamics.inertia import InertiaError

    path = tmp_path / "f.toml"
    path.write_text('[bodies."rod 1"]\nmass = "2*"\n')
    with pytest.raises(InertiaError) as exc:
        Mechanism("prs3").inertial_parameters(path)
    msg = str(exc.value)
    assert msg.startswith(f"{path}: body 'rod 1'.mass: '2*' is not a valid expression") and msg.count(str(path)) == 1
    # the same in a description's [platform]
    text = TEXT.replace("mass = 30.0", 'mass = "30*"', 1)
    with pytest.raises(DescriptionError) as exc:
        parse_description(tomllib.loads(text), "x.toml", text)
    assert str(exc.value).count("platform.mass") == 1 and ":" + str(text.splitlines().index('mass = "30*"') + 1) in str(exc.value)
