"""The simulated plant: the true arm (eq 16) under a zero-order-held, saturated torque plus tau_d."""

from __future__ import annotations

from .jit import kernel
from .models import forward_dynamics
from .references import external_disturbance


@kernel
def plant_acceleration(model, scenario, t, q, dq, applied_torque):
    """ddq of the true plant at time t with the applied torque and the scenario's tau_d(t)."""
    return forward_dynamics(model, q, dq, applied_torque + external_disturbance(scenario, t))


@kernel
def plant_step(model, scenario, t, q, dq, applied_torque, dt, substeps):
    """Advance (q, dq) from t to t + dt with classical RK4 in ``substeps`` equal steps."""
    h = dt / substeps
    for i in range(substeps):
        ts = t + i * h
        k1v = plant_acceleration(model, scenario, ts, q, dq, applied_torque)
        k1q = dq
        k2v = plant_acceleration(model, scenario, ts + 0.5 * h, q + 0.5 * h * k1q, dq + 0.5 * h * k1v, applied_torque)
        k2q = dq + 0.5 * h * k1v
        k3v = plant_acceleration(model, scenario, ts + 0.5 * h, q + 0.5 * h * k2q, dq + 0.5 * h * k2v, applied_torque)
        k3q = dq + 0.5 * h * k2v
        k4v = plant_acceleration(model, scenario, ts + h, q + h * k3q, dq + h * k3v, applied_torque)
        k4q = dq + h * k3v
        q = q + (h / 6.0) * (k1q + 2.0 * k2q + 2.0 * k3q + k4q)
        dq = dq + (h / 6.0) * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
    return q, dq
