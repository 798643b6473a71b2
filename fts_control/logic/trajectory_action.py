"""FollowJointTrajectory's decisions as joint_trajectory_controller (JTC) makes them, numpy only,
no rclpy: which goals are refused with which result code, the tolerances a goal runs under, and
each goal's state from active to succeeded, aborted, preempted or canceled.

Messages are read by shape (``control_msgs/action/FollowJointTrajectory.Goal``: ``trajectory``,
``multi_dof_trajectory.points``, ``path_tolerance`` / ``goal_tolerance`` entries with ``name``,
``position``, ``velocity``, ``acceleration``, ``goal_time_tolerance.sec/.nanosec``). Times are
integer nanoseconds, positions [rad], velocities [rad/s], all arrays in the configured joint order.

What follows JTC (ros2_controllers, joint_trajectory_controller, jazzy):

* Tolerances (``get_segment_tolerances``): an entry's value > 0 replaces the default for its
  joint, 0 keeps the default, -1 removes the check; a tolerance of 0 is not checked. The goal's
  velocity tolerance defaults to ``constraints.stopped_velocity_tolerance``; a zero
  ``goal_time_tolerance`` takes ``constraints.goal_time``.
* Up to the last point's time the error desired - actual is checked against the path
  tolerance (abort: PATH_TOLERANCE_VIOLATED); from it on against the goal tolerance: within it
  the goal succeeds; outside it beyond ``goal_time_tolerance`` (if that is not 0) it aborts with
  GOAL_TOLERANCE_VIOLATED; with 0 it waits.
* A preempted goal ends aborted with INVALID_GOAL and a string that says what replaced it (ROS 2
  actions have no preempted status; JTC: "Current goal preempted by new incoming action.").

Where this differs: Jazzy's JTC refuses invalid goals at the goal response, without a result;
here they are accepted and end at once, aborted with the result code of ROS 1's JTC
(INVALID_JOINTS, OLD_HEADER_TIMESTAMP, INVALID_GOAL) and an error string, so the sender learns
why. Accelerations are not measured, so acceleration tolerances are not checked. Tolerance
entries for joints the controller does not have are refused (INVALID_JOINTS), not ignored.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum, IntEnum

import numpy as np

from .joint_trajectory import GoalError, JointTrajectoryGoal, _nanoseconds, _seconds

#: JointTolerance's value that removes a default tolerance.
ERASED = -1.0


class ErrorCode(IntEnum):
    """FollowJointTrajectory.Result's error codes."""

    SUCCESSFUL = 0
    INVALID_GOAL = -1
    INVALID_JOINTS = -2
    OLD_HEADER_TIMESTAMP = -3
    PATH_TOLERANCE_VIOLATED = -4
    GOAL_TOLERANCE_VIOLATED = -5


class GoalState(Enum):
    """Where a goal stands; every state but ACTIVE is final."""

    ACTIVE = "active"
    SUCCEEDED = "succeeded"
    ABORTED = "aborted"
    PREEMPTED = "preempted"
    CANCELED = "canceled"


@dataclass(frozen=True)
class Verdict:
    """How a goal ended: its final state, the result's error code and error string."""

    state: GoalState
    error_code: ErrorCode
    error_string: str = ""


class GoalRefused(ValueError):
    """A goal the server does not execute: ``error_code`` and the text of the result."""

    def __init__(self, error_code: ErrorCode, message: str):
        super().__init__(message)
        self.error_code = error_code


@dataclass(frozen=True)
class Tolerances:
    """Per joint tolerances on the error desired - actual, (n,) each; 0: not checked."""

    position: np.ndarray
    velocity: np.ndarray

    def violations(self, joint_names: Sequence[str], position_error: np.ndarray,
                   velocity_error: np.ndarray) -> list[str]:
        """Each violated tolerance as 'joint: position error e rad beyond tolerance t'."""
        found = []
        for what, error, tolerance, unit in (("position", position_error, self.position, "rad"),
                                             ("velocity", velocity_error, self.velocity, "rad/s")):
            for i in np.flatnonzero((tolerance > 0) & ~(np.abs(error) <= tolerance)):
                found.append(f"{joint_names[i]}: {what} error {error[i]:.6g} {unit} beyond tolerance "
                             f"{tolerance[i]:.6g} {unit}")
        return found


