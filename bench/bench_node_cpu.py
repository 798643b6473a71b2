"""CPU per state of each node process of a realtime bring-up, over a window in mid-run.

Runs ``fts-control bringup --mode realtime --plant mujoco --duration D --record RUN.mcap`` as a
command (any further arguments are passed on, e.g. ``--combined-control`` or ``--set
driver.rate=500``; ``--source DIR`` runs the fts_control of another checkout, to compare
versions with the same command), reads each node process's utime + stime from /proc at the
start and the end of the window, and divides by the arm's states the recorder received in that
window. Prints per node process the CPU µs per state and the share of a core, and the
bring-up's state->command latency, late commands and commands per state. Timing only, no
pass/fail; the machine's other work shows in the figures.

    .venv/bin/python bench/bench_node_cpu.py [--duration 20] [--window 8 14] [--repeats N] [--source DIR] [-- BRINGUP-ARGS]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mcap.reader import make_reader

from fts_control.process_cpu import CLOCK_TICKS_PER_S, cpu_ticks

ARM = "mujoco_arm_node"


def node_processes(parent: int) -> dict[str, int]:
    """pid of every ``python -m fts_control.nodes.<name>`` that ``parent`` started, by name."""
    found = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            if int(Path(f"/proc/{entry}/stat").read_text().rpartition(")")[2].split()[1]) != parent:
                continue
            argv = Path(f"/proc/{entry}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        for arg in argv:
            if arg.startswith(b"fts_control.nodes."):
                found[arg.decode().rpartition(".")[2]] = int(entry)
    return found


def states_between(recording: Path, start_ns: int, end_ns: int) -> int:
    with recording.open("rb") as file:
        return sum(1 for _ in make_reader(file).iter_messages(topics=["/joint_states"], starting_at=start_ns,
                                                              ending_before=end_ns))


def measure(duration: float, window: tuple[float, float], bringup_args: list[str], directory: Path,
            source: Path | None) -> dict:
    recording, summary = directory / "run.mcap", directory / "summary.json"
    command = [sys.executable, "-m", "fts_control.cli", "bringup", "--mode", "realtime", "--plant", "mujoco",
               "--duration", str(duration), "--record", str(recording), "--json", str(summary),
               "--log-dir", str(directory / "logs"), *bringup_args]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=source)
    try:
        while ARM not in node_processes(process.pid):
            if process.poll() is not None:
                raise RuntimeError(f"bring-up ended before the arm started:\n{process.stdout.read()}")
            time.sleep(0.05)
        arm_started = time.monotonic()
        time.sleep(window[0])
        pids = node_processes(process.pid)
        start_ns, before = time.time_ns(), {name: cpu_ticks(pid) / CLOCK_TICKS_PER_S for name, pid in pids.items()}
        time.sleep(window[1] - window[0])
        end_ns, after = time.time_ns(), {name: cpu_ticks(pid) / CLOCK_TICKS_PER_S for name, pid in pids.items()}
        if time.monotonic() - arm_started > duration:
            raise RuntimeError("the window ends after the run: use a longer --duration")
        output, _ = process.communicate()
    finally:
        if process.poll() is None:
            process.kill()
    states = states_between(recording, start_ns, end_ns)
    seconds = (end_ns - start_ns) / 1e9
    graph = json.loads(summary.read_text())
    return {"states": states, "state_rate_hz": states / seconds, "exit": process.returncode,
            "cpu_us_per_state": {name: (after[name] - before[name]) / states * 1e6 for name in pids},
            "core_share": {name: (after[name] - before[name]) / seconds for name in pids},
            "latency_ms": graph["latency_ms"], "late_commands": graph["late_commands"],
            "commands_per_state": graph["commands_per_state"], "output_tail": output.splitlines()[-3:]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--duration", type=float, default=20.0, help="bring-up --duration [s] (default 20)")
    parser.add_argument("--window", type=float, nargs=2, default=(8.0, 14.0), metavar=("FROM", "TO"),
                        help="the measured window, in s after the arm started (default 8 14)")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--source", type=Path, help="run the bring-up of the fts_control checkout in this directory")
    parser.add_argument("bringup_args", nargs="*", help="passed to fts-control bringup (after --)")
    args = parser.parse_args()
    for repeat in range(args.repeats):
        with tempfile.TemporaryDirectory(prefix="bench_node_cpu_") as directory:
            result = measure(args.duration, tuple(args.window), args.bringup_args, Path(directory), args.source)
        latency = result["latency_ms"]
        print(f"run {repeat + 1}: {result['states']} states in the window ({result['state_rate_hz']:.0f} Hz), "
              f"bring-up exit {result['exit']}, state->command p50 {latency.get('p50', float('nan')):.3f} / "
              f"p99 {latency.get('p99', float('nan')):.3f} ms, late commands {result['late_commands']}, "
              f"commands per state {result['commands_per_state']}")
        for name in sorted(result["cpu_us_per_state"]):
            print(f"  {name:22s} {result['cpu_us_per_state'][name]:7.0f} us per state  "
                  f"{100 * result['core_share'][name]:5.1f} % of a core")


if __name__ == "__main__":
    main()
