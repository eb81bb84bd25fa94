"""The result of a retiming: the timed motion, the solution on the grid, and how close each
limit comes (the ratios, and the limit that is active at each grid point)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from parakin.analysis.retime.coefficients import PathCoefficients

ACTIVE_TOL = 1e-6
"""A limit is *active* at a grid point when its value is within this fraction of it."""


@dataclass(frozen=True)
class RetimeResult:
    """A time-optimal motion along a path (see :func:`retime`).

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times (every ``dt`` and at ``duration``) [s].
    g, g_dot, g_ddot : ndarray, shape (n, n_g)
        The motion at those times [coordinate units, per s, per s^2].
    s_t : ndarray, shape (n,)
        The path parameter at those times.
    duration : float
        The motion's duration [s].
    s, s_dot : ndarray, shape (N+1,)
        Grid (uniform, or refined where it did not resolve the path) and the solution's path rate there
        [1/s].
    s_ddot : ndarray, shape (N,)
        Path acceleration [1/s^2], constant on each interval [s_i, s_{i+1}].
    t_grid : ndarray, shape (N+1,)
        Time at the grid points [s].
    s_dot_max : ndarray, shape (N+1,)
        The maximum-velocity curve: largest s_dot at which some s_ddot satisfies every limit.
    s_dot_controllable : ndarray, shape (N+1,)
        Upper end of TOPP-RA's controllable sets: largest s_dot from which the path can still end at rest.
    q_dot_ratio, q_ddot_ratio : ndarray, shape (N+1, f)
        ``|q_dot| / q_dot_max`` and ``|q_ddot| / q_ddot_max`` (the larger of the accelerations arriving
        at and leaving the point).
    force_ratio : ndarray, shape (N+1, f), or None
        Likewise for the forces (None without force limits).
    motor_torque_ratio : ndarray, shape (N+1, f), or None
        The larger of the two efficiency branches' motor torques (see :func:`retime`) over the limit
        (None without motor torque limits).
    active : ndarray of str, shape (N+1,)
        The limit with the largest fraction where it is within :data:`ACTIVE_TOL` of 1
        (``'q2_dot'``, ``'q1_ddot'``, ``'f3'``, ``'tau1'`` for motor 1's torque), else ``''``.
    coefficients : PathCoefficients
        The path's actuator-space coefficients on the grid.
    limits : dict
        The limits used.
    timings : dict
        Seconds spent: ``coefficients``, ``toppra``, ``sampling``, ``max_velocity_curve``.
    """

    t: np.ndarray
    g: np.ndarray
    g_dot: np.ndarray
    g_ddot: np.ndarray
    s_t: np.ndarray
    duration: float
    s: np.ndarray
    s_dot: np.ndarray
    s_ddot: np.ndarray
    t_grid: np.ndarray
    s_dot_max: np.ndarray
    s_dot_controllable: np.ndarray
    q_dot_ratio: np.ndarray
    q_ddot_ratio: np.ndarray
    force_ratio: np.ndarray | None
    active: np.ndarray
    coefficients: PathCoefficients
    limits: dict
    timings: dict = field(default_factory=dict)
    motor_torque_ratio: np.ndarray | None = None



def _ratios(coef: PathCoefficients, sd, u, lim, force_abc, torque_abc) -> dict:
    """The fields ``q_dot_ratio``, ``q_ddot_ratio``, ``force_ratio``, ``motor_torque_ratio`` and
    ``active`` of :class:`RetimeResult` for the solution ``sd`` (s_dot at the grid points) and
    ``u`` (s_ddot per interval) under the limits ``lim``."""
    x = sd**2
    q_dot_ratio = np.abs(coef.q1) * sd[:, None] / lim.v_max
    q_ddot_ratio = _accel_ratio(coef.q1, coef.q2, np.zeros_like(coef.q1), u, x, lim.a_max)
    force_ratio = None if lim.f_max is None else _accel_ratio(*force_abc, u, x, lim.f_max)
    torque_ratio = None
    if torque_abc:
        torque_ratio = np.maximum(*(_accel_ratio(a, b, c, u, x, t_max) for a, b, c, t_max in torque_abc))
    active = _active(q_dot_ratio, q_ddot_ratio, force_ratio, torque_ratio)
    return {"q_dot_ratio": q_dot_ratio, "q_ddot_ratio": q_ddot_ratio, "force_ratio": force_ratio,
            "motor_torque_ratio": torque_ratio, "active": active}


def _accel_ratio(a, b, c, u, x, lim):
    """|a u + b x + c| / lim at the grid points, the larger with the arriving (u_{i-1})
    and the leaving (u_i) path acceleration."""
    u_out = np.append(u, u[-1])
    u_in = np.insert(u, 0, u[0])
    r_out = np.abs(a * u_out[:, None] + b * x[:, None] + c)
    r_in = np.abs(a * u_in[:, None] + b * x[:, None] + c)
    return np.maximum(r_out, r_in) / lim


def _active(*ratios_named):
    names, cols = [], []
    for kind, r in zip(("dot", "ddot", "force", "torque"), ratios_named, strict=False):
        if r is None:
            continue
        for j in range(r.shape[1]):
            names.append(f"f{j + 1}" if kind == "force" else f"tau{j + 1}" if kind == "torque" else f"q{j + 1}_{kind}")
            cols.append(r[:, j])
    R = np.column_stack(cols)
    best = np.argmax(R, axis=1)
    top = R[np.arange(len(R)), best]
    return np.where(top >= 1 - ACTIVE_TOL, np.array(names, dtype=object)[best], "")
