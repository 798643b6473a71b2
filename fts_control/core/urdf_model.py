"""Any arm from its URDF: M(q), C(q, dq), G(q) of eq 16 through Pinocchio, and the true arm.

:meth:`UrdfArm.from_urdf` reads URDF text (what ROS passes as ``robot_description``) or a file,
keeps the controlled joints and locks the others (``pinocchio.buildReducedModel``). The URDF is
the nominal model the controller knows (M0, C0, G0 of eq 17); :meth:`UrdfArm.scaled` is the true
arm of Section 5: link masses and inertias scaled (1.1 by default), plus per-joint viscous and
Coulomb friction that the nominal model does not know, used by its :meth:`forward_dynamics`.

What a URDF may hold, and what becomes of it:

* revolute and prismatic joints; continuous joints, read as revolute without position limits
  (Pinocchio would give them (cos q, sin q) coordinates);
* mimic joints only locked, together with the joint they mimic (at multiplier * q + offset unless
  given); floating and planar joints are refused;
* ``<visual>`` and ``<collision>`` are dropped before parsing: dynamics needs no meshes;
* ``<dynamics damping friction>`` is not read: the nominal model has no friction, the true arm
  has what :meth:`UrdfArm.scaled` is given;
* ``<limit effort>`` is tau_max (eq 11); a continuous joint without ``<limit>`` has none (inf);
* the URDF holds no rotor inertia: ``armature`` adds J_i to M_ii (as eq 53's J_i), on the
  reduced model (``model.armature``, used by CRBA and ABA).

No ROS import; Pinocchio is imported with this module. Not thread-safe: each arm owns one
``pinocchio.Data``.
"""

from __future__ import annotations

import copy
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Union

import numpy as np
import pinocchio

from .share_directories import install_prefixes, share_directories

UrdfSource = Union[str, os.PathLike]

MOVABLE_TYPES = ("revolute", "continuous", "prismatic")
KNOWN_TYPES = (*MOVABLE_TYPES, "fixed", "floating", "planar")
DEFAULT_GRAVITY = (0.0, 0.0, -9.81)  # m/s^2, the world frame's -z (Pinocchio's and MuJoCo's default)
DEFAULT_MASS_SCALE = 1.1  # Section 5: the true arm's link masses and inertias over the nominal ones
_UNLIMITED_POSITION = 1e10  # rad: the position limits written for a continuous joint


class UrdfError(ValueError):
    """A URDF that cannot be used, or a joint selection that does not fit it; one line."""


def _fail(message: str) -> UrdfError:
    return UrdfError(" ".join(message.split()))


PACKAGE_SCHEME = "package://"


def _listed(paths: Sequence[Path]) -> str:
    """The first three of ``paths`` for a message, then '...' if there are more."""
    return ", ".join(str(path) for path in paths[:3]) + (", ..." if len(paths) > 3 else "")


def resolve_path(source: UrdfSource) -> Path:
    """A URDF file's path: ``package://PACKAGE/REST`` resolved in PACKAGE's share directories
    (:func:`fts_control.core.share_directories.share_directories`, the first that holds REST),
    anything else as a path. Raises UrdfError if no share directory holds it."""
    text = os.fspath(source)
    if not text.startswith(PACKAGE_SCHEME):
        return Path(text)
    package, _, rest = text[len(PACKAGE_SCHEME):].partition("/")
    directories = share_directories(package)
    for directory in directories:
        if (directory / rest).is_file():
            return directory / rest
    if not directories:
        raise _fail(f"cannot find '{text}': package {package!r} has no share directory"
                    f" (looked under {_listed(install_prefixes())})")
    raise _fail(f"cannot find '{text}': no share directory of package {package!r} holds {rest!r}"
                f" (looked in {_listed(directories)})")


def read_urdf(source: UrdfSource) -> str:
    """The URDF text of ``source``: text starting with '<' as it is, else a file (a path or
    ``package://PACKAGE/PATH``). Raises UrdfError (one line) naming an unreadable file."""
    if isinstance(source, str) and source.lstrip().startswith("<"):
        return source
    path = resolve_path(source)
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise _fail(f"cannot read URDF file '{path}': {getattr(error, 'strerror', None) or error}") from None



