"""Calibration: how many round trips per second trivial rclpy processes reach here.

``--hops N``: a ring of N processes; each spins as fts_control's nodes do (nodes.process.spin) and republishes every
std_msgs/Float64MultiArray it receives to the next, serialized (raw=True, as the graph's nodes
do); the head counts 5000 round trips.

``--graph``: the node graph's lockstep shape without its work: a "plant" publishes a prebuilt
JointState to an "observer" and a "controller"; the observer answers each with a prebuilt
estimate; the controller answers once it holds a state and an estimate; the plant publishes the
next state on each command. The same topics, message sizes, fan-out and loop as the graph, so
its rate bounds what the graph can reach on this machine whatever the nodes compute.

    .venv/bin/python bench/bench_ring.py --hops 3
    .venv/bin/python bench/bench_ring.py --graph
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

ROUND_TRIPS = 5000

# The counting process's part of both scripts: the rate over `trips` round trips, then stop.
COUNTER = """
import time, rclpy
seen = {"n": 0, "start": 0.0}
def round_trip_counted(trips):
    seen["n"] += 1
    if seen["n"] == 1:
        seen["start"] = time.monotonic()
    elif seen["n"] == trips:
        print(f"{trips / (time.monotonic() - seen['start']):.0f}", flush=True)
        rclpy.shutdown()
        return False
    return True
"""

NODE = COUNTER + """
import sys
from rclpy.qos import QoSProfile
from std_msgs.msg import Float64MultiArray
from fts_control.nodes.process import spin
role, inbox, outbox, trips = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
rclpy.init()
node = rclpy.create_node(role)
publisher = node.create_publisher(Float64MultiArray, outbox, QoSProfile(depth=10))
def relay(message):
    if role != "head" or round_trip_counted(trips):
        publisher.publish(message)
node.create_subscription(Float64MultiArray, inbox, relay, QoSProfile(depth=10), raw=True)
if role == "head":
    def kick():
        if seen["n"] == 0 and publisher.get_subscription_count() and node.count_publishers(inbox):
            timer.cancel()
            time.sleep(1.0)
            publisher.publish(Float64MultiArray(data=[0.0] * 8))
    timer = node.create_timer(0.1, kick)
try:
    spin([node])
except Exception:
    pass
"""


GRAPH_NODE = COUNTER + """
import sys
import numpy as np
from fts_control.wire.codecs import JointStateCodec, StampedArrayCodec
from fts_control.wire.topics import COMMAND_STAMPED, DISTURBANCE_ESTIMATE, JOINT_STATES
from fts_control.nodes.process import spin
from fts_control.nodes.ros_interfaces import message_type, qos_profile
role, trips = sys.argv[1], int(sys.argv[2])
names, zeros = ["joint1", "joint2"], np.zeros(2)
rclpy.init()
node = rclpy.create_node(role)
def publisher(topic):
    return node.create_publisher(message_type(topic), topic.name, qos_profile(topic.publisher_qos))
def subscribe(topic, callback):
    node.create_subscription(message_type(topic), topic.name, callback, qos_profile(topic.qos), raw=True)
def stamped(topic):
    return StampedArrayCodec(topic, names, 0.001).encode(0, [zeros] * len(topic.fields))
if role == "plant":
    state, out = JointStateCodec(names, 0.001).encode(0, zeros, zeros, zeros), publisher(JOINT_STATES)
    def on_command(raw):
        if round_trip_counted(trips):
            out.publish(state)
    subscribe(COMMAND_STAMPED, on_command)
    def kick():
        if (seen["n"] == 0 and out.get_subscription_count() >= 2 and node.count_publishers(COMMAND_STAMPED.name)
                and node.count_publishers(DISTURBANCE_ESTIMATE.name)):
            timer.cancel()
            time.sleep(1.0)
            out.publish(state)
    timer = node.create_timer(0.1, kick)
elif role == "observer":
    estimate, out = stamped(DISTURBANCE_ESTIMATE), publisher(DISTURBANCE_ESTIMATE)
    subscribe(JOINT_STATES, lambda raw: out.publish(estimate))
else:
    command, out, held = stamped(COMMAND_STAMPED), publisher(COMMAND_STAMPED), set()
    def hold(kind):
        held.add(kind)
        if len(held) == 2:
            held.clear()
            out.publish(command)
    subscribe(JOINT_STATES, lambda raw: hold("state"))
    subscribe(DISTURBANCE_ESTIMATE, lambda raw: hold("estimate"))
try:
    spin([node])
except Exception:
    pass
"""


def graph(domain: int) -> float:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    others = [subprocess.Popen([sys.executable, "-c", GRAPH_NODE, role, "0"], env=env)
              for role in ("observer", "controller")]
    return _head(env, [sys.executable, "-c", GRAPH_NODE, "plant", str(ROUND_TRIPS)], others)


def _head(env: dict, argv: list[str], others: list[subprocess.Popen]) -> float:
    """Run the counting process to its end; stop the others."""
    try:
        head = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=120)
        return float(head.stdout.strip())
    finally:
        for process in others:
            process.terminate()
        for process in others:
            try:
                process.wait(5)
            except subprocess.TimeoutExpired:
                process.kill()


def ring(hops: int, domain: int) -> float:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    relays = [subprocess.Popen([sys.executable, "-c", NODE, f"relay{i}", f"ring{i}", f"ring{i + 1}", "0"], env=env)
              for i in range(hops - 1)]
    return _head(env, [sys.executable, "-c", NODE, "head", f"ring{hops - 1}", "ring0", str(ROUND_TRIPS)], relays)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--hops", type=int, default=3, help="processes in the ring")
    parser.add_argument("--graph", action="store_true", help="the graph's shape (plant, observer, controller) instead")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    rates = sorted((graph(90 + i) if args.graph else ring(args.hops, 90 + i)) for i in range(args.repeats))
    what = "graph-shaped 3 processes" if args.graph else f"{args.hops}-process ring"
    print(f"{what}: median {rates[len(rates) // 2]:.0f} round trips/s (all: {', '.join(f'{r:.0f}' for r in rates)})")


if __name__ == "__main__":
    main()
