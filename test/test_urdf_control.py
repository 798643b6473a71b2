"""Any arm from its URDF under the paper's controller: the shipped UR5 and Panda examples track
every joint within the band under a heavier, frictional true arm, never above the URDF's effort
limits; the node graph equals the in-process loop for a URDF arm; per-joint parameters take one
value or one per joint; a wrong URDF or joint selection is refused in one line; and the eq 53
arm computes exactly what it computed before URDF arms existed.

Tracking claim: from SETTLED_AFTER on, |q_i - q_d,i| <= BAND on every joint for the whole 10 s
run (measured: 0.0012 rad on the UR5, 0.0019 rad on the Panda; both settle within 0.5 s from
0.2 rad off the goal).
"""

from __future__ import annotations

import hashlib
import math
import subprocess
import sys

import numpy as np
import pytest

from fts_control.bringup.run import run_graph
from fts_control.bringup.summary import monitored_trace
from fts_control.config_files import config_directory, scenario_file
from fts_control.core.components import (
    DisturbanceObserver, ManipulatorPlant, SaturatedController, TrajectoryGenerator, scenario_disturbance,
)
from fts_control.core.controllers import controller_step, controller_step_with_terms
from fts_control.core.models import nominal_terms
from fts_control.core.models import nominal_free_acceleration
from fts_control.core.observers import observer_update, observer_update_with_acceleration
from fts_control.core.parameters import ParameterError, build, load_parameter_file
from fts_control.simulation.loop import simulate, simulate_stepwise
from fts_control.simulation.trace import TRACE_NAMES

BAND = 0.01  # rad
SETTLED_AFTER = 1.0  # s
GRAPH_DURATION = 0.3  # s of the lockstep graph run


def example(name: str, **overrides):
    return build(load_parameter_file(config_directory() / f"{name}.yaml") | overrides)


def refused(values) -> str:
    with pytest.raises(ParameterError) as caught:
        build(values)
    message = str(caught.value)
    assert message and "\n" not in message
    return message


@pytest.fixture(scope="module", params=["ur5", "panda"])
def example_run(request):
    config = example(request.param)
    return request.param, config, simulate(config)


# ---- the examples track -------------------------------------------------------------------------

@pytest.mark.slow
def test_each_example_tracks_every_joint_within_0_01_rad_after_1_s(example_run):
    name, config, trace = example_run
    assert not trace.diverged and trace.time.shape[0] == config.steps
    settled = trace.time >= SETTLED_AFTER
    worst = np.abs(trace.error[settled]).max(axis=0)
    assert np.all(worst <= BAND), (name, dict(zip(config.joint_names, worst.round(4))))
    assert np.abs(trace.error[0]).min() >= 0.19  # it starts off the goal, on every joint


def test_each_example_applies_at_most_the_urdf_effort_limits(example_run):
    name, config, trace = example_run
    effort = config.arm.effort_limit
    assert config.torque_limit.tolist() == effort.tolist()  # tau_max is the URDF's
    assert np.all(np.abs(trace.applied_torque) <= effort), name


def test_each_example_moves_every_joint_through_a_useful_range_inside_its_limits(example_run):
    name, config, trace = example_run
    lower, upper = config.arm.position_limits
    travel = trace.desired_position.max(axis=0) - trace.desired_position.min(axis=0)
    assert np.all(travel >= 0.9), (name, travel)
    assert np.all(trace.position >= lower) and np.all(trace.position <= upper), name
    assert np.all(np.abs(trace.desired_velocity) <= config.arm.velocity_limits), name


