"""The offline tools need no ROS: with rclpy (and every ROS Python package) unimportable,
`fts-control simulate` writes a recording's run, `analyze` reads it, `recover` rewrites it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

#: Runs fts-control with every ROS Python package refused at import.
WITHOUT_ROS = f"""
import sys
sys.path.insert(0, {str(Path(__file__).parent)!r})
from refuse_ros import refuse_ros
refuse_ros()
from fts_control.cli import main
sys.exit(main(sys.argv[1:]))
"""


def fts_control(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", WITHOUT_ROS, *args], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """A lockstep run's recording, written by the package's ROS-free writer."""
    from fts_control.core.parameters import build
    from fts_control.recording.run_log import write_lockstep_log
    from fts_control.simulation.loop import simulate

    config = build({"duration": 0.2})
    path = tmp_path_factory.mktemp("without_ros") / "run.mcap"
    write_lockstep_log(path, simulate(config), config)
    return path, config


def test_the_refusal_works():
    result = subprocess.run([sys.executable, "-c", WITHOUT_ROS.replace("from fts_control.cli import main", "import rclpy")],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode != 0 and "ROS is not importable in this test" in result.stderr


def test_analyze_reads_a_recording_without_ros(recording, tmp_path):
    path, config = recording
    result = fts_control("analyze", str(path), "--json", str(tmp_path / "summary.json"))
    assert result.returncode == 0, result.stderr[-2000:]
    assert json.loads((tmp_path / "summary.json").read_text())["steps"] == config.steps


def test_recover_rewrites_a_recording_without_ros(recording, tmp_path):
    path, config = recording
    result = fts_control("recover", str(path), str(tmp_path / "recovered.mcap"))
    assert result.returncode == 0, result.stderr[-2000:]
    analysed = fts_control("analyze", str(tmp_path / "recovered.mcap"), "--json", str(tmp_path / "summary.json"))
    assert analysed.returncode == 0, analysed.stderr[-2000:]
    assert json.loads((tmp_path / "summary.json").read_text())["steps"] == config.steps


def test_simulate_runs_without_ros(tmp_path):
    result = fts_control("simulate", "--duration", "0.1", "--json", str(tmp_path / "run.json"))
    assert result.returncode == 0, result.stderr[-2000:]
    assert json.loads((tmp_path / "run.json").read_text())["steps"] == 100
