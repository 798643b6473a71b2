"""Full ``ros2msg`` message definitions and type hashes, read from the installed ROS packages.

The text is built the way rosbag2 (Jazzy) does it in
``rosbag2_cpp/src/rosbag2_cpp/message_definitions/local_message_definition_source.cpp``:
the root ``.msg`` text, then for each dependency not yet seen (sorted, depth first) a newline,
a line of 80 ``=``, ``MSG: pkg/Type`` and that type's own text.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Sequence

from ..core.share_directories import install_prefixes, share_directories
from .errors import MessageDefinitionError

SCHEMA_ENCODING = "ros2msg"
"""MCAP schema encoding of a ``.msg`` definition (rosbag2 and mcap_ros2 name it so)."""

_DELIMITER = "=" * 80 + "\n"
# Field types in .msg text ("foo_msgs/Bar" in "foo_msgs/Bar[] bar"), as rosbag2 matches them.
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string",
})
_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_NAME = re.compile(rf"^({_NAME})/(?:({_NAME})/)?({_NAME})$")
_MAX_DEPTH = 50


@dataclass(frozen=True)
class MessageDefinition:
    """What an MCAP schema and channel need to know about one message type.

    Attributes:
        type_name: Full ROS type name, e.g. ``sensor_msgs/msg/JointState``.
        text: The ``ros2msg`` definition with all dependencies appended.
        type_hash: ``RIHS01_…`` type description hash, or ``""`` if the package ships none.
    """

    type_name: str
    text: str
    type_hash: str


@dataclass(frozen=True)
class _TypeName:
    """A ROS type name split into package, interface folder (``msg``) and type."""

    package: str
    folder: str
    name: str

    @classmethod
    def parse(cls, type_name: str) -> _TypeName:
        match = _TYPE_NAME.match(type_name)
        if match is None:
            raise MessageDefinitionError(
                f"Message type {type_name!r} is not of the form 'pkg/msg/Type' or 'pkg/Type'."
            )
        package, folder, name = match.groups()
        return cls(package, folder or "msg", name)

    @property
    def full(self) -> str:
        return f"{self.package}/{self.folder}/{self.name}"


class MessageDefinitionSource:
    """Looks up message definitions in the ament index of the given install prefixes."""

    def __init__(self, prefixes: Sequence[Path] | None = None) -> None:
        """Search ``prefixes`` (default :func:`~fts_control.core.share_directories.install_prefixes`) in order."""
        self._prefixes = list(prefixes) if prefixes is not None else install_prefixes()
        self._own_text = cache(self._read_own_text)

    def definition(self, type_name: str) -> MessageDefinition:
        """The full definition and type hash of ``type_name`` (``pkg/msg/Type`` or ``pkg/Type``).

        Raises:
            MessageDefinitionError: the type or one of its dependencies is not installed.
        """
        parsed = _TypeName.parse(type_name)
        seen: set[str] = set()
        text = self._text_with_dependencies(parsed, seen, _MAX_DEPTH)
        return MessageDefinition(parsed.full, text, self._type_hash(parsed))

    def _text_with_dependencies(self, type_name: _TypeName, seen: set[str], depth: int) -> str:
        if depth <= 0:
            raise MessageDefinitionError(
                f"Message type {type_name.full!r} nests deeper than {_MAX_DEPTH} levels."
            )
        own_text = self._own_text(type_name)
        result = own_text
        for dependency in sorted(_dependencies(own_text, type_name.package)):
            if dependency not in seen:
                seen.add(dependency)
                nested = self._text_with_dependencies(
                    _TypeName.parse(dependency), seen, depth - 1
                )
                result += f"\n{_DELIMITER}MSG: {dependency}\n{nested}"
        return result

    def _read_own_text(self, type_name: _TypeName) -> str:
        path = self._share_directory(type_name) / type_name.folder / f"{type_name.name}.msg"
        try:
            return path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise MessageDefinitionError(
                f"Message type {type_name.full!r} has no definition file {path}."
            ) from None

    def _type_hash(self, type_name: _TypeName) -> str:
        path = self._share_directory(type_name) / type_name.folder / f"{type_name.name}.json"
        if not path.is_file():
            return ""
        hashes = json.loads(path.read_text(encoding="utf-8")).get("type_hashes", [])
        return next(
            (entry["hash_string"] for entry in hashes if entry["type_name"] == type_name.full), ""
        )

    def _share_directory(self, type_name: _TypeName) -> Path:
        """The first share directory of the type's package under the prefixes."""
        directories = share_directories(type_name.package, self._prefixes)
        if directories:
            return directories[0]
        searched = ", ".join(str(prefix) for prefix in self._prefixes)
        raise MessageDefinitionError(
            f"Package {type_name.package!r} of message type {type_name.full!r} has no share "
            f"directory under {searched}; install it or set AMENT_PREFIX_PATH."
        )


def _dependencies(text: str, package: str) -> set[str]:
    """The non-primitive field types named in ``.msg`` text, qualified with ``package``."""
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        found.add(field_type if "/" in field_type else f"{package}/{field_type}")
    return found
