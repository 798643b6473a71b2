"""Rate and latency statistics of a loop, without ROS: what the nodes report in their status."""

from __future__ import annotations

import time

import numpy as np


class RateMeter:
    """Counts events (samples); the mean rate between the first tick and the newest, and the CPU
    per event. A tick may count several samples (a trajectory block)."""

    def __init__(self) -> None:
        self.count = 0
        self._first_count = 0
        self._first = 0.0
        self._newest = 0.0
        self._first_cpu = 0.0

    def tick(self, now: float | None = None, count: int = 1) -> None:
        now = time.monotonic() if now is None else now
        if self.count == 0:
            self._first, self._first_count = now, count
            self._first_cpu = time.process_time()
        self._newest = now
        self.count += count

    @property
    def rate_hz(self) -> float:
        elapsed = self._newest - self._first
        return (self.count - self._first_count) / elapsed if self.count > self._first_count and elapsed > 0 else 0.0

    @property
    def cpu_us_per_tick(self) -> float:
        """CPU time of the whole process (all threads) per event since the first, in µs."""
        counted = self.count - self._first_count
        return (time.process_time() - self._first_cpu) / counted * 1e6 if counted > 0 else 0.0


def latency_summary(latencies_s: np.ndarray) -> dict[str, float]:
    """Percentiles of latencies given in seconds, in milliseconds."""
    if latencies_s.size == 0:
        return {"count": 0}
    p50, p90, p99 = np.percentile(latencies_s, [50, 90, 99]) * 1e3
    return {"count": int(latencies_s.size), "p50": float(p50), "p90": float(p90),
            "p99": float(p99), "max": float(latencies_s.max() * 1e3)}
