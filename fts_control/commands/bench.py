"""`fts-control bench`: every headline speed figure against a baseline measured beside it.

* simulate: the compiled closed loop (2-link, scenario 1, the default implicit scheme) in µs per
  1 ms period against the naive numpy loop (the same kernels without numba), interleaved rounds;
  and where a period goes, part by part, with the loop's own kernels;
* montecarlo: `fts-control montecarlo`'s runs per second with the default workers against one
  thread running the same compiled loops back to back;
* urdf_ur5, urdf_panda: `simulate` of a URDF arm (its loop: Pinocchio's dynamics and compiled
  kernels between the calls) against a loop of Pinocchio alone making the same calls per period;
* lockstep: the node graph's steps per second against the same components stepped without ROS;
* goal_parser: the controller's 201-point goal read from its bytes against rclpy's deserializer;
* recorder: McapRecorder's messages per second against mcap's Writer alone (and each chunk
  compression's rate and size); recorder_memory: its resident memory after minutes of writing,
  one file against a bag split by time;
* state_codec: the graph's JointState codec against rclpy's message path;
* callbacks: the realtime observer's and controller's per-state callbacks in-process against
  the components they call;
* gc: a full garbage collection in a built node after gc.freeze() against before;
* analyze: `fts-control analyze`'s read of a lockstep recording against mcap's reader alone;
* nodes: controller_node's and observer_node's CPU per state in the realtime graph at 1 kHz
  against mujoco_arm_node, each against empty_node (the node's topics, a prebuilt message per
  state, no computation) swapped into the same bring-up in its place, interleaved rounds, per
  thread group; under the default scheduler and, with --priority P, under SCHED_FIFO P too.

Writes one JSON document (--json); --against OLD.json prints every figure old against new and
marks each ratio that moved by more than 15 %. --quick runs every figure short (under 2 minutes).
Measurements, not verdicts: the exit status is 0 whatever the figures (not 0 only when one could
not be measured at all, e.g. the lockstep graph did not start).
"""

from __future__ import annotations

import argparse
import json
import sys
from functools import partial
from pathlib import Path

from ..analysis.bench_report import (
    BenchError, Figure, compare, document, format_figures, load, performance_page, with_speed_table,
)
from ..exit_codes import EXIT_FAILED, EXIT_OK, EXIT_PARAMETER_ERROR
from .common import add_priority_option

URDF_ARMS = ("ur5", "panda")  # config/<arm>.yaml
#: Each figure's run lengths: (quick, full).
SIZES = {
    "simulate": ({"rounds": 5, "reference_duration": 0.5}, {"rounds": 9, "reference_duration": 1.0}),
    "montecarlo": ({"runs": 100, "baseline_runs": 50}, {"runs": 1000, "baseline_runs": 200}),
    "urdf": ({"duration": 0.3, "rounds": 3}, {"duration": 2.0, "rounds": 5}),
    "lockstep": ({"duration": 1.0}, {"duration": 5.0}),
    "goal_parser": ({"rounds": 3, "number": 20}, {"rounds": 5, "number": 50}),
    "recorder": ({"messages": 40_000, "rounds": 3}, {"messages": 80_000, "rounds": 5}),
    "recorder_memory": ({"minutes": 2, "split_seconds": 30.0}, {"minutes": 10, "split_seconds": 60.0}),
    "state_codec": ({"number": 5000, "repeat": 3}, {"number": 20_000, "repeat": 5}),
    "callbacks": ({"states": 1500}, {"states": 3000}),
    "gc": ({"nodes": ("controller_node",), "repeats": 3},
           {"nodes": ("controller_node", "observer_node", "trajectory_node", "mujoco_arm_node"), "repeats": 5}),
    "analyze": ({"duration": 10.0, "rounds": 2}, {"duration": 60.0, "rounds": 3}),
    "nodes": ({"duration": 6.0, "rounds": 1}, {"duration": 20.0, "rounds": 3}),
}


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("bench", help="every headline speed figure against a baseline beside it",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="short runs of every figure (under 2 minutes)")
    parser.add_argument("--only", metavar="NAMES", action="append",
                        help=f"comma-separated figures of {', '.join(FIGURES)}, also given several times (default: all)")
    parser.add_argument("--json", type=Path, metavar="PATH", help="write the figures as one JSON document")
    parser.add_argument("--against", type=Path, metavar="OLD.json",
                        help="print every figure against this earlier document, marking ratios moved by > 15 %%")
    parser.add_argument("--input", type=Path, metavar="RESULT.json",
                        help="take the figures from this document instead of measuring (with --docs or --against)")
    parser.add_argument("--docs", type=Path, metavar="PAGE.md", help="write the performance page from the figures")
    parser.add_argument("--readme", type=Path, metavar="README.md",
                        help="write the figures' table into this file's speed table (between its bench markers)")
    add_priority_option(parser, help="the nodes figures also under SCHED_FIFO with this priority, each run right after "
                                     "the same run under the default scheduler (needs CAP_SYS_NICE or an rtprio "
                                     "limit; 0, the default: the default scheduler only)")
    parser.set_defaults(handler=run)


