"""Sliding surfaces: the nonsingular fixed-time surface (eq 30-32) and the NFTSM of controller 4."""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from .functions import nonsingular_h, sig
from .jit import kernel

FIXED_TIME_SURFACE = 0  # eq 31 (controllers 1, 2; controller 3 with C2 = 0)
NFTSM_SURFACE = 1  # controller 4 (eq 56)

SurfaceGains = namedtuple(
    "SurfaceGains", "kind c1 c2 delta mu3 l1 l2 k1 k2 velocity_limit", defaults=(np.inf,)
)
SurfaceGains.__doc__ = """Surface parameters. kind: *_SURFACE.

Eq 31: c1, c2 (per joint, > 0), delta in (0, 1/e), mu3 > 1.
NFTSM (controller 4): s = e + k1 sig^l1(e) + k2 sig^l2(de), l1 > l2, 1 < l2 < 2.
velocity_limit: v > 0 [rad/s] bounds the far-field part of eq 31 (saturation option, not in the
paper): s = de + sat_v(C1 Z(e) + C2 Sig^mu3(e)); inf (the default) is eq 31 as printed.
"""


@kernel
def tracking_error(q, dq, desired_position, desired_velocity):
    """e = q - q_d and de (eq 30)."""
    return q - desired_position, dq - desired_velocity


@kernel(inline=True)
def fixed_time_surface(error, error_rate, c1, c2, gains, alphas):
    """(s, drift) of one joint (its c1, c2) on the surface of eq 31, ``alphas`` =
    :func:`~fts_control.core.functions.surface_alphas` (delta): s = de + C1 Z(e) + C2 Sig^mu3(e),
    and drift = (C1 H + C2 D) de, the part of ds/dt (eq 32) that is not ddq - ddq_d, with D =
    mu3 |e|^(mu3 - 1) = mu3 |e|^mu3 / |e| (0 at e = 0, mu3 > 1) from the power of Sig^mu3.

    With a finite velocity_limit v: s = de + sat_v(C1 Z(e) + C2 Sig^mu3(e)), and drift = 0 where
    the far field is saturated (|C1 Z(e) + C2 Sig^mu3(e)| >= v). The saturated far field (not in
    the paper) makes s = 0 ask for |de| <= v: from far away the error closes at the constant rate
    v, a motion the actuator can follow within tau_max, instead of the printed surface's de = -C2
    |e|^mu3 (20 000 rad/s at e = 80 rad).
    """
    h_value, h_slope = nonsingular_h(error, gains.delta, alphas)
    magnitude = np.abs(error)
    power = magnitude**gains.mu3
    shape = c1 * h_value + c2 * (power * np.sign(error))  # C1 Z(e) + C2 Sig^mu3(e) [rad/s]
    d_slope = gains.mu3 * (power / magnitude) if magnitude > 0.0 else 0.0
    drift = c1 * h_slope * error_rate + c2 * d_slope * error_rate
    if gains.velocity_limit < np.inf and not np.abs(shape) < gains.velocity_limit:
        drift = 0.0
    return error_rate + np.minimum(np.maximum(shape, -gains.velocity_limit), gains.velocity_limit), drift


@kernel(inline=True)
def nftsm_surface(error, error_rate, k1, k2, gains):
    """s = e + k1 sig^l1(e) + k2 sig^l2(de) of one joint: the nonsingular fast terminal surface of
    controller 4."""
    return error + k1 * sig(error, gains.l1) + k2 * sig(error_rate, gains.l2)


@kernel(inline=True)
def nftsm_surface_drift(error, error_rate, k1, k2, gains):
    """(k1 l1 |e|^(l1-1) de + de) / (k2 l2 |de|^(l2-1)) of eq 56 for one joint, written as
    (1 + k1 l1 |e|^(l1-1)) sig^(2-l2)(de) / (k2 l2): finite at de = 0.

    Eq 56 prints |e|^(l2-1) in the denominator, which is singular at e = 0 and does not follow
    from the surface; the NFTSM equivalent control divides by k2 l2 |de|^(l2-1).
    """
    return (1.0 + k1 * gains.l1 * np.abs(error) ** (gains.l1 - 1.0)) * sig(
        error_rate, 2.0 - gains.l2
    ) / (k2 * gains.l2)


@kernel(inline=True)
def sliding_surface_value(error, error_rate, joint, gains, alphas):
    """(s, drift) of the configured surface for ``joint``, from its e and de (eq 31-32 or eq 56)."""
    if gains.kind == NFTSM_SURFACE:
        k1, k2 = gains.k1[joint], gains.k2[joint]
        return (nftsm_surface(error, error_rate, k1, k2, gains),
                nftsm_surface_drift(error, error_rate, k1, k2, gains))
    return fixed_time_surface(error, error_rate, gains.c1[joint], gains.c2[joint], gains, alphas)
