"""Rigid-body inverse dynamics in the paper's screw framework (symbolic, for derive/).

Method
------
Everything is referred to a point fixed in space that coincides, at the
instant, with a moving reference point, on base axes: the platform's
quantities to O', each limb's to its reference point (the point its joint
twists and wrench basis are referred to).  A twist ``$ = (v; w)`` and the
accelerator ``A = (v_dot - w x v; w_dot)`` at such a point are Featherstone's
spatial velocity and spatial acceleration there (in (linear; angular)
order), so the spatial Newton-Euler equations hold:

1. Limb joint rates ``theta_dot_i = J_i^-1 $_t`` (Eqs. 4, 8) and
   accelerations ``theta_ddot_i = J_i^-1 (A - th^T H_i th)`` (Eqs. 16, 20),
   from the platform's twist and accelerator (from g, g_dot, g_ddot through
   the coordinate maps J_v, H_v, J_w, H_w).
2. A limb body that moves with the limb's first k joint components has the
   twist ``$_b = sum_{l<k} $_l th_dot_l`` and the accelerator
   ``A_b = sum_{l<k} $_l th_ddot_l + sum_{l<m<k} th_dot_l th_dot_m [$_l, $_m]``
   (partial sums of Eq. 13); the platform has ``$_t`` and ``A``.
3. Newton-Euler wrench of each body, the wrench the rest of the mechanism
   (and the actuators) must apply to it besides gravity:
   ``W_b = I_b A_b + $_b x* (I_b $_b) - (m g; h x g)`` with the spatial
   inertia ``I_b`` at the reference point on base axes built from the body's
   10 standard inertial parameters pi_b = (m, m c, I_o) (first moment and
   inertia about the body origin, on body axes) and the body frame: linear in
   pi_b, which are run-time inputs (``inertia``).  In (f; m) order, with the
   first moment ``h`` and rotational inertia ``I`` about the reference point:
   momentum ``p = m v + w x h``, ``L = h x v + I w``, and
   ``W_b = (m a + alpha x h + w x p - m g;  h x a + I alpha + v x p + w x L - h x g)``.
4. Virtual work through ``J^+`` and ``J_i^LP = J_i^-1 J^+`` (Eq. 8): for
   every column r of J^+ (N of them), ``F_r = sum_b W_b . $_b^(r) - W_ext . J^+ e_r``
   where ``$_b^(r)`` is the body twist when the limb joint rates are column
   r of J_i^LP (platform: column r of J^+) and W_ext is the external wrench on
   the platform (at O').  Restriction "joints" are virtual joints between a
   limb's last link and the platform, so the limb links' virtual twists are
   partial sums of the real joints only.

   Columns r < f are feasible motions with ``q_a_dot = e_r``: F_r is the
   force of actuator r (on its moving link, along its joint's positive
   direction).  Columns r >= f move only the restriction joint of one limb
   (unit intensity): ``F_r = R_i . $_c``, the power of the wrench ``R_i``
   that limb i exerts on the platform on its restriction twist ``$_c``
   (normalized by J_c row . $_c = 1): the coefficient of the constraint
   wrench J_c[r - f] when R_i is written in limb i's normalized reciprocal
   basis (the rows of J_i^-T).  With massless limb links
   ``sum_i R_i = J_a^T force + J_c^T constraint`` exactly equals the
   platform's Newton-Euler wrench minus the external wrench.

The regressor is the same sum with pi = unit vectors: ``force = Y pi``.
"""

from __future__ import annotations

import sympy as sp

from parakin import screw_formulas as sf

from .program import Evaluator

PI_LABELS = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz")


def _cross(a, b):
    return sf.cross(a, b)


def _matvec(M, v):
    return tuple(sum((M[i][k] * v[k] for k in range(3)), sp.Integer(0)) for i in range(3))


