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
   first moment ``h`` and rotational inertia ``I`` about a point:
   momentum ``p = m v + w x h``, ``L = h x v + I w``, and
   ``W_b = (m a + alpha x h + w x p - m g;  h x a + I alpha + v x p + w x L - h x g)``,
   evaluated at the body origin (twist and accelerator moved there, ``I w`` as
   ``R_b (I_b (R_b^T w))``) and its moment moved back to the reference point:
   2401 -> 2239 operations for the 3-PRS against the parallel-axis inertia
   about the reference point, the same forces to 3e-15 relative.  Gravity
   enters as an acceleration ``-g`` of the base (uniform field), not as a
   separate wrench.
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

   Evaluated regrouped (associativity, see :func:`generalized_forces`):
   ``F = (J^+)^T (W_p - W_ext + sum_i J_i^-T Q_i)`` with the limb joint-space
   loads ``Q_il = sum_{b after joint l} W_b . $_l``, so J^+ is applied once,
   and through the QR factors of the unit-scaled J without forming it; a
   load on a joint whose wrench row is a row r of J (an actuated joint) is
   added to F_r directly, as ``(J^+)^T J^T = 1`` (2239 -> 2164 operations).

The regressor is the same sum with pi = unit vectors: ``force = Y pi``.
"""

from __future__ import annotations

import sympy as sp

from parakin.formulas import screw_formulas as sf

from .program import Evaluator, from_table

PI_LABELS = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz")


def _cross(a, b):
    return sf.cross(a, b)


def _matvec(M, v):
    return tuple(sum((M[i][k] * v[k] for k in range(3)), sp.Integer(0)) for i in range(3))


def body_wrench(pi, d, Rb, V, A, grav):
    """Newton-Euler wrench (f; m) of one body at the reference point (step 3).

    pi: the 10 parameters (about the body origin, body axes); d: reference
    point -> body origin (base axes); Rb: body axes (columns) on base axes;
    V, A: the body's twist and accelerator at the reference point; grav: g.

    Evaluated at the body origin and moved back (fewer operations than the
    parallel-axis inertia about the reference point): the twist and
    accelerator at the origin are ``(v + w x d; w)``, ``(a + alpha x d;
    alpha)``; there the first moment is ``h = Rb h_b`` and the inertia acts
    as ``I x = Rb (I_b (Rb^T x))`` (never formed on base axes); the moment
    about the reference point is ``m_o + d x f``."""
    m, hb = pi[0], pi[1:4]
    Ixx, Ixy, Ixz, Iyy, Iyz, Izz = pi[4:10]
    Ib = ((Ixx, Ixy, Ixz), (Ixy, Iyy, Iyz), (Ixz, Iyz, Izz))
    RbT = tuple(tuple(Rb[j][i] for j in range(3)) for i in range(3))
    h = _matvec(Rb, hb)  # first moment about the origin, base axes

    def inertia_times(x):
        return _matvec(Rb, _matvec(Ib, _matvec(RbT, x)))

    w, al = V[3:], A[3:]
    v = sf.add(V[:3], _cross(w, d))
    # gravity as an acceleration of the base (uniform field): a - g replaces the separate
    # gravity wrench (m g; h x g), 3 subtractions instead of 9 products and 9 sums per body
    a = tuple(A[i] + _cross(al, d)[i] - grav[i] for i in range(3))
    p = sf.add(sf.scale(m, v), _cross(w, h))
    L = sf.add(_cross(h, v), inertia_times(w))
    F = tuple(m * a[i] + _cross(al, h)[i] + _cross(w, p)[i] for i in range(3))
    M = tuple(_cross(h, a)[i] + inertia_times(al)[i] + _cross(v, p)[i] + _cross(w, L)[i] for i in range(3))
    return F + sf.add(M, _cross(d, F))


class BodyKinematics:
    """Per body: its limb (None: the platform), joint count, reference-point offset, axes,
    twist and accelerator at the reference point (steps 1-2)."""

    def __init__(self, d, tag="d", twist=None, accelerator=None):
        # (twist, accelerator: the platform's, default those of (g, g_dot, g_ddot); the equations
        # of motion (derive/motion_equations.py) pass others: zero twist and J^+ e_k for M)
        B, spec = d.B, d.spec
        twist = d.twist if twist is None else twist
        accelerator = d.accelerator if accelerator is None else accelerator
        self.d = d
        self.bodies = []  # (BodySpec, limb model or None, d_off, Rb, V, A)
        self.bodies.append((spec.platform, None, (0, 0, 0), d.R, twist, accelerator))
        rates = d.joint_rates_from_twist(twist, tag)
        accels = d.limb_accelerations(rates, accelerator, tag)
        for lb in d.limbs:
            if not lb.spec.bodies:
                continue
            th, thdd = rates[lb.index], accels[lb.index]
            ref = sf.add(d.r, lb.ref_offset)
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
                self.bodies.append((body, lb, d_off, Rb, V, A))


def check_body_frames(spec, solution, samples: int = 32, seed: int = 11) -> float:
    """Body axes must be orthonormal and right-handed at random reachable workspace poses
    (``|R_b^T R_b - 1| <= 1e-9`` and ``det R_b > 0``); returns the worst deviation."""
    import numpy as np

    from parakin.formulas.backend import NUMPY
    from parakin.mechanisms.model import MechanismModel
    from parakin.mechanisms.spec import DescriptionError

    from .mechanism import parameter_symbols  # mechanism.py imports this module

    coords = [c.name for c in spec.pose.coordinates]
    syms = [sp.Symbol(n, real=True) for n in coords] + list(parameter_symbols(spec))
    funcs = {k.name: sp.lambdify(syms, v, "numpy") for k, v in (solution.values.items() if solution else [])}
    ranges = dict((k, (lo, hi)) for k, lo, hi in spec.workspace)
    rng = np.random.default_rng(seed)
    params = spec.defaults()
    worst, used = 0.0, 0
    for _ in range(20 * samples):
        g = {c: rng.uniform(*ranges.get(c, (-0.3, 0.3))) for c in coords}
        values = dict(params, **{k: np.float64(v) for k, v in g.items()})
        args = [g[c] for c in coords] + [params[p] for p in spec.parameter_names]
        values.update({k: np.float64(f(*args)) for k, f in funcs.items()})
        with np.errstate(invalid="ignore"):
            model = MechanismModel(spec, NUMPY, values, wrenches=False)
        if any(lb.reach is not None and not float(lb.reach) > 1e-3 for lb in model.limbs):
            continue
        for lb in model.limbs:
            for body in lb.spec.bodies:
                if body.axes is None:
                    continue
                where = f"{spec.name}: {lb.spec.name}: body {body.name}"
                Rb = np.array(_axes(where, body.axes, lb.env, NUMPY), dtype=float)
                dev = float(np.abs(Rb.T @ Rb - np.eye(3)).max())
                worst = max(worst, dev)
                if not (dev <= 1e-9 and np.linalg.det(Rb) > 0):
                    raise DescriptionError(f"{where}: the axes are not orthonormal and right-handed at {g} "
                                           f"(|R^T R - 1| = {dev:.3g}, det = {np.linalg.det(Rb):.3g})")
        used += 1
        if used == samples:
            return worst
    raise DescriptionError(f"{spec.name}: no reachable pose found in the workspace to check the body axes")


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


def generalized_forces(kin, pis, grav, wrench, tag, explicit_pinv=False):
    """F_r for r = 0..N-1 (step 4), regrouped so that J^+ is applied once.

    ``sum_b W_b . $_b^(r)`` with ``$_b^(r) = sum_{l<k_b} $_l (J_i^LP)_{l r}`` and
    ``J_i^LP = J_i^-1 J^+`` is ``(J^+ e_r) . (sum_i sum_l Q_il J_i^-T e_l)`` where
    ``Q_il = sum_{b after l} W_b . $_l`` are limb i's joint-space loads: so
    ``F = (J^+)^T (W_p - W_ext + sum_i sum_l Q_il w_il / (w_il . $_il))`` with
    the limb wrench-basis rows w_il moved to O'."""
    d, B = kin.d, kin.d.B
    total = [sp.Integer(0)] * 6
    loads = {}  # limb index -> joint-space loads Q_l
    for (body, lb, d_off, Rb, V, A), pi in zip(kin.bodies, pis, strict=True):
        if all(x == 0 for x in pi):
            continue
        W = [B.define(f"{tag}W{_ident(body.name)}_{c}", e) for c, e in enumerate(body_wrench(pi, d_off, Rb, V, A, grav))]
        if lb is None:
            total = [total[c] + W[c] for c in range(6)]
            continue
        Q = loads.setdefault(lb.index, [sp.Integer(0)] * lb.n)
        for l in range(body.count):
            Q[l] += sum((W[c] * lb.twists[l][c] for c in range(6) if lb.twists[l][c] != 0), sp.Integer(0))
    # A load on a joint whose wrench row is a row r of J (an actuated joint, a restriction)
    # enters as Q J[r]^T, and (J^+)^T J^T = (J J^+)^T = 1 (J of full row rank): it is
    # F_r += Q directly, without the solve.
    row_of = {(lb.index, j): r for r, (lb, j) in enumerate(d.rows)}
    direct = [sp.Integer(0)] * d.N
    for lb in d.limbs:
        if lb.index not in loads:
            continue
        for l, Ql in enumerate(loads[lb.index]):
            if Ql == 0:
                continue
            if (lb.index, l) in row_of:
                direct[row_of[(lb.index, l)]] += Ql
                continue
            w = sf.move_wrench(lb.adj[l], sf.scale(-1, lb.ref_offset))  # to O', as the rows of J
            total = [total[c] + Ql * w[c] / lb.norms[l] for c in range(6)]
    if wrench is not None:
        total = [total[c] - wrench[c] for c in range(6)]
    total = [B.define(f"{tag}Wtotal_{c}", e) for c, e in enumerate(total)]  # at O': F = (J^+)^T total
    if explicit_pinv:  # many right-hand sides (the regressor's columns) share the entries of J^+
        F = [sum((total[c] * d.J_pinv[c][r] for c in range(6)), sp.Integer(0)) for r in range(d.N)]
    else:
        F = apply_pinv_transpose(d, total, tag)
    return [F[r] + direct[r] for r in range(d.N)]


