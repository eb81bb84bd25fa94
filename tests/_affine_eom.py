"""Test oracle: the equations of motion assembled from the affine maps of the generated
``inverse_dynamics`` and ``inverse_acceleration`` (parakin 0.4's runtime, kept only here).

Both evaluators are affine in the pose accelerations: ``force = M_id g_ddot + h_id`` and
``q_a_ddot = J_q g_ddot + b``.  One call of each on the n_g + 1 samples ``(g, g_dot, e_k)``
and ``(g, g_dot, 0)`` gives their coefficients by differences (exact but for rounding, no
step size), and ``M_a = M_id J_q^-1``, ``h_a = h_id - M_a b``.  This shares no formula with
the generated ``mass_matrix`` / ``equations_of_motion`` (derive/motion_equations.py: the
virtual work of ``I_b V_b`` through J^+), only the body data and the pose.
"""

from __future__ import annotations

import numpy as np

from parakin.dynamics import evaluator_inputs as _dyn


def actuator_form(mech, g, g_dot, *, inertia=None, gravity=None, wrench=None, backend="numpy"):
    """``(M_a (..., f, f), h_a (..., f))`` at the states (g (..., n_g), g_dot (..., n_g))."""
    g, g_dot = np.asarray(g, dtype=float), np.asarray(g_dot, dtype=float)
    ng = g.shape[-1]
    batch = np.broadcast_shapes(g.shape[:-1], g_dot.shape[:-1])
    G = np.broadcast_to(g[..., None, :], batch + (ng + 1, ng))
    Gd = np.broadcast_to(g_dot[..., None, :], batch + (ng + 1, ng))
    Gdd = np.broadcast_to(np.eye(ng + 1, ng), batch + (ng + 1, ng))
    kw = dict(geometry=None, backend=backend, errors="raise", singularity_tol=0.0, limits=False)
    qdd = mech.evaluate("inverse_acceleration", {"g": G, "g_dot": Gd, "g_ddot": Gdd}, **kw)
    b = qdd[..., ng, :]
    J_q = np.swapaxes(qdd[..., :ng, :] - b[..., None, :], -1, -2)
    named = {"g": G, "g_dot": Gd, "g_ddot": Gdd}
    if wrench is not None:
        w = np.broadcast_to(np.asarray(wrench, dtype=float)[..., None, :], batch + (ng + 1, 6))
        named.update(_dyn.wrench_inputs("oracle", w))
    shared = _dyn.shared_inputs(mech, "oracle", inertia, gravity, evaluator="inverse_dynamics")
    force = mech.evaluate("inverse_dynamics", named, shared=shared, **kw).force
    h_id = force[..., ng, :]
    M_id = np.swapaxes(force[..., :ng, :] - h_id[..., None, :], -1, -2)
    M_a = np.swapaxes(np.linalg.solve(np.swapaxes(J_q, -1, -2), np.swapaxes(M_id, -1, -2)), -1, -2)
    return M_a, h_id - np.einsum("...ij,...j->...i", M_a, b)
