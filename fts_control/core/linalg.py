"""Small dense linear algebra that numba compiles without SciPy's LAPACK."""

from __future__ import annotations

import math

from .jit import kernel


@kernel(inline=True)
def solve_spd_into(matrix, rhs, lower, forward, solution):
    """x with matrix @ x = rhs, for a symmetric positive-definite matrix (Cholesky, n x n), written
    into ``solution``, with scratch arrays ``lower`` (n x n) and ``forward`` (n)."""
    n = rhs.shape[0]
    for i in range(n):
        for j in range(i + 1):
            total = matrix[i, j]
            for k in range(j):
                total -= lower[i, k] * lower[j, k]
            if i == j:
                lower[i, i] = math.sqrt(total)
            else:
                lower[i, j] = total / lower[j, j]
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

