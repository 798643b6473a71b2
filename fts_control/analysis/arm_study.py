"""The study on the arm of a parameter file (``fts-control study --params config/ur5.yaml``).

Section 5's claims are numbers for the paper's 2-link benchmark (eq 53 arm, scenarios 1 and 2),
so they are not judged here. What carries over to any arm is run: controllers 1-4 on the file's
arm, goal and q0, at tau_max = each fraction in :data:`FRACTIONS` of the file's tau_max (a URDF
arm's <limit effort>: tau_max may not exceed it), and controllers 1-4 under the same sampled
uncertainty (:mod:`fts_control.analysis.robustness`; the default spec, :func:`default_spec`,
draws the true arm's masses within +-30 % and tau_max below the limits). A URDF arm runs its
loop on Pinocchio (:mod:`fts_control.simulation.urdf_loop`), many times the compiled 2-link
loop's cost a period, so the default counts are small.
"""

from __future__ import annotations

import math
import time as wallclock
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..core.parameters import URDF_MODEL, build, load_parameter_file
from ..simulation.loop import simulate
from .robustness import CONTROLLER_LABELS, VARIANTS, RobustnessPlan, RobustnessResult, SpecDocument, run_robustness
from .robustness import section as robustness_section
from .pool import pool_map
from .study_report import ROBUSTNESS_FIGURE
from .study_runs import Run, measure

FRACTIONS = (0.5, 0.75, 1.0)  # tau_max / the file's tau_max
QUICK_FRACTIONS = (0.5, 1.0)
QUICK_DURATION = 2.0  # [s] the runs of --quick (unless --duration)
ROBUSTNESS_RUNS = 4  # per controller
QUICK_ROBUSTNESS_RUNS = 2
MASS_SPREAD = (0.7, 1.3)  # the true arm's masses and inertias, times the file's
TORQUE_SPREAD = {URDF_MODEL: (0.75, 1.0)}  # tau_max times the file's; a URDF arm's may not exceed its limits
DEFAULT_TORQUE_SPREAD = (0.75, 1.25)
SETTLE_WITHIN = 1.0  # [s]


@dataclass(frozen=True)
class Arm:
    """The arm of a parameter file: its path, model, joint names and tau_max [N m] per joint."""

    params: Path
    model: str
    joint_names: tuple[str, ...]
    tau_max: tuple[float, ...]
    duration: float  # [s] the file's run length


def read_arm(params: str | Path) -> Arm:
    """Raises ParameterError or FileNotFoundError if the file or its arm is refused."""
    path = Path(params)
    config = build(load_parameter_file(path))
    return Arm(path, config.values["model"], config.joint_names, tuple(float(v) for v in config.torque_limit),
               float(config.values["duration"]))


def default_spec(arm: Arm, path: Path) -> SpecDocument:
    """The uncertainty of the robustness section, to be written to ``path`` (:func:`write_spec`):
    the true arm's masses and inertias times U(MASS_SPREAD) (a URDF arm: ``urdf.mass_scale``,
    else ``true_arm_scale``), the controller's nominal model the file's; tau_max times one draw
    of the model's torque spread; settled within SETTLE_WITHIN."""
    masses = "urdf.mass_scale" if arm.model == URDF_MODEL else "true_arm_scale"
    torque = TORQUE_SPREAD.get(arm.model, DEFAULT_TORQUE_SPREAD)
    document = {"params": str(arm.params.resolve()), masses: {"uniform": list(MASS_SPREAD)},
                "scale": {"tau_max": {"uniform": list(torque)}}, "settle_within": SETTLE_WITHIN}
    return SpecDocument(document, str(path), Path(path).parent)


def write_spec(spec: SpecDocument) -> Path:
    """The spec to its source path, as fts-control montecarlo --spec reads it."""
    path = Path(spec.source)
    header = ("# fts-control montecarlo spec: the robustness section of fts-control study --params "
              f"{spec.document.get('params')} (docs/study.md)\n")
    path.write_text(header + yaml.safe_dump(spec.document, sort_keys=False))
    return path


@dataclass(frozen=True)
class ArmJob:
    arm: Arm
    variant: int
    fraction: float
    duration: float
    keep_trace: bool

    @property
    def key(self) -> str:
        return f"c{self.variant}-tau{self.fraction:g}"


def values(job: ArmJob) -> dict[str, Any]:
    values = load_parameter_file(job.arm.params)
    values.update({"controller.variant": job.variant, "duration": job.duration,
                   "tau_max": [job.fraction * limit for limit in job.arm.tau_max]})
    return values


def run_job(job: ArmJob) -> Run:
    """One controller at one tau_max fraction; ``Run.tau_max`` is the fraction."""
    config = build(values(job))
    return measure(job.key, job.fraction, config, simulate(config), job.keep_trace)


@dataclass
class ArmResult:
    arm: Arm
    fractions: tuple[float, ...]
    duration: float
    runs: dict[tuple[int, float], Run]  # (controller, fraction) -> run
    quick: bool
    elapsed: float
    robustness: RobustnessResult | None = None

    def run(self, variant: int, fraction: float = 1.0) -> Run:
        return self.runs[(variant, fraction)]


