"""generated/: fresh, self-describing, importable without SymPy or CasADi."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
GEN = ROOT / "generated" / "prs3"


@pytest.mark.parametrize("name", ["prs3", "rps3", "tricept"])
def test_generated_is_fresh_relative_to_derive(name):
    """The cheap check (the full one, regenerate-and-diff, is `make check-generated`)."""
    from parakin.derive.generate import inputs_digest

    from parakin.mechanisms import load

    manifest = json.loads((GEN.parent / name / "MANIFEST.json").read_text())
    assert manifest["inputs_digest"] == inputs_digest(load(name).text), (
        "derive/, the model sources or the description changed after generated/ was written: run `make regenerate`"
    )


def test_manifest_hashes_match_files():
    import hashlib

    manifest = json.loads((GEN / "MANIFEST.json").read_text())
    for rel, digest in manifest["files"].items():
        assert hashlib.sha256((GEN.parent / rel).read_bytes()).hexdigest() == digest, rel


@pytest.mark.parametrize("name", ["numpy_prs3.py", "prs3_kernels.c", "prs3_kernels.h",
                                  "casadi/prs3_casadi.c", "casadi/prs3_casadi.h"])
def test_text_files_carry_a_generated_header(name):
    head = (GEN / name).read_text()[:2000]
    assert "GENERATED FILE -- do not edit by hand" in head
    assert "Regenerate: make regenerate" in head
    assert "Inputs digest: sha256:" in head
    if name.endswith((".py", "kernels.c")):
        assert "inverse_acceleration:" in head  # op counts


def test_numpy_module_needs_neither_sympy_nor_casadi():
    code = (
        "import sys; sys.modules['sympy'] = None; sys.modules['casadi'] = None\n"
        "import numpy as np\n"
        "from parakin import prs3\n"
        "q = prs3.inverse_acceleration([0.3, 0.7, 0.645], [1, 0.2, 0], [0, 0, 0], backend='numpy')\n"
        "assert np.all(np.isfinite(q)) and 'sympy' not in [m.split('.')[0] for m in sys.modules if sys.modules[m]]\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0 and "ok" in out.stdout, out.stderr


def test_importing_parakin_does_not_compile_or_import_casadi():
    code = ("import sys, parakin, parakin.prs3, parakin.screws.limb, parakin.screws.parallel\n"
            "print('casadi' in sys.modules, 'sympy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_casadi_functions_have_named_ports():
    import casadi as ca

    f = ca.Function.load(str(GEN / "casadi" / "prs3_inverse_acceleration.casadi"))
    assert f.name_in() == ["g", "g_dot", "g_ddot", "geometry"]
    assert f.name_out() == ["q_a_ddot", "min_reach", "min_transmission"]
    out = f(g=[0.3, 0.7, 0.645], g_dot=[1, 0.2, 0], g_ddot=[0, 0, 0], geometry=[0.25, 0.3125, 0.54])
    from parakin import prs3

    np.testing.assert_allclose(np.asarray(out["q_a_ddot"]).ravel(),
                               prs3.inverse_acceleration([0.3, 0.7, 0.645], [1, 0.2, 0], [0, 0, 0]), rtol=1e-14)


def test_casadi_generated_c_compiles_and_agrees(tmp_path):
    """CasADi's C of the Functions builds and gives the same numbers."""
    import ctypes

    lib = tmp_path / "prs3_casadi.so"
    subprocess.run(["cc", "-O2", "-fPIC", "-shared", str(GEN / "casadi" / "prs3_casadi.c"), "-o", str(lib), "-lm"],
                   check=True, capture_output=True)
    so = ctypes.CDLL(str(lib))
    fn = so.prs3_inverse_kinematics
    fn.restype = ctypes.c_int
    D = ctypes.POINTER(ctypes.c_double)
    g = (ctypes.c_double * 3)(0.3, 0.7, 0.645)
    geo = (ctypes.c_double * 3)(0.25, 0.3125, 0.54)
    q, rad = (ctypes.c_double * 3)(), (ctypes.c_double * 3)()
    args = (D * 2)(ctypes.cast(g, D), ctypes.cast(geo, D))
    res = (D * 2)(ctypes.cast(q, D), ctypes.cast(rad, D))
    fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int]
    sizes = [ctypes.c_longlong() for _ in range(4)]  # sz_arg, sz_res, sz_iw, sz_w
    so.prs3_inverse_kinematics_work(*[ctypes.byref(x) for x in sizes])
    iw = (ctypes.c_longlong * max(1, sizes[2].value))()
    w = (ctypes.c_double * max(1, sizes[3].value))()
    assert fn(args, res, iw, w, 0) == 0
    from parakin import prs3

    np.testing.assert_allclose(list(q), prs3.inverse_kinematics([0.3, 0.7, 0.645]), rtol=1e-14)
