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
bit-identical arrays (tested). The compiled loop allocates its arrays once per run and none per
period, and counts no references in its periods (:func:`_closed_loop_periods`).
:func:`compiled_outcome` runs it without recording a trace and returns what
:func:`fts_control.analysis.summary.run_summary` would read from one (the Monte Carlo runs).

A URDF arm (model 'urdf', whose M0, C0, G0 and plant are Pinocchio's, called from Python) has
its own loop, :func:`fts_control.simulation.urdf_loop.simulate_urdf`: the Pinocchio calls with
a few compiled kernels between them, giving :func:`simulate_stepwise`'s trace bit for bit
(tested). Scenario 3 on the eq 53 arm (whose goal has per-joint parameters) has no compiled
loop: :func:`simulate` runs :func:`simulate_stepwise` for it, the very calls the nodes make.
"""

from __future__ import annotations

import numpy as np

from ..core.components import (
    DisturbanceObserver,
    ManipulatorPlant,
    SaturatedController,
    TrajectoryGenerator,
)
from ..core.controllers import controller_step_into, controller_workspace
from ..core.functions import surface_alphas
from ..core.jit import kernel
from ..core.models import nominal_arm_terms_into, nominal_free_acceleration_into, nominal_terms_into
from ..core.observers import implausible_estimate_joint, observer_update_into, restart_observer_into
from ..core.parameters import SystemConfig
from ..core.plant import plant_step_into, plant_workspace
from ..core.references import desired_trajectory_into
from .driver_sampling import simulate_sampled
from .trace import DIVERGENCE_LIMIT, TRACE_NAMES, Outcome, Trace

# Rows of the running outcome (n joints each) that the compiled loop accumulates for
# :func:`compiled_outcome`: sum |e| (eq 57), sum |sat(tau)| (eq 59), sum |sat(tau_k) - sat(tau_{k-1})|
# (eq 61), max |sat(tau)|, the last step with |e| > settling band (-1: none), |e| at the last step and the
# observer's restarts on an implausible estimate of that joint.
OUTCOME_ROWS = ("error_sum", "torque_sum", "torque_change_sum", "torque_peak", "last_outside_band", "final_error",
                "observer_restarts")


@kernel(inline=True)
def _state_diverged(q, dq, limit):
    for i in range(q.shape[0]):
        if not (abs(q[i]) < limit and abs(dq[i]) < limit):
            return True
    return False


@kernel(inline=True)
def _accumulate_outcome(outcome, k, q, desired_q, applied, previous_applied, band):
    """Add step k's |e| = |q - q_d| and |sat(tau)| to the running outcome (rows:
    :data:`OUTCOME_ROWS`), in the order numpy's column sums in :mod:`fts_control.analysis.metrics` add
    them (row after row)."""
    for j in range(q.shape[0]):
        magnitude, torque = abs(q[j] - desired_q[j]), abs(applied[j])
        if k == 0:
            outcome[0, j], outcome[1, j], outcome[2, j], outcome[3, j], outcome[4, j] = magnitude, torque, 0.0, torque, -1.0
        else:
            outcome[0, j] += magnitude
            outcome[1, j] += torque
            change = abs(applied[j] - previous_applied[j])
            outcome[2, j] = change if k == 1 else outcome[2, j] + change
            outcome[3, j] = max(outcome[3, j], torque)
        if magnitude > band:
            outcome[4, j] = k
        outcome[5, j] = magnitude


@kernel(nogil=True)
def _run_closed_loop(model, scenario, disturbance, controller, observer, initial_q, initial_dq, epsilon3_initial, dt,
                     substeps, steps, limit, estimate_delay, band, noise, traces, outcome):
    """The loop of the module docstring with D = ``estimate_delay`` (0 or 1) and the measurement
    ``noise`` of :func:`measurement_noise` ((steps, 2, n), or no steps for none); fills ``traces``
    (11, steps, n), or nothing if it has no steps, and ``outcome`` (:data:`OUTCOME_ROWS`, n);
    returns the diverged step or -1. Allocates the run's arrays and runs :func:`_closed_loop_periods`."""
    n = initial_q.shape[0]
    square = (n, n)
    state = (initial_q.copy(), initial_dq.copy(), np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n),
             np.zeros(n), np.zeros(n), np.full(n, epsilon3_initial), np.zeros(n), np.empty(n))
    signals = (np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n),
               np.empty(n), np.empty(n), np.empty(n), np.empty(n))
    terms = (np.empty(square), np.empty(square), np.empty(n), np.empty(square), np.empty(square), np.empty(n))
    workspaces = ((np.empty(n), np.empty(square), np.empty(n)), controller_workspace(n), plant_workspace(n),
                  surface_alphas(controller.surface.delta))
    return _closed_loop_periods(model, scenario, disturbance, controller, observer, epsilon3_initial, dt, substeps,
                                steps, limit, estimate_delay, band, noise, state, signals, terms, workspaces, traces,
                                outcome)


