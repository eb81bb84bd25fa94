"""Independent oracles for the tests: forward kinematics by product of
exponentials, the paper's closed-form 3-PRS inverse kinematics, and
differentiation by complex step and central finite differences.

Nothing here uses parakin's screw formulas, so agreement is evidence.

Error budget of the differentiation helpers (double precision, eps = 2.2e-16):

* complex step ``Im f(x + i h) / h`` with h = 1e-30: no subtractive
  cancellation; error ~ eps |f'| (the truncation term h^2 f''' / 6 is 1e-60).
* 5-point central difference of a first derivative with step h:
  truncation h^4 |f^(5)| / 30, rounding ~ 1.5 eps max|f| / h.  For the
  random chains (f^(5) up to ~1e4 for n = 7 at rates ~1.5) h = 3e-4 gives
  truncation <~3e-12 and rounding <~1e-11; measured worst case ~1e-11.
"""

from __future__ import annotations

import numpy as np

CS_STEP = 1e-30


def complex_step(f, x0, direction, h=CS_STEP):
    """Directional derivative d/dt f(x0 + t direction) at t = 0, by complex step."""
    x = np.asarray(x0, dtype=complex) + 1j * h * np.asarray(direction, dtype=float)
    return np.imag(f(x)) / h


def central5(f, h):
    """5-point central difference of t -> f(t) at t = 0 (first derivative)."""
    return (-f(2 * h) + 8 * f(h) - 8 * f(-h) + f(-2 * h)) / (12 * h)


# --- rigid-body geometry, complex-safe ------------------------------------
def skew(w):
    w = np.asarray(w)
    z = np.zeros_like(w[..., 0])
    return np.stack(
        [
            np.stack([z, -w[..., 2], w[..., 1]], -1),
            np.stack([w[..., 2], z, -w[..., 0]], -1),
            np.stack([-w[..., 1], w[..., 0], z], -1),
        ],
        -2,
    )


def vee(S):
    """Axial vector of the skew part of S."""
    A = 0.5 * (S - np.swapaxes(S, -1, -2))
    return np.stack([A[..., 2, 1], A[..., 0, 2], A[..., 1, 0]], -1)


def rodrigues(s, angle):
    """Rotation by ``angle`` about unit axis ``s`` (complex-safe)."""
    K = skew(s)
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * (K @ K)


def joint_transform(kind, s, p, h, angle):
    """4x4 homogeneous transform of a joint displaced by ``angle`` from home.

    kind: 'R' (axis s through p), 'P' (along s), 'H' (screw s through p, pitch h).
    """
    T = np.eye(4, dtype=np.result_type(angle, float))
    if kind == "P":
        T[:3, 3] = s * angle
        return T
    R = rodrigues(s, angle)
    T[:3, :3] = R
    T[:3, 3] = p - R @ p + (h * angle * s if kind == "H" else 0.0)
    return T


class RandomChain:
    """A random serial chain of R, P and H joints, described at its home pose."""

    def __init__(self, rng, n):
        self.kinds = list(rng.choice(["R", "P", "H"], size=n))
        axes = rng.normal(size=(n, 3))
        self.axes = axes / np.linalg.norm(axes, axis=1, keepdims=True)
        self.points = rng.uniform(-1, 1, size=(n, 3))
        self.pitches = rng.uniform(-0.2, 0.2, size=n)
        self.tool = rng.uniform(-1, 1, size=3)  # home position of O'
        self.n = n

    def transforms(self, theta):
        """Cumulative transforms T_0 = I, T_j = exp(xi_1 th_1) ... exp(xi_j th_j)."""
        Ts = [np.eye(4, dtype=np.result_type(theta, float))]
        for j in range(self.n):
            Tj = joint_transform(self.kinds[j], self.axes[j], self.points[j], self.pitches[j], theta[j])
            Ts.append(Ts[-1] @ Tj)
        return Ts

    def pose(self, theta):
        """(position of O', rotation of the distal body)."""
        T = self.transforms(theta)[-1]
        return T[:3, :3] @ self.tool + T[:3, 3], T[:3, :3]

    def current_axes(self, theta):
        """Joint axes, points and kinds at configuration theta (base frame)."""
        Ts = self.transforms(theta)
        out = []
        for j in range(self.n):
            Rj, tj = Ts[j][:3, :3], Ts[j][:3, 3]
            out.append((self.kinds[j], Rj @ self.axes[j], Rj @ self.points[j] + tj, self.pitches[j]))
        return out

    def twists_at(self, theta, ref):
        """Joint unit twists at theta referred to point ``ref``, built from
        first principles (velocity of the point, angular velocity)."""
        rows = []
        for kind, s, p, h in self.current_axes(theta):
            if kind == "P":
                rows.append(np.concatenate([s, np.zeros(3)]))
            else:
                v = np.cross(s, ref - p) + (h * s if kind == "H" else 0.0)
                rows.append(np.concatenate([v, s]))
        return np.array(rows)


