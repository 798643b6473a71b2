"""Bring-up without ros2cli or launch: node processes, a monitor, waits and the run's summary."""
