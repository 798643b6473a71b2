"""The Section 5 study: every case of the paper's comparison, a tau_max sweep, the two options.

:func:`run_study` runs the cases of :func:`study_cases` at every torque limit of the sweep (two
worker processes; each run is one compiled :func:`fts_control.simulation.loop.simulate`), keeps the
traces of the runs at the schema's default tau_max for the figures, then, given a
:class:`~fts_control.analysis.robustness.RobustnessPlan`, controllers 1-4 under the same sampled
uncertainty through the Monte Carlo engine (:mod:`fts_control.analysis.robustness`), and returns a
:class:`StudyResult`. The cases themselves do not go through that engine: its table has no
unsaturated command, velocity settling time, observer error or trace, which the claims and the
figures read.

Each statement of the paper is a :class:`Claim`: its wording, the paper's number(s) in it
(``figure``, written once and formatted into the wording), and the :class:`Check` s it is judged
on (a measured :class:`Quantity` of some runs against a limit: the paper's number, the run's
tau_max or fixed-time bound, or the same quantity of another run). :func:`evaluate_claims` is the
one loop that turns them into :class:`Verdict` s from the measured values. The chattering
option's targets are claims of the same kind. :mod:`fts_control.analysis.figures` draws the
figures; :func:`write_report` writes ``report.md``. A diverged run (``trace.diverged``) is
reported as diverged, never as numbers.
"""

from __future__ import annotations

import math
import sys
import time as wallclock
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from string import Formatter
from typing import Any

import numpy as np

from ..config_files import scenario_file
from ..core.parameters import PARAMETERS, build, load_parameter_file
from .metrics import performance_metrics, settling_time
from ..simulation.loop import simulate
from .theory import fixed_time_bounds
from .pool import pool_map
from .robustness import RobustnessPlan, RobustnessResult, run_robustness
from .robustness import section as robustness_section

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
STEADY_WINDOW = 1.0  # [s] steady error = max |e_i| over the last second of a run
ESTIMATE_SKIP = 1.0  # [s] observer accuracy: RMS(d_hat - d) over t >= this, speed over t < this
SETTLING_TOLERANCE = 0.1  # [s] a settling time read from the paper holds if measured <= it + this
PERCENT_TOLERANCE = 1.0  # [percentage points] a printed reduction holds if measured >= it - this
ROBUSTNESS_FIGURE = "robustness-settling.png"
# Section 5's laws are continuous-time: its claims are judged on the paper's explicit Euler at
# 1 ms (the report's sampling section sets both schemes side by side).
PAPER_DISCRETIZATION = "explicit"
TRACE_FIELDS = ("time", "position", "velocity", "desired_position", "desired_velocity", "command",
                "applied_torque", "disturbance_estimate", "true_disturbance", "eta")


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


@dataclass
class Run:
    """The summary of one simulated run (and its trace arrays when kept)."""

    key: str
    tau_max: float  # [N m] on every joint; in an arm study, the fraction of the arm's limits
    duration: float
    diverged: bool
    diverged_time: float | None = None
    settling: list | None = None  # per joint [s], None = not settled by the end
    velocity_settling: list | None = None
    steady_error: list | None = None  # [rad]
    metrics: dict | None = None  # eq 57-61 on the applied torque
    peak_command: list | None = None  # [N m], unsaturated
    peak_applied: list | None = None
    saturated_fraction: float | None = None
    estimate_rms: list | None = None  # RMS(d_hat - d) over t >= ESTIMATE_SKIP
    estimate_rms_start: list | None = None  # over t < ESTIMATE_SKIP
    bound_total: float | None = None
    bound_to_band: float | None = None
    trace: dict | None = field(default=None, repr=False)

    @property
    def settled(self) -> bool:
        return not self.diverged and all(t is not None for t in self.settling)

    @property
    def settling_max(self) -> float | None:
        """The settling time of the slower joint, None if diverged or not settled."""
        return max(self.settling) if self.settled else None


def _rms(values: np.ndarray) -> list[float]:
    return np.sqrt(np.mean(values**2, axis=0)).tolist() if values.size else [math.nan] * values.shape[1]


def run_case(job: tuple[Case, float, float | None, bool]) -> Run:
    """Simulate one case at one torque limit; the worker function of the pool."""
    case, tau_max, duration, keep_trace = job
    config = build(case.values(tau_max, duration))
    return measure(case.key, tau_max, config, simulate(config), keep_trace)