def _parse(text: str) -> ET.Element:
    try:
        root = ET.fromstring(text)
    except ET.ParseError as error:
        raise _fail(f"the URDF is not well-formed XML: {error}") from None
    if root.tag != "robot":
        raise _fail(f"the URDF's root element is <{root.tag}>, expected <robot>")
    return root


def _float_attribute(element: ET.Element, name: str, where: str) -> float | None:
    text = element.get(name)
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        raise _fail(f"{where}: attribute {name}={text!r} is not a number") from None


class _Joint:
    """One <joint> of the URDF, as far as the selection needs it."""

    def __init__(self, element: ET.Element):
        self.element = element
        self.name = element.get("name")
        self.type = element.get("type")
        where = f"joint {self.name!r}"
        if not self.name:
            raise _fail("a <joint> of the URDF has no name")
        if self.type not in KNOWN_TYPES:
            raise _fail(f"{where} has type {self.type!r}; URDF joint types are {', '.join(KNOWN_TYPES)}")
        for tag in ("parent", "child"):
            link = element.find(tag)
            if link is None or not link.get("link"):
                raise _fail(f"{where} has no <{tag} link=...>")
        limit = element.find("limit")
        self.effort = None if limit is None else _float_attribute(limit, "effort", where + " <limit>")
        self.lower = self.upper = None
        if limit is not None and self.type in ("revolute", "prismatic"):
            lower = _float_attribute(limit, "lower", where + " <limit>")
            upper = _float_attribute(limit, "upper", where + " <limit>")
            self.lower, self.upper = (0.0 if lower is None else lower), (0.0 if upper is None else upper)
        mimic = element.find("mimic")
        self.mimics = None if mimic is None else mimic.get("joint")
        multiplier = None if mimic is None else _float_attribute(mimic, "multiplier", where + " <mimic>")
        offset = None if mimic is None else _float_attribute(mimic, "offset", where + " <mimic>")
        self.multiplier = 1.0 if multiplier is None else multiplier
        self.offset = 0.0 if offset is None else offset


