"""The schema as ROS 2 parameters: what `ros2 param describe` shows and what `ros2 param set` does."""

from __future__ import annotations

import math
import sys
from array import array

import pytest
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterType,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter as RosParameter

from fts_control.core.parameters import (
    SCHEMA,
    Parameter,
    ParameterError,
    Range,
    build,
    defaults,
)
from fts_control.nodes.ros_parameters import (
    LiveParameters,
    declare_schema_parameters,
    descriptor,
)

pytestmark = pytest.mark.ros  # every test here needs ROS 2

MAX = sys.float_info.max


@pytest.fixture
def make_node(ros_context):
    nodes: list[Node] = []

    def make(overrides: list[RosParameter] | None = None) -> Node:
        node = Node("ros_parameters_test", context=ros_context, parameter_overrides=overrides,
                    start_parameter_services=False)
        nodes.append(node)
        return node

    yield make
    for node in nodes:
        node.destroy_node()


@pytest.fixture
def node_and_live(make_node):
    node = make_node()
    live = LiveParameters(declare_schema_parameters(node)).attach(node)
    return node, live


def describe(node: Node, name: str):
    return node.describe_parameters([name])[0]


def set_one(node: Node, name: str, value) -> SetParametersResult:
    return node.set_parameters([RosParameter(name, value=value)])[0]


# ---- ros2 param describe ---------------------------------------------------------------------

def test_input_timeout_is_described_as_zero_to_inf_with_zero_exclusive(node_and_live):
    described = describe(node_and_live[0], "safety.input_timeout")
    assert described.type == ParameterType.PARAMETER_DOUBLE
    assert described.read_only is False
    assert list(described.floating_point_range) == [FloatingPointRange(from_value=0.0, to_value=math.inf, step=0.0)]
    assert described.additional_constraints == "range (0, inf), exclusive at 0"


def test_control_period_is_described_as_zero_to_a_tenth_read_only(node_and_live):
    described = describe(node_and_live[0], "control_period")
    assert described.read_only is True
    assert list(described.floating_point_range) == [FloatingPointRange(from_value=0.0, to_value=0.1, step=0.0)]
    assert described.additional_constraints == "range (0, 0.1], exclusive at 0"


def test_scenario_is_described_as_one_of_1_2_3_and_the_integer_range_1_to_3(node_and_live):
    described = describe(node_and_live[0], "scenario")
    assert described.type == ParameterType.PARAMETER_INTEGER
    assert described.additional_constraints == "one of: 1, 2, 3"
    assert list(described.integer_range) == [IntegerRange(from_value=1, to_value=3, step=1)]


def test_string_choices_and_integer_ranges_are_described(node_and_live):
    node = node_and_live[0]
    assert describe(node, "compensator.law").additional_constraints == "one of: driven, printed"
    substeps = describe(node, "integration_substeps")
    assert list(substeps.integer_range) == [IntegerRange(from_value=1, to_value=1000, step=1)]
    assert substeps.additional_constraints == ""


def test_a_finite_per_joint_array_is_described_as_plus_minus_float_max_per_element(node_and_live):
    described = describe(node_and_live[0], "initial_position")
    assert described.type == ParameterType.PARAMETER_DOUBLE_ARRAY
    assert list(described.floating_point_range) == [FloatingPointRange(from_value=-MAX, to_value=MAX, step=0.0)]
    assert described.additional_constraints == ("range (-inf, inf) per element; one value for every joint, "
                                                "or one per joint in joint_names")


def test_an_integer_range_with_exclusive_bounds_becomes_the_exact_inclusive_one():
    parameter = Parameter("probe", "integer", 5, "probe", Range(0.5, 10.0))
    assert list(descriptor(parameter).integer_range) == [IntegerRange(from_value=1, to_value=9, step=1)]
    parameter = Parameter("probe", "integer", 5, "probe", Range(0.0, 10.0, False, True))
    assert list(descriptor(parameter).integer_range) == [IntegerRange(from_value=1, to_value=10, step=1)]


def test_rclpy_accepts_every_scalar_value_the_schema_accepts(make_node):
    """rclpy enforces a descriptor's range on scalars, so it must never be stricter than the schema."""
    node = make_node()
    probed: set[tuple[str, float]] = set()
    for parameter in SCHEMA:
        if not isinstance(parameter.check, Range) or parameter.kind not in ("double", "integer"):
            continue
        check = parameter.check
        bounds = [b for b in (check.low, check.high) if b is not None and math.isfinite(b)]
        candidates = [parameter.default, 0.0, -math.inf, math.inf, MAX, -MAX]
        candidates += [math.nextafter(b, d) for b in bounds for d in (-math.inf, math.inf)] + bounds
        if parameter.kind == "integer":
            candidates = sorted({int(c) + k for c in candidates if math.isfinite(c) for k in (-1, 0, 1)})
        for value in dict.fromkeys(candidates):
            if check.contains(value):
                node.declare_parameter(f"probe_{len(probed)}", value, descriptor(parameter))
                probed.add((parameter.name, value))
    assert {("surface.velocity_limit", math.inf), ("control_period", 0.1), ("safety.input_timeout", 5e-324),
            ("surface.delta", math.nextafter(math.exp(-1.0), 0.0)), ("integration_substeps", 1000)} <= probed


# ---- declaration -------------------------------------------------------------------------------

def test_tau_max_inf_inf_from_overrides_is_declared_and_builds(make_node):
    node = make_node([RosParameter("tau_max", value=[math.inf, math.inf])])
    values = declare_schema_parameters(node)
    assert values["tau_max"] == [math.inf, math.inf]
    assert build(values).torque_limit.tolist() == [math.inf, math.inf]


