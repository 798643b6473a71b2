"""empty_node: the topics of observer_node or controller_node without their work, the floor a
node's CPU per state is measured against (``fts-control bench --only nodes`` starts it in a
realtime bring-up in place of the node ``--replaces`` names, everything else unchanged).

It is a plain rclpy node with the name of the node it replaces, its subscriptions and
publishers (names, types, QoS) and its status, spun as every node of the package is
(:func:`fts_control.nodes.process.run_process`); per state it publishes a message of the shape
the replaced node publishes per state, built once at start-up, and computes nothing:

* for observer_node: subscribes to /joint_states (and to the effort command when
  ``observer.torque_source`` is ``command``: in ``auto`` the observer drops that subscription
  at the first state that reports effort, as mujoco_arm_node's do); per state publishes a
  /disturbance_estimate of zeros that carries the state's stamp, so the controller takes it as
  the fresh estimate of that state, as it takes the observer's;
* for controller_node: subscribes to /joint_states, /disturbance_estimate and
  ~/joint_trajectory, publishes per state the effort command that holds the arm against gravity
  at q(0) (sat(G0(q0)), computed once: an arm given zero torque falls, and a falling arm costs
  the arm's node and the observer more than one that tracks) and a /controller/state block of
  zeros every ``controller.state_block`` states; it has the ``~/controller_state`` publisher but
  no timer for it, no watchdog timer, no FollowJointTrajectory action server and no declared
  parameters.

Realtime mode only (in lockstep the plant waits for commands of the right step).

    empty_node --replaces observer_node|controller_node --mode realtime [--priority P]
               --ros-args --params-file FILE
"""

from __future__ import annotations

import argparse
import json
import os
import struct
import sys
import time
from typing import Sequence

import numpy as np
from control_msgs.msg import JointTrajectoryControllerState
from rclpy.node import Node
from std_msgs.msg import String

from ..core.components import DisturbanceObserver, SaturatedController
from ..core.parameters import ParameterError, SystemConfig, build, load_parameter_file
from ..logic.realtime import Watchdog
from ..process_cpu import resident_kib
from ..wire.cdr import joint_state_stamp_ns
from ..wire.codecs import (
    NANOSECONDS, CommandCodec, ControllerStateCodec, JointSample, JointStateCodec, StampedArrayCodec, stamp_key,
)
from ..wire.topics import (
    CONTROLLER_STATE, DISTURBANCE_ESTIMATE, EFFORT_COMMAND, GOAL_SUBSCRIPTION, JOINT_STATES, JOINT_TRAJECTORY, STATUS,
    block_publisher_qos,
)
from .arguments import add_mode_flag
from .controller_state import TOPIC as CONTROLLER_STATE_TOPIC, ControllerStateTemplate
from .executables import CONTROLLER_NODE, OBSERVER_NODE
from .graph_node import STATUS_PERIOD
from .process import fifo_priority, run_process
from .ros_interfaces import message_type, qos_profile
from .ros_parameters import LiveParameters, declare_schema_parameters

NAME = "empty_node"
REPLACEABLE = (OBSERVER_NODE, CONTROLLER_NODE)
_KEY_AND_TIME = struct.Struct("<dd")  # data[0:2] of a realtime step-stamped array: the state's key and time


class EstimateTemplate:
    """A /disturbance_estimate of zeros, serialized once; :meth:`for_state` writes a state's key
    and time into it (data[0], data[1], the last values before the rows) and returns the bytes."""

    def __init__(self, config: SystemConfig):
        n = len(config.joint_names)
        zeros = np.zeros(n)
        self._buffer = bytearray(StampedArrayCodec(DISTURBANCE_ESTIMATE, config.joint_names, config.control_period)
                                 .encode(0, [zeros] * len(DISTURBANCE_ESTIMATE.fields), 0.0))
        self._at = len(self._buffer) - 8 * (2 + len(DISTURBANCE_ESTIMATE.fields) * n)

    def for_state(self, state: bytes) -> bytes:
        stamp_ns = joint_state_stamp_ns(state)
        _KEY_AND_TIME.pack_into(self._buffer, self._at, float(stamp_key(stamp_ns)), stamp_ns / NANOSECONDS)
        return bytes(self._buffer)


