"""Jerk-limited point-to-point moves (issue 26): Ruckig's actuator-space move against the closed form of
the one-axis jerk-limited move, its poses through the AD oracle's closed-form IK, the warnings, and the
straight line in pose coordinates (never faster than the actuator-space optimum)."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("ruckig")
pytest.importorskip("toppra")
from _support import casadi_batch, prs3_ik_casadi  # noqa: E402

from parakin.analysis.retime.move import move  # noqa: E402
from parakin.mechanism import get  # noqa: E402

PRS3 = get("prs3")
GEO = (0.25, 0.3125, 0.54)
G0, G1 = np.array([0.0, 0.2, 0.60]), np.array([1.0, 0.5, 0.66])
V, A, J = np.array([0.2, 0.25, 0.3]), np.array([1.5, 2.0, 1.0]), np.array([20.0, 10.0, 30.0])


def one_axis_time(D, v, a, j):
    """Duration of the time-optimal jerk-limited rest-to-rest move over |D| (the four cases: velocity
    and acceleration reached or not), written from the kinematics of the 7-phase profile."""
    D = abs(D)
    if v * j >= a * a and D >= v * (v / a + a / j):
        return D / v + v / a + a / j                      # cruise, the acceleration limit reached
    if v * j < a * a and D >= 2 * v * math.sqrt(v / j):
        return D / v + 2 * math.sqrt(v / j)               # cruise, the acceleration peak sqrt(v j) < a
    if D >= 2 * a**3 / j**2:                              # no cruise, the acceleration limit reached:
        vp = a * (-a / j + math.sqrt(a * a / j**2 + 4 * D / a)) / 2  # D = vp^2 / a + vp a / j
        return 2 * (vp / a + a / j)
    return (32 * D / j) ** (1 / 3)                        # jerk phases only: D = j T^3 / 32


def test_actuator_move_is_time_optimal_and_its_poses_invert():
    r = move(PRS3, G0, G1, q_dot_max=V, q_ddot_max=A, jerk=J)
    q_oracle = prs3_ik_casadi()[0]
    q0, q1 = (casadi_batch(q_oracle, g[None], GEO)[0] for g in (G0, G1))
    # from rest to rest every duration past each axis' own optimum is feasible, so Ruckig's
    # time-synchronized duration is the largest of the one-axis optima (to its 1e-12 round-off)
    assert r.duration == pytest.approx(max(one_axis_time(q1[i] - q0[i], V[i], A[i], J[i]) for i in range(3)),
                                       rel=1e-9)
    np.testing.assert_allclose(r.q[[0, -1]], [q0, q1], atol=1e-12)
    np.testing.assert_allclose(r.q_dot[[0, -1]], 0.0, atol=1e-12)
    assert np.all(np.abs(r.q_dot) <= V * (1 + 1e-12)) and np.all(np.abs(r.q_ddot) <= A * (1 + 1e-12))
    # the jerk, by differences of the accelerations over dt: within the limit (a difference of a
    # piecewise-linear acceleration is at most its steepest slope)
    assert np.all(np.abs(np.diff(r.q_ddot, axis=0)) / np.diff(r.t)[:, None] <= J * (1 + 1e-9))
    # the poses from the forward kinematics: the oracle's closed-form IK gives back q (Newton's 1e-10)
    assert r.valid.all() and r.warnings == ()
    np.testing.assert_allclose(casadi_batch(q_oracle, r.g, GEO), r.q, atol=1e-9)


def test_a_move_outside_the_workspace_is_warned_about(monkeypatch):
    """The warning's plumbing (no pair of Sprint Z3 poses found whose actuator-space line leaves the
    workspace in 300 random draws): one sample of the forward kinematics made invalid."""
    real = PRS3.forward_kinematics

    def fk(q, **kw):
        out = real(q, **kw)
        valid = out.valid.copy()
        valid[len(valid) // 2] = False
        return type(out)(out.value, valid)

    monkeypatch.setattr(PRS3, "forward_kinematics", fk)
    with pytest.warns(UserWarning, match=r"move: the actuator-space move leaves the workspace \(no pose for 1 of"):
        r = move(PRS3, G0, G1, q_dot_max=V, q_ddot_max=A, jerk=J)
    assert not r.valid.all() and "mode='line'" in r.warnings[0]


def test_line_move_stays_on_the_line_and_is_never_faster():
    act = move(PRS3, G0, G1, q_dot_max=V, q_ddot_max=A, jerk=J)
    line = move(PRS3, G0, G1, q_dot_max=V, q_ddot_max=A, jerk=J, mode="line", gridpoints=200)
    lam = (line.g - G0) @ (G1 - G0) / np.dot(G1 - G0, G1 - G0)
    np.testing.assert_allclose(line.g, G0 + lam[:, None] * (G1 - G0), atol=1e-12)
    # the actuator-space optimum has no path to follow: the line can only be slower (the line's
    # limits hold at its grid points, so its time is within the grid's accuracy, 1e-3, of feasible)
    assert line.duration >= act.duration * (1 - 1e-3)
    assert line.retimed.ipopt["status"] == "Solve_Succeeded"


@pytest.mark.parametrize("kw,match", [
    ({"mode": "joint"}, r"mode must be 'actuators' or 'line'"),
    ({"g_end": [1.0, 0.5]}, r"g_start and g_end must be 3 finite coordinates"),
    ({"g_end": G0}, r"nothing to move"),
    ({"jerk": 0.0}, r"jerk must be positive"),
    ({"dt": -1.0}, r"dt must be a positive number"),
])
def test_bad_move_options(kw, match):
    args = {"g_end": G1, **kw}
    with pytest.raises(ValueError, match=match):
        move(PRS3, G0, args.pop("g_end"), **{"q_dot_max": V, "q_ddot_max": A, "jerk": J, **args})


@pytest.mark.parametrize("theta", [0.6, -0.6])
def test_actuator_move_across_psi_pi_is_continuous_with_its_start(theta):
    """psi from 2.9 to 3.4 rad crosses pi: the forward kinematics' canonical chart ((-pi, pi], theta >= 0)
    would jump by 2 pi (theta < 0: the flipped chart (psi + pi, -theta) too); the move's poses stay in the
    chart of g_start.  Every step is bounded by the actuators' rates: |dpsi| <= 0.01 rad at dt = 1 ms here
    (about 3.7e-3 measured), against 2 pi for a jump; the ends are the poses asked for (Newton's 1e-10)."""
    g0, g1 = np.array([2.9, theta, 0.645]), np.array([3.4, theta, 0.645])
    r = move(PRS3, g0, g1, q_dot_max=0.5, q_ddot_max=5.0, jerk=100.0)
    assert r.valid.all() and len(r.t) > 100
    assert np.abs(np.diff(r.g, axis=0)).max() < 0.01
    np.testing.assert_allclose(r.g[[0, -1]], [g0, g1], atol=1e-9)
    q_oracle = prs3_ik_casadi()[0]  # still the poses of the actuator samples (the oracle's IK)
    np.testing.assert_allclose(casadi_batch(q_oracle, r.g, GEO), r.q, atol=1e-9)
