"""Small dense linear algebra that numba compiles without SciPy's LAPACK."""

from __future__ import annotations

import math

from .jit import kernel


@kernel(inline=True)
def solve_spd_into(matrix, rhs, lower, forward, solution):
    """x with matrix @ x = rhs, for a symmetric positive-definite matrix (Cholesky, n x n), written
    into ``solution``, with scratch arrays ``lower`` (n x n) and ``forward`` (n).

    At n = 2 (the eq 53 arm, 17 solves a period in the closed loop) the same operations run in
    the same order unrolled, in registers, without the scratch arrays: the same bits, about a
    quarter of the plant's time less than the loops (bench: ``fts-control bench``)."""
    n = rhs.shape[0]
    if n == 2:
        l00 = math.sqrt(matrix[0, 0])
        l10 = matrix[1, 0] / l00
        l11 = math.sqrt(matrix[1, 1] - l10 * l10)
        f0 = rhs[0] / l00
        f1 = (rhs[1] - l10 * f0) / l11
        x1 = f1 / l11
        solution[1] = x1
        solution[0] = (f0 - l10 * x1) / l00
        return
    cholesky_into(matrix, lower)
    cholesky_solve_into(lower, rhs, forward, solution)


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
