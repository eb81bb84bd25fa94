"""Exceptions raised by parakin.

All input problems are ``ValueError`` subclasses, so ``except ValueError``
catches every "this input cannot be evaluated" case.
"""

from __future__ import annotations

__all__ = [
    "SimulationError",
    "SingularConfigurationError",
    "UnreachablePoseError",
    "JointLimitError",
    "GeneratedArtifactError",
    "CompilerUnavailableError",
    "DescriptionError",
    "FileAccessError",
    "MemoryBudgetError",
    "LoadInstabilityWarning",
]


class SingularConfigurationError(ValueError):
    """The configuration is (too close to) singular for the requested quantity.

    ``samples`` holds the flat indices of the offending batch samples when known.
    """

    def __init__(self, message: str, samples=None):
        super().__init__(message)
        self.samples = samples


class UnreachablePoseError(ValueError):
    """A limb cannot reach the requested pose (e.g. a rod too short).

    ``samples`` holds the flat indices of the offending batch samples, ``limbs``
    the limb numbers (1-based) involved.
    """

    def __init__(self, message: str, samples=None, limbs=None):
        super().__init__(message)
        self.samples = samples
        self.limbs = limbs


class JointLimitError(ValueError):
    """A pose drives a joint beyond a declared limit (actuator stroke, passive joint range).

    ``samples`` holds the flat indices of the offending batch samples, ``limits`` the names
    (``"limb 2 S"``) of the limits crossed at the first of them.
    """

    def __init__(self, message: str, samples=None, limits=None):
        super().__init__(message)
        self.samples = samples
        self.limits = limits


class GeneratedArtifactError(RuntimeError):
    """A generated evaluator file is missing, corrupt or unreadable."""


class CompilerUnavailableError(RuntimeError):
    """The 'c' backend was requested but no working C compiler was found."""


class DescriptionError(ValueError):
    """A mechanism description is invalid; the message says where and why."""


class FileAccessError(ValueError):
    """A file parakin was asked to read or write is not one it may touch: not a regular
    file (a device, a FIFO, a folder), larger than its byte cap, a symbolic link where an
    output goes, or an empty path.  The message names the file and what to change."""


class MemoryBudgetError(ValueError):
    """A request (samples, grid points, rows) would need more memory than the budget
    (:mod:`parakin.budget`); refused before anything is allocated.  The message says what
    the request would need and what to change."""


class SimulationError(ValueError):
    """A simulated motion left where the equations of motion hold (forward kinematics found no
    pose, a singular pose, a joint limit) or the controller returned bad forces; the message
    names the time and the cause."""


class LoadInstabilityWarning(RuntimeWarning):
    """Under a large external load the platform's total stiffness is not positive definite: the load
    term has cancelled the elastic stiffness in some direction (a buckling-like loss of stability), so
    the loaded pose has no stable equilibrium.  The message names the sample, the pose and the smallest
    eigenvalue; ``errors='mask'`` also marks those samples invalid (NaN)."""
