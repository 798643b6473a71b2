"""A recorded run as a :class:`~fts_control.simulation.trace.Trace` and its :class:`SystemConfig`.

A recording is self-describing: the metadata record ``fts_control`` holds the run's full
parameter set (``parameters``, JSON of the schema values), the package ``version`` and the
``mode`` (lockstep or realtime). :func:`load_run` rebuilds from the file alone the trace that
``fts-control simulate`` computes in-process, step by step (docs/topics.md):

=====================  ========================  =====================================
Trace field            topic                     field
=====================  ========================  =====================================
position, velocity     /joint_states             position, velocity of step k
desired_position/vel.  /desired_trajectory       q_d, dq_d
disturbance_estimate   /disturbance_estimate     d_hat (epsilon3_estimate: epsilon3_hat)
command                /controller/internals     tau (unsaturated); surface: s; eta: eta
applied_torque         /controller/command_stamped  command = sat(tau_k), non-safe
true_disturbance       (not published)           eq 18 recomputed from q, dq, sat(tau)
=====================  ========================  =====================================

A realtime controller publishes the rows of the last three topics in blocks on
/controller/state instead (docs/topics.md); they are read as the rows of those topics.

Messages are decoded by the codecs of :mod:`fts_control.wire.codecs` (fields and joints by name),
in bulk (:mod:`fts_control.recording.columns`); a message the codecs reject is counted and left
out. States are keyed by their step k in lockstep and by their stamp in whole µs in realtime
(:func:`fts_control.wire.codecs.stamp_key`, data[0] of the step-stamped arrays of that state). Only
steps for which all five topics arrived are used; the rest are counted.

:func:`write_lockstep_log` writes the log a lockstep graph run of ``config`` produces, from an
in-process trace, for tests and benchmarks.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader

from .. import __version__
from ..wire.cdr import clock_cdr
from ..core.components import DisturbanceObserver, TrajectoryGenerator
from ..core.parameters import ParameterError, SystemConfig, build
from ..core.components import ManipulatorPlant
from ..wire.codecs import (
    CommandCodec, ControllerStateCodec, JointStateCodec, StampedArrayCodec, stamp_key, step_from_stamp_ns, step_time_ns,
)
from ..wire.topics import (
    CLOCK, COMMAND_STAMPED, CONTROLLER_INTERNALS, CONTROLLER_STATE, CONTROLLER_STATE_PARTS, DESIRED_TRAJECTORY, DISTURBANCE_ESTIMATE, EFFORT_COMMAND, JOINT_STATES, TOPICS, Topic,
)
from ..simulation.trace import DIVERGENCE_LIMIT, TRACE_NAMES, Trace
from .columns import ControllerStateColumns, JointStateColumns, StampedColumns
from .errors import LogError
from .reader import McapLog
from .rosbag2_metadata import OfferedQos, offered_qos_yaml
from .split_recorder import NO_SPLIT, SplitLimits, open_recorder

METADATA_NAME = "fts_control"  # metadata record: parameters (JSON), version, mode
RECORDER_METADATA_NAME = "fts_control_recorder"  # written at close: counts and drops (JSON)

#: The topics a run's trace is rebuilt from, with their types.
TRACE_TOPICS: dict[str, str] = {
    topic.name: topic.type_name
    for topic in (JOINT_STATES, DESIRED_TRAJECTORY, DISTURBANCE_ESTIMATE, COMMAND_STAMPED, CONTROLLER_INTERNALS)
}


def run_metadata(values: Mapping[str, Any], mode: str) -> dict[str, str]:
    """The ``fts_control`` metadata record of a run."""
    return {"parameters": json.dumps(dict(values), sort_keys=True), "version": __version__, "mode": mode}


def topic_qos_yaml(topic: Topic) -> str:
    """The offered QoS of ``topic``'s publisher as rosbag2 records it (history unknown, depth 0:
    the graph does not report them)."""
    qos = topic.publisher_qos
    return offered_qos_yaml([OfferedQos(reliability="reliable", durability=qos.durability)])


class LogContentError(LogError):
    """The file is a valid MCAP recording but not a usable fts_control run; the text says why."""


@dataclass
class RecordedRun:
    """A run read back: its parameters, trace and what the file held beyond the trace."""

    config: SystemConfig
    trace: Trace
    mode: str
    version: str
    topic_counts: dict[str, int]
    duplicates: dict[str, int] = field(default_factory=dict)
    incomplete_steps: int = 0
    recorder: dict[str, Any] = field(default_factory=dict)
    desired_acceleration: np.ndarray | None = None  # ddq_d of each trace step (not in Trace)
    steps_recorded: np.ndarray | None = None  # each trace row's key: step k (lockstep), stamp in µs (realtime)
    safe_episodes: int = 0  # runs of safe commands that control followed (not the one after the last state)
    safe_episode_keys: np.ndarray | None = None  # the key of the state each of those runs was keyed to
    rejected: dict[str, int] = field(default_factory=dict)  # messages per topic the codecs refused; rows for /controller/state
    state_keys: np.ndarray | None = None  # every decoded /joint_states's key (as steps_recorded), in the file's order
    command_keys: np.ndarray | None = None  # the key of every computed (not safe) command recorded

    @property
    def steps(self) -> int:
        return int(self.trace.time.shape[0])

    def commands_per_state(self) -> float | None:
        """Realtime: the share of the recorded states, from the first one the controller
        answered on, for which a computed command is recorded (states an arm published before
        the controller's subscription had matched never reached it; what the recorder missed of
        the estimates, internals or desired samples is not the controller's). None without any."""
        if self.state_keys is None or not self.command_keys.size:
            return None
        states = self.state_keys[self.state_keys >= self.command_keys.min()]
        return float(np.isin(states, self.command_keys).mean()) if states.size else None


# --------------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------------

def load_config(log: McapLog) -> tuple[SystemConfig, dict[str, str]]:
    """The run's SystemConfig from the ``fts_control`` metadata record."""
    try:
        record = log.metadata(METADATA_NAME)
    except LogError:
        raise LogContentError(
            f"{log.path} has no '{METADATA_NAME}' metadata record with the run's parameters; "
            f"it was not written by fts_control's recorder (metadata: {log.metadata_names})."
        ) from None
    try:
        values = json.loads(record["parameters"])
        return build(values), record
    except (KeyError, json.JSONDecodeError, ParameterError) as error:
        raise LogContentError(f"{log.path}: the recorded parameters are unusable: {error}") from None


def _first_per_step(steps: np.ndarray, keep: np.ndarray | None = None) -> tuple[dict[int, int], int]:
    """Row of the first message of each step (among ``keep``); the number of duplicates."""
    rows: dict[int, int] = {}
    duplicates = 0
    for row, step in enumerate(steps.tolist()):
        if keep is not None and not keep[row]:
            continue
        if step in rows:
            duplicates += 1
        else:
            rows[step] = row
    return rows, duplicates


def load_run(path: str | Path) -> RecordedRun:
    """Read ``path`` (a recording of the graph: a file, or a split bag's folder or metadata.yaml)
    back into a trace; LogError subclasses on faults."""
    path = Path(path)
    with McapLog(path, required_topics=TRACE_TOPICS) as log:
        config, record = load_config(log)
        topic_counts = {name: info.message_count for name, info in log.topics.items()}
        recorder = {}
        if RECORDER_METADATA_NAME in log.metadata_names:
            recorder = json.loads(log.metadata(RECORDER_METADATA_NAME).get("report", "{}"))
        files = log.files
    names, period = config.joint_names, config.control_period
    states = JointStateColumns(JointStateCodec(names, period), require_effort=False)  # the trace needs q, dq
    stamped = {topic.name: StampedColumns(StampedArrayCodec(topic, names, period))
               for topic in (DESIRED_TRAJECTORY, DISTURBANCE_ESTIMATE, COMMAND_STAMPED, CONTROLLER_INTERNALS)}
    blocks = ControllerStateColumns(ControllerStateCodec(names))
    collectors: dict[str, JointStateColumns | StampedColumns | ControllerStateColumns] = {
        JOINT_STATES.name: states, **stamped, CONTROLLER_STATE.name: blocks}
    realtime = record.get("mode") == "realtime"
    for file_path in files:  # a split bag's files in order: its messages in the order written
        try:
            with file_path.open("rb") as file:
                for _, channel, message in make_reader(file).iter_messages(topics=list(collectors), log_time_order=False):
                    collectors[channel.topic].add(message.data)
        except McapError as error:
            raise LogError(f"{file_path} is damaged and cannot be read on: {error}.") from None

    stamps, state_values = states.columns()
    state_keys = np.array([stamp_key(stamp) for stamp in stamps.tolist()] if realtime else
                          [step_from_stamp_ns(stamp, period) for stamp in stamps.tolist()], dtype=np.int64)
    columns = {JOINT_STATES.name: (state_keys, state_values)}
    columns |= {name: collector.columns() for name, collector in stamped.items()}
    block_keys, block_rows = blocks.columns()
    computed = block_rows[:, CONTROLLER_STATE.fields.index("safe"), 0] == 0.0
    rows_left_out = 0
    for topic in CONTROLLER_STATE_PARTS:  # a block's rows follow the topic's own messages
        at = CONTROLLER_STATE.fields.index(topic.fields[0])
        part = block_rows[:, at:at + len(topic.fields)]
        finite = np.isfinite(part).all(axis=(1, 2))  # what the topic's codec would refuse, row by row
        rows_left_out += int(np.count_nonzero(~finite))
        taken = finite if topic is COMMAND_STAMPED else finite & computed  # a safe command's row has no internals
        keys, values = columns[topic.name]
        columns[topic.name] = (np.concatenate((keys, block_keys[taken])), np.concatenate((values, part[taken])))
    for name, collector in {JOINT_STATES.name: states, **stamped}.items():  # the blocks count as their three topics
        if collector.rejected and not columns[name][0].size:
            raise LogContentError(f"{path}: none of the {collector.rejected} {name} messages can be decoded; "
                                  f"the first: {collector.first_error}")
    command_steps, command_values = columns[COMMAND_STAMPED.name]
    not_safe = command_values[:, 1, 0] == 0.0
    episode_starts = np.flatnonzero(~not_safe & np.concatenate(([True], not_safe))[:len(not_safe)])
    newest_state = int(state_keys.max()) if state_keys.size else -1
    safe_episode_keys = command_steps[episode_starts][command_steps[episode_starts] < newest_state]
    firsts = {name: _first_per_step(keys, not_safe if name == COMMAND_STAMPED.name else None)
              for name, (keys, _) in columns.items()}
    # lockstep: the run is steps 0 .. config.steps - 1, as in simulate(); the graph may answer the
    # plant's final state (step config.steps) too, which no simulated step matches. realtime: every
    # state (keyed by its stamp in µs) whose estimate, command, internals and desired were recorded.
    last = None if realtime else config.steps
    complete = sorted(k for k in set.intersection(*(set(rows) for rows, _ in firsts.values()))
                      if last is None or k < last)
    every = set().union(*(set(rows) for rows, _ in firsts.values()))
    if not complete:
        raise LogContentError(f"{path} holds no step for which all of {sorted(TRACE_TOPICS)} were recorded.")

    rejected = {name: collector.rejected for name, collector in collectors.items() if collector.rejected}
    if rows_left_out:
        rejected[CONTROLLER_STATE.name] = rejected.get(CONTROLLER_STATE.name, 0) + rows_left_out

    def take(name: str) -> np.ndarray:
        rows, _ = firsts[name]
        return columns[name][1][[rows[k] for k in complete]]

    state = take(JOINT_STATES.name)
    position, velocity = np.ascontiguousarray(state[:, 0]), np.ascontiguousarray(state[:, 1])
    trajectory, estimate = take(DESIRED_TRAJECTORY.name), take(DISTURBANCE_ESTIMATE.name)
    command, internals = take(COMMAND_STAMPED.name), take(CONTROLLER_INTERNALS.name)
    steps_array = np.asarray(complete, dtype=np.int64)
    # realtime: time from the stamps, t = 0 at the first controlled state
    time = (steps_array - steps_array[0]) * 1e-6 if realtime else steps_array * config.control_period
    applied = command[:, 0]
    plant = ManipulatorPlant(config)
    truth = np.array([
        plant.lumped_disturbance(t, q, dq, u)
        for t, q, dq, u in zip(time, position, velocity, applied)
    ])
    trace = Trace(time, position, velocity, trajectory[:, 0], trajectory[:, 1], internals[:, 0], applied,
                  estimate[:, 0], truth, estimate[:, 1], internals[:, 2], internals[:, 1])
    trace = _mark_divergence(trace, config)
    return RecordedRun(
        config=config, trace=trace, mode=record.get("mode", "unknown"), version=record.get("version", "unknown"),
        topic_counts=topic_counts,
        duplicates={name: duplicates for name, (_, duplicates) in firsts.items() if duplicates},
        incomplete_steps=len(every) - len(complete), recorder=recorder,
        desired_acceleration=trajectory[: trace.time.shape[0], 2], steps_recorded=steps_array[: trace.time.shape[0]],
        safe_episodes=int(safe_episode_keys.size), safe_episode_keys=safe_episode_keys, state_keys=state_keys, command_keys=command_steps[not_safe],
        rejected=rejected,
    )


def _mark_divergence(trace: Trace, config: SystemConfig) -> Trace:
    """Cut the trace where the simulator would have declared divergence: at the first state
    beyond DIVERGENCE_LIMIT or not finite."""
    bad = ~(np.all(np.abs(trace.position) < DIVERGENCE_LIMIT, axis=1)
            & np.all(np.abs(trace.velocity) < DIVERGENCE_LIMIT, axis=1))
    if not bad.any():
        return trace
    k = int(np.argmax(bad))
    last = max(k - 1, 0)
    cut = trace.truncated(k)
    cut.diverged_step = k
    cut.diverged_state = {
        "time_s": k * config.control_period,
        "last_finite_position": trace.position[last].tolist(),
        "last_finite_velocity": trace.velocity[last].tolist(),
        "last_command": trace.command[last].tolist(),
    }
    return cut


# --------------------------------------------------------------------------------------------
# Writing the log a lockstep run implies (tests, benchmarks)
# --------------------------------------------------------------------------------------------

def lockstep_messages(trace: Trace, config: SystemConfig):
    """Yield (topic, cdr, time_ns) of every message a lockstep graph run publishes, step order.

    Built with the contract's converters from ``trace`` (the observer's s1, which the trace does
    not keep, and ddq_d are recomputed by the same components).
    """
    names, dt = config.joint_names, config.control_period
    trajectory, observer = TrajectoryGenerator(config), DisturbanceObserver(config)
    state_codec, command_codec = JointStateCodec(names, dt), CommandCodec(names)
    codecs = {topic.name: StampedArrayCodec(topic, names, dt)
              for topic in (DISTURBANCE_ESTIMATE, COMMAND_STAMPED, CONTROLLER_INTERNALS, DESIRED_TRAJECTORY)}
    block = config.values["trajectory.block_steps"]
    previous_applied = np.zeros(len(names))
    zeros = np.zeros(len(names))
    for k in range(trace.time.shape[0]):
        t_ns = step_time_ns(k, dt)
        q, dq, applied = trace.position[k], trace.velocity[k], trace.applied_torque[k]
        observer.update(q, dq, previous_applied)
        if k % block == 0:  # the plant's clock
            yield CLOCK.name, clock_cdr(t_ns), t_ns
        yield JOINT_STATES.name, state_codec.encode(k, q, dq, previous_applied), t_ns
        for topic, rows in (
            (DISTURBANCE_ESTIMATE, (trace.disturbance_estimate[k], trace.epsilon3_estimate[k], observer.sliding_variable)),
            (EFFORT_COMMAND, None),
            (COMMAND_STAMPED, (applied, zeros)),
            (CONTROLLER_INTERNALS, (trace.command[k], trace.surface[k], trace.eta[k], trace.command[k] - applied)),
            (DESIRED_TRAJECTORY, trajectory.sample(k)),
        ):
            raw = command_codec.encode(applied) if rows is None else codecs[topic.name].encode(k, rows)
            yield topic.name, raw, t_ns
        previous_applied = applied


def write_lockstep_log(path: str | Path, trace: Trace, config: SystemConfig, messages=None,
                       split: SplitLimits = NO_SPLIT) -> dict[str, int]:
    """Write the recording of a lockstep run of ``config`` whose in-process trace is ``trace``:
    ``messages`` (default: every one of :func:`lockstep_messages`; a test may leave some out),
    into one file, or into the bag folder ``path`` split at ``split``.

    Every topic of the contract is declared (status gets no message); log and publish time are
    t_k. Returns the messages written per topic.
    """
    counts = {name: 0 for name in TOPICS}
    with open_recorder(path, split, metadata={"fts_control_mode": "lockstep"}) as recorder:
        for topic in TOPICS.values():
            recorder.add_topic(topic.name, topic.type_name, topic_qos_yaml(topic))
        recorder.add_metadata(METADATA_NAME, run_metadata(config.values, "lockstep"))
        for name, cdr, t_ns in lockstep_messages(trace, config) if messages is None else messages:
            recorder.write(name, cdr, t_ns, t_ns)
            counts[name] += 1
    return counts


__all__ = [
    "LogContentError", "METADATA_NAME", "RECORDER_METADATA_NAME", "RecordedRun", "TRACE_NAMES", "TRACE_TOPICS",
    "load_config", "load_run", "lockstep_messages", "run_metadata", "topic_qos_yaml",
    "write_lockstep_log",
]
