"""A URDF arm's closed loop (model 'urdf'): the periods of :mod:`fts_control.simulation.loop`
with Pinocchio's dynamics, and between its calls a few compiled kernels that work in arrays
allocated once per run.

One period k, in this order (D = ``controller.estimate_delay``):

1. CRBA M0(q), RNEA h0(q, dq) = C0 dq + G0 (``nonLinearEffects``; not at k = 0),
   ``computeCoriolisMatrix`` C0(q, dq) and ``computeGeneralizedGravity`` G0(q) at the measured
   state, then :func:`_observe_and_control`: eq 19-23 over [t_{k-1}, t_k] from the nominal arm's
   ABA M0^-1 (tau - C0 dq - G0) at the interval's start, both plausibility checks of d_hat_k,
   and the control: eq 41 with d_hat_{k-D}, the step's trace row, the period's tau_d at each
   RK4 substep's start, middle and end, and the plant's first RK4 stage. An implausible estimate
   stops the kernel before the control: it is projected or restarts the observer in Python
   (:func:`~fts_control.core.components.plausible_estimate`), as in the observer, and
   :func:`_control` controls (as at k = 0, where no observer period comes first);
2. the nominal arm's ABA at (q_k, dq_k) under sat(tau_k) and the true arm's ABA at the first RK4
   stage, then :func:`_first_stage`: the logged true d of eq 18 (their difference) and the next
   stage;
3. the true arm's ABA at each further RK4 stage (``integration_substeps`` x 4 stages a period),
   each followed by :func:`~fts_control.core.components.rk4_next_stage` (the RK4 of
   :class:`~fts_control.core.components.UrdfPlant`, on the first rows of the loop's array),
   which writes the next stage's state and torque, or after a substep's last stage the RK4
   step; the period's last one, :func:`_last_stage`, starts period k + 1 (the divergence check,
   the measured state with its noise, d_hat_k kept, the goal at t_{k+1}).

The kernels run the inline kernels of the node-facing components
(:mod:`fts_control.core.components`) on the same numbers, and each Pinocchio call has the
arguments the components give it, so :func:`simulate_urdf` returns
:func:`~fts_control.simulation.loop.simulate_stepwise`'s trace bit for bit (tested). What the
components compute twice, the loop computes once: M0(q) (the observer's and the controller's);
the nominal ABA at (q_k, dq_k) under sat(tau_k), which is the true d's and, without measurement
noise, the next observer update's (its interval starts at the same state under the same torque);
the true arm's ABA at (t_k, q_k, dq_k), which is the true d's and the first RK4 stage's.
"""

from __future__ import annotations

import numpy as np

from ..core.components import (
    RK4_APPLIED, RK4_DQ, RK4_H, RK4_Q, RK4_ROWS, RK4_STAGE_DQ, RK4_STAGE_Q, RK4_STAGE_TORQUE, RK4_STAGES, RK4_SUBSTEPS,
    RK4_TABLE, checked_update_into, plausible_estimate, rk4_next_stage, rk4_next_stage_into, rk4_rows,
    rk4_start_into, store_finite_state,
)
from ..core.controllers import controller_step_into
from ..core.functions import surface_alphas
from ..core.jit import entry_point, kernel
from ..core.parameters import SystemConfig
from ..core.references import (
    SINUSOIDS_PER_JOINT, DisturbanceShape, desired_trajectory_into, joint_sinusoids_into, shaped_disturbance_into,
)
from .loop import _state_diverged, _trace_from, estimate_delay, measurement_noise
from .trace import DIVERGENCE_LIMIT, TRACE_NAMES, Trace

# The run's arrays in one: the true arm's RK4 rows (RK4_ROWS, fts_control.core.components), then
# the loop's vectors, one row each (n joints), and scalars, each in column 0 of its own row (so
# that a kernel takes ``rows`` and little else), then the period's tau_d (3 rows a substep).
LOOP_ROWS = 40
(TORQUE_LIMIT,  # tau_max
 SEEN_Q, SEEN_DQ,  # the state the observer and the controller receive (with the noise)
 PREVIOUS_Q, PREVIOUS_DQ,  # the observer's interval start
 ESTIMATE, PREVIOUS_ESTIMATE, EPSILON3, S1,  # d_hat_k, d_hat_{k-1}, eps3_hat, s1
 FREE,  # the nominal ABA at (q_k, dq_k) under sat(tau_k)
 DESIRED_Q, DESIRED_DQ, DESIRED_DDQ,
 GOAL_OFFSET, GOAL_AMPLITUDE, GOAL_FREQUENCY, GOAL_PHASE,  # scenario 3's sinusoids
 COMMAND, SURFACE, ETA, NEXT_ETA,  # tau (eq 41), s, eta used, eta of the next period (sat(tau): RK4_APPLIED)
 ERROR, ERROR_RATE, INNER, EXCESS,  # controller_workspace
 BOUND, REACHABLE, UNIT, COLUMN, FORWARD,  # plausibility_workspace (with LOWER)
 STEP, STEPS, PERIOD, DELAYED,  # k; the run's steps, dt [s] and D
 SCENARIO, AMPLITUDE, FREQUENCY,  # the scenario and tau_d's DisturbanceShape
 ESTIMATE_LIMIT, ACCELERATION_LIMIT, DIVERGENCE,  # the observer's plausibility bounds; DIVERGENCE_LIMIT
 ) = range(RK4_ROWS, RK4_ROWS + LOOP_ROWS)
