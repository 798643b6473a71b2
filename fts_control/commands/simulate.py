"""`fts-control simulate`: one closed-loop run in-process (the ground truth of the node graph)."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from ..analysis.plots import plot_run
from ..simulation.loop import simulate
from ..analysis.summary import format_summary, run_summary
from .common import add_parameter_options, configured
from ..exit_codes import EXIT_DIVERGED, EXIT_PARAMETER_ERROR



def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("simulate", help="run one case of the benchmark in-process", description=__doc__)
    add_parameter_options(parser)
    parser.add_argument("--json", metavar="PATH", help="write the summary (metrics, settling time, parameters) as JSON")
    parser.add_argument("--plots", metavar="DIR", help="write PNG figures into DIR")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    config = configured(args)
    if config is None:
        return EXIT_PARAMETER_ERROR
    started = time.perf_counter()
    trace = simulate(config)
    elapsed = time.perf_counter() - started
    summary = run_summary(trace, config)
    summary["wall_time_s"] = elapsed
    print(format_summary(summary, config.joint_names))
    print(f"wall time {elapsed:.3f} s")
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=2) + "\n")
    if args.plots and not trace.diverged:
        plot_run(trace, config.joint_names, config.torque_limit, args.plots)
    return EXIT_DIVERGED if trace.diverged else 0
