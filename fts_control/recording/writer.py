"""``McapRecorder``: writes one MCAP file in the layout of rosbag2's MCAP storage (ROS 2 Jazzy).

The layout follows ``rosbag2_storage_mcap/src/mcap_storage.cpp``: header profile ``ros2``; one
schema per message type, named ``pkg/msg/Type``, encoding ``ros2msg``; one channel per topic,
message encoding ``cdr``, metadata ``offered_qos_profiles`` and ``topic_type_hash``; a metadata
record ``rosbag2`` holding ``serialized_metadata`` at open and at close; log time = receive time,
publish time = send time, both in nanoseconds; chunks uncompressed (rosbag2's default) or
compressed with zstd or lz4 (its ``zstd_fast``/``zstd_small`` storage presets write zstd chunks).

Unlike rosbag2, every write of the underlying file is flushed to the operating system, chunks
are small and a partial chunk is also closed after ``flush_interval_s``, so that a process killed
with SIGKILL loses at most the chunk in progress (see docs/recording.md for the measured bound).
"""

from __future__ import annotations

import time
from importlib.metadata import version
from pathlib import Path
from typing import BinaryIO, Mapping

from mcap.writer import CompressionType, Writer

from fts_control.recording.closing import Closing
from fts_control.recording.errors import RecorderError
from fts_control.recording.message_definitions import (
    SCHEMA_ENCODING,
    MessageDefinition,
    MessageDefinitionSource,
)
from fts_control.recording.rosbag2_metadata import (
    METADATA_RECORD_KEY,
    METADATA_RECORD_NAME,
    SERIALIZATION_FORMAT,
    BagMetadata,
    OfferedQos,
    TopicRecord,
    offered_qos_yaml,
)

PROFILE = "ros2"
LIBRARY = f"fts_control.recording (mcap-python {version('mcap')})"

DEFAULT_CHUNK_SIZE = 128 * 1024
"""Bytes of messages per chunk; a killed process loses at most the chunk being filled (docs/recording.md)."""

DEFAULT_FLUSH_INTERVAL_S = 0.5
"""Longest wall-clock time, in seconds, a written message waits in memory before it is flushed."""

COMPRESSIONS = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}
"""Chunk compressions by name (docs/recording.md: what each costs in size and CPU)."""


class _FlushingFile:
    """A binary file whose every write reaches the operating system before ``write`` returns.

    The MCAP writer writes once per finished chunk (plus its message index) and once per
    metadata or attachment record, so this flushes per chunk, not per message.
    """

    def __init__(self, file: BinaryIO) -> None:
        self._file = file

    def write(self, data: bytes) -> int:
        written = self._file.write(data)
        self._file.flush()
        return written

    def tell(self) -> int:
        return self._file.tell()

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        self._file.close()