def hold_torque(config: SystemConfig) -> np.ndarray:
    """sat(G0(q0)): the torque that holds the nominal arm at its initial position."""
    return SaturatedController(config).safe_command(config.initial_position, "gravity")


def controller_state_block(config: SystemConfig) -> bytes:
    """A full /controller/state block of ``controller.state_block`` rows of zeros."""
    n, block = len(config.joint_names), config.values["controller.state_block"]
    codec = ControllerStateCodec(config.joint_names, block)
    zeros = np.zeros(n)
    for _ in range(block):
        codec.add(0, 0.0, zeros, False, (zeros,) * 4, (zeros,) * 3)
    return codec.block()


ADDS_ENVIRONMENT = "FTS_CONTROL_EMPTY_NODE_ADDS"  # --adds' default: bring-up's children inherit the environment
#: What ``--adds`` can give the empty node, one part of the replaced node's work each (the
#: experiment that finds what a node's CPU per state above the floor goes to).
ADDITIONS = {
    "parameters": "the schema's parameters declared, with the live checks' callbacks",
    "action": "controller: the FollowJointTrajectory action server and its monitor timer (no goal)",
    "watchdog": "controller: the watchdog's timer at its check period",
    "state_topic": "controller: ~/controller_state built and published at state_publish_rate",
    "decode": "each input decoded by the node's codecs",
    "compute": "decode, and the component's step per state (controller: on the newest estimate)",
    "encode": "the per-state message encoded by the node's codec (from the computed arrays with compute, else from "
              "the prebuilt message's) instead of the prebuilt bytes",
    "diagnostics": "controller: each state's row added to the /controller/state block",
}


