"""The limbs' elastostatics written once, on tuples of scalars, for every backend (SymPy, CasADi, NumPy).

The model of :mod:`parakin.stiffness.model` (matrix structural analysis of each limb, its
passive joints projected out), arranged so that no 6x6 compliance is ever formed: a limb
transmits only the wrenches ``w = W lam`` (W: 6 x m, its actuation and constraint wrenches
at O' on base axes), so only the m x m matrix ``A = W^T C W`` is needed, and each
compliance contributes to it as a sum of squares of a few "strain coordinates" of each
wrench column:

* a straight Euler-Bernoulli beam from X to Y (length L, unit axis e, Y - O' = d), loaded at
  its free end Y by the wrench (f; m_Y = m - d x f): with the end's cantilever compliance
  ``C_loc`` (axial L/(EA), torsion L/(GJ), bending L^3/(3EI), L^2/(2EI), L/(EI)) the form
  ``w1^T C w2`` is ``L/(EA) f_x1 f_x2 + L/(GJ) m_x1 m_x2`` plus, per bending plane,
  ``L/(EI) (M1 M2 + L^2/12 V1 V2)``: M the bending moment at the beam's midpoint
  (``m + L/2 e x f`` across the beam), V the shear force (Simpson's rule on the linear
  moment: exact).  For a round section (Iy = Iz) the two planes add to
  ``L/(EI) (M1 . M2 - M_x1 M_x2 + L^2/12 (f1 . f2 - f_x1 f_x2))``, no section frame needed;
  an oriented one (rectangle, general) uses the frame (e, y, e x y), y the section's axis
  projected normal to e;
* a passive joint's bearing at the point p (C_b = diag(c_t 1, c_r 1) on base axes):
  ``c_t f1 . f2 + c_r m_p1 . m_p2``, m_p the moment about p;
* the actuator spring (compliance c_a along the unit joint twist t at O'): ``c_a (t . w1)(t . w2)``.

Then ``K_i = W A^-1 W^T`` through ``A = L D L^T`` (no square root, no pivoting: A is
symmetric positive definite wherever the limb has compliance along every wrench it
transmits): ``V = L^-1 W^T`` row by row and ``K_i = sum_k v_k v_k^T / d_k``, 21 entries
(K is symmetric by construction).  The operations are those of ``+ - * /`` and ``sqrt``
(for L and the section frame), so the same code is SymPy for derive/ (generated NumPy, C
and CasADi), CasADi for design, NumPy for a batch.
"""

from __future__ import annotations

from parakin.formulas.screw_formulas import add, cross, dot, scale, sub

__all__ = ["actuator_coordinate", "beam_coordinates", "beam_form", "bearing_coordinates", "bearing_form", "gram",
           "ldl_stiffness", "upper_index"]


def _moment_at(w: tuple, d: tuple) -> tuple:
    """The moment of the wrench w = (f; m about O') about the point O' + d."""
    return sub(w[3:], cross(d, w[:3]))


def beam_coordinates(be, W: tuple, X: tuple, Y: tuple, origin: tuple, axis, name: str) -> tuple[list, object]:
    """Per wrench column of W, the beam's strain coordinates, and its length L.

    Parameters
    ----------
    be : Backend
        Its ``sqrt`` and ``define`` are used.
    W : tuple of 6-tuples
        The limb's transmitted wrenches (f [N]; m [N m] about O'), base axes.
    X, Y : 3-tuples
        The beam's clamped and loaded ends [m], base axes.
    origin : 3-tuple
        O' [m].
    axis : 3-tuple or None
        The section's y direction (any length, not along the beam); None: a round section.
    name : str
        A prefix for the named intermediates.

    Returns
    -------
    coordinates : list of tuple
        Per column, on the beam's axes (x along it): round ``(f_x, m_x, M, f)`` with M the
        moment at the midpoint and f the force (3-tuples, base axes); oriented ``(f_x, m_x,
        M_y, V_y, M_z, V_z)``, the midpoint moment and the shear force on the section's y and z.
    L : scalar
        The beam's length [m].
    """
    e_raw = sub(Y, X)
    L = be.define(f"{name}_L", be.sqrt(dot(e_raw, e_raw)))
    inv = be.define(f"{name}_inv_L", 1 / L)
    e = tuple(be.define(f"{name}_e{c}", x * inv) for c, x in zip("xyz", e_raw, strict=True))
    d = sub(Y, origin)
    half = be.define(f"{name}_half_L", L / 2)
    out = []
    if axis is not None:
        ap = sub(axis, scale(dot(axis, e), e))
        ny = be.define(f"{name}_inv_ny", 1 / be.sqrt(dot(ap, ap)))
        ey = tuple(be.define(f"{name}_y{c}", x * ny) for c, x in zip("xyz", ap, strict=True))
        ez = cross(e, ey)
    for k, w in enumerate(W):
        f = w[:3]
        mY = tuple(be.define(f"{name}_m{k}{c}", x) for c, x in zip("xyz", _moment_at(w, d), strict=True))
        M = add(mY, scale(half, cross(e, f)))  # the moment at the midpoint
        fx, mx = dot(e, f), dot(e, mY)
        if axis is None:
            out.append((be.define(f"{name}_fx{k}", fx), be.define(f"{name}_mx{k}", mx),
                        tuple(be.define(f"{name}_M{k}{c}", x) for c, x in zip("xyz", M, strict=True)), f))
        else:
            out.append(tuple(be.define(f"{name}_{lab}{k}", x) for lab, x in
                             zip(("fx", "mx", "My", "Vy", "Mz", "Vz"),
                                 (fx, mx, dot(ey, M), dot(ey, f), dot(ez, M), dot(ez, f)), strict=True)))
    return out, L


