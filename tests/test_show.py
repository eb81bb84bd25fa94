"""The 3D view (mech.plot, parakin show) and the animations (issue 25, section 4).

The points are read back from the drawn artists and compared with the 3-PRS's joint
centres written out here from the paper's geometry (Section IV: B_i on the base circle,
P_i above B_i at the slider height q_i, A_i = r + R a (cos beta_i, sin beta_i, 0)).
"""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

import parakin
from parakin.cli import main

pytest.importorskip("matplotlib")
PIL = pytest.importorskip("PIL.Image")

BETA = (11 * math.pi / 6, 7 * math.pi / 6, math.pi / 2)
G = np.array([0.5, 0.6, 0.62])  # psi, theta, z: tilted, inside the joint limits


def _xyz(line):
    return np.column_stack(line.get_data_3d())


def test_drawn_joint_points_are_the_pose_s_points():
    mech = parakin.get("prs3")
    a, b = mech.default_geometry.a, mech.default_geometry.b
    r, R = (x[0] for x in mech.pose(G[None]))
    q = mech.inverse_kinematics(G)
    fig, art = mech.plot(G)
    for i, beta in enumerate(BETA):
        e = np.array([math.cos(beta), math.sin(beta), 0.0])
        B, A = b * e, r + R @ (a * e)
        P = np.array([B[0], B[1], q[i]])
        # rounding of the description's expressions against these (a few ulp of 0.6 m)
        for j, point in enumerate((B, P, A)):
            assert np.allclose(_xyz(art["joints"][(i, j)])[0], point, rtol=0, atol=1e-14)
        assert np.allclose(_xyz(art["limbs"][i]), np.stack([B, P, A]), rtol=0, atol=1e-14)
        # the revolute's axis line is along s2 = (sin beta, -cos beta, 0) through P
        line = _xyz(art["axes"][(i, 1)][0])
        assert np.allclose(line.mean(axis=0), P, rtol=0, atol=1e-14)
        d = line[1] - line[0]
        assert np.allclose(np.cross(d, [math.sin(beta), -math.cos(beta), 0.0]), 0, atol=1e-14)
    # the platform's outline: the three A_i, closed
    verts = _xyz(art["platform_edge"])
    A_all = [r + R @ (a * np.array([math.cos(bt), math.sin(bt), 0.0])) for bt in BETA]
    assert len(verts) == 4 and np.array_equal(verts[0], verts[-1])
    assert all(np.isclose(verts, Ak, rtol=0, atol=1e-14).all(axis=1).any() for Ak in A_all)
    tool = _xyz(art["tool"])
    assert np.allclose(tool[0], r, rtol=0, atol=0) and np.allclose(np.cross(tool[1] - tool[0], R[:, 2]), 0, atol=1e-15)
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_limits_that_bind_are_coloured():
    import matplotlib.colors as mcolors
    import matplotlib.pyplot as plt

    mech = parakin.get("prs3")
    q = mech.inverse_kinematics(G)
    # limb 1's stroke ends 1 mm below its slider (beyond: red), limb 2's 1 mm above it with a
    # 0.7 m range (within 5 %: orange); limb 3 keeps the description's limits
    limits = {"limb 1 stroke": (-0.25, q[0] - 1e-3), "limb 2 stroke": (-0.25, q[1] + 1e-3)}
    fig, art = mech.plot(G, limits=limits)
    colours = [mcolors.to_hex(line.get_color()) for line in art["limbs"]]
    assert colours == [mcolors.to_hex("tab:red"), mcolors.to_hex("tab:orange"), mcolors.to_hex("0.25")]
    assert mcolors.to_hex(art["joints"][(0, 0)].get_markerfacecolor()) == mcolors.to_hex("tab:red")
    plt.close(fig)


def test_animation_writes_the_stated_frame_count_and_rate(tmp_path):
    from parakin.analysis.trajectory import SPRINT_Z3_MOTION
    from parakin.plots.animate import animate, frame_poses

    mech = parakin.get("prs3")
    traj = SPRINT_Z3_MOTION.sample(dt=0.01)
    t, g = frame_poses(traj.t[:101], traj.g[:101], fps=2.0)  # the first second: frames at 0, 0.5, 1 s
    assert np.allclose(t, [0.0, 0.5, 1.0], rtol=0, atol=1e-15)
    assert np.allclose(g, SPRINT_Z3_MOTION.sample(t=t).g, rtol=0, atol=1e-15)  # sample times hit frames
    out = animate(mech, g, tmp_path / "head.gif", fps=2.0, dpi=30, show=False)
    with PIL.open(out) as im:
        assert im.n_frames == 3
        assert im.info["duration"] == 500  # ms per frame: 1 / fps
    with pytest.raises(ValueError, match="a .gif or an .mp4"):
        animate(mech, g, tmp_path / "head.avi", fps=2.0)


