"""A URDF arm's closed loop (fts_control.simulation.urdf_loop) is the node-facing components' loop:
``simulate`` of a URDF arm gives ``simulate_stepwise``'s trace bit for bit, for the UR5 and the
Panda, with an estimate delay of 0 and 1, measurement noise, a shaped disturbance, other
controllers and substeps, observer restarts and projections, a diverging run, and the paper's
2-joint scenarios on a 2-joint URDF; and it makes each Pinocchio call the components make twice
only once.
"""

from __future__ import annotations

import numpy as np
import pytest

from fts_control.analysis.bench_figures import pinocchio_calls_per_period
from fts_control.config_files import config_directory
from fts_control.core.parameters import build, load_parameter_file
from fts_control.simulation import urdf_loop
from fts_control.simulation.loop import simulate, simulate_stepwise
from fts_control.simulation.trace import TRACE_NAMES
from test_urdf_model import two_link_urdf

DURATION = 0.2  # s
NOISE = {"noise.position_std": 1e-4, "noise.velocity_std": 1e-2, "noise.seed": 3}
CASES = {
    "as configured": {},
    "estimate delay 1": {"controller.estimate_delay": 1},
    "noise": NOISE,
    "noise, estimate delay 1": NOISE | {"controller.estimate_delay": 1, "noise.seed": 4},
    "restarts and projections": {"observer.estimate_limit": 0.05, "observer.restart_holdoff": 0.02},
    "unreachable estimates": {"observer.acceleration_limit": 0.02, "observer.restart_holdoff": 0.01},
    "shaped disturbance, controller 2": {"disturbance.amplitude_scale": 3.0, "disturbance.frequency_scale": 2.5,
                                         "controller.variant": 2},
    "controller 4, 2 substeps": {"controller.variant": 4, "integration_substeps": 2},
    "diverging": {"initial_velocity": 3000.0},  # rad/s: RK4 blows up within a few periods
}


def example(name: str, **overrides):
    return build(load_parameter_file(config_directory() / f"{name}.yaml") | {"duration": DURATION} | overrides)


def assert_same_trace(trace, reference):
    for name in ("time", *TRACE_NAMES):
        assert np.array_equal(getattr(trace, name), getattr(reference, name)), name
    assert (trace.diverged_step, trace.observer_restarts) == (reference.diverged_step, reference.observer_restarts)


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("arm", ["ur5", "panda"])
def test_simulate_of_a_urdf_arm_gives_the_components_trace_bit_for_bit(arm, case):
    config = example(arm, **CASES[case])
    assert_same_trace(simulate(config), simulate_stepwise(config))


@pytest.mark.parametrize("scenario", [1, 2])
def test_a_two_joint_urdf_in_the_papers_scenarios_gives_the_components_trace_bit_for_bit(scenario):
    config = build({"model": "urdf", "robot_description": two_link_urdf(build({})), "scenario": scenario,
                    "duration": DURATION, "controller.estimate_delay": 1} | NOISE)
    assert config.goal is None and len(config.joint_names) == 2
    assert_same_trace(simulate(config), simulate_stepwise(config))


def test_the_restart_cases_reach_restarts_projections_and_divergence(monkeypatch):
    """The cases above take the observer's rare paths: a projection and a restart in both
    plausibility cases, on both arms; the diverging case stops early."""
    outcomes = []

    def counted(*args):
        projected, reachable = plausible_estimate(*args)
        outcomes.append(projected is not None)
        return projected, reachable

    plausible_estimate = urdf_loop.plausible_estimate
    monkeypatch.setattr(urdf_loop, "plausible_estimate", counted)
    for arm in ("ur5", "panda"):
        for case in ("restarts and projections", "unreachable estimates"):
            outcomes.clear()
            trace = simulate(example(arm, **CASES[case]))
            assert trace.observer_restarts == outcomes.count(False) > 0, (arm, case)
            assert outcomes.count(True) > 0, (arm, case)
        trace = simulate(example(arm, **CASES["diverging"]))
        assert 0 < trace.diverged_step < 10, arm


@pytest.mark.parametrize("noisy", [False, True])
def test_a_urdf_period_makes_one_crba_and_one_nominal_aba_besides_the_rk4_stages(noisy):
    """M0(q) serves the observer and the controller; the nominal ABA at (q_k, dq_k) under
    sat(tau_k) the true d and, without noise, the next observer update; the true ABA of the first
    RK4 stage the true d too: 4 x 4 stages of the true arm, one nominal ABA (two with noise)."""
    config = example("ur5", duration=0.02, **(NOISE if noisy else {}))
    assert pinocchio_calls_per_period(config) == {
        "crba": 1, "computeCoriolisMatrix": 1, "computeGeneralizedGravity": 1, "nonLinearEffects": 1,
        "aba": 16 + (2 if noisy else 1)}
