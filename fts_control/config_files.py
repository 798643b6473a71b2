"""Where the packaged parameter files are: the source tree, or fts_control's share directory (a
colcon install on AMENT_PREFIX_PATH, a pip prefix)."""

from __future__ import annotations

from pathlib import Path

from .core.share_directories import share_directories


def config_directory() -> Path:
    """The directory holding scenario1.yaml, scenario2.yaml, ... for this installation."""
    candidates = [
        Path(__file__).resolve().parent.parent / "config",  # source checkout / editable install
        *(share / "config" for share in share_directories("fts_control")),  # colcon or pip install
    ]
    for candidate in candidates:
        if (candidate / "scenario1.yaml").is_file():
            return candidate
    raise FileNotFoundError(f"no fts_control config directory among {[str(c) for c in candidates]}")


def scenario_file(scenario: int) -> Path:
    return config_directory() / f"scenario{scenario}.yaml"
