"""The public methods of :class:`~parakin.mechanism.Mechanism` for elastostatics and vibration.

``stiffness`` (the platform's 6x6 K at O', :mod:`parakin.stiffness.model`),
``deflection`` (of O' or of a platform point under a wrench), ``natural_frequencies``
(the platform on the elastic limbs), ``stiffness_measures`` (scalars for maps and
design) and ``compliance_values`` (the run-time inputs, checked).  Twists and
wrenches are on base axes at O' unless ``axes='tool'`` (the platform's axes R,
whose z is the tool axis of the built-ins) is given.
"""

from __future__ import annotations

import textwrap
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from parakin.dynamics.inertia import inertial_parameters as _inertial_parameters
from parakin.dynamics.inertia import plausible
from parakin.inputs import flat_batch
from parakin.results import Masked
from parakin.runtime.evaluators import DEFAULT_BACKEND
from parakin.stiffness import evaluate as _ev
from parakin.stiffness import generated as _gen
from parakin.stiffness import vibration as _vib
from parakin.stiffness.compliance import compliance_values as _compliance_values
from parakin.stiffness.limb_inertia import limb_mass_matrix
from parakin.stiffness.load_term import unstable_under_load

__all__ = ["StiffnessMethods"]

_COMMON = """
    compliance : None, dict, str or Path, optional
        None: the description's ``[limbs.compliance]``; a dict or a compliance file of overrides
        (:mod:`parakin.stiffness.compliance`).
    geometry : None, Parameters or dict, optional
        The parameters (default: the description's).
    backend : {'auto', 'numpy', 'casadi', 'c'}, optional
        Which generated code evaluates K (:mod:`parakin.stiffness.generated`; the NumPy model
        where it does not apply) and checks reach and joint limits.
    errors : {'raise', 'mask'}, optional
        ``'mask'``: unreachable, out-of-limit or singular samples are NaN, ``Masked(value, valid)``.
    limits : None, False, dict or array_like, optional
        Joint limits as for every method (False: not checked)."""

_RAISES = """
    Raises
    ------
    ComplianceError
        Invalid compliance values or overrides, a zero-length beam, a section axis along its beam,
        a limb with no compliance along a wrench it transmits (a ValueError naming limb and beam).
    UnreachablePoseError, JointLimitError
        A pose out of reach or beyond a joint limit (``errors='raise'``).
    SingularConfigurationError
        K has lost rank (an actuation or constraint singularity; ``errors='raise'``)."""


def _doc(func: Callable) -> Callable:
    """Fill the shared Parameters entries and the Raises section into a method's docstring."""
    text = func.__doc__ or ""
    for key, block in (("common", _COMMON), ("raises", _RAISES)):
        text = text.replace("        {" + key + "}", textwrap.indent(textwrap.dedent(block).strip("\n"), " " * 8))
    func.__doc__ = text
    return func


def check_load(func: str, wrench: ArrayLike | None = None, point: ArrayLike | None = None) -> None:
    """A one-line ValueError unless ``wrench`` (..., 6) [N; N m] and ``point`` (..., 3) [m] are finite
    and in the plausible ranges of :data:`parakin.dynamics.inertia.PLAUSIBLE` (a 1000 t press, a
    point within 10 m of O'): beyond them the linear deflection is meaningless and its square
    overflows to NaN."""
    if wrench is not None:
        w = np.asarray(wrench, dtype=float)
        if w.shape[-1:] == (6,):
            plausible("force", w[..., :3], f"{func}: wrench force")
            plausible("moment", w[..., 3:], f"{func}: wrench moment")
    if point is not None:
        plausible("point", np.asarray(point, dtype=float), f"{func}: point")


