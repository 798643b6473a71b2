"""The one parameter schema of fts_control, shared by the ROS nodes and the command-line tools.

Every parameter is declared once here with its type, default, unit, description and allowed
range. Defaults are the paper's Section 5 values for scenario 1 (see docs/paper-gaps.md for each
value the paper does not give). Parameter files are ROS 2 params YAML
(``node_name: {ros__parameters: {...}}``, ``/**`` for all nodes); nested keys are joined with '.'.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .compensator import DRIVEN_LAW, PRINTED_LAW, CompensatorGains
from .controllers import ControllerGains, ReachingGains
from .implicit import SCHEMES
from .models import CORIOLIS_CHRISTOFFEL, CORIOLIS_PRINTED, EXTERNAL_MODEL, MODEL_NAMES, ArmModel
from .observers import ObserverGains
from .references import (
    PRINTED_DISTURBANCE, SCENARIOS, SINUSOIDS_PER_JOINT, TWO_JOINT_SCENARIOS, DisturbanceShape, JointSinusoids,
)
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


NOMINAL_ARM = ("nominal.masses", "nominal.inertias")  # a nominal arm of its own; [] is the true arm's
URDF_MODEL = "urdf"  # model: any arm from its URDF (core/urdf_model.py), terms computed outside the kernels

POSITIVE = Range(0.0)
NON_NEGATIVE = Range(0.0, low_inclusive=True)
ABOVE_ONE = Range(1.0)
UNIT_INTERVAL = Range(0.0, 1.0)
FINITE = Range(-math.inf, math.inf)


@dataclass(frozen=True)
class Parameter:
    """One declared parameter. ``kind``: 'double', 'integer', 'bool', 'string', 'double_array',
    'string_array'. ``per_joint``: an array with one entry per configured joint; one value (a
    number or a 1-list) stands for every joint. ``model``: read only by that model (its per-joint
    length is not checked for another). ``may_be_empty``: an array that may have no entries."""

    name: str
    kind: str
    default: Any
    description: str
    check: Range | tuple | None = None
    per_joint: bool = False
    read_only: bool = True
    model: str | None = None
    may_be_empty: bool = False


SCHEMA: tuple[Parameter, ...] = (
    # The arm, the run and the actuator.
    Parameter("joint_names", "string_array", ["joint1", "joint2"], "Joint names, in the order of every array parameter and of the effort command. Model 'urdf': left at the default, the URDF's controlled joints; else they must be those joints in the URDF's order."),
    Parameter("model", "string", "two_link", "Manipulator model: 'two_link' (eq 53, the arm.* and uncertainty.* parameters) or 'urdf' (any arm from its URDF, the urdf.* parameters; docs/urdf.md).", (*MODEL_NAMES, URDF_MODEL)),
    Parameter("arm.masses", "double_array", [0.5, 1.5], "Link masses m_i [kg] (eq 53).", POSITIVE, per_joint=True, model="two_link"),
    Parameter("arm.lengths", "double_array", [1.0, 0.8], "Link lengths r_i [m] (eq 53).", POSITIVE, per_joint=True, model="two_link"),
    Parameter("arm.inertias", "double_array", [5.0, 5.0], "Rotor inertias J_i [kg m^2] (eq 53).", POSITIVE, per_joint=True, model="two_link"),
    Parameter("arm.gravity", "double", 9.8, "Gravitational acceleration g [m/s^2] of the eq 53 arm (a URDF arm has 9.81 along the world's -z).", NON_NEGATIVE),
    Parameter("arm.coriolis", "string", "christoffel", "C(q, dq): 'christoffel' (satisfies Property 2.3.2) or 'printed' (eq 53 as printed).", ("christoffel", "printed")),
    Parameter("arm.viscous", "double_array", [0.0, 0.0], "Model 'two_link': the true arm's viscous friction [N m s/rad] (not in the paper), unknown to the controller: tau_f = viscous dq + coulomb sign(dq) opposes the motion.", NON_NEGATIVE, per_joint=True, model="two_link"),
    Parameter("arm.coulomb", "double_array", [0.0, 0.0], "Model 'two_link': the true arm's Coulomb friction [N m] (not in the paper), unknown to the controller.", NON_NEGATIVE, per_joint=True, model="two_link"),
    Parameter("nominal.masses", "double_array", [], "Model 'two_link': the link masses [kg] of the controller's nominal model, one per joint (eq 17 takes (1 - u) of its M, C, G); [] (the default): arm.masses, the true arm's (Section 5).", POSITIVE, model="two_link", may_be_empty=True),
    Parameter("nominal.inertias", "double_array", [], "Model 'two_link': the rotor inertias [kg m^2] of the controller's nominal model, one per joint; [] (the default): arm.inertias.", POSITIVE, model="two_link", may_be_empty=True),
    Parameter("uncertainty.inertia", "double", 0.1, "dM / M of eq 17: M0 = (1 - this) M (model 'two_link').", Range(0.0, 1.0, True, False)),
    Parameter("uncertainty.coriolis", "double", 0.1, "dC / C of eq 17 (model 'two_link').", Range(0.0, 1.0, True, False)),
    Parameter("uncertainty.gravity", "double", 0.1, "dG / G of eq 17 (model 'two_link').", Range(0.0, 1.0, True, False)),
    Parameter("nominal.inertia_identity", "double", 0.0, "If > 0, M0 = this * I (the paper prints 'M0 = 0.65I'); 0 uses M0 = (1 - dM/M) M (model 'two_link').", NON_NEGATIVE),
    Parameter("urdf.path", "string", "", "Model 'urdf': the URDF file, a path or package://PACKAGE/PATH (found under PACKAGE's share directory); or give robot_description.", model=URDF_MODEL),
    Parameter("robot_description", "string", "", "Model 'urdf': the URDF text, as ROS passes it (robot_state_publisher's parameter); or give urdf.path. Both empty: a node waits for the robot_description topic.", model=URDF_MODEL),
    Parameter("urdf.controlled_joints", "string_array", [], "Model 'urdf': the joints the controller drives; [] (the default): joint_names if set, else every revolute, continuous and prismatic joint that is not a mimic joint or mimicked.", model=URDF_MODEL, may_be_empty=True),
    Parameter("urdf.fixed_joints", "string_array", [], "Model 'urdf': movable joints locked at urdf.fixed_positions (every other joint that is not controlled is locked at 0, a mimic joint where it follows).", model=URDF_MODEL, may_be_empty=True),
    Parameter("urdf.fixed_positions", "double_array", [], "Model 'urdf': the position [rad or m] of each of urdf.fixed_joints, in its order.", FINITE, model=URDF_MODEL, may_be_empty=True),
    Parameter("urdf.mass_scale", "double", 1.1, "Model 'urdf': the true arm's link masses and inertias over the URDF's (Section 5's 1.1); the controller knows the URDF's.", POSITIVE, model=URDF_MODEL),
    Parameter("urdf.viscous", "double_array", [0.0, 0.0], "Model 'urdf': the true arm's viscous friction [N m s/rad], unknown to the controller.", NON_NEGATIVE, per_joint=True, model=URDF_MODEL),
    Parameter("urdf.coulomb", "double_array", [0.0, 0.0], "Model 'urdf': the true arm's Coulomb friction [N m], unknown to the controller.", NON_NEGATIVE, per_joint=True, model=URDF_MODEL),
    Parameter("tau_max", "double_array", [200.0, 200.0], "Actuator torque limit per joint [N m] (eq 11); .inf for none. Model 'urdf': left at the default, the URDF's effort limits; never above them.", POSITIVE, per_joint=True),
    Parameter("scenario", "integer", 1, "1: Section 5's sinusoids; 2: eq 62 (both 2 joints); 3: a sinusoid per joint, trajectory.* (any number of joints).", SCENARIOS),
    Parameter("trajectory.offset", "double_array", [0.0, 0.0], "Scenario 3: o_i of q_d,i = o_i + A_i sin(2 pi f_i t + phi_i) [rad].", FINITE, per_joint=True),
    Parameter("trajectory.amplitude", "double_array", [0.5, 0.5], "Scenario 3: A_i [rad].", FINITE, per_joint=True),
    Parameter("trajectory.frequency", "double_array", [0.2, 0.2], "Scenario 3: f_i [Hz].", NON_NEGATIVE, per_joint=True),
    Parameter("trajectory.phase", "double_array", [0.0, 0.0], "Scenario 3: phi_i [rad].", FINITE, per_joint=True),
    Parameter("disturbance.amplitude_scale", "double", 1.0, "The plant's tau_d is the scenario's times this (not in the paper; 1: Section 5's), unknown to the controller.", NON_NEGATIVE),
    Parameter("disturbance.frequency_scale", "double", 1.0, "Every frequency of the scenario's tau_d times this: the plant's tau_d(t) is the scenario's at this * t (not in the paper; 1: Section 5's).", POSITIVE),
    Parameter("noise.position_std", "double", 0.0, "simulate: standard deviation [rad] of white Gaussian noise on the q that the observer and the controller receive (not in the paper); the plant, the trace and the metrics keep the true q. The node graph adds none.", NON_NEGATIVE),
    Parameter("noise.velocity_std", "double", 0.0, "simulate: standard deviation [rad/s] of white Gaussian noise on the dq that the observer and the controller receive (not in the paper).", NON_NEGATIVE),
    Parameter("noise.seed", "integer", 0, "simulate: the measurement noise is drawn from numpy.random.default_rng(this); fts-control montecarlo draws one per run.", Range(0.0, 1e9, True, True)),
    Parameter("sampling.jitter", "double", 0.0, "simulate: the driver's state interval is control_period (1 + this u), u uniform in [-1, 1] per state (not in the paper; 0: a regular grid). Any sampling.* option runs the realtime nodes' rules in process (docs/topics.md).", Range(0.0, 0.9, True, True)),
    Parameter("sampling.drop_probability", "double", 0.0, "simulate: each state is lost on its way to the observer and the controller with this probability; the driver keeps applying the newest command.", Range(0.0, 1.0, True, False)),
    Parameter("sampling.pause_probability", "double", 0.0, "simulate: at each state the driver's states pause with this probability, for a time uniform in (0, sampling.pause_max].", Range(0.0, 1.0, True, False)),
    Parameter("sampling.pause_max", "double", 0.0, "simulate: the longest pause [s] of the driver's states (pauses beyond safety.input_timeout bring the safe command).", Range(0.0, 10.0, True, True)),
    Parameter("sampling.seed", "integer", 0, "simulate: the sampling's jitter, losses and pauses are drawn from numpy.random.default_rng(this).", Range(0.0, 1e9, True, True)),
    Parameter("initial_position", "double_array", [1.0, 2.0], "q(0) [rad]. Left at the default for an arm of other than 2 joints: q_d(0) of scenario 3.", FINITE, per_joint=True),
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
    Parameter("observer.estimate_limit", "double", 10.0,
              "An estimate whose torque equivalent, the magnitude of (M0(q) d_hat)_i, exceeds this times tau_max_i (or that "
              "is not finite) is implausible: observer_node never publishes it and restarts from the state, controller_node "
              "never uses it (docs/topics.md).",
              POSITIVE),
    Parameter("discretization", "string", "implicit",
              "How the observer (eq 22-23) and the compensator (eq 34) advance over a state interval, and where the "
              "reaching law (eq 33) is evaluated: 'implicit' (backward Euler, at the interval's end: stable and free of "
              "sampling chatter for any interval; the default) or 'explicit' (forward Euler, at its start: the paper's "
              "simulation; refused once control_period (epsilon1 + epsilon2) > 2, where it diverges). docs/paper-gaps.md.",
              tuple(SCHEMES)),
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
    Parameter("controller.state_block", "integer", 20, "realtime: controller_node publishes its diagnostics of every output (command, safe flag, eq 41's tau, s, eta, dtau, the desired sample) as one /controller/state message per this many outputs, so that per state only the effort command is published (20: 50 Hz at 1 kHz); a recording still holds every output (docs/topics.md).", Range(1.0, 1000.0, True, True)),
    Parameter("observer.torque_source", "string", "auto", "Torque the observer integrates: 'auto' (JointState.effort when the driver reports it, else the controller's last command), 'effort', or 'command' (the newest command on the effort command topic).", ("auto", "effort", "command")),
    Parameter("controller.estimate_delay", "integer", 0, "Periods by which the controller's d_hat lags its state in simulate: 0 (lockstep's order), 1 (the pipelined realtime controller's: d_hat of the previous state).", (0, 1)),
    Parameter("allow_nonzero_velocity_at_trajectory_end", "bool", True, "controller_node: accept goals whose last point moves (joint_trajectory_controller's parameter; its default is false). True: trajectory_node streams the scenario as goals that each end where the next begins, in motion.", read_only=False),
    Parameter("state_publish_rate", "double", 50.0, "realtime: controller_node publishes ~/controller_state (control_msgs/msg/JointTrajectoryControllerState) at this rate [Hz] (joint_trajectory_controller's parameter and default).", Range(1.0, 1000.0, True, True)),
    Parameter("action_monitor_rate", "double", 20.0, "realtime: controller_node checks the running FollowJointTrajectory goal's tolerances and publishes its feedback at this rate [Hz] (joint_trajectory_controller's parameter and default).", Range(1.0, 1000.0, True, True)),
    Parameter("constraints.stopped_velocity_tolerance", "double", 0.01, "FollowJointTrajectory: the goal's default velocity tolerance [rad/s] at the end (joint_trajectory_controller's parameter and default); 0: not checked.", NON_NEGATIVE),
    Parameter("constraints.goal_time", "double", 0.0, "FollowJointTrajectory: how long [s] after the last point's time a goal may take to come within its goal tolerance before it aborts with GOAL_TOLERANCE_VIOLATED, for goals with a zero goal_time_tolerance; 0: no limit (joint_trajectory_controller's parameter and default).", NON_NEGATIVE),
    Parameter("constraints.trajectory", "double_array", [0.0, 0.0], "FollowJointTrajectory: default path position tolerance per joint [rad] (joint_trajectory_controller's constraints.<joint>.trajectory, here in joint order); 0: not checked.", NON_NEGATIVE, per_joint=True),
    Parameter("constraints.goal", "double_array", [0.0, 0.0], "FollowJointTrajectory: default goal position tolerance per joint [rad] (joint_trajectory_controller's constraints.<joint>.goal, here in joint order); 0: not checked.", NON_NEGATIVE, per_joint=True),
    Parameter("trajectory.lookahead", "double", 2.0, "realtime: trajectory_node keeps the goal published this far [s] ahead of its clock, a new goal once less than 3/4 of it is left, each from the point at or before now: with 2 s, two goals in a row may be lost, or one come 1.4 s late, without a change on the arm (fts_control/logic/goal_stream.py).", Range(0.0, 10.0, False, True)),
    Parameter("recording.compression", "string", "zstd", "recorder_node: how the MCAP file's chunks are compressed: 'zstd' (the default; rosbag2's zstd presets), 'lz4' or 'none' (rosbag2's default). Every reader of docs/recording.md reads each (docs/recording.md: size and CPU).", ("zstd", "lz4", "none")),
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
    """Check the type of one value; arrays become lists of float/str. A per-joint array may be
    one number (a list of one); an array that may be empty may be ``None`` (ROS's '[]')."""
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
    if parameter.may_be_empty and (value is None or (isinstance(value, (list, tuple)) and len(value) == 0)):
        return []
    if parameter.per_joint and isinstance(value, (int, float, np.floating)) and not isinstance(value, bool):
        value = [value]
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) == 0:
        raise bad
    if kind == "double_array":
        if any(isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) for v in value):
            raise bad
        return [float(v) for v in value]
    if any(not isinstance(v, str) for v in value):
        raise bad
    return [str(v) for v in value]


