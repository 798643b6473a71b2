"""trajectory_node: publishes q_d, dq_d, ddq_d of the configured scenario for each state step."""

from __future__ import annotations

import sys

from ..core.components import TrajectoryGenerator
from ..messages import DESIRED_TRAJECTORY, JointSample
from .common import GraphNode, NodeOptions, run_node

NAME = "trajectory_node"


class TrajectoryNode(GraphNode):
    """Answers every /joint_states sample of step k with the desired trajectory at t_k."""

    def __init__(self, options: NodeOptions):
        super().__init__(NAME, options)
        self.generator = TrajectoryGenerator(self.config)
        self.publisher = self.create_graph_publisher(DESIRED_TRAJECTORY)
        self.subscribe_joint_states(self.on_state)

    def on_state(self, state: JointSample) -> None:
        # A pure function of k: a duplicated or late state gets the same, correctly stamped answer.
        self.publish_stamped(self.publisher, DESIRED_TRAJECTORY, state.step, self.generator.sample(state.step))
        self.step = max(self.step, state.step)
        self.output_rate.tick()


def main(args: list[str] | None = None) -> int:
    return run_node(TrajectoryNode, NAME, args)


if __name__ == "__main__":
    sys.exit(main())
