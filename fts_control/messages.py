"""The topic contract of the fts_control graph: names, types, QoS and numpy conversions.

This module is the one place that knows how a control step travels as ROS messages
(docs/topics.md explains it in prose). Every conversion is by joint name, never by position
alone: a message may list the configured joints in any order and carry extra joints; one that
lacks a configured joint, has the wrong length or holds NaN/inf raises :class:`MessageError`.

Step numbering: step k is the control period that starts at t_k = k * control_period.

* ``/joint_states`` (sensor_msgs/JointState): q_k, dq_k and, in ``effort``, the torque the
  plant applied over [t_{k-1}, t_k] (zero at k = 0). ``header.stamp`` is the plant's simulation
  time t_k in both modes, so the step index is ``round(stamp / control_period)``.
* Step-stamped std_msgs/Float64MultiArray (every other topic but the plain command):
  ``layout.data_offset = 2``, ``data[0:2] = [k, t_k]`` (Float64MultiArray has no header), then
  the payload row-major as ``layout.dim = [field, joint]``; ``dim[0].label`` lists the fields
  and ``dim[1].label`` the joints, comma-separated.
* ``/effort_controller/commands``: the saturated torque as a plain n-element
  Float64MultiArray in the configured joint order, what ros2_control's effort
  forward_command_controller accepts.

The module imports only message packages (no rclpy node), so offline tools such as the
recorder can use it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field as dataclass_field
from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout, String

HEADER_LENGTH = 2  # data[0:2] = [step k, t_k] of every step-stamped Float64MultiArray
NANOSECONDS = 1_000_000_000


class MessageError(ValueError):
    """An incoming message cannot be turned into the configured arrays; the text says why."""


# --------------------------------------------------------------------------------------------
# Topics
# --------------------------------------------------------------------------------------------

#: Every topic of the graph is reliable, volatile, keep-last 10: at most one step is in
#: flight in lockstep, and in realtime a reader that lags 10 steps has lost the race anyway.
GRAPH_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: For passive listeners that must not lose samples (bring-up's monitor, the recorder), and
#: for every publisher of a step topic: a reliable writer drops what its history no longer
#: holds, so a listener that falls up to 1 s behind (the recorder, on 2 cores) loses nothing
#: while the graph's own readers keep only the newest 10.
MONITOR_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: Node status (JSON in std_msgs/String, a few per second); latched (transient local, the
#: newest per node) so a late listener sees the last one.
STATUS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


@dataclass(frozen=True)
class Topic:
    """One topic of the contract. ``fields`` label dim[0] of a step-stamped array; empty for
    JointState, the plain command and the status."""

    name: str
    type: type
    publisher: str
    description: str
    fields: tuple[str, ...] = ()
    qos: QoSProfile = dataclass_field(default_factory=lambda: GRAPH_QOS)

    @property
    def type_name(self) -> str:
        """The ROS type name, e.g. ``sensor_msgs/msg/JointState``."""
        module = self.type.__module__.split(".")[0]
        return f"{module}/msg/{self.type.__name__}"

    @property
    def stamped(self) -> bool:
        return bool(self.fields)

    @property
    def publisher_qos(self) -> QoSProfile:
        """What the topic's publisher offers: the deep history of MONITOR_QOS for step topics."""
        return MONITOR_QOS if self.qos is GRAPH_QOS else self.qos


