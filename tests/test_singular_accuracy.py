"""No silently wrong numbers near singularities (issue 11, item 3).

Every public evaluator that divides by a transmission measure or inverts J
must either return values within the accuracy contract of
:mod:`parakin.mechanism` -- ``|y - y*| <= 1e-6 |y*| + 1e-12`` per output
vector, 2-norms, SI units -- or raise ``SingularConfigurationError`` (NaN with
``errors='mask'``).  y* comes from 100-digit mpmath (tests/_mp_oracle.py): the
closed-form inverse kinematics and pose maps differentiated along the path
(q, q_a_dot, q_a_ddot, J_q, twist, acceleration, and the forward twist and
accelerator solved from given actuator rates), and, for J, H and the limb
joint rates and accelerations, which have no closed form independent of the
screws, the generated formulas themselves evaluated without rounding.

Sweeps approach one singular pose of each kind per mechanism, at distances
10^-1 ... 10^-10 in the swept coordinate (half decades):

* 3-PRS reach/actuation: psi = 0, z = 0.645 m, theta -> 1.84765 rad (rod
  cosine c = s1.s3 -> 0, pivot ratio p ~ 0.3 c);
* 3-PRS constraint singularity: psi = 0.75921822, theta -> 1.13501 (p -> 0,
  c ~ 0.88): J_c loses rank;
* 3-RPS: psi = 0.3, z = 0.45, theta -> 1.57213 (p -> 0; its leg-length
  actuators have no transmission singularity in reach);
* Tricept: theta2 = 0, rho = 0.6, theta1 -> 1.61248 (p -> 0).

Two kinds of rates at each pose: a motion of the platform (g_dot, g_ddot of
order 1, so q_a_dot grows like 1/c near a limb singularity; the forward
evaluators then get the consistent q_a_dot, q_a_ddot: the hard case) and
arbitrary actuator rates and accelerations of order 1.

Measured (numpy backend; ``pytest -s`` prints them): the measure -- c for the
explicit evaluators (no J^+), p for those through J^+ -- at which the true
error first exceeds 1e-6 on the half-decade grid, and the smallest measure at
which values are still returned with the default singularity_tol (1e-4):

==================  =====================================  ====================
sweep               error > 1e-6 first at                  returned down to
==================  =====================================  ====================
prs3 reach          q_a_ddot c = 1.2e-5; forward            c = 1.2e-4 (tol);
                    accelerator (motion) p = 2e-4; the      accelerator p = 1.2e-3
                    rest (q_a_dot, J, H, limb ...) never
                    above p = 3.6e-6
prs3 constraint     forward twist, limb rates (motion)      p = 3.2e-4;
                    p = 3.2e-5; accelerator, limb           p = 1e-2
                    accelerations (motion) p = 1e-3;
                    H p = 1e-9
rps3 pivot          twist, limb rates (motion) p = 1.6e-5;  p = 1.6e-4;
                    accelerator, limb accelerations         p = 5e-3
                    (motion) p = 5e-4; H, arbitrary
                    rates p <= 1.6e-9
tricept pivot       twist p = 3.9e-6, limb rates p = 1.2e-5 p = 1.2e-4;
                    (motion); accelerator p = 1.2e-4, limb  p = 1.2e-3
                    accelerations p = 3.9e-4 (motion)
==================  =====================================  ====================

The old policy (p > 1e-4 for everything through J^+) returned forward
accelerations of a platform motion up to p = 1e-3 with errors above 1e-6
(8% at p = 1.8e-4 on the 3-PRS, the issue's case).
"""

from __future__ import annotations

import math

import _mp_oracle as O
import numpy as np
import pytest

from parakin import SingularConfigurationError
from parakin.mechanism import ACCURACY_ATOL, ACCURACY_RTOL, DEFAULT_SINGULARITY_TOL, Mechanism

