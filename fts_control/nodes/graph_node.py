"""The base of the graph's nodes: parameters, joint index, counters, status, decoded inputs.

A node file holds one small class (its publishers, subscriptions and one callback per input)
and ``main()``; the decisions live in plain classes (:mod:`fts_control.logic.realtime`,
:mod:`fts_control.logic.lockstep`, :mod:`fts_control.logic.joint_trajectory`) and every computation in
:mod:`fts_control.core.components`.
"""

from __future__ import annotations

import json
import time
from functools import partial
from typing import Any, Callable, Sequence

import numpy as np
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.publisher import Publisher
from std_msgs.msg import String

from ..core.parameters import URDF_MODEL, SystemConfig, build
from ..process_cpu import resident_kib
from ..wire.codecs import JointSample, JointStateCodec, MessageError, StampedArray, StampedArrayCodec
from ..wire.topics import JOINT_STATES, STATUS, STATUS_QOS, Topic, block_publisher_qos
from ..logic.rates import RateMeter
from .arguments import NodeOptions
from .ros_parameters import LiveParameters, declare_mode, declare_schema_parameters
from .process import fifo_priority
from .ros_interfaces import message_type, qos_profile

STATUS_PERIOD = 0.5  # s between two status messages of a node
WARNING_THROTTLE = 1.0  # s between two warnings about dropped inputs
ROBOT_DESCRIPTION_TOPIC = "robot_description"  # robot_state_publisher's URDF text (std_msgs/String, latched)
DESCRIPTION_WAIT_LOG = 5.0  # s between two lines while a node waits for it


def load_config(node: Node) -> SystemConfig:
    """The node's parameters, validated by the schema; ParameterError (one line) if invalid.

    Model 'urdf' with neither ``urdf.path`` nor ``robot_description`` set takes the URDF from the
    ``robot_description`` topic, as ros2_control's controller manager does: it waits for it.
    """
    values = declare_schema_parameters(node)
    if values["model"] == URDF_MODEL and not values["urdf.path"] and not values["robot_description"]:
        values["robot_description"] = wait_for_robot_description(node)
    return build(values)


def wait_for_robot_description(node: Node) -> str:
    """The text of the first message on ``robot_description`` (relative: it follows the node's
    namespace), latched as robot_state_publisher publishes it; an INFO line every
    DESCRIPTION_WAIT_LOG seconds while none has come. Stopping the node ends the wait."""
    received: list[str] = []
    subscription = node.create_subscription(String, ROBOT_DESCRIPTION_TOPIC, lambda message: received.append(message.data),
                                            qos_profile(STATUS_QOS))
    topic = node.resolve_topic_name(ROBOT_DESCRIPTION_TOPIC)
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        while not received:
            node.get_logger().info(f"model 'urdf' without urdf.path or robot_description: waiting for the URDF on {topic}")
            waited = time.monotonic()
            while not received and time.monotonic() - waited < DESCRIPTION_WAIT_LOG:
                executor.spin_once(timeout_sec=0.1)
    finally:
        executor.remove_node(node)
        executor.shutdown()
        node.destroy_subscription(subscription)
    node.get_logger().info(f"URDF taken from {topic} ({len(received[0])} characters)")
    return received[0]


