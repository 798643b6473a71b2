"""Each node against its contract: the controller's safety rules, parameter refusal, joint order."""

from __future__ import annotations

import json
import math
import subprocess
import threading
import time

import numpy as np
import pytest

from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout
from trajectory_msgs.msg import JointTrajectory

from fts_control.wire import codecs, topics
from fts_control.nodes import ros_interfaces
from fts_control.nodes.ros_interfaces import message_type, qos_profile
from fts_control.bringup.node_commands import node_command
from fts_control.core.parameters import build

from conftest import wait_for

pytestmark = pytest.mark.ros  # every test here needs ROS 2

JOINTS = ("joint1", "joint2")
TIMEOUT = 60.0  # s; generous: node start-up loads numba kernels
INPUT_TIMEOUT = 0.2  # s: safety.input_timeout of the controller under test
FEED_PERIOD = 0.004  # s between two states of the harness (250 Hz)
ANSWER_TIMEOUT = 5.0  # s for the command that answers a state


def typed_state(names, stamp_ns, position, velocity=None, effort=True) -> JointState:
    """A JointState as a foreign driver publishes it: a message object, serialized by rclpy
    (``effort``: zeros, else none)."""
    n = len(names)
    message = JointState(name=list(names), position=list(position),
                         velocity=list(velocity if velocity is not None else [0.0] * n), effort=[0.0] * n if effort else [])
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp_ns, codecs.NANOSECONDS)
    return message


def typed_stamped(topic: topics.Topic, stamp_ns, rows) -> Float64MultiArray:
    """``topic``'s realtime stamped array for the state stamped ``stamp_ns``, as a message object:
    data[0:2] = [stamp_key, stamp in s], then the rows."""
    dims = [MultiArrayDimension(label=label, size=size, stride=stride)
            for label, size, stride in codecs.stamped_layout(topic, JOINTS)]
    data = [float(codecs.stamp_key(stamp_ns)), stamp_ns / codecs.NANOSECONDS, *np.concatenate(rows).tolist()]
    return Float64MultiArray(layout=MultiArrayLayout(dim=dims, data_offset=codecs.HEADER_LENGTH), data=data)


def hold_goal(position) -> JointTrajectory:
    """A goal to ``position`` 10 ms from now (zero stamp), held after."""
    return ros_interfaces.joint_trajectory_message(JOINTS, 0, [10_000_000], [np.asarray(position, float)])


