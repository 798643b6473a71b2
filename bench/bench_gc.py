"""Benchmark: what a full garbage collection costs a graph node, before and after gc.freeze().

Each node of the graph (the arms and the control nodes) is built in a child process of its own
as ``run_process`` builds it, in realtime mode; the child counts the objects the collector
tracks and times ``gc.collect()`` (median of 5), then does what ``run_process`` does before it
spins, ``gc.freeze()``, and times it again. CPython runs such a full collection on its own
whenever enough objects have survived younger collections, in the middle of whatever callback
allocates: in a node it pauses the loop for that long. Timing only, no pass/fail.

    .venv/bin/python bench/bench_gc.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

from fts_control.nodes.executables import ARM_NODES, CONTROL_NODES

PROBE = """
import gc, importlib, json, statistics, sys, time
import rclpy
from fts_control.nodes.arguments import parse_node_arguments
name, repeats = sys.argv[1], int(sys.argv[2])
module = importlib.import_module(f"fts_control.nodes.{name}")
factory = next(value for key, value in vars(module).items()
               if isinstance(value, type) and key.endswith("Node") and value.__module__ == module.__name__)
rclpy.init()
node = factory(parse_node_arguments([name, "--mode", "realtime"]))

def full_collection_ms():
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        gc.collect()
        times.append((time.perf_counter() - start) * 1e3)
    return statistics.median(times)

before = (len(gc.get_objects()), full_collection_ms())
gc.freeze()
after = (len(gc.get_objects()), full_collection_ms())
node.destroy_node()
rclpy.shutdown()
print(json.dumps([before, after]))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5, help="collections timed per measurement (default 5)")
    args = parser.parse_args()
    print(f"{'node':<18} {'tracked':>9} {'full gc [ms]':>13}   after gc.freeze(): {'tracked':>7} {'full gc [ms]':>13}")
    for name in (*ARM_NODES.values(), *CONTROL_NODES):
        out = subprocess.run([sys.executable, "-c", PROBE, name, str(args.repeats)], check=True, capture_output=True,
                             text=True, env=dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")).stdout
        (tracked, pause), (frozen_tracked, frozen_pause) = json.loads(out.splitlines()[-1])
        print(f"{name:<18} {tracked:>9} {pause:>13.1f}   {'':>19}{frozen_tracked:>7} {frozen_pause:>13.2f}")


if __name__ == "__main__":
    main()