def measure(key: str, tau_max: float, config, trace, keep_trace: bool) -> Run:
    """The summary of ``trace``, the run of ``config`` (its arrays too if ``keep_trace``)."""
    bounds = fixed_time_bounds(config)
    run = Run(key, tau_max, config.steps * config.control_period, trace.diverged,
              bound_total=bounds.total, bound_to_band=bounds.total_to_band)
    if trace.diverged:
        run.diverged_time = trace.diverged_state["time_s"]
        return run
    band = config.values["metrics.settling_band"]
    error = trace.error
    steady = trace.time >= trace.time[-1] - STEADY_WINDOW
    late = trace.time >= ESTIMATE_SKIP
    estimate_error = trace.disturbance_estimate - trace.true_disturbance
    run.settling = settling_time(trace.time, error, band)
    run.velocity_settling = settling_time(trace.time, trace.velocity - trace.desired_velocity, band)
    run.steady_error = np.max(np.abs(error[steady]), axis=0).tolist()
    run.metrics = performance_metrics(error, trace.applied_torque)
    run.peak_command = np.max(np.abs(trace.command), axis=0).tolist()
    run.peak_applied = np.max(np.abs(trace.applied_torque), axis=0).tolist()
    run.saturated_fraction = float(np.mean(np.any(np.abs(trace.command) > config.torque_limit, axis=1)))
    run.estimate_rms = _rms(estimate_error[late])
    run.estimate_rms_start = _rms(estimate_error[~late])
    if keep_trace:
        run.trace = {name: (trace.time if name == "time" else getattr(trace, name)) for name in TRACE_FIELDS}
    return run


@dataclass
class StudyResult:
    cases: list[Case]
    sweep: tuple[float, ...]
    runs: dict[tuple[str, float], Run]  # (case key, tau_max) -> run of the paper's horizon
    long_runs: dict[tuple[str, float], Run]  # [80, 80] rad runs of LONG_DURATION
    quick: bool
    elapsed: float
    robustness: RobustnessResult | None = None

    def run(self, key: str, tau_max: float = DEFAULT_TAU_MAX) -> Run:
        return self.runs[(key, tau_max)]

    def longest_run(self, key: str, tau_max: float = DEFAULT_TAU_MAX) -> Run:
        """The LONG_DURATION run of the case if there is one, else the run of the paper's horizon."""
        return self.long_runs.get((key, tau_max)) or self.run(key, tau_max)

    def case(self, key: str) -> Case:
        return next(case for case in self.cases if case.key == key)


def progress_bar(done: int, total: int, started: float, stream=sys.stderr, width: int = 30) -> None:
    """One carriage-returned line: [#####     ] 12/84 runs, 3.1 s."""
    filled = int(width * done / max(total, 1))
    stream.write(f"\r[{'#' * filled}{' ' * (width - filled)}] {done}/{total} runs, {wallclock.monotonic() - started:.1f} s")
    if done == total:
        stream.write("\n")
    stream.flush()


def run_study(quick: bool = False, workers: int = 2,
              progress: Callable[[int, int, float], None] | None = progress_bar,
              robustness: RobustnessPlan | None = None) -> StudyResult:
    """Every case at every tau_max of the sweep, plus the long [80, 80] rad runs (not in quick),
    then the ``robustness`` plan's runs (in this process in quick, else on ``workers``).

    quick: tau_max in QUICK_SWEEP, QUICK_DURATION runs except from [80, 80] rad (the paper's
    10 s), no long runs.
    """
    started = wallclock.monotonic()
    cases = study_cases()
    sweep = QUICK_SWEEP if quick else FULL_SWEEP
    jobs: list[tuple[Case, float, float | None, bool]] = []
    for tau_max in sweep:
        for case in cases:
            duration = QUICK_DURATION if quick and case.group != LONG_GROUP else None
            jobs.append((case, tau_max, duration, tau_max == DEFAULT_TAU_MAX))
    long_jobs = [] if quick else [
        (case, tau_max, LONG_DURATION, False) for tau_max in sweep for case in cases if case.group == LONG_GROUP
    ]
    all_jobs = jobs + long_jobs
    # Longest first, so that the workers finish together.
    order = sorted(range(len(all_jobs)), key=lambda i: -(all_jobs[i][2] or PAPER_DURATION))
    total = len(all_jobs) + (robustness.total if robustness else 0)
    # Compile the kernels into numba's disk cache once here, so that the workers load them rather
    # than each compiling them.
    simulate(build({"duration": 0.002}))
    counted = (lambda done: progress(done, total, started)) if progress else None
    in_order = pool_map(run_case, [all_jobs[i] for i in order], workers, counted)
    results: list[Run | None] = [None] * len(all_jobs)
    for index, run in zip(order, in_order):
        results[index] = run
    runs = {(job[0].key, job[1]): results[i] for i, job in enumerate(jobs)}
    long_runs = {(job[0].key, job[1]): results[len(jobs) + i] for i, job in enumerate(long_jobs)}
    robust = None
    if robustness:
        counted = (lambda done, _: progress(len(all_jobs) + done, total, started)) if progress else None
        robust = run_robustness(robustness, workers=1 if quick else workers, progress=counted)
    return StudyResult(cases, sweep, runs, long_runs, quick, wallclock.monotonic() - started, robust)


