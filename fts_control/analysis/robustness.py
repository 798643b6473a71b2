"""Controllers 1-4 under the same sampled uncertainty: the robustness section of the study.

The uncertainty is a Monte Carlo spec (docs/montecarlo.md); by default the one of
``config/montecarlo_masses.yaml`` (scenario 1, the true arm's masses and inertias times
U(0.7, 1.3), tau_max U(150, 250) N m, settled within 1 s). :func:`controller_specs` sets
``controller.variant`` = 1, 2, 3, 4 in the spec's ``set`` and :func:`run_robustness` runs each
through :func:`fts_control.analysis.montecarlo.run_montecarlo` with the same seed and run count. The
variant is fixed, not sampled, so it takes no draw: run i of every controller has the same drawn
parameters, and controller 1's table is the one ``fts-control montecarlo --spec SPEC --seed S
--runs N`` gives. :func:`outcome` reads from a table how often a controller settles within the
spec's ``settle_within`` and keeps its command within tau_max, each with its 95 % Wilson
interval; :func:`section` is the report's markdown.
"""

from __future__ import annotations

import math
import time as wallclock
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..config_files import config_directory
from .montecarlo import run_montecarlo
from .montecarlo_spec import Spec, SpecError, parse_spec, read_spec_file
from .montecarlo_report import FailureRate, wilson_interval
from .pool import pool_map

VARIANTS = (1, 2, 3, 4)
CONTROLLER_LABELS = {1: "1: AFSMDO-NFSMC-FTSC (eq 41)", 2: "2 (eq 54)", 3: "3 (eq 55)", 4: "4 (eq 56)"}
DEFAULT_SPEC_NAME = "montecarlo_masses.yaml"  # in the packaged config directory
DEFAULT_SEED = 1
VARIANT = "controller.variant"
TORQUE = "tau_max"
# A run's command exceeded tau_max on a joint iff its peak |sat(tau)| reached tau_max (sat clips);
# this relative margin keeps a peak one rounding below the limit from counting as within it.
LIMIT_MARGIN = 1e-12

Progress = Callable[[int, int], None]


def default_spec_path() -> Path:
    return config_directory() / DEFAULT_SPEC_NAME


@dataclass(frozen=True)
class SpecDocument:
    """A spec as read: the mapping, where it came from, and the directory its ``params`` is relative to."""

    document: dict[str, Any]
    source: str
    directory: Path


def read_spec(path: str | Path | None = None) -> SpecDocument:
    """The spec file at ``path`` (default: :func:`default_spec_path`, named config/montecarlo_masses.yaml
    in the report); raises SpecError."""
    source = str(path) if path is not None else f"config/{DEFAULT_SPEC_NAME}"
    path = Path(path) if path is not None else default_spec_path()
    return SpecDocument(read_spec_file(path, source), source, path.parent)


def controller_specs(spec: SpecDocument, duration: float | None = None) -> dict[int, Spec]:
    """The spec once per controller, ``controller.variant`` set to each of :data:`VARIANTS`.

    Raises SpecError if the spec samples controller.variant (the study runs every controller
    itself), or if the spec or ``duration`` is refused.
    """
    sampled = set(spec.document) | set(spec.document.get("scale") or {})
    if VARIANT in sampled:
        raise SpecError(f"spec {spec.source}: samples '{VARIANT}'; the study runs controllers "
                        f"{', '.join(map(str, VARIANTS))} on the same draws itself, remove it")
    specs = {}
    for variant in VARIANTS:
        document = dict(spec.document, set={**(spec.document.get("set") or {}), VARIANT: variant})
        specs[variant] = parse_spec(document, spec.source, spec.directory).with_overrides(duration=duration)
    return specs


def torque_limits(columns: Mapping[str, np.ndarray], spec: Spec) -> np.ndarray:
    """Each run's tau_max per joint, (runs, joints) [N m]: the spec's base, with the sampled
    ``tau_max`` targets (a value or a ``scale:`` factor, whole or one element) from the table."""
    runs, joints = len(columns["run"]), len(spec.joint_names)
    limits = np.array(np.broadcast_to(np.asarray(spec.base[TORQUE], dtype=float), (runs, joints)))
    for target in spec.targets:
        if target.parameter != TORQUE:
            continue
        drawn = np.stack([np.asarray(columns[column], dtype=float) for column in target.columns], axis=1)
        elements = [target.index] if target.index is not None else list(range(joints))
        drawn = np.broadcast_to(drawn, (runs, len(elements)))
        if target.mode == "scale":
            limits[:, elements] = drawn * limits[:, elements]
        else:
            limits[:, elements] = drawn
    return limits


