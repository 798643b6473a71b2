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
from .linalg import matvec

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


@kernel
def auxiliary_rate(eta, excess, surface, error_rate, gains, mu2):
    """d eta / dt of the auxiliary system (eq 34), by the configured law."""
    decay = -gains.alpha1 * sig(eta, gains.omega1) - gains.alpha2 * sig(eta, gains.omega2)
    if gains.law == DRIVEN_LAW:
        return decay + gains.alpha3 * excess
    norm_squared = np.sum(eta * eta)
    if norm_squared < gains.eta0**2 or norm_squared == 0.0:
        return np.zeros_like(eta)
    # |e_i'|^(1 - mu2): the printed e_i'^(1 - mu2) is complex for e_i' < 0.
    coupling = abs(np.sum(surface / gains.lambda_diag * np.abs(error_rate) ** (1.0 - mu2) * excess))
    normaliser = (coupling + 0.5 * gains.alpha3 * (np.sum(excess * excess) + norm_squared)) / norm_squared
    return -normaliser * eta + decay + gains.alpha3 * excess


@kernel
def compensation_torque(nominal_inertia, eta, gains):
    """tau_sc = -K4 M0(q) eta (eq 35); zero when the compensator is disabled."""
    if not gains.enabled:
        return np.zeros_like(eta)
    return -gains.k4 * matvec(nominal_inertia, eta)
