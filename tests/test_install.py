"""`pip install .` gives a package that works outside the source tree."""

from __future__ import annotations

import glob
import hashlib
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

from conftest import SESSION_CACHE

from parakin.runtime import c_build, c_sources
from parakin.runtime.artifacts import manifest

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = r"""
import sys, numpy as np
import parakin
assert parakin.__file__.startswith(sys.argv[1]), parakin.__file__   # the installed copy, not the tree
from parakin import prs3
from parakin.mechanism import Mechanism
g = [0.3, 0.7, 0.645]
a = prs3.inverse_acceleration(g, [1, 0.2, 0], [0, 0, 0])
b = prs3.inverse_acceleration(g, [1, 0.2, 0], [0, 0, 0], backend="casadi")
assert np.allclose(a, b, rtol=1e-14, atol=0)
t = Mechanism("tricept")
q = t.inverse_kinematics([0.1, -0.05, 0.6])
assert np.allclose(t.forward_kinematics(q, g0=[0.05, 0, 0.62]), [0.1, -0.05, 0.6], atol=1e-9)
# a description file: derived from the installed parakin.derive into the cache
m = Mechanism(sys.argv[2])
assert np.allclose(m.inverse_kinematics([0.1, 0.3, 0.45]), Mechanism("rps3").inverse_kinematics([0.1, 0.3, 0.45]))
print("ok")
"""

LOAD_FOLDER = r"""
import sys, numpy as np
import parakin
assert parakin.__file__.startswith(sys.argv[1]), parakin.__file__
from parakin.mechanism import Mechanism
m = Mechanism(sys.argv[2])
assert np.allclose(m.inverse_kinematics([0.1, 0.3, 0.45]), Mechanism("rps3").inverse_kinematics([0.1, 0.3, 0.45]))
print("ok")
"""


def _builtin_kernels_from_the_session_cache(cache: Path, mechanisms=("prs3", "rps3", "tricept")) -> list[str]:
    """Copy into ``cache`` the session cache's compiled kernels of the built-in ``mechanisms``
    built from this tree's C (their record holds its sha256); returns their names.

    An entry's name hashes the C source it is built from (the kernel cut from the generated
    files, with the compiler and the CPU), so the installed copy finds one only if the C it
    ships is byte for byte this tree's, and the library depends on nothing else (the kernels
    include only <math.h>): compiling them again from the installed copy would test nothing
    more and costs ~40 CPU seconds of cc -O3.  The derived description's kernels are still
    compiled from the installed copy (the session's cache has none of them)."""
    copied, cc = [], c_build.find_compiler()
    for mech in mechanisms:
        for name in [*manifest(mech)["signatures"], c_sources.FORWARD, c_sources.CONDITION, c_sources.SIMULATION]:
            source, _ = c_sources.kernel_source(mech, name)
            checked = {"kernel_source_sha256": hashlib.sha256(source).hexdigest(), "compiler": c_build.compiler_id(cc),
                       "flags": list(c_build.C_FLAGS)}
            for lib in sorted(SESSION_CACHE.glob(f"{mech}_{name}_*.so")):
                if c_build.verified_library(lib, checked) is not None:
                    cache.mkdir(exist_ok=True)
                    for path in (lib, c_build.library_record(lib)):
                        shutil.copy2(path, cache / path.name)
                    copied.append(lib.name)
    return copied


def test_wheel_installs_and_works(tmp_path, fresh_cache):
    wheels = tmp_path / "wheels"
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "-v", "--no-deps", "-w", str(wheels), str(ROOT)],
                           check=True, capture_output=True, text=True)
    # a quiet build: no deprecated license table, no undeclared data folders (setuptools' warnings)
    log = build.stdout + build.stderr
    for warning in ("BuildBackendWarning", "SetuptoolsDeprecationWarning", "Package would be ignored",
                    "Installing '"):
        assert warning not in log, warning
    target = tmp_path / "site"
    wheel = glob.glob(str(wheels / "parakin-*.whl"))[0]
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target", str(target), wheel],
                   check=True, capture_output=True)
    desc = tmp_path / "my_rps.toml"
    desc.write_text((ROOT / "src/parakin/mechanisms/rps3.toml").read_text().replace('name = "rps3"', 'name = "my_rps"'))
    # a cache of the installed copy's own: no derived description in it (the two derivations below
    # run from the installed parakin.derive), the built-in kernels the session has compiled in it
    _builtin_kernels_from_the_session_cache(fresh_cache)
    env = dict(os.environ, PYTHONPATH=str(target), PARAKIN_CACHE_DIR=str(fresh_cache))
    out = subprocess.run([sys.executable, "-c", SCRIPT, str(target), str(desc)], cwd=tmp_path, env=env,
                         capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr
    # the documented command line, from the installed package (no repository on the path)
    derived = tmp_path / "derived"
    cli = subprocess.run([sys.executable, "-m", "parakin.derive", "--description", str(desc), "--out", str(derived),
                          "--quiet"], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert cli.returncode == 0, cli.stderr
    manifest = (derived / "my_rps" / "MANIFEST.json").read_text()
    assert str(target) not in manifest and "parakin/derive/generate.py" in manifest
    load = subprocess.run([sys.executable, "-c", LOAD_FOLDER, str(target), str(derived / "my_rps")], cwd=tmp_path,
                          env=env, capture_output=True, text=True)
    assert load.returncode == 0 and load.stdout.strip().endswith("ok"), load.stderr
    # the metadata declares what the runtime imports (tqdm: the progress bars) and the license
    with zipfile.ZipFile(wheel) as zf:
        meta = zf.read(next(n for n in zf.namelist() if n.endswith(".dist-info/METADATA"))).decode()
    requires = [ln.split(":", 1)[1].strip() for ln in meta.splitlines() if ln.startswith("Requires-Dist:")]
    core = sorted(r.split("<")[0].split(">")[0].split("=")[0] for r in requires if "extra ==" not in r)
    assert core == ["casadi", "numpy", "tqdm"] and "License-Expression: MIT" in meta, (core, meta[:400])
    # the README's first command from the installed copy (figures: the [plot] extra, here from the test
    # venv), with every warning an error: it succeeds and prints nothing on stderr (no terminal here,
    # so no progress bar either)
    run = subprocess.run([sys.executable, "-W", "error", "-m", "parakin", "simulate", "--preset", "sprint-z3", "--out",
                          str(tmp_path / "results")], cwd=tmp_path, env=env, capture_output=True, text=True)
    # (backend 'auto' compiles a C kernel the cache does not hold yet and says so, one line each:
    # the announcement issue 29 keeps; nothing else may appear)
    other = [ln for ln in run.stderr.splitlines() if not ln.startswith("compiling C kernels for prs3: ")]
    assert run.returncode == 0 and other == [], run.stderr[-2000:]
    assert "wrote " in run.stdout and (tmp_path / "results" / "fig4a_actuated_joints.png").is_file()