class Harness:
    """An in-process rclpy node that drives the controller as a foreign driver, observer and
    goal sender would (message objects, wall-clock stamps) and records what it publishes: the
    plain commands, and each output's row of the /controller/state blocks (command, safe)."""

    def __init__(self, domain_id: int, namespace: str = ""):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node("test_harness", namespace=namespace or None, context=self.context)
        self.publishers = {topic.name: self.node.create_publisher(message_type(topic), topic.local, qos_profile(topic.qos))
                           for topic in (topics.JOINT_STATES, topics.DISTURBANCE_ESTIMATE, topics.JOINT_TRAJECTORY)}
        self.commands: list[codecs.StampedArray] = []  # every row of the /controller/state blocks
        self.blocks: list[int] = []  # the rows of each block
        self.plain: list[list[float]] = []
        self.status: dict = {}  # the controller's newest
        self.statuses: dict[str, dict] = {}  # every node's newest, by name
        self.estimates: list[int] = []  # the keys of the estimates heard on /disturbance_estimate
        self.lock = threading.Lock()
        self.state_codec = codecs.ControllerStateCodec(JOINTS)
        self.estimate_codec = codecs.StampedArrayCodec(topics.DISTURBANCE_ESTIMATE, JOINTS, 0.001)
        self.node.create_subscription(message_type(topics.CONTROLLER_STATE), topics.CONTROLLER_STATE.local, self._on_block,
                                      qos_profile(topics.listener_qos(topics.CONTROLLER_STATE)), raw=True)
        self.node.create_subscription(message_type(topics.DISTURBANCE_ESTIMATE), topics.DISTURBANCE_ESTIMATE.local,
                                      lambda raw: self.estimates.append(self.estimate_codec.decode(raw).step),
                                      qos_profile(topics.listener_qos(topics.DISTURBANCE_ESTIMATE)), raw=True)
        self.node.create_subscription(message_type(topics.EFFORT_COMMAND), topics.EFFORT_COMMAND.local,
                                      lambda msg: self.plain.append(list(msg.data)), qos_profile(topics.MONITOR_QOS))
        self.node.create_subscription(message_type(topics.STATUS), topics.STATUS.local, self._on_status, qos_profile(topics.STATUS.qos))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.newest_stamp_ns = 0

    def _on_block(self, raw: bytes) -> None:
        keys, rows = self.state_codec.decode(raw)
        fields = topics.CONTROLLER_STATE.fields
        with self.lock:
            self.blocks.append(len(keys))
            self.commands += [codecs.StampedArray(int(key), float(row[1, 0]), dict(zip(fields, row)))
                              for key, row in zip(keys, rows)]

    def _on_status(self, message) -> None:
        status = json.loads(message.data)
        self.statuses[status["node"]] = status
        if status["node"] == "controller_node":
            self.status = status

    def spin(self, seconds: float = 0.005) -> None:
        """Handle every callback that is ready within ``seconds``."""
        end = time.monotonic() + seconds
        while (remaining := end - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=remaining)

    def publish_raw(self, topic: topics.Topic, message) -> None:
        self.publishers[topic.name].publish(message)

    def stamp(self) -> int:
        """A wall-clock stamp [ns] newer than every one sent so far."""
        self.newest_stamp_ns = max(time.time_ns(), self.newest_stamp_ns + 1000)
        return self.newest_stamp_ns

    def publish_state(self, position=(0.5, 0.5), names=JOINTS, d_hat=(0.0, 0.0), effort=True) -> int:
        """A disturbance estimate for a state stamped now (none if ``d_hat`` is None), then the
        state (with zero efforts, or with none); the stamp [ns]."""
        stamp_ns = self.stamp()
        z = np.zeros(2)
        if d_hat is not None:
            self.publish_raw(topics.DISTURBANCE_ESTIMATE, typed_stamped(topics.DISTURBANCE_ESTIMATE, stamp_ns,
                                                                   [np.array(d_hat, float), z, z]))
        self.publish_raw(topics.JOINT_STATES, typed_state(names, stamp_ns, position, effort=effort))
        return stamp_ns

    def feed(self, seconds: float, **state) -> list[int]:
        """A state every FEED_PERIOD for ``seconds``; their stamps."""
        stamps = []
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            stamps.append(self.publish_state(**state))
            self.spin(FEED_PERIOD)
        return stamps

    def answers(self, since: int = 0) -> list[codecs.StampedArray]:
        with self.lock:
            return self.commands[since:]

    def status_through(self, stamp_ns: int) -> dict:
        """The controller's status once it counts the state stamped ``stamp_ns`` (the newest of a
        feed: a reliable keep-last reader drops the oldest states it holds, never the newest)."""
        assert wait_for(lambda: self.status.get("step", -1) >= codecs.stamp_key(stamp_ns), ANSWER_TIMEOUT, self.spin), \
            self.status
        return dict(self.status)

    def stale_through(self, stamp_ns: int) -> dict:
        """The controller's first status that counts the state stamped ``stamp_ns`` and reports it
        stale (an older status may be stale from an episode before that state)."""
        assert wait_for(lambda: self.status.get("state_stale") is True
                        and self.status.get("step", -1) >= codecs.stamp_key(stamp_ns), 10.0, self.spin), \
            self.status
        return dict(self.status)

    def rows_between(self, before: dict, after: dict, safe: bool | None = False) -> list[codecs.StampedArray]:
        """The /controller/state rows (computed ones; ``safe`` None: all) keyed after the state
        ``before`` reports and up to the one ``after`` reports. /controller/state is lossless
        (reliable, a history of 30 s): once ``after`` is out, every such row is in."""
        assert wait_for(lambda: any(c.step == after["step"] for c in self.answers()), ANSWER_TIMEOUT, self.spin)
        with self.lock:
            return [c for c in self.commands if before["step"] < c.step <= after["step"]
                    and (safe is None or c["safe"][0] == float(safe))]

    def counter(self, name: str) -> int:
        return self.status.get("counters", {}).get(name, 0)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def received(before: dict, after: dict, counter: str = "states") -> int:
    """How many of ``counter`` the controller counted between two of its statuses."""
    return after["counters"].get(counter, 0) - before["counters"].get(counter, 0)


