"""Generated docstrings, C prototype comments and names say what the code does.

Every NumPy docstring and C comment is parsed back and compared with MANIFEST.json's
signatures, with the description (TOML, read here directly) and with what the functions
return when called; every generated intermediate whose name claims a quantity (sin_psi,
R12, minus_R12, twice_y, J0_3, ...) is evaluated and compared with that quantity.
"""

from __future__ import annotations

import ast
import json
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
GEN = ROOT / "generated"
MECHANISMS = ("prs3", "rps3", "tricept", "exechon")
SHARED = ("geometry", "inertia", "gravity", "limits", "compliance")  # one vector for the whole batch


def _manifest(name):
    return json.loads((GEN / name / "MANIFEST.json").read_text())


def _toml(name):
    return tomllib.loads((ROOT / "src/parakin/mechanisms" / f"{name}.toml").read_text())


def _functions(name):
    tree = ast.parse((GEN / name / f"numpy_{name}.py").read_text())
    return {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}


def _module(name):
    import types

    m = types.ModuleType(f"check_{name}")
    exec(compile((GEN / name / f"numpy_{name}.py").read_text(), f"numpy_{name}.py", "exec"), m.__dict__)
    return m


def _sections(doc: str) -> dict[str, list[tuple[str, str, str]]]:
    """numpydoc Parameters/Returns -> [(name, type, description)] (one description line each)."""
    lines = doc.splitlines()
    out, current = {}, None
    for k, line in enumerate(lines):
        if k + 1 < len(lines) and set(lines[k + 1].strip()) == {"-"} and line.strip():
            current = line.strip()
            out[current] = []
            continue
        m = re.fullmatch(r"(\w+) : (.+)", line)
        if current and m:
            out[current].append((m.group(1), m.group(2), lines[k + 1].strip()))
    return out


def _text(sig, port):
    unit = sig["units"][port]
    return sig["docs"][port] + (f" [{unit}]" if unit else "")


@pytest.mark.parametrize("name", MECHANISMS)
def test_numpy_docstrings_agree_with_the_manifest_and_the_description(name):
    man, desc, fns = _manifest(name), _toml(name), _functions(name)
    assert sorted(fns) == sorted(man["signatures"])
    n_params = len(desc["parameters"])
    for fn_name, sig in man["signatures"].items():
        fn = fns[fn_name]
        doc = ast.get_docstring(fn)
        assert doc.splitlines()[0] == sig["summary"]
        assert [a.arg for a in fn.args.args] == [p for p, _ in sig["inputs"]]
        sections = _sections(doc)
        for section, ports in (("Parameters", sig["inputs"]), ("Returns", sig["outputs"])):
            parsed = sections[section]
            assert [p for p, _, _ in parsed] == [p for p, _ in ports], (fn_name, section)
            for (port, typ, text), (_, shape) in zip(parsed, ports, strict=True):
                if port == "geometry":  # the bug this replaces: "3 floats" for the 2 parameters of rps3
                    assert typ == f"sequence of {n_params} floats" and shape == [n_params]
                elif port in SHARED:
                    assert typ == f"sequence of {shape[0]} floats" and len(shape) == 1
                else:
                    assert typ == "ndarray, shape (" + ", ".join(["..."] + [str(k) for k in shape]) + ")"
                assert text == _text(sig, port), (fn_name, port)
        assert f"Operation count after CSE: {man['op_counts'][fn_name]}." in doc
        assert sig["op_count"] == man["op_counts"][fn_name]


@pytest.mark.parametrize("name", MECHANISMS)
def test_units_in_the_docs_are_the_descriptions(name):
    """Units come from the description: coordinates (rad/m), parameters, actuated joint types."""
    man, desc = _manifest(name), _toml(name)
    units = [c["unit"] for c in desc["pose"]["coordinates"]]
    sig = man["signatures"]["inverse_acceleration"]
    expect = units[0] if len(set(units)) == 1 else ", ".join(units)
    assert sig["units"]["g"] == expect
    assert sig["units"]["g_ddot"] == ", ".join(u + "/s^2" for u in units) if len(set(units)) > 1 else expect + "/s^2"
    pu = {p.get("unit", "m") for p in desc["parameters"]}
    assert sig["units"]["geometry"] == ("m" if pu == {"m"} else sig["units"]["geometry"])
    assert set(sig["docs"]["geometry"].split(")")[0].strip("(").split(", ")) == {p["name"] for p in desc["parameters"]}
    # all built-ins are actuated by sliders or leg lengths: metres
    assert sig["units"]["q_a_ddot"] == "m/s^2"
    assert man["signatures"]["twist"]["units"]["twist"] == "m/s, m/s, m/s, rad/s, rad/s, rad/s"


