"""The decisions of the lockstep (deterministic simulation) mode, as plain classes without ROS.

In lockstep every sample carries its step k (a state's stamp is t_k = k dt). A node classifies
each step index against the newest it has seen (:class:`StepTracker`); the controller joins
the inputs of one step, whatever order they arrive in (:class:`StepJoiner`).
"""

from __future__ import annotations

import enum
from typing import Any


class StepOrder(enum.Enum):
    """How a sample's step index relates to the newest one seen on the same input."""

    FIRST = "first"
    NEXT = "next"
    GAP = "gaps"
    DUPLICATE = "duplicates"
    LATE = "late"


class StepTracker:
    """Classifies the step indices of one input stream (see docs/topics.md)."""

    def __init__(self) -> None:
        self.newest: int | None = None

    def classify(self, step: int) -> StepOrder:
        newest = self.newest
        if newest is None:
            order = StepOrder.FIRST
        elif step == newest + 1:
            order = StepOrder.NEXT
        elif step > newest + 1:
            order = StepOrder.GAP
        elif step == newest:
            return StepOrder.DUPLICATE
        else:
            return StepOrder.LATE
        self.newest = step
        return order


class StepJoiner:
    """Holds the samples of each step until every one of ``kinds`` is in.

    At most ``max_pending`` incomplete steps are kept (the oldest is dropped beyond that);
    once step k is computed (:meth:`computed`), every step up to k is dropped.
    """

    def __init__(self, kinds: tuple[str, ...], max_pending: int = 32):
        self.kinds = kinds
        self.max_pending = max_pending
        self.pending: dict[int, dict[str, Any]] = {}
        self.computed_step = -1

    def add(self, kind: str, step: int, sample: Any) -> str | None:
        """Hold ``sample``; the counter to bump if it was not needed ('late', 'duplicates',
        'incomplete' when an old step had to give way), else None."""
        if step <= self.computed_step:
            return "duplicates" if step == self.computed_step else "late"
        inputs = self.pending.setdefault(step, {})
        outcome = "duplicates" if kind in inputs else None
        inputs[kind] = sample
        if len(self.pending) > self.max_pending:
            del self.pending[min(self.pending)]
            outcome = "incomplete"
        return outcome

    def complete(self) -> list[tuple[int, dict[str, Any]]]:
        """The steps whose inputs are all in, oldest first."""
        kinds = len(self.kinds)
        return sorted((step, inputs) for step, inputs in self.pending.items() if len(inputs) == kinds)

    def computed(self, step: int) -> int:
        """Step ``step`` is done; returns how many older incomplete steps were dropped."""
        self.computed_step = step
        self.pending.pop(step, None)
        older = [k for k in self.pending if k < step]
        for k in older:
            del self.pending[k]
        return len(older)