@kernel(allocation_free=True)
def _closed_loop_periods(model, scenario, disturbance, controller, observer, epsilon3_initial, dt, substeps, steps, limit,
                         estimate_delay, band, noise, state, signals, terms, workspaces, traces, outcome):
    """The periods of :func:`_run_closed_loop`, in the arrays it allocated: a period allocates
    nothing and counts no references.

    Each quantity is computed once per period with the operations of the node-facing kernels, so
    the results are theirs bit for bit: the nominal M, C, G at the measured (q_k, dq_k) give M0,
    C0, G0 for
    the controller, then M0^-1 (sat(tau_k) - C0 dq_k - G0) for the observer's next update (eq
    20) and, without noise, for the logged true d (eq 18) too; the true ddq at (t_k, q_k, dq_k)
    is the plant's first RK4 stage.
    """
    (q, dq, next_q, next_dq, measured_q, measured_dq, previous_dq, estimate, previous_estimate, epsilon3, eta,
     next_eta) = state
    (command, applied, previous_applied, surface, desired_q, desired_dq, desired_ddq, free_acceleration,
     true_free_acceleration, true_acceleration, s1) = signals
    inertia, coriolis, gravity, nominal_inertia, nominal_coriolis, nominal_gravity = terms
    solve_workspace, control_workspace, integration_workspace, alphas = workspaces
    n = q.shape[0]
    record, noisy = traces.shape[1] > 0, noise.shape[0] > 0
    for k in range(steps):
        t = k * dt
        if _state_diverged(q, dq, limit):
            return k
        if noisy:  # what the observer and the controller receive
            for j in range(n):
                measured_q[j] = q[j] + noise[k, 0, j]
                measured_dq[j] = dq[j] + noise[k, 1, j]
        seen_q = measured_q if noisy else q
        seen_dq = measured_dq if noisy else dq
        for j in range(n):
            previous_estimate[j] = estimate[j]  # d_hat_{k-1}; 0 before k = 0
        nominal_arm_terms_into(model, seen_q, seen_dq, inertia, coriolis, gravity)
        nominal_terms_into(model, inertia, coriolis, gravity, nominal_inertia, nominal_coriolis, nominal_gravity)
        if k > 0:  # free_acceleration is M0^-1 (sat(tau_{k-1}) - C0 dq_{k-1} - G0) at (q_{k-1}, dq_{k-1}) seen
            observer_update_into(observer, free_acceleration, previous_dq, seen_dq, dt, estimate, epsilon3, s1)
            faulty = implausible_estimate_joint(nominal_inertia, estimate, controller.torque_limit,
                                                observer.estimate_limit)
            if faulty >= 0:
                restart_observer_into(estimate, epsilon3, s1, epsilon3_initial)
                outcome[6, faulty] += 1.0
        used_estimate = previous_estimate if estimate_delay == 1 else estimate
        desired_trajectory_into(scenario, t, desired_q, desired_dq, desired_ddq)
        controller_step_into(controller, alphas, nominal_inertia, nominal_coriolis, nominal_gravity, seen_q, seen_dq,
                             desired_q, desired_dq, desired_ddq, used_estimate, eta, dt, control_workspace,
                             command, applied, surface, next_eta)
        nominal_free_acceleration_into(nominal_inertia, nominal_coriolis, nominal_gravity, seen_dq, applied,
                                       solve_workspace, free_acceleration)
        if noisy and record:  # d of eq 18 is the true state's
            nominal_arm_terms_into(model, q, dq, inertia, coriolis, gravity)
            nominal_terms_into(model, inertia, coriolis, gravity, nominal_inertia, nominal_coriolis, nominal_gravity)
            nominal_free_acceleration_into(nominal_inertia, nominal_coriolis, nominal_gravity, dq, applied,
                                           solve_workspace, true_free_acceleration)
        plant_step_into(model, scenario, disturbance, t, q, dq, applied, dt, substeps, integration_workspace, next_q,
                        next_dq, true_acceleration)
        _accumulate_outcome(outcome, k, q, desired_q, applied, previous_applied, band)
        if record:
            true_free = true_free_acceleration if noisy else free_acceleration
            for j in range(n):
                traces[0, k, j] = q[j]
                traces[1, k, j] = dq[j]
                traces[2, k, j] = desired_q[j]
                traces[3, k, j] = desired_dq[j]
                traces[4, k, j] = command[j]
                traces[5, k, j] = applied[j]
                traces[6, k, j] = used_estimate[j]
                traces[7, k, j] = true_acceleration[j] - true_free[j]  # d of eq 18
                traces[8, k, j] = epsilon3[j]
                traces[9, k, j] = eta[j]
                traces[10, k, j] = surface[j]
        for j in range(n):
            previous_dq[j] = seen_dq[j]
            previous_applied[j] = applied[j]
            eta[j] = next_eta[j]
        q, next_q = next_q, q
        dq, next_dq = next_dq, dq
    return -1


