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
class BagMetadata:
    """rosbag2's bag metadata of one recording (one MCAP file).

    Times are nanoseconds: ``starting_time_ns`` since the epoch of the log times written,
    ``duration_ns`` from the first to the last log time.
    """

    file_name: str
    custom_data: dict[str, str] = field(default_factory=dict)
    topics: list[TopicRecord] = field(default_factory=list)
    starting_time_ns: int = 0
    duration_ns: int = 0

    @property
    def message_count(self) -> int:
        """Messages written on all topics."""
        return sum(topic.message_count for topic in self.topics)

    def to_yaml(self) -> str:
        """The ``serialized_metadata`` YAML text (the bag metadata node, without the
        ``rosbag2_bagfile_information`` key that only ``metadata.yaml`` adds)."""
        duration = {"nanoseconds": self.duration_ns}
        starting_time = {"nanoseconds_since_epoch": self.starting_time_ns}
        return _dump({
            "version": METADATA_VERSION,
            "storage_identifier": STORAGE_IDENTIFIER,
            "duration": duration,
            "starting_time": starting_time,
            "message_count": self.message_count,
            "topics_with_message_count": [_topic_yaml_dict(topic) for topic in self.topics],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.file_name],
            "files": [{
                "path": self.file_name,
                "starting_time": starting_time,
                "duration": duration,
                "message_count": self.message_count,
            }],
            "custom_data": dict(self.custom_data),
            "ros_distro": ROS_DISTRO,
        })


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
