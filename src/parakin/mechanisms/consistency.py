"""A description must not contradict itself: its closed forms against its screws.

A description states some quantities twice: the actuated joint's
displacement as a closed form (``actuator``, the inverse kinematics) and, via
its joints, the screw the actuator moves along; the constrained coordinates
(``[pose.solution]`` or solved by ``derive/``) and the constraint equations;
``reach`` and ``transmission`` measures and the limb geometry.  If they
disagree -- say the actuated P axis written ``-u`` while the actuator is the
leg length ``L`` -- every rate has the wrong sign, forward kinematics fails
with a misleading message and the AD verification of ``parakin simulate``
disagrees by 200%.  :func:`check` compares them numerically at a few poses
near the home pose, independently of each other:

* actuator rates: ``dq_i/dg`` by finite differences of the closed-form
  inverse kinematics (4th-order central differences, no Jacobian involved)
  against row i of ``J_a [J_v; J_w]`` (the actuated joint's rate from the
  screws: the evaluator ``actuator_jacobian``);
* constraints: every constraint equation evaluated (from the description's
  expressions) at the constrained coordinates the generated ``pose`` gives
  vanishes;
* reach: the home pose, where the actuator expression is real, is reachable
  (reach > 0: a flipped sign shows there);
* transmission (when a description gives it): it is the cosine between the
  actuation wrench and the actuated joint's twist at the limb's reference
  point, moments scaled by the characteristic length L,
  ``|w.$| / (|(f, m/L)| |(v, L w)|)`` (for the 3-PRS ``s1.s3 = s3z``).

A mismatch raises :class:`~parakin.mechanisms.spec.DescriptionError` naming
the limb, the joint and the two values.  Used by ``derive/`` after
generating the evaluators and by :class:`parakin.mechanism.Mechanism` when
it loads a description file (cached derivations included).

:func:`check_before_deriving` runs the same checks before any derivation, in a
fraction of a second: on :func:`model_evaluator`, the description evaluated
numerically pose by pose (:class:`~parakin.mechanisms.model.MechanismModel` on
NumPy floats, the platform twist from 4th-order central differences of the
pose R, r), so that a flipped axis is reported at once rather than after the
whole SymPy derivation.  It needs the constrained coordinates in closed form:
a description whose constraints ``derive/`` must solve is checked after the
derivation only.
"""

from __future__ import annotations

import numpy as np

from parakin.formulas.backend import NUMPY
from parakin.mechanisms.model import MechanismModel
from parakin.mechanisms.spec import DescriptionError, MechanismSpec

__all__ = ["check", "check_before_deriving", "model_evaluator", "module_evaluator"]

POSES = 6  # poses checked (the home pose and 5 random ones near it)
SPREAD = 0.1  # random poses within +-10% of the workspace box's width around home
# Finite differences: step h = 1e-3 (m or rad; coordinates are O(0.1-1)).  The 4th-order central
# difference has truncation error ~ h^4 |q^(5)| / 30 ~ 1e-13 for q of unit scale and rounding error
# ~ eps |q| / h ~ 1e-13; so rates agree to ~1e-12, and RTOL = 1e-7 leaves margin for stiffer
# geometries while a wrong sign or a wrong axis is off by O(1).
STEP = 1e-3
RTOL = 1e-7
CONSTRAINT_TOL = 1e-9  # constraint residuals (m or 1): exact closed forms give ~1e-16
TRANSMISSION_TOL = 1e-9  # both are cosines computed in double precision: ~1e-15 apart


def module_evaluator(module, geometry):
    """``evaluate(name, g)`` over a generated NumPy module (batch-first arrays), returning
    output name -> sample-major arrays, like :func:`parakin.runtime.evaluators.evaluate`."""
    def evaluate(name, g):
        g = np.asarray(g, dtype=float)
        sig = module.SIGNATURES[name]
        with np.errstate(all="ignore"):
            res = getattr(module, name)(g, tuple(geometry))
        return {o: np.asarray(v, dtype=float) for (o, _), v in zip(sig["outputs"], res, strict=True)}
    return evaluate


def _pose_values(spec, g, geo):
    """Coordinates (columns of ``g``), parameters and (from ``[pose.solution]``) constrained
    coordinates at a batch of poses."""
    values = dict(zip(spec.parameter_names, (np.float64(v) for v in geo), strict=True))  # 1/0 is inf, not an error
    values.update(zip(spec.coordinate_names, g.T, strict=True))
    for name, expr in spec.pose.solution:
        values[name] = expr.evaluate(values, NUMPY)
    return values


def _batch(x, n):
    """A backend value (a float, or an array over the batch) as an array of n floats."""
    return np.broadcast_to(np.asarray(x, dtype=float), (n,))


def _model(spec, g, geo, wrenches=True):
    return MechanismModel(spec, NUMPY, _pose_values(spec, g, geo), wrenches=wrenches)


