"""Time-optimal retiming of a geometric path under actuator limits (TOPP-RA).

Given a path g(s), s in [0, 1], in a mechanism's generalized coordinates,
:func:`retime` finds the fastest motion s(t) along it, from rest to rest,
such that every actuator respects its rate, acceleration and (optionally)
force limits.  parakin evaluates, batched on one backend, the path
coefficients in actuator space on a grid of s (chain rule, paper Eqs. 6, 18):

* ``q(s)   = q(g(s))``                                 (inverse kinematics)
* ``q'(s)  = J_q g'``                                  (``inverse_velocity(g, g')``)
* ``q''(s) = J_q g'' + g'^T H_q g'``                   (``inverse_acceleration(g, g', g'')``)

so that along s(t), with ``x = s_dot^2`` and ``u = s_ddot``,
``q_dot = q' s_dot`` and ``q_ddot = q' u + q'' x``.  The limits become the
canonical linear constraints of TOPP-RA (Pham & Pham, "A new approach to
time-optimal path parameterization based on reachability analysis", IEEE
T-RO 2018) -- ``x <= min_i (q_dot_max_i / |q'_i|)^2`` and
``|q' u + q'' x| <= q_ddot_max`` -- handed to the package ``toppra`` as
constraint objects that return the precomputed arrays; toppra's reachability
analysis (backward controllable sets, greedy forward pass) does the rest.

Actuator forces, ``force(g, g_dot, g_ddot) = M(g) g_ddot + C(g, g_dot) + G(g)``
with C quadratic in g_dot, are second-order along the path:
``force = a(s) u + b(s) x + c(s)`` with ``c = force(g, 0, 0)``,
``a = force(g, 0, g') - c`` and ``b = force(g, g', g'') - c``.

Needs the ``retime`` extra (``pip install 'parakin[retime]'``: toppra, SciPy).

The package's modules, one job each (import from here): ``path`` (the geometric path),
``coefficients`` (what the limits become along it), ``solver`` (the glue to toppra),
``result``, ``options`` and ``run`` (:func:`retime`), ``loads`` (an external wrench on the base's or the
tool's axes along the path); with jerk limits ``jerk`` (the actuator jerk by AD, the
optimal control problem and IPOPT) and ``jerk_run`` (its result, checks and sampling); ``move`` (jerk-limited
point-to-point moves: Ruckig in actuator coordinates, or the straight line in pose coordinates retimed).
"""

from __future__ import annotations

from parakin.analysis.retime.coefficients import (
    PathCoefficients,
    force_coefficients,
    path_coefficients,
)
from parakin.analysis.retime.jerk import actuator_jerk
from parakin.analysis.retime.jerk_run import JerkRetimeResult
from parakin.analysis.retime.move import MoveResult, move
from parakin.analysis.retime.path import (
    GeometricPath,
    chord_parameter,
    path_from_samples,
    sprint_z3_path,
)
from parakin.analysis.retime.result import ACTIVE_TOL, RetimeResult  # noqa: F401
from parakin.analysis.retime.run import retime

# ACTIVE_TOL is importable from here as before, and not in __all__ (noqa F401)

__all__ = [
    "RetimeResult",
    "JerkRetimeResult",
    "actuator_jerk",
    "move",
    "MoveResult",
    "PathCoefficients",
    "GeometricPath",
    "retime",
    "path_coefficients",
    "force_coefficients",
    "sprint_z3_path",
    "chord_parameter",
    "path_from_samples",
]

# The public home of the functions is this package, as before it was split: help() and the
# API reference name parakin.analysis.retime.<name>.  (A class keeps the module that defines
# it, where the API reference documents it and inspect.getsource finds it.)
for _fn in (retime, actuator_jerk, move, path_coefficients, force_coefficients, sprint_z3_path, chord_parameter, path_from_samples):
    _fn.__module__ = __name__
del _fn
