"""The public API's shape: real signatures and numpydoc docstrings, one front door for the
3-PRS, geometric conditions from the description, the data-driven evaluator table, and
names that say what they return (forward_accelerator vs forward_acceleration)."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import math
import pydoc
import subprocess
import sys
import types
import typing
from pathlib import Path

import numpy as np
import pytest

from parakin import UnreachablePoseError, prs3
from parakin.analysis.verification import ad_reference
from parakin.core import evaluator_table
from parakin.mechanism import Mechanism, get
from parakin.mechanisms import DescriptionError, load, parse_description

ROOT = Path(__file__).resolve().parents[1]
# (the package's face re-exports Mechanism and get: listed last, so that they are inventoried
# under the module that defines them)
PUBLIC_MODULES = [
    "parakin.prs3", "parakin.mechanism", "parakin.screws.screw", "parakin.screws.limb", "parakin.screws.parallel",
    "parakin.analysis.trajectory", "parakin.analysis.retime", "parakin.analysis.verification", "parakin.plots.fig4", "parakin.plots.retime",
    "parakin.inputs", "parakin.results", "parakin.core.parameters", "parakin.core.validity", "parakin.core.accuracy",
    "parakin.kinematics.newton", "parakin.kinematics.conditioning", "parakin.screws.generic_manipulator",
    "parakin.kinematics.inverse", "parakin.kinematics.forward",
    "parakin.core.evaluator_table", "parakin.runtime.description_cache", "parakin.docstrings", "parakin.errors",
    "parakin.mechanisms", "parakin",
]


def _public_callables():
    seen = set()
    for modname in PUBLIC_MODULES:
        mod = importlib.import_module(modname)
        for name in mod.__all__:
            obj = getattr(mod, name)
            if not str(getattr(obj, "__module__", "")).startswith("parakin"):
                continue  # re-exported from elsewhere (typing.Any as Result)
            if inspect.isclass(obj):
                if issubclass(obj, BaseException) or id(obj) in seen:
                    continue
                seen.add(id(obj))
                yield f"{modname}.{name}", obj
                for attr, member in inspect.getmembers(obj, inspect.isfunction):  # inherited ones too
                    if not attr.startswith("_") and member.__module__.startswith("parakin"):
                        yield f"{modname}.{name}.{attr}", member
            elif callable(obj) and not isinstance(obj, types.ModuleType) and id(obj) not in seen:
                seen.add(id(obj))
                yield f"{modname}.{name}", obj


CALLABLES = dict(_public_callables())


def test_the_api_inventory_is_complete():
    # the methods of the generic class and the 3-PRS functions are all in the inventory
    assert "parakin.mechanism.Mechanism.inverse_acceleration" in CALLABLES
    assert "parakin.prs3.inverse_acceleration" in CALLABLES
    assert len(CALLABLES) > 120


@pytest.mark.parametrize("name", sorted(CALLABLES))
def test_signature_and_numpydoc(name):
    """help() shows real parameters (no undocumented *args/**kw) and a numpydoc docstring."""
    obj = CALLABLES[name]
    doc = inspect.getdoc(obj) or ""
    assert doc.strip(), f"{name}: no docstring"
    if inspect.isclass(obj):
        # a class documents what it is built from or what it holds
        assert "Parameters\n----------" in doc or "Attributes\n----------" in doc, name
        if dataclasses.is_dataclass(obj) or hasattr(obj, "_fields"):
            fields = [f.name for f in dataclasses.fields(obj)] if dataclasses.is_dataclass(obj) else obj._fields
            missing = [f for f in fields if f not in doc]
            assert not missing, f"{name}: fields not documented: {missing}"
        return
    sig = inspect.signature(obj)
    params = [p for p in sig.parameters.values() if p.name not in ("self", "cls")]
    for p in params:
        if p.kind is p.VAR_POSITIONAL:
            assert f"*{p.name}" in doc, f"{name}: *{p.name} is not documented"
        if p.kind is p.VAR_KEYWORD:
            assert f"**{p.name}" in doc, f"{name}: **{p.name} is not documented"
    if params:
        assert "Parameters\n----------" in doc, f"{name}: no Parameters section"
        section = doc.split("Parameters\n----------", 1)[1].split("\n\n" + "Returns", 1)[0]
        for p in params:
            assert p.name in section, f"{name}: parameter {p.name} missing from Parameters"
    assert "Returns\n-------" in doc, f"{name}: no Returns section"


USER_FACING = ("parakin.prs3.", "parakin.mechanism.", "parakin.screws.screw.", "parakin.screws.limb.", "parakin.screws.parallel.",
               "parakin.analysis.trajectory.", "parakin.analysis.retime.", "parakin.analysis.verification.", "parakin.inputs.",
               "parakin.results.", "parakin.core.parameters.", "parakin.mechanisms.", "parakin.plots.fig4.",
               "parakin.plots.retime.")


@pytest.mark.parametrize("name", sorted(n for n, obj in CALLABLES.items()
                                        if n.startswith(USER_FACING) and not inspect.isclass(obj)))
def test_type_hints(name):
    """Every parameter and the return value are annotated, and the annotations resolve."""
    obj = CALLABLES[name]
    sig = inspect.signature(obj)
    unannotated = [p.name for p in sig.parameters.values()
                   if p.name not in ("self", "cls") and p.annotation is inspect.Parameter.empty]
    assert not unannotated, f"{name}: no type hint for {unannotated}"
    assert sig.return_annotation is not inspect.Signature.empty, f"{name}: no return type hint"
    typing.get_type_hints(obj)


def test_help_of_a_prs3_function_shows_its_signature_and_sections():
    text = pydoc.render_doc(prs3.inverse_acceleration, renderer=pydoc.plaintext)
    assert "inverse_acceleration(g: 'ArrayLike', g_dot: 'ArrayLike', g_ddot: 'ArrayLike', *, geometry" in text
    for section in ("Parameters", "Returns", "Raises", "Eq. 18", "q_a_ddot : ndarray, shape (..., f)"):
        assert section in text
    assert inspect.signature(prs3.Geometry).parameters["l3"].default == 0.540


@pytest.mark.parametrize("modname", PUBLIC_MODULES)
def test_all_exports_no_modules(modname):
    mod = importlib.import_module(modname)
    for name in mod.__all__:
        assert not isinstance(getattr(mod, name), types.ModuleType), f"{modname}.__all__ exports module {name}"
    assert not {"np", "math", "ev"} & set(mod.__all__)


def test_py_typed_is_shipped():
    assert (ROOT / "src" / "parakin" / "py.typed").is_file()
    assert '"py.typed"' in (ROOT / "pyproject.toml").read_text()


# --- one front door for the 3-PRS ------------------------------------------------
def test_prs3_functions_are_the_methods_of_one_mechanism():
    head = prs3.SPRINT_Z3_HEAD
    assert isinstance(head, Mechanism) and isinstance(head, prs3.Prs3) and prs3.mechanism() is head
    for name in ("inverse_kinematics", "inverse_acceleration", "forward_accelerator", "forward_motion",
                 "conditioning", "manipulator"):
        fn = getattr(prs3, name)
        assert fn.__self__ is head and fn.__func__ is getattr(Mechanism, name), name
    assert head.geometry() == prs3.SPRINT_Z3 and isinstance(head.geometry(a=0.3), prs3.Geometry)
    assert head.references and "Nigatu" in head.references[0]
    # the same numbers as the generic class of the same description
    g = np.array([[0.3, 0.7, 0.645], [-1.0, 0.2, 0.6]])
    np.testing.assert_array_equal(prs3.inverse_acceleration(g, [1, 0.2, 0], [0, 0, 1]),
                                  get("prs3").inverse_acceleration(g, [1, 0.2, 0], [0, 0, 1]))


def test_geometry_defaults_are_the_descriptions():
    """prs3.Geometry's signature states the description's defaults (not a second copy that could drift)."""
    spec = load("prs3")
    sig = inspect.signature(prs3.Geometry)
    assert tuple(sig.parameters) == spec.parameter_names
    assert {k: p.default for k, p in sig.parameters.items()} == spec.defaults()
    assert prs3.SPRINT_Z3.as_tuple() == (0.25, 0.3125, 0.54)  # the paper's Sprint Z3


def test_geometric_conditions_come_from_the_description():
    """|b - a| < l3 is a [[conditions]] entry of prs3.toml, enforced by the generic code for
    Mechanism.geometry, the geometry= argument, prs3.Geometry and the command line alike."""
    (cond,) = load("prs3").conditions
    assert (cond.smaller.text, cond.than.text) == ("abs(b - a)", "l3")
    msg = r"\|b - a\| = 0.0625 m must be smaller than l3 = 0.05 m"
    with pytest.raises(ValueError, match=msg):
        Mechanism("prs3").geometry(l3=0.05)
    with pytest.raises(ValueError, match=msg):
        prs3.jacobian([0.3, 0.7, 0.645], geometry={"l3": 0.05})
    with pytest.raises(ValueError, match=r"\|b - a\| = 0.25 m must be smaller than l3 = 0.2 m"):
        prs3.Geometry(a=0.1, b=0.35, l3=0.2)  # b - a > 0 and a - b < 0: abs() matters
    assert prs3.Geometry(a=0.35, b=0.1, l3=0.26).as_tuple() == (0.35, 0.1, 0.26)  # |b - a| = 0.25 < 0.26
    proc = subprocess.run([sys.executable, "-m", "parakin", "simulate", "--param", "l3=0.05", "--no-plots",
                           "--out", "/nonexistent/never-written"], capture_output=True, text=True)
    assert proc.returncode == 2 and "must be smaller than l3" in proc.stderr, proc.stderr
    # mechanisms without conditions accept any positive parameters
    assert Mechanism("rps3").geometry(a=5.0, b=0.01).as_tuple() == (5.0, 0.01)


def _prs3_text(conditions: str) -> str:
    text = (ROOT / "src/parakin/mechanisms/prs3.toml").read_text()
    start = text.index("[[conditions]]")
    end = text.index("[pose]")
    if not conditions.startswith("[["):  # a top-level key goes before the first table
        return conditions + "\n" + text[:start] + text[end:]
    return text[:start] + conditions + "\n" + text[end:]


@pytest.mark.parametrize("conditions, match", [
    ('[[conditions]]\nsmaller = "abs(b - a)"\nthan = "l3 + z"', r"than: may use the parameters only, not z"),
    ('[[conditions]]\nsmaller = "abs(b - a)"', r"missing key\(s\) than"),
    ('[[conditions]]\nsmaller = "a"\nthan = "l3"\nwhy = "x"', r"unknown key\(s\) why"),
    ('[[conditions]]\nsmaller = "l3"\nthan = "a"', r"the default parameters do not meet it: l3 = 0.54 is not smaller "
                                                    r"than a = 0.25"),
    ('[[conditions]]\nsmaller = "a"\nthan = "l3"\nunit = "furlong"', r"unit must be"),
    ('conditions = "a < l3"', r"expected an array of tables"),
])
def test_bad_conditions_are_refused(conditions, match):
    import tomllib

    text = _prs3_text(conditions)
    with pytest.raises(DescriptionError, match=match):
        parse_description(tomllib.loads(text), "my.toml", text)


# --- the evaluator table is data-driven ---------------------------------------------
@pytest.mark.parametrize("name, method, guards", [
    ("prs3", "hessian", {"reach", "transmission", "pivot"}),
    ("prs3", "inverse_kinematics", {"reach"}),
    ("prs3", "inverse_velocity", {"reach", "transmission"}),
    ("rps3", "inverse_kinematics", set()),
    ("rps3", "jacobian", {"transmission"}),
    ("tricept", "forward_velocity", {"transmission", "pivot"}),
    ("tricept", "twist", set()),
])
def test_guards_come_from_the_evaluators_diagnostic_outputs(name, method, guards):
    """The 3-PRS's rods have a reach limit; the 3-RPS's and Tricept's prismatic legs do not:
    the guards follow the diagnostic ports derive/ attached, with nothing kept by hand."""
    r = evaluator_table.resolve(method, name)
    assert set(r.guards) == guards
    assert r.accuracy == ("transmission" in guards)


def test_a_new_evaluator_needs_one_table_entry(monkeypatch):
    """An entry alone gives a method its inputs, guards and result from MANIFEST.json."""
    monkeypatch.setitem(evaluator_table.EVALUATORS, "slider_positions",
                        evaluator_table.Entry("inverse_kinematics", ("q",)))
    m = Mechanism("prs3")
    g = np.array([[0.3, 0.7, 0.645], [0.1, 0.2, 0.6]])
    q = m.evaluate("slider_positions", {"g": g}, None, "numpy", "raise", 1e-4)
    np.testing.assert_array_equal(q, m.inverse_kinematics(g, backend="numpy"))  # (the same backend: equal bits)
    with pytest.raises(UnreachablePoseError, match=r"slider_positions: the pose is unreachable at sample 0"):
        m.evaluate("slider_positions", {"g": [0.3, 2.4, 0.645]}, None, "numpy", "raise", 1e-4)
    with pytest.raises(ValueError, match=r"slider_positions: g must have shape \(\.\.\., 3\)"):
        m.evaluate("slider_positions", {"g": [0.3, 0.7]}, None, "numpy", "raise", 1e-4)


def test_an_entry_asking_for_a_missing_output_is_an_artifact_error(monkeypatch):
    from parakin import GeneratedArtifactError

    monkeypatch.setitem(evaluator_table.EVALUATORS, "broken", evaluator_table.Entry("jacobian", ("J", "K")))
    with pytest.raises(GeneratedArtifactError, match=r"'jacobian' has no output\(s\) K; regenerate"):
        Mechanism("prs3").evaluate("broken", {"g": [0.3, 0.7, 0.645]}, None, "numpy", "raise")


# --- names say what they return ---------------------------------------------------------
def _samples(name, n=40, seed=3):
    m = get(name)
    rng = np.random.default_rng(seed)
    lo, hi = np.array([w[1] for w in m.spec.workspace]), np.array([w[2] for w in m.spec.workspace])
    g = lo + (hi - lo) * rng.uniform(0.1, 0.9, (n, len(lo)))
    return m, g, rng.normal(size=g.shape) * 0.3, rng.normal(size=g.shape)


@pytest.mark.parametrize("name", ["prs3", "rps3", "tricept"])
def test_forward_acceleration_is_the_ordinary_acceleration(name):
    """forward_acceleration(g, q_dot, q_ddot) is (v_dot; w_dot) and forward_accelerator is
    (v_dot - w x v; w_dot), both against CasADi AD of the closed-form IK and pose (no J, no H).
    Tolerance: rounding amplified by cond(J) (< 1e3 on these samples) on O(1) values."""
    m, g, gd, gdd = _samples(name)
    ref = ad_reference(g, gd, gdd, m.default_geometry, mechanism=m.key)
    v, w, v_dot, w_dot = ref["v"], ref["w"], ref["v_dot"], ref["w_dot"]
    acceleration = np.hstack([v_dot, w_dot])
    accelerator = np.hstack([v_dot - np.cross(w, v), w_dot])
    assert np.max(np.linalg.norm(np.cross(w, v), axis=1)) > 1e-2  # the two differ on these samples
    for backend in ("numpy", "c"):
        got = m.forward_acceleration(g, ref["q_dot"], ref["q_ddot"], backend=backend)
        np.testing.assert_allclose(got, acceleration, rtol=0, atol=1e-10 * max(1.0, np.abs(acceleration).max()))
        got = m.forward_accelerator(g, ref["q_dot"], ref["q_ddot"], backend=backend)
        np.testing.assert_allclose(got, accelerator, rtol=0, atol=1e-10 * max(1.0, np.abs(accelerator).max()))
    masked = m.forward_acceleration(np.vstack([g[:2], g[:1]]), ref["q_dot"][[0, 1, 0]], ref["q_ddot"][[0, 1, 0]],
                                    errors="mask")
    assert masked.valid.all() and np.allclose(masked.value[[0, 2]], acceleration[[0, 0]], atol=1e-10)
    # the generic engine says the same with the same names
    pm = m.manipulator(g[:5])
    np.testing.assert_allclose(pm.forward_acceleration(ref["q_dot"][:5], ref["q_ddot"][:5]), acceleration[:5],
                               atol=1e-9)
    np.testing.assert_allclose(pm.forward_accelerator(ref["q_dot"][:5], ref["q_ddot"][:5]), accelerator[:5],
                               atol=1e-9)


def test_forward_acceleration_masks_what_its_parts_mask():
    g = np.array([[0.3, 0.7, 0.645], [0.3, 2.4, 0.645]])  # the second is unreachable
    res = prs3.forward_acceleration(g, [0.1, 0, 0], [0, 0, 0], errors="mask")
    np.testing.assert_array_equal(res.valid, [True, False])
    assert np.isnan(res.value[1]).all() and np.isfinite(res.value[0]).all()
    with pytest.raises(UnreachablePoseError, match=r"^forward_acceleration: the pose is unreachable at sample 1"):
        prs3.forward_acceleration(g, [0.1, 0, 0], [0, 0, 0])


def test_runtime_messages_are_not_inputs_of_generated():
    """The input checks live in parakin.inputs, which derive/ does not read: editing a message
    there leaves generated/ fresh.  _backend.py (read by derive/) holds the scalar backends only."""
    from parakin.derive.sources import SOURCES

    assert "parakin/formulas/backend.py" in SOURCES and "parakin/inputs.py" not in SOURCES
    backend_src = (ROOT / "src/parakin/formulas/backend.py").read_text()
    assert "must have shape" not in backend_src and "NaN" not in backend_src
    # one shape check: no other module of the runtime words it
    for path in (ROOT / "src/parakin").rglob("*.py"):
        # retime checks (m, n_g) sample tables of its own; a bound evaluator checks the one fixed
        # shape it was bound to, on the control loop's hot path (the general check costs microseconds)
        if path.name not in ("inputs.py", "bound.py") and path.parent.name != "retime":
            assert "must have shape" not in path.read_text(), path.name
    assert math.isfinite(prs3.inverse_kinematics([0.3, 0.7, 0.645])[0])
