"""CPU per state of each node process of a realtime bring-up, over a window in mid-run.

Runs ``fts-control bringup --mode realtime --plant mujoco --duration D --record RUN.mcap`` as a
command (any further arguments are passed on, e.g. ``--combined-control`` or ``--set
driver.rate=500``; ``--source DIR`` runs the fts_control of another checkout, to compare
versions with the same command), reads each node process's utime + stime from /proc, in all and
per thread group (the Python main thread, Fast DDS's ``dds.*`` threads, others:
:func:`fts_control.process_cpu.thread_cpu_ticks`), at the start and the end of the window, and
divides by the arm's states stamped in that window (counted in the recording by their header
stamps, the arm's clock, so a recorder that lags does not move the count). Prints per node
process the CPU µs per state, in all and per thread group, and the share of a core, and the
bring-up's state->command latency, late commands and commands per state; with ``--repeats``,
the medians. Timing only, no pass/fail; the machine's other work shows in the figures.

    .venv/bin/python bench/bench_node_cpu.py [--duration 20] [--window 8 14] [--repeats N] [--arm-priority P]
                                             [--source DIR] [-- BRINGUP-ARGS]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mcap.reader import make_reader

from fts_control.process_cpu import CpuPerState, CpuSample, ProcessCpu, cpu_between, cpu_ticks, thread_cpu_ticks
from fts_control.wire.cdr import joint_state_stamp_ns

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
    """The recorded /joint_states stamped in [start_ns, end_ns) (realtime: the arm's clock, the host's)."""
    with recording.open("rb") as file:
        return sum(start_ns <= joint_state_stamp_ns(message.data) < end_ns
                   for _, _, message in make_reader(file).iter_messages(topics=["/joint_states"]))


def sample(pids: dict[str, int]) -> tuple[int, CpuSample]:
    """The wall clock [ns] and every process's CPU ticks, in all and per thread group, now
    (states 0: counted once the recording is complete)."""
    return time.time_ns(), CpuSample(time.monotonic(), 0, {name: cpu_ticks(pid) for name, pid in pids.items()},
                                     {name: thread_cpu_ticks(pid) for name, pid in pids.items()})


def set_fifo(pid: int, priority: int) -> None:
    """SCHED_FIFO ``priority`` for every thread of process ``pid`` (as ros2_control runs a
    driver's loop), so that the arm keeps its rate while the nodes under test share the host."""
    for thread in os.listdir(f"/proc/{pid}/task"):
        os.sched_setscheduler(int(thread), os.SCHED_FIFO, os.sched_param(priority))


def measure(duration: float, window: tuple[float, float], bringup_args: list[str], directory: Path,
            source: Path | None, arm_priority: int = 0) -> dict:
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
        if arm_priority > 0:
            set_fifo(node_processes(process.pid)[ARM], arm_priority)
        time.sleep(window[0])
        pids = node_processes(process.pid)
        start_ns, start = sample(pids)
        time.sleep(window[1] - window[0])
        end_ns, end = sample(pids)
        if time.monotonic() - arm_started > duration:
            raise RuntimeError("the window ends after the run: use a longer --duration")
        output, _ = process.communicate()
    finally:
        if process.poll() is None:
            process.kill()
    states = states_between(recording, start_ns, end_ns)
    cpu = cpu_between(start, dataclasses.replace(end, states=states))
    graph = json.loads(summary.read_text())
    return {"states": states, "state_rate_hz": states / (end.time - start.time), "exit": process.returncode, "cpu": cpu,
            "latency_ms": graph["latency_ms"], "late_commands": graph["late_commands"],
            "commands_per_state": graph["commands_per_state"], "output_tail": output.splitlines()[-3:]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--duration", type=float, default=20.0, help="bring-up --duration [s] (default 20)")
    parser.add_argument("--window", type=float, nargs=2, default=(8.0, 14.0), metavar=("FROM", "TO"),
                        help="the measured window, in s after the arm started (default 8 14)")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--arm-priority", type=int, default=0, metavar="0-99",
                        help="SCHED_FIFO priority for the arm's threads once it runs (needs CAP_SYS_NICE; default 0: "
                             "the default scheduler); the nodes under test keep the default scheduler")
    parser.add_argument("--source", type=Path, help="run the bring-up of the fts_control checkout in this directory")
    parser.add_argument("bringup_args", nargs="*", help="passed to fts-control bringup (after --)")
    args = parser.parse_args()
    runs = []
    for repeat in range(args.repeats):
        with tempfile.TemporaryDirectory(prefix="bench_node_cpu_") as directory:
            result = measure(args.duration, tuple(args.window), args.bringup_args, Path(directory), args.source,
                             args.arm_priority)
        runs.append(result)
        latency = result["latency_ms"]
        print(f"run {repeat + 1}: {result['states']} states in the window ({result['state_rate_hz']:.0f} Hz), "
              f"bring-up exit {result['exit']}, state->command p50 {latency.get('p50', float('nan')):.3f} / "
              f"p99 {latency.get('p99', float('nan')):.3f} ms, late commands {result['late_commands']}, "
              f"commands per state {result['commands_per_state']}")
        print_cpu(result["cpu"])
    if len(runs) > 1:
        print(f"medians of {len(runs)} runs:")
        print_cpu(median_cpu([run["cpu"] for run in runs]))


def print_cpu(cpu: CpuPerState) -> None:
    """Per process: CPU µs per state, share of a core, and its thread groups above 1 µs per state."""
    for name, figures in cpu.processes.items():
        threads = ", ".join(f"{group} {us:.0f}" for group, us in figures.threads.items() if us >= 1.0)
        print(f"  {name:24s} {figures.cpu_us_per_state:5.0f} us per state  {100 * figures.core_share:5.1f} % of a core"
              f"  ({threads})")


def median_cpu(runs: list[CpuPerState]) -> CpuPerState:
    """Per process and thread group sampled in every run, the median of the runs' figures."""
    names = set.intersection(*(set(run.processes) for run in runs))
    processes = {}
    for name in sorted(names):
        figures = [run.processes[name] for run in runs]
        groups = set.intersection(*(set(figure.threads) for figure in figures))
        threads = {group: statistics.median(figure.threads[group] for figure in figures) for group in groups}
        processes[name] = ProcessCpu(statistics.median(figure.cpu_us_per_state for figure in figures),
                                     statistics.median(figure.core_share for figure in figures),
                                     dict(sorted(threads.items(), key=lambda item: -item[1])))
    return CpuPerState(runs[0].window_s, int(statistics.median(run.states for run in runs)), processes)


if __name__ == "__main__":
    main()
