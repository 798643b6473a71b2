"""The paper's comparison figures (Section 5) from a StudyResult, as PNG.

Per group of cases (scenario 1 from [1, 2] and [80, 80] rad, scenario 2): position, velocity,
error, applied torque and disturbance estimate, one panel per joint, one line per case (Fig.
3-8, 13-18, 22-25); the eq 57-61 bar charts (Fig. 9-12, 19-21); and settling time against
tau_max for the sweep; with a robustness section, the settling-time CDF of controllers 1-4 on
the same draws. Runs that diverged are left out of the curves and named in the title.
:func:`draw_arm_figures` draws an arm study's (:mod:`fts_control.analysis.arm_study`), one panel
per joint, labelled by joint name.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .robustness import CONTROLLER_LABELS, RobustnessResult, settling_cdf_data
from .study_cases import DEFAULT_TAU_MAX, GROUPS
from .study_report import ROBUSTNESS_FIGURE
from .study_runs import StudyResult

QUANTITIES = {
    "position": ("position [rad]", lambda trace: trace["position"]),
    "velocity": ("velocity [rad/s]", lambda trace: trace["velocity"]),
    "error": ("e = q - q_d [rad]", lambda trace: trace["position"] - trace["desired_position"]),
    "torque": ("sat(tau) [N m]", lambda trace: trace["applied_torque"]),
    "disturbance": ("d_hat [rad/s^2]", lambda trace: trace["disturbance_estimate"]),
}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _group_figure(plt, result: StudyResult, group: str, quantity: str, path: Path) -> Path:
    label, values = QUANTITIES[quantity]
    cases = [case for case in result.cases if case.group == group]
    figure, axes = plt.subplots(2, 1, sharex=True, figsize=(8, 5.2))
    diverged = []
    for index, case in enumerate(cases):
        run = result.run(case.key)
        if run.diverged:
            diverged.append(case.label)
            continue
        trace = run.trace
        color = f"C{index}"
        for joint in range(2):
            axes[joint].plot(trace["time"], values(trace)[:, joint], color=color, linewidth=0.8, label=case.label)
            if quantity == "disturbance":
                axes[joint].plot(trace["time"], trace["true_disturbance"][:, joint], color=color,
                                 linewidth=0.5, linestyle=":", label=f"d (true), {case.label}")
    reference = next((result.run(case.key).trace for case in cases if not result.run(case.key).diverged), None)
    for joint in range(2):
        axis = axes[joint]
        if reference is not None and quantity in ("position", "velocity"):
            key = "desired_position" if quantity == "position" else "desired_velocity"
            axis.plot(reference["time"], reference[key][:, joint], "k--", linewidth=0.8, label="desired")
        if quantity == "error":
            axis.set_yscale("symlog", linthresh=1e-3)
        if quantity == "torque" and math.isfinite(DEFAULT_TAU_MAX):
            for sign in (1, -1):
                axis.axhline(sign * DEFAULT_TAU_MAX, color="k", linewidth=0.5)
        axis.set_ylabel(f"joint {joint + 1}: {label}")
        axis.grid(True, linewidth=0.3)
    return _save_time_figure(plt, figure, axes, f"{GROUPS[group]}: {quantity}, tau_max = {DEFAULT_TAU_MAX:g} N m",
                             diverged, path)


def _save_time_figure(plt, figure, axes, title: str, diverged, path: Path) -> Path:
    """Legend, time axis and title (naming the diverged runs) of a figure of panels over t; saved."""
    axes[0].legend(fontsize=6, loc="best")
    axes[-1].set_xlabel("t [s]")
    if diverged:
        title += f" (diverged: {', '.join(diverged)})"
    figure.suptitle(title, fontsize=9)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def _bar_figure(plt, result: StudyResult, group: str, names: tuple[str, ...], path: Path) -> Path:
    cases = [case for case in result.cases if case.group == group and not result.run(case.key).diverged]
    if not cases:  # every run of the group diverged: nothing to draw, say so
        figure, axis = plt.subplots(figsize=(4, 2))
        axis.text(0.5, 0.5, f"{GROUPS[group]}: every run diverged", ha="center", va="center", fontsize=8)
        axis.set_axis_off()
        figure.savefig(path, dpi=110)
        plt.close(figure)
        return path
    figure, axes = plt.subplots(1, len(names), figsize=(3.4 * len(names), 3.6), squeeze=False)
    for axis, name in zip(axes[0], names):
        for joint in range(2):
            heights = [result.run(case.key).metrics[name][joint] for case in cases]
            bottoms = [0.0] * len(cases) if joint == 0 else [result.run(case.key).metrics[name][0] for case in cases]
            axis.bar(range(len(cases)), heights, bottom=bottoms, label=f"joint {joint + 1}", color=f"C{joint}")
        axis.set_xticks(range(len(cases)))
        axis.set_xticklabels([case.label.replace(" + ", "\n+ ").replace(" without", "\nwithout") for case in cases],
                             fontsize=6, rotation=30, ha="right")
        axis.set_title(name, fontsize=9)
        axis.grid(True, axis="y", linewidth=0.3)
    axes[0][0].legend(fontsize=7)
    figure.suptitle(f"{GROUPS[group]}, tau_max = {DEFAULT_TAU_MAX:g} N m (stacked: joint 1 + joint 2)", fontsize=9)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def _sweep_figure(plt, result: StudyResult, path: Path) -> Path:
    figure, axis = plt.subplots(figsize=(8, 4.5))
    # "no limit" is drawn one decade beyond the largest finite tau_max of the sweep.
    largest = max(tau_max for tau_max in result.sweep if math.isfinite(tau_max))
    positions = [tau_max if math.isfinite(tau_max) else 10 * largest for tau_max in result.sweep]
    for index, case in enumerate(result.cases):
        settling = []
        for tau_max in result.sweep:
            run = result.longest_run(case.key, tau_max)
            settling.append(run.settling_max if run.settled else np.nan)
        axis.plot(positions, settling, marker="o", linewidth=0.8, label=case.key, color=f"C{index % 10}",
                  linestyle="-" if index < 10 else "--")
    axis.set_xscale("log")
    axis.set_xticks(positions)
    axis.set_xticklabels([f"{tau_max:g}" if math.isfinite(tau_max) else "no limit" for tau_max in result.sweep])
    axis.set_xlabel("tau_max [N m]")
    axis.set_ylabel("settling time, slower joint [s] (gap: not settled or diverged)")
    axis.set_yscale("log")
    axis.grid(True, linewidth=0.3)
    axis.legend(fontsize=6, ncol=2)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def _controller_style(index: int, width: float = 2.6) -> dict:
    """Controllers 1 and 2 can coincide: the earlier ones are drawn wider, the later dashed."""
    return {"color": f"C{index}", "linewidth": width * (1.0 - 0.2 * index), "linestyle": ("-", "--", "-.", ":")[index % 4]}


def robustness_figure(plt, result: RobustnessResult, path: Path) -> Path:
    """Per controller, the fraction of the runs settled by t (every joint in the band from t to
    the end); runs that never settled or diverged keep a curve below 1."""
    spec = result.reference
    duration, settle_within = spec.base["duration"], spec.settle_within
    figure, axis = plt.subplots(figsize=(7, 4.2))
    for index, (variant, times) in enumerate(settling_cdf_data(result).items()):
        finite = np.sort(times[np.isfinite(times)])
        x = np.concatenate([[0.0], finite, [duration]])
        y = np.concatenate([[0.0], np.arange(1, finite.size + 1) / times.size, [finite.size / times.size]])
        axis.step(x, y, where="post", **_controller_style(index), label=f"controller {CONTROLLER_LABELS[variant]}")
    axis.axvline(settle_within, color="k", linewidth=0.8, linestyle=":", label=f"{settle_within:g} s")
    axis.set_xlim(0.0, duration)
    axis.set_ylim(0.0, 1.02)
    axis.set_xlabel("settling time, slower joint [s]")
    axis.set_ylabel("fraction of runs settled")
    axis.grid(True, linewidth=0.3)
    axis.legend(fontsize=7, loc="lower right")
    axis.set_title(f"{result.runs} sampled arms per controller ({result.spec.source}, seed {result.seed})", fontsize=9)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def draw_figures(result: StudyResult, out_dir: str | Path) -> list[Path]:
    """Every figure of the study into ``out_dir``; returns the paths in report order."""
    plt = _pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for group in GROUPS:
        for quantity in QUANTITIES:
            written.append(_group_figure(plt, result, group, quantity, out / f"{group}-{quantity}.png"))
    written.append(_bar_figure(plt, result, "s1-q12", ("IAE", "AAE"), out / "s1-q12-metrics.png"))
    written.append(_bar_figure(plt, result, "s1-q80", ("IAE", "AAE"), out / "s1-q80-metrics.png"))
    written.append(_bar_figure(plt, result, "s2", ("IAE", "AAE", "ECI", "AECI", "AICE"), out / "s2-metrics.png"))
    written.append(_sweep_figure(plt, result, out / "sweep-settling.png"))
    if result.robustness:
        written.append(robustness_figure(plt, result.robustness, out / ROBUSTNESS_FIGURE))
    return written


ARM_QUANTITIES = ("error", "torque")


def _arm_quantity_figure(plt, result, quantity: str, path: Path) -> Path:
    """One panel per joint (named), one line per controller, at tau_max = the arm's limits."""
    label, values = QUANTITIES[quantity]
    names = result.arm.joint_names
    fraction = max(result.fractions)
    figure, axes = plt.subplots(len(names), 1, sharex=True, figsize=(8, 1.5 + 1.3 * len(names)), squeeze=False)
    axes = axes[:, 0]
    diverged = []
    for index, variant in enumerate(CONTROLLER_LABELS):
        run = result.run(variant, fraction)
        if run.diverged:
            diverged.append(f"controller {variant}")
            continue
        for joint in range(len(names)):
            axes[joint].plot(run.trace["time"], values(run.trace)[:, joint], **_controller_style(index, 1.6),
                             label=f"controller {CONTROLLER_LABELS[variant]}")
    for joint, name in enumerate(names):
        axis = axes[joint]
        limit = fraction * result.arm.tau_max[joint]
        if quantity == "error":
            axis.set_yscale("symlog", linthresh=1e-3)
        if quantity == "torque" and math.isfinite(limit):
            for sign in (1, -1):
                axis.axhline(sign * limit, color="k", linewidth=0.5)
        axis.set_ylabel(name, fontsize=7)
        axis.tick_params(labelsize=6)
        axis.grid(True, linewidth=0.3)
    return _save_time_figure(plt, figure, axes, f"{result.arm.params.name}: {label} per joint, tau_max = the arm's limits",
                             diverged, path)