class StiffnessMethods:
    """Elastostatics and natural frequencies (a part of :class:`~parakin.mechanism.Mechanism`)."""

    spec: Any
    parameters: tuple[str, ...]
    coordinates: tuple[str, ...]
    geometry_values: Callable[..., tuple[float, ...]]
    characteristic_length: Callable[..., float]
    pose: Callable[..., Any]

    def compliance_values(self, compliance: Any = None, *, geometry: Any = None) -> tuple:
        """The limbs' compliance values at ``geometry``, the overrides applied and checked.

        Parameters
        ----------
        compliance : None, dict, str or Path, optional
            As for :meth:`stiffness`.
        geometry : None, Parameters or dict, optional
            The parameters the description's expressions use.

        Returns
        -------
        tuple of parakin.stiffness.compliance.LimbValues
            Per limb: the actuator's compliance 1/k [m/N or rad/(N m)] and its beams (E, G [Pa], A [m^2],
            Iy, Iz, J [m^4]).
        """
        geo = self.geometry_values("compliance_values", geometry)
        return _compliance_values(self.spec, dict(zip(self.parameters, geo, strict=True)), compliance)

    @_doc
    def stiffness(self, g: ArrayLike, *, compliance: Any = None, wrench: ArrayLike | None = None,
                  geometry: Any = None, backend: str = DEFAULT_BACKEND, errors: str = "raise",
                  limits: Any = None) -> Any:
        """The platform's stiffness K at O' on base axes: (dr; dphi) [m; rad] -> (f; m about O') [N; N m].

        K = sum_i W_i (W_i^T C_i W_i)^-1 W_i^T over the limbs (:mod:`parakin.stiffness.model`):
        C_i the limb's compliance from its beams and actuator spring, W_i its actuation and
        constraint wrenches (its rows of J, Eq. 6), so a passive joint's free direction carries
        no stiffness.  Symmetric positive definite at a regular pose.  With ``wrench``, the total
        stiffness under that finite load (:mod:`parakin.stiffness.load_term`, the virtual-joint
        method with passive joints under load of Pashkevich, Klimchik & Chablat 2011): each limb's
        stiffness under its share of the load adds the derivative of its joint twists with the
        pose; symmetric for a pure force, not under a moment.

        Parameters
        ----------
        g : array_like, shape (..., n_g)
            Generalized coordinates of the poses [m or rad].
        compliance : None, dict, str or Path, optional
            None: the description's ``[limbs.compliance]``; a dict or a compliance file of overrides
            (:mod:`parakin.stiffness.compliance`).
        wrench : array_like, shape (..., 6), optional
            The external wrench ON the platform ``(f [N]; m [N m] about O')`` on base axes, held
            fixed on base axes at the moving O' (default None: the linear K; a zero wrench
            returns the linear K exactly).  A force through the tool tip d = R p: give its moment
            d x f about O'.
        geometry : None, Parameters or dict, optional
            The parameters (default: the description's).
        backend : {'auto', 'numpy', 'casadi', 'c'}, optional
            Which generated code evaluates K (:mod:`parakin.stiffness.generated`: the linear K of
            the description's compliance structure; the NumPy model for the load term and for
            overrides that change the structure) and checks reach and joint limits.
        errors : {'raise', 'mask'}, optional
            ``'mask'``: unreachable, out-of-limit or singular samples are NaN, ``Masked(value, valid)``.
        limits : None, False, dict or array_like, optional
            Joint limits as for every method (False: not checked).

        Returns
        -------
        K : ndarray, shape (..., 6, 6)
            Blocks [N/m, N/rad; N, N m/rad]: ``dw = K (dr; dphi)``.

        {raises}

        Warns
        -----
        LoadInstabilityWarning
            With ``wrench``: a total stiffness that is not positive definite (the load has cancelled the
            elastic stiffness in some direction: no stable equilibrium), naming the pose and the smallest
            eigenvalue; ``errors='mask'`` also masks those samples.
        """
        w = None
        if wrench is not None:  # g and wrench broadcast to one batch
            batch, flat = flat_batch("stiffness", {"g": (g, len(self.coordinates)), "wrench": (wrench, 6)})
            g, w = flat["g"].reshape(batch + (-1,)), flat["wrench"]
            check_load("stiffness", w)  # (after the shape and NaN checks: their messages first)
        loaded = w is not None and bool(np.any(w != 0))  # (a zero wrench: exactly the linear K)
        if not loaded:
            done = _gen.stiffness_generated(self, "stiffness", g, geometry, compliance, backend, errors, limits,
                                            self._stiffness_model("stiffness", geometry, compliance, backend, limits))
            if done is not None:
                batch, _, K, valid = done
                return _gen.masked(K, valid, batch, errors)
        batch, poses, valid, chunks = _ev.elastics(self, "stiffness", g, geometry, compliance, backend, errors, limits)
        geo = self.geometry_values("stiffness", geometry)
        K = _ev.stiffness_flat(self, "stiffness", chunks, valid, geo, errors)
        if loaded:
            K = _ev.loaded_stiffness_flat(chunks, K, valid, w)
            unstable_under_load("stiffness", K, valid, poses, _ev.scaling(self.characteristic_length(geo)), errors,
                                _ev.RANK_TOL)
        K = K.reshape(batch + (6, 6))
        return Masked(K, valid.reshape(batch)) if errors == "mask" else K

    def _stiffness_model(self, func, geometry, compliance, backend, limits):
        """The NumPy model on flat poses: ``(poses, errors) -> (K, valid)`` (the reference)."""
        def run(poses, errors):
            _, _, valid, chunks = _ev.elastics(self, func, poses, geometry, compliance, backend, errors, limits)
            return _ev.stiffness_flat(self, func, chunks, valid, self.geometry_values(func, geometry), errors), valid
        return run

    def _stiffness_and_pose(self, func, g, geometry, compliance, backend, errors, limits):
        done = _gen.stiffness_generated(self, func, g, geometry, compliance, backend, errors, limits,
                                        self._stiffness_model(func, geometry, compliance, backend, limits))
        if done is not None:
            batch, poses, K, valid = done
            if not valid.all():  # (as the model: R and the limbs' inertia at a computable pose)
                poses = poses.copy()
                poses[~valid] = self.home_pose
            R = np.asarray(self.pose(poses, geometry=geometry)[1])
            return batch, K, R, valid, poses
        batch, poses, valid, chunks = _ev.elastics(self, func, g, geometry, compliance, backend, errors, limits)
        K = _ev.stiffness_flat(self, func, chunks, valid, self.geometry_values(func, geometry), errors)
        R = np.asarray(self.pose(poses, geometry=geometry)[1])
        return batch, K, R, valid, poses

    @_doc
    def deflection(self, g: ArrayLike, wrench: ArrayLike, *, point: ArrayLike | None = None, axes: str = "base",
                   compliance: Any = None, geometry: Any = None, backend: str = DEFAULT_BACKEND, errors: str = "raise",
                   limits: Any = None) -> Any:
        """The platform's small displacement under an external wrench: K dx = w (linear elastostatics).

        Parameters
        ----------
        g : array_like, shape (..., n_g)
            Generalized coordinates of the poses [m or rad].
        wrench : array_like, shape (..., 6)
            ``(f [N]; m [N m])`` ON the platform: the force through ``point`` (O' if None), the
            moment about it; a cutting force is the negative of the force the tool exerts on the part.
        point : array_like, shape (..., 3), optional
            A platform point on the platform's axes from O' [m] (the tool tip): the force acts
            there, and its displacement is returned.
        axes : {'base', 'tool'}, optional
            The axes of ``wrench`` and of the result: the base's, or the platform's R (``'tool'``:
            along the spindle is z for the built-ins).
        {common}

        Returns
        -------
        dx : ndarray, shape (..., 6)
            ``(dr [m]; dphi [rad])``: the displacement of ``point`` (O') and the rotation.

        {raises}
        """
        func = "deflection"
        _, flat = flat_batch(func, {"wrench": (wrench, 6)} if point is None else
                             {"wrench": (wrench, 6), "point": (point, 3)})
        check_load(func, flat["wrench"], flat.get("point"))  # (after the shape and NaN checks)
        batch, K, R, valid, _ = self._stiffness_and_pose(func, g, geometry, compliance, backend, errors, limits)
        return _vib.deflection(func, batch, K, R, valid, wrench, point, axes, errors)

    @_doc
    def natural_frequencies(self, g: ArrayLike, *, inertia: Any = None, limbs: bool = False, modes: bool = False,
                            compliance: Any = None, geometry: Any = None, backend: str = DEFAULT_BACKEND,
                            errors: str = "raise", limits: Any = None) -> Any:
        """Natural frequencies of the platform as a rigid body on the elastic limbs: K x = (2 pi f)^2 M x.

        M is the platform's spatial inertia at O' on base axes from the description's inertia
        (``[platform]``): ``[[m 1, -m [c]x], [m [c]x, I_c - m [c]x^2]]`` for (dr; dphi), c = R com;
        with ``limbs=True`` plus the limbs' bodies reflected to the platform
        (:mod:`parakin.stiffness.limb_inertia`: each limb moving as the rigid chain of its
        generalized twists, exact for the platform's allowed motions).  Solved as a symmetric
        eigenproblem through M's Cholesky factor.

        Parameters
        ----------
        g : array_like, shape (..., n_g)
            Generalized coordinates of the poses [m or rad].
        inertia : None, dict, str, Path or array_like, optional
            Inertia of the bodies (:meth:`inertial_parameters`).
        limbs : bool, optional
            Add the limbs' bodies' inertia (default: the platform's alone, the limbs massless).
        modes : bool, optional
            Also return the mode shapes.
        {common}

        Returns
        -------
        frequencies : ndarray, shape (..., 6)
            [Hz], ascending.
        modes : ndarray, shape (..., 6, 6)
            With ``modes=True``: column k is mode k, ``(dr [m]; dphi [rad])`` at O' on base axes,
            normalized to unit modal mass (x^T M x = 1 [kg m^2 units]).

        {raises}
        """
        func = "natural_frequencies"
        batch, K, R, valid, poses = self._stiffness_and_pose(func, g, geometry, compliance, backend, errors, limits)
        geo = dict(zip(self.parameters, self.geometry_values(func, geometry), strict=True))
        M = _vib.platform_mass_matrix(self.spec, geo, inertia, R)
        if limbs:
            pi = _inertial_parameters(self.spec, geo, inertia)
            M = M + np.concatenate([limb_mass_matrix(self.spec, _ev.pose_values(self, poses[s:s + _ev.CHUNK], geo),
                                                     len(poses[s:s + _ev.CHUNK]), pi)
                                    for s in range(0, len(poses), _ev.CHUNK)])
        freq, shapes = _vib.frequencies(K, M, valid)
        out = (freq.reshape(batch + (6,)), shapes.reshape(batch + (6, 6))) if modes else freq.reshape(batch + (6,))
        return Masked(out, valid.reshape(batch)) if errors == "mask" else out

    @_doc
    def stiffness_measures(self, g: ArrayLike, *, point: ArrayLike | None = None, compliance: Any = None,
                           geometry: Any = None, backend: str = DEFAULT_BACKEND, errors: str = "raise",
                           limits: Any = None) -> Any:
        """Scalar stiffness measures for maps and design, at O' or a platform point (the tool tip).

        Parameters
        ----------
        g : array_like, shape (..., n_g)
            Generalized coordinates of the poses [m or rad].
        point : array_like, shape (3,), optional
            A platform point on the platform's axes from O' [m] (default O').
        {common}

        Returns
        -------
        dict of str to ndarray, shape (...)
            ``min_translational`` [N/m]: the smallest stiffness against a force at ``point``
            (no moment), 1 / the largest eigenvalue of the compliance's force block;
            ``min_rotational`` [N m/rad]: the same against a couple; ``tool_axial`` [N/m]:
            against a force along the platform's z axis (the tool axis); ``tool_lateral``
            [N/m]: the smallest against a force across it; with ``errors='mask'``
            ``Masked(dict, valid)``.

        {raises}
        """
        func = "stiffness_measures"
        batch, K, R, valid, _ = self._stiffness_and_pose(func, g, geometry, compliance, backend, errors, limits)
        out = {k: v.reshape(batch) for k, v in _vib.measures(func, K, R, valid, point).items()}
        return Masked(out, valid.reshape(batch)) if errors == "mask" else out