def _applies(parameter: Parameter, model: str) -> bool:
    return parameter.model is None or parameter.model == model


def _per_joint(parameter: Parameter, value: list, n: int) -> list:
    """One value per joint: a single value stands for every joint, and so does a default that
    has one value for every joint of the 2-link arm; any other length than n is refused."""
    if len(value) == n:
        return value
    if len(value) == 1 or (value == parameter.default and len(set(value)) == 1):
        return [value[0]] * n
    raise ParameterError(
        f"parameter '{parameter.name}' has {len(value)} values, expected {n} (one per joint in 'joint_names') "
        "or 1 (for every joint)"
    )


def validate(values: Mapping[str, Any]) -> dict[str, Any]:
    """Defaults overlaid with ``values``, each checked; raises ParameterError on the first fault.

    Per-joint arrays come back with one value per joint. For model 'urdf', ``joint_names`` and
    ``tau_max`` left at their defaults come back as the URDF's controlled joints and effort
    limits (so the result validates to itself).
    """
    unknown = sorted(set(values) - set(PARAMETERS))
    if unknown:
        raise ParameterError(f"unknown parameter '{unknown[0]}' (known: see docs/parameters.md)")
    merged = defaults()
    for name, value in values.items():
        merged[name] = _coerce(PARAMETERS[name], value)
    model = merged["model"]
    if model not in PARAMETERS["model"].check:
        raise ParameterError(f"parameter 'model' = {model!r} is not one of {list(PARAMETERS['model'].check)}")
    arm = _nominal_arm(merged) if model == URDF_MODEL else None
    if arm is not None:
        _adopt_urdf_joints(merged, arm)
    joints = merged["joint_names"]
    if len(set(joints)) != len(joints) or any(not j for j in joints):
        raise ParameterError(f"parameter 'joint_names' = {joints!r} must be distinct, non-empty names")
    n = len(joints)
    for parameter in SCHEMA:
        if parameter.per_joint and _applies(parameter, model) and parameter.name != "initial_position":
            merged[parameter.name] = _per_joint(parameter, merged[parameter.name], n)
    position = merged["initial_position"]
    if len(position) != n and position == PARAMETERS["initial_position"].default:
        merged["initial_position"] = _goal_start(merged)
    else:
        merged["initial_position"] = _per_joint(PARAMETERS["initial_position"], position, n)
    for parameter in SCHEMA:
        value = merged[parameter.name]
        if isinstance(parameter.check, Range):
            for item in value if isinstance(value, list) else [value]:
                if not parameter.check.contains(item):
                    raise ParameterError(f"parameter '{parameter.name}' = {value!r} is outside the allowed range {parameter.check}")
        elif isinstance(parameter.check, tuple) and value not in parameter.check:
            raise ParameterError(f"parameter '{parameter.name}' = {value!r} is not one of {list(parameter.check)}")
    for name in NOMINAL_ARM:
        if merged[name] and len(merged[name]) != n:
            raise ParameterError(f"parameter '{name}' has {len(merged[name])} values, expected {n} (one per joint in "
                                 "'joint_names') or none (the true arm's)")
    if model == "two_link" and n != 2:
        raise ParameterError(f"parameter 'joint_names' has {n} joints; model 'two_link' has 2")
    if merged["scenario"] in TWO_JOINT_SCENARIOS and n != 2:
        raise ParameterError(
            f"parameter 'scenario' = {merged['scenario']} is a goal for 2 joints, the arm has {n}: use scenario "
            f"{SINUSOIDS_PER_JOINT} (a sinusoid per joint, trajectory.*)"
        )
    _check_explicit_stability(merged)
    if merged["nftsm.l1"] <= merged["nftsm.l2"]:
        raise ParameterError(f"parameter 'nftsm.l1' = {merged['nftsm.l1']} must exceed 'nftsm.l2' = {merged['nftsm.l2']}")
    if arm is not None:
        _check_within_urdf_limits(merged, arm)
    return merged


