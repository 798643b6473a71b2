"""The errors raised by fts_control.recording; each message is one sentence that names the file."""


class RecordingError(Exception):
    """Base class of every error raised by fts_control.recording."""


class RecorderError(RecordingError):
    """A recording could not be written as asked (existing file, unknown topic or type)."""


class MessageDefinitionError(RecorderError):
    """A message type's .msg definition could not be found in the installed ROS packages."""


class LogError(RecordingError):
    """A recording could not be read: the file is not a complete, valid rosbag2 MCAP file."""


class NotMcapError(LogError):
    """The file does not start with the MCAP magic bytes."""


class TruncatedLogError(LogError):
    """The file ends before its summary (the recorder was killed); it can be recovered."""


class MissingTopicError(LogError):
    """A topic the caller requires is not in the recording."""


class WrongTypeError(LogError):
    """A topic in the recording has another message type than the caller requires."""


class RecoveryError(RecordingError):
    """A damaged recording could not be recovered (output exists, or input is not MCAP)."""
