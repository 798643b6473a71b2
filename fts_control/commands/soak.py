"""`fts-control soak`: the realtime graph against mujoco_arm_node for minutes to hours.

Runs observer_node, controller_node, trajectory_node and recorder_node in realtime against
mujoco_arm_node (SCHED_FIFO 50 where permitted, as a ros2_control driver) for ``--minutes``,
optionally beside ``--busy`` busy loops (other work on the robot's computer) and with the
trajectory, observer and controller nodes under SCHED_FIFO ``--priority``, recording a bag
folder split every ``--split-minutes`` (so that the recorder's memory stays flat), then reads the
recording back and prints per minute: states, commands per state, safe episodes, estimate-lost
episodes, the arm's late commands, |e| p99 and max, every node's resident memory; and the
recording's size. Exit 0 when no node's memory grew more than ``--rss-growth`` MiB and no minute's
|e| exceeded ``--error-limit`` without a logged fault (fts_control/analysis/soak.py); 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from dataclasses import asdict
from pathlib import Path

from ..analysis.soak import format_minutes, read_statuses, soak_minutes, soak_problems
from ..bringup.errors import BringupError
from ..bringup.run import run_graph
from ..bringup.summary import summarize
from ..core.parameters import build
from ..exit_codes import EXIT_FAILED, EXIT_OK, EXIT_PARAMETER_ERROR
from ..recording.bag_layout import recording_files
from ..recording.errors import LogError
from ..recording.run_log import load_run
from .common import add_domain_option, add_parameter_options, add_priority_option, configured

BUSY_LOOP = "while True: pass"
ARM_PRIORITY = 50  # ros2_control's hardware loop


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("soak", help="run the realtime graph for minutes to hours and judge it per minute",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_parameter_options(parser)
    parser.add_argument("--minutes", type=float, default=30.0, help="length of the run [min] (default 30)")
    parser.add_argument("--out", type=Path, required=True, help="directory for the soak/ bag, soak.json and the logs")
    parser.add_argument("--split-minutes", type=float, default=1.0,
                        help="length of each file of the recording [min] (default 1; 0: one file, OUT/soak.mcap)")
    parser.add_argument("--driver-rate", type=float, default=1000.0, help="mujoco_arm_node's rate [Hz] (default 1000)")
    parser.add_argument("--busy", type=int, default=0, metavar="N", help="busy loops beside the run (default 0)")
    add_priority_option(parser, help="run the trajectory, observer and controller nodes under SCHED_FIFO with this "
                                     "priority, below the arm's 50, as ros2_control runs its controllers (needs "
                                     "CAP_SYS_NICE or an rtprio limit; 0, the default: normal scheduling)")
    add_domain_option(parser)
    parser.add_argument("--error-limit", type=float, default=0.02, help="|e| [rad] a minute may not exceed unexplained")
    parser.add_argument("--rss-growth", type=float, default=5.0, help="MiB a node's memory may grow over the run")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    config = configured(args)
    if config is None:
        return EXIT_PARAMETER_ERROR
    if not args.minutes > 0 or args.busy < 0 or not args.split_minutes >= 0:
        print(f"fts-control soak: --minutes {args.minutes} must be > 0, --busy {args.busy} and "
              f"--split-minutes {args.split_minutes} >= 0", file=sys.stderr)
        return EXIT_PARAMETER_ERROR
    config = build({**config.values, "duration": args.minutes * 60.0, "driver.rate": args.driver_rate})
    args.out.mkdir(parents=True, exist_ok=True)
    split_s = args.split_minutes * 60.0
    recording = args.out / ("soak" if split_s > 0 else "soak.mcap")
    if recording.is_dir():
        shutil.rmtree(recording)
    recording.unlink(missing_ok=True)
    busy = [subprocess.Popen([sys.executable, "-c", BUSY_LOOP]) for _ in range(args.busy)]
    try:
        result = run_graph(config, "realtime", args.domain_id, record=recording, log_dir=args.out / "logs", plant="mujoco",
                           priority=args.priority, arm_priority=ARM_PRIORITY, max_bag_duration=split_s)
        graph = summarize(result)
    except BringupError as error:
        print(f"fts-control soak: {error}", file=sys.stderr)
        return EXIT_FAILED
    finally:
        for process in busy:
            process.kill()
            process.wait()
    try:
        minutes = soak_minutes(load_run(recording), read_statuses(recording))
    except LogError as error:
        print(f"fts-control soak: {error}", file=sys.stderr)
        return EXIT_FAILED
    problems = soak_problems(minutes, args.error_limit, args.rss_growth) + graph["failures"]
    size_mib = sum(path.stat().st_size for path in recording_files(recording)) / 2**20
    print(format_minutes(minutes))
    print(f"recording {recording}: {size_mib:.1f} MiB ({size_mib / (args.minutes):.2f} MiB per minute, "
          f"{config.values['recording.compression']} chunks); {args.busy} busy loop(s) beside the run; "
          f"nodes {f'under SCHED_FIFO {args.priority}' if args.priority else 'under the default scheduler'}")
    (args.out / "soak.json").write_text(json.dumps({
        "minutes": [asdict(minute) for minute in minutes], "recording_mib": size_mib, "busy_loops": args.busy, "priority": args.priority,
        "driver_rate_hz": args.driver_rate, "problems": problems, "graph": graph}, indent=2, default=str) + "\n")
    for problem in problems:
        print(f"FAILED: {problem}")
    print("OK" if not problems else f"{len(problems)} problem(s)")
    return EXIT_OK if not problems else EXIT_FAILED
