"""`fts-control bench-graph`: lockstep steps/s and realtime rates and latency of the node graph."""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

from ..bringup import BringupError, NODE_NAMES, default_domain_id, run_graph
from ..core.parameters import SystemConfig, build
from .common import add_parameter_options, add_priority_option, configured


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("bench-graph", help="benchmark the node graph (lockstep and realtime)",
                                   description=__doc__)
    add_parameter_options(parser)
    parser.add_argument("--lockstep-duration", type=float, default=10.0, help="simulated seconds per lockstep run")
    parser.add_argument("--realtime-duration", type=float, default=60.0, help="seconds per realtime run")
    parser.add_argument("--repeats", type=int, default=1, help="runs of each mode; medians are printed")
    parser.add_argument("--json", type=Path, help="write every run and the medians as JSON")
    add_priority_option(parser)
    parser.set_defaults(handler=run)


def bench(config: SystemConfig, lockstep_duration: float, realtime_duration: float, repeats: int,
          priority: int = 0) -> dict:
    """Medians over ``repeats`` runs; the monitor listens to the status only (no trace load)."""
    runs: dict[str, list[dict]] = {"lockstep": [], "realtime": []}
    for mode, duration in (("lockstep", lockstep_duration), ("realtime", realtime_duration)):
        if duration <= 0:
            continue
        for _ in range(repeats):
            result = run_graph(build({**config.values, "duration": duration}), mode, default_domain_id(), trace=False,
                               priority=priority)
            result.monitor.close()
            plant = result.statuses.get("plant_node", {})
            runs[mode].append({
                "steps_per_s": plant.get("steps_per_s", 0.0),
                "elapsed_s": plant.get("elapsed_s", 0.0),
                "rate_hz": {name: result.statuses.get(name, {}).get("rate_hz", 0.0) for name in NODE_NAMES},
                "latency_ms": plant.get("latency_ms", {}),
                "late_commands": plant.get("counters", {}).get("late_commands", 0),
                "fifo_priority": {name: result.statuses.get(name, {}).get("fifo_priority", 0) for name in NODE_NAMES},
                "failures": result.failures,
            })
    return {"runs": runs, "median": {mode: _median(samples) for mode, samples in runs.items() if samples}}


def _median(samples: list[dict]) -> dict:
    median = statistics.median
    return {
        "steps_per_s": median(s["steps_per_s"] for s in samples),
        "elapsed_s": median(s["elapsed_s"] for s in samples),
        "rate_hz": {name: median(s["rate_hz"][name] for s in samples) for name in NODE_NAMES},
        "latency_p50_ms": median(s["latency_ms"].get("p50", float("nan")) for s in samples),
        "latency_p99_ms": median(s["latency_ms"].get("p99", float("nan")) for s in samples),
        "late_commands": median(s["late_commands"] for s in samples),
    }


def format_bench(result: dict) -> str:
    applied = {run["fifo_priority"][name] for runs in result["runs"].values() for run in runs for name in NODE_NAMES}
    lines = [f"nodes under SCHED_FIFO priority {sorted(applied)}" if applied != {0} else "nodes under the default scheduler"]
    for mode, m in result["median"].items():
        rates = ", ".join(f"{name} {rate:.1f}" for name, rate in m["rate_hz"].items())
        lines.append(f"{mode}: {m['steps_per_s']:.0f} steps/s ({m['elapsed_s']:.2f} s), rates [Hz] {rates}; "
                     f"state->command latency p50 {m['latency_p50_ms']:.3f} ms, p99 {m['latency_p99_ms']:.3f} ms; "
                     f"late commands {m['late_commands']}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    config = configured(args)
    if config is None:
        return 2
    try:
        result = bench(config, args.lockstep_duration, args.realtime_duration, args.repeats, args.priority)
    except BringupError as error:
        print(f"fts-control bench-graph: {error}")
        return 1
    print(format_bench(result))
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))
    return 0