@pytest.mark.parametrize("name", MECHANISMS)
def test_numpy_functions_return_what_their_docstrings_say(name):
    """Called on a (2, 5) batch, every output has shape (2, 5) + the documented shape."""
    man, module = _manifest(name), _module(name)
    rng = np.random.default_rng(1)
    geo = tuple(p["default"] for p in _toml(name)["parameters"])
    home = dict(_toml(name)["pose"]["home"])
    g0 = np.array([home.get(c["name"], 0.0) for c in _toml(name)["pose"]["coordinates"]])
    for fn_name, sig in man["signatures"].items():
        args = [geo if p == "geometry" else rng.standard_normal(s) if p in SHARED
                else (g0 if p == "g" else 0) + 0.01 * rng.standard_normal((2, 5) + tuple(s)) for p, s in sig["inputs"]]
        with np.errstate(all="ignore"):
            res = getattr(module, fn_name)(*args)
        assert [r.shape for r in res] == [(2, 5) + tuple(s) for _, s in sig["outputs"]], fn_name


_ROW = re.compile(r"^\s*(\w+)\s+(in|out)\s+(double(?:\[n\])?(?:\[\d+\])*)\s+(.*)$")


def _c_blocks(text: str, prefix: str) -> dict[str, tuple[list[str], list[str]]]:
    """kernel name -> (comment lines, prototype parameter list) for every ``void prefix...(...)``."""
    out = {}
    for m in re.finditer(r"/\* ((?:(?!\*/).)*?) \*/\nvoid " + prefix + r"(\w+)\(([^)]*)\)", text, re.S):
        out[m.group(2)] = (m.group(1).split("\n"), [p.strip() for p in m.group(3).split(",")])
    return out


@pytest.mark.parametrize("name", MECHANISMS)
@pytest.mark.parametrize("kind", ["h", "c"])
def test_c_prototype_comments_agree_with_the_manifest(name, kind):
    man = _manifest(name)
    text = (GEN / name / f"{name}_kernels.{kind}").read_text()
    blocks = _c_blocks(text, f"parakin_{name}_")
    assert sorted(blocks) == sorted(man["signatures"])
    for fn_name, sig in man["signatures"].items():
        comment, params = blocks[fn_name]
        assert comment[0] == sig["summary"]
        assert f"Operation count after CSE: {man['op_counts'][fn_name]}." in comment[1]
        ports = [(p, "in", s) for p, s in sig["inputs"]] + [(p, "out", s) for p, s in sig["outputs"]]
        rows = [_ROW.match(ln) for ln in comment if _ROW.match(ln)]
        assert [(r.group(1), r.group(2)) for r in rows] == [
            (p if d == "in" else f"out_{p}", d) for p, d, _ in ports]
        for r, (p, _, shape) in zip(rows, ports, strict=True):
            dims = "".join(f"[{k}]" for k in shape)
            assert r.group(3) == ("double" + dims if p in SHARED else "double[n]" + dims)
            assert r.group(4).startswith(_text(sig, p))
        assert params == ["const long n"] + [f"const double *restrict {p}" for p, _ in sig["inputs"]] + [
            f"double *restrict out_{p}" for p, _ in sig["outputs"]]


# --- names say what they hold -----------------------------------------------------------
def _locals_of(module_fn: ast.FunctionDef, source_module):
    """The generated function with its return replaced by ``return locals()``."""
    fn = ast.parse(ast.unparse(module_fn)).body[0]
    fn.body = [st for st in fn.body if not isinstance(st, ast.Return)] + [
        ast.Return(ast.Call(ast.Name("locals", ast.Load()), [], []))]
    ns = {"np": np}
    exec(compile(ast.fix_missing_locations(ast.Module([fn], [])), "<names>", "exec"), ns)
    return ns[fn.name]


_SCALE = {"minus_": -1.0, "twice_": 2.0, "half_": 0.5, "minus_twice_": -2.0, "minus_half_": -0.5}


