"""The cost of each node's critical-path callback, in-process, warm and with cold caches.

Builds the plant, observer and controller nodes in this process (their publishers made no-ops),
feeds each the serialized messages of 2000 lockstep steps through its own subscription
callback, and prints the median time per callback. With cold caches (the default) an 8 MB
array is summed before every call, as the graph's node processes find their caches holding
another process at every wake-up; ``--warm`` leaves them warm. Timing only, no pass/fail.

    .venv/bin/python bench/bench_callbacks.py [--warm]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import rclpy

from fts_control.wire import codecs, topics
from fts_control.nodes import ros_interfaces
from fts_control.nodes.arguments import NodeOptions
from fts_control.nodes.controller_node import ControllerNode
from fts_control.nodes.observer_node import ObserverNode
from fts_control.nodes.plant_node import PlantNode

STEPS = 2000
SKIPPED = 200  # the first calls, while the run settles


def callback(node, topic: topics.Topic):
    return next(subscription.callback for subscription in node.subscriptions if subscription.topic_name == topic.name)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--warm", action="store_true", help="leave the caches warm between calls")
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    rclpy.init(domain_id=int(os.environ.get("ROS_DOMAIN_ID", "99")))
    options = NodeOptions(mode="lockstep")
    plant, observer, controller = PlantNode(options), ObserverNode(options), ControllerNode(options)
    for node in (plant, observer, controller):
        for publisher in node.publishers:
            publisher.publish = lambda message: None
    names, period = plant.config.joint_names, plant.period
    zeros = np.zeros(len(names))
    block = plant.config.values["trajectory.block_steps"]
    states = codecs.JointStateCodec(names, period)
    estimates = codecs.StampedArrayCodec(topics.DISTURBANCE_ESTIMATE, names, period)
    commands = codecs.StampedArrayCodec(topics.COMMAND_STAMPED, names, period)

    def goal(first: int):
        """The trajectory node's lockstep goal from step ``first``: block + 1 points at rest."""
        start = codecs.step_time_ns(first, period)
        points = range(first, first + block + 1)
        return ros_interfaces.joint_trajectory_message(names, start, [codecs.step_time_ns(j, period) - start for j in points],
                                          [zeros] * len(points), [zeros] * len(points), [zeros] * len(points))
    calls = {"plant, on the command": callback(plant, topics.COMMAND_STAMPED),
             "observer, on the state": callback(observer, topics.JOINT_STATES),
             "controller, on the state": callback(controller, topics.JOINT_STATES),
             "controller, on the estimate": callback(controller, topics.DISTURBANCE_ESTIMATE)}
    times: dict[str, list[float]] = {name: [] for name in calls}
    thrash = np.ones(1_000_000)

    def timed(name: str, raw: bytes) -> None:
        if not args.warm:
            thrash.sum()
        started = time.perf_counter()
        calls[name](raw)
        times[name].append(time.perf_counter() - started)

    for k in range(STEPS):
        if k % block == 0:
            controller.on_goal(goal(k))
        state = states.encode(k, zeros + 0.1, zeros, zeros)
        timed("observer, on the state", state)
        timed("controller, on the state", state)
        timed("controller, on the estimate", estimates.encode(k, (zeros, zeros, zeros)))
        timed("plant, on the command", commands.encode(k, (zeros, zeros)))
    assert plant.plant.step_index == STEPS and controller.step == STEPS - 1  # every step was computed
    print(f"median per callback, {'warm' if args.warm else 'cold'} caches, {STEPS - SKIPPED} steps:")
    for name, values in times.items():
        print(f"  {name:28s} {np.median(values[SKIPPED:]) * 1e6:6.1f} us")
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
