"""Workspace and capability maps: where a mechanism can go, how well, and how fast.

:func:`workspace_map` evaluates a grid (or any samples) of the generalized
coordinates g and gives, per pose, a status code with its reason and the
requested quantities:

* 0 ``reachable``: every limb reaches, no singularity (all quantities defined);
* 1 ``unreachable``: a limb cannot reach (its ``reach`` measure < 0);
* 2 ``actuation singularity``: a limb's transmission measure <=
  ``singularity_tol`` (3-PRS: the rod cosine s1 . s3_i);
* 3 ``constraint singularity``: J rank-deficient (QR pivot ratio of the
  unit-scaled J <= ``singularity_tol``) while every limb transmits;
* 4 ``overflow``: the inputs are too large to evaluate in double precision;
* 5 ``joint at limit``: every limb reaches, but a joint is beyond its declared
  limit (actuator stroke or passive joint range, :attr:`Mechanism.limits
  <parakin.mechanism.Mechanism.limits>` or ``limits=``).

``limb`` is the limb that decides (1-based, 0 for none), ``limbs`` a bit
mask of every limb failing the deciding check (bit i-1 for limb i), and
``joint`` the limit that decides code 5 (1-based index into
``attrs['limit_names']``, the one crossed by the most, 0 otherwise).
Checks run in the order overflow/unreachable, joint limits, actuation,
constraint; the first that fails decides.  A pose whose twists
:meth:`~parakin.mechanism.Mechanism.forward_velocity` cannot compute to its
accuracy contract (1e-6 relative, only close to a singularity) counts as
singular, of the kind of its smaller measure.  The singularity measures and
the condition number are given wherever every limb reaches (codes 0, 2, 3
and 5), the limit margins too, the capability figures at code 0 only.

Capability figures (derivation)
-------------------------------
At a regular pose the feasible platform twists are ``t = K q_dot`` with
``K = J^-1 [I_f; 0]`` (the first f columns of J^-1, i.e. J_a^P of Eq. 7:
``J t = (q_dot; 0)``), and the actuator rates of a feasible twist are
``q_dot = J_a t``.  Split ``K = [K_v; K_w]`` (velocity of O'; angular
velocity).  With per-actuator limits ``|q_dot_i| <= c_i``, the largest
speed s in the direction of a unit twist u is ``1 / max_i |J_a,i u| / c_i``,
and the worst direction of a subspace S of unit twists gives
``1 / max_{u in S} max_i |J_a,i u| / c_i``.

* Translation at zero rotation: ``X_0 = null(K_w)`` (actuator rates that do
  not rotate the platform, dimension k), ``V_0 = K_v X_0``.  With P an
  orthonormal basis of X_0 and ``B = K_v P`` (3 x k, full rank at a regular
  pose), a unit ``v`` in V_0 needs ``q_dot = P B^+ v``; the rows of ``B^+``
  lie in V_0, so ``max_{|v|=1} |(P B^+)_i v| = |(P B^+)_i|_2`` and

      speed_translation = 1 / max_i |(P B^+)_i|_2 / c_i     [m/s]

* Rotation: the rates whose O' velocity has no component along V_0,
  ``X_1 = null(B^T K_v)`` (for the 3-PRS: O' keeps its height; its
  parasitic x, y motion is part of the rotation), basis Q, ``C = K_w Q``:

      speed_rotation = 1 / max_i |(Q C^+)_i|_2 / c_i        [rad/s]

* At rest the velocity-product terms of Eq. 18 vanish: ``J A = (q_ddot; 0)``,
  the accelerator is the ordinary acceleration and the same K maps
  actuator accelerations to it, so ``acceleration_translation`` [m/s^2] and
  ``acceleration_rotation`` [rad/s^2] are the same formulas with the
  acceleration limits.

An empty subspace (no translation without rotation, or no rotation at all)
gives 0.  The figures are computed where the status is 0 (NaN elsewhere).

* Forces (:meth:`~parakin.mechanism.Mechanism.inverse_dynamics`): at rest the
  actuator forces are affine in the accelerations, ``F = F_0 + Psi q_ddot``
  with ``F_0`` the forces that hold the pose against gravity and the tool
  ``wrench`` (``force_hold = max_i |F_0,i|``) and ``Psi = M_g (dq/dg)^-1`` the
  joint-space inertia (``M_g = dF/dg_ddot`` from the dynamics without
  gravity).  A unit acceleration u of a subspace needs ``q_ddot = R u``
  (``R = P B^+`` or ``Q C^+``, as above), so ``|F_0,i + s (Psi R u)_i| <= F_i``
  for s up to ``(F_i - |F_0,i|) / |(Psi R u)_i|`` in the worse of ``+-u``;
  the worst direction gives ``1 / max_i |(Psi R)_i|_2 / (F_i - |F_0,i|)``
  (``force_acceleration_translation`` [m/s^2], ``..._rotation``
  [rad/s^2]), 0 where some actuator cannot even hold the load.  NaN where
  dq/dg is singular (a singularity of the coordinates, e.g. theta = 0 of the
  3-PRS) or the dynamics misses its accuracy contract.

Scale
-----
Samples are evaluated in chunks (``chunk``), each padded at both ends so that
the vectorized C kernels compute every sample the same way wherever it
falls: results do not depend on the chunking.  A ``dask.array`` grid
``(n, n_g)`` is mapped block by block (``map_blocks``) and computed with the
active dask scheduler (a ``dask.distributed`` cluster if a Client is
active), with results identical to the in-process run; install the
``dask`` extra (``pip install 'parakin[dask]'``).

Modules
-------
The package's modules, one job each (their names are internal; import from here):
``fields`` (the status codes and quantities), ``map`` (:class:`WorkspaceMap` and its NPZ
file), ``grid``, ``options`` (checked once, before any work), ``capability`` (the figures'
linear algebra), ``block`` (the statuses and quantities of one block of samples), ``run``
(chunks, threads, dask; :func:`workspace_map`, :func:`geometry_sweep`) and ``summary``.
"""