def assert_every_received_state_controlled_once(controller: Harness, before: dict, after: dict, stamps) -> None:
    """What the controller promises whatever DDS delivered (its readers keep the newest 10
    states; a process descheduled for longer loses the older ones, by design): every state it
    received between two statuses is controlled, once, in stamp order, with a command keyed by
    that state's stamp; the newest state fed is among them."""
    rows = controller.rows_between(before, after)
    fed = {codecs.stamp_key(stamp): stamp for stamp in stamps}
    keys = [row.step for row in rows]
    assert len(keys) == received(before, after, "controlled") == received(before, after, "states") > 0
    assert keys == sorted(set(keys)) and set(keys) <= set(fed)  # once each, in order, only states fed
    assert keys[-1] == codecs.stamp_key(stamps[-1])
    assert all(row.time == fed[row.step] / codecs.NANOSECONDS for row in rows)  # data[1]: the stamp in s


@pytest.fixture(scope="module")
def controller(node_launcher, ros_domain_id, tmp_path_factory):
    """One realtime controller_node process for the module, fed by one harness."""
    params = tmp_path_factory.mktemp("params") / "controller.yaml"
    params.write_text(f"/**:\n  ros__parameters:\n    safety.input_timeout: {INPUT_TIMEOUT}\n    safety.stale_action: zero\n")
    process = node_launcher(node_command("controller_node", "realtime", params))
    harness = Harness(ros_domain_id)
    # Until it answers, keep feeding: start-up and discovery take a few seconds.
    assert wait_for(lambda: len(harness.commands) > 0, TIMEOUT, lambda: harness.feed(0.05)), process.log_tail()
    yield harness
    harness.close()


def test_controller_answers_each_state_it_receives_with_one_command_keyed_by_its_stamp(controller):
    before = controller.status_through(controller.feed(0.05)[-1])
    stamps = controller.feed(0.3)
    after = controller.status_through(stamps[-1])
    assert_every_received_state_controlled_once(controller, before, after, stamps)
    assert all(len(p) == 2 for p in controller.plain)


def test_controller_drops_and_counts_nan_wrong_length_and_missing_joint_inputs(controller):
    # its readers are drained up to the newest state: the five messages below fit their depth of 10
    before = controller.status_through(controller.feed(0.05)[-1])
    start = len(controller.commands)
    stamps = [controller.stamp() for _ in range(4)]
    nan_state = typed_state(JOINTS, stamps[0], [math.nan, 0.0])
    short_state = typed_state(JOINTS, stamps[1], [0.0, 0.0], velocity=[0.0])
    missing_joint = typed_state(("joint1", "elbow"), stamps[2], [0.0, 0.0])
    bad_estimate = typed_stamped(topics.DISTURBANCE_ESTIMATE, stamps[3], [np.zeros(2)] * 3)
    bad_estimate.data = list(bad_estimate.data)[:-1]
    for topic, message in ((topics.JOINT_STATES, nan_state), (topics.JOINT_STATES, short_state),
                           (topics.JOINT_STATES, missing_joint), (topics.DISTURBANCE_ESTIMATE, bad_estimate)):
        controller.publish_raw(topic, message)
    after = controller.status_through(controller.publish_state())  # everything before it is in
    assert received(before, after, "invalid") == 4
    later = controller.status_through(controller.feed(0.6)[-1])  # valid inputs: nothing else was counted
    assert received(before, later, "invalid") == 4
    assert not any(c.step in {codecs.stamp_key(stamp) for stamp in stamps[:3]} for c in controller.answers(start))


def test_shuffled_and_extra_joints_are_accepted(controller):
    before = controller.status_through(controller.feed(0.05)[-1])
    stamps = controller.feed(0.3, names=("wrist", "joint2", "joint1"), position=(9.0, 0.5, 0.5))
    after = controller.status_through(stamps[-1])
    assert_every_received_state_controlled_once(controller, before, after, stamps)
    assert received(before, after, "invalid") == 0


