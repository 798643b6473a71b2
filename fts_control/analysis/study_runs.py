"""Running the Section 5 study: :func:`run_study` runs the cases of
:func:`~fts_control.analysis.study_cases.study_cases` at every torque limit of the sweep (two
worker processes; each run is one compiled :func:`fts_control.simulation.loop.simulate`), keeps the
traces of the runs at the schema's default tau_max for the figures, then, given a
:class:`~fts_control.analysis.robustness.RobustnessPlan`, controllers 1-4 under the same sampled
uncertainty through the Monte Carlo engine (:mod:`fts_control.analysis.robustness`), and returns a
:class:`StudyResult`. The cases themselves do not go through that engine: its table has no
unsaturated command, velocity settling time, observer error or trace, which the claims and the
figures read. :func:`measure` turns one trace into a :class:`Run`.
"""

from __future__ import annotations

import math
import sys
import time as wallclock
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..core.parameters import build
from .metrics import performance_metrics, settling_time
from ..simulation.loop import simulate
from .theory import fixed_time_bounds
from .pool import pool_map
from .robustness import RobustnessPlan, RobustnessResult, run_robustness
from .study_cases import (
    DEFAULT_TAU_MAX, FULL_SWEEP, LONG_DURATION, LONG_GROUP, PAPER_DURATION, QUICK_DURATION, QUICK_SWEEP, Case, study_cases,
)

STEADY_WINDOW = 1.0  # [s] steady error = max |e_i| over the last second of a run
ESTIMATE_SKIP = 1.0  # [s] observer accuracy: RMS(d_hat - d) over t >= this, speed over t < this
TRACE_FIELDS = ("time", "position", "velocity", "desired_position", "desired_velocity", "command",
                "applied_torque", "disturbance_estimate", "true_disturbance", "eta")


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
