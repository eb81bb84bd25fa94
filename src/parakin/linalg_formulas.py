"""Small dense linear algebra on tuples of scalars, for any backend.

Like :mod:`parakin.screw_formulas`, written once for NumPy arrays (batches),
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

from .screw_formulas import dot

__all__ = ["qr_mgs", "upper_inverse", "pinv_from_qr", "matmul", "transpose"]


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


def transpose(M: tuple) -> tuple:
    return tuple(zip(*M, strict=True))


def matmul(A: tuple, B: tuple) -> tuple:
    """Product of two matrices given as tuples of rows."""
    Bt = transpose(B)
    return tuple(tuple(dot(row, col) for col in Bt) for row in A)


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
