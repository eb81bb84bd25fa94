"""Independent check of the screw-theory results (the paper's "CAD check").

The paper verified its Fig. 4 against a CAD model.  Here the check is
automatic differentiation: the closed-form inverse kinematics q(g) and the
pose (r(g), R(g)) are differentiated along the trajectory by CasADi's forward
mode (exact to rounding), which uses neither the Jacobian nor the Hessian:

* ``q_dot = dq/dg g_dot``, ``q_ddot = d/dt (dq/dg g_dot)``;
* ``v = dr/dt``, ``v_dot = d^2 r / dt^2``, ``[w]x = R_dot R^T``, ``w_dot = d w / dt``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from parakin.runtime import artifacts

__all__ = ["Deviation", "RTOL", "ad_reference", "compare", "exceeded"]

# The stated tolerance of the verification: relative deviation (max |dev| / max |reference| over the
# valid samples) of any quantity.  A consistent description agrees to ~1e-15 (rounding only, README);
# 1e-6 is what the evaluators promise even close to the singularity thresholds.  Beyond it the
# screw-theory results and the closed-form inverse kinematics disagree: the description contradicts
# itself (a flipped actuated axis gives 2) or an evaluator is wrong, and the results are not written.
RTOL = 1e-6


@cache
def _reference_function(mechanism: str = "prs3"):
    import casadi as ca

    ik = artifacts.casadi_function(mechanism, "inverse_kinematics")
    pose = artifacts.casadi_function(mechanism, "pose")
    ng, npar = ik.size1_in(0), ik.size1_in(1)
    g, gd, gdd = (ca.SX.sym(n, ng) for n in ("g", "g_dot", "g_ddot"))
    geo = ca.SX.sym("geometry", npar)
    # Function.call always returns a list; a plain call returns a bare SX
    # when the function has a single output (then [0] would be its first entry)
    q = ik.call([g, geo])[0]
    r, R_flat = pose.call([g, geo])[:2]
    q_dot = ca.jtimes(q, g, gd)
    q_ddot = ca.jtimes(q_dot, g, gd) + ca.jtimes(q, g, gdd)
    v = ca.jtimes(r, g, gd)
    v_dot = ca.jtimes(v, g, gd) + ca.jtimes(r, g, gdd)
    R = ca.reshape(R_flat, 3, 3).T  # row-major flattening
    Rd = ca.reshape(ca.jtimes(R_flat, g, gd), 3, 3).T
    W = Rd @ R.T
    w = ca.vertcat(W[2, 1], W[0, 2], W[1, 0])
    w_dot = ca.jtimes(w, g, gd) + ca.jtimes(w, gd, gdd)
    return ca.Function("ad_reference", [g, gd, gdd, geo], [q, q_dot, q_ddot, v, w, v_dot, w_dot])


def ad_reference(g: ArrayLike, g_dot: ArrayLike, g_ddot: ArrayLike, geometry: Any,
                 mechanism: str = "prs3") -> dict[str, np.ndarray]:
    """CasADi AD of the closed-form IK and pose along samples: uses neither J nor H.

    Parameters
    ----------
    g, g_dot, g_ddot : array_like, shape (n, n_g)
        Pose, rates and accelerations of the generalized coordinates [m, rad, per s, per s^2].
    geometry : tuple of float or Parameters
        The parameter values in the description's order (a tuple, or an
        object with ``as_tuple()``).
    mechanism : str
        The mechanism's generated folder (built-in name or path).

    Returns
    -------
    dict of str to ndarray
        ``q, q_dot, q_ddot`` (n, f) and ``v, w, v_dot, w_dot`` (n, 3) [SI units].
    """
    import casadi as ca

    ng = np.shape(g)[-1]
    g, g_dot, g_ddot = (np.asarray(x, dtype=float).reshape(-1, ng) for x in (g, g_dot, g_ddot))
    n = g.shape[0]
    geo = geometry.as_tuple() if hasattr(geometry, "as_tuple") else tuple(geometry)
    f = _reference_function(mechanism).map(n, "serial")
    out = f(ca.DM(g.T), ca.DM(g_dot.T), ca.DM(g_ddot.T), ca.DM(list(geo)))
    names = ("q", "q_dot", "q_ddot", "v", "w", "v_dot", "w_dot")
    return {k: np.asarray(x.full()).T for k, x in zip(names, out, strict=True)}


@dataclass(frozen=True)
class Deviation:
    """Largest deviation of a computed quantity from the AD reference.

    Attributes
    ----------
    name, unit : str
        The quantity (``'q_ddot'``) and its unit.
    max_abs : float
        Largest absolute deviation over the samples.
    peak : float
        Largest absolute reference value, for scale (:attr:`relative`).
    """

    name: str
    unit: str
    max_abs: float
    peak: float  # max |reference|, for scale

    @property
    def relative(self) -> float:
        return self.max_abs / self.peak if self.peak > 0 else self.max_abs


def compare(result: Any, reference: dict, actuator_unit: str = "m") -> list[Deviation]:
    """Deviations of a :class:`parakin.mechanism.Motion` from :func:`ad_reference`.

    Parameters
    ----------
    result : Motion
        Samples (n,) of q, q_a_dot, q_a_ddot, twist and acceleration.
    reference : dict
        What :func:`ad_reference` returned for the same samples.
    actuator_unit : str
        The unit of q ('m' for prismatic actuators, 'rad' for revolute ones,
        'SI' when they mix lengths and angles).

    Returns
    -------
    list of Deviation
        One per quantity (q, q_dot, q_ddot, v, w, v_dot, w_dot).

    Raises
    ------
    ValueError
        Shapes of result and reference differ.
    """
    u = actuator_unit
    pairs = [
        ("q", u, result.q, reference["q"]),
        ("q_dot", u if u == "SI" else f"{u}/s", result.q_a_dot, reference["q_dot"]),
        ("q_ddot", u if u == "SI" else f"{u}/s^2", result.q_a_ddot, reference["q_ddot"]),
        ("v", "m/s", result.twist[:, :3], reference["v"]),
        ("w", "rad/s", result.twist[:, 3:], reference["w"]),
        ("v_dot", "m/s^2", result.acceleration[:, :3], reference["v_dot"]),
        ("w_dot", "rad/s^2", result.acceleration[:, 3:], reference["w_dot"]),
    ]
    out = []
    for name, unit, x, ref in pairs:
        if np.shape(x) != np.shape(ref):  # never let broadcasting compare the wrong entries
            raise ValueError(f"compare: {name} has shape {np.shape(x)}, the reference {np.shape(ref)}")
        ok = np.isfinite(x).all(axis=1)
        dev = float(np.max(np.abs(x[ok] - ref[ok]))) if ok.any() else float("nan")
        out.append(Deviation(name, unit, dev, float(np.max(np.abs(ref[ok]))) if ok.any() else 0.0))
    return out


def exceeded(deviations: Iterable[Deviation], rtol: float = RTOL) -> list[Deviation]:
    """The deviations beyond a relative tolerance.

    Parameters
    ----------
    deviations : iterable of Deviation
        From :func:`compare`.
    rtol : float
        Tolerance on :attr:`Deviation.relative` (default :data:`RTOL`).

    Returns
    -------
    list of Deviation
        Those beyond ``rtol`` (NaN ones, of quantities without a valid sample,
        are not counted: there is nothing to compare).
    """
    return [d for d in deviations if d.relative > rtol]
