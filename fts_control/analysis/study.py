"""The Section 5 study: every case of the paper's comparison, a tau_max sweep, the two options.

:func:`run_study` runs the cases of :func:`study_cases` at every torque limit of the sweep (two
worker processes; each run is one compiled :func:`fts_control.simulation.simulate`), keeps the
traces of the runs at the schema's default tau_max for the figures, and returns a
:class:`StudyResult`. :func:`evaluate_claims` turns the summaries into the claims table of the
report; :mod:`fts_control.analysis.figures` draws the figures; :func:`write_report` writes
``report.md``. A diverged run (``trace.diverged``) is reported as diverged, never as numbers.
"""

from __future__ import annotations

import math
import multiprocessing
import sys
import time as wallclock
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from ..config_files import scenario_file
from ..core.parameters import PARAMETERS, build, load_parameter_file
from ..metrics import performance_metrics, settling_time
from ..simulation import simulate
from ..theory import fixed_time_bounds

# The two options beyond the paper, at the values this study measured (docs/study.md).
CHATTERING_OPTION: dict[str, Any] = {"reaching.boundary_layer": 0.01}
SATURATION_OPTION: dict[str, Any] = {"surface.velocity_limit": 20.0}

FULL_SWEEP = (50.0, 100.0, 200.0, 500.0, 1000.0, math.inf)
QUICK_SWEEP = (200.0, math.inf)
DEFAULT_TAU_MAX = float(PARAMETERS["tau_max"].default[0])
LONG_DURATION = 60.0  # [s] the [80, 80] rad runs that do not settle within 10 s
STEADY_WINDOW = 1.0  # [s] steady error = max |e_i| over the last second of a run
ESTIMATE_SKIP = 1.0  # [s] observer accuracy: RMS(d_hat - d) over t >= this
SETTLING_TOLERANCE = 0.1  # [s] a printed settling time "holds" if measured <= printed + this
TRACE_FIELDS = ("time", "position", "velocity", "desired_position", "desired_velocity", "command",
                "applied_torque", "disturbance_estimate", "true_disturbance", "eta")


@dataclass(frozen=True)
class Case:
    """One configuration of the study; ``overrides`` are on top of config/scenarioN.yaml."""

    key: str
    label: str
    group: str
    scenario: int
    overrides: dict

    def values(self, tau_max: float, duration: float | None = None) -> dict[str, Any]:
        values = load_parameter_file(scenario_file(self.scenario))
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


def study_cases() -> list[Case]:
    """Section 5's cases, then the options (controller 1 with each option)."""
    cases = []
    for group, q0 in (("s1-q12", [1.0, 2.0]), ("s1-q80", [80.0, 80.0])):
        for variant in (1, 2, 3):
            cases.append(Case(f"{group}-c{variant}", f"controller {variant}", group, 1,
                              {"controller.variant": variant, "initial_position": q0}))
    cases.append(Case("s1-q80-c1-sat", "controller 1 + saturation option", "s1-q80", 1,
                      {"controller.variant": 1, "initial_position": [80.0, 80.0], **SATURATION_OPTION}))
    cases += [
        Case("s2-c1", "controller 1", "s2", 2, {"controller.variant": 1}),
        Case("s2-c1-nocomp", "controller 1 without FTSC", "s2", 2, {"controller.variant": 1, "compensator.enabled": False}),
        Case("s2-c2", "controller 2", "s2", 2, {"controller.variant": 2}),
        Case("s2-c4", "controller 4", "s2", 2, {"controller.variant": 4}),
        Case("s2-c1-chat", "controller 1 + chattering option", "s2", 2, {"controller.variant": 1, **CHATTERING_OPTION}),
    ]
    return cases