def test_show_command_writes_the_view_and_refuses_bad_requests(tmp_path, capsys):
    out = tmp_path / "view.png"
    assert main(["show", "--mechanism", "tricept", "--pose", "0.1rad,-0.1rad,600", "--length-unit", "mm",
                 "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    capsys.readouterr()
    cases = [(["show", "--pose", "0.1,0.2"], "nothing to write: give --out FILE.png"),
             (["show", "--pose", "0.1,0.2", "--out", str(out)], "--pose needs 3 values (psi,theta,z), got 2"),
             (["show", "--mechanism", "delta", "--pose", "0,0,-0.2", "--out", str(out)], "the pose is unreachable")]
    if shutil.which("ffmpeg") is None:
        cases.append((["show", "--animate", str(tmp_path / "a.mp4")], "an MP4 needs ffmpeg"))
    for argv, message in cases:
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("parakin show: error: ") and message in err and len(err.splitlines()) == 1


def test_the_show_page_s_code_runs():
    """docs/show.md's Python runs (top to bottom, as the page reads)."""
    import matplotlib.pyplot as plt

    text = (Path(__file__).resolve().parents[1] / "docs" / "show.md").read_text()
    blocks = re.findall(r"^```python\n(.*?)^```", text, re.M | re.S)
    assert len(blocks) == 2
    namespace: dict = {}
    for k, block in enumerate(blocks):
        exec(compile(block, f"docs/show.md, Python block {k}", "exec"), namespace)
    plt.close(namespace["fig"])


def test_the_docs_animation_is_the_sprint_z3_motion_at_its_stated_rate():
    """docs/index.rst and the tutorial show docs/sprint_z3_head.gif, made by the command the tutorial
    states (10 frames/s): one frame per 0.1 s of the 4.48 s motion."""
    from parakin.analysis.trajectory import SPRINT_Z3_MOTION

    root = Path(__file__).resolve().parents[1] / "docs"
    assert "--animate sprint_z3_head.gif --fps 10" in (root / "tutorial.rst").read_text()
    with PIL.open(root / "sprint_z3_head.gif") as im:
        assert im.n_frames == math.floor(SPRINT_Z3_MOTION.t3 * 10) + 1 and im.info["duration"] == 100


ODD_POSES = [(0.5, "got shape \\(\\)"), (np.zeros((2, 4)), r"got shape \(2, 4\)"),
             (np.zeros((0, 3)), r"at least one\), got shape \(0, 3\)"), ([[0.5, 0.6, 0.62], [0.5]], "must be an array"),
             ([[np.nan, 0.6, 0.62]], "NaN"), ([0.5, 0.6, 0.62], r"got shape \(3,\)")]


@pytest.mark.parametrize("g, match", ODD_POSES)
def test_animate_refuses_odd_poses_in_one_line(g, match, tmp_path):
    from parakin.plots.animate import animate

    with pytest.raises(ValueError, match="^animate: g_frames " + ".*" + match) as e:
        animate(parakin.get("prs3"), g, tmp_path / "a.gif", show=False)
    assert "\n" not in str(e.value) and not (tmp_path / "a.gif").exists()


@pytest.mark.parametrize("t, g, match", [
    (0.0, [[0.5, 0.6, 0.62]], r"t must have shape \(n,\)"), ([], np.zeros((0, 3)), "at least one"),
    ([0.0, 1.0], np.zeros((3, 3)), "one pose per time: 2 times, 3 poses"), ([0.0, 1.0], [0.5, 0.6], r"g must have shape"),
    ([0.0, 1.0], [[0.5, 0.6, 0.62], [0.5]], "must be an array"), ([0.0, math.nan], np.zeros((2, 3)), "NaN"),
    ([0.0, 1.0], [[math.nan, 0, 0], [0, 0, 0]], "g contains 1 NaN"), ([1.0, 0.0], np.zeros((2, 3)), "t must increase"),
    ([0.0, 1.0], np.zeros((2, 3)), "frame rate"),
])
def test_frame_poses_refuses_odd_motions_in_one_line(t, g, match):
    from parakin.plots.animate import frame_poses

    with pytest.raises(ValueError, match="^frame_poses: .*" + match) as e:
        frame_poses(t, g, 0.0 if match == "frame rate" else 10.0)
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("g, match", [(0.5, r"got shape \(\)"), (np.zeros((2, 3)), r"got shape \(2, 3\)"),
                                      ([np.nan, 0.6, 0.62], "NaN"), ("abc", "real numbers")])
def test_plot_refuses_what_is_not_one_pose_in_one_line(g, match):
    with pytest.raises(ValueError, match="^plot: g .*" + match):
        parakin.get("prs3").plot(g)


def test_show_refuses_a_trajectory_it_would_ignore(tmp_path, capsys):
    """--trajectory with --out alone was silently ignored (a new user's review): the view is at --pose."""
    assert main(["show", "--out", str(tmp_path / "v.png"), "--trajectory", str(tmp_path / "t.csv")]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "--trajectory is the motion of --animate" in err
    assert not (tmp_path / "v.png").exists()