def _arm_sweep_figure(plt, result, path: Path) -> Path:
    figure, axis = plt.subplots(figsize=(7, 4.2))
    settled = False
    for index, variant in enumerate(CONTROLLER_LABELS):
        settling = [result.run(variant, fraction).settling_max if result.run(variant, fraction).settled else np.nan
                    for fraction in result.fractions]
        settled = settled or any(np.isfinite(settling))
        axis.plot(result.fractions, settling, marker="o", **_controller_style(index, 1.6),
                  label=f"controller {CONTROLLER_LABELS[variant]}")
    axis.set_xticks(result.fractions)
    axis.set_xlabel("tau_max / the arm's limits")
    axis.set_ylabel("settling time, slower joint [s] (gap: not settled or diverged)")
    if settled:
        axis.set_yscale("log")
    else:
        axis.text(0.5, 0.5, f"no run settled in {result.duration:g} s", transform=axis.transAxes, ha="center")
    axis.grid(True, linewidth=0.3)
    axis.legend(fontsize=7)
    axis.set_title(f"{result.arm.params.name}: {', '.join(result.arm.joint_names)}", fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def draw_arm_figures(result, out_dir: str | Path) -> list[Path]:
    """An arm study's figures (``result``: an :class:`fts_control.analysis.arm_study.ArmResult`)."""
    plt = _pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = [_arm_quantity_figure(plt, result, quantity, out / f"arm-{quantity}.png") for quantity in ARM_QUANTITIES]
    written.append(_arm_sweep_figure(plt, result, out / "arm-sweep-settling.png"))
    if result.robustness:
        written.append(robustness_figure(plt, result.robustness, out / ROBUSTNESS_FIGURE))
    return written
