"""trajectory_node: the configured scenario as JointTrajectory goals for the controller.

lockstep: answers the plant's /clock with blocks of trajectory.block_steps + 1 exact samples,
one per step (each block starts where the previous one ends, so the controller samples every
step exactly and lockstep equals ``simulate``). realtime: the scenario starts at the stamp of the
first /joint_states; overlapping goals with a point every trajectory.block_steps periods keep it
published trajectory.lookahead seconds ahead of the node's clock, so that late or lost goals
change nothing (goal_stream.py; the controller's quintic spline between the points is exact to
rounding for the scenarios' smooth functions).
"""

from __future__ import annotations

import sys

from ..core.components import TrajectoryGenerator
from ..logic.goal_stream import GoalStream
from ..wire.codecs import NANOSECONDS, step_from_stamp_ns, step_time_ns
from ..wire.topics import CLOCK, GOAL_TOPIC, JOINT_STATES, JOINT_TRAJECTORY
from .arguments import NodeOptions
from .graph_node import GraphNode
from .process import run_node
from .ros_interfaces import joint_trajectory_message, message_type, qos_profile

NAME = "trajectory_node"
BLOCKS_AHEAD = 2  # lockstep: blocks published beyond the newest /clock step, so the controller never waits
RETRY_PERIOD = 0.01  # s between two attempts to publish what is due while the controller is not matched
CONTROLLER_NAME = GOAL_TOPIC.split("/")[0]  # the node whose ~/joint_trajectory takes the goals


class TrajectoryNode(GraphNode):
    """Publishes the scenario ahead of the controller's need, in either mode."""

    def __init__(self, options: NodeOptions):
        super().__init__(NAME, options)
        self.generator = TrajectoryGenerator(self.config)
        self.generator.sample(0)  # load the compiled kernel now rather than at the first goal
        self.block_steps = self.config.values["trajectory.block_steps"]
        self.publisher = self.create_publisher(message_type(JOINT_TRAJECTORY), GOAL_TOPIC, qos_profile(JOINT_TRAJECTORY.qos))
        self.next_step = 0  # first step not yet published
        self.due_step = 0  # publish up to (not including) this step
        self.origin_ns: int | None = None  # realtime: the scenario's t = 0 on the node's clock
        self.stream: GoalStream | None = None  # realtime: from the first state on
        self.controller_seen = False  # lockstep: see controller_matched
        if options.mode == "lockstep":
            self.create_subscription(message_type(CLOCK), CLOCK.local, self.on_clock, qos_profile(CLOCK.qos))
        else:
            self.state_subscription = self.create_subscription(message_type(JOINT_STATES), JOINT_STATES.local,
                                                               self.on_first_state, qos_profile(JOINT_STATES.qos))
        self.create_timer(RETRY_PERIOD, self.publish_due)
        self.get_logger().info(
            f"{options.mode} mode, scenario {self.config.scenario}, joints {list(self.config.joint_names)}, "
            f"goals on {self.resolve_topic_name(GOAL_TOPIC)}")

    def on_clock(self, message) -> None:
        # A pure function of k: a repeated or late clock publishes nothing new.
        clock_ns = message.clock.sec * NANOSECONDS + message.clock.nanosec
        self.step = max(self.step, step_from_stamp_ns(clock_ns, self.period))
        self.due_step = self.step + BLOCKS_AHEAD * self.block_steps
        self.publish_due()

    def on_first_state(self, message) -> None:
        self.origin_ns = message.header.stamp.sec * NANOSECONDS + message.header.stamp.nanosec
        self.stream = GoalStream(self.origin_ns, step_time_ns(self.block_steps, self.period),
                                 int(self.config.values["trajectory.lookahead"] * NANOSECONDS))
        self.destroy_subscription(self.state_subscription)
        self.get_logger().info(f"scenario {self.config.scenario} starts at the first state's stamp")
        self.publish_due()

    def controller_matched(self) -> bool:
        """A goal sent now reaches the controller. In realtime: the publisher has a subscription
        (whoever takes the goals: they are refreshed anyway). In lockstep, where a lost block
        stalls the graph, the package's controller_node must be among the goal subscriptions the
        graph shows, and the publisher must have matched every one of them (a recorder's may be
        matched before the controller's)."""
        matched = self.publisher.get_subscription_count()
        if self.options.mode != "lockstep" or self.controller_seen:
            return matched >= 1
        subscriptions = self.get_subscriptions_info_by_topic(self.publisher.topic_name)
        self.controller_seen = (any(info.node_name == CONTROLLER_NAME for info in subscriptions)
                                and matched >= len(subscriptions))
        return self.controller_seen

    def publish_due(self) -> None:
        if not self.controller_matched():
            return  # a goal sent before the controller's subscription is matched would be lost
        if self.origin_ns is None:
            self.publish_steps()
        else:
            self.publish_ahead()

    def publish_steps(self) -> None:
        """lockstep: blocks of exact samples at every step up to ``due_step``."""
        while self.next_step < self.due_step:
            first = self.next_step
            steps = range(first, first + self.block_steps + 1)
            self.publish_goal(step_time_ns(first, self.period), [step_time_ns(k, self.period) for k in steps],
                              [self.generator.sample(k) for k in steps])
            self.next_step += self.block_steps

    def publish_ahead(self) -> None:
        """realtime: the goal the stream says is due (goal_stream.py), if any."""
        points = self.stream.due(self.get_clock().now().nanoseconds)
        if points is None:
            return
        times_ns = [self.stream.time_ns(j) for j in points]
        self.publish_goal(times_ns[0], times_ns, [self.generator.sample_at((t - self.stream.origin_ns) / NANOSECONDS)
                                                  for t in times_ns])

    def publish_goal(self, start_ns: int, times_ns: list[int], samples: list) -> None:
        positions, velocities, accelerations = zip(*samples)
        self.publisher.publish(joint_trajectory_message(
            self.config.joint_names, start_ns, [t - start_ns for t in times_ns], positions, velocities, accelerations))
        self.output_rate.tick(count=len(times_ns))


def main(args: list[str] | None = None) -> int:
    return run_node(TrajectoryNode, NAME, args)


if __name__ == "__main__":
    sys.exit(main())