def measurement_noise(config: SystemConfig, steps: int | None = None) -> np.ndarray | None:
    """The noise on the measured (q, dq) of each step, (steps, 2, n) [rad, rad/s]: white Gaussian
    with standard deviations noise.position_std and noise.velocity_std, drawn from
    ``numpy.random.default_rng(noise.seed)`` (step k's the same for any run length); None
    without noise."""
    values = config.values
    deviations = (values["noise.position_std"], values["noise.velocity_std"])
    if deviations == (0.0, 0.0):
        return None
    steps = config.steps if steps is None else steps
    noise = np.random.default_rng(values["noise.seed"]).standard_normal((steps, 2, len(config.joint_names)))
    noise[:, 0] *= deviations[0]
    noise[:, 1] *= deviations[1]
    return noise


def _trace_from(config: SystemConfig, traces: np.ndarray, diverged_step: int, observer_restarts: int) -> Trace:
    return Trace.from_rows(np.arange(traces.shape[1]) * config.control_period, traces, diverged_step,
                           observer_restarts=observer_restarts)


def estimate_delay(config: SystemConfig) -> int:
    """``controller.estimate_delay``: periods by which the controller's d_hat lags its state."""
    return int(config.values["controller.estimate_delay"])


def _compiled_run(config: SystemConfig, traces: np.ndarray) -> tuple[int, np.ndarray]:
    """Run the compiled loop of ``config``, filling ``traces`` (or nothing, with 0 steps): (the
    diverged step or -1, the outcome rows of :data:`OUTCOME_ROWS`)."""
    n = len(config.joint_names)
    outcome = np.zeros((len(OUTCOME_ROWS), n))
    noise = measurement_noise(config)
    diverged = _run_closed_loop(
        config.model, config.scenario, config.disturbance, config.controller, config.observer,
        config.initial_position, config.initial_velocity, config.epsilon3_initial,
        config.control_period, config.substeps, config.steps, DIVERGENCE_LIMIT, estimate_delay(config),
        float(config.values["metrics.settling_band"]), np.zeros((0, 2, n)) if noise is None else noise, traces, outcome,
    )
    return int(diverged), outcome


def _restarts(outcome: np.ndarray) -> int:
    """The observer's restarts in the outcome rows of a compiled run."""
    return int(outcome[OUTCOME_ROWS.index("observer_restarts")].sum())


