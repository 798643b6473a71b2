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
    observer's eps3_hat_k in both cases. ``observer_restarts`` counts the updates whose estimate
    was implausible (:class:`fts_control.core.components.DisturbanceObserver`).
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
    observer_restarts: int = 0  # restarts of the observer on an implausible estimate
    events: dict = field(default_factory=dict)  # a sampled run's rule events (driver_sampling.py)

    @classmethod
    def from_rows(cls, time: np.ndarray, rows: np.ndarray, diverged_step: int = -1, **counts) -> Trace:
        """The trace of ``rows`` (:data:`TRACE_NAMES`, steps, n) at ``time``, cut at
        ``diverged_step`` (>= 0) with the last finite state kept in ``diverged_state``; ``counts``:
        observer_restarts, events."""
        trace = cls(time, *rows, **counts)
        if diverged_step < 0:
            return trace
        last = max(diverged_step - 1, 0)
        trace = trace.truncated(diverged_step)
        trace.diverged_step = diverged_step
        trace.diverged_state = {
            "time_s": float(time[diverged_step]),
            "last_finite_position": rows[0, last].tolist(),
            "last_finite_velocity": rows[1, last].tolist(),
            "last_command": rows[4, last].tolist(),
        }
        return trace

    @property
    def error(self) -> np.ndarray:
        return self.position - self.desired_position

    @property
    def diverged(self) -> bool:
        return self.diverged_step >= 0

    def truncated(self, steps: int) -> Trace:
        values = {name: getattr(self, name)[:steps] for name in ("time", *TRACE_NAMES)}
        return Trace(**values, diverged_step=self.diverged_step, diverged_state=self.diverged_state,
                     observer_restarts=self.observer_restarts, events=self.events)


@dataclass(frozen=True)
class Outcome:
    """What :func:`fts_control.analysis.summary.run_summary` reports of a run, without its trace.

    ``steps``: the periods the run was set to (config.steps); ``diverged_step``: -1, or the step at
    which the state left the divergence limit (then the rest is None). Per joint:
    ``settling_time_s`` (None: outside the band at the end), the eq 57-61 ``metrics`` by name,
    ``max_abs_applied_torque`` and ``final_abs_error_rad``; ``observer_restarts`` on an implausible
    estimate. :func:`fts_control.analysis.summary.outcome_of_trace` computes it from a trace,
    :func:`~fts_control.simulation.loop.compiled_outcome` from the compiled loop alone.
    """

    steps: int
    diverged_step: int
    settling_time_s: list[float | None] | None
    metrics: dict[str, list[float]] | None
    max_abs_applied_torque: list[float] | None
    final_abs_error_rad: list[float] | None
    observer_restarts: int = 0

    @property
    def diverged(self) -> bool:
        return self.diverged_step >= 0