# (mechanism, kind, the fixed coordinates with None at the swept one, singular value)
SWEEPS = [
    ("prs3", "reach", [0.0, None, 0.645], 1.8476529546432756),
    ("prs3", "constraint", [0.75921822, None, 0.645], 1.1350109030441504),
    ("rps3", "pivot", [0.3, None, 0.45], 1.5721349046159516),
    ("tricept", "pivot", [None, 0.0, 0.6], 1.6124750277662872),
]
DISTANCES = [10.0 ** (-k / 2) for k in range(2, 21)]
RATES = {  # (g_dot, g_ddot) of the platform motion
    "prs3": ([1.466, 0.4, 0.1], [11.96, -2.0, 0.5]),
    "rps3": ([1.466, 0.4, 0.1], [11.96, -2.0, 0.5]),
    "tricept": ([0.4, 0.3, 0.1], [2.0, -1.0, 0.5]),
}
Q_DOT, Q_DDOT = np.array([0.1, -0.2, 0.05]), np.array([1.0, 0.5, -0.3])  # arbitrary actuator inputs


def _within(got, exact) -> bool:
    return bool(np.linalg.norm(np.ravel(got) - np.ravel(exact))
                <= ACCURACY_RTOL * np.linalg.norm(np.ravel(exact)) + ACCURACY_ATOL)


def _rel(got, exact) -> float:
    return float(np.linalg.norm(np.ravel(got) - np.ravel(exact)) / np.linalg.norm(np.ravel(exact)))


def _cases(m: Mechanism, g):
    """(label, call with errors='mask' -> Masked, exact value, raw double value) for every
    output of every checked evaluator at pose g."""
    geo = m.default_geometry.as_tuple()
    gd, gdd = (np.array(x) for x in RATES[m.name])
    inv = O.inverse(m.name, g, gd, gdd, geo)
    qd, qdd = inv["q_a_dot"], inv["q_a_ddot"]  # the motion's actuator rates, rounded once
    fwd = O.forward(m.name, g, qd, qdd, geo)
    fwd1 = O.forward(m.name, g, Q_DOT, Q_DDOT, geo)
    with O.mp.workdps(O.DPS):
        gm = [O.mp.mpf(float(x)) for x in g]
        Jq = O.actuator_jacobian(m.name, gm, [O.mp.mpf(x) for x in geo])
        Jq = np.array([[float(Jq[i, k]) for k in range(3)] for i in range(3)])
    gen = lambda ev, **inputs: O.generated(m.name, ev, dict(g=g, **inputs), geo)  # noqa: E731
    cases = [
        ("q_a_dot", lambda **k: m.inverse_velocity(g, gd, **k), qd),
        ("q_a_ddot", lambda **k: m.inverse_acceleration(g, gd, gdd, **k), qdd),
        ("J_q", lambda **k: m.actuator_jacobian(g, **k), Jq),
        ("J", lambda **k: m.jacobian(g, **k), gen("jacobian")["J"]),
        ("H", lambda **k: m.hessian(g, **k), gen("hessian")["H"]),
        ("forward twist (motion)", lambda **k: m.forward_velocity(g, qd, **k), fwd["twist"]),
        ("forward accelerator (motion)", lambda **k: m.forward_accelerator(g, qd, qdd, **k), fwd["accelerator"]),
        ("forward twist", lambda **k: m.forward_velocity(g, Q_DOT, **k), fwd1["twist"]),
        ("forward accelerator", lambda **k: m.forward_accelerator(g, Q_DOT, Q_DDOT, **k), fwd1["accelerator"]),
        ("limb rates (motion)", lambda **k: m.limb_joint_rates(g, qd, **k),
         gen("limb_joint_rates", q_a_dot=qd)["theta_dot"]),
        ("limb accelerations (motion)", lambda **k: m.limb_joint_accelerations(g, qd, qdd, **k),
         gen("limb_joint_accelerations", q_a_dot=qd, q_a_ddot=qdd)["theta_ddot"]),
        ("limb accelerations", lambda **k: m.limb_joint_accelerations(g, Q_DOT, Q_DDOT, **k),
         gen("limb_joint_accelerations", q_a_dot=Q_DOT, q_a_ddot=Q_DDOT)["theta_ddot"]),
    ]
    for port, key in (("q", "q"), ("q_a_dot", "q_a_dot"), ("q_a_ddot", "q_a_ddot"), ("twist", "twist"),
                      ("acceleration", "acceleration")):
        cases.append((f"motion.{port}",
                      lambda port=port, **k: _motion_port(m.motion(g, gd, gdd, **k), port), inv[key]))
    out = []
    for label, call, exact in cases:
        # (limits=False: the sweeps go to the reach and constraint singularities, beyond the example
        # joint limits; accuracy is what they test, the limits have tests of their own)
        alone = call(errors="mask", singularity_tol=0.0, backend="numpy", limits=False)  # the estimate alone decides
        raw = alone.value if np.all(alone.valid) else _unchecked(m, label, g, gd, gdd, qd, qdd)
        out.append((label, call, exact, raw, alone))
    return out


