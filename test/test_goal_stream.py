"""The realtime scenario stream: overlapping goals, so that goals that come late or never come
change nothing the controller samples (to rounding), until more of them are lost in a row than
the lookahead covers (three)."""

from __future__ import annotations

import numpy as np
import pytest

from fts_control.core.components import TrajectoryGenerator
from fts_control.core.parameters import build
from fts_control.logic.goal_stream import REFRESH_SHARE, GoalStream
from fts_control.logic.joint_trajectory import JointTrajectoryGoal, TrajectoryFollower

S = 1_000_000_000  # ns per s
MS = 1_000_000
CONFIG = build({})
SPACING = 10 * MS  # trajectory.block_steps periods of 1 ms
LOOKAHEAD = int(CONFIG.values["trajectory.lookahead"] * S)
ORIGIN = 1_797_580_000 * S  # the first state's stamp
RUN = 6 * S


def stream_samples(delivery) -> tuple[np.ndarray, list[int]]:
    """q_d the controller samples every 1 ms for RUN while the scenario streams as
    trajectory_node sends it; ``delivery(i)`` is goal i's delay [ns], or None for a lost goal.
    A goal whose end has passed when it arrives is rejected (as JTC rejects it)."""
    generator, stream = TrajectoryGenerator(CONFIG), GoalStream(ORIGIN, SPACING, LOOKAHEAD)
    follower = TrajectoryFollower(CONFIG.joint_names)
    follower.hold(CONFIG.initial_position, ORIGIN)
    in_flight: list[tuple[int, JointTrajectoryGoal]] = []
    sent, rejected, samples = 0, [], []
    for now in range(ORIGIN, ORIGIN + RUN, MS):
        points = stream.due(now)
        if points is not None:
            times = [stream.time_ns(j) for j in points]
            values = [generator.sample_at((t - ORIGIN) / S) for t in times]
            goal = JointTrajectoryGoal(times[0], times, *(np.array(v) for v in zip(*values)),
                                       joint_names=CONFIG.joint_names)
            delay = delivery(sent)
            if delay is not None:
                in_flight.append((now + delay, goal))
            sent += 1
        for arrival, goal in [item for item in in_flight if item[0] <= now]:
            in_flight.remove((arrival, goal))
            if goal.end_ns < now:
                rejected.append(arrival)
            else:
                follower.accept(goal)
        samples.append(follower.sample(now)[0])
    return np.array(samples), rejected


ON_TIME, _ = stream_samples(lambda i: 0)


def test_a_goal_goes_out_every_quarter_lookahead_and_covers_a_full_lookahead():
    stream = GoalStream(ORIGIN, SPACING, LOOKAHEAD)
    first = stream.due(ORIGIN)
    assert (first.start, first.stop - 1) == (0, LOOKAHEAD // SPACING + 1)
    assert stream.due(ORIGIN + int((1 - REFRESH_SHARE) * LOOKAHEAD) - MS) is None
    second = stream.due(ORIGIN + int((1 - REFRESH_SHARE) * LOOKAHEAD) + SPACING)
    assert second.start == (1 - REFRESH_SHARE) * LOOKAHEAD // SPACING + 1  # at or before now: overlapping
    assert stream.time_ns(second.stop - 1) > ORIGIN + int((1 - REFRESH_SHARE) * LOOKAHEAD) + LOOKAHEAD


def test_on_time_the_stream_follows_the_scenario():
    times = np.arange(0, RUN, MS) / S
    exact = np.array([TrajectoryGenerator(CONFIG).sample_at(t)[0] for t in times])
    later = times >= 0.01  # the first goal starts from the hold at the first state
    assert np.max(np.abs(ON_TIME[later] - exact[later])) < 1e-6  # the quintic between 10 ms points


@pytest.mark.parametrize("name, delivery", [
    ("one goal late by 1 s", lambda i: S if i == 3 else 0),
    ("one goal lost", lambda i: None if i == 3 else 0),
    ("two goals in a row lost", lambda i: None if i in (3, 4) else 0),
    ("every goal after the first late by 0.3 s", lambda i: 300 * MS if i else 0),
    ("one goal late by 1.4 s", lambda i: 1400 * MS if i == 5 else 0),
])
def test_late_and_lost_goals_change_nothing_the_controller_samples(name, delivery):
    samples, rejected = stream_samples(delivery)
    assert rejected == []
    assert np.max(np.abs(samples - ON_TIME)) < 1e-12, name


def test_three_goals_lost_in_a_row_leave_a_hold_before_the_next_one():
    samples, rejected = stream_samples(lambda i: None if i in (3, 4, 5) else 0)
    assert rejected == [] and np.max(np.abs(samples - ON_TIME)) > 1e-3


def test_a_goal_later_than_its_own_end_is_rejected_and_the_next_ones_cover_the_time():
    samples, rejected = stream_samples(lambda i: 3 * S if i == 3 else 0)
    assert len(rejected) == 1
    assert np.max(np.abs(samples - ON_TIME)) < 1e-12
