"""controller_node's ``~/follow_joint_trajectory`` (control_msgs/action/FollowJointTrajectory), as
joint_trajectory_controller serves it: the ROS wiring only; what is decided is in
fts_control/logic/trajectory_action.py.

The goal's trajectory goes into the controller's follower like a goal on ``~/joint_trajectory``.
At ``action_monitor_rate`` (off the per-state path) the newest state is judged against the
desired sample at its stamp, the feedback published, and a cancel request handled; a goal that
ends aborted or canceled leaves the arm holding the position it has.
"""

from __future__ import annotations

import numpy as np
from control_msgs.action import FollowJointTrajectory
from rclpy.action import ActionServer, CancelResponse
from rclpy.task import Future

from ..wire.codecs import NANOSECONDS
from .ros_interfaces import write_tracking
from ..logic.trajectory_action import (
    Constraints,
    ErrorCode,
    GoalExecution,
    GoalRefused,
    GoalRequest,
    GoalState,
    Verdict,
)

ACTION = "~/follow_joint_trajectory"


class FollowJointTrajectoryServer:
    """The action server of a realtime ControllerNode (its ``follower``, ``newest_state``,
    ``now_ns()``, ``config``, ``live``)."""

    def __init__(self, node):
        self.node = node
        values = node.config.values
        self.joint_names = list(node.config.joint_names)
        self.constraints = Constraints(np.array(values["constraints.trajectory"]), np.array(values["constraints.goal"]),
                                       values["constraints.stopped_velocity_tolerance"],
                                       round(values["constraints.goal_time"] * NANOSECONDS))
        arm = node.config.arm
        self.position_limits = None if arm is None else arm.position_limits
        self.active: tuple[object, GoalExecution] | None = None
        self.verdicts: dict[bytes, Future] = {}  # per goal id, what its execute callback awaits
        # every goal is accepted (rclpy's default goal callback) and judged in on_accepted, so a
        # refused one still gets a result with its code
        self.server = ActionServer(node, FollowJointTrajectory, ACTION, execute_callback=self.execute,
                                   handle_accepted_callback=self.on_accepted,
                                   cancel_callback=lambda goal_handle: CancelResponse.ACCEPT)
        self.timer = node.create_timer(1.0 / values["action_monitor_rate"], self.monitor)

    def on_accepted(self, goal_handle) -> None:
        """Validate the goal; a valid one preempts the running goal and goes into the follower,
        an invalid one ends at once with its code and the running goal is kept."""
        node = self.node
        verdict = self.verdicts[bytes(goal_handle.goal_id.uuid)] = Future()
        try:
            if node.early_goals is not None:
                raise GoalRefused(ErrorCode.INVALID_GOAL,
                                  "no joint state yet: the controller does not know where the arm is")
            request = GoalRequest.from_message(
                goal_handle.request, self.joint_names, node.now_ns(), self.constraints,
                position_limits=self.position_limits,
                allow_nonzero_velocity_at_end=node.live["allow_nonzero_velocity_at_trajectory_end"])
        except GoalRefused as refused:
            node.count("rejected_goals")
            node.get_logger().error(f"refused goal on {ACTION}: {refused}; the current goal stays")
            verdict.set_result(Verdict(GoalState.ABORTED, refused.error_code, str(refused)))
            goal_handle.execute()
            return
        self.preempt("a new goal on the follow_joint_trajectory action replaced it")
        node.count("goals")
        node.follower.accept(request.trajectory)
        self.active = (goal_handle, GoalExecution(request))
        goal_handle.execute()

    async def execute(self, goal_handle):
        """Wait for the goal's verdict and end the goal with it."""
        goal_id = bytes(goal_handle.goal_id.uuid)
        verdict = await self.verdicts[goal_id]
        del self.verdicts[goal_id]
        if verdict.state is GoalState.SUCCEEDED:
            goal_handle.succeed()
        elif verdict.state is GoalState.CANCELED:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        return FollowJointTrajectory.Result(error_code=int(verdict.error_code), error_string=verdict.error_string)

    def preempt(self, reason: str) -> None:
        """End the running goal, if any, because ``reason`` replaced it in the follower."""
        if self.active is not None:
            self.finish(self.active[1].preempt(reason), hold=False)

    def finish(self, verdict: Verdict, hold: bool) -> None:
        """Deliver the running goal's verdict; ``hold``: hold the newest state's position."""
        goal_handle, _ = self.active
        self.active = None
        if hold:
            state = self.node.newest_state
            self.node.follower.hold(state.position, state.stamp_ns)  # the follower's time: the states' stamps
        self.node.get_logger().info(f"goal on {ACTION} {verdict.state.value}: error_code {int(verdict.error_code)} "
                                    f"{verdict.error_string}")
        self.verdicts[bytes(goal_handle.goal_id.uuid)].set_result(verdict)

    def monitor(self) -> None:
        """At the monitor rate: cancel, tolerances and feedback of the running goal."""
        if self.active is None:
            return
        goal_handle, execution = self.active
        if goal_handle.is_cancel_requested:
            self.finish(execution.cancel(), hold=True)
            return
        state = self.node.newest_state
        try:
            desired = self.node.follower.sample(state.stamp_ns)
        except ValueError:  # a state older than everything the follower keeps: judge the next one
            return
        verdict = execution.check(state.stamp_ns, desired[0], desired[1], state.position, state.velocity)
        self.publish_feedback(goal_handle, state, desired)
        if verdict is not None:
            self.finish(verdict, hold=verdict.state is GoalState.ABORTED)

    def publish_feedback(self, goal_handle, state, desired) -> None:
        feedback = FollowJointTrajectory.Feedback()
        feedback.joint_names = self.joint_names
        write_tracking(feedback.header, feedback.desired, feedback.actual, feedback.error, state, desired)
        goal_handle.publish_feedback(feedback)
