"""The floor of a Python node here: an empty rclpy node that takes one message and publishes one, at 1 kHz.

Starts processes on a fresh domain (localhost discovery): a driver that publishes a 2-joint
``sensor_msgs/JointState`` at ``--rate`` Hz from a timer (and ``--inputs`` - 1 more
``std_msgs/Float64MultiArray`` per tick on topics of their own, as the estimate a controller
also takes), an echo node that takes each (raw, serialized) and publishes one serialized
``std_msgs/Float64MultiArray`` of 2 zeros per state in return, and ``--listeners`` processes
subscribed to that reply (as the arm and the recorder take a command); nothing else (no
parameters, status, timers or numpy work). ``--inputs 2 --listeners 2`` is the controller's
pattern in the realtime graph, ``--inputs 1 --listeners 2`` the observer's. The echo process reads
its own CPU per thread group (:func:`fts_control.process_cpu.thread_cpu_ticks`) at its
``--window`` messages and prints the CPU µs per message taken, per thread group and in all.
That is the lower bound of a Python node taking one message and sending one per state on
this machine, to compare the graph's nodes (``bench/bench_node_cpu.py``) against.
``--spin`` picks how the echo node spins: ``once`` (EventsExecutor.spin_once in a Python
loop, as ``nodes/process.spin``), ``spin`` (EventsExecutor.spin, the loop in C++, which runs
no callback in rclpy 7.1.6: the run times out), ``single`` (SingleThreadedExecutor.spin). Transport settings come from the environment (e.g.
``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``). Timing only, no pass/fail.

    .venv/bin/python bench/bench_node_floor.py [--rate 1000] [--inputs 1] [--listeners 0] [--window 3000 9000]
                                               [--spin once|spin|single] [--repeats N]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

from fts_control.process_cpu import CLOCK_TICKS_PER_S, thread_cpu_ticks

SPINS = ("once", "spin", "single")


def driver(rate: float, inputs: int) -> None:
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    rclpy.init()
    node = rclpy.create_node("floor_driver")
    state_publisher = node.create_publisher(JointState, "floor_states", 10)
    others = [node.create_publisher(Float64MultiArray, f"floor_input_{i}", 10) for i in range(1, inputs)]
    message = JointState(name=["joint1", "joint2"], position=[0.0, 0.0], velocity=[0.0, 0.0], effort=[0.0, 0.0])
    other = Float64MultiArray(data=[0.0] * 6)

    def tick() -> None:
        state_publisher.publish(message)
        for publisher in others:
            publisher.publish(other)

    node.create_timer(1.0 / rate, tick)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # SIGTERM shut the context down under the executor's wait
        if rclpy.ok():
            raise


def listener() -> None:
    """Takes every reply (raw) and does nothing with it."""
    import rclpy
    from std_msgs.msg import Float64MultiArray

    rclpy.init()
    node = rclpy.create_node("floor_listener")
    node.create_subscription(Float64MultiArray, "floor_commands", lambda raw: None, 10, raw=True)
    try:
        rclpy.spin(node)
    except BaseException:  # SIGTERM or SIGINT: the bench is over
        pass


def echo(window: tuple[int, int], spin: str, inputs: int) -> None:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    rclpy.init()
    node = rclpy.create_node("floor_echo")
    publisher = node.create_publisher(Float64MultiArray, "floor_commands", 10)
    reply = serialize_message(Float64MultiArray(data=[0.0, 0.0]))  # published serialized, as the graph's nodes do
    marks: list[tuple[float, dict[str, int]]] = []
    taken = 0

    def take(raw: bytes) -> None:
        nonlocal taken
        taken += 1
        publisher.publish(reply)
        if taken in window:
            marks.append((time.monotonic(), thread_cpu_ticks(os.getpid())))
            if len(marks) == 2:
                (start, before), (end, after) = marks
                messages = window[1] - window[0]
                print(json.dumps({"rate_hz": messages / (end - start),
                                  "us_per_message": {name: (after[name] - before.get(name, 0)) / CLOCK_TICKS_PER_S / messages * 1e6
                                                     for name in after}}), flush=True)
                rclpy.shutdown()

    node.create_subscription(JointState, "floor_states", take, 10, raw=True)
    for i in range(1, inputs):
        node.create_subscription(Float64MultiArray, f"floor_input_{i}", lambda raw: None, 10, raw=True)
    executor = SingleThreadedExecutor() if spin == "single" else EventsExecutor()
    executor.add_node(node)
    try:
        if spin == "once":
            while rclpy.ok():
                executor.spin_once(timeout_sec=0.1)
        else:
            executor.spin()
    except Exception:
        if rclpy.ok():
            raise


def measure(rate: float, window: tuple[int, int], spin: str, inputs: int, listeners: int) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(os.getpid() % 100 + 101), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    script = [sys.executable, __file__, "--inputs", str(inputs)]
    helpers = [subprocess.Popen([*script, "--role", "listener"], env=env) for _ in range(listeners)]
    echoer = subprocess.Popen([*script, "--role", "echo", "--window", *map(str, window), "--spin", spin], env=env,
                              stdout=subprocess.PIPE, text=True)
    helpers.append(subprocess.Popen([*script, "--role", "driver", "--rate", str(rate)], env=env))
    try:
        output, _ = echoer.communicate(timeout=30 + window[1] / rate * 3)
    finally:
        for helper in helpers:
            helper.terminate()
        for helper in helpers:
            try:
                helper.wait(timeout=10)
            except subprocess.TimeoutExpired:
                helper.kill()
                helper.wait()
        if echoer.poll() is None:
            echoer.kill()
    return json.loads(output.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--role", choices=("bench", "driver", "echo", "listener"), default="bench", help=argparse.SUPPRESS)
    parser.add_argument("--inputs", type=int, default=1, help="messages the echo node takes per state (default 1)")
    parser.add_argument("--listeners", type=int, default=0, help="processes that take each reply (default 0)")
    parser.add_argument("--rate", type=float, default=1000.0, help="messages per second (default 1000)")
    parser.add_argument("--window", type=int, nargs=2, default=(3000, 9000), metavar=("FROM", "TO"),
                        help="the measured window, in messages the echo node took (default 3000 9000)")
    parser.add_argument("--spin", choices=SPINS, default="once", help="how the echo node spins (default once)")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    if args.role == "driver":
        return driver(args.rate, args.inputs)
    if args.role == "echo":
        return echo(tuple(args.window), args.spin, args.inputs)
    if args.role == "listener":
        return listener()
    runs = [measure(args.rate, tuple(args.window), args.spin, args.inputs, args.listeners) for _ in range(args.repeats)]
    for number, run in enumerate(runs, 1):
        print(f"run {number}: {run['rate_hz']:.0f} Hz, {sum(run['us_per_message'].values()):.0f} us per message: "
              + ", ".join(f"{name} {us:.0f}" for name, us in sorted(run["us_per_message"].items(), key=lambda i: -i[1])))
    print(f"echo node ({args.spin}, {args.inputs} input(s) per state, {args.listeners} listener(s)), median of {len(runs)}: "
          f"{statistics.median(sum(run['us_per_message'].values()) for run in runs):.0f} us CPU per message")


if __name__ == "__main__":
    main()
