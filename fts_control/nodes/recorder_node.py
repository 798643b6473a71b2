"""recorder_node: every topic of the graph into one MCAP file (fts_control.recording.run_recorder).

    recorder_node --output RUN.mcap [--mode lockstep|realtime] --ros-args [--params-file F] [-p k:=v]
    recorder_node --output BAG [--max-bag-duration S] [--max-bag-size BYTES] ...   (a split bag folder)

(or ``-p output:=RUN.mcap``, ``-p mode:=lockstep``); missing folders on the way to it are
created. The schema parameters are declared like every node's, so the file stores the run's
full parameter set. SIGINT/SIGTERM close the file (summary and index written).
Its status on /fts_control/status says how many messages of each topic it has written and, in
lockstep, the newest step and the steps missing of each step-stamped topic, so a bring-up can
wait for a recorder that lags to catch up before it stops it, and say what it lacks if it does not.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from ..core.parameters import ParameterError
from ..wire.topics import JOINT_STATES, STATUS, TOPICS, listener_qos
from ..process_cpu import resident_kib
from ..recording.errors import RecorderError
from ..recording.run_recorder import RunRecorder
from ..recording.split_recorder import SplitLimits
from .arguments import add_mode_flag, own_arguments
from .graph_node import STATUS_PERIOD, load_config
from .process import run_process
from ..exit_codes import EXIT_BAD_INPUT
from .ros_interfaces import message_type, qos_profile
from .ros_parameters import declare_mode

NAME = "recorder_node"
MATCH_CHECK_PERIOD = 0.01  # s between two checks that every other topic is matched


class RecorderNode(Node):
    """Raw subscriptions to every topic of the contract, handed to a RunRecorder."""

    def __init__(self, output: str | None, mode_flag: str | None, max_bag_duration: float = 0.0,
                 max_bag_size: int = 0):
        super().__init__(NAME)
        config = load_config(self)
        mode = declare_mode(self, mode_flag)
        output = self.declare_parameter("output", output or "").value
        if not output:
            raise ParameterError("recorder_node needs the output file: --output RUN.mcap or -p output:=RUN.mcap")
        split = SplitLimits(float(self._declare_split("max_bag_duration", max_bag_duration)),
                            int(self._declare_split("max_bag_size", max_bag_size)))
        try:
            Path(output).parent.mkdir(parents=True, exist_ok=True)
            self.recorder = RunRecorder(output, config.values, mode, split=split)
        except OSError as error:  # a folder that cannot be created, a read-only one
            raise RecorderError(f"cannot create {output}: {error.strerror} ({error.filename})") from None
        # /joint_states last: the plant starts the run once every listener subscribes to it, so
        # by then every other subscription of the recorder is matched to its publisher (DDS
        # matches each topic on its own; a late match would lose the run's first samples).
        others = [topic for topic in TOPICS.values() if topic is not JOINT_STATES]
        subscriptions = {topic.name: self._subscribe(topic) for topic in others}
        # the step-stamped topics fts_control's nodes publish in this mode (/clock and goals need not)
        self.matching = [subscriptions[topic.name] for topic in others if topic.stamped and mode in topic.modes]
        self.state_subscription = None
        self.match_timer = self.create_timer(MATCH_CHECK_PERIOD, self._subscribe_states_when_matched)
        self.status_publisher = self.create_publisher(message_type(STATUS), STATUS.local, qos_profile(STATUS.qos))
        self.statuses = 0
        self.create_timer(STATUS_PERIOD, self.publish_status)
        self.get_logger().info(f"recording {len(TOPICS)} topics ({mode}) to {output}")

    def _declare_split(self, name: str, flag: float | int):
        """A split limit: the flag's value unless ``-p NAME:=...`` sets it (0: no split)."""
        descriptor = ParameterDescriptor(dynamic_typing=True, read_only=True,
                                         description=f"--{name.replace('_', '-')}; docs/recording.md")
        return self.declare_parameter(name, flag, descriptor).value

    def _subscribe(self, topic):
        # Drops are counted as missing steps (run_recorder); no message_lost event callbacks.
        return self.create_subscription(message_type(topic), topic.local, self._receiver(topic.name), qos_profile(listener_qos(topic)),
                                        raw=True)

    def _subscribe_states_when_matched(self) -> None:
        # once only: an expiry the executor queued before destroy_timer still runs, and a second
        # subscription would record every state twice
        if self.state_subscription is None and all(subscription.get_publisher_count() > 0 for subscription in self.matching):
            self.destroy_timer(self.match_timer)
            self.state_subscription = self._subscribe(JOINT_STATES)

    def publish_status(self) -> None:
        """{node, statuses (this one's number), written: messages per topic so far, newest_step
        and missing_steps per step-stamped topic (lockstep: the steps skipped so far; realtime
        samples carry stamps, not steps: empty), rss_kib}."""
        self.statuses += 1
        report = self.recorder.report()
        self.status_publisher.publish(message_type(STATUS)(data=json.dumps(
            {"node": NAME, "statuses": self.statuses, "written": report["written"],
             "newest_step": report["newest_step"],
             "missing_steps": {name: report["missing_steps"].get(name, 0) for name in report["newest_step"]},
             "rss_kib": resident_kib()})))

    def _receiver(self, name: str):
        record, clock = self.recorder.record, time.time_ns
        return lambda data: record(name, data, clock())

    def close(self) -> None:
        report = self.recorder.close()
        self.get_logger().info(f"closed {self.recorder.path}: written {report['written']}, dropped {report['dropped']} "
                               f"(missing steps {report['missing_steps']}, lost {report['lost']})")


def parse_arguments(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog=NAME, description=__doc__.splitlines()[0])
    parser.add_argument("--output", metavar="RUN.mcap", help="the file to create (it must not exist)")
    parser.add_argument("--max-bag-duration", type=float, default=0.0, metavar="S",
                        help="split: a new file of the bag folder --output every S seconds of log time (0: none)")
    parser.add_argument("--max-bag-size", type=int, default=0, metavar="BYTES",
                        help="split: a new file of the bag folder --output every BYTES bytes (0: none; else >= 1024)")
    add_mode_flag(parser)
    return parser.parse_args(own_arguments(argv))


def main(args: list[str] | None = None) -> int:
    argv = list(sys.argv if args is None else args)
    options = parse_arguments(argv)
    return run_process(lambda: RecorderNode(options.output, options.mode, options.max_bag_duration,
                                            options.max_bag_size), NAME, argv,
                       refused=(ParameterError, RecorderError), refused_status=EXIT_BAD_INPUT)


if __name__ == "__main__":
    sys.exit(main())