def explicit_observer_interval_limit(values: Mapping[str, Any]) -> float:
    """The longest interval [s] over which explicit Euler of eq 22 stays stable for validated
    ``values``: 2 / (epsilon1 + epsilon2), where the linear part of the law overshoots twice."""
    return 2.0 / (values["observer.epsilon1"] + values["observer.epsilon2"])


def _check_explicit_stability(values: Mapping[str, Any]) -> None:
    if values["discretization"] != "explicit":
        return
    limit = explicit_observer_interval_limit(values)
    if values["control_period"] > limit:
        raise ParameterError(
            f"parameter 'control_period' = {values['control_period']:g} s with discretization 'explicit' makes the "
            f"observer diverge: control_period (observer.epsilon1 + observer.epsilon2) = "
            f"{values['control_period'] * (values['observer.epsilon1'] + values['observer.epsilon2']):g} > 2; use "
            f"discretization 'implicit' or a period of at most {limit:g} s")


# ---- model 'urdf' ---------------------------------------------------------------------------------

def _urdf_text(values: Mapping[str, Any]) -> tuple[str, str]:
    """(where the URDF comes from, in words; its text)."""
    from .urdf_model import UrdfError, read_urdf

    path, text = values["urdf.path"], values["robot_description"]
    if path and text:
        raise ParameterError("model 'urdf' takes its URDF from 'urdf.path' or from 'robot_description', not both: "
                             "leave one of them empty")
    if not path and not text:
        raise ParameterError("model 'urdf' needs a URDF: set 'urdf.path' (a file) or 'robot_description' (its text)")
    if text:
        if not text.lstrip().startswith("<"):
            raise ParameterError(f"parameter 'robot_description' = {text[:40]!r}... is not URDF text (XML starting with '<')")
        return "robot_description", text
    try:
        return f"URDF file '{path}'", read_urdf(path)
    except UrdfError as error:
        raise ParameterError(f"parameter 'urdf.path': {error}") from None


