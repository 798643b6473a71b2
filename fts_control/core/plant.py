"""The simulated plant: the true arm (eq 16) under a zero-order-held, saturated torque plus tau_d."""

from __future__ import annotations

import numpy as np

from .jit import kernel
from .models import (dynamics_workspace, forward_dynamics, forward_dynamics_into, lumped_disturbance,
                     two_joint_forward_dynamics)
from .references import PRINTED_DISTURBANCE, shaped_disturbance, shaped_disturbance_into

# Classical RK4: where each stage is evaluated (fraction of h) and how the stages are weighted.
_STAGE_OFFSET = (0.0, 0.5, 0.5, 1.0)
_STAGE_WEIGHT = (1.0, 2.0, 2.0, 1.0)


@kernel
def plant_acceleration(model, scenario, disturbance, t, q, dq, applied_torque):
    """ddq of the true plant at time t with the applied torque and the scenario's tau_d(t),
    shaped by ``disturbance`` (:class:`~fts_control.core.references.DisturbanceShape`)."""
    return forward_dynamics(model, q, dq, applied_torque + shaped_disturbance(scenario, disturbance, t, q.shape[0]))


@kernel
def true_disturbance(model, scenario, disturbance, t, q, dq, applied_torque):
    """d of eq 18 at time t: the lumped disturbance the observer estimates, from the true
    plant's acceleration under the applied torque (what a run logs beside d_hat)."""
    return lumped_disturbance(model, q, dq, plant_acceleration(model, scenario, disturbance, t, q, dq, applied_torque),
                              applied_torque)


@kernel
def plant_step(model, scenario, t, q, dq, applied_torque, dt, substeps):
    """Advance (q, dq) from t to t + dt with classical RK4 in ``substeps`` equal steps, holding
    ``applied_torque`` and adding the scenario's tau_d(t) as printed at every stage."""
    return disturbed_plant_step(model, scenario, PRINTED_DISTURBANCE, t, q, dq, applied_torque, dt, substeps)


@kernel
def disturbed_plant_step(model, scenario, disturbance, t, q, dq, applied_torque, dt, substeps):
    """:func:`plant_step` with the scenario's tau_d shaped by ``disturbance``
    (:class:`~fts_control.core.references.DisturbanceShape`; :func:`plant_step_into`)."""
    n = q.shape[0]
    next_q, next_dq = np.empty(n), np.empty(n)
    plant_step_into(model, scenario, disturbance, t, q, dq, applied_torque, dt, substeps, plant_workspace(n), next_q,
                    next_dq, np.empty(n))
    return next_q, next_dq


