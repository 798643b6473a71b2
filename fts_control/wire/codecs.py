"""numpy arrays <-> the CDR bytes of the topic contract (:mod:`fts_control.wire.topics`), and
the step numbering of its stamps.

Every conversion is by joint name, never by position alone: a message may list the configured
joints in any order and carry extra joints; one that lacks a configured joint, has the wrong
length or holds NaN/inf raises :class:`MessageError`.

Step numbering: step k is the control period that starts at t_k = k * control_period.

* ``/joint_states`` (sensor_msgs/JointState): q_k, dq_k and, in ``effort``, the torque the
  plant applied over [t_{k-1}, t_k] (zero at k = 0). ``header.stamp`` is the plant's simulation
  time t_k in both modes, so the step index is ``round(stamp / control_period)``.
* Step-stamped std_msgs/Float64MultiArray (every other topic but the plain command):
  ``layout.data_offset = 2``, ``data[0:2] = [k, t_k]`` (Float64MultiArray has no header), then
  the payload row-major as ``layout.dim = [field, joint]``; ``dim[0].label`` lists the fields
  and ``dim[1].label`` the joints, comma-separated.
* ``/effort_controller/commands``: the saturated torque as a plain n-element
  Float64MultiArray in the configured joint order, what ros2_control's effort
  forward_command_controller accepts.

The graph's nodes publish and take these messages serialized (``raw=True``): the codecs
(:class:`JointStateCodec`, :class:`StampedArrayCodec`, :class:`CommandCodec`) turn numpy
arrays into the CDR bytes rclpy's serializer writes and any publisher's CDR back into arrays,
without the Python message objects whose conversion costs more per hop than the middleware
(docs/topics.md, "Wire format"). No ROS import: the recorder's readers use them offline.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..logic.realtime import NANOSECONDS  # one definition, in the ROS-free module
from .cdr import (
    CdrError, Float64MultiArrayReader, Float64MultiArrayTemplate, JointStateReader, JointStateTemplate, MultiArray,
    joint_state_stamp_ns,
)
from .topics import CONTROLLER_INTERNALS, CONTROLLER_STATE, DESIRED_TRAJECTORY, EFFORT_COMMAND, STATE_KEY_FIELDS, Topic

HEADER_LENGTH = 2  # data[0:2] = [key, t] of every step-stamped Float64MultiArray (see stamp_key)


class MessageError(ValueError):
    """An incoming message cannot be turned into the configured arrays; the text says why."""


# --------------------------------------------------------------------------------------------
# Time and steps
# --------------------------------------------------------------------------------------------

def step_time(step: int, period: float) -> float:
    """t_k = k * dt [s]."""
    return step * period


def step_time_ns(step: int, period: float) -> int:
    """t_k in ns, the stamp of state k (exact: t_k is k dt rounded to the ns)."""
    return int(round(step * period * NANOSECONDS))


def stamp_key(stamp_ns: int) -> int:
    """data[0] of a realtime step-stamped array: its state's stamp in whole microseconds, the key
    that joins a state's estimate, command and internals (exact in a float64)."""
    return stamp_ns // 1000


def stamp_ns_from_key(key: int) -> int:
    """The stamp [ns] a realtime key stands for (to the microsecond): the inverse of :func:`stamp_key`."""
    return key * 1000


def step_from_stamp_ns(stamp_ns: int, period: float) -> int:
    """The step k whose stamp t_k is ``stamp_ns`` (the inverse of :func:`step_time_ns`)."""
    return int(round(stamp_ns / (period * NANOSECONDS)))


# --------------------------------------------------------------------------------------------
# Joint order by name
# --------------------------------------------------------------------------------------------

class JointIndex:
    """Maps a message's joint list onto the configured joints, caching the last mapping."""

    def __init__(self, joint_names: Sequence[str]):
        if not joint_names:
            raise ValueError("joint_names is empty")
        self.joint_names = tuple(joint_names)
        self._cached_names: tuple[str, ...] | None = None
        self._cached_index: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.joint_names)

    def index(self, names: Sequence[str]) -> np.ndarray:
        """For each configured joint, its position in ``names``; MessageError if one is missing."""
        names = tuple(names)
        if names == self._cached_names:
            return self._cached_index
        positions = {name: i for i, name in enumerate(names)}
        if len(positions) != len(names):
            raise MessageError(f"joint names {list(names)} contain duplicates")
        missing = [name for name in self.joint_names if name not in positions]
        if missing:
            raise MessageError(f"message lacks configured joint(s) {missing} (it has {list(names)})")
        self._cached_names = names
        self._cached_index = np.array([positions[name] for name in self.joint_names], dtype=np.intp)
        return self._cached_index


