"""Jerk-limited retiming (issue 26): q''' against CasADi AD of the closed-form IK, the vertical move
against the closed form and Ruckig, the limit of large jerk limits (TOPP-RA), the limits replayed by
AD at 10x resampling, IPOPT's residual and a second start, errors, the command line."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("toppra")
from _support import casadi_batch, leg_ik_casadi, prs3_ik_casadi  # noqa: E402

from parakin.analysis.retime import (  # noqa: E402
    GeometricPath,
    JerkRetimeResult,
    actuator_jerk,
    retime,
    sprint_z3_path,
)
from parakin.analysis.retime import jerk as jk  # noqa: E402
from parakin.analysis.retime import jerk_run as jr  # noqa: E402
from parakin.cli import app as cli  # noqa: E402
from parakin.mechanism import get  # noqa: E402

V_PAPER, A_PAPER = 0.236594, 1.62644  # the paper's timing's actuator peaks (docs/retiming.md)
GEO = (0.25, 0.3125, 0.54)
PRS3 = get("prs3")
N_SMALL = 300  # grid of the Sprint Z3 cases here (the bench runs 1000)


def jerk_oracle():
    """``q_dddot(g, g_dot, g_ddot, g_dddot, geo)``: forward AD (jtimes) of the AD oracle's q_ddot of
    the paper's closed-form IK (tests/_support.py), independent of parakin's generated code."""
    import casadi as ca

    _, _, q_ddot = prs3_ik_casadi()
    g, gd, gdd, gddd = (ca.SX.sym(n, 3) for n in ("g", "gd", "gdd", "gddd"))
    geo = ca.SX.sym("geo", 3)
    out = ca.jtimes(q_ddot(g, gd, gdd, geo), ca.vertcat(g, gd, gdd), ca.vertcat(gd, gdd, gddd))
    return ca.Function("q_dddot", [g, gd, gdd, gddd, geo], [out])


@pytest.fixture(scope="module")
def oracle():
    return prs3_ik_casadi(), jerk_oracle()


@pytest.fixture(scope="module")
def z3j():
    return retime(PRS3, sprint_z3_path(order=3), q_dot_max=V_PAPER, q_ddot_max=A_PAPER, jerk=20.0,
                  gridpoints=N_SMALL)


def test_actuator_jerk_is_the_ad_of_the_closed_form_ik(oracle):
    rng = np.random.default_rng(26)
    n = 50
    g = np.column_stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(0, 0.6, n), rng.uniform(0.55, 0.7, n)])
    gd, gdd, gddd = (rng.normal(size=(n, 3)) for _ in range(3))
    ref = casadi_batch(oracle[1], g, gd, gdd, gddd, GEO)
    # both exact (AD of two independent closed forms): round-off only, relative to the largest entry
    assert np.abs(actuator_jerk(PRS3, g, gd, gdd, gddd) - ref).max() <= 1e-12 * np.abs(ref).max()


@pytest.mark.parametrize("name", ["rps3", "tricept"])
def test_actuator_jerk_of_other_mechanisms_is_the_ad_of_their_leg_lengths(name):
    """The leg-length IK of the 3-RPS and the Tricept (tests/_support.py), differentiated three times."""
    import casadi as ca

    mech = get(name)
    _, _, q_ddot = leg_ik_casadi(name)
    g, gd, gdd, gddd = (ca.SX.sym(n, 3) for n in ("g", "gd", "gdd", "gddd"))
    geo = ca.SX.sym("geo", 2)
    f = ca.Function("j", [g, gd, gdd, gddd, geo],
                    [ca.jtimes(q_ddot(g, gd, gdd, geo), ca.vertcat(g, gd, gdd), ca.vertcat(gd, gdd, gddd))])
    rng = np.random.default_rng(3)
    home = np.array(mech.home_pose)
    G = home + rng.uniform(-0.1, 0.1, (20, 3)) * [1.0, 1.0, 0.2]
    D = [rng.normal(size=(20, 3)) for _ in range(3)]
    ref = casadi_batch(f, G, *D, np.array(mech.default_geometry.as_tuple()))
    assert np.abs(actuator_jerk(mech, G, *D) - ref).max() <= 1e-12 * np.abs(ref).max()


def _vertical(D, z0=0.6):
    def path(s):
        s = np.asarray(s, float)
        g = np.stack([0 * s, 0 * s, z0 + D * s], -1)
        d1 = np.zeros_like(g)
        d1[..., 2] = D
        return g, d1, np.zeros_like(g), np.zeros_like(g)
    return path


def test_vertical_move_is_the_closed_form_and_ruckig():
    """psi = theta = 0: q' = D (1, 1, 1), q'' = q''' = 0, one axis.  v, a, j = 0.2, 1, 10 reach every
    limit over D = 0.1 m: T = D/v + v/a + a/j = 0.8 s.  Its jerk switches fall at s = k/60 (1/60, 7/60,
    18/60, and mirrored), so on the 601-point grid (and its graded ends) the piecewise-constant jerk
    of the problem can be the exact optimum: the time agrees to IPOPT's tolerance, not the grid's."""
    ruckig = pytest.importorskip("ruckig")
    D, v, a, j = 0.1, 0.2, 1.0, 10.0
    closed = D / v + v / a + a / j
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [D]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    traj = ruckig.Trajectory(1)
    ruckig.Ruckig(1).calculate(inp, traj)
    assert traj.duration == pytest.approx(closed, rel=1e-12)
    r = retime(PRS3, _vertical(D), q_dot_max=v, q_ddot_max=a, jerk=j, gridpoints=601)
    assert isinstance(r, JerkRetimeResult)
    np.testing.assert_allclose(r.coefficients.q1, D, rtol=1e-12)
    assert r.duration == pytest.approx(traj.duration, rel=1e-6)
    assert r.toppra_duration == pytest.approx(D / v + v / a, rel=1e-6)  # no jerk limit: the trapezoid


def test_vertical_move_with_end_velocities_is_the_closed_form_and_ruckig():
    """The same axis from and to 0.05 m/s (s_dot = 0.5 /s at both ends, s_ddot = 0 there): T_acc =
    (v - v_c)/a + a/j = 0.25 s over (v + v_c)/2 T_acc = 0.03125 m each way, cruise over the rest:
    T = 2 T_acc + (D - 2 d_acc)/v = 0.6875 s.  Its switches fall at multiples of 1/240 of the path."""
    ruckig = pytest.importorskip("ruckig")
    D, v, a, j, vc = 0.1, 0.2, 1.0, 10.0, 0.05
    closed = 2 * ((v - vc) / a + a / j) + (D - ((v - vc) / a + a / j) * (v + vc)) / v
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [D]
    inp.current_velocity, inp.target_velocity = [vc], [vc]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    traj = ruckig.Trajectory(1)
    ruckig.Ruckig(1).calculate(inp, traj)
    assert traj.duration == pytest.approx(closed, rel=1e-12)
    r = retime(PRS3, _vertical(D), q_dot_max=v, q_ddot_max=a, jerk=j, gridpoints=481, s_dot_ends=(vc / D, vc / D))
    assert r.duration == pytest.approx(closed, rel=1e-6)
    assert r.s_dot[[0, -1]] == pytest.approx([vc / D] * 2, rel=1e-12) and r.s_ddot[[0, -1]] == pytest.approx([0, 0])
    # TOPP-RA from and to v_c: 2 (v - v_c)/a + (D - (v^2 - v_c^2)/a)/v
    assert r.toppra_duration == pytest.approx(2 * (v - vc) / a + (D - (v * v - vc * vc) / a) / v, rel=1e-6)
    plain = retime(PRS3, _vertical(D), q_dot_max=v, q_ddot_max=a, gridpoints=481, s_dot_ends=(vc / D, vc / D))
    assert plain.duration == pytest.approx(r.toppra_duration, rel=1e-12)
    assert plain.g_dot[-1, 2] == pytest.approx(vc, rel=1e-12)  # the samples end moving too
    with pytest.raises(ValueError, match=r"s_dot_ends\[1\] = 3 /s exceeds what the rate limits allow at s = 1: at most 2"):
        retime(PRS3, _vertical(D), q_dot_max=v, q_ddot_max=a, gridpoints=20, s_dot_ends=(0, 3))
    with pytest.raises(ValueError, match=r"jerk_start='slow' is a rest-to-rest timing"):
        retime(PRS3, _vertical(D), q_dot_max=v, q_ddot_max=a, jerk=j, gridpoints=20, s_dot_ends=(1, 1),
               jerk_start="slow")


def test_time_tends_to_toppra_as_the_jerk_limit_grows(z3j):
    """Monotone in the jerk limit; at 1e4 m/s^3 (no jerk limit active) TOPP-RA's time within the
    grid's accuracy (TOPP-RA's own time changes by 1.4e-3 between 250 and 16000 points:
    docs/retiming.md)."""
    durations = []
    for jerk in (5.0, 20.0, 1e4):
        r = z3j if jerk == 20.0 else retime(PRS3, sprint_z3_path(order=3), q_dot_max=V_PAPER, q_ddot_max=A_PAPER,
                                             jerk=jerk, gridpoints=N_SMALL)
        durations.append(r.duration)
    # (on one grid the two discretizations differ: TOPP-RA's holds the accelerations on either side of
    # every point with a piecewise-constant s_ddot, here s_ddot is continuous: either can be faster)
    assert durations[0] > durations[1] > durations[2]
    assert durations[2] == pytest.approx(z3j.toppra_duration, rel=1.4e-3)
    assert z3j.q_dddot_ratio.max() == pytest.approx(1.0, abs=1e-6)  # 20 m/s^3 is active


def _resampled(path, r, per=10):
    """The exact motion of the result at ``per`` points per interval (s(t) cubic on each)."""
    frac = np.arange(per) / per
    k = np.repeat(np.arange(len(r.s_dddot)), per)
    tau = np.tile(frac, len(r.s_dddot)) * np.diff(r.t_grid)[k]
    v, a, j = r.s_dot[k], r.s_ddot[k], r.s_dddot[k]
    s = r.s[k] + v * tau + a * tau**2 / 2 + j * tau**3 / 6
    sd, sdd = v + a * tau + j * tau**2 / 2, a + j * tau
    g, g1, g2, g3 = path(s)
    return (r.t_grid[k] + tau, g, g1 * sd[:, None], g1 * sdd[:, None] + g2 * (sd**2)[:, None],
            g1 * j[:, None] + 3 * g2 * (sd * sdd)[:, None] + g3 * (sd**3)[:, None], k)


def test_limits_hold_in_the_ad_replay_at_10x_resampling(oracle, z3j):
    """The AD of the closed-form IK (no J, no H) along the exact motion at 10 points per interval:
    at the grid points every limit within IPOPT's tolerance (1e-6); between them within the
    discretization bound L ds / 2 of a ratio r that is <= 1 at both ends of an interval and has
    slope at most L along s (L measured on the replay itself, within the intervals; ds the largest
    step).  The largest excess is where the limiting actuator changes (a corner of the rate bound)."""
    (_, q_dot_f, q_ddot_f), q_dddot_f = oracle
    t, g, gd, gdd, gddd, k = _resampled(sprint_z3_path(order=3), z3j)
    s = g[:, 0] / (2 * np.pi)
    ds = np.diff(z3j.s).max()
    inside = np.diff(k) == 0
    at_nodes = np.arange(len(t)) % 10 == 0
    replayed = (casadi_batch(q_dot_f, g, gd, GEO), casadi_batch(q_ddot_f, g, gd, gdd, GEO),
                casadi_batch(q_dddot_f, g, gd, gdd, gddd, GEO))
    excess = []
    for arr, lim in zip(replayed, (V_PAPER, A_PAPER, 20.0)):
        r = np.abs(arr) / lim
        assert r[at_nodes].max() <= 1 + 1e-6
        L = (np.abs(np.diff(r, axis=0))[inside] / np.diff(s)[inside, None]).max(axis=0)
        assert np.all(r.max(axis=0) <= 1 + L * ds / 2 + 1e-6)
        excess.append(r.max() - 1)
    assert max(excess) <= 3e-3  # measured 1.65e-3 (the rates, at the corners of the rate bound)
    # the acceleration is continuous: its changes between samples bounded by the jerk limit
    qdd = replayed[1]
    assert np.all(np.abs(np.diff(qdd, axis=0)) <= 20.0 * (1 + 3e-3) * np.diff(t)[:, None] + 1e-12)
    # the jerk is continuous within each interval: its change between two samples of one interval is
    # small against the limit (it jumps only at the grid points, where the path jerk changes)
    assert np.abs(np.diff(replayed[2], axis=0))[inside].max() <= 0.05 * 20.0
    # and the path jerk does not chatter where a rate limit rides (s in [0.05, 0.15]: q2_dot): its
    # total variation there below 100 /s^3 (29 measured; 829 without jk.SMOOTHING, the optimum being
    # degenerate there)
    ride = (z3j.s[:-1] > 0.05) & (z3j.s[:-1] < 0.15)
    assert np.abs(np.diff(z3j.s_dddot[ride])).sum() <= 100.0


def test_ipopt_converged_and_a_slow_start_reaches_the_same_time(z3j):
    ip = z3j.ipopt
    assert ip["status"] == "Solve_Succeeded" and ip["start"] == "toppra"
    assert ip["dual_infeasibility"] <= 1e-8 and ip["primal_infeasibility"] <= 1e-8  # IPOPT_TOL 1e-9, scaled
    slow = retime(PRS3, sprint_z3_path(order=3), q_dot_max=V_PAPER, q_ddot_max=A_PAPER, jerk=20.0,
                  gridpoints=N_SMALL, jerk_start="slow")
    assert slow.ipopt["start"] == "slow" and slow.ipopt["status"] == "Solve_Succeeded"
    assert slow.duration == pytest.approx(z3j.duration, rel=1e-4)


def test_slow_start_meets_every_limit():
    """The 'slow' start is feasible by construction: every ratio at most 1 / SLOW_MARGIN^k."""
    r = retime(PRS3, sprint_z3_path(order=3), q_dot_max=V_PAPER, q_ddot_max=A_PAPER, gridpoints=50)
    prob = jk.JerkProblem(r.s, r.coefficients.q1, r.coefficients.q2, np.zeros_like(r.coefficients.q1),
                          np.full(3, V_PAPER), np.full(3, A_PAPER), np.full(3, 20.0), ())
    st = jk.start_slow(prob)
    sol = jk.JerkSolution(st["v"], st["a"], st["h"], st["j"], {})
    rat = jr.ratios(prob, sol.v, sol.a, sol.j)
    assert max(x.max() for x in rat.values()) <= 1.0


def test_failure_names_the_limit_it_cannot_meet():
    s = np.linspace(0, 1, 11)
    one = np.ones((11, 3))
    prob = jk.JerkProblem(s, one, 0 * one, 0 * one, np.full(3, 1.0), np.full(3, 1.0), np.full(3, 1.0),
                          ((0 * one, 0 * one, 0.5 * one, np.full(3, 1.0)),))
    v = np.full(11, 0.5)
    v[[0, -1]] = 0
    a = np.zeros(11)
    a[4] = 3.0  # q_ddot = 3 at s = 0.4
    sol = jk.JerkSolution(v, a, np.full(10, 0.2), np.zeros(10), {"status": "Infeasible_Problem_Detected",
                                                                  "iterations": 7})
    names = {"q_dot": "q_dot_max", "q_ddot": "q_ddot_max", "q_dddot": "jerk", "load0": "force_max"}
    msg = jr.failure(prob, sol, ["f"], names)
    assert msg.startswith("retime: IPOPT found no jerk-limited motion (Infeasible_Problem_Detected after 7")
    assert "q_ddot_max of actuator 1 at s = 0.4 (3 times it)" in msg
    sol_ok = jk.JerkSolution(v, 0 * a, np.full(10, 0.2), np.zeros(10), {"status": "Solve_Succeeded"})
    assert jr.failure(prob, sol_ok, ["f"], names) is None


@pytest.mark.parametrize("kw,match", [
    ({"jerk": -1.0}, r"jerk must be positive"),
    ({"jerk": [1.0, 2.0]}, r"jerk must be a scalar or have shape \(3,\)"),
    ({"jerk": 10.0, "jerk_start": "fast"}, r"jerk_start must be 'toppra' or 'slow'"),
])
def test_bad_jerk_options(kw, match):
    with pytest.raises(ValueError, match=match):
        retime(PRS3, sprint_z3_path(order=3), q_dot_max=V_PAPER, q_ddot_max=A_PAPER, gridpoints=20, **kw)


def test_a_callable_path_without_its_third_derivative_is_refused():
    with pytest.raises(ValueError, match=r"jerk limits need the path's third derivative.*sprint_z3_path\(order=3\)"):
        retime(PRS3, sprint_z3_path(), q_dot_max=V_PAPER, q_ddot_max=A_PAPER, jerk=20.0, gridpoints=20)
    # a spline path has one: its piecewise-constant third derivative
    s = np.linspace(0, 1, 9)
    G = np.column_stack([2 * np.pi * s, np.full_like(s, 0.5), 0.62 + 0.02 * s**3])
    third = GeometricPath(G, 3).third(np.array([0.1, 0.9]))
    assert third[:, 2] == pytest.approx([0.12, 0.12], rel=1e-9)  # (0.02 s^3)''' = 0.12, a cubic is exact


def test_cli_jerk_writes_the_jerk_columns_and_the_toppra_time(tmp_path, capsys, z3j):
    out = tmp_path / "j"
    rc = cli.main(["retime", "--q-dot-max", str(V_PAPER), "--q-ddot-max", str(A_PAPER), "--jerk", "20",
                   "--gridpoints", str(N_SMALL), "--out", str(out), "--quiet"])
    assert rc == 0
    lines = (out / "trajectory.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert header[-4:] == ["s[1]", "q1_dddot[m/s^3]", "q2_dddot[m/s^3]", "q3_dddot[m/s^3]"]
    data = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])
    # the CSV's jerks (AD of the generated inverse acceleration along the 1 ms samples) within the
    # limit to the between-grid-points bound of the replay test (1e-3)
    assert np.abs(data[:, -3:]).max() <= 20.0 * (1 + 1e-3)
    info = json.loads((out / "summary.json").read_text())
    assert info["duration_s"] == pytest.approx(z3j.duration, rel=1e-9)
    assert info["toppra_duration_s"] == pytest.approx(z3j.toppra_duration, rel=1e-12)
    assert info["ipopt"]["status"] == "Solve_Succeeded" and info["limits_SI"]["jerk"] == [20.0] * 3
    text = (out / "summary.txt").read_text()
    assert "jerk-limited: |q_dddot| <= (20, 20, 20) m/s^3; without the jerk limits (TOPP-RA)" in text
    assert "retime_limits.png" in {p.name for p in out.iterdir()}


def test_force_rate_coefficients_are_the_derivatives_of_the_force_coefficients():
    """A', B', C' (AD of the generated inverse dynamics) against central differences in s of the
    force coefficients from the public inverse_dynamics: step 1e-5, truncation h^2 |F'''| / 6 and
    round-off eps |F| / h, both below 1e-8 of the largest entry (measured 4e-9)."""
    from parakin.analysis.retime import GeometricPath, force_coefficients, path_coefficients

    path = GeometricPath(sprint_z3_path(order=3), 3)
    s = np.linspace(0.05, 0.95, 7)
    coef = path_coefficients(PRS3, path, s)
    got = jk.force_rate_coefficients(PRS3, coef, path.third(s))

    def force(g, gd, gdd):
        return PRS3.inverse_dynamics(g, gd, gdd).force

    h = 1e-5
    plus, minus = (force_coefficients(force, c.g, c.g1, c.g2) for c in
                   (path_coefficients(PRS3, path, s + h), path_coefficients(PRS3, path, s - h)))
    for k in range(3):  # A, B, C
        fd = (plus[k] - minus[k]) / (2 * h)
        assert np.abs(got[k] - fd).max() <= 1e-8 * np.abs(fd).max()


def test_force_rate_limit_holds_in_the_replayed_dynamics():
    """|d force / dt| <= 1000 N/s (active: the jerk-limited motion alone peaks at 1493 N/s): the forces of
    the public inverse_dynamics along the exact motion, differenced in time (step 1e-5 s inside each
    interval: its error is below 1e-6 N/s), within the limit to the discretization bound L ds / 2
    (L the slope along s of the replayed ratio), at the grid points within 1e-6 plus that error."""
    R = 1000.0
    r = retime(PRS3, sprint_z3_path(order=3), q_dot_max=V_PAPER, q_ddot_max=A_PAPER, jerk=20.0, gridpoints=N_SMALL,
               force_rate_max=R)
    assert r.ipopt["status"] == "Solve_Succeeded" and r.force_rate_ratio.max() == pytest.approx(1.0, abs=1e-6)
    assert any(a.startswith("df") for a in r.active) and r.duration > r.toppra_duration
    delta, frac = 1e-5, (np.arange(10) + 0.5) / 10
    k = np.repeat(np.arange(len(r.s_dddot)), len(frac))
    tau = np.tile(frac, len(r.s_dddot)) * np.diff(r.t_grid)[k]

    def force_at(dtau):
        T = tau + dtau
        v, a, j = r.s_dot[k], r.s_ddot[k], r.s_dddot[k]
        s = r.s[k] + v * T + a * T**2 / 2 + j * T**3 / 6
        sd, sdd = v + a * T + j * T**2 / 2, a + j * T
        g, g1, g2, _ = sprint_z3_path(order=3)(s)
        return PRS3.inverse_dynamics(g, g1 * sd[:, None], g1 * sdd[:, None] + g2 * (sd**2)[:, None]).force, s

    (f_plus, s_mid), (f_minus, _) = force_at(delta), force_at(-delta)
    ratio = np.abs(f_plus - f_minus) / (2 * delta) / R
    inside = np.diff(k) == 0
    L = (np.abs(np.diff(ratio, axis=0))[inside] / np.diff(s_mid)[inside, None]).max(axis=0)
    assert np.all(ratio.max(axis=0) <= 1 + L * np.diff(r.s).max() / 2 + 1e-6)


def test_force_rate_max_needs_jerk_and_the_mechanisms_dynamics():
    with pytest.raises(ValueError, match=r"force_rate_max applies with jerk limits"):
        retime(PRS3, sprint_z3_path(order=3), q_dot_max=V_PAPER, q_ddot_max=A_PAPER, gridpoints=20, force_rate_max=1e3)
    with pytest.raises(ValueError, match=r"force_rate_max needs the mechanism's inverse dynamics"):
        retime(PRS3, sprint_z3_path(order=3), q_dot_max=V_PAPER, q_ddot_max=A_PAPER, gridpoints=20, jerk=20.0,
               force_rate_max=1e3, force_max=1e4, force=lambda g, gd, gdd: 0 * g)


def test_motor_torque_rate_limit_holds_on_both_branches(oracle):
    """|d tau / dt| <= 3 N m/s (the jerk-limited motion alone: 3.8 N m/s) for tau = J_rotor q_ddot / k +
    (k / eta or eta k) F: q_ddot by the AD oracle of the closed-form IK, F by the public inverse_dynamics,
    differenced in time inside each interval (step 1e-5 s), within the limit to L ds / 2 on both branches."""
    from parakin.dynamics.motor import Transmission

    tr, R = Transmission(lead=0.01, ratio=1.0, efficiency=0.9, rotor_inertia=1e-4), 3.0
    r = retime(PRS3, sprint_z3_path(order=3), q_dot_max=V_PAPER, q_ddot_max=A_PAPER, jerk=20.0, gridpoints=N_SMALL,
               motor_torque_rate_max=R, transmission=tr)
    assert r.ipopt["status"] == "Solve_Succeeded" and r.motor_torque_rate_ratio.max() == pytest.approx(1.0, abs=1e-6)
    assert any(a.startswith("dtau") for a in r.active) and r.force_rate_ratio is None
    _, _, q_ddot_f = oracle[0]
    frac = (np.arange(10) + 0.5) / 10
    k = np.repeat(np.arange(len(r.s_dddot)), len(frac))
    tau = np.tile(frac, len(r.s_dddot)) * np.diff(r.t_grid)[k]

    def torques_at(dtau):
        T = tau + dtau
        v, a, j = r.s_dot[k], r.s_ddot[k], r.s_dddot[k]
        s = r.s[k] + v * T + a * T**2 / 2 + j * T**3 / 6
        sd, sdd = v + a * T + j * T**2 / 2, a + j * T
        g, g1, g2, _ = sprint_z3_path(order=3)(s)
        gd, gdd = g1 * sd[:, None], g1 * sdd[:, None] + g2 * (sd**2)[:, None]
        F, qdd = PRS3.inverse_dynamics(g, gd, gdd).force, casadi_batch(q_ddot_f, g, gd, gdd, GEO)
        return [tr.rotor_inertia / tr.k * qdd + gain * F for gain in (tr.k / tr.efficiency, tr.efficiency * tr.k)], s

    (plus, s_mid), (minus, _) = torques_at(1e-5), torques_at(-1e-5)
    inside = np.diff(k) == 0
    for p, m in zip(plus, minus):
        ratio = np.abs(p - m) / 2e-5 / R
        L = (np.abs(np.diff(ratio, axis=0))[inside] / np.diff(s_mid)[inside, None]).max(axis=0)
        assert np.all(ratio.max(axis=0) <= 1 + L * np.diff(r.s).max() / 2 + 1e-6)
    with pytest.raises(ValueError, match=r"motor_torque_rate_max needs a transmission"):
        retime(PRS3, sprint_z3_path(order=3), q_dot_max=V_PAPER, q_ddot_max=A_PAPER, jerk=20.0, gridpoints=20,
               motor_torque_rate_max=R)


def test_cli_force_rate_max_without_jerk_exits_2(tmp_path, capsys):
    rc = cli.main(["retime", "--q-dot-max", "0.2", "--q-ddot-max", "1.6", "--force-rate-max", "1000", "--no-plots",
                   "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert rc == 2 and err.strip() == "parakin retime: error: --force-rate-max applies with --jerk"
    assert not (tmp_path / "x").exists()