def _claims(values: dict, coords) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(name, value, what the name says) for every local whose name makes a checkable claim."""
    out = []
    for k, v in values.items():
        for c in coords:
            if k == f"sin_{c}":
                out.append((k, v, np.sin(values[c])))
            elif k == f"cos_{c}":
                out.append((k, v, np.cos(values[c])))
            elif k == f"sin_2{c}":
                out.append((k, v, np.sin(2 * values[c])))
            elif k == f"cos_2{c}":
                out.append((k, v, np.cos(2 * values[c])))
            elif k == f"sin_{c}_cos_{c}":
                out.append((k, v, np.sin(values[c]) * np.cos(values[c])))
        for prefix, factor in sorted(_SCALE.items(), key=lambda kv: -len(kv[0])):
            base = k[len(prefix):]
            if k.startswith(prefix) and base in values:
                out.append((k, v, factor * values[base]))
                break
    return out


@pytest.mark.parametrize("name", MECHANISMS)
def test_generated_names_hold_what_they_say(name):
    """sin_psi = sin(psi), cos_2psi = cos(2 psi), sin_psi_cos_psi = sin(psi) cos(psi); R12 is
    entry (1, 2) of the output R and minus_R12 its negative; J3_0 is J[3, 0]; x, y, phi are
    the constrained coordinates; a scaled name (minus_, twice_, half_) is that multiple."""
    fns, man, desc = _functions(name), _manifest(name), _toml(name)
    coords = [c["name"] for c in desc["pose"]["coordinates"]]
    geo = tuple(p["default"] for p in desc["parameters"])
    home = dict(desc["pose"]["home"])
    rng = np.random.default_rng(2)
    g = np.array([home.get(c, 0.0) for c in coords]) + 0.05 * rng.standard_normal((7, len(coords)))
    checked = set()
    # pose: R{i}{j} and the constrained coordinates by name
    v = _locals_of(fns["pose"], None)(g, geo)
    R = v["out_R"]
    for i in range(3):
        for j in range(3):
            for prefix, factor in [("", 1.0)] + list(_SCALE.items()):
                if f"{prefix}R{i}{j}" in v:
                    np.testing.assert_allclose(v[f"{prefix}R{i}{j}"] * np.ones(len(g)), factor * R[:, i, j],
                                               rtol=1e-15, atol=1e-15)
                    checked.add(f"{prefix}R{i}{j}")
    for k, c in enumerate(desc["pose"].get("constrained", [])):
        for prefix, factor in [("", 1.0)] + list(_SCALE.items()):
            if f"{prefix}{c}" in v:
                np.testing.assert_allclose(v[f"{prefix}{c}"], factor * v["out_constrained"][:, k], rtol=1e-15,
                                           atol=1e-15)
                checked.add(f"{prefix}{c}")
    # jacobian: J{r}_{c}
    v = _locals_of(fns["jacobian"], None)(g, geo)
    J = v["out_J"]
    for r in range(J.shape[1]):
        for c in range(6):
            for prefix, factor in [("", 1.0)] + list(_SCALE.items()):
                if f"{prefix}J{r}_{c}" in v:
                    np.testing.assert_allclose(v[f"{prefix}J{r}_{c}"] * np.ones(len(g)), factor * J[:, r, c],
                                               rtol=1e-14, atol=1e-15)
                    checked.add(f"{prefix}J{r}_{c}")
    # trigonometric names and scaled names in every evaluator
    for fn_name, sig in man["signatures"].items():
        args = [geo if p == "geometry" else rng.standard_normal(s) if p in SHARED
                else (g if p == "g" else 0.1 * rng.standard_normal((7,) + tuple(s))) for p, s in sig["inputs"]]
        with np.errstate(all="ignore"):
            values = _locals_of(fns[fn_name], None)(*args)
        for k, val, claim in _claims(values, coords):
            np.testing.assert_allclose(val, claim, rtol=1e-14, atol=1e-15, err_msg=f"{fn_name}: {k}")
            checked.add(k)
    assert any(k.startswith("sin_") for k in checked) and any(k.startswith("R") for k in checked)
    assert any(k.startswith(("minus_", "twice_", "half_")) for k in checked)
    # the old lie: sin_2psi held sin(psi) cos(psi)
    for fn in fns.values():
        src = ast.unparse(fn)
        for c in coords:
            assert not re.search(rf"\bsin_2{c} = cos_{c} \* sin_{c}\b", src)


def test_the_writers_and_the_runtime_agree_on_the_shared_inputs():
    """derive/ hoists SHARED out of the C sample loop; the runtime passes them unbatched
    (status writers, call slots, export-c): one tuple each side, and they must be equal."""
    from parakin.derive import emit

    from parakin.export import c_library as export_c
    from parakin.runtime import c_status as _status

    assert emit.SHARED == _status.SHARED == export_c.SHARED == SHARED
