"""replay_node: republish a recording's topics with their recorded timing (fts_control.recording.replay).

    replay_node RUN.mcap [--rate R] [--start S] [--topics T ...] [--loop] [--remap FROM:=TO]
                [--wait-subscribers SECONDS] --ros-args ...

Each topic is published with the contract's QoS (wire/topics.py), raw CDR as recorded, so a fresh
controller_node subscribes to the replayed /joint_states, /desired_trajectory and
/disturbance_estimate exactly as it does live. Stops at the end (or on SIGINT/SIGTERM).
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Sequence

from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.utilities import remove_ros_args

from ..wire.topics import GRAPH_QOS, TOPICS
from ..recording.errors import LogError
from ..recording.replay import ReplaySchedule, message_class
from .process import init, tear_down
from ..exit_codes import EXIT_BAD_INPUT
from .ros_interfaces import qos_profile

NAME = "replay_node"
LATE_WARNING = 0.05  # s behind schedule before a message counts as late
ACK_TIMEOUT = 5.0  # s for the subscribers to acknowledge the last messages before the node exits
SETTLE_TIME = 0.5  # s after the subscribers are seen, for the reliable handshake to complete (docs/recording.md)


class ReplayNode(Node):
    """One publisher per replayed topic; :meth:`play` publishes the schedule on time."""

    def __init__(self, schedule: ReplaySchedule):
        super().__init__(NAME)
        self.schedule = schedule
        self.publishers_by_topic = {}
        for name, type_name in schedule.types.items():
            qos: QoSProfile = qos_profile(TOPICS[name].publisher_qos) if name in TOPICS else GRAPH_QOS
            self.publishers_by_topic[name] = self.create_publisher(message_class(type_name), name, qos)
        self.published = 0
        self.late = 0

    def wait_for_subscribers(self, timeout: float) -> None:
        """Until every replayed topic has a subscriber, or ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and any(p.get_subscription_count() == 0
                                                  for p in self.publishers_by_topic.values()):
            time.sleep(0.01)
        time.sleep(SETTLE_TIME)

    def play(self) -> None:
        started = time.monotonic()
        for message in self.schedule:
            delay = started + message.due_s - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif delay < -LATE_WARNING:
                self.late += 1
            self.publishers_by_topic[message.topic].publish(message.data)
            self.published += 1

    def wait_for_all_acked(self, timeout: float) -> bool:
        """Until every reliable subscriber has acknowledged every message (as rosbag2's
        ``ros2 bag play --wait-for-all-acked``), or ``timeout`` seconds in all: leaving at once
        would take what is still in flight with the writers."""
        deadline = time.monotonic() + timeout
        return all(publisher.wait_for_all_acked(Duration(nanoseconds=max(int((deadline - time.monotonic()) * 1e9), 0)))
                   for publisher in self.publishers_by_topic.values())


def parse_arguments(argv: Sequence[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog=NAME, description=__doc__.splitlines()[0])
    parser.add_argument("log", metavar="RUN.mcap")
    parser.add_argument("--rate", type=float, default=1.0)
    parser.add_argument("--start", type=float, default=0.0)
    parser.add_argument("--topics", nargs="+")
    parser.add_argument("--loop", action="store_true")
    parser.add_argument("--remap", action="append", default=[])
    parser.add_argument("--wait-subscribers", type=float, default=2.0, metavar="SECONDS",
                        help="wait up to this long for a subscriber on every topic before playing")
    return parser.parse_args(remove_ros_args(list(argv))[1:])


def replay_main(log: str, rate: float = 1.0, start: float = 0.0, topics: Sequence[str] | None = None,
                loop: bool = False, remaps: Sequence[str] = (), wait_subscribers: float = 2.0,
                ros_args: Sequence[str] | None = None) -> int:
    """Play ``log`` once (or forever with ``loop``); 0 at the end or on SIGINT/SIGTERM."""
    try:
        schedule = ReplaySchedule(log, rate=rate, start=start, topics=topics, loop=loop, remaps=remaps)
    except LogError as error:
        print(f"{NAME}: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    init(list(ros_args) if ros_args else None)
    node = None
    try:
        node = ReplayNode(schedule)
        counts = schedule.counts()
        node.get_logger().info(f"replaying {sum(counts.values())} messages of {len(counts)} topics from {log} "
                               f"at rate {rate}{' (loop)' if loop else ''}")
        node.wait_for_subscribers(wait_subscribers)
        node.play()
        acked = node.wait_for_all_acked(ACK_TIMEOUT)
        node.get_logger().info(f"done: {node.published} messages published, {node.late} late"
                               + ("" if acked else f"; not all acknowledged within {ACK_TIMEOUT:g} s"))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        tear_down([] if node is None else [node])
    return 0


def main(args: list[str] | None = None) -> int:
    argv = list(sys.argv if args is None else args)
    options = parse_arguments(argv)
    return replay_main(options.log, options.rate, options.start, options.topics, options.loop, options.remap,
                       options.wait_subscribers, argv)


if __name__ == "__main__":
    sys.exit(main())
