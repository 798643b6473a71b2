"""The several-objective mode of `fts-control tune`: which point of the Pareto front tuned.yaml
takes, the front's plot and its table (docs/tuning.md, "Several objectives: the Pareto front").

Every objective is minimized. The point taken is the lowest in the first objective among the
front's points that are no worse than the configured gains in every other objective; when there
is none, the knee: the point nearest the front's ideal point (each objective's best on the
front), each objective scaled to [0, 1] over the front.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

LABELS = {"settling": "CVaR 90 % settling time [s]", "iae": "CVaR 90 % IAE [rad s]", "aice": "mean AICE",
          "peak_torque": "peak applied torque / tau_max"}


@dataclass(frozen=True)
class Point:
    """One trial of the front: its Optuna ``number``, its objective ``values`` and its ``gains``."""

    number: int
    values: tuple[float, ...]
    gains: dict[str, float]


def knee(values: Sequence[Sequence[float]]) -> int:
    """The index of the point nearest the ideal point of ``values`` (each column's minimum), every
    column scaled to [0, 1] over the points (a column of one value counts nothing)."""
    array = np.asarray(values, dtype=float)
    low, high = array.min(axis=0), array.max(axis=0)
    span = np.where(high > low, high - low, 1.0)
    return int(np.argmin(np.linalg.norm((array - low) / span, axis=1)))


def choose(values: Sequence[Sequence[float]], configured: Sequence[float], objectives: Sequence[str]) -> tuple[int, str]:
    """(the index of the point tuned.yaml takes, the rule that took it): the lowest first value
    among the points no worse than ``configured`` in every other objective (ties: the next
    objectives decide), else the :func:`knee`."""
    others = ", ".join(objectives[1:])
    candidates = [i for i, point in enumerate(values) if all(a <= b for a, b in zip(point[1:], configured[1:]))]
    if candidates:
        return (min(candidates, key=lambda i: tuple(values[i])),
                f"the lowest {objectives[0]} among the front's points no worse than the configured gains in {others}")
    return (knee(values), f"the knee (nearest the front's ideal point, each objective scaled to [0, 1] over the front): "
                          f"no point of the front is no worse than the configured gains in {others}")


def plot_pareto(feasible: Sequence[Sequence[float]], front: Sequence[Point], configured: Sequence[float],
                chosen: int, objectives: Sequence[str], path: Path) -> Path:
    """The first objective against each other one: every feasible trial, the front, the configured
    gains and the point taken (``front[chosen]``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    others = range(1, len(objectives))
    figure, axes = plt.subplots(1, len(others), figsize=(6.5 * len(others), 4.5), squeeze=False)
    trials, points = np.asarray(feasible, dtype=float), np.asarray([p.values for p in front], dtype=float)
    for axis, k in zip(axes[0], others):
        axis.plot(trials[:, 0], trials[:, k], ".", color="0.7", label="feasible trial")
        order = np.argsort(points[:, 0])
        axis.plot(points[order, 0], points[order, k], "o-", color="C0", drawstyle="steps-post", label="Pareto front")
        axis.plot(points[chosen, 0], points[chosen, k], "*", color="C3", markersize=14, label="tuned.yaml")
        axis.plot(configured[0], configured[k], "ks", markerfacecolor="none", markersize=12, label="configured gains")
        axis.set_xlabel(LABELS[objectives[0]])
        axis.set_ylabel(LABELS[objectives[k]])
        axis.grid(alpha=0.3)
        axis.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path


def front_table(front: Sequence[Point], configured: Sequence[float], chosen: int, objectives: Sequence[str]) -> list[str]:
    """The front as markdown rows, lowest first objective first, the configured gains' row last."""
    lines = ["| trial | " + " | ".join(LABELS[name] for name in objectives) + " | |",
             "|---|" + "---|" * len(objectives) + "---|"]
    for index in sorted(range(len(front)), key=lambda i: front[i].values):
        point = front[index]
        lines.append(f"| {point.number} | " + " | ".join(f"{v:.4g}" for v in point.values)
                     + f" | {'tuned.yaml' if index == chosen else ''} |")
    lines.append("| configured | " + " | ".join(f"{v:.4g}" for v in configured) + " | |")
    return lines
