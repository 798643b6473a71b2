"""`fts-control bringup`: run the four node processes on this machine and summarize the run."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..bringup import MODES, BringupError, config_for, default_domain_id, format_summary, recorder_command, run_graph, summarize
from ..core.parameters import ParameterError


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("bringup", help="start the node graph, run it, print a summary",
                                   description=__doc__)
    parser.add_argument("--params", type=Path, help="ROS 2 params YAML (e.g. config/scenario1.yaml)")
    parser.add_argument("--duration", type=float, help="simulated time to run [s] (default: the file's 'duration')")
    parser.add_argument("--mode", choices=MODES, default="lockstep")
    parser.add_argument("--json", type=Path, help="write the summary as JSON here")
    parser.add_argument("--record", type=Path, help="also run recorder_node writing this MCAP file")
    parser.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID of the children (default: from the pid, 1..100)")
    parser.add_argument("--log-dir", type=Path, help="directory for the nodes' logs (default: a temporary one)")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    try:
        config = config_for(args.params, args.duration)
    except ParameterError as error:
        print(f"fts-control bringup: {error}", file=sys.stderr)
        return 2
    extra = [recorder_command(args.record, args.params)] if args.record else []
    domain_id = default_domain_id() if args.domain_id is None else args.domain_id
    try:
        run_result = run_graph(config, args.mode, args.params, domain_id, extra, log_dir=args.log_dir)
    except BringupError as error:
        print(f"fts-control bringup: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("fts-control bringup: interrupted; nodes stopped", file=sys.stderr)
        return 130
    summary = summarize(run_result)
    run_result.monitor.close()
    print(format_summary(summary))
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2))
    return 0 if run_result.ok else 1
