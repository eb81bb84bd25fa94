"""The capability figures' linear algebra: the row norms of ``P B^+`` and ``Q C^+`` per sample
(see the derivation in :mod:`parakin.analysis.workspace`), in closed form for f = 3."""

from __future__ import annotations

import math

import numpy as np

# rank decision of K_w (is a direction of actuator rates rotation-free?): relative to the
# largest singular value of the length-scaled K; the built-ins' zero singular value is ~1e-16
_RANK_RTOL = 1e-9
_SUB = 8192  # samples per sub-chunk of the closed-form capability rows (measured: temporaries stay in L2)


def _capability_rows(K, f, L, fast=True, W=None):
    """Row norms (n, f) of P B^+ (translation) and Q C^+ (rotation); see the module docstring.

    K : (n, 6, f), the feasible twists per unit actuator rate.  ``rank(K_w)``
    is decided against ``S = max(|K_v|_F, L |K_w|_F) / L``: singular values of
    K_w at most ``_RANK_RTOL * S`` count as zero.  For f = 3 with K_w clearly
    of rank 2 (every built-in mechanism) a closed form replaces the SVDs
    (:func:`_rows_f3_rank2`); every other sample takes the general path.

    With ``W`` (n, f, f) also the row norms of ``W P B^+`` and ``W Q C^+``
    (returned as a second pair): the actuator forces per unit acceleration when
    W is the joint-space inertia."""
    n = K.shape[0]
    Kv, Kw = K[:, :3, :], K[:, 3:, :]
    # the rows are filled as (f, n) arrays (the closed form writes whole vectors) and returned as (n, f) views
    rows_t = np.zeros((f, n)).T
    rows_r = np.zeros((f, n)).T
    w_t = np.zeros((f, n)).T if W is not None else None
    w_r = np.zeros((f, n)).T if W is not None else None
    todo = np.ones(n, dtype=bool)
    if fast and f == 3 and n:
        for s in range(0, n, _SUB):  # sub-chunks whose temporaries stay in the L2 cache
            sl = slice(s, s + _SUB)
            T = np.ascontiguousarray(K[sl].transpose(1, 2, 0))  # (6, f, m): struct of arrays
            Wt = np.ascontiguousarray(W[sl].transpose(1, 2, 0)) if W is not None else None
            S = np.maximum(np.sqrt((T[:3] ** 2).sum(axis=(0, 1))), L * np.sqrt((T[3:] ** 2).sum(axis=(0, 1)))) / L
            todo[sl] &= ~_rows_f3_rank2(T[:3], T[3:], S, rows_t.T[:, sl], rows_r.T[:, sl],
                                        *((Wt, w_t.T[:, sl], w_r.T[:, sl]) if W is not None else ()))
    idx_all = np.flatnonzero(todo)
    if len(idx_all) == 0:
        return (rows_t, rows_r) if W is None else (rows_t, rows_r, w_t, w_r)
    Ka = K[idx_all]
    S = np.maximum(np.sqrt(np.einsum("nij,nij->n", Ka[:, :3], Ka[:, :3])),
                   L * np.sqrt(np.einsum("nij,nij->n", Ka[:, 3:], Ka[:, 3:]))) / L
    _, sw, vh = np.linalg.svd(Kw[idx_all], full_matrices=True)  # vh (m, f, f); sw (m, min(3, f))
    rank = (sw > _RANK_RTOL * S[:, None]).sum(axis=1)
    for r in np.unique(rank):
        sel = np.flatnonzero(rank == r)
        idx = idx_all[sel]
        k = f - int(r)  # dimension of X_0 = null(K_w)
        P = np.swapaxes(vh[sel, int(r):, :], 1, 2)  # (m, f, k)
        if k > 0:
            B = Kv[idx] @ P  # (m, 3, k)
            Bp = np.linalg.pinv(B)  # (m, k, 3); pinv, not the normal equations: never a LinAlgError
            rows_t[idx] = np.linalg.norm(P @ Bp, axis=2)
            if W is not None:
                w_t[idx] = np.linalg.norm(W[idx] @ P @ Bp, axis=2)
            M1 = np.swapaxes(B, 1, 2) @ Kv[idx]  # (m, k, f): X_1 = null(B^T K_v)
            _, _, vh1 = np.linalg.svd(M1, full_matrices=True)
            Q = np.swapaxes(vh1[:, k:, :], 1, 2)  # (m, f, f - k)
        else:
            Q = np.broadcast_to(np.eye(f), (len(idx), f, f))
        if f - k > 0:
            C = Kw[idx] @ Q  # (m, 3, f - k)
            Cp = np.linalg.pinv(C)
            rows_r[idx] = np.linalg.norm(Q @ Cp, axis=2)
            if W is not None:
                w_r[idx] = np.linalg.norm(W[idx] @ Q @ Cp, axis=2)
    return (rows_t, rows_r) if W is None else (rows_t, rows_r, w_t, w_r)