@functools.lru_cache(maxsize=8)
def _load_arm(text: str, controlled: tuple[str, ...] | None, fixed: tuple[tuple[str, float], ...]):
    """The URDF's arm; without a selection, UrdfArm's default joints less the fixed ones."""
    from .urdf_model import UrdfArm

    if controlled is None and fixed:
        locked = {name for name, _ in fixed}
        controlled = tuple(name for name in _load_arm(text, None, ()).joint_names if name not in locked)
    return UrdfArm.from_urdf(text, None if controlled is None else list(controlled), dict(fixed))


def _nominal_arm(values: Mapping[str, Any]):
    """The URDF's arm (the nominal model) for ``values``; ParameterError (one line) if it cannot be built."""
    from .urdf_model import UrdfError

    where, text = _urdf_text(values)
    fixed_joints, fixed_positions = values["urdf.fixed_joints"], values["urdf.fixed_positions"]
    if len(fixed_positions) != len(fixed_joints):
        raise ParameterError(f"parameter 'urdf.fixed_positions' has {len(fixed_positions)} values, expected "
                             f"{len(fixed_joints)} (one per entry of 'urdf.fixed_joints')")
    if not all(math.isfinite(value) for value in fixed_positions):
        raise ParameterError(f"parameter 'urdf.fixed_positions' = {fixed_positions!r} must be finite")
    controlled, chosen_by = values["urdf.controlled_joints"], "urdf.controlled_joints"
    if not controlled and values["joint_names"] != PARAMETERS["joint_names"].default:
        controlled, chosen_by = values["joint_names"], "joint_names"
    try:
        return _load_arm(text, tuple(controlled) if controlled else None, tuple(zip(fixed_joints, fixed_positions)))
    except UrdfError as error:
        selection = f"parameter '{chosen_by}', " if controlled else ""
        raise ParameterError(f"{selection}{where}: {error}") from None