def test_no_published_torque_exceeds_tau_max_whatever_arrives(controller):
    tau_max = build({}).torque_limit
    before = controller.status_through(controller.feed(0.05)[-1])
    start, plain_start = len(controller.commands), len(controller.plain)
    stamps = []
    for position, desired, d_hat in (((1e6, -1e6), (0.0, 0.0), (0.0, 0.0)),
                                     ((1e300, -1e300), (-1e300, 1e300), (0.0, 0.0)),
                                     ((3.0, -3.0), (1e12, 1e12), (1e300, -1e300))):
        controller.publish_raw(topics.JOINT_TRAJECTORY, hold_goal(desired))
        stamps += controller.feed(0.1, position=position, d_hat=d_hat)
    controller.publish_raw(topics.JOINT_TRAJECTORY, hold_goal((0.5, 0.5)))
    stamps += controller.feed(0.1)
    after = controller.status_through(stamps[-1])
    published = controller.answers(start)
    # each state received is answered: computed, or the safe command where that was not finite
    answered = {c.step for c in controller.rows_between(before, after, safe=None)}
    assert len(answered) == received(before, after, "states") > 0 and answered <= {codecs.stamp_key(s) for s in stamps}
    assert all(np.all(np.abs(c["command"]) <= tau_max) for c in published)
    assert all(np.all(np.abs(p) <= tau_max) for p in controller.plain[plain_start:])
    assert np.abs(np.array([c["command"] for c in published])).max() == tau_max.max()  # the limit was reached


def test_the_diagnostics_go_out_in_blocks_of_controller_state_block_rows_and_early_with_a_safe_command(controller):
    block = build({}).values["controller.state_block"]
    fed = controller.feed(0.2)
    assert wait_for(lambda: any(c["safe"][0] == 1.0 for c in controller.answers(len(controller.commands) - 1)),
                    10.0, controller.spin)  # the stale episode after it flushed the rows held: a clean start
    before = controller.stale_through(fed[-1])  # no state since: its counters are the episode's
    blocks_from, rows_from, plain_from = len(controller.blocks), len(controller.commands), len(controller.plain)
    stamps = controller.feed(0.5)  # about 125 states, with no pause: no safe command among them
    last = codecs.stamp_key(stamps[-1])  # the watchdog's safe command, keyed to it, follows the last state's row
    assert wait_for(lambda: any(c.step == last and c["safe"][0] == 1.0 for c in controller.answers(rows_from)),
                    ANSWER_TIMEOUT, controller.spin)
    with controller.lock:
        blocks, rows = controller.blocks[blocks_from:], controller.commands[rows_from:]
    stale = next(i for i, row in enumerate(rows) if row["safe"][0] == 0.0)  # the episode before: a block per check
    blocks, rows = blocks[stale:], rows[stale:]
    first_safe = next(i for i, row in enumerate(rows) if row["safe"][0] == 1.0)
    outputs = [row.step for row in rows[:first_safe]]
    after = controller.status_through(stamps[-1])
    # every output, once, in order: one per state it received (its readers may drop the oldest)
    assert len(outputs) == received(before, after, "controlled") == received(before, after, "states")
    assert outputs == sorted(set(outputs)) and set(outputs) <= {codecs.stamp_key(stamp) for stamp in stamps}
    full, rest = divmod(len(outputs), block)
    assert full >= 1  # at least one full block (outputs were at least controller.state_block)
    assert blocks[:full] == [block] * full  # every controller.state_block-th output publishes a full block
    assert blocks[full] == rest + 1  # then the rest, with the first safe command's row
    assert len(controller.plain) - plain_from >= len(outputs)  # while each state got its plain command at once


def test_stale_input_gives_the_safe_command_and_fresh_input_resumes(controller):
    stamps = controller.feed(0.2)
    start = len(controller.commands)
    # Stop feeding: the watchdog must publish the zero-torque safe command, keyed to the last state.
    assert wait_for(lambda: any(c["safe"][0] == 1.0 for c in controller.answers(start)), 10.0, controller.spin)
    before = controller.stale_through(stamps[-1])  # stale: no state since, its counters are the episode's
    safe = [c for c in controller.answers(start) if c["safe"][0] == 1.0]
    assert all(np.all(c["command"] == 0.0) and c.step == codecs.stamp_key(stamps[-1]) for c in safe)
    stale_count = controller.counter("safe_commands")
    assert stale_count > 0
    resumed_from = len(controller.commands)
    stamps = controller.feed(0.3)
    # a status while states still come says fresh (one after the feed may already be stale again)
    assert wait_for(lambda: controller.status.get("state_stale") is False, 10.0,
                    lambda: stamps.extend(controller.feed(0.05))), controller.status
    after = controller.status_through(stamps[-1])
    # Every fresh state received is answered by a computed command again. (A stall of either
    # process longer than the timeout while feeding is a true stale event: its safe command may
    # sit between them, keyed to the last state before the stall.)
    assert_every_received_state_controlled_once(controller, before, after, stamps)
    fed = {codecs.stamp_key(stamp) for stamp in stamps}
    assert all(c.step in fed for c in controller.answers(resumed_from)
               if c["safe"][0] == 1.0 and c.step >= codecs.stamp_key(stamps[0]))
    assert controller.counter("safe_commands") >= stale_count


