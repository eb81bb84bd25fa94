"""K from the generated ``stiffness`` evaluator (derive/stiffness.py): one kernel call for a batch.

The generated evaluator is the model of :mod:`parakin.stiffness.model` (the same beams,
drives and bearings; passive joints projected out), derived for the description's own
compliance structure: its beams with their section kind (round, or oriented by the
description's axis expression) and its declared bearings.  The values (drive compliances,
1/(EA), 1/(GJ), 1/(EI), bearing compliances) are its run-time input ``compliance``, one
vector for the batch (:func:`compliance_vector`, in the order of
:func:`parakin.mechanisms.compliance.compliance_layout`).

When the generated code does not apply, the NumPy model computes K: a description without
the evaluator (a limb without beams or bearings), overrides that change the structure (a
bearing on another joint, a section that changes between round and oriented or gets
another axis: :func:`structure_matches`), and the load term (``wrench=``).

Validity: the kernel screens reach, the joint limits, the limbs' transmission and the pivot
ratio of J at the default singularity tolerance (:data:`parakin.core.validity.DEFAULT_SINGULARITY_TOL`:
K = J^T blockdiag(A_i^-1) J loses rank exactly where J does) and non-finite outputs (a
zero-length beam, a section axis along its beam, a limb rigid along a wrench it transmits
divide by zero).  Every sample it does not accept is decided by the NumPy model, whose
errors, masks and messages are the reference: with ``errors='raise'`` the whole batch (so
that the error names the sample of the batch), with ``'mask'`` those samples only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from parakin.core.validity import DEFAULT_SINGULARITY_TOL, check_options
from parakin.inputs import flat_batch
from parakin.mechanisms.compliance import compliance_layout, round_section
from parakin.results import Masked
from parakin.runtime import evaluators as ev
from parakin.runtime.memo import on_clear
from parakin.stiffness.compliance import LimbValues, compliance_values

if TYPE_CHECKING:  # pragma: no cover
    from parakin.core.protocol import MechanismLike

__all__ = ["available", "compliance_vector", "layout_value", "structure_matches", "generated_inputs", "bound_inputs", "stiffness_generated",
           "masked"]


def available(mech: MechanismLike) -> bool:
    """Whether the mechanism's generated folder has the ``stiffness`` evaluator."""
    return "stiffness" in ev.manifest(mech.key)["signatures"]


def structure_matches(spec, values: tuple[LimbValues, ...]) -> bool:
    """Whether the values (overrides applied) have the description's structure: the same section
    kinds (round or oriented, the same axis expression) and bearings on the same joints."""
    for lb, lv in zip(spec.limbs, values, strict=True):
        lc = lb.compliance
        beams = lc.beams if lc is not None else ()
        for declared, beam in zip(beams, lv.beams, strict=True):
            if round_section(declared.kind) != round_section(beam.spec.kind):
                return False
            if not round_section(declared.kind) and declared.axis.text != beam.spec.axis.text:
                return False
        if tuple(b.joint for b in (lc.bearings if lc is not None else ())) != tuple(b.spec.joint for b in lv.bearings):
            return False
    return True


def layout_value(lv: LimbValues, what: str, k: int, q: str) -> float:
    """One entry of :func:`parakin.mechanisms.compliance.compliance_layout` from a limb's values:
    the drive's compliance, a beam's 1/(EA), 1/(GJ), 1/(EI) (round: Iy = Iz), 1/(EIy), 1/(EIz)
    [1/N, 1/(N m^2)], a bearing's c_t, c_r."""
    if what == "actuator":
        return lv.actuator_compliance
    if what == "bearing":
        return lv.bearings[k].translation if q == "c_t" else lv.bearings[k].rotation
    b = lv.beams[k]
    return {"1/(EA)": 1 / (b.E * b.A), "1/(GJ)": 1 / (b.G * b.J), "1/(EI)": 1 / (b.E * b.Iy),
            "1/(EIy)": 1 / (b.E * b.Iy), "1/(EIz)": 1 / (b.E * b.Iz)}[q]


def compliance_vector(spec, values: tuple[LimbValues, ...]) -> np.ndarray:
    """The evaluator's ``compliance`` input (k,) from the limbs' values, in the layout's order."""
    return np.asarray([layout_value(values[i], what, k, q) for what, i, k, q in compliance_layout(spec.limbs)],
                      dtype=float)


