"""A node's own command-line arguments (those outside ``--ros-args``)."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Sequence

from rclpy.utilities import remove_ros_args

from ..wire.topics import DEFAULT_MODE, MODES


@dataclass(frozen=True)
class NodeOptions:
    """The node's own command-line arguments (those outside ``--ros-args``)."""

    mode: str = DEFAULT_MODE
    subscribers: int = 2
    priority: int = 0
    exit_when_done: bool = False
    ros_args: tuple[str, ...] = ()


def parse_node_arguments(argv: Sequence[str]) -> NodeOptions:
    """``[--mode realtime|lockstep]`` before ``--ros-args``; the full argv goes to rclpy."""
    parser = argparse.ArgumentParser(add_help=True)
    parser.add_argument("--mode", choices=MODES, default=DEFAULT_MODE,
                        help="realtime (default, for hardware): time is each state's header.stamp on the "
                             "node's clock; lockstep: the deterministic simulation, every sample numbered by its step")
    parser.add_argument("--subscribers", type=int, default=2,
                        help="plant_node: start once /joint_states has this many subscribers "
                             "(observer and controller plus any listener such as a monitor or recorder)")
    parser.add_argument("--priority", type=int, default=0, choices=range(0, 100), metavar="0-99",
                        help="run the process (and the middleware threads it starts) under SCHED_FIFO "
                             "with this priority, as a realtime control loop; 0: the default scheduler")
    parser.add_argument("--exit-when-done", action="store_true",
                        help="plant_node: end the process once its run is done (the launch file then ends)")
    own = remove_ros_args(list(argv))[1:]
    arguments = parser.parse_args(own)
    return NodeOptions(arguments.mode, arguments.subscribers, arguments.priority, arguments.exit_when_done, tuple(argv))