def simulate(config: SystemConfig) -> Trace:
    """Run the closed loop of ``config`` for ``config.steps`` periods: compiled for the eq 53 arm
    in scenario 1 or 2; for a URDF arm :func:`fts_control.simulation.urdf_loop.simulate_urdf`
    (Pinocchio's calls and compiled kernels between them); else :func:`simulate_stepwise`; with
    sampling.* a driver's sampling (:func:`fts_control.simulation.driver_sampling.simulate_sampled`)."""
    if config.sampled:
        return simulate_sampled(config)
    if config.arm is not None:
        from .urdf_loop import simulate_urdf  # which imports this module

        return simulate_urdf(config)
    if not config.compiled:
        return simulate_stepwise(config)
    traces = np.zeros((len(TRACE_NAMES), config.steps, len(config.joint_names)))
    diverged, outcome = _compiled_run(config, traces)
    return _trace_from(config, traces, diverged, _restarts(outcome))


def compiled_outcome(config: SystemConfig) -> Outcome:
    """The compiled loop's run reduced to its :class:`Outcome` with no trace recorded, equal to
    what :func:`fts_control.analysis.summary.run_summary` computes from :func:`simulate`'s trace
    (tested). Only for ``config.compiled``; :func:`fts_control.analysis.summary.simulate_outcome`
    takes any configuration."""
    if not config.compiled:
        raise ValueError("compiled_outcome: this configuration has no compiled loop (a URDF arm or scenario 3)")
    steps, dt = config.steps, config.control_period
    diverged, outcome = _compiled_run(config, np.zeros((len(TRACE_NAMES), 0, len(config.joint_names))))
    if diverged >= 0:
        return Outcome(steps, diverged, None, None, None, None, _restarts(outcome))
    rows = dict(zip(OUTCOME_ROWS, outcome))
    # The time after the last step outside the band, as fts_control.analysis.metrics.settling_time reads it
    settling = [0.0 if last < 0 else None if last == steps - 1 else (int(last) + 1) * dt
                for last in rows["last_outside_band"]]
    metrics = {
        "IAE": rows["error_sum"].tolist(),
        "AAE": (rows["error_sum"] / steps).tolist(),
        "ECI": rows["torque_sum"].tolist(),
        "AECI": (rows["torque_sum"] / steps).tolist(),
        "AICE": (rows["torque_change_sum"] / steps).tolist(),
    }
    return Outcome(steps, -1, settling, metrics, rows["torque_peak"].tolist(), rows["final_error"].tolist(),
                   _restarts(outcome))


def simulate_stepwise(config: SystemConfig, steps: int | None = None) -> Trace:
    """The same loop through the node-facing objects, one Python call per component and step."""
    steps = config.steps if steps is None else steps
    delayed = estimate_delay(config) == 1
    noise = measurement_noise(config, steps)
    plant, observer = ManipulatorPlant(config), DisturbanceObserver(config)
    trajectory, controller = TrajectoryGenerator(config), SaturatedController(config)
    traces = np.zeros((len(TRACE_NAMES), steps, len(config.joint_names)))
    previous_estimate = observer.estimate.copy()  # d_hat_{k-1}; 0 before k = 0
    for k in range(steps):
        q, dq = plant.position, plant.velocity
        if _state_diverged(q, dq, DIVERGENCE_LIMIT):
            return _trace_from(config, traces, k, observer.restarts)
        seen_q, seen_dq = (q, dq) if noise is None else (q + noise[k, 0], dq + noise[k, 1])
        estimate = observer.update(seen_q, seen_dq, plant.applied_torque).copy()
        used_estimate = previous_estimate if delayed else estimate
        desired_q, desired_dq, desired_ddq = trajectory.sample(k)
        out = controller.step(seen_q, seen_dq, desired_q, desired_dq, desired_ddq, used_estimate)
        truth = plant.lumped_disturbance(plant.time, q, dq, out.saturated)
        traces[:, k] = (q, dq, desired_q, desired_dq, out.command, out.saturated, used_estimate, truth,
                        observer.epsilon3, out.eta, out.surface)
        previous_estimate = estimate
        plant.apply(out.saturated)
    return _trace_from(config, traces, -1, observer.restarts)
