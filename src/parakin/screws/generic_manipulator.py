"""A described mechanism in the generic engine: its screws as :class:`~parakin.screws.parallel.Limb` objects.

:func:`manipulator` evaluates the description's joint screws and reciprocal
wrench bases in NumPy (:class:`parakin.mechanisms.model.MechanismModel`) and
assembles them into a :class:`~parakin.screws.parallel.ParallelManipulator`, whose
numeric J, H and J_i^LP are the independent cross-check of the generated ones.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from parakin.formulas import screw_formulas as sf
from parakin.formulas.backend import NUMPY
from parakin.inputs import flat_batch
from parakin.mechanisms.model import MechanismModel
from parakin.screws.parallel import Limb, ParallelManipulator

if TYPE_CHECKING:  # pragma: no cover
    from parakin.core.protocol import MechanismLike

__all__ = ["manipulator"]


def manipulator(mech: MechanismLike, g: ArrayLike, *, geometry: Any = None) -> ParallelManipulator:
    """The mechanism at poses ``g`` as a :class:`~parakin.screws.parallel.ParallelManipulator`.

    Parameters
    ----------
    mech : MechanismLike
        The mechanism (its description's screws are evaluated in NumPy).
    g : array_like, shape (..., n_g)
        Poses (checked reachable first).
    geometry : None, Parameters, dict or object, optional
        The parameters (default: the description's).

    Returns
    -------
    ParallelManipulator
        With batch shape (...).
    """
    geo = mech.geometry_values("manipulator", geometry)
    # reachability first (not the joint limits: this engine is the generated code's cross-check everywhere)
    mech.inverse_kinematics(g, geometry=dict(zip(mech.parameters, geo, strict=True)), limits=False)
    batch, flat = flat_batch("manipulator", {"g": (g, len(mech.coordinates))})
    values = dict(zip(mech.parameters, geo, strict=True))
    values.update({c: flat["g"][:, k] for k, c in enumerate(mech.coordinates)})
    if mech.spec.pose.constrained:
        cc = mech.constrained_coordinates(flat["g"], geometry=dict(zip(mech.parameters, geo, strict=True)))
        values.update({c: cc[:, k] for k, c in enumerate(mech.spec.pose.constrained)})
    model = MechanismModel(mech.spec, NUMPY, values)
    limbs = []
    for lm in model.limbs:
        back = sf.scale(-1, lm.ref_offset)

        def stack(screws, move):
            return np.stack([NUMPY.join(move(t, back)) for t in screws], axis=-2).reshape(batch + (len(screws), 6))

        basis = stack(lm.adj, sf.move_wrench)  # generalized_jacobian_inverse normalizes the rows
        wa = basis[..., lm.actuated, :] if lm.actuated is not None else None
        limbs.append(Limb(
            twists=stack(lm.twists, sf.move_twist),
            constraint_wrenches=basis[..., lm.n:, :],
            restriction_twists=stack(lm.restriction, sf.move_twist) if lm.restriction else np.zeros(batch + (0, 6)),
            actuated=lm.actuated, actuation_wrench=wa,
            wrench_basis=basis,
            name=lm.spec.name,
        ))
    return ParallelManipulator(limbs)
