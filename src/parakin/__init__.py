"""parakin: velocity and acceleration analysis of lower-mobility parallel
manipulators with screw theory.

The method is Nigatu, Singh and Seid, "Acceleration Analysis of 3DOF Parallel
Manipulators" (generalized Jacobian of Huang et al.): limb Jacobians and
Lie-bracket Hessians (:mod:`parakin.screws.limb`), their assembly into the
manipulator's J and H (:mod:`parakin.screws.parallel`), the screw algebra underneath
(:mod:`parakin.screws.screw`).  SI units throughout: m, rad, s.

The front doors are re-exported here lazily (PEP 562), so ``import parakin`` stays
cheap: :class:`~parakin.mechanism.Mechanism` and :func:`~parakin.mechanism.get` (any
described mechanism), :mod:`parakin.prs3` (the paper's Sprint Z3 example),
:func:`~parakin.analysis.workspace.workspace_map`, and the errors.  The layers are
described on the documentation's Architecture page.
"""

from __future__ import annotations

import importlib

from parakin._version import __version__
from parakin.errors import (
    CompilerUnavailableError,
    GeneratedArtifactError,
    JointLimitError,
    SingularConfigurationError,
    UnreachablePoseError,
)

# name -> module that defines it (imported on first access); parakin.prs3, a module, is
# reached as an attribute too but is not in __all__ (a star import takes no modules)
_LAZY = {
    "Mechanism": "parakin.mechanism",
    "get": "parakin.mechanism",
    "workspace_map": "parakin.analysis.workspace",
    "DescriptionError": "parakin.mechanisms.spec",
}

__all__ = [
    "CompilerUnavailableError",
    "DescriptionError",
    "GeneratedArtifactError",
    "JointLimitError",
    "Mechanism",
    "SingularConfigurationError",
    "UnreachablePoseError",
    "__version__",
    "get",
    "workspace_map",
]


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    if name == "prs3":
        return importlib.import_module("parakin.prs3")
    raise AttributeError(f"module 'parakin' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY) | {"prs3"})
