"""The fixed-time laws at a driver's sampling: the implicit scheme solves its equation, agrees
with the paper's explicit one at small intervals and stays stable where explicit diverges; the
closed loop settles at 1-10 ms on the 2-link, the UR5 and the Panda; a non-finite or implausible
estimate is never used; and the in-process twin of a driver's sampling applies the realtime
rules deterministically."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fts_control.config_files import config_directory, scenario_file
from fts_control.core.components import DisturbanceObserver, SaturatedController
from fts_control.core.implicit import EXPLICIT_EULER, IMPLICIT_EULER, implicit_power_step
from fts_control.core.observers import ObserverGains, observer_update_into
from fts_control.core.parameters import ParameterError, build, load_parameter_file
from fts_control.simulation.driver_sampling import driver_schedule, simulate_sampled
from fts_control.analysis.metrics import settling_time
from fts_control.simulation.loop import simulate

BAND = 0.01  # rad, metrics.settling_band


def observer_gains(scheme: int, epsilon: float = 500.0) -> ObserverGains:
    return ObserverGains(epsilon, epsilon, 1.1, 0.5, 0.1, 0.0, scheme, 10.0)


def run_observer(scheme: int, dt: float, duration: float, disturbance: float, epsilon: float = 500.0) -> np.ndarray:
    """d_hat over time of one joint whose measured acceleration is ``disturbance`` above the
    nominal one (free acceleration 0): the observer's estimate should reach it."""
    gains = observer_gains(scheme, epsilon)
    estimate, epsilon3, s1 = np.zeros(1), np.zeros(1), np.zeros(1)
    history = []
    for k in range(int(round(duration / dt))):
        previous_dq, dq = np.array([k * dt * disturbance]), np.array([(k + 1) * dt * disturbance])
        observer_update_into(gains, np.zeros(1), previous_dq, dq, dt, estimate, epsilon3, s1)
        history.append(estimate[0])
    return np.array(history)


# ---- the scalar step ----------------------------------------------------------------------------

@pytest.mark.parametrize("r", [1e-9, 0.3, -2.0, 57.0, -1e6])
@pytest.mark.parametrize("h", [1e-4, 4e-3, 0.05])
def test_the_implicit_step_solves_its_equation_with_the_sign_of_r_and_never_overshoots(r, h):
    c1, p1, c2, p2, c3 = 500.0, 1.1, 500.0, 0.5, 0.2
    x = implicit_power_step(r, h, 1.0, c1, p1, c2, p2, c3, 0.0)
    if abs(r) <= h * c3:
        assert x == 0.0
        return
    assert np.sign(x) == np.sign(r) and abs(x) <= abs(r)
    left = x + h * (c1 * np.sign(x) * abs(x) ** p1 + c2 * np.sign(x) * abs(x) ** p2 + c3 * np.sign(x))
    assert left == pytest.approx(r, rel=1e-12, abs=1e-12)


def test_the_implicit_step_is_zero_inside_the_discrete_sliding_set_and_odd():
    assert implicit_power_step(0.0009, 0.001, 1.0, 5.0, 1.1, 5.0, 0.5, 1.0, 0.0) == 0.0  # |r| <= h c3
    assert implicit_power_step(-0.25, 0.01, 2.0, 3.0, 1.5, 1.0, 0.5, 0.0, 0.0) == -implicit_power_step(
        0.25, 0.01, 2.0, 3.0, 1.5, 1.0, 0.5, 0.0, 0.0)
    assert math.isnan(implicit_power_step(math.nan, 0.01, 1.0, 1.0, 1.1, 1.0, 0.5, 0.0, 0.0))


def test_the_implicit_step_with_a_boundary_layer_solves_the_saturated_law():
    r, h, width = 0.004, 0.01, 0.01
    x = implicit_power_step(r, h, 1.0, 0.0, 1.1, 0.0, 0.5, 2.0, width)
    assert x + h * 2.0 * min(x / width, 1.0) == pytest.approx(r, rel=1e-14)


# ---- the observer: explicit against implicit ------------------------------------------------------

