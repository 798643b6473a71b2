"""Any arm from its URDF: Pinocchio's M, C, G against eq 53, Property 2.3.2 and MuJoCo.

Tolerances (each relative to max(|expected|, 1) in the term's unit):

* eq 53 from a generated URDF: 1e-12 (measured: 1e-14);
* Mdot - 2C skew-symmetric, Mdot by a 4th-order central difference of CRBA along dq with step
  3e-4 s: 1e-9 (measured: 1e-11, the difference's truncation and rounding);
* MuJoCo's M and C dq + G against Pinocchio's: 1e-10 (measured: 4e-15);
* UrdfPlant against MuJoCo, both RK4 at h = 0.25 ms, 0.1 s from a random state under a held,
  partly saturated torque: 1e-10 rad and rad/s, absolute (measured: 1e-12, at up to 190 rad/s).
"""

from __future__ import annotations

import math
import sysconfig
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from fts_control.core.models import manipulator_terms
from fts_control.core.parameters import build
from fts_control.core.urdf_model import UrdfArm, UrdfError
from fts_control.simulation.urdf_mujoco import UrdfMujocoArm
from fts_control.core.components import UrdfPlant

ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
UR5 = ROBOTS / "ur_description" / "urdf" / "ur5_robot.urdf"
PANDA = ROBOTS / "panda_description" / "urdf" / "panda.urdf"
PANDA_ARM = [f"panda_joint{i}" for i in range(1, 8)]

EQ53_RTOL = 1e-12
SKEW_RTOL = 1e-9
SKEW_STEP = 3e-4  # s, the finite difference's step along dq
MUJOCO_RTOL = 1e-10
STATE_TOL = 1e-10  # rad, rad/s after HORIZON
HORIZON = 0.1  # s
PERIOD, SUBSTEPS = 0.001, 4  # s; RK4 steps per period


def close(actual, expected, rtol: float) -> bool:
    return bool(np.all(np.abs(np.asarray(actual) - expected) <= rtol * max(np.abs(expected).max(), 1.0)))


def random_states(arm: UrdfArm, count: int, seed: int, speed: float = 3.0):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield rng.uniform(-math.pi, math.pi, arm.n), rng.uniform(-speed, speed, arm.n)


def two_link_urdf(config) -> str:
    """Eq 53's arm as a URDF: point masses m_i at r_i (zero rotational inertia), hinges about -y so
    that q_1 is measured from the horizontal x axis with gravity along -z; tau_max as effort."""
    m1, m2, r1, r2 = (float(p) for p in config.model.params[:4])
    limit = [float(value) for value in config.torque_limit]
    names = config.joint_names

    def link(name, mass, x):
        return (f'<link name="{name}"><inertial><origin xyz="{x!r} 0 0"/><mass value="{mass!r}"/>'
                '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>')

    def joint(name, parent, child, x, effort):
        return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
                f'<origin xyz="{x!r} 0 0"/><axis xyz="0 -1 0"/>'
                f'<limit effort="{effort!r}" lower="-10" upper="10" velocity="10"/></joint>')

    return (f'<robot name="two_link"><link name="base"/>{link("link1", m1, r1)}{link("link2", m2, r2)}'
            f'{joint(names[0], "base", "link1", 0.0, limit[0])}{joint(names[1], "link1", "link2", r1, limit[1])}'
            '</robot>')


def two_link_arm(config) -> UrdfArm:
    """The URDF holds no rotor inertia: eq 53's J_i (added to M_ii only) is each joint's armature."""
    j1, j2, g = (float(p) for p in config.model.params[4:])
    return UrdfArm.from_urdf(two_link_urdf(config), armature=[j1, j2], gravity=(0.0, 0.0, -g))


def declared_efforts(path: Path, joints) -> list[float]:
    root = ET.parse(path).getroot()
    efforts = {j.get("name"): float(j.find("limit").get("effort")) for j in root.findall("joint")
               if j.find("limit") is not None}
    return [efforts[name] for name in joints]


