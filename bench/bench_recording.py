"""Throughput and size of McapRecorder per chunk compression: messages/s written and bytes per
message, median of a few runs, side by side; and with ``--memory``, the recorder's resident
memory over a long synthetic write, unsplit and split.

Run from the repository root:

    .venv/bin/python bench/bench_recording.py                  # throughput and size
    .venv/bin/python bench/bench_recording.py --memory [--minutes 10] [--split-seconds 60]

``--memory`` writes ``--minutes`` simulated minutes of the graph's eight topics at 1 kHz (zstd
chunks, as recorder_node writes them), as fast as the machine allows, once into one file and
once into a bag split every ``--split-seconds`` of log time, each in a fresh process, and prints
the resident memory at the end of every simulated minute and its growth in MiB per simulated
minute from the end of the first minute on.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from fts_control.process_cpu import resident_kib  # noqa: E402
from fts_control.recording import COMPRESSIONS, McapRecorder  # noqa: E402
from fts_control.recording.split_recorder import NO_SPLIT, SplitLimits, open_recorder  # noqa: E402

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


def resident_per_minute(folder: Path, minutes: int, limits: SplitLimits) -> list[float]:
    """Write ``minutes`` simulated minutes of 1 kHz rounds (the rounds of :func:`_messages`
    over and over, log time 1 ms a round) and return the resident MiB after each minute."""
    rounds = _messages()
    per_minute = 60_000
    resident = []
    with open_recorder(folder / "memory", limits, compression="zstd") as recorder:
        for name, type_name, _ in rounds[0]:
            recorder.add_topic(name, type_name)
        for k in range(minutes * per_minute):
            time_ns = k * 1_000_000
            for name, _, data in rounds[k % len(rounds)]:
                recorder.write(name, data, time_ns, time_ns)
            if (k + 1) % per_minute == 0:
                resident.append(resident_kib() / 1024)
    return resident


def memory(minutes: int, split_seconds: float) -> None:
    """Each variant in its own process; print its memory per minute and its growth."""
    variants = {"unsplit": 0.0, f"split every {split_seconds:g} s": split_seconds}
    for label, seconds in variants.items():
        command = [sys.executable, __file__, "--resident-of", str(seconds), "--minutes", str(minutes)]
        resident = json.loads(subprocess.run(command, check=True, capture_output=True, text=True).stdout)
        growth = (resident[-1] - resident[0]) / (len(resident) - 1)
        print(f"McapRecorder zstd, {label}: {minutes} simulated minutes of 8 topics at 1 kHz "
              f"({minutes * 480_000:,} messages); resident MiB at the end of each minute "
              f"{', '.join(f'{value:.1f}' for value in resident)}; growth {growth:+.3f} MiB per simulated "
              f"minute (minute 1 to {minutes})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--memory", action="store_true", help="measure resident memory over a long write")
    parser.add_argument("--minutes", type=int, default=10, help="simulated minutes of --memory (default 10)")
    parser.add_argument("--split-seconds", type=float, default=60.0,
                        help="--memory's split variant: a new file every this many seconds of log time")
    parser.add_argument("--resident-of", type=float, metavar="SPLIT_SECONDS", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.resident_of is not None:  # one variant of --memory, in this (fresh) process
        limits = SplitLimits(max_duration_s=args.resident_of) if args.resident_of else NO_SPLIT
        with tempfile.TemporaryDirectory() as folder:
            print(json.dumps(resident_per_minute(Path(folder), args.minutes, limits)))
    elif args.memory:
        memory(args.minutes, args.split_seconds)
    else:
        throughput()


def throughput() -> None:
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
