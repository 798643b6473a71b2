"""The in-process rclpy listener of a running graph (:class:`GraphMonitor`): bring-up's only
rclpy import, so the rest of bring-up (its commands, processes and summary) loads without ROS."""

from __future__ import annotations

import json
import os
import threading
from contextlib import contextmanager
from typing import Any, Iterable, Iterator

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor

from ..core.parameters import SystemConfig
from ..nodes.ros_interfaces import message_type, qos_profile
from ..wire.codecs import JointStateCodec, MessageError, StampedArrayCodec
from ..wire.topics import COMMAND_STAMPED, DESIRED_TRAJECTORY, DISTURBANCE_ESTIMATE, JOINT_STATES, STATUS, listener_qos

DISCOVERY_RANGE = "ROS_AUTOMATIC_DISCOVERY_RANGE"


@contextmanager
def discovery_range(value: str | None) -> Iterator[None]:
    """``ROS_AUTOMATIC_DISCOVERY_RANGE=value`` in this process's environment for the block only
    (``None``: unchanged), restored afterwards.

    rcl reads the variable once, when a context is initialised (``rclpy.init``), and rclpy has
    no init option for it; so it is set around that call and the caller's environment is left
    as it was. Not for use while another thread of the process initialises a ROS context.
    """
    with environment_variable(DISCOVERY_RANGE, value):
        yield


@contextmanager
def environment_variable(name: str, value: str | None) -> Iterator[None]:
    """``name=value`` in this process's environment (which child processes inherit) for the
    block only (``None``: unchanged), restored afterwards."""
    if value is None:
        yield
        return
    previous = os.environ.get(name)
    os.environ[name] = value
    try:
        yield
    finally:
        if previous is None:
            del os.environ[name]
        else:
            os.environ[name] = previous


class GraphMonitor:
    """An in-process rclpy listener of the graph: per-step arrays and each node's newest status.

    Arrays have ``steps + 1`` rows (state k = steps is the final one) and are NaN where no sample
    arrived. ``trace=False`` listens to the status only (for benchmarks). It subscribes to
    /joint_states last, once its other subscriptions are matched to their publishers: the plant
    (started with one more ``--subscribers``) does not start before its /joint_states writer is
    matched to every listener, so the monitor hears every step. ``localhost``: discover on this
    machine only, as the nodes bring-up starts (:func:`discovery_range`).
    """

    def __init__(self, config: SystemConfig, domain_id: int, trace: bool = True, namespace: str = "",
                 localhost: bool = True):
        self.config = config
        self.state_codec = JointStateCodec(config.joint_names, config.control_period)
        rows, n = config.steps + 1, len(config.joint_names)
        self.position, self.velocity, self.effort, self.desired_position, self.command, \
            self.disturbance_estimate = (np.full((rows, n), np.nan) for _ in range(6))
        self.safe = np.zeros(rows, dtype=bool)
        self.statuses: dict[str, dict[str, Any]] = {}
        self._lock = threading.Lock()
        self._context = Context()
        with discovery_range("LOCALHOST" if localhost else None):
            rclpy.init(context=self._context, domain_id=domain_id)
        self._node = rclpy.create_node("fts_control_bringup_monitor", context=self._context, namespace=namespace or None)
        self._node.create_subscription(message_type(STATUS), STATUS.local, self._on_status, qos_profile(STATUS.qos))
        self.trace = trace
        self._state_subscription = None
        self._inputs = [] if not trace else [
            self._node.create_subscription(message_type(topic), topic.local, self._wrap(topic, handler), qos_profile(listener_qos(topic)),
                                           raw=True)
            for topic, handler in ((DESIRED_TRAJECTORY, self._on_trajectory),
                                   (DISTURBANCE_ESTIMATE, self._on_estimate),
                                   (COMMAND_STAMPED, self._on_command))]
        self._executor = EventsExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._running = True
        self._thread = threading.Thread(target=self._spin, name="graph-monitor", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self._running and self._context.ok():
            self._executor.spin_once(timeout_sec=0.05)
            if self.trace and self._state_subscription is None and self._hears_graph():
                self._state_subscription = self._node.create_subscription(
                    message_type(JOINT_STATES), JOINT_STATES.local, self._on_state, qos_profile(listener_qos(JOINT_STATES)), raw=True)

    def missing_samples(self, steps: int) -> int:
        """Steps among 0..steps-1 with any traced topic not yet received."""
        with self._lock:
            columns = (self.position[:steps], self.velocity[:steps], self.effort[1:steps + 1],
                       self.desired_position[:steps], self.disturbance_estimate[:steps], self.command[:steps])
            received = np.all([np.all(np.isfinite(column), axis=1) for column in columns], axis=0)
        return int(steps - received.sum())

    def _hears_graph(self) -> bool:
        """Every traced topic's subscription is matched to its publisher (by the middleware)."""
        return all(subscription.get_publisher_count() >= 1 for subscription in self._inputs)

    @property
    def listeners(self) -> int:
        """Subscriptions to /joint_states this monitor adds to the graph."""
        return 1 if self.trace else 0

    def close(self) -> None:
        """Stop listening (its arrays and statuses stay); a second call does nothing."""
        if not self._running:
            return
        self._running = False
        self._thread.join(timeout=5.0)
        self._executor.shutdown()
        self._node.destroy_node()
        self._context.try_shutdown()

    # ---- callbacks -------------------------------------------------------------------------
    def _row(self, step: int) -> int | None:
        return step if 0 <= step < self.position.shape[0] else None

    def _on_status(self, message) -> None:
        status = json.loads(message.data)
        with self._lock:
            self.statuses[status.get("node", "?")] = status

    def _on_state(self, raw: bytes) -> None:
        try:
            sample = self.state_codec.decode(raw)
        except MessageError:
            return
        row = self._row(sample.step)
        if row is not None:
            self.position[row], self.velocity[row], self.effort[row] = sample.position, sample.velocity, sample.effort

    def _wrap(self, topic, handler):
        decode_steps = StampedArrayCodec(topic, self.config.joint_names, self.config.control_period).decode_steps

        def receive(raw: bytes) -> None:
            try:
                samples = decode_steps(raw)  # one step, or a block of the trajectory
            except MessageError:
                return
            for sample in samples:
                row = self._row(sample.step)
                if row is not None:
                    handler(row, sample)
        return receive

    def _on_trajectory(self, row: int, sample) -> None:
        self.desired_position[row] = sample["q_d"]

    def _on_estimate(self, row: int, sample) -> None:
        self.disturbance_estimate[row] = sample["d_hat"]

    def _on_command(self, row: int, sample) -> None:
        safe = bool(sample["safe"][0])
        if not safe or np.isnan(self.command[row, 0]):
            self.command[row] = sample["command"]
        self.safe[row] |= safe

    # ---- queries ---------------------------------------------------------------------------
    def status(self, node: str) -> dict[str, Any] | None:
        with self._lock:
            return self.statuses.get(node)

    def all_reported(self, names: Iterable[str]) -> bool:
        with self._lock:
            return all(name in self.statuses for name in names)

    def statuses_snapshot(self) -> dict[str, dict[str, Any]]:
        """A copy of each node's newest status, by node name."""
        with self._lock:
            return {name: dict(status) for name, status in self.statuses.items()}
