"""Joint limits (issue 14 item 2): margins from the generated evaluator against angles computed
here from the pose alone (r, R and the description's geometry, NumPy arctan2), JointLimitError,
masks, run-time overrides, parsing errors, the inclined-rail 3-PRS whose sliders would pass the
point where the rails meet."""

from __future__ import annotations

import numpy as np
import pytest

from parakin import JointLimitError
from parakin.mechanism import Mechanism
from parakin.mechanisms import DescriptionError, parse_description

BETA = np.array([11, 7, 3]) * np.pi / 6  # prs3 limbs 1..3


def _pose(m, G):
    r = m.pose(G)
    return (r.r, r.R) if hasattr(r, "r") else (r[0], r[1])


def test_prs3_margins_match_angles_from_the_pose():
    m = Mechanism("prs3")
    rng = np.random.default_rng(1)
    G = np.stack([rng.uniform(-np.pi, np.pi, 500), rng.uniform(0, 0.7, 500), rng.uniform(0.55, 0.7, 500)], -1)
    res = m.joint_limits(G)
    r, R = _pose(m, G)
    a, b, l3 = 0.25, 0.3125, 0.54
    lim = np.array(list(m.limits.values()))
    for i, beta in enumerate(BETA):
        A = r + np.einsum("nij,j->ni", R, [a * np.cos(beta), a * np.sin(beta), 0])
        B = np.array([b * np.cos(beta), b * np.sin(beta), 0])
        s3xy = (A[:, :2] - B[:2]) / l3
        s3 = np.column_stack([s3xy, np.sqrt(1 - (s3xy**2).sum(1))])
        q = A[:, 2] - l3 * s3[:, 2]
        s2 = np.array([np.sin(beta), -np.cos(beta), 0])
        # revolute angle from s1 = z to the rod about s2: atan2((z x s3).s2, z.s3)
        phi_r = np.arctan2(np.cross([0, 0, 1], s3) @ s2, s3[:, 2])
        nz = R[:, :, 2]
        phi_s = np.arccos(np.clip((s3 * nz).sum(1), -1, 1))
        for k, ref in enumerate((q, phi_r, phi_s)):
            col = 3 * i + k
            # value: same closed form in another order, agreement to a few ulps of O(1) numbers
            np.testing.assert_allclose(res.value[:, col], ref, rtol=0, atol=1e-12)
            lo, hi = lim[col]
            np.testing.assert_allclose(res.margin[:, col], np.minimum(ref - lo, hi - ref), rtol=0, atol=1e-12)


def test_beyond_a_limit_raises_and_masks():
    m = Mechanism("prs3")
    g = np.array([0.0, 0.0, 0.645])
    q0 = m.inverse_kinematics(g)[0]
    with pytest.raises(JointLimitError) as exc:
        m.joint_limits(g, limits={"limb 1 stroke": (q0 + 0.01, q0 + 0.2)})
    msg = str(exc.value)
    assert "limb 1" in msg and "stroke" in msg and f"{q0:.6g}" in msg and f"{q0 + 0.01:.6g}" in msg
    assert isinstance(exc.value, ValueError) and exc.value.limits == ["limb 1 stroke"]
    G = np.array([g, [0.0, 0.0, 0.645 + 0.5]])  # 0.5 m higher: every slider beyond its 0.45 m max
    out = m.joint_limits(G, errors="mask")
    assert out.valid.tolist() == [True, False]
    assert (out.margin[1, [0, 3, 6]] < 0).all()
    with pytest.raises(JointLimitError, match="limb 1: stroke"):
        m.joint_limits(G)


def test_limit_overrides_are_checked():
    m = Mechanism("prs3")
    with pytest.raises(ValueError, match="unknown limit"):
        m.joint_limits([0, 0, 0.645], limits={"limb 9 stroke": (0, 1)})
    with pytest.raises(ValueError, match="min < max"):
        m.joint_limits([0, 0, 0.645], limits={"limb 1 stroke": (1, 0)})
    with pytest.raises(ValueError, match="shape"):
        m.joint_limits([0, 0, 0.645], limits=np.zeros((2, 2)))