def test_the_examples_have_the_urdf_joints_and_a_heavier_frictional_true_arm():
    ur5, panda = example("ur5"), example("panda")
    assert ur5.joint_names == ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
                               "wrist_2_joint", "wrist_3_joint")
    assert panda.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert panda.arm.locked_positions == {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
    for config in (ur5, panda):
        q = config.initial_position
        true_inertia, nominal_inertia = config.true_arm.mass_matrix(q), config.arm.mass_matrix(q)
        np.testing.assert_allclose(true_inertia, 1.1 * nominal_inertia, rtol=1e-12, atol=1e-15)
        assert np.all(config.true_arm.viscous > 0) and np.all(config.true_arm.coulomb > 0)
        assert np.all(config.arm.viscous == 0) and np.all(config.arm.coulomb == 0)


# ---- the node graph is the in-process loop ------------------------------------------------------

@pytest.mark.ros
def test_the_lockstep_graph_equals_simulate_for_the_ur5_bit_for_bit(ros_domain_id, tmp_path):
    config = example("ur5", duration=GRAPH_DURATION)
    run = run_graph(config, "lockstep", ros_domain_id, log_dir=tmp_path)
    assert run.ok, run.failures
    trace, reference = monitored_trace(run), simulate(config)
    assert trace.time.shape[0] == config.steps
    for name in ("position", "velocity", "desired_position", "applied_torque", "disturbance_estimate"):
        assert np.array_equal(getattr(trace, name), getattr(reference, name)), name


# ---- the components for a URDF arm ---------------------------------------------------------------

def test_the_gravity_hold_of_a_urdf_arm_is_the_saturated_urdf_gravity():
    config = example("panda", tau_max=[87.0, 20.0, 87.0, 87.0, 12.0, 12.0, 12.0])
    q = config.initial_position
    gravity = config.arm.gravity_torque(q)
    assert abs(gravity[1]) > 20.0  # the hold saturates on joint 2
    hold = SaturatedController(config).safe_command(q, "gravity")
    np.testing.assert_array_equal(hold, np.clip(gravity, -config.torque_limit, config.torque_limit))
    np.testing.assert_array_equal(SaturatedController(config).safe_command(q, "zero"), np.zeros(7))


def test_the_urdf_components_are_deterministic_and_keep_their_own_pinocchio_data():
    config = example("ur5", duration=0.05)
    first, second = simulate_stepwise(config), simulate_stepwise(config)
    for name in TRACE_NAMES:
        assert np.array_equal(getattr(first, name), getattr(second, name)), name
    controller, observer = SaturatedController(config), DisturbanceObserver(config)
    assert controller._arm.data is not observer._arm.data is not config.arm.data


def test_the_true_disturbance_of_a_urdf_arm_is_eq_18():
    config = example("ur5")
    plant = ManipulatorPlant(config)
    rng = np.random.default_rng(18)
    q, dq, torque = config.initial_position, rng.uniform(-1, 1, 6), rng.uniform(-20, 20, 6)
    t = 0.3
    tau_d = 1.0 + 0.5 * math.sin(2 * math.pi * t)  # scenario 3: scenario 1's tau_d on every joint
    np.testing.assert_array_equal(scenario_disturbance(config)(t), np.full(6, tau_d))
    inertia, coriolis, gravity = config.true_arm.terms(q, dq)
    friction = config.true_arm.viscous * dq + config.true_arm.coulomb * np.sign(dq)
    true_acceleration = np.linalg.solve(inertia, torque + tau_d - friction - coriolis @ dq - gravity)
    nominal = np.linalg.solve(*(lambda m, c, g: (m, torque - c @ dq - g))(*config.arm.terms(q, dq)))
    np.testing.assert_allclose(plant.lumped_disturbance(t, q, dq, torque), true_acceleration - nominal,
                               rtol=1e-9, atol=1e-9)


# ---- the kernels with the terms given --------------------------------------------------------------

def test_the_kernels_given_eq_53_terms_compute_exactly_what_the_compiled_model_computes():
    config = build(load_parameter_file(scenario_file(2)))
    rng = np.random.default_rng(41)
    for _ in range(20):
        q, dq, qd, dqd, ddqd, d_hat, eta, torque, dq_next = (rng.uniform(-3, 3, 2) for _ in range(9))
        terms = nominal_terms(config.model, q, dq)
        compiled = controller_step(config.model, config.controller, q, dq, qd, dqd, ddqd, d_hat, eta, 0.001)
        given = controller_step_with_terms(config.controller, *terms, q, dq, qd, dqd, ddqd, d_hat, eta, 0.001)
        assert all(np.array_equal(a, b) for a, b in zip(compiled, given))
        eps3 = rng.uniform(0, 1, 2)
        compiled = observer_update(config.model, config.observer, d_hat, eps3, q, dq, torque, dq_next, 0.001)
        free = nominal_free_acceleration(config.model, q, dq, torque)
        given = observer_update_with_acceleration(config.observer, d_hat, eps3, free, dq, dq_next, 0.001)
        assert all(np.array_equal(a, b) for a, b in zip(compiled, given))


# ---- scenario 3: a sinusoid per joint -----------------------------------------------------------

def test_scenario_3_samples_exact_derivatives_at_any_step_and_time():
    config = example("panda")
    goal, generator = config.goal, TrajectoryGenerator(config)
    for t in (0.0, 0.123, 4.567):
        position, velocity, acceleration = generator.sample_at(t)
        angle = goal.angular_frequency * t + goal.phase
        np.testing.assert_array_equal(position, goal.offset + goal.amplitude * np.sin(angle))
        h = 1e-5
        ahead, behind = generator.sample_at(t + h), generator.sample_at(t - h)
        np.testing.assert_allclose(velocity, (ahead[0] - behind[0]) / (2 * h), atol=1e-8)
        np.testing.assert_allclose(acceleration, (ahead[1] - behind[1]) / (2 * h), atol=1e-7)
    for a, b in zip(generator.sample(1234), generator.sample_at(1234 * config.control_period)):
        assert np.array_equal(a, b)


def test_scenario_3_set_to_scenario_1_tracks_the_eq_53_arm_as_scenario_1_does():
    one = build(load_parameter_file(scenario_file(1)) | {"duration": 2.0})
    three = build(load_parameter_file(scenario_file(1)) | {
        "duration": 2.0, "scenario": 3, "trajectory.amplitude": 1.0, "trajectory.frequency": 3.0 / (2 * math.pi),
        "trajectory.phase": [0.0, math.pi / 2]})
    reference, trace = simulate(one), simulate(three)
    np.testing.assert_allclose(trace.desired_position, reference.desired_position, atol=1e-12)
    np.testing.assert_allclose(trace.position, reference.position, atol=1e-6)


def test_scenarios_1_and_2_are_refused_for_an_arm_of_other_than_2_joints():
    message = refused(load_parameter_file(config_directory() / "ur5.yaml") | {"scenario": 2})
    assert "'scenario' = 2" in message and "use scenario 3" in message


def test_a_goal_or_start_outside_the_urdf_limits_is_refused_naming_the_joint():
    values = load_parameter_file(config_directory() / "panda.yaml")
    assert "'panda_joint4' starts at 0" in refused(values | {"initial_position": 0.0})
    message = refused(values | {"trajectory.amplitude": 2.0, "trajectory.frequency": 0.1})
    assert "'panda_joint2' would move over [-2, 2]" in message and "[-1.7628, 1.7628]" in message
    assert "above its URDF velocity limit 2.175" in refused(values | {"trajectory.frequency": 1.0})


# ---- per-joint parameters ----------------------------------------------------------------------

@pytest.mark.parametrize("value", [7.0, 7, [7.0]])
def test_a_per_joint_parameter_given_one_value_applies_it_to_every_joint(value):
    config = example("ur5", **{"surface.c1": value, "tau_max": [20.0]})
    assert config.values["surface.c1"] == [7.0] * 6
    assert config.controller.surface.c1.tolist() == [7.0] * 6
    assert config.torque_limit.tolist() == [20.0] * 6
    assert build(config.values).values == config.values  # the expanded values validate to themselves


def test_per_joint_defaults_of_the_2_link_arm_expand_to_every_joint_of_a_urdf_arm():
    config = example("ur5")
    assert config.values["compensator.lambda"] == [1.0] * 6  # not in ur5.yaml
    assert config.values["initial_velocity"] == [0.0] * 6
    values = load_parameter_file(config_directory() / "ur5.yaml")
    del values["initial_position"]
    assert build(values).initial_position.tolist() == values["trajectory.offset"]  # q_d(0): the phases are 0


def test_a_per_joint_parameter_of_the_wrong_length_is_refused_with_exit_status_2():
    result = subprocess.run(
        [sys.executable, "-m", "fts_control.cli", "simulate", "--params", str(config_directory() / "ur5.yaml"),
         "--set", "surface.c1=[1.0, 2.0, 3.0]", "--duration", "0.01"],
        capture_output=True, text=True, timeout=300)
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0
    assert "parameter 'surface.c1' has 3 values, expected 6" in result.stderr


# ---- a wrong URDF is refused in one line --------------------------------------------------------

def test_a_controlled_joint_missing_from_the_urdf_is_refused_with_the_joints_it_has():
    message = refused(load_parameter_file(config_directory() / "ur5.yaml")
                      | {"urdf.controlled_joints": ["shoulder_pan_joint", "elbow"]})
    assert "'urdf.controlled_joints'" in message and "'elbow' is not in URDF robot 'ur5'" in message
    assert "elbow_joint" in message


def test_bad_urdf_xml_and_an_unreadable_file_are_refused():
    base = {"model": "urdf", "scenario": 3}
    message = refused(base | {"robot_description": '<robot name="x"><link name="a"></robot>'})
    assert message.startswith("robot_description: the URDF is not well-formed XML")
    assert "'urdf.path'" in refused(base | {"urdf.path": "/nonexistent/arm.urdf"})
    assert "package 'no_such_package'" in refused(base | {"urdf.path": "package://no_such_package/arm.urdf"})
    assert "not both" in refused(base | {"urdf.path": "a.urdf", "robot_description": "<robot/>"})
    assert "needs a URDF" in refused(base)


def test_joint_names_must_be_the_urdf_controlled_joints_in_its_order():
    values = load_parameter_file(config_directory() / "ur5.yaml")
    names = list(example("ur5").joint_names)
    message = refused(values | {"joint_names": [*names[:5], "wrist_9_joint"]})
    assert "'joint_names'" in message and "'wrist_9_joint' is not in URDF robot 'ur5'" in message
    message = refused(values | {"urdf.controlled_joints": names, "joint_names": [*names[:5], "wrist_9_joint"]})
    assert "names 'wrist_9_joint', which is not a controlled joint" in message
    assert "in the URDF's order" in refused(values | {"joint_names": names[::-1]})


def test_robot_description_text_gives_the_arm_that_the_file_gives():
    values = load_parameter_file(config_directory() / "ur5.yaml")
    from_file = build(values)
    text = from_file.arm.urdf
    from_text = build(values | {"urdf.path": "", "robot_description": text})
    assert from_text.joint_names == from_file.joint_names
    q = from_file.initial_position
    for mine, theirs in zip(from_text.arm.terms(q, q), from_file.arm.terms(q, q)):
        assert np.array_equal(mine, theirs)


def test_locks_and_limits_that_do_not_fit_the_urdf_are_refused():
    values = load_parameter_file(config_directory() / "panda.yaml")
    assert "expected 1 (one per entry of 'urdf.fixed_joints')" in refused(
        values | {"urdf.fixed_joints": ["panda_finger_joint1"], "urdf.fixed_positions": [0.01, 0.02]})
    assert "outside its limits" in refused(
        values | {"urdf.fixed_joints": ["panda_finger_joint1"], "urdf.fixed_positions": [0.5]})
    assert "exceeds the URDF's effort limit 12 of joint 'panda_joint5'" in refused(values | {"tau_max": 50.0})
    locked = build(values | {"urdf.fixed_joints": ["panda_finger_joint1"], "urdf.fixed_positions": [0.03]})
    assert locked.arm.locked_positions == {"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.03}


# ---- the eq 53 arm is untouched ---------------------------------------------------------------------

# sha256 over time and every trace array of simulate(), 2 s of each case, in the paper's explicit
# scheme (numba 0.6x, x86-64): the eq 53 arm's loop as URDF arms leave it. A change of numba, NumPy or
# libm, or of the kernels' operations, may move the last bits: then check the runs against the commit
# before and store the new digests.
EQ53_DIGESTS = {
    (1, 1, 0): "f70414fc7fbdb80d8e432d8db108f1dde521e4ea038632e5e7ab01c55f12e4aa",
    (1, 4, 0): "ec786235e9e8414720f0c981c0e508e0afa65d34654625e117404df6007396e3",
    (2, 1, 0): "1e1ed5d77fae00942e8fd2da675228f527064ce8f44d8c635c7fd361381d2f8a",
    (2, 3, 0): "56d472477f545ed9d926a4a504d02a0a5e0f4a50bae139da894cdff41e5f5801",
    (1, 1, 1): "039e00abe4433e6268e89d754532cc08eb0b3f93244a835e45d1dbf07175e8bc",
}


def trace_digest(trace) -> str:
    digest = hashlib.sha256()
    for name in ("time", *TRACE_NAMES):
        digest.update(np.ascontiguousarray(getattr(trace, name)).tobytes())
    return digest.hexdigest()


@pytest.mark.parametrize("scenario, variant, delay", list(EQ53_DIGESTS))
def test_the_eq_53_arm_gives_the_arrays_it_gave_before_urdf_arms(scenario, variant, delay):
    config = build(load_parameter_file(scenario_file(scenario)) | {
        "controller.variant": variant, "controller.estimate_delay": delay, "duration": 2.0,
        "discretization": "explicit"})
    assert config.compiled and config.arm is None
    trace = simulate(config)
    assert trace_digest(trace) == EQ53_DIGESTS[scenario, variant, delay]
    stepwise = simulate_stepwise(config)
    for name in TRACE_NAMES:
        assert np.array_equal(getattr(trace, name), getattr(stepwise, name)), name
