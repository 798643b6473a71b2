"""foxglove_node serves the graph's topics to a Foxglove WebSocket client, decoded by joint and
field name, throttled, and stops cleanly; config/foxglove_layout.json plots only what it serves."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import struct
import sys
import time
from contextlib import ExitStack
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("foxglove")
websockets_client = pytest.importorskip("websockets.sync.client")

from fts_control.bringup.node_commands import NodeCommand  # noqa: E402
from fts_control.core.parameters import build  # noqa: E402
from fts_control.wire.codecs import StampedArrayCodec, step_time, step_time_ns
from fts_control.wire.topics import DISTURBANCE_ESTIMATE, JOINT_STATES, STATUS, TOPICS
from fts_control.nodes import foxglove_node  # noqa: E402
from fts_control.nodes.ros_interfaces import message_type, qos_profile

pytestmark = pytest.mark.ros  # every test here needs ROS 2

REPO = Path(__file__).resolve().parent.parent
LAYOUT = REPO / "config" / "foxglove_layout.json"
# foxglove-sdk's name for the Foxglove WebSocket protocol v1 (formerly foxglove.websocket.v1)
SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA, TIME = 0x01, 0x02  # binary opcodes: u8 opcode, then u32 subscription id + u64 ns + payload / u64 ns
START_TIMEOUT = 60.0  # s for the node to serve (rclpy import and discovery on a loaded host)
RECEIVE_TIMEOUT = 20.0  # s for a published message to reach the client
STOP_TIMEOUT = 10.0  # s for SIGTERM to end the process
CONFIG = build({})  # the node's parameters without a params file: the schema's defaults
PERIOD = CONFIG.control_period
SERVED = {bridge.topic.name: bridge for bridge in foxglove_node.bridges(CONFIG)}


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind((foxglove_node.HOST, 0))
        return probe.getsockname()[1]


def start_node(node_launcher, name: str, mode: str):
    port = free_port()
    argv = (sys.executable, "-m", "fts_control.nodes.foxglove_node", "--port", str(port), "--mode", mode)
    return node_launcher(NodeCommand(name, argv)), port


class FoxgloveClient:
    """A minimal client of the Foxglove WebSocket protocol: channels, subscribe, message frames."""

    def __init__(self, process, port: int):
        self._stack = ExitStack()
        deadline = time.monotonic() + START_TIMEOUT
        while True:
            assert process.poll() is None, f"foxglove_node exited {process.poll()}:\n{process.log_tail(20)}"
            try:
                self.ws = self._stack.enter_context(websockets_client.connect(
                    f"ws://{foxglove_node.HOST}:{port}", subprotocols=[SUBPROTOCOL], open_timeout=2.0))
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        assert self.ws.subprotocol == SUBPROTOCOL
        self.channels: dict[str, dict] = {}
        self.capabilities: list[str] | None = None  # the server's, from its serverInfo
        self.times: list[int] = []  # the server's clock, as its time frames arrived
        self._next_id = 0

    def close(self) -> None:
        self._stack.close()

    def _receive(self, timeout: float) -> bytes | None:
        """One binary frame (None on timeout); text frames are read for the channel list."""
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            try:
                frame = self.ws.recv(timeout=left)
            except TimeoutError:
                return None
            if isinstance(frame, str):
                operation = json.loads(frame)
                if operation["op"] == "serverInfo":
                    self.capabilities = operation["capabilities"]
                elif operation["op"] == "advertise":
                    self.channels.update((channel["topic"], channel) for channel in operation["channels"])
            elif frame[0] == TIME:
                self.times.append(struct.unpack_from("<Q", frame, 1)[0])
            else:
                return frame
        return None

    def wait_for_channels(self, topics) -> None:
        deadline = time.monotonic() + RECEIVE_TIMEOUT
        while not set(topics) <= set(self.channels) and time.monotonic() < deadline:
            self._receive(0.1)
        assert set(topics) <= set(self.channels), sorted(self.channels)

    def subscribe(self, topic: str) -> int:
        self.wait_for_channels([topic])
        self._next_id += 1
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": self._next_id, "channelId": self.channels[topic]["id"]}]}))
        return self._next_id

    def message(self, subscription: int, timeout: float) -> tuple[int, dict] | None:
        """The next message frame of ``subscription``: its log time [ns] and its JSON payload."""
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            frame = self._receive(left)
            if frame is None:
                return None
            assert frame[0] == MESSAGE_DATA, frame[:1]
            subscription_id, log_time = struct.unpack_from("<IQ", frame, 1)
            if subscription_id == subscription:
                return log_time, json.loads(frame[13:])
        return None


@pytest.fixture(scope="module")
def served(node_launcher):
    """The node in lockstep: the in-test states are stamped with simulation time t_k."""
    return start_node(node_launcher, "foxglove_node", "lockstep")


@pytest.fixture
def client(served):
    connection = FoxgloveClient(*served)
    yield connection
    connection.close()


@pytest.fixture(scope="module")
def ros(ros_domain_id):
    """An in-test rclpy node (own context) to publish on the graph's topics."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=ros_domain_id)
    node = rclpy.create_node("test_foxglove_publisher", context=context)
    yield node
    node.destroy_node()
    context.try_shutdown()