def test_invalid_parameter_file_makes_the_node_exit_with_one_line(tmp_path, ros_domain_id):
    params = tmp_path / "bad.yaml"
    params.write_text("/**:\n  ros__parameters:\n    tau_max: [-1.0, 200.0]\n")
    command = node_command("plant_node", "lockstep", params)
    result = subprocess.run(command.argv, capture_output=True, text=True, timeout=120,
                            env=__import__("fts_control.bringup.processes", fromlist=["x"]).graph_environment(ros_domain_id))
    assert result.returncode != 0
    lines = [line for line in (result.stdout + result.stderr).splitlines() if line.strip()]
    assert len(lines) == 1, lines
    assert "tau_max" in lines[0] and "[-1.0, 200.0]" in lines[0] and "(0, inf)" in lines[0]


def test_a_late_realtime_tick_steps_the_plant_once_per_missed_period_and_an_early_one_not_at_all(ros_domain_id):
    import rclpy
    from fts_control.nodes.arguments import NodeOptions
    from fts_control.nodes.plant_node import PlantNode

    rclpy.init(domain_id=ros_domain_id)  # the default context, which PlantNode uses
    node = None
    try:
        node = PlantNode(NodeOptions(mode="realtime"))
        node.started_at = 100.0
        node.tick(now=100.0 + 5.5 * node.period)  # the first tick comes 4.5 periods late
        assert node.plant.step_index == 5 and node.counters["caught_up"] == 4
        for _ in range(3):  # missed ticks fired back to back, within the same period: no step
            node.tick(now=100.0 + 5.9 * node.period)
        assert node.plant.step_index == 5 and node.counters["caught_up"] == 4
        node.tick(now=100.0 + 6.1 * node.period)  # the next period has ended: one step
        assert node.plant.step_index == 6 and node.counters["caught_up"] == 4
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def test_the_mujoco_arm_counts_a_pause_only_for_a_tick_that_steps_more_than_arm_pause_periods(ros_domain_id,
                                                                                               monkeypatch):
    """mujoco_arm_node's own ``pauses``, which the benchmark's verdict reads: a tick that steps
    more than ARM_PAUSE_PERIODS periods at once ends a pause (no state for that long); a late
    tick that steps fewer is only caught up. Its clock is set here, not waited for."""
    import rclpy
    from types import SimpleNamespace
    from fts_control.analysis.benchmark_verdict import ARM_PAUSE_PERIODS
    from fts_control.nodes import mujoco_arm_node
    from fts_control.nodes.arguments import NodeOptions

    now = [100.0]
    monkeypatch.setattr(mujoco_arm_node, "time", SimpleNamespace(monotonic=lambda: now[0]))
    rclpy.init(domain_id=ros_domain_id)  # the default context, which the node uses
    node = None
    try:
        node = mujoco_arm_node.MujocoArmNode(NodeOptions(mode="realtime"))

        def tick_in_period(period: int) -> None:
            now[0] = node.started_at + (period + 0.5) / node.rate
            node.tick()

        tick_in_period(1)
        tick_in_period(1 + ARM_PAUSE_PERIODS)  # late by ARM_PAUSE_PERIODS - 1 periods: not a pause
        assert node.periods == 1 + ARM_PAUSE_PERIODS and node.counters["caught_up"] == ARM_PAUSE_PERIODS - 1
        assert node.counters.get("pauses", 0) == 0
        tick_in_period(2 + 2 * ARM_PAUSE_PERIODS)  # ARM_PAUSE_PERIODS + 1 periods at once: a pause
        assert node.counters["pauses"] == 1 and node.status()["counters"]["pauses"] == 1
        assert node.status()["states_published"] == 3
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


