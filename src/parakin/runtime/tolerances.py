"""The screening numbers that Python and the generated C share, written once.

The accuracy contract of :mod:`parakin.core.accuracy` (``|y - y*| <= ACCURACY_RTOL |y*|
+ ACCURACY_ATOL``) and the per-sample C status screens (:mod:`parakin.runtime.c_status`,
:mod:`parakin.runtime.c_blocked_status`, the packed forward motion of
:mod:`parakin.runtime.c_sources`) must decide the same samples to the bit, so the C text
of the threshold is made here from the same constants (:func:`output_threshold_c`),
never typed into a C string by hand.
"""

from __future__ import annotations

import sys

__all__ = ["ACCURACY_ATOL", "ACCURACY_RTOL", "EPS", "FORWARD_MAX_ITERATIONS", "FORWARD_MAX_ITERATIONS_MAX", "FORWARD_TOL",
           "FORWARD_TOL_MAX", "NOISE_FACTOR",
           "SCREEN", "WIDENING", "output_threshold", "output_threshold_c", "squared_threshold_c"]

# |y - y_exact| <= ACCURACY_RTOL |y_exact| + ACCURACY_ATOL (2-norms, SI units)
ACCURACY_RTOL = 1e-6
ACCURACY_ATOL = 1e-12
EPS = sys.float_info.epsilon  # 2.220446049250313e-16: double precision's unit roundoff x 2
# an output norm below NOISE_FACTOR eps times the batch's input scale may be cancellation noise
NOISE_FACTOR = 1e7
SCREEN = 1e-2  # the accuracy estimate is computed where min(transmission, pivot ratio) is below this
# the C screens compare squared norms with the squared threshold widened by this (relative):
# a sample within rounding of the threshold goes to the exact check in Python
WIDENING = 1e-9
# forward kinematics (Newton's method, in Python and in C, and the exported library's example):
# converged when |IK(g) - q| <= FORWARD_TOL [m or rad], in at most FORWARD_MAX_ITERATIONS steps
FORWARD_TOL = 1e-12
FORWARD_MAX_ITERATIONS = 40
# the largest tol and max_iterations accepted: a tolerance of a millimetre (or milliradian) on
# the actuators is no forward kinematics any more (tol = inf returned the start pose 0.7 m off);
# Newton converges in under 10 steps where it converges, and the C kernel takes a C long
FORWARD_TOL_MAX = 1e-3
FORWARD_MAX_ITERATIONS_MAX = 10_000


def output_threshold(v: float, a: float, length: float) -> float:
    """An output norm below this may be cancellation noise: NOISE_FACTOR eps times the batch's
    input scale V + V/L + V^2/L + A, less ACCURACY_ATOL.

    Parameters
    ----------
    v, a : float
        The largest rate and acceleration input (angular ones times max(L, 1)), SI units.
    length : float
        The characteristic length L [m].
    """
    return NOISE_FACTOR * EPS * (v + v / length + v * v / length + a) - ACCURACY_ATOL


def output_threshold_c(v: str, a: str, length: str) -> str:
    """:func:`output_threshold` as a C expression of the C variables named ``v``, ``a``, ``length``
    (the same operations in the same order, so the same double to the bit)."""
    return (f"{NOISE_FACTOR!r} * {EPS!r} * ({v} + {v} / {length} + {v} * {v} / {length} + {a}) "
            f"- {ACCURACY_ATOL!r}")


def squared_threshold_c(thr: str, enabled: str = "1") -> str:
    """The squared threshold the C screens compare squared norms with, widened by WIDENING;
    -1 (no output is screened) where ``enabled`` is false or the threshold is not positive."""
    return f"(({enabled}) && {thr} > 0.0) ? {thr} * {thr} * (1.0 + {WIDENING!r}) : -1.0"