def publisher(ros, topic):
    return ros.create_publisher(message_type(topic), topic.name, qos_profile(topic.publisher_qos))


def joint_state(stamp_ns: int, positions: dict[str, float], velocities: dict[str, float], efforts: dict[str, float]):
    from sensor_msgs.msg import JointState

    message = JointState(name=list(positions))
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    message.position, message.velocity, message.effort = (
        list(values.values()) for values in (positions, velocities, efforts))
    return message


def random_state(rng, step: int):
    """A state of step ``step`` with the configured joints out of order and an extra joint."""
    names = ["joint2", "gripper", "joint1"]
    values = [dict(zip(names, rng.standard_normal(3) * scale)) for scale in (np.pi, 10.0, 100.0)]
    return step_time_ns(step, PERIOD), values


def publish_until(client, subscription, publish):
    """Publish (``publish(i)``, i = 0, 1, ...) every 20 ms until a message of ``subscription``
    arrives; its log time and payload."""
    deadline = time.monotonic() + RECEIVE_TIMEOUT
    i = 0
    while time.monotonic() < deadline:
        publish(i)
        i += 1
        received = client.message(subscription, 0.02)
        if received is not None:
            return received
    pytest.fail(f"no message on subscription {subscription} within {RECEIVE_TIMEOUT} s")


# --------------------------------------------------------------------------------------------
# The channels
# --------------------------------------------------------------------------------------------

def test_every_graph_topic_is_a_json_channel_with_the_nodes_json_schema(client):
    client.wait_for_channels(SERVED)
    assert set(client.channels) == set(SERVED)
    assert client.capabilities == ["time"]  # lockstep: the server's clock is the plant's stamps
    for topic, bridge in SERVED.items():
        channel = client.channels[topic]
        assert (channel["encoding"], channel["schemaEncoding"]) == ("json", "jsonschema"), topic
        assert json.loads(channel["schema"]) == bridge.schema, topic
        assert channel["schemaName"] == bridge.schema["title"] == f"fts_control{topic}"
        assert topic in TOPICS


def test_a_published_joint_state_arrives_with_the_exact_values_in_configured_joint_order(client, ros):
    rng = np.random.default_rng(1)
    state_publisher = publisher(ros, JOINT_STATES)
    subscription = client.subscribe(JOINT_STATES.name)
    sent: dict[int, list[dict[str, float]]] = {}

    def publish(i: int) -> None:
        stamp_ns, values = random_state(rng, 1000 + i)
        sent[stamp_ns] = values
        state_publisher.publish(joint_state(stamp_ns, *values))

    log_time, message = publish_until(client, subscription, publish)
    stamp_ns = message["header"]["stamp"]["sec"] * 1_000_000_000 + message["header"]["stamp"]["nsec"]
    positions, velocities, efforts = sent[stamp_ns]
    assert message["name"] == ["joint1", "joint2"]
    assert message["position"] == [positions["joint1"], positions["joint2"]]  # exact: JSON keeps every bit
    assert message["velocity"] == [velocities["joint1"], velocities["joint2"]]
    assert message["effort"] == [efforts["joint1"], efforts["joint2"]]
    assert log_time == stamp_ns
    deadline = time.monotonic() + RECEIVE_TIMEOUT  # the server's clock is the forwarded state's stamp
    while stamp_ns not in client.times and time.monotonic() < deadline:
        client.message(subscription, 0.1)
    assert stamp_ns in client.times