# ----------------------------------------------------------------------------- what is measured

Values = tuple[float, ...]  # one value per joint, or a single value for the whole arm


@dataclass(frozen=True)
class Quantity:
    """A measured quantity of a run: ``of`` maps a run that did not diverge to its values.

    ``settling``: a settling time, inf where the run did not settle by its end. A diverged run
    never settles (inf); any other quantity of it is not measured (None).
    """

    name: str
    unit: str
    of: Callable[[Run], Sequence[float]]
    settling: bool = False

    def value(self, run: Run) -> Values | None:
        if run.diverged:
            return (math.inf,) if self.settling else None
        return tuple(float(value) for value in self.of(run))

    def format(self, values: Values | None, run: Run) -> str:
        if run.diverged:
            return f"diverged at {run.diverged_time:.3f} s"
        if self.settling:
            text = "/".join("not settled" if math.isinf(value) else f"{value:.3f}" for value in values)
            return text + (" s" if all(math.isfinite(value) for value in values) else f" (in {run.duration:g} s)")
        text = f"{values[0]:.4g}" if len(values) == 1 else _vec(values)
        return f"{text} {self.unit}".rstrip()


def _settling_times(times: Iterable[float | None]) -> list[float]:
    return [math.inf if time is None else time for time in times]


SETTLING = Quantity("settling time", "s", lambda run: _settling_times(run.settling), settling=True)
SLOWER_SETTLING = Quantity("settling time of the slower joint", "s",
                           lambda run: [max(_settling_times(run.settling))], settling=True)
VELOCITY_SETTLING = Quantity("velocity error settling time", "s",
                             lambda run: _settling_times(run.velocity_settling), settling=True)
TOTAL_IAE = Quantity("IAE of both joints", "", lambda run: [sum(run.metrics["IAE"])])
TOTAL_AAE = Quantity("AAE of both joints", "", lambda run: [sum(run.metrics["AAE"])])
ECI = Quantity("ECI", "N m", lambda run: run.metrics["ECI"])
AECI = Quantity("AECI", "N m", lambda run: run.metrics["AECI"])
AICE = Quantity("AICE", "N m", lambda run: run.metrics["AICE"])
PEAK_COMMAND = Quantity("peak unsaturated command", "N m", lambda run: [max(run.peak_command)])
STEADY_ERROR = Quantity("steady error", "rad", lambda run: [max(run.steady_error)])
LATE_ESTIMATE_ERROR = Quantity(f"RMS(d_hat - d) for t >= {ESTIMATE_SKIP:g} s", "rad/s^2",
                               lambda run: run.estimate_rms)
EARLY_ESTIMATE_ERROR = Quantity(f"RMS(d_hat - d) for t < {ESTIMATE_SKIP:g} s", "rad/s^2",
                                lambda run: run.estimate_rms_start)


# ----------------------------------------------------------------------------- what it is held against


@dataclass(frozen=True)
class Bound:
    """The most a subject's value may be (per joint, or one for all) and how the report names it.

    ``strict``: the value must be below the bound, not merely at most it.
    """

    values: Values | None  # None: not measured (the reference run diverged)
    text: str
    strict: bool = False


Lookup = Callable[[str], Run]  # case key -> the run judged at this tau_max and horizon


@dataclass(frozen=True)
class Figure:
    """At most the claim's number(s), plus ``tolerance``; ``strict``: below."""

    tolerance: float = 0.0
    strict: bool = False

    def bound(self, quantity: Quantity, run: Run, lookup: Lookup, figure: Values) -> Bound | None:
        text = " / ".join(f"{value:g}" for value in figure) + (f" + {self.tolerance:g}" if self.tolerance else "")
        return Bound(tuple(value + self.tolerance for value in figure), f"{text} {quantity.unit}".rstrip(), self.strict)


@dataclass(frozen=True)
class Reference:
    """At most the same quantity of the run of case ``key``; ``strict``: below."""

    key: str
    strict: bool = False

    def bound(self, quantity: Quantity, run: Run, lookup: Lookup, figure: Values) -> Bound | None:
        reference = lookup(self.key)
        values = quantity.value(reference)
        return Bound(values, f"{self.key} {quantity.format(values, reference)}", self.strict)


