"""`fts-control bringup`: run the four node processes on this machine and summarize the run."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..bringup import MODES, BringupError, default_domain_id, format_summary, run_graph, summarize
from .common import add_parameter_options, add_priority_option, configured


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("bringup", help="start the node graph, run it, print a summary",
                                   description=__doc__)
    add_parameter_options(parser)
    parser.add_argument("--mode", choices=MODES, default="lockstep",
                        help="lockstep: deterministic, simulation time; realtime: 1 kHz wall clock")
    parser.add_argument("--json", type=Path, help="write the summary as JSON here")
    parser.add_argument("--record", type=Path, help="also run recorder_node writing this MCAP file")
    parser.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID of the children (default: from the pid, 1..100)")
    parser.add_argument("--log-dir", type=Path, help="directory for the nodes' logs and parameter file (default: a temporary one)")
    add_priority_option(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    config = configured(args)
    if config is None:
        return 2
    domain_id = default_domain_id() if args.domain_id is None else args.domain_id
    try:
        result = run_graph(config, args.mode, domain_id, record=args.record, log_dir=args.log_dir,
                           priority=args.priority)
    except BringupError as error:
        print(f"fts-control bringup: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("fts-control bringup: interrupted; nodes stopped", file=sys.stderr)
        return 130
    summary = summarize(result)
    result.monitor.close()
    print(format_summary(summary))
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2) + "\n")
    return 0 if result.ok else 1
