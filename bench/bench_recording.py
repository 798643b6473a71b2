"""Throughput of McapRecorder: messages/s written, median of a few runs.

Run: ``.venv/bin/python bench/bench_recording.py`` from the repository root.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from fts_control.recording import McapRecorder  # noqa: E402

MESSAGES = 80_000
RUNS = 5


def _messages() -> list[tuple[str, str, bytes]]:
    """Eight topics like the graph's: four JointState, four Float64MultiArray."""
    state = JointState(name=["joint_1", "joint_2"], position=[0.1, 0.2], velocity=[0.3, 0.4],
                       effort=[0.5, 0.6])
    vector = Float64MultiArray(data=[1.0, 2.0])
    return [(f"/state_{i}", "sensor_msgs/msg/JointState", serialize_message(state))
            for i in range(4)] + [
        (f"/vector_{i}", "std_msgs/msg/Float64MultiArray", serialize_message(vector))
        for i in range(4)]


def messages_per_second(path: Path) -> float:
    """Write MESSAGES messages round-robin over the topics; return messages/s (wall clock)."""
    topics = _messages()
    with McapRecorder(path) as recorder:
        for name, type_name, _ in topics:
            recorder.add_topic(name, type_name)
        start = time.perf_counter()
        for i in range(MESSAGES):
            name, _, data = topics[i % len(topics)]
            recorder.write(name, data, i * 125_000, i * 125_000)
        elapsed = time.perf_counter() - start
    return MESSAGES / elapsed


def main() -> None:
    with tempfile.TemporaryDirectory() as folder:
        rates = [messages_per_second(Path(folder) / f"run_{run}.mcap") for run in range(RUNS)]
    print(f"McapRecorder: {statistics.median(rates):,.0f} messages/s "
          f"(median of {RUNS} runs of {MESSAGES} messages; min {min(rates):,.0f})")


if __name__ == "__main__":
    main()
