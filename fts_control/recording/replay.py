"""Replaying a recording: the schedule a replay node follows, and the regression check.

:class:`ReplaySchedule` is plain Python (no node): it reads the raw CDR of the selected topics
and says, for each message, at which offset from the start of playback it is due
(``(log_time - first_log_time - start) / rate``), under which (remapped) name, and loops if
asked. ``replay_node`` only publishes what it yields at the right moment.

:func:`check_controller` is the regression replay: the recorded inputs of a lockstep run fed,
in step order (fts_control/simulation/loop.py), into a fresh
:class:`~fts_control.core.components.SaturatedController`, its torques compared with the
recorded ones.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader

from ..core.components import SaturatedController
from ..core.parameters import ParameterError, build
from ..wire.codecs import NANOSECONDS
from .errors import LogError
from .reader import McapLog
from .run_log import LogContentError, load_run


class ReplayError(LogError):
    """The replay cannot be set up as asked (an unknown topic, a bad rate or remap)."""


def parse_remaps(remaps: Sequence[str]) -> dict[str, str]:
    """``["/a:=/b", ...]`` -> ``{"/a": "/b"}``."""
    mapping: dict[str, str] = {}
    for remap in remaps:
        source, separator, target = remap.partition(":=")
        if not separator or not source or not target:
            raise ReplayError(f"remap {remap!r} is not FROM:=TO")
        mapping[source] = target
    return mapping


def message_class(type_name: str) -> type:
    """The Python class of ``pkg/msg/Type``; ReplayError if that package is not installed."""
    package, _, name = type_name.partition("/msg/")
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError):
        raise ReplayError(f"message type {type_name!r} is not installed; cannot publish it") from None


@dataclass(frozen=True)
class ScheduledMessage:
    """One message of the playback: due ``due_s`` after playback started (one pass)."""

    due_s: float
    topic: str  # the name it is published under (after remapping)
    data: bytes  # exact CDR as recorded
    log_time_ns: int


class ReplaySchedule:
    """The selected messages of a recording, in log-time order, with their playback offsets."""

    def __init__(self, path: str | Path, *, rate: float = 1.0, start: float = 0.0,
                 topics: Sequence[str] | None = None, loop: bool = False,
                 remaps: Sequence[str] | Mapping[str, str] = ()):
        if not rate > 0:
            raise ReplayError(f"rate {rate} must be positive")
        if start < 0:
            raise ReplayError(f"start {start} s must not be negative")
        self.path, self.rate, self.start, self.loop = Path(path), rate, start, loop
        self.remaps = dict(remaps) if isinstance(remaps, Mapping) else parse_remaps(remaps)
        with McapLog(self.path) as log:
            recorded = log.topics
            first_ns = log.start_time_ns
            files = log.files
        selected = list(recorded) if topics is None else list(topics)
        unknown = [name for name in selected if name not in recorded]
        if unknown:
            raise ReplayError(f"topic(s) {unknown} are not in {self.path}; it has {sorted(recorded)}")
        self.types = {self.remaps.get(name, name): recorded[name].type_name for name in selected}
        begin_ns = first_ns + int(round(start * NANOSECONDS))
        self.messages: list[ScheduledMessage] = []
        for file_path in files:  # a split bag's files in order
            try:
                with file_path.open("rb") as file:
                    for _, channel, message in make_reader(file).iter_messages(topics=selected, log_time_order=True):
                        if message.log_time < begin_ns:
                            continue
                        due = (message.log_time - begin_ns) / NANOSECONDS / rate
                        self.messages.append(ScheduledMessage(due, self.remaps.get(channel.topic, channel.topic),
                                                              bytes(message.data), message.log_time))
            except McapError as error:
                raise LogError(f"{file_path} is damaged and cannot be read on: {error}.") from None
        if not self.messages:
            raise ReplayError(f"{self.path} has no message of {selected} after {start} s")
        # One pass lasts until the last message plus one mean message interval, so a loop keeps the rhythm.
        span = self.messages[-1].due_s
        self.pass_duration_s = span + (span / max(len(self.messages) - 1, 1))

    def counts(self) -> dict[str, int]:
        """Messages per (output) topic in one pass."""
        result = {name: 0 for name in self.types}
        for message in self.messages:
            result[message.topic] += 1
        return result

    def __iter__(self) -> Iterator[ScheduledMessage]:
        """Every message with its due time from playback start; forever with ``loop``."""
        offset = 0.0
        while True:
            for message in self.messages:
                yield message if offset == 0.0 else ScheduledMessage(
                    message.due_s + offset, message.topic, message.data, message.log_time_ns)
            if not self.loop:
                return
            offset += self.pass_duration_s


@dataclass(frozen=True)
class ControllerCheck:
    """The largest differences between recomputed and recorded torques, per joint [N m]."""

    steps: int
    joint_names: tuple[str, ...]
    max_tau_difference: np.ndarray  # unsaturated tau_k (eq 41), /controller/internals
    max_command_difference: np.ndarray  # sat(tau_k), /controller/command_stamped
    worst_step: int
    changed: dict[str, Any]
    mode: str

    @property
    def max_difference(self) -> float:
        return float(max(self.max_tau_difference.max(), self.max_command_difference.max()))

    def describe(self) -> str:
        changed = ", ".join(f"{k}={v}" for k, v in self.changed.items()) or "none"
        lines = [f"check-controller: {self.steps} steps of a {self.mode} run, parameters changed: {changed}"]
        for j, name in enumerate(self.joint_names):
            lines.append(f"  {name}: max |tau - tau_recorded| = {self.max_tau_difference[j]:.6g} N m, "
                         f"max |sat(tau) - recorded command| = {self.max_command_difference[j]:.6g} N m")
        lines.append(f"largest difference {self.max_difference:.6g} N m"
                     + (f" (largest at step {self.worst_step})" if self.max_difference > 0 else ""))
        return "\n".join(lines)


def check_controller(path: str | Path, overrides: Mapping[str, Any] | None = None) -> ControllerCheck:
    """Feed a lockstep recording's inputs into a fresh controller (the recorded parameters with
    ``overrides`` applied) and compare the torques it computes with the recorded ones."""
    run = load_run(path)
    if run.mode != "lockstep":
        raise LogContentError(f"{path} is a {run.mode} run; --check-controller needs a lockstep run "
                              "(every step's inputs recorded in order)")
    steps = run.steps_recorded
    if steps.size and not np.array_equal(steps, np.arange(steps.size)):
        raise LogContentError(f"{path} lacks steps (first gap after step {int(np.argmax(np.diff(steps) != 1))}); "
                              "the controller's state cannot be replayed across a gap")
    values = dict(run.config.values)
    values.update(overrides or {})
    config = build(values)
    if config.joint_names != run.config.joint_names:
        raise ParameterError("--set cannot change joint_names for a check against a recording")
    controller = SaturatedController(config)
    trace = run.trace
    n = len(config.joint_names)
    tau_difference = np.zeros(n)
    command_difference = np.zeros(n)
    worst, worst_value = -1, 0.0
    for k in range(steps.size):
        out = controller.step(trace.position[k], trace.velocity[k], trace.desired_position[k],
                              trace.desired_velocity[k], run.desired_acceleration[k], trace.disturbance_estimate[k])
        d_tau = np.abs(out.command - trace.command[k])
        d_command = np.abs(out.saturated - trace.applied_torque[k])
        d_tau[~np.isfinite(d_tau)] = np.inf
        np.maximum(tau_difference, d_tau, out=tau_difference)
        np.maximum(command_difference, d_command, out=command_difference)
        step_max = max(d_tau.max(), d_command.max())
        if step_max > worst_value:
            worst, worst_value = k, step_max
    changed = {k: v for k, v in (overrides or {}).items() if run.config.values.get(k) != config.values.get(k)}
    return ControllerCheck(int(steps.size), config.joint_names, tau_difference, command_difference, worst,
                           changed, run.mode)