EXPLICIT = ("q_a_dot", "q_a_ddot", "J_q", "J", "motion.")  # no J^+: their measure is the transmission


def _motion_port(res, port):
    from parakin.mechanism import Masked
    if isinstance(res, Masked):
        return Masked(getattr(res.value, port), res.valid)
    return getattr(res, port)


def _unchecked(m, label, g, gd, gdd, qd, qdd):
    """The double value without any check (the estimate may reject even at tol 0)."""
    from parakin.runtime import evaluators as ev
    geo = m.default_geometry.as_tuple()
    a = lambda x: np.asarray(x, float).reshape(1, -1)  # noqa: E731
    table = {
        "q_a_dot": ("inverse_velocity", dict(g=a(g), g_dot=a(gd)), "q_a_dot"),
        "q_a_ddot": ("inverse_acceleration", dict(g=a(g), g_dot=a(gd), g_ddot=a(gdd)), "q_a_ddot"),
        "J_q": ("actuator_jacobian", dict(g=a(g)), "J_q"),
        "J": ("jacobian", dict(g=a(g)), "J"),
        "H": ("hessian", dict(g=a(g)), "H"),
        "forward twist (motion)": ("forward_velocity", dict(g=a(g), q_a_dot=a(qd)), "twist"),
        "forward accelerator (motion)": ("forward_accelerator", dict(g=a(g), q_a_dot=a(qd), q_a_ddot=a(qdd)),
                                         "accelerator"),
        "forward twist": ("forward_velocity", dict(g=a(g), q_a_dot=a(Q_DOT)), "twist"),
        "forward accelerator": ("forward_accelerator", dict(g=a(g), q_a_dot=a(Q_DOT), q_a_ddot=a(Q_DDOT)),
                                "accelerator"),
        "limb rates (motion)": ("limb_joint_rates", dict(g=a(g), q_a_dot=a(qd)), "theta_dot"),
        "limb accelerations (motion)": ("limb_joint_accelerations", dict(g=a(g), q_a_dot=a(qd), q_a_ddot=a(qdd)),
                                        "theta_ddot"),
        "limb accelerations": ("limb_joint_accelerations", dict(g=a(g), q_a_dot=a(Q_DOT), q_a_ddot=a(Q_DDOT)),
                               "theta_ddot"),
    }
    if label.startswith("motion."):
        return ev.evaluate("motion", dict(g=a(g), g_dot=a(gd), g_ddot=a(gdd)), geo, 1, "numpy", m.key)[
            label.split(".")[1]][0]
    name, inputs, port = table[label]
    return ev.evaluate(name, inputs, geo, 1, "numpy", m.key)[port][0]


def _measures(m, g):
    geo = m.default_geometry.as_tuple()
    d = O.generated(m.name, "forward_velocity", {"g": g, "q_a_dot": np.zeros(3)}, geo)
    return float(d["min_transmission"][0]), float(d["pivot_ratio"][0])


