"""Time-optimal retiming (issue 16): limits replayed through CasADi AD of the closed-form IK,
time-optimality, an independent toppra solution in actuator space, force plumbing, bad input, CLI."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

toppra = pytest.importorskip("toppra")
import toppra.algorithm as talgo  # noqa: E402
import toppra.constraint as tcon  # noqa: E402
from _support import casadi_batch, leg_ik_casadi, prs3_ik_casadi  # noqa: E402
from test_bad_input import actuation_singular_pose  # noqa: E402

from parakin import JointLimitError, SingularConfigurationError, UnreachablePoseError  # noqa: E402
from parakin.analysis.retime import (  # noqa: E402
    ACTIVE_TOL,
    force_coefficients,
    path_from_samples,
    retime,
    sprint_z3_path,
)
from parakin.analysis.trajectory import SPRINT_Z3_MOTION  # noqa: E402
from parakin.cli import app as cli  # noqa: E402
from parakin.cli._common import CSV_COLUMNS  # noqa: E402
from parakin.mechanism import get  # noqa: E402

V_PAPER, A_PAPER = 0.236594, 1.62644     # the paper's timing's actuator peaks (docs/retiming.md, simulate)
GEO = (0.25, 0.3125, 0.54)
PRS3 = get("prs3")


@pytest.fixture(scope="module")
def ad():
    return prs3_ik_casadi()


@pytest.fixture(scope="module")
def z3():
    return retime(PRS3, sprint_z3_path(), q_dot_max=V_PAPER, q_ddot_max=A_PAPER)


def wavy_path(s):
    """A path that moves all three coordinates (theta in 0.35..0.65 rad, z in 0.59..0.65 m), exact derivatives."""
    w = 2 * np.pi
    g = np.stack([w * s, 0.5 + 0.15 * np.sin(w * s), 0.62 + 0.03 * np.cos(2 * w * s)], -1)
    d1 = np.stack([np.full_like(s, w), 0.15 * w * np.cos(w * s), -0.06 * w * np.sin(2 * w * s)], -1)
    d2 = np.stack([0 * s, -0.15 * w * w * np.sin(w * s), -0.12 * w * w * np.cos(2 * w * s)], -1)
    return g, d1, d2


WAVY_LIMITS = dict(q_dot_max=[0.2, 0.25, 0.3], q_ddot_max=[1.5, 2.0, 2.5])


def replay(ad, path, s, s_dot, s_ddot, geo=GEO):
    """Actuator rates and accelerations of the motion s(t) by AD of the closed-form IK (no J, no H)."""
    q_dot_f, q_ddot_f = ad[1], ad[2]
    g, g1, g2 = path(s)
    gd = g1 * s_dot[:, None]
    gdd = g1 * s_ddot[:, None] + g2 * (s_dot**2)[:, None]
    return casadi_batch(q_dot_f, g, gd, geo), casadi_batch(q_ddot_f, g, gd, gdd, geo)


def grid_replay(ad, path, r, geo=GEO):
    """At every grid point: rate, and the accelerations leaving (u_i) and arriving (u_{i-1})."""
    u_out = np.append(r.s_ddot, r.s_ddot[-1])
    u_in = np.insert(r.s_ddot, 0, r.s_ddot[0])
    qd, qdd_out = replay(ad, path, r.s, r.s_dot, u_out, geo)
    _, qdd_in = replay(ad, path, r.s, r.s_dot, u_in, geo)
    return qd, qdd_out, qdd_in


@pytest.mark.parametrize("case", ["sprint_z3", "wavy"])
def test_limits_hold_at_grid_points_and_between(ad, z3, case):
    if case == "sprint_z3":
        path, r, v, a = sprint_z3_path(), z3, np.full(3, V_PAPER), np.full(3, A_PAPER)
    else:
        path, v, a = wavy_path, np.array(WAVY_LIMITS["q_dot_max"]), np.array(WAVY_LIMITS["q_ddot_max"])
        r = retime(PRS3, path, **WAVY_LIMITS)
    qd, qdd_out, qdd_in = grid_replay(ad, path, r)
    # at the grid points the limits are the constraints toppra solved for: within 1e-6 relative
    # (its LP solutions are exact to ~1e-12; its forward pass lowers x by 1e-8 absolute)
    assert np.all(np.abs(qd) <= v * (1 + 1e-6))
    assert np.all(np.abs(qdd_out) <= a * (1 + 1e-6))
    assert np.all(np.abs(qdd_in) <= a * (1 + 1e-6))
    # 10x denser resampling: s_ddot constant on each interval, s_dot^2 linear in s
    N = len(r.s) - 1
    k = np.arange(10) / 10
    s = (r.s[:-1, None] + k * np.diff(r.s)[:, None]).ravel()
    i = np.repeat(np.arange(N), 10)
    u = r.s_ddot[i]
    x = r.s_dot[i] ** 2 + 2 * u * (s - r.s[i])
    qd_d, qdd_d = replay(ad, path, s, np.sqrt(np.maximum(x, 0)), u)
    # Discretization bound: both ends of an interval satisfy the limit, so a point at
    # most ds/2 from one of them exceeds it by at most L ds/2, L the largest slope
    # |d/ds| of the constrained quantity on the interval (measured on the dense samples).
    ds = 1 / N
    for dense, lim in ((np.abs(qd_d), v), (np.abs(qdd_d), a)):
        slope = np.abs(np.diff(dense, axis=0)).max(axis=0) / (ds / 10)
        over = (dense / lim).max(axis=0) - 1
        assert np.all(over <= 1e-6 + slope * ds / 2 / lim)
    # and the bound is small: rates within 1e-3, accelerations within 5 % of the limits at N = 1000
    assert (np.abs(qd_d) / v).max() < 1 + 1e-3
    assert (np.abs(qdd_d) / a).max() < 1.05


@pytest.mark.parametrize("case", ["sprint_z3", "wavy"])
def test_time_optimal_a_limit_is_active_at_every_grid_point(ad, z3, case):
    if case == "sprint_z3":
        path, r, v, a = sprint_z3_path(), z3, np.full(3, V_PAPER), np.full(3, A_PAPER)
    else:
        path, v, a = wavy_path, np.array(WAVY_LIMITS["q_dot_max"]), np.array(WAVY_LIMITS["q_ddot_max"])
        r = retime(PRS3, path, **WAVY_LIMITS)
    qd, qdd_out, qdd_in = grid_replay(ad, path, r)
    fraction = np.max(np.hstack([np.abs(qd) / v, np.abs(qdd_out) / a, np.abs(qdd_in) / a]), axis=1)
    active = fraction >= 1 - 1e-6
    # Exceptions forced by the boundary conditions: s = 0 and s = 1 (at rest; the first
    # interval's acceleration is limited at its end s_1, which counts for grid point 1)
    # and a point from which the motion must join the deceleration to stop at s = 1:
    # there the next state is on the controllable limit (TOPP-RA's backward sets).
    on_braking_curve = np.append(np.abs(r.s_dot[1:] - r.s_dot_controllable[1:])
                                 <= 1e-6 * r.s_dot_controllable[1:], False)
    exempt = np.zeros(len(r.s), bool)
    exempt[[0, -1]] = True
    exempt |= on_braking_curve & ~active
    assert np.all(active | exempt)
    assert exempt.sum() <= 4
    # the result's own labels (from the generated J, H) agree with the AD replay
    labelled = r.active != ""
    assert np.all(fraction[labelled] >= 1 - 2 * ACTIVE_TOL)
    assert np.all(labelled[fraction >= 1 - ACTIVE_TOL / 2])
    # and the solution never exceeds the maximum-velocity curve
    assert np.all(r.s_dot <= r.s_dot_max * (1 + 1e-9))


def test_duration_agrees_with_stock_toppra_on_an_actuator_space_spline(z3):
    """Independent: q(s) samples (closed-form IK, numpy backend), toppra's own cubic spline
    and stock JointVelocity/JointAccelerationConstraint."""
    import casadi  # noqa: F401  (the AD oracle below)

    s = z3.s
    path = sprint_z3_path()
    q = PRS3.inverse_kinematics(path(s)[0], backend="numpy")
    spline = toppra.SplineInterpolator(s, q)
    inst = talgo.TOPPRA([tcon.JointVelocityConstraint(np.full(3, V_PAPER)),
                         tcon.JointAccelerationConstraint(np.full(3, A_PAPER))], spline, gridpoints=s,
                        solver_wrapper="seidel")
    duration = inst.compute_trajectory(0, 0).duration
    # the spline's approximation error: q' and q'' against AD of the closed form, relative to their size
    q_dot_f, q_ddot_f = prs3_ik_casadi()[1:]
    sm = np.linspace(0, 1, 10 * len(s) + 1)
    g, g1, g2 = path(sm)
    q1 = casadi_batch(q_dot_f, g, g1, GEO)
    q2 = casadi_batch(q_ddot_f, g, g1, g2, GEO)
    e1 = np.abs(spline(sm, 1) - q1).max() / np.abs(q1).max()
    e2 = np.abs(spline(sm, 2) - q2).max() / np.abs(q2).max()
    assert e2 < 2e-4  # O(h^2) for q'' of a cubic spline, h = 1e-3
    # the velocity and acceleration bounds on s_dot scale like 1/|q'| and 1/sqrt|q''|, so the
    # duration moves by at most max(e1, e2/2) relative; + 1e-6 for toppra's forward-pass margin
    # (x lowered by 1e-8 absolute, ~2e-7 relative on this unscaled path)
    assert abs(duration / z3.duration - 1) <= max(e1, e2 / 2) + 1e-6


def test_rate_limited_duration_is_the_integral_of_the_rate_bound(ad, monkeypatch):
    """With accelerations practically unlimited, the optimum rides the rate limit:
    T = int_0^1 max_i |q_i'(s)| / q_dot_max ds (q' by AD, trapezoidal rule on 2e5 intervals,
    error ~1e-10 with the kinks), plus the grid's start and stop: the first and last
    intervals are crossed at half their end speed, Delta/s_dot_1 extra each."""
    s = np.linspace(0, 1, 200_001)
    g, g1, _ = sprint_z3_path()(s)
    T = np.trapezoid(np.abs(casadi_batch(ad[1], g, g1, GEO)).max(axis=1) / V_PAPER, s)
    r = retime(PRS3, sprint_z3_path(), q_dot_max=V_PAPER, q_ddot_max=1e5)
    delta = 1 / (len(r.s) - 1)
    ends = delta / r.s_dot[1] + delta / r.s_dot[-2]
    # remainder: the grid's 2 delta / (s_dot_i + s_dot_i+1) against int ds / s_dot, O(delta^2),
    # and the 6 kinks of the rate bound between grid points (measured 1.5e-6 relative)
    assert r.duration == pytest.approx(T + ends, rel=1e-5)
    # a finer grid: s_ddot of the first interval exceeds toppra's internal bound with the
    # first scaling, so retime solves again with the safe one (see retime), and converges
    solves = []

    class Counting(talgo.TOPPRA):
        def __init__(self, *args, **kwargs):
            solves.append(1)
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(talgo, "TOPPRA", Counting)
    r16 = retime(PRS3, sprint_z3_path(), q_dot_max=V_PAPER, q_ddot_max=1e5, gridpoints=8_000)
    assert len(solves) == 2
    delta = 1 / (len(r16.s) - 1)
    assert r16.duration == pytest.approx(T + delta / r16.s_dot[1] + delta / r16.s_dot[-2], rel=2e-7)


def test_sprint_z3_cycle_time_beats_the_papers_timing(z3):
    # the paper's timing is feasible for its own peaks, so the optimum cannot be slower
    assert z3.duration < SPRINT_Z3_MOTION.t3
    assert z3.duration == pytest.approx(4.222033, abs=5e-6)  # the figure quoted in docs/retiming.md
    readme = (Path(__file__).resolve().parents[1] / "docs" / "retiming.md").read_text()
    assert f"{z3.duration:.4f} s" in readme


def test_sampled_trajectory_is_consistent_and_rests_at_the_ends(z3):
    r = z3
    assert r.t[0] == 0 and r.t[-1] == pytest.approx(r.duration, abs=1e-12)
    assert np.all(np.diff(r.t) > 0) and np.diff(r.t)[:-1] == pytest.approx(1e-3)
    np.testing.assert_allclose(r.g[0], [0, math.radians(40), 0.645], atol=1e-15)
    np.testing.assert_allclose(r.g[-1], [2 * math.pi, math.radians(40), 0.645], atol=1e-12)
    assert np.abs(r.g_dot[[0, -1]]).max() < 1e-12
    # central differences in time of the sampled g against the sampled g_dot, g_ddot. g is C1
    # with |g_ddot| <= M (s_ddot jumps at grid points), so the central difference errs by at
    # most M dt / 2 everywhere and by O(dt^2) where g is smooth (most samples)
    t, g = r.t[:-1], r.g[:-1, 0]
    fd1 = (g[2:] - g[:-2]) / (t[2:] - t[:-2])
    err = np.abs(fd1 - r.g_dot[1:-2, 0])
    assert err.max() <= 0.5 * 1e-3 * np.abs(r.g_ddot[:, 0]).max()
    assert np.median(err) < 1e-6 * np.abs(r.g_dot[:, 0]).max()
    fd2 = (g[2:] - 2 * g[1:-1] + g[:-2]) / 1e-6
    assert np.median(np.abs(fd2 - r.g_ddot[1:-2, 0])) < 1e-3 * np.abs(r.g_ddot[:, 0]).max()


def test_force_coefficients_reproduce_a_nonlinear_dynamics():
    """force = M(g) g_ddot + g_dot^T Gam(g) g_dot + G(g): a u + b x + c equals it along the path."""
    rng = np.random.default_rng(3)
    A0, A1, Gam, G0 = rng.normal(size=(3, 3)), rng.normal(size=(3, 3)), rng.normal(size=(3, 3, 3)), rng.normal(size=3)

    def force(g, gd, gdd):
        M = A0 + np.sin(g[:, :1, None]) * A1                      # (n, 3, 3)
        quad = np.einsum("ni,kij,nj->nk", gd, Gam, gd) * np.cos(g[:, 1:2])
        return np.einsum("nkj,nj->nk", M, gdd) + quad + G0 * (1 + g[:, 2:3])

    g, g1, g2 = wavy_path(np.linspace(0, 1, 50))
    a, b, c = force_coefficients(force, g, g1, g2)
    sd, u = rng.uniform(0.1, 2, 50), rng.uniform(-3, 3, 50)
    direct = force(g, g1 * sd[:, None], g1 * u[:, None] + g2 * (sd**2)[:, None])
    np.testing.assert_allclose(a * u[:, None] + b * (sd**2)[:, None] + c, direct, rtol=1e-12, atol=1e-12)


def toy_force(ad, m, g0):
    """force_i = m q_ddot_i + m g0, with q_ddot from AD of the closed-form IK (independent of parakin)."""
    q_ddot_f = ad[2]

    def force(g, gd, gdd):
        return m * casadi_batch(q_ddot_f, g, gd, gdd, GEO) + m * g0

    return force


def test_force_limit_equivalent_to_acceleration_limit(ad, z3):
    m = 12.5  # kg; force = m q_ddot: |force| <= m a_max is |q_ddot| <= a_max
    r = retime(PRS3, sprint_z3_path(), q_dot_max=V_PAPER, q_ddot_max=100 * A_PAPER, force_max=m * A_PAPER,
               force=toy_force(ad, m, 0.0))
    # the same constraints from two evaluations (AD vs generated J, H): 1e-9 covers toppra's
    # LP round-off on coefficients that agree to ~1e-15
    assert r.duration == pytest.approx(z3.duration, rel=1e-9)
    assert r.force_ratio.max() <= 1 + 1e-6 and r.q_ddot_ratio.max() < 0.011
    assert {a for a in r.active if a.endswith("_ddot")} == set()
    assert {a for a in r.active if a.startswith("f")} == {"f1", "f2"}


def test_force_limit_with_weight_matches_asymmetric_acceleration_limits(ad, z3):
    """force = m (q_ddot + g0): |force| <= F is q_ddot in [-F/m - g0, F/m - g0] (slides carrying weight)."""
    m, g0, F = 12.5, 9.81, 12.5 * (A_PAPER + 9.81)
    r = retime(PRS3, sprint_z3_path(), q_dot_max=V_PAPER, q_ddot_max=100 * A_PAPER, force_max=F,
               force=toy_force(ad, m, g0))
    q = PRS3.inverse_kinematics(sprint_z3_path()(z3.s)[0], backend="numpy")
    spline = toppra.SplineInterpolator(z3.s, q)
    alim = np.tile([-F / m - g0, F / m - g0], (3, 1))
    inst = talgo.TOPPRA([tcon.JointVelocityConstraint(np.full(3, V_PAPER)), tcon.JointAccelerationConstraint(alim)],
                        spline, gridpoints=z3.s, solver_wrapper="seidel")
    # tolerance: the spline's error as in the stock-toppra test above (measured 1e-4 for q'')
    assert inst.compute_trajectory(0, 0).duration == pytest.approx(r.duration, rel=1e-4)
    assert r.duration <= z3.duration  # the asymmetric limits contain the symmetric ones
    # the replayed toy force respects the limit at every grid point
    u_out = np.append(r.s_ddot, r.s_ddot[-1])
    g, g1, g2 = sprint_z3_path()(r.s)
    f = toy_force(ad, m, g0)(g, g1 * r.s_dot[:, None], g1 * u_out[:, None] + g2 * (r.s_dot**2)[:, None])
    assert np.abs(f).max() <= F * (1 + 1e-6)


def test_force_max_needs_dynamics_and_motor_limits_need_a_transmission():
    path = sprint_z3_path()
    if not hasattr(PRS3, "inverse_dynamics"):
        with pytest.raises(ValueError, match=r"force_max needs the dynamics of prs3"):
            retime(PRS3, path, q_dot_max=1, q_ddot_max=1, force_max=100)
    for name in ("motor_torque_max", "motor_speed_max"):
        with pytest.raises(ValueError, match=rf"{name} needs a transmission"):
            retime(PRS3, path, q_dot_max=1, q_ddot_max=1, **{name: 3.0})
    with pytest.raises(ValueError, match="apply only with force_max"):
        retime(PRS3, path, q_dot_max=1, q_ddot_max=1, force=lambda g, gd, gdd: gdd)


def test_sampled_path_spline_matches_exact_path(z3):
    """Samples of the same path (uniform s and (s, G) forms) give the exact path's duration
    within the spline's error (psi(s) is linear: the spline is exact)."""
    s = np.linspace(0, 1, 37)
    G = sprint_z3_path()(s)[0]
    for path in (G, (s, G)):
        r = retime(PRS3, path, q_dot_max=V_PAPER, q_ddot_max=A_PAPER)
        assert r.duration == pytest.approx(z3.duration, rel=1e-9)
    r = retime("prs3", G, q_dot_max=V_PAPER, q_ddot_max=A_PAPER, backend="numpy")
    assert r.duration == pytest.approx(z3.duration, rel=1e-9)