@dataclass(frozen=True)
class Constraints:
    """The server's default tolerances (JTC's ``constraints.*``): ``trajectory`` and ``goal``
    (n,) position tolerances [rad] along the path and at the end, ``stopped_velocity`` [rad/s]
    the goal's velocity tolerance, ``goal_time_ns`` how long after the last point's time the
    goal may take to come within its tolerance (0: no limit)."""

    trajectory: np.ndarray
    goal: np.ndarray
    stopped_velocity: float
    goal_time_ns: int


def _apply(defaults: np.ndarray, entries, field: str, joint_names: Sequence[str], which: str) -> np.ndarray:
    values = np.array(defaults, dtype=np.float64)
    for entry in entries:
        if entry.name not in joint_names:
            raise GoalRefused(ErrorCode.INVALID_JOINTS, f"{which} names joint {entry.name!r} that the controller does "
                                                        f"not have; its joints are {list(joint_names)}")
        value = float(getattr(entry, field))
        if value == ERASED:
            values[joint_names.index(entry.name)] = 0.0
        elif value > 0 and np.isfinite(value):
            values[joint_names.index(entry.name)] = value
        elif value != 0:
            raise GoalRefused(ErrorCode.INVALID_GOAL, f"{which} of joint {entry.name!r}: {field} {value!r} is not a "
                                                      "tolerance; give a value > 0, 0 for the default or -1 for none")
    return values


def _unique(entries, which: str) -> None:
    names = [entry.name for entry in entries]
    duplicates = sorted({name for name in names if names.count(name) > 1})
    if duplicates:
        raise GoalRefused(ErrorCode.INVALID_GOAL, f"{which} names joint(s) {duplicates} more than once")


@dataclass(frozen=True)
class GoalRequest:
    """A validated FollowJointTrajectory goal: the trajectory and the tolerances it runs under."""

    trajectory: JointTrajectoryGoal
    path: Tolerances
    goal: Tolerances
    goal_time_ns: int

    @classmethod
    def from_message(cls, message, joint_names: Sequence[str], now_ns: int, constraints: Constraints, *,
                     position_limits: tuple[np.ndarray, np.ndarray] | None = None,
                     allow_nonzero_velocity_at_end: bool = False) -> GoalRequest:
        """The goal of a FollowJointTrajectory.Goal, or GoalRefused with JTC's code: joints not
        exactly the controller's (INVALID_JOINTS), a multi-DOF trajectory (INVALID_JOINTS: the
        controller has none), a non-zero stamp whose trajectory ends before ``now_ns``
        (OLD_HEADER_TIMESTAMP), anything else :meth:`JointTrajectoryGoal.from_message` refuses,
        positions outside ``position_limits`` (lower, upper), a malformed tolerance (INVALID_GOAL)."""
        joint_names = list(joint_names)
        trajectory = message.trajectory
        names = [str(name) for name in trajectory.joint_names]
        if sorted(names) != sorted(joint_names) or len(set(names)) != len(names):
            raise GoalRefused(ErrorCode.INVALID_JOINTS, f"trajectory.joint_names {names} are not the controller's "
                                                        f"joints {joint_names}: name each of them once")
        if len(message.multi_dof_trajectory.points) or len(message.multi_dof_trajectory.joint_names):
            raise GoalRefused(ErrorCode.INVALID_JOINTS, "multi_dof_trajectory is not empty: the controller has no "
                                                        "multi-DOF joints")
        stamp_ns = _nanoseconds(trajectory.header.stamp)
        if stamp_ns and trajectory.points:
            end_ns = stamp_ns + _nanoseconds(trajectory.points[-1].time_from_start)
            if end_ns < now_ns:
                raise GoalRefused(ErrorCode.OLD_HEADER_TIMESTAMP,
                                  f"the trajectory ends in the past: header.stamp {_seconds(stamp_ns)} + last "
                                  f"time_from_start = {_seconds(end_ns)}, {_seconds(now_ns - end_ns)} before now "
                                  f"{_seconds(now_ns)}; stamp it later or zero (start now)")
        try:
            goal = JointTrajectoryGoal.from_message(trajectory, joint_names, now_ns,
                                                    allow_nonzero_velocity_at_end=allow_nonzero_velocity_at_end)
        except GoalError as error:
            raise GoalRefused(ErrorCode.INVALID_GOAL, str(error)) from None
        if position_limits is not None:
            lower, upper = position_limits
            outside = np.argwhere((goal.positions < lower) | (goal.positions > upper))
            if outside.size:
                point, joint = (int(x) for x in outside[0])
                raise GoalRefused(ErrorCode.INVALID_GOAL,
                                  f"points[{point}] puts joint {joint_names[joint]!r} at {goal.positions[point, joint]:.6g} "
                                  f"rad, outside its URDF limits [{lower[joint]:.6g}, {upper[joint]:.6g}] rad")
        for which in ("path_tolerance", "goal_tolerance"):
            _unique(getattr(message, which), which)
        n = len(joint_names)
        path = Tolerances(_apply(constraints.trajectory, message.path_tolerance, "position", joint_names, "path_tolerance"),
                          _apply(np.zeros(n), message.path_tolerance, "velocity", joint_names, "path_tolerance"))
        at_goal = Tolerances(_apply(constraints.goal, message.goal_tolerance, "position", joint_names, "goal_tolerance"),
                             _apply(np.full(n, constraints.stopped_velocity), message.goal_tolerance, "velocity",
                                    joint_names, "goal_tolerance"))
        goal_time_ns = _nanoseconds(message.goal_time_tolerance)
        if goal_time_ns < 0:
            raise GoalRefused(ErrorCode.INVALID_GOAL, f"goal_time_tolerance {_seconds(goal_time_ns)} is negative")
        return cls(goal, path, at_goal, goal_time_ns or constraints.goal_time_ns)


