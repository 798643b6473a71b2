"""The Monte Carlo table: one row per run (run, seed, the sampled parameters in spec order, the
outcome), as columns; Parquet or CSV files of it (pyarrow)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from .metrics import performance_metrics
from .montecarlo_spec import Spec

METRIC_NAMES = tuple(performance_metrics(np.zeros((2, 1)), np.zeros((2, 1))))


def outcome_columns(joint_names: Sequence[str]) -> tuple[str, ...]:
    """The columns every row has after run, seed and the sampled parameters."""
    per_joint = ("settling_time_s", *METRIC_NAMES, "max_abs_applied_torque", "final_abs_error_rad")
    return ("failed", "diverged", "diverged_time_s", "settling_time_s",
            *(f"{name}[{joint}]" for name in per_joint for joint in joint_names))


def table(rows: Iterable[Mapping[str, Any]], spec: Spec) -> dict[str, np.ndarray]:
    """Rows as columns (run, seed, sampled parameters in spec order, outcomes), sorted by run."""
    rows = sorted(rows, key=lambda row: row["run"])
    names = ("run", "seed", *spec.parameter_columns, *outcome_columns(spec.joint_names))
    return {name: np.asarray([row[name] for row in rows]) for name in names}


def write_table(columns: Mapping[str, np.ndarray], path: str | Path) -> Path:
    """``columns`` as Parquet (``.parquet``) or CSV (``.csv``), by pyarrow."""
    import pyarrow as pa

    path = Path(path)
    arrow = pa.table({name: pa.array(values) for name, values in columns.items()})
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        pq.write_table(arrow, path)
    else:
        import pyarrow.csv as pacsv

        pacsv.write_csv(arrow, path)
    return path


def read_table(path: str | Path) -> dict[str, np.ndarray]:
    """A table written by :func:`write_table`."""
    path = Path(path)
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        arrow = pq.read_table(path)
    else:
        import pyarrow.csv as pacsv

        arrow = pacsv.read_csv(path)
    return {name: arrow.column(name).to_numpy(zero_copy_only=False) for name in arrow.column_names}


def tables_equal(left: Mapping[str, np.ndarray], right: Mapping[str, np.ndarray]) -> bool:
    """Same columns in the same order with the same values, NaN equal to NaN."""
    if list(left) != list(right):
        return False
    for name in left:
        a, b = np.asarray(left[name]), np.asarray(right[name])
        if a.dtype.kind == "f" and b.dtype.kind == "f":
            if not np.array_equal(a, b, equal_nan=True):
                return False
        elif not np.array_equal(a, b):
            return False
    return True
