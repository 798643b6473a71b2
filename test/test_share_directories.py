"""One share-directory search serves a URDF's package:// path, the message definitions of a
recording and fts_control's parameter files: AMENT_PREFIX_PATH's prefixes first, in their order,
then this Python's, and core imports nothing of ROS for it."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from fts_control import config_files
from fts_control.core.share_directories import install_prefixes, share_directories
from fts_control.core.urdf_model import UrdfError, resolve_path
from fts_control.recording.errors import MessageDefinitionError
from fts_control.recording.message_definitions import MessageDefinitionSource


def install(prefix: Path, package: str, files: dict[str, str]) -> Path:
    """A package's share directory under ``prefix`` holding ``files`` (relative path: text)."""
    share = prefix / "share" / package
    for relative, text in files.items():
        (share / relative).parent.mkdir(parents=True, exist_ok=True)
        (share / relative).write_text(text)
    return share


@pytest.fixture
def overlay(tmp_path, monkeypatch):
    """Two prefixes on AMENT_PREFIX_PATH (an overlay before its underlay) and one without any package."""
    prefixes = [tmp_path / "overlay", tmp_path / "empty", tmp_path / "underlay"]
    for prefix in prefixes:
        prefix.mkdir()
    monkeypatch.setenv("AMENT_PREFIX_PATH", os.pathsep.join(str(prefix) for prefix in prefixes))
    return prefixes


def test_ament_prefixes_come_first_in_their_order_then_this_pythons(overlay):
    prefixes = install_prefixes()
    assert prefixes[:3] == overlay
    assert Path(sys.prefix) in prefixes[3:] and len(set(prefixes)) == len(prefixes)


def test_a_package_has_a_share_directory_only_where_it_is_installed(overlay):
    over, _, under = overlay
    install(over, "demo_robot", {"urdf/arm.urdf": "<robot/>"})
    install(under, "demo_robot", {"urdf/arm.urdf": "<robot/>", "urdf/old.urdf": "<robot/>"})
    assert share_directories("demo_robot") == [over / "share" / "demo_robot", under / "share" / "demo_robot"]
    assert share_directories("demo_robot", [under]) == [under / "share" / "demo_robot"]
    assert share_directories("not_installed") == []


def test_package_urls_take_the_first_share_directory_that_holds_the_file(overlay):
    over, _, under = overlay
    install(over, "demo_robot", {"urdf/arm.urdf": "<robot/>"})
    install(under, "demo_robot", {"urdf/arm.urdf": "<robot/>", "urdf/old.urdf": "<robot/>"})
    assert resolve_path("package://demo_robot/urdf/arm.urdf") == over / "share" / "demo_robot" / "urdf" / "arm.urdf"
    assert resolve_path("package://demo_robot/urdf/old.urdf") == under / "share" / "demo_robot" / "urdf" / "old.urdf"
    with pytest.raises(UrdfError, match=r"no share directory of package 'demo_robot' holds 'urdf/none.urdf' "
                                        rf"\(looked in {over / 'share' / 'demo_robot'}, "):
        resolve_path("package://demo_robot/urdf/none.urdf")
    with pytest.raises(UrdfError, match=rf"package 'not_installed' has no share directory \(looked under {over}, "):
        resolve_path("package://not_installed/arm.urdf")


def test_message_definitions_are_read_from_the_first_share_directory_of_the_package(tmp_path):
    first, second = tmp_path / "first", tmp_path / "second"
    install(first, "demo_msgs", {"msg/Sample.msg": "float64 value\n"})
    install(second, "demo_msgs", {"msg/Sample.msg": "int32 value\n"})
    source = MessageDefinitionSource([tmp_path / "none", first, second])
    assert source.definition("demo_msgs/msg/Sample").text == "float64 value\n"
    with pytest.raises(MessageDefinitionError, match="Package 'other_msgs' .* has no share directory under"):
        MessageDefinitionSource([first, second]).definition("other_msgs/msg/Sample")


def test_an_installed_fts_control_finds_its_config_in_its_share_directory(overlay, tmp_path, monkeypatch):
    _, _, under = overlay
    config = install(under, "fts_control", {"config/scenario1.yaml": "/**: {ros__parameters: {}}\n"}) / "config"
    monkeypatch.setattr(config_files, "__file__", str(tmp_path / "site-packages" / "fts_control" / "config_files.py"))
    assert config_files.config_directory() == config


@pytest.mark.ros
def test_the_search_agrees_with_the_ament_index(monkeypatch):
    packages = pytest.importorskip("ament_index_python.packages")
    monkeypatch.setenv("AMENT_PREFIX_PATH", os.environ.get("AMENT_PREFIX_PATH") or sys.prefix)
    assert share_directories("sensor_msgs")[0] == Path(packages.get_package_share_directory("sensor_msgs"))


def test_the_search_imports_nothing_of_ros():
    code = ("import sys; from fts_control.core.share_directories import share_directories; share_directories('x'); "
            "print(sorted(m for m in sys.modules if m.partition('.')[0] in ('ament_index_python', 'rclpy')))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and result.stdout.strip() == "[]", result.stderr