@dataclass
class Run:
    """The summary of one simulated run (and its trace arrays when kept)."""

    key: str
    tau_max: float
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
    trace = simulate(config)
    bounds = fixed_time_bounds(config)
    run = Run(case.key, tau_max, config.steps * config.control_period, trace.diverged,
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

    def run(self, key: str, tau_max: float = DEFAULT_TAU_MAX) -> Run:
        return self.runs[(key, tau_max)]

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
              progress: Callable[[int, int, float], None] | None = progress_bar) -> StudyResult:
    """Every case at every tau_max of the sweep, plus the long [80, 80] rad runs (not in quick).

    quick: tau_max in {200, inf}, 3 s runs except from [80, 80] rad (10 s), no long runs.
    """
    started = wallclock.monotonic()
    cases = study_cases()
    sweep = QUICK_SWEEP if quick else FULL_SWEEP
    jobs: list[tuple[Case, float, float | None, bool]] = []
    for tau_max in sweep:
        for case in cases:
            duration = 3.0 if quick and case.group != "s1-q80" else None
            jobs.append((case, tau_max, duration, tau_max == DEFAULT_TAU_MAX))
    long_jobs = [] if quick else [
        (case, tau_max, LONG_DURATION, False) for tau_max in sweep for case in cases if case.group == "s1-q80"
    ]
    all_jobs = jobs + long_jobs
    # Longest first, so that the two workers finish together.
    order = sorted(range(len(all_jobs)), key=lambda i: -(all_jobs[i][2] or 10.0))
    results: list[Run | None] = [None] * len(all_jobs)
    # Compile (or load the cached kernels) once here, so that forked workers inherit them.
    simulate(build({"duration": 0.002}))
    context = multiprocessing.get_context("fork" if sys.platform.startswith("linux") else "spawn")
    with context.Pool(max(1, workers)) as pool:
        for done, (index, run) in enumerate(pool.imap_unordered(_indexed_run, [(i, all_jobs[i]) for i in order]), 1):
            results[index] = run
            if progress:
                progress(done, len(all_jobs), started)
    runs = {(job[0].key, job[1]): results[i] for i, job in enumerate(jobs)}
    long_runs = {(job[0].key, job[1]): results[len(jobs) + i] for i, job in enumerate(long_jobs)}
    return StudyResult(cases, sweep, runs, long_runs, quick, wallclock.monotonic() - started)


def _indexed_run(item):
    index, job = item
    return index, run_case(job)


# ----------------------------------------------------------------------------- claims


@dataclass
class Claim:
    """A statement of Section 5, what this package measures and whether it holds."""

    key: str
    text: str
    source: str
    measured: str
    holds: bool | None  # None: cannot be decided (e.g. needs a run that diverged)


def _fmt_time(run: Run) -> str:
    if run.diverged:
        return f"diverged at {run.diverged_time:.3f} s"
    return "/".join("not settled" if t is None else f"{t:.3f}" for t in run.settling) + (
        " s" if run.settled else f" (in {run.duration:g} s)")


def _iae(run: Run) -> float:
    return float(sum(run.metrics["IAE"]))


def _reduction(value: float, reference: float) -> float:
    return 100.0 * (1.0 - value / reference) if reference > 0 else math.nan