@dataclass(frozen=True)
class Cut:
    """Lower than the run of case ``key`` by at least the claim's percentage(s), less ``tolerance``."""

    key: str
    tolerance: float = 0.0

    def bound(self, quantity: Quantity, run: Run, lookup: Lookup, figure: Values) -> Bound | None:
        reference = lookup(self.key)
        reference_values = quantity.value(reference)
        text = f"{self.key} {quantity.format(reference_values, reference)}"
        if reference_values is None:
            return Bound(None, text)
        needed = tuple(percent - self.tolerance for percent in figure)
        measured = quantity.value(run)
        if measured is not None:
            text += ": cut " + " / ".join(f"{_reduction(value, limit):.1f} %"
                                          for value, limit in _joints(measured, reference_values))
        text += ", needed " + " / ".join(f"{percent:g} %" for percent in needed)
        return Bound(tuple(value * (1.0 - percent / 100.0) for value, percent in _joints(reference_values, needed)), text)


@dataclass(frozen=True)
class Within:
    """At most the claim's percentage above the same quantity of the run of case ``key``."""

    key: str

    def bound(self, quantity: Quantity, run: Run, lookup: Lookup, figure: Values) -> Bound | None:
        reference = lookup(self.key)
        values = quantity.value(reference)
        text = f"{self.key} {quantity.format(values, reference)} + {figure[0]:g} %"
        return Bound(None if values is None else tuple(value * (1.0 + figure[0] / 100.0) for value in values), text)


@dataclass(frozen=True)
class TorqueLimit:
    """At most the run's torque limit tau_max."""

    def bound(self, quantity: Quantity, run: Run, lookup: Lookup, figure: Values) -> Bound | None:
        return Bound((run.tau_max,), f"tau_max {_tau(run.tau_max)}")


@dataclass(frozen=True)
class FixedTimeBound:
    """At most Theorem 3's T plus the band time; None (not judged) where the controller has no finite T."""

    def bound(self, quantity: Quantity, run: Run, lookup: Lookup, figure: Values) -> Bound | None:
        if not math.isfinite(run.bound_to_band):
            return None
        return Bound((run.bound_to_band,), f"T + band time {run.bound_to_band:.3g} s")


# A limit's ``bound(quantity, run, lookup, figure)`` is the Bound of one subject run, or None
# where the limit does not cover that run.
Limit = Figure | Reference | Cut | Within | TorqueLimit | FixedTimeBound


def _joints(values: Values, bounds: Values) -> list[tuple[float, float]]:
    """Pairs joint by joint; a single value stands for every joint."""
    count = max(len(values), len(bounds))
    return [(values[0 if len(values) == 1 else joint], bounds[0 if len(bounds) == 1 else joint]) for joint in range(count)]


def _reduction(value: float, reference: float) -> float:
    return 100.0 * (1.0 - value / reference) if reference > 0 else math.nan


def judge(quantity: Quantity, values: Values | None, bound: Bound, horizon: float) -> bool | None:
    """Whether every value is at most its bound (below it if ``bound.strict``); None when undecided.

    Undecided: a value or the bound is not measured, or a run that did not settle stopped
    (at ``horizon`` seconds) before the time bound it is held against.
    """
    if values is None or bound.values is None:
        return None
    outcomes: list[bool | None] = []
    for value, limit in _joints(values, bound.values):
        if quantity.settling and math.isinf(value):
            outcomes.append(False if horizon >= limit else None)
        else:
            outcomes.append(value < limit if bound.strict else value <= limit)
    return all_hold(outcomes)


def all_hold(outcomes: Iterable[bool | None]) -> bool | None:
    """False if any outcome is False, else None if any is None (or there is none), else True."""
    outcomes = list(outcomes)
    if False in outcomes:
        return False
    if None in outcomes or not outcomes:
        return None
    return True


# ----------------------------------------------------------------------------- claims


@dataclass(frozen=True)
class Check:
    """``quantity`` of each case in ``subjects`` against ``limit``.

    ``longest``: judge the LONG_DURATION runs where the study has them (Theorem 3's bound can be
    longer than the paper's 10 s).
    """

    quantity: Quantity
    subjects: tuple[str, ...]
    limit: Limit
    longest: bool = False


