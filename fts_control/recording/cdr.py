"""Exact CDR (XCDR1, little endian) of the graph's two message types, both directions.

Why it exists: ``rclpy.serialization.serialize_message`` returns a buffer of the *estimated*
size (docs/recording.md), which ``rosbags`` rejects, and decoding 300,000 messages one by one
with ``mcap_ros2`` takes longer than ``analyze``'s 10 s budget. These functions write the bytes
a ``raw=True`` subscription receives (tested against one) and read the float64 arrays of a
message as numpy views, without building a ROS message.

Layout: a 4-byte encapsulation header ``00 01 00 00``, then the fields; each primitive is
aligned to its size counted from the end of the header; a string is ``uint32 length`` (with
the NUL) followed by its bytes and a NUL; a sequence is ``uint32 count`` then its elements.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Sequence

import numpy as np

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR_LE, options 0
_BODY = len(ENCAPSULATION)
_U32 = struct.Struct("<I")
_I32U32 = struct.Struct("<iI")


class CdrError(ValueError):
    """The bytes are not the CDR of the expected message type; the text says where."""


class _Writer:
    def __init__(self) -> None:
        self.buffer = bytearray(ENCAPSULATION)

    def align(self, size: int) -> None:
        self.buffer.extend(b"\x00" * ((-(len(self.buffer) - _BODY)) % size))

    def u32(self, value: int) -> None:
        self.align(4)
        self.buffer.extend(_U32.pack(value))

    def string(self, text: str) -> None:
        data = text.encode()
        self.u32(len(data) + 1)
        self.buffer.extend(data + b"\x00")

    def doubles(self, values) -> None:
        array = np.ascontiguousarray(values, dtype="<f8")
        self.u32(array.size)
        if array.size:
            self.align(8)
            self.buffer.extend(array.tobytes())


def joint_state_cdr(message) -> bytes:
    """The CDR of a sensor_msgs/JointState message object."""
    writer = _Writer()
    writer.buffer.extend(_I32U32.pack(message.header.stamp.sec, message.header.stamp.nanosec))
    writer.string(message.header.frame_id)
    writer.u32(len(message.name))
    for name in message.name:
        writer.string(name)
    for values in (message.position, message.velocity, message.effort):
        writer.doubles(values)
    return bytes(writer.buffer)


def float64_multi_array_cdr(message) -> bytes:
    """The CDR of a std_msgs/Float64MultiArray message object."""
    writer = _Writer()
    writer.u32(len(message.layout.dim))
    for dim in message.layout.dim:
        writer.string(dim.label)
        writer.u32(dim.size)
        writer.u32(dim.stride)
    writer.u32(message.layout.data_offset)
    writer.doubles(message.data)
    return bytes(writer.buffer)


class _Reader:
    def __init__(self, raw: bytes, what: str) -> None:
        if raw[:2] != ENCAPSULATION[:2]:
            raise CdrError(f"{what}: encapsulation {raw[:4].hex()} is not little-endian CDR")
        self.raw = raw
        self.offset = _BODY
        self.what = what

    def align(self, size: int) -> None:
        self.offset += (-(self.offset - _BODY)) % size

    def u32(self) -> int:
        self.align(4)
        if self.offset + 4 > len(self.raw):
            raise CdrError(f"{self.what}: ends at byte {len(self.raw)} inside a field")
        (value,) = _U32.unpack_from(self.raw, self.offset)
        self.offset += 4
        return value

    def string(self) -> str:
        length = self.u32()
        end = self.offset + length
        if length == 0 or end > len(self.raw):
            raise CdrError(f"{self.what}: string of {length} bytes at {self.offset} overruns the message")
        text = self.raw[self.offset:end - 1].decode()
        self.offset = end
        return text

    def doubles(self) -> np.ndarray:
        count = self.u32()
        if count:
            self.align(8)
        end = self.offset + 8 * count
        if end > len(self.raw):
            raise CdrError(f"{self.what}: {count} doubles at {self.offset} overrun the message")
        values = np.frombuffer(self.raw, dtype="<f8", count=count, offset=self.offset)
        self.offset = end
        return values


@dataclass(frozen=True)
class JointStateArrays:
    """The parts of a JointState the analysis needs; arrays in the message's joint order."""

    stamp_ns: int
    names: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


