"""The one parameter schema of fts_control, shared by the ROS nodes and the command-line tools.

Every parameter is declared once here with its type, default, unit, description and allowed
range. Defaults are the paper's Section 5 values for scenario 1 (see docs/paper-gaps.md for each
value the paper does not give). Parameter files are ROS 2 params YAML
(``node_name: {ros__parameters: {...}}``, ``/**`` for all nodes); nested keys are joined with '.'.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .compensator import DRIVEN_LAW, PRINTED_LAW, CompensatorGains
from .controllers import ControllerGains, ReachingGains
from .models import CORIOLIS_CHRISTOFFEL, CORIOLIS_PRINTED, MODEL_NAMES, ArmModel
from .observers import ObserverGains
from .references import SCENARIOS
from .surfaces import FIXED_TIME_SURFACE, NFTSM_SURFACE, SurfaceGains


class ParameterError(ValueError):
    """A parameter has the wrong type, length or value; the message names it and the range."""


@dataclass(frozen=True)
class Range:
    """An interval check; ``None`` bounds are open to infinity."""

    low: float | None = None
    high: float | None = None
    low_inclusive: bool = False
    high_inclusive: bool = False

    def contains(self, value: float) -> bool:
        if math.isnan(value):
            return False
        if self.low is not None and (value < self.low or (value == self.low and not self.low_inclusive)):
            return False
        if self.high is not None and (value > self.high or (value == self.high and not self.high_inclusive)):
            return False
        return True

    def __str__(self) -> str:
        low = "-inf" if self.low is None else f"{self.low:g}"
        high = "inf" if self.high is None else f"{self.high:g}"
        return f"{'[' if self.low_inclusive else '('}{low}, {high}{']' if self.high_inclusive else ')'}"


POSITIVE = Range(0.0)
NON_NEGATIVE = Range(0.0, low_inclusive=True)
ABOVE_ONE = Range(1.0)
UNIT_INTERVAL = Range(0.0, 1.0)
FINITE = Range(-math.inf, math.inf)


@dataclass(frozen=True)
class Parameter:
    """One declared parameter. ``kind``: 'double', 'integer', 'bool', 'string', 'double_array',
    'string_array'. ``per_joint``: an array with one entry per configured joint."""

    name: str
    kind: str
    default: Any
    description: str
    check: Range | tuple | None = None
    per_joint: bool = False
    read_only: bool = True


SCHEMA: tuple[Parameter, ...] = (
    # The arm, the run and the actuator.
    Parameter("joint_names", "string_array", ["joint1", "joint2"], "Joint names, in the order of every array parameter and of the effort command."),
    Parameter("model", "string", "two_link", "Manipulator model.", tuple(MODEL_NAMES)),
    Parameter("arm.masses", "double_array", [0.5, 1.5], "Link masses m_i [kg] (eq 53).", POSITIVE, per_joint=True),
    Parameter("arm.lengths", "double_array", [1.0, 0.8], "Link lengths r_i [m] (eq 53).", POSITIVE, per_joint=True),
    Parameter("arm.inertias", "double_array", [5.0, 5.0], "Rotor inertias J_i [kg m^2] (eq 53).", POSITIVE, per_joint=True),
    Parameter("arm.gravity", "double", 9.8, "Gravitational acceleration g [m/s^2].", NON_NEGATIVE),
    Parameter("arm.coriolis", "string", "christoffel", "C(q, dq): 'christoffel' (satisfies Property 2.3.2) or 'printed' (eq 53 as printed).", ("christoffel", "printed")),
    Parameter("uncertainty.inertia", "double", 0.1, "dM / M of eq 17: M0 = (1 - this) M.", Range(0.0, 1.0, True, False)),
    Parameter("uncertainty.coriolis", "double", 0.1, "dC / C of eq 17.", Range(0.0, 1.0, True, False)),
    Parameter("uncertainty.gravity", "double", 0.1, "dG / G of eq 17.", Range(0.0, 1.0, True, False)),
    Parameter("nominal.inertia_identity", "double", 0.0, "If > 0, M0 = this * I (the paper prints 'M0 = 0.65I'); 0 uses M0 = (1 - dM/M) M.", NON_NEGATIVE),
    Parameter("tau_max", "double_array", [200.0, 200.0], "Actuator torque limit per joint [N m] (eq 11); .inf for none.", POSITIVE, per_joint=True),
    Parameter("scenario", "integer", 1, "Section 5 scenario: 1 (sinusoids) or 2 (eq 62).", SCENARIOS),
    Parameter("initial_position", "double_array", [1.0, 2.0], "q(0) [rad].", FINITE, per_joint=True),
    Parameter("initial_velocity", "double_array", [0.0, 0.0], "dq(0) [rad/s].", FINITE, per_joint=True),
    Parameter("control_period", "double", 0.001, "Control period dt [s] (1 kHz).", Range(0.0, 0.1, False, True)),
    Parameter("integration_substeps", "integer", 4, "RK4 substeps of the plant per control period.", Range(1.0, 1000.0, True, True)),
    Parameter("duration", "double", 10.0, "Length of a run [s].", POSITIVE),
    Parameter("trajectory.block_steps", "integer", 10, "Steps per /desired_trajectory message; the plant publishes /clock every this many steps and trajectory_node answers one block ahead (docs/topics.md).", Range(1.0, 1000.0, True, True)),
    # Controller (eq 31-33, 41) and the comparison variants (eq 54-56).
    Parameter("controller.variant", "integer", 1, "1: AFSMDO-NFSMC-FTSC (eq 41); 2: eq 54; 3: eq 55; 4: eq 56.", (1, 2, 3, 4)),
    Parameter("surface.delta", "double", 0.3, "delta of eq 12, in (0, 1/e).", Range(0.0, math.exp(-1.0))),
    Parameter("surface.mu3", "double", 1.9, "mu3 of eq 31, > 1.", ABOVE_ONE),
    Parameter("surface.c1", "double_array", [5.0, 5.0], "C1 = diag(c1) of eq 31.", POSITIVE, per_joint=True),
    Parameter("surface.c2", "double_array", [5.0, 5.0], "C2 = diag(c2) of eq 31.", POSITIVE, per_joint=True),
    Parameter("reaching.k1", "double_array", [5.0, 5.0], "K1 = diag(k1) of eq 33.", POSITIVE, per_joint=True),
    Parameter("reaching.k2", "double_array", [5.0, 5.0], "K2 = diag(k2) of eq 33.", POSITIVE, per_joint=True),
    Parameter("reaching.k3", "double_array", [0.5, 0.5], "K3 = diag(k3) of eq 33 (printed as the vector [0.5; 0.5]).", POSITIVE, per_joint=True),
    Parameter("reaching.omega1", "double", 1.1, "omega1 of eq 33-34, > 1.", ABOVE_ONE),
    Parameter("reaching.omega2", "double", 0.5, "omega2 of eq 33-34, in (0, 1).", UNIT_INTERVAL),
    Parameter("reaching.boundary_layer", "double", 0.0, "0: sign(s) as printed; > 0: sat(s / width) (chattering reduction).", NON_NEGATIVE),
    Parameter("nftsm.l1", "double", 2.0, "l1 of controller 4's surface.", ABOVE_ONE),
    Parameter("nftsm.l2", "double", 1.2, "l2 of controller 4's surface, in (1, 2).", Range(1.0, 2.0)),
    Parameter("nftsm.k1", "double_array", [1.0, 1.0], "k1 of controller 4's surface.", POSITIVE, per_joint=True),
    Parameter("nftsm.k2", "double_array", [1.0, 1.0], "k2 of controller 4's surface.", POSITIVE, per_joint=True),
    # Observer (eq 19-23).
    Parameter("observer.epsilon1", "double", 80.0, "epsilon1 of eq 22.", POSITIVE),
    Parameter("observer.epsilon2", "double", 80.0, "epsilon2 of eq 22.", POSITIVE),
    Parameter("observer.a1", "double", 1.1, "a1 of eq 22, > 1.", ABOVE_ONE),
    Parameter("observer.a2", "double", 0.5, "a2 of eq 22, in (0, 1).", UNIT_INTERVAL),
    Parameter("observer.epsilon4", "double", 0.1, "epsilon4 of eq 23 (adaptation rate of eps3_hat).", POSITIVE),
    Parameter("observer.epsilon3_initial", "double", 0.0, "eps3_hat(0) of eq 23.", NON_NEGATIVE),
    Parameter("observer.boundary_layer", "double", 0.0, "0: sign(s1) as printed; > 0: sat(s1 / width).", NON_NEGATIVE),
    # Saturation compensator (eq 34-35).
    Parameter("compensator.enabled", "bool", True, "Use the FTSC (eq 34-35) in controllers 1 and 3."),
    Parameter("compensator.law", "string", "driven", "'driven' (eq 34 without dead zone, the default) or 'printed' (eq 34 as printed).", ("driven", "printed")),
    Parameter("compensator.k4", "double_array", [0.1, 0.1], "K4 = diag(k4) of eq 35 (printed as [0.1, 0; 0.1, 0]).", POSITIVE, per_joint=True),
    Parameter("compensator.alpha1", "double", 0.15, "alpha1 of eq 34.", POSITIVE),
    Parameter("compensator.alpha2", "double", 0.1, "alpha2 of eq 34.", POSITIVE),
    Parameter("compensator.alpha3", "double", 0.01, "alpha3 of eq 34.", POSITIVE),
    Parameter("compensator.eta0", "double", 0.001, "Dead-zone radius eta0 of the printed law (not given in the paper).", NON_NEGATIVE),
    Parameter("compensator.lambda", "double_array", [1.0, 1.0], "Lambda = diag(lambda) of the printed law (not given in the paper).", POSITIVE, per_joint=True),
    # Analysis and the ROS adapters.
    Parameter("metrics.settling_band", "double", 0.01, "|e_i| band [rad] that defines the settling time.", POSITIVE),
    Parameter("safety.input_timeout", "double", 0.05, "realtime: no fresh /joint_states for this long [s], on the node's clock, and the controller publishes the safe command; also the longest state interval the observer and the compensator integrate over (docs/topics.md).", POSITIVE, read_only=False),
    Parameter("safety.stale_action", "string", "gravity", "Safe command on a stale state: 'gravity' hold sat(G0(q)) at the newest q (default), or 'zero' torque.", ("gravity", "zero"), read_only=False),
    Parameter("safety.estimate_max_age", "double", 0.05, "realtime: the controller uses the newest disturbance estimate only if its state is at most this much older [s] than the state it controls; else it controls without d_hat (no compensation) until estimates return.", POSITIVE, read_only=False),
    Parameter("observer.torque_source", "string", "auto", "Torque the observer integrates: 'auto' (JointState.effort when the driver reports it, else the controller's last command), 'effort', or 'command' (the newest command on the effort command topic).", ("auto", "effort", "command")),
    Parameter("controller.estimate_delay", "integer", 0, "Periods by which the controller's d_hat lags its state in simulate: 0 (lockstep's order), 1 (the pipelined realtime controller's: d_hat of the previous state).", (0, 1)),
    Parameter("allow_nonzero_velocity_at_trajectory_end", "bool", True, "controller_node: accept goals whose last point moves (joint_trajectory_controller's parameter; its default is false). True: trajectory_node streams the scenario as goals that each end where the next begins, in motion.", read_only=False),
    Parameter("trajectory.lookahead", "double", 0.5, "realtime: trajectory_node keeps the goal published this far [s] ahead of its clock.", Range(0.0, 10.0, False, True)),
    Parameter("driver.rate", "double", 1000.0, "mujoco_arm_node: state rate and real-time stepping rate [Hz] (ros2_control's update_rate).", Range(100.0, 1000.0, True, True)),
    Parameter("driver.disturbance", "bool", True, "mujoco_arm_node: apply the scenario's external disturbance tau_d(t) (Section 5) to the simulated arm."),
    # Options beyond the paper (docs/study.md); the defaults are the paper's scheme.
    Parameter("surface.velocity_limit", "double", math.inf, "Saturation option: v [rad/s] bounds the far field of eq 31, s = de + sat_v(C1 Z(e) + C2 Sig^mu3(e)); .inf (default) is eq 31 as printed.", POSITIVE),
)

PARAMETERS: dict[str, Parameter] = {parameter.name: parameter for parameter in SCHEMA}


def defaults() -> dict[str, Any]:
    """Every parameter at its default (copies, so callers may modify them)."""
    return {p.name: list(p.default) if isinstance(p.default, list) else p.default for p in SCHEMA}


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """{'a': {'b': 1}} -> {'a.b': 1}, the ROS 2 convention for nested parameter names."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, f"{name}."))
        else:
            flat[name] = value
    return flat


