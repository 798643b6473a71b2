"""The FollowJointTrajectory action and the controller state with mujoco_arm_node at 1 kHz (the
full set at 250 Hz: test_follow_joint_trajectory.py)."""

from __future__ import annotations

import pytest

from test_follow_joint_trajectory import (
    check_a_two_point_goal_succeeds_at_its_last_point, check_the_controller_state_is_reference_feedback_error_and_output,
    started_graph,
)

pytestmark = pytest.mark.ros  # every test here needs ROS 2


@pytest.fixture(scope="module")
def client(node_launcher, tmp_path_factory):
    yield from started_graph(node_launcher, tmp_path_factory, 1000.0)


def test_a_two_point_goal_succeeds_and_the_arm_ends_at_its_last_point(client):
    check_a_two_point_goal_succeeds_at_its_last_point(client)


def test_the_controller_state_shows_reference_feedback_error_and_output_with_upstreams_type(client):
    check_the_controller_state_is_reference_feedback_error_and_output(client)
