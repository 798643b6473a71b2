"""The cost of control for n = 2 (eq 53, compiled terms), 6 (UR5) and 7 (Panda) (URDF terms by Pinocchio).

For each arm, warm caches:

* the observer's and the controller's lockstep callbacks in their nodes (built in this process,
  publishers made no-ops, fed serialized messages through their subscriptions, as
  bench/bench_callbacks.py does): median per state of observer-on-state + controller-on-state +
  controller-on-estimate, the work one state costs the two nodes;
* the components alone: median of DisturbanceObserver.update + SaturatedController.step;
* ``simulate`` of 10 s (the compiled loop for n = 2, the stepwise loop of the components for the
  URDF arms): the first run in this process (kernels loaded from numba's cache) and the median
  of the next ones.

Timing only, no pass/fail. Targets: <= 100 us per state for both nodes at n = 7; simulate of
10 s of the Panda in <= 2 s.

    .venv/bin/python bench/bench_urdf_control.py [--repeats 3] [--steps 2000]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from fts_control.bringup.node_commands import write_parameter_file
from fts_control.config_files import config_directory, scenario_file
from fts_control.core.components import DisturbanceObserver, SaturatedController, TrajectoryGenerator
from fts_control.core.parameters import SystemConfig, build, load_parameter_file
from fts_control.simulation.loop import simulate

ARMS = {2: scenario_file(1), 6: config_directory() / "ur5.yaml", 7: config_directory() / "panda.yaml"}
SKIPPED = 200  # the first calls, while the run settles
SIMULATED = 10.0  # s


def node_callbacks(config: SystemConfig, steps: int) -> float:
    """Median [s] per state of the observer's and the controller's lockstep callbacks."""
    import rclpy

    from fts_control.wire import codecs, topics
    from fts_control.nodes import ros_interfaces
    from fts_control.nodes.arguments import NodeOptions
    from fts_control.nodes.controller_node import ControllerNode
    from fts_control.nodes.observer_node import ObserverNode

    with tempfile.TemporaryDirectory() as directory:
        params = write_parameter_file(config, Path(directory) / "parameters.yaml")
        rclpy.init(args=["--ros-args", "--params-file", str(params)],
                   domain_id=int(os.environ.get("ROS_DOMAIN_ID", "99")))
    try:
        options = NodeOptions(mode="lockstep")
        observer, controller = ObserverNode(options), ControllerNode(options)
        for node in (observer, controller):
            for publisher in node.publishers:
                publisher.publish = lambda message: None

        def callback(node, topic):
            return next(s.callback for s in node.subscriptions if s.topic_name == topic.name)

        names, period = config.joint_names, config.control_period
        block = config.values["trajectory.block_steps"]
        states = codecs.JointStateCodec(names, period)
        estimates = codecs.StampedArrayCodec(topics.DISTURBANCE_ESTIMATE, names, period)
        goal = TrajectoryGenerator(config)
        on_state_observer = callback(observer, topics.JOINT_STATES)
        on_state_controller = callback(controller, topics.JOINT_STATES)
        on_estimate = callback(controller, topics.DISTURBANCE_ESTIMATE)
        q0 = config.initial_position
        zeros = np.zeros(len(names))
        times = []
        for k in range(steps):
            if k % block == 0:  # the goal as trajectory_node sends it in lockstep
                points = range(k, k + block + 1)
                positions, velocities, accelerations = zip(*(goal.sample(j) for j in points))
                controller.on_goal(ros_interfaces.joint_trajectory_message(
                    names, codecs.step_time_ns(k, period), [codecs.step_time_ns(j - k, period) for j in points],
                    positions, velocities, accelerations))
            state = states.encode(k, q0 + 1e-4 * k, zeros + 1e-3, zeros)
            estimate = estimates.encode(k, (zeros, zeros, zeros))
            started = time.perf_counter()
            on_state_observer(state)
            on_state_controller(state)
            on_estimate(estimate)
            times.append(time.perf_counter() - started)
        assert controller.step == steps - 1, controller.step  # every step was computed
        observer.destroy_node()
        controller.destroy_node()
        return float(np.median(times[SKIPPED:]))
    finally:
        rclpy.try_shutdown()


def components(config: SystemConfig, steps: int) -> float:
    """Median [s] of DisturbanceObserver.update + SaturatedController.step."""
    observer, controller = DisturbanceObserver(config), SaturatedController(config)
    n = len(config.joint_names)
    q, dq, zeros = config.initial_position.copy(), np.full(n, 1e-3), np.zeros(n)
    torque = zeros
    times = []
    for k in range(steps):
        q = q + 1e-4
        started = time.perf_counter()
        estimate = observer.update(q, dq, torque)
        torque = controller.step(q, dq, config.initial_position, zeros, zeros, estimate).saturated
        times.append(time.perf_counter() - started)
    return float(np.median(times[SKIPPED:]))


def simulation(config: SystemConfig, repeats: int) -> tuple[float, float, float]:
    """(first, median of the next ``repeats``) wall time [s] of ``simulate``, and the median CPU
    time [s] of the next ``repeats`` (what a busy host's other processes do not inflate)."""
    walls, cpus = [], []
    for _ in range(repeats + 1):
        started, cpu = time.perf_counter(), time.process_time()
        trace = simulate(config)
        walls.append(time.perf_counter() - started)
        cpus.append(time.process_time() - cpu)
        assert not trace.diverged
    return walls[0], float(np.median(walls[1:])), float(np.median(cpus[1:]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3, help="simulate runs after the first (default 3)")
    parser.add_argument("--steps", type=int, default=2000, help="states fed to the callbacks (default 2000)")
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    print(f"warm caches; medians over {args.steps - SKIPPED} states, simulate of {SIMULATED:g} s "
          f"(first run, then the median of {args.repeats})")
    print(f"{'n':>2}  {'arm':8s} {'nodes obs+ctl [us]':>19} {'components [us]':>16} {'simulate first [s]':>19} "
          f"{'simulate [s]':>13} {'simulate CPU [s]':>17}")
    for n, path in ARMS.items():
        config = build(load_parameter_file(path) | {"duration": SIMULATED})
        assert len(config.joint_names) == n
        nodes = node_callbacks(config, args.steps)
        alone = components(config, args.steps)
        first, warm, cpu = simulation(config, args.repeats)
        name = "eq 53" if config.arm is None else config.arm.model.name
        print(f"{n:>2}  {name:8s} {nodes * 1e6:19.1f} {alone * 1e6:16.1f} {first:19.2f} {warm:13.2f} {cpu:17.2f}")


if __name__ == "__main__":
    main()
