"""Workspace and capability maps (parakin.analysis.workspace), against independent computations:

* reach and actuation singularity of the 3-PRS from its closed form written
  here (the paper's pose, Eqs. 21, 24-26: rod i reaches iff the horizontal
  distance |A_i - B_i|_xy <= l3; its cosine with the slider is
  sqrt(1 - |A_i - B_i|_xy^2 / l3^2));
* J singular from numpy's SVD of the generic engine's J
  (Mechanism.manipulator: the description's screws in NumPy, not the
  generated code), scaled here as documented;
* capability figures by brute force: directions sampled densely, platform
  motion and actuator rates by CasADi AD of the closed-form pose and inverse
  kinematics (tests/_support.py), neither J nor its inverse.
"""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pytest
from _support import BETA, leg_ik_casadi, prs3_ik_casadi, prs3_pose_paper

from parakin.analysis import workspace as ws
from parakin.analysis.workspace import capability as ws_capability
from parakin.mechanism import get

A, B, L3 = 0.25, 0.3125, 0.54
TOL = 1e-4  # the default singularity_tol
WIDE = ([-np.pi, 0.0, 0.3], [np.pi, np.radians(120), 0.9])  # beyond the Sprint Z3's box: every status


# -- independent closed forms -----------------------------------------------------------------
def rod_horizontal(g):
    """|A_i - B_i|_xy (n, 3) of the 3-PRS from the paper's pose."""
    out = []
    for gi in g:
        r, R = prs3_pose_paper(gi, A)
        row = []
        for beta in BETA:
            Ai = r + R @ (A * np.array([np.cos(beta), np.sin(beta), 0.0]))
            Bi = B * np.array([np.cos(beta), np.sin(beta), 0.0])
            row.append(np.hypot(*(Ai - Bi)[:2]))
        out.append(row)
    return np.array(out)


def svd_inverse_condition(mech, g, length):
    """sigma_min / sigma_max of the unit-scaled J (moment columns / L, constraint rows
    unit length) of the generic engine, by numpy SVD."""
    J = mech.manipulator(g).J
    f = mech.f
    J = J * np.array([1, 1, 1, 1 / length, 1 / length, 1 / length])
    J[..., f:, :] /= np.linalg.norm(J[..., f:, :], axis=-1, keepdims=True)
    s = np.linalg.svd(J, compute_uv=False)
    return s[..., -1] / s[..., 0]


# -- status codes ------------------------------------------------------------------------------
def test_status_reach_and_transmission_against_the_closed_form():
    rng = np.random.default_rng(7)
    g = rng.uniform(*WIDE, (3000, 3))
    m = ws.workspace_map("prs3", g, quantities=("transmission",), chunk=700)
    d = rod_horizontal(g)
    margin = np.abs(d - L3).min(axis=1)
    keep = margin > 1e-9  # decisions within rounding of the boundary are not tested here (below they are)
    unreach = (d > L3).any(axis=1)
    assert unreach[keep].any() and (~unreach[keep]).any()
    st = m["status"]
    np.testing.assert_array_equal(st[keep] == ws.UNREACHABLE, unreach[keep])
    worst = np.argmax(d, axis=1) + 1  # the smallest reach 1 - d^2/l3^2
    np.testing.assert_array_equal(m["limb"][keep & unreach], worst[keep & unreach])
    bits = ((d > L3) * (1 << np.arange(3))).sum(axis=1)
    np.testing.assert_array_equal(m["limbs"][keep & unreach], bits[keep & unreach])
    # where every rod reaches: the smallest rod cosine, to the rounding of a square root of
    # a difference (relative eps / c^2; c > 1e-3 here gives < 1e-9 absolute)
    reach = ~unreach & keep
    cos = np.sqrt(np.clip(1 - (d / L3) ** 2, 0, None)).min(axis=1)
    sel = reach & (cos > 1e-3)
    np.testing.assert_allclose(m["transmission"][sel], cos[sel], rtol=0, atol=1e-9)
    assert np.isnan(m["transmission"][unreach & keep]).all()
    # actuation singularity exactly where the smallest cosine <= tol (none of these samples is that close)
    assert not ((st == ws.ACTUATION_SINGULARITY) & (cos > 1e-3)).any()


def _bisect(f, lo, hi, n=200):
    """x in [lo, hi] with f changing sign, to the resolution of doubles."""
    flo = f(lo)
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if (f(mid) > 0) == (flo > 0):
            lo, flo = mid, f(mid)
        else:
            hi = mid
    return lo, hi


@pytest.mark.parametrize("psi", [0.0, 0.4, -2.0])
def test_status_at_the_reach_boundary(psi):
    """Along theta at fixed psi (reach does not depend on z) a rod reaches its horizontal
    limit; just beyond: unreachable by that rod; just inside with cosine 0.5 tol: actuation
    singularity of that rod; further inside (cosine 0.05): reachable."""
    z = 0.6

    def excess(theta):
        return rod_horizontal(np.array([[psi, theta, z]])).max() - L3

    lo, hi = _bisect(excess, 0.0, np.radians(150))
    limb = int(np.argmax(rod_horizontal(np.array([[psi, hi, z]])))) + 1

    def cosine(theta):
        return np.sqrt(max(0.0, 1 - (rod_horizontal(np.array([[psi, theta, z]])).max() / L3) ** 2))

    th_half_tol = _bisect(lambda t: cosine(t) - 0.5 * TOL, 0.0, lo)[0]
    th_regular = _bisect(lambda t: cosine(t) - 0.05, 0.0, lo)[0]
    g = np.array([[psi, hi + 1e-9, z], [psi, th_half_tol, z], [psi, th_regular, z]])
    # (far beyond the example joint limits: the mechanism's own singularities, limits not checked)
    m = ws.workspace_map("prs3", g, quantities=("transmission", "pivot_ratio"), limits=False)
    assert m["status"].tolist() == [ws.UNREACHABLE, ws.ACTUATION_SINGULARITY, ws.REACHABLE]
    assert m["limb"].tolist() == [limb, limb, 0]
    # the cosine to the accuracy a square root of a difference has there (~eps / c)
    np.testing.assert_allclose(m["transmission"][1:], [0.5 * TOL, 0.05], rtol=1e-6)


