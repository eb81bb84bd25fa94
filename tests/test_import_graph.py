"""The import graph of src/parakin is a DAG that reads bottom-up by layer.

Every import counts: module level, function level and ``if TYPE_CHECKING:`` alike (a
function-level import hides a cycle from Python, not from a reader).  The layers, and
why they are in this order, are on the documentation's Architecture page.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "parakin"

# bottom-up; a module may import only from its own layer (acyclically) or below
LAYERS = [
    ("leaves", {"_version", "errors", "results", "inputs", "progress", "docstrings", "_moved", "files", "budget"}),
    ("formulas", {"formulas"}),
    ("mechanisms", {"mechanisms"}),
    ("runtime", {"runtime"}),
    ("core", {"core"}),
    ("kinematics, dynamics, screws, stiffness", {"kinematics", "dynamics", "screws", "stiffness"}),
    ("bound", {"bound"}),
    ("mechanism", {"mechanism"}),
    ("analysis, export, prs3, control, identification, design",
     {"analysis", "export", "prs3", "control", "identification", "design"}),
    ("plots", {"plots"}),
    ("cli", {"cli"}),
    # the package's face and the one-release aliases of 0.3's paths sit on top
    ("front", {"__init__", "__main__", "trajectory", "workspace", "conditioning", "screw", "limb",
               "parallel", "retime"}),
]
RANK = {top: i for i, (_, tops) in enumerate(LAYERS) for top in tops}
# heavy optional dependencies: the only imports allowed inside functions
# (tqdm: a quiet run does not pay for its import; fcntl: POSIX only)
HEAVY = ("matplotlib", "toppra", "scipy", "casadi", "dask", "distributed", "sympy", "parakin.derive", "tqdm",
         "fcntl", "mujoco", "mpl_toolkits", "cvxpy", "ruckig")
# the one function-level import of a parakin module, and why it is not a cycle hidden
BOUNDARY = {("parakin.formulas.backend", "parakin.inputs"):
            "derive/ runs the formulas; the run-time input check (a leaf) is not an input of generated/"}
# derive/ (SymPy) and generated/ ship inside the package but are not runtime modules: no edges
OUTSIDE = ("parakin.derive", "parakin._generated")


def _modules() -> dict[str, Path]:
    mods = {}
    for p in SRC.rglob("*.py"):
        parts = list(p.relative_to(SRC.parent).with_suffix("").parts)
        if parts[-1] == "__init__" and len(parts) > 1:
            parts = parts[:-1]
        mods[".".join(parts)] = p
    return mods


def _edges(mods: dict[str, Path]) -> dict[str, set[str]]:
    edges: dict[str, set[str]] = {m: set() for m in mods}
    for m, p in mods.items():
        pkg = m.split(".") if p.name == "__init__.py" else m.split(".")[:-1]
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = ".".join(pkg[: len(pkg) - node.level + 1] + ([node.module] if node.module else [])) \
                    if node.level else (node.module or "")
                names = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names]
            for t in names:
                if t.startswith(OUTSIDE):
                    continue
                while t and t not in mods:
                    t = t.rpartition(".")[0]
                if t and t != m and t != "parakin.__init__":
                    edges[m].add(t)
    return edges


def _top(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


@pytest.fixture(scope="module")
def graph():
    mods = _modules()
    return mods, _edges(mods)


def test_every_module_has_a_layer(graph):
    mods, _ = graph
    assert {_top(m) for m in mods} - set(RANK) == set()


def test_the_import_graph_has_no_cycle(graph):
    _, edges = graph
    assert _cycles(edges) == []


def test_no_import_points_up_a_layer(graph):
    _, edges = graph
    up = sorted(f"{a} -> {b}" for a, targets in edges.items() for b in targets
                if RANK[_top(b)] > RANK[_top(a)])
    assert up == []


def test_the_runtime_never_imports_the_mechanism(graph):
    _, edges = graph
    assert sorted((a, b) for a, targets in edges.items() if _top(a) == "runtime" for b in targets
                  if _top(b) not in {"runtime", "mechanisms", "formulas"} and RANK[_top(b)] > 0) == []


def test_function_level_imports_are_only_for_heavy_optional_dependencies(graph):
    mods, _ = graph
    found = []
    for m, p in mods.items():
        tree = ast.parse(p.read_text(encoding="utf-8"))
        for fn in ast.walk(tree):
            if not isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            for node in ast.walk(fn):
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and not node.level:
                    names = [node.module or ""]
                elif isinstance(node, ast.ImportFrom):
                    names = ["parakin (relative)"]
                else:
                    continue
                found += [f"{m}:{node.lineno} {n}" for n in names
                          if not any(n == h or n.startswith(h + ".") for h in HEAVY) and (m, n) not in BOUNDARY]
    assert found == []


def test_the_graph_walker_sees_hidden_imports(tmp_path):
    """The walker itself: a function-level and a TYPE_CHECKING import both make edges."""
    mods = _modules()
    edges = _edges(mods)
    assert "parakin.errors" in edges["parakin.mechanisms.spec"]
    fake = {"parakin.a": tmp_path / "a.py", "parakin.b": tmp_path / "b.py"}
    fake["parakin.a"].write_text("def f():\n    from parakin import b\n")
    fake["parakin.b"].write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from parakin.a import x\n")
    assert _cycles(_edges(fake)) == [["parakin.a", "parakin.b"]]
