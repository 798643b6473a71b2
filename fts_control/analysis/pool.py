"""One way the study's runs are spread over worker processes."""

from __future__ import annotations

import multiprocessing
import sys
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

#: What the forkserver imports once, so that each worker forked from it starts with them loaded.
PRELOAD = ("numpy", "fts_control.simulation.loop", "fts_control.analysis.montecarlo", "fts_control.analysis.study_runs",
           "fts_control.analysis.robustness", "fts_control.analysis.arm_study")


def pool_map(function: Callable[[Any], Any], items: Sequence[Any], workers: int,
             done: Callable[[int], None] | None = None) -> list[Any]:
    """``function(item)`` for every item on ``workers`` processes, in the order of ``items``;
    ``done(count)`` after each. ``function`` must be a module-level function (it is pickled by
    name).

    The workers are forked from a forkserver that has imported the study's modules (PRELOAD),
    not from the caller: a fork of a process with other threads (a BLAS pool, DDS threads of an
    rclpy node in the same process) can inherit a lock some thread held, and then never gets it.
    """
    results: list[Any] = [None] * len(items)
    if sys.platform.startswith("linux"):
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(list(PRELOAD))
    else:
        context = multiprocessing.get_context("spawn")
    with context.Pool(max(1, workers)) as pool:
        for count, (index, value) in enumerate(pool.imap_unordered(partial(_indexed, function), enumerate(items)), 1):
            results[index] = value
            if done:
                done(count)
    return results


def _indexed(function, item):
    index, argument = item
    return index, function(argument)
