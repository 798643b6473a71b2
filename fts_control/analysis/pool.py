"""One way the study's runs are spread over worker processes."""

from __future__ import annotations

import multiprocessing
import sys
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any


def pool_map(function: Callable[[Any], Any], items: Sequence[Any], workers: int,
             done: Callable[[int], None] | None = None) -> list[Any]:
    """``function(item)`` for every item on ``workers`` processes (forked on Linux, so they
    inherit compiled kernels and loaded models), in the order of ``items``; ``done(count)``
    after each. ``function`` must be a module-level function (it is pickled by name)."""
    results: list[Any] = [None] * len(items)
    context = multiprocessing.get_context("fork" if sys.platform.startswith("linux") else "spawn")
    with context.Pool(max(1, workers)) as pool:
        for count, (index, value) in enumerate(pool.imap_unordered(partial(_indexed, function), enumerate(items)), 1):
            results[index] = value
            if done:
                done(count)
    return results


def _indexed(function, item):
    index, argument = item
    return index, function(argument)
