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


class TrajectoryGenerator:
    """q_d, dq_d, ddq_d of the configured scenario at step k (t_k = k dt)."""

    def __init__(self, config: SystemConfig):
        self.scenario = config.scenario
        self.period = config.control_period

    def sample(self, step: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return desired_trajectory(self.scenario, step * self.period)


class ManipulatorPlant:
    """The true arm with actuator saturation and the scenario's external disturbance."""

    def __init__(self, config: SystemConfig):
        self.config = config
        self.step_index = 0
        self.position = config.initial_position.copy()
        self.velocity = config.initial_velocity.copy()
        self.applied_torque = np.zeros_like(self.position)  # over [t_{k-1}, t_k]; 0 before k = 0

    @property
    def time(self) -> float:
        return self.step_index * self.config.control_period

    def apply(self, command: np.ndarray) -> None:
        """Hold sat(command) over one period (eq 11) and advance to the next step."""
        cfg = self.config
        applied = saturate(np.asarray(command, dtype=np.float64), cfg.torque_limit)
        self.position, self.velocity = plant_step(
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

    def update(self, position: np.ndarray, velocity: np.ndarray, applied_torque: np.ndarray) -> np.ndarray:
        """d_hat at this step; ``applied_torque`` was held over the period that ended now."""
        if self._previous is not None:
            previous_q, previous_dq = self._previous
            self.estimate, self.epsilon3, self.sliding_variable = observer_update(
                self.config.model, self.config.observer, self.estimate, self.epsilon3,
                previous_q, previous_dq, applied_torque, velocity, self.config.control_period,
            )
        self._previous = (position.copy(), velocity.copy())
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

    def step(self, position, velocity, desired_position, desired_velocity, desired_acceleration,
             disturbance_estimate) -> ControlOutput:
        eta = self.eta
        command, saturated, surface, self.eta = controller_step(
            self.config.model, self.config.controller, position, velocity, desired_position,
            desired_velocity, desired_acceleration, disturbance_estimate, eta,
            self.config.control_period,
        )
        return ControlOutput(command, saturated, surface, eta)

    def safe_command(self, position: np.ndarray | None, action: str) -> np.ndarray:
        """The documented safe command: 0 N m, or gravity hold sat(G0(q)) when q is known."""
        n = len(self.config.joint_names)
        if action == "gravity" and position is not None:
            _, _, gravity = nominal_terms(self.config.model, position, np.zeros(n))
            return saturate(gravity, self.config.torque_limit)
        return np.zeros(n)
