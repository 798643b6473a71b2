"""A finished run of the graph as the keys of ``fts-control simulate --json`` plus per-node
rates, counters and the state->command latency (:func:`summarize`), and as one screen of text
(:func:`format_summary`). No ROS: the run's monitor is only read."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from ..analysis.benchmark_verdict import TRACKING_FROM
from ..analysis.metrics import tracking_error_after
from ..analysis.summary import format_bounds, run_summary
from ..nodes.executables import CONTROL_NODES, CONTROLLER_NODE
from ..simulation.loop import TRACE_NAMES, Trace
from .node_commands import PLANTS

if TYPE_CHECKING:
    from .run import GraphRun


def monitored_trace(run: GraphRun) -> Trace:
    """The monitor's samples as a simulation Trace (complete steps only; what the graph does
    not publish, such as the true disturbance, is NaN)."""
    config, monitor = run.config, run.monitor
    steps = config.steps
    applied = monitor.effort[1:steps + 1]  # effort of state k+1 = torque held over [t_k, t_{k+1}]
    columns = {"position": monitor.position[:steps], "velocity": monitor.velocity[:steps],
               "desired_position": monitor.desired_position[:steps], "applied_torque": applied,
               "disturbance_estimate": monitor.disturbance_estimate[:steps]}
    complete = np.all([np.all(np.isfinite(column), axis=1) for column in columns.values()], axis=0)
    unknown = np.full((int(complete.sum()), len(config.joint_names)), np.nan)
    values = {name: unknown for name in TRACE_NAMES}
    values.update({name: column[complete] for name, column in columns.items()})
    return Trace(time=np.arange(steps)[complete] * config.control_period, **values)


def summarize(run: GraphRun) -> dict[str, Any]:
    """The summary of ``fts-control simulate --json`` (:func:`run_summary`) plus the graph's figures."""
    from ..recording.errors import LogError
    from ..recording.run_log import load_run

    config, monitor = run.config, run.monitor
    trace, safe_episodes, recorded_per_state = monitored_trace(run), None, None
    if not monitor.trace and run.recording is not None:
        try:
            recorded = load_run(run.recording)
            trace, safe_episodes = recorded.trace, recorded.safe_episodes
            recorded_per_state = recorded.commands_per_state() if run.mode == "realtime" else None
        except LogError as error:
            run.failures.append(f"the run's recording holds no complete state: {error}")
    names = [name for name in (PLANTS[run.plant], *CONTROL_NODES) if name]
    plant = run.statuses.get(PLANTS[run.plant] or "", {})
    controller = run.statuses.get(CONTROLLER_NODE, {}).get("counters", {})
    arm_states = plant.get("states_published", plant.get("step", 0))
    result = run_summary(trace, config) if trace.time.size else {"settling_time_s": None, "metrics": None,
                                                                  "max_abs_applied_torque": None,
                                                                  "tau_max": config.torque_limit.tolist(),
                                                                  "parameters": config.values}
    result.update({
        "mode": run.mode,
        "plant": run.plant,
        "recording": None if run.recording is None else str(run.recording),
        "safe_episodes": safe_episodes,
        # realtime, recorded: from the recording (RecordedRun.commands_per_state); else the
        # controller's computed commands per state the arm published, from their last statuses
        "commands_per_state": recorded_per_state if recorded_per_state is not None else (
            controller.get("controlled", 0) / arm_states if arm_states else None),
        "error_after_1s_rad": tracking_error_after(trace.time, trace.error, TRACKING_FROM) if trace.time.size else None,
        "steps": int(plant.get("step", 0)),
        "steps_target": config.steps,
        "samples_missing": int(config.steps - trace.time.size) if monitor.trace else None,  # None: not traced
        "wall_time_s": run.wall_time_s,
        "steps_per_s": plant.get("steps_per_s", 0.0),
        "rate_hz": {name: run.statuses.get(name, {}).get("rate_hz", 0.0) for name in names},
        "latency_ms": plant.get("latency_ms", {}),
        "safe_commands": int(monitor.safe[:config.steps].sum()) if monitor.trace else controller.get("safe_commands", 0),
        "counters": {name: run.statuses.get(name, {}).get("counters", {}) for name in names},
        "fifo_priority": {name: run.statuses.get(name, {}).get("fifo_priority", 0) for name in names},
        "late_commands": plant.get("counters", {}).get("late_commands"),
        "exit_codes": run.exit_codes,
        "forced_teardowns": run.forced_teardowns,
        "failures": run.failures,
        "logs": str(run.log_dir),
    })
    return result


def _joint_list(values: Sequence[float | None] | None, unit: str, none: str = "never") -> str:
    if values is None:
        return "n/a"
    return ", ".join(none if v is None else f"{v:.4g}{unit}" for v in values)


def format_summary(summary: Mapping[str, Any]) -> str:
    """One screen of text."""
    latency = summary["latency_ms"] or {}
    lines = [
        f"fts_control graph, {summary['mode']} mode: " + (
            f"{summary['steps']} of {summary['steps_target']} steps in {summary['wall_time_s']:.1f} s wall "
            f"({summary['steps_per_s']:.0f} steps/s), " if summary["mode"] == "lockstep" else
            f"{summary['steps']} arm states in {summary['wall_time_s']:.1f} s wall (start-up included), ")
        + ("the monitor traced statuses only" if summary["samples_missing"] is None
           else f"{summary['samples_missing']} samples missing at the monitor"),
        "rates [Hz]: " + ", ".join(f"{name} {rate:.1f}" for name, rate in summary["rate_hz"].items()),
        "state->command latency [ms]: " + (
            f"p50 {latency['p50']:.3f}, p90 {latency['p90']:.3f}, p99 {latency['p99']:.3f}, max {latency['max']:.3f} "
            f"({latency['count']} steps)" if latency.get("count") else "n/a"),
        f"settling time: {_joint_list(summary['settling_time_s'], ' s')}",
    ]
    if summary.get("theory_bounds_s"):
        lines.append(format_bounds(summary))
    if summary["metrics"]:
        for name, values in summary["metrics"].items():
            lines.append(f"  {name:5s} {_joint_list(values, '')}")
    lines.append(f"max |applied torque| [N m]: {_joint_list(summary['max_abs_applied_torque'], '')} "
                 f"(tau_max {_joint_list(summary['tau_max'], '', none='inf')})")
    episodes = summary.get("safe_episodes")
    lines.append(f"safe commands: {summary['safe_commands']}" + (
        "" if summary["plant"] == "sim" else
        f" (the arm is stopped first and the controller holds it until it stops too; safe episodes while "
        f"the arm ran, from the recording: {'n/a' if episodes is None else episodes})"))
    fifo = {name: priority for name, priority in summary["fifo_priority"].items() if priority}
    lines.append("scheduler: " + (", ".join(f"{name} SCHED_FIFO {priority}" for name, priority in fifo.items())
                                  + ", the others normal" if fifo else "normal for every node"))
    for name, counters in summary["counters"].items():
        interesting = {k: v for k, v in counters.items() if v}
        if interesting:
            lines.append(f"  {name}: {interesting}")
    if summary["forced_teardowns"]:
        lines.append("rclpy teardown hung and was cut short after the run (no node error): "
                     + ", ".join(summary["forced_teardowns"]))
    lines.append(f"logs: {summary['logs']}")
    lines += [f"FAILED: {failure}" for failure in summary["failures"]] or ["OK"]
    return "\n".join(lines)