@dataclass(frozen=True)
class ControllerOutcome:
    """What one controller's table says. Each rate is a count of ``runs`` with its 95 % Wilson
    interval (``FailureRate.failures`` holds the count, whatever it counts)."""

    variant: int
    runs: int
    settled: FailureRate  # settled within settle_within (hence did not diverge)
    within_limit: FailureRate  # did not diverge, and the command never exceeded tau_max on any joint
    both: FailureRate
    diverged: int
    settling: tuple[float, float, float] | None  # median, 95 %, max settling time of the runs settled by their end [s]
    only_this_fails: int  # runs that fail here and settle in time with controller 1
    only_reference_fails: int  # and the reverse


def outcome(variant: int, columns: Mapping[str, np.ndarray], spec: Spec,
            reference: Mapping[str, np.ndarray] | None = None) -> ControllerOutcome:
    """The outcome of ``variant`` from its table; ``reference``: controller 1's table on the same draws."""
    failed = np.asarray(columns["failed"], dtype=bool)
    diverged = np.asarray(columns["diverged"], dtype=bool)
    runs = int(failed.size)
    peaks = np.stack([np.asarray(columns[f"max_abs_applied_torque[{joint}]"], dtype=float)
                      for joint in spec.joint_names], axis=1)
    limits = torque_limits(columns, spec)
    within = ~diverged & np.all(peaks < limits * (1.0 - LIMIT_MARGIN), axis=1)
    times = np.asarray(columns["settling_time_s"], dtype=float)
    times = times[np.isfinite(times)]
    settling = None if times.size == 0 else (float(np.median(times)), float(np.percentile(times, 95)), float(times.max()))
    reference_failed = failed if reference is None else np.asarray(reference["failed"], dtype=bool)
    return ControllerOutcome(variant, runs, wilson_interval(int(np.sum(~failed)), runs), wilson_interval(int(np.sum(within)), runs),
                   wilson_interval(int(np.sum(~failed & within)), runs), int(np.sum(diverged)), settling,
                   int(np.sum(failed & ~reference_failed)), int(np.sum(~failed & reference_failed)))


@dataclass(frozen=True)
class RobustnessPlan:
    """What the robustness section runs: ``specs`` (one per controller, from :func:`controller_specs`), ``runs`` each."""

    spec: SpecDocument
    specs: dict[int, Spec]
    seed: int
    runs: int

    @property
    def total(self) -> int:
        return self.runs * len(self.specs)


def plan(spec: SpecDocument, seed: int, runs: int, duration: float | None = None) -> RobustnessPlan:
    """Check the spec for every controller (raises SpecError) before anything runs."""
    if runs < 1:
        raise SpecError(f"--robustness-runs {runs} must be >= 1")
    if seed < 0:
        raise SpecError(f"--seed {seed} must be >= 0")
    return RobustnessPlan(spec, controller_specs(spec, duration), seed, runs)


@dataclass
class RobustnessResult:
    spec: SpecDocument  # as read, before controller.variant was set
    seed: int
    runs: int  # per controller
    specs: dict[int, Spec]
    tables: dict[int, dict[str, np.ndarray]]
    elapsed: float

    @property
    def reference(self) -> Spec:
        return self.specs[VARIANTS[0]]

    def outcomes(self) -> list[ControllerOutcome]:
        first = self.tables[VARIANTS[0]]
        return [outcome(variant, self.tables[variant], self.specs[variant], first) for variant in self.specs]


def run_robustness(planned: RobustnessPlan, workers: int = 1, progress: Progress | None = None) -> RobustnessResult:
    """Every controller's spec through run_montecarlo (in one process each) with the plan's seed
    and runs: here one after the other if ``workers`` <= 1, else the controllers on ``workers``
    processes (:func:`~fts_control.analysis.pool.pool_map`; no per-controller pool start-up).
    ``progress(done, total)`` counts the runs of all controllers (with workers, a controller's
    runs at once when it is done)."""
    started = wallclock.monotonic()
    variants = list(planned.specs)
    if workers <= 1:
        tables = {}
        for number, variant in enumerate(variants):
            offset = number * planned.runs
            report = (lambda done, _, offset=offset: progress(offset + done, planned.total)) if progress else None
            tables[variant] = run_montecarlo(planned.specs[variant], planned.seed, planned.runs, progress=report)
    else:
        report = (lambda count: progress(count * planned.runs, planned.total)) if progress else None
        jobs = [(planned.specs[variant], planned.seed, planned.runs) for variant in variants]
        tables = dict(zip(variants, pool_map(_table, jobs, workers, report)))
    return RobustnessResult(planned.spec, planned.seed, planned.runs, dict(planned.specs), tables,
                            wallclock.monotonic() - started)