class EmptyNode(Node):
    """The topics of the node ``replaces`` (one of :data:`REPLACEABLE`), a prebuilt message per state."""

    def __init__(self, replaces: str, config: SystemConfig, context=None, adds: Sequence[str] = ()):
        if replaces not in REPLACEABLE:
            raise ParameterError(f"--replaces {replaces!r}: {NAME} stands in for one of {', '.join(REPLACEABLE)}")
        super().__init__(replaces, context=context)
        self.replaces, self.config = replaces, config
        self.adds = set(adds) | ({"decode"} if "compute" in adds else set())
        unknown = sorted(self.adds - set(ADDITIONS))
        if unknown:
            raise ParameterError(f"--adds {','.join(unknown)}: {NAME} adds only {', '.join(ADDITIONS)}")
        self.states = self.outputs = self.blocks = 0
        self.fifo_priority = fifo_priority()
        self._status = self.create_publisher(message_type(STATUS), STATUS.local, qos_profile(STATUS.qos))
        self.create_timer(STATUS_PERIOD, self.publish_status)
        if "parameters" in self.adds:
            LiveParameters(declare_schema_parameters(self)).attach(self)
            self.add_post_set_parameters_callback(lambda _: None)
        names, period = config.joint_names, config.control_period
        n = len(names)
        self._zeros = np.zeros(n)
        self.state_codec = JointStateCodec(names, period)
        self.newest_state = None

        def ignore(raw: bytes) -> None:
            pass

        if replaces == OBSERVER_NODE:
            self.estimate = EstimateTemplate(config)
            self.estimate_codec = StampedArrayCodec(DISTURBANCE_ESTIMATE, names, period)
            self.observer = DisturbanceObserver(config) if "compute" in self.adds else None
            self.zero_rows = (self._zeros,) * len(DISTURBANCE_ESTIMATE.fields)
            self.estimates = self._publisher(DISTURBANCE_ESTIMATE)
            if config.values["observer.torque_source"] == "command":
                self._subscribe(EFFORT_COMMAND, ignore)
            self._subscribe(JOINT_STATES, self.on_observer_state)
        else:
            self.hold = hold_torque(config)
            self.command_codec = CommandCodec(names)
            self.command = self.command_codec.encode(self.hold)
            self.block, self.block_states = controller_state_block(config), config.values["controller.state_block"]
            self.diagnostics = ControllerStateCodec(names, self.block_states)
            self.controller = SaturatedController(config) if "compute" in self.adds else None
            self.estimate_codec = StampedArrayCodec(DISTURBANCE_ESTIMATE, names, period)
            self.newest_estimate = self._zeros
            self.commands = self._publisher(EFFORT_COMMAND)
            self.state_blocks = self.create_publisher(
                message_type(CONTROLLER_STATE), CONTROLLER_STATE.local,
                qos_profile(block_publisher_qos(CONTROLLER_STATE, self.block_states, config.control_period)))
            self.state_topic = self.create_publisher(JointTrajectoryControllerState, CONTROLLER_STATE_TOPIC, 10)
            self._subscribe(JOINT_STATES, self.on_controller_state)
            self._subscribe(DISTURBANCE_ESTIMATE, self.on_estimate if "decode" in self.adds else ignore)
            self.create_subscription(message_type(JOINT_TRAJECTORY), GOAL_SUBSCRIPTION, ignore,
                                     qos_profile(JOINT_TRAJECTORY.qos), raw=True)
            self.watchdog = Watchdog(config.values["safety.input_timeout"])
            if "watchdog" in self.adds:
                self.create_timer(self.watchdog.check_period, lambda: self.watchdog.check(time.monotonic_ns()))
            if "action" in self.adds:
                from control_msgs.action import FollowJointTrajectory
                from rclpy.action import ActionServer

                from .follow_joint_trajectory import ACTION
                self.action_server = ActionServer(self, FollowJointTrajectory, ACTION, execute_callback=lambda goal: None)
                self.create_timer(1.0 / config.values["action_monitor_rate"], lambda: None)
            if "state_topic" in self.adds:
                self.state_template = ControllerStateTemplate(names)
                self.create_timer(1.0 / config.values["state_publish_rate"], self.publish_state_topic)
        self.get_logger().info(f"empty stand-in for {replaces}: its topics, a prebuilt message per state, no computation"
                               + (f"; adds {', '.join(sorted(self.adds))}" if self.adds else ""))

    def _publisher(self, topic):
        return self.create_publisher(message_type(topic), topic.local, qos_profile(topic.publisher_qos))

    def _subscribe(self, topic, callback) -> None:
        self.create_subscription(message_type(topic), topic.local, callback, qos_profile(topic.qos), raw=True)

    def on_observer_state(self, raw: bytes) -> None:
        self.states += 1
        rows = self.zero_rows
        if "decode" in self.adds:
            state = self.state_codec.decode(raw, require_effort=False)
            if self.observer is not None:
                rows = (self.observer.update(state.position, state.velocity, state.effort, self.config.control_period),
                        self.observer.epsilon3, self.observer.sliding_variable)
        if "encode" in self.adds:
            stamp_ns = joint_state_stamp_ns(raw)
            self.estimates.publish(self.estimate_codec.encode(stamp_key(stamp_ns), rows, stamp_ns / NANOSECONDS))
        else:
            self.estimates.publish(self.estimate.for_state(raw))
        self.outputs += 1

    def on_estimate(self, raw: bytes) -> None:
        self.newest_estimate = self.estimate_codec.decode_field(raw, "d_hat")[1]

    def on_controller_state(self, raw: bytes) -> None:
        self.states += 1
        command, raw_command = self.hold, self.command
        if "watchdog" in self.adds:
            self.watchdog.feed(time.monotonic_ns())
        if "decode" in self.adds:
            state = self.newest_state = self.state_codec.decode(raw, require_effort=False)
            if self.controller is not None:
                zeros = self._zeros
                out = self.controller.step(state.position, state.velocity, self.config.initial_position, zeros, zeros,
                                           self.newest_estimate, self.config.control_period)
                command = out.saturated
        if "encode" in self.adds:
            raw_command = self.command_codec.encode(command)
        self.commands.publish(raw_command)
        self.outputs += 1
        if "diagnostics" in self.adds:
            zeros = (self._zeros,) * 4
            if self.diagnostics.add(self.states, 0.0, command, False, zeros, zeros[:3]):
                self.state_blocks.publish(self.diagnostics.block())
                self.blocks += 1
        elif self.states % self.block_states == 0:
            self.state_blocks.publish(self.block)
            self.blocks += 1

    def publish_state_topic(self) -> None:
        """~/controller_state of the newest state (decoded with ``decode``, else the initial one)."""
        state = self.newest_state or JointSample(0, 0.0, self.config.initial_position, self._zeros, self._zeros)
        self.state_topic.publish(self.state_template.encode(state, (self.config.initial_position, self._zeros, self._zeros),
                                                            self.hold))

    def status(self) -> dict:
        """The keys bring-up reads of the node it replaces, and ``empty``."""
        return {"node": self.replaces, "mode": "realtime", "empty": True, "step": -1, "outputs": self.outputs,
                "counters": {"states": self.states, "state_blocks": self.blocks}, "done": False,
                "fifo_priority": self.fifo_priority, "rss_kib": resident_kib()}

    def publish_status(self) -> None:
        if self.context.ok():
            self._status.publish(String(data=json.dumps(self.status())))


