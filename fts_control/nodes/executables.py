"""The package's executables by role: the one list that setup.py, bring-up and the launch file
read (no imports, so setup.py and a launch file can load it without the package's dependencies)."""

#: The arms bring-up and the launch file can start (``--plant`` / ``plant:=``); ``none``: a driver.
ARM_NODES = {"sim": "plant_node", "mujoco": "mujoco_arm_node"}
#: What runs beside any arm: goals, the observer, the controller.
CONTROL_NODES = ("trajectory_node", "observer_node", "controller_node")
#: Executables that run several of the nodes above in one process, by the nodes they run:
#: observer and controller on one executor (bring-up's ``--combined-control``, the launch
#: file's ``combined_control:=true``).
COMBINED_NODES = {"observer_controller_node": ("observer_node", "controller_node")}
#: Listeners and tools.
TOOL_NODES = ("recorder_node", "replay_node", "foxglove_node")
NODES = (*ARM_NODES.values(), *CONTROL_NODES, *COMBINED_NODES, *TOOL_NODES)