BAD = [
    ("zero limit", dict(q_dot_max=0.0), r"q_dot_max must be positive and finite"),
    ("negative limit", dict(q_ddot_max=[1, -1, 1]), r"q_ddot_max must be positive and finite"),
    ("nan limit", dict(q_dot_max=float("nan")), r"q_dot_max must be positive and finite"),
    ("limit shape", dict(q_dot_max=[1, 1]), r"q_dot_max must be a scalar or have shape \(3,\)"),
    ("limit string", dict(q_ddot_max="1"), r"q_ddot_max must be positive numbers"),
    ("force shape", dict(force_max=np.ones((3, 1))), r"force_max must be a scalar or have shape"),
    ("gridpoints", dict(gridpoints=5), r"gridpoints must be an integer >= 10"),
    ("dt", dict(dt=0), r"dt must be a positive number"),
    ("backend", dict(backend="fortran"), r"backend must be"),
]


@pytest.mark.parametrize("kw,match", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_options(kw, match):
    args = dict(q_dot_max=1.0, q_ddot_max=1.0) | kw
    with pytest.raises(ValueError, match=match):
        retime(PRS3, sprint_z3_path(), **args)


def test_bad_paths():
    lim = dict(q_dot_max=1.0, q_ddot_max=1.0)
    still = np.tile([0.3, 0.5, 0.645], (10, 1))
    with pytest.raises(ValueError, match="the path has zero length"):
        retime(PRS3, still, **lim)
    with pytest.raises(ValueError, match=r"path samples must have shape \(m, 3\)"):
        retime(PRS3, np.zeros((10, 2)), **lim)
    with pytest.raises(ValueError, match=r"path s must have shape \(10,\)"):
        retime(PRS3, (np.linspace(0, 1, 9), still), **lim)
    with pytest.raises(ValueError, match=r"path s must increase strictly from 0 to 1"):
        retime(PRS3, (np.linspace(0, 2, 10), still), **lim)
    with pytest.raises(ValueError, match=r"path g' must have shape \(1000, 3\)"):
        retime(PRS3, lambda s: (wavy_path(s)[0], np.zeros((len(s), 2)), wavy_path(s)[2]), **lim)
    with pytest.raises(ValueError, match=r"path g has NaN"):
        retime(PRS3, lambda s: (wavy_path(s)[0] * np.nan, *wavy_path(s)[1:]), **lim)
    with pytest.raises(ValueError, match=r"needs at least 4 samples"):
        retime(PRS3, still[:3], **lim)
    # a path that stops in the middle (g' = 0 there): its own parametrization must move
    with pytest.raises(ValueError, match=r"the path stops at s = 0\.5"):
        def stopping(s):
            psi = 2 * np.pi * s + np.sin(2 * np.pi * s)      # psi' = 0 at s = 0.5 only
            d1 = 2 * np.pi * (1 + np.cos(2 * np.pi * s))
            d2 = -4 * np.pi**2 * np.sin(2 * np.pi * s)
            z = np.zeros_like(s)
            return (np.stack([psi, z + 0.5, z + 0.645], -1), np.stack([d1, z, z], -1), np.stack([d2, z, z], -1))
        retime(PRS3, stopping, gridpoints=1001, **lim)


def test_unreachable_and_singular_paths_name_where():
    lim = dict(q_dot_max=1.0, q_ddot_max=1.0)
    # theta from 0.5 to 2.4 rad: a rod cannot reach near the end (limits=False: the S joint's
    # example cone, 70 deg, is crossed before, which is the next check)
    G = np.column_stack([np.full(20, 0.3), np.linspace(0.5, 2.4, 20), np.full(20, 0.645)])
    with pytest.raises(UnreachablePoseError, match=r"retime: path leaves the workspace at s = [\d.]+ \(grid point \d+\)"):
        retime(PRS3, G, limits=False, **lim)
    # to theta = 1.6 rad: reachable, but beyond the S joints' 70 deg cone from about 1.2 rad
    G = np.column_stack([np.full(20, 0.3), np.linspace(0.5, 1.6, 20), np.full(20, 0.645)])
    with pytest.raises(JointLimitError, match=r"retime: path crosses a joint limit at s = [\d.]+ \(grid point \d+\): "
                                              r"inverse_kinematics: joint limit crossed at .*: limb \d: S angle"):
        retime(PRS3, G, **lim)
    # ending exactly at an actuation singularity (a rod horizontal)
    th = actuation_singular_pose()[1]
    G = np.column_stack([np.full(20, 0.3), np.linspace(0.5, th, 20), np.full(20, 0.645)])
    with pytest.raises(SingularConfigurationError, match=r"retime: path passes through a singularity at s = 1 "):
        retime(PRS3, G, limits=False, **lim)


# --- CLI ------------------------------------------------------------------------------------------------
def test_cli_preset_writes_csv_summary_and_figures(tmp_path, capsys):
    out = tmp_path / "r"
    rc = cli.main(["retime", "--preset", "sprint-z3", "--q-dot-max", str(V_PAPER), "--q-ddot-max", str(A_PAPER),
                   "--out", str(out)])
    assert rc == 0
    names = {p.name for p in out.iterdir()}
    assert names == {"trajectory.csv", "summary.txt", "summary.json", "retime_limits.png", "retime_phase_plane.png"}
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert [c.split("[")[0] for c in lines[0].split(",")] == CSV_COLUMNS  # cells name[unit]
    data = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    info = json.loads((out / "summary.json").read_text())
    assert info["duration_s"] == pytest.approx(data[-1, 0]) and info["input_duration_s"] == pytest.approx(4.478265, abs=1e-6)
    # the CSV's actuator rates, from `motion` on the sampled g, g_dot, g_ddot, respect the limit
    # within the between-grid-points bound of the tests above (1e-3)
    assert np.abs(data[:, 7:10]).max() <= V_PAPER * (1 + 1e-3)
    text = (out / "summary.txt").read_text()
    assert "duration     4.222033 s   (input timing 4.478265 s: -5.72 %)" in text
    assert "q2_ddot" in text and "q3_dot" in text


def test_cli_trajectory_file_as_path_gives_the_same_cycle_time(tmp_path, z3):
    sim = tmp_path / "sim"
    assert cli.main(["simulate", "--preset", "sprint-z3", "--no-plots", "--out", str(sim)]) == 0
    out = tmp_path / "r"
    rc = cli.main(["retime", "--trajectory", str(sim / "trajectory.csv"), "--q-dot-max", str(V_PAPER),
                   "--q-ddot-max", str(A_PAPER), "--no-plots", "--out", str(out)])
    assert rc == 0
    info = json.loads((out / "summary.json").read_text())
    # the file's 4479 samples, re-parametrized by actuator chord length and splined: the
    # path is the same, its parametrization differs; 1e-4 covers the spline's error
    assert info["duration_s"] == pytest.approx(z3.duration, rel=1e-4)
    assert info["input_duration_s"] == pytest.approx(SPRINT_Z3_MOTION.t3, abs=1e-3)


@pytest.mark.parametrize("argv,match", [
    (["--q-dot-max", "1,2"], r"--q-dot-max needs 1 or 3 values"),
    (["--q-dot-max", "0"], r"q_dot_max must be positive"),
    (["--force-max", "100"], r"force_max needs the dynamics"),
    (["--mechanism", "tricept"], r"--preset sprint-z3 moves \(psi, theta, z\)"),
])
def test_cli_bad_input_exits_2(tmp_path, capsys, argv, match):
    if argv[0] == "--force-max" and hasattr(PRS3, "inverse_dynamics"):
        pytest.skip("the dynamics exist")
    base = {"--q-dot-max": "0.2", "--q-ddot-max": "1.6"}
    full = ["retime", "--out", str(tmp_path / "x"), "--no-plots"]
    given = dict(zip(argv[::2], argv[1::2]))
    for k, v in (base | given).items():
        full += [k, v]
    assert cli.main(full) == 2
    err = capsys.readouterr().err
    assert err.startswith("parakin retime: error:") and len(err.strip().splitlines()) == 1
    assert re.search(match, err)
    assert not (tmp_path / "x").exists()


def test_cli_length_unit_mm_gives_the_same_motion(tmp_path, z3):
    out = tmp_path / "mm"
    rc = cli.main(["retime", "--q-dot-max", str(V_PAPER * 1e3), "--q-ddot-max", str(A_PAPER * 1e3),
                   "--length-unit", "mm", "--no-plots", "--out", str(out)])
    assert rc == 0
    info = json.loads((out / "summary.json").read_text())
    assert info["duration_s"] == pytest.approx(z3.duration, rel=1e-12)
    assert info["limits_SI"]["q_dot_max"] == pytest.approx([V_PAPER] * 3, rel=1e-15)
    header, first = (out / "trajectory.csv").read_text().splitlines()[:2]
    assert float(first.split(",")[3]) == pytest.approx(645.0)  # z in mm


def test_other_geometry_is_used_throughout(ad):
    """l3 = 0.6 m: the limits still hold in the AD replay of that geometry."""
    r = retime(PRS3, wavy_path, geometry={"l3": 0.6}, **WAVY_LIMITS)
    qd, qdd_out, qdd_in = grid_replay(ad, wavy_path, r, geo=(0.25, 0.3125, 0.6))
    assert np.all(np.abs(qd) <= np.array(WAVY_LIMITS["q_dot_max"]) * (1 + 1e-6))
    assert np.all(np.abs(qdd_out) <= np.array(WAVY_LIMITS["q_ddot_max"]) * (1 + 1e-6))
    assert (np.abs(qd) / WAVY_LIMITS["q_dot_max"]).max() > 1 - 1e-6  # and they are reached
    assert r.duration != pytest.approx(retime(PRS3, wavy_path, **WAVY_LIMITS).duration, rel=1e-3)


@pytest.mark.skipif(not hasattr(PRS3, "inverse_dynamics"), reason="needs Mechanism.inverse_dynamics (issue 13)")
def test_force_limit_from_the_mechanisms_inverse_dynamics(z3):
    """The default force model: a limit 10 % of the way from the static forces down from the
    peak force of the kinematic optimum must become active, and the replayed inverse dynamics
    respect it at every grid point."""
    g, g1, g2 = sprint_z3_path()(z3.s)
    u_out = np.append(z3.s_ddot, z3.s_ddot[-1])
    gd, gdd = g1 * z3.s_dot[:, None], g1 * u_out[:, None] + g2 * (z3.s_dot**2)[:, None]
    peak = np.abs(PRS3.inverse_dynamics(g, gd, gdd, backend="numpy").force).max()
    static = np.abs(PRS3.inverse_dynamics(g, 0 * gd, 0 * gdd, backend="numpy").force).max()
    assert peak > static
    F = static + 0.9 * (peak - static)
    r = retime(PRS3, sprint_z3_path(), q_dot_max=V_PAPER, q_ddot_max=A_PAPER, force_max=F)
    assert r.duration > z3.duration and any(a.startswith("f") for a in r.active)
    u_out = np.append(r.s_ddot, r.s_ddot[-1])
    gd, gdd = g1 * r.s_dot[:, None], g1 * u_out[:, None] + g2 * (r.s_dot**2)[:, None]
    force = PRS3.inverse_dynamics(g, gd, gdd, backend="numpy").force
    assert np.abs(force).max() <= F * (1 + 1e-6)


def test_default_force_is_the_mechanisms_inverse_dynamics_with_the_options_passed(ad):
    """Plumbing of the default (issue 13's signature), with a stand-in inverse_dynamics:
    the same toy force as above, and every option reaches it unchanged."""
    from typing import NamedTuple

    from parakin.mechanism import Mechanism

    class Result(NamedTuple):
        force: np.ndarray

    seen = []
    toy = toy_force(ad, 12.5, 9.81)

    def inverse_dynamics(g, g_dot, g_ddot, *, inertia=None, gravity=(0, 0, -9.81), wrench=None, geometry=None,
                         backend="numpy", errors="raise"):
        seen.append((inertia, gravity, wrench, geometry, backend))
        return Result(toy(g, g_dot, g_ddot))

    mech = Mechanism("prs3")
    mech.inverse_dynamics = inverse_dynamics
    kw = dict(q_dot_max=V_PAPER, q_ddot_max=100 * A_PAPER, force_max=12.5 * (A_PAPER + 9.81))
    r = retime(mech, sprint_z3_path(), inertia="I", gravity=(0, 0, -9.8), wrench="W", geometry={"a": 0.25},
               backend="numpy", **kw)
    assert seen and all(x == ("I", (0, 0, -9.8), "W", {"a": 0.25}, "numpy") for x in seen)
    ref = retime(PRS3, sprint_z3_path(), force=toy, **kw)
    assert r.duration == pytest.approx(ref.duration, rel=1e-12)


def test_path_from_samples_drops_rests_and_keeps_the_geometry():
    law = SPRINT_Z3_MOTION.sample()
    G = np.vstack([law.g[:1]] * 5 + [law.g] + [law.g[-1:]] * 5)   # rests before and after
    s, kept = path_from_samples(PRS3, G)
    assert s[0] == 0 and s[-1] == 1 and np.all(np.diff(s) > 0)
    np.testing.assert_array_equal(kept[[0, -1]], G[[0, -1]])
    assert len(kept) < len(law.g)
    with pytest.raises(ValueError, match="the path has zero length"):
        path_from_samples(PRS3, np.tile(law.g[0], (9, 1)))


OTHER = {
    # name: path (g, g', g'') in the coordinates of the description, limits
    "rps3": (lambda s: (np.stack([2 * np.pi * s, 0.3 + 0 * s, 0.3 + 0.02 * s], -1),
                        np.stack([2 * np.pi + 0 * s, 0 * s, 0.02 + 0 * s], -1), np.zeros(s.shape + (3,)))),
    "tricept": (lambda s: (np.stack([0.15 * np.sin(2 * np.pi * s), 0.1 * (1 - np.cos(2 * np.pi * s)), 0.6 + 0.05 * s], -1),
                           np.stack([0.3 * np.pi * np.cos(2 * np.pi * s), 0.2 * np.pi * np.sin(2 * np.pi * s),
                                     0.05 + 0 * s], -1),
                           np.stack([-0.6 * np.pi**2 * np.sin(2 * np.pi * s), 0.4 * np.pi**2 * np.cos(2 * np.pi * s),
                                     0 * s], -1))),
}


@pytest.mark.parametrize("name", sorted(OTHER))
def test_other_mechanisms_limits_by_ad_of_their_leg_lengths(name):
    mech = get(name)
    path = OTHER[name]
    v, a = np.array([0.05, 0.06, 0.07]), np.array([0.5, 0.4, 0.3])
    r = retime(mech, path, q_dot_max=v, q_ddot_max=a, gridpoints=400)
    _, QD, QDD = leg_ik_casadi(name)
    geo = np.array(mech.default_geometry.as_tuple())
    g, g1, g2 = path(r.s)
    gd = g1 * r.s_dot[:, None]
    ratios = [np.abs(casadi_batch(QD, g, gd, geo)) / v]
    for u in (np.append(r.s_ddot, r.s_ddot[-1]), np.insert(r.s_ddot, 0, r.s_ddot[0])):
        gdd = g1 * u[:, None] + g2 * (r.s_dot**2)[:, None]
        ratios.append(np.abs(casadi_batch(QDD, g, gd, gdd, geo)) / a)
    fraction = np.hstack(ratios).max(axis=1)
    assert fraction.max() <= 1 + 1e-6
    # time-optimal: active everywhere but at rest at the ends and where braking must begin
    braking = np.append(np.abs(r.s_dot[1:] - r.s_dot_controllable[1:]) <= 1e-6 * r.s_dot_controllable[1:], False)
    inactive = np.flatnonzero(fraction < 1 - 1e-6)
    assert set(inactive) <= {0, len(r.s) - 1} | set(np.flatnonzero(braking))


def test_motor_speed_limit_is_the_rate_limit_through_the_screw(z3):
    """600 rpm on a 20 mm lead, direct drive, is 0.2 m/s: the same optimum as q_dot_max = 0.2."""
    from parakin.dynamics.motor import SPRINT_Z3_TRANSMISSION

    r = retime(PRS3, sprint_z3_path(), q_dot_max=V_PAPER, q_ddot_max=A_PAPER, motor_speed_max=600.0,
               transmission=SPRINT_Z3_TRANSMISSION)
    ref = retime(PRS3, sprint_z3_path(), q_dot_max=0.2, q_ddot_max=A_PAPER)
    assert r.duration == pytest.approx(ref.duration, rel=1e-12) and r.duration > z3.duration
    np.testing.assert_allclose(r.limits["q_dot_max"], 0.2, rtol=1e-15)


def test_motor_torque_limit_holds_in_the_replayed_motor_model(z3):
    """A torque limit 10 % of the way down from the kinematic optimum's peak motor torque to
    the static one becomes active, and the motor torque recomputed from the replayed inverse
    dynamics with parakin.dynamics.motor.motor_load (the actual efficiency branch) respects it."""
    from parakin.dynamics.motor import SPRINT_Z3_TRANSMISSION, motor_load

    tr = SPRINT_Z3_TRANSMISSION
    g, g1, g2 = sprint_z3_path()(z3.s)

    def torques(r):
        u_out = np.append(r.s_ddot, r.s_ddot[-1])
        gd, gdd = g1 * r.s_dot[:, None], g1 * u_out[:, None] + g2 * (r.s_dot**2)[:, None]
        m = PRS3.motion(g, gd, gdd)
        return motor_load(PRS3.inverse_dynamics(g, gd, gdd).force, m.q_a_dot, m.q_a_ddot, tr).torque

    peak = np.abs(torques(z3)).max()
    static = np.abs(motor_load(PRS3.inverse_dynamics(g, 0 * g1, 0 * g1).force, 0 * g1, 0 * g1, tr).torque).max()
    T = static + 0.9 * (peak - static)
    r = retime(PRS3, sprint_z3_path(), q_dot_max=V_PAPER, q_ddot_max=A_PAPER, motor_torque_max=T, transmission=tr)
    assert r.duration > z3.duration and any(a.startswith("tau") for a in r.active)
    assert np.abs(torques(r)).max() <= T * (1 + 1e-6)
    assert r.motor_torque_ratio.max() <= 1 + 1e-6
    with pytest.raises(ValueError, match="transmission applies only with"):
        retime(PRS3, sprint_z3_path(), q_dot_max=1, q_ddot_max=1, transmission=tr)
    with pytest.raises(ValueError, match="below the static motor torque"):
        retime(PRS3, sprint_z3_path(), q_dot_max=1, q_ddot_max=1, motor_torque_max=0.5 * static, transmission=tr)


def test_cli_force_max_gives_the_apis_force_limited_motion(tmp_path):
    """`parakin retime --force-max` = retime(..., force_max=...) with the mechanism's inverse dynamics."""
    F = 656.8579  # about the Sprint Z3's peak force along the paper's timing (docs/retiming.md)
    out = tmp_path / "f"
    assert cli.main(["retime", "--q-dot-max", str(V_PAPER), "--q-ddot-max", str(A_PAPER), "--force-max", str(F),
                     "--no-plots", "--out", str(out)]) == 0
    info = json.loads((out / "summary.json").read_text())
    r = retime(PRS3, sprint_z3_path(), q_dot_max=V_PAPER, q_ddot_max=A_PAPER, force_max=F)
    assert info["duration_s"] == pytest.approx(r.duration, rel=1e-12)
    assert info["limits_SI"]["force_max"] == [F] * 3
    assert any(a["limit"].startswith("f") for a in info["active"])
    assert "|force| <= (656.858, 656.858, 656.858) N" in (out / "summary.txt").read_text()


def test_readme_force_limited_result_is_current():
    """docs/retiming.md's force-limited Sprint Z3 figures: the limit is the paper's timing's peak force,
    and the duration at 1000 grid points is what retime computes."""
    from pathlib import Path

    readme = " ".join((Path(__file__).resolve().parents[1] / "docs" / "retiming.md").read_text().split())
    m = re.search(r"Adding \|f_i\| <= ([\d.]+) N, .*? the turn takes ([\d.]+) s at 1000 grid points", readme)
    tr = SPRINT_Z3_MOTION.sample()
    F = np.abs(PRS3.inverse_dynamics(tr.g, tr.g_dot, tr.g_ddot).force).max()
    assert float(m.group(1)) == pytest.approx(F, abs=5e-4)
    r = retime(PRS3, sprint_z3_path(), q_dot_max=V_PAPER, q_ddot_max=A_PAPER, force_max=F)
    assert float(m.group(2)) == pytest.approx(r.duration, abs=5e-5)