@pytest.fixture(scope="module")
def ur5() -> UrdfArm:
    return UrdfArm.from_urdf(UR5)


@pytest.fixture(scope="module")
def panda() -> UrdfArm:
    return UrdfArm.from_urdf(PANDA, PANDA_ARM)


# ---- (a) eq 53 -------------------------------------------------------------------------------

def test_pinocchio_m_c_g_of_a_two_link_urdf_equal_eq_53_at_100_random_states():
    config = build({})
    arm = two_link_arm(config)
    assert arm.joint_names == config.joint_names
    for q, dq in random_states(arm, 100, seed=53, speed=10.0):
        inertia, coriolis, gravity = arm.terms(q, dq)
        expected_m, expected_c, expected_g = manipulator_terms(config.model, q, dq)
        assert close(inertia, expected_m, EQ53_RTOL), (q, inertia, expected_m)
        assert close(coriolis @ dq, expected_c @ dq, EQ53_RTOL), (q, dq)
        assert close(gravity, expected_g, EQ53_RTOL), (q, gravity, expected_g)
        # for two links Pinocchio's C is the Christoffel C of eq 53 itself
        assert close(coriolis, expected_c, EQ53_RTOL), (q, dq, coriolis, expected_c)


def test_two_link_forward_dynamics_by_aba_equal_eq_16():
    config = build({})
    arm = two_link_arm(config)
    rng = np.random.default_rng(16)
    for q, dq in random_states(arm, 20, seed=16, speed=10.0):
        torque = rng.uniform(-200.0, 200.0, 2)
        inertia, coriolis, gravity = manipulator_terms(config.model, q, dq)
        expected = np.linalg.solve(inertia, torque - coriolis @ dq - gravity)
        assert close(arm.forward_dynamics(q, dq, torque), expected, EQ53_RTOL)


# ---- (b) Property 2.3.2 ----------------------------------------------------------------------

def mass_matrix_rate(arm: UrdfArm, q, dq) -> np.ndarray:
    """dM/dt = dM/dq . dq by a 4th-order central difference of CRBA along dq."""
    h = SKEW_STEP

    def at(k):
        return arm.mass_matrix(q + k * h * dq)

    return (-at(2) + 8.0 * at(1) - 8.0 * at(-1) + at(-2)) / (12.0 * h)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_mdot_minus_2c_is_skew_symmetric_at_50_random_states(name, request):
    arm = request.getfixturevalue(name)
    assert arm.n == {"ur5": 6, "panda": 7}[name]
    for q, dq in random_states(arm, 50, seed=232):
        _, coriolis, _ = arm.terms(q, dq)
        rate = mass_matrix_rate(arm, q, dq)
        assert np.abs(rate).max() > 0.1  # the claim is not about a constant M
        residual = rate - 2.0 * coriolis
        assert close(residual + residual.T, np.zeros_like(residual), SKEW_RTOL * max(np.abs(rate).max(), 1.0))


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_c_dq_plus_g_is_rnea_and_aba_inverts_it(name, request):
    arm = request.getfixturevalue(name)
    rng = np.random.default_rng(3)
    for q, dq in random_states(arm, 10, seed=4):
        inertia, coriolis, gravity = arm.terms(q, dq)
        assert np.array_equal(inertia, inertia.T)
        assert close(coriolis @ dq + gravity, arm.bias_forces(q, dq), 1e-12)
        torque = rng.uniform(-10.0, 10.0, arm.n)
        expected = np.linalg.solve(inertia, torque - coriolis @ dq - gravity)
        assert close(arm.forward_dynamics(q, dq, torque), expected, 1e-10)


# ---- (c) the effort limits are tau_max ------------------------------------------------------

