"""Which points of an endless scenario trajectory_node sends as goals, and when (realtime).

The scenario's points lie on a grid, point j at origin + j spacing. The stream keeps them sent
``lookahead`` ahead of the node's clock: once less than REFRESH_SHARE of it is left, the next
goal starts at the point at or before now and reaches a full lookahead ahead. Consecutive goals
overlap by most of the lookahead and carry the same points, so a goal that comes late (its end
still ahead, accepted as joint_trajectory_controller accepts it) or never comes changes nothing
the controller samples: until the goal after it arrives, the one before still covers the time,
and a late goal replaces the rest of its predecessor with the same spline (a quintic is fixed by
the position, velocity and acceleration at both ends of a segment). With the default lookahead
of 2 s a goal goes out about every 0.5 s (a quarter of it, plus up to two point spacings): two
in a row may be lost, and any one may come up to 1.4 s late (test/test_goal_stream.py).
"""

from __future__ import annotations

REFRESH_SHARE = 0.75  # a new goal once less than this share of the lookahead is left ahead


class GoalStream:
    """The goals of a point grid from ``origin_ns`` every ``spacing_ns``, kept ``lookahead_ns``
    ahead: :meth:`due` says which points to send now, if any."""

    def __init__(self, origin_ns: int, spacing_ns: int, lookahead_ns: int):
        if spacing_ns <= 0 or lookahead_ns <= 0:
            raise ValueError(f"spacing {spacing_ns} ns and lookahead {lookahead_ns} ns must be > 0")
        self.origin_ns, self.spacing_ns, self.lookahead_ns = int(origin_ns), int(spacing_ns), int(lookahead_ns)
        self.last_sent = 0  # the last point of the newest goal sent

    def time_ns(self, point: int) -> int:
        """The time of ``point`` on the node's clock [ns]."""
        return self.origin_ns + point * self.spacing_ns

    def due(self, now_ns: int) -> range | None:
        """The points of the goal to send at ``now_ns`` (from the point at or before now to the
        first a full lookahead ahead), or None while enough is sent ahead."""
        if self.time_ns(self.last_sent) - now_ns > REFRESH_SHARE * self.lookahead_ns:
            return None
        first = max((now_ns - self.origin_ns) // self.spacing_ns, 0)
        last = (now_ns + self.lookahead_ns - self.origin_ns) // self.spacing_ns + 1
        self.last_sent = last
        return range(first, last + 1)
