"""A controlled motion: the plant integrated by RK4 under a sampled controller.

The controller runs at ``control_rate`` (1 kHz by default): at each tick t_k it
reads the measured actuator positions and rates (with Gaussian noise of the
given standard deviations), returns actuator forces, which are saturated at the
actuators' force limits and at their motors' torque limits (the rotor's
inertia torque included: :func:`parakin.control.plant.saturate`) and held
constant (zero-order hold) over the ``integration_rate / control_rate`` RK4 steps to the next tick
(:func:`parakin.control.plant.rk4_step`).  The plant's inertia may differ from the
controller's model (``mismatch``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from parakin import budget, progress
from parakin.control import c_core
from parakin.control import plant as drive
from parakin.control.computed_torque import ComputedTorque, check_sampling, scaled_inertia
from parakin.control.plant import rk4_step
from parakin.core.validity import DEFAULT_SINGULARITY_TOL
from parakin.errors import SimulationError
from parakin.runtime.evaluators import DEFAULT_BACKEND, resolve_backend

__all__ = ["Simulation", "simulate", "reference_samples"]

_BYTES_PER_TICK = 8 * 80  # the recorded arrays (about 80 doubles a tick) and the reference


class Simulation(NamedTuple):
    """A simulated controlled motion, sampled at the controller's ticks (n = duration x rate + 1).

    Attributes
    ----------
    t : ndarray, shape (n,)
        Ticks [s].
    q, q_dot, q_ddot : ndarray, shape (n, f)
        The plant's actuator positions, rates and accelerations (under the applied forces)
        [m or rad; per s, s^2].
    g, g_dot : ndarray, shape (n, n_g)
        Its pose and pose rates (continuous with the start).
    q_ref, q_dot_ref : ndarray, shape (n, f)
        The reference.
    g_ref : ndarray, shape (n, n_g)
        The reference pose.
    command : ndarray, shape (n, f)
        The controller's forces [N or N m].
    force : ndarray, shape (n, f)
        The forces applied from t_k to t_k+1 (the command saturated).
    saturated : ndarray of bool, shape (n, f)
        Where the command exceeded the actuator's force limit, or needed more than its motor's
        torque limit (then ``force`` is what the motor gives at its limit).
    tool, tool_ref : ndarray, shape (n, 3)
        The tool point (platform point ``tool_point``) on base axes [m], actual and reference.
    """

    t: np.ndarray
    q: np.ndarray
    q_dot: np.ndarray
    q_ddot: np.ndarray
    g: np.ndarray
    g_dot: np.ndarray
    q_ref: np.ndarray
    q_dot_ref: np.ndarray
    g_ref: np.ndarray
    command: np.ndarray
    force: np.ndarray
    saturated: np.ndarray
    tool: np.ndarray
    tool_ref: np.ndarray


def _rate(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"simulate: {name} must be a positive number [Hz], got {value!r}")
    return float(value)


def _options(duration: Any, control_rate: Any, integration_rate: Any, noise: Any, loop: Any) -> tuple:
    """The checked rates, RK4 steps per tick, tick count and noise of :func:`simulate` (and its loop)."""
    if loop not in ("c", "python"):
        raise ValueError(f"simulate: loop must be 'c' or 'python', got {loop!r}")
    cr, ir = _rate("control_rate", control_rate), _rate("integration_rate", integration_rate)
    sub = round(ir / cr)
    if sub < 1 or abs(sub * cr - ir) > 1e-9 * ir:
        raise ValueError(f"simulate: integration_rate / control_rate must be an integer, got {ir:g} / {cr:g}")
    if isinstance(duration, bool) or not isinstance(duration, (int, float)) or not (0 < duration < math.inf):
        raise ValueError(f"simulate: duration must be a positive number [s], got {duration!r}")
    n = int(math.floor(duration * cr + 1e-9)) + 1
    budget.check(n * _BYTES_PER_TICK, f"simulate over {duration:g} s at {cr:g} Hz ({n} ticks)",
                 "shorten the duration or lower the control rate")
    try:
        sig_q, sig_qd = (np.asarray(x, dtype=float) for x in noise)
    except (TypeError, ValueError):
        sig_q = sig_qd = np.array(math.nan)
    if not ((sig_q >= 0).all() and (sig_qd >= 0).all() and np.isfinite(sig_q).all() and np.isfinite(sig_qd).all()):
        raise ValueError(f"simulate: noise must be two standard deviations >= 0 (each one or one per actuator), "
                         f"got {noise!r}")
    return cr, ir, sub, n, (sig_q, sig_qd)


def reference_samples(reference: Any, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The reference pose and its rates at the times ``t`` (n,).

    Parameters
    ----------
    reference : MotionLaw, Path, Trajectory or callable
        A motion law (its ``sample(t)``), a closed-form path (its ``evaluate(t)``), samples
        (a :class:`~parakin.analysis.trajectory.Trajectory`, interpolated linearly, each
        coordinate and its rates) or ``t -> (g, g_dot, g_ddot)`` of arrays (n, n_g).

    Returns
    -------
    (g, g_dot, g_ddot) : ndarrays, shape (n, n_g)

    Raises
    ------
    ValueError
        Samples that do not cover ``t``.
    """
    if hasattr(reference, "psi_dot_max"):  # a MotionLaw
        tr = reference.sample(t)
        return tr.g, tr.g_dot, tr.g_ddot
    if hasattr(reference, "evaluate") and hasattr(reference, "duration"):  # a closed-form Path
        return reference.evaluate(t)
    if hasattr(reference, "g_ddot") and hasattr(reference, "t"):  # samples
        ts = np.asarray(reference.t)
        if t[0] < ts[0] - 1e-12 or t[-1] > ts[-1] + 1e-12:
            raise ValueError(f"simulate: the trajectory covers [{ts[0]:g}, {ts[-1]:g}] s, not the simulated "
                             f"[{t[0]:g}, {t[-1]:g}] s; shorten --duration")
        return tuple(np.column_stack([np.interp(t, ts, col) for col in np.asarray(a).T])
                     for a in (reference.g, reference.g_dot, reference.g_ddot))
    return reference(t)