def test_constraint_singularity_against_svd_of_J():
    """J singular while every rod transmits (the 3-PRS has such poses at large theta):
    located by a sign change of det J (numpy, generic engine) and checked by its SVD."""
    mech = get("prs3")
    found = []
    for psi, lo, hi in ((1.0, np.radians(55), np.radians(65)), (0.3, np.radians(95), np.radians(105))):
        def det(theta):
            return np.linalg.det(mech.manipulator(np.array([psi, theta, 0.645])).J)

        a, b = _bisect(det, lo, hi)
        found.append([psi, 0.5 * (a + b), 0.645])
        found += [[psi, 0.5 * (a + b) - 0.05, 0.645], [psi, 0.5 * (a + b) + 0.05, 0.645]]
    g = np.array(found)
    # (beyond the example joint limits: the mechanism's own singularities, limits not checked)
    m = ws.workspace_map("prs3", g, quantities=("transmission", "pivot_ratio", "condition"), limits=False)
    inv_cond = svd_inverse_condition(mech, g, A)
    assert m["status"].tolist() == [ws.CONSTRAINT_SINGULARITY, ws.REACHABLE, ws.REACHABLE] * 2
    assert (inv_cond[::3] < 1e-10).all() and (inv_cond[1::3] > 10 * TOL).all() and (inv_cond[2::3] > 10 * TOL).all()
    assert (m["transmission"] > 0.3).all()  # the rods transmit well there
    assert (m["limb"][::3] == 0).all()
    # with singularity_tol = 0 the pivot ratio test passes, but the twists cannot be computed to
    # the accuracy contract of forward_velocity there: still singular (by the smaller measure), never overflow
    zero = ws.workspace_map("prs3", g[::3], quantities=ws.CAPABILITY, singularity_tol=0.0, limits=False)
    assert zero["status"].tolist() == [ws.CONSTRAINT_SINGULARITY] * 2
    assert np.isnan(zero["speed_rotation"]).all()
    # the condition number is the SVD's (exact, not a bound)
    np.testing.assert_allclose(1 / m["condition"][1::3], inv_cond[1::3], rtol=1e-10)
    np.testing.assert_allclose(1 / m["condition"][2::3], inv_cond[2::3], rtol=1e-10)


def test_singular_status_consistent_with_svd_on_random_samples():
    """The QR pivot ratio bounds 1/cond from above: status 3 implies sigma_min/sigma_max <= tol;
    a J well conditioned by the SVD is never reported singular."""
    mech = get("prs3")
    rng = np.random.default_rng(11)
    g = rng.uniform(*WIDE, (1500, 3))
    m = ws.workspace_map(mech, g, quantities=("pivot_ratio",))
    reach = m["status"] != ws.UNREACHABLE
    inv_cond = np.full(len(g), np.nan)
    inv_cond[reach] = svd_inverse_condition(mech, g[reach], A)
    st = m["status"]
    assert (inv_cond[st == ws.CONSTRAINT_SINGULARITY] <= TOL).all()
    assert not np.isin(st[reach & (inv_cond > TOL)], [ws.CONSTRAINT_SINGULARITY]).any()
    assert (m["pivot_ratio"][reach] >= inv_cond[reach] * (1 - 1e-12)).all()


def test_overflow_status():
    m = ws.workspace_map("tricept", np.array([[0.1, 0.1, 1e200], [0.1, 0.1, 0.6]]))
    assert m["status"].tolist() == [ws.OVERFLOW, ws.REACHABLE]
    for q in ws.KINEMATIC + ws.CAPABILITY:
        assert np.isnan(m[q][0]) and np.isfinite(m[q][1])
    m = ws.workspace_map("prs3", np.array([[0.0, 0.1, 1e308]]))
    assert m["status"].tolist() == [ws.OVERFLOW]


# -- capability figures: brute force with AD ------------------------------------------------------
def _pose_casadi(kind):
    """(r(g), R(g)) of the closed-form poses (as in tests/_support.py), in CasADi."""
    import casadi as ca

    g = ca.SX.sym("g", 3)

    def Rz(q):
        return ca.vertcat(ca.horzcat(ca.cos(q), -ca.sin(q), 0), ca.horzcat(ca.sin(q), ca.cos(q), 0), ca.horzcat(0, 0, 1))

    def Rx(q):
        return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, ca.cos(q), -ca.sin(q)), ca.horzcat(0, ca.sin(q), ca.cos(q)))

    def Ry(q):
        return ca.vertcat(ca.horzcat(ca.cos(q), 0, ca.sin(q)), ca.horzcat(0, 1, 0), ca.horzcat(-ca.sin(q), 0, ca.cos(q)))

    if kind in ("prs3", "rps3"):
        a = A if kind == "prs3" else get("rps3").default_geometry.a
        psi, theta, z = g[0], g[1], g[2]
        R = Rz(psi) @ Rx(theta) @ Rz(-psi)
        r = ca.vertcat(-0.5 * a * ca.sin(2 * psi) * (1 - ca.cos(theta)), -0.5 * a * ca.cos(2 * psi) * (1 - ca.cos(theta)), z)
    else:
        R = Rx(g[0]) @ Ry(g[1])
        r = R @ ca.vertcat(0, 0, g[2])
    # J_v = dr/dg; column j of J_w = vee(dR/dg_j R^T)
    Jr = ca.jacobian(r, g)
    cols = []
    for j in range(3):
        dR = ca.reshape(ca.jacobian(ca.vec(R), g)[:, j], 3, 3)
        W = dR @ R.T
        cols.append(ca.vertcat(W[2, 1], W[0, 2], W[1, 0]))
    return ca.Function("maps", [g], [Jr, ca.horzcat(*cols)])


def _brute_force(kind, g, rate, accel, n_phi=200_000):
    """The four figures at pose g by sampling directions; motion and actuator rates and
    accelerations by AD of the closed forms (at rest: q_ddot = q_ddot(g, 0, g_ddot))."""
    mech = get(kind)
    geo = np.array(mech.default_geometry.as_tuple())
    maps = _pose_casadi(kind)
    Jv, Jw = (np.array(x) for x in maps(g))
    _, q_dot, q_ddot = prs3_ik_casadi() if kind == "prs3" else leg_ik_casadi(kind)

    def rates(gd):
        return np.array(q_dot(g, gd, geo)).ravel()

    def accs(gdd):
        return np.array(q_ddot(g, np.zeros(3), gdd, geo)).ravel()

    # translation at zero rotation: g_dot in null(J_w) (one direction for these mechanisms)
    _, s, vh = np.linalg.svd(Jw)
    assert s[-1] < 1e-12 * s[0] and s[1] > 1e-3 * s[0]
    g0 = vh[-1]
    v0 = Jv @ g0
    g0 = g0 / np.linalg.norm(v0)  # |v| = 1, w = 0
    out = {"speed_translation": 1 / np.max(np.abs(rates(g0)) / rate),
           "acceleration_translation": 1 / np.max(np.abs(accs(g0)) / accel)}
    # rotation: g_dot with v . v0 = 0; orthonormal in w, then directions on the unit circle
    _, _, vh = np.linalg.svd((v0 @ Jv)[None, :])
    basis = vh[1:].T  # (3, 2)
    Wb = Jw @ basis
    Q, Rq = np.linalg.qr(Wb)
    basis = basis @ np.linalg.inv(Rq)  # now |J_w basis u| = |u|
    assert np.allclose(np.linalg.norm(Jw @ basis, axis=0), 1)
    phi = np.linspace(0, np.pi, n_phi, endpoint=False)  # |q(u)| is even in u: half the circle
    U = np.stack([np.cos(phi), np.sin(phi)])
    Mr = np.stack([rates(basis[:, k]) for k in range(2)], axis=1)  # rates are linear in g_dot
    Ma = np.stack([accs(basis[:, k]) for k in range(2)], axis=1)
    out["speed_rotation"] = 1 / np.max(np.abs(Mr @ U) / np.asarray(rate)[:, None])
    out["acceleration_rotation"] = 1 / np.max(np.abs(Ma @ U) / np.asarray(accel)[:, None])
    return out


