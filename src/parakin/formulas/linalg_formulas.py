"""Small dense linear algebra on tuples of scalars, for any backend.

Like :mod:`parakin.formulas.screw_formulas`, written once for NumPy arrays (batches),
SymPy expressions and CasADi scalars, branch-free so that it can be generated
as straight-line code.

The left pseudo-inverse ``J^+ = (J^T J)^-1 J^T`` of the paper's Eq. 7 is
computed from a thin QR factorization ``J = Q R`` by modified Gram-Schmidt
(``J^+ = R^-1 Q^T``): no pivoting is needed because every step normalizes a
whole column (never divides by a single entry), so structural zeros in J are
harmless; its error grows with cond(J), not cond(J)^2 as the normal
equations' would.
"""

from __future__ import annotations

from parakin.formulas.screw_formulas import dot

__all__ = ["qr_mgs", "upper_inverse", "pinv_from_qr", "adjugate", "complement_vector"]


def qr_mgs(backend, columns: tuple, name: str = "qr") -> tuple[tuple, tuple]:
    """Thin QR of the matrix whose columns are ``columns`` (n tuples of length m >= n).

    Returns ``(Q, R)`` with Q as n column tuples (orthonormal) and R as an
    upper-triangular n x n tuple of rows (zeros below the diagonal are the
    integer 0).  The diagonal ``R[j][j] = |residual of column j|`` is
    positive; a zero diagonal means dependent columns.
    """
    n = len(columns)
    Q: list[tuple] = []
    R = [[0] * n for _ in range(n)]
    for j in range(n):
        v = tuple(columns[j])
        for i in range(j):
            rij = backend.define(f"{name}_r{i}{j}", dot(Q[i], v))
            R[i][j] = rij
            v = tuple(backend.define(f"{name}_v{j}_{i}_{k}", vk - rij * qk)
                      for k, (vk, qk) in enumerate(zip(v, Q[i], strict=True)))
        rjj = backend.define(f"{name}_r{j}{j}", backend.sqrt(dot(v, v)))
        R[j][j] = rjj
        inv = backend.define(f"{name}_inv_r{j}{j}", 1 / rjj)
        Q.append(tuple(backend.define(f"{name}_q{j}_{k}", vk * inv) for k, vk in enumerate(v)))
    return tuple(Q), tuple(tuple(row) for row in R)


def upper_inverse(backend, R: tuple, name: str = "rinv") -> tuple:
    """Inverse of an upper-triangular matrix (tuple of rows) by back substitution."""
    n = len(R)
    inv = [[0] * n for _ in range(n)]
    for j in range(n):
        inv[j][j] = backend.define(f"{name}_{j}{j}", 1 / R[j][j])
        for i in range(j - 1, -1, -1):
            acc = R[i][i + 1] * inv[i + 1][j]
            for k in range(i + 2, j + 1):
                acc = acc + R[i][k] * inv[k][j]
            inv[i][j] = backend.define(f"{name}_{i}{j}", -acc * inv[i][i])
    return tuple(tuple(row) for row in inv)


def pinv_from_qr(backend, Q: tuple, R: tuple, name: str = "pinv") -> tuple:
    """``R^-1 Q^T`` as a tuple of rows (n x m)."""
    Rinv = upper_inverse(backend, R, name + "_rinv")
    Qt = tuple(Q)  # rows of Q^T are the columns of Q
    n, m = len(Rinv), len(Qt[0])
    out = []
    for i in range(n):
        row = []
        for k in range(m):
            acc = Rinv[i][i] * Qt[i][k]
            for j in range(i + 1, n):
                acc = acc + Rinv[i][j] * Qt[j][k]
            row.append(backend.define(f"{name}_{i}_{k}", acc))
        out.append(tuple(row))
    return tuple(out)


def _is_zero(x) -> bool:
    return isinstance(x, int) and x == 0 or getattr(x, "is_zero", False) is True


def _minor(backend, A, rows: tuple, cols: tuple, memo: dict, name: str):
    """det of A[rows][:, cols] by Laplace expansion along the first column,
    memoized on (rows, cols) and skipping structural zeros."""
    key = (rows, cols)
    if key in memo:
        return memo[key]
    if len(cols) == 1:
        value = A[rows[0]][cols[0]]
    else:
        value = 0
        for pos, i in enumerate(rows):
            a = A[i][cols[0]]
            if _is_zero(a):
                continue
            sub = _minor(backend, A, rows[:pos] + rows[pos + 1:], cols[1:], memo, name)
            if _is_zero(sub):
                continue
            value = value + a * sub if pos % 2 == 0 else value - a * sub
        if len(cols) > 2:
            value = backend.define(f"{name}_m{''.join(map(str, rows))}c{''.join(map(str, cols))}", value)
    memo[key] = value
    return value


def adjugate(backend, A: tuple, name: str = "adj") -> tuple[tuple, object]:
    """Adjugate and determinant of a square matrix (tuple of rows), division-free.

    ``adj[j] . A[:, k] = det * delta_jk``: when the columns of A are the
    generalized twists of a limb, row j of the adjugate is the wrench
    reciprocal to every twist but twist j (Eq. 4 up to the normalization
    ``det``).  Minors are shared through memoized Laplace expansion and
    structural zeros are skipped, so sparse screws give small expressions.
    """
    n = len(A)
    memo: dict = {}
    full = tuple(range(n))
    adj = [[0] * n for _ in range(n)]
    for j in range(n):
        cols = full[:j] + full[j + 1:]
        for K in range(n):
            rows = full[:K] + full[K + 1:]
            m = _minor(backend, A, rows, cols, memo, name)
            adj[j][K] = m if (K + j) % 2 == 0 else (0 if _is_zero(m) else -m)
    det = 0
    for K in range(n):
        if not (_is_zero(A[K][0]) or _is_zero(adj[0][K])):
            det = det + A[K][0] * adj[0][K]
    return tuple(tuple(row) for row in adj), backend.define(f"{name}_det", det)


def complement_vector(backend, columns: tuple, name: str = "cof") -> tuple:
    """The vector orthogonal (dot product) to n - 1 given columns of length n:
    the cofactors of the n x (n - 1) matrix (generalized cross product).
    Zero only if the columns are dependent."""
    n = len(columns[0])
    A = tuple(tuple(col[i] for col in columns) for i in range(n))  # rows
    memo: dict = {}
    full = tuple(range(n))
    cols = tuple(range(n - 1))
    out = []
    for K in range(n):
        m = _minor(backend, A, full[:K] + full[K + 1:], cols, memo, name)
        out.append(m if K % 2 == 0 else (0 if _is_zero(m) else -m))
    return tuple(out)
