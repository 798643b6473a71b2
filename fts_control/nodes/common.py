"""Plumbing shared by the four nodes: arguments, the parameter schema, status, counters, spin.

A node file holds one small class (its publishers, subscriptions and one callback per input)
and ``main()``; everything ROS-generic lives here and every computation lives in
:mod:`fts_control.core.components`.
"""

from __future__ import annotations

import argparse
import enum
import faulthandler
import json
import os
import signal
import sys
import time
from dataclasses import dataclass
from functools import partial
from typing import Any, Callable, Sequence

import numpy as np
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.exceptions import InvalidHandle
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.signals import SignalHandlerGuardCondition
from rclpy.subscription import Subscription
from rclpy.utilities import remove_ros_args
from std_msgs.msg import String

from ..core.parameters import ParameterError, SystemConfig, build
from ..messages import (
    DEFAULT_MODE, JOINT_STATES, MODES, STATUS, JointSample, JointStateCodec, MessageError, StampedArray,
    StampedArrayCodec, Topic,
)
from .ros_parameters import LiveParameters, declare_schema_parameters

STATUS_PERIOD = 0.5  # s between two status messages of a node
WARNING_THROTTLE = 1.0  # s between two warnings about dropped inputs
EXIT_PARAMETER_ERROR = 2
TEARDOWN_TIMEOUT = 2.0  # s for rclpy's teardown once a node's work is out (bring-up's grace is 5 s)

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


def load_config(node: Node) -> SystemConfig:
    """The node's parameters, validated by the schema; ParameterError (one line) if invalid."""
    return build(declare_schema_parameters(node))


class StepOrder(enum.Enum):
    """How a sample's step index relates to the newest one seen on the same input."""

    FIRST = "first"
    NEXT = "next"
    GAP = "gaps"
    DUPLICATE = "duplicates"
    LATE = "late"


class StepTracker:
    """Classifies the step indices of one input stream (see docs/topics.md)."""

    def __init__(self) -> None:
        self.newest: int | None = None

    def classify(self, step: int) -> StepOrder:
        newest = self.newest
        if newest is None:
            order = StepOrder.FIRST
        elif step == newest + 1:
            order = StepOrder.NEXT
        elif step > newest + 1:
            order = StepOrder.GAP
        elif step == newest:
            return StepOrder.DUPLICATE
        else:
            return StepOrder.LATE
        self.newest = step
        return order


class RateMeter:
    """Counts events (samples); the mean rate between the first tick and the newest, and the CPU
    per event. A tick may count several samples (a trajectory block)."""

    def __init__(self) -> None:
        self.count = 0
        self._first_count = 0
        self._first = 0.0
        self._newest = 0.0
        self._first_cpu = 0.0

    def tick(self, now: float | None = None, count: int = 1) -> None:
        now = time.monotonic() if now is None else now
        if self.count == 0:
            self._first, self._first_count = now, count
            self._first_cpu = time.process_time()
        self._newest = now
        self.count += count

    @property
    def rate_hz(self) -> float:
        elapsed = self._newest - self._first
        return (self.count - self._first_count) / elapsed if self.count > self._first_count and elapsed > 0 else 0.0

    @property
    def cpu_us_per_tick(self) -> float:
        """CPU time of the whole process (all threads) per event since the first, in µs."""
        counted = self.count - self._first_count
        return (time.process_time() - self._first_cpu) / counted * 1e6 if counted > 0 else 0.0


def latency_summary(latencies_s: np.ndarray) -> dict[str, float]:
    """Percentiles of latencies given in seconds, in milliseconds."""
    if latencies_s.size == 0:
        return {"count": 0}
    p50, p90, p99 = np.percentile(latencies_s, [50, 90, 99]) * 1e3
    return {"count": int(latencies_s.size), "p50": float(p50), "p90": float(p90),
            "p99": float(p99), "max": float(latencies_s.max() * 1e3)}