def _command(name: str, quick: bool, priority: int = 0) -> str:
    return f"fts-control bench --only {name}{f' --priority {priority}' if priority else ''}{' --quick' if quick else ''}"


def simulate_figure(quick: bool, priority: int = 0, run=None) -> Figure:
    """simulate against the naive loop, with the loop's parts in the details; ``run`` replaces
    ``simulate`` (:func:`fts_control.analysis.bench_loop.simulate_speed`)."""
    from ..analysis.bench_loop import LOOP_PARTS, loop_parts, simulate_speed

    speed = simulate_speed(**SIZES["simulate"][not quick], run=run)
    parts = loop_parts(rounds=SIZES["simulate"][not quick]["rounds"])
    speed["parts"] = {name: {"what": LOOP_PARTS[name], "us": us} for name, us in parts.items()}
    return Figure("simulate", "`simulate`, 2-link, scenario 1, implicit: one 1 ms period (RK4 × 4 substeps), "
                  f"a {speed['duration_s']:g} s run with its trace", speed["simulate_us"], "µs per period",
                  speed["reference_us"], "the naive numpy loop (the same kernels without numba), interleaved",
                  speed["ratio"], "× faster than the naive loop", _command("simulate", quick), speed)


def montecarlo_figure(quick: bool, priority: int = 0) -> Figure:
    from ..analysis.bench_figures import montecarlo_speed

    speed = montecarlo_speed(**SIZES["montecarlo"][not quick])
    return Figure("montecarlo", f"`montecarlo`, {speed['runs']} runs × {speed['duration_s']:g} s, default spec, "
                  f"{speed['workers']} workers ({speed['wall_s']:.1f} s wall)", speed["runs_per_s"], "runs per s",
                  speed["loop_runs_per_s"], f"one thread running {speed['baseline_runs']} of the runs' compiled loops",
                  speed["ratio"], "× one thread", _command("montecarlo", quick), speed)


def urdf_figure(arm: str, quick: bool, priority: int = 0) -> Figure:
    from ..analysis.bench_figures import urdf_speed

    speed = urdf_speed(arm, **SIZES["urdf"][not quick])
    calls = ", ".join(f"{name} x{count}" for name, count in speed["calls_per_period"].items())
    return Figure(f"urdf_{arm}", f"`simulate`, {arm} ({speed['joints']} joints, URDF on Pinocchio, scenario 3): one "
                  f"period of its loop, {speed['duration_s']:g} s runs", speed["simulate_us"], "µs per period",
                  speed["pinocchio_us"], f"Pinocchio alone, the same calls per period ({calls})", speed["ratio"],
                  "of the Pinocchio-only loop's speed", _command(f"urdf_{arm}", quick), speed)


def lockstep_figure(quick: bool, priority: int = 0) -> Figure:
    from ..analysis.bench_figures import lockstep_speed

    speed = lockstep_speed(**SIZES["lockstep"][not quick])
    return Figure("lockstep", f"lockstep node graph (plant_node, {speed['duration_s']:g} s of simulation time), "
                  "default scheduler", speed["steps_per_s"], "steps per s", speed["stepwise_steps_per_s"],
                  "the same components stepped in one process without ROS", speed["ratio"], "of the stepped rate",
                  _command("lockstep", quick), speed)


def goal_figure(quick: bool, priority: int = 0) -> Figure:
    from ..analysis.bench_figures import goal_speed

    speed = goal_speed(**SIZES["goal_parser"][not quick])
    return Figure("goal_parser", f"the controller's goal of {speed['points']} points to a JointTrajectoryGoal, "
                  "from its bytes (wire.cdr)", speed["parser_us"], "µs per goal", speed["rclpy_us"],
                  "through rclpy's deserializer and message object", speed["ratio"], "× faster than rclpy's path",
                  _command("goal_parser", quick), speed)


