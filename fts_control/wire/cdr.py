"""Exact CDR (XCDR1, little endian) of the graph's two message types, both directions, and a
reader of trajectory_msgs/JointTrajectory (the controller's goals).

Why it exists: the nodes publish and take serialized messages (``raw=True``), because rclpy's
conversion between Python message objects and C structs costs more per hop than the
middleware itself here (docs/topics.md, "Wire format"); the recorder writes these bytes as
they arrive, and reading a log decodes them to numpy views without building ROS messages.
The templates write the bytes rclpy's own serializer writes for the same message (tested
against a ``raw=True`` subscription and ``rclpy.serialization``).

Layout: a 4-byte encapsulation header ``00 01 00 00``, then the fields; each primitive is
aligned to its size counted from the end of the header; a string is ``uint32 length`` (with
the NUL) followed by its bytes and a NUL; a sequence is ``uint32 count`` then its elements.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np

from ..logic.joint_trajectory import POINT_FIELDS, TrajectoryArrays
from ..logic.realtime import NANOSECONDS

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR_LE, options 0
_BODY = len(ENCAPSULATION)
_U32 = struct.Struct("<I")
_I32U32 = struct.Struct("<iI")


class CdrError(ValueError):
    """The bytes are not the CDR of the expected message type; the text says where."""


# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------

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

    def doubles(self, count: int) -> int:
        """A sequence of ``count`` zeros; returns the byte offset of its first element."""
        self.u32(count)
        if count:
            self.align(8)
        offset = len(self.buffer)
        self.buffer.extend(bytes(8 * count))
        return offset


def clock_cdr(stamp_ns: int) -> bytes:
    """CDR of a rosgraph_msgs/Clock holding ``stamp_ns`` (builtin_interfaces/Time: sec, nanosec)."""
    return ENCAPSULATION + _I32U32.pack(*divmod(stamp_ns, NANOSECONDS))


class JointStateTemplate:
    """CDR of sensor_msgs/JointState messages that share frame and joint names: the stamp and
    the three arrays are written into a prebuilt buffer (a few µs, no message object)."""

    def __init__(self, joint_names: Sequence[str], frame_id: str = ""):
        writer = _Writer()
        writer.buffer.extend(_I32U32.pack(0, 0))
        writer.string(frame_id)
        writer.u32(len(joint_names))
        for name in joint_names:
            writer.string(name)
        n = len(joint_names)
        offsets = tuple(writer.doubles(n) for _ in range(3))
        self._buffer = writer.buffer  # never resized: the views below stay valid
        self._rows = tuple(np.frombuffer(self._buffer, "<f8", n, offset) for offset in offsets)
        self._n = n

    def encode(self, sec: int, nanosec: int, position, velocity, effort) -> bytes:
        _I32U32.pack_into(self._buffer, _BODY, sec, nanosec)
        n = self._n
        for view, row in zip(self._rows, (position, velocity, effort)):
            if len(row) != n:  # checked: numpy would broadcast a single value
                raise ValueError(f"JointState row of {len(row)} values, expected {n}")
            view[:] = row
        return bytes(self._buffer)


class Float64MultiArrayTemplate:
    """CDR of std_msgs/Float64MultiArray messages of one layout and data length: the data are
    written into a prebuilt buffer. ``encode`` takes the data as one or more pieces whose
    lengths add up to ``size``."""

    def __init__(self, dims: Sequence[tuple[str, int, int]], data_offset: int, size: int):
        writer = _Writer()
        writer.u32(len(dims))
        for label, dim_size, stride in dims:
            writer.string(label)
            writer.u32(dim_size)
            writer.u32(stride)
        writer.u32(data_offset)
        start = writer.doubles(size)
        self._buffer = writer.buffer  # never resized: the view below stays valid
        self.data = np.frombuffer(self._buffer, "<f8", size, start)  # the message's data, writable in place
        self.size = size

    def message(self) -> bytes:
        """The message holding ``data`` as it is now."""
        return bytes(self._buffer)

    def encode(self, *pieces) -> bytes:
        data, at = self.data, 0
        for piece in pieces:
            count = len(piece)
            if at + count > self.size:
                break
            data[at:at + count] = piece
            at += count
        else:
            if at == self.size:
                return bytes(self._buffer)
        total = sum(len(piece) for piece in pieces)
        raise ValueError(f"Float64MultiArray data of {total} values, expected {self.size}")


# --------------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------------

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
        try:
            text = self.raw[self.offset:end - 1].decode()
        except UnicodeDecodeError:
            raise CdrError(f"{self.what}: string at {self.offset} is not UTF-8") from None
        self.offset = end
        return text

    def time(self) -> tuple[int, int]:
        """builtin_interfaces Time or Duration: (int32 sec, uint32 nanosec)."""
        self.align(4)
        if self.offset + 8 > len(self.raw):
            raise CdrError(f"{self.what}: ends at byte {len(self.raw)} inside a time")
        value = _I32U32.unpack_from(self.raw, self.offset)
        self.offset += 8
        return value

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


@dataclass(slots=True)  # built per message: a frozen dataclass costs ten times as much
class JointStateArrays:
    """The parts of a JointState the graph needs; read-only arrays in the message's joint order."""

    stamp_ns: int
    names: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


