"""The topic contract: the codecs against rclpy's own serializer, conversions by joint name,
and rejection of malformed messages (what a foreign publisher may send)."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

from fts_control.wire import codecs, topics

pytestmark = pytest.mark.ros  # every test here needs ROS 2

JOINTS = ("joint1", "joint2")
DT = 0.001


def state(names, position, velocity=None, effort=None, step=7) -> bytes:
    """A JointState as another node would publish it, serialized by rclpy."""
    message = JointState(name=list(names), position=list(position),
                         velocity=list(velocity if velocity is not None else position),
                         effort=list(effort if effort is not None else position))
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(codecs.step_time_ns(step, DT), codecs.NANOSECONDS)
    return serialize_message(message)


def array(layout_dims, data, data_offset=2) -> bytes:
    dims = [MultiArrayDimension(label=label, size=size, stride=stride) for label, size, stride in layout_dims]
    return serialize_message(Float64MultiArray(layout=MultiArrayLayout(dim=dims, data_offset=data_offset),
                                               data=list(data)))


@pytest.fixture
def states():
    return codecs.JointStateCodec(JOINTS, DT)


def test_joint_state_encoding_is_what_rclpy_deserializes(states):
    raw = states.encode(1234, np.array([1.0, 2.0]), np.array([3.0, 4.0]), np.array([5.0, 6.0]))
    message = deserialize_message(raw, JointState)
    assert (message.header.stamp.sec, message.header.stamp.nanosec) == (1, 234_000_000)
    assert list(message.name) == list(JOINTS)
    assert list(message.position) == [1.0, 2.0] and list(message.effort) == [5.0, 6.0]
    sample = states.decode(raw)
    assert sample.step == 1234 and sample.time == pytest.approx(1.234)
    assert sample.velocity.tolist() == [3.0, 4.0]


def test_joint_state_encoding_rejects_a_wrong_length(states):
    with pytest.raises(ValueError, match="3 values, expected 2"):
        states.encode(0, np.zeros(3), np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError, match="1 values, expected 2"):
        states.encode(0, np.zeros(2), np.zeros(1), np.zeros(2))  # numpy alone would broadcast it


def test_joint_order_is_by_name_with_shuffled_and_extra_joints(states):
    sample = states.decode(state(["gripper", "joint2", "joint1"], [9.0, 2.0, 1.0]))
    assert sample.position.tolist() == [1.0, 2.0] and sample.step == 7


def test_missing_configured_joint_is_rejected(states):
    with pytest.raises(codecs.MessageError, match="joint2"):
        states.decode(state(["joint1", "gripper"], [1.0, 2.0]))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_state_is_rejected(states, bad):
    with pytest.raises(codecs.MessageError, match="NaN or inf"):
        states.decode(state(JOINTS, [1.0, bad]))


def test_wrong_length_state_is_rejected(states):
    with pytest.raises(codecs.MessageError, match="expected 2"):
        states.decode(state(JOINTS, [1.0, 2.0], velocity=[1.0]))


def test_effort_may_be_absent_only_where_not_required(states):
    raw = state(JOINTS, [1.0, 2.0], effort=[])
    assert states.decode(raw, require_effort=False).effort.tolist() == [0.0, 0.0]
    with pytest.raises(codecs.MessageError, match="effort"):
        states.decode(raw)


def test_the_fast_path_notices_a_changed_layout_of_the_same_size(states):
    """After a first message, equal-length messages skip the parse; one whose array counts differ
    (velocity 3 values, effort 1: same byte length) must still be parsed and rejected."""
    from fts_control.wire.cdr import _Writer
    first = states.encode(1, np.zeros(2), np.zeros(2), np.zeros(2))
    writer = _Writer()  # zero padding like the template's, so only the counts differ
    writer.buffer.extend(struct.pack("<iI", 0, 2_000_000))
    writer.string("")  # frame_id
    writer.u32(2)
    for name in JOINTS:
        writer.string(name)
    for count in (2, 3, 1):
        writer.doubles(count)
    tampered = bytes(writer.buffer)
    assert len(tampered) == len(first)
    states.decode(first)
    with pytest.raises(codecs.MessageError, match="expected 2"):
        states.decode(tampered)


@pytest.mark.parametrize("raw", [b"", b"\x00\x01\x00\x00", b"\x01\x00\x00\x00" + bytes(40), bytes(range(60))])
def test_corrupt_bytes_are_a_message_error(states, raw):
    with pytest.raises(codecs.MessageError):
        states.decode(raw)


def test_stamped_array_round_trip_by_field_and_joint_name():
    rows = [np.array([1.0, 2.0]), np.array([3.0, 4.0]), np.array([5.0, 6.0])]
    raw = codecs.StampedArrayCodec(topics.DESIRED_TRAJECTORY, ("joint2", "joint1"), DT).encode(42, rows)
    message = deserialize_message(raw, Float64MultiArray)
    assert message.layout.data_offset == 2 and list(message.data[:2]) == [42.0, 0.042]
    assert [d.label for d in message.layout.dim] == ["q_d,dq_d,ddq_d", "joint2,joint1"]
    sample = codecs.StampedArrayCodec(topics.DESIRED_TRAJECTORY, JOINTS, DT).decode(raw)
    assert sample.step == 42
    assert sample["q_d"].tolist() == [2.0, 1.0] and sample["ddq_d"].tolist() == [6.0, 5.0]


def test_stamped_array_from_a_foreign_publisher_with_other_field_order():
    raw = array([("ddq_d,q_d,dq_d,extra", 4, 8), ("joint2,joint1", 2, 2)], [5, 0.005, 1, 2, 3, 4, 5, 6, 7, 8])
    sample = codecs.StampedArrayCodec(topics.DESIRED_TRAJECTORY, JOINTS, DT).decode(raw)
    assert sample.step == 5 and sample["q_d"].tolist() == [4.0, 3.0] and sample["ddq_d"].tolist() == [2.0, 1.0]


def test_stamped_array_faults_are_rejected():
    codec = codecs.StampedArrayCodec(topics.DISTURBANCE_ESTIMATE, JOINTS, DT)
    dims = codecs.stamped_layout(topics.DISTURBANCE_ESTIMATE, JOINTS)
    good = [3.0, 0.003, *range(6)]
    codec.decode(array(dims, good))
    faults = {
        "short": array(dims, good[:-1]),
        "no layout": array([], [0.0, 0.0], data_offset=0),
        "NaN": array(dims, [3.0, 0.003, math.nan, *good[3:]]),
        "negative step": array(dims, [-1.0, 0.0, *good[2:]]),
        "fractional step": array(dims, [1.5, 0.0, *good[2:]]),
        "a trajectory": codecs.StampedArrayCodec(topics.DESIRED_TRAJECTORY, JOINTS, DT).encode(3, [np.zeros(2)] * 3),
        "truncated bytes": array(dims, good)[:-5],
    }
    for what, raw in faults.items():
        with pytest.raises(codecs.MessageError):
            codec.decode(raw)
            pytest.fail(f"{what} was accepted")


def test_stamped_array_encoding_checks_rows():
    codec = codecs.StampedArrayCodec(topics.COMMAND_STAMPED, JOINTS, DT)
    with pytest.raises(ValueError, match="fields"):
        codec.encode(0, [np.zeros(2)])
    with pytest.raises(ValueError, match="expected 2"):
        codec.encode(0, [np.zeros(2), np.zeros(3)])


def test_plain_command_is_n_values_in_joint_order():
    codec = codecs.CommandCodec(JOINTS)
    raw = codec.encode(np.array([1.5, -2.5]))
    message = deserialize_message(raw, Float64MultiArray)
    assert list(message.data) == [1.5, -2.5] and list(message.layout.dim) == [] and message.layout.data_offset == 0
    assert codec.decode(raw).tolist() == [1.5, -2.5]
    with pytest.raises(codecs.MessageError):
        codec.decode(serialize_message(Float64MultiArray(data=[1.0, 2.0, 3.0])))


def test_topic_table_names_every_topic_once():
    assert set(topics.TOPICS) == {"/joint_states", "/clock", "/controller_node/joint_trajectory", "/desired_trajectory",
                             "/disturbance_estimate",
                             "/effort_controller/commands", "/controller/command_stamped",
                             "/controller/internals", "/controller/state", "/fts_control/status"}
    assert topics.TOPICS["/joint_states"].type_name == "sensor_msgs/msg/JointState"


def test_a_controller_state_row_holds_the_fields_of_the_three_per_output_topics_in_order():
    assert topics.CONTROLLER_STATE.fields == ("key", "time", *(f for topic in topics.CONTROLLER_STATE_PARTS for f in topic.fields))
    assert [topic.modes for topic in topics.CONTROLLER_STATE_PARTS] == [("lockstep",)] * 3
    assert topics.CONTROLLER_STATE.modes == ("realtime",)


def controller_rows(codec, keys):
    """One row per key: command = key + joint, internals 1..4, desired 5..7 (+ joint / 10)."""
    joint = np.array([0.0, 0.1])
    full = [codec.add(key, key * 1e-6, key + joint, False, [joint + v for v in (1, 2, 3, 4)],
                      [joint + v for v in (5, 6, 7)]) for key in keys]
    return full


def test_controller_state_blocks_are_float64_multi_arrays_with_every_row_by_field_and_joint_name():
    codec = codecs.ControllerStateCodec(JOINTS, 3)
    assert controller_rows(codec, [1_000_000, 1_001_000, 1_002_500]) == [False, False, True]
    raw = codec.block()
    message = deserialize_message(raw, Float64MultiArray)
    assert message.layout.data_offset == 0 and len(message.data) == 3 * 11 * 2
    assert [(d.label, d.size, d.stride) for d in message.layout.dim] == [
        ("state", 3, 66), (",".join(topics.CONTROLLER_STATE.fields), 11, 22), ("joint1,joint2", 2, 2)]
    keys, rows = codecs.ControllerStateCodec(("joint2", "joint1")).decode(raw)  # a reader of another joint order
    assert keys.tolist() == [1_000_000, 1_001_000, 1_002_500]
    fields = topics.CONTROLLER_STATE.fields
    assert rows[2, fields.index("command")].tolist() == [1_002_500.1, 1_002_500.0]
    assert rows[2, fields.index("time")].tolist() == [1.0025, 1.0025]
    assert rows[0, fields.index("dtau")].tolist() == [4.1, 4.0] and rows[0, fields.index("ddq_d")].tolist() == [7.1, 7.0]
    assert codec.block() is None  # every row went out


def test_a_controller_state_block_that_cannot_wait_holds_just_the_rows_added_since_the_last():
    codec = codecs.ControllerStateCodec(JOINTS, 4)
    controller_rows(codec, [5, 6, 7, 8])
    codec.block()
    controller_rows(codec, [9, 10])
    keys, rows = codecs.ControllerStateCodec(JOINTS).decode(codec.block())
    assert keys.tolist() == [9, 10] and rows.shape == (2, 11, 2)
    assert controller_rows(codec, [11, 12, 13, 14])[-1]  # the full block's buffer is reused as it was
    assert codecs.ControllerStateCodec(JOINTS).decode(codec.block())[0].tolist() == [11, 12, 13, 14]


def test_controller_state_faults_are_rejected():
    codec = codecs.ControllerStateCodec(JOINTS, 1)
    controller_rows(codec, [3])
    good = codec.block()
    data = deserialize_message(good, Float64MultiArray)
    faults = {
        "a step-stamped array": codecs.StampedArrayCodec(topics.COMMAND_STAMPED, JOINTS, DT).encode(3, [np.zeros(2)] * 2),
        "NaN key": array([(d.label, d.size, d.stride) for d in data.layout.dim], [math.nan, *data.data[1:]], data_offset=0),
        "fractional key": array([(d.label, d.size, d.stride) for d in data.layout.dim], [0.5, *data.data[1:]],
                                data_offset=0),
        "short": array([(d.label, d.size, d.stride) for d in data.layout.dim], list(data.data[:-1]), data_offset=0),
        "truncated bytes": good[:-5],
    }
    for what, raw in faults.items():
        with pytest.raises(codecs.MessageError):
            codecs.ControllerStateCodec(JOINTS).decode(raw)
            pytest.fail(f"{what} was accepted")


def test_float64_multi_array_template_takes_exactly_its_size():
    from fts_control.wire.cdr import Float64MultiArrayTemplate, read_float64_multi_array

    template = Float64MultiArrayTemplate((), 0, 3)
    assert read_float64_multi_array(template.encode([1.0], np.array([2.0, 3.0]))).data.tolist() == [1.0, 2.0, 3.0]
    for pieces in (([1.0, 2.0],), ([1.0, 2.0], [3.0, 4.0]), (np.zeros(1),)):
        with pytest.raises(ValueError, match="expected 3"):
            template.encode(*pieces)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_stream_of_one_layout_still_has_every_value_checked(states, bad):
    """After the first message a stream of the same layout takes the codecs' fast path: it must
    give the same samples in configured joint order and reject NaN/inf in any field just the same."""
    names = ["gripper", "joint2", "joint1"]
    for step in (7, 8):  # the second one takes the fast path
        sample = states.decode(state(names, [9.0, 2.0, 1.0], [0.0, 4.0, 3.0], [0.5, 6.0, 5.0], step=step))
        assert sample.step == step and sample.position.tolist() == [1.0, 2.0]
        assert sample.velocity.tolist() == [3.0, 4.0] and sample.effort.tolist() == [5.0, 6.0]
    assert states._fast_names is not None  # the layout is established: what follows takes the fast path
    for field in range(3):
        rows = [[9.0, 2.0, 1.0], [0.0, 4.0, 3.0], [0.5, 6.0, 5.0]]
        rows[field][2] = bad
        with pytest.raises(codecs.MessageError, match="NaN or inf"):
            states.decode(state(names, *rows, step=9))
    codec = codecs.StampedArrayCodec(topics.DISTURBANCE_ESTIMATE, JOINTS, DT)
    rows = [np.array([1.0, 2.0]), np.array([3.0, 4.0]), np.array([5.0, 6.0])]
    for step in (3, 4):
        sample = codec.decode(codec.encode(step, rows))
        assert sample.step == step and sample["d_hat"].tolist() == [1.0, 2.0] and sample.time == step * DT
    assert codec._fast_layout is not None
    step, d_hat = codec.decode_field(codec.encode(5, rows), "d_hat")  # one field, after the whole message's checks
    assert step == 5 and d_hat.tolist() == [1.0, 2.0]
    rows[1] = np.array([bad, 4.0])
    with pytest.raises(codecs.MessageError, match="NaN or inf"):
        codec.decode(codec.encode(5, rows))
    with pytest.raises(codecs.MessageError, match="NaN or inf"):
        codec.decode_field(codec.encode(5, rows), "d_hat")
    negative = codec.encode(0, [np.zeros(2)] * 3)
    negative = negative[:-64] + struct.pack("<d", -1.0) + negative[-56:]  # data[0], the step, = -1
    with pytest.raises(codecs.MessageError, match="not a non-negative integer"):
        codec.decode(negative)


def test_the_fast_path_of_a_stream_in_configured_order_gives_each_states_own_arrays(states):
    """A stream that lists exactly the configured joints, in their order: from the second message
    on each sample holds that message's values, stamp and step, in arrays of its own."""
    samples = [states.decode(state(JOINTS, [k, k + 0.5], [-k, 0.25], [2.0 * k, 1.0], step=k)) for k in (1, 2, 3)]
    assert states._fast_names is not None and states._fast_pick is None
    for k, sample in zip((1, 2, 3), samples):
        assert sample.step == k and sample.stamp_ns == codecs.step_time_ns(k, DT)
        assert sample.position.tolist() == [k, k + 0.5] and sample.velocity.tolist() == [-k, 0.25]
        assert sample.effort.tolist() == [2.0 * k, 1.0] and sample.position.flags.writeable
    samples[2].position[0] = 99.0
    assert samples[1].position[0] == 2.0 and samples[2].velocity.tolist() == [-3.0, 0.25]