HUNG_TEARDOWN = """
import ctypes, sys
import rclpy
from fts_control.nodes.process import tear_down

class HangingNode:
    def destroy_node(self):  # as rcl's node destruction sometimes does after SIGTERM:
        ctypes.PyDLL(None).sleep(60)  # a C call that never returns and holds the GIL

rclpy.init()
tear_down([HangingNode()], timeout=1.0)
sys.exit(7)  # not reached: the alarm ends the process
"""


def test_a_hung_rclpy_teardown_is_cut_short_with_its_stacks_in_the_log_and_reported_as_no_node_error(tmp_path, ros_domain_id):
    import signal
    import sys
    from fts_control.bringup.node_commands import NodeCommand
    from fts_control.bringup.processes import (
        CLEAN_EXITS, TEARDOWN_CUT_SHORT, NodeProcess, exit_failures, graph_environment, teardowns_cut_short,
    )

    process = NodeProcess(NodeCommand("hanging_node", (sys.executable, "-c", HUNG_TEARDOWN)),
                          graph_environment(ros_domain_id), tmp_path)
    started = time.monotonic()
    assert process.process.wait(30) == -signal.SIGALRM == TEARDOWN_CUT_SHORT, process.log_tail()
    assert time.monotonic() - started < 20  # not the 60 s of the hung destroy_node
    process.stop()
    log = process.log_path.read_text()
    assert "most recent call first" in log and "destroy_node" in log, log  # where it hung
    assert TEARDOWN_CUT_SHORT not in CLEAN_EXITS  # not clean: the run lists it apart, and not as a failure
    exit_codes = {"hanging_node": process.process.returncode}
    assert teardowns_cut_short(exit_codes) == ["hanging_node"] and exit_failures(exit_codes) == []


IGNORES_SIGTERM = """
import signal, time
from fts_control.nodes.process import init

init(None)
signal.signal(signal.SIGTERM, signal.SIG_IGN)
print("ready", flush=True)
time.sleep(60)
"""


def test_a_node_that_ignores_sigterm_is_killed_after_writing_its_stacks_to_its_log(tmp_path, ros_domain_id):
    import sys
    from fts_control.bringup.node_commands import NodeCommand
    from fts_control.bringup.processes import NodeProcess, graph_environment

    process = NodeProcess(NodeCommand("stuck_node", (sys.executable, "-c", IGNORES_SIGTERM)),
                          graph_environment(ros_domain_id), tmp_path)
    assert wait_for(lambda: "ready" in process.log_path.read_text(), timeout=30)
    assert process.stop(grace=1.0) == -9
    log = process.log_path.read_text()
    assert "most recent call first" in log and "line 8 in <module>" in log, log  # the time.sleep(60)


def test_priority_puts_the_node_and_its_middleware_threads_under_sched_fifo(tmp_path, ros_domain_id):
    import os
    from fts_control.bringup.node_commands import write_parameter_file
    from fts_control.bringup.processes import EXITS_WITHOUT_ERROR, NodeProcess, graph_environment

    try:  # this process may not be allowed to (no CAP_SYS_NICE): then neither may the node
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except OSError:
        pytest.skip("SCHED_FIFO is not permitted here")
    params = write_parameter_file(build({}), tmp_path / "parameters.yaml")
    process = NodeProcess(node_command("observer_node", "lockstep", params, priority=7),
                          graph_environment(ros_domain_id), tmp_path)
    tasks = f"/proc/{process.process.pid}/task"

    def names() -> dict[int, str]:
        return {int(task): open(f"{tasks}/{task}/comm").read().strip() for task in os.listdir(tasks)}

    try:  # Fast DDS names its threads dds.*: the receive threads of the node's subscriptions
        assert wait_for(lambda: sum(name.startswith("dds.") for name in names().values()) >= 4, timeout=60)
        threads = names()
        policies = {f"{thread} {name}": (os.sched_getscheduler(thread), os.sched_getparam(thread).sched_priority)
                    for thread, name in threads.items()}
        assert set(policies.values()) == {(os.SCHED_FIFO, 7)}, policies
    finally:  # stopped while it may still be building the node: that too is a clean stop
        code = process.stop()
        assert code in EXITS_WITHOUT_ERROR, process.log_tail(20)