def load_parameter_file(path: str | Path, node_name: str | None = None) -> dict[str, Any]:
    """Parameters of a ROS 2 params YAML file: the ``/**`` section, then ``node_name``'s."""
    import yaml

    path = Path(path)
    try:
        document = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as error:
        raise ParameterError(f"cannot read parameter file {path}: {error}") from error
    if not isinstance(document, Mapping):
        raise ParameterError(f"parameter file {path} is not a mapping of node names to ros__parameters")
    for section, body in document.items():
        if not isinstance(body, Mapping) or "ros__parameters" not in body:
            raise ParameterError(f"section '{section}' of {path} has no 'ros__parameters'")
    merged: dict[str, Any] = {}
    for section in ["/**"] + ([node_name, f"/{node_name}"] if node_name else []):
        if section in document:
            merged.update(flatten(document[section]["ros__parameters"] or {}))
    if not merged and document:
        raise ParameterError(f"parameter file {path} has no '/**' section{' or ' + repr(node_name) if node_name else ''}")
    return merged


def _coerce(parameter: Parameter, value: Any) -> Any:
    """Check the type of one value; arrays become lists of float/str."""
    kind = parameter.kind
    bad = ParameterError(f"parameter '{parameter.name}' = {value!r} is not of type {kind}")
    if kind == "double":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad
        return float(value)
    if kind == "integer":
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad
        return int(value)
    if kind == "bool":
        if not isinstance(value, bool):
            raise bad
        return value
    if kind == "string":
        if not isinstance(value, str):
            raise bad
        return value
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) == 0:
        raise bad
    if kind == "double_array":
        if any(isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) for v in value):
            raise bad
        return [float(v) for v in value]
    if any(not isinstance(v, str) for v in value):
        raise bad
    return [str(v) for v in value]


