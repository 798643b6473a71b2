"""Every ROS Python package refused at import, as on a machine without ROS 2: what
``pytest -m "not ros" --without-ros`` and test_without_ros.py's child processes run under."""

from __future__ import annotations

import importlib.abc
import sys

#: The top-level names of the ROS 2 Python packages fts_control and its tests can import.
ROS = {"rclpy", "rosidl_runtime_py", "rpyutils", "sensor_msgs", "std_msgs", "trajectory_msgs", "builtin_interfaces",
       "rosgraph_msgs", "rcl_interfaces", "control_msgs", "action_msgs", "ament_index_python", "domain_coordinator"}


class RefuseRos(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.partition(".")[0] in ROS:
            raise ImportError(f"{name}: ROS is not importable in this test")


def refuse_ros() -> None:
    """From now on, importing a ROS package in this process raises ImportError."""
    sys.meta_path.insert(0, RefuseRos())
