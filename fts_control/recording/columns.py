"""One topic's messages of a recording as numpy columns, decoded by :mod:`fts_control.wire.codecs`.

The codecs of :mod:`fts_control.wire.codecs` are the one decoder of the topic contract; these
collectors only batch their work, so that reading a long recording does not pay the codec's
per-message cost (docs/recording.md, "analyze"):

* A message layout (everything but the payload values) is recognised by its bytes, with the CDR
  readers of :mod:`fts_control.wire.cdr`.
* For each new layout the codec decodes a *probe*: a message of that layout whose payload values
  are their own indices. What the codec returns is the gather index of the layout (which value
  lands in which field, joint and step); a layout the codec rejects is rejected with its reason.
* Every message of an accepted layout is gathered by that index, all at once. A message whose
  values the codec's checks would refuse (NaN or inf, a step key that is not a non-negative
  integer) is handed to the codec itself, and counted as rejected with the codec's reason.

/controller/state blocks (:class:`ControllerStateColumns`) are few (one per block of the
controller's outputs) and decoded one by one.

Collect with ``add``, then call ``columns`` once; ``rejected`` and ``first_error`` say what the
codec refused.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..wire.cdr import CdrError, Float64MultiArrayReader, Float64MultiArrayTemplate, JointStateReader, JointStateTemplate
from ..wire.codecs import ControllerStateCodec, JointStateCodec, MessageError, StampedArrayCodec, all_finite
from ..wire.topics import CONTROLLER_STATE


class _Rejections:
    """Counts the messages the codec refused and keeps the first reason."""

    def __init__(self) -> None:
        self.rejected = 0
        self.first_error: str | None = None

    def _reject(self, error: Exception | str) -> None:
        self.rejected += 1
        if self.first_error is None:
            self.first_error = str(error)


class _LayoutColumns(_Rejections):
    """Messages collected per layout (each with its ``gather`` index, ``raws`` and stream
    ``order``), turned into columns once: the one ``columns`` of both collectors below."""

    def __init__(self, value_shape: tuple[int, ...]) -> None:
        super().__init__()
        self._layouts: dict = {}
        self._value_shape = value_shape  # of one row of values
        self._count = 0
        self._columns: tuple[np.ndarray, np.ndarray] | None = None

    def columns(self) -> tuple[np.ndarray, np.ndarray]:
        """Keys (count,) and values (count, *value shape) of every accepted message (every step
        of it), in stream order; what a key and a row are, the collector's class says."""
        if self._columns is None:
            parts = [self._gather(layout) for layout in self._layouts.values()
                     if layout.gather is not None and layout.raws]
            parts += self._decoded_alone()
            if not parts:
                self._columns = np.zeros(0, dtype=np.int64), np.zeros((0, *self._value_shape))
            else:
                keys, values, order = zip(*parts)
                rows = np.argsort(np.concatenate(order), kind="stable")
                self._columns = np.concatenate(keys)[rows], np.concatenate(values)[rows]
        return self._columns

    def _accepted(self, valid: np.ndarray, raws: list[bytes]) -> np.ndarray:
        """``valid`` (the bulk check of each message's values), plus the messages the bulk
        check refused but the codec accepts; the codec's refusals are counted."""
        for i in np.flatnonzero(~valid):
            try:
                self._decode(raws[i])
            except MessageError as error:
                self._reject(error)
            else:
                valid[i] = True
        return valid

    def _gather(self, layout) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Keys, values and stream order of the accepted messages of one layout."""
        raise NotImplementedError

    def _decode(self, raw: bytes) -> None:
        """Decode one message with the codec (MessageError if it refuses it)."""
        raise NotImplementedError

    def _decoded_alone(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Keys, values and order of messages decoded one by one, outside any layout."""
        return []


@dataclass
class _StampedLayout:
    """One message layout of a step-stamped topic and the messages collected in it."""

    gather: np.ndarray | None  # (steps, fields, n): index into data of each value; None if rejected
    offsets: np.ndarray | None  # (steps,): each step's key minus data[0]
    error: str = ""  # why the codec rejects the layout
    data: list[np.ndarray] = field(default_factory=list)
    raws: list[bytes] = field(default_factory=list)
    order: list[int] = field(default_factory=list)  # each message's position in the stream


