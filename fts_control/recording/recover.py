"""``recover``: rebuilds a complete, indexed recording from one that was cut off or damaged.

The input is read record by record (``mcap.stream_reader.StreamReader``); every record that is
whole, and every chunk whose CRC matches, is re-written through :class:`McapRecorder`. Reading
stops at the first incomplete or damaged record: with the recorder's per-chunk flushing that is
the chunk that was being filled when the process died.

:func:`recover_bag` does it for every file of a split bag folder (the closed files come out
complete as they were, the one open when the recorder died as far as it was flushed) and writes
the new folder's ``metadata.yaml``.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

import yaml
from mcap.exceptions import EndOfFile, McapError
from mcap.records import Attachment, Channel, Footer, McapRecord, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from fts_control.recording.bag_layout import files_on_disk, split_file_path, write_metadata_file
from fts_control.recording.errors import RecorderError, RecoveryError
from fts_control.recording.message_definitions import SCHEMA_ENCODING, MessageDefinition
from fts_control.recording.reader import MCAP_MAGIC, McapLog
from fts_control.recording.rosbag2_metadata import (
    METADATA_RECORD_KEY,
    METADATA_RECORD_NAME,
    BagMetadata,
    FileRecord,
    TopicRecord,
    parse_bag_metadata,
)
from fts_control.recording.writer import McapRecorder


@dataclass(frozen=True)
class RecoveryReport:
    """What :func:`recover` found and wrote.

    Attributes:
        fixed_path: The complete recording written.
        truncated: Whether the input ended (or broke) before its MCAP footer.
        stop_reason: Why reading stopped early, ``""`` if the footer was reached.
        messages_per_topic: Messages recovered on each topic.
    """

    fixed_path: Path
    truncated: bool
    stop_reason: str
    messages_per_topic: dict[str, int] = field(default_factory=dict)

    @property
    def message_count(self) -> int:
        """Messages recovered on all topics."""
        return sum(self.messages_per_topic.values())


class _StrictFile:
    """A binary file whose reads raise ``EndOfFile`` instead of returning fewer bytes.

    ``StreamReader`` would otherwise accept a chunk cut short as a shorter chunk.
    """

    def __init__(self, file: BinaryIO) -> None:
        self._file = file

    def read(self, size: int) -> bytes:
        data = self._file.read(size)
        if len(data) < size:
            raise EndOfFile()
        return data


class _Rewriter:
    """Re-writes the records of a broken recording into a new one, counting messages."""

    def __init__(self, fixed_path: Path) -> None:
        self._fixed_path = fixed_path
        self._recorder: McapRecorder | None = None
        self._custom_data: dict[str, str] = {}
        self._schemas: dict[int, Schema] = {}
        self._topics: dict[int, str] = {}
        self.messages_per_topic: dict[str, int] = {}

    def take(self, record: McapRecord) -> None:
        """Copy one record; summary repeats of schemas and channels are skipped."""
        if isinstance(record, Schema):
            self._schemas.setdefault(record.id, record)
        elif isinstance(record, Channel) and record.id not in self._topics:
            self._add_channel(record)
        elif isinstance(record, Message) and record.channel_id in self._topics:
            topic = self._topics[record.channel_id]
            self._output().write(topic, record.data, record.log_time, record.publish_time)
            self.messages_per_topic[topic] += 1
        elif isinstance(record, Metadata):
            self._add_metadata(record)
        elif isinstance(record, Attachment):
            self._output().add_attachment(
                record.name, record.media_type, record.data,
                log_time_ns=record.log_time, create_time_ns=record.create_time,
            )

    def close(self) -> None:
        """Finish the output file (created now if the input held nothing to copy)."""
        self._output().close()

    def _output(self) -> McapRecorder:
        if self._recorder is None:
            self._recorder = McapRecorder(self._fixed_path, metadata=self._custom_data)
        return self._recorder

    def _add_channel(self, channel: Channel) -> None:
        schema = self._schemas.get(channel.schema_id)
        if schema is None or schema.encoding != SCHEMA_ENCODING:
            raise RecoveryError(
                f"Channel {channel.topic!r} has no {SCHEMA_ENCODING} schema before it; the "
                "input is not a rosbag2 recording."
            )
        definition = MessageDefinition(
            schema.name, schema.data.decode("utf-8"), channel.metadata.get("topic_type_hash", "")
        )
        self._output().add_topic(
            channel.topic, schema.name, channel.metadata.get("offered_qos_profiles"),
            definition=definition,
        )
        self._topics[channel.id] = channel.topic
        self.messages_per_topic[channel.topic] = 0

    def _add_metadata(self, record: Metadata) -> None:
        if record.name != METADATA_RECORD_NAME:
            self._output().add_metadata(record.name, record.metadata)
        elif self._recorder is None:
            # The recorder writes the rosbag2 record afresh; keep only the run's custom data.
            self._custom_data = _custom_data(record.metadata.get(METADATA_RECORD_KEY, ""))


def recover(broken_path: str | Path, fixed_path: str | Path) -> RecoveryReport:
    """Write every complete record of ``broken_path`` into a new, indexed ``fixed_path``.

    Raises:
        RecoveryError: ``fixed_path`` exists, or ``broken_path`` cannot be read or is not MCAP.
    """
    broken, fixed = Path(broken_path), Path(fixed_path)
    if fixed.exists():
        raise RecoveryError(f"Refusing to overwrite the existing file {fixed}.")
    try:
        file = broken.open("rb")
    except OSError as err:
        raise RecoveryError(f"Cannot open {broken} to recover it: {err.strerror}.") from None
    with file:
        if file.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise RecoveryError(f"{broken} does not start with the MCAP magic bytes: nothing to "
                                "recover.")
        file.seek(0)
        rewriter = _Rewriter(fixed)
        try:
            stop_reason = _copy_records(file, rewriter)
        except RecorderError as err:
            raise RecoveryError(f"Cannot re-write {broken} into {fixed}: {err}") from None
        finally:
            rewriter.close()
    return RecoveryReport(fixed, bool(stop_reason), stop_reason, rewriter.messages_per_topic)


def recover_bag(broken_folder: str | Path, fixed_folder: str | Path) -> list[RecoveryReport]:
    """Recover every split file of the bag ``broken_folder`` into the new bag ``fixed_folder``
    (``<fixed name>_<i>.mcap`` and its ``metadata.yaml``); one report per file, in order.

    Raises:
        RecoveryError: ``fixed_folder`` exists, ``broken_folder`` holds no split file, or a
            file cannot be recovered.
    """
    broken, fixed = Path(broken_folder), Path(fixed_folder)
    inputs = files_on_disk(broken)
    if not inputs:
        raise RecoveryError(f"{broken} holds no {split_file_path(broken, 0).name}: it is not a split bag.")
    try:
        fixed.mkdir(parents=True)
    except FileExistsError:
        raise RecoveryError(f"Refusing to overwrite the existing {fixed}.") from None
    reports = [recover(path, split_file_path(fixed, index)) for index, path in enumerate(inputs)]
    write_metadata_file(fixed, _bag_of([report.fixed_path for report in reports]))
    return reports


def _bag_of(files: list[Path]) -> BagMetadata:
    """The bag metadata of complete ``files`` in one folder, from their summaries."""
    bag = BagMetadata()
    for path in files:
        with McapLog(path) as log:
            bag.custom_data = bag.custom_data or log.custom_data
            for name, info in log.topics.items():
                topic = bag.topics.setdefault(name, TopicRecord(
                    name, info.type_name, info.offered_qos_profiles, info.type_hash))
                topic.message_count += info.message_count
            timed = log.message_count > 0
            bag.files.append(FileRecord(path.name, log.message_count,
                                        log.start_time_ns if timed else None,
                                        log.end_time_ns if timed else None))
    return bag


def _copy_records(file: BinaryIO, rewriter: _Rewriter) -> str:
    """Feed ``rewriter`` every complete record; return why reading stopped early, or ``""``."""
    records = StreamReader(_StrictFile(file), validate_crcs=True, record_size_limit=None).records
    try:
        for record in records:
            if isinstance(record, Footer):
                return ""
            rewriter.take(record)
    except EndOfFile:
        return f"the file ends inside a record, at byte {file.tell()}"
    except (McapError, ValueError, struct.error) as err:
        return f"a damaged record near byte {file.tell()}: {err}"
    return "the file ends without a footer"


def _custom_data(serialized_metadata: str) -> dict[str, str]:
    """The ``custom_data`` of a ``serialized_metadata`` text, ``{}`` if it cannot be parsed."""
    try:
        custom = parse_bag_metadata(serialized_metadata).get("custom_data") or {}
    except yaml.YAMLError:
        return {}
    return {str(key): str(value) for key, value in custom.items()}