INERTIA, LOWER = range(2)  # the n x n matrices of ``squares``: M0(q) symmetrized, Cholesky's factor


@kernel(inline=True)
def _symmetrize_into(matrix, symmetric):
    """(M + M^T) / 2, as :meth:`fts_control.core.urdf_model.UrdfArm.mass_matrix` computes it."""
    n = matrix.shape[0]
    for i in range(n):
        for j in range(n):
            symmetric[i, j] = 0.5 * (matrix[i, j] + matrix[j, i])


@kernel(inline=True)
def _period_start(k, rows, noise):
    """Step k's start: True if the state diverged; else the state the observer and the controller
    receive (q_k, dq_k plus step k's noise, if ``noise`` has steps), d_hat_{k-1} kept, and q_d,
    dq_d, ddq_d at t_k = k dt."""
    q, dq = rows[RK4_Q], rows[RK4_DQ]
    if _state_diverged(q, dq, rows[DIVERGENCE, 0]):
        return True
    noisy = noise.shape[0] > 0
    for j in range(q.shape[0]):
        rows[SEEN_Q, j] = q[j] + noise[k, 0, j] if noisy else q[j]
        rows[SEEN_DQ, j] = dq[j] + noise[k, 1, j] if noisy else dq[j]
        rows[PREVIOUS_ESTIMATE, j] = rows[ESTIMATE, j]
    rows[STEP, 0] = k
    t = k * rows[PERIOD, 0]
    scenario = int(rows[SCENARIO, 0])
    if scenario == SINUSOIDS_PER_JOINT:
        joint_sinusoids_into(rows[GOAL_OFFSET], rows[GOAL_AMPLITUDE], rows[GOAL_FREQUENCY], rows[GOAL_PHASE], t,
                             rows[DESIRED_Q], rows[DESIRED_DQ], rows[DESIRED_DDQ])
    else:
        desired_trajectory_into(scenario, t, rows[DESIRED_Q], rows[DESIRED_DQ], rows[DESIRED_DDQ])
    return False


@kernel(inline=True)
def _period_disturbance_into(rows, t):
    """tau_d at each RK4 substep's start, middle and end of the period from t, into its rows (as
    :meth:`~fts_control.core.components.UrdfPlant.integrate` evaluates it)."""
    shape, scenario = DisturbanceShape(rows[AMPLITUDE, 0], rows[FREQUENCY, 0]), int(rows[SCENARIO, 0])
    h, first = rows[RK4_H, 0], int(rows[RK4_TABLE, 0])
    for i in range(int(rows[RK4_SUBSTEPS, 0])):
        start = t + i * h
        shaped_disturbance_into(scenario, shape, start, rows[first + 3 * i])
        shaped_disturbance_into(scenario, shape, start + 0.5 * h, rows[first + 3 * i + 1])
        shaped_disturbance_into(scenario, shape, start + h, rows[first + 3 * i + 2])


@kernel(allocation_free=True)
def _start(rows, noise):
    """:func:`_period_start` of the run's first step."""
    return _period_start(0, rows, noise)


@kernel(allocation_free=True)
def _observe_and_control(free, inertia, bias, coriolis, gravity, rows, squares, traces, observer, controller):
    """Step k's observer period from the nominal ABA ``free`` at the interval's start and CRBA's
    ``inertia`` and RNEA's ``bias`` at the measured state
    (:func:`~fts_control.core.components.checked_update_into`), then, if its estimate is
    plausible, :func:`_control_into`: the first implausible joint (nothing controlled) or -1. The
    measured state is finite (the loop stops at a diverged one), so it always starts the next
    interval."""
    _symmetrize_into(inertia, squares[INERTIA])
    joint, _ = checked_update_into(observer, free, squares[INERTIA], bias, rows[PREVIOUS_Q], rows[PREVIOUS_DQ],
                                   rows[SEEN_Q], rows[SEEN_DQ], rows[PERIOD, 0], rows[TORQUE_LIMIT],
                                   rows[ESTIMATE_LIMIT, 0], rows[ACCELERATION_LIMIT, 0], rows[ESTIMATE],
                                   rows[EPSILON3], rows[S1],
                                   (rows[BOUND], rows[REACHABLE], rows[UNIT], rows[COLUMN], squares[LOWER],
                                    rows[FORWARD]))
    if joint < 0:
        _control_into(coriolis, gravity, rows, squares, traces, controller)
    return joint


