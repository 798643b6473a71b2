"""The Monte Carlo report: DIR/report.md with the failure rate and its 95 % Wilson interval, the
settling-time CDF, the metrics against each sampled parameter (PNG, matplotlib Agg) and a
summary table, from the table of :func:`fts_control.analysis.montecarlo.run_montecarlo`."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

Z_95 = 1.959963984540054  # the standard normal's 97.5 % quantile


@dataclass(frozen=True)
class FailureRate:
    """``failures`` of ``runs`` and the Wilson score interval [low, high] at ``z``."""

    failures: int
    runs: int
    low: float
    high: float

    @property
    def rate(self) -> float:
        return self.failures / self.runs


def wilson_interval(failures: int, runs: int, z: float = Z_95) -> FailureRate:
    """The Wilson score interval of a binomial proportion (Wilson 1927), in [0, 1]."""
    if runs < 1:
        raise ValueError(f"runs = {runs} must be >= 1")
    p = failures / runs
    denominator = 1.0 + z * z / runs
    centre = (p + z * z / (2 * runs)) / denominator
    half = z / denominator * math.sqrt(p * (1 - p) / runs + z * z / (4 * runs * runs))
    low = 0.0 if failures == 0 else max(0.0, centre - half)
    high = 1.0 if failures == runs else min(1.0, centre + half)
    return FailureRate(failures, runs, low, high)


def failure_rate(columns: Mapping[str, np.ndarray]) -> FailureRate:
    """From the table's ``failed`` column."""
    failed = np.asarray(columns["failed"], dtype=bool)
    return wilson_interval(int(failed.sum()), int(failed.size))


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _file_name(column: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", column).strip("_")


def _numeric(values: np.ndarray) -> bool:
    return np.asarray(values).dtype.kind in "fiu"


def plot_settling_cdf(columns: Mapping[str, np.ndarray], joint_names: Sequence[str], settle_within: float,
                      duration: float, path: Path) -> Path:
    """The empirical CDF of the settling time (all joints, and each joint); a run that never
    settled or diverged counts as never, so the curves end below 1 by the failure share."""
    plt = _pyplot()
    figure, axes = plt.subplots(figsize=(7, 4.5))
    runs = len(columns["run"])
    curves = [("all joints (max)", columns["settling_time_s"], "-")]
    curves += [(joint, columns[f"settling_time_s[{joint}]"], "--") for joint in joint_names]
    for label, times, style in curves:
        finite = np.sort(np.asarray(times, dtype=float)[np.isfinite(times)])
        x = np.concatenate([[0.0], finite, [duration]])
        y = np.concatenate([[0.0], np.arange(1, finite.size + 1) / runs, [finite.size / runs]])
        axes.step(x, y, where="post", linestyle=style, label=label)
    axes.axvline(settle_within, color="k", linewidth=0.8, linestyle=":", label=f"threshold {settle_within:g} s")
    axes.set_xlabel("settling time [s]")
    axes.set_ylabel("fraction of runs settled")
    axes.set_ylim(0.0, 1.02)
    axes.set_xlim(0.0, duration)
    axes.grid(True, alpha=0.3)
    axes.legend(loc="lower right")
    axes.set_title(f"settling-time CDF, {runs} runs")
    figure.subplots_adjust(left=0.1, right=0.97, bottom=0.12, top=0.92)  # fixed margins: tight_layout draws once more
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def plot_against(columns: Mapping[str, np.ndarray], parameter: str, joint_names: Sequence[str],
                 settle_within: float, duration: float, path: Path) -> Path:
    """Settling time, IAE, AICE and peak |applied torque| per joint against one sampled
    parameter; failed runs in red; a run that never settled is drawn at the run length."""
    plt = _pyplot()
    quantities = (("settling_time_s", "settling time [s]"), ("IAE", "IAE (eq 57)"), ("AICE", "AICE (eq 61)"),
                  ("max_abs_applied_torque", "peak |applied torque| [N m]"))
    figure, grid = plt.subplots(len(quantities), len(joint_names), figsize=(4.2 * len(joint_names), 2.6 * len(quantities)),
                                squeeze=False, sharex=True)
    x = np.asarray(columns[parameter], dtype=float)
    failed = np.asarray(columns["failed"], dtype=bool)
    for row, (name, label) in enumerate(quantities):
        for col, joint in enumerate(joint_names):
            axes = grid[row, col]
            y = np.asarray(columns[f"{name}[{joint}]"], dtype=float)
            if name == "settling_time_s":
                never = ~np.isfinite(y) & ~np.asarray(columns["diverged"], dtype=bool)
                axes.scatter(x[never], np.full(never.sum(), duration), s=12, marker="x", color="tab:red", label="never settled")
                axes.axhline(settle_within, color="k", linewidth=0.8, linestyle=":")
            axes.scatter(x[~failed], y[~failed], s=8, color="tab:blue", label="passed")
            axes.scatter(x[failed], y[failed], s=8, color="tab:red", label="failed")
            axes.grid(True, alpha=0.3)
            if row == 0:
                axes.set_title(joint)
            if col == 0:
                axes.set_ylabel(label)
            if row == len(quantities) - 1:
                axes.set_xlabel(parameter)
    grid[0, 0].legend(loc="best", fontsize=7)
    figure.subplots_adjust(left=1.0 / figure.get_figwidth(), right=0.98, bottom=0.06, top=0.96, hspace=0.12, wspace=0.3)
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path


def _format(value: float) -> str:
    return "–" if not math.isfinite(value) else f"{value:.4g}"


def summary_table(columns: Mapping[str, np.ndarray], names: Sequence[str]) -> list[str]:
    """Markdown rows: per column, the finite count and mean, min, 5 %, median, 95 %, max."""
    lines = ["| quantity | finite runs | mean | min | 5 % | median | 95 % | max |", "|---|---|---|---|---|---|---|---|"]
    for name in names:
        values = np.asarray(columns[name], dtype=float)
        finite = values[np.isfinite(values)]
        if finite.size:
            stats = [finite.mean(), finite.min(), *np.percentile(finite, [5, 50, 95]), finite.max()]
        else:
            stats = [math.nan] * 6
        lines.append(f"| `{name}` | {finite.size} | " + " | ".join(_format(s) for s in stats) + " |")
    return lines


def _percent(x: float) -> str:
    return f"{100 * x:.1f} %"


def grid_breakdown(columns: Mapping[str, np.ndarray], grid_columns: Sequence[str]) -> list[str]:
    """Markdown rows: the failure rate at each combination of the grid columns' values."""
    if not grid_columns:
        return []
    keys = list(zip(*(np.asarray(columns[c]).tolist() for c in grid_columns)))
    failed = np.asarray(columns["failed"], dtype=bool)
    lines = ["| " + " | ".join(f"`{c}`" for c in grid_columns) + " | runs | failures | rate | 95 % Wilson |",
             "|" + "---|" * (len(grid_columns) + 4)]
    for key in dict.fromkeys(keys):
        mask = np.array([k == key for k in keys])
        rate = wilson_interval(int(failed[mask].sum()), int(mask.sum()))
        lines.append("| " + " | ".join(str(v) for v in key) + f" | {rate.runs} | {rate.failures} | {_percent(rate.rate)} | "
                     f"[{_percent(rate.low)}, {_percent(rate.high)}] |")
    return lines


def write_report(columns: Mapping[str, np.ndarray], out_dir: str | Path, *, joint_names: Sequence[str],
                 parameter_columns: Sequence[str], grid_columns: Sequence[str], settle_within: float,
                 settling_band: float, duration: float, title: str, details: Sequence[str] = ()) -> Path:
    """Write report.md and its figures into ``out_dir``; return the report's path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rate = failure_rate(columns)
    diverged = int(np.sum(columns["diverged"]))
    settling = np.asarray(columns["settling_time_s"], dtype=float)
    never = int(np.sum(~np.isfinite(settling))) - diverged
    late = int(np.sum(np.isfinite(settling) & (settling > settle_within)))
    cdf = plot_settling_cdf(columns, joint_names, settle_within, duration, out / "settling_cdf.png")
    lines = [f"# {title}", ""]
    lines += [f"- {line}" for line in details]
    lines += [
        "", "## Failure rate", "",
        f"A run fails if it diverged, or if the tracking error of some joint is outside the settling band "
        f"({settling_band:g} rad) at any time after {settle_within:g} s.",
        "",
        f"**{rate.failures} of {rate.runs} runs failed: {_percent(rate.rate)}** "
        f"(95 % Wilson interval [{_percent(rate.low)}, {_percent(rate.high)}]).",
        "",
        f"Of the failures: {diverged} diverged, {never} never settled within the run, {late} settled after {settle_within:g} s.",
        "",
    ]
    breakdown = grid_breakdown(columns, grid_columns)
    if breakdown:
        lines += ["Failure rate at each grid point:", "", *breakdown, ""]
    lines += ["## Settling time", "", f"![settling-time CDF]({cdf.name})", ""]
    numeric = [c for c in parameter_columns if _numeric(columns[c]) and np.ptp(np.asarray(columns[c], dtype=float)) > 0]
    if numeric:
        lines += ["## Metrics against the sampled parameters", ""]
        for column in numeric:
            path = plot_against(columns, column, joint_names, settle_within, duration, out / f"scatter_{_file_name(column)}.png")
            lines += [f"![metrics against {column}]({path.name})", ""]
    per_joint = ("settling_time_s", "IAE", "AAE", "ECI", "AECI", "AICE", "max_abs_applied_torque", "final_abs_error_rad")
    outcome = ["settling_time_s"] + [f"{name}[{joint}]" for name in per_joint for joint in joint_names
                                     if f"{name}[{joint}]" in columns]
    lines += ["## Summary", "", "Sampled parameters:", "", *summary_table(columns, [c for c in parameter_columns if _numeric(columns[c])]),
              "", "Outcomes (a run that never settled or diverged has no settling time; a diverged run no metrics):", "",
              *summary_table(columns, outcome), ""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path
