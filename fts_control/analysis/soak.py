"""A long realtime run minute by minute, from its recording: what `fts-control soak` prints and
judges.

Per minute of the run (from the first state the controller answered): the states recorded, the
share of them with a computed command, safe-command episodes, estimate-lost episodes and the
arm's late commands (from the nodes' statuses on /fts_control/status, whose counters only
grow), |e| p99 and max from ``settle_s`` on, and each node's resident memory (its newest status
of the minute). :func:`soak_problems` says what fails: memory that grows more than a limit
between the first and the last minute, and a minute whose |e| exceeds the limit without a logged
fault (a safe episode, a lost estimate or late commands of the arm) in it or in the minute before.
A minute's memory is its newest status, so minute 0's is the memory once start-up is a minute
behind.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from ..wire.topics import STATUS
from ..recording.reader import McapLog
from ..recording.run_log import RecordedRun

MINUTE_US = 60_000_000
#: Counters of a node's status counted per minute: (node, counter, the row's name).
FAULT_COUNTERS = (("controller_node", "estimate_lost", "estimate_lost"),
                  ("controller_node", "late_checks", "late_checks"),  # the controller itself was not scheduled
                  ("mujoco_arm_node", "late_commands", "late_commands"))


@dataclass(frozen=True)
class Status:
    """One status as recorded: its log time [µs on the wall clock] and the node's report."""

    time_us: int
    report: dict


@dataclass(frozen=True)
class SoakMinute:
    """One minute of the run (``minute`` 0 is the first)."""

    minute: int
    states: int
    commands_per_state: float | None
    safe_episodes: int
    error_p99: float | None  # [rad], every joint, from settle_s on
    error_max: float | None
    counters: dict[str, int] = field(default_factory=dict)  # FAULT_COUNTERS' rows
    rss_mib: dict[str, float] = field(default_factory=dict)  # per node

    @property
    def faults(self) -> int:
        """Logged faults of the minute: safe episodes, lost estimates, late commands."""
        return self.safe_episodes + sum(self.counters.values())


def read_statuses(path: str | Path) -> list[Status]:
    """Every /fts_control/status of a recording, in log-time order."""
    with McapLog(path) as log:
        if STATUS.name not in log.topics:
            return []
        return [Status(item.log_time_ns // 1000, json.loads(item.message.data)) for item in log.messages([STATUS.name])]


def _newest(statuses: Sequence[Status], node: str, before_us: int) -> dict | None:
    newest = None
    for status in statuses:
        if status.time_us >= before_us:
            break
        if status.report.get("node") == node:
            newest = status.report
    return newest


def _counter(statuses: Sequence[Status], node: str, counter: str, before_us: int) -> int:
    report = _newest(statuses, node, before_us)
    return 0 if report is None else int(report.get("counters", {}).get(counter, 0))


def soak_minutes(run: RecordedRun, statuses: Sequence[Status], settle_s: float = 1.0) -> list[SoakMinute]:
    """The run's minutes (the last one may be shorter)."""
    keys, commands = run.state_keys, run.command_keys
    start = int(commands.min()) if commands.size else int(keys.min())
    end = int(keys.max())
    rows = run.steps_recorded
    error = np.abs(run.trace.error).max(axis=1)
    settled = run.trace.time >= settle_s
    nodes = sorted({status.report.get("node") for status in statuses if "rss_kib" in status.report})
    minutes = []
    for minute, opens in enumerate(range(start, end + 1, MINUTE_US)):
        closes = opens + MINUTE_US
        states = keys[(keys >= opens) & (keys < closes)]
        inside = (rows >= opens) & (rows < closes) & settled
        episodes = run.safe_episode_keys
        counters = {name: _counter(statuses, node, counter, closes) - _counter(statuses, node, counter, opens)
                    for node, counter, name in FAULT_COUNTERS}
        rss = {}
        for node in nodes:
            report = _newest(statuses, node, closes)
            if report is not None and "rss_kib" in report:
                rss[node] = report["rss_kib"] / 1024.0
        minutes.append(SoakMinute(
            minute, int(states.size),
            float(np.isin(states, commands).mean()) if states.size else None,
            int(np.count_nonzero((episodes >= opens) & (episodes < closes))),
            float(np.percentile(error[inside], 99)) if inside.any() else None,
            float(error[inside].max()) if inside.any() else None,
            counters, rss))
    return minutes


def soak_problems(minutes: Sequence[SoakMinute], error_limit: float = 0.02,
                  rss_growth_limit_mib: float = 5.0) -> list[str]:
    """What fails the soak, one line each; empty when it passes."""
    problems = []
    # from the end of the first minute (start-up's allocations behind) to the end of the run; a
    # last minute of the stop alone (fewer than half the median minute's states: the arm stopped,
    # the nodes tearing down) is no longer the run
    median_states = float(np.median([minute.states for minute in minutes])) if minutes else 0.0
    running = list(minutes[:-1]) if minutes and minutes[-1].states < median_states / 2 else list(minutes)
    if len(running) >= 2:
        first, last = running[0].rss_mib, running[-1].rss_mib
        for node in sorted(first.keys() & last.keys()):
            growth = last[node] - first[node]
            if growth > rss_growth_limit_mib:
                problems.append(f"{node}'s memory grew {growth:.1f} MiB from the end of minute 0 to the end of "
                                f"minute {running[-1].minute} (limit {rss_growth_limit_mib:g} MiB)")
    for i, minute in enumerate(minutes):
        if minute.error_max is not None and minute.error_max > error_limit:
            explained = minute.faults or (i > 0 and minutes[i - 1].faults)
            if not explained:
                problems.append(f"minute {minute.minute}: |e| reached {minute.error_max:.4f} rad (limit "
                                f"{error_limit:g}) with no logged fault in it or the minute before")
    return problems


def format_minutes(minutes: Sequence[SoakMinute]) -> str:
    """The per-minute table `fts-control soak` prints."""
    nodes = sorted({node for minute in minutes for node in minute.rss_mib})
    head = ["min", "states", "cmd/state", "safe", *(name for _, _, name in FAULT_COUNTERS), "|e| p99", "|e| max",
            *(f"{node} MiB" for node in nodes)]
    lines = ["  ".join(head)]
    for m in minutes:
        cells = [str(m.minute), str(m.states), "-" if m.commands_per_state is None else f"{m.commands_per_state:.4f}",
                 str(m.safe_episodes), *(str(m.counters.get(name, 0)) for _, _, name in FAULT_COUNTERS),
                 "-" if m.error_p99 is None else f"{m.error_p99:.2e}", "-" if m.error_max is None else f"{m.error_max:.2e}",
                 *(f"{m.rss_mib[node]:.1f}" if node in m.rss_mib else "-" for node in nodes)]
        lines.append("  ".join(cells))
    return "\n".join(lines)