def beam_form(coords: list, L, coeffs: tuple, j: int, k: int):
    """``w_j^T C_beam w_k`` from :func:`beam_coordinates`' output and the beam's coefficients.

    ``coeffs``: round ``(1/(EA), 1/(GJ), 1/(EI))``; oriented ``(1/(EA), 1/(GJ), 1/(E Iy),
    1/(E Iz))`` [1/N, 1/(N m^2)]; Iy is for bending about the section's y (moment M_y,
    shear V_z), Iz about its z (M_z, V_y)."""
    a, b = coords[j], coords[k]
    L2 = L * L / 12
    axial = coeffs[0] * a[0] * b[0] + coeffs[1] * a[1] * b[1]
    if len(coeffs) == 3:
        bend = dot(a[2], b[2]) - a[1] * b[1] + L2 * (dot(a[3], b[3]) - a[0] * b[0])
        return L * (axial + coeffs[2] * bend)
    return L * (axial + coeffs[2] * (a[2] * b[2] + L2 * a[5] * b[5]) + coeffs[3] * (a[4] * b[4] + L2 * a[3] * b[3]))


def bearing_coordinates(be, W: tuple, p: tuple, origin: tuple, name: str) -> list:
    """Per column: (f, m_p), the force and the moment about the bearing's point p."""
    d = sub(p, origin)
    return [(w[:3], tuple(be.define(f"{name}_m{k}{c}", x) for c, x in zip("xyz", _moment_at(w, d), strict=True)))
            for k, w in enumerate(W)]


def bearing_form(coords: list, coeffs: tuple, j: int, k: int):
    """``w_j^T C_b w_k``, coeffs = (c_t [m/N], c_r [rad/(N m)])."""
    return coeffs[0] * dot(coords[j][0], coords[k][0]) + coeffs[1] * dot(coords[j][1], coords[k][1])


def actuator_coordinate(be, W: tuple, t: tuple, name: str) -> list:
    """Per column: t . w, the power of the wrench on the drive's unit twist t (v; w) at O'."""
    return [be.define(f"{name}_p{k}", dot(t[:3], w[:3]) + dot(t[3:], w[3:])) for k, w in enumerate(W)]


def upper_index(m: int) -> list[tuple[int, int]]:
    """The (j, k), j <= k, of an m x m symmetric matrix, row by row."""
    return [(j, k) for j in range(m) for k in range(j, m)]


def gram(m: int, terms: list) -> dict:
    """``A[j, k]`` (j <= k) summed over ``terms``: callables ``(j, k) -> scalar``."""
    out = {}
    for j, k in upper_index(m):
        acc = 0
        for term in terms:
            acc = acc + term(j, k)
        out[(j, k)] = acc
    return out


def ldl_stiffness(be, W: tuple, A: dict, name: str) -> dict:
    """``W A^-1 W^T`` (6 x 6, entries (r, c) with r <= c) by ``A = L D L^T`` (A symmetric positive
    definite, upper entries ``A[(j, k)]``): ``V = L^-1 W^T``, ``sum_k v_k v_k^T / d_k``."""
    m = len(W)
    Lf: dict = {}
    dinv = []
    dvals = []
    for j in range(m):
        dj = A[(j, j)] - sum((Lf[(j, l)] ** 2 * dvals[l] for l in range(j)), 0)
        dj = be.define(f"{name}_d{j}", dj)
        dvals.append(dj)
        dinv.append(be.define(f"{name}_dinv{j}", 1 / dj))
        for i in range(j + 1, m):
            lij = A[(j, i)] - sum((Lf[(i, l)] * Lf[(j, l)] * dvals[l] for l in range(j)), 0)
            Lf[(i, j)] = be.define(f"{name}_l{i}{j}", lij * dinv[j])
    V = []
    for j in range(m):
        v = tuple(W[j])
        for l in range(j):
            v = sub(v, scale(Lf[(j, l)], V[l]))
        V.append(tuple(be.define(f"{name}_v{j}_{c}", x) for c, x in enumerate(v)))
    Vs = [tuple(be.define(f"{name}_vs{j}_{c}", x * dinv[j]) for c, x in enumerate(V[j])) for j in range(m)]
    return {(r, c): sum((Vs[j][r] * V[j][c] for j in range(m)), 0) for r in range(6) for c in range(r, 6)}
