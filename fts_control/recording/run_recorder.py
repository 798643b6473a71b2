"""``RunRecorder``: one run of the graph into one MCAP file, or into a bag folder of split files
(:mod:`fts_control.recording.split_recorder`); what ``recorder_node`` drives.

It declares every topic of :data:`fts_control.wire.codecs.TOPICS`, stores the run's parameter
set and the package version in the ``fts_control`` metadata record at once (so even a killed
recording is self-describing), stamps each message and counts what arrived and what is missing.

Times (ns):

* lockstep: simulation time. A JointState is logged at its stamp t_k, a step-stamped array at
  t_k of its ``data[0]``; the plain command and the status at the newest t_k seen. Log time and
  publish time are equal, so a lockstep log is deterministic.
* realtime: log time = receive time (wall clock, ns since the epoch), publish time = the
  middleware's source timestamp when the subscription gives it, else the receive time.

Drops: in lockstep, for every step-stamped topic and /joint_states, a step that is skipped (k
jumps by more than one) counts as ``missing`` (realtime samples carry stamps, not steps); the
middleware's lost-message events count as ``lost``. Steps are read by the codecs of
:mod:`fts_control.wire.codecs`; a message they reject is still written and counts as
``undecodable``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Mapping

from ..wire.codecs import JointStateCodec, MessageError, StampedArrayCodec, step_time_ns
from ..wire.topics import JOINT_STATES, MODES, TOPICS, Topic
from .columns import StampedColumns
from .run_log import METADATA_NAME, RECORDER_METADATA_NAME, run_metadata, topic_qos_yaml
from .split_recorder import NO_SPLIT, SplitLimits, open_recorder


class RunRecorder:
    """Records the graph's topics of one run; use as a context manager or call :meth:`close`."""

    def __init__(self, path: str | Path, values: Mapping[str, Any], mode: str = "lockstep",
                 topics: Mapping[str, Topic] = TOPICS, split: SplitLimits = NO_SPLIT):
        if mode not in MODES:
            raise ValueError(f"mode {mode!r} is not one of {MODES}")
        self.mode = mode
        self.period = float(values["control_period"])
        self.topics = dict(topics)
        self._recorder = open_recorder(path, split, metadata={"fts_control_mode": mode},
                                       compression=values["recording.compression"])
        for topic in self.topics.values():
            self._recorder.add_topic(topic.name, topic.type_name, topic_qos_yaml(topic))
        self._recorder.add_metadata(METADATA_NAME, run_metadata(values, mode))
        self.received = {name: 0 for name in self.topics}
        self.missing = {name: 0 for name in self.topics}
        self.lost = {name: 0 for name in self.topics}
        self.undecodable = {name: 0 for name in self.topics}
        self._newest_step: dict[str, int] = {}
        joints = values["joint_names"]
        self._state_codec = JointStateCodec(joints, self.period)
        self._stamped = {name: StampedColumns(StampedArrayCodec(topic, joints, self.period))
                         for name, topic in self.topics.items() if topic.stamped and "lockstep" in topic.modes}
        self._newest_time_ns = 0
        self._closed = False

    @property
    def path(self) -> Path:
        return self._recorder.path

    def record(self, topic: str, data: bytes, receive_ns: int, source_ns: int | None = None) -> None:
        """Write one raw CDR message of ``topic`` received at ``receive_ns`` (wall clock)."""
        steps = self._steps(topic, data) if self.mode == "lockstep" else None
        step = None
        if steps is not None:
            step, last = steps
            previous = self._newest_step.get(topic)
            if previous is not None and step > previous + 1:
                self.missing[topic] += step - previous - 1
            if previous is None or last > previous:
                self._newest_step[topic] = last
        if self.mode == "lockstep":
            if step is not None:
                self._newest_time_ns = max(self._newest_time_ns, step_time_ns(step, self.period))
            log_ns = publish_ns = self._newest_time_ns
        else:
            log_ns, publish_ns = receive_ns, source_ns if source_ns else receive_ns
        self._recorder.write(topic, data, log_ns, publish_ns)
        self.received[topic] += 1

    def message_lost(self, topic: str, count: int) -> None:
        """The middleware reports ``count`` messages of ``topic`` lost before they reached us."""
        self.lost[topic] += count

    def _steps(self, topic: str, data: bytes) -> tuple[int, int] | None:
        """First and last step a message holds (a trajectory block holds several); None for a
        topic without steps or a message the codec rejects."""
        try:
            if topic == JOINT_STATES.name:
                step = self._state_codec.decode(data, require_effort=False).step
                return step, step
            stamped = self._stamped.get(topic)
            return None if stamped is None else stamped.steps(data)
        except MessageError:
            self.undecodable[topic] += 1
            return None

    def report(self) -> dict[str, Any]:
        """Counts per topic: written, missing steps, lost, undecodable; ``dropped`` is the total."""
        dropped = sum(self.missing.values()) + sum(self.lost.values())
        return {"mode": self.mode, "written": dict(self.received), "missing_steps": dict(self.missing),
                "lost": dict(self.lost), "undecodable": dict(self.undecodable), "dropped": dropped,
                "newest_step": dict(self._newest_step)}

    def close(self) -> dict[str, Any]:
        """Write the report record, the summary and the index; returns the report."""
        report = self.report()
        if not self._closed:
            self._closed = True
            self._recorder.add_metadata(RECORDER_METADATA_NAME, {"report": json.dumps(report)})
            self._recorder.close()
        return report

    def __enter__(self) -> "RunRecorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