def parse_arguments(argv: Sequence[str]) -> argparse.Namespace:
    """``--replaces NODE [--mode realtime] [--priority P]`` and the ``--params-file`` of ``--ros-args``."""
    from rclpy.utilities import remove_ros_args

    parser = argparse.ArgumentParser(prog=NAME, description=__doc__.split("\n\n")[0])
    parser.add_argument("--replaces", choices=REPLACEABLE, required=True, help="the node whose topics it has")
    add_mode_flag(parser)
    parser.add_argument("--priority", type=int, default=0, choices=range(0, 100), metavar="0-99",
                        help="SCHED_FIFO with this priority, as the node it replaces (0: the default scheduler)")
    parser.add_argument("--adds", default=os.environ.get(ADDS_ENVIRONMENT, ""), metavar="PARTS",
                        help=f"comma-separated parts of the replaced node's work to add (default: ${ADDS_ENVIRONMENT}): "
                             + "; ".join(f"{name}: {what}" for name, what in ADDITIONS.items()))
    arguments = parser.parse_args(remove_ros_args(list(argv))[1:])
    ros = list(argv[list(argv).index("--ros-args"):]) if "--ros-args" in argv else []
    arguments.params_file = ros[ros.index("--params-file") + 1] if "--params-file" in ros[:-1] else None
    return arguments


def configuration(arguments: argparse.Namespace) -> SystemConfig:
    """The configuration of the parameter file (the defaults without one); realtime only."""
    if arguments.mode == "lockstep":
        raise ParameterError(f"{NAME} runs in realtime mode only (in lockstep the plant waits for stamped commands)")
    values = load_parameter_file(arguments.params_file, arguments.replaces) if arguments.params_file else {}
    if values.get("mode", "realtime") != "realtime":
        raise ParameterError(f"{NAME} runs in realtime mode only, the parameter file sets mode {values['mode']!r}")
    return build(values)


def main(args: list[str] | None = None) -> int:
    argv = list(sys.argv if args is None else args)
    arguments = parse_arguments(argv)
    return run_process(lambda: EmptyNode(arguments.replaces, configuration(arguments),
                                                 adds=[part for part in arguments.adds.split(",") if part]), NAME, argv, arguments.priority)


if __name__ == "__main__":
    sys.exit(main())