def recorder_figure(quick: bool, priority: int = 0) -> Figure:
    from ..analysis.bench_figures import recorder_speed
    from ..analysis.bench_parts import compression_speed

    speed = recorder_speed(**SIZES["recorder"][not quick])
    speed["compressions"] = compression_speed(SIZES["recorder"][not quick]["messages"], SIZES["recorder"][not quick]["rounds"])
    return Figure("recorder", f"McapRecorder, {speed['compression']} chunks, {speed['messages']:,} graph-like "
                  f"messages ({speed['bytes_per_message']} bytes each on disk)", speed["messages_per_s"],
                  "messages per s", speed["writer_messages_per_s"], "mcap's Writer alone on the same messages",
                  speed["ratio"], "of the Writer's rate", _command("recorder", quick), speed)


def recorder_memory_figure(quick: bool, priority: int = 0) -> Figure:
    from ..analysis.bench_parts import recorder_memory

    memory = recorder_memory(**SIZES["recorder_memory"][not quick])
    return Figure("recorder_memory", f"McapRecorder's resident memory after {memory['minutes']} simulated minutes of the "
                  f"graph's 8 topics at 1 kHz ({memory['messages']:,} messages, zstd), a bag split every "
                  f"{memory['split_s']:g} s, in a fresh process", memory["split"]["resident_mib"][-1], "MiB resident",
                  memory["unsplit"]["resident_mib"][-1], "the same messages into one file", memory["ratio"],
                  "unsplit ÷ split", _command("recorder_memory", quick), memory)


def codec_figure(quick: bool, priority: int = 0) -> Figure:
    from ..analysis.bench_parts import codec_speed

    speed = codec_speed(**SIZES["state_codec"][not quick])
    return Figure("state_codec", "a 2-joint JointState taken by the graph's codec (wire.codecs), as every node takes "
                  "each state", speed["decode_us"], "µs per message", speed["rclpy_in_us"],
                  "rclpy's deserializer and the arrays picked by joint name", speed["ratio"], "× faster than rclpy's path",
                  _command("state_codec", quick), speed)


def callbacks_figure(quick: bool, priority: int = 0) -> Figure:
    from ..analysis.bench_parts import callback_speed

    speed = callback_speed(**SIZES["callbacks"][not quick])
    return Figure("callbacks", "the realtime observer's and controller's callbacks for one state (observer on the "
                  "state, controller on the state and on the estimate), in-process, publishing a no-op",
                  speed["callbacks_us"], "µs per state", speed["components_us"],
                  "DisturbanceObserver.update + SaturatedController.step alone on the same states", speed["ratio"],
                  "of the callbacks' time that is the components' (components ÷ callbacks)", _command("callbacks", quick),
                  speed)


def gc_figure(quick: bool, priority: int = 0) -> Figure:
    from ..analysis.bench_parts import gc_speed

    speed = gc_speed(**SIZES["gc"][not quick])
    first = speed["nodes"][speed["node"]]
    return Figure("gc", f"a full garbage collection in {speed['node']}, built in realtime mode in a process of its own, "
                  f"after gc.freeze() ({first['frozen_tracked']:,} objects still tracked)", speed["frozen_ms"],
                  "ms per collection", speed["ms"], f"the same collection before gc.freeze() ({first['tracked']:,} "
                  "objects tracked)", speed["ratio"], "× faster after gc.freeze()", _command("gc", quick), speed)


def analyze_figure(quick: bool, priority: int = 0) -> Figure:
    from ..analysis.bench_parts import analyze_speed

    speed = analyze_speed(**SIZES["analyze"][not quick])
    return Figure("analyze", f"`fts-control analyze`'s read and summary of a {speed['duration_s']:g} s lockstep recording "
                  f"({speed['messages']:,} messages, {speed['megabytes']:.1f} MB)", speed["analyze_s"], "s per recording",
                  speed["reader_s"], "mcap's reader alone iterating every message of the file", speed["ratio"],
                  "of the reader's speed (reader ÷ analyze)", _command("analyze", quick), speed)