@dataclass(frozen=True)
class Claim:
    """A statement of the paper and the checks it is judged on.

    ``statement`` has one ``{}`` placeholder per number in ``figure`` (the paper's numbers, or
    this study's reading of a word such as "significantly"); :attr:`text` fills them in.
    """

    key: str
    statement: str
    source: str
    checks: tuple[Check, ...]
    figure: Values = ()

    def __post_init__(self) -> None:
        placeholders = sum(1 for _, name, _, _ in Formatter().parse(self.statement) if name is not None)
        if placeholders != len(self.figure):
            raise ValueError(f"claim {self.key!r}: the statement has {placeholders} placeholder(s) "
                             f"for {len(self.figure)} number(s) in figure={self.figure}")

    @property
    def text(self) -> str:
        return self.statement.format(*self.figure)

    @property
    def case_keys(self) -> set[str]:
        """Every case the claim reads: the checks' subjects and their reference runs."""
        subjects = {key for check in self.checks for key in check.subjects}
        references = {getattr(check.limit, "key", None) for check in self.checks}
        return subjects | (references - {None})


VERDICT_WORDS = {True: "holds", False: "does not hold", None: "undecided"}


@dataclass(frozen=True)
class Verdict:
    """A claim judged at one torque limit: what was measured and whether the claim holds."""

    claim: Claim
    tau_max: float
    measured: str
    holds: bool | None  # None: undecided (a run diverged, or stopped before a time bound)

    @property
    def word(self) -> str:
        return VERDICT_WORDS[self.holds]


def _versus(subjects: tuple[str, ...], reference: str) -> tuple[Check, ...]:
    """Settling time and IAE of ``subjects`` at most those of ``reference``."""
    return tuple(Check(quantity, subjects, Reference(reference)) for quantity in (SLOWER_SETTLING, TOTAL_IAE))


def _lower_by(subject: str, references: tuple[str, ...]) -> tuple[Check, ...]:
    """IAE and AAE of ``subject`` lower than each reference's by at least the claim's percentage."""
    return tuple(Check(quantity, (subject,), Cut(reference)) for reference in references for quantity in (TOTAL_IAE, TOTAL_AAE))


PAPER_SCHEME_CASES = tuple(case.key for case in study_cases() if not case.beyond_paper)

PAPER_CLAIMS: tuple[Claim, ...] = (
    Claim("settle-c12", "From [1, 2] rad controllers 1 and 2 track within {:g} s", "Sec. 5, Fig. 3a/4a",
          (Check(SETTLING, ("s1-q12-c1", "s1-q12-c2"), Figure(SETTLING_TOLERANCE)),), figure=(0.4,)),
    Claim("settle-c3", "From [1, 2] rad controller 3 tracks within {:g} s", "Sec. 5, Fig. 3a/4a",
          (Check(SETTLING, ("s1-q12-c3",), Figure(SETTLING_TOLERANCE)),), figure=(0.7,)),
    Claim("better-than-c3", "Controllers 1 and 2 are better than 3 from any initial position (settling time and IAE)",
          "Sec. 5, Fig. 3-6, 9-12",
          _versus(("s1-q12-c1", "s1-q12-c2"), "s1-q12-c3") + _versus(("s1-q80-c1", "s1-q80-c2"), "s1-q80-c3")),
    Claim("iae-c1", "Controller 1's IAE and AAE are significantly (read: >= {:g} %) lower than controllers 2's and 3's",
          "Sec. 5, Fig. 9-12",
          _lower_by("s1-q12-c1", ("s1-q12-c2", "s1-q12-c3")) + _lower_by("s1-q80-c1", ("s1-q80-c2", "s1-q80-c3")),
          figure=(10.0,)),
    Claim("torque-within", "The initial torques of controllers 1 and 2 are within what the actuator can bear "
          "(peak unsaturated command <= tau_max)", "Sec. 5, Fig. 7",
          (Check(PEAK_COMMAND, ("s1-q12-c1", "s1-q12-c2", "s1-q80-c1", "s1-q80-c2"), TorqueLimit()),)),
    Claim("observer", "Controller 1's observer estimates the lumped disturbance more accurately and faster "
          "than controller 3's (from [1, 2] rad)", "Sec. 5, Fig. 8",
          (Check(LATE_ESTIMATE_ERROR, ("s1-q12-c1",), Reference("s1-q12-c3", strict=True)),
           Check(EARLY_ESTIMATE_ERROR, ("s1-q12-c1",), Reference("s1-q12-c3", strict=True)))),
    Claim("s2-1s", "Scenario 2: controller 1's position error converges within {:g} s", "Sec. 5, Fig. 24",
          (Check(SETTLING, ("s2-c1",), Figure(SETTLING_TOLERANCE)),), figure=(1.0,)),
    Claim("s2-1s-velocity", "Scenario 2: controller 1's velocity error converges within {:g} s (band 0.01 rad/s)",
          "Sec. 5, Fig. 25", (Check(VELOCITY_SETTLING, ("s2-c1",), Figure(SETTLING_TOLERANCE)),), figure=(1.0,)),
    Claim("s2-vs-c4", "Scenario 2: controller 1 converges faster than controller 4", "Sec. 5, Fig. 22-25",
          (Check(SLOWER_SETTLING, ("s2-c1",), Reference("s2-c4", strict=True)),)),
    Claim("aice", "The FTSC reduces AICE by {:g} % (joint 1) and {:g} % (joint 2) (controller 1 vs 2)",
          "Sec. 5, Fig. 21", (Check(AICE, ("s2-c1",), Cut("s2-c2", PERCENT_TOLERANCE)),), figure=(88.219, 52.9)),
    Claim("eci", "The FTSC reduces the control input (ECI, AECI; controller 1 vs 2)", "Sec. 5, Fig. 19-20",
          (Check(ECI, ("s2-c1",), Reference("s2-c2", strict=True)),
           Check(AECI, ("s2-c1",), Reference("s2-c2", strict=True)))),
    Claim("theorem3", "Theorem 3: the error settles within T <= T_DO + T_a + T_r + T_s (+ band time) from any "
          "initial state", "Sec. 4, Theorem 3",
          (Check(SLOWER_SETTLING, PAPER_SCHEME_CASES, FixedTimeBound(), longest=True),)),
)

