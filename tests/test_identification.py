"""Identification (parakin.identification): base parameters against an independent model's rank,
recovery of known parameters from simulated noisy data, friction, the consistent SDP estimate,
measured CSV files, and ``parakin identify``."""

from __future__ import annotations

import json

import _identification_data as sim
import _lagrange
import casadi as ca
import numpy as np
import pytest

import parakin
from parakin.cli import main
from parakin.dynamics.inertia import body_inertia, body_parameters
from parakin.identification.base import base_parameters, standard_names
from parakin.identification.consistent import pseudo_inertia
from parakin.identification.data import Measurement, filtered_derivatives
from parakin.identification.estimate import IdentificationError, least_squares
from parakin.identification.friction import friction_regressor
from parakin.identification.run import identify, inertia_file_text, model_regressor
from parakin.identification.samples import workspace_samples

BUILTINS = ["prs3", "rps3", "tricept", "delta", "exechon"]


def _oracle_rank(name, n=60, seed=11, drop=()):
    """Numerical rank of the Lagrange oracle's regressor (CasADi AD of the energies, d force / d pi)
    over n valid samples, columns ``drop`` left out, unit-norm columns, the same 1e-8 tolerance
    (its singular values fall from 1e-3 to 1e-15 between the last kept and the first dropped)."""
    mech = parakin.get(name)
    F = _lagrange.lagrange(name)
    ng = len(mech.coordinates)
    g, gd, gdd = (ca.SX.sym(s, ng) for s in "abc")
    pi = ca.SX.sym("pi", F.size1_in(3))
    force = F(g, gd, gdd, pi, ca.DM(sim.GRAVITY), ca.DM.zeros(6))[0]
    J = ca.Function("J", [g, gd, gdd], [ca.jacobian(force, pi)])
    G, GD, GDD, _ = workspace_samples(mech, n, seed=seed)  # (the samples only; the rank is the oracle's)
    Y = np.stack([np.asarray(J(G[i], GD[i], GDD[i]).full()) for i in range(n)]).reshape(-1, pi.size1())
    Y = np.delete(Y, list(drop), axis=1)
    norms = np.linalg.norm(Y, axis=0)
    A = Y[:, norms > 1e-10 * norms.max()] / norms[norms > 1e-10 * norms.max()]
    s = np.linalg.svd(A, compute_uv=False)
    return int(np.sum(s > 1e-8 * s[0]))


@pytest.mark.parametrize("name", BUILTINS)
def test_base_parameter_count_is_the_rank_of_the_lagrange_oracle(name):
    """Counts: prs3 19, rps3 25, tricept 49, delta 34, exechon 39 (the oracle's rank, an independent
    model: energies of the body frames, no screws or Newton-Euler)."""
    base = base_parameters(parakin.get(name), samples=60)
    assert base.count == _oracle_rank(name)
    assert base.gap > 1e6  # the rank is decided by a clear gap (measured 1e13 to 7e14)


@pytest.mark.parametrize("name", ["prs3", "delta"])
def test_count_does_not_depend_on_the_samples(name):
    mech = parakin.get(name)
    counts = {base_parameters(mech, samples=50, seed=s).count for s in (1, 2, 3)}
    assert len(counts) == 1


def test_base_regressor_gives_the_inverse_dynamics_forces():
    """force = Y_b pi_b at samples the base was not computed from, against inverse_dynamics."""
    mech = parakin.get("tricept")
    base = base_parameters(mech, samples=50)
    g, gd, gdd, Y = workspace_samples(mech, 20, seed=99)
    pi = mech.inertial_parameters()
    force = np.asarray(mech.inverse_dynamics(g, gd, gdd, gravity=sim.GRAVITY).force)
    # rounding of sums of terms of size |Y| |pi|: 1e-12 relative to the largest force
    np.testing.assert_allclose(base.regressor(Y) @ base.values(pi), force, rtol=0, atol=1e-12 * np.abs(force).max())
    assert base.names[0] and len(base.names) == base.count


