"""The plant for any URDF: the true arm (eq 16 with friction) under a held, saturated torque.

:class:`UrdfPlant` is :class:`fts_control.core.components.ManipulatorPlant` for a
:class:`~fts_control.core.urdf_model.UrdfArm`: each period it clips the command to tau_max
(eq 11), holds it, adds tau_d(t) if given, and integrates ABA's ddq with classical RK4 in
``substeps`` equal steps, the scheme of :func:`fts_control.core.plant.plant_step`. Deterministic:
the same state and commands give the same numbers. No ROS import.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .core.functions import saturate
from .core.urdf_model import UrdfArm

Disturbance = Callable[[float], np.ndarray]  # t [s] -> tau_d(t) [N m], one value per joint

# Classical RK4: where each stage is evaluated (fraction of h) and how the stages are weighted.
_STAGE_OFFSET = (0.0, 0.5, 0.5, 1.0)
_STAGE_WEIGHT = (1.0, 2.0, 2.0, 1.0)


class UrdfPlant:
    """The true arm, stepped once per control period ``dt`` [s] with a held, saturated torque.

    arm: the true arm (:meth:`UrdfArm.scaled` of the nominal one); substeps: RK4 steps per
    period; torque_limit: tau_max per joint [N m] (default: the URDF's effort limits);
    disturbance: tau_d(t) added to the applied torque at every RK4 stage (default: none);
    position, velocity: the initial state (default: zero). Arrays are in ``arm.joint_names``
    order.
    """

    def __init__(self, arm: UrdfArm, dt: float, substeps: int = 4, *,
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
            torque = torque + self.arm.joint_vector(self.disturbance(t), "disturbance")
        return self.arm.forward_dynamics(q, dq, torque)

    def apply(self, command: Sequence[float]) -> None:
        """Hold sat(command) over one period (eq 11) and advance to the next step."""
        applied = self.limit(command)
        q, dq = self.position.copy(), self.velocity.copy()
        h = self.dt / self.substeps
        for i in range(self.substeps):
            start = self.time + i * h
            q_slopes, dq_slopes = [], []
            for offset in _STAGE_OFFSET:
                if q_slopes:
                    stage_q = q + offset * h * q_slopes[-1]
                    stage_dq = dq + offset * h * dq_slopes[-1]
                else:
                    stage_q, stage_dq = q, dq
                q_slopes.append(stage_dq)
                dq_slopes.append(self.acceleration(start + offset * h, stage_q, stage_dq, applied))
            q = q + (h / 6.0) * sum(w * s for w, s in zip(_STAGE_WEIGHT, q_slopes))
            dq = dq + (h / 6.0) * sum(w * s for w, s in zip(_STAGE_WEIGHT, dq_slopes))
        self.position, self.velocity = q, dq
        self.applied_torque = applied
        self.step_index += 1
