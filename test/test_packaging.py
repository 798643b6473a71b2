"""fts_control is a normal ament_python package: `colcon build` installs what `ros2 run` and
`ros2 launch` look for."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from fts_control.nodes.executables import NODES

pytestmark = pytest.mark.slow  # studies, sweeps or a package build: seconds to minutes each

REPO = Path(__file__).resolve().parent.parent
EXECUTABLES = (*NODES, "fts-control")


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory) -> Path:
    colcon = Path(sys.executable).parent / "colcon"
    if not colcon.exists():
        pytest.skip("colcon is not installed (requirements/python.txt installs it)")
    workspace = tmp_path_factory.mktemp("ws")
    source = workspace / "src" / "fts_control"
    tracked = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True).stdout.split()
    for name in tracked:  # the package as committed, without the venv or build products
        (source / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / name, source / name)
    result = subprocess.run([str(colcon), "build", "--base-paths", "src"], cwd=workspace, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return workspace / "install" / "fts_control"


def test_executables_are_where_ros2_run_looks(colcon_install):
    for name in EXECUTABLES:
        assert os.access(colcon_install / "lib" / "fts_control" / name, os.X_OK), name


def test_package_index_config_and_launch_file_are_installed(colcon_install):
    share = colcon_install / "share"
    assert (share / "ament_index" / "resource_index" / "packages" / "fts_control").is_file()
    assert (share / "fts_control" / "package.xml").is_file()
    assert {p.name for p in (share / "fts_control" / "config").iterdir()} >= {"scenario1.yaml", "scenario2.yaml"}
    launch = share / "fts_control" / "launch" / "fts_control.launch.py"
    compile(launch.read_text(), str(launch), "exec")


def test_the_installed_tool_runs_and_finds_its_config_through_the_ament_index(colcon_install):
    site = next((colcon_install / "lib").glob("python3*/site-packages"))
    env = dict(os.environ, AMENT_PREFIX_PATH=str(colcon_install), PYTHONPATH=str(site))
    code = "from fts_control.config_files import config_directory; print(config_directory())"
    result = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd="/")
    assert result.returncode == 0, result.stderr
    assert Path(result.stdout.strip()) == colcon_install / "share" / "fts_control" / "config"
    result = subprocess.run([str(colcon_install / "lib" / "fts_control" / "fts-control"), "params"], env=env,
                            capture_output=True, text=True, cwd="/")
    assert result.returncode == 0 and "ros__parameters" in result.stdout, result.stderr
