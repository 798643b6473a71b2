"""Claims of the paper's mathematics, checked on the pure-numpy core and the in-process loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fts_control.config_files import scenario_file
from fts_control.core.compensator import PRINTED_LAW
from fts_control.core.functions import nonsingular_h, saturate, sig, surface_alphas
from fts_control.core.models import forward_dynamics, manipulator_terms
from fts_control.core.parameters import ParameterError, build, load_parameter_file
from fts_control.core.surfaces import fixed_time_surface
from fts_control.analysis.metrics import settling_time
from fts_control.simulation.loop import simulate, simulate_stepwise

BAND = 0.01


def scenario(number: int, **overrides):
    values = load_parameter_file(scenario_file(number))
    values.update(overrides)
    return build(values)


def settle(trace) -> list[float | None]:
    return settling_time(trace.time, trace.error, BAND)


# Section 2.2 ---------------------------------------------------------------------------------

def test_sig_of_a_negative_number_is_real_and_odd():
    x = np.array([-8.0, -0.5, 0.0, 0.5, 8.0])
    value = sig(x, 1.0 / 3.0)
    assert np.isrealobj(value) and np.all(np.isfinite(value))
    np.testing.assert_allclose(value, np.cbrt(x))


def test_h_is_continuous_with_continuous_slope_at_delta():
    delta = 0.3
    eps = 1e-9
    alphas = surface_alphas(delta)
    for edge in (delta, -delta):
        inside, outside = edge * (1 - eps), edge * (1 + eps)
        (inner_value, inner_slope), (outer_value, outer_slope) = (nonsingular_h(theta, delta, alphas)
                                                                  for theta in (inside, outside))
        assert abs(inner_value - outer_value) < 1e-8
        assert abs(inner_slope - outer_slope) < 1e-7


def test_h_slope_is_finite_at_zero_unlike_sig_mu2():
    # The reason for eq 12: d/de sig^mu2(e) is infinite at 0; H stays bounded.
    slope = np.array([nonsingular_h(theta, 0.3, surface_alphas(0.3))[1] for theta in (0.0, 1e-12, -1e-12)])
    assert np.all(np.isfinite(slope)) and np.all(slope < 10.0)


def test_alphas_of_eq_13_for_the_paper_delta():
    alpha1, alpha2, mu1, mu2 = surface_alphas(0.3)
    assert (mu1, mu2) == pytest.approx((1.7, 0.7))
    assert alpha1 == pytest.approx((-1 - math.log(0.3)) / (0.7 - 0.3 * math.log(0.3)))


def test_h_and_its_slope_are_eq_12_to_15_with_their_own_powers_within_rounding():
    # nonsingular_h takes |theta|^mu1 and |theta|^(mu2 - 1) from |theta|^mu2; the printed powers:
    delta = 0.3
    alpha1, alpha2, mu1, mu2 = alphas = surface_alphas(delta)
    for theta in np.concatenate([np.linspace(-3.0, 3.0, 601), [1e-300, -1e-12, 0.3, 0.29999999]]):
        magnitude = abs(theta)
        if magnitude < delta:
            value = alpha1 * magnitude**mu1 * np.sign(theta) + alpha2 * delta**magnitude * theta
            slope = alpha1 * mu1 * magnitude ** (mu1 - 1.0) + alpha2 * delta**magnitude * (magnitude * math.log(delta) + 1.0)
        else:
            value, slope = magnitude**mu2 * np.sign(theta), mu2 * magnitude ** (mu2 - 1.0)
        assert nonsingular_h(theta, delta, alphas) == pytest.approx((value, slope), rel=1e-14, abs=1e-300)


def test_the_surface_and_its_drift_are_eq_31_and_32_within_rounding():
    gains = build({}).controller.surface
    alphas = surface_alphas(gains.delta)
    c1, c2, mu3 = gains.c1[0], gains.c2[0], gains.mu3
    for error in np.concatenate([np.linspace(-2.0, 2.0, 401), [0.0, 1e-300]]):
        rate = 0.7 - error
        h_value, h_slope = nonsingular_h(error, gains.delta, alphas)
        surface = rate + c1 * h_value + c2 * abs(error) ** mu3 * np.sign(error)
        drift = c1 * h_slope * rate + c2 * mu3 * abs(error) ** (mu3 - 1.0) * rate
        assert fixed_time_surface(error, rate, c1, c2, gains, alphas) == pytest.approx((surface, drift), rel=1e-14,
                                                                                        abs=1e-300)


def test_saturation_bounds_every_input_including_nan_and_inf():
    limit = np.array([200.0, 50.0])
    command = np.array([[1e9, -1e9], [np.inf, -np.inf], [np.nan, 10.0], [-30.0, 49.0]])
    for row in command:
        out = saturate(row, limit)
        assert np.all(np.abs(out) <= limit)
    assert saturate(np.array([np.nan, 1.0]), limit)[0] == 0.0


# Section 2.3, eq 53 --------------------------------------------------------------------------

@pytest.mark.parametrize("coriolis", ["christoffel", "printed"])
def test_inertia_is_symmetric_positive_definite(coriolis):
    model = build({"arm.coriolis": coriolis}).model
    rng = np.random.default_rng(0)
    for _ in range(200):
        q = rng.uniform(-10, 10, 2)
        inertia, _, _ = manipulator_terms(model, q, rng.normal(size=2))
        np.testing.assert_array_equal(inertia, inertia.T)
        assert np.linalg.eigvalsh(inertia).min() > 0


def test_the_arms_terms_and_acceleration_are_eq_53_and_16_within_rounding():
    # two_link_terms takes cos(q1 + q2) from the angle sum, forward dynamics solves the 2x2 M by its
    # adjugate: against libm's cos of the sum and LAPACK's solve.
    config = build({})
    model, (m1, m2), (r1, r2) = config.model, config.values["arm.masses"], config.values["arm.lengths"]
    g = config.values["arm.gravity"]
    rng = np.random.default_rng(2)
    for _ in range(500):
        q, dq, torque = rng.uniform(-100.0, 100.0, 2), rng.normal(size=2), rng.normal(scale=50.0, size=2)
        inertia, coriolis, gravity = manipulator_terms(model, q, dq)
        printed = np.array([(m1 + m2) * r1 * g * np.cos(q[0]) + m2 * r2 * g * np.cos(q[0] + q[1]),
                            m2 * r2 * g * np.cos(q[0] + q[1])])
        np.testing.assert_allclose(gravity, printed, rtol=0, atol=1e-14 * (2.0 + np.abs(q).sum()))  # the sum's rounding
        np.testing.assert_allclose(forward_dynamics(model, q, dq, torque),
                                   np.linalg.solve(inertia, torque - coriolis @ dq - gravity), rtol=1e-13, atol=1e-15)


def _skew_residual(coriolis_form: str) -> float:
    """max |x^T (Mdot - 2C) x| over random states (Property 2.3.2), Mdot by central difference."""
    model = build({"arm.coriolis": coriolis_form}).model
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(100):
        q, dq, x = rng.uniform(-3, 3, 2), rng.normal(size=2), rng.normal(size=2)
        h = 1e-6
        m_plus, _, _ = manipulator_terms(model, q + h * dq, dq)
        m_minus, _, _ = manipulator_terms(model, q - h * dq, dq)
        _, coriolis, _ = manipulator_terms(model, q, dq)
        worst = max(worst, abs(x @ ((m_plus - m_minus) / (2 * h) - 2 * coriolis) @ x))
    return worst


def test_christoffel_coriolis_satisfies_property_2_3_2_and_the_printed_one_does_not():
    assert _skew_residual("christoffel") < 1e-6
    assert _skew_residual("printed") > 1e-1


# Section 5 claims ----------------------------------------------------------------------------

@pytest.mark.parametrize("q0", [[1.0, 2.0], [10.0, 10.0]])
def test_controller_1_tracks_scenario_1_within_the_torque_limit(q0):
    config = scenario(1, initial_position=q0)
    trace = simulate(config)
    assert not trace.diverged
    settled = settle(trace)
    assert None not in settled, f"never entered the {BAND} rad band from {q0}"
    assert max(settled) < config.steps * config.control_period - 1.0
    assert np.all(np.abs(trace.applied_torque) <= config.torque_limit)
    assert np.abs(trace.error[-1000:]).max() < BAND


def test_controller_1_settles_within_1_s_in_scenario_2_and_faster_than_controller_4():
    proposed = settle(simulate(scenario(2, duration=5.0)))
    conventional = settle(simulate(scenario(2, duration=5.0, **{"controller.variant": 4})))
    assert None not in proposed and max(proposed) < 1.0
    assert None in conventional or max(proposed) < max(conventional)


def test_observer_estimate_converges_to_the_true_lumped_disturbance():
    trace = simulate(scenario(1))
    late = slice(2000, None)  # after 2 s
    error = trace.disturbance_estimate[late] - trace.true_disturbance[late]
    rms_error = np.sqrt(np.mean(error**2, axis=0))
    rms_disturbance = np.sqrt(np.mean(trace.true_disturbance[late] ** 2, axis=0))
    # d itself chatters with the sign terms of the torque (through dM ddq), which no estimate
    # can follow sample by sample: hence 15 %, not less.
    assert np.all(rms_error < 0.15 * rms_disturbance), (rms_error, rms_disturbance)
    initial_error = np.abs(trace.disturbance_estimate[1] - trace.true_disturbance[1])
    assert np.all(rms_error < 0.1 * initial_error), (rms_error, initial_error)


def test_no_applied_torque_exceeds_tau_max_even_when_commands_are_huge():
    config = scenario(1, initial_position=[80.0, 80.0], tau_max=[150.0, 60.0], duration=2.0)
    trace = simulate(config)
    assert np.abs(trace.command).max() > 1e3  # the law asks for far more than the actuator has
    assert np.all(np.abs(trace.applied_torque) <= config.torque_limit)


def test_compensator_state_moves_when_the_command_saturates():
    trace = simulate(scenario(2, duration=1.0))
    saturated = np.any(np.abs(trace.command) > trace.applied_torque.__abs__() + 1e-12, axis=1)
    assert saturated.any()
    assert np.abs(trace.eta).max() > 1e-3


def test_printed_compensator_law_never_moves_eta_from_zero():
    config = scenario(2, duration=1.0, **{"compensator.law": "printed"})
    assert config.controller.compensator.law == PRINTED_LAW
    trace = simulate(config)
    assert np.abs(trace.command).max() > config.torque_limit.max()  # it does saturate
    assert np.all(trace.eta == 0.0)


def test_same_parameters_give_bit_identical_runs():
    config = scenario(2, duration=2.0)
    first, second = simulate(config), simulate(config)
    for name in ("position", "velocity", "command", "disturbance_estimate", "eta"):
        assert np.array_equal(getattr(first, name), getattr(second, name))


@pytest.mark.parametrize("variant", [1, 2, 3, 4])
def test_node_facing_components_compute_exactly_what_the_compiled_loop_computes(variant):
    config = scenario(2, duration=0.5, **{"controller.variant": variant})
    compiled, stepwise = simulate(config), simulate_stepwise(config)
    for name in ("position", "velocity", "command", "applied_torque", "disturbance_estimate", "eta", "surface"):
        assert np.array_equal(getattr(compiled, name), getattr(stepwise, name)), name


def test_a_diverging_run_is_detected_with_its_time_and_state():
    # The explicit reaching law with K1 = K2 = 200 sampled every 10 ms overshoots s = 0 further
    # each period; the implicit one settles (test_discretization.py).
    config = scenario(1, control_period=0.01, duration=20.0, tau_max=[math.inf, math.inf], discretization="explicit",
                      **{"reaching.k1": [200.0, 200.0], "reaching.k2": [200.0, 200.0]})
    trace = simulate(config)
    assert trace.diverged
    assert trace.diverged_state["time_s"] > 0
    assert len(trace.time) == trace.diverged_step


# Parameters ----------------------------------------------------------------------------------

@pytest.mark.parametrize(
    "name, value, fragment",
    [
        ("surface.delta", 0.5, "(0, 0.367879)"),
        ("surface.delta", 0.0, "(0, 0.367879)"),
        ("observer.a1", 1.0, "(1, inf)"),
        ("observer.a2", 1.0, "(0, 1)"),
        ("reaching.omega1", 0.9, "(1, inf)"),
        ("reaching.omega2", 1.5, "(0, 1)"),
        ("surface.mu3", 1.0, "(1, inf)"),
        ("reaching.k1", [5.0, -1.0], "(0, inf)"),
        ("tau_max", [0.0, 10.0], "(0, inf)"),
        ("tau_max", [10.0, 10.0, 10.0], "expected 2"),
        ("surface.c1", [1.0, 2.0, 3.0], "expected 2"),
        ("controller.variant", 7, "one of"),
        ("tau_max", "big", "type double_array"),
        ("no.such.parameter", 1, "unknown parameter"),
    ],
)
def test_invalid_parameters_are_refused_naming_parameter_value_and_range(name, value, fragment):
    with pytest.raises(ParameterError) as caught:
        build({name: value})
    message = str(caught.value)
    assert f"'{name}'" in message and fragment in message and "\n" not in message


def test_nan_parameter_is_refused():
    with pytest.raises(ParameterError, match="surface.c1"):
        build({"surface.c1": [float("nan"), 1.0]})


def test_safe_commands_are_zero_or_the_saturated_nominal_gravity_hold():
    from fts_control.core.components import SaturatedController
    from fts_control.core.models import nominal_terms

    config = build({"tau_max": [10.0, 3.0]})
    controller = SaturatedController(config)
    q = np.array([0.0, 0.0])  # arm horizontal: the largest gravity torques
    np.testing.assert_array_equal(controller.safe_command(q, "zero"), np.zeros(2))
    _, _, gravity = nominal_terms(config.model, q, np.zeros(2))
    hold = controller.safe_command(q, "gravity")
    assert np.all(np.abs(gravity) > config.torque_limit)  # 17.6 and 10.6 N m: the hold saturates
    np.testing.assert_array_equal(hold, np.clip(gravity, -config.torque_limit, config.torque_limit))
    np.testing.assert_array_equal(controller.safe_command(None, "gravity"), np.zeros(2))  # no state yet


def test_components_take_any_real_vector_layout_and_refuse_a_wrong_length():
    """The components call the kernels' machine code directly (core.jit.entry_point), which reads
    its vectors as float64 and contiguous: a strided, float32 or integer vector must give what
    the plain float64 one gives, and a wrong length a ValueError, not a misread."""
    from fts_control.core.components import DisturbanceObserver, ManipulatorPlant, SaturatedController

    config = build({})
    plain = [np.array([0.3, -0.2]), np.array([0.1, 0.4]), np.array([1.0, 2.0])]
    strided = [np.repeat(v, 2)[::2] for v in plain]
    single = [v.astype(np.float32) for v in plain]
    results = []
    for q, dq, other in (plain, strided, single):
        controller, observer, plant = SaturatedController(config), DisturbanceObserver(config), ManipulatorPlant(config)
        observer.update(q, dq, other)
        estimate = observer.update(q, dq, other).copy()
        out = controller.step(q, dq, other, dq, q, estimate)
        plant.apply(out.saturated.astype(np.float32))
        results.append(np.concatenate([estimate, out.command, plant.position]))
    np.testing.assert_allclose(results[1], results[0], rtol=0, atol=0)
    np.testing.assert_allclose(results[2], results[0], rtol=1e-6)  # float32 inputs: their own rounding
    plant = ManipulatorPlant(config)
    plant.apply([1, 2])  # integers
    with pytest.raises(ValueError, match="expected 2 joint values"):
        SaturatedController(config).step(plain[0], plain[1], plain[2], plain[0], plain[1], np.zeros(3))
    with pytest.raises(ValueError, match="expected 2 joint values"):
        DisturbanceObserver(config).update(np.zeros((2, 2)), plain[1], plain[2])
