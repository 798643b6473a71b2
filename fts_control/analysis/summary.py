"""The run summary that `simulate`, `bringup` and `analyze` all print and write as JSON."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .. import __version__
from ..core.parameters import SystemConfig
from ..simulation.loop import compiled_outcome, simulate
from ..simulation.trace import Outcome
from .metrics import performance_metrics, settling_time
from .theory import fixed_time_bounds


def _finite_or_none(values) -> list[float | None]:
    """JSON has no inf/NaN: a missing limit is written as null."""
    return [float(v) if math.isfinite(v) else None for v in np.asarray(values, dtype=float)]


def trace_duration(time: np.ndarray, period: float) -> float:
    """Seconds a trace covers: the span of its times plus one mean sample interval, which is
    steps x ``period`` for a simulated run and follows the stamps of a recorded realtime one."""
    if time.shape[0] < 2:
        return float(time.shape[0] * period)
    span = float(time[-1] - time[0])
    return span + span / (time.shape[0] - 1)


def outcome_of_trace(trace, config: SystemConfig) -> Outcome:
    """The :class:`Outcome` of a trace (fts_control.analysis.metrics on its arrays)."""
    if trace.diverged:
        return Outcome(config.steps, trace.diverged_step, None, None, None, None, trace.observer_restarts)
    return Outcome(config.steps, -1, settling_time(trace.time, trace.error, config.values["metrics.settling_band"]),
                   performance_metrics(trace.error, trace.applied_torque),
                   np.max(np.abs(trace.applied_torque), axis=0).tolist(), np.abs(trace.error[-1]).tolist(),
                   trace.observer_restarts)


def simulate_outcome(config: SystemConfig) -> Outcome:
    """The :class:`Outcome` of :func:`~fts_control.simulation.loop.simulate`'s run: from the
    compiled loop alone where there is one (no trace), else from the trace."""
    if config.compiled:
        return compiled_outcome(config)
    return outcome_of_trace(simulate(config), config)


def run_summary(trace, config: SystemConfig) -> dict[str, Any]:
    """Settling time, eq 57-61 metrics, torque extremes, divergence and the full parameter set."""
    band = config.values["metrics.settling_band"]
    summary: dict[str, Any] = {
        "fts_control_version": __version__,
        "steps": int(trace.time.shape[0]),
        "duration_s": trace_duration(trace.time, config.control_period),
        "settling_band_rad": band,
        "tau_max": _finite_or_none(config.torque_limit),
        "parameters": config.values,
        "theory_bounds_s": {k: (v if math.isfinite(v) else None) for k, v in fixed_time_bounds(config).as_dict().items()},
        "observer_restarts": trace.observer_restarts,
    }
    if trace.events:
        summary["sampling_events"] = trace.events
    if trace.diverged:
        summary.update(diverged=trace.diverged_state | {"step": trace.diverged_step},
                       settling_time_s=None, metrics=None, max_abs_applied_torque=None,
                       max_abs_commanded_torque=None)
        return summary
    outcome = outcome_of_trace(trace, config)
    summary.update(
        diverged=None,
        settling_time_s=outcome.settling_time_s,
        metrics=outcome.metrics,
        max_abs_applied_torque=outcome.max_abs_applied_torque,
        max_abs_commanded_torque=_finite_or_none(np.max(np.abs(trace.command), axis=0)),
        final_abs_error_rad=outcome.final_abs_error_rad,
    )
    return summary


def format_bounds(summary: dict[str, Any]) -> str:
    """The Theorem 3 line of a summary."""
    bounds = {k: "inf" if v is None else f"{v:.3g}" for k, v in summary["theory_bounds_s"].items()}
    return ("fixed-time bounds [s]: T_DO {observer} + T_a {compensator} + T_r {reaching} + T_s {sliding} = T {total}"
            " (Theorem 3; docs/study.md)".format(**bounds))


def format_summary(summary: dict[str, Any], joint_names: tuple[str, ...]) -> str:
    """A one-screen text rendering of :func:`run_summary`."""
    lines = [f"steps {summary['steps']}  ({summary['duration_s']:.3f} s)", format_bounds(summary)]
    if summary.get("sampling_events"):
        events = ", ".join(f"{name} {count}" for name, count in sorted(summary["sampling_events"].items()))
        lines.append(f"driver sampling (realtime rules): {events}")
    if summary.get("observer_restarts"):
        lines.append(f"observer restarts on an implausible estimate: {summary['observer_restarts']}")
    if summary["diverged"]:
        d = summary["diverged"]
        lines.append(
            f"DIVERGED at step {d['step']} (t = {d['time_s']:.4f} s): last finite q = {d['last_finite_position']}, "
            f"dq = {d['last_finite_velocity']}, command = {d['last_command']}"
        )
        return "\n".join(lines)
    width = max(len(name) for name in joint_names)
    settle = summary["settling_time_s"]
    lines.append(f"{'joint':<{width}}  {'settle[s]':>9} {'IAE':>11} {'AAE':>10} {'ECI':>11} {'AECI':>9} {'AICE':>9} {'max|tau|':>9} {'tau_max':>8}")
    m = summary["metrics"]
    for j, name in enumerate(joint_names):
        s = "never" if settle[j] is None else f"{settle[j]:.3f}"
        limit = summary["tau_max"][j]
        lines.append(
            f"{name:<{width}}  {s:>9} {m['IAE'][j]:>11.4g} {m['AAE'][j]:>10.4g} {m['ECI'][j]:>11.4g} "
            f"{m['AECI'][j]:>9.4g} {m['AICE'][j]:>9.4g} {summary['max_abs_applied_torque'][j]:>9.4g} "
            f"{'none' if limit is None else f'{limit:g}':>8}"
        )
    return "\n".join(lines)