def run_arm_study(arm: Arm, quick: bool = False, duration: float | None = None, workers: int = 2,
                  progress: Callable[[int, int, float], None] | None = None,
                  robustness: RobustnessPlan | None = None) -> ArmResult:
    """Controllers 1-4 at every fraction, then the robustness plan (in this process in quick)."""
    started = wallclock.monotonic()
    fractions = QUICK_FRACTIONS if quick else FRACTIONS
    duration = duration if duration is not None else (min(QUICK_DURATION, arm.duration) if quick else arm.duration)
    jobs = [ArmJob(arm, variant, fraction, duration, fraction == 1.0) for fraction in fractions for variant in VARIANTS]
    total = len(jobs) + (robustness.total if robustness else 0)
    counted = (lambda done: progress(done, total, started)) if progress else None
    results = pool_map(run_job, jobs, workers, counted)
    runs = {(job.variant, job.fraction): run for job, run in zip(jobs, results)}
    robust = None
    if robustness:
        tail = (lambda done, _: progress(len(jobs) + done, total, started)) if progress else None
        robust = run_robustness(robustness, workers=1 if quick else workers, progress=tail)
    return ArmResult(arm, fractions, duration, runs, quick, wallclock.monotonic() - started, robust)


# ----------------------------------------------------------------------------- report


def _fraction(fraction: float) -> str:
    return f"{fraction:g} x tau_max"


def slower_settling_text(run: Run, names: tuple[str, ...]) -> str:
    if run.diverged:
        return f"diverged at {run.diverged_time:.3f} s"
    if not run.settled:
        late = [name for name, time in zip(names, run.settling) if time is None]
        return f"not settled in {run.duration:g} s ({', '.join(late)})"
    joint = int(np.argmax(run.settling))
    return f"{run.settling_max:.3f} s ({names[joint]})"


def _worst_command(run: Run, limits: np.ndarray, names: tuple[str, ...]) -> str:
    """The largest peak unsaturated command as a share of its joint's tau_max."""
    share = np.asarray(run.peak_command) / limits
    joint = int(np.argmax(share))
    return f"{share[joint]:.3g} ({names[joint]})"


def _theorem_cell(run: Run) -> str:
    bound = run.bound_to_band
    if not math.isfinite(bound):
        return "no finite bound"
    if run.diverged:
        return f"{bound:.3g} s: diverged"
    if not run.settled:
        return f"{bound:.3g} s: not settled in {run.duration:g} s" + (" (bound not reached)" if run.duration < bound else " - violated")
    return f"{bound:.3g} s: " + ("within" if run.settling_max <= bound else "**violated**")


def write_arm_report(result: ArmResult, out_dir: Path, figures: list[Path], command: str) -> Path:
    """DIR/report.md of an arm study."""
    arm, names = result.arm, result.arm.joint_names
    header = "| controller | " + " | ".join(_fraction(fraction) for fraction in result.fractions) + " |"
    lines = [
        f"# Controllers 1-4 on the arm of {arm.params}",
        "",
        f"Written by `{command}` in {result.elapsed:.1f} s" + (" (quick)." if result.quick else "."),
        (f"Arm: model {arm.model}, {len(names)} joints ({', '.join(names)}), tau_max = "
         f"{', '.join(f'{value:g}' for value in arm.tau_max)} N m from the file"
         f"{' (the URDF effort limits unless set lower)' if arm.model == URDF_MODEL else ''}; the file's goal and q0; "
         f"runs of {result.duration:g} s."),
        "",
        ("**Not judged here: the claims of Section 5.** They are numbers for the paper's 2-link benchmark (the eq 53 "
         "arm in scenarios 1 and 2: settling within 0.4 s from [1, 2] rad, the AICE cut of 88.219 % / 52.9 %, ...); "
         "`fts-control study` without `--params` judges them. This report runs what carries over to any arm: "
         "controllers 1-4 against tau_max, Theorem 3's bound against the measured settling time, and the robustness "
         "of controllers 1-4 under the same sampled uncertainty."),
        "",
        ("Settling time: first time after which every |e_i| <= metrics.settling_band (0.01 rad) to the end of the run; "
         "steady error: max |e_i| over the last second; IAE and AICE (eq 57, 61) summed over the joints, on the "
         "applied torque; peak command: the largest unsaturated |tau_i| / tau_max_i; clipped: share of samples with "
         "some |tau_i| > tau_max_i."),
        "",
        "## Settling time (slower joint) against tau_max", "",
        header, "|---|" + "---|" * len(result.fractions),
    ]
    for variant in VARIANTS:
        lines.append(f"| {CONTROLLER_LABELS[variant]} | "
                     + " | ".join(slower_settling_text(result.run(variant, fraction), names) for fraction in result.fractions) + " |")
    for fraction in result.fractions:
        limits = np.asarray([fraction * limit for limit in arm.tau_max])
        lines += ["", f"## Every run at {_fraction(fraction)} "
                      f"({', '.join(f'{value:g}' for value in limits)} N m)", "",
                  "| controller | " + " | ".join(f"settling {name} [s]" for name in names)
                  + " | steady error [rad] | IAE | AICE [N m] | peak command / tau_max | clipped | Theorem 3 T + band time |",
                  "|---|" + "---|" * (len(names) + 6)]
        for variant in VARIANTS:
            run = result.run(variant, fraction)
            if run.diverged:
                lines.append(f"| {CONTROLLER_LABELS[variant]} | diverged at {run.diverged_time:.3f} s |"
                             + " |" * (len(names) + 4) + f" {_theorem_cell(run)} |")
                continue
            settling = " | ".join("not settled" if time is None else f"{time:.3f}" for time in run.settling)
            lines.append(f"| {CONTROLLER_LABELS[variant]} | {settling} | {max(run.steady_error):.3g} | "
                         f"{sum(run.metrics['IAE']):.4g} | {sum(run.metrics['AICE']):.4g} | "
                         f"{_worst_command(run, limits, names)} | {100 * run.saturated_fraction:.1f} % | {_theorem_cell(run)} |")
    if result.robustness:
        figure = next((path.name for path in figures if path.name == ROBUSTNESS_FIGURE), None)
        lines += [""] + robustness_section(result.robustness, figure=figure)
    lines += ["", "## Figures", ""]
    lines += [f"- [{path.name}]({path.name})" for path in figures]
    path = Path(out_dir) / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path
