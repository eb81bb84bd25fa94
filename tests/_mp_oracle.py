"""High-precision (mpmath) oracles for the accuracy tests near singularities.

Two independent references, both evaluated with 100 significant digits on the
exact binary values of the double inputs:

* :func:`inverse` / :func:`forward`: the closed-form inverse kinematics q(g)
  and the pose maps r(g), R(g) of each built-in mechanism, written here from
  the paper (3-PRS: Eqs. 21-27) and from the leg-length definitions (3-RPS,
  Tricept), differentiated numerically along the path
  ``g(t) = g + t g_dot + t^2/2 g_ddot``.  No J, no H, no screw.  For the forward
  quantities, g_dot and g_ddot are solved from the given q_dot, q_ddot with
  ``dq/dg`` (also by differentiation), then the platform motion follows from
  the pose maps.
* :func:`generated`: the generated NumPy evaluators themselves run on mpmath
  numbers (object arrays).  That is the same formula without rounding: it is
  the reference for outputs that have no closed form independent of the screw
  formulas (J, H, limb joint rates and accelerations), and the tests check it
  against the closed forms above where both exist.

Differentiation error budget (100 digits, step h = 1e-35 in t): a 5-point
central difference has truncation ~ h^4 |f^(5 or 6)|, i.e. 1e-140 times the
derivatives, which grow at most like c^-6 for a transmission measure c >= 1e-9
(1e54): <= 1e-86 relative; rounding ~ 1e-100 |f| / h^2 = 1e-30 relative for the
second derivative.  :func:`jet` is checked against a 100 times larger step in
the tests (agreement to 1e-20 shows both are converged).
"""

from __future__ import annotations

import mpmath as mp
import numpy as np

DPS = 100
STEP = mp.mpf(10) ** -35

BETAS = {  # beta_i as exact multiples of pi (the descriptions' strings)
    "prs3": (mp.mpf(11) / 6, mp.mpf(7) / 6, mp.mpf(1) / 2),
    "rps3": (mp.mpf(11) / 6, mp.mpf(7) / 6, mp.mpf(1) / 2),
    "tricept": (mp.mpf(1) / 2, mp.mpf(7) / 6, mp.mpf(11) / 6),
}