@pytest.mark.slow
@pytest.mark.parametrize("name, kind, fixed, singular", SWEEPS, ids=[f"{s[0]}-{s[1]}" for s in SWEEPS])
def test_sweep_toward_singularity(name, kind, fixed, singular):
    """Returned => within the contract (default singularity_tol, and 0: the estimate
    alone); and not absurdly conservative: where the true error exceeds 1e-6 above
    the default tol, the smallest measure still returned is within 10x (times the
    sweep's resolution) of the largest one where it does; the estimate alone within 100x."""
    m = Mechanism(name)
    k = fixed.index(None)
    rows = {}
    for dist in DISTANCES:
        g = np.array([singular - dist if x is None else x for x in fixed], dtype=float)
        c, p = _measures(m, g)
        for label, call, exact, raw, alone in _cases(m, g):
            where = (f"{m.coordinates[k]} = singular - {dist:.1e} (c = {c:.3g}, p = {p:.3g})")
            res = call(errors="mask", backend="numpy", limits=False)  # default singularity_tol
            for r in (res, alone):
                if np.all(r.valid):
                    assert _within(r.value, exact), (
                        f"{name} {kind}: {label} returned with error {_rel(r.value, exact):.2e} at {where}")
                else:
                    assert np.all(np.isnan(np.asarray(r.value, dtype=float)))
            measure = c if label.startswith(EXPLICIT) else p
            rows.setdefault(label, []).append(
                (measure, _rel(raw, exact), bool(np.all(alone.valid)), bool(np.all(res.valid)), _within(raw, exact)))
    for label, pts in rows.items():
        mus = [pt[0] for pt in pts]
        step = max(a / b for a, b in zip(mus, mus[1:], strict=False))  # the sweep's resolution
        bad = [mu for mu, *_, ok in pts if not ok]
        kept = [mu for mu, _, ret, *_ in pts if ret]
        cross = max(bad) if bad else None
        last = min(kept) if kept else None
        default_last = min((mu for mu, _, _, ret, _ in pts if ret), default=None)
        print(f"{name:7s} {kind:10s} {label:29s} {'c' if label.startswith(EXPLICIT) else 'p'}: error > 1e-6 from "
              f"{'-' if cross is None else f'{cross:.2g}'}; returned down to {'-' if last is None else f'{last:.2g}'}"
              f" (estimate alone), {'-' if default_last is None else f'{default_last:.2g}'} (default tol)")
        if cross is not None and cross > DEFAULT_SINGULARITY_TOL:  # the new criterion binds: within ~10x
            assert default_last is not None and default_last <= 10 * cross * step, (
                f"{label}: rejected already at {default_last:.3g}, error crosses 1e-6 at {cross:.3g}")
        if cross is not None:  # singularity_tol = 0: the estimate alone (it measures sensitivity to the data,
            # which for H near a constraint singularity grows faster than its rounding error)
            assert last is not None and last <= 100 * cross * step, (
                f"{label}: rejected already at {last:.3g}, error crosses 1e-6 at {cross:.3g}")
        assert pts[0][3], f"{label}: rejected far from the singularity"
    assert min(min(pt[0] for pt in pts) for pts in rows.values()) < 1e-5, "the sweep must reach the singularity"


def _dynamics_exact(m, g, gd, gdd):
    """inverse_dynamics of the generated formulas in 100-digit arithmetic (no closed form of the
    dynamics independent of the screws exists; rounding is what the contract bounds), and the
    same formulas in double precision without any check."""
    from parakin.runtime import evaluators as ev

    geo = m.default_geometry.as_tuple()
    shared = {"inertia": m.inertial_parameters(), "gravity": np.array(m.spec.gravity, dtype=float)}
    batched = {"g": g, "g_dot": gd, "g_ddot": gdd, "wrench_force": np.zeros(3), "wrench_moment": np.zeros(3)}
    exact = O.generated(m.name, "inverse_dynamics", {**batched, **shared}, geo)
    raw = ev.evaluate("inverse_dynamics", {**{k: np.asarray(v, float).reshape(1, -1) for k, v in batched.items()},
                                           **shared}, geo, 1, "numpy", m.key)
    return exact, {k: v[0] for k, v in raw.items()}


