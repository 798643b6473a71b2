"""Stateful objects around the kernels: what a ROS node (or any other loop) steps once per period.

Each object holds its state explicitly and advances it with the same compiled kernel the
in-process simulator calls, so a node computes exactly what the simulator computes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .controllers import controller_step
from .models import nominal_terms
from .observers import observer_update
from .parameters import SystemConfig
from .plant import plant_step
from .references import desired_trajectory
from .functions import saturate
from .jit import entry_point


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

    def sample(self, step: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return desired_trajectory(self.scenario, step * self.period)

    def sample_at(self, time: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q_d, dq_d, ddq_d at ``time`` [s] since the scenario's start."""
        return desired_trajectory(self.scenario, time)


class ManipulatorPlant:
    """The true arm with actuator saturation and the scenario's external disturbance."""

    def __init__(self, config: SystemConfig):
        self.config = config
        self.step_index = 0
        self.position = config.initial_position.copy()
        self.velocity = config.initial_velocity.copy()
        self.applied_torque = np.zeros_like(self.position)  # over [t_{k-1}, t_k]; 0 before k = 0
        self._plant_step = entry_point(plant_step, config.model, config.scenario, 0.0, self.position, self.velocity,
                                       self.applied_torque, config.control_period, config.substeps)
        self._saturate = entry_point(saturate, self.applied_torque, config.torque_limit)

    @property
    def time(self) -> float:
        return self.step_index * self.config.control_period

    def apply(self, command: np.ndarray) -> None:
        """Hold sat(command) over one period (eq 11) and advance to the next step."""
        cfg = self.config
        applied = self._saturate(joint_vector(command, len(cfg.joint_names)), cfg.torque_limit)
        self.position, self.velocity = self._plant_step(
            cfg.model, cfg.scenario, self.time, self.position, self.velocity, applied,
            cfg.control_period, cfg.substeps,
        )
        self.applied_torque = applied
        self.step_index += 1


class DisturbanceObserver:
    """AFSMDO (eq 19-23): feed each period's measured q, dq and the torque applied before it."""

    def __init__(self, config: SystemConfig):
        self.config = config
        n = len(config.joint_names)
        self.estimate = np.zeros(n)
        self.epsilon3 = np.full(n, config.epsilon3_initial)
        self.sliding_variable = np.zeros(n)
        self._previous: tuple[np.ndarray, np.ndarray] | None = None
        self._n = n
        zeros = np.zeros(n)
        self._observer_update = entry_point(observer_update, config.model, config.observer, zeros, zeros,
                                            zeros, zeros, zeros, zeros, config.control_period)

    def update(self, position: np.ndarray, velocity: np.ndarray, applied_torque: np.ndarray,
               interval: float | None = None) -> np.ndarray:
        """d_hat at this state; ``applied_torque`` was held over the ``interval`` [s] (default:
        the control period) since the previous state."""
        n = self._n
        position, velocity = joint_vector(position, n), joint_vector(velocity, n)
        if self._previous is not None:
            previous_q, previous_dq = self._previous
            self.estimate, self.epsilon3, self.sliding_variable = self._observer_update(
                self.config.model, self.config.observer, self.estimate, self.epsilon3,
                previous_q, previous_dq, joint_vector(applied_torque, n), velocity,
                self.config.control_period if interval is None else interval,
            )
        self._previous = (position.copy(), velocity.copy())
        return self.estimate

    def restart(self, position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """Take this state as the first of a new interval without updating (after a gap): the
        estimate is kept."""
        n = self._n
        self._previous = (joint_vector(position, n).copy(), joint_vector(velocity, n).copy())
        return self.estimate


@dataclass(frozen=True)
class ControlOutput:
    """One control period: tau (unsaturated, eq 41), sat(tau) (what is published), s, eta used."""

    command: np.ndarray
    saturated: np.ndarray
    surface: np.ndarray
    eta: np.ndarray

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
        self._controller_step = entry_point(controller_step, config.model, config.controller, *[zeros] * 7,
                                            config.control_period)
        self._saturate = entry_point(saturate, zeros, config.torque_limit)

    def limit(self, command) -> np.ndarray:
        """sat(command) (eq 11): what may be published, whatever ``command`` holds (NaN -> 0 N m)."""
        return self._saturate(joint_vector(command, self._n), self.config.torque_limit)

    def step(self, position, velocity, desired_position, desired_velocity, desired_acceleration,
             disturbance_estimate, interval: float | None = None) -> ControlOutput:
        """tau of eq 41 at this state; eta advances over ``interval`` [s] (default: the control
        period)."""
        eta, n = self.eta, self._n
        command, saturated, surface, self.eta = self._controller_step(
            self.config.model, self.config.controller, joint_vector(position, n), joint_vector(velocity, n),
            joint_vector(desired_position, n), joint_vector(desired_velocity, n),
            joint_vector(desired_acceleration, n), joint_vector(disturbance_estimate, n), joint_vector(eta, n),
            self.config.control_period if interval is None else interval,
        )
        return ControlOutput(command, saturated, surface, eta)

    def safe_command(self, position: np.ndarray | None, action: str) -> np.ndarray:
        """The documented safe command: 0 N m, or gravity hold sat(G0(q)) when q is known."""
        n = len(self.config.joint_names)
        if action == "gravity" and position is not None:
            _, _, gravity = nominal_terms(self.config.model, position, np.zeros(n))
            return saturate(gravity, self.config.torque_limit)
        return np.zeros(n)