def _tool(mech: Any, g: np.ndarray, point: np.ndarray, geometry: Any) -> np.ndarray:
    r, R = mech.pose(g, geometry=geometry)
    return r + np.einsum("nij,j->ni", R, point)


def _limit(mech: Any, force_limit: Any) -> np.ndarray:
    lim = np.full(mech.f, np.inf) if force_limit is None else np.broadcast_to(
        np.asarray(force_limit, dtype=float), (mech.f,)).copy()
    if np.isnan(lim).any() or (lim <= 0).any():
        raise ValueError(f"simulate: force_limit must be positive [N or N m] per actuator, got {lim.tolist()}")
    return lim


def simulate(mech: Any, reference: Any, duration: float, *, controller: Callable | None = None,
             bandwidth: float = 10.0, damping: float = 1.0, control_rate: float = 1000.0,
             integration_rate: float = 10000.0, inertia: Any = None, mismatch: Any = None, gravity: Any = None,
             force_limit: Any = None, motor_limit: Any = None, noise: tuple[Any, Any] = (0.0, 0.0), seed: int = 0,
             tool_point: Any = (0.0, 0.0, 0.0), geometry: Any = None, backend: str = DEFAULT_BACKEND, loop: str = "c",
             show_progress: bool | None = None) -> Simulation:
    """Simulate the mechanism tracking ``reference`` under a controller.

    Parameters
    ----------
    mech : Mechanism
        A mechanism with bodies (f == n_g).
    reference : MotionLaw, Path, Trajectory or callable
        The reference motion (:func:`reference_samples`); the plant starts on it at t = 0.
    duration : float
        Simulated time [s].
    controller : callable, optional
        ``controller(t, q, q_dot) -> force`` (f,) [N or N m] from the measured state; default
        :class:`~parakin.control.computed_torque.ComputedTorque` with ``bandwidth``, ``damping``.
    bandwidth, damping : float
        The built-in controller's error dynamics [Hz] and damping ratio.
    control_rate, integration_rate : float
        The controller's sampling rate and the RK4 rate [Hz]; their ratio an integer.
    inertia : optional
        The plant's inertia (default the description's); the built-in controller's model is
        it scaled by ``mismatch`` (float or {body: factor}; default exact).
    gravity : array_like, shape (3,), optional
        For plant and model [m/s^2].
    force_limit : float or array_like (f,), optional
        Saturation of each actuator's force [N or N m] (default none).
    motor_limit : (Transmission or f of them, float or array_like (f,)), optional
        Saturation of each motor's torque [N m], the rotor's inertia torque included
        (:func:`parakin.control.plant.saturate`; default none); in the C loop as well.
    noise, seed : (float or array_like (f,), float or array_like (f,)), int
        Standard deviations of the measured q and q_dot [m or rad; per s]; their random seed.
    tool_point : array_like, shape (3,)
        The tool point on platform axes [m] (``tool``).
    geometry, backend
        As the methods ('c' default: the bound C kernels).
    loop : {'c', 'python'}
        The built-in controller's loop on backend 'c': one C call (:mod:`parakin.control.c_core`),
        or Python over the bound kernels (the reference, and where the C loop stops: its error).
    show_progress : bool or None
        A progress bar (None: on a terminal, for runs over a second).

    Returns
    -------
    Simulation

    Raises
    ------
    ValueError
        Bad options (a bandwidth past :func:`~parakin.control.computed_torque.max_bandwidth`);
        :class:`~parakin.errors.SimulationError` where the motion leaves the equations' domain.
    """
    cr, ir, sub, n, sigmas = _options(duration, control_rate, integration_rate, noise, loop)
    t = np.arange(n) / cr
    g_r, gd_r, gdd_r = reference_samples(reference, t)
    backend = resolve_backend(backend, "simulate")
    kw = dict(geometry=geometry, backend=backend)
    q_r, qd_r = mech.inverse_kinematics(g_r, **kw), mech.inverse_velocity(g_r, gd_r, **kw)
    qdd_r = mech.inverse_acceleration(g_r, gd_r, gdd_r, **kw)
    lim, motor = _limit(mech, force_limit), drive.motor_limit(motor_limit, mech.f)
    builtin, model = controller is None, inertia
    if controller is None:
        check_sampling(bandwidth, damping, cr)
        model = inertia if mismatch is None else scaled_inertia(mech, mismatch, inertia, geometry)
        controller = _computed_torque(mech, (q_r, qd_r, qdd_r), cr, bandwidth, damping, model, gravity, g_r[0], kw)
    noise_arrays = _noise(sigmas, seed, n, mech.f)
    ref = (q_r, qd_r, qdd_r)
    rec = _c_loop(mech, inertia, model, gravity, geometry, controller, ir, sub, ref, noise_arrays, (lim, motor),
                  g_r[0]) if builtin and backend == "c" and loop == "c" else None
    if rec is None:  # (also where the C loop stops: the Python loop raises the error with its message)
        plant = mech.bind("forward_dynamics", inertia=inertia, gravity=gravity, g0=g_r[0], **kw)
        rec = _run(mech, plant, controller, t, q_r[0].copy(), qd_r[0].copy(), (lim, motor), sub, 1.0 / ir,
                   noise_arrays, show_progress)
    point = np.asarray(tool_point, dtype=float)
    return Simulation(t, rec["q"], rec["q_dot"], rec["q_ddot"], rec["g"], rec["g_dot"], q_r, qd_r, g_r, rec["command"],
                      rec["force"], rec["saturated"], _tool(mech, rec["g"], point, geometry),
                      _tool(mech, g_r, point, geometry))


