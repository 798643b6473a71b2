"""observer_controller_node: observer_node and controller_node as two nodes of one process, on one executor.

The two are the same nodes as in their own processes (names, parameters, topics, modes): the
estimate still travels on /disturbance_estimate, delivered within the process by the
middleware, so an estimate published by another node reaches the controller as from another process. One
process instead of two saves the second process's middleware threads and wake-ups per state
(docs/topics.md, "One process for the observer and the controller").
"""

from __future__ import annotations

import sys

from .arguments import NodeOptions
from .controller_node import ControllerNode
from .observer_node import ObserverNode
from .process import run_node

NAME = "observer_controller_node"


def build(options: NodeOptions) -> tuple[ObserverNode, ControllerNode]:
    return ObserverNode(options), ControllerNode(options)


def main(args: list[str] | None = None) -> int:
    return run_node(build, NAME, args)


if __name__ == "__main__":
    sys.exit(main())
