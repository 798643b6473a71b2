"""Elementary functions of Section 2.2 (eq 8, 11-15), element-wise on float64 arrays.

Written as loops over joints where that avoids temporary arrays: they run every period.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import kernel


@kernel
def sig(x, power):
    """sig^a(x) = |x|^a sign(x) of a scalar or element-wise (eq 8). Real for negative x, 0 at 0."""
    return np.abs(x) ** power * np.sign(x)


@kernel
def saturate(command, limit):
    """sat(tau) per joint (eq 11): clip to [-limit, limit]; ``limit`` > 0, ``inf`` means none.

    A NaN command saturates to 0 N m: whatever comes in, the result is within the limit.
    """
    saturated = np.empty_like(command)
    saturate_into(command, limit, saturated)
    return saturated


@kernel(inline=True)
def saturate_into(command, limit, saturated):
    """:func:`saturate` written into ``saturated``."""
    for i in range(command.shape[0]):
        value = command[i]
        saturated[i] = 0.0 if np.isnan(value) else min(max(value, -limit[i]), limit[i])


@kernel
def surface_alphas(delta):
    """alpha_1, alpha_2 of eq 13, and mu_1, mu_2 of eq 12, for delta in (0, 1/e).

    These constants make h (eq 12) continuous with a continuous derivative at |theta| = delta.
    """
    mu2 = 1.0 - delta
    mu1 = mu2 + 1.0
    alpha1 = (-1.0 - math.log(delta)) / (mu2 - delta * math.log(delta))
    alpha2 = alpha1 * delta ** (2.0 * (mu2 - 1.0)) / (-1.0 - math.log(delta))
    return alpha1, alpha2, mu1, mu2


@kernel(inline=True)
def nonsingular_h(theta, delta, alphas):
    """(h(theta), dh/dtheta) of eq 12-15 for one scalar (Z(theta) = [h(theta_i)], H =
    diag(dh/dtheta_i)), with ``alphas`` = :func:`surface_alphas` (delta); the factor theta of eq 31
    in the inner branch. The slope is finite everywhere (the point of eq 12).

    Both branches take their powers from one, P = |theta|^mu2: |theta|^mu1 = |theta| P (mu1 = mu2
    + 1) and |theta|^(mu2 - 1) = P / |theta|: one pow call for both instead of two.

    Eq 12 prints ``alpha_2 delta^|theta|`` without the factor theta; eq 14 (its derivative) and
    eq 31 have it, and only with it is h odd and continuous at |theta| = delta.
    """
    alpha1, alpha2, mu1, mu2 = alphas
    magnitude = abs(theta)
    power = magnitude**mu2
    if magnitude < delta:
        decay = alpha2 * delta**magnitude
        return (alpha1 * (magnitude * power) * np.sign(theta) + decay * theta,
                alpha1 * mu1 * power + decay * (magnitude * math.log(delta) + 1.0))
    return power * np.sign(theta), mu2 * (power / magnitude)  # |theta| >= delta > 0