def _platform_twists(spec, g, geo):
    """Twists of the platform at O' per unit rate of each coordinate, ``(n, 6, n_g)`` with rows
    ``(v; w)``: 4th-order central differences of r and R (``[w]x = dR/dg R^T``)."""
    n = len(g)

    def pose(x):
        m = _model(spec, x, geo, wrenches=False)
        R = np.array([[_batch(e, n) for e in row] for row in m.R]).transpose(2, 0, 1)
        return R, np.array([_batch(e, n) for e in m.r]).T

    R0 = pose(g)[0]
    cols = []
    for c in range(g.shape[1]):
        step = STEP * np.eye(g.shape[1])[c]
        (Ra, ra), (Rb, rb), (Rc, rc), (Rd, rd) = (pose(g + s * step) for s in (-2, -1, 1, 2))
        dR = (Ra - 8 * Rb + 8 * Rc - Rd) / (12 * STEP)
        W = dR @ R0.transpose(0, 2, 1)
        w = 0.5 * np.stack([W[:, 2, 1] - W[:, 1, 2], W[:, 0, 2] - W[:, 2, 0], W[:, 1, 0] - W[:, 0, 1]], axis=1)
        cols.append(np.concatenate([(ra - 8 * rb + 8 * rc - rd) / (12 * STEP), w], axis=1))
    return np.stack(cols, axis=2)


def _transmission(lb, L, n):
    """A limb's transmission measure as the generated ``diagnostics`` computes it (derive/mechanism.py):
    the stated one, else the Hadamard ratio of the unit-scaled J_i."""
    if lb.transmission is not None:
        return _batch(lb.transmission, n)
    if lb.det is None:  # given wrenches: the smallest cosine between a reciprocal wrench and its twist
        cos = []
        for w, t, nrm in zip(lb.adj, lb.generalized, lb.norms, strict=True):
            w, t = [_batch(x, n) for x in w], [_batch(x, n) for x in t]
            wn = np.sqrt(sum(w[K] ** 2 for K in range(3)) + sum(w[K] ** 2 for K in range(3, 6)) / L**2)
            tn = np.sqrt(sum(t[K] ** 2 for K in range(3)) + L**2 * sum(t[K] ** 2 for K in range(3, 6)))
            cos.append(np.abs(_batch(nrm, n)) / (wn * tn))
        return np.min(cos, axis=0)
    norms = 1.0
    for t in lb.generalized:
        t = [_batch(x, n) for x in t]
        norms = norms * np.sqrt(sum(t[K] ** 2 for K in range(3)) + L**2 * sum(t[K] ** 2 for K in range(3, 6)))
    return np.abs(_batch(lb.det, n)) / norms


def _actuator_jacobian(spec, g, geo, model):
    """dq/dg from the screws (n, f, n_g): the actuation wrench of each actuated limb applied to the
    platform twist referred to the limb's reference point, over its product with the joint's twist."""
    n, T = len(g), _platform_twists(spec, g, geo)
    rows = []
    for lb in (lb for lb in model.limbs if lb.actuated is not None):
        w = np.array([_batch(x, n) for x in lb.adj[lb.actuated]]).T  # (n, 6)
        ref = np.array([_batch(x, n) for x in lb.ref_offset]).T  # (n, 3)
        v_ref = T[:, :3] + np.cross(T[:, 3:], ref[:, :, None], axis=1)  # v + w x r (sf.move_twist)
        rates = np.einsum("nk,nkc->nc", w[:, :3], v_ref) + np.einsum("nk,nkc->nc", w[:, 3:], T[:, 3:])
        rows.append(rates / _batch(lb.norms[lb.actuated], n)[:, None])
    return np.stack(rows, axis=1)


def model_evaluator(spec: MechanismSpec, geometry=None):
    """``evaluate(name, g)`` like :func:`module_evaluator`, from the description itself (no derivation):
    ``inverse_kinematics``, ``diagnostics`` (reach, transmission), ``actuator_jacobian`` and ``pose``
    (constrained), on NumPy batches (see the module docstring)."""
    geo = tuple(geometry) if geometry is not None else tuple(spec.defaults()[p] for p in spec.parameter_names)

    def evaluate(name, g):
        g = np.atleast_2d(np.asarray(g, dtype=float))
        n = len(g)
        with np.errstate(all="ignore"):
            model = _model(spec, g, geo, wrenches=name in ("diagnostics", "actuator_jacobian"))
            if name == "inverse_kinematics":
                return {"q": np.stack([_batch(lb.actuator, n) for lb in model.limbs if lb.actuated is not None], 1)}
            if name == "pose":
                values = _pose_values(spec, g, geo)
                return {"constrained": np.stack([_batch(values[c], n) for c in spec.pose.constrained], 1)}
            if name == "actuator_jacobian":
                return {"J_q": _actuator_jacobian(spec, g, geo, model)}
            L = geo[spec.parameter_names.index(spec.length)]
            out = {"transmission": np.stack([_transmission(lb, L, n) for lb in model.limbs], 1)}
            reach = [_batch(lb.reach, n) for lb in model.limbs if lb.reach is not None]
            if reach:
                out["reach"] = np.stack(reach, 1)
            return out
    return evaluate