def _rx(t):
    c, s = mp.cos(t), mp.sin(t)
    return mp.matrix([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(t):
    c, s = mp.cos(t), mp.sin(t)
    return mp.matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(t):
    c, s = mp.cos(t), mp.sin(t)
    return mp.matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def pose(name, g, geo):
    """r (3x1) and R (3x3) of the platform, mpmath."""
    if name in ("prs3", "rps3"):
        psi, theta, z = g
        a = geo[0]
        # Eqs. 24-26 (the constraint dot(A_i, s2_i) = 0 does not involve b or l3)
        phi = -psi
        x = -(a / 2) * mp.sin(2 * psi) * (1 - mp.cos(theta))
        y = -(a / 2) * mp.cos(2 * psi) * (1 - mp.cos(theta))
        return mp.matrix([x, y, z]), _rz(psi) * _rx(theta) * _rz(phi)
    t1, t2, rho = g
    R = _rx(t1) * _ry(t2)
    return R * mp.matrix([0, 0, rho]), R


def actuators(name, g, geo):
    """Closed-form q (f values) and the minimum reach measure (3-PRS only; else +1)."""
    r, R = pose(name, g, geo)
    a, b = geo[0], geo[1]
    out, reach = [], mp.mpf(1)
    for beta in BETAS[name]:
        cb, sb = mp.cospi(beta), mp.sinpi(beta)
        A = r + R * mp.matrix([a * cb, a * sb, 0])
        B = mp.matrix([b * cb, b * sb, 0])
        d = A - B
        if name == "prs3":
            l3 = geo[2]
            s3x, s3y = d[0] / l3, d[1] / l3
            rr = 1 - s3x**2 - s3y**2
            reach = min(reach, rr)
            out.append(A[2] - l3 * mp.sqrt(rr) if rr >= 0 else mp.nan)  # Eq. 27
        else:
            out.append(mp.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2))  # leg length |A_i - B_i|
    return out, reach


def _vec(fun, t):
    v = fun(t)
    return [mp.mpf(x) for x in (v if isinstance(v, (list, tuple)) else list(v))]


def jet(fun, h=STEP):
    """Value, first and second derivative at t = 0 of a vector function of t
    (5-point central differences at DPS digits)."""
    f = {k: _vec(fun, k * h) for k in (-2, -1, 0, 1, 2)}
    d1 = [(f[-2][i] - 8 * f[-1][i] + 8 * f[1][i] - f[2][i]) / (12 * h) for i in range(len(f[0]))]
    d2 = [(-f[-2][i] + 16 * f[-1][i] - 30 * f[0][i] + 16 * f[1][i] - f[2][i]) / (12 * h * h)
          for i in range(len(f[0]))]
    return f[0], d1, d2


def _path(g, gd, gdd):
    return lambda t: [g[k] + t * gd[k] + t * t / 2 * gdd[k] for k in range(3)]


def _flat_pose(name, geo):
    def fun(gg):
        r, R = pose(name, gg, geo)
        return [r[i] for i in range(3)] + [R[i, j] for i in range(3) for j in range(3)]
    return fun


def platform_motion(name, g, gd, gdd, geo, h=STEP):
    """(twist (v; w), accelerator (v_dot - w x v; w_dot), acceleration (v_dot; w_dot)) from r(t), R(t)."""
    p = _path(g, gd, gdd)
    f0, f1, f2 = jet(lambda t: _flat_pose(name, geo)(p(t)), h)
    v, vd = mp.matrix(f1[:3]), mp.matrix(f2[:3])
    R, Rd, Rdd = (mp.matrix(3, 3) for _ in range(3))
    for i in range(3):
        for j in range(3):
            R[i, j], Rd[i, j], Rdd[i, j] = f0[3 + 3 * i + j], f1[3 + 3 * i + j], f2[3 + 3 * i + j]
    Om = Rd * R.T  # skew: w^
    Omd = Rdd * R.T + Rd * Rd.T  # its derivative: w_dot^
    w = [Om[2, 1], Om[0, 2], Om[1, 0]]
    wd = [Omd[2, 1], Omd[0, 2], Omd[1, 0]]
    wxv = [w[1] * v[2] - w[2] * v[1], w[2] * v[0] - w[0] * v[2], w[0] * v[1] - w[1] * v[0]]
    twist = [v[0], v[1], v[2]] + w
    accel = [vd[i] for i in range(3)] + wd
    accelerator = [vd[i] - wxv[i] for i in range(3)] + wd
    return twist, accelerator, accel


def _mp(x):
    return [mp.mpf(float(v)) for v in np.asarray(x, dtype=float).ravel()]


def inverse(name, g, g_dot, g_ddot, geo, h=STEP):
    """Exact q, q_dot, q_ddot (closed-form IK along the path), twist, accelerator, acceleration."""
    with mp.workdps(DPS):
        g, gd, gdd, geo = _mp(g), _mp(g_dot), _mp(g_ddot), _mp(geo)
        q, qd, qdd = jet(lambda t: actuators(name, _path(g, gd, gdd)(t), geo)[0], h)
        twist, accelerator, accel = platform_motion(name, g, gd, gdd, geo, h)
        return {k: np.array([float(x) for x in v]) for k, v in
                dict(q=q, q_a_dot=qd, q_a_ddot=qdd, twist=twist, accelerator=accelerator,
                     acceleration=accel).items()}


def actuator_jacobian(name, g, geo, h=STEP):
    """dq/dg (f x 3) by differentiation of the closed-form IK, mpmath matrix."""
    J = mp.matrix(3, 3)
    for k in range(3):
        e = [mp.mpf(int(i == k)) for i in range(3)]
        _, d1, _ = jet(lambda t: actuators(name, [g[i] + t * e[i] for i in range(3)], geo)[0], h)
        for i in range(3):
            J[i, k] = d1[i]
    return J


def forward(name, g, q_dot, q_ddot, geo, h=STEP):
    """Exact twist and accelerator for given actuator rates and accelerations at pose g:
    g_dot = (dq/dg)^-1 q_dot, g_ddot = (dq/dg)^-1 (q_ddot - d^2q/dt^2 along g_dot)."""
    with mp.workdps(DPS):
        g, qd, qdd, geo = _mp(g), _mp(q_dot), _mp(q_ddot), _mp(geo)
        Jq = actuator_jacobian(name, g, geo, h)
        gd = mp.lu_solve(Jq, mp.matrix(qd))
        gd = [gd[i] for i in range(3)]
        _, _, curv = jet(lambda t: actuators(name, _path(g, gd, [0, 0, 0])(t), geo)[0], h)
        gdd = mp.lu_solve(Jq, mp.matrix([qdd[i] - curv[i] for i in range(3)]))
        gdd = [gdd[i] for i in range(3)]
        twist, accelerator, accel = platform_motion(name, g, gd, gdd, geo, h)
        return {"twist": np.array([float(x) for x in twist]),
                "accelerator": np.array([float(x) for x in accelerator]),
                "g_dot": np.array([float(x) for x in gd]), "g_ddot": np.array([float(x) for x in gdd])}


# --- the generated NumPy evaluators on mpmath numbers ----------------------------------------
class _MpNumPy:
    """The few NumPy names the generated module uses, elementwise on object arrays of mpf."""

    sqrt = staticmethod(np.vectorize(mp.sqrt, otypes=[object]))
    sin = staticmethod(np.vectorize(mp.sin, otypes=[object]))
    cos = staticmethod(np.vectorize(mp.cos, otypes=[object]))
    minimum = staticmethod(np.minimum)
    maximum = staticmethod(np.maximum)
    abs = staticmethod(np.abs)
    shape = staticmethod(np.shape)
    broadcast_shapes = staticmethod(np.broadcast_shapes)

    @staticmethod
    def empty(shape, dtype=None):
        return np.empty(shape, dtype=object)


_MODULES: dict = {}


def _module(name):
    if name not in _MODULES:
        from importlib import resources
        src = resources.files(f"parakin._generated.{name}").joinpath(f"numpy_{name}.py").read_text()
        ns: dict = {}
        exec(compile(src, f"numpy_{name}.py (mpmath)", "exec"), ns)  # our own checked-in file
        ns["np"] = _MpNumPy
        _MODULES[name] = ns
    return _MODULES[name]


def generated(name, evaluator, inputs: dict, geo) -> dict:
    """Run generated evaluator ``evaluator`` of mechanism ``name`` on one sample in
    DPS-digit arithmetic; ``inputs`` maps input names to 1-d float arrays.  Returns
    output name -> float array (rounded once, at the end)."""
    ns = _module(name)
    fn = ns[evaluator]
    sig = ns["SIGNATURES"][evaluator]
    with mp.workdps(DPS):
        args = []
        for port, _shape in sig["inputs"]:
            if port == "geometry":
                args.append([mp.mpf(float(v)) for v in geo])
            elif port in ("inertia", "gravity"):  # shared by the batch: a plain sequence, like geometry
                args.append([mp.mpf(float(v)) for v in np.asarray(inputs[port], float)])
            else:
                # batch first: one sample, shape (1, k)
                args.append(np.array([[mp.mpf(float(v)) for v in np.asarray(inputs[port], float)]], dtype=object))
        out = fn(*args)
        res = {}
        for (port, shape), arr in zip(sig["outputs"], out if isinstance(out, tuple) else (out,), strict=True):
            res[port] = np.array([float(x) for x in np.asarray(arr).ravel()]).reshape(shape)
        return res
