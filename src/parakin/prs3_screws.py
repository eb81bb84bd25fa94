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

    Vectors are 3-tuples, screws 6-tuples of backend scalars, referred to O'.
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
    twists: tuple  # 5 joint twists, base first (Eq. 28)
    restriction_twist: tuple  # ((a_i - l3 s3) x n1; n1)
    actuation_wrench: tuple  # (s3; a_i x s3), unnormalized
    constraint_wrench: tuple  # (s2; a_i x s2), unnormalized
    wrench_basis: tuple  # 6 wrenches: row j reciprocal to all generalized twists but j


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

    They are moved to O' here; tests check every product numerically.
    """
    cb, sb = limb_beta(backend, i)
    a0 = (a * cb, a * sb, 0)
    a_i = _matvec(R, a0)
    b_i = (b * cb, b * sb, 0)
    s1 = (0, 0, 1)
    s2 = (sb, -cb, 0)
    s3x = (r[0] + a_i[0] - b_i[0]) / l3
    s3y = (r[1] + a_i[1] - b_i[1]) / l3
    radicand = 1 - s3x * s3x - s3y * s3y
    s3z = backend.sqrt(radicand)  # branch of NOTES.md: sliders below the platform
    s3 = (s3x, s3y, s3z)
    q = r[2] + a_i[2] - l3 * s3z
    n1 = sf.cross(s1, s2)
    m = sf.cross(s3, s2)
    s4, s5 = s2, m
    c = s3z  # s1 . s3 with s1 = (0, 0, 1)
    d = m[2]  # s1 . m
    p_i = sf.sub(a_i, sf.scale(l3, s3))  # O' -> P_i
    twists = (
        sf.prismatic(s1),
        sf.revolute(s2, p_i),
        sf.revolute(s3, a_i),
        sf.revolute(s4, a_i),
        sf.revolute(s5, a_i),
    )
    restriction = sf.revolute(n1, p_i)
    zero = (0, 0, 0)
    at_A = (
        s3 + zero,
        n1 + zero,
        sf.scale(d, s2) + sf.scale(l3 * c, s3),
        n1 + sf.scale(l3 * c, s2),
        s2 + sf.scale(-l3, m),
        s2 + zero,
    )
    minus_a = sf.scale(-1, a_i)  # displacement A_i -> O'
    basis = tuple(sf.move_wrench(w, minus_a) for w in at_A)
    return LimbScrews3PRS(
        a_i=a_i, b_i=b_i, s1=s1, s2=s2, s3=s3, s4=s4, s5=s5, n1=n1, q=q,
        radicand=radicand, c=c, twists=twists, restriction_twist=restriction,
        actuation_wrench=sf.line_force(s3, a_i), constraint_wrench=sf.line_force(s2, a_i),
        wrench_basis=basis,
    )
