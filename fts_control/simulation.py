"""The in-process closed loop: the ground truth that the ROS node graph must equal.

One control period k (t_k = k dt), in the order the nodes run it:
1. the plant's state (q_k, dq_k) and the torque applied over [t_{k-1}, t_k] are measured;
2. the observer updates d_hat_k from them (eq 19-23; nothing to update at k = 0);
3. the trajectory gives q_d(t_k), dq_d(t_k), ddq_d(t_k);
4. the controller computes tau_k (eq 41) with d_hat_{k-D}, publishes sat(tau_k) and advances eta
   (eq 34);
5. the plant holds sat(tau_k) over [t_k, t_{k+1}] and integrates with RK4.

D is ``controller.estimate_delay``: 0 is the lockstep order above (the controller waits for
d_hat_k); 1 is the pipelined realtime controller, which receives state k with the observer and
computes at once with the newest estimate it holds, d_hat_{k-1} (0 at k = 0). The observer
updates every step either way.

:func:`simulate` runs this loop as one compiled kernel; :func:`simulate_stepwise` runs the same
kernels through the node-facing objects of :mod:`fts_control.core.components`. Both give
bit-identical arrays (tested).

A URDF arm (model 'urdf', whose M0, C0, G0 and plant are Pinocchio's, in Python) and scenario 3
(whose goal has per-joint parameters) have no compiled loop: :func:`simulate` runs
:func:`simulate_stepwise` for them, the very calls the nodes make.
"""

from __future__ import annotations

import numpy as np

from .core.components import (
    DisturbanceObserver,
    ManipulatorPlant,
    SaturatedController,
    TrajectoryGenerator,
)
from .core.controllers import controller_step
from .core.jit import kernel
from .core.observers import observer_update
from .core.parameters import SystemConfig
from .core.plant import plant_step, true_disturbance
from .core.references import desired_trajectory
from .trace import DIVERGENCE_LIMIT, TRACE_NAMES, Trace


@kernel
def _state_diverged(q, dq, limit):
    for i in range(q.shape[0]):
        if not (abs(q[i]) < limit and abs(dq[i]) < limit):
            return True
    return False


@kernel
def _run_closed_loop(model, scenario, controller, observer, q, dq, epsilon3_initial, dt, substeps,
                     steps, limit, estimate_delay, traces):
    """The loop of the module docstring with D = ``estimate_delay`` (0 or 1); fills ``traces``
    (11, steps, n); returns the diverged step or -1."""
    n = q.shape[0]
    estimate = np.zeros(n)
    previous_estimate = estimate  # d_hat_{k-1}; 0 before k = 0
    epsilon3 = np.full(n, epsilon3_initial)
    eta = np.zeros(n)
    applied = np.zeros(n)
    previous_q = q
    previous_dq = dq
    for k in range(steps):
        t = k * dt
        if _state_diverged(q, dq, limit):
            return k
        if k > 0:
            estimate, epsilon3, _ = observer_update(
                model, observer, estimate, epsilon3, previous_q, previous_dq, applied, dq, dt
            )
        used_estimate = previous_estimate if estimate_delay == 1 else estimate
        desired_q, desired_dq, desired_ddq = desired_trajectory(scenario, t)
        command, applied, surface, next_eta = controller_step(
            model, controller, q, dq, desired_q, desired_dq, desired_ddq, used_estimate, eta, dt
        )
        traces[0, k] = q
        traces[1, k] = dq
        traces[2, k] = desired_q
        traces[3, k] = desired_dq
        traces[4, k] = command
        traces[5, k] = applied
        traces[6, k] = used_estimate
        traces[7, k] = true_disturbance(model, scenario, t, q, dq, applied)
        traces[8, k] = epsilon3
        traces[9, k] = eta
        traces[10, k] = surface
        previous_q = q
        previous_dq = dq
        previous_estimate = estimate
        q, dq = plant_step(model, scenario, t, q, dq, applied, dt, substeps)
        eta = next_eta
    return -1


def _trace_from(config: SystemConfig, traces: np.ndarray, diverged_step: int) -> Trace:
    steps = traces.shape[1]
    trace = Trace(np.arange(steps) * config.control_period, *traces)
    if diverged_step < 0:
        return trace
    last = max(diverged_step - 1, 0)
    trace = trace.truncated(diverged_step)
    trace.diverged_step = diverged_step
    trace.diverged_state = {
        "time_s": diverged_step * config.control_period,
        "last_finite_position": traces[0, last].tolist(),
        "last_finite_velocity": traces[1, last].tolist(),
        "last_command": traces[4, last].tolist(),
    }
    return trace


def estimate_delay(config: SystemConfig) -> int:
    """``controller.estimate_delay``: periods by which the controller's d_hat lags its state."""
    return int(config.values["controller.estimate_delay"])


def simulate(config: SystemConfig) -> Trace:
    """Run the closed loop of ``config`` for ``config.steps`` periods: compiled for the eq 53 arm
    in scenario 1 or 2, else :func:`simulate_stepwise`."""
    if not config.compiled:
        return simulate_stepwise(config)
    n = len(config.joint_names)
    traces = np.zeros((len(TRACE_NAMES), config.steps, n))
    diverged = _run_closed_loop(
        config.model, config.scenario, config.controller, config.observer,
        config.initial_position.copy(), config.initial_velocity.copy(), config.epsilon3_initial,
        config.control_period, config.substeps, config.steps, DIVERGENCE_LIMIT, estimate_delay(config), traces,
    )
    return _trace_from(config, traces, int(diverged))


def simulate_stepwise(config: SystemConfig, steps: int | None = None) -> Trace:
    """The same loop through the node-facing objects, one Python call per component and step."""
    steps = config.steps if steps is None else steps
    delayed = estimate_delay(config) == 1
    plant, observer = ManipulatorPlant(config), DisturbanceObserver(config)
    trajectory, controller = TrajectoryGenerator(config), SaturatedController(config)
    traces = np.zeros((len(TRACE_NAMES), steps, len(config.joint_names)))
    previous_estimate = observer.estimate.copy()  # d_hat_{k-1}; 0 before k = 0
    for k in range(steps):
        q, dq = plant.position, plant.velocity
        if _state_diverged(q, dq, DIVERGENCE_LIMIT):
            return _trace_from(config, traces, k)
        estimate = observer.update(q, dq, plant.applied_torque).copy()
        used_estimate = previous_estimate if delayed else estimate
        desired_q, desired_dq, desired_ddq = trajectory.sample(k)
        out = controller.step(q, dq, desired_q, desired_dq, desired_ddq, used_estimate)
        truth = plant.lumped_disturbance(plant.time, q, dq, out.saturated)
        traces[:, k] = (q, dq, desired_q, desired_dq, out.command, out.saturated, used_estimate, truth,
                        observer.epsilon3, out.eta, out.surface)
        previous_estimate = estimate
        plant.apply(out.saturated)
    return _trace_from(config, traces, -1)
