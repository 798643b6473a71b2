"""The topic contract: conversions by joint name, and rejection of malformed messages."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from fts_control import messages as m

JOINTS = ("joint1", "joint2")
DT = 0.001


def state(names, position, velocity=None, effort=None, step=7):
    message = JointState(name=list(names), position=list(position),
                         velocity=list(velocity if velocity is not None else position),
                         effort=list(effort if effort is not None else position))
    message.header.stamp = m.time_message(step * DT)
    return message


def test_joint_state_round_trip_keeps_step_and_values():
    message = m.joint_state_message(JOINTS, 1234, DT, np.array([1.0, 2.0]), np.array([3.0, 4.0]), np.array([5.0, 6.0]))
    sample = m.joint_sample(message, m.JointIndex(JOINTS), DT)
    assert sample.step == 1234 and sample.time == pytest.approx(1.234)
    assert sample.position.tolist() == [1.0, 2.0] and sample.effort.tolist() == [5.0, 6.0]


def test_joint_order_is_by_name_with_shuffled_and_extra_joints():
    message = state(["gripper", "joint2", "joint1"], [9.0, 2.0, 1.0])
    sample = m.joint_sample(message, m.JointIndex(JOINTS), DT)
    assert sample.position.tolist() == [1.0, 2.0]


def test_missing_configured_joint_is_rejected():
    with pytest.raises(m.MessageError, match="joint2"):
        m.joint_sample(state(["joint1", "gripper"], [1.0, 2.0]), m.JointIndex(JOINTS), DT)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_state_is_rejected(bad):
    with pytest.raises(m.MessageError, match="NaN or inf"):
        m.joint_sample(state(JOINTS, [1.0, bad]), m.JointIndex(JOINTS), DT)


def test_wrong_length_state_is_rejected():
    message = state(JOINTS, [1.0, 2.0], velocity=[1.0])
    with pytest.raises(m.MessageError, match="expected 2"):
        m.joint_sample(message, m.JointIndex(JOINTS), DT)


def test_stamped_array_round_trip_by_field_and_joint_name():
    rows = [np.array([1.0, 2.0]), np.array([3.0, 4.0]), np.array([5.0, 6.0])]
    message = m.stamped_array_message(m.DESIRED_TRAJECTORY, ("joint2", "joint1"), 42, DT, rows)
    assert message.layout.data_offset == 2 and message.data[0] == 42.0
    sample = m.stamped_array(message, m.DESIRED_TRAJECTORY, m.JointIndex(JOINTS))
    assert sample.step == 42
    assert sample["q_d"].tolist() == [2.0, 1.0] and sample["ddq_d"].tolist() == [6.0, 5.0]


def test_stamped_array_faults_are_rejected():
    joints = m.JointIndex(JOINTS)
    good = m.stamped_array_message(m.DISTURBANCE_ESTIMATE, JOINTS, 3, DT, [np.zeros(2)] * 3)
    short = Float64MultiArray(layout=good.layout, data=list(good.data)[:-1])
    with pytest.raises(m.MessageError):
        m.stamped_array(short, m.DISTURBANCE_ESTIMATE, joints)
    with pytest.raises(m.MessageError):
        m.stamped_array(Float64MultiArray(data=[0.0, 0.0]), m.DISTURBANCE_ESTIMATE, joints)
    nan = Float64MultiArray(layout=good.layout, data=[3.0, 0.003, math.nan, *list(good.data)[3:]])
    with pytest.raises(m.MessageError):
        m.stamped_array(nan, m.DISTURBANCE_ESTIMATE, joints)
    with pytest.raises(m.MessageError):  # a trajectory message is not an estimate
        m.stamped_array(m.stamped_array_message(m.DESIRED_TRAJECTORY, JOINTS, 3, DT, [np.zeros(2)] * 3),
                        m.DISTURBANCE_ESTIMATE, joints)


def test_plain_command_is_n_values_in_joint_order():
    message = m.command_message(np.array([1.5, -2.5]))
    assert list(message.data) == [1.5, -2.5] and message.layout.dim == []
    assert m.command_values(message, m.JointIndex(JOINTS)).tolist() == [1.5, -2.5]
    with pytest.raises(m.MessageError):
        m.command_values(Float64MultiArray(data=[1.0, 2.0, 3.0]), m.JointIndex(JOINTS))


def test_topic_table_names_every_topic_once():
    assert set(m.TOPICS) == {"/joint_states", "/desired_trajectory", "/disturbance_estimate",
                             "/effort_controller/commands", "/controller/command_stamped",
                             "/controller/internals", "/fts_control/status"}
    assert m.TOPICS["/joint_states"].type_name == "sensor_msgs/msg/JointState"
