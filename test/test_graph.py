"""The node graph is the paper's controller: a lockstep run of the four real processes equals
the in-process simulation in every sample."""

from __future__ import annotations

import numpy as np
import pytest

from fts_control.bringup import config_for, run_graph, summarize
from fts_control.simulation import simulate

DURATION = 1.0  # s of simulated time: 1000 steps


@pytest.fixture(scope="module")
def lockstep_run(ros_domain_id, tmp_path_factory):
    config = config_for(None, DURATION)
    run = run_graph(config, "lockstep", domain_id=ros_domain_id, log_dir=tmp_path_factory.mktemp("graph_logs"))
    yield run, simulate(config)
    run.monitor.close()


def test_lockstep_graph_runs_every_step_and_exits_cleanly(lockstep_run):
    run, _ = lockstep_run
    assert run.ok, run.failures
    summary = summarize(run)
    assert summary["steps"] == run.config.steps
    assert summary["samples_missing"] == 0
    assert summary["safe_commands"] == 0


def test_lockstep_graph_equals_simulate_in_every_sample(lockstep_run):
    run, trace = lockstep_run
    steps = run.config.steps
    monitor = run.monitor
    assert np.max(np.abs(monitor.position[:steps] - trace.position)) <= 1e-9
    assert np.max(np.abs(monitor.velocity[:steps] - trace.velocity)) <= 1e-9
    assert np.max(np.abs(monitor.command[:steps] - trace.applied_torque)) <= 1e-9
    assert np.max(np.abs(monitor.disturbance_estimate[:steps] - trace.disturbance_estimate)) <= 1e-9
    assert np.max(np.abs(monitor.desired_position[:steps] - trace.desired_position)) <= 1e-9


def test_no_published_torque_exceeds_tau_max(lockstep_run):
    run, _ = lockstep_run
    assert np.all(np.abs(run.monitor.command[: run.config.steps]) <= run.config.torque_limit)