@pytest.mark.slow
@pytest.mark.parametrize("name, kind, fixed, singular", SWEEPS, ids=[f"{s[0]}-{s[1]}" for s in SWEEPS])
def test_dynamics_toward_singularity(name, kind, fixed, singular):
    """The accuracy contract for inverse_dynamics (force, constraint, power) along the same
    sweeps: returned (default singularity_tol, and 0: the estimate alone; backends 'numpy'
    and 'c') => within the contract; where the true error exceeds 1e-6 it is rejected, and
    the estimate alone is not absurdly conservative (within 100x of the crossing, times the
    sweep's resolution, as for the kinematics).  Measured: the true error crosses 1e-6 at
    p = 6.5e-6 (prs3 reach, c = 2.1e-5), p = 1e-9 (prs3 constraint), 1.6e-10 (rps3),
    1.2e-10 (Tricept); without the estimate all of these were returned at singularity_tol 0."""
    m = Mechanism(name)
    gd, gdd = (np.array(x) for x in RATES[name])
    pts = []
    for dist in DISTANCES:
        g = np.array([singular - dist if x is None else x for x in fixed], dtype=float)
        exact, raw = _dynamics_exact(m, g, gd, gdd)
        c, p = float(exact["min_transmission"][0]), float(exact["pivot_ratio"][0])
        ok = all(_within(raw[port], exact[port]) for port in ("force", "constraint", "power"))
        returned = {}
        for backend in ("numpy", "c"):
            for tol in (DEFAULT_SINGULARITY_TOL, 0.0):
                res = m.inverse_dynamics(g, gd, gdd, errors="mask", singularity_tol=tol, backend=backend,
                                         limits=False)  # (the sweeps pass the example limits on purpose)
                returned[backend, tol] = bool(np.all(res.valid))
                if returned[backend, tol]:
                    for port in ("force", "constraint", "power"):
                        assert _within(getattr(res.value, port), exact[port]), (
                            f"{name} {kind}: {port} returned ({backend}, tol {tol}) with error "
                            f"{_rel(getattr(res.value, port), exact[port]):.2e} at p = {p:.3g}, c = {c:.3g}")
                else:
                    assert np.all(np.isnan(res.value.force))
        pts.append((p, ok, returned["numpy", 0.0]))
    mus = [pt[0] for pt in pts]
    step = max(a / b for a, b in zip(mus, mus[1:], strict=False))
    bad = [mu for mu, ok, _ in pts if not ok]
    kept = [mu for mu, _, ret in pts if ret]
    assert bad, "the sweep must reach poses where double precision misses the contract"
    assert kept and min(kept) <= 100 * max(bad) * step, (
        f"rejected already at p = {min(kept):.3g}, the error crosses 1e-6 at p = {max(bad):.3g}")
    assert pts[0][2], "rejected far from the singularity"
    with pytest.raises(SingularConfigurationError):  # errors='raise' at the worst pose, estimate alone
        g = np.array([singular - DISTANCES[-1] if x is None else x for x in fixed], dtype=float)
        m.inverse_dynamics(g, gd, gdd, singularity_tol=0.0, limits=False)


