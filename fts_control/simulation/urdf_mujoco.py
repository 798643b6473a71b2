"""A URDF arm on the MuJoCo physics engine, with the true arm's parameters: the independent check
of :mod:`fts_control.core.urdf_model` and :mod:`fts_control.core.components`.

:func:`urdf_spec` loads the URDF text the :class:`~fts_control.core.urdf_model.UrdfArm` was
built from (meshes already dropped, link masses and inertias already scaled) through MuJoCo's
URDF importer, then makes it the same arm as Pinocchio's reduced model:

* each locked joint is removed and its body put where the joint held it (``locked_positions``);
  mimic equality constraints go with them;
* each controlled joint gets the arm's armature, ``damping`` = viscous and ``frictionloss`` =
  coulomb (MuJoCo's frictionloss is a soft constraint, close to but not exactly coulomb *
  sign(dq)), and no position limit (UrdfPlant has none); the URDF's ``<dynamics>`` is replaced;
* a motor per controlled joint (gear 1) with ``ctrlrange`` +-tau_max (by default the URDF's effort
  limits; the configured tau_max where given, as UrdfPlant's ``torque_limit``);
* the arm's gravity, RK4 at the given timestep, contacts off.

No ROS import.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from ..core.urdf_model import UrdfArm

INTEGRATOR = mujoco.mjtIntegrator.mjINT_RK4  # the scheme of UrdfPlant


def _lock(spec: mujoco.MjSpec, joint: mujoco.MjsJoint, position: float) -> None:
    """Remove ``joint`` from its body, placing the body where the joint held it at ``position``."""
    body = joint.parent
    if body.alt.type != mujoco.mjtOrientation.mjORIENTATION_QUAT:
        raise ValueError(f"body {body.name!r} of joint {joint.name!r} is not oriented by a quaternion")
    displacement = position - joint.ref
    rotation = np.array([1.0, 0.0, 0.0, 0.0])  # of the body about the joint, in the body's frame
    offset = np.zeros(3)  # of the body's origin, in the body's frame
    if joint.type == mujoco.mjtJoint.mjJNT_HINGE:
        axis = np.asarray(joint.axis, dtype=np.float64)
        mujoco.mju_axisAngle2Quat(rotation, axis / np.linalg.norm(axis), displacement)
        anchor = np.asarray(joint.pos, dtype=np.float64)
        rotated = np.zeros(3)
        mujoco.mju_rotVecQuat(rotated, anchor, rotation)
        offset = anchor - rotated
    elif joint.type == mujoco.mjtJoint.mjJNT_SLIDE:
        axis = np.asarray(joint.axis, dtype=np.float64)
        offset = displacement * axis / np.linalg.norm(axis)
    else:
        raise ValueError(f"cannot lock MuJoCo joint {joint.name!r} of type {joint.type}")
    quat = np.asarray(body.quat, dtype=np.float64)
    quat = quat / np.linalg.norm(quat)
    shift = np.zeros(3)
    mujoco.mju_rotVecQuat(shift, offset, quat)
    new_quat = np.zeros(4)
    mujoco.mju_mulQuat(new_quat, quat, rotation)
    body.pos = np.asarray(body.pos, dtype=np.float64) + shift
    body.quat = new_quat
    spec.delete(joint)


def urdf_spec(arm: UrdfArm, timestep: float, torque_limit: Sequence[float] | None = None) -> mujoco.MjSpec:
    """The MuJoCo spec of ``arm`` (see the module docstring), integrator timestep [s]; the motors
    are limited to ``torque_limit`` [N m] per joint (default: the URDF's effort limits)."""
    limits = arm.effort_limit if torque_limit is None else arm.joint_vector(torque_limit, "torque_limit")
    spec = mujoco.MjSpec.from_string(arm.urdf)
    for equality in list(spec.equalities):
        spec.delete(equality)
    for name, position in arm.locked_positions.items():
        _lock(spec, spec.joint(name), position)
    for i, name in enumerate(arm.joint_names):
        joint = spec.joint(name)
        joint.armature = float(arm.armature[i])
        joint.damping = [float(arm.viscous[i]), 0.0, 0.0]  # linear coefficient; no polynomial terms
        joint.frictionloss = float(arm.coulomb[i])
        joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        motor = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        motor.set_to_motor()
        limit = float(limits[i])
        if math.isinf(limit):
            motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        else:
            motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            motor.ctrlrange = [-limit, limit]
    spec.option.gravity = arm.gravity
    spec.option.timestep = timestep
    spec.option.integrator = INTEGRATOR
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    return spec


class UrdfMujocoArm:
    """``arm`` in MuJoCo, stepped with a held joint-torque command at integrator ``timestep`` [s],
    the motors limited to ``torque_limit`` (default: the URDF's effort limits).

    Arrays are in ``arm.joint_names`` order (mapped by name to MuJoCo's joints).
    :class:`fts_control.simulation.mujoco_arm.UrdfDriverArm` drives it from a SystemConfig.
    """

    def __init__(self, arm: UrdfArm, timestep: float, torque_limit: Sequence[float] | None = None):
        self.arm = arm
        self.joint_names = arm.joint_names
        self.timestep = float(timestep)
        self.model = urdf_spec(arm, self.timestep, torque_limit).compile()
        self.data = mujoco.MjData(self.model)
        joints = [self.model.joint(name) for name in self.joint_names]
        if self.model.nv != len(joints) or self.model.njnt != len(joints):
            raise ValueError(f"MuJoCo's model of {arm.model.name!r} has {self.model.njnt} joints, expected"
                             f" {list(self.joint_names)}")
        self._qpos = np.array([int(j.qposadr[0]) for j in joints])
        self._dof = np.array([int(j.dofadr[0]) for j in joints])
        self._actuators = np.array([self.model.actuator(name).id for name in self.joint_names])
        mujoco.mj_forward(self.model, self.data)

    @property
    def position(self) -> np.ndarray:
        return self.data.qpos[self._qpos].copy()

    @property
    def velocity(self) -> np.ndarray:
        return self.data.qvel[self._dof].copy()

    def set_state(self, position: Sequence[float], velocity: Sequence[float]) -> None:
        """Put the arm at q, dq and recompute the dynamics terms."""
        self.data.qpos[self._qpos] = self.arm.joint_vector(position, "position")
        self.data.qvel[self._dof] = self.arm.joint_vector(velocity, "velocity")
        mujoco.mj_forward(self.model, self.data)

    def step(self, command: Sequence[float], steps: int) -> None:
        """Hold ``command`` [N m] (clipped to ctrlrange by MuJoCo) over ``steps`` timesteps."""
        self.data.ctrl[self._actuators] = self.arm.joint_vector(command, "command")
        mujoco.mj_step(self.model, self.data, int(steps))

    def mass_matrix(self) -> np.ndarray:
        """M(q) at the current state, n x n, including the armature."""
        full = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, full)
        return full[np.ix_(self._dof, self._dof)]

    def bias_forces(self) -> np.ndarray:
        """C(q, dq) dq + G(q) at the current state [N m] (``qfrc_bias``: no friction)."""
        return self.data.qfrc_bias[self._dof].copy()