@pytest.mark.parametrize("topic", [topics.DESIRED_TRAJECTORY, topics.DISTURBANCE_ESTIMATE, topics.COMMAND_STAMPED,
                                   topics.CONTROLLER_INTERNALS])
def test_a_reader_matched_late_still_gets_what_was_already_sent(ros_domain_id, topic):
    """Matching is not symmetric: a passive listener (bring-up's monitor, the recorder) may be
    matched after the publisher sent its first samples. Every step-stamped topic's publisher is
    transient local, one step per message, so the samples already sent still arrive."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=ros_domain_id)
    try:
        node = rclpy.create_node("late_joiner_test", context=context)
        name = "/late_joiner_test" + topic.name  # the topic's QoS, away from the other tests' nodes
        codec = codecs.StampedArrayCodec(topic, ("joint1", "joint2"), 0.001)
        rows = [np.zeros(2)] * len(topic.fields)
        publisher = node.create_publisher(message_type(topic), name, qos_profile(topic.publisher_qos))
        for step in range(3):
            publisher.publish(codec.encode(step, rows))
        received = []
        node.create_subscription(message_type(topic), name, lambda raw: received.append(codec.decode(raw)),
                                 qos_profile(topics.listener_qos(topic)), raw=True)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        assert wait_for(lambda: len(received) >= 3, timeout=10, step=lambda: executor.spin_once(timeout_sec=0.05))
        assert [sample.step for sample in received] == [0, 1, 2]
    finally:
        rclpy.try_shutdown(context=context)


def test_lockstep_goals_wait_for_the_controller_and_not_for_any_subscriber(node_launcher, ros_domain_id, tmp_path):
    """The first block goes out only once the controller's goal subscription is matched: a
    recorder matched first must not get it alone (the controller would then wait for step 0's
    goal forever)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock

    from fts_control.bringup.node_commands import write_parameter_file

    config = build({})
    params = write_parameter_file(config, tmp_path / "parameters.yaml")
    namespace = "/goal_test"  # away from the module's controller_node
    node_launcher(node_command("trajectory_node", "lockstep", params, namespace=namespace))
    context = Context()
    rclpy.init(context=context, domain_id=ros_domain_id)
    executor = SingleThreadedExecutor(context=context)
    goal_topic = f"{namespace}/{topics.GOAL_TOPIC}"
    try:
        goals: dict[str, list] = {"recorder_like": [], "controller_node": []}
        listener = rclpy.create_node("recorder_like", context=context)
        listening = listener.create_subscription(message_type(topics.JOINT_TRAJECTORY), goal_topic, goals["recorder_like"].append,
                                                 qos_profile(topics.JOINT_TRAJECTORY.qos))
        clock = listener.create_publisher(Clock, namespace + topics.CLOCK.name, qos_profile(topics.CLOCK.qos))
        executor.add_node(listener)

        def tick() -> None:
            clock.publish(Clock())  # step 0, again and again, as a plant waiting for its command
            executor.spin_once(timeout_sec=0.01)

        assert wait_for(lambda: listening.get_publisher_count() >= 1 and clock.get_subscription_count() >= 1, TIMEOUT, tick)
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            tick()
        assert goals["recorder_like"] == []

        controller = rclpy.create_node("controller_node", namespace=namespace, context=context)
        controller.create_subscription(message_type(topics.JOINT_TRAJECTORY), goal_topic, goals["controller_node"].append,
                                       qos_profile(topics.JOINT_TRAJECTORY.qos))
        executor.add_node(controller)
        assert wait_for(lambda: len(goals["controller_node"]) >= 1, TIMEOUT, tick)
        first = goals["controller_node"][0]
        block = config.values["trajectory.block_steps"]
        assert (first.header.stamp.sec, first.header.stamp.nanosec) == (0, 0)
        assert [p.time_from_start.nanosec for p in first.points] == [k * 1_000_000 for k in range(block + 1)]
        assert wait_for(lambda: len(goals["recorder_like"]) >= 1, 5.0, tick)
        assert goals["recorder_like"][0] == first
    finally:
        executor.shutdown()
        context.try_shutdown()


# ---- observer and controller in one process ----------------------------------------------------

