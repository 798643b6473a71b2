"""The pipelined controller (controller.estimate_delay = 1): d_hat one period old, in-process."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fts_control.config_files import scenario_file
from fts_control.core.components import DisturbanceObserver
from fts_control.core.parameters import build, load_parameter_file
from fts_control.analysis.metrics import performance_metrics, settling_time
from fts_control.simulation.loop import TRACE_NAMES, simulate, simulate_stepwise

REPO = Path(__file__).resolve().parent.parent
BAND = 0.01  # rad, metrics.settling_band


def scenario(number: int, delay: int, **overrides):
    values = load_parameter_file(scenario_file(number))
    values.update(overrides)
    values["controller.estimate_delay"] = delay
    return build(values)


@pytest.mark.parametrize("number", [1, 2])
def test_pipelined_compiled_loop_equals_the_node_facing_components_bit_for_bit(number):
    config = scenario(number, 1, duration=1.0)
    compiled, stepwise = simulate(config), simulate_stepwise(config)
    for name in TRACE_NAMES:
        assert np.array_equal(getattr(compiled, name), getattr(stepwise, name)), name


@pytest.mark.parametrize("number", [1, 2])
def test_pipelined_controller_uses_the_estimate_of_the_previous_step(number):
    lockstep, pipelined = simulate(scenario(number, 0, duration=0.1)), simulate(scenario(number, 1, duration=0.1))
    # Steps 0 and 1 see the same states (the torque of step 0 used d_hat_0 = 0 in both runs),
    # so the observer's d_hat_0 and d_hat_1 are the same in both runs.
    for k in (0, 1):
        assert np.array_equal(pipelined.position[k], lockstep.position[k])
        assert np.array_equal(pipelined.velocity[k], lockstep.velocity[k])
    assert np.all(lockstep.disturbance_estimate[0] == 0.0)
    assert np.all(lockstep.disturbance_estimate[1] != 0.0)  # lockstep acts on d_hat_1 at k = 1
    assert np.all(pipelined.disturbance_estimate[0] == 0.0)
    assert np.all(pipelined.disturbance_estimate[1] == 0.0)  # pipelined acts on d_hat_0 = 0
    assert np.array_equal(pipelined.disturbance_estimate[2], lockstep.disturbance_estimate[1])


@pytest.mark.parametrize("number", [1, 2])
def test_the_estimate_used_at_every_step_is_the_observers_estimate_one_period_old(number):
    # An independent observer fed the pipelined run's states and applied torques reproduces
    # d_hat_k; the run must have acted on d_hat_{k-1} at step k, and never on d_hat_k.
    trace = simulate(scenario(number, 1, duration=2.0))
    observer = DisturbanceObserver(scenario(number, 1))
    applied_before = np.zeros(trace.applied_torque.shape[1])
    estimates = np.empty_like(trace.disturbance_estimate)
    for k in range(len(trace.time)):
        estimates[k] = observer.update(trace.position[k], trace.velocity[k], applied_before)
        assert np.array_equal(observer.epsilon3, trace.epsilon3_estimate[k])
        applied_before = trace.applied_torque[k]
    assert np.all(trace.disturbance_estimate[0] == 0.0)
    assert np.array_equal(trace.disturbance_estimate[1:], estimates[:-1])
    assert np.all(np.any(trace.disturbance_estimate[1:] != estimates[1:], axis=1))


def test_pipelined_controller_1_settles_scenario_1_from_1_2_rad_and_stays_within_the_band():
    # Settled by 0.8 s (lockstep's 0.629/0.720 s of docs/study.md plus a 0.08 s margin) and
    # |e| <= 0.01 rad from then to the end of the 10 s run; steady error at most 1e-4 rad.
    lockstep, pipelined = simulate(scenario(1, 0)), simulate(scenario(1, 1))
    assert not pipelined.diverged
    settled = settling_time(pipelined.time, pipelined.error, BAND)
    assert all(t is not None and t <= 0.8 for t in settled), settled
    assert np.max(np.abs(pipelined.error[pipelined.time >= 0.8])) <= BAND
    assert np.max(np.abs(pipelined.error[pipelined.time >= 9.0])) <= 1e-4
    reference = settling_time(lockstep.time, lockstep.error, BAND)
    assert all(p <= r + 0.01 for p, r in zip(settled, reference)), (settled, reference)


@pytest.mark.parametrize("number", [1, 2])
def test_no_torque_the_pipelined_controller_applies_exceeds_tau_max(number):
    config = scenario(number, 1)
    trace = simulate(config)
    assert not trace.diverged
    assert np.all(np.abs(trace.applied_torque) <= config.torque_limit)
    assert np.max(np.abs(trace.command)) > config.torque_limit.max()  # the limit is active


@pytest.mark.slow
def test_simulate_set_estimate_delay_reaches_the_run(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "fts_control.cli", "simulate", "--scenario", "1", "--duration", "0.5",
         "--set", "controller.estimate_delay=1", "--json", str(tmp_path / "run.json")],
        check=False, capture_output=True, text=True, cwd=REPO,
    )
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "run.json").read_text())
    assert summary["parameters"]["controller.estimate_delay"] == 1
    runs = {delay: simulate(scenario(1, delay, duration=0.5)) for delay in (0, 1)}
    metrics = {delay: performance_metrics(run.error, run.applied_torque) for delay, run in runs.items()}
    assert summary["metrics"] == metrics[1]
    assert summary["metrics"] != metrics[0]