@pytest.mark.parametrize("name", ["prs3", "rps3", "tricept"])
def test_builtin_workspace_inside_the_example_limits_at_home(name):
    m = Mechanism(name)
    home = dict(m.spec.pose.home)
    g = [home[c] for c in m.coordinates]
    res = m.joint_limits(g)
    assert res.valid and (res.margin > 0).all()


def test_tricept_passive_u_angles_are_the_coordinates():
    m = Mechanism("tricept")
    G = np.array([[0.2, -0.1, 0.6], [-0.25, 0.3, 0.5]])
    res = m.joint_limits(G, errors="mask")
    k1, k2 = res.names.index("passive UP U1"), res.names.index("passive UP U2")
    np.testing.assert_allclose(res.value[:, [k1, k2]], G[:, :2], atol=1e-13)


def _base(limits):
    import tomllib

    from parakin.mechanisms import load

    text = load("prs3").text.replace('stroke = [-0.25, 0.45]', limits)
    return parse_description(tomllib.loads(text), "x.toml", text)


@pytest.mark.parametrize("bad, key", [
    ('stroke = [0.4, 0.1]', "limits.stroke"),
    ('stroke = [0.1, "a"]', "limits.stroke"),
    ('stroke = [0.0, 0.4]\nwhatever = 1', "unknown key"),
])
def test_bad_limits_name_the_key(bad, key):
    with pytest.raises(DescriptionError, match=key):
        _base(bad)


INCLINED = """
name = "prs3_inclined"
title = "3-PRS with rails inclined towards the axis"
family = 1
length = "a"

[[parameters]]
name = "a"
default = 0.10
[[parameters]]
name = "b"
default = 0.30
[[parameters]]
name = "l3"
default = 0.30
[[parameters]]
name = "alpha"
default = 0.5235987755982988
unit = "rad"
doc = "rail inclination from the vertical, towards the axis: the rails meet at q = b / sin(alpha)"

[pose]
coordinates = [
  { name = "psi", unit = "rad" }, { name = "theta", unit = "rad" }, { name = "z", unit = "m" },
]
constrained = ["phi", "x", "y"]
R = "rot_z(psi) @ rot_x(theta) @ rot_z(phi)"
r = "[x, y, z]"
home = { psi = 0.0, theta = 0.0, z = 0.5, phi = 0.0, x = 0.0, y = 0.0 }

[workspace]
psi = [-3.14159, 3.14159]
theta = [0.0, 0.3]
z = [0.4, 0.95]

[[limbs]]
name = "limb {i}"
foreach = { i = [1, 2, 3], beta = ["11*pi/6", "7*pi/6", "pi/2"] }
reference = "A"
actuator = "q"
reach = "ds**2 - dot(d, d) + l3**2"
constraints = ["dot(A, s2)"]
restriction = ["revolute(n1, P)"]

[limbs.let]
B = "[b*cos(beta), b*sin(beta), 0]"
A = "r + R @ [a*cos(beta), a*sin(beta), 0]"
s1 = "[-sin(alpha)*cos(beta), -sin(alpha)*sin(beta), cos(alpha)]"
s2 = "[sin(beta), -cos(beta), 0]"
d = "A - B"
ds = "dot(d, s1)"
q = "ds - sqrt(ds**2 - dot(d, d) + l3**2)"
P = "B + q*s1"
s3 = "(A - P) / l3"
n1 = "cross(s1, s2)"

[[limbs.joints]]
type = "P"
axis = "s1"
actuated = true

[[limbs.joints]]
type = "R"
axis = "s2"
point = "P"

[[limbs.joints]]
type = "S"
point = "A"
axes = ["s3", "s2", "cross(s3, s2)"]

[limbs.limits]
stroke = [0.0, 0.55]  # the rails meet at q = b / sin(alpha) = 0.6 m: the sliders collide before
"""


