"""The evaluation of one block of samples: the status of every pose, check by check, and
the requested quantities where they are defined."""

from __future__ import annotations

import numpy as np

from parakin.analysis.workspace.capability import _capability_rows, _worst
from parakin.analysis.workspace.fields import (
    _INT_FIELDS,
    ACTUATION_SINGULARITY,
    CAPABILITY,
    CONSTRAINT_SINGULARITY,
    FORCE,
    JOINT_LIMIT,
    LIMITS,
    OVERFLOW,
    REACHABLE,
    STIFFNESS,
    UNREACHABLE,
)
from parakin.analysis.workspace.stiffness_fields import stiffness_fields
from parakin.core import joint_limits as jlm
from parakin.runtime import evaluators as ev

_PAD = 64  # chunks are padded by this many rows at both ends, to a multiple of it (see _padded)


class _Status:
    """The integer fields of a block (n samples), decided check by check in place; ``undecided``
    marks the samples no check has failed yet."""

    def __init__(self, n):
        self.status = np.zeros(n, dtype=np.int8)
        self.limb = np.zeros(n, dtype=np.int8)
        self.mask = np.zeros(n, dtype=np.uint32)
        self.joint = np.zeros(n, dtype=np.int16)
        self.undecided = np.ones(n, dtype=bool)


def _evaluate_block(mech, g, params, backend, quantities, tol, rate, accel, length, dyn=None, lim=None):
    """Status and quantities of samples g (n, n_g): dict of (n,) arrays.  ``lim``: the joint
    limits (n_limits, 2) to check, or None."""
    n0 = len(g)
    if n0 == 0:
        return {**{k: np.empty(0, dtype=t) for k, t in _INT_FIELDS.items()}, **{q: np.empty(0) for q in quantities}}
    g, front = _padded(g)
    geo = params.as_tuple()
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        st, tr, tr_min, pivot, margins = _classify(mech, g, geo, backend, tol, lim,
                                                   any(q in LIMITS for q in quantities))
        out = _kinematic_quantities(mech, g, params, backend, length, quantities, st, tr_min, pivot, margins)
        if any(q in CAPABILITY or q in FORCE for q in quantities):
            out.update(_capability(mech, g, params, backend, quantities, tol, rate, accel, length, dyn, st, tr,
                                   pivot))
        if any(q in STIFFNESS for q in quantities):
            out.update(stiffness_fields(mech, g, params, quantities, st.status == REACHABLE))
        _finish(st, out, quantities)
    res = {"status": st.status, "limb": st.limb, "limbs": st.mask, "joint": st.joint, **out}
    return {k: v[front:front + n0] for k, v in res.items()}


def _classify(mech, g, geo, backend, tol, lim, want_margins):
    """The checks in order (overflow/unreachable, joint limits, actuation, constraint): the
    first that fails decides.  Returns ``(status, tr, tr_min, pivot, margins)``: the
    :class:`_Status`, the limbs' transmission measures (n, n_limbs) and their smallest, the
    QR pivot ratio (n,) and the joint-limit margins (None unless ``want_margins``)."""
    n = len(g)
    limbs = mech.spec.limbs
    st = _Status(n)
    status, limb, mask, undecided = st.status, st.limb, st.mask, st.undecided
    d = ev.evaluate("diagnostics", {"g": g}, geo, n, backend, mech.key)
    if "reach" in d:
        reach_limbs = np.array([i for i, lb in enumerate(limbs) if lb.reach is not None])
        r = d["reach"]
        unreach = _columns(np.fmin, r) < 0  # (fmin: a NaN beside a negative measure is unreachable)
        status[unreach] = UNREACHABLE
        ru = r[unreach]
        limb[unreach] = reach_limbs[np.argmin(np.where(np.isnan(ru), np.inf, ru), axis=1)] + 1
        mask[unreach] = ((ru < 0) * (1 << reach_limbs).astype(np.uint32)).sum(axis=1)
        undecided &= ~unreach
        over = undecided & np.isnan(_columns(np.minimum, r))
        status[over], undecided[over] = OVERFLOW, False
    margins = _joint_limit_status(mech, g, geo, backend, lim, st, want_margins)
    tr = d["transmission"]
    tr_min = _columns(np.minimum, tr)  # NaN if any is
    over = undecided & ~(np.isfinite(tr_min) & np.isfinite(_columns(np.maximum, tr)))
    status[over], undecided[over] = OVERFLOW, False
    fv = ev.evaluate("forward_velocity", {"g": g, "q_a_dot": np.zeros((n, mech.f))}, geo, n, backend, mech.key)
    pivot = fv["pivot_ratio"][:, 0]
    over = undecided & ~np.isfinite(pivot)
    status[over], undecided[over] = OVERFLOW, False
    act = undecided & (_columns(np.fmin, tr) <= tol)
    status[act] = ACTUATION_SINGULARITY
    ta = tr[act]
    limb[act] = np.argmin(ta, axis=1) + 1
    mask[act] = ((ta <= tol) * (1 << np.arange(len(limbs))).astype(np.uint32)).sum(axis=1)
    undecided &= ~act
    con = undecided & (pivot <= tol)
    status[con], undecided[con] = CONSTRAINT_SINGULARITY, False
    return st, tr, tr_min, pivot, margins


