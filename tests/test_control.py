"""The closed-loop simulation (parakin.control) against independent checks.

* RK4 against SciPy's solve_ivp (DOP853 at rtol 1e-12) on the same equations of motion,
  and its order: halving the step divides the error by ~16.
* Energy by Lagrange's kinetic and potential energies (tests/_lagrange.py, CasADi AD of the
  bodies' energies, no screws): constant without gravity and actuation to the integrator's
  order; with gravity, the actuators' work (exact for forces held constant over each
  control period: sum of force . delta q) equals the change of T + V.
* Round trip: inverse_dynamics at the simulated states and accelerations returns the
  applied forces (1e-10).
* Computed torque on the Sprint Z3: with the exact model the error is the zero-order
  hold's, O(1 / control rate), the integrator converged; with the model's inertia 1.1 x
  the plant's, the error follows the second-order error dynamics the gains predict.
"""

from __future__ import annotations

import _lagrange
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from parakin.analysis.trajectory import SPRINT_Z3_MOTION
from parakin.control.computed_torque import gains
from parakin.control.plant import rk4_step
from parakin.control.simulation import simulate
from parakin.errors import SimulationError
from parakin.mechanism import get

MECH = get("prs3")


def _start():
    tr = SPRINT_Z3_MOTION.sample(np.array([1.0]))  # cruising: psi_dot = 1.47 rad/s
    g, gd = tr.g[0], tr.g_dot[0]
    return g, MECH.inverse_kinematics(g), MECH.inverse_velocity(g, gd)


def _integrate(plant, q, qd, force, dt, n):
    for _ in range(n):
        q, qd = rk4_step(plant, q, qd, force, dt)
    return q, qd


def test_rk4_agrees_with_solve_ivp_to_its_order():
    g0, q0, qd0 = _start()
    force = MECH.inverse_dynamics(g0, np.zeros(3), np.zeros(3)).force + [40.0, -25.0, 10.0]  # (holds, plus a push)
    T = 0.1
    ref_plant = MECH.bind("forward_dynamics", g0=g0)

    def rhs(_t, x):
        return np.concatenate([x[3:], ref_plant.accelerations(x[:3], x[3:], force)[0]])

    ref = solve_ivp(rhs, (0, T), np.concatenate([q0, qd0]), method="DOP853", rtol=1e-12, atol=1e-14).y[:, -1]
    errs = []
    for n in (25, 50):
        q, qd = _integrate(MECH.bind("forward_dynamics", g0=g0), q0, qd0, force, T / n, n)
        errs.append(np.abs(np.concatenate([q, qd]) - ref).max())
    # global error C dt^4: the ratio is 16 up to the next order (and solve_ivp's ~1e-12)
    assert 12 < errs[0] / errs[1] < 20, errs
    assert errs[1] < 1e-8


def _energy(g, gd, pi, gravity):
    z = np.zeros_like(g)
    out = _lagrange.evaluate("prs3", g, gd, z, pi, gravity, np.zeros(6))
    return out["T"][:, 0], out["V"][:, 0]


def test_energy_is_conserved_to_the_integrators_order():
    """No gravity, no actuation: T(t) constant; its drift falls by ~16 when the step halves."""
    g0, q0, qd0 = _start()
    pi = MECH.inertial_parameters()
    T0 = _energy(g0[None], MECH.forward_dynamics(q0, qd0, np.zeros(3), g0=g0).g_dot[None], pi, np.zeros(3))[0][0]
    drift = []
    for n in (20, 40):
        plant = MECH.bind("forward_dynamics", gravity=np.zeros(3), g0=g0)
        q, qd = _integrate(plant, q0, qd0, np.zeros(3), 0.2 / n, n)
        g = plant.pose(q)
        drift.append(abs(_energy(g[None], plant.pose_rates(g, qd)[None], pi, np.zeros(3))[0][0] - T0) / T0)
    assert 12 < drift[0] / drift[1] < 20, drift
    assert drift[1] < 1e-7