def all_finite(values: np.ndarray, zeros: np.ndarray) -> bool:
    """No NaN or inf in ``values`` (``zeros``: as many zeros), by one dot product: x * 0 is 0
    for every finite x and NaN otherwise (a tenth of isfinite().all() on a few values)."""
    return values.dot(zeros) == 0.0


def _finite(values: np.ndarray, what: str) -> np.ndarray:
    if not np.isfinite(values).all():
        raise MessageError(f"{what} contains NaN or inf: {values.tolist()}")
    return values


# --------------------------------------------------------------------------------------------
# The codecs: numpy arrays <-> the CDR bytes the nodes publish and take (docs/topics.md)
# --------------------------------------------------------------------------------------------

@dataclass(slots=True)  # built per message: a frozen dataclass costs ten times as much
class JointSample:
    """One /joint_states sample in configured joint order. ``stamp_ns``: header.stamp;
    ``step``: the lockstep step of that stamp; ``has_effort``: the message reported effort
    (else ``effort`` holds zeros)."""

    step: int
    time: float
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    stamp_ns: int = 0
    has_effort: bool = True


class JointStateCodec:
    """/joint_states of the configured joints: ``encode`` the plant's state of step k,
    ``decode`` any publisher's JointState (joints by name) into a :class:`JointSample`."""

    def __init__(self, joint_names: Sequence[str], period: float):
        self.joints = JointIndex(joint_names)
        self.period = period
        self._template = JointStateTemplate(joint_names)
        self._reader = JointStateReader()
        # the fast path, for a stream whose layout one message has passed every check with:
        self._fast_names: tuple[str, ...] | None = None  # that message's joint names
        self._fast_values = np.zeros(0, dtype=np.intp)  # its 3 m values within the reader's arrays()
        self._fast_pick: np.ndarray | None = None  # the configured joints' 3 n among them (None: all, in order)
        self._fast_zeros = np.zeros(0)

    def encode(self, step: int, position: np.ndarray, velocity: np.ndarray, effort: np.ndarray) -> bytes:
        """The message of step k: stamp t_k, effort = the torque applied over [t_{k-1}, t_k]."""
        return self.encode_at(step_time_ns(step, self.period), position, velocity, effort)

    def encode_at(self, stamp_ns: int, position: np.ndarray, velocity: np.ndarray, effort: np.ndarray) -> bytes:
        """The message stamped ``stamp_ns`` (a driver's clock)."""
        sec, nanosec = divmod(stamp_ns, NANOSECONDS)
        return self._template.encode(sec, nanosec, position, velocity, effort)

    def decode(self, raw: bytes, require_effort: bool = True) -> JointSample:
        """q, dq (and effort; zeros when absent and not required); MessageError on any fault."""
        fast = self._reader.arrays(raw)
        if fast is not None and fast[0] is self._fast_names:  # the validated layout again (the reader compared its bytes)
            values = fast[1].take(self._fast_values)  # every value of the message, one writable copy
            if all_finite(values, self._fast_zeros):
                if self._fast_pick is not None:
                    values = values.take(self._fast_pick)
                n, stamp_ns = len(self.joints), joint_state_stamp_ns(raw)
                step = step_from_stamp_ns(stamp_ns, self.period)
                return JointSample(step, step_time(step, self.period), values[:n], values[n:2 * n], values[2 * n:], stamp_ns)
        try:
            state = self._reader.read(raw)
        except CdrError as error:
            raise MessageError(str(error)) from None
        count = len(state.names)
        index = self.joints.index(state.names)
        arrays = [state.position, state.velocity]
        if require_effort or state.effort.size:
            arrays.append(state.effort)
        for array, what in zip(arrays, ("position", "velocity", "effort")):
            if array.size != count:
                raise MessageError(f"JointState.{what} has {array.size} values, expected {count}")
            _finite(array, f"JointState.{what}")
        position, velocity = state.position[index], state.velocity[index]
        effort = state.effort[index] if len(arrays) == 3 else np.zeros(len(self.joints))
        step = step_from_stamp_ns(state.stamp_ns, self.period)
        if len(arrays) == 3 and self._reader.established(raw):  # the reader holds this layout now
            self._fast_names, self._fast_zeros = state.names, np.zeros(3 * count)
            self._fast_values = np.concatenate([np.arange(count) + j * (count + 1) for j in range(3)])
            pick = np.concatenate([index + j * count for j in range(3)])
            self._fast_pick = None if np.array_equal(pick, np.arange(3 * count)) else pick
        return JointSample(step, step_time(step, self.period), position, velocity, effort, state.stamp_ns,
                           len(arrays) == 3)


