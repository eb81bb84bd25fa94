"""The glue to toppra: the limits as toppra constraint objects returning the precomputed
arrays, the path as toppra sees it, and the solve on a scaled path parameter."""

from __future__ import annotations

import math

import numpy as np

from parakin.analysis.retime.coefficients import PathCoefficients

# toppra's stage-wise solver bounds x = s_dot^2 and u = s_ddot by 1e4
# (toppra.constants.MAXX, MAXU); a solution reaching a good fraction of that is
# clipped by the solver, not by the limits.
_TOPPRA_MAX = 1e4


def _toppra():
    try:
        import toppra
        import toppra.algorithm
        import toppra.constraint
    except ImportError:
        raise ImportError("retime needs toppra: pip install 'parakin[retime]'") from None
    return toppra


def _constraints(coef: PathCoefficients, scale, v_max, a_max, force_abc, f_max, torque_abc=()):
    """toppra constraint objects returning the precomputed arrays at the grid points.

    toppra works on sigma = scale * s (see :func:`_solve`): derivatives by sigma
    are those by s divided by scale (first order) and scale^2 (second order)."""
    from toppra.constraint import DiscretizationType, LinearConstraint
    from toppra.constraint.linear_constraint import canlinear_colloc_to_interpolate

    grid = coef.s * scale

    class Precomputed(LinearConstraint):
        """``a u + b x + c`` in ``{v : F v <= h}`` and ``xbound`` at the grid points, precomputed.

        Interpolation discretization (toppra's default for its joint
        accelerations): the limits hold at s_i with (x_i, u_i) and at s_{i+1}
        with (x_i + 2 ds u_i, u_i), i.e. for the acceleration arriving at and
        leaving every grid point."""

        def __init__(self, dof, a=None, b=None, c=None, F=None, h=None, xbound=None):
            super().__init__()
            self.dof = dof
            self._params = (a, b, c, F, h, xbound)
            if a is not None:
                self.identical = True
                self.set_discretization_type(DiscretizationType.Interpolation)

        def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
            a, b, c, F, h, xbound = self._params
            if len(gridpoints) != len(grid) or not np.array_equal(gridpoints, grid):
                raise ValueError("retime: toppra asked for another grid than the precomputed one")
            if a is None:
                return None, None, None, None, None, None, xbound
            return canlinear_colloc_to_interpolate(a, b, c, F, h, xbound, None, gridpoints, identical=True)

    f = coef.q1.shape[1]
    eye = np.vstack([np.eye(f), -np.eye(f)])
    n = len(coef.s)
    xbound = np.column_stack([np.zeros(n), _velocity_bound(coef.q1, v_max) * scale**2])
    out = [Precomputed(f, xbound=xbound),
           Precomputed(f, coef.q1 / scale, coef.q2 / scale**2, np.zeros_like(coef.q1), eye,
                       np.concatenate([a_max, a_max]))]
    if force_abc is not None and f_max is not None:
        a, b, c = force_abc
        out.append(Precomputed(f, a / scale, b / scale**2, c, eye, np.concatenate([f_max, f_max])))
    for a, b, c, lim in torque_abc:  # motor torques, one linear form per efficiency branch
        out.append(Precomputed(f, a / scale, b / scale**2, c, eye, np.concatenate([lim, lim])))
    return out, grid


def _velocity_bound(q1, v_max):
    """Largest x = s_dot^2 with |q'_i| s_dot <= v_i for every actuator, (N+1,)."""
    return 1.0 / (np.abs(q1) / v_max).max(axis=1) ** 2


class _ToppraPath:
    """The geometric path seen by toppra (only its interval and dof are used:
    the constraints are precomputed)."""

    def __init__(self, path, n_g, scale):
        self._path, self._n_g, self._scale = path, n_g, scale

    def __call__(self, sigma, order=0):
        return self._path(np.atleast_1d(sigma) / self._scale)[order] / self._scale**order

    @property
    def dof(self):
        return self._n_g

    @property
    def path_interval(self):
        return np.array([0.0, self._scale])

    @property
    def waypoints(self):
        return None



def _what_to_raise(lim) -> str:
    """What to change when toppra finds no motion: the load limits that can leave no way to brake
    in time (the ones given), else what is left (rate and acceleration limits alone always admit
    a motion from rest to rest, so a failure there is toppra's numerics on this grid)."""
    given = [name for name, value in (("force_max", lim.f_max), ("motor_torque_max", lim.tau_max))
             if value is not None]
    if given:
        return f"raise {' or '.join(given)} (the limits leave no way to brake in time)"
    return ("with rate and acceleration limits alone this is toppra's numerics: try other gridpoints, or limits "
            "closer to the path's needs")


def _solve(toppra, coef: PathCoefficients, gpath, n_g, lim, force_abc, torque_abc, X=None):
    """toppra's time-optimal solution on the grid ``coef.s``: ``(instance, s_dot, K, scale, X)``,
    the TOPPRA instance (on sigma = scale s), s_dot [1/s] at the grid points, the
    controllable sets K (by sigma) and the bound X of s_dot^2 the scale is made for.

    toppra works on sigma = scale * s.  Its solver bounds x and u by 1e4 (MAXX, MAXU),
    and its forward pass lowers every x by 1e-8 (TINY) as a margin against round-off,
    which is 1e-8 relative only when x is not small.  With X the largest x the rate
    limits allow (an upper bound of the solution), x_sigma <= scale^2 X: the first
    scale keeps x_sigma <= 100.  If u_sigma comes near its bound (acceleration limits
    that do not bind within a grid step), the second is safe a priori:
    |u_sigma| <= x_sigma_max / (2 dsigma) = scale X (N - 1) / 2 <= 2500."""
    s = coef.s
    bound = np.sqrt(_velocity_bound(coef.q1[[0, -1]], lim.v_max))
    for k, (end, b) in enumerate(zip(lim.ends, bound)):
        if end > b:
            raise ValueError(f"retime: s_dot_ends[{k}] = {end:g} /s exceeds what the rate limits allow at s = {k}: "
                             f"at most {b:.6g} /s")
    if X is None:  # (a refined grid keeps the first grid's: its new points, at a turn, may have q' ~ 0)
        X = _velocity_bound(coef.q1, lim.v_max).max()
    first = 10.0 / math.sqrt(X)
    steps = max(len(s) - 1, round(1.0 / np.diff(s).min()))  # 1 / the smallest dsigma (a refined grid)
    safe = min(first, 0.25 * _TOPPRA_MAX / (X * steps / 2))
    for scale in dict.fromkeys((first, safe)):
        constraints, grid = _constraints(coef, scale, lim.v_max, lim.a_max, force_abc, lim.f_max, torque_abc)
        instance = toppra.algorithm.TOPPRA(constraints, _ToppraPath(gpath, n_g, scale), gridpoints=grid,
                                           solver_wrapper="seidel")
        sdd, sd, _, K = instance.compute_parameterization(lim.ends[0] * scale, lim.ends[1] * scale, return_data=True)
        if sd is None or np.any(~np.isfinite(sd)):
            # from rest to rest with rate and acceleration limits this cannot happen; force
            # limits close to the static forces can leave no way to brake in time
            raise ValueError(f"retime: no motion along this path satisfies the limits (toppra: "
                             f"{instance.problem_data.return_code}); {_what_to_raise(lim)}")
        if np.abs(sdd).max() <= 0.5 * _TOPPRA_MAX:
            break
    else:  # pragma: no cover - excluded by the safe scale
        raise RuntimeError("retime: toppra's solution reaches its internal bound on s_ddot")
    return instance, sd / scale, K, scale, X