def check_before_deriving(spec: MechanismSpec) -> int:
    """:func:`check` on :func:`model_evaluator`: the description against itself, before deriving.

    Returns
    -------
    int
        The number of poses checked; 0 when the constrained coordinates have no closed form
        (``derive/`` solves them: checked after the derivation only).

    Raises
    ------
    DescriptionError
        As :func:`check`.
    """
    if spec.pose.constrained and not spec.pose.solution:
        return 0
    try:
        return check(spec, model_evaluator(spec))
    except DescriptionError:
        raise
    except (ArithmeticError, TypeError, ValueError, IndexError, KeyError):
        # a description the numeric model cannot evaluate here (a degenerate home pose, an
        # unusual shape): the derivation reports it with its stage, this check only saves time
        return 0


def _fmt(g, names) -> str:
    return "(" + ", ".join(f"{n} = {v:.6g}" for n, v in zip(names, g, strict=True)) + ")"


def _home(spec: MechanismSpec) -> np.ndarray:
    home, box = dict(spec.pose.home), {k: (lo, hi) for k, lo, hi in spec.workspace}
    return np.array([home.get(c, sum(box[c]) / 2 if c in box else 0.0) for c in spec.coordinate_names])


def _poses(spec, evaluate, seed):
    """The home pose and random poses near it in the workspace box where the limbs reach, the
    actuator expressions are real and (where given) no limb is near a singularity."""
    names = spec.coordinate_names
    box = {k: (lo, hi) for k, lo, hi in spec.workspace}
    lo = np.array([box.get(c, (-np.inf, np.inf))[0] for c in names])
    hi = np.array([box.get(c, (-np.inf, np.inf))[1] for c in names])
    width = np.where(np.isfinite(hi - lo), hi - lo, 0.5)
    home = _home(spec)
    rng = np.random.default_rng(seed)
    cand = home + SPREAD * width * rng.uniform(-1, 1, (40 * POSES, len(names)))
    # keep a margin of one finite-difference stencil inside the box
    cand = np.clip(cand, lo + 2 * STEP, hi - 2 * STEP) if np.all(hi - lo > 4 * STEP) else cand
    cand = np.vstack([home, cand])
    q = evaluate("inverse_kinematics", cand)["q"]
    d = evaluate("diagnostics", cand)
    ok = np.isfinite(q).all(axis=1) & (np.abs(d["transmission"]) > 1e-2).all(axis=1)
    if "reach" in d:
        ok &= (d["reach"] > 1e-3).all(axis=1)
    ok[0] = np.isfinite(q[0]).all()  # home is checked whatever its measures say
    return cand[ok][:POSES], bool(ok[0])


def check(spec: MechanismSpec, evaluate, geometry=None, seed: int = 11) -> int:
    """Compare the description's closed forms with its screws (see the module docstring).

    Parameters
    ----------
    spec : MechanismSpec
        The description.
    evaluate : callable
        ``evaluate(name, g)`` -> dict of the generated evaluator ``name`` at poses ``g`` (n, n_g),
        outputs sample-major (``(n,) + shape``).
    geometry : sequence of float, optional
        Parameter values (SI); default the description's defaults.
    seed : int
        Seed of the random poses (deterministic by default).

    Returns
    -------
    int
        The number of poses checked.

    Raises
    ------
    DescriptionError
        On the first mismatch, naming the limb, the joint and the two values, or when no pose
        near home is reachable.
    """
    geo = tuple(geometry) if geometry is not None else tuple(spec.defaults()[p] for p in spec.parameter_names)
    names = spec.coordinate_names
    where = spec.source or spec.name
    poses, home_ok = _poses(spec, evaluate, seed)
    if not home_ok:
        raise DescriptionError(f"{where}: the actuator expressions are not real at the home pose "
                               f"{_fmt(_home(spec), names)}: pose.home must be a reachable pose")
    actuated = [lb for lb in spec.limbs if lb.actuated]
    _check_reach(spec, evaluate, where, names)
    _check_actuator_rates(spec, evaluate, poses, actuated, where, names)
    _check_model(spec, evaluate, poses, geo, where, names)
    return len(poses)