@pytest.fixture(scope="module")
def sprint():
    """0.3 s of the Sprint Z3 cycle (the acceleration ramp and cruise) under computed torque."""
    return simulate(MECH, SPRINT_Z3_MOTION, 0.3, integration_rate=2000)


def test_work_energy_balance_with_gravity(sprint):
    s = sprint
    pi = MECH.inertial_parameters()
    T, V = _energy(s.g, s.g_dot, pi, np.array(MECH.spec.gravity))
    work = np.cumsum(np.einsum("ni,ni->n", s.force[:-1], np.diff(s.q, axis=0)))  # exact for held forces
    dE = (T + V)[1:] - (T + V)[0]
    # the RK4 error at 2 kHz is ~1e-12 of the state here; energies ~100 J
    assert np.abs(work - dE).max() < 1e-8 * np.abs(T + V).max()


def test_inverse_dynamics_of_the_simulated_motion_returns_the_forces(sprint):
    s = sprint
    plant = MECH.bind("forward_dynamics", g0=s.g[0])
    for k in range(0, len(s.t), 37):
        _, g, gd, gdd = plant.accelerations(s.q[k], s.q_dot[k], s.force[k])
        back = MECH.inverse_dynamics(g, gd, gdd).force
        assert np.abs(back - s.force[k]).max() < 1e-10 * np.abs(s.force[k]).max()


def test_exact_model_error_is_the_zero_order_holds(sprint):
    """The error is O(1 / control rate) (ratio 2 for twice the rate) and does not change
    with the integration rate (the integrator has converged: < 1e-10 m)."""
    e1 = np.abs(sprint.q - sprint.q_ref).max()
    finer = simulate(MECH, SPRINT_Z3_MOTION, 0.3, integration_rate=4000)
    assert np.abs(finer.q - sprint.q).max() < 1e-10
    twice = simulate(MECH, SPRINT_Z3_MOTION, 0.3, control_rate=2000, integration_rate=2000)
    e2 = np.abs(twice.q - twice.q_ref).max()
    assert 1.9 < e1 / e2 < 2.1 and e1 < 5e-6, (e1, e2)
    assert not sprint.saturated.any()


def test_mismatch_error_follows_the_gains(sprint):
    """Model inertia s = 1.1 x the plant's: e'' + s K_d e' + s K_p e = -(s - 1) M^-1 force_ref
    (module docstring of parakin.control.computed_torque), forced by the reference's
    inverse dynamics; integrated by solve_ivp.  The simulated error minus the exact model's
    (which removes the zero-order hold's) matches to 2% of its peak: the neglected terms are
    O(e) changes of M and h (e ~ 3e-4 m against lengths ~0.5 m) and the hold's interaction."""
    s_factor = 1.1
    sim = simulate(MECH, SPRINT_Z3_MOTION, 0.3, integration_rate=2000, mismatch=s_factor)
    e_sim = (sim.q_ref - sim.q) - (sprint.q_ref - sprint.q)
    Kp, Kd = gains(10.0, 1.0)
    tr = SPRINT_Z3_MOTION.sample(sim.t)
    F = MECH.inverse_dynamics(tr.g, tr.g_dot, tr.g_ddot).force
    r = -(s_factor - 1) * np.linalg.solve(MECH.mass_matrix(tr.g), F[..., None])[..., 0]

    def rhs(t, x):
        forcing = np.array([np.interp(t, sim.t, r[:, i]) for i in range(3)])
        return np.concatenate([x[3:], forcing - s_factor * (Kd * x[3:] + Kp * x[:3])])

    pred = solve_ivp(rhs, (0, sim.t[-1]), np.zeros(6), t_eval=sim.t, rtol=1e-10, atol=1e-14, max_step=1e-3).y[:3].T
    peak = np.abs(pred).max()
    assert peak > 1e-4  # (a real error to predict: gravity alone gives ~0.1 * 400 N / (55 kg * 4300 / s^2))
    assert np.abs(e_sim - pred).max() < 0.02 * peak


