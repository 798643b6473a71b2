"""The compiled closed loop: it allocates nothing per period, it computes today's numbers bit for
bit, and the outcome it accumulates without a trace is the one `run_summary` reads from a trace."""

from __future__ import annotations

import hashlib
import platform
import subprocess
import sys

import numpy as np
import pytest

from fts_control.config_files import scenario_file
from fts_control.core.parameters import build, load_parameter_file
from fts_control.analysis.summary import simulate_outcome
from fts_control.simulation.loop import TRACE_NAMES, simulate
from fts_control.analysis.summary import run_summary


def scenario(number: int, **overrides):
    values = load_parameter_file(scenario_file(number))
    values.update(overrides)
    return build(values)


EXPLICIT = {"discretization": "explicit"}  # the paper's scheme (forward Euler in its order)


def test_the_compiled_loop_allocates_the_same_arrays_for_10_periods_as_for_5000():
    # numba's runtime counts its allocations when NUMBA_NRT_STATS is set before numba starts.
    script = """
from numba.core.runtime import rtsys
from fts_control.core.parameters import build
from fts_control.simulation.loop import compiled_outcome as simulate_outcome, simulate
simulate(build({"duration": 0.01}))
for run in (simulate, simulate_outcome):
    counts = []
    for duration in (0.01, 5.0):
        before = rtsys.get_allocation_stats()
        run(build({"duration": duration}))
        after = rtsys.get_allocation_stats()
        counts.append((after.alloc - before.alloc, after.free - before.free))
    print(counts[0][0], counts[0][1], counts[1][0], counts[1][1])
"""
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True,
                            env={"NUMBA_NRT_STATS": "1", **_environment()})
    for line in result.stdout.splitlines():
        short_alloc, short_free, long_alloc, long_free = map(int, line.split())
        assert short_alloc == long_alloc == short_free == long_free, line  # per run, none per period
        assert 0 < long_alloc < 100


def _environment() -> dict[str, str]:
    import os

    return {key: value for key, value in os.environ.items() if key != "NUMBA_DISABLE_JIT"}


# SHA-256 (first 32 hex digits) of the diverged step and every trace array of `simulate`, in the
# paper's explicit scheme (numba 0.68, glibc 2.36, x86-64). The results of sin, cos and pow are libm's,
# so another libm may round differently. A kernel that changes its operations on purpose moves the
# last bits: then compare the runs with those of the commit before and store the new digests.
RECORDED = {
    "scenario 1, controller 1": ((1, {"duration": 2.0}), "35b87fec0beb1d76b668d47c454557b5"),
    "scenario 2, controller 4": ((2, {"duration": 1.0, "controller.variant": 4}), "6433d6ff69307a43b503c7b106822d45"),
    "scenario 1, printed law, pipelined": (
        (1, {"duration": 1.0, "compensator.law": "printed", "controller.estimate_delay": 1}),
        "506264c47f52c7a25aed6824a71ee5b4"),
    "scenario 2, boundary layers, velocity limit": (
        (2, {"duration": 1.0, "reaching.boundary_layer": 0.05, "observer.boundary_layer": 0.02,
             "surface.velocity_limit": 3.0}), "3dc8c3ef73cb4467cfabbd0b70e87679"),
    "scenario 1, M0 = 0.65 I, printed C, controller 3": (
        (1, {"duration": 1.0, "nominal.inertia_identity": 0.65, "arm.coriolis": "printed", "controller.variant": 3}),
        "123b2d7fbf1da3b590422b3322df3e42"),
    "diverging": ((1, {"duration": 0.1, "tau_max": [1e9, 1e9], "reaching.k3": [1e7, 1e7]}),
                  "ed30a3a7377d101901f5cdd24f549f2a"),
}


@pytest.mark.skipif(platform.machine() != "x86_64" or platform.libc_ver() != ("glibc", "2.36"),
                    reason="digests recorded with glibc 2.36's libm on x86-64")
@pytest.mark.parametrize("name", RECORDED)
def test_the_compiled_loop_gives_the_recorded_traces_bit_for_bit(name):
    (number, overrides), expected = RECORDED[name]
    trace = simulate(scenario(number, **overrides, **EXPLICIT))
    digest = hashlib.sha256(np.int64(trace.diverged_step).tobytes())
    for field in ("time", *TRACE_NAMES):
        digest.update(np.ascontiguousarray(getattr(trace, field)).tobytes())
    assert digest.hexdigest()[:32] == expected


@pytest.mark.parametrize("number, overrides", [
    (1, {"duration": 1.5}),
    (1, {"duration": 0.6, "controller.estimate_delay": 1, "tau_max": [60.0, 40.0]}),
    (2, {"duration": 1.0, "controller.variant": 4}),
    (2, {"duration": 0.3, "controller.variant": 2, "metrics.settling_band": 1e-9}),  # never settles
    (1, {"duration": 0.5, "metrics.settling_band": 100.0}),  # settled from the first step
    (1, {"duration": 0.001}),  # one step
    (1, {"duration": 0.3, "scenario": 3}),  # no compiled loop: simulate_stepwise's trace
])
def test_the_outcome_without_a_trace_is_what_run_summary_reads_from_the_trace(number, overrides):
    config = scenario(number, **overrides)
    assert config.compiled == (config.scenario != 3)
    outcome, summary = simulate_outcome(config), run_summary(simulate(config), config)
    assert outcome.steps == summary["steps"] and not outcome.diverged and summary["diverged"] is None
    assert outcome.settling_time_s == summary["settling_time_s"]
    assert outcome.metrics == summary["metrics"]  # floats compared exactly
    assert outcome.max_abs_applied_torque == summary["max_abs_applied_torque"]
    assert outcome.final_abs_error_rad == summary["final_abs_error_rad"]


def test_a_diverging_run_has_the_step_of_its_trace_and_no_metrics():
    config = build({"duration": 1.0, "tau_max": [1e9, 1e9], "reaching.k3": [1e7, 1e7], **EXPLICIT})
    outcome, trace = simulate_outcome(config), simulate(config)
    assert outcome.diverged and outcome.diverged_step == trace.diverged_step == 4
    assert outcome.metrics is outcome.settling_time_s is outcome.max_abs_applied_torque is None
    summary = run_summary(trace, config)
    assert summary["diverged"]["time_s"] == outcome.diverged_step * config.control_period
