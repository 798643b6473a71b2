"""The floor of a Python node here: an empty rclpy node that takes one message and publishes one, at 1 kHz.

Starts two processes on a fresh domain (localhost discovery): a driver that publishes a
2-joint ``sensor_msgs/JointState`` at ``--rate`` Hz from a timer, and an echo node that takes
each (raw, serialized) and publishes one serialized ``std_msgs/Float64MultiArray`` of 2 zeros
in return; nothing else (no parameters, status, timers or numpy work). The echo process reads
its own CPU per thread group (:func:`fts_control.process_cpu.thread_cpu_ticks`) at its
``--window`` messages and prints the CPU µs per message taken, per thread group and in all.
That is the lower bound of a Python node taking one message and sending one per state on
this machine, to compare the graph's nodes (``bench/bench_node_cpu.py``) against.
``--spin`` picks how the echo node spins: ``once`` (EventsExecutor.spin_once in a Python
loop, as ``nodes/process.spin``), ``spin`` (EventsExecutor.spin, the loop in C++, which runs
no callback in rclpy 7.1.6: the run times out), ``single`` (SingleThreadedExecutor.spin). Transport settings come from the environment (e.g.
``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``). Timing only, no pass/fail.

    .venv/bin/python bench/bench_node_floor.py [--rate 1000] [--window 3000 9000] [--spin once|spin|single] [--repeats N]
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


def driver(rate: float) -> None:
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node("floor_driver")
    publisher = node.create_publisher(JointState, "floor_states", 10)
    message = JointState(name=["joint1", "joint2"], position=[0.0, 0.0], velocity=[0.0, 0.0], effort=[0.0, 0.0])
    node.create_timer(1.0 / rate, lambda: publisher.publish(message))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # SIGTERM shut the context down under the executor's wait
        if rclpy.ok():
            raise


def echo(window: tuple[int, int], spin: str) -> None:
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


def measure(rate: float, window: tuple[int, int], spin: str) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(os.getpid() % 100 + 101), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    script = [sys.executable, __file__]
    echoer = subprocess.Popen([*script, "--role", "echo", "--window", *map(str, window), "--spin", spin], env=env,
                              stdout=subprocess.PIPE, text=True)
    feeder = subprocess.Popen([*script, "--role", "driver", "--rate", str(rate)], env=env)
    try:
        output, _ = echoer.communicate(timeout=30 + window[1] / rate * 3)
    finally:
        feeder.terminate()
        feeder.wait()
        if echoer.poll() is None:
            echoer.kill()
    return json.loads(output.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--role", choices=("bench", "driver", "echo"), default="bench", help=argparse.SUPPRESS)
    parser.add_argument("--rate", type=float, default=1000.0, help="messages per second (default 1000)")
    parser.add_argument("--window", type=int, nargs=2, default=(3000, 9000), metavar=("FROM", "TO"),
                        help="the measured window, in messages the echo node took (default 3000 9000)")
    parser.add_argument("--spin", choices=SPINS, default="once", help="how the echo node spins (default once)")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    if args.role == "driver":
        return driver(args.rate)
    if args.role == "echo":
        return echo(tuple(args.window), args.spin)
    runs = [measure(args.rate, tuple(args.window), args.spin) for _ in range(args.repeats)]
    for number, run in enumerate(runs, 1):
        print(f"run {number}: {run['rate_hz']:.0f} Hz, {sum(run['us_per_message'].values()):.0f} us per message: "
              + ", ".join(f"{name} {us:.0f}" for name, us in sorted(run["us_per_message"].items(), key=lambda i: -i[1])))
    print(f"echo node ({args.spin}), median of {len(runs)}: "
          f"{statistics.median(sum(run['us_per_message'].values()) for run in runs):.0f} us CPU per message")


if __name__ == "__main__":
    main()
