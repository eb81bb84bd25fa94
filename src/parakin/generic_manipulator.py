"""A described mechanism in the generic engine: its screws as :class:`~parakin.parallel.Limb` objects.

:func:`manipulator` evaluates the description's joint screws and reciprocal
wrench bases in NumPy (:class:`parakin.mechanisms.model.MechanismModel`) and
assembles them into a :class:`~parakin.parallel.ParallelManipulator`, whose
numeric J, H and J_i^LP are the independent cross-check of the generated ones.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from . import screw_formulas as sf
from ._backend import NUMPY
from .inputs import flat_batch
from .mechanisms.model import MechanismModel
from .parallel import Limb, ParallelManipulator

if TYPE_CHECKING:  # pragma: no cover
    from .mechanism import Mechanism

__all__ = ["manipulator"]


def manipulator(mech: Mechanism, g: ArrayLike, *, geometry: Any = None) -> ParallelManipulator:
    """The mechanism at poses ``g`` as a :class:`~parakin.parallel.ParallelManipulator`.

    Parameters
    ----------
    mech : Mechanism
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
    geo = mech._geometry("manipulator", geometry)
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
