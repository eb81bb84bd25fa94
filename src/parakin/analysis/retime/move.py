"""Jerk-limited rest-to-rest moves between two poses: time-optimal in actuator coordinates (Ruckig), the
pose along it by the forward kinematics; or along the straight line in pose coordinates (the jerk-limited
path retiming of :func:`~parakin.analysis.retime.retime`)."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from parakin import budget
from parakin.analysis.retime.options import _limit
from parakin.analysis.retime.run import SAMPLE_BYTES_PER_COORDINATE, retime
from parakin.kinematics.continuity import StartChart
from parakin.mechanism import Mechanism, get
from parakin.runtime.evaluators import DEFAULT_BACKEND

MODES = ("actuators", "line")


@dataclass(frozen=True)
class MoveResult:
    """A rest-to-rest move (see :func:`move`).

    Attributes
    ----------
    mode : str
        ``'actuators'`` (Ruckig in actuator coordinates) or ``'line'`` (the straight line in pose
        coordinates, retimed).
    t : ndarray, shape (n,)
        Sample times, every ``dt`` and at ``duration`` [s].
    duration : float
        [s].
    q, q_dot, q_ddot : ndarray, shape (n, f)
        Actuator positions, rates and accelerations [m or rad, per s, per s^2].
    g : ndarray, shape (n, n_g)
        The pose at the samples (mode 'actuators': the forward kinematics, continuous with ``g_start``
        sample by sample (a psi crossing pi runs on past it, no 2 pi jump), NaN where it has none).
    valid : ndarray of bool, shape (n,)
        Samples inside the workspace and the joint limits.
    warnings : tuple of str
        What the move does that it should not (leaves the workspace, crosses a joint limit), also
        issued as :class:`UserWarning`.
    retimed : JerkRetimeResult or None
        Mode 'line': the path retiming it comes from.
    """

    mode: str
    t: np.ndarray
    duration: float
    q: np.ndarray
    q_dot: np.ndarray
    q_ddot: np.ndarray
    g: np.ndarray
    valid: np.ndarray
    warnings: tuple[str, ...]
    retimed: Any = None


def _ruckig():
    try:
        import ruckig
    except ImportError:
        raise ImportError("move needs ruckig: pip install 'parakin[motion]'") from None
    return ruckig


def _ruckig_move(ruckig, q0, q1, v_max, a_max, j_max, dt):
    """Ruckig's time-optimal, time-synchronized rest-to-rest trajectory from q0 to q1, sampled every dt:
    ``(t, q, q_dot, q_ddot, duration)``."""
    f = len(q0)
    inp = ruckig.InputParameter(f)
    inp.current_position, inp.target_position = q0.tolist(), q1.tolist()
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = v_max.tolist(), a_max.tolist(), j_max.tolist()
    traj = ruckig.Trajectory(f)
    status = ruckig.Ruckig(f).calculate(inp, traj)
    if status not in (ruckig.Result.Working, ruckig.Result.Finished):
        raise ValueError(f"move: Ruckig found no trajectory ({status})")
    duration = float(traj.duration)
    n = duration / dt + 2
    budget.check(n * (f + 3 * f) * SAMPLE_BYTES_PER_COORDINATE, f"move: {duration:.6g} s every dt = {dt:g} s "
                 f"({n:.3g} samples)", "raise dt or the limits")
    t = np.arange(int(math.floor(duration / dt + 1e-9)) + 1) * dt
    if duration - t[-1] > 1e-12:
        t = np.append(t, duration)
    rows = [traj.at_time(float(x)) for x in t]
    q, qd, qdd = (np.array([r[k] for r in rows]) for k in range(3))
    return t, q, qd, qdd, duration


def _check_poses(mech, q, g_start, g_end, t, geometry, backend) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """The poses of the actuator samples (Newton from the straight line between the ends, which selects
    the assembly mode), where they are valid, and the warnings: outside the workspace, beyond a joint limit."""
    lam = np.linspace(0.0, 1.0, len(q))[:, None]
    guess = g_start + lam * (g_end - g_start)
    reach = mech.forward_kinematics(q, g0=guess, geometry=geometry, backend=backend, errors="mask", limits=False)
    out = []
    if not reach.valid.all():
        k = int(np.flatnonzero(~reach.valid)[0])
        out.append(f"the actuator-space move leaves the workspace (no pose for {int((~reach.valid).sum())} of "
                   f"{len(q)} samples, first at t = {t[k]:.6g} s): use mode='line' or an intermediate pose")
    valid = reach.valid
    if mech.has_joint_limits:
        lim = mech.forward_kinematics(q, g0=guess, geometry=geometry, backend=backend, errors="mask")
        beyond = reach.valid & ~lim.valid
        if beyond.any():
            k = int(np.flatnonzero(beyond)[0])
            out.append(f"the actuator-space move crosses a joint limit ({int(beyond.sum())} of {len(q)} samples, "
                       f"first at t = {t[k]:.6g} s): use mode='line' or an intermediate pose")
        valid = lim.valid
    return _continuous(mech, reach.value, g_start), valid, out


def _continuous(mech, g: np.ndarray, g_start: np.ndarray) -> np.ndarray:
    """The poses ``g`` (n, n_g) (the canonical chart: the 3-PRS's psi in (-pi, pi]) each in the chart of
    the last finite one before it, the first in that of ``g_start``: a continuous pose along the move."""
    chart, out = StartChart(mech), np.array(g, dtype=float)
    prev = np.asarray(g_start, dtype=float)
    for gk in out:  # (sample by sample: a long move turns psi by more than pi from its start)
        if np.isfinite(gk).all():
            prev = chart(gk, prev)
    return out


def move(mechanism: Any, g_start: ArrayLike, g_end: ArrayLike, *, q_dot_max: ArrayLike, q_ddot_max: ArrayLike,
         jerk: ArrayLike, mode: str = "actuators", dt: float = 1e-3, geometry: Any = None, backend: str = DEFAULT_BACKEND,
         gridpoints: int = 1000) -> MoveResult:
    """Jerk-limited time-optimal rest-to-rest move between two poses.

    Parameters
    ----------
    mechanism : Mechanism or str
    g_start, g_end : array_like (n_g,)
        The two poses [m or rad], in the order of ``mechanism.coordinates``.
    q_dot_max, q_ddot_max, jerk : float or array_like (f,)
        Per-actuator rate, acceleration and jerk limits [m or rad per s, s^2, s^3].
    mode : {'actuators', 'line'}
        'actuators' (default): the time-optimal move in actuator coordinates (Ruckig, every actuator
        reaching its end at the same time; each respects its limits exactly), the pose along it by the
        forward kinematics, checked on the samples: leaving the workspace or crossing a joint limit is
        warned about (``UserWarning``, and in ``warnings``), the pose NaN there.  'line': the straight
        line from g_start to g_end in pose coordinates, timed by
        ``retime(..., jerk=jerk, gridpoints=gridpoints)`` (the limits at its grid points).
    dt : float
        Sampling period [s].
    geometry, backend : as for the Mechanism methods.
    gridpoints : int
        Mode 'line': the retiming's grid.

    Returns
    -------
    MoveResult

    Raises
    ------
    ValueError
        Bad limits, poses or mode; the same start and end; mode 'line': what :func:`retime` raises.
    UnreachablePoseError, JointLimitError
        An end pose outside the workspace or the joint limits (and mode 'line': the line).
    """
    mech = mechanism if isinstance(mechanism, Mechanism) else get(mechanism)
    if mode not in MODES:
        raise ValueError(f"move: mode must be 'actuators' or 'line', got {mode!r}")
    n_g = len(mech.coordinates)
    ends = [np.asarray(x, dtype=float) for x in (g_start, g_end)]
    if any(e.shape != (n_g,) or not np.all(np.isfinite(e)) for e in ends):
        raise ValueError(f"move: g_start and g_end must be {n_g} finite coordinates ({', '.join(mech.coordinates)})")
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"move: dt must be a positive number of seconds, got {dt!r}")
    v_max, a_max, j_max = (_limit(x, name, mech.f, unit) for x, name, unit in (
        (q_dot_max, "q_dot_max", "m/s or rad/s"), (q_ddot_max, "q_ddot_max", "m/s^2 or rad/s^2"),
        (jerk, "jerk", "m/s^3 or rad/s^3")))
    q0, q1 = (mech.inverse_kinematics(e, geometry=geometry, backend=backend) for e in ends)
    if np.array_equal(q0, q1):
        raise ValueError("move: g_start and g_end are the same pose for the actuators: nothing to move")
    if mode == "line":
        return _line(mech, ends, v_max, a_max, j_max, dt, geometry, backend, gridpoints)
    t, q, qd, qdd, duration = _ruckig_move(_ruckig(), q0, q1, v_max, a_max, j_max, dt)
    g, valid, said = _check_poses(mech, q, ends[0], ends[1], t, geometry, backend)
    for w in said:
        warnings.warn(f"move: {w}", UserWarning, stacklevel=2)
    return MoveResult("actuators", t, duration, q, qd, qdd, g, valid, tuple(said))


def _line(mech, ends, v_max, a_max, j_max, dt, geometry, backend, gridpoints) -> MoveResult:
    """Mode 'line': the straight line in pose coordinates, retimed with the jerk limits."""
    d = ends[1] - ends[0]

    def path(s):
        s = np.asarray(s, dtype=float)
        g = ends[0] + s[..., None] * d
        zero = np.zeros_like(g)
        return g, np.broadcast_to(d, g.shape).copy(), zero, zero

    r = retime(mech, path, q_dot_max=v_max, q_ddot_max=a_max, jerk=j_max, dt=dt, geometry=geometry,
               backend=backend, gridpoints=gridpoints)
    m = mech.motion(r.g, r.g_dot, r.g_ddot, geometry=geometry, backend=backend)
    return MoveResult("line", r.t, r.duration, m.q, m.q_a_dot, m.q_a_ddot, r.g, np.ones(len(r.t), bool), (), r)