def pose_rates(pose, path, h=3e-4):
    """Velocity, acceleration, angular velocity and angular acceleration at t = 0
    of a pose path t -> (position, rotation).

    First derivatives by complex step (exact to rounding); second derivatives by
    the 5-point central difference of complex-step first derivatives."""

    def first(t):
        def pos(tc):
            return pose(path(tc))[0]

        def rot(tc):
            return pose(path(tc))[1]

        tc = np.array(t, dtype=complex)
        v = np.imag(pos(tc + 1j * CS_STEP)) / CS_STEP
        Rd = np.imag(rot(tc + 1j * CS_STEP)) / CS_STEP
        R = np.real(rot(tc))
        return np.concatenate([v, vee(Rd @ R.T)])

    vw = first(0.0)
    acc = central5(first, h)
    return vw[:3], acc[:3], vw[3:], acc[3:]


# --- the 3-PRS of the paper, from its printed closed form ------------------
BETA = np.array([11 * np.pi / 6 - i * 2 * np.pi / 3 for i in range(3)])


def prs3_pose_paper(g, a):
    """Pose (r, R) of the 3-PRS from (psi, theta, z) by the paper's Eqs. 21, 24-26."""
    psi, theta, z = g[0], g[1], g[2]
    phi = -psi
    x = -0.5 * a * np.sin(2 * psi) * (1 - np.cos(theta))
    y = -0.5 * a * np.cos(2 * psi) * (1 - np.cos(theta))

    def Rz(q):
        c, s = np.cos(q), np.sin(q)
        o, l = 0 * q, 0 * q + 1
        return np.array([[c, -s, o], [s, c, o], [o, o, l]])

    def Rx(q):
        c, s = np.cos(q), np.sin(q)
        o, l = 0 * q, 0 * q + 1
        return np.array([[l, o, o], [o, c, -s], [o, s, c]])

    R = Rz(psi) @ Rx(theta) @ Rz(phi)
    return np.array([x, y, z]), R


def prs3_ik_paper(g, a, b, l3):
    """Actuator displacements q (Eq. 27) from the paper's closed form."""
    r, R = prs3_pose_paper(g, a)
    q = []
    for beta in BETA:
        a_i = R @ (a * np.array([np.cos(beta), np.sin(beta), 0.0]))
        b_i = b * np.array([np.cos(beta), np.sin(beta), 0.0])
        sx = (r[0] + a_i[0] - b_i[0]) / l3
        sy = (r[1] + a_i[1] - b_i[1]) / l3
        q.append(r[2] + a_i[2] - l3 * np.sqrt(1 - sx**2 - sy**2))
    return np.array(q)


def prs3_ik_casadi():
    """CasADi Functions of the paper's closed-form IK and its exact derivatives.

    Returns ``(q, q_dot, q_ddot)``: ``q(g, geo)``, ``q_dot(g, g_dot, geo)`` and
    ``q_ddot(g, g_dot, g_ddot, geo)`` = d^2/dt^2 q(g(t)) by forward-mode AD
    (``jtimes``) of the closed form (Eqs. 21, 24-27), independent of parakin.
    """
    import casadi as ca

    g, gd, gdd = ca.SX.sym("g", 3), ca.SX.sym("g_dot", 3), ca.SX.sym("g_ddot", 3)
    geo = ca.SX.sym("geometry", 3)
    a, b, l3 = geo[0], geo[1], geo[2]
    psi, theta, z = g[0], g[1], g[2]
    phi = -psi
    x = -0.5 * a * ca.sin(2 * psi) * (1 - ca.cos(theta))
    y = -0.5 * a * ca.cos(2 * psi) * (1 - ca.cos(theta))

    def Rz(q):
        return ca.vertcat(ca.horzcat(ca.cos(q), -ca.sin(q), 0), ca.horzcat(ca.sin(q), ca.cos(q), 0),
                          ca.horzcat(0, 0, 1))

    def Rx(q):
        return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, ca.cos(q), -ca.sin(q)),
                          ca.horzcat(0, ca.sin(q), ca.cos(q)))

    R = Rz(psi) @ Rx(theta) @ Rz(phi)
    qs = []
    for beta in BETA:
        a_i = R @ ca.vertcat(a * np.cos(beta), a * np.sin(beta), 0)
        sx = (x + a_i[0] - b * np.cos(beta)) / l3
        sy = (y + a_i[1] - b * np.sin(beta)) / l3
        qs.append(z + a_i[2] - l3 * ca.sqrt(1 - sx**2 - sy**2))
    q = ca.vertcat(*qs)
    q_dot = ca.jtimes(q, g, gd)
    q_ddot = ca.jtimes(q_dot, g, gd) + ca.jtimes(q, g, gdd)
    return (ca.Function("q", [g, geo], [q]), ca.Function("q_dot", [g, gd, geo], [q_dot]),
            ca.Function("q_ddot", [g, gd, gdd, geo], [q_ddot]))