def _rows_f3_rank2(Kv, Kw, S, rows_t, rows_r, W=None, w_t=None, w_r=None):
    """The f = 3, rank(K_w) = 2 case in closed form (no LAPACK call per sample).

    null(K_w) is spanned by the columns of adj(K_w) (K_w adj(K_w) = det I = 0,
    and adj has rank 1 when K_w has rank 2); with sigma_1 sigma_2 <= |adj|_F
    <= sqrt(3) sigma_1 sigma_2, a sample is taken only where the rank is clear
    by a factor 10 on both sides of the threshold (else: general path):
    ``|det|/|adj|_F <= 0.1 tol S`` (sigma_3 below it) and
    ``|adj|_F / (sqrt 3 |K_w|_F) >= 10 tol S`` (sigma_2 above it).
    Then ``P = p`` (unit), ``B = K_v p``: ``|(P B^+)_i| = |p_i| / |B|``;
    ``Q`` = an orthonormal basis of ``(B^T K_v)^perp``, ``C = K_w Q``:
    ``|(Q C^+)_i|^2 = Q_i^T (C^T C)^-1 Q_i``.  Fills the rows of the samples it
    takes; returns their mask.  ``Kv``, ``Kw``, ``W``: (3, 3, m), struct of arrays
    (entry [i, j] is a vector over the samples); the rows are written as (3, m)."""
    kv, kw = Kv, Kw
    cof = np.stack([_cross(kw[1], kw[2]), _cross(kw[2], kw[0]), _cross(kw[0], kw[1])])  # rows of cof(K_w)
    det = _dot(kw[0], cof[0])
    cn2 = (cof * cof).sum(axis=1)  # (3, m): squared norms of adj's columns (cof's rows)
    adj_norm = np.sqrt(cn2.sum(axis=0))
    kw_norm = np.sqrt((kw * kw).sum(axis=(0, 1)))
    tol = _RANK_RTOL
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ok = (np.abs(det) <= 0.1 * tol * S * adj_norm) & (adj_norm >= 10 * tol * S * math.sqrt(3) * kw_norm)
        ok &= adj_norm > 0
        m = ok.sum()
        if m == 0:
            return ok
        sel = ok if m < len(ok) else slice(None)  # (a slice writes faster than a full mask)
        if m < len(ok):
            kv, kw, cof, cn2 = kv[..., ok], kw[..., ok], cof[..., ok], cn2[:, ok]
        j = np.argmax(cn2, axis=0)
        p = np.take_along_axis(cof, j[None, None, :], axis=0)[0]  # (3, m), the largest column of adj
        p = p / np.sqrt(_dot(p, p))
        B = np.einsum("ijn,jn->in", kv, p)
        Bn = np.sqrt(_dot(B, B))
        rows_t[:, sel] = np.abs(p) / Bn
        if W is not None:
            w = W[..., ok] if m < len(ok) else W  # (3, 3, m)
            w_t[:, sel] = np.abs(np.einsum("ijn,jn->in", w, p)) / Bn
        m1 = np.einsum("in,ijn->jn", B, kv)  # B^T K_v
        nh = m1 / np.sqrt(_dot(m1, m1))
        least = np.argmin(np.abs(nh), axis=0)  # cross with the axis least aligned with nh
        zero = np.zeros_like(nh[0])
        cx = np.stack([zero, nh[2], -nh[1]])
        cy = np.stack([-nh[2], zero, nh[0]])
        cz = np.stack([nh[1], -nh[0], zero])
        q1 = np.where(least == 0, cx, np.where(least == 1, cy, cz))
        q1 = q1 / np.sqrt(_dot(q1, q1))
        q2 = _cross(nh, q1)
        c1 = np.einsum("ijn,jn->in", kw, q1)
        c2 = np.einsum("ijn,jn->in", kw, q2)
        g11, g12, g22 = _dot(c1, c1), _dot(c1, c2), _dot(c2, c2)
        gdet = g11 * g22 - g12 * g12
        rr = (g22 * q1 * q1 - 2 * g12 * q1 * q2 + g11 * q2 * q2) / gdet
        rows_r[:, sel] = np.sqrt(np.maximum(rr, 0.0))
        if W is not None:  # the same with the rows of W Q in place of Q's
            u1 = np.einsum("ijn,jn->in", w, q1)
            u2 = np.einsum("ijn,jn->in", w, q2)
            rr = (g22 * u1 * u1 - 2 * g12 * u1 * u2 + g11 * u2 * u2) / gdet
            w_r[:, sel] = np.sqrt(np.maximum(rr, 0.0))
    return ok


def _cross(u, v):
    """Cross product of (3, m) arrays."""
    return np.stack([u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]])


def _dot(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def _worst(rows, limits):
    """1 / max_i rows_i / c_i; 0 for an empty subspace (all rows zero) or a limit <= 0.

    ``limits``: (f,) or per sample (n, f)."""
    limits = np.broadcast_to(limits, rows.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        m = rows[:, 0] / limits[:, 0]
        for i in range(1, rows.shape[1]):
            m = np.maximum(m, rows[:, i] / limits[:, i])
        out = np.where(m > 0, 1.0 / np.where(m > 0, m, 1.0), 0.0)
    return np.where((limits > 0).all(axis=1), out, 0.0)
