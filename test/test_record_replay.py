"""Recording, replay and analysis of fts_control's own runs."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from conftest import wait_for
from mcap_ros2.reader import read_ros2_messages
from rosbags.highlevel import AnyReader

from fts_control.cli import main as cli
from fts_control.core.parameters import build
from fts_control.wire.topics import TOPICS
from fts_control.recording import McapLog
from fts_control.recording.replay import ReplaySchedule
from fts_control.recording.run_log import METADATA_NAME, TRACE_TOPICS, lockstep_messages, write_lockstep_log
from fts_control.simulation.loop import simulate
from fts_control.analysis.summary import run_summary

DURATION = 1.0  # s simulated: 1000 steps
STEPS = 1000
BLOCK = build({}).values["trajectory.block_steps"]  # /clock: one message per block of steps
#: Messages per topic of the lockstep log: one per step, /clock one per block; the log that
#: lockstep_messages writes holds no goal (/controller_node/joint_trajectory) and no status.
EXPECTED_COUNTS = {name: STEPS // BLOCK if name == "/clock" else STEPS for name, topic in TOPICS.items()
                   if name not in ("/fts_control/status", "/controller_node/joint_trajectory") and "lockstep" in topic.modes}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    config = build({"duration": DURATION})
    trace = simulate(config)
    path = tmp_path_factory.mktemp("log") / "lockstep.mcap"
    write_lockstep_log(path, trace, config)
    return path, config, trace


@pytest.mark.ros
def test_the_log_holds_exactly_the_bytes_a_raw_subscription_receives(run):
    """The fixture's CDR equals what rclpy delivers to a raw=True subscription (what the recorder writes)."""
    rclpy = pytest.importorskip("rclpy")
    from rclpy.qos import QoSProfile

    from fts_control.nodes.ros_interfaces import message_type
    path, config, trace = run  # in the session's private domain (conftest.py)
    sample = {}
    for topic, cdr, _ in lockstep_messages(trace.truncated(2), config):
        sample.setdefault(topic, cdr)
    from rclpy.serialization import deserialize_message
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("cdr_check", context=context)
        from rclpy.executors import SingleThreadedExecutor
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        for topic, cdr in sample.items():
            kind = message_type(TOPICS[topic])
            got: list[bytes] = []
            node.create_subscription(kind, topic, got.append, QoSProfile(depth=10), raw=True)
            publisher = node.create_publisher(kind, topic, QoSProfile(depth=10))
            deadline = time.monotonic() + 5
            while not got and time.monotonic() < deadline:
                publisher.publish(deserialize_message(cdr, kind))
                executor.spin_once(timeout_sec=0.05)
            assert got and got[0] == cdr, topic
    finally:
        rclpy.shutdown(context=context)


def test_mcap_ros2_and_rosbags_read_every_step_and_the_parameters(run):
    path = run[0]
    counts: dict[str, int] = {}
    for item in read_ros2_messages(str(path)):
        counts[item.channel.topic] = counts.get(item.channel.topic, 0) + 1
    assert counts == EXPECTED_COUNTS
    with AnyReader([path]) as reader:
        rosbags_counts: dict[str, int] = {}
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            rosbags_counts[connection.topic] = rosbags_counts.get(connection.topic, 0) + 1
    assert rosbags_counts == counts
    with McapLog(path) as log:
        record = log.metadata(METADATA_NAME)
    assert json.loads(record["parameters"]) == json.loads(json.dumps(run[1].values))
    assert record["mode"] == "lockstep" and record["version"]


def test_analyze_of_a_lockstep_log_equals_simulate(run, tmp_path):
    path, config, trace = run
    out = tmp_path / "summary.json"
    assert cli(["analyze", str(path), "--json", str(out)]) == 0
    analysed = json.loads(out.read_text())
    analysed.pop("log")
    assert analysed == json.loads(json.dumps(run_summary(trace, config)))


def test_check_controller_is_zero_for_the_same_parameters_and_not_for_a_changed_gain(run, capsys):
    path = run[0]
    assert cli(["replay", str(path), "--check-controller"]) == 0
    assert "largest difference 0 N m" in capsys.readouterr().out
    assert cli(["replay", str(path), "--check-controller", "--set", "reaching.k1=[6.0, 6.0]"]) == 4
    text = capsys.readouterr().out
    difference = float(text.split("largest difference ")[1].split()[0])
    assert difference > 1.0