def casadi_batch(f, *arrays):
    """Evaluate a CasADi Function on sample-major arrays (n, k) (last one shared)."""
    import casadi as ca

    n = arrays[0].shape[0]
    F = f.map(n)
    args = [ca.DM(np.asarray(x, float).T) for x in arrays[:-1]] + [ca.DM(np.asarray(arrays[-1], float))]
    out = F(*args)
    return np.asarray(out.full()).T


def workspace_samples(n, seed, theta_max=np.radians(45), z_range=(0.50, 0.75)):
    """Poses spread over the reachable workspace of the Sprint Z3 with random
    rates and accelerations of machining magnitude (rejection-sampled on the
    paper's IK: every rod reaches with s1.s3 >= 0.2)."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        g = np.array([rng.uniform(-np.pi, np.pi), rng.uniform(0, theta_max), rng.uniform(*z_range)])
        r, R = prs3_pose_paper(g, 0.25)
        ok = True
        for beta in BETA:
            a_i = R @ (0.25 * np.array([np.cos(beta), np.sin(beta), 0.0]))
            sx = (r[0] + a_i[0] - 0.3125 * np.cos(beta)) / 0.54
            sy = (r[1] + a_i[1] - 0.3125 * np.sin(beta)) / 0.54
            ok &= 1 - sx * sx - sy * sy >= 0.04
        if ok:
            out.append(g)
    G = np.array(out)
    Gd = rng.uniform(-1, 1, (n, 3)) * [2.0, 1.0, 0.5]
    Gdd = rng.uniform(-1, 1, (n, 3)) * [12.0, 5.0, 3.0]
    return G, Gd, Gdd


def leg_ik_casadi(kind):
    """CasADi AD oracles ``(q, q_dot, q_ddot)`` of the leg-length inverse kinematics
    of the 3-RPS (pose of Eqs. 21, 24-26) and of the Tricept (R = Rx(t1) Ry(t2),
    r = rho R z): q_i = |A_i - B_i|, written from the descriptions' documentation,
    independent of parakin."""
    import casadi as ca

    g, gd, gdd = ca.SX.sym("g", 3), ca.SX.sym("g_dot", 3), ca.SX.sym("g_ddot", 3)
    geo = ca.SX.sym("geometry", 2)
    a, b = geo[0], geo[1]

    def Rz(q):
        return ca.vertcat(ca.horzcat(ca.cos(q), -ca.sin(q), 0), ca.horzcat(ca.sin(q), ca.cos(q), 0), ca.horzcat(0, 0, 1))

    def Rx(q):
        return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, ca.cos(q), -ca.sin(q)), ca.horzcat(0, ca.sin(q), ca.cos(q)))

    def Ry(q):
        return ca.vertcat(ca.horzcat(ca.cos(q), 0, ca.sin(q)), ca.horzcat(0, 1, 0), ca.horzcat(-ca.sin(q), 0, ca.cos(q)))

    if kind == "rps3":
        psi, theta, z = g[0], g[1], g[2]
        R = Rz(psi) @ Rx(theta) @ Rz(-psi)
        r = ca.vertcat(-0.5 * a * ca.sin(2 * psi) * (1 - ca.cos(theta)),
                       -0.5 * a * ca.cos(2 * psi) * (1 - ca.cos(theta)), z)
        betas = BETA
    else:
        R = Rx(g[0]) @ Ry(g[1])
        r = R @ ca.vertcat(0, 0, g[2])
        betas = [np.pi / 2, 7 * np.pi / 6, 11 * np.pi / 6]
    qs = []
    for beta in betas:
        A = r + R @ ca.vertcat(a * np.cos(beta), a * np.sin(beta), 0)
        B = ca.vertcat(b * np.cos(beta), b * np.sin(beta), 0)
        qs.append(ca.norm_2(A - B))
    q = ca.vertcat(*qs)
    q_dot = ca.jtimes(q, g, gd)
    q_ddot = ca.jtimes(q_dot, g, gd) + ca.jtimes(q, g, gdd)
    return (ca.Function("q", [g, geo], [q]), ca.Function("q_dot", [g, gd, geo], [q_dot]),
            ca.Function("q_ddot", [g, gd, gdd, geo], [q_ddot]))
