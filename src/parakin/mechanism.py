"""Any described mechanism: kinematics, velocity and acceleration (paper Sections II-III).

``Mechanism("prs3")`` (the paper's Sprint Z3; :mod:`parakin.prs3` is the same
with its references), ``Mechanism("rps3")``, ``Mechanism("tricept")`` or
``Mechanism("my_robot.toml")`` evaluates the evaluators ``derive/`` generated
from the mechanism's description (for a description file they are generated
once into the cache, which needs SymPy: ``pip install parakin[derive]``).

Every method works on batches: inputs carry any leading batch shape ``(...)``
and broadcast against each other; outputs have that batch shape in front.
SI units: m, rad, s.  Twists ``(v; w)`` and accelerators
``A = (v_dot - w x v; w_dot)`` are the platform's, referred to O' on base
axes.  ``J`` rows: the f actuation wrenches, then the constraint wrenches,
each normalized by its product with its twist (Eq. 6); ``H`` is layer first.

How it is put together (one job per module): :mod:`parakin.evaluator_table`
says which generated evaluator each method calls and what it returns;
:mod:`parakin.inputs` checks the arguments; :mod:`parakin._evaluators` runs the
evaluator on a backend; :mod:`parakin.validity` decides from its diagnostic
outputs which samples are valid (unreachable, singular, overflow);
:mod:`parakin.accuracy` checks the accuracy contract; :mod:`parakin.results`
holds the result types; :mod:`parakin.forward_kinematics`,
:mod:`parakin.conditioning` and :mod:`parakin.generic_manipulator` do what
is not one generated evaluator.

Accuracy
--------
Every output returned by an evaluator that divides by a transmission or
inverts J satisfies ``|y - y*| <= 1e-6 |y*| + 1e-12`` (2-norm of each output
vector of a sample, SI units; y* exact for the given inputs); a sample that
cannot be computed that well in double precision raises
:class:`~parakin.SingularConfigurationError` (is NaN with ``errors='mask'``).
Near singularities and for cancelling rates this is decided by an a-posteriori
error estimate (:func:`parakin.accuracy.check_accuracy`).
"""

from __future__ import annotations

import math
import tomllib
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from . import _evaluators as ev
from . import forward_kinematics as _fk
from .accuracy import ACCURACY_ATOL, ACCURACY_RTOL, check_accuracy
from .conditioning import conditioning as _conditioning
from .description_cache import generated_for
from .docstrings import numpydoc
from .evaluator_table import resolve
from .generic_manipulator import manipulator as _manipulator
from .inputs import flat_batch
from .mechanisms import BUILTIN, load
from .mechanisms.spec import MechanismSpec, parse_description
from .parallel import ParallelManipulator
from .parameters import Parameters, check_parameters, parameter_tuple
from .results import ForwardMotion, Masked, Motion, ordinary_acceleration
from .validity import DEFAULT_SINGULARITY_TOL, check_options, result, validity

__all__ = ["Mechanism", "Masked", "Motion", "ForwardMotion", "Parameters", "DEFAULT_SINGULARITY_TOL",
           "ACCURACY_RTOL", "ACCURACY_ATOL", "get"]

_TOL = DEFAULT_SINGULARITY_TOL
Result = Any  # the documented value, or Masked(value, valid) with errors='mask'
_ARRAY = "{} : ndarray, shape {}\n    {}\n\n    With ``errors='mask'``: ``Masked(value, valid)``, ``valid`` of shape (...)."


def _returns(name: str, shape: str, meaning: str) -> str:
    return _ARRAY.format(name, shape, meaning)


