"""Simulated measurements for the identification tests: a periodic Fourier motion inside the
workspace, forces from parakin's inverse dynamics (Newton-Euler, independent of the regressor's
use here) plus friction written out directly (not through parakin.identification.friction)."""

from __future__ import annotations

import numpy as np

GRAVITY = (0.0, 0.0, -9.81)
FRICTION = np.array([20.0, 50.0, 1.0])  # Coulomb [N], viscous [N s/m], offset [N], every actuator
WIDTH = 1e-3


def motion(mech, n=400, period=10.0, harmonics=5, seed=0):
    """t, g, g_dot, g_ddot of a periodic Fourier motion around the middle of the [workspace] box."""
    box = {c: (lo, hi) for c, lo, hi in mech.spec.workspace}
    lo = np.array([box[c][0] for c in mech.coordinates])
    hi = np.array([box[c][1] for c in mech.coordinates])
    centre, amp = (lo + hi) / 2, (hi - lo) / 4
    if mech.name in ("prs3", "rps3"):  # psi sweeps a whole turn's worth: the box is [-pi, pi]
        amp = amp * np.array([0.6, 1.0, 1.0])
    rng = np.random.default_rng(seed)
    k = np.arange(1, harmonics + 1)
    a = rng.standard_normal((len(lo), harmonics)) / k / harmonics
    w = 2 * np.pi / period
    t = np.arange(n) * (period / n)
    s, c = np.sin(np.outer(t, k) * w), np.cos(np.outer(t, k) * w)
    g = centre + amp * (s @ a.T)
    gd = amp * ((c * k * w) @ a.T)
    gdd = -amp * ((s * (k * w) ** 2) @ a.T)
    return t, g, gd, gdd


def forces(mech, g, gd, gdd, q_dot, pi=None):
    """Actuator forces [N] of the motion: rigid-body dynamics plus friction."""
    rigid = np.asarray(mech.inverse_dynamics(g, gd, gdd, gravity=GRAVITY, inertia=pi).force)
    Fc, Fv, F0 = FRICTION
    return rigid + Fc * np.tanh(q_dot / WIDTH) + Fv * q_dot + F0
