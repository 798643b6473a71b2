"""Cost of the graph's message codecs against the message-object path they replaced, per
message (median of 5 repeats): publishing took building a JointState object and rclpy's
conversion + serialization; taking, rclpy's deserialization + conversion to an object and
then numpy arrays by joint name. And the controller's goal: a JointTrajectory of 201 quintic
points (trajectory_node's, every 0.5 s) to a JointTrajectoryGoal, read from its bytes against
rclpy's deserialization to a message object.

    .venv/bin/python bench/bench_codecs.py
"""

from __future__ import annotations

import statistics
import timeit

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from fts_control.wire.codecs import JointStateCodec, StampedArrayCodec
from fts_control.wire.topics import DESIRED_TRAJECTORY

JOINTS = ("joint1", "joint2")
NUMBER = 20000


def per_call_us(function, number: int = NUMBER) -> float:
    return statistics.median(timeit.repeat(function, number=number, repeat=5)) / number * 1e6


def goal_rows() -> dict:
    """The controller's goal paths: from the bytes (wire.cdr) and through rclpy's message object."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    from fts_control.logic.joint_trajectory import JointTrajectoryGoal
    from fts_control.wire.cdr import read_joint_trajectory

    message = JointTrajectory(joint_names=list(JOINTS), points=[
        JointTrajectoryPoint(positions=[1.0 + 1e-3 * i, 2.0], velocities=[0.1, 0.0], accelerations=[0.0, 0.0],
                             time_from_start=Duration(sec=0, nanosec=10_000_000 * i)) for i in range(201)])
    raw = serialize_message(message)
    now_ns = 1_797_580_000_000_000_000
    return {
        "goal of 201 points from its bytes (wire.cdr)": lambda: JointTrajectoryGoal.from_arrays(
            read_joint_trajectory(raw), JOINTS, now_ns, allow_nonzero_velocity_at_end=True),
        "goal of 201 points via rclpy's message object": lambda: JointTrajectoryGoal.from_message(
            deserialize_message(raw, JointTrajectory), JOINTS, now_ns, allow_nonzero_velocity_at_end=True),
    }


def main() -> None:
    q = np.array([0.1, 0.2])
    states = JointStateCodec(JOINTS, 0.001)
    raw = states.encode(5, q, q, q)
    trajectory = StampedArrayCodec(DESIRED_TRAJECTORY, JOINTS, 0.001)
    raw_trajectory = trajectory.encode(5, (q, q, q))
    def object_out():
        message = JointState(name=list(JOINTS), position=q.tolist(), velocity=q.tolist(), effort=q.tolist())
        message.header.stamp.sec, message.header.stamp.nanosec = 0, 5_000_000
        return serialize_message(message)

    def object_in():
        message = deserialize_message(raw, JointState)
        index = [list(message.name).index(name) for name in JOINTS]
        return [np.asarray(values)[index] for values in (message.position, message.velocity, message.effort)]

    rows = {
        "JointState encode (codec)": lambda: states.encode(5, q, q, q),
        "JointState decode (codec)": lambda: states.decode(raw),
        "JointState out (message object + rclpy serialize)": object_out,
        "JointState in (rclpy deserialize + arrays by name)": object_in,
        "trajectory encode (codec)": lambda: trajectory.encode(5, (q, q, q)),
        "trajectory decode (codec)": lambda: trajectory.decode(raw_trajectory),
    }
    for label, function in rows.items():
        print(f"{label:48s} {per_call_us(function):6.2f} µs")
    for label, function in goal_rows().items():
        print(f"{label:48s} {per_call_us(function, 50):6.0f} µs")


if __name__ == "__main__":
    main()
