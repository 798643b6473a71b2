"""Stateful objects around the kernels: what a ROS node (or any other loop) steps once per period.

Each object holds its state explicitly and advances it with the same compiled kernel the
in-process simulator calls, so a node computes exactly what the simulator computes.

The model chooses where M0, C0, G0 come from. The eq 53 arm (model 'two_link') computes them
inside the compiled kernels (:func:`~fts_control.core.controllers.controller_step`,
:func:`~fts_control.core.observers.observer_update`). A URDF arm (model 'urdf') computes them in
Python with Pinocchio (:class:`~fts_control.core.urdf_model.UrdfArm`, ``config.arm``) and hands
them to the kernels' ``*_with_*`` variants (:func:`~fts_control.core.controllers.controller_step_with_terms`,
:func:`checked_observer_update_with_terms`); its plant integrates the true arm
(``config.true_arm``) with :class:`UrdfPlant`. Scenario 3's goal is sampled by
:func:`~fts_control.core.references.joint_sinusoids`. The in-process loop of a URDF arm
(:mod:`fts_control.simulation.urdf_loop`) runs the same inline kernels (``*_into``) in its own
arrays.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .controllers import controller_step, controller_step_with_terms
from .functions import saturate
from .jit import entry_point, kernel
from .linalg import cholesky_into, cholesky_solve_into
from .models import nominal_free_acceleration, nominal_terms
from .observers import (
    implausible_estimate_joint, observer_update_into, plausible_projection, reachable_acceleration,
)
from .parameters import SystemConfig
from .plant import disturbed_plant_step, true_disturbance
from .references import desired_trajectory, joint_sinusoids, shaped_disturbance

Disturbance = Callable[[float], np.ndarray]  # t [s] -> tau_d(t) [N m], one value per joint

def joint_vector(values, n: int) -> np.ndarray:
    """``values`` as the float64, C-contiguous vector of n joints the kernels' entry points take."""
    vector = np.ascontiguousarray(values, dtype=np.float64)
    if vector.shape != (n,):
        raise ValueError(f"expected {n} joint values, got an array of shape {vector.shape}")
    return vector


