"""retime with a cutting load on the tool's axes (it turns with the platform) or through the tool tip:
the actuator forces its limits see are those of the wrench rotated to base axes at every grid point,
here with the rotation written out from the paper (Eq. 21 with phi = -psi), not the code's pose."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("toppra")

from parakin.analysis.retime import GeometricPath, retime, sprint_z3_path  # noqa: E402
from parakin.analysis.retime import run as rt_run  # noqa: E402
from parakin.analysis.retime.loads import path_wrench  # noqa: E402
from parakin.mechanism import get  # noqa: E402

PRS3 = get("prs3")
F_TOOL = np.array([120.0, -40.0, -500.0])  # [N] on the tool: across and along the spindle
M_TOOL = np.array([0.0, 0.0, 3.0])         # [N m] a couple about the spindle (a drill's torque)
TIP = np.array([0.0, 0.0, 0.2])            # [m] the Sprint Z3's tool tip, platform axes from O'
KW = dict(q_dot_max=0.5, q_ddot_max=20.0, gridpoints=120, backend="numpy")


def _rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _R(g):
    """The 3-PRS's platform rotation R = Rot(z, psi) Rot(x', theta) Rot(z'', -psi) (Eq. 21, phi = -psi)."""
    return _rot_z(g[0]) @ _rot_x(g[1]) @ _rot_z(-g[0])


def _wrench_on_base_axes(g, tool_axes=True):
    """(F; M + (R tip) x F) at O' on base axes, F = R f (tool axes) or f (base axes), per pose (n, 6)."""
    out = []
    for gi in np.atleast_2d(g):
        R = _R(gi)
        F, M = (R @ F_TOOL, R @ M_TOOL) if tool_axes else (F_TOOL, M_TOOL)
        out.append(np.concatenate([F, M + np.cross(R @ TIP, F)]))
    return np.array(out)


def _force_with(wrench_of):
    def force(g, g_dot, g_ddot):
        return PRS3.inverse_dynamics(g, g_dot, g_ddot, wrench=wrench_of(g), backend="numpy").force
    return force


def _binding_force_max(path, force, g):
    """A force limit that binds along the path: halfway between the largest static force at the poses
    ``g`` and the largest force of the motion under a limit of 1 MN that never binds (its ratios are the
    forces in MN)."""
    peak = 1e6 * float(np.max(retime(PRS3, path, force_max=1e6, force=force, **KW).force_ratio))
    static = float(np.abs(force(g, np.zeros_like(g), np.zeros_like(g))).max())
    assert static < peak
    return 0.5 * (static + peak)


def test_a_vertical_head_sees_the_tool_axes_force_as_the_same_base_axes_force():
    # theta = 0: R = I, the tool's axes are the base's; a move in z (the precession would not move)
    s = np.linspace(0.0, 1.0, 30)
    path = (s, np.column_stack([np.full_like(s, 0.3), np.zeros_like(s), 0.62 + 0.05 * s]))
    moment = M_TOOL + np.cross(TIP, F_TOOL)  # the tip's force about O', R = I
    f_max = _binding_force_max(path, _force_with(lambda g: np.concatenate([F_TOOL, moment])), path[1])
    base = retime(PRS3, path, force_max=f_max, wrench=np.concatenate([F_TOOL, moment]), **KW)
    tool = retime(PRS3, path, force_max=f_max, wrench=np.concatenate([F_TOOL, M_TOOL]), wrench_point=TIP,
                  wrench_axes="tool", **KW)
    assert any(a.startswith("f") for a in base.active)  # the force limit binds somewhere (not a vacuous check)
    # the same wrench to rounding: the same forces, limits and timing (1e-12: a few ulps of each force)
    np.testing.assert_allclose(tool.force_ratio, base.force_ratio, rtol=1e-12, atol=1e-12)
    assert tool.duration == pytest.approx(base.duration, rel=1e-12)


@pytest.mark.parametrize("tool_axes", [True, False])
def test_a_tilted_head_sees_the_wrench_rotated_at_every_grid_point(tool_axes):
    path = sprint_z3_path(math.pi, math.radians(40), 0.645)
    expected = _force_with(lambda g: _wrench_on_base_axes(g, tool_axes))
    f_max = _binding_force_max(path, expected, path(np.linspace(0.0, 1.0, 50))[0])
    ref = retime(PRS3, path, force_max=f_max, force=expected, **KW)
    got = retime(PRS3, path, force_max=f_max, wrench=np.concatenate([F_TOOL, M_TOOL]), wrench_point=TIP,
                 wrench_axes="tool" if tool_axes else "base", **KW)
    assert any(a.startswith("f") for a in ref.active)
    # the same forces but for R's rounding (the code's pose against Eq. 21 here: 1e-15), so 1e-10
    np.testing.assert_allclose(got.force_ratio, ref.force_ratio, rtol=1e-10, atol=1e-12)
    assert got.duration == pytest.approx(ref.duration, rel=1e-10)
    # and not what a load held on base axes at O' gives (the check can fail)
    held = retime(PRS3, path, force_max=f_max, wrench=np.concatenate([F_TOOL, M_TOOL]), **KW)
    assert np.abs(held.force_ratio - ref.force_ratio).max() > 1e-3


