"""docs/controllers.rst: its Python example runs as printed, and its C control cycle compiles
strictly against the exported library and gives the Python API's forces and verdicts."""

from __future__ import annotations

import contextlib
import io
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from parakin.export.c_library import export_c
from parakin.mechanism import get

PAGE = Path(__file__).resolve().parents[1] / "docs" / "controllers.rst"


def _blocks(language: str) -> list[str]:
    """The page's ``.. code-block:: <language>`` bodies, dedented."""
    text = PAGE.read_text()
    out = []
    for m in re.finditer(rf"^\.\. code-block:: {language}\n\n((?:(?:   .*)?\n)+)", text, re.M):
        out.append("\n".join(line[3:] for line in m.group(1).splitlines()))
    return out


def test_the_python_example_runs_and_prints_the_ordinary_apis_forces():
    code = _blocks("python")[0]  # the bound evaluators of a control cycle
    assert 'prs3.bind("inverse_acceleration")' in code
    buf = io.StringIO()
    scope: dict = {}
    with contextlib.redirect_stdout(buf):
        exec(compile(code, str(PAGE), "exec"), scope)  # the page's own text, in this repository
    np.testing.assert_allclose(scope["d"].force, scope["prs3"].inverse_dynamics(
        scope["g"], scope["g_dot"], scope["g_ddot"], gravity=[0.0, 0.0, -9.81]).force, rtol=1e-13)
    printed = buf.getvalue().splitlines()
    assert printed[0].startswith("[")  # the forces, then the twist (may wrap), then the error
    assert "joint limit crossed" in printed[-1] and "S angle" in printed[-1]
    prs3, g, g_dot, g_ddot = scope["prs3"], scope["g"], scope["g_dot"], scope["g_ddot"]
    q = prs3.inverse_kinematics(scope["pose"])
    np.testing.assert_allclose(q, scope["q"] + 1e-5, rtol=0, atol=1e-12)  # the warm-started FK solved q + 1e-5
    # forward motion from the inverse rates and accelerations gives back the motion it came from
    # (the twist map and accelerator of the pose: independent closed forms of g, g_dot, g_ddot)
    m = scope["m"]
    np.testing.assert_allclose(m.g, g, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.twist, prs3.twist(g, g_dot), rtol=0, atol=1e-10)
    np.testing.assert_allclose(m.accelerator, prs3.accelerator(g, g_dot, g_ddot), rtol=0, atol=1e-9)


def test_the_forward_kinematics_example_runs():
    """The page's other Python block (forward kinematics in C) runs as printed: its assert holds."""
    blocks = _blocks("python")
    assert len(blocks) == 2 and 'backend="c"' in blocks[1]
    scope: dict = {}
    exec(compile(blocks[1], f"{PAGE} (forward kinematics)", "exec"), scope)
    np.testing.assert_allclose(scope["tricept"].inverse_kinematics(scope["g"]), scope["q"], rtol=0, atol=1e-12)


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_the_c_control_cycle_compiles_and_matches_the_python_api(tmp_path):
    (code,) = _blocks("c")
    m = get("prs3")
    # the snippet's constants are the description's
    geo = re.search(r"geometry\[PARAKIN_PRS3_NGEOMETRY\] = \{([^}]*)\}", code).group(1)
    assert tuple(float(x) for x in geo.split(",")) == m.default_geometry.as_tuple()
    lim = re.search(r"limits\[PARAKIN_PRS3_NLIMITS\] = \{([^}]*)\}", code).group(1)
    assert [float(x) for x in lim.split(",")] == [float(v) for pair in m.limits.values() for v in pair]

    folder = tmp_path / "lib"
    export_c(m, folder)
    inertia = m.inertial_parameters()
    rng = np.random.default_rng(5)
    g = np.array([0.3, np.radians(30), 0.645]) + rng.uniform(-0.05, 0.05, (20, 3))
    g[7, 1] = 1.3  # beyond the S joints' cones: the cycle must say 2
    gd, gdd = rng.normal(size=g.shape), rng.normal(size=g.shape)
    q = m.inverse_kinematics(g, limits=False)
    rows = ",\n".join("{" + ", ".join(repr(float(x)) for x in row) + "}" for row in np.hstack([q, g, gd, gdd]))
    main_c = (f"#define PRS3_INERTIA prs3_inertia\nstatic const double prs3_inertia[{len(inertia)}] = "
              "{" + ", ".join(repr(float(x)) for x in inertia) + "};\n" + code + f"""
static const double data[{len(g)}][12] = {{{rows}}};
int main(void)
{{
    for (int i = 0; i < {len(g)}; ++i) {{
        double pose[3] = {{0.3, 0.6, 0.645}}, force[3] = {{0.0, 0.0, 0.0}};
        const int s = cycle(data[i], pose, data[i] + 3, data[i] + 6, data[i] + 9, force);
        printf("%d %.17g %.17g %.17g %.17g %.17g %.17g\\n", s, pose[0], pose[1], pose[2], force[0], force[1], force[2]);
    }}
    return 0;
}}
""")
    (folder / "cycle.c").write_text(main_c)
    proc = subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", str(folder / "cycle.c"),
                           str(folder / "parakin_prs3.c"), "-I", str(folder), "-lm", "-o", str(folder / "cycle")],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    out = np.array([line.split() for line in subprocess.run([str(folder / "cycle")], capture_output=True,
                                                             text=True, check=True).stdout.splitlines()], float)
    status, pose, force = out[:, 0], out[:, 1:4], out[:, 4:7]
    inside = m.joint_limits(g, errors="mask").valid
    assert not inside[7] and inside.sum() == len(g) - 1
    np.testing.assert_array_equal(status, np.where(inside, 0, 2))
    np.testing.assert_allclose(pose, g, rtol=0, atol=1e-10)  # Newton to 1e-12 in q; cond(J_q) ~ 10 here
    ref = m.inverse_dynamics(g[inside], gd[inside], gdd[inside], gravity=[0.0, 0.0, -9.81]).force
    np.testing.assert_allclose(force[inside], ref, rtol=1e-12, atol=1e-9)
