"""FollowJointTrajectory's decisions without ROS: which goal is refused with which code, the
tolerances a goal runs under, and when it succeeds, aborts, is preempted or canceled."""

from __future__ import annotations

from types import SimpleNamespace as NS

import numpy as np
import pytest

from fts_control.logic.trajectory_action import (
    Constraints,
    ErrorCode,
    GoalExecution,
    GoalRefused,
    GoalRequest,
    GoalState,
    Verdict,
)

JOINTS = ("joint1", "joint2")
S = 1_000_000_000  # ns
NOW = 100 * S
DEFAULTS = Constraints(trajectory=np.array([0.0, 0.0]), goal=np.array([0.0, 0.0]), stopped_velocity=0.01, goal_time_ns=0)


def duration(ns: int) -> NS:
    return NS(sec=ns // S, nanosec=ns % S)


def point(positions, t_ns, velocities=()) -> NS:
    return NS(positions=list(positions), velocities=list(velocities), accelerations=[], effort=[],
              time_from_start=duration(t_ns))


def goal_message(points=None, joint_names=JOINTS, stamp_ns=0, path_tolerance=(), goal_tolerance=(),
                 goal_time_ns=0, multi_dof_points=()) -> NS:
    if points is None:
        points = [point([0.5, 1.0], 1 * S), point([1.0, 0.0], 2 * S)]
    trajectory = NS(header=NS(stamp=duration(stamp_ns)), joint_names=list(joint_names), points=list(points))
    return NS(trajectory=trajectory, multi_dof_trajectory=NS(joint_names=[], points=list(multi_dof_points)),
              path_tolerance=list(path_tolerance), goal_tolerance=list(goal_tolerance),
              goal_time_tolerance=duration(goal_time_ns))


def tolerance(name, position=0.0, velocity=0.0) -> NS:
    return NS(name=name, position=position, velocity=velocity, acceleration=0.0)


def request(message=None, **kwargs) -> GoalRequest:
    return GoalRequest.from_message(goal_message() if message is None else message, JOINTS, NOW, DEFAULTS, **kwargs)


def refusal(message, **kwargs) -> GoalRefused:
    with pytest.raises(GoalRefused) as caught:
        request(message, **kwargs)
    return caught.value


# ---- refused goals ---------------------------------------------------------------------------

@pytest.mark.parametrize("joint_names", [("joint1",), ("joint1", "joint3"), ("joint1", "joint1"), ("joint1", "joint2", "joint3")])
def test_goals_not_naming_exactly_the_controllers_joints_are_invalid_joints(joint_names):
    points = [point([0.0] * len(joint_names), S)]
    error = refusal(goal_message(points, joint_names=joint_names))
    assert error.error_code is ErrorCode.INVALID_JOINTS
    assert str(list(JOINTS)) in str(error)


def test_a_multi_dof_trajectory_is_invalid_joints():
    assert refusal(goal_message(multi_dof_points=[NS()])).error_code is ErrorCode.INVALID_JOINTS


def test_a_stamped_goal_that_ends_before_now_is_an_old_header_timestamp():
    error = refusal(goal_message(stamp_ns=NOW - 3 * S))  # ends at now - 1 s
    assert error.error_code is ErrorCode.OLD_HEADER_TIMESTAMP
    assert "1.000000000 s before now" in str(error)
    assert request(goal_message(stamp_ns=NOW - 2 * S)).trajectory.start_ns == NOW - 2 * S  # ends now: accepted


@pytest.mark.parametrize("points, says", [
    ([], "no points"),
    ([point([0.0, float("nan")], S)], "NaN or inf"),
    ([point([0.0, 0.0], 2 * S), point([1.0, 1.0], 2 * S)], "not strictly increasing"),
    ([point([0.0, 0.0], 2 * S), point([1.0, 1.0], 1 * S)], "not strictly increasing"),
    ([point([0.0], S)], "has 1 values, expected 2"),
])
def test_malformed_trajectories_are_invalid_goals_that_say_why(points, says):
    error = refusal(goal_message(points))
    assert error.error_code is ErrorCode.INVALID_GOAL
    assert says in str(error)


def test_positions_beyond_the_urdf_limits_are_invalid_goals():
    limits = (np.array([-1.0, -2.0]), np.array([1.0, 2.0]))
    error = refusal(goal_message([point([0.5, 1.0], S), point([0.5, 2.5], 2 * S)]), position_limits=limits)
    assert error.error_code is ErrorCode.INVALID_GOAL
    assert str(error) == "points[1] puts joint 'joint2' at 2.5 rad, outside its URDF limits [-2, 2] rad"
    assert request(goal_message([point([1.0, -2.0], S)]), position_limits=limits).trajectory.end_ns == NOW + S


@pytest.mark.parametrize("entries, code", [
    ([tolerance("joint9", 0.1)], ErrorCode.INVALID_JOINTS),
    ([tolerance("joint1", -0.5)], ErrorCode.INVALID_GOAL),
    ([tolerance("joint1", 0.1), tolerance("joint1", 0.2)], ErrorCode.INVALID_GOAL),
])
def test_malformed_tolerances_are_refused(entries, code):
    assert refusal(goal_message(path_tolerance=entries)).error_code is code
    assert refusal(goal_message(goal_tolerance=entries)).error_code is code


# ---- tolerances -------------------------------------------------------------------------------

def test_tolerances_replace_keep_or_erase_the_defaults_per_joint():
    defaults = Constraints(np.array([0.1, 0.2]), np.array([0.01, 0.02]), 0.05, 3 * S)
    message = goal_message(path_tolerance=[tolerance("joint2", 0.5, 1.5)],
                           goal_tolerance=[tolerance("joint1", -1.0, -1.0), tolerance("joint2", 0.0, 0.3)])
    got = GoalRequest.from_message(message, JOINTS, NOW, defaults)
    assert got.path.position.tolist() == [0.1, 0.5] and got.path.velocity.tolist() == [0.0, 1.5]
    assert got.goal.position.tolist() == [0.0, 0.02] and got.goal.velocity.tolist() == [0.0, 0.3]
    assert got.goal_time_ns == 3 * S
    assert GoalRequest.from_message(goal_message(goal_time_ns=S // 2), JOINTS, NOW, defaults).goal_time_ns == S // 2


# ---- the goal's state machine ------------------------------------------------------------------

def execution(**kwargs) -> GoalExecution:
    return GoalExecution(request(goal_message(**kwargs)))


ZERO = np.zeros(2)


def test_within_the_path_tolerance_the_goal_stays_active_and_beyond_it_aborts_naming_the_joint():
    run = execution(path_tolerance=[tolerance("joint1", 0.1), tolerance("joint2", 0.1)])
    desired = np.array([0.5, 1.0])
    assert run.check(NOW + S, desired, ZERO, desired + [0.1, -0.1], ZERO) is None
    verdict = run.check(NOW + S + 1, desired, ZERO, desired + [0.0, 0.25], ZERO)
    assert verdict == Verdict(GoalState.ABORTED, ErrorCode.PATH_TOLERANCE_VIOLATED,
                              "path tolerance violated at 1.000000001 s into the trajectory: joint2: position error "
                              "-0.25 rad beyond tolerance 0.1 rad")
    assert run.check(NOW + 2 * S, desired, ZERO, desired, ZERO) is verdict  # final


def test_at_the_end_within_the_goal_tolerance_and_stopped_the_goal_succeeds():
    run = execution(goal_tolerance=[tolerance("joint1", 0.02), tolerance("joint2", 0.02)])
    last = np.array([1.0, 0.0])
    assert run.check(NOW + 2 * S, last, ZERO, last + 0.05, ZERO) is None  # outside, no goal time: waits
    assert run.check(NOW + 2 * S, last, ZERO, last + 0.01, np.array([0.0, 0.02])) is None  # still moving (0.01 rad/s)
    assert run.check(NOW + 9 * S, last, ZERO, last + 0.01, np.array([0.0, 0.005])) == Verdict(
        GoalState.SUCCEEDED, ErrorCode.SUCCESSFUL)
    assert run.state is GoalState.SUCCEEDED


def test_outside_the_goal_tolerance_after_the_goal_time_the_goal_aborts():
    run = execution(goal_tolerance=[tolerance("joint1", 0.02)], goal_time_ns=S // 2)
    last = np.array([1.0, 0.0])
    assert run.check(NOW + 2 * S + S // 2, last, ZERO, last + 0.03, ZERO) is None
    verdict = run.check(NOW + 2 * S + S // 2 + 1, last, ZERO, last + 0.03, ZERO)
    assert verdict.state is GoalState.ABORTED and verdict.error_code is ErrorCode.GOAL_TOLERANCE_VIOLATED
    assert verdict.error_string.endswith("joint1: position error -0.03 rad beyond tolerance 0.02 rad")


def test_from_the_last_points_time_only_the_goal_tolerance_counts():
    run = execution(path_tolerance=[tolerance("joint1", 0.01)])  # no goal position tolerance: stopped is enough
    last = np.array([1.0, 0.0])
    assert run.check(NOW + 2 * S, last, ZERO, last + 0.5, ZERO) == Verdict(GoalState.SUCCEEDED, ErrorCode.SUCCESSFUL)


def test_preempted_and_canceled_goals_end_with_their_codes_and_stay_ended():
    run = execution()
    assert run.preempt("a new goal replaced it") == Verdict(GoalState.PREEMPTED, ErrorCode.INVALID_GOAL,
                                                            "preempted: a new goal replaced it")
    assert run.cancel().state is GoalState.PREEMPTED
    other = execution()
    assert other.cancel() == Verdict(GoalState.CANCELED, ErrorCode.SUCCESSFUL, "canceled: holding the position")
    assert other.check(NOW + 9 * S, ZERO, ZERO, ZERO, ZERO).state is GoalState.CANCELED