def _c_loop(mech, inertia, model, gravity, geometry, controller, rate, sub, ref, noise, limits, g0) -> dict | None:
    """The built-in controller's loop in one C call (:func:`parakin.control.c_core.run`), or None.
    ``limits``: the force limits (f,) and the MotorLimit or None."""
    return c_core.run(mech, mech.geometry_values("simulate", geometry), mech.inertial_parameters(inertia, geometry=geometry),
                      mech.inertial_parameters(model, geometry=geometry), _dyn_gravity(mech, gravity),
                      mech.limit_vector("simulate", None), (controller.K_p, controller.K_d), 1.0 / rate, sub,
                      DEFAULT_SINGULARITY_TOL, ref, noise, limits[0], g0, limits[1])


def _computed_torque(mech, ref, rate, bandwidth, damping, model, gravity, g0, kw) -> ComputedTorque:
    """The built-in controller on the reference sampled at the ticks (``ref``: q_r, q_r_dot, q_r_ddot)."""
    n = len(ref[0])

    def at(tk: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        k = min(max(int(round(tk * rate)), 0), n - 1)
        return ref[0][k], ref[1][k], ref[2][k]

    return ComputedTorque(mech, at, bandwidth=bandwidth, damping=damping, inertia=model, gravity=gravity, g0=g0, **kw)


def _noise(sigmas: tuple, seed: int, n: int, f: int) -> tuple[np.ndarray, np.ndarray]:
    """The measurement noise of every tick, (n, f) for q and for q_dot (zeros where no noise)."""
    rng = np.random.default_rng(seed)
    return tuple(np.broadcast_to(s, (f,)) * rng.standard_normal((n, f)) if np.any(s) else np.zeros((n, f))
                 for s in sigmas)


def _dyn_gravity(mech: Any, gravity: Any) -> np.ndarray:
    return np.array(mech.spec.gravity if gravity is None else gravity, dtype=float)


def _run(mech, plant, controller, t, q, qd, limits, sub, dt, noise, show_progress) -> dict:
    """The loop: measure, control, saturate, hold over ``sub`` RK4 steps; records at the ticks.
    ``limits``: the force limits (f,) and the MotorLimit or None."""
    n, f = len(t), mech.f
    lim, motor = limits
    rec = {k: np.zeros((n, f)) for k in ("q", "q_dot", "q_ddot", "g", "g_dot", "command", "force")}
    rec["saturated"] = np.zeros((n, f), dtype=bool)
    bar = progress.bar(n, "simulate", "ticks", show=show_progress)
    try:
        for k in range(n):
            tk = float(t[k])
            try:
                g = plant.pose(q).copy()
                g_dot = plant.pose_rates(g, qd)
                q_m, qd_m = q + noise[0][k], qd + noise[1][k]
                u = np.asarray(controller(tk, q_m, qd_m), dtype=float)
                if u.shape != (f,) or not np.isfinite(u).all():
                    raise SimulationError(f"simulate: the controller must return {f} finite forces, got {u!r}")
                applied, sat = np.clip(u, -lim, lim), np.abs(u) > lim
                a1 = plant.accelerations(q, qd, applied)[0]
                if motor is not None:
                    applied, a1, by_motor = drive.saturate(
                        lambda F, q=q, qd=qd: plant.accelerations(q, qd, F)[0], qd, applied, a1, motor)
                    sat = sat | by_motor
                rec["q"][k], rec["q_dot"][k], rec["g"][k], rec["g_dot"][k] = q, qd, g, g_dot
                rec["command"][k], rec["force"][k], rec["saturated"][k], rec["q_ddot"][k] = u, applied, sat, a1
                if k < n - 1:
                    for _ in range(sub):
                        q, qd = rk4_step(plant, q, qd, applied, dt, a1)
                        a1 = None
            except SimulationError:
                raise
            except np.linalg.LinAlgError:
                raise SimulationError(f"simulate: at t = {tk:.6g} s J_q = dq/dg or the mass matrix is singular (a "
                                      "singular pose, or a singular chart of the pose coordinates such as the "
                                      "3-PRS's theta = 0); keep the motion away from it") from None
            except ValueError as e:
                raise SimulationError(f"simulate: at t = {tk:.6g} s the motion left the equations' domain: {e}") from None
            bar.update(1)
    finally:
        bar.close()
    return rec
