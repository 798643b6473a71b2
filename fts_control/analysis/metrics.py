"""Performance metrics of eq 57-61 and the settling time, per joint, from sampled traces."""

from __future__ import annotations

import numpy as np


def integrated_absolute_error(error: np.ndarray) -> np.ndarray:
    """IAE_i = sum_k |e_i(k)| (eq 57). ``error`` has shape (N, n)."""
    return np.sum(np.abs(error), axis=0)


def absolute_average_error(error: np.ndarray) -> np.ndarray:
    """AAE_i = (1/N) sum_k |e_i(k)| (eq 58)."""
    return np.mean(np.abs(error), axis=0)


def control_input_energy(torque: np.ndarray) -> np.ndarray:
    """ECI_i = sum_k |tau_i(k)| (eq 59)."""
    return np.sum(np.abs(torque), axis=0)


def average_control_input_energy(torque: np.ndarray) -> np.ndarray:
    """AECI_i = (1/N) sum_k |tau_i(k)| (eq 60)."""
    return np.mean(np.abs(torque), axis=0)


def absolute_input_chattering_error(torque: np.ndarray) -> np.ndarray:
    """AICE_i = (1/N) sum_{k<N} |tau_i(k+1) - tau_i(k)| (eq 61); note 1/N, not 1/(N-1), as printed."""
    return np.sum(np.abs(np.diff(torque, axis=0)), axis=0) / torque.shape[0]


def settling_time(time: np.ndarray, error: np.ndarray, band: float) -> list[float | None]:
    """Per joint, the first sample time after which |e_i| <= band for the rest of the run
    (None if the last sample is outside the band)."""
    result: list[float | None] = []
    for column in np.abs(error).T:
        outside = np.flatnonzero(column > band)
        if outside.size == 0:
            result.append(float(time[0]))
        elif outside[-1] == column.size - 1:
            result.append(None)
        else:
            result.append(float(time[outside[-1] + 1]))
    return result


def performance_metrics(error: np.ndarray, torque: np.ndarray) -> dict[str, list[float]]:
    """IAE, AAE, ECI, AECI, AICE per joint (eq 57-61); ``torque`` is the applied torque."""
    return {
        "IAE": integrated_absolute_error(error).tolist(),
        "AAE": absolute_average_error(error).tolist(),
        "ECI": control_input_energy(torque).tolist(),
        "AECI": average_control_input_energy(torque).tolist(),
        "AICE": absolute_input_chattering_error(torque).tolist(),
    }


def tracking_error_after(time: np.ndarray, error: np.ndarray, start: float) -> dict[str, list[float] | None]:
    """|e_i| from ``start`` [s] on: its 99th percentile and maximum per joint (None if no sample)."""
    after = np.abs(error[time >= start])
    if after.size == 0:
        return {"p99": None, "max": None}
    return {"p99": np.percentile(after, 99, axis=0).tolist(), "max": after.max(axis=0).tolist()}
