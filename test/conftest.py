"""ROS test isolation: localhost discovery, a private domain per test session, no leftover processes."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Callable, Iterator

import pytest

# Set before anything imports rclpy so that every node of this session, in-process or child,
# stays on this host and in this session's domain.
TEST_DOMAIN_ID = os.getpid() % 100 + 1
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_DOMAIN_ID"] = str(TEST_DOMAIN_ID)


@pytest.fixture(scope="session")
def ros_domain_id() -> int:
    return TEST_DOMAIN_ID


@pytest.fixture(scope="module")
def node_launcher(tmp_path_factory) -> Iterator[Callable]:
    """Start node processes (each its own process group); all are stopped at module teardown."""
    from fts_control.bringup import NodeProcess, graph_environment

    log_dir = Path(tmp_path_factory.mktemp("node_logs"))
    started: list[NodeProcess] = []

    def launch(command) -> NodeProcess:
        process = NodeProcess(command, graph_environment(TEST_DOMAIN_ID), log_dir)
        started.append(process)
        return process

    yield launch
    for process in started:
        process.stop()


def wait_for(condition: Callable[[], bool], timeout: float, step: Callable[[], None] | None = None) -> bool:
    """Poll ``condition`` (running ``step`` between polls) until it holds or ``timeout`` passes."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        if step is not None:
            step()
        else:
            time.sleep(0.01)
    return condition()
