"""The standalone C library's joint-limit check and condition number (parakin export-c, issue 15
item 5): compiled with the strict flags, its results against the Python API and against limits
placed from the actuator positions that inverse kinematics gives, and the header's limits vector
against the description's.  (Its other functions: tests/test_forward_c.py.)"""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest

from parakin.export.c_library import export_c
from parakin.mechanism import get
from parakin.runtime import evaluators as ev

MECHANISMS = ["prs3", "rps3", "tricept", "delta", "exechon"]
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2"]
EPS = np.finfo(float).eps


def _driver(name: str, n_geo: int, n_lim: int, ng: int) -> str:
    """Reads n, g (n x ng), geometry, limits, L; writes limit_check's margins (the single-sample
    function, then the batch one), the condition numbers and their status bytes (as doubles)."""
    p = f"parakin_{name}_"
    return f"""#include <stdio.h>
#include <stdlib.h>
#include "parakin_{name}.h"
static void rd(double *x, size_t k) {{ if (fread(x, sizeof(double), k, stdin) != k) exit(3); }}
static void wr(const double *x, size_t k) {{ fwrite(x, sizeof(double), k, stdout); }}
int main(void)
{{
    long n;
    if (fread(&n, sizeof(long), 1, stdin) != 1) return 3;
    double *g = malloc(sizeof(double) * {ng} * n), *m1 = malloc(sizeof(double) * n);
    double *mb = malloc(sizeof(double) * n), *cond = malloc(sizeof(double) * n);
    unsigned char *st = malloc(n);
    double geometry[{n_geo}], limits[{n_lim}], L;
    rd(g, {ng} * n); rd(geometry, {n_geo}); rd(limits, {n_lim}); rd(&L, 1);
    for (long i = 0; i < n; ++i) {p}limit_check_1(g + {ng} * i, limits, geometry, m1 + i);
    {p}limit_check(n, g, limits, geometry, mb);
    {p}condition(n, g, geometry, L, cond, st);
    wr(m1, n); wr(mb, n); wr(cond, n);
    for (long i = 0; i < n; ++i) {{ double s = st[i]; wr(&s, 1); }}
    return 0;
}}
"""


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
@pytest.mark.parametrize("name", MECHANISMS)
def test_exported_limit_check_and_condition_number_match_the_python_api(name, tmp_path):
    m = get(name)
    folder = tmp_path / "lib"
    export_c(m, folder)
    header = (folder / f"parakin_{name}.h").read_text()
    # the header's limits vector: the description's values, in the kernels' order
    rows = re.findall(r"limits\[(\d+)\], limits\[(\d+)\] = (.+?) \((\w+)\): (\S+), (\S+) \[(\w+)\]", header)
    assert [r[2] for r in rows] == list(m.limits)
    assert [(float(r[4]), float(r[5])) for r in rows] == [tuple(map(float, v)) for v in m.limits.values()]
    assert f"#define PARAKIN_{name.upper()}_NLIMITS {2 * len(m.limits)}" in header
    assert f"long parakin_{name}_condition(" in header
    proc = subprocess.run(["make", "-C", str(folder), "CC=gcc"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    run = subprocess.run([str(folder / "example")], capture_output=True, text=True)
    assert run.returncode == 0 and "inside the joint limits: yes" in run.stdout and "(status 0)" in run.stdout

    ng, geo = len(m.coordinates), np.array(m.default_geometry.as_tuple())
    lim = np.array(list(m.limits.values()), dtype=float)
    (folder / "driver.c").write_text(_driver(name, len(geo), lim.size, ng))
    proc = subprocess.run(["gcc", *FLAGS, str(folder / "driver.c"), str(folder / f"libparakin_{name}.a"), "-lm",
                           "-o", str(folder / "driver")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr

    # reachable poses in the declared workspace box widened to twice its size: 15-75 % of them are
    # beyond a limit, depending on the mechanism (asserted below)
    rng = np.random.default_rng(11)
    box = np.array([dict((c, (lo, hi)) for c, lo, hi in m.spec.workspace)[c] for c in m.coordinates], dtype=float)
    mid, width = box.mean(axis=1), box[:, 1] - box[:, 0]
    g = rng.uniform(mid - width, mid + width, (1000, ng))
    reachable = m.inverse_kinematics(g, errors="mask", limits=False).valid
    g = np.ascontiguousarray(g[reachable][:200])
    n = len(g)
    # limits placed from the actuator positions: the first stroke (or crank) limit's max just below
    # the first actuator's value at pose 0 -- so pose 0 must be beyond it, whatever the angles say
    q = m.inverse_kinematics(g, limits=False)
    first = 0  # every built-in lists its first limb's actuator limit first (checked by the name)
    assert list(m.limits)[0].endswith(" stroke")
    placed = lim.copy()
    placed[first, 1] = q[0, 0] - 1e-6
    L = m.characteristic_length(tuple(geo))

    def run_driver(limits):
        data = [np.array([n], np.int64).tobytes(), g.tobytes(), geo.tobytes(), limits.tobytes(),
                np.array([L]).tobytes()]
        out = subprocess.run([str(folder / "driver")], input=b"".join(data), capture_output=True, check=True).stdout
        return np.frombuffer(out, dtype=np.float64).reshape(4, n)

    single, batch, cond, status = run_driver(lim)
    np.testing.assert_array_equal(batch, single)
    # the margins: the Python API's (backend 'numpy', the same formulas: rounding only)
    # limit_check (only its sign is meant): the generated NumPy evaluator
    # (the same formulas: rounding only), and its sign is the Python API's verdict
    ref = ev.evaluate("limit_check", {"g": g, "limits": lim.reshape(-1)}, tuple(geo), n, "numpy",
                      m.key)["min_limit_margin"][:, 0]
    np.testing.assert_allclose(single, ref, rtol=0, atol=1e-13)
    verdict = m.joint_limits(g, errors="mask").valid
    assert np.array_equal(single >= 0, verdict) and 0 < verdict.sum() < n
    placed_single, _, _, _ = run_driver(np.ascontiguousarray(placed))
    assert placed_single[0] < 0  # beyond the placed limit by 1e-6 of the actuator's unit
    # the condition number: against LAPACK (backend 'numpy'); the one-sided Jacobi's error is a
    # few eps cond, LAPACK's a few hundred at worst (tests/test_condition_c.py): 512 eps (1 + cond)
    assert np.all(status == 0)
    lapack = m.conditioning(g, backend="numpy", limits=False)
    assert np.all(np.abs(cond - lapack) <= 512 * EPS * (1 + lapack) * lapack)


@pytest.mark.parametrize("name", ["prs3", "delta"])
def test_the_header_names_the_descriptions_default_values(name, tmp_path):
    """The header's initializer macros, compiled and printed by C (%.17g), are the Python API's
    geometry, home pose, limits vector, inertial parameters and gravity, exactly."""
    m = get(name)
    export_c(m, tmp_path)
    up = name.upper()
    arrays = {"GEOMETRY": (f"PARAKIN_{up}_NGEOMETRY", f"PARAKIN_{up}_DEFAULT_GEOMETRY", m.default_geometry.as_tuple()),
              "HOME": (f"PARAKIN_{up}_NG", f"PARAKIN_{up}_HOME_POSE", m.home_pose),
              "LIMITS": (f"PARAKIN_{up}_NLIMITS", f"PARAKIN_{up}_DEFAULT_LIMITS",
                         [float(v) for pair in m.limits.values() for v in pair]),
              "INERTIA": (f"PARAKIN_{up}_NINERTIA", f"PARAKIN_{up}_DEFAULT_INERTIA", m.inertial_parameters()),
              "GRAVITY": ("3", f"PARAKIN_{up}_DEFAULT_GRAVITY", m.spec.gravity)}
    body = "".join(f"    {{ const double x[{n}] = {init}; for (unsigned k = 0; k < sizeof x / sizeof *x; ++k) "
                   f'printf("{key} %.17g\\n", x[k]); }}\n' for key, (n, init, _) in arrays.items())
    (tmp_path / "defaults.c").write_text(f'#include <stdio.h>\n#include "parakin_{name}.h"\nint main(void)\n{{\n'
                                         f"{body}    return 0;\n}}\n")
    proc = subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-I", str(tmp_path),
                           str(tmp_path / "defaults.c"), "-o", str(tmp_path / "defaults")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    lines = subprocess.run([str(tmp_path / "defaults")], capture_output=True, text=True, check=True).stdout.split("\n")
    for key, (_, _, ref) in arrays.items():
        got = [float(line.split()[1]) for line in lines if line.startswith(key + " ")]
        assert got == [float(x) for x in ref], key


def test_exported_warm_started_forward_kinematics_keeps_the_start_chart(tmp_path):
    """forward_kinematics_continuous_1 of the exported library (compiled -std=c99 -O0 -Werror): a
    set point psi 0 -> 2 pi warm-started from the last pose is followed (no 2 pi jump), a start
    in the flipped chart (psi - pi, -theta) gets it back; the canonical _1 reports 2 pi as 0."""
    m = get("prs3")
    export_c(m, tmp_path)
    psi = np.linspace(0.0, 2 * np.pi, 13)
    g = np.column_stack([psi, np.full(13, np.radians(40)), np.full(13, 0.645)])
    g = np.vstack([g, [g[4, 0] - np.pi, -g[4, 1], g[4, 2]]])  # the flipped chart of sample 4
    q = m.inverse_kinematics(g)
    rows = ",\n".join("{" + ", ".join(repr(float(x)) for x in r) + "}" for r in np.hstack([q, g]))
    (tmp_path / "drive.c").write_text(f"""#include <stdio.h>
#include "parakin_prs3.h"
static const double data[{len(g)}][6] = {{{rows}}};
int main(void)
{{
    const double geometry[PARAKIN_PRS3_NGEOMETRY] = PARAKIN_PRS3_DEFAULT_GEOMETRY;
    double last[3] = {{0.0, 0.6981317007977318, 0.645}}, out[3], canonical[3], res;
    for (int i = 0; i < {len(g)}; ++i) {{
        const double *start = i == {len(g) - 1} ? data[i] + 3 : last;
        double g0[3] = {{start[0] + 1e-3, start[1] + 1e-3, start[2]}};
        int s = parakin_prs3_forward_kinematics_continuous_1(data[i], g0, geometry, 1e-12, 40, out, &res);
        s |= parakin_prs3_forward_kinematics_1(data[i], g0, geometry, 1e-12, 40, canonical, &res);
        printf("%d %.17g %.17g %.17g %.17g\\n", s, out[0], out[1], out[2], canonical[0]);
        for (int k = 0; k < 3; ++k) last[k] = out[k];
    }}
    return 0;
}}
""")
    proc = subprocess.run(["gcc", "-std=c99", "-O0", "-Wall", "-Wextra", "-Werror", "-I", str(tmp_path),
                           str(tmp_path / "drive.c"), str(tmp_path / "parakin_prs3.c"), "-lm", "-o",
                           str(tmp_path / "drive")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    out = np.array([line.split() for line in subprocess.run([str(tmp_path / "drive")], capture_output=True,
                                                             text=True, check=True).stdout.splitlines()], float)
    assert (out[:, 0] == 0).all()
    # Newton's tolerance 1e-12 on q: the pose within ~1e-11
    assert np.abs(out[:, 1:4] - g).max() < 1e-10
    assert abs(out[12, 4]) < 1e-10  # (the canonical one: 2 pi is 0)