def test_a_truncated_log_fails_with_the_recover_hint_and_analyzes_after_recover(run, tmp_path, capsys):
    path = run[0]
    broken, fixed = tmp_path / "broken.mcap", tmp_path / "fixed.mcap"
    broken.write_bytes(path.read_bytes()[: path.stat().st_size * 2 // 3])
    assert cli(["analyze", str(broken)]) == 2
    assert "fts-control recover" in capsys.readouterr().err
    assert cli(["recover", str(broken), str(fixed)]) == 0
    assert cli(["analyze", str(fixed)]) == 0
    assert "complete steps" in capsys.readouterr().out


def test_bad_files_get_one_clear_error(tmp_path, capsys):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not a recording at all")
    assert cli(["analyze", str(junk)]) == 2
    assert "not an MCAP file" in capsys.readouterr().err
    from fts_control.recording import McapRecorder
    other = tmp_path / "other.mcap"
    with McapRecorder(other) as recorder:
        recorder.add_topic("/joint_states", "std_msgs/msg/Float64MultiArray")
    assert cli(["analyze", str(other)]) == 2
    error = capsys.readouterr().err
    assert "type 'std_msgs/msg/Float64MultiArray', not the required 'sensor_msgs/msg/JointState'" in error
    empty = tmp_path / "empty_topics.mcap"
    with McapRecorder(empty):
        pass
    assert cli(["analyze", str(empty)]) == 2
    assert "is not in" in capsys.readouterr().err


def test_replay_schedule_follows_recorded_time_rate_start_topics_and_loop(run):
    path = run[0]
    plan = ReplaySchedule(path, rate=2.0, start=0.5, topics=["/joint_states"], loop=True,
                          remaps=["/joint_states:=/replayed"])
    assert plan.types == {"/replayed": "sensor_msgs/msg/JointState"}
    assert plan.counts() == {"/replayed": STEPS // 2}
    first_pass = plan.messages
    assert first_pass[0].due_s == 0.0 and first_pass[1].due_s == pytest.approx(0.0005)
    items = iter(plan)
    again = [next(items) for _ in range(len(first_pass) + 1)][-1]
    assert again.due_s == pytest.approx(plan.pass_duration_s) and again.data == first_pass[0].data


def _ros_env(domain: int) -> dict[str, str]:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain),
               PYTHONUNBUFFERED="1")
    return env


def recorder_written(domain: int, condition, timeout: float = 60.0) -> dict[str, int] | None:
    """The messages per topic of the first recorder_node status for which ``condition`` holds
    (None if none came within ``timeout`` s), heard by a plain rclpy node of its own."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from fts_control.nodes.ros_interfaces import message_type, qos_profile
    from fts_control.wire.topics import STATUS

    found: list[dict[str, int]] = []

    def on_status(message) -> None:
        status = json.loads(message.data)
        if status["node"] == "recorder_node" and condition(status["written"]):
            found.append(status["written"])

    context = Context()
    rclpy.init(context=context, domain_id=domain)
    try:
        node = rclpy.create_node("recorder_status_listener", context=context)
        node.create_subscription(message_type(STATUS), STATUS.name, on_status, qos_profile(STATUS.qos))
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        wait_for(lambda: bool(found), timeout, step=lambda: executor.spin_once(timeout_sec=0.05))
        executor.shutdown()
        node.destroy_node()
    finally:
        context.try_shutdown()
    return found[0] if found else None


@pytest.mark.ros
def test_recorder_node_closes_a_valid_file_on_sigterm(run, tmp_path, ros_domain_id):
    """A real recorder_node process records a replayed lockstep run and closes it on SIGTERM."""
    path, config, trace = run
    output = tmp_path / "recorded.mcap"
    env = _ros_env(ros_domain_id)
    recorder = subprocess.Popen(
        [sys.executable, "-m", "fts_control.nodes.recorder_node", "--output", str(output), "--mode", "lockstep",
         "--ros-args", "-p", f"duration:={DURATION}"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        replay = subprocess.run(
            [sys.executable, "-m", "fts_control.nodes.replay_node", str(path), "--rate", "1",
             "--wait-subscribers", "20"],
            env=env, capture_output=True, text=True, timeout=60)
        assert replay.returncode == 0, replay.stderr
        written = recorder_written(ros_domain_id, lambda counts: all(counts.get(name, 0) >= count
                                                                      for name, count in EXPECTED_COUNTS.items()))
        assert written is not None, "the recorder's status never counted every replayed message"
        recorder.send_signal(signal.SIGTERM)
        output_text = recorder.communicate(timeout=15)[0].decode()
    finally:
        if recorder.poll() is None:
            os.killpg(recorder.pid, signal.SIGKILL)
            recorder.wait()
    assert recorder.returncode == 0, output_text
    with McapLog(output, required_topics=TRACE_TOPICS) as log:  # complete: summary and index written
        counts = {name: info.message_count for name, info in log.topics.items()}
        assert json.loads(log.metadata(METADATA_NAME)["parameters"])["duration"] == DURATION
    statuses = counts.pop("/fts_control/status")
    assert counts == EXPECTED_COUNTS | {"/controller_node/joint_trajectory": 0, "/controller/state": 0}
    assert statuses > 0  # the recorder's own, which say what it has written
    from fts_control.recording.run_log import load_run
    recorded = load_run(output)
    assert recorded.recorder["dropped"] == 0
    assert run_summary(recorded.trace, recorded.config)["metrics"] == run_summary(trace, config)["metrics"]
