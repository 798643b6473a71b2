"""The command-line tool as a user runs it: exit statuses, one-line errors, files written."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from fts_control.commands.params import markdown
from fts_control.exit_codes import EXIT_PARAMETER_ERROR

REPO = Path(__file__).resolve().parent.parent


def fts_control(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fts_control.cli", *args], capture_output=True, text=True, cwd=REPO)


def test_parameter_docs_are_generated_from_the_schema():
    assert (REPO / "docs" / "parameters.md").read_text() == markdown(), "run: fts-control params --markdown > docs/parameters.md"


@pytest.mark.slow
def test_simulate_writes_json_with_the_documented_keys_and_plots(tmp_path):
    result = fts_control("simulate", "--duration", "2", "--json", str(tmp_path / "run.json"), "--plots", str(tmp_path / "plots"))
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "run.json").read_text())
    for key in ("settling_time_s", "metrics", "max_abs_applied_torque", "tau_max", "parameters", "theory_bounds_s"):
        assert key in summary
    assert set(summary["metrics"]) == {"IAE", "AAE", "ECI", "AECI", "AICE"}
    assert all(len(values) == 2 for values in summary["metrics"].values())
    assert all(a <= t for a, t in zip(summary["max_abs_applied_torque"], summary["tau_max"]))
    assert summary["parameters"]["surface.delta"] == 0.3
    for name in ("position", "error", "velocity", "torque", "disturbance", "eta"):
        assert (tmp_path / "plots" / f"{name}.png").stat().st_size > 1000


def test_simulate_overrides_reach_the_run(tmp_path):
    result = fts_control("simulate", "--scenario", "2", "--controller", "4", "--no-compensator", "--q0", "0.5", "0.5",
                         "--tau-max", "inf", "--duration", "0.5", "--set", "reaching.boundary_layer=0.05", "--json", str(tmp_path / "r.json"))
    assert result.returncode == 0, result.stderr
    p = json.loads((tmp_path / "r.json").read_text())["parameters"]
    assert (p["scenario"], p["controller.variant"], p["compensator.enabled"]) == (2, 4, False)
    assert p["initial_position"] == [0.5, 0.5] and p["reaching.boundary_layer"] == 0.05
    assert p["compensator.k4"] == [2.0, 2.0]  # from config/scenario2.yaml


def test_invalid_parameter_is_one_line_naming_it_and_exits_2():
    result = fts_control("simulate", "--set", "observer.a2=1.5")
    assert result.returncode == EXIT_PARAMETER_ERROR == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "'observer.a2'" in lines[0] and "1.5" in lines[0] and "(0, 1)" in lines[0]


def test_bad_parameter_file_is_refused(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("controller_node:\n  not_ros_parameters: {}\n")
    result = fts_control("simulate", "--params", str(path))
    assert result.returncode == EXIT_PARAMETER_ERROR and "ros__parameters" in result.stderr


def test_diverging_run_is_reported_not_printed_as_numbers(tmp_path):
    # the paper's explicit reaching law with K1 = K2 = 200 at 10 ms overshoots further every period
    result = fts_control("simulate", "--set", "control_period=0.01", "--set", "discretization=explicit",
                         "--set", "reaching.k1=200", "--set", "reaching.k2=200", "--duration", "20", "--tau-max", "inf",
                         "--json", str(tmp_path / "d.json"))
    assert result.returncode == 3
    assert "DIVERGED at step" in result.stdout
    summary = json.loads((tmp_path / "d.json").read_text())
    assert summary["metrics"] is None and summary["diverged"]["time_s"] > 0