class StampedColumns(_LayoutColumns):
    """The messages of one step-stamped Float64MultiArray topic, decoded by ``codec``.

    ``columns()``: step keys (count,) and values (count, fields, n), fields in the topic's order
    and joints in the configured order: every step of every accepted message, in stream order.
    """

    def __init__(self, codec: StampedArrayCodec):
        super().__init__((len(codec.topic.fields), len(codec.joints)))
        self.codec = codec
        self._reader = Float64MultiArrayReader()
        self._template = None  # the reader's layout of the previous message, and its entry
        self._layout: _StampedLayout | None = None
        self._zeros = np.zeros(0)

    def _read(self, raw: bytes) -> tuple[_StampedLayout, np.ndarray]:
        """The layout of ``raw`` and its data; MessageError if it is not CDR or the codec
        rejects its layout."""
        read = self._reader.read_data(raw)
        if read is None:
            try:
                self._reader.read(raw)  # parse: this layout becomes the reader's
            except CdrError as error:
                raise MessageError(str(error)) from None
            read = self._reader.read_data(raw)
        template, data = read
        if template is not self._template:
            key = (template.dims, template.data_offset, data.size)
            if key not in self._layouts:
                self._layouts[key] = self._probe(template.dims, template.data_offset, data.size)
            self._template, self._layout, self._zeros = template, self._layouts[key], np.zeros(data.size)
        if self._layout.gather is None:
            raise MessageError(self._layout.error)
        return self._layout, data

    def _probe(self, dims: tuple, data_offset: int, size: int) -> _StampedLayout:
        """The codec's reading of a layout, from a message of it whose data are 0, 1, 2, ..."""
        probe = Float64MultiArrayTemplate(dims, data_offset, size).encode(np.arange(size, dtype=float))
        try:
            samples = self.codec.decode_steps(probe)
        except MessageError as error:
            return _StampedLayout(None, None, str(error))
        gather = np.array([[sample[name] for name in self.codec.topic.fields] for sample in samples])
        return _StampedLayout(gather.astype(np.intp), np.array([sample.step for sample in samples], dtype=np.int64))

    def steps(self, raw: bytes) -> tuple[int, int]:
        """The first and last step key of one message; MessageError if the codec rejects it."""
        layout, data = self._read(raw)
        first = data[0]
        if not (all_finite(data, self._zeros) and first >= 0 and first == int(first)):
            self.codec.decode_steps(raw)  # raises the codec's reason
        return int(first) + int(layout.offsets[0]), int(first) + int(layout.offsets[-1])

    def add(self, raw: bytes) -> None:
        """Collect one message (a message the codec rejects is counted, not collected)."""
        order, self._count = self._count, self._count + 1
        try:
            layout, data = self._read(raw)
        except MessageError as error:
            self._reject(error)
            return
        layout.data.append(data)
        layout.raws.append(raw)
        layout.order.append(order)

    def _decode(self, raw: bytes) -> None:
        self.codec.decode_steps(raw)

    def _gather(self, layout: _StampedLayout) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        data = np.stack(layout.data)
        first = data[:, 0]
        valid = np.isfinite(data).all(axis=1) & (first >= 0) & (first == np.floor(first))
        accepted = self._accepted(valid, layout.raws)
        data = data[accepted]
        keys = (data[:, :1].astype(np.int64) + layout.offsets).ravel()
        values = data[:, layout.gather].reshape(-1, *layout.gather.shape[1:])
        return keys, values, np.repeat(np.asarray(layout.order)[accepted], layout.offsets.size)


@dataclass
class _StateLayout:
    """The joint list of a JointState stream and the messages collected with it."""

    gather: np.ndarray | None  # (3, n): index into the message's [position, velocity, effort]; None if rejected
    error: str = ""
    arrays: tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]] = field(default_factory=lambda: ([], [], []))
    stamps: list[int] = field(default_factory=list)
    raws: list[bytes] = field(default_factory=list)
    order: list[int] = field(default_factory=list)


