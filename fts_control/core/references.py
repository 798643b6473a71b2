"""Desired trajectories and external disturbances: the two scenarios of Section 5, and a goal for any n.

Scenario 1: q_d = [sin 3t, cos 3t], tau_d,i = 1 + 0.5 sin(2 pi t).
Scenario 2 (eq 62, after ref. [31]): exponential approach to 1.25 rad, tau_d with a 100 Hz part.
Scenarios 1 and 2 are the paper's and have two joints.
Scenario 3 (not in the paper): a sinusoid per joint, q_d,i = o_i + A_i sin(w_i t + phi_i) with
w_i = 2 pi f_i, for any number of joints; its tau_d is scenario 1's on every joint.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from .jit import kernel

SINUSOIDS_PER_JOINT = 3
SCENARIOS = (1, 2, SINUSOIDS_PER_JOINT)
TWO_JOINT_SCENARIOS = (1, 2)  # the paper's: q_d and tau_d of two joints

DisturbanceShape = namedtuple("DisturbanceShape", "amplitude frequency")
DisturbanceShape.__doc__ = """How the plant's tau_d departs from the scenario's (not in the paper): amplitude a >= 0 and
frequency f > 0 scale it as a tau_d(f t), every frequency of tau_d times f. a = f = 1 is the
scenario's tau_d as printed (:data:`PRINTED_DISTURBANCE`)."""
PRINTED_DISTURBANCE = DisturbanceShape(1.0, 1.0)

JointSinusoids = namedtuple("JointSinusoids", "offset amplitude angular_frequency phase")
JointSinusoids.__doc__ = """Scenario 3's goal, one entry per joint: q_d = offset + amplitude sin(angular_frequency t + phase)
[rad, rad, rad/s, rad]."""


@kernel
def desired_trajectory(scenario, t):
    """(q_d, dq_d, ddq_d) of scenario 1 or 2 at time t [s], in rad, rad/s, rad/s^2."""
    position = np.empty(2)
    velocity = np.empty(2)
    acceleration = np.empty(2)
    desired_trajectory_into(scenario, t, position, velocity, acceleration)
    return position, velocity, acceleration


@kernel(inline=True)
def desired_trajectory_into(scenario, t, position, velocity, acceleration):
    """:func:`desired_trajectory` written into the three arrays."""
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


@kernel
def joint_sinusoids(offset, amplitude, angular_frequency, phase, t):
    """(q_d, dq_d, ddq_d) of scenario 3 at time t [s]: q_d = o + A sin(w t + phi), with its exact
    derivatives A w cos(w t + phi) and -A w^2 sin(w t + phi); one entry per joint."""
    n = offset.shape[0]
    position = np.empty(n)
    velocity = np.empty(n)
    acceleration = np.empty(n)
    joint_sinusoids_into(offset, amplitude, angular_frequency, phase, t, position, velocity, acceleration)
    return position, velocity, acceleration


@kernel(inline=True)
def joint_sinusoids_into(offset, amplitude, angular_frequency, phase, t, position, velocity, acceleration):
    """:func:`joint_sinusoids` written into the three arrays."""
    for i in range(offset.shape[0]):
        angle = angular_frequency[i] * t + phase[i]
        sine, cosine = math.sin(angle), math.cos(angle)
        position[i] = offset[i] + amplitude[i] * sine
        velocity[i] = amplitude[i] * angular_frequency[i] * cosine
        acceleration[i] = -amplitude[i] * angular_frequency[i] ** 2 * sine


@kernel
def external_disturbance(scenario, t):
    """tau_d(t) of scenario 1 or 2 in N m."""
    torque = np.empty(2)
    external_disturbance_into(scenario, t, torque)
    return torque


@kernel(inline=True)
def external_disturbance_into(scenario, t, torque):
    """:func:`external_disturbance` written into ``torque`` (the plant's RK4 stages call it)."""
    if scenario == 1 or scenario == SINUSOIDS_PER_JOINT:  # scenario 3: scenario 1's tau_d on every joint
        value = 1.0 + 0.5 * math.sin(2 * math.pi * t)
        for i in range(torque.shape[0]):
            torque[i] = value
    else:  # eq 62
        fast = 0.5 * math.sin(200 * math.pi * t)
        torque[0] = 2.0 * math.sin(t) + fast
        torque[1] = math.cos(2.0 * t) + fast


@kernel(inline=True)
def shaped_disturbance_into(scenario, shape, t, torque):
    """a tau_d(f t) (:class:`DisturbanceShape`) written into ``torque``: the scenario's tau_d at
    a = f = 1, bit for bit."""
    external_disturbance_into(scenario, shape.frequency * t, torque)
    for i in range(torque.shape[0]):
        torque[i] = shape.amplitude * torque[i]


@kernel
def shaped_disturbance(scenario, shape, t, n):
    """a tau_d(f t) in N m for n joints (:func:`shaped_disturbance_into`)."""
    torque = np.empty(n)
    shaped_disturbance_into(scenario, shape, t, torque)
    return torque
