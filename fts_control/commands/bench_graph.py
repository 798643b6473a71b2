"""`fts-control bench-graph`: the node graph's speed and the realtime controller's figures.

Runs, each ``--repeats`` times (with ``--priority N`` each also under SCHED_FIFO N, right after
it under the default scheduler), medians printed:

* lockstep: the package's plant in simulation time, steps/s;
* realtime, the package's own graph (plant_node as the driver at 1 / control_period);
* realtime, the controller driving mujoco_arm_node at each ``--driver-rates`` rate.

For the realtime runs: the arm's rate, state->command latency (p50, p99: state published to the
next command's arrival at the arm), late commands (periods in which no new command came), the
controller's commands per state, safe-command episodes and |e| from 1 s on (from the recording).
For every run, per process of the bring-up: CPU time (utime + stime from /proc) over the
middle half of the run, per state the arm published in it [µs] and per second [share of a core].
Measurements, not verdicts: timing depends on the machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
from pathlib import Path

from ..bringup.errors import BringupError
from ..bringup.node_commands import PLANTS
from ..bringup.processes import default_domain_id
from ..bringup.run import run_graph
from ..bringup.summary import summarize
from ..core.parameters import SystemConfig, build
from ..nodes.executables import ARM_NODES, CONTROLLER_NODE, OBSERVER_NODE
from ..exit_codes import EXIT_FAILED, EXIT_OK, EXIT_PARAMETER_ERROR
from ..process_cpu import cpu_per_state
from .common import add_parameter_options, add_priority_option, configured


PER_STATE_NODES = (*ARM_NODES.values(), OBSERVER_NODE, CONTROLLER_NODE)  # one output per state


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("bench-graph", help="benchmark the node graph (lockstep and realtime)",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_parameter_options(parser)
    parser.add_argument("--lockstep-duration", type=float, default=10.0, help="simulated seconds per lockstep run (0: none)")
    parser.add_argument("--realtime-duration", type=float, default=60.0, help="seconds per realtime run (0: none)")
    parser.add_argument("--driver-rates", default="1000,250",
                        help="mujoco_arm_node rates [Hz] to run the controller against, comma-separated (empty: none)")
    parser.add_argument("--repeats", type=int, default=1, help="runs of each kind; medians are printed")
    parser.add_argument("--json", type=Path, help="write every run and the medians as JSON")
    parser.add_argument("--combined-control", action="store_true",
                        help="the observer and the controller in one process, as `fts-control bringup --combined-control`")
    add_priority_option(parser, help="also run every kind with the nodes under SCHED_FIFO with this priority, each "
                                     "run right after the same run under the default scheduler (needs CAP_SYS_NICE "
                                     "or an rtprio limit; 0, the default: the default scheduler only)")
    parser.set_defaults(handler=run)


def _kinds(config: SystemConfig, lockstep_duration: float, realtime_duration: float,
           driver_rates: list[float]) -> list[tuple[str, str, str, SystemConfig]]:
    """(label, mode, plant, config) of every kind of run."""
    kinds = []
    if lockstep_duration > 0:
        kinds.append(("lockstep", "lockstep", "sim", build({**config.values, "duration": lockstep_duration})))
    if realtime_duration > 0:
        kinds.append(("realtime plant_node", "realtime", "sim", build({**config.values, "duration": realtime_duration})))
        for rate in driver_rates:
            kinds.append((f"realtime mujoco_arm_node {rate:g} Hz", "realtime", "mujoco",
                          build({**config.values, "duration": realtime_duration, "driver.rate": rate})))
    return kinds


def measure(mode: str, plant: str, config: SystemConfig, priority: int, combined_control: bool = False) -> dict:
    """One run's figures."""
    result = run_graph(config, mode, default_domain_id(), trace=False, priority=priority, plant=plant, sample_cpu=True,
                       combined_control=combined_control)
    summary = summarize(result)
    arm = result.statuses.get(PLANTS[plant], {})
    states = arm.get("states_published", arm.get("step", 0))
    late = arm.get("counters", {}).get("late_commands", 0)
    cpu = cpu_per_state(result.cpu_samples)
    return {
        "mode": mode,
        "priority": priority,
        "steps_per_s": arm.get("steps_per_s"),
        "rate_hz": summary["rate_hz"],
        "latency_ms": arm.get("latency_ms", {}),
        "late_commands": late,
        "late_share": late / states if states else None,
        "commands_per_state": summary["commands_per_state"],
        "safe_episodes": summary["safe_episodes"],
        "error_after_1s_rad": summary["error_after_1s_rad"],
        "cpu": None if cpu is None else dataclasses.asdict(cpu),  # per process over the middle half
        "fifo_priority": summary["fifo_priority"],  # of the arm and the nodes beside it (those --priority sets)
        "failures": result.failures,
    }


def _scheduler_label(priority: int) -> str:
    return f"SCHED_FIFO {priority}" if priority else "default scheduler"


