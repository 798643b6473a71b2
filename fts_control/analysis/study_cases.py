"""The Section 5 study's cases: every configuration of the paper's comparison, the two options
beyond it, the tau_max sweep and the run lengths (docs/study.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..config_files import scenario_file
from ..core.parameters import PARAMETERS, load_parameter_file

# The two options beyond the paper, at the values docs/study.md explains.
CHATTERING_OPTION: dict[str, Any] = {"reaching.boundary_layer": 0.01}
SATURATION_OPTION: dict[str, Any] = {"surface.velocity_limit": 20.0}

FULL_SWEEP = (50.0, 100.0, 200.0, 500.0, 1000.0, math.inf)
QUICK_SWEEP = (200.0, math.inf)
DEFAULT_TAU_MAX = float(PARAMETERS["tau_max"].default[0])
PAPER_DURATION = 10.0  # [s] the runs of Section 5 (config/scenarioN.yaml)
QUICK_DURATION = 3.0  # [s] the runs of --quick, except from [80, 80] rad; also its robustness runs
ROBUSTNESS_RUNS = 100  # per controller
QUICK_ROBUSTNESS_RUNS = 8  # per controller, in --quick
LONG_DURATION = 60.0  # [s] the longer runs from [80, 80] rad, against the Theorem 3 bound
# Section 5's laws are continuous-time: its claims are judged on the paper's explicit Euler at
# 1 ms (the report's sampling section sets both schemes side by side).
PAPER_DISCRETIZATION = "explicit"


@dataclass(frozen=True)
class Case:
    """One configuration of the study; ``overrides`` are on top of config/scenarioN.yaml.

    ``beyond_paper``: the case runs one of the two options, so the paper's theorems do not cover it.
    """

    key: str
    label: str
    group: str
    scenario: int
    overrides: dict
    beyond_paper: bool = False

    def values(self, tau_max: float, duration: float | None = None) -> dict[str, Any]:
        values = load_parameter_file(scenario_file(self.scenario))
        values["discretization"] = PAPER_DISCRETIZATION
        values.update(self.overrides)
        values["tau_max"] = [tau_max, tau_max]
        if duration is not None:
            values["duration"] = duration
        return values


GROUPS = {
    "s1-q12": "scenario 1, q0 = [1, 2] rad",
    "s1-q80": "scenario 1, q0 = [80, 80] rad",
    "s2": "scenario 2 (eq 62), q0 = [0, 0] rad",
}
LONG_GROUP = "s1-q80"  # the group that also runs for LONG_DURATION (and for the paper's 10 s in --quick)


def study_cases() -> list[Case]:
    """Section 5's cases, then the options (controller 1 with each option)."""
    cases = []
    for group, initial_position in (("s1-q12", [1.0, 2.0]), ("s1-q80", [80.0, 80.0])):
        for variant in (1, 2, 3):
            cases.append(Case(f"{group}-c{variant}", f"controller {variant}", group, 1,
                              {"controller.variant": variant, "initial_position": initial_position}))
    cases.append(Case("s1-q80-c1-sat", "controller 1 + saturation option", "s1-q80", 1,
                      {"controller.variant": 1, "initial_position": [80.0, 80.0], **SATURATION_OPTION},
                      beyond_paper=True))
    cases += [
        Case("s2-c1", "controller 1", "s2", 2, {"controller.variant": 1}),
        Case("s2-c1-nocomp", "controller 1 without FTSC", "s2", 2, {"controller.variant": 1, "compensator.enabled": False}),
        Case("s2-c2", "controller 2", "s2", 2, {"controller.variant": 2}),
        Case("s2-c4", "controller 4", "s2", 2, {"controller.variant": 4}),
        Case("s2-c1-chat", "controller 1 + chattering option", "s2", 2, {"controller.variant": 1, **CHATTERING_OPTION},
             beyond_paper=True),
    ]
    return cases