def read_joint_state(raw: bytes) -> JointStateArrays:
    """Decode a sensor_msgs/JointState CDR buffer."""
    reader = _Reader(raw, "sensor_msgs/msg/JointState")
    if len(raw) < _BODY + 8:
        raise CdrError(f"sensor_msgs/msg/JointState: {len(raw)} bytes is too short")
    sec, nanosec = _I32U32.unpack_from(raw, _BODY)
    reader.offset += 8
    reader.string()  # frame_id
    names = tuple(reader.string() for _ in range(reader.u32()))
    position, velocity, effort = reader.doubles(), reader.doubles(), reader.doubles()
    return JointStateArrays(sec * 1_000_000_000 + nanosec, names, position, velocity, effort)


@dataclass(frozen=True)
class MultiArray:
    """A Float64MultiArray: its dims as (label, size, stride), data_offset and data."""

    dims: tuple[tuple[str, int, int], ...]
    data_offset: int
    data: np.ndarray


def read_float64_multi_array(raw: bytes) -> MultiArray:
    """Decode a std_msgs/Float64MultiArray CDR buffer."""
    reader = _Reader(raw, "std_msgs/msg/Float64MultiArray")
    dims = tuple((reader.string(), reader.u32(), reader.u32()) for _ in range(reader.u32()))
    data_offset = reader.u32()
    return MultiArray(dims, data_offset, reader.doubles())


def stack_rows(rows: Sequence[np.ndarray], width: int, what: str) -> np.ndarray:
    """Rows of equal length as one (count, width) array; CdrError naming ``what`` otherwise."""
    bad = next((i for i, row in enumerate(rows) if row.shape != (width,)), None)
    if bad is not None:
        raise CdrError(f"{what}: message {bad} has {rows[bad].size} values, expected {width}")
    return np.stack(rows) if rows else np.zeros((0, width))


class JointStateReader:
    """:func:`read_joint_state` for a stream whose messages share a layout (same frame, joints
    and lengths): after the first, a byte comparison of that prefix replaces the parse."""

    def __init__(self) -> None:
        self._length = -1
        self._fixed = b""
        self._template: JointStateArrays | None = None
        self._offsets: tuple[int, int, int] = (0, 0, 0)

    def read(self, raw: bytes) -> JointStateArrays:
        template = self._template
        if template is not None and len(raw) == self._length and raw.startswith(self._fixed, _BODY + 8):
            sec, nanosec = _I32U32.unpack_from(raw, _BODY)
            n = len(template.names)
            p, v, e = self._offsets
            return JointStateArrays(
                sec * 1_000_000_000 + nanosec, template.names,
                np.frombuffer(raw, "<f8", n, p), np.frombuffer(raw, "<f8", n, v), np.frombuffer(raw, "<f8", n, e),
            )
        state = read_joint_state(raw)
        n = len(state.names)
        if state.position.size == n and state.velocity.size == n and state.effort.size == n and n:
            offsets = tuple(array.__array_interface__["data"][0] - np.frombuffer(raw, np.uint8).__array_interface__["data"][0]
                            for array in (state.position, state.velocity, state.effort))
            self._offsets = offsets  # type: ignore[assignment]
            self._fixed = bytes(raw[_BODY + 8:offsets[0]])
            self._length = len(raw)
            self._template = state
        return state


class Float64MultiArrayReader:
    """:func:`read_float64_multi_array` for a stream of one layout: after the first message, a
    byte comparison of the layout and the data length replaces the parse."""

    def __init__(self) -> None:
        self._length = -1
        self._prefix = b""
        self._template: MultiArray | None = None

    def read(self, raw: bytes) -> MultiArray:
        template = self._template
        if template is not None and len(raw) == self._length and raw.startswith(self._prefix):
            data = np.frombuffer(raw, "<f8", template.data.size, len(self._prefix))
            return MultiArray(template.dims, template.data_offset, data)
        array = read_float64_multi_array(raw)
        start = len(raw) - 8 * array.data.size
        self._prefix, self._length, self._template = bytes(raw[:start]), len(raw), array
        return array