@pytest.mark.parametrize("name, path, joints", [("ur5", UR5, None), ("panda", PANDA, PANDA_ARM)])
def test_the_urdf_effort_limits_reach_tau_max(name, path, joints, request):
    arm = request.getfixturevalue(name)
    declared = declared_efforts(path, arm.joint_names)
    assert arm.effort_limit.tolist() == declared
    plant = UrdfPlant(arm, PERIOD, SUBSTEPS)
    assert plant.torque_limit.tolist() == declared
    plant.apply(np.full(arm.n, 1e6) * (-1.0) ** np.arange(arm.n))
    assert plant.applied_torque.tolist() == (np.array(declared) * (-1.0) ** np.arange(arm.n)).tolist()
    mujoco_arm = UrdfMujocoArm(arm, PERIOD / SUBSTEPS)
    assert mujoco_arm.model.actuator_ctrlrange.tolist() == [[-e, e] for e in declared]


def test_the_two_link_urdf_carries_the_configured_tau_max():
    config = build({"tau_max": [120.0, 45.0]})
    assert two_link_arm(config).effort_limit.tolist() == [120.0, 45.0]


# ---- (d) MuJoCo agrees --------------------------------------------------------------------------

def mujoco_cases():
    yield "ur5", lambda: UrdfArm.from_urdf(UR5)
    yield "panda", lambda: UrdfArm.from_urdf(PANDA, PANDA_ARM)
    # true arms, and locked joints away from zero (the locked bodies must sit where Pinocchio puts them)
    yield "ur5 scaled, wrist locked", lambda: UrdfArm.from_urdf(
        UR5, UR5_FIRST_FOUR, {"wrist_2_joint": 0.7, "wrist_3_joint": -1.2}, armature=0.2,
    ).scaled(1.1, {"forearm_link": 1.3}, viscous=0.4)
    yield "panda scaled, fingers open", lambda: UrdfArm.from_urdf(
        PANDA, PANDA_ARM, {"panda_finger_joint1": 0.03}).scaled()


UR5_FIRST_FOUR = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint"]


@pytest.mark.parametrize("label, make", list(mujoco_cases()), ids=[label for label, _ in mujoco_cases()])
def test_mujoco_mass_matrix_and_bias_forces_equal_pinocchio_at_20_random_states(label, make):
    arm = make()
    mujoco_arm = UrdfMujocoArm(arm, PERIOD / SUBSTEPS)
    assert mujoco_arm.joint_names == arm.joint_names
    for q, dq in random_states(arm, 20, seed=10):
        mujoco_arm.set_state(q, dq)
        inertia, coriolis, gravity = arm.terms(q, dq)
        assert close(mujoco_arm.mass_matrix(), inertia, MUJOCO_RTOL), (label, q)
        assert close(mujoco_arm.bias_forces(), coriolis @ dq + gravity, MUJOCO_RTOL), (label, q, dq)


# ---- (e) a wrong URDF is refused in one line ------------------------------------------------------

def refused(*args, **kwargs) -> str:
    with pytest.raises(UrdfError) as caught:
        UrdfArm.from_urdf(*args, **kwargs)
    message = str(caught.value)
    assert "\n" not in message and message
    return message


def test_bad_xml_is_refused():
    assert "not well-formed XML" in refused('<robot name="x"><link name="a"></robot>')
    assert "<launch>" in refused("<launch/>")


def test_a_missing_file_is_refused_with_its_name():
    assert "no_such_arm.urdf" in refused("/nonexistent/no_such_arm.urdf")


def test_a_urdf_without_joints_is_refused():
    assert "no revolute, continuous or prismatic joint" in refused('<robot name="lonely"><link name="a"/></robot>')


def test_a_joint_name_not_in_the_urdf_is_refused_with_the_joints_it_has():
    message = refused(UR5, ["shoulder_pan_joint", "elbow"])
    assert "'elbow'" in message and "elbow_joint" in message
    assert "'ee_fixed_joint' is a fixed joint" in refused(UR5, ["ee_fixed_joint"])
    assert "'wrist_9_joint' is not in URDF robot 'ur5'" in refused(UR5, UR5_FIRST_FOUR, {"wrist_9_joint": 0.0})