def test_a_step_stamped_estimate_arrives_by_field_and_joint_name(client, ros):
    estimate_publisher = publisher(ros, DISTURBANCE_ESTIMATE)
    reversed_codec = StampedArrayCodec(DISTURBANCE_ESTIMATE, ["joint2", "joint1"], PERIOD)  # joint order of the sender
    subscription = client.subscribe(DISTURBANCE_ESTIMATE.name)
    rows = {  # field -> (value of joint2, value of joint1), as sent
        "d_hat": np.array([-0.1234567891234, 7.25e-3]),
        "epsilon3_hat": np.array([0.5, 1.0 / 3.0]),
        "s1": np.array([2.0e-12, -4.5]),
    }

    def publish(i: int) -> None:
        rows_in_field_order = [rows[field] for field in DISTURBANCE_ESTIMATE.fields]
        estimate_publisher.publish(reversed_codec.encode(2000 + i, rows_in_field_order))

    log_time, message = publish_until(client, subscription, publish)
    step = message["key"]
    assert step >= 2000 and message["time"] == step_time(step, PERIOD)
    assert message["joint_names"] == ["joint1", "joint2"]
    for field, (joint2, joint1) in rows.items():
        assert message[field] == [joint1, joint2], field
    assert log_time == step_time_ns(step, PERIOD)
    assert divmod(log_time, 1_000_000_000) == (message["header"]["stamp"]["sec"], message["header"]["stamp"]["nsec"])


def test_realtime_the_newest_row_of_each_controller_state_block_arrives_on_its_three_channels(node_launcher, ros):
    from fts_control.wire.codecs import ControllerStateCodec
    from fts_control.wire.topics import CONTROLLER_STATE, CONTROLLER_STATE_PARTS

    client = FoxgloveClient(*start_node(node_launcher, "foxglove_node_realtime", "realtime"))
    try:
        block_publisher = publisher(ros, CONTROLLER_STATE)
        codec = ControllerStateCodec(("joint2", "joint1"), 3)  # joint order of the sender
        subscriptions = [client.subscribe(topic.name) for topic in CONTROLLER_STATE_PARTS]
        joint = np.array([0.25, 0.5])  # joint2, joint1

        def publish(i: int) -> None:
            for j in range(3):  # the third row is the newest
                key = 1_800_000_000_000_000 + 3000 * i + 1000 * j
                codec.add(key, key * 1e-6, joint + j, False, [joint + v for v in (1, 2, 3, 4)],
                          [joint + v for v in (5, 6, 7)])
            block_publisher.publish(codec.block())

        _, command = publish_until(client, subscriptions[0], publish)
        internals, desired = (publish_until(client, subscription, publish)[1] for subscription in subscriptions[1:])
        for message in (command, internals, desired):
            assert message["key"] % 3000 == 2000 and message["joint_names"] == ["joint1", "joint2"]
            assert message["time"] == message["key"] * 1e-6
        assert command["command"] == [2.5, 2.25] and command["safe"] == [0.0, 0.0]
        assert internals["tau"] == [1.5, 1.25] and internals["dtau"] == [4.5, 4.25]
        assert desired["q_d"] == [5.5, 5.25] and desired["ddq_d"] == [7.5, 7.25]
    finally:
        client.close()


def test_the_status_arrives_as_published_with_nan_as_null(client, ros):
    from std_msgs.msg import String

    status_publisher = publisher(ros, STATUS)
    subscription = client.subscribe(STATUS.name)
    status = {"node": "test_node", "mode": "lockstep", "step": 42, "rate_hz": 999.5, "done": False,
              "counters": {"invalid": 0}, "latency_ms": {"p50": float("nan")}}
    _, message = publish_until(client, subscription,
                               lambda i: status_publisher.publish(String(data=json.dumps(status))))
    assert message == {**status, "latency_ms": {"p50": None}}  # NaN, which JSON lacks, as null


