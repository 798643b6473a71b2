"""Where the packaged parameter files are: the source tree, a pip prefix, or a ROS share dir."""

from __future__ import annotations

import sys
from pathlib import Path


def config_directory() -> Path:
    """The directory holding scenario1.yaml, scenario2.yaml, ... for this installation."""
    candidates = [
        Path(__file__).resolve().parent.parent / "config",  # source checkout / editable install
        Path(sys.prefix) / "share" / "fts_control" / "config",  # pip install
    ]
    try:
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory("fts_control")) / "config")
    except Exception:  # not a ROS install, or the package is not in the ament index
        pass
    for candidate in candidates:
        if (candidate / "scenario1.yaml").is_file():
            return candidate
    raise FileNotFoundError(f"no fts_control config directory among {[str(c) for c in candidates]}")


def scenario_file(scenario: int) -> Path:
    return config_directory() / f"scenario{scenario}.yaml"
