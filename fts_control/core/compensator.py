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
from .jit import kernel

DRIVEN_LAW = 0
PRINTED_LAW = 1

CompensatorGains = namedtuple(
    "CompensatorGains", "enabled law k4 alpha1 alpha2 alpha3 omega1 omega2 eta0 lambda_diag"
)
CompensatorGains.__doc__ = """FTSC parameters: k4 (per joint, K4 = diag(k4)), alpha1..3 > 0 of
eq 34 (the compensator's own, not eq 13's), omega1 > 1, 0 < omega2 < 1, eta0 >= 0 and
Lambda = diag(lambda_diag) of the printed law."""


@kernel
def saturation_excess(command, saturated_command):
    """dtau = tau - sat(tau) (eq 34)."""
    return command - saturated_command


@kernel(inline=True)
def auxiliary_rate_into(eta, excess, surface, error_rate, gains, mu2, rate):
    """d eta / dt of the auxiliary system (eq 34), by the configured law, written into ``rate``."""
    n = eta.shape[0]
    printed = gains.law != DRIVEN_LAW
    norm_squared = 0.0
    for i in range(n):
        norm_squared += eta[i] * eta[i]
    if printed and (norm_squared < gains.eta0**2 or norm_squared == 0.0):
        for i in range(n):
            rate[i] = 0.0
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
        decay = -gains.alpha1 * sig(eta[i], gains.omega1) - gains.alpha2 * sig(eta[i], gains.omega2)
        if printed:
            rate[i] = -normaliser * eta[i] + decay + gains.alpha3 * excess[i]
        else:
            rate[i] = decay + gains.alpha3 * excess[i]


@kernel(inline=True)
def compensation_torque_value(nominal_inertia, eta, gains, joint):
    """Entry ``joint`` of tau_sc = -K4 M0(q) eta (eq 35); 0 when the compensator is disabled."""
    if not gains.enabled:
        return 0.0
    total = 0.0
    for j in range(eta.shape[0]):
        total += nominal_inertia[joint, j] * eta[j]
    return -gains.k4[joint] * total