def test_at_most_one_message_per_forward_period_per_topic_is_forwarded(client, ros):
    rng = np.random.default_rng(2)
    state_publisher = publisher(ros, JOINT_STATES)
    subscription = client.subscribe(JOINT_STATES.name)

    def publish(step: int) -> None:
        stamp_ns, values = random_state(rng, step)
        state_publisher.publish(joint_state(stamp_ns, *values))

    publish_until(client, subscription, lambda i: publish(5000 + i))  # the path is live
    burst = range(10_000, 12_000)
    start = time.monotonic()
    for step in burst:  # as fast as rclpy publishes: far above 1 / FORWARD_PERIOD
        publish(step)
    published = time.monotonic() - start
    stamps = []
    while (received := client.message(subscription, 1.0)) is not None:
        stamps.append(received[0])
    window = time.monotonic() - start
    stamps = [stamp for stamp in stamps if stamp >= step_time_ns(burst[0], PERIOD)]
    assert stamps, "no message of the burst arrived"
    assert stamps == sorted(stamps)
    # the node forwarded them within this window, at least FORWARD_PERIOD apart (a bound a loaded host cannot break)
    assert len(stamps) <= window / foxglove_node.FORWARD_PERIOD + 1, (len(stamps), window, published)


def test_the_throttle_lets_an_event_through_once_its_period_has_passed_since_the_last_it_let_through():
    throttle = foxglove_node.Throttle(0.25)
    times = [10.0, 10.125, 10.2499, 10.25, 10.375, 10.5, 12.0]  # s
    assert [throttle(t) for t in times] == [True, False, False, True, False, True, True]
    assert all(foxglove_node.Throttle(0.0)(t) for t in times)  # the unthrottled status


# --------------------------------------------------------------------------------------------
# Stopping
# --------------------------------------------------------------------------------------------

def test_sigterm_ends_the_node_with_a_client_connected_with_exit_status_0_and_no_process_left(node_launcher):
    process, port = start_node(node_launcher, "foxglove_node_stopped", "realtime")
    connection = FoxgloveClient(process, port)  # a client is connected when the signal comes
    connection.wait_for_channels(SERVED)
    assert connection.capabilities == []  # realtime: the client keeps the wall clock, the stamps' clock
    process.process.send_signal(signal.SIGTERM)
    try:
        code = process.process.wait(STOP_TIMEOUT)
    finally:
        connection.close()
    assert code == 0, process.log_tail(20)
    with pytest.raises(ProcessLookupError):  # nothing left in the node's process group
        os.killpg(process.process.pid, 0)


def test_a_port_it_cannot_serve_on_is_refused_with_exit_status_2_and_named(served):
    import subprocess

    _, port_in_use = served
    refusals = (("70000", "--port 70000 is not a TCP port"),
                (str(port_in_use), f"cannot serve on {foxglove_node.HOST}:{port_in_use}"))
    for port, says in refusals:
        result = subprocess.run([sys.executable, "-m", "fts_control.nodes.foxglove_node", "--port", port],
                                capture_output=True, text=True, timeout=60)
        assert result.returncode == 2 and says in result.stdout + result.stderr, result.stdout + result.stderr


# --------------------------------------------------------------------------------------------
# The layout
# --------------------------------------------------------------------------------------------

PATH = re.compile(r"(?P<topic>/[\w/]+)\.(?P<field>\w+)(\[(?P<index>\d+)\])?$")


def _leaves(node):
    if isinstance(node, str):
        return [node]
    return _leaves(node["first"]) + _leaves(node["second"])


def test_the_layout_plots_only_channels_and_fields_the_node_serves():
    layout = json.loads(LAYOUT.read_text())
    assert {"configById", "layout", "globalVariables", "userNodes", "playbackConfig"} <= set(layout)
    panels = layout["configById"]
    leaves = _leaves(layout["layout"])
    assert sorted(leaves) == sorted(panels) and len(set(leaves)) == len(leaves)
    plotted = set()
    for panel, config in panels.items():
        kind = panel.split("!")[0]
        if kind == "RawMessages":
            assert config["topicPath"] in SERVED, panel
            continue
        assert kind == "Plot" and config["xAxisVal"] == "timestamp", panel
        for series in config["paths"]:
            match = PATH.match(series["value"])
            assert match, series["value"]
            properties = SERVED[match["topic"]].schema["properties"]
            assert match["field"] in properties, series["value"]
            assert properties[match["field"]]["type"] == "array" and int(match["index"]) < len(CONFIG.joint_names)
            assert series["timestampMethod"] == "headerStamp"  # the step's time: q_k and q_d,k at the same x
            plotted.add(f"{match['topic']}.{match['field']}")
    assert {"/joint_states.position", "/desired_trajectory.q_d", "/controller/command_stamped.command",
            "/controller/internals.tau", "/disturbance_estimate.d_hat"} <= plotted