def _drop_meshes(root: ET.Element) -> None:
    """Remove every link's <visual> and <collision> (in place): dynamics needs no meshes."""
    for link in root.findall("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)


def _pinocchio_text(root: ET.Element) -> str:
    """The URDF for Pinocchio: continuous joints as revolute ones without position limits, so
    that every joint has one coordinate."""
    root = copy.deepcopy(root)
    for joint in root.findall("joint"):
        if joint.get("type") != "continuous":
            continue
        joint.set("type", "revolute")
        limit = joint.find("limit")
        if limit is None:
            limit = ET.SubElement(joint, "limit", effort="0", velocity="0")
        limit.set("lower", repr(-_UNLIMITED_POSITION))
        limit.set("upper", repr(_UNLIMITED_POSITION))
    return ET.tostring(root, encoding="unicode")


def _scale_links(root: ET.Element, mass_scale: float, per_link: Mapping[str, float]) -> None:
    """Multiply each link's mass and inertia tensor by its factor (in place)."""
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        factor = per_link.get(link.get("name"), mass_scale)
        mass = inertial.find("mass")
        if mass is not None and mass.get("value") is not None:
            mass.set("value", repr(float(mass.get("value")) * factor))
        inertia = inertial.find("inertia")
        if inertia is not None:
            for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                if inertia.get(key) is not None:
                    inertia.set(key, repr(float(inertia.get(key)) * factor))


def _positive_factor(value: float, what: str) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{what} is {value!r}; it must be a finite number > 0")
    return value


class _UrdfJoints:
    """The URDF's joints by name, its movable ones in tree order and its robot's name; refuses
    floating and planar joints and a URDF without a movable joint."""

    def __init__(self, root: ET.Element):
        self.robot = root.get("name", "")
        self.by_name = {joint.name: joint for joint in map(_Joint, root.findall("joint"))}
        self.movable = [name for name, joint in self.by_name.items() if joint.type in MOVABLE_TYPES]
        for joint in self.by_name.values():
            if joint.type in ("floating", "planar"):
                raise _fail(f"joint {joint.name!r} of URDF robot {self.robot!r} is {joint.type}; only revolute,"
                            " continuous, prismatic and fixed joints are supported")
        if not self.movable:
            raise _fail(f"URDF robot {self.robot!r} has no revolute, continuous or prismatic joint")
        self.followers = {name: self.by_name[name].mimics for name in self.movable if self.by_name[name].mimics}

    def check_movable(self, name: str, role: str) -> None:
        """UrdfError unless ``name`` (given as a ``role`` joint) is a movable joint of the URDF."""
        if name in self.movable:
            return
        if name in self.by_name:
            raise _fail(f"{role} joint {name!r} is a {self.by_name[name].type} joint of URDF robot {self.robot!r},"
                        " not a movable one")
        raise _fail(f"{role} joint {name!r} is not in URDF robot {self.robot!r} (its movable joints:"
                    f" {', '.join(self.movable)})")


def _controlled_joints(joints: _UrdfJoints, controlled_joints: Sequence[str] | None) -> list[str]:
    """The joints the controller drives: ``controlled_joints`` checked (movable, each once), or by
    default every movable joint outside a mimic pair; a mimic joint and the joint it mimics are
    never controlled."""
    robot = joints.robot
    if controlled_joints is None:
        mimic_group = set(joints.followers) | set(joints.followers.values())
        controlled = [name for name in joints.movable if name not in mimic_group]
    else:
        if isinstance(controlled_joints, str):
            raise TypeError("controlled_joints must be a sequence of joint names, not one string")
        controlled = list(controlled_joints)
        for name in controlled:
            joints.check_movable(name, "controlled")
        duplicates = sorted({name for name in controlled if controlled.count(name) > 1})
        if duplicates:
            raise _fail(f"controlled_joints names {', '.join(map(repr, duplicates))} more than once")
    if not controlled:
        raise _fail(f"no joint of URDF robot {robot!r} is controlled")
    for follower, leader in joints.followers.items():
        if leader not in joints.by_name:
            raise _fail(f"joint {follower!r} mimics {leader!r}, which is not in URDF robot {robot!r}")
        if follower in controlled:
            raise _fail(f"joint {follower!r} mimics {leader!r}: a mimic joint cannot be controlled;"
                        " leave it out of controlled_joints (it is then locked)")
        if leader in controlled:
            raise _fail(f"joint {leader!r} is mimicked by {follower!r}: control neither or lock both"
                        " (leave both out of controlled_joints)")
    return controlled


def _locked_positions(joints: _UrdfJoints, controlled: list[str],
                      fixed_positions: Mapping[str, float] | None) -> tuple[dict[str, float], dict[str, float]]:
    """(the given fixed positions, checked; where every movable joint that is not controlled is
    locked): its given position, else multiplier * q + offset of the joint it mimics, else 0, each
    within the joint's limits."""
    given = dict(fixed_positions or {})
    for name, value in given.items():
        joints.check_movable(name, "fixed_positions")
        if name in controlled:
            raise _fail(f"joint {name!r} is both controlled and in fixed_positions")
        if not math.isfinite(float(value)):
            raise _fail(f"fixed_positions[{name!r}] is {value!r}; it must be finite")
    locked: dict[str, float] = {}

    def lock_position(name: str) -> float:
        if name not in locked:
            joint = joints.by_name[name]
            if name in given:
                locked[name] = float(given[name])
            elif joint.mimics is not None:
                locked[name] = joint.multiplier * lock_position(joint.mimics) + joint.offset
            else:
                locked[name] = 0.0
            if joint.lower is not None and not joint.lower <= locked[name] <= joint.upper:
                raise _fail(f"joint {name!r} would be locked at {locked[name]!r}, outside its limits"
                            f" [{joint.lower!r}, {joint.upper!r}]: give its position in fixed_positions")
        return locked[name]

    for name in joints.movable:
        if name not in controlled:
            lock_position(name)
    return given, locked


def _reduced_model(root: ET.Element, robot: str, locked: Mapping[str, float], controlled: list[str]) -> pinocchio.Model:
    """Pinocchio's model of the URDF with the ``locked`` joints locked at their positions
    (``pinocchio.buildReducedModel``): the controlled joints remain."""
    try:
        full = pinocchio.buildModelFromXML(_pinocchio_text(root))
    except (ValueError, RuntimeError) as error:
        raise _fail(f"Pinocchio cannot build URDF robot {robot!r}: {error}") from None
    if full.nq != full.nv:
        raise _fail(f"URDF robot {robot!r} has a joint with more coordinates than velocities")
    reference = pinocchio.neutral(full)
    for name, value in locked.items():
        reference[full.joints[full.getJointId(name)].idx_q] = value
    lock_ids = [full.getJointId(name) for name in locked]
    model = pinocchio.buildReducedModel(full, lock_ids, reference) if lock_ids else full
    names = tuple(model.names[1:])
    if sorted(names) != sorted(controlled):
        raise _fail(f"Pinocchio's reduced model of {robot!r} has joints {names}, expected {controlled}")
    return model


def _effort_limits(model: pinocchio.Model, joints: _UrdfJoints) -> np.ndarray:
    """tau_max per joint of ``model`` (eq 11): the URDF's ``<limit effort>``, which must be > 0; inf
    for a continuous joint without one."""
    effort = model.effortLimit.copy()
    for i, name in enumerate(model.names[1:]):
        declared = joints.by_name[name].effort
        if declared is None and joints.by_name[name].type == "continuous":
            effort[i] = math.inf
        elif declared is None:
            raise _fail(f"joint {name!r} has no <limit effort=...>: tau_max is unknown")
        elif not declared > 0.0:
            raise _fail(f"joint {name!r} has effort limit {declared!r}; tau_max must be > 0"
                        " (fix the URDF's <limit effort>)")
    return effort


def _per_joint(values, names: Sequence[str], what: str) -> np.ndarray:
    """``values`` (one number, or one per joint of ``names``) as a finite float64 vector."""
    n = len(names)
    if np.ndim(values) == 0:
        vector = np.full(n, float(values))
    else:
        vector = np.array(values, dtype=np.float64)
    if vector.shape != (n,) or not np.isfinite(vector).all():
        raise ValueError(f"{what} {values!r} must be one finite value or one per joint {list(names)}")
    return vector


def _gravity_vector(gravity: Sequence[float]) -> np.ndarray:
    """The world's gravity [m/s^2] as a finite float64 3-vector."""
    vector = np.asarray(gravity, dtype=np.float64).copy()
    if vector.shape != (3,) or not np.isfinite(vector).all():
        raise ValueError(f"gravity {gravity!r} must be a finite 3-vector [m/s^2]")
    return vector


class UrdfArm:
    """An n-joint arm from a URDF: M, C, G of eq 16 (Pinocchio), friction, forward dynamics.

    Build with :meth:`from_urdf`; :meth:`scaled` gives the true arm. Vectors are in
    :attr:`joint_names` order (the URDF's tree order), in rad or m, rad/s or m/s, N m or N.

    Attributes: ``model`` (the reduced ``pinocchio.Model``), ``joint_names``, ``effort_limit``
    (tau_max per joint), ``locked_positions`` (the locked joints and their positions),
    ``armature`` (J_i per joint), ``viscous`` and ``coulomb`` (the friction of
    :meth:`friction_torque`), ``gravity`` (m/s^2, world frame), ``mass_scale`` (per URDF link,
    relative to the URDF), ``urdf`` (the URDF text the model was built from, meshes dropped and
    masses scaled: what :mod:`fts_control.simulation.urdf_mujoco` loads).
    """

    def __init__(self, *args, **kwargs):
        raise TypeError("build a UrdfArm with UrdfArm.from_urdf(...)")

    # ---- construction ------------------------------------------------------------------------
    @classmethod
    def from_urdf(cls, source: UrdfSource, controlled_joints: Sequence[str] | None = None,
                  fixed_positions: Mapping[str, float] | None = None, *,
                  armature: float | Sequence[float] = 0.0,
                  gravity: Sequence[float] = DEFAULT_GRAVITY) -> UrdfArm:
        """The nominal arm of a URDF (text starting with '<', or a path).

        controlled_joints: the joints the controller drives (default: every revolute, continuous
        and prismatic joint except mimic joints and the joints they mimic); any order,
        :attr:`joint_names` is the URDF's. fixed_positions: where the other movable joints are
        locked [rad or m] (default 0, or multiplier * q + offset for a mimic joint); armature:
        rotor inertia J_i added to M_ii [kg m^2], one value or one per controlled joint; gravity:
        the world's gravity vector [m/s^2].

        Raises UrdfError for text that is not XML or not a URDF, a URDF without movable joints,
        a joint name not in it, a controlled mimic (or mimicked) joint, a floating or planar
        joint, a locked position outside the joint's limits, or a controlled joint whose effort
        limit is not > 0.
        """
        root = _parse(read_urdf(source))
        _drop_meshes(root)
        return cls._build(root, controlled_joints, fixed_positions, armature, gravity,
                          scale={}, viscous=0.0, coulomb=0.0)

    @classmethod
    def _build(cls, root, controlled_joints, fixed_positions, armature, gravity, scale,
               viscous, coulomb) -> UrdfArm:
        """The arm of ``root`` (meshes dropped; each link's mass and inertia already ``scale`` times
        the URDF's): its joints read and selected, the others locked, Pinocchio's reduced model
        with tau_max, then armature, gravity and friction."""
        joints = _UrdfJoints(root)
        controlled = _controlled_joints(joints, controlled_joints)
        given, locked = _locked_positions(joints, controlled, fixed_positions)
        model = _reduced_model(root, joints.robot, locked, controlled)
        names = tuple(model.names[1:])
        effort = _effort_limits(model, joints)

        arm = object.__new__(cls)
        arm.model = model
        arm.data = model.createData()
        arm.joint_names = names
        arm.joint_types = tuple(joints.by_name[name].type for name in names)
        arm.effort_limit = effort
        arm.locked_positions = dict(locked)
        arm.link_names = tuple(link.get("name") for link in root.findall("link"))
        arm.mass_scale = {name: scale.get(name, 1.0) for name in arm.link_names}
        arm.armature = _per_joint(armature, names, "armature")
        if np.any(arm.armature < 0.0):
            raise ValueError(f"armature {arm.armature.tolist()} must be >= 0")
        model.armature[:] = arm.armature
        arm.gravity = _gravity_vector(gravity)
        model.gravity = pinocchio.Motion(arm.gravity, np.zeros(3))
        arm.viscous = _per_joint(viscous, names, "viscous")
        arm.coulomb = _per_joint(coulomb, names, "coulomb")
        if np.any(arm.viscous < 0.0) or np.any(arm.coulomb < 0.0):
            raise ValueError("friction coefficients must be >= 0")
        arm._frictional = bool(np.any(arm.viscous > 0.0) or np.any(arm.coulomb > 0.0))
        arm.urdf = ET.tostring(root, encoding="unicode")
        arm._root = root
        arm._selection = (list(controlled), dict(given))
        return arm

    def scaled(self, mass_scale: float = DEFAULT_MASS_SCALE, per_link: Mapping[str, float] | None = None, *,
               viscous: float | Sequence[float] = 0.0, coulomb: float | Sequence[float] = 0.0) -> UrdfArm:
        """The true arm: every link's mass and inertia tensor times ``mass_scale`` (links named in
        ``per_link`` by their own factor), the armature times ``mass_scale`` (relative to this
        arm), and the friction of :meth:`friction_torque` (viscous [N m s/rad or N s/m], coulomb
        [N m or N]; one value or one per joint, replacing this arm's). Same joints, locked
        positions and gravity. With ``per_link`` None, M, C and G are exactly ``mass_scale``
        times this arm's. Raises UrdfError for a link name not
        in the URDF, ValueError for a factor that is not > 0."""
        mass_scale = _positive_factor(mass_scale, "mass_scale")
        factors = {}
        for name, factor in (per_link or {}).items():
            if name not in self.link_names:
                raise _fail(f"per_link names link {name!r}, which is not in the URDF (its links:"
                            f" {', '.join(self.link_names)})")
            factors[name] = _positive_factor(factor, f"per_link[{name!r}]")
        root = copy.deepcopy(self._root)
        _scale_links(root, mass_scale, factors)
        controlled, given = self._selection
        total = {name: self.mass_scale[name] * factors.get(name, mass_scale) for name in self.link_names}
        return type(self)._build(root, controlled, given, self.armature * mass_scale, self.gravity,
                                 scale=total, viscous=viscous, coulomb=coulomb)

    def copy(self) -> UrdfArm:
        """The same arm with its own ``pinocchio.Data`` (the model is shared and never written):
        for a second user of the arm, e.g. the controller beside the observer."""
        arm = copy.copy(self)
        arm.data = self.model.createData()
        return arm

    # ---- the model of eq 16 --------------------------------------------------------------------
    @property
    def n(self) -> int:
        """The number of controlled joints."""
        return self.model.nv

    @property
    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) position limits per joint [rad or m] from the URDF; -inf, inf for a
        continuous joint."""
        lower = np.array(self.model.lowerPositionLimit, dtype=np.float64)
        upper = np.array(self.model.upperPositionLimit, dtype=np.float64)
        free = np.array([kind == "continuous" for kind in self.joint_types])
        lower[free], upper[free] = -math.inf, math.inf
        return lower, upper

    @property
    def velocity_limits(self) -> np.ndarray:
        """|dq| limit per joint [rad/s or m/s] from the URDF's ``<limit velocity>``; inf where it
        gives none (or 0)."""
        limit = np.array(self.model.velocityLimit, dtype=np.float64)
        limit[~(limit > 0.0)] = math.inf
        return limit

    def joint_vector(self, values, what: str) -> np.ndarray:
        """``values`` as a float64 vector of one value per joint; ValueError naming ``what`` if not."""
        vector = np.asarray(values, dtype=np.float64)
        if vector.shape != (self.model.nv,):
            raise ValueError(f"{what} has shape {vector.shape}, expected ({self.model.nv},): one value per"
                             f" joint {list(self.joint_names)}")
        return vector

    def terms(self, q, dq) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """M(q) (CRBA, symmetric, n x n), C(q, dq) (Pinocchio's, with Mdot - 2C skew-symmetric,
        n x n) and G(q) (n) of eq 16, without friction."""
        q, dq = self.joint_vector(q, "q"), self.joint_vector(dq, "dq")
        model, data = self.model, self.data
        inertia = pinocchio.crba(model, data, q)
        inertia = 0.5 * (inertia + inertia.T)
        coriolis = pinocchio.computeCoriolisMatrix(model, data, q, dq).copy()
        gravity = pinocchio.computeGeneralizedGravity(model, data, q).copy()
        return inertia, coriolis, gravity

    def mass_matrix(self, q) -> np.ndarray:
        """M(q), symmetric, n x n [kg m^2]."""
        inertia = pinocchio.crba(self.model, self.data, self.joint_vector(q, "q"))
        return 0.5 * (inertia + inertia.T)

    def bias_forces(self, q, dq) -> np.ndarray:
        """C(q, dq) dq + G(q) [N m], by RNEA at zero acceleration (without friction)."""
        return pinocchio.nonLinearEffects(self.model, self.data, self.joint_vector(q, "q"),
                                          self.joint_vector(dq, "dq")).copy()

    def friction_torque(self, dq) -> np.ndarray:
        """tau_f = viscous * dq + coulomb * sign(dq) [N m], per joint: the friction the true arm
        has and the nominal model does not (M ddq + C dq + G + tau_f = tau)."""
        dq = self.joint_vector(dq, "dq")
        return self.viscous * dq + self.coulomb * np.sign(dq)

    def gravity_torque(self, q) -> np.ndarray:
        """G(q) [N m] of eq 16 (RNEA at rest)."""
        return pinocchio.computeGeneralizedGravity(self.model, self.data, self.joint_vector(q, "q")).copy()

    def aba(self, q: np.ndarray, dq: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """ddq = M^-1 (torque - C dq - G) by ABA, without friction and without checks: q, dq and
        torque must be float64 vectors of n (for an integrator's inner loop)."""
        return pinocchio.aba(self.model, self.data, q, dq, torque)

    def forward_dynamics(self, q, dq, torque) -> np.ndarray:
        """ddq = M^-1 (tau - tau_f(dq) - C dq - G) (eq 16 with friction), by ABA."""
        q, dq = self.joint_vector(q, "q"), self.joint_vector(dq, "dq")
        torque = self.joint_vector(torque, "torque")
        if self._frictional:
            torque = torque - (self.viscous * dq + self.coulomb * np.sign(dq))
        return pinocchio.aba(self.model, self.data, q, dq, torque).copy()

    def __repr__(self) -> str:
        return (f"UrdfArm({self.model.name!r}, joints={list(self.joint_names)}, "
                f"locked={self.locked_positions})")