def test_massless_bodies_and_known_parameters_drop_the_count():
    """Rods of mass 0 (neglected links) leave their 10 columns out: the count drops to the oracle's
    rank without those columns."""
    mech = parakin.get("prs3")
    rods = [k for k, b in enumerate(mech.body_names) if b.startswith("rod")]
    massless = {mech.body_names[k]: {"mass": 0.0, "com": [0, 0, 0], "inertia": {"diag": [0, 0, 0]}} for k in rods}
    base = base_parameters(mech, samples=60, inertia=massless)
    drop = [10 * k + j for k in rods for j in range(10)]
    assert base.count == _oracle_rank("prs3", drop=drop) < base_parameters(mech, samples=60).count
    names = standard_names(mech.body_names)
    known = base_parameters(mech, samples=60, known=[names[k] for k in drop])
    assert known.count == base.count and known.known == tuple(drop)


def test_friction_columns():
    """Against the formula written out (tests/_identification_data.py)."""
    qd = np.array([[0.01, -0.002, 0.0], [-0.3, 1e-4, 2.0]])
    Y = friction_regressor(qd, width=sim.WIDTH)
    phi = np.tile(sim.FRICTION, 3)
    Fc, Fv, F0 = sim.FRICTION
    np.testing.assert_allclose(Y @ phi, Fc * np.tanh(qd / sim.WIDTH) + Fv * qd + F0, rtol=1e-15, atol=1e-13)
    assert Y[0, 0, 3:].tolist() == [0.0] * 6  # actuator 1's row has only its own terms


def _truth(mech, base):
    return np.concatenate([base.values(mech.inertial_parameters()), np.tile(sim.FRICTION, mech.f)])


def test_noise_free_data_give_the_truth():
    """Through the whole path (forward kinematics of q, rates through J_q): 1e-9 relative."""
    mech = parakin.get("prs3")
    base = base_parameters(mech, samples=60)
    t, g, gd, gdd = sim.motion(mech, n=300)
    m = mech.motion(g, gd, gdd)
    F = sim.forces(mech, g, gd, gdd, m.q_a_dot)
    ident = identify(Measurement(t, m.q, m.q_a_dot, m.q_a_ddot, F, "force"), mech, base=base, width=sim.WIDTH)
    truth = _truth(mech, base)
    # measured 1e-11: pose errors of 1e-14 (forward kinematics' tolerance) times the condition number
    assert np.linalg.norm(ident.estimate.theta - truth) <= 1e-9 * np.linalg.norm(truth)


def test_recovery_statistics_over_200_seeds():
    """Gaussian noise of known standard deviation per actuator: WLS estimates within 3 sigma of the
    truth in >= 99% of the cases (99.73% expected), and the reported standard deviations match the
    spread of the 200 estimates within 20% (the spread's own sampling error is 5%: 1/sqrt(2 x 200))."""
    mech = parakin.get("prs3")
    base = base_parameters(mech, samples=60)
    t, g, gd, gdd = sim.motion(mech, n=200)
    m = mech.motion(g, gd, gdd)
    W = model_regressor(mech, base, g, gd, gdd, m.q_a_dot, m.q_a_ddot, width=sim.WIDTH, gravity=sim.GRAVITY)
    truth = _truth(mech, base)
    exact = sim.forces(mech, g, gd, gdd, m.q_a_dot)  # the forces from inverse dynamics, not from W
    sigma = np.array([0.5, 1.0, 2.0])  # N per actuator
    noisy = exact + sigma * np.random.default_rng(2026).standard_normal((200,) + exact.shape)
    r = least_squares(W, noisy)  # the 200 data sets at once (a batch of QRs)
    est, std = r.theta, r.std
    inside = np.abs(est - truth) <= 3 * std
    assert inside.mean() >= 0.99
    ratio = est.std(axis=0) / std.mean(axis=0)
    assert np.all((ratio > 0.8) & (ratio < 1.2)), ratio


def test_unexcited_data_are_refused():
    mech = parakin.get("prs3")
    base = base_parameters(mech, samples=60)
    t, g, gd, gdd = sim.motion(mech, n=50)
    g[:] = g[0]
    gd[:] = 0
    gdd[:] = 0
    W = model_regressor(mech, base, g, gd, gdd, np.zeros((50, 3)), np.zeros((50, 3)), width=sim.WIDTH)
    with pytest.raises(IdentificationError, match="do not excite|no effect"):
        least_squares(W, np.ones((50, 3)))


