"""ROS test isolation: localhost discovery, a private domain per test session, no leftover processes.
Without ROS 2 (not installed, or refused with --without-ros) the modules marked ros are left out."""

from __future__ import annotations

import contextlib
import importlib.util
import os
import time
from pathlib import Path
from typing import Callable, Iterator

import pytest

from refuse_ros import refuse_ros

#: The line that marks a whole test module as needing ROS; without ROS such a module is not even imported.
ROS_MODULE = "pytestmark = pytest.mark.ros"

_SESSION = contextlib.ExitStack()
_DOMAIN: dict[str, int] = {}


def pytest_addoption(parser):
    parser.addoption("--without-ros", action="store_true",
                     help='refuse every ROS Python package at import, as on a machine without ROS 2 (use with -m "not ros")')


def ros_importable() -> bool:
    try:
        return importlib.util.find_spec("rclpy") is not None
    except ImportError:  # refused (--without-ros)
        return False


def pytest_configure(config):
    if config.getoption("--without-ros"):
        refuse_ros()
    if ros_importable():
        # Set before anything starts an rclpy context so that every node of this session, in-process
        # or child, stays on this host and in this session's domain: one that no other process holds,
        # reserved by ROS 2's domain_coordinator (a port bound per domain) for the whole session.
        import domain_coordinator

        _DOMAIN["id"] = _SESSION.enter_context(domain_coordinator.domain_id())
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        os.environ["ROS_DOMAIN_ID"] = str(_DOMAIN["id"])


def pytest_unconfigure(config):
    _SESSION.close()


def pytest_ignore_collect(collection_path, config):
    """Without ROS, a module marked ros as a whole is left out (its imports would fail)."""
    if collection_path.match("test_*.py") and not ros_importable() and ROS_MODULE in collection_path.read_text():
        return True
    return None


@pytest.fixture(scope="session")
def ros_domain_id() -> int:
    if "id" not in _DOMAIN:
        pytest.fail("this test needs ROS 2: mark it pytest.mark.ros")
    return _DOMAIN["id"]


@pytest.fixture
def ros_context(ros_domain_id):
    """An rclpy context of the test's own in the session's private domain, shut down after it."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=ros_domain_id)
    yield context
    rclpy.try_shutdown(context=context)


@pytest.fixture(scope="module")
def node_launcher(tmp_path_factory, ros_domain_id) -> Iterator[Callable]:
    """Start node processes (each its own process group); all are stopped at module teardown."""
    from fts_control.bringup.processes import NodeProcess, graph_environment

    log_dir = Path(tmp_path_factory.mktemp("node_logs"))
    started: list[NodeProcess] = []

    def launch(command) -> NodeProcess:
        process = NodeProcess(command, graph_environment(ros_domain_id), log_dir)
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


def write_realtime_recording(path: Path, config, stamps, *, unanswered=(), safe=(), nan_estimate=(), block_states=20):
    """Record ``simulate(config)`` as a realtime run whose k-th state is stamped ``stamps[k]`` [ns],
    as the realtime graph publishes it: the estimate of each state keyed by messages.stamp_key
    of its stamp, the controller's rows in /controller/state blocks of ``block_states``.

    ``unanswered``: states with no controller output; ``safe``: states after whose command the
    watchdog's safe command (zero torque, keyed to the same state) follows, as when the next
    state is late (the block goes out with it, as the controller's watchdog sends it);
    ``nan_estimate``: states whose estimate holds NaN (the codecs refuse it). Returns the
    simulated trace.
    """
    import numpy as np

    from fts_control.core.components import TrajectoryGenerator
    from fts_control.wire.codecs import ControllerStateCodec, JointStateCodec, StampedArrayCodec, stamp_key
    from fts_control.wire.topics import CONTROLLER_STATE, DISTURBANCE_ESTIMATE, JOINT_STATES
    from fts_control.recording.run_recorder import RunRecorder
    from fts_control.simulation.loop import simulate

    trace, names, dt = simulate(config), config.joint_names, config.control_period
    trajectory = TrajectoryGenerator(config)
    state_codec = JointStateCodec(names, dt)
    estimates = StampedArrayCodec(DISTURBANCE_ESTIMATE, names, dt)
    blocks = ControllerStateCodec(names, block_states)
    zeros = np.zeros(len(names))
    with RunRecorder(path, config.values, "realtime") as recorder:
        def publish_block():
            block = blocks.block()
            if block is not None:
                recorder.record(CONTROLLER_STATE.name, block, stamp)

        for k, stamp in enumerate(stamps):
            recorder.record(JOINT_STATES.name, state_codec.encode_at(stamp, trace.position[k], trace.velocity[k], zeros),
                            stamp)
            estimate = np.full(len(names), np.nan) if k in nan_estimate else trace.disturbance_estimate[k]
            key, time = stamp_key(stamp), stamp * 1e-9
            recorder.record(DISTURBANCE_ESTIMATE.name, estimates.encode(key, (estimate, trace.epsilon3_estimate[k], zeros),
                                                                        time=time), stamp)
            if k in unanswered:
                continue
            internals = (trace.command[k], trace.surface[k], trace.eta[k], zeros)
            if blocks.add(key, time, trace.applied_torque[k], False, internals, trajectory.sample(k)):
                publish_block()
            if k in safe:
                blocks.add(key, time, zeros, True, (zeros,) * 4, (zeros,) * 3)
                publish_block()
        publish_block()
    return trace