@kernel
def plant_workspace(n):
    """Scratch arrays of :func:`plant_step_into`: those of forward_dynamics_into, the stage state,
    torque and tau_d, and the stages' slopes (4, n)."""
    return (dynamics_workspace(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty((4, n)),
            np.empty((4, n)))


@kernel(inline=True)
def plant_step_into(model, scenario, disturbance, t, q, dq, applied_torque, dt, substeps, workspace, next_q, next_dq,
                    initial_acceleration):
    """:func:`plant_step` written into ``next_q``, ``next_dq`` (which may not be ``q``, ``dq``),
    with the scratch arrays of :func:`plant_workspace` and tau_d shaped by ``disturbance``; also
    writes the true ddq at (t, q, dq) under the applied torque and tau_d(t), the first RK4 stage,
    into ``initial_acceleration``.

    At n = 2 (the eq 53 arm) :func:`_two_joint_rk4_into` runs the same operations in the same
    order on scalars (the same bits)."""
    n = q.shape[0]
    if n == 2:
        _two_joint_rk4_into(model, scenario, disturbance, t, q, dq, applied_torque, dt, substeps, workspace[4], next_q,
                            next_dq, initial_acceleration)
        return
    dynamics, stage_q, stage_dq, torque, stage_disturbance, velocity_slopes, acceleration_slopes = workspace
    for j in range(n):
        next_q[j], next_dq[j] = q[j], dq[j]
    h = dt / substeps
    shaped_disturbance_into(scenario, disturbance, t, stage_disturbance)
    for i in range(substeps):
        for stage in range(4):
            step = _STAGE_OFFSET[stage] * h
            for j in range(n):
                if stage == 0:
                    stage_q[j], stage_dq[j] = next_q[j], next_dq[j]
                else:
                    stage_q[j] = next_q[j] + step * velocity_slopes[stage - 1, j]
                    stage_dq[j] = next_dq[j] + step * acceleration_slopes[stage - 1, j]
                velocity_slopes[stage, j] = stage_dq[j]
            # tau_d at t + (i + offset) h: stage 2 is at stage 1's time, and stage 3 at the next
            # substep's start, whose stage 0 keeps it
            if stage == 1 or stage == 3:
                shaped_disturbance_into(scenario, disturbance, t + (i + _STAGE_OFFSET[stage]) * h, stage_disturbance)
            for j in range(n):
                torque[j] = applied_torque[j] + stage_disturbance[j]
            forward_dynamics_into(model, stage_q, stage_dq, torque, dynamics, acceleration_slopes[stage])
        if i == 0:
            for j in range(n):
                initial_acceleration[j] = acceleration_slopes[0, j]
        for j in range(n):
            q_rate = 0.0
            dq_rate = 0.0
            for stage in range(4):
                q_rate += _STAGE_WEIGHT[stage] * velocity_slopes[stage, j]
                dq_rate += _STAGE_WEIGHT[stage] * acceleration_slopes[stage, j]
            next_q[j] += (h / 6.0) * q_rate
            next_dq[j] += (h / 6.0) * dq_rate


@kernel(inline=True)
def _two_joint_rk4_into(model, scenario, disturbance, t, q, dq, applied_torque, dt, substeps, stage_disturbance,
                        next_q, next_dq, initial_acceleration):
    """:func:`plant_step_into` of a two-joint arm with the stage states and slopes in registers
    (:func:`~fts_control.core.models.two_joint_forward_dynamics`), not in the workspace's arrays,
    whose stores and loads each stage waited on: the loops' operations in their order, so their
    bits. tau_d is written into ``stage_disturbance`` as there."""
    q0, q1, dq0, dq1 = q[0], q[1], dq[0], dq[1]
    h = dt / substeps
    half = _STAGE_OFFSET[1] * h
    shaped_disturbance_into(scenario, disturbance, t, stage_disturbance)
    for i in range(substeps):
        a0, a1 = two_joint_forward_dynamics(model, q0, q1, dq0, dq1, applied_torque[0] + stage_disturbance[0],
                                            applied_torque[1] + stage_disturbance[1])
        if i == 0:
            initial_acceleration[0], initial_acceleration[1] = a0, a1
        shaped_disturbance_into(scenario, disturbance, t + (i + _STAGE_OFFSET[1]) * h, stage_disturbance)
        torque0, torque1 = applied_torque[0] + stage_disturbance[0], applied_torque[1] + stage_disturbance[1]
        v10, v11 = dq0 + half * a0, dq1 + half * a1
        b0, b1 = two_joint_forward_dynamics(model, q0 + half * dq0, q1 + half * dq1, v10, v11, torque0, torque1)
        v20, v21 = dq0 + half * b0, dq1 + half * b1
        c0, c1 = two_joint_forward_dynamics(model, q0 + half * v10, q1 + half * v11, v20, v21, torque0, torque1)
        shaped_disturbance_into(scenario, disturbance, t + (i + _STAGE_OFFSET[3]) * h, stage_disturbance)
        full = _STAGE_OFFSET[3] * h
        v30, v31 = dq0 + full * c0, dq1 + full * c1
        e0, e1 = two_joint_forward_dynamics(model, q0 + full * v20, q1 + full * v21, v30, v31,
                                            applied_torque[0] + stage_disturbance[0],
                                            applied_torque[1] + stage_disturbance[1])
        weights = _STAGE_WEIGHT
        q0 += (h / 6.0) * ((((0.0 + weights[0] * dq0) + weights[1] * v10) + weights[2] * v20) + weights[3] * v30)
        q1 += (h / 6.0) * ((((0.0 + weights[0] * dq1) + weights[1] * v11) + weights[2] * v21) + weights[3] * v31)
        dq0 += (h / 6.0) * ((((0.0 + weights[0] * a0) + weights[1] * b0) + weights[2] * c0) + weights[3] * e0)
        dq1 += (h / 6.0) * ((((0.0 + weights[0] * a1) + weights[1] * b1) + weights[2] * c1) + weights[3] * e1)
    next_q[0], next_q[1], next_dq[0], next_dq[1] = q0, q1, dq0, dq1