@dataclass(slots=True)  # built per message: a frozen dataclass costs ten times as much
class StampedArray:
    """A step-stamped array in configured joint order: ``values[field]`` has shape (n,)."""

    step: int
    time: float
    values: dict[str, np.ndarray]

    def __getitem__(self, field: str) -> np.ndarray:
        return self.values[field]


STEP_LABEL = "step"  # dim[0].label of a block of consecutive steps


def stamped_layout(topic: Topic, joint_names: Sequence[str], block_steps: int | None = None) -> tuple[tuple[str, int, int], ...]:
    """``layout.dim`` of ``topic``'s step-stamped array: [field, joint], labels comma-separated;
    with ``block_steps``, [step, field, joint] for that many consecutive steps."""
    fields, n = len(topic.fields), len(joint_names)
    dims = ((",".join(topic.fields), fields, fields * n), (",".join(joint_names), n, n))
    return dims if block_steps is None else ((STEP_LABEL, block_steps, block_steps * fields * n), *dims)


class _LayoutReader:
    """Reads Float64MultiArray messages and works out what a layout means (``_layout(dims,
    data_offset)``, defined by the codec) once per layout seen."""

    def __init__(self) -> None:
        self._reader = Float64MultiArrayReader()
        self._layouts: dict[tuple, tuple] = {}

    def _read_with_layout(self, raw: bytes) -> tuple[MultiArray, tuple]:
        """The message's array and its layout's meaning; MessageError on a CDR fault."""
        try:
            array = self._reader.read(raw)
        except CdrError as error:
            raise MessageError(str(error)) from None
        key = (array.dims, array.data_offset)
        layout = self._layouts.get(key)
        if layout is None:
            layout = self._layouts[key] = self._layout(*key)
        return array, layout


