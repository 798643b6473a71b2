"""trajectory_node: publishes q_d, dq_d, ddq_d of the configured scenario, one block ahead of /clock."""

from __future__ import annotations

import sys

from ..core.components import TrajectoryGenerator
from ..messages import CLOCK, DESIRED_TRAJECTORY, NANOSECONDS, StampedArrayCodec, step_from_stamp_ns
from .common import GraphNode, NodeOptions, run_node

NAME = "trajectory_node"
BLOCKS_AHEAD = 2  # blocks published beyond the newest /clock step: the controller never waits


class TrajectoryNode(GraphNode):
    """On /clock at step k, publishes every block of ``trajectory.block_steps`` steps not yet sent
    that starts before k + BLOCKS_AHEAD blocks, so step k + B is out B steps before it is needed."""

    def __init__(self, options: NodeOptions):
        super().__init__(NAME, options)
        self.generator = TrajectoryGenerator(self.config)
        self.generator.sample(0)  # load the compiled kernel now: ~190 ms at the first /clock otherwise
        self.block_steps = self.config.values["trajectory.block_steps"]
        self.block_codec = StampedArrayCodec(DESIRED_TRAJECTORY, self.config.joint_names, self.period, self.block_steps)
        self.publisher = self.create_graph_publisher(DESIRED_TRAJECTORY)
        self.next_step = 0  # first step not yet published
        self.create_subscription(CLOCK.type, CLOCK.name, self.on_clock, CLOCK.qos)

    def on_clock(self, message) -> None:
        # A pure function of k: a repeated or late clock publishes nothing new.
        clock_ns = message.clock.sec * NANOSECONDS + message.clock.nanosec
        self.step = max(self.step, step_from_stamp_ns(clock_ns, self.period))
        horizon = self.step + BLOCKS_AHEAD * self.block_steps
        while self.next_step < horizon:
            first = self.next_step
            block = [self.generator.sample(k) for k in range(first, first + self.block_steps)]
            self.publisher.publish(self.block_codec.encode_block(first, block))
            self.next_step += self.block_steps
            self.output_rate.tick(count=self.block_steps)


def main(args: list[str] | None = None) -> int:
    return run_node(TrajectoryNode, NAME, args)


if __name__ == "__main__":
    sys.exit(main())