def _kinematic_quantities(mech, g, params, backend, length, quantities, st, tr_min, pivot, margins):
    """The measures, limit margins and condition number wherever every limb reaches (NaN
    elsewhere); a condition number overflowing inside J makes its sample overflow (in place)."""
    status = st.status
    defined = (status != UNREACHABLE) & (status != OVERFLOW)  # the measures exist there
    out = {}
    if "transmission" in quantities:
        out["transmission"] = np.where(defined, tr_min, np.nan)
    if "pivot_ratio" in quantities:
        out["pivot_ratio"] = np.where(defined, pivot, np.nan)
    for q in LIMITS:
        if q in quantities:
            kinds = _limit_kinds(mech)
            cols = [k for k, kind in enumerate(kinds) if (kind == "stroke") == (q == "stroke_margin")]
            out[q] = np.where(defined, _columns(np.minimum, margins[:, cols]), np.nan)
    if "condition" in quantities:
        c = mech.conditioning(g, geometry=params, length=length, backend=backend, errors="mask", limits=False)
        # not finite where the limbs reach: overflow inside J (a singular J gives inf, valid)
        over = defined & ~c.valid
        status[over] = OVERFLOW
        out["condition"] = np.where(defined & c.valid, c.value, np.nan)
    return out


def _capability(mech, g, params, backend, quantities, tol, rate, accel, length, dyn, st, tr, pivot):
    """The capability and force figures at status 0 (NaN elsewhere), from the twists per unit
    actuator rate; the samples whose twists cannot be had become singular or overflow."""
    n = len(g)
    cap = [q for q in quantities if q in CAPABILITY or q in FORCE]
    ok = np.flatnonzero(st.status == REACHABLE)
    gk, fk = _padded(g[ok]) if len(ok) else (g[ok], 0)
    res = mech.forward_velocity(gk[:, None, :], np.eye(mech.f), geometry=params, backend=backend,
                                errors="mask", singularity_tol=tol, limits=False)
    res = type(res)(res.value[fk:fk + len(ok)], res.valid[fk:fk + len(ok)])
    K = np.swapaxes(res.value, 1, 2)  # (m, 6, f): column j = twist per unit rate j (used where finite)
    finite = res.valid.all(axis=1) & np.isfinite(res.value).all(axis=(1, 2))
    if not finite.all():
        _refused_twists(mech, g, params.as_tuple(), backend, st, tr, pivot, ok[~finite])
    good = ok[finite]
    forces = [q for q in quantities if q in FORCE]
    W = F0 = None
    if forces:
        W, F0 = _joint_space_inertia(mech, g[good], params, backend, tol, dyn)
        usable = np.isfinite(W).all(axis=(1, 2)) & np.isfinite(F0).all(axis=1)
        rows_t, rows_r, w_t, w_r = _capability_rows(K[finite], mech.f, length, W=np.where(
            usable[:, None, None], W, 0.0))
    else:
        rows_t, rows_r = _capability_rows(K[finite], mech.f, length)
    figures = {"speed_translation": (rows_t, rate), "speed_rotation": (rows_r, rate),
               "acceleration_translation": (rows_t, accel), "acceleration_rotation": (rows_r, accel)}
    if forces and dyn["force_limits"] is not None:  # force_hold alone needs no force limits
        margin = dyn["force_limits"] - np.abs(np.where(usable[:, None], F0, 0.0))
        figures["force_acceleration_translation"] = (w_t, margin)
        figures["force_acceleration_rotation"] = (w_r, margin)
    out = {}
    for q in cap:
        v = np.full(n, np.nan)
        if q == "force_hold":
            v[good] = np.where(usable, np.abs(F0).max(axis=1), np.nan)
        else:
            rows, lim = figures[q]
            v[good] = _worst(rows, lim)
            if q in FORCE:
                v[good[~usable]] = np.nan
        out[q] = v
    return out