def test_a_python_controller_saturation_and_noise():
    pose = np.array([0.2, 0.3, 0.62])
    hold = MECH.inverse_dynamics(pose, np.zeros(3), np.zeros(3)).force
    seen = []

    def pd(t, q, q_dot):
        seen.append(t)
        return hold + 2e4 * (MECH.inverse_kinematics(pose) - q) - 500 * q_dot

    s = simulate(MECH, lambda t: (np.tile(pose, (len(t), 1)), np.zeros((len(t), 3)), np.zeros((len(t), 3))),
                 0.05, controller=pd, integration_rate=2000, force_limit=350.0, noise=(1e-6, 1e-4), seed=1)
    assert seen[:3] == [0.0, 0.001, 0.002] and len(s.t) == 51
    assert s.saturated.any() and np.abs(s.force).max() <= 350.0
    assert np.array_equal(s.force, np.clip(s.command, -350, 350))
    with pytest.raises(SimulationError, match="singular chart"):  # (theta = 0: (psi, theta, z) is singular)
        simulate(MECH, lambda t: (np.tile(MECH.home_pose, (len(t), 1)),) + (np.zeros((len(t), 3)),) * 2, 0.01,
                 controller=pd, integration_rate=1000)
    with pytest.raises(SimulationError, match="the controller must return 3 finite forces"):
        simulate(MECH, SPRINT_Z3_MOTION, 0.01, controller=lambda t, q, qd: np.zeros(2), integration_rate=1000)
    with pytest.raises(ValueError, match="integration_rate / control_rate must be an integer"):
        simulate(MECH, SPRINT_Z3_MOTION, 0.01, integration_rate=1500)


def test_cli_control_writes_the_tracking_csv_and_summary(tmp_path, capsys):
    """`parakin control` in-process (0.2 s of the preset, RK4 at 2 kHz, no figures): the CSV's
    columns are the simulation's (read back and compared with a direct simulate), the summary's
    peaks are the CSV's, the refusals are one line."""
    import json

    from parakin.cli.app import main

    out = tmp_path / "c"
    assert main(["control", "--duration", "0.2", "--integration-rate", "2000", "--mismatch", "1.1",
                 "--force-limit", "530", "--length-unit", "mm", "--no-plots", "--quiet", "--out", str(out)]) == 0
    head = (out / "control.csv").read_text().splitlines()[0].split(",")
    data = np.loadtxt(out / "control.csv", delimiter=",", skiprows=1)
    sim = simulate(MECH, SPRINT_Z3_MOTION, 0.2, integration_rate=2000, mismatch=1.1, force_limit=530.0,
                   tool_point=(0.0, 0.0, 0.2))
    col = {name: data[:, i] for i, name in enumerate(head)}
    assert np.array_equal(col["t [s]"], sim.t) and len(sim.t) == 201
    assert np.allclose(col["e_q1 [mm]"], (sim.q_ref - sim.q)[:, 0] * 1e3, rtol=1e-12, atol=1e-15)
    for j in range(3):
        assert np.array_equal(col[f"saturated{j + 1}"] > 0, sim.saturated[:, j])
    assert sim.saturated.any()
    assert np.allclose(col["e_tool_z [mm]"], (sim.tool - sim.tool_ref)[:, 2] * 1e3, rtol=1e-12, atol=1e-15)
    assert "motor_torque3 [N m]" in head
    info = json.loads((out / "summary.json").read_text())
    assert np.allclose(info["peak_error"], np.abs(sim.q_ref - sim.q).max(axis=0) * 1e3, rtol=1e-12)
    assert "tool tip: peak" in capsys.readouterr().out
    assert main(["control", "--integration-rate", "1500", "--out", str(tmp_path / "d"), "--quiet"]) == 2
    assert "integration_rate / control_rate must be an integer" in capsys.readouterr().err
    assert main(["control", "--mismatch", "wheel=1.1", "--out", str(tmp_path / "d"), "--quiet"]) == 2
    assert "unknown body 'wheel'" in capsys.readouterr().err
    assert not (tmp_path / "d").exists()


