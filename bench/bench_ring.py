"""Calibration: how many round trips per second a ring of N trivial rclpy processes reaches here.

Each process runs fts_control's WaitLoop and republishes every std_msgs/Float64MultiArray it
receives to the next, serialized (raw=True, as the graph's nodes do); the head counts 5000 round trips. The node graph's lockstep critical path
is three such hops (plant -> observer -> controller -> plant) plus fan-out, so this bounds what
the graph can reach on this machine.

    .venv/bin/python bench/bench_ring.py --hops 3
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

ROUND_TRIPS = 5000

NODE = """
import sys, time, rclpy
from rclpy.qos import QoSProfile
from std_msgs.msg import Float64MultiArray
from fts_control.nodes.common import WaitLoop
role, inbox, outbox, trips = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
rclpy.init()
node = rclpy.create_node(role)
publisher = node.create_publisher(Float64MultiArray, outbox, QoSProfile(depth=10))
seen = {"n": 0, "start": 0.0}
def relay(message):
    seen["n"] += 1
    if role == "head":
        if seen["n"] == 1:
            seen["start"] = time.monotonic()
        elif seen["n"] == trips:
            print(f"{trips / (time.monotonic() - seen['start']):.0f}", flush=True)
            rclpy.shutdown()
            return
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
    WaitLoop(node).spin()
except Exception:
    pass
"""


def ring(hops: int, domain: int) -> float:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    relays = [subprocess.Popen([sys.executable, "-c", NODE, f"relay{i}", f"ring{i}", f"ring{i + 1}", "0"], env=env)
              for i in range(hops - 1)]
    try:
        head = subprocess.run([sys.executable, "-c", NODE, "head", f"ring{hops - 1}", "ring0", str(ROUND_TRIPS)],
                              env=env, capture_output=True, text=True, timeout=120)
        return float(head.stdout.strip())
    finally:
        for process in relays:
            process.terminate()
        for process in relays:
            try:
                process.wait(5)
            except subprocess.TimeoutExpired:
                process.kill()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--hops", type=int, default=3, help="processes in the ring")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    rates = sorted(ring(args.hops, 90 + i) for i in range(args.repeats))
    print(f"{args.hops}-process ring: median {rates[len(rates) // 2]:.0f} round trips/s (all: {', '.join(f'{r:.0f}' for r in rates)})")


if __name__ == "__main__":
    main()