def test_the_force_rate_sees_the_wrench_turn():
    # C'(s), the static force's derivative along s under the turning load, against central differences
    # of C(s) = F(g(s), 0, 0; W(g(s))) with W from Eq. 21: step 1e-5, truncation h^2/6 |C_sss| ~ 1e-9 of C'
    # (C_sss ~ (2 pi)^2 C', psi_total = 2 pi), rounding 1e-16 |C| / h ~ 1e-11: 1e-7 relative (measured 5e-9)
    path = GeometricPath(sprint_z3_path(2 * math.pi, math.radians(40), 0.645, order=3), 3)
    s = np.linspace(0.05, 0.95, 7)
    coef = rt_run.path_coefficients(PRS3, path, s, backend="numpy")
    g3 = path.third(s)
    q3 = np.zeros_like(coef.q1)

    class Lim:
        f_rate, tau_rate = np.full(3, 1e6), None

    w = path_wrench(np.concatenate([F_TOOL, M_TOOL]), TIP, "tool")
    forms, names = rt_run._load_rates(PRS3, coef, q3, g3, None, Lim, (None, (0, 0, -9.81), w, None, "numpy", None))
    assert names == ["df"]
    dC = forms[0][3]
    h = 1e-5
    static = _force_with(_wrench_on_base_axes)

    def C(at):
        g = path(at)[0]
        return static(g, np.zeros_like(g), np.zeros_like(g))

    fd = (C(s + h) - C(s - h)) / (2 * h)
    np.testing.assert_allclose(dC, fd, rtol=1e-7, atol=1e-7 * np.abs(fd).max())
    held = rt_run._load_rates(PRS3, coef, q3, g3, None, Lim, (None, (0, 0, -9.81), _wrench_on_base_axes(coef.g), None,
                                                              "numpy", None))[0][0][3]
    assert np.abs(held - fd).max() > 1e-3 * np.abs(fd).max()  # the wrench's own turn matters


def test_bad_wrench_options_are_one_line_errors():
    path = sprint_z3_path()
    with pytest.raises(ValueError, match="wrench_axes must be 'base' or 'tool'"):
        retime(PRS3, path, force_max=1e4, wrench=np.zeros(6), wrench_axes="platform", **KW)
    with pytest.raises(ValueError, match="give wrench="):
        retime(PRS3, path, force_max=1e4, wrench_point=TIP, **KW)
    with pytest.raises(ValueError, match=r"wrench must have shape \(6,\)"):
        retime(PRS3, path, force_max=1e4, wrench=np.zeros(3), wrench_axes="tool", **KW)


@pytest.mark.parametrize("axes", ["tool", "base"])
def test_cli_retime_tool_force_is_the_api_s_wrench_at_the_tool_tip(tmp_path, capsys, axes):
    import json

    from parakin.cli import main

    # in mm: rates 1 m/s, 30 m/s^2, the tip 200 mm from O'; the force limit binds (1.04 s unloaded, 1.14 s and
    # 1.04 s with the load on base and on tool axes)
    argv = ["retime", "--q-dot-max", "1000", "--q-ddot-max", "30000", "--force-max", "1400", "--tool-force",
            "200,0,-500", "--tool-force-axes", axes, "--tool-point", "0,0,200", "--length-unit", "mm", "--gridpoints",
            "100", "--backend", "numpy", "--no-plots", "--quiet", "--out", str(tmp_path)]
    assert main(argv) == 0
    info = json.loads((tmp_path / "summary.json").read_text())
    api = retime(PRS3, sprint_z3_path(), q_dot_max=1.0, q_ddot_max=30.0, force_max=1400.0, wrench=[200, 0, -500, 0, 0, 0],
                 wrench_point=TIP, wrench_axes=axes, gridpoints=100, backend="numpy")
    assert info["duration_s"] == pytest.approx(api.duration, rel=1e-12)
    assert info["tool_force_axes"] == axes and info["tool_point_platform_m"] == pytest.approx(TIP.tolist())
    assert f"tool force: (200, 0, -500) N on {axes} axes at (0, 0, 200) mm" in capsys.readouterr().out


@pytest.mark.parametrize(("extra", "words"), [
    (["--tool-force", "0,0,-500"], "--tool-force applies with --force-max"),
    (["--force-max", "2000", "--tool-point", "0,0,0.1"], "--tool-point applies with --tool-force"),
    (["--force-max", "2000", "--tool-force", "0,-500"], "--tool-force needs 3 comma-separated values"),
])
def test_cli_retime_tool_force_errors_are_one_line(tmp_path, capsys, extra, words):
    from parakin.cli import main

    assert main(["retime", "--q-dot-max", "1", "--q-ddot-max", "30", *extra, "--no-plots", "--out",
                 str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert words in err and err.startswith("parakin retime: error:") and err.count("\n") == 1


def test_the_retiming_page_quotes_what_retime_computes():
    import re
    from pathlib import Path

    page = (Path(__file__).resolve().parents[1] / "docs" / "retiming.md").read_text()
    along, vertical = (float(x) for x in re.search(r"along\.duration, vertical\.duration +# ([\d.]+) s \(force "
                                                   r"85 % of its limit\), ([\d.]+) s", page).groups())
    lim = dict(q_dot_max=0.5, q_ddot_max=5.0, force_max=1200.0, wrench=(0, 0, -500, 0, 0, 0), wrench_point=TIP)
    r_along = retime(PRS3, sprint_z3_path(), wrench_axes="tool", **lim)
    assert r_along.duration == pytest.approx(along, abs=5e-5)  # 5 printed digits
    assert float(r_along.force_ratio.max()) == pytest.approx(0.85, abs=0.005)
    assert retime(PRS3, sprint_z3_path(), wrench_axes="base", **lim).duration == pytest.approx(vertical, abs=5e-5)