def bench(config: SystemConfig, lockstep_duration: float, realtime_duration: float, repeats: int,
          priority: int = 0, driver_rates: list[float] = (1000.0, 250.0), combined_control: bool = False) -> dict:
    """Every run of every kind, under the default scheduler and, with ``priority``, under
    SCHED_FIFO ``priority`` right after it (a repeat runs every kind in turn, so the host's load
    falls on all alike); and their medians, by "kind, scheduler"."""
    runs: dict[str, list[dict]] = {}
    kinds = _kinds(config, lockstep_duration, realtime_duration, list(driver_rates))
    for _ in range(repeats):
        for label, mode, plant, kind_config in kinds:
            for fifo in (0, priority) if priority else (0,):
                runs.setdefault(f"{label}, {_scheduler_label(fifo)}", []).append(
                    measure(mode, plant, kind_config, fifo, combined_control))
    return with_medians(runs)


def with_medians(runs: dict[str, list[dict]]) -> dict:
    """The runs (each :func:`measure`'s figures) by label, and per label their medians."""
    return {"runs": runs, "median": {label: _median(samples) for label, samples in runs.items()}}


def _median_of(values) -> float | None:
    values = [value for value in values if value is not None]
    return statistics.median(values) if values else None


def _median_cpu(samples: list[dict]) -> dict[str, dict[str, float]]:
    """Per process, the medians of its CPU figures over the runs that have them."""
    figures = [s["cpu"]["processes"] for s in samples if s["cpu"]]
    names = sorted({name for processes in figures for name in processes})
    return {name: {key: _median_of(processes.get(name, {}).get(key) for processes in figures)
                   for key in ("cpu_us_per_state", "core_share")} for name in names}


def _median(samples: list[dict]) -> dict:
    errors = [s["error_after_1s_rad"] for s in samples if s["error_after_1s_rad"] and s["error_after_1s_rad"]["max"]]
    return {
        "mode": samples[0]["mode"],
        "steps_per_s": _median_of(s["steps_per_s"] for s in samples),
        "slowest_rate_hz": _median_of(min((rate for name, rate in s["rate_hz"].items() if name in PER_STATE_NODES),
                                          default=None) for s in samples),
        "latency_p50_ms": _median_of(s["latency_ms"].get("p50") for s in samples),
        "latency_p99_ms": _median_of(s["latency_ms"].get("p99") for s in samples),
        "late_share": _median_of(s["late_share"] for s in samples),
        "commands_per_state": _median_of(s["commands_per_state"] for s in samples),
        "safe_episodes": _median_of(s["safe_episodes"] for s in samples),
        "error_p99_rad": _median_of(max(e["p99"]) for e in errors),
        "error_max_rad": _median_of(max(e["max"]) for e in errors),
        "cpu": _median_cpu(samples),
    }


def _figure(value, form: str) -> str:
    return "n/a" if value is None else format(value, form)


def _format_cpu(cpu: dict[str, dict[str, float]]) -> str:
    if not cpu:
        return "  CPU: n/a (no two statuses of the arm in the middle half of the run)"
    ranked = sorted(cpu.items(), key=lambda item: -(item[1]["cpu_us_per_state"] or 0.0))
    return "  CPU per state, middle half of the run: " + ", ".join(
        f"{name} {_figure(figures['cpu_us_per_state'], '.0f')} µs "
        f"({_figure(figures['core_share'] and 100 * figures['core_share'], '.1f')} % of a core)"
        for name, figures in ranked)


def format_bench(result: dict) -> str:
    refused = sorted({name for runs in result["runs"].values() for run in runs if run["priority"]
                      for name, got in run["fifo_priority"].items() if got != run["priority"]})
    lines = [f"SCHED_FIFO was refused to {', '.join(refused)} in some runs (no CAP_SYS_NICE or rtprio limit): "
             "they ran under the default scheduler there"] if refused else []
    for label, m in result["median"].items():
        if m["mode"] == "lockstep":
            figures = f"{_figure(m['steps_per_s'], '.0f')} steps/s"
        else:
            figures = (
                f"slowest per-state node {_figure(m['slowest_rate_hz'], '.1f')} Hz; state->command p50 "
                f"{_figure(m['latency_p50_ms'], '.3f')} ms, p99 {_figure(m['latency_p99_ms'], '.3f')} ms; late commands "
                f"{_figure(m['late_share'] and 100 * m['late_share'], '.2f')} %; commands per state "
                f"{_figure(m['commands_per_state'], '.4f')}; safe episodes {_figure(m['safe_episodes'], '.0f')}; "
                f"|e| from 1 s p99 {_figure(m['error_p99_rad'], '.4f')} rad, max {_figure(m['error_max_rad'], '.4f')} rad")
        lines += [f"{label}: {figures}", _format_cpu(m["cpu"])]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    config = configured(args)
    if config is None:
        return EXIT_PARAMETER_ERROR
    rates = [float(rate) for rate in args.driver_rates.split(",") if rate.strip()]
    try:
        result = bench(config, args.lockstep_duration, args.realtime_duration, args.repeats, args.priority, rates,
                       args.combined_control)
    except BringupError as error:
        print(f"fts-control bench-graph: {error}")
        return EXIT_FAILED
    print(format_bench(result))
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))
    return EXIT_OK