def test_at_a_small_interval_the_implicit_observer_follows_the_explicit_one():
    explicit = run_observer(EXPLICIT_EULER, 1e-5, 0.2, 5.0)
    implicit = run_observer(IMPLICIT_EULER, 1e-5, 0.2, 5.0)
    assert np.max(np.abs(explicit - implicit)) < 0.05  # of a 5 rad/s^2 transient
    assert explicit[-1] == pytest.approx(5.0, abs=1e-3) and implicit[-1] == pytest.approx(5.0, abs=1e-3)


@pytest.mark.parametrize("dt", [0.004, 0.02, 0.05])
def test_where_explicit_euler_diverges_the_implicit_observer_converges(dt):
    # epsilon1 + epsilon2 = 1000 (the URDF configs): explicit is stable only up to 2 ms
    with np.errstate(all="ignore"):
        explicit = run_observer(EXPLICIT_EULER, dt, 1.0, 5.0)
    assert not np.all(np.isfinite(explicit)) or np.max(np.abs(explicit)) > 1e6
    implicit = run_observer(IMPLICIT_EULER, dt, 1.0, 5.0)
    assert np.all(np.abs(implicit) <= 5.0 + 1e-9)  # never beyond what it measures (to rounding)
    assert implicit[-1] == pytest.approx(5.0, abs=1e-9)


def test_the_explicit_scheme_is_refused_where_it_diverges_and_allowed_up_to_its_limit():
    with pytest.raises(ParameterError, match=r"'control_period' = 0.004 s with discretization 'explicit'.* = 4 > 2"):
        build({"discretization": "explicit", "control_period": 0.004, "observer.epsilon1": 500.0,
               "observer.epsilon2": 500.0})
    assert build({"discretization": "explicit", "control_period": 0.002, "observer.epsilon1": 500.0,
                  "observer.epsilon2": 500.0}).control_period == 0.002
    assert build({"control_period": 0.1, "observer.epsilon1": 500.0, "observer.epsilon2": 500.0}).values[
        "discretization"] == "implicit"


# ---- never silently broken ------------------------------------------------------------------------

def test_a_non_finite_velocity_restarts_the_observer_with_its_cause_and_it_recovers():
    config = build({"duration": 1.0})
    observer = DisturbanceObserver(config)
    q, dq, torque = config.initial_position, np.zeros(2), np.zeros(2)
    observer.update(q, dq, torque)
    observer.update(q, dq, torque)
    estimate = observer.update(q, np.array([math.nan, 0.0]), torque)
    assert observer.restarts == 1 and np.array_equal(estimate, np.zeros(2))
    assert "joint 'joint1'" in observer.fault and "nan" in observer.fault
    assert np.array_equal(observer.epsilon3, np.full(2, config.epsilon3_initial))
    assert np.array_equal(observer.update(q, dq, torque), np.zeros(2))  # a first state again
    assert observer.fault is None
    assert np.all(np.isfinite(observer.update(q, dq + 0.001, torque))) and observer.restarts == 1


def test_a_velocity_spike_gives_an_implausible_estimate_which_restarts_the_observer():
    # 1000 rad/s in one period: an acceleration of 1e6 rad/s^2, torque equivalent ~ 1e7 N m
    config = build({"duration": 1.0})
    observer = DisturbanceObserver(config)
    q, torque = config.initial_position, np.zeros(2)
    observer.update(q, np.zeros(2), torque)
    estimate = observer.update(q, np.array([1000.0, 0.0]), torque)
    assert observer.restarts == 1 and np.array_equal(estimate, np.zeros(2))
    assert "beyond observer.estimate_limit x tau_max = 2000 N m" in observer.fault


def test_the_controller_refuses_an_implausible_estimate_and_controls_without_it():
    config = build({"duration": 1.0})
    controller, reference = SaturatedController(config), SaturatedController(config)
    q, dq, desired = config.initial_position, np.zeros(2), (np.zeros(2), np.zeros(2), np.zeros(2))
    refused = controller.step(q, dq, *desired, np.array([1e9, 0.0]))
    without = reference.step(q, dq, *desired, np.zeros(2))
    assert refused.estimate_refused and not without.estimate_refused
    assert np.array_equal(refused.saturated, without.saturated)
    assert not controller.step(q, dq, *desired, np.array([1.0, -1.0])).estimate_refused


