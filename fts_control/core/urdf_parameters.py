"""Model 'urdf' in the parameters: the URDF read, its joints and effort limits adopted, the
goal checked against its limits, the nominal and the true arm built.

:func:`fts_control.core.parameters.validate` and :func:`~fts_control.core.parameters.build` import
this module for model 'urdf' only, so that any other configuration is built without Pinocchio.
"""

from __future__ import annotations

import functools
import math
from typing import Any, Mapping

from .references import SINUSOIDS_PER_JOINT
from .schema import PARAMETERS, ParameterError
from .urdf_model import UrdfArm, UrdfError, read_urdf


def _urdf_text(values: Mapping[str, Any]) -> tuple[str, str]:
    """(where the URDF comes from, in words; its text)."""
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
    if controlled is None and fixed:
        locked = {name for name, _ in fixed}
        controlled = tuple(name for name in _load_arm(text, None, ()).joint_names if name not in locked)
    return UrdfArm.from_urdf(text, None if controlled is None else list(controlled), dict(fixed))


def _nominal_arm(values: Mapping[str, Any]) -> UrdfArm:
    """The URDF's arm (the nominal model) for ``values``; ParameterError (one line) if it cannot be built."""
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


def adopt_urdf_joints(values: dict[str, Any]) -> UrdfArm:
    """The nominal arm of ``values`` (defaults overlaid with the given values); joint_names and
    tau_max set from the URDF when left at their defaults, else checked against it (in place)."""
    arm = _nominal_arm(values)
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
        return arm
    torque = PARAMETERS["tau_max"].for_each_joint(values["tau_max"], len(names))
    for name, value, limit in zip(names, torque, limits):
        if value > limit:
            raise ParameterError(f"parameter 'tau_max' = {torque!r} exceeds the URDF's effort limit {limit:g} of joint "
                                 f"{name!r}: the actuator cannot apply more")
    values["tau_max"] = torque
    return arm


def check_within_urdf_limits(values: Mapping[str, Any], arm: UrdfArm) -> None:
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


def urdf_arms(values: Mapping[str, Any]) -> tuple[UrdfArm, UrdfArm]:
    """(the nominal arm, the true arm) of validated ``values``: the URDF's, and its link masses and
    inertias times urdf.mass_scale with the friction urdf.viscous and urdf.coulomb."""
    arm = _nominal_arm(values).copy()
    return arm, arm.scaled(values["urdf.mass_scale"], viscous=values["urdf.viscous"], coulomb=values["urdf.coulomb"])