def _adopt_urdf_joints(values: dict[str, Any], arm) -> None:
    """joint_names and tau_max from the URDF when left at their defaults; else checked against it."""
    names = list(arm.joint_names)
    given = values["joint_names"]
    if given == PARAMETERS["joint_names"].default:
        values["joint_names"] = names
    elif given != names:
        missing = [name for name in given if name not in names]
        if missing:
            raise ParameterError(f"parameter 'joint_names' names {missing[0]!r}, which is not a controlled joint of URDF "
                                 f"robot {arm.model.name!r} (its controlled joints: {', '.join(names)})")
        raise ParameterError(f"parameter 'joint_names' = {given!r} must list the controlled joints of URDF robot "
                             f"{arm.model.name!r} in the URDF's order: {names!r}")
    limits = arm.effort_limit.tolist()
    if values["tau_max"] == PARAMETERS["tau_max"].default:
        values["tau_max"] = limits
        return
    torque = _per_joint(PARAMETERS["tau_max"], values["tau_max"], len(names))
    for name, value, limit in zip(names, torque, limits):
        if value > limit:
            raise ParameterError(f"parameter 'tau_max' = {torque!r} exceeds the URDF's effort limit {limit:g} of joint "
                                 f"{name!r}: the actuator cannot apply more")
    values["tau_max"] = torque


