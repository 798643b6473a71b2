"""Uncertainties beyond the paper that a Monte Carlo run samples: the true arm's friction, a
nominal arm of its own, the shape of tau_d, and noise on the measured state. Each is what its
parameter says, both loops compute it alike, and the defaults are the paper's setup."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fts_control.core.components import DisturbanceObserver
from fts_control.core.models import forward_dynamics, manipulator_terms, nominal_terms
from fts_control.core.parameters import build
from fts_control.core.references import DisturbanceShape, external_disturbance, shaped_disturbance
from fts_control.analysis.montecarlo import run_montecarlo
from fts_control.analysis.montecarlo_sampling import run_config, sample_run
from fts_control.analysis.montecarlo_spec import SpecError, parse_spec
from fts_control.simulation.loop import TRACE_NAMES, measurement_noise, simulate, simulate_stepwise

REPO = Path(__file__).resolve().parent.parent
EVERYTHING = {"arm.viscous": [1.0, 0.5], "arm.coulomb": [2.0, 1.0], "arm.masses": [0.6, 1.3], "arm.inertias": [5.5, 4.5],
              "nominal.masses": [0.5, 1.5], "nominal.inertias": [5.0, 5.0], "disturbance.amplitude_scale": 3.0,
              "disturbance.frequency_scale": 2.0, "noise.position_std": 1e-3, "noise.velocity_std": 1e-2,
              "noise.seed": 7}


def test_friction_is_subtracted_from_the_torque_the_true_arm_accelerates_with():
    config = build({"arm.viscous": [1.5, 0.5], "arm.coulomb": [2.0, 3.0]})
    q, dq, torque = np.array([0.3, -1.1]), np.array([0.8, -0.4]), np.array([10.0, -4.0])
    inertia, coriolis, gravity = manipulator_terms(config.model, q, dq)
    friction = np.array([1.5 * 0.8 + 2.0, 0.5 * -0.4 - 3.0])  # viscous dq + coulomb sign(dq)
    expected = np.linalg.solve(inertia, torque - coriolis @ dq - gravity - friction)
    np.testing.assert_allclose(forward_dynamics(config.model, q, dq, torque), expected, rtol=1e-13)
    frictionless = build({})
    np.testing.assert_allclose(forward_dynamics(frictionless.model, q, dq, torque),
                               np.linalg.solve(inertia, torque - coriolis @ dq - gravity), rtol=1e-13)


def test_a_nominal_arm_of_its_own_keeps_m0_c0_g0_while_the_true_arm_changes_link_by_link():
    paper, true_arm = build({}), build({"arm.masses": [0.6, 1.2], "arm.inertias": [5.5, 4.0]})
    config = build({"arm.masses": [0.6, 1.2], "arm.inertias": [5.5, 4.0], "nominal.masses": [0.5, 1.5],
                    "nominal.inertias": [5.0, 5.0]})
    q, dq = np.array([0.4, 1.3]), np.array([0.5, -0.8])
    for given, expected in zip(nominal_terms(config.model, q, dq), nominal_terms(paper.model, q, dq)):
        assert np.array_equal(given, expected)
    for given, expected in zip(manipulator_terms(config.model, q, dq), manipulator_terms(true_arm.model, q, dq)):
        assert np.array_equal(given, expected)
    assert build({"nominal.masses": [0.5, 1.5]}).model.nominal_params.tolist() == paper.model.params.tolist()


def test_a_spec_samples_each_links_mass_against_the_fixed_nominal_arm_and_refuses_true_arm_scale_with_it():
    spec = parse_spec({"set": {"duration": 0.2, "nominal.masses": [0.5, 1.5], "nominal.inertias": [5.0, 5.0]},
                       "scale": {"arm.masses": {"uniform": [0.8, 1.2], "independent": True}}}, "test", REPO)
    q, dq = np.array([0.4, 1.3]), np.array([0.5, -0.8])
    reference = nominal_terms(build({}).model, q, dq)
    for index in range(3):
        sample = sample_run(spec, 2, index)
        config = run_config(sample)
        drawn = [sample.drawn["scale(arm.masses)[0]"], sample.drawn["scale(arm.masses)[1]"]]
        assert config.values["arm.masses"] == [0.5 * drawn[0], 1.5 * drawn[1]] and drawn[0] != drawn[1]
        assert all(np.array_equal(a, b) for a, b in zip(nominal_terms(config.model, q, dq), reference))
    with pytest.raises(SpecError, match="nominal.masses fix the nominal model already"):
        parse_spec({"set": {"nominal.masses": [0.5, 1.5]}, "true_arm_scale": {"uniform": [0.8, 1.2]}}, "test", REPO)


@pytest.mark.parametrize("scenario", [1, 2])
def test_the_shaped_disturbance_is_the_amplitude_times_tau_d_at_the_scaled_time(scenario):
    for amplitude, frequency, t in [(1.0, 1.0, 0.37), (2.5, 0.5, 1.3), (0.0, 3.0, 2.2), (0.7, 7.0, 0.001)]:
        shaped = shaped_disturbance(scenario, DisturbanceShape(amplitude, frequency), t, 2)
        assert np.array_equal(shaped, amplitude * external_disturbance(scenario, frequency * t))


@pytest.mark.parametrize("scenario", [1, 2])
@pytest.mark.parametrize("delay", [0, 1])
def test_the_compiled_loop_and_the_node_facing_components_agree_bit_for_bit_under_every_uncertainty(scenario, delay):
    config = build(dict(EVERYTHING, scenario=scenario, duration=0.5, **{"controller.estimate_delay": delay}))
    compiled, stepwise = simulate(config), simulate_stepwise(config)
    for name in TRACE_NAMES:
        assert np.array_equal(getattr(compiled, name), getattr(stepwise, name)), name


def test_the_observer_and_the_controller_receive_the_true_state_plus_the_noise():
    config = build(dict(EVERYTHING, duration=0.3))
    trace, noise = simulate(config), measurement_noise(config)
    assert noise.shape == (300, 2, 2)
    assert np.std(noise[:, 0]) == pytest.approx(1e-3, rel=0.2) and np.std(noise[:, 1]) == pytest.approx(1e-2, rel=0.2)
    observer = DisturbanceObserver(config)  # fed the measured states, it reproduces the run's eps3_hat
    applied_before = np.zeros(2)
    for k in range(len(trace.time)):
        observer.update(trace.position[k] + noise[k, 0], trace.velocity[k] + noise[k, 1], applied_before)
        assert np.array_equal(observer.epsilon3, trace.epsilon3_estimate[k]), k
        applied_before = trace.applied_torque[k]
    # the trace holds the true state: fed that, the observer is off
    observer = DisturbanceObserver(config)
    observer.update(trace.position[0], trace.velocity[0], np.zeros(2))
    observer.update(trace.position[1], trace.velocity[1], trace.applied_torque[0])
    assert not np.array_equal(observer.epsilon3, trace.epsilon3_estimate[1])


def test_without_noise_its_seed_changes_nothing_and_the_paper_setup_is_the_default():
    assert measurement_noise(build({"noise.seed": 5})) is None
    plain, seeded = simulate(build({"duration": 0.5})), simulate(build({"duration": 0.5, "noise.seed": 5}))
    explicit = simulate(build({"duration": 0.5, "arm.viscous": 0.0, "arm.coulomb": 0.0,
                               "disturbance.amplitude_scale": 1.0, "disturbance.frequency_scale": 1.0}))
    for name in TRACE_NAMES:
        assert np.array_equal(getattr(plain, name), getattr(seeded, name)), name
        assert np.array_equal(getattr(plain, name), getattr(explicit, name)), name
    noisy = simulate(build({"duration": 0.5, "noise.position_std": 1e-4}))
    assert not np.array_equal(plain.position, noisy.position)


def test_controller_1_settles_scenario_1_within_1_s_with_friction_three_times_the_disturbance_and_noise():
    trace = simulate(build(dict(EVERYTHING, duration=3.0)))
    assert not trace.diverged
    settled = trace.time >= 1.0
    assert np.max(np.abs(trace.error[settled])) <= 0.01  # metrics.settling_band


def test_a_montecarlo_run_draws_its_own_noise_seed_unless_the_spec_sets_it():
    spec = parse_spec({"set": {"duration": 0.2, "noise.velocity_std": 1e-3}, "arm.coulomb": {"uniform": [0.0, 2.0]},
                       "disturbance.amplitude_scale": {"uniform": [0.5, 2.0]},
                       "disturbance.frequency_scale": {"uniform": [0.5, 2.0]},
                       "noise.position_std": {"uniform": [0.0, 1e-3]}}, "test", REPO)
    seeds = [sample_run(spec, 4, index).values["noise.seed"] for index in range(3)]
    assert len(set(seeds)) == 3 and seeds == [sample_run(spec, 4, index).values["noise.seed"] for index in range(3)]
    fixed = parse_spec({"set": {"duration": 0.2, "noise.seed": 9}, "noise.position_std": {"uniform": [0.0, 1e-3]}},
                       "test", REPO)
    assert {sample_run(fixed, 4, index).values["noise.seed"] for index in range(3)} == {9}
    first, again = run_montecarlo(spec, 4, 3), run_montecarlo(spec, 4, 3, workers=2, chunk_size=1)
    assert all(np.array_equal(first[name], again[name], equal_nan=True) for name in first)
    assert len(set(first["IAE[joint1]"].tolist())) == 3