def evaluate_claims(result: StudyResult, tau_max: float = DEFAULT_TAU_MAX) -> list[Claim]:
    """The claims of Section 5 (and Theorem 3) at one torque limit of the sweep."""
    r = lambda key: result.run(key, tau_max)  # noqa: E731
    claims: list[Claim] = []
    tol = SETTLING_TOLERANCE

    def settling_claim(key, text, keys, printed):
        runs = [r(k) for k in keys]
        measured = "; ".join(f"c{k[-1]}: {_fmt_time(x)}" for k, x in zip(keys, runs))
        holds = all(x.settled and x.settling_max <= printed + tol for x in runs)
        claims.append(Claim(key, text, "Sec. 5, Fig. 3a/4a", measured, holds))

    settling_claim("settle-c12", "From [1, 2] rad controllers 1 and 2 track within 0.4 s",
                   ["s1-q12-c1", "s1-q12-c2"], 0.4)
    settling_claim("settle-c3", "From [1, 2] rad controller 3 tracks within 0.7 s", ["s1-q12-c3"], 0.7)

    parts, holds = [], True
    for group in ("s1-q12", "s1-q80"):
        c1, c2, c3 = (r(f"{group}-c{v}") for v in (1, 2, 3))
        q0 = "[1, 2]" if group == "s1-q12" else "[80, 80]"
        if any(x.diverged for x in (c1, c2, c3)):
            parts.append(f"{q0}: " + ", ".join(f"c{v} {_fmt_time(x)}" for v, x in zip((1, 2, 3), (c1, c2, c3))))
            holds = False if c1.diverged or c2.diverged else holds
            continue
        parts.append(f"{q0}: settling c1/c2/c3 {_short(c1)}/{_short(c2)}/{_short(c3)}, "
                     f"IAE {_iae(c1):.4g}/{_iae(c2):.4g}/{_iae(c3):.4g}")
        for x in (c1, c2):
            better_time = x.settled and (not c3.settled or x.settling_max <= c3.settling_max)
            holds = holds and better_time and _iae(x) <= _iae(c3)
    claims.append(Claim("better-than-c3", "Controllers 1 and 2 are better than 3 from any initial position "
                        "(settling time and IAE)", "Sec. 5, Fig. 3-6, 9-12", "; ".join(parts), holds))

    parts, holds = [], True
    for group in ("s1-q12", "s1-q80"):
        c1, c2, c3 = (r(f"{group}-c{v}") for v in (1, 2, 3))
        q0 = "[1, 2]" if group == "s1-q12" else "[80, 80]"
        if any(x.diverged for x in (c1, c2, c3)):
            parts.append(f"{q0}: a run diverged")
            holds = False
            continue
        parts.append(f"{q0}: IAE c1 {_iae(c1):.4g} vs c2 {_iae(c2):.4g}, c3 {_iae(c3):.4g}; "
                     f"AAE c1 {sum(c1.metrics['AAE']):.4g} vs c2 {sum(c2.metrics['AAE']):.4g}, c3 {sum(c3.metrics['AAE']):.4g}")
        holds = holds and _iae(c1) <= 0.9 * min(_iae(c2), _iae(c3))
    claims.append(Claim("iae-c1", "Controller 1's IAE and AAE are significantly (read: >= 10 %) lower than "
                        "controllers 2's and 3's", "Sec. 5, Fig. 9-12", "; ".join(parts), holds))

    parts, holds = [], True
    for group in ("s1-q12", "s1-q80"):
        for v in (1, 2):
            x = r(f"{group}-c{v}")
            if x.diverged:
                parts.append(f"{group} c{v}: diverged")
                holds = False
                continue
            parts.append(f"{'[1, 2]' if group == 's1-q12' else '[80, 80]'} c{v}: {max(x.peak_command):.4g} N m")
            holds = holds and max(x.peak_command) <= tau_max
    claims.append(Claim("torque-within", "The initial torques of controllers 1 and 2 are within what the "
                        "actuator can bear (peak unsaturated command <= tau_max)",
                        "Sec. 5, Fig. 7", "; ".join(parts), holds))

    c1, c3 = r("s1-q12-c1"), r("s1-q12-c3")
    if c1.diverged or c3.diverged:
        claims.append(Claim("observer", "Controller 1's observer estimates the lumped disturbance more accurately "
                            "and faster than controller 3's", "Sec. 5, Fig. 8", "a run diverged", None))
    else:
        late = all(a < b for a, b in zip(c1.estimate_rms, c3.estimate_rms))
        start = all(a < b for a, b in zip(c1.estimate_rms_start, c3.estimate_rms_start))
        claims.append(Claim(
            "observer", "Controller 1's observer estimates the lumped disturbance more accurately and faster "
            "than controller 3's (from [1, 2] rad)", "Sec. 5, Fig. 8",
            f"RMS(d_hat - d) for t >= {ESTIMATE_SKIP:g} s c1 {_vec(c1.estimate_rms)} vs c3 {_vec(c3.estimate_rms)}; "
            f"t < {ESTIMATE_SKIP:g} s c1 {_vec(c1.estimate_rms_start)} vs c3 {_vec(c3.estimate_rms_start)} rad/s^2",
            late and start))

    c1, c4 = r("s2-c1"), r("s2-c4")
    claims.append(Claim("s2-1s", "Scenario 2: controller 1's position error converges within 1 s",
                        "Sec. 5, Fig. 24", f"position {_fmt_time(c1)}",
                        (not c1.diverged) and c1.settled and c1.settling_max <= 1.0))
    claims.append(Claim("s2-1s-velocity", "Scenario 2: controller 1's velocity error converges within 1 s "
                        "(band 0.01 rad/s)", "Sec. 5, Fig. 25",
                        "diverged" if c1.diverged else
                        "velocity " + "/".join(_t(t) for t in c1.velocity_settling) + " s",
                        (not c1.diverged) and all(t is not None and t <= 1.0 for t in c1.velocity_settling)))
    claims.append(Claim("s2-vs-c4", "Scenario 2: controller 1 converges faster than controller 4",
                        "Sec. 5, Fig. 22-25", f"c1 {_fmt_time(c1)}; c4 {_fmt_time(c4)}",
                        c1.settled and (not c4.settled or c1.settling_max < c4.settling_max)
                        if not c1.diverged else False))

    c2 = r("s2-c2")
    nocomp = r("s2-c1-nocomp")
    if c1.diverged or c2.diverged:
        claims.append(Claim("aice", "The FTSC reduces AICE by 88.219 % (joint 1) and 52.9 % (joint 2)",
                            "Sec. 5, Fig. 21", "a run diverged", None))
        claims.append(Claim("eci", "The FTSC reduces the control input (ECI, AECI)", "Sec. 5, Fig. 19-20",
                            "a run diverged", None))
    else:
        cut = [_reduction(a, b) for a, b in zip(c1.metrics["AICE"], c2.metrics["AICE"])]
        cut_nc = ([_reduction(a, b) for a, b in zip(c1.metrics["AICE"], nocomp.metrics["AICE"])]
                  if not nocomp.diverged else None)
        claims.append(Claim(
            "aice", "The FTSC reduces AICE by 88.219 % (joint 1) and 52.9 % (joint 2) (controller 1 vs 2)",
            "Sec. 5, Fig. 21",
            f"AICE c1 {_vec(c1.metrics['AICE'])} vs c2 {_vec(c2.metrics['AICE'])} N m: "
            f"{cut[0]:.1f} % / {cut[1]:.1f} %" + (
                f" (vs controller 1 without FTSC: {cut_nc[0]:.1f} % / {cut_nc[1]:.1f} %)" if cut_nc else ""),
            cut[0] >= 88.219 - 1.0 and cut[1] >= 52.9 - 1.0))
        claims.append(Claim(
            "eci", "The FTSC reduces the control input (ECI, AECI; controller 1 vs 2)", "Sec. 5, Fig. 19-20",
            f"ECI c1 {_vec(c1.metrics['ECI'])} vs c2 {_vec(c2.metrics['ECI'])} N m",
            all(a < b for a, b in zip(c1.metrics["ECI"], c2.metrics["ECI"]))))

    held, parts = True, []
    for case in result.cases:
        if case.key.endswith(("-sat", "-chat")):
            continue
        x = r(case.key)
        if not math.isfinite(x.bound_to_band):
            continue
        if x.diverged or not x.settled:
            held = False
            parts.append(f"{case.key}: {_fmt_time(x)} vs T <= {x.bound_to_band:.3g} s")
        elif x.settling_max > x.bound_to_band:
            held = False
            parts.append(f"{case.key}: {x.settling_max:.3f} s > {x.bound_to_band:.3g} s")
    if not parts:
        parts.append("every fixed-time case settled within its bound")
    claims.append(Claim("theorem3", "Theorem 3: the error settles within T <= T_DO + T_a + T_r + T_s "
                        "(+ band time) from any initial state", "Sec. 4, Theorem 3",
                        "; ".join(parts) + " (runs of the paper's horizon; see 'Theory' for long runs)", held))
    return claims