def _table(job: tuple[Spec, int, int]) -> dict[str, np.ndarray]:
    spec, seed, runs = job
    return run_montecarlo(spec, seed, runs)


# ----------------------------------------------------------------------------- report


def _percent(rate: FailureRate) -> str:
    return f"{100 * rate.rate:.1f} % [{100 * rate.low:.1f}, {100 * rate.high:.1f}]"


def _sampled(spec: Spec) -> str:
    parts = []
    for target in spec.targets:
        distribution = target.distribution
        if distribution.kind == "grid":
            arguments = ", ".join(map(str, distribution.points))
        else:
            arguments = ", ".join(str(np.asarray(value).tolist()) for value in (distribution.a, distribution.b))
        name = f"scale: {target.key}" if target.mode == "scale" else target.key
        parts.append(f"`{name}` {distribution.kind}({arguments})" + (" per joint" if target.width > 1 else ""))
    return "; ".join(parts) or "nothing"


def _seconds(values: tuple[float, float, float] | None) -> str:
    return "none settled by the end" if values is None else " / ".join(f"{value:.3f}" for value in values)


def answer(item: ControllerOutcome, settle_within: float) -> str:
    """One sentence: how often the controller settled within ``settle_within``."""
    rate = item.settled
    return (f"Controller {item.variant} settled within {settle_within:g} s in {rate.failures} of {rate.runs} runs: "
            f"{100 * rate.rate:.1f} % (95 % Wilson interval [{100 * rate.low:.1f} %, {100 * rate.high:.1f} %]).")


def section(result: RobustnessResult, heading: str = "## Robustness: controllers 1-4 under the same sampled uncertainty",
            figure: str | None = None) -> list[str]:
    """The report's robustness section as markdown lines."""
    spec = result.reference
    settle_within = spec.settle_within
    base = spec.base
    outcomes = result.outcomes()
    source = result.spec.source
    command = (f"fts-control montecarlo --spec {source} --runs {result.runs} --seed {result.seed} "
               f"--duration {base['duration']:g} --out DIR")
    own_variant = (result.spec.document.get("set") or {}).get(VARIANT, VARIANTS[0])
    same = f" Controller 1's runs are those of `{command}`." if own_variant == VARIANTS[0] else ""
    lines = [
        heading, "",
        (f"Spec `{source}`: sampled {_sampled(spec)}; the rest from the spec's base "
         f"({'params file ' + str(spec.document['params']) if 'params' in spec.document else 'scenario ' + str(base['scenario'])}, "
         f"q0 = {base['initial_position']} rad). {result.runs} runs of {base['duration']:g} s per controller, seed "
         f"{result.seed}: run i draws from `numpy.random.default_rng([{result.seed}, i])` for every controller, so "
         f"each controller meets the same {result.runs} sampled arms (controller.variant is set, not sampled)."
         + same),
        "",
        (f"Settled: every joint's error inside metrics.settling_band ({base['metrics.settling_band']:g} rad) from "
         f"{settle_within:g} s to the end of the run, without diverging. Command within tau_max: the unsaturated "
         f"command never exceeded the run's tau_max on any joint (sat(tau) clips, so such a run's peak |sat(tau)| "
         f"equals tau_max); the applied torque sat(tau) is within tau_max in every run by construction. "
         f"Probabilities with their 95 % Wilson interval [low, high] in %. Settling time: of the runs that "
         f"settled by their end ({base['duration']:g} s), whenever that was."),
        "",
        f"| controller | settled within {settle_within:g} s | command within tau_max | both | diverged | "
        f"settling time median / 95 % / max [s] | fails where 1 settles / settles where 1 fails |",
        "|---|---|---|---|---|---|---|",
    ]
    for item in outcomes:
        paired = "-" if item.variant == VARIANTS[0] else f"{item.only_this_fails} / {item.only_reference_fails}"
        lines.append(f"| {CONTROLLER_LABELS[item.variant]} | {_percent(item.settled)} | {_percent(item.within_limit)} | "
                     f"{_percent(item.both)} | {item.diverged} | {_seconds(item.settling)} | {paired} |")
    lines += ["", *(f"- {answer(item, settle_within)}" for item in outcomes)]
    if figure:
        lines += ["", f"![settling time of controllers 1-4 on the same draws]({figure})"]
    return lines + [""]


def settling_cdf_data(result: RobustnessResult) -> dict[int, np.ndarray]:
    """Per controller, the settling times of the runs that settled by their end (inf: not, or diverged)."""
    data = {}
    for variant, columns in result.tables.items():
        times = np.asarray(columns["settling_time_s"], dtype=float)
        data[variant] = np.where(np.isfinite(times), times, math.inf)
    return data
