"""Rigid-body dynamics of a described mechanism: the public methods (:mod:`~parakin.dynamics.methods`),
the evaluators' extra inputs -- gravity, inertia, the external wrench
(:mod:`~parakin.dynamics.evaluator_inputs`), the run-time inertial parameters
(:mod:`~parakin.dynamics.inertia`) and motor sizing (:mod:`~parakin.dynamics.motor`).

The names that 0.3 documented as ``parakin.dynamics.X`` (``Dynamics``, ``shared_inputs``,
``wrench_inputs``, ``wrench_at_point``) still resolve here for one release, with a
DeprecationWarning naming where each went.
"""

from __future__ import annotations

import importlib

from parakin._moved import warn_moved

_MOVED = {
    "Dynamics": "parakin.results",
    "shared_inputs": "parakin.dynamics.evaluator_inputs",
    "wrench_inputs": "parakin.dynamics.evaluator_inputs",
    "wrench_at_point": "parakin.dynamics.evaluator_inputs",
}


def __getattr__(name: str):
    if name in _MOVED:
        warn_moved(f"parakin.dynamics.{name}", f"{_MOVED[name]}.{name}")
        return getattr(importlib.import_module(_MOVED[name]), name)
    raise AttributeError(f"module 'parakin.dynamics' has no attribute {name!r}")
