"""The fixed-time saturation compensator, FTSC (eq 34-35).

Eq 34 as printed cannot act: eta' = 0 inside ||eta|| < eta0 and eta(0) = 0, so eta never moves,
and outside the ball its first term makes d||eta||^2/dt <= 0 whatever dtau is. The default law,
``DRIVEN_LAW``, keeps eq 34's fixed-time decay and its drive by dtau and drops the dead zone and
the normalising term: eta' = -a1 Sig^w1(eta) - a2 Sig^w2(eta) + a3 dtau. The printed law is kept
as ``PRINTED_LAW`` so its behaviour can be shown. See docs/paper-gaps.md.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from .functions import sig
from .implicit import EXPLICIT_EULER, implicit_power_step
from .jit import kernel

DRIVEN_LAW = 0
PRINTED_LAW = 1

CompensatorGains = namedtuple(
    "CompensatorGains", "enabled law k4 alpha1 alpha2 alpha3 omega1 omega2 eta0 lambda_diag scheme"
)
CompensatorGains.__doc__ = """FTSC parameters: k4 (per joint, K4 = diag(k4)), alpha1..3 > 0 of
eq 34 (the compensator's own, not eq 13's), omega1 > 1, 0 < omega2 < 1, eta0 >= 0 and
Lambda = diag(lambda_diag) of the printed law; scheme: how eq 34 is discretized
(:data:`~fts_control.core.implicit.IMPLICIT_EULER` or ``EXPLICIT_EULER``)."""


@kernel
def saturation_excess(command, saturated_command):
    """dtau = tau - sat(tau) (eq 34)."""
    return command - saturated_command


@kernel(inline=True)
def auxiliary_step_into(eta, excess, surface, error_rate, gains, mu2, dt, next_eta):
    """eta after ``dt`` under the auxiliary system (eq 34), by the configured law and scheme,
    written into ``next_eta``.

    Explicit Euler: eta + dt eta'(eta). Implicit Euler: the decay terms at the new eta
    (:func:`~fts_control.core.implicit.implicit_power_step`), the drive alpha3 dtau and the
    printed law's normalising gain (a decay, >= 0) at the old one: stable for any dt.
    """
    n = eta.shape[0]
    printed = gains.law != DRIVEN_LAW
    norm_squared = 0.0
    for i in range(n):
        norm_squared += eta[i] * eta[i]
    if printed and (norm_squared < gains.eta0**2 or norm_squared == 0.0):
        for i in range(n):
            next_eta[i] = eta[i]  # the printed dead zone: eta' = 0
        return
    normaliser = 0.0
    if printed:
        # |e_i'|^(1 - mu2): the printed e_i'^(1 - mu2) is complex for e_i' < 0.
        coupling = 0.0
        excess_squared = 0.0
        for i in range(n):
            coupling += surface[i] / gains.lambda_diag[i] * np.abs(error_rate[i]) ** (1.0 - mu2) * excess[i]
            excess_squared += excess[i] * excess[i]
        normaliser = (abs(coupling) + 0.5 * gains.alpha3 * (excess_squared + norm_squared)) / norm_squared
    for i in range(n):
        if gains.scheme == EXPLICIT_EULER:
            decay = -gains.alpha1 * sig(eta[i], gains.omega1) - gains.alpha2 * sig(eta[i], gains.omega2)
            if printed:
                rate = -normaliser * eta[i] + decay + gains.alpha3 * excess[i]
            else:
                rate = decay + gains.alpha3 * excess[i]
            next_eta[i] = eta[i] + dt * rate
        else:
            next_eta[i] = implicit_power_step(eta[i] + dt * gains.alpha3 * excess[i], dt, 1.0 + dt * normaliser,
                                              gains.alpha1, gains.omega1, gains.alpha2, gains.omega2, 0.0, 0.0)


@kernel(inline=True)
def compensation_torque_value(nominal_inertia, eta, gains, joint):
    """Entry ``joint`` of tau_sc = -K4 M0(q) eta (eq 35); 0 when the compensator is disabled."""
    if not gains.enabled:
        return 0.0
    total = 0.0
    for j in range(eta.shape[0]):
        total += nominal_inertia[joint, j] * eta[j]
    return -gains.k4[joint] * total