def test_the_default_inf_velocity_limit_is_declared(make_node):
    values = declare_schema_parameters(make_node())
    assert values["surface.velocity_limit"] == math.inf
    assert values == defaults()


def test_an_override_outside_the_range_raises_parameter_error_naming_it(make_node):
    node = make_node([RosParameter("control_period", value=0.5)])
    with pytest.raises(ParameterError, match=r"^parameter 'control_period' must be in \(0, 0\.1\] \(") as raised:
        declare_schema_parameters(node)
    assert "value: 0.5" in str(raised.value)


def test_an_override_of_the_wrong_type_raises_parameter_error_naming_it(make_node):
    node = make_node([RosParameter("control_period", value=1)])
    with pytest.raises(ParameterError, match=r"^parameter 'control_period' is not of type double \("):
        declare_schema_parameters(node)


# ---- ros2 param set ----------------------------------------------------------------------------

def test_use_sim_time_true_is_accepted_and_switches_the_clock_to_ros_time(node_and_live):
    node, live = node_and_live
    assert node.get_clock().ros_time_is_active is False
    assert set_one(node, "use_sim_time", True) == SetParametersResult(successful=True, reason="")
    assert node.get_clock().ros_time_is_active is True
    assert live.values == defaults()


@pytest.mark.parametrize("value, reason", [
    (-1.0, "Parameter safety.input_timeout out of range Min: 0.0, Max: inf, value: -1.0"),  # rclpy, by the range
    (0.0, "parameter 'safety.input_timeout' = 0.0 is outside the allowed range (0, inf)"),  # the schema: exclusive
])
def test_an_input_timeout_outside_its_range_is_refused_with_the_reason_and_changes_nothing(node_and_live, value, reason):
    node, live = node_and_live
    assert set_one(node, "safety.input_timeout", value) == SetParametersResult(successful=False, reason=reason)
    assert node.get_parameter("safety.input_timeout").value == 0.05
    assert live["safety.input_timeout"] == 0.05


def test_input_timeout_a_tenth_is_accepted_and_reaches_the_live_values(node_and_live):
    node, live = node_and_live
    assert set_one(node, "safety.input_timeout", 0.1) == SetParametersResult(successful=True, reason="")
    assert node.get_parameter("safety.input_timeout").value == 0.1
    assert live["safety.input_timeout"] == 0.1


def test_input_timeout_inf_is_accepted(node_and_live):
    node, live = node_and_live
    assert set_one(node, "safety.input_timeout", math.inf) == SetParametersResult(successful=True, reason="")
    assert live["safety.input_timeout"] == math.inf


def test_a_read_only_parameter_is_refused(node_and_live):
    node, live = node_and_live
    result = set_one(node, "control_period", 0.002)
    assert result == SetParametersResult(successful=False, reason="Trying to set a read-only parameter: control_period.")
    assert live["control_period"] == 0.001


def test_a_string_outside_its_choices_is_refused_with_the_schemas_reason(node_and_live):
    node, live = node_and_live
    result = set_one(node, "safety.stale_action", "brake")
    assert result == SetParametersResult(
        successful=False, reason="parameter 'safety.stale_action' = 'brake' is not one of ['gravity', 'zero']")
    assert live["safety.stale_action"] == "gravity"


def test_an_atomic_change_is_refused_as_a_whole(node_and_live):
    node, live = node_and_live
    result = node.set_parameters_atomically([RosParameter("safety.stale_action", value="zero"),
                                             RosParameter("safety.input_timeout", value=0.0)])
    assert result.successful is False
    assert node.get_parameter("safety.stale_action").value == "gravity"
    assert live["safety.stale_action"] == "gravity"


# ---- the decision, without a node ----------------------------------------------------------------

def test_check_accepts_parameters_outside_the_schema_untouched():
    live = LiveParameters(defaults())
    result = live.check([RosParameter("use_sim_time", value=True),
                         RosParameter("start_type_description_service", value=False)])
    assert result == SetParametersResult(successful=True, reason="")
    assert live.values == defaults()


def test_check_refuses_a_change_with_one_bad_schema_value_whatever_else_it_holds():
    live = LiveParameters(defaults())
    result = live.check([RosParameter("use_sim_time", value=True), RosParameter("safety.input_timeout", value=0.0)])
    assert result == SetParametersResult(
        successful=False, reason="parameter 'safety.input_timeout' = 0.0 is outside the allowed range (0, inf)")


def test_check_does_not_change_the_values_and_apply_does():
    live = LiveParameters(defaults())
    change = [RosParameter("safety.estimate_max_age", value=0.03)]
    assert live.check(change) == SetParametersResult(successful=True, reason="")
    assert live["safety.estimate_max_age"] == 0.05
    live.apply(change)
    assert live["safety.estimate_max_age"] == 0.03


def test_check_takes_arrays_as_ros_delivers_them():
    live = LiveParameters(defaults())
    assert live.check([RosParameter("tau_max", value=array("d", [1.0, 2.0]))]).successful is True
    assert live.check([RosParameter("tau_max", value=array("d", [1.0]))]).successful is True  # one for every joint
    result = live.check([RosParameter("tau_max", value=array("d", [1.0, 2.0, 3.0]))])
    assert result == SetParametersResult(
        successful=False,
        reason="parameter 'tau_max' has 3 values, expected 2 (one per joint in 'joint_names') or 1 (for every joint)")