class JointStateColumns(_LayoutColumns):
    """The messages of /joint_states, decoded by ``codec`` (effort: zeros where a message has none,
    which ``require_effort`` refuses).

    ``columns()``: stamps (count,) in ns and values (count, 3, n): position, velocity and effort
    in the configured joint order, every accepted message in stream order.
    """

    def __init__(self, codec: JointStateCodec, require_effort: bool = True):
        super().__init__((3, len(codec.joints)))
        self.codec = codec
        self.require_effort = require_effort
        self._reader = JointStateReader()
        self._names: tuple[str, ...] | None = None  # the joint list of the previous message, and its entry
        self._layout: _StateLayout | None = None
        self._singles: list[tuple[int, int, np.ndarray]] = []  # (order, stamp, (3, n)) decoded one by one

    def _probe(self, names: tuple[str, ...]) -> _StateLayout:
        """The codec's reading of a joint list, from a message whose values are 0, 1, 2, ..."""
        count = len(names)
        index = np.arange(count, dtype=float)
        probe = JointStateTemplate(names).encode(0, 0, index, index + count, index + 2 * count)
        try:
            sample = self.codec.decode(probe)
        except MessageError as error:
            return _StateLayout(None, str(error))
        return _StateLayout(np.stack((sample.position, sample.velocity, sample.effort)).astype(np.intp))

    def add(self, raw: bytes) -> None:
        """Collect one message (a message the codec rejects is counted, not collected)."""
        order, self._count = self._count, self._count + 1
        try:
            state = self._reader.read(raw)
        except CdrError as error:
            self._reject(error)
            return
        names = state.names
        if names is not self._names:
            count = len(names)
            if not (state.position.size == state.velocity.size == state.effort.size == count):
                self._decode_single(order, raw)  # not three arrays of n: the codec decides, alone
                return
            if names not in self._layouts:
                self._layouts[names] = self._probe(names)
            self._names, self._layout = names, self._layouts[names]
        layout = self._layout
        if layout.gather is None:
            self._reject(layout.error)
            return
        positions, velocities, efforts = layout.arrays  # lists of arrays, no tuple per message: less for the GC
        positions.append(state.position)
        velocities.append(state.velocity)
        efforts.append(state.effort)
        layout.stamps.append(state.stamp_ns)
        layout.raws.append(raw)
        layout.order.append(order)

    def _decode_single(self, order: int, raw: bytes) -> None:
        try:
            sample = self.codec.decode(raw, require_effort=self.require_effort)
        except MessageError as error:
            self._reject(error)
            return
        self._singles.append((order, sample.stamp_ns, np.stack((sample.position, sample.velocity, sample.effort))))

    def _decode(self, raw: bytes) -> None:
        self.codec.decode(raw, require_effort=self.require_effort)

    def _gather(self, layout: _StateLayout) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        table = np.stack([np.stack(arrays) for arrays in layout.arrays], axis=1)  # (messages, 3, joints)
        accepted = self._accepted(np.isfinite(table).all(axis=(1, 2)), layout.raws)
        table = table[accepted]
        return (np.asarray(layout.stamps, dtype=np.int64)[accepted],
                table.reshape(table.shape[0], -1)[:, layout.gather], np.asarray(layout.order)[accepted])

    def _decoded_alone(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        if not self._singles:
            return []
        return [(np.array([stamp for _, stamp, _ in self._singles], dtype=np.int64),
                 np.array([value for _, _, value in self._singles]),
                 np.array([order for order, _, _ in self._singles]))]


class ControllerStateColumns(_Rejections):
    """The rows of the /controller/state blocks of a recording, decoded by ``codec``."""

    def __init__(self, codec: ControllerStateCodec):
        super().__init__()
        self.codec = codec
        self._keys: list[np.ndarray] = []
        self._rows: list[np.ndarray] = []

    def add(self, raw: bytes) -> None:
        """Collect one block (a block the codec rejects is counted, not collected)."""
        try:
            keys, rows = self.codec.decode(raw)
        except MessageError as error:
            self._reject(error)
            return
        self._keys.append(keys)
        self._rows.append(rows)

    def columns(self) -> tuple[np.ndarray, np.ndarray]:
        """Keys (count,) and rows (count, fields, n) of every block in stream order, fields in
        CONTROLLER_STATE's order, joints in the configured one."""
        if not self._keys:
            return np.zeros(0, dtype=np.int64), np.zeros((0, len(CONTROLLER_STATE.fields), len(self.codec.joints)))
        return np.concatenate(self._keys), np.concatenate(self._rows)