def node_figures(quick: bool, priority: int = 0) -> list[Figure]:
    """controller_node and observer_node against empty_node in their place, under the default
    scheduler and, with ``priority``, under SCHED_FIFO ``priority`` (the rounds of both
    interleaved: each round of the default scheduler, then the same round under SCHED_FIFO)."""
    from ..analysis.bench_nodes import ROLES, node_floor_speed

    sizes = SIZES["nodes"][not quick]
    speeds = {0: [], **({priority: []} if priority else {})}
    for index in range(sizes["rounds"]):  # one round at a time under each scheduler
        for fifo in speeds:
            speeds[fifo].append(node_floor_speed(sizes["duration"], 1, fifo, first_round=index))
    figures = []
    for fifo, rounds in speeds.items():
        speed = merge_rounds(rounds)
        scheduler = f"SCHED_FIFO {fifo}" if fifo else "default scheduler"
        for role in ROLES:
            figure = speed["roles"][role]
            details = {**figure, "duration_s": speed["duration_s"], "rate_hz": speed["rate_hz"], "priority": fifo,
                       "fifo_refused": speed["fifo_refused"], "errors": speed["errors"], "failures": speed["failures"],
                       "runs": speed["runs"]}
            figures.append(Figure(
                f"node_{role.removesuffix('_node')}{'_fifo' if fifo else ''}",
                f"{role}'s CPU per state in the realtime graph against mujoco_arm_node at {speed['rate_hz']:g} Hz, "
                f"{scheduler}, {speed['duration_s']:g} s runs (middle half)", figure["node_us"], "µs CPU per state",
                figure["empty_us"], f"empty_node in its place in the same bring-up (its topics, a prebuilt message per "
                f"state), {figure['rounds']} interleaved rounds", figure["ratio"],
                "empty ÷ node: 1 at the floor; 1.25× the floor is 0.8", _command("nodes", quick, priority), details))
    return figures


def merge_rounds(speeds: list[dict]) -> dict:
    """One :func:`~fts_control.analysis.bench_nodes.node_floor_speed` result from several of one
    round each (the rounds' runs, the roles' figures over all of them)."""
    from ..analysis.bench_nodes import ROLES, role_figures

    runs = [run for speed in speeds for run in speed["runs"]]
    rounds = [{None if kind == "as it is" else kind: run[kind] for kind in run["order"]} for run in runs]
    first = speeds[0]
    return {**first, "rounds": len(runs), "runs": runs, "roles": {role: role_figures(role, rounds) for role in ROLES},
            "fifo_refused": sorted({name for speed in speeds for name in speed["fifo_refused"]}),
            "errors": [error for speed in speeds for error in speed["errors"]],
            "failures": sorted({failure for speed in speeds for failure in speed["failures"]})}


FIGURES = {"simulate": simulate_figure, "montecarlo": montecarlo_figure,
           **{f"urdf_{arm}": partial(urdf_figure, arm) for arm in URDF_ARMS},
           "lockstep": lockstep_figure, "goal_parser": goal_figure, "recorder": recorder_figure,
           "recorder_memory": recorder_memory_figure, "state_codec": codec_figure, "callbacks": callbacks_figure,
           "gc": gc_figure, "analyze": analyze_figure, "nodes": node_figures}


def _selected(only: list[str] | None) -> list[str] | str:
    """The figures of every ``--only`` in :data:`FIGURES` order, or the refusal's message."""
    if not only:
        return list(FIGURES)
    only = ",".join(only)
    names = [name.strip() for name in only.split(",") if name.strip()]
    unknown = [name for name in names if name not in FIGURES]
    if unknown:
        return f"--only {only}: no figure {', '.join(unknown)} (figures: {', '.join(FIGURES)})"
    return [name for name in FIGURES if name in names]


def run(args: argparse.Namespace) -> int:
    names = _selected(args.only)
    if isinstance(names, str):
        print(f"fts-control bench: {names}", file=sys.stderr)
        return EXIT_PARAMETER_ERROR
    try:
        old = load(args.against) if args.against else None
        if args.input:
            result = load(args.input)
        else:
            figures = []
            for name in names:
                print(f"measuring {name} ...", file=sys.stderr, flush=True)
                measured = FIGURES[name](args.quick, args.priority)
                figures += measured if isinstance(measured, list) else [measured]
            result = document(figures, args.quick, args.priority)
    except BenchError as error:
        print(f"fts-control bench: {error}", file=sys.stderr)
        return EXIT_PARAMETER_ERROR
    print("\n".join(format_figures(result)))
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    if args.docs:
        args.docs.write_text(performance_page(result))
    if args.readme:
        try:
            args.readme.write_text(with_speed_table(args.readme.read_text(), result))
        except (OSError, BenchError) as error:
            print(f"fts-control bench: {error}", file=sys.stderr)
            return EXIT_PARAMETER_ERROR
    if old is not None:
        lines, flagged = compare(old, result)
        print("\n" + "\n".join(lines))
        print(f"ratios moved by more than 15 %: {', '.join(flagged) if flagged else 'none'}")
    if not args.input and any(figure["ratio"] is None for figure in result["figures"].values()):
        return EXIT_FAILED  # a figure could not be measured (e.g. the lockstep graph did not run)
    return EXIT_OK