class StampedArrayCodec(_LayoutReader):
    """A step-stamped Float64MultiArray topic: ``encode`` the rows of step k (or, with
    ``block_steps``, ``encode_block`` the rows of that many consecutive steps); ``decode`` /
    ``decode_steps`` any publisher's message (fields and joints by label) into
    :class:`StampedArray` samples."""

    def __init__(self, topic: Topic, joint_names: Sequence[str], period: float, block_steps: int | None = None):
        if not topic.stamped:
            raise ValueError(f"{topic.name} is not a step-stamped topic")
        self.topic = topic
        self.joints = JointIndex(joint_names)
        self.period = period
        self.block_steps = block_steps
        n = len(joint_names)
        self._template = Float64MultiArrayTemplate(stamped_layout(topic, joint_names, block_steps), HEADER_LENGTH,
                                                   HEADER_LENGTH + (block_steps or 1) * len(topic.fields) * n)
        self._rows = self._template.data[HEADER_LENGTH:].reshape(-1, n)  # one step's rows (encode)
        super().__init__()
        # decode's fast path, for a one-step layout one message has passed every check with:
        self._fast_layout: MultiArray | None = None  # the reader's first message of that layout
        self._fast_fields: tuple[tuple[str, np.ndarray], ...] = ()  # each field's values in data
        self._fast_index: dict[str, np.ndarray] = {}  # the same by field
        self._fast_zeros = np.zeros(0)

    def _check_rows(self, rows: Sequence[np.ndarray]) -> None:
        if len(rows) != len(self.topic.fields):
            raise ValueError(f"{self.topic.name} has fields {self.topic.fields}, got {len(rows)} rows")
        n = len(self.joints)
        for row in rows:
            if len(row) != n:
                raise ValueError(f"{self.topic.name}: a row of {len(row)} values, expected {n}")

    def encode(self, step: int, rows: Sequence[np.ndarray], time: float | None = None) -> bytes:
        """``data = [k, t, *rows]``; ``rows`` are the topic's fields, n values each; ``t`` is t_k
        unless ``time`` [s] is given (realtime: the stamp of the state the rows belong to)."""
        if self.block_steps is not None:
            raise ValueError(f"this {self.topic.name} codec writes blocks of {self.block_steps} steps: use encode_block")
        self._check_rows(rows)
        data = self._template.data
        data[0], data[1] = step, step_time(step, self.period) if time is None else time
        self._rows[:] = rows
        return self._template.message()

    def encode_block(self, first_step: int, steps: Sequence[Sequence[np.ndarray]]) -> bytes:
        """``data = [k0, t_k0, *rows of k0, *rows of k0 + 1, ...]`` for ``block_steps`` steps."""
        if len(steps) != self.block_steps:
            raise ValueError(f"{self.topic.name}: a block of {len(steps)} steps, expected {self.block_steps}")
        for rows in steps:
            self._check_rows(rows)
        return self._template.encode((float(first_step), step_time(first_step, self.period)),
                                     *(row for rows in steps for row in rows))

    def _layout(self, dims: tuple, data_offset: int) -> tuple[np.ndarray, np.ndarray, int, int, int]:
        """Rows of the topic's fields, columns of the configured joints, row width, number of
        steps and data size of a message layout."""
        name = self.topic.name
        steps = 1
        if len(dims) == 3 and dims[0][0] == STEP_LABEL:
            steps, dims = dims[0][1], dims[1:]
        if data_offset != HEADER_LENGTH or len(dims) != 2 or steps < 1:
            raise MessageError(f"{name}: layout must have data_offset {HEADER_LENGTH} and dims [field, joint] "
                               f"(or [{STEP_LABEL}, field, joint]), got data_offset {data_offset} and "
                               f"{len(dims) + (steps != 1)} dims")
        fields = dims[0][0].split(",")
        names = dims[1][0].split(",")
        missing = [field for field in self.topic.fields if field not in fields]
        if missing:
            raise MessageError(f"{name}: fields {fields} lack {missing}")
        rows = np.array([fields.index(field) for field in self.topic.fields], dtype=np.intp)
        return rows, self.joints.index(names), len(names), steps, HEADER_LENGTH + steps * len(fields) * len(names)

    def decode_steps(self, raw: bytes) -> list[StampedArray]:
        """The samples of every step the message holds, by field and joint name; MessageError
        on any fault."""
        array, layout = self._read_with_layout(raw)
        rows, columns, width, steps, size = layout
        data = array.data
        if data.size != size:
            raise MessageError(f"{self.topic.name} data has {data.size} values, expected {size}")
        _finite(data, f"{self.topic.name} data")
        first = data[0]
        if first < 0 or first != math.floor(first):
            raise MessageError(f"{self.topic.name}: step index {first} is not a non-negative integer")
        first = int(first)
        table = data[HEADER_LENGTH:].reshape(steps, -1, width)
        fields = self.topic.fields
        return [StampedArray(first + j, step_time(first + j, self.period) if j else float(data[1]),
                             {field: table[j, row, columns] for field, row in zip(fields, rows)})
                for j in range(steps)]

    def _fast_data(self, raw: bytes) -> np.ndarray | None:
        """The data of a one-step message of the validated layout whose values are all finite and
        whose step is a non-negative integer; None otherwise (then :meth:`decode` checks it)."""
        read = self._reader.read_data(raw)
        if read is not None and read[0] is self._fast_layout and all_finite(read[1], self._fast_zeros):
            data = read[1]
            first = data[0]
            if first >= 0 and first == math.floor(first):
                return data
        return None

    def decode(self, raw: bytes) -> StampedArray:
        """The sample of a one-step message; MessageError on any fault."""
        data = self._fast_data(raw)
        if data is not None:
            return StampedArray(int(data[0]), float(data[1]), {field: data[index] for field, index in self._fast_fields})
        samples = self.decode_steps(raw)
        if len(samples) != 1:
            raise MessageError(f"{self.topic.name}: a block of {len(samples)} steps where one step was expected")
        read = self._reader.read_data(raw)
        if read is not None:  # the reader holds this layout now: take the fast path from here on
            rows, columns, width, _, _ = self._layouts[(read[0].dims, read[0].data_offset)]
            self._fast_layout = read[0]
            self._fast_fields = tuple((field, HEADER_LENGTH + row * width + columns)
                                      for field, row in zip(self.topic.fields, rows))
            self._fast_index = dict(self._fast_fields)
            self._fast_zeros = np.zeros(read[1].size)
        return samples[0]

    def decode_field(self, raw: bytes, field: str) -> tuple[int, np.ndarray]:
        """:meth:`decode`'s step and the values of one of its fields, after the same checks of
        the whole message (only that field's values are copied out)."""
        data = self._fast_data(raw)
        if data is not None:
            return int(data[0]), data[self._fast_index[field]]
        sample = self.decode(raw)
        return sample.step, sample[field]


