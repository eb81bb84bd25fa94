"""The 3-PRS (Sprint Z3) kinematic model as screws, for any backend (paper Section IV).

Written once on component tuples (see :mod:`parakin.screw_formulas`), so the
same code gives SymPy expressions to ``derive/``, CasADi graphs, and NumPy
arrays for a batch of poses.

Geometry and notation (``NOTES.md``):

* ``beta_i = 11 pi/6 - (i-1) 2 pi/3`` (330, 210, 90 degrees);
* ``b_i = b (cos beta_i, sin beta_i, 0)`` is O -> B_i on the base;
* ``a_i = R a_i0`` is O' -> A_i with ``a_i0 = a (cos beta_i, sin beta_i, 0)``;
* ``s1 = (0, 0, 1)`` slider, ``s2_i = (sin beta_i, -cos beta_i, 0)`` revolute
  axis, ``s3_i`` along the rod P_i -> A_i, ``n1_i = s1 x s2_i``;
* the spherical joint at A_i is three revolutes with axes ``s3`` (rod),
  ``s4 = s2`` and ``s5 = s3 x s2``, an independent triple.

Joint order in a limb (from the base): P (s1, actuated), R (s2 through P_i),
S = R(s3) R(s4) R(s5) through A_i; restriction twist: rotation about n1
through P_i (Eq. 28).  All screws are referred to O' on base axes.
"""

from __future__ import annotations

from dataclasses import dataclass

from . import screw_formulas as sf

__all__ = ["LimbScrews3PRS", "limb_beta", "rotation_zxz", "limb_screws"]


def limb_beta(backend, i: int) -> tuple:
    """``(cos beta_i, sin beta_i)`` exactly, limb ``i`` in 0, 1, 2."""
    half, r3 = backend.number(1, 2), backend.sqrt(3)
    return ((r3 * half, -half), (-r3 * half, -half), (0, 1))[i]


def rotation_zxz(backend, psi, theta, phi) -> tuple:
    """``R = Rot(z, psi) Rot(x', theta) Rot(z'', phi)`` (Eq. 21), as a tuple of rows."""
    cps, sps = backend.cos(psi), backend.sin(psi)
    cth, sth = backend.cos(theta), backend.sin(theta)
    cph, sph = backend.cos(phi), backend.sin(phi)
    return (
        (cps * cph - sps * cth * sph, -cps * sph - sps * cth * cph, sps * sth),
        (sps * cph + cps * cth * sph, -sps * sph + cps * cth * cph, -cps * sth),
        (sth * sph, sth * cph, cth),
    )


def _matvec(R, v):
    return tuple(sf.dot(row, v) for row in R)


@dataclass(frozen=True)
class LimbScrews3PRS:
    """Everything screw-theoretic about one limb of the 3-PRS at one pose.

    Vectors are 3-tuples, screws 6-tuples of backend scalars.  Screws without
    suffix are referred to O'; those ending in ``_A`` to the spherical joint's
    centre A_i (same base axes), where the S joint's twists are pure rotations
    and the wrench basis is sparse.  ``move_twist(t, a_i)`` takes a twist from
    O' to A_i.
    """

    a_i: tuple  # O' -> A_i [m]
    b_i: tuple  # O -> B_i [m]
    s1: tuple
    s2: tuple
    s3: tuple
    s4: tuple
    s5: tuple
    n1: tuple
    q: object  # actuated slider displacement q_i [m] (Eq. 27)
    radicand: object  # 1 - s3x^2 - s3y^2 (negative: rod cannot reach)
    c: object  # s1 . s3 (zero: actuation singularity)
    twists_A: tuple  # 5 joint twists, base first (Eq. 28)
    restriction_twist_A: tuple  # rotation about n1 through P_i
    wrench_basis_A: tuple  # 6 wrenches: row j reciprocal to all generalized twists but j
    wrench_norms: tuple  # w_j . $_j, the normalizations of Eq. 4

    @property
    def twists(self) -> tuple:
        """The 5 joint twists referred to O' (Eq. 28)."""
        return tuple(sf.move_twist(t, sf.scale(-1, self.a_i)) for t in self.twists_A)

    @property
    def restriction_twist(self) -> tuple:
        """``((a_i - l3 s3) x n1; n1)`` referred to O'."""
        return sf.move_twist(self.restriction_twist_A, sf.scale(-1, self.a_i))

    @property
    def wrench_basis(self) -> tuple:
        """The reciprocal wrench basis referred to O'."""
        return tuple(sf.move_wrench(w, sf.scale(-1, self.a_i)) for w in self.wrench_basis_A)

    @property
    def actuation_wrench(self) -> tuple:
        """``(s3; a_i x s3)``: unit force along the rod through A_i, at O' (unnormalized)."""
        return self.wrench_basis[0]

    @property
    def constraint_wrench(self) -> tuple:
        """``(s2; a_i x s2)``: unit force along s2 through A_i, at O' (unnormalized)."""
        return self.wrench_basis[5]


