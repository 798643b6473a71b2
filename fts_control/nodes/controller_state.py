"""controller_node's ``~/controller_state`` (control_msgs/msg/JointTrajectoryControllerState), as
joint_trajectory_controller publishes it, so that rqt_joint_trajectory_controller, PlotJuggler
or Foxglove show the controller without knowing fts_control.

At ``state_publish_rate`` (off the per-state path) the newest joint state: ``reference`` the
desired sample at its stamp (positions, velocities, accelerations), ``feedback`` the state
(positions, velocities), ``error`` reference - feedback, ``output`` the newest command as
``effort``; ``header.stamp`` the state's stamp.
"""

from __future__ import annotations

from control_msgs.msg import JointTrajectoryControllerState

from .ros_interfaces import write_tracking

TOPIC = "~/controller_state"


class ControllerStatePublisher:
    """The state topic of a realtime ControllerNode (its ``follower``, ``newest_state``,
    ``last_command``, ``config``)."""

    def __init__(self, node):
        self.node = node
        self.joint_names = list(node.config.joint_names)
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
        message = JointTrajectoryControllerState()
        message.joint_names = self.joint_names
        write_tracking(message.header, message.reference, message.feedback, message.error, state, reference)
        message.output.effort = self.node.last_command.tolist()
        message.speed_scaling_factor = 1.0
        self.publisher.publish(message)
