"""Desired trajectories and external disturbances of the two scenarios of Section 5.

Scenario 1: q_d = [sin 3t, cos 3t], tau_d,i = 1 + 0.5 sin(2 pi t).
Scenario 2 (eq 62, after ref. [31]): exponential approach to 1.25 rad, tau_d with a 100 Hz part.
Each kernel returns arrays for the two joints of the benchmark arm.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import kernel

SCENARIOS = (1, 2)


@kernel
def desired_trajectory(scenario, t):
    """(q_d, dq_d, ddq_d) at time t [s], in rad, rad/s, rad/s^2."""
    position = np.empty(2)
    velocity = np.empty(2)
    acceleration = np.empty(2)
    if scenario == 1:
        position[0], velocity[0], acceleration[0] = math.sin(3 * t), 3 * math.cos(3 * t), -9 * math.sin(3 * t)
        position[1], velocity[1], acceleration[1] = math.cos(3 * t), -3 * math.sin(3 * t), -9 * math.cos(3 * t)
    else:  # eq 62
        slow, fast = math.exp(-t), math.exp(-4 * t)
        position[0] = 1.25 - 1.4 * slow + 0.35 * fast
        velocity[0] = 1.4 * slow - 1.4 * fast
        acceleration[0] = -1.4 * slow + 5.6 * fast
        position[1] = 1.25 + slow - 0.25 * fast
        velocity[1] = -slow + fast
        acceleration[1] = slow - 4.0 * fast
    return position, velocity, acceleration


@kernel
def external_disturbance(scenario, t):
    """tau_d(t) in N m."""
    torque = np.empty(2)
    external_disturbance_into(scenario, t, torque)
    return torque


@kernel(inline=True)
def external_disturbance_into(scenario, t, torque):
    """:func:`external_disturbance` written into ``torque`` (the plant's RK4 stages call it)."""
    if scenario == 1:
        torque[0] = 1.0 + 0.5 * math.sin(2 * math.pi * t)
        torque[1] = 1.0 + 0.5 * math.sin(2 * math.pi * t)
    else:  # eq 62
        torque[0] = 2.0 * math.sin(t) + 0.5 * math.sin(200 * math.pi * t)
        torque[1] = math.cos(2.0 * t) + 0.5 * math.sin(200 * math.pi * t)
