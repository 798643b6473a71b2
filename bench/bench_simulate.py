"""Benchmark: `simulate` (compiled kernels) against the straightforward reference loop.

The reference is the same closed loop stepped in Python through the node-facing objects with
numba switched off (NUMBA_DISABLE_JIT=1): plain numpy, one call per component and period, RK4
with the same 4 substeps at 1 kHz. Both run the paper's scenario 1 here, in this process and a
child process. Prints medians of steps per second and their ratio.

    .venv/bin/python bench/bench_simulate.py [--repeats 5] [--reference-seconds 1]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

REFERENCE = """
import json, sys, time
from fts_control.core.parameters import build
from fts_control.simulation import simulate_stepwise
config = build({"duration": float(sys.argv[1])})
rates = []
for _ in range(int(sys.argv[2])):
    start = time.perf_counter()
    simulate_stepwise(config)
    rates.append(config.steps / (time.perf_counter() - start))
print(json.dumps(rates))
"""


def compiled_rates(repeats: int) -> list[float]:
    from fts_control.core.parameters import build
    from fts_control.simulation import simulate

    config = build({"duration": 10.0})
    simulate(config)  # load the compiled kernels from the cache (or compile them) first
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        simulate(config)
        rates.append(config.steps / (time.perf_counter() - start))
    return rates


def reference_rates(seconds: float, repeats: int) -> list[float]:
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", REFERENCE, str(seconds), str(repeats)],
                         env=env, check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--reference-seconds", type=float, default=1.0, help="simulated seconds per reference run")
    args = parser.parse_args()
    compiled = statistics.median(compiled_rates(args.repeats))
    reference = statistics.median(reference_rates(args.reference_seconds, max(3, args.repeats // 2)))
    print(f"simulate (compiled):       {compiled:10.0f} steps/s  = {10_000 / compiled:.3f} s per simulated 10 s")
    print(f"reference loop (no JIT):   {reference:10.0f} steps/s  = {10_000 / reference:.3f} s per simulated 10 s")
    print(f"speed-up (median ratio):   {compiled / reference:10.1f} x")


if __name__ == "__main__":
    main()
