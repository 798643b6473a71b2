"""The parameter schema as ROS 2 parameters: descriptors, declaration and live changes; and
every node's read-only ``mode`` parameter beside it.

A descriptor carries what ``ros2 param describe`` shows: type, description, read-only, and the
schema's range as a ``FloatingPointRange`` or ``IntegerRange``. rclpy enforces those ranges on
scalar doubles and integers (inclusively, with a relative tolerance of 1e-6 at a bound), not on
arrays. A descriptor is never stricter than the schema; :class:`LiveParameters` keeps the exact
check.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping, Sequence
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
)
from rclpy.node import Node
from rclpy.parameter import Parameter as RosParameter

from ..core.parameters import (
    PARAMETERS,
    SCHEMA,
    Parameter,
    ParameterError,
    Range,
    validate,
)
from ..wire.topics import DEFAULT_MODE, MODES

PARAMETER_TYPES = {
    "double": ParameterType.PARAMETER_DOUBLE,
    "integer": ParameterType.PARAMETER_INTEGER,
    "bool": ParameterType.PARAMETER_BOOL,
    "string": ParameterType.PARAMETER_STRING,
    "double_array": ParameterType.PARAMETER_DOUBLE_ARRAY,
    "string_array": ParameterType.PARAMETER_STRING_ARRAY,
}
INT64_MIN, INT64_MAX = -(2**63), 2**63 - 1


def _float_bound(bound: float | None, inclusive: bool, sign: float) -> float:
    """A ROS (inclusive) bound for one side of a schema range; ``sign`` -1 low, +1 high."""
    if bound is None or (math.isinf(bound) and inclusive):
        return sign * math.inf  # the schema admits ±inf, and rclpy admits a value equal to a bound
    if math.isinf(bound):
        return sign * sys.float_info.max  # (-inf, inf) is exactly [-max, max]
    return bound


def _integer_bound(bound: float | None, inclusive: bool, sign: int) -> int:
    if bound is None or math.isinf(bound):
        return INT64_MAX if sign > 0 else INT64_MIN
    if sign > 0:
        value = math.floor(bound) if inclusive else math.ceil(bound) - 1
    else:
        value = math.ceil(bound) if inclusive else math.floor(bound) + 1
    return min(max(value, INT64_MIN), INT64_MAX)


def _exclusive_bounds(check: Range) -> list[float]:
    """The finite bounds a value may not equal (an inclusive ROS range cannot say so)."""
    sides = ((check.low, check.low_inclusive), (check.high, check.high_inclusive))
    return [bound for bound, inclusive in sides if bound is not None and math.isfinite(bound) and not inclusive]


def _range_text(parameter: Parameter) -> str:
    return f"{parameter.check}{' per element' if parameter.kind.endswith('_array') else ''}"


def allowed(parameter: Parameter) -> str:
    """The schema's allowed values of ``parameter`` in words, e.g. 'in (0, 0.1]' or 'one of: 1, 2'."""
    check = parameter.check
    if isinstance(check, Range):
        return f"in {_range_text(parameter)}"
    if isinstance(check, tuple):
        return "one of: " + ", ".join(str(choice) for choice in check)
    return f"any {parameter.kind}"


def descriptor(parameter: Parameter) -> ParameterDescriptor:
    """The ROS descriptor of one schema parameter.

    A ``Range`` on a double or double array becomes a ``FloatingPointRange`` (step 0): an open
    side is ±inf, an exclusive infinite bound ±sys.float_info.max, an exclusive finite bound is
    kept and named in ``additional_constraints``. A ``Range`` on an integer becomes the exact
    ``IntegerRange``; integer choices that are consecutive become one too. Choices, per-element
    ranges and per-joint lengths are stated in ``additional_constraints``.
    """
    result = ParameterDescriptor(
        name=parameter.name,
        type=PARAMETER_TYPES[parameter.kind],
        description=parameter.description,
        read_only=parameter.read_only,
        dynamic_typing=parameter.per_joint,  # one number may stand for every joint
    )
    check = parameter.check
    notes: list[str] = []
    if isinstance(check, Range) and parameter.kind in ("double", "double_array"):
        result.floating_point_range = [FloatingPointRange(
            from_value=_float_bound(check.low, check.low_inclusive, -1.0),
            to_value=_float_bound(check.high, check.high_inclusive, 1.0),
            step=0.0,
        )]
        exclusive = _exclusive_bounds(check)
        if exclusive or parameter.kind == "double_array":
            notes.append(f"range {_range_text(parameter)}")
        if exclusive:
            notes[-1] += ", exclusive at " + " and ".join(f"{bound:g}" for bound in exclusive)
    elif isinstance(check, Range) and parameter.kind == "integer":
        result.integer_range = [IntegerRange(
            from_value=_integer_bound(check.low, check.low_inclusive, -1),
            to_value=_integer_bound(check.high, check.high_inclusive, 1),
            step=1,
        )]
    elif isinstance(check, tuple):
        notes.append(allowed(parameter))
        if parameter.kind == "integer" and set(check) == set(range(min(check), max(check) + 1)):
            result.integer_range = [IntegerRange(from_value=min(check), to_value=max(check), step=1)]
    if parameter.per_joint:
        notes.append("one value for every joint, or one per joint in joint_names")
    result.additional_constraints = "; ".join(notes)
    return result