def _fat_inertia(mech):
    """Standard parameters well inside the physical cone: the description's masses and centres of
    mass, each body's inertia about its com that of a solid about a tenth of the mechanism's size
    (principal moments m L^2 (1, 1.2, 1.4) / 100: far from the triangle inequalities' boundary)."""
    L = mech.characteristic_length(mech.geometry_values("test", None))
    out = []
    for b in range(len(mech.body_names)):
        m, c, _ = body_inertia(mech.inertial_parameters()[10 * b:10 * b + 10])
        out.append(body_parameters(m, c, m * L**2 / 100 * np.diag([1.0, 1.2, 1.4])))
    return np.concatenate(out)


def test_consistent_estimate_satisfies_its_constraints_and_equals_least_squares_inside():
    """Data of parameters well inside the constraints (noise small against their margins: standard
    deviations of 1e-2 kg m^2 at most against pseudo-inertia eigenvalues of 1e-3 relative): the
    SDP's standard parameters have positive definite pseudo-inertias and give the least-squares
    base parameters (stage 1: equality constraints met to the solver's 1e-8 feasibility tolerance,
    measured 4e-6 of a standard deviation): 1e-3 of the standard deviations allowed."""
    pytest.importorskip("cvxpy")
    mech = parakin.get("prs3")
    base = base_parameters(mech, samples=60)
    pi = _fat_inertia(mech)
    t, g, gd, gdd = sim.motion(mech, n=200)
    m = mech.motion(g, gd, gdd)
    F = sim.forces(mech, g, gd, gdd, m.q_a_dot, pi) + 1e-5 * np.random.default_rng(1).standard_normal((200, 3))
    meas = Measurement(t, m.q, m.q_a_dot, m.q_a_ddot, F, "force")
    ls = identify(meas, mech, base=base, width=sim.WIDTH)
    sdp = identify(meas, mech, base=base, width=sim.WIDTH, standard=True)
    for b in range(len(mech.body_names)):
        assert np.linalg.eigvalsh(pseudo_inertia(sdp.standard[10 * b:10 * b + 10]))[0] > 0
    std = ls.estimate.std[:base.count]
    assert np.all(np.abs(base.values(sdp.standard) - ls.base_values) <= 1e-3 * std)
    assert '[bodies."platform"]' in inertia_file_text(sdp)


def test_consistent_estimate_of_noisy_data_is_physical():
    """Heavy noise: the nearest standard values are not physical, the SDP's are (and load)."""
    pytest.importorskip("cvxpy")
    mech = parakin.get("prs3")
    base = base_parameters(mech, samples=60)
    t, g, gd, gdd = sim.motion(mech, n=200)
    m = mech.motion(g, gd, gdd)
    F = sim.forces(mech, g, gd, gdd, m.q_a_dot) + 5.0 * np.random.default_rng(4).standard_normal((200, 3))
    meas = Measurement(t, m.q, m.q_a_dot, m.q_a_ddot, F, "force")
    with pytest.raises(IdentificationError, match="not physical"):
        inertia_file_text(identify(meas, mech, base=base, width=sim.WIDTH))
    sdp = identify(meas, mech, base=base, width=sim.WIDTH, standard=True)
    assert all(np.linalg.eigvalsh(pseudo_inertia(sdp.standard[10 * b:10 * b + 10]))[0] > 0
               for b in range(len(mech.body_names)))
    mech.inertial_parameters(sdp.standard)  # passes parakin's own inertia checks


def test_filtered_derivatives_of_a_slow_sine():
    """A 0.5 Hz sine at 200 Hz through the 20 Hz filter: the filter's gain at 0.5 Hz is 1 - 1e-11,
    fourth-order central differences err by (w h)^4 / 30 = 8e-11 relative, the filter's start-up
    1.5e-4 three cutoff periods in (measured): 3e-4 allowed away from the ends."""
    t = np.arange(0, 10, 0.005)
    w = 2 * np.pi * 0.5
    x = np.sin(w * t)[:, None]
    xf, xd, xdd, keep, how = filtered_derivatives(t, x)
    np.testing.assert_allclose(xd[keep, 0], w * np.cos(w * t[keep]), atol=3e-4 * w)
    np.testing.assert_allclose(xdd[keep, 0], -w**2 * np.sin(w * t[keep]), atol=3e-4 * w**2)
    assert "Butterworth" in how
    with pytest.raises(IdentificationError, match="uniformly"):
        filtered_derivatives(t * (1 + 0.01 * t), x)