def validate(values: Mapping[str, Any]) -> dict[str, Any]:
    """Defaults overlaid with ``values``, each checked; raises ParameterError on the first fault."""
    unknown = sorted(set(values) - set(PARAMETERS))
    if unknown:
        raise ParameterError(f"unknown parameter '{unknown[0]}' (known: see docs/parameters.md)")
    merged = defaults()
    for name, value in values.items():
        merged[name] = _coerce(PARAMETERS[name], value)
    joints = merged["joint_names"]
    if len(set(joints)) != len(joints) or any(not j for j in joints):
        raise ParameterError(f"parameter 'joint_names' = {joints!r} must be distinct, non-empty names")
    for parameter in SCHEMA:
        value = merged[parameter.name]
        if parameter.per_joint and len(value) != len(joints):
            raise ParameterError(
                f"parameter '{parameter.name}' has {len(value)} values, expected {len(joints)} (one per joint in 'joint_names')"
            )
        if isinstance(parameter.check, Range):
            for item in value if isinstance(value, list) else [value]:
                if not parameter.check.contains(item):
                    raise ParameterError(f"parameter '{parameter.name}' = {value!r} is outside the allowed range {parameter.check}")
        elif isinstance(parameter.check, tuple) and value not in parameter.check:
            raise ParameterError(f"parameter '{parameter.name}' = {value!r} is not one of {list(parameter.check)}")
    if merged["model"] == "two_link" and len(joints) != 2:
        raise ParameterError(f"parameter 'joint_names' has {len(joints)} joints; model 'two_link' has 2")
    if merged["nftsm.l1"] <= merged["nftsm.l2"]:
        raise ParameterError(f"parameter 'nftsm.l1' = {merged['nftsm.l1']} must exceed 'nftsm.l2' = {merged['nftsm.l2']}")
    return merged