def _refused_twists(mech, g, geo, backend, st, tr, pivot, bad):
    """The samples ``bad`` whose twists the accuracy contract refused (a near-singular J:
    singular by its smaller measure) or that are not finite (overflow), in place."""
    raw = np.stack([ev.evaluate("forward_velocity", {"g": g[bad], "q_a_dot": np.tile(e, (len(bad), 1))},
                                geo, len(bad), backend, mech.key)["twist"] for e in np.eye(mech.f)], 1)
    over = ~np.isfinite(raw).all(axis=(1, 2))
    st.status[bad[over]] = OVERFLOW
    sing = bad[~over]
    by_limb = tr[sing].min(axis=1) < pivot[sing]
    st.status[sing] = np.where(by_limb, ACTUATION_SINGULARITY, CONSTRAINT_SINGULARITY)
    st.limb[sing[by_limb]] = np.argmin(tr[sing[by_limb]], axis=1) + 1
    st.mask[sing[by_limb]] = (1 << (st.limb[sing[by_limb]].astype(np.uint32) - 1)).astype(np.uint32)


def _finish(st, out, quantities):
    """The last word on every sample (in place): a non-finite quantity at a regular pose is
    overflow (never returned silently); figures only at status 0, margins where the limbs reach;
    no deciding limb or limit where none decides."""
    status = st.status
    valid = status == REACHABLE
    for q in quantities:
        if q in CAPABILITY:
            over = valid & ~np.isfinite(out[q])
            status[over] = OVERFLOW
    for q in CAPABILITY + FORCE:
        if q in out:
            out[q][status != REACHABLE] = np.nan
    for q in LIMITS:
        if q in out:
            out[q][(status == UNREACHABLE) | (status == OVERFLOW)] = np.nan
    st.limb[(status == OVERFLOW) | (status == CONSTRAINT_SINGULARITY)] = 0
    st.mask[(status == OVERFLOW) | (status == CONSTRAINT_SINGULARITY)] = 0
    st.joint[status != JOINT_LIMIT] = 0


def _limit_kinds(mech) -> list[str]:
    return [kind for _, _, kind in jlm.limit_names(mech.spec)]


def _joint_limit_status(mech, g, geo, backend, lim, st, want_margins):
    """Code 5 where still undecided and a joint is beyond its limit (in place, in ``st``);
    returns the margins (n, n_limits) [m or rad] if ``want_margins``, else None.

    The sign test is the generated ``joint_limits`` evaluator's (as :meth:`Mechanism.joint_limits`);
    the deciding limit is the one with the most negative margin (as :class:`JointLimitError`)."""
    if lim is None:
        return None
    n = len(g)
    flat_lim = np.ascontiguousarray(lim.reshape(-1))
    cm = ev.evaluate("joint_limits", {"g": g, "limits": flat_lim}, geo, n, backend, mech.key)["margin"]
    margins = jlm.margins(mech, "workspace_map", g, (n,), geo, lim, backend, "mask").margin if want_margins else None
    beyond = st.undecided & (_columns(np.fmin, cm) < 0)
    idx = np.flatnonzero(beyond)
    if len(idx):
        if margins is not None:
            mb = margins[idx]
        else:  # the margins of these rows only, padded (the same values wherever a row falls)
            gk, fk = _padded(g[idx])
            mb = jlm.margins(mech, "workspace_map", gk, (len(gk),), geo, lim, backend, "mask").margin[fk:fk + len(idx)]
        crossed = cm[idx] < 0
        k = np.argmin(np.where(crossed, mb, np.inf), axis=1)
        names = jlm.limit_names(mech.spec)
        limb_of = np.array([mech.limb_names.index(lb) for lb, _, _ in names])
        st.status[idx] = JOINT_LIMIT
        st.joint[idx] = k + 1
        st.limb[idx] = limb_of[k] + 1
        bits = (1 << limb_of).astype(np.uint32)
        st.mask[idx] = np.bitwise_or.reduce(np.where(crossed, bits, np.uint32(0)), axis=1)
        st.undecided &= ~beyond
    return margins


