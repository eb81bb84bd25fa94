"""parakin: velocity and acceleration analysis of lower-mobility parallel
manipulators with screw theory.

The method is Nigatu, Singh and Seid, "Acceleration Analysis of 3DOF Parallel
Manipulators" (generalized Jacobian of Huang et al.): limb Jacobians and
Lie-bracket Hessians (:mod:`parakin.limb`), their assembly into the
manipulator's J and H (:mod:`parakin.parallel`), the screw algebra underneath
(:mod:`parakin.screw`).  SI units throughout: m, rad, s.
"""

from .errors import (
    CompilerUnavailableError,
    GeneratedArtifactError,
    JointLimitError,
    SingularConfigurationError,
    UnreachablePoseError,
)

__version__ = "0.3.0"  # follows CHANGELOG.md; pyproject.toml reads it

__all__ = [
    "CompilerUnavailableError",
    "GeneratedArtifactError",
    "JointLimitError",
    "SingularConfigurationError",
    "UnreachablePoseError",
    "__version__",
]