JOINT_STATES = Topic(
    "/joint_states", JointState, "plant_node",
    "q_k [rad], dq_k [rad/s], effort = torque applied over [t_{k-1}, t_k] [N m]; stamp = t_k.",
)
DESIRED_TRAJECTORY = Topic(
    "/desired_trajectory", Float64MultiArray, "trajectory_node",
    "q_d(t_k) [rad], dq_d(t_k) [rad/s], ddq_d(t_k) [rad/s^2].",
    ("q_d", "dq_d", "ddq_d"),
)
DISTURBANCE_ESTIMATE = Topic(
    "/disturbance_estimate", Float64MultiArray, "observer_node",
    "AFSMDO estimate d_hat_k [rad/s^2] (the lumped disturbance of eq 18), adaptive gain eps3_hat_k, sliding variable s1_k [rad/s^2] (eq 19-23).",
    ("d_hat", "epsilon3_hat", "s1"),
)
EFFORT_COMMAND = Topic(
    "/effort_controller/commands", Float64MultiArray, "controller_node",
    "sat(tau_k) [N m], plain n elements in joint_names order (forward_command_controller).",
)
COMMAND_STAMPED = Topic(
    "/controller/command_stamped", Float64MultiArray, "controller_node",
    "The command published on /effort_controller/commands, with its step; safe = 1 for the safe command.",
    ("command", "safe"),
)
CONTROLLER_INTERNALS = Topic(
    "/controller/internals", Float64MultiArray, "controller_node",
    "tau_k unsaturated (eq 41) [N m], surface s_k (eq 31), eta_k used at step k (eq 34), dtau_k = tau_k - sat(tau_k) [N m].",
    ("tau", "s", "eta", "dtau"),
)
STATUS = Topic(
    "/fts_control/status", String, "every node",
    "JSON: node, mode, step, rate_hz, counters, latency_ms (plant), done; about 2 Hz.",
    qos=STATUS_QOS,
)

#: Every topic, for the recorder and the docs.
TOPICS: dict[str, Topic] = {
    topic.name: topic
    for topic in (JOINT_STATES, DESIRED_TRAJECTORY, DISTURBANCE_ESTIMATE, EFFORT_COMMAND,
                  COMMAND_STAMPED, CONTROLLER_INTERNALS, STATUS)
}


# --------------------------------------------------------------------------------------------
# Time and steps
# --------------------------------------------------------------------------------------------

def step_time(step: int, period: float) -> float:
    """t_k = k * dt [s]."""
    return step * period


def time_message(seconds: float) -> Time:
    """A builtin_interfaces/Time for ``seconds`` >= 0, rounded to the nanosecond."""
    total = int(round(seconds * NANOSECONDS))
    return Time(sec=total // NANOSECONDS, nanosec=total % NANOSECONDS)


def step_from_stamp(stamp: Time, period: float) -> int:
    """The step index k of a JointState stamped with t_k (exact: t_k is k dt to the ns)."""
    return int(round((stamp.sec * NANOSECONDS + stamp.nanosec) / (period * NANOSECONDS)))


# --------------------------------------------------------------------------------------------
# Joint order by name
# --------------------------------------------------------------------------------------------

class JointIndex:
    """Maps a message's joint list onto the configured joints, caching the last mapping."""

    def __init__(self, joint_names: Sequence[str]):
        if not joint_names:
            raise ValueError("joint_names is empty")
        self.joint_names = tuple(joint_names)
        self._cached_names: tuple[str, ...] | None = None
        self._cached_index: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.joint_names)

    def index(self, names: Sequence[str]) -> np.ndarray:
        """For each configured joint, its position in ``names``; MessageError if one is missing."""
        names = tuple(names)
        if names == self._cached_names:
            return self._cached_index
        positions = {name: i for i, name in enumerate(names)}
        if len(positions) != len(names):
            raise MessageError(f"joint names {list(names)} contain duplicates")
        missing = [name for name in self.joint_names if name not in positions]
        if missing:
            raise MessageError(f"message lacks configured joint(s) {missing} (it has {list(names)})")
        self._cached_names = names
        self._cached_index = np.array([positions[name] for name in self.joint_names], dtype=np.intp)
        return self._cached_index


def _finite_vector(values, expected_length: int, what: str) -> np.ndarray:
    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 1 or array.shape[0] != expected_length:
        raise MessageError(f"{what} has {array.size} values, expected {expected_length}")
    if not np.all(np.isfinite(array)):
        raise MessageError(f"{what} contains NaN or inf: {array.tolist()}")
    return array


# --------------------------------------------------------------------------------------------
# JointState
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class JointSample:
    """One /joint_states sample in configured joint order."""

    step: int
    time: float
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


def joint_state_message(joint_names: Sequence[str], step: int, period: float, position: np.ndarray,
                        velocity: np.ndarray, effort: np.ndarray) -> JointState:
    """The /joint_states message of step k (stamp = t_k)."""
    message = JointState()
    message.header.stamp = time_message(step_time(step, period))
    message.name = list(joint_names)
    message.position = np.asarray(position, dtype=np.float64).tolist()
    message.velocity = np.asarray(velocity, dtype=np.float64).tolist()
    message.effort = np.asarray(effort, dtype=np.float64).tolist()
    return message