def _goal_sinusoids(values: Mapping[str, Any]) -> JointSinusoids:
    return JointSinusoids(
        np.asarray(values["trajectory.offset"], dtype=np.float64),
        np.asarray(values["trajectory.amplitude"], dtype=np.float64),
        2.0 * math.pi * np.asarray(values["trajectory.frequency"], dtype=np.float64),
        np.asarray(values["trajectory.phase"], dtype=np.float64),
    )


def _goal_start(values: Mapping[str, Any]) -> list[float]:
    """initial_position left at the 2-link default for n != 2 joints: q_d(0) of scenario 3."""
    goal = _goal_sinusoids(values)
    return (goal.offset + goal.amplitude * np.sin(goal.phase)).tolist()


def _check_within_urdf_limits(values: Mapping[str, Any], arm) -> None:
    """q(0) and scenario 3's goal inside the URDF's position limits, the goal's speed within its
    velocity limits."""
    lower, upper = arm.position_limits
    speed_limit = arm.velocity_limits
    for i, name in enumerate(arm.joint_names):
        q0 = values["initial_position"][i]
        if not lower[i] <= q0 <= upper[i]:
            raise ParameterError(f"parameter 'initial_position' = {values['initial_position']!r}: joint {name!r} starts at "
                                 f"{q0:g}, outside its URDF limits [{lower[i]:g}, {upper[i]:g}] rad")
        if values["scenario"] == SINUSOIDS_PER_JOINT:
            offset, amplitude = values["trajectory.offset"][i], abs(values["trajectory.amplitude"][i])
            if offset - amplitude < lower[i] or offset + amplitude > upper[i]:
                raise ParameterError(
                    f"parameters 'trajectory.offset' and 'trajectory.amplitude': joint {name!r} would move over "
                    f"[{offset - amplitude:g}, {offset + amplitude:g}], outside its URDF limits [{lower[i]:g}, {upper[i]:g}] rad")
            speed = amplitude * 2.0 * math.pi * values["trajectory.frequency"][i]
            if speed > speed_limit[i]:
                raise ParameterError(
                    f"parameters 'trajectory.amplitude' and 'trajectory.frequency': joint {name!r} would move at up to "
                    f"{speed:g} rad/s, above its URDF velocity limit {speed_limit[i]:g} rad/s")