@dataclass(frozen=True)
class SystemConfig:
    """Validated parameters turned into the kernels' argument tuples."""

    values: dict[str, Any]
    model: ArmModel
    controller: ControllerGains
    observer: ObserverGains
    scenario: int
    initial_position: np.ndarray
    initial_velocity: np.ndarray
    control_period: float
    substeps: int
    steps: int
    epsilon3_initial: float
    joint_names: tuple[str, ...] = field(default=())

    @property
    def torque_limit(self) -> np.ndarray:
        return self.controller.torque_limit


def _array(values: Mapping[str, Any], name: str) -> np.ndarray:
    return np.asarray(values[name], dtype=np.float64)


def build(values: Mapping[str, Any]) -> SystemConfig:
    """Validate ``values`` (overrides of the defaults) and build the kernels' parameter tuples.

    The controller variant applies its preset on top: 2 turns the compensator and the observer's
    adaptation off; 3 uses C2 = 0, K1 = 0 and the finite-time observer (epsilon1 = 0, no
    adaptation); 4 uses the NFTSM surface and no compensator.
    """
    v = validate(values)
    n = len(v["joint_names"])
    variant = v["controller.variant"]
    zeros = np.zeros(n)
    model = ArmModel(
        MODEL_NAMES[v["model"]],
        np.array([*v["arm.masses"], *v["arm.lengths"], *v["arm.inertias"], v["arm.gravity"]]),
        CORIOLIS_CHRISTOFFEL if v["arm.coriolis"] == "christoffel" else CORIOLIS_PRINTED,
        np.array([v["uncertainty.inertia"], v["uncertainty.coriolis"], v["uncertainty.gravity"]]),
        v["nominal.inertia_identity"],
    )
    surface = SurfaceGains(
        NFTSM_SURFACE if variant == 4 else FIXED_TIME_SURFACE,
        _array(v, "surface.c1"),
        zeros.copy() if variant == 3 else _array(v, "surface.c2"),
        v["surface.delta"], v["surface.mu3"], v["nftsm.l1"], v["nftsm.l2"],
        _array(v, "nftsm.k1"), _array(v, "nftsm.k2"), v["surface.velocity_limit"],
    )
    reaching = ReachingGains(
        zeros.copy() if variant == 3 else _array(v, "reaching.k1"),
        _array(v, "reaching.k2"), _array(v, "reaching.k3"),
        v["reaching.omega1"], v["reaching.omega2"], v["reaching.boundary_layer"],
    )
    compensator = CompensatorGains(
        bool(v["compensator.enabled"]) and variant in (1, 3),
        DRIVEN_LAW if v["compensator.law"] == "driven" else PRINTED_LAW,
        _array(v, "compensator.k4"), v["compensator.alpha1"], v["compensator.alpha2"],
        v["compensator.alpha3"], v["reaching.omega1"], v["reaching.omega2"],
        v["compensator.eta0"], _array(v, "compensator.lambda"),
    )
    observer = ObserverGains(
        0.0 if variant == 3 else v["observer.epsilon1"],
        v["observer.epsilon2"], v["observer.a1"], v["observer.a2"],
        0.0 if variant in (2, 3) else v["observer.epsilon4"],
        v["observer.boundary_layer"],
    )
    period = v["control_period"]
    return SystemConfig(
        values=v,
        model=model,
        controller=ControllerGains(surface, reaching, compensator, _array(v, "tau_max")),
        observer=observer,
        scenario=v["scenario"],
        initial_position=_array(v, "initial_position"),
        initial_velocity=_array(v, "initial_velocity"),
        control_period=period,
        substeps=v["integration_substeps"],
        steps=int(round(v["duration"] / period)),
        epsilon3_initial=v["observer.epsilon3_initial"],
        joint_names=tuple(v["joint_names"]),
    )