def _plain(value: Any) -> Any:
    """A ROS parameter value as the schema takes it: arrays (array.array, numpy) as lists."""
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, tuple):
        return list(value)
    return value


_ARRAY_TYPES = {"double_array": RosParameter.Type.DOUBLE_ARRAY, "string_array": RosParameter.Type.STRING_ARRAY}


def declare_schema_parameters(node: Node) -> dict[str, Any]:
    """Declare every schema parameter with its descriptor and default; their values, arrays as lists.

    Overrides (``--ros-args -p``, params files) take precedence over the defaults. Raises
    ParameterError naming the parameter if an override has the wrong type or lies outside the
    range the descriptor states. The values are not validated as a whole: see ``validate``.
    """
    values: dict[str, Any] = {}
    for parameter in SCHEMA:
        # an empty default declares the type only (rclpy would type [] as a byte array)
        default = parameter.default if parameter.default != [] else _ARRAY_TYPES[parameter.kind]
        try:
            declared = node.declare_parameter(parameter.name, default, descriptor(parameter))
        except InvalidParameterTypeException as error:
            raise ParameterError(
                f"parameter '{parameter.name}' is not of type {parameter.kind} ({error.args[0] if error.args else error}); "
                f"write doubles with a decimal point, e.g. 200.0"
            ) from error
        except InvalidParameterValueException as error:
            raise ParameterError(
                f"parameter '{parameter.name}' must be {allowed(parameter)} ({error.args[0] if error.args else error})"
            ) from error
        values[parameter.name] = [] if declared.value is None else _plain(declared.value)
    return values


MODE = "mode"  # every node's parameter beside the schema: realtime or lockstep, fixed at start


def mode_descriptor() -> ParameterDescriptor:
    """``mode``'s descriptor: a read-only string, one of MODES."""
    return ParameterDescriptor(
        name=MODE,
        type=ParameterType.PARAMETER_STRING,
        description="realtime (the default, for hardware): time is each state's header.stamp on the node's clock; "
                    "lockstep: the deterministic simulation, every sample numbered by its step. Fixed at start "
                    "(-p mode:=lockstep, a params file, or the --mode shorthand).",
        read_only=True,
        additional_constraints="one of: " + ", ".join(MODES),
    )


def declare_mode(node: Node, flag: str | None) -> str:
    """Declare ``node``'s read-only ``mode`` parameter; its value.

    ``flag`` (the ``--mode`` shorthand, None if not given) is the default that an override
    (``-p mode:=...``, a params file) may only repeat. Raises ParameterError, one line naming
    the parameter, for a value that is not a string of MODES or that differs from ``flag``.
    rclpy refuses any later change (``ros2 param set``): a node cannot switch modes live.
    """
    choices = ", ".join(MODES)
    try:
        value = node.declare_parameter(MODE, flag or DEFAULT_MODE, mode_descriptor()).value
    except InvalidParameterTypeException as error:
        raise ParameterError(f"parameter '{MODE}' must be a string, one of: {choices} ({error.args[0] if error.args else error})") from error
    if value not in MODES:
        raise ParameterError(f"parameter '{MODE}' = {value!r} is not one of: {choices}")
    if flag is not None and value != flag:
        raise ParameterError(f"--mode {flag} and parameter '{MODE}' = {value!r} differ: give the mode once")
    return value


class LiveParameters:
    """The schema's current values, and the checks for changes made while the node runs.

    ``check`` (an on-set-parameters callback) accepts a change of parameters outside the schema
    (use_sim_time and rclpy's own) untouched and a change of schema parameters only if the schema
    accepts all values after it; ``apply`` (a post-set callback) then takes the new values.
    rclpy refuses read-only parameters and values outside a descriptor's range before ``check``.
    """

    def __init__(self, values: Mapping[str, Any]):
        self.values: dict[str, Any] = validate(values)

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    def attach(self, node: Node) -> LiveParameters:
        """Register ``check`` and ``apply`` on ``node`` (after its schema parameters are declared)."""
        node.add_on_set_parameters_callback(self.check)
        node.add_post_set_parameters_callback(self.apply)
        return self

    def check(self, parameters: Sequence[RosParameter]) -> SetParametersResult:
        """Whether a change is acceptable; the reason is the schema's one line if it is not."""
        try:
            self._changed(parameters)
        except ParameterError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def apply(self, parameters: Sequence[RosParameter]) -> None:
        """Take the values of a change that ``check`` accepted."""
        self.values = self._changed(parameters)

    def _changed(self, parameters: Sequence[RosParameter]) -> dict[str, Any]:
        changes = {p.name: _plain(p.value) for p in parameters if p.name in PARAMETERS}
        return validate({**self.values, **changes}) if changes else self.values
