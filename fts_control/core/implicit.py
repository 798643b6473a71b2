"""Implicit (backward) Euler steps of the fixed-time laws: stable for any interval.

The observer (eq 22) and the compensator (eq 34) are fixed-time laws of the form

    x' = -(c1 sig^p1(x) + c2 sig^p2(x) + c3 sign(x)) + drive,

with p1 > 1 > p2 > 0. Explicit Euler over an interval h is stable only while h times their
slope stays below about 2; the slope of sig^p2 is unbounded at 0 and that of sig^p1 grows with
|x|, so at a driver's sampling (2-10 ms, pauses) the explicit scheme diverges. Backward Euler
evaluates the law at the end of the interval, which leaves for each joint one scalar equation

    linear x + h (c1 sig^p1(x) + c2 sig^p2(x) + c3 sign(x)) = r,

whose left side is odd and strictly increasing in x: one root, of the sign of r, bracketed by
[0, |r| / linear]. For sign(x) (a set at 0, [-1, 1]) it is exactly 0 when |r| <= h c3: the
discrete sliding mode reaches x = 0 and stays there without chattering (Acary and Brogliato,
Systems & Control Letters 59, 2010; Polyakov, Efimov and Brogliato, SIAM J. Control Optim. 57,
2019, for fixed-time laws). The step never overshoots: |x| <= |r| and x has the sign of r.
"""

from __future__ import annotations

import numpy as np

from .jit import kernel

EXPLICIT_EULER = 0  # the paper's order of evaluation: the law at the start of the interval
IMPLICIT_EULER = 1  # backward Euler: the law at the end of the interval (this module)
SCHEMES = {"explicit": EXPLICIT_EULER, "implicit": IMPLICIT_EULER}

# Relative width of the bracket at which the root is taken: a few ulps.
_TOLERANCE = 4.0 * np.finfo(np.float64).eps
_MAX_ITERATIONS = 100


@kernel(inline=True)
def _increasing_part(x, h, linear, c1, p1, c2, p2, c3, boundary_layer):
    """The left side for x >= 0 (without the c3 part when boundary_layer is 0) and its slope."""
    value = linear * x + h * (c1 * x**p1 + c2 * x**p2)
    slope = linear + h * (c1 * p1 * x ** (p1 - 1.0) + (c2 * p2 * x ** (p2 - 1.0) if x > 0.0 else np.inf))
    if boundary_layer > 0.0:
        if x < boundary_layer:
            value += h * c3 * x / boundary_layer
            slope += h * c3 / boundary_layer
        else:
            value += h * c3
    return value, slope


@kernel(inline=True)
def implicit_power_step(r, h, linear, c1, p1, c2, p2, c3, boundary_layer):
    """The x of ``linear x + h (c1 sig^p1(x) + c2 sig^p2(x) + c3 switching(x)) = r``.

    switching is sign (boundary_layer = 0, set-valued at 0) or sat(x / boundary_layer);
    linear >= 1, h, c1, c2, c3 >= 0. Safeguarded Newton on the bracket [0, |r| / linear]: a
    Newton step that leaves the bracket is replaced by bisection, so it converges for every r;
    deterministic, so every caller gets the same bits. NaN in, NaN out.
    """
    if not np.isfinite(r):
        return r
    magnitude = abs(r)
    if boundary_layer <= 0.0:
        magnitude -= h * c3
        if magnitude <= 0.0:
            return 0.0  # inside the discrete sliding set
    low, high = 0.0, magnitude / linear
    x = high
    for _ in range(_MAX_ITERATIONS):
        value, slope = _increasing_part(x, h, linear, c1, p1, c2, p2, c3, boundary_layer)
        residual = value - magnitude
        if residual > 0.0:
            high = x
        elif residual < 0.0:
            low = x
        else:
            break
        if high - low <= _TOLERANCE * high:
            break
        candidate = x - residual / slope
        x = candidate if low < candidate < high else 0.5 * (low + high)
    return x if r > 0.0 else -x