@kernel(allocation_free=True)
def _control(inertia, coriolis, gravity, rows, squares, traces, controller):
    """:func:`_control_into` with CRBA's ``inertia``: at k = 0 (no observer period before it; the
    measured state starts the observer's first interval), or after an implausible estimate."""
    _symmetrize_into(inertia, squares[INERTIA])
    if rows[STEP, 0] == 0:
        store_finite_state(rows[SEEN_Q], rows[SEEN_DQ], rows[PREVIOUS_Q], rows[PREVIOUS_DQ])
    _control_into(coriolis, gravity, rows, squares, traces, controller)


@kernel(inline=True)
def _control_into(coriolis, gravity, rows, squares, traces, controller):
    """Step k's control (eq 41 with M0, C0, G0 at the measured state and d_hat_{k-D}), its trace
    row but the true d, eta advanced, the period's tau_d and the plant's first RK4 stage at t_k."""
    k, dt = int(rows[STEP, 0]), rows[PERIOD, 0]
    used = rows[PREVIOUS_ESTIMATE] if rows[DELAYED, 0] == 1.0 else rows[ESTIMATE]
    controller_step_into(controller, surface_alphas(controller.surface.delta), squares[INERTIA], coriolis, gravity,
                         rows[SEEN_Q], rows[SEEN_DQ], rows[DESIRED_Q], rows[DESIRED_DQ], rows[DESIRED_DDQ], used,
                         rows[ETA], dt, (rows[ERROR], rows[ERROR_RATE], rows[INNER], rows[EXCESS]), rows[COMMAND],
                         rows[RK4_APPLIED], rows[SURFACE], rows[NEXT_ETA])
    for j in range(rows.shape[1]):  # the rows of TRACE_NAMES; 7, the true d, after the first RK4 stage
        traces[0, k, j] = rows[RK4_Q, j]
        traces[1, k, j] = rows[RK4_DQ, j]
        traces[2, k, j] = rows[DESIRED_Q, j]
        traces[3, k, j] = rows[DESIRED_DQ, j]
        traces[4, k, j] = rows[COMMAND, j]
        traces[5, k, j] = rows[RK4_APPLIED, j]
        traces[6, k, j] = used[j]
        traces[8, k, j] = rows[EPSILON3, j]
        traces[9, k, j] = rows[ETA, j]
        traces[10, k, j] = rows[SURFACE, j]
        rows[ETA, j] = rows[NEXT_ETA, j]
    _period_disturbance_into(rows, k * dt)
    rk4_start_into(rows)


@kernel(allocation_free=True)
def _first_stage(nominal, acceleration, rows, traces):
    """After the nominal ABA at (q_k, dq_k) under sat(tau_k) and the true one at the first RK4
    stage: d of eq 18 into the trace, the nominal one kept, and the next stage."""
    k = int(rows[STEP, 0])
    for j in range(rows.shape[1]):
        traces[7, k, j] = acceleration[j] - nominal[j]
        rows[FREE, j] = nominal[j]
    rk4_next_stage_into(acceleration, rows)


@kernel(allocation_free=True)
def _last_stage(acceleration, rows, noise):
    """The period's last RK4 step, then :func:`_period_start` of step k + 1 if there is one: True
    if its state diverged."""
    rk4_next_stage_into(acceleration, rows)
    k = int(rows[STEP, 0]) + 1
    if k == int(rows[STEPS, 0]):
        return False
    return _period_start(k, rows, noise)


