"""``McapLog``: opens a recording, checks it is complete rosbag2 MCAP, and reads it.

A recording is one ``.mcap`` file or a split bag folder (:mod:`fts_control.recording.bag_layout`:
the folder or its ``metadata.yaml``); a bag reads as its files one after the other. Messages are decoded with ``mcap_ros2`` from the ``ros2msg`` schemas stored in the file, so no
ROS package needs to be installed to read a log.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, BinaryIO, Iterable, Iterator, Mapping, NamedTuple

import yaml
from mcap.exceptions import McapError
from mcap.reader import SeekingReader, make_reader
from mcap.records import Statistics
from mcap.summary import Summary
from mcap_ros2.decoder import DecoderFactory

from fts_control.recording.bag_layout import recording_files
from fts_control.recording.closing import Closing
from fts_control.recording.errors import (
    LogError,
    MissingTopicError,
    NotMcapError,
    TruncatedLogError,
    WrongTypeError,
)
from fts_control.recording.rosbag2_metadata import (
    METADATA_RECORD_KEY,
    METADATA_RECORD_NAME,
    parse_bag_metadata,
)
from fts_control.recording.writer import PROFILE

MCAP_MAGIC = b"\x89MCAP0\r\n"
_FOOTER_RECORD_SIZE = 1 + 8 + 8 + 8 + 4  # opcode, length, summary start, offset start, crc


def recover_hint(path: Path) -> str:
    """The command that repairs the recording at ``path``."""
    return f"`fts-control recover {path} FIXED.mcap`"


@dataclass(frozen=True)
class TopicInfo:
    """One recorded topic (an MCAP channel) and how many messages it holds."""

    name: str
    type_name: str
    message_count: int
    offered_qos_profiles: str
    type_hash: str


@dataclass(frozen=True)
class Attachment:
    """A file attached to the recording; times in ns since the epoch."""

    name: str
    media_type: str
    data: bytes
    log_time_ns: int
    create_time_ns: int


class LoggedMessage(NamedTuple):
    """One message as recorded: receive and send times in ns, and the decoded ROS message."""

    topic: str
    log_time_ns: int
    publish_time_ns: int
    message: Any


class _File(NamedTuple):
    """One MCAP file of a recording, open, checked, with its summary."""

    path: Path
    file: BinaryIO
    reader: SeekingReader
    summary: Summary


class McapLog(Closing):
    """A complete, indexed rosbag2 MCAP recording (one file or a split bag), opened for reading.

    Raises :class:`LogError` subclasses on open: :class:`NotMcapError` (not MCAP at all),
    :class:`TruncatedLogError` (cut off or without summary; recoverable),
    :class:`MissingTopicError` / :class:`WrongTypeError` (``required_topics`` not met).
    """

    def __init__(
        self, path: str | Path, *, required_topics: Mapping[str, str] | None = None
    ) -> None:
        """Open ``path`` (a file, a bag folder or its ``metadata.yaml``) and check every file;
        ``required_topics`` maps topic name to message type."""
        self._path = Path(path)
        self._files: list[_File] = []
        try:
            for file_path in recording_files(self._path):
                self._files.append(_open_checked(file_path))
            self._topics = _merged_topics([_topics(file.summary) for file in self._files])
            self.require(required_topics or {})
        except BaseException:
            self.close()
            raise

    @property
    def path(self) -> Path:
        """The recording as opened: its file or bag folder."""
        return self._path

    @property
    def files(self) -> list[Path]:
        """Its MCAP files, in order (one for a bare file)."""
        return [file.path for file in self._files]

    @property
    def topics(self) -> dict[str, TopicInfo]:
        """The recorded topics by name."""
        return dict(self._topics)

    @property
    def message_count(self) -> int:
        """Messages on all topics."""
        return sum(statistics.message_count for statistics in self._statistics())

    @property
    def start_time_ns(self) -> int:
        """Earliest log time, in ns since the epoch (0 without messages)."""
        return min((item.message_start_time for item in self._statistics() if item.message_count),
                   default=0)

    @property
    def end_time_ns(self) -> int:
        """Latest log time, in ns since the epoch (0 without messages)."""
        return max((item.message_end_time for item in self._statistics() if item.message_count),
                   default=0)

    @property
    def bag_metadata(self) -> dict[str, Any]:
        """rosbag2's bag metadata (the last ``rosbag2`` record; of a bag, the whole bag's), or
        ``{}`` if there is none."""
        records = [data for name, data in self._metadata_records() if name == METADATA_RECORD_NAME]
        if not records or METADATA_RECORD_KEY not in records[-1]:
            return {}
        try:
            return parse_bag_metadata(records[-1][METADATA_RECORD_KEY])
        except yaml.YAMLError as err:
            raise LogError(
                f"{self._path} has a rosbag2 metadata record that is not YAML ({err})."
            ) from None

    @property
    def custom_data(self) -> dict[str, str]:
        """The run's key/value data (``McapRecorder(metadata=...)``, rosbag2's ``custom_data``)."""
        return dict(self.bag_metadata.get("custom_data") or {})

    @property
    def metadata_names(self) -> list[str]:
        """Names of the metadata records other than ``rosbag2``, each once, in file order."""
        return list(dict.fromkeys(
            name for name, _ in self._metadata_records() if name != METADATA_RECORD_NAME
        ))

    def metadata(self, name: str) -> dict[str, str]:
        """The last metadata record called ``name``.

        Raises:
            LogError: there is no such record.
        """
        found = [data for record_name, data in self._metadata_records() if record_name == name]
        if not found:
            raise LogError(
                f"{self._path} has no metadata record {name!r}; it has {self.metadata_names}."
            )
        return found[-1]

    def attachments(self) -> list[Attachment]:
        """Every attachment, in file order."""
        return [
            Attachment(item.name, item.media_type, bytes(item.data), item.log_time,
                       item.create_time)
            for file in self._files for item in file.reader.iter_attachments()
        ]

    def require(self, required_topics: Mapping[str, str]) -> None:
        """Check that each topic exists with the given type (``pkg/msg/Type``).

        Raises:
            MissingTopicError: a topic is not in the recording.
            WrongTypeError: a topic has another type.
        """
        for name, type_name in required_topics.items():
            topic = self._topic(name)
            if topic.type_name != type_name:
                raise WrongTypeError(
                    f"Topic {name!r} in {self._path} has type {topic.type_name!r}, "
                    f"not the required {type_name!r}."
                )

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[LoggedMessage]:
        """Decoded messages in log-time order (of a bag: file by file), of all topics or only
        of ``topics``.

        Raises:
            MissingTopicError: a topic in ``topics`` is not in the recording.
            LogError: a chunk cannot be read (the file is damaged).
        """
        selected = None if topics is None else [self._topic(name).name for name in topics]
        for file in self._files:
            try:
                for _, channel, message, decoded in file.reader.iter_decoded_messages(
                    topics=selected
                ):
                    yield LoggedMessage(channel.topic, message.log_time, message.publish_time,
                                        decoded)
            except McapError as err:
                raise LogError(f"{file.path} is damaged and cannot be read on: {err}.") from None

    def close(self) -> None:
        """Close every file."""
        for file in self._files:
            file.file.close()

    def _statistics(self) -> list[Statistics]:
        return [file.summary.statistics for file in self._files]  # each checked when opened

    def _topic(self, name: str) -> TopicInfo:
        try:
            return self._topics[name]
        except KeyError:
            raise MissingTopicError(
                f"Topic {name!r} is not in {self._path}; it has {sorted(self._topics)}."
            ) from None

    def _metadata_records(self) -> list[tuple[str, dict[str, str]]]:
        return [(record.name, dict(record.metadata))
                for file in self._files for record in file.reader.iter_metadata()]


def _open_checked(path: Path) -> _File:
    """Open ``path`` and check it is a complete ROS 2 MCAP file with a summary."""
    try:
        file: BinaryIO = path.open("rb")
    except OSError as err:
        raise LogError(f"Cannot open the recording {path}: {err.strerror}.") from None
    try:
        _check_framing(file, path)
        reader = make_reader(file, decoder_factories=[DecoderFactory()])
        if not isinstance(reader, SeekingReader):
            raise LogError(f"{path} cannot be read with seeks.")
        try:
            profile = reader.get_header().profile
            summary = reader.get_summary()
        except (McapError, EOFError, ValueError) as err:
            raise TruncatedLogError(
                f"{path} has a damaged header or summary ({err}); recover it with "
                f"{recover_hint(path)}."
            ) from None
        if profile != PROFILE:
            raise LogError(
                f"{path} has the MCAP profile {profile!r}, not {PROFILE!r}: it is not a "
                "ROS 2 recording."
            )
        if summary is None or summary.statistics is None:
            raise TruncatedLogError(
                f"{path} has no summary section (message index); rebuild it with "
                f"{recover_hint(path)}."
            )
    except BaseException:
        file.close()
        raise
    return _File(path, file, reader, summary)


def _check_framing(file: BinaryIO, path: Path) -> None:
    """Check the magic bytes at both ends of the file, which every complete MCAP file has."""
    size = file.seek(0, io.SEEK_END)
    file.seek(0)
    head = file.read(len(MCAP_MAGIC))
    if size == 0:
        raise NotMcapError(f"{path} is empty, not an MCAP file.")
    if not MCAP_MAGIC.startswith(head):
        raise NotMcapError(
            f"{path} does not start with the MCAP magic bytes: it is not an MCAP file."
        )
    file.seek(max(0, size - len(MCAP_MAGIC)))
    tail = file.read(len(MCAP_MAGIC))
    if size < 2 * len(MCAP_MAGIC) + _FOOTER_RECORD_SIZE or tail != MCAP_MAGIC:
        raise TruncatedLogError(
            f"{path} is truncated (it ends without the MCAP footer, as when the recorder is "
            f"killed); recover it with {recover_hint(path)}."
        )
    file.seek(0)


def _merged_topics(per_file: list[dict[str, TopicInfo]]) -> dict[str, TopicInfo]:
    """The topics of a recording's files, their message counts summed."""
    topics: dict[str, TopicInfo] = {}
    for file_topics in per_file:
        for name, info in file_topics.items():
            known = topics.get(name)
            topics[name] = info if known is None else replace(
                known, message_count=known.message_count + info.message_count
            )
    return topics


def _topics(summary: Summary) -> dict[str, TopicInfo]:
    counts = summary.statistics.channel_message_counts if summary.statistics else {}
    topics = {}
    for channel_id, channel in summary.channels.items():
        schema = summary.schemas.get(channel.schema_id)
        topics[channel.topic] = TopicInfo(
            name=channel.topic,
            type_name=schema.name if schema else "",
            message_count=counts.get(channel_id, 0),
            offered_qos_profiles=channel.metadata.get("offered_qos_profiles", ""),
            type_hash=channel.metadata.get("topic_type_hash", ""),
        )
    return topics