CHATTERING_TARGETS: tuple[Claim, ...] = (
    Claim("chattering-aice", "AICE cut against controller 2 >= {:g} % (joint 1) and >= {:g} % (joint 2)",
          "chattering option", (Check(AICE, ("s2-c1-chat",), Cut("s2-c2")),), figure=(88.0, 53.0)),
    Claim("chattering-settling", "settling within {:g} % of controller 1's", "chattering option",
          (Check(SETTLING, ("s2-c1-chat",), Within("s2-c1")),), figure=(10.0,)),
    Claim("chattering-steady", "steady error < {:g} rad", "chattering option",
          (Check(STEADY_ERROR, ("s2-c1-chat",), Figure(strict=True)),), figure=(1e-3,)),
)


def _judged_run(result: StudyResult, tau_max: float, longest: bool, key: str) -> Run:
    return result.longest_run(key, tau_max) if longest else result.run(key, tau_max)


def evaluate_claims(result: StudyResult, tau_max: float = DEFAULT_TAU_MAX,
                    claims: Iterable[Claim] = PAPER_CLAIMS) -> list[Verdict]:
    """Every claim judged on the runs at ``tau_max``: it holds if every check holds on every subject."""
    verdicts = []
    for claim in claims:
        outcomes: list[bool | None] = []
        notes: list[str] = []
        for check in claim.checks:
            lookup = partial(_judged_run, result, tau_max, check.longest)
            parts = []
            for subject in check.subjects:
                run = lookup(subject)
                bound = check.limit.bound(check.quantity, run, lookup, claim.figure)
                if bound is None:  # the limit does not cover this run
                    continue
                values = check.quantity.value(run)
                outcomes.append(judge(check.quantity, values, bound, run.duration))
                parts.append(f"{subject} {check.quantity.format(values, run)} vs {bound.text}")
            horizon = f" (the {LONG_DURATION:g} s run where a case has one)" if check.longest and result.long_runs else ""
            notes.append(f"{check.quantity.name}{horizon}: " + ", ".join(parts))
        verdicts.append(Verdict(claim, tau_max, "; ".join(notes), all_hold(outcomes)))
    return verdicts


def _time_text(value: float | None) -> str:
    return "not settled" if value is None else f"{value:.3f}"


def _vec(values: Iterable[float]) -> str:
    return "[" + ", ".join(f"{value:.4g}" for value in values) + "]"


def _tau(value: float) -> str:
    return "no limit" if math.isinf(value) else f"{value:g} N m"


def _settling_text(run: Run) -> str:
    """Per joint settling times of a run, or when it diverged."""
    return SETTLING.format(SETTLING.value(run), run)


def _slower_settling_text(run: Run, with_duration: bool = True) -> str:
    if run.diverged:
        return f"diverged at {run.diverged_time:.3f} s"
    if run.settled:
        return f"{run.settling_max:.3f} s"
    return f"not settled in {run.duration:g} s" if with_duration else "not settled"


# ----------------------------------------------------------------------------- report


