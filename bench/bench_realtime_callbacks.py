"""The realtime observer's and controller's per-state callbacks, in-process: time and allocations.

Builds observer_node and controller_node in realtime mode in this process (their publishers
made no-ops), feeds each the serialized ``/joint_states`` of ``--states`` states 1 ms apart
(position, velocity and effort as the arm sends them) and the controller the observer's
estimate of each, through their own subscription callbacks, and prints per callback the
median time (warm caches) and the memory blocks it allocates per call that are still held or
were freed again (tracemalloc over a second pass; the first pass only times). ``--profile``
prints cProfile's top functions of the three callbacks. ``--set NAME=VALUE``
overrides a parameter of both nodes (``--ros-args -p NAME:=VALUE``), ``--params-file`` gives
them a parameter file (``config/panda.yaml``: the 7-joint arm). Timing only, no pass/fail.

    .venv/bin/python bench/bench_realtime_callbacks.py [--states 3000] [--profile] [--set NAME=VALUE ...] [--params-file FILE]
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import time
import tracemalloc

import numpy as np
import rclpy

from fts_control.nodes.arguments import NodeOptions
from fts_control.nodes.controller_node import ControllerNode
from fts_control.nodes.observer_node import ObserverNode
from fts_control.wire import codecs, topics

SKIPPED = 200  # the first calls, while the run settles
START_NS = 1_700_000_000 * codecs.NANOSECONDS  # the first state's stamp
PERIOD_NS = 1_000_000  # 1 kHz


def callback(node, topic: topics.Topic):
    return next(subscription.callback for subscription in node.subscriptions if subscription.topic_name == topic.name)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--states", type=int, default=3000)
    parser.add_argument("--profile", action="store_true", help="cProfile the three callbacks")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="a parameter override")
    parser.add_argument("--params-file", help="a ROS 2 parameter file for both nodes (e.g. config/panda.yaml: 7 joints)")
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    overrides = [argument for item in args.set for argument in ("-p", item.replace("=", ":=", 1))]
    if args.params_file:
        overrides += ["--params-file", args.params_file]
    rclpy.init(args=["bench", "--ros-args", *overrides], domain_id=int(os.environ.get("ROS_DOMAIN_ID", "99")))
    options = NodeOptions(mode="realtime")
    observer, controller = ObserverNode(options), ControllerNode(options)
    for node in (observer, controller):
        for publisher in node.publishers:
            publisher.publish = lambda message: None
    names = controller.config.joint_names
    n = len(names)
    state_codec = codecs.JointStateCodec(names, controller.period)
    estimate_codec = codecs.StampedArrayCodec(topics.DISTURBANCE_ESTIMATE, names, controller.period)
    calls = {"observer, on the state": callback(observer, topics.JOINT_STATES),  # in the order they come per state
             "controller, on the state": callback(controller, topics.JOINT_STATES),
             "controller, on the estimate": callback(controller, topics.DISTURBANCE_ESTIMATE)}
    position = np.asarray(controller.config.initial_position, dtype=float)

    def inputs(k: int) -> tuple[bytes, bytes]:
        stamp_ns = START_NS + k * PERIOD_NS
        phase = 1e-3 * k
        state = state_codec.encode_at(stamp_ns, position + 0.01 * np.sin(phase), 0.01 * np.cos(phase) + np.zeros(n),
                                      np.full(n, 0.5))
        estimate = estimate_codec.encode(codecs.stamp_key(stamp_ns), (np.full(n, 1e-3), np.zeros(n), np.zeros(n)),
                                         stamp_ns / codecs.NANOSECONDS)
        return state, estimate

    messages = [inputs(k) for k in range(3 * args.states)]  # a pass each: time, memory, profile
    times: dict[str, list[float]] = {name: [] for name in calls}
    for state, estimate in messages[:args.states]:
        for name, raw in zip(calls, (state, state, estimate)):
            started = time.perf_counter()
            calls[name](raw)
            times[name].append(time.perf_counter() - started)
    assert controller.counters.get("controlled") == args.states, controller.counters  # every state was controlled
    peaks: dict[str, list[int]] = {name: [] for name in calls}
    held = {name: 0 for name in calls}
    tracemalloc.start()
    for state, estimate in messages[args.states:2 * args.states]:
        for name, raw in zip(calls, (state, state, estimate)):
            before = tracemalloc.get_traced_memory()[0]
            tracemalloc.reset_peak()
            calls[name](raw)
            current, peak = tracemalloc.get_traced_memory()
            peaks[name].append(peak - before)
            held[name] += current - before
    tracemalloc.stop()
    print(f"{n} joints, {args.states} states, per callback: median time (warm), median peak of the memory it "
          f"allocates (freed again on return), memory still held per call on average:")
    for name, values in times.items():
        print(f"  {name:28s} {np.median(values[SKIPPED:]) * 1e6:6.1f} us  {np.median(peaks[name]):6.0f} B  "
              f"{held[name] / args.states:6.1f} B")
    if args.profile:
        profile = cProfile.Profile()
        profile.enable()
        for state, estimate in messages[2 * args.states:]:
            for name, raw in zip(calls, (state, state, estimate)):
                calls[name](raw)
        profile.disable()
        pstats.Stats(profile).sort_stats("tottime").print_stats(20)
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