@pytest.mark.parametrize("kind", ["prs3", "rps3", "tricept"])
def test_capability_against_brute_force_with_AD(kind):
    """Sampling error: each |q_i(u(phi))| = |M_i| |cos(phi - phi_i)|, so the nearest of
    2e5 samples of a half circle is within pi/4e5 of the peak: relative error
    <= (pi/4e5)^2 / 2 = 3e-11; AD and J^+ agree to ~1e-13.  Hence 1e-9."""
    mech = get(kind)
    rng = np.random.default_rng(3)
    lo, hi = (np.array([lo for _, lo, _ in mech.spec.workspace]), np.array([hi for _, _, hi in mech.spec.workspace]))
    if kind != "tricept":
        lo[1] = max(lo[1], 0.05)  # off theta = 0, where (psi, theta) are singular coordinates
    g = rng.uniform(lo, hi, (4, 3))
    rate = np.array([0.5, 0.8, 1.3])
    accel = np.array([4.0, 2.5, 6.0])
    m = ws.workspace_map(kind, g, quantities=ws.CAPABILITY, rate_limits=rate, acceleration_limits=accel)
    assert (m["status"] == ws.REACHABLE).all()
    for k in range(len(g)):
        ref = _brute_force(kind, g[k], rate, accel)
        for q in ws.CAPABILITY:
            assert m[q][k] == pytest.approx(ref[q], rel=1e-9), (kind, k, q)


def test_capability_closed_form_equals_general_path():
    """The f = 3 closed form (no SVD) against the general SVD path, all three mechanisms."""
    for kind in ("prs3", "rps3", "tricept"):
        mech = get(kind)
        ax = ws.workspace_grid(mech, 9)
        g = np.stack([x.ravel() for x in np.meshgrid(*ax.values(), indexing="ij")], -1)
        K = np.swapaxes(mech.forward_velocity(g[:, None, :], np.eye(3)), 1, 2)
        L = mech.default_geometry.as_dict()[mech.spec.length]
        fast = ws_capability._capability_rows(K, 3, L, fast=True)
        slow = ws_capability._capability_rows(K, 3, L, fast=False)
        for a, b in zip(fast, slow):
            np.testing.assert_allclose(a, b, rtol=1e-12)


def test_capability_of_a_translational_and_a_rotational_subspace():
    """The general path on synthetic K: a pure translator (K_w = 0) has no rotation
    (figure 0) and its translation figure is 1 / max_i |row_i K_v^-1|; a spherical
    one (K_v = 0) the converse."""
    rng = np.random.default_rng(5)
    Kv = rng.normal(size=(3, 3))
    K = np.concatenate([Kv, np.zeros((3, 3))])[None]
    rows_t, rows_r = ws_capability._capability_rows(K, 3, 0.25)
    np.testing.assert_allclose(rows_t[0], np.linalg.norm(np.linalg.inv(Kv), axis=1), rtol=1e-12)
    assert (rows_r == 0).all()
    assert ws_capability._worst(rows_r, np.ones(3))[0] == 0.0
    K = np.concatenate([np.zeros((3, 3)), Kv])[None]
    rows_t, rows_r = ws_capability._capability_rows(K, 3, 0.25)
    np.testing.assert_allclose(rows_r[0], np.linalg.norm(np.linalg.inv(Kv), axis=1), rtol=1e-12)
    assert (rows_t == 0).all()


def test_capability_scales_with_the_limits_and_is_nan_off_status_0():
    g = np.array([[0.3, 0.5, 0.6], [0.0, 1.9, 0.6]])  # the second is unreachable
    one = ws.workspace_map("prs3", g, quantities=ws.CAPABILITY)
    two = ws.workspace_map("prs3", g, quantities=ws.CAPABILITY, rate_limits=2.0, acceleration_limits=[3.0] * 3)
    assert one["status"].tolist() == [0, 1]
    assert two["speed_rotation"][0] == pytest.approx(2 * one["speed_rotation"][0], rel=1e-14)
    assert two["acceleration_translation"][0] == pytest.approx(3 * one["acceleration_translation"][0], rel=1e-14)
    assert all(np.isnan(one[q][1]) for q in ws.CAPABILITY)


# -- grids, chunks, backends ---------------------------------------------------------------------
def test_grid_forms_and_chunk_independence():
    mech = get("prs3")
    ax = ws.workspace_grid(mech, (4, 3, 2))
    assert [len(a) for a in ax.values()] == [4, 3, 2]
    lo, hi = mech.spec.workspace[1][1:]
    np.testing.assert_allclose(ax["theta"], lo + (np.arange(3) + 0.5) * (hi - lo) / 3)
    edges = ws.workspace_grid(mech, 3, centers=False)
    assert edges["z"][0] == 0.5 and edges["z"][-1] == 0.75
    m = ws.workspace_map(mech, ax, chunk=5)
    assert m.shape == (4, 3, 2) and m.axes is not None
    g = np.stack([x.ravel() for x in np.meshgrid(*ax.values(), indexing="ij")], -1)
    s = ws.workspace_map(mech, g)
    assert s.shape == (24,)
    for k in m:  # the same numbers whatever the chunking (chunks are padded for the C kernels)
        np.testing.assert_array_equal(m[k].ravel(), s[k])
    d = ws.workspace_map(mech, resolution=(4, 3, 2))
    for k in m:
        np.testing.assert_array_equal(d[k], m[k])