def joint_state_stamp_ns(raw: bytes) -> int:
    """The header stamp of a JointState CDR buffer in ns (builtin_interfaces/Time: sec, nanosec)."""
    sec, nanosec = _I32U32.unpack_from(raw, _BODY)
    return sec * NANOSECONDS + nanosec


def read_joint_state(raw: bytes) -> JointStateArrays:
    """Decode a sensor_msgs/JointState CDR buffer."""
    reader = _Reader(raw, "sensor_msgs/msg/JointState")
    if len(raw) < _BODY + 8:
        raise CdrError(f"sensor_msgs/msg/JointState: {len(raw)} bytes is too short")
    stamp_ns = joint_state_stamp_ns(raw)
    reader.offset += 8
    reader.string()  # frame_id
    names = tuple(reader.string() for _ in range(reader.u32()))
    position, velocity, effort = reader.doubles(), reader.doubles(), reader.doubles()
    return JointStateArrays(stamp_ns, names, position, velocity, effort)


_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"


class _Point(NamedTuple):
    """Where a JointTrajectoryPoint's parts lie in the buffer (absolute byte offsets)."""

    counts: tuple[int, ...]  # values of each of POINT_FIELDS
    count_at: tuple[int, ...]  # each field's uint32 count
    values_at: tuple[int, ...]  # each field's first double (after its padding)
    time_at: int  # time_from_start: int32 sec, uint32 nanosec
    end: int


def _read_point(raw: bytes, offset: int, point: int) -> _Point:
    size = len(raw)
    counts, count_at, values_at = [], [], []
    for _ in POINT_FIELDS:
        offset += -(offset - _BODY) % 4
        if offset + 4 > size:
            raise CdrError(f"{_TRAJECTORY}: ends at byte {size} inside points[{point}]")
        (values,) = _U32.unpack_from(raw, offset)
        count_at.append(offset)
        offset += 4
        if values:
            offset += -(offset - _BODY) % 8
        counts.append(values)
        values_at.append(offset)
        offset += 8 * values
    offset += -(offset - _BODY) % 4
    if offset + 8 > size:
        raise CdrError(f"{_TRAJECTORY}: ends at byte {size} inside points[{point}]")
    return _Point(tuple(counts), tuple(count_at), tuple(values_at), offset, offset + 8)