@dataclass(frozen=True)
class SystemConfig:
    """Validated parameters turned into the kernels' argument tuples.

    For model 'urdf', ``arm`` is the nominal arm (the URDF: M0, C0, G0) and ``true_arm`` the
    simulated one (masses times urdf.mass_scale, with friction); both are
    :class:`fts_control.core.urdf_model.UrdfArm` and ``model`` is a placeholder no compiled
    kernel accepts. ``goal`` is scenario 3's sinusoids (None for scenarios 1 and 2). ``disturbance``
    shapes the plant's tau_d (disturbance.*).
    """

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
    arm: Any = None
    true_arm: Any = None
    goal: JointSinusoids | None = None
    disturbance: DisturbanceShape = PRINTED_DISTURBANCE

    @property
    def torque_limit(self) -> np.ndarray:
        return self.controller.torque_limit

    @property
    def sampled(self) -> bool:
        """Whether simulate samples the arm as a driver would (sampling.*: jitter, losses, pauses)."""
        v = self.values
        return (v["sampling.jitter"] > 0.0 or v["sampling.drop_probability"] > 0.0
                or (v["sampling.pause_probability"] > 0.0 and v["sampling.pause_max"] > 0.0))

    @property
    def compiled(self) -> bool:
        """Whether the whole loop runs in the compiled kernels: the eq 53 arm in scenario 1 or 2 on
        a regular grid."""
        return self.arm is None and self.goal is None and not self.sampled


def _array(values: Mapping[str, Any], name: str) -> np.ndarray:
    return np.asarray(values[name], dtype=np.float64)


