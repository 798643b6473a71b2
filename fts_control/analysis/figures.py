"""The paper's comparison figures (Section 5) from a StudyResult, as PNG.

Per group of cases (scenario 1 from [1, 2] and [80, 80] rad, scenario 2): position, velocity,
error, applied torque and disturbance estimate, one panel per joint, one line per case (Fig.
3-8, 13-18, 22-25); the eq 57-61 bar charts (Fig. 9-12, 19-21); and settling time against
tau_max for the sweep. Runs that diverged are left out of the curves and named in the title.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .study import DEFAULT_TAU_MAX, GROUPS, StudyResult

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
    axes[0].legend(fontsize=6, loc="best")
    axes[1].set_xlabel("t [s]")
    title = f"{GROUPS[group]}: {quantity}, tau_max = {DEFAULT_TAU_MAX:g} N m"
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
    return written
