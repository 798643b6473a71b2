"""Recording fts_control runs as rosbag2-compatible MCAP files: write, read, recover.

Plain library classes; a ROS node only drives them. See docs/recording.md.
"""

from fts_control.recording.errors import (
    LogError,
    MessageDefinitionError,
    MissingTopicError,
    NotMcapError,
    RecorderError,
    RecordingError,
    RecoveryError,
    TruncatedLogError,
    WrongTypeError,
)
from fts_control.recording.message_definitions import MessageDefinition, MessageDefinitionSource
from fts_control.recording.reader import Attachment, LoggedMessage, McapLog, TopicInfo
from fts_control.recording.recover import RecoveryReport, recover, recover_bag
from fts_control.recording.rosbag2_metadata import OfferedQos, offered_qos_yaml
from fts_control.recording.split_recorder import SplitLimits, SplitRecorder
from fts_control.recording.writer import COMPRESSIONS, McapRecorder

__all__ = [
    "COMPRESSIONS",
    "Attachment",
    "LogError",
    "LoggedMessage",
    "McapLog",
    "McapRecorder",
    "MessageDefinition",
    "MessageDefinitionError",
    "MessageDefinitionSource",
    "MissingTopicError",
    "NotMcapError",
    "offered_qos_yaml",
    "OfferedQos",
    "RecorderError",
    "RecordingError",
    "recover",
    "recover_bag",
    "RecoveryError",
    "RecoveryReport",
    "SplitLimits",
    "SplitRecorder",
    "TopicInfo",
    "TruncatedLogError",
    "WrongTypeError",
]
