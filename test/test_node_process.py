"""A node process as a terminal user meets it: one INFO line with what it loaded, and Ctrl-C
once it runs ends it quietly with status 0 (Ctrl-C while it imports, through the console script
``ros2 run`` starts: test_ros_conventions.py)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

from fts_control.bringup.processes import graph_environment

pytestmark = pytest.mark.ros  # every test here needs ROS 2

STARTED = {"controller_node": "realtime mode, joints ['joint1', 'joint2'], controller 1",
           "observer_node": "realtime mode, joints ['joint1', 'joint2'], torque from",
           "trajectory_node": "realtime mode, scenario 1, joints ['joint1', 'joint2']",
           "plant_node": "realtime mode, joints ['joint1', 'joint2'], scenario 1"}


SPINNING = 0.5  # s after the start-up line: the node is spinning (see docs/topics.md, "Stopping")


def interrupted(name: str, domain_id: int) -> tuple[int, str]:
    """Start ``name``, send SIGINT (as a terminal's Ctrl-C does) once it has logged its start-up
    line and spun SPINNING seconds."""
    process = subprocess.Popen([sys.executable, "-m", f"fts_control.nodes.{name}"], env=graph_environment(domain_id),
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            head = process.stdout.readline().decode()
            if "[INFO]" in head:
                break
        time.sleep(SPINNING)
        process.send_signal(signal.SIGINT)
        out, _ = process.communicate(timeout=30)
        return process.returncode, head + out.decode(errors="replace")
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


@pytest.mark.parametrize("name", sorted(STARTED))
def test_a_node_logs_what_it_loaded_and_ctrl_c_ends_it_quietly(name, ros_domain_id):
    status, output = interrupted(name, ros_domain_id)
    assert status == 0, output
    assert STARTED[name] in output
    assert "Traceback" not in output and "KeyboardInterrupt" not in output, output