def test_mimic_joints_are_locked_or_refused():
    assert UrdfArm.from_urdf(PANDA).joint_names == tuple(PANDA_ARM)  # the default locks the fingers
    assert "mimics 'panda_finger_joint1'" in refused(PANDA, [*PANDA_ARM, "panda_finger_joint2"])
    assert "is mimicked by 'panda_finger_joint2'" in refused(PANDA, [*PANDA_ARM, "panda_finger_joint1"])
    arm = UrdfArm.from_urdf(PANDA, PANDA_ARM, {"panda_finger_joint1": 0.02})
    assert arm.locked_positions == {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}


def test_a_lock_outside_the_joint_limits_and_a_floating_joint_are_refused():
    assert "outside its limits" in refused(PANDA, PANDA_ARM[:3])  # panda_joint4 <= -0.0698 rad
    floating = UR5.read_text().replace('name="shoulder_pan_joint" type="revolute"',
                                       'name="shoulder_pan_joint" type="floating"')
    assert "'shoulder_pan_joint' of URDF robot 'ur5' is floating" in refused(floating)


def test_a_continuous_joint_has_one_coordinate_and_no_torque_limit_without_a_limit():
    urdf = two_link_urdf(build({})).replace('type="revolute"', 'type="continuous"', 1)
    urdf = urdf.replace('<limit effort="200.0" lower="-10" upper="10" velocity="10"/>', "", 1)
    arm = UrdfArm.from_urdf(urdf)
    assert arm.model.nq == 2 and arm.joint_types == ("continuous", "revolute")
    assert arm.effort_limit.tolist() == [math.inf, 200.0]


def test_text_and_path_give_the_same_arm_in_the_urdf_joint_order(ur5):
    from_text = UrdfArm.from_urdf(UR5.read_text(), list(reversed(ur5.joint_names)))
    assert from_text.joint_names == ur5.joint_names
    q, dq = next(random_states(ur5, 1, seed=1))
    for mine, theirs in zip(from_text.terms(q, dq), ur5.terms(q, dq)):
        assert np.array_equal(mine, theirs)


# ---- the true arm (Section 5) -----------------------------------------------------------------

def test_the_scaled_arm_has_1_1_times_m_c_and_g(panda):
    true = panda.scaled()
    for q, dq in random_states(panda, 5, seed=5):
        for nominal_term, true_term in zip(panda.terms(q, dq), true.terms(q, dq)):
            assert close(true_term, 1.1 * nominal_term, 1e-13)


def test_per_link_scaling_changes_only_that_link(ur5):
    import pinocchio

    true = ur5.scaled(1.0, {"forearm_link": 2.0})
    assert pinocchio.computeTotalMass(true.model) == pytest.approx(pinocchio.computeTotalMass(ur5.model) + 2.275,
                                                                  abs=1e-12)
    with pytest.raises(UrdfError, match="'forearm'"):
        ur5.scaled(1.1, {"forearm": 2.0})


def test_friction_is_in_the_true_arm_dynamics_only(ur5):
    true = ur5.scaled(1.0, viscous=0.5, coulomb=np.arange(6.0))
    for q, dq in random_states(ur5, 5, seed=6):
        torque = np.linspace(-20.0, 20.0, 6)
        friction = 0.5 * dq + np.arange(6.0) * np.sign(dq)
        assert np.array_equal(true.friction_torque(dq), friction)
        assert np.array_equal(ur5.friction_torque(dq), np.zeros(6))
        assert close(true.forward_dynamics(q, dq, torque), ur5.forward_dynamics(q, dq, torque - friction), 1e-12)
        assert all(np.array_equal(a, b) for a, b in zip(true.terms(q, dq), ur5.terms(q, dq)))


# ---- (f) the plant against MuJoCo -----------------------------------------------------------------