def _bounds_table() -> list[str]:
    lines = ["| controller | T_DO (eq 29) | T_a (eq 40) | T_r (eq 46) | T_s (eq 49) | T (Theorem 3) | + band time |",
             "|---|---|---|---|---|---|---|"]

    def seconds(value: float) -> str:
        return f"{value:.3g} s" if math.isfinite(value) else "none"

    for variant in (1, 2, 3, 4):
        bounds = fixed_time_bounds(build({"controller.variant": variant}))
        lines.append(f"| {variant} | {seconds(bounds.observer)} | {seconds(bounds.compensator)} "
                     f"(printed {seconds(bounds.compensator_printed)}) | {seconds(bounds.reaching)} | "
                     f"{seconds(bounds.sliding)} (printed {seconds(bounds.sliding_printed)}) | "
                     f"{seconds(bounds.total)} | {seconds(bounds.band)} |")
    return lines


def _run_row(case: Case, run: Run) -> str:
    if run.diverged:
        return f"| {case.key} | {case.label} | diverged at {run.diverged_time:.3f} s | | | | | | | |"
    metrics = run.metrics
    return (f"| {case.key} | {case.label} | {'/'.join(_time_text(time) for time in run.settling)} | "
            f"{_vec(run.steady_error)} | {_vec(metrics['IAE'])} | {_vec(metrics['AAE'])} | {_vec(metrics['AECI'])} | "
            f"{_vec(metrics['AICE'])} | {_vec(run.peak_command)} | {100 * run.saturated_fraction:.1f} % |")


def _theorem_cell(run: Run, bound: float) -> str:
    if run.diverged:
        return "diverged"
    if not run.settled:
        return f"not settled in {run.duration:g} s" + (" (bound not reached)" if run.duration < bound else " - violated")
    return f"{run.settling_max:.3f} s " + ("within" if run.settling_max <= bound else "**violated**")


def _sweep_header(first: str, sweep: tuple[float, ...]) -> list[str]:
    return [f"| {first} | " + " | ".join(_tau(tau_max) for tau_max in sweep) + " |",
            "|---|" + "---|" * len(sweep)]


