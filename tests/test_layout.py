"""The package's shape: the front door, the one-release aliases of 0.3's import paths, and
one reset for everything the runtime has loaded."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

OLD_PATHS = {
    "parakin.trajectory": "parakin.analysis.trajectory",
    "parakin.workspace": "parakin.analysis.workspace",
    "parakin.conditioning": "parakin.kinematics.conditioning",
    "parakin.screw": "parakin.screws.screw",
    "parakin.limb": "parakin.screws.limb",
    "parakin.parallel": "parakin.screws.parallel",
    "parakin.retime": "parakin.analysis.retime",
}

ONE_PATH = r"""
import sys, warnings
warnings.simplefilter("always")
with warnings.catch_warnings(record=True) as w:
    import {old} as a
    import {old} as b
    import importlib
    new = importlib.import_module("{new}")
print(a is new, b is new, len(w), w[0].category.__name__ if w else None, w[0].filename if w else None,
      str(w[0].message) if w else None)
"""


@pytest.mark.parametrize("old", sorted(OLD_PATHS))
def test_an_old_path_is_the_new_module_and_warns_once_at_the_users_line(old):
    """``import parakin.trajectory`` (0.3) still works: it is the new module itself (one object, so
    monkeypatching either name patches both), and one DeprecationWarning names the new path and
    points at the importing line (here the ``-c`` program), not at importlib."""
    out = subprocess.run([sys.executable, "-c", ONE_PATH.format(old=old, new=OLD_PATHS[old])],
                         capture_output=True, text=True, check=True).stdout.split(maxsplit=5)
    assert out[:5] == ["True", "True", "1", "DeprecationWarning", "<string>"], out
    assert OLD_PATHS[old] in out[5] and "removed after 0.4" in out[5]


def test_the_old_dynamics_names_resolve_with_a_warning():
    import parakin.dynamics as dynamics
    from parakin.dynamics import evaluator_inputs

    with pytest.warns(DeprecationWarning, match=r"parakin\.dynamics\.wrench_at_point moved to "
                                                r"parakin\.dynamics\.evaluator_inputs\.wrench_at_point"):
        fn = dynamics.wrench_at_point
    assert fn is evaluator_inputs.wrench_at_point
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        dynamics.nonexistent  # noqa: B018


def test_the_front_door_is_lazy_and_names_the_front_doors():
    """``import parakin`` loads neither the mechanism nor NumPy's evaluators; the names resolve on use."""
    code = ("import sys, parakin; before = 'parakin.mechanism' in sys.modules; m = parakin.Mechanism('prs3'); "
            "print(before, m.name, parakin.get is __import__('parakin.mechanism').mechanism.get, "
            "parakin.prs3.__name__, parakin.workspace_map.__module__, parakin.DescriptionError.__module__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "prs3", "True", "parakin.prs3", "parakin.analysis.workspace", "parakin.errors"]
    import parakin

    with pytest.raises(AttributeError, match="has no attribute 'nope'"):
        parakin.nope  # noqa: B018
    assert {"Mechanism", "get", "prs3", "workspace_map"} <= set(dir(parakin))


def test_clear_caches_forgets_the_forward_and_condition_kernels_too():
    """After regenerated or swapped generated files no kernel keeps a pointer into the old library:
    0.3's clear_caches() knew only the chunked kernels and the call slots, so the forward-kinematics
    and condition-number kernels (parakin.runtime.c_forward, c_condition) were never forgotten."""
    pytest.importorskip("ctypes")
    from parakin.mechanism import get
    from parakin.runtime import c_build, c_condition, c_forward, evaluators

    try:
        c_build.find_compiler()
    except Exception:  # noqa: BLE001
        pytest.skip("no C compiler")
    mech = get("prs3")
    g = np.tile([0.0, 0.0, 0.645], (100, 1))
    q = mech.inverse_kinematics(g)
    mech.forward_kinematics(q, backend="c")  # a batch: the kernel of parakin.runtime.c_forward
    mech.forward_kinematics(q[0], backend="c")  # one pose: its packed entry point
    mech.conditioning(g, backend="c")
    loaded = [c_forward._kernel, c_forward.packed_kernel, c_condition._kernel, c_build.c_library]
    assert [f.cache_info().currsize > 0 for f in loaded] == [True] * 4
    evaluators.clear_caches()
    assert [f.cache_info().currsize for f in loaded] == [0] * 4
    # and the next calls load again, with the same numbers (Newton's method converges to 1e-12)
    np.testing.assert_allclose(mech.forward_kinematics(q, backend="c"), g, atol=1e-12)
    np.testing.assert_allclose(mech.forward_kinematics(q[0], backend="c"), g[0], atol=1e-12)


def test_no_module_over_600_lines_and_no_function_over_80():
    """Small modules and functions (generated/ is not in src/parakin): counted from the def line
    (or decorator) to the last line, docstring included."""
    import ast
    from pathlib import Path

    src = Path(__file__).resolve().parents[1] / "src" / "parakin"
    long_modules, long_functions = [], []
    for path in sorted(src.rglob("*.py")):
        text = path.read_text()
        if text.count("\n") > 600:
            long_modules.append(f"{path.relative_to(src)}: {text.count(chr(10))} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                first = min([node.lineno] + [d.lineno for d in node.decorator_list])
                if node.end_lineno - first + 1 > 80:
                    long_functions.append(f"{path.relative_to(src)}:{node.lineno} {node.name}")
    assert long_modules == [] and long_functions == []


def test_the_architecture_page_names_every_module():
    """The Architecture page's table of layers names every module of every subpackage (the
    README's module table of 0.3 had drifted: 17 of 51 modules were missing)."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    page = (root / "docs" / "architecture.md").read_text()
    src = root / "src" / "parakin"
    missing = []
    for pkg in sorted(p for p in src.iterdir() if p.is_dir() and (p / "__init__.py").exists()):
        if f"parakin.{pkg.name}" not in page:
            missing.append(f"parakin.{pkg.name}")
        for child in sorted(pkg.iterdir()):
            name = child.stem if child.suffix == ".py" else child.name if (child / "__init__.py").exists() else None
            if name and name != "__init__" and f"`{name}`" not in page and f"`{name}/`" not in page:
                missing.append(f"parakin.{pkg.name}.{name}")
    assert missing == []