def combined_control(node_launcher, ros_domain_id, tmp_path, namespace: str, parameters: str = "",
                     effort: bool = True) -> Harness:
    """observer_controller_node in realtime in ``namespace`` (away from the module's
    controller_node), and a harness there, once the controller answers states (``effort``:
    with zero efforts, else none) fed without estimates."""
    params = tmp_path / "combined.yaml"  # an estimate stays usable while the test waits for a status
    params.write_text(f"/**:\n  ros__parameters:\n    safety.input_timeout: {INPUT_TIMEOUT}\n"
                      f"    safety.estimate_max_age: 10.0\n{parameters}")
    process = node_launcher(node_command("observer_controller_node", "realtime", params, namespace=namespace))
    harness = Harness(ros_domain_id, namespace)
    assert wait_for(lambda: len(harness.commands) > 0, TIMEOUT, lambda: harness.feed(0.05, d_hat=None, effort=effort)), \
        process.log_tail()
    return harness


def test_the_combined_executable_runs_both_nodes_and_the_estimate_travels_on_its_topic(node_launcher, ros_domain_id,
                                                                                       tmp_path):
    harness = combined_control(node_launcher, ros_domain_id, tmp_path, "/combined")
    try:
        assert wait_for(lambda: {"observer_node", "controller_node"} <= set(harness.statuses), TIMEOUT, harness.spin)
        names = {name for name, namespace in harness.node.get_node_names_and_namespaces() if namespace == "/combined"}
        assert {"observer_node", "controller_node"} <= names  # two nodes, from the one process launched
        before = harness.status_through(harness.feed(0.5, d_hat=None)[-1])
        stamps = harness.feed(1.2, d_hat=None)
        after = harness.status_through(stamps[-1])
        assert_every_received_state_controlled_once(harness, before, after, stamps)
        assert received(before, after, "without_estimate") == 0  # every state compensated
        # the observer's estimates, on /disturbance_estimate: of states fed, up to the newest
        newest = codecs.stamp_key(stamps[-1])
        assert wait_for(lambda: newest in harness.estimates, ANSWER_TIMEOUT, harness.spin)
        assert {k for k in harness.estimates if k >= codecs.stamp_key(stamps[0])} <= {codecs.stamp_key(stamp) for stamp in stamps}
        assert harness.status["estimate_available"] is True
    finally:
        harness.close()


def test_the_combined_executable_takes_estimates_from_another_node(node_launcher, ros_domain_id, tmp_path):
    """Its observer needs efforts, which these states lack: it estimates nothing, and the
    controller uses the estimates of another node."""
    harness = combined_control(node_launcher, ros_domain_id, tmp_path, "/combined_external",
                               "    observer.torque_source: effort\n", effort=False)
    try:
        before = harness.status_through(harness.feed(0.5, effort=False)[-1])
        stamps = harness.feed(1.2, effort=False)
        after = harness.status_through(stamps[-1])
        assert_every_received_state_controlled_once(harness, before, after, stamps)
        assert received(before, after, "without_estimate") == 0
        assert harness.statuses["observer_node"]["counters"]["invalid"] > 0  # it refused every state
        assert harness.statuses["observer_node"]["outputs"] == 0
    finally:
        harness.close()


@pytest.mark.parametrize("joints", [1, 2, 7])
def test_the_controller_state_template_gives_the_message_rclpy_serializes_for_the_same_values(joints):
    """~/controller_state goes out as bytes written into a template: they deserialize to the
    message built field by field, stamp, NaN and every array included."""
    from control_msgs.msg import JointTrajectoryControllerState
    from rclpy.serialization import deserialize_message

    from fts_control.nodes.controller_state import ControllerStateTemplate, controller_state_message

    names = [f"joint{i}" for i in range(joints)]
    template = ControllerStateTemplate(names)
    rng = np.random.default_rng(joints)
    for k in range(20):
        state = codecs.JointSample(0, 0.0, rng.normal(size=joints), rng.normal(size=joints), np.zeros(joints),
                                   int(rng.integers(0, 2**31)) * 1_000_000_000 + int(rng.integers(0, 1_000_000_000)))
        reference = tuple(rng.normal(size=joints) for _ in range(3))
        command = rng.normal(size=joints)
        if k == 1:
            reference[0][0] = math.nan
        got = deserialize_message(template.encode(state, reference, command), JointTrajectoryControllerState)
        assert str(got) == str(controller_state_message(names, state, reference, command))
