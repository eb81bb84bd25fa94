"""Numpydoc docstrings of :class:`~parakin.mechanism.Mechanism`'s methods from one glossary.

Every argument name of the public methods means one thing everywhere (``g``,
``q_a_dot``, ``geometry``, ...); its numpydoc entry (type, shape, units) is
written once in :data:`GLOSSARY`.  :func:`numpydoc` completes a method's own
summary with the Parameters of its signature, its Returns and the Raises that
its keyword arguments imply, so ``help()`` shows the full numpydoc text.
"""

from __future__ import annotations

import inspect
import textwrap
from collections.abc import Callable
from typing import TypeVar

__all__ = ["GLOSSARY", "numpydoc", "array_returns"]

GLOSSARY = {
    "g": "array_like, shape (..., n_g)\n    Generalized coordinates of the pose [m or rad], in the order of\n"
         "    :attr:`~parakin.mechanism.Mechanism.coordinates` (3-PRS: psi, theta [rad], z [m]).",
    "g_dot": "array_like, shape (..., n_g)\n    Their rates [m/s or rad/s].",
    "g_ddot": "array_like, shape (..., n_g)\n    Their accelerations [m/s^2 or rad/s^2].",
    "q": "array_like, shape (..., f)\n    Actuated joint displacements [m for a slider, rad for a revolute].",
    "q_a_dot": "array_like, shape (..., f)\n    Actuator rates [m/s or rad/s].",
    "q_a_ddot": "array_like, shape (..., f)\n    Actuator accelerations [m/s^2 or rad/s^2].",
    "g0": "array_like, shape (..., n_g), optional\n    Initial guesses of the pose for Newton's method (default: the\n"
          "    description's home pose); they select the assembly mode.",
    "geometry": "None, Parameters, dict or object with the parameter attributes, optional\n"
                "    The description's parameters [m or rad]; None (default) or missing ones: the\n"
                "    description's defaults (the Sprint Z3 for the 3-PRS).  Checked by\n"
                "    :meth:`~parakin.mechanism.Mechanism.geometry` (positive, and the description's\n"
                "    ``[[conditions]]``).",
    "backend": "{'auto', 'numpy', 'casadi', 'c'}, optional\n    ``'auto'`` (default): ``'c'`` when a C compiler works, else ``'numpy'``\n"
               "    (decided once per process, said once on stderr; ``$PARAKIN_BACKEND``\n"
               "    overrides it); generated NumPy, CasADi's VM, or the generated C kernels\n"
               "    (compiled once per machine into the cache folder).",
    "errors": "{'raise', 'mask'}, optional\n    ``'raise'`` (default): the first invalid sample raises;\n"
              "    ``'mask'``: return ``Masked(value, valid)`` with NaN in the invalid samples.",
    "singularity_tol": "float, optional\n    Threshold in [0, 1) on the dimensionless singularity measures (default\n"
                       "    1e-4): each limb's transmission measure for everything that divides by\n"
                       "    it, the QR pivot ratio of the unit-scaled J (an upper bound of 1/cond)\n"
                       "    for everything that inverts J.",
    "tol": "float, optional\n    Newton's convergence: every actuator's residual |q_i(g) - q_i| at most\n"
           "    ``tol`` [m or rad] (default 1e-12).",
    "max_iterations": "int, optional\n    Newton iterations at most (default 40).",
    "inertia": "None, dict, str, Path or array_like, optional\n    Inertia of the bodies (see\n"
               "    :meth:`~parakin.mechanism.Mechanism.inertial_parameters`); default the description's.",
    "gravity": "array_like, shape (3,), optional\n    Gravitational acceleration [m/s^2] on base axes; default the\n"
               "    description's ((0, 0, -9.81) for the built-ins).",
    "wrench": "array_like, shape (..., 6), optional\n    External wrench ON the platform, ``(f [N]; m [N m])`` with the\n"
              "    moment about O', base axes (e.g. a cutting force: ``wrench_at_point``).",
    "limits": "None, False, dict or array_like (n_limits, 2), optional\n    The joint limits, [min, max] per limit [m or rad]: None (default) the\n"
              "    description's (:attr:`~parakin.mechanism.Mechanism.limits`); a dict by limit name\n"
              "    (``{'limb 1 stroke': (lo, hi)}``) overrides some; False: not checked.",
    "length": "float, optional\n    Characteristic length L [m] dividing the moment columns (default: the\n"
              "    description's ``length`` parameter).",
    "threads": "None or int, optional\n    Threads at most for a large batch on backend 'c' (chunks of the batch on\n"
               "    a thread pool; the other backends run in the calling thread).  None\n"
               "    (default): ``PARAKIN_NUM_THREADS``, else every core this process may run\n"
               "    on.  Batches too small to gain (below ~32 k samples per thread) run in\n"
               "    one thread; the results are bit-identical for any number of threads.",
    "force": "array_like, shape (..., f)\n    Actuator forces [N] (torques [N m] for a revolute actuator), each on its\n"
             "    moving link, positive where q grows (as :meth:`~parakin.mechanism.Mechanism.inverse_dynamics`).",
    "coordinates": "{'actuator', 'pose'}, optional\n    ``'actuator'`` (default): the equations of motion in the actuator\n"
                   "    coordinates q; ``'pose'``: in the pose coordinates g (generalized forces\n"
                   "    ``J_q^T force``, J_q = dq/dg).",
    "out": "None or ndarray, optional\n    A writeable C-contiguous float64 array of the result's shape (the batch,\n"
           "    then the output's) that the result is written into and returned as, instead\n"
           "    of a fresh array (on backend 'c' the kernel writes it directly: no page\n"
           "    faults of a new array for a large batch).  The same checks and errors as\n"
           "    without it; after an error its contents are unspecified.  It must not\n"
           "    overlap an input.",
}