# --------------------------------------------------------------------------------------------
# The plain effort command
# --------------------------------------------------------------------------------------------

class CommandCodec:
    """/effort_controller/commands: n torques in joint_names order, empty layout (what
    ros2_control's effort forward_command_controller accepts)."""

    def __init__(self, joint_names: Sequence[str]):
        self.size = len(joint_names)
        self._template = Float64MultiArrayTemplate((), 0, self.size)
        self._reader = Float64MultiArrayReader()

    def encode(self, command: np.ndarray) -> bytes:
        if len(command) != self.size:
            raise ValueError(f"Float64MultiArray data of {len(command)} values, expected {self.size}")
        self._template.data[:] = command
        return self._template.message()

    def decode(self, raw: bytes) -> np.ndarray:
        """The n torques; MessageError on any fault."""
        try:
            data = self._reader.read(raw).data
        except CdrError as error:
            raise MessageError(str(error)) from None
        if data.size != self.size:
            raise MessageError(f"{EFFORT_COMMAND.name} has {data.size} values, expected {self.size}")
        return _finite(data, EFFORT_COMMAND.name).copy()


# --------------------------------------------------------------------------------------------
# The controller's diagnostics in blocks (realtime)
# --------------------------------------------------------------------------------------------

STATE_LABEL = "state"  # dim[0].label of a /controller/state block


