"""foxglove_node: the graph's topics, live, on a Foxglove WebSocket server (foxglove-sdk).

    foxglove_node [--port 8765] [--mode realtime|lockstep] --ros-args [--params-file F] [-p k:=v]

A passive listener like recorder_node, in its own process: serialized subscriptions with
``wire.topics.listener_qos`` to /joint_states, the four step-stamped topics and the status. Each is
decoded by joint and field name with the codecs of wire/codecs.py and logged as JSON, with a JSON schema,
on a Foxglove channel of the same name, served on ws://127.0.0.1:PORT (foxglove-sdk's subprotocol
``foxglove.sdk.v1``, the Foxglove WebSocket protocol v1 under its current name). A realtime
controller publishes three of those topics' samples in /controller/state blocks instead: the
newest row of each block goes to their channels, so one layout serves both modes.

* Time: every stamped message carries its step's time in ``header.stamp`` ({sec, nsec}) and as
  its log time, so Foxglove plots q_k and q_d,k of one step at the same x. The client's clock is
  the stamps' clock: in realtime the wall clock (the stamps are wall-clock time); in lockstep the
  server's ``time`` capability, set to the newest forwarded /joint_states stamp (simulation time).
* Load: at most one message per FORWARD_PERIOD per topic is decoded and forwarded (the status, a
  few per second, always is); a channel no client subscribes to is not decoded at all, except
  /joint_states in lockstep, which drives the clock.

SIGINT/SIGTERM stop the server and the node (exit 0); exit 2 on invalid parameters or a port in use.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import foxglove
from foxglove.websocket import Capability
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from ..core.parameters import ParameterError, SystemConfig
from ..wire.codecs import ControllerStateCodec, JointStateCodec, MessageError, NANOSECONDS, StampedArrayCodec
from ..wire.topics import (
    COMMAND_STAMPED, CONTROLLER_INTERNALS, CONTROLLER_STATE, CONTROLLER_STATE_PARTS, DESIRED_TRAJECTORY, DISTURBANCE_ESTIMATE, JOINT_STATES, STATUS, Topic, listener_qos,
)
from .arguments import add_mode_flag, own_arguments
from .graph_node import WARNING_THROTTLE, load_config
from .process import run_process
from .ros_interfaces import message_type, qos_profile
from .ros_parameters import declare_mode

NAME = "foxglove_node"
HOST = "127.0.0.1"
DEFAULT_PORT = 8765
FORWARD_PERIOD = 0.01  # s: at most 100 messages per second per topic reach the server
STAMPED_TOPICS = (DESIRED_TRAJECTORY, DISTURBANCE_ESTIMATE, COMMAND_STAMPED, CONTROLLER_INTERNALS)

Message = dict[str, Any]  # a JSON object


class ServerError(RuntimeError):
    """The WebSocket server could not start; the text names the address."""


# --------------------------------------------------------------------------------------------
# ROS message -> JSON message, by joint and field name
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class JsonBridge:
    """One topic as a Foxglove JSON channel: its JSON schema and ``encode``, which turns the
    topic's CDR bytes into the JSON message and its stamp in ns (None: unstamped) or raises
    MessageError. ``throttled``: forwarded at most once per FORWARD_PERIOD."""

    topic: Topic
    schema: dict[str, Any]
    encode: Callable[[bytes], tuple[Message, int | None]]
    throttled: bool = True


def _numbers(description: str) -> dict[str, Any]:
    return {"type": "array", "items": {"type": "number"}, "description": description}


_STRINGS = {"type": "array", "items": {"type": "string"}}
_HEADER = {
    "type": "object",
    "properties": {"stamp": {"type": "object", "description": "the step's time t_k",
                             "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}},
}


def _schema(topic: Topic, properties: dict[str, Any]) -> dict[str, Any]:
    return {"type": "object", "title": f"fts_control{topic.name}", "description": topic.description,
            "properties": properties}


def _header(stamp_ns: int) -> dict[str, Any]:
    sec, nsec = divmod(stamp_ns, NANOSECONDS)
    return {"stamp": {"sec": sec, "nsec": nsec}}


def joint_state_bridge(config: SystemConfig) -> JsonBridge:
    """/joint_states as {header, name, position, velocity, effort} in configured joint order
    (effort empty when the publisher sends none)."""
    codec = JointStateCodec(config.joint_names, config.control_period)
    names = list(config.joint_names)
    schema = _schema(JOINT_STATES, {
        "header": _HEADER, "name": _STRINGS, "position": _numbers("q [rad]"), "velocity": _numbers("dq [rad/s]"),
        "effort": _numbers("torque applied over the previous period [N m]"),
    })

    def encode(raw: bytes) -> tuple[Message, int]:
        state = codec.decode(raw, require_effort=False)
        return {"header": _header(state.stamp_ns), "name": names, "position": state.position.tolist(),
                "velocity": state.velocity.tolist(),
                "effort": state.effort.tolist() if state.has_effort else []}, state.stamp_ns

    return JsonBridge(JOINT_STATES, schema, encode)


def stamped_message(topic: Topic, key: int, time: float, joint_names: list[str], rows) -> tuple[Message, int]:
    """The JSON message of one step of ``topic`` (``rows``: its fields' values in their order)
    and its stamp [ns]."""
    stamp_ns = round(time * NANOSECONDS)
    message = {"header": _header(stamp_ns), "key": key, "time": time, "joint_names": joint_names}
    message.update((field, row.tolist()) for field, row in zip(topic.fields, rows))
    return message, stamp_ns


def stamped_bridge(topic: Topic, config: SystemConfig) -> JsonBridge:
    """A step-stamped topic as {header, key, time, joint_names, <field>: [per joint]} in
    configured joint order; of a block of steps, its first step."""
    codec = StampedArrayCodec(topic, config.joint_names, config.control_period)
    names = list(config.joint_names)
    schema = _schema(topic, {
        "header": _HEADER,
        "key": {"type": "integer", "description": "data[0]: step k (lockstep) or the state's stamp in us (realtime)"},
        "time": {"type": "number", "description": "data[1]: t_k [s]"},
        "joint_names": _STRINGS,
        **{field: _numbers(f"{field}, per joint") for field in topic.fields},
    })

    def encode(raw: bytes) -> tuple[Message, int]:
        sample = codec.decode_steps(raw)[0]
        return stamped_message(topic, sample.step, sample.time, names, [sample[field] for field in topic.fields])

    return JsonBridge(topic, schema, encode)


def controller_state_messages(config: SystemConfig) -> Callable[[bytes], list[tuple[Topic, Message, int]]]:
    """A /controller/state block (realtime) as the messages of CONTROLLER_STATE_PARTS' channels
    for its newest row; MessageError if it cannot be decoded."""
    codec = ControllerStateCodec(config.joint_names)
    names = list(config.joint_names)
    starts = [CONTROLLER_STATE.fields.index(topic.fields[0]) for topic in CONTROLLER_STATE_PARTS]

    def encode(raw: bytes) -> list[tuple[Topic, Message, int]]:
        keys, rows = codec.decode(raw)
        row, key = rows[-1], int(keys[-1])
        return [(topic, *stamped_message(topic, key, float(row[1, 0]), names, row[at:at + len(topic.fields)]))
                for topic, at in zip(CONTROLLER_STATE_PARTS, starts)]

    return encode


def status_bridge() -> JsonBridge:
    """The status JSON of every node, as published but with NaN and Infinity, which JSON lacks,
    as null (a few per second: not throttled)."""
    schema = _schema(STATUS, {
        "node": {"type": "string"}, "mode": {"type": "string"}, "step": {"type": "integer"},
        "rate_hz": {"type": "number"}, "done": {"type": "boolean"}, "counters": {"type": "object"},
    })

    def encode(raw: bytes) -> tuple[Message, None]:
        text = deserialize_message(raw, message_type(STATUS)).data
        try:
            status = json.loads(text, parse_constant=lambda _: None)
            if not isinstance(status, dict):
                raise ValueError("not a JSON object")
        except ValueError as error:
            raise MessageError(f"{STATUS.name}: {error}: {text[:80]!r}") from None
        return status, None

    return JsonBridge(STATUS, schema, encode, throttled=False)


def bridges(config: SystemConfig) -> tuple[JsonBridge, ...]:
    """Every channel the node serves."""
    return (joint_state_bridge(config), *(stamped_bridge(topic, config) for topic in STAMPED_TOPICS), status_bridge())


class Throttle:
    """Lets an event through when at least ``period`` seconds passed since the last one it let through."""

    def __init__(self, period: float):
        self.period = period
        self._last = -math.inf

    def __call__(self, now: float) -> bool:
        if now - self._last < self.period:
            return False
        self._last = now
        return True


# --------------------------------------------------------------------------------------------
# The node
# --------------------------------------------------------------------------------------------

class FoxgloveNode(Node):
    """Raw subscriptions to the graph's topics, each forwarded to its channel on the server."""

    def __init__(self, port: int, mode_flag: str | None):
        super().__init__(NAME)
        config = load_config(self)
        mode = declare_mode(self, mode_flag)
        self.lockstep = mode == "lockstep"
        self.context_foxglove = foxglove.Context()
        try:
            self.server = foxglove.start_server(name="fts_control", host=HOST, port=port,
                                                capabilities=[Capability.Time] if self.lockstep else [],
                                                context=self.context_foxglove)
        except RuntimeError as error:
            raise ServerError(f"{NAME}: cannot serve on {HOST}:{port} ({error}); choose another --port") from None
        self.dropped = 0
        self._last_warning = -math.inf
        self.channels = {bridge.topic.name: self._forward(bridge) for bridge in bridges(config)}
        if not self.lockstep:
            self._forward_controller_state(controller_state_messages(config))
        self.get_logger().info(
            f"serving {len(config.joint_names)} joints' topics ({mode}) on ws://{HOST}:{self.server.port}")

    def _forward(self, bridge: JsonBridge) -> foxglove.Channel:
        channel = foxglove.Channel(bridge.topic.name, schema=bridge.schema, context=self.context_foxglove)
        throttle = Throttle(FORWARD_PERIOD if bridge.throttled else 0.0)
        clock = self.lockstep and bridge.topic is JOINT_STATES  # the server's time follows the plant's stamps
        server, monotonic = self.server, time.monotonic

        def receive(raw: bytes) -> None:
            if not (clock or channel.has_sinks()) or not throttle(monotonic()):
                return
            try:
                message, stamp_ns = bridge.encode(raw)
            except MessageError as error:
                self.drop_input(bridge.topic.name, error)
                return
            if clock:
                server.broadcast_time(stamp_ns)
            channel.log(message, log_time=stamp_ns)

        self.create_subscription(message_type(bridge.topic), bridge.topic.name, receive, qos_profile(listener_qos(bridge.topic)), raw=True)
        return channel

    def _forward_controller_state(self, encode: Callable[[bytes], list[tuple[Topic, Message, int]]]) -> None:
        """Each /controller/state block's newest row onto the channels of its three topics."""
        channels = [self.channels[topic.name] for topic in CONTROLLER_STATE_PARTS]

        def receive(raw: bytes) -> None:
            if not any(channel.has_sinks() for channel in channels):
                return
            try:
                messages = encode(raw)
            except MessageError as error:
                self.drop_input(CONTROLLER_STATE.name, error)
                return
            for channel, (_, message, stamp_ns) in zip(channels, messages):
                channel.log(message, log_time=stamp_ns)

        self.create_subscription(message_type(CONTROLLER_STATE), CONTROLLER_STATE.name, receive, qos_profile(listener_qos(CONTROLLER_STATE)),
                                 raw=True)

    def drop_input(self, topic: str, error: Exception) -> None:
        """Count a message that cannot be decoded and warn, at most once per WARNING_THROTTLE seconds."""
        self.dropped += 1
        now = time.monotonic()
        if now - self._last_warning >= WARNING_THROTTLE:
            self._last_warning = now
            self.get_logger().warning(f"dropped input on {topic}: {error} ({self.dropped} dropped so far)")

    def close(self) -> None:
        self.server.stop()


def parse_arguments(argv: Sequence[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog=NAME, description=__doc__.splitlines()[0])
    parser.add_argument("--port", type=int, default=DEFAULT_PORT,
                        help=f"TCP port of the WebSocket server on {HOST} (default {DEFAULT_PORT}; 0: any free port)")
    add_mode_flag(parser)  # realtime: the client keeps the wall clock; lockstep: the server's clock is the plant's stamps
    arguments = parser.parse_args(own_arguments(argv))
    if not 0 <= arguments.port <= 65535:
        parser.error(f"--port {arguments.port} is not a TCP port (0-65535)")
    return arguments


def main(args: list[str] | None = None) -> int:
    argv = list(sys.argv if args is None else args)
    options = parse_arguments(argv)
    return run_process(lambda: FoxgloveNode(options.port, options.mode), NAME, argv,
                       refused=(ParameterError, ServerError))


if __name__ == "__main__":
    sys.exit(main())