class GraphNode(Node):
    """Base of the four nodes: parameters, joint index, counters, status, input decoding."""

    def __init__(self, name: str, options: NodeOptions):
        super().__init__(name)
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
        self._status_publisher = self.create_publisher(STATUS.type, STATUS.name, STATUS.qos)
        self.create_timer(STATUS_PERIOD, self.publish_status)

    def on_parameters_changed(self) -> None:
        """A writable parameter changed (``self.live`` holds the new values); nodes override."""

    # ---- publishing ------------------------------------------------------------------------
    def create_graph_publisher(self, topic: Topic) -> Publisher:
        return self.create_publisher(topic.type, topic.name, topic.publisher_qos)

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
                "cpu_us_per_output": self.output_rate.cpu_us_per_tick, "fifo_priority": self.fifo_priority}

    def publish_status(self) -> None:
        try:
            self._status_publisher.publish(String(data=json.dumps(self.status())))
        except RCLError:
            if self.context.ok():
                raise
            # SIGTERM shut the context down between the timer firing and this publish: no status

    # ---- inputs (taken serialized and decoded by messages.py's codecs) -----------------------
    def subscribe_joint_states(self, callback: Callable[[JointSample], None], require_effort: bool = True) -> None:
        self._subscribe_decoded(JOINT_STATES, partial(self.state_codec.decode, require_effort=require_effort), callback)

    def subscribe_stamped(self, topic: Topic, callback: Callable[[StampedArray], None] | Callable[[list[StampedArray]], None],
                          blocks: bool = False) -> None:
        """``callback`` gets a StampedArray, or with ``blocks`` the list of a message's steps."""
        self._subscribe_decoded(topic, self.codec(topic).decode_steps if blocks else self.codec(topic).decode, callback)

    def _subscribe_decoded(self, topic: Topic, decode: Callable[[bytes], Any], callback: Callable[[Any], None]) -> None:
        """A raw subscription whose messages reach ``callback`` decoded; a rejected one is dropped."""
        def receive(raw: bytes) -> None:
            try:
                sample = decode(raw)
            except MessageError as error:
                self.drop_input(topic.name, error)
                return
            callback(sample)

        self.create_subscription(topic.type, topic.name, receive, topic.qos, raw=True)

    def drop_input(self, topic: str, error: Exception) -> None:
        """Count a rejected message and warn, at most once per WARNING_THROTTLE seconds."""
        self.count("invalid")
        now = time.monotonic()
        if now - self._last_warning >= WARNING_THROTTLE:
            self._last_warning = now
            self.get_logger().warning(
                f"dropped input on {topic}: {error} ({self.counters['invalid']} dropped so far)"
            )


class WaitLoop:
    """A minimal single-threaded loop over rclpy's wait set, in place of an executor.

    rclpy's executors cost more per callback than the nodes' own work at 1 kHz (SingleThreaded
    ~500 lockstep steps/s, EventsExecutor.spin_once ~650 here); this loop waits on the node's
    subscriptions, timers, services and the signal guard condition, then runs what is ready:
    every message waiting on a subscription, every due timer, every service request.
    Waitables (QoS event handlers) are not waited on. It returns once the context is shut
    down, which rclpy's SIGINT/SIGTERM handler does.
    """

    def __init__(self, node: Node, timeout_sec: float = 0.1):
        self.node = node
        self.context = node.context
        self.timeout_ns = int(timeout_sec * 1e9)
        self._signal = SignalHandlerGuardCondition(self.context)
        self._key: tuple | None = None
        self._wait_set = None
        # per entity what a wake-up needs, looked up once per (re)build rather than per wake-up
        self._subscriptions: tuple = ()
        self._timers: tuple = ()
        self._services: tuple = ()

    def _entities(self) -> tuple:
        node = self.node
        return (tuple(node.subscriptions), tuple(node.timers), tuple(node.services))

    def _rebuild(self, key: tuple) -> None:
        subscriptions, timers, services = key
        self._key = key
        self._wait_set = _rclpy.WaitSet(len(subscriptions), 1, len(timers), 0, len(services), 0,
                                        self.context.handle)
        self._subscriptions = tuple(
            (s.handle, s.msg_type, s.raw, s.callback, s._callback_type is not Subscription.CallbackType.MessageOnly)
            for s in subscriptions)
        self._timers = tuple((t.handle, t.callback) for t in timers)
        self._services = tuple((s.handle, s) for s in services)

    def spin_once(self) -> bool:
        """Wait once and run what is ready; False once the context is shut down."""
        key = self._entities()
        if key != self._key:
            self._rebuild(key)
        wait_set = self._wait_set
        wait_set.clear_entities()
        try:  # added in this order, so an entity's index in the wait set is its index here
            for handle, *_ in self._subscriptions:
                wait_set.add_subscription(handle)
            for handle, _ in self._timers:
                wait_set.add_timer(handle)
            for handle, _ in self._services:
                wait_set.add_service(handle)
        except InvalidHandle:
            self._key = None  # destroyed meanwhile: rebuild next time
            return self.context.ok()
        wait_set.add_guard_condition(self._signal.handle)
        wait_set.wait(self.timeout_ns)
        if not self.context.ok():
            return False
        is_ready = wait_set.is_ready
        for index, (handle, callback) in enumerate(self._timers):
            if is_ready("timer", index):
                try:
                    if handle.is_timer_ready():
                        handle.call_timer()
                        callback()
                except InvalidHandle:
                    pass  # destroyed by an earlier callback of this round
        for index, (handle, msg_type, raw, callback, with_info) in enumerate(self._subscriptions):
            if is_ready("subscription", index):
                while True:  # drain: every sample waiting now, in order
                    try:
                        taken = handle.take_message(msg_type, raw)
                    except (InvalidHandle, RCLError):
                        if self.context.ok():  # destroyed by a callback of this round: rebuild
                            self._key = None
                            break
                        raise
                    if taken is None:
                        break
                    if with_info:
                        callback(*taken)
                    else:
                        callback(taken[0])
        for index, (handle, service) in enumerate(self._services):
            if is_ready("service", index):
                request, header = handle.service_take_request(service.srv_type.Request)
                if header is not None:
                    service.send_response(service.callback(request, service.srv_type.Response()), header)
        return self.context.ok()

    def spin(self) -> None:
        while self.spin_once():
            pass

    def destroy(self) -> None:
        try:
            self._signal.destroy()
        except (InvalidHandle, ValueError):
            pass


