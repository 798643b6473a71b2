"""Optional ahead-of-use compilation of the numerical kernels.

numba compiles each kernel once per machine (cached next to the source). Without numba, or with
``NUMBA_DISABLE_JIT=1``, the very same functions run as plain numpy; results agree to rounding,
and the simulator is about two orders of magnitude slower.
"""

from __future__ import annotations

try:
    import numba
except ImportError:  # pragma: no cover - exercised only where numba is absent
    numba = None


def kernel(function):
    """Compile ``function`` with numba (no fast-math: IEEE results, identical in every caller)."""
    if numba is None:
        return function
    return numba.njit(cache=True, fastmath=False, error_model="numpy")(function)


JIT_ENABLED = numba is not None and not numba.config.DISABLE_JIT
