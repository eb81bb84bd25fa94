"""Mechanism implements every member of core.protocol.MechanismLike, the helpers' contract."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

from parakin.core.protocol import MechanismLike
from parakin.mechanism import Mechanism

SRC = Path(__file__).resolve().parents[1] / "src" / "parakin"


def _members() -> set[str]:
    tree = ast.parse(inspect.getsource(MechanismLike))
    cls = tree.body[0]
    names = {n.target.id for n in cls.body if isinstance(n, ast.AnnAssign)}
    return names | {n.name for n in cls.body if isinstance(n, ast.FunctionDef)}


def test_a_mechanism_has_every_member_of_the_protocol():
    m = Mechanism("prs3")
    missing = [name for name in sorted(_members()) if not hasattr(m, name)]
    assert missing == []
    assert callable(m.evaluate) and isinstance(m.home_pose, tuple) and isinstance(m.inertia_cache, dict)


def test_no_module_reaches_into_a_private_attribute_of_the_mechanism():
    """``mech._x`` (or ``mechanism._x``) outside mechanism.py: the protocol states what is shared."""
    found = []
    for path in SRC.rglob("*.py"):
        if path.name == "mechanism.py" and path.parent == SRC:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")
                    and isinstance(node.value, ast.Name) and node.value.id in ("mech", "mechanism", "m")):
                found.append(f"{path.relative_to(SRC)}:{node.lineno} {node.value.id}.{node.attr}")
    assert found == []
