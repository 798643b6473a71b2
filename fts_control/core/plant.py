"""The simulated plant: the true arm (eq 16) under a zero-order-held, saturated torque plus tau_d."""

from __future__ import annotations

import numpy as np

from .jit import kernel
from .models import dynamics_workspace, forward_dynamics, forward_dynamics_into, lumped_disturbance
from .references import external_disturbance, external_disturbance_into

# Classical RK4: where each stage is evaluated (fraction of h) and how the stages are weighted.
_STAGE_OFFSET = (0.0, 0.5, 0.5, 1.0)
_STAGE_WEIGHT = (1.0, 2.0, 2.0, 1.0)


@kernel
def plant_acceleration(model, scenario, t, q, dq, applied_torque):
    """ddq of the true plant at time t with the applied torque and the scenario's tau_d(t)."""
    return forward_dynamics(model, q, dq, applied_torque + external_disturbance(scenario, t))


@kernel
def true_disturbance(model, scenario, t, q, dq, applied_torque):
    """d of eq 18 at time t: the lumped disturbance the observer estimates, from the true
    plant's acceleration under the applied torque (what a run logs beside d_hat)."""
    return lumped_disturbance(model, q, dq, plant_acceleration(model, scenario, t, q, dq, applied_torque),
                              applied_torque)


@kernel
def plant_step(model, scenario, t, q, dq, applied_torque, dt, substeps):
    """Advance (q, dq) from t to t + dt with classical RK4 in ``substeps`` equal steps, holding
    ``applied_torque`` and adding the scenario's tau_d(t) at every stage.

    Written with preallocated scratch arrays: 16 dynamics evaluations a period are the
    simulator's hot path.
    """
    n = q.shape[0]
    workspace = dynamics_workspace(n)
    q, dq = q.copy(), dq.copy()
    stage_q, stage_dq, torque, disturbance = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    velocity_slopes, acceleration_slopes = np.empty((4, n)), np.empty((4, n))
    h = dt / substeps
    for i in range(substeps):
        ts = t + i * h
        for stage in range(4):
            step = _STAGE_OFFSET[stage] * h
            for j in range(n):
                if stage == 0:
                    stage_q[j], stage_dq[j] = q[j], dq[j]
                else:
                    stage_q[j] = q[j] + step * velocity_slopes[stage - 1, j]
                    stage_dq[j] = dq[j] + step * acceleration_slopes[stage - 1, j]
                velocity_slopes[stage, j] = stage_dq[j]
            external_disturbance_into(scenario, ts + step, disturbance)
            for j in range(n):
                torque[j] = applied_torque[j] + disturbance[j]
            forward_dynamics_into(model, stage_q, stage_dq, torque, workspace, acceleration_slopes[stage])
        for j in range(n):
            q_rate = 0.0
            dq_rate = 0.0
            for stage in range(4):
                q_rate += _STAGE_WEIGHT[stage] * velocity_slopes[stage, j]
                dq_rate += _STAGE_WEIGHT[stage] * acceleration_slopes[stage, j]
            q[j] += (h / 6.0) * q_rate
            dq[j] += (h / 6.0) * dq_rate
    return q, dq
