"""Cost of the graph's message codecs against the message-object path they replaced, per
message (median of 5 repeats): publishing took building a JointState object and rclpy's
conversion + serialization; taking, rclpy's deserialization + conversion to an object and
then numpy arrays by joint name.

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


def per_call_us(function) -> float:
    return statistics.median(timeit.repeat(function, number=NUMBER, repeat=5)) / NUMBER * 1e6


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


if __name__ == "__main__":
    main()