def test_a_non_finite_compensator_state_restarts_from_zero():
    config = build({"duration": 1.0, "tau_max": [1.0, 1.0]})
    controller = SaturatedController(config)
    controller.eta = np.array([math.inf, 0.0])
    out = controller.step(config.initial_position, np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2))
    assert out.compensator_restarted and np.array_equal(controller.eta, np.zeros(2))
    assert np.all(np.abs(out.saturated) <= 1.0)


# ---- the closed loop at every driver rate ---------------------------------------------------------

def arm_values(arm: str) -> dict:
    return load_parameter_file(scenario_file(1) if arm == "two_link" else config_directory() / f"{arm}.yaml")


@pytest.mark.slow
@pytest.mark.parametrize("arm, period", [("two_link", 0.001), ("two_link", 0.002), ("two_link", 0.004),
                                         ("two_link", 0.01), ("ur5", 0.001), ("ur5", 0.002), ("ur5", 0.004),
                                         ("panda", 0.001), ("panda", 0.002), ("panda", 0.004)])
def test_simulate_settles_on_every_joint_within_the_limits_at_the_drivers_rates(arm, period):
    config = build(arm_values(arm) | {"control_period": period, "duration": 3.0})
    trace = simulate(config)
    assert not trace.diverged and trace.observer_restarts == 0
    settled = settling_time(trace.time, trace.error, BAND)
    assert all(time is not None and time < 1.0 for time in settled), settled
    assert np.all(np.abs(trace.applied_torque) <= config.torque_limit)


def test_the_benchmark_at_1_ms_keeps_the_explicit_schemes_settling_times_within_1_percent():
    times = {scheme: settling_time(*(lambda t: (t.time, t.error))(simulate(build(
        arm_values("two_link") | {"discretization": scheme, "duration": 2.0}))), BAND)
        for scheme in ("explicit", "implicit")}
    assert times["explicit"] == [0.629, 0.72]
    assert times["implicit"] == pytest.approx(times["explicit"], rel=0.01)


# ---- the twin of a driver's sampling -------------------------------------------------------------

SAMPLED = {"sampling.jitter": 0.3, "sampling.drop_probability": 0.05, "sampling.pause_probability": 0.002,
           "sampling.pause_max": 0.08, "sampling.seed": 7, "duration": 4.0}


def test_a_seed_gives_one_schedule_and_one_run():
    config = build(SAMPLED)
    first, second = driver_schedule(config), driver_schedule(config)
    assert np.array_equal(first.intervals, second.intervals) and np.array_equal(first.delivered, second.delivered)
    other = driver_schedule(build(SAMPLED | {"sampling.seed": 8}))
    assert not np.array_equal(first.delivered, other.delivered)
    assert np.all(np.abs(first.intervals / config.control_period - 1.0) <= 0.3)
    a, b = simulate_sampled(config), simulate(config)
    assert np.array_equal(a.position, b.position) and a.events == b.events


def test_lost_states_and_pauses_follow_the_realtime_rules_and_the_arm_is_held():
    config = build(SAMPLED)
    schedule, trace = driver_schedule(config), simulate(config)
    events = trace.events
    assert events["lost"] == int(np.count_nonzero(~schedule.delivered))
    gaps = np.diff(schedule.times[schedule.delivered])
    long_gaps = int(np.count_nonzero(gaps > config.values["safety.input_timeout"]))
    assert long_gaps > 0 and events["resumed"] == long_gaps  # the observer restarts its difference
    assert events["safe_episodes"] == long_gaps  # the watchdog: one episode per long gap
    assert events["safe_commands"] > 0
    settled = trace.time >= 1.0
    assert np.max(np.abs(trace.error[settled])) < 0.05  # held through every pause, never dropped
    assert np.all(np.abs(trace.applied_torque) <= config.torque_limit)
    assert trace.observer_restarts == 0


def test_a_regular_schedule_has_no_events_and_jitter_alone_loses_no_state():
    config = build(SAMPLED | {"sampling.drop_probability": 0.0, "sampling.pause_probability": 0.0})
    trace = simulate(config)
    assert trace.events == {"first": 1}
    assert np.max(np.abs(trace.error[trace.time >= 1.0])) < BAND
