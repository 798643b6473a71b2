"""Time `fts-control analyze` of a 60 s lockstep recording (the target: under 10 s).

    .venv/bin/python bench/bench_analyze.py [--duration 60] [--repeat 3]

Writes the log a lockstep run of the default parameters implies (run_log.write_lockstep_log),
then times load_run + run_summary (what `analyze` does before printing) several times. The budget
is judged on wall time; the process's CPU time is printed beside it, a steadier figure on a
machine shared with other jobs.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from fts_control.core.parameters import build
from fts_control.recording.run_log import load_run, write_lockstep_log
from fts_control.simulation.loop import simulate
from fts_control.analysis.summary import run_summary

BUDGET_S = 10.0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    config = build({"duration": args.duration})
    trace = simulate(config)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "run.mcap"
        counts = write_lockstep_log(path, trace, config)
        messages = sum(counts.values())
        load_run(path)  # first call compiles the eq 18 kernel; not what a user waits for twice
        times, cpu_times = [], []
        for _ in range(args.repeat):
            started, cpu_started = time.perf_counter(), time.process_time()
            run = load_run(path)
            summary = run_summary(run.trace, run.config)
            times.append(time.perf_counter() - started)
            cpu_times.append(time.process_time() - cpu_started)
        size_mb = path.stat().st_size / 1e6
    assert summary["steps"] == config.steps
    median = statistics.median(times)
    print(f"analyze of a {args.duration:g} s lockstep log ({config.steps} steps, {messages} messages, "
          f"{size_mb:.1f} MB): median {median:.2f} s over {args.repeat} runs "
          f"(min {min(times):.2f}, max {max(times):.2f}; CPU median {statistics.median(cpu_times):.2f} s); "
          f"budget {BUDGET_S:g} s -> "
          f"{'OK' if median < BUDGET_S else 'TOO SLOW'}")
    return 0 if median < BUDGET_S else 1


if __name__ == "__main__":
    raise SystemExit(main())
