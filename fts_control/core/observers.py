"""The adaptive fixed-time sliding-mode disturbance observer, AFSMDO (eq 19-23).

The observer's sliding variable is s1 = d - d_hat (eq 21). The paper defines it as s1 = dchi/dt
with chi = dq - q0 (eq 19-20), which needs the joint acceleration; read literally as s1 = chi the
observer is an undamped oscillator. Here s1 is measured once per control period from the
finite-difference acceleration (dq_k - dq_{k-1}) / dt minus the nominal acceleration (eq 20)
predicted over that period with the torque that was applied. See docs/paper-gaps.md.

The comparison observers of controllers 2 and 3 are this observer with the adaptation off
(epsilon4 = 0) and, for the finite-time observer of controller 3, without the high-power term
(epsilon1 = 0).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from .functions import sig
from .jit import kernel
from .models import nominal_free_acceleration

ObserverGains = namedtuple("ObserverGains", "epsilon1 epsilon2 a1 a2 epsilon4 boundary_layer")
ObserverGains.__doc__ = """Gains of eq 22-23: epsilon1, epsilon2 > 0, a1 > 1, 0 < a2 < 1, epsilon4 >= 0.

boundary_layer: 0 for sign(s1) as printed; > 0 replaces sign by the saturation sat(s1 / width)
(a chattering-reduction option, not in the paper).
"""



@kernel
def switching(value, boundary_layer):
    """sign(value), or its boundary-layer approximation sat(value / width) when width > 0
    (scalar or element-wise)."""
    if boundary_layer > 0.0:
        return np.minimum(np.maximum(value / boundary_layer, -1.0), 1.0)
    return np.sign(value)


@kernel(inline=True)
def observer_sliding_variable(measured_acceleration, predicted_acceleration):
    """s1 = ddq - dq0/dt = d - d_hat (eq 19, 21)."""
    return measured_acceleration - predicted_acceleration


@kernel(inline=True)
def disturbance_estimate_rate(s1, epsilon3_estimate, gains):
    """dd_hat/dt = eps1 sig^a1(s1) + eps2 sig^a2(s1) + eps3_hat sign(s1) (eq 22), one joint."""
    return (
        gains.epsilon1 * sig(s1, gains.a1)
        + gains.epsilon2 * sig(s1, gains.a2)
        + epsilon3_estimate * switching(s1, gains.boundary_layer)
    )


@kernel(inline=True)
def epsilon3_rate(s1, gains):
    """deps3_hat/dt = eps4 |s1| (eq 23), one joint."""
    return gains.epsilon4 * np.abs(s1)


@kernel
def observer_update(model, gains, disturbance_estimate, epsilon3_estimate,
                    previous_q, previous_dq, applied_torque, dq, dt):
    """One observer period with the compiled model's nominal acceleration: see
    :func:`observer_update_with_acceleration`."""
    free_acceleration = nominal_free_acceleration(model, previous_q, previous_dq, applied_torque)
    return observer_update_with_acceleration(gains, disturbance_estimate, epsilon3_estimate, free_acceleration,
                                             previous_dq, dq, dt)


@kernel
def observer_update_with_acceleration(gains, disturbance_estimate, epsilon3_estimate, free_acceleration,
                                      previous_dq, dq, dt):
    """One observer period: from M0^-1 (tau - C0 dq - G0) at the state of t_{k-1} under the torque
    applied over [t_{k-1}, t_k] (computed by the caller: :func:`nominal_free_acceleration`, or a
    URDF arm's ABA), the velocity at t_{k-1} and the velocity at t_k, return (d_hat_k, eps3_hat_k,
    s1_k). Explicit Euler on eq 22-23."""
    estimate, epsilon3, s1 = disturbance_estimate.copy(), epsilon3_estimate.copy(), np.empty_like(dq)
    observer_update_into(gains, free_acceleration, previous_dq, dq, dt, estimate, epsilon3, s1)
    return estimate, epsilon3, s1


@kernel(inline=True)
def observer_update_into(gains, free_acceleration, previous_dq, dq, dt, estimate, epsilon3, s1):
    """:func:`observer_update_with_acceleration` in place: advances ``estimate`` (d_hat) and
    ``epsilon3`` (eps3_hat) by one period and writes s1."""
    for j in range(dq.shape[0]):
        predicted = free_acceleration[j] + estimate[j]  # dq0/dt of eq 20
        s1[j] = observer_sliding_variable((dq[j] - previous_dq[j]) / dt, predicted)
        rate = disturbance_estimate_rate(s1[j], epsilon3[j], gains)
        epsilon3[j] = epsilon3[j] + dt * epsilon3_rate(s1[j], gains)
        estimate[j] = estimate[j] + dt * rate