def test_inclined_rails_are_stopped_before_they_meet(tmp_path):
    path = tmp_path / "prs3_inclined.toml"
    path.write_text(INCLINED)
    m = Mechanism(str(path))
    b, alpha = 0.30, np.pi / 6
    meet = b / np.sin(alpha)
    # z = 0.9: reachable, every slider beyond the meeting point: the IK without its limits
    # computes it, the IK with them (the default) refuses it
    G = np.array([[0.0, 0.0, 0.5], [0.0, 0.0, 0.9]])
    q = m.inverse_kinematics(G, limits=False)
    assert (q[0] < 0.55).all() and (q[1] > meet).all()
    with pytest.raises(JointLimitError, match=r"inverse_kinematics: joint limit crossed at sample 1: limb \d: stroke"):
        m.inverse_kinematics(G)
    with pytest.raises(JointLimitError, match=r"limb \d: stroke displacement = 0.76\d+ m beyond its stroke \(max 0.55 m"):
        m.joint_limits(G)
    out = m.joint_limits(G, errors="mask")
    assert out.valid.tolist() == [True, False]
    np.testing.assert_allclose(out.margin[:, 0], np.minimum(q[:, 0], 0.55 - q[:, 0]), atol=1e-14)


def test_simulate_reports_margins_and_fails_beyond_a_limit(tmp_path, capsys):
    from parakin.cli import main

    ok = tmp_path / "ok"
    assert main(["simulate", "--preset", "sprint-z3", "--dt", "0.005", "--no-plots", "--out", str(ok)]) == 0
    out = capsys.readouterr().out
    assert "joint limits: smallest margin over the run" in out and "limb 2 S" in out
    info = __import__("json").loads((ok / "summary.json").read_text())
    rows = {r["joint"]: r for r in info["joint_limit_margins"]}
    # the smallest stroke margin over the run against q from the API along the same samples
    from parakin.analysis.trajectory import SPRINT_Z3_MOTION

    m = Mechanism("prs3")
    traj = SPRINT_Z3_MOTION.sample(dt=0.005)
    q = m.inverse_kinematics(traj.g)
    for i in range(3):
        lo, hi = m.limits[f"limb {i + 1} stroke"]
        margin = np.minimum(q[:, i] - lo, hi - q[:, i])
        assert rows[f"limb {i + 1} stroke"]["margin"] == pytest.approx(margin.min(), abs=1e-12)
        assert rows[f"limb {i + 1} stroke"]["t"] == pytest.approx(traj.t[np.argmin(margin)])
    assert set(rows) == set(m.limits) and info["samples_beyond_joint_limits"] == 0
    assert all(r["margin"] > 0 for r in rows.values())
    # z = 0.95 m: reachable, but the sliders pass their 0.45 m stroke
    bad = tmp_path / "bad"
    argv = ["simulate", "--preset", "sprint-z3", "--z", "0.95", "--theta", "10", "--dt", "0.01", "--no-plots",
            "--out", str(bad)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "beyond a joint limit" in err and "stroke" in err and "max 0.45 m" in err and not bad.exists()
    assert "sample 0" not in err and "first at t = 0 s: limb " in err  # the time, not the one-pose call's index
    assert main(argv + ["--allow-invalid"]) == 0
    out = capsys.readouterr().out
    assert "WARNING" in out and "leaves the declared workspace: z" in out
    info = __import__("json").loads((bad / "summary.json").read_text())
    assert info["samples_beyond_joint_limits"] > 0
    assert min(r["margin"] for r in info["joint_limit_margins"] if "stroke" in r["joint"]) < 0


def test_simulate_says_when_lengths_look_like_millimetres(tmp_path, capsys):
    from parakin.cli import main

    assert main(["simulate", "--preset", "sprint-z3", "--z", "645", "--dt", "0.01", "--no-plots",
                 "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "z reaches 645 m" in err and "--length-unit mm" in err
