"""Claims of the study and of the two options beyond the paper (docs/study.md)."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fts_control.analysis.study import CHATTERING_OPTION, SATURATION_OPTION
from fts_control.config_files import scenario_file
from fts_control.core.parameters import PARAMETERS, build, load_parameter_file
from fts_control.metrics import absolute_input_chattering_error, settling_time
from fts_control.simulation import simulate
from fts_control.theory import fixed_time_bounds

BAND = 0.01
ROOT = Path(__file__).resolve().parent.parent


def run(scenario: int, **overrides):
    values = load_parameter_file(scenario_file(scenario))
    values.update(overrides)
    config = build(values)
    return config, simulate(config)


def test_the_options_are_off_by_default_so_the_papers_scheme_is_the_default():
    assert PARAMETERS["reaching.boundary_layer"].default == 0.0
    assert math.isinf(PARAMETERS["surface.velocity_limit"].default)


@pytest.fixture(scope="module")
def scenario2_runs():
    """Scenario 2, 5 s: controller 1, controller 2, controller 1 with the chattering option."""
    common = {"duration": 5.0}
    return {
        "c1": run(2, **common, **{"controller.variant": 1})[1],
        "c2": run(2, **common, **{"controller.variant": 2})[1],
        "option": run(2, **common, **{"controller.variant": 1}, **CHATTERING_OPTION)[1],
    }


def test_the_chattering_option_cuts_aice_by_88_and_53_percent_against_controller_2(scenario2_runs):
    option = absolute_input_chattering_error(scenario2_runs["option"].applied_torque)
    reference = absolute_input_chattering_error(scenario2_runs["c2"].applied_torque)
    cut = 1.0 - option / reference
    assert cut[0] >= 0.88 and cut[1] >= 0.53


def test_the_chattering_option_settles_within_10_percent_of_controller_1_with_steady_error_below_1e_3(scenario2_runs):
    option, c1 = scenario2_runs["option"], scenario2_runs["c1"]
    assert not option.diverged
    for mine, reference in zip(settling_time(option.time, option.error, BAND), settling_time(c1.time, c1.error, BAND)):
        assert mine is not None and reference is not None and mine <= 1.1 * reference
    assert np.max(np.abs(option.error[option.time >= option.time[-1] - 1.0])) < 1e-3


def test_from_80_80_rad_the_papers_controller_1_does_not_settle_in_10_s_at_the_default_tau_max():
    config, trace = run(1, **{"controller.variant": 1, "initial_position": [80.0, 80.0]})
    assert list(config.torque_limit) == [200.0, 200.0]
    assert not trace.diverged
    assert settling_time(trace.time, trace.error, BAND) == [None, None]
    assert np.max(np.abs(trace.command)) > 1e6  # the paper's gains command ~1e6 N m


def test_from_80_80_rad_the_saturation_option_settles_within_tau_max_and_the_theorem_3_bound():
    config, trace = run(1, **{"controller.variant": 1, "initial_position": [80.0, 80.0]}, **SATURATION_OPTION)
    assert not trace.diverged
    settled = settling_time(trace.time, trace.error, BAND)
    assert all(t is not None and t < 8.0 for t in settled)
    assert np.all(np.abs(trace.applied_torque) <= config.torque_limit)
    assert max(settled) <= fixed_time_bounds(config).total_to_band


def test_the_saturation_option_leaves_the_start_from_1_2_rad_as_the_paper():
    paper = run(1, **{"duration": 3.0})[1]
    option = run(1, **{"duration": 3.0}, **SATURATION_OPTION)[1]
    assert settling_time(option.time, option.error, BAND) == settling_time(paper.time, paper.error, BAND)


def test_study_quick_writes_the_report_and_the_figures(tmp_path):
    out = tmp_path / "study"
    done = subprocess.run([sys.executable, "-m", "fts_control.cli", "study", "--out", str(out), "--quick"],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    report = (out / "report.md").read_text()
    assert "88.219" in report and "tau_max" in report and "Chattering option" in report
    pngs = sorted(out.glob("*.png"))
    assert len(pngs) >= 15 and all(p.stat().st_size > 1000 for p in pngs)
    assert "runs" in done.stderr  # the progress bar
