"""What the helpers below :mod:`parakin.mechanism` need of a mechanism, stated once.

The kinematics, dynamics, validity and accuracy helpers, the bound evaluators and the
generic screw engine all take the mechanism they work for.  They sit below
:mod:`parakin.mechanism` in the import graph, so they never import
:class:`~parakin.mechanism.Mechanism`: they are typed with :class:`MechanismLike`, which
names exactly the attributes and methods they use (a type checker holds
:class:`~parakin.mechanism.Mechanism` to it; ``tests/test_import_graph.py`` holds the graph
to its layers).  Nothing here is private: these are the mechanism's shared contract.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from parakin.mechanisms.spec import MechanismSpec
from parakin.results import Result

__all__ = ["MechanismLike"]


class MechanismLike(Protocol):
    """The mechanism as its helpers see it (implemented by :class:`parakin.mechanism.Mechanism`)."""

    key: str
    """The generated evaluators' key: a built-in's name or a generated folder's path."""
    name: str
    spec: MechanismSpec
    inertia_cache: dict
    """Inertial parameters per (geometry, inertia), kept by :mod:`parakin.dynamics.evaluator_inputs`."""

    @property
    def coordinates(self) -> tuple[str, ...]: ...
    @property
    def parameters(self) -> tuple[str, ...]: ...
    @property
    def f(self) -> int: ...
    @property
    def home_pose(self) -> tuple[float, ...]: ...
    @property
    def has_joint_limits(self) -> bool: ...
    @property
    def limit_table(self) -> tuple: ...

    def geometry_values(self, func: str, geometry: Any) -> tuple[float, ...]: ...

    def characteristic_length(self, geo: tuple[float, ...]) -> float: ...

    def limit_vector(self, func: str, limits: Any, *, strict: bool = False) -> np.ndarray | None: ...

    def evaluate(self, method: str, named: dict, geometry: Any, backend: str, errors: str,
                 singularity_tol: float = 0.0, func: str | None = None,
                 shared: Callable[[dict], dict] | None = None, limits: Any = None,
                 threads: int | None = None, out: Any = None) -> Result: ...

    def pose(self, g: Any, *, geometry: Any = None) -> tuple[np.ndarray, np.ndarray]: ...

    def inverse_kinematics(self, g: Any, **options: Any) -> Any: ...

    def constrained_coordinates(self, g: Any, **options: Any) -> np.ndarray: ...

    def forward_kinematics(self, q: Any, **options: Any) -> Any: ...

    def forward_velocity(self, g: Any, q_a_dot: Any, **options: Any) -> Any: ...

    def forward_accelerator(self, g: Any, q_a_dot: Any, q_a_ddot: Any, **options: Any) -> Any: ...

    def forward_motion(self, q: Any, q_a_dot: Any, q_a_ddot: Any, **options: Any) -> Any: ...