class McapRecorder(Closing):
    """Writes serialized ROS 2 messages into one new rosbag2-compatible MCAP file.

    Use as a context manager; the file is complete (summary and indexes written) only after
    :meth:`close`. Until then it can be repaired with :func:`fts_control.recording.recover`.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S,
        metadata: Mapping[str, str] | None = None,
        definitions: MessageDefinitionSource | None = None,
        compression: str = "none",
        bag: BagMetadata | None = None,
    ) -> None:
        """Create ``path`` and write the MCAP header and the opening ``rosbag2`` record.

        Args:
            path: The ``.mcap`` file to create; it must not exist.
            chunk_size: Bytes of records after which a chunk is closed and written.
            flush_interval_s: Seconds after which a partial chunk is closed and written.
            metadata: The run's key/value data, stored as the bag's ``custom_data``.
            definitions: Where message definitions are looked up (default: installed packages).
            compression: How chunks are compressed: a name of :data:`COMPRESSIONS`.
            bag: The metadata of the bag this file continues (a split recording: its topics
                and earlier files); default: a bag of this one file, with ``metadata``.

        Raises:
            RecorderError: ``path`` exists, ``metadata`` holds a non-string key or value, or
                ``compression`` is not one of :data:`COMPRESSIONS`.
        """
        if chunk_size <= 0 or flush_interval_s <= 0:
            raise RecorderError(
                f"chunk_size ({chunk_size} bytes) and flush_interval_s ({flush_interval_s} s) "
                "must be positive."
            )
        if compression not in COMPRESSIONS:
            raise RecorderError(f"compression {compression!r} is not one of {list(COMPRESSIONS)}.")
        self._path = Path(path)
        self._bag = BagMetadata(string_map("metadata", metadata or {})) if bag is None else bag
        self._definitions = definitions or MessageDefinitionSource()
        self._flush_interval_s = flush_interval_s
        try:
            self._file = _FlushingFile(self._path.open("xb"))
        except FileExistsError:
            raise RecorderError(f"Refusing to overwrite the existing file {self._path}.") from None
        self._bag.add_file(self._path.name)
        self._writer = Writer(
            self._file, chunk_size=chunk_size, compression=COMPRESSIONS[compression]
        )
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._schema_ids: dict[str, int] = {}
        self._channels: dict[str, tuple[int, TopicRecord]] = {}
        self._last_flush_s = time.monotonic()
        self._closed = False
        self._write_bag_metadata()

    @property
    def path(self) -> Path:
        """The file being written."""
        return self._path

    @property
    def size_bytes(self) -> int:
        """Bytes written into the file so far (not the chunk being filled), as rosbag2's MCAP
        storage reports ``get_bagfile_size``."""
        return self._file.tell()

    def add_topic(
        self,
        name: str,
        type_name: str,
        qos_profiles_yaml: str | None = None,
        *,
        definition: MessageDefinition | None = None,
    ) -> None:
        """Declare a topic before writing to it.

        Args:
            name: Topic name, e.g. ``/joint_states``.
            type_name: Message type, e.g. ``sensor_msgs/msg/JointState``.
            qos_profiles_yaml: The publishers' offered QoS as rosbag2 serialises it
                (:func:`offered_qos_yaml`); default: one reliable, volatile offer.
            definition: The schema to store instead of looking ``type_name`` up in the
                installed packages (used to re-write an existing recording).

        Raises:
            RecorderError: the topic exists already, or the type's definition is not installed.
        """
        self._ensure_open()
        if name in self._channels:
            known_type = self._channels[name][1].type_name
            raise RecorderError(f"Topic {name!r} was already added, with type {known_type!r}.")
        definition = definition or self._definitions.definition(type_name)
        qos = offered_qos_yaml([OfferedQos()]) if qos_profiles_yaml is None else qos_profiles_yaml
        channel_id = self._writer.register_channel(
            topic=name,
            message_encoding=SERIALIZATION_FORMAT,
            schema_id=self._schema_id(definition),
            metadata={"offered_qos_profiles": qos, "topic_type_hash": definition.type_hash},
        )
        # A split file re-declares the bag's topics: their counts go on.
        topic = self._bag.topics.setdefault(
            name, TopicRecord(name, definition.type_name, qos, definition.type_hash)
        )
        self._channels[name] = (channel_id, topic)

    def write(
        self, topic: str, serialized_cdr: bytes, log_time_ns: int, publish_time_ns: int
    ) -> None:
        """Write one CDR-serialised message.

        Args:
            topic: A topic declared with :meth:`add_topic`.
            serialized_cdr: The message as ``rclpy.serialization.serialize_message`` returns it.
            log_time_ns: When the message was received, in ns since the epoch.
            publish_time_ns: When the message was sent, in ns since the epoch.

        Raises:
            RecorderError: the topic was not added, or the recorder is closed.
        """
        self._ensure_open()
        try:
            channel_id, record = self._channels[topic]
        except KeyError:
            raise RecorderError(
                f"Topic {topic!r} was not added with add_topic before writing to {self._path}."
            ) from None
        self._writer.add_message(channel_id, log_time_ns, serialized_cdr, publish_time_ns)
        self._bag.count(record, log_time_ns)
        now_s = time.monotonic()
        if now_s - self._last_flush_s >= self._flush_interval_s:
            self._writer.flush()
            self._last_flush_s = now_s

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write a named key/value metadata record (e.g. the run's parameters).

        Raises:
            RecorderError: ``name`` is ``rosbag2`` (reserved), or a key or value is not a string.
        """
        self._ensure_open()
        if name == METADATA_RECORD_NAME:
            raise RecorderError(
                f"Metadata name {name!r} is reserved for the bag metadata; pass the run's data "
                "as McapRecorder(metadata=...) instead."
            )
        self._writer.add_metadata(name, string_map(name, data))

    def add_attachment(
        self,
        name: str,
        media_type: str,
        data: bytes,
        *,
        log_time_ns: int | None = None,
        create_time_ns: int | None = None,
    ) -> None:
        """Attach a file (e.g. the parameter YAML) with its media type, e.g. ``text/yaml``.

        Times are ns since the epoch; both default to now.
        """
        self._ensure_open()
        now_ns = time.time_ns()
        self._writer.add_attachment(
            create_time=now_ns if create_time_ns is None else create_time_ns,
            log_time=now_ns if log_time_ns is None else log_time_ns,
            name=name,
            media_type=media_type,
            data=data,
        )

    def close(self) -> None:
        """Write the final ``rosbag2`` record, the summary and the footer; close the file.

        Closing twice does nothing.
        """
        if self._closed:
            return
        self._closed = True
        self._write_bag_metadata()
        self._writer.finish()
        self._file.close()

    def _schema_id(self, definition: MessageDefinition) -> int:
        if definition.type_name not in self._schema_ids:
            self._schema_ids[definition.type_name] = self._writer.register_schema(
                name=definition.type_name,
                encoding=SCHEMA_ENCODING,
                data=definition.text.encode("utf-8"),
            )
        return self._schema_ids[definition.type_name]

    def _write_bag_metadata(self) -> None:
        self._writer.add_metadata(
            METADATA_RECORD_NAME, {METADATA_RECORD_KEY: self._bag.to_yaml()}
        )

    def _ensure_open(self) -> None:
        if self._closed:
            raise RecorderError(f"The recording {self._path} is already closed.")


def string_map(name: str, data: Mapping[str, str]) -> dict[str, str]:
    """``data`` as a plain dict, after checking that every key and value is a string."""
    for key, value in data.items():
        if not isinstance(key, str) or not isinstance(value, str):
            raise RecorderError(
                f"Metadata {name!r} entry {key!r}: {value!r} is not a string key and value."
            )
    return dict(data)