def _t(value) -> str:
    return "not settled" if value is None else f"{value:.3f}"


def _short(run: Run) -> str:
    return "not settled" if not run.settled else f"{run.settling_max:.3f} s"


def _vec(values: Iterable[float]) -> str:
    return "[" + ", ".join(f"{v:.4g}" for v in values) + "]"


def _tau(value: float) -> str:
    return "no limit" if math.isinf(value) else f"{value:g} N m"


# ----------------------------------------------------------------------------- options


def chattering_check(result: StudyResult, tau_max: float = DEFAULT_TAU_MAX) -> dict[str, Any]:
    """The chattering option's targets (scenario 2): AICE cut vs controller 2 >= 88 % / 53 %,
    settling within 10 % of controller 1's, steady error < 1e-3 rad."""
    option, c1, c2 = result.run("s2-c1-chat", tau_max), result.run("s2-c1", tau_max), result.run("s2-c2", tau_max)
    if option.diverged or c1.diverged or c2.diverged:
        return {"decided": False, "met": False}
    cut = [_reduction(a, b) for a, b in zip(option.metrics["AICE"], c2.metrics["AICE"])]
    settle_ok = option.settled and c1.settled and all(
        a <= 1.1 * b for a, b in zip(option.settling, c1.settling))
    steady_ok = max(option.steady_error) < 1e-3
    return {"decided": True, "cut": cut, "settling": option.settling, "reference_settling": c1.settling,
            "steady_error": option.steady_error, "settle_ok": settle_ok, "steady_ok": steady_ok,
            "met": cut[0] >= 88.0 and cut[1] >= 53.0 and settle_ok and steady_ok}