def _write_csv(path, t, q, F):
    header = "t[s],q1[m],q2[m],q3[m],f1[N],f2[N],f3[N]"
    np.savetxt(path, np.column_stack([t, q, F]), delimiter=",", header=header, comments="", fmt="%.17g")


def test_cli_identify_writes_an_inertia_file_that_reproduces_the_forces(tmp_path, capsys):
    """A CSV of positions and forces (rates by the filter): the identified inertia file and friction
    predict the measured forces (residual RMS near the noise, 0.05 N; 3x allowed for the filter's
    bias at the ends and the model's)."""
    mech = parakin.get("prs3")
    t, g, gd, gdd = sim.motion(mech, n=1000, period=5.0)
    m = mech.motion(g, gd, gdd)
    F = sim.forces(mech, g, gd, gdd, m.q_a_dot) + 0.05 * np.random.default_rng(3).standard_normal((1000, 3))
    _write_csv(tmp_path / "data.csv", t, m.q, F)
    out = tmp_path / "out"
    assert main(["identify", str(tmp_path / "data.csv"), "--out", str(out), "--no-plots", "--standard"]) == 0
    assert "base parameters" in capsys.readouterr().out
    pi = mech.inertial_parameters(out / "identified_inertia.toml")  # loads and passes the inertia checks
    rigid = np.asarray(mech.inverse_dynamics(g, gd, gdd, gravity=sim.GRAVITY, inertia=pi).force)
    table = np.genfromtxt(out / "parameters.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    value = {str(n).strip('"'): v for n, v in zip(table["name"], table["value"])}
    fric = np.stack([value[f"F_c{i}"] * np.tanh(m.q_a_dot[:, i - 1] / sim.WIDTH) + value[f"F_v{i}"]
                     * m.q_a_dot[:, i - 1] + value[f"F_0{i}"] for i in (1, 2, 3)], axis=1)
    rms = np.sqrt(np.mean((rigid + fric - F)[50:-50] ** 2, axis=0))
    assert np.all(rms < 0.15), rms


def test_cli_identify_refuses_a_file_without_forces(tmp_path, capsys):
    (tmp_path / "d.csv").write_text("t,q1,q2,q3\n" + "".join(f"{i},0,0,0\n" for i in range(20)))
    assert main(["identify", str(tmp_path / "d.csv"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "f1..f3" in err[0]


def test_exciting_trajectory_stays_inside_the_limits_and_beats_a_random_one(tmp_path):
    """IPOPT on the exact gradients: inside the box, the joint limits and the rate limits on 10x the
    optimiser's samples, and better conditioned than the best random start (a random trajectory of
    the same length, inside the same limits) by at least 5x (measured 24x to 60x for the 3-PRS);
    its CSV is a trajectory ``parakin simulate`` reads."""
    from parakin.analysis.trajectory import read_trajectory_csv
    from parakin.identification.excitation import exciting_trajectory

    mech = parakin.get("prs3")
    base = base_parameters(mech, samples=60)
    ex = exciting_trajectory(mech, base=base, harmonics=3, samples=36, starts=2, max_iterations=60)
    assert ex.condition * 5 < ex.start_condition
    t = np.linspace(0, ex.period, 10 * ex.samples, endpoint=False)
    g, gd, gdd = ex.sample(t)
    box = np.array([[lo, hi] for _, lo, hi in mech.spec.workspace])
    assert np.all((g >= box[:, 0]) & (g <= box[:, 1]))
    assert np.all(np.asarray(mech.joint_limits(g, errors="mask").valid))
    amp = (box[:, 1] - box[:, 0]) / 4  # the default limits: the fastest harmonic at the start's amplitude
    w = 2 * np.pi / ex.period * 3
    assert np.all(np.abs(gd) <= amp * w) and np.all(np.abs(gdd) <= amp * w**2)
    # the sampled condition number is what it says (computed here from the regressor itself)
    g36, gd36, gdd36 = ex.sample(np.arange(36) * ex.period / 36)
    q_dot = np.asarray(mech.inverse_velocity(g36, gd36))
    Y = model_regressor(mech, base, g36, gd36, gdd36, q_dot, q_dot, gravity=sim.GRAVITY).reshape(36 * 3, -1)
    Yn = Y / np.linalg.norm(Y, axis=0)
    s = np.linalg.svd(Yn, compute_uv=False)
    assert s[0] / s[-1] == pytest.approx(ex.condition, rel=1e-9)
    path = tmp_path / "excite.csv"
    path.write_text(ex.csv_text(mech, dt=0.01))
    traj = read_trajectory_csv(path, coordinates=mech.coordinates, units=[c.unit for c in mech.spec.pose.coordinates])
    np.testing.assert_allclose(traj.g, ex.sample(traj.t)[0], rtol=0, atol=1e-15)


def test_design_simulate_identify_on_the_command_line(tmp_path, capsys):
    """The user's path: ``identify --design`` writes a trajectory, ``simulate`` its forces (no noise),
    ``identify`` the simulated CSV (forces read, motor torques ignored): the description's base
    parameters to 1e-9 relative (measured 1e-11) and residuals at rounding (1e-11 N)."""
    ex, sim_out, out = tmp_path / "ex", tmp_path / "sim", tmp_path / "id"
    assert main(["identify", "--design", "--harmonics", "3", "--samples", "36", "--starts", "1",
                 "--out", str(ex)]) == 0
    # no actuator limits unless given (the descriptions hold none): the summary says so and gives the
    # peaks, which are the design's (its Fourier series through inverse_velocity, on 10x its samples)
    assert "actuator rates: limits none given (--q-dot-max); peaks" in (ex / "summary.txt").read_text()
    design = json.loads((ex / "summary.json").read_text())["design"]
    assert design["q_dot_max"] is None and design["q_ddot_max"] is None
    from parakin.identification.excitation import fourier

    w, n = 2 * np.pi / design["period"], 10 * 36
    g, gd, _ = fourier(np.arange(n) * design["period"] / n, np.array(design["centre"]), np.array(design["a"]),
                       np.array(design["b"]), w)
    peak = np.abs(np.asarray(parakin.get("prs3").inverse_velocity(g, gd))).max(axis=0)
    np.testing.assert_allclose(design["q_dot_peak"], peak, rtol=1e-9)
    assert main(["simulate", "--trajectory", str(ex / "exciting_trajectory.csv"), "--out", str(sim_out),
                 "--no-plots"]) == 0
    assert main(["identify", str(sim_out / "trajectory.csv"), "--friction", "none", "--no-plots",
                 "--out", str(out)]) == 0
    capsys.readouterr()
    mech = parakin.get("prs3")
    summary = json.loads((out / "summary.json").read_text())
    value = {n: p["value"] for n, p in summary["parameters"].items()}
    base = base_parameters(mech)  # the command's own decomposition (its default samples)
    est = np.array([value[n] for n in base.names])
    truth = base.values(mech.inertial_parameters())
    assert np.linalg.norm(est - truth) <= 1e-9 * np.linalg.norm(truth)
    assert max(summary["residual_rms"].values()) < 1e-9


def test_currents_through_a_transmission_give_the_rotor_inertia():
    """Motor currents i = (k f + J_m q_ddot / k) / K_t (the rigid motor balance written out here, the
    lossless case of parakin.dynamics.motor), noise free: the base parameters, friction and the rotor
    inertias to 1e-9 relative.  Without the offset term: a vertical slider's rotor inertia J_m / k^2
    and its carriage's mass differ only by the carriage's weight, which an offset would absorb (the
    estimate is then refused as not excited)."""
    from parakin.dynamics.motor import Transmission

    mech = parakin.get("prs3")
    base = base_parameters(mech, samples=60)
    t, g, gd, gdd = sim.motion(mech, n=300)
    m = mech.motion(g, gd, gdd)
    tr = Transmission(lead=0.02, ratio=2.0, efficiency=1.0)
    k, kt, J = 0.02 / (2 * np.pi * 2.0), 0.4, np.array([1.2e-3, 1.5e-3, 0.9e-3])
    force = sim.forces(mech, g, gd, gdd, m.q_a_dot) - sim.FRICTION[2]  # no offset
    current = (k * force + J * m.q_a_ddot / k) / kt
    data = Measurement(t, m.q, m.q_a_dot, m.q_a_ddot, current, "current")
    ident = identify(data, mech, base=base, width=sim.WIDTH, transmission=tr, torque_constant=kt, rotor=True,
                     friction=("coulomb", "viscous"))
    fric = np.tile(sim.FRICTION[:2], 3)
    truth = np.concatenate([base.values(mech.inertial_parameters()), fric, J])
    assert ident.names[-3:] == ("J_m1", "J_m2", "J_m3")
    assert np.linalg.norm(ident.estimate.theta - truth) <= 1e-9 * np.linalg.norm(truth)
    np.testing.assert_allclose(ident.estimate.theta[-3:], J, rtol=1e-6)  # the small ones on their own
    with pytest.raises(IdentificationError, match="torque constant"):
        identify(data, mech, base=base, transmission=tr)
    with pytest.raises(IdentificationError, match="do not excite"):  # the offsets with the rotors
        identify(data, mech, base=base, transmission=tr, torque_constant=kt, rotor=True)


def test_sizes_are_checked_against_the_memory_budget(monkeypatch):
    """The regressors of a long record and a large sample count are refused in one line first."""
    from parakin.errors import MemoryBudgetError

    mech = parakin.get("prs3")
    monkeypatch.setenv("PARAKIN_MAX_MEMORY", "1M")  # the smallest budget: 1 MiB
    t, g, gd, gdd = sim.motion(mech, n=300)
    m = mech.motion(g, gd, gdd)
    with pytest.raises(MemoryBudgetError, match="identification from 300 samples"):
        identify(Measurement(t, m.q, m.q_a_dot, m.q_a_ddot, np.zeros((300, 3)), "force"), mech)
    with pytest.raises(MemoryBudgetError, match="regressor of 100000 samples"):
        workspace_samples(mech, 100_000)


def test_cli_without_standard_keeps_the_estimates_when_the_nearest_values_are_not_physical(tmp_path, capsys):
    """Heavy noise: the estimates, the table and the summary are written; the inertia file is not
    (it would not load), and the summary says why and what to ask for."""
    mech = parakin.get("prs3")
    t, g, gd, gdd = sim.motion(mech, n=400, period=5.0)
    m = mech.motion(g, gd, gdd)
    F = sim.forces(mech, g, gd, gdd, m.q_a_dot) + 5.0 * np.random.default_rng(4).standard_normal((400, 3))
    _write_csv(tmp_path / "data.csv", t, m.q, F)
    out = tmp_path / "out"
    assert main(["identify", str(tmp_path / "data.csv"), "--out", str(out), "--no-plots"]) == 0
    assert "--standard" in capsys.readouterr().out
    assert (out / "parameters.csv").is_file() and not (out / "identified_inertia.toml").exists()
    assert "not written" in json.loads((out / "summary.json").read_text())["inertia_file"]


def test_exciting_trajectory_under_actuator_limits():
    """Limits of the actuators' rates and accelerations (a drive's), checked on 10x the samples through
    parakin's inverse kinematics of the motion (inverse_velocity, inverse_acceleration)."""
    from parakin.identification.excitation import exciting_trajectory

    mech = parakin.get("prs3")
    base = base_parameters(mech, samples=60)
    ex = exciting_trajectory(mech, base=base, harmonics=3, samples=36, starts=1, max_iterations=60,
                             q_dot_max=0.05, q_ddot_max=0.1)
    t = np.linspace(0, ex.period, 10 * ex.samples, endpoint=False)
    m = mech.motion(*ex.sample(t))
    assert np.abs(m.q_a_dot).max() <= 0.05 and np.abs(m.q_a_ddot).max() <= 0.1
    assert ex.condition < ex.start_condition


def test_a_huge_harmonics_count_is_refused_before_building_the_problem(capsys):
    """``--harmonics 100000`` grew to 4.3 GB and ran on for minutes (a reviewer's find): one line now."""
    from parakin.cli.app import main
    from parakin.identification.excitation import exciting_trajectory

    with pytest.raises(ValueError, match="harmonics must be at most 50"):
        exciting_trajectory(parakin.get("prs3"), harmonics=100_000)
    assert main(["identify", "--design", "--harmonics", "100000", "--mechanism", "prs3", "--out", "unused"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "harmonics must be at most 50" in err, err
