"""observer_node's and controller_node's CPU per state against empty_node swapped into the same
bring-up (``fts-control bench --only nodes``).

A round runs the realtime graph against mujoco_arm_node three times: as it is, with
:mod:`~fts_control.nodes.empty_node` in place of controller_node, and with it in place of
observer_node; the same arm at the same rate, the same trajectory_node, the other control node
and recorder_node unchanged, the same scheduler. The order rotates from round to round, so that
the host's load falls on each alike. From each run bring-up's CPU sampler gives every process's
CPU per state the arm published over the middle half of the run, in all and per thread group
(:func:`fts_control.process_cpu.cpu_per_state`). A node's ratio in a round is the empty node's
CPU per state over the node's, in the run as it is of the same round; the figure is the median
of the rounds' ratios (1: the node costs what taking its inputs and sending its outputs costs).

:func:`part_costs` is the experiment that finds what a node's CPU per state above the floor
goes to: the empty node in the node's place plain and with one part of the node's work added at
a time (``empty_node --adds``), beside the graph as it is, in interleaved rounds
(``python -m fts_control.analysis.bench_nodes ROLE 'PART;PART,PART;...'``).

rclpy is imported by bring-up only, when a run starts.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
from contextlib import contextmanager
from typing import Iterable, Sequence

from ..core.parameters import SystemConfig, build
from ..nodes.executables import CONTROLLER_NODE, EMPTY_NODE, MUJOCO_ARM_NODE, OBSERVER_NODE, TRAJECTORY_NODE

ROLES = (CONTROLLER_NODE, OBSERVER_NODE)  # the nodes measured against the empty node, in figure order
PRIORITIZED = (MUJOCO_ARM_NODE, TRAJECTORY_NODE, *ROLES)  # the nodes bring-up's priority applies to (not the recorder)


def empty_process(role: str) -> str:
    """The CPU figures' name of empty_node started in place of ``role`` (bring-up's
    :func:`~fts_control.bringup.node_commands.substitute_command`)."""
    return f"{EMPTY_NODE}.{role}"


def round_order(round_index: int) -> list[str | None]:
    """The runs of round ``round_index``: None, the graph as it is, and each role replaced, in an
    order that rotates by one each round."""
    kinds: list[str | None] = [None, *ROLES]
    shift = round_index % len(kinds)
    return kinds[shift:] + kinds[:shift]


@contextmanager
def empty_node_adds(adds: str):
    """The environment variable that empty_node's ``--adds`` defaults to, set to ``adds`` while
    the block runs (bring-up's children inherit this process's environment)."""
    from ..bringup.monitor import environment_variable
    from ..nodes.empty_node import ADDS_ENVIRONMENT

    with environment_variable(ADDS_ENVIRONMENT, adds):
        yield


def graph_cpu(config: SystemConfig, priority: int, replaced: str | None, adds: str = "") -> dict:
    """One realtime run of ``config`` against mujoco_arm_node, ``replaced`` (a role or None) run
    as empty_node (with the parts ``adds`` of the node's work, comma-separated): every process's
    CPU per state and per thread group, the arm's rate and late commands, each node's SCHED_FIFO
    priority, the run's failures; ``error`` if it did not run."""
    from ..bringup.errors import BringupError
    from ..bringup.processes import default_domain_id
    from ..bringup.run import run_graph
    from ..process_cpu import cpu_per_state

    substitutes = {replaced: EMPTY_NODE} if replaced else None
    with tempfile.TemporaryDirectory(prefix="fts_control_bench_nodes_") as folder, empty_node_adds(adds):
        try:
            result = run_graph(config, "realtime", default_domain_id(), trace=False, log_dir=folder, priority=priority,
                               plant="mujoco", sample_cpu=True, sample_threads=True, substitutes=substitutes)
        except BringupError as error:
            return {"replaced": replaced, "error": str(error)}
    cpu = cpu_per_state(result.cpu_samples)
    arm = result.statuses.get(MUJOCO_ARM_NODE, {})
    return {
        "replaced": replaced,
        "states": cpu.states if cpu else 0,
        "window_s": list(cpu.window_s) if cpu else None,
        "processes": {} if cpu is None else {
            name: {"us": figures.cpu_us_per_state, "core_share": figures.core_share, "threads": figures.threads}
            for name, figures in cpu.processes.items()},
        "arm_rate_hz": arm.get("rate_hz"),
        "late_commands": arm.get("counters", {}).get("late_commands"),
        "fifo_priority": {name: status.get("fifo_priority") for name, status in result.statuses.items()},
        "failures": result.failures,
    }


def _median(values: Iterable[float | None]) -> float | None:
    values = [value for value in values if value is not None]
    return statistics.median(values) if values else None


def role_figures(role: str, rounds: list[dict[str | None, dict]]) -> dict:
    """``role``'s figures over the ``rounds`` (each {None or role: :func:`graph_cpu`}): the
    medians of its CPU per state as it is and of the empty node's in its place, the median of the
    rounds' ratios (empty / node), per thread group the medians of both, and the rounds that
    gave a ratio; the arm's median rate in the runs as they are and in those with the empty node
    (a host that cannot keep the graph's rate shows there: per-second work then falls on fewer
    states)."""
    pairs = []
    for runs in rounds:
        node = runs.get(None, {}).get("processes", {}).get(role)
        empty = runs.get(role, {}).get("processes", {}).get(empty_process(role))
        if node and empty and node["us"] > 0 and empty["us"] > 0:
            pairs.append((node, empty))
    if not pairs:
        return {"node_us": None, "empty_us": None, "ratio": None, "node_over_empty": None, "threads": {}, "rounds": 0,
                "arm_rate_hz": {}}
    ratios = [empty["us"] / node["us"] for node, empty in pairs]
    groups = sorted({group for node, empty in pairs for group in (*node["threads"], *empty["threads"])},
                    key=lambda group: -(pairs[0][0]["threads"].get(group) or 0.0))
    threads = {group: {"node_us": _median(node["threads"].get(group) for node, _ in pairs),
                       "empty_us": _median(empty["threads"].get(group) for _, empty in pairs)} for group in groups}
    arm_rates = {"node": _median(runs.get(None, {}).get("arm_rate_hz") for runs in rounds),
                 "empty": _median(runs.get(role, {}).get("arm_rate_hz") for runs in rounds)}
    return {"node_us": _median(node["us"] for node, _ in pairs), "empty_us": _median(empty["us"] for _, empty in pairs),
            "ratio": statistics.median(ratios), "node_over_empty": statistics.median(1.0 / ratio for ratio in ratios),
            "ratios": ratios, "threads": threads, "rounds": len(pairs), "arm_rate_hz": arm_rates}


def node_floor_speed(duration: float, rounds: int, priority: int = 0, rate: float = 1000.0, first_round: int = 0,
                     measure=graph_cpu) -> dict:
    """:data:`ROLES` against empty_node in ``rounds`` interleaved rounds of ``duration`` s runs at
    ``rate`` Hz, under SCHED_FIFO ``priority`` (0: the default scheduler), the first round's
    order that of round ``first_round`` (:func:`round_order`); ``measure`` replaces
    :func:`graph_cpu` (a test's stand-in)."""
    config = build({"duration": duration, "driver.rate": rate})
    measured: list[dict[str | None, dict]] = []
    for index in range(first_round, first_round + rounds):
        measured.append({kind: measure(config, priority, kind) for kind in round_order(index)})
    refused = sorted({name for runs in measured for run in runs.values()
                      for name, got in run.get("fifo_priority", {}).items()
                      if priority and name in PRIORITIZED and got != priority})
    return {"duration_s": duration, "rate_hz": rate, "priority": priority, "rounds": rounds,
            "roles": {role: role_figures(role, measured) for role in ROLES}, "fifo_refused": refused,
            "errors": [run["error"] for runs in measured for run in runs.values() if "error" in run],
            "failures": sorted({failure for runs in measured for run in runs.values() for failure in run.get("failures", [])}),
            "runs": [{"order": [kind or "as it is" for kind in runs], **{kind or "as it is": run for kind, run in runs.items()}}
                     for runs in measured]}


AS_IT_IS = "as it is"  # part_costs' name of the graph as it is


def part_costs(role: str, variants: Sequence[str], duration: float, rounds: int, priority: int = 0, rate: float = 1000.0,
               measure=graph_cpu) -> dict:
    """``role`` (one of :data:`ROLES`) as it is and empty_node in its place with each of
    ``variants`` (each an ``empty_node --adds`` list, "" the plain empty node) in ``rounds``
    interleaved rounds of ``duration`` s runs at ``rate`` Hz: per variant the medians of the
    node's CPU per state, in all and per thread group, and of the arm's rate, with each run's
    figures and the host's one-minute load after it."""
    kinds = [None, *variants]
    runs: dict[str, list[dict]] = {AS_IT_IS if kind is None else kind: [] for kind in kinds}
    config = build({"duration": duration, "driver.rate": rate})
    for index in range(rounds):
        shift = index % len(kinds)
        for kind in kinds[shift:] + kinds[:shift]:
            run = measure(config, priority, None, "") if kind is None else measure(config, priority, role, kind)
            figures = run.get("processes", {}).get(role if kind is None else empty_process(role))
            if figures is not None:
                runs[AS_IT_IS if kind is None else kind].append(
                    {"us": figures["us"], "threads": figures["threads"], "arm_rate_hz": run.get("arm_rate_hz"),
                     "load": os.getloadavg()[0]})
    return {"role": role, "duration_s": duration, "rate_hz": rate, "priority": priority, "rounds": rounds, "variants": {
        name: {"us": _median(run["us"] for run in measured),
               "threads": {group: _median(run["threads"].get(group) for run in measured)
                           for group in sorted({group for run in measured for group in run["threads"]})},
               "arm_rate_hz": _median(run["arm_rate_hz"] for run in measured), "runs": measured}
        for name, measured in runs.items()}}


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m fts_control.analysis.bench_nodes ROLE 'PARTS;PARTS;...'``: :func:`part_costs`'s table."""
    import json

    from ..nodes.empty_node import ADDITIONS

    parser = argparse.ArgumentParser(prog="python -m fts_control.analysis.bench_nodes", description=part_costs.__doc__)
    parser.add_argument("role", choices=ROLES)
    parser.add_argument("variants", help="';'-separated empty_node --adds lists ('' the plain empty node) of: "
                                         + ", ".join(ADDITIONS))
    parser.add_argument("--duration", type=float, default=8.0, help="s per run (default 8)")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds (default 3)")
    parser.add_argument("--priority", type=int, default=0, help="SCHED_FIFO priority of the nodes (0: default scheduler)")
    parser.add_argument("--json", metavar="PATH", help="also write the result as JSON")
    arguments = parser.parse_args(argv)
    result = part_costs(arguments.role, arguments.variants.split(";"), arguments.duration, arguments.rounds,
                        arguments.priority)
    if arguments.json:
        with open(arguments.json, "w") as file:
            json.dump(result, file, indent=1)
    variants = result["variants"]
    plain = variants.get("", {}).get("threads", {}).get("main")
    print(f"{arguments.role}, {arguments.rounds} rounds of {arguments.duration:g} s, medians, µs CPU per state "
          f"(load average {os.getloadavg()[0]:.1f})")
    print("| in the node's place | runs | all | main | main - plain empty | arm Hz |\n|---|---|---|---|---|---|")
    for name, figures in variants.items():
        main_us = figures["threads"].get("main")
        excess = "" if main_us is None or plain is None else f"{main_us - plain:+.1f}"
        print(f"| {name if name != '' else 'empty_node'} | {len(figures['runs'])} | {figures['us'] or 0:.1f} | "
              f"{main_us or 0:.1f} | {excess} | {figures['arm_rate_hz'] or 0:.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
