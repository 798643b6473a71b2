"""What a driver's sampling costs: the paper's metrics at control periods of 1-10 ms, in the
paper's explicit scheme and the implicit one, on a regular grid and on a driver's irregular
sampling (simulate's sampling.* options).

:func:`sampling_rows` runs the cases; :func:`sampling_section` is the study report's section.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.parameters import ParameterError, build
from ..simulation.loop import simulate
from .summary import outcome_of_trace

PERIODS = (0.001, 0.002, 0.004, 0.01)  # [s]
QUICK_PERIODS = (0.001, 0.004)
SCHEMES = ("explicit", "implicit")
# A busy driver: +-30 % jitter, 5 % of states lost, a pause of up to 80 ms every 500 states.
DRIVER_SAMPLING = {"sampling.jitter": 0.3, "sampling.drop_probability": 0.05, "sampling.pause_probability": 0.002,
                   "sampling.pause_max": 0.08, "sampling.seed": 1}
STEADY_FROM = 1.0  # [s] the largest |e| is taken from here on
QUICK_DURATION = 3.0  # [s] the runs of --quick


@dataclass(frozen=True)
class SamplingRow:
    """One run: its period, scheme and sampling, and what came of it (``refused``: why the
    parameters were refused; ``settling_s`` None: a joint outside the band at the end)."""

    period: float
    scheme: str
    sampled: bool
    refused: str | None = None
    diverged: bool = False
    settling_s: float | None = None
    iae: float | None = None
    aice: float | None = None
    max_error: float | None = None
    observer_restarts: int = 0


def sampling_row(values: Mapping[str, Any], period: float, scheme: str, sampled: bool) -> SamplingRow:
    """The run of ``values`` at ``period`` in ``scheme``, on the driver's sampling if ``sampled``."""
    overrides = {"control_period": period, "discretization": scheme, **(DRIVER_SAMPLING if sampled else {})}
    values = {**values, **overrides}
    try:
        config = build(values)
    except ParameterError as error:
        return SamplingRow(period, scheme, sampled, refused=str(error))
    trace = simulate(config)
    if trace.diverged:
        return SamplingRow(period, scheme, sampled, diverged=True, observer_restarts=trace.observer_restarts)
    outcome = outcome_of_trace(trace, config)
    settling = outcome.settling_time_s
    steady = trace.time >= STEADY_FROM
    return SamplingRow(period, scheme, sampled,
                       settling_s=None if None in settling else max(settling),
                       iae=float(sum(outcome.metrics["IAE"]) * period),  # per second, comparable across periods
                       aice=float(sum(outcome.metrics["AICE"])),
                       max_error=float(np.max(np.abs(trace.error[steady]))) if steady.any() else None,
                       observer_restarts=trace.observer_restarts)


def sampling_rows(values: Mapping[str, Any], quick: bool = False, duration: float | None = None) -> list[SamplingRow]:
    """Every period of the study in both schemes on a regular grid, and the driver's sampling at
    the shortest and the longest period; runs of ``duration`` [s] (default: the values', with
    ``quick`` QUICK_DURATION)."""
    periods = QUICK_PERIODS if quick else PERIODS
    duration = QUICK_DURATION if duration is None and quick else duration
    values = values if duration is None else {**values, "duration": duration}
    rows = [sampling_row(values, period, scheme, False) for period in periods for scheme in SCHEMES]
    rows += [sampling_row(values, period, scheme, True) for period in (periods[0], periods[-1]) for scheme in SCHEMES]
    return rows


def _number(value: float | None, form: str) -> str:
    return "-" if value is None else format(value, form)


def sampling_section(rows: Sequence[SamplingRow], command: str) -> str:
    """The report's section: one table row per run."""
    lines = [
        "## At a driver's sampling: control period and discretization",
        "",
        f"`{command}`. Regular: a state every period. Driver: ±30 % jitter, 5 % of states lost, a pause of up "
        "to 80 ms every 500 states on average (`sampling.*`, seed 1; pauses beyond `safety.input_timeout` bring the "
        "safe command). IAE is per second of run (IAE × period, so that periods compare); AICE as eq 61; "
        f"max |e| from {STEADY_FROM:g} s on, every joint.",
        "",
        "| period | scheme | sampling | settling (slowest joint) | IAE × Δ | AICE | max \\|e\\| | observer restarts |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        head = f"| {row.period * 1e3:g} ms | {row.scheme} | {'driver' if row.sampled else 'regular'} |"
        if row.refused is not None:
            lines.append(f"{head} refused: {row.refused.split(':')[0]} | | | | |")
        elif row.diverged:
            lines.append(f"{head} diverged | | | | {row.observer_restarts} |")
        else:
            settling = "not within the run" if row.settling_s is None else f"{row.settling_s:.3f} s"
            lines.append(f"{head} {settling} | {_number(row.iae, '.4g')} | {_number(row.aice, '.4g')} | "
                         f"{_number(row.max_error, '.2e')} rad | {row.observer_restarts} |")
    return "\n".join(lines) + "\n"