def _regular_points(raw: bytes, offset: int, count: int, number: int = 0) -> tuple[tuple[int, ...], np.ndarray, np.ndarray] | None:
    """(counts, values_at (fields, count), time_at (count,)) of ``count`` points from
    ``offset`` (the first is points[``number``]) when they repeat the first one's layout, found
    without a Python step per point: with equal counts a point's layout depends only on its
    start modulo 8 (CDR aligns doubles to 8 bytes from the body's start), so points of 8k bytes
    repeat one by one and others every two if those two make 8k bytes; the counts at every
    predicted place are checked in the bytes. None otherwise."""
    first = _read_point(raw, offset, number)
    period = 1 if (first.end - offset) % 8 == 0 or count == 1 else 2
    layouts = [first] if period == 1 else [first, _read_point(raw, first.end, number + 1)]
    cycle = layouts[-1].end - offset  # bytes of one period of points
    if cycle % 8 or any(layout.counts != first.counts for layout in layouts):
        return None
    point = np.arange(count)
    shift, layout = (point // period) * cycle, point % period
    if shift[-1] + layouts[layout[-1]].end > len(raw):
        return None
    words = np.frombuffer(raw, "<u4", len(raw) // 4)  # the counts and times are 4-aligned
    for field, values in enumerate(first.counts):
        count_at = shift + np.array([layout_point.count_at[field] for layout_point in layouts])[layout]
        if not np.all(words[count_at // 4] == values):
            return None
    values_at = np.stack([shift + np.array([layout_point.values_at[field] for layout_point in layouts])[layout]
                          for field in range(len(POINT_FIELDS))])
    time_at = shift + np.array([layout_point.time_at for layout_point in layouts])[layout]
    return first.counts, values_at, time_at


def _point_table(raw: bytes, offset: int, count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The counts and values' offsets (fields, count) and the durations' offsets (count,) of
    the ``count`` points from ``offset``: by :func:`_regular_points` from the first point or,
    when the first point's alignment differs from the others' (its length not a multiple of 8
    bytes, the second's one), from the second; else point by point."""
    fields = len(POINT_FIELDS)
    if count == 0:
        return np.zeros((fields, 0), dtype=np.int64), np.zeros((fields, 0), dtype=np.int64), np.zeros(0, dtype=np.int64)
    regular = _regular_points(raw, offset, count)
    if regular is not None:
        uniform, values_at, time_at = regular
        return np.repeat(np.array(uniform, dtype=np.int64)[:, None], count, axis=1), values_at, time_at
    first = _read_point(raw, offset, 0)
    rest = _regular_points(raw, first.end, count - 1, 1) if count > 1 else None
    if rest is not None and rest[0] == first.counts:
        uniform, values_at, time_at = rest
        return (np.repeat(np.array(uniform, dtype=np.int64)[:, None], count, axis=1),
                np.concatenate([np.array(first.values_at, dtype=np.int64)[:, None], values_at], axis=1),
                np.concatenate([[first.time_at], time_at]))
    points = [first]
    for point in range(1, count):
        points.append(_read_point(raw, points[-1].end, point))
    return (np.array([p.counts for p in points], dtype=np.int64).T, np.array([p.values_at for p in points], dtype=np.int64).T,
            np.array([p.time_at for p in points], dtype=np.int64))


def read_joint_trajectory(raw: bytes) -> TrajectoryArrays:
    """Decode a trajectory_msgs/JointTrajectory CDR buffer into arrays. A goal of a few hundred
    points takes a fraction of what rclpy's conversion to message objects takes
    (``fts-control bench --only goal_parser``), and the controller reads its goals on the thread that answers
    the states."""
    reader = _Reader(raw, _TRAJECTORY)
    sec, nanosec = reader.time()
    reader.string()  # header.frame_id
    names = tuple(reader.string() for _ in range(reader.u32()))
    count = reader.u32()
    if 24 * count > len(raw):  # a point takes at least 24 bytes (four counts and a duration)
        raise CdrError(f"{_TRAJECTORY}: {count} points cannot fit in {len(raw)} bytes")
    lengths, values_at, time_at = _point_table(raw, reader.offset, count)
    words = np.frombuffer(raw, "<u4", len(raw) // 4)
    times = words.view("<i4")[time_at // 4].astype(np.int64) * NANOSECONDS + words[time_at // 4 + 1]
    doubles = np.frombuffer(raw, "<f8", (len(raw) - _BODY) // 8, _BODY)  # 8-aligned from the body's start
    sizes, values = {}, {}
    for name, field_lengths, field_at in zip(POINT_FIELDS, lengths, values_at):
        within = np.arange(field_lengths.sum()) - np.repeat(np.cumsum(field_lengths) - field_lengths, field_lengths)
        sizes[name] = field_lengths
        values[name] = doubles[np.repeat((field_at - _BODY) // 8, field_lengths) + within]
    return TrajectoryArrays(names, sec * NANOSECONDS + nanosec, times, sizes, values)


@dataclass(slots=True)  # built per message: a frozen dataclass costs ten times as much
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
    and array lengths): after the first, comparing every byte outside the stamp and the three
    arrays (names, counts, padding) with the first message's replaces the parse."""

    def __init__(self) -> None:
        self._length = -1
        self._fixed: tuple[tuple[int, bytes], ...] = ()
        self._template: JointStateArrays | None = None
        self._offsets: tuple[int, int, int] = (0, 0, 0)

    def established(self, raw: bytes) -> bool:
        """``raw`` has the layout of the stream's first message (same length, header, names and
        array counts): :meth:`read` then returns views into it with that message's names."""
        if self._template is None or len(raw) != self._length:
            return False
        (names_at, names), (velocity_at, velocity), (effort_at, effort) = self._fixed
        return raw.startswith(names, names_at) and raw.startswith(velocity, velocity_at) and raw.startswith(effort, effort_at)

    def arrays(self, raw: bytes) -> tuple[tuple[str, ...], np.ndarray] | None:
        """For a message of the established layout: that layout's joint names and one read-only
        view of the message's 3 n + 2 doubles from position[0] on: position, a slot (velocity's
        count and padding), velocity, a slot, effort. None otherwise (then use :meth:`read`)."""
        if not self.established(raw):
            return None
        return self._template.names, np.frombuffer(raw, "<f8", 3 * len(self._template.names) + 2, self._offsets[0])

    def read(self, raw: bytes) -> JointStateArrays:
        template = self._template
        if self.established(raw):
            n = len(template.names)
            p, v, e = self._offsets
            return JointStateArrays(
                joint_state_stamp_ns(raw), template.names,
                np.frombuffer(raw, "<f8", n, p), np.frombuffer(raw, "<f8", n, v), np.frombuffer(raw, "<f8", n, e),
            )
        state = read_joint_state(raw)
        n = len(state.names)
        if state.position.size == n and state.velocity.size == n and state.effort.size == n and n:
            base = np.frombuffer(raw, np.uint8).__array_interface__["data"][0]
            offsets = tuple(array.__array_interface__["data"][0] - base
                            for array in (state.position, state.velocity, state.effort))
            if offsets[1] - offsets[0] != 8 * n + 8 or offsets[2] - offsets[1] != 8 * n + 8:
                return state  # not CDR's 8-aligned layout (count + padding between arrays): no fast path
            starts = (_BODY + 8, *(offset + 8 * n for offset in offsets[:2]))
            self._fixed = tuple((start, bytes(raw[start:end])) for start, end in zip(starts, offsets))
            self._offsets = offsets  # type: ignore[assignment]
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

    def read_data(self, raw: bytes) -> tuple[MultiArray, np.ndarray] | None:
        """For a message of the established layout: that layout's first message and this
        message's data; None otherwise (then use :meth:`read`)."""
        template = self._template
        if template is not None and len(raw) == self._length and raw.startswith(self._prefix):
            return template, np.frombuffer(raw, "<f8", template.data.size, len(self._prefix))
        return None

    def read(self, raw: bytes) -> MultiArray:
        template = self._template
        if template is not None and len(raw) == self._length and raw.startswith(self._prefix):
            data = np.frombuffer(raw, "<f8", template.data.size, len(self._prefix))
            return MultiArray(template.dims, template.data_offset, data)
        array = read_float64_multi_array(raw)
        start = len(raw) - 8 * array.data.size
        self._prefix, self._length, self._template = bytes(raw[:start]), len(raw), array
        return array