def limb_screws(backend, i: int, R, r, a, b, l3) -> LimbScrews3PRS:
    """Screws of limb ``i`` (0, 1, 2) for platform rotation ``R`` and position ``r`` of O'.

    Parameters
    ----------
    backend : parakin._backend.Backend
    i : int
        Limb index, 0-based (the paper's i = 1, 2, 3).
    R : tuple of 3 row tuples
        Platform orientation (Eq. 21).
    r : 3-tuple
        Position of O' in the base frame [m].
    a, b, l3 : scalars
        Platform radius, base radius, rod length [m].

    Notes
    -----
    The reciprocal wrench basis is derived at A_i, where the spherical joint's
    twists are pure rotations; with ``m = s3 x s2``, ``c = s1.s3`` and
    ``d = s1.m`` (so ``s1 = c s3 + d m`` and ``n1 = c m - d s3``), the wrenches
    reciprocal to all generalized twists but one are (force; moment at A_i)::

        w1 = (s3; 0)           w1.$1 = c          (slider, = actuation wrench)
        w2 = (n1; 0)           w2.$2 = -l3 c      (revolute s2 through P_i)
        w3 = (d s2; l3 c s3)   w3.$3 = l3 c       (s3 at A_i)
        w4 = (n1; l3 c s2)     w4.$4 = l3 c       (s4 = s2 at A_i)
        w5 = (s2; -l3 m)       w5.$5 = -l3        (s5 = m at A_i)
        w6 = (s2; 0)           w6.$6 = l3 c       (restriction, = constraint wrench)

    Tests check every product numerically.
    """
    k = i + 1
    df = backend.define
    cb, sb = limb_beta(backend, i)
    a_i = tuple(df(f"a{k}_{ax}", e) for ax, e in zip("xyz", _matvec(R, (a * cb, a * sb, 0)), strict=True))
    b_i = (b * cb, b * sb, 0)
    s1 = (0, 0, 1)
    s2 = (sb, -cb, 0)
    s3x = df(f"s3x_{k}", (r[0] + a_i[0] - b_i[0]) / l3)
    s3y = df(f"s3y_{k}", (r[1] + a_i[1] - b_i[1]) / l3)
    radicand = df(f"rad_{k}", 1 - s3x * s3x - s3y * s3y)
    s3z = df(f"s3z_{k}", backend.sqrt(radicand))  # branch of NOTES.md: sliders below A_i
    s3 = (s3x, s3y, s3z)
    q = r[2] + a_i[2] - l3 * s3z
    n1 = sf.cross(s1, s2)
    m = tuple(df(f"m{k}_{ax}", e) for ax, e in zip("xyz", sf.cross(s3, s2), strict=True))
    s4, s5 = s2, m
    c = s3z  # s1 . s3 with s1 = (0, 0, 1)
    d = m[2]  # s1 . m
    p_A = sf.scale(-l3, s3)  # A_i -> P_i
    origin = (0, 0, 0)
    twists_A = (
        sf.prismatic(s1),
        sf.revolute(s2, p_A),
        sf.revolute(s3, origin),
        sf.revolute(s4, origin),
        sf.revolute(s5, origin),
    )
    l3c = l3 * c
    zero = (0, 0, 0)
    basis_A = (
        s3 + zero,
        n1 + zero,
        sf.scale(d, s2) + sf.scale(l3c, s3),
        n1 + sf.scale(l3c, s2),
        s2 + sf.scale(-l3, m),
        s2 + zero,
    )
    return LimbScrews3PRS(
        a_i=a_i, b_i=b_i, s1=s1, s2=s2, s3=s3, s4=s4, s5=s5, n1=n1, q=q,
        radicand=radicand, c=c, twists_A=twists_A,
        restriction_twist_A=sf.revolute(n1, p_A), wrench_basis_A=basis_A,
        wrench_norms=(c, -l3c, l3c, l3c, -l3, l3c),
    )
