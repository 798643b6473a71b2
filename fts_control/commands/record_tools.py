"""`fts-control analyze | recover | replay`: what a user does with a recorded run (docs/recording.md)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from ..recording import LogError, RecoveryError, recover, recover_bag
from ..recording.bag_layout import split_file_path
from ..recording.errors import RecorderError
from ..exit_codes import EXIT_BAD_INPUT, EXIT_DIVERGED, EXIT_MISMATCH, EXIT_OK

DEFAULT_TOLERANCE = 1e-9  # N m: --check-controller's largest allowed |tau_computed - tau_recorded|


def add_parser(subparsers) -> None:
    analyze = subparsers.add_parser(
        "analyze", help="metrics, settling times and plots of a recorded run",
        description="Rebuild the run's trace from RUN.mcap alone and print the summary of `fts-control simulate`.")
    analyze.add_argument("log", metavar="RUN.mcap", help="a recording: one .mcap file, or a split bag's folder or metadata.yaml")
    analyze.add_argument("--json", metavar="PATH", help="write the summary as JSON")
    analyze.add_argument("--plots", metavar="DIR", help="write PNG figures into DIR")
    analyze.set_defaults(handler=run_analyze)

    fix = subparsers.add_parser(
        "recover", help="rewrite the readable part of a cut-off recording into a valid file",
        description="Copy every complete record of BROKEN.mcap into a new, indexed FIXED.mcap; of a split "
                    "bag's folder, every file into the new bag folder FIXED.")
    fix.add_argument("broken", metavar="BROKEN.mcap", help="a cut-off .mcap file, or a split bag's folder")
    fix.add_argument("fixed", metavar="FIXED.mcap", help="the file (or, for a bag, the folder) to create")
    fix.set_defaults(handler=run_recover)

    replay = subparsers.add_parser(
        "replay", help="republish a recorded run, or check a controller against it",
        description="Republish RUN.mcap's topics with their recorded timing (a replay_node in this "
                    "process), or with --check-controller recompute its torques in-process.")
    replay.add_argument("log", metavar="RUN.mcap", help="a recording: one .mcap file, or a split bag's folder or metadata.yaml")
    replay.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    replay.add_argument("--start", type=float, default=0.0, metavar="S", help="skip the first S seconds of the log")
    replay.add_argument("--topics", nargs="+", metavar="TOPIC", help="only these topics (default: all)")
    replay.add_argument("--loop", action="store_true", help="start over at the end")
    replay.add_argument("--remap", action="append", default=[], metavar="FROM:=TO", help="publish topic FROM as TO")
    replay.add_argument("--check-controller", action="store_true",
                        help="feed the recorded inputs into a fresh controller and compare its torques")
    replay.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="with --check-controller: change a parameter of the fresh controller")
    replay.add_argument("--tolerance", type=float, default=DEFAULT_TOLERANCE, metavar="NM",
                        help=f"with --check-controller: largest allowed difference (default {DEFAULT_TOLERANCE:g} N m)")
    replay.set_defaults(handler=run_replay)


def _fail(error: Exception) -> int:
    print(f"fts-control: {error}", file=sys.stderr)
    return EXIT_BAD_INPUT


def run_analyze(args: argparse.Namespace) -> int:
    from ..analysis.plots import plot_run
    from ..recording.run_log import load_run
    from ..analysis.summary import format_summary, run_summary

    started = time.perf_counter()
    try:
        run = load_run(args.log)
    except LogError as error:
        return _fail(error)
    summary = run_summary(run.trace, run.config)
    summary["log"] = {"path": str(args.log), "mode": run.mode, "recorded_with": run.version,
                      "topic_counts": run.topic_counts, "duplicates": run.duplicates,
                      "incomplete_steps": run.incomplete_steps, "recorder": run.recorder}
    elapsed = time.perf_counter() - started
    print(format_summary(summary, run.config.joint_names))
    print(f"log: {run.mode} run recorded by fts_control {run.version}; {run.steps} complete steps, "
          f"{run.incomplete_steps} incomplete, duplicates {run.duplicates or 'none'}")
    dropped = run.recorder.get("dropped") if run.recorder else None
    if dropped is not None:
        print(f"recorder: {run.recorder.get('written', {})} written, dropped {dropped}")
    print(f"analyze time {elapsed:.3f} s")
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=2) + "\n")
    if args.plots and not run.trace.diverged:
        plot_run(run.trace, run.config.joint_names, run.config.torque_limit, args.plots)
    return EXIT_DIVERGED if run.trace.diverged else EXIT_OK


def run_recover(args: argparse.Namespace) -> int:
    try:
        if Path(args.broken).is_dir():
            reports = recover_bag(args.broken, args.fixed)
            inputs = [split_file_path(Path(args.broken), index) for index in range(len(reports))]
        else:
            reports, inputs = [recover(args.broken, args.fixed)], [args.broken]
    except (RecoveryError, RecorderError, LogError, OSError) as error:
        return _fail(error)
    for broken, report in zip(inputs, reports):
        state = f"was cut off ({report.stop_reason})" if report.truncated else "was complete"
        print(f"{broken} {state}; wrote {report.message_count} messages to {report.fixed_path}")
        for topic, count in sorted(report.messages_per_topic.items()):
            print(f"  {topic}: {count}")
    return 0


def run_replay(args: argparse.Namespace) -> int:
    if args.check_controller:
        return _check_controller(args)
    from ..nodes.replay_node import replay_main

    return replay_main(args.log, rate=args.rate, start=args.start, topics=args.topics, loop=args.loop,
                       remaps=args.remap)


def _check_controller(args: argparse.Namespace) -> int:
    import yaml

    from ..core.parameters import ParameterError
    from ..recording.replay import check_controller

    overrides = {}
    for assignment in args.set:
        name, separator, text = assignment.partition("=")
        if not separator:
            return _fail(ParameterError(f"--set {assignment!r}: expected NAME=VALUE"))
        overrides[name.strip()] = yaml.safe_load(text)
    try:
        result = check_controller(args.log, overrides)
    except (LogError, ParameterError) as error:
        return _fail(error)
    print(result.describe())
    if result.max_difference > args.tolerance:
        print(f"MISMATCH: largest |tau_computed - tau_recorded| = {result.max_difference:.6g} N m "
              f"exceeds the tolerance {args.tolerance:g} N m", file=sys.stderr)
        return EXIT_MISMATCH
    return 0
