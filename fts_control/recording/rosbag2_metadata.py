"""rosbag2's YAML: offered QoS profiles and the bag metadata (version 9, as ROS 2 Jazzy writes).

Matches ``rosbag2_storage/src/rosbag2_storage/qos.cpp`` (``serialize_rclcpp_qos_vector``: policies
as strings since version 9, durations as ``{sec, nsec}``) and
``rosbag2_storage/include/rosbag2_storage/yaml.hpp`` (``convert<BagMetadata>::encode``, keys in
that order). The MCAP storage stores the latter under the metadata record ``rosbag2``, key
``serialized_metadata``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal, Sequence

import yaml

METADATA_VERSION = 9
"""rosbag2 bag metadata version written by ROS 2 Jazzy."""

ROS_DISTRO = "jazzy"
STORAGE_IDENTIFIER = "mcap"
SERIALIZATION_FORMAT = "cdr"
METADATA_RECORD_NAME = "rosbag2"
METADATA_RECORD_KEY = "serialized_metadata"
METADATA_FILE_KEY = "rosbag2_bagfile_information"
"""The one key of a bag folder's ``metadata.yaml``; beneath it, the bag metadata."""

_INFINITE_DURATION = {"sec": 9223372036, "nsec": 854775807}
"""RMW_DURATION_INFINITE as rosbag2 writes it (what Fast DDS reports for an unset deadline)."""


@dataclass(frozen=True)
class OfferedQos:
    """One publisher's offered QoS, as rosbag2 records it from the graph.

    rosbag2 learns offers from ``get_publishers_info_by_topic``, which reports no history, so
    a recorded offer reads ``history: unknown, depth: 0``; those are the defaults here.
    Durations (deadline, lifespan, lease) are written as infinite.
    """

    reliability: Literal["reliable", "best_effort"] = "reliable"
    durability: Literal["volatile", "transient_local"] = "volatile"
    history: Literal["unknown", "keep_last", "keep_all"] = "unknown"
    depth: int = 0

    def to_yaml_dict(self) -> dict[str, Any]:
        """This offer as the mapping rosbag2's ``convert<Rosbag2QoS>::encode`` produces."""
        return {
            "history": self.history,
            "depth": self.depth,
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": dict(_INFINITE_DURATION),
            "lifespan": dict(_INFINITE_DURATION),
            "liveliness": "automatic",
            "liveliness_lease_duration": dict(_INFINITE_DURATION),
            "avoid_ros_namespace_conventions": False,
        }


def offered_qos_yaml(offers: Sequence[OfferedQos]) -> str:
    """The ``offered_qos_profiles`` string of an MCAP channel for these offers."""
    return _dump([offer.to_yaml_dict() for offer in offers])


@dataclass
class TopicRecord:
    """A recorded topic and how many messages were written on it."""

    name: str
    type_name: str
    offered_qos_profiles: str
    type_hash: str
    message_count: int = 0


@dataclass
class FileRecord:
    """One MCAP file of a bag: its name beside ``metadata.yaml`` and the log times it holds (ns)."""

    path: str
    message_count: int = 0
    first_log_time_ns: int | None = None
    last_log_time_ns: int | None = None

    def count(self, log_time_ns: int) -> None:
        """One more message, logged at ``log_time_ns``."""
        self.message_count += 1
        if self.first_log_time_ns is None:
            self.first_log_time_ns = self.last_log_time_ns = log_time_ns
        else:
            self.first_log_time_ns = min(self.first_log_time_ns, log_time_ns)
            self.last_log_time_ns = max(self.last_log_time_ns, log_time_ns)

    def to_yaml_dict(self) -> dict[str, Any]:
        """This file's entry of ``files`` (``convert<FileInformation>::encode``)."""
        duration, starting_time = _times(self.first_log_time_ns, self.last_log_time_ns)
        return {"path": self.path, "starting_time": starting_time, "duration": duration,
                "message_count": self.message_count}


