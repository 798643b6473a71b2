"""report.md of the Section 5 study: the claims at the default tau_max and against it, every run,
the theory's bounds against measured times, the two options, the robustness section and the
figures (drawn by :mod:`fts_control.analysis.figures`). A diverged run is reported as diverged,
never as numbers."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from ..core.parameters import build
from .theory import fixed_time_bounds
from .robustness import section as robustness_section
from .study_cases import CHATTERING_OPTION, DEFAULT_TAU_MAX, LONG_DURATION, LONG_GROUP, QUICK_DURATION, QUICK_SWEEP, SATURATION_OPTION, Case
from .study_claims import (
    CHATTERING_TARGETS, PAPER_CLAIMS, PERCENT_TOLERANCE, SETTLING, SETTLING_TOLERANCE, reduction_percent, tau_text, vector_text, all_hold, evaluate_claims,
)
from .study_runs import STEADY_WINDOW, Run, StudyResult

ROBUSTNESS_FIGURE = "robustness-settling.png"  # the robustness figure, which the report links by this name


def _time_text(value: float | None) -> str:
    return "not settled" if value is None else f"{value:.3f}"


def _settling_text(run: Run) -> str:
    """Per joint settling times of a run, or when it diverged."""
    return SETTLING.format(SETTLING.value(run), run)


def _slower_settling_text(run: Run, with_duration: bool = True) -> str:
    if run.diverged:
        return f"diverged at {run.diverged_time:.3f} s"
    if run.settled:
        return f"{run.settling_max:.3f} s"
    return f"not settled in {run.duration:g} s" if with_duration else "not settled"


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
            f"{vector_text(run.steady_error)} | {vector_text(metrics['IAE'])} | {vector_text(metrics['AAE'])} | {vector_text(metrics['AECI'])} | "
            f"{vector_text(metrics['AICE'])} | {vector_text(run.peak_command)} | {100 * run.saturated_fraction:.1f} % |")


def _theorem_cell(run: Run, bound: float) -> str:
    if run.diverged:
        return "diverged"
    if not run.settled:
        return f"not settled in {run.duration:g} s" + (" (bound not reached)" if run.duration < bound else " - violated")
    return f"{run.settling_max:.3f} s " + ("within" if run.settling_max <= bound else "**violated**")


def _sweep_header(first: str, sweep: tuple[float, ...]) -> list[str]:
    return [f"| {first} | " + " | ".join(tau_text(tau_max) for tau_max in sweep) + " |",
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
        f"## Claims at tau_max = {tau_text(DEFAULT_TAU_MAX)}",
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

    lines += ["", f"## Every run at tau_max = {tau_text(DEFAULT_TAU_MAX)}", "",
              "| case | | settling [s] | steady error [rad] | IAE | AAE | AECI [N m] | AICE [N m] | peak command [N m] | saturated |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for case in result.cases:
        lines.append(_run_row(case, result.run(case.key)))

    lines += ["", "## Theory: the fixed-time bounds against measured times", "",
              ("Bounds from `fts_control.analysis.theory.fixed_time_bounds` (kappa = 0.5; see its docstring for the reading "
               "of each garbled formula). 'band time' is this package's bound from |e| = delta to the 0.01 rad band "
               "(eq 50), not the paper's."), ""]
    lines += _bounds_table()
    lines += ["", "| case | T + band time | " + " | ".join(tau_text(tau_max) for tau_max in sweep) + " |",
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
            lines.append(f"| {tau_text(tau_max)} | a run diverged | | | {targets} |")
            continue
        cut = [reduction_percent(value, reference) for value, reference in zip(option.metrics["AICE"], controller2.metrics["AICE"])]
        lines.append(f"| {tau_text(tau_max)} | {cut[0]:.1f} % / {cut[1]:.1f} % | "
                     f"{'/'.join(_time_text(time) for time in option.settling)} vs "
                     f"{'/'.join(_time_text(time) for time in controller1.settling)} | "
                     f"{vector_text(option.steady_error)} | {targets} |")

    lines += ["", "## Saturation option", "",
              (f"`{_overrides(SATURATION_OPTION)}`: the far field of eq 31 saturated, "
               "s = de + sat_v(C1 Z(e) + C2 Sig^mu3(e)), so that reaching s = 0 asks for a closing rate of at most "
               "v rad/s. Controller 1 from [80, 80] rad:"), "",
              "| tau_max | paper's scheme | with the option | peak applied [N m] | command clipped |",
              "|---|---|---|---|---|"]
    for tau_max in sweep:
        paper, option = result.run("s1-q80-c1", tau_max), result.run("s1-q80-c1-sat", tau_max)
        peak = "" if option.diverged else vector_text(option.peak_applied)
        clipped = "" if option.diverged else f"{100 * option.saturated_fraction:.1f} % of samples"
        lines.append(f"| {tau_text(tau_max)} | {_settling_text(paper)} | {_settling_text(option)} | {peak} | {clipped} |")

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
