"""`fts-control bringup`: run the four node processes on this machine and summarize the run."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from ..bringup.errors import BringupError
from ..bringup.node_commands import PLANTS
from ..bringup.processes import default_domain_id
from ..bringup.run import run_graph
from ..bringup.summary import format_summary, summarize
from ..wire.topics import MODES
from .common import add_domain_option, add_parameter_options, add_priority_option, configured
from ..exit_codes import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_PARAMETER_ERROR


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("bringup", help="start the node graph, run it, print a summary",
                                   description=__doc__)
    add_parameter_options(parser)
    parser.add_argument("--mode", choices=MODES, default="lockstep",
                        help="lockstep: deterministic, simulation time; realtime: the wall clock, "
                             "as on hardware (docs/topics.md)")
    parser.add_argument("--plant", choices=list(PLANTS), default="sim",
                        help="sim: the package's plant_node; mujoco: mujoco_arm_node (realtime); none: whatever "
                             "already publishes /joint_states (realtime; --duration ends the run)")
    parser.add_argument("--foxglove", type=int, nargs="?", const=8765, default=None, metavar="PORT",
                        help="serve the running graph to Foxglove on ws://127.0.0.1:PORT (default 8765; "
                             "layout: config/foxglove_layout.json)")
    parser.add_argument("--combined-control", action="store_true",
                        help="run the observer and the controller as two nodes of one process "
                             "(observer_controller_node) instead of one process each")
    parser.add_argument("--namespace", default="", help="run every node (and so every topic) in this namespace, e.g. /arm1")
    parser.add_argument("--json", type=Path, help="write the summary as JSON here")
    parser.add_argument("--record", type=Path, help="also run recorder_node writing this MCAP file")
    parser.add_argument("--max-bag-duration", type=float, default=0.0, metavar="S",
                        help="with --record: a bag folder split into files of S seconds (as ros2 bag record's option)")
    add_domain_option(parser)
    parser.add_argument("--log-dir", type=Path, help="directory for the nodes' logs and parameter file (default: a temporary one)")
    add_priority_option(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    config = configured(args)
    if config is None:
        return EXIT_PARAMETER_ERROR
    if args.domain_id is not None:
        domain_id = args.domain_id
    elif args.plant == "none":  # the driver's domain
        domain_id = int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    else:
        domain_id = default_domain_id()
    try:
        result = run_graph(config, args.mode, domain_id, record=args.record, log_dir=args.log_dir,
                           priority=args.priority, plant=args.plant, namespace=args.namespace,
                           foxglove_port=args.foxglove, combined_control=args.combined_control,
                           max_bag_duration=args.max_bag_duration)
    except BringupError as error:
        print(f"fts-control bringup: {error}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("fts-control bringup: interrupted; nodes stopped", file=sys.stderr)
        return EXIT_INTERRUPTED
    summary = summarize(result)
    print(format_summary(summary))
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2) + "\n")
    return EXIT_OK if result.ok else EXIT_FAILED