from __future__ import annotations

from parakin.analysis.workspace.fields import (
    ACTUATION_SINGULARITY,
    CAPABILITY,
    CONSTRAINT_SINGULARITY,
    FORCE,
    JOINT_LIMIT,
    KINEMATIC,
    LIMITS,
    OVERFLOW,
    QUANTITIES,
    REACHABLE,
    STATUS,
    STIFFNESS,
    UNREACHABLE,
)
from parakin.analysis.workspace.grid import workspace_grid
from parakin.analysis.workspace.map import MAX_LOAD_BYTES, WorkspaceMap, load  # noqa: F401
from parakin.analysis.workspace.run import DEFAULT_CHUNK, geometry_sweep, workspace_map  # noqa: F401
from parakin.analysis.workspace.summary import format_summary, summarize

# MAX_LOAD_BYTES and DEFAULT_CHUNK (the defaults of load and of workspace_map's chunk) are
# importable from here as before, and not in __all__ (noqa F401)

__all__ = [
    "STATUS",
    "KINEMATIC",
    "CAPABILITY",
    "FORCE",
    "REACHABLE",
    "UNREACHABLE",
    "ACTUATION_SINGULARITY",
    "CONSTRAINT_SINGULARITY",
    "OVERFLOW",
    "JOINT_LIMIT",
    "LIMITS",
    "STIFFNESS",
    "QUANTITIES",
    "WorkspaceMap",
    "workspace_grid",
    "workspace_map",
    "geometry_sweep",
    "summarize",
    "format_summary",
    "load",
]

# The public home of the functions is this package, as before it was split: help() and the
# API reference name parakin.analysis.workspace.<name>.  (A class keeps the module that defines
# it, where the API reference documents it and inspect.getsource finds it.)
for _fn in (workspace_grid, workspace_map, geometry_sweep, summarize, format_summary, load):
    _fn.__module__ = __name__
del _fn