def body_wrench(pi, d, Rb, V, A, grav):
    """Newton-Euler wrench (f; m) of one body at the reference point (step 3).

    pi: the 10 parameters (about the body origin, body axes); d: reference
    point -> body origin (base axes); Rb: body axes (columns) on base axes;
    V, A: the body's twist and accelerator at the reference point; grav: g."""
    m, hb = pi[0], pi[1:4]
    Ixx, Ixy, Ixz, Iyy, Iyz, Izz = pi[4:10]
    Ib = ((Ixx, Ixy, Ixz), (Ixy, Iyy, Iyz), (Ixz, Iyz, Izz))
    hB = _matvec(Rb, hb)  # first moment about the origin, base axes
    RbT = tuple(tuple(Rb[j][i] for j in range(3)) for i in range(3))
    IoB = tuple(tuple(sum(Rb[i][k] * Ib[k][l] * RbT[l][j] for k in range(3) for l in range(3) if Ib[k][l] != 0)
                      for j in range(3)) for i in range(3))
    dd = sum(x * x for x in d)
    dh = sum(x * y for x, y in zip(d, hB, strict=True))
    eye = ((1, 0, 0), (0, 1, 0), (0, 0, 1))
    # first moment and inertia about the reference point (parallel axes, non-centroidal origin)
    h = tuple(m * d[i] + hB[i] for i in range(3))
    I = tuple(tuple(IoB[i][j] + m * (dd * eye[i][j] - d[i] * d[j]) + 2 * dh * eye[i][j] - d[i] * hB[j] - hB[i] * d[j]
                    for j in range(3)) for i in range(3))
    v, w = V[:3], V[3:]
    a, al = A[:3], A[3:]
    p = sf.add(sf.scale(m, v), _cross(w, h))
    L = sf.add(_cross(h, v), _matvec(I, w))
    F = tuple(m * a[i] + _cross(al, h)[i] + _cross(w, p)[i] - m * grav[i] for i in range(3))
    M = tuple(_cross(h, a)[i] + _matvec(I, al)[i] + _cross(v, p)[i] + _cross(w, L)[i] - _cross(h, grav)[i]
              for i in range(3))
    return F + M


class BodyKinematics:
    """Per body: reference-point offset, axes, twist, accelerator and the N virtual twists."""

    def __init__(self, d, tag="d"):
        B, spec = d.B, d.spec
        self.d = d
        self.bodies = []  # (BodySpec, d_off, Rb, V, A, virtual twists)
        platform = spec.platform
        R = d.R
        self.bodies.append((platform, (0, 0, 0), R, d.twist, d.accelerator,
                            [tuple(d.J_pinv[K][r] for K in range(6)) for r in range(d.N)]))
        rates = d.joint_rates_from_twist(d.twist, tag)
        accels = d.limb_accelerations(rates, d.accelerator, tag)
        for lb in d.limbs:
            if not lb.spec.bodies:
                continue
            k = lb.index + 1
            th, thdd = rates[lb.index], accels[lb.index]
            ref = sf.add(d.r, lb.ref_offset)
            # J_i^LP columns (Eq. 8): limb joint rates for q = e_r (restriction rates for r >= f)
            LP = []
            for col in range(d.N):
                tA = sf.move_twist(tuple(d.J_pinv[K][col] for K in range(6)), lb.ref_offset)
                LP.append(tuple(B.define(f"LP{k}_{j}_{col}", sf.reciprocal(w, tA) / lb.norms[j])
                                for j, w in enumerate(lb.adj)))
            gen = lb.twists
            for body in lb.spec.bodies:
                n = body.count
                where = f"{spec.name}: {lb.spec.name}: body {body.name}"
                origin = _vector(where, "origin", body.origin.evaluate(lb.env, B))
                Rb = _axes(where, body.axes, lb.env, B)
                tag_b = f"{tag}{_ident(body.name)}"
                d_off = tuple(B.define(f"{tag_b}_d{c}", e) for c, e in zip("xyz", sf.sub(origin, ref), strict=True))
                V = tuple(B.define(f"{tag_b}_V{c}", sum((gen[l][c] * th[l] for l in range(n)), sp.Integer(0)))
                          for c in range(6))
                acc = [sum((gen[l][c] * thdd[l] for l in range(n)), sp.Integer(0)) for c in range(6)]
                for l in range(n):
                    for m in range(l + 1, n):
                        br = d.brackets[lb.index][(l, m)]
                        for c in range(6):
                            if br[c] != 0:
                                acc[c] += th[l] * th[m] * br[c]
                A = tuple(B.define(f"{tag_b}_A{c}", e) for c, e in enumerate(acc))
                virtual = [tuple(B.define(f"{tag_b}_Vr{r}_{c}",
                                          sum((gen[l][c] * LP[r][l] for l in range(n)), sp.Integer(0)))
                                 for c in range(6)) for r in range(d.N)]
                self.bodies.append((body, d_off, Rb, V, A, virtual))


def _ident(text):
    return "".join(ch if ch.isalnum() else "_" for ch in text)


def _vector(where, what, value):
    from parakin.mechanisms.spec import DescriptionError

    if not (isinstance(value, tuple) and len(value) == 3 and not isinstance(value[0], tuple)):
        raise DescriptionError(f"{where}: {what} must be a 3-vector")
    return value