def test_oracle_is_converged_and_matches_the_generated_formulas():
    """The differentiation step does not matter (h and 100 h agree to 1e-20), and the
    generated formulas evaluated in mpmath agree with the closed forms to 1e-25
    (so the mpmath-evaluated generated code is an exact reference for J, H, limb rates)."""
    for name, _kind, fixed, singular in SWEEPS:
        m = Mechanism(name)
        geo = m.default_geometry.as_tuple()
        gd, gdd = RATES[name]
        g = np.array([singular - 1e-6 if x is None else x for x in fixed])
        a = O.inverse(name, g, gd, gdd, geo)
        b = O.inverse(name, g, gd, gdd, geo, h=O.STEP * 100)
        for key in a:
            assert _rel(a[key], b[key]) < 1e-20 or np.linalg.norm(a[key]) == 0, (name, key)
        with O.mp.workdps(O.DPS):
            gen = O._module(name)["motion"]
            # the generated evaluators are batch first: one sample is a (1, k) array
            row = lambda x: np.array([[O.mp.mpf(float(v)) for v in x]], dtype=object)  # noqa: E731
            outs = gen(row(g), row(gd), row(gdd), [O.mp.mpf(x) for x in geo])
            names = [p for p, _ in O._module(name)["SIGNATURES"]["motion"]["outputs"]]
            got = dict(zip(names, outs, strict=True))
            # exact closed form at 100 digits, without rounding to double
            gg, gdm, gddm, geom = O._mp(g), O._mp(gd), O._mp(gdd), O._mp(geo)
            _, qd, qdd = O.jet(lambda t: O.actuators(name, O._path(gg, gdm, gddm)(t), geom)[0])
            for i in range(3):
                for ref, port in ((qd, "q_a_dot"), (qdd, "q_a_ddot")):
                    # the generated code uses double literals of sqrt(3)/2 etc.: ~1e-16 of the geometry
                    assert abs(got[port][0, i] - ref[i]) <= 1e-12 * (abs(ref[i]) + 1), (name, port)


def test_issue_case_forward_acceleration_raises():
    """The issue's case: forward_acceleration of a platform motion near the 3-PRS reach
    singularity (pivot ratio 1.8e-4 and 1.03e-4) was 8% and 200% wrong without an error."""
    m = Mechanism("prs3")
    gd, gdd = RATES["prs3"]
    for dist in (2.5e-7, 8e-8):
        g = np.array([0.0, 1.8476529546432756 - dist, 0.645])
        _, p = _measures(m, g)
        assert 1e-4 < p < 2e-4
        # theta = 106 deg is beyond the example S-joint cone (70 deg): limits=False, accuracy is tested
        qd = m.inverse_velocity(g, gd, limits=False)
        qdd = m.inverse_acceleration(g, gd, gdd, limits=False)
        with pytest.raises(SingularConfigurationError, match=r"accelerator cannot be computed to 1e-06"):
            m.forward_accelerator(g, qd, qdd, limits=False)
        assert not m.forward_accelerator(g, qd, qdd, errors="mask", limits=False).valid
        m.forward_velocity(g, qd, limits=False)  # the twist is still accurate there (checked in the sweep)


@pytest.mark.parametrize("backend", ["numpy", "casadi", "c"])
def test_cancelling_rates_are_caught(backend):
    """Huge rates whose products cancel (q_a_ddot with z_dot = 1e16 was off by 10%):
    returned => within the contract, rejected within 100x (in z_dot) of where the
    error crosses 1e-6; the same rates with an exactly representable result pass."""
    m = Mechanism("prs3")
    geo = m.default_geometry.as_tuple()
    g, gdd = [0.3, 0.5, 0.645], [0.0, 0.0, 1.0]
    cross = last = None
    for e in range(4, 17):
        gd = [1.0, 0.5, 10.0**e]
        exact = O.inverse("prs3", g, gd, gdd, geo)["q_a_ddot"]
        res = m.inverse_acceleration(g, gd, gdd, backend=backend, errors="mask")
        if res.valid:
            assert _within(res.value, exact), e
            last = e
        from parakin.runtime import evaluators as ev
        val = ev.evaluate("inverse_acceleration", {"g": np.array([g]), "g_dot": np.array([gd]),
                                                   "g_ddot": np.array([gdd])}, geo, 1, backend, "prs3")["q_a_ddot"][0]
        if cross is None and not _within(val, exact):
            cross = e
    assert cross is not None and last is not None and cross - last <= 2
    with pytest.raises(SingularConfigurationError, match="rates so large that their products cancel"):
        m.inverse_acceleration(g, [1.0, 0.5, 1e16], gdd, backend=backend)
    # pure vertical motion: q_a_ddot = z_ddot exactly, also for huge or zero results
    for gd, gdd2 in (([0, 0, 1.0], [0, 0, 0.0]), ([0, 0, 3.0], [0, 0, 1.0])):
        q = m.inverse_acceleration([0.1, 0.2, 0.6], gd, gdd2, backend=backend)
        assert np.allclose(q, gdd2[2], rtol=0, atol=1e-12)