def test_results_do_not_depend_on_chunk_boundaries():
    """Bit for bit, also for chunks that are multiples of the kernels' vector width (the C
    loops' epilogue rounds the last samples of a call differently unless padded)."""
    rng = np.random.default_rng(4)
    g = rng.uniform(*WIDE, (4096, 3))
    ref = ws.workspace_map("prs3", g, chunk=4096)
    for chunk in (1024, 333, 64):
        other = ws.workspace_map("prs3", g, chunk=chunk)
        for k in ref:
            np.testing.assert_array_equal(other[k], ref[k], err_msg=f"{k}, chunk {chunk}")


@pytest.mark.parametrize("backend", ["numpy", "casadi"])
def test_backends_agree(backend):
    rng = np.random.default_rng(2)
    g = rng.uniform(*WIDE, (300, 3))
    c = ws.workspace_map("prs3", g, backend="c")
    o = ws.workspace_map("prs3", g, backend=backend)
    np.testing.assert_array_equal(c["status"], o["status"])
    for q in ws.KINEMATIC + ws.CAPABILITY:
        np.testing.assert_allclose(o[q], c[q], rtol=1e-9)


def test_bad_input():
    with pytest.raises(ValueError, match="unknown quantity 'speed'"):
        ws.workspace_map("prs3", quantities=("speed",))
    with pytest.raises(ValueError, match="rate_limits"):
        ws.workspace_map("prs3", rate_limits=[1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match=r"shape \(n, 3\)"):
        ws.workspace_map("prs3", np.zeros((4, 2)))
    with pytest.raises(ValueError, match="NaN"):
        ws.workspace_map("prs3", np.array([[0.0, np.nan, 0.6]]))
    with pytest.raises(ValueError, match="exactly psi, theta, z"):
        ws.workspace_map("prs3", {"psi": [0.0], "theta": [0.1]})
    with pytest.raises(ValueError, match="resolution"):
        ws.workspace_grid("prs3", 0)
    with pytest.raises(ValueError, match="backend"):
        ws.workspace_map("prs3", resolution=2, backend="fortran")
    with pytest.raises(ValueError, match="parameter"):
        ws.workspace_map("prs3", resolution=2, geometry={"a": -1.0})


# -- progress --------------------------------------------------------------------------------------
def test_progress(capsys):
    calls = []
    ws.workspace_map("prs3", resolution=6, chunk=50, progress=lambda done, total: calls.append((done, total)))
    assert calls[-1] == (216, 216) and [c[0] for c in calls] == sorted(c[0] for c in calls) and len(calls) == 5
    ws.workspace_map("prs3", resolution=3)  # stderr is not a terminal here: quiet
    assert capsys.readouterr().err == ""
    ws.workspace_map("prs3", resolution=3, progress=True)
    err = capsys.readouterr().err
    assert "workspace prs3: 100.0% (27/27 poses" in err and err.endswith("\n")


# -- save / load ---------------------------------------------------------------------------------
def test_save_load_round_trip(tmp_path):
    m = ws.workspace_map("prs3", resolution=(3, 2, 2), geometry={"l3": 0.55}, rate_limits=[1, 2, 3])
    path = m.save(tmp_path / "map.npz")
    back = ws.load(path)
    assert back.attrs == json.loads(json.dumps(m.attrs)) and back.attrs["geometry"]["l3"] == 0.55
    assert list(back.axes) == ["psi", "theta", "z"] and back.g is None
    for k in m:
        np.testing.assert_array_equal(back[k], m[k])
        assert back[k].dtype == m[k].dtype
    s = ws.workspace_map("prs3", np.array([[0.1, 0.2, 0.6]]))
    assert ws.load(s.save(tmp_path / "s.npz")).g.tolist() == [[0.1, 0.2, 0.6]]


def test_load_refuses_untrusted_files(tmp_path):
    bad = tmp_path / "obj.npz"
    np.savez(bad, attrs=np.array(["x"], dtype=object), data_status=np.zeros(2, np.int8))
    with pytest.raises(ValueError, match="Python objects"):
        ws.load(bad)
    liar = tmp_path / "liar.npz"
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)})
    with zipfile.ZipFile(liar, "w") as zf:
        zf.writestr("data_status.npy", buf.getvalue())  # a header claiming 8 TB, no data
    with pytest.raises(ValueError, match="shorter than its header"):
        ws.load(liar)
    m = ws.workspace_map("prs3", resolution=2)
    with pytest.raises(ValueError, match="max_bytes"):
        ws.load(m.save(tmp_path / "m.npz"), max_bytes=100)
    (tmp_path / "text.npz").write_text("not a zip")
    with pytest.raises(ValueError, match="not a workspace map"):
        ws.load(tmp_path / "text.npz")


# -- summary ----------------------------------------------------------------------------------------
def prs3_joint_values(g):
    """Slider q, revolute angle and S-joint cone angle of each limb (n, 9: limb 1 q, R, S, limb 2 ...)
    from the paper's pose alone (as tests/test_joint_limits.py): q = A_z - l3 s3_z, the R angle
    from the rail z to the rod about s2, the S angle between the rod and the platform normal."""
    out = np.empty((len(g), 9))
    for n, gi in enumerate(g):
        r, R = prs3_pose_paper(gi, A)
        for i, beta in enumerate(BETA):
            Ai = r + R @ (A * np.array([np.cos(beta), np.sin(beta), 0.0]))
            Bi = B * np.array([np.cos(beta), np.sin(beta), 0.0])
            s3xy = (Ai - Bi)[:2] / L3
            s3 = np.array([*s3xy, np.sqrt(max(0.0, 1 - s3xy @ s3xy))])
            s2 = np.array([np.sin(beta), -np.cos(beta), 0.0])
            out[n, 3 * i] = Ai[2] - L3 * s3[2]
            out[n, 3 * i + 1] = np.arctan2(np.cross([0.0, 0.0, 1.0], s3) @ s2, s3[2])
            out[n, 3 * i + 2] = np.arccos(np.clip(s3 @ R[:, 2], -1.0, 1.0))
    return out