# ----------------------------------------------------------------------------- report


def _mark(holds: bool | None) -> str:
    return {True: "holds", False: "does not hold", None: "undecided"}[holds]


def _bounds_table(result: StudyResult) -> list[str]:
    lines = ["| controller | T_DO (eq 29) | T_a (eq 40) | T_r (eq 46) | T_s (eq 49) | T (Theorem 3) | + band time |",
             "|---|---|---|---|---|---|---|"]
    for variant in (1, 2, 3, 4):
        b = fixed_time_bounds(build({"controller.variant": variant}))
        f = lambda v: f"{v:.3g} s" if math.isfinite(v) else "none"  # noqa: E731
        lines.append(f"| {variant} | {f(b.observer)} | {f(b.compensator)} (printed {f(b.compensator_printed)}) | "
                     f"{f(b.reaching)} | {f(b.sliding)} (printed {f(b.sliding_printed)}) | {f(b.total)} | {f(b.band)} |")
    return lines


def _run_row(case: Case, run: Run) -> str:
    if run.diverged:
        return f"| {case.key} | {case.label} | diverged at {run.diverged_time:.3f} s | | | | | | | |"
    m = run.metrics
    return (f"| {case.key} | {case.label} | {'/'.join(_t(t) for t in run.settling)} | "
            f"{_vec(run.steady_error)} | {_vec(m['IAE'])} | {_vec(m['AAE'])} | {_vec(m['AECI'])} | "
            f"{_vec(m['AICE'])} | {_vec(run.peak_command)} | {100 * run.saturated_fraction:.1f} % |")