def test_a_block_topics_publisher_keeps_thirty_seconds_of_blocks():
    assert topics.BLOCK_HISTORY_S == 30.0
    assert topics.block_publisher_qos(topics.CONTROLLER_STATE, 20, 0.001) == topics.Qos(depth=1500, transient_local=True)
    assert topics.block_publisher_qos(topics.CONTROLLER_STATE, 7, 0.001).depth == 4286  # rounded up: never less than 30 s
    assert topics.block_publisher_qos(topics.CONTROLLER_STATE, 1, 0.004).depth == 7500
    assert topics.block_publisher_qos(topics.CONTROLLER_STATE, 1000, 1.0).depth == 1


# ---- JointTrajectory, read from its bytes (the controller's goals) ---------------------------

def trajectory(names, points, stamp_ns=0, frame_id=""):
    """A JointTrajectory as a goal sender builds it: ``points`` as (time_from_start ns, fields)."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    message = JointTrajectory(joint_names=list(names))
    message.header.frame_id = frame_id
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp_ns, codecs.NANOSECONDS)
    for time_ns, fields in points:
        sec, nanosec = divmod(time_ns, codecs.NANOSECONDS)
        message.points.append(JointTrajectoryPoint(time_from_start=Duration(sec=sec, nanosec=nanosec), **fields))
    return message


TRAJECTORIES = {
    "positions, three joints in another order, a frame and a stamp": trajectory(
        ("joint3", "joint1", "joint2"), [(0, {"positions": [0.1, 0.2, 0.3]}), (250_000_000, {"positions": [0.4, 0.5, 0.6]})],
        stamp_ns=1_797_580_000_123_456_789, frame_id="base_link"),
    "quintic, 201 points": trajectory(JOINTS, [(i * 10_000_000, {"positions": [1.0 + i * 1e-3, 2.0], "velocities": [0.1, -0.2],
                                                                  "accelerations": [0.0, 0.5]}) for i in range(201)]),
    "positions, three joints, 50 points (a point of 4 mod 8 bytes: two layouts)": trajectory(
        ("joint1", "joint2", "joint3"), [(i * 20_000_000, {"positions": [0.01 * i, 0.2, 0.3]}) for i in range(50)]),
    "positions and velocities, one joint, 30 points": trajectory(
        ("joint1",), [(i * 5_000_000, {"positions": [0.5], "velocities": [0.0]}) for i in range(30)]),
    "effort in one point": trajectory(JOINTS, [(0, {"positions": [1.0, 2.0]}), (1, {"positions": [1.0, 2.0], "effort": [3.0, 4.0]})]),
    "velocities in some points only": trajectory(JOINTS, [(0, {"positions": [1.0, 2.0], "velocities": [0.0, 0.0]}),
                                                          (5, {"positions": [1.0, 2.0]})]),
    "a point of three positions": trajectory(JOINTS, [(0, {"positions": [1.0, 2.0, 3.0]})]),
    "no points": trajectory(JOINTS, []),
    "a negative time_from_start and NaN": trajectory(JOINTS, [(-1, {"positions": [math.nan, 2.0]})]),
}


@pytest.mark.parametrize("case", TRAJECTORIES)
def test_a_joint_trajectory_read_from_its_bytes_is_the_message_rclpy_serialized(case):
    from fts_control.logic.joint_trajectory import POINT_FIELDS, TrajectoryArrays
    from fts_control.wire.cdr import read_joint_trajectory

    message = TRAJECTORIES[case]
    expected, read = TrajectoryArrays.of_message(message), read_joint_trajectory(serialize_message(message))
    assert (read.joint_names, read.stamp_ns) == (expected.joint_names, expected.stamp_ns)
    assert np.array_equal(read.times_from_start_ns, expected.times_from_start_ns)
    for name in POINT_FIELDS:
        assert np.array_equal(read.sizes[name], expected.sizes[name]), name
        assert np.array_equal(read.values[name], expected.values[name], equal_nan=True), name


@pytest.mark.parametrize("case", TRAJECTORIES)
def test_a_goal_from_the_bytes_is_the_goal_from_the_message_or_the_same_rejection(case):
    from fts_control.logic.joint_trajectory import GoalError, JointTrajectoryGoal
    from fts_control.wire.cdr import read_joint_trajectory

    message, joints = TRAJECTORIES[case], sorted(TRAJECTORIES[case].joint_names)
    now_ns = 1_797_580_000_000_000_000
    outcomes = []
    moving = {"allow_nonzero_velocity_at_end": True}  # the controller's default: streamed goals end in motion
    for build in (lambda: JointTrajectoryGoal.from_message(message, joints, now_ns, **moving),
                  lambda: JointTrajectoryGoal.from_arrays(read_joint_trajectory(serialize_message(message)), joints, now_ns,
                                                          **moving)):
        try:
            goal = build()
        except GoalError as error:
            outcomes.append(str(error))
        else:
            outcomes.append((goal.start_ns, goal.times_ns.tolist(), goal.positions.tolist(),
                             None if goal.velocities is None else goal.velocities.tolist()))
    assert outcomes[0] == outcomes[1]
    valid = case.startswith(("positions", "quintic"))
    assert isinstance(outcomes[0], tuple) == valid, outcomes[0]


def test_a_truncated_or_corrupt_joint_trajectory_is_a_cdr_error():
    from fts_control.wire.cdr import CdrError, read_joint_trajectory

    raw = serialize_message(TRAJECTORIES["quintic, 201 points"])
    whole = read_joint_trajectory(raw)
    decoded = []
    for end in range(0, len(raw), 7):
        try:
            read = read_joint_trajectory(raw[:end])
        except CdrError:
            decoded.append(False)
        else:  # only the serializer's slack after the last point was cut (rclpy's buffer is larger)
            assert np.array_equal(read.values["accelerations"], whole.values["accelerations"]), end
            decoded.append(True)
    first = decoded.index(True)
    assert first * 7 > 201 * 80 and not any(decoded[:first]) and all(decoded[first:])  # 201 points of 80+ bytes
    huge = bytearray(raw)
    offset = raw.index(struct.pack("<I", 201))  # the points' count
    huge[offset:offset + 4] = struct.pack("<I", 0xFFFFFFFF)
    with pytest.raises(CdrError, match="points cannot fit"):
        read_joint_trajectory(bytes(huge))
    with pytest.raises(CdrError, match="not little-endian"):
        read_joint_trajectory(b"\x00\x00" + raw[2:])
