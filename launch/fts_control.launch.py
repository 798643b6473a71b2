"""Launch the fts_control graph on a full ROS 2 Jazzy install (what `fts-control bringup` does here).

    ros2 launch fts_control fts_control.launch.py                                  # lockstep simulation
    ros2 launch fts_control fts_control.launch.py mode:=realtime plant:=mujoco     # the MuJoCo arm, wall clock
    ros2 launch fts_control fts_control.launch.py mode:=realtime plant:=none params:=/path/to/arm.yaml
        # a real arm: its ros2_control driver publishes /joint_states and takes /effort_controller/commands
    ros2 launch fts_control fts_control.launch.py record:=run.mcap priority:=50
    ros2 launch fts_control fts_control.launch.py mode:=realtime plant:=mujoco combined_control:=true
        # observer and controller as two nodes of one process (observer_controller_node)

With the package's plant (plant:=sim) the launch ends when the plant's run is done; the recorder
closes its file on that shutdown. Any other arm runs until Ctrl-C. A node that exits with a
non-zero status (a recorder that cannot create its file, a parameter error) ends the whole
launch with status 1 and one line naming it and its status, since the graph cannot go on
without it (the plant would wait for its listeners for ever): its exit handler raises
:class:`NodeExited`, which launch (Jazzy, ``LaunchService.run_async``) logs as ``Caught
exception in launch (see debug for traceback): controller_node exited with status 2 ...``
before it shuts every other process down and returns 1.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, LogInfo, RegisterEventHandler
from launch.conditions import IfCondition, UnlessCondition
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from fts_control.nodes.executables import ARM_NODES, COMBINED_NODES, CONTROL_NODES


class NodeExited(RuntimeError):
    """A node the graph needs exited with a non-zero status: the launch ends with status 1."""


def shut_down_on_exit(node: Node, name: str, finished: str | None = None) -> RegisterEventHandler:
    """End the launch when ``name`` exits with a non-zero status (with status 1), or, with
    ``finished`` (the reason), when it exits at all (a requested shutdown, status 0); an exit
    during the launch's own shutdown changes nothing."""
    def on_exit(event, context):
        if context.is_shutdown:
            return None
        if event.returncode != 0:
            raise NodeExited(f"{name} exited with status {event.returncode}: the graph cannot go on without it "
                             "(its log above says why)")
        if finished is None:
            return None
        return [LogInfo(msg=finished), EmitEvent(event=Shutdown(reason=finished))]

    return RegisterEventHandler(OnProcessExit(target_action=node, on_exit=on_exit))


def generate_launch_description() -> LaunchDescription:
    params, mode, plant = LaunchConfiguration("params"), LaunchConfiguration("mode"), LaunchConfiguration("plant")
    record, priority = LaunchConfiguration("record"), LaunchConfiguration("priority")
    combined = LaunchConfiguration("combined_control")
    arguments = [
        DeclareLaunchArgument(
            "params",
            default_value=PathJoinSubstitution([FindPackageShare("fts_control"), "config", "scenario1.yaml"]),
            description="ROS 2 params YAML for every node",
        ),
        DeclareLaunchArgument("mode", default_value="lockstep", choices=["lockstep", "realtime"],
                              description="lockstep (deterministic simulation) or realtime (the node's clock, hardware)"),
        DeclareLaunchArgument("plant", default_value="sim", choices=[*ARM_NODES, "none"],
                              description="the arm: the package's plant_node, mujoco_arm_node, or none (a driver)"),
        DeclareLaunchArgument("record", default_value="", description="MCAP file to record the run to (empty: no recording)"),
        DeclareLaunchArgument("priority", default_value="0",
                              description="SCHED_FIFO priority of the nodes, 1-99 (0: the default scheduler)"),
        DeclareLaunchArgument("combined_control", default_value="false", choices=["false", "true"],
                              description="true: the observer and the controller as two nodes of one process"),
    ]
    recording = IfCondition(PythonExpression(["'", record, "' != ''"]))
    # bringup.state_listeners: the plant starts once observer and controller (and, in realtime,
    # the trajectory node; and the recorder) subscribe to /joint_states.
    subscribers = PythonExpression(["str(2 + ('", mode, "' == 'realtime') + ('", record, "' != ''))"])
    (executable, together), = COMBINED_NODES.items()
    control = {
        name: Node(package="fts_control", executable=name, name=name, output="screen", parameters=[params],
                   arguments=["--mode", mode, "--priority", priority],
                   condition=UnlessCondition(combined) if name in together else None)
        for name in CONTROL_NODES
    }
    # no name: a node-name remapping would rename both of its nodes
    control[executable] = Node(package="fts_control", executable=executable, output="screen", parameters=[params],
                               arguments=["--mode", mode, "--priority", priority], condition=IfCondition(combined))
    arms = {
        key: Node(package="fts_control", executable=executable, name=executable, output="screen", parameters=[params],
                  arguments=["--mode", mode, "--priority", priority]
                  + (["--subscribers", subscribers, "--exit-when-done"] if key == "sim" else []),
                  condition=IfCondition(PythonExpression(["'", plant, f"' == '{key}'"])))
        for key, executable in ARM_NODES.items()
    }
    recorder = Node(package="fts_control", executable="recorder_node", name="recorder_node", output="screen",
                    parameters=[params], arguments=["--output", record, "--mode", mode], condition=recording)
    needed = {**control, **{ARM_NODES[key]: node for key, node in arms.items()}, "recorder_node": recorder}
    exits = [shut_down_on_exit(node, name, f"{name} finished its run" if node is arms["sim"] else None)
             for name, node in needed.items()]
    return LaunchDescription(arguments + list(needed.values()) + exits)