def write_report(result: StudyResult, out_dir: Path, figures: list[Path], command: str) -> Path:
    """DIR/report.md: claims at the default tau_max, their dependence on tau_max, every run,
    the theory's bounds against measured times, the two options and the figures."""
    out_dir = Path(out_dir)
    tau0 = DEFAULT_TAU_MAX
    lines = [
        "# Section 5 of Nie et al. (2023), reproduced",
        "",
        f"Written by `{command}` in {result.elapsed:.1f} s"
        + (" (quick: 3 s runs except from [80, 80] rad, tau_max in {200, inf}, no long runs)." if result.quick else "."),
        f"Settling time: first time after which |e_i| <= metrics.settling_band (0.01 rad) to the end of the run, "
        f"per joint (joint 1/joint 2). Steady error: max |e_i| over the last {STEADY_WINDOW:g} s. Metrics eq 57-61 "
        f"on the applied torque sat(tau), 1 kHz samples. A printed settling time holds if measured <= printed + "
        f"{SETTLING_TOLERANCE:g} s. Default tau_max = {tau0:g} N m per joint.",
        "",
        f"## Claims at tau_max = {_tau(tau0)}",
        "",
        "| claim | source | measured here | verdict |",
        "|---|---|---|---|",
    ]
    for claim in evaluate_claims(result, tau0):
        lines.append(f"| {claim.text} | {claim.source} | {claim.measured} | {_mark(claim.holds)} |")

    lines += ["", "## How each claim depends on tau_max", "",
              "| claim | " + " | ".join(_tau(t) for t in result.sweep) + " |",
              "|---|" + "---|" * len(result.sweep)]
    per_tau = {t: {c.key: c for c in evaluate_claims(result, t)} for t in result.sweep}
    for claim in evaluate_claims(result, tau0):
        lines.append(f"| {claim.text} | " + " | ".join(_mark(per_tau[t][claim.key].holds) for t in result.sweep) + " |")
    lines += ["", "Settling time (slower joint) of every case against tau_max:", "",
              "| case | " + " | ".join(_tau(t) for t in result.sweep) + " |",
              "|---|" + "---|" * len(result.sweep)]
    for case in result.cases:
        cells = []
        for t in result.sweep:
            x = result.run(case.key, t)
            cells.append(f"diverged at {x.diverged_time:.3f} s" if x.diverged else
                         (f"{x.settling_max:.3f} s" if x.settled else f"not settled in {x.duration:g} s"))
        lines.append(f"| {case.key} ({case.label}) | " + " | ".join(cells) + " |")
    if result.long_runs:
        lines += ["", f"The [80, 80] rad cases run for {LONG_DURATION:g} s:", "",
                  "| case | " + " | ".join(_tau(t) for t in result.sweep) + " |",
                  "|---|" + "---|" * len(result.sweep)]
        for case in result.cases:
            if case.group != "s1-q80":
                continue
            cells = []
            for t in result.sweep:
                x = result.long_runs[(case.key, t)]
                cells.append(f"diverged at {x.diverged_time:.3f} s" if x.diverged else
                             (f"{x.settling_max:.3f} s" if x.settled else "not settled"))
            lines.append(f"| {case.key} ({case.label}) | " + " | ".join(cells) + " |")

    lines += ["", f"## Every run at tau_max = {_tau(tau0)}", "",
              "| case | | settling [s] | steady error [rad] | IAE | AAE | AECI [N m] | AICE [N m] | peak command [N m] | saturated |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for case in result.cases:
        lines.append(_run_row(case, result.run(case.key, tau0)))

    lines += ["", "## Theory: the fixed-time bounds against measured times", "",
              "Bounds from `fts_control.theory.fixed_time_bounds` (kappa = 0.5; see its docstring for the reading "
              "of each garbled formula). 'band time' is this package's bound from |e| = delta to the 0.01 rad band "
              "(eq 50), not the paper's.", ""]
    lines += _bounds_table(result)
    lines += ["", "| case | T + band time | " + " | ".join(_tau(t) for t in result.sweep) + " |",
              "|---|---|" + "---|" * len(result.sweep)]
    for case in result.cases:
        bound = result.run(case.key, tau0).bound_to_band
        if not math.isfinite(bound):
            continue
        cells = []
        for t in result.sweep:
            x = result.long_runs.get((case.key, t)) or result.run(case.key, t)
            if x.diverged:
                cells.append("diverged")
            elif not x.settled:
                cells.append(f"not settled in {x.duration:g} s" + (" (bound not reached)" if x.duration < bound else " - violated"))
            else:
                cells.append(f"{x.settling_max:.3f} s " + ("within" if x.settling_max <= bound else "**violated**"))
        lines.append(f"| {case.key} | {bound:.3g} s | " + " | ".join(cells) + " |")

    lines += ["", "## Chattering option", "",
              f"`{_overrides(CHATTERING_OPTION)}`: sign(s) in the reaching law (eq 33) replaced by sat(s / 0.01). "
              "Targets (scenario 2): AICE cut against controller 2 >= 88 % (joint 1) and >= 53 % (joint 2), "
              "settling within 10 % of controller 1's, steady error < 1e-3 rad.", "",
              "| tau_max | AICE cut joint 1 / joint 2 | settling (option vs controller 1) [s] | steady error [rad] | targets |",
              "|---|---|---|---|---|"]
    for t in result.sweep:
        check = chattering_check(result, t)
        if not check["decided"]:
            lines.append(f"| {_tau(t)} | a run diverged | | | not met |")
            continue
        lines.append(f"| {_tau(t)} | {check['cut'][0]:.1f} % / {check['cut'][1]:.1f} % | "
                     f"{'/'.join(_t(v) for v in check['settling'])} vs {'/'.join(_t(v) for v in check['reference_settling'])} | "
                     f"{_vec(check['steady_error'])} | {'met' if check['met'] else 'not met'} |")

    lines += ["", "## Saturation option", "",
              f"`{_overrides(SATURATION_OPTION)}`: the far field of eq 31 saturated, s = de + sat_v(C1 Z(e) + C2 Sig^mu3(e)), "
              "so that reaching s = 0 asks for a closing rate of at most v rad/s. Controller 1 from [80, 80] rad:", "",
              "| tau_max | paper's scheme | with the option | peak applied [N m] | command clipped |",
              "|---|---|---|---|---|"]
    for t in result.sweep:
        base, option = result.run("s1-q80-c1", t), result.run("s1-q80-c1-sat", t)
        peak = "" if option.diverged else _vec(option.peak_applied)
        clipped = "" if option.diverged else f"{100 * option.saturated_fraction:.1f} % of samples"
        lines.append(f"| {_tau(t)} | {_fmt_time(base)} | {_fmt_time(option)} | {peak} | {clipped} |")

    lines += ["", "## Figures", ""]
    lines += [f"- [{path.name}]({path.name})" for path in figures]
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _overrides(values: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in values.items())