_RAISES_INPUT = ("ValueError\n    A bad argument (shape, dtype, NaN or inf, batch shapes that do not\n"
                 "    broadcast, unknown backend), or inputs too large for double precision.")
_RAISES_REACH = ("UnreachablePoseError\n    A sample a limb cannot reach (where the description has ``reach``\n"
                 "    measures): which limb, which sample, by how much.")
_RAISES_LIMIT = ("JointLimitError\n    A sample beyond a declared joint limit (actuator stroke, passive joint\n"
                 "    range): which limb, which joint, its value and the limit (masked with\n"
                 "    ``errors='mask'``).")
_RAISES_SINGULAR = ("SingularConfigurationError\n    A transmission measure or the QR pivot ratio at most\n"
                    "    ``singularity_tol``, or an output that cannot be computed to the accuracy\n"
                    "    contract (1e-6 relative; see :mod:`parakin.core.accuracy`).")

F = TypeVar("F", bound=Callable)


def _section(title: str, entries: list[str]) -> str:
    return f"{title}\n{'-' * len(title)}\n" + "\n".join(entries)


def numpydoc(returns: str, *, raises: tuple[str, ...] = (), reach: bool = True) -> Callable[[F], F]:
    """Complete the decorated method's docstring (its summary) to numpydoc.

    Parameters
    ----------
    returns : str
        The Returns section's entries (``name : type, shape\\n    meaning [unit]``).
    raises : tuple of str
        More Raises entries.
    reach : bool
        Whether the method evaluates poses a limb may not reach.

    Returns
    -------
    decorator
        Sets ``__doc__``: the summary, then Parameters (from the signature and
        :data:`GLOSSARY`), Returns and Raises (ValueError always;
        UnreachablePoseError if ``reach``; SingularConfigurationError if the
        method takes ``singularity_tol``; JointLimitError if it takes ``limits``)."""

    def decorate(func: F) -> F:
        names = [p for p in inspect.signature(func).parameters if p != "self"]
        params = [f"{n} : {GLOSSARY[n]}" for n in names]
        errs = [_RAISES_INPUT] + ([_RAISES_REACH] if reach else [])
        errs += [_RAISES_SINGULAR] if "singularity_tol" in names else []
        errs += [_RAISES_LIMIT] if "limits" in names else []
        errs += list(raises)
        summary = inspect.cleandoc(func.__doc__ or "")
        func.__doc__ = "\n\n".join([summary, _section("Parameters", params),
                                     _section("Returns", [textwrap.dedent(returns).strip()]), _section("Raises", errs)])
        return func

    return decorate


def array_returns(name: str, shape: str, meaning: str) -> str:
    """The Returns entry of a method returning one array (or ``Masked`` of it).

    Parameters
    ----------
    name, shape, meaning : str
        ``q``, ``(..., f)``, what it holds and its unit.

    Returns
    -------
    str
        The entry, with the ``errors='mask'`` variant.
    """
    return (f"{name} : ndarray, shape {shape}\n    {meaning}\n\n"
            "With ``errors='mask'``: ``Masked(value, valid)``, ``valid`` of shape (...).")
