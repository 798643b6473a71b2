"""observer_node: the AFSMDO (eq 19-23) fed by /joint_states, publishing the disturbance estimate."""

from __future__ import annotations

import sys

from ..core.components import DisturbanceObserver
from ..messages import DISTURBANCE_ESTIMATE, JointSample
from .common import GraphNode, NodeOptions, StepOrder, StepTracker, run_node

NAME = "observer_node"


class ObserverNode(GraphNode):
    """Updates the observer once per new step; a duplicate state gets the stored estimate again."""

    def __init__(self, options: NodeOptions):
        super().__init__(NAME, options)
        self.observer = DisturbanceObserver(self.config)
        self._warm_up()
        self.publisher = self.create_graph_publisher(DISTURBANCE_ESTIMATE)
        self.tracker = StepTracker()
        self.last_rows: tuple | None = None
        self.subscribe_joint_states(self.on_state)

    def _warm_up(self) -> None:
        """Load the compiled kernels now rather than at the first step."""
        observer, q, dq = DisturbanceObserver(self.config), self.config.initial_position, self.config.initial_velocity
        for _ in range(2):
            observer.update(q, dq, 0.0 * q)

    def on_state(self, state: JointSample) -> None:
        order = self.tracker.classify(state.step)
        if order is StepOrder.LATE:
            self.count(order.value)
            return
        if order is StepOrder.DUPLICATE:
            self.count(order.value)
        else:
            if order is StepOrder.GAP:
                self.count(order.value)
            estimate = self.observer.update(state.position, state.velocity, state.effort)
            # no copies: each update replaces the three arrays with new ones, never writes into them
            self.last_rows = (estimate, self.observer.epsilon3, self.observer.sliding_variable)
            self.step = state.step
        self.publish_stamped(self.publisher, DISTURBANCE_ESTIMATE, self.step, self.last_rows)
        self.output_rate.tick()


def main(args: list[str] | None = None) -> int:
    return run_node(ObserverNode, NAME, args)


if __name__ == "__main__":
    sys.exit(main())