def apply_pinv_transpose(d, W, tag):
    """``(J^+)^T W`` without forming J^+: with ``D_r J D_c = Q R`` (the QR of the unit-scaled
    J, derive/mechanism.py) ``J^+ = D_c R^-1 Q^T D_r``, so ``(J^+)^T W = D_r Q R^-T D_c W``:
    a forward substitution with R^T and a product with Q (N + 21 products instead of 6 N
    for the product with J^+, plus the 36 entries of J^+ themselves)."""
    B = d.B
    Q, R, dr, dc = d.qr
    u = [dc[c] * W[c] for c in range(6)]
    y = []
    for j in range(6):
        acc = u[j] - sum((R[i][j] * y[i] for i in range(j)), sp.Integer(0))
        y.append(B.define(f"{tag}Rty_{j}", acc / R[j][j]))
    return [dr[r] * sum((Q[j][r] * y[j] for j in range(6)), sp.Integer(0)) for r in range(d.N)]


def _force_units(d) -> str:
    """N for a slider, N m for a revolute or helical actuator; one unit when all agree."""
    units = ["N" if lb.spec.actuated_type == "P" else "N m" for lb in d.limbs if lb.actuated is not None]
    return units[0] if len(set(units)) == 1 else ", ".join(units)


def evaluators(d, ins, port, diag, pivot) -> list[Evaluator]:
    """``inverse_dynamics`` and ``dynamics_regressor`` (only for descriptions with bodies)."""
    spec = d.spec
    bodies = spec.bodies
    if not bodies:
        return []
    worst = check_body_frames(spec, d.solution)
    d.progress(f"  body axes are orthonormal (worst |R^T R - 1| = {worst:.1e})")
    f, N, nb = d.f, d.N, len(bodies)
    pi = [tuple(sp.Symbol(f"inertia{b}_{lab}", real=True) for lab in PI_LABELS) for b in range(nb)]
    grav = tuple(sp.Symbol(f"gravity_{c}", real=True) for c in "xyz")
    wrench = tuple(sp.Symbol(f"wrench_{c}", real=True) for c in ("fx", "fy", "fz", "mx", "my", "mz"))
    names = ", ".join(b.name for b in bodies)
    ins = dict(ins)
    # the external wrench as two 3-vectors: gcc vectorizes strided groups of 3 loads, not of 6
    ins["wrench_force"] = port("wrench_force", (3,), wrench[:3], "external force on the platform, base axes", "N")
    ins["wrench_moment"] = port("wrench_moment", (3,), wrench[3:],
                                "external moment on the platform about O', base axes", "N m")
    ins["inertia"] = port("inertia", (10 * nb,), [s for p in pi for s in p],
                          f"10 inertial parameters per body ({', '.join(PI_LABELS)}: about the body origin, "
                          f"body axes) for {names}")
    ins["gravity"] = port("gravity", (3,), grav, "gravitational acceleration, base axes", "m/s^2")
    kin = BodyKinematics(d, "d")
    F = generalized_forces(kin, pi, grav, wrench, "id")
    _, qd = d.inverse_rates("i")
    force = [d.B.define(f"force_{r}", F[r]) for r in range(f)]
    ev = [from_table(
        "inverse_dynamics", ins,
        [port("force", (f,), force, "actuator forces on their moving links",
              _force_units(d)),
         port("constraint", (N - f,), F[f:], "intensities of the constraint wrenches J_c in the limbs' wrenches "
                                             "on the platform"),
         port("power", (f,), [force[r] * qd[r] for r in range(f)], "actuator powers force * q_a_dot", "W")]
        + diag + [pivot])]
    Y = [[] for _ in range(f)]
    for b in range(nb):
        for k in range(10):
            unit = [tuple(sp.Integer(1 if (bb == b and kk == k) else 0) for kk in range(10)) for bb in range(nb)]
            col = generalized_forces(kin, unit, grav, None, f"Y{b}_{k}_", explicit_pinv=True)
            for r in range(f):
                Y[r].append(col[r])
    ev.append(from_table(
        "dynamics_regressor", ins,
        [port("Y", (f, 10 * nb), Y, f"d force / d inertia, bodies {names}")] + diag + [pivot]))
    from . import motion_equations  # (imports this module)

    return ev + motion_equations.evaluators(d, ins, port, diag, pivot, pi, grav, wrench, _force_units(d))