@dataclass
class BagMetadata:
    """rosbag2's bag metadata of one recording: one MCAP file, or the split files of a bag.

    ``topics`` counts the messages of the whole bag; each of ``files`` those of one file, the
    last being the one written now. Times are ns since the epoch of the log times written.
    """

    custom_data: dict[str, str] = field(default_factory=dict)
    topics: dict[str, TopicRecord] = field(default_factory=dict)
    files: list[FileRecord] = field(default_factory=list)

    @property
    def message_count(self) -> int:
        """Messages written on all topics."""
        return sum(topic.message_count for topic in self.topics.values())

    def add_file(self, path: str) -> None:
        """Begin the next file, ``path`` (relative to the bag's folder)."""
        self.files.append(FileRecord(path))

    def count(self, topic: TopicRecord, log_time_ns: int) -> None:
        """One more message on ``topic``, written into the newest file."""
        topic.message_count += 1
        self.files[-1].count(log_time_ns)

    def to_yaml_dict(self) -> dict[str, Any]:
        """The bag metadata node, keys in the order of ``convert<BagMetadata>::encode``."""
        timed = [file for file in self.files if file.message_count]
        first = min((file.first_log_time_ns for file in timed), default=None)
        last = max((file.last_log_time_ns for file in timed), default=None)
        duration, starting_time = _times(first, last)
        return {
            "version": METADATA_VERSION,
            "storage_identifier": STORAGE_IDENTIFIER,
            "duration": duration,
            "starting_time": starting_time,
            "message_count": self.message_count,
            "topics_with_message_count": [_topic_yaml_dict(topic) for topic in self.topics.values()],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [file.path for file in self.files],
            "files": [file.to_yaml_dict() for file in self.files],
            "custom_data": dict(self.custom_data),
            "ros_distro": ROS_DISTRO,
        }

    def to_yaml(self) -> str:
        """The ``serialized_metadata`` YAML text (the bag metadata node, without the
        ``rosbag2_bagfile_information`` key that only ``metadata.yaml`` adds)."""
        return _dump(self.to_yaml_dict())

    def to_metadata_file(self) -> str:
        """The text of the bag folder's ``metadata.yaml`` (``MetadataIo::write_metadata``)."""
        return _dump({METADATA_FILE_KEY: self.to_yaml_dict()})


def _times(first_ns: int | None, last_ns: int | None) -> tuple[dict[str, int], dict[str, int]]:
    """The ``duration`` and ``starting_time`` nodes of the log times from ``first_ns`` to
    ``last_ns`` (0 and 0 without any)."""
    first_ns = first_ns or 0
    return {"nanoseconds": (last_ns or 0) - first_ns}, {"nanoseconds_since_epoch": first_ns}


def parse_bag_metadata(text: str) -> dict[str, Any]:
    """The mapping of a ``serialized_metadata`` YAML text (raises ``yaml.YAMLError``)."""
    parsed = yaml.safe_load(text)
    if not isinstance(parsed, dict):
        raise yaml.YAMLError("serialized_metadata is not a YAML mapping")
    return parsed


def _topic_yaml_dict(topic: TopicRecord) -> dict[str, Any]:
    return {
        "topic_metadata": {
            "name": topic.name,
            "type": topic.type_name,
            "serialization_format": SERIALIZATION_FORMAT,
            "offered_qos_profiles": yaml.safe_load(topic.offered_qos_profiles) or [],
            "type_description_hash": topic.type_hash,
        },
        "message_count": topic.message_count,
    }


class _PlainDumper(yaml.SafeDumper):
    """Writes repeated values in full, as yaml-cpp does, instead of as ``&id``/``*id`` aliases."""

    def ignore_aliases(self, data: object) -> bool:
        return True


def _dump(node: object) -> str:
    return yaml.dump(node, Dumper=_PlainDumper, sort_keys=False, default_flow_style=False)