def simulate_urdf(config: SystemConfig) -> Trace:
    """The closed loop of a URDF arm's ``config`` (``config.arm`` and ``config.true_arm``, with
    no friction in the nominal arm, as :func:`fts_control.core.urdf_parameters.urdf_arms` builds
    it) for ``config.steps`` periods: the module docstring's periods."""
    import pinocchio  # the functions looked up per run (fts-control bench counts their calls)

    crba, bias_forces, aba = pinocchio.crba, pinocchio.nonLinearEffects, pinocchio.aba
    coriolis_matrix, gravity_torque = pinocchio.computeCoriolisMatrix, pinocchio.computeGeneralizedGravity
    steps = config.steps
    n, dt, substeps = len(config.joint_names), config.control_period, config.substeps
    middle = RK4_STAGES * substeps - 2  # the RK4 stages between the period's first and last
    controller, observer = config.controller, config.observer
    nominal, true = config.arm.copy(), config.true_arm.copy()  # their own pinocchio.Data
    nominal_model, nominal_data, true_model, true_data = nominal.model, nominal.data, true.model, true.data
    disturbance = RK4_ROWS + LOOP_ROWS  # the period's tau_d from this row on
    rows = rk4_rows(n, substeps, disturbance, disturbance + 3 * substeps, true.viscous, true.coulomb)
    squares = np.zeros((2, n, n))
    rows[RK4_Q], rows[RK4_DQ], rows[EPSILON3] = config.initial_position, config.initial_velocity, config.epsilon3_initial
    rows[TORQUE_LIMIT], rows[RK4_H, 0] = config.torque_limit, dt / substeps
    if config.goal is not None:
        rows[GOAL_OFFSET], rows[GOAL_AMPLITUDE], rows[GOAL_FREQUENCY], rows[GOAL_PHASE] = config.goal
    scalars = {STEPS: steps, PERIOD: dt, DELAYED: estimate_delay(config),
               SCENARIO: config.scenario, AMPLITUDE: config.disturbance.amplitude,
               FREQUENCY: config.disturbance.frequency, ESTIMATE_LIMIT: observer.estimate_limit,
               ACCELERATION_LIMIT: config.observer_acceleration_limit, DIVERGENCE: DIVERGENCE_LIMIT}
    for row, value in scalars.items():
        rows[row, 0] = value
    traces = np.zeros((len(TRACE_NAMES), steps, n))
    noise = measurement_noise(config)
    noisy = noise is not None
    noise = np.zeros((0, 2, n)) if noise is None else noise
    q, dq, seen_q, seen_dq, previous_q, previous_dq, applied, free, stage_q, stage_dq, stage_torque = (
        rows[RK4_Q], rows[RK4_DQ], rows[SEEN_Q], rows[SEEN_DQ], rows[PREVIOUS_Q], rows[PREVIOUS_DQ],
        rows[RK4_APPLIED], rows[FREE], rows[RK4_STAGE_Q], rows[RK4_STAGE_DQ], rows[RK4_STAGE_TORQUE])
    estimate, epsilon3, s1 = rows[ESTIMATE], rows[EPSILON3], rows[S1]
    # compiled (or loaded) for the types of the arrays Pinocchio returns, running on scratch copies
    vector, matrix = np.zeros(n), np.eye(n)
    work, work_squares, work_traces = rows.copy(), squares.copy(), np.zeros((len(TRACE_NAMES), 1, n))
    start = entry_point(_start, work, noise)
    observe_and_control = entry_point(_observe_and_control, vector, matrix, vector, matrix, vector, work,
                                      work_squares, work_traces, observer, controller)
    control = entry_point(_control, matrix, matrix, vector, work, work_squares, work_traces, controller)
    first_stage = entry_point(_first_stage, vector, vector, work, work_traces)
    stage = entry_point(rk4_next_stage, vector, work)
    last_stage = entry_point(_last_stage, vector, work, noise)
    restarts, since_restart = 0, np.inf  # since_restart: seconds of state intervals since the newest restart
    diverged = start(rows, noise)
    for k in range(steps):
        if diverged:
            return _trace_from(config, traces, k, restarts)
        inertia = crba(nominal_model, nominal_data, seen_q)
        if k:
            start_free = aba(nominal_model, nominal_data, previous_q, previous_dq, applied) if noisy else free
            bias = bias_forces(nominal_model, nominal_data, seen_q, seen_dq)
            coriolis = coriolis_matrix(nominal_model, nominal_data, seen_q, seen_dq)
            gravity = gravity_torque(nominal_model, nominal_data, seen_q)
            joint = observe_and_control(start_free, inertia, bias, coriolis, gravity, rows, squares, traces, observer,
                                        controller)
            since_restart += dt
            if joint >= 0:  # as DisturbanceObserver.update: projected within the hold-off, else a restart
                projected, _ = plausible_estimate(config, estimate, squares[INERTIA], bias, since_restart)
                if projected is None:
                    restarts, since_restart = restarts + 1, 0.0
                    estimate[:], s1[:], epsilon3[:] = 0.0, 0.0, config.epsilon3_initial
                else:
                    estimate[:] = projected
                control(inertia, coriolis, gravity, rows, squares, traces, controller)
        else:
            control(inertia, coriolis_matrix(nominal_model, nominal_data, seen_q, seen_dq),
                    gravity_torque(nominal_model, nominal_data, seen_q), rows, squares, traces, controller)
        first_stage(aba(nominal_model, nominal_data, q, dq, applied),
                    aba(true_model, true_data, stage_q, stage_dq, stage_torque), rows, traces)
        for _ in range(middle):
            stage(aba(true_model, true_data, stage_q, stage_dq, stage_torque), rows)
        diverged = last_stage(aba(true_model, true_data, stage_q, stage_dq, stage_torque), rows, noise)
    return _trace_from(config, traces, -1, restarts)