class Mechanism:
    """A parallel manipulator from its description, with generated evaluators.

    Parameters
    ----------
    name_or_path : str or path
        A built-in mechanism (``'prs3'`` / ``'sprint-z3'``, ``'rps3'``,
        ``'tricept'``), a description file (``.toml``), or a folder written
        by ``python -m parakin.derive --description FILE --out DIR`` (``DIR/<name>``).

    Raises
    ------
    DescriptionError
        An unknown name, or a description that is invalid or contradicts itself.
    GeneratedArtifactError
        Generated evaluators missing, corrupt or incomplete, or SymPy missing
        to derive a description file's.
    """

    parameters_class: type[Parameters] = Parameters
    """What :meth:`geometry` returns (a named mechanism's own subclass, e.g. :class:`parakin.prs3.Geometry`)."""
    parameters_kind = "parakin.mechanism.Parameters (Mechanism.geometry(...))"
    references: tuple[str, ...] = ()
    """Where the mechanism and its numbers come from."""

    def __init__(self, name_or_path: str | Path) -> None:
        key = str(name_or_path)
        folder = Path(key)
        if folder.is_dir() and (folder / "MANIFEST.json").exists():
            self.key = str(folder.resolve())
            m = ev.manifest(self.key)
            self.spec: MechanismSpec = parse_description(tomllib.loads(m["description"]), key, m["description"])
        else:
            self.spec = load(name_or_path)
            # a built-in only when it is the packaged text itself: a user's own "rps3.toml"
            # (same file name, other content) must get evaluators derived from its own text
            builtin = self.spec.name in BUILTIN and self.spec.text == load(self.spec.name).text
            self.key = self.spec.name if builtin else generated_for(self.spec)
        self.name = self.spec.name
        if self.key != self.name:  # a description file or folder (the built-ins are checked by derive/)
            resolve("motion", self.key)  # complete (GeneratedArtifactError otherwise)
            self._check_consistency()

    def _check_consistency(self) -> None:
        """A description's closed forms must agree with its screws (cached derivations too, which
        were checked when derived, but by another parakin version perhaps)."""
        from .mechanisms.consistency import check

        geo = self.default_geometry.as_tuple()
        check(self.spec, lambda fn, g: ev.evaluate(fn, {"g": np.ascontiguousarray(g, dtype=float)}, geo, len(g),
                                                   "numpy", self.key))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}: {self.spec.title})"

    # -- description ---------------------------------------------------------------
    @property
    def coordinates(self) -> tuple[str, ...]:
        """Names of the generalized coordinates g."""
        return self.spec.coordinate_names

    @property
    def parameters(self) -> tuple[str, ...]:
        """Names of the geometry parameters."""
        return self.spec.parameter_names

    @property
    def f(self) -> int:
        """Number of actuated joints (= number of generalized coordinates)."""
        return self.spec.f

    @property
    def N(self) -> int:
        """Rows of J: f + sum(6 - n_i)."""
        return self.spec.N

    @property
    def limb_names(self) -> tuple[str, ...]:
        """The limbs' names, from the base."""
        return tuple(lb.name for lb in self.spec.limbs)

    def geometry(self, **values: float) -> Parameters:
        """Checked parameter values, the description's defaults for the missing ones.

        Parameters
        ----------
        **values : float
            Parameter values by name [m or rad] (see :attr:`parameters`).

        Returns
        -------
        Parameters
            Of :attr:`parameters_class`; the ``geometry`` argument of every method.

        Raises
        ------
        ValueError
            An unknown name, a value that is not a positive finite number, or
            one of the description's ``[[conditions]]`` violated.
        """
        return self.parameters_class._checked(self.parameters, check_parameters(self.spec, values, self.name))

    @cached_property
    def default_geometry(self) -> Parameters:
        """The description's default parameter values."""
        return self.geometry()

    def _geometry(self, func: str, geometry: Any) -> tuple[float, ...]:
        return parameter_tuple(self.spec, func, geometry, self.default_geometry, self.parameters_kind)

    # -- evaluation ----------------------------------------------------------------------
    def _evaluate(self, method: str, named: dict, geometry: Any, backend: str, errors: str,
                  singularity_tol: float = 0.0, func: str | None = None) -> Result:
        """One generated evaluator through the whole policy: check the arguments, evaluate,
        decide validity from its diagnostic outputs (and accuracy), mask or raise, reshape."""
        func = func or method
        check_options(func, backend, errors, singularity_tol)
        r = resolve(method, self.key)
        geo = self._geometry(func, geometry)
        batch, flat = flat_batch(func, {k: (named[k], n) for k, n in r.inputs})
        out = ev.evaluate(r.entry.evaluator, flat, geo, math.prod(batch), backend, self.key)
        valid = validity(self, func, out, flat, batch, geo, singularity_tol, r.guards, errors)
        if r.accuracy:  # everything that divides by a transmission or inverts J
            valid = check_accuracy(self, func, r.entry.evaluator, out, flat, batch, geo, backend, valid, errors)
        values = []
        for o in r.entry.outputs:
            arr = out[o]
            if errors == "mask" and not valid.all():
                arr = arr.copy()
                arr[~valid] = np.nan
            values.append(arr.reshape(batch + arr.shape[1:]))
        return result(r.entry.combine(*values) if r.entry.combine else values[0], valid.reshape(batch), errors)

    # -- public API: one generated evaluator each ----------------------------------------
    @numpydoc(_returns("q", "(..., f)", "Actuated joint displacements [m for sliders, rad for revolutes]."))
    def inverse_kinematics(self, g: ArrayLike, *, geometry: Any = None, backend: str = "numpy",
                           errors: str = "raise", singularity_tol: float = _TOL) -> Result:
        """Actuated joint displacements from the closed-form inverse kinematics (3-PRS: Eq. 27)."""
        return self._evaluate("inverse_kinematics", {"g": g}, geometry, backend, errors, singularity_tol)

    @numpydoc("r : ndarray, shape (..., 3)\n    Position of O' [m].\nR : ndarray, shape (..., 3, 3)\n    Orientation "
              "of the platform (base axes).\n\nWith ``errors='mask'``: ``Masked((r, R), valid)``.", reach=False)
    def pose(self, g: ArrayLike, *, geometry: Any = None, backend: str = "numpy", errors: str = "raise") -> Result:
        """Platform pose (3-PRS: Eqs. 21, 24-26)."""
        return self._evaluate("pose", {"g": g}, geometry, backend, errors)

    @numpydoc("constrained : ndarray, shape (..., n_c)\n    The constrained coordinates, e.g. (phi, x, y) of the "
              "3-PRS; n_c = 0 for none.", reach=False)
    def constrained_coordinates(self, g: ArrayLike, *, geometry: Any = None, backend: str = "numpy") -> np.ndarray:
        """Values of the constrained coordinates (solved from the limbs' constraints; 3-PRS: Eqs. 24-26)."""
        if not self.spec.pose.constrained:
            return np.zeros(np.shape(g)[:-1] + (0,))
        return self._evaluate("constrained_coordinates", {"g": g}, geometry, backend, "raise")

    @numpydoc("J_v, J_w : ndarray, shape (..., 3, n_g)\n    ``v = J_v g_dot``, ``w = J_w g_dot``.\nH_v, H_w : "
              "ndarray, shape (..., 3, n_g, n_g)\n    ``H[..., i, j, k] = d J[..., i, k] / d g_j``, so that\n    "
              "``v_dot = J_v g_ddot + g_dot^T H_v g_dot`` (H_w is not symmetric).\n\nReturned as the tuple "
              "``(J_v, H_v, J_w, H_w)``; with ``errors='mask'``: ``Masked(tuple, valid)``.", reach=False)
    def coordinate_maps(self, g: ArrayLike, *, geometry: Any = None, backend: str = "numpy",
                        errors: str = "raise") -> Result:
        """Maps of coordinate rates to the platform's twist and acceleration (3-PRS: Eqs. 36-40)."""
        return self._evaluate("coordinate_maps", {"g": g}, geometry, backend, errors)

    @numpydoc(_returns("J", "(..., N, 6)", "J = [J_a; J_c], moment columns [m] (J_a) and force columns [1/m] (J_c)\n"
                       "    per unit; ``J $_t = (q_a_dot; 0)``."))
    def jacobian(self, g: ArrayLike, *, geometry: Any = None, backend: str = "numpy", errors: str = "raise",
                 singularity_tol: float = _TOL) -> Result:
        """Generalized Jacobian J = [J_a; J_c] (Eq. 6; 3-PRS: Eq. 29): actuation then constraint wrenches."""
        return self._evaluate("jacobian", {"g": g}, geometry, backend, errors, singularity_tol)

    @numpydoc(_returns("J_q", "(..., f, n_g)", "``dq/dg = J_a [J_v; J_w]``."))
    def actuator_jacobian(self, g: ArrayLike, *, geometry: Any = None, backend: str = "numpy",
                          errors: str = "raise", singularity_tol: float = _TOL) -> Result:
        """Actuator Jacobian ``dq/dg = J_a [J_v; J_w]`` (Eq. 6 with Eqs. 36, 39)."""
        return self._evaluate("actuator_jacobian", {"g": g}, geometry, backend, errors, singularity_tol)

    @numpydoc(_returns("H", "(..., N, N, N)", "Layer first: ``J A = q_ddot + q_dot^T H[K] q_dot`` row K by row."))
    def hessian(self, g: ArrayLike, *, geometry: Any = None, backend: str = "numpy", errors: str = "raise",
                singularity_tol: float = _TOL) -> Result:
        """Manipulator Hessian H = [H_a; H_c] (Eq. 17, Fig. 2; 3-PRS: Eqs. 32-33)."""
        return self._evaluate("hessian", {"g": g}, geometry, backend, errors, singularity_tol)

    @numpydoc(_returns("twist", "(..., 6)", "``(v; w)`` of the platform at O' [m/s; rad/s]."), reach=False)
    def twist(self, g: ArrayLike, g_dot: ArrayLike, *, geometry: Any = None, backend: str = "numpy",
              errors: str = "raise") -> Result:
        """Platform twist from coordinate rates, ``v = J_v g_dot``, ``w = J_w g_dot`` (3-PRS: Eqs. 36, 39)."""
        return self._evaluate("twist", {"g": g, "g_dot": g_dot}, geometry, backend, errors)

    @numpydoc(_returns("accelerator", "(..., 6)", "``A = (v_dot - w x v; w_dot)`` at O' [m/s^2; rad/s^2]."),
              reach=False)
    def accelerator(self, g: ArrayLike, g_dot: ArrayLike, g_ddot: ArrayLike, *, geometry: Any = None,
                    backend: str = "numpy", errors: str = "raise") -> Result:
        """Platform accelerator from coordinate rates and accelerations (Eq. 13; 3-PRS: Eqs. 37, 40)."""
        return self._evaluate("accelerator", {"g": g, "g_dot": g_dot, "g_ddot": g_ddot}, geometry, backend, errors)

    @numpydoc(_returns("q_a_dot", "(..., f)", "Actuator rates ``J_a $_t`` [m/s or rad/s]."))
    def inverse_velocity(self, g: ArrayLike, g_dot: ArrayLike, *, geometry: Any = None, backend: str = "numpy",
                         errors: str = "raise", singularity_tol: float = _TOL) -> Result:
        """Actuator rates ``q_a_dot = J_a $_t`` (Eq. 6)."""
        return self._evaluate("inverse_velocity", {"g": g, "g_dot": g_dot}, geometry, backend, errors,
                              singularity_tol)

    @numpydoc(_returns("q_a_ddot", "(..., f)", "Actuator accelerations [m/s^2 or rad/s^2]."))
    def inverse_acceleration(self, g: ArrayLike, g_dot: ArrayLike, g_ddot: ArrayLike, *, geometry: Any = None,
                             backend: str = "numpy", errors: str = "raise", singularity_tol: float = _TOL) -> Result:
        """Actuator accelerations ``q_a_ddot = J_a A - $_t^T J_a^T H_a J_a $_t`` (Eq. 18).

        Evaluated as ``(w_i . A - sum_{j<k} th_j th_k w_i . [$_j, $_k]) / (w_i . $_i)``
        with the limb joint rates ``th = J_i^-1 $_t`` (the same sum: ``J $_t = q_dot``
        and ``J_i^LP q_dot = th``), at each limb's reference point."""
        return self._evaluate("inverse_acceleration", {"g": g, "g_dot": g_dot, "g_ddot": g_ddot}, geometry,
                              backend, errors, singularity_tol)

    @numpydoc(_returns("twist", "(..., 6)", "``(v; w)`` of the platform at O' [m/s; rad/s]."))
    def forward_velocity(self, g: ArrayLike, q_a_dot: ArrayLike, *, geometry: Any = None, backend: str = "numpy",
                         errors: str = "raise", singularity_tol: float = _TOL) -> Result:
        """Platform twist from actuator rates, ``$_t = J^+ (q_a_dot; 0)`` (Eq. 7)."""
        return self._evaluate("forward_velocity", {"g": g, "q_a_dot": q_a_dot}, geometry, backend, errors,
                              singularity_tol)

    @numpydoc(_returns("accelerator", "(..., 6)", "``A = (v_dot - w x v; w_dot)`` at O' [m/s^2; rad/s^2]."))
    def forward_accelerator(self, g: ArrayLike, q_a_dot: ArrayLike, q_a_ddot: ArrayLike, *, geometry: Any = None,
                            backend: str = "numpy", errors: str = "raise", singularity_tol: float = _TOL) -> Result:
        """Platform accelerator from actuator rates and accelerations, ``A = J^+ (q_ddot + q_dot^T H q_dot)``
        (Eq. 19); :meth:`forward_acceleration` is the ordinary acceleration."""
        return self._evaluate("forward_accelerator", {"g": g, "q_a_dot": q_a_dot, "q_a_ddot": q_a_ddot}, geometry,
                              backend, errors, singularity_tol)

    @numpydoc(_returns("acceleration", "(..., 6)", "``(v_dot; w_dot)`` of the platform at O' [m/s^2; rad/s^2]."))
    def forward_acceleration(self, g: ArrayLike, q_a_dot: ArrayLike, q_a_ddot: ArrayLike, *, geometry: Any = None,
                             backend: str = "numpy", errors: str = "raise", singularity_tol: float = _TOL) -> Result:
        """Ordinary platform acceleration from actuator rates and accelerations: the accelerator A
        of Eq. 19 (:meth:`forward_accelerator`) plus ``w x v`` (Eq. 13), ``v_dot = A_v + w x v``.

        Changed: ``forward_acceleration`` used to return the accelerator; that is now
        :meth:`forward_accelerator`, and this name returns what it says."""
        kw = dict(geometry=geometry, backend=backend, errors=errors, singularity_tol=singularity_tol,
                  func="forward_acceleration")
        twist = self._evaluate("forward_velocity", {"g": g, "q_a_dot": q_a_dot}, **kw)
        A = self._evaluate("forward_accelerator", {"g": g, "q_a_dot": q_a_dot, "q_a_ddot": q_a_ddot}, **kw)
        if errors == "raise":
            return ordinary_acceleration(twist, A)
        valid = twist.valid & A.valid
        return Masked(np.where(valid[..., None], ordinary_acceleration(twist.value, A.value), np.nan), valid)

    @numpydoc(_returns("theta_dot", "(..., L, 6)", "Per limb (L limbs): joint components from the base, then the\n"
                       "    restriction intensities (zero) [m/s or rad/s]."))
    def limb_joint_rates(self, g: ArrayLike, q_a_dot: ArrayLike, *, geometry: Any = None, backend: str = "numpy",
                         errors: str = "raise", singularity_tol: float = _TOL) -> Result:
        """Joint rates of every limb, ``theta_dot_i = J_i^LP q_dot`` (Eq. 8)."""
        return self._evaluate("limb_joint_rates", {"g": g, "q_a_dot": q_a_dot}, geometry, backend, errors,
                              singularity_tol)

    @numpydoc(_returns("theta_ddot", "(..., L, 6)", "Per limb, as :meth:`limb_joint_rates` [m/s^2 or rad/s^2]."))
    def limb_joint_accelerations(self, g: ArrayLike, q_a_dot: ArrayLike, q_a_ddot: ArrayLike, *,
                                 geometry: Any = None, backend: str = "numpy", errors: str = "raise",
                                 singularity_tol: float = _TOL) -> Result:
        """Joint accelerations of every limb (Eq. 20)."""
        return self._evaluate("limb_joint_accelerations", {"g": g, "q_a_dot": q_a_dot, "q_a_ddot": q_a_ddot},
                              geometry, backend, errors, singularity_tol)

    @numpydoc("motion : Motion\n    ``q``, ``q_a_dot``, ``q_a_ddot`` (..., f); ``twist`` and the ordinary "
              "``acceleration``\n    (v_dot; w_dot) (..., 6).  With ``errors='mask'``: ``Masked(Motion, valid)``.")
    def motion(self, g: ArrayLike, g_dot: ArrayLike, g_ddot: ArrayLike, *, geometry: Any = None,
               backend: str = "numpy", errors: str = "raise", singularity_tol: float = _TOL) -> Result:
        """Everything along a path in one evaluation (Eqs. 6, 18, 36-40)."""
        return self._evaluate("motion", {"g": g, "g_dot": g_dot, "g_ddot": g_ddot}, geometry, backend, errors,
                              singularity_tol)

    # -- public API: more than one evaluator -----------------------------------------------
    @numpydoc(_returns("cond", "(...)", "``cond_2(D_r J D_c)`` >= 1, ``inf`` at a singularity (dimensionless)."))
    def conditioning(self, g: ArrayLike, *, geometry: Any = None, length: float | None = None,
                     backend: str = "numpy", errors: str = "raise") -> Result:
        """Condition number of the unit-scaled generalized Jacobian (see :mod:`parakin.conditioning`).

        ``D_c`` divides the moment columns by the characteristic length L;
        ``D_r`` keeps the actuation rows (times L for a revolute actuator) and
        scales the constraint rows to unit length: large near actuation (limb)
        singularities, where actuation rows grow, and near constraint
        singularities, where the rows become dependent."""
        return _conditioning(self, g, geometry=geometry, length=length, backend=backend, errors=errors)

    @numpydoc(_returns("g", "(..., n_g)", "The pose in the description's canonical chart [m or rad]."),
              raises=("ValueError\n    Also where a sample does not converge (no pose reaches q near g0).",))
    def forward_kinematics(self, q: ArrayLike, *, g0: ArrayLike | None = None, geometry: Any = None,
                           tol: float = 1e-12, max_iterations: int = 40, errors: str = "raise") -> Result:
        """Forward position kinematics: the pose g with ``inverse_kinematics(g) = q``.

        Newton's method on ``q(g) - q = 0`` with ``dq/dg = J_a [J_v; J_w]``
        (minimum-norm steps, so a coordinate the actuators do not determine,
        like psi of the 3-PRS at theta = 0, stays where it is) and a
        backtracking line search.  Assembly mode: the inverse kinematics fixes
        each limb's branch, and Newton from ``g0`` converges to the pose
        connected to ``g0``.  Several g may describe one pose (3-PRS, 3-RPS:
        (psi, theta) and (psi + pi, -theta)); the result is in the description's
        canonical chart (``pose.canonical``: theta >= 0, psi in (-pi, pi]),
        each change checked to leave the pose as it was."""
        return _fk.forward_kinematics(self, q, g0=g0, geometry=geometry, tol=tol, max_iterations=max_iterations,
                                      errors=errors)

    @numpydoc("motion : ForwardMotion\n    ``g`` (..., n_g); ``twist``, ``accelerator`` and the ordinary "
              "``acceleration``\n    (..., 6) of the platform at O'.  With ``errors='mask'``: "
              "``Masked(ForwardMotion, valid)``,\n    invalid where Newton did not converge or the pose is singular.")
    def forward_motion(self, q: ArrayLike, q_a_dot: ArrayLike, q_a_ddot: ArrayLike, *, g0: ArrayLike | None = None,
                       geometry: Any = None, backend: str = "numpy", errors: str = "raise",
                       singularity_tol: float = _TOL, tol: float = 1e-12) -> Result:
        """Platform pose and motion from the actuators alone: :meth:`forward_kinematics`, then the
        twist ``J^+ (q_a_dot; 0)`` (Eq. 7) and the accelerator (Eq. 19) at that pose.

        Also raises SingularConfigurationError where q determines the pose too
        loosely for the accuracy contract: Newton's next step (rounding-level
        residual times cond(J_q)) would move g, twist or accelerator by more
        than 1e-6 relative."""
        return _fk.forward_motion(self, q, q_a_dot, q_a_ddot, g0=g0, geometry=geometry, backend=backend,
                                  errors=errors, singularity_tol=singularity_tol, tol=tol)

    @numpydoc("manipulator : ParallelManipulator\n    With batch shape (...): its J, H, J_pinv, limb_J_LP, ...")
    def manipulator(self, g: ArrayLike, *, geometry: Any = None) -> ParallelManipulator:
        """The mechanism at poses g in the generic engine (:class:`parakin.parallel.ParallelManipulator`),
        from the description's screws evaluated in NumPy: the independent cross-check of the generated J, H."""
        return _manipulator(self, g, geometry=geometry)


_CACHE: dict[str, Mechanism] = {}


def get(name_or_path: str | Path) -> Mechanism:
    """A cached :class:`Mechanism` (loaded once per process).

    Parameters
    ----------
    name_or_path : str or path
        As for :class:`Mechanism`.

    Returns
    -------
    Mechanism
    """
    key = str(name_or_path)
    if key not in _CACHE:
        _CACHE[key] = Mechanism(name_or_path)
    return _CACHE[key]
