"""Goals as joint_trajectory_controller takes them, built from real trajectory_msgs messages:
the spline JTC chooses, exact values at the points, the analytic splines between them, hold
after the end, replacement from a goal's start time, and every malformed goal rejected with a
message that names the problem."""

from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Duration, Time
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from fts_control.logic.joint_trajectory import (
    GoalError,
    JointTrajectoryGoal,
    StateBefore,
    TrajectoryFollower,
)

pytestmark = pytest.mark.ros  # every test here needs ROS 2

JOINTS = ("shoulder", "elbow")
S = 1_000_000_000  # ns per s
NOW = 100 * S


def duration(ns: int) -> Duration:
    return Duration(sec=ns // S, nanosec=ns % S)


def message(times_ns, positions, velocities=None, accelerations=None, names=JOINTS, stamp_ns=0,
            effort=None) -> JointTrajectory:
    """A JointTrajectory as a goal sender (MoveIt, a script) would build it."""
    points = []
    for i, t in enumerate(times_ns):
        point = JointTrajectoryPoint(positions=[float(x) for x in positions[i]], time_from_start=duration(t))
        if velocities is not None:
            point.velocities = [float(x) for x in velocities[i]]
        if accelerations is not None:
            point.accelerations = [float(x) for x in accelerations[i]]
        if effort is not None:
            point.effort = [float(x) for x in effort[i]]
        points.append(point)
    trajectory = JointTrajectory(joint_names=list(names), points=points)
    trajectory.header.stamp = Time(sec=stamp_ns // S, nanosec=stamp_ns % S)
    return trajectory


def goal(times_ns, positions, velocities=None, accelerations=None, allow_nonzero_velocity_at_end=False,
         **kwargs) -> JointTrajectoryGoal:
    """The goal of ``message(...)`` received at NOW."""
    return JointTrajectoryGoal.from_message(message(times_ns, positions, velocities, accelerations, **kwargs), JOINTS,
                                            NOW, allow_nonzero_velocity_at_end=allow_nonzero_velocity_at_end)


def random_message(rng, kind: str, n: int, k: int, names) -> JointTrajectory:
    times = np.cumsum(rng.integers(1_000_000, 300_000_000, size=k))  # 1 ms to 0.3 s apart, first > 0
    positions = rng.normal(size=(k, n))
    velocities = rng.normal(size=(k, n)) if kind != "linear" else None
    accelerations = rng.normal(size=(k, n)) * 10 if kind == "quintic" else None
    if velocities is not None:
        velocities[-1] = 0.0  # JTC: a goal ends at rest
    return message(times.tolist(), positions, velocities, accelerations, names=names)


def follower_holding(position, t_ns=NOW, joints=JOINTS) -> TrajectoryFollower:
    follower = TrajectoryFollower(joints)
    follower.hold(np.asarray(position, dtype=float), t_ns)
    return follower


# --------------------------------------------------------------------------------------------
# The spline JTC chooses, and its values
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("carried, expected", [
    ((), "linear"), (("velocities",), "cubic"), (("velocities", "accelerations"), "quintic")])
def test_the_spline_is_chosen_by_what_the_points_carry(carried, expected):
    values = {name: [[0.0, 0.0], [0.0, 0.0]] if name in carried else None for name in ("velocities", "accelerations")}
    built = goal([S, 2 * S], [[0.0, 1.0], [1.0, 2.0]], values["velocities"], values["accelerations"])
    assert built.interpolation == expected
    assert (built.velocities is None) == ("velocities" not in carried)
    assert (built.accelerations is None) == ("accelerations" not in carried)


@pytest.mark.parametrize("kind", ["linear", "cubic", "quintic"])
@pytest.mark.parametrize("n", [2, 7])
def test_a_sample_at_a_point_s_time_is_that_point_exactly(kind, n):
    rng = np.random.default_rng([n, len(kind)])
    names = [f"joint{i}" for i in range(n)]
    for _ in range(5):
        built = JointTrajectoryGoal.from_message(random_message(rng, kind, n, 40, names), names, NOW)
        follower = follower_holding(rng.normal(size=n), NOW, names)
        follower.accept(built)
        for i, t in enumerate(built.times_ns.tolist()):
            for q, dq, ddq in (follower.sample(t), built.sample(t)):
                assert (q == built.positions[i]).all()
                if built.velocities is not None:
                    assert (dq == built.velocities[i]).all()
                if built.accelerations is not None:
                    assert (ddq == built.accelerations[i]).all()


@pytest.mark.parametrize("kind", ["linear", "cubic", "quintic"])
def test_a_goal_starts_exactly_from_the_state_before_it(kind):
    rng = np.random.default_rng(7)
    built = JointTrajectoryGoal.from_message(random_message(rng, kind, 2, 3, JOINTS), JOINTS, NOW)
    state = StateBefore(NOW, rng.normal(size=2), rng.normal(size=2), rng.normal(size=2))
    q, dq, ddq = built.sample(NOW, state)
    assert (q == state.position).all()
    if kind != "linear":
        assert (dq == state.velocity).all()
    if kind == "quintic":
        assert (ddq == state.acceleration).all()


def test_a_cubic_midpoint_is_the_hermite_value():
    # p(T/2) = (p0 + p1)/2 + T (v0 - v1)/8
    p0, p1, v0, v1, T = np.array([0.3, -1.0]), np.array([1.1, 2.0]), np.array([0.5, -2.0]), np.array([-1.5, 0.25]), 0.8
    built = goal([0, int(T * S)], [p0, p1], [v0, v1], allow_nonzero_velocity_at_end=True)
    q, dq, ddq = built.sample(NOW + int(T * S) // 2)
    np.testing.assert_allclose(q, (p0 + p1) / 2 + T * (v0 - v1) / 8, rtol=0, atol=1e-14)
    np.testing.assert_allclose(dq, 1.5 * (p1 - p0) / T - (v0 + v1) / 4, rtol=0, atol=1e-13)
    np.testing.assert_allclose(ddq, (v1 - v0) / T, rtol=0, atol=1e-13)


def test_a_quintic_through_samples_of_a_quintic_polynomial_reproduces_it():
    c = np.array([[0.2, -1.0, 0.5, 2.0, -3.0, 1.5], [-0.7, 0.3, -2.0, 1.0, 0.4, -0.9]])  # per joint, powers 0..5

    def polynomial(t):
        powers = t ** np.arange(6)
        velocity = np.arange(1, 6) * t ** np.arange(5)
        acceleration = np.arange(2, 6) * np.arange(1, 5) * t ** np.arange(4)
        return c @ powers, c[:, 1:] @ velocity, c[:, 2:] @ acceleration

    times = [0, 400_000_000, 700_000_000, 1_300_000_000]
    knots = [polynomial(t / S) for t in times]
    built = goal(times, [k[0] for k in knots], [k[1] for k in knots], [k[2] for k in knots],
                 allow_nonzero_velocity_at_end=True)
    assert built.interpolation == "quintic"
    for t in np.linspace(0, times[-1] - 1, 97).astype(np.int64).tolist():
        for sampled, expected in zip(built.sample(NOW + t), polynomial(t / S)):
            np.testing.assert_allclose(sampled, expected, rtol=0, atol=1e-12)


def test_a_cubic_through_samples_of_a_cubic_polynomial_reproduces_it():
    c = np.array([[1.0, -0.5, 2.0, -1.0], [0.0, 1.0, -3.0, 0.5]])
    times = [0, 250_000_000, 1_000_000_000]
    built = goal(times, [c @ (t / S) ** np.arange(4) for t in times],
                 [c[:, 1:] @ (np.arange(1, 4) * (t / S) ** np.arange(3)) for t in times], allow_nonzero_velocity_at_end=True)
    for t in (0.1, 0.3, 0.77):
        q, _dq, ddq = built.sample(NOW + int(t * S))
        np.testing.assert_allclose(q, c @ t ** np.arange(4), rtol=0, atol=1e-12)
        np.testing.assert_allclose(ddq, c[:, 2:] @ (np.array([2.0, 6.0]) * t ** np.arange(2)), rtol=0, atol=1e-12)


def test_a_linear_goal_moves_at_the_slope_with_zero_acceleration():
    built = goal([S, 3 * S], [[0.0, 1.0], [1.0, -3.0]])
    q, dq, ddq = built.sample(NOW + 2 * S)
    np.testing.assert_allclose(q, [0.5, -1.0], rtol=0, atol=1e-15)
    assert dq.tolist() == [0.5, -2.0]
    assert ddq.tolist() == [0.0, 0.0]


def test_after_the_last_point_its_position_is_held_at_rest():
    built = goal([S, 2 * S], [[0.0, 1.0], [0.4, -0.2]], [[1.0, 1.0], [0.0, 0.0]], [[0.0, 0.0], [2.0, -1.0]])
    for t in (2 * S + 1, 5 * S, 10**6 * S):
        q, dq, ddq = built.sample(NOW + t)
        assert q.tolist() == [0.4, -0.2] and dq.tolist() == [0.0, 0.0] and ddq.tolist() == [0.0, 0.0]
    assert built.sample(NOW + 2 * S)[2].tolist() == [2.0, -1.0]  # at the last point's time: the point as given


def test_a_zero_stamp_starts_now_and_a_stamp_starts_then():
    now_goal = goal([0, S], [[0.0, 0.0], [1.0, 1.0]])
    assert now_goal.start_ns == NOW and now_goal.times_ns.tolist() == [NOW, NOW + S] and now_goal.end_ns == NOW + S
    stamped = goal([S // 2, S], [[0.0, 0.0], [1.0, 1.0]], stamp_ns=NOW + 3 * S)
    assert stamped.start_ns == NOW + 3 * S and stamped.times_ns.tolist() == [NOW + 3 * S + S // 2, NOW + 4 * S]


def test_joints_in_another_order_are_mapped_by_name():
    swapped = goal([S], [[2.0, 1.0]], [[0.0, 0.0]], [[-2.0, -1.0]], names=("elbow", "shoulder"))
    assert swapped.joint_names == JOINTS
    assert swapped.positions.tolist() == [[1.0, 2.0]]
    assert swapped.accelerations.tolist() == [[-1.0, -2.0]]


def test_the_goal_s_arrays_are_read_only():
    built = goal([S], [[1.0, 2.0]])
    with pytest.raises(ValueError):
        built.positions[0, 0] = 5.0


# --------------------------------------------------------------------------------------------
# The follower: hold, replacement from a goal's start, continuity
# --------------------------------------------------------------------------------------------

def test_before_the_first_point_the_goal_interpolates_from_the_held_state():
    follower = follower_holding([0.2, -0.4])
    follower.accept(goal([2 * S], [[1.0, 0.6]], [[0.0, 0.0]]))  # cubic, first point 2 s after now
    q, dq, ddq = follower.sample(NOW)  # the held state, and the cubic's 6 (p1 - p0) / T^2
    assert q.tolist() == [0.2, -0.4] and dq.tolist() == [0.0, 0.0]
    np.testing.assert_allclose(ddq, [1.2, 1.5], rtol=0, atol=1e-15)
    q, dq, _ = follower.sample(NOW + S)  # cubic from rest to rest: the midpoint is the mean, at 1.5 (p1 - p0) / T
    np.testing.assert_allclose(q, [0.6, 0.1], rtol=0, atol=1e-15)
    np.testing.assert_allclose(dq, [0.6, 0.75], rtol=0, atol=1e-15)
    assert follower.sample(NOW + 2 * S)[0].tolist() == [1.0, 0.6]


def test_a_linear_goal_interpolates_linearly_from_the_held_state():
    follower = follower_holding([0.0, 1.0])
    follower.accept(goal([2 * S, 3 * S], [[1.0, 0.0], [1.0, 0.0]]))
    q, dq, ddq = follower.sample(NOW + S)
    assert q.tolist() == [0.5, 0.5] and dq.tolist() == [0.5, -0.5] and ddq.tolist() == [0.0, 0.0]


def test_with_no_goal_the_first_state_is_held():
    follower = follower_holding([0.3, 0.1])
    for t in (NOW, NOW + S):
        assert [x.tolist() for x in follower.sample(t)] == [[0.3, 0.1], [0.0, 0.0], [0.0, 0.0]]
    assert not follower.covers(NOW + S) and follower.active_goal_end_ns is None


def test_the_previous_goal_stays_in_effect_until_the_new_goal_starts():
    follower = follower_holding([0.0, 0.0])
    first = goal([0, 10 * S], [[0.0, 0.0], [10.0, -10.0]])  # linear, 1 rad/s
    follower.accept(first)
    follower.sample(NOW + S)
    second = goal([S], [[0.0, 0.0]], stamp_ns=NOW + 4 * S)  # starts at NOW + 4 s, at zero 1 s later
    follower.accept(second)
    assert follower.sample(NOW + 3 * S)[0].tolist() == [3.0, -3.0]  # the first goal still
    assert follower.goal_at(NOW + 3 * S) is first and follower.goal_at(NOW + 4 * S) is second
    q, dq, _ = follower.sample(NOW + 4 * S)  # the second, from the first's sample at its start
    assert q.tolist() == [4.0, -4.0] and dq.tolist() == [-4.0, 4.0]
    assert follower.sample(NOW + 5 * S)[0].tolist() == [0.0, 0.0]
    assert follower.sample(NOW + 7 * S)[0].tolist() == [0.0, 0.0]  # the second's end is held, not the first goal


def test_a_new_goal_continues_from_the_previous_desired_state():
    rng = np.random.default_rng(3)
    follower = follower_holding([0.0, 0.0])
    first = JointTrajectoryGoal.from_message(random_message(rng, "quintic", 2, 20, JOINTS), JOINTS, NOW)
    follower.accept(first)
    switch = NOW + 1_234_567_891
    expected = first.sample(switch)
    follower.accept(goal([S], [[1.0, 1.0]], [[0.0, 0.0]], [[0.0, 0.0]], stamp_ns=switch))
    for sampled, before in zip(follower.sample(switch), expected):
        assert (sampled == before).all()


def test_a_later_received_goal_replaces_a_queued_one():
    follower = follower_holding([0.0, 0.0])
    queued = goal([S], [[5.0, 5.0]], stamp_ns=NOW + 6 * S)
    follower.accept(queued)
    assert follower.pending_goals == 1
    replacing = goal([S], [[-1.0, -1.0]], stamp_ns=NOW + 2 * S)
    follower.accept(replacing)
    assert follower.goal_at(NOW + 10 * S) is replacing
    assert follower.sample(NOW + 10 * S)[0].tolist() == [-1.0, -1.0]


def test_a_goal_queued_before_a_later_one_runs_until_it():
    follower = follower_holding([0.0, 0.0])
    early = goal([S], [[5.0, 5.0]], stamp_ns=NOW + 2 * S)
    late = goal([S], [[-1.0, -1.0]], stamp_ns=NOW + 6 * S)
    follower.accept(early)
    follower.accept(late)
    assert follower.goal_at(NOW + 4 * S) is early and follower.sample(NOW + 4 * S)[0].tolist() == [5.0, 5.0]
    assert follower.goal_at(NOW + 8 * S) is late


def test_a_goal_stamped_in_the_past_starts_from_the_present():
    follower = follower_holding([0.0, 0.0])
    follower.sample(NOW + 5 * S)
    late = JointTrajectoryGoal.from_message(message([8 * S], [[3.0, 3.0]], stamp_ns=NOW), JOINTS, NOW + 5 * S)
    follower.accept(late)
    assert follower.sample(NOW + 5 * S)[0].tolist() == [0.0, 0.0]  # the hold, at the present
    q, dq, _ = follower.sample(NOW + 6 * S + S // 2)  # linear from (NOW + 5 s, 0) to (NOW + 8 s, 3)
    np.testing.assert_allclose(q, [1.5, 1.5], rtol=0, atol=1e-15)
    assert dq.tolist() == [1.0, 1.0]


def test_covers_is_true_from_a_goal_s_start_through_its_last_point():
    follower = follower_holding([0.0, 0.0])
    built = goal([S, 2 * S], [[1.0, 1.0], [2.0, 2.0]], stamp_ns=NOW + S)
    follower.accept(built)
    assert not follower.covers(NOW + S - 1)
    assert follower.covers(NOW + S) and follower.covers(NOW + 2 * S) and follower.covers(built.end_ns)
    assert not follower.covers(built.end_ns + 1)
    follower.sample(NOW + 3 * S)
    assert follower.active_goal_end_ns == built.end_ns


def test_only_what_can_still_matter_is_kept():
    follower = follower_holding([0.0, 0.0])
    for i in range(200):
        follower.accept(goal([S // 10], [[float(i), 0.0]], stamp_ns=NOW + i * S // 10))
        follower.sample(NOW + i * S // 10)
    assert len(follower._entries) == 1
    with pytest.raises(ValueError, match="precedes"):
        follower.sample(NOW)


def test_samples_are_fresh_arrays():
    follower = follower_holding([0.5, 0.5])
    follower.accept(goal([S, 2 * S], [[1.0, 1.0], [2.0, 2.0]]))
    for t in (NOW, NOW + S // 2, NOW + S, NOW + 3 * S):
        first = follower.sample(t)
        kept = [x.copy() for x in first]
        for x in first:
            x += 100.0
        assert all((x == y).all() for x, y in zip(follower.sample(t), kept))


def test_a_goal_before_any_state_and_a_goal_for_other_joints_are_refused():
    with pytest.raises(RuntimeError, match="hold"):
        TrajectoryFollower(JOINTS).accept(goal([S], [[1.0, 1.0]]))
    other = JointTrajectoryGoal.from_message(message([S], [[1.0, 1.0]], names=("a", "b")), ("a", "b"), NOW)
    with pytest.raises(ValueError, match="joints"):
        follower_holding([0.0, 0.0]).accept(other)
    with pytest.raises(ValueError, match="no state"):
        TrajectoryFollower(JOINTS).sample(NOW)


# --------------------------------------------------------------------------------------------
# Rejected goals
# --------------------------------------------------------------------------------------------

GOOD_TIMES = [S, 2 * S]
GOOD_POSITIONS = [[0.0, 0.0], [1.0, 1.0]]


@pytest.mark.parametrize("kwargs, problem", [
    ({"names": ("shoulder",), "positions": [[0.0], [1.0]]}, r"lack the controller's joint\(s\) \['elbow'\]"),
    ({"names": ("shoulder", "elbow", "wrist"), "positions": [[0.0] * 3, [1.0] * 3]}, r"\['wrist'\] that the controller does not have"),
    ({"names": ("shoulder", "shoulder")}, r"duplicates \['shoulder'\]"),
    ({"times_ns": [], "positions": []}, "no points"),
    ({"times_ns": [S, S]}, r"not strictly increasing: points\[1\] at 1\.000000000 s is not after points\[0\] at 1\.000000000 s"),
    ({"times_ns": [2 * S, S]}, "not strictly increasing"),
    ({"positions": [[0.0, 0.0], [1.0]]}, r"points\[1\]\.positions has 1 values, expected 2"),
    ({"positions": [[0.0, 0.0], []]}, r"points\[1\]\.positions is empty"),
    ({"velocities": [[0.0, 0.0], []]}, r"velocities are mixed: points\[0\] has 2 velocities but points\[1\] has none"),
    ({"velocities": [[0.0, 0.0], [0.0, 0.0]], "accelerations": [[], [0.0, 0.0]]}, "accelerations are mixed"),
    ({"velocities": [[0.0], [0.0]]}, r"points\[0\]\.velocities has 1 values, expected 2"),
    ({"accelerations": [[0.0, 0.0], [0.0, 0.0]]}, "accelerations but no velocities"),
    ({"positions": [[0.0, float("nan")], [1.0, 1.0]]}, r"points\[0\]\.positions contains NaN or inf"),
    ({"velocities": [[0.0, float("inf")], [0.0, 0.0]]}, r"points\[0\]\.velocities contains NaN or inf"),
    ({"stamp_ns": NOW - 10 * S}, "ends in the past"),
    ({"velocities": [[0.0, 0.0], [0.0, 0.5]]}, r"not at rest: velocities \{'elbow': 0.5\}"),
    ({"effort": [[1.0, 1.0], [1.0, 1.0]]}, r"points\[0\]\.effort has values"),
])
def test_a_malformed_goal_is_rejected_with_its_problem_named(kwargs, problem):
    arguments = {"times_ns": GOOD_TIMES, "positions": GOOD_POSITIONS} | kwargs
    with pytest.raises(GoalError, match=problem):
        JointTrajectoryGoal.from_message(message(**arguments), JOINTS, NOW)


def test_a_goal_that_ends_in_the_past_is_rejected_with_its_stamps_to_the_nanosecond():
    now = 1_797_580_324_634_977_852  # a wall-clock stamp: its float in seconds loses the last digits
    late = message(GOOD_TIMES, GOOD_POSITIONS, stamp_ns=now - GOOD_TIMES[-1] - 123_456_789)
    with pytest.raises(GoalError) as error:
        JointTrajectoryGoal.from_message(late, JOINTS, now)
    assert ("header.stamp 1797580322.511521063 s + last time_from_start 2.000000000 s = 1797580324.511521063 s "
            "is 0.123456789 s before now 1797580324.634977852 s") in str(error.value)


def test_a_negative_time_from_start_is_rejected():
    trajectory = message(GOOD_TIMES, GOOD_POSITIONS)
    trajectory.points[0].time_from_start = Duration(sec=-1, nanosec=0)
    with pytest.raises(GoalError, match="negative"):
        JointTrajectoryGoal.from_message(trajectory, JOINTS, NOW)


def test_an_end_exactly_now_and_a_moving_end_when_allowed_are_accepted():
    assert goal([S], [[1.0, 1.0]], stamp_ns=NOW - S).end_ns == NOW
    moving = goal(GOOD_TIMES, GOOD_POSITIONS, [[0.0, 0.0], [0.0, 0.5]], allow_nonzero_velocity_at_end=True)
    assert moving.velocities[-1].tolist() == [0.0, 0.5]


def test_a_first_point_at_time_zero_is_accepted_and_starts_the_goal_there():
    follower = follower_holding([5.0, 5.0])
    follower.accept(goal([0, S], GOOD_POSITIONS))
    assert follower.sample(NOW)[0].tolist() == [0.0, 0.0]  # no interpolation from the held state