class GraphNode(Node):
    """Base of the four nodes: parameters, joint index, counters, status, input decoding."""

    def __init__(self, name: str, options: NodeOptions):
        super().__init__(name)
        # From here on options.mode is the parameter's value, which the node's constructor reads
        # (the nodes of observer_controller_node share options: the second must have the first's mode).
        options.mode = declare_mode(self, options.mode)
        self.options = options
        self.fifo_priority = fifo_priority()
        self.config = load_config(self)
        self.period = self.config.control_period
        self.state_codec = JointStateCodec(self.config.joint_names, self.period)
        self.joints = self.state_codec.joints
        self._codecs: dict[str, StampedArrayCodec] = {}
        self.counters: dict[str, int] = {"invalid": 0}
        self.output_rate = RateMeter()
        self.step = -1
        self.done = False
        self._last_warning = -float("inf")
        self.live = LiveParameters(self.config.values).attach(self)  # tracks the writable parameters
        self.add_post_set_parameters_callback(lambda _: self.on_parameters_changed())
        self._status_publisher = self.create_publisher(message_type(STATUS), STATUS.local, qos_profile(STATUS.qos))
        self.create_timer(STATUS_PERIOD, self.publish_status)

    def on_parameters_changed(self) -> None:
        """A writable parameter changed (``self.live`` holds the new values); nodes override."""

    # ---- publishing ------------------------------------------------------------------------
    def create_graph_publisher(self, topic: Topic, rows_per_sample: int | None = None) -> Publisher:
        """The publisher of ``topic``; with ``rows_per_sample``, one row per control period,
        its history is counted in time (wire.topics.block_publisher_qos)."""
        qos = topic.publisher_qos if rows_per_sample is None else block_publisher_qos(topic, rows_per_sample, self.period)
        return self.create_publisher(message_type(topic), topic.local, qos_profile(qos))

    def codec(self, topic: Topic) -> StampedArrayCodec:
        codec = self._codecs.get(topic.name)
        if codec is None:
            codec = self._codecs[topic.name] = StampedArrayCodec(topic, self.config.joint_names, self.period)
        return codec

    def publish_stamped(self, publisher: Publisher, topic: Topic, step: int,
                        rows: Sequence[np.ndarray], time: float | None = None) -> None:
        publisher.publish(self.codec(topic).encode(step, rows, time))

    def count(self, counter: str, amount: int = 1) -> None:
        self.counters[counter] = self.counters.get(counter, 0) + amount

    def status(self) -> dict[str, Any]:
        """What the node reports on /fts_control/status; nodes extend it."""
        return {"node": self.get_name(), "mode": self.options.mode, "step": self.step,
                "outputs": self.output_rate.count, "rate_hz": self.output_rate.rate_hz,
                "counters": dict(self.counters), "done": self.done,
                "cpu_us_per_output": self.output_rate.cpu_us_per_tick, "fifo_priority": self.fifo_priority,
                "rss_kib": resident_kib()}

    def create_timer(self, timer_period_sec: float, callback: Callable[[], None], *args, **kwargs):
        """Node.create_timer, for a callback that may publish as the node stops: SIGINT/SIGTERM
        can shut the context down between the timer firing and its publish, which then raises
        rclpy's RuntimeError; the callback's work is dropped then, since the node is stopping."""
        def tolerating_stop() -> None:
            try:
                callback()
            except RuntimeError as error:
                if self.context.ok():
                    raise
                self.get_logger().debug(f"timer callback dropped while stopping: {error}")

        return super().create_timer(timer_period_sec, tolerating_stop, *args, **kwargs)

    def publish_status(self) -> None:
        self._status_publisher.publish(String(data=json.dumps(self.status())))

    # ---- inputs (taken serialized and decoded by the codecs of wire/codecs.py) -----------------------
    def subscribe_joint_states(self, callback: Callable[[JointSample], None], require_effort: bool = True) -> None:
        self._subscribe_decoded(JOINT_STATES, partial(self.state_codec.decode, require_effort=require_effort), callback)

    def subscribe_stamped(self, topic: Topic, callback: Callable[[StampedArray], None] | Callable[[list[StampedArray]], None],
                          blocks: bool = False) -> None:
        """``callback`` gets a StampedArray, or with ``blocks`` the list of a message's steps."""
        self._subscribe_decoded(topic, self.codec(topic).decode_steps if blocks else self.codec(topic).decode, callback)

    def _subscribe_decoded(self, topic: Topic, decode: Callable[[bytes], Any], callback: Callable[[Any], None]):
        """A raw subscription whose messages reach ``callback`` decoded; a rejected one is dropped."""
        def receive(raw: bytes) -> None:
            try:
                sample = decode(raw)
            except MessageError as error:
                self.drop_input(self.resolve_topic_name(topic.local), error)
                return
            callback(sample)

        return self.create_subscription(message_type(topic), topic.local, receive, qos_profile(topic.qos), raw=True)

    def drop_input(self, topic: str, error: Exception) -> None:
        """Count a rejected message and warn, at most once per WARNING_THROTTLE seconds."""
        self.count("invalid")
        now = time.monotonic()
        if now - self._last_warning >= WARNING_THROTTLE:
            self._last_warning = now
            self.get_logger().warning(
                f"dropped input on {topic}: {error} ({self.counters['invalid']} dropped so far)"
            )
