"""Bring-up without ros2cli or launch: the nodes' command lines (node_commands), their processes
(processes), the in-process rclpy monitor (monitor), the waits (waits), one run (run) and its
summary (summary)."""