class GoalExecution:
    """One accepted goal's state machine: ACTIVE until :meth:`check` decides it succeeded or
    aborted, or :meth:`preempt` / :meth:`cancel` end it. Once final, the verdict never changes."""

    def __init__(self, request: GoalRequest):
        self.request = request
        self.joint_names = request.trajectory.joint_names
        self.verdict: Verdict | None = None

    @property
    def state(self) -> GoalState:
        return GoalState.ACTIVE if self.verdict is None else self.verdict.state

    def check(self, t_ns: int, desired_position: np.ndarray, desired_velocity: np.ndarray,
              position: np.ndarray, velocity: np.ndarray) -> Verdict | None:
        """Judge the state at ``t_ns`` against the desired sample there; the verdict once the goal
        is final, None while it is active."""
        if self.verdict is not None:
            return self.verdict
        request = self.request
        end_ns = request.trajectory.end_ns
        position_error = desired_position - position
        velocity_error = desired_velocity - velocity
        if t_ns < end_ns:
            violated = request.path.violations(self.joint_names, position_error, velocity_error)
            if violated:
                return self._end(GoalState.ABORTED, ErrorCode.PATH_TOLERANCE_VIOLATED,
                                 f"path tolerance violated at {_seconds(t_ns - request.trajectory.start_ns)} into the "
                                 f"trajectory: " + "; ".join(violated))
            return None
        violated = request.goal.violations(self.joint_names, position_error, velocity_error)
        if not violated:
            return self._end(GoalState.SUCCEEDED, ErrorCode.SUCCESSFUL)
        late_ns = t_ns - end_ns
        if request.goal_time_ns and late_ns > request.goal_time_ns:
            return self._end(GoalState.ABORTED, ErrorCode.GOAL_TOLERANCE_VIOLATED,
                             f"goal tolerance violated {_seconds(late_ns)} after the last point's time (goal time "
                             f"tolerance {_seconds(request.goal_time_ns)}): " + "; ".join(violated))
        return None

    def preempt(self, reason: str) -> Verdict:
        """End the goal because ``reason`` replaced it (a new goal or a topic message)."""
        return self.verdict or self._end(GoalState.PREEMPTED, ErrorCode.INVALID_GOAL, f"preempted: {reason}")

    def cancel(self) -> Verdict:
        """End the goal on the client's cancel request."""
        return self.verdict or self._end(GoalState.CANCELED, ErrorCode.SUCCESSFUL, "canceled: holding the position")

    def _end(self, state: GoalState, code: ErrorCode, text: str = "") -> Verdict:
        self.verdict = Verdict(state, code, text)
        return self.verdict