def test_sprint_z3_path_is_not_rejected():
    """The paper's example (and the whole workspace box) stays valid: the estimate only
    rejects where the error is real."""
    m = Mechanism("prs3")
    rng = np.random.default_rng(3)
    G = rng.uniform([-3.1, 0.0, 0.5], [3.1, 0.7854, 0.75], (20000, 3))
    GD = rng.normal(size=(20000, 3))
    GDD = rng.normal(size=(20000, 3)) * 10
    assert m.inverse_acceleration(G, GD, GDD, errors="mask").valid.all()
    assert m.motion(G, GD, GDD, errors="mask").valid.all()
    qd = m.inverse_velocity(G, GD)
    assert m.forward_accelerator(G, qd, m.inverse_acceleration(G, GD, GDD), errors="mask").valid.all()
    assert m.limb_joint_accelerations(G, GD * 0.1, GDD, errors="mask").valid.all()
    assert m.inverse_dynamics(G, GD, GDD, errors="mask").valid.all()
    assert m.inverse_dynamics(G, GD, GDD, errors="mask", backend="c").valid.all()


def test_contract_is_documented():
    import parakin.core.accuracy as pa
    doc = pa.check_accuracy.__doc__
    for text in ("eps / (2 c^2)", "1/c^3", "eps cond(J)", "z_dot = 1e16", "perturb"):
        assert text in doc
    assert math.isclose(ACCURACY_RTOL, 1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("name, kind, fixed, singular", SWEEPS, ids=[f"{s[0]}-{s[1]}" for s in SWEEPS])
def test_forward_motion_toward_singularity(name, kind, fixed, singular):
    """forward_motion (Newton's method, then J^+): the pose it finds is uncertain by
    about Newton's next step, rounding-level residuals times cond(J_q); returned g,
    twist and accelerator are within the contract of the exact ones for the given q."""
    m = Mechanism(name)
    geo = m.default_geometry.as_tuple()
    gd, gdd = RATES[name]
    returned = []
    for dist in DISTANCES[::2]:
        g = np.array([singular - dist if x is None else x for x in fixed], dtype=float)
        q = m.inverse_kinematics(g, limits=False)  # (toward a singularity, beyond the example limits)
        inv = O.inverse(name, g, gd, gdd, geo)
        for qd, qdd in ((inv["q_a_dot"], inv["q_a_ddot"]), (Q_DOT, Q_DDOT)):
            g0 = g + np.array([1e-3, -1e-3, 1e-3]) * min(1.0, 10 * dist)  # the same assembly mode
            res = m.forward_motion(q, qd, qdd, g0=g0, errors="mask", limits=False)
            if np.all(res.valid):
                exact = O.forward(name, g, qd, qdd, geo)
                fm = res.value
                assert _within(fm.g, g) and _within(fm.twist, exact["twist"]), dist
                assert _within(fm.accelerator, exact["accelerator"]), dist
                returned.append(dist)
            else:
                assert np.all(np.isnan(res.value.twist))
    assert max(returned) == DISTANCES[0] and len(returned) >= 4
