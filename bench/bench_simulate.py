"""Benchmark: the compiled closed loop against the plain numpy loop of the same mathematics.

The compiled loop is `simulate` (a full trace) and `compiled_outcome` (the Monte Carlo path: no
trace, the run's metrics accumulated in the loop), both on a 10 s run of the paper's scenario 1
from q0 = [1, 2] rad (1 kHz, RK4 with 4 substeps).

The reference is `simulate_stepwise` with NUMBA_DISABLE_JIT=1: the same kernels as plain numpy,
one Python call per component and period. numba reads that switch when the kernels are
decorated, so the reference runs in a child process that stays up for the whole benchmark. The
two are measured side by side: every round times one compiled run here, then one reference run
in the child, so load from other jobs falls on both. Prints the medians over the rounds of the
microseconds per control period and of the per-round ratio.

    .venv/bin/python bench/bench_simulate.py [--rounds 7] [--reference-seconds 1]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

# The reference child: one reference run per line read, its microseconds per period printed.
REFERENCE = """
import sys, time
from fts_control.core.parameters import build
from fts_control.simulation.loop import simulate_stepwise
config = build({"duration": float(sys.argv[1])})
for _ in sys.stdin:
    start = time.perf_counter()
    simulate_stepwise(config)
    print((time.perf_counter() - start) / config.steps * 1e6, flush=True)
"""


def microseconds_per_period(run, config) -> float:
    start = time.perf_counter()
    run(config)
    return (time.perf_counter() - start) / config.steps * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--reference-seconds", type=float, default=1.0, help="simulated seconds per reference run")
    args = parser.parse_args()

    from fts_control.core.parameters import build
    from fts_control.simulation.loop import compiled_outcome, simulate

    config = build({"duration": 10.0})
    simulate(config)  # load the compiled kernels from the cache (or compile them) first
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    child = subprocess.Popen([sys.executable, "-c", REFERENCE, str(args.reference_seconds)], env=env,
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    compiled, outcome, reference = [], [], []
    try:
        for _ in range(args.rounds):
            compiled.append(microseconds_per_period(simulate, config))
            outcome.append(microseconds_per_period(compiled_outcome, config))
            child.stdin.write("run\n")
            child.stdin.flush()
            reference.append(float(child.stdout.readline()))
    finally:
        child.stdin.close()
        child.wait()
    ratios = [r / c for r, c in zip(reference, compiled)]
    median = statistics.median
    print(f"rounds: {args.rounds}; median [min, max] over the rounds")
    print(f"simulate (compiled, full trace):    {median(compiled):8.3f} us/period  [{min(compiled):.3f}, {max(compiled):.3f}]")
    print(f"compiled_outcome (no trace): {median(outcome):5.3f} us/period  [{min(outcome):.3f}, {max(outcome):.3f}]")
    print(f"reference (plain numpy loop):       {median(reference):8.1f} us/period  [{min(reference):.1f}, {max(reference):.1f}]")
    print(f"ratio reference / simulate, per round: {median(ratios):6.1f} x  [{min(ratios):.1f}, {max(ratios):.1f}]")


if __name__ == "__main__":
    main()
