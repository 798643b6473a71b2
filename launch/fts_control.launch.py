"""Launch the fts_control graph on a full ROS 2 Jazzy install (what `fts-control bringup` does here).

    ros2 launch fts_control fts_control.launch.py params:=/path/to/params.yaml mode:=realtime record:=run.mcap
    ros2 launch fts_control fts_control.launch.py mode:=realtime priority:=50   # SCHED_FIFO nodes
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import LaunchConfigurationNotEquals
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

NODES = ("plant_node", "trajectory_node", "observer_node", "controller_node")


def generate_launch_description() -> LaunchDescription:
    params = LaunchConfiguration("params")
    mode = LaunchConfiguration("mode")
    record = LaunchConfiguration("record")
    priority = LaunchConfiguration("priority")
    arguments = [
        DeclareLaunchArgument(
            "params",
            default_value=PathJoinSubstitution([FindPackageShare("fts_control"), "config", "scenario1.yaml"]),
            description="ROS 2 params YAML for every node",
        ),
        DeclareLaunchArgument("mode", default_value="lockstep", choices=["lockstep", "realtime"],
                              description="lockstep (simulation time) or realtime (1 kHz wall clock)"),
        DeclareLaunchArgument("record", default_value="", description="MCAP file to record the run to (empty: no recording)"),
        DeclareLaunchArgument("priority", default_value="0",
                              description="SCHED_FIFO priority of the four nodes, 1-99 (0: the default scheduler)"),
    ]
    # The plant starts once every listener of /joint_states is there: observer and controller, + the recorder.
    subscribers = PythonExpression(["'3' if '", record, "' else '2'"])
    nodes = [
        Node(package="fts_control", executable=name, name=name, output="screen", parameters=[params],
             arguments=["--mode", mode, "--priority", priority]
             + (["--subscribers", subscribers] if name == "plant_node" else []))
        for name in NODES
    ]
    recorder = Node(package="fts_control", executable="recorder_node", name="recorder_node", output="screen",
                    parameters=[params], arguments=["--output", record, "--mode", mode],
                    condition=LaunchConfigurationNotEquals("record", ""))
    return LaunchDescription(arguments + nodes + [recorder])