def joint_sample(message: JointState, joints: JointIndex, period: float,
                 require_effort: bool = True) -> JointSample:
    """q, dq (and effort) of the configured joints; MessageError on any fault."""
    count = len(message.name)
    index = joints.index(message.name)
    position = _finite_vector(message.position, count, "JointState.position")[index]
    velocity = _finite_vector(message.velocity, count, "JointState.velocity")[index]
    if require_effort or len(message.effort):
        effort = _finite_vector(message.effort, count, "JointState.effort")[index]
    else:
        effort = np.zeros(len(joints))
    step = step_from_stamp(message.header.stamp, period)
    return JointSample(step, step_time(step, period), position, velocity, effort)


# --------------------------------------------------------------------------------------------
# Step-stamped Float64MultiArray
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class StampedArray:
    """A step-stamped array in configured joint order: ``values[field]`` has shape (n,)."""

    step: int
    time: float
    values: dict[str, np.ndarray]

    def __getitem__(self, field: str) -> np.ndarray:
        return self.values[field]


def stamped_array_message(topic: Topic, joint_names: Sequence[str], step: int, period: float,
                          rows: Sequence[np.ndarray]) -> Float64MultiArray:
    """``topic``'s message of step k; ``rows`` are its fields, each n values in joint order."""
    if len(rows) != len(topic.fields):
        raise ValueError(f"{topic.name} has fields {topic.fields}, got {len(rows)} rows")
    n = len(joint_names)
    message = Float64MultiArray()
    message.layout = MultiArrayLayout(
        dim=[
            MultiArrayDimension(label=",".join(topic.fields), size=len(topic.fields), stride=len(topic.fields) * n),
            MultiArrayDimension(label=",".join(joint_names), size=n, stride=n),
        ],
        data_offset=HEADER_LENGTH,
    )
    payload = np.concatenate([np.asarray(row, dtype=np.float64).reshape(n) for row in rows])
    message.data = [float(step), step_time(step, period), *payload.tolist()]
    return message


def stamped_array(message: Float64MultiArray, topic: Topic, joints: JointIndex) -> StampedArray:
    """Decode ``topic``'s message by field and joint name; MessageError on any fault."""
    layout = message.layout
    if layout.data_offset != HEADER_LENGTH or len(layout.dim) != 2:
        raise MessageError(
            f"{topic.name}: layout must have data_offset {HEADER_LENGTH} and 2 dims, "
            f"got data_offset {layout.data_offset} and {len(layout.dim)} dims"
        )
    fields = tuple(layout.dim[0].label.split(","))
    names = tuple(layout.dim[1].label.split(","))
    missing = [field for field in topic.fields if field not in fields]
    if missing:
        raise MessageError(f"{topic.name}: fields {list(fields)} lack {missing}")
    index = joints.index(names)
    expected = HEADER_LENGTH + len(fields) * len(names)
    data = _finite_vector(message.data, expected, f"{topic.name} data")
    step_value, time_value = data[0], data[1]
    if step_value < 0 or step_value != math.floor(step_value):
        raise MessageError(f"{topic.name}: step index {step_value} is not a non-negative integer")
    table = data[HEADER_LENGTH:].reshape(len(fields), len(names))
    values = {field: table[fields.index(field)][index] for field in topic.fields}
    return StampedArray(int(step_value), float(time_value), values)


# --------------------------------------------------------------------------------------------
# The plain effort command
# --------------------------------------------------------------------------------------------

def command_message(command: np.ndarray) -> Float64MultiArray:
    """The plain /effort_controller/commands message: n values in joint order, empty layout."""
    message = Float64MultiArray()
    message.data = np.asarray(command, dtype=np.float64).tolist()
    return message


def command_values(message: Float64MultiArray, joints: JointIndex) -> np.ndarray:
    """The n torques of a plain command (joint_names order); MessageError on any fault."""
    return _finite_vector(message.data, len(joints), EFFORT_COMMAND.name)
