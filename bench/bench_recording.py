"""Throughput and size of McapRecorder per chunk compression: messages/s written and bytes per
message, median of a few runs, side by side.

Run: ``.venv/bin/python bench/bench_recording.py`` from the repository root.
"""

from __future__ import annotations

import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from fts_control.recording import COMPRESSIONS, McapRecorder  # noqa: E402

MESSAGES = 80_000
RUNS = 5


def _messages() -> list[list[tuple[str, str, bytes]]]:
    """Eight topics like the graph's (four JointState, four Float64MultiArray), with values that
    change every message as a run's do: one list of messages per round."""
    rounds = []
    for k in range(MESSAGES // 8):
        t = k * 0.001
        state = JointState(name=["joint_1", "joint_2"], position=[math.sin(t), math.cos(t)],
                           velocity=[math.cos(t), -math.sin(t)], effort=[10.0 * math.sin(3 * t), 5.0 * math.cos(2 * t)])
        vector = Float64MultiArray(data=[float(k), t, math.sin(t), math.cos(t)])
        rounds.append([(f"/state_{i}", "sensor_msgs/msg/JointState", serialize_message(state)) for i in range(4)]
                      + [(f"/vector_{i}", "std_msgs/msg/Float64MultiArray", serialize_message(vector)) for i in range(4)])
    return rounds


def write(path: Path, compression: str, rounds) -> tuple[float, int]:
    """Write every round's messages; return (messages/s on the wall clock, bytes per message)."""
    with McapRecorder(path, compression=compression) as recorder:
        for name, type_name, _ in rounds[0]:
            recorder.add_topic(name, type_name)
        start = time.perf_counter()
        for k, messages in enumerate(rounds):
            for name, _, data in messages:
                recorder.write(name, data, k * 1_000_000, k * 1_000_000)
        elapsed = time.perf_counter() - start
    count = 8 * len(rounds)
    return count / elapsed, path.stat().st_size // count


def main() -> None:
    rounds = _messages()
    rates: dict[str, list[float]] = {name: [] for name in COMPRESSIONS}
    sizes: dict[str, int] = {}
    with tempfile.TemporaryDirectory() as folder:
        for run in range(RUNS):  # interleaved: each compression sees the same machine load
            for name in COMPRESSIONS:
                rate, sizes[name] = write(Path(folder) / f"{name}_{run}.mcap", name, rounds)
                rates[name].append(rate)
    none = statistics.median(rates["none"])
    for name in COMPRESSIONS:
        median = statistics.median(rates[name])
        print(f"McapRecorder {name:>4}: {median:,.0f} messages/s ({median / none:.2f} x none; median of {RUNS} runs "
              f"of {MESSAGES} messages, min {min(rates[name]):,.0f}), {sizes[name]} bytes per message "
              f"({sizes[name] / sizes['none']:.2f} x none)")


if __name__ == "__main__":
    main()
