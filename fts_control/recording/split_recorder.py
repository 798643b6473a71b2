"""``SplitRecorder``: a recording split into several MCAP files, as ``ros2 bag record
--max-bag-duration / --max-bag-size`` splits it (ROS 2 Jazzy).

As rosbag2's ``SequentialWriter::write`` does, the limits are checked before each message is
written: when the open file's bytes on disk have reached ``max_size_bytes``, or the message's log
time lies more than ``max_duration_s`` after the file's first, the file is closed and the message
goes into the next one. So the message that crosses a limit is the last of its file; a split
happens only at a message boundary. Files are named as rosbag2 names them
(:func:`~fts_control.recording.bag_layout.split_file_path`), and one ``metadata.yaml`` describes
the whole bag.

Each file is a complete, indexed MCAP file on its own: every topic (schema and channel) is
declared in each, each metadata record added before the split (the run's parameters) is written
again into each, and its ``rosbag2`` record holds the bag's metadata as far as it has been
written. ``metadata.yaml`` is rewritten whenever a file is closed, listing the closed files, so
that after a crash the folder reads as the bag of its complete files. A file's chunk index stays
in memory only until the file is closed, so a recorder's memory stays bounded over a long run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

from fts_control.recording.bag_layout import FILE_EXTENSION, split_file_path, write_metadata_file
from fts_control.recording.closing import Closing
from fts_control.recording.errors import RecorderError
from fts_control.recording.message_definitions import MessageDefinition, MessageDefinitionSource
from fts_control.recording.rosbag2_metadata import BagMetadata
from fts_control.recording.writer import (
    DEFAULT_CHUNK_SIZE,
    DEFAULT_FLUSH_INTERVAL_S,
    McapRecorder,
    string_map,
)

MINIMUM_SPLIT_SIZE = 1024
"""Smallest ``max_size_bytes``, in bytes, as rosbag2's MCAP storage's ``get_minimum_split_file_size``."""


@dataclass(frozen=True)
class SplitLimits:
    """When the open file of a recording is closed and the next begun; 0 means no such limit.

    Attributes:
        max_duration_s: Seconds of log time per file (``--max-bag-duration``; rosbag2 takes
            whole seconds, any positive number is accepted here).
        max_size_bytes: Bytes per file (``--max-bag-size``), at least :data:`MINIMUM_SPLIT_SIZE`.
    """

    max_duration_s: float = 0.0
    max_size_bytes: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.max_duration_s) and self.max_duration_s >= 0):
            raise RecorderError(
                f"max_bag_duration {self.max_duration_s} s must be 0 (no split) or a positive "
                "number of seconds."
            )
        if self.max_size_bytes != 0 and self.max_size_bytes < MINIMUM_SPLIT_SIZE:
            raise RecorderError(
                f"max_bag_size {self.max_size_bytes} bytes must be 0 (no split) or at least "
                f"{MINIMUM_SPLIT_SIZE} bytes."
            )

    @property
    def splits(self) -> bool:
        """Whether either limit is set."""
        return self.max_duration_s > 0 or self.max_size_bytes > 0


NO_SPLIT = SplitLimits()


class SplitRecorder(Closing):
    """Writes serialized ROS 2 messages into a new rosbag2 bag folder of split MCAP files.

    The same calls as :class:`McapRecorder` (``add_topic``, ``write``, ``add_metadata``,
    ``add_attachment``, ``close``); use as a context manager.
    """

    def __init__(
        self,
        folder: str | Path,
        limits: SplitLimits,
        *,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S,
        metadata: Mapping[str, str] | None = None,
        definitions: MessageDefinitionSource | None = None,
        compression: str = "none",
    ) -> None:
        """Create the folder and its first file, ``<folder name>_0.mcap``.

        Args:
            folder: The bag folder to create; it must not exist, and its name must not end in
                ``.mcap`` (it is a folder, as rosbag2's ``--output``).
            limits: When a file is closed and the next begun.
            chunk_size, flush_interval_s, metadata, definitions, compression: as
                :class:`McapRecorder` takes them, for every file.

        Raises:
            RecorderError: ``folder`` exists or is named ``*.mcap``, ``limits`` set no limit,
                or an option is invalid.
        """
        self._folder = Path(folder)
        if not limits.splits:
            raise RecorderError(
                f"The split recording {self._folder} needs max_bag_duration or max_bag_size."
            )
        if self._folder.suffix == FILE_EXTENSION:
            raise RecorderError(
                f"A split recording is a folder of {FILE_EXTENSION} files; name it without "
                f"{FILE_EXTENSION}: {self._folder.with_suffix('')}."
            )
        self._limits = limits
        self._bag = BagMetadata(string_map("metadata", metadata or {}))
        self._definitions = definitions or MessageDefinitionSource()
        self._options = {"chunk_size": chunk_size, "flush_interval_s": flush_interval_s,
                         "compression": compression}
        self._topics: dict[str, tuple[str, str | None, MessageDefinition]] = {}
        self._metadata: list[tuple[str, dict[str, str]]] = []
        try:
            self._folder.mkdir(parents=True)
        except FileExistsError:
            raise RecorderError(f"Refusing to overwrite the existing {self._folder}.") from None
        try:
            self._file: McapRecorder | None = self._open_file()
        except RecorderError:  # an invalid option, refused before any file was created
            self._folder.rmdir()
            raise

    @property
    def path(self) -> Path:
        """The bag folder being written."""
        return self._folder

    @property
    def files(self) -> list[Path]:
        """The files written so far, the open one last."""
        return [self._folder / file.path for file in self._bag.files]

    def add_topic(self, name: str, type_name: str, qos_profiles_yaml: str | None = None, *,
                  definition: MessageDefinition | None = None) -> None:
        """Declare a topic in the open file and in every later one (see McapRecorder.add_topic)."""
        definition = definition or self._definitions.definition(type_name)
        self._open().add_topic(name, type_name, qos_profiles_yaml, definition=definition)
        self._topics[name] = (type_name, qos_profiles_yaml, definition)

    def write(
        self, topic: str, serialized_cdr: bytes, log_time_ns: int, publish_time_ns: int
    ) -> None:
        """Write one message, into the next file if the open one has reached a limit."""
        if topic in self._topics and self._reached_limit(log_time_ns):
            self._split()
        self._open().write(topic, serialized_cdr, log_time_ns, publish_time_ns)

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write a metadata record into the open file and into every later one."""
        self._open().add_metadata(name, data)
        self._metadata.append((name, dict(data)))

    def add_attachment(self, name: str, media_type: str, data: bytes, *,
                       log_time_ns: int | None = None, create_time_ns: int | None = None) -> None:
        """Attach a file to the open file only (see McapRecorder.add_attachment)."""
        self._open().add_attachment(name, media_type, data, log_time_ns=log_time_ns,
                                  create_time_ns=create_time_ns)

    def close(self) -> None:
        """Close the open file and write the bag's final ``metadata.yaml``; twice does nothing."""
        if self._file is None:
            return
        self._file.close()
        self._file = None
        write_metadata_file(self._folder, self._bag)

    def _open(self) -> McapRecorder:
        """The file being written; RecorderError once the bag is closed."""
        if self._file is None:
            raise RecorderError(f"The recording {self._folder} is already closed.")
        return self._file

    def _reached_limit(self, log_time_ns: int) -> bool:
        """rosbag2's ``should_split_bagfile``, for a file that holds at least one message."""
        open_file = self._bag.files[-1]
        if self._file is None or open_file.first_log_time_ns is None:
            return False
        size, duration = self._limits.max_size_bytes, self._limits.max_duration_s
        return ((size > 0 and self._file.size_bytes >= size)
                or (duration > 0 and log_time_ns - open_file.first_log_time_ns > duration * 1e9))

    def _split(self) -> None:
        self._file.close()
        write_metadata_file(self._folder, self._bag)
        self._file = self._open_file()

    def _open_file(self) -> McapRecorder:
        """The next file, with every topic and metadata record declared so far."""
        recorder = McapRecorder(split_file_path(self._folder, len(self._bag.files)),
                                bag=self._bag, definitions=self._definitions, **self._options)
        for name, (type_name, qos, definition) in self._topics.items():
            recorder.add_topic(name, type_name, qos, definition=definition)
        for name, data in self._metadata:
            recorder.add_metadata(name, data)
        return recorder


def open_recorder(path: str | Path, limits: SplitLimits = NO_SPLIT,
                  **options) -> McapRecorder | SplitRecorder:
    """A recorder of one bare MCAP file ``path``, or of the split bag folder ``path`` if
    ``limits`` split; ``options`` as :class:`McapRecorder` takes them."""
    if limits.splits:
        return SplitRecorder(path, limits, **options)
    return McapRecorder(path, **options)
