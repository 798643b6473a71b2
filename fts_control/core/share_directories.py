"""Where an installed package's share directory is: one search for the URDF of a
``package://PACKAGE/PATH``, for the message definitions a recording stores and for fts_control's
own parameter files.

A package's share directory is PREFIX/share/PACKAGE under an install prefix, searched in this
order: each prefix of AMENT_PREFIX_PATH (a ROS install or a sourced colcon workspace; the prefixes
ament_index_python searches, read here from the environment so that core imports nothing of ROS),
this Python's prefixes (pip's data files and the PyPI ROS wheels, which set no AMENT_PREFIX_PATH),
and the cmeel prefix of its site-packages (Pinocchio's and example-robot-data's wheels).
"""

from __future__ import annotations

import os
import sys
import sysconfig
from collections.abc import Sequence
from pathlib import Path


def install_prefixes() -> list[Path]:
    """The install prefixes, in search order, each once: AMENT_PREFIX_PATH's, this Python's data
    prefix and ``sys.prefix``, its site-packages' ``cmeel.prefix``."""
    ament = [Path(prefix) for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if prefix]
    paths = sysconfig.get_paths()
    python = [Path(paths["data"]), Path(sys.prefix), Path(paths["purelib"]) / "cmeel.prefix"]
    return list(dict.fromkeys(ament + python))


def share_directories(package: str, prefixes: Sequence[Path] | None = None) -> list[Path]:
    """``package``'s share directories, in search order: PREFIX/share/PACKAGE for each of
    ``prefixes`` (default :func:`install_prefixes`) where that is a directory; [] if none is."""
    searched = install_prefixes() if prefixes is None else prefixes
    return [Path(prefix) / "share" / package for prefix in searched if (Path(prefix) / "share" / package).is_dir()]