def arm_model(values: Mapping[str, Any]) -> ArmModel:
    """The kernels' ArmModel of validated ``values``; for model 'urdf' a placeholder no compiled
    kernel accepts."""
    v = values
    if v["model"] == URDF_MODEL:
        return ArmModel(EXTERNAL_MODEL, np.zeros(0), CORIOLIS_CHRISTOFFEL, np.zeros(3), 0.0, np.zeros(0), np.zeros(0),
                        np.zeros(0))

    def params(masses: list[float], inertias: list[float]) -> np.ndarray:  # the layout of two_link.py
        return np.array([*masses, *v["arm.lengths"], *inertias, v["arm.gravity"]])

    return ArmModel(
        MODEL_NAMES[v["model"]],
        params(v["arm.masses"], v["arm.inertias"]),
        CORIOLIS_CHRISTOFFEL if v["arm.coriolis"] == "christoffel" else CORIOLIS_PRINTED,
        np.array([v["uncertainty.inertia"], v["uncertainty.coriolis"], v["uncertainty.gravity"]]),
        v["nominal.inertia_identity"],
        _array(v, "arm.viscous"), _array(v, "arm.coulomb"),
        params(v["nominal.masses"] or v["arm.masses"], v["nominal.inertias"] or v["arm.inertias"]),
    )


def build(values: Mapping[str, Any]) -> SystemConfig:
    """Validate ``values`` (overrides of the defaults) and build the kernels' parameter tuples.

    The controller variant applies its preset on top: 2 turns the compensator and the observer's
    adaptation off; 3 uses C2 = 0, K1 = 0 and the finite-time observer (epsilon1 = 0, no
    adaptation); 4 uses the NFTSM surface and no compensator. Model 'urdf' loads the URDF
    (Pinocchio) and builds the true arm from it.
    """
    v = validate(values)
    n = len(v["joint_names"])
    variant = v["controller.variant"]
    zeros = np.zeros(n)
    arm = true_arm = None
    if v["model"] == URDF_MODEL:
        arm = _nominal_arm(v).copy()
        true_arm = arm.scaled(v["urdf.mass_scale"], viscous=v["urdf.viscous"], coulomb=v["urdf.coulomb"])
    model = arm_model(v)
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
        v["reaching.omega1"], v["reaching.omega2"], v["reaching.boundary_layer"], SCHEMES[v["discretization"]],
    )
    compensator = CompensatorGains(
        bool(v["compensator.enabled"]) and variant in (1, 3),
        DRIVEN_LAW if v["compensator.law"] == "driven" else PRINTED_LAW,
        _array(v, "compensator.k4"), v["compensator.alpha1"], v["compensator.alpha2"],
        v["compensator.alpha3"], v["reaching.omega1"], v["reaching.omega2"],
        v["compensator.eta0"], _array(v, "compensator.lambda"), SCHEMES[v["discretization"]],
    )
    observer = ObserverGains(
        0.0 if variant == 3 else v["observer.epsilon1"],
        v["observer.epsilon2"], v["observer.a1"], v["observer.a2"],
        0.0 if variant in (2, 3) else v["observer.epsilon4"],
        v["observer.boundary_layer"], SCHEMES[v["discretization"]], v["observer.estimate_limit"],
    )
    period = v["control_period"]
    return SystemConfig(
        values=v,
        model=model,
        controller=ControllerGains(surface, reaching, compensator, _array(v, "tau_max"), v["observer.estimate_limit"]),
        observer=observer,
        scenario=v["scenario"],
        initial_position=_array(v, "initial_position"),
        initial_velocity=_array(v, "initial_velocity"),
        control_period=period,
        substeps=v["integration_substeps"],
        steps=int(round(v["duration"] / period)),
        epsilon3_initial=v["observer.epsilon3_initial"],
        joint_names=tuple(v["joint_names"]),
        arm=arm,
        true_arm=true_arm,
        goal=_goal_sinusoids(v) if v["scenario"] == SINUSOIDS_PER_JOINT else None,
        disturbance=DisturbanceShape(v["disturbance.amplitude_scale"], v["disturbance.frequency_scale"]),
    )