def _axes(where, axes, env, B):
    """Body axes as a 3x3 matrix (columns = the body's x, y, z on base axes)."""
    from parakin.mechanisms.spec import DescriptionError

    if axes is None:
        return ((1, 0, 0), (0, 1, 0), (0, 0, 1))
    if isinstance(axes, tuple):
        cols = [_vector(where, "axes", a.evaluate(env, B)) for a in axes]
        return tuple(tuple(cols[j][i] for j in range(3)) for i in range(3))
    M = axes.evaluate(env, B)
    if not (isinstance(M, tuple) and len(M) == 3 and all(isinstance(r, tuple) and len(r) == 3 for r in M)):
        raise DescriptionError(f"{where}: axes must be a 3x3 matrix expression or 3 column expressions")
    return M


def generalized_forces(kin, pis, grav, wrench):
    """F_r for r = 0..N-1 (step 4): body wrenches paired with the virtual twists."""
    d = kin.d
    F = [sp.Integer(0)] * d.N
    for (body, d_off, Rb, V, A, virtual), pi in zip(kin.bodies, pis, strict=True):
        if all(x == 0 for x in pi):
            continue
        W = body_wrench(pi, d_off, Rb, V, A, grav)
        for r in range(d.N):
            F[r] += sum((W[c] * virtual[r][c] for c in range(6) if virtual[r][c] != 0), sp.Integer(0))
    if wrench is not None:
        for r in range(d.N):
            F[r] -= sum((wrench[c] * d.J_pinv[c][r] for c in range(6)), sp.Integer(0))
    return F


def evaluators(d, ins, port, diag, pivot) -> list[Evaluator]:
    """``inverse_dynamics`` and ``dynamics_regressor`` (only for descriptions with bodies)."""
    spec = d.spec
    bodies = spec.bodies
    if not bodies:
        return []
    f, N, nb = d.f, d.N, len(bodies)
    pi = [tuple(sp.Symbol(f"inertia{b}_{lab}", real=True) for lab in PI_LABELS) for b in range(nb)]
    grav = tuple(sp.Symbol(f"gravity_{c}", real=True) for c in "xyz")
    wrench = tuple(sp.Symbol(f"wrench_{c}", real=True) for c in ("fx", "fy", "fz", "mx", "my", "mz"))
    names = ", ".join(b.name for b in bodies)
    ins = dict(ins)
    ins["wrench"] = port("wrench", (6,), wrench, "external wrench on the platform (f [N]; m [N m] about O'), base axes")
    ins["inertia"] = port("inertia", (10 * nb,), [s for p in pi for s in p],
                          f"10 inertial parameters per body ({', '.join(PI_LABELS)}: about the body origin, "
                          f"body axes) for {names}")
    ins["gravity"] = port("gravity", (3,), grav, "gravitational acceleration [m/s^2], base axes")
    kin = BodyKinematics(d, "d")
    F = generalized_forces(kin, pi, grav, wrench)
    _, qd = d.inverse_rates("i")
    force = [d.B.define(f"force_{r}", F[r]) for r in range(f)]
    ev = [Evaluator(
        "inverse_dynamics",
        "Actuator forces and constraint wrench intensities (Newton-Euler and virtual work through J^+, J_i^LP).",
        [ins[k] for k in ("g", "g_dot", "g_ddot", "wrench", "inertia", "gravity", "geometry")],
        [port("force", (f,), force, "actuator forces on their moving links [N or N m]"),
         port("constraint", (N - f,), F[f:], "intensities of the constraint wrenches J_c in the limbs' wrenches "
                                             "on the platform"),
         port("power", (f,), [force[r] * qd[r] for r in range(f)], "actuator powers force * q_a_dot", "W")]
        + diag + [pivot])]
    Y = []
    for r in range(f):
        Y.append([])
    for b in range(nb):
        for k in range(10):
            unit = [tuple(sp.Integer(1 if (bb == b and kk == k) else 0) for kk in range(10)) for bb in range(nb)]
            col = generalized_forces(kin, unit, grav, None)
            for r in range(f):
                Y[r].append(col[r])
    ev.append(Evaluator(
        "dynamics_regressor", "Regressor Y of the actuator forces: force = Y @ inertia (no external wrench).",
        [ins[k] for k in ("g", "g_dot", "g_ddot", "gravity", "geometry")],
        [port("Y", (f, 10 * nb), Y, f"d force / d inertia, bodies {names}")] + diag + [pivot]))
    return ev