def write_report(result: StudyResult, out_dir: Path, figures: list[Path], command: str) -> Path:
    """DIR/report.md: claims at the default tau_max, their dependence on tau_max, every run,
    the theory's bounds against measured times, the two options, the robustness of controllers
    1-4 (if run) and the figures."""
    out_dir = Path(out_dir)
    sweep = result.sweep
    default_verdicts = evaluate_claims(result, DEFAULT_TAU_MAX)
    lines = [
        "# Section 5 of Nie et al. (2023), reproduced",
        "",
        f"Written by `{command}` in {result.elapsed:.1f} s"
        + (f" (quick: {QUICK_DURATION:g} s runs except from [80, 80] rad, tau_max in "
           f"{{{', '.join(f'{tau_max:g}' for tau_max in QUICK_SWEEP)}}}, no long runs)." if result.quick else "."),
        (f"Settling time: first time after which |e_i| <= metrics.settling_band (0.01 rad) to the end of the run, "
         f"per joint (joint 1/joint 2). Steady error: max |e_i| over the last {STEADY_WINDOW:g} s. Metrics eq 57-61 "
         f"on the applied torque sat(tau), 1 kHz samples. A settling time read from the paper holds if measured <= "
         f"it + {SETTLING_TOLERANCE:g} s; a printed reduction holds if measured >= it - {PERCENT_TOLERANCE:g} "
         f"percentage point. A run that did not settle refutes a time bound only if it ran at least that long, "
         f"else the claim is undecided. A diverged run never settles; its other quantities are not measured, so a "
         f"claim judged on them is undecided. Default tau_max = {DEFAULT_TAU_MAX:g} N m per joint."),
        "",
        f"## Claims at tau_max = {_tau(DEFAULT_TAU_MAX)}",
        "",
        "| claim | source | measured here | verdict |",
        "|---|---|---|---|",
    ]
    for verdict in default_verdicts:
        lines.append(f"| {verdict.claim.text} | {verdict.claim.source} | {verdict.measured} | {verdict.word} |")

    lines += ["", "## How each claim depends on tau_max", ""] + _sweep_header("claim", sweep)
    per_tau = {tau_max: evaluate_claims(result, tau_max) for tau_max in sweep}
    for index, claim in enumerate(PAPER_CLAIMS):
        lines.append(f"| {claim.text} | " + " | ".join(per_tau[tau_max][index].word for tau_max in sweep) + " |")
    lines += ["", "Settling time (slower joint) of every case against tau_max:", ""] + _sweep_header("case", sweep)
    for case in result.cases:
        cells = [_slower_settling_text(result.run(case.key, tau_max)) for tau_max in sweep]
        lines.append(f"| {case.key} ({case.label}) | " + " | ".join(cells) + " |")
    if result.long_runs:
        lines += ["", f"The [80, 80] rad cases run for {LONG_DURATION:g} s:", ""] + _sweep_header("case", sweep)
        for case in result.cases:
            if case.group == LONG_GROUP:
                cells = [_slower_settling_text(result.long_runs[(case.key, tau_max)], with_duration=False) for tau_max in sweep]
                lines.append(f"| {case.key} ({case.label}) | " + " | ".join(cells) + " |")

    lines += ["", f"## Every run at tau_max = {_tau(DEFAULT_TAU_MAX)}", "",
              "| case | | settling [s] | steady error [rad] | IAE | AAE | AECI [N m] | AICE [N m] | peak command [N m] | saturated |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for case in result.cases:
        lines.append(_run_row(case, result.run(case.key)))

    lines += ["", "## Theory: the fixed-time bounds against measured times", "",
              ("Bounds from `fts_control.analysis.theory.fixed_time_bounds` (kappa = 0.5; see its docstring for the reading "
               "of each garbled formula). 'band time' is this package's bound from |e| = delta to the 0.01 rad band "
               "(eq 50), not the paper's."), ""]
    lines += _bounds_table()
    lines += ["", "| case | T + band time | " + " | ".join(_tau(tau_max) for tau_max in sweep) + " |",
              "|---|---|" + "---|" * len(sweep)]
    for case in result.cases:
        bound = result.run(case.key).bound_to_band
        if math.isfinite(bound):
            cells = [_theorem_cell(result.longest_run(case.key, tau_max), bound) for tau_max in sweep]
            lines.append(f"| {case.key} | {bound:.3g} s | " + " | ".join(cells) + " |")

    lines += ["", "## Chattering option", "",
              f"`{_overrides(CHATTERING_OPTION)}`: sign(s) in the reaching law (eq 33) replaced by sat(s / "
              f"{CHATTERING_OPTION['reaching.boundary_layer']:g}). Targets (scenario 2): "
              + "; ".join(target.text for target in CHATTERING_TARGETS) + ".", "",
              "| tau_max | AICE cut joint 1 / joint 2 | settling (option vs controller 1) [s] | steady error [rad] | targets |",
              "|---|---|---|---|---|"]
    for tau_max in sweep:
        option, controller1, controller2 = (result.run(key, tau_max) for key in ("s2-c1-chat", "s2-c1", "s2-c2"))
        met = all_hold(verdict.holds for verdict in evaluate_claims(result, tau_max, CHATTERING_TARGETS))
        targets = {True: "met", False: "not met", None: "undecided"}[met]
        if option.diverged or controller1.diverged or controller2.diverged:
            lines.append(f"| {_tau(tau_max)} | a run diverged | | | {targets} |")
            continue
        cut = [_reduction(value, reference) for value, reference in zip(option.metrics["AICE"], controller2.metrics["AICE"])]
        lines.append(f"| {_tau(tau_max)} | {cut[0]:.1f} % / {cut[1]:.1f} % | "
                     f"{'/'.join(_time_text(time) for time in option.settling)} vs "
                     f"{'/'.join(_time_text(time) for time in controller1.settling)} | "
                     f"{_vec(option.steady_error)} | {targets} |")

    lines += ["", "## Saturation option", "",
              (f"`{_overrides(SATURATION_OPTION)}`: the far field of eq 31 saturated, "
               "s = de + sat_v(C1 Z(e) + C2 Sig^mu3(e)), so that reaching s = 0 asks for a closing rate of at most "
               "v rad/s. Controller 1 from [80, 80] rad:"), "",
              "| tau_max | paper's scheme | with the option | peak applied [N m] | command clipped |",
              "|---|---|---|---|---|"]
    for tau_max in sweep:
        paper, option = result.run("s1-q80-c1", tau_max), result.run("s1-q80-c1-sat", tau_max)
        peak = "" if option.diverged else _vec(option.peak_applied)
        clipped = "" if option.diverged else f"{100 * option.saturated_fraction:.1f} % of samples"
        lines.append(f"| {_tau(tau_max)} | {_settling_text(paper)} | {_settling_text(option)} | {peak} | {clipped} |")

    if result.robustness:
        figure = next((path.name for path in figures if path.name == ROBUSTNESS_FIGURE), None)
        lines += [""] + robustness_section(result.robustness, figure=figure)
    lines += ["", "## Figures", ""]
    lines += [f"- [{path.name}]({path.name})" for path in figures]
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _overrides(values: dict[str, Any]) -> str:
    return ", ".join(f"{name}={value}" for name, value in values.items())