def run_node(factory: Callable[[NodeOptions], GraphNode], name: str, argv: Sequence[str] | None = None) -> int:
    """``main()`` of every node: init, build the node, spin a :class:`WaitLoop`, shut down.

    Exits 2 with the one-line message when the parameters are invalid; 0 on SIGINT/SIGTERM.
    """
    argv = list(sys.argv if argv is None else argv)
    options = parse_node_arguments(argv)
    init(argv, options.priority)
    node = None
    try:
        try:
            node = factory(options)
        except ParameterError as error:
            rclpy.logging.get_logger(name).fatal(str(error))
            return EXIT_PARAMETER_ERROR
        spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        if rclpy.ok():
            raise
        # SIGTERM while the node was still being built invalidated the context: a normal stop
    finally:
        tear_down(node)
    return 0


def init(argv: Sequence[str] | None, priority: int = 0) -> None:
    """rclpy.init, and SIGUSR1 dumps the process's Python stacks to its log (bring-up sends it
    to a node that has not exited 5 s after SIGTERM, before it SIGKILLs it).

    ``priority`` > 0: SCHED_FIFO for every thread so far (numpy's BLAS starts some at import)
    and, set before rclpy.init, inherited by the middleware threads it starts; where that is not
    permitted (no CAP_SYS_NICE or rtprio limit) the node warns and runs under the default
    scheduler, as ros2_control's controller manager does.
    """
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    refused = None
    if priority > 0:
        try:
            for thread in os.listdir("/proc/self/task"):
                os.sched_setscheduler(int(thread), os.SCHED_FIFO, os.sched_param(priority))
        except OSError as error:
            refused = error
    rclpy.init(args=argv)
    if refused is not None:
        rclpy.logging.get_logger("fts_control").warning(
            f"--priority {priority}: SCHED_FIFO refused ({refused.strerror}); running under the default scheduler")


def fifo_priority() -> int:
    """The process's SCHED_FIFO priority, 0 under any other policy."""
    return os.sched_getparam(0).sched_priority if os.sched_getscheduler(0) == os.SCHED_FIFO else 0


def spin(node: Node) -> None:
    """Run ``node`` on a :class:`WaitLoop` until SIGINT/SIGTERM shuts the context down."""
    loop = WaitLoop(node)
    try:
        loop.spin()
    except RCLError:
        if node.context.ok():
            raise
        # a callback published while SIGTERM was shutting the context down: a normal stop
    finally:
        loop.destroy()


def tear_down(node: Node | None, timeout: float = TEARDOWN_TIMEOUT) -> None:
    """destroy_node + rclpy shutdown, bounded by the kernel.

    Here the teardown of a process with raw subscriptions now and then never returns after
    SIGTERM (the recorder about one stop in six; in CI the plant, and the controller stuck in
    rcl's node destruction while holding the GIL, so no Python-level timeout can end it).
    Everything the node had to deliver is out by now (published, or the recorder's file closed),
    so a teardown still running after ``timeout`` has the process's Python stacks written to its
    log and is ended by SIGALRM: exit status -SIGALRM, which bring-up reports as a forced
    teardown, not a failure.
    """
    faulthandler.dump_traceback_later(0.9 * timeout)  # where it hangs, just before the alarm
    signal.signal(signal.SIGALRM, signal.SIG_DFL)
    signal.setitimer(signal.ITIMER_REAL, timeout)
    if node is not None:
        node.destroy_node()
    rclpy.try_shutdown()
    signal.setitimer(signal.ITIMER_REAL, 0)
    faulthandler.cancel_dump_traceback_later()