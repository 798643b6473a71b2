"""The per-step record of one closed-loop run, shared by the simulator and the recording reader."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# A state beyond this is reported as divergence (rad, rad/s); also any NaN/inf.
DIVERGENCE_LIMIT = 1.0e6

TRACE_NAMES = (
    "position", "velocity", "desired_position", "desired_velocity", "command", "applied_torque",
    "disturbance_estimate", "true_disturbance", "epsilon3_estimate", "eta", "surface",
)


@dataclass
class Trace:
    """Per-step samples of one run; arrays of shape (steps, n) and ``time`` of shape (steps,).

    ``disturbance_estimate[k]`` is the d_hat the controller used at step k: d_hat_k with
    ``controller.estimate_delay`` = 0, d_hat_{k-1} with 1. ``epsilon3_estimate[k]`` is the
    observer's eps3_hat_k in both cases.
    """

    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    desired_position: np.ndarray
    desired_velocity: np.ndarray
    command: np.ndarray
    applied_torque: np.ndarray
    disturbance_estimate: np.ndarray
    true_disturbance: np.ndarray
    epsilon3_estimate: np.ndarray
    eta: np.ndarray
    surface: np.ndarray
    diverged_step: int = -1
    diverged_state: dict = field(default_factory=dict)

    @property
    def error(self) -> np.ndarray:
        return self.position - self.desired_position

    @property
    def diverged(self) -> bool:
        return self.diverged_step >= 0

    def truncated(self, steps: int) -> Trace:
        values = {name: getattr(self, name)[:steps] for name in ("time", *TRACE_NAMES)}
        return Trace(**values, diverged_step=self.diverged_step, diverged_state=self.diverged_state)
