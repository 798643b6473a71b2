"""Small dense linear algebra that numba compiles without SciPy's LAPACK."""

from __future__ import annotations

import math

from .jit import kernel


@kernel(inline=True)
def solve_spd_into(matrix, rhs, lower, forward, solution):
    """x with matrix @ x = rhs, for a symmetric positive-definite matrix (Cholesky, n x n), written
    into ``solution``, with scratch arrays ``lower`` (n x n) and ``forward`` (n).

    At n = 2 (the eq 53 arm, 17 solves a period in the closed loop) x is the adjugate's over the
    determinant m00 m11 - m10^2 (the lower triangle, as Cholesky reads it), in registers without
    the scratch arrays: two divisions side by side where Cholesky chains two square roots and five
    divisions, each waiting for the one before, on the RK4 stages' critical path. Its forward error
    is Cholesky's, a few ulps times the condition number (the determinant cancels exactly as
    Cholesky's m11 - m10^2 / m00 does)."""
    n = rhs.shape[0]
    if n == 2:
        solution[0], solution[1] = spd_2x2_solve(matrix[0, 0], matrix[1, 0], matrix[1, 1], rhs[0], rhs[1])
        return
    cholesky_into(matrix, lower)
    cholesky_solve_into(lower, rhs, forward, solution)


@kernel(inline=True)
def spd_2x2_solve(m00, m10, m11, r0, r1):
    """(x0, x1) with [[m00, m10], [m10, m11]] x = (r0, r1), by the adjugate (:func:`solve_spd_into`'s
    n = 2 case, on scalars)."""
    determinant = m00 * m11 - m10 * m10
    return (m11 * r0 - m10 * r1) / determinant, (m00 * r1 - m10 * r0) / determinant


@kernel(inline=True)
def cholesky_into(matrix, lower):
    """The Cholesky factor L of a symmetric positive-definite ``matrix`` (L L^T = matrix), its
    lower triangle written into ``lower``."""
    n = matrix.shape[0]
    for i in range(n):
        for j in range(i + 1):
            total = matrix[i, j]
            for k in range(j):
                total -= lower[i, k] * lower[j, k]
            if i == j:
                lower[i, i] = math.sqrt(total)
            else:
                lower[i, j] = total / lower[j, j]


@kernel(inline=True)
def cholesky_solve_into(lower, rhs, forward, solution):
    """x with L L^T x = rhs for the factor ``lower`` of :func:`cholesky_into`, written into
    ``solution`` (forward substitution into ``forward``, then back substitution)."""
    n = rhs.shape[0]
    for i in range(n):
        total = rhs[i]
        for k in range(i):
            total -= lower[i, k] * forward[k]
        forward[i] = total / lower[i, i]
    for i in range(n - 1, -1, -1):
        total = forward[i]
        for k in range(i + 1, n):
            total -= lower[k, i] * solution[k]
        solution[i] = total / lower[i, i]
