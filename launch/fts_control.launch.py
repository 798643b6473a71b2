"""Launch the fts_control graph on a full ROS 2 Jazzy install (what `fts-control bringup` does here).

    ros2 launch fts_control fts_control.launch.py params:=/path/to/params.yaml mode:=realtime
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

NODES = ("plant_node", "trajectory_node", "observer_node", "controller_node")


def generate_launch_description() -> LaunchDescription:
    params = LaunchConfiguration("params")
    mode = LaunchConfiguration("mode")
    arguments = [
        DeclareLaunchArgument(
            "params",
            default_value=PathJoinSubstitution([FindPackageShare("fts_control"), "config", "scenario1.yaml"]),
            description="ROS 2 params YAML for every node",
        ),
        DeclareLaunchArgument("mode", default_value="lockstep", choices=["lockstep", "realtime"],
                              description="lockstep (simulation time) or realtime (1 kHz wall clock)"),
    ]
    nodes = [
        Node(package="fts_control", executable=name, name=name, output="screen",
             parameters=[params], arguments=["--mode", mode])
        for name in NODES
    ]
    return LaunchDescription(arguments + nodes)