def test_joint_limit_status_against_the_pose():
    """Status 5, its deciding joint and limb, and the two margin quantities against the joint
    values computed here from the pose; random samples over a wide box (every status)."""
    mech = get("prs3")
    lim = np.array(list(mech.limits.values()))
    rng = np.random.default_rng(13)
    g = rng.uniform([-np.pi, 0.0, 0.3], [np.pi, np.radians(110), 1.1], (3000, 3))  # z: strokes crossed too
    m = ws.workspace_map("prs3", g, quantities=("transmission", *ws.LIMITS), chunk=900)
    d = rod_horizontal(g)
    reach = (d < L3).all(axis=1)
    vals = prs3_joint_values(g)
    margin = np.minimum(vals - lim[:, 0], lim[:, 1] - vals)
    cos = np.sqrt(np.clip(1 - (d / L3) ** 2, 0, None)).min(axis=1)
    # decisions within rounding of a limit are not tested here (the margins below are, to 1e-9)
    keep = reach & (np.abs(margin).min(axis=1) > 1e-9) & (cos > 1e-3)
    beyond = (margin < 0).any(axis=1)
    st = m["status"]
    assert (keep & beyond).sum() > 300 and (keep & ~beyond).sum() > 300
    np.testing.assert_array_equal(st[keep] == ws.JOINT_LIMIT, beyond[keep])
    sel = keep & beyond
    np.testing.assert_array_equal(m["joint"][sel], np.argmin(margin[sel], axis=1) + 1)  # crossed by the most
    np.testing.assert_array_equal(m["limb"][sel], np.argmin(margin[sel], axis=1) // 3 + 1)
    bits = ((margin[sel] < 0).reshape(-1, 3, 3).any(axis=2) * (1 << np.arange(3))).sum(axis=1)
    np.testing.assert_array_equal(m["limbs"][sel], bits)
    assert (m["joint"][st != ws.JOINT_LIMIT] == 0).all()
    kinds = np.arange(9) % 3 == 0  # the strokes
    np.testing.assert_allclose(m["stroke_margin"][keep], margin[keep][:, kinds].min(axis=1), rtol=0, atol=1e-9)
    np.testing.assert_allclose(m["joint_margin"][keep], margin[keep][:, ~kinds].min(axis=1), rtol=0, atol=1e-9)
    assert np.isnan(m["stroke_margin"][~reach & (d > L3 * (1 + 1e-9)).any(axis=1)]).all()
    # stroke limits decide too (z beyond the slider travel), not only the S cones
    assert (m["joint"][sel] % 3 == 1).any() and (m["joint"][sel] % 3 == 0).any()
    # the summary: status 5 by deciding limit, the reachable fraction without those poses
    s = ws.summarize(m)
    assert sum(v["count"] for v in s["limits"].values()) == (st == ws.JOINT_LIMIT).sum()
    assert s["reachable_fraction"] == pytest.approx(np.mean(np.isin(st, [0, 2, 3])), abs=1e-12)
    assert "status 5 by the limit crossed by the most" in ws.format_summary(m, s)


def test_joint_limit_status_at_the_cone_boundary():
    """Along theta at fixed psi the S joint of one limb reaches its 70 deg cone: just inside
    status 0, just beyond status 5 with that joint; overrides and limits=False."""
    mech = get("prs3")
    psi, z = 0.4, 0.645
    half = mech.limits["limb 1 S"][1]

    def excess(theta):
        return prs3_joint_values(np.array([[psi, theta, z]]))[0, 2::3].max() - half

    lo, hi = _bisect(excess, 0.0, np.radians(80))
    k = int(np.argmax(prs3_joint_values(np.array([[psi, hi, z]]))[0, 2::3]))
    g = np.array([[psi, lo - 1e-9, z], [psi, hi + 1e-9, z]])
    m = ws.workspace_map("prs3", g, quantities=ws.LIMITS)
    assert m["status"].tolist() == [ws.REACHABLE, ws.JOINT_LIMIT]
    assert m["joint"].tolist() == [0, 3 * k + 3] and m["limb"].tolist() == [0, k + 1]
    lim = np.array(list(mech.limits.values()))
    vals = prs3_joint_values(g)
    expected = np.minimum(vals - lim[:, 0], lim[:, 1] - vals)[:, np.arange(9) % 3 != 0].min(axis=1)
    assert expected[0] > 0 > expected[1]
    np.testing.assert_allclose(m["joint_margin"], expected, rtol=0, atol=1e-12)
    # limits=False: not checked; a wider cone given at run time: inside it
    assert ws.workspace_map("prs3", g, quantities=(), limits=False)["status"].tolist() == [0, 0]
    wider = {f"limb {i} S": (0.0, half + 0.01) for i in (1, 2, 3)}
    assert ws.workspace_map("prs3", g, quantities=(), limits=wider)["status"].tolist() == [0, 0]
    narrow = ws.workspace_map("prs3", g, quantities=(), limits={"limb 2 stroke": (0.0, 0.01)})
    assert narrow["status"].tolist() == [ws.JOINT_LIMIT] * 2 and narrow["joint"][0] == 4
    with pytest.raises(ValueError, match="need the joint limits"):
        ws.workspace_map("prs3", g, quantities=ws.LIMITS, limits=False)
    # (every built-in declares limits now: the 3-RRS test description declares none)
    from pathlib import Path

    rrs3 = Path(__file__).parent / "descriptions" / "rrs3.toml"
    with pytest.raises(ValueError, match="declares no joint limits"):
        ws.workspace_map(str(rrs3), resolution=2, quantities=("joint_margin",))
    with pytest.raises(ValueError, match="unknown limit"):
        ws.workspace_map("prs3", g, limits={"limb 9 S": (0, 1)})


def test_summary_fractions():
    mech = get("prs3")
    ax = ws.workspace_grid(mech, 12, box={"theta": (0.0, np.radians(150))})
    m = ws.workspace_map(mech, ax, limits=False)  # reach alone (the joint limits: test_joint_limit_status_*)
    s = ws.summarize(m)
    g = np.stack([x.ravel() for x in np.meshgrid(*ax.values(), indexing="ij")], -1)
    reach = ~(rod_horizontal(g) > L3).any(axis=1)
    assert 0.1 < s["reachable_fraction"] < 0.95
    assert s["reachable_fraction"] == pytest.approx(reach.mean(), abs=1e-12)  # equal cells
    ok = m["status"].ravel() == 0
    c = m["condition"].ravel()
    assert s["condition_below"]["10.0"] == pytest.approx(np.mean(ok & (c < 10)), abs=1e-12)
    assert s["regular_fraction"] == pytest.approx(ok.mean(), abs=1e-12)
    worst = s["speed_rotation"]
    assert worst["worst"] == pytest.approx(np.nanmin(m["speed_rotation"]))
    at = np.array([worst["at"][c] for c in mech.coordinates])
    one = ws.workspace_map(mech, at[None], quantities=("speed_rotation",), limits=False)
    assert one["speed_rotation"][0] == pytest.approx(worst["worst"], rel=1e-12)


# -- geometry sweep ---------------------------------------------------------------------------------
def test_geometry_sweep_equals_single_maps():
    ax = ws.workspace_grid("prs3", 4)
    sweep = ws.geometry_sweep("prs3", {"a": [0.22, 0.25], "l3": [0.5, 0.54, 0.6]}, ax, quantities=("condition",))
    assert sweep.shape == (6, 4, 4, 4) and len(sweep.attrs["geometries"]) == 6
    assert sweep.attrs["geometries"][1] == {"a": 0.22, "b": 0.3125, "l3": 0.54}  # last name fastest
    for i, geo in enumerate(sweep.attrs["geometries"]):
        one = ws.workspace_map("prs3", ax, geometry=geo, quantities=("condition",))
        for k in one:
            np.testing.assert_array_equal(sweep.geometry(i)[k], one[k])
    with pytest.raises(ValueError, match="second argument"):
        ws.geometry_sweep("prs3", [{}], ax, geometry={})


# -- dask ---------------------------------------------------------------------------------------------
def test_dask_local_cluster_identical_to_in_process():
    da = pytest.importorskip("dask.array")
    distributed = pytest.importorskip("distributed")
    rng = np.random.default_rng(9)
    g = rng.uniform(*WIDE, (5000, 3))
    local = ws.workspace_map("prs3", g)
    sweep_local = ws.geometry_sweep("prs3", [{"l3": 0.5}, {"l3": 0.6}], g, quantities=("condition", "speed_rotation"))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster, \
            distributed.Client(cluster):
        lazy = da.from_array(g, chunks=(1300, 3))
        remote = ws.workspace_map("prs3", lazy)
        sweep = ws.geometry_sweep("prs3", [{"l3": 0.5}, {"l3": 0.6}], lazy, quantities=("condition", "speed_rotation"))
    assert set(remote) == set(local)
    for k in local:  # bit for bit: NaN where NaN, the same doubles elsewhere
        np.testing.assert_array_equal(remote[k], local[k])
        assert remote[k].dtype == local[k].dtype
    for k in sweep_local:
        np.testing.assert_array_equal(sweep[k], sweep_local[k])
    assert np.isin(local["status"], [0, 1, 2, 3, 5]).all() and (local["status"] == 1).any()
    assert (local["status"] == ws.JOINT_LIMIT).any() and (local["joint"] > 0).any()  # packed through dask too
    with pytest.raises(ValueError, match="NaN"):  # checked in the block, as in process
        ws.workspace_map("prs3", da.from_array(np.array([[0.0, np.nan, 0.6]])))


# -- command line ---------------------------------------------------------------------------------
def test_cli_workspace_writes_map_heat_maps_and_summary(tmp_path, capsys):
    from parakin.cli import main

    out = tmp_path / "w"
    argv = ["workspace", "--out", str(out), "--resolution", "6,5,4", "--range", "theta=0,120",
            "--quantity", "condition", "--quantity", "speed_rotation", "--slice", "0.55,0.7"]
    assert main(argv) == 0
    assert sorted(p.name for p in out.iterdir()) == ["slices_condition.png", "summary.json", "summary.txt",
                                                     "workspace.npz"]
    assert (out / "slices_condition.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    m = ws.load(out / "workspace.npz")
    ax = ws.workspace_grid("prs3", (6, 5, 4), box={"theta": (0.0, np.radians(120))})
    ref = ws.workspace_map("prs3", ax, quantities=("condition", "speed_rotation"))
    for k in ref:
        np.testing.assert_array_equal(m[k], ref[k])
    info = json.loads((out / "summary.json").read_text())
    assert info["summary"] == json.loads(json.dumps(ws.summarize(ref)))
    text = (out / "summary.txt").read_text()
    for code, (name, reason) in ws.STATUS.items():
        assert f"{code} {name}" in text and reason in text
    assert "fraction with condition number < 10:" in text and "speed_rotation" in text
    assert capsys.readouterr().out.startswith("workspace map: 3-PRS")
    assert main(argv + ["--no-plots"]) == 0  # a rerun removes the earlier run's figure
    assert not (out / "slices_condition.png").exists()


def test_cli_workspace_units_and_limits(tmp_path):
    """The 3-PRS translates at zero rotation only along z, every slider at the speed of O'
    (dq_i/dz = 1): the worst-direction speed is the smallest slider limit."""
    from parakin.cli import main

    out = tmp_path / "mm"
    assert main(["workspace", "--out", str(out), "--resolution", "3", "--length-unit", "mm", "--no-plots",
                 "--rate-limit", "500,300,800", "--acceleration-limit", "2000", "--quantity", "speed_translation",
                 "--quantity", "acceleration_translation"]) == 0
    m = ws.load(out / "workspace.npz")
    np.testing.assert_allclose(m["speed_translation"], 0.3, rtol=1e-12)
    np.testing.assert_allclose(m["acceleration_translation"], 2.0, rtol=1e-12)
    assert "300 mm/s" in (out / "summary.txt").read_text()


def test_cli_workspace_default_quantities_without_force_limits(tmp_path):
    """The default quantities include force_hold, which needs no force limits (it crashed with
    a TypeError when --force-limit was not given); the holding forces equal the inverse
    dynamics at rest, and a cell centre at psi = 0 prints as 0, not as rounding noise."""
    from parakin.cli import main

    out = tmp_path / "default"
    assert main(["workspace", "--out", str(out), "--resolution", "3", "--no-plots", "--quiet"]) == 0
    m = ws.load(out / "workspace.npz")
    ok = m["status"] == ws.REACHABLE
    assert ok.any()
    mech = get("prs3")
    grid = np.stack(np.meshgrid(*m.axes.values(), indexing="ij"), axis=-1)[ok]
    F0 = mech.inverse_dynamics(grid, np.zeros_like(grid), np.zeros_like(grid)).force
    np.testing.assert_allclose(m["force_hold"][ok], np.abs(F0).max(axis=1), rtol=1e-9)
    text = (out / "summary.txt").read_text()
    assert "psi = 0 deg" in text and "e-14 deg" not in text


@pytest.mark.parametrize("argv, message", [
    (["--resolution", "0"], "at least 1"),
    (["--resolution", "3,3"], "--resolution needs one count or 3"),
    (["--rate-limit", "1,2"], "--rate-limit needs one positive value or 3"),
    (["--range", "phi=0,1"], "no coordinate 'phi'"),
    (["--range", "z=1,0"], "LO <= HI"),
    (["--quantity", "speed"], "invalid choice"),
    (["--param", "a=2"], "l3"),
])
def test_cli_workspace_bad_options(tmp_path, capsys, argv, message):
    from parakin.cli import main

    assert main(["workspace", "--out", str(tmp_path / "x"), "--no-plots", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "x").exists()


def test_readme_simulate_figures_are_current(tmp_path, capsys):
    """docs/workspace.md quotes simulate at theta = 65 deg (--allow-invalid) and 89 deg."""
    from pathlib import Path

    from parakin.cli import main

    readme = " ".join((Path(__file__).resolve().parents[1] / "docs" / "workspace.md").read_text().split())
    out = tmp_path / "t65"
    assert main(["simulate", "--theta", "65", "--out", str(out), "--no-plots", "--allow-invalid"]) == 0
    info = json.loads((out / "summary.json").read_text())["max_condition"]
    assert f"condition number {info['value']:.4g}" in readme
    assert main(["simulate", "--theta", "89", "--out", str(tmp_path / "t89"), "--no-plots", "--allow-invalid"]) == 2
    assert "every sample is beyond a joint limit" in capsys.readouterr().err
    assert "at `--theta 89` every sample is past a cone and `simulate` refuses the run even with" in readme
    assert "(`--theta 47`: the S joints' cones, 4.76%)" in readme
    assert main(["simulate", "--theta", "47", "--out", str(tmp_path / "t47"), "--no-plots"]) == 0
    assert "limb 1 S comes within 4.76% of its range" in (tmp_path / "t47" / "summary.txt").read_text()


def test_simulate_reports_the_largest_condition_number(tmp_path, capsys):
    from parakin.analysis.trajectory import SPRINT_Z3_MOTION, MotionLaw
    from parakin.cli import main
    from parakin.cli.simulate import COND_WARN

    # theta = 65 deg passes the constraint singularity near (psi, theta) = (0.759, 1.135), partly
    # beyond the Sprint Z3's example joint limits (the S joint's cone): --allow-invalid writes the
    # run anyway, and the condition number does not depend on the limits
    for theta, warn in ((40, False), (65, True)):
        out = tmp_path / f"t{theta}"
        assert main(["simulate", "--theta", str(theta), "--out", str(out), "--no-plots", "--allow-invalid"]) == 0
        capsys.readouterr()
        info = json.loads((out / "summary.json").read_text())["max_condition"]
        law = MotionLaw(**{**{k: getattr(SPRINT_Z3_MOTION, k) for k in ("psi_dot_max", "psi_ddot_max", "psi_total",
                                                                          "z")}, "theta": np.radians(theta)})
        tr = law.sample(dt=1e-3)
        c = get("prs3").conditioning(tr.g, limits=False)
        assert info["value"] == pytest.approx(c.max(), rel=1e-12) and info["t"] == tr.t[np.argmax(c)]
        text = (out / "summary.txt").read_text()
        assert "largest condition number of the unit-scaled J along the path" in text
        assert (f"WARNING: the condition number exceeds {COND_WARN:g}" in text) == warn
        assert (info["value"] > COND_WARN) == warn


def test_simulate_warns_near_a_joint_limit(tmp_path, capsys):
    """The smallest margin per limit along the path (as a fraction of the range) against the joint
    values from the pose; a warning below MARGIN_WARN of the range (theta = 47 deg: the S cones)."""
    from parakin.analysis.trajectory import SPRINT_Z3_MOTION, MotionLaw
    from parakin.cli import main
    from parakin.cli.simulate import MARGIN_WARN

    lim = np.array(list(get("prs3").limits.values()))
    for theta, warn in ((40, False), (47, True)):
        out = tmp_path / f"t{theta}"
        assert main(["simulate", "--theta", str(theta), "--out", str(out), "--no-plots"]) == 0
        capsys.readouterr()
        rows = json.loads((out / "summary.json").read_text())["joint_limit_margins"]
        law = MotionLaw(**{**{k: getattr(SPRINT_Z3_MOTION, k) for k in ("psi_dot_max", "psi_ddot_max", "psi_total",
                                                                          "z")}, "theta": np.radians(theta)})
        vals = prs3_joint_values(law.sample(dt=1e-3).g)
        frac = (np.minimum(vals - lim[:, 0], lim[:, 1] - vals) / (lim[:, 1] - lim[:, 0])).min(axis=0)
        np.testing.assert_allclose([r["fraction_of_range"] for r in rows], frac, rtol=0, atol=1e-9)
        text = (out / "summary.txt").read_text()
        for r, fr in zip(rows, frac, strict=True):
            assert (f"WARNING: {r['joint']} comes within" in text) == (fr < MARGIN_WARN)
        assert ("comes within" in text) == warn


def test_readme_workspace_figures_are_current():
    """The numbers docs/workspace.md quotes for the Sprint Z3 map are what the code computes."""
    from pathlib import Path

    readme = " ".join((Path(__file__).resolve().parents[1] / "docs" / "workspace.md").read_text().split())
    box = ws.summarize(ws.workspace_map("prs3", resolution=60))
    p = box["condition_percentiles"]
    assert box["regular_fraction"] == pytest.approx(1.0, abs=1e-12) and box["condition_below"]["10.0"] > 1 - 1e-12
    for text in (f"from {p['0']:.4g} to {p['100']:.4g} (median {p['50']:.4g}, 99% below {p['99']:.4g})",
                 f"{box['speed_rotation']['worst']:.4g} rad/s ({box['acceleration_rotation']['worst']:.4g} rad/s^2)",
                 f"theta = {np.degrees(box['speed_rotation']['at']['theta']):.1f} deg"):
        assert text in readme, text
    assert box["speed_translation"]["worst"] == pytest.approx(1.0, rel=1e-12)
    force = ws.summarize(ws.workspace_map("prs3", resolution=60, quantities=ws.FORCE, force_limits=3000.0))
    text = (f"at most {force['force_hold']['worst']:.4g} N on one slider (at theta = "
            f"{np.degrees(force['force_hold']['at']['theta']):.1f} deg); with 3000 N per slider the worst-direction "
            f"acceleration from rest is {force['force_acceleration_translation']['worst']:.4g} m/s^2 of translation "
            f"and {force['force_acceleration_rotation']['worst']:.4g} rad/s^2 of rotation")
    assert text in readme, text
    margins = ws.summarize(ws.workspace_map("prs3", resolution=60, quantities=ws.LIMITS))
    text = (f"the smallest margins are {1e3 * margins['stroke_margin']['worst']:.4g} mm of slider stroke and "
            f"{margins['joint_margin']['worst']:.4g} rad of a passive joint")
    assert text in readme, text
    ax = ws.workspace_grid("prs3", (180, 120, 4), box={"theta": (0.0, np.radians(120))})
    for limits in (None, False):  # within the example joint limits, and the geometry alone
        wide = ws.summarize(ws.workspace_map("prs3", ax, quantities=("condition",), limits=limits))
        p = wide["condition_percentiles"]
        text = (f"{100 * wide['reachable_fraction']:.2f}% reachable, {100 * wide['condition_below']['10.0']:.2f}% "
                f"with condition number < 10 and {100 * wide['condition_below']['100.0']:.2f}% < 100 (median "
                f"{p['50']:.4g}, 90% {p['90']:.4g}, 99% {p['99']:.4g})")
        assert text in readme, text
        if limits is None:
            st = wide["status"]
            text = (f"unreachable ({100 * st['unreachable']['fraction']:.2f}%) or beyond a joint limit "
                    f"({100 * st['joint at limit']['fraction']:.2f}%,")
            assert text in readme, text
            assert st["constraint singularity"]["count"] == 0  # "stop the head before ... singularities"


# -- force capability -----------------------------------------------------------------------------
def _force_brute_force(kind, g, limits, wrench, n_phi=4000):
    """The force figures at pose g by direct inverse dynamics along sampled directions of
    platform acceleration from rest (directions from AD of the closed-form pose: at rest
    v_dot = J_v g_ddot, w_dot = J_w g_ddot), no K, no dq/dg, no joint-space inertia."""
    mech = get(kind)
    maps = _pose_casadi(kind)
    Jv, Jw = (np.array(x) for x in maps(g))
    F0 = mech.inverse_dynamics(g, np.zeros(3), np.zeros(3), wrench=wrench).force

    def dF(gdd):  # force change for accelerations gdd (k, 3) at rest, checked linear along each
        F1 = mech.inverse_dynamics(np.broadcast_to(g, gdd.shape), np.zeros(3), gdd, wrench=wrench).force - F0
        F2 = mech.inverse_dynamics(np.broadcast_to(g, gdd.shape), np.zeros(3), 2 * gdd, wrench=wrench).force - F0
        np.testing.assert_allclose(F2, 2 * F1, rtol=1e-9, atol=1e-9 * np.abs(F1).max())
        return F1

    def largest(d):  # (k, f) force changes per unit acceleration: the largest s for +-u, then the worst u
        with np.errstate(divide="ignore"):
            s = np.where(d > 0, (limits - F0) / np.abs(d), np.where(d < 0, (limits + F0) / np.abs(d), np.inf))
            s_neg = np.where(d > 0, (limits + F0) / np.abs(d), np.where(d < 0, (limits - F0) / np.abs(d), np.inf))
        return min(s.min(axis=1).min(), s_neg.min(axis=1).min())

    _, sv, vh = np.linalg.svd(Jw)
    g0 = vh[-1] / np.linalg.norm(Jv @ vh[-1])
    out = {"force_hold": np.abs(F0).max(), "force_acceleration_translation": largest(dF(g0[None]))}
    _, _, vh = np.linalg.svd(((Jv @ g0) @ Jv)[None, :])
    basis = vh[1:].T
    _, Rq = np.linalg.qr(Jw @ basis)
    basis = basis @ np.linalg.inv(Rq)  # |J_w basis u| = |u|
    phi = np.linspace(0, np.pi, n_phi, endpoint=False)
    gdd = (basis @ np.stack([np.cos(phi), np.sin(phi)])).T
    out["force_acceleration_rotation"] = largest(dF(gdd))
    return out


@pytest.mark.parametrize("kind", ["prs3", "tricept"])
def test_force_capability_against_direct_inverse_dynamics(kind):
    """Sampling bound: 4000 directions of a half circle, both signs each; each force change
    is |M_i| cos(phi - phi_i), so the nearest sample misses the peak by at most
    (pi/8000)^2/2 = 8e-8 relative.  Hence 1e-6."""
    mech = get(kind)
    rng = np.random.default_rng(8)
    lo = np.array([lo for _, lo, _ in mech.spec.workspace])
    hi = np.array([hi for _, _, hi in mech.spec.workspace])
    if kind == "prs3":
        lo[1] = 0.05
    g = rng.uniform(lo, hi, (2, 3))
    limits = np.array([3000.0, 2500.0, 4000.0])
    wrench = np.array([120.0, -60.0, 250.0, 6.0, 4.0, -3.0])
    m = ws.workspace_map(kind, g, quantities=ws.FORCE, force_limits=limits, wrench=wrench)
    assert (m["status"] == 0).all()
    for k in range(len(g)):
        ref = _force_brute_force(kind, g[k], limits, wrench)
        assert m["force_hold"][k] == pytest.approx(ref["force_hold"], rel=1e-12)
        for q in ("force_acceleration_translation", "force_acceleration_rotation"):
            assert m[q][k] == pytest.approx(ref[q], rel=1e-6), (kind, k, q)
    assert m.attrs["force_limits"] == limits.tolist() and m.attrs["wrench"] == wrench.tolist()


def test_force_capability_edge_cases():
    g = np.array([[0.3, 0.4, 0.6], [0.3, 0.0, 0.6]])  # theta = 0: dq/dg singular (coordinates)
    m = ws.workspace_map("prs3", g, quantities=ws.FORCE, force_limits=1e4)
    assert np.isfinite([m[q][0] for q in ws.FORCE]).all()
    assert m["status"][1] == ws.REACHABLE and all(np.isnan(m[q][1]) for q in ws.FORCE)
    weak = ws.workspace_map("prs3", g[:1], quantities=ws.FORCE, force_limits=m["force_hold"][0] * 0.999)
    assert weak["force_acceleration_translation"][0] == 0.0  # an actuator cannot even hold the load
    with pytest.raises(ValueError, match="need force_limits"):
        ws.workspace_map("prs3", g, quantities=("force_acceleration_rotation",))
    with pytest.raises(ValueError, match=r"wrench needs the shape \(6,\)"):
        ws.workspace_map("prs3", g, quantities=("force_hold",), wrench=[1.0, 2.0])


def test_cli_workspace_force_limit(tmp_path):
    from parakin.cli import main

    out = tmp_path / "f"
    assert main(["workspace", "--out", str(out), "--resolution", "3", "--no-plots", "--force-limit", "3000"]) == 0
    m = ws.load(out / "workspace.npz")
    ref = ws.workspace_map("prs3", resolution=3, quantities=ws.FORCE, force_limits=3000.0)
    for q in ws.FORCE:
        np.testing.assert_array_equal(m[q], ref[q])
    assert "force limits: 3000 N, 3000 N, 3000 N" in (out / "summary.txt").read_text()
    assert main(["workspace", "--out", str(out), "--resolution", "2", "--no-plots", "--force-limit", "1,2"]) == 2
