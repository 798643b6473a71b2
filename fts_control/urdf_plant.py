"""The plant for any URDF: the true arm (eq 16 with friction) under a held, saturated torque.

:class:`UrdfPlant` lives in :mod:`fts_control.core.components` beside
:class:`~fts_control.core.components.ManipulatorPlant`, which drives it for model 'urdf'; it is
importable from here as well.
"""

from __future__ import annotations

from .core.components import UrdfPlant

__all__ = ["UrdfPlant"]
