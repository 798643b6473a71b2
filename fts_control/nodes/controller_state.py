"""controller_node's ``~/controller_state`` (control_msgs/msg/JointTrajectoryControllerState), as
joint_trajectory_controller publishes it, so that rqt_joint_trajectory_controller, PlotJuggler
or Foxglove show the controller without knowing fts_control.

At ``state_publish_rate`` (off the per-state path) the newest joint state: ``reference`` the
desired sample at its stamp (positions, velocities, accelerations), ``feedback`` the state
(positions, velocities), ``error`` reference - feedback, ``output`` the newest command as
``effort``; ``header.stamp`` the state's stamp. The message is published serialized, its values
written into the bytes rclpy's serializer gave for the same message once
(:class:`ControllerStateTemplate`): building the message object and serializing it cost about
twenty times as much, at every publish.
"""

from __future__ import annotations

import struct
from typing import Sequence

import numpy as np
from control_msgs.msg import JointTrajectoryControllerState
from rclpy.serialization import serialize_message

from ..logic.realtime import NANOSECONDS
from ..wire.codecs import JointSample
from .ros_interfaces import write_tracking

TOPIC = "~/controller_state"
_STAMP = struct.Struct("<iI")  # header.stamp (sec, nanosec), the first field after the CDR header
_STAMP_AT = 4  # the 4-byte encapsulation header comes first
#: The message's double arrays the template writes, in the order of ControllerStateTemplate.encode's values.
FIELDS = ("reference.positions", "reference.velocities", "reference.accelerations", "feedback.positions",
          "feedback.velocities", "error.positions", "error.velocities", "output.effort")


def controller_state_message(joint_names: Sequence[str], state: JointSample, reference, command: np.ndarray
                             ) -> JointTrajectoryControllerState:
    """The message of ``state``, the desired sample ``reference`` (q_d, dq_d, ddq_d) at its stamp
    and the newest ``command``."""
    message = JointTrajectoryControllerState()
    message.joint_names = list(joint_names)
    write_tracking(message.header, message.reference, message.feedback, message.error, state, reference)
    message.output.effort = command.tolist()
    message.speed_scaling_factor = 1.0
    return message


class ControllerStateTemplate:
    """The serialized :func:`controller_state_message` of ``joint_names``, its stamp and values
    written in place: the bytes rclpy's serializer gives for the same message."""

    def __init__(self, joint_names: Sequence[str]):
        n = len(joint_names)
        # distinct values, each found once in the serialized message, mark where each array lies
        marks = 1.0 + np.arange(len(FIELDS) * n).reshape(len(FIELDS), n) / 1024.0 + 1e-9 * np.pi
        state = JointSample(0, 0.0, marks[3], marks[4], np.zeros(n))
        message = controller_state_message(joint_names, state, (marks[0], marks[1], marks[2]), marks[7])
        message.error.positions, message.error.velocities = marks[5].tolist(), marks[6].tolist()
        self._buffer = bytearray(serialize_message(message))
        self._arrays = []
        for row in marks:
            first = self._buffer.find(struct.pack("<d", row[0]))
            if first < 0 or self._buffer.count(row.astype("<f8").tobytes()) != 1:
                raise RuntimeError("JointTrajectoryControllerState's serialized form does not hold each array once")
            self._arrays.append(np.frombuffer(self._buffer, "<f8", n, first))
        self._reference, self._feedback = self._arrays[:3], self._arrays[3:5]

    def encode(self, state: JointSample, reference, command: np.ndarray) -> bytes:
        """The message's bytes for ``state``, ``reference`` (q_d, dq_d, ddq_d) and ``command``."""
        _STAMP.pack_into(self._buffer, _STAMP_AT, *divmod(int(state.stamp_ns), NANOSECONDS))
        arrays = self._arrays
        arrays[0][:], arrays[1][:], arrays[2][:] = reference
        arrays[3][:], arrays[4][:] = state.position, state.velocity
        np.subtract(reference[0], state.position, out=arrays[5])
        np.subtract(reference[1], state.velocity, out=arrays[6])
        arrays[7][:] = command
        return bytes(self._buffer)


class ControllerStatePublisher:
    """The state topic of a realtime ControllerNode (its ``follower``, ``newest_state``,
    ``last_command``, ``config``)."""

    def __init__(self, node):
        self.node = node
        self.template = ControllerStateTemplate(node.config.joint_names)
        self.publisher = node.create_publisher(JointTrajectoryControllerState, TOPIC, 10)
        self.timer = node.create_timer(1.0 / node.config.values["state_publish_rate"], self.publish)

    def publish(self) -> None:
        state = self.node.newest_state
        if state is None or self.node.early_goals is not None:
            return  # no state yet, nothing desired yet
        try:
            reference = self.node.follower.sample(state.stamp_ns)
        except ValueError:  # a state older than everything the follower keeps: the next one
            return
        self.publisher.publish(self.template.encode(state, reference, self.node.last_command))