def _check_reach(spec, evaluate, where, names):
    reach_limbs = [lb for lb in spec.limbs if lb.reach is not None]
    if not reach_limbs:
        return
    home = _home(spec)[None, :]
    reach = evaluate("diagnostics", home)["reach"][0]
    for lb, val in zip(reach_limbs, reach, strict=True):
        if not val > 0:
            raise DescriptionError(
                f"{where}: {lb.name}: reach {lb.reach.text!r} = {val:.6g} <= 0 at the home pose {_fmt(home[0], names)}, "
                "where its actuator expression is real (the limb reaches): is the sign of reach flipped?")


def _joint_text(lb):
    k, j = next((k, j) for k, j in enumerate(lb.joints) if j.actuated)
    axis = f", axis {j.axes[0].text!r}" if j.axes else ""
    return f"actuated joint joints[{k}] ({j.type}{axis})"


def _check_actuator_rates(spec, evaluate, poses, actuated, where, names):
    n, ng = len(poses), len(names)
    J_q = evaluate("actuator_jacobian", poses)["J_q"]  # (n, f, ng): J_a [J_v; J_w], from the screws
    h = STEP
    stencil = []
    for j in range(ng):
        for s in (-2, -1, 1, 2):
            g = poses.copy()
            g[:, j] += s * h
            stencil.append(g)
    q = evaluate("inverse_kinematics", np.vstack(stencil))["q"].reshape(ng, 4, n, -1)
    # 4th-order central difference (f(-2h) - 8 f(-h) + 8 f(h) - f(2h)) / 12h: the closed form alone
    fd = (q[:, 0] - 8 * q[:, 1] + 8 * q[:, 2] - q[:, 3]) / (12 * h)  # (ng, n, f)
    fd = np.moveaxis(fd, 0, -1)  # (n, f, ng)
    scale = np.maximum(1.0, np.abs(J_q).max(axis=2, keepdims=True))
    bad = ~(np.abs(fd - J_q) <= RTOL * scale)
    if bad.any():
        s, r, c = (int(x[0]) for x in np.nonzero(bad))
        lb = actuated[r]
        raise DescriptionError(
            f"{where}: {lb.name}: {_joint_text(lb)}: d{lb.actuator.text}/d{names[c]} = {fd[s, r, c]:.9g} "
            f"(derivative of the actuator expression) but the joint's rate from the screws, J_a [J_v; J_w], "
            f"is {J_q[s, r, c]:.9g} at g = {_fmt(poses[s], names)}: the actuator expression and the "
            "actuated joint's axis disagree (a flipped axis?)")


def _check_model(spec, evaluate, poses, geo, where, names):
    """Constraints at the generated constrained coordinates; the stated transmission."""
    needs_model = any(lb.constraints for lb in spec.limbs) or any(lb.transmission is not None for lb in spec.limbs)
    if not needs_model:
        return
    pose = evaluate("pose", poses)
    diag = evaluate("diagnostics", poses)
    L = dict(zip(spec.parameter_names, geo, strict=True))[spec.length]
    for s, g in enumerate(poses):
        values = dict(zip(spec.parameter_names, geo, strict=True))
        values.update(zip(names, g, strict=True))
        if spec.pose.constrained:
            values.update(zip(spec.pose.constrained, pose["constrained"][s], strict=True))
        with np.errstate(all="ignore"):
            model = MechanismModel(spec, NUMPY, values)
        for lb in model.limbs:
            for expr, val in zip(lb.spec.constraints, lb.constraints, strict=True):
                if not abs(float(val)) <= CONSTRAINT_TOL:
                    solved = ", ".join(f"{k} = {v:.9g}" for k, v in zip(spec.pose.constrained, pose["constrained"][s],
                                                                        strict=True))
                    origin = "[pose.solution]" if spec.pose.solution else "the solved constraints"
                    raise DescriptionError(
                        f"{where}: {lb.spec.name}: constraint {expr.text!r} = {float(val):.6g}, not 0, at g = "
                        f"{_fmt(g, names)} with the constrained coordinates of {origin} ({solved})")
        for m, lb in enumerate(model.limbs):
            if lb.spec.transmission is None or lb.actuated is None:
                continue
            w = np.array(lb.adj[lb.actuated], float)
            t = np.array(lb.generalized[lb.actuated], float)
            cos = abs(w[:3] @ t[:3] + w[3:] @ t[3:]) / (np.sqrt(w[:3] @ w[:3] + (w[3:] @ w[3:]) / L**2)
                                                       * np.sqrt(t[:3] @ t[:3] + L**2 * (t[3:] @ t[3:])))
            stated = float(diag["transmission"][s, m])
            if not abs(stated - cos) <= TRANSMISSION_TOL:
                raise DescriptionError(
                    f"{where}: {lb.spec.name}: {_joint_text(lb.spec)}: transmission {lb.spec.transmission.text!r} = "
                    f"{stated:.9g} but the cosine between its actuation wrench and its twist is {cos:.9g} at g = "
                    f"{_fmt(g, names)}")
