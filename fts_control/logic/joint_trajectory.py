"""Goals as joint_trajectory_controller (JTC) takes them: a trajectory_msgs/JointTrajectory
becomes q_d(t) [rad], dq_d(t) [rad/s] and ddq_d(t) [rad/s^2] in the configured joint order.

numpy only, no rclpy: :meth:`JointTrajectoryGoal.from_message` takes any object shaped like
trajectory_msgs/JointTrajectory (``header.stamp.sec/.nanosec``, ``joint_names``,
``points[i].positions/.velocities/.accelerations/.effort/.time_from_start.sec/.nanosec``),
:meth:`JointTrajectoryGoal.from_arrays` the same as :class:`TrajectoryArrays`.
Times are integer nanoseconds on the node's clock.

What follows JTC (ros2_controllers, joint_trajectory_controller):

* Validation as ``JointTrajectoryController::validate_trajectory_msg``: every configured joint
  named (``allow_partial_joints_goal`` false), no unknown joint, at least one point,
  ``time_from_start`` strictly increasing, ``positions`` with one value per joint, velocities
  and accelerations empty or one per joint, the last point at rest
  (``allow_nonzero_velocity_at_trajectory_end`` false, |v| <= float epsilon; the keyword
  ``allow_nonzero_velocity_at_end`` lifts it), and a goal stamped non-zero whose
  ``stamp + last time_from_start`` is before now is rejected.
* A zero ``header.stamp`` starts the goal now (``Trajectory::sample`` sets the start to the
  first sample time; here the receipt time ``now_ns``).
* Splines as ``Trajectory::interpolate_between_points``: linear on positions only (velocity the
  slope, acceleration zero), cubic Hermite on positions and velocities, quintic on positions,
  velocities and accelerations, with JTC's coefficients; before the first point the spline of
  the same degree from the state the goal starts from; after the last point its position.

Where this deviates, and why:

* Stricter validation: duplicate joint names, NaN/inf values, a negative ``time_from_start``,
  velocities or accelerations given in some points but not others, accelerations without
  velocities (JTC then samples zeros: no spline branch matches) and any ``effort`` values are
  rejected. JTC would accept these, each with a degenerate result; this controller computes its
  own torque, so a feed-forward effort would be silently dropped, never half-applied.
* Replacement: a goal takes effect at its start time and until then the previous goal (or
  hold) stays in effect, as JTC's documentation describes trajectory replacement
  (doc/trajectory.rst, from ROS 1; newer ros2_controllers: ``allow_trajectory_replacement``).
  Jazzy's JTC instead replaces the running trajectory when the message arrives and interpolates
  from there to the first point. A later-received goal replaces everything from its own start,
  so a queued goal that starts at or after it is dropped, one that starts before it runs
  until it.
* The state a goal starts from is the previously desired sample at its start (continuity of
  q_d, dq_d, ddq_d), as JTC's ``interpolate_from_desired_state`` / ``open_loop_control``; by
  default JTC takes the measured state, which would feed the tracking error back into q_d.
  Its degree is the goal's (JTC: also limited by which state interfaces exist).
* After the last point: at its time exactly, the point as given; afterwards its position with
  zero velocity and acceleration (JTC keeps the point's own velocity and acceleration, which
  the at-rest check makes zero unless lifted).
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right
from collections.abc import Sequence
from dataclasses import KW_ONLY, dataclass, field
from itertools import chain
from typing import NamedTuple

import numpy as np

from .realtime import NANOSECONDS

#: JTC's "at rest" threshold for the last point's velocity: std::numeric_limits<float>::epsilon().
ZERO_VELOCITY = float(np.finfo(np.float32).eps)
#: Spline degree of each interpolation.
DEGREES = {"linear": 1, "cubic": 3, "quintic": 5}

Sample = tuple[np.ndarray, np.ndarray, np.ndarray]


class GoalError(ValueError):
    """A JointTrajectory goal the controller rejects; the text says what is wrong, with the
    names and values, and what to send instead."""


class StateBefore(NamedTuple):
    """The desired state a goal starts from (JTC's ``state_before_traj_msg_``): time [ns],
    q [rad], dq [rad/s], ddq [rad/s^2], each (n,) in the configured joint order."""

    t_ns: int
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


def _nanoseconds(stamp) -> int:
    """builtin_interfaces Time or Duration -> ns (as rclcpp: sec * 1e9 + nanosec)."""
    return int(stamp.sec) * NANOSECONDS + int(stamp.nanosec)


def _seconds(ns: int) -> str:
    """``ns`` as seconds to the nanosecond: stamps of 1.8e9 s differ in their last digits."""
    ns = int(ns)
    whole, rest = divmod(abs(ns), NANOSECONDS)
    return f"{'-' if ns < 0 else ''}{whole}.{rest:09d} s"


def _check_joint_names(joint_names: Sequence[str]) -> tuple[str, ...]:
    names = tuple(joint_names)
    if not names:
        raise ValueError("joint_names is empty")
    if len(set(names)) != len(names):
        raise ValueError(f"joint_names {list(names)} contain duplicates")
    return names


def _spline_segments(degree: int, duration: np.ndarray, p0: np.ndarray, p1: np.ndarray,
                     v0=None, v1=None, a0=None, a1=None) -> np.ndarray:
    """The polynomial of each segment in powers of s [s] since its start, JTC's coefficients
    (``Trajectory::interpolate_between_points``), as a (m, 3n, degree + 1) array whose rows
    give q, dq and ddq: ``rows @ [1, s, s^2, ...]``. ``duration`` is (m, 1) [s]; the others
    (m, n). At s = 0 the product is exactly (p0, v0, a0): every other term is a product with 0
    (the knot-exactness the deterministic mode relies on)."""
    m, n = p0.shape
    rows = np.zeros((m, 3, n, degree + 1))

    def put(derivative: int, *coefficients) -> None:  # coefficients of s^0, s^1, ...
        for power, c in enumerate(coefficients):
            rows[:, derivative, :, power] = c

    T = duration
    if degree == 1:
        slope = (p1 - p0) / T
        put(0, p0, slope)
        put(1, slope)
    elif degree == 3:
        T2, T3 = T * T, T * T * T
        c2 = (-3.0 * p0 + 3.0 * p1 - 2.0 * v0 * T - v1 * T) / T2
        c3 = (2.0 * p0 - 2.0 * p1 + v0 * T + v1 * T) / T3
        put(0, p0, v0, c2, c3)
        put(1, v0, 2.0 * c2, 3.0 * c3)
        put(2, 2.0 * c2, 6.0 * c3)
    else:
        T2 = T * T
        T3, T4, T5 = T2 * T, T2 * T2, T2 * T2 * T
        c3 = (-20.0 * p0 + 20.0 * p1 - 3.0 * a0 * T2 + a1 * T2 - 12.0 * v0 * T - 8.0 * v1 * T) / (2.0 * T3)
        c4 = (30.0 * p0 - 30.0 * p1 + 3.0 * a0 * T2 - 2.0 * a1 * T2 + 16.0 * v0 * T + 14.0 * v1 * T) / (2.0 * T4)
        c5 = (-12.0 * p0 + 12.0 * p1 - a0 * T2 + a1 * T2 - 6.0 * v0 * T - 6.0 * v1 * T) / (2.0 * T5)
        # c2 = a0 / 2, and 2 c2 is written as a0 so that ddq(0) is a0 bit for bit
        put(0, p0, v0, 0.5 * a0, c3, c4, c5)
        put(1, v0, a0, 3.0 * c3, 4.0 * c4, 5.0 * c5)
        put(2, a0, 6.0 * c3, 12.0 * c4, 20.0 * c5)
    return rows.reshape(m, 3 * n, degree + 1)


def _powers(degree: int, s: float) -> tuple[float, ...]:
    if degree == 1:
        return 1.0, s
    s2 = s * s
    s3 = s2 * s
    if degree == 3:
        return 1.0, s, s2, s3
    return 1.0, s, s2, s3, s3 * s, s3 * s2


#: The value fields of a trajectory_msgs/JointTrajectoryPoint, in the message's order.
POINT_FIELDS = ("positions", "velocities", "accelerations", "effort")


@dataclass(frozen=True, eq=False)
class TrajectoryArrays:
    """A trajectory_msgs/JointTrajectory as arrays, what :meth:`JointTrajectoryGoal.from_arrays`
    validates: from a message object (:meth:`of_message`) or read from its bytes
    (``wire.cdr.read_joint_trajectory``, without building a message object per point).

    For each of POINT_FIELDS, ``sizes[field]`` (k,) the values each point has and
    ``values[field]`` all of them, point after point (a point's values are ``row(field, i)``).
    """

    joint_names: tuple[str, ...]
    stamp_ns: int
    times_from_start_ns: np.ndarray  # (k,) int64
    sizes: dict[str, np.ndarray]
    values: dict[str, np.ndarray]

    @classmethod
    def of_message(cls, message) -> TrajectoryArrays:
        """From any object shaped like trajectory_msgs/JointTrajectory."""
        points = list(message.points)
        sizes, values = {}, {}
        for name in POINT_FIELDS:  # one numpy call per field, none per point
            rows = [getattr(point, name) for point in points]
            sizes[name] = np.fromiter(map(len, rows), np.int64, len(rows))
            values[name] = np.fromiter(chain.from_iterable(rows), np.float64, int(sizes[name].sum()))
        return cls(tuple(str(name) for name in message.joint_names), _nanoseconds(message.header.stamp),
                   np.array([_nanoseconds(point.time_from_start) for point in points], dtype=np.int64), sizes, values)

    def row(self, name: str, point: int) -> np.ndarray:
        """The values of ``name`` in point ``point``."""
        sizes = self.sizes[name]
        start = int(sizes[:point].sum())
        return self.values[name][start:start + int(sizes[point])]


def _frozen(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


@dataclass(frozen=True, eq=False)
class JointTrajectoryGoal:
    """One accepted goal: ``times_ns`` (k,) absolute point times [ns]; ``positions`` (k, n)
    [rad], ``velocities`` (k, n) [rad/s] or None, ``accelerations`` (k, n) [rad/s^2] or None,
    in the order of ``joint_names`` (the configured joints). Built by :meth:`from_message`
    from a JointTrajectory, or directly; the arrays are copied and read-only. GoalError if
    the shapes, times or values do not make a goal."""

    start_ns: int
    times_ns: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray | None = None
    accelerations: np.ndarray | None = None
    _: KW_ONLY
    joint_names: tuple[str, ...]
    _segments: np.ndarray = field(init=False, repr=False)
    _times: list[int] = field(init=False, repr=False)
    _last: Sample = field(init=False, repr=False)

    def __post_init__(self) -> None:
        set_field = object.__setattr__
        set_field(self, "joint_names", _check_joint_names(self.joint_names))
        set_field(self, "start_ns", int(self.start_ns))
        n = len(self.joint_names)
        times = _frozen(np.array(self.times_ns, dtype=np.int64).reshape(-1))
        k = times.size
        if k == 0:
            raise GoalError("a goal needs at least one point")
        set_field(self, "times_ns", times)
        for name in ("positions", "velocities", "accelerations"):
            values = getattr(self, name)
            if values is None:
                continue
            values = _frozen(np.array(values, dtype=np.float64))
            if values.shape != (k, n):
                raise GoalError(f"{name} has shape {values.shape}, expected {(k, n)} ({k} points, joints {list(self.joint_names)})")
            bad = np.flatnonzero(~np.isfinite(values).all(axis=1))
            if bad.size:
                raise GoalError(f"{name} of point {bad[0]} contains NaN or inf: {values[bad[0]].tolist()}")
            set_field(self, name, values)
        if self.positions is None:
            raise GoalError("a goal needs positions")
        if self.accelerations is not None and self.velocities is None:
            raise GoalError("a goal with accelerations needs velocities too (JTC's quintic spline takes both)")
        steps = np.diff(times)
        if (steps <= 0).any():
            i = int(np.flatnonzero(steps <= 0)[0])
            raise GoalError(f"point times must be strictly increasing: point {i + 1} at {_seconds(int(times[i + 1]))} "
                            f"is not after point {i} at {_seconds(int(times[i]))}")
        if times[0] < self.start_ns:
            raise GoalError(f"the first point at {_seconds(int(times[0]))} is before the goal's start "
                            f"{_seconds(self.start_ns)}")

        degree = DEGREES[self.interpolation]
        p, v, a = self.positions, self.velocities, self.accelerations
        segments = _spline_segments(
            degree, (steps / NANOSECONDS).reshape(-1, 1), p[:-1], p[1:],
            *(() if v is None else (v[:-1], v[1:])), *(() if a is None else (a[:-1], a[1:])))
        if not np.isfinite(segments).all():
            raise GoalError("the spline through these points overflows: points too far apart for their times")
        zeros = np.zeros(n)
        last = (p[-1], zeros if v is None else v[-1], zeros if a is None else a[-1])
        set_field(self, "_segments", segments)
        set_field(self, "_times", times.tolist())
        set_field(self, "_last", tuple(_frozen(np.array(x)) for x in last))

    def __repr__(self) -> str:
        return (f"JointTrajectoryGoal({self.interpolation}, {self.times_ns.size} points, joints {list(self.joint_names)}, "
                f"start {self.start_ns} ns, end {self.end_ns} ns)")

    # ----------------------------------------------------------------------------------------
    # From a JointTrajectory message
    # ----------------------------------------------------------------------------------------

    @classmethod
    def from_message(cls, message, joint_names: Sequence[str], now_ns: int, *,
                     allow_nonzero_velocity_at_end: bool = False) -> JointTrajectoryGoal:
        """The goal of a JointTrajectory message object (:meth:`from_arrays` says what is checked)."""
        return cls.from_arrays(TrajectoryArrays.of_message(message), joint_names, now_ns,
                               allow_nonzero_velocity_at_end=allow_nonzero_velocity_at_end)

    @classmethod
    def from_arrays(cls, trajectory: TrajectoryArrays, joint_names: Sequence[str], now_ns: int, *,
                    allow_nonzero_velocity_at_end: bool = False) -> JointTrajectoryGoal:
        """The goal of a JointTrajectory, joints mapped by name onto ``joint_names``.

        ``now_ns``: the node's clock at receipt; a zero ``header.stamp`` starts the goal then.
        Raises GoalError (with the joint names, point index and values) for a missing,
        unknown or duplicate joint, no points, non-increasing or negative ``time_from_start``,
        a positions/velocities/accelerations field of the wrong length, velocities or
        accelerations in some points only, accelerations without velocities, effort values,
        NaN or inf, a last point not at rest (unless ``allow_nonzero_velocity_at_end``), and
        a non-zero stamp whose goal ends before ``now_ns``."""
        configured = _check_joint_names(joint_names)
        names = list(trajectory.joint_names)
        duplicates = sorted({name for name in names if names.count(name) > 1})
        if duplicates:
            raise GoalError(f"JointTrajectory.joint_names {names} contain duplicates {duplicates}: name each joint once")
        unknown = [name for name in names if name not in configured]
        if unknown:
            raise GoalError(f"JointTrajectory.joint_names {names} contain joint(s) {unknown} that the controller does "
                            f"not have; its joints are {list(configured)}")
        missing = [name for name in configured if name not in names]
        if missing:
            raise GoalError(f"JointTrajectory.joint_names {names} lack the controller's joint(s) {missing}: a goal names "
                            f"every joint of {list(configured)} (partial goals are not accepted)")
        times_from_start = trajectory.times_from_start_ns
        if not times_from_start.size:
            raise GoalError("JointTrajectory has no points: send at least one point")

        n = len(names)
        if times_from_start[0] < 0:
            raise GoalError(f"points[0].time_from_start {_seconds(times_from_start[0])} is negative: "
                            "time_from_start starts at 0 or later")
        backwards = np.flatnonzero(np.diff(times_from_start) <= 0)
        if backwards.size:
            i = int(backwards[0]) + 1
            raise GoalError(f"time_from_start is not strictly increasing: points[{i}] at "
                            f"{_seconds(times_from_start[i])} is not after points[{i - 1}] at "
                            f"{_seconds(times_from_start[i - 1])}")

        fields = {}
        for name in POINT_FIELDS:
            sizes = trajectory.sizes[name]
            given = np.flatnonzero(sizes)
            if name == "effort":
                if given.size:
                    raise GoalError(f"points[{given[0]}].effort has values {trajectory.row(name, given[0]).tolist()}: "
                                    "this controller computes its own torque and takes no feed-forward effort; "
                                    "leave effort empty")
                continue
            if not given.size and name != "positions":
                fields[name] = None
                continue
            if given.size != sizes.size:
                empty = int(np.flatnonzero(sizes == 0)[0])
                if name == "positions":
                    raise GoalError(f"points[{empty}].positions is empty: every point needs {n} positions, "
                                    f"one per joint of {names}")
                raise GoalError(f"{name} are mixed: points[{given[0]}] has {sizes[given[0]]} {name} but "
                                f"points[{empty}] has none; give {name} in every point or in none")
            wrong = np.flatnonzero(sizes != n)
            if wrong.size:
                i = int(wrong[0])
                raise GoalError(f"points[{i}].{name} has {sizes[i]} values, expected {n} (one per joint of {names})")
            values = trajectory.values[name].reshape(-1, n)
            bad = np.flatnonzero(~np.isfinite(values).all(axis=1))
            if bad.size:
                raise GoalError(f"points[{bad[0]}].{name} contains NaN or inf: {values[bad[0]].tolist()}")
            fields[name] = values
        if fields["accelerations"] is not None and fields["velocities"] is None:
            raise GoalError("points have accelerations but no velocities: JTC's quintic spline needs both "
                            "(send velocities too, or no accelerations)")
        if not allow_nonzero_velocity_at_end and fields["velocities"] is not None:
            moving = [(name, v) for name, v in zip(names, fields["velocities"][-1].tolist()) if abs(v) > ZERO_VELOCITY]
            if moving:
                raise GoalError(f"the last point is not at rest: velocities {dict(moving)} [rad/s] of "
                                f"points[{times_from_start.size - 1}] are not zero; a goal ends at rest")

        stamp_ns = trajectory.stamp_ns
        if stamp_ns == 0:
            start_ns = int(now_ns)
        else:
            start_ns = stamp_ns
            end_ns = start_ns + int(times_from_start[-1])
            if end_ns < now_ns:
                raise GoalError(f"the goal ends in the past: header.stamp {_seconds(stamp_ns)} + last time_from_start "
                                f"{_seconds(times_from_start[-1])} = {_seconds(end_ns)} is {_seconds(int(now_ns) - end_ns)} "
                                f"before now {_seconds(int(now_ns))}; stamp it later or zero (start now)")

        order = np.array([names.index(name) for name in configured], dtype=np.intp)

        def reorder(values):
            return None if values is None else values[:, order]

        return cls(start_ns, start_ns + times_from_start, reorder(fields["positions"]),
                   reorder(fields["velocities"]), reorder(fields["accelerations"]), joint_names=configured)

    # ----------------------------------------------------------------------------------------
    # Properties
    # ----------------------------------------------------------------------------------------

    @property
    def end_ns(self) -> int:
        """The time of the last point [ns]; after it, its position is held."""
        return self._times[-1]

    @property
    def interpolation(self) -> str:
        """'linear' (positions only), 'cubic' (and velocities) or 'quintic' (and accelerations):
        the spline JTC chooses by what the points carry."""
        if self.velocities is None:
            return "linear"
        return "cubic" if self.accelerations is None else "quintic"

    # ----------------------------------------------------------------------------------------
    # Sampling
    # ----------------------------------------------------------------------------------------

    def segment_from(self, state: StateBefore) -> np.ndarray | None:
        """The spline from ``state`` to the first point (what :meth:`sample` uses before it),
        None if ``state`` is not before the first point."""
        n = len(self.joint_names)
        if state.t_ns >= self._times[0]:
            return None
        start = [np.asarray(x, dtype=np.float64).reshape(1, n) for x in (state.position, state.velocity, state.acceleration)]
        first = [None if x is None else x[:1] for x in (self.positions, self.velocities, self.accelerations)]
        v = () if first[1] is None else (start[1], first[1])
        a = () if first[2] is None else (start[2], first[2])
        duration = np.array([[(self._times[0] - int(state.t_ns)) / NANOSECONDS]])
        return _spline_segments(DEGREES[self.interpolation], duration, start[0], first[0], *v, *a)[0]

    def sample(self, t_ns: int, state_before: StateBefore | None = None) -> Sample:
        """(q, dq, ddq) at ``t_ns``, fresh (n,) arrays. Before the first point the spline from
        ``state_before`` (required there; ValueError if missing or if ``t_ns`` precedes it);
        at a point's time exactly that point's values; after the last point its position."""
        before = None
        if t_ns < self._times[0]:
            if state_before is None:
                raise ValueError(f"t = {t_ns} ns is before the first point at {self._times[0]} ns: "
                                 "give the state_before the goal starts from")
            if t_ns < state_before.t_ns:
                raise ValueError(f"t = {t_ns} ns is before state_before at {state_before.t_ns} ns")
            before = (int(state_before.t_ns), self.segment_from(state_before))
        return self._sample(t_ns, before)

    def _sample(self, t_ns: int, before: tuple[int, np.ndarray] | None) -> Sample:
        """:meth:`sample` with the segment before the first point precomputed, as
        ``(its start [ns], segment_from(...))``; the follower's 1 kHz path."""
        times = self._times
        if t_ns >= times[-1]:
            q, dq, ddq = self._last
            if t_ns == times[-1]:
                return q.copy(), dq.copy(), ddq.copy()
            n = q.size
            return q.copy(), np.zeros(n), np.zeros(n)
        i = bisect_right(times, t_ns) - 1
        if i < 0:
            t0, rows = before
        else:
            t0, rows = times[i], self._segments[i]
        values = rows @ _powers(rows.shape[1] - 1, (t_ns - t0) / NANOSECONDS)
        n = values.size // 3
        return values[:n], values[n:2 * n], values[2 * n:]


# --------------------------------------------------------------------------------------------
# The controller's goals over time
# --------------------------------------------------------------------------------------------

class _Entry:
    """What is desired from ``start_ns`` on: a goal (``before``: its segment from the state it
    starts from, or None) or, with ``goal`` None, holding ``position`` at rest."""

    __slots__ = ("before", "goal", "position", "start_ns")

    def __init__(self, start_ns: int, goal: JointTrajectoryGoal | None, before, position: np.ndarray | None):
        self.start_ns, self.goal, self.before, self.position = start_ns, goal, before, position

    def sample(self, t_ns: int) -> Sample:
        if self.goal is None:
            n = self.position.size
            return self.position.copy(), np.zeros(n), np.zeros(n)
        return self.goal._sample(t_ns, self.before)


class TrajectoryFollower:
    """The controller's desired trajectory: a hold, then the accepted goals, each in effect
    from its start until the next one's.

    ``hold(position, t)`` holds a position at rest from t (the first joint state the controller
    sees, or a stop); ``accept(goal)`` puts a goal in effect from its start, replacing whatever
    was to follow from then on; the goal starts from the previously desired sample there.
    Neither takes effect before the latest time sampled (the present): a goal stamped earlier
    starts from the present, as JTC starts a trajectory when it receives it. Entries that only
    the past needs are dropped, so :meth:`sample` times are expected non-decreasing."""

    def __init__(self, joint_names: Sequence[str]):
        self.joint_names = _check_joint_names(joint_names)
        self._starts: list[int] = []
        self._entries: list[_Entry] = []
        self._present: int | None = None

    def hold(self, position, t_ns: int) -> None:
        """Hold ``position`` (n,) [rad] with zero velocity and acceleration from ``t_ns``."""
        n = len(self.joint_names)
        position = np.array(position, dtype=np.float64).reshape(-1)
        if position.size != n or not np.isfinite(position).all():
            raise ValueError(f"hold position {position.tolist()} must be {n} finite values, for joints {list(self.joint_names)}")
        start = self._effective_start(int(t_ns))
        self._replace_from(_Entry(start, None, None, _frozen(position)))

    def accept(self, goal: JointTrajectoryGoal) -> None:
        """Put ``goal`` in effect from ``goal.start_ns`` (or the present, if later); until then
        the previous goal or hold stays in effect. RuntimeError before the first :meth:`hold`."""
        if goal.joint_names != self.joint_names:
            raise ValueError(f"the goal's joints {list(goal.joint_names)} are not the follower's {list(self.joint_names)}")
        if not self._entries:
            raise RuntimeError("the follower has no state to start a goal from: call hold(position, t_ns) with the "
                               "first joint state first")
        start = self._effective_start(goal.start_ns)
        state = StateBefore(start, *self._entry_at(start).sample(start))
        self._replace_from(_Entry(start, goal, (start, goal.segment_from(state)), None))

    def sample(self, t_ns: int) -> Sample:
        """(q_d, dq_d, ddq_d) at ``t_ns``, fresh (n,) arrays; ``t_ns`` becomes the present if it
        is later. ValueError before the first hold."""
        starts = self._starts
        j = bisect_right(starts, t_ns) - 1
        if j < 0:
            raise self._no_state(t_ns)
        if self._present is None or t_ns >= self._present:
            self._present = t_ns
            if j:  # the entries before j ended before the present
                del starts[:j], self._entries[:j]
                j = 0
        return self._entries[j].sample(t_ns)

    def covers(self, t_ns: int) -> bool:
        """True if the desired value at ``t_ns`` comes from a goal, up to and including its last
        point, and not from a hold."""
        j = bisect_right(self._starts, t_ns) - 1
        if j < 0:
            return False
        goal = self._entries[j].goal
        return goal is not None and t_ns <= goal.end_ns

    def goal_at(self, t_ns: int) -> JointTrajectoryGoal | None:
        """The goal in effect at ``t_ns`` (also after its last point, until the next), None for a hold."""
        j = bisect_right(self._starts, t_ns) - 1
        return None if j < 0 else self._entries[j].goal

    @property
    def active_goal_end_ns(self) -> int | None:
        """The last point's time of the goal in effect at the present; None while holding or
        before the first sample."""
        if self._present is None:
            return None
        goal = self.goal_at(self._present)
        return None if goal is None else goal.end_ns

    @property
    def pending_goals(self) -> int:
        """Goals accepted whose start lies after the present."""
        if self._present is None:
            return sum(entry.goal is not None for entry in self._entries)
        return sum(entry.goal is not None and entry.start_ns > self._present for entry in self._entries)

    def _effective_start(self, t_ns: int) -> int:
        if not self._starts:
            return t_ns
        floor = self._starts[0] if self._present is None else max(self._starts[0], self._present)
        return max(t_ns, floor)

    def _entry_at(self, t_ns: int) -> _Entry:
        j = bisect_right(self._starts, t_ns) - 1
        if j < 0:
            raise self._no_state(t_ns)
        return self._entries[j]

    def _replace_from(self, entry: _Entry) -> None:
        k = bisect_left(self._starts, entry.start_ns)
        del self._starts[k:], self._entries[k:]
        self._starts.append(entry.start_ns)
        self._entries.append(entry)

    def _no_state(self, t_ns: int) -> ValueError:
        if not self._starts:
            return ValueError("the follower has no state yet: call hold(position, t_ns) with the first joint state")
        return ValueError(f"t = {t_ns} ns precedes the follower's earliest kept state at {self._starts[0]} ns "
                          "(sample times are non-decreasing)")

