"""Symbolic derivation for the 3-PRS (Sprint Z3), paper Section IV.

Everything is derived here from the model in :mod:`parakin.prs3_screws` and
the screw algebra of :mod:`parakin.screw_formulas`, run on SymPy:

1. the constrained coordinates phi, x, y, by solving the revolute constraints
   ``(r + a_i) . s2_i = 0`` (Eq. 23), not typed in (Eqs. 24-26 are checked
   against the result in :mod:`derive.paper_check`);
2. the coordinate maps J_v, H_v, J_w, H_w from g = (psi, theta, z) to the
   twist and accelerator (Eqs. 36-40), by differentiation;
3. the limb twists, actuation and constraint wrenches, J = [J_a; J_c]
   (Eqs. 28-29), each limb's J_i^-1 from its explicit reciprocal wrenches;
4. the Hessian layers H_a, H_c (Eqs. 32-33, Fig. 2) as
   ``(J_i^LP)^T M_r J_i^LP`` with ``M_r[j, k] = w_r . [$_j, $_k]``;
5. the evaluators: inverse kinematics (Eq. 27), inverse/forward velocity and
   acceleration (Eqs. 6-7, 18-19), limb joint rates and accelerations
   (Eqs. 8, 20).

J^+ (= J^-1 here, N = 6) comes from a QR factorization of the unit-scaled J
(parakin.linalg_formulas), not from a symbolic 6x6 inverse and not from the
(psi, theta, z) basis, which loses rank at theta = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from parakin import linalg_formulas as la
from parakin import screw_formulas as sf
from parakin._backend import _SymPyBackend
from parakin.prs3_screws import limb_beta, limb_screws, rotation_zxz

from .program import Evaluator, Port, StagingBackend

PLAIN = _SymPyBackend()

psi, theta, z = sp.symbols("psi theta z", real=True)
psi_dot, theta_dot, z_dot = sp.symbols("psi_dot theta_dot z_dot", real=True)
psi_ddot, theta_ddot, z_ddot = sp.symbols("psi_ddot theta_ddot z_ddot", real=True)
a, b, l3 = sp.symbols("a b l3", positive=True)
q_a_dot = sp.symbols("q1_dot q2_dot q3_dot", real=True)
q_a_ddot = sp.symbols("q1_ddot q2_ddot q3_ddot", real=True)
G = (psi, theta, z)
G_DOT = (psi_dot, theta_dot, z_dot)
G_DDOT = (psi_ddot, theta_ddot, z_ddot)


@dataclass
class ConstraintSolution:
    """The constrained coordinates from Eq. 23 and how they were found."""

    equations: list  # (r + a_i).s2_i, i = 1..3, in x, y, phi
    residual: sp.Expr  # third equation after eliminating x, y
    branches: list  # all solutions phi(psi)
    phi: sp.Expr
    x: sp.Expr
    y: sp.Expr


def solve_constraints() -> ConstraintSolution:
    """Solve ``(r + a_i)^T s2_i = 0`` (Eq. 23) for x, y, phi given psi, theta.

    The equations are linear in x, y: two of them give x, y in terms of phi;
    the third then factors as ``c(theta) sin(phi + psi)``.  Of its roots
    phi = -psi and phi = pi - psi, the assembly mode with R = I at
    psi = theta = 0 (phi = -psi) is the Sprint Z3's.
    """
    phi, x, y = sp.symbols("phi x y", real=True)
    R = sp.Matrix(rotation_zxz(PLAIN, psi, theta, phi))
    eqs = []
    for i in range(3):
        cb, sb = limb_beta(PLAIN, i)
        a_i = R * sp.Matrix([a * cb, a * sb, 0])
        s2 = sp.Matrix([sb, -cb, 0])
        eqs.append(sp.expand((sp.Matrix([x, y, z]) + a_i).dot(s2)))
    xy = sp.solve(eqs[:2], [x, y], dict=True)
    if len(xy) != 1:
        raise RuntimeError("Eq. 23: expected a unique linear solution for x, y")
    xy = xy[0]
    residual = sp.factor(sp.trigsimp(eqs[2].subs(xy)))
    branches = []
    for factor in sp.Mul.make_args(residual):
        if factor.has(phi):
            branches.extend(sp.solve(factor, phi))
    home = [br for br in branches if sp.simplify(R.subs({phi: br, psi: 0, theta: 0}) - sp.eye(3)) == sp.zeros(3)]
    if len(home) != 1:
        raise RuntimeError(f"Eq. 23: cannot select the assembly mode among {branches}")
    phi_sol = home[0]
    xs = _tidy(xy[x].subs(phi, phi_sol))
    ys = _tidy(xy[y].subs(phi, phi_sol))
    return ConstraintSolution(eqs, residual, branches, phi_sol, xs, ys)


def _tidy(e):
    """Write ``e`` as f(theta) * sin(2 psi) or f(theta) * cos(2 psi) when it is one
    (for a readable report; the value is unchanged)."""
    def poly(x):  # in cos(psi) only
        return sp.expand(sp.expand_trig(x)).subs(sp.sin(psi) ** 2, 1 - sp.cos(psi) ** 2)

    for harmonic in (sp.sin(2 * psi), sp.cos(2 * psi)):
        ratio = sp.simplify(poly(e) / poly(harmonic))
        if not ratio.has(psi):
            return sp.factor(ratio) * harmonic
    return sp.factor(sp.trigsimp(e))


@dataclass
class CoordinateMaps:
    """J_v, H_v, J_w, H_w of Eqs. 36-40 (plain SymPy in psi, theta, z, a).

    ``H_v[i][j, k] = d J_v[i, k] / d g_j`` and likewise H_w (NOTES.md), so that
    ``v_dot_i = J_v[i, :] g_ddot + g_dot^T H_v[i] g_dot``.
    """

    r: sp.Matrix
    R: sp.Matrix
    J_v: sp.Matrix
    H_v: list
    J_w: sp.Matrix
    H_w: list


def coordinate_maps(sol: ConstraintSolution) -> CoordinateMaps:
    g = sp.Matrix(G)
    r = sp.Matrix([sol.x, sol.y, z])
    phi = sp.Symbol("phi", real=True)
    R = sp.Matrix(rotation_zxz(PLAIN, psi, theta, phi)).subs(phi, sol.phi)
    R = R.applyfunc(lambda e: sp.trigsimp(sp.expand(e)))
    J_v = r.jacobian(g).applyfunc(sp.simplify)
    cols = []
    for k in range(3):
        Omega = (R.diff(G[k]) * R.T).applyfunc(lambda e: sp.trigsimp(sp.expand(e)))
        if (Omega + Omega.T).applyfunc(sp.simplify) != sp.zeros(3):
            raise RuntimeError("dR/dg R^T is not skew-symmetric")
        cols.append([Omega[2, 1], Omega[0, 2], Omega[1, 0]])
    J_w = sp.Matrix(3, 3, lambda i, k: sp.simplify(cols[k][i]))

    def layers(Jm):
        return [sp.Matrix(3, 3, lambda j, k: sp.simplify(Jm[i, k].diff(G[j]))) for i in range(3)]

    return CoordinateMaps(r, R, J_v, layers(J_v), J_w, layers(J_w))


class Derivation:
    """All symbolic quantities of the 3-PRS and the evaluators built from them."""

    def __init__(self, progress=print):
        self.progress = progress
        progress("  solving the revolute constraints (Eq. 23)")
        self.solution = solve_constraints()
        progress(f"    phi = {self.solution.phi}, x = {self.solution.x}, y = {self.solution.y}")
        progress("  coordinate maps J_v, H_v, J_w, H_w (Eqs. 36-40)")
        self.maps = coordinate_maps(self.solution)
        self.B = StagingBackend()
        self._stage_platform()
        progress("  limb screws, wrench bases, J, QR of J, Hessian layers")
        self._stage_limbs()
        self._stage_jacobian()

    # -- staging -----------------------------------------------------------
    def _trig(self, e):
        """``e`` with sin/cos of psi, 2 psi, theta replaced by staged symbols
        (double angles staged once, not expanded into every entry)."""
        B = self.B
        s, c = B.sin(psi), B.cos(psi)
        sub2 = {sp.sin(2 * psi): B.define("sin_2psi", 2 * s * c),
                sp.cos(2 * psi): B.define("cos_2psi", c * c - s * s)}
        sub = {sp.sin(psi): s, sp.cos(psi): c, sp.sin(theta): B.sin(theta), sp.cos(theta): B.cos(theta)}
        return sp.expand_trig(e.xreplace(sub2)).xreplace(sub)

    def _stage_platform(self):
        B, M = self.B, self.maps
        self.R = tuple(
            tuple(B.define(f"R{i}{j}", self._trig(M.R[i, j])) for j in range(3)) for i in range(3)
        )
        self.r = (B.define("x", self._trig(M.r[0])), B.define("y", self._trig(M.r[1])), z)
        self.J_v = M.J_v.applyfunc(self._trig)
        self.J_w = M.J_w.applyfunc(self._trig)
        self.H_v = [h.applyfunc(self._trig) for h in M.H_v]
        self.H_w = [h.applyfunc(self._trig) for h in M.H_w]
        gd = sp.Matrix(G_DOT)
        gdd = sp.Matrix(G_DDOT)
        v = self.J_v * gd
        w = self.J_w * gd
        v = tuple(B.define(f"v_{ax}", e) for ax, e in zip("xyz", v, strict=True))
        w = tuple(B.define(f"w_{ax}", e) for ax, e in zip("xyz", w, strict=True))
        v_dot = [(self.J_v[i, :] * gdd)[0] + (gd.T * self.H_v[i] * gd)[0] for i in range(3)]
        w_dot = [(self.J_w[i, :] * gdd)[0] + (gd.T * self.H_w[i] * gd)[0] for i in range(3)]
        v_dot = tuple(B.define(f"vdot_{ax}", e) for ax, e in zip("xyz", v_dot, strict=True))
        w_dot = tuple(B.define(f"wdot_{ax}", e) for ax, e in zip("xyz", w_dot, strict=True))
        self.twist = v + w  # (v; w) at O' (Eq. 3)
        self.acceleration = v_dot + w_dot  # ordinary (v_dot; w_dot)
        A_lin = sf.sub(v_dot, sf.cross(w, v))
        self.accelerator = tuple(B.define(f"A_{ax}", e) for ax, e in zip("xyz", A_lin, strict=True)) + w_dot

    def _stage_limbs(self):
        B = self.B
        self.limbs = [limb_screws(B, i, self.R, self.r, a, b, l3) for i in range(3)]
        self.radicands = [L.radicand for L in self.limbs]
        self.q = [L.q for L in self.limbs]
        # bracket coefficients w_r . [$_j, $_k] at A_i over the 6 generalized
        # twists (5 joints + restriction); expanded so identically-zero ones
        # (e.g. s3 . (s3 x u)) vanish instead of being computed
        self.M_act, self.M_con, self.brackets_A = [], [], []
        for L in self.limbs:
            gen = L.twists_A + (L.restriction_twist_A,)
            brackets = {(j, k): sf.bracket(gen[j], gen[k]) for j in range(6) for k in range(j + 1, 6)}
            self.M_act.append({jk: sp.expand(sf.reciprocal(L.wrench_basis_A[0], br)) for jk, br in brackets.items()})
            self.M_con.append({jk: sp.expand(sf.reciprocal(L.wrench_basis_A[5], br)) for jk, br in brackets.items()})
            self.brackets_A.append({jk: tuple(sp.expand(c) for c in br) for jk, br in brackets.items()})

    def _stage_jacobian(self):
        B = self.B
        rows = []
        for L in self.limbs:
            rows.append(sf.scale(1 / L.wrench_norms[0], L.wrench_basis[0]))
        for L in self.limbs:
            rows.append(sf.scale(1 / L.wrench_norms[5], L.wrench_basis[5]))
        self.J = tuple(tuple(B.define(f"J{r}{c}", e) for c, e in enumerate(row)) for r, row in enumerate(rows))
        # unit-consistent scaling: linear columns and J_a rows are dimensionless,
        # the characteristic length a makes moment columns and J_c rows so too
        dr = (1, 1, 1, a, a, a)
        dc = (1, 1, 1, 1 / a, 1 / a, 1 / a)
        Js = [[dr[r] * self.J[r][c] * dc[c] for c in range(6)] for r in range(6)]
        columns = tuple(tuple(Js[r][c] for r in range(6)) for c in range(6))
        Q, Rq = la.qr_mgs(B, columns, name="qr")
        self.r_diag = tuple(Rq[j][j] for j in range(6))
        Ps = la.pinv_from_qr(B, Q, Rq, name="Jsp")
        self.J_pinv = tuple(tuple(dc[c] * Ps[c][r] * dr[r] for r in range(6)) for c in range(6))

    # -- building blocks ---------------------------------------------------
    def joint_rates_from_twist(self, twist, tag):
        """theta_dot of every limb (6 each: 5 joints + restriction) by J_i^-1 (Eq. 4)."""
        B = self.B
        out = []
        for i, L in enumerate(self.limbs):
            tA = tuple(B.define(f"{tag}tA{i + 1}_{k}", e) for k, e in enumerate(sf.move_twist(twist, L.a_i)))
            th = tuple(
                B.define(f"{tag}thd{i + 1}_{j + 1}", sf.reciprocal(w, tA) / nrm)
                for j, (w, nrm) in enumerate(zip(L.wrench_basis_A, L.wrench_norms, strict=True))
            )
            out.append(th)
        return out

    def bias(self, rates, M, norm_index):
        """``sum_{j<k} th_j th_k w_r.[$_j, $_k] / (w_r . $_r)`` per limb, over the 5 joints
        (the restriction intensity is zero along feasible motion)."""
        out = []
        for i, L in enumerate(self.limbs):
            th = rates[i]
            total = sp.Integer(0)
            for (j, k), coeff in M[i].items():
                if k < 5 and coeff != 0:
                    total += th[j] * th[k] * coeff
            out.append(total / L.wrench_norms[norm_index])
        return out

    def forward_twist(self, qd):
        return tuple(sum(self.J_pinv[K][r] * qd[r] for r in range(3)) for K in range(6))

    def forward_accelerator(self, qd, qdd, tag):
        twist = tuple(self.B.define(f"{tag}twist_{k}", e) for k, e in enumerate(self.forward_twist(qd)))
        rates = self.joint_rates_from_twist(twist, tag)
        rhs = [qdd[i] + e for i, e in enumerate(self.bias(rates, self.M_act, 0))]
        rhs += self.bias(rates, self.M_con, 5)
        rhs = [self.B.define(f"{tag}rhs_{k}", e) for k, e in enumerate(rhs)]
        A = tuple(sum(self.J_pinv[K][r] * rhs[r] for r in range(6)) for K in range(6))
        return twist, rates, tuple(self.B.define(f"{tag}Acc_{k}", e) for k, e in enumerate(A))

    def inverse_rates(self, tag="i"):
        rates = self.joint_rates_from_twist(self.twist, tag)
        return rates, [th[0] for th in rates]

    def inverse_accelerations(self, rates):
        out = []
        bias = self.bias(rates, self.M_act, 0)
        for i, L in enumerate(self.limbs):
            AA = sf.move_twist(self.accelerator, L.a_i)
            out.append(sf.reciprocal(L.wrench_basis_A[0], AA) / L.wrench_norms[0] - bias[i])
        return out

    def limb_accelerations(self, rates, A, tag):
        """theta_ddot_i = J_i^-1 (A - th^T H_i th) at A_i (Eqs. 16, 20)."""
        B = self.B
        out = []
        for i, L in enumerate(self.limbs):
            th = rates[i]
            AA = sf.move_twist(A, L.a_i)
            quad = [sp.Integer(0)] * 6
            for (j, k), br in self.brackets_A[i].items():
                if k < 5:
                    for K in range(6):
                        if br[K] != 0:
                            quad[K] += th[j] * th[k] * br[K]
            res = tuple(B.define(f"{tag}res{i + 1}_{K}", AA[K] - quad[K]) for K in range(6))
            out.append(tuple(sf.reciprocal(w, res) / nrm
                             for w, nrm in zip(L.wrench_basis_A, L.wrench_norms, strict=True)))
        return out

    def hessian(self):
        """Layers ``H[r] = (J_i^LP)^T M_r J_i^LP`` (Fig. 2, Eqs. 32-33), (6, 6, 6)."""
        B = self.B
        LP = []
        for i, L in enumerate(self.limbs):
            cols = []
            for col in range(6):
                t = tuple(self.J_pinv[K][col] for K in range(6))
                tA = sf.move_twist(t, L.a_i)
                cols.append(tuple(B.define(f"LP{i + 1}_{j}{col}", sf.reciprocal(w, tA) / nrm)
                                  for j, (w, nrm) in enumerate(zip(L.wrench_basis_A, L.wrench_norms, strict=True))))
            LP.append([[cols[col][j] for col in range(6)] for j in range(6)])  # LP[j][col]
        layers = []
        for r in range(6):
            i = r % 3
            M = self.M_act[i] if r < 3 else self.M_con[i]
            nrm = self.limbs[i].wrench_norms[0 if r < 3 else 5]
            P = LP[i]
            # T = M P (M strictly upper triangular, sparse), then H = P^T T
            T = [[B.define(f"HT{r}_{j}{q}", sum((M[(j, k)] * P[k][q] for k in range(j + 1, 6)
                                                   if M[(j, k)] != 0), sp.Integer(0)) / nrm)
                  for q in range(6)] for j in range(6)]
            layers.append([[sum(P[j][p] * T[j][q] for j in range(6)) for q in range(6)] for p in range(6)])
        return layers


def _flat(x):
    if isinstance(x, (list, tuple)):
        return [e for item in x for e in _flat(item)]
    if isinstance(x, sp.MatrixBase):
        return list(x)
    return [x]


def _port(name, shape, value, doc="", unit=""):
    entries = [sp.sympify(e) for e in _flat(value)]
    n = 1
    for s in shape:
        n *= s
    if len(entries) != n:
        raise ValueError(f"port {name}: {len(entries)} entries for shape {shape}")
    return Port(name, shape, entries, doc, unit)


def inputs(*names):
    table = {
        "g": _port("g", (3,), G, "generalized coordinates (psi [rad], theta [rad], z [m])"),
        "g_dot": _port("g_dot", (3,), G_DOT, "their rates [rad/s, rad/s, m/s]"),
        "g_ddot": _port("g_ddot", (3,), G_DDOT, "their accelerations [rad/s^2, rad/s^2, m/s^2]"),
        "q_a_dot": _port("q_a_dot", (3,), q_a_dot, "actuator rates [m/s]"),
        "q_a_ddot": _port("q_a_ddot", (3,), q_a_ddot, "actuator accelerations [m/s^2]"),
        "geometry": _port("geometry", (3,), (a, b, l3), "(a, b, l3): platform radius, base radius, rod length [m]"),
    }
    return [table[n] for n in names]


def evaluators(d: Derivation) -> list[Evaluator]:
    """The evaluator specifications of the 3-PRS (unbuilt)."""
    # diagnostics, one number per sample (the runtime's validity checks)
    rads = _port("radicand", (3,), d.radicands, "1 - s3x_i^2 - s3y_i^2 per limb: < 0 unreachable, "
                 "sqrt = s1.s3_i (0: actuation singularity)")
    rad = _port("min_radicand", (1,), [sp.Min(*d.radicands)],
                "min_i (1 - s3x_i^2 - s3y_i^2): < 0 unreachable, sqrt = min_i s1.s3_i")
    rdiag = _port("pivot_ratio", (1,), [sp.Min(*d.r_diag) / sp.Max(*d.r_diag)],
                  "min/max of the diagonal of R in the QR of the unit-scaled J (upper bound of 1/cond)")
    ev = []
    ev.append(Evaluator(
        "inverse_kinematics", "Actuator displacements q_i (Eq. 27).",
        inputs("g", "geometry"), [_port("q", (3,), d.q, "slider displacements", "m"), rads]))
    ev.append(Evaluator(
        "pose", "Platform pose: position r of O' and orientation R (Eqs. 21, 24-26).",
        inputs("g", "geometry"),
        [_port("r", (3,), d.r, "position of O'", "m"), _port("R", (3, 3), d.R, "rotation matrix")]))
    ev.append(Evaluator(
        "coordinate_maps", "J_v, H_v, J_w, H_w (Eqs. 36-40): v = J_v g_dot, v_dot = J_v g_ddot + g_dot^T H_v g_dot.",
        inputs("g", "geometry"),
        [_port("J_v", (3, 3), d.J_v), _port("H_v", (3, 3, 3), d.H_v),
         _port("J_w", (3, 3), d.J_w), _port("H_w", (3, 3, 3), d.H_w)]))
    ev.append(Evaluator(
        "twist", "Platform twist (v; w) at O' on base axes (Eqs. 36, 39).",
        inputs("g", "g_dot", "geometry"), [_port("twist", (6,), d.twist, "(v [m/s]; w [rad/s])")]))
    ev.append(Evaluator(
        "accelerator", "Platform accelerator A = (v_dot - w x v; w_dot) at O' (Eqs. 13, 37, 40).",
        inputs("g", "g_dot", "g_ddot", "geometry"),
        [_port("accelerator", (6,), d.accelerator, "[m/s^2; rad/s^2]")]))
    ev.append(Evaluator(
        "jacobian", "Generalized Jacobian J = [J_a; J_c] (Eq. 29), rows: actuation wrenches / (s1.s3), "
        "constraint wrenches / (l3 s1.s3), at O'.",
        inputs("g", "geometry"), [_port("J", (6, 6), d.J), rad]))
    ev.append(Evaluator(
        "hessian", "Manipulator Hessian H = [H_a; H_c] (Eqs. 32-33, Fig. 2), layer first.",
        inputs("g", "geometry"), [_port("H", (6, 6, 6), d.hessian()), rad, rdiag]))
    rates_i, qd_i = d.inverse_rates("i")
    ev.append(Evaluator(
        "inverse_velocity", "Actuator rates q_a_dot = J_a $_t (Eq. 6).",
        inputs("g", "g_dot", "geometry"), [_port("q_a_dot", (3,), qd_i, "", "m/s"), rad]))
    ev.append(Evaluator(
        "inverse_acceleration",
        "Actuator accelerations q_a_ddot = J_a A - $_t^T J_a^T H_a J_a $_t (Eq. 18).",
        inputs("g", "g_dot", "g_ddot", "geometry"),
        [_port("q_a_ddot", (3,), d.inverse_accelerations(rates_i), "", "m/s^2"), rad]))
    ev.append(Evaluator(
        "motion", "Everything along a path at once: q, q_a_dot, q_a_ddot, twist and ordinary acceleration of the platform.",
        inputs("g", "g_dot", "g_ddot", "geometry"),
        [_port("q", (3,), d.q, "", "m"), _port("q_a_dot", (3,), qd_i, "", "m/s"),
         _port("q_a_ddot", (3,), d.inverse_accelerations(rates_i), "", "m/s^2"),
         _port("twist", (6,), d.twist, "(v; w)"), _port("acceleration", (6,), d.acceleration, "(v_dot; w_dot)"), rad]))
    ft = d.forward_twist(q_a_dot)
    ev.append(Evaluator(
        "forward_velocity", "Platform twist $_t = J^+ q_dot = J_a^P q_a_dot (Eq. 7).",
        inputs("g", "q_a_dot", "geometry"), [_port("twist", (6,), ft), rad, rdiag]))
    twist_f, rates_f, A_f = d.forward_accelerator(q_a_dot, q_a_ddot, "f")
    ev.append(Evaluator(
        "forward_acceleration", "Platform accelerator A = J^+ (q_ddot + q_dot^T H q_dot) (Eq. 19).",
        inputs("g", "q_a_dot", "q_a_ddot", "geometry"), [_port("accelerator", (6,), A_f), rad, rdiag]))
    rates_l = d.joint_rates_from_twist(tuple(d.B.define(f"ltwist_{k}", e) for k, e in enumerate(ft)), "l")
    ev.append(Evaluator(
        "limb_joint_rates", "Joint rates of every limb theta_dot_i = J_i^LP q_dot (Eq. 8): "
        "slider, revolute, spherical (s3, s4, s5), restriction (0).",
        inputs("g", "q_a_dot", "geometry"), [_port("theta_dot", (3, 6), rates_l), rad, rdiag]))
    ev.append(Evaluator(
        "limb_joint_accelerations", "Joint accelerations of every limb (Eq. 20).",
        inputs("g", "q_a_dot", "q_a_ddot", "geometry"),
        [_port("theta_ddot", (3, 6), d.limb_accelerations(rates_f, A_f, "fl")), rad, rdiag]))
    return ev