def test_the_c_loop_is_the_python_loop():
    """The built-in controller's loop in C (parakin.control.c_core) and in Python over the bound
    kernels: the same steps, different rounding (its own 3 x 3 solves): 1e-12 of each record's
    scale, with mismatch, noise and saturation."""
    kw = dict(integration_rate=2000, mismatch={"platform": 1.2, "rod 2": 0.8}, force_limit=530.0,
              noise=(1e-6, 1e-4), seed=3)
    c = simulate(MECH, SPRINT_Z3_MOTION, 0.2, **kw)
    py = simulate(MECH, SPRINT_Z3_MOTION, 0.2, loop="python", **kw)
    assert c.saturated.any() and np.array_equal(c.saturated, py.saturated)
    for name in ("q", "q_dot", "q_ddot", "g", "g_dot", "command", "force", "tool"):
        a, b = getattr(c, name), getattr(py, name)
        assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max(), name
    # another description (revolute actuators, no periodic coordinate), its default path
    from parakin.analysis.default_paths import default_path

    delta = get("delta")
    c, py = (simulate(delta, default_path(delta.key), 0.1, integration_rate=2000, mismatch=1.1, loop=lp)
             for lp in ("c", "python"))
    assert np.abs(c.q - py.q).max() <= 1e-12 * np.abs(py.q).max()


def test_where_the_c_loop_stops_the_python_loop_says_why():
    """Saturated at 340 N the head falls behind and a slider reaches its stroke at ~0.46 s: the C
    loop stops there, the Python loop raises the joint-limit error with the time."""
    with pytest.raises(SimulationError, match=r"at t = 0\.4\d* s .*stroke"):
        simulate(MECH, SPRINT_Z3_MOTION, 0.5, integration_rate=1000, mismatch=1.1, force_limit=340.0)


def test_cli_control_labels_revolute_forces_in_newton_metres_and_refuses_a_description_without_bodies(
        tmp_path, capsys):
    """The Delta's actuators are revolute: its force columns are [N m] (they were all [N]); a
    description without bodies is one line, not an internal 'no generated evaluator' message."""
    from parakin.cli.app import main
    from parakin.mechanisms import load

    out = tmp_path / "d"
    assert main(["control", "--mechanism", "delta", "--duration", "0.02", "--integration-rate", "2000",
                 "--no-plots", "--quiet", "--out", str(out)]) == 0
    head = (out / "control.csv").read_text().splitlines()[0].split(",")
    assert "force1 [N m]" in head and "command3 [N m]" in head and not any(h.endswith(" [N]") for h in head)
    text = load("prs3").text
    cut = text.index("[platform]")
    bare = text[:cut] + text[text.index("[[parameters]]"):]
    bare = "\n".join(ln for ln in bare.split("\n"))
    start = bare.index("# Moving links of each limb")
    end = bare.index("# Joint limits")
    path = tmp_path / "nobodies.toml"
    path.write_text(bare[:start] + bare[end:])
    assert main(["control", "--mechanism", str(path), "--quiet", "--out", str(tmp_path / "n")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "declares no bodies" in err, err
    # and parakin stiffness asked for frequencies of it says why there are none (it left them out silently)
    assert main(["stiffness", "--mechanism", str(path), "--pose", "0,0,0.645", "--modes"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no natural frequencies" in err, err


def test_the_control_page_s_command_runs(tmp_path, capsys):
    """docs/control.md's command line as printed (a 2.0 N m motor limit there saturated the first
    actuator and the run stopped at a joint limit: found by a reviewer)."""
    import re
    import shlex
    from pathlib import Path

    from parakin.cli.app import main

    page = (Path(__file__).resolve().parents[1] / "docs" / "control.md").read_text()
    block = re.search(r"```text\n(parakin control .*?)```", page, re.S).group(1)
    argv = shlex.split(block.replace("\\\n", " "))[1:]
    out = argv.index("--out")
    argv[out + 1] = str(tmp_path / argv[out + 1])
    assert main(argv) == 0, capsys.readouterr().err
    assert (tmp_path / "results_control" / "control.csv").is_file()
