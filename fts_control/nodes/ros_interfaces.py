"""The ROS side of the topic contract: a :class:`~fts_control.wire.topics.Topic`'s message class
and rclpy QoS profile, and the ROS messages the nodes build (goals, tracking reports)."""

from __future__ import annotations

import functools
import importlib
from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ..logic.realtime import NANOSECONDS
from ..wire.codecs import JointSample
from ..wire.topics import Qos, Topic


def message_type(topic: Topic) -> type:
    """The message class of ``topic``, e.g. sensor_msgs.msg.JointState for /joint_states."""
    package, kind, name = topic.type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


@functools.cache
def qos_profile(qos: Qos) -> QoSProfile:
    """rclpy's profile of ``qos``: keep-last, reliable, with its depth and durability."""
    durability = DurabilityPolicy.TRANSIENT_LOCAL if qos.transient_local else DurabilityPolicy.VOLATILE
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=qos.depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=durability)


# --------------------------------------------------------------------------------------------
# Goals and tracking reports
# --------------------------------------------------------------------------------------------

def joint_trajectory_message(joint_names: Sequence[str], stamp_ns: int, times_from_start_ns: Sequence[int],
                             positions: Sequence[np.ndarray], velocities: Sequence[np.ndarray] | None = None,
                             accelerations: Sequence[np.ndarray] | None = None) -> JointTrajectory:
    """A JointTrajectory goal: header.stamp ``stamp_ns`` (0: start now), one point per entry of
    ``times_from_start_ns`` with its positions and, optionally, velocities and accelerations."""
    message = JointTrajectory()
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(int(stamp_ns), NANOSECONDS)
    message.joint_names = list(joint_names)
    for j, offset in enumerate(times_from_start_ns):
        sec, nanosec = divmod(int(offset), NANOSECONDS)
        point = JointTrajectoryPoint(positions=np.asarray(positions[j], dtype=float).tolist(),
                                     time_from_start=Duration(sec=sec, nanosec=nanosec))
        if velocities is not None:
            point.velocities = np.asarray(velocities[j], dtype=float).tolist()
        if accelerations is not None:
            point.accelerations = np.asarray(accelerations[j], dtype=float).tolist()
        message.points.append(point)
    return message


def write_tracking(header, reference, actual, error, state: JointSample, desired) -> None:
    """Fill a tracking report (JTC's controller state, FollowJointTrajectory's feedback): the
    header's stamp is the state's, ``reference`` gets (q_d, dq_d, ddq_d), ``actual`` the state's
    q, dq and ``error`` q_d - q, dq_d - dq (JointTrajectoryPoint fields)."""
    header.stamp.sec, header.stamp.nanosec = divmod(int(state.stamp_ns), NANOSECONDS)
    reference.positions, reference.velocities, reference.accelerations = (x.tolist() for x in desired)
    actual.positions, actual.velocities = state.position.tolist(), state.velocity.tolist()
    error.positions = (desired[0] - state.position).tolist()
    error.velocities = (desired[1] - state.velocity).tolist()