class ControllerStateCodec(_LayoutReader):
    """/controller/state: blocks of the controller's per-output rows, ``layout.dim = [state,
    field, joint]`` (labels as the step-stamped arrays', ``data_offset`` 0, no header). A row
    holds the fields of :data:`CONTROLLER_STATE`; ``key`` and ``time`` (and ``safe``) hold the
    same value in every joint's column.

    The controller adds (``add``) one row per output and publishes ``block()`` once ``add`` says
    the block is full, or a shorter block when it must not wait (the input went stale, the node
    stops). ``add`` only keeps the row's values; ``block`` writes the rows into the message
    buffer of a full block at once, so the arrays given to ``add`` must not change until then
    (the controller's are new per output). ``decode`` reads any publisher's block, fields and
    joints by label, whatever its ``block_states``.
    """

    def __init__(self, joint_names: Sequence[str], block_states: int = 1):
        if block_states < 1:
            raise ValueError(f"a /controller/state block holds at least one row, got {block_states}")
        self.joints = JointIndex(joint_names)
        self.block_states = block_states
        self._templates: dict[int, Float64MultiArrayTemplate] = {}
        self._full = self._template(block_states)
        fields, n = len(CONTROLLER_STATE.fields), len(joint_names)
        self._rows = self._full.data.reshape(block_states, fields, n)
        self._pending: list[tuple] = []  # the rows added since the last block
        self._internals = slice(CONTROLLER_STATE.fields.index(CONTROLLER_INTERNALS.fields[0]),
                                CONTROLLER_STATE.fields.index(CONTROLLER_INTERNALS.fields[-1]) + 1)
        self._desired = slice(CONTROLLER_STATE.fields.index(DESIRED_TRAJECTORY.fields[0]),
                              CONTROLLER_STATE.fields.index(DESIRED_TRAJECTORY.fields[-1]) + 1)
        super().__init__()

    @property
    def count(self) -> int:
        """Rows added since the last block."""
        return len(self._pending)

    def _template(self, rows: int) -> Float64MultiArrayTemplate:
        template = self._templates.get(rows)
        if template is None:
            names = self.joints.joint_names
            fields, n = len(CONTROLLER_STATE.fields), len(names)
            dims = ((STATE_LABEL, rows, rows * fields * n), (",".join(CONTROLLER_STATE.fields), fields, fields * n),
                    (",".join(names), n, n))
            template = self._templates[rows] = Float64MultiArrayTemplate(dims, 0, rows * fields * n)
        return template

    def add(self, key: int, time: float, command: np.ndarray, safe: bool, internals: Sequence[np.ndarray],
            desired: Sequence[np.ndarray]) -> bool:
        """One output's row: its state's ``key`` and ``time`` [s], the published ``command`` and
        whether it is the ``safe`` one, ``internals`` (tau, s, eta, dtau) and ``desired`` (q_d,
        dq_d, ddq_d); True once the block is full."""
        pending = self._pending
        if len(pending) == self.block_states:
            raise ValueError(f"a /controller/state block holds {self.block_states} rows: publish block() first")
        pending.append((key, time, safe, command, internals, desired))
        return len(pending) == self.block_states

    def block(self) -> bytes | None:
        """The message of the rows added since the previous block (None: there are none)."""
        pending, self._pending = self._pending, []
        count = len(pending)
        if not count:
            return None
        rows = self._rows[:count]
        scalars = np.array([row[:3] for row in pending], dtype=np.float64)[:, :, None]  # key, time, safe
        rows[:, 0], rows[:, 1], rows[:, 3] = scalars[:, 0], scalars[:, 1], scalars[:, 2]
        rows[:, 2] = [row[3] for row in pending]
        rows[:, self._internals] = [row[4] for row in pending]
        rows[:, self._desired] = [row[5] for row in pending]
        if count == self.block_states:
            return self._full.message()
        template = self._template(count)
        template.data[:] = self._full.data[:template.size]
        return template.message()

    def _layout(self, dims: tuple, data_offset: int) -> tuple[np.ndarray, int, int]:
        """The index of each field and configured joint within a row, the row's width and the
        number of rows of a message layout."""
        name = CONTROLLER_STATE.name
        if data_offset != 0 or len(dims) != 3 or dims[0][0] != STATE_LABEL:
            raise MessageError(f"{name}: layout must have data_offset 0 and dims [{STATE_LABEL}, field, joint], got "
                               f"data_offset {data_offset} and dims {[dim[0] for dim in dims]}")
        fields, names = dims[1][0].split(","), dims[2][0].split(",")
        missing = [field for field in CONTROLLER_STATE.fields if field not in fields]
        if missing:
            raise MessageError(f"{name}: fields {fields} lack {missing}")
        rows = np.array([fields.index(field) for field in CONTROLLER_STATE.fields], dtype=np.intp)
        index = rows[:, None] * len(names) + self.joints.index(names)[None, :]
        return index, len(fields) * len(names), dims[0][1]

    def decode(self, raw: bytes) -> tuple[np.ndarray, np.ndarray]:
        """The keys (rows,) and the rows (rows, fields, n), fields in :data:`CONTROLLER_STATE`'s
        order and joints in the configured one; MessageError on a fault of the layout, the size
        or a key. The other values are as published: an output whose internals were not finite
        (its command was then the safe one) holds them as they were, as the lockstep topics'
        messages would, which their readers refuse one by one."""
        array, layout = self._read_with_layout(raw)
        index, width, count = layout
        data = array.data
        if data.size != count * width:
            raise MessageError(f"{CONTROLLER_STATE.name} data has {data.size} values, expected {count * width}")
        rows = data.reshape(count, width)[:, index]
        keys = rows[:, 0, 0]
        if not np.isfinite(rows[:, :len(STATE_KEY_FIELDS)]).all() or np.any(keys < 0) or np.any(keys != np.floor(keys)):
            raise MessageError(f"{CONTROLLER_STATE.name}: keys {keys.tolist()} are not non-negative integers")
        return keys.astype(np.int64), rows