@pytest.mark.parametrize("label, make", list(mujoco_cases()), ids=[label for label, _ in mujoco_cases()])
def test_urdf_plant_rk4_agrees_with_mujoco_over_0_1_s_from_a_random_state(label, make):
    arm = make()
    q, dq = next(random_states(arm, 1, seed=61))
    command = np.random.default_rng(62).uniform(-2.0, 2.0, arm.n) * arm.effort_limit  # partly saturated
    plant = UrdfPlant(arm, PERIOD, SUBSTEPS, position=q, velocity=dq)
    mujoco_arm = UrdfMujocoArm(arm, PERIOD / SUBSTEPS)
    mujoco_arm.set_state(q, dq)
    periods = round(HORIZON / PERIOD)
    for _ in range(periods):
        plant.apply(command)
    mujoco_arm.step(command, periods * SUBSTEPS)
    assert np.abs(plant.position - q).max() > 0.05  # it moved
    assert np.abs(plant.position - mujoco_arm.position).max() <= STATE_TOL, label
    assert np.abs(plant.velocity - mujoco_arm.velocity).max() <= STATE_TOL, label


def test_urdf_plant_is_deterministic_and_adds_the_disturbance(ur5):
    q, dq = next(random_states(ur5, 1, seed=7))

    def run(disturbance=None):
        plant = UrdfPlant(ur5, PERIOD, SUBSTEPS, position=q, velocity=dq, disturbance=disturbance)
        for _ in range(10):
            plant.apply(np.ones(6))
        return plant.position, plant.velocity

    first, second = run(), run()
    assert all(np.array_equal(a, b) for a, b in zip(first, second))
    constant = run(lambda t: np.full(6, 2.0))
    shifted = UrdfPlant(ur5, PERIOD, SUBSTEPS, position=q, velocity=dq)
    for _ in range(10):
        shifted.apply(np.full(6, 3.0))
    assert np.allclose(constant[0], shifted.position, rtol=0.0, atol=1e-14)


def test_urdf_plant_steps_classical_rk4_with_tau_d_at_each_stage_time_bit_for_bit(ur5):
    """RK4 of forward_dynamics (friction included) under the held torque plus tau_d at each
    stage's time, written out in numpy: the plant's compiled stages give the same bits."""
    true = ur5.scaled(1.1, viscous=0.5, coulomb=1.0)
    q, dq = next(random_states(true, 1, seed=8))
    applied = np.random.default_rng(9).uniform(-20.0, 20.0, 6)

    def disturbance(t):
        return 1.0 + 0.5 * np.sin(2.0 * np.pi * np.arange(1, 7) * t)

    t, interval, substeps = 0.37, 0.003, 3
    plant = UrdfPlant(true, interval, substeps, disturbance=disturbance)
    expected_q, expected_dq = q, dq
    h = interval / substeps
    for i in range(substeps):
        start = t + i * h

        def slope(time, position, velocity):
            return true.forward_dynamics(position, velocity, applied + disturbance(time))

        v0, a0 = expected_dq, slope(start, expected_q, expected_dq)
        v1 = expected_dq + 0.5 * h * a0
        a1 = slope(start + 0.5 * h, expected_q + 0.5 * h * v0, v1)
        v2 = expected_dq + 0.5 * h * a1
        a2 = slope(start + 0.5 * h, expected_q + 0.5 * h * v1, v2)
        v3 = expected_dq + h * a2
        a3 = slope(start + h, expected_q + h * v2, v3)
        expected_q = expected_q + (h / 6.0) * (v0 + 2.0 * v1 + 2.0 * v2 + v3)
        expected_dq = expected_dq + (h / 6.0) * (a0 + 2.0 * a1 + 2.0 * a2 + a3)
    position, velocity = plant.integrate(t, q, dq, applied)
    assert np.array_equal(position, expected_q) and np.array_equal(velocity, expected_dq)