class TrajectoryGenerator:
    """q_d, dq_d, ddq_d of the configured scenario at step k (t_k = k dt)."""

    def __init__(self, config: SystemConfig):
        self.scenario = config.scenario
        self.period = config.control_period
        self.goal = config.goal  # scenario 3's sinusoids, else None

    def sample(self, step: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.sample_at(step * self.period)

    def sample_at(self, time: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q_d, dq_d, ddq_d at ``time`` [s] since the scenario's start."""
        if self.goal is not None:
            return joint_sinusoids(*self.goal, time)
        return desired_trajectory(self.scenario, time)


# The true URDF arm's RK4 over one interval, in one array (UrdfPlant's, and the first rows of the
# URDF loop's in fts_control.simulation.urdf_loop): rows of n joints, then scalars, each in column
# 0 of its own row; tau_d at each substep's start, middle and end are 3 rows a substep from row
# rows[RK4_TABLE, 0] on.
RK4_ROWS = 18
(RK4_Q, RK4_DQ,  # the state: the interval's start, then each substep's start; after the last one its end
 RK4_STAGE_Q, RK4_STAGE_DQ, RK4_STAGE_TORQUE,  # what ABA takes at the current stage
 RK4_APPLIED, RK4_VISCOUS, RK4_COULOMB,  # sat(tau) held; tau_f = viscous dq + coulomb sign(dq)
 RK4_V1, RK4_V2, RK4_V3, RK4_A0, RK4_A1, RK4_A2,  # the stages' slopes (v0 is the substep's dq)
 RK4_H, RK4_SUBSTEPS, RK4_STAGE, RK4_TABLE,  # h, substeps, the stage whose ABA comes next, tau_d's first row
 ) = range(RK4_ROWS)
RK4_STAGES = 4  # classical RK4: stages at h 0, 1/2, 1/2, 1, weighted 1, 2, 2, 1


def rk4_rows(n: int, substeps: int, first: int, count: int, viscous: np.ndarray, coulomb: np.ndarray) -> np.ndarray:
    """``count`` rows of n joints for :func:`rk4_start` and :func:`rk4_next_stage`, their
    :data:`RK4_ROWS` first and tau_d's 3 rows a substep from row ``first`` on (zero: no tau_d),
    friction and substeps set."""
    rows = np.zeros((count, n))
    rows[RK4_VISCOUS], rows[RK4_COULOMB] = viscous, coulomb
    rows[RK4_SUBSTEPS, 0], rows[RK4_TABLE, 0] = substeps, first
    return rows


@kernel(inline=True)
def rk4_stage_torque_into(dq, applied, disturbance, viscous, coulomb, torque):
    """applied + tau_d - tau_f(dq): what ABA takes at an RK4 stage of the true URDF arm, with its
    friction tau_f = viscous dq + coulomb sign(dq), written into ``torque``."""
    for j in range(dq.shape[0]):
        torque[j] = (applied[j] + disturbance[j]) - (viscous[j] * dq[j] + coulomb[j] * np.sign(dq[j]))


@kernel(inline=True)
def rk4_stage_into(q, dq, q_slope, dq_slope, step, stage_q, stage_dq):
    """The state of an RK4 stage, (q + step q', dq + step dq'), written into ``stage_q``,
    ``stage_dq``."""
    for j in range(q.shape[0]):
        stage_q[j] = q[j] + step * q_slope[j]
        stage_dq[j] = dq[j] + step * dq_slope[j]


@kernel(inline=True)
def rk4_combine_into(q, dq, v0, v1, v2, v3, a0, a1, a2, a3, h, next_q, next_dq):
    """One classical RK4 step from the four stages' slopes, x + h/6 (k0 + 2 k1 + 2 k2 + k3),
    written into ``next_q``, ``next_dq``; they may be ``q`` and ``dq`` themselves (each joint's
    values are read before they are written)."""
    for j in range(q.shape[0]):
        position = q[j] + (h / 6.0) * (v0[j] + 2.0 * v1[j] + 2.0 * v2[j] + v3[j])
        velocity = dq[j] + (h / 6.0) * (a0[j] + 2.0 * a1[j] + 2.0 * a2[j] + a3[j])
        next_q[j], next_dq[j] = position, velocity


@kernel(inline=True)
def rk4_substep_start_into(rows, substep):
    """A substep's first stage: its (q, dq) and sat(tau) + tau_d(start) - tau_f(dq)."""
    for j in range(rows.shape[1]):
        rows[RK4_STAGE_Q, j] = rows[RK4_Q, j]
        rows[RK4_STAGE_DQ, j] = rows[RK4_DQ, j]
    rk4_stage_torque_into(rows[RK4_DQ], rows[RK4_APPLIED], rows[int(rows[RK4_TABLE, 0]) + 3 * substep],
                          rows[RK4_VISCOUS], rows[RK4_COULOMB], rows[RK4_STAGE_TORQUE])


@kernel(inline=True)
def rk4_next_stage_into(acceleration, rows):
    """After ABA's ``acceleration`` at the interval's stage rows[RK4_STAGE] (substep stage // 4,
    stage % 4 of it): the next stage's state and torque; after a substep's last stage the RK4 step
    into (q, dq) and the next substep's first stage. Returns whether the interval ended."""
    index, substeps, h = int(rows[RK4_STAGE, 0]), int(rows[RK4_SUBSTEPS, 0]), rows[RK4_H, 0]
    rows[RK4_STAGE, 0] = index + 1
    substep, stage = index // RK4_STAGES, index % RK4_STAGES
    middle = int(rows[RK4_TABLE, 0]) + 3 * substep + 1  # tau_d's row at the substep's middle; + 1: its end
    q, dq = rows[RK4_Q], rows[RK4_DQ]
    n = q.shape[0]
    if stage == 0:
        for j in range(n):
            rows[RK4_A0, j] = acceleration[j]
        rk4_stage_into(q, dq, dq, rows[RK4_A0], 0.5 * h, rows[RK4_STAGE_Q], rows[RK4_STAGE_DQ])
        slope, disturbance = RK4_V1, middle
    elif stage == 1:
        for j in range(n):
            rows[RK4_A1, j] = acceleration[j]
        rk4_stage_into(q, dq, rows[RK4_V1], rows[RK4_A1], 0.5 * h, rows[RK4_STAGE_Q], rows[RK4_STAGE_DQ])
        slope, disturbance = RK4_V2, middle
    elif stage == 2:
        for j in range(n):
            rows[RK4_A2, j] = acceleration[j]
        rk4_stage_into(q, dq, rows[RK4_V2], rows[RK4_A2], h, rows[RK4_STAGE_Q], rows[RK4_STAGE_DQ])
        slope, disturbance = RK4_V3, middle + 1
    else:
        rk4_combine_into(q, dq, dq, rows[RK4_V1], rows[RK4_V2], rows[RK4_V3], rows[RK4_A0], rows[RK4_A1],
                         rows[RK4_A2], acceleration, h, q, dq)
        if substep + 1 == substeps:
            return True
        rk4_substep_start_into(rows, substep + 1)
        return False
    for j in range(n):
        rows[slope, j] = rows[RK4_STAGE_DQ, j]
    rk4_stage_torque_into(rows[RK4_STAGE_DQ], rows[RK4_APPLIED], rows[disturbance], rows[RK4_VISCOUS],
                          rows[RK4_COULOMB], rows[RK4_STAGE_TORQUE])
    return False


@kernel(inline=True)
def rk4_start_into(rows):
    """The interval's first stage (:func:`rk4_substep_start_into`)."""
    rows[RK4_STAGE, 0] = 0
    rk4_substep_start_into(rows, 0)


@kernel(allocation_free=True)
def rk4_start(rows):
    """:func:`rk4_start_into`."""
    rk4_start_into(rows)


@kernel(allocation_free=True)
def rk4_next_stage(acceleration, rows):
    """:func:`rk4_next_stage_into`: True once the interval ended."""
    return rk4_next_stage_into(acceleration, rows)


class UrdfPlant:
    """The true URDF arm (eq 16 with friction), stepped once per control period ``dt`` [s] with a
    held, saturated torque.

    Each period it clips the command to tau_max (eq 11), holds it, adds tau_d(t) if given, and
    integrates ABA's ddq with classical RK4 in ``substeps`` equal steps, the scheme of
    :func:`fts_control.core.plant.plant_step`. Deterministic: the same state and commands give
    the same numbers.

    arm: the true arm (:meth:`UrdfArm.scaled` of the nominal one); substeps: RK4 steps per
    period; torque_limit: tau_max per joint [N m] (default: the URDF's effort limits);
    disturbance: tau_d(t) added to the applied torque at every RK4 stage (default: none);
    position, velocity: the initial state (default: zero). Arrays are in ``arm.joint_names``
    order.
    """

    def __init__(self, arm, dt: float, substeps: int = 4, *,
                 torque_limit: Sequence[float] | None = None, disturbance: Disturbance | None = None,
                 position: Sequence[float] | None = None, velocity: Sequence[float] | None = None):
        if not dt > 0.0:
            raise ValueError(f"dt is {dt!r} s; it must be > 0")
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps is {substeps!r}; it must be a whole number >= 1")
        self.arm = arm
        self.dt = float(dt)
        self.substeps = int(substeps)
        n = arm.n
        limit = arm.effort_limit if torque_limit is None else torque_limit
        self.torque_limit = arm.joint_vector(limit, "torque_limit").astype(np.float64, copy=True)
        if not np.all(self.torque_limit > 0.0):
            raise ValueError(f"torque_limit {self.torque_limit.tolist()} must be > 0 per joint")
        self.disturbance = disturbance
        self.step_index = 0
        self.position = np.zeros(n) if position is None else arm.joint_vector(position, "position").copy()
        self.velocity = np.zeros(n) if velocity is None else arm.joint_vector(velocity, "velocity").copy()
        self.applied_torque = np.zeros(n)  # held over [t_{k-1}, t_k]; 0 before k = 0
        # the interval's arrays, tau_d's rows zero without a disturbance
        self._rows = rk4_rows(n, self.substeps, RK4_ROWS, RK4_ROWS + 3 * self.substeps, arm.viscous, arm.coulomb)
        scratch = self._rows.copy()  # what the entry points' compilations run on
        self._start = entry_point(rk4_start, scratch)
        self._next_stage = entry_point(rk4_next_stage, np.zeros(n), scratch)

    @property
    def time(self) -> float:
        """t_k = k dt [s]."""
        return self.step_index * self.dt

    def set_state(self, position: Sequence[float], velocity: Sequence[float]) -> None:
        """Put the arm at q, dq (the time stays)."""
        self.position = self.arm.joint_vector(position, "position").copy()
        self.velocity = self.arm.joint_vector(velocity, "velocity").copy()

    def limit(self, command: Sequence[float]) -> np.ndarray:
        """sat(command) (eq 11): clipped to +-tau_max; NaN -> 0."""
        return saturate(np.ascontiguousarray(self.arm.joint_vector(command, "command")), self.torque_limit)

    def acceleration(self, t: float, q: np.ndarray, dq: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """ddq of the true arm at time t under ``torque`` plus tau_d(t)."""
        if self.disturbance is not None:
            torque = torque + self.disturbance(t)
        return self.arm.forward_dynamics(q, dq, torque)

    def integrate(self, t: float, q: np.ndarray, dq: np.ndarray, applied: np.ndarray,
                  interval: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(q, dq) at t + ``interval`` (default: dt) from (q, dq) at t, holding ``applied`` (already
        saturated): RK4 in ``substeps`` equal steps h, ABA at each stage, tau_d at each step's
        start, middle and end (:func:`rk4_start`, :func:`rk4_next_stage`). A pure function of its
        arguments."""
        arm, rows = self.arm, self._rows
        rows[RK4_Q], rows[RK4_DQ] = joint_vector(q, arm.n), joint_vector(dq, arm.n)
        rows[RK4_APPLIED] = joint_vector(applied, arm.n)
        h = (self.dt if interval is None else interval) / self.substeps
        rows[RK4_H, 0] = h
        if self.disturbance is not None:
            for i in range(self.substeps):
                start = t + i * h
                for row, time in enumerate((start, start + 0.5 * h, start + h), start=RK4_ROWS + 3 * i):
                    rows[row] = joint_vector(self.disturbance(time), arm.n)
        self._start(rows)
        aba, next_stage, stage_q, stage_dq, stage_torque = (arm.aba, self._next_stage, rows[RK4_STAGE_Q],
                                                            rows[RK4_STAGE_DQ], rows[RK4_STAGE_TORQUE])
        while not next_stage(aba(stage_q, stage_dq, stage_torque), rows):
            pass
        return rows[RK4_Q].copy(), rows[RK4_DQ].copy()

    def apply(self, command: Sequence[float]) -> None:
        """Hold sat(command) over one period (eq 11) and advance to the next step."""
        applied = self.limit(command)
        self.position, self.velocity = self.integrate(self.time, self.position, self.velocity, applied)
        self.applied_torque = applied
        self.step_index += 1


def scenario_disturbance(config: SystemConfig) -> Disturbance:
    """tau_d(t) of the configured scenario for the configured joints (scenario 3: scenario 1's
    on every joint), shaped by disturbance.*."""
    n = len(config.joint_names)
    scenario, shape = config.scenario, config.disturbance
    disturbance = entry_point(shaped_disturbance, scenario, shape, 0.0, n)
    return lambda t: disturbance(scenario, shape, t, n)


class ManipulatorPlant:
    """The true arm with actuator saturation and the scenario's external disturbance.

    The eq 53 arm runs the compiled :func:`~fts_control.core.plant.disturbed_plant_step`; a URDF arm runs
    :class:`UrdfPlant` on ``config.true_arm`` (the URDF with masses times urdf.mass_scale and
    friction) with the scenario's tau_d on every joint.
    """

    def __init__(self, config: SystemConfig):
        self.config = config
        self.step_index = 0
        self.time = 0.0  # t_k [s]: k dt, or the sum of the intervals given to apply()
        self.position = config.initial_position.copy()
        self.velocity = config.initial_velocity.copy()
        self.applied_torque = np.zeros_like(self.position)  # over [t_{k-1}, t_k]; 0 before k = 0
        self._urdf: UrdfPlant | None = None
        if config.true_arm is None:
            self._plant_step = entry_point(disturbed_plant_step, config.model, config.scenario, config.disturbance,
                                           0.0, self.position, self.velocity, self.applied_torque,
                                           config.control_period, config.substeps)
        else:
            self._urdf = UrdfPlant(config.true_arm.copy(), config.control_period, config.substeps,
                                   torque_limit=config.torque_limit, disturbance=scenario_disturbance(config))
            self._nominal = config.arm.copy()
        self._saturate = entry_point(saturate, self.applied_torque, config.torque_limit)

    def apply(self, command: np.ndarray, interval: float | None = None) -> None:
        """Hold sat(command) (eq 11) over ``interval`` [s] (default: one period) and advance to
        the next step."""
        cfg = self.config
        dt = cfg.control_period if interval is None else interval
        applied = self._saturate(joint_vector(command, len(cfg.joint_names)), cfg.torque_limit)
        if self._urdf is None:
            self.position, self.velocity = self._plant_step(
                cfg.model, cfg.scenario, cfg.disturbance, self.time, self.position, self.velocity, applied,
                dt, cfg.substeps,
            )
        else:
            self.position, self.velocity = self._urdf.integrate(self.time, self.position, self.velocity, applied, dt)
        self.applied_torque = applied
        self.step_index += 1
        # k dt exactly on a regular grid (what lockstep stamps), else the sum of the intervals
        self.time = self.step_index * cfg.control_period if interval is None else self.time + interval

    def lumped_disturbance(self, time: float, position: np.ndarray, velocity: np.ndarray,
                           applied_torque: np.ndarray) -> np.ndarray:
        """d of eq 18 at ``time``: the true arm's acceleration under ``applied_torque`` and tau_d
        minus the nominal one, M0^-1 (tau - C0 dq - G0) (what the observer estimates)."""
        n = len(self.config.joint_names)
        q, dq, torque = joint_vector(position, n), joint_vector(velocity, n), joint_vector(applied_torque, n)
        if self._urdf is None:
            return true_disturbance(self.config.model, self.config.scenario, self.config.disturbance, time, q, dq,
                                    torque)
        return self._urdf.acceleration(time, q, dq, torque) - self._nominal.forward_dynamics(q, dq, torque)


@kernel
def checked_observer_update(model, gains, estimate, epsilon3, previous_q, previous_dq, applied_torque, q, dq, dt,
                            torque_limit, estimate_limit, acceleration_limit):
    """One period of the eq 53 arm's observer (:func:`~fts_control.core.observers.observer_update`)
    and both checks of its estimate in the same call: :func:`checked_observer_update_with_terms`
    with the compiled model's M0^-1 (tau - C0 dq - G0) at the interval's start, M0(q) and
    h0 = C0(q, dq) dq + G0(q)."""
    free_acceleration = nominal_free_acceleration(model, previous_q, previous_dq, applied_torque)
    inertia, coriolis, gravity = nominal_terms(model, q, dq)
    return checked_observer_update_with_terms(gains, estimate, epsilon3, free_acceleration, inertia,
                                              bias_torque(coriolis, gravity, dq), previous_q, previous_dq, q, dq,
                                              dt, torque_limit, estimate_limit, acceleration_limit)


@kernel(inline=True)
def bias_torque(coriolis, gravity, dq):
    """h0 = C0 dq + G0, joint by joint (the products summed in joint order)."""
    n = dq.shape[0]
    bias = np.empty(n)
    for j in range(n):
        total = 0.0
        for k in range(n):
            total += coriolis[j, k] * dq[k]
        bias[j] = total + gravity[j]
    return bias


@kernel
def checked_observer_update_with_terms(gains, estimate, epsilon3, free_acceleration, inertia, bias, previous_q,
                                       previous_dq, q, dq, dt, torque_limit, estimate_limit, acceleration_limit):
    """One observer period given the terms computed by the caller (a URDF arm's, by Pinocchio):
    M0^-1 (tau - C0 dq - G0) at the interval's start, M0(q) and h0 = C0(q, dq) dq + G0(q) at the
    new state (:func:`checked_update_into`). Returns (d_hat, eps3_hat, s1, the first implausible
    joint or -1, whether q and dq were finite)."""
    n = dq.shape[0]
    new_estimate, new_epsilon3, s1 = estimate.copy(), epsilon3.copy(), np.empty(n)
    joint, finite = checked_update_into(gains, free_acceleration, inertia, bias, previous_q, previous_dq, q, dq, dt,
                                        torque_limit, estimate_limit, acceleration_limit, new_estimate,
                                        new_epsilon3, s1, plausibility_workspace(n))
    return new_estimate, new_epsilon3, s1, joint, finite


@kernel(inline=True)
def checked_update_into(gains, free_acceleration, inertia, bias, previous_q, previous_dq, q, dq, dt, torque_limit,
                        estimate_limit, acceleration_limit, estimate, epsilon3, s1, workspace):
    """The observer's period in place (:func:`~fts_control.core.observers.observer_update_into`:
    ``estimate``, ``epsilon3``, ``s1``) and both checks of its estimate at the new state: its
    torque equivalent (:func:`~fts_control.core.observers.implausible_estimate_joint` with M0(q)),
    then its acceleration (:func:`unreachable_joint_with_bias` with M0(q) and h0(q, dq)); then q
    and dq, if finite, are written into ``previous_q``, ``previous_dq`` as the next interval's
    start. ``workspace`` is :func:`plausibility_workspace`. Returns (the first implausible joint
    or -1, whether q and dq were finite)."""
    observer_update_into(gains, free_acceleration, previous_dq, dq, dt, estimate, epsilon3, s1)
    joint = implausible_estimate_joint(inertia, estimate, torque_limit, estimate_limit)
    if joint < 0:
        joint = unreachable_joint_with_bias(inertia, bias, estimate, torque_limit, acceleration_limit, workspace)
    return joint, store_finite_state(q, dq, previous_q, previous_dq)


@kernel
def plausibility_workspace(n):
    """Scratch arrays of :func:`unreachable_joint_with_bias`: the bounds, the reachable
    accelerations, a unit vector, a column of M0^-1, Cholesky's factor and forward solution."""
    return np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty((n, n)), np.empty(n)


@kernel(inline=True)
def unreachable_joint_with_bias(inertia, bias, estimate, torque_limit, limit, workspace):
    """:func:`~fts_control.core.observers.unreachable_estimate_joint` of the reachable
    accelerations a_i = sum_j |M0^-1|_ij (tau_max_j + |h0_j|), h0 = ``bias`` = C0 dq + G0
    (:func:`~fts_control.core.observers.reachable_acceleration`), M0^-1 column by column from one
    Cholesky factor (M0 is the nominal arm's mass matrix: symmetric positive-definite), in the
    scratch arrays of ``workspace`` (:func:`plausibility_workspace`)."""
    bound, reachable, unit, column, lower, forward = workspace
    n = estimate.shape[0]
    finite = True
    for j in range(n):
        finite = finite and np.isfinite(torque_limit[j])
        bound[j] = torque_limit[j] + abs(bias[j])
        reachable[j] = 0.0
        unit[j] = 0.0
    if finite:
        cholesky_into(inertia, lower)
        for j in range(n):
            unit[j] = 1.0
            cholesky_solve_into(lower, unit, forward, column)
            unit[j] = 0.0
            for i in range(n):
                reachable[i] += abs(column[i]) * bound[j]
    else:  # no finite tau_max on every joint: nothing is unreachable
        for i in range(n):
            reachable[i] = np.inf
    for i in range(n):
        if not abs(estimate[i]) <= limit * reachable[i]:
            return i
    return -1


@kernel(inline=True)
def store_finite_state(q, dq, stored_q, stored_dq):
    """Copy q and dq into ``stored_q``, ``stored_dq`` if every value is finite (True), else
    leave them (False)."""
    n = q.shape[0]
    for j in range(n):
        if not (np.isfinite(q[j]) and np.isfinite(dq[j])):
            return False
    for j in range(n):
        stored_q[j] = q[j]
        stored_dq[j] = dq[j]
    return True


def plausible_estimate(config: SystemConfig, estimate: np.ndarray, inertia: np.ndarray, bias: np.ndarray,
                       since_restart: float) -> tuple[np.ndarray | None, np.ndarray]:
    """What becomes of an implausible ``estimate`` at a state with M0(q) = ``inertia`` and h0 = C0 dq
    + G0 = ``bias``, ``since_restart`` [s] of state intervals after the observer's newest restart:
    (its projection onto both bounds if it is finite and within observer.restart_holdoff
    (:func:`~fts_control.core.observers.plausible_projection`), else None: the observer restarts;
    the reachable accelerations a(q, dq))."""
    reachable = reachable_acceleration(inertia, bias, config.torque_limit)
    if since_restart < config.observer_restart_holdoff and np.all(np.isfinite(estimate)):
        return plausible_projection(estimate, inertia, reachable, config.torque_limit, config.observer.estimate_limit,
                                    config.observer_acceleration_limit), reachable
    return None, reachable


class DisturbanceObserver:
    """AFSMDO (eq 19-23): feed each period's measured q, dq and the torque applied before it.

    An update whose estimate is non-finite or implausible (its torque equivalent |M0(q) d_hat|_i
    above observer.estimate_limit times tau_max_i, or |d_hat_i| above observer.acceleration_limit
    times the joint's reachable acceleration) is never returned: the observer restarts from that
    state (d_hat = 0, eps3_hat = eps3_hat(0)), ``restarts`` counts it and ``fault`` says why until
    the next update. Within observer.restart_holdoff seconds of state intervals after a restart,
    a finite implausible estimate is scaled back onto the bounds instead (``projections`` counts
    it), so restarts come at most once per hold-off.
    """

    def __init__(self, config: SystemConfig):
        self.config = config
        n = len(config.joint_names)
        self.estimate = np.zeros(n)
        self.epsilon3 = np.full(n, config.epsilon3_initial)
        self.sliding_variable = np.zeros(n)
        self.restarts = 0
        self.projections = 0
        self.fault: str | None = None
        self._since_restart = np.inf  # seconds of state intervals since the newest restart
        # the interval's start: the previous state, once one with finite values came
        self._previous_q, self._previous_dq, self._has_previous = np.zeros(n), np.zeros(n), False
        self._n = n
        zeros = np.zeros(n)
        self._arm = None if config.arm is None else config.arm.copy()
        if self._arm is None:
            self._checked_update = entry_point(checked_observer_update, config.model, config.observer, zeros, zeros,
                                               zeros.copy(), zeros.copy(), zeros, zeros, zeros, config.control_period,
                                               config.torque_limit, config.observer.estimate_limit,
                                               config.observer_acceleration_limit)
        else:
            self._checked_update_with = entry_point(checked_observer_update_with_terms, config.observer, zeros, zeros,
                                                    zeros, np.zeros((n, n)), zeros, zeros.copy(), zeros.copy(), zeros,
                                                    zeros, config.control_period, config.torque_limit,
                                                    config.observer.estimate_limit,
                                                    config.observer_acceleration_limit)
        self._store_finite = entry_point(store_finite_state, zeros, zeros, zeros.copy(), zeros.copy())

    def update(self, position: np.ndarray, velocity: np.ndarray, applied_torque: np.ndarray,
               interval: float | None = None) -> np.ndarray:
        """d_hat at this state; ``applied_torque`` was held over the ``interval`` [s] (default:
        the control period) since the previous state."""
        n, config = self._n, self.config
        position, velocity = joint_vector(position, n), joint_vector(velocity, n)
        self.fault = None
        if not self._has_previous:  # a first state: the start of the next interval
            self._has_previous = self._store_finite(position, velocity, self._previous_q, self._previous_dq)
            return self.estimate
        dt = config.control_period if interval is None else interval
        torque = joint_vector(applied_torque, n)
        # one compiled call: the update, both checks, the next interval's start
        if self._arm is None:
            self.estimate, self.epsilon3, self.sliding_variable, joint, self._has_previous = self._checked_update(
                config.model, config.observer, self.estimate, self.epsilon3, self._previous_q, self._previous_dq,
                torque, position, velocity, dt, config.torque_limit, config.observer.estimate_limit,
                config.observer_acceleration_limit)
        else:  # the URDF's M0^-1 (tau - C0 dq - G0) at the interval's start by ABA, M0(q) by CRBA, h0(q, dq) by RNEA
            free = self._arm.forward_dynamics(self._previous_q, self._previous_dq, torque)
            inertia = np.ascontiguousarray(self._arm.mass_matrix(position))
            bias = self._arm.bias_forces(position, velocity)
            self.estimate, self.epsilon3, self.sliding_variable, joint, self._has_previous = self._checked_update_with(
                config.observer, self.estimate, self.epsilon3, free, inertia, bias, self._previous_q,
                self._previous_dq, position, velocity, dt, config.torque_limit, config.observer.estimate_limit,
                config.observer_acceleration_limit)
        # a non-finite state is no start for the next interval (_has_previous False): the next state is a first one
        self._since_restart += dt
        if joint < 0:
            return self.estimate
        if self._arm is None:  # an implausible estimate: the bounds at M0(q) and h0(q, dq)
            inertia, coriolis, gravity = nominal_terms(config.model, position, velocity)
            bias = coriolis @ velocity + gravity
        projected, reachable = plausible_estimate(config, self.estimate, inertia, bias, self._since_restart)
        if projected is not None:
            self.projections += 1
            self.estimate = projected
            return self.estimate
        self.fault = self._describe_fault(joint, inertia, reachable)
        self.restarts += 1
        self._since_restart = 0.0
        self.estimate, self.sliding_variable = np.zeros(n), np.zeros(n)
        self.epsilon3 = np.full(n, config.epsilon3_initial)
        return self.estimate

    def _describe_fault(self, joint: int, inertia: np.ndarray, reachable: np.ndarray) -> str:
        config = self.config
        name, value = config.joint_names[joint], self.estimate[joint]
        if not np.isfinite(value):
            return f"the estimate of joint {name!r} is {value} (a non-finite input or interval)"
        torque = float(inertia[joint] @ self.estimate)
        limit = config.observer.estimate_limit * config.torque_limit[joint]
        if abs(torque) > limit:
            return (f"the estimate of joint {name!r}, {value:.6g} rad/s^2, asks for {torque:.6g} N m, beyond "
                    f"observer.estimate_limit x tau_max = {limit:.6g} N m (an implausible input: a velocity spike or "
                    f"a wrong torque)")
        return (f"the estimate of joint {name!r}, {value:.6g} rad/s^2, is beyond observer.acceleration_limit x the "
                f"joint's reachable acceleration = {config.observer_acceleration_limit * reachable[joint]:.6g} rad/s^2 "
                f"(an implausible input: a velocity spike or a wrong torque)")

    def restart(self, position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """Take this state as the first of a new interval without updating (after a gap): the
        estimate is kept."""
        n = self._n
        self.fault = None
        self._previous_q[:], self._previous_dq[:] = joint_vector(position, n), joint_vector(velocity, n)
        self._has_previous = True
        return self.estimate


@dataclass(slots=True)  # one per state: a frozen dataclass costs several times as much to build
class ControlOutput:
    """One control period: tau (unsaturated, eq 41), sat(tau) (what is published), s, eta used,
    whether eta restarted from 0 because its update was not finite, and whether the estimate
    given was refused as implausible (the law ran with d_hat = 0)."""

    command: np.ndarray
    saturated: np.ndarray
    surface: np.ndarray
    eta: np.ndarray
    compensator_restarted: bool = False
    estimate_refused: bool = False

    @property
    def excess(self) -> np.ndarray:
        """dtau = tau - sat(tau) (eq 34)."""
        return self.command - self.saturated


class SaturatedController:
    """NFSMC + FTSC + saturation (eq 31-35, 41, 11) with the compensator state eta."""

    def __init__(self, config: SystemConfig):
        self.config = config
        self.eta = np.zeros(len(config.joint_names))
        self._n = n = len(config.joint_names)
        zeros = np.zeros(n)
        self._arm = None if config.arm is None else config.arm.copy()
        if self._arm is None:
            self._controller_step = entry_point(controller_step, config.model, config.controller, *[zeros] * 7,
                                                config.control_period)
        else:
            square = np.zeros((n, n))
            self._controller_step_with = entry_point(controller_step_with_terms, config.controller, square, square,
                                                     *[zeros] * 8, config.control_period)

    def step(self, position, velocity, desired_position, desired_velocity, desired_acceleration,
             disturbance_estimate, interval: float | None = None) -> ControlOutput:
        """tau of eq 41 at this state; eta advances over ``interval`` [s] (default: the control
        period)."""
        eta, n, config = self.eta, self._n, self.config
        q, dq = joint_vector(position, n), joint_vector(velocity, n)
        inputs = (joint_vector(desired_position, n), joint_vector(desired_velocity, n),
                  joint_vector(desired_acceleration, n), joint_vector(disturbance_estimate, n), joint_vector(eta, n),
                  config.control_period if interval is None else interval)
        if self._arm is None:
            command, saturated, surface, self.eta, restarted, refused = self._controller_step(
                config.model, config.controller, q, dq, *inputs)
        else:  # M0, C0, G0 of the URDF (Pinocchio)
            inertia, coriolis, gravity = self._arm.terms(q, dq)
            command, saturated, surface, self.eta, restarted, refused = self._controller_step_with(
                config.controller, np.ascontiguousarray(inertia), np.ascontiguousarray(coriolis),
                np.ascontiguousarray(gravity), q, dq, *inputs)
        return ControlOutput(command, saturated, surface, eta, bool(restarted), bool(refused))

    def safe_command(self, position: np.ndarray | None, action: str) -> np.ndarray:
        """The documented safe command: 0 N m, or gravity hold sat(G0(q)) when q is known."""
        n = len(self.config.joint_names)
        if action == "gravity" and position is not None:
            if self._arm is None:
                _, _, gravity = nominal_terms(self.config.model, position, np.zeros(n))
            else:
                gravity = np.ascontiguousarray(self._arm.gravity_torque(joint_vector(position, n)))
            return saturate(gravity, self.config.torque_limit)
        return np.zeros(n)