def _columns(ufunc, x):
    """``ufunc`` reduced over the columns of x (n, k), column by column: the same values as
    ``ufunc.reduce(x, axis=1)`` and several times faster for the few columns of a measure."""
    out = x[:, 0].copy()
    for j in range(1, x.shape[1]):
        ufunc(out, x[:, j], out=out)
    return out


def _joint_space_inertia(mech, g, params, backend, tol, dyn):
    """``(Psi, F_0)`` at rest: Psi (m, f, f) = M_g (dq/dg)^-1 and the holding forces F_0 (m, f);
    NaN rows where they cannot be had (singular dq/dg, the dynamics' accuracy contract)."""
    m, ng, f = len(g), len(mech.coordinates), mech.f
    if m == 0:
        return np.zeros((0, f, f)), np.zeros((0, f))
    gp, front = _padded(g)
    # joint limits are not (yet) a status of the map: limits=False keeps their samples in it
    kw = dict(inertia=dyn["inertia"], geometry=params, backend=backend, errors="mask", singularity_tol=tol, limits=False)
    zeros = np.zeros(ng)
    hold = mech.inverse_dynamics(gp, zeros, zeros, gravity=dyn["gravity"], wrench=dyn["wrench"], **kw)
    F0 = np.where(hold.valid[:, None], hold.value.force, np.nan)[front:front + m]
    inert = mech.inverse_dynamics(gp[:, None, :], zeros, np.eye(ng), gravity=np.zeros(3), **kw)
    Mg = np.swapaxes(np.where(inert.valid[..., None], inert.value.force, np.nan), 1, 2)[front:front + m]  # (m, f, ng)
    Jq = mech.actuator_jacobian(gp, geometry=params, backend=backend, errors="mask", singularity_tol=tol,
                                limits=False)
    Jq = np.where(Jq.valid[:, None, None], Jq.value, np.nan)[front:front + m]  # (m, f, ng)
    # dq/dg singular (a coordinate singularity, theta = 0 of the 3-PRS): no Psi there
    with np.errstate(invalid="ignore"):
        regular = np.abs(np.linalg.det(np.nan_to_num(Jq))) > 1e-12 * np.linalg.norm(np.nan_to_num(Jq), axis=(1, 2)) ** f
    regular &= np.isfinite(Jq).all(axis=(1, 2)) & np.isfinite(Mg).all(axis=(1, 2))
    Psi = np.full((m, f, f), np.nan)
    if regular.any():
        Psi[regular] = np.swapaxes(np.linalg.solve(np.swapaxes(Jq[regular], 1, 2), np.swapaxes(Mg[regular], 1, 2)), 1, 2)
    return Psi, F0


def _padded(g):
    """``(g', front)``: g with ``_PAD`` copies of its first row in front and at least ``_PAD``
    copies of its last row behind, the length a multiple of ``_PAD``.  The C kernels compute
    the last samples of a call in their loops' epilogue, which can round differently (by an
    ulp: measured on the diagnostics); padded, every sample is computed the same way
    wherever it falls, so results do not depend on chunks or dask blocks."""
    n = len(g)
    back = _PAD + (-(n + 2 * _PAD) % _PAD)
    return np.concatenate([np.repeat(g[:1], _PAD, axis=0), g, np.repeat(g[-1:], back, axis=0)]), _PAD