def generated_inputs(mech: MechanismLike, func: str, geometry: Any, compliance: Any) -> np.ndarray | None:
    """The ``compliance`` vector for the generated evaluator, or None where the NumPy model must
    compute K (no evaluator, or overrides that change the structure).  Raises the values' errors.

    The description's own values (``compliance=None``) are kept per mechanism and geometry
    (:data:`_DESCRIBED`): evaluating the expressions and sections is most of a one-pose call."""
    values = mech.geometry_values(func, geometry)
    key = (mech.key, values) if compliance is None else None
    if key is not None and key in _DESCRIBED:
        return _DESCRIBED[key]
    geo = dict(zip(mech.parameters, values, strict=True))
    limbs = compliance_values(mech.spec, geo, compliance, where=func)
    vec = compliance_vector(mech.spec, limbs) if available(mech) and structure_matches(mech.spec, limbs) else None
    if key is not None:
        if len(_DESCRIBED) >= _DESCRIBED_MAX:
            _DESCRIBED.clear()
        if vec is not None:
            vec.flags.writeable = False
        _DESCRIBED[key] = vec
    return vec


_DESCRIBED: dict = {}  # (mechanism key, geometry values) -> the description's compliance vector (or None)
_DESCRIBED_MAX = 256  # geometries kept (a design loop's few; cleared beyond)
on_clear(_DESCRIBED.clear)  # (parakin.runtime.memo.clear_caches: swapped generated files)


def bound_inputs(mech: MechanismLike, geometry: Any, compliance: Any):
    """``geometry dict -> {"compliance": vector}`` for ``mech.bind('stiffness', compliance=...)``.

    Raises
    ------
    ValueError
        Overrides that change the description's compliance structure (no generated evaluator for them).
    """
    vec = generated_inputs(mech, "stiffness", geometry, compliance)
    if vec is None:
        raise ValueError("bind: stiffness: these compliance overrides change the description's structure (a "
                         "bearing on another joint, a section's kind or axis), which the generated evaluator "
                         "does not have; call stiffness() (the NumPy model) instead")
    return lambda geo: {"compliance": vec}


def stiffness_generated(mech: MechanismLike, func: str, g: Any, geometry: Any, compliance: Any, backend: str,
                        errors: str, limits: Any, model) -> tuple | None:
    """K by the generated evaluator, the samples it does not accept by ``model``.

    Parameters
    ----------
    mech, func, g, geometry, compliance, backend, errors, limits
        As for :meth:`~parakin.stiffness.methods.StiffnessMethods.stiffness`.
    model : callable
        ``(g (n, n_g), errors) -> (K (n, 6, 6), valid (n,))``: the NumPy model on flat poses.

    Returns
    -------
    (batch, poses, K, valid) or None
        ``poses`` (n, n_g) flat (invalid ones as given), ``K`` (n, 6, 6) NaN where not valid;
        None: the generated evaluator does not apply (the caller uses the model).
    """
    backend = check_options(func, backend, errors, 0.0)
    vec = generated_inputs(mech, func, geometry, compliance)
    if vec is None:
        return None
    batch, flat = flat_batch(func, {"g": (g, len(mech.coordinates))})
    poses = flat["g"]
    res = mech.evaluate("stiffness", {"g": poses}, geometry, backend, "mask", DEFAULT_SINGULARITY_TOL, func=func,
                        shared=lambda geo: {"compliance": vec}, limits=limits)
    K, valid = res.value, np.asarray(res.valid, dtype=bool)
    if not valid.all():
        K, valid = np.array(K), valid.copy()  # (the evaluator's buffers: written below)
        if errors == "raise":  # the model names the first bad sample of the whole batch (or accepts it)
            K, valid = model(poses, errors)
        else:
            bad = ~valid
            K[bad], valid[bad] = model(poses[bad], errors)
    return batch, poses, K, valid


def masked(K: np.ndarray, valid: np.ndarray, batch: tuple, errors: str) -> Any:
    """K reshaped to ``batch + (6, 6)``, ``Masked`` with ``errors='mask'``."""
    K = K.reshape(batch + (6, 6))
    return Masked(K, valid.reshape(batch)) if errors == "mask" else K
